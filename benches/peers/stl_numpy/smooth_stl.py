"""Smooth STL robustness written from the thesis's definitions (section 4.1
and eqs. 4.4-4.5), in NumPy, as a peer for failmode's monitor.

Definitions used (discrete time, signal samples t_0 < ... < t_{n-1}):

* predicate  f(x) >= c  has robustness f(x(t)) - c;  f(x) <= c  has c - f(x(t));
* not: -rho;  and: smooth min;  or: smooth max;  a implies b: smooth max(-a, b);
* eventually_I psi at t_i: smooth max of psi over the samples t_j in t_i + I
  (the window is cut at the end of the signal; an empty window gives -inf),
  always_I: smooth min (+inf when empty);
* psi1 until_I psi2 at t_i (psi1 held on [t_i, t_j], the thesis's
  inclusive convention): smooth max over the t_j in t_i + I of the smooth min
  of psi2(t_j) and psi1 on every sample from t_i to t_j.

The smooth max of a set is the log-sum-exp (1/g) log sum exp(g x), the smooth
min its mirror; +inf dominates a max, -inf drops out of it (and mirrored for
the min), so that the empty and infinite cases match the exact semantics.

An until whose interval is [a, inf) is evaluated by the classical backward
identity of the unbounded until instead of the literal double extreme:
rho_k = max(min(psi1_k, psi2_k), min(psi1_k, rho_{k+1})), rho_n = -inf, and
at t_i: min(min of psi1 on [t_i, t_i + a), rho at the first sample at or
after t_i + a). With exact min/max both forms are equal; with smooth ones they
differ, and this identity is what a linear-time monitor evaluates, so for
these cases the peer's value is expected to the last digits. For a bounded
until the linear-time monitor folds the window in an order of its own, so
the fixture states a tolerance for those cases: per bounded until over
windows of at most k samples, (2 k ln 2 + 2 ln(k + 1)) / g, the sum of the
distances of both smoothings from the exact value (every operator is
1-Lipschitz, so the error carries through the outer operators unchanged).

Writes a JSON fixture of random signals and formulas with their smooth
robustness at every sample, for several sharpness values g.
"""

import argparse
import json
import math

import numpy as np

LN2 = math.log(2.0)


def smax(values, g):
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return -math.inf
    if np.any(v == math.inf):
        return math.inf
    v = v[v != -math.inf]
    if v.size == 0:
        return -math.inf
    m = v.max()
    return float(m + np.log(np.exp(g * (v - m)).sum()) / g)


def smin(values, g):
    return -smax(-np.asarray(values, dtype=float), g)


def window(times, i, lo, hi):
    """Indices j with t_j in t_i + [lo, hi]."""
    t = times[i]
    return [j for j in range(len(times)) if t + lo <= times[j] <= t + hi]


class Node:
    """A formula: its spec text, its evaluation and its tolerance."""

    def __init__(self, text, evaluate, tolerance):
        self.text = text
        self.evaluate = evaluate  # (times, cols, g) -> np.array
        self.tolerance = tolerance  # (times, g) -> float


def pred(rng):
    c = round(float(rng.uniform(-0.8, 0.8)), 3)
    kind = rng.integers(0, 5)
    a, b = rng.choice(["x", "y", "z"], size=2, replace=False)
    if kind == 0:
        text, f = f"{a}", lambda s: s[a]
    elif kind == 1:
        text, f = f"({a} + {b})", lambda s: s[a] + s[b]
    elif kind == 2:
        text, f = f"({a} * {b})", lambda s: s[a] * s[b]
    elif kind == 3:
        text, f = f"abs({a})", lambda s: np.abs(s[a])
    else:
        text, f = f"({a} - 0.5 * {b})", lambda s: s[a] - 0.5 * s[b]
    if rng.integers(0, 2) == 0:
        return Node(f"({text} >= {c})", lambda t, s, g: f(s) - c, lambda t, g: 0.0)
    return Node(f"({text} <= {c})", lambda t, s, g: c - f(s), lambda t, g: 0.0)


def interval(rng):
    kind = rng.integers(0, 4)
    if kind == 0:
        return None  # unbounded, written without an interval
    lo = int(rng.integers(0, 4))
    if kind == 1:
        return (lo, math.inf)
    return (lo, lo + int(rng.integers(0, 6)))


def itext(iv):
    if iv is None:
        return ""
    lo, hi = iv
    return f"[{lo}, {'inf' if math.isinf(hi) else hi}]"


def bounds(iv):
    return (0.0, math.inf) if iv is None else iv


def temporal(op, iv, a):
    lo, hi = bounds(iv)
    ext = smax if op == "eventually" else smin

    def ev(t, s, g):
        x = a.evaluate(t, s, g)
        return np.array([ext(x[window(t, i, lo, hi)], g) for i in range(len(t))])

    return Node(f"({op}{itext(iv)} {a.text})", ev, a.tolerance)


def until(iv, a, b):
    lo, hi = bounds(iv)

    def literal(t, s, g):
        x, y = a.evaluate(t, s, g), b.evaluate(t, s, g)
        out = []
        for i in range(len(t)):
            terms = [smin([y[j]] + list(x[i : j + 1]), g) for j in window(t, i, lo, hi)]
            out.append(smax(terms, g))
        return np.array(out)

    def recurrence(t, s, g):
        x, y = a.evaluate(t, s, g), b.evaluate(t, s, g)
        n = len(t)
        r = [-math.inf] * (n + 1)
        for k in range(n - 1, -1, -1):
            r[k] = smax([smin([x[k], y[k]], g), smin([x[k], r[k + 1]], g)], g)
        out = []
        for i in range(n):
            first = next((j for j in range(i, n) if t[j] >= t[i] + lo), n)
            if first >= n:
                out.append(-math.inf)
                continue
            prefix = smin(x[i:first], g)
            out.append(smin([prefix, r[first]], g))
        return np.array(out)

    unbounded_above = math.isinf(hi)

    def tol(t, g):
        own = 0.0
        if not unbounded_above:
            k = max(len(window(t, i, lo, hi)) for i in range(len(t)))
            own = (2 * k * LN2 + 2 * math.log(k + 1)) / g
        return own + a.tolerance(t, g) + b.tolerance(t, g)

    return Node(
        f"({a.text} until{itext(iv)} {b.text})",
        recurrence if unbounded_above else literal,
        tol,
    )


def formula(rng, depth):
    if depth == 0:
        return pred(rng)
    op = rng.choice(["not", "and", "or", "implies", "eventually", "always", "until"])
    if op == "not":
        a = formula(rng, depth - 1)
        return Node(f"(not {a.text})", lambda t, s, g: -a.evaluate(t, s, g), a.tolerance)
    if op in ("and", "or", "implies"):
        a, b = formula(rng, depth - 1), formula(rng, int(rng.integers(0, depth)))
        if rng.integers(0, 2) == 0:
            a, b = b, a

        def ev(t, s, g, op=op, a=a, b=b):
            x, y = a.evaluate(t, s, g), b.evaluate(t, s, g)
            if op == "and":
                return np.array([smin([p, q], g) for p, q in zip(x, y)])
            if op == "or":
                return np.array([smax([p, q], g) for p, q in zip(x, y)])
            return np.array([smax([-p, q], g) for p, q in zip(x, y)])

        return Node(
            f"({a.text} {op} {b.text})",
            ev,
            lambda t, g: a.tolerance(t, g) + b.tolerance(t, g),
        )
    if op in ("eventually", "always"):
        return temporal(op, interval(rng), formula(rng, depth - 1))
    a, b = formula(rng, depth - 1), formula(rng, int(rng.integers(0, depth)))
    return until(interval(rng), a, b)


def signal(rng):
    n = int(rng.integers(6, 16))
    dt = [1.0, 0.5][int(rng.integers(0, 2))]
    t = np.arange(n) * dt
    return {"t": t, **{c: rng.uniform(-1, 1, n).round(4) for c in "xyz"}}


def enc(x):
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return float(x)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--signals", type=int, default=30)
    ap.add_argument("--cases", type=int, default=600)
    ap.add_argument("--seed", type=int, default=20261217)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    sigs = [signal(rng) for _ in range(a.signals)]
    cases = []
    for _ in range(a.cases):
        k = int(rng.integers(0, len(sigs)))
        s = sigs[k]
        g = [2.0, 10.0, 50.0][int(rng.integers(0, 3))]
        f = formula(rng, int(rng.integers(1, 5)))
        rho = f.evaluate(s["t"], s, g)
        cases.append(
            {
                "spec": f.text,
                "signal": k,
                "gamma": g,
                "robustness": [enc(v) for v in rho],
                "tolerance": f.tolerance(s["t"], g),
            }
        )
    doc = {
        "generator": "benches/peers/stl_numpy/smooth_stl.py",
        "numpy": np.__version__,
        "seed": a.seed,
        "signals": [{c: [float(v) for v in s[c]] for c in "txyz"} for s in sigs],
        "cases": cases,
    }
    with open(a.out, "w") as fh:
        json.dump(doc, fh, indent=0)
        fh.write("\n")
    exact = sum(1 for c in cases if c["tolerance"] == 0.0)
    print(f"wrote {a.out}: {len(cases)} cases ({exact} to be matched to the last digits)")


if __name__ == "__main__":
    main()
