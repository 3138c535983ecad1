//! Criterion benches of issue 6's speed targets: 33 channels x 3 blows x
//! 2048 samples to FRFs (< 5 ms), and pLSCF up to order 80 with the
//! stabilization diagram (< 0.5 s), on the default synthetic Viper test.

use criterion::{criterion_group, criterion_main, Criterion};
use spindle_modal::frf::{compute_frfs, FrfParams};
use spindle_modal::identify::ModalFitParams;
use spindle_modal::lscf::{lscf, select_poles, FrfMatrix};
use spindle_modal::synth::{synthesize, HammerTestSpec};

fn benches(c: &mut Criterion) {
    let rec = synthesize(&HammerTestSpec::viper_default(7), 7);
    let params = FrfParams::default();
    c.bench_function("frf_33ch_3blows_2048", |b| {
        b.iter(|| compute_frfs(&rec, &params).expect("synthetic data is valid"))
    });
    let frfs = compute_frfs(&rec, &params).expect("synthetic data is valid").frfs;
    let fit = ModalFitParams::default();
    let band = frfs
        .usable_band_hz(fit.force_drop_db)
        .expect("time-data FRFs have a force spectrum");
    c.bench_function("lscf_order_80_stabilization", |b| {
        b.iter(|| {
            let h = FrfMatrix::from_frfs(&frfs, band).expect("band holds lines");
            let d = lscf(&h, fit.min_order, fit.max_order, frfs.added_decay_per_s, &fit.stability).expect("fit runs");
            select_poles(&d, &fit.selection)
        })
    });
}

criterion_group!(modal, benches);
criterion_main!(modal);
