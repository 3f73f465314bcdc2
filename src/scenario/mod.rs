//! Scenario files: what a run is, as TOML.
//!
//! A scenario names the true arm, the controller's model error, the desired path, the
//! controller, the clock, the I/O effects and timed events. It is read in three steps, each in
//! its own module: [`load`] (TOML, `base =` inheritance, `--set` overrides), [`schema`] (the
//! serde types; unknown keys are refused) and [`validate`] (ranges and consistency, one
//! function per section); [`build`] then makes the plant, the controller and the runner's
//! settings. Errors name the file of a `base =` chain that set the offending key, with its line
//! and column ([`origin`]), the key and what was expected. A file describes an arm of any
//! supported number of links ([`SUPPORTED_LINKS`]): N is the length of `arm.lengths_m`.
//!
//! Each controller's own table (`[controller.nn]`, `[controller.adaptive]`, …) is kept here as
//! written; the controller's code in [`crate::registry`] reads and checks it, with its defaults.

pub mod build;
pub mod describe;
pub mod load;
pub mod origin;
pub mod randomize;
pub mod schema;
pub mod structure;
pub mod validate;

pub use origin::Origins;
pub use schema::*;

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The paper's number of links (its two-link arm): the size of the built-in scenario.
pub const LINKS: usize = 2;

/// The numbers of links armlab is compiled for (the list is in [`crate::links`]).
pub use crate::links::SUPPORTED_LINKS;

/// The paper scenario, embedded so the tool runs with no file.
pub const PAPER_TOML: &str = include_str!("../../scenarios/paper.toml");

/// The name the built-in paper scenario goes by in messages.
pub const PAPER_NAME: &str = "<built-in paper.toml>";

/// A whole scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used in summaries and file names.
    pub name: String,
    /// Seed of every random choice (NN start, model perturbation, sensor noise).
    pub seed: u64,
    /// The true arm.
    pub arm: ArmFile,
    /// The controller's model error.
    pub model: ModelFile,
    /// The desired path.
    pub trajectory: TrajectoryFile,
    /// The controller.
    pub controller: ControllerFile,
    /// The clock.
    pub timing: TimingFile,
    /// Actuators and sensors.
    #[serde(default)]
    pub io: IoFile,
    /// Timed events.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<EventFile>,
    /// Resource bounds (defaults apply when the table is absent).
    #[serde(default, skip_serializing_if = "is_default_limits")]
    pub limits: LimitsFile,
    /// Conditions drawn anew for each run, from the seed (see [`randomize`]).
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub randomize: randomize::RandomizeFile,
    /// The draws this scenario was made with, when [`Scenario::drawn`] made it.
    #[serde(skip)]
    pub(crate) drawn: Vec<randomize::Draw>,
    /// Where each key was set (not part of the scenario's contents).
    #[serde(skip)]
    pub(crate) origins: Origins,
}

fn is_default_limits(l: &LimitsFile) -> bool {
    *l == LimitsFile::default()
}

impl Scenario {
    /// The paper scenario's file as a TOML table (parsed once): the source of every default
    /// that a file may leave out.
    pub fn paper_text_table() -> &'static toml::Table {
        static TABLE: std::sync::OnceLock<toml::Table> = std::sync::OnceLock::new();
        TABLE.get_or_init(|| PAPER_TOML.parse().expect("the paper scenario parses"))
    }

    /// The built-in paper scenario.
    pub fn paper() -> Self {
        Self::parse(PAPER_TOML, PAPER_NAME, &[]).expect("the built-in scenario is valid")
    }

    /// Read and validate a file, then apply overrides.
    ///
    /// A file may start from another with `base = "other.toml"` (relative to its own folder): its
    /// tables are merged key by key over the base's, and arrays (including `[[events]]`) replace;
    /// a table that sets another `kind`, or `replace = true`, replaces the base's (see [`load`]).
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self> {
        let name = path.display().to_string();
        let text = crate::input::read_text(path, crate::input::MAX_TEXT_BYTES, "a scenario file")?;
        Self::parse_in(&text, &name, path.parent(), overrides)
    }

    /// Parse, override and validate TOML text; `file` names it in errors. A `base` key is resolved
    /// against the current directory.
    pub fn parse(text: &str, file: &str, overrides: &[String]) -> Result<Self> {
        Self::parse_in(text, file, None, overrides)
    }

    fn parse_in(text: &str, file: &str, dir: Option<&Path>, overrides: &[String]) -> Result<Self> {
        let scenario = load::parse_text(text, file, dir, overrides)?;
        scenario.validate(file)?;
        scenario.check_randomize(file)?;
        Ok(scenario)
    }

    /// Check ranges and consistency of every section but the controllers' own tables (which
    /// [`crate::registry::Registry::check`] checks); `file` names the scenario in errors.
    pub fn validate(&self, file: &str) -> Result<()> {
        validate::validate(self).map_err(|b| self.bad_input(file, &b))
    }

    /// The error for a bad value found by a check, placed at the line that set it when the
    /// scenario was loaded under the name `file` (else naming `file`).
    pub fn bad_input(&self, file: &str, b: &validate::Bad) -> Error {
        let place = if self.origins_name() == file {
            self.origins.place(&b.key)
        } else {
            file.to_string()
        };
        Error::Input(format!("{place}: key `{}`: {}", b.key, b.message))
    }

    /// The error for a bad value of this scenario, placed at the line that set it.
    pub fn refuse(&self, b: &validate::Bad) -> Error {
        self.bad_input(self.origins.file(), b)
    }

    /// The name the scenario was loaded under (empty for one built in code).
    fn origins_name(&self) -> &str {
        self.origins.file()
    }

    /// The name as one safe path component, for output file names: every character but
    /// letters, digits, `-`, `_` and `.` becomes `_`, and leading dots go, so that
    /// `name = "../x"` or an absolute name cannot write outside the output folder.
    pub fn file_stem(&self) -> String {
        file_stem(&self.name)
    }

    /// The number of links N: `arm.links`, else the length of `arm.lengths_m`.
    pub fn links(&self) -> usize {
        self.arm.links.unwrap_or(self.arm.lengths_m.len())
    }

    /// A per-link array of this scenario as `[f64; N]`; N must be [`Scenario::links`] (which
    /// validation makes every per-link array's length).
    pub fn per_link<const N: usize>(v: &[f64]) -> [f64; N] {
        assert_eq!(
            v.len(),
            N,
            "a per-link array of {} values read as {N} links",
            v.len()
        );
        std::array::from_fn(|i| v[i])
    }

    /// Give every per-link array that was left out its default, one value per link: at rest,
    /// no friction, model factors of 1, the paper's gains. An array given with the wrong length
    /// is kept as written, for validation to refuse by name.
    pub fn fill_link_defaults(&mut self) {
        let n = self.links();
        let fill = |v: &mut Vec<f64>, f: &dyn Fn(usize) -> f64| {
            if v.is_empty() {
                *v = (0..n).map(f).collect();
            }
        };
        fill(&mut self.arm.qd0_radps, &|_| 0.0);
        fill(&mut self.arm.coulomb_nm, &|_| 0.0);
        fill(&mut self.arm.viscous_nms, &|_| 0.0);
        fill(&mut self.model.inertia_factors, &|_| 1.0);
        fill(&mut self.controller.kp, &|i| schema::paper_gain(false, i));
        fill(&mut self.controller.kd, &|i| schema::paper_gain(true, i));
    }

    /// Check that the joint-space baselines can follow the path (inverse kinematics on the start
    /// pose's elbow branch, away from a singular J); the registry asks this of a scenario before
    /// it runs a controller that needs it.
    pub fn check_joint_reference(&self, file: &str) -> Result<()> {
        validate::joint_reference(self).map_err(|b| self.bad_input(file, &b))
    }

    /// A controller's own table (`nn`, `adaptive`, …) as the scenario gives it, if it does.
    pub fn controller_table(&self, key: &str) -> Option<&toml::Table> {
        self.controller.tables.get(key)
    }

    /// A controller's own table, to set keys in (made empty if the scenario has none; the
    /// controller's defaults then fill in the rest).
    pub fn controller_table_mut(&mut self, key: &str) -> &mut toml::Table {
        self.controller.tables.entry(key.to_string()).or_default()
    }

    /// The scenario as a TOML table, the controllers' own tables included.
    pub fn to_table(&self) -> toml::Table {
        let mut t = toml::Table::try_from(self).expect("a scenario always serialises");
        if let Some(toml::Value::Table(c)) = t.get_mut("controller") {
            for (k, v) in &self.controller.tables {
                c.insert(k.clone(), toml::Value::Table(v.clone()));
            }
        }
        t
    }

    /// The scenario as TOML text (after overrides), for logs.
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.to_table()).expect("a scenario always serialises")
    }
}

/// `name` as one safe path component (see [`Scenario::file_stem`]).
pub fn file_stem(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let s = s.trim_start_matches('.');
    if s.is_empty() {
        "scenario".into()
    } else {
        s.into()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_name_becomes_one_safe_path_component() {
        for (name, stem) in [
            ("paper", "paper"),
            ("../escaped", "_escaped"),
            ("/etc/passwd", "_etc_passwd"),
            ("..", "scenario"),
            ("a b/c", "a_b_c"),
            ("rod_links.v2", "rod_links.v2"),
        ] {
            let s = super::file_stem(name);
            assert_eq!(s, stem, "{name}");
            assert!(!s.contains('/') && !s.starts_with('.') && !s.is_empty());
        }
    }
}
