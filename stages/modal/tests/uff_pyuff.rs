//! UFF 58/58b/55 against files written by pyuff 2.5.8 (an independent
//! implementation; fixtures from `bench/modal/make_uff_fixtures.py`).

use spindle_modal::frf::{FrfData, FrfKind, C64};
use spindle_modal::lsfd::LsfdResult;
use spindle_modal::uff::{self, Abscissa, Ordinate, Uff58, UffAxis, UffDataset};
use spindle_modal::{Axis, ChannelId, ModalError};

const ASCII: &[u8] = include_bytes!("data/pyuff_frf_ascii.uff");
const BINARY: &[u8] = include_bytes!("data/pyuff_frf_binary.uff");
const TIME: &[u8] = include_bytes!("data/pyuff_time_ascii.uff");
const MODES55: &str = include_str!("data/pyuff_modes55.uff");

/// The fixture's FRF (same formula as the script).
fn frf(node: i64, f: f64) -> C64 {
    let w = 2.0 * std::f64::consts::PI * f;
    let wn = 2.0 * std::f64::consts::PI * 10.0;
    C64::new(-w * w * 0.1 * node as f64, 0.0) / C64::new(wn * wn - w * w, 2.0 * 0.02 * wn * w)
}

fn functions(bytes: &[u8]) -> Vec<Uff58> {
    uff::parse_uff(bytes)
        .unwrap()
        .into_iter()
        .map(|d| match d {
            UffDataset::Function(f) => *f,
            UffDataset::Other(n) => panic!("unexpected dataset {n}"),
        })
        .collect()
}

fn check_fixture_frfs(sets: &[Uff58], rel_tol: f64) {
    assert_eq!(sets.len(), 2);
    for (d, node) in sets.iter().zip([2, 3]) {
        assert_eq!(
            (d.func_type, d.response_node, d.response_dir, d.reference_node),
            (4, node, 3, 1)
        );
        assert_eq!(d.abscissa, Abscissa::Even { min: 0.0, inc: 0.5 });
        let Ordinate::Complex(h) = &d.data else {
            panic!("complex FRF expected")
        };
        assert_eq!(h.len(), 64);
        for (i, v) in h.iter().enumerate() {
            let want = frf(node, 0.5 * i as f64);
            assert!(
                (v - want).norm() <= rel_tol * want.norm().max(1e-300),
                "line {i}: {v} vs {want}"
            );
        }
    }
}

/// The fixture's datasets as this crate would build them.
fn our_sets() -> Vec<Uff58> {
    [2i64, 3]
        .iter()
        .map(|&node| Uff58 {
            id: [
                "spindle fixture".into(),
                format!("frf node {node}"),
                String::new(),
                String::new(),
                String::new(),
            ],
            func_type: 4,
            func_id: 0,
            version: 0,
            load_case: 0,
            response_entity: String::new(),
            response_node: node,
            response_dir: 3,
            reference_entity: String::new(),
            reference_node: 1,
            reference_dir: 3,
            double: true,
            abscissa: Abscissa::Even { min: 0.0, inc: 0.5 },
            z_axis_value: 0.0,
            axes: [18, 12, 13, 0].map(|t| UffAxis {
                spec_data_type: t,
                ..UffAxis::default()
            }),
            data: Ordinate::Complex((0..64).map(|i| frf(node, 0.5 * i as f64)).collect()),
        })
        .collect()
}

#[test]
fn uff58_ascii_reads_pyuff_output() {
    check_fixture_frfs(&functions(ASCII), 1e-10);
}

#[test]
fn uff58b_binary_reads_pyuff_output() {
    check_fixture_frfs(&functions(BINARY), 1e-15);
}

#[test]
fn uff58_ascii_writer_matches_pyuff_byte_for_byte() {
    let ours: Vec<u8> = our_sets().iter().flat_map(|d| uff::write_uff58(d, false)).collect();
    assert_eq!(
        String::from_utf8(ours).unwrap(),
        String::from_utf8(ASCII.to_vec()).unwrap()
    );
}

#[test]
fn uff58b_writer_round_trips_and_matches_pyuff_data() {
    let ours: Vec<u8> = our_sets().iter().flat_map(|d| uff::write_uff58(d, true)).collect();
    check_fixture_frfs(&functions(&ours), 0.0);
    // Same header records as pyuff except the byte count (pyuff counts points, not values).
    let header = |b: &[u8]| -> Vec<String> {
        String::from_utf8_lossy(&b[..b.windows(4).rposition(|w| w == b"NONE").unwrap()])
            .lines()
            .take(13)
            .map(str::to_string)
            .collect()
    };
    let (ours_h, pyuff_h) = (header(&ours), header(BINARY));
    assert_eq!(ours_h[1].replace("        1024", "         512"), pyuff_h[1]);
    assert_eq!(ours_h[2..], pyuff_h[2..]);
    check_fixture_frfs(&functions(BINARY), 1e-15);
}

#[test]
fn uff58_time_series_to_recording() {
    let sets = functions(TIME);
    let rec = uff::recording_from_uff58("pyuff_time", &sets).unwrap();
    assert_eq!(rec.sample_rate_hz, 256.0);
    assert_eq!(rec.responses.len(), 1);
    assert_eq!(rec.responses[0].id, ChannelId::new("2", Axis::X));
    for (i, (&f, &a)) in rec
        .force
        .samples
        .iter()
        .zip(&rec.responses[0].channel.samples)
        .enumerate()
    {
        let t = i as f64 / 256.0;
        let f_want = if t < 0.02 {
            100.0 * (std::f64::consts::PI * t / 0.02).sin()
        } else {
            0.0
        };
        let a_want = -(-3.0 * t).exp() * (2.0 * std::f64::consts::PI * 12.0 * t).sin();
        assert!((f - f_want).abs() < 1e-9 && (a - a_want).abs() < 1e-11, "sample {i}");
    }
}

#[test]
fn uff55_writer_matches_pyuff_byte_for_byte() {
    let poles = vec![C64::new(-1.5, 62.8), C64::new(-4.0, 150.0)];
    let mut channels = Vec::new();
    let mut residues = vec![Vec::new(), Vec::new()];
    for n in 1..=3 {
        for (k, axis) in [Axis::X, Axis::Y, Axis::Z].into_iter().enumerate() {
            channels.push((ChannelId::new(n.to_string(), axis), ChannelId::new("1", Axis::Z)));
            for (r, res) in residues.iter_mut().enumerate() {
                res.push(C64::new(0.1 * (n + k + r) as f64, -0.05 * n as f64));
            }
        }
    }
    let fit = LsfdResult {
        poles,
        residues,
        channels,
        synthesized: FrfData {
            freq_hz: vec![],
            kind: FrfKind::Accelerance,
            channels: vec![],
            added_decay_per_s: 0.0,
            force_autospectrum: None,
        },
        fit_error: vec![],
        total_fit_error: 0.0,
    };
    assert_eq!(uff::write_uff55(&fit, "spindle fixture"), MODES55);
}

#[test]
fn truncated_uff_is_a_typed_error() {
    for cut in [ASCII.len() / 2 + 100, 400, BINARY.len() - 300] {
        let bytes = if cut == BINARY.len() - 300 {
            &BINARY[..cut]
        } else {
            &ASCII[..cut]
        };
        match uff::parse_uff(bytes) {
            Err(ModalError::TruncatedUff { dataset: 58, .. }) => {}
            other => panic!("cut at {cut}: {other:?}"),
        }
    }
}

#[test]
fn uff58_frfs_to_frf_data_and_back() {
    let data = uff::frfs_from_uff58(&functions(ASCII)).unwrap();
    assert_eq!(data.kind, FrfKind::Accelerance);
    assert_eq!(data.channels.len(), 2);
    assert_eq!(data.channels[1].response, ChannelId::new("3", Axis::Z));
    let again = uff::frfs_from_uff58(&functions(&uff::write_frfs_uff58(&data, "t", true))).unwrap();
    assert_eq!(
        again.channels.iter().map(|c| c.h.clone()).collect::<Vec<_>>(),
        data.channels.iter().map(|c| c.h.clone()).collect::<Vec<_>>()
    );
}
