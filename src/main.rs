//! The `backstep` binary: parses the command line and hands over to the library.

use clap::Parser;

fn main() {
    let cli = backstep::cli::Cli::parse();
    std::process::exit(backstep::cli::run(cli));
}
