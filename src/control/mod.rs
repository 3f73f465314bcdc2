//! Control laws behind one small trait: sensed and desired state in, joint torque out.
//!
//! - [`computed_torque`]: Cartesian computed torque (eqs. 5–6) on a nominal model, with an
//!   optional [`Compensator`]; every controller of the paper is this one law.
//! - [`scheme`]: the paper's four NN schemes, which differ only in where Φ enters the law and in
//!   their gradient factor G (with v = d − GΦ), both stated once there.
//! - [`compensator`]: the online-trained network of a scheme and its training (eqs. 22–24).
//! - [`nn`]: the multilayer perceptron itself, which knows nothing of robots.
//! - [`adaptive`] and [`lewis`]: the two baselines from the field, Slotine–Li adaptive computed
//!   torque and Lewis's NN controller, both in joint space on the [`reference`] that inverse
//!   kinematics makes of the desired path.
//! - [`composite`], [`concurrent`], [`dnn_lyap`] and [`neural_fly`]: the field's newer methods,
//!   also in joint space (Slotine–Li composite adaptation, Chowdhary–Johnson concurrent learning,
//!   Patil et al.'s deep network with every layer adapted, O'Connell et al.'s Neural-Fly), with
//!   the pieces they share in [`joint`].
//! - [`id`]: a controller's name, as the small `Copy` value records carry.
//!
//! Which controllers exist, what their scenario tables hold and how commands find them is the
//! business of [`crate::registry`], one layer up; a law here knows nothing of scenario files.

pub mod adaptive;
pub mod compensator;
pub mod composite;
pub mod computed_torque;
pub mod concurrent;
pub mod dense;
pub mod dnn_lyap;
pub mod id;
pub mod joint;
pub mod laws;
pub mod lewis;
pub mod neural_fly;
pub mod nn;
pub mod reference;
pub mod scheme;
pub mod signals;
pub mod step_law;

pub use adaptive::{AdaptiveGains, SlotineLi};
pub use compensator::{Compensator, InputScale, NnConfig, NnInputs, RobustLaw};
pub use computed_torque::CartesianController;
pub use id::ControllerId;
pub use lewis::{LewisConfig, LewisNn};
pub use scheme::NnScheme;
pub use signals::{MAX_SIGNALS, Signals};

use crate::arm::{MatN, VecN};
use crate::trajectory::Desired;

/// The sensed state handed to a controller at a control instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensed<const N: usize> {
    /// Time, in s.
    pub t_s: f64,
    /// Joint angles, in rad.
    pub q: VecN<N>,
    /// Joint rates, in rad/s.
    pub qd: VecN<N>,
    /// True when the actuators clipped the torque applied over the last control period.
    pub saturated: bool,
}

/// What a controller computes at one control instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command<const N: usize> {
    /// Joint torque τ to hold until the next instant, in N·m.
    pub tau: VecN<N>,
    /// Control input U of eq. (6), in m/s² (zero for the joint-space baselines).
    pub u: VecN<N>,
    /// Cartesian force F = D̂*U + ĥ* of eq. (5) (before any Φ_f), in N (zero for the baselines).
    pub f: VecN<N>,
    /// The network output Φ (zero without a network), in the unit of where it enters; for the
    /// baselines the learned torque, in N·m: Lewis's network output, or Slotine–Li's Y (â − â₀).
    pub phi: VecN<N>,
    /// The training signal v = Ë + K_D Ė + K_P E of eq. (11), in m/s² (zero for the baselines,
    /// which train on their own joint-space errors).
    pub v: VecN<N>,
    /// True when J was near singular and the damped inverse was used.
    pub singular: bool,
    /// Σ|w| of the parameters the controller adapts online (the network's weights, or Slotine–Li's
    /// Σ|â|), 0 for none; the runner stops a run whose parameters explode.
    pub param_l1: f64,
    /// The controller's own named scalars, logged on `/controller` and plotted by `armlab plot`
    /// (none for the paper's controllers); see [`Command::with_signal`].
    pub extra: Signals,
}

impl<const N: usize> Command<N> {
    /// A command that is a joint torque and nothing else (no U, F, Φ or v), for a controller
    /// that learns nothing.
    pub fn torque(tau: VecN<N>) -> Self {
        Self::joint_space(tau, VecN::zeros(), false, 0.0)
    }

    /// The command of a joint-space controller, which has no U, F or v: its torque, its learned
    /// torque as Φ, whether J was near singular, and Σ|w| of what it adapts.
    pub fn joint_space(tau: VecN<N>, phi: VecN<N>, singular: bool, param_l1: f64) -> Self {
        Self {
            tau,
            u: VecN::zeros(),
            f: VecN::zeros(),
            phi,
            v: VecN::zeros(),
            singular,
            param_l1,
            extra: Signals::NONE,
        }
    }

    /// This command with extra signal `name` set to `value` (logged and plotted beside the
    /// paper's signals). A name known only at run time can be made `'static` once with
    /// [`ControllerId::intern`]`(name).name()`.
    pub fn with_signal(mut self, name: &'static str, value: f64) -> Self {
        self.extra.set(name, value);
        self
    }
}

/// The PD gains of eq. (6).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains<const N: usize> {
    /// K_P, in 1/s².
    pub kp: MatN<N>,
    /// K_D, in 1/s.
    pub kd: MatN<N>,
}

impl<const N: usize> Gains<N> {
    /// Diagonal gains.
    pub fn diag(kp: [f64; N], kd: [f64; N]) -> Self {
        Self {
            kp: MatN::from_diagonal(&VecN::from(kp)),
            kd: MatN::from_diagonal(&VecN::from(kd)),
        }
    }
}

/// A controller: sensed state and desired state in, command out.
///
/// This is all a control law has to be. Its name, its scenario table, its learning rate and how
/// it looks in figures live in its [`crate::registry::ControllerSpec`], which builds it.
///
/// The smallest complete controller, a Cartesian PD plus the model's gravity torque, and a run of
/// it on the paper scenario's rapier arm through the registry:
///
/// ```
/// use armlab::arm::{Arm, Singularity, VecN};
/// use armlab::control::{Command, Controller, Sensed};
/// use armlab::registry::{ControllerSpec, Registry};
/// use armlab::trajectory::Desired;
///
/// /// τ = Jᵀ(K (X_d − X) + B (Ẋ_d − Ẋ)) + g(q), on the controller's (wrong) model.
/// struct PdGravity { model: Arm<2> }
///
/// impl Controller<2> for PdGravity {
///     fn control(&mut self, s: &Sensed<2>, d: &Desired<2>) -> Command<2> {
///         let c = self.model.cartesian(&s.q, &s.qd, &Singularity::default());
///         let force = 3000.0 * (d.x - c.x) + 300.0 * (d.xd - c.xd);
///         let gravity = self.model.bias(&s.q, &VecN::zeros()); // h(q, 0) = g(q)
///         Command::torque(c.j.transpose() * force + gravity)
///     }
/// }
///
/// let pd = ControllerSpec::new("pd_gravity", "Cartesian PD plus gravity", |sc| {
///     Ok(Box::new(PdGravity { model: sc.nominal_arm() }))
/// });
/// let registry = Registry::builtin().with(pd).unwrap();
/// let mut sc = armlab::scenario::Scenario::paper();
/// sc.timing.duration_s = 2.0;
/// let run = |name| armlab::experiment::summarize(&sc, registry.get(name).unwrap()).unwrap();
/// let (pd, ct) = (run("pd_gravity"), run("ct"));
/// // From 0.39 m off the path it follows it to about a millimetre: with these stiff gains
/// // (about 30 rad/s on the arm's inertia) it even ends below ct at the paper's ω_n = 10 rad/s.
/// assert!(!pd.diverged && pd.rms_error_late_m < 0.003, "{}", pd.rms_error_late_m);
/// assert!(pd.rms_error_late_m < ct.rms_error_late_m);
/// ```
pub trait Controller<const N: usize> {
    /// Compute the command at a control instant.
    fn control(&mut self, sensed: &Sensed<N>, desired: &Desired<N>) -> Command<N>;
    /// The controller's online learning, if it has any (scenario events switch it on and off).
    fn learning(&mut self) -> Option<&mut dyn Learning> {
        None
    }
    /// Why the controller failed at the instant just computed, if it did (a user's controller
    /// that raised an error): the run stops there, as a divergence with this message, and its
    /// logs are finalised. Asked once after every [`Controller::control`].
    fn failure(&mut self) -> Option<String> {
        None
    }
    /// The controller as [`std::any::Any`], for a batched form of its spec
    /// (`registry::BatchControl`) that reads its per-run state; `None` by default.
    fn as_any(&mut self) -> Option<&mut dyn std::any::Any> {
        None
    }
}

impl<const N: usize, C: Controller<N> + ?Sized> Controller<N> for Box<C> {
    fn control(&mut self, sensed: &Sensed<N>, desired: &Desired<N>) -> Command<N> {
        (**self).control(sensed, desired)
    }

    fn learning(&mut self) -> Option<&mut dyn Learning> {
        (**self).learning()
    }

    fn failure(&mut self) -> Option<String> {
        (**self).failure()
    }

    fn as_any(&mut self) -> Option<&mut dyn std::any::Any> {
        (**self).as_any()
    }
}

/// What a controller that learns online offers besides its law.
pub trait Learning {
    /// Turn learning on or off; the controller keeps applying what it has learned either way.
    fn set_learning(&mut self, on: bool);
}
