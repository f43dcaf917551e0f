//! The satellite picture (the thesis's Fig. 4.4): a design of the
//! counterexample study ([`crate::algo::compare::satellite`]) under its worst
//! attack and from the initial states of its dataset. Written by hand as SVG
//! (polylines and ellipses), no chart library needed.

use crate::ad::Real;
use crate::algo::compare::satellite::Outcome;
use crate::scenario::satellite::Satellite;
use std::fmt::Write as _;

/// Fig. 4.4 as an SVG document: the design of outcome `o` simulated from
/// every initial state of its dataset (grey) and from its worst attack
/// (red); left the x–y plane with the keep-out and target ellipses, right the
/// range and speed over time on a log scale.
pub fn trajectories_svg(sys: &Satellite, o: &Outcome, system: &str) -> String {
    let theta = &o.run.theta;
    let mut phis: Vec<(Vec<f64>, bool)> =
        o.run.dataset.iter().map(|p| (p.clone(), false)).collect();
    phis.push((o.worst_phi.clone(), true));
    let trajs: Vec<(Vec<[f64; 6]>, bool)> = phis
        .iter()
        .map(|(p, w)| (sys.simulate(theta, p).states, *w))
        .collect();
    let times = sys.times();
    let (w, h) = (900.0, 420.0);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    let _ = writeln!(
        s,
        "<text x=\"10\" y=\"18\">{system}: {} seed {}, rho under attack = {:.4} (red: worst attack; grey: dataset D, {} states)</text>",
        o.method,
        o.seed,
        o.robustness,
        o.run.dataset.len()
    );
    // Left: x–y plane.
    let (x0, y0, pw, ph) = (50.0, 40.0, 360.0, 340.0);
    let (lo, hi) = (-2.0, 15.0);
    let mx = |x: f64| x0 + (x - lo) / (hi - lo) * pw;
    let my = |y: f64| y0 + ph - (y - lo) / (hi - lo) * ph;
    let _ = writeln!(
        s,
        "<rect x=\"{x0}\" y=\"{y0}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"black\"/>"
    );
    for (r, col) in [(2.0, "#f5a623"), (3.0, "#f5a623"), (0.1, "#2a9d8f")] {
        let _ = writeln!(
            s,
            "<ellipse cx=\"{:.1}\" cy=\"{:.1}\" rx=\"{:.2}\" ry=\"{:.2}\" fill=\"none\" stroke=\"{col}\" stroke-dasharray=\"4 3\"/>",
            mx(0.0),
            my(0.0),
            r / (hi - lo) * pw,
            r / (hi - lo) * ph
        );
    }
    for (tr, worst) in &trajs {
        let pts: Vec<String> = tr
            .iter()
            .map(|x| format!("{:.1},{:.1}", mx(x[0]), my(x[1])))
            .collect();
        let (c, wdt) = if *worst {
            ("#d62828", 2.0)
        } else {
            ("#999999", 1.0)
        };
        let _ = writeln!(
            s,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"{wdt}\"/>",
            pts.join(" ")
        );
    }
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\">p_x (m)</text><text x=\"8\" y=\"{}\">p_y</text>",
        x0 + pw / 2.0,
        y0 + ph + 16.0,
        y0 + ph / 2.0
    );
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\">{lo}</text><text x=\"{}\" y=\"{}\">{hi}</text>",
        x0,
        y0 + ph + 16.0,
        x0 + pw - 14.0,
        y0 + ph + 16.0
    );
    // Right: range r(t) (log scale) and speed v(t).
    let (x1, pw1) = (480.0, 390.0);
    let t_max = *times.last().unwrap_or(&1.0);
    let tx = |t: f64| x1 + t / t_max * pw1;
    let (l0, l1) = (-3.0f64, 1.5f64);
    let ly = |v: f64| {
        let l = v.max(1e-3).log10().clamp(l0, l1);
        y0 + ph - (l - l0) / (l1 - l0) * ph
    };
    let _ = writeln!(
        s,
        "<rect x=\"{x1}\" y=\"{y0}\" width=\"{pw1}\" height=\"{ph}\" fill=\"none\" stroke=\"black\"/>"
    );
    for (v, label) in [(0.1, "0.1"), (2.0, "2"), (3.0, "3")] {
        let _ = writeln!(
            s,
            "<line x1=\"{x1}\" x2=\"{}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#bbbbbb\" stroke-dasharray=\"4 3\"/><text x=\"{}\" y=\"{:.1}\">{label}</text>",
            x1 + pw1,
            ly(v),
            ly(v),
            x1 - 24.0,
            ly(v) + 4.0
        );
    }
    for (tr, worst) in &trajs {
        let r: Vec<String> = tr
            .iter()
            .enumerate()
            .map(|(k, x)| {
                format!(
                    "{:.1},{:.1}",
                    tx(times[k]),
                    ly((x[0].sq() + x[1].sq() + x[2].sq()).sqrt())
                )
            })
            .collect();
        let v: Vec<String> = tr
            .iter()
            .enumerate()
            .map(|(k, x)| {
                format!(
                    "{:.1},{:.1}",
                    tx(times[k]),
                    ly((x[3].sq() + x[4].sq() + x[5].sq()).sqrt())
                )
            })
            .collect();
        let op = if *worst { "1" } else { "0.35" };
        let _ = writeln!(
            s,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"#1d3557\" stroke-opacity=\"{op}\"/>",
            r.join(" ")
        );
        let _ = writeln!(
            s,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"#e76f51\" stroke-opacity=\"{op}\"/>",
            v.join(" ")
        );
    }
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\">time (s), 0 to {t_max}; log scale: range r (blue), speed v (orange)</text>",
        x1,
        y0 + ph + 16.0
    );
    s.push_str("</svg>\n");
    s
}
