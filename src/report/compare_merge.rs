//! Several `compare` folders of one system read as one comparison. A sweep's
//! methods are often run by separate commands (R1 first, the baselines
//! later), while the thesis's Fig. 5.6 and the orderings of its section 5.3.3
//! put all five methods of a system side by side.
//!
//! Folders of one system are merged only when nothing but the methods can
//! differ between them: the same settings ([`CompareFolder::settings`]: seeds,
//! rounds, steps, populations, step sizes, tempering, quenching, clip,
//! potential, J*, test-set size), the same system constants (read from the
//! kept run manifests, [`CompareFolder::constants`]) and no method in two of
//! them. Otherwise they stay separate rows, and the reason is given
//! back for the caller to say.

use super::compare_folder::CompareFolder;

/// The folders after merging, and why any folders of one system were not.
#[derive(Debug)]
pub struct Merged {
    /// One folder per merged group, in the order of each group's first folder.
    pub folders: Vec<CompareFolder>,
    /// One line per system whose folders stayed apart, or whose merged folder
    /// lacks per-round metrics for some of its methods.
    pub notes: Vec<String>,
}

/// Why the folders of one system cannot be merged, or `None` when they can.
fn obstacle(group: &[CompareFolder]) -> Option<String> {
    let first = &group[0];
    if let Some(f) = group.iter().find(|f| f.settings.is_none()) {
        return Some(format!(
            "{}: its settings are unknown (no compare.md)",
            f.path.display()
        ));
    }
    if let Some(f) = group.iter().find(|f| f.settings != first.settings) {
        return Some(format!(
            "{} and {} were run with different settings",
            first.path.display(),
            f.path.display()
        ));
    }
    if let Some(f) = group.iter().find(|f| f.constants.is_none()) {
        return Some(format!(
            "{}: its system constants are unknown (no run manifest under runs/)",
            f.path.display()
        ));
    }
    if let Some(f) = group.iter().find(|f| f.constants != first.constants) {
        return Some(format!(
            "{} and {} were run with different system constants",
            first.path.display(),
            f.path.display()
        ));
    }
    for (i, f) in group.iter().enumerate() {
        for g in &group[..i] {
            if let Some(a) = f.methods().into_iter().find(|a| g.methods().contains(a)) {
                return Some(format!(
                    "{} and {} both ran {}",
                    g.path.display(),
                    f.path.display(),
                    a.name()
                ));
            }
        }
    }
    None
}

/// Merges the folders of each system (see the module documentation).
pub fn merge_same_system(folders: Vec<CompareFolder>) -> Merged {
    let mut systems: Vec<String> = Vec::new();
    for f in &folders {
        if !systems.contains(&f.system) {
            systems.push(f.system.clone());
        }
    }
    let mut groups: Vec<Vec<CompareFolder>> = systems.iter().map(|_| Vec::new()).collect();
    for f in folders {
        let i = systems.iter().position(|s| *s == f.system).expect("listed");
        groups[i].push(f);
    }
    let mut out = Merged {
        folders: Vec::new(),
        notes: Vec::new(),
    };
    for (system, group) in systems.iter().zip(groups) {
        if group.len() == 1 {
            out.folders.extend(group);
            continue;
        }
        if let Some(why) = obstacle(&group) {
            out.notes
                .push(format!("{system}: folders drawn as separate rows: {why}"));
            out.folders.extend(group);
            continue;
        }
        let without: Vec<String> = group
            .iter()
            .filter(|f| f.rounds.is_none())
            .map(|f| f.path.display().to_string())
            .collect();
        let mut it = group.into_iter();
        let mut m = it.next().expect("two or more");
        for f in it {
            m.runs.extend(f.runs);
            m.rounds = match (m.rounds.take(), f.rounds) {
                (Some(mut a), Some(b)) => {
                    a.extend(b);
                    Some(a)
                }
                (a, b) => a.or(b),
            };
            m.merged.push(f.path);
        }
        if !without.is_empty() {
            out.notes.push(format!(
                "{system}: no convergence.csv in {}: its methods are missing from Fig. 5.8",
                without.join(", ")
            ));
        }
        out.folders.push(m);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Algo;
    use crate::report::compare_folder::{RoundRow, RunRow};
    use std::path::PathBuf;

    fn folder(name: &str, system: &str, algos: &[Algo], settings: Option<&str>) -> CompareFolder {
        CompareFolder {
            path: PathBuf::from(name),
            system: system.into(),
            runs: algos
                .iter()
                .map(|&algo| RunRow {
                    algo,
                    seed: 0,
                    failure_rate: 0.5,
                    mean: 1.0,
                    p99: 2.0,
                })
                .collect(),
            rounds: Some(
                algos
                    .iter()
                    .map(|&algo| RoundRow {
                        algo,
                        seed: 0,
                        round: 1,
                        failure_rate: 0.5,
                        mean: 1.0,
                        p99: 2.0,
                    })
                    .collect(),
            ),
            settings: settings.map(str::to_string),
            constants: Some("{}".into()),
            merged: Vec::new(),
        }
    }

    #[test]
    fn disjoint_methods_at_the_same_settings_become_one_row() {
        let m = merge_same_system(vec![
            folder("a", "formation-5", &[Algo::R1], Some("s")),
            folder("p", "power-14", &[Algo::R1, Algo::L2c], Some("t")),
            folder("b", "formation-5", &[Algo::GdR, Algo::GdA], Some("s")),
            folder("c", "formation-5", &[Algo::R0, Algo::L2c], Some("s")),
        ]);
        assert!(m.notes.is_empty(), "{:?}", m.notes);
        assert_eq!(m.folders.len(), 2);
        let f = &m.folders[0];
        assert_eq!(f.system, "formation-5");
        assert_eq!(f.folders(), "a + b + c");
        assert_eq!(f.methods(), crate::report::compare_folder::FIGURE_ORDER);
        assert_eq!(f.rounds.as_ref().unwrap().len(), 5);
        assert_eq!(m.folders[1].system, "power-14");
    }

    #[test]
    fn a_shared_method_or_other_settings_keep_the_rows_apart() {
        for (b, why) in [
            (
                folder("b", "power-14", &[Algo::R1], Some("s")),
                "both ran r1",
            ),
            (
                folder("b", "power-14", &[Algo::R0], Some("other")),
                "different settings",
            ),
            (
                folder("b", "power-14", &[Algo::R0], None),
                "settings are unknown",
            ),
            (
                CompareFolder {
                    constants: Some("{\"cost_form\":0.0}".into()),
                    ..folder("b", "power-14", &[Algo::R0], Some("s"))
                },
                "different system constants",
            ),
            (
                CompareFolder {
                    constants: None,
                    ..folder("b", "power-14", &[Algo::R0], Some("s"))
                },
                "constants are unknown",
            ),
        ] {
            let m = merge_same_system(vec![folder("a", "power-14", &[Algo::R1], Some("s")), b]);
            assert_eq!(m.folders.len(), 2);
            assert_eq!(m.notes.len(), 1);
            assert!(m.notes[0].contains(why), "{}", m.notes[0]);
        }
    }

    #[test]
    fn a_folder_without_rounds_is_named() {
        let mut b = folder("b", "power-14", &[Algo::R0], Some("s"));
        b.rounds = None;
        let m = merge_same_system(vec![folder("a", "power-14", &[Algo::R1], Some("s")), b]);
        assert_eq!(m.folders.len(), 1);
        assert_eq!(m.folders[0].rounds.as_ref().unwrap().len(), 1);
        assert!(
            m.notes[0].contains("no convergence.csv in b"),
            "{:?}",
            m.notes
        );
    }
}
