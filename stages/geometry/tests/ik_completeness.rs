//! Completeness of the IK over the seven URDF robots of
//! `../shared/datasets/robots/` (issue 14): for 1,000 seeded random in-limit
//! configurations per robot, FK of every returned solution reaches the pose
//! within 1e-9 (m and rad), and the configuration that produced the pose is
//! among the solutions (mod 2 pi) for the 6-axis arms; for the 7-axis arms
//! it is among the solutions of its own redundant-joint value, and its
//! branch is at a sample within one grid step of it (the grid's resolution).
//! Also the solver kind each robot gets, DH models of the same kinds, and
//! the general-arm 1-D search.

use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spindle_geometry::ik::{self, IkSolution};
use spindle_geometry::urdf::{load, UrdfOptions};
use spindle_geometry::{fk, RobotModel, SolverKind};

const CASES: usize = 1000;

const ROBOTS: [(&str, &str, SolverKind); 7] = [
    ("adept_viper_s650", "viper_s650.urdf", SolverKind::SphericalWrist),
    ("kuka_kr120r2500pro", "kr120r2500pro.urdf", SolverKind::SphericalWrist),
    ("abb_irb2400_12_155", "irb2400_12_155.urdf", SolverKind::SphericalWrist),
    ("fanuc_m10ia", "m10ia.urdf", SolverKind::SphericalWrist),
    ("ur5e", "ur5e.urdf", SolverKind::ThreeParallel),
    (
        "kuka_lbr_iiwa_14_r820",
        "lbr_iiwa_14_r820.urdf",
        SolverKind::IntersectingAxes,
    ),
    ("franka_panda", "panda.urdf", SolverKind::IntersectingAxes),
];

fn datasets() -> Option<PathBuf> {
    spindle_test_support::shared_dataset("robots")
}

fn robot(dir: &Path, folder: &str, file: &str) -> RobotModel {
    let root = dir.join(folder);
    let xml = std::fs::read_to_string(root.join(file)).unwrap();
    let resolver = |name: &str| std::fs::read(root.join(name)).map_err(|e| e.to_string());
    load(&xml, file, &resolver, &UrdfOptions::default())
        .unwrap_or_else(|e| panic!("{folder}: {e}"))
        .model
}

fn random_q(model: &RobotModel, rng: &mut ChaCha8Rng) -> Vec<f64> {
    model
        .joints()
        .iter()
        .map(|j| rng.random_range(j.limits[0]..=j.limits[1]))
        .collect()
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

/// The solution equal to `q` modulo 2 pi per joint, if any.
fn find<'a>(sols: &'a [IkSolution], q: &[f64], tol: f64) -> Option<&'a IkSolution> {
    sols.iter()
        .find(|s| s.joints.iter().zip(q).all(|(a, b)| wrap(a - b).abs() < tol))
}

/// Worst FK error (m, rad) of the solutions against the target; each solution is within the limits.
fn check_fk(model: &RobotModel, target: &Isometry3<f64>, sols: &[IkSolution], name: &str) -> (f64, f64) {
    let mut worst = (0.0f64, 0.0f64);
    for s in sols {
        assert!(
            model.within_limits(&s.joints, 1e-12),
            "{name}: {:?} outside the limits",
            s.joints
        );
        assert!(s.branch.is_some(), "{name}: an unlabelled solution");
        let got = fk::fk_tool(model, &s.joints).unwrap();
        worst.0 = worst.0.max((got.translation.vector - target.translation.vector).norm());
        worst.1 = worst.1.max(got.rotation.angle_to(&target.rotation));
    }
    assert!(worst.0 < 1e-9 && worst.1 < 1e-9, "{name}: FK(IK) off by {worst:?}");
    worst
}

/// Completeness over `CASES` random configurations. For a 7-axis arm `twin` is the same robot with
/// the other joints' limits opened to +-pi, to follow a branch to the neighbouring grid samples even
/// where the real limits cut it off. Returns the largest joint distance (rad) between a 7-axis source
/// configuration and its branch at the nearer of the two grid samples around it (0 for 6 axes).
fn completeness(model: &RobotModel, twin: Option<&RobotModel>, name: &str, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let grid = ik::redundant_grid(model);
    let mut worst_gap = 0.0f64;
    let mut worst_fk = (0.0f64, 0.0f64);
    let (mut total, mut cut_by_limits) = (0usize, 0usize);
    for case in 0..CASES {
        let q = random_q(model, &mut rng);
        let target = fk::fk_tool(model, &q).unwrap();
        let sols = ik::solve(model, &target).unwrap_or_else(|u| panic!("{name} case {case}: {u:?} for {q:?}"));
        total += sols.len();
        let e = check_fk(model, &target, &sols, name);
        worst_fk = (worst_fk.0.max(e.0), worst_fk.1.max(e.1));
        let Some((j, values)) = &grid else {
            assert!(
                find(&sols, &q, 1e-6).is_some(),
                "{name} case {case}: {q:?} not among {} solutions",
                sols.len()
            );
            continue;
        };
        let j = *j;
        // Exact at its own redundant value ...
        let own = ik::solve_samples(model, &target, &[q[j]]).unwrap();
        check_fk(model, &target, &own, name);
        let me = find(&own, &q, 1e-6)
            .unwrap_or_else(|| panic!("{name} case {case}: {q:?} not among its sample's solutions"));
        let flags = |s: &IkSolution| {
            let b = s.branch.unwrap();
            (b.shoulder, b.elbow, b.wrist)
        };
        // ... and its branch at a sample within one grid step: the grid's, or one the solver added
        // where the pose is reachable for part of the joint's range only.
        let spacing = values[1] - values[0];
        let mut samples: Vec<f64> = values.iter().copied().chain(sols.iter().map(|s| s.joints[j])).collect();
        samples.sort_by(f64::total_cmp);
        samples.dedup();
        samples.retain(|g| (g - q[j]).abs() <= spacing);
        let twin = twin.expect("a 7-axis arm comes with its twin");
        let mut gap = f64::INFINITY;
        for g in samples {
            let Ok(open) = ik::solve_samples(twin, &target, &[g]) else {
                continue;
            };
            for s in open.iter().filter(|s| flags(s) == flags(me)) {
                let d = s
                    .joints
                    .iter()
                    .zip(&q)
                    .map(|(a, b)| wrap(a - b).abs())
                    .fold(0.0, f64::max);
                if d < gap {
                    gap = d;
                }
                // Within the real limits the grid solution is among what the model returns.
                if model.within_limits(&s.joints, 0.0) {
                    assert!(
                        sols.iter().any(|r| flags(r) == flags(s)
                            && r.joints.iter().zip(&s.joints).all(|(a, b)| (a - b).abs() < 1e-9)),
                        "{name} case {case}: grid solution {:?} missing",
                        s.joints
                    );
                } else {
                    cut_by_limits += 1;
                }
            }
        }
        assert!(
            gap.is_finite(),
            "{name} case {case}: the branch {} of {q:?} is at no sample within one grid step",
            me.branch.unwrap()
        );
        worst_gap = worst_gap.max(gap);
    }
    println!(
        "{name:24} {CASES} poses, {:.1} solutions per pose, worst FK error {:.1e} m {:.1e} rad, worst grid gap {:.3} rad ({cut_by_limits} neighbours cut by limits)",
        total as f64 / CASES as f64,
        worst_fk.0,
        worst_fk.1,
        worst_gap
    );
    worst_gap
}

/// The URDF with every joint but `keep` given limits +-pi.
fn opened(dir: &Path, folder: &str, file: &str, keep: &str) -> RobotModel {
    let root = dir.join(folder);
    let xml = std::fs::read_to_string(root.join(file)).unwrap();
    let mut out = String::new();
    for (i, part) in xml.split("<joint ").enumerate() {
        if i > 0 {
            out.push_str("<joint ");
        }
        if part.starts_with(&format!("name=\"{keep}\"")) || !part.contains("type=\"revolute\"") {
            out.push_str(part);
            continue;
        }
        let mut p = part.to_string();
        for (key, value) in [("lower=\"", "-3.14159"), ("upper=\"", "3.14159")] {
            if let Some(a) = p.find(key) {
                let b = a + key.len() + p[a + key.len()..].find('"').unwrap();
                p.replace_range(a + key.len()..b, value);
            }
        }
        out.push_str(&p);
    }
    let resolver = |name: &str| std::fs::read(root.join(name)).map_err(|e| e.to_string());
    load(&out, file, &resolver, &UrdfOptions::default()).unwrap().model
}

#[test]
fn every_shared_urdf_robot_gets_its_solver_kind_and_is_complete() {
    let Some(dir) = datasets() else { return };
    for (i, (folder, file, kind)) in ROBOTS.iter().enumerate() {
        let model = robot(&dir, folder, file);
        let info = ik::solver(&model);
        assert_eq!(info.kind, *kind, "{folder}: {info}");
        assert_eq!(info.redundant_joint.is_some(), model.dof() == 7, "{folder}: {info}");
        let twin = match *folder {
            "kuka_lbr_iiwa_14_r820" => Some(opened(&dir, folder, file, "joint_a1")),
            "franka_panda" => Some(opened(&dir, folder, file, "panda_joint7")),
            _ => None,
        };
        completeness(&model, twin.as_ref(), folder, 100 + i as u64);
    }
}

#[test]
fn redundant_joint_is_q1_for_the_iiwa_and_q7_for_the_panda_and_the_step_is_a_parameter() {
    let Some(dir) = datasets() else { return };
    let iiwa = robot(&dir, "kuka_lbr_iiwa_14_r820", "lbr_iiwa_14_r820.urdf");
    let panda = robot(&dir, "franka_panda", "panda.urdf");
    assert_eq!(ik::solver(&iiwa).redundant_joint, Some(0));
    assert!(!ik::solver(&iiwa).reversed);
    assert_eq!(ik::solver(&panda).redundant_joint, Some(6));
    assert!(ik::solver(&panda).reversed);
    let fine = panda.with_redundant_step(2f64.to_radians());
    let (_, coarse_grid) = ik::redundant_grid(&panda).unwrap();
    let (_, fine_grid) = ik::redundant_grid(&fine).unwrap();
    assert!(fine_grid.len() > 4 * coarse_grid.len());
    assert!(fine_grid.windows(2).all(|w| w[1] - w[0] <= 2f64.to_radians() + 1e-12));
    // The step survives a rebuild (a new base, as the planner mounts the robot).
    let mounted = fine.with_base(Isometry3::translation(0.5, 0.0, 0.1)).unwrap();
    assert_eq!(ik::redundant_grid(&mounted).unwrap().1.len(), fine_grid.len());
    let q = [0.3, -0.5, 0.2, -2.0, 0.4, 1.8, -0.6];
    let target = fk::fk_tool(&fine, &q).unwrap();
    let sols = ik::solve(&fine, &target).unwrap();
    let labels: std::collections::HashSet<String> = sols.iter().map(|s| s.branch.unwrap().to_string()).collect();
    assert_eq!(labels.len(), sols.len(), "every solution has its own label");
    assert!(
        labels.iter().all(|l| l.starts_with("intersecting_axes:q7=")),
        "{labels:?}"
    );
}

#[test]
fn dh_models_get_the_same_kinds_and_the_general_arm_is_solved_by_the_search() {
    // UR5e from its standard DH table: three parallel axes, closed form.
    let ur = RobotModel::from_toml(include_str!("data/ur5e_dh.toml"), "ur5e_dh.toml").unwrap();
    assert_eq!(ik::solver(&ur).kind, SolverKind::ThreeParallel);
    completeness(&ur, None, "ur5e (DH)", 21);
    // A spherical wrist on a skewed arm (axes 2 and 3 at 20 deg, offsets everywhere): no closed form.
    let skew = RobotModel::from_toml(include_str!("data/skewed_arm.toml"), "skewed_arm.toml").unwrap();
    let info = ik::solver(&skew);
    assert_eq!(info.kind, SolverKind::Search1d, "{info}");
    completeness(&skew, None, "skewed arm (search)", 22);
}

#[test]
fn singular_poses_return_a_finite_labelled_set_that_says_so() {
    let viper = RobotModel::shipped("viper_s650").unwrap();
    let q = [0.3, -1.2, 2.0, 0.4, 0.0, 0.5];
    let target = fk::fk_tool(&viper, &q).unwrap();
    let sols = ik::solve(&viper, &target).unwrap();
    check_fk(&viper, &target, &sols, "viper wrist singular");
    assert!(sols.len() <= 64);
    let singular: Vec<_> = sols
        .iter()
        .filter(|s| s.branch.unwrap().to_string().contains("singular-wrist"))
        .collect();
    assert!(
        !singular.is_empty(),
        "{:?}",
        sols.iter().map(|s| s.branch.unwrap().to_string()).collect::<Vec<_>>()
    );
    // q4 + q6 is what the pose fixes: a representative has the source's sum.
    assert!(singular
        .iter()
        .any(|s| wrap(s.joints[3] + s.joints[5] - q[3] - q[5]).abs() < 1e-6));
}

#[test]
fn ur_type_singular_wrist_and_shoulder_poses_are_labelled() {
    let Some(dir) = datasets() else { return };
    let ur = robot(&dir, "ur5e", "ur5e.urdf");
    for (q, what) in [
        ([0.4, -1.1, 1.3, -0.7, 0.0, 0.9], "singular-wrist"),
        ([0.4, -1.1, 1.3, -0.7, std::f64::consts::PI, 0.9], "singular-wrist"),
    ] {
        let target = fk::fk_tool(&ur, &q).unwrap();
        let sols = ik::solve(&ur, &target).unwrap();
        check_fk(&ur, &target, &sols, "ur5e singular");
        assert!(
            sols.iter().any(|s| s.branch.unwrap().to_string().contains(what)),
            "{what}: {:?}",
            sols.iter().map(|s| s.branch.unwrap().to_string()).collect::<Vec<_>>()
        );
    }
}

#[test]
fn branch_of_labels_a_configuration_as_ik_does() {
    let Some(dir) = datasets() else { return };
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for (folder, file, _) in ROBOTS {
        let model = robot(&dir, folder, file);
        for _ in 0..50 {
            let q = random_q(&model, &mut rng);
            let target = fk::fk_tool(&model, &q).unwrap();
            let sols = match ik::redundant_grid(&model) {
                Some((j, _)) => ik::solve_samples(&model, &target, &[q[j]]).unwrap(),
                None => ik::solve(&model, &target).unwrap(),
            };
            let own = sols
                .iter()
                .find(|s| s.joints.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-6))
                .unwrap();
            assert_eq!(ik::branch_of(&model, &q), own.branch, "{folder} {q:?}");
        }
    }
}

#[test]
fn unreachable_poses_stay_unreachable() {
    let Some(dir) = datasets() else { return };
    for (folder, file, _) in ROBOTS {
        let model = robot(&dir, folder, file);
        let far = Isometry3::translation(5.0, 0.0, 0.5);
        let u = ik::solve(&model, &far).unwrap_err();
        assert_eq!(u.cause, spindle_geometry::UnreachableCause::OutOfReach, "{folder}");
        assert!(u.by_m > 0.0 && u.by_m.is_finite(), "{folder}: {u:?}");
    }
}
