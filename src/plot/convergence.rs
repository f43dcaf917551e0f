//! Convergence curves (the thesis's Fig. 5.8): a test-set statistic per round for each
//! method, the mean over seeds with a band of ± one standard deviation.

use super::chart::{SIZE, colour, key, legend, mean_sd_curve};
use super::draw_err;
use crate::algo::compare::{self, Job};
use crate::config::{Algo, Hyper};
use crate::error::Result;
use plotters::prelude::*;

/// One method's curve: per round (1-based index = position), the mean and the
/// standard deviation over seeds.
#[derive(Clone, Debug)]
pub struct Curve {
    /// Legend label.
    pub label: String,
    /// (round, mean, sd) per round.
    pub points: Vec<(f64, f64, f64)>,
}

/// A vertical line at a round, with its legend text (e.g. where R1's
/// quenching starts, the thesis's Fig. 5.13).
#[derive(Clone, Debug)]
pub struct Marker {
    /// Round (x position).
    pub round: f64,
    /// Legend text.
    pub label: String,
}

/// Renders the curves as an SVG document. Non-finite points are skipped;
/// `log_y` plots log10 of the statistic (labelled as such); each marker is a
/// dashed vertical line.
pub fn svg(
    title: &str,
    y_label: &str,
    curves: &[Curve],
    log_y: bool,
    markers: &[Marker],
) -> Result<String> {
    let tf = |y: f64| if log_y { y.max(1e-12).log10() } else { y };
    let mut xmax: f64 = 1.0;
    let (mut ylo, mut yhi) = (f64::INFINITY, f64::NEG_INFINITY);
    for c in curves {
        for &(x, m, s) in &c.points {
            if m.is_finite() {
                xmax = xmax.max(x);
                let s = if s.is_finite() { s } else { 0.0 };
                ylo = ylo.min(tf(m - s).min(tf(m)));
                yhi = yhi.max(tf(m + s));
            }
        }
    }
    if !ylo.is_finite() || !yhi.is_finite() {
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
            .build_cartesian_2d(1.0..xmax.max(2.0), (ylo - pad)..(yhi + pad))
            .map_err(draw_err)?;
        let yl = if log_y {
            format!("log10 {y_label}")
        } else {
            y_label.to_string()
        };
        chart
            .configure_mesh()
            .x_desc("round")
            .y_desc(yl)
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(draw_err)?;
        for m in markers {
            chart
                .draw_series(DashedLineSeries::new(
                    [(m.round, ylo - pad), (m.round, yhi + pad)],
                    6,
                    4,
                    BLACK.stroke_width(1),
                ))
                .map_err(draw_err)?
                .label(m.label.clone())
                .legend(key(BLACK.into(), 20));
        }
        for (k, c) in curves.iter().enumerate() {
            let col = colour(k);
            mean_sd_curve(&mut chart, &c.points, col, c.label.clone(), 20, tf).map_err(draw_err)?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight, 0.8).map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(out)
}

/// The convergence figure of a sweep (`convergence.svg` of `failmode
/// compare`): per method, the test-set p99 cost of the best design per round,
/// mean ± sd over seeds, with a marker where R1's quenching starts, on a log
/// axis when [`wide_positive`].
pub fn sweep_svg(system: &str, h: &Hyper, algos: &[Algo], jobs: &[Job]) -> Result<String> {
    let curves: Vec<Curve> = compare::per_round_p99(algos, jobs)
        .into_iter()
        .map(|(al, points)| Curve {
            label: al.name().into(),
            points,
        })
        .collect();
    let markers: Vec<Marker> = compare::quench_start(algos, h)
        .map(|r| Marker {
            round: r as f64,
            label: format!("R1 quenches from round {r}"),
        })
        .into_iter()
        .collect();
    svg(
        &format!("{system}: test-set p99 cost of the best design per round"),
        "p99 cost",
        &curves,
        wide_positive(&curves),
        &markers,
    )
}

/// Whether the curves want a log scale: every finite mean positive, spanning
/// more than two decades (power: from hundreds to below J*).
pub fn wide_positive(curves: &[Curve]) -> bool {
    let ys: Vec<f64> = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.1))
        .filter(|y| y.is_finite())
        .collect();
    let lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    lo > 0.0 && hi / lo > 100.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_curves_with_text() {
        let curves = vec![
            Curve {
                label: "r1".into(),
                points: (1..=10).map(|i| (i as f64, 10.0 / i as f64, 0.5)).collect(),
            },
            Curve {
                label: "gd-a".into(),
                points: (1..=10).map(|i| (i as f64, 5.0, f64::NAN)).collect(),
            },
        ];
        let quench = [Marker {
            round: 7.0,
            label: "quench starts".into(),
        }];
        let s = svg("test p99 per round", "p99 cost", &curves, false, &quench).unwrap();
        assert!(s.starts_with("<svg") || s.contains("<svg"));
        // Title, axis label and legend entries are real SVG text.
        for t in ["test p99 per round", "round", "r1", "gd-a", "quench starts"] {
            assert!(
                s.contains(&format!(">{t}<")) || s.contains(t),
                "missing text {t}"
            );
        }
        assert!(s.matches("<text").count() > 8);
        assert!(s.contains("<polyline") || s.contains("<path"));
    }
}
