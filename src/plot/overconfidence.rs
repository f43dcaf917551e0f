//! Is a method overconfident? (the thesis's Fig. 5.11, section 5.4.1): for
//! each run, the distribution of its chosen design's costs on a large i.i.d.
//! test set from the prior, as a box, with the smallest, mean and largest
//! cost of the failures the method predicted against that design as red
//! markers (▲, –, ▼), the way the thesis draws them. A largest predicted
//! failure far below the box's tail means the method did not find the
//! failures that actually happen; one at or above the tail knows its
//! design's worst cases.
//!
//! Runs are grouped by method, one box per seed. Boxes span the quartiles
//! with a line at the median; whiskers reach the 1st and 99th percentiles,
//! and a cross marks the largest finite test cost. The failure threshold J*
//! is a dashed line. With all costs positive and spanning more than two
//! decades the axis is log10.

use super::chart::{FAILURE, SIZE, colour, legend};
use super::draw_err;
use crate::algo::compare::stress::Overconfidence;
use crate::error::Result;
use plotters::prelude::*;

/// One run's column of the figure.
#[derive(Clone, Debug)]
pub struct Column {
    /// The run's method: columns of one method form a group, labelled with it.
    pub group: String,
    /// Test-set cost quantiles: p1, p25, p50, p75, p99 and the largest
    /// finite cost ([`crate::algo::compare::stress::box_quantiles`]).
    pub quantiles: [f64; 6],
    /// Smallest, mean and largest predicted failure cost
    /// ([`crate::algo::compare::stress::predicted_range`]).
    pub predicted: [f64; 3],
}

/// The figure's columns of a sweep's stress data, one per run, methods in
/// the order asked and seeds in order within each.
pub fn columns(st: &Overconfidence) -> Vec<Column> {
    st.runs
        .iter()
        .map(|r| Column {
            group: r.algo.name().into(),
            quantiles: r.quantiles,
            predicted: r.predicted_range,
        })
        .collect()
}

/// x positions of the columns: consecutive columns of a group one apart, a
/// gap of one between groups; and each group's (label, centre).
fn layout(columns: &[Column]) -> (Vec<f64>, Vec<(String, f64)>, f64) {
    let mut xs = Vec::with_capacity(columns.len());
    let mut groups: Vec<(String, f64, f64)> = Vec::new();
    let mut x = 0.5;
    for (k, c) in columns.iter().enumerate() {
        if k > 0 && columns[k - 1].group != c.group {
            x += 1.0;
        }
        xs.push(x);
        match groups.last_mut() {
            Some(g) if g.0 == c.group => g.2 = x,
            _ => groups.push((c.group.clone(), x, x)),
        }
        x += 1.0;
    }
    let centres = groups
        .into_iter()
        .map(|(l, a, b)| (l, 0.5 * (a + b)))
        .collect();
    (xs, centres, (x - 0.5).max(1.0))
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
    let (xs, groups, width) = layout(columns);
    let mut out = String::new();
    {
        let size = (SIZE.0.max(40 * columns.len() as u32 + 160), SIZE.1);
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..width, ylo..yhi)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_desc(if log_y { "log10 cost" } else { "cost" })
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(draw_err)?;
        chart
            .draw_series(groups.iter().map(|(label, x)| {
                Text::new(
                    label.clone(),
                    (*x, ylo),
                    ("sans-serif", 15).into_font().color(&BLACK).pos(
                        plotters::style::text_anchor::Pos::new(
                            plotters::style::text_anchor::HPos::Center,
                            plotters::style::text_anchor::VPos::Top,
                        ),
                    ),
                )
            }))
            .map_err(draw_err)?;
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, clamp(threshold)), (width, clamp(threshold))],
                6,
                4,
                FAILURE.stroke_width(1),
            ))
            .map_err(draw_err)?
            .label(format!("J* = {threshold}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], FAILURE));
        let group_index = |g: &str| groups.iter().position(|(l, _)| l == g).unwrap_or(0);
        for (c, &x) in columns.iter().zip(&xs) {
            let col = colour(group_index(&c.group));
            let [p1, p25, p50, p75, p99, max] = c.quantiles.map(clamp);
            let w = 0.3;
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
            // The predicted failures: ▲ smallest, – mean, ▼ largest.
            let [pmin, pmean, pmax] = c.predicted;
            if pmin.is_finite() {
                let style = FAILURE.filled();
                chart
                    .draw_series([
                        EmptyElement::at((x, clamp(pmin)))
                            + Polygon::new(vec![(-5, 4), (5, 4), (0, -5)], style),
                        EmptyElement::at((x, clamp(pmax)))
                            + Polygon::new(vec![(-5, -4), (5, -4), (0, 5)], style),
                    ])
                    .map_err(draw_err)?;
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(x - w, clamp(pmean)), (x + w, clamp(pmean))],
                        FAILURE.stroke_width(3),
                    )))
                    .map_err(draw_err)?;
            }
        }
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(draw_err)?
            .label("predicted failures: ▲ smallest, – mean, ▼ largest cost")
            .legend(|(x, y)| {
                EmptyElement::at((x + 10, y))
                    + Polygon::new(vec![(-5, -4), (5, -4), (0, 5)], FAILURE.filled())
            });
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(draw_err)?
            .label("test costs, one box per seed: p25–p75, whiskers p1–p99, × max")
            .legend(|(x, y)| {
                Rectangle::new([(x, y - 5), (x + 20, y + 5)], colour(0).mix(0.25).filled())
            });
        legend(&mut chart, SeriesLabelPosition::UpperRight, 0.85).map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_every_method_and_marker() {
        let cols: Vec<Column> = ["r1", "r1", "gd-r"]
            .iter()
            .map(|l| Column {
                group: l.to_string(),
                quantiles: [0.8, 0.9, 1.0, 2.0, 30.0, 100.0],
                predicted: [0.9, 3.0, 7.0],
            })
            .collect();
        let s = svg(
            "power-14: predicted failures vs 10^6 test samples",
            &cols,
            4.0,
        )
        .unwrap();
        assert!(s.contains("<svg"));
        for t in ["r1", "gd-r", "J* = 4", "log10 cost", "▲ smallest"] {
            assert!(s.contains(t), "missing text {t}");
        }
        // Two triangles per run plus the legend's.
        assert!(s.matches("<polygon").count() > 2 * 3, "{s}");
    }

    #[test]
    fn a_group_is_its_consecutive_runs_with_a_gap_between_groups() {
        let c = |g: &str| Column {
            group: g.into(),
            quantiles: [1.0; 6],
            predicted: [1.0; 3],
        };
        let (xs, groups, width) = layout(&[c("r1"), c("r1"), c("r0")]);
        assert_eq!(xs, vec![0.5, 1.5, 3.5]);
        assert_eq!(
            groups,
            vec![("r1".to_string(), 1.0), ("r0".to_string(), 3.5)]
        );
        assert_eq!(width, 4.0);
    }
}
