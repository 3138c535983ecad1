//! JSON-able views of kinematic results for the `spindle robot` CLI: the
//! tool pose as a 4x4 matrix in metres and IK solutions in degrees with
//! their branch label (`{"pose": [[...]]}`, `{"solutions": [...]}`).

use nalgebra::Isometry3;
use serde::Serialize;

use crate::ik::IkSolution;

/// `{"pose": [[4 rows]]}`: homogeneous transform, metres.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseReport {
    /// Row-major 4x4 matrix.
    pub pose: [[f64; 4]; 4],
}

impl PoseReport {
    /// From an isometry.
    pub fn new(iso: &Isometry3<f64>) -> Self {
        let m = iso.to_homogeneous();
        let mut pose = [[0.0; 4]; 4];
        for (r, row) in pose.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = m[(r, c)];
            }
        }
        PoseReport { pose }
    }
}

/// One solution: joints in degrees and the branch label.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SolutionReport {
    /// Joint values (deg).
    pub joints_deg: Vec<f64>,
    /// Branch label, e.g. `front/up/noflip/j6+1`; `numeric` for numeric IK.
    pub branch: String,
}

/// `{"solutions": [...]}`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SolutionsReport {
    /// All solutions.
    pub solutions: Vec<SolutionReport>,
}

impl SolutionsReport {
    /// From IK solutions.
    pub fn new(solutions: &[IkSolution]) -> Self {
        SolutionsReport {
            solutions: solutions
                .iter()
                .map(|s| SolutionReport {
                    joints_deg: s.joints.iter().map(|v| v.to_degrees()).collect(),
                    branch: s.branch.map_or_else(|| "numeric".to_string(), |b| b.to_string()),
                })
                .collect(),
        }
    }
}
