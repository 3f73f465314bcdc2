//! Running a shard's units: every run at once through [`summarize_many`] (batched, parallel,
//! arms of any number of links), then every margin search round by round, each round one
//! parallel batch of every search's next probe and ct at the same magnitude.

use super::effect::{Knob, steps_per_period};
use super::entry::Entry;
use super::plan::{Target, Unit, Variant};
use super::results::{MarginRow, RunRow};
use super::search::{Probe, Search};
use super::{Protocol, ProtocolScenario};
use crate::error::{Error, Result};
use crate::experiment::{Case, Parallel, summarize_many};
use crate::registry::{ControllerSpec, Registry};
use crate::scenario::Scenario;
use crate::sim::Summary;
use std::collections::HashMap;

/// The scenarios every entry runs: each protocol scenario (and effect base) with the entry's
/// own settings, read once.
pub struct Scenarios<'a> {
    protocol: &'a Protocol,
    /// `[entry][scenario]`, then `[entry][base]`.
    own: Vec<Vec<Scenario>>,
    bases: Vec<Vec<Scenario>>,
}

impl<'a> Scenarios<'a> {
    /// Every protocol scenario and base with each entry's settings, checked by `registry`.
    pub fn new(protocol: &'a Protocol, registry: &Registry, entries: &[Entry]) -> Result<Self> {
        let with = |p: &ProtocolScenario, e: &Entry| -> Result<Scenario> {
            if e.overrides.is_empty() {
                return Ok(p.scenario.clone());
            }
            let mut all = vec![format!("timing.duration_s={:?}", protocol.file.duration_s)];
            all.extend(e.overrides.iter().cloned());
            registry
                .load(&p.file, &all)
                .map_err(|err| Error::input(format!("entry `{}`: {err}", e.name)))
        };
        let mut own = Vec::new();
        let mut bases = Vec::new();
        for e in entries {
            own.push(
                protocol
                    .scenarios
                    .iter()
                    .map(|p| with(p, e))
                    .collect::<Result<_>>()?,
            );
            bases.push(
                protocol
                    .effect_bases
                    .iter()
                    .map(|p| with(p, e))
                    .collect::<Result<_>>()?,
            );
        }
        Ok(Self {
            protocol,
            own,
            bases,
        })
    }

    /// Entry `e`'s scenario `target` at `seed`.
    fn of(&self, e: usize, target: Target, seed: u64) -> Scenario {
        let mut sc = match target {
            Target::Scenario(s) => self.own[e][s].clone(),
            Target::Base(b) => self.bases[e][b].clone(),
        };
        sc.seed = seed;
        sc
    }

    /// The protocol's scenario `target` as it is (what ct runs), at `seed`.
    fn plain(&self, target: Target, seed: u64) -> Scenario {
        let mut sc = match target {
            Target::Scenario(s) => self.protocol.scenarios[s].scenario.clone(),
            Target::Base(b) => self.protocol.effect_bases[b].scenario.clone(),
        };
        sc.seed = seed;
        sc
    }

    /// `SUITE/NAME` of a target.
    fn key(&self, target: Target) -> String {
        match target {
            Target::Scenario(s) => self.protocol.scenarios[s].key(),
            Target::Base(b) => format!("base/{}", self.protocol.effect_bases[b].name),
        }
    }
}

/// The late error of a summary, `None` when the run diverged.
fn late(s: &Summary) -> Option<f64> {
    (!s.diverged && s.rms_error_late_m.is_finite()).then_some(s.rms_error_late_m)
}

/// Run `scenarios` (each with its controller) in one parallel batch: their summaries.
fn summaries(jobs: &[(Scenario, &ControllerSpec)], par: Parallel<'_>) -> Result<Vec<Summary>> {
    let cases: Vec<Case> = jobs.iter().map(|(sc, c)| Case::new(sc, c)).collect();
    summarize_many(&cases, par)?
        .into_iter()
        .map(|s| s.ok_or_else(|| Error::interrupted("the benchmark was stopped before its end")))
        .collect()
}

/// Run the run units: a row each.
pub fn runs(
    units: &[(usize, Unit)],
    entries: &[Entry],
    scenarios: &Scenarios<'_>,
    par: Parallel<'_>,
) -> Result<Vec<RunRow>> {
    let mut jobs = Vec::new();
    let mut rows = Vec::new();
    for (k, u) in units {
        let Unit::Run {
            entry,
            scenario,
            seed,
            variant,
        } = u
        else {
            continue;
        };
        let spec = entries[*entry].controller.as_ref();
        let mut sc = scenarios.of(*entry, Target::Scenario(*scenario), *seed);
        if *variant == Variant::RateTimes10
            && let Some(rate) = spec.rate_on(&sc)
        {
            spec.set_rate(&mut sc, 10.0 * rate);
        }
        jobs.push((sc, spec));
        rows.push((*k, *entry, *scenario, *seed, *variant));
    }
    let got = summaries(&jobs, par)?;
    Ok(rows
        .into_iter()
        .zip(got)
        .map(|((unit, e, s, seed, variant), sum)| RunRow {
            unit,
            entry: entries[e].name.clone(),
            scenario: scenarios.key(Target::Scenario(s)),
            seed,
            variant,
            rms_error_late_m: late(&sum),
            rms_error_m: (!sum.diverged && sum.rms_error_m.is_finite()).then_some(sum.rms_error_m),
            diverged: sum.diverged,
            converge_time_s: sum.converge_time_s,
            peak_torque_nm: sum.peak_torque_nm.is_finite().then_some(sum.peak_torque_nm),
            steps: sum.steps,
        })
        .collect())
}

/// One margin search in flight.
struct Flight {
    unit: usize,
    entry: usize,
    knob: Knob,
    target: Target,
    seed: u64,
    search: Search,
}

/// ct's late error at one magnitude of one knob on one target and seed (the step does not
/// change ct: its magnitude is left out).
type CtKey = (String, u64, String, u64);

/// Whose a job of a round is: a search's probe at a magnitude, or ct's run at one.
#[derive(PartialEq)]
enum Owner {
    Search(usize, f64),
    Ct(CtKey),
}

/// How much lower than ct's a late error must be for a probe to work: more than rounding (a
/// Python copy of ct "beat" the built-in by 4·10⁻¹⁸ m, 6·10⁻¹⁶ of the error).
pub const BEATS: f64 = 1e-9;

/// Run the margin units, round by round: a row each.
pub fn margins(
    units: &[(usize, Unit)],
    entries: &[Entry],
    scenarios: &Scenarios<'_>,
    registry: &Registry,
    par: Parallel<'_>,
) -> Result<Vec<MarginRow>> {
    let p = scenarios.protocol;
    let ct = registry.find("ct")?.clone();
    let mut flights: Vec<Flight> = Vec::new();
    for (k, u) in units {
        let Unit::Margin {
            entry,
            knob,
            target,
            seed,
        } = u
        else {
            continue;
        };
        let sc = scenarios.plain(*target, *seed);
        let cfg = match knob {
            Knob::Step => p.file.margins.step,
            Knob::Delay => p.file.margins.delay,
            Knob::Effect(f) => p
                .effects
                .iter()
                .find(|(n, _)| n == f)
                .map(|(_, s)| *s)
                .expect("the plan takes families from the protocol"),
        };
        let quantum = if knob.integer_steps() {
            sc.timing.physics_dt_s
        } else {
            0.0
        };
        flights.push(Flight {
            unit: *k,
            entry: *entry,
            knob: knob.clone(),
            target: *target,
            seed: *seed,
            search: Search::new(knob.base(&sc), cfg, quantum),
        });
    }
    let mut ct_late: HashMap<CtKey, Option<f64>> = HashMap::new();
    let ct_key = |f: &Flight, m: f64| -> CtKey {
        let m = if f.knob == Knob::Step { 1.0 } else { m };
        (
            scenarios.key(f.target),
            f.seed,
            f.knob.name().to_string(),
            m.to_bits(),
        )
    };
    while flights.iter().any(|f| !f.search.done()) {
        let mut jobs: Vec<(Scenario, &ControllerSpec)> = Vec::new();
        let mut owners: Vec<Owner> = Vec::new();
        let mut pending: std::collections::HashSet<CtKey> = Default::default();
        for (i, f) in flights.iter().enumerate() {
            let Some(m) = f.search.next() else { continue };
            let spec = entries[f.entry].controller.as_ref();
            let own = scenarios.of(f.entry, f.target, f.seed);
            // The first probe is the scenario exactly as it is.
            let first = f.search.probes.is_empty();
            jobs.push((
                if first {
                    own
                } else {
                    f.knob.apply(&own, spec, m)
                },
                spec,
            ));
            owners.push(Owner::Search(i, m));
            let key = ct_key(f, m);
            if !ct_late.contains_key(&key) && pending.insert(key.clone()) {
                let plain = scenarios.plain(f.target, f.seed);
                let sc = if first || f.knob == Knob::Step {
                    plain
                } else {
                    f.knob.apply(&plain, &ct, m)
                };
                jobs.push((sc, ct.as_ref()));
                owners.push(Owner::Ct(key));
            }
        }
        let got = summaries(&jobs, par)?;
        let mut probes = Vec::new();
        for (owner, s) in owners.into_iter().zip(got) {
            match owner {
                Owner::Ct(key) => {
                    ct_late.insert(key, late(&s));
                }
                Owner::Search(i, m) => probes.push((i, m, late(&s))),
            }
        }
        for (i, m, e) in probes {
            let f = &mut flights[i];
            let bar = ct_late[&ct_key(f, m)];
            f.search.record(Probe {
                m,
                works: e.is_some_and(|e| bar.is_none_or(|b| e < b * (1.0 - BEATS))),
                late_m: e,
                ct_late_m: bar,
            });
        }
    }
    Ok(flights
        .into_iter()
        .map(|f| {
            let spc = steps_per_period(&scenarios.plain(f.target, f.seed));
            MarginRow {
                unit: f.unit,
                entry: entries[f.entry].name.clone(),
                knob: f.knob.name().to_string(),
                scenario: scenarios.key(f.target),
                seed: f.seed,
                steps_per_period: spc,
                edge: f.search.edge(),
                probes: f.search.probes,
            }
        })
        .collect())
}
