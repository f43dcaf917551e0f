//! `failmode score DIR --data FILE`: likelihood-ratio anomaly scores of
//! points under a trained diagnosis flow (thesis §6.2),
//! s(x) = log q(x | c*) − log q(x | 0_K), with both log-densities, as CSV
//! on standard output (or `--out FILE`). Higher means more anomalous.
//! With `--backend gpu` a spline flow's log-densities come from the GPU
//! kernels in `f32` (the score is their difference).

use crate::cli::common::BackendKind;
use crate::cli::flow_backend::{self, FlowBackend};
use crate::diagnose::density::scores;
use crate::diagnose::objective::log_prob_rows;
use crate::error::{Error, Result};
use crate::flow::ConditionalFlow;
use crate::report::csv::fmt_num;
use crate::report::diagnose::SeedManifest;
use std::path::PathBuf;

/// Flags of `failmode score`.
#[derive(clap::Args, Debug)]
pub struct ScoreArgs {
    /// A diagnosis folder (`failmode diagnose --out`) or one of its seed folders.
    pub dir: PathBuf,
    /// CSV of points, with the run's column names as header (or no header).
    #[arg(long, value_name = "FILE")]
    pub data: PathBuf,
    /// Which training seed of a sweep folder.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write the CSV here instead of standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Where to score: cpu (f64), gpu (a spline flow's f32 kernels, for
    /// large files), or auto (a hardware GPU if any, else the CPU).
    #[arg(long, value_enum, default_value_t = BackendKind::Cpu)]
    pub backend: BackendKind,
}

/// Runs the command.
pub fn run(a: &ScoreArgs) -> Result<()> {
    let dir = crate::report::diagnose::seed_folder(&a.dir, a.seed)?;
    let m = SeedManifest::read(&dir)?;
    let names = m.names();
    let t = crate::report::csv::read(&a.data)?;
    let header = !t
        .columns
        .iter()
        .enumerate()
        .all(|(i, c)| *c == format!("c{i}"));
    if t.columns.len() != names.len() || (header && t.columns != names) {
        return Err(Error::input(format!(
            "{}:{}: columns {}, expected {} ({})",
            a.data.display(),
            t.lines
                .first()
                .map_or(1, |l| if header { l - 1 } else { *l }),
            t.columns.join(", "),
            names.len(),
            names.join(", ")
        )));
    }
    let x: Vec<f64> = t.rows.iter().flatten().copied().collect();
    let flow = crate::report::diagnose::load_flow(&dir)?;
    let label = m.vector("eval_label");
    if label.len() != flow.context_dim() {
        return Err(Error::input(format!(
            "{}: the manifest's label does not fit the flow",
            dir.display()
        )));
    }
    let nominal = vec![0.0; label.len()];
    let (s, la, ln) = match flow_backend::select(a.backend, &flow)? {
        FlowBackend::Cpu => (
            scores(&flow, &x, &label),
            log_prob_rows(&flow, &x, &label),
            log_prob_rows(&flow, &x, &nominal),
        ),
        #[cfg(feature = "gpu")]
        FlowBackend::Gpu(engine) => {
            let gpu =
                crate::backend::gpu::flow::GpuNsf::new(&engine, flow_backend::spline(&flow)?)?;
            let wide = |v: Vec<f32>| -> Vec<f64> { v.into_iter().map(f64::from).collect() };
            let la = wide(gpu.log_prob(&x, &label)?);
            let ln = wide(gpu.log_prob(&x, &nominal)?);
            let s = la.iter().zip(&ln).map(|(a, b)| a - b).collect();
            (s, la, ln)
        }
    };
    let mut csv = String::from("score,log_q_anomaly,log_q_nominal\n");
    for i in 0..s.len() {
        csv.push_str(&format!(
            "{},{},{}\n",
            fmt_num(s[i]),
            fmt_num(la[i]),
            fmt_num(ln[i])
        ));
    }
    match &a.out {
        Some(p) => crate::report::write_atomic(p, csv.as_bytes()),
        None => {
            out!("{csv}");
            Ok(())
        }
    }
}
