//! Shared pieces of the pictures: a colour palette that stays readable when
//! printed in grey, and sizes.

use plotters::style::RGBColor;

/// Eight distinguishable colours (Okabe–Ito, with black for the eighth).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(240, 228, 66),
    RGBColor(0, 0, 0),
];

/// Colour `i` of the palette (cycling).
pub fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Red for failures and weak links.
pub const FAILURE: RGBColor = RGBColor(200, 30, 30);

/// Grey for context (arena, caught hiders, links).
pub const CONTEXT: RGBColor = RGBColor(150, 150, 150);

/// Width and height of a single chart, px.
pub const SIZE: (u32, u32) = (800, 560);
