//! The conditional neural spline flow of thesis §6.3.2 on the GPU
//! (shaders/flow.wgsl): batched scoring, log q(x | c), and sampling,
//! u = T(z; c) with log q(u | c), of 10⁵–10⁶ points in `f32`, with the
//! definitions of the CPU `f64` reference ([`crate::flow::nsf`],
//! [`crate::flow::rqs`]): identity tails outside the spline box, the
//! inverse's discriminant clamped at 0, the inverse of each transform by D
//! conditioner passes, pass k fixing the feature of rank k.
//!
//! The weights are uploaded once per [`GpuNsf`]; the context, shared by a
//! batch as on the CPU, is folded into the first layer's bias on the host
//! (in `f64`). Rows run in chunks of at most [`CHUNK_ROWS`], every pass of
//! a chunk submitted together. tests/flow_gpu.rs measures the error
//! against the CPU.

use super::GpuEngine;
use super::buffers::grid;
use super::layout::WgslStruct;
use crate::error::{Error, GpuError, Result};
use crate::flow::ConditionalFlow;
use crate::flow::nsf::Nsf;
use std::sync::Arc;

/// The kernels' source (after the generated prelude).
pub const FLOW: &str = include_str!("../../../shaders/flow.wgsl");

/// The most rows one chunk holds (2¹⁸: enough invocations to fill a large
/// GPU), fewer where the hidden-layer buffer (rows × the last hidden
/// width) would pass the adapter's limit per storage buffer.
pub const CHUNK_ROWS: usize = 1 << 18;

/// Invocations per workgroup.
const WG: u32 = 64;

const CONDITIONER: usize = 0;
const SPLINE_FORWARD: usize = 1;
const SPLINE_INVERSE: usize = 2;
const ZERO: usize = 3;
const LOG_NORMAL: usize = 4;
const ADD_LADJ: usize = 5;
const ENTRIES: [&str; 6] = [
    "conditioner",
    "spline_forward",
    "spline_inverse",
    "zero",
    "log_normal",
    "add_ladj",
];

crate::gpu_struct! {
    /// The uniform parameters of flow.wgsl.
    pub struct FlowParams {
        /// Rows in the chunk.
        pub rows: u32,
        /// The transform.
        pub t: u32,
        /// The start of its parameter block in φ.
        pub block: u32,
        /// The feature an inverse pass fixes.
        pub feature: u32,
        /// Invocations per row of the dispatch grid.
        pub stride: u32,
        /// Padding to 16 bytes.
        pub _pad: [u32; 3],
    }
}

/// A neural spline flow's kernels and weights on one engine.
pub struct GpuNsf<'a> {
    engine: &'a GpuEngine,
    /// D, K, the transforms and the first and last hidden widths.
    d: usize,
    k: usize,
    transforms: usize,
    h0: usize,
    hl: usize,
    /// The start of each transform's block in φ.
    blocks: Vec<usize>,
    /// φ in `f64` with masked weights at 0 (for the context fold).
    params: Vec<f64>,
    /// φ in `f32` on the device.
    weights: wgpu::Buffer,
    pipes: Vec<Arc<wgpu::ComputePipeline>>,
    /// Rows per chunk asked for ([`GpuNsf::with_chunk_rows`]).
    chunk: usize,
}

/// The parameter offsets of a conditioner's layer `l` within its block,
/// (weights, bias), for layer widths `widths`.
fn layer_offsets(widths: &[usize], l: usize) -> (usize, usize) {
    let off: usize = (0..l).map(|j| widths[j + 1] * (widths[j] + 1)).sum();
    (off, off + widths[l + 1] * widths[l])
}

/// A float as a WGSL `f32` literal.
fn lit(v: f64) -> String {
    format!("{:?}", v as f32)
}

/// The generated prelude for a flow of layer widths `widths` (D + K, the
/// hidden widths, D·P): the parameters, the shape constants and
/// `deep_layers`.
fn prelude(d: usize, bins: usize, bound: f64, slope: f64, widths: &[usize]) -> String {
    let hidden = &widths[1..widths.len() - 1];
    let hmax = hidden.iter().copied().max().unwrap_or(1);
    let out_layer = widths.len() - 2;
    let (out_w, out_b) = layer_offsets(widths, out_layer);
    let mut deep = String::from(
        "fn deep_layers(a: ptr<function, array<f32, HMAX>>, \
         b: ptr<function, array<f32, HMAX>>, block: u32) {\n",
    );
    let mut in_a = true;
    for l in 1..hidden.len() {
        let (wo, bo) = layer_offsets(widths, l);
        let (src, dst) = if in_a { ("a", "b") } else { ("b", "a") };
        deep.push_str(&format!(
            "    dense_relu({src}, {dst}, {}u, {}u, block + {wo}u, block + {bo}u);\n",
            widths[l],
            widths[l + 1]
        ));
        in_a = !in_a;
    }
    if !in_a {
        deep.push_str(&format!(
            "    for (var h = 0u; h < {}u; h++) {{ (*a)[h] = (*b)[h]; }}\n",
            widths[out_layer]
        ));
    }
    deep.push_str("}\n");
    format!(
        "{}\nconst WG: u32 = {WG}u;\nconst D: u32 = {d}u;\nconst P: u32 = {p}u;\n\
         const BINS: u32 = {bins}u;\nconst NK: u32 = {nk}u;\nconst BOUND: f32 = {bound};\n\
         const INV_LAMBDA: f32 = {inv};\nconst IN0: u32 = {in0}u;\nconst H0: u32 = {h0}u;\n\
         const HL: u32 = {hl}u;\nconst HMAX: u32 = {hmax}u;\nconst OUT_W: u32 = {out_w}u;\n\
         const OUT_B: u32 = {out_b}u;\nconst HALF_LOG_2PI_D: f32 = {half};\n{deep}",
        FlowParams::wgsl(),
        p = crate::flow::rqs::params_per_spline(bins),
        nk = bins + 1,
        bound = lit(bound),
        inv = lit(1.0 / slope.ln().abs()),
        in0 = widths[0],
        h0 = widths[1],
        hl = widths[out_layer],
        half = lit(0.5 * d as f64 * (2.0 * std::f64::consts::PI).ln()),
    )
}

/// The whole module for a flow.
fn module_of(flow: &Nsf) -> String {
    let c = flow.config();
    let widths = &flow.masks(0).widths;
    format!(
        "{}\n{FLOW}",
        prelude(c.features, c.bins, c.bound, c.slope, widths)
    )
}

/// Loop iterations one invocation of the longest kernel runs (the bound
/// llvmpipe places on them, [`super::device::Gpu::loop_limited`]).
fn loop_iterations(widths: &[usize], d: usize, bins: usize) -> u64 {
    let hidden = &widths[1..widths.len() - 1];
    let mut cond = (hidden[0] * (d + 1) + hidden[hidden.len() - 1]) as u64;
    for l in 1..hidden.len() {
        cond += (hidden[l] * (hidden[l - 1] + 1)) as u64;
    }
    let p = crate::flow::rqs::params_per_spline(bins);
    let spline = (p * (hidden[hidden.len() - 1] + 1) + 8 * (bins + 1)) as u64;
    cond.max(spline)
}

fn u(x: usize) -> u32 {
    x as u32
}

impl<'a> GpuNsf<'a> {
    /// Compiles (once per engine and flow shape) the kernels for `flow` and
    /// uploads its weights. Conditioners without a hidden layer are
    /// refused, as is a flow whose kernels the adapter's loop bound would
    /// cut short.
    pub fn new(engine: &'a GpuEngine, flow: &Nsf) -> Result<GpuNsf<'a>> {
        let c = flow.config();
        if c.hidden.is_empty() {
            return Err(Error::input(
                "GPU flow: conditioners without a hidden layer are not supported; use --backend cpu",
            ));
        }
        let widths = flow.masks(0).widths.clone();
        let need = loop_iterations(&widths, c.features, c.bins);
        let gpu = &engine.gpu;
        if gpu.loop_limited() && need > super::device::LOOP_BOUND {
            return Err(GpuError::LoopBound {
                kernel: "the flow's conditioner".into(),
                adapter: gpu.info.name.clone(),
                need: Some(need),
                limit: super::device::LOOP_BOUND,
            }
            .into());
        }
        if flow.params().len() > u32::MAX as usize {
            return Err(Error::input("GPU flow: too many parameters"));
        }
        let params: Vec<f64> = flow
            .params()
            .iter()
            .zip(flow.free())
            .map(|(&p, &f)| if f { p } else { 0.0 })
            .collect();
        let w32: Vec<f32> = params.iter().map(|&v| v as f32).collect();
        let weights = gpu.storage("flow weights", &w32);
        use super::Binding::{Read, ReadWrite, Uniform};
        let layout = super::bind_layout(&[
            Uniform, Read, Read, ReadWrite, Read, ReadWrite, ReadWrite, ReadWrite,
        ]);
        let pipes = engine.pipelines(&module_of(flow), &ENTRIES, Some(&layout));
        Ok(GpuNsf {
            engine,
            d: c.features,
            k: c.context,
            transforms: c.transforms,
            h0: widths[1],
            hl: widths[widths.len() - 2],
            blocks: (0..c.transforms)
                .map(|t| flow.transform_range(t).start)
                .collect(),
            params,
            weights,
            pipes,
            chunk: CHUNK_ROWS,
        })
    }

    /// The first layer's bias of every transform with the context folded
    /// in, b₁ + W₁[:, D:] c (transform × H0), in `f64` then `f32`.
    fn folded_bias(&self, c: &[f64]) -> Vec<f32> {
        let (d, in0) = (self.d, self.d + self.k);
        let mut out = Vec::with_capacity(self.transforms * self.h0);
        for &block in &self.blocks {
            for h in 0..self.h0 {
                let row = &self.params[block + h * in0..block + (h + 1) * in0];
                let mut s = self.params[block + self.h0 * in0 + h];
                for (j, &cj) in c.iter().enumerate() {
                    s += row[d + j] * cj;
                }
                out.push(s as f32);
            }
        }
        out
    }

    /// The same kernels with at most `rows` rows per chunk (at least 1):
    /// every point is computed on its own, so the values do not depend on
    /// it.
    pub fn with_chunk_rows(mut self, rows: usize) -> Self {
        self.chunk = rows.clamp(1, CHUNK_ROWS);
        self
    }

    /// Rows per chunk on this adapter.
    fn chunk_rows(&self) -> usize {
        let limit = self.engine.gpu.limits.max_storage_buffer_binding_size as usize;
        (limit / (4 * self.hl.max(self.d))).clamp(1, self.chunk)
    }

    fn check(&self, rows: &[f64], c: &[f64], what: &str) -> Result<usize> {
        if c.len() != self.k {
            return Err(Error::input(format!(
                "GPU flow: the context has {} entries, the flow {}",
                c.len(),
                self.k
            )));
        }
        if rows.len() % self.d != 0 {
            return Err(Error::input(format!(
                "GPU flow: {what} holds {} values, not a whole number of rows of {}",
                rows.len(),
                self.d
            )));
        }
        Ok(rows.len() / self.d)
    }

    /// log q(x_n | c) of every row of `x` (`n × D`, row-major).
    pub fn log_prob(&self, x: &[f64], c: &[f64]) -> Result<Vec<f32>> {
        let n = self.check(x, c, "x")?;
        let bias = self
            .engine
            .gpu
            .storage("flow folded bias", &self.folded_bias(c));
        let mut out = Vec::with_capacity(n);
        let chunk = self.chunk_rows();
        for start in (0..n).step_by(chunk) {
            let rows = (n - start).min(chunk);
            let xs = &x[start * self.d..(start + rows) * self.d];
            out.extend(self.chunk(xs, rows, &bias, false)?.1);
        }
        Ok(out)
    }

    /// The samples u_n = T(z_n; c) of base draws `z` (`n × D`) and
    /// log q(u_n | c): (u row-major, log q).
    pub fn sample(&self, z: &[f64], c: &[f64]) -> Result<(Vec<f32>, Vec<f32>)> {
        let n = self.check(z, c, "z")?;
        let bias = self
            .engine
            .gpu
            .storage("flow folded bias", &self.folded_bias(c));
        let mut u = Vec::with_capacity(n * self.d);
        let mut lq = Vec::with_capacity(n);
        let chunk = self.chunk_rows();
        for start in (0..n).step_by(chunk) {
            let rows = (n - start).min(chunk);
            let zs = &z[start * self.d..(start + rows) * self.d];
            let (uc, lc) = self.chunk(zs, rows, &bias, true)?;
            u.extend(uc);
            lq.extend(lc);
        }
        Ok((u, lq))
    }

    /// One chunk: the density of rows `v` (`inverse` false: returns the
    /// final state, the base point, and log q) or the samples of base
    /// draws `v` (returns u and log q).
    fn chunk(
        &self,
        v: &[f64],
        rows: usize,
        bias: &wgpu::Buffer,
        inverse: bool,
    ) -> Result<(Vec<f32>, Vec<f32>)> {
        let gpu = &self.engine.gpu;
        let d = self.d;
        let v32: Vec<f32> = v.iter().map(|&a| a as f32).collect();
        let most = gpu.limits.max_compute_workgroups_per_dimension;
        let (g_rows, s_rows) = grid(rows, WG, most)?;
        let (g_cells, s_cells) = grid(rows * d, WG, most)?;
        let input = gpu.storage("flow rows", &v32);
        let other_len = if inverse { 4 * rows * d } else { 16 };
        let other = gpu.storage_zeroed("flow state", other_len as u64);
        let hid = gpu.storage_zeroed("flow hidden", (4 * rows * self.hl) as u64);
        let ladj = gpu.storage_zeroed("flow ladj", (4 * rows * d) as u64);
        let out = gpu.storage_zeroed("flow out", (4 * rows) as u64);
        // Stand-ins for the state (binding 3) and the targets (binding 4)
        // where an entry reads neither: two, since one buffer may not be
        // bound read-write and read-only in one dispatch.
        let dummy = gpu.storage_zeroed("flow unused state", 16);
        let dummy_y = gpu.storage_zeroed("flow unused targets", 16);
        // (entry, params, x at binding 3, y at binding 4)
        let mut passes: Vec<(usize, FlowParams, &wgpu::Buffer, &wgpu::Buffer)> = Vec::new();
        let base = FlowParams {
            rows: u(rows),
            ..Default::default()
        };
        let per_row = FlowParams {
            stride: s_rows,
            ..base
        };
        let per_cell = FlowParams {
            stride: s_cells,
            ..base
        };
        let result = if !inverse {
            for t in 0..self.transforms {
                let at = |p: FlowParams| FlowParams {
                    t: u(t),
                    block: u(self.blocks[t]),
                    ..p
                };
                passes.push((CONDITIONER, at(per_row), &input, &dummy_y));
                passes.push((SPLINE_FORWARD, at(per_cell), &input, &dummy_y));
            }
            passes.push((LOG_NORMAL, per_row, &dummy, &input));
            &input
        } else {
            passes.push((LOG_NORMAL, per_row, &dummy, &input));
            // Stage t + 1 is in `src`; stage t is built in `dst`.
            let (mut src, mut dst) = (&input, &other);
            for t in (0..self.transforms).rev() {
                let at = |p: FlowParams| FlowParams {
                    t: u(t),
                    block: u(self.blocks[t]),
                    ..p
                };
                passes.push((ZERO, at(per_cell), dst, src));
                for kk in 0..d {
                    let i = if t % 2 == 0 { kk } else { d - 1 - kk };
                    passes.push((CONDITIONER, at(per_row), dst, src));
                    passes.push((
                        SPLINE_INVERSE,
                        FlowParams {
                            feature: u(i),
                            ..at(per_row)
                        },
                        dst,
                        src,
                    ));
                }
                std::mem::swap(&mut src, &mut dst);
            }
            src
        };
        passes.push((ADD_LADJ, per_row, &dummy, &dummy_y));
        let mut groups = Vec::with_capacity(passes.len());
        for (entry, params, xb, yb) in passes {
            let pipe = &self.pipes[entry];
            let uni = gpu.uniform("flow params", &params);
            let bg = gpu.bind(
                pipe,
                &[
                    (0, &uni),
                    (1, &self.weights),
                    (2, bias),
                    (3, xb),
                    (4, yb),
                    (5, &hid),
                    (6, &ladj),
                    (7, &out),
                ],
            );
            let g = if matches!(entry, SPLINE_FORWARD | ZERO) {
                g_cells
            } else {
                g_rows
            };
            groups.push((pipe.clone(), bg, g));
        }
        let list: Vec<(&wgpu::ComputePipeline, &wgpu::BindGroup, [u32; 2])> =
            groups.iter().map(|(p, b, g)| (&**p, b, *g)).collect();
        gpu.dispatch(&list);
        let lq = gpu.read::<f32>(&out, rows)?;
        let state = if inverse {
            gpu.read::<f32>(result, rows * d)?
        } else {
            Vec::new()
        };
        Ok((state, lq))
    }
}

#[cfg(test)]
mod tests {
    use crate::flow::nsf::{Nsf, NsfConfig};

    #[test]
    fn the_module_validates_for_every_depth() {
        for (d, k, hidden) in [
            (2, 5, vec![64, 64]),
            (3, 0, vec![8]),
            (5, 2, vec![16, 8, 12]),
            (21, 5, vec![64, 64]),
        ] {
            let mut c = NsfConfig::new(d, k);
            c.hidden = hidden;
            let flow = Nsf::zeros(c).unwrap();
            let src = super::module_of(&flow);
            super::super::naga_check::validate(&src);
            super::super::naga_check::check_struct::<super::FlowParams>(&src);
        }
    }
}
