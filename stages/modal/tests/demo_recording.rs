//! The committed demo recording (`datasets/modal/demo_viper_t1.csv` + sidecar)
//! parses and identifies to the Table 13 modes, as the demo pipeline will.

use spindle_modal::csv::parse_csv_recording;
use spindle_modal::frf::{compute_frfs, FrfParams};
use spindle_modal::identify::{identify, ModalFitParams};
use spindle_modal::sidecar::Sidecar;
use spindle_modal::synth::{VIPER_FREQ_HZ, VIPER_ZETA};

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../datasets/modal");

#[test]
fn table_13_demo_recording_identifies() {
    let (Ok(csv), Ok(toml)) = (
        std::fs::read_to_string(format!("{DIR}/demo_viper_t1.csv")),
        std::fs::read_to_string(format!("{DIR}/demo_viper_t1.toml")),
    ) else {
        println!("skipped: demo recording not found in {DIR}");
        return;
    };
    let sidecar = Sidecar::from_toml(&toml).unwrap();
    let rec = parse_csv_recording("demo_viper_t1", &csv, Some(&sidecar)).unwrap();
    assert_eq!(
        (rec.responses.len(), rec.blows.as_ref().map(Vec::len), rec.len()),
        (33, Some(3), 3 * 2048)
    );
    let fit = identify(
        &compute_frfs(&rec, &FrfParams::default()).unwrap().frfs,
        &ModalFitParams::default(),
    )
    .unwrap();
    assert_eq!(fit.modes.len(), 5);
    for ((m, f), z) in fit.modes.iter().zip(VIPER_FREQ_HZ).zip(VIPER_ZETA) {
        assert!(
            (m.freq_hz - f).abs() / f <= 1e-3 && (m.zeta - z).abs() / z <= 0.02,
            "{f} Hz: {m:?}"
        );
    }
}
