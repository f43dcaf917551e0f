//! `failmode compare SYSTEM... --study simtime --simtime-trials T --out DIR`:
//! the thesis's Table 5.1 alone, for systems whose RADIUM sweep is too long
//! to run for its timings (a vision rollout takes seconds): per system,
//! seconds per rollout without AD and with ∂J/∂θ and ∂J/∂φ, one rollout at a
//! time on one thread over T trials, and batched on the engine
//! ([`crate::algo::compare::simtime`]; `--batch-designs` designs × max(T, 10)
//! φs, default 1).
//!
//! Writes `simtime.md` (the table a sweep writes) into `DIR`, or into
//! `DIR/SYSTEM/` for several systems, and prints each. Several systems are
//! resolved, and the output folder checked, before any rollout is timed.

use super::CompareArgs;
use crate::algo::compare::simtime;
use crate::error::{Error, Result};
use crate::registry;
use crate::report::OutDir;
use crate::report::compare as files;
use std::path::Path;

/// Runs the study on `systems` (distinct, at least one).
pub fn run(a: &CompareArgs, out_path: &Path, systems: &[String]) -> Result<()> {
    if a.simtime_trials == 0 {
        return Err(Error::input(
            "--simtime-trials 0: --study simtime times at least one rollout of each kind",
        ));
    }
    let batch_designs = a.study.batch_designs;
    if batch_designs == 0 || batch_designs > simtime::SWEEP_BATCH_DESIGNS {
        return Err(Error::input(format!(
            "--batch-designs {batch_designs}: must be 1 to {}",
            simtime::SWEEP_BATCH_DESIGNS
        )));
    }
    let mut resolved = Vec::new();
    for (i, system) in systems.iter().enumerate() {
        if systems[..i].contains(system) {
            return Err(Error::input(format!("compare: {system} is named twice")));
        }
        let entry = registry::entry(system)?;
        let r = a.common.resolve(system)?;
        if r.scenario.spec().exogenous_dim() == 0 {
            return Err(Error::input(format!(
                "{system}: --study simtime times rollouts over exogenous samples, and it has none"
            )));
        }
        let engine = r.engine(&a.engine)?;
        let dir = if systems.len() == 1 {
            out_path.to_path_buf()
        } else {
            out_path.join(system)
        };
        resolved.push((system, entry, r, engine, dir));
    }
    let mut outs = Vec::new();
    for (.., dir) in &resolved {
        outs.push(OutDir::prepare(dir, a.overwrite)?);
    }
    for ((system, entry, r, engine, _), out) in resolved.iter().zip(&outs) {
        let sc = r.scenario.as_ref();
        let (sim, threads) = a.common.with_pool(|| {
            simtime::simtime_batched(
                sc,
                engine.as_ref(),
                a.simtime_trials,
                batch_designs,
                a.common.seed,
            )
            .map(|s| (s, rayon::current_num_threads()))
        })??;
        let md = files::simtime_md(system, &sim, threads, entry.caps.thesis_rollout);
        out.write("simtime.md", &md)?;
        out!("{md}");
        outln!("wrote {}", out.file("simtime.md").display());
    }
    Ok(())
}
