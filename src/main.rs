//! The armlab command line: parse, run, map the result to an exit code.

use clap::Parser;

fn main() {
    let cli = armlab::cli::Cli::parse();
    let result = armlab::cli::execute(cli);
    if let Err(e) = &result
        && let Some(msg) = armlab::cli::message(e)
    {
        use std::io::Write;
        // A closed stderr is no reason to panic either.
        let _ = writeln!(std::io::stderr(), "armlab: {msg}");
    }
    std::process::exit(armlab::cli::exit_code(&result));
}
