//! What each margin changes on a scenario, as a magnitude: the factor on the effective step,
//! the extra actuation delay, and the effect families of the "when to fail" margins.

use crate::registry::ControllerSpec;
use crate::scenario::{EventFile, Scenario};
use serde::{Deserialize, Serialize};

/// What a margin search varies.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Knob {
    /// A factor k on the controller's effective step (after any cap): the η-margin.
    Step,
    /// Extra actuation delay, in s (applied in whole physics steps).
    Delay,
    /// An effect family, by name (`payload_kg`, `coulomb_nm`, `noise_rad`, `mass_error`,
    /// `delay_s`).
    Effect(String),
}

impl Knob {
    /// Its name in tables: `step`, `delay`, or the family's.
    pub fn name(&self) -> &str {
        match self {
            Knob::Step => "step",
            Knob::Delay => "delay",
            Knob::Effect(f) => f,
        }
    }

    /// The magnitude of the scenario as it is: a factor 1 on the step, no extra delay, no
    /// payload, friction or noise, and the scenario's own model error for `mass_error`.
    pub fn base(&self, sc: &Scenario) -> f64 {
        match self {
            Knob::Step => 1.0,
            Knob::Effect(f) if f == "mass_error" => own_mass_error(sc),
            _ => 0.0,
        }
    }

    /// True when the magnitude is a whole number of physics steps (the delays).
    pub fn integer_steps(&self) -> bool {
        matches!(self, Knob::Delay) || matches!(self, Knob::Effect(f) if f == "delay_s")
    }

    /// `sc` with magnitude `m` of this knob, for controller `c`.
    pub fn apply(&self, sc: &Scenario, c: &ControllerSpec, m: f64) -> Scenario {
        let mut sc = sc.clone();
        match self {
            Knob::Step => c.scale_step(&mut sc, m),
            Knob::Delay => add_delay(&mut sc, m),
            Knob::Effect(f) => match f.as_str() {
                "payload_kg" => sc.events.push(EventFile::AttachPayload {
                    // As the robustness suite's payloads: at the tool, half-way through the run.
                    t_s: 0.5 * sc.timing.duration_s,
                    mass_kg: m,
                    link: None,
                    at_m: None,
                    name: "margin_payload".into(),
                }),
                "coulomb_nm" => {
                    let n = sc.links();
                    sc.arm.coulomb_nm = vec![m; n];
                }
                "noise_rad" => {
                    // The suite's sensor_noise has σ_q̇ = 100 σ_q (1e-4 rad, 1e-2 rad/s).
                    sc.io.q_noise_rad = m;
                    sc.io.qd_noise_radps = 100.0 * m;
                }
                "mass_error" => {
                    let n = sc.links();
                    sc.model.mass_factors = vec![1.0 + m; n];
                }
                "delay_s" => add_delay(&mut sc, m),
                other => unreachable!("effect family {other} is refused when the protocol loads"),
            },
        }
        sc
    }
}

/// The model's mass error of `sc`: its largest |factor − 1|.
fn own_mass_error(sc: &Scenario) -> f64 {
    sc.model
        .mass_factors
        .iter()
        .map(|f| (f - 1.0).abs())
        .fold(0.0, f64::max)
}

/// Physics steps in a control period of `sc`.
pub fn steps_per_period(sc: &Scenario) -> usize {
    (sc.timing.control_period_s / sc.timing.physics_dt_s)
        .round()
        .max(1.0) as usize
}

/// Add `delay_s` of actuation delay to `sc`, rounded to whole physics steps, on top of its own.
fn add_delay(sc: &mut Scenario, delay_s: f64) {
    let spc = steps_per_period(sc);
    let own = sc.io.delay_periods * spc + sc.io.delay_steps;
    let total = own + (delay_s / sc.timing.physics_dt_s).round() as usize;
    sc.io.delay_periods = total / spc;
    sc.io.delay_steps = total % spc;
    // A long delay needs its buffer allowed; the search's top bounds it.
    sc.limits.max_delay_periods = sc.limits.max_delay_periods.max(sc.io.delay_periods as f64);
}
