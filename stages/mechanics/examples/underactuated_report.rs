//! Prints the under-actuated stage's key figures (natural frequencies,
//! passive swing, torques, peak reductions) for bench/mechanics/RESULTS.md:
//! `cargo run -p spindle-mechanics --release --example underactuated_report`.

use spindle_mechanics::underactuated::{
    natural_frequencies_hz, passive_mode_estimate_hz, run, UnderactuatedParams,
};
use spindle_mechanics::ArmSystem;

fn main() {
    let params = UnderactuatedParams::default();
    let ua = params.arm.underactuated().expect("Table 17 arm");
    let fa = params.arm.fully_actuated().expect("Table 17 arm");
    println!(
        "passive estimate sqrt(k3/I3): {:.4} Hz",
        passive_mode_estimate_hz(&params.arm).unwrap()
    );
    for q2_deg in [-180.0, -120.0, -90.0, -45.0, 0.0, 45.0, 90.0, 120.0, 180.0] {
        let q2 = f64::to_radians(q2_deg);
        let f_ua = natural_frequencies_hz(&ua, q2).unwrap();
        let f_fa = natural_frequencies_hz(&fa, q2).unwrap();
        println!(
            "q2 = {q2_deg:6.1} deg: under-actuated {f_ua:.3?} Hz, fully actuated {f_fa:.3?} Hz"
        );
    }
    let t0 = std::time::Instant::now();
    let out = run(&params).expect("default stage runs");
    println!(
        "stage run: {:.2} s, {} response rows",
        t0.elapsed().as_secs_f64(),
        out.responses.len()
    );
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
