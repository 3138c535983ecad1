//! End-to-end tests of `spindle robot MODEL fk|ik` (issue 3, CLI): the JSON
//! answers agree with the geometry crate, every printed IK solution reaches
//! the requested pose, the seven URDF robots of `../shared/datasets/robots`
//! load from where they are and run both commands, and bad input gives one
//! clear line naming the file and field.

mod common;

use common::*;
use nalgebra::Isometry3;
use spindle_geometry::model::pose_from_mm_rpy_deg;
use spindle_geometry::{fk, ik, redundancy, RobotModel};
use std::path::Path;

/// Deterministic uniform numbers in [0, 1) (xorshift64*), so failures reproduce.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A configuration inside the limits, kept 5 % away from them.
    fn configuration(&mut self, model: &RobotModel) -> Vec<f64> {
        model
            .joints()
            .iter()
            .map(|j| {
                let [lo, hi] = j.limits;
                let (lo, hi) = (lo.max(-2.0 * std::f64::consts::PI), hi.min(2.0 * std::f64::consts::PI));
                lo + (hi - lo) * (0.05 + 0.9 * self.next())
            })
            .collect()
    }
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = spindle(args);
    assert_eq!(code(&out), 0, "spindle {args:?}: {}", stderr(&out));
    serde_json::from_str(&stdout(&out)).unwrap_or_else(|e| panic!("spindle {args:?}: not JSON ({e}): {}", stdout(&out)))
}

fn degrees_arg(q: &[f64]) -> String {
    q.iter()
        .map(|v| v.to_degrees().to_string())
        .collect::<Vec<_>>()
        .join(",")
}

fn pose_of(value: &serde_json::Value) -> [[f64; 4]; 4] {
    let rows = value["pose"].as_array().expect("pose rows");
    assert_eq!(rows.len(), 4);
    let mut m = [[0.0; 4]; 4];
    for (r, row) in rows.iter().enumerate() {
        let row = row.as_array().expect("row");
        assert_eq!(row.len(), 4);
        for (c, v) in row.iter().enumerate() {
            m[r][c] = v.as_f64().expect("number");
        }
    }
    m
}

fn max_diff(a: &[[f64; 4]; 4], b: &Isometry3<f64>) -> f64 {
    let h = b.to_homogeneous();
    (0..4)
        .flat_map(|r| (0..4).map(move |c| (r, c)))
        .map(|(r, c)| (a[r][c] - h[(r, c)]).abs())
        .fold(0.0, f64::max)
}

/// The `ik` arguments that request `pose` exactly: position in mm, rpy in deg.
fn ik_args(pose: &Isometry3<f64>) -> ([f64; 3], [f64; 3]) {
    let t = pose.translation.vector * 1e3;
    let (r, p, y) = pose.rotation.euler_angles();
    ([t.x, t.y, t.z], [r.to_degrees(), p.to_degrees(), y.to_degrees()])
}

fn list(v: &[f64]) -> String {
    v.iter().map(f64::to_string).collect::<Vec<_>>().join(",")
}

/// Runs `ik` for the task frame `pose` with the redundant angle `theta_deg`
/// and checks every solution's FK reaches the requested tool target to 1e-9
/// (m and rad). Returns the solutions.
fn ik_round_trip(model_arg: &str, model: &RobotModel, pose: &Isometry3<f64>, theta_deg: f64) -> Vec<Vec<f64>> {
    let (xyz, rpy) = ik_args(pose);
    let answer = ik_json(model_arg, pose, &["--theta-deg", &theta_deg.to_string()]);
    let target = redundancy::tool_target(&pose_from_mm_rpy_deg(xyz, rpy), theta_deg.to_radians());
    let solutions = answer["solutions"].as_array().expect("solutions");
    assert!(!solutions.is_empty(), "{model_arg}: no solution for a pose FK produced");
    let mut out = Vec::new();
    for s in solutions {
        let branch = s["branch"].as_str().expect("branch label");
        assert!(!branch.is_empty());
        let q: Vec<f64> = s["joints_deg"]
            .as_array()
            .expect("joints")
            .iter()
            .map(|v| v.as_f64().unwrap().to_radians())
            .collect();
        let reached = fk::fk_tool(model, &q).unwrap();
        let dp = (reached.translation.vector - target.translation.vector).norm();
        let dr = reached.rotation.angle_to(&target.rotation);
        assert!(
            dp < 1e-9 && dr < 1e-9,
            "{model_arg} branch {branch}: misses the pose by {dp:e} m, {dr:e} rad"
        );
        out.push(q);
    }
    out
}

#[test]
fn fk_of_shipped_viper_matches_the_crate_at_zero_and_random_configurations() {
    let model = RobotModel::shipped("viper_s650").unwrap();
    let mut rng = Rng(0x5eed_0001);
    let mut configurations = vec![vec![0.0; 6]];
    configurations.extend((0..5).map(|_| rng.configuration(&model)));
    for q in configurations {
        let answer = json(&["robot", "viper_s650", "fk", "--joints-deg", &degrees_arg(&q), "--json"]);
        let expected = fk::fk_tool(&model, &q).unwrap();
        let d = max_diff(&pose_of(&answer), &expected);
        assert!(d < 1e-12, "q = {q:?}: CLI pose differs from the crate's FK by {d:e}");
    }
    let text = spindle(&["robot", "viper_s650", "fk", "--joints-deg", "0,-90,180,0,45,0"]);
    assert_eq!(code(&text), 0, "{}", stderr(&text));
    assert!(stdout(&text).contains("position_mm:"), "{}", stdout(&text));
}

#[test]
fn ik_round_trip_every_printed_solution_reaches_the_pose() {
    let mut rng = Rng(0x5eed_0002);
    for name in ["viper_s650", "kuka_kr180_r2500"] {
        let model = RobotModel::shipped(name).unwrap();
        for k in 0..6 {
            let q = rng.configuration(&model);
            let pose = fk::fk_tool(&model, &q).unwrap();
            let theta = if k % 2 == 0 { 0.0 } else { 30.0 * k as f64 };
            // The task frame whose rotation by theta about its z axis is the
            // tool pose of q, so that q is among the solutions.
            let task = redundancy::tool_target(&pose, -theta.to_radians());
            let solutions = ik_round_trip(name, &model, &task, theta);
            let found = solutions
                .iter()
                .any(|s| s.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-7));
            assert!(
                found,
                "{name}: the configuration {q:?} is not among the IK solutions of its own pose"
            );
        }
    }
    let text = spindle(&[
        "robot",
        "viper_s650",
        "ik",
        "--pose-mm",
        "642.888,0,543.125",
        "--rpy-deg",
        "0,40,0",
    ]);
    assert_eq!(code(&text), 0, "{}", stderr(&text));
    assert!(
        stdout(&text).contains("front/up/noflip"),
        "branch labels in the text output: {}",
        stdout(&text)
    );
}

#[test]
fn unreachable_pose_says_by_how_much_and_exits_3() {
    let model = RobotModel::shipped("viper_s650").unwrap();
    let args = [
        "robot",
        "viper_s650",
        "ik",
        "--pose-mm",
        "2000,0,300",
        "--rpy-deg",
        "180,0,0",
        "--json",
    ];
    let out = spindle(&args);
    assert_eq!(code(&out), 3, "{}", stderr(&out));
    let answer: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(answer["solutions"].as_array().map(Vec::len), Some(0));
    let by_m = answer["unreachable_by_m"].as_f64().expect("unreachable_by_m");
    let expected = ik::solve(&model, &pose_from_mm_rpy_deg([2000.0, 0.0, 300.0], [180.0, 0.0, 0.0])).unwrap_err();
    assert_eq!(by_m, expected.by_m);
    assert!(by_m > 1.0, "2 m out is more than 1 m beyond a 0.65 m arm: {by_m}");
    let err = stderr(&out);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("out of reach by") && err.contains(" m"), "{err}");
}

#[test]
fn urdf_robots_of_the_shared_datasets_run_fk_and_ik() {
    let Some(shared) = shared_datasets() else {
        return;
    };
    let robots = [
        "abb_irb2400_12_155/irb2400_12_155.urdf",
        "adept_viper_s650/viper_s650.urdf",
        "fanuc_m10ia/m10ia.urdf",
        "franka_panda/panda.urdf",
        "kuka_kr120r2500pro/kr120r2500pro.urdf",
        "kuka_lbr_iiwa_14_r820/lbr_iiwa_14_r820.urdf",
        "ur5e/ur5e.urdf",
    ];
    let mut rng = Rng(0x5eed_0003);
    for rel in robots {
        let path = shared.join("robots").join(rel);
        if !path.is_file() {
            eprintln!("skipped {rel}: absent");
            continue;
        }
        let arg = path.to_str().unwrap();
        let model = load_urdf(&path);
        let q = rng.configuration(&model);
        let answer = json(&["robot", arg, "fk", "--joints-deg", &degrees_arg(&q), "--json"]);
        let pose = fk::fk_tool(&model, &q).unwrap();
        assert!(max_diff(&pose_of(&answer), &pose) < 1e-12, "{rel}: fk");
        ik_round_trip(arg, &model, &pose, 0.0);
    }
}

/// The URDF through the crate directly (meshes next to the file), for expected values.
fn load_urdf(path: &Path) -> RobotModel {
    let dir = path.parent().unwrap().to_path_buf();
    let xml = std::fs::read_to_string(path).unwrap();
    let resolver = |name: &str| std::fs::read(dir.join(name)).map_err(|e| e.to_string());
    spindle_geometry::urdf::load(&xml, &path.display().to_string(), &resolver, &Default::default())
        .unwrap()
        .model
}

/// Asserts exit code 1 and one `error:` line containing every needle.
fn fails(args: &[&str], needles: &[&str]) {
    let out = spindle(args);
    let err = stderr(&out);
    assert_eq!(code(&out), 1, "spindle {args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("error: "), "{err}");
    for n in needles {
        assert!(err.contains(n), "expected '{n}' in: {err}");
    }
    assert!(stdout(&out).is_empty(), "nothing on stdout: {}", stdout(&out));
}

#[test]
fn bad_model_files_name_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let viper = spindle_geometry::model::shipped_toml("viper_s650").unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let fk = |file: &str, needles: &[&str]| fails(&["robot", file, "fk", "--joints-deg", "0,0,0,0,0,0"], needles);

    let speed = viper.replacen("speed_deg_s = ", "speed_deg_s = -", 1);
    assert_ne!(speed, viper);
    let f = write("speed.toml", &speed);
    fk(&f, &[&f, "joints[0]", "speed", "must be > 0"]);

    let convention = viper.replacen("convention = \"standard\"", "convention = \"sideways\"", 1);
    assert_ne!(convention, viper, "the shipped Viper uses the standard convention");
    let f = write("convention.toml", &convention);
    fk(&f, &[&f, "sideways"]);

    let f = write("unknown.toml", &format!("colour = \"red\"\n{viper}"));
    fk(&f, &[&format!("{f}:1:"), "colour"]);

    let f = write("syntax.toml", "name = \"x\"\nconvention = = 1\n");
    fk(&f, &[&format!("{f}:2:")]);

    let urdf = r#"<robot name="r"><link name="a"><collision><geometry><mesh filename="meshes/none.stl"/></geometry></collision></link><link name="b"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#;
    let f = write("missing_mesh.urdf", urdf);
    fk(&f, &[&f, "none.stl"]);

    let f = write(
        "bad_link.urdf",
        &urdf.replace("<parent link=\"a\"/>", "<parent link=\"nowhere\"/>"),
    );
    fk(&f, &[&f, "nowhere"]);

    fk("no_such_robot", &["no_such_robot", "viper_s650"]);
}

#[test]
fn bad_arguments_give_one_clear_line() {
    fails(
        &["robot", "viper_s650", "fk", "--joints-deg", "0,0,0"],
        &["--joints-deg", "3 values", "6 joints"],
    );
    fails(
        &["robot", "viper_s650", "fk", "--joints-deg", "0,x,0,0,0,0"],
        &["--joints-deg", "value 2 'x'"],
    );
    fails(
        &["robot", "viper_s650", "ik", "--pose-mm", "1,2", "--rpy-deg", "0,0,0"],
        &["--pose-mm", "expected 3"],
    );
    fails(
        &[
            "robot",
            "viper_s650",
            "ik",
            "--pose-mm",
            "1,2,3",
            "--rpy-deg",
            "0,nan,0",
        ],
        &["--rpy-deg", "finite"],
    );
}

#[test]
fn schema_robot_prints_the_model_file_json_schema() {
    let schema = json(&["schema", "robot"]);
    assert_eq!(schema["title"], "RobotFile");
    for key in ["name", "convention", "joints", "tool", "capsules"] {
        assert!(schema["properties"][key].is_object(), "property {key}: {schema}");
    }
    let listing = stdout(&spindle(&["schema"]));
    assert!(listing.lines().any(|l| l.starts_with("robot ")), "{listing}");
}

/// A URDF robot of the shared datasets: its path as a CLI argument and the model.
fn shared_urdf(rel: &str) -> Option<(String, RobotModel)> {
    let path = shared_datasets()?.join("robots").join(rel);
    Some((path.display().to_string(), load_urdf(&path)))
}

/// `spindle robot MODEL ik --json` for the task frame `pose`, extra arguments appended.
fn ik_json(model_arg: &str, pose: &Isometry3<f64>, extra: &[&str]) -> serde_json::Value {
    let (xyz, rpy) = ik_args(pose);
    let (xyz_s, rpy_s) = (list(&xyz), list(&rpy));
    let mut args = vec![
        "robot",
        model_arg,
        "ik",
        "--pose-mm",
        &xyz_s,
        "--rpy-deg",
        &rpy_s,
        "--json",
    ];
    args.extend_from_slice(extra);
    json(&args)
}

/// [`ik_json`] for the tool pose of `q`.
fn ik_json_of(model_arg: &str, model: &RobotModel, q: &[f64], extra: &[&str]) -> serde_json::Value {
    ik_json(model_arg, &fk::fk_tool(model, q).unwrap(), extra)
}

fn joints_of(solution: &serde_json::Value) -> Vec<f64> {
    solution["joints_deg"]
        .as_array()
        .expect("joints")
        .iter()
        .map(|v| v.as_f64().unwrap().to_radians())
        .collect()
}

#[test]
fn ur5e_ik_is_closed_form_and_returns_the_source_configuration_of_every_pose() {
    let Some((arg, model)) = shared_urdf("ur5e/ur5e.urdf") else {
        return;
    };
    let arg = arg.as_str();
    let mut rng = Rng(0x5eed_0004);
    for _ in 0..40 {
        let q = rng.configuration(&model);
        let answer = ik_json_of(arg, &model, &q, &[]);
        let solver = answer["solver"].as_str().expect("solver");
        assert!(solver.starts_with("three_parallel (closed form"), "{solver}");
        let solutions = answer["solutions"].as_array().unwrap();
        // The pose went through mm and degrees in decimal: 1e-6 rad.
        let found = solutions
            .iter()
            .any(|s| joints_of(s).iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-6));
        assert!(found, "{q:?} not among {} solutions", solutions.len());
        assert!(solutions
            .iter()
            .all(|s| s["branch"].as_str().unwrap().starts_with("three_parallel:")));
    }
}

#[test]
fn seven_axis_ik_samples_the_redundant_joint_on_the_step_given() {
    let Some((arg, model)) = shared_urdf("franka_panda/panda.urdf") else {
        return;
    };
    let arg = arg.as_str();
    let q = [0.3, -0.5, 0.2, -2.0, 0.4, 1.8, -0.6];
    let coarse = ik_json_of(arg, &model, &q, &["--redundant-step-deg", "30"]);
    let fine = ik_json_of(arg, &model, &q, &["--redundant-step-deg", "5"]);
    let solver = fine["solver"].as_str().unwrap();
    assert!(solver.contains("joint 7 sampled every 5.000 deg"), "{solver}");
    let (nc, nf) = (
        coarse["solutions"].as_array().unwrap().len(),
        fine["solutions"].as_array().unwrap().len(),
    );
    assert!(nf > 2 * nc, "{nf} solutions at 5 deg, {nc} at 30 deg");
    for s in fine["solutions"].as_array().unwrap() {
        let reached = fk::fk_tool(&model, &joints_of(s)).unwrap();
        let target = fk::fk_tool(&model, &q).unwrap();
        assert!((reached.translation.vector - target.translation.vector).norm() < 1e-9);
        assert!(s["branch"].as_str().unwrap().starts_with("intersecting_axes:q7="));
    }
    fails(
        &[
            "robot",
            arg,
            "ik",
            "--pose-mm",
            "400,0,500",
            "--rpy-deg",
            "180,0,0",
            "--redundant-step-deg",
            "0",
        ],
        &["--redundant-step-deg", "angle > 0"],
    );
}

#[test]
fn singular_pose_says_so_and_labels_its_families() {
    let model = RobotModel::shipped("viper_s650").unwrap();
    let q = [0.3, -1.2, 2.0, 0.4, 0.0, 0.5];
    let answer = ik_json_of("viper_s650", &model, &q, &[]);
    assert_eq!(answer["singular"], serde_json::json!(["wrist"]), "{answer}");
    assert!(answer["solutions"]
        .as_array()
        .unwrap()
        .iter()
        .any(|s| s["branch"].as_str().unwrap().ends_with("/singular-wrist")));
    let (xyz, rpy) = ik_args(&fk::fk_tool(&model, &q).unwrap());
    let text = spindle(&[
        "robot",
        "viper_s650",
        "ik",
        "--pose-mm",
        &list(&xyz),
        "--rpy-deg",
        &list(&rpy),
    ]);
    assert_eq!(code(&text), 0, "{}", stderr(&text));
    let out = stdout(&text);
    assert!(out.contains("solver spherical_wrist (closed form)"), "{out}");
    assert!(out.contains("singular pose (wrist)"), "{out}");
}
