//! A policy's trained weights θ₀ on disk: little-endian `f32` values in θ
//! order (the order of the network's [`Layout`](super::Layout)), one file
//! per network under `data/policies/` of the repository, named
//! `<network>.theta0.f32`.
//!
//! Vision systems start their design population at θ₀ (thesis §5.3: the
//! pre-trained policy is the initial design); `failmode pretrain` writes
//! these files. A file of the wrong length is refused with its path and both
//! lengths, never truncated or padded.

use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// Where the committed weights of `network` live: `data/policies/` of the
/// source tree the binary was built from.
pub fn policy_path(network: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data/policies")
        .join(format!("{network}.theta0.f32"))
}

/// θ as the bytes of the file format: each value rounded to `f32`,
/// little-endian, in order.
pub fn encode(theta: &[f64]) -> Vec<u8> {
    theta
        .iter()
        .flat_map(|&x| (x as f32).to_le_bytes())
        .collect()
}

/// Parses the file format; `what` names the source in errors.
pub fn decode(bytes: &[u8], expected_len: usize, what: &str) -> Result<Vec<f64>> {
    if bytes.len() != 4 * expected_len {
        return Err(Error::Input(format!(
            "{what}: {} bytes, but the network has {expected_len} weights ({} bytes of f32)",
            bytes.len(),
            4 * expected_len
        )));
    }
    let theta: Vec<f64> = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")) as f64)
        .collect();
    if let Some(k) = theta.iter().position(|x| !x.is_finite()) {
        return Err(Error::Input(format!("{what}: weight {k} is not finite")));
    }
    Ok(theta)
}

/// Reads θ from `path`, which must hold exactly `expected_len` finite
/// weights.
pub fn read_theta(path: &Path, expected_len: usize) -> Result<Vec<f64>> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    decode(&bytes, expected_len, &path.display().to_string())
}

/// θ₀ of `network` from the committed file if it exists (`Some`), or `None`
/// when the repository has no trained weights for it; a file that exists
/// but is malformed is an error.
pub fn committed_theta0(network: &str, expected_len: usize) -> Result<Option<Vec<f64>>> {
    let path = policy_path(network);
    if !path.exists() {
        return Ok(None);
    }
    read_theta(&path, expected_len).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_through_f32() {
        let theta = vec![0.5, -1.25, 3.0e-3, 7.0];
        let back = decode(&encode(&theta), 4, "x").unwrap();
        for (a, b) in theta.iter().zip(&back) {
            assert_eq!(*b, *a as f32 as f64);
        }
    }

    #[test]
    fn refuses_wrong_length_and_non_finite() {
        let e = decode(&[0u8; 12], 4, "w.f32").unwrap_err().to_string();
        assert!(e.contains("w.f32") && e.contains("12 bytes") && e.contains("4 weights"));
        let e = decode(&f32::NAN.to_le_bytes(), 1, "w")
            .unwrap_err()
            .to_string();
        assert!(e.contains("weight 0"));
    }
}
