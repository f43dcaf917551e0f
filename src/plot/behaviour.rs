//! Pictures of a design's behaviour before and after optimisation
//! (`behaviour.svg` of `failmode optimize`): the AGV's trajectories over its
//! navigation function (the thesis's Fig. 3.4a) and the pushing strategies of
//! the manipulation system (Fig. 3.7, left). Both are SVG strings drawn with
//! `plotters`; the caller writes them atomically. A system declares its
//! figure ([`DesignFigure`]) in its registry entry.

use crate::algo::design;
use crate::error::{Error, Result};
use crate::scenario::Constants;
use crate::scenario::agv::Agv;
use crate::scenario::manipulation::{Body, Manipulation};
use plotters::prelude::*;

fn plot_err<E: std::fmt::Display>(e: E) -> Error {
    Error::runtime(format!("drawing the SVG failed: {e}"))
}

/// A behaviour figure: from the system's constants, the RNG seed, the number of
/// exogenous samples to draw (`None`: the figure's own default), the initial
/// and the optimised design, the SVG document.
pub type DesignFigure = fn(&Constants, u64, Option<usize>, &[f64], &[f64]) -> Result<String>;

/// Mixed into the RNG seed, so that the figure's samples are fresh draws from the
/// prior, not the ones the design was optimised against.
const SAMPLE_KEY: u64 = 0x05ee_df16;

fn titles(n: &str) -> [String; 2] {
    [
        format!("{n}: initial design"),
        format!("{n}: optimised design"),
    ]
}

/// Fig. 3.4a for the AGV with constants `c`, on `samples` (default 6) fresh
/// exogenous samples.
pub fn agv_figure(
    c: &Constants,
    seed: u64,
    samples: Option<usize>,
    initial: &[f64],
    optimised: &[f64],
) -> Result<String> {
    let sys = Agv::new(c.clone())?;
    let phis = design::draw_samples(&sys, samples.unwrap_or(6), seed ^ SAMPLE_KEY);
    let t = titles("AGV (Fig. 3.4a)");
    agv_svg(&sys, [(&t[0], initial), (&t[1], optimised)], &phis)
}

/// Fig. 3.7 for the manipulation system with constants `c`, on `samples`
/// (default 3) fresh exogenous samples.
pub fn manipulation_figure(
    c: &Constants,
    seed: u64,
    samples: Option<usize>,
    initial: &[f64],
    optimised: &[f64],
) -> Result<String> {
    let sys = Manipulation::new(c.clone())?;
    let phis = design::draw_samples(&sys, samples.unwrap_or(3), seed ^ SAMPLE_KEY);
    let t = titles("Manipulation (Fig. 3.7)");
    manipulation_svg(&sys, [(&t[0], initial), (&t[1], optimised)], &phis)
}

/// Blue-to-white colour for a value in [0, 1] (white at 0).
fn shade(t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0);
    let mix = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    RGBColor(mix(255.0, 70.0), mix(255.0, 110.0), mix(255.0, 190.0))
}

const TRUE_PATH: RGBColor = RGBColor(20, 20, 20);
const ESTIMATE: RGBColor = RGBColor(230, 120, 20);

/// Fig. 3.4a: for the initial (top) and optimised (bottom) design, the true
/// (dark) and estimated (orange) trajectories of the AGV for each exogenous
/// sample in `phis` (row-major), over the navigation function V (shaded,
/// log scale), with the obstacles, the beacons (red triangles) and the goal
/// (green square).
pub fn agv_svg(sys: &Agv, designs: [(&str, &[f64]); 2], phis: &[f64]) -> Result<String> {
    let dphi = 3 + 6 * sys.steps();
    let (x_range, y_range) = (-3.2f64..0.6f64, -1.2f64..1.2f64);
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (900, 1100)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let panels = root.split_evenly((2, 1));
        for (panel, (title, theta)) in panels.iter().zip(designs) {
            let mut chart = ChartBuilder::on(panel)
                .caption(title, ("sans-serif", 22))
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(48)
                .build_cartesian_2d(x_range.clone(), y_range.clone())
                .map_err(plot_err)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("x (m)")
                .y_desc("y (m)")
                .draw()
                .map_err(plot_err)?;
            // Navigation function on a grid, log-shaded.
            let (nx, ny) = (76, 48);
            let (dx, dy) = (3.8 / nx as f64, 2.4 / ny as f64);
            let mut cells = Vec::with_capacity(nx * ny);
            for i in 0..nx {
                for j in 0..ny {
                    let (x0, y0) = (-3.2 + i as f64 * dx, -1.2 + j as f64 * dy);
                    let v: f64 = sys.navigation(x0 + 0.5 * dx, y0 + 0.5 * dy);
                    let t = (1.0 + v).ln() / (1.0 + 25.0f64).ln();
                    cells.push(Rectangle::new(
                        // Slightly oversized cells hide anti-aliasing seams.
                        [(x0, y0), (x0 + 1.05 * dx, y0 + 1.05 * dy)],
                        shade(t).filled(),
                    ));
                }
            }
            chart.draw_series(cells).map_err(plot_err)?;
            let (centres, radius) = sys.obstacles();
            for c in centres {
                let ring: Vec<(f64, f64)> = (0..=64)
                    .map(|k| {
                        let a = k as f64 / 64.0 * std::f64::consts::TAU;
                        (c[0] + radius * a.cos(), c[1] + radius * a.sin())
                    })
                    .collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        ring,
                        RGBColor(90, 90, 90).filled(),
                    )))
                    .map_err(plot_err)?;
            }
            for (s, phi) in phis.chunks(dphi).enumerate() {
                let tr = sys.trace(theta, phi);
                let mut truth = vec![(phi[0], phi[1])];
                truth.extend(tr.iter().map(|t| (t.q[0], t.q[1])));
                let est: Vec<(f64, f64)> = tr.iter().map(|t| (t.q_hat[0], t.q_hat[1])).collect();
                let a = chart
                    .draw_series(LineSeries::new(est, ESTIMATE.stroke_width(1)))
                    .map_err(plot_err)?;
                if s == 0 {
                    a.label("EKF estimate").legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], ESTIMATE.stroke_width(2))
                    });
                }
                let a = chart
                    .draw_series(LineSeries::new(truth, TRUE_PATH.stroke_width(1)))
                    .map_err(plot_err)?;
                if s == 0 {
                    a.label("true trajectory").legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], TRUE_PATH.stroke_width(2))
                    });
                }
            }
            chart
                .draw_series(
                    [(theta[0], theta[1]), (theta[2], theta[3])]
                        .into_iter()
                        .map(|p| TriangleMarker::new(p, 9, RED.filled())),
                )
                .map_err(plot_err)?
                .label("beacons")
                .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, RED.filled()));
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(-0.05, -0.05), (0.05, 0.05)],
                    RGBColor(0, 150, 60).filled(),
                )))
                .map_err(plot_err)?
                .label("goal")
                .legend(|(x, y)| {
                    Rectangle::new(
                        [(x + 5, y - 5), (x + 15, y + 5)],
                        RGBColor(0, 150, 60).filled(),
                    )
                });
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(buf)
}

fn box_corners(b: &Body<f64>, half: f64) -> Vec<(f64, f64)> {
    let (c, s) = (b.th.cos(), b.th.sin());
    let mut pts: Vec<(f64, f64)> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .map(|(u, v)| {
            let (x, y) = (u * half, v * half);
            (b.p[0] + c * x - s * y, b.p[1] + s * x + c * y)
        })
        .collect();
    pts.push(pts[0]);
    pts
}

fn circle(p: [f64; 2], r: f64) -> Vec<(f64, f64)> {
    (0..=32)
        .map(|k| {
            let a = k as f64 / 32.0 * std::f64::consts::TAU;
            (p[0] + r * a.cos(), p[1] + r * a.sin())
        })
        .collect()
}

/// Fig. 3.7 (left): for the initial (top row) and optimised (bottom row)
/// design, one panel per exogenous sample in `phis` (row-major, 13 each),
/// in the settled box frame: the box at the start (light) and the end (dark
/// outline), the target pose (dashed red), each robot's planned spline
/// (thin) and executed path (thick), robots light at the start and dark at
/// the end; the panel title gives the cost J.
pub fn manipulation_svg(
    sys: &Manipulation,
    designs: [(&str, &[f64]); 2],
    phis: &[f64],
) -> Result<String> {
    let cols = (phis.len() / 13).max(1);
    let (half, rr) = sys.geometry();
    let robot_colours = [RGBColor(30, 90, 200), RGBColor(200, 60, 40)];
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (320 * cols as u32, 700)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let rows = root.split_evenly((2, 1));
        for (row, (title, theta)) in rows.iter().zip(designs) {
            let (head, body) = row.split_vertically(30);
            head.titled(title, ("sans-serif", 20)).map_err(plot_err)?;
            for (panel, phi) in body.split_evenly((1, cols)).iter().zip(phis.chunks(13)) {
                let r = sys.trace(theta, phi);
                let mut chart = ChartBuilder::on(panel)
                    .caption(format!("J = {:.4}", r.cost), ("sans-serif", 15))
                    .margin(8)
                    .x_label_area_size(24)
                    .y_label_area_size(30)
                    .build_cartesian_2d(-0.75f64..1.05f64, -0.65f64..1.15f64)
                    .map_err(plot_err)?;
                chart
                    .configure_mesh()
                    .disable_mesh()
                    .draw()
                    .map_err(plot_err)?;
                let start = &r.track[0];
                let end = r.track.last().expect("a tracking step");
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        box_corners(&start.boxb, half),
                        RGBColor(200, 200, 200).filled(),
                    )))
                    .map_err(plot_err)?;
                let target = Body {
                    p: [phi[4], phi[5]],
                    th: phi[6],
                    v: [0.0; 2],
                    om: 0.0,
                };
                let tc = box_corners(&target, half);
                for k in 0..4 {
                    // Dashed outline: every other tenth of each side.
                    let (a, b) = (tc[k], tc[k + 1]);
                    for m in (0..10).step_by(2) {
                        let (t0, t1) = (m as f64 / 10.0, (m + 1) as f64 / 10.0);
                        let p = |t: f64| (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
                        chart
                            .draw_series(std::iter::once(PathElement::new(
                                vec![p(t0), p(t1)],
                                RED.stroke_width(2),
                            )))
                            .map_err(plot_err)?;
                    }
                }
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        box_corners(&end.boxb, half),
                        BLACK.stroke_width(2),
                    )))
                    .map_err(plot_err)?;
                for (i, col) in robot_colours.iter().enumerate() {
                    let s0 = start.robots[i].p;
                    let e = sys.plan_end(i, phi);
                    let cp = r.control_points[i];
                    let plan: Vec<(f64, f64)> = (0..=50)
                        .map(|k| {
                            let s = k as f64 / 50.0;
                            (
                                crate::scenario::manipulation::spline3(s0[0], cp[0], e[0], s),
                                crate::scenario::manipulation::spline3(s0[1], cp[1], e[1], s),
                            )
                        })
                        .collect();
                    chart
                        .draw_series(LineSeries::new(plan, col.mix(0.5).stroke_width(1)))
                        .map_err(plot_err)?;
                    let path: Vec<(f64, f64)> = r
                        .track
                        .iter()
                        .map(|w| (w.robots[i].p[0], w.robots[i].p[1]))
                        .collect();
                    chart
                        .draw_series(LineSeries::new(path, col.stroke_width(2)))
                        .map_err(plot_err)?;
                    chart
                        .draw_series(std::iter::once(Polygon::new(
                            circle(s0, rr),
                            col.mix(0.3).filled(),
                        )))
                        .map_err(plot_err)?;
                    chart
                        .draw_series(std::iter::once(Polygon::new(
                            circle(end.robots[i].p, rr),
                            col.mix(0.9).filled(),
                        )))
                        .map_err(plot_err)?;
                }
            }
        }
        root.present().map_err(plot_err)?;
    }
    Ok(buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pictures_are_well_formed_svg() {
        let agv = Agv::new(Agv::constants()).unwrap();
        let d = agv.initial_design().to_vec();
        let mut phi = vec![0.0; 3 + 6 * agv.steps()];
        phi[0] = -2.5;
        let s = agv_svg(&agv, [("initial", &d), ("same", &d)], &phi).unwrap();
        assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
        assert!(s.contains("beacons"));
        let m = Manipulation::new(Manipulation::constants()).unwrap();
        let d = m.initial_design().to_vec();
        let phi = [
            0.7, 0.5, 0.2, 1.0, 0.3, 0.2, 0.3, -0.4, 0.15, 0.0, -0.4, -0.15, 0.0,
        ];
        let s = manipulation_svg(&m, [("initial", &d), ("same", &d)], &phi).unwrap();
        assert!(s.starts_with("<svg") && s.contains("J = "));
    }
}
