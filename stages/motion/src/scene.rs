//! The planner's view of one part: the robot mounted for the part, its
//! capsules plus the tool's, the obstacles, cached task IK and the planner's
//! own collision checks (configurations, arm-only configurations, whole
//! trajectories). Built over `spindle-geometry`'s public API (FK, IK,
//! wrist-centre IK, link capsules, and its obstacles' capsule test).

use crate::catalog::{ObstacleRole, ResolvedPart};
use crate::family::touch::{self, Touched};
use crate::law::{JointLimits, Trajectory};
use crate::params::MotionParams;
use crate::penalty::ConfigPenalty;
use nalgebra::{Isometry3, Point3, Vector3};
use spindle_geometry::capsule::Capsule;
use spindle_geometry::collision::{capsule_obstacle, hull_inside};
use spindle_geometry::exact::{ExactConvex, HULL_ROUNDING_M};
use spindle_geometry::fk::{fk_unchecked, links_into};
use spindle_geometry::ik;
use spindle_geometry::model::{LinkCapsule, RobotModel};
use spindle_geometry::SweepBound;
use std::cell::RefCell;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::RwLock;
use std::time::Instant;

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
}

/// What a [`Hit`] touches, in words a user can act on.
#[derive(Debug, Clone, PartialEq)]
pub struct HitDetail {
    /// The robot body: a link name (`link3`), `spindle body` or `wheel`.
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
    /// Joint-motion bound over every body of the scene (the tool's capsules included).
    sweep: SweepBound,
    /// Self-collision pairs with the centre distance beyond which they cannot meet.
    self_pairs: Vec<(usize, usize, f64)>,
    margin_m: f64,
    exact_queries: AtomicU64,
    exact_cleared: AtomicU64,
    exact_nanos: AtomicU64,
    penalty: Option<&'a dyn ConfigPenalty>,
    ik_cache: RwLock<HashMap<(usize, u64), (std::sync::Arc<Vec<Config>>, Touched)>>,
    departure_cache: RwLock<HashMap<(usize, u64), Departures>>,
    departure_free: RwLock<HashMap<(usize, u64, usize), (bool, Touched)>>,
    /// Obstacles of the part's other variants: checked only to record what they would change.
    shadows: Vec<crate::catalog::PartObstacle>,
    shadow_spheres: Vec<Option<(Point3<f64>, f64)>>,
    /// Per capsule, the shadows it is checked against (as `targets`).
    shadow_targets: Vec<Vec<(usize, f64)>>,
    /// True when checks mark what they depend on ([`crate::family::touch`]).
    recording: bool,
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

impl<'a> Scene<'a> {
    /// Mounts `robot` for `part` and adds the tool envelope of `params`.
    pub fn new(robot: &RobotModel, part: &'a ResolvedPart, params: &'a MotionParams) -> Result<Self, String> {
        let model = mounted(robot, part)?;
        let joints = model.joints();
        let limits = JointLimits {
            qdot_max_rad_s: joints.iter().map(|j| j.speed).collect(),
            qddot_max_rad_s2: joints
                .iter()
                .map(|j| j.accel.unwrap_or(j.speed * params.default_accel_per_s))
                .collect(),
        };
        let q_min = joints.iter().map(|j| j.limits[0]).collect();
        let q_max = joints.iter().map(|j| j.limits[1]).collect();
        let bodies = model.bodies();
        let depth: Vec<usize> = (0..bodies.len())
            .map(|k| {
                let (mut d, mut cur) = (0, bodies[k].parent);
                while let Some(c) = cur {
                    d += 1;
                    cur = bodies[c].parent;
                }
                d
            })
            .collect();
        let flange = model.flange().0;
        // The model's tool geometry: the flange capsules in front of the flange plane.
        let is_tool = |lc: &LinkCapsule| lc.link.0 == flange && lc.capsule.a.z.max(lc.capsule.b.z) > 1e-6;
        // (body, capsule, whether the body's hulls may clear its hits: link capsules only, which contain the hull).
        let local_capsules: Vec<(usize, Capsule, bool)> = if model.capsules().is_empty() {
            skeleton_capsules(&model, params)
                .into_iter()
                .map(|(b, c)| (b, c, false))
                .collect()
        } else {
            model
                .capsules()
                .iter()
                // A part that mounts its own tool replaces the model's tool geometry.
                .filter(|lc| part.flange_from_tool.is_none() || !is_tool(lc))
                .map(|lc| (lc.link.0, lc.capsule, params.exact_phase && !is_tool(lc)))
                .collect()
        };

        // A capsule belongs to the arm when the wrist joints do not move it:
        // compare its world position with the wrist joints at zero and turned.
        let dof = model.dof();
        let q0 = vec![0.0; dof];
        let mut q1 = q0.clone();
        for (j, v) in q1.iter_mut().enumerate().skip(3) {
            *v = 0.7 + 0.3 * j as f64;
        }
        let (f0, f1) = (fk_unchecked(&model, &q0), fk_unchecked(&model, &q1));
        let mut capsules: Vec<BodyCapsule> = local_capsules
            .into_iter()
            .map(|(body, local, refine)| {
                let hulls: Vec<std::sync::Arc<ExactConvex>> = model
                    .hulls()
                    .iter()
                    .filter(|h| refine && h.link.0 == body && hull_inside(&h.hull, &local))
                    .map(|h| h.hull.clone())
                    .collect();
                let (w0, w1) = (
                    local.transformed(&f0.world_from_link[body]),
                    local.transformed(&f1.world_from_link[body]),
                );
                let still = (w0.a - w1.a).norm() < 1e-9 && (w0.b - w1.b).norm() < 1e-9;
                let group = if bodies[body].joint().is_none() && bodies[body].parent.is_none() {
                    Group::Base
                } else if still {
                    Group::Arm
                } else {
                    Group::Wrist
                };
                BodyCapsule {
                    body,
                    local,
                    group,
                    hulls,
                }
            })
            .collect();
        let tcp = Point3::from(model.flange_from_tool().translation.vector);
        let t = &params.tool;
        // The contact zone runs back from the TCP along the spindle (tool z),
        // so a right-angle head keeps its body off the face it grinds.
        let split = tcp - model.flange_from_tool().rotation * Vector3::z() * (t.contact_length_mm * 1e-3);
        // The spindle body, unless the model's own tool geometry is in use.
        let model_tool = part.flange_from_tool.is_none()
            && model
                .capsules()
                .iter()
                .any(|lc| lc.link.0 == flange && lc.capsule.a.z.max(lc.capsule.b.z) > 1e-6);
        if !model_tool {
            capsules.push(BodyCapsule {
                body: flange,
                local: Capsule::new(Point3::origin(), split, t.body_radius_mm * 1e-3),
                group: Group::Tool,
                hulls: Vec::new(),
            });
        }
        capsules.push(BodyCapsule {
            body: flange,
            local: Capsule::new(split, tcp, t.contact_radius_mm * 1e-3),
            group: Group::Contact,
            hulls: Vec::new(),
        });
        let wrist_in_tool = ik::wrist_centre_in_tool(&model);
        let r_tool_m = match wrist_in_tool {
            // The tool envelope about the wrist centre: farthest capsule point.
            Some(w) => {
                let world_w = model.flange_from_tool() * w;
                capsules
                    .iter()
                    .filter(|c| matches!(c.group, Group::Tool | Group::Contact))
                    .map(|c| (c.local.a - world_w).norm().max((c.local.b - world_w).norm()) + c.local.radius_m)
                    .fold(model.r_tool_m(), f64::max)
            }
            None => model.r_tool_m(),
        };
        let margin_m = params.safety_margin_mm * 1e-3;
        let obstacle_spheres: Vec<Option<(Point3<f64>, f64)>> =
            part.obstacles.iter().map(|o| o.shape.bounding_sphere()).collect();
        let targets = capsules
            .iter()
            .map(|c| {
                if c.group == Group::Base {
                    return Vec::new();
                }
                let own = half_length(&c.local) + c.local.radius_m + margin_m;
                part.obstacles
                    .iter()
                    .enumerate()
                    .filter(|(_, o)| !o.exempt_links.contains(&c.body))
                    .map(|(oi, _)| (oi, obstacle_spheres[oi].map_or(f64::INFINITY, |s| s.1 + own)))
                    .collect()
            })
            .collect();
        let mut self_pairs = Vec::new();
        if params.self_collision {
            // Wrist and tool against base and arm, skipping bodies within two
            // joints of each other along the chain (they meet by design).
            for (i, ci) in capsules.iter().enumerate() {
                for (j, cj) in capsules.iter().enumerate() {
                    let wrist_side = matches!(ci.group, Group::Wrist | Group::Tool | Group::Contact);
                    let arm_side = matches!(cj.group, Group::Base | Group::Arm);
                    if wrist_side && arm_side && depth[ci.body].abs_diff(depth[cj.body]) > 2 {
                        let reach = half_length(&ci.local)
                            + half_length(&cj.local)
                            + ci.local.radius_m
                            + cj.local.radius_m
                            + margin_m;
                        self_pairs.push((i, j, reach));
                    }
                }
            }
        }
        // The bound must cover the tool bodies the scene adds to the model's capsules.
        let sweep = model
            .with_capsules(
                capsules
                    .iter()
                    .map(|c| LinkCapsule {
                        link: spindle_geometry::LinkId(c.body),
                        capsule: c.local,
                    })
                    .collect(),
            )
            .map_err(|e| e.to_string())?
            .sweep_bound()
            .clone();
        Ok(Self {
            model,
            part,
            params,
            limits,
            q_min,
            q_max,
            r_tool_m,
            wrist_in_tool: wrist_in_tool.unwrap_or_else(Point3::origin),
            capsules,
            obstacle_spheres,
            targets,
            self_pairs,
            sweep,
            margin_m,
            exact_queries: AtomicU64::new(0),
            exact_cleared: AtomicU64::new(0),
            exact_nanos: AtomicU64::new(0),
            penalty: None,
            ik_cache: RwLock::new(HashMap::new()),
            departure_cache: RwLock::new(HashMap::new()),
            departure_free: RwLock::new(HashMap::new()),
            shadows: Vec::new(),
            shadow_spheres: Vec::new(),
            shadow_targets: Vec::new(),
            recording: false,
        })
    }

    /// The scene recording, in every check, which own obstacle decided it
    /// and which of `shadows` (obstacles of other variants of the part)
    /// would have changed it: a shadow is marked when the check was free
    /// and the shadow's capsule test hits (or, for a hit, when the shadow
    /// hits a capsule at or before the hit one, so it could be the first
    /// contact). Shadows never change a verdict. See [`crate::family`].
    pub fn with_shadows(mut self, shadows: Vec<crate::catalog::PartObstacle>) -> Self {
        self.shadow_spheres = shadows.iter().map(|o| o.shape.bounding_sphere()).collect();
        self.shadow_targets = self
            .capsules
            .iter()
            .map(|c| {
                if c.group == Group::Base {
                    return Vec::new();
                }
                let own = half_length(&c.local) + c.local.radius_m + self.margin_m;
                shadows
                    .iter()
                    .enumerate()
                    .filter(|(_, o)| !o.exempt_links.contains(&c.body))
                    .map(|(oi, _)| (oi, self.shadow_spheres[oi].map_or(f64::INFINITY, |s| s.1 + own)))
                    .collect()
            })
            .collect();
        self.shadows = shadows;
        self.recording = true;
        self
    }

    /// The scene's address, naming its recordings.
    fn addr(&self) -> usize {
        self as *const Self as usize
    }

    /// Runs `f` recording the obstacles its checks touch (nothing is
    /// recorded unless the scene has [`Scene::with_shadows`]).
    pub fn record<R>(&self, f: impl FnOnce() -> R) -> (R, Touched) {
        self.record_from(Touched::default(), f)
    }

    /// [`Scene::record`] starting from marks known to hold (`seed`): the
    /// checks skip the shadows it marks already.
    pub fn record_from<R>(&self, seed: Touched, f: impl FnOnce() -> R) -> (R, Touched) {
        if !self.recording {
            return (f(), Touched::default());
        }
        touch::record(self.addr(), seed, f)
    }

    /// Adds `touched` (recorded by a job on another thread) to this thread's open recording.
    pub fn merge_recorded(&self, touched: &Touched) {
        if self.recording {
            touch::merge_into_open(self.addr(), touched);
        }
    }

    fn mark_own(&self, oi: usize) {
        if self.recording {
            touch::mark(self.addr(), false, oi);
        }
    }

    /// Marks the shadows hitting capsules `..=last` of `caps` (all for `usize::MAX`).
    fn mark_shadows(&self, caps: &[Capsule], exempt_now: bool, last: usize) {
        touch::with_open(self.addr(), |t| {
            let Some(t) = t else { return };
            t.shadows.resize(self.shadows.len().max(t.shadows.len()), false);
            for (ci, c) in caps.iter().enumerate().take(last.saturating_add(1)) {
                let group = self.capsules[ci].group;
                let mid = nalgebra::center(&c.a, &c.b);
                for &(si, reach) in &self.shadow_targets[ci] {
                    // Marked already: nothing more to learn from this shadow.
                    if t.shadows[si] {
                        continue;
                    }
                    if let Some((centre, _)) = self.shadow_spheres[si] {
                        if (mid - centre).norm_squared() > reach * reach {
                            continue;
                        }
                    }
                    let o = &self.shadows[si];
                    if exempt_now && group == Group::Contact && o.role == ObstacleRole::Workpiece {
                        continue;
                    }
                    if o.shape.capsule_hits(c, self.margin_m) {
                        t.shadows[si] = true;
                    }
                }
            }
        })
    }

    /// Marks the own obstacle containing `p` (the first, as the reach report names it) and every shadow containing it.
    pub fn mark_inside(&self, p: &Point3<f64>) {
        if !self.recording {
            return;
        }
        if let Some(oi) = self.part.obstacles.iter().position(|o| o.shape.depth_m(p) > 0.0) {
            self.mark_own(oi);
        }
        for (si, o) in self.shadows.iter().enumerate() {
            if o.shape.depth_m(p) > 0.0 {
                touch::mark(self.addr(), true, si);
            }
        }
    }

    /// The scene with a configuration penalty: task configurations it
    /// rejects are dropped, the others carry their penalty.
    pub fn with_penalty(mut self, penalty: Option<&'a dyn ConfigPenalty>) -> Self {
        self.penalty = penalty;
        self
    }

    /// True when a configuration penalty is in use.
    pub fn has_penalty(&self) -> bool {
        self.penalty.is_some()
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.model.dof()
    }

    /// Runs `f` on the world capsules of configuration `q` and the TCP
    /// position, in per-thread buffers (the planner's checks allocate nothing).
    fn with_world_capsules<R>(&self, q: &[f64], f: impl FnOnce(&[Capsule], Point3<f64>, &[Isometry3<f64>]) -> R) -> R {
        thread_local! {
            static BUF: RefCell<(Vec<Isometry3<f64>>, Vec<Capsule>)> = const { RefCell::new((Vec::new(), Vec::new())) };
        }
        BUF.with(|buf| {
            let (links, caps) = &mut *buf.borrow_mut();
            links_into(&self.model, q, links);
            caps.clear();
            caps.extend(self.capsules.iter().map(|c| c.local.transformed(&links[c.body])));
            let tool = links[self.model.flange().0] * self.model.flange_from_tool();
            f(caps, Point3::from(tool.translation.vector), links)
        })
    }

    /// The planner's check of one configuration (obstacles and self-collision).
    pub fn check_config(&self, q: &[f64], exempt: Option<&Exemption>) -> Option<Hit> {
        if !self.model.within_limits(q, 1e-9) {
            return Some(Hit {
                obstacle: None,
                body: 0,
                capsule: usize::MAX,
                other_capsule: None,
            });
        }
        self.with_world_capsules(q, |caps, tcp, links| {
            let exempt_now = exempt.is_some_and(|e| e.points.iter().any(|p| (p - tcp).norm() <= e.radius_m));
            let hit = self.own_hit(caps, links, exempt_now);
            if self.recording {
                match hit {
                    Some(Hit {
                        obstacle: Some(oi),
                        capsule,
                        ..
                    }) => {
                        self.mark_own(oi);
                        self.mark_shadows(caps, exempt_now, capsule);
                    }
                    _ => self.mark_shadows(caps, exempt_now, usize::MAX),
                }
            }
            hit
        })
    }

    /// The first own contact of posed capsules `caps` (obstacles in capsule-major order, then self-collision).
    fn own_hit(&self, caps: &[Capsule], links: &[Isometry3<f64>], exempt_now: bool) -> Option<Hit> {
        {
            for (ci, c) in caps.iter().enumerate() {
                let group = self.capsules[ci].group;
                let mid = nalgebra::center(&c.a, &c.b);
                for &(oi, reach) in &self.targets[ci] {
                    if let Some((centre, _)) = self.obstacle_spheres[oi] {
                        if (mid - centre).norm_squared() > reach * reach {
                            continue;
                        }
                    }
                    let o = &self.part.obstacles[oi];
                    if exempt_now && group == Group::Contact && o.role == ObstacleRole::Workpiece {
                        continue;
                    }
                    if o.shape.capsule_hits(c, self.margin_m)
                        && !self.exact_clears(ci, oi, &links[self.capsules[ci].body])
                    {
                        return Some(Hit {
                            obstacle: Some(oi),
                            body: self.capsules[ci].body,
                            capsule: ci,
                            other_capsule: None,
                        });
                    }
                }
            }
            for &(i, j, reach) in &self.self_pairs {
                let (ci, cj) = (&caps[i], &caps[j]);
                // Bounding spheres first: most pairs are far apart.
                if (nalgebra::center(&ci.a, &ci.b) - nalgebra::center(&cj.a, &cj.b)).norm_squared() > reach * reach {
                    continue;
                }
                let (d, _, _) = spindle_geometry::capsule::capsule_capsule(ci, cj);
                if d <= self.margin_m {
                    return Some(Hit {
                        obstacle: None,
                        body: self.capsules[i].body,
                        capsule: i,
                        other_capsule: Some(j),
                    });
                }
            }
            None
        }
    }

    /// Check of the arm only (bodies moved by joints 1-3) plus a sphere of
    /// radius `r_tool_m` about the wrist centre against the fixtures: the
    /// graph method's via points and branches (3.3.1-3.3.2). `q` has the
    /// robot's dof; its wrist joints do not matter.
    pub fn check_arm(&self, q: &[f64], wrist: &Point3<f64>) -> bool {
        let fk = fk_unchecked(&self.model, q);
        for (ci, c) in self.capsules.iter().enumerate().filter(|(_, c)| c.group == Group::Arm) {
            let pose = &fk.world_from_link[c.body];
            let w = c.local.transformed(pose);
            if let Some(oi) = self.part.obstacles.iter().enumerate().position(|(oi, o)| {
                !o.exempt_links.contains(&c.body)
                    && o.shape.capsule_hits(&w, self.margin_m)
                    && !self.exact_clears(ci, oi, pose)
            }) {
                self.mark_own(oi);
                return false;
            }
        }
        let sphere = Capsule::new(*wrist, *wrist, self.r_tool_m);
        if let Some(oi) = self
            .part
            .obstacles
            .iter()
            .position(|o| o.role == ObstacleRole::Fixture && o.shape.capsule_hits(&sphere, self.margin_m))
        {
            self.mark_own(oi);
            return false;
        }
        // Free: a shadow the arm or the tool sphere would hit changes the verdict.
        if self.recording {
            touch::with_open(self.addr(), |t| {
                let Some(t) = t else { return };
                t.shadows.resize(self.shadows.len().max(t.shadows.len()), false);
                for (ci, c) in self.capsules.iter().enumerate().filter(|(_, c)| c.group == Group::Arm) {
                    let w = c.local.transformed(&fk.world_from_link[c.body]);
                    let mid = nalgebra::center(&w.a, &w.b);
                    for &(si, reach) in &self.shadow_targets[ci] {
                        if t.shadows[si] {
                            continue;
                        }
                        if let Some((centre, _)) = self.shadow_spheres[si] {
                            if (mid - centre).norm_squared() > reach * reach {
                                continue;
                            }
                        }
                        if self.shadows[si].shape.capsule_hits(&w, self.margin_m) {
                            t.shadows[si] = true;
                        }
                    }
                }
                for (si, o) in self.shadows.iter().enumerate() {
                    if !t.shadows[si] && o.role == ObstacleRole::Fixture && o.shape.capsule_hits(&sphere, self.margin_m)
                    {
                        t.shadows[si] = true;
                    }
                }
            });
        }
        true
    }

    /// The exact phase: true when no hull of capsule `ci`'s body (posed by
    /// `world_from_body`) comes within the safety margin of obstacle `oi`,
    /// i.e. the capsule hit is cleared.
    fn exact_clears(&self, ci: usize, oi: usize, world_from_body: &Isometry3<f64>) -> bool {
        let hulls = &self.capsules[ci].hulls;
        if hulls.is_empty() {
            return false;
        }
        let start = Instant::now();
        let shape = &self.part.obstacles[oi].shape;
        let margin = self.margin_m + HULL_ROUNDING_M;
        let clear = !hulls.iter().any(|h| shape.convex_hits(h, world_from_body, margin));
        self.exact_queries.fetch_add(1, Ordering::Relaxed);
        self.exact_cleared.fetch_add(clear as u64, Ordering::Relaxed);
        self.exact_nanos
            .fetch_add(start.elapsed().as_nanos() as u64, Ordering::Relaxed);
        clear
    }

    /// Names what `hit` at `q` touches and how deep: the body's hulls when
    /// its capsule has them (the exact phase), else the capsule.
    pub fn hit_detail(&self, q: &[f64], hit: &Hit) -> HitDetail {
        if hit.capsule == usize::MAX {
            return HitDetail {
                body: "joints".into(),
                obstacle: "joint limits".into(),
                distance_m: 0.0,
            };
        }
        let name = |ci: usize| {
            let c = &self.capsules[ci];
            match c.group {
                Group::Tool => "spindle body".to_string(),
                Group::Contact => "wheel".to_string(),
                _ => self.model.bodies()[c.body].name.clone(),
            }
        };
        self.with_world_capsules(q, |caps, _, links| {
            let c = &self.capsules[hit.capsule];
            let (obstacle, distance_m) = match (hit.obstacle, hit.other_capsule) {
                (Some(o), _) => {
                    let shape = &self.part.obstacles[o].shape;
                    let d = if c.hulls.is_empty() {
                        capsule_obstacle(&caps[hit.capsule], shape).distance_m
                    } else {
                        c.hulls
                            .iter()
                            .map(|h| shape.convex_proximity(h, &links[c.body]).distance_m)
                            .fold(f64::INFINITY, f64::min)
                    };
                    (self.part.obstacles[o].id.clone(), d)
                }
                (None, Some(j)) => (
                    format!("self: {}", name(j)),
                    spindle_geometry::capsule::capsule_capsule(&caps[hit.capsule], &caps[j]).0,
                ),
                (None, None) => ("self".into(), 0.0),
            };
            HitDetail {
                body: name(hit.capsule),
                obstacle,
                distance_m,
            }
        })
    }

    /// The signed distance of the hit capsule itself (cheap, for ranking hits; minus infinity for a joint-limit hit).
    pub fn hit_capsule_distance_m(&self, q: &[f64], hit: &Hit) -> f64 {
        if hit.capsule == usize::MAX {
            return f64::NEG_INFINITY;
        }
        self.with_world_capsules(q, |caps, _, _| match (hit.obstacle, hit.other_capsule) {
            (Some(o), _) => capsule_obstacle(&caps[hit.capsule], &self.part.obstacles[o].shape).distance_m,
            (None, Some(j)) => spindle_geometry::capsule::capsule_capsule(&caps[hit.capsule], &caps[j]).0,
            (None, None) => f64::NEG_INFINITY,
        })
    }

    /// What the exact phase did so far.
    pub fn exact_stats(&self) -> ExactPhaseStats {
        ExactPhaseStats {
            queries: self.exact_queries.load(Ordering::Relaxed),
            cleared: self.exact_cleared.load(Ordering::Relaxed),
            nanos: self.exact_nanos.load(Ordering::Relaxed),
        }
    }

    /// The point a hit at `q` is repelled from (thesis 3.5's nearest
    /// collision point O_b): the obstacle point nearest to the colliding
    /// capsule, or the other capsule's nearest point for a self-collision;
    /// `None` for a joint-limit violation.
    pub fn hit_point(&self, q: &[f64], hit: &Hit) -> Option<Point3<f64>> {
        if hit.capsule == usize::MAX {
            return None;
        }
        self.with_world_capsules(q, |caps, _, _| {
            let c = &caps[hit.capsule];
            match (hit.obstacle, hit.other_capsule) {
                (Some(o), _) => Some(self.part.obstacles[o].shape.nearest_point(c)),
                (None, Some(j)) => Some(spindle_geometry::capsule::capsule_capsule(c, &caps[j]).2),
                (None, None) => None,
            }
        })
    }

    /// The clearance of `q` under the planner's rules (m, <= 0: a contact
    /// inside the safety margin): the smallest distance, minus the margin,
    /// of any checked body to any obstacle it is checked against (hulls where
    /// the capsule has them, else the capsule; meshes less parry's
    /// tolerance), half of every self-collision pair's; for the contact zone
    /// against the workpiece the larger of its clearance and the TCP's depth
    /// inside the exemption zone (a step shorter than that cannot bring the
    /// wheel into the workpiece outside the zone).
    pub fn clearance_m(&self, q: &[f64], exempt: Option<&Exemption>) -> f64 {
        if !self.model.within_limits(q, 1e-9) {
            return f64::NEG_INFINITY;
        }
        self.with_world_capsules(q, |caps, tcp, links| {
            // How far the TCP is inside the exemption zone (negative outside).
            let zone = exempt.map_or(f64::NEG_INFINITY, |e| {
                e.points
                    .iter()
                    .map(|p| e.radius_m - (p - tcp).norm())
                    .fold(f64::NEG_INFINITY, f64::max)
            });
            let (mut d, mut wheel) = (f64::INFINITY, f64::INFINITY);
            for (ci, c) in caps.iter().enumerate() {
                let bc = &self.capsules[ci];
                for &(oi, _) in &self.targets[ci] {
                    let o = &self.part.obstacles[oi];
                    let tol = if matches!(o.shape, spindle_geometry::Obstacle::Mesh(_)) {
                        spindle_geometry::collision::MESH_DISTANCE_TOL_M
                    } else {
                        0.0
                    };
                    let exact = if bc.hulls.is_empty() {
                        capsule_obstacle(c, &o.shape).distance_m
                    } else {
                        bc.hulls
                            .iter()
                            .map(|h| o.shape.convex_proximity(h, &links[bc.body]).distance_m - HULL_ROUNDING_M)
                            .fold(f64::INFINITY, f64::min)
                    };
                    let clear = exact - tol - self.margin_m;
                    if bc.group == Group::Contact && o.role == ObstacleRole::Workpiece {
                        wheel = wheel.min(clear);
                    } else {
                        d = d.min(clear);
                    }
                }
            }
            // The wheel may touch the workpiece only inside the zone: a step is safe when it
            // cannot close the wheel's gap or cannot carry the TCP out of the zone.
            d = d.min(wheel.max(zone));
            for &(i, j, _) in &self.self_pairs {
                let pair = spindle_geometry::capsule::capsule_capsule(&caps[i], &caps[j]).0;
                d = d.min(0.5 * (pair - self.margin_m));
            }
            d
        })
    }

    /// Certifies the straight joint move `qa -> qb` by conservative
    /// advancement: at a configuration with clearance `d` (see
    /// [`Scene::clearance_m`]) no body point can travel farther than
    /// `D(ds) = ds * sum_j c_j |qb_j - qa_j|` (the joint-motion bound of
    /// [`spindle_geometry::SweepBound`], over every capsule, hull and tool
    /// body of the scene) while the move advances by `ds`, so the next check
    /// may sit `ds = d / D(1)` ahead and nothing can hide in between. Any
    /// timing of the move along the same line (every motion law here is
    /// rest-to-rest along it) inherits the verdict. Returns the number of
    /// configurations evaluated, or `Err(fraction)` where the clearance
    /// fell to zero or below `resolution_m`.
    pub fn certify_segment(
        &self,
        qa: &[f64],
        qb: &[f64],
        exempt: Option<&Exemption>,
        resolution_m: f64,
    ) -> Result<usize, f64> {
        let dq: Vec<f64> = qa.iter().zip(qb).map(|(a, b)| b - a).collect();
        let total = self.sweep.displacement_bound_m(&dq);
        let mut s = 0.0;
        let mut q = qa.to_vec();
        let mut evaluations = 0;
        loop {
            for (k, v) in q.iter_mut().enumerate() {
                *v = qa[k] + dq[k] * s;
            }
            let d = self.clearance_m(&q, exempt);
            evaluations += 1;
            if d <= resolution_m {
                return Err(s);
            }
            if total <= d * (1.0 - s) || s >= 1.0 {
                return Ok(evaluations);
            }
            s = (s + d / total).min(1.0);
        }
    }

    /// Samples of `traj` such that no joint moves more than the check step.
    pub fn check_samples(&self, traj: &Trajectory) -> usize {
        traj.samples_for_step(self.params.check_step_deg.to_radians())
    }

    /// First collision along a trajectory: `(time_s, configuration, hit)`.
    ///
    /// The two ends are not checked: `traj` must run between configurations
    /// already found free under the same rules (task configurations, roadmap
    /// samples), as every planner's motion does.
    pub fn check_trajectory(&self, traj: &Trajectory, exempt: Option<&Exemption>) -> Option<(f64, Vec<f64>, Hit)> {
        let n = self.check_samples(traj);
        let d = traj.duration_s();
        let mut q = vec![0.0; traj.dof()];
        for i in 1..n {
            let t = d * i as f64 / n as f64;
            traj.eval_into(t, &mut q);
            if let Some(h) = self.check_config(&q, exempt) {
                return Some((t, q, h));
            }
        }
        None
    }

    /// Some collision time along a trajectory, if any: samples are visited
    /// coarse to fine (stride 16, 8, 4, 2, 1), so a collision is usually
    /// found after a few checks; a free trajectory costs the same as
    /// [`Scene::check_trajectory`] (whose precondition on the ends applies).
    pub fn trajectory_collides(&self, traj: &Trajectory, exempt: Option<&Exemption>) -> Option<f64> {
        let n = self.check_samples(traj);
        let d = traj.duration_s();
        let mut q = vec![0.0; traj.dof()];
        let mut stride = 16;
        let mut first = true;
        loop {
            let mut i = 0;
            while i <= n {
                // After the first pass, the multiples of the previous stride are done.
                if (first || i % (stride * 2) != 0) && i != 0 && i != n {
                    let t = d * i as f64 / n as f64;
                    traj.eval_into(t, &mut q);
                    if self.check_config(&q, exempt).is_some() {
                        return Some(t);
                    }
                }
                i += stride;
            }
            if stride == 1 {
                break;
            }
            first = false;
            stride /= 2;
        }
        None
    }

    /// Exemption zone for a move between tasks `a` and `b`.
    pub fn exemption(&self, a: usize, b: usize) -> Exemption {
        let p = |i: usize| Point3::from(self.part.tasks[i].world_from_tool.translation.vector);
        Exemption {
            points: [p(a), p(b)],
            radius_m: 0.8 * self.params.tool.approach_mm * 1e-3,
        }
    }

    /// Every IK solution of a task at `theta_rad` with the planner's verdict.
    pub fn task_ik_checked(&self, task: usize, theta_rad: f64) -> Vec<(Vec<f64>, Option<Hit>)> {
        let pose = tool_pose(&self.part.tasks[task].world_from_tool, theta_rad);
        let exempt = self.exemption(task, task);
        ik::solve(&self.model, &pose)
            .unwrap_or_default()
            .into_iter()
            .map(|s| {
                let h = self.check_config(&s.joints, Some(&exempt));
                (s.joints, h)
            })
            .collect()
    }

    /// IK solutions of task `task` at `theta_rad` that are collision-free at the
    /// task itself (contact zone exempt) and admissible under the penalty, cached.
    pub fn task_configs(&self, task: usize, theta_rad: f64) -> std::sync::Arc<Vec<Config>> {
        let key = (task, theta_rad.to_bits());
        if let Some((c, t)) = self.ik_cache.read().ok().and_then(|m| m.get(&key).cloned()) {
            if self.recording {
                touch::merge_into_open(self.addr(), &t);
            }
            return c;
        }
        let (configs, touched) = self.record(|| self.solve_task_configs(task, theta_rad));
        let configs = std::sync::Arc::new(configs);
        if let Ok(mut m) = self.ik_cache.write() {
            m.insert(key, (configs.clone(), touched));
        }
        configs
    }

    fn solve_task_configs(&self, task: usize, theta_rad: f64) -> Vec<Config> {
        let pose = tool_pose(&self.part.tasks[task].world_from_tool, theta_rad);
        let exempt = self.exemption(task, task);
        ik::solve(&self.model, &pose)
            .unwrap_or_default()
            .into_iter()
            .filter(|s| self.check_config(&s.joints, Some(&exempt)).is_none())
            .filter_map(|s| {
                let penalty_s = match self.penalty {
                    Some(p) => p.penalty_s(&self.model, task, &s.joints)?,
                    None => 0.0,
                };
                Some(Config {
                    branch: s.branch.map_or_else(|| "numeric".to_string(), |b| b.to_string()),
                    q: s.joints,
                    penalty_s,
                })
            })
            .collect()
    }

    /// The departure of each of [`Scene::task_configs`]`(task, theta_rad)`:
    /// the same tool orientation and IK branch with the TCP backed off
    /// `graph.departure_mm` along the spindle axis (IK only, cached; whether
    /// it is free is [`Scene::departure_is_free`]).
    pub fn task_departures(&self, task: usize, theta_rad: f64) -> Departures {
        let key = (task, theta_rad.to_bits());
        if let Some(d) = self.departure_cache.read().ok().and_then(|m| m.get(&key).cloned()) {
            return d;
        }
        let back = nalgebra::Translation3::new(0.0, 0.0, -self.params.graph.departure_mm * 1e-3);
        let pose = tool_pose(&self.part.tasks[task].world_from_tool, theta_rad) * back;
        let sols = ik::solve(&self.model, &pose).unwrap_or_default();
        let departures: Vec<Option<Vec<f64>>> = self
            .task_configs(task, theta_rad)
            .iter()
            .map(|c| {
                sols.iter()
                    .find(|s| s.branch.is_some_and(|b| b.to_string() == c.branch))
                    .map(|s| s.joints.clone())
            })
            .collect();
        let departures = std::sync::Arc::new(departures);
        if let Ok(mut m) = self.departure_cache.write() {
            m.insert(key, departures.clone());
        }
        departures
    }

    /// Whether departure `index` of [`Scene::task_departures`]`(task,
    /// theta_rad)` exists and it and the straight joint move to it from the
    /// task are collision-free (cached: checked only for the departures a
    /// planner gets to).
    pub fn departure_is_free(&self, task: usize, theta_rad: f64, index: usize) -> bool {
        let key = (task, theta_rad.to_bits(), index);
        if let Some((f, t)) = self.departure_free.read().ok().and_then(|m| m.get(&key).cloned()) {
            if self.recording {
                touch::merge_into_open(self.addr(), &t);
            }
            return f;
        }
        let (free, touched) = self.record(|| {
            self.task_departures(task, theta_rad)[index].as_ref().is_some_and(|d| {
                let exempt = self.exemption(task, task);
                let from = &self.task_configs(task, theta_rad)[index].q;
                let traj = crate::law::point_to_point(self.params.law, &self.limits, from, d);
                self.check_config(d, Some(&exempt)).is_none()
                    && self.trajectory_collides(&traj, Some(&exempt)).is_none()
            })
        });
        if let Ok(mut m) = self.departure_free.write() {
            m.insert(key, (free, touched));
        }
        free
    }

    /// All IK solutions of a task at `theta_rad`, ignoring collisions (for reports).
    pub fn task_ik_count(&self, task: usize, theta_rad: f64) -> usize {
        let pose = tool_pose(&self.part.tasks[task].world_from_tool, theta_rad);
        ik::solve(&self.model, &pose).map_or(0, |v| v.len())
    }

    /// World frames turning with each joint (origin on the axis, z = axis):
    /// the frames of the repulsion formulas (eq. 15).
    pub fn joint_frames(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        let fk = fk_unchecked(&self.model, q);
        let bodies = self.model.bodies();
        let mut frames = vec![Isometry3::identity(); self.dof()];
        for (k, b) in bodies.iter().enumerate() {
            if let Some(j) = b.joint() {
                frames[j] = fk.world_from_link[k] * b.post.inverse();
            }
        }
        frames
    }

    /// Wrist centre (world) of configuration `q`.
    pub fn arm_wrist_centre(&self, q: &[f64]) -> Point3<f64> {
        fk_unchecked(&self.model, q).world_from_tool * self.wrist_in_tool
    }

    /// Wrist centre of the tool pose, if the robot has a spherical wrist.
    pub fn wrist_centre(&self, world_from_tool: &Isometry3<f64>) -> Option<Point3<f64>> {
        ik::wrist_centre(&self.model, world_from_tool)
    }
}

/// Half the axis length of a capsule (rigid motions keep it).
fn half_length(c: &Capsule) -> f64 {
    0.5 * (c.b - c.a).norm()
}

/// Capsules along the kinematic skeleton, for models without collision
/// capsules: each moving body gets the segment from its parent's origin to its
/// own, radius `link_radius_mm` (default 4% of the summed link lengths). The
/// first moving body (the shoulder column standing on the base) gets none: it
/// is treated as fixed structure like the base.
fn skeleton_capsules(model: &RobotModel, params: &MotionParams) -> Vec<(usize, Capsule)> {
    let bodies = model.bodies();
    let q = vec![0.0; model.dof()];
    let fk = fk_unchecked(model, &q);
    let total: f64 = (1..bodies.len())
        .filter_map(|k| {
            bodies[k]
                .parent
                .map(|p| (fk.world_from_link[k].translation.vector - fk.world_from_link[p].translation.vector).norm())
        })
        .sum();
    let radius = params.link_radius_mm.map_or(0.04 * total, |r| r * 1e-3);
    let mut out = Vec::new();
    for (k, b) in bodies.iter().enumerate() {
        let Some(p) = b.parent else { continue };
        if bodies[p].parent.is_none() || b.joint().is_none() && k != model.flange().0 {
            continue;
        }
        let parent_origin =
            fk.world_from_link[k].inverse_transform_point(&Point3::from(fk.world_from_link[p].translation.vector));
        out.push((k, Capsule::new(parent_origin, Point3::origin(), radius)));
    }
    out
}
