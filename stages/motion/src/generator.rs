//! Parametric generator of part variants (pure, seeded): box or stepped
//! workpieces of varying size on a table in front of the robot, tasks on
//! their top, front and lateral faces (tool z into the face, tip 0.5 mm
//! outside it, as in thesis 3.4), clusters by face and a few forced
//! connections per part. Same seed and parameters, same catalog (ChaCha8).
//!
//! Reachability by rejection: a candidate task is kept only when the
//! planner's own check (closed-form IK over the tool angle, then the
//! capsule check of the scene) finds collision-free configurations for it,
//! so the costs of a generated part are not dominated by tasks no tool
//! angle can reach (with the Viper s650's right-angle head, of 1200 random
//! candidates on 40 workpieces it reached every lateral one, 73% of the
//! front ones and 35% of the top ones: over a top face the wrist lies in
//! the face's plane and must pass outside it).

use crate::catalog::{Connection, ConnectionKind, Obstacle, ObstacleRole, Part, PartId, PartTool, Shape, Task, TaskId};
use crate::costs::theta_grid;
use crate::params::MotionParams;
use crate::scene::Scene;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use spindle_geometry::model::RobotModel;

/// Generator parameters (defaults: a Viper s650-sized cell).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeneratorParams {
    /// Robot name written into every part; when it is a shipped model, every
    /// task is checked against it (see [`generate`]).
    pub robot: String,
    /// Tasks per part.
    pub tasks_per_part: usize,
    /// Range of the workpiece centre x (forward of the base), mm.
    pub center_x_mm: [f64; 2],
    /// Range of the workpiece centre y, mm.
    pub center_y_mm: [f64; 2],
    /// Range of each workpiece box size (full length), mm.
    pub size_mm: [f64; 2],
    /// Height of the table top (a fixture half-space below it), mm.
    pub table_z_mm: f64,
    /// Probability that a part is stepped (two stacked boxes) instead of one box.
    pub stepped_probability: f64,
    /// Forced connections per part (pairs inside one cluster).
    pub forced_per_part: usize,
    /// Tool written into every part; `None` (the default) keeps the robot
    /// model's own tool (the Viper s650's right-angle head and its capsule).
    pub tool: Option<PartTool>,
    /// Candidate poses drawn for one task before the part's workpiece is
    /// redrawn (the reach check rejects the others).
    pub attempts_per_task: usize,
    /// Workpiece redraws before a part keeps unchecked tasks.
    pub max_redraws: usize,
    /// Tool angles (of the 12 multiples of 30 deg) at which a kept task must
    /// be reachable without collision: above 1, a task stays reachable under
    /// stricter planner settings or a compliance limit on the angle.
    pub min_feasible_angles: usize,
}

impl Default for GeneratorParams {
    fn default() -> Self {
        Self {
            robot: "viper_s650".into(),
            tasks_per_part: 20,
            center_x_mm: [400.0, 480.0],
            center_y_mm: [-80.0, 80.0],
            size_mm: [60.0, 160.0],
            table_z_mm: 1.6,
            stepped_probability: 0.5,
            forced_per_part: 2,
            tool: None,
            attempts_per_task: 40,
            max_redraws: 20,
            min_feasible_angles: 2,
        }
    }
}
/// An axis-aligned box, mm.
struct Block {
    lo: [f64; 3],
    hi: [f64; 3],
}

/// Faces tasks may lie on: the top (+z), the side facing the robot (-x) and
/// both lateral sides (+-y). Outward normals.
const FACES: [([f64; 3], &str); 4] = [
    ([0.0, 0.0, 1.0], "top"),
    ([-1.0, 0.0, 0.0], "front"),
    ([0.0, 1.0, 0.0], "left"),
    ([0.0, -1.0, 0.0], "right"),
];

/// Tool orientation (Cardan xyz, deg) whose z axis is `-normal`.
fn rpy_into_face(normal: [f64; 3], spin_deg: f64) -> [f64; 3] {
    match normal {
        [0.0, 0.0, 1.0] => [180.0, 0.0, spin_deg],
        [-1.0, 0.0, 0.0] => [spin_deg, 90.0, 0.0],
        [0.0, 1.0, 0.0] => [0.0, 90.0, -90.0],
        _ => [0.0, 90.0, 90.0],
    }
}

/// Rounds to a 0.1 mm grid, as a drawing would give dimensions.
fn mm(v: f64) -> f64 {
    (v * 10.0).round() / 10.0
}

/// The workpiece: one box, or two stacked ones.
fn draw_blocks(p: &GeneratorParams, rng: &mut ChaCha8Rng) -> Vec<Block> {
    let cx = mm(rng.random_range(p.center_x_mm[0]..=p.center_x_mm[1]));
    let cy = mm(rng.random_range(p.center_y_mm[0]..=p.center_y_mm[1]));
    let mut size = || mm(rng.random_range(p.size_mm[0]..=p.size_mm[1]));
    let (sx, sy, sz) = (size(), size(), mm(size() * 0.5));
    let z0 = p.table_z_mm - 3.2;
    let mut blocks = vec![Block {
        lo: [cx - sx / 2.0, cy - sy / 2.0, z0],
        hi: [cx + sx / 2.0, cy + sy / 2.0, z0 + sz],
    }];
    if rng.random_bool(p.stepped_probability) {
        let f = mm(rng.random_range(0.4..0.8));
        let h = mm(rng.random_range(0.3..0.8) * sz);
        blocks.push(Block {
            lo: [cx - f * sx / 2.0, cy - f * sy / 2.0, z0 + sz],
            hi: [cx + f * sx / 2.0, cy + f * sy / 2.0, z0 + sz + h],
        });
    }
    blocks
}

/// The blocks as workpiece boxes (centres and half extents on a 1 um grid,
/// so the files carry no float noise) and the table below them.
fn obstacles(blocks: &[Block], p: &GeneratorParams) -> Vec<Obstacle> {
    let um = |v: f64| (v * 1000.0).round() / 1000.0;
    let mut obstacles: Vec<Obstacle> = blocks
        .iter()
        .enumerate()
        .map(|(i, b)| Obstacle {
            id: format!("block{i}"),
            role: ObstacleRole::Workpiece,
            shape: Shape::Box {
                center_mm: [0, 1, 2].map(|k| um((b.lo[k] + b.hi[k]) / 2.0)),
                half_extents_mm: [0, 1, 2].map(|k| um((b.hi[k] - b.lo[k]) / 2.0)),
                rpy_deg: None,
            },
            exempt_links: Vec::new(),
        })
        .collect();
    obstacles.push(Obstacle {
        id: "table".into(),
        role: ObstacleRole::Fixture,
        shape: Shape::HalfSpace {
            plane: [0.0, 0.0, -1.0, p.table_z_mm],
        },
        exempt_links: Vec::new(),
    });
    obstacles
}

/// A candidate task on a random face of a random block, 20% in from the
/// face's edges, the tip 0.5 mm outside it; redrawn until the point lies
/// outside every other block (a top face under a stacked block is partly
/// covered).
fn draw_task(id: TaskId, blocks: &[Block], p: &GeneratorParams, rng: &mut ChaCha8Rng) -> Task {
    loop {
        let bi = rng.random_range(0..blocks.len());
        let b = &blocks[bi];
        let (normal, face) = FACES[rng.random_range(0..FACES.len())];
        let mut pos = [0.0; 3];
        for k in 0..3 {
            let (lo, hi) = (b.lo[k], b.hi[k]);
            pos[k] = if normal[k] > 0.0 {
                hi + 0.5
            } else if normal[k] < 0.0 {
                lo - 0.5
            } else {
                // Lateral and front tasks keep the wheel (10 mm) off the table.
                let lo = if k == 2 { lo.max(p.table_z_mm + 15.0) } else { lo };
                lo + (hi - lo) * rng.random_range(0.2..0.8)
            };
        }
        let pos = pos.map(mm);
        let spin = rng.random_range(-3..=3) as f64 * 30.0;
        let clear = blocks
            .iter()
            .all(|o| (0..3).any(|k| pos[k] < o.lo[k] - 0.1 || pos[k] > o.hi[k] + 0.1));
        if clear {
            return Task {
                id,
                position_mm: pos,
                rpy_deg: Some(rpy_into_face(normal, spin)),
                rotation: None,
                cluster: Some(format!("b{bi}-{face}")),
                path: None,
            };
        }
    }
}

/// A new task for `part`, drawn on its axis-aligned workpiece boxes as the
/// generator draws its own and reachable by `robot` (at most
/// `attempts_per_task` draws; `None` when none was).
pub(crate) fn extra_task(
    part: &Part,
    id: TaskId,
    p: &GeneratorParams,
    robot: &RobotModel,
    rng: &mut ChaCha8Rng,
) -> Option<Task> {
    let blocks: Vec<Block> = part
        .obstacles
        .iter()
        .filter(|o| o.role == ObstacleRole::Workpiece)
        .filter_map(|o| match &o.shape {
            Shape::Box {
                center_mm,
                half_extents_mm,
                rpy_deg: None,
            } => Some(Block {
                lo: [0, 1, 2].map(|k| center_mm[k] - half_extents_mm[k]),
                hi: [0, 1, 2].map(|k| center_mm[k] + half_extents_mm[k]),
            }),
            _ => None,
        })
        .collect();
    if blocks.is_empty() {
        return None;
    }
    (0..p.attempts_per_task).find_map(|_| {
        let task = draw_task(id.clone(), &blocks, p, rng);
        task_reachable(part, &task, robot, p.min_feasible_angles).then_some(task)
    })
}

/// Whether the planner reaches `task` of `part` (its obstacles, tool and
/// robot) collision-free at `min_angles` or more of the 12 tool angles that
/// are multiples of 30 deg, with the default planner settings: the same check
/// as the `movement_costs` stage's per-task reachability.
///
/// # Performance
/// 12 closed-form IK calls and one capsule check per solution (well under a
/// millisecond per task).
pub fn task_reachable(part: &Part, task: &Task, robot: &RobotModel, min_angles: usize) -> bool {
    let probe = Part {
        tasks: vec![task.clone()],
        connections: Vec::new(),
        ..part.clone()
    };
    let Ok(resolved) = probe.validate(robot.name(), &|_| None) else {
        return false;
    };
    let params = MotionParams::default();
    let Ok(scene) = Scene::new(robot, &resolved, &params) else {
        return false;
    };
    theta_grid(30.0)
        .into_iter()
        .filter(|&theta| !scene.task_configs(0, theta).is_empty())
        .count()
        >= min_angles.max(1)
}

/// One part: `index` names it, `rng` draws its shape and tasks. With a
/// robot, tasks the robot cannot reach are redrawn, and a workpiece on which
/// some task stays unreachable after `attempts_per_task` draws is redrawn
/// (at most `max_redraws` times; the last draw keeps what it has).
fn part(index: usize, p: &GeneratorParams, robot: Option<&RobotModel>, rng: &mut ChaCha8Rng) -> Part {
    let mut redraws = 0;
    let mut part = loop {
        let blocks = draw_blocks(p, rng);
        let mut part = Part {
            id: PartId(format!("gen{index:05}")),
            robot: p.robot.clone(),
            family: None,
            base: None,
            tool: p.tool.clone(),
            obstacles: obstacles(&blocks, p),
            tasks: Vec::with_capacity(p.tasks_per_part),
            connections: Vec::new(),
            homes: Vec::new(),
        };
        let last = robot.is_none() || redraws >= p.max_redraws;
        let mut complete = true;
        for t in 0..p.tasks_per_part {
            let id = TaskId(format!("t{t:02}"));
            let mut task = draw_task(id.clone(), &blocks, p, rng);
            if let Some(robot) = robot {
                let mut reached = task_reachable(&part, &task, robot, p.min_feasible_angles);
                for _ in 1..p.attempts_per_task {
                    if reached {
                        break;
                    }
                    task = draw_task(id.clone(), &blocks, p, rng);
                    reached = task_reachable(&part, &task, robot, p.min_feasible_angles);
                }
                if !reached {
                    complete = false;
                    if !last {
                        break;
                    }
                }
            }
            part.tasks.push(task);
        }
        if complete || last {
            break part;
        }
        redraws += 1;
    };
    for _ in 0..p.forced_per_part {
        let tasks = &part.tasks;
        let i = rng.random_range(0..tasks.len());
        let partner = (0..tasks.len()).find(|&j| j != i && tasks[j].cluster == tasks[i].cluster);
        if let Some(j) = partner {
            let c = Connection {
                a: tasks[i].id.clone(),
                b: tasks[j].id.clone(),
                kind: ConnectionKind::Forced,
            };
            if !part.connections.contains(&c) {
                part.connections.push(c);
            }
        }
    }
    part
}

/// Generates `n_parts` parts from `seed`; part `i` depends only on (seed, i).
///
/// When `params.robot` is a shipped model, every task is one the robot
/// reaches collision-free at `min_feasible_angles` tool angles or more
/// ([`task_reachable`]), unless a part exhausts its redraws; other robot
/// names give unchecked parts.
pub fn generate(n_parts: usize, params: &GeneratorParams, seed: u64) -> Vec<Part> {
    let robot = RobotModel::shipped(&params.robot).ok();
    (0..n_parts)
        .map(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            part(i, params, robot.as_ref(), &mut rng)
        })
        .collect()
}

/// The part as a TOML document (the per-part catalog file).
pub fn to_toml(part: &Part) -> String {
    toml::to_string(part).expect("catalog types serialise to TOML")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::parse_part;

    #[test]
    fn generated_parts_round_trip_and_validate() {
        let parts = generate(25, &GeneratorParams::default(), 7);
        assert_eq!(parts, generate(25, &GeneratorParams::default(), 7));
        assert_ne!(parts, generate(25, &GeneratorParams::default(), 8));
        for p in &parts {
            let text = to_toml(p);
            let back = parse_part(&text).unwrap();
            assert_eq!(&back, p);
            let r = back.validate("viper_s650", &|_| None).unwrap();
            assert_eq!(r.tasks.len(), 20);
            // Every task sits 0.5 mm outside its block, not inside any obstacle.
            for t in &r.tasks {
                let pt = nalgebra::Point3::from(t.world_from_tool.translation.vector);
                assert!(
                    r.obstacles.iter().all(|o| o.shape.depth_m(&pt) < 0.0),
                    "{} {}",
                    p.id.0,
                    t.id.0
                );
            }
        }
    }

    /// The generator's own check agrees with the stage: every generated task
    /// is reachable in the planner's task report, on the demo's 30 deg grid
    /// and on the default 60 deg one, and nearly every pair has a motion.
    #[test]
    fn generated_tasks_are_reachable_through_the_planner() {
        let robot = RobotModel::shipped("viper_s650").unwrap();
        let gp = GeneratorParams {
            tasks_per_part: 6,
            ..Default::default()
        };
        let mut demo = MotionParams::default();
        demo.redundancy.steps_deg = vec![30.0, 5.0];
        let coarse = MotionParams {
            method: crate::params::Method::Direct,
            ..Default::default()
        };
        let (mut pairs, mut feasible) = (0, 0);
        for part in generate(8, &gp, 2026) {
            let c = crate::costs::movement_costs(&part, &robot, &demo, 1).unwrap();
            let d = crate::costs::movement_costs(&part, &robot, &coarse, 1).unwrap();
            for t in c.tasks.iter().chain(&d.tasks) {
                assert!(t.reachable, "{} {}: {:?}", part.id.0, t.task, t.reason);
            }
            pairs += c.rows.len();
            feasible += c.rows.iter().filter(|r| r.feasible).count();
        }
        assert!(feasible * 10 >= pairs * 9, "{feasible} of {pairs} pairs feasible");
    }

    #[test]
    fn unshipped_robots_get_unchecked_parts() {
        let gp = GeneratorParams {
            robot: "my_arm".into(),
            tasks_per_part: 6,
            ..Default::default()
        };
        let parts = generate(5, &gp, 1);
        assert!(parts.iter().all(|p| p.robot == "my_arm" && p.tasks.len() == 6));
        // The same draws for the Viper s650 unchecked: some of them it cannot reach.
        let robot = RobotModel::shipped("viper_s650").unwrap();
        let unreachable = parts
            .iter()
            .map(|p| Part {
                robot: "viper_s650".into(),
                ..p.clone()
            })
            .flat_map(|p| {
                p.tasks
                    .iter()
                    .map(|t| task_reachable(&p, t, &robot, 1))
                    .collect::<Vec<_>>()
            })
            .filter(|ok| !ok)
            .count();
        assert!(unreachable > 0);
    }
}
