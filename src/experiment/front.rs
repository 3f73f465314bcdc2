//! Robust and accurate: for one learning law and one controller, every rate of the grid judged on
//! a tuning suite and a held-out suite at once — its smallest margin to the stability edge on the
//! tuning suite, and on each suite its worst and median regret, the scenarios it converges on and
//! its worst ratio to ct — and the Pareto front of margin against worst regret.
//!
//! Everything comes from two margins scans (one per suite), whose probes hold every grid rate on
//! every scenario; nothing is rerun.

use super::margins::{Grids, Margin};
use super::tune::{Choice, Objective, aggregate, margin_at, ratio_at, regret_at, tune};
use crate::control::ControllerId;
use serde::{Deserialize, Serialize};

/// One controller at one rate over one suite.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SuiteStats {
    /// Scenarios of the suite.
    pub scenarios: usize,
    /// Scenarios where no rate of the grid works (the controller cannot be tuned for them); left
    /// out of the regret and the ratio, as `tune` leaves them out.
    pub excluded: Vec<String>,
    /// Scenarios where the run at this rate does not diverge (of all `scenarios`).
    pub converged: usize,
    /// The worst regret over the scenarios not excluded (∞: one diverged).
    pub worst_regret: f64,
    /// The scenario with that regret.
    pub binding: String,
    /// The median regret (nearest rank).
    pub median_regret: f64,
    /// The worst ratio of late error to ct over the scenarios not excluded.
    pub worst_ratio: f64,
    /// The scenario with that ratio.
    pub binding_ratio: String,
}

/// The statistics of `controller` at grid rate `rate` over the rows of one suite.
pub fn suite_stats(rows: &[Margin], controller: ControllerId, rate: f64) -> SuiteStats {
    let mine: Vec<&Margin> = rows.iter().filter(|m| m.controller == controller).collect();
    let kept: Vec<&&Margin> = mine.iter().filter(|m| m.converges_anywhere).collect();
    let worst = |f: &dyn Fn(&Margin) -> f64| {
        kept.iter()
            .map(|m| (f(m), m.scenario.clone()))
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap_or((f64::INFINITY, String::new()))
    };
    let (worst_regret, binding) = worst(&|m| regret_at(m, rate));
    let (worst_ratio, binding_ratio) = worst(&|m| ratio_at(m, rate));
    let mut regrets: Vec<f64> = kept.iter().map(|m| regret_at(m, rate)).collect();
    SuiteStats {
        scenarios: mine.len(),
        excluded: mine
            .iter()
            .filter(|m| !m.converges_anywhere)
            .map(|m| m.scenario.clone())
            .collect(),
        converged: mine
            .iter()
            .filter(|m| m.probes.iter().any(|p| p.rate == rate && !p.diverged))
            .count(),
        worst_regret,
        binding,
        median_regret: aggregate(&mut regrets, Objective::Median),
        worst_ratio,
        binding_ratio,
    }
}

/// One rate of one controller, judged on both suites.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Setting {
    /// The controller (read also from its old key, `scheme`).
    #[serde(alias = "scheme")]
    pub controller: ControllerId,
    /// The rate (read also from its old key, `eta`).
    #[serde(alias = "eta")]
    pub rate: f64,
    /// The smallest margin to the stability edge over the tuning suite (0 where it does not work).
    pub min_margin: f64,
    /// The scenario of the tuning suite where that margin is smallest.
    pub tightest: String,
    /// On the tuning suite.
    pub tuning: SuiteStats,
    /// On the held-out suite.
    pub held_out: SuiteStats,
    /// True when no other rate of the grid has at least this margin and a lower worst regret
    /// over both suites (with one of the two strictly better).
    pub on_front: bool,
}

impl Setting {
    /// The worst regret over both suites.
    pub fn worst_regret(&self) -> f64 {
        self.tuning.worst_regret.max(self.held_out.worst_regret)
    }
}

/// Every grid rate of `controller`, judged on the tuning rows and the held-out rows, with the
/// Pareto front of (margin ↑, worst regret over both suites ↓) marked.
pub fn settings(
    tuning: &[Margin],
    held_out: &[Margin],
    grids: &Grids,
    controller: ControllerId,
) -> Vec<Setting> {
    let grid = grids
        .get(&controller)
        .map(Vec::as_slice)
        .unwrap_or_default();
    let mine: Vec<&Margin> = tuning
        .iter()
        .filter(|m| m.controller == controller && m.converges_anywhere)
        .collect();
    let mut out: Vec<Setting> = grid
        .iter()
        .map(|&rate| {
            let (min_margin, tightest) = mine
                .iter()
                .map(|m| (margin_at(m, rate), m.scenario.clone()))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .unwrap_or((0.0, String::new()));
            Setting {
                controller,
                rate,
                min_margin,
                tightest,
                tuning: suite_stats(tuning, controller, rate),
                held_out: suite_stats(held_out, controller, rate),
                on_front: false,
            }
        })
        .collect();
    let keys: Vec<(f64, f64)> = out
        .iter()
        .map(|s| (s.min_margin, s.worst_regret()))
        .collect();
    for (k, s) in out.iter_mut().enumerate() {
        let (m, r) = keys[k];
        let dominated = keys
            .iter()
            .any(|&(m2, r2)| m2 >= m && r2 <= r && (m2 > m || r2 < r));
        s.on_front = m > 0.0 && r.is_finite() && !dominated;
    }
    out
}

/// The choice `tune --objective regret --min-margin min_margin` makes on the tuning rows, and
/// the setting it picks, for every controller of the rows.
pub fn tuned(
    tuning: &[Margin],
    held_out: &[Margin],
    grids: &Grids,
    min_margin: f64,
) -> Vec<(Choice, Setting)> {
    tune(tuning, grids, Objective::Regret, min_margin)
        .into_iter()
        .map(|c| {
            let s = settings(tuning, held_out, grids, c.controller)
                .into_iter()
                .find(|s| s.rate == c.rate)
                .expect("the choice is a grid rate");
            (c, s)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::experiment::tune::tests::scan;

    const INF: f64 = f64::INFINITY;

    #[test]
    fn each_rate_is_judged_on_both_suites_and_the_front_keeps_the_undominated() {
        let grids: Grids = [(ControllerId::new("u"), vec![0.1, 0.2, 0.4, 0.8])].into();
        // Tuning: a's edge is 0.4 (margins 4, 2, 1, 0), b works everywhere; c nowhere.
        let tuning = vec![
            scan(
                "a",
                &[
                    (0.1, 0.4, true),
                    (0.2, 0.2, true),
                    (0.4, 0.1, true),
                    (0.8, INF, false),
                ],
            ),
            scan(
                "b",
                &[
                    (0.1, 0.5, true),
                    (0.2, 0.3, true),
                    (0.4, 0.25, true),
                    (0.8, 0.2, true),
                ],
            ),
            scan(
                "c",
                &[
                    (0.1, 2.0, false),
                    (0.2, 2.0, false),
                    (0.4, INF, false),
                    (0.8, INF, false),
                ],
            ),
        ];
        // Held out: h is best at 0.2 (0.05) and worse at 0.4 (0.5).
        let held = vec![scan(
            "h",
            &[
                (0.1, 0.1, true),
                (0.2, 0.05, true),
                (0.4, 0.5, true),
                (0.8, INF, false),
            ],
        )];
        let s = settings(&tuning, &held, &grids, ControllerId::new("u"));
        let at = |rate: f64| s.iter().find(|x| x.rate == rate).unwrap();
        // 0.1: regrets a 4, b 2.5, h 2; margin 4 (a: 0.4/0.1).
        let x = at(0.1);
        assert_eq!((x.min_margin, x.tightest.as_str()), (4.0, "a"));
        assert_eq!(
            (x.tuning.worst_regret, x.tuning.binding.as_str()),
            (4.0, "a")
        );
        assert_eq!(x.tuning.median_regret, 2.5);
        assert_eq!(x.tuning.excluded, ["c"]);
        assert_eq!((x.tuning.converged, x.tuning.scenarios), (3, 3));
        assert_eq!((x.tuning.worst_ratio, x.held_out.worst_regret), (0.5, 2.0));
        // 0.4: a at its edge (margin 1), h's regret 10 binds.
        let y = at(0.4);
        assert_eq!(
            (y.min_margin, y.worst_regret(), y.held_out.binding.as_str()),
            (1.0, 10.0, "h")
        );
        // 0.8 diverges on a, c and h: margin 0, regret ∞, one of three tuning runs converges.
        let z = at(0.8);
        assert_eq!(
            (z.min_margin, z.worst_regret(), z.tuning.converged),
            (0.0, INF, 1)
        );
        // 0.2: margin 2, worst regret max(2, 1.5, 1) = 2. The front: 0.1 (margin 4, regret 4)
        // and 0.2 (2, 2); 0.4 (1, 10) is dominated by 0.2, 0.8 diverges.
        let front: Vec<f64> = s.iter().filter(|x| x.on_front).map(|x| x.rate).collect();
        assert_eq!(front, [0.1, 0.2]);
        // Tuned for regret under a margin of 2 on the tuning suite: 0.2.
        let t = tuned(&tuning, &held, &grids, 2.0);
        assert_eq!((t[0].0.rate, t[0].1.worst_regret()), (0.2, 2.0));
    }
}
