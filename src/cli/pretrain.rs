//! `failmode pretrain TARGET --out DIR`: trains a vision policy's θ₀
//! ([`crate::algo::pretrain`]) and writes `DIR/<network>.theta0.f32` (the
//! format of [`crate::nn::weights`], ready to copy to `data/policies/`),
//! `DIR/manifest.json` (command, seed, schedule, loss per epoch, time,
//! machine, `complete`) and `DIR/checkpoint.bin` after every epoch.
//! `--resume DIR` continues an interrupted run to the same bytes.
//!
//! TARGET `grasp` trains the network both grasp systems share; `highway`,
//! `intersection` and `drone` train the camera-driven policies by DAgger
//! with privileged experts. Each round's examples are kept in
//! `DIR/round-R.examples`, so `--resume` does not collect them again.

use crate::algo::pretrain::checkpoint::{FILE_NAME, State};
use crate::algo::pretrain::dagger::ExpertEffort;
use crate::algo::pretrain::{self, Dataset, Hooks, Progress, Schedule, Target};
use crate::error::{Error, Result};
use crate::nn::weights;
use crate::report::OutDir;
use crate::report::compare::cpu_model;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Flags of `failmode pretrain`.
#[derive(clap::Args, Debug)]
pub struct PretrainArgs {
    /// What to train: highway, intersection, drone (DAgger) or grasp.
    pub target: String,
    /// Seed of the examples, the initial weights and the shuffles.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output folder (required unless --resume).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the interrupted run in this folder (give the same flags).
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    /// Replace the results in a non-empty --out folder.
    #[arg(long)]
    pub overwrite: bool,
    /// Collection rounds (grasp default 1, DAgger 6; the fit runs on all
    /// rounds so far).
    #[arg(long)]
    pub rounds: Option<usize>,
    /// What each round collects: scenes for grasp (default 4800), episodes
    /// for DAgger (default 60).
    #[arg(long)]
    pub examples: Option<usize>,
    /// Epochs after each round (grasp default 100; DAgger 4, and 16 more
    /// after the last round unless this is given).
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Examples per minibatch (grasp default 32, DAgger 64).
    #[arg(long)]
    pub batch: Option<usize>,
    /// Adam's learning rate (grasp default 1e-3, DAgger 3e-4).
    #[arg(long)]
    pub lr: Option<f64>,
    /// Random shooting's plans per step M (highway, intersection; default 1024).
    #[arg(long, value_name = "M")]
    pub expert_plans: Option<usize>,
    /// The drone expert's Adam steps per control step (default 50).
    #[arg(long, value_name = "N")]
    pub expert_iterations: Option<usize>,
    /// Train the quick presets' smaller network (16 × 16 images).
    #[arg(long)]
    pub quick: bool,
    /// Stop after this many epochs of this invocation (checkpointed; --resume continues).
    #[arg(long, value_name = "N")]
    pub stop_after: Option<usize>,
}

/// The target and its schedule after the flags.
fn resolve(a: &PretrainArgs) -> Result<(Box<dyn Target>, Schedule)> {
    let all = pretrain::targets();
    let names: Vec<&str> = all.iter().map(|e| e.name).collect();
    let Some(entry) = all.iter().find(|e| e.name == a.target) else {
        return Err(Error::input(format!(
            "pretrain: unknown target `{}`; the targets are {}",
            a.target,
            names.join(", ")
        )));
    };
    let effort = ExpertEffort {
        plans: a.expert_plans,
        iterations: a.expert_iterations,
    };
    let Some(build) = entry.build else {
        let t = entry.name;
        let why = if crate::registry::entries().iter().any(|e| e.name == t) {
            "its privileged expert and DAgger collection are not written yet".to_string()
        } else {
            format!("this build has no {t} system")
        };
        let ready: Vec<&str> = all
            .iter()
            .filter(|e| e.build.is_some())
            .map(|e| e.name)
            .collect();
        return Err(Error::input(format!(
            "pretrain {t}: not available ({why}); available: {}",
            ready.join(", ")
        )));
    };
    let (target, mut s) = build(a.quick, &effort)?;
    if let Some(r) = a.rounds {
        s.rounds = r;
    }
    if let Some(n) = a.examples {
        s.examples = n;
    }
    if let Some(e) = a.epochs {
        s.epochs_per_round = e;
        s.final_epochs = 0;
    }
    if let Some(b) = a.batch {
        s.batch = b;
    }
    if let Some(lr) = a.lr {
        s.lr = lr;
    }
    s.check()?;
    Ok((target, s))
}

/// The progress bar, the per-epoch lines and the files of every checkpoint.
struct Writer<'a> {
    out: &'a OutDir,
    name: String,
    manifest: serde_json::Value,
    bar: Option<indicatif::ProgressBar>,
    /// Lines for the round being collected, when there is no bar.
    collect_lines: Option<(usize, crate::cli::progress_lines::Milestones)>,
    epochs: usize,
    stop_after: Option<usize>,
    epochs_this_call: usize,
    last_epoch: usize,
    interrupted: Arc<AtomicBool>,
    resuming: bool,
}

/// The file that keeps round r's examples.
fn round_file(r: usize) -> String {
    format!("round-{r}.examples")
}

impl Writer<'_> {
    fn write_files(&self, s: &State, complete: bool) -> Result<()> {
        self.out.write(
            &format!("{}.theta0.f32", self.name),
            weights::encode(&s.theta),
        )?;
        let mut m = self.manifest.clone();
        m["epochs_done"] = s.epochs_done.into();
        m["rounds_started"] = (s.round + 1).into();
        m["losses"] = s.losses.clone().into();
        m["final_loss"] = s.last_loss().into();
        m["training_seconds"] = s.seconds.into();
        m["complete"] = complete.into();
        m["written_utc"] = utc_now().into();
        let text = serde_json::to_string_pretty(&m).expect("a manifest serialises");
        self.out.write("manifest.json", text + "\n")
    }
}

impl Hooks for Writer<'_> {
    fn collecting(&mut self, round: usize, done: usize, total: usize) {
        match &self.bar {
            Some(b) => {
                b.set_message(format!("round {round}: collecting {done}/{total}"));
                b.tick();
            }
            None => {
                if self.collect_lines.as_ref().is_none_or(|(r, _)| *r != round) {
                    let label = format!("round {round}: collecting");
                    let lines = crate::cli::progress_lines::Milestones::new(label, total);
                    self.collect_lines = Some((round, lines));
                }
                if let Some((_, l)) = &mut self.collect_lines {
                    l.update(done);
                }
            }
        }
    }
    fn step(&mut self, p: &Progress) {
        if let Some(b) = &self.bar {
            if b.length() != Some((p.epochs * p.steps) as u64) {
                b.set_length((p.epochs * p.steps) as u64);
            }
            b.set_position((p.epoch * p.steps + p.step) as u64);
            b.set_message(format!(
                "epoch {}/{} loss {:.5}",
                p.epoch + 1,
                p.epochs,
                p.loss
            ));
        }
    }
    fn checkpoint(&mut self, s: &State) -> Result<()> {
        s.save(&self.out.file(FILE_NAME))?;
        self.write_files(s, false)?;
        if s.epochs_done > self.last_epoch {
            self.last_epoch = s.epochs_done;
            self.epochs_this_call += 1;
            let line = format!(
                "epoch {}/{}: loss {:.6} ({:.0} s fitting so far)",
                s.epochs_done,
                self.epochs,
                s.last_loss(),
                s.seconds
            );
            match &self.bar {
                Some(b) => b.println(line),
                None => outln!("{line}"),
            }
        }
        Ok(())
    }
    fn stop(&mut self) -> bool {
        self.interrupted.load(Ordering::SeqCst)
            || self.stop_after.is_some_and(|n| self.epochs_this_call >= n)
    }
    fn cached_round(&mut self, round: usize) -> Option<Dataset> {
        if !self.resuming {
            return None;
        }
        let bytes = std::fs::read(self.out.file(&round_file(round))).ok()?;
        Dataset::decode(&bytes)
    }
    fn round_collected(&mut self, round: usize, data: &Dataset) -> Result<()> {
        self.out.write(&round_file(round), data.encode())
    }
}

/// The current time as `YYYY-MM-DDTHH:MM:SSZ` (UTC), for the manifest.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date of a day count since 1970-01-01 (proleptic Gregorian).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// Runs the command.
pub fn run(a: &PretrainArgs) -> Result<()> {
    crate::cli::common::check_thread_count(a.threads)?;
    let (target, schedule) = resolve(a)?;
    let config = serde_json::json!({
        "target": a.target,
        "network": target.name(),
        "quick": a.quick,
        "seed": a.seed,
        "schedule": serde_json::to_value(&schedule).expect("a schedule serialises"),
        "expert_plans": a.expert_plans,
        "expert_iterations": a.expert_iterations,
    });
    let (dir, resume) = match (&a.resume, &a.out) {
        (Some(r), Some(o)) if r != o => {
            return Err(Error::input(
                "--resume DIR continues in DIR; leave out --out or give the same folder",
            ));
        }
        (Some(r), _) => {
            let s = State::load(&r.join(FILE_NAME))?;
            s.fits(&config)?;
            (r.clone(), Some(s))
        }
        (None, Some(o)) => (o.clone(), None),
        (None, None) => return Err(Error::input("pretrain: give --out DIR (or --resume DIR)")),
    };
    let out = OutDir::prepare(&dir, a.overwrite || resume.is_some())?;
    if resume.is_none() {
        // A fresh run in a reused folder must not resume an older run's rounds.
        for r in 0..schedule.rounds.max(64) {
            let _ = std::fs::remove_file(out.file(&round_file(r)));
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::Runtime(format!("thread pool: {e}")))?;
    let epochs = schedule.total_epochs();
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(0);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "pretrain [{bar:30}] {percent}% eta {eta} {msg}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        b
    });
    let command: Vec<String> = std::env::args().collect();
    let manifest = serde_json::json!({
        "command": command.join(" "),
        "config": config,
        "dim": target.network().dim(),
        "machine": cpu_model(),
        "started_utc": utc_now(),
        "threads": pool.current_num_threads(),
        "version": env!("CARGO_PKG_VERSION"),
        "weights": format!("{}.theta0.f32", target.name()),
    });
    let done_before = resume.as_ref().map_or(0, |s| s.epochs_done);
    let mut w = Writer {
        out: &out,
        name: target.name(),
        manifest,
        bar,
        collect_lines: None,
        epochs,
        stop_after: a.stop_after,
        epochs_this_call: 0,
        last_epoch: done_before,
        interrupted: crate::cli::run::interrupt_flag(),
        resuming: resume.is_some(),
    };
    let t0 = std::time::Instant::now();
    let state = pool.install(|| {
        pretrain::train(
            target.as_ref(),
            &schedule,
            a.seed,
            config.clone(),
            resume,
            &mut w,
        )
    })?;
    if let Some(b) = &w.bar {
        b.finish_and_clear();
    }
    let complete = state.epochs_done >= epochs;
    w.write_files(&state, complete)?;
    state.save(&out.file(FILE_NAME))?;
    outln!(
        "pretrain {}: {}/{} epochs, loss {:.6}, {:.1} s this invocation; wrote {}.theta0.f32 and manifest.json to {}{}",
        target.name(),
        state.epochs_done,
        epochs,
        state.last_loss(),
        t0.elapsed().as_secs_f64(),
        target.name(),
        out.path.display(),
        if complete {
            String::new()
        } else {
            format!(
                " (incomplete: continue with --resume {})",
                out.path.display()
            )
        }
    );
    Ok(())
}
