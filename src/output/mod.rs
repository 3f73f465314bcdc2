//! Outputs: results written as tables, CSV or JSON through one small [`Exporter`] trait, the
//! reproduction report, and the files that hold them.
//!
//! - [`markdown`], [`csv`] and [`json`]: the three exporters;
//! - [`report`]: the reproduction's `report.md`, from the runs, the figures and the claims;
//! - [`reproduce`]: `armlab reproduce` as a library call (runs, `summary.json`, figures, report);
//! - [`notebook`]: the book's results tables, kept between markers that name their command;
//! - [`files`]: writing outputs so that a failure never leaves a partial file behind.

pub mod csv;
pub mod files;
pub mod json;
pub mod leaderboard;
pub mod leaderboard_html;
pub mod markdown;
pub mod notebook;
#[cfg(feature = "plots")]
pub mod report;
#[cfg(feature = "plots")]
pub mod reproduce;

pub use self::csv::Csv;
pub use json::Json;
pub use markdown::Markdown;

use crate::experiment::robustness::RobustnessRow;
use crate::experiment::sweep::SweepOutput;
use crate::sim::Summary;

/// A way of writing results out. Each method gives the whole text of one result.
///
/// ```
/// use armlab::experiment::compare;
/// use armlab::output::{Csv, Exporter, Markdown};
/// use armlab::registry::Registry;
/// use armlab::scenario::Scenario;
/// let mut sc = Scenario::paper();
/// sc.timing.duration_s = 0.5;
/// let rows = compare(&sc, Registry::builtin().all()).unwrap();
/// assert_eq!(Markdown.summaries(&rows).lines().count(), 2 + rows.len());
/// assert!(Csv.summaries(&rows).starts_with("scenario,controller,rms_error_m,"));
/// ```
pub trait Exporter {
    /// Run summaries, one per controller (`compare`, `run`).
    fn summaries(&self, rows: &[Summary]) -> String;
    /// The robustness matrix.
    fn robustness(&self, rows: &[RobustnessRow]) -> String;
    /// A sweep's results.
    fn sweep(&self, out: &SweepOutput) -> String;
}
