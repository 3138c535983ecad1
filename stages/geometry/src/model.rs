//! The in-memory [`RobotModel`] every kinematic and collision function takes:
//! a [`PlainModel`] (what the model file or URDF says, validated) plus the
//! caches derived from it once: the analytic IK solver, the joint-motion
//! sweep bound and the self-collision capsule pairs.
//!
//! The derived data is built here, over the plain model, by modules that
//! only see the plain model ([`crate::ik`]'s solver selection,
//! [`crate::motion_bound`], [`crate::self_pairs`]), so no module below this
//! one imports it (the layering is in the crate docs). `RobotModel`
//! dereferences to [`PlainModel`]: every accessor of the plain model is a
//! method of the robot model too.

use std::ops::Deref;

use nalgebra::Isometry3;

use crate::error::ModelError;
use crate::ik::select::ClosedForm;
use crate::motion_bound::SweepBound;

pub use crate::model_file::{
    is_tool_over_file, pose_from_mm_rpy_deg, shipped_toml, CapsuleRow, HullRow, JointRow, PoseRow, RobotFile,
    ToolOverFile, ToolRow, SHIPPED_MODELS,
};
pub use crate::plain::{Body, JointSpec, LinkCapsule, LinkHull, LinkId, LinkMesh, Motion, PlainModel, ToolBody};
pub use crate::tool_file::ToolBodyRow;

/// A validated robot with its derived caches (IK solver, sweep bound, self-collision pairs).
#[derive(Debug, Clone)]
pub struct RobotModel {
    plain: PlainModel,
    pub(crate) closed_form: Option<ClosedForm>,
    pub(crate) sweep: SweepBound,
    pub(crate) self_pairs: Vec<(usize, usize)>,
}

impl Deref for RobotModel {
    type Target = PlainModel;
    #[inline]
    fn deref(&self) -> &PlainModel {
        &self.plain
    }
}

impl RobotModel {
    /// Derives the caches over a validated plain model.
    pub fn new(plain: PlainModel) -> Self {
        RobotModel {
            closed_form: ClosedForm::derive(&plain),
            sweep: SweepBound::derive(&plain),
            self_pairs: crate::self_pairs::derive_self_pairs(&plain),
            plain,
        }
    }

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
        let plain = PlainModel::new(
            name,
            bodies,
            joints,
            flange,
            flange_from_tool,
            world_from_base,
            r_tool_m,
            capsules,
            meshes,
        )?;
        Ok(RobotModel::new(plain))
    }

    /// The plain model under the caches.
    pub fn plain(&self) -> &PlainModel {
        &self.plain
    }
    /// The same robot with convex pieces for the exact phase; each must lie inside its body's capsules.
    pub fn with_hulls(&self, hulls: Vec<LinkHull>) -> Result<Self, ModelError> {
        let mut plain = self.plain.clone();
        plain.set_hulls(hulls)?;
        self.rebuild(plain)
    }
    /// The same robot with these tool bodies (flange frame) in place of its own: one must be the contact
    /// body when there are any, and their names must differ.
    pub fn with_tool_bodies(&self, bodies: Vec<ToolBody>) -> Result<Self, ModelError> {
        let file = self.name().to_string();
        if !bodies.is_empty() && !bodies.iter().any(|b| b.contact) {
            return Err(ModelError::Toml {
                file,
                message: "tool bodies: expected one to be the contact body (the wheel)".into(),
            });
        }
        if let Some((i, b)) = bodies
            .iter()
            .enumerate()
            .find(|(i, b)| bodies[..*i].iter().any(|o| o.name == b.name))
        {
            return Err(ModelError::Toml {
                file,
                message: format!("tool bodies[{i}]: another tool body is named `{}`", b.name),
            });
        }
        let mut plain = self.plain.clone();
        plain.set_tool_bodies(bodies);
        self.rebuild(plain)
    }
    /// True when the closed-form 6R spherical-wrist IK applies (a wrist centre placed by joints 1-3).
    pub fn has_closed_form_ik(&self) -> bool {
        self.closed_form.as_ref().is_some_and(|c| c.has_wrist_centre())
    }
    /// Displacement bound used by the motion checks.
    pub fn sweep_bound(&self) -> &SweepBound {
        &self.sweep
    }
    /// Capsule index pairs checked for self-collision.
    pub fn self_collision_pairs(&self) -> &[(usize, usize)] {
        &self.self_pairs
    }
    /// The same robot with another tool; the model's tool bodies go with the old tool.
    pub fn with_tool(&self, flange_from_tool: Isometry3<f64>, r_tool_m: f64) -> Result<Self, ModelError> {
        self.revalidated(|m| {
            m.flange_from_tool = flange_from_tool;
            m.r_tool_m = r_tool_m;
            m.tool_bodies.clear();
        })
    }
    /// The same robot mounted elsewhere.
    pub fn with_base(&self, world_from_base: Isometry3<f64>) -> Result<Self, ModelError> {
        self.revalidated(|m| m.world_from_base = world_from_base)
    }
    /// The same robot with other link capsules (the tool bodies' capsules are kept after them).
    pub fn with_capsules(&self, capsules: Vec<LinkCapsule>) -> Result<Self, ModelError> {
        self.revalidated(|m| m.capsules = capsules)
    }
    /// Edits the plain model, validates it again (hulls and tool bodies kept) and derives the caches anew.
    fn revalidated(&self, f: impl FnOnce(&mut PlainModel)) -> Result<Self, ModelError> {
        let mut m = self.plain.clone();
        m.capsules.truncate(m.link_capsules);
        f(&mut m);
        let hulls = std::mem::take(&mut m.hulls);
        let tool_bodies = std::mem::take(&mut m.tool_bodies);
        let mut plain = PlainModel::new(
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
        plain.hulls = hulls;
        plain.set_tool_bodies(tool_bodies);
        self.rebuild(plain)
    }
    /// A model over `plain` that keeps this model's IK settings.
    fn rebuild(&self, plain: PlainModel) -> Result<Self, ModelError> {
        let mut out = RobotModel::new(plain);
        if let (Some(a), Some(b)) = (self.closed_form.as_ref(), out.closed_form.as_mut()) {
            b.step_rad = a.step_rad;
        }
        Ok(out)
    }

    /// Parses and validates a TOML robot model file (or a [`ToolOverFile`]); `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, ModelError> {
        parse_model_file(text, file)?.build(file)
    }

    /// [`RobotModel::from_toml`] for a file whose tool bodies name STL meshes: `mesh_bytes` maps a
    /// mesh file name (as written) to its bytes; the caller resolves it (relative to the model file).
    pub fn from_toml_with_meshes(
        text: &str,
        file: &str,
        mesh_bytes: &dyn Fn(&str) -> Result<Vec<u8>, String>,
    ) -> Result<Self, ModelError> {
        parse_model_file(text, file)?
            .build_plain_with_meshes(file, mesh_bytes)
            .map(RobotModel::new)
    }

    /// One of the models shipped with the crate (`viper_s650`, `kuka_kr180_r2500`).
    pub fn shipped(name: &str) -> Result<Self, ModelError> {
        let text = shipped_toml(name).ok_or_else(|| ModelError::UnknownShipped(name.into()))?;
        RobotModel::from_toml(text, name)
    }
}

impl RobotFile {
    /// Validates the file and builds the model with its derived caches; every error names its field.
    pub fn build(&self, file: &str) -> Result<RobotModel, ModelError> {
        self.build_plain(file).map(RobotModel::new)
    }
}

/// A model file's text as a [`RobotFile`]: a DH model file, or a [`ToolOverFile`] over a shipped model.
fn parse_model_file(text: &str, file: &str) -> Result<RobotFile, ModelError> {
    let toml_err = |e: toml::de::Error| ModelError::Toml {
        file: file.into(),
        message: e.to_string(),
    };
    // A model file needs `joints` and a tool-over file has none: only a text
    // that is no model file is tried as the other (one parse of a long model file).
    match toml::from_str(text) {
        Ok(raw) => Ok(raw),
        Err(_) if is_tool_over_file(text) => toml::from_str::<ToolOverFile>(text).map_err(toml_err)?.robot_file(file),
        Err(e) => Err(toml_err(e)),
    }
}
