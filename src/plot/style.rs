//! How lines look: each controller's pen (colour, dash and marker all differ, so greyscale prints
//! stay readable) and the fixed colours.

use crate::registry::ControllerSpec;
use plotters::prelude::*;

pub(super) use crate::registry::{Dash, Mark};

#[derive(Clone, Copy, Debug)]
pub(super) struct Pen {
    pub(super) color: RGBColor,
    pub(super) width: u32,
    pub(super) dash: Dash,
    pub(super) mark: Mark,
    /// Marker radius, in px.
    pub(super) size: i32,
    /// False for a series drawn as markers only.
    pub(super) line: bool,
}

impl Pen {
    pub(super) const fn line(color: RGBColor, width: u32, dash: Dash) -> Self {
        Self {
            color,
            width,
            dash,
            mark: Mark::None,
            size: 6,
            line: true,
        }
    }

    pub(super) const fn marks(color: RGBColor, mark: Mark, size: i32) -> Self {
        Self {
            color,
            width: 2,
            dash: Dash::Solid,
            mark,
            size,
            line: false,
        }
    }

    pub(super) const fn with_mark(self, mark: Mark) -> Self {
        Self { mark, ..self }
    }

    pub(super) fn style(&self) -> ShapeStyle {
        ShapeStyle {
            color: self.color.to_rgba(),
            filled: false,
            stroke_width: self.width,
        }
    }
}

pub(super) const INK: RGBColor = RGBColor(0, 0, 0);
pub(super) const DESIRED: RGBColor = RGBColor(175, 175, 175);
pub(super) const GRID: RGBColor = RGBColor(232, 232, 232);

/// A controller's pen, from its spec: colour, dash and marker all differ between controllers,
/// so greyscale prints stay readable.
pub(super) fn controller_pen(c: &ControllerSpec) -> Pen {
    let p = c.pen();
    Pen::line(RGBColor(p.rgb[0], p.rgb[1], p.rgb[2]), 2, p.dash).with_mark(p.mark)
}
