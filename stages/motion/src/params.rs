//! Parameters of the `movement_costs` stage (serde, `deny_unknown_fields`,
//! JSON Schema with field docs and defaults via schemars,
//! thesis defaults). Human units at this edge (mm, deg), as the keys say.

use crate::law::MotionLaw;
use crate::redundancy::RedundancyParams;
use crate::repulsion::RepulsionParams;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Which planner computes each pair's motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, JsonSchema, Default)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Best joint-interpolated move, obstacles ignored; reports whether it collides.
    Direct,
    /// Wrist-centre via-point net and Dijkstra (3.3).
    #[default]
    Graph,
    /// Repulsion via points, splines and Nelder-Mead (3.5-3.6).
    Adaptive,
    /// Probabilistic roadmap baseline (3.4.1).
    Prm,
}

impl Method {
    /// The name written into the costs table.
    pub fn name(self) -> &'static str {
        match self {
            Method::Direct => "direct",
            Method::Graph => "graph",
            Method::Adaptive => "adaptive",
            Method::Prm => "prm",
        }
    }
}

/// The tool's collision envelope and contact zone (the tool pose itself comes
/// from the robot model's flange -> TCP transform).
///
/// A robot model that declares its tool bodies (`[[tool.bodies]]` in the model
/// file: spindle, head, wheel, ... with one `contact = true` body, the wheel)
/// sets the tool's geometry itself: the three dimensions below are then unused,
/// and a non-default value is rejected with a message naming the model file's
/// `[[tool.bodies]]`; `approach_mm` applies to the model's contact body alike.
/// Without tool bodies (or when a part mounts its own tool) the parameters
/// build the tool, as follows.
///
/// The tool adds to the robot's capsules the contact zone (the wheel): a
/// capsule from the TCP back along the spindle axis (tool -z) by
/// `contact_length_mm`, radius `contact_radius_mm`. Unless the robot model's
/// own tool is in use and the model carries its geometry (flange capsules in
/// front of the flange plane), the spindle body is added too: from the flange
/// to the far end of the contact zone, radius `body_radius_mm` (keep
/// `contact_length_mm` above it, so the body clears the face at a task). Exempt from collision
/// checks: only the contact-zone capsule, only against obstacles whose role is
/// `workpiece`, and only while the TCP is within `approach_mm` of the start
/// or end task's contact point (the endpoints and the approach/departure).
/// Everything else — links, flange, spindle body, the wheel against fixtures
/// and the wheel anywhere else on the path — is always checked. The planner
/// ends its own exemption at 80% of `approach_mm`, so that its sampled check
/// cannot step over the exit from the zone.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ToolParams {
    /// Spindle body radius, mm.
    pub body_radius_mm: f64,
    /// Length of the contact zone along the tool axis, ending at the TCP, mm.
    pub contact_length_mm: f64,
    /// Contact-zone (wheel) radius, mm.
    pub contact_radius_mm: f64,
    /// TCP distance from a task's contact point within which the contact zone is exempt, mm.
    pub approach_mm: f64,
}

impl Default for ToolParams {
    fn default() -> Self {
        Self {
            body_radius_mm: 25.0,
            contact_length_mm: 40.0,
            contact_radius_mm: 10.0,
            approach_mm: 25.0,
        }
    }
}

/// Graph-method parameters (3.3.1, Test 1: m1 = 11, m2 = 25).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct GraphParams {
    /// Points per section of the safe surface (poles included).
    pub m1: usize,
    /// Sections around the SSV axis.
    pub m2: usize,
    /// Path re-computations per candidate after a failed full-path check.
    pub max_recompute: usize,
    /// Failed full-path checks per task pair before the net gives up on it
    /// (the RRT-Connect fallback then searches between its end configurations).
    pub max_failed_checks: usize,
    /// How far a motion may first back the tool off a task along the spindle
    /// axis (tool orientation kept) before entering the net, and end with the
    /// same approach, mm (0: motions leave and reach the tasks through the
    /// net's entry and exit branches only, which at a face looking at the
    /// robot drag the tool into it).
    pub departure_mm: f64,
}

impl Default for GraphParams {
    fn default() -> Self {
        Self {
            m1: 11,
            m2: 25,
            max_recompute: 12,
            max_failed_checks: 400,
            departure_mm: 40.0,
        }
    }
}

/// Adaptive-method parameters (3.6).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct AdaptiveParams {
    /// Remove unnecessary via points (3.6.5).
    pub remove_via_points: bool,
    /// Pass through the via points on one C2 cubic spline, uniformly
    /// time-scaled to the speed limits, instead of stopping at each under
    /// the motion law. Smoother, and its lower peak-to-mean speed ratio can
    /// make it faster than the direct move (3.6.4 then no longer holds).
    pub spline: bool,
    /// Maximum number of via points before a pair is declared infeasible.
    pub max_via_points: usize,
    /// Repulsion steps applied to one colliding configuration before giving up.
    pub max_repulsions: usize,
    /// Nelder-Mead budget over (d, theta_A, theta_B).
    pub nm_max_evals: usize,
    /// Lower bound on d, mm (eq. 22 can give 0.5 mm at a face).
    pub d_min_mm: f64,
    /// Repulsion parameters; default Table 6 (joints 1-5, 4 deg caps).
    pub repulsion: Option<RepulsionParams>,
}

impl Default for AdaptiveParams {
    fn default() -> Self {
        Self {
            remove_via_points: false,
            spline: false,
            max_via_points: 10,
            max_repulsions: 60,
            nm_max_evals: 40,
            d_min_mm: 5.0,
            repulsion: None,
        }
    }
}

/// PRM parameters (3.4.1: 227 samples, 8 neighbours, joints 1-3 range limited).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct PrmParams {
    /// Random configurations drawn.
    pub samples: usize,
    /// Nearest neighbours (in C-space) each sample is connected to.
    pub neighbours: usize,
    /// Margin around the tasks' joint 1-3 range that samples are drawn in, deg.
    pub j123_margin_deg: f64,
    /// Path re-computations per candidate after a failed check.
    pub max_recompute: usize,
    /// Failed checks per task pair before it is declared infeasible.
    pub max_failed_checks: usize,
}

impl Default for PrmParams {
    fn default() -> Self {
        Self {
            samples: 227,
            neighbours: 8,
            j123_margin_deg: 30.0,
            max_recompute: 12,
            max_failed_checks: 400,
        }
    }
}

/// All parameters of the `movement_costs` stage.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct MotionParams {
    /// Planner.
    pub method: Method,
    /// Motion law timing each joint move.
    pub law: MotionLaw,
    /// Acceleration used by the trapezoidal law when the robot gives none, as
    /// a multiple of the joint's speed per second.
    pub default_accel_per_s: f64,
    /// Redundancy search over theta_A, theta_B.
    pub redundancy: RedundancyParams,
    /// Tool envelope and contact zone.
    pub tool: ToolParams,
    /// Largest joint step between collision checks along a motion, deg.
    pub check_step_deg: f64,
    /// Clearance added to every capsule, mm (covers what the sampled check
    /// can miss between samples: about (step x lever)^2 / (8 radius)).
    pub safety_margin_mm: f64,
    /// Check the wrist and tool against the base and upper arm.
    pub self_collision: bool,
    /// Two-phase collision check: a link capsule's hit on an obstacle is
    /// confirmed or cleared by the exact test of the link's convex hulls
    /// (the model's `[[hulls]]` or its URDF meshes), the safety margin
    /// applied to the exact distance. False: capsules decide alone (the
    /// thesis' model). Tool capsules and links without hulls always decide alone.
    pub exact_phase: bool,
    /// Radius of the skeleton capsules used when the robot model has no
    /// collision capsules, mm (default: 4% of the summed link lengths).
    pub link_radius_mm: Option<f64>,
    /// Graph method.
    pub graph: GraphParams,
    /// Adaptive method.
    pub adaptive: AdaptiveParams,
    /// PRM baseline.
    pub prm: PrmParams,
    /// RRT-Connect fallback of the graph and PRM methods.
    pub rrt: crate::rrt::RrtParams,
    /// Sampling period of the output trajectories, s.
    pub trajectory_period_s: f64,
}

impl Default for MotionParams {
    fn default() -> Self {
        Self {
            method: Method::Graph,
            law: MotionLaw::Cubic,
            default_accel_per_s: 5.0,
            redundancy: RedundancyParams::default(),
            tool: ToolParams::default(),
            check_step_deg: 0.5,
            safety_margin_mm: 0.5,
            self_collision: true,
            exact_phase: true,
            link_radius_mm: None,
            graph: GraphParams::default(),
            adaptive: AdaptiveParams::default(),
            prm: PrmParams::default(),
            rrt: crate::rrt::RrtParams::default(),
            trajectory_period_s: 0.01,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    /// The object schema of `v`, following a `$ref` into `$defs`.
    fn resolve<'v>(root: &'v Value, v: &'v Value) -> &'v Value {
        match v.get("$ref").and_then(Value::as_str) {
            Some(r) => &root["$defs"][r.trim_start_matches("#/$defs/")],
            None => v,
        }
    }

    /// Every key of `value` is a described property of `schema` with `value` as its default.
    fn assert_documents(root: &Value, schema: &Value, value: &Value, path: &str) {
        let schema = resolve(root, schema);
        assert_eq!(schema["additionalProperties"], Value::Bool(false), "{path}");
        let props = schema["properties"].as_object().unwrap();
        let obj = value.as_object().unwrap();
        assert_eq!(
            props.keys().collect::<Vec<_>>(),
            obj.keys().collect::<Vec<_>>(),
            "{path}"
        );
        for (k, v) in obj {
            let p = &props[k];
            let desc = p["description"].as_str().unwrap_or_default();
            assert!(!desc.is_empty(), "{path}.{k} has no description");
            assert_eq!(&p["default"], v, "{path}.{k}");
            if v.is_object() {
                assert_documents(root, p, v, &format!("{path}.{k}"));
            }
        }
    }

    #[test]
    fn params_schema_documents_every_key_with_its_default() {
        let root = serde_json::to_value(schemars::schema_for!(MotionParams)).unwrap();
        let defaults = serde_json::to_value(MotionParams::default()).unwrap();
        assert_documents(&root, &root, &defaults, "params");
        let methods: Vec<&str> = root["$defs"]["Method"]["oneOf"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v["const"].as_str().unwrap())
            .collect();
        assert_eq!(methods, ["direct", "graph", "adaptive", "prm"]);
        let laws = &root["$defs"]["MotionLaw"]["oneOf"];
        assert_eq!(laws[1]["const"], "trapezoidal");
        // The serialized defaults are what the parser reads back.
        let back: MotionParams = serde_json::from_value(defaults).unwrap();
        assert_eq!(back, MotionParams::default());
    }
}
