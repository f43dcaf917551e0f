//! Pictures of a vision run (the thesis's Fig. 5.9): a predicted failure of
//! the initial policy θ₀ beside the repaired policy on the same φ, each as
//! its top-down paths (the ego and the other cars, or the drone and the
//! obstacles) over a strip of the camera frames the policy saw; for the
//! grasping systems, the depth frame with the true and the predicted
//! affordances.
//!
//! The run folder fixes both rollouts: the repaired policy is the chosen
//! design of `designs.csv`, and φ is the failure of `failures.csv` that costs
//! θ₀ the most (the failures there were predicted against the designs as
//! they were repaired, the thesis's "updated challenging counterexamples").
//! A rollout whose cost exceeds J* is drawn in red, as in the thesis.
//!
//! Files: `rollouts.svg` (the figure, its frames embedded as PNG images),
//! `frames_theta0.png` and `frames_repaired.png` (every frame of each
//! rollout at the camera's resolution, [`strip`]). The SVG is written by
//! hand rather than through `plotters`, so that the plan keeps one metre
//! the same length along x and y.

use super::{Pictures, RunFolder};
use crate::error::{Error, Result};
use crate::render::png;
use crate::report::csv::Table;
use crate::scenario::vision::trace::{Footprint, Plan, Trace, Tracing};
use std::collections::HashMap;
use std::fmt::Write as _;

/// The rows of `table`'s columns `names`, by a hash of the header (a
/// policy's designs have tens of thousands of columns).
fn row_of(table: &Table, names: &[String], row: usize, file: &str) -> Result<Vec<f64>> {
    let at: HashMap<&str, usize> = table
        .columns
        .iter()
        .enumerate()
        .map(|(i, c)| (c.as_str(), i))
        .collect();
    let r = table.rows.get(row).ok_or_else(|| {
        Error::input(format!(
            "{file}: row {row} asked for, but it has {} rows (0 to {})",
            table.rows.len(),
            table.rows.len().saturating_sub(1)
        ))
    })?;
    names
        .iter()
        .map(|n| {
            at.get(n.as_str())
                .map(|&i| r[i])
                .ok_or_else(|| Error::input(format!("{file}: no column `{n}` of the system's")))
        })
        .collect()
}

/// Design `row` of a run's `designs.csv` (θ of its system).
pub fn design(run: &RunFolder, tr: &dyn Tracing, row: usize) -> Result<Vec<f64>> {
    let file = run.dir.join("designs.csv").display().to_string();
    row_of(&run.designs, &tr.spec().design_names, row, &file)
}

/// Failure `row` of a run's `failures.csv` (φ of its system).
pub fn failure(run: &RunFolder, tr: &dyn Tracing, row: usize) -> Result<Vec<f64>> {
    let file = run.dir.join("failures.csv").display().to_string();
    row_of(&run.failures, &tr.spec().exogenous_names, row, &file)
}

/// The row of `designs.csv` marked `chosen = 1` (0 when none is).
pub fn chosen_row(run: &RunFolder) -> usize {
    let t = &run.designs;
    t.col("chosen")
        .and_then(|c| t.rows.iter().position(|r| r[c] == 1.0))
        .unwrap_or(0)
}

/// The failure of the run that costs θ₀ the most (a NaN cost ranks first:
/// a rollout that blows up is the worst), with that cost.
pub fn worst_for(run: &RunFolder, tr: &dyn Tracing, theta0: &[f64]) -> Result<(usize, f64)> {
    let n = run.failures.rows.len();
    if n == 0 {
        return Err(Error::input(format!(
            "{}: failures.csv has no failures to draw",
            run.dir.display()
        )));
    }
    let mut best = (0, f64::NEG_INFINITY);
    for i in 0..n {
        let phi = failure(run, tr, i)?;
        let j = tr.cost(theta0, &phi);
        let key = if j.is_nan() { f64::INFINITY } else { j };
        if key > best.1 {
            best = (i, key);
        }
    }
    Ok(best)
}

/// An RGB image, row-major, 3 bytes per pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct Rgb {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// The bytes.
    pub bytes: Vec<u8>,
}

impl Rgb {
    fn new(width: usize, height: usize) -> Rgb {
        Rgb {
            width,
            height,
            bytes: vec![255; 3 * width * height],
        }
    }
    /// Copies `src` (w × h, `ch` = 1 or 3 bytes per pixel) with its top left
    /// corner at (`row`, `col`).
    fn blit(&mut self, row: usize, col: usize, w: usize, h: usize, ch: usize, src: &[u8]) {
        for i in 0..h {
            for j in 0..w {
                let o = 3 * ((row + i) * self.width + col + j);
                for c in 0..3 {
                    self.bytes[o + c] = src[ch * (i * w + j) + if ch == 3 { c } else { 0 }];
                }
            }
        }
    }
    /// The PNG file.
    pub fn png(&self) -> Vec<u8> {
        png::encode(self.width, self.height, 3, &self.bytes)
    }
}

/// Values in [0, 1] as grey bytes (NaN is black).
fn grey(values: &[f64]) -> Vec<u8> {
    values
        .iter()
        .map(|v| {
            if v.is_nan() {
                0
            } else {
                (v.clamp(0.0, 1.0) * 255.0).round() as u8
            }
        })
        .collect()
}

/// The strip of a trace's frames at the camera's resolution. A closed-loop
/// rollout gives the frames o₀, o₁, … left to right, the colour image in
/// the top row and the depth (near is bright, a miss black) below it:
/// (steps·W) × 2H. A grasping rollout gives its depth frame, the true
/// affordance A and the predicted P side by side: 3W × H.
pub fn strip(t: &Trace) -> Rgb {
    let (h, w) = (t.frames[0].height, t.frames[0].width);
    if let Some(a) = &t.affordance {
        let mut out = Rgb::new(3 * w, h);
        out.blit(0, 0, w, h, 1, &png::depth_bytes(&t.frames[0], t.z_max));
        out.blit(0, w, w, h, 1, &grey(&a.truth));
        out.blit(0, 2 * w, w, h, 1, &grey(&a.predicted));
        return out;
    }
    let mut out = Rgb::new(t.steps() * w, 2 * h);
    for (k, f) in t.frames.iter().enumerate() {
        out.blit(0, k * w, w, h, 3, &png::rgb_bytes(f));
        out.blit(h, k * w, w, h, 1, &png::depth_bytes(f, t.z_max));
    }
    out
}

/// Standard base64 of `bytes` (for images embedded in SVG).
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// An `<image>` element showing `img` scaled to `w` × `h` at (`x`, `y`).
fn image_el(out: &mut String, img: &Rgb, x: f64, y: f64, w: f64, h: f64) {
    let _ = writeln!(
        out,
        r#"<image x="{x:.1}" y="{y:.1}" width="{w:.1}" height="{h:.1}" style="image-rendering:pixelated" preserveAspectRatio="none" href="data:image/png;base64,{}"/>"#,
        base64(&img.png())
    );
}

fn text(out: &mut String, x: f64, y: f64, size: f64, s: &str) {
    let s = s
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;");
    let _ = writeln!(
        out,
        r#"<text x="{x:.1}" y="{y:.1}" font-family="sans-serif" font-size="{size}">{s}</text>"#
    );
}

fn hex(rgb: [f64; 3]) -> String {
    let b = |v: f64| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    format!("#{:02x}{:02x}{:02x}", b(rgb[0]), b(rgb[1]), b(rgb[2]))
}

/// Red for a failure, blue otherwise (the thesis draws failures in red).
fn path_colour(failed: bool) -> &'static str {
    if failed { "#d62728" } else { "#1f77b4" }
}

/// The world box both plans show: every track point and each plan's view,
/// with a margin of 10 % (at least 2 m).
fn extent(plans: &[&Plan]) -> [f64; 4] {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in plans {
        x0 = x0.min(p.view[0]);
        x1 = x1.max(p.view[1]);
        y0 = y0.min(p.view[2]);
        y1 = y1.max(p.view[3]);
        for t in &p.tracks {
            for q in t
                .points
                .iter()
                .filter(|q| q[0].is_finite() && q[1].is_finite())
            {
                x0 = x0.min(q[0]);
                x1 = x1.max(q[0]);
                y0 = y0.min(q[1]);
                y1 = y1.max(q[1]);
            }
        }
    }
    if !x0.is_finite() {
        return [-10.0, 10.0, -10.0, 10.0];
    }
    let m = (0.1 * (x1 - x0).max(y1 - y0)).max(2.0);
    [x0 - m, x1 + m, y0 - m, y1 + m]
}

/// One plan drawn in the box (`px`, `py`, `pw`, `ph`) of the figure for the
/// world box `ext`. Each track is one `<polyline class="track">` with one
/// point per state visited.
fn plan_svg(out: &mut String, id: &str, plan: &Plan, ext: [f64; 4], at: [f64; 4], failed: bool) {
    let [px, py, pw, ph] = at;
    let s = pw / (ext[1] - ext[0]);
    let map = |q: [f64; 2]| (px + (q[0] - ext[0]) * s, py + (ext[3] - q[1]) * s);
    let _ = writeln!(
        out,
        r#"<clipPath id="{id}"><rect x="{px:.1}" y="{py:.1}" width="{pw:.1}" height="{ph:.1}"/></clipPath>"#
    );
    let _ = writeln!(out, r#"<g clip-path="url(#{id})">"#);
    let ground = hex(crate::render::scenes::car::ground_rgb());
    let _ = writeln!(
        out,
        r#"<rect x="{px:.1}" y="{py:.1}" width="{pw:.1}" height="{ph:.1}" fill="{ground}"/>"#
    );
    for f in &plan.footprints {
        match f {
            Footprint::Polygon { corners, rgb, .. } => {
                let pts: Vec<String> = corners
                    .iter()
                    .map(|&q| {
                        let (x, y) = map(q);
                        format!("{x:.2},{y:.2}")
                    })
                    .collect();
                let _ = writeln!(
                    out,
                    r#"<polygon class="shape" points="{}" fill="{}"/>"#,
                    pts.join(" "),
                    hex(*rgb)
                );
            }
            Footprint::Disc {
                centre,
                radius,
                rgb,
                ..
            } => {
                let (x, y) = map(*centre);
                let _ = writeln!(
                    out,
                    r#"<circle class="shape" cx="{x:.2}" cy="{y:.2}" r="{:.2}" fill="{}"/>"#,
                    radius * s,
                    hex(*rgb)
                );
            }
        }
    }
    for (k, t) in plan.tracks.iter().enumerate() {
        let (colour, dash) = if k == 0 {
            (path_colour(failed), "")
        } else {
            ("#444444", r#" stroke-dasharray="4 3""#)
        };
        let pts: Vec<String> = t
            .points
            .iter()
            .map(|&q| {
                let (x, y) = map(q);
                format!("{x:.2},{y:.2}")
            })
            .collect();
        let _ = writeln!(
            out,
            r#"<polyline class="track" data-label="{}" points="{}" fill="none" stroke="{colour}" stroke-width="2"{dash}/>"#,
            t.label,
            pts.join(" ")
        );
        let (x, y) = map(t.points[0]);
        let _ = writeln!(
            out,
            r#"<circle cx="{x:.2}" cy="{y:.2}" r="3" fill="{colour}"/>"#
        );
        let end = *t.points.last().expect("one point at least");
        let (ex, ey) = map(end);
        if let Some([l, w]) = t.body {
            let (c, sn) = (t.heading.cos(), t.heading.sin());
            let pts: Vec<String> = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
                .iter()
                .map(|(a, b)| {
                    let q = [
                        end[0] + a * l / 2.0 * c - b * w / 2.0 * sn,
                        end[1] + a * l / 2.0 * sn + b * w / 2.0 * c,
                    ];
                    let (x, y) = map(q);
                    format!("{x:.2},{y:.2}")
                })
                .collect();
            let _ = writeln!(
                out,
                r#"<polygon points="{}" fill="none" stroke="{colour}" stroke-width="2"/>"#,
                pts.join(" ")
            );
        } else if k == 0 {
            // The scene draws the other agents where they end; mark the
            // first agent's end.
            let _ = writeln!(
                out,
                r#"<circle cx="{ex:.2}" cy="{ey:.2}" r="4" fill="none" stroke="{colour}" stroke-width="2"/>"#
            );
        }
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" font-family="sans-serif" font-size="10" fill="{colour}">{}</text>"#,
            ex + 5.0,
            ey - 5.0,
            t.label
        );
    }
    let _ = writeln!(out, "</g>");
    let _ = writeln!(
        out,
        r#"<rect x="{px:.1}" y="{py:.1}" width="{pw:.1}" height="{ph:.1}" fill="none" stroke="black"/>"#
    );
}

/// The frames shown under a plan: at most `most`, evenly spread over the
/// rollout, first and last included.
fn shown(steps: usize, most: usize) -> Vec<usize> {
    if steps <= most {
        return (0..steps).collect();
    }
    let mut v: Vec<usize> = (0..most)
        .map(|i| (i as f64 * (steps - 1) as f64 / (most - 1) as f64).round() as usize)
        .collect();
    v.dedup();
    v
}

/// One frame of a trace as its colour and depth images.
fn frame_images(t: &Trace, k: usize) -> (Rgb, Rgb) {
    let f = &t.frames[k];
    let (h, w) = (f.height, f.width);
    let mut c = Rgb::new(w, h);
    c.blit(0, 0, w, h, 3, &png::rgb_bytes(f));
    let mut d = Rgb::new(w, h);
    d.blit(0, 0, w, h, 1, &png::depth_bytes(f, t.z_max));
    (c, d)
}

/// One grey image (H × W values in [0, 1]) as an RGB image.
fn grey_image(values: &[f64], h: usize, w: usize) -> Rgb {
    let mut g = Rgb::new(w, h);
    g.blit(0, 0, w, h, 1, &grey(values));
    g
}

/// What a panel says about its rollout.
struct Panel<'a> {
    title: String,
    trace: &'a Trace,
    failed: bool,
}

const PANEL: f64 = 460.0;
const GAP: f64 = 30.0;
const FRAMES_SHOWN: usize = 8;

/// The figure of two closed-loop rollouts side by side.
fn loop_figure(head: &str, panels: &[Panel]) -> String {
    let plans: Vec<&Plan> = panels
        .iter()
        .filter_map(|p| p.trace.plan.as_ref())
        .collect();
    let ext = extent(&plans);
    let (ew, eh) = (ext[1] - ext[0], ext[3] - ext[2]);
    let (pw, ph) = if eh > ew {
        (PANEL * ew / eh, PANEL)
    } else {
        (PANEL, PANEL * eh / ew)
    };
    let cell = PANEL / FRAMES_SHOWN as f64 - 4.0;
    let top = 50.0;
    let strip_y = top + ph + 30.0;
    let height = strip_y + 2.0 * cell + 40.0;
    let width = GAP + panels.len() as f64 * (PANEL + GAP);
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}">"#
    );
    let _ = writeln!(
        out,
        r#"<rect x="0" y="0" width="{width:.0}" height="{height:.0}" fill="white"/>"#
    );
    text(&mut out, GAP, 20.0, 14.0, head);
    for (i, p) in panels.iter().enumerate() {
        let x = GAP + i as f64 * (PANEL + GAP);
        let _ = writeln!(
            out,
            r#"<g class="panel" data-steps="{}" data-failed="{}">"#,
            p.trace.steps(),
            p.failed
        );
        text(&mut out, x, top - 10.0, 12.0, &p.title);
        if let Some(plan) = &p.trace.plan {
            plan_svg(
                &mut out,
                &format!("plan{i}"),
                plan,
                ext,
                [x, top, pw, ph],
                p.failed,
            );
        }
        let ks = shown(p.trace.steps(), FRAMES_SHOWN);
        text(
            &mut out,
            x,
            strip_y - 8.0,
            11.0,
            &format!(
                "camera frames the policy saw ({} of {} steps; colour above, depth below)",
                ks.len(),
                p.trace.steps()
            ),
        );
        for (n, &k) in ks.iter().enumerate() {
            let fx = x + n as f64 * (cell + 4.0);
            let (c, d) = frame_images(p.trace, k);
            image_el(&mut out, &c, fx, strip_y, cell, cell);
            image_el(&mut out, &d, fx, strip_y + cell + 2.0, cell, cell);
            text(
                &mut out,
                fx,
                strip_y + 2.0 * cell + 14.0,
                10.0,
                &format!("k = {k}"),
            );
        }
        let _ = writeln!(out, "</g>");
    }
    let _ = writeln!(out, "</svg>");
    out
}

/// The figure of two grasping rollouts, one row each: depth, A, P.
fn grasp_figure(head: &str, panels: &[Panel]) -> String {
    let cell = 140.0;
    let row_h = cell + 50.0;
    let width = (GAP + 3.0 * (cell + GAP)).max(660.0);
    let height = 50.0 + panels.len() as f64 * row_h;
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}">"#
    );
    let _ = writeln!(
        out,
        r#"<rect x="0" y="0" width="{width:.0}" height="{height:.0}" fill="white"/>"#
    );
    text(&mut out, GAP, 20.0, 14.0, head);
    for (i, p) in panels.iter().enumerate() {
        let y = 40.0 + i as f64 * row_h;
        let _ = writeln!(
            out,
            r#"<g class="panel" data-steps="{}" data-failed="{}">"#,
            p.trace.steps(),
            p.failed
        );
        let _ = writeln!(
            out,
            r#"<text x="{GAP}" y="{:.1}" font-family="sans-serif" font-size="12" fill="{}">{}</text>"#,
            y + 14.0,
            path_colour(p.failed),
            p.title
        );
        let f = &p.trace.frames[0];
        let (h, w) = (f.height, f.width);
        let a = p.trace.affordance.as_ref().expect("a grasping trace");
        let mut depth = Rgb::new(w, h);
        depth.blit(0, 0, w, h, 1, &png::depth_bytes(f, p.trace.z_max));
        let images = [
            ("depth (the network's input)", depth),
            ("true affordance A", grey_image(&a.truth, h, w)),
            ("predicted affordance P", grey_image(&a.predicted, h, w)),
        ];
        for (n, (label, img)) in images.iter().enumerate() {
            let x = GAP + n as f64 * (cell + GAP);
            text(&mut out, x, y + 32.0, 11.0, label);
            image_el(&mut out, img, x, y + 38.0, cell, cell);
        }
        let _ = writeln!(out, "</g>");
    }
    let _ = writeln!(out, "</svg>");
    out
}

/// "J = 6.120 > J* = 5.3, fails" or "J = 4.000 ≤ J* = 5.3".
fn verdict(j: f64, threshold: f64) -> (String, bool) {
    let failed = j.is_nan() || j > threshold;
    let s = if failed {
        format!("J = {j:.4} > J* = {threshold}: fails")
    } else {
        format!("J = {j:.4} ≤ J* = {threshold}")
    };
    (s, failed)
}

/// The pictures of a vision run, its system's rollouts traced by `tr`
/// (built from the run's constants).
pub fn plot(run: &RunFolder, tr: &dyn Tracing) -> Result<Pictures> {
    let theta0 = tr
        .nominal_design()
        .ok_or_else(|| Error::input(format!("{}: the system has no θ₀ to draw", run.system)))?;
    let (i, _) = worst_for(run, tr, &theta0)?;
    let phi = failure(run, tr, i)?;
    let j = chosen_row(run);
    let repaired = design(run, tr, j)?;
    let before = tr.trace(&theta0, &phi);
    let after = tr.trace(&repaired, &phi);
    let (v0, f0) = verdict(before.cost, run.threshold);
    let (v1, f1) = verdict(after.cost, run.threshold);
    let panels = [
        Panel {
            title: format!("θ₀ on predicted failure {i} (failures.csv): {v0}"),
            trace: &before,
            failed: f0,
        },
        Panel {
            title: format!("repaired θ (designs.csv row {j}) on the same φ: {v1}"),
            trace: &after,
            failed: f1,
        },
    ];
    let head = format!(
        "{} ({}): a predicted failure and the repaired policy on the same φ",
        run.system, run.algo
    );
    let svg = if before.affordance.is_some() {
        grasp_figure(&head, &panels)
    } else {
        loop_figure(&head, &panels)
    };
    Ok(vec![
        ("rollouts.svg".to_string(), svg.into_bytes()),
        ("frames_theta0.png".to_string(), strip(&before).png()),
        ("frames_repaired.png".to_string(), strip(&after).png()),
    ])
}
