//! Capabilities, not names: outside the registry (and the systems' own
//! definitions), no code decides what a system has by its name, a prefix of
//! its name or a downcast. The check reads every file under `src/` (test
//! modules excluded) and looks for a comparison, match arm or prefix test on a
//! registered system's name or family, and for `as_any`/`downcast_ref`.

use std::path::{Path, PathBuf};

/// Where a system's name may appear as data: its registry entry and its
/// own definition (the preset tables).
const ALLOWED: &[&str] = &["src/registry.rs", "src/scenario/", "src/power/dispatch.rs"];

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The patterns that look a system up by `name` or by its `family` prefix.
fn patterns(name: &str, family: &str) -> Vec<String> {
    vec![
        format!("== \"{name}\""),
        format!("\"{name}\" =>"),
        format!("\"{name}\" |"),
        format!("| \"{name}\""),
        format!("starts_with(\"{family}"),
        format!("\"{family}\" =>"),
    ]
}

fn offenders(files: &[(String, String)], names: &[&str]) -> Vec<String> {
    let mut found = Vec::new();
    for (path, text) in files {
        if ALLOWED.iter().any(|a| path.starts_with(a)) {
            continue;
        }
        // Test modules may name systems to build them.
        let code = text.split("#[cfg(test)]").next().unwrap_or("");
        for (i, line) in code.lines().enumerate() {
            let line = line.split("//").next().unwrap_or("");
            // Downcasting a panic's payload (`&str` or `String`) is not a
            // lookup of a system; any other downcast is.
            let downcast = line.match_indices("downcast_ref::<").any(|(at, m)| {
                let ty = &line[at + m.len()..];
                !(ty.starts_with("&str>") || ty.starts_with("String>"))
            });
            let mut hit = line.contains(".as_any()") || downcast;
            for name in names {
                let family = name.split('-').next().unwrap_or(name);
                hit |= patterns(name, family).iter().any(|p| line.contains(p));
            }
            if hit {
                found.push(format!("{path}:{}: {}", i + 1, line.trim()));
            }
        }
    }
    found
}

#[test]
fn no_system_is_looked_up_by_name_outside_the_registry() {
    let mut paths = Vec::new();
    sources(Path::new("src"), &mut paths);
    paths.sort();
    let files: Vec<(String, String)> = paths
        .iter()
        .map(|p| {
            (
                p.to_string_lossy().replace('\\', "/"),
                std::fs::read_to_string(p).unwrap(),
            )
        })
        .collect();
    let names = failmode::registry::names();
    let found = offenders(&files, &names);
    assert!(
        found.is_empty(),
        "ask the registry entry for a capability instead:\n{}",
        found.join("\n")
    );
}

#[test]
fn the_check_catches_a_name_match_a_prefix_and_a_downcast() {
    let files = vec![
        (
            "src/cli/x.rs".to_string(),
            "if a.system.starts_with(\"satellite\") {}\nmatch s { \"agv\" | \"manipulation\" => 1 }\nsc.as_any()?.downcast_ref::<Dispatch>()\n".to_string(),
        ),
        (
            "src/registry.rs".to_string(),
            "match s { \"agv\" => 1 }".to_string(),
        ),
        (
            "src/plot/y.rs".to_string(),
            "fn f() {}\n#[cfg(test)]\nmod tests { fn g() { let _ = name == \"agv\"; } }\n".to_string(),
        ),
    ];
    let found = offenders(&files, &["agv", "manipulation", "satellite-1"]);
    assert_eq!(found.len(), 3, "{found:?}");
    assert!(found[0].starts_with("src/cli/x.rs:1:"));
    assert!(found[1].starts_with("src/cli/x.rs:2:"));
    assert!(found[2].starts_with("src/cli/x.rs:3:"));
}
