//! Power grids: MATPOWER cases, AC power flow with implicit tangents, and the
//! security-constrained dispatch system of thesis section 5.4.1 (appendix B.1.1).
//!
//! - [`case`]: the MATPOWER `.m` case format, parsed with line/column errors
//!   and validated (isolated buses, reference bus, dangling branches);
//! - [`network`]: per-unit data and Ybus as MATPOWER's `makeYbus` builds it;
//! - [`sparse`]: the fixed-pattern sparse LU of the Newton Jacobian;
//! - [`flow`]: Newton–Raphson power flow, `runpf`-style results, tangents and
//!   adjoint gradients by implicit differentiation;
//! - [`dispatch`]: the `power-14` / `power-57` systems (design = dispatch,
//!   exogenous = line states, cost = generation cost + constraint penalties);
//! - [`layout`]: a deterministic force-directed drawing of a network.
//!
//! A power run folder is read back by [`crate::report::power`]; the network
//! picture of a failure (Fig. 5.12) is [`crate::plot::network`].

pub mod case;
pub mod complex;
pub mod dispatch;
pub mod flow;
pub mod layout;
pub mod network;
pub mod sparse;
