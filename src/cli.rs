//! The command line: arguments are parsed, turned into validated scenarios, and only then run.
//!
//! Exit codes are mapped in one place, [`exit_code`]: 0 on success, 2 for bad input, 1 for a run
//! failure.

use crate::control::Scheme;
use crate::experiment;
use crate::metrics::Summary;
use crate::report;
use crate::scenario::{Scenario, ScenarioError};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// armlab: neural-network compensation in Cartesian-space control, on a rapier2d arm.
#[derive(Parser, Debug)]
#[command(name = "armlab", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Options shared by commands that read one scenario.
#[derive(clap::Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// Scenario file (TOML); the built-in paper scenario if omitted.
    pub scenario: Option<PathBuf>,
    /// Override a key, with the same dotted path as in the file: --set controller.scheme=xd
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl ScenarioArgs {
    /// Load, override and validate the scenario.
    pub fn load(&self) -> Result<Scenario, ScenarioError> {
        match &self.scenario {
            Some(p) => Scenario::load(p, &self.set),
            None => Scenario::parse(
                crate::scenario::PAPER_TOML,
                "<built-in paper.toml>",
                &self.set,
            ),
        }
    }
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Make one run and print its summary.
    Run {
        /// The scenario.
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Controller: ct, tau, force, u, xd or oracle (default: the scenario's).
        #[arg(long, value_parser = parse_scheme)]
        scheme: Option<Scheme>,
        /// Write the MCAP log here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Log every Nth control instant.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
        log_every: u64,
        /// Print the summary as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Run every controller on the same scenario and print the table.
    Compare {
        /// The scenario.
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Write one MCAP log per controller into this directory.
        #[arg(long)]
        out_dir: Option<PathBuf>,
        /// Log every Nth control instant.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
        log_every: u64,
        /// Print a JSON array with one summary per controller.
        #[arg(long)]
        json: bool,
    },
    /// Print the channels, message counts, duration and stored summary of a log.
    Inspect {
        /// The MCAP file.
        file: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Check scenario files without running them.
    Validate {
        /// Files to check.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Run a sweep file: axes over scenario keys and schemes, in parallel.
    Sweep {
        /// The sweep file.
        file: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Write sweep.csv and sweep.json here.
        #[arg(long)]
        out_dir: Option<PathBuf>,
        /// Also write one MCAP log per case into --out-dir.
        #[arg(long, requires = "out_dir")]
        mcap: bool,
        /// Run only the i-th of n interleaved slices of the cases, as i/n (0-based).
        #[arg(long, value_parser = parse_shard)]
        shard: Option<(usize, usize)>,
        /// Print the results as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Join the sweep.json of several shard output directories into the whole sweep's table.
    SweepMerge {
        /// Shard output directories (or their sweep.json files).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Write the merged sweep.csv and sweep.json here.
        #[arg(long)]
        out_dir: Option<PathBuf>,
        /// Print the merged results as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Redraw the paper's Figs. 3–6 (and more) from runs of every controller, with a report.
    Reproduce {
        /// The scenario.
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Where to write the MCAPs, summary.json, report.md and the figures.
        #[arg(long, default_value = "reproduce")]
        out_dir: PathBuf,
    },
    /// Plot one log: desired and actual path, and the error against time.
    Plot {
        /// The MCAP file.
        file: PathBuf,
        /// Output image (.svg or .png); default: the log's name with .png.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Measure steps per second on this machine: plants, loops, logging, sweeps, memory.
    Bench {
        /// Wall-clock budget, in s.
        #[arg(long, default_value_t = 20.0)]
        seconds: f64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// (internal) A logged run of this many simulated seconds at 1 kHz; prints peak RSS in MB.
    #[command(hide = true)]
    BenchRss {
        /// Simulated seconds.
        seconds: f64,
    },
    /// Run the robustness suite for every controller and print the matrix.
    Robustness {
        /// Folder of robustness scenarios.
        #[arg(long, default_value = "scenarios/robustness")]
        dir: PathBuf,
        /// Override a key in every scenario of the suite: --set controller.nn.eta.u=0.1
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (i, n) = s.split_once('/').ok_or("expected i/n, e.g. 0/4")?;
    let (i, n): (usize, usize) = (
        i.trim()
            .parse()
            .map_err(|_| "expected i/n with whole numbers")?,
        n.trim()
            .parse()
            .map_err(|_| "expected i/n with whole numbers")?,
    );
    if n == 0 || i >= n {
        return Err(format!("expected 0 ≤ i < n, got {i}/{n}"));
    }
    Ok((i, n))
}

/// A progress bar on stderr that appears only on a terminal, and only once a second has passed.
fn progress_bar(len: u64, unit: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::hidden();
    bar.set_length(len);
    if stderr_is_terminal() {
        bar.set_style(
            indicatif::ProgressStyle::with_template(&format!(
                "{{bar:40}} {{pos}}/{{len}} {unit} ({{eta}} left)"
            ))
            .expect("a valid template"),
        );
    }
    bar
}

/// Whether stderr is a terminal, asked once per process.
fn stderr_is_terminal() -> bool {
    use std::io::IsTerminal;
    static TERMINAL: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *TERMINAL.get_or_init(|| std::io::stderr().is_terminal())
}

/// Reveal a hidden bar after its first second, on a terminal.
fn reveal_after_a_second(bar: &indicatif::ProgressBar, started: std::time::Instant) {
    if stderr_is_terminal() && bar.is_hidden() && started.elapsed().as_secs_f64() > 1.0 {
        bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    }
}

/// A sink that moves a progress bar with simulated time.
struct ProgressSink {
    bar: indicatif::ProgressBar,
    started: std::time::Instant,
    count: u64,
}

impl crate::sim::Sink<{ crate::scenario::LINKS }> for ProgressSink {
    fn record(
        &mut self,
        rec: &crate::sim::Record<{ crate::scenario::LINKS }>,
    ) -> anyhow::Result<()> {
        self.count += 1;
        if self.count.is_multiple_of(64) {
            reveal_after_a_second(&self.bar, self.started);
            self.bar.set_position((rec.t_s * 1e3) as u64);
        }
        Ok(())
    }
    fn event(&mut self, _: f64, _: &str, _: &str) -> anyhow::Result<()> {
        Ok(())
    }
    fn finish(&mut self, _: &Summary) -> anyhow::Result<()> {
        self.bar.finish_and_clear();
        Ok(())
    }
}

fn parse_scheme(s: &str) -> Result<Scheme, String> {
    Scheme::parse(s).ok_or_else(|| {
        let names: Vec<_> = Scheme::ALL.iter().map(|s| s.name()).collect();
        format!("expected one of {}", names.join(", "))
    })
}

/// An error and how the process should exit for it.
#[derive(Debug)]
pub enum CliError {
    /// Bad input: exit code 2.
    Input(String),
    /// A run failed: exit code 1.
    Run(anyhow::Error),
}

impl From<ScenarioError> for CliError {
    fn from(e: ScenarioError) -> Self {
        CliError::Input(e.0)
    }
}

impl From<anyhow::Error> for CliError {
    fn from(e: anyhow::Error) -> Self {
        CliError::Run(e)
    }
}

/// The process exit code for a result: the one place where errors map to codes.
pub fn exit_code(r: &Result<(), CliError>) -> i32 {
    match r {
        Ok(()) => 0,
        Err(CliError::Input(_)) => 2,
        Err(CliError::Run(_)) => 1,
    }
}

/// A Ctrl-C flag, installed once per process.
fn stop_flag() -> Arc<AtomicBool> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        // If a handler cannot be installed, runs simply cannot be interrupted cleanly.
        let _ = ctrlc::set_handler(move || f.store(true, std::sync::atomic::Ordering::Relaxed));
        flag
    })
    .clone()
}

fn print_json<T: serde::Serialize>(v: &T) {
    println!(
        "{}",
        serde_json::to_string_pretty(v).expect("summaries serialise")
    );
}

/// Run one controller, logging to `out` if given.
fn run_one(
    sc: &Scenario,
    scheme: Scheme,
    out: Option<&Path>,
    log_every: u64,
) -> Result<Summary, CliError> {
    let stop = stop_flag();
    let mut progress = ProgressSink {
        bar: progress_bar((sc.timing.duration_s * 1e3) as u64, "ms simulated"),
        started: std::time::Instant::now(),
        count: 0,
    };
    let outcome = match out {
        Some(path) => {
            let mut sink = crate::log::McapSink::create(path, sc, scheme, log_every as usize)
                .map_err(|e| {
                    CliError::Run(e.context(format!("cannot create {}", path.display())))
                })?;
            experiment::run_scenario(sc, scheme, &mut [&mut sink, &mut progress], Some(&stop))?
        }
        None => experiment::run_scenario(sc, scheme, &mut [&mut progress], Some(&stop))?,
    };
    if let Some(why) = &outcome.divergence {
        eprintln!("armlab: {} diverged at {}: {why}", scheme, sc.name);
    }
    if outcome.interrupted {
        return Err(CliError::Run(anyhow::anyhow!(
            "interrupted; the log was finalised"
        )));
    }
    Ok(outcome.summary)
}

/// Carry out a parsed command line.
pub fn execute(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Run {
            scenario,
            scheme,
            out,
            log_every,
            json,
        } => {
            let sc = scenario.load()?;
            let scheme = scheme.unwrap_or(sc.controller.scheme);
            let summary = run_one(&sc, scheme, out.as_deref(), log_every)?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string(&summary).expect("summaries serialise")
                );
            } else {
                print!("{}", report::summary_table(std::slice::from_ref(&summary)));
            }
            if summary.diverged {
                return Err(CliError::Run(anyhow::anyhow!("the run diverged")));
            }
        }
        Command::Compare {
            scenario,
            out_dir,
            log_every,
            json,
        } => {
            let sc = scenario.load()?;
            let rows = match &out_dir {
                Some(dir) => {
                    std::fs::create_dir_all(dir).map_err(|e| {
                        CliError::Run(anyhow::anyhow!("cannot create {}: {e}", dir.display()))
                    })?;
                    use rayon::prelude::*;
                    Scheme::ALL
                        .par_iter()
                        .map(|&s| {
                            let path = dir.join(format!("{}_{}.mcap", sc.name, s));
                            run_one(&sc, s, Some(&path), log_every)
                        })
                        .collect::<Result<Vec<_>, _>>()?
                }
                None => experiment::compare(&sc),
            };
            if json {
                print_json(&rows);
            } else {
                println!("scenario: {}", sc.name);
                print!("{}", report::summary_table(&rows));
            }
        }
        Command::Inspect { file, json } => {
            let info = crate::log::inspect(&file)
                .map_err(|e| CliError::Input(format!("{}: {e:#}", file.display())))?;
            if json {
                print_json(&info);
            } else {
                print!("{info}");
            }
        }
        Command::Validate { files } => {
            let mut bad = Vec::new();
            for f in &files {
                match Scenario::load(f, &[]) {
                    Ok(_) => println!("{}: ok", f.display()),
                    Err(e) => bad.push(e.0),
                }
            }
            if !bad.is_empty() {
                return Err(CliError::Input(bad.join("\n")));
            }
        }
        Command::Sweep {
            file,
            threads,
            out_dir,
            mcap,
            shard,
            json,
        } => {
            let sweep = crate::sweep::Sweep::load(&file)?;
            let (i, n) = shard.unwrap_or((0, 1));
            let count = sweep.cases.iter().filter(|(c, _)| c.index % n == i).count();
            let bar = progress_bar(count as u64, "cases");
            let started = std::time::Instant::now();
            let tick = || {
                reveal_after_a_second(&bar, started);
                bar.inc(1);
            };
            let out = sweep.run(threads, i, n, &tick);
            bar.finish_and_clear();
            if let Some(dir) = &out_dir {
                crate::sweep::write(&out, dir).map_err(|e| {
                    CliError::Run(anyhow::anyhow!("cannot write to {}: {e}", dir.display()))
                })?;
                if mcap {
                    for (case, sc) in sweep.cases.iter().filter(|(c, _)| c.index % n == i) {
                        let path = dir.join(format!("case_{:05}_{}.mcap", case.index, case.scheme));
                        run_one(sc, case.scheme, Some(&path), 1)?;
                    }
                }
            }
            if json {
                print_json(&out);
            } else {
                print!("{}", crate::sweep::table(&out));
            }
        }
        Command::SweepMerge {
            dirs,
            out_dir,
            json,
        } => {
            let parts = dirs
                .iter()
                .map(|d| crate::sweep::read(d))
                .collect::<Result<Vec<_>, _>>()
                .map_err(CliError::Input)?;
            let out = crate::sweep::merge(parts).map_err(CliError::Input)?;
            if let Some(dir) = &out_dir {
                crate::sweep::write(&out, dir).map_err(|e| {
                    CliError::Run(anyhow::anyhow!("cannot write to {}: {e}", dir.display()))
                })?;
            }
            if json {
                print_json(&out);
            } else {
                print!("{}", crate::sweep::table(&out));
            }
        }
        Command::Reproduce { scenario, out_dir } => {
            let sc = scenario.load()?;
            std::fs::create_dir_all(&out_dir).map_err(|e| {
                CliError::Run(anyhow::anyhow!("cannot create {}: {e}", out_dir.display()))
            })?;
            let dir = out_dir.clone();
            let sc2 = sc.clone();
            let mcap = move |s: Scheme| -> anyhow::Result<
                Vec<Box<dyn crate::sim::Sink<{ crate::scenario::LINKS }> + Send>>,
            > {
                let path = dir.join(format!("{}_{}.mcap", sc2.name, s));
                Ok(vec![Box::new(crate::log::McapSink::create(
                    &path, &sc2, s, 1,
                )?)])
            };
            let rows = crate::figures::reproduce_with(&sc, &out_dir, &mcap)?;
            print!("{}", report::summary_table(&rows));
            println!("wrote {}", out_dir.join("report.md").display());
        }
        Command::Plot { file, out } => {
            let out = out.unwrap_or_else(|| file.with_extension("png"));
            // An unreadable or foreign log is bad input; failing to draw or write is a run failure.
            crate::log::read_topic(&file, crate::log::topics::CARTESIAN)
                .map_err(|e| CliError::Input(format!("{}: {e:#}", file.display())))?;
            crate::figures::plot_log(&file, &out).map_err(|e| {
                CliError::Run(e.context(format!("cannot plot to {}", out.display())))
            })?;
            println!("wrote {}", out.display());
        }
        Command::Bench { seconds, json } => {
            if !(seconds > 0.0) {
                return Err(CliError::Input("bench: expected --seconds > 0".into()));
            }
            let dir = std::env::temp_dir().join(format!("armlab-bench-{}", std::process::id()));
            std::fs::create_dir_all(&dir).map_err(|e| CliError::Run(e.into()))?;
            let sc = crate::bench::scenario(60.0);
            let path = dir.join("bench.mcap");
            let mut make = || -> Box<dyn crate::sim::Sink<{ crate::scenario::LINKS }>> {
                Box::new(
                    crate::log::McapSink::create(&path, &sc, Scheme::U, 1)
                        .expect("a temporary MCAP file can be created"),
                )
            };
            let mut report = crate::bench::run(seconds, &mut make);
            report.peak_rss_mb_short = child_rss(5.0);
            report.peak_rss_mb_long = child_rss(50.0);
            let _ = std::fs::remove_dir_all(&dir);
            if json {
                print_json(&report);
            } else {
                print!("{report}");
            }
        }
        Command::BenchRss { seconds } => {
            let sc = crate::bench::scenario(seconds);
            let path = std::env::temp_dir().join(format!("armlab-rss-{}.mcap", std::process::id()));
            run_one(&sc, Scheme::U, Some(&path), 1)?;
            let _ = std::fs::remove_file(&path);
            println!("{}", peak_rss_mb().unwrap_or(f64::NAN));
        }
        Command::Robustness { dir, set, json } => {
            let scenarios = load_suite(&dir, &set)?;
            let rows = experiment::robustness(&scenarios);
            if json {
                print_json(&rows);
            } else {
                print!("{}", report::robustness_table(&rows));
            }
        }
    }
    Ok(())
}

/// This process's peak resident set size (VmHWM), in MB, where /proc tells it.
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Peak RSS of a child `armlab bench-rss` making a logged run of `seconds`, in MB.
fn child_rss(seconds: f64) -> Option<f64> {
    let exe = std::env::current_exe().ok()?;
    let out = std::process::Command::new(exe)
        .args(["bench-rss", &format!("{seconds}")])
        .output()
        .ok()?;
    String::from_utf8_lossy(&out.stdout).trim().parse().ok()
}

/// Every scenario file in a folder, sorted by name.
pub fn load_suite(dir: &Path, overrides: &[String]) -> Result<Vec<Scenario>, CliError> {
    let entries = std::fs::read_dir(dir).map_err(|e| {
        CliError::Input(format!(
            "{}: cannot read the suite folder: {e}",
            dir.display()
        ))
    })?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(CliError::Input(format!(
            "{}: no scenario files (*.toml)",
            dir.display()
        )));
    }
    files
        .iter()
        .map(|f| Scenario::load(f, overrides).map_err(CliError::from))
        .collect()
}
