"""Collects the summaries of run.sh's folders into results.md (mean ± sd of
E* over the finished seeds, per-dimension value, E_{S-1}, AUROC, time).
   python3 tables.py RUNS_DIR [two-moons|atc-nyc]
The second argument picks the thesis's column set beside the rows (atc-nyc:
Table 6.1's ATC column, x 1e-3 nats/dim on Southwest data, not comparable)."""
import json, math, os, sys

out = sys.argv[1] if len(sys.argv) > 1 else "runs/calnf"
problem = sys.argv[2] if len(sys.argv) > 2 else "two-moons"
thesis_atc = {
    "calnf": "-2.01 ± 0.10 (x1e-3/dim)", "beta-nsf-0.01": "-2.33 ± 0.05 (x1e-3/dim)",
    "beta-nsf-0.1": "-2.30 ± 0.05 (x1e-3/dim)", "beta-nsf-1": "-2.12 ± 0.09 (x1e-3/dim)",
    "w2-0.01": "-4.36 ± 1.02 (x1e-3/dim)", "w2-0.1": "-4.39 ± 1.08 (x1e-3/dim)",
    "w2-1": "-4.35 ± 1.04 (x1e-3/dim)", "no-calibration": "-2.02 ± 0.1 (x1e-3/dim)",
    "no-nominal": "-2.03 ± 0.2 (x1e-3/dim)", "no-subsample": "-2.05 ± 0.1 (x1e-3/dim)",
}
thesis = {
    "calnf": "-0.90 ± 0.10", "beta-nsf-0.01": "-3.22 ± 0.13", "beta-nsf-0.1": "-2.03 ± 0.04",
    "beta-nsf-1": "-1.04 ± 0.06", "w2-0.01": "-4.58 ± 0.18", "w2-0.1": "-2.95 ± 0.14",
    "w2-1": "-1.67 ± 0.05", "no-calibration": "-0.96 ± 0.2", "no-nominal": "-1.12 ± 0.2",
    "no-subsample": "-1.03 ± 0.2",
}

def ms(v):
    v = [x for x in v if isinstance(x, (int, float)) and math.isfinite(x)]
    if not v:
        return float("nan"), float("nan")
    m = sum(v) / len(v)
    sd = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else float("nan")
    return m, sd

if problem == "atc-nyc":
    thesis = thesis_atc
rows = []
for name in sorted(os.listdir(out)):
    d = os.path.join(out, name)
    seeds = []
    dim = 2
    for s in range(4):
        p = os.path.join(d, f"seed-{s}", "manifest.json")
        if os.path.isfile(p):
            m = json.load(open(p))
            seeds.append(m["results"])
            dim = len(m.get("names", [])) or dim
    if not seeds:
        continue
    e = ms([r["held_out"] for r in seeds])
    last = ms([r["held_out_last_step"] for r in seeds])
    au = ms([r["auroc"] for r in seeds if r.get("auroc") is not None])
    t = ms([r["seconds"] for r in seeds])
    step = ms([r["ms_per_step"] for r in seeds])
    rows.append((name, len(seeds), e, last, au, t, step, dim))

unit = "nats/flight" if problem == "atc-nyc" else "nats/sample"
print(f"| run | seeds | E* ({unit}) | E*/D (nats/dim) | E_{{S-1}} | AUROC | s per run | ms per step | thesis |")
print("|---|---|---|---|---|---|---|---|---|")
def tf(p):
    return f"{p[0]:.1f} ± {p[1]:.1f}" if math.isfinite(p[1]) else f"{p[0]:.1f}"
for name, n, e, last, au, t, step, dim in rows:
    # A missing value (no AUROC on atc-nyc: it has no labelled test points) and
    # the sd of a single seed print as a dash, not as nan.
    def f(p):
        if not math.isfinite(p[0]):
            return "—"
        return f"{p[0]:.3f} ± {p[1]:.3f}" if math.isfinite(p[1]) else f"{p[0]:.3f}"
    part = "" if n == 4 else f" (partial: {n} of 4)"
    print(f"| {name}{part} | {n} | {f(e)} | {e[0]/dim:.3f} | {f(last)} | {f(au)} | {tf(t)} | {step[0]:.0f} | {thesis.get(name, '—')} |")
