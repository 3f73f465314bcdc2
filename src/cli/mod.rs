//! The command line: arguments are parsed ([`args`]), turned into validated scenarios, and only
//! then run, one function per command ([`commands`]; those over a suite of scenarios in
//! [`suite`]).
//!
//! Exit codes are mapped in one place, [`exit_code`]: 0 on success, 2 for bad input, 1 for a run
//! failure.

pub mod args;
mod basis;
pub mod commands;
pub mod progress;
pub mod signals;
pub mod suite;

pub use args::{Cli, Command, LiveArgs, LogArgs, ScenarioArgs};

use crate::error::Error;
use crate::registry::Registry;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// The process exit code for a result: the one place where errors map to codes. 0 on success,
/// 2 for bad input, 1 for a failed run, 128 + n after signal n (130 SIGINT, 143 SIGTERM, 129
/// SIGHUP), 141 when standard output was closed (as for SIGPIPE).
pub fn exit_code(r: &Result<(), Error>) -> i32 {
    match r {
        Ok(()) => 0,
        Err(Error::Input(_)) => 2,
        Err(Error::Run(_)) => 1,
        Err(Error::Interrupted {
            signal: Some(signal),
            ..
        }) => 128 + signal,
        // A caller's stop flag without a signal: the work did not finish.
        Err(Error::Interrupted { signal: None, .. }) => 1,
        Err(Error::BrokenPipe) => 141,
    }
}

/// The message to print for an error, if any (a closed standard output ends quietly).
pub fn message(e: &Error) -> Option<String> {
    match e {
        Error::Input(msg) => Some(msg.clone()),
        Error::Run(err) => Some(format!("{err:#}")),
        Error::Interrupted {
            signal: Some(signal),
            what,
        } => Some(format!("stopped by {}; {what}", signals::name(*signal))),
        Error::Interrupted { signal: None, what } => Some(format!("stopped; {what}")),
        Error::BrokenPipe => None,
    }
}

/// The stop flag that SIGINT, SIGTERM and SIGHUP set (see [`signals`]).
pub fn stop_flag() -> Arc<AtomicBool> {
    signals::stop_flag()
}

/// `Err(Interrupted)` if a signal has stopped the work, saying what was kept.
pub fn check_signal(what: &str) -> Result<(), Error> {
    match signals::signal() {
        0 => Ok(()),
        signal => Err(Error::Interrupted {
            signal: Some(signal),
            what: what.into(),
        }),
    }
}

/// Write to standard output; a reader that has gone away (`| head`) ends the command quietly.
pub fn out(text: &str) -> Result<(), Error> {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    let r = stdout
        .write_all(text.as_bytes())
        .and_then(|_| stdout.flush());
    match r {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(Error::BrokenPipe),
        Err(e) => Err(Error::Run(anyhow::anyhow!(
            "cannot write to standard output: {e}"
        ))),
    }
}

/// The whole program for a registry of controllers: parse the arguments, run the command,
/// print any error and exit with its code. `armlab`'s own `main` is
/// `armlab::cli::main_with(Registry::builtin())`; a program of a user's that registers its own
/// controllers gets every command for them the same way.
pub fn main_with(registry: Registry) -> ! {
    use clap::Parser;
    let result = execute_with(Cli::parse(), &registry);
    if let Err(e) = &result
        && let Some(msg) = message(e)
    {
        use std::io::Write;
        // A closed stderr is no reason to panic either.
        let _ = writeln!(std::io::stderr(), "armlab: {msg}");
    }
    std::process::exit(exit_code(&result));
}

/// Carry out a parsed command line with the controllers of `reg`.
pub fn execute_with(cli: Cli, reg: &Registry) -> Result<(), Error> {
    use commands::*;
    match cli.command {
        Command::Run {
            scenario,
            controller,
            out,
            log,
            json,
            live,
        } => run(
            reg,
            &scenario,
            controller.as_deref(),
            out.as_deref(),
            log.options(),
            json,
            &live,
        ),
        Command::Compare {
            scenario,
            controllers,
            out_dir,
            log,
            batch,
            json,
        } => compare(
            reg,
            &scenario,
            &reg.pick(&controllers)?,
            out_dir.as_deref(),
            log.options(),
            batch.size(),
            json,
        ),
        Command::Controllers { json } => controllers(reg, json),
        Command::Inspect { file, json } => inspect(&file, json),
        Command::Recover {
            broken,
            fixed,
            json,
        } => recover(&broken, &fixed, json),
        Command::Validate { files } => validate(reg, &files),
        Command::Sweep {
            file,
            threads,
            batch,
            out_dir,
            mcap,
            shard,
            json,
        } => sweep(
            reg,
            &file,
            threads as usize,
            batch.size(),
            out_dir.as_deref(),
            mcap,
            shard,
            json,
        ),
        Command::SweepMerge {
            dirs,
            out_dir,
            json,
        } => sweep_merge(&dirs, out_dir.as_deref(), json),
        Command::Reproduce {
            scenario,
            tables: Some(dir),
            check,
            ..
        } if scenario.scenario.is_none() && scenario.set.is_empty() => {
            reproduce_tables(&dir, check)
        }
        Command::Reproduce { tables: Some(_), .. } => Err(crate::Error::Input(
            "reproduce --tables takes no scenario and no --set: each table's marker names its command"
                .into(),
        )),
        Command::Reproduce {
            scenario,
            out_dir,
            no_logs,
            controllers,
            margins,
            ..
        } => reproduce(
            reg,
            &scenario,
            &reg.pick(&controllers)?,
            &out_dir,
            no_logs,
            margins.as_deref(),
        ),
        Command::Plot { file, out } => plot(&file, out),
        Command::Bench { seconds, json } => bench(seconds, json),
        Command::BenchRss { seconds } => bench_rss(reg, seconds),
        Command::Robustness(a) => a.run(reg),
        Command::Margins(a) => a.run(reg),
        Command::Tune(a) => a.run(reg),
        Command::Benchmark(a) => benchmark(reg, &a),
        Command::BenchmarkMerge {
            shards,
            out_dir,
            json,
        } => benchmark_merge(&shards, out_dir.as_deref(), json),
        Command::TrainBasis(a) => a.run(reg),
    }
}
