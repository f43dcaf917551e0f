//! The formation picture: for the chosen design against its worst predicted
//! failure, the drones' simulated paths (planned Bezier paths faint), the wind
//! field (arrows on a grid, its centre marked), and the communication graph at
//! the moment of weakest connectivity (min λ₂): links drawn with their
//! strength a_ij, weak links (s_ij < ½, i.e. y_ij < 0) in red. A second panel
//! traces λ₂(t), with the level at which the connectivity term alone reaches
//! J*.

use super::chart::{CONTEXT, FAILURE, arena_chart, colour};
use super::{Pictures, RunFolder, draw_err};
use crate::ad::smooth::{bezier2, sigmoid};
use crate::error::{Error, Result};
use crate::scenario::formation::{self, Formation, N_CP, PER_DRONE};
use crate::scenario::{System, Wrt};
use plotters::prelude::*;

/// Rebuilds the run's formation system from its preset and the run's constants.
pub fn build(p: &formation::Preset, run: &RunFolder) -> Result<Formation> {
    let mut c = Formation::constants();
    for (k, v) in &run.constants {
        if c.has(k) {
            c.set(k, *v)?;
        }
    }
    Formation::new(p, c)
}

/// The picture `formation.svg` of a run of the formation system `preset`.
pub fn plot(preset: &formation::Preset, run: &RunFolder) -> Result<Pictures> {
    let f = build(preset, run)?;
    let spec = System::spec(&f);
    let theta = run.chosen_design(&spec.design_names)?;
    let (phis, costs) = run.failures(&spec.exogenous_names)?;
    let dp = spec.exogenous_dim();
    if phis.len() < dp {
        return Err(Error::input(format!(
            "{}: failures.csv is empty",
            run.dir.display()
        )));
    }
    // The worst predicted failure (recomputed costs where the file has none).
    let worst = (0..phis.len() / dp)
        .max_by(|&a, &b| {
            let ca = if costs[a].is_finite() {
                costs[a]
            } else {
                f.rollout(&theta, &phis[a * dp..(a + 1) * dp], Wrt::None, &mut [])
            };
            let cb = if costs[b].is_finite() {
                costs[b]
            } else {
                f.rollout(&theta, &phis[b * dp..(b + 1) * dp], Wrt::None, &mut [])
            };
            ca.total_cmp(&cb)
        })
        .unwrap_or(0);
    let phi = &phis[worst * dp..(worst + 1) * dp];
    let cost = f.rollout(&theta, phi, Wrt::None, &mut []);
    let (pos, lam) = f.trace(&theta, phi);
    let tmin = (0..lam.len())
        .min_by(|&a, &b| lam[a].total_cmp(&lam[b]))
        .unwrap_or(0);
    let at = &pos[tmin + 1];
    let s = f.strengths(phi);
    let (w, h) = (f.width, f.height);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (1300, 620)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let (left, right) = root.split_horizontally(760);
        let title = format!(
            "{} ({}): worst predicted failure, J = {cost:.2} (J* = {})",
            run.system, run.algo, run.threshold
        );
        let mut chart = arena_chart(&left, title, w, h).map_err(draw_err)?;
        // Wind field: arrows of length ∝ force (0.5 N ↦ 0.25 m).
        let arrow = 0.5 / f.wind_force.max(1e-9);
        let (nx, ny) = (16, 15);
        let mut shafts = Vec::new();
        for a in 0..nx {
            for b in 0..ny {
                let p = [
                    -w / 2.0 + w * (a as f64 + 0.5) / nx as f64,
                    -h / 2.0 + h * (b as f64 + 0.5) / ny as f64,
                ];
                let fo = f.wind_force_at(p, phi);
                let q = [p[0] + arrow * 0.5 * fo[0], p[1] + arrow * 0.5 * fo[1]];
                shafts.push((p, q));
            }
        }
        let wind_col = RGBColor(70, 130, 180);
        for (p, q) in &shafts {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(p[0], p[1]), (q[0], q[1])],
                    wind_col.mix(0.6),
                )))
                .map_err(draw_err)?;
            chart
                .draw_series(std::iter::once(Circle::new(
                    (q[0], q[1]),
                    2,
                    wind_col.mix(0.6).filled(),
                )))
                .map_err(draw_err)?;
        }
        chart
            .draw_series(std::iter::once(Cross::new(
                (phi[2], phi[3]),
                7,
                wind_col.stroke_width(2),
            )))
            .map_err(draw_err)?;
        // Links at the weakest moment.
        for (e, &(i, j)) in f.pairs.iter().enumerate() {
            let d2 = (at[i][0] - at[j][0]).powi(2) + (at[i][1] - at[j][1]).powi(2);
            let a = s[e] * sigmoid(f.adjacency_sharpness * (f.radius.powi(2) - d2));
            let weak = s[e] < 0.5;
            if a < 0.02 && !weak {
                continue;
            }
            let style = if weak {
                FAILURE.stroke_width(3)
            } else {
                CONTEXT
                    .mix(0.3 + 0.7 * a)
                    .stroke_width(1 + (3.0 * a) as u32)
            };
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(at[i][0], at[i][1]), (at[j][0], at[j][1])],
                    style,
                )))
                .map_err(draw_err)?;
        }
        for i in 0..f.drones {
            let col = colour(i);
            let ctrl: Vec<[f64; 2]> = (0..N_CP)
                .map(|c| {
                    [
                        theta[i * PER_DRONE + 2 * c],
                        theta[i * PER_DRONE + 2 * c + 1],
                    ]
                })
                .collect();
            chart
                .draw_series(LineSeries::new(
                    (0..=60).map(|k| {
                        let q = bezier2(&ctrl, k as f64 / 60.0);
                        (q[0], q[1])
                    }),
                    col.mix(0.35),
                ))
                .map_err(draw_err)?;
            chart
                .draw_series(LineSeries::new(
                    pos.iter().map(|q| (q[i][0], q[i][1])),
                    col.stroke_width(2),
                ))
                .map_err(draw_err)?;
            chart
                .draw_series(std::iter::once(Circle::new(
                    (at[i][0], at[i][1]),
                    5,
                    col.filled(),
                )))
                .map_err(draw_err)?;
        }
        chart
            .draw_series(std::iter::once(Circle::new(
                (f.goal[0], f.goal[1]),
                8,
                BLACK.stroke_width(2),
            )))
            .map_err(draw_err)?;
        let weak_count = s.iter().filter(|&&x| x < 0.5).count();
        chart
            .draw_series(std::iter::once(Text::new(
                format!(
                    "dots: drones at min λ₂ (t = {:.2} s); red: {weak_count} weak links; \
                     blue arrows: wind (x: centre); ring: goal COM",
                    (tmin + 1) as f64 * f.dt
                ),
                (-w / 2.0 + 0.02 * w, -h / 2.0 + 0.03 * h),
                ("sans-serif", 11),
            )))
            .map_err(draw_err)?;
        // λ₂(t) panel.
        let lmax = lam.iter().copied().fold(0.0f64, f64::max).max(0.6);
        let mut c2 = ChartBuilder::on(&right)
            .caption("connectivity λ₂(t)", ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..f.steps as f64 * f.dt, 0.0..lmax * 1.05)
            .map_err(draw_err)?;
        c2.configure_mesh()
            .x_desc("t (s)")
            .y_desc("λ₂")
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(draw_err)?;
        c2.draw_series(LineSeries::new(
            lam.iter()
                .enumerate()
                .map(|(t, &l)| ((t + 1) as f64 * f.dt, l)),
            colour(0).stroke_width(2),
        ))
        .map_err(draw_err)?;
        // The connectivity term alone equals J* when w/(λ₂ + ε) = J*.
        let level = f.connectivity_weight / run.threshold - f.connectivity_eps;
        if level.is_finite() && level > 0.0 {
            c2.draw_series(LineSeries::new(
                [(0.0, level), (f.steps as f64 * f.dt, level)],
                FAILURE.stroke_width(1),
            ))
            .map_err(draw_err)?
            .label(format!("λ₂ = {level:.2}: connectivity term = J*"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], FAILURE));
            c2.configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    Ok(vec![("formation.svg".into(), out.into_bytes())])
}
