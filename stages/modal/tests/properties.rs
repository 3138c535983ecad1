//! Invariants (proptest): FRF view conversions invert, MAC is a normalised
//! scale-invariant measure, the CSV, UFF 58 and text-FRF formats round-trip,
//! and pLSCF recovers any single exact mode.

use proptest::prelude::*;
use spindle_modal::clusters::{select_poles, SelectionParams};
use spindle_modal::csv::{parse_csv_recording, write_csv_recording};
use spindle_modal::frf::{FrfChannel, FrfData, FrfKind, C64};
use spindle_modal::frf_text::parse_frf_text;
use spindle_modal::lscf::{lscf, FrfMatrix, StabilityTolerances};
use spindle_modal::lsfd::mac;
use spindle_modal::recording::{Channel, Recording, ResponseChannel, SignalUnit};
use spindle_modal::synth::{ModalModel, ModeSpec};
use spindle_modal::uff::{self, UffDataset};
use spindle_modal::{Axis, ChannelId};

fn frf_data(h: Vec<C64>, df: f64) -> FrfData {
    FrfData {
        freq_hz: (0..h.len()).map(|k| (k + 1) as f64 * df).collect(),
        kind: FrfKind::Accelerance,
        channels: vec![FrfChannel {
            response: ChannelId::new("p1", Axis::X),
            reference: ChannelId::new("p2", Axis::Z),
            h,
            coherence: None,
        }],
        added_decay_per_s: 0.0,
        force_autospectrum: None,
    }
}

fn complex_vec(n: usize) -> impl Strategy<Value = Vec<C64>> {
    prop::collection::vec((-1e3f64..1e3, -1e3f64..1e3).prop_map(|(a, b)| C64::new(a, b)), n)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn frf_views_invert(h in complex_vec(16), df in 0.1f64..10.0) {
        let a = frf_data(h, df);
        for kind in [FrfKind::Receptance, FrfKind::Mobility] {
            let back = a.converted(kind).converted(FrfKind::Accelerance);
            for (x, y) in back.channels[0].h.iter().zip(&a.channels[0].h) {
                prop_assert!((x - y).norm() <= 1e-9 * (1.0 + y.norm()));
            }
        }
    }

    #[test]
    fn mac_is_normalised_and_scale_invariant(a in complex_vec(8), b in complex_vec(8), s in (0.1f64..10.0, -3.0f64..3.0)) {
        let m = mac(&a, &b);
        prop_assert!((-1e-12..=1.0 + 1e-12).contains(&m));
        let c = C64::from_polar(s.0, s.1);
        let scaled: Vec<C64> = a.iter().map(|v| v * c).collect();
        if a.iter().any(|v| v.norm() > 0.0) {
            prop_assert!((mac(&a, &scaled) - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn csv_round_trip(force in prop::collection::vec(-500f64..500.0, 8..40), gain in 0.1f64..10.0, fs in prop::sample::select(vec![256.0, 1024.0, 2048.0, 51200.0])) {
        prop_assume!(force.iter().any(|v| *v != 0.0));
        let n = force.len();
        let rec = Recording {
            name: "r".into(),
            sample_rate_hz: fs,
            force: Channel { name: "force_n".into(), unit: SignalUnit::Newton, sensitivity_mv_per_unit: None, samples: force.clone() },
            reference: ChannelId::new("ref", Axis::Z),
            responses: vec![ResponseChannel { id: ChannelId::new("tool_tip", Axis::Y), channel: Channel { name: "acc_tool_tip_y".into(), unit: SignalUnit::MetrePerSecond2, sensitivity_mv_per_unit: None, samples: force.iter().map(|v| v * gain).collect() } }],
            blows: Some(vec![0..n / 2, n / 2..n]),
            timing: None,
        };
        let back = parse_csv_recording("r", &write_csv_recording(&rec), None).unwrap();
        prop_assert_eq!(&back.blows, &rec.blows);
        prop_assert!((back.sample_rate_hz - fs).abs() <= 1e-6 * fs);
        prop_assert_eq!(&back.responses[0].id, &rec.responses[0].id);
        for (x, y) in back.responses[0].channel.samples.iter().zip(&rec.responses[0].channel.samples) {
            prop_assert!((x - y).abs() <= 1e-5 * y.abs() + 1e-12);
        }
    }

    #[test]
    fn uff58_round_trip(h in complex_vec(23), df in 0.01f64..5.0, binary in any::<bool>()) {
        let data = frf_data(h, df);
        let bytes = uff::write_frfs_uff58(&data, "prop", binary);
        let sets: Vec<_> = uff::parse_uff(&bytes).unwrap().into_iter().map(|d| match d { UffDataset::Function(f) => *f, UffDataset::Other(n) => panic!("{n}") }).collect();
        let back = uff::frfs_from_uff58(&sets).unwrap();
        let tol = if binary { 0.0 } else { 1e-10 };
        for (x, y) in back.channels[0].h.iter().zip(&data.channels[0].h) {
            prop_assert!((x - y).norm() <= tol * (1.0 + y.norm()));
        }
        for (x, y) in back.freq_hz.iter().zip(&data.freq_hz) {
            prop_assert!((x - y).abs() <= 1e-5 * y.abs(), "abscissa min/inc are E13.5 in UFF: {} vs {}", x, y);
        }
    }

    #[test]
    fn text_frf_any_separator_and_line_ending(h in complex_vec(12), sep in prop::sample::select(vec!["\t", ",", ";", "  "]), crlf in any::<bool>()) {
        let eol = if crlf { "\r\n" } else { "\n" };
        let mut bytes = b"Units: Ratio\xb2".to_vec();
        bytes.extend_from_slice(format!("{eol}Frequency{sep}Real{sep}Imaginary{eol}{eol}").as_bytes());
        for (k, v) in h.iter().enumerate() {
            bytes.extend_from_slice(format!("{:e}{sep}{:e}{sep}{:e}{eol}", k as f64 * 0.5, v.re, v.im).as_bytes());
        }
        let t = parse_frf_text(&bytes).unwrap();
        prop_assert_eq!(t.header.len(), 2);
        prop_assert_eq!(&t.h, &h);
    }

    #[test]
    fn lscf_recovers_a_single_exact_mode(f in 20f64..80.0, zeta in 0.005f64..0.08) {
        let model = ModalModel {
            responses: vec![ChannelId::new("a", Axis::X), ChannelId::new("b", Axis::X)],
            reference: ChannelId::new("a", Axis::X),
            modes: vec![ModeSpec { freq_hz: f, zeta, shape: vec![1.0, -0.5], input_shape: 1.0 }],
        };
        let freq: Vec<f64> = (1..=400).map(|k| k as f64 * 0.25).collect();
        let data = FrfData {
            channels: (0..2).map(|c| FrfChannel { response: model.responses[c].clone(), reference: model.reference.clone(), h: freq.iter().map(|&x| model.accelerance(c, x)).collect(), coherence: None }).collect(),
            freq_hz: freq,
            kind: FrfKind::Accelerance,
            added_decay_per_s: 0.0,
            force_autospectrum: None,
        };
        let h = FrfMatrix::from_frfs(&data, (0.25, 100.0)).unwrap();
        let d = lscf(&h, 2, 24, 0.0, &StabilityTolerances::default()).unwrap();
        let sel = select_poles(&d, &h, &SelectionParams::default());
        prop_assert_eq!(sel.len(), 1, "{:?}", sel);
        prop_assert!((sel[0].freq_hz - f).abs() / f < 1e-4);
        prop_assert!((sel[0].zeta - zeta).abs() / zeta < 1e-2);
    }

    #[test]
    fn parsers_never_panic_on_corrupted_input(pos in 0usize..7000, byte in any::<u8>(), cut in 0usize..7100, which in 0usize..3) {
        let base: &[u8] = match which {
            0 => include_bytes!("data/pyuff_frf_ascii.uff"),
            1 => include_bytes!("data/pyuff_frf_binary.uff"),
            _ => include_bytes!("data/pyuff_time_ascii.uff"),
        };
        let mut bytes = base.to_vec();
        let p = pos % bytes.len();
        bytes[p] = byte;
        bytes.truncate(cut.min(bytes.len()));
        let _ = uff::parse_uff(&bytes);
        let _ = parse_frf_text(&bytes);
        let _ = parse_csv_recording("fuzz", &String::from_utf8_lossy(&bytes), None);
    }
}
