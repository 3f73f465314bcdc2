//! Actuation delay in physics steps (`io.delay_steps`): each period's torque starts acting that
//! many physics steps into the period, the previous one held until then.

mod common;

use armlab::arm::VecN;
use armlab::experiment::{Case, Parallel, run_many};
use armlab::plant::{JointFriction, Payload, Plant, PlantView, RapierArm};
use armlab::sim::{Step, Summary};
use common::{paper, spec};
use nalgebra::Vector2;

/// The rapier plant, noting the torque held at every physics step.
struct Noting {
    arm: RapierArm<2>,
    held: VecN<2>,
    per_step: Vec<VecN<2>>,
}

impl PlantView<2> for Noting {
    fn set_torque(&mut self, tau_nm: &VecN<2>) {
        self.held = *tau_nm;
        self.arm.set_torque(tau_nm);
    }
    fn time_s(&self) -> f64 {
        self.arm.time_s()
    }
    fn q(&self) -> VecN<2> {
        self.arm.q()
    }
    fn qd(&self) -> VecN<2> {
        self.arm.qd()
    }
    fn ee_position(&self) -> Vector2<f64> {
        self.arm.ee_position()
    }
    fn ee_velocity(&self) -> Vector2<f64> {
        self.arm.ee_velocity()
    }
    fn set_payloads(&mut self, payloads: &[Payload]) {
        self.arm.set_payloads(payloads)
    }
    fn set_joint_friction(&mut self, joint: usize, friction: JointFriction) {
        self.arm.set_joint_friction(joint, friction)
    }
    fn set_external_force(&mut self, force_n: Vector2<f64>) {
        self.arm.set_external_force(force_n)
    }
}

impl Plant<2> for Noting {
    fn step(&mut self, dt_s: f64) {
        self.per_step.push(self.held);
        self.arm.step(dt_s);
    }
}

/// ct on the paper scenario (10 physics steps a period) with `delay_steps`: the torque of every
/// physics step, and the torque each control instant produced.
fn torques(delay_steps: usize) -> (Vec<VecN<2>>, Vec<VecN<2>>) {
    let sc = paper(&[
        "timing.duration_s=0.5",
        &format!("io.delay_steps={delay_steps}"),
    ]);
    let mut plant = Noting {
        arm: sc.rapier_plant::<2>(),
        held: VecN::zeros(),
        per_step: Vec::new(),
    };
    let mut ctl = spec("ct").build::<2>(&sc).unwrap();
    let traj = sc.trajectory::<2>();
    let mut rec = armlab::sim::Recorder::<2>::default();
    let mut runner = armlab::sim::Runner::new(&sc.run_config::<2>(spec("ct").id()));
    while runner.step(&mut plant, ctl.as_mut(), traj.as_ref(), &mut [&mut rec]) == Step::Continue {}
    let commanded = rec.records.iter().map(|r| r.tau_applied).collect();
    (plant.per_step, commanded)
}

#[test]
fn each_torque_acts_from_its_delay_step_with_the_last_one_held_before() {
    let spc = 10;
    for d in [0, 1, 4, 9] {
        let (per_step, commanded) = torques(d);
        assert_eq!(per_step.len(), commanded.len() * spc);
        for (k, tau) in commanded.iter().enumerate() {
            let before = if k == 0 {
                VecN::zeros()
            } else {
                commanded[k - 1]
            };
            for j in 0..spc {
                let want = if j < d { before } else { *tau };
                assert_eq!(per_step[k * spc + j], want, "d = {d}, period {k}, step {j}");
            }
        }
    }
}

/// The oracle's, ct's and u's summaries on the paper scenario with this much delay, batched or
/// not.
fn summaries(overrides: &[&str], batch: usize) -> Vec<Summary> {
    let mut all = vec!["timing.duration_s=4.0"];
    all.extend_from_slice(overrides);
    let sc = paper(&all);
    let cases: Vec<Case> = ["oracle", "ct", "u"]
        .iter()
        .map(|n| Case::new(&sc, spec(n)))
        .collect();
    let par = Parallel {
        batch,
        ..Parallel::default()
    };
    run_many::<2, (), _>(&cases, par, |_| Ok(()))
        .unwrap()
        .into_iter()
        .map(|r| r.unwrap().unwrap().0.summary)
        .collect()
}

#[test]
fn a_longer_delay_costs_the_oracle_more_error_and_the_batched_world_agrees_bit_for_bit() {
    // The oracle's model is exact, so its late error is what the sampled loop itself costs, and
    // delay adds to it (ct's is set by its 10% model error, which delay barely moves).
    let late = |o: &[&str]| summaries(o, 1)[0].rms_error_late_m;
    let (e0, e5, e10) = (
        late(&[]),
        late(&["io.delay_steps=5"]),
        late(&["io.delay_periods=1"]),
    );
    // Half a period of delay sits between none and a whole period.
    assert!(e0 < e5 && e5 < e10, "{e0} {e5} {e10}");
    for o in [
        &["io.delay_steps=5"][..],
        &["io.delay_periods=1", "io.delay_steps=3"],
    ] {
        let (alone, batched) = (summaries(o, 1), summaries(o, 8));
        for (a, b) in alone.iter().zip(&batched) {
            assert_eq!(
                a.rms_error_late_m.to_bits(),
                b.rms_error_late_m.to_bits(),
                "{o:?}"
            );
        }
    }
}

#[test]
fn a_delay_of_a_whole_period_in_steps_is_refused_and_names_the_key() {
    let o = vec!["io.delay_steps=10".to_string()];
    let e = armlab::scenario::Scenario::parse(armlab::scenario::PAPER_TOML, "paper", &o)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("io.delay_steps") && e.contains("io.delay_periods"),
        "{e}"
    );
}
