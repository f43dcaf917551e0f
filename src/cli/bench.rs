//! `failmode bench`: throughput of a system on a backend — cost evaluations
//! per second, cost-and-gradient evaluations per second (for θ and for φ) on
//! batches of independent (θ, φ) pairs, and seconds per RADIUM round at the
//! system's default hyper-parameters. Every batch is fresh random input drawn
//! from the priors, every pair is evaluated, nothing is cached between
//! repetitions; figures are medians over repetitions after one warm-up.
//! `failmode bench render` and `failmode bench nn` time the camera and the
//! policies of the vision systems instead ([`super::bench_vision`]).

pub use super::bench_args::BenchArgs;
use crate::backend::{Engine, Phase};
use crate::error::{Error, Result};
use crate::rng::Stream;
use crate::sample::Chains;
use crate::sample::targets::Role;
use crate::scenario::{Scenario, Wrt, pairs};
use crate::stats::empirical::median;
use std::time::Instant;

fn draws(sc: &dyn Scenario, n: usize, seed: u64, rep: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    let sp = sc.spec();
    let s = seed.wrapping_add(1_000_003 * rep as u64 + 1);
    Ok((
        crate::algo::radium::draw_prior(&sp.design_prior, n, s, Stream::Prior)?,
        crate::algo::radium::draw_prior(&sp.exogenous_prior, n, s, Stream::Other)?,
    ))
}

/// Median seconds of one batch of `batch` pairs, cost only or with a gradient.
pub fn time_pairs(
    sc: &dyn Scenario,
    batch: usize,
    reps: usize,
    seed: u64,
    wrt: Wrt,
) -> Result<f64> {
    let mut times = Vec::with_capacity(reps);
    for rep in 0..=reps {
        let (th, ph) = draws(sc, batch, seed, rep)?;
        let t = Instant::now();
        let (c, _) = pairs(sc, &th, &ph, wrt);
        std::hint::black_box(&c);
        if rep > 0 {
            times.push(t.elapsed().as_secs_f64());
        }
    }
    Ok(median(&times))
}

/// Median seconds of one batch on an engine's population path: `batch`
/// exogenous samples against one design (cost, ∂J/∂φ), or `batch` designs
/// against one exogenous sample (∂J/∂θ). This is how a GPU engine batches.
pub fn time_engine(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    batch: usize,
    reps: usize,
    seed: u64,
    wrt: Wrt,
) -> Result<f64> {
    let mut times = Vec::with_capacity(reps);
    for rep in 0..=reps {
        let (th, ph) = draws(sc, batch, seed, rep)?;
        let (dt, dp) = (sc.spec().design_dim(), sc.spec().exogenous_dim());
        let t = Instant::now();
        let ev = if wrt == Wrt::Design {
            engine.cost_matrix(sc, &th, &ph[..dp], wrt)?
        } else {
            engine.cost_matrix(sc, &th[..dt], &ph, wrt)?
        };
        std::hint::black_box(&ev);
        if rep > 0 {
            times.push(t.elapsed().as_secs_f64());
        }
    }
    Ok(median(&times))
}

/// Median seconds of one RADIUM round (repair K steps, then predict K steps)
/// at the system's default hyper-parameters, on fresh populations.
pub fn time_round(sc: &dyn Scenario, engine: &dyn Engine, reps: usize, seed: u64) -> Result<f64> {
    let h = &sc.spec().defaults;
    let sp = sc.spec();
    let mut times = Vec::with_capacity(reps);
    for rep in 0..=reps {
        let s = seed.wrapping_add(7919 * rep as u64 + 3);
        let mut designs = Chains::new(
            crate::algo::radium::draw_prior(&sp.design_prior, h.designs, s, Stream::InitDesign)?,
            sp.design_dim(),
        );
        let mut failures = Chains::new(
            crate::algo::radium::draw_prior(
                &sp.exogenous_prior,
                h.failures,
                s,
                Stream::InitExogenous,
            )?,
            sp.exogenous_dim(),
        );
        let t = Instant::now();
        fn phase<'a>(
            h: &crate::config::Hyper,
            role: Role,
            step_size: f64,
            counterpart: &'a [f64],
            s: u64,
        ) -> Phase<'a> {
            Phase {
                role,
                kernel: crate::sample::Kernel::Mala,
                steps: h.steps,
                step_size,
                clip: h.clip,
                tau: 1.0,
                potential: if role == Role::Exogenous {
                    h.potential_exogenous()
                } else {
                    h.potential_design()
                },
                threshold: h.threshold,
                counterpart,
                seed: s,
                step_offset: 0,
            }
        }
        let fx = failures.x.clone();
        engine.advance(
            sc,
            &phase(h, Role::Design, h.step_design, &fx, s),
            &mut designs,
        )?;
        let dx = designs.x.clone();
        engine.advance(
            sc,
            &phase(h, Role::Exogenous, h.step_exogenous, &dx, s),
            &mut failures,
        )?;
        if rep > 0 {
            times.push(t.elapsed().as_secs_f64());
        }
    }
    Ok(median(&times))
}

/// Runs the command.
pub fn run(a: &BenchArgs) -> Result<()> {
    a.render_size()?;
    match a.system.as_str() {
        "render" if a.engine.backend == super::common::BackendKind::Gpu => {
            #[cfg(feature = "gpu")]
            return super::bench_render_gpu::render_mode(a);
            #[cfg(not(feature = "gpu"))]
            return Err(Error::input(
                "--backend gpu: this failmode was built without the gpu feature",
            ));
        }
        "render" => return super::bench_vision::render_mode(a),
        "nn" => return super::bench_vision::nn_mode(a),
        _ => {}
    }
    let batch = a.batch.unwrap_or(1000);
    if batch == 0 || a.reps == 0 || a.round_reps == 0 {
        return Err(Error::input(
            "--batch, --reps and --round-reps must be positive",
        ));
    }
    let r = a.common.resolve(&a.system)?;
    let sc = r.scenario.as_ref();
    let engine = r.engine(&a.engine)?;
    let seed = a.common.seed;
    let out = a.common.with_pool(|| -> Result<serde_json::Value> {
        let threads = rayon::current_num_threads();
        let has_phi = sc.spec().exogenous_dim() > 0;
        // The CPU times independent (θ, φ) pairs; a GPU engine batches a
        // population against one counterpart member.
        let on_gpu = engine.info().kind == "gpu";
        let time = |wrt| {
            if on_gpu {
                time_engine(sc, engine.as_ref(), batch, a.reps, seed, wrt)
            } else {
                time_pairs(sc, batch, a.reps, seed, wrt)
            }
        };
        let t_cost = time(Wrt::None)?;
        let t_gt = time(Wrt::Design)?;
        let t_gp = if has_phi { time(Wrt::Exogenous)? } else { f64::NAN };
        let round = if has_phi {
            time_round(sc, engine.as_ref(), a.round_reps, seed)?
        } else {
            f64::NAN
        };
        let b = batch as f64;
        Ok(serde_json::json!({
            "system": sc.spec().name,
            "backend": engine.info(),
            "precision": if on_gpu { "f32" } else { "f64" },
            "batching": if on_gpu { "one counterpart member x batch" } else { "independent pairs" },
            "batch": batch,
            "threads": threads,
            "batch_seconds": t_cost,
            "cost_evals_per_s": b / t_cost,
            "grad_theta_evals_per_s": b / t_gt,
            "grad_phi_evals_per_s": if has_phi { serde_json::json!(b / t_gp) } else { serde_json::Value::Null },
            "grad_theta_over_cost": t_gt / t_cost,
            "grad_phi_over_cost": if has_phi { serde_json::json!(t_gp / t_cost) } else { serde_json::Value::Null },
            "round_s": if has_phi { serde_json::json!(round) } else { serde_json::Value::Null },
        }))
    })??;
    if a.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&out).expect("serialises")
        );
    } else {
        outln!(
            "{} on {} {} ({} threads), batches of {} ({}), {}:",
            out["system"].as_str().unwrap_or(""),
            out["backend"]["kind"].as_str().unwrap_or(""),
            out["backend"]["device"].as_str().unwrap_or(""),
            out["threads"],
            batch,
            out["batching"].as_str().unwrap_or(""),
            out["precision"].as_str().unwrap_or("")
        );
        outln!(
            "  cost:                {:>12.0} evals/s ({:.2} ms per batch)",
            out["cost_evals_per_s"].as_f64().unwrap_or(f64::NAN),
            1e3 * out["batch_seconds"].as_f64().unwrap_or(f64::NAN)
        );
        outln!(
            "  cost + ∂J/∂θ:        {:>12.0} evals/s ({:.2}x a cost)",
            out["grad_theta_evals_per_s"].as_f64().unwrap_or(f64::NAN),
            out["grad_theta_over_cost"].as_f64().unwrap_or(f64::NAN)
        );
        if let Some(x) = out["grad_phi_evals_per_s"].as_f64() {
            outln!(
                "  cost + ∂J/∂φ:        {:>12.0} evals/s ({:.2}x a cost)",
                x,
                out["grad_phi_over_cost"].as_f64().unwrap_or(f64::NAN)
            );
        }
        if let Some(x) = out["round_s"].as_f64() {
            outln!("  one RADIUM round at the defaults: {:.4} s", x);
        }
    }
    Ok(())
}
