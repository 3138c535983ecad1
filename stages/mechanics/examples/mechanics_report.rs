//! Prints the mechanics stages' key figures for bench/mechanics/RESULTS.md,
//! or one SVG figure on stdout:
//! `cargo run -p spindle-mechanics --release --example mechanics_report [FIGURE]`
//! with FIGURE one of fig63 fig64 fig65 fig66 fig67 fig68 fig69 fig71 fig72
//! fig73 fig74 fig75 fig76a fig76b fig77a fig77b.

use nalgebra::Vector3;
use spindle_geometry::{fk, RobotModel};
use spindle_mechanics::compliance::{ComplianceParams, Wrench};
use spindle_mechanics::plots;
use spindle_mechanics::robot::{mozzi_scene, score_tool_angles, viper_s650_table_13_stiffness};
use spindle_mechanics::tasks::{deburr_wrench, Spin};
use spindle_mechanics::underactuated::{natural_frequencies_hz, passive_mode_estimate_hz, run, UnderactuatedParams};
use spindle_mechanics::ArmSystem;

/// Configurations A and B of 5.3.2 on the Viper (the thesis prints no joint
/// values): the same joints, B's grinding equipment puts the force 0.12 m
/// off the arm plane.
fn mozzi(figure: &str) -> String {
    let model = RobotModel::shipped("viper_s650").expect("shipped model");
    let q: Vec<f64> = [0.0f64, -60.0, 150.0, 0.0, 40.0, 0.0]
        .iter()
        .map(|d| d.to_radians())
        .collect();
    let tool = fk::fk_tool(&model, &q).expect("valid joints");
    let a = nalgebra::Point3::from(tool.translation.vector);
    let b = a + Vector3::new(0.0, 0.12, 0.0);
    let (force, point, title) = match figure {
        "fig63" => (Vector3::new(-60.0, 0.0, 0.0), a, "Figure 63: A, F along x0"),
        "fig64" => (Vector3::new(0.0, 60.0, 0.0), a, "Figure 64: A, F along y0"),
        "fig65" => (Vector3::new(0.0, 0.0, 60.0), a, "Figure 65: A, F along z0"),
        "fig66" => (Vector3::new(-60.0, 0.0, 0.0), b, "Figure 66: B, F along x0"),
        "fig67" => (Vector3::new(0.0, 60.0, 0.0), b, "Figure 67: B, F along y0"),
        "fig68" => (Vector3::new(0.0, 0.0, 60.0), b, "Figure 68: B, F along z0"),
        _ => (Vector3::new(0.0, 15.0, -60.0), a, "Figure 69: A, F in a y0-z0 plane"),
    };
    let scene = mozzi_scene(
        &model,
        &q,
        &viper_s650_table_13_stiffness(),
        &Wrench::force_at(force, point),
        &ComplianceParams::default(),
    )
    .expect("configuration A is regular");
    plots::mozzi_svg(&scene, title).expect("plot draws")
}

/// Normal deflection over the redundant angle for one deburring task on the
/// Viper: 25 N at R_eq = 49 mm, task frame = the tool pose at
/// q = (10, -50, 140, 5, 40, 0) deg, theta every 10 deg, every IK solution.
fn tool_angles() {
    let model = RobotModel::shipped("viper_s650").expect("shipped model");
    let q: Vec<f64> = [10.0f64, -50.0, 140.0, 5.0, 40.0, 0.0]
        .iter()
        .map(|d| d.to_radians())
        .collect();
    let world_from_task = fk::fk_tool(&model, &q).expect("valid joints");
    let wrench = deburr_wrench(&world_from_task, 25.0, 0.049, &Vector3::x(), Spin::PositiveZ).expect("valid load");
    let normal = nalgebra::Unit::new_normalize(world_from_task.rotation * -Vector3::z());
    let thetas: Vec<f64> = (0..36).map(|k| (k as f64 * 10.0).to_radians()).collect();
    let scores = score_tool_angles(
        &model,
        &world_from_task,
        &thetas,
        &viper_s650_table_13_stiffness(),
        &wrench,
        &normal,
        &ComplianceParams::default(),
    );
    let ok: Vec<(f64, f64)> = scores
        .iter()
        .filter_map(|(c, s)| s.normal_deflection_m.as_ref().ok().map(|d| (c.theta_rad, d.abs())))
        .collect();
    let refused = scores.len() - ok.len();
    let best = ok
        .iter()
        .copied()
        .fold((f64::NAN, f64::INFINITY), |m, x| if x.1 < m.1 { x } else { m });
    let worst = ok
        .iter()
        .copied()
        .fold((f64::NAN, 0.0), |m, x| if x.1 > m.1 { x } else { m });
    println!(
        "tool angles: {} configurations scored ({refused} refused as singular); |normal deflection| from {:.2} um (theta = {:.0} deg) to {:.2} um (theta = {:.0} deg)",
        scores.len(),
        best.1 * 1e6,
        best.0.to_degrees(),
        worst.1 * 1e6,
        worst.0.to_degrees()
    );
}

/// F, C and R_eq of a 2 mm wide burr under a 50 mm wheel at 10 mm/s with
/// the stage defaults (u = 20 W s/mm^3, 6000 rpm), for growing heights.
fn deburr_table() {
    use spindle_mechanics::deburr::{deburr_force, Burr, DeburrParams};
    for h in [0.5, 1.0, 5.0, 25.0, 45.0, 49.5] {
        let burr = Burr {
            task_id: spindle_mechanics::TaskId(format!("h{h}")),
            width_mm: 2.0,
            height_mm: h,
            wheel_radius_mm: 50.0,
            feed_speed_mm_s: 10.0,
            specific_energy_ws_mm3: None,
            spindle_speed_rad_s: None,
        };
        let r = deburr_force(&burr, &DeburrParams::default()).expect("valid burr");
        println!(
            "deburr h = {h} mm: F = {:.3} N, C = {:.4} N m, R_eq = {:.3} mm (R - h/2 = {:.3} mm)",
            r.force_n,
            r.torque_n_m,
            r.equivalent_radius_m * 1e3,
            50.0 - h / 2.0
        );
    }
}

fn main() {
    let figure = std::env::args().nth(1);
    let params = UnderactuatedParams::default();
    let ua = params.arm.underactuated().expect("Table 17 arm");
    let fa = params.arm.fully_actuated().expect("Table 17 arm");
    if let Some(f) = figure.as_deref() {
        if f.starts_with("fig6") {
            print!("{}", mozzi(f));
            return;
        }
    }
    let t0 = std::time::Instant::now();
    let out = run(&params).expect("default stage runs");
    let elapsed = t0.elapsed().as_secs_f64();
    let response = |sys, q2_deg: f64| {
        let arm = if sys == ArmSystem::Underactuated { &ua } else { &fa };
        let q2 = q2_deg.to_radians();
        plots::response_svg(&out.responses, sys, q2, &natural_frequencies_hz(arm, q2).unwrap()).unwrap()
    };
    match figure.as_deref() {
        Some("fig71") => return print!("{}", plots::trajectory_svg(&out.trajectories, 0.5).unwrap()),
        Some("fig72") => return print!("{}", plots::trajectory_svg(&out.trajectories, 2.0).unwrap()),
        Some("fig73") => return print!("{}", plots::trajectory_svg(&out.trajectories, 5.0).unwrap()),
        Some("fig74") => return print!("{}", plots::end_effector_paths_svg(&out.trajectories).unwrap()),
        Some("fig75") => return print!("{}", plots::natural_frequencies_svg(&out.natural_frequencies).unwrap()),
        Some("fig76a") => return print!("{}", response(ArmSystem::Underactuated, 0.0)),
        Some("fig76b") => return print!("{}", response(ArmSystem::FullyActuated, 0.0)),
        Some("fig77a") => return print!("{}", response(ArmSystem::Underactuated, 90.0)),
        Some("fig77b") => return print!("{}", response(ArmSystem::FullyActuated, 90.0)),
        Some(other) => panic!("unknown figure {other}"),
        None => {}
    }
    deburr_table();
    tool_angles();
    println!(
        "passive estimate sqrt(k3/I3): {:.4} Hz",
        passive_mode_estimate_hz(&params.arm).unwrap()
    );
    for q2_deg in [-180.0, -120.0, -90.0, -45.0, 0.0, 45.0, 90.0, 120.0, 180.0] {
        let q2 = f64::to_radians(q2_deg);
        let f_ua = natural_frequencies_hz(&ua, q2).unwrap();
        let f_fa = natural_frequencies_hz(&fa, q2).unwrap();
        println!("q2 = {q2_deg:6.1} deg: under-actuated {f_ua:.3?} Hz, fully actuated {f_fa:.3?} Hz");
    }
    println!("stage run: {elapsed:.2} s, {} response rows", out.responses.len());
    for &t_f in &params.ptp.t_f_s {
        let rows = out.trajectories.iter().filter(|r| r.t_f_s == t_f);
        let swing = rows
            .clone()
            .filter_map(|r| r.q3_rad)
            .fold(0.0f64, |m, q| m.max(q.abs()));
        let tau = |s: ArmSystem| {
            rows.clone()
                .filter(|r| r.system == s)
                .fold(0.0f64, |m, r| m.max(r.tau1_n_m.abs()).max(r.tau2_n_m.abs()))
        };
        println!(
            "T_f = {t_f} s: max |q3| = {:.2} deg, max |tau| under-actuated {:.1} N m, fully actuated {:.1} N m",
            swing.to_degrees(),
            tau(ArmSystem::Underactuated),
            tau(ArmSystem::FullyActuated)
        );
    }
    for r in &out.peak_reductions {
        println!(
            "q2 = {:.0} deg, active mode {}, {}: under-actuated {:.4e} at {:.2} Hz, fully actuated {:.4e} at {:.2} Hz, reduction {:.1} %",
            r.q2_rad.to_degrees(),
            r.active_mode,
            if r.joint == 0 { "end effector [m]".to_string() } else { format!("joint {} [rad]", r.joint) },
            r.peak_underactuated,
            r.freq_underactuated_hz,
            r.peak_fully_actuated,
            r.freq_fully_actuated_hz,
            100.0 * r.reduction
        );
    }
}
