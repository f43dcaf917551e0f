//! Which days are nominal and which are anomalies, and how they split into
//! training and evaluation sets (here; docs/reference/systems.md,
//! "atc-nyc"). The rule reads the whole flights file, every carrier and
//! destination:
//!
//! - nominal: under 2 % of the day's rows cancelled and under 0.25 in of
//!   precipitation (the largest, over the airports of the weather file, of
//!   the day's summed hourly `precip`);
//! - anomaly: 7.5 % or more cancelled.
//!
//! Sorted by date, the nominal days split as the reference does: training =
//! the last N_n, evaluation = the first N_n; the anomalies alternate:
//! training = days 0, 2, …, 2n − 2, evaluation = days 1, 3, … below n
//! (the reference's `disrupted[0:2n:2]` and `disrupted[1:1+n:2]`, n = 3).

use super::data::{Date, FlightRecord};
use std::collections::{BTreeMap, HashMap};

/// Largest cancelled share of a nominal day (exclusive).
pub const NOMINAL_MAX_CANCELLED: f64 = 0.02;
/// Largest precipitation of a nominal day, inches (exclusive).
pub const NOMINAL_MAX_PRECIP_IN: f64 = 0.25;
/// Smallest cancelled share of an anomaly day (inclusive).
pub const ANOMALY_MIN_CANCELLED: f64 = 0.075;
/// Nominal days per split, N_n *(reference)*.
pub const NOMINAL_PER_SPLIT: usize = 9;
/// n of the anomalies' alternation *(reference)*.
pub const ANOMALY_SPLIT_N: usize = 3;

/// One day of the whole file.
#[derive(Clone, Debug, PartialEq)]
pub struct DayStats {
    /// The date.
    pub date: Date,
    /// Rows (scheduled flights) of all carriers.
    pub rows: usize,
    /// Of which cancelled.
    pub cancelled: usize,
    /// The largest, over the weather file's airports, of the day's summed
    /// hourly precipitation (inches); 0 without weather rows.
    pub precip_in: f64,
}

impl DayStats {
    /// The cancelled share.
    pub fn cancelled_share(&self) -> f64 {
        self.cancelled as f64 / self.rows as f64
    }
    /// Whether the day is nominal.
    pub fn nominal(&self) -> bool {
        self.cancelled_share() < NOMINAL_MAX_CANCELLED && self.precip_in < NOMINAL_MAX_PRECIP_IN
    }
    /// Whether the day is an anomaly.
    pub fn anomaly(&self) -> bool {
        self.cancelled_share() >= ANOMALY_MIN_CANCELLED
    }
}

/// Per-day rows, cancellations and precipitation, by date.
pub fn day_stats(records: &[FlightRecord], precip: &HashMap<(String, Date), f64>) -> Vec<DayStats> {
    let mut by: BTreeMap<Date, DayStats> = BTreeMap::new();
    for r in records {
        let d = by.entry(r.date).or_insert_with(|| DayStats {
            date: r.date,
            rows: 0,
            cancelled: 0,
            precip_in: 0.0,
        });
        d.rows += 1;
        d.cancelled += r.cancelled as usize;
    }
    for ((_, date), &p) in precip {
        if let Some(d) = by.get_mut(date) {
            d.precip_in = d.precip_in.max(p);
        }
    }
    by.into_values().collect()
}

/// The four day sets, as dates in date order.
#[derive(Clone, Debug, PartialEq)]
pub struct DaySplit {
    /// Nominal training days (D_n).
    pub nominal: Vec<Date>,
    /// Nominal held-out days.
    pub nominal_eval: Vec<Date>,
    /// Anomaly training days (D_a).
    pub anomaly: Vec<Date>,
    /// Anomaly held-out days.
    pub anomaly_eval: Vec<Date>,
}

/// Splits the days by the rule above.
pub fn split_days(stats: &[DayStats]) -> DaySplit {
    let nominal: Vec<Date> = stats
        .iter()
        .filter(|d| d.nominal())
        .map(|d| d.date)
        .collect();
    let anomalies: Vec<Date> = stats
        .iter()
        .filter(|d| d.anomaly())
        .map(|d| d.date)
        .collect();
    let k = NOMINAL_PER_SPLIT.min(nominal.len());
    let n = ANOMALY_SPLIT_N;
    let pick = |start: usize, end: usize| -> Vec<Date> {
        (start..end.min(anomalies.len()))
            .step_by(2)
            .map(|i| anomalies[i])
            .collect()
    };
    DaySplit {
        nominal: nominal[nominal.len() - k..].to_vec(),
        nominal_eval: nominal[..k].to_vec(),
        anomaly: pick(0, 2 * n),
        anomaly_eval: pick(1, 1 + n),
    }
}
