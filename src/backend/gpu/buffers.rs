//! Buffers and dispatch helpers: storage and uniform buffers from host
//! slices, one-shot compute passes, and blocking read-back; and the wgpu
//! device as a [`Device`] whose typed buffers ([`GpuBuffer`]) stay on the
//! GPU until read back.

use super::device::Gpu;
use crate::backend::resident::Device;
use crate::error::{Error, GpuError, Result};
use std::marker::PhantomData;
use wgpu::util::DeviceExt;

/// A storage buffer of `len` values of `T` on the GPU.
pub struct GpuBuffer<T> {
    raw: wgpu::Buffer,
    len: usize,
    _values: PhantomData<T>,
}

impl<T> GpuBuffer<T> {
    /// The wgpu buffer, for binding it to a kernel.
    pub fn raw(&self) -> &wgpu::Buffer {
        &self.raw
    }
}

impl Device for Gpu {
    type Buffer<T: bytemuck::Pod> = GpuBuffer<T>;
    fn upload<T: bytemuck::Pod>(&self, label: &str, data: &[T]) -> GpuBuffer<T> {
        GpuBuffer {
            raw: self.storage(label, data),
            len: data.len(),
            _values: PhantomData,
        }
    }
    fn zeros<T: bytemuck::Pod>(&self, label: &str, len: usize) -> GpuBuffer<T> {
        GpuBuffer {
            raw: self.storage_zeroed(label, (len * std::mem::size_of::<T>()) as u64),
            len,
            _values: PhantomData,
        }
    }
    fn read<T: bytemuck::Pod>(&self, buf: &GpuBuffer<T>) -> Result<Vec<T>> {
        Gpu::read(self, &buf.raw, buf.len)
    }
    fn len<T: bytemuck::Pod>(&self, buf: &GpuBuffer<T>) -> usize {
        buf.len
    }
}

/// Buffer usages of a storage buffer that is written by the host, read and
/// written by kernels, and copied out.
pub const STORAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE
    .union(wgpu::BufferUsages::COPY_DST)
    .union(wgpu::BufferUsages::COPY_SRC);

impl Gpu {
    /// A storage buffer holding `data` (at least 4 bytes: empty slices get a
    /// zero word, since zero-sized bindings are invalid).
    pub fn storage<T: bytemuck::Pod>(&self, label: &str, data: &[T]) -> wgpu::Buffer {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        let zero = [0u8; 16];
        let contents = if bytes.is_empty() { &zero[..] } else { bytes };
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: STORAGE,
            })
    }
    /// A zeroed storage buffer of `bytes` bytes (rounded up to 16).
    pub fn storage_zeroed(&self, label: &str, bytes: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: bytes.max(16).div_ceil(16) * 16,
            usage: STORAGE,
            mapped_at_creation: false,
        })
    }
    /// A uniform buffer holding one Pod struct.
    pub fn uniform<T: bytemuck::Pod>(&self, label: &str, value: &T) -> wgpu::Buffer {
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytemuck::bytes_of(value),
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            })
    }
    /// A bind group of `pipeline`'s group 0 with (binding, buffer) pairs.
    pub fn bind(
        &self,
        pipeline: &wgpu::ComputePipeline,
        entries: &[(u32, &wgpu::Buffer)],
    ) -> wgpu::BindGroup {
        let layout = pipeline.get_bind_group_layout(0);
        let e: Vec<wgpu::BindGroupEntry> = entries
            .iter()
            .map(|(b, buf)| wgpu::BindGroupEntry {
                binding: *b,
                resource: buf.as_entire_binding(),
            })
            .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &layout,
            entries: &e,
        })
    }
    /// Records one compute pass per (pipeline, bind group, workgroups) and
    /// submits them in order.
    pub fn dispatch(&self, passes: &[(&wgpu::ComputePipeline, &wgpu::BindGroup, [u32; 2])]) {
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        for (p, bg, [x, y]) in passes {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: None,
                timestamp_writes: None,
            });
            pass.set_pipeline(p);
            pass.set_bind_group(0, *bg, &[]);
            pass.dispatch_workgroups(*x, *y, 1);
        }
        self.queue.submit(Some(enc.finish()));
    }
    /// Copies `runs` runs of `len` values from `src` to `dst` on the device,
    /// in one submission and without a kernel: run k starts at value
    /// k·`src_stride` of `src` and lands at value k·`dst_stride` of `dst`
    /// (one channel of a batch of frames gathered into a policy's input, or
    /// a policy's input adjoint scattered back into a frame's layout). An
    /// error if a run falls outside either buffer or is not a whole number
    /// of 4-byte words.
    pub fn copy_runs<T: bytemuck::Pod>(
        &self,
        src: &GpuBuffer<T>,
        src_stride: usize,
        dst: &GpuBuffer<T>,
        dst_stride: usize,
        len: usize,
        runs: usize,
    ) -> Result<()> {
        let size = std::mem::size_of::<T>();
        let fits =
            |stride: usize, buf_len: usize| runs == 0 || (runs - 1) * stride + len <= buf_len;
        if (len * size) % 4 != 0 || (src_stride * size) % 4 != 0 || (dst_stride * size) % 4 != 0 {
            return Err(Error::runtime(format!(
                "device copy: runs of {len} values of {size} bytes are not whole words"
            )));
        }
        if !fits(src_stride, src.len) || !fits(dst_stride, dst.len) {
            return Err(Error::runtime(format!(
                "device copy: {runs} runs of {len} values (strides {src_stride}, {dst_stride}) \
                 do not fit buffers of {} and {} values",
                src.len, dst.len
            )));
        }
        if runs == 0 || len == 0 {
            return Ok(());
        }
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        for k in 0..runs {
            enc.copy_buffer_to_buffer(
                &src.raw,
                (k * src_stride * size) as u64,
                &dst.raw,
                (k * dst_stride * size) as u64,
                (len * size) as u64,
            );
        }
        self.queue.submit(Some(enc.finish()));
        Ok(())
    }
    /// Copies `count` values of type T from the start of `src` to the host.
    pub fn read<T: bytemuck::Pod>(&self, src: &wgpu::Buffer, count: usize) -> Result<Vec<T>> {
        let bytes = (count * std::mem::size_of::<T>()) as u64;
        if bytes == 0 {
            return Ok(Vec::new());
        }
        let size = bytes.div_ceil(4) * 4;
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("read-back"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        enc.copy_buffer_to_buffer(src, 0, &staging, 0, size);
        self.queue.submit(Some(enc.finish()));
        let slice = staging.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        let failed = |msg: String| Error::from(GpuError::Device(msg));
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| failed(format!("waiting for the device failed: {e}")))?;
        rx.recv()
            .map_err(|_| failed("read-back was dropped".into()))?
            .map_err(|e| failed(format!("cannot map the read-back buffer: {e}")))?;
        let view = slice
            .get_mapped_range()
            .map_err(|e| failed(format!("cannot read the mapped buffer: {e:?}")))?;
        let out = bytemuck::cast_slice::<u8, T>(&view[..bytes as usize]).to_vec();
        drop(view);
        staging.unmap();
        Ok(out)
    }
    /// Copies `count` `f32` values from the start of `src` and widens them to
    /// `f64`, the host's precision.
    pub fn read_f64(&self, src: &wgpu::Buffer, count: usize) -> Result<Vec<f64>> {
        Ok(self
            .read::<f32>(src, count)?
            .into_iter()
            .map(f64::from)
            .collect())
    }
}

/// Workgroup grid for `n` invocations of `wg` each: (x, y) with x at most the
/// per-dimension limit, and the invocations per grid row (x·wg).
pub fn grid(n: usize, wg: u32, max_dim: u32) -> Result<([u32; 2], u32)> {
    let groups = n.div_ceil(wg as usize).max(1);
    let x = groups.min(max_dim as usize);
    let y = groups.div_ceil(x);
    if y > max_dim as usize {
        return Err(GpuError::Grid {
            what: format!("{n} invocations in {groups} workgroups"),
            count: n as u64,
            limit: max_dim as u64 * max_dim as u64 * wg as u64,
        }
        .into());
    }
    Ok(([x as u32, y as u32], x as u32 * wg))
}
