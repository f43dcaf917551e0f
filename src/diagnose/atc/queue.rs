//! The air-traffic queueing simulation of one day (thesis §6.3.1; the
//! authors' network model), generic over [`Real`] so one implementation gives
//! values and forward-mode gradients.
//!
//! Every airport has a FIFO runway queue of entries {flight, start, wait,
//! exit}, an aircraft count A with a FIFO list of ready times and a
//! turnaround list; flights in the air wait in an in-transit list. Step
//! k = 1, 2, … at t_k = k·dt runs, until nothing is pending, in transit or
//! queued (docs/reference/systems.md, "atc-nyc", steps 1–5):
//!
//! 1. turnarounds r ≤ t_k make an aircraft ready (A += 1, r appended);
//! 2. from t_k ≥ 30 h every airport gets one more aircraft, ready at t_k;
//! 3. pending flights with sched_dep ≤ t_k, grouped by origin in pending
//!    order, meet the cancellation probability
//!    P = 1 − (1 − p_c)·σ(10(A/n − 0.25)) (A before the group departs); a
//!    flight observed cancelled is finished; otherwise with A ≤ 0 it goes
//!    back to the end of the pending list, else it takes the first ready
//!    aircraft a and joins the origin's queue with start = max(a, sched_dep);
//! 4. at each airport, while the head has no exit or exit ≤ t_k: a head
//!    without exit draws its service s = μ·E, E ~ Exp(1), which is added to
//!    the wait of every entry then in the queue, and gets
//!    exit = start + wait; an exit ≤ t_k leaves: a departure is observed
//!    (y_dep) and flies for τ = μ_od(1 + 0.1ε), landing at y_dep + τ; an
//!    arrival is observed (y_arr) and, where turnaround means exist, turns
//!    around in μ_ta(1 + 0.1ε) from y_arr;
//! 5. in-transit flights with landing time ≤ t_k join their destination's
//!    queue with start = landing time.
//!
//! The recursion is not Lindley's: an entry pays every service drawn while
//! it waits, its own included, so exits need not follow queue order.
//! [`Discipline::Lindley`] uses exit = max(start, previous exit) + s instead
//! (here). Travel and turnaround start from the observed times.
//!
//! The simulation reports every draw and observation to an [`Observer`],
//! which builds the objective; the nuisance draws come from a [`Nuisance`].

use crate::ad::Real;
use crate::ad::smooth::sigmoid;
use std::collections::VecDeque;

/// Which draw of a flight a nuisance variable is (the `site` of its key).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Site {
    /// The service of its departure at the origin's runway.
    DepartureService = 0,
    /// The service of its arrival at the destination's runway.
    ArrivalService = 1,
    /// Its travel-time noise ε.
    Travel = 2,
    /// The turnaround noise ε of its aircraft at the destination.
    Turnaround = 3,
}

/// The source of nuisance draws, keyed per flight and site.
pub trait Nuisance {
    /// E ~ Exp(1) for flight `row`, site `site`.
    fn exponential(&self, row: u32, site: Site) -> f64;
    /// ε ~ N(0, 1) for flight `row`, site `site`.
    fn normal(&self, row: u32, site: Site) -> f64;
}

/// One flight as the simulation sees it: times in hours on the New York
/// clock, the scheduled departure also in minutes (data times compare in
/// integer minutes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimFlight {
    /// Its row in the file (the key of its draws).
    pub row: u32,
    /// Origin airport index.
    pub origin: u16,
    /// Destination airport index.
    pub dest: u16,
    /// Route index.
    pub route: u16,
    /// Observed cancellation indicator κ.
    pub cancelled: bool,
    /// Scheduled departure, minutes.
    pub sched_dep_min: i32,
    /// Scheduled departure, hours.
    pub sched_dep: f64,
    /// Observed departure y_dep, hours (NaN if cancelled).
    pub y_dep: f64,
    /// Observed arrival y_arr, hours (NaN if cancelled).
    pub y_arr: f64,
}

/// How a runway queue turns services into exits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Discipline {
    /// The authors' recursion: each entry pays every service drawn while it
    /// waits (steps 1–5 above).
    Paper,
    /// Lindley's recursion: exit = max(start, previous exit) + s.
    Lindley,
}

/// Constants of the simulation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimConfig {
    /// The step dt in minutes (0.2 h = 12 min, reference).
    pub dt_min: f64,
    /// From this time (hours) every airport gains an aircraft per step.
    pub far_future_h: f64,
    /// More steps than this fail the day.
    pub max_steps: usize,
    /// The queue discipline.
    pub discipline: Discipline,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            dt_min: 12.0,
            far_future_h: 30.0,
            max_steps: 10_000,
            discipline: Discipline::Paper,
        }
    }
}

/// The latent quantities of one simulation, per airport or route index.
#[derive(Clone, Copy, Debug)]
pub struct QueueParams<'a, R> {
    /// Mean service time μ_a per airport, hours.
    pub service: &'a [R],
    /// Mean travel time μ_od per route, hours.
    pub travel: &'a [R],
    /// Mean turnaround time per airport; `None`: arrivals do not turn around.
    pub turnaround: Option<&'a [R]>,
    /// Base cancellation probability p_c per airport; `None`: 0.
    pub cancel_prob: Option<&'a [R]>,
    /// Initial aircraft A per airport, with ⌈A⌉ ready at time 0; `None`: 1000.
    pub aircraft: Option<&'a [R]>,
}

/// Aircraft when the model has none of its own *(reference)*.
pub const DEFAULT_AIRCRAFT: f64 = 1000.0;

/// What the simulation reports; the objective adds up what it needs.
pub trait Observer<R: Real> {
    /// A flight met the cancellation probability P (its κ is observed).
    fn cancellation(&mut self, _flight: &SimFlight, _p: R) {}
    /// A service s = μ·E was drawn.
    fn service(&mut self, _mean: R, _s: R, _e: f64) {}
    /// A departure left its queue at `exit`; y_dep is observed.
    fn departure(&mut self, _flight: &SimFlight, _exit: R) {}
    /// An arrival left its queue at `exit`; y_arr is observed.
    fn arrival(&mut self, _flight: &SimFlight, _exit: R) {}
    /// A travel time τ = μ(1 + 0.1ε) was drawn.
    fn travel(&mut self, _mean: R, _tau: R, _eps: f64) {}
    /// A turnaround time μ(1 + 0.1ε) was drawn.
    fn turnaround(&mut self, _mean: R, _time: R, _eps: f64) {}
}

/// Why a simulation gave no value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimFailure {
    /// A draw was not finite.
    NonFinite,
    /// More than [`SimConfig::max_steps`] steps.
    TooManySteps,
}

/// Relative spread of travel and turnaround times *(reference)*.
pub const TIME_VARIATION: f64 = 0.1;

struct Entry<R> {
    flight: u32,
    arriving: bool,
    start: R,
    wait: R,
    exit: Option<R>,
}

struct Airport<R> {
    queue: VecDeque<Entry<R>>,
    aircraft: R,
    ready_at_zero: usize,
    ready: VecDeque<R>,
    turnarounds: Vec<R>,
    last_exit: Option<R>,
}

/// Simulates one day. `flights` are in pending order (scheduled departure,
/// ties in file order); `n_airports` bounds the airport indices. Returns the
/// number of steps taken.
pub fn simulate<R: Real>(
    flights: &[SimFlight],
    n_airports: usize,
    params: &QueueParams<'_, R>,
    cfg: &SimConfig,
    noise: &impl Nuisance,
    obs: &mut impl Observer<R>,
) -> Result<usize, SimFailure> {
    // Airports in order of first appearance among origins, then destinations.
    let mut order: Vec<usize> = Vec::new();
    for f in flights {
        if !order.contains(&(f.origin as usize)) {
            order.push(f.origin as usize);
        }
    }
    for f in flights {
        if !order.contains(&(f.dest as usize)) {
            order.push(f.dest as usize);
        }
    }
    let mut airports: Vec<Airport<R>> = (0..n_airports)
        .map(|a| {
            let count = params.aircraft.map_or(R::cst(DEFAULT_AIRCRAFT), |x| x[a]);
            let v = count.value();
            Airport {
                queue: VecDeque::new(),
                aircraft: count,
                ready_at_zero: if v > 0.0 { v.ceil() as usize } else { 0 },
                ready: VecDeque::new(),
                turnarounds: Vec::new(),
                last_exit: None,
            }
        })
        .collect();
    let mut next = 0usize; // flights[next..] are pending and not yet ready
    let mut delayed: Vec<u32> = Vec::new(); // ready flights sent back, in order
    let mut ready_now: Vec<u32> = Vec::new();
    let mut in_transit: Vec<(u32, R)> = Vec::new();
    let mut groups: Vec<(usize, usize)> = Vec::new(); // (origin, count)
    let mut k = 0usize;
    loop {
        let done = next == flights.len()
            && delayed.is_empty()
            && in_transit.is_empty()
            && order.iter().all(|&a| airports[a].queue.is_empty());
        if done {
            return Ok(k);
        }
        k += 1;
        if k > cfg.max_steps {
            return Err(SimFailure::TooManySteps);
        }
        let t_min = k as f64 * cfg.dt_min;
        let t_h = t_min / 60.0;
        let t = R::cst(t_h);
        // 1. Turnarounds.
        for &a in &order {
            let ap = &mut airports[a];
            if ap.turnarounds.is_empty() {
                continue;
            }
            let mut keep = Vec::with_capacity(ap.turnarounds.len());
            for &r in &ap.turnarounds {
                if r.value() <= t_h {
                    ap.aircraft += R::one();
                    ap.ready.push_back(r);
                } else {
                    keep.push(r);
                }
            }
            ap.turnarounds = keep;
        }
        // 2. Reserve aircraft far in the future.
        if t_h >= cfg.far_future_h {
            for &a in &order {
                airports[a].aircraft += R::one();
                airports[a].ready.push_back(t);
            }
        }
        // 3. Departures to the runway queues.
        ready_now.clear();
        while next < flights.len() && (flights[next].sched_dep_min as f64) <= t_min {
            ready_now.push(next as u32);
            next += 1;
        }
        ready_now.append(&mut delayed);
        if !ready_now.is_empty() {
            groups.clear();
            for &i in &ready_now {
                let o = flights[i as usize].origin as usize;
                match groups.iter_mut().find(|g| g.0 == o) {
                    Some(g) => g.1 += 1,
                    None => groups.push((o, 1)),
                }
            }
            for &(o, n) in &groups {
                let ap = &mut airports[o];
                let pc = params.cancel_prob.map_or(R::zero(), |p| p[o]);
                let p = R::one()
                    - (R::one() - pc)
                        * sigmoid(R::cst(10.0) * (ap.aircraft / R::cst(n as f64) - R::cst(0.25)));
                for &i in ready_now
                    .iter()
                    .filter(|&&i| flights[i as usize].origin as usize == o)
                {
                    let f = &flights[i as usize];
                    obs.cancellation(f, p);
                    if f.cancelled {
                        continue;
                    }
                    if ap.aircraft.value() <= 0.0 {
                        delayed.push(i);
                        continue;
                    }
                    ap.aircraft -= R::one();
                    let a = if ap.ready_at_zero > 0 {
                        ap.ready_at_zero -= 1;
                        R::zero()
                    } else {
                        ap.ready.pop_front().unwrap_or(R::zero())
                    };
                    ap.queue.push_back(Entry {
                        flight: i,
                        arriving: false,
                        start: a.max(R::cst(f.sched_dep)),
                        wait: R::zero(),
                        exit: None,
                    });
                }
            }
        }
        // 4. Runway service.
        for &a in &order {
            loop {
                let ap = &mut airports[a];
                let Some(head) = ap.queue.front() else { break };
                if head.exit.is_none() {
                    let f = &flights[head.flight as usize];
                    let site = if head.arriving {
                        Site::ArrivalService
                    } else {
                        Site::DepartureService
                    };
                    let e = noise.exponential(f.row, site);
                    let s = params.service[a] * R::cst(e);
                    if !s.is_finite() {
                        return Err(SimFailure::NonFinite);
                    }
                    obs.service(params.service[a], s, e);
                    let exit = match cfg.discipline {
                        Discipline::Paper => {
                            for q in ap.queue.iter_mut() {
                                q.wait += s;
                            }
                            let h = &ap.queue[0];
                            h.start + h.wait
                        }
                        Discipline::Lindley => {
                            let h = &ap.queue[0];
                            match ap.last_exit {
                                Some(prev) => h.start.max(prev) + s,
                                None => h.start + s,
                            }
                        }
                    };
                    ap.queue[0].exit = Some(exit);
                }
                let exit = ap.queue[0].exit.expect("assigned above");
                if exit.value() > t_h {
                    break;
                }
                let entry = ap.queue.pop_front().expect("non-empty");
                ap.last_exit = Some(exit);
                let f = &flights[entry.flight as usize];
                if !entry.arriving {
                    obs.departure(f, exit);
                    let mean = params.travel[f.route as usize];
                    let eps = noise.normal(f.row, Site::Travel);
                    let tau = mean * R::cst(1.0 + TIME_VARIATION * eps);
                    if !tau.is_finite() {
                        return Err(SimFailure::NonFinite);
                    }
                    obs.travel(mean, tau, eps);
                    in_transit.push((entry.flight, R::cst(f.y_dep) + tau));
                } else {
                    obs.arrival(f, exit);
                    if let Some(ta) = params.turnaround {
                        let mean = ta[a];
                        let eps = noise.normal(f.row, Site::Turnaround);
                        let time = mean * R::cst(1.0 + TIME_VARIATION * eps);
                        if !time.is_finite() {
                            return Err(SimFailure::NonFinite);
                        }
                        obs.turnaround(mean, time, eps);
                        ap.turnarounds.push(R::cst(f.y_arr) + time);
                    }
                }
            }
        }
        // 5. Landings join the destination's queue.
        if !in_transit.is_empty() {
            let mut i = 0;
            while i < in_transit.len() {
                let (fi, land) = in_transit[i];
                if land.value() <= t_h {
                    in_transit.remove(i);
                    let d = flights[fi as usize].dest as usize;
                    airports[d].queue.push_back(Entry {
                        flight: fi,
                        arriving: true,
                        start: land,
                        wait: R::zero(),
                        exit: None,
                    });
                } else {
                    i += 1;
                }
            }
        }
    }
}
