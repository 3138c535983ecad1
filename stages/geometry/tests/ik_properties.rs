//! Property tests of the inverse kinematics (thesis 3.3.1 relies on them):
//! FK(IK(T)) = T for every returned branch, and every reachable random
//! configuration is among the IK solutions of its own pose.

use proptest::prelude::*;
use spindle_geometry::{fk, ik, RobotModel};

fn pose_close(a: &nalgebra::Isometry3<f64>, b: &nalgebra::Isometry3<f64>) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        a.rotation.angle_to(&b.rotation),
    )
}

fn config_strategy(model: &RobotModel) -> Vec<std::ops::RangeInclusive<f64>> {
    model.joints().iter().map(|j| j.limits[0]..=j.limits[1]).collect()
}

fn check_roundtrip(model: &RobotModel, q: &[f64]) -> Result<(), TestCaseError> {
    let target = fk::fk_tool(model, q).unwrap();
    // Skip configurations within 1e-3 of a wrist or shoulder singularity: the solution set is a continuum there.
    if q[4].sin().abs() < 1e-3 {
        return Ok(());
    }
    let sols = match ik::solve(model, &target) {
        Ok(s) => s,
        Err(u) => {
            return Err(TestCaseError::fail(format!(
                "pose of an in-limit configuration reported unreachable: {u:?}"
            )))
        }
    };
    for s in &sols {
        let got = fk::fk_tool(model, &s.joints).unwrap();
        let (ep, er) = pose_close(&got, &target);
        prop_assert!(ep < 1e-9 && er < 1e-9, "branch {:?}: error {ep} m {er} rad", s.branch);
        prop_assert!(model.within_limits(&s.joints, 1e-12));
    }
    let found = sols
        .iter()
        .any(|s| s.joints.iter().zip(q).all(|(a, b)| (a - b).abs() < 1e-6));
    prop_assert!(found, "configuration {q:?} not among {} solutions", sols.len());
    let own = ik::branch_of(model, q).unwrap();
    prop_assert!(sols.iter().any(|s| s.branch == Some(own)));
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn section_3_3_1_viper_fk_of_ik_is_identity(q in config_strategy(&RobotModel::shipped("viper_s650").unwrap())) {
        let model = RobotModel::shipped("viper_s650").unwrap();
        check_roundtrip(&model, &q)?;
    }

    #[test]
    fn section_3_5_1_kuka_fk_of_ik_is_identity(q in config_strategy(&RobotModel::shipped("kuka_kr180_r2500").unwrap())) {
        let model = RobotModel::shipped("kuka_kr180_r2500").unwrap();
        check_roundtrip(&model, &q)?;
    }
}
