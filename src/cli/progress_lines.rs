//! Progress for logs: when standard error is not a terminal (a command run
//! under `nohup`, a batch scheduler, `2> log`), a long command cannot draw a
//! bar, so it prints one plain line at every tenth of its work instead,
//! with the count done, the elapsed time and the time left. A person reading
//! the log of an hours-long `stress`, `diagnose` or `pretrain` then sees that
//! it is alive and when it should end.

use std::time::Instant;

/// Prints `LABEL: DONE/TOTAL (P %), ELAPSED elapsed, eta ETA` to standard
/// error each time the work done crosses another tenth of the total.
pub struct Milestones {
    label: String,
    total: usize,
    /// The next tenth (1–10) that has not been printed.
    next: usize,
    started: Instant,
}

impl Milestones {
    /// Milestones for `total` units of work named `label`.
    pub fn new(label: impl Into<String>, total: usize) -> Milestones {
        Milestones {
            label: label.into(),
            total,
            next: 1,
            started: Instant::now(),
        }
    }

    /// The line for `done` units, if it crosses a tenth not yet printed
    /// (several tenths crossed at once give one line).
    pub fn line(&mut self, done: usize) -> Option<String> {
        if self.total == 0 || self.next > 10 || done * 10 < self.next * self.total {
            return None;
        }
        self.next = (done * 10 / self.total).min(10) + 1;
        let elapsed = self.started.elapsed().as_secs_f64();
        let left = self.total.saturating_sub(done);
        let eta = eta_seconds(elapsed, done, left).map_or_else(|| "?".to_string(), human_seconds);
        Some(format!(
            "{}: {done}/{} ({} %), {} elapsed, eta {eta}",
            self.label,
            self.total,
            done * 100 / self.total,
            human_seconds(elapsed)
        ))
    }

    /// Prints [`Milestones::line`] to standard error when there is one.
    pub fn update(&mut self, done: usize) {
        if let Some(l) = self.line(done) {
            eprintln!("{l}");
        }
    }
}

/// Seconds left after `done` of the work took `elapsed`
/// seconds, with `left` units to go; `None` before any unit is done.
pub fn eta_seconds(elapsed: f64, done: usize, left: usize) -> Option<f64> {
    (done > 0).then(|| elapsed / done as f64 * left as f64)
}

/// Seconds as `45s`, `3m 20s` or `2h 05m`.
pub fn human_seconds(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s < 60 {
        format!("{s}s")
    } else if s < 3600 {
        format!("{}m {:02}s", s / 60, s % 60)
    } else {
        format!("{}h {:02}m", s / 3600, (s % 3600) / 60)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_line_per_tenth_crossed() {
        let mut m = Milestones::new("stress", 1000);
        let printed: Vec<usize> = (1..=1000).filter(|&d| m.line(d).is_some()).collect();
        assert_eq!(
            printed,
            vec![100, 200, 300, 400, 500, 600, 700, 800, 900, 1000]
        );
    }

    #[test]
    fn jumps_print_once_and_small_totals_work() {
        let mut m = Milestones::new("x", 3);
        let l = m.line(2).expect("2 of 3 crosses six tenths");
        assert!(l.starts_with("x: 2/3 (66 %)"), "{l}");
        assert!(m.line(2).is_none());
        assert!(m.line(3).is_some());
        assert!(m.line(3).is_none());
        let mut z = Milestones::new("z", 0);
        assert!(z.line(0).is_none());
    }
}
