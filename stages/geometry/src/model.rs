//! Robot models: the TOML model file (DH table, limits, speeds, tool,
//! capsules), its validation, the shipped models, and the in-memory
//! [`RobotModel`] every kinematic and collision function takes.
//!
//! Internally every robot is a tree of rigid bodies; body `k` sits in its
//! parent as `parent_from_body = pre * motion(theta) * post`, where `motion`
//! is a rotation (revolute) or translation (prismatic) along `axis` and
//! `theta = scale * q[joint] + offset` (scale = DH sign or URDF mimic
//! multiplier). Standard DH `Rz(theta) Tz(d) Tx(a) Rx(alpha)` is
//! `pre = I, post = Tz(d) Tx(a) Rx(alpha)`; modified (Craig) DH
//! `Rx(alpha) Tx(a) Rz(theta) Tz(d)` is `pre = Rx(alpha) Tx(a), post = Tz(d)`;
//! a URDF joint is `pre = origin, post = I`. One FK loop serves all three.

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, UnitVector3, Vector3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::capsule::Capsule;
use crate::error::ModelError;
use crate::exact::{ExactConvex, ExactMesh};

/// Index of a body (link frame) of a robot model; 0 is the base.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct LinkId(pub usize);

/// How a body moves with its joint.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// Rigidly attached to its parent.
    Fixed,
    /// Rotation by `theta = scale * q[joint] + offset_rad` about `axis`.
    Revolute {
        /// Actuated joint index (into the joint vector).
        joint: usize,
        /// Unit axis in the joint frame.
        axis: UnitVector3<f64>,
        /// DH sign or URDF mimic multiplier.
        scale: f64,
        /// Joint zero offset.
        offset_rad: f64,
    },
    /// Translation by `theta = scale * q[joint] + offset_m` along `axis`.
    Prismatic {
        /// Actuated joint index (into the joint vector).
        joint: usize,
        /// Unit axis in the joint frame.
        axis: UnitVector3<f64>,
        /// DH sign or URDF mimic multiplier.
        scale: f64,
        /// Joint zero offset.
        offset_m: f64,
    },
}

/// One rigid body of the kinematic tree.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Link name (DH models: `base`, `link1`, ...; URDF: the link's name).
    pub name: String,
    /// Parent body index (`None` only for the base, body 0); always < own index.
    pub parent: Option<usize>,
    /// Constant transform before the joint motion.
    pub pre: Isometry3<f64>,
    /// The joint motion.
    pub motion: Motion,
    /// Constant transform after the joint motion.
    pub post: Isometry3<f64>,
}

impl Body {
    /// `parent_from_body` at joint vector `q` (length already checked).
    #[inline]
    pub fn parent_from_body(&self, q: &[f64]) -> Isometry3<f64> {
        match &self.motion {
            Motion::Fixed => {
                if self.pre_is_identity() {
                    self.post
                } else {
                    self.pre * self.post
                }
            }
            Motion::Revolute {
                joint,
                axis,
                scale,
                offset_rad,
            } => {
                let theta = scale * q[*joint] + offset_rad;
                let moved = if axis.x == 0.0 && axis.y == 0.0 && axis.z == 1.0 {
                    // DH joints turn about z: Rz(theta) * post from one sin_cos, no general products.
                    let (sh, ch) = (0.5 * theta).sin_cos();
                    let (s, c) = (2.0 * sh * ch, 1.0 - 2.0 * sh * sh);
                    let t = self.post.translation.vector;
                    let p = self.post.rotation.quaternion();
                    let rq = nalgebra::Quaternion::new(
                        ch * p.w - sh * p.k,
                        ch * p.i - sh * p.j,
                        ch * p.j + sh * p.i,
                        ch * p.k + sh * p.w,
                    );
                    Isometry3::from_parts(
                        Translation3::new(c * t.x - s * t.y, s * t.x + c * t.y, t.z),
                        UnitQuaternion::new_unchecked(rq),
                    )
                } else {
                    let rot = UnitQuaternion::from_axis_angle(axis, theta);
                    Isometry3::from_parts(
                        Translation3::from(rot * self.post.translation.vector),
                        rot * self.post.rotation,
                    )
                };
                if self.pre_is_identity() {
                    moved
                } else {
                    self.pre * moved
                }
            }
            Motion::Prismatic {
                joint,
                axis,
                scale,
                offset_m,
            } => {
                let t = Translation3::from(axis.into_inner() * (scale * q[*joint] + offset_m));
                self.pre * Isometry3::from_parts(t, UnitQuaternion::identity()) * self.post
            }
        }
    }

    #[inline]
    fn pre_is_identity(&self) -> bool {
        self.pre.translation.vector == Vector3::zeros() && self.pre.rotation == UnitQuaternion::identity()
    }

    /// The actuated joint this body follows, if any.
    pub fn joint(&self) -> Option<usize> {
        match self.motion {
            Motion::Fixed => None,
            Motion::Revolute { joint, .. } | Motion::Prismatic { joint, .. } => Some(joint),
        }
    }
}

/// Limits and speeds of one actuated joint (SI: rad, rad/s, rad/s^2; m for prismatic).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointSpec {
    /// Joint name.
    pub name: String,
    /// `[min, max]` position limits.
    pub limits: [f64; 2],
    /// Maximum speed (> 0).
    pub speed: f64,
    /// Maximum acceleration, when known.
    pub accel: Option<f64>,
    /// True for a prismatic joint (units m), false for revolute (rad).
    pub prismatic: bool,
}

/// A collision capsule attached to a body, in that body's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkCapsule {
    /// Body it moves with.
    pub link: LinkId,
    /// Segment end points and radius in the body frame.
    pub capsule: Capsule,
}

/// The exact collision mesh of a body, kept for refinement after a capsule hit.
#[derive(Debug, Clone)]
pub struct LinkMesh {
    /// Body it moves with.
    pub link: LinkId,
    /// Mesh in the body frame (origin and scale already applied).
    pub mesh: Arc<ExactMesh>,
}

/// A convex piece of a body (the convex hull of its collision mesh): the exact phase behind a capsule hit.
#[derive(Debug, Clone)]
pub struct LinkHull {
    /// Body it moves with.
    pub link: LinkId,
    /// Hull in the body frame.
    pub hull: Arc<ExactConvex>,
}

/// A validated robot: kinematic tree, joint limits/speeds, tool, collision geometry.
#[derive(Debug, Clone)]
pub struct RobotModel {
    pub(crate) name: String,
    pub(crate) bodies: Vec<Body>,
    pub(crate) joints: Vec<JointSpec>,
    pub(crate) flange: usize,
    pub(crate) flange_from_tool: Isometry3<f64>,
    pub(crate) world_from_base: Isometry3<f64>,
    pub(crate) r_tool_m: f64,
    pub(crate) capsules: Vec<LinkCapsule>,
    pub(crate) meshes: Vec<LinkMesh>,
    pub(crate) hulls: Vec<LinkHull>,
    pub(crate) adjacent: Vec<(usize, usize)>,
    pub(crate) closed_form: Option<crate::ik::ClosedForm>,
    pub(crate) sweep: crate::motion_bound::SweepBound,
    pub(crate) self_pairs: Vec<(usize, usize)>,
    pub(crate) moving: Vec<bool>,
}

impl RobotModel {
    /// Builds and validates a model from parts; derives the IK and sweep-bound caches.
    #[allow(clippy::too_many_arguments)]
    pub fn from_parts(
        name: &str,
        bodies: Vec<Body>,
        joints: Vec<JointSpec>,
        flange: LinkId,
        flange_from_tool: Isometry3<f64>,
        world_from_base: Isometry3<f64>,
        r_tool_m: f64,
        capsules: Vec<LinkCapsule>,
        meshes: Vec<LinkMesh>,
    ) -> Result<Self, ModelError> {
        let file = name.to_string();
        validate_joints(&file, &joints)?;
        for (k, b) in bodies.iter().enumerate() {
            if let Some(p) = b.parent {
                if p >= k {
                    return Err(ModelError::UnknownLink {
                        file,
                        field: format!("bodies[{k}].parent"),
                        link: p.to_string(),
                    });
                }
            } else if k != 0 {
                return Err(ModelError::UnknownLink {
                    file,
                    field: format!("bodies[{k}].parent"),
                    link: "none".into(),
                });
            }
            if let Some(j) = b.joint() {
                if j >= joints.len() {
                    return Err(ModelError::UnknownLink {
                        file,
                        field: format!("bodies[{k}].joint"),
                        link: j.to_string(),
                    });
                }
            }
        }
        if flange.0 >= bodies.len() {
            return Err(ModelError::UnknownLink {
                file,
                field: "flange".into(),
                link: flange.0.to_string(),
            });
        }
        for (i, c) in capsules.iter().enumerate() {
            if c.link.0 >= bodies.len() {
                return Err(ModelError::UnknownLink {
                    file,
                    field: format!("capsules[{i}].link"),
                    link: c.link.0.to_string(),
                });
            }
            if !c.capsule.is_finite() || c.capsule.radius_m < 0.0 {
                return Err(ModelError::NotFinite {
                    file,
                    field: format!("capsules[{i}]"),
                });
            }
        }
        if !r_tool_m.is_finite() || r_tool_m < 0.0 {
            return Err(ModelError::NotFinite {
                file,
                field: "tool.r_tool_mm".into(),
            });
        }
        let adjacent = bodies
            .iter()
            .enumerate()
            .filter_map(|(k, b)| b.parent.map(|p| (p, k)))
            .collect();
        let mut model = RobotModel {
            name: name.to_string(),
            bodies,
            joints,
            flange: flange.0,
            flange_from_tool,
            world_from_base,
            r_tool_m,
            capsules,
            meshes,
            hulls: Vec::new(),
            adjacent,
            closed_form: None,
            sweep: crate::motion_bound::SweepBound::default(),
            self_pairs: Vec::new(),
            moving: Vec::new(),
        };
        for k in 0..model.bodies.len() {
            let own = model.bodies[k].joint().is_some();
            let parent = model.bodies[k].parent.is_some_and(|p| model.moving[p]);
            model.moving.push(own || parent);
        }
        model.closed_form = crate::ik::ClosedForm::derive(&model);
        model.sweep = crate::motion_bound::SweepBound::derive(&model);
        model.self_pairs = crate::collision::derive_self_pairs(&model);
        Ok(model)
    }

    /// Model name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Number of actuated joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }
    /// Actuated joints (limits, speeds), in joint-vector order.
    pub fn joints(&self) -> &[JointSpec] {
        &self.joints
    }
    /// All bodies of the kinematic tree; index = [`LinkId`].
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }
    /// The flange body (tool mounting frame).
    pub fn flange(&self) -> LinkId {
        LinkId(self.flange)
    }
    /// Flange -> tool centre point; tool z is the redundant spindle axis.
    pub fn flange_from_tool(&self) -> &Isometry3<f64> {
        &self.flange_from_tool
    }
    /// World -> robot base.
    pub fn world_from_base(&self) -> &Isometry3<f64> {
        &self.world_from_base
    }
    /// Radius of the smallest sphere about the wrist centre containing the tool (thesis 3.3.1).
    pub fn r_tool_m(&self) -> f64 {
        self.r_tool_m
    }
    /// Collision capsules, each in its body frame.
    pub fn capsules(&self) -> &[LinkCapsule] {
        &self.capsules
    }
    /// Exact collision meshes (URDF import), each in its body frame.
    pub fn meshes(&self) -> &[LinkMesh] {
        &self.meshes
    }
    /// Convex pieces of the bodies (exact phase), each in its body frame.
    pub fn hulls(&self) -> &[LinkHull] {
        &self.hulls
    }
    /// The same robot with convex pieces for the exact phase; each must lie inside its body's capsules.
    pub fn with_hulls(&self, hulls: Vec<LinkHull>) -> Result<Self, ModelError> {
        if let Some((i, h)) = hulls.iter().enumerate().find(|(_, h)| h.link.0 >= self.bodies.len()) {
            return Err(ModelError::UnknownLink {
                file: self.name.clone(),
                field: format!("hulls[{i}].link"),
                link: h.link.0.to_string(),
            });
        }
        self.rebuild(|m| m.hulls = hulls)
    }
    /// True when the closed-form 6R spherical-wrist IK applies (a wrist centre placed by joints 1-3).
    pub fn has_closed_form_ik(&self) -> bool {
        self.closed_form.as_ref().is_some_and(|c| c.has_wrist_centre())
    }
    /// Displacement bound used by the motion checks.
    pub fn sweep_bound(&self) -> &crate::motion_bound::SweepBound {
        &self.sweep
    }
    /// Capsule index pairs checked for self-collision.
    pub fn self_collision_pairs(&self) -> &[(usize, usize)] {
        &self.self_pairs
    }
    /// Body pairs that touch through a joint (never self-collision checked).
    pub fn adjacent_pairs(&self) -> &[(usize, usize)] {
        &self.adjacent
    }
    /// The same robot with another tool.
    pub fn with_tool(&self, flange_from_tool: Isometry3<f64>, r_tool_m: f64) -> Result<Self, ModelError> {
        self.rebuild(|m| {
            m.flange_from_tool = flange_from_tool;
            m.r_tool_m = r_tool_m;
        })
    }
    /// The same robot mounted elsewhere.
    pub fn with_base(&self, world_from_base: Isometry3<f64>) -> Result<Self, ModelError> {
        self.rebuild(|m| m.world_from_base = world_from_base)
    }
    /// The same robot with other collision capsules.
    pub fn with_capsules(&self, capsules: Vec<LinkCapsule>) -> Result<Self, ModelError> {
        self.rebuild(|m| m.capsules = capsules)
    }
    fn rebuild(&self, f: impl FnOnce(&mut RobotModel)) -> Result<Self, ModelError> {
        let mut m = self.clone();
        f(&mut m);
        let hulls = std::mem::take(&mut m.hulls);
        let mut out = RobotModel::from_parts(
            &m.name,
            m.bodies,
            m.joints,
            LinkId(m.flange),
            m.flange_from_tool,
            m.world_from_base,
            m.r_tool_m,
            m.capsules,
            m.meshes,
        )?;
        crate::ik::carry_settings(self, &mut out);
        out.hulls = hulls;
        out.sweep = crate::motion_bound::SweepBound::derive(&out);
        Ok(out)
    }
    /// Checks a joint vector's length and finiteness.
    pub fn check_joints(&self, q: &[f64]) -> Result<(), ModelError> {
        if q.len() != self.joints.len() {
            return Err(ModelError::JointCount {
                robot: self.name.clone(),
                expected: self.joints.len(),
                found: q.len(),
            });
        }
        if let Some(index) = q.iter().position(|v| !v.is_finite()) {
            return Err(ModelError::JointNotFinite { index });
        }
        Ok(())
    }
    /// True when every joint lies within its limits (with `tol` slack).
    pub fn within_limits(&self, q: &[f64], tol: f64) -> bool {
        q.iter()
            .zip(&self.joints)
            .all(|(v, j)| *v >= j.limits[0] - tol && *v <= j.limits[1] + tol)
    }

    /// Parses and validates a TOML robot model file; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, ModelError> {
        let raw: RobotFile = toml::from_str(text).map_err(|e| ModelError::Toml {
            file: file.into(),
            message: e.to_string(),
        })?;
        raw.build(file)
    }

    /// One of the models shipped with the crate (`viper_s650`, `kuka_kr180_r2500`).
    pub fn shipped(name: &str) -> Result<Self, ModelError> {
        let text = shipped_toml(name).ok_or_else(|| ModelError::UnknownShipped(name.into()))?;
        RobotModel::from_toml(text, name)
    }
}

/// Names of the shipped models.
pub const SHIPPED_MODELS: [&str; 2] = ["viper_s650", "kuka_kr180_r2500"];

/// The TOML text of a shipped model.
pub fn shipped_toml(name: &str) -> Option<&'static str> {
    match name {
        "viper_s650" => Some(include_str!("../../../datasets/robots/viper_s650.toml")),
        "kuka_kr180_r2500" => Some(include_str!("../../../datasets/robots/kuka_kr180_r2500.toml")),
        _ => None,
    }
}

/// True for a finite number > 0.
fn is_positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

fn validate_joints(file: &str, joints: &[JointSpec]) -> Result<(), ModelError> {
    for (i, j) in joints.iter().enumerate() {
        let f = |name: &str| format!("joints[{i}] `{}`.{name}", j.name);
        for (name, v) in [("limits", j.limits[0]), ("limits", j.limits[1]), ("speed", j.speed)] {
            if v.is_nan() {
                return Err(ModelError::NotFinite {
                    file: file.into(),
                    field: f(name),
                });
            }
        }
        if j.limits[0] > j.limits[1] {
            return Err(ModelError::LimitsInverted {
                file: file.into(),
                field: f("limits"),
                min: j.limits[0],
                max: j.limits[1],
            });
        }
        if !is_positive(j.speed) {
            return Err(ModelError::NotPositive {
                file: file.into(),
                field: f("speed"),
                value: j.speed,
            });
        }
        if let Some(a) = j.accel {
            if !is_positive(a) {
                return Err(ModelError::NotPositive {
                    file: file.into(),
                    field: f("accel"),
                    value: a,
                });
            }
        }
    }
    Ok(())
}

/// The robot model file (TOML). Lengths in mm, angles in degrees, as the keys say.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RobotFile {
    /// Model name.
    pub name: String,
    /// DH convention: `standard` (distal, Rz Tz Tx Rx) or `modified` (Craig, Rx Tx Rz Tz).
    pub convention: String,
    /// One row per actuated joint, base to flange.
    pub joints: Vec<JointRow>,
    /// Flange -> tool centre point and tool envelope.
    pub tool: ToolRow,
    /// World -> base (default identity).
    #[serde(default)]
    pub base: Option<PoseRow>,
    /// Collision capsules (one or several per link).
    #[serde(default)]
    pub capsules: Vec<CapsuleRow>,
    /// Convex pieces of the links for the exact phase (inside the link's capsules).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub hulls: Vec<HullRow>,
}

/// A convex piece of a link: the convex hull of the given points, in the link frame.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct HullRow {
    /// Link index: 0 = base, i = the frame after joint i (DH frame i).
    pub link: usize,
    /// Hull points (mm), link frame.
    pub points_mm: Vec<[f64; 3]>,
}

/// One DH row with its joint limits and speeds.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct JointRow {
    /// Joint name (default `J<i>`).
    #[serde(default)]
    pub name: Option<String>,
    /// DH link length a (mm) (modified convention: a_{i-1}).
    pub a_mm: f64,
    /// DH twist alpha (deg) (modified convention: alpha_{i-1}).
    pub alpha_deg: f64,
    /// DH offset d (mm).
    pub d_mm: f64,
    /// Joint zero offset: theta = sign * q + theta_offset (deg).
    #[serde(default)]
    pub theta_offset_deg: f64,
    /// Joint direction sign, +1 or -1 (default +1).
    #[serde(default = "one")]
    pub sign: f64,
    /// `[min, max]` joint limits (deg).
    pub limits_deg: [f64; 2],
    /// Maximum joint speed (deg/s).
    pub speed_deg_s: f64,
    /// Maximum joint acceleration (deg/s^2), optional.
    #[serde(default)]
    pub accel_deg_s2: Option<f64>,
}

fn one() -> f64 {
    1.0
}

/// A pose as translation (mm) and roll-pitch-yaw (deg) (R = Rz(yaw) Ry(pitch) Rx(roll), as URDF).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PoseRow {
    /// Translation (mm).
    pub xyz_mm: [f64; 3],
    /// Roll, pitch, yaw (deg).
    #[serde(default)]
    pub rpy_deg: [f64; 3],
}

/// Tool transform and envelope.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ToolRow {
    /// Flange -> TCP translation (mm).
    pub xyz_mm: [f64; 3],
    /// Flange -> TCP rotation, roll-pitch-yaw (deg); tool z = spindle axis.
    #[serde(default)]
    pub rpy_deg: [f64; 3],
    /// Radius of the smallest sphere about the wrist centre containing the tool (mm).
    pub r_tool_mm: f64,
}

/// A capsule (segment a-b swept by a sphere) in a link frame.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CapsuleRow {
    /// Link index: 0 = base, i = the frame after joint i (DH frame i).
    pub link: usize,
    /// First end point (mm), link frame.
    pub a_mm: [f64; 3],
    /// Second end point (mm), link frame.
    pub b_mm: [f64; 3],
    /// Radius (mm).
    pub radius_mm: f64,
}

/// Pose from mm/deg to an isometry in metres.
pub fn pose_from_mm_rpy_deg(xyz_mm: [f64; 3], rpy_deg: [f64; 3]) -> Isometry3<f64> {
    let r = rpy_deg.map(f64::to_radians);
    Isometry3::from_parts(
        Translation3::new(xyz_mm[0] * 1e-3, xyz_mm[1] * 1e-3, xyz_mm[2] * 1e-3),
        UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
    )
}

fn finite(file: &str, field: String, vals: &[f64]) -> Result<(), ModelError> {
    if vals.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ModelError::NotFinite {
            file: file.into(),
            field,
        })
    }
}

impl RobotFile {
    /// Validates the file and builds the model; every error names its field.
    pub fn build(&self, file: &str) -> Result<RobotModel, ModelError> {
        let modified = match self.convention.as_str() {
            "standard" => false,
            "modified" => true,
            other => {
                return Err(ModelError::UnknownConvention {
                    file: file.into(),
                    value: other.into(),
                })
            }
        };
        if self.joints.is_empty() {
            return Err(ModelError::WrongCount {
                file: file.into(),
                field: "joints".into(),
                expected: 1,
                found: 0,
            });
        }
        let z = Vector3::z_axis();
        let mut bodies = vec![Body {
            name: "base".into(),
            parent: None,
            pre: Isometry3::identity(),
            motion: Motion::Fixed,
            post: Isometry3::identity(),
        }];
        let mut joints = Vec::with_capacity(self.joints.len());
        for (i, row) in self.joints.iter().enumerate() {
            let f = |n: &str| format!("joints[{i}].{n}");
            finite(file, f("a_mm"), &[row.a_mm])?;
            finite(file, f("alpha_deg"), &[row.alpha_deg])?;
            finite(file, f("d_mm"), &[row.d_mm])?;
            finite(file, f("theta_offset_deg"), &[row.theta_offset_deg])?;
            if row.sign != 1.0 && row.sign != -1.0 {
                return Err(ModelError::NotFinite {
                    file: file.into(),
                    field: f("sign (must be +1 or -1)"),
                });
            }
            for v in row.limits_deg {
                if v.is_nan() {
                    return Err(ModelError::NotFinite {
                        file: file.into(),
                        field: f("limits_deg"),
                    });
                }
            }
            if row.speed_deg_s.is_nan() {
                return Err(ModelError::NotFinite {
                    file: file.into(),
                    field: f("speed_deg_s"),
                });
            }
            if row.limits_deg[0] > row.limits_deg[1] {
                return Err(ModelError::LimitsInverted {
                    file: file.into(),
                    field: f("limits_deg"),
                    min: row.limits_deg[0],
                    max: row.limits_deg[1],
                });
            }
            if !is_positive(row.speed_deg_s) {
                return Err(ModelError::NotPositive {
                    file: file.into(),
                    field: f("speed_deg_s"),
                    value: row.speed_deg_s,
                });
            }
            if let Some(a) = row.accel_deg_s2 {
                if !is_positive(a) {
                    return Err(ModelError::NotPositive {
                        file: file.into(),
                        field: f("accel_deg_s2"),
                        value: a,
                    });
                }
            }
            let a = row.a_mm * 1e-3;
            let d = row.d_mm * 1e-3;
            let alpha = row.alpha_deg.to_radians();
            let rx = Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), alpha),
            );
            let tx = Isometry3::translation(a, 0.0, 0.0);
            let tz = Isometry3::translation(0.0, 0.0, d);
            let (pre, post) = if modified {
                (rx * tx, tz)
            } else {
                (Isometry3::identity(), tz * tx * rx)
            };
            bodies.push(Body {
                name: format!("link{}", i + 1),
                parent: Some(i),
                pre,
                motion: Motion::Revolute {
                    joint: i,
                    axis: z,
                    scale: row.sign,
                    offset_rad: row.theta_offset_deg.to_radians(),
                },
                post,
            });
            joints.push(JointSpec {
                name: row.name.clone().unwrap_or_else(|| format!("J{}", i + 1)),
                limits: [row.limits_deg[0].to_radians(), row.limits_deg[1].to_radians()],
                speed: row.speed_deg_s.to_radians(),
                accel: row.accel_deg_s2.map(f64::to_radians),
                prismatic: false,
            });
        }
        finite(file, "tool.xyz_mm".into(), &self.tool.xyz_mm)?;
        finite(file, "tool.rpy_deg".into(), &self.tool.rpy_deg)?;
        finite(file, "tool.r_tool_mm".into(), &[self.tool.r_tool_mm])?;
        if self.tool.r_tool_mm < 0.0 {
            return Err(ModelError::NotPositive {
                file: file.into(),
                field: "tool.r_tool_mm".into(),
                value: self.tool.r_tool_mm,
            });
        }
        let world_from_base = match &self.base {
            Some(b) => {
                finite(file, "base.xyz_mm".into(), &b.xyz_mm)?;
                finite(file, "base.rpy_deg".into(), &b.rpy_deg)?;
                pose_from_mm_rpy_deg(b.xyz_mm, b.rpy_deg)
            }
            None => Isometry3::identity(),
        };
        let mut capsules = Vec::with_capacity(self.capsules.len());
        for (i, c) in self.capsules.iter().enumerate() {
            let f = |n: &str| format!("capsules[{i}].{n}");
            if c.link >= bodies.len() {
                return Err(ModelError::UnknownLink {
                    file: file.into(),
                    field: f("link"),
                    link: c.link.to_string(),
                });
            }
            finite(file, f("a_mm"), &c.a_mm)?;
            finite(file, f("b_mm"), &c.b_mm)?;
            finite(file, f("radius_mm"), &[c.radius_mm])?;
            if !is_positive(c.radius_mm) {
                return Err(ModelError::NotPositive {
                    file: file.into(),
                    field: f("radius_mm"),
                    value: c.radius_mm,
                });
            }
            let p = |v: [f64; 3]| Point3::new(v[0] * 1e-3, v[1] * 1e-3, v[2] * 1e-3);
            capsules.push(LinkCapsule {
                link: LinkId(c.link),
                capsule: Capsule::new(p(c.a_mm), p(c.b_mm), c.radius_mm * 1e-3),
            });
        }
        let mut hulls = Vec::with_capacity(self.hulls.len());
        for (i, h) in self.hulls.iter().enumerate() {
            let field = format!("hulls[{i}].points_mm");
            if h.link >= bodies.len() {
                return Err(ModelError::UnknownLink {
                    file: file.into(),
                    field: format!("hulls[{i}].link"),
                    link: h.link.to_string(),
                });
            }
            finite(file, field.clone(), &h.points_mm.concat())?;
            let pts: Vec<Point3<f64>> = h
                .points_mm
                .iter()
                .map(|v| Point3::from(Vector3::from(*v) * 1e-3))
                .collect();
            let hull = ExactConvex::hull(&pts).map_err(|message| ModelError::Toml {
                file: file.into(),
                message: format!("{field}: {message}"),
            })?;
            hulls.push(LinkHull {
                link: LinkId(h.link),
                hull: Arc::new(hull),
            });
        }
        let flange = LinkId(bodies.len() - 1);
        let model = RobotModel::from_parts(
            &self.name,
            bodies,
            joints,
            flange,
            pose_from_mm_rpy_deg(self.tool.xyz_mm, self.tool.rpy_deg),
            world_from_base,
            self.tool.r_tool_mm * 1e-3,
            capsules,
            Vec::new(),
        )
        .map_err(|e| match e {
            ModelError::NotFinite { field, .. } => ModelError::NotFinite {
                file: file.into(),
                field,
            },
            other => other,
        })?;
        if hulls.is_empty() {
            Ok(model)
        } else {
            model.with_hulls(hulls)
        }
    }
}
