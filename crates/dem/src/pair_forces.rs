//! Each pair's force on its two grains, and the per-grain adjacency the gather reads them by.

use crate::contact_law::Interaction;

/// Per grain, its pairs in ascending pair order, which is the fixed summation order of the
/// gather (the same on any thread count).
///
/// Pairs are sorted by `(i, j)`, so a grain `g`'s pairs `(h, g)`, `h < g`, all come before its
/// pairs `(g, j)`, and the latter are contiguous in the pair list. The gather therefore reads
/// first the pairs in which `g` is the second grain (listed by index, in ascending order),
/// then the range of pairs in which it is the first grain, from one pair-ordered force array
/// `[fx, fy, m_i, m_j]` that the pair loop writes with plain stores, each pair its own entry.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct PairAdjacency {
    /// Pairs with grain `g` as first grain: `first[g]..first[g + 1]` (`n + 1` entries).
    pub first: Vec<u32>,
    /// Pairs with grain `g` as second grain: `second[second_start[g]..second_start[g + 1]]`.
    pub second_start: Vec<u32>,
    pub second: Vec<u32>,
}

impl PairAdjacency {
    /// The adjacency of `n` grains and their `pairs` (sorted by `(i, j)`).
    pub fn new(pairs: &[Interaction], n: usize) -> Self {
        debug_assert!(pairs
            .windows(2)
            .all(|w| (w[0].i, w[0].j) < (w[1].i, w[1].j)));
        let mut first = vec![0u32; n + 1];
        let mut second_start = vec![0u32; n + 1];
        for c in pairs {
            first[c.i as usize + 1] += 1;
            second_start[c.j as usize + 1] += 1;
        }
        for g in 0..n {
            first[g + 1] += first[g];
            second_start[g + 1] += second_start[g];
        }
        let mut fill = second_start.clone();
        let mut second = vec![0u32; pairs.len()];
        for (k, c) in pairs.iter().enumerate() {
            let s = &mut fill[c.j as usize];
            second[*s as usize] = k as u32;
            *s += 1;
        }
        Self {
            first,
            second_start,
            second,
        }
    }
}
