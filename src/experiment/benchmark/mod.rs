//! `armlab benchmark`: one fixed, versioned protocol (`benchmarks/v1.toml`) run for every entry
//! (every built-in at its shipped rates, the protocol's shipped configurations, and any user
//! controller), scored against a fixed reference set, with confidence intervals, margins and a
//! leaderboard.
//!
//! - [`protocol`]: the protocol file, its scenarios and its hash;
//! - [`entry`]: what an entry is;
//! - [`plan`]: the work as numbered units, and shards of it;
//! - [`effect`] and [`search`]: the knobs of the margins and the search for their edges;
//! - [`execute`]: running a shard's units;
//! - [`reference`]: the fixed reference set behind the regret;
//! - [`stats`]: normalised scores, rliable's aggregates and intervals, profiles;
//! - [`results`]: shard output, merging, the scored results and the leaderboard.
//!
//! A whole run is shard 0 of 1, merged: a merge of any split of the same run is bit-identical
//! to it.

pub mod effect;
pub mod entry;
pub mod execute;
pub mod plan;
pub mod protocol;
pub mod reference;
pub mod results;
pub mod search;
pub mod stats;

pub use entry::Entry;
pub use protocol::{Protocol, ProtocolScenario};
pub use results::{Results, ShardOutput};

use crate::error::{Error, Result};
use crate::experiment::Parallel;
use crate::registry::Registry;

/// Run shard `shard` = (i, n) of `protocol` for `entries` (made with [`entry::entries`]): its
/// runs and margin searches, and what a merge checks.
pub fn run_shard(
    protocol: &Protocol,
    registry: &Registry,
    entries: &[Entry],
    shard: (usize, usize),
    par: Parallel<'_>,
) -> Result<ShardOutput> {
    let (i, n) = shard;
    if n == 0 || i >= n {
        return Err(Error::input(format!("shard {i}/{n}: expected 0 ≤ i < n")));
    }
    let reference = reference::read(protocol)?;
    let all = plan::units(protocol, entries);
    let units = all.len();
    let mine = plan::shard(all, shard);
    let scenarios = execute::Scenarios::new(protocol, registry, entries)?;
    let runs = execute::runs(&mine, entries, &scenarios, par)?;
    let margins = execute::margins(&mine, entries, &scenarios, registry, par)?;
    Ok(ShardOutput {
        meta: results::Meta {
            protocol: protocol.file.name.clone(),
            version: protocol.file.version,
            quick: protocol.quick,
            hash: protocol.hash.clone(),
            build: crate::version::build(),
            entries: entries.iter().map(Entry::info).collect(),
            scenarios: protocol
                .scenarios
                .iter()
                .map(|s| results::ScenarioInfo {
                    key: s.key(),
                    suite: s.suite.clone(),
                    links: s.scenario.links(),
                })
                .collect(),
            seeds: protocol.seeds.clone(),
            margin_seeds: plan::margin_seeds(protocol),
            score: protocol.file.score.clone(),
            reference: protocol
                .scenarios
                .iter()
                .map(|s| {
                    reference
                        .scenarios
                        .iter()
                        .find(|r| r.key == s.key())
                        .cloned()
                        .ok_or_else(|| {
                            Error::input(format!(
                                "{}: no reference value for {}",
                                protocol.reference_path().display(),
                                s.key()
                            ))
                        })
                })
                .collect::<Result<_>>()?,
            units,
        },
        shard: [i, n],
        runs,
        margins,
    })
}

/// The whole benchmark in one process: shard 0 of 1, merged and scored.
pub fn run(
    protocol: &Protocol,
    registry: &Registry,
    entries: &[Entry],
    par: Parallel<'_>,
) -> Result<Results> {
    results::merge(vec![run_shard(protocol, registry, entries, (0, 1), par)?])
}
