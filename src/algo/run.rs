//! The round loop of Algorithm 5.2.1, shared by every method of chapter 5.
//!
//! A population of designs θ_1..θ_n and a population of failures φ_1..φ_m
//! start from their priors ([`super::populations`]); then for rounds
//! i = 1..N, with τ_i = 1 − e^{−α i/N} (or 1 without tempering) and the
//! kernels of the method's [`Schedule`]:
//!
//! 1. *repair*: every design chain takes K steps on the repair log-density
//!    (eq. 5.4) against the current failures;
//! 2. *predict*: every failure chain takes K steps on the failure log-density
//!    (eq. 5.3) against the updated designs (unless the schedule keeps the
//!    failures fixed, as GD_r does).
//!
//! Step s of a population draws from Philox at the global step (i−1)·K + s,
//! so a round is a pure function of the RNG seed, the round index and the
//! populations it starts from: this is what makes a [`Checkpoint`] after any
//! round enough to continue bit-exactly. After each round the observer sees
//! the round's metrics (for the round's best design by repair log-density, on
//! the fixed test set of the RNG seed, section 5.3.1) and may stop the run; the
//! loop then writes its checkpoint when the plan asks for one.
//!
//! The result is the design with the highest repair log-density in the last
//! round and the failures of one more prediction round against that design
//! alone (section 5.4.1).
//!
//! [`run_schedule_on`] runs the same loop with the failure population split
//! across ranks ([`super::split`]), to the same bits.

use super::checkpoint::{self, Bits, Checkpoint, PopulationRecord, RoundRecord, SummaryRecord};
use super::metrics::{CostSummary, summarize};
use super::options::RunOptions;
use super::outcome::{Control, RadiumResult, RoundMetrics};
use super::populations::{argmax, costs_of, draw_prior_rows, initial_populations_in, mean};
use super::reinforce::{self, Reinforce, ReinforceSteps};
use super::schedule::{COLLAPSE_RATE, Schedule};
use super::split::{Split, SplitEvaluate, costs_split, from_root};
use crate::backend::cpu::{host_phase_block, phase_target};
use crate::backend::{Engine, Phase};
use crate::config::Hyper;
use crate::dist::{self, Comm, Solo};
use crate::error::{Error, Result};
use crate::eval::Evaluate;
use crate::rng::Stream;
use crate::sample::targets::Role;
use crate::sample::{Chains, Kernel, Stats};
use crate::scenario::Scenario;
use std::time::Instant;

/// Philox stream word of the failure chains' REINFORCE perturbations (the
/// design chains use [`Stream::Perturb`]).
pub const PERTURB_EXOGENOUS: u32 = Stream::Other as u32 + 1;

/// Advances one population for one phase with `phase.kernel`: sampler kernels
/// on the engine, REINFORCE on the engine's batched cost matrix.
pub fn advance(
    engine: &dyn Engine,
    sc: &dyn Scenario,
    phase: &Phase,
    chains: &mut Chains,
) -> Result<Stats> {
    if phase.kernel != Kernel::Reinforce {
        return engine.advance(sc, phase, chains);
    }
    advance_host(engine, sc, phase, chains, 0)
}

/// Advances one population for one phase with the CPU's sampler code (or
/// REINFORCE) and every step's costs from `engine`; chain c draws from
/// Philox as chain `chain_offset + c`. The phases of a run whose failures
/// are split across ranks.
fn advance_host(
    engine: &dyn Evaluate,
    sc: &dyn Scenario,
    phase: &Phase,
    chains: &mut Chains,
    chain_offset: usize,
) -> Result<Stats> {
    if phase.kernel != Kernel::Reinforce {
        return host_phase_block(engine, sc, phase, chains, chain_offset);
    }
    let target = phase_target(engine, sc, phase);
    let stream = match phase.role {
        Role::Exogenous => PERTURB_EXOGENOUS,
        _ => Stream::Perturb as u32,
    };
    reinforce::advance(
        &target,
        chains,
        &Reinforce::L2C,
        &ReinforceSteps {
            steps: phase.steps,
            step_size: phase.step_size,
            clip: phase.clip,
            seed: phase.seed,
            step_offset: phase.step_offset,
            stream,
            chain_offset,
        },
    )
}

/// The repair phase: the designs (replicated) against the whole failure
/// population, through the fixed-order all-reduce when it is split.
fn repair(
    split: Split,
    engine: &dyn Engine,
    sc: &dyn Scenario,
    phase: &Phase,
    designs: &mut Chains,
) -> Result<Stats> {
    if split.solo() {
        return advance(engine, sc, phase, designs);
    }
    let ev = SplitEvaluate {
        inner: engine,
        split,
    };
    advance_host(&ev, sc, phase, designs, 0)
}

/// A prediction phase: each rank's failures against the replicated
/// designs, drawing by global chain index; the counts of all ranks.
fn predict(
    split: Split,
    engine: &dyn Engine,
    sc: &dyn Scenario,
    phase: &Phase,
    failures: &mut Chains,
) -> Result<Stats> {
    if split.solo() {
        return advance(engine, sc, phase, failures);
    }
    let local = advance_host(engine, sc, phase, failures, split.range().start)?;
    Ok(split.sum_stats(local))
}

/// Costs of one design against this rank's failures, for every failure in
/// global order.
fn failure_costs_of(
    split: Split,
    engine: &dyn Engine,
    sc: &dyn Scenario,
    design: &[f64],
    local: &[f64],
) -> Result<Vec<f64>> {
    if split.solo() {
        return costs_of(engine, sc, design, local);
    }
    let mine = if local.is_empty() {
        Vec::new()
    } else {
        costs_of(engine, sc, design, local)?
    };
    Ok(split.all_values(&mine))
}

/// Rank 0's answer to "go on?", on every rank.
fn agree(comm: &dyn Comm, ctl: Control) -> Control {
    if comm.size() == 1 {
        return ctl;
    }
    let mine = [u8::from(ctl == Control::Stop)];
    if comm.broadcast_bytes(&mine).first() == Some(&1) {
        Control::Stop
    } else {
        Control::Continue
    }
}

/// The phase of one population in a round, with the run's hyper-parameters.
fn make_phase<'a>(
    hyper: &Hyper,
    seed: u64,
    role: Role,
    kernel: Kernel,
    tau: f64,
    counterpart: &'a [f64],
    offset: usize,
) -> Phase<'a> {
    Phase {
        role,
        kernel,
        steps: hyper.steps,
        step_size: if role == Role::Exogenous {
            hyper.step_exogenous
        } else {
            hyper.step_design
        },
        clip: hyper.clip,
        tau,
        potential: if role == Role::Exogenous {
            hyper.potential_exogenous()
        } else {
            hyper.potential_design()
        },
        threshold: hyper.threshold,
        counterpart,
        seed,
        step_offset: offset,
    }
}

/// The metrics of the chosen design θ* after the last round: the costs of
/// the final failures against it, its test-set summary (a warning if some
/// test costs were non-finite), and, when `opts.confirm > 0`, its summary on
/// that many further prior samples, with the seconds that confirmation took.
/// `failures` is this rank's shard of a
/// failure population split by `split` (all of it for one process,
/// `Split::new(&Solo, m)`): the test set and the confirmation sample are
/// sharded too, and every cost comes back in global order before it is
/// summarised.
#[allow(clippy::too_many_arguments)]
pub fn final_metrics(
    split: Split,
    engine: &dyn Engine,
    sc: &dyn Scenario,
    hyper: &Hyper,
    opts: &RunOptions,
    theta_star: &[f64],
    failures: &[f64],
    tests: &[f64],
    warnings: &mut Vec<String>,
) -> Result<(Vec<f64>, CostSummary, Option<CostSummary>, f64)> {
    let comm = split.comm;
    let failure_costs = failure_costs_of(split, engine, sc, theta_star, failures)?;
    let final_test = summarize(
        &costs_split(comm, engine, sc, theta_star, tests)?,
        hyper.threshold,
    );
    if final_test.nonfinite > 0 {
        warnings.push(format!(
            "{} of {} test samples gave a non-finite cost (counted as failures)",
            final_test.nonfinite, final_test.count
        ));
    }
    let t_confirm = Instant::now();
    let confirm = if opts.confirm > 0 {
        let prior = &sc.spec().exogenous_prior;
        let rows = dist::shard(opts.confirm, comm.rank(), comm.size());
        let more = draw_prior_rows(prior, rows, opts.seed, Stream::Prior)?;
        let local = if more.is_empty() && !split.solo() {
            Vec::new()
        } else {
            costs_of(engine, sc, theta_star, &more)?
        };
        Some(summarize(&split.all_values(&local), hyper.threshold))
    } else {
        None
    };
    Ok((
        failure_costs,
        final_test,
        confirm,
        t_confirm.elapsed().as_secs_f64(),
    ))
}

/// Where a run stands between rounds: what a checkpoint records.
struct State {
    designs: Chains,
    failures: Chains,
    initial_best: usize,
    initial_test: CostSummary,
    /// Seconds the initial test set took (checkpointed, so a resumed run
    /// still reports them).
    initial_test_seconds: f64,
    rounds: Vec<RoundMetrics>,
    warnings: Vec<String>,
}

impl State {
    /// The initial populations of the thesis, before any round.
    fn start(
        split: Split,
        sc: &dyn Scenario,
        engine: &dyn Engine,
        hyper: &Hyper,
        opts: &RunOptions,
    ) -> Result<(State, Vec<f64>)> {
        let spec = sc.spec();
        let (designs, failures, tests) = initial_populations_in(sc, hyper, opts, split.range())?;
        // Before any round: the best initial design by prior density.
        let initial_best = argmax(
            &(0..designs.n)
                .map(|j| spec.design_prior.log_density(designs.state(j)))
                .collect::<Vec<_>>(),
        );
        let t0 = Instant::now();
        let initial_test = summarize(
            &costs_split(split.comm, engine, sc, designs.state(initial_best), &tests)?,
            hyper.threshold,
        );
        let state = State {
            designs,
            failures,
            initial_best,
            initial_test,
            initial_test_seconds: t0.elapsed().as_secs_f64(),
            rounds: Vec::with_capacity(hyper.rounds),
            warnings: Vec::new(),
        };
        Ok((state, tests))
    }

    /// The state recorded in `c`, checked against this run's configuration.
    /// Its failures are this rank's shard of the recorded population, so a
    /// run checkpointed under any number of ranks resumes under any other.
    fn resume(
        split: Split,
        c: &Checkpoint,
        sc: &dyn Scenario,
        hyper: &Hyper,
        seed: u64,
    ) -> Result<State> {
        c.fits(hyper, seed)?;
        let spec = sc.spec();
        let designs = c.designs.chains("design")?;
        let failures = c.failures.chains("failure")?;
        if designs.n != hyper.designs
            || designs.dim != spec.design_dim()
            || failures.n != hyper.failures
            || failures.dim != spec.exogenous_dim()
        {
            return Err(Error::input(format!(
                "checkpoint: its populations do not fit {} ({} designs of dimension {}, {} failures of dimension {})",
                spec.name,
                hyper.designs,
                spec.design_dim(),
                hyper.failures,
                spec.exogenous_dim()
            )));
        }
        Ok(State {
            designs,
            failures: split.take(&failures),
            initial_best: c.initial_best,
            initial_test: c.initial_test.summary(),
            initial_test_seconds: c.initial_test_seconds.0,
            rounds: c.round_metrics()?,
            warnings: c.warnings.clone(),
        })
    }

    /// The checkpoint of this state, whose failures are `failures` (the
    /// whole population, gathered on rank 0).
    fn checkpoint(
        &self,
        failures: &Chains,
        hyper: &Hyper,
        seed: u64,
        config: &serde_json::Value,
        seconds: f64,
    ) -> Checkpoint {
        Checkpoint {
            format: checkpoint::FORMAT,
            config: config.clone(),
            seed,
            hyper: hyper.clone(),
            rounds_done: self.rounds.len(),
            step_offset: self.rounds.len() * hyper.steps,
            designs: PopulationRecord::of(&self.designs),
            failures: PopulationRecord::of(failures),
            initial_best: self.initial_best,
            initial_test: SummaryRecord::of(&self.initial_test),
            initial_test_seconds: Bits(self.initial_test_seconds),
            rounds: self.rounds.iter().map(RoundRecord::of).collect(),
            warnings: self.warnings.clone(),
            seconds: Bits(seconds),
        }
    }
}

/// Runs the rounds of `schedule` (from the initial populations, or from
/// `opts.resume`), then the final prediction round and metrics. `observe`
/// is called after each round and may stop the run. The caller has applied
/// any replaced design prior to `sc`.
pub fn run_schedule(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    hyper: &Hyper,
    opts: &RunOptions,
    schedule: &Schedule,
    observe: &mut dyn FnMut(&RoundMetrics) -> Control,
) -> Result<RadiumResult> {
    run_schedule_on(&Solo, sc, engine, hyper, opts, schedule, observe)
}

/// [`run_schedule`] with the failure population split across the ranks of
/// `comm` ([`super::split`]); every rank calls it with the same arguments.
/// Every rank returns the same result, whole, bit for bit the result of the
/// single process; `observe` is called on every rank and rank 0's answer
/// counts; only rank 0 writes the checkpoint. Across several ranks the
/// engine must be the CPU's.
pub fn run_schedule_on(
    comm: &dyn Comm,
    sc: &dyn Scenario,
    engine: &dyn Engine,
    hyper: &Hyper,
    opts: &RunOptions,
    schedule: &Schedule,
    observe: &mut dyn FnMut(&RoundMetrics) -> Control,
) -> Result<RadiumResult> {
    let start = Instant::now();
    let seed = opts.seed;
    let split = Split::new(comm, hyper.failures);
    if !split.solo() && engine.info().kind != "cpu" {
        return Err(Error::input(GPU_ACROSS_RANKS));
    }
    let (mut st, tests, earlier) = match &opts.resume {
        Some(c) => (
            State::resume(split, c, sc, hyper, seed)?,
            super::populations::test_set(sc, hyper.test_size, seed)?,
            c.seconds.0,
        ),
        None => {
            let (st, tests) = State::start(split, sc, engine, hyper, opts)?;
            (st, tests, 0.0)
        }
    };
    let elapsed = |t: &Instant| earlier + t.elapsed().as_secs_f64();
    let mut complete = true;
    for i in st.rounds.len() + 1..=hyper.rounds {
        let t0 = Instant::now();
        let tau = hyper.tau(i);
        let (design_kernel, exogenous_kernel) = schedule.kernels(i, hyper.rounds);
        let offset = (i - 1) * hyper.steps;
        let design_stats = repair(
            split,
            engine,
            sc,
            &make_phase(
                hyper,
                seed,
                Role::Design,
                design_kernel,
                tau,
                &st.failures.x,
                offset,
            ),
            &mut st.designs,
        )?;
        let best = argmax(&st.designs.logp);
        let mean_logp_design = mean(&st.designs.logp);
        let exogenous_stats = match exogenous_kernel {
            Some(k) => predict(
                split,
                engine,
                sc,
                &make_phase(hyper, seed, Role::Exogenous, k, tau, &st.designs.x, offset),
                &mut st.failures,
            )?,
            None => Stats::default(),
        };
        let exogenous_kernel = schedule.reported_exogenous(exogenous_kernel, design_kernel);
        if schedule.warn_collapse {
            for (who, k, s) in [
                ("design", design_kernel, design_stats),
                ("failure", exogenous_kernel, exogenous_stats),
            ] {
                if k != Kernel::Quench && s.proposals > 0 && s.rate() < COLLAPSE_RATE {
                    st.warnings.push(format!(
                        "round {i}: the acceptance rate of the {who} chains collapsed to {:.4}; \
                         gradients may be poor or the step size too large (the thesis, section 5.5, \
                         suggests the gradient-free sampler: --algo r0)",
                        s.rate()
                    ));
                }
            }
        }
        let t_test = Instant::now();
        let test = summarize(
            &costs_split(comm, engine, sc, st.designs.state(best), &tests)?,
            hyper.threshold,
        );
        let predicted = summarize(
            &failure_costs_of(split, engine, sc, st.designs.state(best), &st.failures.x)?,
            hyper.threshold,
        );
        let m = RoundMetrics {
            round: i,
            tau,
            design_kernel,
            exogenous_kernel,
            design_stats,
            exogenous_stats,
            mean_logp_design,
            mean_logp_exogenous: if schedule.exogenous.is_some() {
                mean(&split.all_values(&st.failures.logp))
            } else {
                f64::NAN
            },
            best_design: best,
            test,
            predicted,
            seconds: t0.elapsed().as_secs_f64(),
            test_seconds: t_test.elapsed().as_secs_f64(),
        };
        let ctl = agree(comm, observe(&m));
        st.rounds.push(m);
        let stop = ctl == Control::Stop && i < hyper.rounds;
        if let Some(plan) = &opts.checkpoint
            && plan.every > 0
            && (i % plan.every == 0 || stop || i == hyper.rounds)
        {
            let whole = split.at_root(&st.failures);
            let seconds = elapsed(&start);
            from_root(comm, || {
                let failures = whole.as_ref().expect("rank 0 holds the gathered failures");
                st.checkpoint(failures, hyper, seed, &plan.config, seconds)
                    .save(&plan.path)
            })?;
        }
        if i == 1 {
            // The test hook of `dist::inject_fault` (inert unless set): a
            // rank of a multi-rank run fails right after the first round's
            // checkpoint, agreed as a step so no rank is left waiting.
            crate::dist::step(comm, || crate::dist::inject_fault(comm, "run"))?;
        }
        if stop {
            complete = false;
            break;
        }
    }

    // The chosen design: highest repair log-density in the last round.
    let chosen = st
        .rounds
        .last()
        .map(|r| r.best_design)
        .unwrap_or(st.initial_best);
    let theta_star = st.designs.state(chosen).to_vec();
    let last = st.rounds.len();
    if let Some(k) = schedule.final_kernel() {
        predict(
            split,
            engine,
            sc,
            &make_phase(
                hyper,
                seed,
                Role::Exogenous,
                k,
                hyper.tau(last.max(1)),
                &theta_star,
                last * hyper.steps,
            ),
            &mut st.failures,
        )?;
    }
    let t_final = Instant::now();
    let (failure_costs, final_test, confirm, confirm_seconds) = final_metrics(
        split,
        engine,
        sc,
        hyper,
        opts,
        &theta_star,
        &st.failures.x,
        &tests,
        &mut st.warnings,
    )?;
    Ok(RadiumResult {
        designs: st.designs,
        failures: split.all(&st.failures),
        chosen,
        failure_costs,
        rounds: st.rounds,
        initial_test: st.initial_test,
        final_test,
        confirm,
        warnings: st.warnings,
        complete,
        seconds: elapsed(&start),
        test_seconds: st.initial_test_seconds + t_final.elapsed().as_secs_f64() - confirm_seconds,
        confirm_seconds,
    })
}

/// Why a run split across ranks refuses the GPU engine.
pub const GPU_ACROSS_RANKS: &str = "`run` across several MPI ranks computes on the CPU \
     (--backend cpu): the GPU engine fuses a whole phase into one dispatch, which the repair \
     phase's all-reduce at every step would break, and its f32 results would then differ from \
     the one-rank run's; run one rank per GPU with `compare`, or one process per GPU";
