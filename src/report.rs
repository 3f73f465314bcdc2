//! Human-readable tables of run summaries.

use crate::metrics::Summary;
use std::fmt::Write;

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.2}")).unwrap_or_else(|| "never".into())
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
