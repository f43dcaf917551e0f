//! The pairs (θ_j, φ_i) of a cost matrix C[j, i] = J(θ_j, φ_i) (thesis
//! Algorithm 5.2.1) evaluated on the device in chunks of whole rollouts:
//! the checked shape of the matrix, how many rollouts one chunk may hold,
//! and a chunk's designs uploaded once where its pairs share one. Shared by
//! the plug-ins that roll pairs out one by one on the device (the vision
//! systems, [`super::vision`], and the grasping systems, [`super::grasp`]).
//!
//! Pair p of an n × m matrix is (θ_{p / m}, φ_{p mod m}), the row-major
//! order of [`Evals`]. A chunk holds as many rollouts as keep every buffer
//! of its footprint within the adapter's binding limit and the whole within
//! the plug-in's budget; a system whose one rollout does not fit is refused
//! with the buffer and the figures.

use super::GpuEngine;
use super::buffers::GpuBuffer;
use super::memory::Footprint;
use crate::backend::resident::Device;
use crate::error::{Error, Result};
use crate::scenario::{Evals, Wrt};

/// Device bytes one chunk of rollouts may take in all (unless a plug-in is
/// given another budget).
pub const CHUNK_BYTES: u64 = 1 << 30;

/// The shape of a cost matrix: n designs, m exogenous samples, and the
/// gradient's length per pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shape {
    /// Designs.
    pub n: usize,
    /// Exogenous samples.
    pub m: usize,
    /// Gradient entries per pair (0, dim θ or dim φ).
    pub grad: usize,
}

impl Shape {
    /// The shape of the matrix of `thetas` against `phis` for a system of
    /// dimensions `dims` = (dim θ, dim φ); an error naming `name` where a
    /// population is not a whole number of members.
    pub fn of(
        name: &str,
        dims: (usize, usize),
        thetas: &[f64],
        phis: &[f64],
        wrt: Wrt,
    ) -> Result<Shape> {
        let (dt, dp) = dims;
        if dt == 0 || dp == 0 || thetas.len() % dt != 0 || phis.len() % dp != 0 {
            return Err(Error::runtime(format!(
                "{name}: GPU cost matrix of {} design and {} exogenous numbers (dimensions {dt}, {dp})",
                thetas.len(),
                phis.len()
            )));
        }
        let grad = match wrt {
            Wrt::None => 0,
            Wrt::Design => dt,
            Wrt::Exogenous => dp,
        };
        Ok(Shape {
            n: thetas.len() / dt,
            m: phis.len() / dp,
            grad,
        })
    }

    /// Pairs in the matrix.
    pub fn pairs(&self) -> usize {
        self.n * self.m
    }

    /// The empty matrix of this shape, to be filled.
    pub fn evals(&self) -> Evals {
        Evals::new(self.n, self.m, self.grad)
    }

    /// (j, i) of pair `p`.
    pub fn pair(&self, p: usize) -> (usize, usize) {
        (p / self.m, p % self.m)
    }
}

/// Rollouts per chunk for `pairs` pairs whose one rollout in flight takes
/// `one`: the most that keep every buffer within the adapter's limit and
/// the whole within `budget` bytes; an error naming the buffer (`job`, e.g.
/// `GPU vision rollout`) where one rollout does not fit.
pub fn chunk_len(
    engine: &GpuEngine,
    one: &Footprint,
    pairs: usize,
    budget: u64,
    job: &str,
    name: &str,
) -> Result<usize> {
    one.check(&engine.gpu.limits, job)?;
    if one.total() > budget {
        return Err(Error::runtime(format!(
            "{job} of {name}: one rollout in flight needs {} bytes of device \
             memory, more than the {budget} bytes a chunk of rollouts may take; use --backend cpu",
            one.total(),
        )));
    }
    let limits = &engine.gpu.limits;
    let cap = limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size);
    let widest = one.buffers.iter().map(|b| b.1).max().unwrap_or(1).max(1);
    let by_buffer = (cap / widest) as usize;
    let by_total = (budget / one.total().max(1)) as usize;
    Ok(pairs.min(by_buffer).min(by_total).max(1))
}

/// The designs of a chunk's pairs (`rows`, the θ index of each pair) on the
/// device as `f32`: one θ where every pair has the same, else one per pair,
/// the two layouts [`super::nn::GpuNetwork`] accepts.
pub fn upload_designs(
    engine: &GpuEngine,
    label: &str,
    thetas: &[f64],
    dim: usize,
    rows: &[usize],
) -> GpuBuffer<f32> {
    let shared = rows.iter().all(|&j| j == rows[0]);
    let rows = if shared {
        &rows[..1.min(rows.len())]
    } else {
        rows
    };
    let mut th = Vec::with_capacity(rows.len() * dim);
    for &j in rows {
        th.extend(thetas[j * dim..(j + 1) * dim].iter().map(|&x| x as f32));
    }
    Device::upload(&engine.gpu, label, &th)
}
