//! The descriptor of one controller ([`ControllerSpec`]); the two parts it may have, its own
//! scenario table ([`TableSpec`]) and its learning rate ([`RateSpec`]), are in `table.rs`.

use super::batch::{BatchAnyLinks, BatchControl, BatchFn};
use super::look::Pen;
pub use super::table::{RateSpec, TableSpec};
use crate::control::{Controller, ControllerId};
use crate::error::Result;
use crate::links::{ByLinks, Family, Make, Visit};
use crate::scenario::Scenario;
use crate::scenario::validate::Check;
use std::borrow::Cow;
use std::sync::Arc;

/// A controller of an arm of N links (by default the paper's two) as a run owns it.
pub type Built<const N: usize = 2> = Box<dyn Controller<N> + Send>;

/// How a controller is made for a scenario of N links.
pub type BuildFn<const N: usize = 2> = dyn Fn(&Scenario) -> Result<Built<N>> + Send + Sync;

/// How a controller is made for a scenario of any number of links: one generic function, which
/// [`ControllerSpec::any_links`] instantiates for every size armlab is compiled for
/// ([`crate::scenario::SUPPORTED_LINKS`]).
pub trait BuildAnyLinks: Send + Sync + 'static {
    /// The controller for a run on `sc`, an arm of N = `sc.links()` links.
    fn build<const N: usize>(&self, sc: &Scenario) -> Result<Built<N>>;
}

/// A controller's builds, one per supported number of links (`None`: no build for N).
struct Builds;
impl Family for Builds {
    type Of<const N: usize> = Option<Arc<BuildFn<N>>>;
}

/// A controller's batched forms, one per supported number of links (`None`: none for N).
struct Batches;
impl Family for Batches {
    type Of<const N: usize> = Option<Arc<BatchFn<N>>>;
}

/// Every size's build, from one generic build ([`ControllerSpec::any_links`]).
struct EverySize<B>(Arc<B>);
impl<B: BuildAnyLinks> Make<Builds> for EverySize<B> {
    fn make<const N: usize>(&mut self) -> Option<Arc<BuildFn<N>>> {
        let b = self.0.clone();
        Some(Arc::new(move |sc: &Scenario| b.build::<N>(sc)))
    }
}
impl<B: BatchAnyLinks> Make<Batches> for EverySize<B> {
    fn make<const N: usize>(&mut self) -> Option<Arc<BatchFn<N>>> {
        let b = self.0.clone();
        Some(Arc::new(move || b.start::<N>()))
    }
}

/// The sizes that have a build.
struct Present(Vec<usize>);
impl Visit<Builds> for Present {
    fn visit<const N: usize>(&mut self, build: &Option<Arc<BuildFn<N>>>) {
        if build.is_some() {
            self.0.push(N);
        }
    }
}

/// Which tracking figure a controller has in `armlab reproduce`.
#[derive(Clone, Debug, PartialEq)]
enum FigureChoice {
    /// `extra_NAME`, titled from its description.
    Default,
    /// Its own.
    Own(Figure),
    /// None (the oracle's would repeat ct's).
    Without,
}

/// A check of a scenario, returning the key and what was expected on failure.
pub type CheckFn = dyn Fn(&Scenario) -> Check + Send + Sync;

/// A legend label written from the scenario that ran.
pub type LabelFn = dyn Fn(&Scenario) -> String + Send + Sync;

/// One of a controller's figures: file stem and title.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// File stem (`fig5a_tau`).
    pub stem: String,
    /// Title.
    pub title: String,
}

/// Everything armlab knows about one controller, in one value: its name and description, how
/// to build it, its scenario table, its learning rate and scan range, the unit of its Φ, and its
/// pen, label and tracking figure. Commands, logs and figures read only this.
///
/// ```
/// use armlab::registry::{ControllerSpec, Registry};
/// let reg = Registry::builtin();
/// let tau = reg.get("tau").unwrap();
/// assert_eq!(tau.phi_unit(), "N·m");
/// assert_eq!(tau.rate_keys(), ["controller.nn.eta.tau"]);
/// assert!(reg.get("ct").unwrap().rate().is_none());
/// ```
#[derive(Clone)]
pub struct ControllerSpec {
    id: ControllerId,
    description: Cow<'static, str>,
    builds: ByLinks<Builds>,
    table: Option<Arc<TableSpec>>,
    rate: Option<RateSpec>,
    phi_unit: Cow<'static, str>,
    pen: Option<Pen>,
    spare_pen: bool,
    label: Option<Arc<LabelFn>>,
    figure: FigureChoice,
    in_paper: bool,
    requires: Vec<Arc<CheckFn>>,
    batches: ByLinks<Batches>,
}

impl std::fmt::Debug for ControllerSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ControllerSpec")
            .field("name", &self.id)
            .field("description", &self.description)
            .field("table", &self.table.as_ref().map(|t| t.key().to_string()))
            .field("rate", &self.rate)
            .finish_non_exhaustive()
    }
}

impl ControllerSpec {
    /// A controller of the two-link arm named `name` (letters, digits, `_` and `-`), described in
    /// one line, made by `build` for each run. Its Φ is taken to be a torque (N·m) unless
    /// [`Self::phi_unit`] says otherwise; it gets a pen of its own when registered. Add a
    /// build for another size with [`Self::with_links`] (or [`Self::with_three_links`]), or use
    /// [`Self::any_links`].
    pub fn new(
        name: &str,
        description: impl Into<Cow<'static, str>>,
        build: impl Fn(&Scenario) -> Result<Built<2>> + Send + Sync + 'static,
    ) -> Self {
        Self::bare(name, description).with_two_links(build)
    }

    /// A controller for arms of every supported number of links, made by one generic `build`.
    pub fn any_links(
        name: &str,
        description: impl Into<Cow<'static, str>>,
        build: impl BuildAnyLinks,
    ) -> Self {
        let mut spec = Self::bare(name, description);
        spec.builds = ByLinks::new(EverySize(Arc::new(build)));
        spec
    }

    /// With (or replacing) the build for arms of N links (N one of
    /// [`crate::scenario::SUPPORTED_LINKS`]: another N does not compile).
    ///
    /// ```
    /// use armlab::registry::{ControllerSpec, Registry};
    /// let ct = Registry::builtin().get("ct").unwrap().clone();
    /// let mine = ControllerSpec::new("mine", "ct's two-link law", {
    ///     let ct = ct.clone();
    ///     move |sc| ct.build::<2>(sc)
    /// });
    /// assert_eq!(mine.links(), [2]);
    /// let mine = mine.with_links::<3>(move |sc| ct.build::<3>(sc));
    /// assert_eq!(mine.links(), [2, 3]);
    /// ```
    pub fn with_links<const N: usize>(
        mut self,
        build: impl Fn(&Scenario) -> Result<Built<N>> + Send + Sync + 'static,
    ) -> Self {
        self.builds.set::<N>(Some(Arc::new(build)));
        self
    }

    /// With (or replacing) the build for two-link arms.
    pub fn with_two_links(
        self,
        build: impl Fn(&Scenario) -> Result<Built<2>> + Send + Sync + 'static,
    ) -> Self {
        self.with_links::<2>(build)
    }

    /// With (or replacing) the build for three-link arms.
    pub fn with_three_links(
        self,
        build: impl Fn(&Scenario) -> Result<Built<3>> + Send + Sync + 'static,
    ) -> Self {
        self.with_links::<3>(build)
    }

    /// The numbers of links it can be built for.
    pub fn links(&self) -> Vec<usize> {
        let mut present = Present(Vec::new());
        self.builds.visit(&mut present);
        present.0
    }

    fn bare(name: &str, description: impl Into<Cow<'static, str>>) -> Self {
        Self {
            id: ControllerId::intern(name),
            description: description.into(),
            builds: ByLinks::default(),
            table: None,
            rate: None,
            phi_unit: "N·m".into(),
            pen: None,
            spare_pen: false,
            label: None,
            figure: FigureChoice::Default,
            in_paper: false,
            requires: Vec::new(),
            batches: ByLinks::default(),
        }
    }

    /// With a batched form: commands for many arms of a batched world at one control instant
    /// in one call (see [`super::batch`]), for arms of every supported number of links.
    pub fn with_batch(mut self, batch: impl BatchAnyLinks) -> Self {
        self.batches = ByLinks::new(EverySize(Arc::new(batch)));
        self
    }

    /// A batched form for a world of arms of N links, if it has one.
    pub fn batch<const N: usize>(&self) -> Option<Box<dyn BatchControl<N>>> {
        self.batches.get::<N>()?.as_ref().map(|start| start())
    }

    /// With its own scenario table (shared with other controllers if the same `Arc` is given).
    pub fn with_table(mut self, table: impl Into<Arc<TableSpec>>) -> Self {
        self.table = Some(table.into());
        self
    }

    /// With a learning rate that margins and tune scan (its keys are in the controller's table).
    pub fn with_rate(mut self, rate: RateSpec) -> Self {
        self.rate = Some(rate);
        self
    }

    /// With the unit of its Φ (the learned correction it reports).
    pub fn with_phi_unit(mut self, unit: impl Into<Cow<'static, str>>) -> Self {
        self.phi_unit = unit.into();
        self
    }

    /// With its own pen.
    pub fn with_pen(mut self, pen: Pen) -> Self {
        self.pen = Some(pen);
        self
    }

    /// With a legend label written from the scenario that ran (default: "name: description").
    pub fn with_label(
        mut self,
        label: impl Fn(&Scenario) -> String + Send + Sync + 'static,
    ) -> Self {
        self.label = Some(Arc::new(label));
        self
    }

    /// With a tracking figure of its own in `armlab reproduce` (default: `extra_NAME`).
    pub fn with_figure(mut self, stem: &str, title: &str) -> Self {
        self.figure = FigureChoice::Own(Figure {
            stem: stem.into(),
            title: title.into(),
        });
        self
    }

    /// Without a tracking figure of its own (the oracle's would repeat ct's).
    pub fn without_figure(mut self) -> Self {
        self.figure = FigureChoice::Without;
        self
    }

    /// Marks one of the paper's own controllers (its figures and claims are the paper's).
    pub(crate) fn in_paper(mut self) -> Self {
        self.in_paper = true;
        self
    }

    /// With a precondition a scenario must meet for this controller to run (checked before any
    /// run starts, as the table is).
    pub fn requiring(mut self, check: impl Fn(&Scenario) -> Check + Send + Sync + 'static) -> Self {
        self.requires.push(Arc::new(check));
        self
    }

    pub(super) fn set_pen(&mut self, pen: Pen) {
        self.pen = Some(pen);
    }

    pub(super) fn has_own_pen(&self) -> bool {
        self.pen.is_some() && !self.spare_pen
    }

    pub(super) fn uses_spare_pen(&self) -> bool {
        self.spare_pen
    }

    pub(super) fn mark_spare_pen(&mut self) {
        self.spare_pen = true;
    }

    /// Its id, as records and summaries carry it.
    pub fn id(&self) -> ControllerId {
        self.id
    }

    /// Its name.
    pub fn name(&self) -> &'static str {
        self.id.name()
    }

    /// Its one-line description.
    pub fn description(&self) -> &str {
        &self.description
    }

    /// Its own table, if it has one.
    pub fn table(&self) -> Option<&TableSpec> {
        self.table.as_deref()
    }

    /// Its learning rate, if it has one.
    pub fn rate(&self) -> Option<&RateSpec> {
        self.rate.as_ref()
    }

    /// True when it has a learning rate (it adapts online, and margins and tune can scan it).
    pub fn learns(&self) -> bool {
        self.rate.is_some()
    }

    /// The unit of its Φ.
    pub fn phi_unit(&self) -> &str {
        &self.phi_unit
    }

    /// Its pen (every registered controller has one).
    pub fn pen(&self) -> Pen {
        self.pen.unwrap_or(super::look::SPARE[0])
    }

    /// Its legend label on `sc`.
    pub fn label(&self, sc: &Scenario) -> String {
        match &self.label {
            Some(f) => f(sc),
            None => format!("{}: {}", self.name(), self.description),
        }
    }

    /// Its tracking figure: its own, `extra_NAME` by default, or none.
    pub fn figure(&self) -> Option<Figure> {
        match &self.figure {
            FigureChoice::Own(f) => Some(f.clone()),
            FigureChoice::Without => None,
            FigureChoice::Default => Some(Figure {
                stem: format!("extra_{}", crate::scenario::file_stem(self.name())),
                title: format!("Beyond the paper: {} ({})", self.description, self.name()),
            }),
        }
    }

    /// True for the paper's own controllers (ct, the four schemes, the oracle).
    pub fn is_in_paper(&self) -> bool {
        self.in_paper
    }

    /// The full dotted keys of its learning rate (`controller.nn.eta.tau`); empty without one.
    pub fn rate_keys(&self) -> Vec<String> {
        match (&self.rate, &self.table) {
            (Some(r), Some(t)) => r.keys.iter().map(|k| format!("{}.{k}", t.path())).collect(),
            _ => Vec::new(),
        }
    }

    /// Its learning rate on `sc`, if it has one.
    pub fn rate_on(&self, sc: &Scenario) -> Option<f64> {
        let (r, t) = (self.rate.as_ref()?, self.table.as_ref()?);
        number(get_path(&t.effective(sc), &r.keys[0])?)
    }

    /// Set its learning rate on `sc` to `rate` (the other rate keys keep their ratio to it);
    /// nothing for a controller without one.
    pub fn set_rate(&self, sc: &mut Scenario, rate: f64) {
        let (Some(r), Some(t)) = (self.rate.as_ref(), self.table.as_ref()) else {
            return;
        };
        let eff = t.effective(sc);
        let old = get_path(&eff, &r.keys[0]).and_then(number).unwrap_or(0.0);
        let own = sc.controller_table_mut(t.key());
        for k in &r.keys[1..] {
            let v = get_path(&eff, k).and_then(number).unwrap_or(rate);
            let scaled = if old > 0.0 { v * rate / old } else { rate };
            set_path(own, k, toml::Value::Float(scaled));
        }
        set_path(own, &r.keys[0], toml::Value::Float(rate));
    }

    /// Multiply its effective step on `sc` by `k`: through its step-scale key (after any cap
    /// of its law), or, without one, by scaling its rate. Nothing for a controller without a
    /// rate.
    pub fn scale_step(&self, sc: &mut Scenario, k: f64) {
        let (Some(r), Some(t)) = (self.rate.as_ref(), self.table.as_ref()) else {
            return;
        };
        match &r.step_scale_key {
            Some(key) => {
                let old = get_path(&t.effective(sc), key)
                    .and_then(number)
                    .unwrap_or(1.0);
                set_path(
                    sc.controller_table_mut(t.key()),
                    key,
                    toml::Value::Float(old * k),
                );
            }
            None => {
                if let Some(rate) = self.rate_on(sc) {
                    self.set_rate(sc, rate * k);
                }
            }
        }
    }

    /// Check that `sc` lets this controller run: its number of links, its table, then its
    /// preconditions.
    pub fn check(&self, sc: &Scenario) -> Check {
        let (n, links) = (sc.links(), self.links());
        if !links.contains(&n) {
            return Err(crate::scenario::validate::bad(
                "arm.lengths_m",
                format!(
                    "an arm `{}` is built for ({links:?} links), got {n} links",
                    self.name()
                ),
            ));
        }
        if let Some(t) = &self.table {
            t.check(sc)?;
        }
        self.requires.iter().try_for_each(|r| r(sc))
    }

    /// Build the controller for a run on `sc`, an arm of N links (an error if it has no build
    /// for N).
    pub fn build<const N: usize>(&self, sc: &Scenario) -> Result<Built<N>> {
        match self.builds.get::<N>() {
            Some(Some(build)) => build(sc),
            _ => Err(crate::Error::input(format!(
                "controller `{}` is built for {:?} links, not {N}",
                self.name(),
                self.links()
            ))),
        }
    }
}

/// A number of a TOML value (an integer reads as a float).
fn number(v: &toml::Value) -> Option<f64> {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

/// The value at a dotted path within a table.
fn get_path<'a>(t: &'a toml::Table, path: &str) -> Option<&'a toml::Value> {
    let mut parts = path.split('.');
    let mut v = t.get(parts.next()?)?;
    for p in parts {
        v = v.as_table()?.get(p)?;
    }
    Some(v)
}

/// Set the value at a dotted path within a table, making tables on the way.
fn set_path(t: &mut toml::Table, path: &str, value: toml::Value) {
    let parts: Vec<&str> = path.split('.').collect();
    let mut at = t;
    for p in &parts[..parts.len() - 1] {
        let entry = at
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if !entry.is_table() {
            *entry = toml::Value::Table(toml::Table::new());
        }
        at = entry.as_table_mut().expect("made a table just now");
    }
    at.insert(parts[parts.len() - 1].to_string(), value);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::registry::Registry;

    #[test]
    fn builds_are_kept_per_number_of_links() {
        let ct = Registry::builtin().get("ct").unwrap().clone();
        assert_eq!(ct.links(), crate::scenario::SUPPORTED_LINKS);
        let two_only = ControllerSpec::new("two_only", "ct on two links", {
            let ct = ct.clone();
            move |sc| ct.build::<2>(sc)
        });
        assert_eq!(two_only.links(), [2]);
        let sc = Scenario::paper();
        assert!(two_only.build::<2>(&sc).is_ok());
        let err = two_only.build::<3>(&sc).err().unwrap().to_string();
        assert!(err.contains("built for [2] links, not 3"), "{err}");
        assert!(two_only.build::<5>(&sc).is_err());
        assert!(two_only.batch::<2>().is_none() && ct.batch::<2>().is_none());
        let both = two_only.with_three_links(move |sc| ct.build::<3>(sc));
        assert_eq!(both.links(), [2, 3]);
    }

    #[test]
    fn figure_is_the_default_its_own_or_none() {
        let ct = Registry::builtin().get("ct").unwrap().clone();
        let default = ControllerSpec::new("fig_default", "a law", move |sc| ct.build::<2>(sc));
        let stem = |s: &ControllerSpec| s.figure().map(|f| f.stem);
        assert_eq!(stem(&default), Some("extra_fig_default".to_string()));
        let own = default.clone().with_figure("mine", "My figure");
        assert_eq!(stem(&own), Some("mine".to_string()));
        assert_eq!(own.figure().unwrap().title, "My figure");
        assert_eq!(own.without_figure().figure(), None);
    }
}
