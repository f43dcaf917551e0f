//! Device-resident buffers: the memory model of an engine whose data stays
//! where it is computed across dispatches, moved only by explicit uploads
//! and read-backs.
//!
//! A [`Device`] owns buffers of its own type ([`Device::Buffer`]); the host
//! sees their contents only through [`Device::read`]. A sampler phase (thesis
//! Algorithm 5.2.1, lines 4–5) uploads its population once
//! ([`Population::upload`]), runs every dispatch of the phase against the
//! resident buffers, and reads the chains back once at the end
//! ([`Population::read_into`]); later work (rendered images, network weights,
//! intermediate activations) can be kept resident the same way.
//!
//! [`Host`] is the device that is the host's own memory (buffers are
//! `Vec<T>`); the GPU engine implements [`Device`] on its wgpu device
//! (`backend::gpu::device::Gpu`).

use crate::error::Result;
use crate::sample::Chains;
use bytemuck::Pod;

/// A place that holds buffers and computes on them.
pub trait Device {
    /// A buffer of `len` values of `T` held by the device.
    type Buffer<T: Pod>;
    /// A new buffer holding `data`.
    fn upload<T: Pod>(&self, label: &str, data: &[T]) -> Self::Buffer<T>;
    /// A new buffer of `len` zeros.
    fn zeros<T: Pod>(&self, label: &str, len: usize) -> Self::Buffer<T>;
    /// The buffer's values, copied to the host.
    fn read<T: Pod>(&self, buf: &Self::Buffer<T>) -> Result<Vec<T>>;
    /// The number of values the buffer holds.
    fn len<T: Pod>(&self, buf: &Self::Buffer<T>) -> usize;
}

/// The host's own memory as a device: uploads copy, read-backs copy.
#[derive(Clone, Copy, Debug, Default)]
pub struct Host;

impl Device for Host {
    type Buffer<T: Pod> = Vec<T>;
    fn upload<T: Pod>(&self, _label: &str, data: &[T]) -> Vec<T> {
        data.to_vec()
    }
    fn zeros<T: Pod>(&self, _label: &str, len: usize) -> Vec<T> {
        vec![T::zeroed(); len]
    }
    fn read<T: Pod>(&self, buf: &Vec<T>) -> Result<Vec<T>> {
        Ok(buf.clone())
    }
    fn len<T: Pod>(&self, buf: &Vec<T>) -> usize {
        buf.len()
    }
}

/// A population of chains resident on a device, in `f32`: states, ℓ and the
/// clipped ∇ℓ, as a sampler phase's dispatches read and write them.
pub struct Population<D: Device> {
    /// Chains.
    pub n: usize,
    /// Dimension of each state.
    pub dim: usize,
    /// States, row-major (n × dim).
    pub state: D::Buffer<f32>,
    /// ℓ of each chain.
    pub logp: D::Buffer<f32>,
    /// ∇ℓ of each chain, row-major (n × dim).
    pub grad: D::Buffer<f32>,
}

impl<D: Device> Population<D> {
    /// Uploads the chains' states; ℓ and ∇ℓ start at zero, for the phase's
    /// first dispatch to compute.
    pub fn upload(dev: &D, chains: &Chains) -> Population<D> {
        let x: Vec<f32> = chains.x.iter().map(|&v| v as f32).collect();
        Population {
            n: chains.n,
            dim: chains.dim,
            state: dev.upload("state", &x),
            logp: dev.zeros("log-density", chains.n),
            grad: dev.zeros("gradient", chains.n * chains.dim),
        }
    }

    /// Reads states, ℓ and ∇ℓ back into `chains`, widened to `f64`.
    pub fn read_into(&self, dev: &D, chains: &mut Chains) -> Result<()> {
        let wide = |b: &D::Buffer<f32>| -> Result<Vec<f64>> {
            Ok(dev.read(b)?.into_iter().map(f64::from).collect())
        };
        let (x, lp, gr) = (wide(&self.state)?, wide(&self.logp)?, wide(&self.grad)?);
        (chains.x, chains.logp, chains.grad) = (x, lp, gr);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_population_round_trips_through_the_host_device_in_f32() {
        let chains = Chains::new(vec![0.1, -2.5, 3.0, 1e-3], 2);
        let pop = Population::upload(&Host, &chains);
        assert_eq!((pop.n, pop.dim), (2, 2));
        assert_eq!(Host.len(&pop.state), 4);
        assert_eq!(Host.len(&pop.logp), 2);
        let mut back = Chains::new(vec![0.0; 4], 2);
        pop.read_into(&Host, &mut back).unwrap();
        let want: Vec<f64> = chains.x.iter().map(|&v| v as f32 as f64).collect();
        assert_eq!(back.x, want);
        assert_eq!(back.logp, vec![0.0; 2]);
        assert_eq!(back.grad, vec![0.0; 4]);
    }
}
