#!/usr/bin/env python3
"""Random STL formulas on random signals, monitored by RTAMT (discrete-time,
offline), written as fixtures for tests/stl_rtamt.rs.

Each formula is printed twice, in failmode's syntax and in RTAMT's, from one
random tree of operator depth >= 3 over every operator: not, and, or,
implies, eventually / always (unbounded and bounded), until (unbounded and
bounded), with arithmetic predicates (+, -, *, abs) over columns x, y, z.
Signals are sampled at t = 0, 1, 2, ... (RTAMT's default 1 s period), of
length 2 to 40, so windows run off the end of the signal and some are empty.

Usage: $(benches/peers/rtamt/setup.sh) benches/peers/rtamt/crosscheck.py [--cases N] [--seed S]
Writes tests/fixtures/rtamt/cases.json.
"""
import argparse
import json
import math
import os
import random
import sys

import rtamt

COLS = ["x", "y", "z"]


def interval(rng, unbounded_ok=True):
    if unbounded_ok and rng.random() < 0.25:
        return None
    lo = rng.randint(0, 4)
    hi = lo + rng.randint(0, 6)
    return (lo, hi)


def expr(rng):
    k = rng.random()
    c = rng.choice(COLS)
    if k < 0.55:
        return (c, c)
    if k < 0.7:
        d = rng.choice(COLS)
        return (f"({c} + {d})", f"({c} + {d})")
    if k < 0.8:
        d = rng.choice(COLS)
        return (f"({c} - 0.5 * {d})", f"({c} - 0.5 * {d})")
    if k < 0.9:
        return (f"abs({c})", f"abs({c})")
    d = rng.choice(COLS)
    return (f"({c} * {d})", f"({c} * {d})")


def predicate(rng):
    ours, theirs = expr(rng)
    c = round(rng.uniform(-1.0, 1.0), 3)
    op = rng.choice([">=", "<="])
    return (f"({ours} {op} {c})", f"({theirs} {op} {c})")


OPS = ["not", "and", "or", "implies", "eventually", "always", "until"]


def formula(rng, depth, must):
    """A random formula; `must` forces an operator at every level down to
    depth 0 on the first branch, so the operator depth is at least the start."""
    if depth == 0 or (not must and rng.random() < 0.3):
        return predicate(rng)
    op = rng.choice(OPS)
    if op == "not":
        a, b = formula(rng, depth - 1, must)
        return (f"(not {a})", f"(not {b})")
    if op in ("and", "or", "implies"):
        a1, b1 = formula(rng, depth - 1, must)
        a2, b2 = formula(rng, depth - 1, False)
        return (f"({a1} {op} {a2})", f"({b1} {op} {b2})")
    if op in ("eventually", "always"):
        iv = interval(rng)
        a, b = formula(rng, depth - 1, must)
        if iv is None:
            return (f"({op} {a})", f"({op} {b})")
        return (f"({op}[{iv[0]}, {iv[1]}] {a})", f"({op}[{iv[0]}:{iv[1]}] {b})")
    iv = interval(rng)
    a1, b1 = formula(rng, depth - 1, must)
    a2, b2 = formula(rng, depth - 1, False)
    if iv is None:
        return (f"({a1} until {a2})", f"({b1} until {b2})")
    return (
        f"({a1} until[{iv[0]}, {iv[1]}] {a2})",
        f"({b1} until[{iv[0]}:{iv[1]}] {b2})",
    )


def signal(rng):
    # RTAMT 0.4.10 cannot evaluate a one-sample signal (UnboundLocalError in
    # its sampling-period check), so signals have at least two samples.
    n = rng.choice([2, 3, 5, 8, 13, 20, 30, 40])
    sig = {"t": list(range(n))}
    for c in COLS:
        v, xs = rng.uniform(-1, 1), []
        for _ in range(n):
            v += rng.gauss(0.0, 0.4)
            xs.append(round(v, 6))
        sig[c] = xs
    return sig


def enc(x):
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


def monitor(text, sig):
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for c in COLS:
        spec.declare_var(c, "float")
    spec.spec = text
    spec.parse()
    data = {"time": list(sig["t"])}
    for c in COLS:
        data[c] = list(sig[c])
    out = spec.evaluate(data)
    return [float(v) for _, v in out]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=1200)
    ap.add_argument("--signals", type=int, default=60)
    ap.add_argument("--seed", type=int, default=20221)
    ap.add_argument(
        "--out",
        default=os.path.join(
            os.path.dirname(__file__), "..", "..", "..", "tests", "fixtures", "rtamt", "cases.json"
        ),
    )
    a = ap.parse_args()
    rng = random.Random(a.seed)
    signals = [signal(rng) for _ in range(a.signals)]
    cases, used = [], set()
    while len(cases) < a.cases:
        depth = rng.randint(3, 5)
        ours, theirs = formula(rng, depth, True)
        for op in OPS:
            if f"{op}" in ours:
                used.add(op)
        if "until[" in ours:
            used.add("bounded until")
        k = rng.randrange(len(signals))
        rho = monitor(theirs, signals[k])
        cases.append({"signal": k, "spec": ours, "rtamt": theirs, "depth": depth, "robustness": [enc(x) for x in rho]})
    doc = {
        "generator": "benches/peers/rtamt/crosscheck.py",
        "rtamt": "0.4.10",
        "seed": a.seed,
        "semantics": "discrete time, offline, sampling period 1 s, until over [t, t') (failmode --strict-until)",
        "signals": signals,
        "cases": cases,
    }
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(doc, f, separators=(",", ":"))
        f.write("\n")
    print(f"wrote {len(cases)} cases over {len(signals)} signals to {os.path.abspath(a.out)}; operators: {sorted(used)}", file=sys.stderr)


if __name__ == "__main__":
    main()
