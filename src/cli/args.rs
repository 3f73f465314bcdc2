//! Arguments: the clap types, parsed before anything runs.

use crate::error::Result;
use crate::registry::Registry;
use crate::scenario::{PAPER_NAME, PAPER_TOML, Scenario};
use clap::{Parser, Subcommand};
use std::net::SocketAddr;
use std::path::PathBuf;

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

/// How `run` and `compare` write their MCAP logs.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct LogArgs {
    /// Log every Nth control instant.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub log_every: u64,
    /// Flush each log to the operating system at least every S simulated seconds (a killed run
    /// loses at most that much).
    #[arg(long, default_value_t = 1.0, value_parser = parse_flush)]
    pub flush_every: f64,
}

impl LogArgs {
    /// The log options these arguments give.
    pub fn options(&self) -> crate::log::LogOptions {
        crate::log::LogOptions {
            log_every: self.log_every as usize,
            flush_every_s: self.flush_every,
        }
    }
}

/// Options of `armlab run` that serve the run live to a viewer.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct LiveArgs {
    /// Serve the run live over the Foxglove WebSocket protocol on ADDR (default
    /// 127.0.0.1:8765; port 0 picks a free one), with the topics and schemas of the log. After
    /// the run the server stays up until Ctrl-C. Put the scenario file before --live.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = crate::log::live::DEFAULT_ADDR)]
    pub live: Option<SocketAddr>,
    /// With --live: simulated seconds per wall-clock second (1 is real time, 0 as fast as
    /// possible).
    #[arg(long, value_name = "X", default_value_t = 1.0, value_parser = parse_speed,
          requires = "live")]
    pub live_speed: f64,
    /// With --live: start the run only once a viewer has subscribed.
    #[arg(long, requires = "live")]
    pub live_wait: bool,
}

fn parse_speed(s: &str) -> Result<f64, String> {
    let min = crate::log::live::MIN_SPEED;
    match s.trim().parse::<f64>() {
        Ok(x) if x == 0.0 || (x.is_finite() && x >= min) => Ok(x),
        _ => Err(format!(
            "expected 0 (as fast as possible) or a number ≥ {min} (1 = real time), got {s:?}"
        )),
    }
}

impl ScenarioArgs {
    /// The name the scenario goes by in messages.
    pub fn file_name(&self) -> String {
        match &self.scenario {
            Some(p) => p.display().to_string(),
            None => PAPER_NAME.to_string(),
        }
    }

    /// Load, override and validate the scenario; `registry` checks its controller tables.
    pub fn load(&self, registry: &Registry) -> Result<Scenario> {
        match &self.scenario {
            Some(p) => registry.load(p, &self.set),
            None => registry.parse(PAPER_TOML, PAPER_NAME, &self.set),
        }
    }
}

/// How many runs share one rapier world, for the commands that make many.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct BatchArgs {
    /// Runs sharing one rapier world per thread (1: a world per run); results are identical for any value.
    #[arg(long = "batch", value_name = "B", default_value_t = crate::experiment::batch::DEFAULT_BATCH as u64, value_parser = clap::value_parser!(u64).range(1..))]
    pub batch: u64,
}

/// The margins scan's grid.
#[derive(clap::Args, Clone, Copy, Debug)]
pub struct GridArgs {
    /// Points per decade of each learning rate's scan grid (a coarser grid is faster; regret is
    /// then measured against the best of that grid).
    #[arg(long, value_name = "N", default_value_t = 4, value_parser = clap::value_parser!(u64).range(1..=32))]
    pub per_decade: u64,
}

impl GridArgs {
    /// The scan's settings.
    pub fn options(&self) -> crate::experiment::margins::MarginOptions {
        crate::experiment::margins::MarginOptions {
            per_decade: self.per_decade as usize,
            ..Default::default()
        }
    }
}

impl BatchArgs {
    /// The batch size, B.
    pub fn size(&self) -> usize {
        self.batch as usize
    }
}

/// Settings applied to every scenario of a suite: a file's first, then single keys.
#[derive(clap::Args, Debug, Clone)]
pub struct SuiteOverrides {
    /// Apply this file's settings (all but `base` and `name`) to every scenario first, e.g.
    /// tuned rates or a robust law: --with scenarios/tuned_robust.toml
    #[arg(long)]
    pub with: Option<PathBuf>,
    /// Override a key in every scenario of the suite: --set controller.nn.eta.u=0.1
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl SuiteOverrides {
    /// `--with FILE` and `--set` as one override list, the file's first.
    pub fn resolve(&self) -> Result<Vec<String>> {
        let mut out = match &self.with {
            Some(f) => crate::scenario::load::overrides_from(f)?,
            None => Vec::new(),
        };
        out.extend(self.set.iter().cloned());
        Ok(out)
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
        /// Controller: ct, tau, force, u, xd, oracle, adaptive, lewis or any other registered
        /// one (`armlab controllers` lists them; default: the scenario's).
        #[arg(long = "controller", visible_alias = "scheme", value_name = "NAME")]
        controller: Option<String>,
        /// Write the MCAP log here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// How the log is written.
        #[command(flatten)]
        log: LogArgs,
        /// Print the summary as one JSON object.
        #[arg(long)]
        json: bool,
        /// Serving the run live.
        #[command(flatten)]
        live: LiveArgs,
    },
    /// Run every controller on the same scenario and print the table.
    Compare {
        /// The scenario.
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Controllers to run, in this order (default: every registered controller).
        #[arg(
            long = "controllers",
            visible_alias = "schemes",
            value_delimiter = ',',
            value_name = "NAMES"
        )]
        controllers: Vec<String>,
        /// Write one MCAP log per controller into this directory.
        #[arg(long)]
        out_dir: Option<PathBuf>,
        /// How the logs are written.
        #[command(flatten)]
        log: LogArgs,
        /// Runs sharing a rapier world.
        #[command(flatten)]
        batch: BatchArgs,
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
    /// Rewrite every readable message of an unfinished log (a killed run) into a valid MCAP file.
    Recover {
        /// The unfinished log (often a killed run's `NAME.mcap.<pid>.<n>.partial`).
        broken: PathBuf,
        /// The valid log to write.
        fixed: PathBuf,
        /// Print what was kept as JSON.
        #[arg(long)]
        json: bool,
    },
    /// List the registered controllers: name, what it is, its scenario table and learning rate.
    Controllers {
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
    /// Run a sweep file: axes over scenario keys and controllers, in parallel.
    Sweep {
        /// The sweep file.
        file: PathBuf,
        /// Worker threads (default: all cores; at most 1024).
        #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u16).range(0..=1024))]
        threads: u16,
        /// Runs sharing a rapier world.
        #[command(flatten)]
        batch: BatchArgs,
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
        /// Write no MCAP logs (for `docs/figures`, which keeps only the figures and the report).
        #[arg(long)]
        no_logs: bool,
        /// Controllers to run, in this order (default: every registered controller).
        #[arg(
            long = "controllers",
            visible_alias = "schemes",
            value_delimiter = ',',
            value_name = "NAMES"
        )]
        controllers: Vec<String>,
        /// Also scan the stability margins of this suite (e.g. scenarios/robustness) and add their
        /// heatmap to the report; takes minutes.
        #[arg(long)]
        margins: Option<PathBuf>,
        /// Instead of the figures: rewrite every results table marked in the Markdown pages
        /// under this folder (e.g. docs/book/src) from the armlab command its marker names.
        #[arg(long, value_name = "DIR", conflicts_with_all = ["margins", "no_logs", "schemes"])]
        tables: Option<PathBuf>,
        /// With --tables: compare the tables instead of rewriting them; fail naming each stale one.
        #[arg(long, requires = "tables")]
        check: bool,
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
        /// Wall-clock budget of the budgeted measurements, in s (the sweeps and the margins
        /// workload have fixed sizes and add about 10 s).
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
    /// The working interval of every learning controller's rate (η, γ, f or a user's) on every
    /// scenario of a suite, and its margin.
    Margins(MarginsArgs),
    /// Choose one learning rate per learning controller (the NN schemes, adaptive, lewis and any
    /// other with a rate) for a whole suite, with a margin to the stability edge.
    Tune(TuneArgs),
    /// Run the robustness suite for every controller and print the matrix.
    Robustness(RobustnessArgs),
    /// Run a benchmark protocol (benchmarks/v1.toml): every entry on every scenario, seed and
    /// margin, scored against its reference set; writes the leaderboard (JSON, Markdown, HTML).
    Benchmark(BenchmarkArgs),
    /// Merge the shards of a benchmark (`benchmark --shard i/n`) into the whole leaderboard.
    BenchmarkMerge {
        /// The shards' files (benchmark-shard-I-of-N.json) or the folders holding them.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// Write results.json, leaderboard.md and leaderboard.html here.
        #[arg(long)]
        out_dir: Option<PathBuf>,
        /// Print the results as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Train Neural-Fly's basis from a recipe (bases/NAME.toml) on armlab's own runs over
    /// randomised conditions, bit for bit the same on every run.
    TrainBasis(TrainBasisArgs),
}

/// The arguments of `armlab train-basis`.
#[derive(clap::Args, Debug)]
pub struct TrainBasisArgs {
    /// The recipe file (TOML).
    pub recipe: PathBuf,
    /// Write the basis here (default: the recipe's path with `.json`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The arguments of `armlab benchmark`.
#[derive(clap::Args, Debug)]
pub struct BenchmarkArgs {
    /// The protocol file.
    #[arg(default_value = "benchmarks/v1.toml")]
    pub protocol: PathBuf,
    /// Run the protocol's quick subset (a first look, for CI; not comparable with the whole).
    #[arg(long)]
    pub quick: bool,
    /// An entry beside the protocol's: a registered controller's name (at its shipped rates),
    /// or NAME@FRAGMENT.toml (with a scenario fragment's settings applied to every scenario).
    #[arg(long = "entry", value_name = "NAME[@FILE]")]
    pub entries: Vec<String>,
    /// Run only the i-th of n parts, as i/n (0-based); `benchmark-merge` joins the parts.
    #[arg(long, value_parser = parse_shard)]
    pub shard: Option<(usize, usize)>,
    /// Where to write the results (a shard's file, or results.json, leaderboard.md and
    /// leaderboard.html).
    #[arg(long)]
    pub out_dir: Option<PathBuf>,
    /// Compute the protocol's reference values instead (every reference controller at every
    /// rate of its grid), into the file the protocol names.
    #[arg(long, conflicts_with_all = ["quick", "entries", "shard"])]
    pub reference_set: bool,
    /// Runs sharing a rapier world.
    #[command(flatten)]
    pub batch: BatchArgs,
    /// Print the results as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The arguments of `armlab margins`.
#[derive(clap::Args, Debug)]
pub struct MarginsArgs {
    /// Folder of scenarios.
    #[arg(long, default_value = super::suite::DEFAULT_SUITE)]
    pub dir: PathBuf,
    /// Controllers to scan (default: every one that learns: the four NN schemes, adaptive,
    /// lewis, and any other registered controller with a learning rate).
    #[arg(
        long = "controllers",
        visible_alias = "schemes",
        value_delimiter = ',',
        value_name = "NAMES"
    )]
    pub controllers: Vec<String>,
    /// Settings for every scenario of the suite.
    #[command(flatten)]
    pub suite_set: SuiteOverrides,
    /// Write margins.json and the heatmap (SVG and PNG) here.
    #[arg(long)]
    pub out_dir: Option<PathBuf>,
    /// Runs sharing a rapier world.
    #[command(flatten)]
    pub batch: BatchArgs,
    /// The scan's grid.
    #[command(flatten)]
    pub grid: GridArgs,
    /// The controller whose late error a rate must beat to work, run on each scenario at its own
    /// settings (any registered controller).
    #[arg(long, value_name = "NAME", default_value = "ct")]
    pub baseline: String,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// The arguments of `armlab tune`.
#[derive(clap::Args, Debug)]
pub struct TuneArgs {
    /// Folder of scenarios.
    pub suite: PathBuf,
    /// What to minimise over the suite: the worst or the median late-error ratio to ct, or
    /// the worst regret against each scenario's best rate (`worst`, `median` or `regret`).
    #[arg(long, default_value = "worst")]
    pub objective: crate::experiment::tune::Objective,
    /// The margin to the stability edge every chosen η must keep in every scenario: a factor
    /// (the nearest edge of the working interval is at least this many times η away).
    #[arg(long, default_value_t = 2.0, value_parser = parse_factor)]
    pub min_margin: f64,
    /// Controllers to tune (default: every one that learns).
    #[arg(
        long = "controllers",
        visible_alias = "schemes",
        value_delimiter = ',',
        value_name = "NAMES"
    )]
    pub controllers: Vec<String>,
    /// Settings for every scenario of the suite.
    #[command(flatten)]
    pub suite_set: SuiteOverrides,
    /// Write the choice as a scenario fragment that `base =` can use.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The `base` the fragment names, relative to where it is written (default: the file the
    /// suite's first scenario starts from, as a path from the fragment's folder).
    #[arg(long)]
    pub base: Option<String>,
    /// Runs sharing a rapier world.
    #[command(flatten)]
    pub batch: BatchArgs,
    /// The scan's grid.
    #[command(flatten)]
    pub grid: GridArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// The arguments of `armlab robustness`.
#[derive(clap::Args, Debug)]
pub struct RobustnessArgs {
    /// Folder of robustness scenarios.
    #[arg(long, default_value = super::suite::DEFAULT_SUITE)]
    pub dir: PathBuf,
    /// Controllers to run, in this order (default: every registered controller).
    #[arg(
        long = "controllers",
        visible_alias = "schemes",
        value_delimiter = ',',
        value_name = "NAMES"
    )]
    pub controllers: Vec<String>,
    /// Settings for every scenario of the suite.
    #[command(flatten)]
    pub suite_set: SuiteOverrides,
    /// Runs sharing a rapier world.
    #[command(flatten)]
    pub batch: BatchArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

fn parse_flush(s: &str) -> Result<f64, String> {
    let min = crate::log::writer::MIN_FLUSH_EVERY_S;
    match s.trim().parse::<f64>() {
        Ok(x) if x >= min && x.is_finite() => Ok(x),
        _ => Err(format!(
            "expected a number of simulated seconds of at least {min} (one physics step), got {s}"
        )),
    }
}

fn parse_factor(s: &str) -> Result<f64, String> {
    let bad = || {
        format!(
            "expected a positive factor (a margin of 2 keeps η within half of the edge), got {s}"
        )
    };
    s.trim()
        .parse::<f64>()
        .map_err(|_| bad())
        .and_then(|x| check_factor(x).map_err(|_| bad()))
}

pub use crate::experiment::tune::check_factor;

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
