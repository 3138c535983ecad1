//! Poly-reference pLSCF (Peeters et al. 2004) with two hammer points: the FRF
//! grid of 6 responses x 2 references is fitted with 2 x 2 matrix
//! coefficients and recovers the Viper s650 modes of Table 13; mode shapes are
//! placed in space with the sidecar.

use spindle_modal::frf::{FrfChannel, FrfData, FrfKind};
use spindle_modal::identify::{identify, ModalFitParams};
use spindle_modal::lscf::FrfMatrix;
use spindle_modal::synth::{viper_s650_model, viper_sidecar, VIPER_FREQ_HZ, VIPER_ZETA};
use spindle_modal::{Axis, ChannelId};

#[test]
fn section_5_2_2_poly_reference_two_hammer_points() {
    let model = viper_s650_model(5);
    let responses: Vec<usize> = (27..33).collect();
    let refs = [
        (ChannelId::new("p11", Axis::Z), [0.4, -0.4, 0.4, -0.4, 0.4]),
        (ChannelId::new("p10", Axis::Y), [0.3, 0.5, -0.2, 0.35, 0.45]),
    ];
    let freq: Vec<f64> = (1..=600).map(|k| k as f64 * 0.25).collect();
    let mut channels = Vec::new();
    for (reference, input) in &refs {
        let mut m = model.clone();
        m.reference = reference.clone();
        for (mode, s) in m.modes.iter_mut().zip(input) {
            mode.input_shape = *s;
        }
        for &o in &responses {
            channels.push(FrfChannel {
                response: m.responses[o].clone(),
                reference: reference.clone(),
                h: freq.iter().map(|&f| m.accelerance(o, f)).collect(),
                coherence: None,
            });
        }
    }
    let frfs = FrfData {
        freq_hz: freq,
        kind: FrfKind::Accelerance,
        channels,
        added_decay_per_s: 0.0,
        force_autospectrum: None,
    };
    let band = (0.25, 150.0);
    assert_eq!(FrfMatrix::from_frfs(&frfs, band).unwrap().n_references, 2);
    let fit = identify(
        &frfs,
        &ModalFitParams {
            band_hz: Some(band),
            max_order: 40,
            ..ModalFitParams::default()
        },
    )
    .unwrap();
    assert_eq!(fit.diagram.n_references, 2);
    assert_eq!(fit.modes.len(), 5, "{:?}", fit.modes);
    for ((m, f), z) in fit.modes.iter().zip(VIPER_FREQ_HZ).zip(VIPER_ZETA) {
        assert!(
            (m.freq_hz - f).abs() / f < 1e-4 && (m.zeta - z).abs() / z < 1e-3,
            "{f} Hz: {m:?}"
        );
    }
    let shape = fit.lsfd.shape_vectors(0, &refs[0].0, &viper_sidecar());
    assert_eq!(shape.len(), 2, "points p10 and p11: {shape:?}");
    assert!(shape.iter().all(|p| p.position_m.is_some()));
    assert!(
        shape
            .iter()
            .any(|p| p.displacement.iter().any(|v| (v.abs() - 1.0).abs() < 1e-12)),
        "normalised to 1"
    );
}
