//! The CDF plot of a certificate (the thesis's Figs. 3.5b and 3.10): the empirical
//! CDF of the fresh block maxima against the GEV at the posterior medians and
//! at the lower and upper confidence levels, with the bound when there is one.

use super::chart::{bound_line, cdf_chart, key, legend};
use crate::algo::certify::Certificate;
use crate::algo::certify::summary::{Bound, fmt_pct};
use crate::error::{Error, Result};
use plotters::prelude::*;

/// The plot as an SVG document.
pub fn cdf_svg(c: &Certificate) -> Result<String> {
    let mut fresh = c.check.values.clone();
    fresh.sort_by(f64::total_cmp);
    let s = &c.summary;
    let (mut x0, mut x1) = (fresh[0], fresh[fresh.len() - 1]);
    // Show where the fits reach 0.1% and 99.9% too, and the bound if it is near.
    for g in [&s.lower, &s.upper] {
        x0 = x0.min(g.quantile(0.001));
        x1 = x1.max(g.quantile(0.999));
    }
    // Extend the axis to the bound only when that keeps the data readable.
    if let Bound::UpperEnd(b) = s.bound {
        if b.is_finite() && b < x1 + 0.3 * (x1 - x0) {
            x1 = x1.max(b);
        }
    }
    if !(x0.is_finite() && x1.is_finite() && x1 > x0) {
        x0 = fresh[0];
        x1 = fresh[fresh.len() - 1].max(x0 + 1e-9);
    }
    let pad = 0.03 * (x1 - x0);
    let (x0, x1) = (x0 - pad, x1 + pad);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (800, 520)).into_drawing_area();
        let e = |e: &dyn std::fmt::Display| Error::runtime(format!("plot: {e}"));
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let title = format!(
            "{}: block maxima of {} (N = {})",
            c.system,
            c.what(),
            c.plan.block_size
        );
        let mut chart = cdf_chart(&root, title, 20, x0, x1).map_err(|x| e(&x))?;
        let grid = super::chart::grid(x0, x1, 400);
        let (hi, lo) = (fmt_pct(100.0 * s.level), fmt_pct(100.0 * (1.0 - s.level)));
        let curves = [
            (s.point, BLACK, "GEV at posterior medians".to_string()),
            (s.upper, RED, format!("GEV at {hi}% levels")),
            (s.lower, BLUE, format!("GEV at {lo}% levels")),
        ];
        for (g, colour, label) in curves {
            chart
                .draw_series(LineSeries::new(
                    grid.iter().map(|&z| (z, g.cdf(z))),
                    colour.stroke_width(2),
                ))
                .map_err(|x| e(&x))?
                .label(label)
                .legend(key(colour.stroke_width(2), 20));
        }
        // The empirical CDF as a step line.
        let steps = super::chart::ecdf_steps(&fresh, x0, x1);
        let green = RGBColor(0, 140, 60);
        chart
            .draw_series(LineSeries::new(steps, green.stroke_width(1)))
            .map_err(|x| e(&x))?
            .label(format!("empirical, {} fresh maxima", fresh.len()))
            .legend(key(green.stroke_width(1), 20));
        if let Bound::UpperEnd(b) = s.bound {
            if b > x1 {
                // Off the plot: say where it is.
                chart
                    .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                    .map_err(|x| e(&x))?
                    .label(format!(
                        "bound mu - sigma/xi at {hi}% levels = {} (off the plot)",
                        crate::algo::certify::summary::num(b)
                    ))
                    .legend(key(WHITE.into(), 20));
            } else {
                let grey = RGBColor(120, 120, 120);
                bound_line(
                    &mut chart,
                    b,
                    grey.stroke_width(1),
                    format!("bound mu - sigma/xi at {hi}% levels"),
                )
                .map_err(|x| e(&x))?;
            }
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight, 0.85).map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
    }
    Ok(out)
}
