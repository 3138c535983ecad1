//! Kinematic details the planners rely on: the geometric Jacobian against
//! finite differences, multi-turn J6 solutions, wrist-centre IK (thesis
//! 3.3.1 footnote: joints 1-3 only), branch labels, redundant tool targets.

use std::f64::consts::PI;

use nalgebra::{Isometry3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spindle_geometry::redundancy::{sweep, tool_target, window};
use spindle_geometry::{fk, ik, Elbow, RobotModel, Shoulder, Wrist, SHIPPED_MODELS};

fn random_q(model: &RobotModel, rng: &mut ChaCha8Rng) -> Vec<f64> {
    model
        .joints()
        .iter()
        .map(|j| rng.random_range(j.limits[0]..=j.limits[1]))
        .collect()
}

#[test]
fn jacobian_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for name in SHIPPED_MODELS {
        let m = RobotModel::shipped(name).unwrap();
        for _ in 0..50 {
            let q = random_q(&m, &mut rng);
            let jac = fk::jacobian(&m, &q).unwrap();
            let t0 = fk::fk_tool(&m, &q).unwrap();
            let h = 1e-6;
            for j in 0..m.dof() {
                let mut qp = q.clone();
                qp[j] += h;
                let t1 = fk::fk_tool(&m, &qp).unwrap();
                let v = (t1.translation.vector - t0.translation.vector) / h;
                let w = (t1.rotation * t0.rotation.inverse()).scaled_axis() / h;
                for r in 0..3 {
                    assert!((jac[(r, j)] - v[r]).abs() < 1e-5, "{name} linear {r},{j}");
                    assert!((jac[(r + 3, j)] - w[r]).abs() < 1e-5, "{name} angular {r},{j}");
                }
            }
        }
    }
}

#[test]
fn multi_turn_j6_gives_extra_solutions() {
    // Viper J6 spans +-360 deg: each geometric solution appears at q6 and q6 -+ 2 pi.
    let m = RobotModel::shipped("viper_s650").unwrap();
    let q = [0.3, -1.2, 2.0, 0.4, 0.8, 0.5];
    let sols = ik::solve(&m, &fk::fk_tool(&m, &q).unwrap()).unwrap();
    let copies = sols
        .iter()
        .filter(|s| s.joints[..5].iter().zip(&q[..5]).all(|(a, b)| (a - b).abs() < 1e-9))
        .count();
    assert_eq!(copies, 2, "q6 = 0.5 and 0.5 - 2 pi");
    let turned: Vec<_> = sols
        .iter()
        .filter_map(|s| s.branch)
        .filter(|b| b.turns[5] != 0)
        .collect();
    assert!(!turned.is_empty());
    assert!(turned[0].to_string().contains("/j6"), "{}", turned[0]);
    // Turns count from the window centred on each joint's range: J3 (-29..256 deg) never wraps.
    let a = ik::branch_of(&m, &[0.3, -1.2, 170f64.to_radians(), 0.4, 0.8, 0.5]).unwrap();
    let b = ik::branch_of(&m, &[0.3, -1.2, 190f64.to_radians(), 0.4, 0.8, 0.5]).unwrap();
    assert_eq!(a.turns, b.turns);
    assert_eq!(a.turns, [0; 6]);
    // Every solution is distinct and within limits.
    for (i, a) in sols.iter().enumerate() {
        assert!(m.within_limits(&a.joints, 0.0));
        for b in &sols[i + 1..] {
            assert!(a.joints.iter().zip(&b.joints).any(|(x, y)| (x - y).abs() > 1e-9));
        }
    }
}

#[test]
fn section_3_3_1_wrist_centre_ik_recovers_the_arm() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for name in SHIPPED_MODELS {
        let m = RobotModel::shipped(name).unwrap();
        for _ in 0..300 {
            let q = random_q(&m, &mut rng);
            let tool = fk::fk_tool(&m, &q).unwrap();
            let wc = ik::wrist_centre(&m, &tool).unwrap();
            // The wrist centre does not move with joints 4-6.
            let mut q2 = q.clone();
            q2[3] += 0.3;
            q2[4] -= 0.2;
            q2[5] += 1.0;
            let wc2 = ik::wrist_centre(&m, &fk::fk_tool(&m, &q2).unwrap()).unwrap();
            assert!((wc - wc2).norm() < 1e-12, "{name}");
            let arms = ik::solve_wrist_centre(&m, &wc).unwrap();
            assert!(
                arms.iter()
                    .any(|a| a.joints.iter().zip(&q[..3]).all(|(x, y)| (x - y).abs() < 1e-7)),
                "{name} {q:?}"
            );
            let b = ik::branch_of(&m, &q).unwrap();
            assert!(arms.iter().any(|a| a.shoulder == b.shoulder && a.elbow == b.elbow));
        }
    }
}

#[test]
fn branch_labels_of_known_poses() {
    let m = RobotModel::shipped("kuka_kr180_r2500").unwrap();
    // KUKA home of Table 6 (0, -90, 90, 0, 0, 0) with a slight wrist bend: arm up, forearm forward.
    let home = [0.0, -PI / 2.0, PI / 2.0, 0.0, 0.3, 0.0];
    let b = ik::branch_of(&m, &home).unwrap();
    assert_eq!(
        (b.shoulder, b.elbow, b.wrist),
        (Shoulder::Front, Elbow::Up, Wrist::NoFlip),
        "{b}"
    );
    let mut flipped = home;
    flipped[4] = -0.3;
    assert_eq!(ik::branch_of(&m, &flipped).unwrap().wrist, Wrist::Flip);
    let sols = ik::solve(&m, &fk::fk_tool(&m, &home).unwrap()).unwrap();
    let labels: std::collections::HashSet<_> = sols
        .iter()
        .map(|s| {
            let b = s.branch.unwrap();
            (b.shoulder, b.elbow, b.wrist)
        })
        .collect();
    assert!(labels.len() >= 4, "{labels:?}");
}

#[test]
fn singular_wrist_and_shoulder_poses_still_solve() {
    for name in SHIPPED_MODELS {
        let m = RobotModel::shipped(name).unwrap();
        // q5 = 0: axes 4 and 6 aligned, a continuum of (q4, q6); IK returns representatives that reproduce the pose.
        let home = [0.0, -PI / 2.0, PI / 2.0, 0.0, 0.0, 0.0];
        let mut q = home;
        if name == "viper_s650" {
            q = [0.0, -1.2, 2.0, 0.0, 0.0, 0.0];
        }
        let target = fk::fk_tool(&m, &q).unwrap();
        let sols = ik::solve(&m, &target).unwrap();
        assert!(!sols.is_empty(), "{name}");
        for s in &sols {
            let got = fk::fk_tool(&m, &s.joints).unwrap();
            let (ep, er) = (
                (got.translation.vector - target.translation.vector).norm(),
                got.rotation.angle_to(&target.rotation),
            );
            assert!(ep < 1e-9 && er < 1e-9, "{name}: {ep} m {er} rad at {:?}", s.joints);
        }
    }
}

#[test]
fn redundant_tool_targets_rotate_about_the_spindle_axis() {
    let task = Isometry3::new(Vector3::new(0.4, 0.1, 0.2), Vector3::new(0.2, -0.4, 1.0));
    for theta in sweep(-PI, PI, 0.25) {
        let t = tool_target(&task, theta);
        assert!((t.translation.vector - task.translation.vector).norm() < 1e-15);
        assert!((t.rotation * Vector3::z() - task.rotation * Vector3::z()).norm() < 1e-12);
        let x_angle = (task.rotation * Vector3::x()).angle(&(t.rotation * Vector3::x()));
        assert!((x_angle - theta.abs()).abs() < 1e-9);
    }
    // Table 2: +-3 steps of 60 deg about the last optimum.
    let w = window(0.1, 60f64.to_radians(), 3);
    assert_eq!(w.len(), 7);
    assert!((w[0] - (0.1 - PI)).abs() < 1e-12 && (w[6] - (0.1 + PI)).abs() < 1e-12);
    assert_eq!(sweep(0.0, 1.0, 0.25).len(), 5);
}

#[test]
fn numeric_ik_from_a_guess_returns_the_nearby_solution_first() {
    let m = RobotModel::shipped("viper_s650").unwrap();
    let q = [0.4, -1.0, 1.9, 0.3, 0.9, -0.2];
    let target = fk::fk_tool(&m, &q).unwrap();
    let guess: Vec<f64> = q.iter().map(|v| v + 0.05).collect();
    let params = ik::NumericIkParams {
        restarts: 1,
        ..Default::default()
    };
    let sols = ik::solve_numeric(&m, &target, Some(&guess), &params).unwrap();
    assert!(
        sols[0].joints.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-7),
        "{:?}",
        sols[0].joints
    );
}

#[test]
fn robot_file_json_schema_lists_the_keys() {
    let schema = schemars::schema_for!(spindle_geometry::RobotFile);
    let text = serde_json::to_string(&schema).unwrap();
    for key in [
        "a_mm",
        "alpha_deg",
        "limits_deg",
        "speed_deg_s",
        "r_tool_mm",
        "radius_mm",
        "convention",
    ] {
        assert!(text.contains(key), "{key}");
    }
}
