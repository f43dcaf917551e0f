//! The MPI world as a [`Comm`](super::Comm), through the `mpi` crate
//! (rsmpi) over the system's MPI library. Built only with the `mpi` feature.

use super::Comm;
use mpi::Threading;
use mpi::datatype::PartitionMut;
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use std::sync::{Mutex, OnceLock};

/// True when an MPI launcher started this process: `mpirun`/`mpiexec`
/// (Open MPI, MPICH, Intel MPI) or Slurm's `srun` with PMI set. Without one
/// failmode runs as a single process and never initialises MPI.
pub fn launched_by_mpi() -> bool {
    [
        "OMPI_COMM_WORLD_SIZE",
        "PMI_SIZE",
        "PMIX_RANK",
        "MPI_LOCALNRANKS",
    ]
    .iter()
    .any(|v| std::env::var_os(v).is_some())
}

/// MPI's world communicator and the universe that keeps MPI initialised.
pub struct MpiWorld {
    inner: Mutex<Option<Inner>>,
    rank: usize,
    size: usize,
    local_rank: usize,
}

struct Inner {
    _universe: Universe,
    world: SimpleCommunicator,
}

// SAFETY: every MPI call goes through the mutex, so at most one thread calls
// into MPI at a time, which `Threading::Serialized` permits.
unsafe impl Send for Inner {}

static WORLD: OnceLock<MpiWorld> = OnceLock::new();

/// The process's MPI world, initialised on first call.
pub fn world() -> &'static MpiWorld {
    WORLD.get_or_init(|| {
        let (universe, _level) = mpi::initialize_with_threading(Threading::Serialized)
            .expect("MPI was already initialised outside failmode");
        let world = universe.world();
        let rank = world.rank() as usize;
        let size = world.size() as usize;
        let local = world.split_shared(world.rank());
        let local_rank = local.rank() as usize;
        MpiWorld {
            inner: Mutex::new(Some(Inner {
                _universe: universe,
                world,
            })),
            rank,
            size,
            local_rank,
        }
    })
}

/// The world if [`world`] has initialised it already.
pub fn initialised() -> Option<&'static MpiWorld> {
    WORLD.get()
}

/// Finalises MPI if this process initialised it: call once, at the end of
/// `main`, after the last collective. Every rank must call it.
pub fn finalize() {
    if let Some(w) = WORLD.get() {
        w.inner.lock().expect("mpi").take();
    }
}

fn displacements(counts: &[i32]) -> Vec<i32> {
    counts
        .iter()
        .scan(0i32, |acc, &c| {
            let d = *acc;
            *acc = acc.checked_add(c).expect(
                "one MPI collective is limited to 2 GiB over all ranks \
                 (the commands refuse larger ones before work)",
            );
            Some(d)
        })
        .collect()
}

fn split(buf: &[u8], counts: &[i32]) -> Vec<Vec<u8>> {
    let mut out = Vec::with_capacity(counts.len());
    let mut at = 0usize;
    for &c in counts {
        out.push(buf[at..at + c as usize].to_vec());
        at += c as usize;
    }
    out
}

/// A receive buffer of `total` bytes, never empty: empty send and receive
/// buffers share Rust's dangling address, which MPI takes for the same
/// buffer passed twice (MPI_ERR_ARG) when every rank sends nothing.
fn recv_buffer(total: usize) -> Vec<u8> {
    vec![0u8; total.max(1)]
}

fn count_of(mine: &[u8]) -> i32 {
    i32::try_from(mine.len()).expect("one MPI message is limited to 2 GiB")
}

impl Comm for MpiWorld {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn local_rank(&self) -> usize {
        self.local_rank
    }
    fn barrier(&self) {
        let guard = self.inner.lock().expect("mpi");
        guard
            .as_ref()
            .expect("MPI used after finalize")
            .world
            .barrier();
    }
    fn gather_bytes(&self, mine: &[u8]) -> Option<Vec<Vec<u8>>> {
        let guard = self.inner.lock().expect("mpi");
        let inner = guard.as_ref().expect("MPI used after finalize");
        let root = inner.world.process_at_rank(0);
        let n = count_of(mine);
        if self.rank == 0 {
            let mut counts = vec![0i32; self.size];
            root.gather_into_root(&n, &mut counts[..]);
            let displs = displacements(&counts);
            let total: usize = counts.iter().map(|&c| c as usize).sum();
            let mut buf = recv_buffer(total);
            {
                let mut part = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
                root.gather_varcount_into_root(mine, &mut part);
            }
            Some(split(&buf, &counts))
        } else {
            root.gather_into(&n);
            root.gather_varcount_into(mine);
            None
        }
    }
    fn all_gather_bytes(&self, mine: &[u8]) -> Vec<Vec<u8>> {
        let guard = self.inner.lock().expect("mpi");
        let inner = guard.as_ref().expect("MPI used after finalize");
        let n = count_of(mine);
        let mut counts = vec![0i32; self.size];
        inner.world.all_gather_into(&n, &mut counts[..]);
        let displs = displacements(&counts);
        let total: usize = counts.iter().map(|&c| c as usize).sum();
        let mut buf = recv_buffer(total);
        {
            let mut part = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
            inner.world.all_gather_varcount_into(mine, &mut part);
        }
        split(&buf, &counts)
    }
    fn broadcast_bytes(&self, root_bytes: &[u8]) -> Vec<u8> {
        let guard = self.inner.lock().expect("mpi");
        let inner = guard.as_ref().expect("MPI used after finalize");
        let root = inner.world.process_at_rank(0);
        let mut n = if self.rank == 0 {
            root_bytes.len() as u64
        } else {
            0
        };
        root.broadcast_into(&mut n);
        let mut buf = if self.rank == 0 {
            root_bytes.to_vec()
        } else {
            vec![0u8; n as usize]
        };
        root.broadcast_into(&mut buf[..]);
        buf
    }
    fn abort(&self, message: &str, code: i32) -> ! {
        eprintln!("{message}");
        // Not through the mutex: a rank may abort while another thread of it
        // is blocked in a collective.
        let world = SimpleCommunicator::world();
        world.abort(code)
    }
}
