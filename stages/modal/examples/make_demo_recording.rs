//! Writes the demo recording of the modal stages: a synthetic hammer test of
//! the Viper s650 in configuration T1 (Table 13 modes, 1024 Hz, 2048
//! samples, 3 blows, 11 points x 3 axes, 40 dB SNR, seed 1) as
//! `datasets/modal/demo_viper_t1.csv` plus its sensor sidecar
//! `demo_viper_t1.toml`.
//!
//!     cargo run --release -p spindle-modal --example make_demo_recording [OUT_DIR]

use std::path::PathBuf;

use spindle_modal::csv::write_csv_recording;
use spindle_modal::synth::{synthesize, viper_sidecar, HammerTestSpec};

const SEED: u64 = 1;

fn main() -> std::io::Result<()> {
    let out = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../datasets/modal")));
    std::fs::create_dir_all(&out)?;
    let rec = synthesize(&HammerTestSpec::viper_default(SEED), SEED);
    let csv = out.join("demo_viper_t1.csv");
    let toml = out.join("demo_viper_t1.toml");
    // Written to temporary names and renamed, so a failure leaves nothing half-written.
    for (path, text) in [(&csv, write_csv_recording(&rec)), (&toml, viper_sidecar().to_toml())] {
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, text)?;
        std::fs::rename(&tmp, path)?;
    }
    println!(
        "wrote {} ({} bytes) and {}",
        csv.display(),
        std::fs::metadata(&csv)?.len(),
        toml.display()
    );
    Ok(())
}
