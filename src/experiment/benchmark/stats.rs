//! Scores and their uncertainty, as rliable computes them (Agarwal et al., "Deep Reinforcement
//! Learning at the Edge of the Statistical Precipice", NeurIPS 2021): the normalised score of a
//! run, aggregates over runs (mean, interquartile mean, median), stratified-bootstrap confidence
//! intervals (scenarios are the strata, seeds are resampled within each), the probability of
//! improvement, and performance profiles.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The regret floor ε of a scenario: max(floor, fraction · e_ct).
pub fn floor(floor_m: f64, ct_fraction: f64, e_ct_m: f64) -> f64 {
    let from_ct = if e_ct_m.is_finite() {
        ct_fraction * e_ct_m
    } else {
        0.0
    };
    floor_m.max(from_ct)
}

/// Floor-regret R = (e + ε) / (e* + ε): how many times the run's late error exceeds the best of
/// the reference set, with both raised by the floor, so that errors at the level of roundoff
/// (1e-16 m) cannot make a ratio of noise. ∞ for a diverged run (`e` = None).
pub fn regret(e: Option<f64>, e_star: f64, eps: f64) -> f64 {
    match e {
        Some(e) if e.is_finite() => (e + eps) / (e_star + eps),
        _ => f64::INFINITY,
    }
}

/// The normalised score s = max(0, 1 − log10(R) / span): 1 at the best of the reference set,
/// 0 at `span` decades of regret or worse and for a diverged run, above 1 for a run that beats
/// the reference set.
pub fn score(r: f64, span: f64) -> f64 {
    if r.is_finite() {
        (1.0 - r.log10() / span).max(0.0)
    } else {
        0.0
    }
}

/// The interquartile mean of `v` (sorted in place): the mean of the middle half, with the
/// quarter at each end trimmed as `scipy.stats.trim_mean(v, 0.25)` does (rliable's IQM).
pub fn iqm(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let cut = n / 4;
    let mid = &v[cut..n - cut];
    mid.iter().sum::<f64>() / mid.len().max(1) as f64
}

/// The median of `v` (sorted in place).
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The mean of `v`.
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// A point estimate and its confidence interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// The estimate on the runs as they are.
    pub value: f64,
    /// The lower end of the interval.
    pub lo: f64,
    /// The upper end.
    pub hi: f64,
}

/// The three aggregates of one entry's scores.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Aggregates {
    /// The mean.
    pub mean: Estimate,
    /// The interquartile mean.
    pub iqm: Estimate,
    /// The median.
    pub median: Estimate,
}

/// Scores by stratum (scenario), each the scores of its seeds.
pub type Strata = Vec<Vec<f64>>;

/// One stratified-bootstrap resample: each stratum's seeds drawn with replacement.
fn resample(strata: &Strata, rng: &mut ChaCha8Rng, out: &mut Vec<f64>) {
    out.clear();
    for s in strata {
        for _ in 0..s.len() {
            out.push(s[rng.gen_range(0..s.len())]);
        }
    }
}

/// The percentile interval of `stats` at `confidence`.
fn interval(stats: &mut [f64], confidence: f64) -> (f64, f64) {
    stats.sort_by(f64::total_cmp);
    let n = stats.len();
    let a = (1.0 - confidence) / 2.0;
    let at = |q: f64| stats[((q * n as f64).floor() as usize).min(n - 1)];
    (at(a), at(1.0 - a))
}

/// A seed for the bootstrap of `name`: the protocol's seed mixed with the name, so that each
/// entry's intervals do not depend on which other entries ran.
pub fn seed_for(base: u64, name: &str) -> u64 {
    name.bytes().fold(base ^ 0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The mean, IQM and median of the scores in `strata`, each with its stratified-bootstrap
/// interval of `samples` resamples.
pub fn aggregates(strata: &Strata, samples: usize, confidence: f64, seed: u64) -> Aggregates {
    let all: Vec<f64> = strata.iter().flatten().copied().collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut means, mut iqms, mut medians) = (
        Vec::with_capacity(samples),
        Vec::with_capacity(samples),
        Vec::with_capacity(samples),
    );
    let mut buf = Vec::with_capacity(all.len());
    for _ in 0..samples {
        resample(strata, &mut rng, &mut buf);
        means.push(mean(&buf));
        iqms.push(iqm(&mut buf));
        medians.push(median(&mut buf));
    }
    let est = |value: f64, stats: &mut Vec<f64>| {
        let (lo, hi) = interval(stats, confidence);
        Estimate { value, lo, hi }
    };
    Aggregates {
        mean: est(mean(&all), &mut means),
        iqm: est(iqm(&mut all.clone()), &mut iqms),
        median: est(median(&mut all.clone()), &mut medians),
    }
}

/// Scores closer than this are a tie in P(X > Y): a score of 10⁻⁹ is a floor-regret factor of
/// 1 + 7·10⁻⁹, so nearer scores differ by the rounding of two equal laws' arithmetic (a Python
/// copy of ct against the built-in ct differs in the 16th digit), not by what the laws do.
pub const TIE: f64 = 1e-9;

/// P(X > Y) on one stratum: the chance that a run of X scores above a run of Y, ties (within
/// [`TIE`]) counting half (the Mann–Whitney statistic over n·m pairs).
fn p_greater(x: &[f64], y: &[f64]) -> f64 {
    let mut s = 0.0;
    for a in x {
        for b in y {
            s += if (a - b).abs() <= TIE {
                0.5
            } else if a > b {
                1.0
            } else {
                0.0
            };
        }
    }
    s / (x.len() * y.len()).max(1) as f64
}

/// The probability of improvement of X over Y: P(X > Y) averaged over the strata both ran (the
/// same scenarios), with its stratified-bootstrap interval (X's and Y's seeds resampled
/// independently).
pub fn improvement(x: &Strata, y: &Strata, samples: usize, confidence: f64, seed: u64) -> Estimate {
    let point = |x: &[Vec<f64>], y: &[Vec<f64>]| {
        x.iter().zip(y).map(|(a, b)| p_greater(a, b)).sum::<f64>() / x.len().max(1) as f64
    };
    let value = point(x, y);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut stats = Vec::with_capacity(samples);
    let (mut xs, mut ys): (Strata, Strata) = (x.clone(), y.clone());
    for _ in 0..samples {
        for (dst, src) in xs.iter_mut().zip(x).chain(ys.iter_mut().zip(y)) {
            for d in dst.iter_mut() {
                *d = src[rng.gen_range(0..src.len())];
            }
        }
        stats.push(point(&xs, &ys));
    }
    let (lo, hi) = interval(&mut stats, confidence);
    Estimate { value, lo, hi }
}

/// A performance profile: at each threshold τ, the fraction of runs scoring above it, with its
/// stratified-bootstrap interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    /// The thresholds.
    pub tau: Vec<f64>,
    /// The fraction of runs above each.
    pub fraction: Vec<f64>,
    /// Lower ends of the intervals.
    pub lo: Vec<f64>,
    /// Upper ends.
    pub hi: Vec<f64>,
}

/// The thresholds of every profile: 0 to 1.2 in steps of 0.02.
pub fn profile_taus() -> Vec<f64> {
    (0..=60).map(|i| i as f64 * 0.02).collect()
}

/// The performance profile of the scores in `strata`.
pub fn profile(strata: &Strata, samples: usize, confidence: f64, seed: u64) -> Profile {
    let tau = profile_taus();
    let above = |v: &[f64], t: f64| v.iter().filter(|&&s| s > t).count() as f64 / v.len() as f64;
    let all: Vec<f64> = strata.iter().flatten().copied().collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut per_tau: Vec<Vec<f64>> = vec![Vec::with_capacity(samples); tau.len()];
    let mut buf = Vec::new();
    for _ in 0..samples {
        resample(strata, &mut rng, &mut buf);
        for (k, &t) in tau.iter().enumerate() {
            per_tau[k].push(above(&buf, t));
        }
    }
    let (mut lo, mut hi) = (Vec::new(), Vec::new());
    for stats in per_tau.iter_mut() {
        let (l, h) = interval(stats, confidence);
        lo.push(l);
        hi.push(h);
    }
    Profile {
        fraction: tau.iter().map(|&t| above(&all, t)).collect(),
        tau,
        lo,
        hi,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_floor_keeps_roundoff_from_making_a_regret_and_scores_span_their_decades() {
        // The review's case: a best of 2.2e-16 m and an own error of 1.1e-14 m are both noise;
        // with the 1 nm floor the regret is 1.01, not 50.
        let eps = floor(1e-9, 1e-3, 8.4e-3);
        assert_eq!(eps, 8.4e-6);
        assert!((regret(Some(1.1e-14), 2.2e-16, 1e-9) - 1.0).abs() < 1.1e-5);
        assert!(regret(None, 1e-6, eps).is_infinite());
        assert_eq!(score(1.0, 3.0), 1.0);
        assert!((score(10.0, 3.0) - 2.0 / 3.0).abs() < 1e-15);
        assert_eq!(score(1e4, 3.0), 0.0);
        assert_eq!(score(f64::INFINITY, 3.0), 0.0);
        assert!(score(0.5, 3.0) > 1.0);
    }

    #[test]
    fn iqm_trims_a_quarter_at_each_end_and_the_median_is_the_middle() {
        let mut v = vec![9.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0];
        // Sorted 1 2 3 4 5 6 9 100: the middle half is 3 4 5 6.
        assert_eq!(iqm(&mut v), 4.5);
        assert_eq!(median(&mut v), 4.5);
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
    }

    #[test]
    fn the_bootstrap_interval_holds_the_estimate_and_shrinks_with_more_seeds() {
        let strata = |seeds: usize| -> Strata {
            (0..10)
                .map(|s| {
                    (0..seeds)
                        .map(|k| 0.5 + 0.02 * s as f64 + 0.1 * ((k * 7 + s * 3) % 5) as f64)
                        .collect()
                })
                .collect()
        };
        let (few, many) = (strata(5), strata(40));
        let a = aggregates(&few, 2000, 0.95, 1);
        let b = aggregates(&many, 2000, 0.95, 1);
        for e in [a.mean, a.iqm, a.median] {
            assert!(e.lo <= e.value && e.value <= e.hi, "{e:?}");
        }
        assert!(
            b.mean.hi - b.mean.lo < 0.6 * (a.mean.hi - a.mean.lo),
            "{a:?} {b:?}"
        );
        // The same seed gives the same interval.
        assert_eq!(a, aggregates(&few, 2000, 0.95, 1));
    }

    #[test]
    fn probability_of_improvement_is_one_half_against_itself_and_one_for_a_clear_winner() {
        let x: Strata = vec![vec![0.9, 0.8, 0.85], vec![0.7, 0.75, 0.72]];
        let y: Strata = vec![vec![0.1, 0.2, 0.15], vec![0.3, 0.25, 0.2]];
        assert_eq!(improvement(&x, &x, 500, 0.95, 3).value, 0.5);
        // A copy that differs only by rounding is no improvement either way.
        let rounded: Strata = x
            .iter()
            .map(|s| s.iter().map(|v| v + 1e-15).collect())
            .collect();
        assert_eq!(improvement(&rounded, &x, 500, 0.95, 3).value, 0.5);
        let p = improvement(&x, &y, 500, 0.95, 3);
        assert_eq!((p.value, p.lo, p.hi), (1.0, 1.0, 1.0));
        let q = improvement(&y, &x, 500, 0.95, 3);
        assert_eq!(q.value, 0.0);
    }

    #[test]
    fn a_profile_falls_from_the_share_of_runs_that_did_not_fail() {
        let strata: Strata = vec![vec![0.0, 0.5, 1.0, 1.0], vec![0.25, 0.75, 0.0, 1.1]];
        let p = profile(&strata, 200, 0.95, 5);
        assert_eq!(p.fraction[0], 6.0 / 8.0); // above τ = 0: every run but the two zeros
        assert!(p.fraction.windows(2).all(|w| w[1] <= w[0]));
        assert_eq!(*p.fraction.last().unwrap(), 0.0); // nothing above 1.2
        for k in 0..p.tau.len() {
            assert!(p.lo[k] <= p.fraction[k] + 1e-12 && p.fraction[k] <= p.hi[k] + 1e-12);
        }
    }
}
