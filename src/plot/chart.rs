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

/// The empirical CDF of `sorted` (ascending) as the corners of a step line
/// from (x0, 0) to (x1, 1), for drawing beside a fitted CDF.
pub fn ecdf_steps(sorted: &[f64], x0: f64, x1: f64) -> Vec<(f64, f64)> {
    let n = sorted.len() as f64;
    let mut steps = Vec::with_capacity(2 * sorted.len() + 2);
    steps.push((x0, 0.0));
    for (i, &z) in sorted.iter().enumerate() {
        steps.push((z, i as f64 / n));
        steps.push((z, (i + 1) as f64 / n));
    }
    steps.push((x1, 1.0));
    steps
}

/// `n + 1` evenly spaced points from `x0` to `x1`, where a smooth curve is
/// evaluated.
pub fn grid(x0: f64, x1: f64, n: usize) -> Vec<f64> {
    (0..=n)
        .map(|i| x0 + (x1 - x0) * i as f64 / n as f64)
        .collect()
}
