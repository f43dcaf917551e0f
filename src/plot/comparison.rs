//! The thesis's comparison figures over several systems (section 5.3):
//! Fig. 5.6, per system a row of three panels (test failure rate on a log
//! axis; mean and 99th-percentile test cost normalised by the largest over
//! methods), one bar per method with ± one standard deviation over seeds and a
//! dashed grey line between the gradient-free (L2C, R0) and gradient-based
//! (GD_r, GD_a, R1) methods; and Fig. 5.8, per system the normalised mean
//! test cost of each round's best design, mean ± sd over seeds.
//!
//! The numbers come from [`crate::report::compare_folder`]; Fig. 5.6 is
//! written by hand as SVG rectangles (a log axis with bars needs no chart
//! library), Fig. 5.8 with `plotters` on a grid of drawing areas.

use super::chart::{CONTEXT, colour, legend, mean_sd_curve};
use super::draw_err;
use crate::config::Algo;
use crate::error::Result;
use crate::report::compare_folder::{FIGURE_ORDER, MeanSd, MethodBars, MethodCurve};
use plotters::prelude::*;
use std::fmt::Write as _;

/// The colour of a method, the same in every panel and both figures.
fn method_colour(a: Algo) -> RGBColor {
    colour(FIGURE_ORDER.iter().position(|&b| b == a).unwrap_or(0))
}

/// One system's row of Fig. 5.6: its label and its methods' bars.
pub struct SystemBars {
    /// Row label (the system, or the folder where a system repeats).
    pub label: String,
    /// Per method, in the figure's order.
    pub bars: Vec<MethodBars>,
}

/// Panel geometry of Fig. 5.6, px.
const PW: f64 = 250.0;
const PH: f64 = 170.0;
const LEFT: f64 = 70.0;
const TOP: f64 = 70.0;
const ROW_GAP: f64 = 60.0;

/// The lower end of the failure-rate axis: the decade at or below the
/// smallest positive rate drawn, at most 10⁻³ (one failure in a test set of
/// 1,000) and at least 10⁻⁶.
fn log_floor(rows: &[SystemBars]) -> f64 {
    let smallest = rows
        .iter()
        .flat_map(|r| r.bars.iter().map(|b| b.failure_rate.0))
        .filter(|v| *v > 0.0 && v.is_finite())
        .fold(1e-3f64, f64::min);
    10f64.powf(smallest.log10().floor()).max(1e-6)
}

/// A short tick label.
fn tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() < 1e-2 {
        format!("{v:.0e}")
    } else {
        format!("{v:.2}")
    }
}

/// Draws one panel at (x0, y0): bars `vals` (mean, sd) per method of `algos`,
/// on a log axis from `log_lo` to 1 when given, else on a linear axis that
/// spans 0 and every finite bar ± sd.
#[allow(clippy::too_many_arguments)] // one panel's geometry, data and axis
fn panel(
    s: &mut String,
    x0: f64,
    y0: f64,
    title: &str,
    algos: &[Algo],
    vals: &[MeanSd],
    log_lo: Option<f64>,
) {
    let (lo, hi, tf): (f64, f64, Box<dyn Fn(f64) -> f64>) = match log_lo {
        Some(l) => (l.log10(), 0.0, Box::new(|v: f64| v.max(1e-300).log10())),
        None => {
            let fin = vals
                .iter()
                .filter(|v| v.0.is_finite())
                .flat_map(|v| [v.0 - v.1.max(0.0), v.0 + v.1.max(0.0)])
                .filter(|v| v.is_finite());
            let (lo, hi) = fin.fold((0.0f64, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
            let hi = if hi - lo > 0.0 { hi } else { lo + 1.0 };
            (lo, lo + 1.05 * (hi - lo), Box::new(|v: f64| v))
        }
    };
    let y = |v: f64| y0 + PH - (tf(v).clamp(lo, hi) - lo) / (hi - lo) * PH;
    let _ = writeln!(
        s,
        "<rect x=\"{x0}\" y=\"{y0}\" width=\"{PW}\" height=\"{PH}\" fill=\"none\" stroke=\"black\"/><text x=\"{x0}\" y=\"{}\" font-size=\"13\">{title}</text>",
        y0 - 5.0
    );
    // Ticks: decades on the log axis, five steps on the linear one.
    let ticks: Vec<f64> = match log_lo {
        Some(l) => {
            let d = (-l.log10()).round() as i32;
            (0..=d).map(|k| 10f64.powi(-k)).collect()
        }
        None => (0..=4).map(|k| lo + (hi - lo) * k as f64 / 4.0).collect(),
    };
    for t in ticks {
        let ty = y(t);
        let _ = writeln!(
            s,
            "<line x1=\"{}\" x2=\"{x0}\" y1=\"{ty:.1}\" y2=\"{ty:.1}\" stroke=\"black\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\" font-size=\"10\">{}</text>",
            x0 - 4.0,
            x0 - 6.0,
            ty + 3.0,
            if log_lo.is_some() {
                format!("{t:.0e}")
            } else {
                tick(t)
            }
        );
    }
    // The axis of zero for signed costs.
    if log_lo.is_none() && lo < 0.0 {
        let _ = writeln!(
            s,
            "<line x1=\"{x0}\" x2=\"{}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"black\" stroke-width=\"0.5\"/>",
            x0 + PW,
            y(0.0),
            y(0.0)
        );
    }
    let n = algos.len().max(1) as f64;
    let slot = PW / n;
    for (k, (&a, &(m, sd))) in algos.iter().zip(vals).enumerate() {
        let cx = x0 + (k as f64 + 0.5) * slot;
        let c = method_colour(a);
        let _ = writeln!(
            s,
            "<text x=\"{cx:.1}\" y=\"{}\" text-anchor=\"middle\" font-size=\"11\">{}</text>",
            y0 + PH + 14.0,
            a.name()
        );
        if !m.is_finite() {
            let _ = writeln!(
                s,
                "<text x=\"{cx:.1}\" y=\"{}\" text-anchor=\"middle\" font-size=\"14\">∞<title>{}: {m}</title></text>",
                y0 + 16.0,
                a.name()
            );
            continue;
        }
        if log_lo.is_some() && m <= 0.0 {
            let _ = writeln!(
                s,
                "<text x=\"{cx:.1}\" y=\"{}\" text-anchor=\"middle\" font-size=\"11\">0<title>{}: 0</title></text>",
                y0 + PH - 4.0,
                a.name()
            );
            continue;
        }
        let bottom = if log_lo.is_some() { y0 + PH } else { y(0.0) };
        let top = y(m);
        let _ = writeln!(
            s,
            "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"rgb({},{},{})\"><title>{}: {m:.4} ± {sd:.4}</title></rect>",
            cx - 0.3 * slot,
            top.min(bottom),
            0.6 * slot,
            (bottom - top).abs().max(0.5),
            c.0,
            c.1,
            c.2,
            a.name()
        );
        if sd.is_finite() && sd > 0.0 {
            let (ya, yb) = (y(m - sd), y(m + sd));
            let _ = writeln!(
                s,
                "<line x1=\"{cx:.1}\" x2=\"{cx:.1}\" y1=\"{ya:.1}\" y2=\"{yb:.1}\" stroke=\"black\"/><line x1=\"{:.1}\" x2=\"{:.1}\" y1=\"{yb:.1}\" y2=\"{yb:.1}\" stroke=\"black\"/><line x1=\"{:.1}\" x2=\"{:.1}\" y1=\"{ya:.1}\" y2=\"{ya:.1}\" stroke=\"black\"/>",
                cx - 5.0,
                cx + 5.0,
                cx - 5.0,
                cx + 5.0
            );
        }
    }
    // The dashed grey line between the gradient-free and gradient-based groups.
    if let Some(k) = algos.iter().position(|a| a.uses_gradients()) {
        if k > 0 {
            let x = x0 + k as f64 * slot;
            let _ = writeln!(
                s,
                "<line x1=\"{x:.1}\" x2=\"{x:.1}\" y1=\"{y0}\" y2=\"{}\" stroke=\"rgb({},{},{})\" stroke-dasharray=\"5,4\"/>",
                y0 + PH,
                CONTEXT.0,
                CONTEXT.1,
                CONTEXT.2
            );
        }
    }
}

/// Fig. 5.6 as an SVG document: one row per system, three panels per row.
pub fn failure_and_costs_svg(title: &str, rows: &[SystemBars]) -> String {
    let w = LEFT + 3.0 * (PW + LEFT);
    let h = TOP + rows.len() as f64 * (PH + ROW_GAP + 20.0) + 10.0;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"10\" y=\"22\" font-size=\"15\">{title}</text>\n<text x=\"10\" y=\"42\" font-size=\"11\">bars: mean over seeds, whiskers ± one sd; costs divided by the largest |mean| over methods; dashed grey: gradient-free | gradient-based</text>\n"
    );
    let floor = log_floor(rows);
    for (r, row) in rows.iter().enumerate() {
        let y0 = TOP + 20.0 + r as f64 * (PH + ROW_GAP + 20.0);
        let _ = writeln!(
            s,
            "<text x=\"10\" y=\"{}\" font-size=\"14\" font-weight=\"bold\">{}</text>",
            y0 - 22.0,
            row.label
        );
        let algos: Vec<Algo> = row.bars.iter().map(|b| b.algo).collect();
        let seeds = row.bars.iter().map(|b| b.runs).max().unwrap_or(0);
        let get = |f: fn(&MethodBars) -> MeanSd| row.bars.iter().map(f).collect::<Vec<_>>();
        panel(
            &mut s,
            LEFT,
            y0,
            &format!("failure rate (log; {seeds} seeds)"),
            &algos,
            &get(|b| b.failure_rate),
            Some(floor),
        );
        panel(
            &mut s,
            LEFT + (PW + LEFT),
            y0,
            "mean cost / max",
            &algos,
            &get(|b| b.mean_normalised),
            None,
        );
        panel(
            &mut s,
            LEFT + 2.0 * (PW + LEFT),
            y0,
            "p99 cost / max",
            &algos,
            &get(|b| b.p99_normalised),
            None,
        );
    }
    s.push_str("</svg>\n");
    s
}

/// One system's panel of Fig. 5.8: its label and per method (round, mean,
/// sd) of the normalised statistic.
pub struct SystemCurves {
    /// Panel title.
    pub label: String,
    /// Per method, its points.
    pub curves: Vec<MethodCurve>,
}

/// Fig. 5.8 as an SVG document: one panel per system, two per row, the
/// normalised mean test cost per round of every method (± sd band).
pub fn convergence_grid_svg(title: &str, y_label: &str, panels: &[SystemCurves]) -> Result<String> {
    let cols = panels.len().clamp(1, 2);
    let rows = panels.len().div_ceil(cols).max(1);
    let (pw, ph) = (520u32, 340u32);
    let size = (pw * cols as u32, ph * rows as u32 + 40);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let root = root.titled(title, ("sans-serif", 20)).map_err(draw_err)?;
        let areas = root.split_evenly((rows, cols));
        for (p, area) in panels.iter().zip(areas.iter()) {
            let mut xmax: f64 = 2.0;
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for (_, pts) in &p.curves {
                for &(x, m, sd) in pts.iter().filter(|q| q.1.is_finite()) {
                    let sd = if sd.is_finite() { sd } else { 0.0 };
                    xmax = xmax.max(x);
                    lo = lo.min(m - sd);
                    hi = hi.max(m + sd);
                }
            }
            if !lo.is_finite() || !hi.is_finite() {
                (lo, hi) = (0.0, 1.0);
            } else if hi - lo < 1e-12 {
                (lo, hi) = (lo - 0.5, lo + 0.5);
            }
            let pad = 0.05 * (hi - lo);
            let mut chart = ChartBuilder::on(area)
                .caption(&p.label, ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(32)
                .y_label_area_size(56)
                .build_cartesian_2d(1.0..xmax, (lo - pad)..(hi + pad))
                .map_err(draw_err)?;
            chart
                .configure_mesh()
                .x_desc("round")
                .y_desc(y_label)
                .x_label_formatter(&|x| format!("{x:.0}"))
                .light_line_style(WHITE.mix(0.0))
                .draw()
                .map_err(draw_err)?;
            for (a, pts) in &p.curves {
                mean_sd_curve(&mut chart, pts, method_colour(*a), a.name(), 18, |y| y)
                    .map_err(draw_err)?;
            }
            legend(&mut chart, SeriesLabelPosition::UpperRight, 0.8).map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bars(algo: Algo, fr: f64, mean: f64) -> MethodBars {
        MethodBars {
            algo,
            runs: 4,
            failure_rate: (fr, 0.1 * fr),
            mean_normalised: (mean, 0.1),
            p99_normalised: (mean, 0.0),
            mean: (mean, 0.1),
            p99: (mean, 0.0),
        }
    }

    #[test]
    fn fig_5_6_draws_a_log_axis_a_separator_and_every_method() {
        let rows = vec![SystemBars {
            label: "power-14".into(),
            bars: vec![
                bars(Algo::L2c, 0.7, 1.0),
                bars(Algo::R0, 0.0, -0.5),
                bars(Algo::GdR, 0.05, f64::INFINITY),
                bars(Algo::R1, 0.0148, 0.3),
            ],
        }];
        // The smallest positive rate is 0.0148, but the axis reaches 10⁻³ at least.
        assert_eq!(log_floor(&rows), 1e-3);
        let s = failure_and_costs_svg("Fig. 5.6", &rows);
        for t in [
            "power-14",
            "l2c",
            "r0",
            "gd-r",
            "r1",
            "1e-2",
            "1e0",
            "∞",
            "stroke-dasharray",
        ] {
            assert!(s.contains(t), "missing {t}");
        }
        // Three panels of four methods: a label each.
        assert_eq!(s.matches(">r1<").count(), 3);
        // One separator per panel.
        assert_eq!(s.matches("stroke-dasharray").count(), 3);
        // R0's failure rate of zero is written, not drawn as a bar.
        assert!(s.contains("<title>r0: 0</title>"));
    }

    #[test]
    fn fig_5_8_has_a_panel_per_system() {
        let p = |label: &str| SystemCurves {
            label: label.into(),
            curves: vec![
                (
                    Algo::R1,
                    (1..=5).map(|k| (k as f64, 1.0 / k as f64, 0.1)).collect(),
                ),
                (
                    Algo::R0,
                    (1..=5).map(|k| (k as f64, 0.5, f64::NAN)).collect(),
                ),
            ],
        };
        let s = convergence_grid_svg(
            "Fig. 5.8",
            "cost",
            &[p("search-6v10"), p("power-57"), p("x")],
        )
        .unwrap();
        for t in ["Fig. 5.8", "search-6v10", "power-57", "round", "r1", "r0"] {
            assert!(s.contains(t), "missing {t}");
        }
        // plotters writes each text on a line of its own: one x label per panel.
        assert_eq!(s.lines().filter(|l| l.trim() == "round").count(), 3);
    }
}
