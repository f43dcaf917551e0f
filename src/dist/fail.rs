//! How a sharded command fails: one rank's error or panic ends the whole
//! job with a message from rank 0 naming the failing rank, instead of
//! leaving the other ranks waiting in a collective forever.
//!
//! A sharded command is a sequence of **steps** separated by agreements.
//! [`step`] runs one piece of work on this rank, catching a panic (with
//! more than one rank) as an error, and then [`agree`]s: every rank sends
//! whether its piece failed, and when any rank failed every rank returns
//! the same error, `rank R of S: …` for the lowest failing rank (without
//! the prefix when every rank failed alike, as bad input does). Every rank
//! then leaves the command with the error's exit code (2 for bad input, 1
//! otherwise) and rank 0 alone prints it ([`report`]); MPI is finalised
//! normally. The checks before the work (flags, files, the output folder,
//! the engine) are the first step, so bad input on one rank stops every
//! rank before any work and no folder is half written.
//!
//! What a step cannot catch ends the job through [`Comm::abort`]: an error
//! that was not agreed (one found after the last agreement, such as rank 0
//! failing to write its folder) and a panic outside a step
//! ([`install_panic_hook`]). A rank that dies (killed, or exiting without
//! finalising MPI) is reported by the launcher, which ends the job.
//!
//! A single process (or a world of one rank) behaves exactly as without
//! MPI: errors are printed and returned, panics unwind.
//!
//! Test hook: the environment variable `FAILMODE_FAULT_RANK=R[:KIND]` (or
//! [`set_fault`] in-process) makes rank R of a multi-rank job fail in the
//! middle of a sharded command's work ([`inject_fault`]). KIND is `error`
//! (the default), `panic`, `exit` (the process exits without finalising
//! MPI) or `kill` (SIGKILL). It is read only when the job has more than one
//! rank, and exists so the tests can check that a failing rank ends the
//! job.

use super::Comm;
use crate::error::{Error, Result};
use std::panic::AssertUnwindSafe;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Set when [`agree`] returned an error: every rank of this process's job
/// then holds the same error, so [`report`] need not abort the job. One
/// rank per process under MPI, so a process-wide flag is this rank's.
static AGREED_FAILURE: AtomicBool = AtomicBool::new(false);

/// How many [`step`]s are running in this process: a panic inside one is
/// caught and agreed, so the panic hook must not abort the job.
static IN_STEP: AtomicUsize = AtomicUsize::new(0);

/// The fault set by [`set_fault`], overriding the environment.
static FAULT: Mutex<Option<Option<Fault>>> = Mutex::new(None);

/// The exit code of a job ended by a panic (Rust's own for a panic in
/// `main`).
pub const PANIC_CODE: i32 = 101;

/// What the test hook makes a rank do (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// Return an error from the work.
    Error,
    /// Panic in the work.
    Panic,
    /// Exit the process (code 3) without finalising MPI.
    Exit,
    /// Kill the process with SIGKILL.
    Kill,
}

/// A fault to inject: which rank, and what it does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fault {
    /// The failing rank.
    pub rank: usize,
    /// What it does.
    pub kind: FaultKind,
}

impl Fault {
    /// Parses `R[:KIND]` (module docs); `None` for anything else.
    pub fn parse(s: &str) -> Option<Fault> {
        let (rank, kind) = s.split_once(':').unwrap_or((s, "error"));
        let kind = match kind.trim() {
            "error" => FaultKind::Error,
            "panic" => FaultKind::Panic,
            "exit" => FaultKind::Exit,
            "kill" => FaultKind::Kill,
            _ => return None,
        };
        Some(Fault {
            rank: rank.trim().parse().ok()?,
            kind,
        })
    }
}

/// Sets (or with `None` clears) the injected fault for this process,
/// overriding `FAILMODE_FAULT_RANK`; for in-process tests.
pub fn set_fault(fault: Option<Fault>) {
    *FAULT.lock().unwrap_or_else(|e| e.into_inner()) = Some(fault);
}

fn fault() -> Option<Fault> {
    let set = *FAULT.lock().unwrap_or_else(|e| e.into_inner());
    set.unwrap_or_else(|| {
        std::env::var("FAILMODE_FAULT_RANK")
            .ok()
            .and_then(|v| Fault::parse(&v))
    })
}

/// The test hook (module docs): when the injected fault names this rank of
/// a multi-rank job, fails here with an error, a panic, an exit or a kill;
/// `Ok(())` otherwise. Sharded commands call it once in the middle of their
/// work, inside a [`step`].
pub fn inject_fault(comm: &dyn Comm, place: &str) -> Result<()> {
    if comm.size() == 1 {
        return Ok(());
    }
    let Some(f) = fault().filter(|f| f.rank == comm.rank()) else {
        return Ok(());
    };
    match f.kind {
        FaultKind::Error => Err(Error::runtime(format!(
            "FAILMODE_FAULT_RANK: injected failure in {place}"
        ))),
        FaultKind::Panic => panic!("FAILMODE_FAULT_RANK: injected panic in {place}"),
        FaultKind::Exit => {
            eprintln!("FAILMODE_FAULT_RANK: rank {} exits in {place}", comm.rank());
            std::process::exit(3)
        }
        FaultKind::Kill => {
            eprintln!(
                "FAILMODE_FAULT_RANK: rank {} killed in {place}",
                comm.rank()
            );
            // SAFETY: sends a signal to this process; no memory is involved.
            unsafe {
                libc::kill(libc::getpid(), libc::SIGKILL);
            }
            unreachable!("SIGKILL ends the process")
        }
    }
}

/// Every rank's outcome of one step: `Ok` on every rank when every rank
/// succeeded, else the same error on every rank: `rank R of S: …` for the
/// lowest failing rank R, or its message alone when every rank failed. A
/// collective: every rank calls it at the same point. The error keeps its
/// exit code (2 for bad input, 1 otherwise).
pub fn agree<T>(comm: &dyn Comm, mine: Result<T>) -> Result<T> {
    if comm.size() == 1 {
        return mine;
    }
    let encoded = match &mine {
        Ok(_) => Vec::new(),
        Err(e) => {
            let mut b = vec![u8::from(e.exit_code() == 2)];
            b.extend_from_slice(e.to_string().as_bytes());
            b
        }
    };
    let all = comm.all_gather_bytes(&encoded);
    let failed: Vec<usize> = (0..all.len()).filter(|&r| !all[r].is_empty()).collect();
    let Some(&first) = failed.first() else {
        return mine;
    };
    AGREED_FAILURE.store(true, Ordering::SeqCst);
    let b = &all[first];
    let msg = String::from_utf8_lossy(&b[1..]).into_owned();
    let msg = if failed.len() == comm.size() {
        msg
    } else {
        format!("rank {first} of {}: {msg}", comm.size())
    };
    Err(if b[0] == 1 {
        Error::input(msg)
    } else {
        Error::runtime(msg)
    })
}

/// Checks that every rank holds the same `mine` (the engine a command
/// chose, say), or returns on every rank the same error listing what each
/// rank holds. A collective. A sharded result is the single-process one
/// only when every rank computes as rank 0 does.
pub fn same_on_every_rank(comm: &dyn Comm, what: &str, mine: &str) -> Result<()> {
    if comm.size() == 1 {
        return Ok(());
    }
    let all = comm.all_gather_bytes(mine.as_bytes());
    if all.iter().all(|b| *b == all[0]) {
        return Ok(());
    }
    AGREED_FAILURE.store(true, Ordering::SeqCst);
    let each: Vec<String> = all
        .iter()
        .enumerate()
        .map(|(r, b)| format!("rank {r}: {}", String::from_utf8_lossy(b)))
        .collect();
    Err(Error::input(format!(
        "{what} differs between ranks ({}): every rank must compute alike for the result \
         not to depend on the number of ranks",
        each.join("; ")
    )))
}

/// The text of a panic's payload.
fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into())
}

/// One step of a sharded command (module docs): runs `work` on this rank,
/// a panic in it (with more than one rank) becoming the error `panicked:
/// …`, then [`agree`]s. A collective. In a single process it is `work()`.
pub fn step<T>(comm: &dyn Comm, work: impl FnOnce() -> Result<T>) -> Result<T> {
    if comm.size() == 1 {
        return work();
    }
    IN_STEP.fetch_add(1, Ordering::SeqCst);
    let caught = std::panic::catch_unwind(AssertUnwindSafe(work));
    IN_STEP.fetch_sub(1, Ordering::SeqCst);
    let mine =
        caught.unwrap_or_else(|p| Err(Error::runtime(format!("panicked: {}", panic_text(&*p)))));
    agree(comm, mine)
}

/// What the command does with its outcome on this rank; returns the exit
/// code. Success: 0. An error in a single process: printed, its code. An
/// error on several ranks that [`agree`] returned (the same on every rank):
/// printed by rank 0 only, its code on every rank. Any other error on
/// several ranks (when the others may wait in a collective): the job is
/// aborted with `rank R of S: error: …`.
pub fn report(comm: &dyn Comm, outcome: Result<()>) -> i32 {
    match outcome {
        Ok(()) => 0,
        Err(e) if comm.size() == 1 => {
            eprintln!("error: {e}");
            e.exit_code()
        }
        Err(e) if AGREED_FAILURE.load(Ordering::SeqCst) => {
            if comm.rank() == 0 {
                eprintln!("error: {e}");
            }
            // No rank exits before rank 0 has printed: a launcher ends the
            // job at the first process that exits with an error.
            comm.barrier();
            e.exit_code()
        }
        Err(e) => comm.abort(
            &format!("rank {} of {}: error: {e}", comm.rank(), comm.size()),
            e.exit_code(),
        ),
    }
}

/// Makes a panic outside a [`step`] abort the whole job when this process
/// runs as one rank of several: the default message is printed, then
/// `rank R of S panicked: …` and [`Comm::abort`] with [`PANIC_CODE`].
/// Before MPI is initialised, inside a step, and in a single process,
/// panics behave as by default.
pub fn install_panic_hook() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        default(info);
        if IN_STEP.load(Ordering::SeqCst) > 0 {
            return;
        }
        if let Some(comm) = super::current().filter(|c| c.size() > 1) {
            let at = info
                .location()
                .map(|l| format!(" at {}:{}", l.file(), l.line()))
                .unwrap_or_default();
            comm.abort(
                &format!(
                    "rank {} of {} panicked{at}: {}",
                    comm.rank(),
                    comm.size(),
                    panic_text(info.payload())
                ),
                PANIC_CODE,
            );
        }
    }));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dist::LocalRanks;

    #[test]
    fn agree_gives_every_rank_the_same_error() {
        let out = LocalRanks::run(3, |c| {
            let mine: Result<()> = if c.rank() == 1 {
                Err(Error::input("--samples 0: must be positive"))
            } else {
                Ok(())
            };
            agree(c, mine).map_err(|e| (e.exit_code(), e.to_string()))
        });
        let want = Err((2, "rank 1 of 3: --samples 0: must be positive".to_string()));
        assert!(out.iter().all(|o| *o == want), "{out:?}");
        let ok = LocalRanks::run(2, |c| agree(c, Ok(c.rank())).ok());
        assert_eq!(ok, vec![Some(0), Some(1)]);
    }

    #[test]
    fn an_error_found_on_every_rank_is_not_attributed_to_one() {
        let out = LocalRanks::run(2, |c| {
            agree::<()>(c, Err(Error::runtime("no GPU")))
                .map_err(|e| (e.exit_code(), e.to_string()))
        });
        assert_eq!(
            out,
            vec![Err((1, "no GPU".into())), Err((1, "no GPU".into()))]
        );
    }

    #[test]
    fn a_panicking_rank_becomes_the_same_error_on_every_rank() {
        let out = LocalRanks::run(3, |c| {
            step(c, || {
                if c.rank() == 2 {
                    panic!("a device went away");
                }
                Ok(c.rank())
            })
            .map_err(|e| (e.exit_code(), e.to_string()))
        });
        let want = Err((1, "rank 2 of 3: panicked: a device went away".to_string()));
        assert!(out.iter().all(|o| *o == want), "{out:?}");
    }

    #[test]
    fn ranks_that_differ_are_named() {
        let out = LocalRanks::run(3, |c| {
            let kind = if c.rank() == 2 { "gpu" } else { "cpu" };
            same_on_every_rank(c, "the engine", kind).map_err(|e| (e.exit_code(), e.to_string()))
        });
        let (code, msg) = out[0].clone().unwrap_err();
        assert_eq!(code, 2);
        assert!(
            msg.contains("rank 0: cpu; rank 1: cpu; rank 2: gpu"),
            "{msg}"
        );
        assert!(out.iter().all(|o| *o == out[0]));
        let same = LocalRanks::run(2, |c| same_on_every_rank(c, "the engine", "cpu").is_ok());
        assert_eq!(same, vec![true, true]);
    }

    #[test]
    fn faults_parse() {
        assert_eq!(
            Fault::parse("2"),
            Some(Fault {
                rank: 2,
                kind: FaultKind::Error
            })
        );
        assert_eq!(
            Fault::parse("1:kill").map(|f| f.kind),
            Some(FaultKind::Kill)
        );
        assert_eq!(
            Fault::parse("0:exit").map(|f| f.kind),
            Some(FaultKind::Exit)
        );
        assert_eq!(Fault::parse("x:panic"), None);
        assert_eq!(Fault::parse("1:later"), None);
    }
}
