//! `failmode compare agv --study certificates` end to end at a tiny size (the
//! thesis's Fig. 3.5b): the initial and an optimised AGV design certified on
//! the same draws; the optimised design's claimed maximum estimation error
//! is below the initial one's, every design has its fresh maxima and its own
//! certificate folder, and one CDF plot names both.

#[path = "common/command.rs"]
mod command;
use command::failmode_ok;

#[test]
fn optimised_agv_certificate_is_below_the_initial_one() {
    let base = std::env::temp_dir().join(format!("failmode-certs-{}", std::process::id()));
    let opt = base.join("opt");
    failmode_ok(&[
        "optimize",
        "agv",
        "--samples",
        "64",
        "--iterations",
        "30",
        "--threads",
        "2",
        "--out",
        opt.to_str().unwrap(),
        "--overwrite",
    ]);
    let dir = base.join("certs");
    let design = format!("optimised={}", opt.join("design.csv").display());
    failmode_ok(&[
        "compare",
        "agv",
        "--study",
        "certificates",
        "--design",
        &design,
        "--blocks",
        "20",
        "--block-size",
        "50",
        "--metric",
        "max_estimation_error",
        "--threads",
        "2",
        "--out",
        dir.to_str().unwrap(),
        "--overwrite",
    ]);
    let csv = std::fs::read_to_string(dir.join("certificates.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 3, "{csv}");
    let head: Vec<&str> = lines[0].split(',').collect();
    let at = |row: &str, name: &str| -> String {
        let k = head.iter().position(|h| *h == name).unwrap();
        row.split(',').nth(k).unwrap().to_string()
    };
    assert_eq!(at(lines[1], "design"), "initial");
    assert_eq!(at(lines[2], "design"), "optimised");
    let claim = |row: &str| at(row, "claimed_value").parse::<f64>().unwrap();
    assert!(
        claim(lines[2]) < claim(lines[1]),
        "optimised {} not below initial {}",
        claim(lines[2]),
        claim(lines[1])
    );
    for label in ["initial", "optimised"] {
        let d = dir.join("certificates").join(label);
        for f in [
            "certificate.json",
            "certificate.txt",
            "maxima.csv",
            "check_maxima.csv",
            "cdf.svg",
        ] {
            assert!(d.join(f).exists(), "{label}/{f} missing");
        }
        let fresh = std::fs::read_to_string(d.join("check_maxima.csv")).unwrap();
        assert_eq!(
            fresh.lines().count(),
            1 + 20,
            "{label}: one fresh maximum per block"
        );
    }
    let svg = std::fs::read_to_string(dir.join("cdf.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("initial: GEV") && svg.contains("optimised: GEV")
    );
    let _ = std::fs::remove_dir_all(&base);
}
