//! `failmode posterior DIR --label nominal|calibrated|subset:I --count N`:
//! samples of a trained diagnosis flow q(· | c) (thesis §6.2) at the nominal
//! label 0_K, the calibrated label c* or a subset's one-hot label e_I, as CSV
//! with the problem's column names on standard output (or `--out FILE`).
//! With `--backend gpu` a spline flow's samples come from the GPU kernels
//! in `f32`, mapping the same base draws.

use crate::cli::common::BackendKind;
use crate::cli::flow_backend::{self, FlowBackend};
use crate::diagnose::posterior::draw;
use crate::error::{Error, Result};
use crate::flow::ConditionalFlow;
use crate::report::diagnose::{SeedManifest, samples_csv};
use std::path::PathBuf;

/// Flags of `failmode posterior`.
#[derive(clap::Args, Debug)]
pub struct PosteriorArgs {
    /// A diagnosis folder (`failmode diagnose --out`) or one of its seed folders.
    pub dir: PathBuf,
    /// nominal, calibrated or subset:I (0-based).
    #[arg(long, default_value = "calibrated")]
    pub label: String,
    /// Number of samples.
    #[arg(long, default_value_t = 1000)]
    pub count: usize,
    /// Which training seed of a sweep folder.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Seed of the base noise of the samples.
    #[arg(long, default_value_t = 0)]
    pub sample_seed: u64,
    /// Write the CSV here instead of standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Where to sample: cpu (f64), gpu (a spline flow's f32 kernels, for
    /// large --count), or auto (a hardware GPU if any, else the CPU).
    #[arg(long, value_enum, default_value_t = BackendKind::Cpu)]
    pub backend: BackendKind,
}

/// The label a `--label` value names, with the chain its samples draw from.
pub fn parse_label(text: &str, m: &SeedManifest, k: usize) -> Result<(Vec<f64>, u32)> {
    match text {
        "nominal" => Ok((vec![0.0; k], 0)),
        "calibrated" => Ok((m.vector("eval_label"), 1)),
        _ => {
            let i = text
                .strip_prefix("subset:")
                .and_then(|i| i.parse::<usize>().ok())
                .ok_or_else(|| {
                    Error::input(format!(
                        "--label {text}: expected nominal, calibrated or subset:I"
                    ))
                })?;
            if i >= k {
                return Err(Error::input(format!(
                    "--label {text}: the run has {k} subset labels (0 … {})",
                    k.saturating_sub(1)
                )));
            }
            let mut e = vec![0.0; k];
            e[i] = 1.0;
            Ok((e, 2 + i as u32))
        }
    }
}

/// Runs the command.
pub fn run(a: &PosteriorArgs) -> Result<()> {
    let dir = crate::report::diagnose::seed_folder(&a.dir, a.seed)?;
    let m = SeedManifest::read(&dir)?;
    let flow = crate::report::diagnose::load_flow(&dir)?;
    let k = flow.context_dim();
    let (label, chain) = parse_label(&a.label, &m, k)?;
    if label.len() != k {
        return Err(Error::input(format!(
            "{}: the manifest's label has {} entries, the flow {k}",
            dir.display(),
            label.len()
        )));
    }
    let u = match flow_backend::select(a.backend, &flow)? {
        FlowBackend::Cpu => draw(&flow, &label, a.count, a.sample_seed, chain),
        #[cfg(feature = "gpu")]
        FlowBackend::Gpu(engine) => {
            let gpu =
                crate::backend::gpu::flow::GpuNsf::new(&engine, flow_backend::spline(&flow)?)?;
            let z =
                crate::diagnose::posterior::base_draws(flow.dim(), a.count, a.sample_seed, chain);
            let (u, _) = gpu.sample(&z, &label)?;
            u.into_iter().map(f64::from).collect()
        }
    };
    let csv = samples_csv(&m.names(), &u);
    match &a.out {
        Some(p) => crate::report::write_atomic(p, csv.as_bytes()),
        None => {
            out!("{csv}");
            Ok(())
        }
    }
}
