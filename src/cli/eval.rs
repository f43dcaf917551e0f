//! `failmode eval`: the cost (and gradients) of row i of a design file with
//! row i of an exogenous file; a file with one row is paired with every row of
//! the other. CSV in (with a header of parameter names, or none), CSV or JSON
//! out. Used to cross-check failmode against other implementations, and
//! its engines against each other: the costs come from the engine `--backend`
//! selects (`--backend gpu` evaluates on the GPU's kernels, in `f32`).

use super::common::{Common, EngineFlags};
use crate::backend::Engine;
use crate::error::{Error, Result};
use crate::report::csv::{fmt_num, read_vectors};
use crate::scenario::{Scenario, Wrt};
use rayon::prelude::*;
use std::path::PathBuf;

/// Flags of `failmode eval`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// The system.
    pub system: String,
    /// CSV of designs θ.
    #[arg(long)]
    pub designs: PathBuf,
    /// CSV of exogenous parameters φ.
    #[arg(long)]
    pub exogenous: PathBuf,
    /// Also output ∂J/∂θ and ∂J/∂φ.
    #[arg(long)]
    pub grad: bool,
    /// Print JSON instead of CSV.
    #[arg(long)]
    pub json: bool,
    /// Write to this file instead of standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Flags shared by every computing command.
    #[command(flatten)]
    pub common: Common,
    /// Where to compute.
    #[command(flatten)]
    pub engine: EngineFlags,
}

/// Costs (and gradients with respect to `wrt`) of row k of `thetas` (`nt`
/// rows) with row k of `phis` (`np` rows) on `engine`; a population of one row
/// is paired with every row of the other. One row against many is one 1×m
/// (or n×1) cost matrix; equal row counts are one 1×1 cost matrix per pair.
/// Returns the k costs and the k row-major gradients.
pub fn engine_pairs(
    engine: &dyn Engine,
    sc: &dyn Scenario,
    thetas: &[f64],
    phis: &[f64],
    (nt, np): (usize, usize),
    wrt: Wrt,
) -> Result<(Vec<f64>, Vec<f64>)> {
    if nt == 1 || np == 1 {
        let ev = engine.cost_matrix(sc, thetas, phis, wrt)?;
        return Ok((ev.cost, ev.grad));
    }
    let (dt, dp) = (sc.spec().design_dim(), sc.spec().exogenous_dim());
    let each: Vec<(Vec<f64>, Vec<f64>)> = (0..nt)
        .into_par_iter()
        .map(|k| {
            let ev = engine.cost_matrix(
                sc,
                &thetas[k * dt..(k + 1) * dt],
                &phis[k * dp..(k + 1) * dp],
                wrt,
            )?;
            Ok((ev.cost, ev.grad))
        })
        .collect::<Result<_>>()?;
    let mut cost = Vec::with_capacity(nt);
    let mut grad = Vec::new();
    for (c, g) in each {
        cost.extend(c);
        grad.extend(g);
    }
    Ok((cost, grad))
}

/// Runs the command.
pub fn run(a: &EvalArgs) -> Result<()> {
    let r = a.common.resolve(&a.system)?;
    let sc = r.scenario.as_ref();
    let spec = sc.spec();
    let (th, nt) = read_vectors(&a.designs, &spec.design_names)?;
    let (ph, np) = if spec.exogenous_dim() == 0 {
        (Vec::new(), 1)
    } else {
        read_vectors(&a.exogenous, &spec.exogenous_names)?
    };
    if nt != np && nt != 1 && np != 1 {
        return Err(Error::input(format!(
            "{} has {nt} rows and {} has {np}: row counts must match or one file must have one row",
            a.designs.display(),
            a.exogenous.display()
        )));
    }
    let k = nt.max(np);
    let engine = r.engine(&a.engine)?;
    let (cost, gt, gp) = a.common.with_pool(|| -> Result<_> {
        let e = engine.as_ref();
        let (c, _) = engine_pairs(e, sc, &th, &ph, (nt, np), Wrt::None)?;
        let (gt, gp) = if a.grad {
            (
                engine_pairs(e, sc, &th, &ph, (nt, np), Wrt::Design)?.1,
                engine_pairs(e, sc, &th, &ph, (nt, np), Wrt::Exogenous)?.1,
            )
        } else {
            (Vec::new(), Vec::new())
        };
        Ok((c, gt, gp))
    })??;
    let (dt, dp) = (spec.design_dim(), spec.exogenous_dim());
    let text = if a.json {
        let rows: Vec<serde_json::Value> = (0..k)
            .map(|p| {
                let mut o = serde_json::json!({ "cost": cost[p] });
                if a.grad {
                    o["grad_design"] = serde_json::json!(gt[p * dt..(p + 1) * dt]);
                    o["grad_exogenous"] = serde_json::json!(gp[p * dp..(p + 1) * dp]);
                }
                o
            })
            .collect();
        serde_json::to_string_pretty(&rows).expect("serialises") + "\n"
    } else {
        let mut cols = vec!["cost".to_string()];
        if a.grad {
            cols.extend(spec.design_names.iter().map(|n| format!("d_{n}")));
            cols.extend(spec.exogenous_names.iter().map(|n| format!("d_{n}")));
        }
        let mut s = cols.join(",") + "\n";
        for p in 0..k {
            let mut f = vec![fmt_num(cost[p])];
            if a.grad {
                f.extend(gt[p * dt..(p + 1) * dt].iter().map(|&x| fmt_num(x)));
                f.extend(gp[p * dp..(p + 1) * dp].iter().map(|&x| fmt_num(x)));
            }
            s.push_str(&f.join(","));
            s.push('\n');
        }
        s
    };
    match &a.out {
        Some(p) => crate::report::write_atomic(p, text.as_bytes()),
        None => {
            out!("{text}");
            Ok(())
        }
    }
}
