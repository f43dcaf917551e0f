//! Box plots, one panel per measure and one box per method (the thesis's
//! Figs. 4.2–4.3: the robustness under attack and the time of each method
//! over 50 seeds). The box spans the quartiles with the median inside, the
//! whiskers reach the furthest point within 1.5 interquartile ranges, and
//! the points beyond are drawn singly. Written by hand as SVG.

use super::chart::colour;
use crate::stats::empirical::quantile;
use std::fmt::Write as _;

/// One panel: a title, an optional reference line (e.g. ρ = 0) and per
/// method its label and values.
pub struct BoxPanel {
    /// The measure, e.g. "robustness under attack".
    pub title: String,
    /// A horizontal reference line, if any.
    pub reference: Option<f64>,
    /// Per method: (label, values).
    pub boxes: Vec<(String, Vec<f64>)>,
}

/// The five numbers drawn for one box: whisker low, Q1, median, Q3, whisker high.
pub fn five_numbers(values: &[f64]) -> Option<[f64; 5]> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let (q1, med, q3) = (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75));
    let iqr = q3 - q1;
    let lo = v
        .iter()
        .copied()
        .find(|&x| x >= q1 - 1.5 * iqr)
        .unwrap_or(q1);
    let hi = v
        .iter()
        .rev()
        .copied()
        .find(|&x| x <= q3 + 1.5 * iqr)
        .unwrap_or(q3);
    Some([lo, q1, med, q3, hi])
}

/// The panels side by side as an SVG document.
pub fn svg(title: &str, panels: &[BoxPanel]) -> String {
    let (pw, ph, top, left) = (330.0, 320.0, 50.0, 70.0);
    let w = left + panels.len() as f64 * (pw + left);
    let h = top + ph + 50.0;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"10\" y=\"20\" font-size=\"15\">{title}</text>\n"
    );
    for (p, panel) in panels.iter().enumerate() {
        let x0 = left + p as f64 * (pw + left);
        let mut all: Vec<f64> = panel
            .boxes
            .iter()
            .flat_map(|b| b.1.iter().copied())
            .filter(|x| x.is_finite())
            .collect();
        all.extend(panel.reference);
        let lo = all.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = if lo.is_finite() && hi > lo {
            let pad = 0.05 * (hi - lo);
            (lo - pad, hi + pad)
        } else {
            (lo - 1.0, lo + 1.0)
        };
        let y = |v: f64| top + ph - (v - lo) / (hi - lo) * ph;
        let _ = writeln!(
            s,
            "<rect x=\"{x0}\" y=\"{top}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"black\"/><text x=\"{x0}\" y=\"{}\" font-size=\"13\">{}</text>",
            top - 6.0,
            panel.title
        );
        for t in 0..=5 {
            let v = lo + (hi - lo) * t as f64 / 5.0;
            let _ = writeln!(
                s,
                "<line x1=\"{}\" x2=\"{x0}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"black\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\" font-size=\"10\">{:.3}</text>",
                x0 - 4.0,
                y(v),
                y(v),
                x0 - 6.0,
                y(v) + 3.0,
                v
            );
        }
        if let Some(r) = panel.reference {
            let _ = writeln!(
                s,
                "<line x1=\"{x0}\" x2=\"{}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#c81e1e\" stroke-dasharray=\"5 4\"/>",
                x0 + pw,
                y(r),
                y(r)
            );
        }
        let bw = pw / panel.boxes.len().max(1) as f64;
        for (k, (label, values)) in panel.boxes.iter().enumerate() {
            let c = colour(k);
            let cx = x0 + (k as f64 + 0.5) * bw;
            let half = 0.3 * bw;
            let fill = format!("rgb({},{},{})", c.0, c.1, c.2);
            if let Some([wl, q1, med, q3, wh]) = five_numbers(values) {
                let _ = writeln!(
                    s,
                    "<line x1=\"{cx:.1}\" x2=\"{cx:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"black\"/><line x1=\"{cx:.1}\" x2=\"{cx:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"black\"/>",
                    y(wl),
                    y(q1),
                    y(q3),
                    y(wh)
                );
                let _ = writeln!(
                    s,
                    "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{fill}\" fill-opacity=\"0.6\" stroke=\"black\"/><line x1=\"{:.1}\" x2=\"{:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"black\" stroke-width=\"2\"/>",
                    cx - half,
                    y(q3),
                    2.0 * half,
                    (y(q1) - y(q3)).max(0.5),
                    cx - half,
                    cx + half,
                    y(med),
                    y(med)
                );
                for &v in values
                    .iter()
                    .filter(|v| v.is_finite() && (**v < wl || **v > wh))
                {
                    let _ = writeln!(
                        s,
                        "<circle cx=\"{cx:.1}\" cy=\"{:.1}\" r=\"2.5\" fill=\"none\" stroke=\"{fill}\"/>",
                        y(v)
                    );
                }
            }
            let _ = writeln!(
                s,
                "<text x=\"{cx:.1}\" y=\"{}\" text-anchor=\"middle\">{label} (n = {})</text>",
                top + ph + 16.0,
                values.len()
            );
        }
    }
    s.push_str("</svg>\n");
    s
}
