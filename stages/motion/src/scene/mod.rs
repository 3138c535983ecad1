//! The planner's view of one part: the robot mounted for the part, its
//! capsules plus the tool's, the obstacles, cached task IK and the planner's
//! own collision checks (configurations, arm-only configurations, whole
//! trajectories). Built over `spindle-geometry`'s public API (FK, IK,
//! wrist-centre IK, link capsules, and its obstacles' capsule test).

use crate::catalog::ResolvedPart;
use crate::family::touch::Touched;
use crate::law::JointLimits;
use crate::params::MotionParams;
use crate::penalty::ConfigPenalty;
use nalgebra::{Isometry3, Point3, Vector3};
use spindle_geometry::capsule::Capsule;
use spindle_geometry::exact::ExactConvex;
use spindle_geometry::model::RobotModel;
use spindle_geometry::SweepBound;
use std::collections::HashMap;
use std::sync::atomic::AtomicU64;
use std::sync::RwLock;

mod build;
mod certify;
mod checks;
mod shadow;
mod tasks;

pub use certify::{CertificationStats, MAX_EVALUATIONS, RESOLUTION_M};

/// What a capsule belongs to, for the exemption and self-collision rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Group {
    /// The fixed base: never checked against obstacles (the base plate sits on
    /// the table; an enclosed base is rejected at validation).
    Base,
    /// Bodies moved by joints 1-3 only.
    Arm,
    /// Bodies moved by the wrist joints.
    Wrist,
    /// The spindle body.
    Tool,
    /// The tool's contact zone (the wheel).
    Contact,
}

#[derive(Debug, Clone)]
struct BodyCapsule {
    body: usize,
    local: Capsule,
    group: Group,
    /// The body's hulls inside this capsule: the exact phase that may clear its hits (none: the capsule decides).
    hulls: Vec<std::sync::Arc<ExactConvex>>,
    /// The tool body's name from the model file (`None`: a link, or the tool from the pipeline parameters).
    name: Option<String>,
}

/// What a [`Hit`] touches, in words a user can act on.
#[derive(Debug, Clone, PartialEq)]
pub struct HitDetail {
    /// The robot body: a link name (`link3`), a tool body named in the model file (`spindle`,
    /// `wheel`, ...), or, for the tool from the pipeline parameters, `spindle body` or `wheel`.
    pub body: String,
    /// The obstacle id, `self: <link>` for a self-collision, or `joint limits`.
    pub obstacle: String,
    /// Signed distance of the body to it, m: negative = penetration depth,
    /// between 0 and the safety margin = a near contact inside the margin.
    pub distance_m: f64,
}

/// What the exact phase did (counts over a scene's lifetime, all threads).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExactPhaseStats {
    /// Capsule hits handed to the exact phase.
    pub queries: u64,
    /// Of those, hits the exact test cleared.
    pub cleared: u64,
    /// Time spent in the exact phase, ns.
    pub nanos: u64,
}

/// One IK solution of a task for one redundant angle.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// Joint vector, rad.
    pub q: Vec<f64>,
    /// Branch label (shoulder/elbow/wrist and turns).
    pub branch: String,
    /// The configuration penalty, s (0 without one).
    pub penalty_s: f64,
}

/// A collision found by the planner's check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Index of the obstacle in the part, or `None` for a self-collision.
    pub obstacle: Option<usize>,
    /// The colliding capsule's body index (the tool's capsules: the flange).
    pub body: usize,
    /// The colliding capsule (index into the scene's capsules).
    pub capsule: usize,
    /// The other capsule of a self-collision.
    pub other_capsule: Option<usize>,
}

/// Contact points near which the tool's contact zone is exempt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exemption {
    /// TCP positions of the start and end tasks (world, m).
    pub points: [Point3<f64>; 2],
    /// Radius of the exempt approach zone, m.
    pub radius_m: f64,
}

/// The departures of a task's configurations at one angle ([`Scene::task_departures`]).
pub type Departures = std::sync::Arc<Vec<Option<Vec<f64>>>>;

/// A robot, a part and the parameters, ready to plan.
pub struct Scene<'a> {
    /// Robot mounted at the part's base pose.
    pub model: RobotModel,
    /// The validated part.
    pub part: &'a ResolvedPart,
    /// Stage parameters.
    pub params: &'a MotionParams,
    /// Joint speed/acceleration limits.
    pub limits: JointLimits,
    /// Lower position limits, rad.
    pub q_min: Vec<f64>,
    /// Upper position limits, rad.
    pub q_max: Vec<f64>,
    /// Radius of the sphere about the wrist centre containing the tool, m.
    pub r_tool_m: f64,
    wrist_in_tool: Point3<f64>,
    capsules: Vec<BodyCapsule>,
    /// Bounding sphere (centre, radius) of each bounded obstacle, for a quick reject.
    obstacle_spheres: Vec<Option<(Point3<f64>, f64)>>,
    /// Per capsule, the obstacles it is checked against (the base and exempt
    /// links left out), each with the capsule-centre distance to the
    /// obstacle's sphere centre beyond which they cannot meet.
    targets: Vec<Vec<(usize, f64)>>,
    /// Per capsule, a sphere (centre, reach) holding the reach of every
    /// bounded target: a capsule centre beyond it meets none of them and
    /// only `unbounded_targets` are tested (`None`: no bounded target).
    target_clusters: Vec<Option<(Point3<f64>, f64)>>,
    /// Per capsule, its targets without a bounding sphere, in `targets`' order.
    unbounded_targets: Vec<Vec<(usize, f64)>>,
    /// Joint-motion bound over every body of the scene (the tool's capsules included).
    sweep: SweepBound,
    /// Self-collision pairs with the centre distance beyond which they cannot meet.
    self_pairs: Vec<(usize, usize, f64)>,
    margin_m: f64,
    exact_queries: AtomicU64,
    exact_cleared: AtomicU64,
    exact_nanos: AtomicU64,
    certification: certify::CertificationCounters,
    penalty: Option<&'a dyn ConfigPenalty>,
    ik_cache: RwLock<HashMap<(usize, u64), (std::sync::Arc<Vec<Config>>, Touched)>>,
    departure_cache: RwLock<HashMap<(usize, u64), Departures>>,
    departure_free: RwLock<HashMap<(usize, u64, usize), (bool, Touched)>>,
    /// Per (task, angle bits, configuration): whether the move from its departure back to it passes the sampled check.
    approach_free: RwLock<HashMap<(usize, u64, usize), bool>>,
    /// Obstacles of the part's other variants: checked only to record what they would change.
    shadows: Vec<crate::catalog::PartObstacle>,
    shadow_spheres: Vec<Option<(Point3<f64>, f64)>>,
    /// Per capsule, the shadows it is checked against (as `targets`).
    shadow_targets: Vec<Vec<(usize, f64)>>,
    /// Per capsule, a sphere (centre, reach) holding every shadow target's
    /// reach: a capsule centre beyond it meets none of them (`None`: some
    /// shadow is unbounded, or none is checked).
    shadow_clusters: Vec<Option<(Point3<f64>, f64)>>,
    /// True when checks mark what they depend on ([`crate::family::touch`]).
    recording: bool,
    /// The family's IK memo and this scene's mount key ([`Scene::with_ik_memo`]).
    ik_memo: Option<(std::sync::Arc<crate::family::IkMemo>, [u8; 32])>,
}

impl Drop for Scene<'_> {
    fn drop(&mut self) {
        use crate::release::take_map;
        let caches = (
            take_map(&mut self.ik_cache),
            take_map(&mut self.departure_cache),
            take_map(&mut self.departure_free),
            take_map(&mut self.approach_free),
        );
        let entries = caches.0.len() + caches.1.len() + caches.2.len() + caches.3.len();
        crate::release::drop_large(caches, entries);
    }
}

/// `robot` as `part` mounts it (its base pose and, when it names one, its tool).
pub fn mounted(robot: &RobotModel, part: &ResolvedPart) -> Result<RobotModel, String> {
    let model = robot
        .with_base(part.world_from_base * robot.world_from_base())
        .map_err(|e| e.to_string())?;
    match part.flange_from_tool {
        Some(t) => model.with_tool(t, model.r_tool_m()).map_err(|e| e.to_string()),
        None => Ok(model),
    }
}

/// The pose the tool must take at a task for redundant angle `theta_rad`:
/// the task frame turned about its own z (the spindle axis).
pub fn tool_pose(task: &Isometry3<f64>, theta_rad: f64) -> Isometry3<f64> {
    task * nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta_rad)
}

/// Half the axis length of a capsule (rigid motions keep it).
fn half_length(c: &Capsule) -> f64 {
    0.5 * (c.b - c.a).norm()
}

/// How far from capsule `c`'s centre its body reaches, with the margin `margin_m`.
fn centre_reach(c: &Capsule, margin_m: f64) -> f64 {
    half_length(c) + c.radius_m + margin_m
}
