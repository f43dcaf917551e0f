//! Speed of one evaluation of the air-traffic model's log-joint (`atc-nyc`,
//! thesis §6.3.1): value and gradient in the latents by forward dual
//! numbers, the value alone, and the same through the scalar tape (with its
//! node count), on the three training storm days and the nine nominal days,
//! for the default objective, with cancellations, and the reference one.
//!
//! Run: `cargo bench --bench atc`. Figures are the fastest of `--reps`
//! (default 200) single evaluations, in milliseconds; on a shared machine
//! label them "under load".

use failmode::ad::{Tape, Var};
use failmode::diagnose::atc::objective::ObjectiveKind;
use failmode::diagnose::atc::{AtcNyc, AtcOptions};
use failmode::diagnose::latent::LatentModel;
use std::time::Instant;

#[path = "../tests/common/atc_point.rs"]
mod atc_point;
use atc_point::{key, point};

fn main() {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let reps = argv
        .iter()
        .position(|a| a == "--reps")
        .and_then(|i| argv.get(i + 1))
        .map(|v| v.parse::<u32>().expect("--reps needs a whole number"))
        .unwrap_or(200);
    for (label, opts) in [
        ("default", AtcOptions::default()),
        (
            "cancellations",
            AtcOptions {
                cancellations: true,
                ..Default::default()
            },
        ),
        (
            "reference",
            AtcOptions {
                objective: ObjectiveKind::Reference,
                ..Default::default()
            },
        ),
    ] {
        let m = AtcNyc::new(opts).expect("the committed flights data loads");
        let u = point(&m);
        let mut g = vec![0.0; m.dim()];
        let sets = m.day_sets().clone();
        for (name, items) in [
            ("anomaly (3 days)", &sets.anomaly),
            ("nominal (9 days)", &sets.nominal),
        ] {
            let best = |f: &mut dyn FnMut(u32)| {
                (0..reps)
                    .map(|r| {
                        let t = Instant::now();
                        f(r);
                        t.elapsed().as_secs_f64()
                    })
                    .fold(f64::INFINITY, f64::min)
            };
            let dual = best(&mut |r| {
                std::hint::black_box(m.log_joint(&u, items, key(r), &mut g));
            });
            let value = best(&mut |r| {
                std::hint::black_box(m.log_joint_generic::<f64>(&u, items, key(r)));
            });
            let (nodes, tape_s) = Tape::record(|| {
                let t = Instant::now();
                let x: Vec<Var> = u.iter().map(|&v| Tape::input(v)).collect();
                let y = m.log_joint_generic::<Var>(&x, items, key(0));
                std::hint::black_box(Tape::gradient(y, &x));
                (Tape::len(), t.elapsed().as_secs_f64())
            });
            println!(
                "{label:<13} D = {:2} {name}: value+gradient {:.3} ms, value only {:.3} ms, tape {:.3} ms with {nodes} nodes ({:.1} MB)",
                m.dim(),
                dual * 1e3,
                value * 1e3,
                tape_s * 1e3,
                nodes as f64 * 32.0 / 1e6
            );
        }
    }
}
