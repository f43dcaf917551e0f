//! The layers of [`crate::nn`] on the GPU (shaders/nn.wgsl): a network's
//! forward pass and VJP in `f32`, batched over items, every buffer resident
//! on the device (`backend::resident::Device`), so a renderer's images can
//! feed the policy and its adjoints flow back without a round trip through
//! the host (thesis §5.3.1).
//!
//! The trace holds every value of every item in the layout of
//! [`Network::item_len`] and [`Network::offset`], as on the CPU; each layer
//! is one dispatch per output (the forward pass) or per adjoint (the VJP),
//! all of one pass submitted together.

use super::GpuEngine;
use super::buffers::{GpuBuffer, grid};
use super::shaders::WG;
use crate::backend::resident::Device;
use crate::error::{Error, Result};
use crate::nn::activation::Kind;
use crate::nn::{Layer, Network, Op};
use std::sync::Arc;

/// The WGSL module.
pub const NN: &str = include_str!("../../../shaders/nn.wgsl");

const GATHER: usize = 0;
const SCATTER: usize = 1;
const CORRELATE: usize = 2;
const BIAS_GRAD: usize = 3;
const LINEAR: usize = 4;
const LINEAR_VJP_X: usize = 5;
const LINEAR_VJP_W: usize = 6;
const ACTIVATION: usize = 7;
const ACTIVATION_VJP: usize = 8;
const COPY: usize = 9;
/// The entry points of nn.wgsl, in the order of the pipeline indices.
pub(crate) const NN_ENTRIES: [&str; 10] = [
    "gather",
    "scatter",
    "correlate",
    "bias_grad",
    "linear",
    "linear_vjp_x",
    "linear_vjp_w",
    "activation",
    "activation_vjp",
    "copy",
];

/// The uniform parameters of every entry of nn.wgsl (`NnParams` there).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct NnParams {
    /// Items.
    pub batch: u32,
    /// Values per item in the trace.
    pub item: u32,
    /// 0 (one θ shared) or dim θ (one θ per item).
    pub theta_stride: u32,
    /// dim θ (the stride of θ̄ per item).
    pub dim: u32,
    /// Convolution: small-plane channels.
    pub small_c: u32,
    /// Convolution: big-plane channels.
    pub big_c: u32,
    /// Small-plane rows.
    pub mh: u32,
    /// Small-plane columns.
    pub mw: u32,
    /// Big-plane rows.
    pub nh: u32,
    /// Big-plane columns.
    pub nw: u32,
    /// Kernel side.
    pub k: u32,
    /// Stride.
    pub s: u32,
    /// Weight stride of a small channel.
    pub ws: u32,
    /// Weight stride of a big channel.
    pub wb: u32,
    /// Offset of the weights in θ.
    pub w_off: u32,
    /// Offset of the biases in θ.
    pub bias_off: u32,
    /// Offset of the small plane in an item's trace.
    pub small_off: u32,
    /// Offset of the big plane in an item's trace.
    pub big_off: u32,
    /// Entry-specific variant (see nn.wgsl).
    pub mode: u32,
    /// Activation: 0 ReLU, 1 tanh, 2 sigmoid.
    pub kind: u32,
    /// Linear inputs; values per item of an element-wise entry.
    pub n_in: u32,
    /// Linear outputs; channels of a bias gradient.
    pub n_out: u32,
    /// Offset of the input value in an item's trace.
    pub src_off: u32,
    /// Offset of the output value in an item's trace.
    pub dst_off: u32,
    /// Invocations per row of the workgroup grid.
    pub row: u32,
    /// Invocations.
    pub total: u32,
    /// Padding.
    pub _pad: [u32; 2],
}

/// One dispatch: an entry, its parameters and the buffer at binding 5.
struct Pass<'b> {
    entry: usize,
    params: NnParams,
    ext: Option<&'b wgpu::Buffer>,
}

/// A forward pass resident on the device.
pub struct GpuTrace {
    /// Items.
    pub batch: usize,
    /// Every value of every item (the layout of the CPU trace).
    pub values: GpuBuffer<f32>,
}

/// A VJP resident on the device: x̄ of every network input (batch × its
/// length) and θ̄ per item (batch × dim θ).
pub struct GpuPullback {
    /// x̄ by network input.
    pub inputs: Vec<GpuBuffer<f32>>,
    /// θ̄ of each item.
    pub theta: GpuBuffer<f32>,
}

/// A network's kernels on one engine.
pub struct GpuNetwork<'a> {
    engine: &'a GpuEngine,
    net: &'a Network,
    pipes: Vec<Arc<wgpu::ComputePipeline>>,
}

fn u(x: usize) -> u32 {
    x as u32
}

impl<'a> GpuNetwork<'a> {
    /// Compiles (once per engine) the kernels for `net`.
    pub fn new(engine: &'a GpuEngine, net: &'a Network) -> GpuNetwork<'a> {
        use super::Binding::{Read, ReadWrite, Uniform};
        let entries =
            super::bind_layout(&[Uniform, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite]);
        let pipes = engine.pipelines(NN, &NN_ENTRIES, Some(&entries));
        GpuNetwork { engine, net, pipes }
    }

    fn base(&self, batch: usize, theta: &GpuBuffer<f32>) -> Result<NnParams> {
        let d = self.net.dim();
        let n = self.engine.gpu.len(theta);
        let theta_stride = if n == d {
            0
        } else if n == batch * d {
            d
        } else {
            return Err(Error::runtime(format!(
                "{} on the GPU: θ holds {n} values, not {d} or {batch}·{d}",
                self.net.name
            )));
        };
        Ok(NnParams {
            batch: u(batch),
            item: u(self.net.item_len()),
            theta_stride: u(theta_stride),
            dim: u(d),
            ..Default::default()
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn run(
        &self,
        passes: &[Pass],
        theta: &GpuBuffer<f32>,
        vals: &wgpu::Buffer,
        bars: &wgpu::Buffer,
        tbar: &wgpu::Buffer,
    ) -> Result<()> {
        let gpu = &self.engine.gpu;
        let dummy = gpu.storage_zeroed("nn unused", 16);
        let most = gpu.limits.max_compute_workgroups_per_dimension;
        let mut groups = Vec::with_capacity(passes.len());
        for p in passes {
            let (g, row) = grid(p.params.total as usize, WG, most)?;
            let params = NnParams { row, ..p.params };
            let pipe = &self.pipes[p.entry];
            let uni = gpu.uniform("nn params", &params);
            let ext = p.ext.unwrap_or(&dummy);
            let bg = gpu.bind(
                pipe,
                &[
                    (0, &uni),
                    (1, theta.raw()),
                    (2, vals),
                    (3, bars),
                    (4, tbar),
                    (5, ext),
                ],
            );
            groups.push((pipe.clone(), bg, g));
        }
        let list: Vec<(&wgpu::ComputePipeline, &wgpu::BindGroup, [u32; 2])> =
            groups.iter().map(|(p, b, g)| (&**p, b, *g)).collect();
        gpu.dispatch(&list);
        Ok(())
    }

    /// The geometry of node `j`, a convolution or a transposed one.
    fn conv_params(&self, base: NnParams, j: usize) -> NnParams {
        let net = self.net;
        let node = &net.nodes()[j];
        let out = net.offset(net.input_lens().len() + j);
        let inp = net.offset(node.inputs[0]);
        let geo =
            |small_c, big_c, m: [usize; 2], n: [usize; 2], k, s, ws, wb, wl, so, bo| NnParams {
                small_c: u(small_c),
                big_c: u(big_c),
                mh: u(m[0]),
                mw: u(m[1]),
                nh: u(n[0]),
                nw: u(n[1]),
                k: u(k),
                s: u(s),
                ws: u(ws),
                wb: u(wb),
                w_off: u(node.theta),
                bias_off: u(node.theta + wl),
                small_off: u(so),
                big_off: u(bo),
                ..base
            };
        match node.op {
            Op::Conv(l) => {
                let k2 = l.k * l.k;
                let g = l.geometry();
                geo(
                    l.c_out,
                    l.c_in,
                    g.small,
                    g.big,
                    l.k,
                    l.s,
                    l.c_in * k2,
                    k2,
                    l.weight_len(),
                    out,
                    inp,
                )
            }
            Op::ConvTranspose(l) => {
                let k2 = l.k * l.k;
                let g = l.geometry();
                geo(
                    l.c_in,
                    l.c_out,
                    g.small,
                    g.big,
                    l.k,
                    l.s,
                    k2,
                    l.c_in * k2,
                    l.weight_len(),
                    inp,
                    out,
                )
            }
            _ => base,
        }
    }

    /// The forward pass of a batch: `inputs[i]` holds input i of every item
    /// (batch-major, on the device); `theta` one θ (dim θ) or one per item.
    pub fn forward(&self, theta: &GpuBuffer<f32>, inputs: &[&GpuBuffer<f32>]) -> Result<GpuTrace> {
        let net = self.net;
        let gpu = &self.engine.gpu;
        if inputs.len() != net.input_lens().len() {
            return Err(Error::runtime(format!(
                "{}: {} inputs given",
                net.name,
                inputs.len()
            )));
        }
        let batch = gpu.len(inputs[0]) / net.input_lens()[0];
        let base = self.base(batch, theta)?;
        let mut passes = Vec::new();
        for (i, (x, &n)) in inputs.iter().zip(net.input_lens()).enumerate() {
            if gpu.len(*x) != batch * n {
                return Err(Error::runtime(format!("{}: input {i}'s batch", net.name)));
            }
            passes.push(Pass {
                entry: COPY,
                params: NnParams {
                    mode: 2,
                    n_in: u(n),
                    dst_off: u(net.offset(i)),
                    total: u(batch * n),
                    ..base
                },
                ext: Some(x.raw()),
            });
        }
        let ni = net.input_lens().len();
        for (j, node) in net.nodes().iter().enumerate() {
            let out = net.offset(ni + j);
            let inp = net.offset(node.inputs[0]);
            let total = u(batch * node.len);
            match node.op {
                Op::Conv(_) | Op::ConvTranspose(_) => {
                    let entry = if matches!(node.op, Op::Conv(_)) {
                        GATHER
                    } else {
                        SCATTER
                    };
                    let params = NnParams {
                        mode: 0,
                        total,
                        ..self.conv_params(base, j)
                    };
                    passes.push(Pass {
                        entry,
                        params,
                        ext: None,
                    });
                }
                Op::Linear(l) => passes.push(Pass {
                    entry: LINEAR,
                    params: NnParams {
                        n_in: u(l.n_in),
                        n_out: u(l.n_out),
                        w_off: u(node.theta),
                        bias_off: u(node.theta + l.n_in * l.n_out),
                        src_off: u(inp),
                        dst_off: u(out),
                        total,
                        ..base
                    },
                    ext: None,
                }),
                Op::Activation(a) => passes.push(Pass {
                    entry: ACTIVATION,
                    params: NnParams {
                        kind: kind_code(a.kind),
                        n_in: u(a.n),
                        src_off: u(inp),
                        dst_off: u(out),
                        total,
                        ..base
                    },
                    ext: None,
                }),
                Op::Flatten | Op::Concat => {
                    passes.extend(concat_copies(net, &node.inputs, out, 0, base));
                }
            }
        }
        let values: GpuBuffer<f32> = gpu.zeros("nn trace", batch * net.item_len());
        let none = gpu.storage_zeroed("nn no adjoints", 16);
        self.run(&passes, theta, values.raw(), &none, &none)?;
        Ok(GpuTrace { batch, values })
    }

    /// Value `v` of every item (batch × its length), on the device.
    pub fn value(&self, trace: &GpuTrace, v: usize) -> Result<GpuBuffer<f32>> {
        self.extract(trace, v, 4, None)
    }

    /// The output of every item (batch × output length), on the device.
    pub fn outputs(&self, trace: &GpuTrace) -> Result<GpuBuffer<f32>> {
        self.value(trace, self.net.output())
    }

    fn extract(
        &self,
        trace: &GpuTrace,
        v: usize,
        mode: u32,
        bars: Option<&wgpu::Buffer>,
    ) -> Result<GpuBuffer<f32>> {
        let gpu = &self.engine.gpu;
        let n = self.net.len_of(v);
        let out: GpuBuffer<f32> = gpu.zeros("nn value", trace.batch * n);
        let none = gpu.storage_zeroed("nn none", 16);
        let theta: GpuBuffer<f32> = gpu.zeros("nn no theta", self.net.dim());
        let params = NnParams {
            mode,
            n_in: u(n),
            src_off: u(self.net.offset(v)),
            total: u(trace.batch * n),
            ..self.base(trace.batch, &theta)?
        };
        let pass = Pass {
            entry: COPY,
            params,
            ext: Some(out.raw()),
        };
        self.run(
            &[pass],
            &theta,
            trace.values.raw(),
            bars.unwrap_or(&none),
            &none,
        )?;
        Ok(out)
    }

    /// The VJP of a forward pass: ȳ (batch × output length, on the device)
    /// pulled back to every input and to θ (per item), all on the device.
    pub fn vjp(
        &self,
        theta: &GpuBuffer<f32>,
        trace: &GpuTrace,
        ybar: &GpuBuffer<f32>,
    ) -> Result<GpuPullback> {
        let net = self.net;
        let gpu = &self.engine.gpu;
        let batch = trace.batch;
        let base = self.base(batch, theta)?;
        let no = net.output_len();
        if gpu.len(ybar) != batch * no {
            return Err(Error::runtime(format!("{}: ȳ's length", net.name)));
        }
        let mut passes = vec![Pass {
            entry: COPY,
            params: NnParams {
                mode: 3,
                n_in: u(no),
                dst_off: u(net.offset(net.output())),
                total: u(batch * no),
                ..base
            },
            ext: Some(ybar.raw()),
        }];
        let ni = net.input_lens().len();
        for (j, node) in net.nodes().iter().enumerate().rev() {
            let out = net.offset(ni + j);
            let v0 = node.inputs[0];
            let inp = net.offset(v0);
            let in_total = u(batch * net.len_of(v0));
            match node.op {
                Op::Conv(_) | Op::ConvTranspose(_) => {
                    let conv = matches!(node.op, Op::Conv(_));
                    let p = self.conv_params(base, j);
                    let (wl, c_out, plane) = match node.op {
                        Op::Conv(l) => (l.weight_len(), l.c_out, l.output_len() / l.c_out),
                        Op::ConvTranspose(l) => (l.weight_len(), l.c_out, l.output_len() / l.c_out),
                        _ => unreachable!("a convolution"),
                    };
                    passes.push(Pass {
                        entry: if conv { SCATTER } else { GATHER },
                        params: NnParams {
                            mode: 1,
                            total: in_total,
                            ..p
                        },
                        ext: None,
                    });
                    passes.push(Pass {
                        entry: CORRELATE,
                        params: NnParams {
                            mode: if conv { 0 } else { 1 },
                            total: u(batch * wl),
                            ..p
                        },
                        ext: None,
                    });
                    passes.push(Pass {
                        entry: BIAS_GRAD,
                        params: NnParams {
                            n_in: u(plane),
                            n_out: u(c_out),
                            dst_off: u(out),
                            total: u(batch * c_out),
                            ..p
                        },
                        ext: None,
                    });
                }
                Op::Linear(l) => {
                    let p = NnParams {
                        n_in: u(l.n_in),
                        n_out: u(l.n_out),
                        w_off: u(node.theta),
                        bias_off: u(node.theta + l.n_in * l.n_out),
                        src_off: u(inp),
                        dst_off: u(out),
                        ..base
                    };
                    passes.push(Pass {
                        entry: LINEAR_VJP_X,
                        params: NnParams {
                            total: in_total,
                            ..p
                        },
                        ext: None,
                    });
                    passes.push(Pass {
                        entry: LINEAR_VJP_W,
                        params: NnParams {
                            total: u(batch * l.param_len()),
                            ..p
                        },
                        ext: None,
                    });
                }
                Op::Activation(a) => passes.push(Pass {
                    entry: ACTIVATION_VJP,
                    params: NnParams {
                        kind: kind_code(a.kind),
                        n_in: u(a.n),
                        src_off: u(inp),
                        dst_off: u(out),
                        total: in_total,
                        ..base
                    },
                    ext: None,
                }),
                Op::Flatten | Op::Concat => {
                    passes.extend(concat_copies(net, &node.inputs, out, 1, base));
                }
            }
        }
        let bars: GpuBuffer<f32> = gpu.zeros("nn adjoints", batch * net.item_len());
        let tbar: GpuBuffer<f32> = gpu.zeros("nn theta adjoint", batch * net.dim());
        self.run(&passes, theta, trace.values.raw(), bars.raw(), tbar.raw())?;
        let inputs = (0..ni)
            .map(|i| self.extract(trace, i, 5, Some(bars.raw())))
            .collect::<Result<Vec<_>>>()?;
        Ok(GpuPullback {
            inputs,
            theta: tbar,
        })
    }
}

/// The copies of a flatten or concatenation node: each input's block of
/// every item to its place in the output at `out` (mode 0, forward) or the
/// output adjoint's blocks back to the inputs' adjoints (mode 1).
fn concat_copies<'b>(
    net: &Network,
    inputs: &[usize],
    out: usize,
    mode: u32,
    base: NnParams,
) -> Vec<Pass<'b>> {
    let mut at = 0;
    inputs
        .iter()
        .map(|&v| {
            let n = net.len_of(v);
            let pass = Pass {
                entry: COPY,
                params: NnParams {
                    mode,
                    n_in: u(n),
                    src_off: u(net.offset(v)),
                    dst_off: u(out + at),
                    total: u(base.batch as usize * n),
                    ..base
                },
                ext: None,
            };
            at += n;
            pass
        })
        .collect()
}

fn kind_code(k: Kind) -> u32 {
    match k {
        Kind::Relu => 0,
        Kind::Tanh => 1,
        Kind::Sigmoid => 2,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_module_validates() {
        super::super::naga_check::validate(super::NN);
    }
}
