//! The two-moons benchmark (thesis Fig. 6.1, Table 6.1's 2-D column):
//! density estimation of a half-moon of anomalies from 20 points, with 1000
//! nominal points of the opposite half-moon.
//!
//! - Nominal: θ = πU, x = (cos θ − ½, sin θ − ¼) + 0.1ε;
//! - anomaly: θ = π + πU, x = (cos θ + ½, sin θ + ¼) + 0.1ε;
//!
//! U ~ U(0, 1), ε ~ N(0, I₂). Sets, in draw order: 1000 nominal, 20 anomaly,
//! 1000 held-out anomalies, 1000 held-out nominal, from Philox (data seed,
//! chain = set, step = row). The metric is the mean log q(x | c) over the
//! held-out anomalies in nats per sample; no model beats, in expectation, the
//! true anomaly density's E_p[log p] ([`ceiling`]).

use super::objective::Density;
use super::problem::{Defaults, Problem};
use crate::rng::Philox;

/// The sizes of the four sets: nominal, anomaly, held-out anomaly, held-out nominal.
pub const SIZES: [usize; 4] = [1000, 20, 1000, 1000];

/// Noise sd of the moons.
pub const NOISE: f64 = 0.1;

/// Point `row` of set `set` (0 nominal, 1 anomaly, 2 held-out anomaly, 3
/// held-out nominal).
pub fn point(data_seed: u64, set: usize, row: usize) -> [f64; 2] {
    let mut seq = Philox::new(data_seed, set as u32, row as u32, super::stream::DATA).sequence();
    let u = seq.uniform();
    let (e0, e1) = crate::rng::box_muller(seq.next_u32(), seq.next_u32());
    let anomaly = set == 1 || set == 2;
    let pi = std::f64::consts::PI;
    if anomaly {
        let th = pi + pi * u;
        [th.cos() + 0.5 + NOISE * e0, th.sin() + 0.25 + NOISE * e1]
    } else {
        let th = pi * u;
        [th.cos() - 0.5 + NOISE * e0, th.sin() - 0.25 + NOISE * e1]
    }
}

/// The two-moons problem from data seed `data_seed`: items are the points of
/// the four sets concatenated.
pub fn problem(data_seed: u64) -> Problem {
    let mut data = Vec::new();
    let mut roles: Vec<Vec<usize>> = Vec::new();
    let mut next = 0;
    for (set, &n) in SIZES.iter().enumerate() {
        roles.push((next..next + n).collect());
        next += n;
        for r in 0..n {
            data.extend_from_slice(&point(data_seed, set, r));
        }
    }
    Problem {
        name: "two-moons".into(),
        objective: Box::new(Density::new(2, vec!["x0".into(), "x1".into()], data)),
        nominal: roles[0].clone(),
        anomaly: roles[1].clone(),
        anomaly_eval: roles[2].clone(),
        nominal_eval: roles[3].clone(),
        defaults: Defaults {
            steps: 200,
            label_every: 200,
            extra_label_steps: 200,
            eval_particles: 1,
        },
    }
}

/// log p(x) of the true anomaly density (uniform half-circle ⊗ N(0, 0.1² I)),
/// by composite Simpson quadrature over the angle with `nodes` intervals.
pub fn anomaly_log_density(x: [f64; 2], nodes: usize) -> f64 {
    let pi = std::f64::consts::PI;
    let n = nodes + nodes % 2;
    let h = pi / n as f64;
    let s2 = NOISE * NOISE;
    // log N(x; m(θ), s² I) = −‖x − m‖²/(2s²) − log(2π s²); factor the max out.
    let terms: Vec<f64> = (0..=n)
        .map(|j| {
            let th = pi + h * j as f64;
            let dx = x[0] - (th.cos() + 0.5);
            let dy = x[1] - (th.sin() + 0.25);
            -(dx * dx + dy * dy) / (2.0 * s2)
        })
        .collect();
    let mx = terms.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let mut acc = 0.0;
    for (j, t) in terms.iter().enumerate() {
        let wgt = if j == 0 || j == n {
            1.0
        } else if j % 2 == 1 {
            4.0
        } else {
            2.0
        };
        acc += wgt * (t - mx).exp();
    }
    let integral = acc * h / 3.0; // ∫ exp(term − mx) dθ
    mx + integral.ln() - (2.0 * pi * s2).ln() - pi.ln()
}

/// E_p[log p] of the true anomaly density, nats per sample: the ceiling of
/// the held-out metric. Quadrature: the midpoint rule with `angles` nodes
/// over the half-circle, Gauss–Hermite with 20 nodes per noise coordinate,
/// Simpson with 2000 intervals for log p.
pub fn ceiling(angles: usize) -> f64 {
    let (gx, gw) = gauss_hermite_20();
    let pi = std::f64::consts::PI;
    let mut acc = 0.0;
    for a in 0..angles {
        let th = pi + pi * (a as f64 + 0.5) / angles as f64;
        let m = [th.cos() + 0.5, th.sin() + 0.25];
        for (i, (&xi, &wi)) in gx.iter().zip(&gw).enumerate() {
            let _ = i;
            for (&xj, &wj) in gx.iter().zip(&gw) {
                // ε = √2·node for the weight exp(−t²) (probabilists' N(0, 1) after /√π).
                let e0 = std::f64::consts::SQRT_2 * xi;
                let e1 = std::f64::consts::SQRT_2 * xj;
                let x = [m[0] + NOISE * e0, m[1] + NOISE * e1];
                acc += wi * wj / pi * anomaly_log_density(x, 2000);
            }
        }
    }
    acc / angles as f64
}

/// Nodes and weights of 20-point Gauss–Hermite quadrature (weight e^{−t²}),
/// by Newton iteration on the Hermite recurrence.
fn gauss_hermite_20() -> (Vec<f64>, Vec<f64>) {
    let n = 20usize;
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    let pim4 = std::f64::consts::PI.powf(-0.25);
    let mut z = 0.0;
    for i in 0..n.div_ceil(2) {
        z = match i {
            0 => (2.0 * n as f64 + 1.0).sqrt() - 1.85575 * (2.0 * n as f64 + 1.0).powf(-1.0 / 6.0),
            1 => z - 1.14 * (n as f64).powf(0.426) / z,
            2 => 1.86 * z - 0.86 * x[0],
            3 => 1.91 * z - 0.91 * x[1],
            _ => 2.0 * z - x[i - 2],
        };
        let mut pp = 0.0;
        for _ in 0..100 {
            let mut p1 = pim4;
            let mut p2 = 0.0;
            for j in 0..n {
                let p3 = p2;
                p2 = p1;
                p1 = z * (2.0 / (j as f64 + 1.0)).sqrt() * p2
                    - (j as f64 / (j as f64 + 1.0)).sqrt() * p3;
            }
            pp = (2.0 * n as f64).sqrt() * p2;
            let z1 = z;
            z = z1 - p1 / pp;
            if (z - z1).abs() < 1e-15 {
                break;
            }
        }
        x[i] = z;
        x[n - 1 - i] = -z;
        w[i] = 2.0 / (pp * pp);
        w[n - 1 - i] = w[i];
    }
    (x, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_weights_integrate_moments() {
        let (x, w) = gauss_hermite_20();
        let s: f64 = w.iter().sum();
        assert!((s - std::f64::consts::PI.sqrt()).abs() < 1e-12);
        let m2: f64 = x.iter().zip(&w).map(|(a, b)| a * a * b).sum();
        assert!((m2 - std::f64::consts::PI.sqrt() / 2.0).abs() < 1e-12);
    }

    #[test]
    fn anomaly_density_integrates_to_one() {
        let h = 0.01;
        let mut acc = 0.0;
        for i in 0..320 {
            for j in 0..240 {
                let x = [-1.1 + h * (i as f64 + 0.5), -1.25 + h * (j as f64 + 0.5)];
                acc += anomaly_log_density(x, 400).exp() * h * h;
            }
        }
        assert!((acc - 1.0).abs() < 1e-3, "{acc}");
    }
}
