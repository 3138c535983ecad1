//! The measured roving-hammer beam (`shared/datasets/modal/modelab_beam`):
//! SignalCalc text FRFs (CRLF, Latin-1 header) identified with no hint of
//! where the modes are, against the dataset README's reference values.

use std::io::Read;

use spindle_modal::frf_text::{frf_data_from_text, parse_frf_text};
use spindle_modal::identify::{identify, ModalFitParams};
use spindle_modal::lsfd::mac_real;
use spindle_modal::{Axis, ChannelId, FrfKind};

const DATA: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/datasets/modal/modelab_beam"
);
/// Reference frequencies of the README (sdypy-EMA LSCF + LSFD), Hz.
const REF_FREQ_HZ: [f64; 4] = [111.993, 306.852, 596.367, 974.179];
/// Reference damping ratios of the README (resolution-limited, +-50 %).
const REF_ZETA: [f64; 4] = [1.4e-4, 1.2e-4, 1.0e-4, 1.2e-4];
/// Reference real shapes at hammer points 1..9 of the README.
const REF_SHAPES: [[f64; 9]; 4] = [
    [1.00, 0.24, -0.33, -0.61, -0.91, -0.75, -0.35, 0.20, 0.96],
    [-0.66, 0.51, 1.00, 0.68, 0.06, -0.77, -0.97, -0.55, 0.60],
    [0.29, -0.84, -0.68, 0.19, 1.00, 0.35, -0.66, -0.86, 0.24],
    [-0.02, 0.96, -0.06, -0.86, -0.12, 1.00, 0.10, -0.96, -0.06],
];

fn gunzip(path: &str) -> Option<Vec<u8>> {
    let file = std::fs::File::open(path).ok()?;
    let mut out = Vec::new();
    flate2::read::GzDecoder::new(file).read_to_end(&mut out).ok()?;
    Some(out)
}

fn band_from_setup() -> Option<(f64, f64)> {
    let setup = std::fs::read_to_string(format!("{DATA}/setup.csv")).ok()?;
    let value = |key: &str| {
        setup
            .lines()
            .find(|l| l.starts_with(key))
            .and_then(|l| l.split(',').nth(1))
            .and_then(|v| v.parse::<f64>().ok())
    };
    Some((value("fMin")?, value("fMax")?))
}

#[test]
fn section_5_2_measured_beam_matches_reference() {
    if spindle_test_support::shared_dataset("modal/modelab_beam").is_none() {
        return;
    }
    let band = band_from_setup().expect("the beam's setup.csv gives fMin and fMax");
    let mut frfs = Vec::new();
    for k in 1..=9 {
        let bytes = gunzip(&format!("{DATA}/ASCII0000{k}/Hxysv0000{k}.txt.gz")).expect("beam FRF file readable");
        let t = parse_frf_text(&bytes).expect("SignalCalc export parses");
        assert_eq!(t.header.len(), 7, "non-blank header lines");
        assert_eq!(t.freq_hz.len(), 51_201);
        assert_eq!(t.kind, Some(FrfKind::Accelerance), "units (m/s²)(N) in Latin-1");
        frfs.push((
            ChannelId::new("acc", Axis::X),
            ChannelId::new(format!("h{k}"), Axis::X),
            t,
        ));
    }
    let data = frf_data_from_text(frfs, None).unwrap();
    let params = ModalFitParams {
        band_hz: Some(band),
        ..ModalFitParams::default()
    };
    let t0 = std::time::Instant::now();
    let fit = identify(&data, &params).unwrap();
    println!("identified in {:.2} s, band {band:?}", t0.elapsed().as_secs_f64());
    for m in &fit.modes {
        println!(
            "f = {:10.4} Hz  zeta = {:.3e}  stability {:.2} ({} orders)",
            m.freq_hz, m.zeta, m.stability, m.n_stable
        );
    }
    assert_eq!(fit.modes.len(), 4, "four beam modes in 65-1000 Hz, no spurious ones");
    for (r, m) in fit.modes.iter().enumerate() {
        assert!(
            (m.freq_hz - REF_FREQ_HZ[r]).abs() <= 0.1,
            "mode {} at {} Hz vs {}",
            r + 1,
            m.freq_hz,
            REF_FREQ_HZ[r]
        );
        assert!(
            m.zeta > 0.5 * REF_ZETA[r] && m.zeta < 1.5 * REF_ZETA[r],
            "mode {} zeta {} vs {}",
            r + 1,
            m.zeta,
            REF_ZETA[r]
        );
        let shape = fit.lsfd.real_shape(r);
        let mac = mac_real(&shape, &REF_SHAPES[r]);
        println!("mode {}: MAC with the reference shape {mac:.4}", r + 1);
        assert!(mac > 0.95, "mode {} shape MAC {mac}", r + 1);
    }
}
