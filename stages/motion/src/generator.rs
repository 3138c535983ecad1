//! Parametric generator of part variants (pure, seeded): box or stepped
//! workpieces of varying size on a table in front of the robot, tasks on
//! their reachable faces (tool z into the face, tip 0.5 mm outside it, as in
//! thesis 3.4), clusters by face and a few forced connections per part.
//! Same seed and parameters, same catalog (ChaCha8).

use crate::catalog::{Connection, ConnectionKind, Obstacle, ObstacleRole, Part, PartId, PartTool, Shape, Task, TaskId};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

/// Generator parameters (defaults: a Viper s650-sized cell).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeneratorParams {
    /// Robot name written into every part.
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
    /// Tool written into every part (default: a head at 45 deg to the flange
    /// axis, TCP 100 mm along the flange z, which reaches side and top faces).
    pub tool: Option<PartTool>,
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
            tool: Some(PartTool {
                xyz_mm: [0.0, 0.0, 100.0],
                rpy_deg: [0.0, 45.0, 0.0],
            }),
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

/// One part: `index` names it, `rng` draws its shape and tasks.
fn part(index: usize, p: &GeneratorParams, rng: &mut ChaCha8Rng) -> Part {
    // Dimensions on a 0.1 mm grid, as a drawing would give them.
    let mm = |v: f64| (v * 10.0).round() / 10.0;
    let cx = mm(rng.random_range(p.center_x_mm[0]..=p.center_x_mm[1]));
    let cy = mm(rng.random_range(p.center_y_mm[0]..=p.center_y_mm[1]));
    let mut size = || mm(rng.random_range(p.size_mm[0]..=p.size_mm[1]));
    let (sx, sy, sz) = (size(), size(), size() * 0.5);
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
    let mut obstacles: Vec<Obstacle> = blocks
        .iter()
        .enumerate()
        .map(|(i, b)| Obstacle {
            id: format!("block{i}"),
            role: ObstacleRole::Workpiece,
            shape: Shape::Box {
                center_mm: [0, 1, 2].map(|k| (b.lo[k] + b.hi[k]) / 2.0),
                half_extents_mm: [0, 1, 2].map(|k| (b.hi[k] - b.lo[k]) / 2.0),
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
    let mut tasks = Vec::with_capacity(p.tasks_per_part);
    for t in 0..p.tasks_per_part {
        // Redraw until the point lies outside every other block (a top face
        // under a stacked block is partly covered).
        let (pos, normal, face, block_index) = loop {
            let bi = rng.random_range(0..blocks.len());
            let b = &blocks[bi];
            let (normal, face) = FACES[rng.random_range(0..FACES.len())];
            let mut pos = [0.0; 3];
            for k in 0..3 {
                // 20% margins from the edges; on the normal's axis 0.5 mm out.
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
            let pos = pos.map(|v| (v * 10.0).round() / 10.0);
            let clear = blocks
                .iter()
                .all(|o| (0..3).any(|k| pos[k] < o.lo[k] - 0.1 || pos[k] > o.hi[k] + 0.1));
            if clear {
                break (pos, normal, face, bi);
            }
        };
        tasks.push(Task {
            id: TaskId(format!("t{t:02}")),
            position_mm: pos,
            rpy_deg: Some(rpy_into_face(normal, rng.random_range(-3..=3) as f64 * 30.0)),
            rotation: None,
            cluster: Some(format!("b{block_index}-{face}")),
            path: None,
        });
    }
    let mut connections = Vec::new();
    for _ in 0..p.forced_per_part {
        let i = rng.random_range(0..tasks.len());
        let partner = (0..tasks.len()).find(|&j| j != i && tasks[j].cluster == tasks[i].cluster);
        if let Some(j) = partner {
            let c = Connection {
                a: tasks[i].id.clone(),
                b: tasks[j].id.clone(),
                kind: ConnectionKind::Forced,
            };
            if !connections.contains(&c) {
                connections.push(c);
            }
        }
    }
    Part {
        id: PartId(format!("gen{index:05}")),
        robot: p.robot.clone(),
        base: None,
        tool: p.tool.clone(),
        obstacles,
        tasks,
        connections,
        homes: Vec::new(),
    }
}

/// Generates `n_parts` parts from `seed`; part `i` depends only on (seed, i).
pub fn generate(n_parts: usize, params: &GeneratorParams, seed: u64) -> Vec<Part> {
    (0..n_parts)
        .map(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            part(i, params, &mut rng)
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
                assert!(r.obstacles.iter().all(|o| o.depth(&pt) < 0.0), "{} {}", p.id.0, t.id.0);
            }
        }
    }
}
