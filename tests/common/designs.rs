//! A design file for the sharded-command tests: `designs.csv` as `run`
//! writes it, two designs drawn from a system's design prior, the second
//! chosen.

use std::path::{Path, PathBuf};

/// Writes `DIR/<system>-designs.csv`: two prior designs of `system` (Philox
/// seed 3), the second chosen; returns its path.
pub fn designs_csv(dir: &Path, system: &str) -> PathBuf {
    let sc = failmode::registry::build(system, &[]).unwrap();
    let spec = sc.spec();
    let th =
        failmode::algo::radium::draw_prior(&spec.design_prior, 2, 3, failmode::rng::Stream::Prior)
            .unwrap();
    let d = spec.design_dim();
    let mut s = format!("index,chosen,{}\n", spec.design_names.join(","));
    for r in 0..2 {
        let row: Vec<String> = th[r * d..(r + 1) * d]
            .iter()
            .map(|x| x.to_string())
            .collect();
        s.push_str(&format!("{r},{r},{}\n", row.join(",")));
    }
    let p = dir.join(format!("{system}-designs.csv"));
    std::fs::write(&p, s).unwrap();
    p
}
