//! Markdown tables: what `compare`, `robustness` and `sweep` print.

use super::Exporter;
use crate::experiment::robustness::RobustnessRow;
use crate::experiment::sweep::{SweepOutput, aggregate};
use crate::sim::Summary;
use std::fmt::Write as _;

/// Markdown tables, for the terminal and for READMEs.
pub struct Markdown;

impl Exporter for Markdown {
    fn summaries(&self, rows: &[Summary]) -> String {
        summary_table(rows)
    }

    fn robustness(&self, rows: &[RobustnessRow]) -> String {
        robustness_table(rows)
    }

    fn sweep(&self, out: &SweepOutput) -> String {
        sweep_table(out)
    }
}

/// A table cell for a run's late RMS error in mm, or `label` if the run diverged.
pub fn late_cell(s: &Summary, label: &str) -> String {
    if s.diverged {
        label.to_string()
    } else {
        format!("{:.4}", s.rms_error_late_m * 1e3)
    }
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.2}"))
        .unwrap_or_else(|| "never".into())
}

/// The comparison table: one row per controller, one column per metric.
fn summary_table(rows: &[Summary]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| controller | RMS ‖E‖ (mm) | late RMS ‖E‖ (mm) | max ‖E‖ (mm) | final-second ‖E‖ (mm) | converge (s) | RMS ‖v‖ (m/s²) | RMS ‖Φ‖ | peak τ (N·m) | diverged |"
    );
    let _ = writeln!(out, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|");
    for s in rows {
        let _ = writeln!(
            out,
            "| {} | {:.3} | {:.3} | {:.1} | {:.3} | {} | {:.3} | {:.4} | {:.1} | {} |",
            s.controller,
            s.rms_error_m * 1e3,
            s.rms_error_late_m * 1e3,
            s.max_error_m * 1e3,
            s.final_error_m * 1e3,
            opt(s.converge_time_s),
            s.rms_v,
            s.rms_phi,
            s.peak_torque_nm,
            if s.diverged { "yes" } else { "no" },
        );
    }
    out
}

/// The robustness matrix: one row per effect, one column per controller; each cell is the late
/// RMS error in mm and its ratio to computed torque alone; "DIVERGED" marks a diverged run.
fn robustness_table(rows: &[RobustnessRow]) -> String {
    let mut out = String::new();
    let _ = write!(out, "| effect |");
    let columns: Vec<_> = rows
        .first()
        .map(|r| r.runs.iter().map(|s| s.controller).collect())
        .unwrap_or_default();
    for s in &columns {
        let _ = write!(out, " {s} |");
    }
    let _ = writeln!(out);
    let _ = writeln!(out, "|---|{}", "---:|".repeat(columns.len()));
    for row in rows {
        let ct = row.run(crate::registry::ct::CT).map(|r| r.rms_error_late_m);
        let _ = write!(out, "| {} |", row.effect);
        for r in &row.runs {
            let cell = if r.diverged {
                "DIVERGED".to_string()
            } else {
                let ratio = ct.map(|c| r.rms_error_late_m / c).unwrap_or(f64::NAN);
                format!("{:.3} ({ratio:.3}×)", r.rms_error_late_m * 1e3)
            };
            let _ = write!(out, " {cell} |");
        }
        let _ = writeln!(out);
    }
    let _ = writeln!(
        out,
        "cells: late RMS ‖E‖ in mm (ratio to ct on the same effect)"
    );
    out
}

/// The aggregate table, plus, for a one-axis sweep, the late error at every axis value per controller
/// and each controller's best value.
fn sweep_table(out: &SweepOutput) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "sweep `{}`: {} cases", out.name, out.results.len());
    let _ = writeln!(
        s,
        "| controller | cases | median late RMS (mm) | p95 late RMS (mm) | median ratio to ct | diverged |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|");
    for a in aggregate(out) {
        let ratio = a
            .median_ratio_to_ct
            .map(|r| format!("{r:.4}"))
            .unwrap_or_else(|| "-".into());
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} | {:.4} | {ratio} | {} |",
            a.controller,
            a.cases,
            a.median_late_m * 1e3,
            a.p95_late_m * 1e3,
            a.diverged
        );
    }
    if out.axes.len() == 1 {
        s += &one_axis_table(out);
    }
    s
}

/// For a one-axis sweep: the late error at every axis value per controller, and each controller's best.
fn one_axis_table(out: &SweepOutput) -> String {
    let mut s = String::new();
    let controllers: Vec<_> = aggregate(out).iter().map(|a| a.controller).collect();
    let mut values: Vec<String> = Vec::new();
    for r in &out.results {
        if !values.contains(&r.case.values[0].1) {
            values.push(r.case.values[0].1.clone());
        }
    }
    let _ = writeln!(s, "\nlate RMS (mm) by `{}`:", out.axes[0]);
    let _ = write!(s, "| value |");
    for sc in &controllers {
        let _ = write!(s, " {sc} |");
    }
    let _ = writeln!(s, "\n|---:|{}", "---:|".repeat(controllers.len()));
    for v in &values {
        let _ = write!(s, "| {v} |");
        for sc in &controllers {
            let cell = out
                .results
                .iter()
                .find(|r| r.case.controller == *sc && &r.case.values[0].1 == v)
                .map(|r| late_cell(&r.summary, "div"))
                .unwrap_or_default();
            let _ = write!(s, " {cell} |");
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(
        s,
        "best value per controller (lowest late RMS, diverged runs excluded):"
    );
    for sc in &controllers {
        if let Some(best) = out
            .results
            .iter()
            .filter(|r| r.case.controller == *sc && !r.summary.diverged)
            .min_by(|a, b| {
                a.summary
                    .rms_error_late_m
                    .total_cmp(&b.summary.rms_error_late_m)
            })
        {
            let _ = writeln!(
                s,
                "  {sc}: {} ({:.4} mm)",
                best.case.values[0].1,
                best.summary.rms_error_late_m * 1e3
            );
        }
    }
    s
}

/// The margins scan as a table: one row per controller and scenario.
pub fn margins_table(m: &[crate::experiment::margins::Margin]) -> String {
    let mut s = String::new();
    let bar = m.first().map_or("ct", |r| r.baseline.name());
    let _ = writeln!(
        s,
        "| scenario | controller | own rate | working rate | best rate | best late RMS (mm) | {bar} late RMS (mm) | margin | regret |"
    );
    let _ = writeln!(s, "|---|---|---:|---|---:|---:|---:|---:|---:|");
    let num = |x: Option<f64>| x.map(crate::text::short).unwrap_or_else(|| "—".into());
    for r in m {
        let working = match (r.rate_low, r.rate_high) {
            (Some(a), Some(b)) => format!(
                "{} … {}{}{}",
                crate::text::short(a),
                crate::text::short(b),
                if r.open_above { " (grid top)" } else { "" },
                if r.intervals.len() > 1 {
                    format!(" ({} intervals)", r.intervals.len())
                } else {
                    String::new()
                }
            ),
            _ => "none".into(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {working} | {} | {} | {:.3} | {} | {} |",
            r.scenario,
            r.controller,
            crate::text::short(r.rate_own),
            num(r.rate_best),
            r.rms_error_late_best_m
                .map(|x| format!("{:.4}", x * 1e3))
                .unwrap_or_else(|| "—".into()),
            r.baseline_rms_error_late_m * 1e3,
            r.margin
                .map(|x| format!("{}×", crate::text::short(x)))
                .unwrap_or_else(|| "—".into()),
            regret_text(r),
        );
    }
    s
}

/// A margins row's regret as text: the number, ∞ when the own rate diverged, — when no rate works.
pub fn regret_text(r: &crate::experiment::margins::Margin) -> String {
    match (r.regret, r.rms_error_late_own_m) {
        (Some(x), _) => format!("{x:.2}"),
        (None, None) => "∞".into(),
        (None, Some(_)) => "—".into(),
    }
}

/// The tuned rates as a table.
pub fn tune_table(c: &[crate::experiment::tune::Choice]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| controller | rate | objective | smallest margin | on | keeps the margin |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---|---|");
    for x in c {
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} ({}) | {}× | {} | {} |",
            x.controller,
            // The best rate of the grid; when even it fails somewhere, the fragment keeps the
            // base's rate instead, and the table says so in both columns.
            if x.kept_base {
                match x.grid_best {
                    Some(g) => format!("base's {} (best of the grid: {g})", x.rate),
                    None => format!("base's {} (no rate of the grid works anywhere)", x.rate),
                }
            } else {
                x.rate.to_string()
            },
            x.objective,
            match x.by {
                crate::experiment::tune::Objective::Regret => "worst regret",
                crate::experiment::tune::Objective::Worst => "worst ratio to ct",
                crate::experiment::tune::Objective::Median => "median ratio to ct",
            },
            crate::text::short(x.min_margin),
            x.tightest,
            x.shortfall().unwrap_or("yes")
        );
    }
    s
}
