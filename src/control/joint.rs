//! Pieces the joint-space baselines from the field share: Slotine–Li's sliding variable and
//! reference motion, and a measurement of the torque the model misses over each control period.
//!
//! - [`Sliding`]: with q̃ = q − q_d, q̇_r = q̇_d − Λq̃, q̈_r = q̈_d − Λq̃̇ and s = q̃̇ + Λq̃
//!   (Slotine & Li 1987), the variables every composite-adaptation law is written in.
//! - [`PeriodMeter`]: what one control period measured of the plant, as the sample
//!   (q̄, q̇̄, q̈̄, τ) at its midpoint: q̈̄ = (q̇_k − q̇_{k−1})/T is the mean acceleration of the period,
//!   exact for the period's mean, and τ the torque held over it (zero-order hold). The residual
//!   y = τ − Y(q̄, q̇̄, q̇̄, q̈̄) â₀ is then what the controller's model gets wrong, to second order
//!   in T; it is what concurrent learning records and what Neural-Fly's prediction error uses.

use super::reference::JointReference;
use crate::arm::{Arm, JointMotion, Params, Regressor, VecN};
use crate::trajectory::Desired;

/// Slotine–Li's sliding variable and reference motion at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sliding<const N: usize> {
    /// The desired joint motion (q_d, q̇_d, q̈_d), and whether J was near singular there.
    pub desired: JointMotion<N>,
    /// q̃ = q − q_d, in rad.
    pub q_err: VecN<N>,
    /// q̇_r = q̇_d − Λ q̃, in rad/s.
    pub qd_r: VecN<N>,
    /// q̈_r = q̈_d − Λ q̃̇, in rad/s².
    pub qdd_r: VecN<N>,
    /// s = q̃̇ + Λ q̃ = q̇ − q̇_r, in rad/s.
    pub s: VecN<N>,
}

impl<const N: usize> Sliding<N> {
    /// The sliding variable of the sensed (q, q̇) against the reference's sample of `des`, with
    /// Λ (diagonal) `lambda`.
    pub fn at(
        reference: &mut JointReference<N>,
        model: &Arm<N>,
        des: &Desired<N>,
        q: &VecN<N>,
        qd: &VecN<N>,
        lambda: &VecN<N>,
    ) -> Self {
        let d = reference.sample(model, des);
        let q_err = q - d.q;
        let qd_err = qd - d.qd;
        Self {
            desired: d,
            q_err,
            qd_r: d.qd - lambda.component_mul(&q_err),
            qdd_r: d.qdd - lambda.component_mul(&qd_err),
            s: qd_err + lambda.component_mul(&q_err),
        }
    }
}

/// What one control period measured: the midpoint state, the mean acceleration and the torque
/// held over it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodSample<const N: usize> {
    /// (q_{k−1} + q_k)/2, in rad.
    pub q: VecN<N>,
    /// (q̇_{k−1} + q̇_k)/2, in rad/s.
    pub qd: VecN<N>,
    /// (q̇_k − q̇_{k−1})/T, in rad/s².
    pub qdd: VecN<N>,
    /// The torque commanded at the start of the period and held over it, in N·m.
    pub tau: VecN<N>,
}

impl<const N: usize> PeriodSample<N> {
    /// y = τ − Y(q̄, q̇̄, q̇̄, q̈̄) a: the torque the parameters `a` fail to explain, in N·m.
    pub fn residual(&self, model: &Arm<N>, a: &Params<N>) -> VecN<N> {
        self.tau
            - model
                .regressor(&self.q, &self.qd, &self.qd, &self.qdd)
                .apply(a)
    }
}

/// Pairs each control period's start (state and torque) with its end, into a [`PeriodSample`].
#[derive(Clone, Copy, Debug)]
pub struct PeriodMeter<const N: usize> {
    period_s: f64,
    start: Option<(VecN<N>, VecN<N>, VecN<N>)>,
}

impl<const N: usize> PeriodMeter<N> {
    /// A meter for periods of `period_s`.
    pub fn new(period_s: f64) -> Self {
        Self {
            period_s,
            start: None,
        }
    }

    /// The sample of the period that ends at the sensed (q, q̇), if one was opened; `None` on
    /// the first instant.
    pub fn close(&self, q: &VecN<N>, qd: &VecN<N>) -> Option<PeriodSample<N>> {
        let (q0, qd0, tau) = self.start?;
        Some(PeriodSample {
            q: (q0 + q) * 0.5,
            qd: (qd0 + qd) * 0.5,
            qdd: (qd - qd0) / self.period_s,
            tau,
        })
    }

    /// Open the next period: the state now and the torque commanded for it.
    pub fn open(&mut self, q: &VecN<N>, qd: &VecN<N>, tau: &VecN<N>) {
        self.start = Some((*q, *qd, *tau));
    }
}

/// ‖·‖₁ of a parameter set.
pub fn params_l1<const N: usize>(a: &Params<N>) -> f64 {
    a.iter().flatten().map(|x| x.abs()).sum()
}

/// A regressor's columns as a flat list, link by link and parameter by parameter (the order of
/// [`Params`] flattened).
pub fn columns<const N: usize>(y: &Regressor<N>) -> impl Iterator<Item = &VecN<N>> {
    y.cols.iter().flatten()
}

/// The regressor `a y + b z`, column by column.
pub fn combine<const N: usize>(a: f64, y: &Regressor<N>, b: f64, z: &Regressor<N>) -> Regressor<N> {
    let mut out = *y;
    for (o, (y, z)) in out
        .cols
        .iter_mut()
        .flatten()
        .zip(y.cols.iter().flatten().zip(z.cols.iter().flatten()))
    {
        *o = y * a + z * b;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::paper_arm;

    #[test]
    fn the_residual_of_the_exact_model_over_a_held_torque_period_is_second_order_in_t() {
        // Integrate the exact arm over one period with a held torque, finely, and measure: the
        // midpoint sample's residual is O(T²) (the mean acceleration is exact for the midpoint to
        // first order), so halving T divides it by about 4.
        let arm = paper_arm();
        let a = arm.params();
        let tau = VecN::<2>::new(30.0, 8.0);
        let residual = |t: f64| {
            let (mut q, mut qd) = (VecN::<2>::new(0.3, 1.1), VecN::<2>::new(0.4, -0.6));
            let mut m = PeriodMeter::new(t);
            m.open(&q, &qd, &tau);
            let steps = 2000;
            let h = t / steps as f64;
            for _ in 0..steps {
                // Semi-implicit Euler, fine enough that its own error is far below the meter's.
                let qdd = arm.forward_dynamics(&q, &qd, &tau);
                qd += qdd * h;
                q += qd * h;
            }
            m.close(&q, &qd).unwrap().residual(&arm, &a).norm()
        };
        let (coarse, fine) = (residual(0.02), residual(0.01));
        assert!(coarse < 0.5 && fine > 0.0, "{coarse} {fine}");
        assert!(
            coarse / fine > 3.0,
            "halving T shrank the residual only from {coarse:.3e} to {fine:.3e}"
        );
    }
}
