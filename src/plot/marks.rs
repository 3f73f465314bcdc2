//! The plotters elements the charts are drawn with: marker and legend glyphs, and strokes in a
//! pen's dash pattern, each drawn straight on the backend.

use super::chart::LEGEND_GLYPH;
use super::style::{Dash, Mark, Pen};
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters_backend::{BackendCoord, DrawingErrorKind};

/// A marker or legend glyph, drawn straight on the backend at the mapped point.
pub(super) struct Glyph<C> {
    pub(super) at: C,
    pub(super) pen: Pen,
    /// Draw a short sample of the line (legend) rather than only the marker.
    pub(super) legend: bool,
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
        Mark::TriangleDown => {
            let v = closed(&[(0, r), (r, -r * 4 / 5), (-r, -r * 4 / 5)]);
            b.fill_polygon(v[..3].to_vec(), &fill)?;
            b.draw_path(v, &ink)
        }
        Mark::Hexagon => {
            let (h, w) = (r / 2, r * 7 / 8);
            let v = closed(&[(0, -r), (w, -h), (w, h), (0, r), (-w, h), (-w, -h)]);
            b.fill_polygon(v[..6].to_vec(), &fill)?;
            b.draw_path(v, &ink)
        }
        Mark::FilledSquare => {
            let q = r * 8 / 10;
            b.draw_rect((c.0 - q, c.1 - q), (c.0 + q, c.1 + q), &ink.filled(), true)
        }
        Mark::FilledDiamond => {
            let v = closed(&[(0, -r), (r, 0), (0, r), (-r, 0)]);
            b.fill_polygon(v[..4].to_vec(), &ink.filled())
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
    pub(super) pts: Vec<(f64, f64)>,
    pub(super) pen: Pen,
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
