//! `atc-nyc`: the loader against the per-day table of
//! docs/reference/systems.md ("atc-nyc"), the time rules, the day rule, a
//! queue small enough to check by hand, and the gradient of the log-joint
//! against central finite differences.

use failmode::diagnose::atc::data::Date;
use failmode::diagnose::atc::objective::ObjectiveKind;
use failmode::diagnose::atc::queue::{
    Discipline, Nuisance, Observer, QueueParams, SimConfig, SimFlight, Site, simulate,
};
use failmode::diagnose::atc::{AtcNyc, AtcOptions, DayRole, FlightData, LatentSet};
use failmode::diagnose::latent::LatentModel;
use std::sync::OnceLock;

#[path = "common/atc_point.rs"]
mod atc_point;
use atc_point::{key, point};

fn data() -> &'static FlightData {
    static D: OnceLock<FlightData> = OnceLock::new();
    D.get_or_init(|| FlightData::embedded().expect("the embedded data load"))
}

fn date(s: &str) -> Date {
    Date::parse(&format!("2013-{s}")).unwrap()
}

/// (role, date, rows, cancelled, diverted, kept, EWR, JFK, LGA).
type Row = (
    &'static str,
    &'static str,
    usize,
    usize,
    usize,
    usize,
    usize,
    usize,
    usize,
);
const TABLE: [Row; 23] = [
    ("nominal", "02-13", 179, 0, 0, 179, 59, 44, 76),
    ("nominal", "02-14", 186, 1, 0, 185, 65, 42, 78),
    ("nominal", "02-15", 189, 3, 0, 186, 64, 44, 78),
    ("nominal", "02-16", 130, 0, 0, 130, 46, 43, 41),
    ("nominal", "02-17", 153, 3, 1, 149, 55, 40, 54),
    ("nominal", "02-18", 179, 2, 1, 176, 61, 43, 72),
    ("nominal", "02-19", 186, 5, 0, 181, 61, 43, 77),
    ("nominal", "02-20", 188, 2, 0, 186, 63, 43, 80),
    ("nominal", "02-22", 189, 5, 0, 184, 63, 43, 78),
    ("nominal-eval", "01-26", 122, 1, 0, 121, 39, 39, 43),
    ("nominal-eval", "01-29", 172, 2, 2, 168, 56, 39, 73),
    ("nominal-eval", "02-01", 178, 1, 1, 176, 59, 42, 75),
    ("nominal-eval", "02-02", 121, 1, 1, 119, 37, 40, 42),
    ("nominal-eval", "02-04", 177, 0, 1, 176, 59, 41, 76),
    ("nominal-eval", "02-05", 173, 1, 0, 172, 57, 40, 75),
    ("nominal-eval", "02-06", 174, 0, 0, 174, 58, 40, 76),
    ("nominal-eval", "02-07", 178, 4, 0, 174, 57, 40, 77),
    ("nominal-eval", "02-12", 172, 2, 1, 169, 57, 40, 72),
    ("anomaly", "01-30", 175, 21, 2, 152, 50, 37, 65),
    ("anomaly-eval", "01-31", 178, 17, 1, 160, 55, 39, 66),
    ("anomaly", "02-08", 179, 97, 1, 81, 25, 20, 36),
    ("anomaly-eval", "02-09", 120, 77, 0, 43, 14, 13, 16),
    ("anomaly", "02-11", 180, 9, 1, 170, 57, 40, 73),
];

#[test]
fn sub_network_is_three_origins_by_four_destinations() {
    let net = &data().network;
    assert_eq!(
        net.airports,
        ["ATL", "BOS", "EWR", "JFK", "LGA", "MCO", "ORD"]
    );
    assert_eq!(net.routes.len(), 12);
    let ord = net.airport("ORD").unwrap();
    assert_eq!(net.clock_offset_min[ord], 60);
    assert!(
        net.clock_offset_min
            .iter()
            .enumerate()
            .all(|(i, &o)| i == ord || o == 0)
    );
    let s = &data().schedules;
    assert_eq!(s.len(), 30);
    let sum = |f: fn(&failmode::diagnose::atc::network::DaySchedule) -> usize| {
        s.iter().map(f).sum::<usize>()
    };
    assert_eq!(
        (sum(|d| d.rows), sum(|d| d.cancelled), sum(|d| d.diverted)),
        (5001, 286, 14)
    );
}

#[test]
fn loader_reproduces_every_line_of_the_day_table() {
    let d = data();
    let net = &d.network;
    let (ewr, jfk, lga) = (
        net.airport("EWR").unwrap(),
        net.airport("JFK").unwrap(),
        net.airport("LGA").unwrap(),
    );
    let mut totals = std::collections::BTreeMap::<&str, [usize; 4]>::new();
    for &(role, day, rows, canc, div, kept, e, j, l) in &TABLE {
        let s = d.schedule(date(day)).unwrap();
        let got = (
            s.rows,
            s.cancelled,
            s.diverted,
            s.kept(),
            s.kept_from(ewr),
            s.kept_from(jfk),
            s.kept_from(lga),
        );
        assert_eq!(got, (rows, canc, div, kept, e, j, l), "{role} {day}");
        let t = totals.entry(role).or_default();
        for (x, v) in t.iter_mut().zip([rows, canc, div, kept]) {
            *x += v;
        }
    }
    assert_eq!(totals["nominal"], [1579, 21, 2, 1556]);
    assert_eq!(totals["nominal-eval"], [1467, 12, 6, 1449]);
    assert_eq!(totals["anomaly"], [534, 127, 4, 403]);
    assert_eq!(totals["anomaly-eval"], [298, 94, 1, 203]);
    let all = totals.values().fold([0; 4], |a, t| {
        [a[0] + t[0], a[1] + t[1], a[2] + t[2], a[3] + t[3]]
    });
    assert_eq!(all, [3878, 254, 13, 3611]);
}

#[test]
fn times_match_the_delays_on_every_kept_row() {
    let d = data();
    let mut checked = 0;
    for s in &d.schedules {
        for f in s.flights.iter().filter(|f| !f.cancelled) {
            let r = &d.records[f.row as usize];
            assert_eq!(
                f.dep.unwrap() - f.sched_dep,
                r.dep_delay.unwrap(),
                "line {}",
                f.line
            );
            assert_eq!(
                f.arr.unwrap() - f.sched_arr,
                r.arr_delay.unwrap(),
                "line {}",
                f.line
            );
            assert!(
                f.sched_arr > f.sched_dep && f.arr.unwrap() > f.dep.unwrap(),
                "line {}",
                f.line
            );
            checked += 1;
        }
        assert!(
            s.flights
                .windows(2)
                .all(|w| w[0].sched_dep <= w[1].sched_dep)
        );
        assert!(
            s.flights
                .windows(2)
                .all(|w| w[0].sched_dep < w[1].sched_dep || w[0].row < w[1].row)
        );
    }
    assert_eq!(checked, 5001 - 286 - 14);
}

#[test]
fn day_rule_gives_the_listed_days() {
    let split = &data().split;
    let dates = |xs: &[&str]| xs.iter().map(|s| date(s)).collect::<Vec<_>>();
    let nominal: Vec<&str> = TABLE
        .iter()
        .filter(|r| r.0 == "nominal")
        .map(|r| r.1)
        .collect();
    let nominal_eval: Vec<&str> = TABLE
        .iter()
        .filter(|r| r.0 == "nominal-eval")
        .map(|r| r.1)
        .collect();
    assert_eq!(split.nominal, dates(&nominal));
    assert_eq!(split.nominal_eval, dates(&nominal_eval));
    assert_eq!(split.anomaly, dates(&["01-30", "02-08", "02-11"]));
    assert_eq!(split.anomaly_eval, dates(&["01-31", "02-09"]));
    let stats = &data().stats;
    let st = |s: &str| stats.iter().find(|d| d.date == date(s)).unwrap();
    assert_eq!(stats.iter().filter(|d| d.nominal()).count(), 18);
    assert_eq!(
        stats.iter().filter(|d| d.cancelled_share() < 0.02).count(),
        20
    );
    assert!(
        (st("01-27").precip_in - 1.16).abs() < 1e-9 && (st("02-23").precip_in - 0.38).abs() < 1e-9
    );
    assert!((st("02-08").cancelled_share() - 472.0 / 930.0).abs() < 1e-15);
    assert!(!st("01-28").anomaly() && st("02-11").anomaly());
}

#[test]
fn model_items_latents_and_counts() {
    let m = AtcNyc::new(AtcOptions::default()).unwrap();
    assert_eq!(m.dim(), 19);
    let names = m.latent_names();
    assert_eq!(names[0], "log_service_ATL");
    assert_eq!(names[7], "log_travel_EWR_ATL");
    assert_eq!(names[18], "log_travel_LGA_ORD");
    let sets = m.day_sets();
    assert_eq!(
        (
            sets.nominal.len(),
            sets.nominal_eval.len(),
            sets.anomaly.len(),
            sets.anomaly_eval.len()
        ),
        (9, 9, 3, 2)
    );
    assert_eq!(m.item_count(), 23);
    assert_eq!(m.day(sets.anomaly[1]), (date("02-08"), DayRole::Anomaly));
    assert_eq!(m.observation_count(&sets.nominal), 1556.0);
    assert_eq!(
        m.observation_count(&[sets.anomaly[1], sets.anomaly[1]]),
        162.0
    );
    let c = AtcNyc::new(AtcOptions {
        cancellations: true,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(c.dim(), 22);
    assert_eq!(
        c.latent_names()[7..10],
        ["log_cancel_EWR", "log_cancel_JFK", "log_cancel_LGA"]
    );
    assert_eq!(c.observation_count(&c.day_sets().anomaly), 534.0 - 4.0);
    let r = AtcNyc::new(AtcOptions {
        objective: ObjectiveKind::Reference,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(r.dim(), 63);
    let rc = AtcNyc::new(AtcOptions {
        objective: ObjectiveKind::Reference,
        cancellations: true,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(rc.dim(), 77);
    let all = |cancellations| AtcOptions {
        latents: LatentSet::All,
        cancellations,
        ..Default::default()
    };
    let a = AtcNyc::new(all(false)).unwrap();
    assert_eq!(a.dim(), 56);
    assert!(!a.latent_names().contains(&"log_travel_ATL_ATL".to_string()));
    assert_eq!(AtcNyc::new(all(true)).unwrap().dim(), 70);
    assert_eq!(
        ObjectiveKind::parse("reference").unwrap(),
        ObjectiveKind::Reference
    );
    assert_eq!(Discipline::parse("lindley").unwrap(), Discipline::Lindley);
    let e = LatentSet::parse("some").unwrap_err();
    assert_eq!(
        (e.exit_code(), e.to_string().as_str()),
        (2, "--latents: expected used or all, found `some`")
    );
}

#[test]
fn bad_rows_are_refused_naming_file_line_and_column() {
    let head = "date,carrier,flight,tailnum,origin,dest,sched_dep,dep_time,sched_arr,arr_time,dep_delay,arr_delay,air_time,distance,cancelled,diverted_or_no_arr\n";
    let good = "2013-01-25,US,1,N1,EWR,ORD,0500,0500,0648,0700,0,12,79,529,0,0\n";
    let weather = ("w.csv", "origin,date,precip\nEWR,2013-01-25,0\n");
    let airports = (
        "a.csv",
        "faa,tz,dst\nEWR,-5,A\nORD,-6,A\nATL,-5,A\nBOS,-5,A\nMCO,-5,A\n",
    );
    let bad = "2013-01-25,US,1,N1,EWR,ORD,0500,05x0,0648,0700,0,12,79,529,0,0\n";
    let text = format!("{head}{good}{bad}");
    let e = FlightData::from_texts(("f.csv", &text), weather, airports).unwrap_err();
    assert_eq!(e.exit_code(), 2);
    assert!(
        e.to_string().starts_with("f.csv:3: column `dep_time`"),
        "{e}"
    );
    // A delay that disagrees with the clocks on the New York clock.
    let wrong = "2013-01-25,US,1,N1,EWR,ATL,0500,0500,0648,0700,0,11,79,529,0,0\n";
    let text = format!(
        "{head}{good}{wrong}2013-01-25,US,1,N1,EWR,BOS,0500,0500,0648,0648,0,0,1,1,0,0\n2013-01-25,US,1,N1,EWR,MCO,0500,0500,0648,0648,0,0,1,1,0,0\n"
    );
    let e = FlightData::from_texts(("f.csv", &text), weather, airports).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("f.csv:3: columns `sched_arr`, `arr_time`, `arr_delay`"),
        "{e}"
    );
}

/// Draws given by hand: service E per (row, site), travel ε per row.
struct Fixed;
impl Nuisance for Fixed {
    fn exponential(&self, row: u32, site: Site) -> f64 {
        match (row, site) {
            (0, Site::DepartureService) => 1.0,
            (1, Site::DepartureService) => 2.0,
            (2, Site::DepartureService) => 0.5,
            (_, Site::ArrivalService) => 1.0,
            _ => unreachable!(),
        }
    }
    fn normal(&self, row: u32, _site: Site) -> f64 {
        [0.0, 1.0, -1.0][row as usize]
    }
}

#[derive(Default)]
struct Record {
    dep: Vec<(u32, f64)>,
    arr: Vec<(u32, f64)>,
    cancel: Vec<(u32, f64)>,
}
impl Observer<f64> for Record {
    fn cancellation(&mut self, f: &SimFlight, p: f64) {
        self.cancel.push((f.row, p));
    }
    fn departure(&mut self, f: &SimFlight, exit: f64) {
        self.dep.push((f.row, exit));
    }
    fn arrival(&mut self, f: &SimFlight, exit: f64) {
        self.arr.push((f.row, exit));
    }
}

fn flight(row: u32, sched_min: i32, y_dep: f64) -> SimFlight {
    SimFlight {
        row,
        origin: 0,
        dest: 1,
        route: 0,
        cancelled: false,
        sched_dep_min: sched_min,
        sched_dep: sched_min as f64 / 60.0,
        y_dep,
        y_arr: f64::NAN,
    }
}

#[test]
fn three_flights_by_hand() {
    // Airport 0 (origin) μ = 0.3 h, airport 1 (destination) μ = 0.05 h,
    // travel μ = 1 h, dt = 0.2 h (12 min). Flights scheduled 10:00, 10:06 and
    // 10:30, observed departing 10.35, 10.75 and 10.72 h; service draws
    // E = 1, 2, 0.5 at the origin and 1 at the destination; travel ε = 0, 1, −1.
    //
    // Step 50 (t = 10.0): f0 joins, start 10.0; draws 0.3 → exit 10.3.
    // Step 51 (10.2): f1 joins, start 10.1, wait 0 (f0's draw came before it).
    // Step 52 (10.4): f0 leaves at 10.3 and lands at 10.35 + 1.0 = 11.35;
    //   f1 draws 0.6 → exit 10.1 + 0.6 = 10.7.
    // Step 53 (10.6): f2 joins, start 10.5, wait 0: it does not pay f1's draw.
    // Step 54 (10.8): f1 leaves at 10.7 (lands 10.75 + 1.1 = 11.85); f2 draws
    //   0.15 → exit 10.65, before f1's: leaves too (lands 10.72 + 0.9 = 11.62).
    // Step 57 (11.4): f0 lands and joins; step 58 (11.6): exit 11.4, leaves.
    // Step 59 (11.8): f2 joins; step 60 (12.0): exit 11.67 leaves; f1 joins.
    // Step 61 (12.2): f1 exit 11.9 leaves; nothing is left.
    let flights = [
        flight(0, 600, 10.35),
        flight(1, 606, 10.75),
        flight(2, 630, 10.72),
    ];
    let service = [0.3, 0.05];
    let travel = [1.0];
    let params = QueueParams {
        service: &service,
        travel: &travel,
        turnaround: None,
        cancel_prob: None,
        aircraft: None,
    };
    let mut rec = Record::default();
    let steps = simulate(
        &flights,
        2,
        &params,
        &SimConfig::default(),
        &Fixed,
        &mut rec,
    )
    .unwrap();
    let close = |got: &[(u32, f64)], want: &[(u32, f64)]| {
        assert_eq!(got.len(), want.len(), "{got:?}");
        for (g, w) in got.iter().zip(want) {
            assert!(
                g.0 == w.0 && (g.1 - w.1).abs() < 1e-12,
                "{got:?} vs {want:?}"
            );
        }
    };
    close(&rec.dep, &[(0, 10.3), (1, 10.7), (2, 10.65)]);
    close(&rec.arr, &[(0, 11.4), (2, 11.67), (1, 11.9)]);
    assert_eq!(steps, 61);
    // Lindley's recursion instead: f1 exits max(10.1, 10.3) + 0.6 = 10.9,
    // f2 max(10.5, 10.9) + 0.15 = 11.05.
    let lindley = SimConfig {
        discipline: Discipline::Lindley,
        ..SimConfig::default()
    };
    let mut rec = Record::default();
    simulate(&flights, 2, &params, &lindley, &Fixed, &mut rec).unwrap();
    close(&rec.dep, &[(0, 10.3), (1, 10.9), (2, 11.05)]);
}

#[test]
fn aircraft_shortage_by_hand() {
    // One origin with A = 1.5 aircraft (2 ready at time 0) and p_c = 0.1;
    // three flights due at 10:00; reserves arrive from 10.4 h on.
    //
    // Step 50 (10.0): one group of n = 3, P = 1 − 0.9·σ(10(1.5/3 − 0.25)).
    //   f0 and f1 take the two aircraft (A = −0.5); f2 goes back to pending.
    //   f0 draws 0.3, paid by f0 and f1 (both queued): f0 exits 10.3.
    // Step 51 (10.2): f2 alone, P = 1 − 0.9·σ(10(−0.5 − 0.25)); no aircraft.
    // Step 52 (10.4): a reserve aircraft ready at 10.4 (A = 0.5); f2 meets
    //   P = 1 − 0.9·σ(10(0.5 − 0.25)), starts at max(10.4, 10.0). f0 leaves at
    //   10.3; f1 draws 0.6, paid by f1 and f2: f1 exits 10.0 + 0.9 = 10.9.
    // Step 55 (11.0): f1 leaves; f2 draws 0.15: exit 10.4 + 0.75 = 11.15.
    let flights = [
        flight(0, 600, 10.35),
        flight(1, 600, 10.95),
        flight(2, 600, 11.2),
    ];
    let (service, travel) = ([0.3, 0.05], [1.0]);
    let (pc, aircraft) = ([0.1, 0.0], [1.5, 1000.0]);
    let params = QueueParams {
        service: &service,
        travel: &travel,
        turnaround: None,
        cancel_prob: Some(&pc),
        aircraft: Some(&aircraft),
    };
    let cfg = SimConfig {
        far_future_h: 10.4,
        ..SimConfig::default()
    };
    let mut rec = Record::default();
    simulate(&flights, 2, &params, &cfg, &Fixed, &mut rec).unwrap();
    let sig = |x: f64| 1.0 / (1.0 + (-x).exp());
    let (p1, p2, p3) = (
        1.0 - 0.9 * sig(2.5),
        1.0 - 0.9 * sig(-7.5),
        1.0 - 0.9 * sig(2.5),
    );
    let want = [(0, p1), (1, p1), (2, p1), (2, p2), (2, p3)];
    assert_eq!(rec.cancel.len(), want.len(), "{:?}", rec.cancel);
    for (g, w) in rec.cancel.iter().zip(&want) {
        assert!(
            g.0 == w.0 && (g.1 - w.1).abs() < 1e-12,
            "{:?} vs {want:?}",
            rec.cancel
        );
    }
    let exits: Vec<(u32, f64)> = rec.dep.clone();
    assert_eq!(exits.len(), 3);
    for (g, w) in exits.iter().zip([(0, 10.3), (1, 10.9), (2, 11.15)]) {
        assert!(g.0 == w.0 && (g.1 - w.1).abs() < 1e-12, "{exits:?}");
    }
}

fn check_gradient(m: &AtcNyc, items: &[usize]) {
    let u = point(m);
    let mut g = vec![0.0; m.dim()];
    let v = m.log_joint(&u, items, key(3), &mut g);
    assert!(v.is_finite());
    let f = |x: &[f64]| m.log_joint_generic::<f64>(x, items, key(3));
    assert!(
        (f(&u) - v).abs() <= 1e-9 * v.abs(),
        "f64 and dual values differ"
    );
    for i in 0..m.dim() {
        let fd = |h: f64| {
            let (mut p, mut q) = (u.clone(), u.clone());
            p[i] += h;
            q[i] -= h;
            (f(&p) - f(&q)) / (2.0 * h)
        };
        let (a, b) = (fd(1e-5), fd(5e-6));
        assert!(
            (a - b).abs() <= 1e-4 * (1.0 + a.abs()),
            "coordinate {i}: not smooth here ({a} vs {b})"
        );
        assert!(
            (g[i] - a).abs() <= 1e-5 * (1.0 + a.abs()),
            "coordinate {i}: {} vs fd {a}",
            g[i]
        );
    }
}

#[test]
fn gradient_matches_finite_differences() {
    let m = AtcNyc::new(AtcOptions::default()).unwrap();
    check_gradient(&m, &m.day_sets().anomaly);
    let c = AtcNyc::new(AtcOptions {
        cancellations: true,
        ..Default::default()
    })
    .unwrap();
    check_gradient(&c, &c.day_sets().anomaly[..1]);
    for cancellations in [false, true] {
        let r = AtcNyc::new(AtcOptions {
            objective: ObjectiveKind::Reference,
            cancellations,
            ..Default::default()
        })
        .unwrap();
        check_gradient(&r, &r.day_sets().anomaly[2..]);
    }
}

#[test]
fn log_joint_is_deterministic_and_keyed() {
    let m = AtcNyc::new(AtcOptions::default()).unwrap();
    let u = point(&m);
    let items = m.day_sets().nominal.clone();
    let mut g1 = vec![0.0; m.dim()];
    let mut g2 = vec![0.0; m.dim()];
    let a = m.log_joint(&u, &items, key(0), &mut g1);
    let b = m.log_joint(&u, &items, key(0), &mut g2);
    assert_eq!(a.to_bits(), b.to_bits());
    assert_eq!(g1, g2);
    let c = m.log_joint(&u, &items, key(1), &mut g2);
    assert_ne!(a, c);
    // A repeated day draws anew in its second slot.
    let d = items[0];
    let one = m.log_joint_generic::<f64>(&u, &[d], key(0));
    let two = m.log_joint_generic::<f64>(&u, &[d, d], key(0));
    let prior = m.log_joint_generic::<f64>(&u, &[], key(0));
    assert!(((two - prior) - 2.0 * (one - prior)).abs() > 1e-6);
    // A non-finite latent fails the evaluation.
    let mut bad = u.clone();
    bad[0] = 1e6;
    assert!(!m.log_joint(&bad, &items, key(0), &mut g1).is_finite());
}

/// The storm reading in its simplest form: along a common mean service time
/// of the three New York airports (other latents fixed), the storm training
/// days are best explained by a longer service than the nominal days.
#[test]
fn storm_days_favour_longer_new_york_service() {
    let m = AtcNyc::new(AtcOptions::default()).unwrap();
    let u0 = point(&m);
    let names = m.latent_names();
    let profile = |items: &[usize], mu: f64| -> f64 {
        let mut u = u0.clone();
        for a in ["EWR", "JFK", "LGA"] {
            let i = names
                .iter()
                .position(|n| *n == format!("log_service_{a}"))
                .unwrap();
            u[i] = mu.ln();
        }
        (0..4)
            .map(|s| m.log_joint_generic::<f64>(&u, items, key(s)))
            .sum::<f64>()
            / 4.0
    };
    let sets = m.day_sets();
    let (nominal, storm) = (&sets.nominal, &sets.anomaly);
    assert!(profile(nominal, 0.02) > profile(nominal, 0.1));
    assert!(profile(storm, 0.1) > profile(storm, 0.02));
    assert!(profile(storm, 0.1) > profile(storm, 0.3));
}
