//! The two parts a controller's spec may have: its own scenario table ([`TableSpec`]) and its
//! learning rate ([`RateSpec`]).

use super::spec::CheckFn;
use crate::scenario::Scenario;
use crate::scenario::validate::{Bad, Check};
use serde::de::DeserializeOwned;
use std::sync::Arc;

/// A controller's own scenario table, `[controller.KEY]`: its defaults, and the code that reads
/// and checks it. A scenario that leaves the table out gets the defaults; one that gives it has
/// its keys merged over them, as `base =` merges files.
#[derive(Clone)]
pub struct TableSpec {
    key: String,
    defaults: toml::Table,
    check: Arc<CheckFn>,
    /// Read as its defaults' types: an integer where the default is a float is a float.
    typed: bool,
}

impl TableSpec {
    /// The table `[controller.KEY]` with these defaults, checked by `check` (which should read
    /// the table with [`TableSpec::read`] and check its ranges).
    pub fn new(
        key: &str,
        defaults: toml::Table,
        check: impl Fn(&Scenario) -> Check + Send + Sync + 'static,
    ) -> Self {
        Self {
            key: key.into(),
            defaults,
            check: Arc::new(check),
            typed: false,
        }
    }

    /// A table whose schema is its defaults, for a controller that has no type of its own to
    /// read it into (a Python controller's `params`): a key the defaults lack is refused, as
    /// serde's `deny_unknown_fields` refuses one (with a "did you mean"), and so is a value of
    /// another kind than its default's (a string for a number, a table for a list). An integer
    /// stands for a float, and [`TableSpec::effective`] reads it as one.
    pub fn typed_by_defaults(key: &str, defaults: toml::Table) -> Self {
        let path = format!("controller.{key}");
        let schema = defaults.clone();
        let own = key.to_string();
        let mut t = Self::new(key, defaults, move |sc| match sc.controller_table(&own) {
            Some(given) => super::typed::conforms(&path, given, &schema),
            None => Ok(()),
        });
        t.typed = true;
        t
    }

    /// A table whose defaults are those of the paper scenario (`scenarios/paper.toml`), the one
    /// source of every built-in controller's defaults.
    pub fn with_paper_defaults(
        key: &str,
        check: impl Fn(&Scenario) -> Check + Send + Sync + 'static,
    ) -> Self {
        let defaults = Scenario::paper_text_table()
            .get("controller")
            .and_then(|c| c.get(key))
            .and_then(|t| t.as_table())
            .cloned()
            .unwrap_or_default();
        Self::new(key, defaults, check)
    }

    /// The table's key under `[controller]`.
    pub fn key(&self) -> &str {
        &self.key
    }

    /// The table's dotted path, `controller.KEY`.
    pub fn path(&self) -> String {
        format!("controller.{}", self.key)
    }

    /// The defaults.
    pub fn defaults(&self) -> &toml::Table {
        &self.defaults
    }

    /// The table in effect on `sc`: its own keys merged over the defaults (for a table
    /// [typed by its defaults](TableSpec::typed_by_defaults), read as their types).
    pub fn effective(&self, sc: &Scenario) -> toml::Table {
        let mut t = self.defaults.clone();
        if let Some(own) = sc.controller_table(&self.key) {
            crate::scenario::load::deep_merge(&mut t, own.clone());
        }
        if self.typed {
            super::typed::as_types_of(&mut t, &self.defaults);
        }
        t
    }

    /// The table in effect on `sc`, read as `T`; a bad key is named in full
    /// (`controller.KEY.…`).
    pub fn read<T: DeserializeOwned>(&self, sc: &Scenario) -> std::result::Result<T, Bad> {
        serde_path_to_error::deserialize(toml::Value::Table(self.effective(sc))).map_err(|e| {
            let rel = e.path().to_string();
            let key = if rel == "." {
                self.path()
            } else {
                format!("{}.{rel}", self.path())
            };
            Bad::said(
                key,
                crate::text::with_suggestion(e.inner().to_string().trim()),
            )
        })
    }

    /// Check the table in effect on `sc`.
    pub fn check(&self, sc: &Scenario) -> Check {
        (self.check)(sc)
    }
}

/// A controller's learning rate: the keys of its own table that set it, and the range that
/// `armlab margins` and `armlab tune` scan.
#[derive(Clone, Debug, PartialEq)]
pub struct RateSpec {
    /// Dotted keys within the controller's table. The first is the rate; setting it scales the
    /// others by the same factor, so that their ratio to it is kept (Lewis's g to f).
    pub keys: Vec<String>,
    /// The rate's symbol in tables and figures (η, γ, f).
    pub symbol: String,
    /// Lowest rate of the scan, > 0.
    pub lo: f64,
    /// Highest rate of the scan.
    pub hi: f64,
    /// A key of the controller's table that multiplies its effective step after anything that
    /// changes it (a step cap, a normalisation); `None` when the rate is the step itself, so
    /// that scaling the rate scales the step.
    pub step_scale_key: Option<String>,
}

impl RateSpec {
    /// Most decades a scan range may span: the built-ins span 7, and at the command line's
    /// finest grid (32 points a decade) 12 decades are 385 runs per scenario. A wider range is
    /// a typo (or `inf`), and its grid would not fit in memory.
    pub const MAX_DECADES: f64 = 12.0;

    /// A rate set by `keys` (the first is the rate), scanned over [lo, hi]; see
    /// [`RateSpec::check`] for the ranges [`Registry::register`](super::Registry::register)
    /// accepts.
    pub fn new(keys: &[&str], symbol: &str, lo: f64, hi: f64) -> Self {
        Self {
            keys: keys.iter().map(|k| k.to_string()).collect(),
            symbol: symbol.into(),
            lo,
            hi,
            step_scale_key: None,
        }
    }

    /// Check the scan range: finite, 0 < lo < hi, and at most [`RateSpec::MAX_DECADES`]
    /// decades wide (so that its grid has a bounded number of points); and at least one key.
    /// The message says what was expected, for the controller `name`.
    pub fn check(&self, name: &str) -> std::result::Result<(), String> {
        let (lo, hi) = (self.lo, self.hi);
        if self.keys.is_empty() || self.keys.iter().any(|k| k.trim().is_empty()) {
            return Err(format!(
                "controller `{name}`: a learning rate needs the key of its table that sets it"
            ));
        }
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo) {
            return Err(format!(
                "controller `{name}`: rate range: expected finite bounds with 0 < lo < hi, got [{lo}, {hi}]"
            ));
        }
        if (hi / lo).log10() > Self::MAX_DECADES {
            return Err(format!(
                "controller `{name}`: rate range: expected at most {} decades (hi/lo ≤ 1e{}), got [{lo}, {hi}] ({:.3e})",
                Self::MAX_DECADES,
                Self::MAX_DECADES,
                hi / lo
            ));
        }
        Ok(())
    }

    /// With a key that multiplies the effective step (see [`RateSpec::step_scale_key`]).
    pub fn with_step_scale(mut self, key: &str) -> Self {
        self.step_scale_key = Some(key.into());
        self
    }
}
