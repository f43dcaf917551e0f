//! The files of a design optimisation (`failmode optimize`, the thesis's
//! section 3.2, eqs. 3.1–3.2): `design.csv`, the optimised design as one row
//! with `chosen = 1` and the named design columns (readable by `--design`
//! and `--init-design` elsewhere), and `history.csv`, the objective's parts
//! per iteration.

use super::csv::fmt_num;
use crate::algo::design::HistoryRow;

/// `design.csv`: a `chosen` column (1), then the design's named columns.
pub fn design_csv(names: &[String], theta: &[f64]) -> String {
    let mut header = vec!["chosen".to_string()];
    header.extend(names.iter().cloned());
    let mut row = vec!["1".to_string()];
    row.extend(theta.iter().map(|&x| fmt_num(x)));
    format!("{}\n{}\n", header.join(","), row.join(","))
}

/// `history.csv`: iteration, mean, variance, objective and seconds per row.
pub fn history_csv(history: &[HistoryRow]) -> String {
    let mut s = String::from("iteration,mean,variance,objective,seconds\n");
    for h in history {
        s.push_str(&format!(
            "{},{},{},{},{}\n",
            h.iteration,
            fmt_num(h.value.mean),
            fmt_num(h.value.variance),
            fmt_num(h.value.objective),
            fmt_num(h.seconds)
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_design_row_is_chosen_and_named() {
        let names = vec!["a".to_string(), "b".to_string()];
        assert_eq!(design_csv(&names, &[0.5, -2.0]), "chosen,a,b\n1,0.5,-2\n");
    }
}
