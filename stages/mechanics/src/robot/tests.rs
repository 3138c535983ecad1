use super::*;
use crate::compliance::{deflection, ScrewAxis};

fn viper() -> RobotModel {
    RobotModel::shipped("viper_s650").unwrap()
}

/// Configuration A/B of 5.3.2 (the thesis prints no joint values): arm in
/// the x0-z0 plane (q1 = q4 = q6 = 0), elbow up, wrist bent.
fn q_a() -> Vec<f64> {
    [0.0f64, -60.0, 150.0, 0.0, 40.0, 0.0]
        .iter()
        .map(|d| d.to_radians())
        .collect()
}

fn tool_point(model: &RobotModel, q: &[f64]) -> Point3<f64> {
    Point3::from(fk::fk_tool(model, q).unwrap().translation.vector)
}

/// Joint axis (origin, unit direction) of joint `j` (0-based), world.
fn joint_axis(model: &RobotModel, q: &[f64], j: usize) -> (Point3<f64>, Vector3<f64>) {
    // The Jacobian column of a revolute joint at point P is (w x (P - o), w);
    // two points give the axis: o is P - (w x v) / |w|^2 offset along w.
    let p = tool_point(model, q);
    let jac = fk::jacobian(model, q).unwrap();
    let v = Vector3::new(jac[(0, j)], jac[(1, j)], jac[(2, j)]);
    let w = Vector3::new(jac[(3, j)], jac[(4, j)], jac[(5, j)]);
    (p + w.cross(&v) / w.norm_squared(), w.normalize())
}

fn axis_of(model: &RobotModel, q: &[f64], force: Vector3<f64>, point: Point3<f64>) -> (ScrewAxis, Vector3<f64>) {
    let jac = fk::jacobian(model, q).unwrap();
    let d = deflection(
        &jac,
        &tool_point(model, q),
        &viper_s650_table_13_stiffness(),
        &Wrench::force_at(force, point),
        &ComplianceParams::default(),
    )
    .unwrap();
    (d.axis, d.application_displacement_m)
}

#[test]
fn figures_63_65_68_in_plane_force_gives_axis_parallel_to_joints_2_3() {
    let m = viper();
    let q = q_a();
    let (_, y_axis) = joint_axis(&m, &q, 1);
    assert!(y_axis.cross(&Vector3::y()).norm() < 1e-12, "joint 2 axis {y_axis}");
    let p = tool_point(&m, &q);
    assert!(p.y.abs() < 1e-12, "configuration A lies in the x0-z0 plane: {p}");
    // Configuration A (force on the arm plane) with x0 and z0 forces, and
    // configuration B (eccentric point, y = 0.1 m) with a z0 force.
    let eccentric = p + Vector3::new(0.0, 0.1, 0.0);
    for (force, point) in [
        (Vector3::new(-50.0, 0.0, 0.0), p),
        (Vector3::new(0.0, 0.0, 80.0), p),
        (Vector3::new(30.0, 0.0, -40.0), p),
        (Vector3::new(0.0, 0.0, 80.0), eccentric),
    ] {
        match axis_of(&m, &q, force, point).0 {
            ScrewAxis::Screw {
                direction,
                translation_m,
                rotation_rad,
                ..
            } => {
                assert!(direction.cross(&Vector3::y()).norm() < 1e-9, "{force}: {direction:?}");
                assert!(
                    translation_m.abs() < 1e-9 * rotation_rad,
                    "no translation along the axis"
                );
            }
            other => panic!("expected a screw, got {other:?}"),
        }
    }
}

#[test]
fn figure_63_force_through_joint_2_gives_axis_through_joint_3() {
    let m = viper();
    let q = q_a();
    let p = tool_point(&m, &q);
    let (o2, _) = joint_axis(&m, &q, 1);
    let (o3, a3) = joint_axis(&m, &q, 2);
    // A force along the line from joint 2 to the tool has no lever arm about
    // joint 2: only joint 3 complies, so the axis is joint 3's axis.
    let mut along = p - o2;
    along.y = 0.0;
    match axis_of(&m, &q, along.normalize() * 60.0, p).0 {
        ScrewAxis::Screw { direction, point_m, .. } => {
            assert!(direction.cross(&a3).norm() < 1e-9);
            assert!(
                (point_m - o3).cross(&a3).norm() < 1e-9,
                "axis misses joint 3 by {}",
                (point_m - o3).cross(&a3).norm()
            );
        }
        other => panic!("expected a screw, got {other:?}"),
    }
}

#[test]
fn figures_64_67_force_along_y0_gives_the_axis_of_joint_1() {
    let m = viper();
    let q = q_a();
    let p = tool_point(&m, &q);
    for point in [p, p + Vector3::new(0.05, 0.1, -0.02)] {
        match axis_of(&m, &q, Vector3::new(0.0, 70.0, 0.0), point).0 {
            ScrewAxis::Screw {
                direction,
                point_m,
                translation_m,
                rotation_rad,
            } => {
                assert!(direction.cross(&Vector3::z()).norm() < 1e-9, "{direction:?}");
                assert!(
                    point_m.x.abs() < 1e-9 && point_m.y.abs() < 1e-9,
                    "axis through the base: {point_m}"
                );
                assert!(translation_m.abs() < 1e-9 * rotation_rad);
            }
            other => panic!("expected a screw, got {other:?}"),
        }
    }
}

#[test]
fn figure_66_eccentric_x0_force_gives_tilted_axis_with_translation() {
    let m = viper();
    let q = q_a();
    let point = tool_point(&m, &q) + Vector3::new(0.0, 0.12, 0.0);
    let force = Vector3::new(-60.0, 0.0, 0.0);
    let (axis, d_ot) = axis_of(&m, &q, force, point);
    match axis {
        ScrewAxis::Screw {
            direction,
            translation_m,
            rotation_rad,
            ..
        } => {
            // Tilted: neither joint 1's axis nor joints 2-3's.
            assert!(direction.cross(&Vector3::z()).norm() > 0.05, "{direction:?}");
            assert!(direction.cross(&Vector3::y()).norm() > 0.05, "{direction:?}");
            // A translation along the axis: pitch above 1 mm/rad.
            assert!(
                (translation_m / rotation_rad).abs() > 1e-3,
                "translation {translation_m}"
            );
        }
        other => panic!("expected a screw, got {other:?}"),
    }
    // 5.3.2: dO_t lies in the half-space of F.
    assert!(d_ot.dot(&force) > 0.0);
}

#[test]
fn figure_66_mozzi_scene_plots() {
    let m = viper();
    let q = q_a();
    let point = tool_point(&m, &q) + Vector3::new(0.0, 0.12, 0.0);
    let w = Wrench::force_at(Vector3::new(-60.0, 0.0, 0.0), point);
    let scene = mozzi_scene(
        &m,
        &q,
        &viper_s650_table_13_stiffness(),
        &w,
        &ComplianceParams::default(),
    )
    .unwrap();
    assert!(scene.arm_points_m.len() >= 4);
    assert!((scene.arm_points_m.last().unwrap() - tool_point(&m, &q)).norm() < 1e-12);
    let svg = crate::plots::mozzi_svg(&scene, "Figure 66").unwrap();
    assert!(svg.contains("Mozzi axis") && svg.contains("top view"));
}

#[test]
fn eq_47_matches_finite_difference_of_forward_kinematics() {
    let m = viper();
    let stiffness = viper_s650_table_13_stiffness();
    let params = ComplianceParams {
        compliant_joints: vec![1, 2, 3, 4, 5],
        ..Default::default()
    };
    for q_deg in [
        [0.0, -60.0, 150.0, 0.0, 40.0, 0.0],
        [20.0, -30.0, 100.0, 40.0, -50.0, 10.0],
    ] {
        let q: Vec<f64> = q_deg.iter().map(|d: &f64| d.to_radians()).collect();
        let tool = fk::fk_tool(&m, &q).unwrap();
        let point = tool * Point3::new(0.03, -0.02, 0.01);
        let wrench = Wrench {
            force_n: Vector3::new(40.0, -25.0, 60.0),
            moment_n_m: Vector3::new(0.5, 0.0, -1.0),
            point_m: point,
        };
        let jac = fk::jacobian(&m, &q).unwrap();
        let d = deflection(
            &jac,
            &Point3::from(tool.translation.vector),
            &stiffness,
            &wrench,
            &params,
        )
        .unwrap();
        // Move the joints by the computed joint deflection and follow the
        // point fixed to the tool.
        let eps = 1e-3;
        let qp: Vec<f64> = q
            .iter()
            .zip(&d.joint_deflection_rad)
            .map(|(a, b)| a + eps * b)
            .collect();
        let tool_p = fk::fk_tool(&m, &qp).unwrap();
        let moved = tool_p * (tool.inverse() * point);
        let fd = (moved - point) / eps;
        let err = (fd - d.application_displacement_m).norm();
        assert!(
            err < 1e-3 * d.application_displacement_m.norm() + 1e-12,
            "fd {fd} vs {}",
            d.application_displacement_m
        );
        let rot = (tool_p.rotation * tool.rotation.inverse()).scaled_axis() / eps;
        assert!((rot - d.rotation_rad).norm() < 1e-3 * d.rotation_rad.norm());
    }
}

proptest::proptest! {
    #[test]
    fn displacement_lies_in_the_half_space_of_the_force(
        q in proptest::collection::vec(-1.5f64..1.5, 6),
        f in proptest::array::uniform3(-100.0f64..100.0),
        offset in proptest::array::uniform3(-0.1f64..0.1),
    ) {
        let m = viper();
        let point = tool_point(&m, &q) + Vector3::from(offset);
        let force = Vector3::from(f);
        let jac = fk::jacobian(&m, &q).unwrap();
        let params = ComplianceParams { compliant_joints: vec![1, 2, 3, 4, 5], ..Default::default() };
        match deflection(&jac, &tool_point(&m, &q), &viper_s650_table_13_stiffness(), &Wrench::force_at(force, point), &params) {
            Ok(d) => proptest::prop_assert!(d.application_displacement_m.dot(&force) >= -1e-18),
            Err(ComplianceError::Singular { .. }) => {}
            Err(e) => proptest::prop_assert!(false, "{}", e),
        }
    }
}

#[test]
fn singular_configuration_is_refused_with_its_condition_number() {
    let m = viper();
    // Wrist singularity: q5 = 0 aligns joints 4 and 6.
    let mut q = q_a();
    q[4] = 0.0;
    let jac = fk::jacobian(&m, &q).unwrap();
    let err = deflection(
        &jac,
        &tool_point(&m, &q),
        &viper_s650_table_13_stiffness(),
        &Wrench::force_at(Vector3::x(), tool_point(&m, &q)),
        &ComplianceParams::default(),
    );
    match err {
        Err(ComplianceError::Singular { condition, limit }) => assert!(condition > limit),
        other => panic!("expected a singular-configuration error, got {other:?}"),
    }
}

#[test]
fn task_compliance_row_and_tool_angle_scores() {
    let m = viper();
    let q: Vec<f64> = [10.0f64, -50.0, 140.0, 5.0, 40.0, 0.0]
        .iter()
        .map(|d| d.to_radians())
        .collect();
    let task = ComplianceTask {
        task_id: TaskId("t7".into()),
        theta_rad: 0.0,
        joints_rad: q.clone(),
        force_n: 25.0,
        equivalent_radius_m: 0.049,
        contact_dir_tool: default_contact_dir(),
        spin: Spin::PositiveZ,
        surface_normal_tool: default_normal(),
    };
    let row = task_compliance(
        &m,
        &task,
        &viper_s650_table_13_stiffness(),
        &ComplianceParams::default(),
    )
    .unwrap();
    assert_eq!(row.task_id.0, "t7");
    assert_eq!(row.axis_kind, "screw");
    // Bounded by the joints' own compliance: each joint moves the contact
    // point by at most |F| r_j^2 / k_j, r_j its distance from joint j's axis.
    let world_from_tool = fk::fk_tool(&m, &q).unwrap();
    let p_contact = world_from_tool * Point3::new(0.049, 0.0, 0.0);
    let bound: f64 = (0..3)
        .map(|j| {
            let (o, a) = joint_axis(&m, &q, j);
            let r = (p_contact - o).cross(&a).norm();
            25.0 * r * r / viper_s650_table_13_stiffness().stiffness_n_m_per_rad[j]
        })
        .sum();
    assert!(
        row.deflection_m > 0.0 && row.deflection_m <= bound,
        "{} vs bound {bound}",
        row.deflection_m
    );
    assert!(row.normal_deflection_m.abs() <= row.deflection_m);
    // Joint 6 has no identified stiffness: selecting it is an error naming it.
    let all = ComplianceParams {
        compliant_joints: vec![6],
        ..Default::default()
    };
    let err = task_compliance(&m, &task, &viper_s650_table_13_stiffness(), &all).unwrap_err();
    assert!(err.to_string().contains("compliant joint 6"), "{err}");
    let bad = ComplianceTask {
        joints_rad: vec![0.0; 5],
        ..task.clone()
    };
    assert!(matches!(
        task_compliance(&m, &bad, &viper_s650_table_13_stiffness(), &ComplianceParams::default()),
        Err(RobotComplianceError::Model(ModelError::JointCount { .. }))
    ));
    // Scores over the redundant angle: the same wrench, different arms.
    let world_from_task = fk::fk_tool(&m, &q).unwrap();
    let wrench = deburr_wrench(&world_from_task, 25.0, 0.049, &Vector3::x(), Spin::PositiveZ).unwrap();
    let normal = Unit::new_normalize(world_from_task.rotation * -Vector3::z());
    let thetas: Vec<f64> = (0..12).map(|k| (k as f64 * 30.0).to_radians()).collect();
    let scores = score_tool_angles(
        &m,
        &world_from_task,
        &thetas,
        &viper_s650_table_13_stiffness(),
        &wrench,
        &normal,
        &ComplianceParams::default(),
    );
    assert!(scores.len() >= 12);
    let normals: Vec<f64> = scores
        .iter()
        .filter_map(|(_, s)| s.normal_deflection_m.as_ref().ok().copied())
        .collect();
    let (lo, hi) = normals
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x.abs()), b.max(x.abs())));
    assert!(
        hi > 1.5 * lo,
        "the tool angle changes the normal deflection: {lo} .. {hi}"
    );
    // At theta = 0 the IK solution that matches q reproduces the task row.
    let same = scores
        .iter()
        .find(|(c, _)| c.theta_rad == 0.0 && c.joints_rad.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-6))
        .expect("IK finds the original configuration");
    let n0 = *same.1.normal_deflection_m.as_ref().unwrap();
    assert!((n0 - row.normal_deflection_m).abs() < 1e-9 * row.deflection_m.max(1e-12));
}
