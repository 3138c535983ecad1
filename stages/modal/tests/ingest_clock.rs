//! Issue 13's ingest: the sample rate of a CSV recording is fitted over all
//! its time stamps, so exports that print them rounded (6 or 9 decimals at
//! 25.6 kHz) are read at their true rate; the jitter up to half the printed
//! resolution is reported per blow; stamps that go backwards or skip a
//! sample are one error naming the channel and row.

use spindle_modal::csv::{csv_sample_rate, parse_csv_recording};
use spindle_modal::ModalError;

const FS: f64 = 25_600.0;

/// Five blows of a decaying 400 Hz response to a short pulse, stamps printed with `decimals`.
fn recording(decimals: usize, n: usize) -> String {
    let mut s = String::from("blow,time_s,force_n,acc_p1_z\n");
    for blow in 1..=5 {
        for k in 0..n {
            let t = k as f64 / FS;
            let force = if (10..16).contains(&k) {
                100.0 * blow as f64
            } else {
                0.0
            };
            let acc = if k >= 10 {
                (2.0 * std::f64::consts::PI * 400.0 * t).sin() * (-(k as f64) / 400.0).exp()
            } else {
                0.0
            };
            s.push_str(&format!("{blow},{t:.decimals$},{force},{acc:.6e}\n"));
        }
    }
    s
}

#[test]
fn rounded_time_stamps_give_the_true_rate_and_their_jitter() {
    for decimals in [6usize, 9, 12] {
        let text = recording(decimals, 2048);
        let rec = parse_csv_recording("hits", &text, None).unwrap_or_else(|e| panic!("{decimals} decimals: {e}"));
        let tol = 10f64.powi(-(decimals as i32)) / (2048.0 / FS);
        assert!(
            (rec.sample_rate_hz - FS).abs() <= FS * tol,
            "{decimals} decimals: {} Hz",
            rec.sample_rate_hz
        );
        assert!((csv_sample_rate(&text).unwrap() - rec.sample_rate_hz).abs() < 1e-9);
        let timing = rec.timing.as_ref().unwrap();
        for b in rec.blows.as_ref().unwrap() {
            let res_s = timing.resolution_s;
            assert!((res_s - 10f64.powi(-(decimals as i32))).abs() < 1e-3 * res_s);
            let jitter = timing.jitter_s(b.clone());
            assert!(jitter <= 0.55 * res_s, "{decimals}: jitter {jitter} s");
            if decimals == 6 {
                assert!(jitter > 0.1 * res_s, "6 decimals at 25.6 kHz do round: {jitter} s");
            }
        }
    }
}

#[test]
fn backwards_and_skipped_stamps_name_the_channel_and_row() {
    let text = recording(9, 64);
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    // Row 30 (line 31) repeats the stamp of row 28: time goes backwards.
    let prev = lines[28].split(',').nth(1).unwrap().to_string();
    let mut f: Vec<String> = lines[30].split(',').map(str::to_string).collect();
    f[1] = prev;
    lines[30] = f.join(",");
    let e = parse_csv_recording("r", &lines.join("\n"), None).unwrap_err();
    assert!(
        matches!(&e, ModalError::NonMonotonicTime { channel, row: 31, .. } if channel == "time_s"),
        "{e}"
    );
    assert!(
        e.to_string().contains("time_s") && e.to_string().contains("row 31"),
        "{e}"
    );

    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines.remove(40);
    let e = parse_csv_recording("r", &lines.join("\n"), None).unwrap_err();
    assert!(matches!(&e, ModalError::TimeGap { row: 41, .. }), "{e}");
    assert!(e.to_string().contains("time_s"), "{e}");

    // One stamp off its clock by more than half the printed resolution.
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut f: Vec<String> = lines[20].split(',').map(str::to_string).collect();
    let t: f64 = f[1].parse().unwrap();
    f[1] = format!("{:.9}", t + 3e-6);
    lines[20] = f.join(",");
    let e = parse_csv_recording("r", &lines.join("\n"), None).unwrap_err();
    assert!(matches!(&e, ModalError::IrregularTime { .. }), "{e}");
}

#[test]
fn blows_at_rates_beyond_1e_4_apart_are_an_error_naming_both() {
    let mut text = recording(12, 256);
    // Blow 3 clocked 2e-4 fast.
    let lines: Vec<String> = text
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            if f[0] == "3" {
                let t: f64 = f[1].parse().unwrap();
                format!("{},{:.12},{},{}", f[0], t * (1.0 - 2e-4), f[2], f[3])
            } else {
                l.to_string()
            }
        })
        .collect();
    text = lines.join("\n");
    let e = parse_csv_recording("r", &text, None).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, ModalError::SampleRateMismatch { .. }), "{msg}");
    assert!(msg.contains("blow 3") && msg.contains("blow 1"), "{msg}");
}
