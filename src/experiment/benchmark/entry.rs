//! Entries of a benchmark: a registered controller (built-in, a user's Rust spec or a Python
//! object), optionally with a scenario fragment's settings (its rates, its law) applied to every
//! scenario.

use crate::error::{Error, Result};
use crate::registry::{ControllerSpec, Registry};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// One entry: a controller and the settings it runs every scenario with.
#[derive(Clone, Debug)]
pub struct Entry {
    /// Its name on the leaderboard: the controller's, or `CONTROLLER@STEM` with a fragment.
    pub name: String,
    /// The controller.
    pub controller: Arc<ControllerSpec>,
    /// `--set`-style settings applied to every scenario (a fragment's), before the seed.
    pub overrides: Vec<String>,
    /// Where it comes from: `builtin`, `configuration FILE`, `user`.
    pub source: String,
}

/// What a result records of an entry.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct EntryInfo {
    /// Its name on the leaderboard.
    pub name: String,
    /// The controller's name.
    pub controller: String,
    /// Its description.
    pub description: String,
    /// Where it comes from.
    pub source: String,
    /// The settings it runs with, in order.
    pub overrides: Vec<String>,
    /// True when it has a learning rate (it gets an η-margin).
    pub learns: bool,
}

impl Entry {
    /// A registered controller at its shipped rates.
    pub fn controller(spec: &Arc<ControllerSpec>, source: &str) -> Self {
        Self {
            name: spec.name().to_string(),
            controller: spec.clone(),
            overrides: Vec::new(),
            source: source.into(),
        }
    }

    /// `NAME` (a registered controller) or `NAME@FILE` (with a fragment's settings; `FILE`
    /// relative to `dir` when it is not absolute).
    pub fn parse(spec: &str, registry: &Registry, dir: &Path, source: &str) -> Result<Self> {
        let (name, file) = match spec.split_once('@') {
            Some((n, f)) => (n.trim(), Some(f.trim())),
            None => (spec.trim(), None),
        };
        let controller = registry.find(name)?.clone();
        let Some(file) = file else {
            return Ok(Self::controller(&controller, source));
        };
        let path: PathBuf = if Path::new(file).is_absolute() {
            file.into()
        } else {
            dir.join(file)
        };
        let overrides = crate::scenario::load::overrides_from(&path)
            .map_err(|e| Error::input(format!("entry `{spec}`: {e}")))?;
        let stem = crate::scenario::file_stem(
            &path
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default(),
        );
        Ok(Self {
            name: format!("{name}@{stem}"),
            controller,
            overrides,
            source: format!("{source} {}", path.display()),
        })
    }

    /// What a result records of it.
    pub fn info(&self) -> EntryInfo {
        EntryInfo {
            name: self.name.clone(),
            controller: self.controller.name().to_string(),
            description: self.controller.description().to_string(),
            source: self.source.clone(),
            overrides: self
                .overrides
                .iter()
                .map(|o| crate::scenario::load::shown_override(o))
                .collect(),
            learns: self.controller.learns(),
        }
    }
}

/// The entries of a benchmark run: `ct` first (every ratio is to it), then the protocol's
/// (every built-in at its shipped rates when it says so, then its shipped configurations), then
/// the ones given, in order. Names must be distinct.
pub fn entries(
    protocol: &super::Protocol,
    registry: &Registry,
    given: &[Entry],
) -> Result<Vec<Entry>> {
    let mut out = vec![Entry::controller(registry.find("ct")?, "builtin")];
    if protocol.file.entries.builtin {
        for s in Registry::builtin().all() {
            if s.name() != "ct" {
                out.push(Entry::controller(registry.find(s.name())?, "builtin"));
            }
        }
    }
    let dir = protocol.path.parent().unwrap_or(Path::new("."));
    for c in &protocol.file.entries.configurations {
        out.push(Entry::parse(c, registry, dir, "configuration")?);
    }
    for e in given {
        if out.iter().any(|o| o.name == e.name) {
            return Err(Error::input(format!(
                "entry `{}`: already on the leaderboard (the entries are {})",
                e.name,
                out.iter()
                    .map(|o| o.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        out.push(e.clone());
    }
    // Every entry runs every scenario: one that cannot is refused before anything runs.
    let needed: std::collections::BTreeSet<usize> = protocol
        .scenarios
        .iter()
        .chain(&protocol.effect_bases)
        .map(|s| s.scenario.links())
        .collect();
    for e in &out {
        let has = e.controller.links();
        if let Some(n) = needed.iter().find(|n| !has.contains(n)) {
            let count = protocol
                .scenarios
                .iter()
                .filter(|s| s.scenario.links() == *n)
                .count();
            return Err(Error::input(format!(
                "entry `{}`: controller `{}` is built for {has:?} links, and {count} scenarios of {} are arms of {n} links; every entry runs every scenario (give it a build for {n} links: ControllerSpec::any_links or with_three_links)",
                e.name,
                e.controller.name(),
                protocol.label()
            )));
        }
    }
    Ok(out)
}
