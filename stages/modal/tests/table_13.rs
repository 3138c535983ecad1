//! Thesis 5.2.2, Table 13: k = (2 pi f)^2 I from the printed frequencies and
//! inertias, with the rounding note of seed-cases.md, and end to end from a
//! synthetic hammer test of the Viper s650.

use spindle_modal::frf::{compute_frfs, FrfParams};
use spindle_modal::identify::{identify, ModalFitParams};
use spindle_modal::stiffness::{
    implied_inertia_kg_m2, joint_stiffness, joint_stiffness_n_m_per_rad, JointSpec, TABLE_13,
};
use spindle_modal::synth::{synthesize, HammerTestSpec};

/// k from the printed f and I (seed-cases.md), N m/rad.
const K_FROM_PRINTED: [f64; 5] = [13277.0, 9781.0, 10146.0, 1689.0, 306.0];
/// Deviation of those from the printed k, percent (seed-cases.md).
const DEVIATION_PERCENT: [f64; 5] = [2.8, 0.4, -0.9, -1.0, -9.0];
/// Inertias implied by the printed k, kg m^2 (seed-cases.md).
const IMPLIED_I: [f64; 5] = [1.935, 0.805, 0.231, 0.0051, 0.0011];

#[test]
fn table_13_joint_stiffness() {
    for (i, row) in TABLE_13.iter().enumerate() {
        let k = joint_stiffness_n_m_per_rad(row.freq_hz, row.inertia_kg_m2);
        assert!((k - K_FROM_PRINTED[i]).abs() <= 1.0, "joint {}: {k}", row.joint);
        let dev = 100.0 * (k - row.stiffness_n_m_per_rad) / row.stiffness_n_m_per_rad;
        assert!(
            (dev - DEVIATION_PERCENT[i]).abs() <= 0.1,
            "joint {}: {dev} %",
            row.joint
        );
        let inertia = implied_inertia_kg_m2(row.freq_hz, row.stiffness_n_m_per_rad);
        let digits = if IMPLIED_I[i] < 0.01 { 5e-5 } else { 5e-4 };
        assert!(
            (inertia - IMPLIED_I[i]).abs() <= digits,
            "joint {}: I = {inertia}",
            row.joint
        );
    }
}

#[test]
fn table_13_from_synthetic_hammer_test() {
    let rec = synthesize(&HammerTestSpec::viper_default(11), 11);
    let frfs = compute_frfs(&rec, &FrfParams::default()).unwrap();
    let fit = identify(&frfs.frfs, &ModalFitParams::default()).unwrap();
    // Modes in frequency order 13, 17.5, 33.5, 88, 92.5 Hz belong to joints 1, 2, 3, 5, 4.
    let mode_of_joint = [1, 2, 3, 5, 4];
    let joints: Vec<JointSpec> = TABLE_13
        .iter()
        .zip(mode_of_joint)
        .map(|(row, mode)| JointSpec {
            joint: row.joint,
            inertia_kg_m2: implied_inertia_kg_m2(row.freq_hz, row.stiffness_n_m_per_rad),
            mode,
        })
        .collect();
    let rows = joint_stiffness(&fit.modes, &joints);
    assert_eq!(rows.len(), 5);
    for (row, table) in rows.iter().zip(TABLE_13) {
        let rel = (row.stiffness_n_m_per_rad - table.stiffness_n_m_per_rad) / table.stiffness_n_m_per_rad;
        println!(
            "joint {}: f {:.3} Hz, k {:.0} N m/rad (table {:.0}), {:+.3} %",
            row.joint,
            row.freq_hz,
            row.stiffness_n_m_per_rad,
            table.stiffness_n_m_per_rad,
            100.0 * rel
        );
        assert!(rel.abs() <= 0.003, "joint {}", row.joint);
        assert!((row.compliance_rad_per_n_m * row.stiffness_n_m_per_rad - 1.0).abs() < 1e-12);
    }
}
