//! Criterion benches of the modal speed targets on the default synthetic
//! Viper test (33 channels x 3 blows x 2048 samples): FRFs (< 5 ms), pLSCF
//! up to order 80 with the stabilization diagram and pole clustering
//! (< 0.5 s), the whole identification (clustering, narrow-band refits, ML
//! refinement, LSFD), and everything `spindle modal` computes for one
//! recording: CSV parse, FRFs, identification, both plots as SVG and PNG
//! (issue 13: <= 0.5 s including the table writing the CLI adds).

use criterion::{criterion_group, criterion_main, Criterion};
use spindle_modal::clusters::select_poles;
use spindle_modal::csv::{parse_csv_recording, write_csv_recording};
use spindle_modal::frf::{compute_frfs, FrfParams};
use spindle_modal::identify::{identify, ModalFitParams};
use spindle_modal::lscf::{lscf, FrfMatrix};
use spindle_modal::plot::{frf_comparison_svg, png_from_svg, stabilization_svg};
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
            select_poles(&d, &h, &fit.selection)
        })
    });
    c.bench_function("identify_33ch_clusters_refits_lsfd", |b| {
        b.iter(|| identify(&frfs, &fit).expect("fit runs"))
    });
    let csv = write_csv_recording(&rec);
    c.bench_function("modal_recording_33ch_csv_to_plots", |b| {
        b.iter(|| {
            let rec = parse_csv_recording("viper", &csv, None).expect("own CSV parses");
            let frfs = compute_frfs(&rec, &params).expect("valid").frfs;
            let f = identify(&frfs, &fit).expect("fit runs");
            let s = stabilization_svg(&f.diagram, &f.modes, &f.clusters, Some(&frfs)).expect("plots");
            let r = frf_comparison_svg(&frfs, &f.lsfd.synthesized, 32).expect("plots");
            (png_from_svg("s", &s).expect("png"), png_from_svg("r", &r).expect("png"))
        })
    });
}

criterion_group!(modal, benches);
criterion_main!(modal);
