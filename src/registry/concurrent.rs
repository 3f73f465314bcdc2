//! `concurrent`: concurrent learning on a network's output layer (Chowdhary & Johnson 2010, the
//! stack's update rule of 2011) in joint space, a baseline from the field, and its table
//! `[controller.concurrent]`.

use super::look::{Dash, Mark, Pen};
use super::spec::{BuildAnyLinks, Built, ControllerSpec, RateSpec, TableSpec};
use crate::arm::VecN;
use crate::control::concurrent::{Concurrent, ConcurrentConfig};
use crate::scenario::Scenario;
use crate::scenario::validate::{Check, bad, non_negative, per_link_gains, within_weight_limit};
use serde::{Deserialize, Serialize};

/// `[controller.concurrent]`: concurrent learning.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConcurrentFile {
    /// Radial units of the fixed layer, centred on the desired joint motion at evenly spaced
    /// instants of the run.
    pub centres: usize,
    /// Their width, in inputs mapped to [−1, 1] over the path.
    pub width: f64,
    /// Γ = γ I, the adaptation gain.
    pub gamma: f64,
    /// k_c, the weight of the concurrent term.
    pub kc: f64,
    /// The most points the stack holds.
    pub stack_size: usize,
    /// How new a point must be to be recorded, ‖x − x_last‖²/‖x‖.
    pub novelty: f64,
    /// Λ diagonal, in 1/s, one per joint.
    pub lambda: Vec<f64>,
    /// K_D diagonal, in N·m·s/rad, one per joint.
    pub kd: Vec<f64>,
    /// Skip adaptation and recording while the actuators saturate (anti-windup).
    #[serde(default = "yes")]
    pub pause_when_saturated: bool,
}

fn yes() -> bool {
    true
}

/// The most points a stack may hold: the concurrent term sums over all of them every period.
const MAX_STACK: usize = 1000;

/// `[controller.concurrent]` in effect on `sc`: radial units within `[limits]` of a positive
/// width, a stack that
/// can meet the rank condition (at least one point per basis function) and is not huge, γ,
/// k_c, the novelty ≥ 0, positive Λ and K_D.
fn check(sc: &Scenario) -> Check {
    let c: ConcurrentFile = table().read(sc)?;
    if c.centres == 0 {
        return Err(bad("controller.concurrent.centres", "at least one radial unit"));
    }
    if !(c.width > 0.0 && c.width.is_finite()) {
        return Err(bad(
            "controller.concurrent.width",
            format!("a positive width, got {}", c.width),
        ));
    }
    let m = c.centres + 1;
    within_weight_limit(
        sc,
        "controller.concurrent.centres",
        (c.centres * 3 * sc.links() + m * sc.links()) as f64,
        &format!("{} radial units", c.centres),
    )?;
    if !(m..=MAX_STACK).contains(&c.stack_size) {
        return Err(bad(
            "controller.concurrent.stack_size",
            format!(
                "from {m} (one point per basis function, so that the rank condition can hold) to {MAX_STACK} points, got {}",
                c.stack_size
            ),
        ));
    }
    for (key, v) in [("gamma", c.gamma), ("kc", c.kc), ("novelty", c.novelty)] {
        non_negative(&format!("controller.concurrent.{key}"), v, "gain")?;
    }
    per_link_gains(sc, "controller.concurrent.lambda", &c.lambda, "1/s")?;
    per_link_gains(sc, "controller.concurrent.kd", &c.kd, "N·m·s/rad")
}

/// `[controller.concurrent]` in effect on `sc`.
pub fn file(sc: &Scenario) -> Result<ConcurrentFile, crate::scenario::validate::Bad> {
    table().read(sc)
}

fn table() -> TableSpec {
    TableSpec::with_paper_defaults("concurrent", check)
}

/// The concurrent-learning controller on `sc`.
pub fn controller<const N: usize>(sc: &Scenario) -> crate::error::Result<Concurrent<N>> {
    let c: ConcurrentFile = table().read(sc).map_err(|b| sc.refuse(&b))?;
    let (map, path) = joint_input_map::<N>(sc);
    let n = path.len();
    // The centres: the mapped desired joint motion at the middles of `centres` equal stretches.
    let centres = nalgebra::DMatrix::from_fn(c.centres, 3 * N, |i, j| {
        path[((2 * i + 1) * n / (2 * c.centres)).min(n - 1)][j]
    });
    Ok(Concurrent::new(
        ConcurrentConfig {
            centres,
            width: c.width,
            gamma: c.gamma,
            kc: c.kc,
            stack_size: c.stack_size,
            novelty: c.novelty,
            lambda: VecN::from(Scenario::per_link::<N>(&c.lambda)),
            kd: VecN::from(Scenario::per_link::<N>(&c.kd)),
            pause_when_saturated: c.pause_when_saturated,
            input_offset: map.0,
            input_gain: map.1,
        },
        sc.nominal_arm(),
        &sc.q0(),
        sc.singularity(),
        sc.timing.control_period_s,
    ))
}

/// The map taking each of q_d, q̇_d, q̈_d to [−1, 1] over the range the desired joint motion
/// spans in the run (sampled at every control instant on the controller's own reference), with
/// a floor on each half-range (0.05 rad, 0.05 rad/s, 0.5 rad/s²) for a coordinate the path
/// holds still; and the mapped desired joint motion [q_d, q̇_d, q̈_d] at every instant.
#[allow(clippy::type_complexity)]
pub fn joint_input_map<const N: usize>(
    sc: &Scenario,
) -> (([[f64; N]; 3], [[f64; N]; 3]), Vec<Vec<f64>>) {
    let model = sc.nominal_arm::<N>();
    let mut reference =
        crate::control::reference::JointReference::new(&sc.q0::<N>(), sc.singularity());
    let traj = sc.trajectory::<N>();
    let dt = sc.timing.control_period_s;
    let steps = (sc.timing.duration_s / dt).round() as usize;
    let mut lo = [[f64::INFINITY; N]; 3];
    let mut hi = [[f64::NEG_INFINITY; N]; 3];
    let mut raw = Vec::with_capacity(steps + 1);
    for k in 0..=steps {
        let m = reference.sample(&model, &traj.sample(k as f64 * dt));
        raw.push([m.q, m.qd, m.qdd]);
        for (j, v) in [m.q, m.qd, m.qdd].iter().enumerate() {
            for i in 0..N {
                lo[j][i] = lo[j][i].min(v[i]);
                hi[j][i] = hi[j][i].max(v[i]);
            }
        }
    }
    let floor = [0.05, 0.05, 0.5];
    let mut offset = [[0.0; N]; 3];
    let mut gain = [[1.0; N]; 3];
    for j in 0..3 {
        for i in 0..N {
            offset[j][i] = 0.5 * (hi[j][i] + lo[j][i]);
            gain[j][i] = 1.0 / (0.5 * (hi[j][i] - lo[j][i])).max(floor[j]);
        }
    }
    let path = raw
        .iter()
        .map(|m| {
            (0..3 * N)
                .map(|j| (m[j / N][j % N] - offset[j / N][j % N]) * gain[j / N][j % N])
                .collect()
        })
        .collect();
    ((offset, gain), path)
}

/// How `concurrent` is built, for any number of links.
struct BuildConcurrent;

impl BuildAnyLinks for BuildConcurrent {
    fn build<const N: usize>(&self, sc: &Scenario) -> crate::Result<Built<N>> {
        Ok(Box::new(controller::<N>(sc)?))
    }
}

/// The spec of `concurrent`.
pub fn spec() -> ControllerSpec {
    ControllerSpec::any_links(
        "concurrent",
        "Chowdhary–Johnson concurrent learning on a network's output layer, joint space",
        BuildConcurrent,
    )
    .with_table(table())
    // Γ scales both terms of the law; k_c is kept.
    .with_rate(RateSpec::new(&["gamma"], "γ", 1e-2, 1e5))
    .with_pen(Pen::new([188, 189, 34], Dash::Short, Mark::FilledSquare))
    .with_label(|_| "concurrent: Chowdhary–Johnson concurrent learning, joint space".into())
    .with_figure(
        "extra_concurrent",
        "Beyond the paper: Chowdhary–Johnson concurrent learning (concurrent)",
    )
    .requiring(crate::scenario::validate::joint_reference_check)
}

/// This file's controller.
pub fn specs() -> Vec<ControllerSpec> {
    vec![spec()]
}
