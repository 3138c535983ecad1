//! Diagnostic: which capsule pairs self-collide over 2000 random configurations of a shipped
//! model, and whether the IK solutions of the thesis 3.6 pose T_A are free of self-collision.
//!
//! cargo run -p spindle-geometry --release --example self_pairs -- viper_s650
use rand::{Rng, SeedableRng};
use spindle_geometry::{collision, Other, RobotModel, Scene};
fn main() {
    let name = std::env::args().nth(1).unwrap_or_else(|| "viper_s650".into());
    let m = RobotModel::shipped(&name).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let mut counts = std::collections::BTreeMap::new();
    for _ in 0..2000 {
        let q: Vec<f64> = m
            .joints()
            .iter()
            .map(|j| rng.random_range(j.limits[0]..=j.limits[1]))
            .collect();
        for c in collision::check(&m, &Scene::new(), &q).unwrap().contacts {
            if let Other::Link(l) = c.other {
                *counts.entry((c.link.0, l.0)).or_insert(0) += 1;
            }
        }
    }
    println!("checked pairs (capsule indices): {:?}", m.self_collision_pairs());
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let r = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(s, 0.0, s, 0.0, -1.0, 0.0, s, 0.0, -s));
    let ta = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(-0.520, 0.810, 0.520),
        nalgebra::UnitQuaternion::from_rotation_matrix(&r),
    );
    if let Ok(sols) = spindle_geometry::ik::solve(&m, &ta) {
        let free = sols
            .iter()
            .filter(|q| collision::check(&m, &Scene::new(), &q.joints).unwrap().is_free())
            .count();
        println!(
            "thesis 3.6 T_A: {} IK solutions, {free} free of self-collision",
            sols.len()
        );
    }
    for ((a, b), n) in counts {
        println!("link {a} vs link {b}: {n} of 2000");
    }
}
