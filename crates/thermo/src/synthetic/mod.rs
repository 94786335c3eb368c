//! Hand-built thermal graphs for tests, verification and benchmarks (no pore-network crate
//! needed): a bonded granular bar ([`bar`]), a channel chain ([`chain`]) and a synthetic
//! specimen-sized graph ([`specimen`]).

pub mod bar;
pub mod chain;
pub mod specimen;

pub use crate::geometry::{centroid, distance, distance_to_line, triangle_area, Point};

/// A deterministic uniform number in [0, 1) from an integer key (the SplitMix64 finaliser):
/// synthetic geometry needs reproducible jitter, not a random stream.
pub fn hash_unit(key: u64) -> f64 {
    let mut z = key.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}
