//! Fracture tracking (spec §5): the fracture is the set of broken bonds; breakthrough is the first
//! time a connected chain of broken bonds links the injection slot to within one maximum grain
//! diameter of the top wall.

use std::collections::VecDeque;

use dem::World;
use porenet::{Mesh, Walls};
use serde::Serialize;

/// The breakthrough event.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Breakthrough {
    /// Simulated time, s.
    pub time_s: f64,
    /// Fracture length `l` along the chain (sum of the centre distances of its broken bonds), m.
    pub length_m: f64,
    /// `l / specimen height`.
    pub l_rel: f64,
    /// Grains of the chain, from the slot to the top.
    pub chain: Vec<usize>,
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
    breakthrough: Option<Breakthrough>,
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
    /// A tracker for the specimen in `world` meshed as `mesh`.
    pub fn new(world: &World, mesh: &Mesh, walls: &Walls, d_max: f64) -> Self {
        FractureTracker {
            slot_grains: slot_grains(world.len(), mesh),
            d_max,
            walls: *walls,
            broken_seen: world.broken_bond_count(),
            first: None,
            breakthrough: None,
        }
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

    /// Breakthrough, once detected.
    pub fn breakthrough(&self) -> Option<&Breakthrough> {
        self.breakthrough.as_ref()
    }

    /// Whether grain `g` is a slot grain.
    pub fn is_slot_grain(&self, g: usize) -> bool {
        self.slot_grains.get(g).copied().unwrap_or(false)
    }

    /// Look at the bonds after a step at simulated time `time` [s]; the chain search runs only
    /// when a bond has broken since the last look.
    pub fn update(&mut self, world: &World, time: f64) {
        let broken = world.broken_bond_count();
        if broken == self.broken_seen || self.breakthrough.is_some() {
            return;
        }
        self.broken_seen = broken;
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
                let mut chain = vec![g];
                let mut c = g;
                while prev[c] != usize::MAX {
                    c = prev[c];
                    chain.push(c);
                }
                chain.reverse();
                let length: f64 = chain
                    .windows(2)
                    .map(|w| ((x[w[1]] - x[w[0]]).powi(2) + (y[w[1]] - y[w[0]]).powi(2)).sqrt())
                    .sum();
                let h = self.walls.y_max - self.walls.y_min;
                self.breakthrough = Some(Breakthrough {
                    time_s: time,
                    length_m: length,
                    l_rel: length / h,
                    chain,
                });
                return;
            }
            for &k in &adj[g] {
                if !seen[k] {
                    seen[k] = true;
                    prev[k] = g;
                    queue.push_back(k);
                }
            }
        }
    }
}
