//! `failmode powerflow CASE [--json]`: the AC power flow of a MATPOWER case,
//! reported as MATPOWER's `runpf` reports it in substance (the thesis's section 5.4.1).

use crate::error::{Error, Result};
use crate::power::case::Case;
use crate::power::flow::{FlowOptions, PfResult, runpf};
use crate::power::network::Network;
use std::fmt::Write as _;

/// Appends a line to a report string (writing to a `String` cannot fail).
macro_rules! w {
    ($o:expr) => {
        $o.push('\n')
    };
    ($o:expr, $($t:tt)*) => {{
        let _ = writeln!($o, $($t)*);
    }};
}

/// Writes a report to standard output; a closed pipe (`| head`) is not an error.
pub fn print_out(s: &str) {
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    let _ = o.write_all(s.as_bytes()).and_then(|_| o.flush());
}

/// Flags of `failmode powerflow`.
#[derive(clap::Args, Debug)]
pub struct PowerflowArgs {
    /// A MATPOWER case file, or a built-in case: case14, case30, case_ieee30, case57, case118.
    pub case: String,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Most Newton iterations.
    #[arg(long, default_value_t = 10)]
    pub max_it: usize,
    /// Convergence tolerance on the largest power mismatch, p.u.
    #[arg(long, default_value_t = 1e-8)]
    pub tol: f64,
}

/// Solves and prints the power flow; a flow that does not converge is
/// printed, then reported as a run-time failure (exit code 1).
pub fn run(args: &PowerflowArgs) -> Result<()> {
    if !(args.tol > 0.0 && args.tol.is_finite()) {
        return Err(Error::input(format!(
            "--tol {}: must be positive",
            args.tol
        )));
    }
    if args.max_it == 0 {
        return Err(Error::input("--max-it 0: must be positive"));
    }
    let case = Case::load(&args.case)?;
    let net = Network::new(&case)?;
    let opt = FlowOptions {
        tol: args.tol,
        accept: args.tol,
        max_it: args.max_it,
    };
    let r = runpf(&net, &opt);
    if args.json {
        let s = serde_json::to_string_pretty(&r).map_err(|e| Error::runtime(e.to_string()))?;
        print_out(&(s + "\n"));
    } else {
        print_tables(&case, &r);
    }
    if r.converged {
        Ok(())
    } else {
        Err(Error::runtime(format!(
            "{}: the power flow {} after {} iterations (largest mismatch {:.3e} p.u.)",
            case.origin, r.status, r.iterations, r.mismatch
        )))
    }
}

fn print_tables(case: &Case, r: &PfResult) {
    let mut out = String::new();
    w!(
        out,
        "{} ({}): {} in {} Newton iterations, largest mismatch {:.3e} p.u. (baseMVA {})",
        case.name,
        case.origin,
        r.status,
        r.iterations,
        r.mismatch,
        case.base_mva
    );
    w!(out);
    w!(out, "Bus data");
    w!(
        out,
        "{:>5} {:>9} {:>9} {:>10} {:>10} {:>10} {:>10}",
        "bus",
        "|V| p.u.",
        "angle deg",
        "Pg MW",
        "Qg MVAr",
        "Pd MW",
        "Qd MVAr"
    );
    for (i, b) in case.bus.iter().enumerate() {
        let (mut pg, mut qg, mut any) = (0.0, 0.0, false);
        for (g, gd) in case.gens.iter().enumerate() {
            if gd.status && gd.bus == b.id {
                pg += r.gen_pg[g];
                qg += r.gen_qg[g];
                any = true;
            }
        }
        let gen_cols = if any {
            format!("{pg:>10.3} {qg:>10.3}")
        } else {
            format!("{:>10} {:>10}", "-", "-")
        };
        w!(
            out,
            "{:>5} {:>9.6} {:>9.4} {} {:>10.3} {:>10.3}",
            b.id,
            r.bus_vm[i],
            r.bus_va_deg[i],
            gen_cols,
            b.pd,
            b.qd
        );
    }
    w!(out);
    w!(out, "Generator data");
    w!(
        out,
        "{:>5} {:>5} {:>10} {:>10}",
        "gen",
        "bus",
        "Pg MW",
        "Qg MVAr"
    );
    for (g, gd) in case.gens.iter().enumerate() {
        w!(
            out,
            "{:>5} {:>5} {:>10.3} {:>10.3}{}",
            g + 1,
            gd.bus,
            r.gen_pg[g],
            r.gen_qg[g],
            if gd.status { "" } else { "  (out of service)" }
        );
    }
    w!(out);
    w!(out, "Branch data");
    w!(
        out,
        "{:>5} {:>5} {:>5} {:>10} {:>10} {:>10} {:>10} {:>9} {:>9}",
        "brnch",
        "from",
        "to",
        "Pf MW",
        "Qf MVAr",
        "Pt MW",
        "Qt MVAr",
        "loss MW",
        "loss MVAr"
    );
    let (mut lp, mut lq) = (0.0, 0.0);
    for (k, br) in case.branch.iter().enumerate() {
        let (p, q) = (
            r.branch_pf[k] + r.branch_pt[k],
            r.branch_qf[k] + r.branch_qt[k],
        );
        lp += p;
        lq += q;
        w!(
            out,
            "{:>5} {:>5} {:>5} {:>10.3} {:>10.3} {:>10.3} {:>10.3} {:>9.3} {:>9.3}{}",
            k + 1,
            br.from,
            br.to,
            r.branch_pf[k],
            r.branch_qf[k],
            r.branch_pt[k],
            r.branch_qt[k],
            p,
            q,
            if br.status { "" } else { "  (out of service)" }
        );
    }
    w!(
        out,
        "total losses {lp:.3} MW, {lq:.3} MVAr (reactive including line charging); generator reactive limits are reported, not enforced"
    );
    let mut over = Vec::new();
    for (g, gd) in case.gens.iter().enumerate() {
        if gd.status && (r.gen_qg[g] > gd.qmax + 1e-6 || r.gen_qg[g] < gd.qmin - 1e-6) {
            over.push(format!(
                "gen {} at bus {}: Qg {:.3} outside [{}, {}]",
                g + 1,
                gd.bus,
                r.gen_qg[g],
                gd.qmin,
                gd.qmax
            ));
        }
    }
    if !over.is_empty() {
        w!(out, "reactive limits exceeded: {}", over.join("; "));
    }
    print_out(&out);
}
