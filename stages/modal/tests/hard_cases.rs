//! Issue 13's identification targets on our own generator's hard structure
//! (`synth::hard_model`): a mode weak in most channels and 25 % weaker at
//! the hammer, three modes within 7 % with 1-2 % damping on 0.5 Hz lines,
//! over many seeds with no hint of where the modes are. At 40 dB every
//! mode within 0.1 % in frequency and 2 % in damping; at 20-30 dB or with a
//! double hit within 0.2 % and 10 %; never a spurious mode.

use spindle_modal::frf::{compute_frfs, FrfParams};
use spindle_modal::identify::{identify, ModalFitParams};
use spindle_modal::synth::{synthesize, DoubleHit, HammerTestSpec};

/// Worst relative frequency and damping errors of one test, or why it failed.
fn errors(spec: &HammerTestSpec, seed: u64) -> Result<(f64, f64), String> {
    let res = compute_frfs(&synthesize(spec, seed), &FrfParams::default()).map_err(|e| e.to_string())?;
    let fit = identify(&res.frfs, &ModalFitParams::default()).map_err(|e| e.to_string())?;
    let truth = &spec.model.modes;
    let found: Vec<(f64, f64)> = fit.modes.iter().map(|m| (m.freq_hz, m.zeta)).collect();
    if found.len() != truth.len() {
        return Err(format!(
            "{} modes instead of {}: {found:?} vs {:?}",
            found.len(),
            truth.len(),
            truth.iter().map(|m| (m.freq_hz, m.zeta)).collect::<Vec<_>>()
        ));
    }
    let mut worst = (0.0f64, 0.0f64);
    for ((f, z), t) in found.iter().zip(truth) {
        worst.0 = worst.0.max((f - t.freq_hz).abs() / t.freq_hz);
        worst.1 = worst.1.max((z - t.zeta).abs() / t.zeta);
    }
    Ok(worst)
}

/// Runs `seeds` at `snr_db` (with a double hit in blow 2 of 4 when asked) and checks the tolerances.
fn sweep(seeds: std::ops::Range<u64>, snr_db: f64, double_hit: bool, freq_tol: f64, zeta_tol: f64) {
    let mut failures = Vec::new();
    let mut worst = (0.0f64, 0.0f64);
    for seed in seeds.clone() {
        let mut spec = HammerTestSpec::hard(seed, snr_db);
        if double_hit {
            spec.n_blows = 4;
            spec.double_hit = Some(DoubleHit {
                blows: vec![2],
                delay_s: 0.008 + 0.001 * (seed % 6) as f64,
                ratio: 0.35,
            });
        }
        match errors(&spec, seed) {
            Ok((ef, ez)) => {
                worst = (worst.0.max(ef), worst.1.max(ez));
                if ef > freq_tol || ez > zeta_tol {
                    failures.push(format!(
                        "seed {seed}: freq {:.4} %, damping {:.2} %",
                        100.0 * ef,
                        100.0 * ez
                    ));
                }
            }
            Err(e) => failures.push(format!("seed {seed}: {e}")),
        }
    }
    println!(
        "{snr_db} dB{}: seeds {seeds:?}, worst of the found {:.4} % / {:.2} %",
        if double_hit { " + double hit" } else { "" },
        100.0 * worst.0,
        100.0 * worst.1
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn hard_structure_40db_no_hints() {
    sweep(0..6, 40.0, false, 0.001, 0.02);
}

#[test]
fn hard_structure_30db_and_20db_double_hit() {
    sweep(10..14, 30.0, false, 0.002, 0.10);
    sweep(20..24, 20.0, true, 0.002, 0.10);
}

/// Many seeds at every noise level; run with
/// `cargo test --release -p spindle-modal --test hard_cases -- --ignored --nocapture`.
#[test]
#[ignore = "stress: 150 synthetic tests, a few minutes"]
fn hard_structure_many_seeds() {
    sweep(100..150, 40.0, false, 0.001, 0.02);
    sweep(200..250, 30.0, false, 0.002, 0.10);
    sweep(300..350, 20.0, true, 0.002, 0.10);
}
