//! WGSL sources of the power kernels and their composition: a prelude of the
//! network's sizes, table offsets and tolerances ([`super::net`]), the shared
//! pieces (`power_net`, `power_flow`, `power_cost`, `power_adjoint`) and one
//! job (`power_pair`: costs with gradients; `power_stress`: costs only),
//! concatenated by the host as the search modules are (`gpu::shaders`). Each
//! job has the three entry points of [`ENTRIES`].

use super::net::PowerConsts;

/// Network table, workspace, complex arithmetic, sin/cos (shared piece).
pub const POWER_NET: &str = include_str!("../../../../shaders/power_net.wgsl");
/// Ybus scaling, injections, Jacobian, sparse LU, Newton–Raphson (shared piece).
pub const POWER_FLOW: &str = include_str!("../../../../shaders/power_flow.wgsl");
/// Set-points and the cost with its penalties (shared piece).
pub const POWER_COST: &str = include_str!("../../../../shaders/power_cost.wgsl");
/// Gradients by one adjoint solve (shared piece).
pub const POWER_ADJOINT: &str = include_str!("../../../../shaders/power_adjoint.wgsl");
/// Job: costs and gradients of (θ, φ) pairs.
pub const POWER_PAIR: &str = include_str!("../../../../shaders/power_pair.wgsl");
/// Job: costs only (stress tests).
pub const POWER_STRESS: &str = include_str!("../../../../shaders/power_stress.wgsl");

/// A power kernel job.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PowerJob {
    /// Costs and gradients (`power_pair.wgsl`).
    Pair,
    /// Costs only (`power_stress.wgsl`).
    Stress,
}

/// The entry points of every power job, dispatched in this order (the
/// middle one MAX_IT times): flat start, one Newton iteration, cost (and
/// gradient).
pub const ENTRIES: [&str; 3] = ["power_begin", "power_step", "power_end"];

impl PowerConsts {
    /// The complete module of a job.
    pub fn module(&self, job: PowerJob) -> String {
        let mut s = self.prelude();
        let pieces: &[&str] = match job {
            PowerJob::Pair => &[POWER_NET, POWER_FLOW, POWER_COST, POWER_ADJOINT, POWER_PAIR],
            PowerJob::Stress => &[POWER_NET, POWER_FLOW, POWER_COST, POWER_STRESS],
        };
        for p in pieces {
            s.push('\n');
            s.push_str(p);
        }
        s
    }
}
