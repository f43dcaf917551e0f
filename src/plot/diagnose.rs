//! Pictures of a diagnosis run (thesis chapter 6): training curves (the loss
//! and the held-out value per step, one line per seed) and the label grid of
//! Fig. 6.2 (the learned density q(x | c) of a 2-D problem at the nominal
//! label, at each subset's label and at the calibrated label, with the
//! training anomalies marked).

use super::chart::{SIZE, colour};
use super::draw_err;
use crate::error::Result;
use plotters::prelude::*;

/// One line: legend text and (step, value) points (non-finite ones skipped).
pub type Series = (String, Vec<(f64, f64)>);

/// Lines against the step.
pub fn curves_svg(title: &str, y_label: &str, series: &[Series]) -> Result<String> {
    let (mut xhi, mut ylo, mut yhi) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for (_, pts) in series {
        for &(x, y) in pts.iter().filter(|p| p.1.is_finite()) {
            xhi = xhi.max(x);
            ylo = ylo.min(y);
            yhi = yhi.max(y);
        }
    }
    if !ylo.is_finite() {
        (ylo, yhi) = (0.0, 1.0);
    }
    if yhi - ylo < 1e-9 {
        yhi = ylo + 1.0;
    }
    let pad = 0.05 * (yhi - ylo);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..xhi, (ylo - pad)..(yhi + pad))
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc("step")
            .y_desc(y_label)
            .draw()
            .map_err(draw_err)?;
        for (i, (name, pts)) in series.iter().enumerate() {
            let c = colour(i);
            chart
                .draw_series(LineSeries::new(
                    pts.iter().copied().filter(|p| p.1.is_finite()),
                    c.stroke_width(2),
                ))
                .map_err(draw_err)?
                .label(name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(out)
}

/// One panel of the label grid: its title and q(x | c) on an n × n grid
/// over `extent` (row-major, x₁ rows from the bottom, x₀ columns).
pub struct Panel {
    /// Title (the label).
    pub title: String,
    /// Density values.
    pub density: Vec<f64>,
}

/// The label grid: panels side by side in rows of `columns`, each a heat map
/// of the density (white 0 to dark blue at the panel's maximum), with
/// `points` marked.
pub fn label_grid_svg(
    panels: &[Panel],
    n: usize,
    extent: (f64, f64, f64, f64),
    points: &[[f64; 2]],
    columns: usize,
) -> Result<String> {
    let cols = columns.max(1).min(panels.len().max(1));
    let rows = panels.len().div_ceil(cols).max(1);
    let cell = 260u32;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (cell * cols as u32, cell * rows as u32))
            .into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let areas = root.split_evenly((rows, cols));
        let (x0, x1, y0, y1) = extent;
        let (dx, dy) = ((x1 - x0) / n as f64, (y1 - y0) / n as f64);
        for (p, area) in panels.iter().zip(areas.iter()) {
            let mut chart = ChartBuilder::on(area)
                .caption(&p.title, ("sans-serif", 16))
                .margin(6)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(draw_err)?;
            let mx = p.density.iter().cloned().fold(0.0, f64::max).max(1e-300);
            chart
                .draw_series((0..n * n).map(|q| {
                    let (i, j) = (q % n, q / n);
                    let v = (p.density[q] / mx).clamp(0.0, 1.0);
                    let shade = RGBColor(
                        (255.0 * (1.0 - 0.9 * v)) as u8,
                        (255.0 * (1.0 - 0.7 * v)) as u8,
                        (255.0 * (1.0 - 0.3 * v)) as u8,
                    );
                    let xa = x0 + dx * i as f64;
                    let ya = y0 + dy * j as f64;
                    Rectangle::new([(xa, ya), (xa + dx, ya + dy)], shade.filled())
                }))
                .map_err(draw_err)?;
            chart
                .draw_series(
                    points
                        .iter()
                        .map(|q| Circle::new((q[0], q[1]), 2, colour(1).filled())),
                )
                .map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    Ok(out)
}
