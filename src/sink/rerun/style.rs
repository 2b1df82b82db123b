//! How series are drawn: a fixed colour per role, line widths, stepped or
//! not, shown or hidden until clicked.

use rerun::SeriesLines;

use super::paths::role;

/// Line style of one series (static `SeriesLines`).
#[derive(Debug, Clone)]
pub(super) struct Style {
    pub(super) name: String,
    pub(super) color: Option<[u8; 3]>,
    pub(super) width: f32,
    pub(super) step: bool,
    /// Drawn by default; hidden series stay in the legend, a click shows them.
    pub(super) visible: bool,
}

/// The `SeriesLines` of `RerunSink::line_style`, for callers that add to them.
pub(super) fn lines(name: &str, color: [u8; 3], width: f32) -> SeriesLines {
    SeriesLines::new().with_names([name]).with_colors([color]).with_widths([width])
}

/// Colours (Tableau 10), fixed per role so every view reads the same way.
pub(super) mod colour {
    pub const PV: [u8; 3] = [31, 119, 180];
    pub const SP: [u8; 3] = [44, 160, 44];
    pub const OP: [u8; 3] = [255, 127, 14];
    pub const MODE: [u8; 3] = [148, 103, 189];
    pub const TARGET: [u8; 3] = [127, 127, 127];
    pub const LIMIT: [u8; 3] = [214, 39, 40];
    pub const RANGE: [u8; 3] = [150, 150, 150];
    pub const ON: [u8; 3] = [23, 190, 207];
    pub const OFF: [u8; 3] = [110, 110, 110];
    pub const BAD: [u8; 3] = [214, 39, 40];
    pub const FLAT: [u8; 3] = [255, 127, 14];
}

/// The style of a tag shown in `role` (a [`role`] constant).
pub(super) fn role_style(role: &str, tag: &str) -> Style {
    let (color, width, step) = match role {
        // pv over a thinner sp, so a tight loop's pv stays visible.
        role::PV => (colour::PV, 2.0, false),
        role::SP => (colour::SP, 1.0, true),
        role::OP => (colour::OP, 1.5, false),
        role::MODE => (colour::MODE, 1.5, true),
        role::LP_TARGET => (colour::TARGET, 1.0, true),
        role::HIGH | role::LOW => (colour::LIMIT, 1.0, true),
        role::ON => (colour::ON, 1.5, true),
        _ => (colour::PV, 1.5, false),
    };
    Style { name: format!("{role} · {tag}"), color: Some(color), width, step, visible: true }
}

/// A constant's line: thin, stepped, in `color`.
pub(super) fn const_style(name: String, color: [u8; 3]) -> Style {
    Style { name, color: Some(color), width: 1.0, step: true, visible: true }
}
