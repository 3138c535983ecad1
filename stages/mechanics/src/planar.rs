//! Planar serial arms with compliant joints, thesis 5.4.1 and Appendix A.2:
//! the 3-DOF under-actuated arm (joints 1-2 active, joint 3 passive with a
//! torsional spring k3 and its centre of mass on the joint axis, l3 = 0) and
//! its fully actuated 2-DOF equivalent (joint 3 locked, Table 15).
//!
//! The model is the Lagrangian one of eq. 48-53 for any number of links in
//! the vertical x-y plane (gravity along -y):
//! M(q) q'' + C(q, q') q' + K (q - q_rest) + G(q) = tau, with
//! M_jk = sum_{i >= max(j,k)} m_i (c_i - p_j).(c_i - p_k) + I_i (I_i about
//! the centre of mass c_i, p_j the joint positions), C from the Christoffel
//! symbols of M (so M' - 2C is skew and free motion conserves energy), and
//! G_j = g sum_{i >= j} m_i (c_i - p_j)_x. For three links with l3 = 0 these
//! are exactly the matrices printed in A.2 (eq. 66, 70).
//!
//! Table 15 gives I_1 and I_2 about the joint end (m a^2 / 3) while A.2 adds
//! m l^2 again, which would count the offset twice; we read Table 15 as the
//! uniform rods it describes, so the centroidal inertias are m a^2 / 12, and
//! the 2-DOF link 2' is links 2 and 3 welded (l'_2 and I'_2 of Table 15 about
//! joint 2). The thesis' C of eq. 67 carries k3 in its last entry, a misprint
//! for the stiffness term; we use the Christoffel form.

use nalgebra::{DMatrix, DVector, Vector2};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Errors in arm parameters or arguments, naming the field at fault.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ArmError {
    /// A parameter must be finite and > 0.
    #[error("{field} must be finite and > 0 (got {value})")]
    NotPositive {
        /// Offending field (with index).
        field: String,
        /// Its value.
        value: f64,
    },
    /// A parameter must be finite and >= 0.
    #[error("{field} must be finite and >= 0 (got {value})")]
    Negative {
        /// Offending field (with index).
        field: String,
        /// Its value.
        value: f64,
    },
    /// Vectors of different lengths.
    #[error("{field} has {got} entries, expected {expected}")]
    Length {
        /// Offending field.
        field: &'static str,
        /// Entries given.
        got: usize,
        /// Entries expected.
        expected: usize,
    },
    /// A numeric argument is NaN or infinite.
    #[error("{field} is not finite")]
    NotFinite {
        /// Offending field.
        field: &'static str,
    },
    /// An empty or inverted frequency range.
    #[error("frequency range: {0}")]
    FrequencyRange(String),
    /// The flat outputs of eq. 56 need a 3-link arm with l3 = 0.
    #[error("flatness (eq. 55-57) needs 3 links with the last centre of mass on joint 3 (l3 = 0)")]
    NotFlat,
    /// The eigenvalue problem of eq. 54 failed.
    #[error(transparent)]
    Modes(#[from] crate::modes::ModesError),
    /// The ODE integrator failed.
    #[error("integration failed: {0}")]
    Integration(String),
}

/// One rigid link of a planar arm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanarLink {
    /// Mass m_i \[kg\].
    pub mass_kg: f64,
    /// Length a_i from its joint to the next joint (or the end effector) \[m\].
    pub length_m: f64,
    /// Distance l_i of the centre of mass from its joint, along the link \[m\].
    pub com_m: f64,
    /// Inertia about the centre of mass, normal to the plane \[kg m^2\].
    pub inertia_cm_kg_m2: f64,
}

/// A planar serial arm of revolute joints about z, in the vertical plane.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarArm {
    links: Vec<PlanarLink>,
    stiffness_n_m_per_rad: Vec<f64>,
    gravity_m_s2: f64,
}

/// 2D cross product a x b (z component).
fn cross2(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

fn positive(field: String, value: f64) -> Result<f64, ArmError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ArmError::NotPositive { field, value })
    }
}

fn non_negative(field: String, value: f64) -> Result<f64, ArmError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(ArmError::Negative { field, value })
    }
}

/// Checks that `values` has `n` finite entries.
pub(crate) fn check_vec(field: &'static str, values: &[f64], n: usize) -> Result<(), ArmError> {
    if values.len() != n {
        return Err(ArmError::Length {
            field,
            got: values.len(),
            expected: n,
        });
    }
    if values.iter().any(|x| !x.is_finite()) {
        return Err(ArmError::NotFinite { field });
    }
    Ok(())
}

impl PlanarArm {
    /// Builds an arm; masses and lengths must be > 0, centre-of-mass offsets,
    /// centroidal inertias, stiffnesses and gravity >= 0.
    pub fn new(links: Vec<PlanarLink>, stiffness_n_m_per_rad: Vec<f64>, gravity_m_s2: f64) -> Result<Self, ArmError> {
        if links.is_empty() {
            return Err(ArmError::Length {
                field: "links",
                got: 0,
                expected: 1,
            });
        }
        for (i, l) in links.iter().enumerate() {
            positive(format!("links[{i}].mass_kg"), l.mass_kg)?;
            positive(format!("links[{i}].length_m"), l.length_m)?;
            non_negative(format!("links[{i}].com_m"), l.com_m)?;
            non_negative(format!("links[{i}].inertia_cm_kg_m2"), l.inertia_cm_kg_m2)?;
        }
        if stiffness_n_m_per_rad.len() != links.len() {
            return Err(ArmError::Length {
                field: "stiffness_n_m_per_rad",
                got: stiffness_n_m_per_rad.len(),
                expected: links.len(),
            });
        }
        for (i, &k) in stiffness_n_m_per_rad.iter().enumerate() {
            positive(format!("stiffness_n_m_per_rad[{i}]"), k)?;
        }
        non_negative("gravity_m_s2".into(), gravity_m_s2)?;
        Ok(Self {
            links,
            stiffness_n_m_per_rad,
            gravity_m_s2,
        })
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.links.len()
    }

    /// The links.
    pub fn links(&self) -> &[PlanarLink] {
        &self.links
    }

    /// Joint stiffnesses \[N m/rad\].
    pub fn stiffness_n_m_per_rad(&self) -> &[f64] {
        &self.stiffness_n_m_per_rad
    }

    /// Gravity \[m/s^2\] along -y.
    pub fn gravity_m_s2(&self) -> f64 {
        self.gravity_m_s2
    }

    /// Joint positions p_0..p_{n-1}, the end effector p_n and the centres of
    /// mass c_0..c_{n-1} for joint angles `q`.
    fn frames(&self, q: &[f64]) -> (Vec<Vector2<f64>>, Vec<Vector2<f64>>) {
        let mut p = Vector2::zeros();
        let mut th = 0.0;
        let mut joints = Vec::with_capacity(self.dof() + 1);
        let mut coms = Vec::with_capacity(self.dof());
        for (l, &qi) in self.links.iter().zip(q) {
            joints.push(p);
            th += qi;
            let u = Vector2::new(th.cos(), th.sin());
            coms.push(p + u * l.com_m);
            p += u * l.length_m;
        }
        joints.push(p);
        (joints, coms)
    }

    /// Joint positions and the end effector (last entry) \[m\].
    pub fn joint_positions_m(&self, q: &[f64]) -> Vec<Vector2<f64>> {
        self.frames(q).0
    }

    /// End-effector position (end of the last link) \[m\].
    pub fn end_effector_m(&self, q: &[f64]) -> Vector2<f64> {
        *self.frames(q).0.last().expect("an arm has a link")
    }

    /// 2 x n Jacobian of the end-effector position.
    pub fn end_effector_jacobian(&self, q: &[f64]) -> DMatrix<f64> {
        let (p, _) = self.frames(q);
        let e = p[self.dof()];
        DMatrix::from_fn(2, self.dof(), |r, j| {
            let d = e - p[j];
            if r == 0 {
                -d.y
            } else {
                d.x
            }
        })
    }

    /// Mass matrix M(q) (eq. 49-51, 66).
    pub fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64> {
        let n = self.dof();
        let (p, c) = self.frames(q);
        DMatrix::from_fn(n, n, |j, k| {
            (j.max(k)..n)
                .map(|i| {
                    let l = &self.links[i];
                    l.mass_kg * (c[i] - p[j]).dot(&(c[i] - p[k])) + l.inertia_cm_kg_m2
                })
                .sum()
        })
    }

    /// dM/dq_l, analytic: d(c_i - p_j)/dq_l = z x (c_i - p_max(j,l)) for l <= i.
    pub fn mass_matrix_derivative(&self, q: &[f64], l: usize) -> DMatrix<f64> {
        let n = self.dof();
        let (p, c) = self.frames(q);
        DMatrix::from_fn(n, n, |j, k| {
            (j.max(k).max(l)..n)
                .map(|i| {
                    let r = |a: usize| c[i] - p[a];
                    self.links[i].mass_kg * (cross2(&r(j.max(l)), &r(k)) + cross2(&r(k.max(l)), &r(j)))
                })
                .sum()
        })
    }

    /// Coriolis and centrifugal matrix C(q, q') from the Christoffel symbols
    /// of M, so that M' - 2C is skew-symmetric.
    pub fn coriolis(&self, q: &[f64], qd: &[f64]) -> DMatrix<f64> {
        let n = self.dof();
        let dm: Vec<DMatrix<f64>> = (0..n).map(|l| self.mass_matrix_derivative(q, l)).collect();
        DMatrix::from_fn(n, n, |k, j| {
            (0..n)
                .map(|i| 0.5 * (dm[i][(k, j)] + dm[j][(k, i)] - dm[k][(i, j)]) * qd[i])
                .sum()
        })
    }

    /// Gravity torques G(q) (eq. 70).
    pub fn gravity(&self, q: &[f64]) -> DVector<f64> {
        let n = self.dof();
        let (p, c) = self.frames(q);
        DVector::from_fn(n, |j, _| {
            self.gravity_m_s2 * (j..n).map(|i| self.links[i].mass_kg * (c[i].x - p[j].x)).sum::<f64>()
        })
    }

    /// Joint stiffness matrix diag(k) for vibration analysis (eq. 69).
    pub fn stiffness_matrix(&self) -> DMatrix<f64> {
        DMatrix::from_diagonal(&DVector::from_column_slice(&self.stiffness_n_m_per_rad))
    }

    /// Kinetic energy 1/2 q'^T M q' \[J\].
    pub fn kinetic_energy_j(&self, q: &[f64], qd: &[f64]) -> f64 {
        let v = DVector::from_column_slice(qd);
        0.5 * (v.transpose() * self.mass_matrix(q) * &v)[(0, 0)]
    }

    /// Gravitational energy of the links \[J\] (zero at y = 0).
    pub fn gravity_energy_j(&self, q: &[f64]) -> f64 {
        let (_, c) = self.frames(q);
        self.links
            .iter()
            .zip(&c)
            .map(|(l, ci)| l.mass_kg * self.gravity_m_s2 * ci.y)
            .sum()
    }
}

/// How the links of Table 15 are idealised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct ArmParams {
    /// Masses m_1, m_2, m_3 \[kg\] (Table 17), each > 0.
    pub masses_kg: [f64; 3],
    /// Lengths a_1, a_2, a_3 \[m\] (Table 17), each > 0.
    pub lengths_m: [f64; 3],
    /// Joint stiffnesses k_1, k_2, k_3 \[N m/rad\] (Table 17), each > 0
    /// (k_3: the passive spring).
    pub stiffness_n_m_per_rad: [f64; 3],
    /// Gravity \[m/s^2\] along -y in the arm's plane; 0 for a horizontal arm.
    pub gravity_m_s2: f64,
}

impl Default for ArmParams {
    fn default() -> Self {
        Self {
            masses_kg: [3.0, 2.0, 3.0],
            lengths_m: [0.5, 0.5, 0.4],
            stiffness_n_m_per_rad: [1e4, 1e4, 2.0],
            gravity_m_s2: 9.81,
        }
    }
}

impl ArmParams {
    /// The under-actuated 3-DOF arm of Table 15: uniform rods, links 1-2
    /// pivoted at an end (l_i = a_i / 2), link 3 pivoted at its centre (l3 = 0).
    pub fn underactuated(&self) -> Result<PlanarArm, ArmError> {
        let [m1, m2, m3] = self.masses_kg;
        let [a1, a2, a3] = self.lengths_m;
        let rod = |m: f64, a: f64, com: f64| PlanarLink {
            mass_kg: m,
            length_m: a,
            com_m: com,
            inertia_cm_kg_m2: m * a * a / 12.0,
        };
        PlanarArm::new(
            vec![rod(m1, a1, a1 / 2.0), rod(m2, a2, a2 / 2.0), rod(m3, a3, 0.0)],
            self.stiffness_n_m_per_rad.to_vec(),
            self.gravity_m_s2,
        )
    }

    /// The fully actuated 2-DOF equivalent of Table 15: link 2' = links 2 and
    /// 3 welded at q3 = 0, l'_2 = (a2 m3 + l2 m2) / (m2 + m3),
    /// I'_2 = I_2 + I_3 + m3 a2^2 about joint 2, end effector at a2 + a3.
    pub fn fully_actuated(&self) -> Result<PlanarArm, ArmError> {
        let [m1, m2, m3] = self.masses_kg;
        let [a1, a2, a3] = self.lengths_m;
        let l2 = a2 / 2.0;
        let i2_joint = m2 * a2 * a2 / 3.0;
        let i3 = m3 * a3 * a3 / 12.0;
        let m2p = m2 + m3;
        let l2p = (a2 * m3 + l2 * m2) / m2p;
        let i2p_joint = i2_joint + i3 + m3 * a2 * a2;
        PlanarArm::new(
            vec![
                PlanarLink {
                    mass_kg: m1,
                    length_m: a1,
                    com_m: a1 / 2.0,
                    inertia_cm_kg_m2: m1 * a1 * a1 / 12.0,
                },
                PlanarLink {
                    mass_kg: m2p,
                    length_m: a2 + a3,
                    com_m: l2p,
                    inertia_cm_kg_m2: i2p_joint - m2p * l2p * l2p,
                },
            ],
            self.stiffness_n_m_per_rad[..2].to_vec(),
            self.gravity_m_s2,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm() -> PlanarArm {
        ArmParams::default().underactuated().unwrap()
    }

    #[test]
    fn eq_66_mass_matrix_matches_appendix_a2() {
        let p = ArmParams::default();
        let [m1, m2, m3] = p.masses_kg;
        let [a1, a2, a3] = p.lengths_m;
        let (l1, l2) = (a1 / 2.0, a2 / 2.0);
        let (i1, i2, i3) = (m1 * a1 * a1 / 12.0, m2 * a2 * a2 / 12.0, m3 * a3 * a3 / 12.0);
        for q2 in [-2.0f64, -0.3, 0.0, 0.7, 1.9] {
            let q = [0.4, q2, -0.6];
            let j1 = a1 * q2.cos() * (a2 * m3 + l2 * m2);
            let m11 = i1 + i2 + i3 + a1 * a1 * (m2 + m3) + a2 * a2 * m3 + l1 * l1 * m1 + l2 * l2 * m2 + 2.0 * j1;
            let m12 = i2 + i3 + a2 * a2 * m3 + l2 * l2 * m2 + j1;
            let m22 = i2 + i3 + a2 * a2 * m3 + l2 * l2 * m2;
            let expect = DMatrix::from_row_slice(3, 3, &[m11, m12, i3, m12, m22, i3, i3, i3, i3]);
            let m = arm().mass_matrix(&q);
            assert!((&m - &expect).norm() < 1e-12, "{m} vs {expect}");
            // Symmetric positive definite.
            assert!((&m - m.transpose()).norm() < 1e-15);
            assert!(m.clone().cholesky().is_some());
            // Coriolis of eq. 67 (first two rows; the printed k3 is a misprint).
            let j2 = a1 * q2.sin() * (a2 * m3 + l2 * m2);
            let qd = [0.8, -1.1, 0.5];
            let c = arm().coriolis(&q, &qd);
            let c67 = DMatrix::from_row_slice(
                3,
                3,
                &[
                    -j2 * qd[1],
                    -j2 * (qd[0] + qd[1]),
                    0.0,
                    j2 * qd[0],
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                ],
            );
            assert!((&c - &c67).norm() < 1e-12, "{c} vs {c67}");
            // Gravity of eq. 70.
            let g = 9.81;
            let q12 = q[0] + q[1];
            let g70 = [
                g * ((a1 * m2 + a1 * m3 + l1 * m1) * q[0].cos() + (a2 * m3 + l2 * m2) * q12.cos()),
                g * (a2 * m3 + l2 * m2) * q12.cos(),
                0.0,
            ];
            let gq = arm().gravity(&q);
            for r in 0..3 {
                assert!((gq[r] - g70[r]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn table_15_two_dof_equals_locked_three_dof() {
        let p = ArmParams::default();
        let ua = p.underactuated().unwrap();
        let fa = p.fully_actuated().unwrap();
        for q2 in [-2.1, 0.0, 1.0] {
            let m3 = ua.mass_matrix(&[0.3, q2, 0.0]);
            let m2 = fa.mass_matrix(&[0.3, q2]);
            assert!((m3.view((0, 0), (2, 2)) - &m2).norm() < 1e-12);
            let g3 = ua.gravity(&[0.3, q2, 0.0]);
            let g2 = fa.gravity(&[0.3, q2]);
            assert!((g3.rows(0, 2) - &g2).norm() < 1e-12);
            assert!((ua.end_effector_m(&[0.3, q2, 0.0]) - fa.end_effector_m(&[0.3, q2])).norm() < 1e-15);
        }
    }

    #[test]
    fn mass_matrix_derivative_matches_finite_difference() {
        // A general arm (l3 != 0) exercises every term.
        let a = PlanarArm::new(
            vec![
                PlanarLink {
                    mass_kg: 2.0,
                    length_m: 0.6,
                    com_m: 0.2,
                    inertia_cm_kg_m2: 0.05,
                },
                PlanarLink {
                    mass_kg: 1.5,
                    length_m: 0.4,
                    com_m: 0.3,
                    inertia_cm_kg_m2: 0.02,
                },
                PlanarLink {
                    mass_kg: 0.7,
                    length_m: 0.3,
                    com_m: 0.1,
                    inertia_cm_kg_m2: 0.01,
                },
            ],
            vec![1.0, 1.0, 1.0],
            9.81,
        )
        .unwrap();
        let q = [0.2, -0.9, 1.3];
        let h = 1e-6;
        for l in 0..3 {
            let mut qp = q;
            let mut qm = q;
            qp[l] += h;
            qm[l] -= h;
            let fd = (a.mass_matrix(&qp) - a.mass_matrix(&qm)) / (2.0 * h);
            assert!((a.mass_matrix_derivative(&q, l) - fd).norm() < 1e-8);
        }
        // M' - 2C skew for any velocity.
        let qd = [0.5, -0.2, 0.9];
        let mdot: DMatrix<f64> = (0..3).map(|l| a.mass_matrix_derivative(&q, l) * qd[l]).sum();
        let s = mdot - a.coriolis(&q, &qd) * 2.0;
        assert!((&s + s.transpose()).norm() < 1e-12);
        // Gravity is the gradient of the gravitational energy.
        for l in 0..3 {
            let mut qp = q;
            let mut qm = q;
            qp[l] += h;
            qm[l] -= h;
            let fd = (a.gravity_energy_j(&qp) - a.gravity_energy_j(&qm)) / (2.0 * h);
            assert!((a.gravity(&q)[l] - fd).abs() < 1e-7);
        }
    }

    proptest::proptest! {
        #[test]
        fn mass_matrix_spd_and_coriolis_skew_everywhere(
            q in proptest::array::uniform3(-4.0f64..4.0),
            qd in proptest::array::uniform3(-5.0f64..5.0),
        ) {
            for a in [arm(), ArmParams::default().fully_actuated().unwrap()] {
                let n = a.dof();
                let m = a.mass_matrix(&q[..n]);
                proptest::prop_assert!((&m - m.transpose()).amax() < 1e-14);
                proptest::prop_assert!(m.clone().cholesky().is_some());
                let mdot: DMatrix<f64> = (0..n).map(|l| a.mass_matrix_derivative(&q[..n], l) * qd[l]).sum();
                let s = mdot - a.coriolis(&q[..n], &qd[..n]) * 2.0;
                proptest::prop_assert!((&s + s.transpose()).amax() < 1e-12);
            }
        }
    }

    #[test]
    fn bad_parameters_name_the_field() {
        let mut p = ArmParams::default();
        p.masses_kg[1] = 0.0;
        assert_eq!(
            p.underactuated().unwrap_err().to_string(),
            "links[1].mass_kg must be finite and > 0 (got 0)"
        );
        let mut p = ArmParams::default();
        p.stiffness_n_m_per_rad[2] = -2.0;
        assert!(p
            .underactuated()
            .unwrap_err()
            .to_string()
            .contains("stiffness_n_m_per_rad[2]"));
        let mut p = ArmParams::default();
        p.lengths_m[0] = f64::NAN;
        assert!(p
            .fully_actuated()
            .unwrap_err()
            .to_string()
            .contains("links[0].length_m"));
        let parsed: Result<ArmParams, _> = serde_json::from_str(r#"{"mass": [1, 2, 3]}"#);
        assert!(parsed.is_err());
    }
}
