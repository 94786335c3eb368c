//! A maximum-spanning-tree ordering of the implicit pressure unknowns for the D-ILU
//! preconditioner ([`crate::pcg::Preconditioner::TreeDilu`]).
//!
//! Why this order: D-ILU, like IC(0), drops exactly the fill that eliminating a row creates
//! between two of its *higher* neighbours. Eliminated in the postorder of a spanning tree
//! (children before their parent), a row's only higher tree neighbour is its parent, so on the
//! tree the factorisation is exact; with the tree of maximum weight (the strongest channels),
//! what is dropped is the fill between the weaker, non-tree channels. The slow modes of the
//! fractured networks are pressures nearly constant along chains of VPs whose channels dominate
//! their capacities (the fracture, squeezed pockets; docs/performance/flow.md, "Session 12"):
//! those chains are tree edges. On the reference specimen's fractured state a 1e-8 s step's
//! solves take 1 iteration each instead of 32, 31 and 6 (docs/performance/flow.md, "Session 15").
//!
//! A postorder makes most rows depend on the row just before them, which would serialise the
//! triangular sweeps on their latency; so the order is then regrouped by level (a row's level
//! is one more than its lower neighbours'). That is a topological order of the same
//! lower/upper relation, so every row keeps its lower and upper neighbours and the
//! preconditioner is the same, while consecutive rows of a level are independent.
//!
//! Hand-written (Kruskal with union–find, an iterative depth-first postorder, a counting sort
//! by level) because it is a few loops over the matrix pattern; the graph crates would need the
//! pattern copied into their own graph type first. Ties are broken by the matrix slot, so the
//! order is deterministic.

/// A permutation of the unknowns: `perm[k]` is the unknown at position `k`, `pos[u]` the
/// position of unknown `u`.
#[derive(Clone, Debug, Default)]
pub(crate) struct TreeOrder {
    pub perm: Vec<usize>,
    pub pos: Vec<usize>,
}

/// The pattern of a symmetric matrix: the lower CSC (`col_ptr`, `row_idx`, diagonal first in
/// each column) and its row-wise transpose of the strictly lower part (`t_ptr`, `t_col`).
#[derive(Clone, Copy)]
pub(crate) struct Pattern<'a> {
    pub col_ptr: &'a [usize],
    pub row_idx: &'a [usize],
    pub t_ptr: &'a [usize],
    pub t_col: &'a [usize],
}

impl Pattern<'_> {
    fn n(&self) -> usize {
        self.col_ptr.len() - 1
    }

    /// The off-diagonal neighbours of unknown `u` (higher ones from its column, lower ones
    /// from its row).
    fn neighbours(&self, u: usize) -> impl Iterator<Item = usize> + '_ {
        self.row_idx[self.col_ptr[u] + 1..self.col_ptr[u + 1]]
            .iter()
            .chain(&self.t_col[self.t_ptr[u]..self.t_ptr[u + 1]])
            .copied()
    }
}

/// Root of `v` with path halving.
fn find(parent: &mut [u32], mut v: usize) -> usize {
    while parent[v] as usize != v {
        parent[v] = parent[parent[v] as usize];
        v = parent[v] as usize;
    }
    v
}

/// Work arrays of [`TreeOrder::build`], kept between builds so a rebuild allocates nothing,
/// and the last build's pattern, sorted edges and tree, so that a matrix with the same
/// spanning tree keeps its order without a rebuild.
#[derive(Clone, Debug, Default)]
pub(crate) struct Scratch {
    /// Pattern of the last build.
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Edge slots in the last build's sorted order, and which slots are tree edges.
    sorted: Vec<u32>,
    in_tree: Vec<bool>,
    keys: Vec<u64>,
    col_of: Vec<u32>,
    parent: Vec<u32>,
    size: Vec<u32>,
    deg: Vec<usize>,
    fill: Vec<usize>,
    /// Slots of the tree edges.
    tree: Vec<u32>,
    adj: Vec<u32>,
    post: Vec<usize>,
    seen: Vec<bool>,
    stack: Vec<(usize, usize)>,
    level: Vec<u32>,
    start: Vec<usize>,
}

/// Sort key of an edge: the strength's exponent and upper 3 mantissa bits (strengths within
/// 1/8 of a binade count as equal), complemented so that an ascending sort puts the strongest
/// first, then the slot (ties by slot: deterministic). The strengths span many decades, and
/// the tree needs only their rough ranking; coarse keys keep that ranking, and so the tree,
/// unchanged from step to step while the conductances drift, and sorting plain integers is
/// several times cheaper than comparing `f64` pairs.
fn key(strength: f64, slot: usize) -> u64 {
    let hi = !(strength.abs().to_bits() >> 49) & 0x7fff;
    (hi << 32) | slot as u64
}

/// Sorts `keys` (unique) ascending by insertion, which costs one pass when they are nearly
/// sorted (the last build's order under drifting strengths); falls back to `sort_unstable`
/// once more than `8·len` moves were needed. The result is the sorted sequence either way.
fn sort_nearly_sorted(keys: &mut [u64]) {
    let limit = 8 * keys.len();
    let mut moves = 0;
    for i in 1..keys.len() {
        let k = keys[i];
        let mut j = i;
        while j > 0 && keys[j - 1] > k {
            keys[j] = keys[j - 1];
            j -= 1;
        }
        keys[j] = k;
        moves += i - j;
        if moves > limit {
            keys.sort_unstable();
            return;
        }
    }
}

impl TreeOrder {
    /// Builds the ordering of `pattern` for the off-diagonal values `values` (in the lower
    /// CSC's slots; the strength of a channel is `|A_ij|`). Returns `false` if the order is
    /// that of the last build (the same pattern and the same spanning tree), which it then
    /// keeps: the order is a function of the tree alone, so the result is that of a rebuild.
    pub(crate) fn build(&mut self, pattern: Pattern<'_>, values: &[f64], w: &mut Scratch) -> bool {
        let n = pattern.n();
        let (col_ptr, row_idx) = (pattern.col_ptr, pattern.row_idx);
        assert!(
            row_idx.len() < u32::MAX as usize && n < u32::MAX as usize,
            "tree order: pattern too large for 32-bit slots"
        );
        let same_pattern = w.col_ptr == col_ptr && w.row_idx == row_idx && self.perm.len() == n;
        w.keys.clear();
        if same_pattern {
            // The keys in the last build's sorted order: nearly sorted while the strengths
            // drift, so the insertion sort below is about one pass.
            w.keys.extend(
                w.sorted
                    .iter()
                    .map(|&p| key(values[p as usize], p as usize)),
            );
        } else {
            w.col_ptr.clear();
            w.col_ptr.extend_from_slice(col_ptr);
            w.row_idx.clear();
            w.row_idx.extend_from_slice(row_idx);
            w.col_of.clear();
            w.col_of.resize(row_idx.len(), 0);
            for j in 0..n {
                for p in col_ptr[j] + 1..col_ptr[j + 1] {
                    w.col_of[p] = j as u32;
                    w.keys.push(key(values[p], p));
                }
            }
            w.in_tree.clear();
            w.in_tree.resize(row_idx.len(), false);
        }
        // Maximum spanning forest (Kruskal): the edges by decreasing |A_ij| (the keys are
        // unique, so any starting order sorts to the same sequence).
        if same_pattern {
            sort_nearly_sorted(&mut w.keys);
        } else {
            w.keys.sort_unstable();
        }
        w.sorted.clear();
        w.sorted
            .extend(w.keys.iter().map(|&k| (k & 0xffff_ffff) as u32));
        w.parent.clear();
        w.parent.extend(0..n as u32);
        w.size.clear();
        w.size.resize(n, 1);
        w.tree.clear();
        for &p in &w.sorted {
            let p = p as usize;
            let (i, j) = (row_idx[p], w.col_of[p] as usize);
            let (ri, rj) = (find(&mut w.parent, i), find(&mut w.parent, j));
            if ri == rj {
                continue;
            }
            let (big, small) = if w.size[ri] >= w.size[rj] {
                (ri, rj)
            } else {
                (rj, ri)
            };
            w.parent[small] = big as u32;
            w.size[big] += w.size[small];
            w.tree.push(p as u32);
            if w.tree.len() + 1 == n {
                break;
            }
        }
        // The same tree as the last build: the same order. (Both trees span the same
        // components, so they have as many edges.)
        if same_pattern && w.tree.iter().all(|&p| w.in_tree[p as usize]) {
            return false;
        }
        w.in_tree.iter_mut().for_each(|t| *t = false);
        for &p in &w.tree {
            w.in_tree[p as usize] = true;
        }
        // Tree adjacency (CSR), each list in slot order (a function of the tree alone).
        w.deg.clear();
        w.deg.resize(n + 1, 0);
        for &p in &w.tree {
            let (i, j) = (row_idx[p as usize], w.col_of[p as usize] as usize);
            w.deg[i + 1] += 1;
            w.deg[j + 1] += 1;
        }
        for v in 0..n {
            w.deg[v + 1] += w.deg[v];
        }
        w.adj.clear();
        w.adj.resize(w.deg[n], 0);
        w.fill.clear();
        w.fill.extend_from_slice(&w.deg);
        for (p, _) in w.in_tree.iter().enumerate().filter(|(_, &t)| t) {
            let (i, j) = (row_idx[p], w.col_of[p] as usize);
            w.adj[w.fill[i]] = j as u32;
            w.fill[i] += 1;
            w.adj[w.fill[j]] = i as u32;
            w.fill[j] += 1;
        }
        // Postorder of each tree, rooted at its lowest unknown.
        w.post.clear();
        w.seen.clear();
        w.seen.resize(n, false);
        for root in 0..n {
            if w.seen[root] {
                continue;
            }
            w.seen[root] = true;
            w.stack.push((root, w.deg[root]));
            while let Some(top) = w.stack.last_mut() {
                let (u, next) = *top;
                if next < w.deg[u + 1] {
                    top.1 += 1;
                    let v = w.adj[next] as usize;
                    if !w.seen[v] {
                        w.seen[v] = true;
                        w.stack.push((v, w.deg[v]));
                    }
                } else {
                    w.post.push(u);
                    w.stack.pop();
                }
            }
        }
        // Levels in the postorder (over all channels, not only the tree's), then a stable
        // counting sort by level.
        let pos = &mut self.pos;
        pos.clear();
        pos.resize(n, 0);
        for (k, &u) in w.post.iter().enumerate() {
            pos[u] = k;
        }
        w.level.clear();
        w.level.resize(n, 0);
        let mut n_levels = 0;
        for (k, &u) in w.post.iter().enumerate() {
            let mut l = 0;
            for v in pattern.neighbours(u) {
                let pv = pos[v];
                if pv < k {
                    l = l.max(w.level[pv] + 1);
                }
            }
            w.level[k] = l;
            n_levels = n_levels.max(l as usize + 1);
        }
        w.start.clear();
        w.start.resize(n_levels + 1, 0);
        for &l in &w.level {
            w.start[l as usize + 1] += 1;
        }
        for l in 0..n_levels {
            w.start[l + 1] += w.start[l];
        }
        self.perm.clear();
        self.perm.resize(n, 0);
        for (k, &u) in w.post.iter().enumerate() {
            let l = w.level[k] as usize;
            self.perm[w.start[l]] = u;
            w.start[l] += 1;
        }
        for (k, &u) in self.perm.iter().enumerate() {
            pos[u] = k;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse::LaplacianPattern;

    /// A pattern and values for `edges` with weights `w` (the Laplacian's off-diagonal −w).
    fn laplacian(n: usize, edges: &[(u32, u32)], w: &[f64]) -> LaplacianPattern {
        let mut pat = LaplacianPattern::new(n, edges).unwrap();
        pat.assemble(&vec![1.0; n], w);
        pat
    }

    fn order_of(pat: &LaplacianPattern) -> TreeOrder {
        let a = pat.lower();
        let mut o = TreeOrder::default();
        let pattern = Pattern {
            col_ptr: a.col_ptr,
            row_idx: a.row_idx,
            t_ptr: a.t_ptr,
            t_col: a.t_col,
        };
        assert!(o.build(pattern, a.values, &mut Scratch::default()));
        o
    }

    /// The order is a permutation, and on a tree (a path in scrambled numbering) every
    /// unknown has at most one higher neighbour, which is what makes D-ILU exact on it.
    #[test]
    fn tree_rows_have_one_higher_neighbour() {
        let n = 50;
        let label = |k: usize| ((k * 17) % n) as u32;
        let edges: Vec<(u32, u32)> = (0..n - 1).map(|k| (label(k), label(k + 1))).collect();
        let w: Vec<f64> = (0..n - 1).map(|k| 1.0 + (k % 7) as f64).collect();
        let pat = laplacian(n, &edges, &w);
        let o = order_of(&pat);
        let mut sorted = o.perm.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..n).collect::<Vec<_>>());
        for (k, &u) in o.perm.iter().enumerate() {
            assert_eq!(o.pos[u], k);
        }
        let mut higher = vec![0; n];
        for &(a, b) in &edges {
            let (pa, pb) = (o.pos[a as usize], o.pos[b as usize]);
            higher[pa.min(pb)] += 1;
        }
        assert!(higher.iter().all(|&h| h <= 1), "{higher:?}");
    }

    /// On a cycle the weakest edge is the one left out of the tree: it is the only edge whose
    /// lower end has a second higher neighbour.
    #[test]
    fn the_weakest_channel_of_a_cycle_is_off_the_tree() {
        let n = 12;
        let edges: Vec<(u32, u32)> = (0..n).map(|k| (k as u32, ((k + 1) % n) as u32)).collect();
        let mut w = vec![10.0; n];
        w[5] = 0.1;
        let pat = laplacian(n, &edges, &w);
        let o = order_of(&pat);
        let mut higher: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (e, &(a, b)) in edges.iter().enumerate() {
            let (pa, pb) = (o.pos[a as usize], o.pos[b as usize]);
            higher[pa.min(pb)].push(e);
        }
        let two: Vec<&Vec<usize>> = higher.iter().filter(|h| h.len() > 1).collect();
        assert_eq!(two.len(), 1, "{higher:?}");
        assert!(two[0].contains(&5), "{higher:?}");
    }
}
