//! Sweeps: a base scenario, axes over any scenario key and over controllers, run in parallel.
//!
//! A sweep file names a base scenario and axes. Each axis is either a grid of listed values or N
//! seeded random draws from a range. Cases are the product of the axes and the controllers, numbered
//! in a fixed order, so results do not depend on the number of threads, and `--shard i/n` picks
//! the cases whose number is i modulo n. Shards merge back into exactly the whole sweep's table.

use super::{Case, CaseSinks, Parallel, run_many};
use crate::control::ControllerId;
use crate::error::{Error, Result};
use crate::registry::{ControllerSpec, Registry};
use crate::scenario::Scenario;
use crate::sim::Summary;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

mod shards;
pub use shards::{merge, read};

/// N seeded random draws from a range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomAxis {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Number of draws.
    pub count: usize,
    /// Draw uniformly in log space (for scales such as η).
    #[serde(default)]
    pub log: bool,
    /// Round each draw to a whole number (for seeds and counts).
    #[serde(default)]
    pub integer: bool,
}

/// One axis of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// The dotted scenario key, as for `--set`; `{controller}` (or its old spelling `{scheme}`)
    /// is replaced by the case's controller,
    /// and such an axis applies only to controllers whose own table holds the key. [`RATE_KEY`]
    /// sets each controller's own learning rate ([`ControllerSpec::set_rate`]: η for an NN scheme,
    /// γ for `adaptive`, f with g in proportion for `lewis`), and leaves controllers without one
    /// (`ct`, `oracle`) unchanged.
    pub key: String,
    /// The listed values (TOML values: numbers, strings, arrays).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<toml::Value>>,
    /// Random draws instead of listed values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub random: Option<RandomAxis>,
}

/// A sweep file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// Name of the sweep (default: the file stem).
    #[serde(default)]
    pub name: Option<String>,
    /// The base scenario, relative to the sweep file.
    pub base: String,
    /// Seed of the random axes.
    #[serde(default)]
    pub seed: u64,
    /// Controllers to run every point with, by name (default: every registered controller); the
    /// key `schemes`, its old name, is read too.
    #[serde(default, alias = "schemes", skip_serializing_if = "Option::is_none")]
    pub controllers: Option<Vec<String>>,
    /// Overrides applied to every case, as `key=value`.
    #[serde(default)]
    pub set: Vec<String>,
    /// The axes.
    #[serde(default)]
    pub axes: Vec<Axis>,
    /// Most cases the sweep may have: 100 000 cases is about half an hour on a 2-core laptop
    /// and 50 MB of results; a bigger product of axes is more likely a typo. Raise it here.
    #[serde(default = "default_max_cases")]
    pub max_cases: usize,
}

fn default_max_cases() -> usize {
    100_000
}

/// One case: a controller and a value on every axis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepCase {
    /// Position in the whole sweep.
    pub index: usize,
    /// The controller (read also from its old key, `scheme`).
    #[serde(alias = "scheme")]
    pub controller: ControllerId,
    /// (axis key as given, value as TOML text), one per axis.
    pub values: Vec<(String, String)>,
}

/// A case and its result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    /// The case.
    pub case: SweepCase,
    /// Its run summary.
    pub summary: Summary,
}

/// What a sweep (or one shard of it) produced; written as `sweep.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepOutput {
    /// Sweep name.
    pub name: String,
    /// A SHA-256 of what was swept: the sweep file's text, every case's controller and resolved
    /// scenario, and the armlab version. Shards merge only when theirs are equal.
    pub fingerprint: String,
    /// Which shard this is, as (i, n): the cases whose index is i mod n. (0, 1) is the whole.
    pub shard: (usize, usize),
    /// Number of cases in the whole sweep.
    pub total_cases: usize,
    /// The axis keys, in order.
    pub axes: Vec<String>,
    /// Results of the cases run here, by case index.
    pub results: Vec<CaseResult>,
}

/// A loaded, validated sweep: every case's scenario is built before anything runs.
pub struct Sweep {
    /// Name.
    pub name: String,
    /// What was swept, hashed (see [`SweepOutput::fingerprint`]).
    pub fingerprint: String,
    /// Axis keys.
    pub axes: Vec<String>,
    /// Every case with its scenario and controller.
    pub cases: Vec<SweepItem>,
}

/// One case of a sweep, its scenario and its controller.
pub type SweepItem = (SweepCase, Scenario, Arc<ControllerSpec>);

/// A value as TOML text (strings keep their quotes), which `--set` parses back exactly.
fn value_text(v: &toml::Value) -> String {
    v.to_string()
}

/// The values of axis `i` as TOML texts: the listed ones, or seeded random draws.
fn axis_values(axis: &Axis, i: usize, seed: u64, max: usize, file: &str) -> Result<Vec<String>> {
    match (&axis.values, &axis.random) {
        (Some(v), None) if !v.is_empty() => Ok(v.iter().map(value_text).collect()),
        (None, Some(r)) if r.count > max => Err(Error::input(format!(
            "{file}: axes[{i}] (`{}`): expected at most max_cases = {max} random draws, got {}",
            axis.key, r.count
        ))),
        (None, Some(r)) if r.count > 0 && r.min <= r.max && (!r.log || r.min > 0.0) => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(i as u64 * 0x9e37_79b9));
            Ok((0..r.count)
                .map(|_| {
                    let u: f64 = rng.r#gen();
                    let x = if r.log {
                        (r.min.ln() + u * (r.max.ln() - r.min.ln())).exp()
                    } else {
                        r.min + u * (r.max - r.min)
                    };
                    if r.integer {
                        format!("{}", x.round() as i64)
                    } else {
                        format!("{x:?}")
                    }
                })
                .collect())
        }
        _ => Err(Error::input(format!(
            "{file}: axes[{i}] (`{}`): expected either a non-empty `values` list or `random = {{ min, max, count }}` with min ≤ max (and min > 0 with log = true)",
            axis.key
        ))),
    }
}

/// The Cartesian product of the axes' values, last axis fastest.
fn product(axis_values: &[Vec<String>]) -> Vec<Vec<String>> {
    let mut points: Vec<Vec<String>> = vec![Vec::new()];
    for vals in axis_values {
        points = points
            .into_iter()
            .flat_map(|p| {
                vals.iter().map(move |v| {
                    let mut q = p.clone();
                    q.push(v.clone());
                    q
                })
            })
            .collect();
    }
    points
}

/// The overrides of one case: the sweep's fixed ones, the controller, and the point's axis
/// values, with the learning rate of [`RATE_KEY`] apart (it is set on the loaded scenario).
fn case_overrides(
    spec: &SweepFile,
    point: &[String],
    c: &ControllerSpec,
) -> (Vec<String>, Option<String>) {
    let mut overrides = spec.set.clone();
    overrides.push(format!("controller.scheme=\"{}\"", c.name()));
    let mut rate = None;
    for (a, v) in spec.axes.iter().zip(point) {
        if is_rate_key(&a.key) {
            rate = Some(v.clone());
            continue;
        }
        let key = a
            .key
            .replace(CONTROLLER_PLACEHOLDER, c.name())
            .replace("{scheme}", c.name());
        // A per-controller key applies to the controllers whose own table holds it.
        if key != a.key
            && !c
                .table()
                .is_some_and(|t| key.starts_with(&format!("{}.", t.path())))
        {
            continue;
        }
        overrides.push(format!("{key}={v}"));
    }
    (overrides, rate)
}

/// The placeholder of an axis key replaced by each case's controller (`{scheme}`, its old
/// spelling, works too).
pub const CONTROLLER_PLACEHOLDER: &str = "{controller}";

/// The axis key that sets each case's own learning rate ([`ControllerSpec::set_rate`]); its
/// spelling is the NN schemes' η table's, kept so that every sweep file keeps working.
pub const RATE_KEY: &str = "controller.nn.eta.{scheme}";

/// True for [`RATE_KEY`], also spelt with the placeholder [`CONTROLLER_PLACEHOLDER`].
fn is_rate_key(key: &str) -> bool {
    key == RATE_KEY || key.replace(CONTROLLER_PLACEHOLDER, "{scheme}") == RATE_KEY
}

/// The scenario of one case: the base file with the case's overrides, and its learning rate.
fn case_scenario(
    registry: &Registry,
    base: &Path,
    (overrides, rate): (Vec<String>, Option<String>),
    c: &ControllerSpec,
) -> Result<Scenario> {
    let mut sc = registry.load(base, &overrides)?;
    if let (Some(v), true) = (rate, c.learns()) {
        let x = v
            .parse::<toml::Value>()
            .ok()
            .or_else(|| format!("v = {v}").parse::<toml::Table>().ok()?.remove("v"))
            .and_then(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)))
            .ok_or_else(|| {
                Error::input(format!("axis `{RATE_KEY}`: expected a number, got {v}"))
            })?;
        c.set_rate(&mut sc, x);
        c.check(&sc).map_err(|b| sc.refuse(&b))?;
    }
    Ok(sc)
}

impl Sweep {
    /// Read a sweep file and build every case's scenario, the controllers named from `registry`;
    /// any bad case fails the whole sweep.
    pub fn load(path: &Path, registry: &Registry) -> Result<Self> {
        let file = path.display().to_string();
        let text = crate::input::read_text(path, crate::input::MAX_TEXT_BYTES, "a sweep file")?;
        let spec: SweepFile = toml::from_str(&text)
            .map_err(|e| Error::input(format!("{file}: {}", e.to_string().trim())))?;
        let base: PathBuf = path.parent().unwrap_or(Path::new(".")).join(&spec.base);
        let name = spec.name.clone().unwrap_or_else(|| {
            path.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "sweep".into())
        });
        let values: Vec<Vec<String>> = spec
            .axes
            .iter()
            .enumerate()
            .map(|(i, axis)| axis_values(axis, i, spec.seed, spec.max_cases, &file))
            .collect::<Result<_>>()?;
        // Errors name the key as the file spells it (`schemes` is its old name).
        let key = match toml::from_str::<toml::Table>(&text) {
            Ok(t) if t.contains_key("schemes") => "schemes",
            _ => "controllers",
        };
        let controllers = match &spec.controllers {
            None => registry.all().to_vec(),
            Some(names) if names.is_empty() => {
                return Err(Error::input(format!(
                    "{file}: key `{key}`: expected at least one controller"
                )));
            }
            Some(names) => registry
                .pick(names)
                .map_err(|e| Error::input(format!("{file}: key `{key}`: {e}")))?,
        };
        let count = values
            .iter()
            .map(|v| v.len())
            .chain([controllers.len()])
            .try_fold(1usize, |a, n| a.checked_mul(n))
            .filter(|&n| n <= spec.max_cases);
        if count.is_none() {
            return Err(Error::input(format!(
                "{file}: key `max_cases`: expected at most {} cases (the product of the axes and the controllers is larger; raise max_cases if you mean it)",
                spec.max_cases
            )));
        }
        // Controllers innermost.
        let mut cases = Vec::new();
        for point in &product(&values) {
            for c in &controllers {
                let index = cases.len();
                let values: Vec<(String, String)> = spec
                    .axes
                    .iter()
                    .zip(point)
                    .map(|(a, v)| (a.key.clone(), v.clone()))
                    .collect();
                let overrides = case_overrides(&spec, point, c);
                let sc = case_scenario(registry, &base, overrides, c).map_err(|e| {
                    Error::input(format!(
                        "{file}: case {index} ({}, {values:?}): {e}",
                        c.name()
                    ))
                })?;
                cases.push((
                    SweepCase {
                        index,
                        controller: c.id(),
                        values,
                    },
                    sc,
                    c.clone(),
                ));
            }
        }
        if let Some((first, _, _)) = cases.first() {
            let n = cases[0].1.links();
            if let Some((c, sc, _)) = cases.iter().find(|(_, sc, _)| sc.links() != n) {
                return Err(Error::input(format!(
                    "{file}: case {} ({:?}): an arm of {} links, but case {} has {n}: one sweep runs one number of links (an axis over arm.lengths_m that changes N belongs in two sweeps)",
                    c.index,
                    c.values,
                    sc.links(),
                    first.index
                )));
            }
        }
        Ok(Self {
            name,
            fingerprint: fingerprint(&text, &cases),
            axes: spec.axes.iter().map(|a| a.key.clone()).collect(),
            cases,
        })
    }

    /// The cases of shard `shard` of `shards` (0-based): those whose index is `shard` mod `shards`.
    pub fn shard(&self, shard: usize, shards: usize) -> Vec<&SweepItem> {
        self.cases
            .iter()
            .filter(|(c, _, _)| c.index % shards.max(1) == shard)
            .collect()
    }

    /// The number of links of every case's arm (one sweep has one; 2 for an empty sweep).
    pub fn links(&self) -> usize {
        self.cases
            .first()
            .map_or(crate::scenario::LINKS, |(_, sc, _)| sc.links())
    }

    /// Run the cases of shard `shard` of `shards` in parallel, each with the sinks `make` builds
    /// for it (an MCAP log per case, say), in the same pass; N is [`Sweep::links`].
    pub fn run_with<const N: usize, S: CaseSinks<N>>(
        &self,
        shard: usize,
        shards: usize,
        par: Parallel<'_>,
        make: impl Fn(&SweepCase, &Scenario) -> anyhow::Result<S> + Sync,
    ) -> Result<SweepOutput> {
        let mine = self.shard(shard, shards);
        let cases: Vec<Case> = mine.iter().map(|(_, sc, c)| Case::new(sc, c)).collect();
        let out = run_many::<N, S, _>(&cases, par, |i| make(&mine[i].0, &mine[i].1))?;
        let mut results = Vec::with_capacity(out.len());
        for (r, (case, _, _)) in out.into_iter().zip(&mine) {
            let Some(r) = r else {
                return Err(Error::interrupted(format!(
                    "case {} did not run",
                    case.index
                )));
            };
            let (outcome, _) = r.map_err(|e| {
                Error::Run(e.context(format!("case {} ({})", case.index, case.controller)))
            })?;
            if outcome.interrupted {
                return Err(Error::interrupted(format!(
                    "case {} was cut short",
                    case.index
                )));
            }
            results.push(CaseResult {
                case: case.clone(),
                summary: outcome.summary,
            });
        }
        Ok(SweepOutput {
            name: self.name.clone(),
            fingerprint: self.fingerprint.clone(),
            shard: (shard, shards.max(1)),
            total_cases: self.cases.len(),
            axes: self.axes.clone(),
            results,
        })
    }

    /// Run the cases of shard `shard` of `shards` without sinks.
    pub fn run(&self, shard: usize, shards: usize, par: Parallel<'_>) -> Result<SweepOutput> {
        crate::with_links!(self.links(), |N| self.run_with::<N, ()>(
            shard,
            shards,
            par,
            |_, _| Ok(())
        ))
    }
}

/// The SHA-256 of a sweep: its file's text, the armlab version, and every case's index, controller
/// and resolved scenario.
fn fingerprint(text: &str, cases: &[SweepItem]) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    h.update([0]);
    h.update(text.as_bytes());
    for (c, sc, _) in cases {
        h.update([0]);
        h.update(format!("{} {}\n", c.index, c.controller).as_bytes());
        h.update(sc.to_toml().as_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

pub(crate) fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    // Nearest-rank on the sorted values: deterministic and exact for small samples.
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// Per-controller aggregate of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ControllerAggregate {
    /// The controller.
    pub controller: ControllerId,
    /// Cases run.
    pub cases: usize,
    /// Median late RMS error over the cases that did not diverge, in m.
    pub median_late_m: f64,
    /// 95th-percentile late RMS error over the cases that did not diverge, in m.
    pub p95_late_m: f64,
    /// Median over cases of the ratio to computed torque alone on the same axis values.
    pub median_ratio_to_ct: Option<f64>,
    /// Cases that diverged.
    pub diverged: usize,
}

/// The aggregate per controller, in the order controllers first appear.
pub fn aggregate(out: &SweepOutput) -> Vec<ControllerAggregate> {
    let mut controllers: Vec<ControllerId> = Vec::new();
    for r in &out.results {
        if !controllers.contains(&r.case.controller) {
            controllers.push(r.case.controller);
        }
    }
    controllers
        .iter()
        .map(|&s| {
            let mine: Vec<&CaseResult> = out
                .results
                .iter()
                .filter(|r| r.case.controller == s)
                .collect();
            let mut late: Vec<f64> = mine
                .iter()
                .filter(|r| !r.summary.diverged)
                .map(|r| r.summary.rms_error_late_m)
                .collect();
            late.sort_by(f64::total_cmp);
            let mut ratios: Vec<f64> = mine
                .iter()
                .filter(|r| !r.summary.diverged)
                .filter_map(|r| {
                    out.results
                        .iter()
                        .find(|c| {
                            c.case.controller == crate::registry::ct::CT
                                && c.case.values == r.case.values
                                && !c.summary.diverged
                        })
                        .map(|c| r.summary.rms_error_late_m / c.summary.rms_error_late_m)
                })
                .collect();
            ratios.sort_by(f64::total_cmp);
            ControllerAggregate {
                controller: s,
                cases: mine.len(),
                median_late_m: quantile(&late, 0.5),
                p95_late_m: quantile(&late, 0.95),
                median_ratio_to_ct: (!ratios.is_empty()).then(|| quantile(&ratios, 0.5)),
                diverged: mine.iter().filter(|r| r.summary.diverged).count(),
            }
        })
        .collect()
}
