//! The grasping systems `grasp-box` and `grasp-mug` (thesis §5.3.1,
//! appendix B.1.4) and their `-quick` presets: one depth frame of a box or
//! a mug on a table, partly hidden by a distractor, goes through the
//! affordance network, whose output P is scored against the affordance A
//! rendered from the same frame. The definitions, with what follows the
//! authors' reference and what is chosen here: docs/reference/systems.md#grasp.
//!
//! - θ: the network's weights (255,745 for the U-net of
//!   [`crate::nn::policies::grasp()`]; 47,105 for the quick network of
//!   [`quick_network`]), starting at θ₀ (the committed trained weights, or
//!   the seeded initialisation).
//! - φ = (x, y, ψ, φ_d): the object's position and heading on the table and
//!   the distractor's lateral position, with independent Gaussian priors
//!   x, y ~ N(0, 0.1²), ψ ~ N(π/2, (π/4)²), φ_d ~ N(−0.5, 0.5²), their log
//!   densities summed.
//! - J(θ, φ) = (1/HW) Σ_ij (A_ij − P_ij)², the mean squared error over the
//!   H × W image (64 × 64; 16 × 16 for the quick presets); failure iff
//!   J > J* = 0.003. There is no dynamics (T = 1).
//! - The θ prior is the block mean (1/B) Σ_b (1/n_b) Σ_{k∈b} log N(θ_k −
//!   θ₀,k; 0, 1) of [`Layout::log_prior`]; every design chain starts at θ₀.
//!
//! A θ or φ with a non-finite entry gives J = NaN (and NaN gradients), which
//! the samplers count as a rejected proposal; the network is not run on it
//! (a ReLU would map a NaN weight's output to 0 and hide it).
//!
//! Gradients: with respect to θ by the network's VJP; with respect to φ by
//! the renderer's implicit step. A single pair records the frame on the
//! reverse-mode tape and pulls the adjoints (ȳ of the network's depth input,
//! and ∂J/∂A) back through it as [`crate::nn::compose`] describes; a cost
//! matrix instead takes the frame's Jacobian with respect to the four φ
//! coordinates once per φ (one forward pass on `Dual<4>`) and reuses it for
//! every design. Frames and network passes run in parallel, each computed
//! alone, so results do not depend on the thread count.

use crate::ad::{Dual, Real, Var};
use crate::config::Hyper;
use crate::error::{Error, Result};
use crate::nn::Network;
use crate::nn::activation::Kind::{Relu, Sigmoid};
use crate::nn::compose::{self, VectorFn};
use crate::nn::conv::Conv2d;
use crate::nn::conv_transpose::ConvTranspose2d;
use crate::nn::layout::Layout;
use crate::nn::policies::Policy;
use crate::nn::weights;
use crate::prior::{self, Lanes, Prior, SharedPrior};
use crate::render::frame::{RenderConfig, render};
use crate::render::scenes::grasp::{self as scene, GraspPose, Object};
use crate::rng::PhiloxSeq;
use crate::scenario::{Constants, Evals, Scenario, Spec, Wrt};
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
use std::sync::Arc;

/// The failure threshold J* on the mean squared affordance error.
pub const THRESHOLD: f64 = 0.003;
/// Side of the quick presets' images.
pub const QUICK_SIDE: usize = 16;
/// Means of the φ prior: x, y, ψ, φ_d.
pub const PRIOR_MEAN: [f64; 4] = [0.0, 0.0, FRAC_PI_2, -0.5];
/// Standard deviations of the φ prior.
pub const PRIOR_STD: [f64; 4] = [0.1, 0.1, FRAC_PI_4, 0.5];
/// The name θ₀'s file has under `data/policies/`.
pub const NETWORK_FILE: &str = "grasp";

/// One of the four registered grasp systems.
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    /// Registry name.
    pub name: &'static str,
    /// The object on the table.
    pub object: Object,
    /// The quick preset (16 × 16 images, the small network, n = K = N = 2).
    pub quick: bool,
}

/// `grasp-box`, `grasp-mug`, `grasp-box-quick`, `grasp-mug-quick`.
pub const PRESETS: [Preset; 4] = [
    Preset {
        name: "grasp-box",
        object: Object::Box,
        quick: false,
    },
    Preset {
        name: "grasp-mug",
        object: Object::Mug,
        quick: false,
    },
    Preset {
        name: "grasp-box-quick",
        object: Object::Box,
        quick: true,
    },
    Preset {
        name: "grasp-mug-quick",
        object: Object::Mug,
        quick: true,
    },
];

/// The quick presets' network on 1 × 16 × 16 depth: the U-net of
/// [`crate::nn::policies::grasp()`] with 3 × 3 kernels, stride 2, encoder
/// 16 → 7 → 3 → 1, decoder 1 → 3 → 7 → 16 (p_out 0, 0, 1). dim θ = 47,105.
pub fn quick_network() -> Network {
    let n = QUICK_SIDE;
    let mut b = Network::builder("grasp-quick", &[n * n]);
    let e1 = b.conv("enc1", Conv2d::new(1, 32, n, 3, 2), 0);
    let e1 = b.activation(Relu, e1);
    let e2 = b.conv("enc2", Conv2d::new(32, 32, 7, 3, 2), e1);
    let e2 = b.activation(Relu, e2);
    let e3 = b.conv("enc3", Conv2d::new(32, 32, 3, 3, 2), e2);
    let e3 = b.activation(Relu, e3);
    let d1 = b.conv_transpose("dec1", ConvTranspose2d::new(32, 32, 1, 3, 2, 0), e3);
    let d1 = b.activation(Relu, d1);
    let x2 = b.concat(&[d1, e2]);
    let d2 = b.conv_transpose("dec2", ConvTranspose2d::new(64, 32, 3, 3, 2, 0), x2);
    let d2 = b.activation(Relu, d2);
    let x3 = b.concat(&[d2, e1]);
    let d3 = b.conv_transpose("dec3", ConvTranspose2d::new(64, 1, 7, 3, 2, 1), x3);
    let out = b.activation(Sigmoid, d3);
    b.finish(out)
}

/// The network of a preset: the full U-net, or the quick one.
pub fn network(quick: bool) -> Network {
    if quick {
        quick_network()
    } else {
        crate::nn::policies::grasp()
    }
}

/// The camera and march settings: the grasp scene's, with 16 × 16 pixels for
/// the quick presets.
pub fn render_config(quick: bool) -> RenderConfig {
    let mut c = scene::CONFIG;
    if quick {
        c.height = QUICK_SIDE;
        c.width = QUICK_SIDE;
    }
    c
}

/// The seeded initial θ of a network (seed 0, the grasp policy's stream).
pub fn seeded_theta(net: &Network) -> Vec<f64> {
    net.init(0, Policy::Grasp.init_stream())
}

/// θ₀ and whether it is trained: the committed weights for the full
/// network when the repository has them, else (and always for the quick
/// network) the seeded initialisation.
pub fn theta0(quick: bool) -> Result<(Vec<f64>, bool)> {
    let net = network(quick);
    if !quick {
        if let Some(t) = weights::committed_theta0(NETWORK_FILE, net.dim())? {
            return Ok((t, true));
        }
    }
    Ok((seeded_theta(&net), false))
}

/// θ₀ as the `theta0_trained` constant asks: 1 the committed weights (an
/// error where there are none, or for a quick preset), 0 the seeded
/// initialisation.
pub fn theta0_by(c: &Constants, quick: bool) -> Result<(Vec<f64>, bool)> {
    let want = c.get("theta0_trained");
    if want != 0.0 && want != 1.0 {
        return Err(Error::input(format!(
            "--set theta0_trained={want}: expected 0 or 1"
        )));
    }
    if want == 0.0 {
        return Ok((seeded_theta(&network(quick)), false));
    }
    if quick {
        return Err(Error::input(
            "--set theta0_trained=1: a quick preset always starts from the seeded initialisation"
                .to_string(),
        ));
    }
    match theta0(false)? {
        (t, true) => Ok((t, true)),
        _ => Err(Error::input(format!(
            "--set theta0_trained=1: no trained weights at {}",
            weights::policy_path(NETWORK_FILE).display()
        ))),
    }
}

/// What the network sees and what it should say for one φ: the depth
/// channel (the network's input) and the affordance A, each H·W values.
#[derive(Clone, Copy, Debug)]
pub struct Observe {
    /// The object on the table.
    pub object: Object,
    /// Image size and march settings.
    pub config: RenderConfig,
}

impl Observe {
    /// Depth and A of one frame, rendered on the calling thread.
    pub fn frame<R: Real>(&self, phi: &[R]) -> (Vec<R>, Vec<R>) {
        let sc = scene::scene(self.object, &GraspPose::from_phi(phi));
        let f = render(&sc, &scene::camera::<R>(), &self.config);
        let n = self.config.height * self.config.width;
        let depth = f.image.data[..n].to_vec();
        (depth, scene::affordance(&f.image))
    }
}

impl VectorFn for Observe {
    /// [depth, A], each H·W values.
    fn eval<R: Real>(&self, x: &[R]) -> Vec<R> {
        let (mut d, a) = self.frame(x);
        d.extend(a);
        d
    }
}

/// J = mean((A − P)²) and ∂J/∂P = −2(A − P)/n.
pub fn mse_and_adjoint(a: &[f64], p: &[f64]) -> (f64, Vec<f64>) {
    let n = a.len() as f64;
    let j = a.iter().zip(p).map(|(a, p)| (a - p) * (a - p)).sum::<f64>() / n;
    let ybar = a.iter().zip(p).map(|(a, p)| -2.0 * (a - p) / n).collect();
    (j, ybar)
}

/// The block-mean Gaussian prior around θ₀ of [`Layout::log_prior`], as a
/// [`Prior`]: each entry of block b has variance B·n_b about θ₀.
#[derive(Clone, Debug)]
pub struct BlockMeanPrior {
    layout: Layout,
    theta0: Arc<Vec<f64>>,
}

impl BlockMeanPrior {
    /// The prior of a network's θ around `theta0`.
    pub fn new(layout: Layout, theta0: Arc<Vec<f64>>) -> BlockMeanPrior {
        BlockMeanPrior { layout, theta0 }
    }
}

impl Prior for BlockMeanPrior {
    fn dim(&self) -> usize {
        self.layout.dim()
    }
    fn can_sample(&self) -> bool {
        true
    }
    fn log_density(&self, x: &[f64]) -> f64 {
        self.layout.log_prior(x, &self.theta0)
    }
    fn log_density_dual(&self, x: &[Lanes]) -> Lanes {
        self.layout.log_prior_generic(x, &self.theta0)
    }
    fn log_density_var(&self, x: &[Var]) -> Var {
        self.layout.log_prior_generic(x, &self.theta0)
    }
    fn log_density_grad(&self, x: &[f64], grad: &mut [f64]) -> f64 {
        grad.copy_from_slice(&self.layout.grad_log_prior(x, &self.theta0));
        self.layout.log_prior(x, &self.theta0)
    }
    fn sample(&self, rng: &mut PhiloxSeq, out: &mut [f64]) {
        let nb = self.layout.blocks().len() as f64;
        for b in self.layout.blocks() {
            let sd = (nb * b.len as f64).sqrt();
            for k in b.offset..b.offset + b.len {
                out[k] = self.theta0[k] + sd * rng.normal();
            }
        }
    }
    fn bounds(&self) -> Vec<(f64, f64)> {
        vec![(f64::NEG_INFINITY, f64::INFINITY); self.dim()]
    }
}

/// A grasp system: the scene, the network and θ₀.
pub struct Grasp {
    observe: Observe,
    net: Network,
    theta0: Arc<Vec<f64>>,
    trained: bool,
    spec: Spec,
}

impl Grasp {
    /// The constants of a grasp preset: `theta0_trained`, 1 where the full
    /// network's weights are committed.
    pub fn constants(preset: &Preset) -> Constants {
        let trained = !preset.quick && weights::policy_path(NETWORK_FILE).exists();
        Constants::default().with(
            "theta0_trained",
            trained as u8 as f64,
            "1: θ₀ from data/policies/grasp.theta0.f32; 0: the seeded, untrained initialisation",
        )
    }

    /// Builds a preset: θ₀ as the `theta0_trained` constant says
    /// ([`theta0_by`]).
    pub fn new(preset: &Preset, c: Constants) -> Result<Grasp> {
        let (theta0, trained) = theta0_by(&c, preset.quick)?;
        Ok(Grasp::with_theta0(preset, c, theta0, trained))
    }

    /// A preset started at a given θ₀ (`trained` says whether it was
    /// trained, for the summary).
    pub fn with_theta0(preset: &Preset, c: Constants, theta0: Vec<f64>, trained: bool) -> Grasp {
        let net = network(preset.quick);
        assert_eq!(theta0.len(), net.dim(), "θ₀ has the network's length");
        let observe = Observe {
            object: preset.object,
            config: render_config(preset.quick),
        };
        let theta0 = Arc::new(theta0);
        let design_names = net
            .layout()
            .blocks()
            .iter()
            .flat_map(|b| (0..b.len).map(move |k| format!("{}[{k}]", b.name)))
            .collect();
        let object = match preset.object {
            Object::Box => "box",
            Object::Mug => "mug",
        };
        let side = observe.config.height;
        let summary = format!(
            "affordance network ({} weights) on a {side}×{side} depth frame of a {object} behind a distractor; J = MSE of the affordances (B.1.4){}",
            net.dim(),
            if trained {
                " (θ₀ trained: the committed weights in data/policies/)"
            } else {
                "; θ₀ untrained (seeded initialisation)"
            }
        );
        let defaults = if preset.quick {
            Hyper {
                rounds: 2,
                steps: 2,
                designs: 2,
                failures: 2,
                test_size: 32,
                ..grasp_defaults()
            }
        } else {
            grasp_defaults()
        };
        let spec = Spec {
            name: preset.name.into(),
            summary,
            design_names,
            exogenous_names: ["x", "y", "psi", "distractor"]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            design_prior: SharedPrior::new(BlockMeanPrior::new(
                net.layout().clone(),
                theta0.clone(),
            )),
            exogenous_prior: prior::gaussian(PRIOR_MEAN.to_vec(), PRIOR_STD.to_vec()),
            defaults,
            constants: c,
        };
        Grasp {
            observe,
            net,
            theta0,
            trained,
            spec,
        }
    }

    /// The network.
    pub fn network(&self) -> &Network {
        &self.net
    }
    /// θ₀.
    pub fn theta0(&self) -> &[f64] {
        &self.theta0
    }
    /// Whether θ₀ is trained weights (not the seeded initialisation).
    pub fn trained(&self) -> bool {
        self.trained
    }
    /// The frame renderer of this system.
    pub fn observer(&self) -> &Observe {
        &self.observe
    }

    /// Depth and A of every φ, in parallel (all NaN for a non-finite φ).
    fn frames(&self, phis: &[f64]) -> Vec<(Vec<f64>, Vec<f64>)> {
        let n = self.observe.config.height * self.observe.config.width;
        phis.par_chunks(4)
            .map(|phi| {
                if finite(phi) {
                    self.observe.frame(phi)
                } else {
                    (vec![f64::NAN; n], vec![f64::NAN; n])
                }
            })
            .collect()
    }

    /// The frame's Jacobian with respect to φ for every φ, in parallel:
    /// values and 4 tangents of [depth, A].
    fn jacobians(&self, phis: &[f64]) -> Vec<Vec<Dual<4>>> {
        let n = 2 * self.observe.config.height * self.observe.config.width;
        phis.par_chunks(4)
            .map(|phi| {
                if !finite(phi) {
                    return vec![Dual::constant(f64::NAN); n];
                }
                let x: Vec<Dual<4>> = (0..4)
                    .map(|k| {
                        let mut z = Dual::constant(phi[k]);
                        z.d[k] = 1.0;
                        z
                    })
                    .collect();
                self.observe.eval(&x)
            })
            .collect()
    }
}

/// Whether every entry is finite.
fn finite(x: &[f64]) -> bool {
    x.iter().all(|v| v.is_finite())
}

/// The defaults of the full presets: N = K = n = 5, λ_φ = 10⁻³,
/// λ_θ = 10⁻⁵, α = 40, L = 10, clip √dim, no quenching, J* = 0.003.
fn grasp_defaults() -> Hyper {
    Hyper {
        rounds: 5,
        steps: 5,
        designs: 5,
        failures: 5,
        step_design: 1e-5,
        step_exogenous: 1e-3,
        temper: true,
        alpha: 40.0,
        quench: 0,
        clip: 1.0,
        potential: 10.0,
        threshold: THRESHOLD,
        test_size: 1000,
        ..Hyper::default()
    }
}

impl Scenario for Grasp {
    fn spec(&self) -> &Spec {
        &self.spec
    }

    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64 {
        self.cost_matrix(theta, phi, Wrt::None).cost[0]
    }

    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        if !(finite(theta) && finite(phi)) {
            grad.fill(f64::NAN);
            return f64::NAN;
        }
        let (depth, a) = self.observe.frame(phi);
        let tr = self.net.forward(theta, &[&depth]);
        let p = self.net.outputs(&tr);
        let (j, ybar) = mse_and_adjoint(&a, &p);
        match wrt {
            Wrt::None => {}
            Wrt::Design => {
                let pb = self.net.vjp(theta, &tr, &ybar);
                grad.copy_from_slice(&pb.theta);
            }
            Wrt::Exogenous => {
                let pb = self.net.vjp(theta, &tr, &ybar);
                let mut bar = pb.inputs[0].clone();
                bar.extend(ybar.iter().map(|y| -y));
                let (_, g) = compose::vjp(&self.observe, phi, &bar);
                grad.copy_from_slice(&g);
            }
        }
        j
    }

    fn cost_matrix(&self, thetas: &[f64], phis: &[f64], wrt: Wrt) -> Evals {
        let d = self.net.dim();
        let (n, m) = (thetas.len() / d, phis.len() / 4);
        let npix = self.observe.config.height * self.observe.config.width;
        let dim = match wrt {
            Wrt::None => 0,
            Wrt::Design => d,
            Wrt::Exogenous => 4,
        };
        let mut ev = Evals::new(n, m, dim);
        let (depths, affs, jac) = if wrt == Wrt::Exogenous {
            let jac = self.jacobians(phis);
            let depth = jac
                .iter()
                .flat_map(|f| f[..npix].iter().map(|z| z.v))
                .collect::<Vec<f64>>();
            let a = jac
                .iter()
                .flat_map(|f| f[npix..].iter().map(|z| z.v))
                .collect::<Vec<f64>>();
            (depth, a, jac)
        } else {
            let fr = self.frames(phis);
            let depth = fr.iter().flat_map(|f| f.0.iter().copied()).collect();
            let a = fr.iter().flat_map(|f| f.1.iter().copied()).collect();
            (depth, a, Vec::new())
        };
        for j in 0..n {
            let theta = &thetas[j * d..(j + 1) * d];
            if !finite(theta) {
                ev.cost[j * m..(j + 1) * m].fill(f64::NAN);
                ev.grad[j * m * dim..(j + 1) * m * dim].fill(f64::NAN);
                continue;
            }
            let tr = self.net.forward(theta, &[&depths]);
            let p = self.net.outputs(&tr);
            let mut ybar = vec![0.0; m * npix];
            for i in 0..m {
                let r = i * npix..(i + 1) * npix;
                let (c, yb) = mse_and_adjoint(&affs[r.clone()], &p[r.clone()]);
                ev.cost[j * m + i] = c;
                ybar[r].copy_from_slice(&yb);
            }
            match wrt {
                Wrt::None => {}
                Wrt::Design => {
                    let pb = self.net.vjp(theta, &tr, &ybar);
                    ev.grad[j * m * d..(j + 1) * m * d].copy_from_slice(&pb.theta);
                }
                Wrt::Exogenous => {
                    let pb = self.net.vjp(theta, &tr, &ybar);
                    let dbar = &pb.inputs[0];
                    for i in 0..m {
                        let f = &jac[i];
                        let g = &mut ev.grad[(j * m + i) * 4..][..4];
                        for (k, gk) in g.iter_mut().enumerate() {
                            let mut s = 0.0;
                            for q in 0..npix {
                                s += dbar[i * npix + q] * f[q].d[k]
                                    - ybar[i * npix + q] * f[npix + q].d[k];
                            }
                            *gk = s;
                        }
                    }
                }
            }
        }
        ev
    }

    fn nominal_design(&self) -> Option<Vec<f64>> {
        Some(self.theta0.to_vec())
    }

    fn initial_designs(&self, _seed: u64, n: usize) -> Option<Vec<f64>> {
        let mut out = Vec::with_capacity(n * self.theta0.len());
        for _ in 0..n {
            out.extend_from_slice(&self.theta0);
        }
        Some(out)
    }
    fn confirm_draws(&self) -> usize {
        super::VISION_CONFIRM_DRAWS
    }
}
