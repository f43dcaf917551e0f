//! `failmode list`: every system with its dimensions, threshold and defaults,
//! the bytes of one rollout where a system states them, and the size of the
//! confirmation sample where it is not the usual 10,000.

use crate::error::Result;
use crate::registry;

/// Flags of `failmode list`.
#[derive(clap::Args, Debug)]
pub struct ListArgs {
    /// Also print each system's named constants.
    #[arg(long)]
    pub constants: bool,
}

/// Prints the table of systems.
pub fn run(args: &ListArgs) -> Result<()> {
    outln!(
        "{:<18} {:>6} {:>6} {:>8}  {:<56}  summary",
        "system",
        "dim θ",
        "dim φ",
        "J*",
        "defaults (rounds×steps, n×m, ε_θ/ε_φ, L, tempering)"
    );
    for e in registry::entries() {
        let s = (e.build)((e.constants)())?;
        let sp = s.spec();
        let h = &sp.defaults;
        let tempering = match (h.temper, h.temper_r1_only) {
            (false, _) => "τ=1".to_string(),
            (true, false) => format!("α={}", h.alpha),
            (true, true) => format!("α={} (R1)", h.alpha),
        };
        let defaults = format!(
            "{}×{}, {}×{}, {:e}/{:e}, {}, {}",
            h.rounds,
            h.steps,
            h.designs,
            h.failures,
            h.step_design,
            h.step_exogenous,
            h.potential_label(),
            tempering
        );
        outln!(
            "{:<18} {:>6} {:>6} {:>8}  {:<56}  {}",
            sp.name,
            sp.design_dim(),
            sp.exogenous_dim(),
            h.threshold,
            defaults,
            sp.summary
        );
        if let Some(bytes) = s.rollout_bytes() {
            outln!(
                "    memory: {bytes} bytes ({}) per rollout with gradients, one per worker thread",
                crate::budget::human(bytes)
            );
        }
        let confirm = s.confirm_draws();
        if confirm != crate::scenario::DEFAULT_CONFIRM_DRAWS {
            outln!(
                "    confirm: the chosen design on {confirm} further prior draws by default (--confirm)"
            );
        }
        if args.constants {
            for c in &sp.constants.0 {
                outln!("    --set {}={}  ({})", c.name, c.value, c.doc);
            }
            let settings = s.run_settings();
            if !settings.is_empty() {
                outln!(
                    "    run settings: the defaults are those of the thesis's figure; its appendix's values:"
                );
            }
            for r in &settings {
                outln!("    --set {}={}  ({})", r.name, r.appendix, r.doc);
            }
        }
    }
    Ok(())
}
