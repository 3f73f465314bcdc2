//! A heatmap: rows × columns of coloured cells with a label each, a colour bar, and a mark for
//! cells without a value. Used for the stability margins of every learning controller on every effect, and
//! their regret.

use super::FONT;
use super::draw::{Picture, draw_err, render_picture};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// A heatmap to draw.
#[derive(Clone, Debug)]
pub struct Heatmap {
    /// Image size, in px.
    pub size: (u32, u32),
    /// The title.
    pub title: String,
    /// Row labels, top to bottom.
    pub rows: Vec<String>,
    /// Column labels, left to right.
    pub cols: Vec<String>,
    /// `values[r][c]`: the value coloured, or `None` for a marked, empty cell.
    pub values: Vec<Vec<Option<f64>>>,
    /// The text in each cell.
    pub labels: Vec<Vec<String>>,
    /// The colour scale: (value, colour) stops, increasing.
    pub stops: Vec<(f64, RGBColor)>,
    /// The colour bar's caption.
    pub scale_label: String,
    /// What a marked cell means, for the legend.
    pub mark_label: String,
}

/// The colour of `v` on the piecewise-linear scale `stops` (clamped at its ends).
fn colour(stops: &[(f64, RGBColor)], v: f64) -> RGBColor {
    let (first, last) = (stops[0], stops[stops.len() - 1]);
    if !(v > first.0) {
        return first.1;
    }
    if v >= last.0 {
        return last.1;
    }
    let k = stops.windows(2).position(|w| v <= w[1].0).unwrap_or(0);
    let ((a, ca), (b, cb)) = (stops[k], stops[k + 1]);
    let t = (v - a) / (b - a);
    let mix = |x: u8, y: u8| (x as f64 + t * (y as f64 - x as f64)).round() as u8;
    RGBColor(mix(ca.0, cb.0), mix(ca.1, cb.1), mix(ca.2, cb.2))
}

/// Black or white text, whichever reads on `bg`.
fn ink_on(bg: RGBColor) -> RGBColor {
    let lum = 0.299 * bg.0 as f64 + 0.587 * bg.1 as f64 + 0.114 * bg.2 as f64;
    if lum > 140.0 { BLACK } else { WHITE }
}

/// Draw `h` on `root`.
pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    h: &Heatmap,
) -> anyhow::Result<()> {
    root.fill(&WHITE).map_err(draw_err)?;
    let (w, hgt) = (h.size.0 as i32, h.size.1 as i32);
    let (left, top, right, bottom) = (150, 70, 150, 300);
    let (nr, nc) = (h.rows.len().max(1) as i32, h.cols.len().max(1) as i32);
    let cw = (w - left - right) / nc;
    let ch = (hgt - top - bottom) / nr;
    let text = |size: u32| TextStyle::from((FONT, size).into_font()).color(&BLACK);
    root.draw(&Text::new(h.title.clone(), (left, 20), text(30)))
        .map_err(draw_err)?;
    for (r, row) in h.values.iter().enumerate() {
        let y = top + r as i32 * ch;
        root.draw(&Text::new(
            h.rows[r].clone(),
            (10, y + ch / 2 - 10),
            text(22),
        ))
        .map_err(draw_err)?;
        for (c, v) in row.iter().enumerate() {
            let x = left + c as i32 * cw;
            let bg = v
                .map(|v| colour(&h.stops, v))
                .unwrap_or(RGBColor(215, 215, 215));
            root.draw(&Rectangle::new(
                [(x, y), (x + cw - 2, y + ch - 2)],
                bg.filled(),
            ))
            .map_err(draw_err)?;
            if v.is_none() {
                let ink = RGBColor(160, 160, 160).stroke_width(2);
                for (a, b) in [
                    ((x + 8, y + 8), (x + cw - 10, y + ch - 10)),
                    ((x + 8, y + ch - 10), (x + cw - 10, y + 8)),
                ] {
                    root.draw(&PathElement::new(vec![a, b], ink))
                        .map_err(draw_err)?;
                }
            }
            let label = &h.labels[r][c];
            root.draw(&Text::new(
                label.clone(),
                (x + 6, y + ch / 2 - 9),
                TextStyle::from((FONT, 18).into_font()).color(&ink_on(bg)),
            ))
            .map_err(draw_err)?;
        }
    }
    for (c, name) in h.cols.iter().enumerate() {
        let x = left + c as i32 * cw + cw / 2 - 8;
        let style = TextStyle::from((FONT, 19).into_font().transform(FontTransform::Rotate90))
            .color(&BLACK);
        root.draw(&Text::new(name.clone(), (x, top + nr * ch + 8), style))
            .map_err(draw_err)?;
    }
    // The colour bar, right of the grid, with ticks at every stop.
    let bx = left + nc * cw + 40;
    let (b0, b1) = (top, top + nr * ch);
    let (lo, hi) = (h.stops[0].0, h.stops[h.stops.len() - 1].0);
    for yy in b0..b1 {
        let v = hi - (hi - lo) * (yy - b0) as f64 / (b1 - b0) as f64;
        root.draw(&Rectangle::new(
            [(bx, yy), (bx + 24, yy + 1)],
            colour(&h.stops, v).filled(),
        ))
        .map_err(draw_err)?;
    }
    for &(v, _) in &h.stops {
        let yy = b1 - ((v - lo) / (hi - lo) * (b1 - b0) as f64) as i32;
        root.draw(&Text::new(
            crate::text::short(10f64.powf(v)),
            (bx + 30, yy - 9),
            text(18),
        ))
        .map_err(draw_err)?;
    }
    root.draw(&Text::new(
        h.scale_label.clone(),
        (left, hgt - 60),
        text(20),
    ))
    .map_err(draw_err)?;
    root.draw(&Text::new(h.mark_label.clone(), (left, hgt - 32), text(20)))
        .map_err(draw_err)?;
    Ok(())
}

/// Write heatmaps, one under the other, as SVG or PNG, by the extension of `path`.
pub fn render(h: &[Heatmap], path: &Path) -> anyhow::Result<()> {
    render_picture(Picture::Heatmaps(h), path)
}

/// A cell: its value and its text.
type Cell = (Option<f64>, String);

/// A heatmap's cell from a controller's margins row on a scenario (`None`: no row).
type CellOf<'a> = dyn Fn(Option<&crate::experiment::margins::Margin>) -> Cell + 'a;

/// The stability margins of every learning controller (rows) on every scenario (columns): colour
/// is the log of the margin (the top of the working rate interval over the scenario's own rate),
/// a cross where no rate of the grid works; under it a second panel, the regret at the own rate.
pub fn margins_heatmap(
    margins: &[crate::experiment::margins::Margin],
    controllers: &[std::sync::Arc<crate::registry::ControllerSpec>],
) -> Vec<Heatmap> {
    let mut rows: Vec<String> = Vec::new();
    let mut cols: Vec<String> = Vec::new();
    for m in margins {
        let s = m.controller.to_string();
        if !rows.contains(&s) {
            rows.push(s);
        }
        if !cols.contains(&m.scenario) {
            cols.push(m.scenario.clone());
        }
    }
    let cell = |r: &str, c: &str| {
        margins
            .iter()
            .find(|m| m.controller.name() == r && m.scenario == c)
    };
    let grid = |f: &CellOf| {
        let cells: Vec<Vec<Cell>> = rows
            .iter()
            .map(|r| cols.iter().map(|c| f(cell(r, c))).collect())
            .collect();
        let values = cells
            .iter()
            .map(|r| r.iter().map(|c| c.0).collect())
            .collect();
        let labels = cells
            .into_iter()
            .map(|r| r.into_iter().map(|c| c.1).collect())
            .collect();
        (values, labels)
    };
    // A margin exists exactly where some rate works (`converges_anywhere`).
    let (values, labels) = grid(&|m| {
        let v = m.and_then(|m| m.margin).map(f64::log10);
        let text = match m.and_then(|m| Some((m.margin?, m.open_above))) {
            Some((x, true)) => format!("≥{}×", crate::text::short(x)),
            Some((x, false)) => format!("{}×", crate::text::short(x)),
            None => "none".into(),
        };
        (v, text)
    });
    let mark_label = mark_label(&rows, controllers);
    let margins_panel = Heatmap {
        size: (1800, 900),
        title: "Stability margins: how far each controller's rate may grow before it stops working"
            .into(),
        rows: rows.clone(),
        cols: cols.clone(),
        values,
        labels,
        stops: vec![
            (-1.0, RGBColor(178, 24, 43)),
            (0.0, RGBColor(253, 219, 199)),
            (0.3, RGBColor(209, 229, 240)),
            (1.0, RGBColor(103, 169, 207)),
            (3.0, RGBColor(33, 102, 172)),
        ],
        scale_label:
            "colour: the margin η_high / η (log scale); below 1 the scenario's own η does not work"
                .into(),
        mark_label: mark_label.clone(),
    };
    // Regret: 1 is the scenario's best rate; a diverged own run is as red as the scale goes.
    let (values, labels) = grid(&|m| match m {
        Some(m) => match (m.regret, m.rms_error_late_own_m) {
            (Some(x), _) => (Some(x.max(1e-3).log10()), format!("{x:.3}")),
            (None, None) => (Some(3.0), "DIV".into()),
            (None, Some(_)) => (None, "none".into()),
        },
        None => (None, "none".into()),
    });
    let regret_panel = Heatmap {
        size: (1800, 900),
        title: "Regret: late error at the scenario's own η over the best of the scan".into(),
        rows,
        cols,
        values,
        labels,
        stops: vec![
            (0.0, RGBColor(33, 102, 172)),
            (0.5, RGBColor(209, 229, 240)),
            (1.0, RGBColor(253, 219, 199)),
            (3.0, RGBColor(178, 24, 43)),
        ],
        scale_label:
            "colour: the regret (log scale); 1 is the best rate of the scan, DIV the own η diverged"
                .into(),
        mark_label,
    };
    vec![margins_panel, regret_panel]
}

/// The heatmap's note on the crossed cells: the ranges `armlab margins` scans, from the
/// controllers' own specs (the first range by its symbol, any other by the controller that has
/// it).
fn mark_label(
    rows: &[String],
    controllers: &[std::sync::Arc<crate::registry::ControllerSpec>],
) -> String {
    let mut ranges: Vec<(f64, f64, String)> = Vec::new();
    for c in controllers
        .iter()
        .filter(|c| rows.iter().any(|r| r == c.name()))
    {
        let Some(r) = c.rate() else { continue };
        if !ranges.iter().any(|x| x.0 == r.lo && x.1 == r.hi) {
            let who = if ranges.is_empty() {
                r.symbol.clone()
            } else {
                format!("{}'s {}", c.name(), r.symbol)
            };
            ranges.push((r.lo, r.hi, who));
        }
    }
    let spans: Vec<String> = ranges
        .iter()
        .map(|(lo, hi, who)| format!("{who} {lo:e} … {hi:e}"))
        .collect();
    format!(
        "grey with a cross: no rate of the grid ({}) both avoids divergence and ends below ct",
        spans.join("; ")
    )
}
