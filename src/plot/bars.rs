//! Grouped bar charts, one panel per measure (the thesis's Fig. 3.9 over
//! several seeds: per seed a group of bars, one per variant of the design
//! ablation). Written by hand as SVG rectangles, no chart library needed.

use super::chart::colour;
use std::fmt::Write as _;

/// One panel: its title and, per group (seed), one value per series (variant).
pub struct Panel {
    /// The measure drawn, e.g. "test mean cost".
    pub title: String,
    /// `values[g][s]`: group g, series s.
    pub values: Vec<Vec<f64>>,
}

/// The panels side by side as an SVG document; groups are labelled
/// `groups`, series coloured and named in a legend `series`. Each panel's
/// axis starts at 0 (or at its smallest value when that is negative).
pub fn grouped_svg(title: &str, groups: &[String], series: &[String], panels: &[Panel]) -> String {
    let (pw, ph, top, left) = (300.0, 300.0, 60.0, 60.0);
    let w = left + panels.len() as f64 * (pw + left) + 10.0;
    let h = top + ph + 90.0;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"10\" y=\"20\" font-size=\"15\">{title}</text>\n"
    );
    for (k, name) in series.iter().enumerate() {
        let c = colour(k);
        let x = 10.0 + k as f64 * 140.0;
        let _ = writeln!(
            s,
            "<rect x=\"{x}\" y=\"30\" width=\"12\" height=\"12\" fill=\"rgb({},{},{})\"/><text x=\"{}\" y=\"41\">{name}</text>",
            c.0,
            c.1,
            c.2,
            x + 16.0
        );
    }
    for (p, panel) in panels.iter().enumerate() {
        let x0 = left + p as f64 * (pw + left);
        let all: Vec<f64> = panel
            .values
            .iter()
            .flatten()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
        let hi = all.iter().copied().fold(0.0f64, f64::max);
        let lo = all.iter().copied().fold(0.0f64, f64::min);
        let span = if hi - lo > 0.0 { hi - lo } else { 1.0 };
        let (lo, hi) = (lo, lo + 1.08 * span);
        let y = |v: f64| top + ph - (v - lo) / (hi - lo) * ph;
        let _ = writeln!(
            s,
            "<rect x=\"{x0}\" y=\"{top}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"black\"/><text x=\"{x0}\" y=\"{}\" font-size=\"13\">{}</text>",
            top - 4.0,
            panel.title
        );
        for t in 0..=4 {
            let v = lo + (hi - lo) * t as f64 / 4.0;
            let _ = writeln!(
                s,
                "<line x1=\"{}\" x2=\"{x0}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"black\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\" font-size=\"10\">{}</text>",
                x0 - 4.0,
                y(v),
                y(v),
                x0 - 6.0,
                y(v) + 3.0,
                short(v)
            );
        }
        let ng = panel.values.len().max(1) as f64;
        let gw = pw / ng;
        let ns = series.len().max(1) as f64;
        let bw = 0.8 * gw / ns;
        for (g, vals) in panel.values.iter().enumerate() {
            let gx = x0 + g as f64 * gw + 0.1 * gw;
            for (k, &v) in vals.iter().enumerate() {
                if !v.is_finite() {
                    continue;
                }
                let c = colour(k);
                let (ya, yb) = (y(v.max(0.0).max(lo)), y(v.min(0.0).max(lo)));
                let _ = writeln!(
                    s,
                    "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"rgb({},{},{})\"><title>{} {}: {}</title></rect>",
                    gx + k as f64 * bw,
                    ya.min(yb),
                    bw,
                    (yb - ya).abs().max(0.5),
                    c.0,
                    c.1,
                    c.2,
                    groups.get(g).map_or("", |x| x.as_str()),
                    series.get(k).map_or("", |x| x.as_str()),
                    v
                );
            }
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
                x0 + (g as f64 + 0.5) * gw,
                top + ph + 16.0,
                groups.get(g).map_or("", |x| x.as_str())
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

/// A short tick label.
fn short(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-2 {
        format!("{v:.2e}")
    } else {
        format!("{v:.3}")
    }
}
