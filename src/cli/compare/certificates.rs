//! `failmode compare SYSTEM --study certificates [--design [LABEL=]FILE]…
//! --out DIR`: the system's nominal design (`initial`) and each given design
//! certified with one plan on the same draws
//! ([`crate::algo::compare::certificates`], the thesis's Fig. 3.5b).
//!
//! Writes `certificates.md` and `certificates.csv` (one row per design),
//! `cdf.svg` (every design's fresh maxima and its upper-level GEV on one CDF
//! plot), each design's own certificate under `certificates/LABEL/` (as
//! `failmode certify` writes it) and `manifest.json`.

use super::CompareArgs;
use super::studies::cpu_model;
use crate::algo::certify::bayes::SamplerConfig;
use crate::algo::certify::{Plan, Quantity};
use crate::algo::compare::certificates::certify_designs;
use crate::error::{Error, Result};
use crate::plot::{certificate, certificates as picture};
use crate::report::OutDir;
use crate::report::certificate as tables;
use crate::report::certificates as files;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `[LABEL=]FILE` as (label, path); a bare file is labelled `optimised`
/// (the second and later `optimised-2`, …).
fn parse_design(s: &str, k: usize) -> Result<(String, PathBuf)> {
    let (label, file) = match s.split_once('=') {
        Some((l, f)) => (l.trim().to_string(), f),
        None if k == 0 => ("optimised".to_string(), s),
        None => (format!("optimised-{}", k + 1), s),
    };
    if label.is_empty()
        || !label
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(Error::input(format!(
            "--design {s}: the label must be letters, digits, '-' or '_'"
        )));
    }
    Ok((label, PathBuf::from(file)))
}

/// Runs the study.
pub fn run(a: &CompareArgs, out_path: &Path) -> Result<()> {
    let f = &a.study;
    let r = a.common.resolve(&a.system)?;
    let sc = r.scenario.as_ref();
    let spec = sc.spec();
    let quantity = if f.metric == "cost" {
        Quantity::Cost
    } else {
        match sc.metric_names().iter().position(|n| n == &f.metric) {
            Some(k) => Quantity::Metric(k, f.metric.clone()),
            None => {
                return Err(Error::input(format!(
                    "--metric {}: {} reports the metrics: cost{}",
                    f.metric,
                    spec.name,
                    sc.metric_names()
                        .iter()
                        .map(|n| format!(", {n}"))
                        .collect::<String>()
                )));
            }
        }
    };
    if f.blocks < 10 || f.block_size == 0 {
        return Err(Error::input(
            "--blocks must be at least 10 and --block-size at least 1",
        ));
    }
    let nominal = sc.nominal_design().ok_or_else(|| {
        Error::input(format!(
            "{}: the system has no nominal design to certify as the initial one",
            spec.name
        ))
    })?;
    let mut designs = vec![("initial".to_string(), nominal)];
    for (k, s) in f.certify_designs.iter().enumerate() {
        let (label, path) = parse_design(s, k)?;
        if designs.iter().any(|d| d.0 == label) {
            return Err(Error::input(format!(
                "--design {s}: the label {label} is used twice"
            )));
        }
        designs.push((label, crate::cli::run::read_init(sc, &path)?.1));
    }
    let plan = Plan {
        blocks: f.blocks,
        block_size: f.block_size,
        check_blocks: f.blocks,
        seed: a.common.seed,
        quantity,
        vary: None,
        level: 0.97,
        sampler: SamplerConfig::default(),
        chunk: 1 << 15,
    };
    let engine = r.engine(&a.engine)?;
    let out = OutDir::prepare(out_path, a.overwrite)?;
    let start = Instant::now();
    let certified = a.common.with_pool(|| {
        certify_designs(
            sc,
            engine.as_ref(),
            &designs,
            &plan,
            &mut |k, done, total| {
                if done == total {
                    eprintln!("certified {} ({} rollouts)", designs[k].0, total);
                }
            },
        )
    })??;
    let seconds = start.elapsed().as_secs_f64();
    for c in &certified {
        let dir = OutDir::prepare(&out.file(&format!("certificates/{}", c.label)), true)?;
        let x = &c.certificate;
        dir.write(
            "certificate.json",
            serde_json::to_string_pretty(&x.to_json()).expect("JSON of numbers") + "\n",
        )?;
        dir.write(
            "certificate.txt",
            format!(
                "{}\n\n{}\n{}\n",
                x.summary.to_text(),
                x.ks_table(),
                x.statement()
            ),
        )?;
        dir.write("maxima.csv", tables::maxima_csv(&x.fit.values))?;
        dir.write("check_maxima.csv", tables::maxima_csv(&x.check.values))?;
        dir.write("cdf.svg", certificate::cdf_svg(x)?)?;
    }
    let md = files::certificates_md(&a.system, &certified);
    out.write("certificates.md", &md)?;
    out.write("certificates.csv", files::certificates_csv(&certified))?;
    out.write("cdf.svg", picture::overlay_svg(&a.system, &certified)?)?;
    let manifest = serde_json::json!({
        "command": "compare",
        "study": "certificates",
        "system": a.system,
        "designs": designs.iter().map(|d| d.0.clone()).collect::<Vec<_>>(),
        "design_files": f.certify_designs,
        "blocks": f.blocks,
        "block_size": f.block_size,
        "metric": f.metric,
        "level": plan.level,
        "seed": a.common.seed,
        "overrides": r.overrides,
        "threads": rayon::current_num_threads(),
        "cpu": cpu_model(),
        "wall_s": seconds,
        "version": env!("CARGO_PKG_VERSION"),
    });
    out.write(
        "manifest.json",
        serde_json::to_string_pretty(&manifest).expect("JSON") + "\n",
    )?;
    out!("{md}");
    outln!("wrote {}", out.path.display());
    Ok(())
}
