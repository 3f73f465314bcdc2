//! The armlab command line: parse, then hand over to the library.

use clap::Parser;

fn main() {
    let cli = armlab::cli::Cli::parse();
    let result = armlab::cli::execute(cli);
    if let Err(e) = &result {
        match e {
            armlab::cli::CliError::Input(msg) => eprintln!("armlab: {msg}"),
            armlab::cli::CliError::Run(err) => eprintln!("armlab: {err:#}"),
        }
    }
    std::process::exit(armlab::cli::exit_code(&result));
}
