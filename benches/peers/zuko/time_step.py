"""The authors' CALNF training step on two-moons, with zuko 1.0.1 and torch,
timed on this CPU beside failmode's (`failmode diagnose two-moons`).

One step, as the authors' training loop takes it (thesis Algorithm 6.2.1 with
the reference's order): a label sub-step (the anomaly term at the label c,
backward, clip, Adam on c), then the flow loss (1/K) sum_i of the subset
terms at e_i (K = 5 bootstrap subsets of the 20 anomalies) + the nominal
term at 0_K (1,000 points) + the anomaly term at c + the balance term
KL(q(.|e_a) || q(.|e_b)) from 100 pathwise samples, backward, clip to norm
100, Adam; then the held-out value on 1,000 anomalies without gradient.
The flow is zuko's NSF(2, 5, hidden_features=(64, 64)) (3 transforms, 8
bins). Timed in float64 (failmode's precision) and float32 (the authors'),
median over the steps after a warm-up.

Then failmode trains the same problem (200 steps, seed 0) and its
`ms_per_step` is read from the manifest; the ratio is printed. Both sides
run with 1 thread and with --threads N (default 2): torch's OpenMP pool
collapses when the cores are busy (30x slower at 2 threads under load), so
only a quiet machine's figures mean anything.

Run:  PY=$(bash benches/peers/zuko/setup.sh)
      $PY benches/peers/zuko/time_step.py [FAILMODE] [--threads N] [--steps N]
"""

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

import torch
import zuko

args = sys.argv[1:]
binary = "target/debug/failmode"
threads = 2
steps = 60
i = 0
while i < len(args):
    if args[i] == "--threads":
        threads = int(args[i + 1]); i += 2
    elif args[i] == "--steps":
        steps = int(args[i + 1]); i += 2
    else:
        binary = args[i]; i += 1


def moons(g, n, anomaly):
    u = torch.rand(n, generator=g)
    e = torch.randn(n, 2, generator=g)
    th = math.pi * u + (math.pi if anomaly else 0.0)
    shift = (0.5, 0.25) if anomaly else (-0.5, -0.25)
    return torch.stack([th.cos() + shift[0], th.sin() + shift[1]], 1) + 0.1 * e


def time_torch(dtype, n_threads):
    torch.set_num_threads(n_threads)
    torch.set_default_dtype(dtype)
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    nominal, anomaly, anomaly_eval = moons(g, 1000, False), moons(g, 20, True), moons(g, 1000, True)
    k = 5
    subsets = [torch.randint(0, 20, (20,), generator=g) for _ in range(k)]
    flow = zuko.flows.NSF(2, k, hidden_features=(64, 64))
    opt = torch.optim.Adam(flow.parameters(), lr=1e-3)
    label = torch.full((k,), 1.0 / k, requires_grad=True)
    label_opt = torch.optim.Adam([label], lr=1e-3)
    eye, zeros = torch.eye(k), torch.zeros(k)

    def step(i):
        label_opt.zero_grad()
        (-flow(label).log_prob(anomaly).mean()).backward()
        torch.nn.utils.clip_grad_norm_([label], 100.0)
        label_opt.step()
        opt.zero_grad()
        c = label.detach()
        loss = sum(-flow(eye[j]).log_prob(anomaly[subsets[j]]).mean() for j in range(k)) / k
        loss = loss - flow(zeros).log_prob(nominal).mean() - flow(c).log_prob(anomaly).mean()
        a, b = [(p, q) for p in range(k) for q in range(p + 1, k)][i % 10]
        s, lq_a = flow(eye[a]).rsample_and_log_prob((100,))
        loss = loss + (lq_a - flow(eye[b]).log_prob(s)).mean()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(flow.parameters(), 100.0)
        opt.step()
        with torch.no_grad():
            flow(c).log_prob(anomaly_eval).mean()

    times = []
    for i in range(steps + 5):
        t = time.perf_counter()
        step(i)
        if i >= 5:
            times.append(time.perf_counter() - t)
    return statistics.median(times) * 1e3


def time_failmode(n_threads):
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "run")
        subprocess.run(
            [binary, "diagnose", "two-moons", "--seeds", "1", "--threads", str(n_threads), "--out", out],
            check=True, stdout=subprocess.DEVNULL,
        )
        m = json.load(open(os.path.join(out, "seed-0", "manifest.json")))
        return m["results"]["ms_per_step"]


print(f"torch {torch.__version__}, zuko {zuko.__version__}, {steps} steps")
for n in sorted({1, threads}):
    t64 = time_torch(torch.float64, n)
    t32 = time_torch(torch.float32, n)
    ours = time_failmode(n)
    print(f"{n} thread(s): zuko/torch float64 {t64:.1f} ms per step (median), float32 {t32:.1f} ms; "
          f"failmode f64 {ours:.1f} ms per step (mean over 200 steps); "
          f"ratio zuko f64 / failmode {t64 / ours:.2f}, zuko f32 / failmode {t32 / ours:.2f}")
