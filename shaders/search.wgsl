// Search (hide-and-seek) dynamics, shared piece (src/scenario/search.rs).
//
// The host's prelude defines the preset: N_SEEK, N_HIDE, STEPS, LEN = STEPS+1,
// DT, GAIN, VMAX, RANGE, SHARP, WIDTH, HEIGHT. Needs dual.wgsl (tanh_pos,
// is_finite, nan_f32).

const PER_ROBOT: u32 = 10u;

// Start of robot r: seekers on the left edge, hiders on the right, spread in y.
fn start_pos(seeker: bool, r: u32) -> vec2<f32> {
    let n = select(N_HIDE, N_SEEK, seeker);
    let x = select(0.5 * WIDTH - 0.2, -0.5 * WIDTH + 0.2, seeker);
    if (n == 1u) {
        return vec2<f32>(x, 0.0);
    }
    let y0 = -0.5 * HEIGHT + 0.2;
    let y1 = 0.5 * HEIGHT - 0.2;
    return vec2<f32>(x, y0 + (y1 - y0) * f32(r) / f32(n - 1u));
}

// Bernstein weights of the degree-4 Bezier curve at s = k / STEPS.
fn bernstein(k: u32) -> array<f32, 5> {
    let s = f32(k) / f32(STEPS);
    let u = 1.0 - s;
    return array<f32, 5>(u * u * u * u, 4.0 * u * u * u * s, 6.0 * u * u * s * s,
        4.0 * u * s * s * s, s * s * s * s);
}

// Point of the path reference x(s_k) from a robot's 10 parameters.
fn bezier_target(w: array<f32, 5>, c: array<f32, 10>) -> vec2<f32> {
    var x = vec2<f32>(0.0, 0.0);
    for (var j = 0u; j < 5u; j++) {
        x += w[j] * vec2<f32>(c[2u * j], c[2u * j + 1u]);
    }
    return x;
}

// One step of the saturated single integrator p <- p + dt v_sat.
fn robot_step(p: vec2<f32>, goal: vec2<f32>) -> vec2<f32> {
    let v = GAIN * (goal - p);
    let n = sqrt(dot(v, v) + 1e-6);
    let scale = VMAX * tanh_pos(n / VMAX) / n;
    return p + DT * v * scale;
}
