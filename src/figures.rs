//! Figures: the paper's Figs. 3–6, three more, and a one-call reproduction with a report.
//!
//! Every figure is described once, as data (panels of series), and drawn twice from that
//! description, as SVG and as PNG, so the two files always show the same thing. Text is set in
//! DejaVu Sans, embedded in the binary (the `dejavu` crate) and registered with plotters'
//! `ab_glyph` font table: PNGs render on a machine with no system fonts, no fontconfig and no C
//! libraries.
//!
//! Lines stay apart in greyscale: each controller has its own dash pattern and marker shape as
//! well as its own colour (from the Okabe–Ito palette), and desired paths are thick and light
//! under thin, dark actual paths.
//!
//! - [`paper_figures`] draws every figure from recorded runs, each with a caption and a verdict
//!   against the paper computed from the numbers;
//! - [`plot_log`] draws one MCAP log (desired and actual path, ‖E‖ against time) from the file
//!   alone;
//! - [`reproduce`] runs every controller on a scenario and writes `summary.json`, the figures and
//!   `report.md`; [`reproduce_with`] does the same with extra sinks per run (MCAP logs, say).

use crate::control::Scheme;
use crate::experiment::run_scenario;
use crate::metrics::{CONVERGE_THRESHOLD_M, Summary};
use crate::scenario::{LINKS, Scenario};
use crate::sim::{Record, Recorder, Sink};
use anyhow::{Context, anyhow, bail};
use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters_backend::{BackendCoord, DrawingErrorKind};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The font family every figure uses; DejaVu Sans is registered under this name.
pub const FONT: &str = "sans-serif";

/// Length of the start of the run shown in Figs. 4 and 5, in s (the paper shows "only the first
/// parts of the trajectories").
pub const PATH_WINDOW_S: f64 = 3.0;

/// A learning scheme has "learned" once ‖E‖ stays below this fraction of ct's late RMS error.
pub const LEARNED_FRACTION: f64 = 0.1;

/// Schemes 3 and 4 count as "almost identical" when their late RMS errors differ by less than
/// this fraction of the larger one.
pub const SAME_FRACTION: f64 = 0.25;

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
    /// Whether it agrees with the paper, decided from the numbers of the runs.
    pub verdict: String,
}

/// Extra sinks for one controller's run, made fresh for each run (e.g. an MCAP log per scheme).
pub type SinkFactory<'a> =
    dyn Fn(Scheme) -> anyhow::Result<Vec<Box<dyn Sink<LINKS> + Send>>> + Sync + 'a;

/// A [`SinkFactory`] that adds nothing.
pub fn no_extra_sinks(_: Scheme) -> anyhow::Result<Vec<Box<dyn Sink<LINKS> + Send>>> {
    Ok(Vec::new())
}

// ---------------------------------------------------------------------------------------------
// Fonts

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

// ---------------------------------------------------------------------------------------------
// Styles

#[derive(Clone, Copy, Debug, PartialEq)]
enum Dash {
    Solid,
    Long,
    Short,
    Dot,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Mark {
    None,
    Circle,
    Triangle,
    Square,
    Diamond,
    Cross,
    Plus,
    Star,
    Disc,
}

#[derive(Clone, Copy, Debug)]
struct Pen {
    color: RGBColor,
    width: u32,
    dash: Dash,
    mark: Mark,
    /// Marker radius, in px.
    size: i32,
    /// False for a series drawn as markers only.
    line: bool,
}

impl Pen {
    const fn line(color: RGBColor, width: u32, dash: Dash) -> Self {
        Self {
            color,
            width,
            dash,
            mark: Mark::None,
            size: 6,
            line: true,
        }
    }

    const fn marks(color: RGBColor, mark: Mark, size: i32) -> Self {
        Self {
            color,
            width: 2,
            dash: Dash::Solid,
            mark,
            size,
            line: false,
        }
    }

    const fn with_mark(self, mark: Mark) -> Self {
        Self { mark, ..self }
    }

    fn style(&self) -> ShapeStyle {
        ShapeStyle {
            color: self.color.to_rgba(),
            filled: false,
            stroke_width: self.width,
        }
    }
}

const INK: RGBColor = RGBColor(0, 0, 0);
const DESIRED: RGBColor = RGBColor(175, 175, 175);
const GRID: RGBColor = RGBColor(232, 232, 232);

/// Each controller's pen: colour, dash and marker all differ, so greyscale prints stay readable.
fn scheme_pen(s: Scheme) -> Pen {
    match s {
        Scheme::Ct => Pen::line(INK, 2, Dash::Solid),
        Scheme::Tau => Pen::line(RGBColor(0, 114, 178), 2, Dash::Long).with_mark(Mark::Circle),
        Scheme::Force => Pen::line(RGBColor(213, 94, 0), 2, Dash::Solid).with_mark(Mark::Triangle),
        Scheme::U => Pen::line(RGBColor(0, 158, 115), 2, Dash::Short).with_mark(Mark::Square),
        Scheme::Xd => Pen::line(RGBColor(204, 121, 167), 2, Dash::Solid).with_mark(Mark::Cross),
        Scheme::Oracle => Pen::line(RGBColor(110, 110, 110), 2, Dash::Dot).with_mark(Mark::Diamond),
    }
}

/// The legend text of each controller.
fn scheme_label(s: Scheme) -> &'static str {
    match s {
        Scheme::Ct => "ct: computed torque, 10% mass error",
        Scheme::Tau => "tau: scheme 1, Φ at the torque",
        Scheme::Force => "force: scheme 2, Φ at the force",
        Scheme::U => "u: scheme 3, Φ at U",
        Scheme::Xd => "xd: scheme 4, Φ at X_d",
        Scheme::Oracle => "oracle: computed torque, exact model",
    }
}

/// The paper's figure numbers and titles for each controller's tracking figure.
fn tracking_figure(s: Scheme) -> Option<(&'static str, &'static str)> {
    match s {
        Scheme::Ct => Some(("fig4_ct", "Fig. 4: computed torque alone (ct)")),
        Scheme::Tau => Some(("fig5a_tau", "Fig. 5a: scheme 1, torque compensation (tau)")),
        Scheme::Force => Some((
            "fig5b_force",
            "Fig. 5b: scheme 2, force compensation (force)",
        )),
        Scheme::U => Some(("fig5c_u", "Fig. 5c: scheme 3, compensation at U (u)")),
        Scheme::Xd => Some(("fig5d_xd", "Fig. 5d: scheme 4, compensation at X_d (xd)")),
        Scheme::Oracle => None,
    }
}

// ---------------------------------------------------------------------------------------------
// Figure descriptions

struct Series {
    label: Option<String>,
    pts: Vec<(f64, f64)>,
    pen: Pen,
    /// Markers spread along a line (0 for none); a markers-only series marks every point.
    n_marks: usize,
    /// Where along the line the first marker sits, as a fraction of the marker spacing.
    phase: f64,
}

impl Series {
    fn new(label: impl Into<String>, pts: Vec<(f64, f64)>, pen: Pen) -> Self {
        let n_marks = if pen.mark == Mark::None { 0 } else { 10 };
        Self {
            label: Some(label.into()),
            pts,
            pen,
            n_marks,
            phase: 0.5,
        }
    }

    fn unlabelled(pts: Vec<(f64, f64)>, pen: Pen) -> Self {
        Self {
            label: None,
            ..Self::new("", pts, pen)
        }
    }

    fn marks(mut self, n: usize, phase: f64) -> Self {
        self.n_marks = n;
        self.phase = phase;
        self
    }
}

struct Note {
    at: (f64, f64),
    text: String,
}

struct Panel {
    title: String,
    x_label: String,
    y_label: String,
    log_y: bool,
    /// Same scale on both axes (for paths in the plane).
    equal: bool,
    x_range: Option<(f64, f64)>,
    y_range: Option<(f64, f64)>,
    series: Vec<Series>,
    notes: Vec<Note>,
    legend: SeriesLabelPosition,
}

impl Panel {
    fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            log_y: false,
            equal: false,
            x_range: None,
            y_range: None,
            series: Vec::new(),
            notes: Vec::new(),
            legend: SeriesLabelPosition::UpperRight,
        }
    }

    fn plane(title: impl Into<String>) -> Self {
        Self {
            equal: true,
            ..Self::new(title, "x (m)", "y (m)")
        }
    }
}

struct Chart {
    size: (u32, u32),
    cols: usize,
    title: Option<String>,
    panels: Vec<Panel>,
}

// Layout constants, in px.
const MARGIN: u32 = 14;
const MARGIN_RIGHT: u32 = 30;
const X_LABEL_AREA: u32 = 66;
const Y_LABEL_AREA: u32 = 100;
const CHART_TITLE: u32 = 32;
const PANEL_TITLE: u32 = 26;
const TICK_FONT: u32 = 22;
const AXIS_FONT: u32 = 24;
const LEGEND_FONT: u32 = 20;
const LEGEND_GLYPH: i32 = 40;

impl Chart {
    fn rows(&self) -> usize {
        self.panels.len().div_ceil(self.cols.max(1))
    }

    /// Pixel size of one panel's plotting area (without labels and margins), for equal scales.
    fn plot_px(&self, titled_panel: bool) -> (f64, f64) {
        let title_h = if self.title.is_some() {
            CHART_TITLE as f64 * 1.6
        } else {
            0.0
        };
        let w = self.size.0 as f64 / self.cols.max(1) as f64;
        let h = (self.size.1 as f64 - title_h) / self.rows().max(1) as f64;
        let caption = if titled_panel {
            PANEL_TITLE as f64 * 1.5
        } else {
            0.0
        };
        (
            (w - (Y_LABEL_AREA + MARGIN + MARGIN_RIGHT) as f64).max(10.0),
            (h - (X_LABEL_AREA + 2 * MARGIN) as f64 - caption).max(10.0),
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Geometry helpers

fn finite(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

/// Bounding box of the finite points of some series (optionally only y > 0).
fn bbox<'a>(
    sets: impl IntoIterator<Item = &'a [(f64, f64)]>,
    positive_y: bool,
) -> Option<((f64, f64), (f64, f64))> {
    let mut b: Option<((f64, f64), (f64, f64))> = None;
    for p in sets
        .into_iter()
        .flatten()
        .filter(|p| finite(p) && (!positive_y || p.1 > 0.0))
    {
        b = Some(match b {
            None => ((p.0, p.0), (p.1, p.1)),
            Some(((x0, x1), (y0, y1))) => ((x0.min(p.0), x1.max(p.0)), (y0.min(p.1), y1.max(p.1))),
        });
    }
    b
}

/// Grow `r` by `f` of its span on each side (and make an empty range non-empty).
fn pad(r: (f64, f64), f: f64) -> (f64, f64) {
    let span = r.1 - r.0;
    let d = if span > 0.0 {
        span * f
    } else {
        r.0.abs().max(1e-3) * 0.1
    };
    (r.0 - d, r.1 + d)
}

/// Grow the ranges so one metre is as long on screen along x as along y.
fn fit_equal(x: (f64, f64), y: (f64, f64), px: (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let scale = ((x.1 - x.0) / px.0).max((y.1 - y.0) / px.1);
    let (cx, cy) = ((x.0 + x.1) / 2.0, (y.0 + y.1) / 2.0);
    let (hx, hy) = (scale * px.0 / 2.0, scale * px.1 / 2.0);
    ((cx - hx, cx + hx), (cy - hy, cy + hy))
}

/// A clipped segment: its two ends, and whether each end was moved onto the box.
type ClippedSegment = ((f64, f64), (f64, f64), bool, bool);

/// Clip segment a–b to the box (Liang–Barsky): the clipped ends and whether each end was moved.
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    x: (f64, f64),
    y: (f64, f64),
) -> Option<ClippedSegment> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - x.0),
        (dx, x.1 - a.0),
        (-dy, a.1 - y.0),
        (dy, y.1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| (a.0 + t * dx, a.1 + t * dy);
    Some((at(t0), at(t1), t0 > 0.0, t1 < 1.0))
}

/// The parts of a polyline inside the box, as separate runs; in log-y panels clipping happens in
/// log space and points with y ≤ 0 break the line.
fn clip_polyline(
    pts: &[(f64, f64)],
    x: (f64, f64),
    y: (f64, f64),
    log_y: bool,
) -> Vec<Vec<(f64, f64)>> {
    let fwd = |p: (f64, f64)| if log_y { (p.0, p.1.log10()) } else { p };
    let back = |p: (f64, f64)| if log_y { (p.0, 10f64.powf(p.1)) } else { p };
    let yb = if log_y { (y.0.log10(), y.1.log10()) } else { y };
    let ok = |p: &(f64, f64)| finite(p) && (!log_y || p.1 > 0.0);
    let mut runs = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let inside = |p: (f64, f64)| p.0 >= x.0 && p.0 <= x.1 && p.1 >= yb.0 && p.1 <= yb.1;
    if pts.len() == 1 && ok(&pts[0]) && inside(fwd(pts[0])) {
        return vec![pts.to_vec()];
    }
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        if !(ok(&a) && ok(&b)) {
            if cur.len() > 1 {
                runs.push(std::mem::take(&mut cur));
            }
            cur.clear();
            continue;
        }
        match clip_segment(fwd(a), fwd(b), x, yb) {
            Some((ca, cb, moved_a, moved_b)) => {
                if cur.is_empty() || moved_a {
                    if cur.len() > 1 {
                        runs.push(std::mem::take(&mut cur));
                    }
                    cur.clear();
                    cur.push(back(ca));
                }
                cur.push(back(cb));
                if moved_b {
                    runs.push(std::mem::take(&mut cur));
                }
            }
            None => {
                if cur.len() > 1 {
                    runs.push(std::mem::take(&mut cur));
                }
                cur.clear();
            }
        }
    }
    if cur.len() > 1 {
        runs.push(cur);
    }
    runs
}

/// Keep at most `max` points, by even stride (always keeping the last).
fn thin(pts: Vec<(f64, f64)>, max: usize) -> Vec<(f64, f64)> {
    if pts.len() <= max || max < 2 {
        return pts;
    }
    let stride = pts.len().div_ceil(max);
    let last = *pts.last().expect("non-empty");
    let mut out: Vec<_> = pts.into_iter().step_by(stride).collect();
    if out.last() != Some(&last) {
        out.push(last);
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Drawing

/// A marker or legend glyph, drawn straight on the backend at the mapped point.
struct Glyph<C> {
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
struct Stroke {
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

fn draw_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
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

fn fill_panel<'a, DB: DrawingBackend + 'a, Y>(
    ch: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
    p: &Panel,
    xr: (f64, f64),
    yr: (f64, f64),
) -> anyhow::Result<()>
where
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let log_fmt = |v: &f64| {
        let e = v.log10().round();
        if (v.log10() - e).abs() < 1e-6 && (-3.0..=3.0).contains(&e) {
            format!("{}", 10f64.powf(e))
        } else {
            format!("{v:.0e}")
        }
    };
    // Linear ticks get as many decimals as their spacing needs, and no "-0".
    let decimals = |r: (f64, f64)| {
        // The fewest decimals that write every tick plotters will place exactly.
        let ticks = RangedCoordf64::from(r.0..r.1).key_points(8usize);
        (0..=8usize)
            .find(|&d| {
                let k = 10f64.powi(d as i32);
                ticks.iter().all(|v| {
                    ((v * k).round() / k - v).abs() <= 1e-9 * (r.1 - r.0).abs().max(1e-300)
                })
            })
            .unwrap_or(8)
    };
    let (dx, dy) = (decimals(xr), decimals(yr));
    let tick = |v: f64, d: usize| {
        let v = if v.abs() < 0.5 * 10f64.powi(-(d as i32)) {
            0.0
        } else {
            v
        };
        format!("{v:.d$}")
    };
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
        mesh.y_label_formatter(&log_fmt);
    } else {
        mesh.y_label_formatter(&y_fmt);
    }
    mesh.draw().map_err(draw_err)?;

    let mut any_label = false;
    for s in &p.series {
        let mut labelled = s.label.is_none();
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
        // Markers: at every point of a markers-only series, else spread along the line.
        let inside = |q: &(f64, f64)| {
            finite(q)
                && q.0 >= xr.0
                && q.0 <= xr.1
                && q.1 >= yr.0
                && q.1 <= yr.1
                && (!p.log_y || q.1 > 0.0)
        };
        let marks: Vec<(f64, f64)> = if !s.pen.line {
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
        };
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
fn render(chart: &Chart, path: &Path) -> anyhow::Result<()> {
    ensure_font()?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("svg") => {
            let root = SVGBackend::new(path, chart.size).into_drawing_area();
            draw_chart(&root, chart)?;
            root.present()
                .map_err(draw_err)
                .with_context(|| format!("writing {}", path.display()))?;
        }
        Some("png") => {
            let root = BitMapBackend::new(path, chart.size).into_drawing_area();
            draw_chart(&root, chart)?;
            root.present()
                .map_err(draw_err)
                .with_context(|| format!("writing {}", path.display()))?;
        }
        _ => bail!(
            "{}: give the output an .svg or .png extension",
            path.display()
        ),
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Data from runs

fn recorder(runs: &[(Scheme, Recorder<LINKS>)], s: Scheme) -> Option<&Recorder<LINKS>> {
    runs.iter().find(|(x, _)| *x == s).map(|(_, r)| r)
}

/// Late RMS ‖E‖ (second half of the run), from the summary or else from the records.
fn late_rms(r: &Recorder<LINKS>) -> f64 {
    if let Some(s) = &r.summary {
        return s.rms_error_late_m;
    }
    let end = r.records.last().map(|x| x.t_s).unwrap_or(0.0);
    let late: Vec<f64> = r
        .records
        .iter()
        .filter(|x| x.t_s >= 0.5 * end)
        .map(|x| x.e_norm)
        .collect();
    (late.iter().map(|e| e * e).sum::<f64>() / late.len().max(1) as f64).sqrt()
}

fn rms<'a>(v: impl Iterator<Item = &'a f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

/// First time after which `f` stays below `thr` to the end of the run, or `None`.
fn settle_time(recs: &[Record<LINKS>], thr: f64, f: impl Fn(&Record<LINKS>) -> f64) -> Option<f64> {
    let last_bad = recs.iter().rposition(|r| {
        let v = f(r);
        v >= thr || v.is_nan()
    });
    match last_bad {
        None => recs.first().map(|r| r.t_s),
        Some(i) => recs.get(i + 1).map(|r| r.t_s),
    }
}

fn diverged(r: &Recorder<LINKS>) -> bool {
    r.summary.as_ref().is_some_and(|s| s.diverged)
        || r.events.iter().any(|(_, k, _)| k == "diverged")
}

fn mm(m: f64) -> String {
    if !m.is_finite() {
        "—".into()
    } else if m * 1e3 >= 10.0 {
        format!("{:.1} mm", m * 1e3)
    } else if m * 1e3 >= 0.1 {
        format!("{:.3} mm", m * 1e3)
    } else {
        format!("{:.2} µm", m * 1e6)
    }
}

/// A number to three significant figures.
fn sig3(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let d = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.d$}")
}

fn secs(t: Option<f64>) -> String {
    t.map(|t| format!("{t:.2} s"))
        .unwrap_or_else(|| "never".into())
}

fn ratio(a: f64, b: f64) -> String {
    let r = a / b;
    if r >= 10.0 {
        format!("{r:.0}×")
    } else {
        format!("{r:.1}×")
    }
}

fn xy(v: &crate::model::VecN<LINKS>) -> (f64, f64) {
    (v[0], v[1])
}

/// The desired path over [t0, t1], sampled at the control period.
fn desired_path(sc: &Scenario, t0: f64, t1: f64) -> Vec<(f64, f64)> {
    let traj = sc.trajectory();
    let dt = sc.timing.control_period_s;
    let n = ((t1 - t0) / dt).round().max(1.0) as usize;
    (0..=n)
        .map(|k| xy(&traj.sample(t0 + k as f64 * dt).x))
        .collect()
}

/// How a run compares with one of the paper's claims.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Verdict {
    Agrees,
    Disagrees,
    /// The runs can neither confirm nor contradict the claim.
    Inconclusive,
}

impl Verdict {
    fn from_bool(ok: bool) -> Self {
        if ok {
            Verdict::Agrees
        } else {
            Verdict::Disagrees
        }
    }

    /// The phrase closing a verdict line.
    fn phrase(self) -> &'static str {
        match self {
            Verdict::Agrees => "agrees with the paper",
            Verdict::Disagrees => "disagrees with the paper",
            Verdict::Inconclusive => "neither confirms nor contradicts the paper",
        }
    }

    /// The bold word in the report's list of claims.
    fn word(self) -> &'static str {
        match self {
            Verdict::Agrees => "Agrees",
            Verdict::Disagrees => "Disagrees",
            Verdict::Inconclusive => "Inconclusive",
        }
    }
}

/// One claim checked: the verdict and the numbers behind it.
struct Claim {
    verdict: Verdict,
    text: String,
}

impl Claim {
    /// "Text: verdict." as a sentence.
    fn sentence(&self) -> String {
        format!("{}: {}.", capitalise(&self.text), self.verdict.phrase())
    }
}

/// The numbers of one NN run that the checks use.
struct NnStat {
    scheme: Scheme,
    /// Late RMS ‖E‖, in m (∞ if the run diverged).
    late_m: f64,
    /// Time after which ‖E‖ stays under the learning threshold, in s.
    learned_s: Option<f64>,
    /// RMS ‖v‖ over the second half of the run, in m/s² (∞ if the run diverged).
    late_v: f64,
}

/// The verdicts on the paper's four claims, computed once from the runs.
struct Checks {
    threshold_m: f64,
    nn: Vec<NnStat>,
    ct_late: Option<f64>,
    oracle_late: Option<f64>,
    beats_ct: Option<Claim>,
    faster: Option<Claim>,
    same_3_4: Option<Claim>,
    phi_x_smallest: Option<Claim>,
}

/// RMS ‖v‖ over the second half of a run.
fn late_v(r: &Recorder<LINKS>) -> f64 {
    let end = r.records.last().map(|x| x.t_s).unwrap_or(0.0);
    rms(r
        .records
        .iter()
        .filter(|x| x.t_s >= 0.5 * end)
        .map(|x| x.cmd.v.norm())
        .collect::<Vec<_>>()
        .iter())
}

/// True when `v` does not rise from one scheme to the next, within a relative tolerance.
fn non_increasing(v: &[f64], tol: f64) -> bool {
    v.windows(2)
        .all(|w| w[1] <= w[0] * (1.0 + tol) || !w[0].is_finite() && !w[1].is_finite())
}

fn checks(runs: &[(Scheme, Recorder<LINKS>)]) -> Checks {
    let ct_late = recorder(runs, Scheme::Ct).map(late_rms);
    let oracle_late = recorder(runs, Scheme::Oracle).map(late_rms);
    let threshold_m = ct_late
        .filter(|v| v.is_finite() && *v > 0.0)
        .map(|v| v * LEARNED_FRACTION)
        .unwrap_or(CONVERGE_THRESHOLD_M * LEARNED_FRACTION);
    let nn: Vec<NnStat> = Scheme::NN
        .iter()
        .filter_map(|&s| recorder(runs, s).map(|r| (s, r)))
        .map(|(scheme, r)| {
            let bad = diverged(r);
            NnStat {
                scheme,
                late_m: if bad { f64::INFINITY } else { late_rms(r) },
                learned_s: if bad {
                    None
                } else {
                    settle_time(&r.records, threshold_m, |x| x.e_norm)
                },
                late_v: if bad { f64::INFINITY } else { late_v(r) },
            }
        })
        .collect();

    let beats_ct = ct_late.filter(|_| !nn.is_empty()).map(|ct| {
        let ok = nn.iter().all(|n| n.late_m < ct);
        let detail = nn
            .iter()
            .map(|n| {
                format!(
                    "{} {} ({} lower)",
                    n.scheme,
                    mm(n.late_m),
                    ratio(ct, n.late_m)
                )
            })
            .collect::<Vec<_>>()
            .join(", ");
        let head = if ok {
            format!(
                "all {} NN schemes end with a lower late RMS ‖E‖ than ct ({})",
                nn.len(),
                mm(ct)
            )
        } else {
            format!(
                "not every NN scheme ends below ct's late RMS ‖E‖ of {}",
                mm(ct)
            )
        };
        Claim {
            verdict: Verdict::from_bool(ok),
            text: format!("{head}: {detail}"),
        }
    });

    // Speed: when ‖E‖ falls under the threshold for good. If every scheme gets there at the same
    // instant (the PD transient, the same for all, sets it), speed cannot be told apart.
    let faster = (nn.len() >= 2).then(|| {
        let period = runs
            .iter()
            .find_map(|(_, r)| r.records.get(1).map(|x| x.t_s - r.records[0].t_s))
            .unwrap_or(0.0);
        let key = |t: Option<f64>| t.unwrap_or(f64::INFINITY);
        let times: Vec<f64> = nn.iter().map(|n| key(n.learned_s)).collect();
        let spread = times.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - times.iter().cloned().fold(f64::INFINITY, f64::min);
        let list = nn
            .iter()
            .map(|n| format!("{} {}", n.scheme, secs(n.learned_s)))
            .collect::<Vec<_>>()
            .join(", ");
        let residual = nn
            .iter()
            .map(|n| format!("{} {:.2e}", n.scheme, n.late_v))
            .collect::<Vec<_>>()
            .join(", ");
        let v_ordered = non_increasing(&nn.iter().map(|n| n.late_v).collect::<Vec<_>>(), 0.05);
        let residual = format!(
            "the late RMS ‖v‖ (m/s²) {} from scheme 1 to scheme 4 ({residual})",
            if v_ordered { "does fall" } else { "does not fall steadily" }
        );
        if spread.is_finite() && spread <= 2.0 * period + 1e-12 {
            Claim {
                verdict: Verdict::Inconclusive,
                text: format!(
                    "speed cannot be told apart here: every scheme's ‖E‖ stays under {} from the same instant ({list}), which the start transient of the PD loop, the same for all, sets; {residual}",
                    mm(threshold_m)
                ),
            }
        } else {
            let ok = times.windows(2).all(|w| w[1] <= w[0] + period + 1e-12);
            Claim {
                verdict: Verdict::from_bool(ok),
                text: format!(
                    "learning {} from scheme 1 to scheme 4: ‖E‖ stays under {} from {list}; {residual}",
                    if ok { "gets faster" } else { "does not get steadily faster" },
                    mm(threshold_m)
                ),
            }
        }
    });

    let same_3_4 = {
        let u = nn.iter().find(|n| n.scheme == Scheme::U);
        let x = nn.iter().find(|n| n.scheme == Scheme::Xd);
        u.zip(x).map(|(u, x)| {
            let rel = (u.late_m - x.late_m).abs() / u.late_m.max(x.late_m);
            let ok = rel < SAME_FRACTION;
            Claim {
                verdict: Verdict::from_bool(ok),
                text: format!(
                    "schemes 3 and 4 {} (late RMS ‖E‖ {} and {}, {:.0}% apart; under {} from {} and {})",
                    if ok { "perform almost identically" } else { "differ" },
                    mm(u.late_m),
                    mm(x.late_m),
                    rel * 100.0,
                    mm(threshold_m),
                    secs(u.learned_s),
                    secs(x.learned_s)
                ),
            }
        })
    };

    let phi_x_smallest = {
        let phis: Vec<(Scheme, f64)> = Scheme::NN
            .iter()
            .filter_map(|&s| {
                recorder(runs, s).map(|r| {
                    (
                        s,
                        rms(r
                            .records
                            .iter()
                            .map(|x| x.cmd.phi.norm())
                            .collect::<Vec<_>>()
                            .iter()),
                    )
                })
            })
            .collect();
        phis.iter().find(|p| p.0 == Scheme::Xd).filter(|_| phis.len() >= 2).map(|&(_, px)| {
            let ok = phis.iter().all(|&(s, v)| s == Scheme::Xd || px < v);
            let detail = phis
                .iter()
                .map(|(s, v)| format!("{s} {v:.4} {}", phi_unit(*s)))
                .collect::<Vec<_>>()
                .join(", ");
            Claim {
                verdict: Verdict::from_bool(ok),
                text: format!(
                    "Φ_x {} the smallest RMS magnitude of the four outputs ({detail}; the units differ, as they do in the paper's comparison)",
                    if ok { "has" } else { "does not have" }
                ),
            }
        })
    };

    Checks {
        threshold_m,
        nn,
        ct_late,
        oracle_late,
        beats_ct,
        faster,
        same_3_4,
        phi_x_smallest,
    }
}

/// The unit of each scheme's network output.
fn phi_unit(s: Scheme) -> &'static str {
    match s {
        Scheme::Tau => "N·m",
        Scheme::Force => "N",
        Scheme::U => "m/s²",
        Scheme::Xd => "m",
        Scheme::Ct | Scheme::Oracle => "",
    }
}

// ---------------------------------------------------------------------------------------------
// The figures

/// Draw every figure from recorded runs into `out_dir` (SVG and PNG each), with captions and
/// verdicts against the paper; figures whose runs are missing are left out.
pub fn paper_figures(
    sc: &Scenario,
    runs: &[(Scheme, Recorder<LINKS>)],
    out_dir: &Path,
) -> anyhow::Result<Vec<Figure>> {
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let ck = checks(runs);
    let mut charts: Vec<(String, Chart, String, String)> = Vec::new();
    let duration = sc.timing.duration_s;

    // Fig. 3: the desired path.
    {
        let path = desired_path(sc, 0.0, duration);
        let (start, end) = (path[0], *path.last().expect("non-empty"));
        let mut p = Panel::plane("");
        p.legend = SeriesLabelPosition::UpperRight;
        p.series.push(Series::new(
            "desired path X_d",
            path.clone(),
            Pen::line(INK, 2, Dash::Solid),
        ));
        p.series.push(Series::new(
            format!("start, t = 0 s ({:.3}, {:.3}) m", start.0, start.1),
            vec![start],
            Pen::marks(INK, Mark::Plus, 11),
        ));
        p.series.push(Series::new(
            format!("end, t = {duration:.1} s ({:.3}, {:.3}) m", end.0, end.1),
            vec![end],
            Pen::marks(INK, Mark::Star, 11),
        ));
        let b = bbox([path.as_slice()], false).expect("the path has points");
        let chart = Chart {
            size: (1000, 860),
            cols: 1,
            title: Some("Fig. 3: desired path in Cartesian space".into()),
            panels: vec![p],
        };
        charts.push((
            "fig3_desired_path".into(),
            chart,
            format!(
                "The desired end-effector path X_d(t) in the x–y plane over the whole run (t = 0 to {duration:.1} s): the paper's joint sines q1 = 0.5 + 0.2 sin(0.25πt), q2 = 0.5 + 0.2 sin(0.4πt) through the forward kinematics; + marks the start, * the end, as in the paper."
            ),
            format!(
                "The path spans x = {:.3} to {:.3} m and y = {:.3} to {:.3} m and starts at ({:.3}, {:.3}) m. The paper prints no numbers for this figure, only its shape; it is fixed by the paper's joint sines and link lengths, so any difference from the paper's figure is one of drawing, not of the experiment.",
                b.0.0, b.0.1, b.1.0, b.1.1, start.0, start.1
            ),
        ));
    }

    // Figs. 4 and 5a–d: desired vs actual path over the first seconds, with a detail view.
    let window = PATH_WINDOW_S.min(duration);
    let t_zoom = window / 3.0;
    let track_chart = Chart {
        size: (1700, 800),
        cols: 2,
        title: None,
        panels: Vec::new(),
    };
    let zoom_px = track_chart.plot_px(true);
    let zoom_box = {
        let des = desired_path(sc, t_zoom, window);
        let mut sets = vec![des.clone()];
        for (s, r) in runs {
            if tracking_figure(*s).is_some() && !diverged(r) {
                sets.push(
                    r.records
                        .iter()
                        .filter(|x| x.t_s >= t_zoom && x.t_s <= window)
                        .map(|x| xy(&x.x))
                        .collect(),
                );
            }
        }
        let d = bbox([des.as_slice()], false).expect("the path has points");
        let all = bbox(sets.iter().map(|v| v.as_slice()), false).unwrap_or(d);
        // Never let a wild run blow the detail up past twice the desired path's own extent.
        let span = (d.0.1 - d.0.0).max(d.1.1 - d.1.0).max(1e-3);
        let clamp = |a: (f64, f64), b: (f64, f64)| (a.0.max(b.0 - span), a.1.min(b.1 + span));
        let (x, y) = (pad(clamp(all.0, d.0), 0.08), pad(clamp(all.1, d.1), 0.08));
        fit_equal(x, y, zoom_px)
    };
    for (s, r) in runs {
        let Some((name, title)) = tracking_figure(*s) else {
            continue;
        };
        let des = desired_path(sc, 0.0, window);
        let act: Vec<(f64, f64)> = r
            .records
            .iter()
            .filter(|x| x.t_s <= window + 1e-9)
            .map(|x| xy(&x.x))
            .collect();
        let pen = Pen {
            width: 2,
            ..scheme_pen(*s)
        }
        .with_mark(Mark::None);
        let desired_pen = Pen::line(DESIRED, 7, Dash::Solid);
        let ((zx0, zx1), (zy0, zy1)) = zoom_box;
        let box_pts = vec![(zx0, zy0), (zx1, zy0), (zx1, zy1), (zx0, zy1), (zx0, zy0)];

        let mut whole = Panel::plane(format!("first {window:.0} s, from the start pose"));
        whole.legend = SeriesLabelPosition::LowerLeft;
        whole
            .series
            .push(Series::new("desired path X_d", des.clone(), desired_pen));
        whole
            .series
            .push(Series::new(format!("actual path X, {s}"), act.clone(), pen));
        if let Some(p0) = act.first() {
            whole.series.push(Series::new(
                "start pose of the end effector",
                vec![*p0],
                Pen::marks(INK, Mark::Circle, 8),
            ));
        }
        whole.series.push(Series::new(
            "start of the desired path",
            vec![des[0]],
            Pen::marks(INK, Mark::Plus, 11),
        ));
        whole.series.push(Series::new(
            format!("detail, t = {t_zoom:.0}–{window:.0} s"),
            box_pts,
            Pen::line(RGBColor(90, 90, 90), 1, Dash::Short),
        ));

        let mut detail = Panel::plane(format!(
            "detail: t = {t_zoom:.0} to {window:.0} s (same scale in every Fig. 4–5)"
        ));
        detail.x_range = Some((zx0, zx1));
        detail.y_range = Some((zy0, zy1));
        detail.legend = SeriesLabelPosition::LowerRight;
        let des_z = desired_path(sc, t_zoom, window);
        let act_z: Vec<(f64, f64)> = r
            .records
            .iter()
            .filter(|x| x.t_s >= t_zoom && x.t_s <= window + 1e-9)
            .map(|x| xy(&x.x))
            .collect();
        detail
            .series
            .push(Series::new("desired path X_d", des_z, desired_pen));
        detail
            .series
            .push(Series::new(format!("actual path X, {s}"), act_z, pen));

        let chart = Chart {
            size: track_chart.size,
            cols: track_chart.cols,
            title: Some(format!("{title}: tracking of the desired path")),
            panels: vec![whole, detail],
        };
        let late = late_rms(r);
        let caption = format!(
            "Controller {s} ({}): desired path (thick grey) and actual end-effector path over the first {window:.0} s, starting from the start pose q0 = ({:.2}, {:.2}) rad; the right panel zooms on t = {t_zoom:.0}–{window:.0} s at the same scale for every controller, so the offsets are comparable across Figs. 4 and 5.",
            scheme_label(*s),
            sc.arm.q0_rad[0],
            sc.arm.q0_rad[1]
        );
        let verdict = match s {
            Scheme::Ct => {
                let conv = r.summary.as_ref().and_then(|x| x.converge_time_s);
                let vs_oracle = ck
                    .oracle_late
                    .map(|o| format!(", {} the exact-model oracle's {}", ratio(late, o), mm(o)))
                    .unwrap_or_default();
                let ok = ck
                    .oracle_late
                    .map(|o| late > 5.0 * o)
                    .unwrap_or(late > CONVERGE_THRESHOLD_M);
                format!(
                    "ct reaches the path but keeps an offset: late RMS ‖E‖ = {}{vs_oracle}; it {} under {}. {}: computed torque on a 10%-wrong model \"fails to follow the desired path with a satisfactory precision\".",
                    mm(late),
                    match conv {
                        Some(t) =>
                            format!("stays under the convergence threshold from {t:.2} s on"),
                        None => "never stays".to_string(),
                    },
                    mm(CONVERGE_THRESHOLD_M),
                    capitalise(Verdict::from_bool(ok).phrase())
                )
            }
            _ => {
                let mut v = match ck.ct_late {
                    Some(ct) if diverged(r) => format!(
                        "{s} diverged: disagrees with the paper (all schemes beat ct, whose late RMS ‖E‖ is {}).",
                        mm(ct)
                    ),
                    Some(ct) => format!(
                        "{s} ends at late RMS ‖E‖ = {} against ct's {} ({} lower): {} (all schemes do much better than ct).",
                        mm(late),
                        mm(ct),
                        ratio(ct, late),
                        Verdict::from_bool(late < ct).phrase()
                    ),
                    None => format!(
                        "{s} ends at late RMS ‖E‖ = {}; no ct run to compare with.",
                        mm(late)
                    ),
                };
                if let Some(n) = ck.nn.iter().find(|n| n.scheme == *s) {
                    let _ = write!(
                        v,
                        " Its ‖E‖ stays under {} from {} on.",
                        mm(ck.threshold_m),
                        secs(n.learned_s)
                    );
                }
                if let Some(c) = &ck.faster {
                    let _ = write!(v, " {}", c.sentence());
                }
                v
            }
        };
        charts.push((name.into(), chart, caption, verdict));
    }

    // Fig. 6: ‖v‖ against iteration.
    let nn_runs: Vec<(Scheme, &Recorder<LINKS>)> = Scheme::NN
        .iter()
        .filter_map(|&s| recorder(runs, s).map(|r| (s, r)))
        .collect();
    if !nn_runs.is_empty() {
        let mut p = Panel::new(
            "",
            "control iteration k (one every control period)",
            "‖v‖ (m/s²), log scale",
        );
        p.log_y = true;
        if let Some(ct) = recorder(runs, Scheme::Ct) {
            let pts = ct
                .records
                .iter()
                .enumerate()
                .map(|(k, x)| (k as f64, x.cmd.v.norm()))
                .collect();
            p.series.push(Series::new(
                "ct (no learning), for reference",
                thin(pts, 4000),
                Pen::line(RGBColor(190, 190, 190), 3, Dash::Solid),
            ));
        }
        for (i, (s, r)) in nn_runs.iter().enumerate() {
            let pts = r
                .records
                .iter()
                .enumerate()
                .map(|(k, x)| (k as f64, x.cmd.v.norm()))
                .collect();
            p.series.push(
                Series::new(scheme_label(*s), thin(pts, 4000), scheme_pen(*s))
                    .marks(10, 0.2 + 0.15 * i as f64),
            );
        }
        // A numeric version of the paper's reading of Fig. 6: the residual v after the transient.
        let period = sc.timing.control_period_s;
        let mut verdict = String::new();
        let stats: Vec<&NnStat> = ck.nn.iter().collect();
        if stats.len() >= 2 {
            let ordered = non_increasing(&stats.iter().map(|n| n.late_v).collect::<Vec<_>>(), 0.05);
            let list = stats
                .iter()
                .map(|n| format!("{} {:.2e}", n.scheme, n.late_v))
                .collect::<Vec<_>>()
                .join(", ");
            let _ = write!(
                verdict,
                "After the start transient (second half of the run) the RMS ‖v‖ is, in m/s², {list}: it {} from scheme 1 to scheme 4, as the paper's Fig. 6 shows, so this {}.",
                if ordered {
                    "falls"
                } else {
                    "does not fall steadily"
                },
                Verdict::from_bool(ordered).phrase()
            );
        }
        if let Some(thr) = recorder(runs, Scheme::Ct)
            .map(|ct| LEARNED_FRACTION * late_v(ct))
            .filter(|v| v.is_finite() && *v > 0.0)
        {
            let ks: Vec<(Scheme, Option<usize>)> = nn_runs
                .iter()
                .map(|(s, r)| {
                    (
                        *s,
                        settle_time(&r.records, thr, |x| x.cmd.v.norm())
                            .map(|t| (t / period).round() as usize),
                    )
                })
                .collect();
            let list = ks
                .iter()
                .map(|(s, x)| {
                    format!(
                        "{s} {}",
                        x.map(|x| format!("k = {x}"))
                            .unwrap_or_else(|| "never".into())
                    )
                })
                .collect::<Vec<_>>()
                .join(", ");
            let _ = write!(
                verdict,
                " During the transient the four fall alike: ‖v‖ stays under {thr:.3} m/s² (a tenth of ct's late RMS ‖v‖) from {list}."
            );
        }
        if let Some(c) = &ck.faster {
            let _ = write!(verdict, " {}", c.sentence());
        }
        let n = nn_runs[0].1.records.len();
        let chart = Chart {
            size: (1400, 820),
            cols: 1,
            title: Some("Fig. 6: training signal v against iteration".into()),
            panels: vec![p],
        };
        charts.push((
            "fig6_v".into(),
            chart,
            format!(
                "The training signal ‖v‖ = ‖Ë + K_D Ė + K_P E‖ against control iteration k (0 to {}, one per {:.0} ms) for the four NN schemes, with ct's for reference. Log y axis: the paper plots v on a linear axis over 800 iterations, where the start transient (hundreds of m/s²) flattens everything after it; on a log axis both the transient and the learning are visible.",
                n.saturating_sub(1),
                period * 1e3
            ),
            verdict.trim().to_string(),
        ));
    }

    // Beyond the paper: ‖E‖ against time for every controller.
    if !runs.is_empty() {
        let mut p = Panel::new("", "time t (s)", "‖E‖ = ‖X_d − X‖ (m), log scale");
        p.log_y = true;
        for (i, s) in Scheme::ALL.iter().enumerate() {
            if let Some(r) = recorder(runs, *s) {
                let pts = r.records.iter().map(|x| (x.t_s, x.e_norm)).collect();
                p.series.push(
                    Series::new(scheme_label(*s), thin(pts, 4000), scheme_pen(*s))
                        .marks(10, 0.1 + 0.13 * i as f64),
                );
            }
        }
        p.series.push(Series::new(
            format!("{} mm convergence threshold", CONVERGE_THRESHOLD_M * 1e3),
            vec![
                (0.0, CONVERGE_THRESHOLD_M),
                (duration, CONVERGE_THRESHOLD_M),
            ],
            Pen::line(RGBColor(60, 60, 60), 1, Dash::Long),
        ));
        let mut verdict = Vec::new();
        for c in [&ck.beats_ct, &ck.faster, &ck.same_3_4]
            .into_iter()
            .flatten()
        {
            verdict.push(c.sentence());
        }
        if let Some(o) = ck.oracle_late {
            let below = ck
                .nn
                .iter()
                .filter(|n| n.late_m < o)
                .map(|n| n.scheme.to_string())
                .collect::<Vec<_>>();
            verdict.push(format!(
                "Beyond the paper: the exact-model oracle ends at {}; {} — the oracle's model is exact for the analytic arm, not for the sampled rapier plant (zero-order hold, solver), and the networks learn part of that residual too.",
                mm(o),
                if below.is_empty() { "no NN scheme ends below it".to_string() } else { format!("{} end below it", below.join(", ")) }
            ));
        }
        let chart = Chart {
            size: (1400, 820),
            cols: 1,
            title: Some("Tracking error ‖E‖ against time, every controller".into()),
            panels: vec![p],
        };
        charts.push((
            "extra_error_norm".into(),
            chart,
            format!("Beyond the paper: the Cartesian tracking error ‖E‖ against time for every controller on a log axis, with the {} mm threshold the summaries use for convergence.", CONVERGE_THRESHOLD_M * 1e3),
            verdict.join(" "),
        ));
    }

    // Beyond the paper: the network outputs Φ, one panel per scheme (units differ).
    if !nn_runs.is_empty() {
        let units = |s: Scheme| match s {
            Scheme::Tau => ("Φ_τ (N·m)", "scheme 1, tau: Φ_τ at τ"),
            Scheme::Force => ("Φ_f (N)", "scheme 2, force: Φ_f at F"),
            Scheme::U => ("Φ_u (m/s²)", "scheme 3, u: Φ_u at U"),
            _ => ("Φ_x (m)", "scheme 4, xd: Φ_x at X_d"),
        };
        let mut panels = Vec::new();
        // The start transient of Φ is many times its settled size: clip it, and say so.
        let t_clip = (duration / 4.0).min(1.0);
        for (s, r) in &nn_runs {
            let (unit, title) = units(*s);
            let mut p = Panel::new(title, "time t (s)", unit);
            let all: Vec<(f64, f64)> = r
                .records
                .iter()
                .flat_map(|x| {
                    [
                        (x.t_s, x.cmd.phi[0]),
                        (x.t_s, x.cmd.phi[1]),
                        (x.t_s, x.cmd.phi.norm()),
                    ]
                })
                .collect();
            let late: Vec<(f64, f64)> = all.iter().copied().filter(|q| q.0 >= t_clip).collect();
            if let (Some(full), Some(settled)) = (
                bbox([all.as_slice()], false),
                bbox([late.as_slice()], false),
            ) {
                let (fs, ss) = (full.1.1 - full.1.0, (settled.1.1 - settled.1.0).max(1e-12));
                if fs > 2.0 * ss {
                    let y = pad(settled.1, 0.3);
                    p.y_range = Some(y);
                    p.x_range = Some((full.0.0, full.0.1));
                    let peak = r
                        .records
                        .iter()
                        .map(|x| x.cmd.phi.norm())
                        .fold(0.0, f64::max);
                    p.title = format!(
                        "{title} (start peak {} {} clipped)",
                        sig3(peak),
                        phi_unit(*s)
                    );
                }
            }
            let col = |f: &dyn Fn(&Record<LINKS>) -> f64| {
                thin(r.records.iter().map(|x| (x.t_s, f(x))).collect(), 3000)
            };
            p.series
                .push(Series::new("‖Φ‖", col(&|x| x.cmd.phi.norm()), scheme_pen(*s)).marks(8, 0.5));
            p.series.push(Series::new(
                "Φ₁ (x)",
                col(&|x| x.cmd.phi[0]),
                Pen::line(RGBColor(70, 70, 70), 1, Dash::Long),
            ));
            p.series.push(Series::new(
                "Φ₂ (y)",
                col(&|x| x.cmd.phi[1]),
                Pen::line(RGBColor(70, 70, 70), 1, Dash::Dot),
            ));
            p.legend = SeriesLabelPosition::LowerRight;
            panels.push(p);
        }
        let cols = if panels.len() > 1 { 2 } else { 1 };
        let chart = Chart {
            size: (1700, if panels.len() > 2 { 1150 } else { 620 }),
            cols,
            title: Some("Network outputs Φ of the four schemes".into()),
            panels,
        };
        let verdict = match &ck.phi_x_smallest {
            Some(c) => c.sentence(),
            None => "Not every scheme ran, so the paper's claim that Φ_x is the smallest output is not checked.".into(),
        };
        charts.push((
            "extra_phi".into(),
            chart,
            format!("Beyond the paper: each scheme's network output Φ (norm and components) against time, in its own panel because the units differ (Φ_τ in N·m, Φ_f in N, Φ_u in m/s², Φ_x in m). The output layer starts at zero, so every Φ starts at zero; where the start transient dwarfs the settled output, the y axis is fitted to t ≥ {t_clip:.2} s and the panel title gives the clipped peak."),
            verdict,
        ));
    }

    // Beyond the paper: the arm drawn at a few instants.
    let arm_run = [
        Scheme::Xd,
        Scheme::U,
        Scheme::Force,
        Scheme::Tau,
        Scheme::Ct,
        Scheme::Oracle,
    ]
    .into_iter()
    .find_map(|s| {
        recorder(runs, s)
            .filter(|r| !r.records.is_empty())
            .map(|r| (s, r))
    });
    if let Some((s, r)) = arm_run {
        let arm = sc.true_arm();
        let end = r.records.last().expect("non-empty").t_s;
        let mut times = vec![0.0, 0.2, 0.5];
        times.extend((1..=4).map(|k| duration * k as f64 / 4.0));
        times.retain(|t| *t <= end + sc.timing.control_period_s + 1e-9);
        times.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        let mut p = Panel::plane("");
        p.legend = SeriesLabelPosition::UpperLeft;
        p.series.push(Series::new(
            "desired path X_d (whole run)",
            desired_path(sc, 0.0, duration),
            Pen::line(RGBColor(0, 114, 178), 2, Dash::Long),
        ));
        p.series.push(Series::new(
            format!("end-effector path, {s}"),
            thin(r.records.iter().map(|x| xy(&x.x)).collect(), 4000),
            Pen::line(INK, 1, Dash::Solid),
        ));
        let n = times.len().max(2) as f64;
        for (i, &t) in times.iter().enumerate() {
            let rec = r
                .records
                .iter()
                .min_by(|a, b| (a.t_s - t).abs().total_cmp(&(b.t_s - t).abs()))
                .expect("non-empty");
            let pts: Vec<(f64, f64)> = arm
                .joint_positions(&rec.q)
                .iter()
                .map(|p| (p.x, p.y))
                .collect();
            // Light (early) to dark (late): time reads as luminance, in colour and in greyscale.
            let g = (200.0 - 170.0 * i as f64 / (n - 1.0)) as u8;
            let pen = Pen {
                size: 5,
                ..Pen::line(RGBColor(g, g, g), 5, Dash::Solid).with_mark(Mark::Disc)
            };
            let label = if i == 0 {
                Some(format!(
                    "arm at t = {} s (light → dark)",
                    times
                        .iter()
                        .map(|t| format!("{t}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            } else {
                None
            };
            let ee = *pts.last().expect("an arm has an end effector");
            p.series.push(Series {
                label,
                ..Series::unlabelled(pts, pen).marks(0, 0.0)
            });
            let mut joints = Series::unlabelled(
                arm.joint_positions(&rec.q)
                    .iter()
                    .map(|p| (p.x, p.y))
                    .collect(),
                Pen::marks(RGBColor(g, g, g), Mark::Disc, 6),
            );
            joints.n_marks = 0;
            p.series.push(joints);
            // Label the instants along the path, each where it collides with no earlier label.
            if i == 0 || i >= 3 {
                let offsets = [
                    (0.03, -0.03),
                    (0.03, 0.07),
                    (0.03, -0.11),
                    (0.03, 0.15),
                    (0.03, -0.19),
                    (-0.28, 0.0),
                ];
                let free = |q: (f64, f64)| {
                    p.notes
                        .iter()
                        .all(|n| (n.at.0 - q.0).abs() > 0.22 || (n.at.1 - q.1).abs() > 0.07)
                };
                let at = offsets
                    .iter()
                    .map(|o| (ee.0 + o.0, ee.1 + o.1))
                    .find(|q| free(*q))
                    .unwrap_or((ee.0 + 0.03, ee.1 - 0.03));
                p.notes.push(Note {
                    at,
                    text: format!("t = {t} s"),
                });
            }
        }
        p.series.push(Series::new(
            "base (joint 1)",
            vec![(0.0, 0.0)],
            Pen::marks(INK, Mark::Square, 9),
        ));
        let reach = arm.reach_m();
        p.x_range = None;
        let b = bbox(p.series.iter().map(|x| x.pts.as_slice()), false).expect("points");
        let chart = Chart {
            size: (1200, 1000),
            cols: 1,
            title: Some(format!("The arm along its path ({s})")),
            panels: vec![],
        };
        let (x, y) = fit_equal(
            pad((b.0.0.max(-reach), b.0.1.min(reach)), 0.08),
            pad((b.1.0.max(-reach), b.1.1.min(reach)), 0.08),
            chart.plot_px(false),
        );
        p.x_range = Some(x);
        p.y_range = Some(y);
        let des0 = sc.trajectory().sample(0.0).x;
        let x0 = r.records[0].x;
        let gap = (des0 - x0).norm();
        charts.push((
            "extra_arm".into(),
            Chart { panels: vec![p], ..chart },
            format!(
                "Beyond the paper: the true arm (links and joints, from the plant's joint angles under {s}) at t = {} s, light to dark, over the desired path and the end-effector path.",
                times.iter().map(|t| format!("{t}")).collect::<Vec<_>>().join(", ")
            ),
            format!(
                "The end effector starts {} from the start of the desired path (the paper says only \"far from\" it) and joins the path within the first second; the paper draws no arm, so there is nothing to compare.",
                mm(gap)
            ),
        ));
    }

    let mut out = Vec::new();
    for (name, chart, caption, verdict) in charts {
        let svg = out_dir.join(format!("{name}.svg"));
        let png = out_dir.join(format!("{name}.png"));
        render(&chart, &svg)?;
        render(&chart, &png)?;
        out.push(Figure {
            name,
            svg,
            png,
            caption,
            verdict,
        });
    }
    Ok(out)
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => String::new(),
    }
}

// ---------------------------------------------------------------------------------------------
// MCAP logs

/// Plot one MCAP log: desired and actual path, and ‖E‖ against time, read from the file alone
/// (topic `/arm/cartesian`); the format follows the extension of `out` (.svg or .png).
pub fn plot_log(mcap: &Path, out: &Path) -> anyhow::Result<()> {
    let msgs = crate::log::read_topic(mcap, crate::log::topics::CARTESIAN)?;
    let name = mcap.display();
    let num = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let pair = |v: &serde_json::Value, key: &str| -> anyhow::Result<(f64, f64)> {
        let a = v
            .get(key)
            .and_then(|x| x.as_array())
            .ok_or_else(|| anyhow!("{name}: a /arm/cartesian message has no array `{key}`"))?;
        if a.len() < 2 {
            bail!("{name}: `{key}` has {} components, expected 2", a.len());
        }
        Ok((num(&a[0]), num(&a[1])))
    };
    let (mut des, mut act, mut err) = (Vec::new(), Vec::new(), Vec::new());
    for m in &msgs {
        let t = m
            .get("t")
            .map(num)
            .ok_or_else(|| anyhow!("{name}: a /arm/cartesian message has no `t`"))?;
        des.push(pair(m, "x_des")?);
        act.push(pair(m, "x")?);
        err.push((t, m.get("e_norm").map(num).unwrap_or(f64::NAN)));
    }
    if msgs.is_empty() {
        bail!("{name}: no messages on {}", crate::log::topics::CARTESIAN);
    }
    let stem = mcap
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut path = Panel::plane("path in the x–y plane");
    path.legend = SeriesLabelPosition::LowerRight;
    path.series.push(Series::new(
        "desired path X_d",
        thin(des.clone(), 4000),
        Pen::line(DESIRED, 7, Dash::Solid),
    ));
    path.series.push(Series::new(
        "actual path X",
        thin(act.clone(), 4000),
        Pen::line(INK, 2, Dash::Solid),
    ));
    path.series.push(Series::new(
        "actual start",
        vec![act[0]],
        Pen::marks(INK, Mark::Circle, 8),
    ));
    path.series.push(Series::new(
        "desired start",
        vec![des[0]],
        Pen::marks(INK, Mark::Plus, 11),
    ));
    let mut e = Panel::new("tracking error", "time t (s)", "‖E‖ (m), log scale");
    e.log_y = true;
    e.series.push(Series::new(
        "‖E‖",
        thin(err.clone(), 4000),
        Pen::line(INK, 2, Dash::Solid),
    ));
    let (t0, t1) = (err[0].0, err[err.len() - 1].0);
    e.series.push(Series::new(
        format!("{} mm convergence threshold", CONVERGE_THRESHOLD_M * 1e3),
        vec![(t0, CONVERGE_THRESHOLD_M), (t1, CONVERGE_THRESHOLD_M)],
        Pen::line(RGBColor(60, 60, 60), 1, Dash::Long),
    ));
    let chart = Chart {
        size: (1700, 780),
        cols: 2,
        title: Some(format!("{stem}: {} messages on /arm/cartesian", msgs.len())),
        panels: vec![path, e],
    };
    render(&chart, out)
}

// ---------------------------------------------------------------------------------------------
// Reproduction

/// Run every controller ([`Scheme::ALL`]) on the scenario in parallel, each with a [`Recorder`]
/// and the extra sinks `extra` makes for it; runs come back in [`Scheme::ALL`] order.
pub fn run_all(
    sc: &Scenario,
    extra: &SinkFactory<'_>,
) -> anyhow::Result<Vec<(Scheme, Recorder<LINKS>)>> {
    Scheme::ALL
        .par_iter()
        .map(|&s| {
            let mut rec = Recorder::<LINKS>::default();
            let mut more = extra(s).with_context(|| format!("making the sinks of the {s} run"))?;
            let mut sinks: Vec<&mut dyn Sink<LINKS>> = vec![&mut rec];
            sinks.extend(more.iter_mut().map(|b| b.as_mut() as &mut dyn Sink<LINKS>));
            run_scenario(sc, s, &mut sinks, None).with_context(|| format!("running {s}"))?;
            drop(sinks);
            Ok((s, rec))
        })
        .collect()
}

/// Run every controller on `sc` and write `summary.json`, every figure and `report.md` into
/// `out_dir`; returns the summaries in [`Scheme::ALL`] order.
pub fn reproduce(sc: &Scenario, out_dir: &Path) -> anyhow::Result<Vec<Summary>> {
    reproduce_with(sc, out_dir, &no_extra_sinks)
}

/// [`reproduce`], with extra sinks per run from `extra` (the place for an MCAP log per scheme).
pub fn reproduce_with(
    sc: &Scenario,
    out_dir: &Path,
    extra: &SinkFactory<'_>,
) -> anyhow::Result<Vec<Summary>> {
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let runs = run_all(sc, extra)?;
    let summaries: Vec<Summary> = runs
        .iter()
        .map(|(s, r)| {
            r.summary
                .clone()
                .ok_or_else(|| anyhow!("the {s} run ended without a summary"))
        })
        .collect::<anyhow::Result<_>>()?;
    let json = serde_json::to_string_pretty(&summaries)?;
    let path = out_dir.join("summary.json");
    std::fs::write(&path, json + "\n").with_context(|| format!("writing {}", path.display()))?;
    let figures = paper_figures(sc, &runs, out_dir)?;
    let md = report_markdown(sc, &runs, &figures, out_dir);
    let path = out_dir.join("report.md");
    std::fs::write(&path, md).with_context(|| format!("writing {}", path.display()))?;
    Ok(summaries)
}

/// The reproduction report: the comparison table, the paper's claims checked against the runs,
/// and every figure (PNG linked relative to `out_dir`) with its caption and verdict.
pub fn report_markdown(
    sc: &Scenario,
    runs: &[(Scheme, Recorder<LINKS>)],
    figures: &[Figure],
    out_dir: &Path,
) -> String {
    let summaries: Vec<Summary> = runs.iter().filter_map(|(_, r)| r.summary.clone()).collect();
    let ck = checks(runs);
    let mut md = String::new();
    let t = &sc.timing;
    let eta = &sc.controller.nn.eta;
    let _ = writeln!(
        md,
        "# Reproduction of Boutalis, Moise & Mertzios: scenario `{}`\n",
        sc.name
    );
    let _ = writeln!(
        md,
        "Every controller ran for {} s with a {} ms control period and a {} ms physics step (seed {}). Learning rates η: tau {}, force {}, u {}, xd {}. Model mass factors {:?}. Generated by `armlab::figures::reproduce`; the verdicts below are computed from the runs, not written by hand.\n",
        t.duration_s,
        t.control_period_s * 1e3,
        t.physics_dt_s * 1e3,
        sc.seed,
        eta.tau,
        eta.force,
        eta.u,
        eta.xd,
        sc.model.mass_factors
    );
    let _ = writeln!(md, "## Comparison\n");
    let _ = writeln!(md, "{}", crate::report::summary_table(&summaries));
    let _ = writeln!(
        md,
        "Late RMS is over the second half of the run. `summary.json` holds the same numbers.\n"
    );
    let _ = writeln!(md, "## The paper's claims\n");
    let claims: [(&str, &Option<Claim>); 4] = [
        (
            "1. All four schemes beat the uncompensated controller.",
            &ck.beats_ct,
        ),
        (
            "2. Convergence gets faster from scheme 1 to scheme 4.",
            &ck.faster,
        ),
        ("3. Schemes 3 and 4 are almost identical.", &ck.same_3_4),
        (
            "4. The ideal Φ_x has the smallest magnitude of the four outputs.",
            &ck.phi_x_smallest,
        ),
    ];
    for (claim, c) in claims {
        match c {
            Some(c) => {
                let _ = writeln!(md, "- {claim} **{}**: {}.", c.verdict.word(), c.text);
            }
            None => {
                let _ = writeln!(md, "- {claim} Not checked: the runs it needs are missing.");
            }
        }
    }
    let _ = writeln!(md, "\n## Figures\n");
    for f in figures {
        let rel = |p: &Path| {
            p.strip_prefix(out_dir)
                .unwrap_or(p)
                .to_string_lossy()
                .replace('\\', "/")
        };
        let _ = writeln!(md, "### {}\n", f.name);
        let _ = writeln!(md, "![{}]({})\n", f.name, rel(&f.png));
        let _ = writeln!(md, "{} ([SVG]({}))\n", f.caption, rel(&f.svg));
        let _ = writeln!(md, "**Against the paper:** {}\n", f.verdict);
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_cuts_lines_at_the_box() {
        let pts = [(0.0, 0.0), (1.0, 10.0), (2.0, 0.0), (3.0, 0.5)];
        let runs = clip_polyline(&pts, (0.0, 3.0), (-1.0, 1.0), false);
        for r in &runs {
            for p in r {
                assert!(p.1 <= 1.0 + 1e-12 && p.1 >= -1.0 - 1e-12, "{runs:?}");
            }
        }
        assert_eq!(runs.len(), 2, "{runs:?}");
    }
}
