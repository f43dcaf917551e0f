//! WGSL sources of the power kernels and their composition: a prelude of the
//! network's sizes, table offsets and tolerances ([`super::net`]), the shared
//! pieces (`power_net`, `power_flow`, `power_cost`, `power_adjoint`,
//! `power_newton`) and one
//! job (`power_pair`: costs with gradients; `power_stress`: costs only),
//! concatenated by the host as the search modules are (`gpu::shaders`). Both
//! jobs share one module, so that the stages they have in common
//! (`power_newton`: [`STAGES`]) are compiled once per network.

use super::net::PowerConsts;
use crate::backend::gpu::layout::WgslStruct;

/// Network table, workspace, complex arithmetic, sin/cos (shared piece).
pub const POWER_NET: &str = include_str!("../../../../shaders/power_net.wgsl");
/// Ybus scaling, injections, Jacobian, sparse LU, Newton–Raphson (shared piece).
pub const POWER_FLOW: &str = include_str!("../../../../shaders/power_flow.wgsl");
/// Set-points and the cost with its penalties (shared piece).
pub const POWER_COST: &str = include_str!("../../../../shaders/power_cost.wgsl");
/// Gradients by one adjoint solve (shared piece).
pub const POWER_ADJOINT: &str = include_str!("../../../../shaders/power_adjoint.wgsl");
/// The dispatch parameters and the first two stages of every job (shared piece).
pub const POWER_NEWTON: &str = include_str!("../../../../shaders/power_newton.wgsl");
/// Job: costs and gradients of (θ, φ) pairs.
pub const POWER_PAIR: &str = include_str!("../../../../shaders/power_pair.wgsl");
/// Job: costs only (stress tests).
pub const POWER_STRESS: &str = include_str!("../../../../shaders/power_stress.wgsl");

/// A power kernel job: the entry point of its last stage.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PowerJob {
    /// Costs and gradients (`power_pair.wgsl`, entry `power_grad`).
    Pair,
    /// Costs only (`power_stress.wgsl`, entry `power_cost`).
    Stress,
}

impl PowerJob {
    /// The entry point of the job's last stage.
    pub fn entry(self) -> &'static str {
        match self {
            PowerJob::Pair => "power_grad",
            PowerJob::Stress => "power_cost",
        }
    }
}

/// The first two stages of every job, dispatched before its own entry point
/// (the second MAX_IT times): flat start, one Newton iteration.
pub const STAGES: [&str; 2] = ["power_begin", "power_step"];

impl PowerConsts {
    /// The module of both jobs (they share their first two stages).
    pub fn module(&self) -> String {
        let mut s = crate::backend::gpu::layout::prelude();
        s.push_str(&super::PowerParams::wgsl());
        s.push_str(&self.prelude());
        for p in [
            POWER_NET,
            POWER_FLOW,
            POWER_COST,
            POWER_ADJOINT,
            POWER_NEWTON,
            POWER_PAIR,
            POWER_STRESS,
        ] {
            s.push('\n');
            s.push_str(p);
        }
        s
    }
}
