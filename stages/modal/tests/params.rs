//! The modal stages' configuration: thesis defaults, unknown keys refused,
//! every out-of-range value reported in one pass.

use spindle_modal::{ModalError, ModalParams};

#[test]
fn section_5_2_defaults_and_all_errors_at_once() {
    let p: ModalParams = toml::from_str("").unwrap();
    assert_eq!(p, ModalParams::default());
    assert!(p.validate().is_empty());
    assert_eq!((p.frf.blows.block_len, p.fit.max_order), (2048, 80));

    let bad: ModalParams = toml::from_str(
        "[frf]\ntrigger_fraction = 0.0\nblock_len = 4\n[fit]\nmin_order = 90\nmax_order = 80\n[[joints]]\njoint = 1\ninertia_kg_m2 = -1.0\nmode = 0\n",
    )
    .unwrap();
    let names: Vec<String> = bad
        .validate()
        .into_iter()
        .map(|e| match e {
            ModalError::InvalidParameter { name, .. } => name,
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(
        names,
        [
            "frf.trigger_fraction",
            "frf.block_len",
            "fit.min_order",
            "joints[0].inertia_kg_m2",
            "joints[0].mode"
        ]
    );
    assert!(toml::from_str::<ModalParams>("[fit]\nmax_ordr = 3\n")
        .unwrap_err()
        .to_string()
        .contains("max_ordr"));
    // One flat table per stage, as in a pipeline file: a nested table is an unknown key.
    let flat: ModalParams = toml::from_str("[frf]\nblock_len = 1024\n[fit]\nzeta_max = 0.2\nuff = true\n").unwrap();
    assert_eq!(
        (flat.frf.blows.block_len, flat.fit.selection.zeta_max, flat.fit.uff),
        (1024, 0.2, true)
    );
    assert!(toml::from_str::<ModalParams>("[frf.blows]\nblock_len = 1024\n")
        .unwrap_err()
        .to_string()
        .contains("blows"));
}
