//! Prints, as JSON, the values that `bench/mechanics/crosscheck.py`
//! recomputes with sympy, scipy, numpy and pinocchio:
//! `cargo run -p spindle-mechanics --release --example crosscheck_values`.
//! Reads the shared UR5e URDF when present (like the tests).

use nalgebra::{Point3, Vector3};
use serde_json::json;
use spindle_geometry::urdf::{load, UrdfOptions};
use spindle_geometry::{fk, RobotModel};
use spindle_mechanics::compliance::{deflection, ComplianceParams, ScrewAxis, Wrench};
use spindle_mechanics::inertial::{mass_matrix, predict_modes, urdf_inertials};
use spindle_mechanics::planar::ArmParams;
use spindle_mechanics::response::{linear_response, nonlinear_response, LinearModel, SweepParams};
use spindle_mechanics::robot::viper_s650_table_13_stiffness;
use spindle_mechanics::underactuated::natural_frequencies_hz;

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|r| m.row(r).iter().copied().collect()).collect()
}

fn main() {
    let p = ArmParams::default();
    let (ua, fa) = (p.underactuated().unwrap(), p.fully_actuated().unwrap());
    let (q, qd) = ([0.4, -0.9, 0.6], [0.8, -1.1, 0.5]);
    let sweep = SweepParams::default();
    let mut responses = Vec::new();
    for (name, arm, q0) in [
        ("underactuated", &ua, vec![0.0; 3]),
        ("fully_actuated", &fa, vec![0.0; 2]),
    ] {
        let model = LinearModel::new(arm, &q0, &sweep).unwrap();
        for f in [0.8, 4.0, 6.939, 12.0, 30.0] {
            let (ode, ode_ee) = nonlinear_response(arm, &q0, &model, f, &sweep).unwrap();
            let (lin, lin_ee) = linear_response(&model, f).unwrap();
            responses.push(
                json!({"system": name, "freq_hz": f, "ode": ode, "ode_ee": ode_ee, "linear": lin, "linear_ee": lin_ee}),
            );
        }
    }
    let viper = RobotModel::shipped("viper_s650").unwrap();
    let qv: Vec<f64> = [0.0f64, -60.0, 150.0, 0.0, 40.0, 0.0]
        .iter()
        .map(|d| d.to_radians())
        .collect();
    let tool = fk::fk_tool(&viper, &qv).unwrap();
    let tp = Point3::from(tool.translation.vector);
    let point = tp + Vector3::new(0.0, 0.12, 0.0);
    let d = deflection(
        &fk::jacobian(&viper, &qv).unwrap(),
        &tp,
        &viper_s650_table_13_stiffness(),
        &Wrench::force_at(Vector3::new(-60.0, 0.0, 0.0), point),
        &ComplianceParams::default(),
    )
    .unwrap();
    let axis = match d.axis {
        ScrewAxis::Screw {
            direction,
            point_m,
            translation_m,
            rotation_rad,
        } => {
            json!({"direction": [direction.x, direction.y, direction.z], "point": [point_m.x, point_m.y, point_m.z], "translation_m": translation_m, "rotation_rad": rotation_rad})
        }
        _ => json!(null),
    };
    let ur5e_path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/datasets/robots/ur5e/ur5e.urdf"
    );
    let ur5e = std::fs::read_to_string(ur5e_path).ok().map(|xml| {
        let dir = std::path::Path::new(ur5e_path).parent().unwrap().to_path_buf();
        let resolver = move |name: &str| std::fs::read(dir.join(name)).map_err(|e| e.to_string());
        let model = load(&xml, "ur5e.urdf", &resolver, &UrdfOptions::default())
            .unwrap()
            .model;
        let inertials = urdf_inertials(&xml).unwrap();
        let q = [0.3, -1.2, 1.5, -0.8, 1.1, 0.4];
        let k = [12913.0, 9738.0, 10240.0, 1706.0, 336.0, 300.0];
        let modes = predict_modes(&model, &q, &inertials, &k, &[1, 2, 3]).unwrap();
        json!({
            "q": q,
            "mass_matrix": rows(&mass_matrix(&model, &q, &inertials).unwrap()),
            "stiffness": &k[..3],
            "freq_hz_joints_1_3": modes.iter().map(|m| m.freq_hz).collect::<Vec<_>>(),
        })
    });
    let out = json!({
        "planar": {
            "q": q, "qd": qd,
            "M": rows(&ua.mass_matrix(&q)),
            "C": rows(&ua.coriolis(&q, &qd)),
            "G": ua.gravity(&q).iter().copied().collect::<Vec<_>>(),
            "freq_ua_q2_0": natural_frequencies_hz(&ua, 0.0).unwrap(),
            "freq_ua_q2_90": natural_frequencies_hz(&ua, 90f64.to_radians()).unwrap(),
            "freq_fa_q2_0": natural_frequencies_hz(&fa, 0.0).unwrap(),
            "freq_fa_q2_90": natural_frequencies_hz(&fa, 90f64.to_radians()).unwrap(),
        },
        "sweep": {"damping_ratio": sweep.damping_ratio, "force_angle_deg": sweep.force_angle_deg, "settle_s": sweep.settle_s, "window_periods": sweep.window_periods},
        "responses": responses,
        "viper_fig66": {
            "q_rad": qv, "force_n": [-60.0, 0.0, 0.0], "point_m": [point.x, point.y, point.z],
            "stiffness": [12913.0, 9738.0, 10240.0],
            "application_displacement_m": [d.application_displacement_m.x, d.application_displacement_m.y, d.application_displacement_m.z],
            "rotation_rad": [d.rotation_rad.x, d.rotation_rad.y, d.rotation_rad.z],
            "axis": axis,
        },
        "ur5e": ur5e,
    });
    println!("{}", serde_json::to_string_pretty(&out).unwrap());
}
