//! Hand-built thermal graphs for tests, verification and benchmarks (no pore-network crate
//! needed): a bonded granular bar ([`bar`]), a channel chain ([`chain`]) and a synthetic
//! specimen-sized graph ([`specimen`]).

pub mod bar;
pub mod chain;
pub mod specimen;

/// A 2D point [m].
pub type Point = [f64; 2];

/// Centroid of a triangle.
pub fn centroid(p: Point, q: Point, r: Point) -> Point {
    [(p[0] + q[0] + r[0]) / 3.0, (p[1] + q[1] + r[1]) / 3.0]
}

/// Area of a triangle (absolute value).
pub fn triangle_area(p: Point, q: Point, r: Point) -> f64 {
    0.5 * ((q[0] - p[0]) * (r[1] - p[1]) - (r[0] - p[0]) * (q[1] - p[1])).abs()
}

/// Distance between two points.
pub fn distance(p: Point, q: Point) -> f64 {
    (p[0] - q[0]).hypot(p[1] - q[1])
}

/// Perpendicular distance from `g` to the line through `p` and `q`.
pub fn distance_to_line(g: Point, p: Point, q: Point) -> f64 {
    let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
    ((g[0] - p[0]) * dy - (g[1] - p[1]) * dx).abs() / dx.hypot(dy)
}

/// A deterministic uniform number in [0, 1) from an integer key (the SplitMix64 finaliser):
/// synthetic geometry needs reproducible jitter, not a random stream.
pub fn hash_unit(key: u64) -> f64 {
    let mut z = key.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}
