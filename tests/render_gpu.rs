#![cfg(feature = "gpu")]
//! The GPU renderer (shaders/render.wgsl) against the CPU `f64` reference
//! on fresh random poses of every scene: the `f32` error of depth and colour.

mod common;

use failmode::backend::gpu::render::render_gpu;
use failmode::render::fast::max_abs_diff;
use failmode::render::{RenderConfig, SceneKind, render_par};

/// A deterministic spread of numbers in [−1, 1).
fn jitter(k: usize) -> f64 {
    ((k as f64 * 12.9898).sin() * 43758.5453).fract()
}

#[test]
fn gpu_frames_match_the_f64_reference() {
    let Some(engine) = common::gpu() else { return };
    let mut k = 0;
    for kind in SceneKind::ALL {
        let cfg = RenderConfig {
            height: 16,
            width: 16,
            ..kind.config()
        };
        let mut frames = Vec::new();
        for _ in 0..2 {
            let mut state = kind.start_state();
            for (i, x) in state.iter_mut().enumerate() {
                // Positions by up to ±1 m, headings by up to ±0.1 rad; speeds unchanged.
                let scale = if i % 4 == 2 { 0.1 } else { 1.0 };
                *x += scale * jitter(k);
                k += 1;
            }
            if kind == SceneKind::Drone {
                state[2] = 1.0 + 0.3 * jitter(k);
            }
            let mut phi = kind.nominal_exogenous();
            if matches!(
                kind,
                SceneKind::Drone | SceneKind::GraspBox | SceneKind::GraspMug
            ) {
                for x in phi.iter_mut() {
                    *x += 0.1 * jitter(k);
                    k += 1;
                }
            }
            frames.push(kind.build::<f64>(&state, &phi));
        }
        let gpu = render_gpu(engine, &frames, &cfg).expect("GPU render");
        for (f, g) in frames.iter().zip(&gpu) {
            let reference = render_par(&f.0, &f.1, &cfg).image;
            let worst = max_abs_diff(g, &reference);
            eprintln!(
                "{}: GPU f32 vs CPU f64, worst per channel {worst:?}",
                kind.name()
            );
            assert!(
                worst[0] < 1e-4,
                "{}: depth off by {}",
                kind.name(),
                worst[0]
            );
            assert!(
                worst[1..].iter().all(|&w| w < 2e-3),
                "{}: colour off by {worst:?}",
                kind.name()
            );
        }
    }
}
