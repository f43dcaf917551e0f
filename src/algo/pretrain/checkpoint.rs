//! The pre-training checkpoint: θ, Adam's moments and step count, the
//! epochs done with their losses, θ at the start of every DAgger round, and
//! the configuration that made them, in one file written atomically (a
//! temporary sibling renamed over the old file), so that a run killed at
//! any instant leaves the previous checkpoint or the new one.
//!
//! Layout: the line `failmode-pretrain 1`, the length of a JSON header as 8
//! little-endian bytes, the header (configuration, counts, the losses as
//! the bits of their IEEE-754 values), then θ, m, v and the round weights
//! as little-endian `f64`. Every value survives bit for bit.

use super::fit::Adam;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The first line of a checkpoint file.
pub const MAGIC: &[u8] = b"failmode-pretrain 1\n";
/// A run folder's checkpoint file name.
pub const FILE_NAME: &str = "checkpoint.bin";

/// Everything a pre-training run needs to continue.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    /// What made the run (target, seed, schedule, …), compared on resume.
    pub config: serde_json::Value,
    /// The weights.
    pub theta: Vec<f64>,
    /// Adam's state.
    pub adam: Adam,
    /// The current round.
    pub round: usize,
    /// Global epochs done.
    pub epochs_done: usize,
    /// The mean minibatch loss of every epoch done.
    pub losses: Vec<f64>,
    /// θ at the start of rounds 1, 2, … (the weights DAgger rolled out).
    pub round_thetas: Vec<Vec<f64>>,
    /// Seconds spent fitting, over every invocation of the run (the first and each --resume).
    pub seconds: f64,
}

#[derive(Serialize, Deserialize)]
struct Header {
    config: serde_json::Value,
    dim: usize,
    adam_steps: u64,
    round: usize,
    epochs_done: usize,
    loss_bits: Vec<u64>,
    rounds_kept: usize,
    seconds_bits: u64,
}

impl State {
    /// A fresh run at `theta`.
    pub fn new(config: serde_json::Value, theta: Vec<f64>) -> State {
        let d = theta.len();
        State {
            config,
            theta,
            adam: Adam::new(d),
            round: 0,
            epochs_done: 0,
            losses: Vec::new(),
            round_thetas: Vec::new(),
            seconds: 0.0,
        }
    }

    /// The last epoch's loss (NaN before the first epoch).
    pub fn last_loss(&self) -> f64 {
        self.losses.last().copied().unwrap_or(f64::NAN)
    }

    /// The file's bytes.
    pub fn encode(&self) -> Vec<u8> {
        let h = Header {
            config: self.config.clone(),
            dim: self.theta.len(),
            adam_steps: self.adam.t,
            round: self.round,
            epochs_done: self.epochs_done,
            loss_bits: self.losses.iter().map(|l| l.to_bits()).collect(),
            rounds_kept: self.round_thetas.len(),
            seconds_bits: self.seconds.to_bits(),
        };
        let json = serde_json::to_vec(&h).expect("a header serialises");
        let mut out = MAGIC.to_vec();
        out.extend((json.len() as u64).to_le_bytes());
        out.extend(json);
        let arrays = [&self.theta, &self.adam.m, &self.adam.v];
        for a in arrays.into_iter().chain(self.round_thetas.iter()) {
            for x in a.iter() {
                out.extend(x.to_le_bytes());
            }
        }
        out
    }

    /// Parses the file's bytes; `what` names the file in errors.
    pub fn decode(bytes: &[u8], what: &str) -> Result<State> {
        let bad =
            |why: &str| Error::input(format!("{what}: not a pre-training checkpoint ({why})"));
        let rest = bytes
            .strip_prefix(MAGIC)
            .ok_or_else(|| bad("no header line"))?;
        if rest.len() < 8 {
            return Err(bad("truncated"));
        }
        let n = u64::from_le_bytes(rest[..8].try_into().expect("8 bytes")) as usize;
        let rest = &rest[8..];
        if rest.len() < n {
            return Err(bad("truncated header"));
        }
        let h: Header = serde_json::from_slice(&rest[..n]).map_err(|e| bad(&e.to_string()))?;
        let body = &rest[n..];
        let arrays = 3 + h.rounds_kept;
        if body.len() != arrays * h.dim * 8 {
            return Err(bad(&format!(
                "{} bytes of weights, expected {}",
                body.len(),
                arrays * h.dim * 8
            )));
        }
        let mut vs: Vec<Vec<f64>> = body
            .chunks_exact(h.dim * 8)
            .map(|c| {
                c.chunks_exact(8)
                    .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
                    .collect()
            })
            .collect();
        let round_thetas = vs.split_off(3);
        let v = vs.pop().expect("v");
        let m = vs.pop().expect("m");
        let theta = vs.pop().expect("θ");
        Ok(State {
            config: h.config,
            theta,
            adam: Adam {
                m,
                v,
                t: h.adam_steps,
            },
            round: h.round,
            epochs_done: h.epochs_done,
            losses: h.loss_bits.into_iter().map(f64::from_bits).collect(),
            round_thetas,
            seconds: f64::from_bits(h.seconds_bits),
        })
    }

    /// Reads a checkpoint file.
    pub fn load(path: &Path) -> Result<State> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        State::decode(&bytes, &path.display().to_string())
    }

    /// Writes the checkpoint to `path` atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        write_atomic(path, &self.encode())
    }

    /// Checks that this checkpoint was made by a run configured as `now`;
    /// the error names the first entry that differs.
    pub fn fits(&self, now: &serde_json::Value) -> Result<()> {
        if let (Some(a), Some(b)) = (now.as_object(), self.config.as_object()) {
            for (k, v) in a {
                let then = b.get(k).cloned().unwrap_or(serde_json::Value::Null);
                if &then != v {
                    return Err(Error::input(format!(
                        "--resume: the checkpoint was made with {k} = {then}, this command has {k} = {v}"
                    )));
                }
            }
            return Ok(());
        }
        if now != &self.config {
            return Err(Error::input(
                "--resume: the checkpoint's configuration differs",
            ));
        }
        Ok(())
    }
}

/// Writes `bytes` to `path` through a temporary sibling, flushed, renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let tmp = crate::algo::checkpoint::temp_path(path);
    let res = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_bit_for_bit() {
        let mut s = State::new(
            serde_json::json!({"seed": 3}),
            vec![0.1, -0.0, f64::MIN_POSITIVE],
        );
        s.adam.m = vec![1.0, 2.0, 3.0];
        s.adam.t = 7;
        s.losses = vec![0.5, 1.0 / 3.0];
        s.round_thetas = vec![vec![4.0, 5.0, 6.0]];
        s.epochs_done = 2;
        s.seconds = 1.25;
        let back = State::decode(&s.encode(), "x").unwrap();
        assert_eq!(back.encode(), s.encode());
        assert_eq!(back.round_thetas, s.round_thetas);
        assert!(State::decode(&s.encode()[..40], "x").is_err());
        let e = back
            .fits(&serde_json::json!({"seed": 4}))
            .unwrap_err()
            .to_string();
        assert!(e.contains("seed"), "{e}");
    }
}
