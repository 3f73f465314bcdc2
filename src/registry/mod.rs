//! The registry of controllers: one [`ControllerSpec`] per controller, and the list that every
//! command iterates.
//!
//! A controller's spec holds everything armlab needs to know about it (its name and description,
//! how to build it for a scenario, its own scenario table with defaults and checks, its learning
//! rate and the range that margins and tune scan, the unit of its Φ, and its pen, label and
//! figure), so that nothing else in armlab matches on controller kinds. The built-ins each live
//! in one file here:
//!
//! | file | controllers |
//! |---|---|
//! | [`ct`] | `ct`, computed torque on the wrong model (the baseline) |
//! | [`schemes`] | the paper's four NN schemes `tau`, `force`, `u`, `xd`, and `[controller.nn]` |
//! | [`oracle`] | `oracle`, computed torque on the exact model |
//! | [`adaptive`] | Slotine–Li adaptive computed torque, `[controller.adaptive]` |
//! | [`lewis`] | Lewis, Yeşildirek & Liu's NN controller, `[controller.lewis]` |
//! | [`composite`] | Slotine & Li's composite adaptation, `[controller.composite]` |
//! | [`concurrent`] | Chowdhary & Johnson's concurrent learning, `[controller.concurrent]` |
//! | [`dnn_lyap`] | Patil et al.'s deep network, every layer adapted, `[controller.dnn_lyap]` |
//! | [`neural_fly`] | O'Connell et al.'s Neural-Fly on a trained basis, `[controller.neural_fly]` |
//!
//! Adding a built-in is one new file here with a `specs()` function, and its name in the
//! [`builtins!`] list below.
//!
//! A user adds a controller without editing armlab: build a [`ControllerSpec`] and register it
//! with [`Registry::with`]; every multi-run command of the library (and of a command line made
//! with [`crate::cli::execute_with`]) then takes it beside the built-ins.
//!
//! This layer sits above `scenario` (a spec builds from a scenario and reads its table) and below
//! `experiment` (which runs what the registry holds).

pub mod batch;
pub mod look;
mod spec;
mod table;
mod typed;

/// Declares each built-in controller's file and lists its `specs()`, in the tables' order.
macro_rules! builtins {
    ($($file:ident),* $(,)?) => {
        $(pub mod $file;)*

        /// Every built-in controller's spec, file by file in the order of [`builtins!`].
        fn builtin_specs() -> Vec<ControllerSpec> {
            let mut all = Vec::new();
            $(all.extend($file::specs());)*
            all
        }
    };
}

// The paper's table first (ct, the four schemes, the oracle), then the baselines from the field,
// so that the paper's rows keep their places.
builtins!(
    ct, schemes, oracle, adaptive, lewis, composite, concurrent, dnn_lyap, neural_fly
);

pub use batch::{BatchAnyLinks, BatchArm, BatchControl};
pub use look::{Dash, Mark, Pen};
pub use spec::{
    BuildAnyLinks, BuildFn, Built, CheckFn, ControllerSpec, Figure, LabelFn, RateSpec, TableSpec,
};

use crate::error::{Error, Result};
use crate::scenario::Scenario;
use std::path::Path;
use std::sync::Arc;

/// The controllers a run can use, in the order tables list them.
#[derive(Clone, Debug)]
pub struct Registry {
    specs: Vec<Arc<ControllerSpec>>,
}

impl Registry {
    /// The built-in controllers: the paper's table (ct, the four schemes, the oracle), then the
    /// two baselines from the field, so that the paper's rows keep their places.
    pub fn builtin() -> Self {
        Self {
            specs: builtin_specs().into_iter().map(Arc::new).collect(),
        }
    }

    /// This registry with `spec` added after the others; refused if its name is taken or is
    /// not a plain name.
    pub fn with(mut self, spec: ControllerSpec) -> Result<Self> {
        self.register(spec)?;
        Ok(self)
    }

    /// Add `spec` after the others (see [`Registry::with`]). A spec without a pen gets the next
    /// spare one.
    pub fn register(&mut self, mut spec: ControllerSpec) -> Result<()> {
        let name = spec.name();
        let plain = !name.is_empty()
            && name.len() <= 64
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !plain {
            return Err(Error::input(format!(
                "controller name {name:?}: expected 1 to 64 letters, digits, `_` or `-`"
            )));
        }
        if self.get(name).is_some() {
            return Err(Error::input(format!(
                "controller name `{name}`: already registered (the names are {})",
                self.names().join(", ")
            )));
        }
        if let Some(r) = spec.rate() {
            r.check(name).map_err(Error::Input)?;
        }
        if spec.rate().is_some() && spec.table().is_none() {
            return Err(Error::input(format!(
                "controller `{name}`: a learning rate needs the controller's own table to set it in"
            )));
        }
        let spares = self.specs.iter().filter(|s| s.uses_spare_pen()).count();
        if !spec.has_own_pen() {
            spec.set_pen(look::spare(spares));
            spec.mark_spare_pen();
        }
        self.specs.push(Arc::new(spec));
        Ok(())
    }

    /// Every controller, in order.
    pub fn all(&self) -> &[Arc<ControllerSpec>] {
        &self.specs
    }

    /// Every name, in order.
    pub fn names(&self) -> Vec<&'static str> {
        self.specs.iter().map(|s| s.name()).collect()
    }

    /// The controller of a name.
    pub fn get(&self, name: &str) -> Option<&Arc<ControllerSpec>> {
        self.specs.iter().find(|s| s.name() == name)
    }

    /// The controller of a name, or an error that lists the names there are.
    pub fn find(&self, name: &str) -> Result<&Arc<ControllerSpec>> {
        self.get(name).ok_or_else(|| {
            Error::input(format!(
                "no controller `{name}`: expected one of {}{}",
                self.names().join(", "),
                crate::text::suggest(name, self.names())
            ))
        })
    }

    /// Every controller that learns (has a learning rate to scan), in order.
    pub fn learning(&self) -> Vec<Arc<ControllerSpec>> {
        self.specs.iter().filter(|s| s.learns()).cloned().collect()
    }

    /// The controllers named, in the order given; every controller when `names` is empty.
    pub fn pick(&self, names: &[String]) -> Result<Vec<Arc<ControllerSpec>>> {
        if names.is_empty() {
            return Ok(self.specs.clone());
        }
        names.iter().map(|n| self.find(n).cloned()).collect()
    }

    /// The learning controllers named (every one that learns when `names` is empty); a named
    /// controller without a learning rate is refused.
    pub fn pick_learning(&self, names: &[String]) -> Result<Vec<Arc<ControllerSpec>>> {
        if names.is_empty() {
            return Ok(self.learning());
        }
        let picked = self.pick(names)?;
        if let Some(s) = picked.iter().find(|s| !s.learns()) {
            let learners: Vec<&str> = self.learning().iter().map(|s| s.name()).collect();
            return Err(Error::input(format!(
                "{} has no learning rate to scan; expected one of {}",
                s.name(),
                learners.join(", ")
            )));
        }
        Ok(picked)
    }

    /// Check what of `sc` the controllers own: every `[controller.*]` table it gives belongs to a
    /// registered controller and passes that controller's checks, `controller.scheme` names a
    /// registered controller, and every controller of `runs` can run on it. `file` names the
    /// scenario in errors.
    pub fn check(&self, sc: &Scenario, file: &str, runs: &[Arc<ControllerSpec>]) -> Result<()> {
        self.check_known(sc, file)?;
        for key in sc.controller.tables.keys() {
            let owned = self
                .specs
                .iter()
                .any(|s| s.table().is_some_and(|t| t.key() == key));
            if !owned {
                let mut known: Vec<&str> = self
                    .specs
                    .iter()
                    .filter_map(|s| s.table().map(|t| t.key()))
                    .collect();
                known.dedup();
                return Err(sc.bad_input(
                    file,
                    &crate::scenario::validate::bad(
                        format!("controller.{key}"),
                        format!(
                            "the table of a registered controller ({}){}",
                            known.join(", "),
                            crate::text::suggest(key, known.iter().copied())
                        ),
                    ),
                ));
            }
        }
        let own = self.get(&sc.controller.scheme).ok_or_else(|| {
            sc.bad_input(
                file,
                &crate::scenario::validate::bad(
                    "controller.scheme",
                    format!(
                        "one of {}, got \"{}\"{}",
                        self.names().join(", "),
                        sc.controller.scheme,
                        crate::text::suggest(&sc.controller.scheme, self.names())
                    ),
                ),
            )
        })?;
        for s in std::iter::once(own).chain(runs) {
            s.check(sc).map_err(|b| sc.bad_input(file, &b))?;
        }
        Ok(())
    }

    /// Check what of `sc` the controllers of this registry own, and only that: each
    /// `[controller.*]` table one of them owns, by its code, and the scenario's own controller
    /// if it is one of them. A table or a `controller.scheme` that names no controller here is
    /// left for a registry that has it ([`Registry::check`] refuses them): how a scenario is
    /// checked before the controllers that will run on it are known (the Python bindings, whose
    /// users register theirs with each call).
    pub fn check_known(&self, sc: &Scenario, file: &str) -> Result<()> {
        for key in sc.controller.tables.keys() {
            let owner = self
                .specs
                .iter()
                .find_map(|s| s.table().filter(|t| t.key() == key));
            if let Some(table) = owner {
                table.check(sc).map_err(|b| sc.bad_input(file, &b))?;
            }
        }
        if let Some(own) = self.get(&sc.controller.scheme) {
            own.check(sc).map_err(|b| sc.bad_input(file, &b))?;
        }
        Ok(())
    }

    /// Read, validate and check a scenario file for the scenario's own controller.
    pub fn load(&self, path: &Path, overrides: &[String]) -> Result<Scenario> {
        let sc = Scenario::load(path, overrides)?;
        self.check(&sc, &path.display().to_string(), &[])?;
        Ok(sc)
    }

    /// Parse, validate and check scenario text (`file` names it) for its own controller.
    pub fn parse(&self, text: &str, file: &str, overrides: &[String]) -> Result<Scenario> {
        let sc = Scenario::parse(text, file, overrides)?;
        self.check(&sc, file, &[])?;
        Ok(sc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_controller_has_its_own_colour_and_marker_or_dash() {
        // On the one-axis figures (‖E‖ of every controller) each line must be told apart, in
        // colour and in greyscale (by its marker, or for spare pens by marker and dash).
        let mut reg = Registry::builtin();
        for i in 0..8 {
            let spec = ControllerSpec::new(&format!("user{i}"), "a user's", |_| {
                Err(Error::input("not built in this test"))
            });
            reg.register(spec).unwrap();
        }
        let all = reg.all();
        for (i, a) in all.iter().enumerate() {
            for (j, b) in all.iter().enumerate().skip(i + 1) {
                let (pa, pb) = (a.pen(), b.pen());
                assert!(
                    pa.rgb != pb.rgb || pa.dash != pb.dash,
                    "{} and {} look alike",
                    a.name(),
                    b.name()
                );
                let builtins = Registry::builtin().all().len();
                if i < builtins {
                    // A spare pen never takes a built-in's colour.
                    assert_ne!(
                        pa.rgb,
                        pb.rgb,
                        "{} and {} share a colour",
                        a.name(),
                        b.name()
                    );
                }
                if j < builtins {
                    // The built-ins differ in marker too.
                    assert_ne!(
                        pa.mark,
                        pb.mark,
                        "{} and {} share a marker",
                        a.name(),
                        b.name()
                    );
                }
            }
        }
    }

    #[test]
    fn a_taken_or_odd_name_is_refused() {
        let spec = |n: &str| ControllerSpec::new(n, "x", |_| Err(Error::input("unused")));
        let msg = Registry::builtin()
            .with(spec("tau"))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("already registered"), "{msg}");
        let msg = Registry::builtin()
            .with(spec("a b"))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("letters, digits"), "{msg}");
        assert!(Registry::builtin().with(spec("pd_gravity")).is_ok());
    }

    #[test]
    fn a_rate_range_that_is_not_finite_ordered_and_bounded_is_refused() {
        // `inf` made the scan's grid a "capacity overflow" panic (issue 28); 1e-300..1e300 and
        // 5e-324..1 asked for a grid of thousands of points per scenario.
        let spec = |lo: f64, hi: f64| {
            let t = TableSpec::new("mine", "k = 1.0".parse().unwrap(), |_| Ok(()));
            ControllerSpec::new("mine", "x", |_| Err(Error::input("unused")))
                .with_table(t)
                .with_rate(RateSpec::new(&["k"], "k", lo, hi))
        };
        for (lo, hi) in [
            (1.0, f64::INFINITY),
            (f64::NAN, 1.0),
            (1e-300, 1e300),
            (5e-324, 1.0),
            (0.0, 1.0),
            (-1.0, 1.0),
            (2.0, 1.0),
            (1.0, 1.0),
        ] {
            let msg = Registry::builtin()
                .with(spec(lo, hi))
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("controller `mine`: rate range: expected"),
                "[{lo}, {hi}]: {msg}"
            );
        }
        assert!(Registry::builtin().with(spec(1e-6, 1e6)).is_ok());
        // Every built-in's range passes the same rule.
        for s in Registry::builtin().all() {
            if let Some(r) = s.rate() {
                r.check(s.name()).unwrap();
            }
        }
    }

    #[test]
    fn the_builtins_are_the_papers_then_the_fields_in_order() {
        assert_eq!(
            Registry::builtin().names(),
            [
                "ct",
                "tau",
                "force",
                "u",
                "xd",
                "oracle",
                "adaptive",
                "lewis",
                "composite",
                "concurrent",
                "dnn_lyap",
                "neural_fly"
            ]
        );
    }
}
