//! Stability margins: for every learning controller (the four NN schemes; the baselines' γ and f
//! take η's place) and every scenario of a suite, the interval of learning rates that work (the
//! run does not diverge and ends below a baseline's late error: computed torque's unless
//! [`margins_against`] names another), the best error inside it, how far the scenario's own rate sits from its top edge, and its regret: the
//! late error at the own rate over that best.
//!
//! A log grid is scanned first (every controller and scenario at once, in parallel), then both edges
//! of each working interval are refined by geometric bisection, all pairs together, round by
//! round. Everything goes through [`run_many`](super::run_many), so the result does not depend on
//! the number of threads.

use super::{Case, Parallel, summarize_many};
use crate::control::ControllerId;
use crate::error::{Error, Result};
use crate::registry::{ControllerSpec, ct};
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The scan's settings. Each controller's range comes from its spec ([`crate::registry::RateSpec`]:
/// rate over [1e-5, 1e2] for the four schemes and `adaptive`'s γ, `lewis`'s f over [1e-2, 1e5]).
#[derive(Clone, Debug, PartialEq)]
pub struct MarginOptions {
    /// Points per decade of each controller's grid.
    pub per_decade: usize,
    /// Refine each edge until the bracket is at most this factor wide.
    pub refine_to: f64,
}

impl Default for MarginOptions {
    /// 4 points per decade, edges refined to a factor 1.25: two bisections of each
    /// 10^(1/4) ≈ 1.78 bracket (1.78 → 1.33 → 1.15).
    fn default() -> Self {
        Self {
            per_decade: 4,
            refine_to: 1.25,
        }
    }
}

/// Each controller's scan grid, by controller.
pub type Grids = std::collections::BTreeMap<ControllerId, Vec<f64>>;

impl MarginOptions {
    /// The grids of `controllers`.
    pub fn grids(&self, controllers: &[Arc<ControllerSpec>]) -> Grids {
        controllers.iter().map(|c| (c.id(), self.grid(c))).collect()
    }

    /// The grid of one controller's learning rate, increasing (empty for one without a rate).
    pub fn grid(&self, c: &ControllerSpec) -> Vec<f64> {
        c.rate()
            .map(|r| log_grid(r.lo, r.hi, self.per_decade))
            .unwrap_or_default()
    }
}

/// `per_decade` points per decade from `lo` to `hi`, both included.
pub fn log_grid(lo: f64, hi: f64, per_decade: usize) -> Vec<f64> {
    let n = ((hi / lo).log10() * per_decade as f64).round() as usize;
    (0..=n)
        .map(|i| {
            let x = lo * 10f64.powf(i as f64 / per_decade as f64);
            // Rounded to 4 significant figures and read back from that text, so that every value
            // prints short and exactly as it is (5.623e-5, not 5.6234100000000004e-5).
            format!("{x:.3e}")
                .parse()
                .expect("a formatted float parses")
        })
        .collect()
}

/// One run of the scan.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Probe {
    /// The learning rate (read also from its old key, `eta`).
    #[serde(alias = "eta")]
    pub rate: f64,
    /// Late RMS error, in m (NaN if the run diverged; `null` in JSON).
    #[serde(with = "crate::sim::metrics::nan_as_null")]
    pub rms_error_late_m: f64,
    /// True when the run diverged.
    pub diverged: bool,
    /// True when it did not diverge and ended below the baseline's late error.
    pub works: bool,
}

/// The margins of one controller on one scenario. Field names are stable (`armlab margins
/// --json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Margin {
    /// The controller (read also from its old key, `scheme`).
    #[serde(alias = "scheme")]
    pub controller: ControllerId,
    /// The scenario's name.
    pub scenario: String,
    /// The scenario's own rate for this controller.
    #[serde(alias = "eta_own")]
    pub rate_own: f64,
    /// The controller whose late error is the bar to beat (ct unless `--baseline` names another;
    /// files written before the baseline was a parameter have none, and it was ct).
    #[serde(default = "ct_id")]
    pub baseline: ControllerId,
    /// The baseline's late RMS error on the scenario, in m: the bar to beat (∞ when it diverged;
    /// `null` in JSON). Its JSON key keeps its first name, `ct_rms_error_late_m`, whatever the
    /// baseline.
    #[serde(
        rename = "ct_rms_error_late_m",
        with = "crate::sim::metrics::nan_as_null"
    )]
    pub baseline_rms_error_late_m: f64,
    /// Lowest rate of the working interval (the one holding `rate_own`, else the best one); `null`
    /// when no rate works.
    #[serde(alias = "eta_low")]
    pub rate_low: Option<f64>,
    /// Highest rate of that interval: the stability edge.
    #[serde(alias = "eta_high")]
    pub rate_high: Option<f64>,
    /// The rate with the lowest late error inside that interval.
    #[serde(alias = "eta_best")]
    pub rate_best: Option<f64>,
    /// That lowest late error, in m.
    pub rms_error_late_best_m: Option<f64>,
    /// `rate_high / rate_own`: how many times the scenario's rate may grow before it stops working
    /// (below 1: it does not work at all).
    pub margin: Option<f64>,
    /// The late RMS error at the scenario's own rate, in m (`null` when that run diverged).
    pub rms_error_late_own_m: Option<f64>,
    /// Regret: `rms_error_late_own_m / rms_error_late_best_m`, how many times the own rate's late
    /// error exceeds the best of the scan (below 1 when the own rate, off the grid, beats it);
    /// `null` when the own run diverged (regret ∞) or no rate works (no best).
    pub regret: Option<f64>,
    /// True when some rate of the grid works.
    pub converges_anywhere: bool,
    /// Every working interval found on the grid, as (low, high); more than one when the working
    /// set is not one interval.
    pub intervals: Vec<(f64, f64)>,
    /// True when `rate_high` is the top of the grid (the interval may go on above it).
    pub open_above: bool,
    /// Every run made, grid and refinement, sorted by rate.
    pub probes: Vec<Probe>,
}

/// The default baseline's id, for margins files that predate the `baseline` field.
fn ct_id() -> ControllerId {
    ControllerId::new("ct")
}

/// The scenario with controller `c` at learning rate `rate`.
fn with_rate(sc: &Scenario, c: &ControllerSpec, rate: f64) -> Scenario {
    let mut sc = sc.clone();
    c.set_rate(&mut sc, rate);
    sc
}

/// A scenario of the scan and a controller scanned on it.
type Pair<'a> = (usize, &'a ControllerSpec);

/// Run `(pair, rate)` probes, all in one parallel batch.
fn probe_all(
    pairs: &[Pair<'_>],
    scenarios: &[Scenario],
    ct: &[f64],
    jobs: &[(usize, f64)],
    par: Parallel<'_>,
) -> Result<Vec<Probe>> {
    let built: Vec<Scenario> = jobs
        .iter()
        .map(|&(p, rate)| with_rate(&scenarios[pairs[p].0], pairs[p].1, rate))
        .collect();
    probe_built(pairs, ct, jobs, &built, par)
}

/// Run each pair on its scenario as it is, at the scenario's own rate.
fn probe_own(
    pairs: &[Pair<'_>],
    scenarios: &[Scenario],
    ct: &[f64],
    par: Parallel<'_>,
) -> Result<Vec<Probe>> {
    let jobs: Vec<(usize, f64)> = pairs
        .iter()
        .enumerate()
        .map(|(p, &(i, s))| (p, s.rate_on(&scenarios[i]).unwrap_or(f64::NAN)))
        .collect();
    let built: Vec<Scenario> = pairs.iter().map(|&(i, _)| scenarios[i].clone()).collect();
    probe_built(pairs, ct, &jobs, &built, par)
}

/// Run the probes `jobs` on the scenarios `built` (one each), all in one parallel batch.
fn probe_built(
    pairs: &[Pair<'_>],
    ct: &[f64],
    jobs: &[(usize, f64)],
    built: &[Scenario],
    par: Parallel<'_>,
) -> Result<Vec<Probe>> {
    let cases: Vec<Case> = jobs
        .iter()
        .zip(built)
        .map(|(&(p, _), sc)| Case::new(sc, pairs[p].1))
        .collect();
    let out = summarize_many(&cases, par)?;
    out.into_iter()
        .zip(jobs)
        .map(|(s, &(p, rate))| {
            let s = s.ok_or_else(|| Error::interrupted("a case did not run"))?;
            let late = if s.diverged {
                f64::NAN
            } else {
                s.rms_error_late_m
            };
            Ok(Probe {
                rate,
                rms_error_late_m: late,
                diverged: s.diverged,
                works: !s.diverged && late < ct[pairs[p].0],
            })
        })
        .collect()
}

/// The working intervals of a sorted grid scan, as index ranges.
fn runs_of_working(probes: &[Probe]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, p) in probes.iter().enumerate() {
        match (p.works, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push((s, i - 1));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, probes.len() - 1));
    }
    out
}

/// A bracket being refined: the working rate and the failing rate beside it.
#[derive(Clone, Copy, Debug)]
struct Edge {
    pair: usize,
    works: f64,
    fails: f64,
}

/// The margins of every controller of `controllers` (each must learn) on every scenario, against
/// computed torque; rows scenario by scenario.
pub fn margins(
    scenarios: &[Scenario],
    controllers: &[Arc<ControllerSpec>],
    opts: &MarginOptions,
    par: Parallel<'_>,
) -> Result<Vec<Margin>> {
    margins_against(scenarios, controllers, &ct::ct(), opts, par)
}

/// The margins of every controller of `controllers` (each must learn) on every scenario, a rate
/// working when its run ends below `baseline`'s late error on that scenario (run at the
/// scenario's own settings); rows scenario by scenario.
pub fn margins_against(
    scenarios: &[Scenario],
    controllers: &[Arc<ControllerSpec>],
    baseline: &ControllerSpec,
    opts: &MarginOptions,
    par: Parallel<'_>,
) -> Result<Vec<Margin>> {
    if let Some(c) = controllers.iter().find(|c| !c.learns()) {
        return Err(Error::input(format!(
            "{} has no learning rate to scan",
            c.name()
        )));
    }
    // A spec made without the registry is held to the registry's rule on its range.
    for r in controllers.iter().filter_map(|c| c.rate().map(|r| (c, r))) {
        r.1.check(r.0.name()).map_err(Error::Input)?;
    }
    let bar_cases: Vec<Case> = scenarios.iter().map(|sc| Case::new(sc, baseline)).collect();
    let bar: Vec<f64> = summarize_many(&bar_cases, par)?
        .into_iter()
        .map(|s| {
            let s = s.ok_or_else(|| Error::interrupted("a case did not run"))?;
            Ok(if s.diverged {
                f64::INFINITY
            } else {
                s.rms_error_late_m
            })
        })
        .collect::<Result<_>>()?;
    let pairs: Vec<Pair> = (0..scenarios.len())
        .flat_map(|i| controllers.iter().map(move |s| (i, s.as_ref())))
        .collect();
    // Each pair at its scenario's own rate, for the regret.
    let own = probe_own(&pairs, scenarios, &bar, par)?;
    let grid_jobs: Vec<(usize, f64)> = pairs
        .iter()
        .enumerate()
        .flat_map(|(p, &(_, s))| opts.grid(s).into_iter().map(move |e| (p, e)))
        .collect();
    let grid = probe_all(&pairs, scenarios, &bar, &grid_jobs, par)?;
    let mut probes: Vec<Vec<Probe>> = Vec::with_capacity(pairs.len());
    let mut at = 0;
    for &(_, s) in &pairs {
        let n = opts.grid(s).len();
        probes.push(grid[at..at + n].to_vec());
        at += n;
    }
    // The main interval of each pair, and its edges to refine.
    let mut main: Vec<Option<(usize, usize)>> = Vec::with_capacity(pairs.len());
    let mut edges: Vec<Edge> = Vec::new();
    for (p, &(i, s)) in pairs.iter().enumerate() {
        let own = s.rate_on(&scenarios[i]).unwrap_or(f64::NAN);
        let runs = runs_of_working(&probes[p]);
        let pick = choose(&runs, &probes[p], own);
        if let Some((a, b)) = pick {
            let g = &probes[p];
            if a > 0 {
                edges.push(Edge {
                    pair: p,
                    works: g[a].rate,
                    fails: g[a - 1].rate,
                });
            }
            if b + 1 < g.len() {
                edges.push(Edge {
                    pair: p,
                    works: g[b].rate,
                    fails: g[b + 1].rate,
                });
            }
        }
        main.push(pick);
    }
    // Bisection, all edges at once, round by round.
    while edges
        .iter()
        .any(|e| (e.works / e.fails).max(e.fails / e.works) > opts.refine_to)
    {
        let open: Vec<usize> = (0..edges.len())
            .filter(|&k| {
                let e = edges[k];
                (e.works / e.fails).max(e.fails / e.works) > opts.refine_to
            })
            .collect();
        let jobs: Vec<(usize, f64)> = open
            .iter()
            .map(|&k| (edges[k].pair, (edges[k].works * edges[k].fails).sqrt()))
            .collect();
        let got = probe_all(&pairs, scenarios, &bar, &jobs, par)?;
        for (&k, pr) in open.iter().zip(got) {
            if pr.works {
                edges[k].works = pr.rate;
            } else {
                edges[k].fails = pr.rate;
            }
            probes[edges[k].pair].push(pr);
        }
    }
    Ok(pairs
        .iter()
        .enumerate()
        .map(|(p, &(i, s))| {
            summarise(
                &scenarios[i],
                s,
                (baseline.id(), bar[i], own[p]),
                &probes[p],
                main[p],
                &edges,
                p,
                opts,
            )
        })
        .collect())
}

/// The working interval to report: the one holding the scenario's own rate, else the one with the
/// lowest late error.
fn choose(runs: &[(usize, usize)], g: &[Probe], own: f64) -> Option<(usize, usize)> {
    let holds = runs
        .iter()
        .find(|&&(a, b)| g[a].rate <= own * (1.0 + 1e-9) && own <= g[b].rate * (1.0 + 1e-9));
    holds.copied().or_else(|| {
        runs.iter().copied().min_by(|x, y| {
            let best = |r: (usize, usize)| {
                g[r.0..=r.1]
                    .iter()
                    .map(|p| p.rms_error_late_m)
                    .fold(f64::INFINITY, f64::min)
            };
            best(*x).total_cmp(&best(*y))
        })
    })
}

/// The row of one pair, from ct's late error and the run at the own rate, its probes and refined
/// edges.
#[allow(clippy::too_many_arguments)]
fn summarise(
    sc: &Scenario,
    s: &ControllerSpec,
    (baseline, bar, at_own): (ControllerId, f64, Probe),
    probes: &[Probe],
    main: Option<(usize, usize)>,
    edges: &[Edge],
    p: usize,
    opts: &MarginOptions,
) -> Margin {
    let grid = &probes[..opts.grid(s).len()];
    let runs = runs_of_working(grid);
    let own = s.rate_on(sc).unwrap_or(f64::NAN);
    let mut sorted = probes.to_vec();
    sorted.sort_by(|a, b| a.rate.total_cmp(&b.rate));
    let (mut lo, mut hi) = (None, None);
    let mut open_above = false;
    if let Some((a, b)) = main {
        lo = Some(grid[a].rate);
        hi = Some(grid[b].rate);
        open_above = b + 1 == grid.len();
        for e in edges.iter().filter(|e| e.pair == p) {
            if e.fails < e.works {
                lo = Some(e.works);
            } else {
                hi = Some(e.works);
            }
        }
    }
    let best = match (lo, hi) {
        (Some(l), Some(h)) => sorted
            .iter()
            .filter(|x| x.works && x.rate >= l && x.rate <= h)
            .min_by(|a, b| a.rms_error_late_m.total_cmp(&b.rms_error_late_m))
            .copied(),
        _ => None,
    };
    Margin {
        controller: s.id(),
        scenario: sc.name.clone(),
        rate_own: own,
        baseline,
        baseline_rms_error_late_m: bar,
        rate_low: lo,
        rate_high: hi,
        rate_best: best.map(|b| b.rate),
        rms_error_late_best_m: best.map(|b| b.rms_error_late_m),
        margin: hi.map(|h| h / own),
        rms_error_late_own_m: (!at_own.diverged).then_some(at_own.rms_error_late_m),
        regret: match (at_own.diverged, best) {
            (false, Some(b)) => Some(at_own.rms_error_late_m / b.rms_error_late_m),
            _ => None,
        },
        converges_anywhere: !runs.is_empty(),
        intervals: runs
            .iter()
            .map(|&(a, b)| (grid[a].rate, grid[b].rate))
            .collect(),
        open_above,
        probes: sorted,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_grid_has_four_points_per_decade_from_1e_minus_5_to_100() {
        let g = log_grid(1e-5, 1e2, MarginOptions::default().per_decade);
        assert_eq!(g.len(), 29);
        assert_eq!((g[0], g[1], g[4], g[28]), (1e-5, 1.778e-5, 1e-4, 100.0));
        for w in g.windows(2) {
            assert!((w[1] / w[0] / 10f64.powf(0.25) - 1.0).abs() < 1e-3);
        }
    }

    #[test]
    fn working_runs_and_the_interval_holding_the_own_eta() {
        let p = |rate: f64, works: bool| Probe {
            rate,
            rms_error_late_m: if works { 1.0 / rate } else { f64::NAN },
            diverged: !works,
            works,
        };
        let g = [
            p(1.0, false),
            p(2.0, true),
            p(3.0, true),
            p(4.0, false),
            p(5.0, true),
            p(6.0, true),
        ];
        assert_eq!(runs_of_working(&g), [(1, 2), (4, 5)]);
        let runs = runs_of_working(&g);
        assert_eq!(choose(&runs, &g, 2.5), Some((1, 2)));
        // Outside every interval: the one with the lowest error (1/6 at rate = 6).
        assert_eq!(choose(&runs, &g, 4.0), Some((4, 5)));
        assert_eq!(choose(&[], &g, 4.0), None);
    }
}
