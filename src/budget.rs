//! Memory budgets: the host memory a command's counts will take, estimated
//! before any work so that a count that cannot fit (`--rounds 100000000000`)
//! is refused with the flag and the bytes it would need, instead of aborting
//! in the allocator after the output folder exists.
//!
//! An estimate is a list of named parts, each a product of counts and a size
//! in bytes, computed with checked arithmetic (a product past `u64` is
//! "more than any machine has"). It counts only what is certainly held at
//! once on the host: the RADIUM populations of Algorithm 5.2.1 (states, log-
//! densities and gradients), the fixed test set and the confirmation draws,
//! one record per round, and, where the engine forms it on the host, one
//! phase's cost matrix with its gradients. Working buffers of the engines come
//! on top, so an estimate that fits is no promise; one that does not fit is a
//! certain failure.
//!
//! The memory available is `MemAvailable` of `/proc/meminfo`, lowered to what a
//! cgroup limit leaves (`/sys/fs/cgroup/memory.max` less `memory.current`);
//! where neither can be read, the largest allocation the address space
//! admits (`isize::MAX` bytes).

use crate::error::{Error, Result};

/// Bytes of one `f64`.
pub const F64: u64 = 8;

/// Bytes kept per finished round (its metrics and its `rounds.csv` row): a
/// generous bound on both.
pub const ROUND_RECORD: u64 = 1024;

/// One named part of an estimate.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Part {
    /// The flag (or flags) whose value sets the part, e.g. `--rounds`.
    pub flag: String,
    /// The value of that flag, as given.
    pub value: String,
    /// Bytes, `None` if the product does not fit in `u64`.
    pub bytes: Option<u64>,
}

/// A memory estimate: named parts that are held at the same time.
#[derive(Clone, Debug, Default)]
pub struct Estimate {
    /// The parts.
    pub parts: Vec<Part>,
}

/// The product of `factors` (counts, then a size in bytes), `None` past `u64`.
pub fn product(factors: &[u64]) -> Option<u64> {
    factors.iter().try_fold(1u64, |acc, &f| acc.checked_mul(f))
}

impl Estimate {
    /// An empty estimate.
    pub fn new() -> Estimate {
        Estimate::default()
    }
    /// Adds a part: `flag` (given as `value`) costs the product of `factors`
    /// bytes.
    pub fn part(mut self, flag: &str, value: impl ToString, factors: &[u64]) -> Estimate {
        self.parts.push(Part {
            flag: flag.to_string(),
            value: value.to_string(),
            bytes: product(factors),
        });
        self
    }
    /// Total bytes, `None` past `u64`.
    pub fn total(&self) -> Option<u64> {
        self.parts
            .iter()
            .try_fold(0u64, |acc, p| acc.checked_add(p.bytes?))
    }
    /// The largest part (an overflowing one first).
    pub fn largest(&self) -> Option<&Part> {
        self.parts
            .iter()
            .max_by_key(|p| p.bytes.map_or(u128::MAX, u128::from))
    }
    /// Refuses the estimate (an input error, exit code 2) when it exceeds
    /// `available` bytes, naming the flag of its largest part and the bytes.
    pub fn check_against(&self, available: u64) -> Result<()> {
        let total = self.total();
        if total.is_some_and(|t| t <= available) {
            return Ok(());
        }
        let Some(big) = self.largest() else {
            return Ok(());
        };
        let need = match total {
            Some(t) => format!("{t} bytes ({})", human(t)),
            None => "more than 2^64 bytes".to_string(),
        };
        Err(Error::input(format!(
            "{} {}: needs {need} of memory, {available} bytes ({}) are available; \
             give a smaller {}",
            big.flag,
            big.value,
            human(available),
            big.flag
        )))
    }
    /// [`Estimate::check_against`] the memory this machine has available.
    pub fn check(&self) -> Result<()> {
        self.check_against(available_memory())
    }
}

/// Bytes as a person reads them (binary units, three significant digits).
pub fn human(bytes: u64) -> String {
    const UNITS: [&str; 7] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut x = bytes as f64;
    let mut u = 0;
    while x >= 1024.0 && u + 1 < UNITS.len() {
        x /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} B")
    } else {
        format!("{x:.3} {}", UNITS[u])
    }
}

/// Bytes of host memory available to this process (see the module doc).
pub fn available_memory() -> u64 {
    let cap = isize::MAX as u64;
    let meminfo = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| meminfo_available(&t));
    let cgroup = cgroup_left();
    [meminfo, cgroup].into_iter().flatten().fold(cap, u64::min)
}

/// `MemAvailable` of a `/proc/meminfo` text, in bytes.
pub fn meminfo_available(text: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let mut it = line.split_whitespace().skip(1);
    let n: u64 = it.next()?.parse().ok()?;
    match it.next() {
        Some("kB") => n.checked_mul(1024),
        None => Some(n),
        Some(_) => None,
    }
}

/// What a cgroup (v2) memory limit leaves, where there is one.
fn cgroup_left() -> Option<u64> {
    let read = |f: &str| std::fs::read_to_string(format!("/sys/fs/cgroup/{f}")).ok();
    let max: u64 = read("memory.max")?.trim().parse().ok()?;
    let used: u64 = read("memory.current")
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(0);
    Some(max.saturating_sub(used))
}

/// The host memory of a RADIUM run (Algorithm 5.2.1): `designs` chains of
/// dimension `dim_design` and `failures` of dimension `dim_exogenous`, a test
/// set of `test_size` and `confirm` further draws, `rounds` round records and,
/// with `host_matrix`, one phase's cost matrix with gradients.
pub struct RunShape {
    /// Rounds N.
    pub rounds: usize,
    /// Design population n.
    pub designs: usize,
    /// Failure population m.
    pub failures: usize,
    /// dim θ.
    pub dim_design: usize,
    /// dim φ.
    pub dim_exogenous: usize,
    /// Size of the fixed test set.
    pub test_size: usize,
    /// Further prior draws to confirm the chosen design on.
    pub confirm: usize,
    /// Whether the engine forms the n × m cost matrix on the host.
    pub host_matrix: bool,
}

impl RunShape {
    /// The estimate of a run of this shape; `flags` names the flags in the
    /// order rounds, designs, failures, test size, confirm.
    pub fn estimate(&self, flags: [&str; 5]) -> Estimate {
        let u = |x: usize| x as u64;
        // A chain holds its state, its gradient and its log-density.
        let chain = |dim: usize| (2 * u(dim)).saturating_add(1);
        let mut e = Estimate::new()
            .part(flags[0], self.rounds, &[u(self.rounds), ROUND_RECORD])
            .part(
                flags[1],
                self.designs,
                &[u(self.designs), chain(self.dim_design), F64],
            )
            .part(
                flags[2],
                self.failures,
                &[u(self.failures), chain(self.dim_exogenous), F64],
            )
            .part(
                flags[3],
                self.test_size,
                &[u(self.test_size), u(self.dim_exogenous).max(1), F64],
            )
            .part(
                flags[4],
                self.confirm,
                &[u(self.confirm), u(self.dim_exogenous).max(1), F64],
            );
        if self.host_matrix {
            let dim = self.dim_design.max(self.dim_exogenous);
            e = e.part(
                &format!("{} × {}", flags[1], flags[2]),
                format!("{}×{}", self.designs, self.failures),
                &[u(self.designs), u(self.failures), u(dim) + 1, F64],
            );
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_past_u64_are_none_not_wrapped() {
        assert_eq!(product(&[3, 4, 8]), Some(96));
        assert_eq!(product(&[u64::MAX, 2]), None);
        let e = Estimate::new()
            .part("--a", 1, &[u64::MAX])
            .part("--b", 1, &[1]);
        assert_eq!(e.total(), None);
    }

    #[test]
    fn a_count_that_cannot_fit_names_its_flag_and_bytes() {
        let e = Estimate::new()
            .part("--rounds", 100_000_000_000u64, &[100_000_000_000, 1024])
            .part("--failures", 10, &[10, 8]);
        let err = e.check_against(1 << 30).unwrap_err();
        assert_eq!(err.exit_code(), 2);
        let msg = err.to_string();
        assert!(msg.starts_with("--rounds 100000000000:"), "{msg}");
        assert!(msg.contains("102400000000080 bytes"), "{msg}");
        assert!(e.check_against(u64::MAX).is_ok());
        let over = Estimate::new().part("--count", "huge", &[u64::MAX, 8]);
        let msg = over.check_against(u64::MAX).unwrap_err().to_string();
        assert!(msg.contains("more than 2^64 bytes"), "{msg}");
    }

    #[test]
    fn meminfo_is_read_in_bytes() {
        let t = "MemTotal:       16318412 kB\nMemAvailable:    8000000 kB\n";
        assert_eq!(meminfo_available(t), Some(8_192_000_000));
        assert_eq!(meminfo_available("MemTotal: 1 kB\n"), None);
        assert!(available_memory() > 0);
    }

    #[test]
    fn a_run_estimate_grows_with_each_count() {
        let shape = RunShape {
            rounds: 10,
            designs: 4,
            failures: 6,
            dim_design: 3,
            dim_exogenous: 2,
            test_size: 100,
            confirm: 0,
            host_matrix: true,
        };
        let flags = [
            "--rounds",
            "--designs",
            "--failures",
            "test_size",
            "--confirm",
        ];
        let e = shape.estimate(flags);
        // 10·1024 + 4·7·8 + 6·5·8 + 100·2·8 + 0 + 4·6·4·8
        assert_eq!(e.total(), Some(10_240 + 224 + 240 + 1_600 + 768));
        let big = RunShape {
            rounds: 100_000_000_000,
            ..shape
        };
        assert_eq!(big.estimate(flags).largest().unwrap().flag, "--rounds");
    }
}
