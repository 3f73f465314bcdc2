//! The spaces of `armlab.gym`'s environments: the torque an action of 1 gives at each joint,
//! and the bounds every observation lies within.

use crate::env::obs_len;
use crate::model::MAX_LINKS;
use armlab::arm::VecN;
use armlab::scenario::Scenario as Sc;
use numpy::PyArray1;
use pyo3::prelude::*;

/// How many times its static gravity torque a joint without an actuator limit may give, for
/// the action's range ([`action_scale_nm`]).
pub const GRAVITY_HEADROOM: f64 = 10.0;

/// The torque an action of 1 gives at each joint, in N·m: the scenario's actuator limit, or,
/// where it sets none, [`GRAVITY_HEADROOM`] times the largest static gravity torque of the true
/// arm at that joint (every link beyond it stretched out horizontally, payloads left out). On
/// the paper's arm that is 549 and 235 N·m, above the 256 N·m the paper's computed torque
/// commands in its start transient, so that a tracking controller fits the range, while a
/// random action is still a bounded push.
pub fn action_scale_nm<const N: usize>(sc: &Sc) -> VecN<N> {
    let limits = sc.torque_limits::<N>();
    let arm = sc.true_arm::<N>();
    let g = sc.arm.gravity_mps2.abs();
    VecN::from_fn(|i, _| {
        if limits[i].is_finite() {
            return limits[i];
        }
        // Each mass beyond joint i at its distance along the stretched arm.
        let mut reach = 0.0;
        let mut torque = 0.0;
        for link in arm.links.iter().skip(i) {
            let [x, y] = link.com_m;
            torque += link.mass_kg * (reach + x.hypot(y));
            reach += link.length_m;
        }
        let held = GRAVITY_HEADROOM * g * torque;
        if held > 0.0 {
            held
        } else {
            GRAVITY_HEADROOM * g
        }
    })
}

/// Most control instants whose desired states [`observation_bounds`] samples; past it the
/// desired part of the observation is left unbounded.
pub const MAX_BOUND_SAMPLES: usize = 1_000_000;

/// How many standard deviations of sensor noise the bounds of the sensed joints allow for: a
/// Gaussian draw past 10σ has a probability of about 1e-23.
const NOISE_SIGMAS: f64 = 10.0;

/// Bounds that every observation of an episode of `scenario` lies within but that of the step
/// where it diverged: (low, high), 5N values each; those that a `[randomize]` of the start
/// pose, the noise or the path moves are left open. The joint rate stays within the divergence
/// bound (100 rad/s) until the run diverges, so q̇ lies within ±100 rad/s and q within q₀ ± 100
/// rad/s × the duration, each widened by 10σ of its sensor noise; the desired state is observed
/// only at control instants, whose values are taken as they are (exact, for up to
/// [`MAX_BOUND_SAMPLES`] instants; unbounded past that).
#[pyfunction]
pub fn observation_bounds<'py>(
    py: Python<'py>,
    scenario: &crate::Scenario,
) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
    let sc = &scenario.sc;
    let (lo, hi) = armlab::with_links!(sc.links(), |N| bounds::<N>(sc));
    (PyArray1::from_vec(py, lo), PyArray1::from_vec(py, hi))
}

/// [`observation_bounds`] for an arm of N links.
fn bounds<const N: usize>(sc: &Sc) -> (Vec<f64>, Vec<f64>) {
    use armlab::sim::bounds::MAX_JOINT_RATE_RADPS as RATE;
    let (mut lo, mut hi) = (
        vec![f64::NEG_INFINITY; obs_len(N)],
        vec![f64::INFINITY; obs_len(N)],
    );
    // What `[randomize]` draws per episode is not known here: the bounds it moves stay open.
    let drawn = |prefixes: &[&str]| {
        sc.randomized_keys()
            .any(|k| prefixes.iter().any(|p| k.starts_with(p)))
    };
    let q0 = sc.q0::<N>();
    let q_margin = RATE * sc.timing.duration_s + NOISE_SIGMAS * sc.io.q_noise_rad;
    let qd_margin = RATE + NOISE_SIGMAS * sc.io.qd_noise_radps;
    for i in 0..N {
        if !drawn(&["arm.q0_rad", "io.q_noise_rad"]) {
            (lo[i], hi[i]) = (q0[i] - q_margin, q0[i] + q_margin);
        }
        if !drawn(&["io.qd_noise_radps"]) {
            (lo[N + i], hi[N + i]) = (-qd_margin, qd_margin);
        }
    }
    let t = &sc.timing;
    let k = (t.duration_s / t.control_period_s).round() as usize;
    if k <= MAX_BOUND_SAMPLES && !drawn(&["trajectory", "arm.q0_rad"]) {
        let traj = sc.trajectory::<N>();
        let (mut dlo, mut dhi) = (
            [f64::INFINITY; 3 * MAX_LINKS],
            [f64::NEG_INFINITY; 3 * MAX_LINKS],
        );
        for step in 0..=k {
            let d = traj.sample(step as f64 * t.control_period_s);
            for (p, v) in [d.x, d.xd, d.xdd].iter().enumerate() {
                for i in 0..N {
                    dlo[p * N + i] = dlo[p * N + i].min(v[i]);
                    dhi[p * N + i] = dhi[p * N + i].max(v[i]);
                }
            }
        }
        for i in 0..3 * N {
            if dlo[i].is_finite() && dhi[i].is_finite() {
                (lo[2 * N + i], hi[2 * N + i]) = (dlo[i], dhi[i]);
            }
        }
    }
    (lo, hi)
}
