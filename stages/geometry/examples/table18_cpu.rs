//! Table 18 workload timed by CPU time (utime + stime of this process from
//! /proc/self/stat) as well as wall time, because the shared bench machine
//! is oversubscribed and criterion's wall-clock figures include the time
//! this process waits for a core. 2200 random Viper configurations x 12
//! capsules against the Test 1 scene (workpiece OBB + table half-space).
//!
//! The last figure is the whole two-phase check with the exact phase on
//! (the shipped model: its capsules, then every capsule hit judged on the
//! link's convex hull, the thesis' "point cloud only on an SSV hit").
//!
//! taskset -c 0 cargo run -p spindle-geometry --release --example table18_cpu

use std::time::Instant;

use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spindle_geometry::batch::{candidates, CapsuleSoa, PlaneSet};
use spindle_geometry::{HalfSpace, LinkCapsule, Obb, Obstacle, Plane, RobotModel, Scene};

fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").expect("/proc/self/stat");
    let after = &stat[stat.rfind(')').expect("comm") + 2..];
    let fields: Vec<&str> = after.split_whitespace().collect();
    let ticks: f64 = fields[11].parse::<f64>().unwrap() + fields[12].parse::<f64>().unwrap();
    ticks / 100.0
}

fn main() {
    let m = RobotModel::shipped("viper_s650").unwrap();
    let mut caps: Vec<LinkCapsule> = m.capsules().to_vec();
    let extra: Vec<LinkCapsule> = caps
        .iter()
        .filter(|c| c.link.0 >= 2)
        .take(12 - caps.len())
        .copied()
        .collect();
    caps.extend(extra);
    let model = m.with_capsules(caps).unwrap();
    let mut scene = Scene::new();
    scene.push(Obstacle::Box(
        Obb::from_aabb(Point3::new(0.368, -0.067, -0.0016), Point3::new(0.532, 0.167, 0.0554)).unwrap(),
    ));
    scene.push(Obstacle::HalfSpace(
        HalfSpace::new(Plane::new(0.0, 0.0, -1.0, 0.0016)).unwrap(),
    ));
    let planes = PlaneSet::from_scene(&scene);
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let qs: Vec<Vec<f64>> = (0..2200)
        .map(|_| {
            model
                .joints()
                .iter()
                .map(|j| rng.random_range(j.limits[0]..=j.limits[1]))
                .collect()
        })
        .collect();
    let mut soa = CapsuleSoa::with_capacity(2200 * 12);
    let mut links = Vec::new();
    let (mut out, mut scratch) = (Vec::new(), Vec::new());
    let reps = 400;
    let mut candidates_total = 0;
    let (c0, w0) = (cpu_seconds(), Instant::now());
    for _ in 0..reps {
        soa.clear();
        for q in &qs {
            soa.push_configuration(&model, q, &mut links, 0.0);
        }
        candidates(&planes, &soa, &mut out, &mut scratch);
        candidates_total = out.iter().map(|v| *v as usize).sum::<usize>();
    }
    let (cpu, wall) = (
        (cpu_seconds() - c0) / reps as f64,
        w0.elapsed().as_secs_f64() / reps as f64,
    );
    println!("FK + 12 capsules + eq. 65 plane test, 2200 poses: CPU {:.3} ms, wall {:.3} ms per workload ({candidates_total} candidate pairs)", cpu * 1e3, wall * 1e3);
    println!("thesis SSV stage 311 ms -> ratio {:.0}x (CPU time)", 0.311 / cpu);
    let (c0, w0) = (cpu_seconds(), Instant::now());
    for _ in 0..reps {
        candidates(&planes, &soa, &mut out, &mut scratch);
    }
    let (cpu, wall) = (
        (cpu_seconds() - c0) / reps as f64,
        w0.elapsed().as_secs_f64() / reps as f64,
    );
    println!(
        "eq. 65 plane test only (world capsules given): CPU {:.3} ms, wall {:.3} ms per workload",
        cpu * 1e3,
        wall * 1e3
    );
    // The two-phase check: capsules (eq. 65, then exact capsule distances), hits judged on the hulls.
    let params = spindle_geometry::collision::CollisionParams {
        self_collision: false,
        ..Default::default()
    };
    let coarse = spindle_geometry::collision::CollisionParams {
        refine_meshes: false,
        ..params.clone()
    };
    let fks: Vec<_> = qs.iter().map(|q| spindle_geometry::fk::fk_unchecked(&m, q)).collect();
    let count = |p: &spindle_geometry::collision::CollisionParams| {
        fks.iter()
            .filter(|fk| !spindle_geometry::collision::check_fk(&m, &scene, &planes, fk, p, true).is_free())
            .count()
    };
    let (capsule_hits, exact_hits) = (count(&coarse), count(&params));
    let reps = 200;
    let (c0, w0) = (cpu_seconds(), Instant::now());
    for _ in 0..reps {
        for q in &qs {
            let fk = spindle_geometry::fk::fk_unchecked(&m, q);
            std::hint::black_box(spindle_geometry::collision::check_fk(
                &m, &scene, &planes, &fk, &params, true,
            ));
        }
    }
    let (cpu, wall) = (
        (cpu_seconds() - c0) / reps as f64,
        w0.elapsed().as_secs_f64() / reps as f64,
    );
    println!(
        "two-phase check with the exact phase (shipped model, {} capsules, hulls), 2200 poses: CPU {:.3} ms, wall {:.3} ms per workload; {capsule_hits} poses hit on the capsules, {exact_hits} confirmed on the hulls",
        m.capsules().len(),
        cpu * 1e3,
        wall * 1e3
    );
}
