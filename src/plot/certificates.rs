//! Several designs' certificates on one CDF plot (the thesis's Fig. 3.5b:
//! the initial and the optimised AGV design): per design, the empirical CDF
//! of its fresh block maxima (thin) and the GEV at its upper confidence
//! level (thick), in one colour, with its bound as a dashed line when it has
//! one on the plot.

use super::chart::{bound_line, cdf_chart, colour, key, legend};
use crate::algo::certify::summary::{Bound, fmt_pct};
use crate::algo::compare::certificates::Certified;
use crate::error::{Error, Result};
use plotters::prelude::*;

/// The x range that shows every design's fresh maxima and its fit's 0.1%
/// and 99.9% quantiles.
fn range(cs: &[Certified]) -> (f64, f64) {
    let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
    for c in cs {
        let s = &c.certificate.summary;
        for &v in &c.certificate.check.values {
            x0 = x0.min(v);
            x1 = x1.max(v);
        }
        for g in [&s.lower, &s.upper] {
            let (a, b) = (g.quantile(0.001), g.quantile(0.999));
            if a.is_finite() {
                x0 = x0.min(a);
            }
            if b.is_finite() {
                x1 = x1.max(b);
            }
        }
    }
    if !(x0.is_finite() && x1.is_finite() && x1 > x0) {
        return (0.0, 1.0);
    }
    let pad = 0.03 * (x1 - x0);
    (x0 - pad, x1 + pad)
}

/// The plot as an SVG document.
pub fn overlay_svg(system: &str, cs: &[Certified]) -> Result<String> {
    let Some(first) = cs.first() else {
        return Err(Error::runtime("no certificate to draw"));
    };
    let (x0, x1) = range(cs);
    let level = fmt_pct(100.0 * first.certificate.summary.level);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (860, 540)).into_drawing_area();
        let e = |e: &dyn std::fmt::Display| Error::runtime(format!("plot: {e}"));
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let title = format!(
            "{system}: block maxima of {} (N = {}), one colour per design",
            first.certificate.what(),
            first.certificate.plan.block_size
        );
        let mut chart = cdf_chart(&root, title, 18, x0, x1).map_err(|x| e(&x))?;
        let grid = super::chart::grid(x0, x1, 400);
        for (k, c) in cs.iter().enumerate() {
            let col = colour(k);
            let s = &c.certificate.summary;
            let g = s.upper;
            chart
                .draw_series(LineSeries::new(
                    grid.iter().map(|&z| (z, g.cdf(z))),
                    col.stroke_width(3),
                ))
                .map_err(|x| e(&x))?
                .label(format!("{}: GEV at {level}% levels", c.label))
                .legend(key(col.stroke_width(3), 20));
            let mut fresh = c.certificate.check.values.clone();
            fresh.sort_by(f64::total_cmp);
            let steps = super::chart::ecdf_steps(&fresh, x0, x1);
            chart
                .draw_series(LineSeries::new(steps, col.mix(0.8).stroke_width(1)))
                .map_err(|x| e(&x))?
                .label(format!(
                    "{}: empirical, {} fresh maxima",
                    c.label,
                    fresh.len()
                ))
                .legend(key(col.stroke_width(1), 20));
            if let Bound::UpperEnd(b) = s.bound {
                if b.is_finite() && b <= x1 {
                    let label = format!(
                        "{}: bound {}",
                        c.label,
                        crate::algo::certify::summary::num(b)
                    );
                    bound_line(&mut chart, b, col.stroke_width(1), label).map_err(|x| e(&x))?;
                }
            }
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight, 0.85).map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
    }
    Ok(out)
}
