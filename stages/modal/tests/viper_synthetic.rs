//! Thesis 5.2 / Table 13 on synthetic hammer tests of the Viper s650: every
//! mode found with no hint of where it is, within the tolerances.

use spindle_modal::frf::{compute_frfs, FrfParams};
use spindle_modal::identify::{identify, ModalFitParams};
use spindle_modal::lscf::SelectedPole;
use spindle_modal::synth::{synthesize, DoubleHit, HammerTestSpec, VIPER_FREQ_HZ, VIPER_ZETA};

fn check(modes: &[SelectedPole], freq_tol: f64, zeta_tol: f64) {
    for m in modes {
        println!(
            "f = {:9.4} Hz  zeta = {:.5}  stability = {:.2}",
            m.freq_hz, m.zeta, m.stability
        );
    }
    assert_eq!(
        modes.len(),
        VIPER_FREQ_HZ.len(),
        "exactly the five modes, no spurious ones"
    );
    for ((m, f), z) in modes.iter().zip(VIPER_FREQ_HZ).zip(VIPER_ZETA) {
        let ef = (m.freq_hz - f).abs() / f;
        let ez = (m.zeta - z).abs() / z;
        println!(
            "{f} Hz: freq error {:.4} %, damping error {:.3} %",
            100.0 * ef,
            100.0 * ez
        );
        assert!(ef <= freq_tol, "{f} Hz found at {} Hz", m.freq_hz);
        assert!(ez <= zeta_tol, "{f} Hz: zeta {} vs {z}", m.zeta);
    }
}

#[test]
fn table_13_viper_40db_no_hints() {
    for seed in [1u64, 2, 3] {
        let rec = synthesize(&HammerTestSpec::viper_default(seed), seed);
        let frfs = compute_frfs(&rec, &FrfParams::default()).unwrap();
        let fit = identify(&frfs.frfs, &ModalFitParams::default()).unwrap();
        println!("seed {seed}: band {:?}", fit.band_hz);
        check(&fit.modes, 0.001, 0.02);
    }
}

#[test]
fn table_13_viper_20db_double_hits() {
    for seed in [4u64, 5] {
        let mut spec = HammerTestSpec::viper_default(seed);
        spec.snr_db = Some(20.0);
        spec.n_blows = 4;
        spec.double_hit = Some(DoubleHit {
            blows: vec![2],
            delay_s: 0.012,
            ratio: 0.4,
        });
        let rec = synthesize(&spec, seed);
        let res = compute_frfs(&rec, &FrfParams::default()).unwrap();
        let rejected: Vec<_> = res
            .blows
            .iter()
            .filter(|b| b.rejection.is_some())
            .map(|b| b.blow)
            .collect();
        assert_eq!(rejected, vec![2], "the double-hit blow is rejected and only it");
        let fit = identify(&res.frfs, &ModalFitParams::default()).unwrap();
        println!("seed {seed}: band {:?}", fit.band_hz);
        check(&fit.modes, 0.002, 0.10);
    }
}

/// Many seeds at both noise levels; run with
/// `cargo test -p spindle-modal --release --test viper_synthetic -- --ignored --nocapture`.
#[test]
#[ignore = "stress: 2 x 40 synthetic tests, about a minute"]
fn table_13_viper_many_seeds() {
    let mut worst = [(0.0f64, 0.0f64); 2];
    for seed in 100..140u64 {
        for (case, snr) in [(0usize, 40.0), (1, 20.0)] {
            let mut spec = HammerTestSpec::viper_default(seed);
            spec.snr_db = Some(snr);
            if case == 1 {
                spec.n_blows = 4;
                spec.double_hit = Some(DoubleHit {
                    blows: vec![1 + (seed as usize % 4)],
                    delay_s: 0.008 + 0.001 * (seed % 8) as f64,
                    ratio: 0.3,
                });
            }
            let res = compute_frfs(&synthesize(&spec, seed), &FrfParams::default()).unwrap();
            let fit = identify(&res.frfs, &ModalFitParams::default()).unwrap();
            assert_eq!(fit.modes.len(), 5, "seed {seed}, {snr} dB: {:?}", fit.modes);
            for ((m, f), z) in fit.modes.iter().zip(VIPER_FREQ_HZ).zip(VIPER_ZETA) {
                worst[case].0 = worst[case].0.max((m.freq_hz - f).abs() / f);
                worst[case].1 = worst[case].1.max((m.zeta - z).abs() / z);
            }
        }
    }
    println!(
        "worst over 40 seeds: 40 dB {:.4} % / {:.2} %, 20 dB + double hit {:.4} % / {:.2} %",
        100.0 * worst[0].0,
        100.0 * worst[0].1,
        100.0 * worst[1].0,
        100.0 * worst[1].1
    );
    assert!(worst[0].0 <= 0.001 && worst[0].1 <= 0.02);
    assert!(worst[1].0 <= 0.002 && worst[1].1 <= 0.10);
}
