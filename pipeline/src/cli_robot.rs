//! `spindle robot MODEL fk|ik`: inspect and debug a robot model from the
//! command line (thesis 3.2 kinematics, 3.3.1 redundant tool axis). MODEL
//! is a shipped name, a TOML model file or a URDF file (loaded by
//! `robots.rs`).
//!
//! `ik` prints every solution with its branch label and says which solver
//! the model gets (closed form by kind, the 1-D search, a redundant-joint
//! grid for 7-axis arms, or the numeric last resort) and whether the pose is
//! singular (then each label names the singularity and each solution stands
//! for a family).
//!
//! Exit codes: 0 success, 1 bad input (model file, arguments), 3 the IK
//! pose is unreachable (the message, or `--json`'s `unreachable_by_m`,
//! says by how much).

use crate::robots::load_model;
use clap::{Args, Subcommand};
use nalgebra::Isometry3;
use serde::Serialize;
use spindle_geometry::model::pose_from_mm_rpy_deg;
use spindle_geometry::report::{PoseReport, SolutionsReport};
use spindle_geometry::{fk, ik, redundancy, Singularity, Unreachable, UnreachableCause};
use std::process::ExitCode;

/// Exit code of `spindle robot ... ik` when the pose has no solution.
pub const EXIT_UNREACHABLE: u8 = 3;

/// `spindle robot` arguments.
#[derive(Debug, Args)]
pub struct RobotArgs {
    /// Shipped model name (viper_s650, kuka_kr180_r2500) or a model file (.toml, or .urdf with its meshes).
    pub model: String,
    /// What to compute.
    #[command(subcommand)]
    pub action: RobotAction,
}

/// `spindle robot MODEL <action>`.
#[derive(Debug, Subcommand)]
pub enum RobotAction {
    /// Forward kinematics: the tool pose (4x4 homogeneous transform, metres) of a configuration.
    Fk {
        /// Joint values [deg; mm for prismatic joints], comma separated, one per joint: e.g. 0,-90,180,0,45,0.
        #[arg(long, value_name = "J1,J2,...", allow_hyphen_values = true)]
        joints_deg: String,
        /// Print `{"pose": [[4 rows]]}`.
        #[arg(long)]
        json: bool,
    },
    /// Inverse kinematics: every solution of a tool pose with its branch label (exit 3 if unreachable).
    Ik {
        /// Tool position [mm]: X,Y,Z.
        #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
        pose_mm: String,
        /// Tool orientation, roll,pitch,yaw [deg] (R = Rz(yaw) Ry(pitch) Rx(roll)).
        #[arg(long, value_name = "R,P,Y", allow_hyphen_values = true)]
        rpy_deg: String,
        /// Redundant angle: the pose rotated about its own z axis (the spindle) [deg].
        #[arg(long, value_name = "T", default_value_t = 0.0, allow_hyphen_values = true)]
        theta_deg: f64,
        /// Grid step of the redundant joint of a 7-axis arm [deg] (default 10).
        #[arg(long, value_name = "DEG")]
        redundant_step_deg: Option<f64>,
        /// Print `{"solver": "...", "singular": [...], "solutions": [{"joints_deg": [...], "branch": "..."}]}`.
        #[arg(long)]
        json: bool,
    },
}

/// Runs `spindle robot`, printing results on stdout and problems on stderr.
pub fn main(args: &RobotArgs) -> ExitCode {
    match run(args) {
        Ok(code) => ExitCode::from(code),
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(1)
        }
    }
}

fn run(args: &RobotArgs) -> Result<u8, String> {
    let robot = load_model(&args.model)?.model;
    match &args.action {
        RobotAction::Fk { joints_deg, json } => {
            let q_deg = parse_list("--joints-deg", joints_deg, None)?;
            let prismatic = |i: usize| robot.joints().get(i).is_some_and(|j| j.prismatic);
            let q: Vec<f64> = q_deg
                .iter()
                .enumerate()
                .map(|(i, v)| if prismatic(i) { v * 1e-3 } else { v.to_radians() })
                .collect();
            let pose = fk::fk_tool(&robot, &q).map_err(|e| format!("--joints-deg: {e}"))?;
            for (i, (j, v)) in robot.joints().iter().zip(&q).enumerate() {
                let [lo, hi] = j.limits;
                if *v < lo || *v > hi {
                    let (unit, scale) = if j.prismatic {
                        ("mm", 1e3)
                    } else {
                        ("deg", 1f64.to_degrees())
                    };
                    eprintln!(
                        "warning: joint {} ({}) = {} {unit} is outside its limits [{}, {}] {unit}",
                        i + 1,
                        j.name,
                        v * scale,
                        lo * scale,
                        hi * scale
                    );
                }
            }
            if *json {
                println!("{}", to_json(&PoseReport::new(&pose))?);
            } else {
                print!("{}", pose_text(robot.name(), &pose));
            }
            Ok(0)
        }
        RobotAction::Ik {
            pose_mm,
            rpy_deg,
            theta_deg,
            redundant_step_deg,
            json,
        } => {
            let xyz = parse_list("--pose-mm", pose_mm, Some(3))?;
            let rpy = parse_list("--rpy-deg", rpy_deg, Some(3))?;
            if !theta_deg.is_finite() {
                return Err(format!("--theta-deg: {theta_deg} is not a finite number"));
            }
            let robot = match redundant_step_deg {
                Some(step) if !(step.is_finite() && *step > 0.0) => {
                    return Err(format!("--redundant-step-deg: {step} is not an angle > 0"))
                }
                Some(step) => robot.with_redundant_step(step.to_radians()),
                None => robot,
            };
            let task = pose_from_mm_rpy_deg([xyz[0], xyz[1], xyz[2]], [rpy[0], rpy[1], rpy[2]]);
            let target = redundancy::tool_target(&task, theta_deg.to_radians());
            match ik::solve(&robot, &target) {
                Ok(solutions) => {
                    let report = IkReport::new(&robot, &solutions);
                    if *json {
                        println!("{}", to_json(&report)?);
                    } else {
                        print!("{}", solutions_text(robot.name(), &report));
                    }
                    Ok(0)
                }
                Err(u) => {
                    if *json {
                        println!("{}", to_json(&UnreachableReport::new(&u))?);
                    }
                    eprintln!("error: pose unreachable by {}: {}", robot.name(), unreachable_text(&u));
                    Ok(EXIT_UNREACHABLE)
                }
            }
        }
    }
}

/// Parses `a,b,c` into finite numbers, with `count` of them when given.
fn parse_list(flag: &str, text: &str, count: Option<usize>) -> Result<Vec<f64>, String> {
    let mut out = Vec::new();
    for (i, part) in text.split(',').enumerate() {
        let v: f64 = part
            .trim()
            .parse()
            .map_err(|_| format!("{flag} '{text}': value {} '{}' is not a number", i + 1, part.trim()))?;
        if !v.is_finite() {
            return Err(format!(
                "{flag} '{text}': value {} is {v}, expected a finite number",
                i + 1
            ));
        }
        out.push(v);
    }
    match count {
        Some(n) if out.len() != n => Err(format!(
            "{flag} '{text}': expected {n} comma-separated values, found {}",
            out.len()
        )),
        _ => Ok(out),
    }
}

fn to_json<T: Serialize>(value: &T) -> Result<String, String> {
    serde_json::to_string(value).map_err(|e| format!("internal: {e}"))
}

/// `--json` answer of a solved pose: the solver, the singularities met, the solutions.
#[derive(Serialize)]
struct IkReport {
    solver: String,
    singular: Vec<&'static str>,
    #[serde(flatten)]
    report: SolutionsReport,
}

impl IkReport {
    fn new(robot: &spindle_geometry::RobotModel, solutions: &[spindle_geometry::IkSolution]) -> Self {
        let mut singular: Vec<&'static str> = solutions
            .iter()
            .filter_map(|s| s.branch.and_then(|b| b.singular))
            .map(|s| match s {
                Singularity::Wrist => "wrist",
                Singularity::Shoulder => "shoulder",
            })
            .collect();
        singular.sort_unstable();
        singular.dedup();
        Self {
            solver: ik::solver(robot).to_string(),
            singular,
            report: SolutionsReport::new(solutions),
        }
    }
}

/// `--json` answer of an unreachable pose.
#[derive(Serialize)]
struct UnreachableReport {
    solutions: Vec<()>,
    unreachable_by_m: f64,
    cause: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    joint: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    limit_violation_deg: Option<f64>,
}

impl UnreachableReport {
    fn new(u: &Unreachable) -> Self {
        let (cause, joint, by) = match u.cause {
            UnreachableCause::OutOfReach => ("out_of_reach", None, None),
            UnreachableCause::JointLimits { joint, by_rad } => {
                ("joint_limits", Some(joint + 1), Some(by_rad.to_degrees()))
            }
            UnreachableCause::NoConvergence => ("no_convergence", None, None),
        };
        Self {
            solutions: Vec::new(),
            unreachable_by_m: u.by_m,
            cause,
            joint,
            limit_violation_deg: by,
        }
    }
}

fn unreachable_text(u: &Unreachable) -> String {
    match u.cause {
        UnreachableCause::OutOfReach => format!("out of reach by {:.6} m", u.by_m),
        UnreachableCause::JointLimits { joint, by_rad } => format!(
            "every geometric solution violates a joint limit (the closest misses joint {} by {:.4} deg)",
            joint + 1,
            by_rad.to_degrees()
        ),
        UnreachableCause::NoConvergence => format!(
            "numeric IK did not converge from any restart (best miss {:.6} m)",
            u.by_m
        ),
    }
}

/// Rounding noise (and -0) shown as 0 in text output; `--json` keeps every digit.
fn tidy(v: f64) -> f64 {
    if v.abs() < 1e-12 {
        0.0
    } else {
        v
    }
}

fn pose_text(robot: &str, pose: &Isometry3<f64>) -> String {
    let m = PoseReport::new(pose).pose;
    let mut s = format!("tool pose of {robot} (4x4, metres):\n");
    for row in m {
        let row = row.map(tidy);
        s.push_str(&format!(
            "  {:>13.9} {:>13.9} {:>13.9} {:>13.9}\n",
            row[0], row[1], row[2], row[3]
        ));
    }
    let t = pose.translation.vector * 1e3;
    let (r, p, y) = pose.rotation.euler_angles();
    s.push_str(&format!(
        "position_mm: {:.6}, {:.6}, {:.6}\n",
        tidy(t.x),
        tidy(t.y),
        tidy(t.z)
    ));
    let [r, p, y] = [r, p, y].map(|a| tidy(a.to_degrees()));
    s.push_str(&format!("rpy_deg: {r:.6}, {p:.6}, {y:.6}\n"));
    s
}

fn solutions_text(robot: &str, ik: &IkReport) -> String {
    let report = &ik.report;
    let mut s = format!(
        "{} IK solution(s) for {robot}, solver {} (joints in deg):\n",
        report.solutions.len(),
        ik.solver
    );
    for what in &ik.singular {
        s.push_str(&format!(
            "singular pose ({what}): the solutions form families; one representative of each is listed\n"
        ));
    }
    let width = report.solutions.iter().map(|x| x.branch.len()).max().unwrap_or(0);
    for (i, sol) in report.solutions.iter().enumerate() {
        let joints: Vec<String> = sol.joints_deg.iter().map(|v| format!("{:>10.4}", tidy(*v))).collect();
        s.push_str(&format!(
            "  {:>2}  {:width$}  {}\n",
            i + 1,
            sol.branch,
            joints.join(" "),
            width = width
        ));
    }
    s
}
