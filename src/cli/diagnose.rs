//! `failmode diagnose PROBLEM --out DIR`: trains CALNF (thesis Algorithm
//! 6.2.1), a baseline (β-NSF, the W2-regularised continuous flow) or an
//! ablation (Table 6.2) on a diagnosis problem, for training seeds 0 … N − 1,
//! and writes the folder [`crate::report::diagnose`] describes. A seed whose
//! folder already holds a complete run with the same configuration is skipped,
//! so an interrupted sweep continues where it stopped.
//!
//! Problems come from the registry of diagnosis problems
//! ([`crate::diagnose::problems`]): `two-moons` (synthetic, thesis Fig. 6.1),
//! `atc-nyc` (the air-traffic model) and `density` (a user's own points:
//! `--nominal A.csv --anomaly B.csv`, optional held-out sets).

use crate::diagnose::calnf::{self, Loss, Settings, Training};
use crate::diagnose::density;
use crate::diagnose::flows::{AnyFlow, FlowSpec, w2_penalty};
use crate::diagnose::problem::Problem;
use crate::diagnose::problems;
use crate::diagnose::subsample::Subsample;
use crate::error::{Error, Result};
use crate::flow::ConditionalFlow;
use crate::flow::cnf::Trace;
use crate::report::OutDir;
use crate::report::csv::fmt_num;
use crate::report::diagnose::{self as files, SeedManifest};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// What is trained.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Calibrated normalizing flows (the thesis's method).
    Calnf,
    /// The NSF trained on 1_K and 0_K with β·KL(q(·|1_K) ‖ q(·|0_K)).
    BetaNsf,
    /// The RNODE-style continuous flow with the W2 penalty λP.
    W2,
    /// Table 6.2 row "w/o c*": the label fixed at (1/K)1_K.
    NoCalibration,
    /// Table 6.2 row "w/o L_n": no nominal term.
    NoNominal,
    /// Table 6.2 row "w/o D_a^i": every subset is the whole anomaly set.
    NoSubsample,
}

/// How the ablations are formed.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ablations {
    /// One change at a time (the table's caption).
    Single,
    /// The reference's ablation script: each row adds its change to the
    /// previous one, without the balance term.
    Cumulative,
}

/// Which label a baseline's held-out value is taken at.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EvalLabel {
    /// 1_K, the label the baseline trained its anomaly term on.
    Ones,
    /// (1/K)1_K, the reference's evaluation label.
    Reference,
}

/// Which flow to train.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FlowKind {
    /// The method's own: the continuous flow for w2, else the neural spline flow.
    Auto,
    /// The neural spline flow.
    Nsf,
    /// The continuous flow.
    Cnf,
}

/// Flags of `failmode diagnose`.
#[derive(clap::Args, Debug)]
pub struct DiagnoseArgs {
    /// The problem: two-moons, atc-nyc, or density (with --nominal and --anomaly).
    pub problem: String,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// What to train.
    #[arg(long, value_enum, default_value_t = Method::Calnf)]
    pub method: Method,
    /// β of beta-nsf.
    #[arg(long, default_value_t = 0.1)]
    pub beta: f64,
    /// λ of w2.
    #[arg(long, default_value_t = 0.1)]
    pub lambda: f64,
    /// Train seeds 0 … N − 1 (finished seeds in --out are skipped).
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    /// S, the optimisation steps (default: the problem's).
    #[arg(long)]
    pub steps: Option<usize>,
    /// K, the number of subset labels.
    #[arg(long, default_value_t = 5)]
    pub labels: usize,
    /// How the anomaly subsets are drawn: bootstrap, half, per-point.
    #[arg(long, default_value = "bootstrap")]
    pub subsample: String,
    /// w_b, the weight of the balance term of CALNF (0 removes it).
    #[arg(long, default_value_t = 1.0)]
    pub balance: f64,
    /// How the ablation methods are formed.
    #[arg(long, value_enum, default_value_t = Ablations::Single)]
    pub ablations: Ablations,
    /// The label a baseline is evaluated at.
    #[arg(long, value_enum, default_value_t = EvalLabel::Ones)]
    pub eval_label: EvalLabel,
    /// Which flow.
    #[arg(long, value_enum, default_value_t = FlowKind::Auto)]
    pub flow: FlowKind,
    /// Hidden width of the continuous flow (default: the problem's, 128 on
    /// two-moons and density, 64 on atc-nyc).
    #[arg(long)]
    pub hidden: Option<usize>,
    /// RK4 steps of the continuous flow.
    #[arg(long, default_value_t = 32)]
    pub ode_steps: usize,
    /// The divergence the continuous flow's gradients differentiate: exact,
    /// or hutchinson (one Rademacher probe per point, as RNODE trains);
    /// reported log-densities are exact either way.
    #[arg(long, value_enum, default_value_t = Trace::Exact)]
    pub trace: Trace,
    /// Data seed of two-moons.
    #[arg(long, default_value_t = 0)]
    pub data_seed: u64,
    /// Posterior samples written per label.
    #[arg(long, default_value_t = 1000)]
    pub samples: usize,
    /// density: the nominal points (CSV, one row per point).
    #[arg(long, value_name = "FILE")]
    pub nominal: Option<PathBuf>,
    /// density: the anomalous points.
    #[arg(long, value_name = "FILE")]
    pub anomaly: Option<PathBuf>,
    /// density: held-out anomalies (default: the training anomalies).
    #[arg(long, value_name = "FILE")]
    pub anomaly_eval: Option<PathBuf>,
    /// density: held-out nominal points (default: the nominal points).
    #[arg(long, value_name = "FILE")]
    pub nominal_eval: Option<PathBuf>,
    /// atc-nyc: model cancellations (3 more latents).
    #[arg(long)]
    pub cancellations: bool,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Replace the results of an existing, non-empty output folder.
    #[arg(long)]
    pub overwrite: bool,
}

/// Reads a CSV of points with `expect` columns (any names when `None`).
pub fn read_points(path: &Path, expect: Option<&[String]>) -> Result<(Vec<String>, Vec<f64>)> {
    let t = crate::report::csv::read(path)?;
    if let Some(names) = expect {
        if t.columns.len() != names.len() {
            return Err(Error::input(format!(
                "{}:{}: {} columns, expected {} ({})",
                path.display(),
                t.lines.first().copied().unwrap_or(1),
                t.columns.len(),
                names.len(),
                names.join(", ")
            )));
        }
    }
    let names = t.columns.clone();
    Ok((names, t.rows.into_iter().flatten().collect()))
}

/// Builds the problem named on the command line (looked up in the
/// registry of diagnosis problems; the CSV files of a point-set problem are
/// read here).
pub fn build_problem(a: &DiagnoseArgs) -> Result<Problem> {
    let entry = problems::find(&a.problem)?;
    let points = if entry.reads_points {
        let need = |f: &Option<PathBuf>, flag: &str| {
            f.clone().ok_or_else(|| {
                Error::input(format!("diagnose {}: {flag} FILE is required", entry.name))
            })
        };
        let (names, nominal) = read_points(&need(&a.nominal, "--nominal")?, None)?;
        let (_, anomaly) = read_points(&need(&a.anomaly, "--anomaly")?, Some(&names))?;
        let read = |f: &Option<PathBuf>| {
            f.as_ref()
                .map(|p| read_points(p, Some(&names)).map(|r| r.1))
                .transpose()
        };
        Some(problems::PointSets {
            anomaly_eval: read(&a.anomaly_eval)?,
            nominal_eval: read(&a.nominal_eval)?,
            names,
            nominal,
            anomaly,
        })
    } else {
        None
    };
    (entry.build)(&problems::Inputs {
        data_seed: a.data_seed,
        cancellations: a.cancellations,
        points,
    })
}

/// The training settings of the flags for `problem`.
pub fn settings(a: &DiagnoseArgs, problem: &Problem) -> Result<Settings> {
    let mut s = Settings::calnf(problem);
    s.labels = a.labels;
    if a.labels < 1 {
        return Err(Error::input("--labels: must be at least 1"));
    }
    s.subsample = Subsample::parse(&a.subsample).ok_or_else(|| {
        Error::input(format!(
            "--subsample {}: expected bootstrap, half or per-point",
            a.subsample
        ))
    })?;
    if let Some(n) = a.steps {
        s.steps = n;
    }
    let mut loss = Loss::calnf();
    loss.balance = a.balance;
    let cumulative = a.ablations == Ablations::Cumulative;
    match a.method {
        Method::Calnf => {}
        Method::BetaNsf => loss = Loss::beta_nsf(a.beta),
        Method::W2 => loss = Loss::w2(a.lambda),
        Method::NoCalibration => {
            loss.calibrate = false;
            if cumulative {
                loss.balance = 0.0;
            }
        }
        Method::NoNominal => {
            loss.nominal = false;
            if cumulative {
                loss.calibrate = false;
                loss.balance = 0.0;
            }
        }
        Method::NoSubsample => {
            if cumulative {
                // Row 4: the single term obj(1_K, D_a), evaluated at (1/K)1_K.
                loss = Loss {
                    subsets: false,
                    nominal: false,
                    calibrate: false,
                    anomaly_at_ones: true,
                    balance: 0.0,
                    beta: 0.0,
                    lambda: 0.0,
                    eval_at_uniform: true,
                };
            } else {
                s.subsample = Subsample::None;
            }
        }
    }
    if loss.anomaly_at_ones && a.eval_label == EvalLabel::Reference {
        loss.eval_at_uniform = true;
    }
    s.loss = loss;
    Ok(s)
}

/// The flow the flags choose.
pub fn flow_spec(a: &DiagnoseArgs) -> Result<FlowSpec> {
    let kind = match (a.flow, a.method) {
        (FlowKind::Auto, Method::W2) | (FlowKind::Cnf, _) => FlowKind::Cnf,
        _ => FlowKind::Nsf,
    };
    match kind {
        FlowKind::Cnf => Ok(FlowSpec::Cnf {
            hidden: match a.hidden {
                Some(h) => h,
                None => problems::find(&a.problem)?.cnf_hidden,
            },
            steps: a.ode_steps.max(1),
            trace: a.trace,
        }),
        _ => FlowSpec::nsf(),
    }
}

/// The configuration object a resumed sweep must match.
fn config_json(a: &DiagnoseArgs, s: &Settings, spec: &FlowSpec) -> serde_json::Value {
    let l = &s.loss;
    serde_json::json!({
        "problem": a.problem,
        "method": format!("{:?}", a.method).to_lowercase(),
        "ablations": format!("{:?}", a.ablations).to_lowercase(),
        "data_seed": a.data_seed,
        "cancellations": a.cancellations,
        "data_files": [&a.nominal, &a.anomaly, &a.anomaly_eval, &a.nominal_eval],
        "flow": spec,
        "labels": s.labels,
        "subsample": s.subsample.name(),
        "steps": s.steps,
        "lr": s.lr,
        "label_lr": s.label_lr,
        "clip": s.clip,
        "gamma": s.gamma,
        "lr_period": s.lr_period,
        "label_every": s.label_every,
        "extra_label_steps": s.extra_label_steps,
        "kl_particles": s.kl_particles,
        "eval_particles": s.eval_particles,
        "loss": {
            "subsets": l.subsets, "nominal": l.nominal, "calibrate": l.calibrate,
            "anomaly_at_ones": l.anomaly_at_ones, "balance": l.balance, "beta": l.beta,
            "lambda": l.lambda, "eval_at_uniform": l.eval_at_uniform,
        },
        "samples": a.samples,
    })
}

/// The first key where two configurations differ.
fn first_difference(a: &serde_json::Value, b: &serde_json::Value) -> Option<String> {
    match (a.as_object(), b.as_object()) {
        (Some(x), Some(y)) => {
            for (k, v) in x {
                match y.get(k) {
                    Some(w) if w == v => {}
                    Some(w) => {
                        return Some(
                            first_difference(v, w)
                                .map(|d| format!("{k}.{d}"))
                                .unwrap_or_else(|| format!("{k} ({w} there, {v} now)")),
                        );
                    }
                    None => return Some(k.clone()),
                }
            }
            y.keys().find(|k| !x.contains_key(*k)).cloned()
        }
        _ if a != b => None,
        _ => None,
    }
}

/// Runs the command.
pub fn run(a: &DiagnoseArgs) -> Result<()> {
    let problem = build_problem(a)?;
    let s = settings(a, &problem)?;
    let spec = flow_spec(a)?;
    let config = config_json(a, &s, &spec);
    if a.seeds == 0 {
        return Err(Error::input("--seeds: must be at least 1"));
    }
    crate::cli::common::check_thread_count(a.threads)?;
    // An existing sweep of the same configuration is continued.
    let mut resume = false;
    if a.out.is_dir() {
        for seed in 0..a.seeds.max(64) {
            let d = a.out.join(format!("seed-{seed}"));
            if let Ok(m) = SeedManifest::read(&d) {
                if let Some(k) = first_difference(&config, m.config()) {
                    if !a.overwrite {
                        return Err(Error::input(format!(
                            "--out {}: {} was trained with a different configuration ({k}); \
                             use another folder or --overwrite",
                            a.out.display(),
                            d.display()
                        )));
                    }
                } else {
                    resume = true;
                }
            }
        }
    }
    let out = OutDir::prepare(&a.out, a.overwrite || resume)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::Runtime(format!("thread pool: {e}")))?;
    let total = a.seeds * s.steps as u64;
    let bar = if std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "diagnose [{bar:30}] {pos}/{len} eta {eta} {msg}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        Some(b)
    } else {
        None
    };
    for seed in 0..a.seeds {
        let dir = out.path.join(format!("seed-{seed}"));
        if let Ok(m) = SeedManifest::read(&dir) {
            if m.complete() && first_difference(&config, m.config()).is_none() && !a.overwrite {
                if let Some(b) = &bar {
                    b.inc(s.steps as u64);
                }
                outln!("seed {seed}: finished already, skipped");
                continue;
            }
        }
        let seed_out = OutDir::prepare(&dir, true)?;
        let t = pool.install(|| train_seed(&problem, &s, &spec, seed, bar.as_ref()))?;
        write_seed(&seed_out, &problem, &config, &t, seed, a.samples)?;
        outln!(
            "seed {seed}: E* = {} nats per observation (E_S-1 = {}), {:.1} s",
            fmt_num(t.0.held_out),
            fmt_num(t.0.held_out_last_step),
            t.0.seconds
        );
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    write_summary(&out, a.seeds)?;
    Ok(())
}

/// Trains one seed: the flow and its training record.
fn train_seed(
    problem: &Problem,
    s: &Settings,
    spec: &FlowSpec,
    seed: u64,
    bar: Option<&indicatif::ProgressBar>,
) -> Result<(Training, AnyFlow)> {
    let d = problem.objective.dim();
    let k = s.context_dim(problem);
    let mut flow = spec.build(d, k, seed)?;
    let pen = w2_penalty(100);
    let penalty: Option<calnf::Penalty<'_, AnyFlow>> = if s.loss.lambda != 0.0 {
        Some(&pen)
    } else {
        None
    };
    let mut lines =
        crate::cli::progress_lines::Milestones::new(format!("diagnose seed {seed} steps"), s.steps);
    let mut done = 0;
    let mut observe = |r: &calnf::StepRecord| {
        done += 1;
        match bar {
            Some(b) => {
                b.inc(1);
                b.set_message(format!("seed {seed} E {:.3}", r.held_out));
            }
            None => lines.update(done),
        }
    };
    let t = calnf::train(problem, &mut flow, s, seed, penalty, &mut observe);
    Ok((t, flow))
}

/// Writes a seed's folder.
fn write_seed(
    out: &OutDir,
    problem: &Problem,
    config: &serde_json::Value,
    (t, flow): &(Training, AnyFlow),
    seed: u64,
    samples: usize,
) -> Result<()> {
    let names = problem.objective.names();
    let d = names.len();
    out.write("curve.csv", files::curve_csv(t))?;
    out.write("label.csv", files::label_csv(t))?;
    out.write("flow.json", flow.to_json())?;
    let k = t.label.len();
    let nominal = crate::diagnose::posterior::draw(flow, &vec![0.0; k], samples, seed, 0);
    let calibrated = crate::diagnose::posterior::draw(flow, &t.eval_label, samples, seed, 1);
    out.write(
        "posterior-nominal.csv",
        files::samples_csv(&names, &nominal),
    )?;
    out.write(
        "posterior-calibrated.csv",
        files::samples_csv(&names, &calibrated),
    )?;
    // AUROC of the likelihood-ratio score where items are points.
    let auroc = match (
        problem.objective.points(&problem.anomaly_eval),
        problem.objective.points(&problem.nominal_eval),
    ) {
        (Some(pa), Some(pn)) => Some(density::auroc(
            &density::scores(flow, &pa, &t.eval_label),
            &density::scores(flow, &pn, &t.eval_label),
        )),
        _ => None,
    };
    let manifest = serde_json::json!({
        "kind": files::KIND,
        "problem": problem.name,
        "seed": seed,
        "names": names,
        "context_dim": k,
        "anomaly_points": problem
            .objective
            .points(&problem.anomaly)
            .filter(|_| d == 2)
            .map(|p| p.chunks(2).map(|r| vec![r[0], r[1]]).collect::<Vec<_>>()),
        "config": config,
        "results": files::results_json(t, d, auroc),
        "failmode_version": env!("CARGO_PKG_VERSION"),
        "complete": true,
    });
    out.write(
        "manifest.json",
        serde_json::to_string_pretty(&manifest).expect("json") + "\n",
    )
}

/// Writes `summary.json` and `summary.csv` over the complete seeds in `out`.
fn write_summary(out: &OutDir, seeds: u64) -> Result<()> {
    let mut rows = Vec::new();
    for seed in 0..seeds {
        let m = SeedManifest::read(&out.path.join(format!("seed-{seed}")))?;
        rows.push((
            seed,
            m.number("held_out"),
            m.number("held_out_last_step"),
            m.number("auroc"),
            m.number("seconds"),
        ));
    }
    let e: Vec<f64> = rows.iter().map(|r| r.1).collect();
    let secs: Vec<f64> = rows.iter().map(|r| r.4).collect();
    let (m, sd) = files::mean_sd(&e);
    let (tm, tsd) = files::mean_sd(&secs);
    let mut csv = String::from("seed,held_out,held_out_last_step,auroc,seconds\n");
    for r in &rows {
        csv.push_str(&format!(
            "{},{},{},{},{}\n",
            r.0,
            fmt_num(r.1),
            fmt_num(r.2),
            fmt_num(r.3),
            fmt_num(r.4)
        ));
    }
    out.write("summary.csv", csv)?;
    let j = serde_json::json!({
        "kind": "diagnose-summary",
        "seeds": seeds,
        "held_out_mean": crate::report::csv::json_num(m),
        "held_out_sd": crate::report::csv::json_num(sd),
        "seconds_mean": tm,
        "seconds_sd": crate::report::csv::json_num(tsd),
    });
    out.write(
        "summary.json",
        serde_json::to_string_pretty(&j).expect("json") + "\n",
    )?;
    // One seed has no spread to report (its sample sd is undefined).
    let spread = if seeds >= 2 {
        format!(" ± {}", fmt_num(sd))
    } else {
        String::new()
    };
    outln!(
        "E* over {seeds} seed(s): {}{spread} nats per observation; {:.1} s per seed",
        fmt_num(m),
        tm
    );
    Ok(())
}

/// Whether `dir` is a diagnosis folder (a sweep with seed folders, or one seed).
pub fn is_diagnose_folder(dir: &Path) -> bool {
    SeedManifest::read(dir).is_ok() || SeedManifest::read(&dir.join("seed-0")).is_ok()
}

/// `failmode plot DIR` of a diagnosis folder: `curves.svg` (held-out value
/// and loss per step, one line per seed) and, where the problem's registry
/// entry asks for it and the flow is 2-D, `labels.svg` (the label grid of
/// thesis Fig. 6.2) of seed 0. Returns the files written.
pub fn plot(dir: &Path, out: Option<&Path>) -> Result<Vec<PathBuf>> {
    use crate::plot::diagnose::{Panel, curves_svg, label_grid_svg};
    let seeds: Vec<PathBuf> = if SeedManifest::read(dir).is_ok() {
        vec![dir.to_path_buf()]
    } else {
        (0..)
            .map(|s| dir.join(format!("seed-{s}")))
            .take_while(|d| SeedManifest::read(d).is_ok())
            .collect()
    };
    let target = out.unwrap_or(dir);
    std::fs::create_dir_all(target).map_err(|e| Error::io(target, e))?;
    let mut held = Vec::new();
    let mut loss = Vec::new();
    for d in &seeds {
        let t = crate::report::csv::read_results(&d.join("curve.csv"))?;
        let (si, hi, li) = (t.col("step"), t.col("held_out"), t.col("loss"));
        let (Some(si), Some(hi), Some(li)) = (si, hi, li) else {
            return Err(Error::input(format!(
                "{}: missing step, held_out or loss column",
                d.join("curve.csv").display()
            )));
        };
        let name = d
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        held.push((
            name.clone(),
            t.rows.iter().map(|r| (r[si], r[hi])).collect(),
        ));
        loss.push((name, t.rows.iter().map(|r| (r[si], r[li])).collect()));
    }
    let mut written = Vec::new();
    let svg = curves_svg("held-out value E per step", "E (nats per sample)", &held)?;
    let p = target.join("curves.svg");
    crate::report::write_atomic(&p, svg.as_bytes())?;
    written.push(p);
    let svg = curves_svg("training loss per step", "loss", &loss)?;
    let p = target.join("loss.svg");
    crate::report::write_atomic(&p, svg.as_bytes())?;
    written.push(p);
    // The label grid of a 2-D problem whose entry asks for it.
    let first = &seeds[0];
    let m = SeedManifest::read(first)?;
    let pictures = m.json["problem"]
        .as_str()
        .and_then(|name| problems::find(name).ok())
        .map(|e| e.pictures);
    let flow = files::load_flow(first)?;
    if let (Some(problems::Pictures::LabelGrid(x)), 2) = (pictures, flow.dim()) {
        let k = flow.context_dim();
        let n = 60;
        let extent = (x[0], x[1], x[2], x[3]);
        let mut grid = Vec::with_capacity(n * n * 2);
        for j in 0..n {
            for i in 0..n {
                grid.push(extent.0 + (extent.1 - extent.0) * (i as f64 + 0.5) / n as f64);
                grid.push(extent.2 + (extent.3 - extent.2) * (j as f64 + 0.5) / n as f64);
            }
        }
        let mut labels: Vec<(String, Vec<f64>)> = vec![("nominal 0".into(), vec![0.0; k])];
        for i in 0..k.min(8) {
            let mut e = vec![0.0; k];
            e[i] = 1.0;
            labels.push((format!("subset e{i}"), e));
        }
        labels.push(("calibrated c*".into(), m.vector("eval_label")));
        let panels: Vec<Panel> = labels
            .into_iter()
            .map(|(title, c)| Panel {
                title,
                density: crate::diagnose::objective::log_prob_rows(&flow, &grid, &c)
                    .into_iter()
                    .map(f64::exp)
                    .collect(),
            })
            .collect();
        let pts: Vec<[f64; 2]> = m.json["anomaly_points"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|p| Some([p.get(0)?.as_f64()?, p.get(1)?.as_f64()?]))
                    .collect()
            })
            .unwrap_or_default();
        let svg = label_grid_svg(&panels, n, extent, &pts, 4)?;
        let p = target.join("labels.svg");
        crate::report::write_atomic(&p, svg.as_bytes())?;
        written.push(p);
    }
    if let Some(problems::Pictures::StormReading) = pictures {
        let md = crate::report::storm::storm_markdown(&seeds)?;
        let p = target.join("storm.md");
        crate::report::write_atomic(&p, md.as_bytes())?;
        written.push(p);
    }
    Ok(written)
}
