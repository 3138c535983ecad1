//! Building a [`Scene`]: mounting the robot, collecting capsules, obstacle and self-collision targets, the configuration penalty.

use crate::catalog::ResolvedPart;
use crate::law::JointLimits;
use crate::params::MotionParams;
use crate::penalty::ConfigPenalty;
use nalgebra::{Point3, Vector3};
use spindle_geometry::capsule::Capsule;
use spindle_geometry::collision::hull_inside;
use spindle_geometry::exact::ExactConvex;
use spindle_geometry::fk::fk_unchecked;
use spindle_geometry::ik;
use spindle_geometry::model::{LinkCapsule, RobotModel};
use spindle_geometry::self_pairs::pairs_among;
use std::collections::HashMap;
use std::sync::atomic::AtomicU64;
use std::sync::RwLock;

use super::{centre_reach, half_length, mounted, BodyCapsule, Group, Scene};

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
        let flange = model.flange().0;
        // The model's tool geometry: the flange capsules in front of the flange plane.
        let is_tool = |lc: &LinkCapsule| lc.link.0 == flange && lc.capsule.a.z.max(lc.capsule.b.z) > 1e-6;
        // (body, capsule, whether the body's hulls may clear its hits: link capsules only, which contain the hull).
        let local_capsules: Vec<(usize, Capsule, bool)> = if model.link_capsules().is_empty() {
            skeleton_capsules(&model, params)
                .into_iter()
                .map(|(b, c)| (b, c, false))
                .collect()
        } else {
            model
                .link_capsules()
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
                    name: None,
                }
            })
            .collect();
        if model.tool_bodies().is_empty() {
            capsules.extend(parameter_tool(&model, params, part));
        } else {
            // The model's named tool bodies replace the pipeline's tool geometry (a part that mounts
            // its own tool has none left: `mounted` drops them with the model's tool).
            reject_tool_geometry(&model, params)?;
            capsules.extend(model.tool_bodies().iter().map(|tb| BodyCapsule {
                body: flange,
                local: tb.capsule,
                group: if tb.contact { Group::Contact } else { Group::Tool },
                hulls: tb.hull.iter().filter(|_| params.exact_phase).cloned().collect(),
                name: Some(tb.name.clone()),
            }));
        }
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
                let own = centre_reach(&c.local, margin_m);
                part.obstacles
                    .iter()
                    .enumerate()
                    .filter(|(_, o)| !o.exempt_links.contains(&c.body))
                    .map(|(oi, _)| (oi, obstacle_spheres[oi].map_or(f64::INFINITY, |s| s.1 + own)))
                    .collect()
            })
            .collect();
        let (target_clusters, unbounded_targets) = capsules
            .iter()
            .zip(&targets)
            .map(|(c, targets): (_, &Vec<(usize, f64)>)| {
                let own = centre_reach(&c.local, margin_m);
                let bounded = targets.iter().filter_map(|&(oi, _)| obstacle_spheres[oi]);
                let unbounded = targets
                    .iter()
                    .copied()
                    .filter(|&(oi, _)| obstacle_spheres[oi].is_none())
                    .collect();
                (super::shadow::cluster(bounded.map(Some), own), unbounded)
            })
            .unzip();
        let mut self_pairs = Vec::new();
        if params.self_collision {
            // The geometry crate's self-collision rule (one rule for every caller) over the
            // scene's capsules, the tool's included; the later capsule (towards the tool) first,
            // so a hit names the moving end.
            let on_bodies: Vec<LinkCapsule> = capsules
                .iter()
                .map(|c| LinkCapsule {
                    link: spindle_geometry::LinkId(c.body),
                    capsule: c.local,
                })
                .collect();
            for (j, i) in pairs_among(&model, &on_bodies) {
                let (ci, cj) = (&capsules[i], &capsules[j]);
                let reach =
                    half_length(&ci.local) + half_length(&cj.local) + ci.local.radius_m + cj.local.radius_m + margin_m;
                self_pairs.push((i, j, reach));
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
            target_clusters,
            unbounded_targets,
            self_pairs,
            sweep,
            margin_m,
            exact_queries: AtomicU64::new(0),
            exact_cleared: AtomicU64::new(0),
            exact_nanos: AtomicU64::new(0),
            certification: Default::default(),
            penalty: None,
            ik_cache: RwLock::new(HashMap::new()),
            departure_cache: RwLock::new(HashMap::new()),
            departure_free: RwLock::new(HashMap::new()),
            approach_free: RwLock::new(HashMap::new()),
            shadows: Vec::new(),
            shadow_spheres: Vec::new(),
            shadow_targets: Vec::new(),
            shadow_clusters: Vec::new(),
            recording: false,
            ik_memo: None,
        })
    }

    /// Solves task and departure IK through a family's memo, `mount` being
    /// the key of this scene's mounted robot ([`crate::family::Reuse::ik_memo`]).
    pub fn with_ik_memo(mut self, memo: Option<(std::sync::Arc<crate::family::IkMemo>, [u8; 32])>) -> Self {
        self.ik_memo = memo;
        self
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

/// The tool from the pipeline's `tool` parameters (models without tool bodies): the contact zone
/// (the wheel) and, unless the model's own tool geometry is in use, the spindle body.
fn parameter_tool(model: &RobotModel, params: &MotionParams, part: &ResolvedPart) -> Vec<BodyCapsule> {
    let flange = model.flange().0;
    let tcp = Point3::from(model.flange_from_tool().translation.vector);
    let t = &params.tool;
    // The contact zone runs back from the TCP along the spindle (tool z),
    // so a right-angle head keeps its body off the face it grinds.
    let split = tcp - model.flange_from_tool().rotation * Vector3::z() * (t.contact_length_mm * 1e-3);
    // The spindle body, unless the model's own tool geometry (flange capsules in front of the flange plane) is in use.
    let model_tool = part.flange_from_tool.is_none()
        && model
            .link_capsules()
            .iter()
            .any(|lc| lc.link.0 == flange && lc.capsule.a.z.max(lc.capsule.b.z) > 1e-6);
    let mut out = Vec::new();
    if !model_tool {
        out.push(BodyCapsule {
            body: flange,
            local: Capsule::new(Point3::origin(), split, t.body_radius_mm * 1e-3),
            group: Group::Tool,
            hulls: Vec::new(),
            name: None,
        });
    }
    out.push(BodyCapsule {
        body: flange,
        local: Capsule::new(split, tcp, t.contact_radius_mm * 1e-3),
        group: Group::Contact,
        hulls: Vec::new(),
        name: None,
    });
    out
}

/// One place for the tool's geometry: the pipeline's tool dimensions are an error beside a model
/// that declares its tool bodies (`approach_mm`, the exemption zone, stays a pipeline parameter).
fn reject_tool_geometry(model: &RobotModel, params: &MotionParams) -> Result<(), String> {
    let (t, d) = (&params.tool, crate::params::ToolParams::default());
    for (key, v, default) in [
        ("body_radius_mm", t.body_radius_mm, d.body_radius_mm),
        ("contact_length_mm", t.contact_length_mm, d.contact_length_mm),
        ("contact_radius_mm", t.contact_radius_mm, d.contact_radius_mm),
    ] {
        if v != default {
            return Err(format!(
                "parameter tool.{key} = {v}: robot model `{}` declares its tool bodies ([[tool.bodies]] in the model \
                 file), which set the tool's geometry; remove the parameter",
                model.name()
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::parse_part;

    const PART: &str = r#"
id = "one"
robot = "viper_s650"
[[obstacles]]
id = "table"
role = "fixture"
shape = { kind = "half_space", plane = [0, 0, -1, 0.0] }
[[tasks]]
id = "top"
position_mm = [430, 0, 60.5]
rpy_deg = [180, 0, 0]
"#;

    /// The scene's self-collision pairs are the geometry crate's rule: over the model's own
    /// capsules (links and the tool's head) the same pairs as the model's, and the model's
    /// wheel (the contact body) checked against every body the rule admits.
    #[test]
    fn scene_self_pairs_follow_the_geometry_rule() {
        let part = parse_part(PART).unwrap().validate("viper_s650", &|_| None).unwrap();
        let robot = RobotModel::shipped("viper_s650").unwrap();
        let params = MotionParams::default();
        let scene = Scene::new(&robot, &part, &params).unwrap();
        let n = scene.model.capsules().len();
        let mut own: Vec<(usize, usize)> = scene
            .self_pairs
            .iter()
            .filter(|(i, j, _)| *i < n && *j < n)
            .map(|&(i, j, _)| (j, i))
            .collect();
        own.sort();
        assert_eq!(own, scene.model.self_collision_pairs());
        let wheel = scene
            .capsules
            .iter()
            .position(|c| c.name.as_deref() == Some("wheel"))
            .unwrap();
        let with_wheel: Vec<usize> = scene
            .self_pairs
            .iter()
            .filter(|(i, _, _)| *i == wheel)
            .map(|&(_, j, _)| scene.capsules[j].body)
            .collect();
        assert!(
            !with_wheel.is_empty() && with_wheel.iter().all(|b| *b < 5),
            "{with_wheel:?}"
        );
        assert!(scene.self_pairs.iter().all(|(i, j, _)| i > j));
    }

    /// Beside a model with tool bodies the pipeline's tool dimensions are an error naming the new place.
    #[test]
    fn tool_dimensions_beside_model_tool_bodies_are_rejected() {
        let part = parse_part(PART).unwrap().validate("viper_s650", &|_| None).unwrap();
        let robot = RobotModel::shipped("viper_s650").unwrap();
        let mut params = MotionParams::default();
        params.tool.contact_radius_mm = 12.0;
        let e = Scene::new(&robot, &part, &params).err().unwrap();
        assert!(
            e.contains("tool.contact_radius_mm") && e.contains("[[tool.bodies]]"),
            "{e}"
        );
        params.tool = crate::params::ToolParams {
            approach_mm: 30.0,
            ..Default::default()
        };
        let scene = Scene::new(&robot, &part, &params).unwrap();
        let names: Vec<Option<&str>> = scene
            .capsules
            .iter()
            .map(|c| c.name.as_deref())
            .filter(|n| n.is_some())
            .collect();
        assert_eq!(names, [Some("head"), Some("wheel")]);
        assert_eq!(scene.capsules.iter().filter(|c| c.group == Group::Contact).count(), 1);
    }
}
