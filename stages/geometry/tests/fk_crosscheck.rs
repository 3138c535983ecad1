//! FK of every shipped robot against an independent numpy DH implementation
//! (`bench/geometry/fk_crosscheck.py`, fixture `bench/geometry/fk_fixture.json`):
//! 200 random in-limit configurations per robot, agreement to 1e-9 m.

use spindle_geometry::{fk, RobotModel, SHIPPED_MODELS};

#[test]
fn fk_matches_independent_numpy_dh() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../bench/geometry/fk_fixture.json");
    let text = std::fs::read_to_string(path).expect("fixture committed with the crate");
    let fixture: serde_json::Value = serde_json::from_str(&text).unwrap();
    for name in SHIPPED_MODELS {
        let model = RobotModel::shipped(name).unwrap();
        let entry = &fixture[name];
        let configs = entry["joints_rad"].as_array().unwrap();
        let poses = entry["world_from_tool"].as_array().unwrap();
        assert_eq!(configs.len(), 200, "{name}");
        let mut worst_m: f64 = 0.0;
        let mut worst_rot: f64 = 0.0;
        for (q, t) in configs.iter().zip(poses) {
            let q: Vec<f64> = q.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
            let got = fk::fk_tool(&model, &q).unwrap().to_homogeneous();
            for r in 0..4 {
                for c in 0..4 {
                    let want = t[r][c].as_f64().unwrap();
                    let err = (got[(r, c)] - want).abs();
                    if c == 3 {
                        worst_m = worst_m.max(err);
                    } else {
                        worst_rot = worst_rot.max(err);
                    }
                }
            }
        }
        println!("{name}: max position error {worst_m:.2e} m, max rotation-entry error {worst_rot:.2e}");
        assert!(worst_m < 1e-9 && worst_rot < 1e-9, "{name}");
    }
}
