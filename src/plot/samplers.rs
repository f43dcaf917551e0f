//! Pictures of the sampler study ([`crate::algo::compare::samplers`]): the
//! convergence traces (the thesis's Figs. 5.1b and 5.3: the chains' mean cost
//! per coordinate against the step, one line per method, the best cost found
//! dashed) and the cost landscape of a one-dimensional system (Fig. 5.2,
//! right; Fig. 5.1a, left).

use super::chart::colour;
use crate::algo::compare::samplers::{Trace, kernel_name};
use crate::error::{Error, Result};
use plotters::prelude::*;

/// The traces as an SVG document.
pub fn traces_svg(title: &str, traces: &[Trace]) -> Result<String> {
    let pts = traces.iter().flat_map(|t| t.points.iter());
    let (mut y0, mut y1, mut x1) = (f64::INFINITY, f64::NEG_INFINITY, 1.0f64);
    for p in pts {
        for v in [p.mean, p.best] {
            if v.is_finite() {
                y0 = y0.min(v);
                y1 = y1.max(v);
            }
        }
        x1 = x1.max(p.step as f64);
    }
    if !(y0.is_finite() && y1 > y0) {
        (y0, y1) = (y0.min(0.0), y0.max(0.0) + 1.0);
    }
    let pad = 0.05 * (y1 - y0);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (820, 520)).into_drawing_area();
        let e = |e: &dyn std::fmt::Display| Error::runtime(format!("plot: {e}"));
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..x1, (y0 - pad)..(y1 + pad))
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("step")
            .y_desc("cost per coordinate J/dim")
            .draw()
            .map_err(|x| e(&x))?;
        for (k, t) in traces.iter().enumerate() {
            let col = colour(k);
            chart
                .draw_series(LineSeries::new(
                    t.points.iter().map(|p| (p.step as f64, p.mean)),
                    col.stroke_width(2),
                ))
                .map_err(|x| e(&x))?
                .label(format!(
                    "{}: mean over chains (ε = {:.2e})",
                    kernel_name(t.kernel),
                    t.step_size
                ))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                });
            chart
                .draw_series(DashedLineSeries::new(
                    t.points.iter().map(|p| (p.step as f64, p.best)),
                    5,
                    4,
                    col.stroke_width(1),
                ))
                .map_err(|x| e(&x))?
                .label(format!("{}: best found", kernel_name(t.kernel)))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(1))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
    }
    Ok(out)
}

/// The landscape J(θ) of a one-dimensional system as an SVG document, with
/// the start of the chains marked; `degrees` draws θ in degrees.
pub fn landscape_svg(
    title: &str,
    points: &[(f64, f64)],
    start: f64,
    degrees: bool,
) -> Result<String> {
    let tx = |x: f64| if degrees { x.to_degrees() } else { x };
    let (x0, x1) = (tx(points[0].0), tx(points[points.len() - 1].0));
    let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
    for &(_, y) in points {
        if y.is_finite() {
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if y1.partial_cmp(&y0) != Some(std::cmp::Ordering::Greater) {
        y1 = y0 + 1.0;
    }
    let pad = 0.05 * (y1 - y0);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (720, 440)).into_drawing_area();
        let e = |e: &dyn std::fmt::Display| Error::runtime(format!("plot: {e}"));
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc(if degrees { "θ (degrees)" } else { "θ" })
            .y_desc("cost J(θ)")
            .draw()
            .map_err(|x| e(&x))?;
        // Break the line at jumps so a discontinuity is not drawn as a slope.
        let mut segment: Vec<(f64, f64)> = Vec::new();
        let span = y1 - y0;
        for w in points.windows(2) {
            segment.push((tx(w[0].0), w[0].1));
            if (w[1].1 - w[0].1).abs() > 0.2 * span {
                chart
                    .draw_series(LineSeries::new(
                        std::mem::take(&mut segment),
                        colour(0).stroke_width(2),
                    ))
                    .map_err(|x| e(&x))?;
            }
        }
        if let Some(&(x, y)) = points.last() {
            segment.push((tx(x), y));
        }
        chart
            .draw_series(LineSeries::new(segment, colour(0).stroke_width(2)))
            .map_err(|x| e(&x))?;
        let s = tx(start);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(s, y0 - pad), (s, y1 + pad)],
                5,
                4,
                colour(1).stroke_width(1),
            ))
            .map_err(|x| e(&x))?
            .label("start of the chains")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour(1).stroke_width(1))
            });
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
    }
    Ok(out)
}
