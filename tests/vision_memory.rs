//! The memory of one closed-loop rollout with gradients, measured: a
//! counting allocator records the peak of live heap bytes while one
//! backpropagation-through-time gradient runs on one thread, and the peak
//! must stay within the bytes the system states
//! ([`failmode::scenario::vision::rollout::footprint`]), which grow with the
//! horizon only through the kept record (states and per-pixel hit
//! distances), never through the policy's activations.
//!
//! One test in its own binary, so no other test allocates meanwhile.

use failmode::scenario::Scenario;
use failmode::scenario::vision::drone::{self, Drone};
use failmode::scenario::vision::highway::{self, Highway};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call forwards to the system allocator with the same layout;
// the counters only observe sizes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            let now = LIVE.fetch_add(l.size(), Relaxed) + l.size();
            PEAK.fetch_max(now, Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) };
        LIVE.fetch_sub(l.size(), Relaxed);
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Peak heap bytes above the live bytes at the start of `f`.
fn peak_of(f: impl FnOnce()) -> usize {
    let base = LIVE.load(Relaxed);
    PEAK.store(base, Relaxed);
    f();
    PEAK.load(Relaxed) - base
}

fn measure<S: Scenario>(name: &str, sc: &S, theta: &[f64], phi: &[f64], stated: usize) -> usize {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut g = vec![0.0; theta.len()];
    pool.install(|| {
        // Warm-up: anything allocated once per process (pools, caches).
        sc.cost_grad(theta, phi, failmode::scenario::Wrt::Design, &mut g);
        let peak = peak_of(|| {
            let j = sc.cost_grad(theta, phi, failmode::scenario::Wrt::Design, &mut g);
            assert!(j.is_finite(), "{name}: {j}");
        });
        eprintln!("{name}: peak {peak} bytes, {stated} stated");
        assert!(
            peak <= stated,
            "{name}: peak {peak} bytes above the stated {stated}"
        );
        peak
    })
}

#[test]
fn one_rollout_with_gradients_stays_within_its_stated_bytes() {
    let p = &highway::PRESETS[1];
    let hw = Highway::scenario(p, Highway::constants(p)).unwrap();
    let phi = failmode::render::SceneKind::Highway.nominal_exogenous();
    let fp = hw.footprint();
    assert_eq!(hw.rollout_bytes(), Some(fp.total() as u64));
    let peak = measure("highway-quick", &hw, hw.theta0(), &phi, fp.total());
    // The bound is not vacuous: the rollout holds at least its record.
    assert!(peak >= fp.record, "peak {peak}, record {}", fp.record);

    // A horizon twice as long adds only record bytes: the working set of a
    // step does not grow with T.
    let mut c = Highway::constants(p);
    c.set("horizon", 40.0).unwrap();
    let long = Highway::scenario(p, c).unwrap();
    let fl = long.footprint();
    assert_eq!(fl.step, fp.step);
    assert!(fl.record > fp.record);

    let p = &drone::PRESETS[1];
    let dr = Drone::scenario(p, Drone::constants(p)).unwrap();
    let phi = failmode::render::scenes::drone::NOMINAL.to_vec();
    let fd = dr.footprint();
    measure("drone-quick", &dr, dr.theta0(), &phi, fd.total());
}
