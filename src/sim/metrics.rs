//! Run metrics, accumulated at control instants, and the run summary.

use crate::control::ControllerId;
use serde::{Deserialize, Serialize};

/// ‖E‖ must stay under this, in m, for the run to count as converged.
pub const CONVERGE_THRESHOLD_M: f64 = 0.005;

/// JSON has no NaN: a non-finite number is written as `null`, and `null` reads back as NaN.
pub(crate) mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    /// A finite number as itself, any other as `null`.
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    /// A number, or NaN for `null`.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// The summary of one run. Field names are stable: they are the JSON and CSV columns.
///
/// An RMS over an empty window (the second half of a run that diverged early) is NaN, written as
/// `null` in JSON.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// The controller (`ct`, `tau`, `force`, `u`, `xd`, `oracle`, `adaptive`, `lewis`, or one a
    /// user registered); read also from its old key, `scheme`.
    #[serde(alias = "scheme")]
    pub controller: ControllerId,
    /// RMS of ‖E‖ over the whole run, in m.
    #[serde(with = "nan_as_null")]
    pub rms_error_m: f64,
    /// RMS of ‖E‖ over the second half of the run, in m.
    #[serde(with = "nan_as_null")]
    pub rms_error_late_m: f64,
    /// Largest ‖E‖, in m.
    #[serde(with = "nan_as_null")]
    pub max_error_m: f64,
    /// RMS of ‖E‖ over the final second, in m.
    #[serde(with = "nan_as_null")]
    pub final_error_m: f64,
    /// First time after which ‖E‖ stays under 5 mm, in s; `null` if it never does.
    pub converge_time_s: Option<f64>,
    /// RMS of ‖v‖, the training signal, in m/s².
    #[serde(with = "nan_as_null")]
    pub rms_v: f64,
    /// RMS of ‖Φ‖, in the unit of where Φ enters (N·m, N, m/s² or m).
    #[serde(with = "nan_as_null")]
    pub rms_phi: f64,
    /// Largest |τ_i| over joints and time, in N·m.
    #[serde(with = "nan_as_null")]
    pub peak_torque_nm: f64,
    /// True when the run stopped early on a non-finite or exploding state.
    pub diverged: bool,
    /// Physics steps taken.
    pub steps: u64,
    /// Wall-clock time of the run, in s (not part of the deterministic result).
    #[serde(with = "nan_as_null")]
    pub wall_s: f64,
    /// Physics steps per wall-clock second.
    #[serde(with = "nan_as_null")]
    pub steps_per_s: f64,
}

/// Running sums for a [`Summary`], fed once per control instant.
#[derive(Clone, Debug, Default)]
pub struct Metrics {
    duration_s: f64,
    n: u64,
    sum_e2: f64,
    n_late: u64,
    sum_e2_late: f64,
    n_final: u64,
    sum_e2_final: f64,
    max_e: f64,
    /// Time of the first sample after the last one at or above the threshold.
    converged_since: Option<f64>,
    sum_v2: f64,
    sum_phi2: f64,
    peak_tau: f64,
}

impl Metrics {
    /// Metrics for a run of `duration_s` (which sets the second half and the final second).
    pub fn new(duration_s: f64) -> Self {
        Self {
            duration_s,
            ..Self::default()
        }
    }

    /// Add one control instant.
    #[inline]
    pub fn add(&mut self, t_s: f64, e_norm_m: f64, v_norm: f64, phi_norm: f64, tau_amax_nm: f64) {
        let e2 = e_norm_m * e_norm_m;
        self.n += 1;
        self.sum_e2 += e2;
        if t_s >= 0.5 * self.duration_s {
            self.n_late += 1;
            self.sum_e2_late += e2;
        }
        if t_s >= self.duration_s - 1.0 {
            self.n_final += 1;
            self.sum_e2_final += e2;
        }
        self.max_e = self.max_e.max(e_norm_m);
        if e_norm_m >= CONVERGE_THRESHOLD_M || !e_norm_m.is_finite() {
            self.converged_since = None;
        } else if self.converged_since.is_none() {
            self.converged_since = Some(t_s);
        }
        self.sum_v2 += v_norm * v_norm;
        self.sum_phi2 += phi_norm * phi_norm;
        self.peak_tau = self.peak_tau.max(tau_amax_nm);
    }

    /// The summary; a diverged run never counts as converged.
    pub fn summary(
        &self,
        scenario: &str,
        controller: ControllerId,
        diverged: bool,
        steps: u64,
        wall_s: f64,
    ) -> Summary {
        let rms = |s: f64, n: u64| {
            if n > 0 {
                (s / n as f64).sqrt()
            } else {
                f64::NAN
            }
        };
        Summary {
            scenario: scenario.to_string(),
            controller,
            rms_error_m: rms(self.sum_e2, self.n),
            rms_error_late_m: rms(self.sum_e2_late, self.n_late),
            max_error_m: self.max_e,
            final_error_m: rms(self.sum_e2_final, self.n_final),
            converge_time_s: if diverged { None } else { self.converged_since },
            rms_v: rms(self.sum_v2, self.n),
            rms_phi: rms(self.sum_phi2, self.n),
            peak_torque_nm: self.peak_tau,
            diverged,
            steps,
            wall_s,
            steps_per_s: if wall_s > 0.0 {
                steps as f64 / wall_s
            } else {
                0.0
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convergence_time_is_the_start_of_the_last_stretch_under_threshold() {
        let mut m = Metrics::new(4.0);
        for (k, e) in [0.1, 0.004, 0.006, 0.003, 0.002, 0.001].iter().enumerate() {
            m.add(k as f64, *e, 0.0, 0.0, 0.0);
        }
        let s = m.summary("s", ControllerId::new("ct"), false, 0, 0.0);
        assert_eq!(s.converge_time_s, Some(3.0));
        assert_eq!(s.max_error_m, 0.1);
        // Second half is t ≥ 2: samples 0.006, 0.003, 0.002, 0.001.
        let late = ((0.006f64.powi(2) + 0.003f64.powi(2) + 0.002f64.powi(2) + 0.001f64.powi(2))
            / 4.0)
            .sqrt();
        assert!((s.rms_error_late_m - late).abs() < 1e-15);
        let mut never = Metrics::new(1.0);
        never.add(0.0, 0.001, 0.0, 0.0, 0.0);
        never.add(1.0, 0.01, 0.0, 0.0, 0.0);
        assert_eq!(
            never
                .summary("s", ControllerId::new("ct"), false, 0, 0.0)
                .converge_time_s,
            None
        );
    }
}
