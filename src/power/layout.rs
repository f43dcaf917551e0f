//! A deterministic force-directed layout of a network (Fruchterman–Reingold).
//!
//! MATPOWER files carry no coordinates, so `failmode plot` draws the network
//! where this layout puts it (as in the thesis's Fig. 5.12): start positions from
//! a fixed Philox stream, a fixed number of iterations with a cooling
//! schedule, no dependence on threads or time, so the same network always
//! looks the same. Positions are scaled into the unit square.

use crate::rng::Philox;

/// The RNG seed of the layout's start positions.
pub const LAYOUT_SEED: u64 = 0x05EE_DF12;

/// Positions (x, y) in [0, 1]² of `n` nodes joined by `edges`.
pub fn force_directed(n: usize, edges: &[(usize, usize)], iterations: usize) -> Vec<[f64; 2]> {
    if n == 0 {
        return Vec::new();
    }
    let rng = Philox::new(LAYOUT_SEED, n as u32, edges.len() as u32, 0);
    let mut u = vec![0.0; 2 * n];
    rng.uniforms(&mut u);
    let mut p: Vec<[f64; 2]> = (0..n).map(|i| [u[2 * i], u[2 * i + 1]]).collect();
    let k = (1.0 / n as f64).sqrt();
    let mut temp = 0.1;
    let cool = temp / (iterations.max(1) as f64 + 1.0);
    let mut disp = vec![[0.0f64; 2]; n];
    for _ in 0..iterations {
        disp.iter_mut().for_each(|d| *d = [0.0, 0.0]);
        for i in 0..n {
            for j in i + 1..n {
                let dx = p[i][0] - p[j][0];
                let dy = p[i][1] - p[j][1];
                let d2 = (dx * dx + dy * dy).max(1e-9);
                let f = k * k / d2; // repulsion k²/d, along the unit vector (d/d²)
                disp[i][0] += dx * f;
                disp[i][1] += dy * f;
                disp[j][0] -= dx * f;
                disp[j][1] -= dy * f;
            }
        }
        for &(a, b) in edges {
            if a == b {
                continue;
            }
            let dx = p[a][0] - p[b][0];
            let dy = p[a][1] - p[b][1];
            let d = (dx * dx + dy * dy).sqrt().max(1e-9);
            let f = d / k; // attraction d²/k along the unit vector
            disp[a][0] -= dx * f;
            disp[a][1] -= dy * f;
            disp[b][0] += dx * f;
            disp[b][1] += dy * f;
        }
        for i in 0..n {
            let l = (disp[i][0].powi(2) + disp[i][1].powi(2)).sqrt();
            if l > 0.0 {
                let s = l.min(temp) / l;
                p[i][0] += disp[i][0] * s;
                p[i][1] += disp[i][1] * s;
            }
        }
        temp -= cool;
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for q in &p {
        x0 = x0.min(q[0]);
        x1 = x1.max(q[0]);
        y0 = y0.min(q[1]);
        y1 = y1.max(q[1]);
    }
    // Scale by the larger extent and centre the smaller one.
    let s = (x1 - x0).max(y1 - y0).max(1e-12);
    let (ox, oy) = ((1.0 - (x1 - x0) / s) / 2.0, (1.0 - (y1 - y0) / s) / 2.0);
    p.iter()
        .map(|q| [ox + (q[0] - x0) / s, oy + (q[1] - y0) / s])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_deterministic_and_separates_nodes() {
        // A ring of 8 nodes with one chord.
        let mut e: Vec<(usize, usize)> = (0..8).map(|i| (i, (i + 1) % 8)).collect();
        e.push((0, 4));
        let a = force_directed(8, &e, 300);
        let b = force_directed(8, &e, 300);
        assert_eq!(a, b);
        let mut min_d = f64::MAX;
        for i in 0..8 {
            assert!((0.0..=1.0).contains(&a[i][0]) && (0.0..=1.0).contains(&a[i][1]));
            for j in i + 1..8 {
                let d = ((a[i][0] - a[j][0]).powi(2) + (a[i][1] - a[j][1]).powi(2)).sqrt();
                min_d = min_d.min(d);
            }
        }
        // Repulsion keeps nodes apart: no two closer than a tenth of the drawing.
        assert!(min_d > 0.1, "closest pair at {min_d}");
    }
}
