//! `failmode explain DIR`: what the predicted failures of a power run mean —
//! for each failure of the chosen design, the impaired lines (admittance
//! fraction σ(2y)) and the violated constraints at buses and generators, with
//! by how much (the thesis's section 5.4.1, Fig. 5.12).

use super::powerflow::print_out;
use crate::algo::metrics::is_failure;
use crate::error::{Error, Result};
use crate::registry;
use crate::report::csv::json_num;
use crate::report::power::RunFolder;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Flags of `failmode explain`.
#[derive(clap::Args, Debug)]
pub struct ExplainArgs {
    /// A run folder of a power system (from `failmode run` or `failmode stress`).
    pub dir: PathBuf,
    /// A line whose admittance fraction is below this counts as impaired.
    #[arg(long, default_value_t = 0.9)]
    pub impaired: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

fn quantity(q: &str) -> &'static str {
    match q {
        "Pg" => "real output Pg",
        "Qg" => "reactive output Qg",
        "Vm" => "voltage |V|",
        "Pl" => "real load Pl",
        _ => "reactive load Ql",
    }
}

/// Prints the explanation.
pub fn run(args: &ExplainArgs) -> Result<()> {
    if !(args.impaired > 0.0 && args.impaired <= 1.0) {
        return Err(Error::input(format!(
            "--impaired {}: must be in (0, 1]",
            args.impaired
        )));
    }
    let f = RunFolder::read(&args.dir, &registry::build_dispatch)?;
    let sys = &f.system;
    let n = &sys.net;
    let mut out = String::new();
    let mut items = Vec::new();
    let _ = writeln!(
        out,
        "{} ({}): the chosen design against {} predicted failures, threshold J* = {}",
        args.dir.display(),
        n.name,
        f.failures.len(),
        f.threshold
    );
    for (k, fl) in f.failures.iter().enumerate() {
        let ev = sys.evaluate(&f.theta, &fl.phi);
        let verdict = if is_failure(ev.cost, f.threshold) {
            "a failure"
        } else {
            "not a failure"
        };
        let _ = writeln!(out);
        let _ = writeln!(
            out,
            "failure {k} (index {}): J = {:.4} ({verdict}; the run recorded {:.4}); power flow {} after {} iterations",
            fl.index, ev.cost, fl.cost, ev.status, ev.iterations
        );
        let mut lines: Vec<(usize, f64)> = ev
            .line_fraction
            .iter()
            .copied()
            .enumerate()
            .filter(|(_, fr)| *fr < args.impaired)
            .collect();
        lines.sort_by(|a, b| a.1.total_cmp(&b.1));
        if lines.is_empty() {
            let _ = writeln!(
                out,
                "  no line below {:.0}% of its admittance",
                100.0 * args.impaired
            );
        } else {
            let _ = writeln!(out, "  impaired lines, most impaired first:");
        }
        let mut jl = Vec::new();
        for (l, fr) in &lines {
            let ld = &n.lines[*l];
            let _ = writeln!(
                out,
                "    line {} (bus {}–{}): {:.1}% of its admittance left ({:.1}% lost)",
                ld.row + 1,
                n.bus_id(ld.from),
                n.bus_id(ld.to),
                100.0 * fr,
                100.0 * (1.0 - fr)
            );
            jl.push(serde_json::json!({
                "branch": ld.row + 1, "from": n.bus_id(ld.from), "to": n.bus_id(ld.to),
                "admittance_fraction": fr,
            }));
        }
        if ev.converged {
            if ev.violations.is_empty() {
                let _ = writeln!(out, "  no constraint violated");
            } else {
                let _ = writeln!(
                    out,
                    "  violated constraints, largest first (penalty L = {}):",
                    sys.penalty
                );
            }
            for v in &ev.violations {
                let who = match v.generator {
                    Some(g) => format!("generator {g} at bus {}", v.bus),
                    None => format!("bus {}", v.bus),
                };
                let (side, lim) = if v.value > v.max {
                    ("above", v.max)
                } else {
                    ("below", v.min)
                };
                let _ = writeln!(
                    out,
                    "    {} of {who}: {:.4} p.u., {side} its limit {:.4} by {:.4} p.u. (adds {:.3} to J)",
                    quantity(v.quantity),
                    v.value,
                    lim,
                    v.amount,
                    sys.penalty * v.amount
                );
            }
            let _ = writeln!(
                out,
                "  generation cost part of J: {:.4}",
                ev.generation_cost
            );
        } else {
            let _ = writeln!(
                out,
                "  the power flow has no solution here: J = +inf (a failure)"
            );
        }
        items.push(serde_json::json!({
            "failure": k, "index": fl.index, "recorded_cost": json_num(fl.cost),
            "cost": json_num(ev.cost), "failing": is_failure(ev.cost, f.threshold),
            "converged": ev.converged, "iterations": ev.iterations,
            "impaired_lines": jl, "violations": ev.violations,
            "generation_cost": json_num(ev.generation_cost),
        }));
    }
    if args.json {
        let j = serde_json::json!({
            "dir": args.dir.display().to_string(), "system": sys.spec_name(), "case": n.name,
            "threshold": f.threshold, "impaired_below": args.impaired, "failures": items,
        });
        print_out(&(serde_json::to_string_pretty(&j).expect("serialises") + "\n"));
    } else {
        print_out(&out);
    }
    Ok(())
}
