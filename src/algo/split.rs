//! One run of Algorithm 5.2.1 across several ranks: the failure population
//! φ_1..φ_m split by global chain index ([`shard`]), the design population
//! θ_1..θ_n replicated on every rank, and the same bits as the single
//! process whatever the number of ranks.
//!
//! * *Repair* (eq. 5.4) needs, for every design, the mean potential over all
//!   failures and its gradient. [`SplitEvaluate`] is the fixed-order
//!   all-reduce: every rank evaluates its designs × local-failures block of
//!   the cost matrix, the blocks are all-gathered in rank order (which is
//!   global failure order), and every rank folds the whole matrix in the
//!   order the single-process potential does. Every rank therefore takes the
//!   same repair steps on the same designs.
//! * *Predict* (eq. 5.3) is local: each failure's potential is a mean over
//!   the replicated designs, and its Philox draws are addressed by its global
//!   chain index.
//! * Metrics (the test set, the predicted failures, the confirmation sample)
//!   are sharded by index and all-gathered before they are summarised, so
//!   every sum and sort sees the values in global order.
//!
//! Per repair-step evaluation a rank holding m_r failures receives the
//! other ranks' n·(m − m_r)·(1 + d) numbers of 8 bytes (d = dim θ with
//! gradients, 0 without): `benchmarks/mpi.md` gives the volume of a whole
//! round and when the exchange stops paying. [`Counted`] counts the bytes
//! through any [`Comm`], which is how that formula is checked.

use crate::dist::{self, Comm, shard};
use crate::error::{Error, Result};
use crate::eval::Evaluate;
use crate::sample::{Chains, Stats};
use crate::scenario::{Evals, Scenario, Wrt};
use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};

/// The failure population of a run, split across the ranks of `comm`.
#[derive(Clone, Copy)]
pub struct Split<'a> {
    /// The ranks.
    pub comm: &'a dyn Comm,
    /// Failures m in all.
    pub total: usize,
}

impl<'a> Split<'a> {
    /// `total` failures over the ranks of `comm`.
    pub fn new(comm: &'a dyn Comm, total: usize) -> Split<'a> {
        Split { comm, total }
    }

    /// Whether there is only one rank (nothing is split).
    pub fn solo(&self) -> bool {
        self.comm.size() == 1
    }

    /// The global indices of this rank's failures.
    pub fn range(&self) -> Range<usize> {
        shard(self.total, self.comm.rank(), self.comm.size())
    }

    /// This rank's rows of a full population.
    pub fn take(&self, full: &Chains) -> Chains {
        let r = self.range();
        let d = full.dim;
        Chains {
            n: r.len(),
            dim: d,
            x: full.x[r.start * d..r.end * d].to_vec(),
            logp: full.logp[r.clone()].to_vec(),
            grad: full.grad[r.start * d..r.end * d].to_vec(),
        }
    }

    /// The whole population on every rank, rows in global order.
    pub fn all(&self, local: &Chains) -> Chains {
        if self.solo() {
            return local.clone();
        }
        let x = dist::all_gather_f64(self.comm, &local.x);
        let logp = dist::all_gather_f64(self.comm, &local.logp);
        let grad = dist::all_gather_f64(self.comm, &local.grad);
        Chains {
            n: logp.len(),
            dim: local.dim,
            x,
            logp,
            grad,
        }
    }

    /// The whole population on rank 0 (`None` elsewhere).
    pub fn at_root(&self, local: &Chains) -> Option<Chains> {
        if self.solo() {
            return Some(local.clone());
        }
        let x = dist::gather_f64(self.comm, &local.x);
        let logp = dist::gather_f64(self.comm, &local.logp);
        let grad = dist::gather_f64(self.comm, &local.grad);
        match (x, logp, grad) {
            (Some(x), Some(logp), Some(grad)) => Some(Chains {
                n: logp.len(),
                dim: local.dim,
                x,
                logp,
                grad,
            }),
            _ => None,
        }
    }

    /// Per-failure values of every rank, in global order, on every rank.
    pub fn all_values(&self, local: &[f64]) -> Vec<f64> {
        if self.solo() {
            return local.to_vec();
        }
        dist::all_gather_f64(self.comm, local)
    }

    /// The counts of every rank's chains added up (exact: integers).
    pub fn sum_stats(&self, s: Stats) -> Stats {
        if self.solo() {
            return s;
        }
        let mine: Vec<u8> = [s.proposals, s.accepted, s.nonfinite]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let mut out = Stats::default();
        for p in self.comm.all_gather_bytes(&mine) {
            let word = |k: usize| u64::from_le_bytes(p[8 * k..8 * k + 8].try_into().expect("8"));
            out.add(Stats {
                proposals: word(0),
                accepted: word(1),
                nonfinite: word(2),
            });
        }
        out
    }
}

/// Gradient dimension of a cost matrix asked for with `wrt`.
fn grad_dim(sc: &dyn Scenario, wrt: Wrt) -> usize {
    match wrt {
        Wrt::None => 0,
        Wrt::Design => sc.spec().design_dim(),
        Wrt::Exogenous => sc.spec().exogenous_dim(),
    }
}

/// The cost matrix of the replicated designs against the whole failure
/// population, when each rank holds only its own failures: the repair
/// phase's fixed-order all-reduce (see the module documentation).
///
/// `cost_matrix(sc, thetas, local_phis, wrt)` evaluates this rank's block
/// on `inner`, all-gathers every rank's block and returns the full n × m
/// matrix with the columns in global failure order. Every rank must call it
/// with the same designs, as the repair phase does.
pub struct SplitEvaluate<'a> {
    /// Where this rank's block is computed.
    pub inner: &'a dyn Evaluate,
    /// How the failures are split.
    pub split: Split<'a>,
}

impl Evaluate for SplitEvaluate<'_> {
    fn cost_matrix(
        &self,
        sc: &dyn Scenario,
        thetas: &[f64],
        phis: &[f64],
        wrt: Wrt,
    ) -> Result<Evals> {
        let dt = sc.spec().design_dim();
        let n = thetas.len().checked_div(dt).unwrap_or(1);
        let dim = grad_dim(sc, wrt);
        let comm = self.split.comm;
        let mine = if phis.is_empty() {
            Vec::new()
        } else {
            let ev = self.inner.cost_matrix(sc, thetas, phis, wrt)?;
            let mut v = ev.cost;
            v.extend_from_slice(&ev.grad);
            v
        };
        let parts = comm.all_gather_bytes(&dist_bytes(&mine));
        let m = self.split.total;
        let mut full = Evals::new(n, m, dim);
        for (r, part) in parts.iter().enumerate() {
            let cols = shard(m, r, comm.size());
            let w = cols.len();
            let vals = from_bytes(part);
            if vals.len() != n * w * (1 + dim) {
                return Err(Error::runtime(format!(
                    "rank {r} sent {} values for a {n} × {w} block of the cost matrix",
                    vals.len()
                )));
            }
            let (cost, grad) = vals.split_at(n * w);
            for j in 0..n {
                let at = j * m + cols.start;
                full.cost[at..at + w].copy_from_slice(&cost[j * w..(j + 1) * w]);
                full.grad[at * dim..(at + w) * dim]
                    .copy_from_slice(&grad[j * w * dim..(j + 1) * w * dim]);
            }
        }
        Ok(full)
    }
}

fn dist_bytes(xs: &[f64]) -> Vec<u8> {
    xs.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn from_bytes(b: &[u8]) -> Vec<f64> {
    b.chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect()
}

/// Costs of one design against a population every rank holds whole (the
/// test set, the confirmation sample): each rank evaluates its shard of the
/// rows, and the costs come back in row order on every rank.
pub fn costs_split(
    comm: &dyn Comm,
    engine: &dyn Evaluate,
    sc: &dyn Scenario,
    design: &[f64],
    phis: &[f64],
) -> Result<Vec<f64>> {
    if comm.size() == 1 {
        return Ok(engine.cost_matrix(sc, design, phis, Wrt::None)?.cost);
    }
    let dp = sc.spec().exogenous_dim().max(1);
    let rows = shard(phis.len() / dp, comm.rank(), comm.size());
    let mine = if rows.is_empty() {
        Vec::new()
    } else {
        engine
            .cost_matrix(sc, design, &phis[rows.start * dp..rows.end * dp], Wrt::None)?
            .cost
    };
    Ok(dist::all_gather_f64(comm, &mine))
}

/// Runs `f` on rank 0 and hands its result (or its error, with the same
/// exit code) to every rank: for what only rank 0 may do, such as preparing
/// the output folder or reading a checkpoint, so that an error there ends
/// every rank instead of leaving the others waiting in a collective.
pub fn from_root<T, F>(comm: &dyn Comm, f: F) -> Result<T>
where
    T: serde::Serialize + serde::de::DeserializeOwned,
    F: FnOnce() -> Result<T>,
{
    #[derive(serde::Serialize, serde::Deserialize)]
    enum Sent<T> {
        Ok(T),
        Input(String),
        Runtime(String),
    }
    if comm.size() == 1 {
        return f();
    }
    let bytes = if dist::is_root(comm) {
        let sent = match f() {
            Ok(v) => Sent::Ok(v),
            Err(e) if e.exit_code() == 2 => Sent::Input(e.to_string()),
            Err(e) => Sent::Runtime(e.to_string()),
        };
        serde_json::to_vec(&sent).expect("a rank-0 result serialises")
    } else {
        Vec::new()
    };
    let got = comm.broadcast_bytes(&bytes);
    match serde_json::from_slice::<Sent<T>>(&got)
        .map_err(|e| Error::runtime(format!("rank 0 sent an unreadable message: {e}")))?
    {
        Sent::Ok(v) => Ok(v),
        Sent::Input(m) => Err(Error::input(m)),
        Sent::Runtime(m) => Err(Error::runtime(m)),
    }
}

/// A [`Comm`] that counts the bytes every collective moves through it, for
/// measuring the communication of a sharded command.
///
/// `sent` counts the bytes this rank hands to collectives (its own part,
/// or for a broadcast the root's bytes on rank 0); `received` the bytes it
/// gets back from other ranks (its own part excluded).
pub struct Counted<'a> {
    inner: &'a dyn Comm,
    sent: AtomicU64,
    received: AtomicU64,
    calls: AtomicU64,
}

impl<'a> Counted<'a> {
    /// Counts the traffic of `inner`.
    pub fn new(inner: &'a dyn Comm) -> Counted<'a> {
        Counted {
            inner,
            sent: AtomicU64::new(0),
            received: AtomicU64::new(0),
            calls: AtomicU64::new(0),
        }
    }
    /// (bytes sent, bytes received, collectives called) so far.
    pub fn totals(&self) -> (u64, u64, u64) {
        (
            self.sent.load(Ordering::SeqCst),
            self.received.load(Ordering::SeqCst),
            self.calls.load(Ordering::SeqCst),
        )
    }
    fn count(&self, sent: usize, received: usize) {
        self.sent.fetch_add(sent as u64, Ordering::SeqCst);
        self.received.fetch_add(received as u64, Ordering::SeqCst);
        self.calls.fetch_add(1, Ordering::SeqCst);
    }
    fn others(&self, parts: &[Vec<u8>]) -> usize {
        parts
            .iter()
            .enumerate()
            .filter(|(r, _)| *r != self.inner.rank())
            .map(|(_, p)| p.len())
            .sum()
    }
}

impl Comm for Counted<'_> {
    fn rank(&self) -> usize {
        self.inner.rank()
    }
    fn size(&self) -> usize {
        self.inner.size()
    }
    fn local_rank(&self) -> usize {
        self.inner.local_rank()
    }
    fn barrier(&self) {
        self.count(0, 0);
        self.inner.barrier()
    }
    fn gather_bytes(&self, mine: &[u8]) -> Option<Vec<Vec<u8>>> {
        let out = self.inner.gather_bytes(mine);
        let got = out.as_deref().map(|p| self.others(p)).unwrap_or(0);
        self.count(mine.len(), got);
        out
    }
    fn all_gather_bytes(&self, mine: &[u8]) -> Vec<Vec<u8>> {
        let out = self.inner.all_gather_bytes(mine);
        self.count(mine.len(), self.others(&out));
        out
    }
    fn broadcast_bytes(&self, root: &[u8]) -> Vec<u8> {
        let out = self.inner.broadcast_bytes(root);
        if dist::is_root(self) {
            self.count(out.len(), 0);
        } else {
            self.count(0, out.len());
        }
        out
    }
    fn abort(&self, message: &str, code: i32) -> ! {
        self.inner.abort(message, code)
    }
}
