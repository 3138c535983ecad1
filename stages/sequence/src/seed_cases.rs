//! Our own 22-point case for thesis 4.2 (Tables 9-10), whose point
//! coordinates the thesis does not publish: 22 grinding positions on a
//! 400 x 300 mm part in five groups matching Table 9's clusters, plus two
//! safe home positions above the part for Test 5. Costs are nint of the
//! Euclidean distance in mm (the thesis' generic unit u). Ids here are the
//! thesis' 1-based numbers minus one.

use crate::matrix::CostMatrix;
use crate::problem::Cluster;

/// Positions 1-22 (x, y, z in mm), in the thesis' numbering order.
pub const POINTS_MM: [[f64; 3]; 22] = [
    [10.0, 10.0, 0.0],
    [60.0, -30.0, 0.0],
    [-20.0, 70.0, 5.0],
    [80.0, 40.0, 0.0],
    [170.0, -40.0, 0.0],
    [110.0, 80.0, 10.0],
    [230.0, -10.0, 0.0],
    [120.0, -60.0, 5.0],
    [280.0, 40.0, 0.0],
    [330.0, 90.0, 0.0],
    [350.0, 10.0, 5.0],
    [300.0, 140.0, 10.0],
    [260.0, 100.0, 0.0],
    [390.0, 60.0, 0.0],
    [230.0, 210.0, 0.0],
    [180.0, 260.0, 5.0],
    [150.0, 190.0, 0.0],
    [260.0, 280.0, 10.0],
    [120.0, 240.0, 0.0],
    [40.0, 160.0, 0.0],
    [-10.0, 200.0, 5.0],
    [90.0, 130.0, 0.0],
];

/// The two safe home positions of Test 5 (x, y, z in mm).
pub const HOMES_MM: [[f64; 3]; 2] = [[-100.0, -100.0, 300.0], [450.0, 300.0, 300.0]];

fn nint_distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    (d + 0.5).floor()
}

/// Costs between the 22 positions.
pub fn twenty_two_points() -> CostMatrix {
    CostMatrix::from_fn(22, |i, j| nint_distance(&POINTS_MM[i], &POINTS_MM[j])).expect("finite distances")
}

/// Costs between the 22 positions and the two homes (ids 22 and 23).
pub fn twenty_two_points_with_homes() -> CostMatrix {
    let all: Vec<[f64; 3]> = POINTS_MM.iter().chain(HOMES_MM.iter()).copied().collect();
    CostMatrix::from_fn(24, |i, j| nint_distance(&all[i], &all[j])).expect("finite distances")
}

/// Table 9: clusters {1-4}, {5-8}, {9-14}, {15-19}, {20-22} (0-based ids).
pub fn table_9_clusters() -> Vec<Cluster> {
    [(1, 4), (5, 8), (9, 14), (15, 19), (20, 22)]
        .iter()
        .map(|&(a, b)| Cluster { nodes: ((a - 1)..b).collect(), tool: None })
        .collect()
}
