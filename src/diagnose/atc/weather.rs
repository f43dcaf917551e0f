//! The weather check of the storm reading ([`super::storm`], the analogue
//! of the thesis's Fig. 6.6 for the New York storm): what the data's hourly
//! weather and cancellations say about each origin on the storm days, set
//! beside what the posterior says about its service time (and, with
//! `--cancellations`, its base cancellation rate).
//!
//! For each New York origin: the mean over the nominal training days, and
//! each anomaly day (training and held-out), of the summed precipitation,
//! the wet hours, the lowest visibility, the strongest gust, and the share
//! of the origin's rows (all carriers) cancelled. An origin had storm
//! weather when its storm training days were on average wetter and
//! murkier (lower minimum visibility) than its nominal days. The posterior
//! says a quantity rose when P(storm draw > nominal draw) ≥ 0.9 and fell
//! when ≤ 0.1 ([`VERDICT_P`]).

use super::data::{Date, DayWeather, FlightRecord};
use super::storm::AirportReading;
use std::collections::HashMap;
use std::fmt::Write;

/// The probability above which (or below 1 − which) the posterior says a
/// quantity rose (fell) in the storm.
pub const VERDICT_P: f64 = 0.9;

/// One origin's weather and cancellations on a set of days.
#[derive(Clone, Debug, PartialEq)]
pub struct DaysWeather {
    /// Mean of the summed precipitation, inches.
    pub precip_in: f64,
    /// Mean of the wet hours.
    pub wet_hours: f64,
    /// Mean of the lowest visibility, miles.
    pub min_visibility_mi: f64,
    /// Mean of the strongest gust, mph.
    pub max_gust_mph: f64,
    /// Share of the origin's rows on those days that were cancelled.
    pub cancelled_share: f64,
}

/// The mean weather of `origin` over `days`, with its cancelled share.
pub fn days_weather(
    origin: &str,
    days: &[Date],
    weather: &HashMap<(String, Date), DayWeather>,
    records: &[FlightRecord],
) -> DaysWeather {
    let ws: Vec<&DayWeather> = days
        .iter()
        .filter_map(|d| weather.get(&(origin.to_string(), *d)))
        .collect();
    let mean = |f: &dyn Fn(&DayWeather) -> f64| -> f64 {
        if ws.is_empty() {
            f64::NAN
        } else {
            ws.iter().map(|w| f(w)).sum::<f64>() / ws.len() as f64
        }
    };
    let rows: Vec<&FlightRecord> = records
        .iter()
        .filter(|r| r.origin == origin && days.contains(&r.date))
        .collect();
    let cancelled = rows.iter().filter(|r| r.cancelled).count();
    DaysWeather {
        precip_in: mean(&|w| w.precip_in),
        wet_hours: mean(&|w| w.wet_hours as f64),
        min_visibility_mi: mean(&|w| w.min_visibility_mi),
        max_gust_mph: mean(&|w| w.max_gust_mph),
        cancelled_share: cancelled as f64 / rows.len().max(1) as f64,
    }
}

/// What the posterior says of a quantity: "rose", "fell" or "unchanged".
pub fn verdict(p_storm_above: f64) -> &'static str {
    if p_storm_above >= VERDICT_P {
        "rose"
    } else if p_storm_above <= 1.0 - VERDICT_P {
        "fell"
    } else {
        "unchanged"
    }
}

/// Whether `storm` is storm weather against `nominal`: wetter and murkier.
pub fn stormy(storm: &DaysWeather, nominal: &DaysWeather) -> bool {
    storm.precip_in > nominal.precip_in && storm.min_visibility_mi < nominal.min_visibility_mi
}

/// The days the check reads.
pub struct CheckDays<'a> {
    /// Nominal training days.
    pub nominal: &'a [Date],
    /// Anomaly training days (what the storm posterior was fitted to).
    pub anomaly: &'a [Date],
    /// Anomaly held-out days.
    pub anomaly_eval: &'a [Date],
}

/// The check as Markdown: the weather table of the origins, then one line
/// per origin setting the posterior's verdicts beside the weather's.
pub fn check_markdown<'a>(
    origins: &[String],
    days: &CheckDays<'_>,
    weather: &HashMap<(String, Date), DayWeather>,
    records: &[FlightRecord],
    service: &'a [AirportReading],
    cancel: &'a [AirportReading],
) -> String {
    let mut s = String::from(
        "| origin | days | precipitation (in) | wet hours | lowest visibility (mi) | strongest gust (mph) | cancelled |\n|---|---|---|---|---|---|---|\n",
    );
    let mut sets: Vec<(String, Vec<Date>)> = vec![("nominal (mean)".into(), days.nominal.to_vec())];
    sets.push(("storm training (mean)".into(), days.anomaly.to_vec()));
    for d in days.anomaly.iter().chain(days.anomaly_eval) {
        let role = if days.anomaly.contains(d) {
            "training"
        } else {
            "held out"
        };
        sets.push((format!("{d} ({role})"), vec![*d]));
    }
    for o in origins {
        for (name, ds) in &sets {
            let w = days_weather(o, ds, weather, records);
            let _ = writeln!(
                s,
                "| {o} | {name} | {:.2} | {:.1} | {:.2} | {:.0} | {:.1} % |",
                w.precip_in,
                w.wet_hours,
                w.min_visibility_mi,
                w.max_gust_mph,
                100.0 * w.cancelled_share
            );
        }
    }
    s.push('\n');
    let find = |r: &'a [AirportReading], o: &str| r.iter().find(|a| a.airport == o);
    let mut rose = Vec::new();
    let mut wet = Vec::new();
    for o in origins {
        let nominal = days_weather(o, days.nominal, weather, records);
        let storm = days_weather(o, days.anomaly, weather, records);
        let is_stormy = stormy(&storm, &nominal);
        if is_stormy {
            wet.push(o.clone());
        }
        let _ = write!(
            s,
            "- {o}: storm weather on the training storm days: {}; cancelled {:.1} % → {:.1} %",
            if is_stormy { "yes" } else { "no" },
            100.0 * nominal.cancelled_share,
            100.0 * storm.cancelled_share
        );
        if let Some(r) = find(service, o) {
            let v = verdict(r.p_storm_above);
            if v == "rose" {
                rose.push(o.clone());
            }
            let _ = write!(
                s,
                "; service time {v} (median {:.3} → {:.3} h, P(storm > nominal) = {:.2})",
                r.nominal.quantiles[2], r.storm.quantiles[2], r.p_storm_above
            );
        }
        if let Some(r) = find(cancel, o) {
            let _ = write!(
                s,
                "; cancellation rate {} (median {:.3} → {:.3}, P = {:.2})",
                verdict(r.p_storm_above),
                r.nominal.quantiles[2],
                r.storm.quantiles[2],
                r.p_storm_above
            );
        }
        s.push('\n');
    }
    let quiet: Vec<String> = wet.iter().filter(|o| !rose.contains(o)).cloned().collect();
    let conclusion = if rose.is_empty() {
        "No service time rose decisively: the storm the weather shows is not in this posterior's service times.".to_string()
    } else if rose.iter().all(|o| wet.contains(o)) {
        format!(
            "Every origin whose service time rose had storm weather; storm weather without a decisive rise at: {}.",
            list(&quiet)
        )
    } else {
        "Some origin whose service time rose had no storm weather.".to_string()
    };
    let _ = writeln!(
        s,
        "\nService time rose (P ≥ {VERDICT_P}) at: {}. Storm weather at: {}. {conclusion}",
        list(&rose),
        list(&wet),
    );
    s
}

fn list(v: &[String]) -> String {
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::atc::storm::Summary;

    fn day(d: u8) -> Date {
        Date {
            year: 2013,
            month: 2,
            day: d,
        }
    }

    fn reading(a: &str, p: f64) -> AirportReading {
        AirportReading {
            airport: a.into(),
            nominal: Summary::of(&[1.0]),
            storm: Summary::of(&[2.0]),
            p_storm_above: p,
        }
    }

    #[test]
    fn the_embedded_storm_training_days_had_storm_weather_at_every_origin() {
        let fd = crate::diagnose::atc::FlightData::embedded().unwrap();
        let w = crate::diagnose::atc::data::read_daily_weather(
            crate::diagnose::atc::data::WEATHER_NAME,
            crate::diagnose::atc::data::WEATHER_CSV,
        )
        .unwrap();
        for o in ["EWR", "JFK", "LGA"] {
            let nominal = days_weather(o, &fd.split.nominal, &w, &fd.records);
            let storm = days_weather(o, &fd.split.anomaly, &w, &fd.records);
            assert!(stormy(&storm, &nominal), "{o}: {storm:?} vs {nominal:?}");
            assert!(storm.precip_in > 0.35 && nominal.precip_in < 0.05, "{o}");
            assert!(
                storm.cancelled_share > 0.2 && nominal.cancelled_share < 0.02,
                "{o}"
            );
        }
    }

    #[test]
    fn the_check_sets_the_posterior_beside_the_weather() {
        let mut w = HashMap::new();
        let dry = DayWeather {
            hours: 24,
            precip_in: 0.0,
            wet_hours: 0,
            max_wind_mph: 10.0,
            max_gust_mph: 0.0,
            min_visibility_mi: 10.0,
        };
        let snow = DayWeather {
            precip_in: 0.8,
            wet_hours: 15,
            min_visibility_mi: 0.5,
            max_gust_mph: 40.0,
            ..dry.clone()
        };
        for o in ["EWR", "JFK"] {
            w.insert((o.to_string(), day(1)), dry.clone());
        }
        w.insert(("EWR".to_string(), day(8)), snow);
        w.insert(("JFK".to_string(), day(8)), dry.clone());
        let days = CheckDays {
            nominal: &[day(1)],
            anomaly: &[day(8)],
            anomaly_eval: &[],
        };
        let md = check_markdown(
            &["EWR".into(), "JFK".into()],
            &days,
            &w,
            &[],
            &[reading("EWR", 0.97), reading("JFK", 0.5)],
            &[],
        );
        assert!(
            md.contains("| EWR | storm training (mean) | 0.80 | 15.0 | 0.50 | 40 |"),
            "{md}"
        );
        assert!(md.contains("- EWR: storm weather on the training storm days: yes"));
        assert!(
            md.contains("service time rose (median 1.000 → 2.000 h, P(storm > nominal) = 0.97)")
        );
        assert!(md.contains("- JFK: storm weather on the training storm days: no"));
        assert!(
            md.contains("Service time rose (P ≥ 0.9) at: EWR. Storm weather at: EWR. Every origin"),
            "{md}"
        );
        assert_eq!((verdict(0.05), verdict(0.5)), ("fell", "unchanged"));
    }
}
