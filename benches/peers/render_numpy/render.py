"""An independent NumPy sphere tracer of failmode's vision scenes.

Written from the renderer's definitions (docs/reference/semantics.md, section
"Renderer"), vectorised over all the rays of a frame at once (the Rust
renderer goes pixel by pixel), in float64. `python render.py OUTDIR` writes
one CSV per fixture scene: a header `depth,r,g,b`, then one line per pixel in
row-major order (row 0 at the top, column 0 at the left).

Set up with `PY=$(bash setup.sh)`; run `$PY render.py ../../../tests/fixtures/render`.
"""

import sys
import numpy as np

EPS = 1e-3


# ---------------------------------------------------------------- geometry
def rz(psi):
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def smooth_norm(x):
    return np.sqrt(np.sum(x * x, axis=-1) + EPS)


def local(P, centre, rot):
    # q = R^T (p - c) for every row p of P
    return (P - np.asarray(centre)) @ rot


def halfspace(point, normal):
    point, normal = np.asarray(point, float), np.asarray(normal, float)
    return lambda P: (P - point) @ normal


def rounded_box(centre, extent, rot, rho):
    half = 0.5 * np.asarray(extent, float)

    def f(P):
        q = np.abs(local(P, centre, rot)) - half
        return smooth_norm(np.maximum(q, 0.0)) + np.minimum(q.max(axis=-1), 0.0) - rho

    return f


def cylinder(centre, r, h, rot):
    def f(P):
        q = local(P, centre, rot)
        radial = np.sqrt(q[:, 0] ** 2 + q[:, 1] ** 2 + EPS) - r
        return np.maximum(radial, np.abs(q[:, 2]) - 0.5 * h)

    return f


def soft_min(D, s):
    D = np.asarray(D)
    m = D.min(axis=0)
    return m - np.log(np.exp(-s * (D - m)).sum(axis=0)) / s


def minus(a, b, s):
    return lambda P: -soft_min([-a(P), b(P)], s)


def flat(rgb):
    rgb = np.asarray(rgb, float)
    return lambda P: np.broadcast_to(rgb, P.shape)


def glow(centre, rot, spots, k=10.0):
    def c(P):
        q = local(P, centre, rot)
        d = np.min([np.linalg.norm(q - np.asarray(a), axis=-1) for a in spots], axis=0)
        w = np.exp(-k * d)
        return np.stack([w, w, w], axis=-1)

    return c


def softplus(x):
    return np.maximum(x, 0.0) + np.log1p(np.exp(-np.abs(x)))


# ---------------------------------------------------------------- renderer
class Scene:
    def __init__(self, sharpness, light):
        self.s, self.light, self.parts = sharpness, light, []

    def add(self, sdf, colour):
        self.parts.append((sdf, colour))

    def dist(self, P):
        return soft_min([f(P) for f, _ in self.parts], self.s)

    def colour(self, P):
        total = np.zeros_like(P)
        for f, c in self.parts:
            total += softplus(-self.s * f(P))[:, None] * c(P)
        return total


def level_camera(origin, psi):
    F = np.array([np.cos(psi), np.sin(psi), 0.0])
    return np.asarray(origin, float), F, np.array([np.sin(psi), -np.cos(psi), 0.0]), np.array([0.0, 0.0, -1.0])


def look_at(origin, target):
    origin = np.asarray(origin, float)
    F = np.asarray(target, float) - origin
    F /= np.linalg.norm(F)
    S = np.cross(F, [0.0, 0.0, 1.0])
    S /= np.linalg.norm(S)
    return origin, F, S, np.cross(F, S)


def render(scene, cam, H, W, steps, t_max, z_max):
    o, F, S, D = cam
    v, u = np.meshgrid(np.linspace(-0.1, 0.1, H), np.linspace(-0.1, 0.1, W), indexing="ij")
    u, v = u.ravel(), v.ravel()
    rays = (u[:, None] * S + v[:, None] * D + 0.1 * F) / np.sqrt(u * u + v * v + 0.01)[:, None]
    t = np.full(H * W, 0.01)
    for _ in range(steps):
        t = np.clip(t + scene.dist(o + t[:, None] * rays), 0.0, t_max)
    P = o + t[:, None] * rays
    zeta = t * (rays @ F)
    depth = np.where(zeta < z_max, zeta, 0.0)
    w = (1.0 - np.exp(-0.005 * smooth_norm(P)))[:, None]
    rgb = w * np.array([0.5, 0.6, 0.7]) + (1.0 - w) * scene.colour(P)
    if scene.light is not None:
        L = np.asarray(scene.light, float)
        ell = L / (1e-3 + np.linalg.norm(L))
        eta, ts = np.ones(H * W), np.full(H * W, 0.01)
        for _ in range(40):
            h = scene.dist(P + ts[:, None] * ell)
            eta = np.minimum(eta, np.maximum(0.2, h / ts))
            ts = np.clip(ts + h, -200.0, 200.0)
        rgb = rgb * eta[:, None]
    return np.column_stack([depth, rgb])


# ---------------------------------------------------------------- scenes
GROUND = np.array([229, 220, 197]) / 255
WALL = np.array([167, 117, 77]) / 255
CAB = np.array([255, 244, 236]) / 255
TYRE = np.array([45, 48, 71]) / 255
CAR = [0.972549, 0.4, 0.141176]
LIGHT = np.array([-0.2, -1.0, 1.5]) / np.sqrt(3.29)


def add_car(sc, x, y, psi):
    R = rz(psi)
    sc.add(rounded_box([x, y, 0.9], [4.3, 2.8, 1.0], R, 0.1), flat(CAR))
    sc.add(rounded_box([x - 0.25, y, 1.775], [3.0, 2.3, 0.75], R, 0.1), flat(CAB))
    M = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    for w in ([-1.29, -1.4, 0.2], [-1.29, 1.4, 0.2], [1.29, -1.4, 0.2], [1.29, 1.12, 0.2]):
        sc.add(cylinder(np.array([x, y, 0.0]) + R @ np.array(w), 0.4, 0.3, R @ M), flat(TYRE))


def wall(sc, c, e, rho=0.3, colour=WALL):
    sc.add(rounded_box(c, e, np.eye(3), rho), flat(colour))


def driving(state, walls):
    sc = Scene(100.0, LIGHT)
    cars = np.asarray(state, float).reshape(-1, 4)
    for x, y, psi, _ in cars[1:]:
        add_car(sc, x, y, psi)
    for c, e in walls:
        wall(sc, c, e)
    sc.add(halfspace([0, 0, 0], [0, 0, 1]), flat(GROUND))
    ego = cars[0]
    return sc, level_camera([ego[0], ego[1], 0.75 * 2.15], ego[2])


def highway(state):
    return driving(state, [([0, -8, 0], [200, 1, 3]), ([0, 8, 0], [200, 1, 3])])


def intersection(state):
    walls = [([15, -8, 0], [15, 1, 3]), ([15, 8, 0], [15, 1, 3]), ([-15, -8, 0], [15, 1, 3]),
             ([-15, 8, 0], [15, 1, 3]), ([8, 15, 0], [1, 15, 3]), ([-8, 15, 0], [1, 15, 3]),
             ([8, -15, 0], [1, 15, 3]), ([-8, -15, 0], [1, 15, 3])]
    return driving(state, walls)


def drone(state, phi):
    sc = Scene(100.0, [-1.0, -1.0, 5.0])
    dark, red = [0.1, 0.1, 0.1], [1.0, 0.0, 0.0]
    sc.add(halfspace([0, 0, 0], [0, 0, 1]), flat(GROUND))
    sc.add(rounded_box([0, 0, 0], [1, 1, 0.01], np.eye(3), 0.1), flat(dark))
    sc.add(rounded_box([0, -0.25, 0], [0.5, 0.01, 0.02], np.eye(3), 0.1), flat(red))
    sc.add(rounded_box([0, 0.25, 0], [0.5, 0.01, 0.02], np.eye(3), 0.1), flat(red))
    sc.add(rounded_box([0, 0, 0], [0.01, 0.5, 0.02], np.eye(3), 0.1), flat(red))
    sc.add(rounded_box([0.6, 0.6, 0.1], [0.4, 0.04, 0.01], rz(np.arctan2(phi[11], phi[10])), 0.1),
           flat([0.9, 0.5, 0.1]))
    for k in range(5):
        sc.add(cylinder([phi[2 * k], phi[2 * k + 1], 1.0], 0.5, 2.0, np.eye(3)), flat([0.0, 0.8, 0.0]))
    wall(sc, [0, 4, 0.5], [30, 0.5, 1], 0.1, dark)
    wall(sc, [0, -4, 0.5], [30, 0.5, 1], 0.1, dark)
    wall(sc, [-15, 0, 0.5], [0.5, 8, 1], 0.1, dark)
    x, y, z, psi = state
    return sc, level_camera([x, y, z], psi)


def grasp(obj, phi):
    x, y, psi, yd = phi
    sc = Scene(50.0, None)
    black = flat([0.0, 0.0, 0.0])
    sc.add(halfspace([0, 0, -0.04], [0, 0, 1]), black)
    R, c = rz(psi), np.array([x, y, 0.25])
    if obj == "box":
        sc.add(rounded_box(c, [0.5, 0.2, 0.5], R, 0.1), glow(c, R, [[0, 0.3, 0.15], [0, -0.3, 0.15]]))
    else:
        body = minus(cylinder(c, 0.3, 0.5, np.eye(3)), cylinder([x, y, 0.3], 0.25, 0.5, np.eye(3)), 50.0)
        sc.add(body, black)
        ch = c + R @ np.array([0.0, 0.42, 0.0])
        handle = minus(rounded_box(ch, [0.01, 0.17, 0.25], R, 0.07), rounded_box(ch, [0.06, 0.08, 0.08], R, 0.05), 50.0)
        sc.add(handle, glow(ch, R, [[0.0, 0.0, 0.12]]))
    sc.add(rounded_box([-0.6, yd, 0.25], [0.3, 0.3, 0.6], np.eye(3), 0.02), black)
    return sc, look_at([-1.0, 0.0, 1.0], [0.0, 0.0, 0.0])


# The fixtures: name -> (scene, camera, H, W, steps, t_max, z_max). The
# inputs are repeated in tests/render_numpy.rs.
HALF_PI = np.pi / 2
FIXTURES = {
    "highway_start": (*highway([-100, -3, 0, 10, -90, -3, 0, 7, -70, 3, 0, 8]), 32, 32, 200, 200.0, 30.0),
    "highway_turned": (*highway([-100, -2, 0.1, 10, -92, -3.5, 0.3, 7, -84, 2, -0.2, 8]), 32, 32, 200, 200.0, 30.0),
    "intersection_start": (*intersection([-20, -3.75, 0, 3, -3.75, 10, -HALF_PI, 4.5, -3.75, 20, -HALF_PI, 4.5,
                                          3.75, -30, HALF_PI, 4.5]), 32, 32, 300, 200.0, 30.0),
    "drone_windy": (*drone([-10, 0.5, 1.2, 0.1], [-7, -2.5, -6, 2, -4.5, 0, -3, -2, -2, 3, 0.3, -0.2]),
                    32, 32, 100, 200.0, 50.0),
    "grasp_box": (*grasp("box", [0.05, -0.1, 1.2, -0.3]), 32, 32, 100, 20.0, 2.0),
    "grasp_mug": (*grasp("mug", [0.0, 0.1, 2.0, -0.8]), 32, 32, 100, 20.0, 2.0),
}


def main(out):
    for name, (sc, cam, H, W, steps, t_max, z_max) in FIXTURES.items():
        img = render(sc, cam, H, W, steps, t_max, z_max)
        np.savetxt(f"{out}/{name}.csv", img, fmt="%.12e", delimiter=",", header="depth,r,g,b", comments="")
        print(name, img.shape, "depth range", img[:, 0].min(), img[:, 0].max())


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else ".")
