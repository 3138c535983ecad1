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
        .map(|&(a, b)| Cluster {
            nodes: ((a - 1)..b).collect(),
            tool: None,
        })
        .collect()
}

/// A configuration-consistent sequencing case of our own size: `tasks` grinding
/// positions at seeded random places on a 400 x 300 x 100 mm part, each with
/// `angles` tool angles about the spindle axis x `branches` IK branches.
///
/// Leg time between configurations (task t, angle a, branch b) and (u, a', b'):
/// max(distance / 0.5 m/s, |a - a'| / 3 rad/s) + 0.25 s per branch change, plus
/// half of each end's posture penalty (0.1 s per rad away from a per-task
/// preferred angle, and 0.05 s per branch index): symmetric and, like real
/// movement times, favouring some configurations over others per task.
pub fn configuration_case(tasks: usize, angles: usize, branches: usize, seed: u64) -> crate::gtsp::GtspProblem {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let pos: Vec<[f64; 3]> = (0..tasks)
        .map(|_| {
            [
                rng.random_range(0.0..0.4),
                rng.random_range(0.0..0.3),
                rng.random_range(0.0..0.1),
            ]
        })
        .collect();
    let preferred: Vec<f64> = (0..tasks)
        .map(|_| rng.random_range(0.0..std::f64::consts::TAU))
        .collect();
    let per_task = angles * branches;
    let config = |k: usize| (k / per_task, (k % per_task) / branches, k % branches);
    let angle = |a: usize| std::f64::consts::TAU * a as f64 / angles as f64;
    let wrap = |d: f64| {
        let d = d.rem_euclid(std::f64::consts::TAU);
        d.min(std::f64::consts::TAU - d)
    };
    let penalty = |t: usize, a: usize, b: usize| 0.1 * wrap(angle(a) - preferred[t]) + 0.05 * b as f64;
    let n = tasks * per_task;
    let costs = CostMatrix::from_fn(n, |i, j| {
        let ((t, a, b), (u, a2, b2)) = (config(i), config(j));
        let dist =
            ((pos[t][0] - pos[u][0]).powi(2) + (pos[t][1] - pos[u][1]).powi(2) + (pos[t][2] - pos[u][2]).powi(2))
                .sqrt();
        let motion = (dist / 0.5).max(wrap(angle(a) - angle(a2)) / 3.0) + if b != b2 { 0.25 } else { 0.0 };
        motion + 0.5 * (penalty(t, a, b) + penalty(u, a2, b2))
    })
    .expect("finite costs");
    let sets = (0..tasks)
        .map(|t| (t * per_task..(t + 1) * per_task).collect())
        .collect();
    crate::gtsp::GtspProblem::new(costs, sets).expect("disjoint sets")
}

/// Our stand-in for the real case of thesis 4.3 (Figure 47, Table 11): 19
/// grinding positions whose coordinates the thesis does not give, laid out
/// so that Table 11's clusters are geometric groups: {1}, {10} (central
/// spot), {2,3,4,11,12} (top left), {5-9} (side face x = 0), {13-19} (top
/// right, 19 on the pyramid tip). Positions in m.
pub const REAL_CASE_POINTS_M: [[f64; 3]; 19] = [
    [0.10, 0.02, 0.12],
    [0.04, 0.06, 0.10],
    [0.08, 0.08, 0.10],
    [0.12, 0.06, 0.10],
    [0.00, 0.04, 0.03],
    [0.00, 0.09, 0.05],
    [0.00, 0.14, 0.03],
    [0.00, 0.19, 0.05],
    [0.00, 0.24, 0.03],
    [0.15, 0.15, 0.11],
    [0.05, 0.11, 0.10],
    [0.10, 0.12, 0.10],
    [0.20, 0.18, 0.10],
    [0.24, 0.20, 0.10],
    [0.26, 0.16, 0.10],
    [0.22, 0.24, 0.10],
    [0.27, 0.25, 0.10],
    [0.30, 0.21, 0.10],
    [0.25, 0.21, 0.16],
];

/// Movement-time stand-in for the real case until the motion stage's costs
/// exist: distance / 0.5 m/s plus 0.15 s to reorient the tool between the side
/// face (z < 0.08 m) and the top.
pub fn real_case_costs() -> CostMatrix {
    let p = &REAL_CASE_POINTS_M;
    CostMatrix::from_fn(19, |i, j| {
        let d = ((p[i][0] - p[j][0]).powi(2) + (p[i][1] - p[j][1]).powi(2) + (p[i][2] - p[j][2]).powi(2)).sqrt();
        let reorient = if (p[i][2] < 0.08) != (p[j][2] < 0.08) {
            0.15
        } else {
            0.0
        };
        d / 0.5 + reorient
    })
    .expect("finite costs")
}

/// Table 11's clusters (0-based ids).
pub fn table_11_clusters() -> Vec<Cluster> {
    let groups: [&[usize]; 5] = [
        &[1],
        &[10],
        &[2, 3, 4, 11, 12],
        &[5, 6, 7, 8, 9],
        &[13, 14, 15, 16, 17, 18, 19],
    ];
    groups
        .iter()
        .map(|g| Cluster {
            nodes: g.iter().map(|v| v - 1).collect(),
            tool: None,
        })
        .collect()
}

/// A seeded TSPLIB-class instance (EUC_2D: nint of the distance) of `n` points in a
/// 10^4 square: uniform, or `clustered` in squares of side 1,200 around n / 10 centres.
pub fn random_euclidean(n: usize, seed: u64, clustered: bool) -> CostMatrix {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let centres: Vec<(f64, f64)> = (0..(n / 10).max(1))
        .map(|_| (rng.random_range(0.0..10_000.0), rng.random_range(0.0..10_000.0)))
        .collect();
    let pts: Vec<(f64, f64)> = (0..n)
        .map(|_| {
            if clustered {
                let (cx, cy) = centres[rng.random_range(0..centres.len())];
                (
                    cx + rng.random_range(-600.0..600.0),
                    cy + rng.random_range(-600.0..600.0),
                )
            } else {
                (
                    rng.random_range(0.0..10_000.0f64).round(),
                    rng.random_range(0.0..10_000.0f64).round(),
                )
            }
        })
        .collect();
    CostMatrix::from_fn(n, |i, j| {
        ((pts[i].0 - pts[j].0).hypot(pts[i].1 - pts[j].1) + 0.5).floor()
    })
    .expect("distances are finite")
}
