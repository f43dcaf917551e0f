// The renderer's gradient kernel: one invocation per pixel per image gives
// the pixel's [depth, R, G, B] and their tangents in NP scene parameters,
// in f32, with the definitions of src/render/fast_grad.rs
// (docs/reference/semantics.md#renderer):
//   - the ray is marched on the plain values (render.wgsl's march);
//   - one implicit step at t_N: t~ = t_N - (f~(o + t_N r) - f)/c', with
//     c = grad f . r and c' = min(c, -1e-3) (floored rays are counted); a
//     ray at t_max gets a zero tangent. One dual evaluation gives both f~'s
//     tangents (lanes 0..NP) and c (lane NP, seeded with r);
//   - colour weights and fog in duals, with the soft minimum's and the
//     colour's terms below e^-20 dropped, decided on the plain values
//     (the soft minimum shifted by its plain minimum, the same number);
//   - the soft shadow is marched on the plain values, which finds the step
//     k whose h_k/t_k is eta's final value (none when eta stayed 1 or the
//     ambient floor binds); only steps 0..=k are repeated in duals.
// Under the prelude (RenderParams, NP, NT = NP + 1), dual.wgsl and
// render.wgsl. Extra bindings: 4 the shapes' tangents ([float][lane]),
// 5 the cameras' tangents ([float][lane]), 6 the output tangents
// ([image][lane][channel][row][col]), 7 per image (floored rays, dual
// shadow steps, rejected: set by the host when the image's numbers are not
// all finite; its outputs are then NaN). Binding 3 receives the values.
// frame_vjp contracts the tangents with an image adjoint (binding 8,
// [image][channel][row][col]) into binding 9 ([image][lane]).

@group(0) @binding(4) var<storage, read> shape_tans: array<f32>;
@group(0) @binding(5) var<storage, read> cam_tans: array<f32>;
@group(0) @binding(6) var<storage, read_write> frame_tans: array<f32>;
@group(0) @binding(7) var<storage, read_write> counts: array<atomic<u32>>;
@group(0) @binding(8) var<storage, read> ybar: array<f32>;
@group(0) @binding(9) var<storage, read_write> pose_bar: array<f32>;

// Soft-minimum and colour terms whose exponent is below -CUT are dropped.
const CUT: f32 = 20.0;
const SLOPE_FLOOR: f32 = -1e-3;
const AMBIENT: f32 = 0.2;

struct D3 {
    x: Dual,
    y: Dual,
    z: Dual,
}

// Shape float o (absolute index) with its tangents.
fn dsh(o: u32) -> Dual {
    var r: Dual;
    r.v = shapes[o];
    for (var l = 0u; l < NP; l++) {
        r.d[l] = shape_tans[o * NP + l];
    }
    return r;
}

fn d3sh(o: u32) -> D3 {
    return D3(dsh(o), dsh(o + 1u), dsh(o + 2u));
}

fn dcam(o: u32) -> D3 {
    var r: array<Dual, 3>;
    for (var k = 0u; k < 3u; k++) {
        r[k].v = cams[o + k];
        for (var l = 0u; l < NP; l++) {
            r[k].d[l] = cam_tans[(o + k) * NP + l];
        }
    }
    return D3(r[0], r[1], r[2]);
}

fn d3_cst(v: vec3<f32>) -> D3 {
    return D3(dual_cst(v.x), dual_cst(v.y), dual_cst(v.z));
}

fn d3_val(a: D3) -> vec3<f32> {
    return vec3<f32>(a.x.v, a.y.v, a.z.v);
}

fn d3_add(a: D3, b: D3) -> D3 {
    return D3(dual_add(a.x, b.x), dual_add(a.y, b.y), dual_add(a.z, b.z));
}

fn d3_sub(a: D3, b: D3) -> D3 {
    return D3(dual_sub(a.x, b.x), dual_sub(a.y, b.y), dual_sub(a.z, b.z));
}

// s·a for a dual s.
fn d3_mul(a: D3, s: Dual) -> D3 {
    return D3(dual_mul(a.x, s), dual_mul(a.y, s), dual_mul(a.z, s));
}

// s·a for a plain s.
fn d3_scale(a: D3, s: f32) -> D3 {
    return D3(dual_scale(a.x, s), dual_scale(a.y, s), dual_scale(a.z, s));
}

// p + t·dir for a plain direction.
fn d3_along(p: D3, t: Dual, dir: vec3<f32>) -> D3 {
    return D3(
        dual_add(p.x, dual_scale(t, dir.x)),
        dual_add(p.y, dual_scale(t, dir.y)),
        dual_add(p.z, dual_scale(t, dir.z)),
    );
}

fn d3_dot(a: D3, b: D3) -> Dual {
    return dual_add(dual_add(dual_mul(a.x, b.x), dual_mul(a.y, b.y)), dual_mul(a.z, b.z));
}

fn d3_snorm(a: D3) -> Dual {
    return dual_sqrt(dual_add_cst(d3_dot(a, a), EPS));
}

fn dual_neg(a: Dual) -> Dual {
    return dual_scale(a, -1.0);
}

// |a| with the derivative 0 at 0 (src/ad/dual.rs).
fn dual_abs(a: Dual) -> Dual {
    var s = 0.0;
    if a.v > 0.0 {
        s = 1.0;
    } else if a.v < 0.0 {
        s = -1.0;
    }
    return dual_chain(a, abs(a.v), s);
}

// max and min take their first argument at a tie.
fn dual_max(a: Dual, b: Dual) -> Dual {
    if b.v > a.v {
        return b;
    }
    return a;
}

fn dual_min(a: Dual, b: Dual) -> Dual {
    if b.v < a.v {
        return b;
    }
    return a;
}

// q = Rᵀ(p − c) for the frame stored at o (render.wgsl's local_point).
fn local_point_dual(o: u32, p: D3) -> D3 {
    let d = d3_sub(p, d3sh(o));
    return d3_add(d3_add(d3_mul(d3sh(o + 3u), d.x), d3_mul(d3sh(o + 6u), d.y)), d3_mul(d3sh(o + 9u), d.z));
}

// render.wgsl's prim in duals.
fn prim_dual(o: u32, p: D3) -> Dual {
    let kind = u32(shapes[o]);
    let a = o + 13u;
    if kind == 1u {
        return d3_dot(d3_sub(p, d3sh(o + 1u)), d3sh(a));
    }
    if kind == 2u {
        return dual_sub(d3_snorm(d3_sub(p, d3sh(o + 1u))), dsh(a));
    }
    let q = local_point_dual(o + 1u, p);
    if kind == 3u {
        let qx = dual_sub(dual_abs(q.x), dual_scale(dsh(a), 0.5));
        let qy = dual_sub(dual_abs(q.y), dual_scale(dsh(a + 1u), 0.5));
        let qz = dual_sub(dual_abs(q.z), dual_scale(dsh(a + 2u), 0.5));
        let z = dual_cst(0.0);
        let outside = d3_snorm(D3(dual_max(qx, z), dual_max(qy, z), dual_max(qz, z)));
        let inside = dual_min(dual_max(dual_max(qx, qy), qz), z);
        return dual_sub(dual_add(outside, inside), dsh(a + 3u));
    }
    let rr = dual_add_cst(dual_add(dual_mul(q.x, q.x), dual_mul(q.y, q.y)), EPS);
    let radial = dual_sub(dual_sqrt(rr), dsh(a));
    let axial = dual_sub(dual_abs(q.z), dual_scale(dsh(a + 1u), 0.5));
    return dual_max(radial, axial);
}

fn softmin2_dual(x: Dual, y: Dual, s: f32) -> Dual {
    let m = dual_min(x, y);
    let ex = dual_exp(dual_scale(dual_sub(x, m), -s));
    let ey = dual_exp(dual_scale(dual_sub(y, m), -s));
    return dual_sub(m, dual_scale(dual_ln(dual_add(ex, ey)), 1.0 / s));
}

// One call site of prim_dual (lavapipe inlines every call: the kernel's
// size, and its compile time, grow with the call sites).
fn shape_dist_dual(k: u32, p: D3) -> Dual {
    let o = scene_base + k * SHAPE;
    let sub = shapes[o + 2u * PRIM];
    var d: array<Dual, 2>;
    for (var i = 0u; i < select(1u, 2u, sub > 0.0); i++) {
        d[i] = prim_dual(o + i * PRIM, p);
    }
    if sub > 0.0 {
        return dual_neg(softmin2_dual(dual_neg(d[0]), d[1], sub));
    }
    return d[0];
}

// The scene's soft minimum in duals over the shapes with s·(d − min d) < 20
// on the plain values (src/render/flat.rs, dist_cut), shifted by the plain
// minimum m: m − ln Σ e^{−s(dᵢ − m)}/s, whose tangent is the soft-min
// weights' mix of the dᵢ's (the same number as dist_cut's shift by the
// nearest shape's dual distance), with one call site of shape_dist_dual.
fn scene_dist_dual(p: D3) -> Dual {
    let pv = d3_val(p);
    var d: array<f32, MAX_SHAPES>;
    var m = 3.0e38;
    for (var k = 0u; k < P.shapes; k++) {
        d[k] = shape_dist(k, pv);
        m = min(m, d[k]);
    }
    let s = P.sharpness;
    var sum = dual_cst(0.0);
    for (var k = 0u; k < P.shapes; k++) {
        if s * (d[k] - m) < CUT {
            let e = dual_scale(dual_add_cst(shape_dist_dual(k, p), -m), -s);
            sum = dual_add(sum, dual_exp(e));
        }
    }
    return dual_add_cst(dual_scale(dual_ln(sum), -1.0 / s), m);
}

fn shape_colour_dual(k: u32, p: D3) -> D3 {
    let o = scene_base + k * SHAPE + 2u * PRIM + 1u;
    if u32(shapes[o]) == 0u {
        return d3_cst(v3(o + 1u));
    }
    let count = u32(shapes[o + 16u]);
    if count == 0u {
        return d3_cst(vec3<f32>(0.0));
    }
    let q = local_point_dual(o + 4u, p);
    var near: Dual;
    for (var s = 0u; s < count; s++) {
        let e = d3_sub(q, d3_cst(v3(o + 17u + 3u * s)));
        let gap = dual_sqrt(d3_dot(e, e));
        if s == 0u {
            near = gap;
        } else {
            near = dual_min(near, gap);
        }
    }
    let w = dual_exp(dual_scale(near, -shapes[o + 23u]));
    return D3(w, w, w);
}

// Σᵢ softplus(−s·dᵢ)·cᵢ over the shapes with −s·dᵢ > −20 (colour_cut).
fn colour_dual(p: D3) -> D3 {
    let pv = d3_val(p);
    let s = P.sharpness;
    var c = d3_cst(vec3<f32>(0.0));
    for (var k = 0u; k < P.shapes; k++) {
        if s * shape_dist(k, pv) < CUT {
            let x = dual_scale(shape_dist_dual(k, p), -s);
            let w = dual_chain(x, softplus(x.v), sigmoid(x.v));
            c = d3_add(c, d3_mul(shape_colour_dual(k, p), w));
        }
    }
    return c;
}

// RGB = w·fog + (1 − w)·C with w = 1 − exp(−0.005·‖p‖ₛ).
fn fog_dual(p: D3, c: D3) -> D3 {
    let keep = dual_exp(dual_scale(d3_snorm(p), -0.005));
    let w = dual_add_cst(dual_neg(keep), 1.0);
    let fog = vec3<f32>(0.5, 0.6, 0.7);
    let haze = D3(dual_scale(w, fog.x), dual_scale(w, fog.y), dual_scale(w, fog.z));
    return d3_add(haze, d3_mul(c, keep));
}

fn light_dir() -> vec3<f32> {
    let l = vec3<f32>(P.light_x, P.light_y, P.light_z);
    return l / (1e-3 + length(l));
}

// The soft shadow on the plain values (src/render/flat.rs, shadow):
// (eta, the step whose h/t it is, or -1 when its derivative is zero).
fn shadow_argmin(p: vec3<f32>) -> vec2<f32> {
    let dir = light_dir();
    var eta = 1.0;
    var at = -1.0;
    var t = 0.01;
    for (var k = 0u; k < 40u; k++) {
        let h = scene_dist(p + t * dir);
        let ratio = h / t;
        var lowered = AMBIENT;
        if ratio > AMBIENT {
            lowered = ratio;
        }
        if lowered < eta {
            eta = lowered;
            at = select(-1.0, f32(k), ratio > AMBIENT);
        }
        if eta <= AMBIENT {
            break;
        }
        let next = min(200.0, max(-200.0, t + h));
        if next == t {
            break;
        }
        t = next;
    }
    return vec2<f32>(eta, at);
}

// Steps 0..=k of the soft shadow in duals: h_k/t_k (one call site of
// scene_dist_dual).
fn shadow_step_dual(p: D3, k: u32) -> Dual {
    let dir = light_dir();
    var t = dual_cst(0.01);
    var ratio: Dual;
    for (var j = 0u; j <= k; j++) {
        let h = scene_dist_dual(d3_along(p, t, dir));
        if j == k {
            ratio = dual_div(h, t);
        } else {
            t = dual_min(dual_max(dual_add(t, h), dual_cst(-200.0)), dual_cst(200.0));
        }
    }
    return ratio;
}

fn put(img: u32, pix: u32, ch: u32, x: Dual) {
    let n = P.height * P.width;
    frames[img * 4u * n + ch * n + pix] = x.v;
    for (var l = 0u; l < NP; l++) {
        frame_tans[((img * NP + l) * 4u + ch) * n + pix] = x.d[l];
    }
}

@compute @workgroup_size(64)
fn render_grads(@builtin(global_invocation_id) id: vec3<u32>) {
    let gid = id.x + id.y * P.stride;
    let n = P.height * P.width;
    if gid >= n * P.images {
        return;
    }
    let img = gid / n;
    let pix = gid % n;
    if atomicLoad(&counts[img * 3u + 2u]) != 0u {
        var bad: Dual;
        bad.v = nan_f32();
        for (var l = 0u; l < NP; l++) {
            bad.d[l] = nan_f32();
        }
        for (var ch = 0u; ch < 4u; ch++) {
            put(img, pix, ch, bad);
        }
        return;
    }
    scene_base = img * P.shapes * SHAPE;
    let cb = img * 12u;
    let o = dcam(cb);
    let fw = dcam(cb + 3u);
    let rt = dcam(cb + 6u);
    let dn = dcam(cb + 9u);
    let a = ray_coeffs(pix / P.width, pix % P.width);
    let r = d3_add(d3_add(d3_scale(rt, a.x), d3_scale(dn, a.y)), d3_scale(fw, a.z));
    let ov = d3_val(o);
    let rv = d3_val(r);
    let t_n = march(ov, rv);
    var t = dual_cst(t_n);
    if t_n < P.t_max {
        // o + t_N·r with the camera's tangents, and lane NP seeded with r
        // so that f's lane NP is c = grad f . r.
        var pd = d3_add(o, d3_scale(r, t_n));
        pd.x.d[NP] = rv.x;
        pd.y.d[NP] = rv.y;
        pd.z.d[NP] = rv.z;
        let f = scene_dist_dual(pd);
        let c = f.d[NP];
        let floored = !(c <= SLOPE_FLOOR) || !is_finite(c);
        var c_floor = c;
        if floored {
            c_floor = SLOPE_FLOOR;
            atomicAdd(&counts[img * 3u], 1u);
        }
        for (var l = 0u; l < NP; l++) {
            t.d[l] = -f.d[l] / c_floor;
        }
    }
    let p = d3_add(o, d3_mul(r, t));
    let zeta = dual_mul(t, d3_dot(r, fw));
    var depth = dual_cst(0.0);
    if zeta.v < P.z_max {
        depth = zeta;
    }
    var rgb = fog_dual(p, colour_dual(p));
    if P.has_light != 0u {
        let sh = shadow_argmin(d3_val(p));
        var eta = dual_cst(sh.x);
        if sh.y >= 0.0 {
            let k = u32(sh.y);
            atomicAdd(&counts[img * 3u + 1u], k + 1u);
            let e = shadow_step_dual(p, k);
            for (var l = 0u; l < NP; l++) {
                eta.d[l] = e.d[l];
            }
        }
        rgb = d3_mul(rgb, eta);
    }
    put(img, pix, 0u, depth);
    put(img, pix, 1u, rgb.x);
    put(img, pix, 2u, rgb.y);
    put(img, pix, 3u, rgb.z);
}

// pose_bar[image][lane] = Σ_pixel,channel ybar·tangent: the frame's
// vector–Jacobian product, one invocation per (image, lane), summed row by
// row in a fixed order.
@compute @workgroup_size(64)
fn frame_vjp(@builtin(global_invocation_id) id: vec3<u32>) {
    let gid = id.x + id.y * P.stride;
    if gid >= P.images * NP {
        return;
    }
    let img = gid / NP;
    let l = gid % NP;
    let n = P.height * P.width;
    let yb = img * 4u * n;
    let tb = (img * NP + l) * 4u * n;
    var total = 0.0;
    for (var row = 0u; row < 4u * P.height; row++) {
        var part = 0.0;
        for (var col = 0u; col < P.width; col++) {
            let q = row * P.width + col;
            part = part + ybar[yb + q] * frame_tans[tb + q];
        }
        total = total + part;
    }
    pose_bar[gid] = total;
}
