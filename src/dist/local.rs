//! R ranks as R threads of one process, for testing sharded commands
//! against the single-process run without an MPI launcher.

use super::Comm;
use std::sync::{Arc, Barrier, Mutex};

/// One thread's rank in a group of threads that exchange bytes through
/// shared slots. Made by [`LocalRanks::run`].
pub struct LocalRanks {
    rank: usize,
    size: usize,
    shared: Arc<Shared>,
}

struct Shared {
    barrier: Barrier,
    slots: Mutex<Vec<Vec<u8>>>,
}

impl LocalRanks {
    /// Runs `f` on `size` threads, each with its own rank, and returns their
    /// results in rank order. A panic on any rank is re-raised here.
    pub fn run<T: Send>(size: usize, f: impl Fn(&dyn Comm) -> T + Sync) -> Vec<T> {
        assert!(size > 0, "LocalRanks::run: size 0");
        let shared = Arc::new(Shared {
            barrier: Barrier::new(size),
            slots: Mutex::new(vec![Vec::new(); size]),
        });
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..size)
                .map(|rank| {
                    let comm = LocalRanks {
                        rank,
                        size,
                        shared: shared.clone(),
                    };
                    let f = &f;
                    s.spawn(move || f(&comm))
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
                .collect()
        })
    }

    /// Every rank posts its bytes, then every rank reads all of them.
    fn exchange(&self, mine: &[u8]) -> Vec<Vec<u8>> {
        self.shared.barrier.wait();
        self.shared.slots.lock().expect("slots")[self.rank] = mine.to_vec();
        self.shared.barrier.wait();
        let all = self.shared.slots.lock().expect("slots").clone();
        self.shared.barrier.wait();
        all
    }
}

impl Comm for LocalRanks {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn local_rank(&self) -> usize {
        self.rank
    }
    fn barrier(&self) {
        self.shared.barrier.wait();
    }
    fn gather_bytes(&self, mine: &[u8]) -> Option<Vec<Vec<u8>>> {
        let all = self.exchange(mine);
        (self.rank == 0).then_some(all)
    }
    fn all_gather_bytes(&self, mine: &[u8]) -> Vec<Vec<u8>> {
        self.exchange(mine)
    }
    fn broadcast_bytes(&self, root: &[u8]) -> Vec<u8> {
        let mine = if self.rank == 0 { root } else { &[] };
        self.exchange(mine).swap_remove(0)
    }
    fn abort(&self, message: &str, _code: i32) -> ! {
        panic!("rank {} aborted: {message}", self.rank)
    }
}
