//! The cost histogram of a stress test (`failmode stress`, the 10⁶-sample
//! test sets of the thesis's section 5.4.1): the finite costs of one design
//! over prior samples on a log-count axis, with the failure threshold J*.

use crate::error::{Error, Result};
use plotters::prelude::*;

/// An SVG histogram of the finite costs (log-count axis), with the threshold
/// as a red line; a log₁₀ cost axis when the costs are positive and span
/// more than two decades.
pub fn svg(costs: &[f64], threshold: f64, title: &str) -> Result<String> {
    let finite: Vec<f64> = costs.iter().copied().filter(|c| c.is_finite()).collect();
    let nonfinite = costs.len() - finite.len();
    let (mut lo, mut hi) = finite
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &c| (a.min(c), b.max(c)));
    if finite.is_empty() {
        (lo, hi) = (threshold - 1.0, threshold + 1.0);
    }
    let log_x = lo > 0.0 && hi / lo > 100.0;
    let tx = |c: f64| if log_x { c.log10() } else { c };
    let (mut a, mut b) = (tx(lo), tx(hi));
    if threshold.is_finite() && (!log_x || threshold > 0.0) {
        a = a.min(tx(threshold));
        b = b.max(tx(threshold));
    }
    if b - a < 1e-12 {
        a -= 0.5;
        b += 0.5;
    }
    let bins = 60;
    let w = (b - a) / bins as f64;
    let mut counts = vec![0u64; bins];
    for &c in &finite {
        let k = (((tx(c) - a) / w) as usize).min(bins - 1);
        counts[k] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 500)).into_drawing_area();
        let err = |e: String| Error::runtime(format!("drawing the histogram: {e}"));
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let xlabel = if log_x { "log10 cost J" } else { "cost J" };
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(a..b, (0.5f64..top * 2.0).log_scale())
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc(xlabel)
            .y_desc("samples per bin")
            .draw()
            .map_err(|e| err(e.to_string()))?;
        chart
            .draw_series(
                counts
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| **c > 0)
                    .map(|(k, &c)| {
                        let x0 = a + k as f64 * w;
                        Rectangle::new(
                            [(x0, 0.5), (x0 + w, c as f64)],
                            RGBColor(70, 110, 180).filled(),
                        )
                    }),
            )
            .map_err(|e| err(e.to_string()))?;
        if threshold.is_finite() && (!log_x || threshold > 0.0) {
            let t = tx(threshold);
            chart
                .draw_series(LineSeries::new(
                    vec![(t, 0.5), (t, top * 2.0)],
                    RED.stroke_width(2),
                ))
                .map_err(|e| err(e.to_string()))?
                .label(format!("threshold J* = {threshold}"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        }
        if nonfinite > 0 {
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{nonfinite} non-finite costs (not converged) not shown"),
                    (a + 0.02 * (b - a), top * 1.4),
                    ("sans-serif", 14),
                )))
                .map_err(|e| err(e.to_string()))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn has_bars_labels_and_threshold() {
        let costs: Vec<f64> = (0..1000)
            .map(|i| 1.0 + (i as f64 / 100.0).powi(3))
            .collect();
        let svg = svg(&costs, 4.0, "test").unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
        assert!(svg.contains("<text") && svg.contains("threshold J* = 4"));
        assert!(svg.matches("<rect").count() > 10);
    }
}
