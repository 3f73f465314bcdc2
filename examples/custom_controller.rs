//! A controller the paper does not have, added without editing armlab: Cartesian sliding-mode
//! control with an adaptive switching gain, run through the robustness suite and a margins scan
//! beside the built-in controllers.
//!
//! `cargo run --release --example custom_controller` prints both tables (about a minute and a
//! half on two cores; `-- --quick` runs 10 s scenarios and a coarse scan instead).
//!
//! The law, on the controller's (wrong) model, with E = X_d − X and the sliding variable
//! s = Ė + Λ E:
//!
//!   U = Ẍ_d + Λ Ė + K s + k̂ sat(s / φ),   τ = Jᵀ(D̂* U + ĥ*)   (eqs. 5–6 with this U),
//!
//! and the switching gain adapted as in Plestan, Shtessel, Brégeault & Poznyak, "New
//! methodologies for adaptive sliding mode control", Int. J. Control 83(9), 2010:
//!
//!   k̂' = γ (‖s‖ − φ),  k̂ ≥ 0,
//!
//! so k̂ grows while the state is outside the boundary layer ‖s‖ < φ and shrinks inside it.
//! With Λ = K = 10 /s, U = Ẍ_d + 20 Ė + 100 E + k̂ sat(s/φ): the paper's K_D, K_P, so at γ = 0 it
//! is exactly `ct`, and γ is the one rate a margins scan looks for.

use armlab::arm::{Arm, Singularity, VecN};
use armlab::control::{Command, Controller, Learning, Sensed};
use armlab::experiment::Parallel;
use armlab::experiment::margins::{MarginOptions, margins};
use armlab::experiment::robustness::{load_suite, robustness};
use armlab::output::{Exporter, Markdown};
use armlab::registry::{ControllerSpec, Dash, Mark, Pen, RateSpec, Registry, TableSpec};
use armlab::scenario::Scenario;
use armlab::scenario::validate::{Check, bad};
use armlab::trajectory::Desired;
use serde::Deserialize;
use std::path::Path;

/// `[controller.smc]`: the sliding-mode controller's settings.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SmcFile {
    /// Λ, in 1/s.
    lambda: f64,
    /// K, in 1/s.
    k: f64,
    /// The boundary layer φ, in m/s.
    phi_mps: f64,
    /// The adaptation rate γ of k̂, in 1/s² per m/s.
    gamma: f64,
}

/// The table's defaults, as a scenario file would write them. φ = 5 mm/s is the boundary layer:
/// with Λ = 10 /s, ‖s‖ < φ holds the error near 0.5 mm. γ = 3.16 is the best rate of a scan of
/// the robustness suite at 2 points per decade on most effects, and it keeps a margin of at least
/// 2.4 to the edge on every one (the smallest edge, 7.5, is the rods').
const DEFAULTS: &str = "lambda = 10.0\nk = 10.0\nphi_mps = 0.005\ngamma = 3.16\n";

/// Adaptive sliding-mode control on a nominal model.
struct Smc {
    model: Arm<2>,
    sing: Singularity,
    cfg: SmcFile,
    period_s: f64,
    /// The switching gain k̂, in m/s².
    k_hat: f64,
    learning: bool,
}

impl Controller<2> for Smc {
    fn control(&mut self, s: &Sensed<2>, d: &Desired<2>) -> Command<2> {
        let c = self.model.cartesian(&s.q, &s.qd, &self.sing);
        let (e, ed) = (d.x - c.x, d.xd - c.xd);
        let slide = ed + self.cfg.lambda * e;
        let n = slide.norm();
        // sat(s/φ): s/φ inside the boundary layer, its direction outside.
        let sat = if n > self.cfg.phi_mps {
            slide / n
        } else {
            slide / self.cfg.phi_mps
        };
        let switching = self.k_hat * sat;
        let u = d.xdd + self.cfg.lambda * ed + self.cfg.k * slide + switching;
        let f = c.d_star * u + c.h_star;
        if self.learning && !s.saturated {
            self.k_hat =
                (self.k_hat + self.period_s * self.cfg.gamma * (n - self.cfg.phi_mps)).max(0.0);
        }
        Command {
            tau: c.j.transpose() * f,
            u,
            f,
            // The correction it has learned, in m/s² (the Φ of this controller).
            phi: switching,
            v: VecN::zeros(),
            singular: c.singular,
            param_l1: self.k_hat,
            extra: armlab::control::Signals::NONE,
        }
        // Its own signals, logged on /controller and drawn by `armlab plot`.
        .with_signal("k_hat", self.k_hat)
        .with_signal("slide_norm", n)
    }

    fn learning(&mut self) -> Option<&mut dyn Learning> {
        Some(self)
    }
}

impl Learning for Smc {
    fn set_learning(&mut self, on: bool) {
        self.learning = on;
    }
}

/// The table, with its defaults and its checks.
fn table() -> TableSpec {
    let defaults: toml::Table = DEFAULTS.parse().expect("the defaults parse");
    TableSpec::new("smc", defaults, |sc: &Scenario| -> Check {
        let t: SmcFile = table().read(sc)?;
        for (key, v) in [("lambda", t.lambda), ("k", t.k), ("phi_mps", t.phi_mps)] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(bad(
                    format!("controller.smc.{key}"),
                    format!("a positive value, got {v}"),
                ));
            }
        }
        if !(t.gamma >= 0.0 && t.gamma.is_finite()) {
            return Err(bad(
                "controller.smc.gamma",
                format!("a rate ≥ 0, got {}", t.gamma),
            ));
        }
        Ok(())
    })
}

/// Everything armlab needs to know about the controller, in one value.
fn spec() -> ControllerSpec {
    ControllerSpec::new(
        "smc",
        "Cartesian sliding mode with an adaptive switching gain (Plestan et al. 2010)",
        |sc| {
            let cfg: SmcFile = table().read(sc).map_err(|b| sc.refuse(&b))?;
            Ok(Box::new(Smc {
                model: sc.nominal_arm::<2>(),
                sing: sc.singularity(),
                cfg,
                period_s: sc.timing.control_period_s,
                k_hat: 0.0,
                learning: true,
            }))
        },
    )
    .with_table(table())
    .with_rate(RateSpec::new(&["gamma"], "γ", 1e-1, 1e5))
    .with_phi_unit("m/s²")
    .with_pen(Pen::new([117, 112, 179], Dash::Long, Mark::Disc))
}

fn main() -> armlab::Result<()> {
    let quick = std::env::args().any(|a| a == "--quick");
    let registry = Registry::builtin().with(spec())?;
    let set: Vec<String> = if quick {
        vec!["timing.duration_s=10.0".into()]
    } else {
        Vec::new()
    };
    let suite = load_suite(Path::new("scenarios/robustness"), &set, &registry)?;
    println!("## Robustness: every controller, `smc` beside the built-ins\n");
    let rows = robustness(&suite, registry.all(), Parallel::default())?;
    println!("{}", Markdown.robustness(&rows));
    println!("## Stability margins of `smc`'s γ (and of the `u` scheme's η beside it)\n");
    let scanned: Vec<_> = ["u", "smc"]
        .iter()
        .map(|n| registry.get(n).cloned().expect("registered"))
        .collect();
    let opts = MarginOptions {
        per_decade: if quick { 1 } else { 2 },
        ..MarginOptions::default()
    };
    let m = margins(&suite, &scanned, &opts, Parallel::default())?;
    println!("{}", armlab::output::markdown::margins_table(&m));
    Ok(())
}
