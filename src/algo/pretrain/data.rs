//! The training examples of behaviour cloning: network inputs and the
//! labels the network should output, one row per example, aggregated over
//! DAgger rounds (thesis §5.3: the pre-trained policies; the aggregation of
//! DAgger, Ross et al. 2011).
//!
//! Values are kept in `f32`, the precision the fit computes in.

/// Examples: for each network input its values (examples × its length),
/// and the labels (examples × the output's length).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Dataset {
    /// Length of each network input per example.
    pub input_lens: Vec<usize>,
    /// Length of a label.
    pub label_len: usize,
    /// Input i of every example, row-major.
    pub inputs: Vec<Vec<f32>>,
    /// Every label, row-major.
    pub labels: Vec<f32>,
}

impl Dataset {
    /// No examples, for a network with inputs of these lengths and an output
    /// of `label_len` values.
    pub fn new(input_lens: &[usize], label_len: usize) -> Dataset {
        Dataset {
            input_lens: input_lens.to_vec(),
            label_len,
            inputs: vec![Vec::new(); input_lens.len()],
            labels: Vec::new(),
        }
    }

    /// Number of examples.
    pub fn len(&self) -> usize {
        self.labels.len().checked_div(self.label_len).unwrap_or(0)
    }

    /// Whether there are no examples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Adds one example (`inputs[i]` of length `input_lens[i]`).
    pub fn push(&mut self, inputs: &[&[f64]], label: &[f64]) {
        assert_eq!(inputs.len(), self.input_lens.len(), "one slice per input");
        for ((buf, x), &n) in self.inputs.iter_mut().zip(inputs).zip(&self.input_lens) {
            assert_eq!(x.len(), n, "an input's length");
            buf.extend(x.iter().map(|&v| v as f32));
        }
        assert_eq!(label.len(), self.label_len, "a label's length");
        self.labels.extend(label.iter().map(|&v| v as f32));
    }

    /// Appends another round's examples (DAgger's aggregation).
    pub fn append(&mut self, other: &Dataset) {
        assert_eq!(self.input_lens, other.input_lens, "same inputs");
        assert_eq!(self.label_len, other.label_len, "same labels");
        for (a, b) in self.inputs.iter_mut().zip(&other.inputs) {
            a.extend_from_slice(b);
        }
        self.labels.extend_from_slice(&other.labels);
    }

    /// The examples `idx` gathered into one minibatch: inputs and labels,
    /// row-major in the order of `idx`.
    pub fn gather(&self, idx: &[usize]) -> (Vec<Vec<f32>>, Vec<f32>) {
        let inputs = self
            .inputs
            .iter()
            .zip(&self.input_lens)
            .map(|(buf, &n)| {
                let mut out = Vec::with_capacity(idx.len() * n);
                for &k in idx {
                    out.extend_from_slice(&buf[k * n..(k + 1) * n]);
                }
                out
            })
            .collect();
        let l = self.label_len;
        let mut labels = Vec::with_capacity(idx.len() * l);
        for &k in idx {
            labels.extend_from_slice(&self.labels[k * l..(k + 1) * l]);
        }
        (inputs, labels)
    }
}

/// The first line of a dataset file.
pub const MAGIC: &[u8] = b"failmode-examples 1\n";

impl Dataset {
    /// The file's bytes: the line `failmode-examples 1`, then as
    /// little-endian u64 the number of inputs, each input's length, the
    /// label's length and the number of examples, then every input's values
    /// and the labels as little-endian `f32`.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        let mut word = |v: usize| out.extend((v as u64).to_le_bytes());
        word(self.input_lens.len());
        for &n in &self.input_lens {
            word(n);
        }
        word(self.label_len);
        word(self.len());
        for buf in self.inputs.iter().chain(std::iter::once(&self.labels)) {
            for v in buf {
                out.extend(v.to_le_bytes());
            }
        }
        out
    }

    /// Parses [`Dataset::encode`]'s bytes; `None` when they are not a whole
    /// dataset file.
    pub fn decode(bytes: &[u8]) -> Option<Dataset> {
        let mut rest = bytes.strip_prefix(MAGIC)?;
        let mut word = || -> Option<usize> {
            let (w, r) = rest.split_at_checked(8)?;
            rest = r;
            Some(u64::from_le_bytes(w.try_into().ok()?) as usize)
        };
        let k = word()?;
        if k > 64 {
            return None;
        }
        let lens: Vec<usize> = (0..k).map(|_| word()).collect::<Option<_>>()?;
        let label_len = word()?;
        let n = word()?;
        let floats = |len: usize| len.checked_mul(n);
        let mut sizes: Vec<usize> = lens.iter().map(|&l| floats(l)).collect::<Option<_>>()?;
        sizes.push(floats(label_len)?);
        if sizes
            .iter()
            .try_fold(0usize, |a, &b| a.checked_add(b))?
            .checked_mul(4)?
            != rest.len()
        {
            return None;
        }
        let mut arrays = Vec::with_capacity(sizes.len());
        for size in sizes {
            let (a, r) = rest.split_at(size * 4);
            rest = r;
            arrays.push(
                a.chunks_exact(4)
                    .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
                    .collect::<Vec<f32>>(),
            );
        }
        let labels = arrays.pop()?;
        Some(Dataset {
            input_lens: lens,
            label_len,
            inputs: arrays,
            labels,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dataset_file_round_trips() {
        let mut a = Dataset::new(&[2, 1], 2);
        a.push(&[&[1.0, -2.5], &[3.0]], &[4.0, 1e-7]);
        a.push(&[&[5.0, 6.0], &[7.0]], &[8.0, -0.0]);
        let bytes = a.encode();
        assert_eq!(Dataset::decode(&bytes), Some(a.clone()));
        assert_eq!(Dataset::decode(&bytes[..bytes.len() - 1]), None);
        assert_eq!(Dataset::decode(b"nonsense"), None);
    }

    #[test]
    fn push_append_and_gather_keep_rows_together() {
        let mut a = Dataset::new(&[2, 1], 1);
        a.push(&[&[1.0, 2.0], &[3.0]], &[4.0]);
        let mut b = Dataset::new(&[2, 1], 1);
        b.push(&[&[5.0, 6.0], &[7.0]], &[8.0]);
        a.append(&b);
        assert_eq!(a.len(), 2);
        let (x, y) = a.gather(&[1, 0]);
        assert_eq!(x[0], vec![5.0, 6.0, 1.0, 2.0]);
        assert_eq!(x[1], vec![7.0, 3.0]);
        assert_eq!(y, vec![8.0, 4.0]);
    }
}
