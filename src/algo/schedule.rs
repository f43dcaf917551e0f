//! Schedules of the round loop of Algorithm 5.2.1: what each method does to
//! each population in round i. RADIUM (R1 with MALA, R0 with RMH) samples
//! both populations, R1 quenching the last R rounds (the designs, or both);
//! the baselines of section 5.3.1 replace the samplers: GD_r quenches the
//! designs against failures that never move, GD_a quenches both in turn, L2C
//! takes REINFORCE steps on both. The loop ([`super::run`]) is the same for
//! every method; only the schedule differs.

use crate::config::{Algo, Hyper};
use crate::sample::Kernel;

/// Acceptance rate below which a sampling (not quenching) phase is reported as
/// collapsed: the thesis (section 5.5) reads this as a sign of poor gradients.
pub const COLLAPSE_RATE: f64 = 0.01;

/// What a method does to each population, round by round.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Schedule {
    /// The method.
    pub algo: Algo,
    /// Kernel of the design chains outside the quenched rounds.
    pub design: Kernel,
    /// Kernel of the failure chains outside the quenched rounds; `None`: the
    /// failures keep their prior draws and there is no final prediction
    /// round (GD_r).
    pub exogenous: Option<Kernel>,
    /// R: the last R rounds quench the designs (R1 only, else 0).
    pub quench: usize,
    /// Whether the quenched rounds, and the final prediction round, quench
    /// the failures too.
    pub quench_both: bool,
    /// Whether a collapsed acceptance rate is reported (RADIUM's samplers).
    pub warn_collapse: bool,
}

impl Schedule {
    /// The schedule of `hyper.algo` with its quenching.
    pub fn of(hyper: &Hyper) -> Schedule {
        let (design, exogenous) = match hyper.algo {
            Algo::R1 => (Kernel::Mala, Some(Kernel::Mala)),
            Algo::R0 => (Kernel::Rmh, Some(Kernel::Rmh)),
            Algo::GdR => (Kernel::Quench, None),
            Algo::GdA => (Kernel::Quench, Some(Kernel::Quench)),
            Algo::L2c => (Kernel::Reinforce, Some(Kernel::Reinforce)),
        };
        let radium = !hyper.algo.is_baseline();
        let quench_allowed = hyper.algo == Algo::R1;
        Schedule {
            algo: hyper.algo,
            design,
            exogenous,
            quench: if quench_allowed { hyper.quench } else { 0 },
            quench_both: quench_allowed && hyper.quench_both,
            warn_collapse: radium,
        }
    }

    /// Whether round `i` (1-based) of `rounds` is quenched.
    pub fn quenched(&self, i: usize, rounds: usize) -> bool {
        i + self.quench > rounds
    }

    /// Kernels of the design and failure chains in round `i` of `rounds`
    /// (`None` for failures that do not move).
    pub fn kernels(&self, i: usize, rounds: usize) -> (Kernel, Option<Kernel>) {
        if self.quenched(i, rounds) {
            let exo = if self.quench_both {
                self.exogenous.map(|_| Kernel::Quench)
            } else {
                self.exogenous
            };
            (Kernel::Quench, exo)
        } else {
            (self.design, self.exogenous)
        }
    }

    /// Kernel of the final prediction round against the chosen design
    /// (`None`: no such round).
    pub fn final_kernel(&self) -> Option<Kernel> {
        if self.quench_both && self.quench > 0 {
            self.exogenous.map(|_| Kernel::Quench)
        } else {
            self.exogenous
        }
    }

    /// Kernel reported for the failure chains of a round in which they do
    /// not move (the design kernel, as the baselines always wrote).
    pub fn reported_exogenous(&self, exogenous: Option<Kernel>, design: Kernel) -> Kernel {
        exogenous.unwrap_or(design)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hyper(algo: Algo, rounds: usize, quench: usize, both: bool) -> Hyper {
        Hyper {
            algo,
            rounds,
            quench,
            quench_both: both,
            ..Hyper::default()
        }
    }

    #[test]
    fn r1_quenches_only_the_last_rounds() {
        let s = Schedule::of(&hyper(Algo::R1, 5, 2, false));
        let ks: Vec<_> = (1..=5).map(|i| s.kernels(i, 5)).collect();
        assert_eq!(ks[2], (Kernel::Mala, Some(Kernel::Mala)));
        assert_eq!(ks[3], (Kernel::Quench, Some(Kernel::Mala)));
        assert_eq!(ks[4], (Kernel::Quench, Some(Kernel::Mala)));
        assert_eq!(s.final_kernel(), Some(Kernel::Mala));
        let both = Schedule::of(&hyper(Algo::R1, 5, 2, true));
        assert_eq!(both.kernels(5, 5), (Kernel::Quench, Some(Kernel::Quench)));
        assert_eq!(both.final_kernel(), Some(Kernel::Quench));
    }

    #[test]
    fn r0_and_baselines_never_quench_by_schedule() {
        let r0 = Schedule::of(&hyper(Algo::R0, 5, 5, true));
        assert_eq!(r0.kernels(5, 5), (Kernel::Rmh, Some(Kernel::Rmh)));
        assert_eq!(r0.final_kernel(), Some(Kernel::Rmh));
        let gdr = Schedule::of(&hyper(Algo::GdR, 5, 5, true));
        assert_eq!(gdr.kernels(5, 5), (Kernel::Quench, None));
        assert_eq!(gdr.final_kernel(), None);
        assert!(!gdr.warn_collapse);
        let l2c = Schedule::of(&hyper(Algo::L2c, 5, 1, false));
        assert_eq!(
            l2c.kernels(5, 5),
            (Kernel::Reinforce, Some(Kernel::Reinforce))
        );
    }
}
