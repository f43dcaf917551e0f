#![cfg(feature = "gpu")]
//! The neural spline flow's GPU kernels (shaders/flow.wgsl) against the CPU
//! `f64` reference on fresh random flows (several shapes and seeds, both
//! rank orders, with and without a context) and inputs inside and outside
//! the spline box: log q(x | c); the samples of the same base draws and
//! their log q; log q of the GPU's own samples against the log q it gave
//! with them (the round trip); and `posterior` / `score --backend gpu`
//! against the CPU's output. The measured `f32` errors are printed.
//!
//! Tolerances, from the `f32` unit round-off u ≈ 6·10⁻⁸: a conditioner
//! output sums ~64 products of size ~1, so its error is ~64u ≈ 4·10⁻⁶; a
//! spline's log-derivative moves by about as much per unit of its numbers;
//! D·T such terms (up to 63 here) and the base density (Σ z², relative
//! error ~Du) add up to ~3·10⁻⁴ in log q in the worst case, so log q is
//! held to 10⁻³·(1 + |log q|), samples to 10⁻³·(1 + |u|) (an inverse
//! divides the error by the slope, at least ~0.1 for these flows).

#[path = "common/command.rs"]
mod command;
mod common;

use failmode::backend::gpu::flow::GpuNsf;
use failmode::flow::{ConditionalFlow, Nsf, NsfConfig};
use failmode::rng::Philox;

const TOL: f64 = 1e-3;

/// A random flow of the given shape: torch's initialisation from `seed`,
/// every parameter then scaled by `scale` (stronger splines than at
/// initialisation).
fn flow(d: usize, k: usize, hidden: &[usize], transforms: usize, seed: u64, scale: f64) -> Nsf {
    let mut c = NsfConfig::new(d, k);
    c.hidden = hidden.to_vec();
    c.transforms = transforms;
    let mut f = Nsf::new(c, seed).unwrap();
    let p: Vec<f64> = f.params().iter().map(|v| v * scale).collect();
    f.set_params(&p).unwrap();
    f
}

fn normals(n: usize, seed: u64, stream: u32, scale: f64) -> Vec<f64> {
    let mut v = vec![0.0; n];
    Philox::new(seed, 3, 0, stream).normals(&mut v);
    v.iter().map(|x| x * scale).collect()
}

/// The values rounded to `f32`, as the GPU sees them.
fn rounded(v: &[f64]) -> Vec<f64> {
    v.iter().map(|&x| x as f32 as f64).collect()
}

/// max |a − b| / (1 + |b|).
fn err(a: &[f32], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(&x, &y)| {
            assert!(x.is_finite() && y.is_finite(), "GPU {x}, CPU {y}");
            (x as f64 - y).abs() / (1.0 + y.abs())
        })
        .fold(0.0, f64::max)
}

/// Rows of `d` values: normals × 3 (about one value in ten outside the box
/// [−5, 5]), the first rows set to the box's edges, just inside them, far
/// outside, and 0.
fn points(rows: usize, d: usize, seed: u64) -> Vec<f64> {
    let mut x = normals(rows * d, seed, 7, 3.0);
    for (r, v) in [5.0, -5.0, 4.9999, -4.9999, 7.5, -12.0, 0.0]
        .iter()
        .enumerate()
    {
        x[r * d..(r + 1) * d].iter_mut().for_each(|e| *e = *v);
    }
    // A row mixing the two sides of the box.
    for i in 0..d {
        x[7 * d + i] = if i % 2 == 0 { 6.0 } else { -0.3 };
    }
    x
}

/// The shapes checked: (D, K, hidden widths, transforms, rows).
const SHAPES: &[(usize, usize, &[usize], usize, usize)] = &[
    (2, 5, &[64, 64], 3, 500),
    (5, 3, &[16, 16], 4, 400),
    (3, 0, &[24], 2, 400),
    (4, 2, &[16, 8, 12], 3, 300),
    (21, 5, &[64, 64], 3, 60),
];

#[test]
fn log_prob_matches_the_cpu_in_and_out_of_the_box() {
    let Some(engine) = common::gpu() else { return };
    for &(d, k, hidden, transforms, rows) in SHAPES {
        for seed in 0..2 {
            let f = flow(d, k, hidden, transforms, seed, 2.0);
            let g = GpuNsf::new(engine, &f).unwrap();
            let x = points(rows, d, seed);
            let c = normals(k, seed, 8, 1.0);
            let mut cpu = vec![0.0; rows];
            f.log_prob(&rounded(&x), &rounded(&c), &mut cpu);
            let gpu = g.log_prob(&x, &c).unwrap();
            let e = err(&gpu, &cpu);
            eprintln!("log_prob D={d} K={k} hidden {hidden:?} T={transforms} seed {seed}: {e:.2e}");
            assert!(e < TOL, "log_prob error {e}");
            // The tails: a row far outside the box in every feature passes
            // every transform unchanged (identity tails), so its log q is
            // the base density's.
            let far = -0.5 * d as f64 * (144.0 + (2.0 * std::f64::consts::PI).ln());
            assert!((gpu[5] as f64 - far).abs() < 1e-5 * far.abs(), "{}", gpu[5]);
        }
    }
}

#[test]
fn samples_match_the_cpus_inverse_and_round_trip() {
    let Some(engine) = common::gpu() else { return };
    for &(d, k, hidden, transforms, rows) in SHAPES {
        for seed in 0..2 {
            let f = flow(d, k, hidden, transforms, 10 + seed, 2.0);
            let g = GpuNsf::new(engine, &f).unwrap();
            let mut z = normals(rows * d, seed, 9, 1.5);
            // Base draws outside the box too.
            z[..d].iter_mut().for_each(|v| *v = 6.0);
            z[d..2 * d].iter_mut().for_each(|v| *v = -5.0);
            let c = normals(k, seed, 10, 1.0);
            let mut u = vec![0.0; rows * d];
            let mut lq = vec![0.0; rows];
            f.rsample_and_log_prob(&rounded(&z), &rounded(&c), &mut u, &mut lq);
            let (gu, glq) = g.sample(&z, &c).unwrap();
            let (eu, el) = (err(&gu, &u), err(&glq, &lq));
            // The GPU's density at its own samples.
            let back = g
                .log_prob(&gu.iter().map(|&v| v as f64).collect::<Vec<_>>(), &c)
                .unwrap();
            let glq64: Vec<f64> = glq.iter().map(|&v| v as f64).collect();
            let er = err(&back, &glq64);
            eprintln!(
                "sample D={d} K={k} hidden {hidden:?} T={transforms} seed {seed}: u {eu:.2e}, \
                 log q {el:.2e}, round trip {er:.2e}"
            );
            assert!(eu < TOL, "sample error {eu}");
            assert!(el < TOL, "sample log q error {el}");
            assert!(er < TOL, "round trip error {er}");
        }
    }
}

#[test]
fn chunks_do_not_change_the_values() {
    let Some(engine) = common::gpu() else { return };
    let f = flow(3, 2, &[16, 16], 3, 7, 2.0);
    let (x, c) = (points(300, 3, 1), normals(2, 1, 13, 1.0));
    let whole = GpuNsf::new(engine, &f).unwrap();
    let parts = GpuNsf::new(engine, &f).unwrap().with_chunk_rows(64);
    assert_eq!(
        whole.log_prob(&x, &c).unwrap(),
        parts.log_prob(&x, &c).unwrap()
    );
    assert_eq!(whole.sample(&x, &c).unwrap(), parts.sample(&x, &c).unwrap());
}

#[test]
fn extreme_splines_stay_finite() {
    // Parameters ×25: knot slopes near the clip's limits (10⁻⁴ … 10⁴) and
    // bins of very different sizes, where the inverse's discriminant rounds
    // below 0 and its root formula cancels. The maps are so ill-conditioned
    // there (f32 round-off in u moves f(u) by up to the slope³) that only
    // the values are compared, with the error printed; every output must
    // be finite.
    let Some(engine) = common::gpu() else { return };
    let f = flow(3, 2, &[16, 16], 3, 5, 25.0);
    let g = GpuNsf::new(engine, &f).unwrap();
    let rows = 2000;
    let c = rounded(&normals(2, 1, 11, 1.0));
    let x = points(rows, 3, 4);
    let lp = g.log_prob(&x, &c).unwrap();
    let mut cpu = vec![0.0; rows];
    f.log_prob(&rounded(&x), &c, &mut cpu);
    let z = normals(rows * 3, 2, 12, 2.0);
    let (u, lq) = g.sample(&z, &c).unwrap();
    let mut cu = vec![0.0; rows * 3];
    let mut clq = vec![0.0; rows];
    f.rsample_and_log_prob(&rounded(&z), &c, &mut cu, &mut clq);
    assert!(lp.iter().chain(&u).chain(&lq).all(|v| v.is_finite()));
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let rel = |a: &[f32], b: &[f64]| -> Vec<f64> {
        a.iter()
            .zip(b)
            .map(|(&x, &y)| (x as f64 - y).abs() / (1.0 + y.abs()))
            .collect()
    };
    let (e_lp, e_u) = (rel(&lp, &cpu), rel(&u, &cu));
    eprintln!(
        "extreme splines: log_prob error median {:.2e} max {:.2e}; samples median {:.2e} max {:.2e}",
        median(e_lp.clone()),
        e_lp.iter().copied().fold(0.0, f64::max),
        median(e_u.clone()),
        e_u.iter().copied().fold(0.0, f64::max),
    );
    assert!(median(e_lp) < TOL && median(e_u) < TOL);
}

#[test]
fn posterior_and_score_on_the_gpu_match_the_cpu() {
    if common::gpu().is_none() {
        return;
    }
    use command::{failmode, failmode_ok, stderr, tmp};
    let dir = tmp("flow-gpu", "run");
    failmode_ok(&[
        "diagnose",
        "two-moons",
        "--out",
        dir.to_str().unwrap(),
        "--steps",
        "3",
        "--samples",
        "10",
    ]);
    let d = dir.to_str().unwrap();
    let rows = |o: &std::process::Output| -> Vec<Vec<f64>> {
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
            .collect()
    };
    let post = |backend: &str| {
        failmode_ok(&[
            "posterior",
            d,
            "--label",
            "subset:1",
            "--count",
            "200",
            "--backend",
            backend,
        ])
    };
    let (pc, pg) = (post("cpu"), post("gpu"));
    assert_eq!(
        String::from_utf8_lossy(&pc.stdout).lines().next(),
        String::from_utf8_lossy(&pg.stdout).lines().next()
    );
    let (rc, rg) = (rows(&pc), rows(&pg));
    assert_eq!(rc.len(), 200);
    let flat = |r: &[Vec<f64>]| r.iter().flatten().copied().collect::<Vec<f64>>();
    let gpu: Vec<f32> = flat(&rg).iter().map(|&v| v as f32).collect();
    let e = err(&gpu, &flat(&rc));
    eprintln!("posterior --backend gpu against cpu: {e:.2e}");
    assert!(e < TOL);
    let data = dir.join("points.csv");
    let mut csv = String::from("x0,x1\n");
    for r in &rc {
        csv.push_str(&format!("{},{}\n", r[0], r[1]));
    }
    csv.push_str("9.0,-7.0\n");
    std::fs::write(&data, csv).unwrap();
    let score = |backend: &str| {
        failmode_ok(&[
            "score",
            d,
            "--data",
            data.to_str().unwrap(),
            "--backend",
            backend,
        ])
    };
    let (sc, sg) = (rows(&score("cpu")), rows(&score("gpu")));
    assert_eq!(sc.len(), 201);
    for (a, b) in sg.iter().zip(&sc) {
        assert!((a[0] - (a[1] - a[2])).abs() < 1e-12);
        for j in 1..3 {
            assert!(
                (a[j] - b[j]).abs() < TOL * (1.0 + b[j].abs()),
                "{a:?} {b:?}"
            );
        }
    }
    // Bad input is still refused with exit code 2.
    let bad = failmode(&["posterior", d, "--label", "subset:9", "--backend", "gpu"]);
    assert_eq!(bad.status.code(), Some(2), "{}", stderr(&bad));
    let _ = std::fs::remove_dir_all(&dir);
}
