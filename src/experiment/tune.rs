//! Robust tuning: one rate per controller for a whole suite, chosen from the margins scan by an
//! objective over every scenario (the worst or the median late error relative to ct, or the worst
//! regret against the scenario's best rate, a diverged run counting as the worst), among the rates
//! that keep a given margin to the stability edge in every scenario.

use super::margins::{Grids, Margin};
use crate::control::ControllerId;
use crate::registry::ControllerSpec;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// What the choice minimises over the suite's scenarios.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// The largest ratio to ct.
    Worst,
    /// The median ratio to ct.
    Median,
    /// The largest regret: late error over the best late error of the scan on that scenario
    /// (robust *and* accurate: no scenario far from what its own best rate would give).
    Regret,
}

impl Objective {
    /// What the objective measures, for a fragment's header.
    pub fn measure(self) -> &'static str {
        match self {
            Self::Worst | Self::Median => "the late-error ratio to ct",
            Self::Regret => "the worst regret (late error over the scenario's best rate's)",
        }
    }
}

impl std::str::FromStr for Objective {
    type Err = String;

    /// `worst`, `median` or `regret`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "worst" => Ok(Self::Worst),
            "median" => Ok(Self::Median),
            "regret" => Ok(Self::Regret),
            _ => Err(format!("expected worst, median or regret, got {s:?}")),
        }
    }
}

/// The rate chosen for one controller, and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Choice {
    /// The controller (read also from its old key, `scheme`).
    #[serde(alias = "scheme")]
    pub controller: ControllerId,
    /// The chosen rate (read also from its old key, `eta`).
    #[serde(alias = "eta")]
    pub rate: f64,
    /// What was minimised.
    pub by: Objective,
    /// The objective at it: worst or median late-error ratio to ct, or worst regret (∞ if a run
    /// diverged).
    pub objective: f64,
    /// The smallest margin to the stability edge over the suite at this rate (`rate_high / rate`).
    pub min_margin: f64,
    /// The scenario where that margin is smallest.
    pub tightest: String,
    /// True when this rate keeps the required margin in every scenario; false when no rate of the grid
    /// does, and this is the one with the largest smallest margin instead.
    pub feasible: bool,
    /// True when not even that works in every scenario (its smallest margin is 0): the fragment
    /// then keeps the base's rate rather than write one that fails somewhere, and `rate`,
    /// `objective`, `min_margin` and `tightest` are the base's rate and its results.
    pub kept_base: bool,
    /// When the base's rate is kept, the grid's best rate, which failed somewhere; `None` when
    /// no rate of the grid works on any scenario of the suite (nothing to name).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid_best: Option<f64>,
    /// Scenarios left out of the choice because no rate of the grid works there at all (a joint
    /// limit, say): no rate can be tuned for them, and they would decide every objective alike.
    pub excluded: Vec<String>,
}

impl Choice {
    /// What the choice falls short of, in words; `None` when it keeps the required margin.
    pub fn shortfall(&self) -> Option<&'static str> {
        match (self.feasible, self.kept_base) {
            (true, _) => None,
            (false, true) if self.grid_best.is_none() => {
                Some("NO rate of the grid works on any scenario: the base's rate is kept")
            }
            (false, true) => Some("NO rate works in every scenario: the base's rate is kept"),
            (false, false) => Some("NO rate keeps the margin: the one with the widest is used"),
        }
    }
}

/// The ratio of a controller's late error to ct's at grid point `rate` on one scenario (∞ diverged).
pub fn ratio_at(m: &Margin, rate: f64) -> f64 {
    m.probes
        .iter()
        .find(|p| p.rate == rate)
        .map(|p| {
            if p.diverged {
                f64::INFINITY
            } else {
                p.rms_error_late_m / m.baseline_rms_error_late_m
            }
        })
        .unwrap_or(f64::INFINITY)
}

/// The regret of grid point `rate` on one scenario: its late error over the best of the scan
/// (∞ diverged, or when the scan found no best).
pub fn regret_at(m: &Margin, rate: f64) -> f64 {
    let best = m.rms_error_late_best_m.unwrap_or(f64::NAN);
    let r = m
        .probes
        .iter()
        .find(|p| p.rate == rate && !p.diverged)
        .map_or(f64::NAN, |p| p.rms_error_late_m / best);
    if r.is_nan() { f64::INFINITY } else { r }
}

/// The margin to the stability edge of `rate` on one scenario: the top of the working interval
/// holding `rate` over `rate`, or 0 when `rate` does not work there.
pub fn margin_at(m: &Margin, rate: f64) -> f64 {
    let works = m.probes.iter().any(|p| p.rate == rate && p.works);
    if !works {
        return 0.0;
    }
    // The top of the rate's own interval: the highest working probe above it with none failing between.
    let mut top = rate;
    let mut sorted: Vec<_> = m.probes.iter().filter(|p| p.rate >= rate).collect();
    sorted.sort_by(|a, b| a.rate.total_cmp(&b.rate));
    for p in sorted {
        if !p.works {
            break;
        }
        top = p.rate;
    }
    top / rate
}

/// The objective over a suite's ratios: the worst, or the median (nearest rank, as a sweep's
/// quantiles are); ∞ for none.
pub fn aggregate(v: &mut [f64], objective: Objective) -> f64 {
    if v.is_empty() {
        return f64::INFINITY;
    }
    v.sort_by(f64::total_cmp);
    let p = match objective {
        Objective::Worst | Objective::Regret => 1.0,
        Objective::Median => 0.5,
    };
    super::sweep::quantile(v, p)
}

/// A margin factor (`--min-margin`, `min_margin=`), checked: positive and finite.
pub fn check_factor(x: f64) -> std::result::Result<f64, String> {
    if x > 0.0 && x.is_finite() {
        Ok(x)
    } else {
        Err(format!(
            "expected a positive factor (a margin of 2 keeps η within half of the edge), got {x}"
        ))
    }
}

/// Choose a rate for every controller of `margins` over its grid in `grids`.
pub fn tune(
    margins: &[Margin],
    grids: &Grids,
    objective: Objective,
    min_margin: f64,
) -> Vec<Choice> {
    let mut controllers: Vec<ControllerId> = Vec::new();
    for m in margins {
        if !controllers.contains(&m.controller) {
            controllers.push(m.controller);
        }
    }
    controllers
        .into_iter()
        .map(|s| {
            let excluded: Vec<String> = margins
                .iter()
                .filter(|m| m.controller == s && !m.converges_anywhere)
                .map(|m| m.scenario.clone())
                .collect();
            let mine: Vec<&Margin> = margins
                .iter()
                .filter(|m| m.controller == s && m.converges_anywhere)
                .collect();
            let score = |rate: f64| {
                let mut r: Vec<f64> = mine
                    .iter()
                    .map(|m| match objective {
                        Objective::Regret => regret_at(m, rate),
                        _ => ratio_at(m, rate),
                    })
                    .collect();
                let (mm, tight) = mine
                    .iter()
                    .map(|m| (margin_at(m, rate), m.scenario.clone()))
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .unwrap_or((0.0, String::new()));
                (aggregate(&mut r, objective), mm, tight, rate)
            };
            let grid = grids.get(&s).map(Vec::as_slice).unwrap_or_default();
            let rated: Vec<_> = grid.iter().map(|&e| score(e)).collect();
            let feasible = rated
                .iter()
                .filter(|r| r.1 >= min_margin)
                .min_by(|a, b| a.0.total_cmp(&b.0).then(b.3.total_cmp(&a.3)));
            let (r, ok) = match feasible {
                Some(r) => (r.clone(), true),
                None => (
                    rated
                        .iter()
                        .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.total_cmp(&a.0)))
                        .cloned()
                        .expect("a non-empty grid"),
                    false,
                ),
            };
            let kept_base = !ok && !(r.1 > 0.0);
            if kept_base {
                // Report the rate that is kept, with its own results, not the grid's best
                // (which, when nothing converges anywhere, is merely the top of the grid).
                let all: Vec<&Margin> = margins.iter().filter(|m| m.controller == s).collect();
                let at_base = if mine.is_empty() { &all } else { &mine };
                let (objective_at, mm, tight) = at_base_rate(at_base, objective);
                return Choice {
                    controller: s,
                    by: objective,
                    rate: all.first().map_or(r.3, |m| m.rate_own),
                    objective: objective_at,
                    min_margin: mm,
                    tightest: tight,
                    feasible: false,
                    kept_base,
                    grid_best: (!mine.is_empty()).then_some(r.3),
                    excluded,
                };
            }
            Choice {
                controller: s,
                by: objective,
                rate: r.3,
                objective: r.0,
                min_margin: r.1,
                tightest: r.2,
                feasible: ok,
                kept_base,
                grid_best: None,
                excluded,
            }
        })
        .collect()
}

/// The objective, the smallest margin and its scenario at each scenario's own rate (the run
/// margins makes at it, for the regret), over `margins`.
fn at_base_rate(margins: &[&Margin], objective: Objective) -> (f64, f64, String) {
    let mut v: Vec<f64> = margins
        .iter()
        .map(|m| match objective {
            Objective::Regret => m.regret,
            _ => m
                .rms_error_late_own_m
                .map(|e| e / m.baseline_rms_error_late_m),
        })
        .map(|x| x.filter(|x| !x.is_nan()).unwrap_or(f64::INFINITY))
        .collect();
    let (mm, tight) = margins
        .iter()
        .map(|m| (m.margin.unwrap_or(0.0), m.scenario.clone()))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap_or((0.0, String::new()));
    (aggregate(&mut v, objective), mm, tight)
}

/// The scenario keys that set a controller's learning rate to `rate` on `sc`, as (table, key,
/// value): η for the NN schemes, γ for `adaptive`, f and g (keeping their ratio) for `lewis`.
pub fn rate_entries(sc: &Scenario, c: &ControllerSpec, rate: f64) -> Vec<(String, String, f64)> {
    let mut t = sc.clone();
    c.set_rate(&mut t, rate);
    let (Some(spec), Some(r)) = (c.table(), c.rate()) else {
        return Vec::new();
    };
    let own = spec.effective(&t);
    r.keys
        .iter()
        .map(|k| {
            let (table, key) = match k.rsplit_once('.') {
                Some((inner, key)) => (format!("{}.{inner}", spec.path()), key.to_string()),
                None => (spec.path(), k.clone()),
            };
            let mut v = &toml::Value::Table(own.clone());
            for part in k.split('.') {
                v = &v[part];
            }
            (table, key, v.as_float().unwrap_or(rate))
        })
        .collect()
}

/// The choice as a scenario file that `base =` can use: `base` (if any), `name`, the suite's own
/// overrides (a robust law given with `--with`, say) and the rate tables (`sc` is a scenario of
/// the suite, for rates that are set through more than one key).
pub fn fragment(
    choices: &[Choice],
    controllers: &[std::sync::Arc<ControllerSpec>],
    sc: &Scenario,
    overrides: &toml::Table,
    command: &str,
    base: Option<&str>,
    name: &str,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Learning rates tuned for robustness by `{command}` (armlab {}).",
        env!("CARGO_PKG_VERSION")
    );
    let measure = choices
        .first()
        .map(|c| c.by.measure())
        .unwrap_or(Objective::Worst.measure());
    let _ = writeln!(
        s,
        "# Each rate minimises {measure} over the suite, among the rates that keep\n# the required margin to the stability edge in every scenario. Use it as a base, or run a\n# suite `--with` this file."
    );
    for c in choices {
        let _ = writeln!(
            s,
            "#   {}: {}, objective {:.4}, smallest margin {}× (on {}){}",
            c.controller,
            c.rate,
            c.objective,
            crate::text::short(c.min_margin),
            c.tightest,
            c.shortfall().map(|t| format!(" — {t}")).unwrap_or_default()
        );
        if !c.excluded.is_empty() {
            let _ = writeln!(
                s,
                "#     left out ({} converges nowhere there): {}",
                c.controller,
                c.excluded.join(", ")
            );
        }
    }
    let mut t = toml::Table::new();
    if let Some(b) = base {
        t.insert("base".into(), b.into());
    }
    t.insert("name".into(), name.into());
    let mut rest = overrides.clone();
    for c in choices.iter().filter(|c| !c.kept_base) {
        let Some(spec) = controllers.iter().find(|s| s.id() == c.controller) else {
            continue;
        };
        for (table, k, v) in rate_entries(sc, spec, c.rate) {
            let mut at = &mut rest;
            for part in table.split('.') {
                at = at
                    .entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                    .as_table_mut()
                    .expect("rate tables are tables");
            }
            at.insert(k, v.into());
        }
    }
    for (k, v) in rest {
        t.insert(k, v);
    }
    s + &toml::to_string(&t).expect("a table serialises")
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::experiment::margins::Probe;

    /// A scan of `controller` on `scenario` against ct's late error of 1 m: `(rate, ratio to ct, works)`
    /// per grid point, a ratio of ∞ meaning the run diverged.
    pub(crate) fn scan(scenario: &str, probes: &[(f64, f64, bool)]) -> Margin {
        let probes: Vec<Probe> = probes
            .iter()
            .map(|&(rate, ratio, works)| Probe {
                rate,
                rms_error_late_m: if ratio.is_finite() { ratio } else { f64::NAN },
                diverged: !ratio.is_finite(),
                works,
            })
            .collect();
        // The best late error of the scan, over the working runs (as `margins` finds it).
        let best = probes
            .iter()
            .filter(|p| p.works)
            .map(|p| p.rms_error_late_m)
            .reduce(f64::min);
        Margin {
            controller: ControllerId::new("u"),
            scenario: scenario.into(),
            rate_own: 0.1,
            baseline: ControllerId::new("ct"),
            baseline_rms_error_late_m: 1.0,
            rate_low: None,
            rate_high: None,
            rate_best: None,
            rms_error_late_best_m: best,
            margin: None,
            rms_error_late_own_m: None,
            regret: None,
            converges_anywhere: probes.iter().any(|p| p.works),
            intervals: Vec::new(),
            open_above: false,
            probes,
        }
    }

    fn opts() -> Grids {
        [(ControllerId::new("u"), vec![0.1, 0.2, 0.4, 0.8])].into()
    }

    const INF: f64 = f64::INFINITY;

    /// A works up to 0.4 and diverges at 0.8; B works everywhere; C converges nowhere.
    fn suite() -> Vec<Margin> {
        vec![
            scan(
                "a",
                &[
                    (0.1, 0.5, true),
                    (0.2, 0.3, true),
                    (0.4, 0.2, true),
                    (0.8, INF, false),
                ],
            ),
            scan(
                "b",
                &[
                    (0.1, 0.6, true),
                    (0.2, 0.4, true),
                    (0.4, 0.3, true),
                    (0.8, 0.25, true),
                ],
            ),
            scan(
                "c",
                &[
                    (0.1, 2.0, false),
                    (0.2, 3.0, false),
                    (0.4, INF, false),
                    (0.8, INF, false),
                ],
            ),
        ]
    }

    #[test]
    fn the_best_rate_that_keeps_the_margin_everywhere_is_chosen() {
        // Margins (edge / rate): on a 4, 2, 1, 0 and on b 8, 4, 2, 1; a margin of 2 leaves 0.1 and
        // 0.2, whose worst ratios are 0.6 and 0.4.
        let c = &tune(&suite(), &opts(), Objective::Worst, 2.0)[0];
        assert_eq!((c.rate, c.objective, c.min_margin), (0.2, 0.4, 2.0));
        assert_eq!(c.tightest, "a");
        assert!(c.feasible && !c.kept_base && c.shortfall().is_none());
        // The scenario where nothing works is left out and named, not counted as the worst.
        assert_eq!(c.excluded, ["c"]);
        // The median of two is the lower (nearest rank): 0.3 at 0.2 against 0.5 at 0.1.
        let m = &tune(&suite(), &opts(), Objective::Median, 2.0)[0];
        assert_eq!((m.rate, m.objective), (0.2, 0.3));
        // Without a margin to keep, 0.4 is best (worst ratio 0.3) though it sits at a's edge.
        let free = &tune(&suite(), &opts(), Objective::Worst, 1.0)[0];
        assert_eq!(
            (free.rate, free.objective, free.min_margin),
            (0.4, 0.3, 1.0)
        );
    }

    #[test]
    fn with_no_rate_keeping_the_margin_the_widest_is_taken_if_it_works_everywhere() {
        let c = &tune(&suite(), &opts(), Objective::Worst, 5.0)[0];
        assert_eq!((c.rate, c.min_margin), (0.1, 4.0));
        assert!(!c.feasible && !c.kept_base);
        assert!(c.shortfall().unwrap().contains("widest"));
        // When every rate fails somewhere (d works only where a diverges), the base's is kept.
        let mut s = suite();
        s.push(scan(
            "d",
            &[
                (0.1, 2.0, false),
                (0.2, 2.0, false),
                (0.4, 2.0, false),
                (0.8, 0.9, true),
            ],
        ));
        let k = &tune(&s, &opts(), Objective::Worst, 2.0)[0];
        assert_eq!(k.min_margin, 0.0);
        assert!(!k.feasible && k.kept_base);
        assert!(k.shortfall().unwrap().contains("base's rate is kept"));
        // The rate reported is the one kept, the base's (0.1 in `scan`), and the grid's best
        // (which fails somewhere) is named beside it.
        assert_eq!(k.rate, 0.1);
        assert!(k.grid_best.is_some());
    }

    #[test]
    fn when_every_run_diverges_the_base_rate_is_reported_not_the_top_of_the_grid() {
        // Issue 28: with nothing converging anywhere, tune reported `kept_base` with rate = the
        // top of the grid (100 000 for a user's rate) and "best of the grid: 100".
        let all_diverge: Vec<Margin> = ["a", "b"]
            .iter()
            .map(|n| {
                scan(
                    n,
                    &[
                        (0.1, INF, false),
                        (0.2, INF, false),
                        (0.4, INF, false),
                        (0.8, INF, false),
                    ],
                )
            })
            .collect();
        for objective in [Objective::Worst, Objective::Median, Objective::Regret] {
            let c = &tune(&all_diverge, &opts(), objective, 2.0)[0];
            assert!(c.kept_base && !c.feasible);
            assert_eq!(c.rate, 0.1, "the base's own rate, not 0.8");
            assert_eq!(c.grid_best, None);
            assert_eq!(c.objective, INF);
            assert!(
                c.shortfall()
                    .unwrap()
                    .contains("NO rate of the grid works on any scenario")
            );
            let table = crate::output::markdown::tune_table(std::slice::from_ref(c));
            assert!(
                table.contains("base's 0.1 (no rate of the grid works anywhere)"),
                "{table}"
            );
            assert!(!table.contains("best of the grid"), "{table}");
        }
    }

    #[test]
    fn regret_weighs_each_scenario_against_its_own_best_rate() {
        // e is easy at every rate (ratios to ct ≤ 0.3) but best by far at 0.1: its regret is
        // 1, 10, 20, 30. Worst ratio to ct ignores it and takes 0.2 (0.4 against 0.6); regret
        // takes 0.1 (worst regret 2.5, on a, against 10 on e at 0.2).
        let mut s = suite();
        s.push(scan(
            "e",
            &[
                (0.1, 0.01, true),
                (0.2, 0.1, true),
                (0.4, 0.2, true),
                (0.8, 0.3, true),
            ],
        ));
        let w = &tune(&s, &opts(), Objective::Worst, 2.0)[0];
        assert_eq!((w.rate, w.objective), (0.2, 0.4));
        let r = &tune(&s, &opts(), Objective::Regret, 2.0)[0];
        assert_eq!((r.rate, r.objective, r.by), (0.1, 2.5, Objective::Regret));
        // Against each scenario's best: a's 0.2 at 0.4 gives regret exactly 1 there.
        assert_eq!(regret_at(&s[0], 0.4), 1.0);
        assert_eq!(regret_at(&s[0], 0.8), f64::INFINITY, "diverged");
        // Without a margin to keep, 0.4's worst regret is 1.5 on b... and 20 on e: 0.1 still.
        let free = &tune(&s, &opts(), Objective::Regret, 1.0)[0];
        assert_eq!(free.rate, 0.1);
        assert_eq!("regret".parse::<Objective>(), Ok(Objective::Regret));
        assert!("best".parse::<Objective>().unwrap_err().contains("regret"));
    }

    #[test]
    fn equal_objectives_go_to_the_larger_rate() {
        let s = vec![scan(
            "a",
            &[
                (0.1, 0.5, true),
                (0.2, 0.5, true),
                (0.4, 0.5, true),
                (0.8, 0.5, true),
            ],
        )];
        let c = &tune(&s, &opts(), Objective::Worst, 2.0)[0];
        // 0.8 is the edge itself (margin 1); of 0.1, 0.2 and 0.4 (margins 8, 4, 2) the largest.
        assert_eq!((c.rate, c.min_margin), (0.4, 2.0));
    }
}
