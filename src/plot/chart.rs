//! Shared pieces of the pictures: a colour palette that stays readable when
//! printed in grey, sizes, and the chart parts several pictures draw alike
//! (the legend box, a mean ± sd curve, a CDF panel, a bound's dashed line
//! and the map of an arena).

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::RGBColor;

/// A chart with linear x and y axes.
pub type Chart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// What a drawing call on an SVG chart fails with.
pub type DrawResult<T> = std::result::Result<T, DrawingAreaErrorKind<std::io::Error>>;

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

/// The legend of a chart's labelled series: a box at `position` with a
/// black border, over white at opacity `opacity`.
pub fn legend<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    position: SeriesLabelPosition,
    opacity: f64,
) -> DrawResult<()> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(opacity))
        .border_style(BLACK)
        .draw()
}

/// A legend key: a horizontal line `len` px long in `style`.
pub fn key(
    style: ShapeStyle,
    len: i32,
) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> + 'static {
    move |(x, y)| PathElement::new(vec![(x, y), (x + len, y)], style)
}

/// A curve of (x, mean, sd) points: a faint band from mean − sd to mean + sd
/// (a non-finite sd counts as 0) and the mean as a line labelled `label`
/// with a `key_len` px key, both in `col`; `tf` maps every y (a log axis);
/// points whose mean is not finite are left out.
pub fn mean_sd_curve<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    points: &[(f64, f64, f64)],
    col: RGBColor,
    label: impl Into<String>,
    key_len: i32,
    tf: impl Fn(f64) -> f64,
) -> DrawResult<()> {
    let pts: Vec<(f64, f64, f64)> = points.iter().copied().filter(|q| q.1.is_finite()).collect();
    let sd = |s: f64| if s.is_finite() { s } else { 0.0 };
    if pts.len() > 1 {
        let mut band: Vec<(f64, f64)> = pts.iter().map(|&(x, m, s)| (x, tf(m + sd(s)))).collect();
        band.extend(pts.iter().rev().map(|&(x, m, s)| (x, tf(m - sd(s)))));
        chart.draw_series(std::iter::once(Polygon::new(band, col.mix(0.08))))?;
    }
    chart
        .draw_series(LineSeries::new(
            pts.iter().map(|&(x, m, _)| (x, tf(m))),
            col.stroke_width(2),
        ))?
        .label(label)
        .legend(key(col.stroke_width(2), key_len));
    Ok(())
}

/// The panel of a CDF plot of block maxima on `root`: `title` in a
/// `font`-px caption, z from `x0` to `x1` across, P(max ≤ z) from 0 to 1
/// up.
pub fn cdf_chart<'a, 'b: 'a>(
    root: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    title: String,
    font: i32,
    x0: f64,
    x1: f64,
) -> DrawResult<Chart<'a, 'b>> {
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", font))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, 0.0..1.0)?;
    chart
        .configure_mesh()
        .x_desc("z")
        .y_desc("P(max ≤ z)")
        .draw()?;
    Ok(chart)
}

/// The map of a `w` × `h` arena centred on the origin on `root`: `title`
/// in a 16-px caption, x and y in metres, no light grid lines.
pub fn arena_chart<'a, 'b: 'a>(
    root: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    title: String,
    w: f64,
    h: f64,
) -> DrawResult<Chart<'a, 'b>> {
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(-w / 2.0..w / 2.0, -h / 2.0..h / 2.0)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    Ok(chart)
}

/// A bound z = `b` on a CDF panel: a dashed vertical line across it in
/// `style`, labelled `label`.
pub fn bound_line<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    b: f64,
    style: ShapeStyle,
    label: String,
) -> DrawResult<()> {
    chart
        .draw_series(DashedLineSeries::new(vec![(b, 0.0), (b, 1.0)], 6, 4, style))?
        .label(label)
        .legend(key(style, 20));
    Ok(())
}
