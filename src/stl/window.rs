//! Sliding windows in linear time (thesis section 4.3.1).
//!
//! Every temporal operator evaluates, at each time tᵢ, an aggregate over the
//! samples whose times fall in tᵢ + I. Because both ends of that window move
//! forwards with i, each sample enters and leaves it once:
//!
//! - [`window_bounds`]: the first and last index of every window, by two
//!   pointers;
//! - [`sliding_extreme`]: max or min over every window by a monotone deque
//!   (Lemire's algorithm), exact robustness of eventually/always;
//! - [`sliding_fold`]: any associative operator over every window by a
//!   two-stack queue (amortised one combination per push and per pop), used
//!   for the smooth (log-sum-exp) windows and for until, whose operator is
//!   associative but not invertible.

use super::ast::Interval;

/// Relative slack when comparing times, so that 0.1 + 0.2 lies in [0, 0.3].
const TIME_EPS: f64 = 1e-9;

/// For each i, the index range `[lo, hi)` of samples j with tⱼ − tᵢ ∈ I
/// (times nondecreasing). An empty window has `lo >= hi`.
pub fn window_bounds(times: &[f64], iv: Interval) -> Vec<(usize, usize)> {
    let n = times.len();
    let mut out = Vec::with_capacity(n);
    let (mut lo, mut hi) = (0usize, 0usize);
    for i in 0..n {
        let t = times[i];
        let eps = TIME_EPS * (1.0 + t.abs());
        let (a, b) = (t + iv.lo - eps, t + iv.hi + eps);
        lo = lo.max(i);
        while lo < n && times[lo] < a {
            lo += 1;
        }
        hi = hi.max(lo);
        while hi < n && times[hi] <= b {
            hi += 1;
        }
        out.push((lo, hi));
    }
    out
}

/// max (`want_max`) or min of `xs` over every window, `empty` where a window
/// is empty. Windows must have nondecreasing ends, as [`window_bounds`] gives.
pub fn sliding_extreme<T: Copy + PartialOrd>(
    xs: &[T],
    windows: &[(usize, usize)],
    want_max: bool,
    empty: T,
) -> Vec<T> {
    if want_max {
        extreme::<T, true>(xs, windows, empty)
    } else {
        extreme::<T, false>(xs, windows, empty)
    }
}

/// The monotone deque, stored as a vector of (index, value) with a moving
/// head: each sample is pushed once, so the vector never exceeds n entries.
fn extreme<T: Copy + PartialOrd, const MAX: bool>(
    xs: &[T],
    windows: &[(usize, usize)],
    empty: T,
) -> Vec<T> {
    let mut dq: Vec<(usize, T)> = Vec::with_capacity(64);
    let mut head = 0usize;
    let mut next = 0usize;
    let mut out = Vec::with_capacity(windows.len());
    for &(lo, hi) in windows {
        while next < hi {
            let x = xs[next];
            while dq.len() > head {
                let back = dq[dq.len() - 1].1;
                let dominated = if MAX { x >= back } else { x <= back };
                if dominated {
                    dq.pop();
                } else {
                    break;
                }
            }
            if head == dq.len() && head > 0 {
                // The deque is empty: restart at the front of the vector.
                dq.clear();
                head = 0;
            }
            dq.push((next, x));
            next += 1;
        }
        while head < dq.len() && dq[head].0 < lo {
            head += 1;
        }
        out.push(if lo >= hi { empty } else { dq[head].1 });
    }
    out
}

/// A FIFO queue that folds its contents with an associative operator in
/// amortised O(1) per operation (two stacks; the front stack keeps suffix folds).
struct TwoStacks<T, F> {
    front: Vec<(T, T)>,
    back: Vec<T>,
    back_fold: Option<T>,
    op: F,
}

impl<T: Copy, F: Fn(T, T) -> T> TwoStacks<T, F> {
    fn new(op: F) -> Self {
        TwoStacks {
            front: Vec::new(),
            back: Vec::new(),
            back_fold: None,
            op,
        }
    }
    fn push(&mut self, x: T) {
        self.back_fold = Some(match self.back_fold {
            None => x,
            Some(f) => (self.op)(f, x),
        });
        self.back.push(x);
    }
    fn pop(&mut self) {
        if self.front.is_empty() {
            let mut acc: Option<T> = None;
            while let Some(x) = self.back.pop() {
                let f = match acc {
                    None => x,
                    Some(a) => (self.op)(x, a),
                };
                acc = Some(f);
                self.front.push((x, f));
            }
            self.back_fold = None;
        }
        self.front.pop();
    }
    fn fold(&self) -> Option<T> {
        match (self.front.last(), self.back_fold) {
            (Some(&(_, f)), Some(b)) => Some((self.op)(f, b)),
            (Some(&(_, f)), None) => Some(f),
            (None, b) => b,
        }
    }
}

/// The fold, in index order, of `items` over every window; `None` where a
/// window is empty. `op` must be associative; windows nondecreasing.
pub fn sliding_fold<T: Copy>(
    items: &[T],
    windows: &[(usize, usize)],
    op: impl Fn(T, T) -> T,
) -> Vec<Option<T>> {
    let mut q = TwoStacks::new(op);
    let (mut head, mut tail) = (0usize, 0usize);
    windows
        .iter()
        .map(|&(lo, hi)| {
            // The queue holds items[head..tail]; both ends only move forwards.
            while tail < hi.max(lo) {
                q.push(items[tail]);
                tail += 1;
            }
            while head < lo {
                q.pop();
                head += 1;
            }
            if lo >= hi { None } else { q.fold() }
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops compare several arrays at once
mod tests {
    use super::*;

    fn brute_bounds(times: &[f64], iv: Interval) -> Vec<(usize, usize)> {
        (0..times.len())
            .map(|i| {
                let js: Vec<usize> = (0..times.len())
                    .filter(|&j| {
                        let d = times[j] - times[i];
                        d >= iv.lo - 1e-9 && d <= iv.hi + 1e-9
                    })
                    .collect();
                match (js.first(), js.last()) {
                    (Some(&a), Some(&b)) => (a, b + 1),
                    _ => (usize::MAX, 0),
                }
            })
            .collect()
    }

    fn u(case: u64, k: usize, stream: u32) -> f64 {
        crate::rng::Philox::new(7, case as u32, k as u32, stream).uniform()
    }

    #[test]
    fn windows_extremes_and_folds_match_brute_force() {
        for case in 0..200u64 {
            let n = 1 + (u(case, 0, 0) * 30.0) as usize;
            let mut times = vec![0.0];
            for k in 1..n {
                times.push(times[k - 1] + if u(case, k, 1) < 0.2 { 0.5 } else { 1.0 });
            }
            let lo = (u(case, 0, 2) * 4.0).floor();
            let hi = if case % 5 == 0 {
                f64::INFINITY
            } else {
                lo + (u(case, 0, 3) * 5.0).floor()
            };
            let iv = Interval { lo, hi };
            let xs: Vec<f64> = (0..n).map(|k| u(case, k, 4)).collect();
            let w = window_bounds(&times, iv);
            let bw = brute_bounds(&times, iv);
            let mx = sliding_extreme(&xs, &w, true, f64::NEG_INFINITY);
            let mn = sliding_extreme(&xs, &w, false, f64::INFINITY);
            // Polynomial hash of the index sequence: associative, not commutative.
            const C: u64 = 1_000_003;
            let idx: Vec<(u64, u64)> = (0..n as u64).map(|k| (k, C)).collect();
            let cat = sliding_fold(&idx, &w, |(h1, p1), (h2, p2)| {
                (h1.wrapping_mul(p2).wrapping_add(h2), p1.wrapping_mul(p2))
            })
            .into_iter()
            .map(|o| o.map(|(h, _)| h))
            .collect::<Vec<_>>();
            for i in 0..n {
                let (a, b) = bw[i];
                if a == usize::MAX {
                    assert!(w[i].0 >= w[i].1);
                    assert_eq!(mx[i], f64::NEG_INFINITY);
                    assert_eq!(mn[i], f64::INFINITY);
                    assert!(cat[i].is_none());
                    continue;
                }
                assert_eq!(w[i], (a, b));
                let seg = &xs[a..b];
                assert_eq!(mx[i], seg.iter().cloned().fold(f64::MIN, f64::max));
                assert_eq!(mn[i], seg.iter().cloned().fold(f64::MAX, f64::min));
                let want = (a as u64 + 1..b as u64)
                    .fold(a as u64, |acc, k| acc.wrapping_mul(C).wrapping_add(k));
                assert_eq!(cat[i], Some(want), "case {case} i {i}");
            }
        }
    }
}
