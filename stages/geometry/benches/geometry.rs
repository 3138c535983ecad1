//! Criterion benches (release, one thread): FK per pose, IK (all branches)
//! per pose, capsule-box plane checks per second, and the Table 18 workload
//! (2200 poses x 12 capsules against the Test 1 scene; thesis: 0.311 s for
//! the SSV stage in MATLAB on an i7-2700K); the exact phase's hull and
//! capsule tests against a meshed casting (`exact_mesh`) and a curved ring
//! (`curved_mesh`, with the capsule clearance of the certification).
//!
//! CARGO_TARGET_DIR=/work/target-geometry cargo bench -p spindle-geometry --bench geometry

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::{Point3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spindle_geometry::batch::{candidates, CapsuleSoa, PlaneSet};
use spindle_geometry::collision::{check_fk, CollisionParams};
use spindle_geometry::{fk, ik, Capsule, HalfSpace, LinkCapsule, Obb, Obstacle, Plane, RobotModel, Scene};

fn configs(model: &RobotModel, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            model
                .joints()
                .iter()
                .map(|j| rng.random_range(j.limits[0]..=j.limits[1]))
                .collect()
        })
        .collect()
}

fn test1_scene() -> Scene {
    let mut s = Scene::new();
    s.push(Obstacle::Box(
        Obb::from_aabb(Point3::new(0.368, -0.067, -0.0016), Point3::new(0.532, 0.167, 0.0554)).unwrap(),
    ));
    s.push(Obstacle::HalfSpace(
        HalfSpace::new(Plane::new(0.0, 0.0, -1.0, 0.0016)).unwrap(),
    ));
    s
}

/// The Viper with 12 capsules (Table 18 uses 12 SSVs): the shipped 8 plus copies of the arm capsules.
fn viper_12() -> RobotModel {
    let m = RobotModel::shipped("viper_s650").unwrap();
    let mut caps: Vec<LinkCapsule> = m.capsules().to_vec();
    let extra: Vec<LinkCapsule> = caps
        .iter()
        .filter(|c| c.link.0 >= 2)
        .take(12 - caps.len())
        .copied()
        .collect();
    caps.extend(extra);
    assert_eq!(caps.len(), 12);
    m.with_capsules(caps).unwrap()
}

fn bench(c: &mut Criterion) {
    let viper = RobotModel::shipped("viper_s650").unwrap();
    let qs = configs(&viper, 1024, 1);
    let poses: Vec<_> = qs.iter().map(|q| fk::fk_tool(&viper, q).unwrap()).collect();
    let mut g = c.benchmark_group("kinematics");
    g.throughput(Throughput::Elements(1));
    let mut i = 0;
    g.bench_function("fk_tool_viper", |b| {
        b.iter(|| {
            i = (i + 1) % qs.len();
            black_box(fk::fk_tool(&viper, black_box(&qs[i])).unwrap())
        })
    });
    g.bench_function("fk_all_links_viper", |b| {
        b.iter(|| {
            i = (i + 1) % qs.len();
            black_box(fk::fk(&viper, black_box(&qs[i])).unwrap())
        })
    });
    g.bench_function("ik_all_branches_viper", |b| {
        b.iter(|| {
            i = (i + 1) % poses.len();
            black_box(ik::solve(&viper, black_box(&poses[i])).ok())
        })
    });
    let wrist: Vec<_> = poses.iter().map(|p| ik::wrist_centre(&viper, p).unwrap()).collect();
    g.bench_function("ik_wrist_centre_viper", |b| {
        b.iter(|| {
            i = (i + 1) % wrist.len();
            black_box(ik::solve_wrist_centre(&viper, black_box(&wrist[i])).ok())
        })
    });
    g.finish();

    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut scene = Scene::new();
    for _ in 0..8 {
        let centre = Point3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(0.0..1.0),
        );
        let half = Vector3::new(
            rng.random_range(0.05..0.2),
            rng.random_range(0.05..0.2),
            rng.random_range(0.05..0.2),
        );
        let rot = UnitQuaternion::from_scaled_axis(Vector3::new(rng.random_range(-1.0..1.0), 0.3, 0.1));
        scene.push(Obstacle::Box(Obb::new(centre, half, rot).unwrap()));
    }
    let planes = PlaneSet::from_scene(&scene);
    let mut soa = CapsuleSoa::with_capacity(1200);
    for _ in 0..1200 {
        let a = Point3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(0.0..1.0),
        );
        soa.push(&Capsule::new(a, a + Vector3::new(0.1, 0.2, 0.05), 0.05), 0.0);
    }
    let (mut out, mut scratch) = (Vec::new(), Vec::new());
    let mut g = c.benchmark_group("capsule_box");
    g.throughput(Throughput::Elements((soa.len() * scene.obstacles.len()) as u64));
    g.bench_function("plane_test_1200_capsules_x_8_boxes", |b| {
        b.iter(|| {
            candidates(black_box(&planes), black_box(&soa), &mut out, &mut scratch);
            black_box(out[0])
        })
    });
    g.finish();

    let model = viper_12();
    let scene = test1_scene();
    let planes = PlaneSet::from_scene(&scene);
    let qs = configs(&model, 2200, 18);
    let mut world = CapsuleSoa::with_capacity(2200 * 12);
    for q in &qs {
        let f = fk::fk(&model, q).unwrap();
        for c in model.capsules() {
            world.push(&c.capsule.transformed(&f.world_from_link[c.link.0]), 0.0);
        }
    }
    let mut g = c.benchmark_group("table_18");
    g.throughput(Throughput::Elements(2200));
    g.bench_function("plane_test_2200x12_world_capsules", |b| {
        b.iter(|| {
            candidates(black_box(&planes), black_box(&world), &mut out, &mut scratch);
            black_box(out.iter().map(|v| *v as usize).sum::<usize>())
        })
    });
    let mut soa = CapsuleSoa::with_capacity(2200 * 12);
    let mut links = Vec::new();
    g.bench_function("fk_and_plane_test_2200x12", |b| {
        b.iter(|| {
            soa.clear();
            for q in &qs {
                soa.push_configuration(&model, q, &mut links, 0.0);
            }
            candidates(&planes, &soa, &mut out, &mut scratch);
            black_box(out.iter().map(|v| *v as usize).sum::<usize>())
        })
    });
    let params = CollisionParams {
        self_collision: false,
        ..CollisionParams::default()
    };
    g.bench_function("full_check_with_exact_followup_2200", |b| {
        b.iter(|| {
            let mut hits = 0;
            for q in &qs {
                let f = fk::fk_unchecked(&model, q);
                hits += check_fk(&model, &scene, &planes, &f, &params, true).contacts.len();
            }
            black_box(hits)
        })
    });
    g.finish();

    // Against the exact meshes (thesis: 1.837 s for the full point cloud): the Viper URDF, when the shared data is present.
    let dir = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/datasets/robots/adept_viper_s650"
    ));
    let Ok(xml) = std::fs::read_to_string(dir.join("viper_s650.urdf")) else {
        eprintln!("skip mesh benches: {} not found", dir.display());
        return;
    };
    let resolver = |name: &str| std::fs::read(dir.join(name)).map_err(|e| e.to_string());
    let urdf = spindle_geometry::urdf::load(&xml, "viper_s650.urdf", &resolver, &Default::default())
        .unwrap()
        .model;
    let planes = PlaneSet::from_scene(&scene);
    let refine = CollisionParams {
        self_collision: false,
        refine_meshes: true,
        margin_m: 0.0,
    };
    let mut g = c.benchmark_group("table_18_meshes");
    g.throughput(Throughput::Elements(2200));
    g.bench_function("urdf_capsules_then_meshes_on_hit_2200", |b| {
        b.iter(|| {
            let mut hits = 0;
            for q in &qs {
                let f = fk::fk_unchecked(&urdf, q);
                hits += check_fk(&urdf, &scene, &planes, &f, &refine, true).contacts.len();
            }
            black_box(hits)
        })
    });
    let Obstacle::Box(workpiece) = scene.obstacles[0].clone() else {
        unreachable!()
    };
    let Obstacle::HalfSpace(table) = scene.obstacles[1] else {
        unreachable!()
    };
    g.bench_function("urdf_meshes_only_2200", |b| {
        b.iter(|| {
            let mut hits = 0;
            for q in &qs {
                let f = fk::fk_unchecked(&urdf, q);
                for m in urdf.meshes().iter().filter(|m| m.link.0 != 0) {
                    let pose = f.world_from_link[m.link.0];
                    let on_table = m.mesh.vertices().iter().any(|v| table.plane.eval(&(pose * v)) >= 0.0);
                    let on_box = spindle_geometry::exact::intersects(
                        spindle_geometry::exact::Placed::Mesh(&m.mesh, &pose),
                        spindle_geometry::exact::Placed::Obb(&workpiece),
                    );
                    hits += (on_table || on_box) as usize;
                }
            }
            black_box(hits)
        })
    });
    g.finish();
}

/// The exact phase on a meshed part: the Viper's link hulls and a capsule posed around a gridded casting
/// (120 x 80 x 40 mm, 2 mm cells: channel, boss, pocket, hole), each asked whether it comes within 0.5 mm.
fn exact_mesh(c: &mut Criterion) {
    use spindle_geometry::concave::{ConcavePart, Feature};
    use spindle_geometry::exact::ExactMesh;
    use spindle_geometry::MeshObstacle;
    let part = ConcavePart {
        length_mm: 120.0,
        width_mm: 80.0,
        height_mm: 40.0,
        cell_mm: 2.0,
        features: vec![
            Feature::Channel {
                centre_y_mm: 40.0,
                width_mm: 32.0,
                floor_mm: 12.0,
            },
            Feature::Boss {
                centre_mm: [60.0, 40.0],
                radius_mm: 8.0,
                top_mm: 30.0,
            },
            Feature::Pocket {
                centre_mm: [20.0, 10.0],
                size_mm: [16.0, 12.0],
                floor_mm: 20.0,
            },
            Feature::Hole {
                centre_mm: [100.0, 12.0],
                radius_mm: 6.0,
            },
        ],
    };
    let m = part.mesh();
    let mesh = ExactMesh::new(m.vertices.iter().map(|v| v * 1e-3).collect(), m.triangles).unwrap();
    let casting = Obstacle::Mesh(MeshObstacle::new(mesh).unwrap());
    let viper = RobotModel::shipped("viper_s650").unwrap();
    let hulls = viper.hulls();
    // Poses with the hull's origin over the part's box grown by 60 mm, any orientation.
    let poses = random_poses(11, [-0.06, -0.06, 0.0], [0.18, 0.14, 0.10]);
    let mut g = c.benchmark_group("exact_mesh");
    g.throughput(Throughput::Elements(poses.len() as u64));
    bench_hulls_within(
        &mut g,
        "link_hulls_within_0_5mm_of_casting_400",
        &casting,
        hulls,
        &poses,
    );
    g.bench_function("capsule_r30mm_hits_casting_400", |b| {
        b.iter(|| {
            let near = poses
                .iter()
                .filter(|p| {
                    let c = Capsule::new(*p * Point3::origin(), *p * Point3::new(0.0, 0.0, 0.15), 0.03);
                    casting.capsule_hits(&c, 5e-4)
                })
                .count();
            black_box(near)
        })
    });
    g.finish();
}

/// A ring (x from -30 to 30 mm, radii 25 to 60 mm) with every edge rounded at 8 mm, its profile and the
/// revolution split into `arc` and `turns` steps: every quad its own plane, as a turned CAD part.
fn rounded_ring(arc: usize, turns: usize) -> spindle_geometry::exact::ExactMesh {
    let profile = spindle_geometry::revolved::rounded_rectangle([-0.03, 0.03], [0.025, 0.06], 0.008, arc);
    let mesh = spindle_geometry::revolved::revolve(&profile, turns);
    spindle_geometry::exact::ExactMesh::new(mesh.vertices, mesh.triangles).unwrap()
}

/// The exact phase on a curved mesh: a rounded ring of 26,880 triangles (no two coplanar), the Viper's
/// link hulls and a capsule posed around it asked whether they come within 0.5 mm, and the capsule's
/// clearance (certification's query: kappa 0.75, capped at 30 mm).
fn curved_mesh(c: &mut Criterion) {
    use spindle_geometry::exact::clearance::{capsule_mesh_clearance, ClearanceQuery};
    use spindle_geometry::MeshObstacle;
    let obstacle = MeshObstacle::new(rounded_ring(20, 160)).unwrap();
    let exact = std::sync::Arc::clone(&obstacle.mesh);
    let ring = Obstacle::Mesh(obstacle);
    let viper = RobotModel::shipped("viper_s650").unwrap();
    let hulls = viper.hulls();
    // Poses with the hull's origin in the ring's box grown by 30 mm, any orientation.
    let poses = random_poses(12, [-0.06, -0.09, -0.09], [0.06, 0.09, 0.09]);
    let mut g = c.benchmark_group("curved_mesh");
    g.throughput(Throughput::Elements(poses.len() as u64));
    bench_hulls_within(&mut g, "link_hulls_within_0_5mm_of_ring_400", &ring, hulls, &poses);
    let capsules: Vec<Capsule> = poses
        .iter()
        .map(|p| Capsule::new(*p * Point3::origin(), *p * Point3::new(0.0, 0.0, 0.15), 0.03))
        .collect();
    g.bench_function("capsule_r30mm_hits_ring_400", |b| {
        b.iter(|| black_box(capsules.iter().filter(|c| ring.capsule_hits(c, 5e-4)).count()))
    });
    g.bench_function("capsule_r30mm_clearance_to_ring_400", |b| {
        let query = ClearanceQuery {
            cap_m: 0.03,
            kappa: 0.75,
        };
        b.iter(|| {
            let mut hint = u32::MAX;
            let total: f64 = capsules
                .iter()
                .map(|c| capsule_mesh_clearance(&exact, c, &query, &mut hint))
                .sum();
            black_box(total)
        })
    });
    g.finish();
}

/// 400 poses with their origin uniform in the box `lo..hi` (m) and a uniform random rotation vector of up to 3 rad per axis.
fn random_poses(seed: u64, lo: [f64; 3], hi: [f64; 3]) -> Vec<nalgebra::Isometry3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..400)
        .map(|_| {
            let t = Vector3::from_fn(|i, _| rng.random_range(lo[i]..hi[i]));
            let axis = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            nalgebra::Isometry3::new(t, axis * 3.0)
        })
        .collect()
}

/// How many of `poses` bring the Viper's link hulls (in turn) within 0.5 mm of `obstacle`.
fn bench_hulls_within(
    g: &mut criterion::BenchmarkGroup<criterion::measurement::WallTime>,
    name: &str,
    obstacle: &Obstacle,
    hulls: &[spindle_geometry::LinkHull],
    poses: &[nalgebra::Isometry3<f64>],
) {
    g.bench_function(name, |b| {
        b.iter(|| {
            let near = poses
                .iter()
                .enumerate()
                .filter(|(k, p)| obstacle.convex_hits(&hulls[k % hulls.len()].hull, p, 5e-4))
                .count();
            black_box(near)
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
    targets = bench, exact_mesh, curved_mesh
}
criterion_main!(benches);
