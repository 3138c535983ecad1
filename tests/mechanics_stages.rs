//! End-to-end tests of the `compliance` and `underactuated` stages (issue 7):
//! the thesis' statements checked through the written tables (Mozzi axes of
//! Figures 63-68, the passive mode of eq. 62 and Figure 75, the active-mode
//! peaks of Figures 76-77, the passive swing of Figures 71-73), row errors
//! for singular configurations, bad parameters refused before anything runs,
//! and a rerun served fully from the cache.

mod common;

use arrow::array::{Array, Float64Array, Int64Array, RecordBatch, StringArray};
use common::*;
use spindle_mechanics::planar::ArmParams;
use spindle_mechanics::underactuated::passive_mode_estimate_hz;
use spindle_pipeline::tableio::read_parquet;
use std::path::Path;

/// Configuration A of 5.3.2 in degrees: arm in the x0-z0 plane (q1 = q4 = q6 = 0).
const Q_A: [f64; 6] = [0.0, -60.0, 150.0, 0.0, 40.0, 0.0];

fn rad(q: [f64; 6]) -> String {
    q.iter()
        .map(|d| d.to_radians().to_string())
        .collect::<Vec<_>>()
        .join(",")
}

/// The test configurations: the demo's plus the thesis' cases on part `thesis`.
fn configurations_csv() -> String {
    let demo = std::fs::read_to_string(repo().join("datasets/demo/configurations.csv")).unwrap();
    let mut s = String::from("part,task,theta_rad,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,force_n,equivalent_radius_m,contact_dir_x,contact_dir_y\n");
    for line in demo.lines().skip(1) {
        s.push_str(&format!("{line},,,,\n"));
    }
    let q_b = [0.0, -60.0, 150.0, 0.0, 90.0, 0.0];
    let singular = [0.0, -60.0, 150.0, 0.0, 0.0, 0.0];
    // Default contact (tool x): the force acts along tool -y = y0.
    s.push_str(&format!("thesis,fig64_y0_force,0,{},70,0.025,,\n", rad(Q_A)));
    // Tool z horizontal (q5 = 90): contact along tool y (= y0) puts the point
    // off the arm plane and the force along tool x = -z0.
    s.push_str(&format!("thesis,fig65_eccentric_z0_force,0,{},80,0.1,0,1\n", rad(q_b)));
    // Configuration A, contact along y0 at 0.12 m: an x0-z0 force off the plane.
    s.push_str(&format!("thesis,fig66_eccentric_force,0,{},60,0.12,0,1\n", rad(Q_A)));
    // q5 = 0 aligns joints 4 and 6: a wrist singularity.
    s.push_str(&format!("wrist,singular,0,{},50,0.02,,\n", rad(singular)));
    s
}

const UA_FAST: &str = "q2_points = 19\nptp = { samples = 51 }\nsweep = { points = 20 }\n";

fn pipeline(dir: &Path) -> std::path::PathBuf {
    std::fs::write(dir.join("configurations.csv"), configurations_csv()).unwrap();
    write_pipeline(
        dir,
        &format!(
            r#"[pipeline]
name = "mechanics"
out_dir = "out"
seed = 7

[sources]
burrs = {{ path = "{}" }}
configurations = {{ path = "configurations.csv" }}
viper = {{ model = "viper_s650" }}

[[stage]]
id = "forces"
kind = "deburr_forces"
inputs = {{ burrs = "burrs" }}

[[stage]]
id = "compliance"
kind = "compliance"
inputs = {{ robot = "viper", configurations = "configurations", forces = "forces" }}

[[stage]]
id = "ua"
kind = "underactuated"
{UA_FAST}"#,
            repo().join("datasets/demo/burrs.csv").display()
        ),
    )
}

fn table(path: &Path) -> RecordBatch {
    let batches = read_parquet(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    arrow::compute::concat_batches(&batches[0].schema(), &batches).unwrap()
}

fn floats(b: &RecordBatch, name: &str) -> Vec<Option<f64>> {
    let c = b.column_by_name(name).unwrap_or_else(|| panic!("column {name}"));
    let c = c.as_any().downcast_ref::<Float64Array>().unwrap();
    (0..c.len()).map(|i| (!c.is_null(i)).then(|| c.value(i))).collect()
}

fn f(b: &RecordBatch, name: &str) -> Vec<f64> {
    floats(b, name)
        .into_iter()
        .map(|v| v.unwrap_or_else(|| panic!("{name} is empty")))
        .collect()
}

fn ints(b: &RecordBatch, name: &str) -> Vec<i64> {
    let c = b
        .column_by_name(name)
        .unwrap()
        .as_any()
        .downcast_ref::<Int64Array>()
        .unwrap();
    (0..c.len()).map(|i| c.value(i)).collect()
}

fn strs(b: &RecordBatch, name: &str) -> Vec<String> {
    let c = b
        .column_by_name(name)
        .unwrap()
        .as_any()
        .downcast_ref::<StringArray>()
        .unwrap();
    (0..c.len()).map(|i| c.value(i).to_string()).collect()
}

/// A compliance row of the `thesis` part by task, as named columns.
struct Axis {
    dir: [f64; 3],
    point: [f64; 3],
    translation_m: f64,
    rotation_rad: f64,
    force: [f64; 3],
}

fn axis_of(b: &RecordBatch, task: &str) -> Axis {
    let tasks = strs(b, "task");
    let i = tasks
        .iter()
        .position(|t| t == task)
        .unwrap_or_else(|| panic!("row for {task}: {tasks:?}"));
    assert_eq!(strs(b, "axis_kind")[i], "screw", "{task}");
    let g = |n: &str| floats(b, n)[i].unwrap_or_else(|| panic!("{task}: {n} empty"));
    Axis {
        dir: [g("axis_dir_x"), g("axis_dir_y"), g("axis_dir_z")],
        point: [g("axis_point_x_m"), g("axis_point_y_m"), g("axis_point_z_m")],
        translation_m: g("axis_translation_m"),
        rotation_rad: g("rotation_rad"),
        force: [g("force_x_n"), g("force_y_n"), g("force_z_n")],
    }
}

impl Axis {
    /// The force lies along `force_dir` (of magnitude about `force_n`, along
    /// the axis `named`), the axis along `dir` (`figure`) and there is no
    /// translation along it.
    fn assert_pure_rotation(&self, (force_dir, force_n, named): ([f64; 3], f64, &str), dir: [f64; 3], figure: &str) {
        assert!(
            cross_norm(self.force, force_dir) < 1e-9 * force_n,
            "force along {named}: {:?}",
            self.force
        );
        assert!(cross_norm(self.dir, dir) < 1e-9, "{figure}: {:?}", self.dir);
        assert!(
            self.translation_m.abs() < 1e-9 * self.rotation_rad,
            "no translation along it"
        );
    }
}

fn cross_norm(a: [f64; 3], b: [f64; 3]) -> f64 {
    let c = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[test]
fn mechanics_stages_reproduce_the_thesis_statements_and_rerun_from_cache() {
    let dir = tempfile::tempdir().unwrap();
    let p = pipeline(dir.path());
    let first = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(
        code(&first),
        2,
        "the singular row is a recorded problem: {}",
        stderr(&first)
    );
    let out = dir.path().join("out");

    // Compliance (5.3.2).
    let c = table(&out.join("compliance.parquet"));
    let parts = strs(&c, "part");
    assert_eq!(
        parts.iter().filter(|p| *p != "thesis").count(),
        8,
        "every demo task has a row"
    );
    let fig64 = axis_of(&c, "fig64_y0_force");
    fig64.assert_pure_rotation(
        ([0.0, 1.0, 0.0], 70.0, "y0"),
        [0.0, 0.0, 1.0],
        "Figures 64/67: the axis of joint 1",
    );
    assert!(
        fig64.point[0].abs() < 1e-9 && fig64.point[1].abs() < 1e-9,
        "through the base: {:?}",
        fig64.point
    );

    let fig65 = axis_of(&c, "fig65_eccentric_z0_force");
    fig65.assert_pure_rotation(
        ([0.0, 0.0, 1.0], 80.0, "z0"),
        [0.0, 1.0, 0.0],
        "Figures 63/65/68: parallel to joints 2-3",
    );

    let fig66 = axis_of(&c, "fig66_eccentric_force");
    assert!(
        cross_norm(fig66.dir, [0.0, 0.0, 1.0]) > 0.05 && cross_norm(fig66.dir, [0.0, 1.0, 0.0]) > 0.05,
        "Figure 66: tilted: {:?}",
        fig66.dir
    );
    assert!(
        (fig66.translation_m / fig66.rotation_rad).abs() > 1e-3,
        "Figure 66: a translation along the axis"
    );

    // eq. 47 against finite differences of the forward kinematics alone:
    // joint torques tau_j = dP/dq_j . F (virtual work), dq_j = tau_j / k_j for
    // the compliant joints 1-3 (Table 13), dO_t = sum_j dP/dq_j dq_j.
    let model = spindle_geometry::RobotModel::shipped("viper_s650").unwrap();
    for (task, q_deg) in [
        ("fig64_y0_force", Q_A),
        ("fig65_eccentric_z0_force", [0.0, -60.0, 150.0, 0.0, 90.0, 0.0]),
        ("fig66_eccentric_force", Q_A),
    ] {
        let i = strs(&c, "task").iter().position(|t| t == task).unwrap();
        let g = |n: &str| f(&c, n)[i];
        let q: Vec<f64> = q_deg.iter().map(|d| d.to_radians()).collect();
        let contact = nalgebra::Point3::new(g("contact_x_m"), g("contact_y_m"), g("contact_z_m"));
        let force = nalgebra::Vector3::new(g("force_x_n"), g("force_y_n"), g("force_z_n"));
        let in_tool = spindle_geometry::fk::fk_tool(&model, &q).unwrap().inverse() * contact;
        let point = |q: &[f64]| spindle_geometry::fk::fk_tool(&model, q).unwrap() * in_tool;
        let mut d_ot = nalgebra::Vector3::zeros();
        for (j, k) in [12913.0, 9738.0, 10240.0].into_iter().enumerate() {
            let h = 1e-6;
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[j] += h;
            qm[j] -= h;
            let dp_dq = (point(&qp) - point(&qm)) / (2.0 * h);
            d_ot += dp_dq * (dp_dq.dot(&force) / k);
        }
        let table_d = nalgebra::Vector3::new(g("dx_m"), g("dy_m"), g("dz_m"));
        assert!(
            (table_d - d_ot).norm() < 1e-6 * d_ot.norm(),
            "{task}: table {table_d} vs finite differences {d_ot}"
        );
    }

    // 5.3.2: dO_t lies in the half-space of F, for every row.
    let (fx, fy, fz) = (f(&c, "force_x_n"), f(&c, "force_y_n"), f(&c, "force_z_n"));
    let (dx, dy, dz) = (f(&c, "dx_m"), f(&c, "dy_m"), f(&c, "dz_m"));
    for i in 0..c.num_rows() {
        assert!(
            dot([fx[i], fy[i], fz[i]], [dx[i], dy[i], dz[i]]) > 0.0,
            "row {i}: dO_t . F > 0"
        );
    }

    // Demo rows take F and R_eq from deburr_forces (the largest F of the task).
    let d = table(&out.join("deburr_forces.parquet"));
    let (dparts, dtasks, dforce) = (strs(&d, "part"), strs(&d, "task"), f(&d, "force_n"));
    let (ctasks, cforce) = (strs(&c, "task"), f(&c, "force_n"));
    for i in (0..c.num_rows()).filter(|&i| parts[i] != "thesis") {
        let expected = (0..d.num_rows())
            .filter(|&j| dparts[j] == parts[i] && dtasks[j] == ctasks[i])
            .map(|j| dforce[j])
            .fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(cforce[i], expected, "{} {}", parts[i], ctasks[i]);
    }

    // The singular configuration is refused with its condition number.
    let e = table(&out.join("errors.parquet"));
    let messages: Vec<String> = strs(&e, "message");
    let singular: Vec<_> = messages.iter().filter(|m| m.contains("task 'singular'")).collect();
    assert_eq!(singular.len(), 1, "{messages:?}");
    assert!(
        singular[0].contains("singular configuration") && singular[0].contains("condition number"),
        "{}",
        singular[0]
    );
    assert!(
        singular[0].contains("configurations.csv: data row 12"),
        "names file and row: {}",
        singular[0]
    );
    assert_eq!(messages.len(), 1, "no other problem: {messages:?}");

    // Figure 75 and eq. 62: the passive mode stays near sqrt(k3 / I3); the
    // under-actuated arm's two active modes lie above the 2-DOF arm's.
    let nf = table(&out.join("natural_frequencies.parquet"));
    let (system, q2, mode, freq) = (
        strs(&nf, "system"),
        f(&nf, "q2_rad"),
        ints(&nf, "mode"),
        f(&nf, "freq_hz"),
    );
    let estimate = passive_mode_estimate_hz(&ArmParams::default()).unwrap();
    let at = |sys: &str, q: f64, m: i64| {
        (0..nf.num_rows())
            .find(|&i| system[i] == sys && q2[i] == q && mode[i] == m)
            .map(|i| freq[i])
            .unwrap()
    };
    let mut angles: Vec<f64> = q2.clone();
    angles.sort_by(f64::total_cmp);
    angles.dedup();
    assert_eq!(angles.len(), 19);
    for &q in &angles {
        let passive = at("underactuated", q, 1);
        assert!(
            (passive - estimate).abs() < 0.01 * estimate,
            "q2 = {q}: {passive} Hz vs {estimate} Hz"
        );
        assert!(at("underactuated", q, 2) > at("fully_actuated", q, 1), "q2 = {q}");
        assert!(at("underactuated", q, 3) > at("fully_actuated", q, 2), "q2 = {q}");
    }

    // Figures 76-77: the passive joint lowers the active-mode peaks (both
    // modes at q2 = 0, the end effector's in both configurations).
    let pr = table(&out.join("peak_reduction.parquet"));
    let (pq2, joint, reduction) = (f(&pr, "q2_rad"), ints(&pr, "joint"), f(&pr, "reduction"));
    assert_eq!(pr.num_rows(), 12, "2 configurations x 2 active modes x 3 quantities");
    for i in 0..pr.num_rows() {
        if pq2[i] == 0.0 || joint[i] == 0 {
            assert!(
                reduction[i] > 0.25,
                "row {i}: q2 {} joint {} reduction {}",
                pq2[i],
                joint[i],
                reduction[i]
            );
        }
    }
    let fr = table(&out.join("forced_response.parquet"));
    let (rsys, amp3) = (strs(&fr, "system"), floats(&fr, "amp_q3_rad"));
    for i in 0..fr.num_rows() {
        assert_eq!(
            amp3[i].is_some(),
            rsys[i] == "underactuated",
            "row {i}: only the 3-DOF arm has a passive joint"
        );
    }

    // Figures 71-73: the passive joint swings far more in the fast move, and
    // every move is rest to rest from q_A to q_B of Table 16.
    let tr = table(&out.join("ptp_trajectories.parquet"));
    let (tsys, tf, time, q1, q2t, q3) = (
        strs(&tr, "system"),
        f(&tr, "t_f_s"),
        f(&tr, "time_s"),
        f(&tr, "q1_rad"),
        f(&tr, "q2_rad"),
        floats(&tr, "q3_rad"),
    );
    let swing = |t_f: f64| {
        (0..tr.num_rows())
            .filter(|&i| tsys[i] == "underactuated" && tf[i] == t_f)
            .map(|i| q3[i].unwrap().abs())
            .fold(0.0, f64::max)
    };
    assert!(
        swing(0.5) > 10.0 * swing(5.0),
        "swing {} at 0.5 s vs {} at 5 s",
        swing(0.5),
        swing(5.0)
    );
    for i in 0..tr.num_rows() {
        let (start, end) = (time[i] == 0.0, (time[i] - tf[i]).abs() < 1e-12);
        if start || end {
            let (a1, a2) = if start { (0.0f64, -120.0f64) } else { (90.0, 30.0) };
            assert!(
                (q1[i] - a1.to_radians()).abs() < 1e-9 && (q2t[i] - a2.to_radians()).abs() < 1e-9,
                "row {i}"
            );
            if let Some(q3) = q3[i] {
                assert!(q3.abs() < 1e-9, "row {i}: the passive joint rests at the ends");
            }
        }
    }

    // The plots, like the thesis' figures.
    for name in [
        "natural_frequencies.svg",
        "end_effector_paths.svg",
        "trajectory_tf_0.5s.svg",
        "response_underactuated_q2_0deg.svg",
        "response_fully_actuated_q2_90deg.svg",
    ] {
        let svg = std::fs::read_to_string(out.join("ua").join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(svg.contains("<svg"), "{name}");
    }

    // The rerun computes nothing and writes the same bytes.
    let before: Vec<Vec<u8>> = [
        "compliance",
        "natural_frequencies",
        "forced_response",
        "peak_reduction",
        "errors",
    ]
    .iter()
    .map(|t| std::fs::read(out.join(format!("{t}.parquet"))).unwrap())
    .collect();
    let second = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&second), 2, "{}", stderr(&second));
    let m = manifest(&out);
    for stage in ["forces", "compliance", "ua"] {
        assert_eq!(count(&m, stage, "computed"), 0, "{stage}");
        assert_eq!(count(&m, stage, "cached"), count(&m, stage, "items"), "{stage}");
    }
    assert_eq!(
        count(&m, "ua", "items"),
        3,
        "curve and moves, one sweep item per rest configuration"
    );
    let after: Vec<Vec<u8>> = [
        "compliance",
        "natural_frequencies",
        "forced_response",
        "peak_reduction",
        "errors",
    ]
    .iter()
    .map(|t| std::fs::read(out.join(format!("{t}.parquet"))).unwrap())
    .collect();
    assert!(before == after, "byte-identical outputs");
}

/// Asserts exit code 1, one `error:` line with every needle, and no output folder.
fn refused(stage: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("configurations.csv"), configurations_csv()).unwrap();
    let p = write_pipeline(
        dir.path(),
        &format!(
            "[pipeline]\nname = \"t\"\nout_dir = \"out\"\n\n[sources]\nconfigurations = {{ path = \"configurations.csv\" }}\nviper = {{ model = \"viper_s650\" }}\n\n{stage}"
        ),
    );
    let out = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    let err = stderr(&out);
    assert_eq!(code(&out), 1, "{err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("error: "), "{err}");
    for n in needles {
        assert!(err.contains(n), "expected '{n}' in: {err}");
    }
    assert!(!dir.path().join("out").exists(), "nothing written");
}

const COMPLIANCE: &str =
    "[[stage]]\nid = \"c\"\nkind = \"compliance\"\ninputs = { robot = \"viper\", configurations = \"configurations\" }\n";
const UA: &str = "[[stage]]\nid = \"ua\"\nkind = \"underactuated\"\n";

#[test]
fn bad_parameters_are_refused_with_one_line_before_running() {
    refused(
        &format!("{COMPLIANCE}stiffness_n_m_per_rad = [12913, 0, 10240, 1706, 336, 100]\n"),
        &["stage 'c'", "stiffness_n_m_per_rad[1] must be finite and > 0 (got 0)"],
    );
    refused(
        &format!("{COMPLIANCE}compliant_joints = [1, 6]\n"),
        &["stage 'c'", "compliant joint 6", "Table 13"],
    );
    refused(
        &format!("{COMPLIANCE}max_condition = -1\n"),
        &["max_condition must be finite and > 0"],
    );
    refused(&format!("{COMPLIANCE}stiffnes = [1]\n"), &["unknown field `stiffnes`"]);
    refused(
        &format!("{UA}ptp = {{ t_f_s = [0.5, 0] }}\n"),
        &["stage 'ua'", "ptp: t_f_s[1] must be finite and > 0 (got 0)"],
    );
    refused(&format!("{UA}ptp = {{ t_f_s = [-2] }}\n"), &["ptp: t_f_s[0]"]);
    refused(
        &format!("{UA}arm = {{ stiffness_n_m_per_rad = [1e4, 1e4, -2] }}\n"),
        &["arm: ", "stiffness_n_m_per_rad[2]"],
    );
    refused(
        &format!("{UA}arm = {{ masses_kg = [3, 0, 3] }}\n"),
        &["arm: masses_kg[1] must be finite and > 0 (got 0)"],
    );
    refused(
        &format!("{UA}sweep = {{ freq_start_hz = 10, freq_stop_hz = 5 }}\n"),
        &["sweep: ", "freq_stop_hz"],
    );
    refused(&format!("{UA}sweep = {{ points = 0 }}\n"), &["sweep: ", "points"]);
    refused(
        &format!("{UA}response_q2_deg = [0, 0]\n"),
        &["response_q2_deg: 0 is given twice"],
    );
}

#[test]
fn stages_listing_documents_both_kinds_and_their_parameters() {
    let out = spindle(&["stages", "--json"]);
    assert_eq!(code(&out), 0);
    let text = stdout(&out);
    for needle in [
        "compliance",
        "underactuated",
        "stiffness_n_m_per_rad",
        "Movement times T_f",
    ] {
        assert!(text.contains(needle), "{needle} in spindle stages --json");
    }
}

#[test]
fn measured_joint_stiffness_from_the_modal_stages_feeds_compliance() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("configurations.csv"), configurations_csv()).unwrap();
    let p = write_pipeline(
        dir.path(),
        &format!(
            r#"[pipeline]
name = "chain"
out_dir = "out"

[sources]
recordings = {{ path = "{}" }}
configurations = {{ path = "configurations.csv" }}
viper = {{ model = "viper_s650" }}

[[stage]]
id = "frf"
kind = "frf"
inputs = {{ recordings = "recordings" }}

[[stage]]
id = "modal_fit"
kind = "modal_fit"
inputs = {{ frf = "frf.frf" }}

[[stage]]
id = "joint_stiffness"
kind = "joint_stiffness"
inputs = {{ modes = "modal_fit.modes" }}

[[stage]]
id = "table_13"
kind = "compliance"
inputs = {{ robot = "viper", configurations = "configurations" }}

[[stage]]
id = "measured"
kind = "compliance"
inputs = {{ robot = "viper", configurations = "configurations", stiffness = "joint_stiffness.stiffness" }}
outputs = {{ compliance = "compliance_measured" }}
"#,
            repo().join("datasets/modal/demo_viper_t1.csv").display()
        ),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(
        code(&run),
        2,
        "only the rows without a force and the singular row fail: {}",
        stderr(&run)
    );
    let out = dir.path().join("out");
    let k = table(&out.join("stiffness.parquet"));
    let k1 = (0..k.num_rows())
        .find(|&i| ints(&k, "joint")[i] == 1)
        .map(|i| f(&k, "stiffness_n_m_per_rad")[i])
        .expect("joint 1 identified");
    let deflection = |file: &str| {
        let c = table(&out.join(file));
        let i = strs(&c, "task")
            .iter()
            .position(|t| t == "fig64_y0_force")
            .expect("fig64 row");
        f(&c, "deflection_m")[i]
    };
    // A force along y0 in configuration A loads joint 1 only (joints 2-3 are
    // parallel to it), so the deflection scales with 1 / k1.
    let ratio = deflection("compliance_measured.parquet") / deflection("compliance.parquet");
    assert!(
        (ratio - 12913.0 / k1).abs() < 1e-9,
        "ratio {ratio} vs Table 13 k1 / measured k1 = {}",
        12913.0 / k1
    );
    assert!(
        (ratio - 1.0).abs() > 1e-4,
        "the measured stiffness differs from Table 13"
    );
}

#[test]
fn bad_configuration_rows_are_row_errors_naming_the_field_and_the_rest_completes() {
    let dir = tempfile::tempdir().unwrap();
    let q = rad(Q_A);
    let csv = format!(
        "part,task,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,q7_rad,force_n,equivalent_radius_m,spin,normal_x,normal_y,normal_z\n\
         p,good,{q},,40,0.02,,,,\n\
         p,spin,{q},,40,0.02,sideways,,,\n\
         p,normal,{q},,40,0.02,,1,,\n\
         p,q7,{q},0.1,40,0.02,,,,\n\
         p,half_force,{q},,40,,,,,\n\
         p,nan_joint,{},,40,0.02,,,,\n",
        q.replacen("0", "NaN", 1)
    );
    std::fs::write(dir.path().join("configurations.csv"), csv).unwrap();
    let p = write_pipeline(
        dir.path(),
        &format!(
            "[pipeline]\nname = \"t\"\nout_dir = \"out\"\n\n[sources]\nconfigurations = {{ path = \"configurations.csv\" }}\nviper = {{ model = \"viper_s650\" }}\n\n{COMPLIANCE}"
        ),
    );
    let out = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&out), 2, "{}", stderr(&out));
    let c = table(&dir.path().join("out/compliance.parquet"));
    assert_eq!(strs(&c, "task"), vec!["good"], "the valid row of the part is computed");
    let messages = strs(&table(&dir.path().join("out/errors.parquet")), "message");
    assert_eq!(messages.len(), 5, "{messages:?}");
    for (row, task, needle) in [
        (2, "spin", "column 'spin' is 'sideways'"),
        (3, "normal", "normal_x, normal_y, normal_z"),
        (4, "q7", "7 joint values for robot viper_s650 with 6 joints"),
        (5, "half_force", "both force_n and equivalent_radius_m"),
        (6, "nan_joint", "column 'q1_rad' is NaN"),
    ] {
        let m = messages
            .iter()
            .find(|m| m.contains(&format!("task '{task}'")))
            .unwrap_or_else(|| panic!("{task}: {messages:?}"));
        assert!(m.contains(&format!("configurations.csv: data row {row} ")), "{m}");
        assert!(m.contains(needle), "expected '{needle}' in: {m}");
    }
}
