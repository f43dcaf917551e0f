"""The formation system's cost (thesis section 5.3.1, appendix B.1.3, with
the cost and wind field of the authors' code that made the thesis's
figures), written in NumPy from the definitions, as a peer for failmode's
engine. Batched over exogenous samples; float64 throughout.

Definitions used (n drones, arena W x H = 3.2 x 3.0 m, radius R = 0.5 m):

* drone i starts at rest at (-W/2 + R, -H/2 + R + (H - 2R) i/(n - 1)); the
  goal centre of mass is (W/2 - R, 0);
* design: 3 Bezier control points per drone; the reference at step k is
  the quadratic Bezier point at s = k/steps, k = 0 .. steps - 1;
* dynamics: mass 0.2 kg, u = -10 (p - p_ref) - 5 v plus the wind force,
  semi-implicit Euler (velocity, then position), 600 steps of 0.05 s;
* wind (phi[0:2] = w, phi[2:4] = c): w_hat = w/(|w| + 1e-3),
  a = (p - c).w_hat, d = |p - c - a w_hat|, weight
  exp(-20 d^2 - a^2/|w|) for a >= 0 and exp(-20 d^2 - 20 a^2/|w|) for a < 0,
  force F_max * weight * w with F_max = 1.0 N ("plume"); or the saturated
  Gaussian kernel F_max tanh(|w|) w/sqrt(|w|^2 + 1e-6) exp(-|p - c|^2/2)
  ("gaussian", F_max = 0.5 N by default then);
* links (phi[4:], one per unordered pair i < j, in lexicographic order):
  s = sigmoid(4 y); adjacency s * sigmoid(20 (R^2 - d_ij^2)); Laplacian
  D - A; lambda_2 its second-smallest eigenvalue;
* cost over the states after each step, q_1 .. q_steps, with b = 20:
  "reference": softmax_b over t of 1/(lambda_2 + 0.01)
    + 10 sqrt(mean over x, y of (COM_T - goal)^2 + 0.01)
    + 0.1/mt, mt = softplus(b m)/b, m = softmin_b over t and ordered pairs
      i != j of sqrt(|p_i - p_j|^2 + 1e-3);
  "printed": 50 |COM_T - goal| + 5 softmax_b over t of 1/(lambda_2 + 0.01).
  softmax_b(x) = (1/b) log sum exp(b x), softmin_b its mirror. Failure: J > 10.

Modes:
  fixture --out DIR   writes formation_5_{theta,phi}.csv and _cost.txt: rows
                      of designs (straight lines, some with noise) and prior
                      draws of phi, with the peer's J of row k with row k;
  rate [--samples N]  the failure rate J > 10 at the noise-free straight-line
                      design (or the rows of --design CSV, columns
                      droneI_cpC_x/y) over N prior draws of phi (seeded),
                      with the spread of J; --integrator explicit steps the
                      position with the old velocity (explicit Euler, as the
                      authors' code does) and --links symmetrised draws an
                      n x n matrix of N(mu, 1) and averages it with its
                      transpose (the authors' code: per pair N(mu, 1/2)).
"""

import argparse
import csv
import math
import os

import numpy as np

W, H, R = 3.2, 3.0, 0.5
MASS, KP, KD = 0.2, 10.0, 5.0
DURATION, DT = 30.0, 0.05
B = 20.0
THRESHOLD = 10.0


def starts(n):
    y = -H / 2 + R + (H - 2 * R) * np.arange(n) / (n - 1)
    return np.stack([np.full(n, -W / 2 + R), y], axis=1)


def goal():
    return np.array([W / 2 - R, 0.0])


def straight_line(n):
    """Control point c of drone i at start_i + (c/2)(goal - start COM)."""
    s = starts(n)
    shift = goal() - s.mean(axis=0)
    theta = np.zeros((n, 3, 2))
    for c in range(3):
        theta[:, c, :] = s + 0.5 * c * shift
    return theta.reshape(-1)


def link_mean():
    # Phi^-1(0.98) by bisection on erf (no SciPy needed).
    lo, hi = 0.0, 5.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 0.5 * (1 + math.erf(mid / math.sqrt(2))) < 0.98:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def draw_phi(rng, n, m, links="pair"):
    ne = n * (n - 1) // 2
    wind = rng.standard_normal((m, 4))
    z = rng.standard_normal((m, ne))
    if links == "symmetrised":
        # (Z_ij + Z_ji)/2 of an n x n standard normal matrix, per pair.
        z = 0.5 * (z + rng.standard_normal((m, ne)))
    return np.concatenate([wind, link_mean() + z], axis=1)


def wind_force(p, phi, form, f_max):
    """p: (m, n, 2); phi: (m, dim). Force (m, n, 2)."""
    w = phi[:, None, 0:2]
    c = phi[:, None, 2:4]
    e = p - c
    nw = np.linalg.norm(w, axis=-1, keepdims=True)
    if form == "gaussian":
        g = np.exp(-0.5 * np.sum(e * e, axis=-1, keepdims=True))
        return f_max * np.tanh(nw) * w / np.sqrt(nw**2 + 1e-6) * g
    u = w / (nw + 1e-3)
    a = np.sum(e * u, axis=-1, keepdims=True)
    perp = e - a * u
    d2 = np.sum(perp * perp, axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        along = np.where(a >= 0, a * a / nw, 20.0 * a * a / nw)
        k = np.exp(-20.0 * d2 - along)
    k = np.where(nw > 0, k, 0.0)
    return f_max * k * w


def lse(x, axis):
    mx = np.max(x, axis=axis, keepdims=True)
    return np.squeeze(mx, axis) + np.log(np.sum(np.exp(x - mx), axis=axis))


def cost(theta, phi, n, form="reference", wind="plume", f_max=1.0, integrator="semi-implicit"):
    """theta: (m, 6n) or (6n,); phi: (m, dim). J per row, (m,)."""
    m = phi.shape[0]
    theta = np.broadcast_to(theta, (m, 6 * n)).reshape(m, n, 3, 2)
    steps = int(round(DURATION / DT))
    p = np.broadcast_to(starts(n), (m, n, 2)).copy()
    v = np.zeros((m, n, 2))
    iu, ju = np.triu_indices(n, 1)
    s_link = 1 / (1 + np.exp(-4.0 * phi[:, 4:]))
    inv = np.empty((m, steps))
    dist = np.empty((m, steps, len(iu)))
    for k in range(steps):
        s = k / steps
        bw = np.array([(1 - s) ** 2, 2 * (1 - s) * s, s * s])
        ref = np.einsum("c,mncd->mnd", bw, theta)
        f = wind_force(p, phi, wind, f_max)
        u = -KP * (p - ref) - KD * v
        if integrator == "explicit":
            p, v = p + DT * v, v + DT * (u + f) / MASS
        else:
            v = v + DT * (u + f) / MASS
            p = p + DT * v
        diff = p[:, iu, :] - p[:, ju, :]
        d2 = np.sum(diff * diff, axis=-1)
        a = s_link / (1 + np.exp(-20.0 * (R * R - d2)))
        lap = np.zeros((m, n, n))
        lap[:, iu, ju] = -a
        lap[:, ju, iu] = -a
        idx = np.arange(n)
        lap[:, idx, idx] = -lap.sum(axis=2)
        lam2 = np.linalg.eigvalsh(lap)[:, 1]
        inv[:, k] = 1 / (lam2 + 1e-2)
        dist[:, k, :] = np.sqrt(d2 + 1e-3)
    err = p.mean(axis=1) - goal()
    conn = lse(B * inv, axis=1) / B
    if form == "printed":
        return 50 * np.linalg.norm(err, axis=1) + 5 * conn
    com = 10 * np.sqrt(np.mean(err * err, axis=1) + 1e-2)
    # Ordered pairs: each unordered distance twice.
    flat = -B * dist.reshape(m, -1)
    smin = -(lse(flat, axis=1) + math.log(2.0)) / B
    soft = np.logaddexp(0.0, B * smin) / B
    return conn + com + 0.1 / soft


def write_rows(path, rows):
    with open(path, "w") as fh:
        for r in rows:
            fh.write(",".join("%.17g" % x for x in r) + "\n")


def fixture(out):
    n = 5
    rng = np.random.default_rng(20261217)
    m = 12
    phi = draw_phi(rng, n, m)
    base = straight_line(n)
    theta = np.tile(base, (m, 1))
    # Rows 6..11: straight lines with N(0, 0.1^2) noise (the design chains' start).
    theta[6:] += 0.1 * rng.standard_normal((m - 6, 6 * n))
    j = cost(theta, phi, n)
    os.makedirs(out, exist_ok=True)
    write_rows(os.path.join(out, "formation_5_theta.csv"), theta)
    write_rows(os.path.join(out, "formation_5_phi.csv"), phi)
    with open(os.path.join(out, "formation_5_cost.txt"), "w") as fh:
        for x in j:
            fh.write("%.17g\n" % x)


def read_designs(path, n):
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    names = [f"drone{i}_cp{c}_{k}" for i in range(n) for c in range(3) for k in "xy"]
    return [np.array([float(r[x]) for x in names]) for r in rows]


def rate(samples, seed, form, wind, f_max, design=None, integrator="semi-implicit", links="pair"):
    n = 5
    designs = read_designs(design, n) if design else [straight_line(n)]
    for k, theta in enumerate(designs):
        # The same draws for every design.
        rng = np.random.default_rng(seed)
        js = []
        for lo in range(0, samples, 2000):
            phi = draw_phi(rng, n, min(2000, samples - lo), links)
            js.append(cost(theta, phi, n, form, wind, f_max, integrator))
        j = np.concatenate(js)
        fail = np.mean(j > THRESHOLD)
        se = math.sqrt(fail * (1 - fail) / len(j))
        q = np.quantile(j, [0.0, 0.5, 0.9, 0.99, 1.0])
        what = f"{design} row {k}" if design else "straight-line design"
        print(
            f"formation-5, {what}, cost {form}, wind {wind} F_max {f_max}, "
            f"{integrator} Euler, links {links}: "
            f"{len(j)} draws (seed {seed}), failure rate J > {THRESHOLD:g}: {fail:.4f} +- {se:.4f}"
        )
        print("J min/median/p90/p99/max: " + " ".join(f"{x:.4g}" for x in q))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="mode", required=True)
    f = sub.add_parser("fixture")
    f.add_argument("--out", required=True)
    r = sub.add_parser("rate")
    r.add_argument("--samples", type=int, default=10000)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--cost", choices=["reference", "printed"], default="reference")
    r.add_argument("--wind", choices=["plume", "gaussian"], default="plume")
    r.add_argument("--wind-force", type=float, default=1.0)
    r.add_argument("--design", help="CSV of designs (one per row) instead of the straight line")
    r.add_argument("--integrator", choices=["semi-implicit", "explicit"], default="semi-implicit")
    r.add_argument("--links", choices=["pair", "symmetrised"], default="pair")
    a = ap.parse_args()
    if a.mode == "fixture":
        fixture(a.out)
    else:
        rate(a.samples, a.seed, a.cost, a.wind, a.wind_force, a.design, a.integrator, a.links)


if __name__ == "__main__":
    main()
