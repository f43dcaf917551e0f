//! Where each latent of `atc-nyc` sits in u, what its prior is and what it
//! is called (docs/reference/systems.md, "atc-nyc", latents).
//!
//! - default, D = 19 (here: a latent is kept iff it enters the likelihood):
//!   [service × 7 airports | travel × 12 routes], all z = exp(u);
//! - with cancellations, D = 22: log p_c of the 3 origins after the service
//!   block, taken raw (no Jacobian);
//! - the reference layout, D = 63: [turnaround × 7 | service × 7 |
//!   travel 7 × 7 row-major by (origin, destination), diagonal included];
//!   with cancellations, D = 77: [turnaround | service | log aircraft |
//!   log p_c | travel], the two middle blocks raw.
//!
//! Priors *(reference; shape and rate, hours)*: mean service time
//! Gamma(1.5, 10), mean travel time Gamma(4, 1.25), mean turnaround time
//! Gamma(1, 2), log p_c ~ N(−3, 1), log aircraft ~ N(0, 1); the diagonal
//! travel coordinates have none.

use super::network::Network;

/// The prior of one latent coordinate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LatentPrior {
    /// z = exp(u) ~ Gamma(shape, rate).
    Gamma {
        /// Shape.
        shape: f64,
        /// Rate (1/hours).
        rate: f64,
    },
    /// u ~ N(mean, sd²), taken raw.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        sd: f64,
    },
    /// No prior (enters nothing but log q).
    None,
}

/// Mean service time prior *(reference)*.
pub const SERVICE_PRIOR: LatentPrior = LatentPrior::Gamma {
    shape: 1.5,
    rate: 10.0,
};
/// Mean travel time prior *(reference)*.
pub const TRAVEL_PRIOR: LatentPrior = LatentPrior::Gamma {
    shape: 4.0,
    rate: 1.25,
};
/// Mean turnaround time prior *(reference)*.
pub const TURNAROUND_PRIOR: LatentPrior = LatentPrior::Gamma {
    shape: 1.0,
    rate: 2.0,
};
/// log p_c prior *(reference)*.
pub const CANCEL_PRIOR: LatentPrior = LatentPrior::Normal {
    mean: -3.0,
    sd: 1.0,
};
/// log initial aircraft prior *(reference)*.
pub const AIRCRAFT_PRIOR: LatentPrior = LatentPrior::Normal { mean: 0.0, sd: 1.0 };

/// Indices into u of every latent the simulation reads.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// u index of each airport's log mean service time.
    pub service: Vec<usize>,
    /// u index of each route's log mean travel time.
    pub travel: Vec<usize>,
    /// u index of each airport's log mean turnaround time (reference layout).
    pub turnaround: Option<Vec<usize>>,
    /// u index of each airport's log p_c; `None` for an airport without one
    /// (p_c = 0).
    pub cancel: Option<Vec<Option<usize>>>,
    /// u index of each airport's log initial aircraft (reference layout with
    /// cancellations).
    pub aircraft: Option<Vec<usize>>,
    /// The prior of each coordinate.
    pub priors: Vec<LatentPrior>,
    /// The name of each coordinate (a CSV column).
    pub names: Vec<String>,
}

impl Layout {
    /// D.
    pub fn dim(&self) -> usize {
        self.priors.len()
    }

    fn push(&mut self, name: String, prior: LatentPrior) -> usize {
        self.names.push(name);
        self.priors.push(prior);
        self.priors.len() - 1
    }

    fn empty() -> Layout {
        Layout {
            service: Vec::new(),
            travel: Vec::new(),
            turnaround: None,
            cancel: None,
            aircraft: None,
            priors: Vec::new(),
            names: Vec::new(),
        }
    }

    /// The default layout (D = 19, or 22 with cancellations).
    pub fn compact(net: &Network, cancellations: bool) -> Layout {
        let mut l = Layout::empty();
        for a in &net.airports {
            let i = l.push(format!("log_service_{a}"), SERVICE_PRIOR);
            l.service.push(i);
        }
        if cancellations {
            let mut c = vec![None; net.airports.len()];
            for &o in &net.origins {
                c[o] = Some(l.push(format!("log_cancel_{}", net.airports[o]), CANCEL_PRIOR));
            }
            l.cancel = Some(c);
        }
        for &(o, d) in &net.routes {
            let i = l.push(
                format!("log_travel_{}_{}", net.airports[o], net.airports[d]),
                TRAVEL_PRIOR,
            );
            l.travel.push(i);
        }
        l
    }

    /// The reference layout (D = 2n + n², or 4n + n² with cancellations).
    pub fn reference(net: &Network, cancellations: bool) -> Layout {
        let mut l = Layout::empty();
        let codes = &net.airports;
        let n = codes.len();
        l.turnaround = Some(
            codes
                .iter()
                .map(|a| l.push(format!("log_turnaround_{a}"), TURNAROUND_PRIOR))
                .collect(),
        );
        for a in codes {
            let i = l.push(format!("log_service_{a}"), SERVICE_PRIOR);
            l.service.push(i);
        }
        if cancellations {
            l.aircraft = Some(
                codes
                    .iter()
                    .map(|a| l.push(format!("log_aircraft_{a}"), AIRCRAFT_PRIOR))
                    .collect(),
            );
            l.cancel = Some(
                codes
                    .iter()
                    .map(|a| Some(l.push(format!("log_cancel_{a}"), CANCEL_PRIOR)))
                    .collect(),
            );
        }
        let base = l.dim();
        for (o, a) in codes.iter().enumerate() {
            for (d, b) in codes.iter().enumerate() {
                let prior = if o == d {
                    LatentPrior::None
                } else {
                    TRAVEL_PRIOR
                };
                l.push(format!("log_travel_{a}_{b}"), prior);
            }
        }
        l.travel = net.routes.iter().map(|&(o, d)| base + o * n + d).collect();
        l
    }
}
