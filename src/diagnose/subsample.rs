//! The anomaly subsets D_a^1 … D_a^K of CALNF (thesis §6.2, Algorithm 6.2.1):
//! drawn once per run from the training seed, before the first step.
//!
//! - `bootstrap` (the reference's default): N_a indices drawn i.i.d.
//!   uniformly from the N_a training anomalies, duplicates kept (a duplicate
//!   counts in every mean and total);
//! - `half` (the thesis's wording): ⌊N_a/2⌋ distinct anomalies, drawn
//!   without replacement, independently for each subset;
//! - `per-point`: one subset per anomaly, K = N_a;
//! - `none` (the no-subsample ablation): every subset is the whole set.
//!
//! Subset k draws from Philox (seed, chain = k, step = 0, stream = [`STREAM`]).

use crate::rng::Philox;

/// The Philox stream word of the subset draws.
pub const STREAM: u32 = super::stream::SUBSETS;

/// How the anomaly subsets are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Subsample {
    /// N_a draws with replacement.
    Bootstrap,
    /// ⌊N_a/2⌋ distinct items per subset.
    Half,
    /// One subset per item (K = N_a).
    PerPoint,
    /// Every subset is the whole set.
    None,
}

impl Subsample {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Subsample::Bootstrap => "bootstrap",
            Subsample::Half => "half",
            Subsample::PerPoint => "per-point",
            Subsample::None => "none",
        }
    }
    /// The mode named `s` on the command line.
    pub fn parse(s: &str) -> Option<Subsample> {
        [
            Subsample::Bootstrap,
            Subsample::Half,
            Subsample::PerPoint,
            Subsample::None,
        ]
        .into_iter()
        .find(|m| m.name() == s)
    }
    /// The number of subsets for `k` requested labels over `n_a` anomalies.
    pub fn subset_count(self, k: usize, n_a: usize) -> usize {
        match self {
            Subsample::PerPoint => n_a,
            _ => k,
        }
    }
}

/// Draws the subsets: `k` subsets (or N_a with `per-point`) of the anomaly
/// items `items`, as multisets of entries of `items`.
pub fn draw(mode: Subsample, items: &[usize], k: usize, seed: u64) -> Vec<Vec<usize>> {
    let n = items.len();
    let k = mode.subset_count(k, n);
    (0..k)
        .map(|s| {
            let mut seq = Philox::new(seed, s as u32, 0, STREAM).sequence();
            match mode {
                Subsample::Bootstrap => (0..n).map(|_| items[index_below(&mut seq, n)]).collect(),
                Subsample::Half => {
                    // Partial Fisher–Yates: the first ⌊n/2⌋ of a random permutation.
                    let mut pool: Vec<usize> = items.to_vec();
                    let m = n / 2;
                    for i in 0..m {
                        let j = i + index_below(&mut seq, n - i);
                        pool.swap(i, j);
                    }
                    pool.truncate(m);
                    pool
                }
                Subsample::PerPoint => vec![items[s]],
                Subsample::None => items.to_vec(),
            }
        })
        .collect()
}

/// A uniform index in 0..n from a word stream (the floor of n·U, U in (0, 1)).
fn index_below(seq: &mut crate::rng::PhiloxSeq, n: usize) -> usize {
    ((seq.uniform() * n as f64) as usize).min(n - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_of_each_mode() {
        let items: Vec<usize> = (10..30).collect();
        let b = draw(Subsample::Bootstrap, &items, 5, 0);
        assert_eq!(b.len(), 5);
        assert!(
            b.iter()
                .all(|s| s.len() == 20 && s.iter().all(|i| items.contains(i)))
        );
        let h = draw(Subsample::Half, &items, 5, 0);
        for s in &h {
            let mut d = s.clone();
            d.sort();
            d.dedup();
            assert_eq!(d.len(), 10);
        }
        let p = draw(Subsample::PerPoint, &items, 5, 0);
        assert_eq!(p.len(), 20);
        assert_eq!(p[3], vec![13]);
        assert_eq!(draw(Subsample::None, &items, 5, 0)[4], items);
        assert_eq!(b, draw(Subsample::Bootstrap, &items, 5, 0));
        assert_ne!(b, draw(Subsample::Bootstrap, &items, 5, 1));
    }
}
