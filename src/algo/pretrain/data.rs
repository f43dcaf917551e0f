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

#[cfg(test)]
mod tests {
    use super::*;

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
