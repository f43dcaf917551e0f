#!/usr/bin/env python3
"""RTAMT's offline discrete-time monitor on the signals and formulas of
`cargo run --release --example stl_bench` (benchmarks/stl.md).

Usage: $(benches/peers/rtamt/setup.sh) benches/peers/rtamt/bench.py [MAX_LEN]
Prints CSV: formula,samples,seconds_wall,seconds_cpu,ns_per_sample,robustness_t0
(RTAMT's until is the strict one, which equals failmode's on these signals at t0;
the robustness column lets the two outputs be compared.)
"""
import math
import sys
import time

import rtamt

SPECS = [
    ("always", "always[0:10] (x <= 0.9)"),
    ("always-wide", "always[0:1000] (x <= 0.9)"),
    ("until", "(x <= 0.9) until[0:10] (y >= 0.5)"),
    ("until-unbounded", "(x <= 0.9) until (y >= 0.5)"),
]


def signal(n):
    t = [float(k) for k in range(n)]
    x = [math.sin(0.37 * k) + 0.5 * math.sin(0.0123 * k) for k in range(n)]
    y = [math.cos(0.21 * k) for k in range(n)]
    return {"time": t, "x": x, "y": y}


def main():
    max_len = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
    print("formula,samples,seconds_wall,seconds_cpu,ns_per_sample,robustness_t0")
    n = 1000
    while n <= max_len:
        data = signal(n)
        for label, text in SPECS:
            spec = rtamt.StlDiscreteTimeOfflineSpecification()
            spec.declare_var("x", "float")
            spec.declare_var("y", "float")
            spec.spec = text
            spec.parse()
            w0, c0 = time.perf_counter(), time.process_time()
            out = spec.evaluate(data)
            w, c = time.perf_counter() - w0, time.process_time() - c0
            print(f"{label},{n},{w:.6f},{c:.6f},{c * 1e9 / n:.1f},{out[0][1]}", flush=True)
        n *= 10


if __name__ == "__main__":
    main()
