//! Thesis 3.4, Test 1 of the graph method (seed-cases.md): the workpiece OBB
//! of Table 3 as six eq. 63 planes, the table half-space (plane 7: c = -1,
//! lambda = 1.6 mm), and the start/end poses P_A, P_B with the Cardan
//! reading R = Rz(z) Ry(y) Rx(x). Both poses are reachable by the Viper s650
//! (with the shipped right-angle tool), and the straight joint move between
//! the user-given orientations (theta = 0 at both, thesis 3.3.2 starts there)
//! collides for the fastest pair of collision-free IK solutions.

use nalgebra::Isometry3;
use spindle_geometry::collision::{self, SegmentParams};
use spindle_geometry::redundancy::{sweep, task_from_mm_cardan_deg, tool_target};
use spindle_geometry::{ik, HalfSpace, Obb, Obstacle, Plane, RobotModel, Scene};

/// Test 1 scene: workpiece x in [368, 532], y in [-67, 167], z in [-1.6, 55.4] mm; table z <= 1.6 mm.
fn thesis_test1() -> Scene {
    let planes = [
        Plane::new(1.0, 0.0, 0.0, -0.368),
        Plane::new(-1.0, 0.0, 0.0, 0.532),
        Plane::new(0.0, 1.0, 0.0, 0.067),
        Plane::new(0.0, -1.0, 0.0, 0.167),
        Plane::new(0.0, 0.0, 1.0, 0.0016),
        Plane::new(0.0, 0.0, -1.0, 0.0554),
    ];
    let mut scene = Scene::new();
    scene.push(Obstacle::Box(Obb::from_planes(&planes).unwrap()));
    scene.push(Obstacle::HalfSpace(
        HalfSpace::new(Plane::new(0.0, 0.0, -1.0, 0.0016)).unwrap(),
    ));
    scene
}

fn task_a() -> Isometry3<f64> {
    task_from_mm_cardan_deg([490.0, 167.5, 18.4], [0.0, 90.0, -90.0])
}
fn task_b() -> Isometry3<f64> {
    task_from_mm_cardan_deg([410.0, -67.5, 48.4], [0.0, 90.0, 90.0])
}

fn free_configs(model: &RobotModel, scene: &Scene, task: &Isometry3<f64>, thetas: &[f64]) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    for &theta in thetas {
        if let Ok(sols) = ik::solve(model, &tool_target(task, theta)) {
            for s in sols {
                if collision::check(model, scene, &s.joints).unwrap().is_free() {
                    out.push(s.joints);
                }
            }
        }
    }
    out
}

#[test]
fn section_3_4_test1_scene_loads() {
    let scene = thesis_test1();
    let Obstacle::Box(b) = &scene.obstacles[0] else {
        panic!()
    };
    assert!((b.centre - nalgebra::Point3::new(0.450, 0.050, 0.0269)).norm() < 1e-12);
    assert!((b.half_extents_m - nalgebra::Vector3::new(0.082, 0.117, 0.0285)).norm() < 1e-12);
    // The tool axis points into the face each point lies 0.5 mm outside of.
    let za = task_a().rotation * nalgebra::Vector3::z();
    let zb = task_b().rotation * nalgebra::Vector3::z();
    assert!((za + nalgebra::Vector3::y()).norm() < 1e-12);
    assert!((zb - nalgebra::Vector3::y()).norm() < 1e-12);
}

#[test]
fn section_3_4_test1_poses_reachable_and_direct_move_collides() {
    let model = RobotModel::shipped("viper_s650").unwrap();
    let scene = thesis_test1();
    let grid = sweep(0.0, 2.0 * std::f64::consts::PI - 1e-9, 5f64.to_radians());
    let a_all = free_configs(&model, &scene, &task_a(), &grid);
    let b_all = free_configs(&model, &scene, &task_b(), &grid);
    println!(
        "collision-free IK solutions over theta (5 deg grid): A {}, B {}",
        a_all.len(),
        b_all.len()
    );
    let a = free_configs(&model, &scene, &task_a(), &[0.0]);
    let b = free_configs(&model, &scene, &task_b(), &[0.0]);
    println!("collision-free IK solutions at theta = 0: A {}, B {}", a.len(), b.len());
    assert!(!a.is_empty() && !b.is_empty());
    // Eq. 10 with c_v = 1: the planner that ignores obstacles takes the fastest pair.
    let time = |qa: &[f64], qb: &[f64]| {
        qa.iter()
            .zip(qb)
            .zip(model.joints())
            .map(|((x, y), j)| (x - y).abs() / j.speed)
            .fold(0.0, f64::max)
    };
    let mut best = (f64::INFINITY, 0, 0);
    for (i, qa) in a.iter().enumerate() {
        for (k, qb) in b.iter().enumerate() {
            let t = time(qa, qb);
            if t < best.0 {
                best = (t, i, k);
            }
        }
    }
    let (t, i, k) = best;
    let check = collision::check_segment(&model, &scene, &a[i], &b[k], &SegmentParams::default()).unwrap();
    println!("fastest direct move {t:.4} s: {check:?}");
    assert!(!check.free && check.contact, "the direct move of Test 1 must collide");
}
