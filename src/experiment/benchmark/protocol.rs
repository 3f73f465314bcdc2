//! The protocol file (`benchmarks/v1.toml`): what every entry of a benchmark version runs, how
//! its runs are scored and how its margins are searched, fixed per version and identified by a
//! hash of everything that decides a result.

use crate::error::{Error, Result};
use crate::registry::Registry;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// A protocol file, as written. Unknown keys are refused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProtocolFile {
    /// The benchmark's name (`armlab-v1`).
    pub name: String,
    /// Its version: every change to what this file fixes is a new version.
    pub version: u32,
    /// Seeds of every scenario (each varies the network's start and the sensor noise).
    pub seeds: Vec<u64>,
    /// Every scenario runs this long, in s.
    pub duration_s: f64,
    /// The suites, in the order tables list them.
    pub suites: Vec<SuiteFile>,
    /// The entries every benchmark run has besides the ones it is given.
    #[serde(default)]
    pub entries: EntriesFile,
    /// How runs are scored and aggregated.
    pub score: ScoreFile,
    /// How margins are searched.
    pub margins: MarginsFile,
    /// The fixed reference set behind the regret.
    pub reference: ReferenceSet,
    /// The subset that `--quick` runs.
    pub quick: QuickFile,
}

/// `[[suites]]`: a folder of scenarios.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteFile {
    /// The suite's name in tables.
    pub name: String,
    /// The folder, relative to the protocol file.
    pub dir: PathBuf,
    /// Scenarios of the folder left out, by name (each with its reason in the protocol file).
    #[serde(default)]
    pub exclude: Vec<String>,
}

/// `[entries]`: the reference entries.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EntriesFile {
    /// Every built-in controller at its shipped rates.
    #[serde(default = "yes")]
    pub builtin: bool,
    /// Shipped configurations, `CONTROLLER@FILE` (a fragment relative to the protocol file).
    #[serde(default)]
    pub configurations: Vec<String>,
}

impl Default for EntriesFile {
    fn default() -> Self {
        Self {
            builtin: true,
            configurations: Vec::new(),
        }
    }
}

fn yes() -> bool {
    true
}

/// `[score]`: the normalised score and its aggregates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScoreFile {
    /// The aggregate that ranks the entries: `mean`, `iqm` or `median` of the normalised score.
    pub primary: Aggregate,
    /// The floor of the regret, in m: ε = max(floor_m, floor_ct_fraction · e_ct).
    pub floor_m: f64,
    /// The floor as a fraction of ct's late error on the scenario.
    pub floor_ct_fraction: f64,
    /// Decades of regret from a score of 1 to a score of 0: s = 1 − log10(R)/span.
    pub span_decades: f64,
    /// Bootstrap resamples of every confidence interval.
    pub bootstrap_samples: usize,
    /// Seed of the bootstrap.
    pub bootstrap_seed: u64,
    /// Coverage of the confidence intervals.
    pub confidence: f64,
}

/// An aggregate of normalised scores over runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Aggregate {
    /// The mean.
    Mean,
    /// The interquartile mean: the mean of the middle half.
    Iqm,
    /// The median.
    Median,
}

/// `[margins]`: the searches for the edges where an entry stops working.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarginsFile {
    /// The seeds margins are searched on.
    pub seeds: Vec<u64>,
    /// The margin on the effective step: a factor k on it.
    pub step: SearchFile,
    /// The delay margin: extra actuation delay, in s (searched in whole physics steps).
    pub delay: SearchFile,
    /// The scenarios the effect margins start from, relative to the protocol file.
    pub effect_bases: Vec<PathBuf>,
    /// The effect families and their searches, by name.
    pub effects: std::collections::BTreeMap<String, SearchFile>,
}

/// One edge search: from the scenario as it is, up by `grow` from `start` until it fails or
/// passes `hi`, then bisection to `tolerance`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchFile {
    /// The first magnitude above the scenario's own.
    pub start: f64,
    /// The largest magnitude probed.
    pub hi: f64,
    /// The factor between probes on the way up.
    pub grow: f64,
    /// Bisection stops when the bracket is at most this factor wide.
    pub tolerance: f64,
    /// Below the scenario's own: the smallest magnitude probed, when the own one fails (the
    /// step search only; 0: none).
    #[serde(default)]
    pub lo: f64,
}

/// `[reference]`: the fixed reference set of the regret.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSet {
    /// The values, relative to the protocol file (`v1/reference.json`).
    pub file: PathBuf,
    /// The controllers of the set; each learning one at every rate of its grid.
    pub controllers: Vec<String>,
    /// Points per decade of each rate's grid.
    pub per_decade: usize,
}

/// `[quick]`: a first look, for CI: a few scenarios and seeds, fewer margins.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuickFile {
    /// The scenarios, as `SUITE/NAME`.
    pub scenarios: Vec<String>,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// The effect families searched.
    pub effects: Vec<String>,
    /// The effect bases, a subset of `margins.effect_bases`.
    pub effect_bases: Vec<PathBuf>,
}

/// One scenario of a protocol, as every entry runs it (before the entry's own settings).
#[derive(Clone, Debug)]
pub struct ProtocolScenario {
    /// Its suite.
    pub suite: String,
    /// Its name.
    pub name: String,
    /// The file.
    pub file: PathBuf,
    /// The scenario, at the protocol's duration.
    pub scenario: Scenario,
}

impl ProtocolScenario {
    /// `SUITE/NAME`.
    pub fn key(&self) -> String {
        format!("{}/{}", self.suite, self.name)
    }
}

/// A protocol, read and checked: its file, its scenarios and its hash.
#[derive(Clone, Debug)]
pub struct Protocol {
    /// The file as written.
    pub file: ProtocolFile,
    /// Where it was read from.
    pub path: PathBuf,
    /// True for the `--quick` subset.
    pub quick: bool,
    /// The scenarios of the suites (the quick subset's for `--quick`), suite by suite.
    pub scenarios: Vec<ProtocolScenario>,
    /// The seeds of every scenario.
    pub seeds: Vec<u64>,
    /// The effect bases.
    pub effect_bases: Vec<ProtocolScenario>,
    /// The effect families searched, with their searches.
    pub effects: Vec<(String, SearchFile)>,
    /// sha256 of what decides the reference values: the seeds, every scenario of the suites as
    /// it runs, and the reference set (its controllers and grid). They are computed under it,
    /// and are stale once it changes.
    pub definition: String,
    /// sha256 of everything that decides a result: this whole file, every scenario and effect
    /// base as every entry starts from it, whether this is the quick subset, and the reference
    /// values.
    pub hash: String,
}

/// The scenario files (`*.toml`) of a suite folder, sorted.
fn suite_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| {
        Error::input(format!(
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
        return Err(Error::input(format!(
            "{}: no scenario files (*.toml)",
            dir.display()
        )));
    }
    Ok(files)
}

/// The overrides every scenario of a protocol runs with.
fn protocol_overrides(file: &ProtocolFile) -> Vec<String> {
    vec![format!("timing.duration_s={:?}", file.duration_s)]
}

/// An error about a key of the protocol file.
fn bad(path: &Path, key: &str, expected: impl std::fmt::Display) -> Error {
    Error::input(format!(
        "{}: key `{key}`: expected {expected}",
        path.display()
    ))
}

/// The effect families armlab knows how to apply (see [`super::effect`]).
pub const EFFECTS: [&str; 5] = [
    "payload_kg",
    "coulomb_nm",
    "noise_rad",
    "mass_error",
    "delay_s",
];

impl Protocol {
    /// Read a protocol file, its suites and effect bases (checked by `registry`), in full or
    /// as its quick subset.
    pub fn load(path: &Path, registry: &Registry, quick: bool) -> Result<Self> {
        let text =
            crate::input::read_text(path, crate::input::MAX_TEXT_BYTES, "a benchmark protocol")?;
        let file: ProtocolFile = toml::from_str(&text).map_err(|e: toml::de::Error| {
            Error::input(format!("{}: {}", path.display(), e.message().trim()))
        })?;
        file.check(path)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let overrides = protocol_overrides(&file);
        let mut scenarios = Vec::new();
        for s in &file.suites {
            let d = dir.join(&s.dir);
            let all = suite_files(&d)?
                .into_iter()
                .map(|f| Ok((registry.load(&f, &overrides)?, f)))
                .collect::<Result<Vec<_>>>()?;
            for x in &s.exclude {
                if !all.iter().any(|(sc, _)| &sc.name == x) {
                    return Err(bad(
                        path,
                        &format!("suites.{}.exclude", s.name),
                        format!("names of scenarios in {}, got {x:?}", d.display()),
                    ));
                }
            }
            for (sc, f) in all
                .into_iter()
                .filter(|(sc, _)| !s.exclude.contains(&sc.name))
            {
                scenarios.push(ProtocolScenario {
                    suite: s.name.clone(),
                    file: f,
                    name: sc.name.clone(),
                    scenario: sc,
                });
            }
        }
        let mut bases = Vec::new();
        for b in &file.margins.effect_bases {
            let f = dir.join(b);
            let sc = registry.load(&f, &overrides)?;
            bases.push(ProtocolScenario {
                suite: "base".into(),
                name: sc.name.clone(),
                file: f,
                scenario: sc,
            });
        }
        let definition = definition_hash(&file, &scenarios);
        let whole = whole_hash(&file, &scenarios, &bases);
        let mut effects: Vec<(String, SearchFile)> = file
            .margins
            .effects
            .iter()
            .map(|(k, v)| (k.clone(), *v))
            .collect();
        let mut seeds = file.seeds.clone();
        if quick {
            let q = &file.quick;
            for key in &q.scenarios {
                if !scenarios.iter().any(|s| &s.key() == key) {
                    return Err(bad(
                        path,
                        "quick.scenarios",
                        format!("SUITE/NAME of a scenario of the suites, got {key:?}"),
                    ));
                }
            }
            scenarios.retain(|s| q.scenarios.contains(&s.key()));
            for b in &q.effect_bases {
                if !file.margins.effect_bases.contains(b) {
                    return Err(bad(
                        path,
                        "quick.effect_bases",
                        format!("a subset of margins.effect_bases, got {}", b.display()),
                    ));
                }
            }
            let keep: Vec<String> = q
                .effect_bases
                .iter()
                .map(|b| dir.join(b).display().to_string())
                .collect();
            bases.retain(|b| keep.contains(&b.file.display().to_string()));
            for e in &q.effects {
                if !file.margins.effects.contains_key(e) {
                    return Err(bad(
                        path,
                        "quick.effects",
                        format!("a family of margins.effects, got {e:?}"),
                    ));
                }
            }
            effects.retain(|(k, _)| q.effects.contains(k));
            seeds = q.seeds.clone();
        }
        // The reference values, not the file's bytes: the build that computed them is recorded
        // there, and the same values from another build are the same protocol.
        let values = std::fs::read_to_string(dir.join(&file.reference.file))
            .ok()
            .and_then(|t| serde_json::from_str::<super::reference::ReferenceFile>(&t).ok())
            .map(|r| serde_json::to_string(&r.scenarios).expect("values serialise"));
        let hash = protocol_hash(&whole, quick, values.as_deref().map(str::as_bytes));
        Ok(Self {
            file,
            path: path.to_path_buf(),
            quick,
            scenarios,
            seeds,
            effect_bases: bases,
            effects,
            definition,
            hash,
        })
    }

    /// The protocol's label: `armlab-v1`, or `armlab-v1 (quick)`.
    pub fn label(&self) -> String {
        if self.quick {
            format!("{} (quick)", self.file.name)
        } else {
            self.file.name.clone()
        }
    }

    /// Where the reference values are.
    pub fn reference_path(&self) -> PathBuf {
        self.path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&self.file.reference.file)
    }

    /// A path of the protocol file resolved against its folder.
    pub fn resolve(&self, rel: &Path) -> PathBuf {
        self.path.parent().unwrap_or(Path::new(".")).join(rel)
    }
}

impl ProtocolFile {
    /// Every value in range, naming the key that is not.
    fn check(&self, path: &Path) -> Result<()> {
        if self.seeds.len() < 5 {
            return Err(bad(
                path,
                "seeds",
                "at least 5 seeds (one seed is an anecdote)",
            ));
        }
        let mut seen = std::collections::BTreeSet::new();
        if let Some(s) = self.seeds.iter().find(|s| !seen.insert(**s)) {
            return Err(bad(path, "seeds", format!("distinct seeds, got {s} twice")));
        }
        if !(self.duration_s > 0.0 && self.duration_s.is_finite()) {
            return Err(bad(path, "duration_s", "a positive duration in s"));
        }
        if self.suites.is_empty() {
            return Err(bad(path, "suites", "at least one suite"));
        }
        let s = &self.score;
        if !(s.floor_m > 0.0 && s.floor_m.is_finite()) {
            return Err(bad(path, "score.floor_m", "a positive floor in m"));
        }
        if !(s.floor_ct_fraction >= 0.0 && s.floor_ct_fraction < 1.0) {
            return Err(bad(path, "score.floor_ct_fraction", "a fraction in [0, 1)"));
        }
        if !(s.span_decades > 0.0 && s.span_decades.is_finite()) {
            return Err(bad(
                path,
                "score.span_decades",
                "a positive number of decades",
            ));
        }
        if !(100..=100_000).contains(&s.bootstrap_samples) {
            return Err(bad(
                path,
                "score.bootstrap_samples",
                "100 to 100 000 resamples",
            ));
        }
        if !(s.confidence > 0.5 && s.confidence < 1.0) {
            return Err(bad(
                path,
                "score.confidence",
                "a coverage in (0.5, 1), e.g. 0.95",
            ));
        }
        let m = &self.margins;
        if m.seeds.is_empty() || m.seeds.iter().any(|x| !self.seeds.contains(x)) {
            return Err(bad(
                path,
                "margins.seeds",
                "one or more of the protocol's seeds",
            ));
        }
        for (key, sf) in [("margins.step", &m.step), ("margins.delay", &m.delay)]
            .into_iter()
            .chain(m.effects.iter().map(|(k, v)| (k.as_str(), v)))
        {
            sf.check(path, key)?;
        }
        if let Some(k) = m.effects.keys().find(|k| !EFFECTS.contains(&k.as_str())) {
            return Err(bad(
                path,
                &format!("margins.effects.{k}"),
                format!("one of the effect families {}", EFFECTS.join(", ")),
            ));
        }
        if !(1..=16).contains(&self.reference.per_decade) {
            return Err(bad(
                path,
                "reference.per_decade",
                "1 to 16 points per decade",
            ));
        }
        if self.quick.seeds.is_empty() || self.quick.scenarios.is_empty() {
            return Err(bad(path, "quick", "at least one scenario and one seed"));
        }
        Ok(())
    }
}

impl SearchFile {
    fn check(&self, path: &Path, key: &str) -> Result<()> {
        let ok = self.start > 0.0
            && self.hi >= self.start
            && self.hi.is_finite()
            && self.grow > 1.0
            && self.grow.is_finite()
            && self.tolerance > 1.0
            && self.tolerance < self.grow
            && self.lo >= 0.0
            && self.lo < self.start;
        if ok {
            Ok(())
        } else {
            Err(bad(
                path,
                key,
                "0 ≤ lo < start ≤ hi (finite), grow > 1 and 1 < tolerance < grow",
            ))
        }
    }
}

/// 16 hex digits of a sha256.
fn hex16(h: Sha256) -> String {
    h.finalize()
        .iter()
        .take(8)
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// sha256 of what decides the reference values: the seeds, the duration, every scenario of the
/// suites as it runs, and the reference set.
fn definition_hash(file: &ProtocolFile, scenarios: &[ProtocolScenario]) -> String {
    let mut h = Sha256::new();
    h.update(
        serde_json::to_string(&(&file.seeds, file.duration_s, &file.reference))
            .expect("a protocol serialises"),
    );
    for s in scenarios {
        h.update(s.key().as_bytes());
        h.update(s.scenario.to_toml().as_bytes());
    }
    hex16(h)
}

/// sha256 of the whole protocol file as parsed and of every scenario and effect base as every
/// entry starts from it.
fn whole_hash(
    file: &ProtocolFile,
    scenarios: &[ProtocolScenario],
    bases: &[ProtocolScenario],
) -> String {
    let mut h = Sha256::new();
    h.update(serde_json::to_string(file).expect("a protocol serialises"));
    for s in scenarios.iter().chain(bases) {
        h.update(s.key().as_bytes());
        h.update(s.scenario.to_toml().as_bytes());
    }
    hex16(h)
}

/// sha256 of the whole protocol, the quick flag and the reference values.
fn protocol_hash(whole: &str, quick: bool, reference: Option<&[u8]>) -> String {
    let mut h = Sha256::new();
    h.update(whole.as_bytes());
    h.update([quick as u8]);
    h.update(reference.unwrap_or(b"no reference"));
    hex16(h)
}
