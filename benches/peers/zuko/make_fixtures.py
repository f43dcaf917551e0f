"""Fixtures of zuko 1.0.1's conditional neural spline flow for the Rust flow.

For each case this builds `zuko.flows.NSF(D, K, hidden_features=(64, 64))`
in float64 (3 transforms, 8 bins, bound 5: zuko's defaults), takes torch's
own seeded initialisation, optionally scales the last layer of every
conditioner (so the splines bend far from the identity and some points land
in the tails), and writes

* `tests/fixtures/zuko/CASE.flow.json`: the weights, mask * weight, in
  failmode's weights-file format (every value as its 64-bit pattern);
* `tests/fixtures/zuko/CASE.cases.json`: zuko's masks (to compare with the
  Rust construction), evaluation points with their `log_prob` under several
  contexts, and base noise with zuko's inverse (`transform.inv`) and the
  log-density `rsample_and_log_prob` would return for it.

Run:  PY=$(bash benches/peers/zuko/setup.sh); $PY benches/peers/zuko/make_fixtures.py
"""

import json
import math
import pathlib
import struct

import numpy as np
import torch
import zuko

torch.set_default_dtype(torch.float64)

ROOT = pathlib.Path(__file__).resolve().parents[3]
OUT = ROOT / "tests" / "fixtures" / "zuko"

# (name, features, context, torch seed, last-layer scale, points, samples)
CASES = [
    ("nsf_d2_k5", 2, 5, 0, 1.0, 64, 32),
    ("nsf_d2_k5_bent", 2, 5, 1, 6.0, 64, 32),
    ("nsf_d19_k5", 19, 5, 2, 3.0, 24, 12),
    ("nsf_d1_k3", 1, 3, 3, 4.0, 32, 16),
]


def bits(values):
    return "".join(f"{struct.unpack('<Q', struct.pack('<d', float(v)))[0]:016x}" for v in values)


def hyper_layers(transform):
    return [m for m in transform.hyper if isinstance(m, zuko.nn.MaskedLinear)]


def export(name, d, k, seed, scale, n_points, n_samples):
    torch.manual_seed(seed)
    flow = zuko.flows.NSF(d, k, hidden_features=(64, 64))
    blocks, masks = [], []
    with torch.no_grad():
        for t, tr in enumerate(flow.transform.transforms):
            layers = hyper_layers(tr)
            tmasks = []
            for l, lin in enumerate(layers):
                w = lin.weight * lin.mask
                b = lin.bias.clone()
                if l == len(layers) - 1:
                    w, b = w * scale, b * scale
                lin.weight.copy_(w)
                lin.bias.copy_(b)
                blocks.append({"name": f"t{t}.l{l}.weight", "shape": list(w.shape), "bits": bits(w.flatten().tolist())})
                blocks.append({"name": f"t{t}.l{l}.bias", "shape": list(b.shape), "bits": bits(b.tolist())})
                tmasks.append("".join("1" if v else "0" for v in lin.mask.flatten().tolist()))
            masks.append({"order": tr.order.tolist(), "layers": tmasks})
    weights = {
        "format": "failmode-nsf",
        "version": 1,
        "features": d,
        "context": k,
        "hidden": [64, 64],
        "transforms": len(flow.transform.transforms),
        "bins": 8,
        "bound": 5.0,
        "slope": 1e-4,
        "blocks": blocks,
    }
    rng = np.random.default_rng(1000 + seed)
    contexts = [np.zeros(k), np.ones(k), rng.normal(size=k), np.eye(k)[0]]
    x = rng.normal(scale=2.5, size=(n_points, d))
    x[0, :] = -5.0
    x[1, :] = 5.0
    x[2, :] = 7.0
    x[3, :] = -1e3
    z = rng.normal(size=(n_samples, d))
    z[0, :] = 0.0
    z[1, :] = 6.0
    z[2, :] = -5.0
    evals = []
    with torch.no_grad():
        for c in contexts:
            dist = flow(torch.tensor(c))
            xt = torch.tensor(x)
            lp = dist.log_prob(xt)
            zt = torch.tensor(z)
            u = dist.transform.inv(zt)
            u2, ladj = dist.transform.inv.call_and_ladj(zt)
            lq = dist.base.log_prob(zt) - ladj
            assert torch.equal(u, u2)
            lpu = dist.log_prob(u)
            evals.append({
                "context": c.tolist(),
                "log_prob": lp.tolist(),
                "samples": u.flatten().tolist(),
                "sample_log_q": lq.tolist(),
                "log_prob_at_samples": lpu.tolist(),
            })
            assert all(math.isfinite(v) for v in lp.tolist() + lq.tolist())
    cases = {
        "source": f"zuko {zuko.__version__}, torch {torch.__version__}, float64",
        "features": d,
        "context": k,
        "masks": masks,
        "x": x.flatten().tolist(),
        "z": z.flatten().tolist(),
        "evaluations": evals,
    }
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / f"{name}.flow.json").write_text(json.dumps(weights, indent=1) + "\n")
    (OUT / f"{name}.cases.json").write_text(json.dumps(cases) + "\n")
    print(f"{name}: {sum(p.numel() for p in flow.parameters())} parameters, "
          f"{n_points} points, {n_samples} samples, {len(contexts)} contexts")


def main():
    assert zuko.__version__ == "1.0.1", zuko.__version__
    assert torch.__version__.startswith("2.1.2"), torch.__version__
    for case in CASES:
        export(*case)


if __name__ == "__main__":
    main()
