//! armlab: a testbed for neural-network compensation in Cartesian-space control of robot arms.
//!
//! The true plant is a rapier2d multibody arm ([`plant::RapierArm`]); the controller uses the
//! analytic [`model`] with wrong parameters, plus one of the four NN schemes of Boutalis, Moise and
//! Mertzios ("Neural network schemes in Cartesian space control of robot manipulators").
#![warn(missing_docs)]
// Validation writes `!(x > 0.0)` on purpose: unlike `x <= 0.0`, it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Numerical loops index several arrays by joint or unit number; iterators would hide the maths.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod cli;
pub mod control;
pub mod experiment;
pub mod figures;
pub mod log;
pub mod metrics;
pub mod model;
pub mod nn;
pub mod plant;
pub mod report;
pub mod scenario;
pub mod sim;
pub mod sweep;
pub mod trajectory;
