//! Small 2D helpers to fill a [`crate::ThermalGraph`] from triangle arrays: centroids, areas,
//! and the face geometry (length and centroid-to-face distances) of a shared edge.

/// A 2D point \[m\].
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

/// Geometry of the face between two cells sharing the edge `p–q`, with centroids `ca`, `cb`:
/// `(length, dist_a, dist_b)` \[m\], as `SolidFaces`, `ExchangeFaces` and `DirichletFaces` take it.
pub fn face_geometry(p: Point, q: Point, ca: Point, cb: Point) -> (f64, f64, f64) {
    (
        distance(p, q),
        distance_to_line(ca, p, q),
        distance_to_line(cb, p, q),
    )
}
