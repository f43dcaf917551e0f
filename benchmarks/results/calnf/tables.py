"""Collects the summaries of run.sh's folders into results.md (mean ± sd of
E* over the finished seeds, per-dimension value, E_{S-1}, AUROC, time)."""
import json, math, os, sys

out = sys.argv[1] if len(sys.argv) > 1 else "runs/calnf"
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

rows = []
for name in sorted(os.listdir(out)):
    d = os.path.join(out, name)
    seeds = []
    for s in range(4):
        p = os.path.join(d, f"seed-{s}", "manifest.json")
        if os.path.isfile(p):
            seeds.append(json.load(open(p))["results"])
    if not seeds:
        continue
    e = ms([r["held_out"] for r in seeds])
    last = ms([r["held_out_last_step"] for r in seeds])
    au = ms([r["auroc"] for r in seeds if r.get("auroc") is not None])
    t = ms([r["seconds"] for r in seeds])
    step = ms([r["ms_per_step"] for r in seeds])
    rows.append((name, len(seeds), e, last, au, t, step))

print("| run | seeds | E* (nats/sample) | E*/2 (nats/dim) | E_{S-1} | AUROC | s per run | ms per step | thesis (nats/sample) |")
print("|---|---|---|---|---|---|---|---|---|")
for name, n, e, last, au, t, step in rows:
    f = lambda p: f"{p[0]:.3f} ± {p[1]:.3f}"
    part = "" if n == 4 else f" (partial: {n} of 4)"
    print(f"| {name}{part} | {n} | {f(e)} | {e[0]/2:.3f} | {f(last)} | {f(au)} | {t[0]:.1f} ± {t[1]:.1f} | {step[0]:.0f} | {thesis.get(name, '—')} |")
