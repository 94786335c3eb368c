//! Which VPs touch which through the mesh: the VPs that share a vertex with a VP. Used where a
//! VP has no channel (a sliver under a grain lifted off the slot) and still needs neighbours to
//! pass fluid to (`crate::force_cells`, the coupling's overflow after a remesh).

use porenet::Mesh;

/// For every VP, the other VPs that share a mesh vertex with it, sorted, without repeats.
#[derive(Debug, Clone)]
pub(crate) struct VpTouch {
    at_vertex: Vec<Vec<u32>>,
}

impl VpTouch {
    /// The vertex → VP incidence of `mesh`.
    pub(crate) fn new(mesh: &Mesh) -> Self {
        let mut at_vertex: Vec<Vec<u32>> = vec![Vec::new(); mesh.vxy.len()];
        for (i, tri) in mesh.vp_tri.iter().enumerate() {
            for &v in tri {
                at_vertex[v as usize].push(i as u32);
            }
        }
        VpTouch { at_vertex }
    }

    /// The VPs other than `i` that share a vertex with VP `i`.
    pub(crate) fn of(&self, mesh: &Mesh, i: usize) -> Vec<u32> {
        let mut near: Vec<u32> = mesh.vp_tri[i]
            .iter()
            .flat_map(|&v| self.at_vertex[v as usize].iter().copied())
            .filter(|&j| j as usize != i)
            .collect();
        near.sort_unstable();
        near.dedup();
        near
    }
}
