//! Criterion benches of the mechanics stages' hot paths:
//! `cargo bench -p spindle-mechanics --bench mechanics`.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Point3, Vector3};
use spindle_geometry::{fk, RobotModel};
use spindle_mechanics::compliance::{deflection, ComplianceParams, Wrench};
use spindle_mechanics::deburr::{deburr_force, Burr, DeburrParams};
use spindle_mechanics::planar::ArmParams;
use spindle_mechanics::response::{nonlinear_response, LinearModel, SweepParams};
use spindle_mechanics::robot::viper_s650_table_13_stiffness;
use spindle_mechanics::underactuated::natural_frequency_curve;
use spindle_mechanics::TaskId;

fn benches(c: &mut Criterion) {
    let burr = Burr {
        task_id: TaskId("t1".into()),
        width_mm: 2.0,
        height_mm: 1.5,
        wheel_radius_mm: 50.0,
        feed_speed_mm_s: 10.0,
        specific_energy_ws_mm3: None,
        spindle_speed_rad_s: None,
    };
    let params = DeburrParams::default();
    c.bench_function("deburr_force", |b| {
        b.iter(|| deburr_force(std::hint::black_box(&burr), &params))
    });

    let viper = RobotModel::shipped("viper_s650").unwrap();
    let q: Vec<f64> = [10.0f64, -50.0, 140.0, 5.0, 40.0, 0.0]
        .iter()
        .map(|d| d.to_radians())
        .collect();
    let stiffness = viper_s650_table_13_stiffness();
    let cp = ComplianceParams::default();
    c.bench_function("viper_jacobian_and_deflection", |b| {
        b.iter(|| {
            let jac = fk::jacobian(&viper, &q).unwrap();
            let tool = fk::fk_tool(&viper, &q).unwrap();
            let p = Point3::from(tool.translation.vector);
            deflection(
                &jac,
                &p,
                &stiffness,
                &Wrench::force_at(Vector3::new(20.0, -5.0, 40.0), p),
                &cp,
            )
            .unwrap()
        })
    });

    let arm = ArmParams::default();
    let q2: Vec<f64> = (0..73).map(|i| (-180.0 + 5.0 * i as f64).to_radians()).collect();
    c.bench_function("figure_75_curve_73_points", |b| {
        b.iter(|| natural_frequency_curve(&arm, &q2).unwrap())
    });

    let ua = arm.underactuated().unwrap();
    let sweep = SweepParams::default();
    let q0 = [0.0; 3];
    let model = LinearModel::new(&ua, &q0, &sweep).unwrap();
    let mut group = c.benchmark_group("forced_response");
    group.sample_size(10);
    group.bench_function("underactuated_ode_12hz", |b| {
        b.iter(|| nonlinear_response(&ua, &q0, &model, 12.0, &sweep).unwrap())
    });
    group.finish();
}

criterion_group!(mechanics, benches);
criterion_main!(mechanics);
