//! The closed-loop rollout of a vision system and its derivatives (thesis
//! §5.3.1, appendix B.1.5–B.1.6):
//!
//! o₀ = render(s₀), u₀ = π_θ(o₀, x₀); for k = 0…T−1:
//! s_{k+1} = f_k(s_k, u_k, φ), r_k = r(s_k, s_{k+1}, φ), u_{k+1} = π_θ(o_{k+1}, x_{k+1});
//! after the first step whose s_{k+1} is done, every later reward is 0 and the
//! state is frozen; J = c(r₀…r_{T−1}, s_T).
//!
//! **Reverse mode (backpropagation through time).** The forward pass keeps
//! the states s_k, the actions u_k, the rewards, which steps were active and
//! every frame's per-pixel hit distances t_N; nothing of the policy. The
//! backward sweep, from k = T−1 down to 0, pulls (s̄_{k+1}, r̄_k) back through
//! the step and reward (one tape), recomputes the policy's activations from
//! the frame (shaded again from the kept t_N, on forward lanes that also give
//! the frame's Jacobian with respect to its pose z_k), pulls ū_k back through
//! the network ([`Network::vjp`]) to θ̄, ō_k and x̄_k, then ō_k through the
//! frame's Jacobian to z̄_k, and (x̄_k, z̄_k) back to s̄_k and φ̄ (one tape).
//! Memory is that record plus one step's working set ([`Footprint`]).
//!
//! **Forward mode.** [`tangent`] pushes (θ̇, φ̇) along the same loop, the
//! network's forward tangent beside the scalar pieces' dual numbers: the
//! check that the reverse sweep is the transpose of the loop.

use super::Plant;
use super::frame::{self, FrameOf, Linearised};
use crate::ad::Real;
use crate::nn::Network;
use crate::nn::compose::{self, VectorFn};

/// What the forward pass keeps for the backward sweep.
#[derive(Clone, Debug)]
pub struct Record {
    /// s₀…s_T.
    pub states: Vec<Vec<f64>>,
    /// u_k of every active step (empty for frozen steps).
    pub actions: Vec<Vec<f64>>,
    /// r₀…r_{T−1} (0 after done).
    pub rewards: Vec<f64>,
    /// Whether step k ran (was not frozen).
    pub active: Vec<bool>,
    /// The hit distances of frame o_k (row-major), for active steps.
    pub hits: Vec<Vec<f64>>,
    /// Rays whose slope floor bound, over every frame.
    pub floored_rays: usize,
    /// J.
    pub cost: f64,
}

/// The bytes of one rollout's derivative computation, as laid out here.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Footprint {
    /// The record kept over the whole rollout: states, actions, rewards,
    /// flags and hit distances (T·H·W of `f64`).
    pub record: usize,
    /// One step of the sweep, an upper bound: the network's activations and
    /// their adjoints, the image's adjoint, θ̄ and the step's own θ̄, the
    /// frame's image with its Jacobian, and the frame shaded on forward lanes.
    pub step: usize,
}

impl Footprint {
    /// Both together: the peak of one rollout with gradients.
    pub fn total(&self) -> usize {
        self.record + self.step
    }
}

/// The footprint of a plant with policy `net`, every step active, from the
/// sizes the sweep allocates: with T steps, dim s, dim u, H·W pixels, a
/// pose of nz numbers shaded on N ≥ nz lanes ([`frame::lanes`]), the
/// network's trace length A and dim θ,
///
/// - record = 8·((T + 1)·dim s + T·(dim u + 1) + T·H·W) + T (the flags)
///   + 72·(T + 1) (the headers of the per-step rows);
/// - step = 8·(2A + 4·H·W + 2·dim θ + 4·H·W·(1 + nz) + 4·H·W·(1 + N)).
///
/// The weights θ themselves belong to the population and are not counted.
pub fn footprint<P: Plant>(plant: &P, net: &Network) -> Footprint {
    let f = std::mem::size_of::<f64>();
    let t = plant.horizon();
    let cfg = plant.render_config();
    let px = cfg.height * cfg.width;
    let ds = plant.state_dim();
    let nz = plant
        .frame_params(&plant.start(), &vec![0.0; plant.exogenous_dim()])
        .len();
    let ch = crate::render::image::CHANNELS;
    let rows = 3 * std::mem::size_of::<Vec<f64>>() * (t + 1);
    let record = f * ((t + 1) * ds + t * (net.output_len() + 1) + t * px) + t + rows;
    let step = f
        * (2 * net.item_len()
            + ch * px
            + 2 * net.dim()
            + ch * px * (1 + nz)
            + ch * px * (1 + frame::lanes(nz)));
    Footprint { record, step }
}

/// Runs the loop forward in `f64` and keeps what the backward sweep needs.
pub fn forward<P: Plant>(plant: &P, net: &Network, theta: &[f64], phi: &[f64]) -> Record {
    let cfg = plant.render_config();
    let t = plant.horizon();
    let mut s = plant.start();
    let mut states = Vec::with_capacity(t + 1);
    states.push(s.clone());
    let mut rec = Record {
        states,
        actions: Vec::with_capacity(t),
        rewards: Vec::with_capacity(t),
        active: Vec::with_capacity(t),
        hits: Vec::with_capacity(t),
        floored_rays: 0,
        cost: 0.0,
    };
    let mut frozen = false;
    for k in 0..t {
        if frozen {
            rec.actions.push(Vec::new());
            rec.rewards.push(0.0);
            rec.active.push(false);
            rec.hits.push(Vec::new());
            rec.states.push(s.clone());
            continue;
        }
        let z = plant.frame_params(&s, phi);
        let (scene, cam) = plant.frame(&z);
        let hits = frame::hits(&scene, &cam, &cfg);
        let (img, floored) = frame::shade(&scene, &cam, &cfg, &hits);
        rec.floored_rays += floored;
        let x = plant.extra(&s);
        let trace = net.forward(theta, &[&img, &x]);
        let u = net.outputs(&trace);
        let next = plant.step(k, &s, &u, phi);
        let r = plant.reward(&s, &next, phi);
        frozen = plant.done(&next, phi);
        rec.actions.push(u);
        rec.rewards.push(r);
        rec.active.push(true);
        rec.hits.push(hits);
        rec.states.push(next.clone());
        s = next;
    }
    rec.cost = plant.cost(&rec.rewards, &s);
    rec
}

/// J and its gradients ∂J/∂θ (all policy weights) and ∂J/∂φ.
#[derive(Clone, Debug)]
pub struct Gradient {
    /// J.
    pub cost: f64,
    /// ∂J/∂θ.
    pub theta: Vec<f64>,
    /// ∂J/∂φ.
    pub phi: Vec<f64>,
    /// Floored rays over the rollout's frames.
    pub floored_rays: usize,
}

/// The step and reward of step k as one vector function of (s_k, u_k, φ):
/// out (s_{k+1}, r_k).
struct StepFn<'a, P> {
    plant: &'a P,
    k: usize,
    ds: usize,
    du: usize,
}

impl<P: Plant> VectorFn for StepFn<'_, P> {
    fn eval<R: Real>(&self, x: &[R]) -> Vec<R> {
        let (s, rest) = x.split_at(self.ds);
        let (u, phi) = rest.split_at(self.du);
        let mut next = self.plant.step(self.k, s, u, phi);
        let r = self.plant.reward(s, &next, phi);
        next.push(r);
        next
    }
}

/// The policy's extra inputs and the frame's pose as one vector function of
/// (s_k, φ): out (x_k, z_k).
struct SenseFn<'a, P> {
    plant: &'a P,
    ds: usize,
}

impl<P: Plant> VectorFn for SenseFn<'_, P> {
    fn eval<R: Real>(&self, x: &[R]) -> Vec<R> {
        let (s, phi) = x.split_at(self.ds);
        let mut out = self.plant.extra(s);
        out.extend(self.plant.frame_params(s, phi));
        out
    }
}

/// The cost as a vector function of (r₀…r_{T−1}, s_T).
struct CostFn<'a, P> {
    plant: &'a P,
    t: usize,
}

impl<P: Plant> VectorFn for CostFn<'_, P> {
    fn eval<R: Real>(&self, x: &[R]) -> Vec<R> {
        let (r, s) = x.split_at(self.t);
        vec![self.plant.cost(r, s)]
    }
}

struct Framed<'a, P>(&'a P);

impl<P: Plant> FrameOf for Framed<'_, P> {
    fn frame<R: Real>(&self, z: &[R]) -> (crate::render::Scene<R>, crate::render::Camera<R>) {
        self.0.frame(z)
    }
}

/// The frame of state `s` shaded from its kept hits, with its Jacobian.
fn linearised<P: Plant>(plant: &P, s: &[f64], phi: &[f64], hits: &[f64]) -> Linearised {
    let z = plant.frame_params(s, phi);
    frame::linearise(&Framed(plant), &z, &plant.render_config(), hits)
}

/// The cost's pullback: (r̄₀…r̄_{T−1}, s̄_T) of J = c(r₀…r_{T−1}, s_T).
pub fn cost_pullback<P: Plant>(plant: &P, rewards: &[f64], last: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let t = rewards.len();
    let mut cost_in = rewards.to_vec();
    cost_in.extend_from_slice(last);
    let (_, bar) = compose::vjp(&CostFn { plant, t }, &cost_in, &[1.0]);
    (bar[..t].to_vec(), bar[t..].to_vec())
}

/// The adjoints of one step's inputs, (s̄_k, ū_k, φ̄).
pub struct StepBar {
    /// s̄_k through the step and reward.
    pub state: Vec<f64>,
    /// ū_k, the adjoint of the policy's action.
    pub action: Vec<f64>,
    /// φ̄ through the step and reward.
    pub phi: Vec<f64>,
}

/// The pullback of step k's dynamics and reward: (s̄_{k+1}, r̄_k) back to
/// (s_k, u_k, φ).
pub fn step_pullback<P: Plant>(
    plant: &P,
    k: usize,
    s: &[f64],
    u: &[f64],
    phi: &[f64],
    sbar_next: &[f64],
    rbar: f64,
) -> StepBar {
    let (ds, du) = (s.len(), u.len());
    let mut x = s.to_vec();
    x.extend_from_slice(u);
    x.extend_from_slice(phi);
    let mut ybar = sbar_next.to_vec();
    ybar.push(rbar);
    let (_, b) = compose::vjp(&StepFn { plant, k, ds, du }, &x, &ybar);
    StepBar {
        state: b[..ds].to_vec(),
        action: b[ds..ds + du].to_vec(),
        phi: b[ds + du..].to_vec(),
    }
}

/// The pullback of what the policy senses besides the image and of the
/// frame's pose: (x̄_k, z̄_k) back to (s̄_k, φ̄).
pub fn sense_pullback<P: Plant>(
    plant: &P,
    s: &[f64],
    phi: &[f64],
    xbar: &[f64],
    zbar: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let ds = s.len();
    let mut sense_bar = xbar.to_vec();
    sense_bar.extend_from_slice(zbar);
    let mut sx = s.to_vec();
    sx.extend_from_slice(phi);
    let (_, b) = compose::vjp(&SenseFn { plant, ds }, &sx, &sense_bar);
    (b[..ds].to_vec(), b[ds..].to_vec())
}

/// J, ∂J/∂θ and ∂J/∂φ by backpropagation through time.
pub fn gradient<P: Plant>(plant: &P, net: &Network, theta: &[f64], phi: &[f64]) -> Gradient {
    let rec = forward(plant, net, theta, phi);
    let t = plant.horizon();
    let nx = plant.extra(&rec.states[0]).len();
    let (rbar, mut sbar) = cost_pullback(plant, &rec.rewards, &rec.states[t]);
    let mut tbar = vec![0.0; net.dim()];
    let mut pbar = vec![0.0; phi.len()];
    for k in (0..t).rev() {
        if !rec.active[k] {
            continue; // s_{k+1} = s_k: the adjoint passes unchanged.
        }
        let s = &rec.states[k];
        // Step and reward.
        let b = step_pullback(plant, k, s, &rec.actions[k], phi, &sbar, rbar[k]);
        let mut s_k = b.state;
        for (p, v) in pbar.iter_mut().zip(&b.phi) {
            *p += v;
        }
        // The policy, its activations recomputed from the frame.
        let lin = linearised(plant, s, phi, &rec.hits[k]);
        let xs = plant.extra(s);
        let trace = net.forward(theta, &[&lin.image, &xs]);
        let pb = net.vjp(theta, &trace, &b.action);
        for (a, v) in tbar.iter_mut().zip(&pb.theta) {
            *a += v;
        }
        let zbar = lin.pull(&pb.inputs[0]);
        debug_assert_eq!(pb.inputs[1].len(), nx);
        let (sb, phb) = sense_pullback(plant, s, phi, &pb.inputs[1], &zbar);
        for (a, v) in s_k.iter_mut().zip(&sb) {
            *a += v;
        }
        for (p, v) in pbar.iter_mut().zip(&phb) {
            *p += v;
        }
        sbar = s_k;
    }
    Gradient {
        cost: rec.cost,
        theta: tbar,
        phi: pbar,
        floored_rays: rec.floored_rays,
    }
}

/// J and its directional derivative along (θ̇, φ̇), by forward mode.
pub fn tangent<P: Plant>(
    plant: &P,
    net: &Network,
    theta: &[f64],
    phi: &[f64],
    theta_dot: &[f64],
    phi_dot: &[f64],
) -> (f64, f64) {
    let cfg = plant.render_config();
    let t = plant.horizon();
    let ds = plant.state_dim();
    let mut s = plant.start();
    let mut sd = vec![0.0; ds];
    let (mut r, mut rd) = (Vec::with_capacity(t), Vec::with_capacity(t));
    let mut frozen = false;
    for k in 0..t {
        if frozen {
            r.push(0.0);
            rd.push(0.0);
            continue;
        }
        let mut sx = s.clone();
        sx.extend_from_slice(phi);
        let mut sxd = sd.clone();
        sxd.extend_from_slice(phi_dot);
        let (sense, sense_d) = compose::jvp(&SenseFn { plant, ds }, &sx, &sxd);
        let nx = sense.len() - plant.frame_params(&s, phi).len();
        let (scene, cam) = plant.frame(&sense[nx..]);
        let hits = frame::hits(&scene, &cam, &cfg);
        let lin = frame::linearise(&Framed(plant), &sense[nx..], &cfg, &hits);
        let od = lin.push(&sense_d[nx..]);
        let trace = net.forward(theta, &[&lin.image, &sense[..nx]]);
        let u = net.outputs(&trace);
        let ud = net.jvp(theta, theta_dot, &trace, &[&od, &sense_d[..nx]]);
        let mut x = s.clone();
        x.extend_from_slice(&u);
        x.extend_from_slice(phi);
        let mut xd = sd.clone();
        xd.extend_from_slice(&ud);
        xd.extend_from_slice(phi_dot);
        let du = u.len();
        let (y, yd) = compose::jvp(&StepFn { plant, k, ds, du }, &x, &xd);
        r.push(y[ds]);
        rd.push(yd[ds]);
        s = y[..ds].to_vec();
        sd = yd[..ds].to_vec();
        frozen = plant.done(&s, phi);
    }
    let mut c_in = r;
    c_in.extend_from_slice(&s);
    let mut c_d = rd;
    c_d.extend_from_slice(&sd);
    let (j, jd) = compose::jvp(&CostFn { plant, t }, &c_in, &c_d);
    (j[0], jd[0])
}
