//! Drawing a [`Chart`] with plotters, as SVG or PNG by the file's extension.

use super::chart::{
    AXIS_FONT, CHART_TITLE, LEGEND_FONT, LEGEND_GLYPH, MARGIN, MARGIN_RIGHT, PANEL_TITLE,
    TICK_FONT, X_LABEL_AREA, Y_LABEL_AREA,
};
use super::chart::{Chart, Panel};
use super::geometry::{bbox, clip_polyline, finite, fit_equal, pad};
use super::style::{Dash, GRID, Mark, Pen};
use super::{FONT, ensure_font};
use anyhow::{Context, anyhow, bail};
use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters_backend::{BackendCoord, DrawingErrorKind};
use std::path::Path;

/// A marker or legend glyph, drawn straight on the backend at the mapped point.
pub(super) struct Glyph<C> {
    at: C,
    pen: Pen,
    /// Draw a short sample of the line (legend) rather than only the marker.
    legend: bool,
}

impl<'a, C: 'a> PointCollection<'a, C> for &'a Glyph<C> {
    type Point = &'a C;
    type IntoIter = std::iter::Once<&'a C>;
    fn point_iter(self) -> Self::IntoIter {
        std::iter::once(&self.at)
    }
}

fn draw_mark<DB: DrawingBackend>(
    b: &mut DB,
    c: BackendCoord,
    pen: &Pen,
) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
    let r = pen.size;
    let ink = ShapeStyle {
        color: pen.color.to_rgba(),
        filled: false,
        stroke_width: 2,
    };
    let fill = ShapeStyle {
        color: WHITE.to_rgba(),
        filled: true,
        stroke_width: 1,
    };
    let closed = |pts: &[(i32, i32)]| {
        let mut v: Vec<BackendCoord> = pts.iter().map(|p| (c.0 + p.0, c.1 + p.1)).collect();
        v.push(v[0]);
        v
    };
    match pen.mark {
        Mark::None => Ok(()),
        Mark::Circle => {
            b.draw_circle(c, r as u32, &fill, true)?;
            b.draw_circle(c, r as u32, &ink, false)
        }
        Mark::Disc => b.draw_circle(c, r as u32, &ink.filled(), true),
        Mark::Square => {
            let q = r * 9 / 10;
            b.draw_rect((c.0 - q, c.1 - q), (c.0 + q, c.1 + q), &fill, true)?;
            b.draw_rect((c.0 - q, c.1 - q), (c.0 + q, c.1 + q), &ink, false)
        }
        Mark::Triangle => {
            let v = closed(&[(0, -r), (r, r * 4 / 5), (-r, r * 4 / 5)]);
            b.fill_polygon(v[..3].to_vec(), &fill)?;
            b.draw_path(v, &ink)
        }
        Mark::Diamond => {
            let v = closed(&[(0, -r), (r, 0), (0, r), (-r, 0)]);
            b.fill_polygon(v[..4].to_vec(), &fill)?;
            b.draw_path(v, &ink)
        }
        Mark::Cross => {
            b.draw_line((c.0 - r, c.1 - r), (c.0 + r, c.1 + r), &ink)?;
            b.draw_line((c.0 - r, c.1 + r), (c.0 + r, c.1 - r), &ink)
        }
        Mark::Plus => {
            let thick = ShapeStyle {
                stroke_width: 3,
                ..ink
            };
            b.draw_line((c.0 - r, c.1), (c.0 + r, c.1), &thick)?;
            b.draw_line((c.0, c.1 - r), (c.0, c.1 + r), &thick)
        }
        Mark::Star => {
            let thick = ShapeStyle {
                stroke_width: 3,
                ..ink
            };
            let d = r * 7 / 10;
            b.draw_line((c.0 - r, c.1), (c.0 + r, c.1), &thick)?;
            b.draw_line((c.0, c.1 - r), (c.0, c.1 + r), &thick)?;
            b.draw_line((c.0 - d, c.1 - d), (c.0 + d, c.1 + d), &thick)?;
            b.draw_line((c.0 - d, c.1 + d), (c.0 + d, c.1 - d), &thick)
        }
    }
}

impl<C, DB: DrawingBackend> Drawable<DB> for Glyph<C> {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        mut pos: I,
        b: &mut DB,
        _: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let Some((x, y)) = pos.next() else {
            return Ok(());
        };
        if !self.legend {
            return draw_mark(b, (x, y), &self.pen);
        }
        let len = LEGEND_GLYPH - 6;
        if self.pen.line {
            let st = self.pen.style();
            let pieces: &[(i32, i32)] = match self.pen.dash {
                Dash::Solid => &[(0, 34)],
                Dash::Long => &[(0, 13), (21, 34)],
                Dash::Short => &[(0, 5), (10, 15), (20, 25), (30, 34)],
                Dash::Dot => &[(0, 2), (6, 8), (12, 14), (18, 20), (24, 26), (30, 32)],
            };
            for &(a, e) in pieces {
                b.draw_line((x + a * len / 34, y), (x + e * len / 34, y), &st)?;
            }
        }
        draw_mark(b, (x + len / 2, y), &self.pen)
    }
}

/// A line in a pen's dash pattern, drawn straight on the backend. Sharp turns (over 90°) split
/// the line, so the bitmap backend's miter joins cannot shoot spikes out of a noisy signal.
pub(super) struct Stroke {
    pts: Vec<(f64, f64)>,
    pen: Pen,
}

impl<'a> PointCollection<'a, (f64, f64)> for &'a Stroke {
    type Point = &'a (f64, f64);
    type IntoIter = &'a Vec<(f64, f64)>;
    fn point_iter(self) -> Self::IntoIter {
        &self.pts
    }
}

/// Split a pixel polyline into dashes: (on, off) lengths in px, or one piece for a solid line.
fn dashes(pts: &[(f64, f64)], pattern: Option<(f64, f64)>) -> Vec<Vec<(f64, f64)>> {
    let Some((on, off)) = pattern else {
        return vec![pts.to_vec()];
    };
    let mut out = Vec::new();
    let mut cur = vec![pts[0]];
    let (mut drawing, mut left) = (true, on);
    for w in pts.windows(2) {
        let (mut a, b) = (w[0], w[1]);
        let mut d = (b.0 - a.0).hypot(b.1 - a.1);
        while d > 0.0 {
            if d < left {
                left -= d;
                if drawing {
                    cur.push(b);
                }
                break;
            }
            let t = left / d;
            let m = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
            if drawing {
                cur.push(m);
                out.push(std::mem::take(&mut cur));
            } else {
                cur = vec![m];
            }
            drawing = !drawing;
            d -= left;
            a = m;
            left = if drawing { on } else { off };
        }
    }
    if drawing && cur.len() > 1 {
        out.push(cur);
    }
    out
}

impl<DB: DrawingBackend> Drawable<DB> for Stroke {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        pos: I,
        b: &mut DB,
        _: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let mut px: Vec<(f64, f64)> = Vec::new();
        for (x, y) in pos {
            let p = (x as f64, y as f64);
            if px.last() != Some(&p) {
                px.push(p);
            }
        }
        if px.len() < 2 {
            return Ok(());
        }
        let w = self.pen.width as f64;
        let pattern = match self.pen.dash {
            Dash::Solid => None,
            Dash::Long => Some((7.0 * w.max(2.0), 4.0 * w.max(2.0))),
            Dash::Short => Some((3.0 * w.max(2.0), 2.5 * w.max(2.0))),
            Dash::Dot => Some((1.0 * w.max(2.0), 2.5 * w.max(2.0))),
        };
        let style = self.pen.style();
        let round = self.pen.width >= 4;
        let cap = ShapeStyle {
            filled: true,
            stroke_width: 1,
            ..style
        };
        for piece in dashes(&px, pattern) {
            let mut run: Vec<BackendCoord> = Vec::new();
            let to_i = |p: (f64, f64)| (p.0.round() as i32, p.1.round() as i32);
            for (i, &p) in piece.iter().enumerate() {
                run.push(to_i(p));
                let sharp = i > 0 && i + 1 < piece.len() && {
                    let (a, c) = (piece[i - 1], piece[i + 1]);
                    (p.0 - a.0) * (c.0 - p.0) + (p.1 - a.1) * (c.1 - p.1) < 0.0
                };
                if sharp {
                    b.draw_path(std::mem::take(&mut run), &style)?;
                    if round {
                        b.draw_circle(to_i(p), self.pen.width / 2, &cap, true)?;
                    }
                    run.push(to_i(p));
                }
            }
            if run.len() > 1 {
                b.draw_path(run, &style)?;
            }
        }
        Ok(())
    }
}

pub(super) fn draw_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing failed: {e}")
}

/// The axis ranges of a panel: given, or fitted to the data.
fn panel_ranges(p: &Panel, px: (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let data = bbox(p.series.iter().map(|s| s.pts.as_slice()), p.log_y);
    let ((dx, dy), have) = match data {
        Some(b) => (b, true),
        None => (
            ((0.0, 1.0), if p.log_y { (1e-3, 1.0) } else { (0.0, 1.0) }),
            false,
        ),
    };
    let mut x = p
        .x_range
        .unwrap_or(if have && !p.equal { dx } else { pad(dx, 0.06) });
    let mut y = p.y_range.unwrap_or_else(|| {
        if p.log_y {
            let lo = dy.0.max(dy.1 * 1e-9);
            (
                10f64.powf(lo.log10().floor()),
                10f64.powf(dy.1.log10().ceil()),
            )
        } else {
            pad(dy, 0.06)
        }
    });
    if p.log_y && y.0 >= y.1 {
        y = (y.0 / 10.0, y.1 * 10.0);
    }
    if x.0 >= x.1 {
        x = pad(x, 0.1);
    }
    if p.equal && p.x_range.is_none() && p.y_range.is_none() {
        return fit_equal(x, y, px);
    }
    (x, y)
}

fn draw_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &Chart,
) -> anyhow::Result<()> {
    root.fill(&WHITE).map_err(draw_err)?;
    let area = match &chart.title {
        Some(t) => root
            .margin(8, 0, 0, 0)
            .titled(t, (FONT, CHART_TITLE))
            .map_err(draw_err)?,
        None => root.clone(),
    };
    let cells = area.split_evenly((chart.rows(), chart.cols.max(1)));
    for (cell, p) in cells.iter().zip(&chart.panels) {
        let px = chart.plot_px(!p.title.is_empty());
        draw_panel(cell, p, px)?;
    }
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel,
    px: (f64, f64),
) -> anyhow::Result<()> {
    let (x, y) = panel_ranges(p, px);
    let mut cb = ChartBuilder::on(area);
    cb.margin(MARGIN)
        .margin_right(MARGIN_RIGHT)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA);
    if !p.title.is_empty() {
        cb.caption(&p.title, (FONT, PANEL_TITLE));
    }
    if p.log_y {
        let mut ch = cb
            .build_cartesian_2d(x.0..x.1, (y.0..y.1).log_scale())
            .map_err(draw_err)?;
        fill_panel(&mut ch, p, x, y)
    } else {
        let mut ch = cb
            .build_cartesian_2d(x.0..x.1, y.0..y.1)
            .map_err(draw_err)?;
        fill_panel(&mut ch, p, x, y)
    }
}

/// The decimals a linear axis needs: the fewest that write every tick plotters will place
/// exactly.
fn decimals(r: (f64, f64)) -> usize {
    let ticks = RangedCoordf64::from(r.0..r.1).key_points(8usize);
    (0..=8usize)
        .find(|&d| {
            let k = 10f64.powi(d as i32);
            ticks
                .iter()
                .all(|v| ((v * k).round() / k - v).abs() <= 1e-9 * (r.1 - r.0).abs().max(1e-300))
        })
        .unwrap_or(8)
}

/// A linear tick label with `d` decimals, and no "-0".
fn tick(v: f64, d: usize) -> String {
    let v = if v.abs() < 0.5 * 10f64.powi(-(d as i32)) {
        0.0
    } else {
        v
    };
    format!("{v:.d$}")
}

/// A log-axis tick label: 0.001 … 1000 written out, other powers as 1e-5.
fn log_tick(v: &f64) -> String {
    let e = v.log10().round();
    if (v.log10() - e).abs() < 1e-6 && (-3.0..=3.0).contains(&e) {
        format!("{}", 10f64.powf(e))
    } else {
        format!("{v:.0e}")
    }
}

/// Axes, labels and grid of a panel.
fn draw_mesh<'a, DB: DrawingBackend + 'a, Y>(
    ch: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
    p: &Panel,
    xr: (f64, f64),
    yr: (f64, f64),
) -> anyhow::Result<()>
where
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let (dx, dy) = (decimals(xr), decimals(yr));
    let x_fmt = move |v: &f64| tick(*v, dx);
    let y_fmt = move |v: &f64| tick(*v, dy);
    let mut mesh = ch.configure_mesh();
    mesh.x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .label_style((FONT, TICK_FONT))
        .axis_desc_style((FONT, AXIS_FONT))
        .bold_line_style(GRID)
        .light_line_style(TRANSPARENT)
        .x_labels(8)
        .y_labels(8);
    mesh.x_label_formatter(&x_fmt);
    if p.log_y {
        mesh.y_label_formatter(&log_tick);
    } else {
        mesh.y_label_formatter(&y_fmt);
    }
    mesh.draw().map_err(draw_err)
}

/// Where a series' markers go: at every point of a markers-only series, else spread along the
/// clipped line.
fn marker_points(
    s: &super::chart::Series,
    runs: &[Vec<(f64, f64)>],
    inside: impl Fn(&(f64, f64)) -> bool,
) -> Vec<(f64, f64)> {
    if !s.pen.line {
        s.pts.iter().copied().filter(inside).collect()
    } else if s.n_marks > 0 && s.pen.mark != Mark::None {
        let pts: Vec<(f64, f64)> = runs.iter().flatten().copied().collect();
        let n = pts.len();
        (0..s.n_marks)
            .map(|k| ((k as f64 + s.phase) / s.n_marks as f64 * n as f64) as usize)
            .filter(|&i| i < n)
            .map(|i| pts[i])
            .collect()
    } else {
        Vec::new()
    }
}

/// One series: its line, its markers and its legend entry; true if it added a legend entry.
fn draw_series<'a, DB: DrawingBackend + 'a, Y>(
    ch: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
    s: &super::chart::Series,
    p: &Panel,
    xr: (f64, f64),
    yr: (f64, f64),
) -> anyhow::Result<bool>
where
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let mut labelled = s.label.is_none();
    let mut any_label = false;
    let mut label = |anno: &mut plotters::chart::SeriesAnno<'_, DB>| {
        if !labelled && let Some(l) = &s.label {
            let pen = s.pen;
            anno.label(l.as_str()).legend(move |c| Glyph {
                at: c,
                pen,
                legend: true,
            });
            labelled = true;
            any_label = true;
        }
    };
    let runs = clip_polyline(&s.pts, xr, yr, p.log_y);
    if s.pen.line {
        for run in &runs {
            let anno = ch
                .draw_series(std::iter::once(Stroke {
                    pts: run.clone(),
                    pen: s.pen,
                }))
                .map_err(draw_err)?;
            label(anno);
        }
    }
    let inside = |q: &(f64, f64)| {
        finite(q)
            && q.0 >= xr.0
            && q.0 <= xr.1
            && q.1 >= yr.0
            && q.1 <= yr.1
            && (!p.log_y || q.1 > 0.0)
    };
    let marks = marker_points(s, &runs, inside);
    if !marks.is_empty() {
        let pen = s.pen;
        let anno = ch
            .draw_series(marks.into_iter().map(move |at| Glyph {
                at,
                pen,
                legend: false,
            }))
            .map_err(draw_err)?;
        label(anno);
    }
    if !labelled && let Some(l) = &s.label {
        // Nothing of the series is in view: still list it, so the legend is complete.
        let pen = s.pen;
        ch.draw_series(std::iter::empty::<Glyph<(f64, f64)>>())
            .map_err(draw_err)?
            .label(format!("{l} (out of view)"))
            .legend(move |c| Glyph {
                at: c,
                pen,
                legend: true,
            });
        any_label = true;
    }
    Ok(any_label)
}

/// A panel's contents: mesh, series, notes and legend.
fn fill_panel<'a, DB: DrawingBackend + 'a, Y>(
    ch: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
    p: &Panel,
    xr: (f64, f64),
    yr: (f64, f64),
) -> anyhow::Result<()>
where
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    draw_mesh(ch, p, xr, yr)?;
    let mut any_label = false;
    for s in &p.series {
        any_label |= draw_series(ch, s, p, xr, yr)?;
    }
    for n in &p.notes {
        if inside_box(n.at, xr, yr) {
            ch.draw_series(std::iter::once(Text::new(
                n.text.clone(),
                n.at,
                (FONT, LEGEND_FONT),
            )))
            .map_err(draw_err)?;
        }
    }
    if any_label {
        ch.configure_series_labels()
            .position(p.legend.clone())
            .legend_area_size(LEGEND_GLYPH + 4)
            .margin(10)
            .label_font((FONT, LEGEND_FONT))
            .background_style(WHITE.mix(0.88))
            .border_style(RGBColor(120, 120, 120))
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
}

fn inside_box(p: (f64, f64), x: (f64, f64), y: (f64, f64)) -> bool {
    p.0 >= x.0 && p.0 <= x.1 && p.1 >= y.0 && p.1 <= y.1
}

/// Draw a chart as SVG or PNG, by the extension of `path`.
pub(super) fn render(chart: &Chart, path: &Path) -> anyhow::Result<()> {
    render_picture(Picture::Chart(chart), path)
}

/// Something to draw: a chart of panels, or a heatmap.
#[derive(Clone, Copy)]
pub(super) enum Picture<'a> {
    /// Panels of series.
    Chart(&'a Chart),
    /// A grid of coloured cells.
    Heatmap(&'a super::heatmap::Heatmap),
}

impl Picture<'_> {
    fn size(&self) -> (u32, u32) {
        match self {
            Picture::Chart(c) => c.size,
            Picture::Heatmap(h) => h.size,
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        match self {
            Picture::Chart(c) => draw_chart(root, c),
            Picture::Heatmap(h) => super::heatmap::draw(root, h),
        }
    }
}

/// Draw a picture as SVG or PNG, by the extension of `path`, atomically.
pub(super) fn render_picture(pic: Picture<'_>, path: &Path) -> anyhow::Result<()> {
    ensure_font()?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let Some(ext @ ("svg" | "png")) = ext.as_deref() else {
        bail!(
            "{}: give the output an .svg or .png extension",
            path.display()
        );
    };
    // Drawn beside its final name (keeping the extension, which picks the encoder), then renamed:
    // a failure leaves no half-written image, and never the old one destroyed.
    let stem = path.file_stem().unwrap_or_default().to_string_lossy();
    let tmp = path.with_file_name(format!(".{stem}.partial-{}.{ext}", std::process::id()));
    let drawn = (|| -> anyhow::Result<()> {
        if ext == "svg" {
            let root = SVGBackend::new(&tmp, pic.size()).into_drawing_area();
            pic.draw(&root)?;
            root.present().map_err(draw_err)?;
        } else {
            let root = BitMapBackend::new(&tmp, pic.size()).into_drawing_area();
            pic.draw(&root)?;
            root.present().map_err(draw_err)?;
        }
        std::fs::rename(&tmp, path)?;
        Ok(())
    })();
    if drawn.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    drawn.with_context(|| format!("writing {}", path.display()))
}
