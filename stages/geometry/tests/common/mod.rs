//! Fixtures shared by the geometry crate's integration tests.
#![allow(dead_code)]

use nalgebra::Point3;

/// The 12 outward-wound triangles of a cube whose corner `i` sits at
/// `(i & 1, i >> 1 & 1, i >> 2 & 1)` edges from its low corner.
pub const CUBE_TRIANGLES: [[u32; 3]; 12] = [
    [0, 2, 1],
    [1, 2, 3],
    [4, 5, 6],
    [5, 7, 6],
    [0, 1, 4],
    [1, 5, 4],
    [2, 6, 3],
    [3, 6, 7],
    [0, 4, 2],
    [2, 4, 6],
    [1, 3, 5],
    [3, 7, 5],
];

/// The 8 corners of the axis-aligned cube with low corner `low` and edge `edge`, numbered as
/// [`CUBE_TRIANGLES`] expects.
pub fn cube_corners(low: [f64; 3], edge: f64) -> Vec<Point3<f64>> {
    (0..8)
        .map(|i| {
            let bit = |k: usize| ((i >> k) & 1) as f64;
            Point3::new(low[0] + edge * bit(0), low[1] + edge * bit(1), low[2] + edge * bit(2))
        })
        .collect()
}
