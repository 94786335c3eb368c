//! A synthetic graph with the size and connectivity of the reference specimen's (30×30 mm,
//! ~1 200 grains): a structured triangulation of the box, triangles grouped into grains by
//! nearest jittered seed, the border triangles of a random subset of grain pairs turned into VPs.
//! Faces then follow from shared edges: VP–VP → T2T, same grain → internal, two grains →
//! contact, grain–VP → exchange; one S2S channel per touching grain pair joins a VP next to
//! each side of the contact. The geometry is real (areas, edge lengths, centroid distances),
//! so limits and costs are representative; only the shapes are not a packing of discs.

use std::collections::BTreeMap;

use super::{centroid, distance, distance_to_line, hash_unit, triangle_area, Point};
use crate::graph::{ChannelKind, SolidFaceKind, ThermalGraph};
use crate::properties::{FluidMaterial, ROCK_CONDUCTIVITY, ROCK_RHO_CP};

/// Size parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpecimenSpec {
    /// Box side \[m\].
    pub side: f64,
    /// Grid squares per side (2 triangles each).
    pub grid: usize,
    /// Grains per side (seeds on a jittered `n × n` grid).
    pub grains_per_side: usize,
    /// Probability that the border between two touching grains is open pore space.
    pub pore_probability: f64,
    /// S2S aperture \[m\] (Eq. 8 at 20 MPa gives ≈ 8.8e-9 m).
    pub s2s_aperture: f64,
    /// Out-of-plane thickness \[m\] (`2·R_max` = 2.6 mm for d ≤ 1.3 mm).
    pub thickness: f64,
}

impl SpecimenSpec {
    /// The reference specimen's size: 30 mm, 95×95×2 = 18 050 triangles, 35×35 = 1 225 grains.
    pub fn reference() -> Self {
        Self {
            side: 0.03,
            grid: 95,
            grains_per_side: 35,
            pore_probability: 0.7,
            s2s_aperture: 8.8e-9,
            thickness: 2.6e-3,
        }
    }
}

/// The graph and the geometry behind it.
#[derive(Debug, Clone)]
pub struct SyntheticSpecimen {
    /// The thermal graph.
    pub graph: ThermalGraph,
    /// Centroid of each VP.
    pub fluid_centroid: Vec<Point>,
    /// Area of each VP \[m²\].
    pub fluid_area: Vec<f64>,
    /// Centroid of each solid cell.
    pub solid_centroid: Vec<Point>,
}

/// Build the synthetic specimen.
pub fn synthetic_specimen(spec: &SpecimenSpec) -> SyntheticSpecimen {
    let n = spec.grid;
    let h = spec.side / n as f64;
    let ng_side = spec.grains_per_side;
    let gs = spec.side / ng_side as f64;
    let seeds: Vec<Point> = (0..ng_side * ng_side)
        .map(|k| {
            let (i, j) = (k % ng_side, k / ng_side);
            let jx = 0.6 * (hash_unit(2 * k as u64) - 0.5);
            let jy = 0.6 * (hash_unit(2 * k as u64 + 1) - 0.5);
            [(i as f64 + 0.5 + jx) * gs, (j as f64 + 0.5 + jy) * gs]
        })
        .collect();
    // Triangles: square (i, j) split along alternating diagonals; vertices in CCW order.
    let vtx = |i: usize, j: usize| -> Point { [i as f64 * h, j as f64 * h] };
    let mut tris: Vec<[Point; 3]> = Vec::with_capacity(2 * n * n);
    for j in 0..n {
        for i in 0..n {
            let (p00, p10, p01, p11) = (vtx(i, j), vtx(i + 1, j), vtx(i, j + 1), vtx(i + 1, j + 1));
            if (i + j) % 2 == 0 {
                tris.push([p00, p10, p11]);
                tris.push([p00, p11, p01]);
            } else {
                tris.push([p00, p10, p01]);
                tris.push([p10, p11, p01]);
            }
        }
    }
    // Grain of each triangle: nearest seed (search the 5×5 seed block around it).
    let grain: Vec<usize> = tris
        .iter()
        .map(|t| {
            let c = centroid(t[0], t[1], t[2]);
            let (ci, cj) = ((c[0] / gs) as isize, (c[1] / gs) as isize);
            let mut best = (f64::INFINITY, 0);
            for dj in -2..=2 {
                for di in -2..=2 {
                    let (i, j) = (ci + di, cj + dj);
                    if i < 0 || j < 0 || i >= ng_side as isize || j >= ng_side as isize {
                        continue;
                    }
                    let k = j as usize * ng_side + i as usize;
                    let d = distance(c, seeds[k]);
                    if d < best.0 {
                        best = (d, k);
                    }
                }
            }
            best.1
        })
        .collect();
    // Edges: key = sorted vertex pair (grid coordinates) → the triangles sharing it.
    let key = |p: Point| ((p[0] / h).round() as i64, (p[1] / h).round() as i64);
    type Edge = ((i64, i64), (i64, i64));
    let mut edges: BTreeMap<Edge, Vec<usize>> = BTreeMap::new();
    for (t, tri) in tris.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (key(tri[e]), key(tri[(e + 1) % 3]));
            edges
                .entry(if a < b { (a, b) } else { (b, a) })
                .or_default()
                .push(t);
        }
    }
    let interior: Vec<(usize, usize, Point, Point)> = edges
        .iter()
        .filter(|(_, ts)| ts.len() == 2)
        .map(|(&(a, b), ts)| {
            let p = [a.0 as f64 * h, a.1 as f64 * h];
            let q = [b.0 as f64 * h, b.1 as f64 * h];
            (ts[0], ts[1], p, q)
        })
        .collect();
    // VPs: the border between two grains is open pore space (both sides' border triangles become
    // VPs) with probability `pore_probability` per grain pair, a contact otherwise; so pores are
    // connected strips along grain boundaries and contacts separate them, as in a packing.
    let open = |g1: usize, g2: usize| {
        let (lo, hi) = (g1.min(g2) as u64, g1.max(g2) as u64);
        hash_unit(1_000_003 + lo * 1_000_033 + hi) < spec.pore_probability
    };
    let mut is_fluid = vec![false; tris.len()];
    for &(a, b, _, _) in &interior {
        if grain[a] != grain[b] && open(grain[a], grain[b]) {
            is_fluid[a] = true;
            is_fluid[b] = true;
        }
    }
    let mut index = vec![0u32; tris.len()];
    let (mut nf, mut ns) = (0u32, 0u32);
    for t in 0..tris.len() {
        if is_fluid[t] {
            index[t] = nf;
            nf += 1;
        } else {
            index[t] = ns;
            ns += 1;
        }
    }
    // Renumber grains densely over the grains that kept a solid cell.
    let mut grain_id = vec![u32::MAX; seeds.len()];
    let mut n_grains = 0u32;
    for t in 0..tris.len() {
        if !is_fluid[t] && grain_id[grain[t]] == u32::MAX {
            grain_id[grain[t]] = n_grains;
            n_grains += 1;
        }
    }

    let mut g = ThermalGraph::empty(spec.thickness, 273.15, FluidMaterial::table1());
    g.n_fluid = nf as usize;
    g.n_grains = n_grains as usize;
    let cent: Vec<Point> = tris.iter().map(|t| centroid(t[0], t[1], t[2])).collect();
    let mut out = SyntheticSpecimen {
        graph: g,
        fluid_centroid: Vec::new(),
        fluid_area: Vec::new(),
        solid_centroid: Vec::new(),
    };
    let g = &mut out.graph;
    for (t, tri) in tris.iter().enumerate() {
        let area = triangle_area(tri[0], tri[1], tri[2]);
        if is_fluid[t] {
            out.fluid_centroid.push(cent[t]);
            out.fluid_area.push(area);
        } else {
            out.solid_centroid.push(cent[t]);
            g.solid.area.push(area);
            g.solid.rho_cp.push(ROCK_RHO_CP);
            g.solid.conductivity.push(ROCK_CONDUCTIVITY);
            g.solid.grain.push(grain_id[grain[t]]);
        }
    }
    // A VP next to each solid cell (first found), for the S2S channels.
    let mut fluid_neighbour = vec![u32::MAX; tris.len()];
    for &(a, b, _, _) in &interior {
        if is_fluid[a] && !is_fluid[b] {
            fluid_neighbour[b] = index[a];
        }
        if is_fluid[b] && !is_fluid[a] {
            fluid_neighbour[a] = index[b];
        }
    }
    // Fallback: the first VP found next to any cell of each grain.
    let mut grain_vp = vec![u32::MAX; seeds.len()];
    for t in 0..tris.len() {
        if !is_fluid[t] && fluid_neighbour[t] != u32::MAX && grain_vp[grain[t]] == u32::MAX {
            grain_vp[grain[t]] = fluid_neighbour[t];
        }
    }
    let vp_of = |t: usize| {
        if fluid_neighbour[t] != u32::MAX {
            fluid_neighbour[t]
        } else {
            grain_vp[grain[t]]
        }
    };
    let mut s2s: BTreeMap<(u32, u32), (u32, u32, f64)> = BTreeMap::new();
    for &(a, b, p, q) in &interior {
        let len = distance(p, q);
        let (da, db) = (
            distance_to_line(cent[a], p, q),
            distance_to_line(cent[b], p, q),
        );
        match (is_fluid[a], is_fluid[b]) {
            (true, true) => {
                g.channels.a.push(index[a]);
                g.channels.b.push(index[b]);
                g.channels.width.push(len);
                g.channels.length.push(distance(cent[a], cent[b]));
                g.channels.kind.push(ChannelKind::T2T);
            }
            (false, false) => {
                let contact = grain[a] != grain[b];
                g.solid_faces.a.push(index[a]);
                g.solid_faces.b.push(index[b]);
                g.solid_faces.length.push(len);
                g.solid_faces.dist_a.push(da);
                g.solid_faces.dist_b.push(db);
                g.solid_faces.kind.push(if contact {
                    SolidFaceKind::Contact
                } else {
                    SolidFaceKind::Internal
                });
                let (fa, fb) = (vp_of(a), vp_of(b));
                if contact && fa != u32::MAX && fb != u32::MAX && fa != fb {
                    let (ga, gb) = (grain_id[grain[a]], grain_id[grain[b]]);
                    let pair = if ga < gb { (ga, gb) } else { (gb, ga) };
                    s2s.entry(pair).or_insert((fa, fb, len));
                }
            }
            (sf, _) => {
                let (s, f, ds, df) = if sf { (b, a, db, da) } else { (a, b, da, db) };
                g.exchange.solid.push(index[s]);
                g.exchange.fluid.push(index[f]);
                g.exchange.length.push(len);
                g.exchange.dist_solid.push(ds);
                g.exchange.dist_fluid.push(df);
            }
        }
    }
    for (_, (fa, fb, len)) in s2s {
        g.channels.a.push(fa);
        g.channels.b.push(fb);
        g.channels.width.push(spec.s2s_aperture);
        g.channels.length.push(len);
        g.channels.kind.push(ChannelKind::S2S);
    }
    out
}
