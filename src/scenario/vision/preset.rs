//! What the three closed-loop plants (highway, intersection, drone; thesis
//! appendix B.1.5–B.1.6) build their presets from: the preset itself (full
//! or `-quick`), the checks of their named constants, the camera's frame
//! settings, the policy and its θ₀, and the RADIUM defaults that differ
//! between the full and the quick preset.

use super::{Theta0, theta0};
use crate::config::Hyper;
use crate::error::{Error, Result};
use crate::nn::Network;
use crate::render::RenderConfig;
use crate::scenario::Constants;

/// A vision preset: the full system or its quick version.
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    /// Registry name.
    pub name: &'static str,
    /// The quick preset (16 × 16 frames, a smaller network, seeded θ₀).
    pub quick: bool,
}

/// A positive integer constant of at least `min`.
pub fn count(c: &Constants, name: &str, min: usize) -> Result<usize> {
    let v = c.get(name);
    if v.fract() != 0.0 || v < min as f64 || v > 1e6 {
        return Err(Error::input(format!(
            "--set {name}={v}: expected an integer of at least {min}"
        )));
    }
    Ok(v as usize)
}

/// A positive constant.
pub fn positive(c: &Constants, name: &str) -> Result<f64> {
    let v = c.get(name);
    if v > 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(Error::input(format!("--set {name}={v}: must be positive")))
    }
}

/// Whether the full preset of `name` starts from committed weights by
/// default (the file exists); quick presets never do.
pub fn trained_by_default(name: &str, p: &Preset) -> bool {
    !p.quick && crate::nn::weights::policy_path(name).exists()
}

/// The camera of a preset: the scene's settings at 32 × 32 (16 × 16 when
/// quick) with the `march_steps` constant.
pub fn frame_config(c: &Constants, p: &Preset, scene: RenderConfig) -> Result<RenderConfig> {
    let side = if p.quick { 16 } else { 32 };
    Ok(RenderConfig {
        height: side,
        width: side,
        march_steps: count(c, "march_steps", 1)?,
        ..scene
    })
}

/// The policy of a preset and its θ₀ (by the `theta0_trained` constant):
/// `full` or `quick` network, the committed weights of `name` or the
/// seeded initialisation on `stream`.
pub fn policy(
    name: &str,
    c: &Constants,
    p: &Preset,
    full: fn() -> Network,
    quick: fn() -> Network,
    stream: u32,
) -> Result<(Network, (Vec<f64>, Theta0))> {
    let net = if p.quick { quick() } else { full() };
    let th0 = start_weights(name, c, p.quick, &net, stream)?;
    Ok((net, th0))
}

/// θ₀ by the `theta0_trained` constant: the committed weights (an error if
/// asked for and missing), or the seeded initialisation; quick presets are
/// always seeded.
pub fn start_weights(
    name: &str,
    c: &Constants,
    quick: bool,
    net: &Network,
    stream: u32,
) -> Result<(Vec<f64>, Theta0)> {
    let want = c.get("theta0_trained");
    if want != 0.0 && want != 1.0 {
        return Err(Error::input(format!(
            "--set theta0_trained={want}: expected 0 or 1"
        )));
    }
    if quick && want == 1.0 {
        return Err(Error::input(
            "--set theta0_trained=1: a quick preset always starts from the seeded initialisation"
                .to_string(),
        ));
    }
    let got = theta0(name, net, stream, want == 1.0)?;
    if want == 1.0 && got.1 != Theta0::Trained {
        return Err(Error::input(format!(
            "--set theta0_trained=1: no trained weights at {}",
            crate::nn::weights::policy_path(name).display()
        )));
    }
    Ok(got)
}

/// J* by the `theta0_trained` constant: `trained` (recalibrated for the
/// committed weights, docs/pretrain.md) when it is 1, else `untrained`.
pub fn threshold(c: &Constants, trained: f64, untrained: f64) -> f64 {
    if c.get("theta0_trained") == 1.0 {
        trained
    } else {
        untrained
    }
}

/// The RADIUM defaults of a preset: `full` for the full system; the quick
/// preset runs N = K = n = 2 with 32 test draws and its own J*, the step
/// sizes, tempering, clip and potential weight unchanged.
pub fn hyper(p: &Preset, full: Hyper, quick_threshold: f64) -> Hyper {
    if !p.quick {
        return full;
    }
    Hyper {
        rounds: 2,
        steps: 2,
        designs: 2,
        failures: 2,
        threshold: quick_threshold,
        test_size: 32,
        ..full
    }
}
