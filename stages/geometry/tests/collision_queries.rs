//! Collision queries on the shipped Viper: signed distances and closest
//! points (the repulsion method of thesis 3.5 needs them), self-collision,
//! mesh obstacles (STL with automatic OBB), and the guarantee of the
//! certified joint-space segment check.

mod common;

use common::{cube_corners, CUBE_TRIANGLES};
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spindle_geometry::collision::{self, CollisionParams, Other, SegmentParams};
use spindle_geometry::exact::ExactMesh;
use spindle_geometry::stl::parse_stl;
use spindle_geometry::{fk, HalfSpace, MeshObstacle, Obb, Obstacle, Plane, RobotModel, Scene};

fn random_q(model: &RobotModel, rng: &mut ChaCha8Rng) -> Vec<f64> {
    model
        .joints()
        .iter()
        .map(|j| rng.random_range(j.limits[0]..=j.limits[1]))
        .collect()
}

fn box_scene() -> Scene {
    let mut s = Scene::new();
    s.push(Obstacle::Box(
        Obb::from_aabb(Point3::new(0.30, -0.15, 0.0), Point3::new(0.50, 0.15, 0.25)).unwrap(),
    ));
    s.push(Obstacle::HalfSpace(
        HalfSpace::new(Plane::new(0.0, 0.0, -1.0, -0.05)).unwrap(),
    ));
    s
}

#[test]
fn signed_distances_are_consistent_with_check() {
    let model = RobotModel::shipped("viper_s650").unwrap();
    let scene = box_scene();
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    // Capsules only: `distances` are capsule distances (the hulls' exact phase is tested in exact_phase.rs).
    let params = CollisionParams {
        self_collision: false,
        refine_meshes: false,
        ..CollisionParams::default()
    };
    let (mut hits, mut free) = (0, 0);
    for _ in 0..400 {
        let q = random_q(&model, &mut rng);
        let report = collision::check_with(&model, &scene, &q, &params).unwrap();
        let d = collision::distances(&model, &scene, &q).unwrap();
        let min = d.iter().map(|p| p.distance_m).fold(f64::INFINITY, f64::min);
        assert_eq!(report.is_free(), min > 0.0, "check and distances disagree: min {min}");
        if report.is_free() {
            free += 1;
        } else {
            hits += 1;
        }
        for p in &d {
            // Closest points: the gap between them equals the distance when separated.
            if p.distance_m > 1e-9 {
                let gap = (p.point_on_other - p.point_on_link).norm();
                assert!((gap - p.distance_m).abs() < 1e-6, "gap {gap} vs {}", p.distance_m);
            }
        }
    }
    assert!(hits > 20 && free > 20, "hits {hits} free {free}");
}

#[test]
fn section_3_5_point_distances_give_capsule_surface_points() {
    let model = RobotModel::shipped("viper_s650").unwrap();
    let q = [0.2, -1.0, 1.8, 0.0, 0.7, 0.0];
    let point = Point3::new(0.3, 0.4, 0.5);
    let f = fk::fk(&model, &q).unwrap();
    for ((link, d, surface), c) in collision::point_distances(&model, &q, &point)
        .unwrap()
        .iter()
        .zip(model.capsules())
    {
        assert_eq!(*link, c.link);
        let world = c.capsule.transformed(&f.world_from_link[c.link.0]);
        assert!(
            (world.point_distance(surface).0).abs() < 1e-12,
            "surface point lies on the capsule"
        );
        assert!(((point - surface).norm() - d.abs()).abs() < 1e-9);
    }
}

#[test]
fn self_collision_excludes_adjacent_and_finds_folded_arm() {
    let model = RobotModel::shipped("viper_s650").unwrap();
    for &(i, j) in model.self_collision_pairs() {
        let (a, b) = (model.capsules()[i].link.0, model.capsules()[j].link.0);
        assert!(
            a != b
                && !model
                    .adjacent_pairs()
                    .iter()
                    .any(|&(p, c)| (p, c) == (a, b) || (p, c) == (b, a))
        );
    }
    assert!(!model.self_collision_pairs().is_empty());
    let empty = Scene::new();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut folded = 0;
    for _ in 0..2000 {
        let q = random_q(&model, &mut rng);
        let r = collision::check(&model, &empty, &q).unwrap();
        if r.contacts.iter().any(|c| matches!(c.other, Other::Link(_))) {
            folded += 1;
        }
    }
    println!("self-collision in {folded} of 2000 random Viper configurations");
    assert!(folded > 0);
}

#[test]
fn mesh_obstacle_from_ascii_stl() {
    // A 0.2 m cube as 12 triangles, millimetres, scaled on read.
    let corners = cube_corners([300.0, -100.0, 0.0], 200.0);
    let mut text = String::from("solid cube\n");
    for f in CUBE_TRIANGLES {
        text.push_str("facet normal 0 0 0\nouter loop\n");
        for k in f {
            let p = corners[k as usize];
            text.push_str(&format!("vertex {} {} {}\n", p.x, p.y, p.z));
        }
        text.push_str("endloop\nendfacet\n");
    }
    text.push_str("endsolid cube\n");
    let mesh = parse_stl(text.as_bytes(), "cube.stl", [1e-3; 3]).unwrap();
    let obstacle = MeshObstacle::new(ExactMesh::new(mesh.vertices, mesh.triangles).unwrap()).unwrap();
    assert!((obstacle.obb.half_extents_m - Vector3::repeat(0.1)).norm() < 1e-9);
    assert!((obstacle.obb.centre - Point3::new(0.4, 0.0, 0.1)).norm() < 1e-9);
    let mut mesh_scene = Scene::new();
    mesh_scene.push(Obstacle::Mesh(obstacle));
    let mut box_scene = Scene::new();
    box_scene.push(Obstacle::Box(
        Obb::from_aabb(Point3::new(0.3, -0.1, 0.0), Point3::new(0.5, 0.1, 0.2)).unwrap(),
    ));
    let model = RobotModel::shipped("viper_s650").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for _ in 0..300 {
        let q = random_q(&model, &mut rng);
        let dm = collision::min_distance(&model, &mesh_scene, &q)
            .unwrap()
            .unwrap()
            .distance_m;
        let db = collision::min_distance(&model, &box_scene, &q)
            .unwrap()
            .unwrap()
            .distance_m;
        // Same solid: same distance when separated, both in contact otherwise.
        assert_eq!(dm > 0.0, db > 0.0, "mesh {dm} box {db}");
        if db > 0.0 {
            // parry's triangle distances vs the closed-form box distance: agreement to the stated tolerance.
            assert!((dm - db).abs() < collision::MESH_DISTANCE_TOL_M, "mesh {dm} box {db}");
        }
    }
}

/// A closed cube whose facets are all wound clockwise (inside out, as some STL writers emit them) is
/// still the same solid: its centre is inside, a point outside is not, and the robot base is clear of it.
#[test]
fn inside_out_closed_mesh_is_the_same_solid() {
    let corners = cube_corners([0.5, 0.0, 0.0], 0.1);
    let inward: Vec<[u32; 3]> = CUBE_TRIANGLES.iter().map(|t| [t[0], t[2], t[1]]).collect();
    for triangles in [CUBE_TRIANGLES.to_vec(), inward] {
        let o = Obstacle::Mesh(MeshObstacle::new(ExactMesh::new(corners.clone(), triangles).unwrap()).unwrap());
        let Obstacle::Mesh(m) = &o else { unreachable!() };
        assert!(m.is_solid());
        assert!((o.depth_m(&Point3::new(0.55, 0.05, 0.05)) - 0.05).abs() < 1e-9);
        // The origin lies 0.5 m from the face x = 0.5.
        assert!((o.depth_m(&Point3::origin()) + 0.5).abs() < 1e-9);
    }
}

#[test]
fn segment_check_guarantee_holds_under_dense_sampling() {
    let model = RobotModel::shipped("viper_s650").unwrap();
    let scene = box_scene();
    let params = CollisionParams {
        self_collision: false,
        ..CollisionParams::default()
    };
    let seg = SegmentParams {
        self_collision: false,
        ..SegmentParams::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let (mut certified, mut blocked) = (0, 0);
    for _ in 0..150 {
        let qa = random_q(&model, &mut rng);
        let qb: Vec<f64> = qa
            .iter()
            .zip(model.joints())
            .map(|(v, j)| (v + rng.random_range(-0.6..0.6)).clamp(j.limits[0], j.limits[1]))
            .collect();
        let r = collision::check_segment(&model, &scene, &qa, &qb, &seg).unwrap();
        // The displacement bound covers the real motion of every capsule end point.
        let dq: Vec<f64> = qa.iter().zip(&qb).map(|(a, b)| b - a).collect();
        let bound = model.sweep_bound().displacement_bound_m(&dq);
        let fa = fk::fk(&model, &qa).unwrap();
        let fb = fk::fk(&model, &qb).unwrap();
        for c in model.capsules() {
            let moved =
                (fb.world_from_link[c.link.0] * c.capsule.a - fa.world_from_link[c.link.0] * c.capsule.a).norm();
            assert!(moved <= bound + 1e-12);
        }
        if r.free {
            certified += 1;
            for k in 0..=400 {
                let s = k as f64 / 400.0;
                let q: Vec<f64> = qa.iter().zip(&dq).map(|(a, d)| a + d * s).collect();
                assert!(
                    collision::is_free(&model, &scene, &q, &params).unwrap(),
                    "certified segment collides at s = {s}"
                );
            }
        } else {
            blocked += 1;
        }
    }
    println!("segment check: {certified} certified free, {blocked} blocked of 150");
    assert!(certified > 10 && blocked > 10);
}
