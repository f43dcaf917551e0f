//! The log-joint of `atc-nyc` that CALNF maximises (thesis eq. 6.5;
//! docs/reference/systems.md, "atc-nyc", objectives).
//!
//! Default (here: a correct ELBO integrand): one z serves every day of the
//! multiset D,
//!
//!   L(u) = Σ_latents log p(z_i) + Σ_{exp coordinates} u_i
//!        + Σ_days Σ_flown [log N(y_dep; exit_dep, σ_r²) + log N(y_arr; exit_arr, σ_r²)]
//!        (+ Σ_flights [κ log P + (1 − κ) log(1 − P)] with cancellations,
//!           each log continued by a line below 10⁻⁶: [`cancellation_log_lik`]),
//!
//! the nuisance draws (service, travel, turnaround) made pathwise and their
//! densities not added. `--objective reference` gives the reference's
//! single-particle ELBO integrand instead: every sample site's log-density
//! (the priors at z without Jacobian, the cancellation site as a relaxed
//! Bernoulli at temperature 0.5 with float32 clamps, both services, both
//! observations, the travel and turnaround draws).
//!
//! Nuisance draws are Philox words: the key is derived from (seed, term,
//! particle) by one Philox block, the counter is (file row, step, day slot,
//! site), so a day repeated in D draws anew in each slot.

use super::layout::{LatentPrior, Layout};
use super::queue::{Nuisance, Observer, QueueParams, SimConfig, SimFlight, Site, simulate};
use crate::ad::Real;
use crate::diagnose::latent::NoiseKey;
use crate::rng::{box_muller, philox4x32_10, uniform_from_u32};

/// Observation and runway-use standard deviation σ_r, hours *(reference)*.
pub const OBSERVATION_SD_H: f64 = 0.1;
/// Where the default cancellation likelihood's logs are continued linearly
/// (here): below ε = 10⁻⁶ of P or of 1 − P ([`cancellation_log_lik`]).
pub const CANCEL_CLAMP: f64 = 1e-6;
/// Temperature of the reference's relaxed-Bernoulli cancellation site.
pub const RELAXED_TEMPERATURE: f64 = 0.5;
/// The word that separates this model's keys from other users of Philox.
const KEY_DOMAIN: u32 = 0x4154_4331; // "ATC1"

/// Which objective the log-joint computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjectiveKind {
    /// The correct ELBO integrand (default).
    Default,
    /// The reference's single-particle ELBO integrand.
    Reference,
}

/// Philox nuisance draws of one day slot of one evaluation.
#[derive(Clone, Copy, Debug)]
pub struct PhiloxNuisance {
    key: [u32; 2],
    step: u32,
    slot: u32,
}

impl PhiloxNuisance {
    /// The draws of day slot `slot` (its position in D) under `key`.
    pub fn new(key: NoiseKey, slot: usize) -> PhiloxNuisance {
        let w = philox4x32_10(
            [key.term, key.particle, KEY_DOMAIN, 0],
            [key.seed as u32, (key.seed >> 32) as u32],
        );
        PhiloxNuisance {
            key: [w[0], w[1]],
            step: key.step,
            slot: slot as u32,
        }
    }
    fn block(&self, row: u32, site: Site) -> [u32; 4] {
        philox4x32_10([row, self.step, self.slot, site as u32], self.key)
    }
}

impl Nuisance for PhiloxNuisance {
    fn exponential(&self, row: u32, site: Site) -> f64 {
        -uniform_from_u32(self.block(row, site)[0]).ln()
    }
    fn normal(&self, row: u32, site: Site) -> f64 {
        let w = self.block(row, site);
        box_muller(w[0], w[1]).0
    }
}

/// ln Γ(x) for the priors' shapes (Lanczos, g = 7, |error| < 1e-13 for x ≥ 1/2).
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

const HALF_LN_TAU: f64 = 0.918_938_533_204_672_8; // ½ ln 2π

/// log N(y; m, s²).
fn log_normal<R: Real>(y: R, m: R, s: R) -> R {
    let z = (y - m) / s;
    R::cst(-HALF_LN_TAU) - s.ln() - R::cst(0.5) * z * z
}

/// The latents' log prior at u; `jacobian` adds u_i of the exp coordinates.
pub fn log_prior<R: Real>(layout: &Layout, u: &[R], jacobian: bool) -> R {
    let mut total = R::zero();
    for (prior, &ui) in layout.priors.iter().zip(u) {
        match *prior {
            LatentPrior::Gamma { shape, rate } => {
                let c = shape * rate.ln() - ln_gamma(shape);
                let power = if jacobian { shape } else { shape - 1.0 };
                total += R::cst(c) + R::cst(power) * ui - R::cst(rate) * ui.exp();
            }
            LatentPrior::Normal { mean, sd } => {
                total += log_normal(ui, R::cst(mean), R::cst(sd));
            }
            LatentPrior::None => {}
        }
    }
    total
}

/// logit(clamp(x, lo, hi)) on f64 values, with the clamp's zero derivative.
fn clamped_logit<R: Real>(x: R, lo: f64, hi: f64) -> R {
    let c = if x.value() < lo {
        R::cst(lo)
    } else if x.value() > hi {
        R::cst(hi)
    } else {
        x
    };
    c.ln() - (R::one() - c).ln()
}

fn softplus_f64(x: f64) -> f64 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

/// One flight's term of the default cancellation likelihood, κ log P +
/// (1 − κ) log(1 − P), for the probability P of cancelling it.
///
/// P = 1 − (1 − p_c)·σ(…) leaves [0, 1] when p_c = exp(u) exceeds 1, and
/// reaches 0 or 1 in round-off. Each log is therefore continued below ε =
/// [`CANCEL_CLAMP`] by a line of slope 1, log x ↦ log ε − (ε − x): finite
/// everywhere, continuous, and still sloping towards the allowed range. A
/// hard clamp is flat there, so a flow whose samples crossed p_c = 1 felt
/// no pull back and stayed with every flight of that origin "certainly
/// cancelled" (two of four seeds did). The tangent at ε (slope 1/ε) pulls
/// harder but makes one stray sample cost 10⁶ nats per unit of P, which
/// swamps a held-out estimate.
pub fn cancellation_log_lik<R: Real>(p: R, cancelled: bool) -> R {
    let x = if cancelled { p } else { R::one() - p };
    if x.value() >= CANCEL_CLAMP {
        x.ln()
    } else {
        R::cst(CANCEL_CLAMP.ln()) + (x - R::cst(CANCEL_CLAMP))
    }
}

/// The reference's relaxed-Bernoulli density at the observed κ ∈ {0, 1},
/// temperature τ_c = 0.5, with torch's float32 clamps.
pub fn relaxed_bernoulli_log_prob<R: Real>(p: R, cancelled: bool) -> R {
    let eps = f64::from(f32::EPSILON); // 2⁻²³
    let tiny = f64::from(f32::MIN_POSITIVE); // 2⁻¹²⁶
    let k: f64 = if cancelled { 1.0 } else { 0.0 };
    let kc = k.clamp(tiny, 1.0 - eps);
    let x = (kc / (1.0 - kc)).ln();
    let l = clamped_logit(p, eps, 1.0 - eps);
    let d = l - R::cst(RELAXED_TEMPERATURE * x);
    let softplus_d = crate::ad::smooth::softplus(d);
    R::cst(RELAXED_TEMPERATURE.ln() + softplus_f64(x) + softplus_f64(-x)) + d
        - R::cst(2.0) * softplus_d
}

/// Sums one day's terms of the objective as the simulation reports them.
pub struct DayTerms<R> {
    kind: ObjectiveKind,
    cancellations: bool,
    sd: R,
    /// The running sum.
    pub total: R,
}

impl<R: Real> DayTerms<R> {
    /// An empty sum for `kind`.
    pub fn new(kind: ObjectiveKind, cancellations: bool) -> DayTerms<R> {
        DayTerms {
            kind,
            cancellations,
            sd: R::cst(OBSERVATION_SD_H),
            total: R::zero(),
        }
    }
    fn nuisance_normal(&mut self, mean: R, x: R) {
        if self.kind == ObjectiveKind::Reference {
            let s = mean * R::cst(super::queue::TIME_VARIATION);
            self.total += log_normal(x, mean, s);
        }
    }
}

impl<R: Real> Observer<R> for DayTerms<R> {
    fn cancellation(&mut self, flight: &SimFlight, p: R) {
        match self.kind {
            ObjectiveKind::Default if self.cancellations => {
                self.total += cancellation_log_lik(p, flight.cancelled);
            }
            ObjectiveKind::Default => {}
            ObjectiveKind::Reference => {
                self.total += relaxed_bernoulli_log_prob(p, flight.cancelled)
            }
        }
    }
    fn service(&mut self, mean: R, s: R, _e: f64) {
        if self.kind == ObjectiveKind::Reference {
            self.total += -mean.ln() - s / mean;
        }
    }
    fn departure(&mut self, flight: &SimFlight, exit: R) {
        self.total += log_normal(R::cst(flight.y_dep), exit, self.sd);
    }
    fn arrival(&mut self, flight: &SimFlight, exit: R) {
        self.total += log_normal(R::cst(flight.y_arr), exit, self.sd);
    }
    fn travel(&mut self, mean: R, tau: R, _eps: f64) {
        self.nuisance_normal(mean, tau);
    }
    fn turnaround(&mut self, mean: R, time: R, _eps: f64) {
        self.nuisance_normal(mean, time);
    }
}

/// The pieces of one log-joint evaluation.
pub struct Evaluation<'a> {
    /// Where the latents sit.
    pub layout: &'a Layout,
    /// Which objective.
    pub kind: ObjectiveKind,
    /// Whether cancellations are modelled.
    pub cancellations: bool,
    /// Simulation constants.
    pub sim: SimConfig,
    /// Airports in the network.
    pub n_airports: usize,
    /// Each item's flights, in pending order.
    pub days: &'a [Vec<SimFlight>],
}

impl Evaluation<'_> {
    /// The log-joint at u over the multiset `items`; NaN if a simulation failed.
    pub fn log_joint<R: Real>(&self, u: &[R], items: &[usize], key: NoiseKey) -> R {
        let l = self.layout;
        let exp = |idx: &[usize]| -> Vec<R> { idx.iter().map(|&i| u[i].exp()).collect() };
        let service = exp(&l.service);
        let travel = exp(&l.travel);
        let turnaround = l.turnaround.as_ref().map(|t| exp(t));
        let aircraft = l.aircraft.as_ref().map(|t| exp(t));
        let cancel: Option<Vec<R>> = l.cancel.as_ref().map(|c| {
            c.iter()
                .map(|i| i.map_or(R::zero(), |i| u[i].exp()))
                .collect()
        });
        let all = service
            .iter()
            .chain(&travel)
            .chain(turnaround.iter().flatten());
        if all
            .chain(aircraft.iter().flatten())
            .chain(cancel.iter().flatten())
            .any(|z| !z.is_finite())
        {
            return R::cst(f64::NAN);
        }
        let params = QueueParams {
            service: &service,
            travel: &travel,
            turnaround: turnaround.as_deref(),
            cancel_prob: cancel.as_deref(),
            aircraft: aircraft.as_deref(),
        };
        let mut total = log_prior(l, u, self.kind == ObjectiveKind::Default);
        for (slot, &day) in items.iter().enumerate() {
            let noise = PhiloxNuisance::new(key, slot);
            let mut terms = DayTerms::new(self.kind, self.cancellations);
            if simulate(
                &self.days[day],
                self.n_airports,
                &params,
                &self.sim,
                &noise,
                &mut terms,
            )
            .is_err()
            {
                return R::cst(f64::NAN);
            }
            total += terms.total;
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_gamma_known_values() {
        assert!((ln_gamma(1.0)).abs() < 1e-13);
        assert!((ln_gamma(4.0) - 6f64.ln()).abs() < 1e-13);
        assert!((ln_gamma(1.5) - (std::f64::consts::PI.sqrt() / 2.0).ln()).abs() < 1e-13);
    }

    #[test]
    fn relaxed_bernoulli_constant_without_cancellations() {
        // P = 0 clamps to 2⁻²³: the constant every flown flight adds.
        let eps = f64::from(f32::EPSILON);
        let x = (f64::from(f32::MIN_POSITIVE) / (1.0 - f64::from(f32::MIN_POSITIVE))).ln();
        let l = (eps / (1.0 - eps)).ln();
        let d = l - 0.5 * x;
        let want =
            0.5f64.ln() + d - 2.0 * (1.0 + d.exp()).ln() + softplus_f64(x) + softplus_f64(-x);
        let got = relaxed_bernoulli_log_prob(0.0f64, false);
        assert!((got - want).abs() < 1e-9, "{got} {want}");
    }

    #[test]
    fn cancellation_log_lik_is_continuous_and_slopes_back_beyond_one() {
        use crate::ad::Dual;
        let e = CANCEL_CLAMP;
        // Inside the range it is the log.
        assert_eq!(cancellation_log_lik(0.3f64, true), 0.3f64.ln());
        assert_eq!(cancellation_log_lik(0.3f64, false), 0.7f64.ln());
        // Continuous at the joins P = ε and P = 1 − ε.
        for (p, k) in [(e, true), (1.0 - e, false)] {
            let h = e * 1e-7;
            let (a, b) = (
                cancellation_log_lik(p - h, k),
                cancellation_log_lik(p + h, k),
            );
            assert!((a - b).abs() < 1e-6, "{a} {b}");
        }
        // Beyond P = 1 a flown flight's term is finite, falls by one nat per
        // unit of P, and its slope pulls P back down.
        for p in [1.0, 1.5, 40.0] {
            let v = cancellation_log_lik(Dual::<1>::variable(p, 0), false);
            let want = e.ln() - (p - (1.0 - e));
            assert!((v.v - want).abs() < 1e-9, "{p}: {} {want}", v.v);
            assert_eq!(v.d[0], -1.0, "{p}");
        }
        // P = 0 for a cancelled flight: finite, rising with P.
        let v = cancellation_log_lik(Dual::<1>::variable(0.0, 0), true);
        assert!((v.v - (e.ln() - e)).abs() < 1e-12 && v.d[0] == 1.0);
    }
}
