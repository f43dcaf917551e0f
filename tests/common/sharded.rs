//! The result folders of the sharded-command tests compared across rank
//! counts: a fresh scratch folder, every file with its timings taken out,
//! and two such folders asserted equal file by file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A fresh, empty scratch folder `failmode-<suite>-<name>-<pid>` under the
/// temporary folder.
pub fn temp(suite: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("failmode-{suite}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Every file of a folder, with the timings taken out: the `seconds` and
/// `samples_per_second` fields of JSON files and the `seconds` column of
/// rounds.csv.
pub fn without_timings(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let bytes = std::fs::read(&p).unwrap();
        let kept = if name.ends_with(".json") {
            let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
            if let Some(o) = v.as_object_mut() {
                o.remove("seconds");
                o.remove("samples_per_second");
            }
            serde_json::to_vec_pretty(&v).unwrap()
        } else if name == "rounds.csv" {
            let text = String::from_utf8(bytes).unwrap();
            let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
            let k = header.iter().position(|h| *h == "seconds").unwrap();
            text.lines()
                .map(|l| {
                    let mut f: Vec<&str> = l.split(',').collect();
                    f.remove(k);
                    f.join(",") + "\n"
                })
                .collect::<String>()
                .into_bytes()
        } else {
            bytes
        };
        out.insert(name, kept);
    }
    out
}

/// `got` (the folder `name` wrote on `ranks` ranks) holds the files of
/// `want`, each the same bytes.
pub fn assert_same_files(
    name: &str,
    ranks: usize,
    want: &BTreeMap<String, Vec<u8>>,
    got: &BTreeMap<String, Vec<u8>>,
) {
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>()
    );
    for (f, bytes) in want {
        assert!(got[f] == *bytes, "{name}: {f} differs with {ranks} ranks");
    }
}

/// Owned copies of `xs`, for a command line.
pub fn strings(xs: &[&str]) -> Vec<String> {
    xs.iter().map(|s| s.to_string()).collect()
}
