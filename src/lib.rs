//! armlab: a testbed for neural-network compensation in Cartesian-space control of robot arms.
//!
//! The true plant is a rapier2d multibody arm ([`plant::RapierArm`]); the controller uses the
//! analytic [`arm`] model with wrong parameters, plus one of the four NN schemes of Boutalis, Moise
//! and Mertzios ("Neural network schemes in Cartesian space control of robot manipulators").
//!
//! The layers, each using only those above it in this list (see `ARCHITECTURE.md`):
//! [`arm`] (the analytic model), [`plant`], [`control`], [`trajectory`], [`sim`] (the runner and
//! its sinks), [`scenario`] (the file format), [`registry`] (every controller, built-in or a
//! user's, described in one value), [`experiment`] (many runs: sweeps, robustness, margins,
//! claims), [`log`] (MCAP), [`output`] and [`plot`], and the [`cli`]. Under them all, [`links`]
//! holds the list of the numbers of links armlab is compiled for, and [`with_links!`], which turns
//! a scenario's N into a `const N`.
//!
//! Cargo features (all on by default): `cli` (the command line and the binary; turns on the other
//! two), `live` (the live Foxglove server, `log::live`) and `plots` (`plot`, `output::report`,
//! `output::reproduce`). A library dependency that needs none of them uses
//! `default-features = false` and builds without clap, indicatif, signal-hook, tungstenite and
//! plotters.
//!
//! ```
//! use armlab::{experiment, registry::Registry, scenario::Scenario};
//! let mut sc = Scenario::paper();
//! sc.timing.duration_s = 1.0;
//! let reg = Registry::builtin();
//! let summary = experiment::summarize(&sc, reg.get("xd").unwrap()).unwrap();
//! assert!(!summary.diverged && summary.rms_error_m < 0.5);
//! ```
#![warn(missing_docs)]
#![forbid(unsafe_code)]
// Validation writes `!(x > 0.0)` on purpose: unlike `x <= 0.0`, it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Numerical loops index several arrays by joint or unit number; iterators would hide the maths.
#![allow(clippy::needless_range_loop)]

pub mod arm;
pub mod bench;
#[cfg(feature = "cli")]
pub mod cli;
pub mod control;
pub mod error;
pub mod exact;
pub mod experiment;
pub mod input;
pub mod links;
pub mod log;
pub mod output;
pub mod plant;
pub mod platform;
#[cfg(feature = "plots")]
pub mod plot;
pub mod registry;
pub mod scenario;
pub mod sim;
pub mod text;
pub mod trajectory;
pub mod version;

pub use error::{Error, Result};

/// The README's code blocks, compiled and run as doc-tests so that its library example stays
/// true.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

/// The Rust code blocks of the book's tour (docs/book/src/tour.md), run as doc-tests.
#[cfg(doctest)]
#[doc = include_str!("../docs/book/src/tour.md")]
pub struct BookTourDoctests;

/// The Rust code blocks of the book's Rust tutorial (docs/book/src/tutorial-rust.md).
#[cfg(doctest)]
#[doc = include_str!("../docs/book/src/tutorial-rust.md")]
pub struct BookRustTutorialDoctests;

/// The Rust code blocks of the book's chapter on the number of links (docs/book/src/links.md).
#[cfg(doctest)]
#[doc = include_str!("../docs/book/src/links.md")]
pub struct BookLinksDoctests;
