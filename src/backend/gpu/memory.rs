//! Device memory a GPU run needs, as a formula of the population sizes, and
//! its check against the adapter's limits before anything is allocated.
//!
//! With P own members of dimension d, n counterpart members of dimension d'
//! whose R' robots have paths of LEN samples, all values `f32` (4 bytes):
//!
//! * sampler phase: state 4Pd, ℓ 4P, gradient 4Pd, counts 8P, a 4-byte
//!   truncation flag, prior 16d,
//!   counterpart parameters 4nd', counterpart paths 8nR'·LEN, plus the
//!   read-back copies of state, ℓ, gradient and counts, 4P(2d + 1) + 8P;
//! * cost matrix of n × m pairs with gradients of dimension g: costs 4nm +
//!   gradients 4nmg + own parameters + counterpart parameters and paths, plus
//!   read-back copies of costs and gradients;
//! * power cost matrix ([`power_matrix`]): costs 4nm + gradients 4nmg +
//!   designs 4n·dθ + samples 4m·dφ + network table 4T + the Newton
//!   workspace 4cW (c pairs per chunk, W floats per pair), plus read-back
//!   copies 4nm(1 + g).
//!
//! Formation (no counterpart paths: each pair is rolled out from raw
//! parameters): the sampler phase is the above with R' = 0, 4P(2d + 1) + 8P +
//! 4 + 16d + 4nd′ bytes on the device plus the same read-back; the cost matrix of
//! n designs (dimension d_θ) by m samples (d_φ) is 4nm(1 + g) + 4(n d_θ +
//! m d_φ) plus read-back 4nm(1 + g).
//!
//! Every single buffer must fit `max_storage_buffer_binding_size` and
//! `max_buffer_size`; a run that does not is refused with the figures.

use crate::error::{GpuError, Result};

/// The buffers of one GPU job: (name, bytes).
#[derive(Clone, Debug, Default)]
pub struct Footprint {
    /// Each buffer the job allocates.
    pub buffers: Vec<(&'static str, u64)>,
    /// Bytes of read-back (staging) copies.
    pub staging: u64,
}

impl Footprint {
    /// Total device bytes, staging included.
    pub fn total(&self) -> u64 {
        self.buffers.iter().map(|b| b.1).sum::<u64>() + self.staging
    }
    /// Refuses the job when a buffer exceeds the limits, naming it.
    pub fn check(&self, limits: &wgpu::Limits, what: &str) -> Result<()> {
        let cap = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        for (name, b) in &self.buffers {
            if *b > cap {
                return Err(GpuError::DeviceMemory {
                    job: what.to_string(),
                    buffer: name,
                    need: *b,
                    limit: cap,
                    total: self.total(),
                }
                .into());
            }
        }
        Ok(())
    }
}

/// The footprint of one sampler phase (formula in the module doc).
pub fn sampler(
    p: usize,
    d: usize,
    n: usize,
    d_other: usize,
    r_other: usize,
    len: usize,
) -> Footprint {
    let (p, d, n, d_other, r_other, len) = (
        p as u64,
        d as u64,
        n as u64,
        d_other as u64,
        r_other as u64,
        len as u64,
    );
    Footprint {
        buffers: vec![
            ("state", 4 * p * d),
            ("log-density", 4 * p),
            ("gradient", 4 * p * d),
            ("counts", 8 * p),
            ("truncation flag", 4),
            ("prior", 16 * d),
            ("counterpart", 4 * n * d_other),
            ("counterpart paths", 8 * n * r_other * len),
        ],
        staging: 4 * p * (2 * d + 1) + 8 * p,
    }
}

/// The footprint of an n × m cost matrix with gradients of dimension `g`
/// (own members `own` of dimension `d_own`, counterpart members `other`).
#[allow(clippy::too_many_arguments)]
pub fn matrix(
    n: usize,
    m: usize,
    g: usize,
    own: usize,
    d_own: usize,
    other: usize,
    d_other: usize,
    r_other: usize,
    len: usize,
) -> Footprint {
    cost_matrix(
        n,
        m,
        g,
        [
            ("own parameters", 4 * (own * d_own) as u64),
            ("counterpart", 4 * (other * d_other) as u64),
            ("counterpart paths", 8 * (other * r_other * len) as u64),
        ],
    )
}

/// The footprint of an n × m power cost matrix with gradients of dimension
/// `g` (design dimension `d_t`, exogenous `d_p`), run in chunks of `chunk`
/// pairs that share a workspace of `w` floats per pair, with a network table
/// of `table` words.
#[allow(clippy::too_many_arguments)]
pub fn power_matrix(
    n: usize,
    m: usize,
    g: usize,
    d_t: usize,
    d_p: usize,
    chunk: usize,
    w: usize,
    table: usize,
) -> Footprint {
    cost_matrix(
        n,
        m,
        g,
        [
            ("designs", 4 * (n * d_t) as u64),
            ("samples", 4 * (m * d_p) as u64),
            ("network table", 4 * table as u64),
            ("Newton workspace", 4 * (chunk * w) as u64),
        ],
    )
}

/// The footprint of an n × m cost matrix with gradients of dimension `g`:
/// its costs and gradients, both read back, then the system's `inputs`.
fn cost_matrix<const K: usize>(
    n: usize,
    m: usize,
    g: usize,
    inputs: [(&'static str, u64); K],
) -> Footprint {
    let pairs = (n * m) as u64;
    let g = g as u64;
    let mut buffers = vec![("cost", 4 * pairs), ("gradient", 4 * pairs * g)];
    buffers.extend(inputs);
    Footprint {
        buffers,
        staging: 4 * pairs * (1 + g),
    }
}

/// The footprint of one formation sampler phase: P chains of dimension d
/// against n counterpart members of dimension d′, no paths.
pub fn formation_sampler(p: usize, d: usize, n: usize, d_other: usize) -> Footprint {
    let mut f = sampler(p, d, n, d_other, 0, 0);
    f.buffers.retain(|b| b.0 != "counterpart paths");
    f
}

/// The footprint of a formation n × m cost matrix with gradients of
/// dimension `g` (designs of dimension `d_theta`, samples of `d_phi`), with
/// `state` floats of rollout state per pair kept between windows (0 when
/// the rollout runs in one dispatch).
pub fn formation_matrix(
    n: usize,
    m: usize,
    g: usize,
    d_theta: usize,
    d_phi: usize,
    state: usize,
) -> Footprint {
    let pairs = (n * m) as u64;
    let g = g as u64;
    let mut buffers = vec![
        ("cost", 4 * pairs),
        ("gradient", 4 * pairs * g.max(1)),
        ("designs", 4 * (n * d_theta) as u64),
        ("exogenous", 4 * (m * d_phi) as u64),
    ];
    if state > 0 {
        buffers.push(("rollout state in", 4 * pairs * state as u64));
        buffers.push(("rollout state out", 4 * pairs * state as u64));
    }
    Footprint {
        buffers,
        staging: 4 * pairs * (1 + g),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formula_counts_every_buffer_and_refuses_with_the_figure() {
        // search-3v5 prediction: 65536 hider chains (d = 50) against 10
        // designs (3 seekers, 101 samples): 4·65536·(2·50 + 1) + 8·65536 +
        // 16·50 + 4·10·30 + 8·10·3·101 bytes, plus staging.
        let f = sampler(65536, 50, 10, 30, 3, 101);
        let device = 4 * 65536 * 101 + 8 * 65536 + 4 + 800 + 1200 + 24240;
        assert_eq!(f.total(), device + 4 * 65536 * 101 + 8 * 65536);
        let small = wgpu::Limits {
            max_storage_buffer_binding_size: 1 << 20,
            ..Default::default()
        };
        let err = f.check(&small, "predict").unwrap_err();
        // Typed: a caller can retry with a population that fits.
        match &err {
            crate::Error::Gpu(GpuError::DeviceMemory {
                need, limit, total, ..
            }) => {
                assert_eq!((*need, *limit), (4 * 65536 * 50, 1 << 20));
                assert_eq!(*total, f.total());
            }
            other => panic!("not a DeviceMemory error: {other:?}"),
        }
        let e = err.to_string();
        assert!(e.contains("12.5 MiB") && e.contains("1.0 MiB"), "{e}");
        assert!(f.check(&wgpu::Limits::default(), "predict").is_ok());
    }

    #[test]
    fn formation_formula_counts_every_buffer() {
        // formation-5 prediction: 65536 failure chains (d = 14) against 5
        // designs (d' = 30): 4·65536·(2·14 + 1) + 8·65536 + 16·14 + 4·5·30
        // on the device, plus the read-back 4·65536·29 + 8·65536.
        let f = formation_sampler(65536, 14, 5, 30);
        let device = 4 * 65536 * 29 + 8 * 65536 + 4 + 16 * 14 + 4 * 5 * 30;
        assert_eq!(f.total(), device + 4 * 65536 * 29 + 8 * 65536);
        assert!(f.buffers.iter().all(|b| b.0 != "counterpart paths"));
        // A stress test of 10⁶ samples: costs, failure flags (the gradient
        // buffer of a value-only run), design, samples, and the cost read-back.
        let m = formation_matrix(1, 1_000_000, 0, 30, 14, 0);
        assert_eq!(
            m.total(),
            4_000_000 + 4_000_000 + 120 + 56_000_000 + 4_000_000
        );
        // In windows (llvmpipe), two state buffers of SW floats per pair:
        // formation-5 values only, SW = 4·5 + 4·5·1 + 25 + 5 + 2·1 = 72.
        let w = formation_matrix(1, 1000, 0, 30, 14, 72);
        assert_eq!(
            w.total() - formation_matrix(1, 1000, 0, 30, 14, 0).total(),
            2 * 4 * 1000 * 72
        );
        let small = wgpu::Limits {
            max_storage_buffer_binding_size: 1 << 20,
            ..Default::default()
        };
        let e = m.check(&small, "stress").unwrap_err().to_string();
        assert!(
            e.contains("64.8 MiB") && e.contains("cost buffer alone is 3.8 MiB"),
            "{e}"
        );
    }
}
