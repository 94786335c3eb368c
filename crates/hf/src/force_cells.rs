//! Force cells: the pressures the grains feel, averaged over clusters of VPs so no cell is a
//! stiffer fluid spring than the DEM step can integrate.
//!
//! Why: the triangulation leaves sliver VPs (areas down to ~1e-11 m², a thousandth of a typical
//! VP). The explicit coupling makes each VP a spring of stiffness `k ≈ K·(e·t)²/V` on the grains
//! around it (`K` the liquid bulk modulus, `e` its longest edge, `t` the thickness); a sliver's
//! `k` exceeds `m/dt²` and the grain–sliver oscillation grows within tens of steps (measured:
//! a 1.4e-14 m³ sliver went 15 MPa → 1.5 GPa → vapour → covolume in 23 steps at dt = 1e-8 s).
//! Each VP below its stability volume is merged with the T2T neighbour it shares the longest
//! edge with until the cluster is large enough; the force on the grains then uses the cluster's
//! volume-weighted mean pressure, so the cluster acts as one spring `K·(e·t)²/ΣV`. The flow
//! still sees every VP (masses, fluxes and the mass balance are untouched); within a pore the
//! VP pressures differ by little, so the work mismatch `Σ (P_p − P̄)·dV_p` stays small
//! (docs/coupling.md, "Force cells").

use porenet::Mesh;

/// Safety factor on the spring stability: a cell's `k·dt²/m_min` is kept below this.
const SPRING_SAFETY: f64 = 0.1;
/// Clusters reach at least this fraction of the median VP volume.
const MEDIAN_FRACTION: f64 = 0.05;

/// VP → cluster map for the fluid forces, rebuilt with the mesh.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ForceCells {
    /// Cluster of each VP (the index of its representative VP).
    cell: Vec<u32>,
    /// Whether any VP is clustered (else the pressures pass through unchanged).
    merged: bool,
    /// VPs in the cluster of each representative (0 for non-representatives).
    size: Vec<u32>,
}

impl ForceCells {
    /// No clusters: every VP is its own cell (`network.sliver_clusters = false`).
    pub fn none(n_vp: usize) -> Self {
        ForceCells {
            cell: (0..n_vp as u32).collect(),
            merged: false,
            size: vec![1; n_vp],
        }
    }

    /// Clusters for `mesh`: a VP whose cluster volume is below `K·(e·t)²·dt²/(s·m_min)`
    /// (`bulk_modulus` K \[Pa\], `dt` \[s\], `m_min` the lightest grain \[kg\], `s` =
    /// `SPRING_SAFETY`) joins the neighbour across its longest shared T2T edge, smallest VPs
    /// first (ties by index: deterministic).
    pub fn new(mesh: &Mesh, bulk_modulus: f64, dt: f64, m_min: f64) -> Self {
        let n = mesh.n_vp();
        let t = mesh.params.thickness;
        let c = bulk_modulus * dt * dt / (SPRING_SAFETY * m_min);
        // A floor at a fraction of the median VP: the edge estimate misses the leverage of a
        // triple point where two radical lines meet at a shallow angle.
        let floor = {
            let mut v = mesh.vp_volume.clone();
            v.sort_by(f64::total_cmp);
            MEDIAN_FRACTION * v.get(n / 2).copied().unwrap_or(0.0)
        };
        // Stability volume of each VP from its longest triangle edge.
        let v_min: Vec<f64> = mesh
            .vp_tri
            .iter()
            .map(|tri| {
                let e = (0..3)
                    .map(|k| mesh.seg_length(tri[k], tri[(k + 1) % 3]))
                    .fold(0.0, f64::max);
                (c * (e * t) * (e * t)).max(floor)
            })
            .collect();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        let mut vol: Vec<f64> = mesh.vp_volume.clone();
        fn find(parent: &mut [u32], mut i: u32) -> u32 {
            while parent[i as usize] != i {
                let g = parent[parent[i as usize] as usize];
                parent[i as usize] = g;
                i = g;
            }
            i
        }
        // T2T neighbours with the shared edge length, per VP.
        let t2t = &mesh.t2t;
        let mut nb: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
        for k in 0..t2t.vp_a.len() {
            let (a, b) = (t2t.vp_a[k], t2t.vp_b[k]);
            nb[a as usize].push((b, t2t.edge[k]));
            nb[b as usize].push((a, t2t.edge[k]));
        }
        let s2s = &mesh.s2s;
        let mut s2s_nb: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
        for k in 0..s2s.vp_a.len() {
            let (a, b) = (s2s.vp_a[k], s2s.vp_b[k]);
            if a != porenet::NONE && b != porenet::NONE && a != b {
                s2s_nb[a as usize].push((b, 0.0));
                s2s_nb[b as usize].push((a, 0.0));
            }
        }
        let touch = crate::vp_touch::VpTouch::new(mesh);
        let mut order: Vec<u32> = (0..n as u32).collect();
        order.sort_by(|&a, &b| {
            mesh.vp_volume[a as usize]
                .total_cmp(&mesh.vp_volume[b as usize])
                .then(a.cmp(&b))
        });
        let mut merged = false;
        for &p in &order {
            let mut r = find(&mut parent, p);
            // Already stable (most VPs): the loop below would stop before its first merge, so
            // its candidate lists are not built (they were 5 % of a fractured step).
            if vol[r as usize] >= v_min[p as usize] {
                continue;
            }
            // Grow p's cluster across p's own longest edges until it is stable.
            let mut cand = nb[p as usize].clone();
            cand.sort_by(|x, y| y.1.total_cmp(&x.1).then(x.0.cmp(&y.0)));
            // Then across its contacts (a pocket at a triple junction has no T2T face), the
            // largest neighbour first.
            let mut across = s2s_nb[p as usize].clone();
            across.sort_by(|x, y| {
                mesh.vp_volume[y.0 as usize]
                    .total_cmp(&mesh.vp_volume[x.0 as usize])
                    .then(x.0.cmp(&y.0))
            });
            cand.extend(across);
            // Last, the VPs it shares a mesh vertex with (a sliver under a grain lifted off the
            // slot has no channel at all).
            cand.extend(touch.of(mesh, p as usize).into_iter().map(|q| (q, 0.0)));
            for (q, _) in cand {
                if vol[r as usize] >= v_min[p as usize] {
                    break;
                }
                let s = find(&mut parent, q);
                if s == r {
                    continue;
                }
                let (keep, drop) = if r < s { (r, s) } else { (s, r) };
                parent[drop as usize] = keep;
                vol[keep as usize] += vol[drop as usize];
                r = keep;
                merged = true;
            }
        }
        let cell: Vec<u32> = (0..n as u32).map(|i| find(&mut parent, i)).collect();
        let mut size = vec![0u32; n];
        for &c in &cell {
            size[c as usize] += 1;
        }
        ForceCells { cell, merged, size }
    }

    /// Number of clusters (VPs when nothing is merged).
    pub fn n_cells(&self) -> usize {
        self.cell
            .iter()
            .enumerate()
            .filter(|&(i, &c)| c as usize == i)
            .count()
    }

    /// Spreads each cluster's total fluid-volume change (`change`, \[m³\], the virtual-work
    /// shares of [`porenet::VirtualWork::volume_change`]) over its VPs in proportion to their
    /// mesh volumes `mesh_volume` \[m³\]. A sliver that owns a contact end would otherwise take a
    /// whole film's change (comparable to a normal VP) and its fluid volume could reach zero;
    /// the cluster totals, hence the forces and the work, are unchanged.
    pub fn spread_volume_change(&self, mesh_volume: &[f64], change: &mut [f64]) {
        self.mix_field(mesh_volume, change);
    }

    /// Spreads each cluster's liquid and gas masses over its VPs in proportion to `volume`
    /// \[m³\] (the volumes the coming flow step starts from), so a cluster is one well-mixed pore
    /// for the flow as well: a sliver squeezed by the grains passes its fluid to the rest of
    /// the cluster instead of being compressed past the covolume. Conservative: each cluster's
    /// totals are kept (to round-off). Returns whether anything changed.
    pub fn mix_masses(&self, volume: &[f64], m_q: &mut [f64], m_p: &mut [f64]) -> bool {
        if !self.merged {
            return false;
        }
        let n = volume.len();
        let (mut v, mut q, mut g) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for i in 0..n {
            let c = self.cell[i] as usize;
            v[c] += volume[i];
            q[c] += m_q[i];
            g[c] += m_p[i];
        }
        for i in 0..n {
            let c = self.cell[i] as usize;
            if self.size[c] > 1 && v[c] > 0.0 {
                let f = volume[i] / v[c];
                m_q[i] = q[c] * f;
                m_p[i] = g[c] * f;
            }
        }
        true
    }

    /// Whether any VP is clustered.
    pub fn merged(&self) -> bool {
        self.merged
    }

    /// Spreads each cluster's total of `field` (an extensive quantity, e.g. fluid energy \[J\])
    /// over its VPs in proportion to `weight` (e.g. their heat capacities after the masses were
    /// mixed), so the cluster is at one intensive value; totals kept to round-off. A cluster
    /// whose weights sum to zero is left as it is.
    pub fn mix_field(&self, weight: &[f64], field: &mut [f64]) {
        if !self.merged {
            return;
        }
        let n = weight.len();
        let (mut w, mut f) = (vec![0.0; n], vec![0.0; n]);
        for i in 0..n {
            let c = self.cell[i] as usize;
            w[c] += weight[i];
            f[c] += field[i];
        }
        for i in 0..n {
            let c = self.cell[i] as usize;
            if self.size[c] > 1 && w[c] > 0.0 {
                field[i] = f[c] * weight[i] / w[c];
            }
        }
    }

    /// The pressure each VP's fluid force uses: its cluster's volume-weighted mean of
    /// `pressure` \[Pa\] over `volume` \[m³\], written into `out`.
    pub fn pressures(&self, pressure: &[f64], volume: &[f64], out: &mut Vec<f64>) {
        out.clear();
        if !self.merged {
            out.extend_from_slice(pressure);
            return;
        }
        let n = pressure.len();
        let mut pv = vec![0.0; n];
        let mut v = vec![0.0; n];
        for i in 0..n {
            let c = self.cell[i] as usize;
            pv[c] += pressure[i] * volume[i];
            v[c] += volume[i];
        }
        out.extend((0..n).map(|i| {
            let c = self.cell[i] as usize;
            if v[c] > 0.0 {
                pv[c] / v[c]
            } else {
                pressure[i]
            }
        }));
    }
}
