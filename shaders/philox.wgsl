// Philox 4x32-10 (Salmon et al., SC'11), bit-identical to src/rng.rs.
//
// Shared piece: the host concatenates it in front of the kernels that draw.
// Counter (chain, step, stream, block), key (seed low, seed high). WGSL has
// no 64-bit integers, so the 32x32 -> 64 products are assembled from 16-bit
// halves.

const PHILOX_M0: u32 = 0xD2511F53u;
const PHILOX_M1: u32 = 0xCD9E8D57u;
const PHILOX_W0: u32 = 0x9E3779B9u;
const PHILOX_W1: u32 = 0xBB67AE85u;

// High 32 bits of the 64-bit product a*b (the low half is the wrapping a*b).
fn mulhi32(a: u32, b: u32) -> u32 {
    let a0 = a & 0xFFFFu;
    let a1 = a >> 16u;
    let b0 = b & 0xFFFFu;
    let b1 = b >> 16u;
    let p00 = a0 * b0;
    let p01 = a0 * b1;
    let p10 = a1 * b0;
    let p11 = a1 * b1;
    // Carry out of the low word: bits 16..47 of the middle sum.
    let mid = (p00 >> 16u) + (p01 & 0xFFFFu) + (p10 & 0xFFFFu);
    return p11 + (p01 >> 16u) + (p10 >> 16u) + (mid >> 16u);
}

fn philox4x32_10(counter: vec4<u32>, key: vec2<u32>) -> vec4<u32> {
    var c = counter;
    var k = key;
    for (var round = 0u; round < 10u; round++) {
        if (round > 0u) {
            k.x = k.x + PHILOX_W0;
            k.y = k.y + PHILOX_W1;
        }
        let hi0 = mulhi32(PHILOX_M0, c.x);
        let lo0 = PHILOX_M0 * c.x;
        let hi1 = mulhi32(PHILOX_M1, c.z);
        let lo1 = PHILOX_M1 * c.z;
        c = vec4<u32>(hi1 ^ c.y ^ k.x, lo1, hi0 ^ c.w ^ k.y, lo0);
    }
    return c;
}

// 2^-32
const TWO_M32: f32 = 2.3283064365386963e-10;

// Uniform (x + 0.5) / 2^32 rounded to f32 (may round up to 1.0 for the top
// 128 words; the CPU's f64 value is then 1 - O(1e-10)).
fn philox_uniform(x: u32) -> f32 {
    return (f32(x) + 0.5) * TWO_M32;
}

// ln((x + 0.5) / 2^32) accurate to f32 rounding over the whole range: for the
// upper half the complement v = 1 - u is formed from ~x exactly and ln(1 - v)
// is taken by its series where 1 - v would lose digits.
fn philox_ln_uniform(x: u32) -> f32 {
    if (x < 0x80000000u) {
        return log((f32(x) + 0.5) * TWO_M32);
    }
    let v = (f32(~x) + 0.5) * TWO_M32;
    if (v < 0.0625) {
        // -(v + v^2/2 + ... + v^8/8); the next term is below 3e-11 relative.
        let s = 1.0 + v * (0.5 + v * (0.33333334 + v * (0.25 + v * (0.2
            + v * (0.16666667 + v * (0.14285715 + v * 0.125))))));
        return -v * s;
    }
    return log(1.0 - v);
}

// Two standard normals by Box-Muller from words (a, b), as src/rng.rs:
// r = sqrt(-2 ln u(a)), angle 2 pi u(b). The angle is taken as
// 2 pi (u(b) - 1/2) + pi, with u(b) - 1/2 formed exactly from the integer, so
// cos and sin see arguments in (-pi, pi).
fn philox_box_muller(a: u32, b: u32) -> vec2<f32> {
    let r = sqrt(-2.0 * philox_ln_uniform(a));
    let s = (f32(bitcast<i32>(b ^ 0x80000000u)) + 0.5) * TWO_M32;
    let t = 6.2831855 * s;
    return vec2<f32>(-r * cos(t), -r * sin(t));
}

// The key of a 64-bit seed given as (low, high) words.
fn philox_block(seed: vec2<u32>, chain: u32, step: u32, stream: u32, block: u32) -> vec4<u32> {
    return philox4x32_10(vec4<u32>(chain, step, stream, block), seed);
}
