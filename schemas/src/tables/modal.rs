//! Tables of the modal stages (thesis 5.2, Tables 12-14): FRFs with
//! coherence, the fate of every blow, identified modes, mode shapes (LSFD
//! residues) and joint stiffness k = (2 pi f)^2 I.

use crate::ColType::{Boolean, Float64, Int64, Utf8};
use crate::{col, opt, Role, TableDef};

/// The modal tables.
pub static TABLES: &[TableDef] = &[
    TableDef {
        name: "frf",
        version: 1,
        role: Role::Output,
        doc: "one row per recording, FRF channel and frequency line: H1/H2/Hv averaged over blows, or a measured FRF passed through",
        columns: &[
            col("recording", Utf8, "recording (test) name: file stem, or the folder name for measured FRF exports"),
            col("channel", Utf8, "response channel acc_<point>_<axis>"),
            col("reference", Utf8, "reference (excitation) point and direction acc_<point>_<axis>"),
            col("freq_hz", Float64, "frequency line [Hz]"),
            col("real", Float64, "real part of H, in the unit of `frf_kind` per N"),
            col("imag", Float64, "imaginary part of H"),
            opt("coherence", Float64, "ordinary coherence in [0, 1]; empty for measured FRFs that carry none"),
            col("frf_kind", Utf8, "accelerance ((m/s^2)/N), mobility ((m/s)/N) or receptance (m/N)"),
            opt("force_psd_n2", Float64, "averaged force autospectrum [N^2 per line] (time data only): the hammer's usable band"),
            col("window_decay_per_s", Float64, "decay rate an exponential window added to every pole [1/s]; removed from fitted damping"),
        ],
    },
    TableDef {
        name: "blows",
        version: 1,
        role: Role::Output,
        doc: "one row per blow of a time-data recording: used, or rejected with the reason (double hit, clipping, short block)",
        columns: &[
            col("recording", Utf8, "recording name"),
            col("blow", Int64, "1-based blow number"),
            col("start_sample", Int64, "first sample of the blow's block"),
            col("trigger_sample", Int64, "sample where the force crossed the trigger level"),
            col("peak_force_n", Float64, "largest force of the blow [N]"),
            col("accepted", Boolean, "whether the blow entered the FRF average"),
            opt("rejection", Utf8, "why the blow was rejected; empty when accepted"),
        ],
    },
    TableDef {
        name: "modes",
        version: 1,
        role: Role::Output,
        doc: "one row per identified physical mode of a recording (pLSCF stabilization, automatic selection, ML refinement)",
        columns: &[
            col("recording", Utf8, "recording name"),
            col("mode", Int64, "mode number, 1-based in increasing frequency"),
            col("freq_hz", Float64, "natural frequency [Hz]"),
            col("zeta", Float64, "damping ratio (fraction of critical; exponential window removed)"),
            col("stability", Float64, "fraction of model orders, from its first stable appearance on, in which the pole is stable"),
            col("stable_orders", Int64, "number of model orders in which the pole is stable"),
            col("fit_error", Float64, "relative error of the synthesized FRFs around the mode (f (1 +- 3 zeta))"),
        ],
    },
    TableDef {
        name: "mode_shapes",
        version: 1,
        role: Role::Output,
        doc: "one row per mode and FRF channel: LSFD residue and real normalised shape component",
        columns: &[
            col("recording", Utf8, "recording name"),
            col("mode", Int64, "mode number, 1-based"),
            col("channel", Utf8, "response channel acc_<point>_<axis>"),
            col("reference", Utf8, "reference channel acc_<point>_<axis>"),
            col("residue_re", Float64, "real part of the residue (receptance form) [m/N s^-1]"),
            col("residue_im", Float64, "imaginary part of the residue"),
            col("shape", Float64, "real normalised shape component (largest magnitude = 1)"),
        ],
    },
    TableDef {
        name: "stiffness",
        version: 1,
        role: Role::Output,
        doc: "one row per recording and joint: k = (2 pi f)^2 I from the mode the joint dominates (thesis 5.2.2, Table 13)",
        columns: &[
            col("recording", Utf8, "recording name"),
            col("joint", Int64, "joint number, 1-based"),
            col("mode", Int64, "mode number used"),
            col("freq_hz", Float64, "natural frequency of that mode [Hz]"),
            col("zeta", Float64, "its damping ratio"),
            col("inertia_kg_m2", Float64, "inertia seen by the joint in the test configuration [kg m^2]"),
            col("stiffness_nm_per_rad", Float64, "joint stiffness k [N m/rad]"),
            col("compliance_rad_per_nm", Float64, "joint compliance 1/k [rad/(N m)]"),
        ],
    },
];
