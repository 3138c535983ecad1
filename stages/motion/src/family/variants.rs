//! Generated families of part variants (pure, seeded): per family a
//! generated part ([`crate::generator`]) with a clamp behind its workpiece,
//! then variants that change one thing each, in turn:
//!
//! | variant | change |
//! | --- | --- |
//! | 0 | the family's base part |
//! | 1, 6, ... | tasks added and removed (1-2 each) |
//! | 2, 7, ... | tasks removed (2) |
//! | 3, 8, ... | the clamp moved along y (a 20 mm step per variant) |
//! | 4, 9, ... | a boss (an 8 x 8 x 6 mm workpiece box) added: on the lower step, behind the upper block, of a stepped part, else on the top face |
//! | 5, 10, ... | a dimension step: the workpiece 2 mm wider per step, side tasks moved with it |
//!
//! Every part names its family (`family = "famNNN"`), and every task the
//! reach check rejects after a change is dropped, so each variant is a
//! valid part. Same seed and parameters, same catalog.

use crate::catalog::{Obstacle, ObstacleRole, Part, PartId, Shape, TaskId};
use crate::generator::{extra_task, generate, task_reachable, GeneratorParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spindle_geometry::model::RobotModel;

/// The six kinds of change, by variant index (0: the base part).
pub const KINDS: [&str; 6] = [
    "base",
    "tasks_added_removed",
    "tasks_removed",
    "clamp_moved",
    "boss_added",
    "dimension_step",
];

/// `families` x `variants` parts (`famNNN_vMMM`), each family from a part of
/// [`generate`]`(families, params, seed)` (so its robot, task count and
/// cell follow `params`).
pub fn generate_families(families: usize, variants: usize, params: &GeneratorParams, seed: u64) -> Vec<Part> {
    let robot = RobotModel::shipped(&params.robot).ok();
    generate(families, params, seed)
        .into_iter()
        .enumerate()
        .flat_map(|(f, base)| {
            let base = with_clamp(base, f);
            let robot = robot.clone();
            (0..variants).map(move |v| {
                let mut rng =
                    ChaCha8Rng::seed_from_u64(seed ^ ((f as u64) << 32 | v as u64).wrapping_mul(0xD1B5_4A32_D192_ED03));
                let mut part = variant(&base, v, params, robot.as_ref(), &mut rng);
                part.id = PartId(format!("fam{f:03}_v{v:03}"));
                part.family = Some(format!("fam{f:03}"));
                part
            })
        })
        .collect()
}

/// The workpiece boxes' extent in x and y (mm), and the top height.
fn extent(part: &Part) -> ([f64; 2], [f64; 2], f64) {
    let (mut x, mut y, mut top) = ([f64::MAX, f64::MIN], [f64::MAX, f64::MIN], f64::MIN);
    for o in part.obstacles.iter().filter(|o| o.role == ObstacleRole::Workpiece) {
        if let Shape::Box {
            center_mm: c,
            half_extents_mm: h,
            ..
        } = &o.shape
        {
            x = [x[0].min(c[0] - h[0]), x[1].max(c[0] + h[0])];
            y = [y[0].min(c[1] - h[1]), y[1].max(c[1] + h[1])];
            top = top.max(c[2] + h[2]);
        }
    }
    (x, y, top)
}

/// The base part with a clamp: a 30 x 40 x 20 mm fixture box on the table, 30 mm behind the workpiece.
fn with_clamp(mut part: Part, family: usize) -> Part {
    let (x, y, _) = extent(&part);
    let table_z = 1.6;
    part.obstacles.push(Obstacle {
        id: "clamp".into(),
        role: ObstacleRole::Fixture,
        shape: Shape::Box {
            center_mm: [
                x[1] + 45.0,
                0.5 * (y[0] + y[1]) + (family % 3) as f64 * 10.0,
                table_z + 10.0,
            ],
            half_extents_mm: [15.0, 20.0, 10.0],
            rpy_deg: None,
        },
        exempt_links: Vec::new(),
    });
    part
}

/// The centre of a 8 x 8 x 6 mm boss on the rim of a stepped part's lower
/// block, behind the upper one: inside the workpiece's extent, so the
/// graph net's safe volume stays (`None` for a single box or a rim too narrow).
fn boss_on_step(part: &Part) -> Option<[f64; 3]> {
    let boxes: Vec<([f64; 3], [f64; 3])> = part
        .obstacles
        .iter()
        .filter(|o| o.role == ObstacleRole::Workpiece)
        .filter_map(|o| match &o.shape {
            Shape::Box {
                center_mm,
                half_extents_mm,
                ..
            } => Some((*center_mm, *half_extents_mm)),
            _ => None,
        })
        .collect();
    let [(c0, h0), (c1, h1)] = boxes.as_slice() else {
        return None;
    };
    let (rim_lo, rim_hi) = (c1[0] + h1[0], c0[0] + h0[0]);
    (rim_hi - rim_lo >= 10.0 && 2.0 * h1[2] > 8.0).then(|| [0.5 * (rim_lo + rim_hi), c0[1], c0[2] + h0[2] + 3.0])
}

fn variant(base: &Part, v: usize, p: &GeneratorParams, robot: Option<&RobotModel>, rng: &mut ChaCha8Rng) -> Part {
    let mut part = base.clone();
    if v == 0 {
        return part;
    }
    let step = v.div_ceil(5) as f64;
    match (v - 1) % 5 {
        0 => {
            for _ in 0..rng.random_range(1..=2) {
                if part.tasks.len() > 3 {
                    part.tasks.remove(rng.random_range(0..part.tasks.len()));
                }
            }
            if let Some(robot) = robot {
                for k in 0..rng.random_range(1..=2) {
                    let id = TaskId(format!("n{v:03}_{k}"));
                    if let Some(t) = extra_task(&part, id, p, robot, rng) {
                        part.tasks.push(t);
                    }
                }
            }
        }
        1 => {
            for _ in 0..2 {
                if part.tasks.len() > 3 {
                    part.tasks.remove(rng.random_range(0..part.tasks.len()));
                }
            }
        }
        2 => {
            if let Some(Shape::Box { center_mm, .. }) = part
                .obstacles
                .iter_mut()
                .find(|o| o.id == "clamp")
                .map(|o| &mut o.shape)
            {
                center_mm[1] += if v % 2 == 0 { 20.0 } else { -20.0 } * step;
            }
        }
        3 => {
            let boss = boss_on_step(&part).unwrap_or_else(|| {
                let (x, y, top) = extent(&part);
                [
                    x[0] + (x[1] - x[0]) * rng.random_range(0.6..0.85),
                    y[0] + (y[1] - y[0]) * rng.random_range(0.2..0.8),
                    top + 3.0,
                ]
            });
            part.obstacles.push(Obstacle {
                id: format!("boss{v}"),
                role: ObstacleRole::Workpiece,
                shape: Shape::Box {
                    center_mm: boss.map(|c| (c * 10.0).round() / 10.0),
                    half_extents_mm: [4.0, 4.0, 3.0],
                    rpy_deg: None,
                },
                exempt_links: Vec::new(),
            });
        }
        _ => {
            let grow = step;
            for o in part.obstacles.iter_mut().filter(|o| o.role == ObstacleRole::Workpiece) {
                if let Shape::Box { half_extents_mm, .. } = &mut o.shape {
                    half_extents_mm[1] += grow;
                }
            }
            for t in &mut part.tasks {
                // Side tasks move with their face; top and front tasks stay.
                // (Left faces have the tool's yaw at -90 deg, right ones at +90 deg.)
                match t.rpy_deg {
                    Some([_, pitch, yaw]) if pitch == 90.0 && yaw == -90.0 => t.position_mm[1] += grow,
                    Some([_, pitch, yaw]) if pitch == 90.0 && yaw == 90.0 => t.position_mm[1] -= grow,
                    _ => {}
                }
            }
        }
    }
    part.connections
        .retain(|c| part.tasks.iter().any(|t| t.id == c.a) && part.tasks.iter().any(|t| t.id == c.b));
    if let Some(robot) = robot {
        let kept: Vec<_> = part
            .tasks
            .iter()
            .filter(|t| task_reachable(&part, t, robot, p.min_feasible_angles))
            .cloned()
            .collect();
        part.tasks = kept;
        part.connections
            .retain(|c| part.tasks.iter().any(|t| t.id == c.a) && part.tasks.iter().any(|t| t.id == c.b));
    }
    part
}
