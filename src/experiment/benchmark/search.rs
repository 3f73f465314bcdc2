//! The search for the edge where an entry stops working as one magnitude grows ("when to
//! fail"): the scenario as it is first, then up by a constant factor until a probe fails or
//! the top is passed, then geometric bisection of the bracket. When the scenario as it is
//! already fails, the step search goes down instead, to find how far below 1 the working step
//! ends.

use super::protocol::SearchFile;
use serde::{Deserialize, Serialize};

/// One probe of a search.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Probe {
    /// The magnitude.
    pub m: f64,
    /// True when the run did not diverge and ended below ct's late error at the same magnitude.
    pub works: bool,
    /// The entry's late RMS error, in m (`null`: it diverged).
    pub late_m: Option<f64>,
    /// ct's late RMS error at the same magnitude, in m (`null`: ct diverged).
    pub ct_late_m: Option<f64>,
}

/// Where a search stands.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// Probing the scenario as it is.
    Base,
    /// Going up from a working magnitude.
    Up { works: f64 },
    /// Going down from a failing magnitude (the step search).
    Down { fails: f64 },
    /// Bisecting between a working and a failing magnitude.
    Bisect { works: f64, fails: f64 },
    /// Over.
    Done,
}

/// An edge search on one magnitude.
#[derive(Clone, Debug)]
pub struct Search {
    base: f64,
    cfg: SearchFile,
    /// The magnitude's quantum (one physics step for the delays, 0 for none): probes are
    /// whole multiples of it and bisection stops at one quantum.
    quantum: f64,
    phase: Phase,
    /// Every probe made, in order.
    pub probes: Vec<Probe>,
}

/// What a search found.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Edge {
    /// The largest working magnitude found (`null`: none, not even the scenario as it is).
    pub works: Option<f64>,
    /// The smallest failing magnitude above it (`null`: none up to the top).
    pub fails: Option<f64>,
    /// True when the top of the search still works: the edge is above it.
    pub open: bool,
    /// True when the scenario as it is already fails.
    pub fails_as_is: bool,
}

impl Search {
    /// A search from `base`, the magnitude of the scenario as it is.
    pub fn new(base: f64, cfg: SearchFile, quantum: f64) -> Self {
        Self {
            base,
            cfg,
            quantum,
            phase: Phase::Base,
            probes: Vec::new(),
        }
    }

    fn quantise(&self, m: f64) -> f64 {
        if self.quantum > 0.0 {
            (m / self.quantum).round().max(1.0) * self.quantum
        } else {
            m
        }
    }

    /// The magnitude to probe next (`None`: the search is over). The first is the base: probe
    /// the scenario as it is there.
    pub fn next(&self) -> Option<f64> {
        match self.phase {
            Phase::Base => Some(self.base),
            Phase::Up { works } => Some(if works == self.base && self.cfg.start > works {
                self.quantise(self.cfg.start.max(works))
            } else {
                self.quantise((works * self.cfg.grow).min(self.cfg.hi))
            }),
            Phase::Down { fails } => Some(self.quantise(fails / self.cfg.grow)),
            Phase::Bisect { works, fails } => Some(if self.quantum > 0.0 {
                self.quantise(0.5 * (works + fails))
            } else {
                (works * fails).sqrt()
            }),
            Phase::Done => None,
        }
    }

    /// Record the outcome of the probe [`Search::next`] gave.
    pub fn record(&mut self, p: Probe) {
        self.probes.push(p);
        let m = p.m;
        self.phase = match self.phase {
            Phase::Base if p.works => self.up_from(m),
            Phase::Base if self.cfg.lo > 0.0 => self.down_from(m),
            Phase::Base => Phase::Done,
            Phase::Up { .. } if p.works => self.up_from(m),
            Phase::Up { works } => self.bisect(works, m),
            Phase::Down { .. } if p.works => {
                let fails = self.probes[..self.probes.len() - 1]
                    .iter()
                    .filter(|q| !q.works && q.m > m)
                    .map(|q| q.m)
                    .fold(f64::INFINITY, f64::min);
                self.bisect(m, fails)
            }
            Phase::Down { .. } => self.down_from(m),
            Phase::Bisect { fails, .. } if p.works => self.bisect(m, fails),
            Phase::Bisect { works, .. } => self.bisect(works, m),
            Phase::Done => Phase::Done,
        };
    }

    fn up_from(&self, works: f64) -> Phase {
        if works >= self.cfg.hi {
            Phase::Done
        } else {
            Phase::Up { works }
        }
    }

    fn down_from(&self, fails: f64) -> Phase {
        if fails / self.cfg.grow < self.cfg.lo {
            Phase::Done
        } else {
            Phase::Down { fails }
        }
    }

    fn bisect(&self, works: f64, fails: f64) -> Phase {
        // A bracket from 0 has no geometric middle: the first magnitude above the scenario's own
        // (`start`) is then the search's resolution.
        let narrow = if self.quantum > 0.0 {
            fails - works <= self.quantum * (1.0 + 1e-9)
        } else {
            works <= 0.0 || fails / works <= self.cfg.tolerance
        };
        if narrow {
            Phase::Done
        } else {
            Phase::Bisect { works, fails }
        }
    }

    /// True when no probe is due.
    pub fn done(&self) -> bool {
        self.phase == Phase::Done
    }

    /// What it found.
    pub fn edge(&self) -> Edge {
        let works = self
            .probes
            .iter()
            .filter(|p| p.works)
            .map(|p| p.m)
            .fold(None, |a: Option<f64>, m| Some(a.map_or(m, |a| a.max(m))));
        let fails = self
            .probes
            .iter()
            .filter(|p| !p.works && works.is_none_or(|w| p.m > w))
            .map(|p| p.m)
            .fold(None, |a: Option<f64>, m| Some(a.map_or(m, |a| a.min(m))));
        Edge {
            works,
            fails,
            open: works.is_some_and(|w| w >= self.cfg.hi),
            fails_as_is: self.probes.first().is_some_and(|p| !p.works),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(lo: f64) -> SearchFile {
        SearchFile {
            start: 0.1,
            hi: 100.0,
            grow: 2.0,
            tolerance: 1.1,
            lo,
        }
    }

    /// Run a search against a known edge: magnitudes up to `edge` work.
    fn run(mut s: Search, edge: f64) -> (Edge, usize) {
        while let Some(m) = s.next() {
            s.record(Probe {
                m,
                works: m <= edge,
                late_m: None,
                ct_late_m: None,
            });
            assert!(s.probes.len() < 100, "the search does not end");
        }
        (s.edge(), s.probes.len())
    }

    #[test]
    fn the_search_brackets_a_known_edge_within_its_tolerance() {
        for edge in [0.37, 3.0, 41.0] {
            let (e, n) = run(Search::new(0.0, cfg(0.0), 0.0), edge);
            let (w, f) = (e.works.unwrap(), e.fails.unwrap());
            assert!(w <= edge && edge < f && f / w <= 1.1, "{edge}: {w} {f}");
            assert!(!e.open && !e.fails_as_is && n < 25, "{edge}: {e:?} in {n}");
        }
        // Past the top: open, and the top is the largest working magnitude.
        let (e, _) = run(Search::new(0.0, cfg(0.0), 0.0), 1e9);
        assert!(e.open && e.works == Some(100.0) && e.fails.is_none());
        // Failing as it is, without a downward search: nothing works.
        let (e, n) = run(Search::new(1.0, cfg(0.0), 0.0), 0.5);
        assert!(e.fails_as_is && e.works.is_none() && n == 1);
    }

    #[test]
    fn a_failing_step_searches_down_and_a_delay_search_stops_at_one_step() {
        let (e, _) = run(Search::new(1.0, cfg(0.01), 0.0), 0.07);
        let (w, f) = (e.works.unwrap(), e.fails.unwrap());
        assert!(
            e.fails_as_is && w <= 0.07 && 0.07 < f && f / w <= 1.1,
            "{e:?}"
        );
        let dt = 0.001;
        let s = Search::new(
            0.0,
            SearchFile {
                start: dt,
                hi: 0.2,
                grow: 2.0,
                tolerance: 1.1,
                lo: 0.0,
            },
            dt,
        );
        let (e, _) = run(s, 0.0237);
        let (w, f) = (e.works.unwrap(), e.fails.unwrap());
        assert!(
            (w - 0.023).abs() < 1e-12 && (f - 0.024).abs() < 1e-12,
            "{e:?}"
        );
    }
}
