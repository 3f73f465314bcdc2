//! The fixed reference set behind the regret: every controller of the protocol's list at every
//! rate of its grid (one setting for a controller without a rate), on every scenario and seed
//! of the full protocol. e* of a scenario is the best median-over-seeds late error of any of
//! them; e_ct is ct's. The values are constants of a protocol version, as the human and random
//! scores of an Atari benchmark are: computed once (`armlab benchmark PROTOCOL
//! --reference-set`), committed beside the protocol, and part of its hash, so that no entry's
//! regret depends on which other entries ran, or on its own scan.

use super::Protocol;
use super::stats;
use crate::error::{Error, Result};
use crate::experiment::margins::log_grid;
use crate::experiment::{Case, Parallel, summarize_many};
use crate::registry::Registry;
use crate::scenario::Scenario;
use crate::version::Build;
use serde::{Deserialize, Serialize};

/// The reference values of one scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReferenceValue {
    /// `SUITE/NAME`.
    pub key: String,
    /// e*: the best median-over-seeds late RMS error of the reference set, in m.
    pub e_star_m: f64,
    /// Which setting reached it: `CONTROLLER` or `CONTROLLER@RATE`.
    pub best: String,
    /// ct's median-over-seeds late RMS error, in m (`null`: it diverged on most seeds).
    #[serde(with = "crate::sim::metrics::nan_as_null")]
    pub e_ct_m: f64,
}

/// The reference file of a protocol.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReferenceFile {
    /// The protocol's name.
    pub protocol: String,
    /// Its version.
    pub version: u32,
    /// The definition hash it was computed under.
    pub definition: String,
    /// The build that computed it.
    pub build: Build,
    /// The controllers of the set.
    pub controllers: Vec<String>,
    /// Points per decade of their grids.
    pub per_decade: usize,
    /// Runs made.
    pub runs: usize,
    /// The values, scenario by scenario.
    pub scenarios: Vec<ReferenceValue>,
}

/// Read a protocol's reference values; an error when there are none or they were computed for
/// another definition.
pub fn read(protocol: &Protocol) -> Result<ReferenceFile> {
    let path = protocol.reference_path();
    let regenerate = format!(
        "compute them with `armlab benchmark {} --reference-set`",
        protocol.path.display()
    );
    let text = std::fs::read_to_string(&path).map_err(|e| {
        Error::input(format!(
            "{}: no reference values ({e}); {regenerate}",
            path.display()
        ))
    })?;
    let r: ReferenceFile = serde_json::from_str(&text)
        .map_err(|e| Error::input(format!("{}: {e}", path.display())))?;
    if r.definition != protocol.definition {
        return Err(Error::input(format!(
            "{}: computed for another definition of {} ({}, the protocol is now {}): its file or scenarios changed, which makes a new version; {regenerate}",
            path.display(),
            r.protocol,
            r.definition,
            protocol.definition
        )));
    }
    Ok(r)
}

/// Every setting of the reference set: a controller and its rate (`None`: as the scenario has it).
fn settings(protocol: &Protocol, registry: &Registry) -> Result<Vec<(String, Option<f64>)>> {
    let mut out = Vec::new();
    for name in &protocol.file.reference.controllers {
        let spec = registry.find(name)?;
        match spec.rate() {
            Some(r) => {
                for rate in log_grid(r.lo, r.hi, protocol.file.reference.per_decade) {
                    out.push((name.clone(), Some(rate)));
                }
            }
            None => out.push((name.clone(), None)),
        }
    }
    Ok(out)
}

/// Compute the reference values of `protocol` (its full form): every setting on every scenario
/// and seed, in one parallel batch per scenario.
pub fn compute(
    protocol: &Protocol,
    registry: &Registry,
    par: Parallel<'_>,
) -> Result<ReferenceFile> {
    if protocol.quick {
        return Err(Error::input(
            "the reference set is computed for the whole protocol, not its --quick subset",
        ));
    }
    let (values, runs) = values(protocol, registry, &[], par)?;
    Ok(ReferenceFile {
        protocol: protocol.file.name.clone(),
        version: protocol.file.version,
        definition: protocol.definition.clone(),
        build: crate::version::build(),
        controllers: protocol.file.reference.controllers.clone(),
        per_decade: protocol.file.reference.per_decade,
        runs,
        scenarios: values,
    })
}

/// The reference values of the scenarios `keys` (`SUITE/NAME`; every scenario when empty), and
/// the runs they took: what a check of part of a committed reference file recomputes.
pub fn values(
    protocol: &Protocol,
    registry: &Registry,
    keys: &[&str],
    par: Parallel<'_>,
) -> Result<(Vec<ReferenceValue>, usize)> {
    let settings = settings(protocol, registry)?;
    let mut values = Vec::new();
    let mut runs = 0;
    for ps in protocol
        .scenarios
        .iter()
        .filter(|s| keys.is_empty() || keys.contains(&s.key().as_str()))
    {
        let mut built: Vec<(Scenario, usize)> = Vec::new();
        for (k, (name, rate)) in settings.iter().enumerate() {
            let spec = registry.find(name)?;
            for &seed in &protocol.seeds {
                let mut sc = ps.scenario.clone();
                sc.seed = seed;
                if let Some(r) = rate {
                    spec.set_rate(&mut sc, *r);
                }
                built.push((sc, k));
            }
        }
        let cases: Vec<Case> = built
            .iter()
            .map(|(sc, k)| Case::new(sc, registry.find(&settings[*k].0).expect("found above")))
            .collect();
        let got = summarize_many(&cases, par)?;
        runs += got.len();
        let mut late: Vec<Vec<f64>> = vec![Vec::new(); settings.len()];
        for ((_, k), s) in built.iter().zip(got) {
            let s = s.ok_or_else(|| Error::interrupted("the reference set was stopped"))?;
            late[*k].push(if s.diverged || !s.rms_error_late_m.is_finite() {
                f64::INFINITY
            } else {
                s.rms_error_late_m
            });
        }
        let medians: Vec<f64> = late.iter_mut().map(|v| stats::median(v)).collect();
        let (best_k, e_star) = medians
            .iter()
            .copied()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("the reference set has settings");
        let ct = settings
            .iter()
            .position(|(n, _)| n == "ct")
            .map(|k| medians[k])
            .unwrap_or(f64::NAN);
        let (name, rate) = &settings[best_k];
        values.push(ReferenceValue {
            key: ps.key(),
            e_star_m: e_star,
            best: match rate {
                Some(r) => format!("{name}@{r}"),
                None => name.clone(),
            },
            e_ct_m: if ct.is_finite() { ct } else { f64::NAN },
        });
    }
    Ok((values, runs))
}
