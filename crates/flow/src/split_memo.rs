//! A per-VP memo of the last phase split: the split of the same masses, volume and temperature
//! is not solved again.
//!
//! Far from the pressure front the implicit EOS iteration hands a VP the same trial masses
//! `m^n + Δt·ΣF(P^k)` at every iterate (the correction moves the fluxes by far less than an ulp
//! of the mass), a VP at rest keeps its masses and volume from step to step, and the heat
//! coupling re-derives every VP's pressure (`FlowState::update_eos`) after each heat step and
//! each sliver-cluster mix although most temperatures did not change. Each of these solved the
//! split again from the previous one; now the stored split is returned.
//!
//! Why that is a valid answer: an entry is the split of exactly its key — the bit patterns of
//! `(m_q, m_p, V, T)` — with the coefficients of `T` (the memo is emptied when the fluid
//! constants change), solved to the split tolerance. The warm start it was solved from only
//! decides which point within that tolerance of the root came out, so a hit may differ from a
//! fresh solve by at most the split tolerance ([`crate::phase_split::SPLIT_REL_TOL`]), never
//! more. A miss warm-starts from the slot's split (same temperature): in the implicit EOS
//! iteration the previous iterate's, which is closer to the new trial masses than the level-n
//! state, so fewer Newton steps are needed.

//!
//! Determinism: a VP's memo only depends on the sequence of splits asked for that VP, which is
//! fixed (each VP is handled by one rayon task per pass), so results stay independent of the
//! thread count. The memo is part of the state for cloning and (de)serialisation, so a run
//! resumed from a checkpoint continues bit-identically.
//!
//! One slot per VP behind its own (uncontended) mutex: [`crate::FlowState::split_at`] takes
//! `&self` and is called from the parallel EOS pass; the lock keeps a slot from being read
//! half-written should two threads ever meet on one VP (a busy slot is bypassed). No `unsafe`.

use std::sync::{Mutex, MutexGuard};

use crate::phase_split::{EdgeState, PhaseSplit};

/// Bit patterns of `(m_q, m_p, V, T)`: what a split is the split of.
pub(crate) type MemoKey = [u64; 4];

/// One VP's memo: the key of the stored split, the split, and lookup counts.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
struct Slot {
    valid: bool,
    key: MemoKey,
    split: PhaseSplit,
    hits: u64,
    misses: u64,
}

impl Default for Slot {
    fn default() -> Self {
        Self {
            valid: false,
            key: [0; 4],
            split: PhaseSplit {
                pressure: 0.0,
                alpha_q: 0.0,
                alpha_p: 0.0,
                rho_q: 0.0,
                rho_p: 0.0,
                bulk_modulus: 0.0,
                bulk_modulus_q: 0.0,
                bulk_modulus_p: 0.0,
                dp_dm_q: 0.0,
                dp_dm_p: 0.0,
                edge: EdgeState::Normal,
                iterations: 0,
            },
            hits: 0,
            misses: 0,
        }
    }
}

/// Outcome of a memo lookup.
pub(crate) enum Found<'a> {
    /// The stored split of the same key.
    Hit(PhaseSplit),
    /// No split for this key; the slot is held for [`Vacant::fill`].
    Vacant(Vacant<'a>),
    /// No slot for this VP (memo not sized) or the slot is busy: solve without the memo.
    Unavailable,
}

/// A locked slot waiting for the split of its key.
pub(crate) struct Vacant<'a>(MutexGuard<'a, Slot>);

impl Vacant<'_> {
    /// The slot's previous split and its key, if any (a warm start for the new one).
    #[inline]
    pub fn last(&self) -> Option<(&MemoKey, &PhaseSplit)> {
        self.0.valid.then_some((&self.0.key, &self.0.split))
    }

    /// Stores `s` as the split of `key`.
    #[inline]
    pub fn fill(mut self, key: &MemoKey, s: &PhaseSplit) {
        let slot = &mut *self.0;
        slot.valid = true;
        slot.key = *key;
        slot.split = *s;
    }
}

/// Per-VP memo of the last phase split (see the module docs).
#[derive(Debug, Default)]
pub(crate) struct SplitMemo {
    slots: Vec<Mutex<Slot>>,
}

/// A slot's content, also when a thread panicked while holding it (the data is plain `Copy`).
fn read(s: &Mutex<Slot>) -> Slot {
    match s.lock() {
        Ok(g) => *g,
        Err(p) => *p.into_inner(),
    }
}

impl SplitMemo {
    /// Makes the memo hold `n` empty slots (drops every stored split).
    pub fn reset(&mut self, n: usize) {
        self.slots.clear();
        self.slots.resize_with(n, || Mutex::new(Slot::default()));
    }

    /// Number of slots (0 until sized by [`SplitMemo::reset`]).
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Looks up VP `i`'s stored split for `key`.
    #[inline]
    pub fn find(&self, i: usize, key: &MemoKey) -> Found<'_> {
        let Some(slot) = self.slots.get(i) else {
            return Found::Unavailable;
        };
        let Ok(mut slot) = slot.try_lock() else {
            return Found::Unavailable;
        };
        if slot.valid && slot.key == *key {
            slot.hits += 1;
            return Found::Hit(slot.split);
        }
        slot.misses += 1;
        Found::Vacant(Vacant(slot))
    }

    /// Stores `s` as VP `i`'s split of `key` (no lock: exclusive access; ignored if the memo
    /// is not sized).
    #[inline]
    pub fn put(&mut self, i: usize, key: &MemoKey, s: &PhaseSplit) {
        if let Some(slot) = self.slots.get_mut(i) {
            let slot = match slot.get_mut() {
                Ok(g) => g,
                Err(p) => p.into_inner(),
            };
            slot.valid = true;
            slot.key = *key;
            slot.split = *s;
        }
    }

    /// `(hits, misses)` summed over the slots.
    pub fn stats(&self) -> (u64, u64) {
        self.slots
            .iter()
            .map(read)
            .fold((0, 0), |(h, m), s| (h + s.hits, m + s.misses))
    }
}

impl Clone for SplitMemo {
    fn clone(&self) -> Self {
        Self {
            slots: self.slots.iter().map(|s| Mutex::new(read(s))).collect(),
        }
    }
}

impl PartialEq for SplitMemo {
    /// Same stored splits (the lookup counts are diagnostics and ignored).
    fn eq(&self, o: &Self) -> bool {
        self.slots.len() == o.slots.len()
            && self.slots.iter().zip(&o.slots).all(|(a, b)| {
                let (a, b) = (read(a), read(b));
                a.valid == b.valid && (!a.valid || (a.key == b.key && a.split == b.split))
            })
    }
}

impl serde::Serialize for SplitMemo {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let v: Vec<Slot> = self.slots.iter().map(read).collect();
        v.serialize(s)
    }
}

impl<'de> serde::Deserialize<'de> for SplitMemo {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Vec::<Slot>::deserialize(d)?;
        Ok(Self {
            slots: v.into_iter().map(Mutex::new).collect(),
        })
    }
}
