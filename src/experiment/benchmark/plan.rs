//! The work of a benchmark as numbered units, the same list for every shard: runs (an entry on
//! a scenario at a seed) and margin searches (an entry, a knob, a scenario, a seed). Shard i of
//! n takes the units whose number is i modulo n, so that every unit belongs to exactly one
//! shard and a merge can check that none is missing.

use super::Protocol;
use super::effect::Knob;
use super::entry::Entry;
use serde::{Deserialize, Serialize};

/// Which run of an entry on a scenario at a seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// At its own rates: the run that is scored.
    Own,
    /// With its rate ten times higher: where the result does not change, η is irrelevant
    /// (a cap makes the step) and the entry is "η-insensitive" there.
    RateTimes10,
}

/// What a margin search starts from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// A scenario of the suites, by index.
    Scenario(usize),
    /// An effect base, by index.
    Base(usize),
}

/// One unit of work.
#[derive(Clone, Debug, PartialEq)]
pub enum Unit {
    /// One run.
    Run {
        /// The entry, by index.
        entry: usize,
        /// The scenario, by index.
        scenario: usize,
        /// The seed.
        seed: u64,
        /// Which run.
        variant: Variant,
    },
    /// One margin search.
    Margin {
        /// The entry, by index.
        entry: usize,
        /// What varies.
        knob: Knob,
        /// Where it starts.
        target: Target,
        /// The seed.
        seed: u64,
    },
}

/// Every unit of `protocol` for `entries`, in a fixed order: every entry's runs on every
/// scenario and seed; the rate-×10 runs of every learning entry on the margin seeds; then the
/// margin searches: the step of every learning entry and the delay of every entry but ct on
/// every scenario, and every effect family on every effect base, on the margin seeds.
pub fn units(protocol: &Protocol, entries: &[Entry]) -> Vec<Unit> {
    let mut out = Vec::new();
    let scenarios = 0..protocol.scenarios.len();
    let margin_seeds = margin_seeds(protocol);
    for e in 0..entries.len() {
        for s in scenarios.clone() {
            for &seed in &protocol.seeds {
                out.push(Unit::Run {
                    entry: e,
                    scenario: s,
                    seed,
                    variant: Variant::Own,
                });
            }
        }
    }
    let learning: Vec<usize> = (0..entries.len())
        .filter(|&e| entries[e].controller.learns())
        .collect();
    let compared: Vec<usize> = (0..entries.len())
        .filter(|&e| entries[e].controller.name() != "ct")
        .collect();
    for &e in &learning {
        for s in scenarios.clone() {
            for &seed in &margin_seeds {
                out.push(Unit::Run {
                    entry: e,
                    scenario: s,
                    seed,
                    variant: Variant::RateTimes10,
                });
            }
        }
    }
    let mut margin = |e: usize, knob: Knob, target: Target| {
        for &seed in &margin_seeds {
            out.push(Unit::Margin {
                entry: e,
                knob: knob.clone(),
                target,
                seed,
            });
        }
    };
    for &e in &learning {
        for s in scenarios.clone() {
            margin(e, Knob::Step, Target::Scenario(s));
        }
    }
    for &e in &compared {
        for s in scenarios.clone() {
            margin(e, Knob::Delay, Target::Scenario(s));
        }
    }
    for &e in &compared {
        for b in 0..protocol.effect_bases.len() {
            for (family, _) in &protocol.effects {
                margin(e, Knob::Effect(family.clone()), Target::Base(b));
            }
        }
    }
    out
}

/// The seeds margins are searched on (the quick subset's first seed for `--quick`).
pub fn margin_seeds(protocol: &Protocol) -> Vec<u64> {
    if protocol.quick {
        protocol.seeds.iter().take(1).copied().collect()
    } else {
        protocol.file.margins.seeds.clone()
    }
}

/// The units of shard `i` of `n`, with their numbers.
pub fn shard(all: Vec<Unit>, (i, n): (usize, usize)) -> Vec<(usize, Unit)> {
    all.into_iter()
        .enumerate()
        .filter(|(k, _)| k % n == i)
        .collect()
}
