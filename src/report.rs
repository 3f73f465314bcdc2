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

/// A log-spaced grid from `min` to `max` with `per_decade` points per decade (both ends included
/// when they fall on the grid).
pub fn log_grid(min: f64, max: f64, per_decade: u32) -> Vec<f64> {
    let n = ((max / min).log10() * per_decade as f64).round() as i32;
    (0..=n)
        .map(|k| {
            let v = min * 10f64.powf(k as f64 / per_decade as f64);
            // Round to 3 significant figures so grid values print and parse cleanly.
            format!("{v:.2e}").parse::<f64>().expect("a formatted float parses")
        })
        .collect()
}

/// The η sweep as a table: one row per η, one column per scheme, cells in late RMS mm.
pub fn eta_table(points: &[crate::experiment::EtaPoint], grid: &[f64]) -> String {
    use crate::control::Scheme;
    let mut out = String::new();
    let _ = writeln!(out, "late RMS ‖E‖ (mm) by learning rate η; \"div\" = diverged");
    let _ = writeln!(out, "| η | tau | force | u | xd |");
    let _ = writeln!(out, "|---:|---:|---:|---:|---:|");
    for &eta in grid {
        let _ = write!(out, "| {eta} |");
        for s in Scheme::NN {
            let cell = points
                .iter()
                .find(|p| p.scheme == s && p.eta == eta)
                .map(|p| {
                    if p.summary.diverged {
                        "div".to_string()
                    } else {
                        format!("{:.4}", p.summary.rms_error_late_m * 1e3)
                    }
                })
                .unwrap_or_default();
            let _ = write!(out, " {cell} |");
        }
        let _ = writeln!(out);
    }
    let _ = writeln!(out, "best η per scheme:");
    for (s, eta, err) in crate::experiment::best_eta(points) {
        let _ = writeln!(out, "  {s}: η = {eta} ({:.4} mm)", err * 1e3);
    }
    out
}
