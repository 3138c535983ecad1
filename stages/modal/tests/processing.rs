//! Thesis 5.2.1 processing: ingest checks (every bad input of issue 6 as a
//! typed error naming the channel), volts conversion, blow detection in
//! continuous records, double-hit and clipping rejection, the exponential
//! window's damping removed, estimator agreement, quick estimates, plots.

use spindle_modal::blows::BlowRejection;
use spindle_modal::csv::{parse_csv_recording, write_csv_recording};
use spindle_modal::frf::{compute_frfs, Estimator, FrfChannel, FrfData, FrfKind, FrfParams};
use spindle_modal::identify::{identify, ModalFitParams};
use spindle_modal::plot::{frf_comparison_svg, png_from_svg, stabilization_svg};
use spindle_modal::quick::peak_pick;
use spindle_modal::recording::check_same_sample_rate;
use spindle_modal::sidecar::Sidecar;
use spindle_modal::synth::{
    synthesize, viper_sidecar, Clipping, HammerTestSpec, ModalModel, ModeSpec, VIPER_FREQ_HZ, VIPER_ZETA,
};
use spindle_modal::{Axis, ChannelId, ModalError};

fn small_csv(rows: &[&str]) -> String {
    let mut s = String::from("time_s,force_n,acc_p1_x,acc_p1_y\n");
    for r in rows {
        s.push_str(r);
        s.push('\n');
    }
    s
}

#[test]
fn bad_input_typed_errors_name_the_channel() {
    let ok = ["0.0,0,0,0", "0.5,1,2,3", "1.0,0,1,1", "1.5,0,0,0"];
    assert!(parse_csv_recording("ok", &small_csv(&ok), None).is_ok());
    let err = |text: &str| parse_csv_recording("t", text, None).unwrap_err();

    assert_eq!(err("time_s,acc_p1_x\n0,1\n1,2\n"), ModalError::MissingForceChannel);
    assert!(
        matches!(err(&small_csv(&["0.0,0,0,0", "0.5,1,2"])), ModalError::UnequalLength { channel, .. } if channel == "acc_p1_y")
    );
    assert!(matches!(
        err(&small_csv(&["0.0,0,0,0", "0.5,1,2,3", "0.4,0,0,0"])),
        ModalError::NonMonotonicTime { row: 4, .. }
    ));
    assert!(matches!(
        err(&small_csv(&["0.0,0,0,0", "0.5,1,2,3", "1.0,0,0,0", "2.0,0,0,0"])),
        ModalError::TimeGap { row: 5, .. }
    ));
    assert!(
        matches!(err(&small_csv(&["0.0,0,0,0", "0.5,0,2,3", "1.0,0,0,0"])), ModalError::AllZeroForce { channel } if channel == "force_n")
    );
    assert!(
        matches!(err(&small_csv(&["0.0,0,0,0", "0.5,1,NaN,3", "1.0,0,0,0"])), ModalError::NonFinite { channel, index: 1 } if channel == "acc_p1_x")
    );
    assert!(
        matches!(err("time_s,force_n,acc_p1_x_mg\n0,1,2\n1,0,0\n"), ModalError::UnknownUnit { channel, unit } if channel == "acc_p1_x_mg" && unit == "mg")
    );
    assert!(
        matches!(err("time_s,force_kn\n0,1\n1,0\n"), ModalError::UnknownUnit { channel, .. } if channel == "force_kn")
    );
    assert!(
        matches!(err("time_s,force_v,acc_p1_x\n0,1,2\n1,0,0\n"), ModalError::MissingSensitivity { channel } if channel == "force_v")
    );
    assert!(
        matches!(err("time_s,force_n,temperature\n0,1,2\n1,0,0\n"), ModalError::BadColumn { column, .. } if column == "temperature")
    );
    assert!(
        matches!(err(&small_csv(&["0.0,0,0,0", "0.5,x,2,3"])), ModalError::Parse { line: 3, field, .. } if field == "force_n")
    );

    let sidecar = Sidecar {
        sample_rate_hz: Some(1024.0),
        ..Sidecar::default()
    };
    assert!(
        matches!(parse_csv_recording("t", &small_csv(&ok), Some(&sidecar)).unwrap_err(), ModalError::SampleRateMismatch { channel, rate_hz, .. } if channel == "t:time_s" && rate_hz == 2.0)
    );
    let a = parse_csv_recording("a", &small_csv(&ok), None).unwrap();
    let mut b = a.clone();
    b.name = "b".into();
    b.sample_rate_hz = 4.0;
    assert!(
        matches!(check_same_sample_rate(&[a, b]).unwrap_err(), ModalError::SampleRateMismatch { channel, .. } if channel == "b:force_n")
    );
    assert!(
        matches!(Sidecar::from_toml("sample_rate_hz = 1024.0\nunknown_key = 1\n").unwrap_err(), ModalError::Sidecar { reason } if reason.contains("unknown_key"))
    );
}

#[test]
fn volts_converted_with_sidecar_sensitivities() {
    let sidecar = Sidecar::from_toml(&viper_sidecar().to_toml()).unwrap();
    assert_eq!(sidecar, viper_sidecar());
    let text =
        "blow,time_s,force_v,acc_p1_x_v,acc_p2_z_g\n1,0.0,0.0,0.0,0.0\n1,0.5,0.02549,0.505,1.0\n1,1.0,0.0,0.0,0.0\n";
    let rec = parse_csv_recording(
        "volts",
        text,
        Some(&Sidecar {
            sample_rate_hz: None,
            ..sidecar
        }),
    )
    .unwrap();
    assert!(
        (rec.force.samples[1] - 100.0).abs() < 1e-9,
        "0.2549 mV/N: 25.49 mV is 100 N"
    );
    assert!(
        (rec.responses[0].channel.samples[1] - 10.0).abs() < 1e-9,
        "50.5 mV/(m/s^2): 505 mV is 10 m/s^2"
    );
    assert!((rec.responses[1].channel.samples[1] - 9.80665).abs() < 1e-12);
    assert_eq!(rec.reference, ChannelId::new("p11", Axis::Z));
    assert_eq!(rec.blows.unwrap(), std::iter::once(0..3).collect::<Vec<_>>());
}

#[test]
fn csv_round_trip_of_synthetic_recording() {
    let mut spec = HammerTestSpec::viper_default(3);
    spec.block_len = 256;
    let rec = synthesize(&spec, 3);
    let again = parse_csv_recording("viper_t1", &write_csv_recording(&rec), None).unwrap();
    assert_eq!(again.blows, rec.blows);
    assert_eq!(again.responses.len(), 33);
    assert!((again.sample_rate_hz - 1024.0).abs() < 1e-6);
    for (a, b) in again.responses.iter().zip(&rec.responses) {
        assert_eq!(a.id, b.id);
        for (x, y) in a.channel.samples.iter().zip(&b.channel.samples) {
            assert!((x - y).abs() <= 1e-5 * y.abs() + 1e-300);
        }
    }
}

#[test]
fn synthetic_generator_is_deterministic() {
    let spec = HammerTestSpec::viper_default(9);
    assert_eq!(synthesize(&spec, 9), synthesize(&spec, 9));
    assert_ne!(
        synthesize(&spec, 9).responses[0].channel.samples,
        synthesize(&spec, 10).responses[0].channel.samples
    );
}

#[test]
fn section_5_2_1_continuous_record_blows_by_trigger() {
    let mut spec = HammerTestSpec::viper_default(21);
    spec.continuous_gap = Some(1000);
    let rec = synthesize(&spec, 21);
    assert!(rec.blows.is_none());
    let res = compute_frfs(&rec, &FrfParams::default()).unwrap();
    assert_eq!(res.blows.len(), 3);
    for (b, rep) in res.blows.iter().enumerate() {
        assert!(rep.rejection.is_none());
        let first = b * 3048 + 10;
        assert!(
            (first..=first + 3).contains(&rep.start_sample),
            "pulse at 20 ms, 10 ms pre-trigger kept: {}",
            rep.start_sample
        );
    }
    let fit = identify(&res.frfs, &ModalFitParams::default()).unwrap();
    assert_eq!(fit.modes.len(), 5);
    for (m, f) in fit.modes.iter().zip(VIPER_FREQ_HZ) {
        assert!((m.freq_hz - f).abs() / f < 1e-3);
    }
}

#[test]
fn section_5_2_1_clipped_blow_rejected() {
    let mut spec = HammerTestSpec::viper_default(22);
    spec.clipping = Some(Clipping {
        blows: vec![3],
        level_fraction: 0.6,
    });
    let res = compute_frfs(&synthesize(&spec, 22), &FrfParams::default()).unwrap();
    let reasons: Vec<_> = res.blows.iter().map(|b| b.rejection.clone()).collect();
    assert!(reasons[0].is_none() && reasons[1].is_none());
    assert!(
        matches!(&reasons[2], Some(BlowRejection::Clipped { channel, run }) if channel.starts_with("acc_p") && *run >= 3),
        "{:?}",
        reasons[2]
    );
}

#[test]
fn section_5_2_1_exponential_window_damping_removed() {
    let rec = synthesize(&HammerTestSpec::viper_default(23), 23);
    let mut params = FrfParams::default();
    params.blows.exponential_end = Some(0.05);
    let res = compute_frfs(&rec, &params).unwrap();
    let decay = res.frfs.added_decay_per_s;
    assert!((decay - 20f64.ln() / (2047.0 / 1024.0)).abs() < 1e-12);
    let fit = identify(&res.frfs, &ModalFitParams::default()).unwrap();
    assert_eq!(fit.modes.len(), 5);
    for ((m, f), z) in fit.modes.iter().zip(VIPER_FREQ_HZ).zip(VIPER_ZETA) {
        let uncorrected = m.zeta + decay / (2.0 * std::f64::consts::PI * f);
        println!(
            "{f} Hz: zeta {:.5} (window alone would read {:.5})",
            m.zeta, uncorrected
        );
        assert!((m.zeta - z).abs() / z <= 0.02, "{f} Hz: {}", m.zeta);
        if decay / (2.0 * std::f64::consts::PI * f) > 0.1 * z {
            assert!((uncorrected - z).abs() / z > 0.05);
        }
    }
}

#[test]
fn estimators_agree_on_noise_free_data() {
    // One noise-free blow: H1 = H2 = Hv exactly and coherence 1 (several blows differ by leakage).
    let mut spec = HammerTestSpec::viper_default(24);
    spec.snr_db = None;
    spec.n_blows = 1;
    let rec = synthesize(&spec, 24);
    let run = |e| {
        compute_frfs(
            &rec,
            &FrfParams {
                estimator: e,
                ..FrfParams::default()
            },
        )
        .unwrap()
        .frfs
    };
    let (h1, h2, hv) = (run(Estimator::H1), run(Estimator::H2), run(Estimator::Hv));
    let band: Vec<usize> = (0..h1.freq_hz.len())
        .filter(|&k| h1.freq_hz[k] > 5.0 && h1.freq_hz[k] < 150.0)
        .collect();
    for c in 0..h1.channels.len() {
        for &k in &band {
            let a = h1.channels[c].h[k];
            assert!((a - h2.channels[c].h[k]).norm() <= 1e-6 * a.norm());
            assert!((a - hv.channels[c].h[k]).norm() <= 1e-6 * a.norm());
            assert!(h1.channels[c].coherence.as_ref().unwrap()[k] > 1.0 - 1e-9);
        }
    }
    let mob = h1.converted(FrfKind::Mobility);
    let k = band[10];
    let iw = spindle_modal::C64::new(0.0, 2.0 * std::f64::consts::PI * h1.freq_hz[k]);
    assert!((mob.channels[0].h[k] * iw - h1.channels[0].h[k]).norm() < 1e-12 * h1.channels[0].h[k].norm());
}

/// One-mode accelerance on a fine grid, for the quick estimates.
fn single_mode(freq_hz: f64, zeta: f64) -> FrfData {
    let model = ModalModel {
        responses: vec![ChannelId::new("p1", Axis::Z)],
        reference: ChannelId::new("p1", Axis::Z),
        modes: vec![ModeSpec {
            freq_hz,
            zeta,
            shape: vec![1.0],
            input_shape: 1.0,
        }],
    };
    let freq: Vec<f64> = (0..4000).map(|k| k as f64 * 0.01).collect();
    FrfData {
        channels: vec![FrfChannel {
            response: model.responses[0].clone(),
            reference: model.reference.clone(),
            h: freq.iter().map(|&f| model.accelerance(0, f)).collect(),
            coherence: None,
        }],
        freq_hz: freq,
        kind: FrfKind::Accelerance,
        added_decay_per_s: 0.0,
        force_autospectrum: None,
    }
}

#[test]
fn section_5_2_2_quick_peak_half_power_circle_fit() {
    let frfs = single_mode(17.5, 0.019);
    let q = peak_pick(&frfs, (1.0, 39.0), 6.0);
    assert_eq!(q.len(), 1);
    let m = q[0];
    assert!((m.freq_hz - 17.5).abs() < 0.02, "{m:?}");
    let zhp = m.zeta_half_power.unwrap();
    assert!((zhp - 0.019).abs() / 0.019 < 0.05, "half-power {zhp}");
    let (cf, cz) = (m.circle_freq_hz.unwrap(), m.circle_zeta.unwrap());
    assert!(
        (cf - 17.5).abs() < 0.05 && (cz - 0.019).abs() / 0.019 < 0.1,
        "circle fit {cf} {cz}"
    );
}

#[test]
fn stabilization_and_frf_plots_are_svg() {
    let rec = synthesize(&HammerTestSpec::viper_default(25), 25);
    let frfs = compute_frfs(&rec, &FrfParams::default()).unwrap().frfs;
    let fit = identify(&frfs, &ModalFitParams::default()).unwrap();
    let svg = stabilization_svg(&fit.diagram, &fit.modes, &fit.clusters, Some(&frfs)).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("Stabilization diagram") && svg.contains("<circle"));
    assert!(svg.contains("cluster kept as a mode"), "clusters are in the legend");
    let png = png_from_svg("stabilization", &svg).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // IHDR width and height: the PNG has the SVG's pixel size.
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 900);
    assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 560);
    let stable = fit
        .diagram
        .poles
        .iter()
        .filter(|p| p.status == spindle_modal::lscf::PoleStatus::Stable)
        .count();
    assert!(svg.matches("<circle").count() >= stable);
    let svg = frf_comparison_svg(&frfs, &fit.lsfd.synthesized, 32).unwrap();
    assert!(svg.contains("acc_p11_z") && svg.contains("<polyline"));
    assert!(fit.lsfd.total_fit_error < 0.1, "fit error {}", fit.lsfd.total_fit_error);
    let mac = fit.lsfd.auto_mac();
    for (i, row) in mac.iter().enumerate() {
        assert!((row[i] - 1.0).abs() < 1e-12);
    }
}
