//! Sweeps: a base scenario, axes over any scenario key and over schemes, run in parallel.
//!
//! A sweep file names a base scenario and axes. Each axis is either a grid of listed values or N
//! seeded random draws from a range. Cases are the product of the axes and the schemes, numbered
//! in a fixed order, so results do not depend on the number of threads, and `--shard i/n` picks
//! the cases whose number is i modulo n. Shards merge back into exactly the whole sweep's table.

use crate::control::Scheme;
use crate::experiment::summarize;
use crate::metrics::Summary;
use crate::scenario::{Scenario, ScenarioError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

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
    /// The dotted scenario key, as for `--set`; `{scheme}` is replaced by the case's scheme (and
    /// such an axis leaves `ct` and `oracle` unchanged).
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
    /// Schemes to run every point with (default: all six controllers).
    #[serde(default = "all_schemes")]
    pub schemes: Vec<Scheme>,
    /// Overrides applied to every case, as `key=value`.
    #[serde(default)]
    pub set: Vec<String>,
    /// The axes.
    #[serde(default)]
    pub axes: Vec<Axis>,
}

fn all_schemes() -> Vec<Scheme> {
    Scheme::ALL.to_vec()
}

/// One case: a scheme and a value on every axis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// Position in the whole sweep.
    pub index: usize,
    /// The controller.
    pub scheme: Scheme,
    /// (axis key as given, value as TOML text), one per axis.
    pub values: Vec<(String, String)>,
}

/// A case and its result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    /// The case.
    pub case: Case,
    /// Its run summary.
    pub summary: Summary,
}

/// What a sweep (or one shard of it) produced; written as `sweep.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepOutput {
    /// Sweep name.
    pub name: String,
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
    /// Axis keys.
    pub axes: Vec<String>,
    /// Every case with its scenario.
    pub cases: Vec<(Case, Scenario)>,
}

/// A value as TOML text (strings keep their quotes), which `--set` parses back exactly.
fn value_text(v: &toml::Value) -> String {
    v.to_string()
}

impl Sweep {
    /// Read a sweep file and build every case's scenario; any bad case fails the whole sweep.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError(format!("{file}: cannot read: {e}")))?;
        let spec: SweepFile = toml::from_str(&text)
            .map_err(|e| ScenarioError(format!("{file}: {}", e.to_string().trim())))?;
        let base: PathBuf = path.parent().unwrap_or(Path::new(".")).join(&spec.base);
        let name = spec.name.clone().unwrap_or_else(|| {
            path.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "sweep".into())
        });
        // Each axis as a list of TOML value texts.
        let mut axis_values: Vec<Vec<String>> = Vec::new();
        for (i, axis) in spec.axes.iter().enumerate() {
            let vals = match (&axis.values, &axis.random) {
                (Some(v), None) if !v.is_empty() => v.iter().map(value_text).collect(),
                (None, Some(r)) if r.count > 0 && r.min <= r.max && (!r.log || r.min > 0.0) => {
                    let mut rng =
                        ChaCha8Rng::seed_from_u64(spec.seed.wrapping_add(i as u64 * 0x9e37_79b9));
                    (0..r.count)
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
                        .collect()
                }
                _ => {
                    return Err(ScenarioError(format!(
                        "{file}: axes[{i}] (`{}`): expected either a non-empty `values` list or `random = {{ min, max, count }}` with min ≤ max (and min > 0 with log = true)",
                        axis.key
                    )));
                }
            };
            axis_values.push(vals);
        }
        if spec.schemes.is_empty() {
            return Err(ScenarioError(format!(
                "{file}: key `schemes`: expected at least one scheme"
            )));
        }
        // Cartesian product, last axis fastest, schemes innermost.
        let mut points: Vec<Vec<String>> = vec![Vec::new()];
        for vals in &axis_values {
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
        let mut cases = Vec::new();
        for point in &points {
            for &scheme in &spec.schemes {
                let index = cases.len();
                let values: Vec<(String, String)> = spec
                    .axes
                    .iter()
                    .zip(point)
                    .map(|(a, v)| (a.key.clone(), v.clone()))
                    .collect();
                let mut overrides = spec.set.clone();
                overrides.push(format!("controller.scheme=\"{}\"", scheme.name()));
                for (a, v) in spec.axes.iter().zip(point) {
                    // A per-scheme key (`controller.nn.eta.{scheme}`) has nothing to set for the
                    // controllers without a network: they run once per point, unchanged.
                    if a.key.contains("{scheme}") && !scheme.has_nn() {
                        continue;
                    }
                    let key = a.key.replace("{scheme}", scheme.name());
                    overrides.push(format!("{key}={v}"));
                }
                let sc = Scenario::load(&base, &overrides).map_err(|e| {
                    ScenarioError(format!(
                        "{file}: case {index} ({scheme}, {values:?}): {}",
                        e.0
                    ))
                })?;
                cases.push((
                    Case {
                        index,
                        scheme,
                        values,
                    },
                    sc,
                ));
            }
        }
        Ok(Self {
            name,
            axes: spec.axes.iter().map(|a| a.key.clone()).collect(),
            cases,
        })
    }

    /// Run the cases of shard `shard` of `shards` (0-based) on `threads` threads (0 for all),
    /// calling `progress` after each case.
    pub fn run(
        &self,
        threads: usize,
        shard: usize,
        shards: usize,
        progress: &(dyn Fn() + Sync),
    ) -> SweepOutput {
        let mine: Vec<&(Case, Scenario)> = self
            .cases
            .iter()
            .filter(|(c, _)| c.index % shards.max(1) == shard)
            .collect();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a thread pool can be built");
        let results = pool.install(|| {
            mine.par_iter()
                .map(|(case, sc)| {
                    let summary = summarize(sc, case.scheme);
                    progress();
                    CaseResult {
                        case: case.clone(),
                        summary,
                    }
                })
                .collect()
        });
        SweepOutput {
            name: self.name.clone(),
            total_cases: self.cases.len(),
            axes: self.axes.clone(),
            results,
        }
    }
}

/// Join shard outputs into the whole sweep; fails on missing, duplicate or mismatched cases.
pub fn merge(parts: Vec<SweepOutput>) -> Result<SweepOutput, String> {
    let first = parts.first().ok_or("no sweep outputs to merge")?;
    let (name, total, axes) = (first.name.clone(), first.total_cases, first.axes.clone());
    let mut results: Vec<CaseResult> = Vec::with_capacity(total);
    for p in parts {
        if p.name != name || p.total_cases != total || p.axes != axes {
            return Err(format!(
                "shard of sweep `{}` ({} cases) does not match `{name}` ({total} cases)",
                p.name, p.total_cases
            ));
        }
        results.extend(p.results);
    }
    results.sort_by_key(|r| r.case.index);
    for (i, r) in results.iter().enumerate() {
        if r.case.index != i {
            return Err(format!(
                "case {i} is missing or duplicated in the merged shards"
            ));
        }
    }
    if results.len() != total {
        return Err(format!("merged {} of {total} cases", results.len()));
    }
    Ok(SweepOutput {
        name,
        total_cases: total,
        axes,
        results,
    })
}

fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    // Nearest-rank on the sorted values: deterministic and exact for small samples.
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// Per-scheme aggregate of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SchemeAggregate {
    /// The scheme.
    pub scheme: Scheme,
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

/// The aggregate per scheme, in the order schemes first appear.
pub fn aggregate(out: &SweepOutput) -> Vec<SchemeAggregate> {
    let mut schemes: Vec<Scheme> = Vec::new();
    for r in &out.results {
        if !schemes.contains(&r.case.scheme) {
            schemes.push(r.case.scheme);
        }
    }
    schemes
        .iter()
        .map(|&s| {
            let mine: Vec<&CaseResult> =
                out.results.iter().filter(|r| r.case.scheme == s).collect();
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
                            c.case.scheme == Scheme::Ct
                                && c.case.values == r.case.values
                                && !c.summary.diverged
                        })
                        .map(|c| r.summary.rms_error_late_m / c.summary.rms_error_late_m)
                })
                .collect();
            ratios.sort_by(f64::total_cmp);
            SchemeAggregate {
                scheme: s,
                cases: mine.len(),
                median_late_m: quantile(&late, 0.5),
                p95_late_m: quantile(&late, 0.95),
                median_ratio_to_ct: (!ratios.is_empty()).then(|| quantile(&ratios, 0.5)),
                diverged: mine.iter().filter(|r| r.summary.diverged).count(),
            }
        })
        .collect()
}

/// The aggregate table, plus, for a one-axis sweep, the late error at every axis value per scheme
/// and each scheme's best value.
pub fn table(out: &SweepOutput) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "sweep `{}`: {} cases", out.name, out.results.len());
    let _ = writeln!(
        s,
        "| scheme | cases | median late RMS (mm) | p95 late RMS (mm) | median ratio to ct | diverged |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|");
    for a in aggregate(out) {
        let ratio = a
            .median_ratio_to_ct
            .map(|r| format!("{r:.4}"))
            .unwrap_or_else(|| "-".into());
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} | {:.4} | {ratio} | {} |",
            a.scheme,
            a.cases,
            a.median_late_m * 1e3,
            a.p95_late_m * 1e3,
            a.diverged
        );
    }
    if out.axes.len() == 1 {
        let schemes: Vec<Scheme> = aggregate(out).iter().map(|a| a.scheme).collect();
        let mut values: Vec<String> = Vec::new();
        for r in &out.results {
            if !values.contains(&r.case.values[0].1) {
                values.push(r.case.values[0].1.clone());
            }
        }
        let _ = writeln!(s, "\nlate RMS (mm) by `{}`:", out.axes[0]);
        let _ = write!(s, "| value |");
        for sc in &schemes {
            let _ = write!(s, " {sc} |");
        }
        let _ = writeln!(s, "\n|---:|{}", "---:|".repeat(schemes.len()));
        for v in &values {
            let _ = write!(s, "| {v} |");
            for sc in &schemes {
                let cell = out
                    .results
                    .iter()
                    .find(|r| r.case.scheme == *sc && &r.case.values[0].1 == v)
                    .map(|r| crate::report::late_cell(&r.summary, "div"))
                    .unwrap_or_default();
                let _ = write!(s, " {cell} |");
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(
            s,
            "best value per scheme (lowest late RMS, diverged runs excluded):"
        );
        for sc in &schemes {
            if let Some(best) = out
                .results
                .iter()
                .filter(|r| r.case.scheme == *sc && !r.summary.diverged)
                .min_by(|a, b| {
                    a.summary
                        .rms_error_late_m
                        .total_cmp(&b.summary.rms_error_late_m)
                })
            {
                let _ = writeln!(
                    s,
                    "  {sc}: {} ({:.4} mm)",
                    best.case.values[0].1,
                    best.summary.rms_error_late_m * 1e3
                );
            }
        }
    }
    s
}

/// CSV with one row per case: index, scheme, the swept values, then every summary field.
pub fn csv(out: &SweepOutput) -> String {
    let quote = |x: &str| {
        if x.contains([',', '"', '\n']) {
            format!("\"{}\"", x.replace('"', "\"\""))
        } else {
            x.to_string()
        }
    };
    let mut s = String::new();
    let fields = [
        "scenario",
        "scheme",
        "rms_error_m",
        "rms_error_late_m",
        "max_error_m",
        "final_error_m",
        "converge_time_s",
        "rms_v",
        "rms_phi",
        "peak_torque_nm",
        "diverged",
        "steps",
        "wall_s",
        "steps_per_s",
    ];
    let header: Vec<String> = ["case".to_string()]
        .into_iter()
        .chain(out.axes.iter().map(|a| quote(a)))
        .chain(fields.iter().map(|f| f.to_string()))
        .collect();
    let _ = writeln!(s, "{}", header.join(","));
    for r in &out.results {
        let m = &r.summary;
        let mut row = vec![r.case.index.to_string()];
        row.extend(r.case.values.iter().map(|(_, v)| quote(v)));
        row.extend([
            quote(&m.scenario),
            m.scheme.clone(),
            format!("{:?}", m.rms_error_m),
            format!("{:?}", m.rms_error_late_m),
            format!("{:?}", m.max_error_m),
            format!("{:?}", m.final_error_m),
            m.converge_time_s
                .map(|x| format!("{x:?}"))
                .unwrap_or_default(),
            format!("{:?}", m.rms_v),
            format!("{:?}", m.rms_phi),
            format!("{:?}", m.peak_torque_nm),
            m.diverged.to_string(),
            m.steps.to_string(),
            format!("{:?}", m.wall_s),
            format!("{:?}", m.steps_per_s),
        ]);
        let _ = writeln!(s, "{}", row.join(","));
    }
    s
}

/// Write `sweep.json` and `sweep.csv` into `dir`.
pub fn write(out: &SweepOutput, dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    std::fs::write(
        dir.join("sweep.json"),
        serde_json::to_string_pretty(out).expect("serialisable"),
    )?;
    std::fs::write(dir.join("sweep.csv"), csv(out))
}

/// Read a `sweep.json` from a directory (or the file itself).
pub fn read(path: &Path) -> Result<SweepOutput, String> {
    let file = if path.is_dir() {
        path.join("sweep.json")
    } else {
        path.to_path_buf()
    };
    let text = std::fs::read_to_string(&file).map_err(|e| format!("{}: {e}", file.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", file.display()))
}
