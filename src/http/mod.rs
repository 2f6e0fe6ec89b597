//! The HTTP service (SPEC 5.4).

use std::path::PathBuf;

/// Options of `backstep serve`; each also reads an environment variable.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "BACKSTEP_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: String,
    /// Folder of the embedded database.
    #[arg(long, env = "BACKSTEP_DATA", default_value = "./data")]
    pub data: PathBuf,
}

impl ServeArgs {
    pub fn from_env() -> ServeArgs {
        use clap::Parser;
        #[derive(Parser)]
        struct Wrapper {
            #[command(flatten)]
            args: ServeArgs,
        }
        Wrapper::parse_from(["backstep"]).args
    }
}

pub fn serve_blocking(_args: ServeArgs) -> i32 {
    eprintln!("backstep: the service is not built yet");
    1
}
