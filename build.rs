//! Rebuilds the binary when the dashboard's files change: `static/` is embedded in it
//! (src/http/assets.rs), and a new file there must be picked up too.

fn main() {
    println!("cargo:rerun-if-changed=static");
    println!("cargo:rerun-if-changed=migrations");
}
