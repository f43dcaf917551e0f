//! `--backend` of the commands that sample or score a trained diagnosis
//! flow at volume (`posterior`, `score`): the CPU `f64` reference by
//! default, or the neural spline flow's `f32` kernels on a GPU
//! ([`crate::backend::gpu::flow`]) for batches of 10⁵–10⁶ points.

use crate::cli::common::BackendKind;
use crate::diagnose::flows::AnyFlow;
use crate::error::{Error, Result};

/// Where a flow command computes.
pub enum FlowBackend {
    /// The CPU, in `f64`.
    Cpu,
    /// A GPU, in `f32`.
    #[cfg(feature = "gpu")]
    Gpu(Box<crate::backend::gpu::GpuEngine>),
}

/// The backend `kind` names for `flow`: `cpu` the CPU; `gpu` any adapter
/// (an error naming what was searched when there is none, and for a flow
/// without GPU kernels, the continuous one); `auto` a hardware GPU for a
/// spline flow if there is one, else the CPU.
pub fn select(kind: BackendKind, flow: &AnyFlow) -> Result<FlowBackend> {
    let nsf = matches!(flow, AnyFlow::Nsf(_));
    match kind {
        BackendKind::Cpu => Ok(FlowBackend::Cpu),
        BackendKind::Gpu if !nsf => Err(Error::input(
            "--backend gpu: the GPU kernels cover the neural spline flow; this run's flow is the \
             continuous one (cnf): use --backend cpu",
        )),
        #[cfg(feature = "gpu")]
        BackendKind::Gpu => Ok(FlowBackend::Gpu(Box::new(
            crate::backend::gpu::GpuEngine::require()?,
        ))),
        #[cfg(not(feature = "gpu"))]
        BackendKind::Gpu => Err(Error::input(
            "--backend gpu: this failmode was built without the gpu feature",
        )),
        #[cfg(feature = "gpu")]
        BackendKind::Auto if nsf && crate::backend::may_have_hardware_gpu() => {
            use crate::backend::gpu::{GpuEngine, device::Want};
            Ok(match GpuEngine::open(Want::Hardware, false)? {
                Some(g) => {
                    let (device, driver) = g.gpu.describe();
                    eprintln!("backend auto: using GPU {device} ({driver}, f32)");
                    FlowBackend::Gpu(Box::new(g))
                }
                None => FlowBackend::Cpu,
            })
        }
        BackendKind::Auto => Ok(FlowBackend::Cpu),
    }
}

/// The spline flow inside `flow` (the GPU backend only takes spline flows).
#[cfg(feature = "gpu")]
pub fn spline(flow: &AnyFlow) -> Result<&crate::flow::Nsf> {
    match flow {
        AnyFlow::Nsf(f) => Ok(f),
        AnyFlow::Cnf(_) => Err(Error::input(
            "--backend gpu: the GPU kernels cover the neural spline flow only",
        )),
    }
}
