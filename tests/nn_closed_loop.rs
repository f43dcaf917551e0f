//! A closed loop through a camera, a convolutional policy and dynamics,
//! differentiated with respect to θ and the initial state by mixing the
//! scalar tape (camera, dynamics, cost), forward tangents and the layers'
//! VJPs and tangents, against central differences of the whole loop.
//!
//! Toy loop, T steps: state s = (p, v); camera: an 8 × 8 image of a blob at
//! row p, pixel[i][j] = exp(−((i − p)² + (j − 3.5)²)/4); policy: conv 1 → 2,
//! k 3, tanh, flatten, the speed v appended, linear 73 → 1: u; dynamics
//! p' = p + dt·v, v' = v + dt·(u − 0.1·v); cost Σ_t (p_{t+1} − 5)² + 0.01·u_t².

use failmode::ad::Real;
use failmode::nn::activation::Kind;
use failmode::nn::compose::{VectorFn, jvp, vjp};
use failmode::nn::conv::Conv2d;
use failmode::nn::linear::Linear;
use failmode::nn::{Network, Trace};
use failmode::rng::Philox;

const SIDE: usize = 8;
const T: usize = 4;
const DT: f64 = 0.2;

/// The camera: s → image.
struct Camera;
impl VectorFn for Camera {
    fn eval<R: Real>(&self, s: &[R]) -> Vec<R> {
        let mut img = Vec::with_capacity(SIDE * SIDE);
        for i in 0..SIDE {
            for j in 0..SIDE {
                let di = R::cst(i as f64) - s[0];
                let dj = R::cst(j as f64 - 3.5);
                img.push((-(di * di + dj * dj) / R::cst(4.0)).exp());
            }
        }
        img
    }
}

/// One step: (p, v, u) → (p', v', cost of the step).
struct Step;
impl VectorFn for Step {
    fn eval<R: Real>(&self, x: &[R]) -> Vec<R> {
        let (p, v, u) = (x[0], x[1], x[2]);
        let dt = R::cst(DT);
        let p1 = p + dt * v;
        let v1 = v + dt * (u - R::cst(0.1) * v);
        let c = (p1 - R::cst(5.0)).sq() + R::cst(0.01) * u * u;
        vec![p1, v1, c]
    }
}

fn policy() -> Network {
    let mut b = Network::builder("toy", &[SIDE * SIDE, 1]);
    let c = b.conv("conv", Conv2d::new(1, 2, SIDE, 3, 1), 0);
    let a = b.activation(Kind::Tanh, c);
    let f = b.flatten(a);
    let x = b.concat(&[f, 1]);
    let out = b.linear("fc", Linear::new(73, 1), x);
    b.finish(out)
}

/// The loop's forward pass: the cost, and per step the state, the camera
/// image and the policy's trace.
fn rollout(net: &Network, theta: &[f64], s0: [f64; 2]) -> (f64, Vec<[f64; 2]>, Vec<Trace<f64>>) {
    let (mut s, mut cost) = (s0, 0.0);
    let (mut states, mut traces) = (Vec::new(), Vec::new());
    for _ in 0..T {
        let img = Camera.eval::<f64>(&s);
        let tr = net.forward(theta, &[&img, &[s[1]]]);
        let u = net.outputs(&tr)[0];
        let y = Step.eval::<f64>(&[s[0], s[1], u]);
        states.push(s);
        traces.push(tr);
        s = [y[0], y[1]];
        cost += y[2];
    }
    (cost, states, traces)
}

/// ∇ of the cost with respect to θ and s₀, by one backward sweep.
fn gradient(net: &Network, theta: &[f64], s0: [f64; 2]) -> (f64, Vec<f64>, [f64; 2]) {
    let (cost, states, traces) = rollout(net, theta, s0);
    let mut sbar = [0.0; 2];
    let mut tbar = vec![0.0; net.dim()];
    for t in (0..T).rev() {
        let s = states[t];
        let u = net.outputs(&traces[t])[0];
        // The step, on the tape: ȳ = (p̄', v̄', 1).
        let (_, xb) = vjp(&Step, &[s[0], s[1], u], &[sbar[0], sbar[1], 1.0]);
        // The policy: ū to the image, the speed input and θ.
        let pb = net.vjp(theta, &traces[t], &[xb[2]]);
        for (a, b) in tbar.iter_mut().zip(&pb.theta) {
            *a += b;
        }
        // The camera, on the tape.
        let (_, cb) = vjp(&Camera, &s, &pb.inputs[0]);
        sbar = [xb[0] + cb[0], xb[1] + cb[1] + pb.inputs[1][0]];
    }
    (cost, tbar, sbar)
}

/// The directional derivative along (θ̇, ṡ₀), by forward tangents only.
fn tangent(net: &Network, theta: &[f64], tdot: &[f64], s0: [f64; 2], sd0: [f64; 2]) -> f64 {
    let (mut s, mut sd, mut cd) = (s0, sd0, 0.0);
    for _ in 0..T {
        let (img, imgd) = jvp(&Camera, &s, &sd);
        let tr = net.forward(theta, &[&img, &[s[1]]]);
        let ud = net.jvp(theta, tdot, &tr, &[&imgd, &[sd[1]]])[0];
        let u = net.outputs(&tr)[0];
        let (y, yd) = jvp(&Step, &[s[0], s[1], u], &[sd[0], sd[1], ud]);
        s = [y[0], y[1]];
        sd = [yd[0], yd[1]];
        cd += yd[2];
    }
    cd
}

#[test]
fn a_closed_loop_gradient_through_tape_and_layers_matches_central_differences() {
    let net = policy();
    let theta: Vec<f64> = net.init(3, 64).iter().map(|t| 3.0 * t).collect();
    let s0 = [1.5, 0.7];
    let (cost, tbar, sbar) = gradient(&net, &theta, s0);
    assert_eq!(rollout(&net, &theta, s0).0, cost);
    let h = 1e-6;
    let cost_at = |th: &[f64], s: [f64; 2]| rollout(&net, th, s).0;
    let mut worst: f64 = 0.0;
    for k in 0..net.dim() {
        let (mut p, mut m) = (theta.clone(), theta.clone());
        p[k] += h;
        m[k] -= h;
        let fd = (cost_at(&p, s0) - cost_at(&m, s0)) / (2.0 * h);
        worst = worst.max((fd - tbar[k]).abs() / (1.0 + fd.abs()));
    }
    assert!(worst < 1e-6, "θ: worst relative error {worst}");
    for i in 0..2 {
        let (mut p, mut m) = (s0, s0);
        p[i] += h;
        m[i] -= h;
        let fd = (cost_at(&theta, p) - cost_at(&theta, m)) / (2.0 * h);
        assert!(
            (fd - sbar[i]).abs() < 1e-6 * (1.0 + fd.abs()),
            "s₀[{i}]: {fd} vs {}",
            sbar[i]
        );
    }
    // Forward tangents give the same directional derivative.
    let mut tdot = vec![0.0; net.dim()];
    Philox::new(1, 0, 0, 5).normals(&mut tdot);
    let sd0 = [0.3, -1.1];
    let fwd = tangent(&net, &theta, &tdot, s0, sd0);
    let rev: f64 = tbar.iter().zip(&tdot).map(|(a, b)| a * b).sum::<f64>()
        + sbar[0] * sd0[0]
        + sbar[1] * sd0[1];
    assert!(
        (fwd - rev).abs() < 1e-10 * (1.0 + rev.abs()),
        "{fwd} vs {rev}"
    );
    assert!(
        tbar.iter().any(|g| g.abs() > 1e-3),
        "a vanishing gradient proves nothing"
    );
}
