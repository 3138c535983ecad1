//! The JSON shapes the `spindle robot` CLI prints (issue 3): `{"pose": [[4 rows]]}`
//! in metres and `{"solutions": [{"joints_deg": [...], "branch": "..."}]}`.

use spindle_geometry::report::{PoseReport, SolutionsReport};
use spindle_geometry::{fk, ik, RobotModel};

#[test]
fn cli_json_shapes() {
    let m = RobotModel::shipped("viper_s650").unwrap();
    let q = [0.1, -1.0, 2.0, 0.2, 0.6, 0.3];
    let pose = fk::fk_tool(&m, &q).unwrap();
    let p = serde_json::to_value(PoseReport::new(&pose)).unwrap();
    let rows = p["pose"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[3], serde_json::json!([0.0, 0.0, 0.0, 1.0]));
    assert!((rows[0][3].as_f64().unwrap() - pose.translation.x).abs() < 1e-15);
    let sols = ik::solve(&m, &pose).unwrap();
    let s = serde_json::to_value(SolutionsReport::new(&sols)).unwrap();
    let list = s["solutions"].as_array().unwrap();
    assert_eq!(list.len(), sols.len());
    for entry in list {
        assert_eq!(entry["joints_deg"].as_array().unwrap().len(), 6);
        let branch = entry["branch"].as_str().unwrap();
        assert!(branch.starts_with("front/") || branch.starts_with("back/"), "{branch}");
    }
    let own = ik::branch_of(&m, &q).unwrap().to_string();
    assert!(list.iter().any(|e| e["branch"] == own.as_str()));
}
