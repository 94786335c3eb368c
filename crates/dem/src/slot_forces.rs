//! Pair forces stored in the gather's order: one slot per (grain, pair) entry of the adjacency.

use std::sync::atomic::{AtomicU64, Ordering};

/// `[fx, fy, moment]` per adjacency slot \[N, N·m\], as `f64` bits.
///
/// The pair kernel writes the force on each of its two grains straight into that grain's slot
/// (grain `j` gets the negated force: exact), so the per-grain gather reads a contiguous run
/// instead of an indirect, sign-switched lookup per entry. Every slot has exactly one writer
/// per step; the parallel pair loop writes disjoint slots of other chunks' grains, which safe
/// Rust can only express through shared cells: relaxed atomic loads and stores, which on x86
/// compile to plain moves. Rayon's join orders the writes before the gather's reads, and
/// nothing is accumulated here, so the values (and the bit-identity across thread counts)
/// are those of a plain array.
#[derive(Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct SlotForces(Vec<[AtomicU64; 3]>);

impl SlotForces {
    /// `n` slots, all zero.
    pub fn zeros(n: usize) -> Self {
        Self((0..n).map(|_| Default::default()).collect())
    }

    /// Reads slot `s`.
    #[inline]
    pub fn get(&self, s: usize) -> [f64; 3] {
        read(&self.0[s])
    }

    /// The slots split at `starts[k·chunk]` for every k: the slots of each `chunk` grains, for
    /// the parallel gather, with exclusive access (plain, foldable loads instead of atomic
    /// ones). `starts` is the CSR offset array, `starts.last()` the slot count.
    pub fn chunks_mut(&mut self, starts: &[u32], chunk: usize) -> Vec<&mut [[AtomicU64; 3]]> {
        let mut rest = &mut self.0[..];
        let mut out = Vec::with_capacity(starts.len() / chunk + 1);
        let mut offset = 0usize;
        for k in (chunk..starts.len() - 1).step_by(chunk) {
            let (head, tail) = rest.split_at_mut(starts[k] as usize - offset);
            out.push(head);
            offset = starts[k] as usize;
            rest = tail;
        }
        out.push(rest);
        out
    }

    /// The slots `range`, for a contiguous gather.
    #[inline]
    pub fn run(&self, range: std::ops::Range<usize>) -> &[[AtomicU64; 3]] {
        &self.0[range]
    }
}

/// Writes the `[fx, fy, moment]` of one slot.
#[inline]
pub(crate) fn write(slot: &[AtomicU64; 3], f: [f64; 3]) {
    slot[0].store(f[0].to_bits(), Ordering::Relaxed);
    slot[1].store(f[1].to_bits(), Ordering::Relaxed);
    slot[2].store(f[2].to_bits(), Ordering::Relaxed);
}

/// The `[fx, fy, moment]` of one slot, exclusively borrowed (plain loads).
#[inline]
pub(crate) fn read_mut(slot: &mut [AtomicU64; 3]) -> [f64; 3] {
    [
        f64::from_bits(*slot[0].get_mut()),
        f64::from_bits(*slot[1].get_mut()),
        f64::from_bits(*slot[2].get_mut()),
    ]
}

/// The `[fx, fy, moment]` of one slot.
#[inline]
pub(crate) fn read(slot: &[AtomicU64; 3]) -> [f64; 3] {
    [
        f64::from_bits(slot[0].load(Ordering::Relaxed)),
        f64::from_bits(slot[1].load(Ordering::Relaxed)),
        f64::from_bits(slot[2].load(Ordering::Relaxed)),
    ]
}

impl Clone for SlotForces {
    fn clone(&self) -> Self {
        Self(
            self.0
                .iter()
                .map(|s| {
                    let [a, b, c] = read(s);
                    [a, b, c].map(|v| AtomicU64::new(v.to_bits()))
                })
                .collect(),
        )
    }
}
