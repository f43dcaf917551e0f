"""A rational-quadratic spline written from its definition, in NumPy, as an
independent reference for failmode's `flow::rqs` (no flow library involved).

The spline on [-B, B] has `bins` bins built from 3*bins - 1 unconstrained
numbers: widths w, heights v (bins each) and interior log-slopes d
(bins - 1). With lam = ln(s_min):
    w <- w / (1 + |2 w / lam|),  v <- v / (1 + |2 v / lam|),  d <- d / (1 + |d / lam|)
    W = softmax(w), H = softmax(v)
    x_k = B (2 sum_{j<k} W_j - 1),  y_k = B (2 sum_{j<k} H_j - 1),  k = 0..bins
    delta_0 = delta_bins = 1, delta_k = exp(d_k)
Bin k holds x_k < x <= x_{k+1}; outside (x <= x_0 or x > x_bins) y = x and
the log-derivative is 0. Inside, with s = dy/dx of the bin, xi its local
coordinate:
    y = y_k + dy (s xi^2 + delta_k xi (1 - xi)) / (s + (delta_k + delta_{k+1} - 2 s) xi (1 - xi))
    y' = s^2 (2 s xi (1 - xi) + delta_k (1 - xi)^2 + delta_{k+1} xi^2) / (same denominator)^2
The inverse solves the bin's quadratic for xi with the root
2 c / (-b - sqrt(b^2 - 4 a c)), the discriminant clamped at 0.

Writes tests/fixtures/spline/rqs.json.
Run:  PY=$(bash benches/peers/spline_numpy/setup.sh); $PY benches/peers/spline_numpy/spline.py
"""

import json
import pathlib

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[3]
OUT = ROOT / "tests" / "fixtures" / "spline" / "rqs.json"


class Spline:
    def __init__(self, raw, bins, bound, slope):
        raw = np.asarray(raw, dtype=np.float64)
        lam = np.log(slope)
        w, v, d = raw[:bins], raw[bins:2 * bins], raw[2 * bins:]
        w = w / (1 + np.abs(2 * w / lam))
        v = v / (1 + np.abs(2 * v / lam))
        d = d / (1 + np.abs(d / lam))
        W = np.exp(w - w.max()); W /= W.sum()
        H = np.exp(v - v.max()); H /= H.sum()
        self.xk = bound * (2 * np.concatenate([[0.0], np.cumsum(W)]) - 1)
        self.yk = bound * (2 * np.concatenate([[0.0], np.cumsum(H)]) - 1)
        self.xk[0] = self.yk[0] = -bound
        self.dk = np.concatenate([[1.0], np.exp(d), [1.0]])
        self.bins = bins

    def _bin(self, knots, t):
        k = int(np.sum(knots < t)) - 1
        return k if 0 <= k < self.bins else None

    def forward(self, x):
        k = self._bin(self.xk, x)
        if k is None:
            return x, 0.0
        x0, x1, y0, y1 = self.xk[k], self.xk[k + 1], self.yk[k], self.yk[k + 1]
        d0, d1 = self.dk[k], self.dk[k + 1]
        s = (y1 - y0) / (x1 - x0)
        xi = (x - x0) / (x1 - x0)
        den = s + (d0 + d1 - 2 * s) * xi * (1 - xi)
        y = y0 + (y1 - y0) * (s * xi ** 2 + d0 * xi * (1 - xi)) / den
        jac = s ** 2 * (2 * s * xi * (1 - xi) + d0 * (1 - xi) ** 2 + d1 * xi ** 2) / den ** 2
        return y, float(np.log(jac))

    def inverse(self, y):
        k = self._bin(self.yk, y)
        if k is None:
            return y
        x0, x1, y0, y1 = self.xk[k], self.xk[k + 1], self.yk[k], self.yk[k + 1]
        d0, d1 = self.dk[k], self.dk[k + 1]
        s = (y1 - y0) / (x1 - x0)
        e = y - y0
        g = d0 + d1 - 2 * s
        a = (y1 - y0) * (s - d0) + e * g
        b = (y1 - y0) * d0 - e * g
        c = -s * e
        disc = max(b * b - 4 * a * c, 0.0)
        xi = 2 * c / (-b - np.sqrt(disc))
        return x0 + xi * (x1 - x0)


def main():
    rng = np.random.default_rng(20130208)
    bins, bound, slope = 8, 5.0, 1e-4
    cases = []
    for scale in [0.0, 0.3, 1.0, 3.0, 10.0, 100.0]:
        for _ in range(3):
            raw = rng.normal(scale=scale, size=3 * bins - 1)
            sp = Spline(raw, bins, bound, slope)
            x = np.concatenate([rng.uniform(-6, 6, size=40), sp.xk, [-5.0, 5.0, 7.0, -1e3]])
            fwd = [sp.forward(float(t)) for t in x]
            inv_y = np.concatenate([rng.uniform(-6, 6, size=30), sp.yk[1:]])
            cases.append({
                "raw": raw.tolist(),
                "knots_x": sp.xk.tolist(),
                "knots_y": sp.yk.tolist(),
                "slopes": sp.dk.tolist(),
                "x": x.tolist(),
                "y": [f[0] for f in fwd],
                "ladj": [f[1] for f in fwd],
                "inv_y": inv_y.tolist(),
                "inv_x": [float(sp.inverse(float(t))) for t in inv_y],
            })
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"bins": bins, "bound": bound, "slope": slope, "cases": cases}) + "\n")
    print(f"{OUT}: {len(cases)} splines")


if __name__ == "__main__":
    main()
