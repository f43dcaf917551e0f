//! Pictures of a power run folder (the thesis's Fig. 5.12): for every predicted
//! failure of the chosen design, the network with impaired lines in red and
//! buses with voltage violations in orange (`network_failure_K.svg`), and the
//! costliest failure again as `network.svg`. Drawing is in
//! [`super::network`]; this module only walks the failures.

use super::network::network_svg;
use super::{Pictures, RunFolder};
use crate::error::Result;

/// A line whose admittance fraction σ(2y) is below this is drawn as impaired.
pub const IMPAIRED: f64 = 0.9;

/// The pictures of a power run, its system rebuilt from the manifest by
/// `rebuild` (the registry's power builder).
pub fn plot(run: &RunFolder, rebuild: crate::report::power::Rebuild) -> Result<Pictures> {
    let f = crate::report::power::RunFolder::read(&run.dir, rebuild)?;
    let sys = &f.system;
    let mut pics = Vec::new();
    let mut worst: Option<(f64, String)> = None;
    for (k, fl) in f.failures.iter().enumerate() {
        let ev = sys.evaluate(&f.theta, &fl.phi);
        let title = format!(
            "{} failure {k}: J = {:.3} (J* = {}), {} impaired line(s), {} bus(es) with voltage violations",
            sys.spec_name(),
            ev.cost,
            f.threshold,
            ev.line_fraction.iter().filter(|&&x| x < IMPAIRED).count(),
            ev.violations.iter().filter(|v| v.quantity == "Vm").count()
        );
        let svg = network_svg(sys, &ev, IMPAIRED, &title)?;
        let key = if ev.cost.is_nan() {
            f64::INFINITY
        } else {
            ev.cost
        };
        if worst.as_ref().is_none_or(|(c, _)| key > *c) {
            worst = Some((key, svg.clone()));
        }
        pics.push((format!("network_failure_{k}.svg"), svg.into_bytes()));
    }
    if let Some((_, svg)) = worst {
        pics.push(("network.svg".to_string(), svg.into_bytes()));
    }
    Ok(pics)
}
