//! Is a method overconfident? (the thesis's Fig. 5.11, section 5.4.1): for each
//! method, the costs of the failures it predicted against its chosen design,
//! drawn as dots beside a box plot of that design's costs on a large i.i.d.
//! test set from the prior. Predicted failures far below the test set's tail
//! mean the method did not find the failures that actually happen; a
//! method whose predictions sit at or above the tail knows its design's
//! worst cases.
//!
//! Boxes span the quartiles with a line at the median; whiskers reach the 1st
//! and 99th percentiles, and a cross marks the largest finite test cost. The
//! failure threshold J* is a dashed line. With all costs positive and spanning
//! more than two decades the axis is log10.

use super::chart::{FAILURE, SIZE, colour};
use super::draw_err;
use crate::algo::compare::stress::Overconfidence;
use crate::error::Result;
use plotters::prelude::*;

/// One method's column of the figure.
#[derive(Clone, Debug)]
pub struct Column {
    /// Method label (x axis).
    pub label: String,
    /// Test-set cost quantiles: p1, p25, p50, p75, p99 and the largest
    /// finite cost ([`crate::algo::compare::stress::box_quantiles`]).
    pub quantiles: [f64; 6],
    /// Costs of the predicted failures against the chosen design (any number).
    pub predicted: Vec<f64>,
}

/// The figure's columns of a sweep's stress data, one per method.
pub fn columns(st: &Overconfidence) -> Vec<Column> {
    st.methods
        .iter()
        .map(|m| Column {
            label: m.algo.name().into(),
            quantiles: m.quantiles,
            predicted: m.predicted.clone(),
        })
        .collect()
}

/// Renders the figure as an SVG document.
pub fn svg(title: &str, columns: &[Column], threshold: f64) -> Result<String> {
    let finite: Vec<f64> = columns
        .iter()
        .flat_map(|c| c.quantiles.iter().chain(c.predicted.iter()).copied())
        .chain(std::iter::once(threshold))
        .filter(|v| v.is_finite())
        .collect();
    let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let log_y = lo > 0.0 && hi / lo > 100.0;
    let tf = move |y: f64| if log_y { y.log10() } else { y };
    let (mut ylo, mut yhi) = if finite.is_empty() {
        (0.0, 1.0)
    } else {
        (tf(lo), tf(hi))
    };
    if yhi - ylo < 1e-9 {
        yhi = ylo + 1.0;
    }
    let pad = 0.06 * (yhi - ylo);
    (ylo, yhi) = (ylo - pad, yhi + pad);
    // A non-finite value is drawn at the top edge of the chart.
    let clamp = move |y: f64| {
        if y.is_finite() {
            tf(y).clamp(ylo, yhi)
        } else {
            yhi
        }
    };
    let n = columns.len().max(1) as f64;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..n, ylo..yhi)
            .map_err(draw_err)?;
        let labels: Vec<String> = columns.iter().map(|c| c.label.clone()).collect();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(columns.len().max(1) * 2 + 1)
            .x_label_formatter(&|x| {
                let k = (x - 0.5).round();
                if (x - 0.5 - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < labels.len() {
                    labels[k as usize].clone()
                } else {
                    String::new()
                }
            })
            .y_desc(if log_y { "log10 cost" } else { "cost" })
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(draw_err)?;
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, clamp(threshold)), (n, clamp(threshold))],
                6,
                4,
                FAILURE.stroke_width(1),
            ))
            .map_err(draw_err)?
            .label(format!("J* = {threshold}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], FAILURE));
        for (k, c) in columns.iter().enumerate() {
            let col = colour(k);
            let x = k as f64 + 0.5;
            let [p1, p25, p50, p75, p99, max] = c.quantiles.map(clamp);
            let w = 0.18;
            chart
                .draw_series([
                    Rectangle::new([(x - w, p25), (x + w, p75)], col.mix(0.25).filled()),
                    Rectangle::new([(x - w, p25), (x + w, p75)], col.stroke_width(1)),
                ])
                .map_err(draw_err)?;
            chart
                .draw_series(
                    [
                        vec![(x - w, p50), (x + w, p50)],
                        vec![(x, p75), (x, p99)],
                        vec![(x, p25), (x, p1)],
                        vec![(x - w / 2.0, p99), (x + w / 2.0, p99)],
                        vec![(x - w / 2.0, p1), (x + w / 2.0, p1)],
                    ]
                    .into_iter()
                    .map(|pts| PathElement::new(pts, col.stroke_width(2))),
                )
                .map_err(draw_err)?;
            if c.quantiles[5].is_finite() {
                chart
                    .draw_series(std::iter::once(Cross::new((x, max), 4, col)))
                    .map_err(draw_err)?;
            }
            // Predicted failures to the right of the box, spread sideways by
            // their order so that equal costs stay visible.
            let m = c.predicted.len().max(1) as f64;
            chart
                .draw_series(c.predicted.iter().enumerate().map(|(i, &v)| {
                    let dx = w + 0.04 + 0.14 * (i as f64 + 0.5) / m;
                    Circle::new((x + dx, clamp(v)), 3, FAILURE.filled())
                }))
                .map_err(draw_err)?;
        }
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(draw_err)?
            .label("predicted failures (dots); test set: box p25–p75, whiskers p1–p99, × max")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, FAILURE.filled()));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_every_method_and_dot() {
        let cols: Vec<Column> = ["r1", "gd-r"]
            .iter()
            .map(|l| Column {
                label: l.to_string(),
                quantiles: [0.8, 0.9, 1.0, 2.0, 30.0, 100.0],
                predicted: vec![5.0, 7.0, f64::INFINITY],
            })
            .collect();
        let s = svg(
            "power-14: predicted failures vs 10^6 test samples",
            &cols,
            4.0,
        )
        .unwrap();
        assert!(s.contains("<svg"));
        for t in ["r1", "gd-r", "J* = 4", "log10 cost"] {
            assert!(s.contains(t), "missing text {t}");
        }
        // 2 columns × 3 dots plus the legend's dot.
        assert!(s.matches("<circle").count() >= 7);
    }
}
