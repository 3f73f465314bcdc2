//! What a benchmark writes: a shard's raw rows (runs and margin searches) with everything a
//! merge needs to check and score them, and the merged results: every run scored, the
//! aggregates with their intervals, the probability of improvement, the profiles and the
//! leaderboard.

use super::entry::EntryInfo;
use super::plan::Variant;
use super::protocol::ScoreFile;
use super::reference::ReferenceValue;
use super::search::{Edge, Probe};
use super::stats::{self, Aggregates, Estimate, Profile, Strata};
use crate::error::{Error, Result};
use crate::version::Build;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One run, as a shard records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRow {
    /// Its unit number.
    pub unit: usize,
    /// The entry.
    pub entry: String,
    /// The scenario, `SUITE/NAME`.
    pub scenario: String,
    /// The seed.
    pub seed: u64,
    /// Which run.
    pub variant: Variant,
    /// Late RMS ‖E‖ (second half of the run), in m; `null` when it diverged.
    pub rms_error_late_m: Option<f64>,
    /// RMS ‖E‖ over the whole run, in m; `null` when it diverged.
    pub rms_error_m: Option<f64>,
    /// True when the run diverged.
    pub diverged: bool,
    /// When ‖E‖ stayed under 5 mm from, in s (`null`: never).
    pub converge_time_s: Option<f64>,
    /// Largest |τ_i|, in N·m.
    pub peak_torque_nm: Option<f64>,
    /// Physics steps taken (a diverged run stops early).
    pub steps: u64,
}

impl RunRow {
    /// True when `other` is the same run's result: every number equal, bit for bit.
    pub fn same_result(&self, other: &RunRow) -> bool {
        (
            self.rms_error_late_m.map(f64::to_bits),
            self.rms_error_m.map(f64::to_bits),
            self.diverged,
            self.converge_time_s.map(f64::to_bits),
            self.peak_torque_nm.map(f64::to_bits),
            self.steps,
        ) == (
            other.rms_error_late_m.map(f64::to_bits),
            other.rms_error_m.map(f64::to_bits),
            other.diverged,
            other.converge_time_s.map(f64::to_bits),
            other.peak_torque_nm.map(f64::to_bits),
            other.steps,
        )
    }
}

/// One margin search, as a shard records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarginRow {
    /// Its unit number.
    pub unit: usize,
    /// The entry.
    pub entry: String,
    /// What varied: `step`, `delay`, or an effect family.
    pub knob: String,
    /// Where it started: `SUITE/NAME`, or `base/NAME` for an effect base.
    pub scenario: String,
    /// The seed.
    pub seed: u64,
    /// Physics steps per control period of the scenario (delays in periods are m / T).
    pub steps_per_period: usize,
    /// What the search found.
    pub edge: Edge,
    /// Every probe, in order.
    pub probes: Vec<Probe>,
}

/// One scenario of a protocol, as a result records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScenarioInfo {
    /// `SUITE/NAME`.
    pub key: String,
    /// The suite.
    pub suite: String,
    /// The number of links.
    pub links: usize,
}

/// What every shard of one benchmark run shares, and a merge checks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    /// The protocol's name (`armlab-v1`).
    pub protocol: String,
    /// Its version.
    pub version: u32,
    /// True for the `--quick` subset.
    pub quick: bool,
    /// The protocol's hash (definition, quick flag, reference values).
    pub hash: String,
    /// The build that ran it.
    pub build: Build,
    /// The entries, in order.
    pub entries: Vec<EntryInfo>,
    /// The scenarios, in order.
    pub scenarios: Vec<ScenarioInfo>,
    /// The seeds of every scenario.
    pub seeds: Vec<u64>,
    /// The seeds of the margins.
    pub margin_seeds: Vec<u64>,
    /// How runs are scored.
    pub score: ScoreFile,
    /// The reference values of the scenarios.
    pub reference: Vec<ReferenceValue>,
    /// How many units the whole run has.
    pub units: usize,
}

/// One shard's output (`armlab benchmark --shard i/n`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardOutput {
    /// What the shards share.
    pub meta: Meta,
    /// This shard, `[i, n]`.
    pub shard: [usize; 2],
    /// Its runs, by unit.
    pub runs: Vec<RunRow>,
    /// Its margin searches, by unit.
    pub margins: Vec<MarginRow>,
}

/// One run, scored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScoredRun {
    /// The run.
    #[serde(flatten)]
    pub run: RunRow,
    /// Its late error over ct's on the same scenario and seed (`null`: it diverged; ∞ is not
    /// written).
    pub ratio_to_ct: Option<f64>,
    /// Floor-regret against the reference set (`null`: it diverged).
    pub regret: Option<f64>,
    /// The normalised score (0 for a diverged run).
    pub score: f64,
}

/// The worst of something over an entry's runs, and where.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Worst {
    /// The value (`null`: ∞, a diverged run).
    pub value: Option<f64>,
    /// The scenario and seed, `SUITE/NAME#SEED`.
    pub at: String,
}

/// A margin over an entry's scenarios.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarginSummary {
    /// The median over scenarios of the largest working magnitude (a search that found none
    /// counts as 0).
    pub median: Option<f64>,
    /// The smallest over the scenarios where the entry works as it is, and where (`null`: it
    /// works as it is nowhere).
    pub min: Option<Worst>,
    /// Searches whose top still worked (the edge lies above it).
    pub open: usize,
    /// Searches where the scenario as it is already failed.
    pub fails_as_is: usize,
    /// Searches made.
    pub searches: usize,
}

/// An effect margin: the largest working magnitude, and whether the search's top still worked.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EffectMargin {
    /// The median over the margin seeds of the largest working magnitude (`null`: none works,
    /// not even the base).
    pub value: Option<f64>,
    /// True when the top of the search worked on every seed: the edge is above `value`.
    pub open: bool,
}

/// An entry's row of the leaderboard.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoardRow {
    /// Its place (1 is the best primary score).
    pub rank: usize,
    /// The entry.
    pub entry: String,
    /// The primary score, with its interval.
    pub primary: Estimate,
    /// Mean, IQM and median of the normalised score over scenarios × seeds.
    pub aggregates: Aggregates,
    /// The mean score on each suite.
    pub suites: BTreeMap<String, f64>,
    /// P(this entry > ct).
    pub p_improvement_over_ct: Estimate,
    /// Runs that did not diverge, of all.
    pub converged: [usize; 2],
    /// The worst floor-regret.
    pub worst_regret: Worst,
    /// The worst ratio to ct.
    pub worst_ratio_to_ct: Worst,
    /// The median time to converge (under 5 mm), in s, over the runs that did.
    pub median_converge_s: Option<f64>,
    /// The largest torque of any run, in N·m.
    pub peak_torque_nm: Option<f64>,
    /// The margin on the effective step (a factor).
    pub step_margin: Option<MarginSummary>,
    /// Scenarios × margin seeds where ten times the rate gives the same result: rate-insensitive
    /// (read also from its old key, `eta_insensitive`).
    #[serde(alias = "eta_insensitive")]
    pub rate_insensitive: Option<[usize; 2]>,
    /// The delay margin, in s.
    pub delay_margin: Option<MarginSummary>,
    /// Each effect family's margin on each base: `family` → `base/NAME` → the largest working
    /// magnitude (median over the margin seeds; `null`: none).
    pub effects: BTreeMap<String, BTreeMap<String, EffectMargin>>,
}

/// The merged results of a benchmark.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Results {
    /// What the run was.
    pub meta: Meta,
    /// The leaderboard, best first.
    pub board: Vec<BoardRow>,
    /// `improvement[i][j]` = P(entry i > entry j), entries in the meta's order.
    pub improvement: Vec<Vec<Estimate>>,
    /// Each entry's performance profile, in the meta's order.
    pub profiles: Vec<Profile>,
    /// `heatmap[i][s]`: entry i's median score on scenario s.
    pub heatmap: Vec<Vec<f64>>,
    /// Every run, scored, by unit.
    pub runs: Vec<ScoredRun>,
    /// Every margin search, by unit.
    pub margins: Vec<MarginRow>,
}

/// A shard file: `path` itself, or the one shard file in the folder `path`.
pub fn shard_path(path: &Path) -> Result<PathBuf> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    let found: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| Error::input(format!("{}: {e}", path.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("benchmark-shard-"))
        })
        .collect();
    match found.as_slice() {
        [one] => Ok(one.clone()),
        [] => Err(Error::input(format!(
            "{}: no benchmark-shard-*.json in this folder (was the shard stopped?)",
            path.display()
        ))),
        _ => Err(Error::input(format!(
            "{}: more than one shard file; name them one by one",
            path.display()
        ))),
    }
}

/// Read the shards at `paths` (each a shard file, or a folder holding exactly one).
pub fn read_shards(paths: &[PathBuf]) -> Result<Vec<ShardOutput>> {
    paths
        .iter()
        .map(|p| {
            let f = shard_path(p)?;
            let text = crate::input::read_text(&f, 1 << 30, "a benchmark shard")?;
            serde_json::from_str::<ShardOutput>(&text)
                .map_err(|e| Error::input(format!("{}: not a benchmark shard: {e}", f.display())))
        })
        .collect()
}

/// Join shards into the whole: the same protocol, build and entries, every unit exactly once.
pub fn join(mut shards: Vec<ShardOutput>) -> Result<ShardOutput> {
    let Some(first) = shards.first() else {
        return Err(Error::input("no shards to merge"));
    };
    let meta = first.meta.clone();
    let n = first.shard[1];
    for s in &shards {
        let m = &s.meta;
        if (m.protocol.as_str(), m.version, m.quick, m.hash.as_str())
            != (
                meta.protocol.as_str(),
                meta.version,
                meta.quick,
                meta.hash.as_str(),
            )
        {
            return Err(Error::input(format!(
                "shards of different protocols: {} v{}{} ({}) and {} v{}{} ({}); a merge takes one protocol version",
                meta.protocol,
                meta.version,
                if meta.quick { " quick" } else { "" },
                meta.hash,
                m.protocol,
                m.version,
                if m.quick { " quick" } else { "" },
                m.hash
            )));
        }
        if m.build != meta.build {
            return Err(Error::input(format!(
                "shards of different builds: {} and {}; results of two builds are not merged",
                meta.build, m.build
            )));
        }
        if m != &meta {
            return Err(Error::input(
                "shards of different benchmark runs (their entries, scenarios or seeds differ)",
            ));
        }
        if s.shard[1] != n {
            return Err(Error::input(format!(
                "shards of different splits: …/{n} and …/{}",
                s.shard[1]
            )));
        }
    }
    shards.sort_by_key(|s| s.shard[0]);
    let have: Vec<usize> = shards.iter().map(|s| s.shard[0]).collect();
    let want: Vec<usize> = (0..n).collect();
    if have != want {
        let missing: Vec<String> = want
            .iter()
            .filter(|i| !have.contains(i))
            .map(|i| format!("{i}/{n}"))
            .collect();
        let twice: Vec<String> = have
            .windows(2)
            .filter(|w| w[0] == w[1])
            .map(|w| format!("{}/{n}", w[0]))
            .collect();
        return Err(Error::input(format!(
            "the shards do not make the whole: missing {}, twice {}",
            if missing.is_empty() {
                "none".into()
            } else {
                missing.join(", ")
            },
            if twice.is_empty() {
                "none".into()
            } else {
                twice.join(", ")
            }
        )));
    }
    let mut runs: Vec<RunRow> = shards.iter().flat_map(|s| s.runs.clone()).collect();
    let mut margins: Vec<MarginRow> = shards.iter().flat_map(|s| s.margins.clone()).collect();
    runs.sort_by_key(|r| r.unit);
    margins.sort_by_key(|r| r.unit);
    if runs.len() + margins.len() != meta.units {
        return Err(Error::input(format!(
            "the shards hold {} units of {}",
            runs.len() + margins.len(),
            meta.units
        )));
    }
    Ok(ShardOutput {
        meta,
        shard: [0, 1],
        runs,
        margins,
    })
}

/// The floor ε and the best error e* of a scenario.
fn reference_of(meta: &Meta, key: &str) -> Result<(f64, f64)> {
    let r = meta
        .reference
        .iter()
        .find(|r| r.key == key)
        .ok_or_else(|| Error::input(format!("no reference value for scenario {key}")))?;
    let s = &meta.score;
    Ok((
        stats::floor(s.floor_m, s.floor_ct_fraction, r.e_ct_m),
        r.e_star_m,
    ))
}

/// Score every run of the whole (ct's of the same scenario and seed give the ratio).
fn score_runs(whole: &ShardOutput) -> Result<Vec<ScoredRun>> {
    let ct: BTreeMap<(String, u64), Option<f64>> = whole
        .runs
        .iter()
        .filter(|r| r.entry == "ct" && r.variant == Variant::Own)
        .map(|r| ((r.scenario.clone(), r.seed), r.rms_error_late_m))
        .collect();
    whole
        .runs
        .iter()
        .map(|r| {
            let (eps, e_star) = reference_of(&whole.meta, &r.scenario)?;
            let own = r.variant == Variant::Own;
            let regret = stats::regret(r.rms_error_late_m, e_star, eps);
            let ratio = match (r.rms_error_late_m, ct.get(&(r.scenario.clone(), r.seed))) {
                (Some(e), Some(Some(c))) => Some(e / c),
                (Some(_), Some(None)) => Some(0.0),
                _ => None,
            };
            Ok(ScoredRun {
                run: r.clone(),
                ratio_to_ct: if own { ratio } else { None },
                regret: (own && regret.is_finite()).then_some(regret),
                score: if own {
                    stats::score(regret, whole.meta.score.span_decades)
                } else {
                    0.0
                },
            })
        })
        .collect()
}

/// An entry's scores by scenario (the strata), scenarios in the meta's order.
fn strata(meta: &Meta, runs: &[ScoredRun], entry: &str) -> Strata {
    meta.scenarios
        .iter()
        .map(|s| {
            runs.iter()
                .filter(|r| {
                    r.run.entry == entry && r.run.variant == Variant::Own && r.run.scenario == s.key
                })
                .map(|r| r.score)
                .collect()
        })
        .collect()
}

/// The summary of one entry's searches of one knob.
fn margin_summary(rows: &[&MarginRow]) -> Option<MarginSummary> {
    if rows.is_empty() {
        return None;
    }
    let mut values: Vec<f64> = rows.iter().map(|r| r.edge.works.unwrap_or(0.0)).collect();
    let min = rows
        .iter()
        .filter(|r| !r.edge.fails_as_is)
        .filter_map(|r| r.edge.works.map(|w| (w, r)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(w, r)| Worst {
            value: Some(w),
            at: format!("{}#{}", r.scenario, r.seed),
        });
    Some(MarginSummary {
        median: Some(stats::median(&mut values)),
        min,
        open: rows.iter().filter(|r| r.edge.open).count(),
        fails_as_is: rows.iter().filter(|r| r.edge.fails_as_is).count(),
        searches: rows.len(),
    })
}

/// The worst (largest) of a per-run value, ∞ (`None`) counting as the worst.
fn worst(runs: &[&ScoredRun], value: impl Fn(&ScoredRun) -> Option<f64>) -> Worst {
    let key = |r: &&ScoredRun| value(r).unwrap_or(f64::INFINITY);
    let w = runs
        .iter()
        .max_by(|a, b| key(a).total_cmp(&key(b)))
        .expect("an entry has runs");
    Worst {
        value: value(w).filter(|v| v.is_finite()),
        at: format!("{}#{}", w.run.scenario, w.run.seed),
    }
}

// Size: `merge` is one pass that scores every run against its scenario's ct and reference
// value, then builds each board row from those scored runs; the row's fields share the per-entry
// strata it builds once. Split in a later change into `score_runs` and `board_row` (this file then
// falls under the layout's size too); left whole here so that the committed board is re-scored by
// the code that scored it.
/// Merge and score: the results of a whole benchmark from its shards.
pub fn merge(shards: Vec<ShardOutput>) -> Result<Results> {
    let whole = join(shards)?;
    let meta = whole.meta.clone();
    let s = &meta.score;
    let runs = score_runs(&whole)?;
    let names: Vec<&str> = meta.entries.iter().map(|e| e.name.as_str()).collect();
    let by_entry: Vec<Strata> = names.iter().map(|n| strata(&meta, &runs, n)).collect();
    let seed = |name: &str| stats::seed_for(s.bootstrap_seed, name);
    let improvement: Vec<Vec<Estimate>> = (0..names.len())
        .map(|i| {
            (0..names.len())
                .map(|j| {
                    let pair = format!("{}>{}", names[i], names[j]);
                    stats::improvement(
                        &by_entry[i],
                        &by_entry[j],
                        s.bootstrap_samples,
                        s.confidence,
                        seed(&pair),
                    )
                })
                .collect()
        })
        .collect();
    let profiles: Vec<Profile> = (0..names.len())
        .map(|i| {
            stats::profile(
                &by_entry[i],
                s.bootstrap_samples,
                s.confidence,
                seed(names[i]),
            )
        })
        .collect();
    let heatmap: Vec<Vec<f64>> = by_entry
        .iter()
        .map(|st| st.iter().map(|v| stats::median(&mut v.clone())).collect())
        .collect();
    let ct_index = names.iter().position(|n| *n == "ct");
    let mut board: Vec<BoardRow> = Vec::new();
    for (i, info) in meta.entries.iter().enumerate() {
        let agg = stats::aggregates(
            &by_entry[i],
            s.bootstrap_samples,
            s.confidence,
            seed(names[i]),
        );
        let primary = match s.primary {
            super::protocol::Aggregate::Mean => agg.mean,
            super::protocol::Aggregate::Iqm => agg.iqm,
            super::protocol::Aggregate::Median => agg.median,
        };
        let own: Vec<&ScoredRun> = runs
            .iter()
            .filter(|r| r.run.entry == info.name && r.run.variant == Variant::Own)
            .collect();
        let mut suites = BTreeMap::new();
        for sc in &meta.scenarios {
            suites
                .entry(sc.suite.clone())
                .or_insert_with(Vec::new)
                .extend(
                    own.iter()
                        .filter(|r| r.run.scenario == sc.key)
                        .map(|r| r.score),
                );
        }
        let suites = suites
            .into_iter()
            .map(|(k, v)| (k, stats::mean(&v)))
            .collect();
        let mut conv: Vec<f64> = own.iter().filter_map(|r| r.run.converge_time_s).collect();
        let margin_rows = |knob: &str| -> Vec<&MarginRow> {
            whole
                .margins
                .iter()
                .filter(|m| m.entry == info.name && m.knob == knob)
                .collect()
        };
        let x10: Vec<&ScoredRun> = runs
            .iter()
            .filter(|r| r.run.entry == info.name && r.run.variant == Variant::RateTimes10)
            .collect();
        let insensitive = (!x10.is_empty()).then(|| {
            let same = x10
                .iter()
                .filter(|x| {
                    own.iter().any(|o| {
                        o.run.scenario == x.run.scenario
                            && o.run.seed == x.run.seed
                            && o.run.same_result(&x.run)
                    })
                })
                .count();
            [same, x10.len()]
        });
        let mut by_seed: BTreeMap<String, BTreeMap<String, Vec<&MarginRow>>> = BTreeMap::new();
        for m in whole
            .margins
            .iter()
            .filter(|m| m.entry == info.name && m.scenario.starts_with("base/"))
        {
            by_seed
                .entry(m.knob.clone())
                .or_default()
                .entry(m.scenario.clone())
                .or_default()
                .push(m);
        }
        let effects = by_seed
            .into_iter()
            .map(|(k, bases)| {
                let bases = bases
                    .into_iter()
                    .map(|(b, rows)| {
                        let found = rows.iter().any(|r| r.edge.works.is_some());
                        let mut v: Vec<f64> =
                            rows.iter().map(|r| r.edge.works.unwrap_or(0.0)).collect();
                        let margin = EffectMargin {
                            value: found.then(|| stats::median(&mut v)),
                            open: rows.iter().all(|r| r.edge.open),
                        };
                        (b, margin)
                    })
                    .collect();
                (k, bases)
            })
            .collect();
        board.push(BoardRow {
            rank: 0,
            entry: info.name.clone(),
            primary,
            aggregates: agg,
            suites,
            p_improvement_over_ct: ct_index.map(|c| improvement[i][c]).unwrap_or(Estimate {
                value: f64::NAN,
                lo: f64::NAN,
                hi: f64::NAN,
            }),
            converged: [own.iter().filter(|r| !r.run.diverged).count(), own.len()],
            worst_regret: worst(&own, |r| r.regret),
            worst_ratio_to_ct: worst(&own, |r| r.ratio_to_ct),
            median_converge_s: (!conv.is_empty()).then(|| stats::median(&mut conv)),
            peak_torque_nm: own
                .iter()
                .filter_map(|r| r.run.peak_torque_nm)
                .fold(None, |a: Option<f64>, t| Some(a.map_or(t, |a| a.max(t)))),
            step_margin: margin_summary(
                &margin_rows("step")
                    .into_iter()
                    .filter(|m| !m.scenario.starts_with("base/"))
                    .collect::<Vec<_>>(),
            ),
            rate_insensitive: insensitive,
            delay_margin: margin_summary(
                &margin_rows("delay")
                    .into_iter()
                    .filter(|m| !m.scenario.starts_with("base/"))
                    .collect::<Vec<_>>(),
            ),
            effects,
        });
    }
    board.sort_by(|a, b| {
        b.primary
            .value
            .total_cmp(&a.primary.value)
            .then_with(|| b.aggregates.iqm.value.total_cmp(&a.aggregates.iqm.value))
            .then_with(|| a.entry.cmp(&b.entry))
    });
    for (k, r) in board.iter_mut().enumerate() {
        r.rank = k + 1;
    }
    Ok(Results {
        meta,
        board,
        improvement,
        profiles,
        heatmap,
        runs,
        margins: whole.margins,
    })
}
