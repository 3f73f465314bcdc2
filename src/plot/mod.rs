//! Figures: the paper's Figs. 3–6, three more, and the plot of any log.
//!
//! Every figure is described once, as data ([`chart`]: panels of series), and drawn twice from
//! that description ([`draw`]), as SVG and as PNG, so the two files always show the same thing.
//! Text is set in DejaVu Sans, embedded in the binary (the `dejavu` crate) and registered with
//! plotters' `ab_glyph` font table: PNGs render on a machine with no system fonts, no fontconfig
//! and no C libraries.
//!
//! Lines stay apart in greyscale: each controller has its own dash pattern and marker shape as
//! well as its own colour (from the Okabe–Ito palette; [`style`]), and desired paths are thick
//! and light under thin, dark actual paths.
//!
//! - [`figures`]: one function per figure, captions from the scenario, verdicts from the claims;
//! - [`log_plot`]: one MCAP log (desired and actual path, ‖E‖ against time) from the file alone;
//! - [`structure`]: the arm view of a structural arm's log (bending links, rotors, pendulum,
//!   wall and contact forces);
//! - [`geometry`]: bounding boxes, equal scales, clipping and thinning.

pub mod chart;
pub mod draw;
pub mod extra;
pub mod figures;
pub mod front;
pub mod geometry;
pub mod heatmap;
pub mod log_plot;
pub mod marks;
pub mod structure;
pub mod style;

pub use figures::{PATH_WINDOW_S, Runs};
pub use log_plot::plot_log;

use anyhow::{Context, anyhow};
use plotters::prelude::FontStyle;
use std::path::{Path, PathBuf};

/// The font family every figure uses; DejaVu Sans is registered under this name.
pub const FONT: &str = "sans-serif";

/// One figure written to disk.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Short name, also the file stem (`fig5a_tau`).
    pub name: String,
    /// The SVG file.
    pub svg: PathBuf,
    /// The PNG file.
    pub png: PathBuf,
    /// What the figure shows.
    pub caption: String,
    /// Whether it agrees with the paper, decided by the claims module from the runs.
    pub verdict: String,
}

/// Register DejaVu Sans with plotters, once per process.
pub fn ensure_font() -> anyhow::Result<()> {
    static DONE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    DONE.get_or_init(|| {
        let faces = [
            (FontStyle::Normal, dejavu::sans::regular()),
            (FontStyle::Bold, dejavu::sans::bold()),
            (FontStyle::Italic, dejavu::sans::oblique()),
            (FontStyle::Oblique, dejavu::sans::oblique()),
        ];
        // Register the generic names too, so a default font anywhere in plotters resolves.
        for family in [FONT, "serif", "monospace"] {
            for (style, bytes) in faces {
                plotters::style::register_font(family, style, bytes)
                    .map_err(|_| "the embedded DejaVu Sans font did not parse".to_string())?;
            }
        }
        Ok(())
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

/// Draw every figure whose runs are there into `out_dir` (SVG and PNG each), with captions and
/// verdicts; figures whose runs are missing are left out.
pub fn paper_figures<const N: usize>(
    runs: &Runs<'_, N>,
    out_dir: &Path,
) -> anyhow::Result<Vec<Figure>> {
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let mut out = Vec::new();
    for d in figures::all(runs) {
        let svg = out_dir.join(format!("{}.svg", d.name));
        let png = out_dir.join(format!("{}.png", d.name));
        draw::render(&d.chart, &svg)?;
        draw::render(&d.chart, &png)?;
        out.push(Figure {
            name: d.name,
            svg,
            png,
            caption: d.caption,
            verdict: d.verdict,
        });
    }
    Ok(out)
}
