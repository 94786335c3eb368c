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
    /// The most lower (or upper) neighbours of an unknown in this order.
    pub width: usize,
}

/// The pattern of a symmetric matrix: the lower CSC (`col_ptr`, `row_idx`, diagonal first in
/// each column, rows increasing).
#[derive(Clone, Copy)]
pub(crate) struct Pattern<'a> {
    pub col_ptr: &'a [usize],
    pub row_idx: &'a [usize],
}

/// Joins the sets of `x` and `y` unless they are one already (returns whether they were
/// two): Rem's union–find with splicing (parents only increase, roots are their sets'
/// largest unknowns), the fastest variant measured by Patwary, Blair & Manne (SEA 2010). It
/// interleaves the two finds and stops at the first common ancestor, with no rank array.
fn unite(parent: &mut [u32], mut x: usize, mut y: usize) -> bool {
    loop {
        let (px, py) = (parent[x] as usize, parent[y] as usize);
        if px == py {
            return false;
        }
        if px < py {
            parent[x] = py as u32;
            if x == px {
                return true;
            }
            x = px;
        } else {
            parent[y] = px as u32;
            if y == py {
                return true;
            }
            y = py;
        }
    }
}

/// Work arrays of [`TreeOrder::build`], kept between builds so a rebuild allocates nothing;
/// the channel lists of the last build's pattern, so that they are made once per pattern;
/// and the last build's tree, so that a matrix with the same spanning tree keeps its order
/// without a rebuild.
#[derive(Clone, Debug, Default)]
pub(crate) struct Scratch {
    /// Pattern of the last build.
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Channel `e` (the `e`-th off-diagonal slot, in slot order): its value slot and its two
    /// unknowns (row, column).
    slot: Vec<u32>,
    ends: Vec<[u32; 2]>,
    /// Each unknown's channels as (neighbour, channel), neighbours increasing (which is the
    /// slot order: the lower ones' columns precede the unknown's own column).
    nb_ptr: Vec<u32>,
    nb: Vec<[u32; 2]>,
    /// Per build: the strengths' coarse keys, bucket starts, channels by decreasing strength.
    coarse: Vec<u16>,
    bucket: Vec<u32>,
    order: Vec<u32>,
    parent: Vec<u32>,
    /// The tree's channels (the first `n_tree`), and `stamp[e] == tree_stamp` for the last
    /// built tree's channels (stamps instead of flags: no clearing between builds).
    tree: Vec<u32>,
    n_tree: usize,
    stamp: Vec<u32>,
    tree_stamp: u32,
    /// Depth-first stack (unknown, its parent, next entry of its channel list).
    stack: Vec<[u32; 3]>,
    post: Vec<u32>,
    /// One more than the level of each unknown already in the postorder, 0 for the others.
    level1: Vec<u32>,
    start: Vec<u32>,
}

/// The coarse strength of a channel: the exponent and upper 3 mantissa bits of `|A_ij|`
/// (strengths within 1/8 of a binade count as equal; ties are broken by the slot). The
/// strengths span many decades, and the tree needs only their rough ranking; coarse keys keep
/// that ranking, and so the tree, unchanged from step to step while the conductances drift,
/// and they sort by counting (at most 2^14 buckets, of which a matrix uses a few hundred).
fn coarse(strength: f64) -> u16 {
    (strength.abs().to_bits() >> 49) as u16
}

impl Scratch {
    /// Takes a new pattern: its copy and its channel lists.
    fn set_pattern(&mut self, col_ptr: &[usize], row_idx: &[usize]) {
        let n = col_ptr.len() - 1;
        self.col_ptr.clear();
        self.col_ptr.extend_from_slice(col_ptr);
        self.row_idx.clear();
        self.row_idx.extend_from_slice(row_idx);
        self.slot.clear();
        self.ends.clear();
        self.nb_ptr.clear();
        self.nb_ptr.resize(n + 1, 0);
        for j in 0..n {
            for p in col_ptr[j] + 1..col_ptr[j + 1] {
                let i = row_idx[p];
                self.slot.push(p as u32);
                self.ends.push([i as u32, j as u32]);
                self.nb_ptr[i + 1] += 1;
                self.nb_ptr[j + 1] += 1;
            }
        }
        for v in 0..n {
            self.nb_ptr[v + 1] += self.nb_ptr[v];
        }
        // Filled in slot order: each list comes out with its neighbours increasing.
        let mut fill = self.nb_ptr.clone();
        self.nb.clear();
        self.nb.resize(self.nb_ptr[n] as usize, [0, 0]);
        for (e, &[i, j]) in self.ends.iter().enumerate() {
            let (i, j) = (i as usize, j as usize);
            self.nb[fill[i] as usize] = [j as u32, e as u32];
            fill[i] += 1;
            self.nb[fill[j] as usize] = [i as u32, e as u32];
            fill[j] += 1;
        }
        let m = self.ends.len();
        self.stamp.clear();
        self.stamp.resize(m, 0);
        self.tree_stamp = 0;
        self.coarse.resize(m, 0);
        self.order.resize(m, 0);
        self.tree.resize(n.saturating_sub(1), 0);
        self.n_tree = 0;
        self.parent.resize(n, 0);
        self.post.resize(n, 0);
    }

    // The phases of a build below are kept out of line: inlined into `build`, they cost
    // ≈ 40 k instructions more per fractured implicit step (callgrind).

    /// The channels by decreasing strength, ties by slot, into `order`: a stable counting
    /// sort by decreasing coarse key of the channels in slot order.
    #[inline(never)]
    fn sort_channels(&mut self, values: &[f64]) {
        let m = self.ends.len();
        let keys = &mut self.coarse[..m];
        let (mut lo, mut hi) = (u16::MAX, 0);
        for (c, &p) in keys.iter_mut().zip(&self.slot) {
            let k = coarse(values[p as usize]);
            *c = k;
            lo = lo.min(k);
            hi = hi.max(k);
        }
        let buckets = usize::from(hi.saturating_sub(lo)) + 1;
        self.bucket.clear();
        self.bucket.resize(buckets + 1, 0);
        for &c in keys.iter() {
            self.bucket[usize::from(hi - c) + 1] += 1;
        }
        for b in 0..buckets {
            self.bucket[b + 1] += self.bucket[b];
        }
        let order = &mut self.order[..m];
        for (e, &c) in keys.iter().enumerate() {
            let b = &mut self.bucket[usize::from(hi - c)];
            order[*b as usize] = e as u32;
            *b += 1;
        }
    }

    /// Kruskal's maximum spanning forest over `order`: its channels into `tree`, returns
    /// their number.
    #[inline(never)]
    fn kruskal(&mut self, n: usize) -> usize {
        let m = self.ends.len();
        let parent = &mut self.parent[..n];
        for (v, p) in parent.iter_mut().enumerate() {
            *p = v as u32;
        }
        let tree = &mut self.tree[..n.saturating_sub(1)];
        let mut n_tree = 0;
        for &e in &self.order[..m] {
            if n_tree == tree.len() {
                break;
            }
            let [i, j] = self.ends[e as usize];
            if unite(parent, i as usize, j as usize) {
                tree[n_tree] = e;
                n_tree += 1;
            }
        }
        n_tree
    }

    /// Postorder of each tree into `post`, rooted at its lowest unknown, children in
    /// increasing order (the tree's only visited neighbour of an unknown is its parent); each
    /// unknown's level (one more than its lower neighbours', over all channels) into `level1`
    /// as it is placed, when exactly its lower neighbours are placed. Returns the number of
    /// levels and the most lower or upper neighbours of an unknown.
    #[inline(never)]
    fn postorder(&mut self, n: usize) -> (usize, usize) {
        let stamp = self.tree_stamp;
        let (nb_ptr, nb, stamps) = (&self.nb_ptr[..n + 1], &self.nb[..], &self.stamp[..]);
        let level1 = &mut self.level1;
        level1.clear();
        level1.resize(n, 0);
        let post = &mut self.post[..n];
        // The current unknown, its parent (u32::MAX for a root: no unknown) and its next
        // channel stay in registers; the stack holds those of its ancestors.
        let mut stack = std::mem::take(&mut self.stack);
        stack.clear();
        let mut n_post = 0;
        let (mut n_levels, mut width) = (0, 0);
        for root in 0..n {
            if level1[root] != 0 {
                continue;
            }
            let (mut u, mut up, mut next) = (root, u32::MAX, nb_ptr[root] as usize);
            loop {
                let end = nb_ptr[u + 1] as usize;
                let child = nb[next..end]
                    .iter()
                    .position(|&[v, e]| v != up && stamps[e as usize] == stamp);
                if let Some(c) = child {
                    let k = next + c;
                    stack.push([u as u32, up, k as u32 + 1]);
                    (up, u) = (u as u32, nb[k][0] as usize);
                    next = nb_ptr[u] as usize;
                    continue;
                }
                let first = nb_ptr[u] as usize;
                let (mut l, mut below) = (0, 0);
                for &[v, _] in &nb[first..end] {
                    let l1 = level1[v as usize];
                    l = l.max(l1);
                    below += usize::from(l1 != 0);
                }
                width = width.max(below).max(end - first - below);
                level1[u] = l + 1;
                n_levels = n_levels.max(l + 1);
                post[n_post] = u as u32;
                n_post += 1;
                match stack.pop() {
                    Some([pu, pup, pnext]) => (u, up, next) = (pu as usize, pup, pnext as usize),
                    None => break,
                }
            }
        }
        self.stack = stack;
        (n_levels as usize, width)
    }
}

impl TreeOrder {
    /// The natural order regrouped by level (a row's level is one more than its lower
    /// neighbours'), stably: a topological order of the natural lower/upper relation, so
    /// D-ILU in it is the natural order's preconditioner, while consecutive rows of a level
    /// are independent and the triangular sweeps run on throughput instead of on the latency
    /// of each row's dependence on the row before it (a honeycomb numbered row by row:
    /// nearly every row). A function of the pattern alone.
    pub(crate) fn natural_levels(pattern: Pattern<'_>) -> Self {
        let (col_ptr, row_idx) = (pattern.col_ptr, pattern.row_idx);
        let n = col_ptr.len() - 1;
        // Column j lists the rows i > j that have j as a lower neighbour; visited in
        // increasing j, a column's level is final before it is passed to its rows.
        let mut level = vec![0u32; n];
        let mut lower = vec![0usize; n];
        let mut width = 0;
        for j in 0..n {
            let rows = &row_idx[col_ptr[j] + 1..col_ptr[j + 1]];
            width = width.max(rows.len());
            let next = level[j] + 1;
            for &i in rows {
                level[i] = level[i].max(next);
                lower[i] += 1;
            }
        }
        width = width.max(lower.iter().copied().max().unwrap_or(0));
        let n_levels = level.iter().map(|&l| l as usize + 1).max().unwrap_or(0);
        let mut start = vec![0usize; n_levels + 1];
        for &l in &level {
            start[l as usize + 1] += 1;
        }
        for l in 0..n_levels {
            start[l + 1] += start[l];
        }
        let (mut perm, mut pos) = (vec![0; n], vec![0; n]);
        for (u, &l) in level.iter().enumerate() {
            let s = &mut start[l as usize];
            perm[*s] = u;
            pos[u] = *s;
            *s += 1;
        }
        Self { perm, pos, width }
    }

    /// Builds the ordering of `pattern` for the off-diagonal values `values` (in the lower
    /// CSC's slots; the strength of a channel is `|A_ij|`). Returns `false` if the order is
    /// that of the last build (the same pattern and the same spanning tree), which it then
    /// keeps: the order is a function of the tree alone, so the result is that of a rebuild.
    pub(crate) fn build(&mut self, pattern: Pattern<'_>, values: &[f64], w: &mut Scratch) -> bool {
        let n = pattern.col_ptr.len() - 1;
        let (col_ptr, row_idx) = (pattern.col_ptr, pattern.row_idx);
        assert!(
            row_idx.len() < u32::MAX as usize && n < u32::MAX as usize,
            "tree order: pattern too large for 32-bit slots"
        );
        let same_pattern = w.col_ptr == col_ptr && w.row_idx == row_idx && self.perm.len() == n;
        if !same_pattern {
            w.set_pattern(col_ptr, row_idx);
        }
        w.sort_channels(values);
        let n_tree = w.kruskal(n);
        let tree = &w.tree[..n_tree];
        // The same tree as the last build: the same order.
        if same_pattern
            && n_tree == w.n_tree
            && tree.iter().all(|&e| w.stamp[e as usize] == w.tree_stamp)
        {
            return false;
        }
        if w.tree_stamp == u32::MAX {
            w.stamp.fill(0);
            w.tree_stamp = 0;
        }
        w.tree_stamp += 1;
        for &e in tree {
            w.stamp[e as usize] = w.tree_stamp;
        }
        w.n_tree = n_tree;
        let n_levels;
        (n_levels, self.width) = w.postorder(n);
        // A stable counting sort of the postorder by level.
        let (post, level1) = (&w.post[..n], &w.level1[..n]);
        w.start.clear();
        w.start.resize(n_levels + 1, 0);
        for &u in post {
            w.start[level1[u as usize] as usize] += 1;
        }
        for l in 0..n_levels {
            w.start[l + 1] += w.start[l];
        }
        self.perm.resize(n, 0);
        self.pos.resize(n, 0);
        for &u in post {
            let s = &mut w.start[level1[u as usize] as usize - 1];
            self.perm[*s as usize] = u as usize;
            self.pos[u as usize] = *s as usize;
            *s += 1;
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

    /// The natural levels of a grid numbered row by row: a permutation that keeps every
    /// channel's orientation (so each row keeps its lower and upper neighbours), with no
    /// channel between two consecutive positions except where a level ends; in the natural
    /// order nearly every row is joined to the row before it.
    #[test]
    fn natural_levels_keep_the_order_and_part_consecutive_rows() {
        let side = 20;
        let n = side * side;
        let mut edges = Vec::new();
        for y in 0..side {
            for x in 0..side {
                let i = (y * side + x) as u32;
                if x + 1 < side {
                    edges.push((i, i + 1));
                }
                if y + 1 < side {
                    edges.push((i, i + side as u32));
                }
            }
        }
        let pat = laplacian(n, &edges, &vec![1.0; edges.len()]);
        let a = pat.lower();
        let o = TreeOrder::natural_levels(Pattern {
            col_ptr: a.col_ptr,
            row_idx: a.row_idx,
        });
        let mut sorted = o.perm.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..n).collect::<Vec<_>>());
        for (k, &u) in o.perm.iter().enumerate() {
            assert_eq!(o.pos[u], k);
        }
        assert_eq!(o.width, 2);
        let joined = |p: &dyn Fn(u32) -> usize| {
            let mut adj = std::collections::HashSet::new();
            for &(a, b) in &edges {
                let (pa, pb) = (p(a), p(b));
                adj.insert((pa.min(pb), pa.max(pb)));
            }
            (0..n - 1).filter(|&k| adj.contains(&(k, k + 1))).count()
        };
        for &(a, b) in &edges {
            assert!(
                o.pos[a as usize] < o.pos[b as usize],
                "edge ({a}, {b}) reversed"
            );
        }
        // Levels of a row-by-row grid are its anti-diagonals: 2·side − 1 of them.
        let natural = joined(&|u| u as usize);
        let levelled = joined(&|u| o.pos[u as usize]);
        assert_eq!(natural, side * (side - 1));
        assert!(
            levelled < 2 * side - 1,
            "{levelled} consecutive pairs joined"
        );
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
