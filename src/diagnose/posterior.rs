//! Samples of a trained diagnosis flow q(· | c) at a label (thesis §6.2:
//! the nominal posterior at 0_K, the calibrated one at c*, a subset's at
//! e_i), reproducible from a sample seed whatever the thread count.

use crate::flow::ConditionalFlow;
use crate::rng::Philox;
use rayon::prelude::*;

/// The base noise of sample `index`: one row of `out.len()` standard
/// normals from Philox (seed, chain = `chain`, step = `index`, stream
/// POSTERIOR).
fn base_row(seed: u64, chain: u32, index: usize, out: &mut [f64]) {
    Philox::new(seed, chain, index as u32, super::stream::POSTERIOR).normals(out);
}

/// The base draws z of [`draw`]'s `count` samples (`count × d`), for a
/// sampler elsewhere (the GPU) to map through the flow.
pub fn base_draws(d: usize, count: usize, seed: u64, chain: u32) -> Vec<f64> {
    let mut z = vec![0.0; count * d];
    if d > 0 {
        z.par_chunks_mut(d)
            .enumerate()
            .for_each(|(r, row)| base_row(seed, chain, r, row));
    }
    z
}

/// `count` samples of q(· | `label`), base noise from Philox (seed, chain =
/// `chain`, step = sample, stream POSTERIOR), in chunks.
pub fn draw(
    flow: &dyn ConditionalFlow,
    label: &[f64],
    count: usize,
    seed: u64,
    chain: u32,
) -> Vec<f64> {
    let d = flow.dim();
    let mut u = vec![0.0; count * d];
    u.par_chunks_mut(256 * d)
        .enumerate()
        .for_each(|(b, chunk)| {
            let n = chunk.len() / d;
            let mut z = vec![0.0; n * d];
            for r in 0..n {
                base_row(seed, chain, b * 256 + r, &mut z[r * d..(r + 1) * d]);
            }
            let mut lq = vec![0.0; n];
            flow.rsample_and_log_prob(&z, label, chunk, &mut lq);
        });
    u
}
