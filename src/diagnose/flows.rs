//! The flows a diagnosis trains, behind one type: the neural spline flow of
//! CALNF and β-NSF, and the continuous flow of the W2 baseline (thesis
//! §6.3.2), built from a [`FlowSpec`] and saved as a weights file.

use crate::error::{Error, Result};
use crate::flow::ConditionalFlow;
use crate::flow::cnf::{Cnf, Trace};
use crate::flow::nsf::{Nsf, NsfConfig};

/// Which flow, with its shape.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum FlowSpec {
    /// The neural spline flow: hidden widths, transforms, bins.
    Nsf {
        /// The conditioners' hidden widths.
        hidden: Vec<usize>,
        /// Autoregressive transforms.
        transforms: usize,
        /// Spline bins.
        bins: usize,
    },
    /// The continuous flow: hidden width, RK4 steps, the trace of its gradients.
    Cnf {
        /// The width of both hidden layers.
        hidden: usize,
        /// RK4 steps over [0, 1].
        steps: usize,
        /// The divergence the gradients differentiate.
        #[serde(default)]
        trace: Trace,
    },
}

impl FlowSpec {
    /// The neural spline flow of thesis §6.3.2 with its defaults.
    pub fn nsf() -> Result<FlowSpec> {
        let c = NsfConfig::new(1, 0);
        Ok(FlowSpec::Nsf {
            hidden: c.hidden,
            transforms: c.transforms,
            bins: c.bins,
        })
    }
    /// The flow's name in manifests.
    pub fn name(&self) -> &'static str {
        match self {
            FlowSpec::Cnf { .. } => "cnf",
            FlowSpec::Nsf { .. } => "nsf",
        }
    }
    /// A freshly initialised flow on R^`dim` with `context` label entries.
    pub fn build(&self, dim: usize, context: usize, seed: u64) -> Result<AnyFlow> {
        match self {
            FlowSpec::Nsf {
                hidden,
                transforms,
                bins,
            } => {
                let mut c = NsfConfig::new(dim, context);
                c.hidden = hidden.clone();
                c.transforms = *transforms;
                c.bins = *bins;
                Ok(AnyFlow::Nsf(Box::new(Nsf::new(c, seed)?)))
            }
            &FlowSpec::Cnf {
                hidden,
                steps,
                trace,
            } => {
                let mut f = Cnf::new(dim, context, hidden, seed, super::stream::INIT);
                f.steps = steps;
                f.gradient_trace = trace;
                Ok(AnyFlow::Cnf(f))
            }
        }
    }
}

/// One of the flows.
#[derive(Clone, Debug)]
pub enum AnyFlow {
    /// The neural spline flow.
    Nsf(Box<Nsf>),
    /// The continuous flow.
    Cnf(Cnf),
}

macro_rules! each {
    ($s:expr, $f:ident => $e:expr) => {
        match $s {
            AnyFlow::Cnf($f) => $e,
            AnyFlow::Nsf($f) => $e,
        }
    };
}

/// The weights file of a continuous flow (every value as the 16 hex digits
/// of its IEEE-754 bits, so a reload is exact).
#[derive(serde::Serialize, serde::Deserialize)]
struct CnfFile {
    format: String,
    dim: usize,
    context: usize,
    hidden: usize,
    steps: usize,
    params: String,
}

const CNF_FORMAT: &str = "failmode-cnf-1";

impl AnyFlow {
    /// The weights file's text.
    pub fn to_json(&self) -> String {
        match self {
            AnyFlow::Nsf(f) => f.to_json(),
            AnyFlow::Cnf(f) => {
                let file = CnfFile {
                    format: CNF_FORMAT.into(),
                    dim: f.dim(),
                    context: f.context_dim(),
                    hidden: f.hidden(),
                    steps: f.steps,
                    params: f
                        .params()
                        .iter()
                        .map(|v| format!("{:016x}", v.to_bits()))
                        .collect(),
                };
                serde_json::to_string_pretty(&file).expect("a flow serialises") + "\n"
            }
        }
    }
    /// A flow from the text of a weights file; `origin` names it in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<AnyFlow> {
        let v: serde_json::Value =
            serde_json::from_str(text).map_err(|e| Error::input(format!("{origin}: {e}")))?;
        match v.get("format").and_then(|f| f.as_str()) {
            Some(CNF_FORMAT) => {
                let file: CnfFile = serde_json::from_value(v)
                    .map_err(|e| Error::input(format!("{origin}: {e}")))?;
                let mut f = Cnf::new(file.dim, file.context, file.hidden, 0, 0);
                f.steps = file.steps;
                let n = f.params().len();
                if file.params.len() != 16 * n {
                    return Err(Error::input(format!(
                        "{origin}: params: {} hex digits, expected {} ({n} values)",
                        file.params.len(),
                        16 * n
                    )));
                }
                for (j, p) in f.params_mut().iter_mut().enumerate() {
                    let digits = &file.params[16 * j..16 * (j + 1)];
                    *p = u64::from_str_radix(digits, 16)
                        .map(f64::from_bits)
                        .map_err(|_| {
                            Error::input(format!(
                                "{origin}: params: value {j}: `{digits}` is not hexadecimal"
                            ))
                        })?;
                }
                Ok(AnyFlow::Cnf(f))
            }
            Some(crate::flow::store::FORMAT) => {
                Ok(AnyFlow::Nsf(Box::new(Nsf::from_json(text, origin)?)))
            }
            other => Err(Error::input(format!(
                "{origin}: unknown flow format {other:?}"
            ))),
        }
    }
    /// The W2 penalty of a continuous flow (`None` for other flows).
    pub fn cnf(&self) -> Option<&Cnf> {
        match self {
            AnyFlow::Cnf(f) => Some(f),
            AnyFlow::Nsf(_) => None,
        }
    }
}

impl ConditionalFlow for AnyFlow {
    fn dim(&self) -> usize {
        each!(self, f => f.dim())
    }
    fn context_dim(&self) -> usize {
        each!(self, f => f.context_dim())
    }
    fn params(&self) -> &[f64] {
        each!(self, f => f.params())
    }
    fn params_mut(&mut self) -> &mut [f64] {
        each!(self, f => f.params_mut())
    }
    fn log_prob(&self, x: &[f64], c: &[f64], out: &mut [f64]) {
        each!(self, f => f.log_prob(x, c, out))
    }
    fn log_prob_vjp(
        &self,
        x: &[f64],
        c: &[f64],
        w: &[f64],
        d_params: &mut [f64],
        d_x: Option<&mut [f64]>,
        d_c: Option<&mut [f64]>,
    ) {
        each!(self, f => f.log_prob_vjp(x, c, w, d_params, d_x, d_c))
    }
    fn log_prob_and_vjp(
        &self,
        x: &[f64],
        c: &[f64],
        w: &[f64],
        out: &mut [f64],
        d_params: &mut [f64],
        d_x: Option<&mut [f64]>,
        d_c: Option<&mut [f64]>,
    ) {
        each!(self, f => f.log_prob_and_vjp(x, c, w, out, d_params, d_x, d_c))
    }
    fn set_noise_round(&mut self, round: u64) {
        each!(self, f => f.set_noise_round(round))
    }
    fn rsample_and_log_prob(&self, z: &[f64], c: &[f64], u: &mut [f64], log_q: &mut [f64]) {
        each!(self, f => f.rsample_and_log_prob(z, c, u, log_q))
    }
    fn rsample_vjp(
        &self,
        z: &[f64],
        c: &[f64],
        u_bar: &[f64],
        log_q_bar: &[f64],
        d_params: &mut [f64],
        d_c: Option<&mut [f64]>,
    ) {
        each!(self, f => f.rsample_vjp(z, c, u_bar, log_q_bar, d_params, d_c))
    }
}

/// The W2 penalty hook of [`super::calnf::train`] for a continuous flow:
/// `n` random inputs per step.
pub fn w2_penalty(n: usize) -> impl Fn(&AnyFlow, u64, u32, f64, &mut [f64]) -> f64 + Sync {
    move |flow, seed, step, weight, d_params| match flow.cnf() {
        Some(c) => c.penalty(n, seed, step, super::stream::PENALTY, weight, d_params),
        None => 0.0,
    }
}
