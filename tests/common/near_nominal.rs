//! Populations for the GPU plug-in tests of the systems whose policy sees
//! rendered frames (vision and grasp): designs near θ₀ with draws of φ from
//! the exogenous prior, and the error of a GPU result relative to its CPU
//! `f64` reference.

use failmode::rng::Philox;
use failmode::scenario::Scenario;

/// n designs θ₀ + `spread`·N(0, I) and m draws of φ from the system's
/// exogenous prior, on `seed`'s streams (1 for the designs, 2 for φ).
pub fn draws(
    sc: &dyn Scenario,
    seed: u64,
    n: usize,
    m: usize,
    spread: f64,
) -> (Vec<f64>, Vec<f64>) {
    let spec = sc.spec();
    let dp = spec.exogenous_dim();
    let theta0 = sc.nominal_design().unwrap();
    let mut thetas = Vec::with_capacity(n * theta0.len());
    for j in 0..n {
        let mut rng = Philox::new(seed, j as u32, 0, 1).sequence();
        thetas.extend(theta0.iter().map(|t| t + spread * rng.normal()));
    }
    let mut phis = vec![0.0; m * dp];
    for (i, p) in phis.chunks_mut(dp).enumerate() {
        spec.exogenous_prior
            .sample(&mut Philox::new(seed, i as u32, 0, 2).sequence(), p);
    }
    (thetas, phis)
}

/// max |a − b| over max |b| (b the reference), the scale at least `floor`.
pub fn relative(a: &[f64], b: &[f64], floor: f64) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(floor, |s, x| s.max(x.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f64, f64::max)
        / scale
}
