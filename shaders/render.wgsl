// The renderer on the GPU: one invocation per pixel per image, in f32.
// Sphere tracing of the scene's soft union, depth along the optical axis,
// colour weights, fog and 40-step soft shadows, as src/render/ defines them
// (docs/reference/semantics.md#renderer). Values only.
//
// Bindings: 0 the RenderParams uniform (prelude), 1 the shapes of every
// image (P.shapes records of SHAPE floats per image), 2 the cameras (12
// floats per image: origin, forward, right, down), 3 the output
// [image][channel][row][col]. shaders/render_grad.wgsl adds the tangents
// to the same functions.

@group(0) @binding(0) var<uniform> P: RenderParams;
@group(0) @binding(1) var<storage, read> shapes: array<f32>;
@group(0) @binding(2) var<storage, read> cams: array<f32>;
@group(0) @binding(3) var<storage, read_write> frames: array<f32>;

const SHAPE: u32 = 72u;
const PRIM: u32 = 20u;
const MAX_SHAPES: u32 = 32u;
const EPS: f32 = 1e-3;

// First float of the current image's shapes.
var<private> scene_base: u32;

fn v3(o: u32) -> vec3<f32> {
    return vec3<f32>(shapes[o], shapes[o + 1u], shapes[o + 2u]);
}

fn smooth_norm(x: vec3<f32>) -> f32 {
    return sqrt(dot(x, x) + EPS);
}

// q = Rᵀ(p − c) for the frame stored at o: c at o, R's rows at o + 3, 6, 9.
fn local_point(o: u32, p: vec3<f32>) -> vec3<f32> {
    let d = p - v3(o);
    return v3(o + 3u) * d.x + v3(o + 6u) * d.y + v3(o + 9u) * d.z;
}

// A primitive at o: kind, centre, rotation rows, then 4 parameters.
fn prim(o: u32, p: vec3<f32>) -> f32 {
    let kind = u32(shapes[o]);
    let a = o + 13u;
    if kind == 1u {
        // half-space: point c, normal in the parameters
        return dot(p - v3(o + 1u), v3(a));
    }
    if kind == 2u {
        return smooth_norm(p - v3(o + 1u)) - shapes[a];
    }
    let q = local_point(o + 1u, p);
    if kind == 3u {
        let qp = abs(q) - 0.5 * v3(a);
        return smooth_norm(max(qp, vec3<f32>(0.0))) + min(max(max(qp.x, qp.y), qp.z), 0.0) - shapes[a + 3u];
    }
    // capped cylinder
    let radial = sqrt(q.x * q.x + q.y * q.y + EPS) - shapes[a];
    return max(radial, abs(q.z) - 0.5 * shapes[a + 1u]);
}

fn softmin2(x: f32, y: f32, s: f32) -> f32 {
    let m = min(x, y);
    return m - log(exp(-s * (x - m)) + exp(-s * (y - m))) / s;
}

fn shape_dist(k: u32, p: vec3<f32>) -> f32 {
    let o = scene_base + k * SHAPE;
    let da = prim(o, p);
    let sub = shapes[o + 2u * PRIM];
    if sub > 0.0 {
        return -softmin2(-da, prim(o + PRIM, p), sub);
    }
    return da;
}

fn scene_dist(p: vec3<f32>) -> f32 {
    var d: array<f32, MAX_SHAPES>;
    var m = 3.0e38;
    for (var k = 0u; k < P.shapes; k = k + 1u) {
        d[k] = shape_dist(k, p);
        m = min(m, d[k]);
    }
    let s = P.sharpness;
    var sum = 0.0;
    for (var k = 0u; k < P.shapes; k = k + 1u) {
        let e = -s * (d[k] - m);
        if e > -100.0 {
            sum = sum + exp(e);
        }
    }
    return m - log(sum) / s;
}

// A colour weight's softplus (named apart from dual.wgsl's, which the
// gradient kernel concatenates with this file).
fn softplus_w(x: f32) -> f32 {
    return max(x, 0.0) + log(1.0 + exp(-abs(x)));
}

fn shape_colour(k: u32, p: vec3<f32>) -> vec3<f32> {
    let o = scene_base + k * SHAPE + 2u * PRIM + 1u;
    if u32(shapes[o]) == 0u {
        return v3(o + 1u);
    }
    // spots: frame at o + 4 (centre, rows), count at o + 16, spots from o + 17
    let q = local_point(o + 4u, p);
    var near = 3.0e38;
    for (var s = 0u; s < u32(shapes[o + 16u]); s = s + 1u) {
        near = min(near, length(q - v3(o + 17u + 3u * s)));
    }
    let w = exp(-shapes[o + 23u] * near);
    return vec3<f32>(w, w, w);
}

fn colour(p: vec3<f32>) -> vec3<f32> {
    var c = vec3<f32>(0.0);
    for (var k = 0u; k < P.shapes; k = k + 1u) {
        c = c + softplus_w(-P.sharpness * shape_dist(k, p)) * shape_colour(k, p);
    }
    return c;
}

fn shadow(p: vec3<f32>) -> f32 {
    let l = vec3<f32>(P.light_x, P.light_y, P.light_z);
    let dir = l / (1e-3 + length(l));
    var eta = 1.0;
    var t = 0.01;
    for (var k = 0u; k < 40u; k = k + 1u) {
        let h = scene_dist(p + t * dir);
        eta = min(eta, max(0.2, h / t));
        t = clamp(t + h, -200.0, 200.0);
    }
    return eta;
}

// The coefficients (a, b, c) of pixel (i, j)'s unit ray a·S + b·D + c·F.
fn ray_coeffs(i: u32, j: u32) -> vec3<f32> {
    let u = -0.1 + 0.2 * f32(j) / f32(P.width - 1u);
    let v = -0.1 + 0.2 * f32(i) / f32(P.height - 1u);
    let inv = 1.0 / sqrt(u * u + v * v + 0.01);
    return vec3<f32>(u * inv, v * inv, 0.1 * inv);
}

// Sphere tracing from t = 0.01 for P.steps steps, stopping at a fixed point.
fn march(o: vec3<f32>, r: vec3<f32>) -> f32 {
    var t = 0.01;
    for (var k = 0u; k < P.steps; k = k + 1u) {
        let next = clamp(t + scene_dist(o + t * r), 0.0, P.t_max);
        if next == t {
            break;
        }
        t = next;
    }
    return t;
}

@compute @workgroup_size(64)
fn render_frames(@builtin(global_invocation_id) id: vec3<u32>) {
    let gid = id.x + id.y * P.stride;
    let n = P.height * P.width;
    if gid >= n * P.images {
        return;
    }
    let img = gid / n;
    let pix = gid % n;
    let i = pix / P.width;
    let j = pix % P.width;
    scene_base = img * P.shapes * SHAPE;
    let cb = img * 12u;
    let o = vec3<f32>(cams[cb], cams[cb + 1u], cams[cb + 2u]);
    let fw = vec3<f32>(cams[cb + 3u], cams[cb + 4u], cams[cb + 5u]);
    let rt = vec3<f32>(cams[cb + 6u], cams[cb + 7u], cams[cb + 8u]);
    let dn = vec3<f32>(cams[cb + 9u], cams[cb + 10u], cams[cb + 11u]);
    let a = ray_coeffs(i, j);
    let r = a.x * rt + a.y * dn + a.z * fw;
    let t = march(o, r);
    let p = o + t * r;
    let zeta = t * dot(r, fw);
    var depth = 0.0;
    if zeta < P.z_max {
        depth = zeta;
    }
    let w = 1.0 - exp(-0.005 * smooth_norm(p));
    var rgb = w * vec3<f32>(0.5, 0.6, 0.7) + (1.0 - w) * colour(p);
    if P.has_light != 0u {
        rgb = rgb * shadow(p);
    }
    let base = img * 4u * n + pix;
    frames[base] = depth;
    frames[base + n] = rgb.x;
    frames[base + 2u * n] = rgb.y;
    frames[base + 3u * n] = rgb.z;
}
