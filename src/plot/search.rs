//! The search picture (the thesis's Fig. 5.14): the chosen design's seeker paths, and
//! the paths of the predicted hiders that escape (their closest approach to
//! every seeker, over the whole run, stays beyond the sensing range r); the
//! hiders that are caught are drawn faintly for context.

use super::chart::{CONTEXT, FAILURE, arena_chart, colour};
use super::{Pictures, RunFolder, draw_err};
use crate::error::Result;
use crate::scenario::System;
use crate::scenario::search::{self, PER_ROBOT, Search};
use plotters::prelude::*;

/// Rebuilds the run's search system from its preset and the run's constants.
pub fn build(p: &search::Preset, run: &RunFolder) -> Result<Search> {
    let mut c = Search::constants(p);
    for (k, v) in &run.constants {
        if c.has(k) {
            c.set(k, *v)?;
        }
    }
    Search::new(p, c)
}

/// Closest approach of each hider of `hide` to any seeker of `seek`, m.
pub fn closest_approach(seek: &search::fast::Paths, hide: &search::fast::Paths) -> Vec<f64> {
    let len = seek.len;
    (0..hide.robots)
        .map(|i| {
            let mut best = f64::INFINITY;
            for j in 0..seek.robots {
                for t in 0..len {
                    let h = hide.p[i * len + t];
                    let s = seek.p[j * len + t];
                    best = best.min(((h[0] - s[0]).powi(2) + (h[1] - s[1]).powi(2)).sqrt());
                }
            }
            best
        })
        .collect()
}

/// The picture `search.svg` of a run of the search system `preset`.
pub fn plot(preset: &search::Preset, run: &RunFolder) -> Result<Pictures> {
    let s = build(preset, run)?;
    let spec = System::spec(&s);
    let theta = run.chosen_design(&spec.design_names)?;
    let (phis, _) = run.failures(&spec.exogenous_names)?;
    let seek = s.paths_value(&theta, &s.start_seek);
    let d = s.n_hide * PER_ROBOT;
    let mut escaped = 0;
    let mut hiders = Vec::new();
    for phi in phis.chunks(d) {
        let hide = s.paths_value(phi, &s.start_hide);
        let gap = closest_approach(&seek, &hide);
        for (i, &g) in gap.iter().enumerate() {
            let esc = g > s.range;
            escaped += usize::from(esc);
            hiders.push((hide.p[i * hide.len..(i + 1) * hide.len].to_vec(), esc));
        }
    }
    let (w, h) = (s.width, s.height);
    let scale = 700.0 / w.max(h);
    let size = ((w * scale) as u32 + 120, (h * scale) as u32 + 110);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let title = format!(
            "{} ({}): seekers and {escaped} escaping hiders of {} predicted failures",
            run.system,
            run.algo,
            phis.len() / d.max(1)
        );
        let mut chart = arena_chart(&root, title, w, h).map_err(draw_err)?;
        for (p, esc) in hiders
            .iter()
            .filter(|x| !x.1)
            .chain(hiders.iter().filter(|x| x.1))
        {
            let style = if *esc {
                FAILURE.stroke_width(2)
            } else {
                CONTEXT.mix(0.35).stroke_width(1)
            };
            chart
                .draw_series(LineSeries::new(p.iter().map(|q| (q[0], q[1])), style))
                .map_err(draw_err)?;
        }
        let len = seek.len;
        for j in 0..seek.robots {
            let col = colour(j);
            let path = &seek.p[j * len..(j + 1) * len];
            chart
                .draw_series(LineSeries::new(
                    path.iter().map(|q| (q[0], q[1])),
                    col.stroke_width(2),
                ))
                .map_err(draw_err)?;
            let end = path[len - 1];
            // Sensing range at the end of the path.
            chart
                .draw_series(LineSeries::new(
                    (0..=48).map(|k| {
                        let a = k as f64 / 48.0 * std::f64::consts::TAU;
                        (end[0] + s.range * a.cos(), end[1] + s.range * a.sin())
                    }),
                    col.mix(0.5),
                ))
                .map_err(draw_err)?;
            chart
                .draw_series(std::iter::once(Circle::new(
                    (path[0][0], path[0][1]),
                    4,
                    col.filled(),
                )))
                .map_err(draw_err)?;
        }
        chart
            .draw_series(std::iter::once(Text::new(
                "seekers: coloured (circle: sensing range at the end); red: escaping hiders; grey: caught",
                (-w / 2.0 + 0.02 * w, -h / 2.0 + 0.03 * h),
                ("sans-serif", 12),
            )))
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(vec![("search.svg".into(), out.into_bytes())])
}
