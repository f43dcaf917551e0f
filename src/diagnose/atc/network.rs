//! The sub-network and the daily schedules of `atc-nyc` (thesis §6.3.1; the
//! rules of docs/reference/systems.md, "atc-nyc"):
//!
//! - airports: the file's origins (EWR, JFK, LGA) and the four destinations
//!   with the most rows in the whole file, cancelled rows included, ties by
//!   code (here); sorted alphabetically (here); routes: every origin →
//!   destination pair with a row, origin-major;
//! - times: clocks become minutes on the New York clock,
//!   t_NY = t_local + 60(−5 − tz), then, in this order, a scheduled arrival
//!   before the scheduled departure moves one day on, an arrival before the
//!   departure one day on, and a departure more than 180 min before its
//!   schedule (it left after midnight) moves one day on with its arrival
//!   *(reference)*. Each flown row must then satisfy
//!   dep − sched_dep = dep_delay and arr − sched_arr = arr_delay, or it is
//!   refused naming its line;
//! - a day's schedule: its rows, diverted ones dropped (no arrival at the
//!   scheduled destination, here), ordered by scheduled departure with ties
//!   in file order.

use super::data::{AirportRecord, Date, FlightRecord};
use crate::error::{Error, Result};
use std::collections::{BTreeMap, HashMap};

/// Minutes in a day.
pub const DAY_MINUTES: i32 = 1440;
/// A departure this many minutes or more before its schedule left after
/// midnight *(reference: −3 h)*.
pub const NEXT_DAY_DEPARTURE_MIN: i32 = -180;

/// The airports and routes the model simulates.
#[derive(Clone, Debug, PartialEq)]
pub struct Network {
    /// Airport codes, alphabetical.
    pub airports: Vec<String>,
    /// Indices (into `airports`) of the origins, alphabetical.
    pub origins: Vec<usize>,
    /// Indices of the destinations, alphabetical.
    pub destinations: Vec<usize>,
    /// The routes (origin, destination), origin-major, alphabetical.
    pub routes: Vec<(usize, usize)>,
    /// Minutes to add to an airport's local clock to read New York time.
    pub clock_offset_min: Vec<i32>,
}

impl Network {
    /// The sub-network of `records`: its origins and the `top` destinations
    /// with the most rows (all rows), with each airport's clock offset from
    /// the airport table.
    pub fn select(
        file: &str,
        records: &[FlightRecord],
        airports: &HashMap<String, AirportRecord>,
        airports_file: &str,
        top: usize,
    ) -> Result<Network> {
        let mut counts: HashMap<&str, usize> = HashMap::new();
        let mut origins: Vec<&str> = Vec::new();
        for r in records {
            *counts.entry(r.dest.as_str()).or_default() += 1;
            if !origins.contains(&r.origin.as_str()) {
                origins.push(r.origin.as_str());
            }
        }
        let mut ranked: Vec<(&str, usize)> = counts
            .into_iter()
            .filter(|(d, _)| !origins.contains(d))
            .collect();
        ranked.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
        if ranked.len() < top {
            return Err(Error::input(format!(
                "{file}: only {} destinations, the sub-network needs {top}",
                ranked.len()
            )));
        }
        let dests: Vec<&str> = ranked[..top].iter().map(|x| x.0).collect();
        let mut codes: Vec<String> = origins
            .iter()
            .chain(&dests)
            .map(|s| s.to_string())
            .collect();
        codes.sort();
        let index = |c: &str| {
            codes
                .iter()
                .position(|x| x == c)
                .expect("airport in the list")
        };
        let mut o_idx: Vec<usize> = origins.iter().map(|c| index(c)).collect();
        let mut d_idx: Vec<usize> = dests.iter().map(|c| index(c)).collect();
        o_idx.sort();
        d_idx.sort();
        let mut routes = Vec::new();
        for &o in &o_idx {
            for &d in &d_idx {
                if records
                    .iter()
                    .any(|r| r.origin == codes[o] && r.dest == codes[d])
                {
                    routes.push((o, d));
                }
            }
        }
        let clock_offset_min = codes
            .iter()
            .map(|c| {
                let a = airports.get(c).ok_or_else(|| {
                    Error::input(format!(
                        "{airports_file}: no airport `{c}` (named in {file})"
                    ))
                })?;
                Ok((60.0 * (-5.0 - a.tz)).round() as i32)
            })
            .collect::<Result<Vec<i32>>>()?;
        Ok(Network {
            airports: codes,
            origins: o_idx,
            destinations: d_idx,
            routes,
            clock_offset_min,
        })
    }

    /// The index of an airport code.
    pub fn airport(&self, code: &str) -> Option<usize> {
        self.airports.iter().position(|c| c == code)
    }

    /// The index of a route.
    pub fn route(&self, origin: usize, dest: usize) -> Option<usize> {
        self.routes.iter().position(|&r| r == (origin, dest))
    }
}

/// One scheduled flight of the sub-network, times in minutes on the New
/// York clock since midnight of its date.
#[derive(Clone, Debug, PartialEq)]
pub struct Flight {
    /// Its row among the file's data rows (0-based).
    pub row: u32,
    /// Its line in the file.
    pub line: usize,
    /// Origin airport (index into [`Network::airports`]).
    pub origin: usize,
    /// Destination airport.
    pub dest: usize,
    /// Its route (index into [`Network::routes`]).
    pub route: usize,
    /// Scheduled departure.
    pub sched_dep: i32,
    /// Scheduled arrival.
    pub sched_arr: i32,
    /// Actual departure (`None` if cancelled).
    pub dep: Option<i32>,
    /// Actual arrival (`None` if cancelled).
    pub arr: Option<i32>,
    /// Never departed.
    pub cancelled: bool,
}

/// The New York clock times of a record: (sched_dep, sched_arr, dep, arr),
/// after the day rules; checks them against the delays of a flown row.
pub fn new_york_times(
    file: &str,
    r: &FlightRecord,
    origin_offset: i32,
    dest_offset: i32,
) -> Result<(i32, i32, Option<i32>, Option<i32>)> {
    let sched_dep = r.sched_dep + origin_offset;
    let mut sched_arr = r.sched_arr + dest_offset;
    let mut dep = r.dep.map(|t| t + origin_offset);
    let mut arr = r.arr.map(|t| t + dest_offset);
    if sched_arr < sched_dep {
        sched_arr += DAY_MINUTES;
    }
    if let (Some(d), Some(a)) = (dep, arr.as_mut()) {
        if *a < d {
            *a += DAY_MINUTES;
        }
    }
    if let Some(d) = dep.as_mut() {
        if *d - sched_dep < NEXT_DAY_DEPARTURE_MIN {
            *d += DAY_MINUTES;
            if let Some(a) = arr.as_mut() {
                *a += DAY_MINUTES;
            }
        }
    }
    if r.flown() {
        let (d, a) = (dep.unwrap_or_default(), arr.unwrap_or_default());
        let (dd, ad) = (
            r.dep_delay.unwrap_or_default(),
            r.arr_delay.unwrap_or_default(),
        );
        if d - sched_dep != dd {
            return Err(Error::input(format!(
                "{file}:{}: columns `sched_dep`, `dep_time`, `dep_delay`: the departure is {} min after \
                 its schedule on the New York clock, but dep_delay says {dd}",
                r.line,
                d - sched_dep
            )));
        }
        if a - sched_arr != ad {
            return Err(Error::input(format!(
                "{file}:{}: columns `sched_arr`, `arr_time`, `arr_delay`: the arrival is {} min after \
                 its schedule on the New York clock, but arr_delay says {ad}",
                r.line,
                a - sched_arr
            )));
        }
    }
    Ok((sched_dep, sched_arr, dep, arr))
}

/// One day of the sub-network.
#[derive(Clone, Debug, PartialEq)]
pub struct DaySchedule {
    /// The date.
    pub date: Date,
    /// Sub-network rows of the day.
    pub rows: usize,
    /// Of which cancelled.
    pub cancelled: usize,
    /// Of which diverted (dropped from `flights`).
    pub diverted: usize,
    /// The non-diverted flights, cancelled included, by scheduled departure
    /// (ties in file order).
    pub flights: Vec<Flight>,
}

impl DaySchedule {
    /// Flown flights (rows − cancelled − diverted).
    pub fn kept(&self) -> usize {
        self.flights.iter().filter(|f| !f.cancelled).count()
    }
    /// Flown flights leaving `origin`.
    pub fn kept_from(&self, origin: usize) -> usize {
        self.flights
            .iter()
            .filter(|f| !f.cancelled && f.origin == origin)
            .count()
    }
}

/// Every day's schedule on `net`, by date.
pub fn daily_schedules(
    file: &str,
    records: &[FlightRecord],
    net: &Network,
) -> Result<Vec<DaySchedule>> {
    let mut days: BTreeMap<Date, DaySchedule> = BTreeMap::new();
    for r in records {
        let (Some(o), Some(d)) = (net.airport(&r.origin), net.airport(&r.dest)) else {
            continue;
        };
        let Some(route) = net.route(o, d) else {
            continue;
        };
        let day = days.entry(r.date).or_insert_with(|| DaySchedule {
            date: r.date,
            rows: 0,
            cancelled: 0,
            diverted: 0,
            flights: Vec::new(),
        });
        day.rows += 1;
        day.cancelled += r.cancelled as usize;
        day.diverted += r.diverted as usize;
        if r.diverted {
            continue;
        }
        let (sched_dep, sched_arr, dep, arr) =
            new_york_times(file, r, net.clock_offset_min[o], net.clock_offset_min[d])?;
        day.flights.push(Flight {
            row: r.row,
            line: r.line,
            origin: o,
            dest: d,
            route,
            sched_dep,
            sched_arr,
            dep,
            arr,
            cancelled: r.cancelled,
        });
    }
    let mut out: Vec<DaySchedule> = days.into_values().collect();
    for d in &mut out {
        d.flights.sort_by_key(|f| f.sched_dep);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(sched_dep: i32, dep: i32, sched_arr: i32, arr: i32, dd: i32, ad: i32) -> FlightRecord {
        FlightRecord {
            row: 0,
            line: 7,
            date: Date::parse("2013-02-01").unwrap(),
            carrier: "XX".into(),
            origin: "LGA".into(),
            dest: "ORD".into(),
            sched_dep,
            dep: Some(dep),
            sched_arr,
            arr: Some(arr),
            dep_delay: Some(dd),
            arr_delay: Some(ad),
            cancelled: false,
            diverted: false,
        }
    }

    #[test]
    fn times_cross_midnight_and_time_zones() {
        // 23:59 → ORD 01:30 (Chicago), left 00:20 next day, landed 02:10 Chicago.
        let r = rec(1439, 20, 90, 130, 21, 40);
        let (sd, sa, d, a) = new_york_times("f", &r, 0, 60).unwrap();
        assert_eq!((sd, sa, d, a), (1439, 1590, Some(1460), Some(1630)));
        // An early departure stays on its day.
        let r = rec(600, 590, 720, 700, -10, -20);
        assert_eq!(
            new_york_times("f", &r, 0, 60).unwrap(),
            (600, 780, Some(590), Some(760))
        );
        // A mismatch with the delay column is refused naming the line.
        let r = rec(600, 590, 720, 700, -10, -19);
        let e = new_york_times("f.csv", &r, 0, 60).unwrap_err().to_string();
        assert!(e.starts_with("f.csv:7: columns `sched_arr`"), "{e}");
    }
}
