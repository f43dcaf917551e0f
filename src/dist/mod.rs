//! Many processes, one result: the communicator behind failmode's sharded
//! commands.
//!
//! A command that splits its work across ranks (`mpirun -n R failmode …`)
//! asks [`world`] for a [`Comm`]: the single-process [`Solo`] when failmode
//! was built without the `mpi` feature or started without an MPI launcher,
//! the MPI world otherwise (`dist::mpi`, behind the `mpi` feature). Tests of the
//! sharding logic run R ranks as threads of one process with [`LocalRanks`],
//! so the byte-identity of a sharded result with the single-process one is
//! checked without MPI.
//!
//! The promise the sharded commands keep is the one `--threads` keeps: the
//! result files do not depend on R. Work is split by global index
//! ([`shard`]), every rank draws its own samples from Philox by that index,
//! and every reduction whose order would change the bits is done by
//! gathering the per-item values in global index order and folding them in
//! that order on one rank ([`gather_f64`], [`all_gather_f64`]), never by a
//! tree of partial sums.

#[cfg(feature = "mpi")]
pub mod mpi;

mod fail;
mod local;

pub use fail::{
    Fault, FaultKind, PANIC_CODE, agree, inject_fault, install_panic_hook, report,
    same_on_every_rank, set_fault, step,
};
pub use local::LocalRanks;

use std::ops::Range;

/// A group of ranks that exchange bytes: MPI's world, one process alone, or
/// threads standing in for ranks in tests.
///
/// Every collective must be called by every rank of the group in the same
/// order, as in MPI.
pub trait Comm: Send + Sync {
    /// This rank's index, 0 ≤ rank < size.
    fn rank(&self) -> usize;
    /// The number of ranks.
    fn size(&self) -> usize;
    /// This rank's index among the ranks on its own machine (for choosing
    /// a GPU per rank).
    fn local_rank(&self) -> usize;
    /// Waits until every rank has reached the barrier.
    fn barrier(&self);
    /// Rank 0 receives every rank's bytes in rank order; the others receive
    /// `None`.
    fn gather_bytes(&self, mine: &[u8]) -> Option<Vec<Vec<u8>>>;
    /// Every rank receives every rank's bytes in rank order.
    fn all_gather_bytes(&self, mine: &[u8]) -> Vec<Vec<u8>>;
    /// Every rank receives rank 0's bytes (`root` is read on rank 0 only).
    fn broadcast_bytes(&self, root: &[u8]) -> Vec<u8>;
    /// Ends every rank of the job with `code`, after printing `message` to
    /// standard error from this rank. Used when one rank fails, so the
    /// others do not wait for it forever.
    fn abort(&self, message: &str, code: i32) -> !;
}

/// True on the rank that writes output folders and prints (rank 0).
pub fn is_root(comm: &dyn Comm) -> bool {
    comm.rank() == 0
}

/// The contiguous block of `0..n` that rank `rank` of `size` owns: the first
/// `n % size` ranks own one item more. The blocks cover `0..n` in rank order,
/// so concatenating per-rank results in rank order gives global index order.
pub fn shard(n: usize, rank: usize, size: usize) -> Range<usize> {
    assert!(size > 0 && rank < size, "shard: rank {rank} of {size}");
    let base = n / size;
    let extra = n % size;
    let start = rank * base + rank.min(extra);
    let len = base + usize::from(rank < extra);
    start..start + len
}

/// The single process: rank 0 of 1, every collective a copy.
#[derive(Debug, Default, Clone, Copy)]
pub struct Solo;

impl Comm for Solo {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn local_rank(&self) -> usize {
        0
    }
    fn barrier(&self) {}
    fn gather_bytes(&self, mine: &[u8]) -> Option<Vec<Vec<u8>>> {
        Some(vec![mine.to_vec()])
    }
    fn all_gather_bytes(&self, mine: &[u8]) -> Vec<Vec<u8>> {
        vec![mine.to_vec()]
    }
    fn broadcast_bytes(&self, root: &[u8]) -> Vec<u8> {
        root.to_vec()
    }
    fn abort(&self, message: &str, code: i32) -> ! {
        eprintln!("{message}");
        std::process::exit(code)
    }
}

/// The communicator this process should use: MPI's world when built with
/// the `mpi` feature and started by an MPI launcher (`mpirun`, `srun`),
/// [`Solo`] otherwise. Initialises MPI on first call; later calls return
/// the same world.
pub fn world() -> &'static dyn Comm {
    #[cfg(feature = "mpi")]
    {
        if mpi::launched_by_mpi() {
            return mpi::world();
        }
    }
    &Solo
}

/// The MPI world when this process has already initialised it (through
/// [`world`]), `None` otherwise; never initialises MPI. For code, such as a
/// panic hook, that must not start MPI itself.
pub fn current() -> Option<&'static dyn Comm> {
    #[cfg(feature = "mpi")]
    if let Some(w) = mpi::initialised() {
        return Some(w);
    }
    None
}

/// Ends MPI cleanly when this process started it (a no-op otherwise). The
/// binary calls it once, after the command has finished on every rank.
pub fn finalize() {
    #[cfg(feature = "mpi")]
    mpi::finalize();
}

fn f64s_to_bytes(xs: &[f64]) -> Vec<u8> {
    xs.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn bytes_to_f64s(b: &[u8]) -> Vec<f64> {
    b.chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect()
}

/// Rank 0 receives the concatenation, in rank order, of every rank's values
/// (bit for bit); the others receive `None`. With [`shard`]ed inputs the
/// result is in global index order.
pub fn gather_f64(comm: &dyn Comm, mine: &[f64]) -> Option<Vec<f64>> {
    comm.gather_bytes(&f64s_to_bytes(mine))
        .map(|parts| parts.iter().flat_map(|p| bytes_to_f64s(p)).collect())
}

/// Every rank receives the concatenation, in rank order, of every rank's
/// values (bit for bit). Folding the result in order on every rank is the
/// fixed-order all-reduce the sharded commands use.
pub fn all_gather_f64(comm: &dyn Comm, mine: &[f64]) -> Vec<f64> {
    comm.all_gather_bytes(&f64s_to_bytes(mine))
        .iter()
        .flat_map(|p| bytes_to_f64s(p))
        .collect()
}

/// Every rank receives rank 0's values (bit for bit).
pub fn broadcast_f64(comm: &dyn Comm, root: &[f64]) -> Vec<f64> {
    bytes_to_f64s(&comm.broadcast_bytes(&f64s_to_bytes(root)))
}

/// The most bytes one collective may move in all (over every rank): MPI
/// counts and displacements are `int`, so 2³¹ − 1.
pub const MAX_COLLECTIVE_BYTES: usize = i32::MAX as usize;

/// The most values one rank sends in one message of [`gather_f64_pieces`]:
/// 2²⁶ (512 MiB), well under MPI's limit of 2³¹ − 1 bytes per message.
pub const PIECE: usize = 1 << 26;

/// [`gather_f64`] for vectors of any length (a stress test's 10⁹ costs):
/// every rank sends its values in pieces of at most `piece` values, as many
/// rounds as the longest rank needs, and rank 0 places them, bit for bit,
/// in one vector in rank order (no second copy of the whole).
pub fn gather_f64_pieces(comm: &dyn Comm, mine: &[f64], piece: usize) -> Option<Vec<f64>> {
    assert!(piece > 0, "gather_f64_pieces: piece 0");
    // Every rank's piece lands in one receive buffer on rank 0, whose
    // displacements are MPI `int`s: R pieces together stay under the limit.
    let piece = piece.min((MAX_COLLECTIVE_BYTES / 8 / comm.size()).max(1));
    let lens: Vec<usize> = comm
        .all_gather_bytes(&(mine.len() as u64).to_le_bytes())
        .iter()
        .map(|b| u64::from_le_bytes(b[..8].try_into().expect("8 bytes")) as usize)
        .collect();
    let rounds = lens.iter().map(|l| l.div_ceil(piece)).max().unwrap_or(0);
    let starts: Vec<usize> = lens
        .iter()
        .scan(0, |at, &l| {
            let s = *at;
            *at += l;
            Some(s)
        })
        .collect();
    let mut all = if is_root(comm) {
        vec![0.0; lens.iter().sum()]
    } else {
        Vec::new()
    };
    for k in 0..rounds {
        let lo = (k * piece).min(mine.len());
        let hi = ((k + 1) * piece).min(mine.len());
        if let Some(got) = comm.gather_bytes(&f64s_to_bytes(&mine[lo..hi])) {
            for (r, b) in got.iter().enumerate() {
                let at = starts[r] + k * piece;
                for (x, c) in all[at..at + b.len() / 8].iter_mut().zip(b.chunks_exact(8)) {
                    *x = f64::from_le_bytes(c.try_into().expect("8 bytes"));
                }
            }
        }
    }
    is_root(comm).then_some(all)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_in_order() {
        for n in [0usize, 1, 5, 7, 100] {
            for size in 1..=5 {
                let mut next = 0;
                for r in 0..size {
                    let s = shard(n, r, size);
                    assert_eq!(s.start, next);
                    next = s.end;
                }
                assert_eq!(next, n);
            }
        }
    }

    #[test]
    fn local_ranks_gather_in_rank_order() {
        let out = LocalRanks::run(3, |c| {
            let mine = vec![c.rank() as f64 + 0.5; c.rank() + 1];
            let all = all_gather_f64(c, &mine);
            let root = gather_f64(c, &mine);
            let b = broadcast_f64(c, &[7.0 + c.rank() as f64]);
            (all, root, b)
        });
        for (r, (all, root, b)) in out.iter().enumerate() {
            assert_eq!(all, &vec![0.5, 1.5, 1.5, 2.5, 2.5, 2.5]);
            assert_eq!(root.is_some(), r == 0);
            assert_eq!(b, &vec![7.0]);
        }
    }

    #[test]
    fn gathers_in_pieces_match_one_gather() {
        let n = 23;
        let all: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        for size in 1..=4 {
            for piece in [1, 2, 5, 100] {
                let out = LocalRanks::run(size, |c| {
                    let mine = &all[shard(n, c.rank(), c.size())];
                    gather_f64_pieces(c, mine, piece)
                });
                assert_eq!(out[0].as_deref(), Some(&all[..]));
                assert!(out[1..].iter().all(Option::is_none));
            }
        }
    }
}
