//! A minimal PNG writer (8-bit grey or RGB, no filtering, zlib stream of
//! stored deflate blocks), enough to look at what a camera sees, and the
//! conversions of a frame's channels to 8-bit pixels.

use super::image::{DEPTH, Image};
use crate::ad::Real;

/// CRC-32 (IEEE, reflected, polynomial 0xEDB88320) of `bytes`, as PNG chunks use.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Adler-32 of `bytes`, the zlib stream's checksum.
pub fn adler32(bytes: &[u8]) -> u32 {
    let (mut a, mut b) = (1u32, 0u32);
    for &x in bytes {
        a = (a + x as u32) % 65521;
        b = (b + a) % 65521;
    }
    (b << 16) | a
}

/// A zlib stream holding `data` in stored (uncompressed) deflate blocks.
fn zlib_stored(data: &[u8]) -> Vec<u8> {
    let mut out = vec![0x78, 0x01];
    let mut chunks = data.chunks(65535).peekable();
    if chunks.peek().is_none() {
        out.extend_from_slice(&[1, 0, 0, 0xFF, 0xFF]);
    }
    while let Some(c) = chunks.next() {
        let last = chunks.peek().is_none();
        out.push(last as u8);
        let n = c.len() as u16;
        out.extend_from_slice(&n.to_le_bytes());
        out.extend_from_slice(&(!n).to_le_bytes());
        out.extend_from_slice(c);
    }
    out.extend_from_slice(&adler32(data).to_be_bytes());
    out
}

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], body: &[u8]) {
    out.extend_from_slice(&(body.len() as u32).to_be_bytes());
    let start = out.len();
    out.extend_from_slice(kind);
    out.extend_from_slice(body);
    let crc = crc32(&out[start..]);
    out.extend_from_slice(&crc.to_be_bytes());
}

/// Encodes `width` × `height` 8-bit pixels of `channels` (1: grey, 3: RGB)
/// samples each, row-major, as a PNG file.
pub fn encode(width: usize, height: usize, channels: usize, pixels: &[u8]) -> Vec<u8> {
    assert!(channels == 1 || channels == 3, "grey or RGB");
    assert_eq!(pixels.len(), width * height * channels, "pixel count");
    let mut raw = Vec::with_capacity(height * (1 + width * channels));
    for row in pixels.chunks(width * channels) {
        raw.push(0); // filter: none
        raw.extend_from_slice(row);
    }
    let mut out = vec![0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
    let mut ihdr = Vec::with_capacity(13);
    ihdr.extend_from_slice(&(width as u32).to_be_bytes());
    ihdr.extend_from_slice(&(height as u32).to_be_bytes());
    let colour_type = if channels == 1 { 0 } else { 2 };
    ihdr.extend_from_slice(&[8, colour_type, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &zlib_stored(&raw));
    chunk(&mut out, b"IEND", &[]);
    out
}

/// `x` in [0, 1] to a byte (clipped, rounded).
fn byte(x: f64) -> u8 {
    (x.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// The depth channel as grey bytes: near is bright, 0 (a miss or beyond
/// `z_max`) is black, z_max is darkest grey.
pub fn depth_bytes<R: Real>(img: &Image<R>, z_max: f64) -> Vec<u8> {
    img.channel(DEPTH)
        .iter()
        .map(|d| {
            let d = d.value();
            if d <= 0.0 {
                0
            } else {
                byte(1.0 - 0.9 * d / z_max)
            }
        })
        .collect()
}

/// The colour channels as interleaved RGB bytes, row-major.
pub fn rgb_bytes<R: Real>(img: &Image<R>) -> Vec<u8> {
    let n = img.height * img.width;
    let mut out = Vec::with_capacity(3 * n);
    for k in 0..n {
        for c in 1..4 {
            out.push(byte(img.data[c * n + k].value()));
        }
    }
    out
}
