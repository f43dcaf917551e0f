use failmode::algo::counterexample::*;
use failmode::scenario::Scenario;
use failmode::scenario::satellite::*;
use failmode::stl::Smoothing;
use std::time::Instant;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).cloned().unwrap_or("satellite-1-seed".into());
    let seed: u64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(0);
    let preset = name.ends_with("seed");
    let mission = if name.contains("-2") { 2 } else { 1 };
    let sys = Satellite::new(mission, preset, Satellite::constants(mission, preset)).unwrap();
    let sc = SatelliteScenario(sys);
    let theta0 = sc.0.initial_design(seed);
    let (lo, hi): (Vec<f64>, Vec<f64>) = sc.spec().exogenous_prior.bounds().into_iter().unzip();
    let data = uniform_points(&lo, &hi, 8, seed, 50);
    let rho = |th: &[f64], p: &[f64]| sc.0.robustness(th, p, Smoothing::Exact);
    println!(
        "init: rho on data {:?}",
        data.iter().map(|p| rho(&theta0, p)).collect::<Vec<_>>()
    );
    if std::env::var("BENCH").is_ok() {
        bench_evals(&sc, &theta0, &data[0]);
        return;
    }
    if std::env::var("CG").is_ok() {
        let run = counterexample_guided(&sc, &theta0, seed, &CgOptions::default());
        for h in &run.history {
            println!("{h:?}");
        }
        println!(
            "rho on D {:?}",
            run.dataset
                .iter()
                .map(|p| rho(&run.theta, p))
                .collect::<Vec<_>>()
        );
        let cs = corners(&PHI_LO, &PHI_HI, None, 0, 0);
        let mut vals: Vec<(f64, Vec<f64>)> =
            cs.iter().map(|c| (rho(&run.theta, c), c.clone())).collect();
        vals.sort_by(|a, b| a.0.total_cmp(&b.0));
        for v in vals.iter().take(5) {
            println!("corner {:?}", v);
        }
        let w = &vals[0].1;
        let tr = sc.0.simulate(&run.theta, w);
        let sig = sc.0.signal(&tr);
        for k in 0..=100 {
            println!(
                "t {} r {:.3} v {:.3} plan {:.2} {:.2} {:.2} x {:.2} {:.2} {:.2}",
                k * 2,
                sig[0][k],
                sig[1][k],
                run.theta.get(6 * k).unwrap_or(&0.0),
                run.theta.get(6 * k + 1).unwrap_or(&0.0),
                run.theta.get(6 * k + 2).unwrap_or(&0.0),
                tr.states[k][0],
                tr.states[k][1],
                tr.states[k][2]
            );
        }
        println!("gains {:?}", &run.theta[900..]);
        return;
    }
    let t = Instant::now();
    let opts = failmode::optim::lbfgsb::Options {
        max_iter: std::env::var("IT")
            .map(|s| s.parse().unwrap())
            .unwrap_or(200),
        ..Default::default()
    };
    let sol = optimise_design(&sc, &theta0, &data, &opts);
    println!(
        "opt: {:.2}s f {} iters {} evals {} conv {}",
        t.elapsed().as_secs_f64(),
        sol.f,
        sol.iterations,
        sol.evaluations,
        sol.converged
    );
    println!(
        "rho on data {:?}",
        data.iter().map(|p| rho(&sol.x, p)).collect::<Vec<_>>()
    );
    let g = 900;
    println!("gains {:?}", &sol.x[g..]);
    let tr = sc.0.simulate(&sol.x, &data[0]);
    let sig = sc.0.signal(&tr);
    for k in (0..=100).step_by(5) {
        println!("t {} r {:.3} v {:.3}", k * 2, sig[0][k], sig[1][k]);
    }
    println!("impulse {}", tr.impulse);
}
#[allow(dead_code)]
fn bench_evals(sc: &SatelliteScenario, theta: &[f64], phi: &[f64]) {
    use failmode::scenario::Wrt;
    let mut g = vec![0.0; theta.len()];
    let t = Instant::now();
    for _ in 0..1000 {
        sc.cost_grad(theta, phi, Wrt::Design, &mut g);
    }
    println!(
        "cost_grad design: {:.1} us",
        t.elapsed().as_secs_f64() * 1e3
    );
    let t = Instant::now();
    for _ in 0..1000 {
        sc.cost(theta, phi);
    }
    println!("cost: {:.1} us", t.elapsed().as_secs_f64() * 1e3);
    let t = Instant::now();
    for _ in 0..1000 {
        std::hint::black_box(sc.0.simulate(theta, phi));
    }
    println!("simulate: {:.1} us", t.elapsed().as_secs_f64() * 1e3);
}
