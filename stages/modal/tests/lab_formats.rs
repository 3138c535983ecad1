//! Lab acquisition formats (issue 13): NI TDMS against files written by
//! npTDMS 1.14.0 (an independent implementation; fixtures from
//! `bench/modal/make_tdms_fixtures.py`) and LabVIEW LVM text; channel
//! names, units and sensitivities from the files' own properties; bad
//! files are one typed error naming the channel.

use spindle_modal::lab::parse_lvm;
use spindle_modal::tdms::{parse_tdms, recording_from_tdms, Property};
use spindle_modal::{Axis, ChannelId, ModalError};

const HAMMER: &[u8] = include_bytes!("data/nptdms_hammer.tdms");
const CONTINUOUS: &[u8] = include_bytes!("data/nptdms_continuous.tdms");
const NO_FORCE: &[u8] = include_bytes!("data/nptdms_no_force.tdms");
const TRUNCATED: &[u8] = include_bytes!("data/nptdms_truncated.tdms");
const INTERLEAVED: &[u8] = include_bytes!("data/tdms_interleaved.tdms");
const BIG_ENDIAN: &[u8] = include_bytes!("data/tdms_big_endian.tdms");
const FS: f64 = 2048.0;
const N: usize = 64;

/// The script's signals of one blow: force [V], acc p1 x [m/s^2], acc p2 z counts.
fn signals(blow: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let b = blow as f64;
    let force = (0..N)
        .map(|k| {
            if k < 4 {
                (b + 1.0) * 0.05 * (std::f64::consts::PI * k as f64 / 4.0).sin()
            } else {
                0.0
            }
        })
        .collect();
    let acc1 = (0..N)
        .map(|k| {
            let k = k as f64;
            0.5 * (2.0 * std::f64::consts::PI * 100.0 * k / FS).sin() * (-k / 20.0).exp() * b
        })
        .collect();
    let acc2 = (0..N)
        .map(|k| (1000.0 * (2.0 * std::f64::consts::PI * 50.0 * k as f64 / FS).cos()).round())
        .collect();
    (force, acc1, acc2)
}

#[test]
fn tdms_objects_properties_and_data_as_nptdms_wrote_them() {
    let objects = parse_tdms(HAMMER).unwrap();
    let root = objects.iter().find(|o| o.group.is_none()).unwrap();
    assert_eq!(root.property("name"), Some(&Property::Text("hammer test".into())));
    let force = objects
        .iter()
        .find(|o| o.group.as_deref() == Some("blow2") && o.channel.as_deref() == Some("force"))
        .unwrap();
    assert_eq!(force.property("sensitivity_mv_per_unit"), Some(&Property::Number(2.25)));
    assert_eq!(force.data, signals(2).0, "float64 data over two segments, index reused");
    let counts = objects
        .iter()
        .find(|o| o.group.as_deref() == Some("blow1") && o.channel.as_deref() == Some("p2_z"))
        .unwrap();
    assert_eq!(counts.data, signals(1).2, "int16 data");
}

#[test]
fn tdms_recording_takes_units_sensitivities_and_blows_from_the_file() {
    let rec = recording_from_tdms("hammer", HAMMER, None).unwrap();
    assert_eq!(rec.sample_rate_hz, FS);
    assert_eq!(rec.blows, Some(vec![0..N, N..2 * N]), "one blow per group");
    let (f1, a1, c1) = signals(1);
    // 2.25 mV/N: volts x 1000 / 2.25 = newtons.
    assert!((rec.force.samples[1] - f1[1] * 1000.0 / 2.25).abs() < 1e-9);
    let ids: Vec<&ChannelId> = rec.responses.iter().map(|r| &r.id).collect();
    assert_eq!(ids, [&ChannelId::new("p1", Axis::X), &ChannelId::new("p2", Axis::Z)]);
    for (x, y) in rec.responses[0].channel.samples[..N].iter().zip(&a1) {
        assert!((x - y).abs() <= 1e-12, "{x} vs {y}");
    }
    // NI_Sensitivity 1000 mV/(m/s^2): counts read as volts x 1000 / 1000.
    assert_eq!(rec.responses[1].channel.samples[..N], c1[..]);
    let cont = recording_from_tdms("c", CONTINUOUS, None).unwrap();
    assert_eq!((cont.blows.clone(), cont.force.name.as_str()), (None, "hammer"));
}

/// Interleaved raw data and big-endian segments (files written byte by byte by
/// the fixture script and read back by npTDMS): the same blows as the
/// npTDMS-written file, acc_p1_x stored as float32.
#[test]
fn tdms_interleaved_and_big_endian_segments_read_as_nptdms_reads_them() {
    let reference = recording_from_tdms("hammer", HAMMER, None).unwrap();
    for (file, bytes) in [("interleaved", INTERLEAVED), ("big-endian", BIG_ENDIAN)] {
        let objects = parse_tdms(bytes).unwrap();
        let root = objects.iter().find(|o| o.group.is_none()).unwrap();
        assert_eq!(
            root.property("name"),
            Some(&Property::Text("hammer test".into())),
            "{file}"
        );
        assert_eq!(
            root.property("started"),
            Some(&Property::Time(3.8e9 + 0.5)),
            "{file}: timestamp property"
        );
        for blow in [1, 2] {
            let (force, acc1, counts) = signals(blow);
            let channel = |name: &str| {
                objects
                    .iter()
                    .find(|o| o.group.as_deref() == Some(&format!("blow{blow}")) && o.channel.as_deref() == Some(name))
                    .unwrap()
            };
            assert_eq!(channel("force").data, force, "{file} blow {blow}: float64");
            let acc1_f32: Vec<f64> = acc1.iter().map(|&v| v as f32 as f64).collect();
            assert_eq!(channel("acc_p1_x").data, acc1_f32, "{file} blow {blow}: float32");
            assert_eq!(
                channel("acc_p1_x").property("points"),
                Some(&Property::Number(N as f64))
            );
            assert_eq!(channel("p2_z").data, counts, "{file} blow {blow}: int16");
        }
        let rec = recording_from_tdms("hammer", bytes, None).unwrap();
        assert_eq!(
            (rec.sample_rate_hz, rec.blows.clone()),
            (FS, reference.blows.clone()),
            "{file}"
        );
        assert_eq!(rec.force.samples, reference.force.samples, "{file}");
        assert_eq!(
            rec.responses[1].channel.samples, reference.responses[1].channel.samples,
            "{file}"
        );
    }
}

#[test]
fn bad_tdms_is_one_error_naming_the_problem() {
    let e = recording_from_tdms("x", NO_FORCE, None).unwrap_err();
    assert!(
        matches!(&e, ModalError::NoForceChannel { found } if found == "acc_p1_x"),
        "{e}"
    );
    let e = recording_from_tdms("x", TRUNCATED, None).unwrap_err();
    assert!(matches!(e, ModalError::TruncatedTdms { .. }), "{e}");
    assert!(e.to_string().contains("truncated TDMS segment"), "{e}");
    let e = recording_from_tdms("x", b"TDSm\x0e\x00\x00\x00", None).unwrap_err();
    assert!(matches!(e, ModalError::TruncatedTdms { segment: 1, .. }), "{e}");
}

fn lvm(x_columns: &str, rows: &[&str]) -> String {
    let mut s = format!(
        "LabVIEW Measurement\t\nWriter_Version\t2\nSeparator\tTab\nDecimal_Separator\t.\nX_Columns\t{x_columns}\n***End_of_Header***\t\n\n"
    );
    for (blow, chunk) in rows.chunks(4).enumerate() {
        s.push_str(&format!(
            "Channels\t2\t\nSamples\t4\t4\t\nY_Unit_Label\tV\tg\t\nDelta_X\t0.001\t0.001\t\nSensitivity\t2.0\t\t\n***End_of_Header***\t\n{}\n",
            if x_columns == "No" { "force\tp3_y\tComment" } else { "X_Value\tforce\tp3_y\tComment" }
        ));
        for r in chunk {
            s.push_str(r);
            s.push('\n');
        }
        s.push('\n');
        let _ = blow;
    }
    s
}

#[test]
fn lvm_segments_are_blows_with_units_and_sensitivity_from_the_header() {
    let rows = [
        "0.000000\t0.0\t0.0",
        "0.001000\t0.5\t0.1",
        "0.002000\t0.0\t-0.1",
        "0.003000\t0.0\t0.05",
        "0.000000\t0.0\t0.0",
        "0.001000\t0.6\t0.2",
        "0.002000\t0.0\t-0.2",
        "0.003000\t0.0\t0.0",
    ];
    let rec = parse_lvm("l", &lvm("One", &rows), None).unwrap();
    assert!((rec.sample_rate_hz - 1000.0).abs() < 1e-6);
    assert_eq!(rec.blows, Some(vec![0..4, 4..8]));
    assert!((rec.force.samples[1] - 0.5 * 1000.0 / 2.0).abs() < 1e-12, "2 mV/N");
    assert_eq!(rec.responses[0].id, ChannelId::new("p3", Axis::Y));
    assert!(
        (rec.responses[0].channel.samples[1] - 0.1 * 9.806_65).abs() < 1e-12,
        "g to m/s^2"
    );
    let no_x: Vec<String> = rows.iter().map(|r| r.split_once('\t').unwrap().1.to_string()).collect();
    let no_x: Vec<&str> = no_x.iter().map(String::as_str).collect();
    let rec = parse_lvm("l", &lvm("No", &no_x), None).unwrap();
    assert_eq!(rec.sample_rate_hz, 1000.0, "1 / Delta_X");
}

#[test]
fn lvm_with_a_short_row_names_the_line_and_channel() {
    let rows = ["0.000\t0.0\t0.0", "0.001\t0.5", "0.002\t0.0\t-0.1", "0.003\t0.0\t0.05"];
    let e = parse_lvm("l", &lvm("One", &rows), None).unwrap_err();
    assert!(
        matches!(&e, ModalError::Parse { line: 16, field, .. } if field == "p3_y"),
        "{e}"
    );
    let e = parse_lvm("l", "not an lvm\n", None).unwrap_err();
    assert!(matches!(e, ModalError::Parse { line: 1, .. }), "{e}");
}
