//! Iterative refinement of a steady single-phase solution (flow's direct solve) so that the
//! mass balance of the steady state holds to round-off.
//!
//! Why: the pore network mixes T2T conductances (h ≈ 1e-6 m) with S2S conductances of closed
//! contacts (h ≈ 1e-8 m), six orders in h and eighteen in h³; a direct Cholesky solve of that
//! Laplacian leaves a residual of ~1e-5 of the through-flow in the per-VP balances. The floor is
//! not the solver but the representation: a VP pressure of 15 MPa carries an f64 round-off of
//! ~2e-9 Pa, and a wide T2T channel or wall link (C ≈ 1e-12 m³/(Pa·s)) turns that into a flow of
//! ~1e-5 of the through-flow. So the pressures are refined as double-double numbers (`hi + lo`;
//! differences of nearby `hi` are exact by Sterbenz' lemma), the residual is computed from them
//! in a fixed order, and the correction comes from Jacobi-preconditioned conjugate gradients
//! (the diagonal removes the conductance scale). The flows are then evaluated from the
//! double-double pressures, and the balance holds to ~1e-12.

use flow::{Network, SteadyFlow};

/// Conductance `h³·t/(12·μ·L)` as in flow's Eq. 10 (the network caches `t/L`).
fn conductance(h: f64, t_over_l: f64, mu: f64) -> f64 {
    h * h * h / (12.0 * mu) * t_over_l
}

/// Refines `s` (from `flow::steady_single_phase(net, mu)`) in place and recomputes its channel,
/// link and reservoir flows. Returns the final relative residual `‖r‖₁ / Σ|link flow|`.
pub fn refine_steady(net: &Network, mu: f64, s: &mut SteadyFlow) -> f64 {
    let n = net.n_vp();
    let t = net.thickness();
    let (a, b, h, len) = (net.vp_a(), net.vp_b(), net.apertures(), net.lengths());
    let cc: Vec<f64> = (0..a.len())
        .map(|c| conductance(h[c], t / len[c], mu))
        .collect();
    let (lv, lr) = (net.link_vp(), net.link_reservoir());
    let cl: Vec<f64> = (0..lv.len())
        .map(|l| conductance(net.link_apertures()[l], t / net.link_lengths()[l], mu))
        .collect();
    let active = |i: usize| s.connected[i];
    let mut diag = vec![0.0; n];
    for c in 0..a.len() {
        let (i, j) = (a[c] as usize, b[c] as usize);
        if active(i) && active(j) && i != j {
            diag[i] += cc[c];
            diag[j] += cc[c];
        }
    }
    for l in 0..lv.len() {
        let i = lv[l] as usize;
        if active(i) {
            diag[i] += cl[l];
        }
    }
    // A·x for the Laplacian with Dirichlet links (x on connected VPs only).
    let apply = |x: &[f64], y: &mut [f64]| {
        for i in 0..n {
            y[i] = diag[i] * x[i];
        }
        for c in 0..a.len() {
            let (i, j) = (a[c] as usize, b[c] as usize);
            if active(i) && active(j) && i != j {
                y[i] -= cc[c] * x[j];
                y[j] -= cc[c] * x[i];
            }
        }
    };
    // Pressure differences of double-double pressures.
    let diff = |hi: &[f64], lo: &[f64], i: usize, j: usize| (hi[i] - hi[j]) + (lo[i] - lo[j]);
    let from_res = |hi: &[f64], lo: &[f64], pr: f64, i: usize| (pr - hi[i]) - lo[i];
    // Residual r = (net inflow into each VP) for the current pressures.
    let residual = |hi: &[f64], lo: &[f64], r: &mut [f64]| -> (f64, f64) {
        r.iter_mut().for_each(|v| *v = 0.0);
        for c in 0..a.len() {
            let (i, j) = (a[c] as usize, b[c] as usize);
            if active(i) && active(j) && i != j {
                let q = cc[c] * diff(hi, lo, i, j);
                r[i] -= q;
                r[j] += q;
            }
        }
        let mut scale = 0.0;
        for l in 0..lv.len() {
            let i = lv[l] as usize;
            if active(i) {
                let q = cl[l] * from_res(hi, lo, net.reservoirs()[lr[l] as usize].pressure, i);
                r[i] += q;
                scale += q.abs();
            }
        }
        for i in 0..n {
            if !active(i) {
                r[i] = 0.0;
            }
        }
        (r.iter().map(|v| v.abs()).sum(), scale)
    };
    let mut r = vec![0.0; n];
    let mut rel = 0.0;
    let mut lo = vec![0.0; n];
    for _outer in 0..8 {
        let (norm, scale) = residual(&s.pressure, &lo, &mut r);
        rel = if scale > 0.0 { norm / scale } else { 0.0 };
        if rel < 1e-13 {
            break;
        }
        // Jacobi-PCG on A·δ = r.
        let mut x = vec![0.0; n];
        let mut res = r.clone();
        let inv: Vec<f64> = diag
            .iter()
            .map(|&d| if d > 0.0 { 1.0 / d } else { 0.0 })
            .collect();
        let mut z: Vec<f64> = res.iter().zip(&inv).map(|(r, m)| r * m).collect();
        let mut p = z.clone();
        let mut rz: f64 = res.iter().zip(&z).map(|(a, b)| a * b).sum();
        let rz0 = rz;
        let mut ap = vec![0.0; n];
        for _ in 0..20 * n.max(10) {
            if rz <= rz0 * 1e-30 || rz == 0.0 {
                break;
            }
            apply(&p, &mut ap);
            let pap: f64 = p.iter().zip(&ap).map(|(a, b)| a * b).sum();
            if pap <= 0.0 {
                break;
            }
            let alpha = rz / pap;
            for i in 0..n {
                x[i] += alpha * p[i];
                res[i] -= alpha * ap[i];
                z[i] = res[i] * inv[i];
            }
            let rz_new: f64 = res.iter().zip(&z).map(|(a, b)| a * b).sum();
            let beta = rz_new / rz;
            rz = rz_new;
            for i in 0..n {
                p[i] = z[i] + beta * p[i];
            }
        }
        for i in 0..n {
            if active(i) {
                // Fast two-sum: |hi| ≥ |lo + x|, so hi + lo is kept to ~2⁻¹⁰⁶ relative.
                let l = lo[i] + x[i];
                let h = s.pressure[i] + l;
                lo[i] = l - (h - s.pressure[i]);
                s.pressure[i] = h;
            }
        }
    }
    let hi = &s.pressure;
    // Recompute the flows from the refined pressures (same formulas as flow::steady).
    for c in 0..a.len() {
        let (i, j) = (a[c] as usize, b[c] as usize);
        s.channel_flow[c] = if active(i) {
            cc[c] * diff(hi, &lo, i, j)
        } else {
            0.0
        };
    }
    s.reservoir_outflow.iter_mut().for_each(|v| *v = 0.0);
    for l in 0..lv.len() {
        let i = lv[l] as usize;
        let q = if active(i) {
            cl[l] * from_res(hi, &lo, net.reservoirs()[lr[l] as usize].pressure, i)
        } else {
            0.0
        };
        s.link_flow[l] = q;
        s.reservoir_outflow[lr[l] as usize] += q;
    }
    rel
}
