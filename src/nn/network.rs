//! A network: a small directed acyclic graph of layers over flat buffers,
//! with its θ layout, run over a batch of items (rollouts) held batch-major.
//!
//! Values are numbered: the network's inputs first, then one per node in
//! the order the nodes were added, so a node only reads values before its
//! own. The forward pass keeps every value of every item (its [`Trace`]);
//! the VJP sweeps the nodes backwards, item by item, pulling ȳ back to the
//! inputs and to θ. Items run in parallel and each item's arithmetic is the
//! same whatever the number of threads.

use super::activation::{Activation, Kind};
use super::conv::Conv2d;
use super::conv_transpose::ConvTranspose2d;
use super::layout::Layout;
use super::linear::Linear;
use super::{Float, Layer};
use rayon::prelude::*;

/// What a node computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Op {
    /// A convolution of its one input.
    Conv(Conv2d),
    /// A transposed convolution of its one input.
    ConvTranspose(ConvTranspose2d),
    /// A linear layer of its one input.
    Linear(Linear),
    /// An activation of its one input.
    Activation(Activation),
    /// Its one input as a row-major vector (a copy).
    Flatten,
    /// Its inputs one after the other.
    Concat,
}

/// One node of a network.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Node {
    /// The layer's name (θ blocks `name.weight`, `name.bias`).
    pub name: String,
    /// What it computes.
    pub op: Op,
    /// The values it reads.
    pub inputs: Vec<usize>,
    /// Values of its output per item.
    pub len: usize,
    /// Offset of its parameters in θ (its weight block's).
    pub theta: usize,
}

/// A network with its θ layout.
#[derive(Clone, Debug)]
pub struct Network {
    /// A name for messages.
    pub name: String,
    input_lens: Vec<usize>,
    nodes: Vec<Node>,
    layout: Layout,
    /// Offset of each value in an item's trace.
    offsets: Vec<usize>,
    item_len: usize,
    output: usize,
}

/// Every value of every item of one forward pass, batch-major: item b's
/// value v at `values[b·item_len + offset(v)..]`.
#[derive(Clone, Debug)]
pub struct Trace<T> {
    /// Items.
    pub batch: usize,
    /// Values per item.
    pub item_len: usize,
    /// The values.
    pub values: Vec<T>,
}

/// What a VJP returns: x̄ of every network input (each batch × its length)
/// and θ̄ per item (batch × dim θ).
#[derive(Clone, Debug)]
pub struct Pullback<T> {
    /// x̄ by network input.
    pub inputs: Vec<Vec<T>>,
    /// θ̄ of each item.
    pub theta: Vec<T>,
}

/// Builds a network node by node.
pub struct Builder {
    net: Network,
    lens: Vec<usize>,
}

impl Builder {
    fn push(&mut self, name: &str, op: Op, inputs: Vec<usize>, len: usize) -> usize {
        let theta = self.net.layout.dim();
        let fan = |layout: &mut Layout, w: &[usize], c_out: usize, fan_in: usize| {
            layout.push(&format!("{name}.weight"), w, fan_in);
            layout.push(&format!("{name}.bias"), &[c_out], fan_in);
        };
        match op {
            Op::Conv(l) => fan(
                &mut self.net.layout,
                &[l.c_out, l.c_in, l.k, l.k],
                l.c_out,
                l.fan_in(),
            ),
            Op::ConvTranspose(l) => fan(
                &mut self.net.layout,
                &[l.c_out, l.c_in, l.k, l.k],
                l.c_out,
                l.fan_in(),
            ),
            Op::Linear(l) => fan(&mut self.net.layout, &[l.n_out, l.n_in], l.n_out, l.n_in),
            _ => {}
        }
        self.net.nodes.push(Node {
            name: name.to_string(),
            op,
            inputs,
            len,
            theta,
        });
        self.lens.push(len);
        self.lens.len() - 1
    }

    fn check(&self, what: &str, v: usize, want: usize) {
        assert_eq!(self.lens[v], want, "{what}: input {v} has the wrong length");
    }

    /// A convolution of value `x`.
    pub fn conv(&mut self, name: &str, l: Conv2d, x: usize) -> usize {
        self.check(name, x, l.input_len());
        self.push(name, Op::Conv(l), vec![x], l.output_len())
    }
    /// A transposed convolution of value `x`.
    pub fn conv_transpose(&mut self, name: &str, l: ConvTranspose2d, x: usize) -> usize {
        self.check(name, x, l.input_len());
        self.push(name, Op::ConvTranspose(l), vec![x], l.output_len())
    }
    /// A linear layer of value `x`.
    pub fn linear(&mut self, name: &str, l: Linear, x: usize) -> usize {
        self.check(name, x, l.input_len());
        self.push(name, Op::Linear(l), vec![x], l.output_len())
    }
    /// An activation of value `x`.
    pub fn activation(&mut self, kind: Kind, x: usize) -> usize {
        let n = self.lens[x];
        let name = format!("{kind:?}").to_lowercase();
        self.push(&name, Op::Activation(Activation { kind, n }), vec![x], n)
    }
    /// Value `x` as a vector.
    pub fn flatten(&mut self, x: usize) -> usize {
        let n = self.lens[x];
        self.push("flatten", Op::Flatten, vec![x], n)
    }
    /// The values `xs` one after the other.
    pub fn concat(&mut self, xs: &[usize]) -> usize {
        let n = xs.iter().map(|&v| self.lens[v]).sum();
        self.push("concat", Op::Concat, xs.to_vec(), n)
    }
    /// The network whose output is value `out`.
    pub fn finish(mut self, out: usize) -> Network {
        let mut offsets = Vec::with_capacity(self.lens.len());
        let mut at = 0;
        for &l in &self.lens {
            offsets.push(at);
            at += l;
        }
        self.net.offsets = offsets;
        self.net.item_len = at;
        self.net.output = out;
        self.net
    }
}

impl Network {
    /// A builder for a network with inputs of the given lengths (values
    /// 0, 1, …).
    pub fn builder(name: &str, input_lens: &[usize]) -> Builder {
        Builder {
            net: Network {
                name: name.to_string(),
                input_lens: input_lens.to_vec(),
                nodes: Vec::new(),
                layout: Layout::new(),
                offsets: Vec::new(),
                item_len: 0,
                output: 0,
            },
            lens: input_lens.to_vec(),
        }
    }

    /// θ's blocks.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
    /// dim θ.
    pub fn dim(&self) -> usize {
        self.layout.dim()
    }
    /// The nodes in order.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }
    /// Lengths of the network's inputs.
    pub fn input_lens(&self) -> &[usize] {
        &self.input_lens
    }
    /// Length of the output.
    pub fn output_len(&self) -> usize {
        self.len_of(self.output)
    }
    /// Values one item's trace holds.
    pub fn item_len(&self) -> usize {
        self.item_len
    }
    /// Offset of value `v` in an item's trace.
    pub fn offset(&self, v: usize) -> usize {
        self.offsets[v]
    }
    /// The output value's number.
    pub fn output(&self) -> usize {
        self.output
    }
    /// Length of value `v`.
    pub fn len_of(&self, v: usize) -> usize {
        let ni = self.input_lens.len();
        if v < ni {
            self.input_lens[v]
        } else {
            self.nodes[v - ni].len
        }
    }
    /// Multiply-adds of one item's forward pass.
    pub fn macs(&self) -> usize {
        self.nodes
            .iter()
            .map(|n| match n.op {
                Op::Conv(l) => l.macs(),
                Op::ConvTranspose(l) => l.macs(),
                Op::Linear(l) => l.macs(),
                _ => 0,
            })
            .sum()
    }
    /// The seeded initial θ ([`Layout::init`]).
    pub fn init(&self, seed: u64, stream: u32) -> Vec<f64> {
        self.layout.init(seed, stream)
    }

    fn theta_of<'a, T>(&self, theta: &'a [T], b: usize) -> &'a [T] {
        let d = self.dim();
        if theta.len() == d {
            theta
        } else {
            &theta[b * d..][..d]
        }
    }

    fn batch_of<T>(&self, theta: &[T], inputs: &[&[T]]) -> usize {
        assert_eq!(inputs.len(), self.input_lens.len(), "{}: inputs", self.name);
        let batch = inputs[0].len() / self.input_lens[0];
        for (x, &n) in inputs.iter().zip(&self.input_lens) {
            assert_eq!(x.len(), batch * n, "{}: an input's batch", self.name);
        }
        let d = self.dim();
        assert!(
            theta.len() == d || theta.len() == batch * d,
            "{}: θ holds {} values, not {d} or {batch}·{d}",
            self.name,
            theta.len()
        );
        batch
    }

    /// The forward pass of a batch: `inputs[i]` holds input i of every item
    /// (batch-major); `theta` is one θ shared by the items (dim θ values)
    /// or one per item (batch × dim θ).
    pub fn forward<T: Float>(&self, theta: &[T], inputs: &[&[T]]) -> Trace<T> {
        let batch = self.batch_of(theta, inputs);
        let mut values = vec![T::zero(); batch * self.item_len];
        values
            .par_chunks_mut(self.item_len.max(1))
            .enumerate()
            .for_each(|(b, vals)| {
                let ins: Vec<&[T]> = inputs
                    .iter()
                    .zip(&self.input_lens)
                    .map(|(x, &n)| &x[b * n..][..n])
                    .collect();
                self.forward_item(self.theta_of(theta, b), &ins, vals);
            });
        Trace {
            batch,
            item_len: self.item_len,
            values,
        }
    }

    /// The output of every item of a trace (batch × output length).
    pub fn outputs<T: Float>(&self, trace: &Trace<T>) -> Vec<T> {
        self.value(trace, self.output)
    }

    /// Value `v` of every item of a trace (batch × its length).
    pub fn value<T: Float>(&self, trace: &Trace<T>, v: usize) -> Vec<T> {
        let (off, n) = (self.offsets[v], self.len_of(v));
        let mut out = Vec::with_capacity(trace.batch * n);
        for b in 0..trace.batch {
            out.extend_from_slice(&trace.values[b * self.item_len + off..][..n]);
        }
        out
    }

    /// The VJP of a forward pass: ȳ (batch × output length) pulled back to
    /// every input and to θ (per item).
    pub fn vjp<T: Float>(&self, theta: &[T], trace: &Trace<T>, ybar: &[T]) -> Pullback<T> {
        let batch = trace.batch;
        let (d, no) = (self.dim(), self.output_len());
        assert_eq!(ybar.len(), batch * no, "{}: ȳ's length", self.name);
        let mut bars = vec![T::zero(); batch * self.item_len];
        let mut tbar = vec![T::zero(); batch * d];
        bars.par_chunks_mut(self.item_len.max(1))
            .zip(tbar.par_chunks_mut(d.max(1)))
            .enumerate()
            .for_each(|(b, (bar, tb))| {
                let vals = &trace.values[b * self.item_len..][..self.item_len];
                let yb = &ybar[b * no..][..no];
                self.vjp_item(self.theta_of(theta, b), vals, yb, bar, tb);
            });
        let inputs = (0..self.input_lens.len())
            .map(|i| {
                let (off, n) = (self.offsets[i], self.input_lens[i]);
                let mut out = Vec::with_capacity(batch * n);
                for b in 0..batch {
                    out.extend_from_slice(&bars[b * self.item_len + off..][..n]);
                }
                out
            })
            .collect();
        Pullback {
            inputs,
            theta: tbar,
        }
    }

    /// The forward tangent of a forward pass: the output's ẏ (batch ×
    /// output length) for tangents θ̇ (shared or per item, like θ) and ẋ of
    /// every input.
    pub fn jvp<T: Float>(
        &self,
        theta: &[T],
        theta_dot: &[T],
        trace: &Trace<T>,
        inputs_dot: &[&[T]],
    ) -> Vec<T> {
        let batch = trace.batch;
        assert_eq!(
            self.batch_of(theta_dot, inputs_dot),
            batch,
            "{}: ẋ's batch",
            self.name
        );
        let no = self.output_len();
        let mut out = vec![T::zero(); batch * no];
        out.par_chunks_mut(no.max(1))
            .enumerate()
            .for_each(|(b, yd)| {
                let vals = &trace.values[b * self.item_len..][..self.item_len];
                let mut dots = vec![T::zero(); self.item_len];
                for (i, x) in inputs_dot.iter().zip(&self.input_lens).enumerate() {
                    let n = *x.1;
                    dots[self.offsets[i]..][..n].copy_from_slice(&x.0[b * n..][..n]);
                }
                let (p, pd) = (self.theta_of(theta, b), self.theta_of(theta_dot, b));
                self.jvp_item(p, pd, vals, &mut dots);
                yd.copy_from_slice(&dots[self.offsets[self.output]..][..no]);
            });
        out
    }

    /// One item's forward tangent: `dots` holds the inputs' ẋ and receives
    /// every value's tangent.
    pub fn jvp_item<T: Float>(&self, theta: &[T], theta_dot: &[T], vals: &[T], dots: &mut [T]) {
        let ni = self.input_lens.len();
        for (i, node) in self.nodes.iter().enumerate() {
            let off = self.offsets[ni + i];
            let (before, after) = dots.split_at_mut(off);
            let yd = &mut after[..node.len];
            let y = &vals[off..][..node.len];
            let v0 = node.inputs[0];
            let (x0, n0) = (self.offsets[v0], self.len_of(v0));
            let (x, xd) = (&vals[x0..][..n0], &before[x0..][..n0]);
            let (p, pd) = (&theta[node.theta..], &theta_dot[node.theta..]);
            match node.op {
                Op::Conv(l) => l.jvp(p, pd, x, xd, y, yd),
                Op::ConvTranspose(l) => l.jvp(p, pd, x, xd, y, yd),
                Op::Linear(l) => l.jvp(p, pd, x, xd, y, yd),
                Op::Activation(l) => l.jvp(p, pd, x, xd, y, yd),
                Op::Flatten | Op::Concat => {
                    let mut at = 0;
                    for &v in &node.inputs {
                        let (o, n) = (self.offsets[v], self.len_of(v));
                        yd[at..][..n].copy_from_slice(&before[o..][..n]);
                        at += n;
                    }
                }
            }
        }
    }

    /// One item's forward pass into its trace `vals`.
    pub fn forward_item<T: Float>(&self, theta: &[T], inputs: &[&[T]], vals: &mut [T]) {
        for (i, x) in inputs.iter().enumerate() {
            vals[self.offsets[i]..][..x.len()].copy_from_slice(x);
        }
        let ni = self.input_lens.len();
        for (i, node) in self.nodes.iter().enumerate() {
            let (before, after) = vals.split_at_mut(self.offsets[ni + i]);
            let y = &mut after[..node.len];
            let input = |k: usize| {
                let v = node.inputs[k];
                &before[self.offsets[v]..][..self.len_of(v)]
            };
            let p = &theta[node.theta..];
            match node.op {
                Op::Conv(l) => l.forward(p, input(0), y),
                Op::ConvTranspose(l) => l.forward(p, input(0), y),
                Op::Linear(l) => l.forward(p, input(0), y),
                Op::Activation(l) => l.forward(p, input(0), y),
                Op::Flatten | Op::Concat => {
                    let mut at = 0;
                    for k in 0..node.inputs.len() {
                        let x = input(k);
                        y[at..][..x.len()].copy_from_slice(x);
                        at += x.len();
                    }
                }
            }
        }
    }

    /// One item's VJP: `bar` (zeroed, the trace's length) receives the
    /// adjoint of every value, `tbar` += θ̄.
    pub fn vjp_item<T: Float>(
        &self,
        theta: &[T],
        vals: &[T],
        ybar: &[T],
        bar: &mut [T],
        tbar: &mut [T],
    ) {
        let out = self.offsets[self.output];
        for (b, &y) in bar[out..][..ybar.len()].iter_mut().zip(ybar) {
            *b += y;
        }
        let ni = self.input_lens.len();
        for (i, node) in self.nodes.iter().enumerate().rev() {
            let (before, after) = bar.split_at_mut(self.offsets[ni + i]);
            let yb = &after[..node.len];
            let y = &vals[self.offsets[ni + i]..][..node.len];
            let v0 = node.inputs[0];
            let (x0, n0) = (self.offsets[v0], self.len_of(v0));
            let x = &vals[x0..][..n0];
            let p = &theta[node.theta..];
            let pb = &mut tbar[node.theta..];
            match node.op {
                Op::Conv(l) => l.vjp(p, x, y, yb, &mut before[x0..][..n0], pb),
                Op::ConvTranspose(l) => l.vjp(p, x, y, yb, &mut before[x0..][..n0], pb),
                Op::Linear(l) => l.vjp(p, x, y, yb, &mut before[x0..][..n0], pb),
                Op::Activation(l) => l.vjp(p, x, y, yb, &mut before[x0..][..n0], pb),
                Op::Flatten | Op::Concat => {
                    let mut at = 0;
                    for &v in &node.inputs {
                        let (o, n) = (self.offsets[v], self.len_of(v));
                        for (d, &s) in before[o..][..n].iter_mut().zip(&yb[at..][..n]) {
                            *d += s;
                        }
                        at += n;
                    }
                }
            }
        }
    }
}
