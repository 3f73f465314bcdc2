//! How lines look: each controller's pen (colour, dash and marker all differ, so greyscale prints
//! stay readable) and the fixed colours.

use crate::control::Scheme;
use crate::scenario::Scenario;
use plotters::prelude::*;

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Dash {
    Solid,
    Long,
    Short,
    Dot,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Mark {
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

/// Each controller's pen: colour, dash and marker all differ, so greyscale prints stay readable.
pub(super) fn scheme_pen(s: Scheme) -> Pen {
    match s {
        Scheme::Ct => Pen::line(INK, 2, Dash::Solid),
        Scheme::Tau => Pen::line(RGBColor(0, 114, 178), 2, Dash::Long).with_mark(Mark::Circle),
        Scheme::Force => Pen::line(RGBColor(213, 94, 0), 2, Dash::Solid).with_mark(Mark::Triangle),
        Scheme::U => Pen::line(RGBColor(0, 158, 115), 2, Dash::Short).with_mark(Mark::Square),
        Scheme::Xd => Pen::line(RGBColor(204, 121, 167), 2, Dash::Solid).with_mark(Mark::Cross),
        Scheme::Oracle => Pen::line(RGBColor(110, 110, 110), 2, Dash::Dot).with_mark(Mark::Diamond),
        Scheme::Adaptive => Pen::line(RGBColor(230, 159, 0), 2, Dash::Long).with_mark(Mark::Plus),
        Scheme::Lewis => Pen::line(RGBColor(86, 180, 233), 2, Dash::Short).with_mark(Mark::Star),
    }
}

/// The legend text of each controller, with the model error of the scenario that was run.
pub(super) fn scheme_label(s: Scheme, sc: &Scenario) -> String {
    match s {
        Scheme::Ct => format!("ct: computed torque, {}", sc.describe_model_error()),
        Scheme::Tau => "tau: scheme 1, Φ at the torque".into(),
        Scheme::Force => "force: scheme 2, Φ at the force".into(),
        Scheme::U => "u: scheme 3, Φ at U".into(),
        Scheme::Xd => "xd: scheme 4, Φ at X_d".into(),
        Scheme::Oracle => "oracle: computed torque, exact model".into(),
        Scheme::Adaptive => "adaptive: Slotine–Li adaptive computed torque, joint space".into(),
        Scheme::Lewis => "lewis: Lewis et al.'s NN controller, e-modification".into(),
    }
}

/// The file stem and title of each controller's tracking figure: the paper's Figs. 4–5, and one
/// beyond the paper for each baseline from the field.
pub(super) fn tracking_figure(s: Scheme) -> Option<(&'static str, &'static str)> {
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
        Scheme::Adaptive => Some((
            "extra_adaptive",
            "Beyond the paper: Slotine–Li adaptive computed torque (adaptive)",
        )),
        Scheme::Lewis => Some((
            "extra_lewis",
            "Beyond the paper: Lewis et al.'s NN controller (lewis)",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_controller_has_its_own_colour_and_marker() {
        // On the one-axis figures (‖E‖ of every controller) each line must be told apart, in
        // colour and in greyscale (by its marker).
        for (i, a) in Scheme::ALL.iter().enumerate() {
            for b in &Scheme::ALL[i + 1..] {
                let (pa, pb) = (scheme_pen(*a), scheme_pen(*b));
                assert_ne!(pa.color, pb.color, "{a} and {b} share a colour");
                assert_ne!(pa.mark, pb.mark, "{a} and {b} share a marker");
            }
        }
    }
}
