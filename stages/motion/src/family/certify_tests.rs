//! The certification's shadow marks are sound: a motion check that marks
//! no shadow gives, bit for bit, the verdict, refusal time, configuration
//! and named contact of the same check in a part that holds the shadow,
//! wherever it sits in that part's obstacle list; and an own obstacle
//! that no check marked can be dropped likewise. Shadows cover the two
//! inherited cases: a box whose bounding sphere is farther than 0.15 m from
//! a body but inside that body's certification bound, and mesh shadows.

use super::*;
use crate::catalog::{Obstacle, ObstacleRole, Shape};
use crate::generator::{generate, GeneratorParams};
use crate::scene::Scene;
use rand::{Rng, SeedableRng};
use spindle_geometry::model::RobotModel;
use spindle_geometry::stl::TriangleMesh;

/// A closed, outward-wound cube of half side `h` (m) about `c`, `n` x `n` quads a face.
fn cube_mesh(c: [f64; 3], h: f64, n: usize) -> TriangleMesh {
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for k in 0..3 {
        let (u, v) = ((k + 1) % 3, (k + 2) % 3);
        for s in [1.0, -1.0] {
            let base = vertices.len() as u32;
            for i in 0..=n {
                for j in 0..=n {
                    let mut p = c;
                    p[k] += s * h;
                    p[u] += h * (2.0 * i as f64 / n as f64 - 1.0);
                    p[v] += h * (2.0 * j as f64 / n as f64 - 1.0);
                    vertices.push(nalgebra::Point3::from(p));
                }
            }
            let at = |i: usize, j: usize| base + (i * (n + 1) + j) as u32;
            for i in 0..n {
                for j in 0..n {
                    let (a, b, cc, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                    // u x v is +e_k: this winding faces out on the + side, the reverse on the - side.
                    if s > 0.0 {
                        triangles.extend([[a, b, cc], [a, cc, d]]);
                    } else {
                        triangles.extend([[a, cc, b], [a, d, cc]]);
                    }
                }
            }
        }
    }
    TriangleMesh { vertices, triangles }
}

fn block(id: &str, c: [f64; 3], h: f64) -> Obstacle {
    Obstacle {
        id: id.into(),
        role: ObstacleRole::Fixture,
        shape: Shape::Box {
            center_mm: c,
            half_extents_mm: [h; 3],
            rpy_deg: None,
        },
        exempt_links: Vec::new(),
    }
}

fn mesh(id: &str) -> Obstacle {
    Obstacle {
        id: id.into(),
        role: ObstacleRole::Fixture,
        shape: Shape::Mesh {
            path: format!("{id}.stl"),
            scale_to_m: None,
        },
        exempt_links: Vec::new(),
    }
}

/// What a motion check gives, bit for bit, with the contact named by obstacle id,
/// and the certification's own answer (its evaluation count or refusal time:
/// the same step sequence).
type Outcome = (Option<(u64, Vec<u64>, String, String)>, Result<usize, u64>);

fn outcome(scene: &Scene, traj: &crate::law::Trajectory, ex: Option<&crate::scene::Exemption>) -> Outcome {
    let check = scene.check_motion(traj, ex).map(|(t, q, hit)| {
        let d = scene.hit_detail(&q, &hit);
        (t.to_bits(), q.iter().map(|v| v.to_bits()).collect(), d.body, d.obstacle)
    });
    (check, scene.certify_trajectory(traj, ex).map_err(f64::to_bits))
}

#[test]
fn an_unmarked_shadow_leaves_every_motion_check_of_a_part_holding_it_unchanged() {
    let robot = RobotModel::shipped("viper_s650").expect("model");
    let p = GeneratorParams {
        tasks_per_part: 6,
        ..Default::default()
    };
    let base = generate(1, &p, 5).remove(0);
    let t = base.tasks[0].position_mm;
    let at = |d: [f64; 3]| [t[0] + d[0], t[1] + d[1], t[2] + d[2]];
    // Far boxes (above and beside the arm's sweep), a near box, a near and a far mesh.
    let shadows = vec![
        block("far_up", at([0.0, 0.0, 480.0]), 40.0),
        block("far_left", at([0.0, 380.0, 220.0]), 40.0),
        block("far_right", at([0.0, -380.0, 220.0]), 40.0),
        block("far_back", at([-260.0, 0.0, 420.0]), 40.0),
        block("near", at([0.0, 0.0, 140.0]), 30.0),
        mesh("mesh_near"),
        mesh("mesh_far"),
    ];
    let meshes: HashMap<String, TriangleMesh> = [
        (
            "mesh_near.stl",
            cube_mesh(at([0.0, 90.0, 110.0]).map(|v| v * 1e-3), 0.03, 6),
        ),
        (
            "mesh_far.stl",
            cube_mesh(at([0.0, 0.0, 420.0]).map(|v| v * 1e-3), 0.04, 6),
        ),
    ]
    .into_iter()
    .map(|(k, m)| (k.to_string(), m))
    .collect();
    let lookup = |path: &str| meshes.get(path).cloned();
    let params = super::tests::params();
    let r_base = base.validate(robot.name(), &lookup).expect("valid");
    let resolved_shadows: Vec<_> = shadows
        .iter()
        .map(|o| {
            let mut one = base.clone();
            one.obstacles.push(o.clone());
            one.validate(robot.name(), &lookup)
                .expect("valid")
                .obstacles
                .pop()
                .expect("it")
        })
        .collect();
    let recording = Scene::new(&robot, &r_base, &params)
        .expect("scene")
        .with_shadows(resolved_shadows);
    // Each shadow held first and last in the part's list (the order decides the contact named, and the mesh queries' caps).
    let held: Vec<[ResolvedPart; 2]> = shadows
        .iter()
        .map(|o| {
            let (mut first, mut last) = (base.clone(), base.clone());
            first.obstacles.insert(0, o.clone());
            last.obstacles.push(o.clone());
            [first, last].map(|part| part.validate(robot.name(), &lookup).expect("valid"))
        })
        .collect();
    let holding: Vec<Vec<Scene>> = held
        .iter()
        .map(|pair| {
            pair.iter()
                .map(|r| Scene::new(&robot, r, &params).expect("scene").with_shadows(Vec::new()))
                .collect()
        })
        .collect();
    let mut starts: Vec<(usize, Vec<f64>)> = Vec::new();
    for k in 0..base.tasks.len() {
        for th in [0.0, 1.0, 2.0, 3.0, 4.0, 5.0] {
            starts.extend(recording.task_ik_checked(k, th).into_iter().map(|(q, _)| (k, q)));
        }
    }
    assert!(starts.len() > 10, "the tasks have IK solutions");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let (mut unmarked, mut changed) = (vec![0usize; shadows.len()], vec![0usize; shadows.len()]);
    for _ in 0..500 {
        let (ka, qa) = &starts[rng.random_range(0..starts.len())];
        let (kb, qb) = &starts[rng.random_range(0..starts.len())];
        let noise = rng.random_range(0.0..0.3);
        let qb: Vec<f64> = qb.iter().map(|v| v + rng.random_range(-noise..=noise)).collect();
        let traj = crate::law::point_to_point(params.law, &recording.limits, qa, &qb);
        let ex = (ka != kb).then(|| recording.exemption(*ka, *kb));
        let (own, touched) = recording.record(|| outcome(&recording, &traj, ex.as_ref()));
        for (si, scenes) in holding.iter().enumerate() {
            let marked = touched.shadows.get(si).copied().unwrap_or(false);
            for (scene, at) in scenes.iter().zip([0, base.obstacles.len()]) {
                let (there, held_marks) = scene.record(|| outcome(scene, &traj, ex.as_ref()));
                if there != own {
                    changed[si] += 1;
                    assert!(
                        marked,
                        "holding {} changes the check {qa:?} -> {qb:?}: {own:?} against {there:?}, unmarked",
                        shadows[si].id
                    );
                    // The other way round: the part holding it, without it.
                    assert!(
                        held_marks.own.get(at).copied().unwrap_or(false),
                        "dropping {} changes the check {qa:?} -> {qb:?}, unmarked as an own obstacle",
                        shadows[si].id
                    );
                }
            }
            unmarked[si] += usize::from(!marked);
        }
    }
    assert!(
        changed.iter().sum::<usize>() > 0,
        "some motions meet a shadow: {changed:?}"
    );
    assert!(
        unmarked.iter().all(|&n| n > 0),
        "every shadow leaves some motion unmarked: {unmarked:?}"
    );
}
