//! Handing out the runs of a sweep one at a time, to whichever worker is
//! free: the dynamic schedule of `compare` across ranks (`mpirun -n R
//! failmode compare …`).
//!
//! A worker asks for a ticket (the index of the next run of the grid) when
//! it has finished its last run; the tickets run out after the last run.
//! Which worker gets which run changes nothing in the results: every run is
//! a pure function of its system, method and seed, and rank 0 writes the
//! results in the grid's order.
//!
//! * Ranks in one process (the process alone, or threads standing in for
//!   ranks in tests) share one counter.
//! * MPI ranks (built with the `mpi` feature, started by `mpirun`): rank 0
//!   keeps the counter and a thread of rank 0 answers the other ranks'
//!   requests, point to point; rank 0's own workers take from the counter
//!   directly.

use crate::dist::Comm;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A source of run indices.
pub trait Tickets: Sync {
    /// The next run to do, or `None` when every run has been handed out.
    fn next(&self) -> Option<usize>;
}

/// Runs 0..total from a counter.
struct Bounded<'a> {
    next: &'a AtomicUsize,
    total: usize,
}

impl Tickets for Bounded<'_> {
    fn next(&self) -> Option<usize> {
        let k = self.next.fetch_add(1, Ordering::SeqCst);
        (k < self.total).then_some(k)
    }
}

/// How the ranks of a sweep get their runs.
pub enum Dispatch {
    /// Every rank in this process: one counter they all take from.
    Shared(AtomicUsize),
    /// MPI ranks: rank 0 serves the tickets.
    #[cfg(feature = "mpi")]
    Mpi,
}

impl Dispatch {
    /// Ranks in one process sharing one counter (give every rank the same
    /// `Dispatch`).
    pub fn shared() -> Dispatch {
        Dispatch::Shared(AtomicUsize::new(0))
    }

    /// The dispatch of this process's ranks: MPI's when an MPI launcher
    /// started it, else the process alone.
    pub fn for_world() -> Dispatch {
        #[cfg(feature = "mpi")]
        if crate::dist::mpi::launched_by_mpi() {
            return Dispatch::Mpi;
        }
        Dispatch::shared()
    }

    /// Calls `work` with the tickets of runs `0..total`, on every rank of
    /// `comm` (each with the same `total`); returns when this rank's
    /// workers have drained them (on MPI's rank 0: when every rank has been
    /// told that none are left).
    pub fn hand_out<R>(
        &self,
        comm: &dyn Comm,
        total: usize,
        work: impl FnOnce(&dyn Tickets) -> R,
    ) -> R {
        #[cfg(not(feature = "mpi"))]
        let _ = comm;
        match self {
            Dispatch::Shared(next) => work(&Bounded { next, total }),
            #[cfg(feature = "mpi")]
            Dispatch::Mpi => mpi::hand_out(comm, total, work),
        }
    }
}

#[cfg(feature = "mpi")]
mod mpi {
    use super::{Bounded, Tickets};
    use crate::dist::Comm;
    use mpi::topology::SimpleCommunicator;
    use mpi::traits::*;
    use std::sync::Mutex;
    use std::sync::atomic::AtomicUsize;

    /// Tag of a worker's request (its payload is ignored).
    const ASK: i32 = 0x5eed;
    /// Tag of rank 0's answer: a run index, or `u64::MAX` for "none left".
    const ANSWER: i32 = 0x5eee;

    /// A rank other than 0: its workers ask rank 0, one at a time (MPI is
    /// initialised for serialised calls), and stop asking once told that
    /// none are left.
    struct Remote {
        exhausted: Mutex<bool>,
    }

    impl Tickets for Remote {
        fn next(&self) -> Option<usize> {
            let mut done = self.exhausted.lock().expect("tickets");
            if *done {
                return None;
            }
            let world = SimpleCommunicator::world();
            let root = world.process_at_rank(0);
            root.send_with_tag(&0u64, ASK);
            let (k, _) = root.receive_with_tag::<u64>(ANSWER);
            if k == u64::MAX {
                *done = true;
                None
            } else {
                Some(k as usize)
            }
        }
    }

    /// Rank 0 answers every other rank until each has been told that none
    /// are left; rank 0's own workers take from the same counter.
    pub fn hand_out<R>(comm: &dyn Comm, total: usize, work: impl FnOnce(&dyn Tickets) -> R) -> R {
        if comm.size() == 1 {
            let next = AtomicUsize::new(0);
            return work(&Bounded { next: &next, total });
        }
        if comm.rank() != 0 {
            return work(&Remote {
                exhausted: Mutex::new(false),
            });
        }
        let next = AtomicUsize::new(0);
        let others = comm.size() - 1;
        std::thread::scope(|s| {
            let server = s.spawn(|| {
                let world = SimpleCommunicator::world();
                let mut told = 0;
                while told < others {
                    let (_, status) = world.any_process().receive_with_tag::<u64>(ASK);
                    let k = Bounded { next: &next, total }.next();
                    let answer = match k {
                        Some(k) => k as u64,
                        None => {
                            told += 1;
                            u64::MAX
                        }
                    };
                    world
                        .process_at_rank(status.source_rank())
                        .send_with_tag(&answer, ANSWER);
                }
            });
            let out = work(&Bounded { next: &next, total });
            server.join().expect("the ticket server of rank 0");
            out
        })
    }
}
