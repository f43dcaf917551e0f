//! `failmode compare SYSTEM --study r1-ablation --seeds 4 --out DIR`: R1
//! with one setting changed at a time ([`crate::algo::compare::r1_ablation`];
//! `--variants`, default quenching × tempering), each variant an ordinary
//! comparison of R1 alone in `DIR/VARIANT/` (with its checkpoints: an
//! interrupted variant resumes when the study is run again, and a finished
//! one whose runs have the variant's settings is kept). Then `ablation.csv`,
//! `ablation.md` and `ablation.svg` (per seed and the mean, one bar per
//! variant: test failure rate and p99 cost) from the variants' run folders.

use super::CompareArgs;
use super::studies::seeds;
use crate::algo::compare::r1_ablation::{self, DEFAULT_VARIANTS, Variant, VariantSummary};
use crate::algo::compare::tickets::Dispatch;
use crate::config::{Algo, Hyper};
use crate::dist;
use crate::error::{Error, Result};
use crate::plot::bars::{self, Panel};
use crate::report::OutDir;
use crate::report::manifest::Manifest;
use crate::report::r1_ablation as files;
use std::path::{Path, PathBuf};

/// Runs the study.
pub fn run(a: &CompareArgs, out_path: &Path) -> Result<()> {
    let variants: Vec<Variant> = if a.study.variants.is_empty() {
        DEFAULT_VARIANTS.to_vec()
    } else {
        a.study
            .variants
            .iter()
            .map(|s| Variant::parse(s))
            .collect::<Result<_>>()?
    };
    let algo = match a.algos.as_deref() {
        None => Algo::R1,
        Some([one]) => Algo::parse(one.trim())?,
        Some(_) => {
            return Err(Error::input(
                "--algos: the ablation runs one method (default r1)",
            ));
        }
    };
    let seeds = seeds(a, 4)?;
    let mut r = a.common.resolve(&a.system)?;
    a.radium.apply(&mut r.hyper)?;
    let defaults = Hyper {
        algo,
        ..r.hyper.clone()
    };
    // The study's folder holds the variants' folders: an existing one is
    // kept (that is how the study resumes).
    let out = OutDir::prepare(out_path, true)?;
    let mut summaries = Vec::new();
    for v in &variants {
        let dir = out_path.join(v.label());
        let mut expected = defaults.clone();
        v.apply(&mut expected);
        // With --overwrite every variant runs again, a stale folder included.
        let kept = if a.overwrite {
            None
        } else {
            finished(&dir, algo, &seeds, &expected)?
        };
        let runs = match kept {
            Some(runs) => {
                eprintln!("{}: finished, kept", dir.display());
                runs
            }
            None => {
                super::run_with(
                    &dist::Solo,
                    &Dispatch::shared(),
                    &variant_args(a, *v, algo, &dir),
                )?;
                finished(&dir, algo, &seeds, &expected)?.ok_or_else(|| {
                    Error::runtime(format!(
                        "{}: the variant's runs did not finish with its settings",
                        dir.display()
                    ))
                })?
            }
        };
        summaries.push(r1_ablation::summarise(&v.label(), runs));
    }
    out.write("ablation.csv", files::ablation_csv(&a.system, &summaries))?;
    let md = files::ablation_md(&a.system, &defaults, &summaries);
    out.write("ablation.md", &md)?;
    out.write("ablation.svg", picture(&a.system, algo, &seeds, &summaries))?;
    out!("{md}");
    outln!(
        "wrote {}/{{ablation.csv, ablation.md, ablation.svg}}",
        out_path.display()
    );
    Ok(())
}

/// The comparison of one variant: `a` for `algo` alone into `dir`, without
/// the stress test and the rollout timing, resuming it when a checkpoint of
/// an interrupted sweep is there.
fn variant_args(a: &CompareArgs, v: Variant, algo: Algo, dir: &Path) -> CompareArgs {
    let mut va = a.clone();
    va.study.study = None;
    va.more_systems.clear();
    va.algos = Some(vec![algo.name().to_string()]);
    va.stress_samples = 0;
    va.simtime_trials = 0;
    match v {
        Variant::Defaults => {}
        Variant::NoQuench => va.radium.quench = Some(0),
        Variant::Tempered => va.common.set.push("temper=true".into()),
        Variant::TemperedNoQuench => {
            va.radium.quench = Some(0);
            va.common.set.push("temper=true".into());
        }
        Variant::StepDesign(x) => va.radium.step_design = Some(x),
        Variant::StepExogenous(x) => va.radium.step_exogenous = Some(x),
    }
    let interrupted = !a.overwrite && has_checkpoint(dir);
    va.resume.resume = interrupted.then(|| dir.to_path_buf());
    va.out = Some(dir.to_path_buf());
    va
}

/// Whether any run folder under `dir/runs/` holds a checkpoint.
fn has_checkpoint(dir: &Path) -> bool {
    std::fs::read_dir(dir.join("runs")).is_ok_and(|rd| {
        rd.filter_map(|e| e.ok())
            .any(|e| e.path().join(crate::algo::checkpoint::FILE_NAME).is_file())
    })
}

/// The runs of a finished variant folder: every seed's run of `algo`
/// complete with the settings `expected`; `None` when some run is missing or
/// unfinished; an error naming the folder when a run has other settings
/// (a stale folder is never summarised as the variant).
fn finished(
    dir: &Path,
    algo: Algo,
    seeds: &[u64],
    expected: &Hyper,
) -> Result<Option<Vec<r1_ablation::VariantRun>>> {
    if !dir.join("compare.csv").is_file() {
        return Ok(None);
    }
    let mut runs = Vec::new();
    for &s in seeds {
        let run: PathBuf = dir.join(format!("runs/{}-seed{s}", algo.name()));
        if !run.join("manifest.json").is_file() {
            return Ok(None);
        }
        let m = Manifest::read(&run)?;
        if !m.complete {
            return Ok(None);
        }
        if m.hyper != *expected {
            return Err(Error::input(format!(
                "{}: its runs have other settings than the variant (pass --overwrite to run it again)",
                dir.display()
            )));
        }
        runs.push(files::run_of(&m));
    }
    Ok(Some(runs))
}

/// `ablation.svg`: per seed and for the mean over seeds, one bar per
/// variant; panels test failure rate and p99 cost.
fn picture(system: &str, algo: Algo, seeds: &[u64], v: &[VariantSummary]) -> String {
    let mut groups: Vec<String> = seeds.iter().map(|s| format!("seed {s}")).collect();
    groups.push("mean".into());
    let panel = |title: &str,
                 f: fn(&r1_ablation::VariantRun) -> f64,
                 mean: fn(&VariantSummary) -> f64| Panel {
        title: title.into(),
        values: seeds
            .iter()
            .map(|&s| {
                v.iter()
                    .map(|x| x.runs.iter().find(|r| r.seed == s).map_or(f64::NAN, f))
                    .collect()
            })
            .chain(std::iter::once(v.iter().map(mean).collect()))
            .collect(),
    };
    let series: Vec<String> = v.iter().map(|x| x.label.clone()).collect();
    bars::grouped_svg(
        &format!(
            "{system}: {} variants, test set of each chosen design",
            algo.name()
        ),
        &groups,
        &series,
        &[
            panel(
                "test failure rate",
                |r| r.failure_rate,
                |x| x.failure_rate.0,
            ),
            panel("test p99 cost", |r| r.p99, |x| x.p99.0),
        ],
    )
}
