//! How a controller's line looks in figures, as plain data: a colour, a dash and a marker. Every
//! controller's differ in all three, so that greyscale prints stay readable.

/// The dash pattern of a line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dash {
    /// A solid line.
    Solid,
    /// Long dashes.
    Long,
    /// Short dashes.
    Short,
    /// Dots.
    Dot,
}

/// The marker drawn along a line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mark {
    /// None.
    None,
    /// An open circle.
    Circle,
    /// An open triangle.
    Triangle,
    /// An open square.
    Square,
    /// An open diamond.
    Diamond,
    /// A ×.
    Cross,
    /// A +.
    Plus,
    /// A star.
    Star,
    /// A filled disc.
    Disc,
    /// An open triangle, point down.
    TriangleDown,
    /// An open hexagon.
    Hexagon,
    /// A filled square.
    FilledSquare,
    /// A filled diamond.
    FilledDiamond,
}

/// A controller's pen: colour (RGB), dash and marker.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pen {
    /// Red, green, blue.
    pub rgb: [u8; 3],
    /// Dash pattern.
    pub dash: Dash,
    /// Marker.
    pub mark: Mark,
}

impl Pen {
    /// A pen of this colour, dash and marker.
    pub const fn new(rgb: [u8; 3], dash: Dash, mark: Mark) -> Self {
        Self { rgb, dash, mark }
    }
}

/// Pens for controllers that bring none, handed out in registration order: colours and markers
/// that no built-in uses, then the same colours with other dashes.
pub(super) const SPARE: [Pen; 6] = [
    Pen::new([117, 112, 179], Dash::Solid, Mark::Disc),
    Pen::new([166, 86, 40], Dash::Long, Mark::Disc),
    Pen::new([27, 158, 119], Dash::Dot, Mark::Disc),
    Pen::new([231, 41, 138], Dash::Short, Mark::Disc),
    Pen::new([102, 166, 30], Dash::Solid, Mark::None),
    Pen::new([60, 60, 160], Dash::Long, Mark::None),
];

/// The `i`-th spare pen (cycling through the dashes once the colours are used up).
pub(super) fn spare(i: usize) -> Pen {
    let p = SPARE[i % SPARE.len()];
    let dashes = [Dash::Solid, Dash::Long, Dash::Short, Dash::Dot];
    Pen {
        dash: dashes[(i / SPARE.len() + dashes.iter().position(|d| *d == p.dash).unwrap_or(0)) % 4],
        ..p
    }
}
