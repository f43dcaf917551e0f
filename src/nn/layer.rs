//! The contract of a layer: a forward pass y = f(θ_layer, x) and its
//! vector–Jacobian product (x̄ += (∂y/∂x)ᵀȳ, θ̄ += (∂y/∂θ)ᵀȳ) on one item,
//! and the same over a batch of items held batch-major, items in parallel.

use super::Float;
use rayon::prelude::*;

/// One layer on flat buffers: parameters `p` (its slice of θ, weight then
/// bias), input `x`, output `y`.
pub trait Layer: Sync {
    /// Values of one item's input.
    fn input_len(&self) -> usize;
    /// Values of one item's output.
    fn output_len(&self) -> usize;
    /// Entries of θ the layer owns.
    fn param_len(&self) -> usize;
    /// Multiply-adds of one item's forward pass.
    fn macs(&self) -> usize;
    /// y = f(p, x) (overwrites `y`).
    fn forward<T: Float>(&self, p: &[T], x: &[T], y: &mut [T]);
    /// x̄ += (∂y/∂x)ᵀȳ and p̄ += (∂y/∂p)ᵀȳ, given the forward pass's `x`
    /// and `y`.
    fn vjp<T: Float>(&self, p: &[T], x: &[T], y: &[T], ybar: &[T], xbar: &mut [T], pbar: &mut [T]);
    /// ẏ = (∂y/∂p)·ṗ + (∂y/∂x)·ẋ (overwrites `ydot`), the forward tangent
    /// of the pass that gave `x` and `y`.
    #[allow(clippy::too_many_arguments)]
    fn jvp<T: Float>(&self, p: &[T], pdot: &[T], x: &[T], xdot: &[T], y: &[T], ydot: &mut [T]);

    /// The forward pass of every item of a batch-major `x`, into a
    /// batch-major `y`; `p` is one parameter vector shared by the items.
    fn forward_batch<T: Float>(&self, p: &[T], x: &[T], y: &mut [T]) {
        let (ni, no) = (self.input_len(), self.output_len());
        y.par_chunks_mut(no)
            .zip(x.par_chunks(ni))
            .for_each(|(y, x)| self.forward(p, x, y));
    }

    /// The VJP of every item: x̄ (batch-major) and p̄ per item (batch ×
    /// param_len), both accumulated.
    fn vjp_batch<T: Float>(
        &self,
        p: &[T],
        x: &[T],
        y: &[T],
        ybar: &[T],
        xbar: &mut [T],
        pbar: &mut [T],
    ) {
        let (ni, no, np) = (self.input_len(), self.output_len(), self.param_len());
        let items = xbar.len() / ni.max(1);
        assert_eq!(
            pbar.len(),
            items * np,
            "vjp_batch: p̄ holds one row per item"
        );
        let inputs = x
            .par_chunks(ni)
            .zip(y.par_chunks(no))
            .zip(ybar.par_chunks(no));
        if np == 0 {
            // A layer without parameters still pulls back every item.
            xbar.par_chunks_mut(ni)
                .zip(inputs)
                .for_each(|(xb, ((x, y), yb))| self.vjp(p, x, y, yb, xb, &mut []));
            return;
        }
        xbar.par_chunks_mut(ni)
            .zip(pbar.par_chunks_mut(np))
            .zip(inputs)
            .for_each(|((xb, pb), ((x, y), yb))| self.vjp(p, x, y, yb, xb, pb));
    }
}
