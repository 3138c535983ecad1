//! The seven URDF robots of `../shared/datasets/robots/` load from where they
//! are (meshes through the resolver, the Viper's mm scale applied), get
//! capsule fits, and run FK and IK (the spherical-wrist closed form for the
//! four industrial arms, which also gives the graph method its wrist
//! centre; the other kinds for the UR5e, iiwa and Panda, see
//! `ik_completeness.rs`).

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spindle_geometry::urdf::{load, UrdfImport, UrdfOptions};
use spindle_geometry::{fk, ik, RobotModel};

const ROBOTS: [(&str, &str); 7] = [
    ("adept_viper_s650", "viper_s650.urdf"),
    ("kuka_kr120r2500pro", "kr120r2500pro.urdf"),
    ("abb_irb2400_12_155", "irb2400_12_155.urdf"),
    ("fanuc_m10ia", "m10ia.urdf"),
    ("kuka_lbr_iiwa_14_r820", "lbr_iiwa_14_r820.urdf"),
    ("franka_panda", "panda.urdf"),
    ("ur5e", "ur5e.urdf"),
];

#[track_caller]
fn datasets() -> Option<PathBuf> {
    spindle_test_support::shared_dataset("robots")
}

fn import(dir: &Path, folder: &str, file: &str, options: &UrdfOptions) -> UrdfImport {
    let root = dir.join(folder);
    let xml = std::fs::read_to_string(root.join(file)).unwrap();
    let resolver = |name: &str| std::fs::read(root.join(name)).map_err(|e| e.to_string());
    load(&xml, file, &resolver, options).unwrap_or_else(|e| panic!("{folder}: {e}"))
}

#[test]
fn urdf_all_seven_robots_load_fit_and_solve() {
    let Some(dir) = datasets() else { return };
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for (folder, file) in ROBOTS {
        let imp = import(&dir, folder, file, &UrdfOptions::default());
        let model = &imp.model;
        assert!(
            imp.fits.len() >= 7,
            "{folder}: only {} links with meshes",
            imp.fits.len()
        );
        for f in &imp.fits {
            assert!(
                f.fit.radius_m > 0.0 && f.fit.radius_m < 0.8,
                "{folder}/{}: radius {}",
                f.link,
                f.fit.radius_m
            );
            // Every vertex lies inside its fitted capsule.
            let mesh = model.meshes().iter().find(|m| m.link == f.body).unwrap();
            for v in mesh.mesh.vertices() {
                assert!(
                    f.fit.capsule.point_distance(v).0 <= 1e-9,
                    "{folder}/{}: vertex outside capsule",
                    f.link
                );
            }
            println!(
                "{folder:24} {:22} tris {:6} radius {:7.1} mm  overshoot {:6.1} %",
                f.link,
                f.triangles,
                f.fit.radius_m * 1e3,
                f.fit.overshoot * 100.0
            );
        }
        let expect_closed = matches!(
            folder,
            "adept_viper_s650" | "kuka_kr120r2500pro" | "abb_irb2400_12_155" | "fanuc_m10ia"
        );
        assert_eq!(model.has_closed_form_ik(), expect_closed, "{folder}");
        for _ in 0..20 {
            let q: Vec<f64> = model
                .joints()
                .iter()
                .map(|j| rng.random_range(j.limits[0]..=j.limits[1]))
                .collect();
            let target = fk::fk_tool(model, &q).unwrap();
            let sols = ik::solve(model, &target).unwrap_or_else(|u| panic!("{folder}: {u:?}"));
            assert!(!sols.is_empty());
            for s in &sols {
                let got = fk::fk_tool(model, &s.joints).unwrap();
                assert!(
                    (got.translation.vector - target.translation.vector).norm() < 1e-8,
                    "{folder}"
                );
                assert!(got.rotation.angle_to(&target.rotation) < 1e-8, "{folder}");
            }
            if model.dof() == 6 {
                assert!(
                    sols.iter()
                        .any(|s| s.joints.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-6)),
                    "{folder}: {q:?}"
                );
            }
        }
    }
}

#[test]
fn urdf_viper_matches_shipped_dh_model() {
    let Some(dir) = datasets() else { return };
    let urdf = import(&dir, "adept_viper_s650", "viper_s650.urdf", &UrdfOptions::default()).model;
    let dh = RobotModel::shipped("viper_s650").unwrap();
    let dh = dh.with_tool(nalgebra::Isometry3::identity(), 0.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..500 {
        let q: Vec<f64> = dh
            .joints()
            .iter()
            .map(|j| rng.random_range(j.limits[0]..=j.limits[1]))
            .collect();
        let a = fk::fk_tool(&urdf, &q).unwrap();
        let b = fk::fk_tool(&dh, &q).unwrap();
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-12);
    }
    for (u, d) in urdf.joints().iter().zip(dh.joints()) {
        assert!((u.limits[0] - d.limits[0]).abs() < 1e-4 && (u.limits[1] - d.limits[1]).abs() < 1e-4);
        assert!((u.speed - d.speed).abs() / d.speed < 2e-3, "{} vs {}", u.speed, d.speed);
    }
}

#[test]
fn urdf_abb_levers_follow_joint_3() {
    let Some(dir) = datasets() else { return };
    let model = import(
        &dir,
        "abb_irb2400_12_155",
        "irb2400_12_155.urdf",
        &UrdfOptions::default(),
    )
    .model;
    assert_eq!(model.dof(), 6);
    let lever_a = model.bodies().iter().position(|b| b.name == "link_lever_a").unwrap();
    let link_2 = model.bodies().iter().position(|b| b.name == "link_2").unwrap();
    let q0 = [0.0, 0.3, 0.0, 0.0, 0.0, 0.0];
    let q1 = [0.0, 0.3, 0.5, 0.0, 0.0, 0.0];
    let f0 = fk::fk(&model, &q0).unwrap();
    let f1 = fk::fk(&model, &q1).unwrap();
    // lever_a turns by q3 relative to link_2 about y.
    let rel0 = f0.world_from_link[link_2].inverse() * f0.world_from_link[lever_a];
    let rel1 = f1.world_from_link[link_2].inverse() * f1.world_from_link[lever_a];
    let turn = rel0.rotation.inverse() * rel1.rotation;
    assert!((turn.angle() - 0.5).abs() < 1e-12);
    assert!(model.capsules().iter().any(|c| c.link.0 == lever_a));
}

#[test]
fn urdf_panda_fitted_capsules_vs_franka_primitives() {
    let Some(dir) = datasets() else { return };
    let options = UrdfOptions {
        primitive_capsules: true,
        ..UrdfOptions::default()
    };
    let imp = import(&dir, "franka_panda", "panda.urdf", &options);
    assert!(!imp.primitives.is_empty());
    for f in &imp.fits {
        let sc = format!("{}_sc", f.link);
        let vendor: Vec<f64> = imp
            .primitives
            .iter()
            .filter(|(l, _)| *l == sc)
            .map(|(_, c)| c.radius_m)
            .collect();
        if let Some(r) = vendor.iter().copied().reduce(f64::max) {
            println!(
                "panda {:12} fitted radius {:5.1} mm, Franka self-collision capsule {:5.1} mm",
                f.link,
                f.fit.radius_m * 1e3,
                r * 1e3
            );
            // Franka's capsules are deliberately generous; a tight fit is never larger than 1.3x of them.
            assert!(f.fit.radius_m <= 1.3 * r, "{}", f.link);
        }
    }
}
