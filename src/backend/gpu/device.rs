//! Adapter and device selection (docs/reference/semantics.md#backends).
//!
//! * `auto`: a hardware adapter (discrete, integrated or virtual GPU) if any;
//!   otherwise none, and the caller falls back to the CPU.
//! * `gpu`: any adapter, software ones (lavapipe, llvmpipe) included; with
//!   none, an error naming the backends that were searched.
//!
//! Under MPI each rank takes the adapter of its local rank among the
//! machine's adapters of the best kind, so `mpirun -n 4` on a machine with
//! four GPUs puts one rank on each; a rank that sees a single adapter
//! takes it, and too few adapters for the ranks is an error (`per_rank`).
//!
//! The device is requested with the adapter's own limits, so large
//! populations can use what the hardware offers; [`Gpu::limits`] is what
//! memory checks compare against.

use crate::error::{Error, Result};

/// Which adapters are acceptable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Want {
    /// Hardware adapters only.
    Hardware,
    /// Any adapter, software included.
    Any,
}

/// A device and its queue, with what the adapter says about itself; clones
/// share the device.
#[derive(Clone)]
pub struct Gpu {
    /// The logical device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// Adapter name, driver, backend and type.
    pub info: wgpu::AdapterInfo,
    /// The limits the device was created with.
    pub limits: wgpu::Limits,
}

fn is_hardware(t: wgpu::DeviceType) -> bool {
    matches!(
        t,
        wgpu::DeviceType::DiscreteGpu
            | wgpu::DeviceType::IntegratedGpu
            | wgpu::DeviceType::VirtualGpu
    )
}

fn rank(t: wgpu::DeviceType) -> u8 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

/// The loop iterations one shader invocation may run on llvmpipe (lavapipe),
/// all its loops together, before the driver silently stops them (Mesa's
/// `LP_MAX_TGSI_LOOP_ITERATIONS`); [`Gpu::loop_limited`].
pub const LOOP_BOUND: u64 = 65_535;

/// The backends searched, for messages.
pub const SEARCHED: &str = "Vulkan, Metal and DX12 adapters (wgpu 30)";

/// One GPU per rank: of the adapters of the best kind (the first of the
/// sorted list, e.g. every discrete GPU), the one at `local_rank`, so the
/// ranks on one machine spread over its GPUs. A single process (local rank
/// 0) takes the best adapter, as always. Where a rank sees exactly one
/// adapter it takes it (the launcher gave the rank its own GPU, as Slurm's
/// `--gpus-per-task=1` does, or the ranks share the machine's one GPU).
/// Where it sees several but fewer than its local rank needs, the ranks
/// would have to share GPUs unevenly: an error saying how many ranks per
/// machine fit.
fn per_rank(adapters: Vec<wgpu::Adapter>, local_rank: usize) -> Result<Option<wgpu::Adapter>> {
    let Some(first) = adapters.first() else {
        return Ok(None);
    };
    let best = first.get_info().device_type;
    let mut same: Vec<wgpu::Adapter> = adapters
        .into_iter()
        .filter(|a| a.get_info().device_type == best)
        .collect();
    let n = same.len();
    if let Some(k) = adapter_of_rank(n, local_rank) {
        return Ok(Some(same.swap_remove(k)));
    }
    let names: Vec<String> = same.iter().map(|a| a.get_info().name).collect();
    Err(Error::input(format!(
        "--backend: local rank {local_rank} has no GPU of its own: this machine shows {n} \
         {best:?} adapters ({}) to each rank, one per rank; start at most {n} ranks per \
         machine (e.g. srun --ntasks-per-node={n} --gpus-per-task=1) or use --backend cpu",
        names.join(", ")
    )))
}

/// Which of `n ≥ 1` adapters local rank `local_rank` takes ([`per_rank`]):
/// its own, or the only one; `None` where it has none of its own.
fn adapter_of_rank(n: usize, local_rank: usize) -> Option<usize> {
    match n {
        1 => Some(0),
        _ if local_rank < n => Some(local_rank),
        _ => None,
    }
}

impl Gpu {
    /// Opens the best acceptable adapter; `Ok(None)` when there is none.
    pub fn open(want: Want) -> Result<Option<Gpu>> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle());
        let mut adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
        adapters.retain(|a| want == Want::Any || is_hardware(a.get_info().device_type));
        adapters.sort_by_key(|a| rank(a.get_info().device_type));
        let Some(adapter) = per_rank(adapters, crate::dist::world().local_rank())? else {
            return Ok(None);
        };
        let info = adapter.get_info();
        let limits = adapter.limits();
        let desc = wgpu::DeviceDescriptor {
            label: Some("failmode"),
            required_limits: limits.clone(),
            ..Default::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&desc)).map_err(|e| {
            Error::runtime(format!(
                "GPU adapter {}: cannot open a device: {e}",
                info.name
            ))
        })?;
        Ok(Some(Gpu {
            device,
            queue,
            info,
            limits,
        }))
    }

    /// Opens an adapter or explains which were looked for.
    pub fn require(want: Want) -> Result<Gpu> {
        Gpu::open(want)?.ok_or_else(|| {
            Error::runtime(format!(
                "--backend gpu: no GPU adapter found (searched {SEARCHED}, software adapters \
                 included); install a Vulkan driver (e.g. mesa-vulkan-drivers for lavapipe) \
                 or use --backend cpu"
            ))
        })
    }

    /// `name (type), driver, backend` for manifests.
    pub fn describe(&self) -> (String, String) {
        let i = &self.info;
        (
            format!("{} ({:?})", i.name, i.device_type),
            format!("{} {} ({:?})", i.driver, i.driver_info, i.backend),
        )
    }

    /// Whether the driver bounds the loop iterations of one shader
    /// invocation: llvmpipe (lavapipe) shares one counter among all loops
    /// of an invocation and silently stops them after 65535 iterations
    /// (Mesa's `LP_MAX_TGSI_LOOP_ITERATIONS`). Kernels with long nested
    /// loops then run in windows (formation_chunk.wgsl).
    pub fn loop_limited(&self) -> bool {
        self.info.name.to_lowercase().contains("llvmpipe")
    }

    /// Whether the adapter is a software one.
    pub fn is_software(&self) -> bool {
        !is_hardware(self.info.device_type)
    }
}

#[cfg(test)]
mod tests {
    use super::adapter_of_rank;

    #[test]
    fn each_local_rank_takes_its_own_adapter_or_the_only_one() {
        // Four GPUs, four ranks on the machine: one each.
        let four: Vec<_> = (0..4).map(|r| adapter_of_rank(4, r)).collect();
        assert_eq!(four, vec![Some(0), Some(1), Some(2), Some(3)]);
        // One visible adapter (bound by the launcher, or shared): taken.
        assert_eq!(adapter_of_rank(1, 0), Some(0));
        assert_eq!(adapter_of_rank(1, 5), Some(0));
        // Two GPUs and a third local rank: none of its own.
        assert_eq!(adapter_of_rank(2, 2), None);
    }
}
