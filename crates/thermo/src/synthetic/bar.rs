//! A bonded granular bar (the paper's validation, Section 3.3.2): a row of equal overlapping discs
//! clipped by their radical lines (here the mid-planes between centres), each meshed as a fan of
//! triangles from its centre, bonded by contact-line faces; a fixed temperature on the left
//! end's clipping chord, adiabatic elsewhere.
//!
//! The discrete bar is periodic with period `s` (centre spacing): its effective 1D diffusivity
//! follows from the geometry without fitting, `D = s² / (R_p · C_grain)`, with `C_grain` the heat
//! capacity of one clipped disc and `R_p` the thermal resistance of one period (contact face in
//! series with the two half-ring paths of the fan, in parallel). [`GranularBar::diffusivity`]
//! computes it from the same faces the solver uses.

use std::f64::consts::PI;

use super::{centroid, distance_to_line, triangle_area, Point};
use crate::graph::{CellSide, SolidFaceKind, ThermalGraph};
use crate::properties::FluidMaterial;

/// Geometry and material of the bar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarSpec {
    /// Number of grains (discs) along the bar.
    pub n_grains: usize,
    /// Disc radius \[m\].
    pub radius: f64,
    /// Centre spacing `s < 2R` \[m\]; the overlap is `2R − s`.
    pub spacing: f64,
    /// Triangles per arc (two arcs per disc, plus two chord triangles).
    pub n_arc: usize,
    /// Out-of-plane thickness \[m\].
    pub thickness: f64,
    /// `ρ_s c_p,s` [J/(m³·K)].
    pub rho_cp: f64,
    /// `λ_s` [W/(m·K)].
    pub conductivity: f64,
    /// Reference temperature of the energy \[K\].
    pub t_ref: f64,
    /// Temperature held at the left end \[K\].
    pub t_left: f64,
}

/// The bar's graph and its 1D description.
#[derive(Debug, Clone)]
pub struct GranularBar {
    /// The thermal graph (solid cells only).
    pub graph: ThermalGraph,
    /// x of each disc centre \[m\]; the bar spans `0 ≤ x ≤ length`.
    pub centre_x: Vec<f64>,
    /// Bar length `n_grains · s` \[m\].
    pub length: f64,
    /// Thermal resistance of one period [K/W].
    pub period_resistance: f64,
    /// Heat capacity of one grain [J/K].
    pub grain_capacity: f64,
    /// Effective diffusivity `s²/(R_p C_grain)` \[m²/s\].
    pub diffusivity: f64,
    /// Cells per grain.
    pub cells_per_grain: usize,
}

/// Build the bar.
pub fn granular_bar(spec: &BarSpec) -> GranularBar {
    let (r, s, m) = (spec.radius, spec.spacing, spec.n_arc.max(1));
    let t = spec.thickness;
    let phi = (0.5 * s / r).acos();
    let arc = (PI - 2.0 * phi) / m as f64;
    // Ring of boundary edges (angle pairs): right chord, upper arc, left chord, lower arc.
    let mut ring: Vec<(f64, f64)> = vec![(-phi, phi)];
    ring.extend((0..m).map(|k| (phi + k as f64 * arc, phi + (k + 1) as f64 * arc)));
    ring.push((PI - phi, PI + phi));
    ring.extend((0..m).map(|k| (PI + phi + k as f64 * arc, PI + phi + (k + 1) as f64 * arc)));
    let per = ring.len();
    let right = 0;
    let left = m + 1;

    let mut g = ThermalGraph::empty(t, spec.t_ref, FluidMaterial::table1());
    g.n_grains = spec.n_grains;
    let mut centre_x = Vec::with_capacity(spec.n_grains);
    let mut cents: Vec<Point> = Vec::new();
    for i in 0..spec.n_grains {
        let c: Point = [(i as f64 + 0.5) * s, 0.0];
        centre_x.push(c[0]);
        let v = |a: f64| -> Point { [c[0] + r * a.cos(), c[1] + r * a.sin()] };
        for &(a0, a1) in &ring {
            let (p, q) = (v(a0), v(a1));
            g.solid.area.push(triangle_area(c, p, q));
            g.solid.rho_cp.push(spec.rho_cp);
            g.solid.conductivity.push(spec.conductivity);
            g.solid.grain.push(i as u32);
            cents.push(centroid(c, p, q));
        }
        // Internal faces: radial edges between consecutive ring cells (cyclic).
        let base = i * per;
        for k in 0..per {
            let (a, b) = (base + k, base + (k + 1) % per);
            let vert = v(ring[k].1);
            g.solid_faces.a.push(a as u32);
            g.solid_faces.b.push(b as u32);
            g.solid_faces.length.push(r);
            g.solid_faces
                .dist_a
                .push(distance_to_line(cents[a], c, vert));
            g.solid_faces
                .dist_b
                .push(distance_to_line(cents[b], c, vert));
            g.solid_faces.kind.push(SolidFaceKind::Internal);
        }
    }
    let chord = 2.0 * r * phi.sin();
    // Contact faces: right chord of grain i against the left chord of grain i+1, on x = (i+1)s.
    for i in 0..spec.n_grains.saturating_sub(1) {
        let (a, b) = (i * per + right, (i + 1) * per + left);
        let x = (i + 1) as f64 * s;
        let (p, q) = ([x, -1.0], [x, 1.0]);
        g.solid_faces.a.push(a as u32);
        g.solid_faces.b.push(b as u32);
        g.solid_faces.length.push(chord);
        g.solid_faces.dist_a.push(distance_to_line(cents[a], p, q));
        g.solid_faces.dist_b.push(distance_to_line(cents[b], p, q));
        g.solid_faces.kind.push(SolidFaceKind::Contact);
    }
    // Fixed temperature on the left end's chord (x = 0).
    if spec.n_grains > 0 {
        g.dirichlet.side.push(CellSide::Solid);
        g.dirichlet.cell.push(left as u32);
        g.dirichlet.length.push(chord);
        g.dirichlet
            .dist
            .push(distance_to_line(cents[left], [0.0, -1.0], [0.0, 1.0]));
        g.dirichlet.temperature.push(spec.t_left);
    }

    // Effective 1D description from the first grain's faces (all grains are identical).
    let lam = spec.conductivity;
    let face_r = |k: usize| {
        let f = &g.solid_faces;
        (f.dist_a[k] + f.dist_b[k]) / (lam * f.length[k] * t)
    };
    // Ring faces 0..left are the upper path (right chord → left chord), left..per the lower one.
    let upper: f64 = (0..left).map(face_r).sum();
    let lower: f64 = (left..per).map(face_r).sum();
    let ring_r = 1.0 / (1.0 / upper + 1.0 / lower);
    // Grain 0 (centre x = s/2) has its right chord on x = s.
    let d_chord = distance_to_line(cents[right], [s, -1.0], [s, 1.0]);
    let contact_r = 2.0 * d_chord / (lam * chord * t);
    let period_resistance = contact_r + ring_r;
    let grain_capacity: f64 = g.solid.area[..per].iter().sum::<f64>() * t * spec.rho_cp;
    GranularBar {
        graph: g,
        centre_x,
        length: spec.n_grains as f64 * s,
        period_resistance,
        grain_capacity,
        diffusivity: s * s / (period_resistance * grain_capacity),
        cells_per_grain: per,
    }
}

/// Analytical solution of `∂T/∂t = D ∂²T/∂x²` on `0 < x < ℓ`, `T(0,t) = t_left`, `∂T/∂x(ℓ) = 0`,
/// `T(x,0) = t_init`: `T = t_left + (t_init − t_left)·Σ_n 4/((2n+1)π)·sin(k_n x)·exp(−k_n² D t)`,
/// `k_n = (2n+1)π/(2ℓ)`. Terms are summed until they drop below 1e-16 (or 100 000 terms).
pub fn analytical_temperature(
    x: f64,
    time: f64,
    length: f64,
    diffusivity: f64,
    t_init: f64,
    t_left: f64,
) -> f64 {
    let mut sum = 0.0;
    for n in 0..100_000 {
        let odd = (2 * n + 1) as f64;
        let k = odd * PI / (2.0 * length);
        let decay = (-k * k * diffusivity * time).exp();
        let term = 4.0 / (odd * PI) * (k * x).sin() * decay;
        sum += term;
        if 4.0 / (odd * PI) * decay < 1e-16 {
            break;
        }
    }
    t_left + (t_init - t_left) * sum
}
