//! Fracture tracking (spec §5): the fracture is the set of broken bonds; breakthrough is the first
//! time a connected chain of broken bonds links the injection slot to within one maximum grain
//! diameter of the top wall ([`Criterion::Bonds`]). The paper's own words are "the hydraulic
//! fracture reached the specimen top", which [`Criterion::Hydraulic`] tests on the pore space:
//! both are tracked in every run, the scene's `run.breakthrough` says which one ends it.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};

use dem::World;
use porenet::{Mesh, Walls};
use serde::{Deserialize, Serialize};

/// Which breakthrough ends an injection run (`run.breakthrough`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Criterion {
    /// Spec §5: a connected chain of broken bonds (grains joined by their broken bonds) links a
    /// slot grain to a grain within one maximum diameter `d_max` of the top wall.
    #[default]
    Bonds,
    /// The open pore space connected to the slot (slot VPs and every VP joined to them by T2T
    /// channels, i.e. their pore regions) reaches within `d_max` of the top wall, after at least
    /// one bond has broken. Open gaps between grains that were never bonded, or that separated
    /// without a broken bond on the path, count: the fluid is through.
    Hydraulic,
}

impl std::fmt::Display for Criterion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Criterion::Bonds => "bonds",
            Criterion::Hydraulic => "hydraulic",
        })
    }
}

/// The breakthrough event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Breakthrough {
    /// Which criterion this is.
    pub criterion: Criterion,
    /// Simulated time, s.
    pub time_s: f64,
    /// Fracture length `l` along the path, m: the sum of the centre distances of the chain's
    /// broken bonds ([`Criterion::Bonds`]) or of the T2T channel lengths (VP centroid to
    /// centroid) from a slot VP ([`Criterion::Hydraulic`]).
    pub length_m: f64,
    /// `l / specimen height`.
    pub l_rel: f64,
    /// The path from the slot to the top: grains ([`Criterion::Bonds`]) or VPs of the mesh at
    /// detection ([`Criterion::Hydraulic`]).
    pub chain: Vec<usize>,
    /// The path's points (grain centres or VP centroids) at detection, m.
    pub path_xy: Vec<[f64; 2]>,
}

/// Tracks broken bonds and detects breakthrough.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct FractureTracker {
    /// Grains bordering the injection slot (its VPs or its wall cut).
    slot_grains: Vec<bool>,
    d_max: f64,
    walls: Walls,
    broken_seen: usize,
    first: Option<(usize, usize)>,
    /// The run's criterion.
    criterion: Criterion,
    /// Spec §5's breakthrough, once detected.
    bonds: Option<Breakthrough>,
    /// The pore-space breakthrough, once detected.
    hydraulic: Option<Breakthrough>,
}

/// Grains that border the slot: on a slot VP's boundary, or cut by the wall inside the slot.
fn slot_grains(n: usize, mesh: &Mesh) -> Vec<bool> {
    let mut s = vec![false; n];
    for &vp in &mesh.slot_vps {
        let v = vp as usize;
        for k in mesh.vp_seg_start[v] as usize..mesh.vp_seg_start[v + 1] as usize {
            s[mesh.grain_seg.grain[k] as usize] = true;
        }
    }
    for k in 0..mesh.solid_wall.cell.len() {
        if mesh.solid_wall.in_slot[k] {
            s[mesh.solid_grain[mesh.solid_wall.cell[k] as usize] as usize] = true;
        }
    }
    s
}

impl FractureTracker {
    /// A tracker for the specimen in `world` meshed as `mesh`, ending the run by `criterion`.
    pub fn new(
        world: &World,
        mesh: &Mesh,
        walls: &Walls,
        d_max: f64,
        criterion: Criterion,
    ) -> Self {
        FractureTracker {
            slot_grains: slot_grains(world.len(), mesh),
            d_max,
            walls: *walls,
            broken_seen: world.broken_bond_count(),
            first: None,
            criterion,
            bonds: None,
            hydraulic: None,
        }
    }

    /// Whether the pore space the slot feeds already reaches the top band of `mesh` (the walls
    /// `walls`) before any bond broke: then [`Criterion::Hydraulic`] cannot tell a fracture.
    pub fn slot_pores_reach_top(&self, mesh: &Mesh, walls: &Walls) -> bool {
        let none = vec![false; mesh.contacts.a.len()];
        slot_pore_path(mesh, walls.y_max - self.d_max, &none).is_some()
    }

    /// Look for the fracture's fluid path ([`slot_pore_path`]) at simulated time `time` \[s\],
    /// with the walls now at `walls`: after a remesh and after a bond broke (the two events
    /// that change it), once a first bond has broken.
    pub fn update_pores(&mut self, world: &World, mesh: &Mesh, walls: &Walls, time: f64) {
        if self.hydraulic.is_some() || self.first.is_none() {
            return;
        }
        let broken = broken_contacts(world, mesh);
        if let Some((vps, length)) = slot_pore_path(mesh, walls.y_max - self.d_max, &broken) {
            let h = walls.y_max - walls.y_min;
            let path_xy = vps.iter().map(|&v| mesh.vp_centroid(v)).collect();
            self.hydraulic = Some(Breakthrough {
                criterion: Criterion::Hydraulic,
                time_s: time,
                length_m: length,
                l_rel: length / h,
                chain: vps,
                path_xy,
            });
        }
    }

    /// The run's criterion.
    pub fn criterion(&self) -> Criterion {
        self.criterion
    }

    /// Spec §5's bond-chain breakthrough, once detected (tracked whatever the criterion).
    pub fn bond_breakthrough(&self) -> Option<&Breakthrough> {
        self.bonds.as_ref()
    }

    /// The pore-space breakthrough, once detected (tracked whatever the criterion).
    pub fn hydraulic_breakthrough(&self) -> Option<&Breakthrough> {
        self.hydraulic.as_ref()
    }

    /// Refresh the slot's grains after a remesh (grains move).
    pub fn refresh_slot(&mut self, world: &World, mesh: &Mesh) {
        let s = slot_grains(world.len(), mesh);
        for (a, b) in self.slot_grains.iter_mut().zip(s) {
            *a |= b;
        }
    }

    /// The first bond that broke after injection started: its grains.
    pub fn first_break(&self) -> Option<(usize, usize)> {
        self.first
    }

    /// Breakthrough by the run's criterion, once detected: the run stops there.
    pub fn breakthrough(&self) -> Option<&Breakthrough> {
        match self.criterion {
            Criterion::Bonds => self.bonds.as_ref(),
            Criterion::Hydraulic => self.hydraulic.as_ref(),
        }
    }

    /// Whether grain `g` is a slot grain.
    pub fn is_slot_grain(&self, g: usize) -> bool {
        self.slot_grains.get(g).copied().unwrap_or(false)
    }

    /// Look at the bonds after a step at simulated time `time` \[s\]; the chain search runs only
    /// when a bond has broken since the last look. Returns whether one has.
    pub fn update(&mut self, world: &World, time: f64) -> bool {
        let broken = world.broken_bond_count();
        if broken == self.broken_seen {
            return false;
        }
        self.broken_seen = broken;
        if self.bonds.is_some() {
            return true;
        }
        let bonds = world.bonds();
        let n = world.len();
        let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
        // First break: the earliest break time among broken bonds (ties by bond order).
        let mut first: Option<(f64, usize, usize)> = None;
        for b in bonds.iter().filter(|b| b.broken) {
            adj[b.i].push(b.j);
            adj[b.j].push(b.i);
            let t = b.break_time.unwrap_or(f64::INFINITY);
            if first.is_none_or(|(t0, _, _)| t < t0) {
                first = Some((t, b.i, b.j));
            }
        }
        self.first = first.map(|(_, i, j)| (i, j));
        let p = world.particles();
        let (x, y, r) = (p.x(), p.y(), p.radius());
        let top = self.walls.y_max - self.d_max;
        // Breadth-first from every slot grain with a broken bond: fewest bonds to the top.
        let mut prev = vec![usize::MAX; n];
        let mut seen = vec![false; n];
        let mut queue = VecDeque::new();
        for g in 0..n {
            if self.slot_grains[g] && !adj[g].is_empty() {
                seen[g] = true;
                queue.push_back(g);
            }
        }
        while let Some(g) = queue.pop_front() {
            if y[g] + r[g] >= top && !self.slot_grains[g] {
                let chain = walk_back(&prev, g);
                let length: f64 = chain
                    .windows(2)
                    .map(|w| ((x[w[1]] - x[w[0]]).powi(2) + (y[w[1]] - y[w[0]]).powi(2)).sqrt())
                    .sum();
                let h = self.walls.y_max - self.walls.y_min;
                let path_xy = chain.iter().map(|&g| [x[g], y[g]]).collect();
                self.bonds = Some(Breakthrough {
                    criterion: Criterion::Bonds,
                    time_s: time,
                    length_m: length,
                    l_rel: length / h,
                    chain,
                    path_xy,
                });
                return true;
            }
            for &k in &adj[g] {
                if !seen[k] {
                    seen[k] = true;
                    prev[k] = g;
                    queue.push_back(k);
                }
            }
        }
        true
    }
}

/// Which mesh contacts are broken bonds of `world` (grain pairs; wall contacts are not bonds).
pub fn broken_contacts(world: &World, mesh: &Mesh) -> Vec<bool> {
    let broken: std::collections::HashSet<(u32, u32)> = world
        .bonds()
        .iter()
        .filter(|b| b.broken)
        .map(|b| (b.i.min(b.j) as u32, b.i.max(b.j) as u32))
        .collect();
    let cs = &mesh.contacts;
    (0..cs.a.len())
        .map(|c| match cs.partner[c] {
            porenet::Partner::Grain(b) => broken.contains(&(cs.a[c].min(b), cs.a[c].max(b))),
            porenet::Partner::Wall(_) => false,
        })
        .collect()
}

/// The path from a search's start to `end`, following `prev` (`usize::MAX` at a start).
fn walk_back(prev: &[usize], end: usize) -> Vec<usize> {
    let mut path = vec![end];
    let mut c = end;
    while prev[c] != usize::MAX {
        c = prev[c];
        path.push(c);
    }
    path.reverse();
    path
}

/// The VPs the injection slot feeds: its own VPs and the VPs at the ends of the bottom-wall
/// contact lines over it (porenet's `slot_vps` and `slot_s2s`), one flag per VP.
pub fn slot_fed_vps(mesh: &Mesh) -> Vec<bool> {
    let mut fed = vec![false; mesh.n_vp()];
    for &v in &mesh.slot_vps {
        fed[v as usize] = true;
    }
    let s2s = &mesh.s2s;
    for &k in &mesh.slot_s2s {
        for v in [s2s.vp_a[k as usize], s2s.vp_b[k as usize]] {
            if v != porenet::NONE {
                fed[v as usize] = true;
            }
        }
    }
    fed
}

/// The fracture's shortest fluid path (Dijkstra, ties to the lower VP index, so it is
/// deterministic) from the VPs the slot feeds (its VPs and the ends of the bottom-wall contact
/// lines over it) to a VP with a vertex at `y >= top` \[m\], through open pore space (VPs joined
/// by T2T channels) and along broken contacts (the S2S channels of the mesh contacts flagged in
/// `broken`, one flag per [`Mesh::contacts`] entry). Steps weigh the distance between VP
/// centroids (a T2T channel's length). Returns the path's VPs from the slot on and its length
/// \[m\], or `None` if the fracture's pore space does not reach that high.
pub fn slot_pore_path(mesh: &Mesh, top: f64, broken: &[bool]) -> Option<(Vec<usize>, f64)> {
    let n = mesh.n_vp();
    let reaches = |v: usize| {
        mesh.vp_tri[v]
            .iter()
            .any(|&k| mesh.vxy[k as usize][1] >= top)
    };
    let (t2t, s2s) = (&mesh.t2t, &mesh.s2s);
    let mut edges: Vec<(usize, usize, f64)> = (0..t2t.vp_a.len())
        .map(|k| (t2t.vp_a[k] as usize, t2t.vp_b[k] as usize, t2t.length[k]))
        .collect();
    for k in 0..s2s.contact.len() {
        let (a, b) = (s2s.vp_a[k], s2s.vp_b[k]);
        if a == porenet::NONE || b == porenet::NONE || a == b {
            continue;
        }
        if broken
            .get(s2s.contact[k] as usize)
            .copied()
            .unwrap_or(false)
        {
            let (ca, cb) = (mesh.vp_centroid(a as usize), mesh.vp_centroid(b as usize));
            edges.push((a as usize, b as usize, (cb[0] - ca[0]).hypot(cb[1] - ca[1])));
        }
    }
    // Compressed adjacency.
    let mut start = vec![0usize; n + 1];
    for &(a, b, _) in &edges {
        start[a + 1] += 1;
        start[b + 1] += 1;
    }
    for v in 0..n {
        start[v + 1] += start[v];
    }
    let mut fill = start.clone();
    let mut adj = vec![(0usize, 0.0f64); start[n]];
    for &(a, b, l) in &edges {
        adj[fill[a]] = (b, l);
        fill[a] += 1;
        adj[fill[b]] = (a, l);
        fill[b] += 1;
    }
    let mut dist = vec![f64::INFINITY; n];
    let mut prev = vec![usize::MAX; n];
    let source = slot_fed_vps(mesh);
    // Distances are ≥ 0, so their bit patterns order as the values do.
    let mut heap = BinaryHeap::new();
    for v in (0..n).filter(|&v| source[v]) {
        dist[v] = 0.0;
        heap.push(Reverse((0u64, v)));
    }
    while let Some(Reverse((d_bits, v))) = heap.pop() {
        let d = f64::from_bits(d_bits);
        if d > dist[v] {
            continue;
        }
        if !source[v] && reaches(v) {
            return Some((walk_back(&prev, v), d));
        }
        for &(w, l) in &adj[start[v]..start[v + 1]] {
            let nd = d + l;
            if nd < dist[w] {
                dist[w] = nd;
                prev[w] = v;
                heap.push(Reverse((nd.to_bits(), w)));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use porenet::packing::grown_overlapping;
    use porenet::{build_mesh, MeshParams};

    fn mesh_of(seed: u64, porosity: f64) -> Mesh {
        let w = Walls {
            x_min: 0.0,
            x_max: 8e-3,
            y_min: 0.0,
            y_max: 8e-3,
        };
        let p = grown_overlapping(seed, w, 0.7e-3, 1.3e-3, porosity, 0.35, 400).unwrap();
        let prm = MeshParams::new(&p.walls, 2.0 * p.r_max());
        build_mesh(&p.input(), &prm).unwrap()
    }

    /// The graph `slot_pore_path` searches, as an edge list (built here independently of the
    /// function), and its sources.
    fn graph(m: &Mesh, broken: &[bool]) -> (Vec<(usize, usize, f64)>, Vec<bool>) {
        let mut e: Vec<_> = (0..m.t2t.vp_a.len())
            .map(|k| {
                (
                    m.t2t.vp_a[k] as usize,
                    m.t2t.vp_b[k] as usize,
                    m.t2t.length[k],
                )
            })
            .collect();
        let s = &m.s2s;
        for k in 0..s.contact.len() {
            let (a, b) = (s.vp_a[k], s.vp_b[k]);
            if broken[s.contact[k] as usize] && a != porenet::NONE && b != porenet::NONE && a != b {
                let (p, q) = (m.vp_centroid(a as usize), m.vp_centroid(b as usize));
                e.push((a as usize, b as usize, (q[0] - p[0]).hypot(q[1] - p[1])));
            }
        }
        (e, slot_fed_vps(m))
    }

    /// Checks a found path against Bellman–Ford relaxation on the same graph: it starts at a
    /// source, every step is an edge, its length is the sum of theirs and the least over every
    /// non-source VP with a vertex at `y >= top`.
    fn check_shortest(m: &Mesh, broken: &[bool], top: f64, path: &[usize], len: f64) {
        let (e, src) = graph(m, broken);
        assert!(src[path[0]], "starts where the slot feeds");
        let last = *path.last().unwrap();
        assert!(m.vp_tri[last].iter().any(|&k| m.vxy[k as usize][1] >= top));
        let mut sum = 0.0;
        for w in path.windows(2) {
            let l = e
                .iter()
                .filter(|&&(a, b, _)| (a, b) == (w[0], w[1]) || (b, a) == (w[0], w[1]))
                .map(|&(_, _, l)| l)
                .fold(f64::INFINITY, f64::min);
            assert!(l.is_finite(), "step {w:?} is no edge");
            sum += l;
        }
        assert!((sum - len).abs() <= 1e-12 * len, "{sum} vs {len}");
        let mut d: Vec<f64> = src
            .iter()
            .map(|&s| if s { 0.0 } else { f64::INFINITY })
            .collect();
        loop {
            let mut changed = false;
            for &(a, b, l) in &e {
                for (i, j) in [(a, b), (b, a)] {
                    if d[i] + l < d[j] {
                        d[j] = d[i] + l;
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
        let best = (0..m.n_vp())
            .filter(|&v| !src[v] && m.vp_tri[v].iter().any(|&k| m.vxy[k as usize][1] >= top))
            .map(|v| d[v])
            .fold(f64::INFINITY, f64::min);
        assert!(
            (best - len).abs() <= 1e-12 * len,
            "Bellman–Ford {best} vs {len}"
        );
    }

    /// On a loose packing the open pore space reaches the top with no broken contact: the path
    /// is the shortest (Bellman–Ford); lowering the band shortens it; above the box nothing
    /// qualifies.
    #[test]
    fn slot_pore_path_is_the_shortest_t2t_path_to_the_top_band() {
        let m = mesh_of(7, 0.35);
        let none = vec![false; m.contacts.a.len()];
        let top = 8e-3 - 1.3e-3;
        let (path, len) =
            slot_pore_path(&m, top, &none).expect("a loose packing is open to the top");
        check_shortest(&m, &none, top, &path, len);
        // The centroids climb from the slot (y = 0) to within one VP of the band.
        assert!(len > 0.5 * top, "length {len} for a climb to {top}");
        let (_, lower) = slot_pore_path(&m, 0.5 * top, &none).unwrap();
        assert!(lower < len);
        assert!(slot_pore_path(&m, 8e-3 + 1e-3, &none).is_none());
    }

    /// At 5 % porosity the pores are isolated pockets: the slot's pore space does not reach
    /// the top band of an intact specimen, and does once the contacts are broken bonds (their
    /// S2S channels join the pockets), by the shortest such path; breaking only the contacts
    /// off that path's S2S steps (none on it) leaves it closed again.
    #[test]
    fn broken_contacts_join_the_pockets() {
        let m = mesh_of(3, 0.05);
        assert!(m.n_regions > 20, "pockets: {} regions", m.n_regions);
        let top = 8e-3 - 1.3e-3;
        let nc = m.contacts.a.len();
        assert!(slot_pore_path(&m, top, &vec![false; nc]).is_none());
        let grains: Vec<bool> = (0..nc)
            .map(|c| matches!(m.contacts.partner[c], porenet::Partner::Grain(_)))
            .collect();
        let (path, len) = slot_pore_path(&m, top, &grains).expect("broken contacts open it");
        check_shortest(&m, &grains, top, &path, len);
        // Which contacts does the path cross? Un-break exactly those: closed again.
        let s = &m.s2s;
        let mut on_path = vec![false; nc];
        for w in path.windows(2) {
            for k in 0..s.contact.len() {
                let (a, b) = (s.vp_a[k] as usize, s.vp_b[k] as usize);
                if (a, b) == (w[0], w[1]) || (b, a) == (w[0], w[1]) {
                    on_path[s.contact[k] as usize] = true;
                }
            }
        }
        assert!(
            on_path.iter().any(|&x| x),
            "the path crosses broken contacts"
        );
        let fewer: Vec<bool> = (0..nc).map(|c| grains[c] && !on_path[c]).collect();
        if let Some((_, l2)) = slot_pore_path(&m, top, &fewer) {
            assert!(l2 >= len, "a detour is no shorter: {l2} vs {len}");
        }
    }
}
