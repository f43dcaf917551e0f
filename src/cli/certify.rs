//! `failmode certify SYSTEM --design FILE --out DIR`: a statistical
//! certificate of a design (the thesis's Algorithms 3.3.1 and 3.3.2, section 3.4.4):
//! block maxima of the cost (or of a named metric, or of the sensitivity
//! slope), their GEV posterior, the bound or quantile at the 97% levels, the
//! one-sided KS soundness checks printed as Tables 3.1–3.2, the CDF plot, and
//! DIR/certificate.json saying in words what was shown.

use crate::algo::certify::bayes::SamplerConfig;
use crate::algo::certify::{self, Plan, Quantity};
use crate::backend::Engine;
use crate::cli::common::Common;
use crate::error::{Error, Result};
use crate::plot::certificate;
use crate::report::OutDir;
use crate::report::certificate as tables;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

/// Flags of `failmode certify`.
#[derive(clap::Args, Debug)]
pub struct CertifyArgs {
    /// The system (see `failmode list`).
    pub system: String,
    /// The design to certify: a CSV with a header naming the system's design
    /// parameters (a designs.csv); the row with chosen = 1 if there is a
    /// `chosen` column, else the first row.
    #[arg(long, value_name = "FILE")]
    pub design: PathBuf,
    /// Number of blocks M (block maxima fitted).
    #[arg(long, default_value_t = 1000)]
    pub blocks: usize,
    /// Rollouts per block N.
    #[arg(long, default_value_t = 1000)]
    pub block_size: usize,
    /// Fresh blocks from an independent stream for the soundness checks (default: --blocks).
    #[arg(long)]
    pub check_blocks: Option<usize>,
    /// What to maximise: `cost`, or the name of one of the system's trace metrics.
    #[arg(long, default_value = "cost")]
    pub metric: String,
    /// Certify the sensitivity |J(φ₁) − J(φ₂)| / ‖φ₁ − φ₂‖ instead (Algorithm 3.3.2).
    #[arg(long)]
    pub sensitivity: bool,
    /// With --sensitivity: the exogenous parameters (or prior blocks) to vary,
    /// comma-separated; the others stay at their nominal values (default: all vary).
    #[arg(long, value_delimiter = ',', requires = "sensitivity")]
    pub vary: Vec<String>,
    /// Confidence level q of the parameter levels.
    #[arg(long, default_value_t = 0.97)]
    pub level: f64,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the results of an existing, non-empty output folder.
    #[arg(long)]
    pub overwrite: bool,
    /// Flags shared by every computing command.
    #[command(flatten)]
    pub common: Common,
    /// Where to compute.
    #[command(flatten)]
    pub engine: crate::cli::common::EngineFlags,
}

/// Runs `failmode certify`.
pub fn run(a: &CertifyArgs) -> Result<()> {
    let r = a.common.resolve(&a.system)?;
    let sc = r.scenario.as_ref();
    let spec = sc.spec();
    let quantity = if a.metric == "cost" {
        Quantity::Cost
    } else {
        let names = sc.metric_names();
        match names.iter().position(|n| n == &a.metric) {
            Some(k) => Quantity::Metric(k, a.metric.clone()),
            None => {
                return Err(Error::input(format!(
                    "--metric {}: {} reports {}",
                    a.metric,
                    spec.name,
                    if names.is_empty() {
                        "no trace metrics (use --metric cost)".to_string()
                    } else {
                        format!("the metrics: cost, {}", names.join(", "))
                    }
                )));
            }
        }
    };
    let vary = if a.sensitivity {
        if spec.exogenous_dim() == 0 {
            return Err(Error::input(format!(
                "--sensitivity: {} has no exogenous parameters to vary",
                spec.name
            )));
        }
        Some(if a.vary.is_empty() {
            (0..spec.exogenous_dim()).collect()
        } else {
            certify::resolve_vary(sc, &a.vary)?
        })
    } else {
        None
    };
    if !(a.level > 0.5 && a.level < 1.0) {
        return Err(Error::input(format!(
            "--level {}: must lie strictly between 0.5 and 1",
            a.level
        )));
    }
    let (_, theta) = crate::cli::run::read_init(sc, &a.design)?;
    let plan = Plan {
        blocks: a.blocks,
        block_size: a.block_size,
        check_blocks: a.check_blocks.unwrap_or(a.blocks),
        seed: a.common.seed,
        quantity,
        vary,
        level: a.level,
        sampler: SamplerConfig::default(),
        chunk: 1 << 15,
    };
    if plan.blocks < 10 || plan.check_blocks < 10 || plan.block_size == 0 {
        return Err(Error::input(
            "--blocks and --check-blocks must be at least 10 and --block-size at least 1",
        ));
    }
    let engine = r.engine(&a.engine)?;
    let out = OutDir::prepare(&a.out, a.overwrite)?;
    let start = Instant::now();
    let cert = a.common.with_pool(|| {
        let engine: &dyn Engine = engine.as_ref();
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(0);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "certify [{bar:30}] {pos}/{len} rollouts eta {eta}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b
        });
        let res = certify::certify(sc, engine, &theta, &plan, |done, total| {
            if let Some(b) = &bar {
                b.set_length(total as u64);
                b.set_position(done as u64);
            }
        });
        if let Some(b) = &bar {
            b.finish_and_clear();
        }
        res
    })??;
    let seconds = start.elapsed().as_secs_f64();

    let mut json = cert.to_json();
    json["seconds"] = serde_json::json!(seconds);
    json["design_file"] = serde_json::json!(a.design.display().to_string());
    json["overrides"] = serde_json::json!(r.overrides);
    json["threads"] = serde_json::json!(rayon::current_num_threads());
    let text = format!(
        "{}\n\n{}\n{}\n",
        cert.summary.to_text(),
        cert.ks_table(),
        cert.statement()
    );
    out.write(
        "certificate.json",
        serde_json::to_string_pretty(&json).expect("JSON of numbers") + "\n",
    )?;
    out.write("certificate.txt", &text)?;
    out.write("maxima.csv", tables::maxima_csv(&cert.fit.values))?;
    out.write("check_maxima.csv", tables::maxima_csv(&cert.check.values))?;
    if let Some(p) = &cert.summary.posterior {
        out.write("posterior.csv", tables::posterior_csv(p))?;
    }
    out.write("cdf.svg", certificate::cdf_svg(&cert)?)?;

    outln!(
        "certificate of {} for {} ({} simulations in {:.1} s)",
        cert.what(),
        cert.system,
        cert.fit.simulations + cert.check.simulations,
        seconds
    );
    out!("{text}");
    if let Some(w) = cert.summary.mixing_warning() {
        eprintln!("warning: {w}");
    }
    if let Some(w) = cert.summary.prior_warning() {
        eprintln!("warning: {w}");
    }
    if cert.fit.nonfinite + cert.check.nonfinite > 0 {
        eprintln!(
            "warning: {} simulations returned a non-finite value and were left out",
            cert.fit.nonfinite + cert.check.nonfinite
        );
    }
    outln!("wrote {}", out.path.display());
    Ok(())
}
