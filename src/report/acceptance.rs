//! The acceptance rates of a sweep's two populations per round (the design
//! chains of the repair phase and the failure chains of the prediction
//! phase, Algorithm 5.2.1), mean over seeds per method: the thesis's section
//! 5.5 reads a falling R1 acceptance rate as a sign of poor gradients (the
//! renderer's, on the vision systems). Methods that take every step
//! (gradient descent, L2C, quenched rounds) show 1; a population redrawn
//! from its prior instead of proposed (GD_r's failures) shows "—".

use crate::algo::compare::Job;
use crate::config::Algo;
use crate::stats::empirical::mean_sd;
use std::fmt::Write as _;

/// The rounds shown: every round up to 12, else about ten evenly spaced
/// rounds with the first and the last.
fn shown(rounds: usize) -> Vec<usize> {
    if rounds <= 12 {
        return (1..=rounds).collect();
    }
    let every = rounds.div_ceil(10);
    let mut v: Vec<usize> = std::iter::once(1)
        .chain((every..rounds).step_by(every))
        .collect();
    v.push(rounds);
    v.dedup();
    v
}

/// Mean over the seeds of `algo` that reached round `k` of an acceptance
/// rate (`design`: the repair phase's, else the prediction phase's); NaN
/// where no seed reached it or no proposal was made.
fn rate(jobs: &[Job], algo: Algo, k: usize, design: bool) -> f64 {
    let xs: Vec<f64> = jobs
        .iter()
        .filter(|j| j.algo == algo)
        .filter_map(|j| j.result.rounds.iter().find(|m| m.round == k))
        .map(|m| {
            if design {
                m.design_stats.rate()
            } else {
                m.exogenous_stats.rate()
            }
        })
        .filter(|r| r.is_finite())
        .collect();
    mean_sd(&xs).0
}

/// `compare.md`'s section of acceptance rates: one row per shown round, one
/// column per method with "θ / φ" (design / failure population), mean over
/// seeds.
pub fn acceptance_md(algos: &[Algo], jobs: &[Job]) -> String {
    let rounds = jobs
        .iter()
        .flat_map(|j| j.result.rounds.iter().map(|m| m.round))
        .max()
        .unwrap_or(0);
    let mut s = String::new();
    if rounds == 0 {
        return s;
    }
    let _ = writeln!(
        s,
        "\nAcceptance rates per round, design population θ / failure population φ, mean \
         over seeds (gradient descent, L2C and quenched rounds take every step; — where a \
         population is redrawn, not proposed):\n"
    );
    let _ = write!(s, "| round |");
    for a in algos {
        let _ = write!(s, " {} |", a.name());
    }
    let _ = write!(s, "\n|---|");
    for _ in algos {
        let _ = write!(s, "---|");
    }
    s.push('\n');
    let cell = |x: f64| {
        if x.is_finite() {
            format!("{x:.2}")
        } else {
            "—".to_string()
        }
    };
    for k in shown(rounds) {
        let _ = write!(s, "| {k} |");
        for &a in algos {
            let _ = write!(
                s,
                " {} / {} |",
                cell(rate(jobs, a, k, true)),
                cell(rate(jobs, a, k, false))
            );
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::shown;

    #[test]
    fn short_runs_show_every_round_and_long_ones_about_ten() {
        assert_eq!(shown(5), vec![1, 2, 3, 4, 5]);
        assert_eq!(shown(50), vec![1, 5, 10, 15, 20, 25, 30, 35, 40, 45, 50]);
        assert_eq!(shown(13), vec![1, 2, 4, 6, 8, 10, 12, 13]);
    }
}
