//! Stress tests: the cost distribution of one design over exogenous
//! parameters drawn i.i.d. from the prior (the 10⁶-sample test sets of the
//! thesis's section 5.4.1), and Fig. 5.11's data, every chosen design of a
//! sweep on such a test set beside the failures its method predicted.
//!
//! Sample i is drawn from Philox stream `Prior`, chain = i, so it is the same
//! whatever the chunking, the thread count or the number of ranks, and the
//! same for every method of a seed. Samples are evaluated in chunks, so only
//! the costs (8 bytes each) are held for the whole test. Across ranks
//! ([`stress_costs_on`]) each rank evaluates its contiguous block of the
//! indices and rank 0 gathers the costs in index order, so every statistic
//! computed from them there (counts, the exact percentiles of the sorted
//! costs, the worst samples, the Wilson interval) is the single-process
//! one, bit for bit.

use super::Job;
use crate::backend::Engine;
use crate::config::Algo;
use crate::dist::{self, Comm};
use crate::error::Result;
use crate::rng::{Philox, Stream};
use crate::scenario::{Scenario, Wrt};
use crate::stats::empirical::quantile_sorted;
use rayon::prelude::*;

/// Sample `i` of the exogenous prior for `seed`.
pub fn prior_sample(sc: &dyn Scenario, seed: u64, i: usize, out: &mut [f64]) {
    let mut rng = Philox::at(seed, i, 0, Stream::Prior).sequence();
    sc.spec().exogenous_prior.sample(&mut rng, out);
}

/// Costs of one design over samples `0..n` of the prior, in chunks of
/// `chunk`, on `engine` (the GPU's stress kernels where it has them); calls
/// `progress(done)` after each chunk.
pub fn stress_costs(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    theta: &[f64],
    seed: u64,
    n: usize,
    chunk: usize,
    progress: impl FnMut(usize),
) -> Result<Vec<f64>> {
    stress_costs_range(sc, engine, theta, seed, 0..n, chunk, progress)
}

/// [`stress_costs`] across the ranks of `comm`: each rank evaluates its
/// [`dist::shard`] of the sample indices `0..n`, one chunk per
/// [`dist::step`], so a rank that fails stops every rank within a chunk
/// (`progress` counts the samples this rank has done). Rank 0 receives all
/// `n` costs in index order, bit for bit the single-process vector; the
/// other ranks receive `None`. A collective.
#[allow(clippy::too_many_arguments)]
pub fn stress_costs_on(
    comm: &dyn Comm,
    sc: &dyn Scenario,
    engine: &dyn Engine,
    theta: &[f64],
    seed: u64,
    n: usize,
    chunk: usize,
    mut progress: impl FnMut(usize),
) -> Result<Option<Vec<f64>>> {
    let chunk = chunk.max(1);
    let mine = dist::shard(n, comm.rank(), comm.size());
    // Rank 0's block is the longest: every rank takes as many steps.
    let steps = dist::shard(n, 0, comm.size()).len().div_ceil(chunk);
    let mut costs = Vec::with_capacity(mine.len());
    for k in 0..steps {
        let lo = (mine.start + k * chunk).min(mine.end);
        let hi = (lo + chunk).min(mine.end);
        let part = dist::step(comm, || {
            if k == steps / 2 {
                dist::inject_fault(comm, "stress")?;
            }
            stress_costs_range(sc, engine, theta, seed, lo..hi, chunk, |_| {})
        })?;
        costs.extend_from_slice(&part);
        progress(costs.len());
    }
    Ok(dist::gather_f64_pieces(comm, &costs, dist::PIECE))
}

/// Costs of one design over the prior samples with indices in `range`, in
/// chunks of `chunk`; `progress(done)` counts from the start of the range.
fn stress_costs_range(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    theta: &[f64],
    seed: u64,
    range: std::ops::Range<usize>,
    chunk: usize,
    mut progress: impl FnMut(usize),
) -> Result<Vec<f64>> {
    let dp = sc.spec().exogenous_dim();
    let n = range.len();
    let mut costs = Vec::with_capacity(n);
    let mut phis = vec![0.0; chunk.min(n.max(1)) * dp.max(1)];
    let mut start = 0;
    while start < n {
        let m = chunk.min(n - start);
        let buf = &mut phis[..m * dp];
        let first = range.start + start;
        if dp > 0 {
            buf.par_chunks_mut(dp)
                .enumerate()
                .for_each(|(k, out)| prior_sample(sc, seed, first + k, out));
        }
        let ev = engine.cost_matrix(sc, theta, buf, Wrt::None)?;
        if dp == 0 {
            costs.extend(std::iter::repeat_n(ev.cost[0], m));
        } else {
            costs.extend_from_slice(&ev.cost);
        }
        start += m;
        progress(start);
    }
    Ok(costs)
}

/// Indices of the `k` largest costs, largest first (non-finite first of all;
/// ties by the lower index).
pub fn worst_indices(costs: &[f64], k: usize) -> Vec<usize> {
    let key = |c: f64| if c.is_nan() { f64::INFINITY } else { c };
    let mut idx: Vec<usize> = (0..costs.len()).collect();
    let k = k.min(costs.len());
    if k == 0 {
        return Vec::new();
    }
    let cmp = |a: &usize, b: &usize| key(costs[*b]).total_cmp(&key(costs[*a])).then(a.cmp(b));
    idx.select_nth_unstable_by(k - 1, cmp);
    idx.truncate(k);
    idx.sort_by(cmp);
    idx
}

/// Quantiles p1, p25, p50, p75, p99 and the finite maximum of `costs`: a box
/// of Fig. 5.11. Non-finite costs (e.g. non-converged power flows) count as
/// larger than every finite one, so they move the upper quantiles but never
/// the maximum. NaN everywhere for an empty slice.
pub fn box_quantiles(costs: &[f64]) -> [f64; 6] {
    let mut x: Vec<f64> = costs
        .iter()
        .map(|&c| if c.is_nan() { f64::INFINITY } else { c })
        .collect();
    if x.is_empty() {
        return [f64::NAN; 6];
    }
    x.sort_by(f64::total_cmp);
    let q = |p: f64| quantile_sorted(&x, p);
    let max = x
        .iter()
        .rev()
        .copied()
        .find(|c| c.is_finite())
        .unwrap_or(f64::NAN);
    [q(0.01), q(0.25), q(0.5), q(0.75), q(0.99), max]
}

/// One run's chosen design on the test set.
#[derive(Clone, Debug)]
pub struct RunStress {
    /// The run's method.
    pub algo: Algo,
    /// The run's seed (and the test set's).
    pub seed: u64,
    /// Failure rate on the test set (non-finite costs count as failures).
    pub failure_rate: f64,
    /// Number of non-finite test costs.
    pub nonfinite: usize,
    /// [`box_quantiles`] of its test costs.
    pub quantiles: [f64; 6],
    /// Costs of the failures the run predicted against its chosen design.
    pub predicted: Vec<f64>,
    /// [`predicted_range`] of `predicted`: smallest, mean and largest.
    pub predicted_range: [f64; 3],
    /// Share of the test samples that cost more than the largest predicted
    /// failure ([`share_above`]): how much of the tail the method missed.
    pub beyond_predicted: f64,
}

/// The smallest, mean and largest of the finite predicted failure costs
/// (the three markers of each method in the thesis's Fig. 5.11); NaN
/// everywhere when none is finite.
pub fn predicted_range(predicted: &[f64]) -> [f64; 3] {
    let f: Vec<f64> = predicted
        .iter()
        .copied()
        .filter(|c| c.is_finite())
        .collect();
    if f.is_empty() {
        return [f64::NAN; 3];
    }
    let lo = f.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = f.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    [lo, f.iter().sum::<f64>() / f.len() as f64, hi]
}

/// Share of `costs` strictly above `level`; a non-finite cost (a power flow
/// that did not converge) counts as above every finite level. NaN for an
/// empty slice or a NaN level.
pub fn share_above(costs: &[f64], level: f64) -> f64 {
    if costs.is_empty() || level.is_nan() {
        return f64::NAN;
    }
    let n = costs.iter().filter(|&&c| c.is_nan() || c > level).count();
    n as f64 / costs.len() as f64
}

/// One method's runs pooled: a column of Fig. 5.11.
#[derive(Clone, Debug)]
pub struct MethodStress {
    /// The method.
    pub algo: Algo,
    /// [`box_quantiles`] of the pooled test costs of its runs.
    pub quantiles: [f64; 6],
    /// Every run's predicted failure costs, pooled.
    pub predicted: Vec<f64>,
}

/// Fig. 5.11's data: every run and every method.
#[derive(Clone, Debug)]
pub struct Overconfidence {
    /// Per run, methods in the order asked, then by seed.
    pub runs: Vec<RunStress>,
    /// Per method, in the order asked.
    pub methods: Vec<MethodStress>,
}

/// Evaluates every run's chosen design on `n` prior samples of its seed (the
/// `failmode stress` samples), one run at a time so that only one run's costs
/// are held besides each method's pool.
pub fn overconfidence(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    algos: &[Algo],
    jobs: &[Job],
    n: usize,
    threshold: f64,
) -> Result<Overconfidence> {
    let dt = sc.spec().design_dim();
    let mut runs = Vec::new();
    let mut methods = Vec::new();
    for &al in algos {
        let mut pooled: Vec<f64> = Vec::new();
        let mut predicted = Vec::new();
        for j in jobs.iter().filter(|j| j.algo == al) {
            let k = j.result.chosen;
            let theta = &j.result.designs.x[k * dt..(k + 1) * dt];
            let costs = stress_costs(sc, engine, theta, j.seed, n, 16_384, |_| {})?;
            let fails = costs
                .iter()
                .filter(|&&c| c > threshold || c.is_nan())
                .count();
            let nonfinite = costs.iter().filter(|c| !c.is_finite()).count();
            let predicted_range = predicted_range(&j.result.failure_costs);
            runs.push(RunStress {
                predicted_range,
                beyond_predicted: share_above(&costs, predicted_range[2]),
                algo: al,
                seed: j.seed,
                failure_rate: fails as f64 / n as f64,
                nonfinite,
                quantiles: box_quantiles(&costs),
                predicted: j.result.failure_costs.clone(),
            });
            predicted.extend_from_slice(&j.result.failure_costs);
            pooled.extend_from_slice(&costs);
        }
        methods.push(MethodStress {
            algo: al,
            quantiles: box_quantiles(&pooled),
            predicted,
        });
    }
    Ok(Overconfidence { runs, methods })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worst_indices_are_the_largest_costs_in_order() {
        let c = [1.0, 5.0, f64::NAN, 3.0, 5.0, 0.0];
        assert_eq!(worst_indices(&c, 3), vec![2, 1, 4]);
        assert_eq!(worst_indices(&c, 10).len(), 6);
        assert!(worst_indices(&c, 0).is_empty());
    }

    #[test]
    fn predicted_range_and_share_above_count_what_they_say() {
        let p = [3.0, f64::INFINITY, 1.0, 8.0];
        assert_eq!(predicted_range(&p), [1.0, 4.0, 8.0]);
        assert!(predicted_range(&[f64::NAN]).iter().all(|v| v.is_nan()));
        // Above 8: 9 and the non-converged sample; 8 itself is not above.
        let c = [1.0, 8.0, 9.0, f64::INFINITY, 2.0];
        assert_eq!(share_above(&c, 8.0), 0.4);
        assert_eq!(share_above(&c, 0.5), 1.0);
        assert!(share_above(&[], 1.0).is_nan());
        assert!(share_above(&c, f64::NAN).is_nan());
    }

    #[test]
    fn box_quantiles_of_a_known_sample() {
        // 0, 1, …, 100: the p-quantile is 100·p for p on the grid, the
        // maximum is 100; a NaN counts as the largest value and is not drawn.
        let mut x: Vec<f64> = (0..=100).map(f64::from).collect();
        let q = box_quantiles(&x);
        assert_eq!(q, [1.0, 25.0, 50.0, 75.0, 99.0, 100.0]);
        x.push(f64::NAN);
        assert_eq!(box_quantiles(&x)[5], 100.0);
        assert!(box_quantiles(&[])[0].is_nan());
    }
}
