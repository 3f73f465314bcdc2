//! `[randomize]`: conditions drawn anew for each run (domain randomisation). Each key of the
//! table is a dotted key of the scenario (quoted, as TOML needs it), and its value a
//! distribution:
//!
//! ```toml
//! [randomize]
//! "arm.masses_kg" = { uniform = [2.2, 2.6] }       # every element drawn on its own
//! "model.mass_factors[1]" = { normal = [1.1, 0.03] } # mean, standard deviation
//! "io.q_noise_rad" = { log_uniform = [1e-5, 1e-3] }
//! "events[0].t_s" = { choice = [4.0, 6.0, 8.0] }     # one of the values, as given
//! ```
//!
//! The draws come from the scenario's `seed` at the moment a run is built
//! ([`Scenario::drawn`]), so that every path that varies the seed varies them: a sweep over
//! `seed`, a benchmark's case seeds, a Gymnasium environment's episode seeds. The drawn
//! scenario is checked as a file is, and its log's metadata lists the draws (`randomize`).
//! A key that sets the clock, the solver, gravity or the number of links cannot be drawn:
//! the arms of one rapier world share those.

use super::Scenario;
use crate::error::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::collections::BTreeMap;

/// One key's distribution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Dist {
    /// Uniform on [lo, hi].
    Uniform([f64; 2]),
    /// Normal with this mean and standard deviation.
    Normal([f64; 2]),
    /// Log-uniform on [lo, hi], 0 < lo < hi: uniform in the logarithm.
    LogUniform([f64; 2]),
    /// One of these values, each as likely (any TOML values: numbers, arrays, strings).
    Choice(Vec<toml::Value>),
}

/// The `[randomize]` table: key → distribution, drawn in key order.
pub type RandomizeFile = BTreeMap<String, Dist>;

/// Most keys a `[randomize]` table may draw.
pub const MAX_KEYS: usize = 256;

/// Most values a `choice` may list.
pub const MAX_CHOICES: usize = 10_000;

/// Keys that no draw may set: what the arms of one rapier world share (clock, solver,
/// gravity), what decides the shape of a run (the number of links, the kind of path, the
/// controller), and the scenario's identity.
const FIXED: [&str; 9] = [
    "timing",
    "arm.solver",
    "arm.gravity_mps2",
    "arm.links",
    "arm.lengths_m",
    "trajectory.kind",
    "controller.scheme",
    "limits",
    "randomize",
];

/// One draw: the key and the value it got.
pub type Draw = (String, toml::Value);

/// The seed of a scenario's draws, from its `seed`.
fn rng_of(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed ^ 0x7261_6e64_6f6d) // "random"
}

/// The path of a dotted key with indices (`events[0].t_s`, or `events.0.t_s`) as parts.
fn parts(key: &str) -> Vec<String> {
    key.replace('[', ".")
        .replace(']', "")
        .split('.')
        .filter(|p| !p.is_empty())
        .map(str::to_string)
        .collect()
}

/// The value at a path of a table, to set.
fn at_mut<'a>(t: &'a mut toml::Table, path: &[String]) -> Option<&'a mut toml::Value> {
    let (first, rest) = path.split_first()?;
    let mut v = t.get_mut(first)?;
    for p in rest {
        v = match v {
            toml::Value::Table(t) => t.get_mut(p)?,
            toml::Value::Array(a) => a.get_mut(p.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(v)
}

impl Dist {
    /// A number drawn from it (not for `choice`).
    fn number(&self, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            Dist::Uniform([lo, hi]) => rng.gen_range(*lo..=*hi),
            Dist::Normal([mean, sd]) => {
                use rand_distr::Distribution;
                match rand_distr::Normal::new(*mean, *sd) {
                    Ok(n) => n.sample(rng),
                    Err(_) => *mean,
                }
            }
            Dist::LogUniform([lo, hi]) => rng.gen_range(lo.ln()..=hi.ln()).exp(),
            Dist::Choice(_) => unreachable!("a choice draws a value"),
        }
    }

    /// What is wrong with it, if anything.
    fn check(&self) -> std::result::Result<(), String> {
        let finite = |a: &[f64; 2]| a.iter().all(|x| x.is_finite());
        match self {
            Dist::Uniform(a) if !(finite(a) && a[0] < a[1]) => Err(format!(
                "uniform = [lo, hi] with finite lo < hi, got [{}, {}]",
                a[0], a[1]
            )),
            Dist::Normal(a) if !(finite(a) && a[1] >= 0.0) => Err(format!(
                "normal = [mean, standard deviation] with a finite mean and 0 ≤ sd, got [{}, {}]",
                a[0], a[1]
            )),
            Dist::LogUniform(a) if !(finite(a) && 0.0 < a[0] && a[0] < a[1]) => Err(format!(
                "log_uniform = [lo, hi] with 0 < lo < hi, got [{}, {}]",
                a[0], a[1]
            )),
            Dist::Choice(v) if v.is_empty() || v.len() > MAX_CHOICES => Err(format!(
                "choice = [values…] with 1 to {MAX_CHOICES} values, got {}",
                v.len()
            )),
            _ => Ok(()),
        }
    }
}

/// The bad-input error about key `key` of `[randomize]`.
fn refused(file: &str, key: &str, what: impl std::fmt::Display) -> Error {
    Error::input(format!(
        "{file}: key `randomize.\"{key}\"`: expected {what}"
    ))
}

impl Scenario {
    /// Check the `[randomize]` table: each key a number or an array of numbers of this
    /// scenario that a draw may set, each distribution well formed, and the scenario valid
    /// with the draws of its own seed. `file` names it in errors.
    pub fn check_randomize(&self, file: &str) -> Result<()> {
        if self.randomize.len() > MAX_KEYS {
            return Err(Error::input(format!(
                "{file}: key `randomize`: expected at most {MAX_KEYS} keys, got {}",
                self.randomize.len()
            )));
        }
        let mut table = self.to_table();
        table.remove("randomize");
        for (key, dist) in &self.randomize {
            let path = parts(key);
            let dotted = path.join(".");
            if let Some(fixed) = FIXED
                .iter()
                .find(|f| dotted == **f || dotted.starts_with(&format!("{f}.")))
            {
                return Err(refused(
                    file,
                    key,
                    format!(
                        "a key a draw may set, not one of `{fixed}` (the arms of a world share the clock, solver and gravity; the links, the path's kind and the controller decide the run's shape)"
                    ),
                ));
            }
            let Some(value) = at_mut(&mut table, &path) else {
                return Err(refused(
                    file,
                    key,
                    "a key the scenario has (give it in the file, then draw it)",
                ));
            };
            let numeric = |v: &toml::Value| v.is_float() || v.is_integer();
            let is_numbers = numeric(value)
                || value
                    .as_array()
                    .is_some_and(|a| !a.is_empty() && a.iter().all(numeric));
            if !matches!(dist, Dist::Choice(_)) && !is_numbers {
                return Err(refused(
                    file,
                    key,
                    "a number or an array of numbers to draw from a uniform, normal or log_uniform (use choice for other values)",
                ));
            }
            dist.check().map_err(|m| refused(file, key, m))?;
        }
        self.drawn().map(|_| ())
    }

    /// The draws of this scenario's `[randomize]` for its seed, in key order (none without one).
    pub fn draws(&self) -> Vec<Draw> {
        let mut rng = rng_of(self.seed);
        let table = self.to_table();
        self.randomize
            .iter()
            .map(|(key, dist)| {
                let value = match dist {
                    Dist::Choice(values) => values[rng.gen_range(0..values.len())].clone(),
                    d => {
                        let mut t = table.clone();
                        match at_mut(&mut t, &parts(key)) {
                            Some(toml::Value::Array(a)) => toml::Value::Array(
                                a.iter()
                                    .map(|_| toml::Value::Float(d.number(&mut rng)))
                                    .collect(),
                            ),
                            _ => toml::Value::Float(d.number(&mut rng)),
                        }
                    }
                };
                (key.clone(), value)
            })
            .collect()
    }

    /// The scenario a run builds from: without `[randomize]` this one; with it, this one with
    /// the draws of its seed set, checked as a file is (a draw the scenario refuses is bad
    /// input, naming the key, the value and the seed), and without the table. The draws are
    /// kept ([`Scenario::drawn_values`]) for the log.
    pub fn drawn(&self) -> Result<Cow<'_, Scenario>> {
        if self.randomize.is_empty() {
            return Ok(Cow::Borrowed(self));
        }
        let draws = self.draws();
        let mut table = self.to_table();
        table.remove("randomize");
        for (key, value) in &draws {
            if let Some(v) = at_mut(&mut table, &parts(key)) {
                *v = match (&*v, value) {
                    // An integer key (a delay in periods) gets a whole number.
                    (toml::Value::Integer(_), toml::Value::Float(x)) => {
                        toml::Value::Integer(x.round() as i64)
                    }
                    _ => value.clone(),
                };
            }
        }
        let name = format!("{} (randomize, seed {})", self.origins.file(), self.seed);
        let shown = || {
            draws
                .iter()
                .map(|(k, v)| format!("{k} = {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut sc = super::load::from_table(table, super::Origins::new(&name)).map_err(|e| {
            Error::input(format!(
                "[randomize] drew {} for seed {}: {e}",
                shown(),
                self.seed
            ))
        })?;
        sc.validate(&name).map_err(|e| {
            Error::input(format!(
                "[randomize] drew {} for seed {}: {e}",
                crate::text::clip(&shown()),
                self.seed
            ))
        })?;
        sc.drawn = draws;
        Ok(Cow::Owned(sc))
    }

    /// The values a run's scenario was drawn with ([`Scenario::drawn`]); empty for a scenario
    /// that was not drawn.
    pub fn drawn_values(&self) -> &[Draw] {
        &self.drawn
    }

    /// The keys `[randomize]` draws.
    pub fn randomized_keys(&self) -> impl Iterator<Item = &str> {
        self.randomize.keys().map(String::as_str)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(table: &str) -> Result<Scenario> {
        let text = format!("{}\n[randomize]\n{table}\n", super::super::PAPER_TOML);
        Scenario::parse(&text, "r.toml", &[])
    }

    #[test]
    fn draws_follow_the_seed_and_stay_in_their_ranges() {
        let sc = with(
            "\"arm.masses_kg\" = { uniform = [2.0, 3.0] }\n\"io.q_noise_rad\" = { log_uniform = [1e-5, 1e-3] }\n\"model.mass_factors[1]\" = { normal = [1.1, 0.01] }\n\"arm.q0_rad\" = { choice = [[0.0, 1.2], [0.1, 1.0]] }",
        )
        .unwrap();
        let d = sc.drawn().unwrap();
        assert!(d.randomize.is_empty());
        let m = &d.arm.masses_kg;
        assert!(
            m.iter().all(|x| (2.0..=3.0).contains(x)) && m[0] != m[1],
            "{m:?}"
        );
        assert!((1e-5..=1e-3).contains(&d.io.q_noise_rad));
        assert!((d.model.mass_factors[1] - 1.1).abs() < 0.1);
        assert!(d.arm.q0_rad == [0.0, 1.2] || d.arm.q0_rad == [0.1, 1.0]);
        assert_eq!(d.drawn_values().len(), 4);
        // The same seed draws the same; another seed other values.
        assert_eq!(sc.drawn().unwrap().arm.masses_kg, *m);
        let mut other = sc.clone();
        other.seed += 1;
        assert_ne!(other.drawn().unwrap().arm.masses_kg, *m);
        // Without [randomize] the scenario is itself.
        let plain = Scenario::paper();
        assert!(matches!(plain.drawn().unwrap(), Cow::Borrowed(_)));
    }

    #[test]
    fn bad_distributions_and_keys_are_refused_by_name() {
        let msg = |t: &str| with(t).unwrap_err().to_string();
        let m = msg("\"arm.masses_kg\" = { uniform = [3.0, 2.0] }");
        assert!(
            m.contains(
                "key `randomize.\"arm.masses_kg\"`: expected uniform = [lo, hi] with finite lo < hi"
            ),
            "{m}"
        );
        assert!(msg("\"io.q_noise_rad\" = { log_uniform = [0.0, 1.0] }").contains("0 < lo < hi"));
        assert!(msg("\"io.q_noise_rad\" = { normal = [0.0, -1.0] }").contains("0 ≤ sd"));
        assert!(msg("\"io.q_noise_rad\" = { choice = [] }").contains("1 to 10000 values"));
        assert!(
            msg("\"io.q_noise_rad\" = { poisson = [1.0] }").contains("unknown variant `poisson`")
        );
        assert!(
            msg("\"timing.duration_s\" = { uniform = [1.0, 2.0] }").contains("not one of `timing`")
        );
        assert!(msg("\"arm.nope\" = { uniform = [1.0, 2.0] }").contains("a key the scenario has"));
        assert!(
            msg("\"name\" = { uniform = [1.0, 2.0] }").contains("a number or an array of numbers")
        );
        // A draw the scenario refuses: a negative mass, with the value and the seed.
        let m = msg("\"arm.masses_kg[1]\" = { uniform = [-3.0, -2.0] }");
        assert!(
            m.contains("[randomize] drew arm.masses_kg[1] = -") && m.contains("for seed"),
            "{m}"
        );
        assert!(m.contains("key `arm.masses_kg[1]`"), "{m}");
    }
}
