//! Undamped natural frequencies and mode shapes from det(K - w^2 M) = 0
//! (thesis eq. 54), for any joint-space mass matrix M (symmetric positive
//! definite) and stiffness matrix K (symmetric positive semidefinite): the
//! planar arms of 5.4 as functions of q2 (Figure 75), and a spatial arm whose
//! link inertias are known, which predicts what a hammer test should find in
//! a configuration from the joint stiffness (the idea of Table 14).
//!
//! Solved as the symmetric problem L^-1 K L^-T with M = L L^T (Cholesky), so
//! the frequencies are real and the shapes M-orthonormal.

use nalgebra::{DMatrix, Matrix3, Point3, Unit, Vector3};
use thiserror::Error;

/// Errors of the eigenvalue problem, naming the matrix at fault.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModesError {
    /// Matrices of mismatched or non-square shape.
    #[error("{field} is {rows} x {cols}, expected {n} x {n}")]
    Shape {
        /// Offending matrix.
        field: &'static str,
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
        /// Expected size.
        n: usize,
    },
    /// A matrix holds NaN or infinity.
    #[error("{field} is not finite")]
    NotFinite {
        /// Offending matrix.
        field: &'static str,
    },
    /// A matrix is not symmetric.
    #[error("{field} is not symmetric")]
    NotSymmetric {
        /// Offending matrix.
        field: &'static str,
    },
    /// The mass matrix is not positive definite.
    #[error("mass matrix is not positive definite")]
    MassNotPositiveDefinite,
    /// The stiffness matrix has a negative eigenvalue.
    #[error("stiffness matrix is not positive semidefinite (eigenvalue {0:e})")]
    StiffnessIndefinite(f64),
    /// A link's inertia input is bad.
    #[error("links[{link}].{field} is invalid")]
    BadLink {
        /// 0-based link index.
        link: usize,
        /// Offending field.
        field: &'static str,
    },
}

/// One undamped mode.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// Natural frequency \[Hz\].
    pub freq_hz: f64,
    /// Mode shape in joint space, M-normalised (phi^T M phi = 1).
    pub shape: Vec<f64>,
}

fn check_square(field: &'static str, m: &DMatrix<f64>, n: usize) -> Result<(), ModesError> {
    if m.nrows() != n || m.ncols() != n {
        return Err(ModesError::Shape {
            field,
            rows: m.nrows(),
            cols: m.ncols(),
            n,
        });
    }
    if m.iter().any(|x| !x.is_finite()) {
        return Err(ModesError::NotFinite { field });
    }
    let scale = m.amax().max(f64::MIN_POSITIVE);
    if (m - m.transpose()).amax() > 1e-10 * scale {
        return Err(ModesError::NotSymmetric { field });
    }
    Ok(())
}

/// Modes of (M, K), lowest frequency first.
///
/// # Performance
/// One Cholesky and one symmetric eigen-decomposition of n x n matrices.
pub fn natural_modes(mass: &DMatrix<f64>, stiffness: &DMatrix<f64>) -> Result<Vec<Mode>, ModesError> {
    let n = mass.nrows();
    check_square("mass", mass, n)?;
    check_square("stiffness", stiffness, n)?;
    let chol = mass.clone().cholesky().ok_or(ModesError::MassNotPositiveDefinite)?;
    let l = chol.l();
    let l_inv = l.clone().try_inverse().ok_or(ModesError::MassNotPositiveDefinite)?;
    let a = &l_inv * stiffness * l_inv.transpose();
    let a = (&a + a.transpose()) * 0.5;
    let eig = a.symmetric_eigen();
    let tol = 1e-12 * eig.eigenvalues.amax().max(f64::MIN_POSITIVE);
    let mut modes: Vec<Mode> = Vec::with_capacity(n);
    for (i, &lambda) in eig.eigenvalues.iter().enumerate() {
        if lambda < -tol {
            return Err(ModesError::StiffnessIndefinite(lambda));
        }
        let phi = l_inv.transpose() * eig.eigenvectors.column(i);
        modes.push(Mode {
            freq_hz: lambda.max(0.0).sqrt() / std::f64::consts::TAU,
            shape: phi.iter().copied().collect(),
        });
    }
    modes.sort_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz));
    Ok(modes)
}

/// One moving link of a spatial serial arm in a given configuration, world
/// frame: what eq. 49-51 need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkInertia {
    /// Mass \[kg\].
    pub mass_kg: f64,
    /// Centre of mass \[m\].
    pub com_m: Point3<f64>,
    /// Inertia tensor about the centre of mass, world axes \[kg m^2\].
    pub inertia_kg_m2: Matrix3<f64>,
}

/// One revolute joint in a given configuration, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointAxis {
    /// A point on the axis \[m\].
    pub origin_m: Point3<f64>,
    /// Unit axis direction.
    pub axis: Unit<Vector3<f64>>,
}

/// Joint-space mass matrix of a spatial serial arm of revolute joints
/// (eq. 49-51): M = sum_i m_i Jv_i^T Jv_i + Jw_i^T I_i Jw_i, where link i
/// moves with joints 0..=i. `links\[i\]` is carried by `joints\[i\]`.
pub fn serial_mass_matrix(joints: &[JointAxis], links: &[LinkInertia]) -> Result<DMatrix<f64>, ModesError> {
    let n = joints.len();
    if links.len() != n {
        return Err(ModesError::Shape {
            field: "links",
            rows: links.len(),
            cols: 1,
            n,
        });
    }
    for (i, l) in links.iter().enumerate() {
        if !(l.mass_kg.is_finite() && l.mass_kg >= 0.0) {
            return Err(ModesError::BadLink {
                link: i,
                field: "mass_kg",
            });
        }
        if l.com_m.iter().any(|x| !x.is_finite()) {
            return Err(ModesError::BadLink {
                link: i,
                field: "com_m",
            });
        }
        if l.inertia_kg_m2.iter().any(|x| !x.is_finite()) {
            return Err(ModesError::BadLink {
                link: i,
                field: "inertia_kg_m2",
            });
        }
    }
    let mut m = DMatrix::zeros(n, n);
    for (i, link) in links.iter().enumerate() {
        let jv: Vec<Vector3<f64>> = (0..=i)
            .map(|j| joints[j].axis.cross(&(link.com_m - joints[j].origin_m)))
            .collect();
        for a in 0..=i {
            for b in 0..=i {
                m[(a, b)] += link.mass_kg * jv[a].dot(&jv[b])
                    + joints[a].axis.dot(&(link.inertia_kg_m2 * joints[b].axis.into_inner()));
            }
        }
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq_54_two_mass_chain() {
        // Two unit masses, springs k and k in series: w^2 = k (3 -+ sqrt 5) / 2.
        let k = 100.0;
        let m = DMatrix::identity(2, 2);
        let kk = DMatrix::from_row_slice(2, 2, &[2.0 * k, -k, -k, k]);
        let modes = natural_modes(&m, &kk).unwrap();
        let tau = std::f64::consts::TAU;
        let w1 = (k * (3.0 - 5f64.sqrt()) / 2.0).sqrt();
        let w2 = (k * (3.0 + 5f64.sqrt()) / 2.0).sqrt();
        assert!((modes[0].freq_hz * tau - w1).abs() < 1e-12);
        assert!((modes[1].freq_hz * tau - w2).abs() < 1e-12);
        let phi = DMatrix::from_fn(2, 2, |r, c| modes[c].shape[r]);
        assert!((phi.transpose() * &m * &phi - DMatrix::identity(2, 2)).norm() < 1e-12);
    }

    #[test]
    fn table_13_single_joint_k_equals_w2_i() {
        // One joint: f = sqrt(k / I) / 2 pi; Table 13 joint 2: k 9738, I 0.805.
        let modes = natural_modes(
            &DMatrix::from_element(1, 1, 0.805),
            &DMatrix::from_element(1, 1, 9738.0),
        )
        .unwrap();
        assert!((modes[0].freq_hz - 17.5).abs() < 0.05, "{}", modes[0].freq_hz);
    }

    #[test]
    fn rejects_bad_matrices() {
        let m = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let k = DMatrix::identity(2, 2);
        assert_eq!(natural_modes(&m, &k), Err(ModesError::MassNotPositiveDefinite));
        let m = DMatrix::identity(2, 2);
        let k_bad = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 0.0, 1.0]);
        assert_eq!(
            natural_modes(&m, &k_bad),
            Err(ModesError::NotSymmetric { field: "stiffness" })
        );
        let k3 = DMatrix::identity(3, 3);
        assert!(matches!(
            natural_modes(&m, &k3),
            Err(ModesError::Shape { field: "stiffness", .. })
        ));
        let kneg = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        assert!(matches!(
            natural_modes(&m, &kneg),
            Err(ModesError::StiffnessIndefinite(_))
        ));
    }

    #[test]
    fn serial_mass_matrix_of_a_pendulum_and_a_planar_arm() {
        use crate::planar::ArmParams;
        // The spatial formula reproduces the planar model of 5.4.
        let arm = ArmParams::default().underactuated().unwrap();
        let q = [0.3, -1.1, 0.7];
        let pts = arm.joint_positions_m(&q);
        let z = Unit::new_normalize(Vector3::z());
        let mut th = 0.0;
        let mut joints = Vec::new();
        let mut links = Vec::new();
        for (i, l) in arm.links().iter().enumerate() {
            th += q[i];
            let p = pts[i];
            joints.push(JointAxis {
                origin_m: Point3::new(p.x, p.y, 0.0),
                axis: z,
            });
            let c = p + nalgebra::Vector2::new(th.cos(), th.sin()) * l.com_m;
            // Planar inertia about z; other axes do not matter for z-axis joints.
            links.push(LinkInertia {
                mass_kg: l.mass_kg,
                com_m: Point3::new(c.x, c.y, 0.0),
                inertia_kg_m2: Matrix3::from_diagonal(&Vector3::new(0.1, 0.2, l.inertia_cm_kg_m2)),
            });
        }
        let m = serial_mass_matrix(&joints, &links).unwrap();
        assert!((m - arm.mass_matrix(&q)).norm() < 1e-12);
        links[1].mass_kg = f64::NAN;
        assert_eq!(
            serial_mass_matrix(&joints, &links),
            Err(ModesError::BadLink {
                link: 1,
                field: "mass_kg"
            })
        );
    }
}
