//! The network picture of a failure, as in the thesis's Fig. 5.12: buses at the
//! deterministic force-directed layout of [`crate::power::layout`], lines drawn with
//! a width proportional to their admittance fraction, impaired lines red,
//! buses with a voltage violation orange, generator buses as squares (the
//! reference bus outlined), every bus labelled with its MATPOWER number.

// Index loops mirror the equations (bus i, line l); iterators would obscure them.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
use crate::power::dispatch::{Dispatch, Evaluation};
use crate::power::layout::force_directed;

/// Layout iterations (fixed: the same network always looks the same).
pub const LAYOUT_ITERATIONS: usize = 500;

/// Bus positions of a dispatch system's network in [0, 1]².
pub fn bus_positions(sys: &Dispatch) -> Vec<[f64; 2]> {
    let n = &sys.net;
    let edges: Vec<(usize, usize)> = n.lines.iter().map(|l| (l.from, l.to)).collect();
    force_directed(n.nb, &edges, LAYOUT_ITERATIONS)
}

/// Draws one evaluated failure as an SVG; `impaired` is the admittance
/// fraction below which a line counts as impaired.
pub fn network_svg(sys: &Dispatch, ev: &Evaluation, impaired: f64, title: &str) -> Result<String> {
    use plotters::prelude::*;
    let n = &sys.net;
    let pos = bus_positions(sys);
    let (w, h) = (900u32, 900u32);
    let margin = 60.0;
    let px = |p: [f64; 2]| -> (i32, i32) {
        (
            (margin + p[0] * (w as f64 - 2.0 * margin)) as i32,
            (margin + 30.0 + p[1] * (h as f64 - 2.0 * margin - 60.0)) as i32,
        )
    };
    let mut v_bad = vec![false; n.nb];
    for b in 0..n.nb {
        v_bad[b] = ev.converged && (ev.vm[b] > n.vmax[b] || ev.vm[b] < n.vmin[b]);
    }
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        let err = |e: String| Error::runtime(format!("drawing the network: {e}"));
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let orange = RGBColor(245, 140, 20);
        let grey = RGBColor(120, 120, 120);
        root.draw(&Text::new(title.to_string(), (20, 15), ("sans-serif", 18)))
            .map_err(|e| err(e.to_string()))?;
        let legend = "red: impaired line (width ∝ admittance left); orange: bus voltage outside limits; square: generator (thick outline: reference); dark red text: generator limit violated";
        root.draw(&Text::new(legend, (20, 40), ("sans-serif", 12)))
            .map_err(|e| err(e.to_string()))?;
        for (k, l) in n.lines.iter().enumerate() {
            let f = ev.line_fraction[k];
            let bad = f < impaired;
            let color = if bad { RED } else { grey };
            let width = (1.0 + 4.0 * f).round() as u32;
            root.draw(&PathElement::new(
                vec![px(pos[l.from]), px(pos[l.to])],
                color.stroke_width(width),
            ))
            .map_err(|e| err(e.to_string()))?;
            if bad {
                let (a, b) = (px(pos[l.from]), px(pos[l.to]));
                let mid = ((a.0 + b.0) / 2 + 4, (a.1 + b.1) / 2 - 14);
                root.draw(&Text::new(
                    format!("{:.0}%", 100.0 * f),
                    mid,
                    ("sans-serif", 12).into_font().color(&RED),
                ))
                .map_err(|e| err(e.to_string()))?;
            }
        }
        for b in 0..n.nb {
            let c = px(pos[b]);
            let fill = if v_bad[b] {
                orange
            } else {
                RGBColor(70, 110, 180)
            };
            let has_gen = n.gens.iter().any(|g| g.bus == b);
            if has_gen {
                let r = 9;
                root.draw(&Rectangle::new(
                    [(c.0 - r, c.1 - r), (c.0 + r, c.1 + r)],
                    fill.filled(),
                ))
                .map_err(|e| err(e.to_string()))?;
                let sw = if b == n.ref_bus { 3 } else { 1 };
                root.draw(&Rectangle::new(
                    [(c.0 - r, c.1 - r), (c.0 + r, c.1 + r)],
                    BLACK.stroke_width(sw),
                ))
                .map_err(|e| err(e.to_string()))?;
            } else {
                root.draw(&Circle::new(c, 7, fill.filled()))
                    .map_err(|e| err(e.to_string()))?;
            }
            root.draw(&Text::new(
                n.bus_id(b).to_string(),
                (c.0 + 10, c.1 + 6),
                ("sans-serif", 13),
            ))
            .map_err(|e| err(e.to_string()))?;
            let id = n.bus_id(b);
            let notes: Vec<String> = ev
                .violations
                .iter()
                .filter(|v| v.bus == id && (v.quantity == "Pg" || v.quantity == "Qg"))
                .map(|v| {
                    let side = if v.value > v.max { "high" } else { "low" };
                    format!("{} {side} by {:.3}", v.quantity, v.amount)
                })
                .collect();
            if !notes.is_empty() {
                root.draw(&Text::new(
                    notes.join(", "),
                    (c.0 + 10, c.1 - 18),
                    ("sans-serif", 12).into_font().color(&RGBColor(150, 0, 0)),
                ))
                .map_err(|e| err(e.to_string()))?;
            }
        }
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(svg)
}
