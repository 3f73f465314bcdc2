//! A benchmark's leaderboard as Markdown: the ranking with its intervals, the margins, and what
//! the run was (protocol, hash, build, seeds).

use crate::experiment::benchmark::results::{BoardRow, MarginSummary, Results, Worst};
use crate::experiment::benchmark::stats::Estimate;

/// The name of an aggregate in prose.
pub fn aggregate_name(a: crate::experiment::benchmark::protocol::Aggregate) -> &'static str {
    use crate::experiment::benchmark::protocol::Aggregate;
    match a {
        Aggregate::Mean => "mean",
        Aggregate::Iqm => "interquartile mean",
        Aggregate::Median => "median",
    }
}

/// `v [lo, hi]` to 3 decimals.
pub fn estimate(e: &Estimate) -> String {
    format!("{:.3} [{:.3}, {:.3}]", e.value, e.lo, e.hi)
}

/// A worst value and where, `∞` for a diverged run.
pub fn worst(w: &Worst, digits: usize) -> String {
    match w.value {
        Some(v) => format!("{v:.digits$} ({})", w.at),
        None => format!("∞ ({})", w.at),
    }
}

/// A number to 3 significant figures.
pub fn sig3(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let d = (2 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.d$}")
}

/// A margin: its median over scenarios (× for a factor, ms for a delay), its smallest where the
/// entry works as it is, and how many searches failed as they are or ran past the top.
pub fn margin(m: &Option<MarginSummary>, delay: bool) -> String {
    let Some(m) = m else {
        return "—".into();
    };
    let show = |v: f64| {
        if delay {
            format!("{} ms", sig3(1e3 * v))
        } else {
            format!("{}×", sig3(v))
        }
    };
    let mut out = m.median.map(show).unwrap_or_else(|| "—".into());
    if let Some(w) = &m.min {
        out += &format!("; min {} ({})", show(w.value.unwrap_or(0.0)), w.at);
    }
    if m.fails_as_is > 0 {
        out += &format!("; fails as is on {}/{}", m.fails_as_is, m.searches);
    }
    if m.open > 0 {
        out += &format!("; past the top on {}/{}", m.open, m.searches);
    }
    out
}

/// One row of the main table.
fn row(r: &BoardRow) -> String {
    let insensitive = match r.rate_insensitive {
        Some([k, n]) => format!("{k}/{n}"),
        None => "—".into(),
    };
    format!(
        "| {} | {} | {} | {} | {} | {} | {}/{} | {} | {} | {} | {} | {} |",
        r.rank,
        r.entry,
        estimate(&r.primary),
        estimate(&r.aggregates.iqm),
        estimate(&r.aggregates.median),
        estimate(&r.p_improvement_over_ct),
        r.converged[0],
        r.converged[1],
        worst(&r.worst_regret, 1),
        worst(&r.worst_ratio_to_ct, 3),
        margin(&r.step_margin, false),
        insensitive,
        margin(&r.delay_margin, true),
    )
}

/// The leaderboard's main table alone (for the README).
pub fn table(res: &Results) -> String {
    let mut s = String::from(
        "| rank | entry | score (mean) [95% CI] | IQM [95% CI] | median [95% CI] | P(> ct) [95% CI] | converged | worst regret (at) | worst ratio to ct (at) | step margin (× on the effective step) | η-insensitive | delay margin |\n\
         |---:|---|---|---|---|---|---:|---|---|---|---:|---|\n",
    );
    for r in &res.board {
        s += &row(r);
        s.push('\n');
    }
    s
}

/// The whole leaderboard page in Markdown.
pub fn markdown(res: &Results) -> String {
    let m = &res.meta;
    let mut s = format!(
        "# {} leaderboard{}\n\n",
        m.protocol,
        if m.quick { " (quick subset)" } else { "" }
    );
    s += &format!(
        "Protocol {} v{}, hash `{}`; {}. {} scenarios × {} seeds ({:?}); margins on seeds {:?}. \
         Score: s = max(0, 1 − log10(R)/{}) per run, R the floor-regret against the fixed \
         reference set (ε = max({:e} m, {} · e_ct)); ranked by the {} of s, with stratified-bootstrap \
         {}% intervals ({} resamples).\n\n",
        m.protocol,
        m.version,
        m.hash,
        m.build,
        m.scenarios.len(),
        m.seeds.len(),
        m.seeds,
        m.margin_seeds,
        m.score.span_decades,
        m.score.floor_m,
        m.score.floor_ct_fraction,
        aggregate_name(m.score.primary),
        (100.0 * m.score.confidence).round(),
        m.score.bootstrap_samples,
    );
    s += &table(res);
    // Per-suite means.
    let suites: Vec<String> = res
        .board
        .first()
        .map(|r| r.suites.keys().cloned().collect())
        .unwrap_or_default();
    s += "\n## Mean score by suite\n\n| entry |";
    for k in &suites {
        s += &format!(" {k} |");
    }
    s += "\n|---|";
    s += &"---:|".repeat(suites.len());
    s.push('\n');
    for r in &res.board {
        s += &format!("| {} |", r.entry);
        for k in &suites {
            s += &format!(" {:.3} |", r.suites[k]);
        }
        s.push('\n');
    }
    // Effect margins.
    let families: Vec<String> = res
        .board
        .iter()
        .flat_map(|r| r.effects.keys().cloned())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    if !families.is_empty() {
        s += "\n## Effect margins (\"when to fail\": the largest magnitude that still converges and beats ct)\n\n| entry |";
        let mut cols = Vec::new();
        for f in &families {
            let bases: std::collections::BTreeSet<String> = res
                .board
                .iter()
                .filter_map(|r| r.effects.get(f))
                .flat_map(|b| b.keys().cloned())
                .collect();
            for b in bases {
                s += &format!(" {f} on {} |", b.trim_start_matches("base/"));
                cols.push((f.clone(), b));
            }
        }
        s += "\n|---|";
        s += &"---:|".repeat(cols.len());
        s.push('\n');
        for r in &res.board {
            s += &format!("| {} |", r.entry);
            for (f, b) in &cols {
                let m = r.effects.get(f).and_then(|m| m.get(b)).copied();
                s += &match m {
                    Some(m) => match m.value {
                        Some(v) if m.open => format!(" ≥ {} |", sig3(v)),
                        Some(v) => format!(" {} |", sig3(v)),
                        None => " fails as is |".into(),
                    },
                    None => " — |".into(),
                };
            }
            s.push('\n');
        }
    }
    s += "\nEntries:\n\n";
    for e in &m.entries {
        s += &format!("- `{}`: {} ({})", e.name, e.description, e.source);
        if !e.overrides.is_empty() {
            s += &format!("; settings {}", e.overrides.join(", "));
        }
        s.push('\n');
    }
    s
}
