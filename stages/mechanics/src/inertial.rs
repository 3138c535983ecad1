//! Natural frequencies of a real arm in a configuration from its link
//! inertias and joint stiffness: the forward check of what a hammer test
//! should find (the idea of thesis Table 14, where measured frequencies are
//! compared with a model's). The mass matrix is eq. 49-51,
//! M(q) = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i, with the
//! Jacobians of each link's centre of mass from `spindle-geometry`; the
//! frequencies solve det(K - w^2 M) = 0 (eq. 54) over the compliant joints,
//! the others locked. Link inertias come from URDF `<inertial>` elements
//! (parsed from text) or are given directly.

use nalgebra::{DMatrix, Isometry3, Matrix3, Point3, Translation3, UnitQuaternion};
use spindle_geometry::{fk, ModelError, RobotModel};
use thiserror::Error;

use crate::modes::{natural_modes, Mode, ModesError};

/// Inertia of one link, in its own frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkInertial {
    /// Link (body) name, as in the robot model.
    pub link: String,
    /// Mass \[kg\].
    pub mass_kg: f64,
    /// Link frame -> centre-of-mass frame.
    pub link_from_com: Isometry3<f64>,
    /// Inertia tensor about the centre of mass, centre-of-mass axes \[kg m^2\].
    pub inertia_kg_m2: Matrix3<f64>,
}

/// Errors of the inertia-based frequency prediction.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum InertialError {
    /// The URDF text does not parse.
    #[error("URDF: {0}")]
    Urdf(String),
    /// An inertial names a link the model does not have.
    #[error("inertial of link `{0}`: no such link in the robot model")]
    UnknownLink(String),
    /// A link's mass or inertia is negative or not finite.
    #[error("inertial of link `{link}`: {field} is invalid")]
    BadInertial {
        /// Link.
        link: String,
        /// Offending field.
        field: &'static str,
    },
    /// The stiffness list does not match the joints.
    #[error("stiffness_n_m_per_rad has {got} entries, robot has {joints} joints")]
    StiffnessLength {
        /// Entries given.
        got: usize,
        /// Joints.
        joints: usize,
    },
    /// A compliant joint index is out of range or its stiffness invalid.
    #[error("compliant joint {joint} (1-based): {reason}")]
    BadJoint {
        /// 1-based joint.
        joint: usize,
        /// What is wrong.
        reason: &'static str,
    },
    /// Bad joint vector.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The eigenvalue problem failed (e.g. the links carry no mass).
    #[error(transparent)]
    Modes(#[from] ModesError),
}

/// The `<inertial>` of every link of a URDF that has mass.
pub fn urdf_inertials(xml: &str) -> Result<Vec<LinkInertial>, InertialError> {
    let robot = urdf_rs::read_from_string(xml).map_err(|e| InertialError::Urdf(e.to_string()))?;
    let mut out = Vec::new();
    for link in &robot.links {
        let i = &link.inertial;
        if i.mass.value == 0.0 {
            continue;
        }
        let [x, y, z] = i.origin.xyz.0;
        let [r, p, w] = i.origin.rpy.0;
        let t = &i.inertia;
        out.push(LinkInertial {
            link: link.name.clone(),
            mass_kg: i.mass.value,
            link_from_com: Isometry3::from_parts(
                Translation3::new(x, y, z),
                UnitQuaternion::from_euler_angles(r, p, w),
            ),
            inertia_kg_m2: Matrix3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz),
        });
    }
    Ok(out)
}

/// Joint-space mass matrix M(q) of `model` carrying `inertials` (eq. 49-51).
///
/// # Performance
/// One FK plus one point Jacobian per link.
pub fn mass_matrix(model: &RobotModel, q: &[f64], inertials: &[LinkInertial]) -> Result<DMatrix<f64>, InertialError> {
    let frames = fk::fk(model, q)?;
    let n = model.dof();
    let mut m = DMatrix::zeros(n, n);
    for li in inertials {
        let body = model
            .bodies()
            .iter()
            .position(|b| b.name == li.link)
            .ok_or_else(|| InertialError::UnknownLink(li.link.clone()))?;
        if !(li.mass_kg.is_finite() && li.mass_kg >= 0.0) {
            return Err(InertialError::BadInertial {
                link: li.link.clone(),
                field: "mass_kg",
            });
        }
        if li.inertia_kg_m2.iter().any(|v| !v.is_finite()) {
            return Err(InertialError::BadInertial {
                link: li.link.clone(),
                field: "inertia_kg_m2",
            });
        }
        let world_from_com = frames.world_from_link[body] * li.link_from_com;
        let com = Point3::from(world_from_com.translation.vector);
        let rot = world_from_com.rotation.to_rotation_matrix();
        let inertia_world = rot.matrix() * li.inertia_kg_m2 * rot.matrix().transpose();
        let jac = fk::jacobian_at(model, &frames, body, &com);
        let jv = jac.fixed_rows::<3>(0);
        let jw = jac.fixed_rows::<3>(3);
        m += jv.transpose() * jv * li.mass_kg + jw.transpose() * inertia_world * jw;
    }
    Ok(m)
}

/// Natural modes of `model` at `q` with joint stiffness `stiffness_n_m_per_rad`,
/// only `compliant_joints` (1-based) free and the other joints locked; the
/// mode shapes are over the compliant joints, in their order.
pub fn predict_modes(
    model: &RobotModel,
    q: &[f64],
    inertials: &[LinkInertial],
    stiffness_n_m_per_rad: &[f64],
    compliant_joints: &[usize],
) -> Result<Vec<Mode>, InertialError> {
    let n = model.dof();
    if stiffness_n_m_per_rad.len() != n {
        return Err(InertialError::StiffnessLength {
            got: stiffness_n_m_per_rad.len(),
            joints: n,
        });
    }
    for &j in compliant_joints {
        if j == 0 || j > n {
            return Err(InertialError::BadJoint {
                joint: j,
                reason: "no such joint",
            });
        }
        let k = stiffness_n_m_per_rad[j - 1];
        if !(k.is_finite() && k > 0.0) {
            return Err(InertialError::BadJoint {
                joint: j,
                reason: "stiffness must be finite and > 0",
            });
        }
    }
    let full = mass_matrix(model, q, inertials)?;
    let idx: Vec<usize> = compliant_joints.iter().map(|j| j - 1).collect();
    let m = DMatrix::from_fn(idx.len(), idx.len(), |r, c| full[(idx[r], idx[c])]);
    let k = DMatrix::from_fn(idx.len(), idx.len(), |r, c| {
        if r == c {
            stiffness_n_m_per_rad[idx[r]]
        } else {
            0.0
        }
    });
    Ok(natural_modes(&m, &k)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use spindle_geometry::urdf::{load, UrdfOptions};

    #[track_caller]
    fn ur5e() -> Option<(RobotModel, Vec<LinkInertial>)> {
        let path = spindle_test_support::shared_dataset("robots/ur5e/ur5e.urdf")?;
        let xml = std::fs::read_to_string(&path).unwrap();
        let dir = path.parent().unwrap().to_path_buf();
        let resolver = move |name: &str| std::fs::read(dir.join(name)).map_err(|e| e.to_string());
        let model = load(&xml, "ur5e.urdf", &resolver, &UrdfOptions::default())
            .unwrap()
            .model;
        Some((model, urdf_inertials(&xml).unwrap()))
    }

    #[test]
    fn table_14_idea_ur5e_mass_matrix_and_frequencies() {
        let Some((model, inertials)) = ur5e() else {
            return;
        };
        assert_eq!(inertials.len(), 7, "base, shoulder, upper arm, forearm, three wrists");
        let q = [0.3, -1.2, 1.5, -0.8, 1.1, 0.4];
        let m = mass_matrix(&model, &q, &inertials).unwrap();
        assert!((&m - m.transpose()).amax() < 1e-12);
        assert!(m.clone().cholesky().is_some(), "M is positive definite");
        // M11 is the inertia about the (vertical) joint 1 axis: sum of each
        // link's m r^2 plus its inertia about a parallel axis through the CoM.
        let frames = fk::fk(&model, &q).unwrap();
        let mut m11 = 0.0;
        for li in &inertials {
            let body = model.bodies().iter().position(|b| b.name == li.link).unwrap();
            let w = frames.world_from_link[body] * li.link_from_com;
            let r = w.rotation.to_rotation_matrix();
            let iw = r.matrix() * li.inertia_kg_m2 * r.matrix().transpose();
            let c = w.translation.vector;
            // Only links downstream of joint 1 (index 0) turn with it.
            let mut k = Some(body);
            let mut moved = false;
            while let Some(b) = k {
                moved |= model.bodies()[b].joint() == Some(0);
                k = model.bodies()[b].parent;
            }
            if moved {
                m11 += li.mass_kg * (c.x * c.x + c.y * c.y) + iw[(2, 2)];
            }
        }
        assert!((m[(0, 0)] - m11).abs() < 1e-9 * m11, "{} vs {m11}", m[(0, 0)]);
        // Joint stiffness of the Viper's Table 13 order of magnitude, joints 1-3.
        let k = [12913.0, 9738.0, 10240.0, 1706.0, 336.0, 300.0];
        let modes = predict_modes(&model, &q, &inertials, &k, &[1]).unwrap();
        let f1 = (k[0] / m[(0, 0)]).sqrt() / std::f64::consts::TAU;
        assert!((modes[0].freq_hz - f1).abs() < 1e-9 * f1);
        let modes3 = predict_modes(&model, &q, &inertials, &k, &[1, 2, 3]).unwrap();
        assert_eq!(modes3.len(), 3);
        assert!(modes3.windows(2).all(|w| w[0].freq_hz <= w[1].freq_hz));
        assert!(matches!(
            predict_modes(&model, &q, &inertials, &k, &[7]),
            Err(InertialError::BadJoint { joint: 7, .. })
        ));
        assert!(matches!(
            predict_modes(&model, &q, &inertials, &k[..5], &[1]),
            Err(InertialError::StiffnessLength { got: 5, joints: 6 })
        ));
        let mut bad = inertials.clone();
        bad[2].link = "no_such_link".into();
        assert_eq!(
            mass_matrix(&model, &q, &bad),
            Err(InertialError::UnknownLink("no_such_link".into()))
        );
    }
}
