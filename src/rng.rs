//! Counter-based random numbers: Philox 4x32-10 (Salmon et al., SC'11), keyed so
//! that every draw of a run is a pure function of its coordinates.
//!
//! # Specification (what a WGSL kernel must reproduce bit for bit)
//!
//! * Key `k = (k0, k1)` = (low, high) 32 bits of the run's 64-bit seed.
//! * Counter `c = (c0, c1, c2, c3)` = (chain, step, stream, block), all `u32`.
//! * Ten rounds. Each round, with `M0 = 0xD2511F53`, `M1 = 0xCD9E8D57`:
//!   `(hi0, lo0) = M0 · c0`, `(hi1, lo1) = M1 · c2` (64-bit products split into
//!   high and low 32 bits), then `c ← (hi1 ⊕ c1 ⊕ k0, lo1, hi0 ⊕ c3 ⊕ k1, lo0)`.
//!   Between rounds the key is bumped: `k0 += 0x9E3779B9`, `k1 += 0xBB67AE85`
//!   (wrapping). The output is the final counter, four `u32`.
//! * Uniform from a `u32` x: `u = (x + 0.5) / 2³²`, in (0, 1), never 0 or 1.
//! * Normals by Box–Muller from consecutive words (a, b) of one block:
//!   `r = √(−2 ln u(a))`, `z₀ = r cos(2π u(b))`, `z₁ = r sin(2π u(b))`. A block
//!   gives 4 words, so 2 normals; a vector of n normals for (chain, step,
//!   stream) uses blocks 0, 1, …, ⌈n/2⌉ − 1 in order.
//!
//! Streams separate the purposes of draws (see [`Stream`]), chains the members
//! of a population, steps the time. Nothing depends on how work is spread over
//! threads.

/// Philox multiplier for word 0.
pub const PHILOX_M0: u32 = 0xD251_1F53;
/// Philox multiplier for word 2.
pub const PHILOX_M1: u32 = 0xCD9E_8D57;
/// Key bump (golden ratio).
pub const PHILOX_W0: u32 = 0x9E37_79B9;
/// Key bump (√3 − 1).
pub const PHILOX_W1: u32 = 0xBB67_AE85;

/// One Philox 4x32-10 block: 4 words from a counter and a key.
#[inline]
pub fn philox4x32_10(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut c = counter;
    let mut k = key;
    for round in 0..10 {
        if round > 0 {
            k[0] = k[0].wrapping_add(PHILOX_W0);
            k[1] = k[1].wrapping_add(PHILOX_W1);
        }
        let p0 = (PHILOX_M0 as u64) * (c[0] as u64);
        let p1 = (PHILOX_M1 as u64) * (c[2] as u64);
        let (hi0, lo0) = ((p0 >> 32) as u32, p0 as u32);
        let (hi1, lo1) = ((p1 >> 32) as u32, p1 as u32);
        c = [hi1 ^ c[1] ^ k[0], lo1, hi0 ^ c[3] ^ k[1], lo0];
    }
    c
}

/// Uniform in (0, 1) from one word: (x + 0.5)/2³².
#[inline]
pub fn uniform_from_u32(x: u32) -> f64 {
    (x as f64 + 0.5) * (1.0 / 4_294_967_296.0)
}

/// Two standard normals from two words by Box–Muller.
#[inline]
pub fn box_muller(a: u32, b: u32) -> (f64, f64) {
    let r = (-2.0 * uniform_from_u32(a).ln()).sqrt();
    let t = std::f64::consts::TAU * uniform_from_u32(b);
    (r * t.cos(), r * t.sin())
}

/// The purpose of a draw; the stream word of the counter.
///
/// Populations are told apart by the stream too, so the design chain 3 and the
/// failure chain 3 never share draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Stream {
    /// Initial design population drawn from the design prior.
    InitDesign = 1,
    /// Initial failure population drawn from the exogenous prior.
    InitExogenous = 2,
    /// Proposal noise of design chains.
    ProposeDesign = 3,
    /// Proposal noise of failure chains.
    ProposeExogenous = 4,
    /// Accept/reject uniforms of design chains.
    AcceptDesign = 5,
    /// Accept/reject uniforms of failure chains.
    AcceptExogenous = 6,
    /// The fixed test set of exogenous samples.
    TestSet = 7,
    /// Free-standing prior samples (`sample-prior`, stress tests).
    Prior = 8,
    /// Score-function perturbations of baselines.
    Perturb = 9,
    /// Anything else a caller needs, offset by its own index.
    Other = 16,
}

/// A random source for one (seed, chain, step, stream) coordinate.
#[derive(Clone, Copy, Debug)]
pub struct Philox {
    key: [u32; 2],
    chain: u32,
    step: u32,
    stream: u32,
}

impl Philox {
    /// The generator for a coordinate of a run seeded with `seed`.
    pub fn new(seed: u64, chain: u32, step: u32, stream: u32) -> Self {
        Philox {
            key: [seed as u32, (seed >> 32) as u32],
            chain,
            step,
            stream,
        }
    }
    /// Shorthand with a [`Stream`].
    pub fn at(seed: u64, chain: usize, step: usize, stream: Stream) -> Self {
        Self::new(seed, chain as u32, step as u32, stream as u32)
    }
    /// Block `block` of this coordinate: four words.
    #[inline]
    pub fn block(&self, block: u32) -> [u32; 4] {
        philox4x32_10([self.chain, self.step, self.stream, block], self.key)
    }
    /// Uniform in (0, 1): word 0 of block 0.
    pub fn uniform(&self) -> f64 {
        uniform_from_u32(self.block(0)[0])
    }
    /// Fills `out` with uniforms: words of blocks 0, 1, … in order.
    pub fn uniforms(&self, out: &mut [f64]) {
        for (b, chunk) in out.chunks_mut(4).enumerate() {
            let w = self.block(b as u32);
            for (o, &x) in chunk.iter_mut().zip(w.iter()) {
                *o = uniform_from_u32(x);
            }
        }
    }
    /// Fills `out` with standard normals: 2 per block (words 0, 1 of each block).
    pub fn normals(&self, out: &mut [f64]) {
        for (b, chunk) in out.chunks_mut(2).enumerate() {
            let w = self.block(b as u32);
            let (z0, z1) = box_muller(w[0], w[1]);
            chunk[0] = z0;
            if chunk.len() > 1 {
                chunk[1] = z1;
            }
        }
    }
    /// A sequential stream of words starting at block 0, for draws of unknown
    /// count (rejection sampling).
    pub fn sequence(&self) -> PhiloxSeq {
        PhiloxSeq {
            key: *self,
            block: 0,
            buf: [0; 4],
            pos: 4,
        }
    }
}

/// Sequential words from consecutive Philox blocks of one coordinate.
#[derive(Clone, Debug)]
pub struct PhiloxSeq {
    key: Philox,
    block: u32,
    buf: [u32; 4],
    pos: usize,
}

impl PhiloxSeq {
    /// The next 32-bit word.
    pub fn next_u32(&mut self) -> u32 {
        if self.pos == 4 {
            self.buf = self.key.block(self.block);
            self.block = self.block.wrapping_add(1);
            self.pos = 0;
        }
        let x = self.buf[self.pos];
        self.pos += 1;
        x
    }
    /// The next uniform in (0, 1).
    pub fn uniform(&mut self) -> f64 {
        uniform_from_u32(self.next_u32())
    }
    /// The next standard normal (one Box–Muller pair per call; the sine half is dropped).
    pub fn normal(&mut self) -> f64 {
        let a = self.next_u32();
        let b = self.next_u32();
        box_muller(a, b).0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Known-answer vectors of the Random123 distribution (kat_vectors, philox4x32_10).
    #[test]
    fn philox_known_answers() {
        assert_eq!(
            philox4x32_10([0, 0, 0, 0], [0, 0]),
            [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]
        );
        assert_eq!(
            philox4x32_10([u32::MAX; 4], [u32::MAX; 2]),
            [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd]
        );
        assert_eq!(
            philox4x32_10(
                [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
                [0xa4093822, 0x299f31d0]
            ),
            [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1]
        );
    }

    #[test]
    fn uniforms_are_open_interval_and_normals_standard() {
        let g = Philox::new(42, 0, 0, 0);
        let mut z = vec![0.0; 200_000];
        g.normals(&mut z);
        let n = z.len() as f64;
        let mean = z.iter().sum::<f64>() / n;
        let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        // Standard errors: mean 1/√n ≈ 0.0022, variance √(2/n) ≈ 0.0032; 5σ bounds.
        assert!(mean.abs() < 5.0 / n.sqrt(), "mean {mean}");
        assert!((var - 1.0).abs() < 5.0 * (2.0 / n).sqrt(), "var {var}");
        assert!(uniform_from_u32(0) > 0.0 && uniform_from_u32(u32::MAX) < 1.0);
    }
}
