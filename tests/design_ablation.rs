//! `failmode compare agv --study design-ablation` end to end at a tiny size
//! (the thesis's Fig. 3.9 over seeds): one row per seed and variant, the
//! objective measured with the regularised λ for every variant, the variant
//! without variance regularisation optimised with λ = 0, and one bar per
//! seed and variant in each panel of the picture.

#[path = "common/command.rs"]
mod command;
use command::failmode_ok;

#[test]
fn ablation_has_one_bar_per_seed_and_variant() {
    let dir = std::env::temp_dir().join(format!("failmode-ablation-{}", std::process::id()));
    failmode_ok(&[
        "compare",
        "agv",
        "--study",
        "design-ablation",
        "--seeds",
        "2",
        "--samples",
        "16",
        "--test-samples",
        "16",
        "--iterations",
        "3",
        "--threads",
        "2",
        "--out",
        dir.to_str().unwrap(),
        "--overwrite",
    ]);
    let csv = std::fs::read_to_string(dir.join("ablation.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 2 * 3, "{csv}");
    let head: Vec<&str> = lines[0].split(',').collect();
    let at = |row: &str, name: &str| -> String {
        let k = head.iter().position(|h| *h == name).unwrap();
        row.split(',').nth(k).unwrap().to_string()
    };
    let num = |row: &str, name: &str| at(row, name).parse::<f64>().unwrap();
    for row in &lines[1..] {
        let lambda = num(row, "lambda");
        assert_eq!(
            lambda,
            if at(row, "variant") == "ad-no-vr" {
                0.0
            } else {
                0.1
            },
            "{row}"
        );
        let (m, v, o) = (
            num(row, "train_mean"),
            num(row, "train_variance"),
            num(row, "train_objective"),
        );
        assert!(
            (o - (m + 0.1 * v)).abs() <= 1e-9 * o.abs().max(1.0),
            "{row}"
        );
        assert!(
            num(row, "test_variance") >= 0.0 && num(row, "cpu_s") >= 0.0,
            "{row}"
        );
    }
    let seeds: Vec<String> = lines[1..].iter().map(|r| at(r, "seed")).collect();
    assert_eq!(seeds, ["0", "0", "0", "1", "1", "1"]);
    let svg = std::fs::read_to_string(dir.join("bars.svg")).unwrap();
    // Three panels, two seeds, three variants: 18 bars, each with its title.
    assert_eq!(svg.matches("<title>").count(), 18, "bars");
    assert!(svg.contains("seed 0") && svg.contains("seed 1") && svg.contains("ad-no-vr"));
    let _ = std::fs::remove_dir_all(&dir);
}
