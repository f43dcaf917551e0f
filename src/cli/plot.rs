//! `failmode plot DIR`: draws the network for each predicted failure of a power
//! run (`network_failure_K.svg`) and for the costliest one (`network.svg`),
//! impaired lines red, buses with voltage violations orange (seed Fig. 5.12).

use crate::error::{Error, Result};
use crate::power::folder::RunFolder;
use crate::power::plot::network_svg;
use crate::report::write_atomic;
use std::path::PathBuf;

/// Flags of `failmode plot`.
#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// A run folder of a power system (from `failmode run` or `failmode stress`).
    pub dir: PathBuf,
    /// A line whose admittance fraction is below this is drawn as impaired.
    #[arg(long, default_value_t = 0.9)]
    pub impaired: f64,
    /// Write the pictures here instead of into DIR.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Writes the pictures.
pub fn run(args: &PlotArgs) -> Result<()> {
    if !(args.impaired > 0.0 && args.impaired <= 1.0) {
        return Err(Error::input(format!(
            "--impaired {}: must be in (0, 1]",
            args.impaired
        )));
    }
    let f = RunFolder::read(&args.dir)?;
    let out = args.out.clone().unwrap_or_else(|| args.dir.clone());
    std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    let sys = &f.system;
    let mut worst: Option<(f64, usize)> = None;
    let mut written = Vec::new();
    for (k, fl) in f.failures.iter().enumerate() {
        let ev = sys.evaluate(&f.theta, &fl.phi);
        let key = if ev.cost.is_nan() {
            f64::INFINITY
        } else {
            ev.cost
        };
        if worst.is_none_or(|(c, _)| key > c) {
            worst = Some((key, k));
        }
        let title = format!(
            "{} failure {k}: J = {:.3} (J* = {}), {} impaired line(s), {} bus(es) with voltage violations",
            sys.spec_name(),
            ev.cost,
            f.threshold,
            ev.line_fraction
                .iter()
                .filter(|&&x| x < args.impaired)
                .count(),
            ev.violations.iter().filter(|v| v.quantity == "Vm").count()
        );
        let svg = network_svg(sys, &ev, args.impaired, &title)?;
        let p = out.join(format!("network_failure_{k}.svg"));
        write_atomic(&p, svg.as_bytes())?;
        written.push(p);
        if Some(k) == worst.map(|w| w.1) {
            write_atomic(&out.join("network.svg"), svg.as_bytes())?;
        }
    }
    println!(
        "wrote {} network pictures and network.svg (failure {}, the costliest) in {}",
        written.len(),
        worst.map(|w| w.1).unwrap_or(0),
        out.display()
    );
    Ok(())
}
