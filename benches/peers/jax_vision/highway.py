"""A jitted, vmapped JAX renderer of the highway camera, the peer of
failmode's `benches/render.rs`: the same scene, camera, march, implicit step,
colour, fog and 40-step soft shadows (docs/reference/semantics.md, section
"Renderer"), written for JAX (a fori_loop march under stop_gradient, then one
implicit step; shadows differentiated through their 40 steps).

Measures frames per second of batches of frames, value only and with the
gradient of Σ ȳ·image with respect to the (x, y, ψ) of the ego and both cars
(reverse mode). Setup: `PY=$(bash ../render_numpy/setup.sh)`; run
`$PY highway.py [--size 32] [--batch 32] [--secs 5]`; prints one JSON line.
"""

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", False)

EPS = 1e-3
LIGHT = jnp.array([-0.2, -1.0, 1.5]) / np.sqrt(3.29)
S = 100.0


def rz(psi):
    c, s = jnp.cos(psi), jnp.sin(psi)
    z, o = jnp.zeros_like(psi), jnp.ones_like(psi)
    return jnp.array([[c, -s, z], [s, c, z], [z, z, o]])


def snorm(x):
    return jnp.sqrt(jnp.sum(x * x) + EPS)


def rbox(p, c, e, R, rho):
    q = jnp.abs(R.T @ (p - c)) - 0.5 * e
    return snorm(jnp.maximum(q, 0.0)) + jnp.minimum(jnp.max(q), 0.0) - rho


def cyl(p, c, r, h, R):
    q = R.T @ (p - c)
    return jnp.maximum(jnp.sqrt(q[0] ** 2 + q[1] ** 2 + EPS) - r, jnp.abs(q[2]) - 0.5 * h)


M = jnp.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
WHEELS = jnp.array([[-1.29, -1.4, 0.2], [-1.29, 1.4, 0.2], [1.29, -1.4, 0.2], [1.29, 1.12, 0.2]])
CAR = jnp.array([0.972549, 0.4, 0.141176])
CAB = jnp.array([255, 244, 236]) / 255.0
TYRE = jnp.array([45, 48, 71]) / 255.0
WALL = jnp.array([167, 117, 77]) / 255.0
GROUND = jnp.array([229, 220, 197]) / 255.0


def shape_dists(p, cars):
    ds = []
    for k in range(2):
        x, y, psi = cars[k]
        R = rz(psi)
        ds.append(rbox(p, jnp.array([x, y, 0.9]), jnp.array([4.3, 2.8, 1.0]), R, 0.1))
        ds.append(rbox(p, jnp.array([x - 0.25, y, 1.775]), jnp.array([3.0, 2.3, 0.75]), R, 0.1))
        for w in WHEELS:
            ds.append(cyl(p, jnp.array([x, y, 0.0]) + R @ w, 0.4, 0.3, R @ M))
    for yw in (-8.0, 8.0):
        ds.append(rbox(p, jnp.array([0.0, yw, 0.0]), jnp.array([200.0, 1.0, 3.0]), jnp.eye(3), 0.3))
    ds.append(p[2])
    return jnp.stack(ds)


COLOURS = jnp.stack([CAR, CAB, TYRE, TYRE, TYRE, TYRE] * 2 + [WALL, WALL, GROUND])


def softmin(d):
    m = jnp.min(d)
    return m - jnp.log(jnp.sum(jnp.exp(-S * (d - m)))) / S


def dist(p, cars):
    return softmin(shape_dists(p, cars))


def softplus(x):
    return jnp.maximum(x, 0.0) + jnp.log1p(jnp.exp(-jnp.abs(x)))


def pixel(o, r, F, cars):
    f = lambda t, c: dist(o + t * r, c)
    cars0 = jax.lax.stop_gradient(cars)
    o0, r0 = jax.lax.stop_gradient(o), jax.lax.stop_gradient(r)
    t = jax.lax.fori_loop(0, 200, lambda _, t: jnp.clip(t + dist(o0 + t * r0, cars0), 0.0, 200.0), 0.01)
    c = jax.grad(lambda tt: dist(o0 + tt * r0, cars0))(t)
    cf = jnp.minimum(c, -1e-3)
    ft = f(t, cars)
    tt = jnp.where(t >= 200.0, t, t - (ft - jax.lax.stop_gradient(ft)) / cf)
    p = o + tt * r
    zeta = tt * jnp.dot(r, F)
    depth = jnp.where(zeta < 30.0, zeta, 0.0)
    col = jnp.sum(softplus(-S * shape_dists(p, cars))[:, None] * COLOURS, axis=0)
    w = 1.0 - jnp.exp(-0.005 * snorm(p))
    rgb = w * jnp.array([0.5, 0.6, 0.7]) + (1.0 - w) * col
    ell = LIGHT / (1e-3 + jnp.linalg.norm(LIGHT))

    def step(_, carry):
        ts, eta = carry
        h = dist(p + ts * ell, cars)
        return jnp.clip(ts + h, -200.0, 200.0), jnp.minimum(eta, jnp.maximum(0.2, h / ts))

    _, eta = jax.lax.fori_loop(0, 40, step, (0.01, 1.0))
    return jnp.concatenate([depth[None], eta * rgb])


def frame(pose, n):
    # pose: 9 numbers, (x, y, psi) of the ego, car 1, car 2
    ego, cars = pose[0:3], pose[3:9].reshape(2, 3)
    o = jnp.array([ego[0], ego[1], 0.75 * 2.15])
    F = jnp.array([jnp.cos(ego[2]), jnp.sin(ego[2]), 0.0])
    Sx = jnp.array([jnp.sin(ego[2]), -jnp.cos(ego[2]), 0.0])
    D = jnp.array([0.0, 0.0, -1.0])
    g = jnp.linspace(-0.1, 0.1, n)
    v, u = jnp.meshgrid(g, g, indexing="ij")
    rays = (u[..., None] * Sx + v[..., None] * D + 0.1 * F) / jnp.sqrt(u * u + v * v + 0.01)[..., None]
    img = jax.vmap(lambda r: pixel(o, r, F, cars))(rays.reshape(-1, 3))
    return img.T.reshape(4, n, n)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=32)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--secs", type=float, default=5.0)
    a = ap.parse_args()
    n = a.size
    value = jax.jit(jax.vmap(lambda p: frame(p, n)))
    ybar = jnp.cos(0.37 * jnp.arange(4 * n * n)).reshape(4, n, n)
    grad = jax.jit(jax.vmap(jax.grad(lambda p: jnp.sum(ybar * frame(p, n)))))
    rng = np.random.default_rng(0)
    start = np.array([-100, -3, 0, -90, -3, 0, -70, 3, 0], dtype=np.float32)

    def poses():
        jit = rng.uniform(-1, 1, (a.batch, 9)).astype(np.float32) * np.array([3, 1, 0.2, 3, 3, 0.2, 3, 3, 0.2], np.float32)
        return jnp.asarray(start + jit)

    out = {"size": n, "batch": a.batch, "device": str(jax.devices()[0])}
    for name, fn in (("value", value), ("grad", grad)):
        t0 = time.perf_counter()
        fn(poses()).block_until_ready()
        out[name + "_compile_s"] = time.perf_counter() - t0
        frames, spent = 0, 0.0
        while spent < a.secs:
            p = poses()
            t0 = time.perf_counter()
            fn(p).block_until_ready()
            spent += time.perf_counter() - t0
            frames += a.batch
        out[name + "_fps"] = frames / spent
    print(json.dumps(out))


if __name__ == "__main__":
    main()
