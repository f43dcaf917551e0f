//! Oracles of the neural-network layers and the three policies: exact
//! parameter counts and block layouts; convolutions against the direct
//! formula; dot-product identities ⟨ȳ, J v⟩ = ⟨Jᵀȳ, v⟩ between every
//! layer's (and every policy's) forward tangent and VJP; tangents against
//! central differences; f32 against f64; thread-count independence.

use failmode::nn::activation::{Activation, Kind};
use failmode::nn::conv::Conv2d;
use failmode::nn::conv_transpose::ConvTranspose2d;
use failmode::nn::linear::Linear;
use failmode::nn::policies::{Policy, driving, drone, grasp};
use failmode::nn::{Layer, Network};
use failmode::rng::Philox;

fn normals(n: usize, seed: u64, stream: u32) -> Vec<f64> {
    let mut z = vec![0.0; n];
    Philox::new(seed, 0, 0, stream).normals(&mut z);
    z
}

fn dotp(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn close(a: f64, b: f64, rel: f64, what: &str) {
    let scale = a.abs().max(b.abs()).max(1e-300);
    assert!((a - b).abs() <= rel * scale, "{what}: {a} vs {b}");
}

#[test]
fn the_three_policies_have_their_exact_counts_and_block_layouts() {
    let expect: [(Network, usize, usize); 3] = [
        (driving(), 53_123, 12),
        (drone(), 83_619, 16),
        (grasp(), 255_745, 12),
    ];
    for (net, dim, blocks) in &expect {
        assert_eq!(net.dim(), *dim, "{}", net.name);
        assert_eq!(net.layout().blocks().len(), *blocks, "{}", net.name);
        // Blocks tile θ in order, weight then bias.
        let mut at = 0;
        for (i, b) in net.layout().blocks().iter().enumerate() {
            assert_eq!(b.offset, at, "{} {}", net.name, b.name);
            assert!(
                b.name
                    .ends_with(if i % 2 == 0 { ".weight" } else { ".bias" })
            );
            at += b.len;
        }
        assert_eq!(at, *dim);
    }
    let d = driving();
    let lens: Vec<(String, usize)> = d
        .layout()
        .blocks()
        .iter()
        .map(|b| (b.name.clone(), b.len))
        .collect();
    let want = [
        ("conv1.weight", 4608),
        ("conv1.bias", 32),
        ("conv2.weight", 36864),
        ("conv2.bias", 32),
        ("conv3.weight", 1152),
        ("conv3.bias", 1),
        ("fc1.weight", 9280),
        ("fc1.bias", 32),
        ("fc2.weight", 1024),
        ("fc2.bias", 32),
        ("fc3.weight", 64),
        ("fc3.bias", 2),
    ];
    for ((n, l), (wn, wl)) in lens.iter().zip(want) {
        assert_eq!((n.as_str(), *l), (wn, wl));
    }
    assert_eq!(
        d.layout().block("conv2.weight").unwrap().shape,
        vec![32, 32, 6, 6]
    );
    assert_eq!(d.layout().block("fc1.weight").unwrap().shape, vec![32, 290]);
    let dr = drone();
    assert_eq!(
        dr.layout().block("fc1.weight").unwrap().shape,
        vec![64, 201]
    );
    assert_eq!(dr.layout().block("fc5.bias").unwrap().offset, 83_619 - 2);
    let g = grasp();
    assert_eq!(
        g.layout().block("dec2.weight").unwrap().shape,
        vec![32, 64, 7, 7]
    );
    assert_eq!(g.layout().block("dec3.bias").unwrap().offset, 255_744);
    assert_eq!(g.output_len(), 64 * 64);
    assert_eq!((d.output_len(), dr.output_len()), (2, 2));
}

#[test]
fn initial_theta_is_seeded_per_system_and_within_each_fan_in_bound() {
    for p in Policy::ALL {
        let net = p.network();
        let t = p.init(0);
        assert_eq!(t, p.init(0));
        for b in net.layout().blocks() {
            let bound = 1.0 / (b.fan_in as f64).sqrt();
            let blk = &t[b.offset..b.offset + b.len];
            assert!(blk.iter().all(|x| x.abs() < bound), "{}", b.name);
            // Uniform on (−bound, bound): mean 0, variance bound²/3.
            if b.len > 1000 {
                let n = b.len as f64;
                let mean = blk.iter().sum::<f64>() / n;
                let var = blk.iter().map(|x| x * x).sum::<f64>() / n;
                assert!(mean.abs() < 5.0 * bound / (3.0 * n).sqrt(), "{}", b.name);
                close(var, bound * bound / 3.0, 0.05, &b.name);
            }
        }
    }
    assert_ne!(Policy::Highway.init(0), Policy::Intersection.init(0));
}

/// out[o][y][x] = b[o] + Σ W[o][c][κ][λ]·in[c][s·y + κ][s·x + λ].
fn naive_conv(l: &Conv2d, p: &[f64], x: &[f64]) -> Vec<f64> {
    let (n, k, s) = (l.n[0], l.k, l.s);
    let m = (n - k) / s + 1;
    let wl = l.weight_len();
    let mut out = vec![0.0; l.c_out * m * m];
    for o in 0..l.c_out {
        for y in 0..m {
            for xx in 0..m {
                let mut acc = p[wl + o];
                for c in 0..l.c_in {
                    for kk in 0..k {
                        for ll in 0..k {
                            acc += p[((o * l.c_in + c) * k + kk) * k + ll]
                                * x[(c * n + s * y + kk) * n + s * xx + ll];
                        }
                    }
                }
                out[(o * m + y) * m + xx] = acc;
            }
        }
    }
    out
}

/// out[o][Y][X] = b[o] + Σ_{s·y + κ = Y, s·x + λ = X} W[o][c][κ][λ]·in[c][y][x].
fn naive_conv_t(l: &ConvTranspose2d, p: &[f64], x: &[f64]) -> Vec<f64> {
    let (n, k, s) = (l.n[0], l.k, l.s);
    let m = (n - 1) * s + k + l.p_out;
    let wl = l.weight_len();
    let mut out = vec![0.0; l.c_out * m * m];
    for o in 0..l.c_out {
        for yy in 0..m {
            for xx in 0..m {
                let mut acc = p[wl + o];
                for c in 0..l.c_in {
                    for kk in 0..k {
                        for ll in 0..k {
                            let (ty, tx) = (yy as isize - kk as isize, xx as isize - ll as isize);
                            if ty < 0 || tx < 0 || ty % s as isize != 0 || tx % s as isize != 0 {
                                continue;
                            }
                            let (y, x0) = (ty as usize / s, tx as usize / s);
                            if y < n && x0 < n {
                                acc += p[((o * l.c_in + c) * k + kk) * k + ll]
                                    * x[(c * n + y) * n + x0];
                            }
                        }
                    }
                }
                out[(o * m + yy) * m + xx] = acc;
            }
        }
    }
    out
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Random small shapes: (c_in, c_out, n, k, s, p_out).
fn shapes() -> Vec<(usize, usize, usize, usize, usize, usize)> {
    let mut out = vec![
        (1, 1, 5, 3, 1, 0),
        (3, 5, 9, 4, 2, 1),
        (2, 6, 11, 7, 2, 0),
        (5, 4, 8, 2, 3, 2),
        (4, 9, 7, 7, 1, 0),
    ];
    let mut seq = Philox::new(7, 0, 0, 99).sequence();
    for _ in 0..6 {
        let r = |seq: &mut failmode::rng::PhiloxSeq, lo: u32, hi: u32| {
            (lo + seq.next_u32() % (hi - lo + 1)) as usize
        };
        let k = r(&mut seq, 1, 5);
        let s = r(&mut seq, 1, 3);
        let n = k + r(&mut seq, 0, 6);
        let p = r(&mut seq, 0, s as u32 - 1);
        out.push((r(&mut seq, 1, 6), r(&mut seq, 1, 7), n, k, s, p));
    }
    out
}

#[test]
fn convolutions_match_the_direct_formula_on_random_shapes() {
    for (i, &(ci, co, n, k, s, po)) in shapes().iter().enumerate() {
        let l = Conv2d::new(ci, co, n, k, s);
        let p = normals(l.param_len(), i as u64, 1);
        let x = normals(l.input_len(), i as u64, 2);
        let mut y = vec![0.0; l.output_len()];
        l.forward(&p, &x, &mut y);
        let err = max_abs_diff(&y, &naive_conv(&l, &p, &x));
        assert!(err < 1e-12, "conv {:?}: {err}", (ci, co, n, k, s));
        // The transposed conv with output padding, on a smaller input.
        let nt = (n / 2).max(1);
        let t = ConvTranspose2d::new(ci, co, nt, k, s, po);
        let p = normals(t.param_len(), i as u64, 3);
        let x = normals(t.input_len(), i as u64, 4);
        let mut y = vec![0.0; t.output_len()];
        t.forward(&p, &x, &mut y);
        let err = max_abs_diff(&y, &naive_conv_t(&t, &p, &x));
        assert!(err < 1e-12, "conv_t {:?}: {err}", (ci, co, nt, k, s, po));
    }
}

/// ⟨ȳ, J v⟩ = ⟨Jᵀȳ, v⟩ with J v by the forward tangent, and J v against
/// central differences, for one layer at a random point.
fn check_layer<L: Layer>(l: &L, seed: u64, what: &str) {
    let (np, ni, no) = (l.param_len(), l.input_len(), l.output_len());
    let p = normals(np, seed, 1);
    let x = normals(ni, seed, 2);
    let (pd, xd, yb) = (
        normals(np, seed, 3),
        normals(ni, seed, 4),
        normals(no, seed, 5),
    );
    let mut y = vec![0.0; no];
    l.forward(&p, &x, &mut y);
    let mut yd = vec![0.0; no];
    l.jvp(&p, &pd, &x, &xd, &y, &mut yd);
    let (mut xb, mut pb) = (vec![0.0; ni], vec![0.0; np]);
    l.vjp(&p, &x, &y, &yb, &mut xb, &mut pb);
    let lhs = dotp(&yb, &yd);
    let rhs = dotp(&xb, &xd) + dotp(&pb, &pd);
    close(lhs, rhs, 1e-12, &format!("{what}: dot-product test"));
    let h = 1e-6;
    let shifted = |t: f64| {
        let pp: Vec<f64> = p.iter().zip(&pd).map(|(a, b)| a + t * b).collect();
        let xp: Vec<f64> = x.iter().zip(&xd).map(|(a, b)| a + t * b).collect();
        let mut y = vec![0.0; no];
        l.forward(&pp, &xp, &mut y);
        y
    };
    let (yp, ym) = (shifted(h), shifted(-h));
    let fd: Vec<f64> = yp
        .iter()
        .zip(&ym)
        .map(|(a, b)| (a - b) / (2.0 * h))
        .collect();
    let scale = yd.iter().map(|v| v.abs()).fold(1.0, f64::max);
    let err = max_abs_diff(&fd, &yd);
    assert!(
        err < 1e-6 * scale,
        "{what}: tangent vs central differences {err}"
    );
}

#[test]
fn every_layer_passes_the_dot_product_test_and_central_differences() {
    for (i, &(ci, co, n, k, s, po)) in shapes().iter().enumerate() {
        let seed = 100 + i as u64;
        check_layer(&Conv2d::new(ci, co, n, k, s), seed, "conv");
        let t = ConvTranspose2d::new(ci, co, (n / 2).max(1), k, s, po);
        check_layer(&t, seed, "conv_t");
    }
    check_layer(&Linear::new(13, 7), 1, "linear");
    for kind in [Kind::Relu, Kind::Tanh, Kind::Sigmoid] {
        check_layer(&Activation { kind, n: 50 }, 2, &format!("{kind:?}"));
    }
}

/// Random inputs of a network (images in [0, 3], like depths and colours).
fn inputs(net: &Network, batch: usize, seed: u64) -> Vec<Vec<f64>> {
    net.input_lens()
        .iter()
        .enumerate()
        .map(|(i, &n)| {
            let mut u = vec![0.0; n * batch];
            Philox::new(seed, i as u32, 0, 20).uniforms(&mut u);
            u.iter().map(|v| 3.0 * v).collect()
        })
        .collect()
}

fn check_network(net: &Network, batch: usize, seed: u64) {
    let d = net.dim();
    let theta = net.init(seed, 30);
    let xs = inputs(net, batch, seed);
    let refs: Vec<&[f64]> = xs.iter().map(|v| &v[..]).collect();
    let tr = net.forward(&theta, &refs);
    let td = normals(d, seed, 31);
    let xd: Vec<Vec<f64>> = xs
        .iter()
        .enumerate()
        .map(|(i, v)| normals(v.len(), seed, 40 + i as u32))
        .collect();
    let xdr: Vec<&[f64]> = xd.iter().map(|v| &v[..]).collect();
    let yd = net.jvp(&theta, &td, &tr, &xdr);
    let yb = normals(batch * net.output_len(), seed, 32);
    let pb = net.vjp(&theta, &tr, &yb);
    let lhs = dotp(&yb, &yd);
    // θ is shared: its adjoint is the sum over items.
    let mut tb = vec![0.0; d];
    for b in 0..batch {
        for (t, v) in tb.iter_mut().zip(&pb.theta[b * d..][..d]) {
            *t += v;
        }
    }
    let rhs = dotp(&tb, &td)
        + xd.iter()
            .zip(&pb.inputs)
            .map(|(v, g)| dotp(v, g))
            .sum::<f64>();
    close(lhs, rhs, 1e-10, &format!("{}: dot-product test", net.name));
    // The directional derivative against central differences, with a step
    // small enough that no ReLU input crosses zero (a kink would bias it).
    let h = 1e-8;
    let value = |t: f64| {
        let th: Vec<f64> = theta.iter().zip(&td).map(|(a, b)| a + t * b).collect();
        let x: Vec<Vec<f64>> = xs
            .iter()
            .zip(&xd)
            .map(|(x, v)| x.iter().zip(v).map(|(a, b)| a + t * b).collect())
            .collect();
        let r: Vec<&[f64]> = x.iter().map(|v| &v[..]).collect();
        dotp(&yb, &net.outputs(&net.forward(&th, &r)))
    };
    let fd = (value(h) - value(-h)) / (2.0 * h);
    close(fd, lhs, 1e-5, &format!("{}: central differences", net.name));
}

#[test]
fn the_driving_policy_passes_the_dot_product_test() {
    check_network(&driving(), 2, 1);
}

#[test]
fn the_drone_policy_passes_the_dot_product_test() {
    check_network(&drone(), 2, 2);
}

#[test]
fn the_grasp_policy_passes_the_dot_product_test() {
    check_network(&grasp(), 1, 3);
}

#[test]
fn f32_matches_f64_and_threads_do_not_change_results() {
    for net in [driving(), drone(), grasp()] {
        let batch = 3;
        let theta = net.init(5, 30);
        let xs = inputs(&net, batch, 5);
        let refs: Vec<&[f64]> = xs.iter().map(|v| &v[..]).collect();
        let tr = net.forward(&theta, &refs);
        let y = net.outputs(&tr);
        let yb = normals(batch * net.output_len(), 5, 33);
        let pb = net.vjp(&theta, &tr, &yb);
        let narrow = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
        let theta32 = narrow(&theta);
        let xs32: Vec<Vec<f32>> = xs.iter().map(|v| narrow(v)).collect();
        let refs32: Vec<&[f32]> = xs32.iter().map(|v| &v[..]).collect();
        let run32 = || {
            let tr = net.forward(&theta32, &refs32);
            let pb = net.vjp(&theta32, &tr, &narrow(&yb));
            (net.outputs(&tr), pb)
        };
        let (y32, pb32) = run32();
        let rel = |a: &[f32], b: &[f64]| {
            let scale = b.iter().map(|v| v.abs()).fold(1e-30, f64::max);
            a.iter()
                .zip(b)
                .map(|(x, y)| (*x as f64 - y).abs())
                .fold(0.0, f64::max)
                / scale
        };
        assert!(
            rel(&y32, &y) < 1e-5,
            "{}: outputs {}",
            net.name,
            rel(&y32, &y)
        );
        assert!(
            rel(&pb32.theta, &pb.theta) < 1e-4,
            "{}: θ̄ {}",
            net.name,
            rel(&pb32.theta, &pb.theta)
        );
        assert!(
            rel(&pb32.inputs[0], &pb.inputs[0]) < 1e-4,
            "{}: x̄",
            net.name
        );
        // One thread and two give the same bits.
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let (y1, pb1) = one.install(run32);
        assert_eq!(y1, y32, "{}", net.name);
        assert_eq!(pb1.theta, pb32.theta, "{}", net.name);
        assert_eq!(pb1.inputs, pb32.inputs, "{}", net.name);
    }
}

#[test]
fn per_item_theta_equals_running_each_item_alone() {
    let net = driving();
    let (t0, t1) = (net.init(1, 30), net.init(2, 30));
    let xs = inputs(&net, 2, 9);
    let both: Vec<f64> = t0.iter().chain(&t1).copied().collect();
    let refs: Vec<&[f64]> = xs.iter().map(|v| &v[..]).collect();
    let y = net.outputs(&net.forward(&both, &refs));
    for (b, t) in [&t0, &t1].iter().enumerate() {
        let one: Vec<Vec<f64>> = xs
            .iter()
            .zip(net.input_lens())
            .map(|(x, &n)| x[b * n..(b + 1) * n].to_vec())
            .collect();
        let r: Vec<&[f64]> = one.iter().map(|v| &v[..]).collect();
        assert_eq!(net.outputs(&net.forward(t, &r)), y[2 * b..2 * b + 2]);
    }
}

#[test]
fn batched_layers_equal_their_items_run_alone() {
    let conv = Conv2d::new(2, 3, 6, 3, 2);
    let act = Activation {
        kind: Kind::Tanh,
        n: 12,
    };
    fn check<L: Layer>(l: &L) {
        let (ni, no, np, batch) = (l.input_len(), l.output_len(), l.param_len(), 3);
        let p = normals(np, 1, 1);
        let x = normals(ni * batch, 1, 2);
        let yb = normals(no * batch, 1, 3);
        let mut y = vec![0.0; no * batch];
        l.forward_batch(&p, &x, &mut y);
        let (mut xb, mut pb) = (vec![0.0; ni * batch], vec![0.0; np * batch]);
        l.vjp_batch(&p, &x, &y, &yb, &mut xb, &mut pb);
        for b in 0..batch {
            let mut y1 = vec![0.0; no];
            l.forward(&p, &x[b * ni..][..ni], &mut y1);
            assert_eq!(y1, y[b * no..][..no]);
            let (mut x1, mut p1) = (vec![0.0; ni], vec![0.0; np]);
            l.vjp(
                &p,
                &x[b * ni..][..ni],
                &y1,
                &yb[b * no..][..no],
                &mut x1,
                &mut p1,
            );
            assert_eq!(x1, xb[b * ni..][..ni]);
            assert_eq!(p1, pb[b * np..][..np]);
        }
    }
    check(&conv);
    check(&act);
}
