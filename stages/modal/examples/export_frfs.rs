//! Exports FRFs and this crate's hint-free identification for the sdypy-EMA
//! cross-check (`bench/modal/compare_sdypy.py`): the synthetic Viper s650 at
//! 40 dB (seed 1) and at 20 dB with a double hit (seed 4), and the measured
//! beam of `shared/datasets/modal/modelab_beam` when present. Per case:
//! `<case>_frf.csv` (freq_hz, re_<ch>, im_<ch>, ...) on the fitted band and
//! `<case>_spindle.csv` (mode, freq_hz, zeta, stability, seconds).
//!
//!     cargo run --release -p spindle-modal --example export_frfs -- OUT_DIR

use std::fmt::Write as _;
use std::io::Read;
use std::path::{Path, PathBuf};

use spindle_modal::frf::{compute_frfs, FrfData, FrfParams};
use spindle_modal::frf_text::{frf_data_from_text, parse_frf_text};
use spindle_modal::identify::{identify, ModalFitParams};
use spindle_modal::synth::{synthesize, DoubleHit, HammerTestSpec};
use spindle_modal::{Axis, ChannelId};

fn write_case(out: &Path, case: &str, frfs: &FrfData, params: &ModalFitParams) -> std::io::Result<()> {
    let t0 = std::time::Instant::now();
    let fit = identify(frfs, params).map_err(std::io::Error::other)?;
    let seconds = t0.elapsed().as_secs_f64();
    let (lo, hi) = fit.band_hz;
    let mut csv = String::from("freq_hz");
    for c in &frfs.channels {
        let _ = write!(csv, ",re_{0}_{1},im_{0}_{1}", c.response, c.reference);
    }
    csv.push('\n');
    for (k, f) in frfs.freq_hz.iter().enumerate().filter(|(_, &f)| f >= lo && f <= hi) {
        let _ = write!(csv, "{f}");
        for c in &frfs.channels {
            let _ = write!(csv, ",{:e},{:e}", c.h[k].re, c.h[k].im);
        }
        csv.push('\n');
    }
    std::fs::write(out.join(format!("{case}_frf.csv")), csv)?;
    let mut modes = String::from("mode,freq_hz,zeta,stability,seconds\n");
    for (i, m) in fit.modes.iter().enumerate() {
        let _ = writeln!(modes, "{},{},{},{},{seconds}", i + 1, m.freq_hz, m.zeta, m.stability);
    }
    std::fs::write(out.join(format!("{case}_spindle.csv")), modes)?;
    println!(
        "{case}: band {lo}..{hi} Hz, {} modes in {seconds:.3} s",
        fit.modes.len()
    );
    Ok(())
}

fn main() -> std::io::Result<()> {
    let out = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "target/modal_export".into()));
    std::fs::create_dir_all(&out)?;
    let params = ModalFitParams::default();
    let rec = synthesize(&HammerTestSpec::viper_default(1), 1);
    write_case(
        &out,
        "viper_40db",
        &compute_frfs(&rec, &FrfParams::default())
            .map_err(std::io::Error::other)?
            .frfs,
        &params,
    )?;
    let mut spec = HammerTestSpec::viper_default(4);
    spec.snr_db = Some(20.0);
    spec.n_blows = 4;
    spec.double_hit = Some(DoubleHit {
        blows: vec![2],
        delay_s: 0.012,
        ratio: 0.4,
    });
    write_case(
        &out,
        "viper_20db_double_hit",
        &compute_frfs(&synthesize(&spec, 4), &FrfParams::default())
            .map_err(std::io::Error::other)?
            .frfs,
        &params,
    )?;
    // Issue 13's hard structure: weak mode and three modes within 7 %, with its true modes.
    for (case, seed, snr, double) in [
        ("hard_40db", 1u64, 40.0, false),
        ("hard_30db", 2, 30.0, false),
        ("hard_20db_double_hit", 3, 20.0, true),
    ] {
        let mut spec = HammerTestSpec::hard(seed, snr);
        if double {
            spec.n_blows = 4;
            spec.double_hit = Some(DoubleHit {
                blows: vec![2],
                delay_s: 0.01,
                ratio: 0.35,
            });
        }
        let mut truth = String::from("mode,freq_hz,zeta\n");
        for (i, m) in spec.model.modes.iter().enumerate() {
            let _ = writeln!(truth, "{},{},{}", i + 1, m.freq_hz, m.zeta);
        }
        std::fs::write(out.join(format!("{case}_truth.csv")), truth)?;
        write_case(
            &out,
            case,
            &compute_frfs(&synthesize(&spec, seed), &FrfParams::default())
                .map_err(std::io::Error::other)?
                .frfs,
            &params,
        )?;
    }
    let beam = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/datasets/modal/modelab_beam");
    if beam.exists() {
        let mut frfs = Vec::new();
        for k in 1..=9 {
            let mut bytes = Vec::new();
            flate2::read::GzDecoder::new(std::fs::File::open(
                beam.join(format!("ASCII0000{k}/Hxysv0000{k}.txt.gz")),
            )?)
            .read_to_end(&mut bytes)?;
            frfs.push((
                ChannelId::new("acc", Axis::X),
                ChannelId::new(format!("h{k}"), Axis::X),
                parse_frf_text(&bytes).map_err(std::io::Error::other)?,
            ));
        }
        let data = frf_data_from_text(frfs, None).map_err(std::io::Error::other)?;
        write_case(
            &out,
            "beam",
            &data,
            &ModalFitParams {
                band_hz: Some((65.0, 1000.0)),
                ..params
            },
        )?;
    } else {
        println!("beam: {} not found, skipped", beam.display());
    }
    Ok(())
}
