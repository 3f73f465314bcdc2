//! Human-readable tables of run summaries.

use crate::metrics::Summary;
use std::fmt::Write;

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
pub fn summary_table(rows: &[Summary]) -> String {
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
            s.scheme,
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
pub fn robustness_table(rows: &[crate::experiment::RobustnessRow]) -> String {
    use crate::control::Scheme;
    let mut out = String::new();
    let _ = write!(out, "| effect |");
    for s in Scheme::ALL {
        let _ = write!(out, " {s} |");
    }
    let _ = writeln!(out);
    let _ = writeln!(out, "|---|{}", "---:|".repeat(Scheme::ALL.len()));
    for row in rows {
        let ct = row
            .runs
            .iter()
            .find(|r| r.scheme == "ct")
            .map(|r| r.rms_error_late_m);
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
