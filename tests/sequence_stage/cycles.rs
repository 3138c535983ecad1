//! Task time in tours, summaries and assembled cycles (thesis 4.3's top).

use super::*;

/// Tasks 12-19 (the top) of the thesis 4.3 part, with its boxes and
/// 45-degree tool head; tasks 13 and 19 grind paths of their own.
const TOP_OF_43: &str = r#"id = "top43"
robot = "viper_s650"
tool = { xyz_mm = [0, 0, 100], rpy_deg = [0, 45, 0] }

[[obstacles]]
id = "bottom"
shape = { kind = "box", center_mm = [450, 0, 39.2], half_extents_mm = [70, 80, 40.8] }

[[obstacles]]
id = "middle"
shape = { kind = "box", center_mm = [450, 0, 95], half_extents_mm = [40, 50, 15] }

[[obstacles]]
id = "pyramid"
shape = { kind = "box", center_mm = [450, 0, 120], half_extents_mm = [15, 15, 10] }

[[obstacles]]
id = "table"
role = "fixture"
shape = { kind = "half_space", plane = [0, 0, -1, 1.6] }
"#;

/// id, position (mm) and time in the task (s) of the tasks of [`TOP_OF_43`]; all point down (rpy 180, 0, 0).
const TOP_TASKS: [(&str, [f64; 3], f64); 8] = [
    ("12", [417.0, -40.0, 110.5], 0.0),
    ("13", [417.0, 40.0, 110.5], 0.25),
    ("14", [483.0, -40.0, 110.5], 0.0),
    ("15", [483.0, 40.0, 110.5], 0.0),
    ("16", [442.0, -7.0, 130.5], 0.0),
    ("17", [442.0, 7.0, 130.5], 0.0),
    ("18", [458.0, -7.0, 130.5], 0.0),
    ("19", [458.0, 7.0, 130.5], 0.4),
];

fn top_of_43_toml() -> String {
    let mut s = TOP_OF_43.to_string();
    for (id, p, d) in TOP_TASKS {
        s.push_str(&format!(
            "\n[[tasks]]\nid = \"{id}\"\nposition_mm = [{}, {}, {}]\nrpy_deg = [180, 0, 0]\n",
            p[0], p[1], p[2]
        ));
        if d > 0.0 {
            s.push_str(&format!("path = {{ duration_s = {d} }}\n"));
        }
    }
    s
}

/// Checks one assembled cycle: task times in the tour, summary and cycle
/// tables, and the MCAP's joint states and tool poses (forward kinematics of
/// the part's tool, held still during task time).
fn check_cycle(out: &Path, tours_file: &str, summary_file: &str, cycles_file: &str, mcap: &str) {
    use spindle_pipeline::mcapio::{read_messages, JointState, PoseStamped};
    let rows = tours_in(&out.join(tours_file)).remove("top43").unwrap();
    let time_of = |task: &str| TOP_TASKS.iter().find(|t| t.0 == task).unwrap().2;
    let in_tasks: f64 = TOP_TASKS.iter().map(|t| t.2).sum();
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.task_time, time_of(&r.task), "{tours_file}: time in task {}", r.task);
        if k > 0 {
            let expected = rows[k - 1].cumulative + rows[k - 1].task_time + r.leg;
            assert!(
                close(r.cumulative, expected),
                "{tours_file}: {} reached at {}, not {expected}",
                r.task,
                r.cumulative
            );
        }
    }
    let summary = out.join(summary_file);
    let col = |c: &str| f64_by_part(&summary, c)["top43"].unwrap();
    let (cycle, motion, task) = (col("cycle_time_s"), col("motion_time_s"), col("task_time_s"));
    assert!(
        close(task, in_tasks) && close(cycle, motion + in_tasks),
        "{summary_file}: {cycle} = {motion} + {task}"
    );
    let legs: f64 = rows.iter().map(|r| r.leg).sum();
    assert!(close(motion, legs), "{summary_file}: motion {motion} = the legs {legs}");
    assert!(col("lower_bound_s") <= cycle + 1e-9);

    let cycles = out.join(cycles_file);
    let ccol = |c: &str| f64_by_part(&cycles, c)["top43"].unwrap();
    assert!(
        close(ccol("cycle_time_s"), cycle),
        "{cycles_file}: the cycle of the tour"
    );
    assert!(close(ccol("task_time_s"), in_tasks), "{cycles_file}: time in tasks");
    assert!(
        (ccol("motion_time_s") - motion).abs() < 1e-6,
        "{cycles_file}: motion {} = {motion}",
        ccol("motion_time_s")
    );

    let bytes = std::fs::read(out.join(mcap)).unwrap();
    let msgs = read_messages(mcap, &bytes).unwrap();
    let joints: Vec<_> = msgs.iter().filter(|m| m.topic == "/joint_states").collect();
    let poses: Vec<_> = msgs.iter().filter(|m| m.topic == "/tool_pose").collect();
    // The rest is the Foxglove scene (trajectories' `scene`, on by default): /tf and /scene/*.
    assert!(
        msgs.iter()
            .all(|m| matches!(m.topic.as_str(), "/joint_states" | "/tool_pose" | "/tf")
                || m.topic.starts_with("/scene/")),
        "joint states, tool poses and the scene"
    );
    assert!(poses.iter().all(|m| m.schema == "geometry_msgs/msg/PoseStamped"));
    assert!(joints.iter().all(|m| m.schema == "sensor_msgs/msg/JointState"));
    let closed = rows[0].leg > 0.0;
    let n = rows.len();
    let samples = read_parquet(&out.join("motion_samples.parquet")).unwrap();
    let mut per_pair: BTreeMap<(String, String), usize> = BTreeMap::new();
    for b in &samples {
        let col = |c: &str| column::<StringArray>(&b, c);
        let (a, z) = (col("task_a"), col("task_b"));
        for i in 0..b.num_rows() {
            *per_pair
                .entry((a.value(i).to_string(), z.value(i).to_string()))
                .or_default() += 1;
        }
    }
    let legs_n = if closed { n } else { n - 1 };
    let sampled: usize = (0..legs_n)
        .map(|k| {
            let (a, z) = (rows[k].task.clone(), rows[(k + 1) % n].task.clone());
            per_pair
                .get(&(a.clone(), z.clone()))
                .or(per_pair.get(&(z, a)))
                .copied()
                .unwrap()
        })
        .sum();
    let holds = TOP_TASKS.iter().filter(|t| t.2 > 0.0).count();
    assert_eq!(
        joints.len(),
        sampled + holds,
        "{mcap}: every sample, plus one message ending each task's hold"
    );
    assert_eq!(poses.len(), joints.len(), "{mcap}: a tool pose per joint state");

    let robot = spindle_pipeline::robots::load_model("viper_s650").unwrap().model;
    let tool = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(0.0, 0.0, 0.1),
        nalgebra::UnitQuaternion::from_euler_angles(0.0, 45f64.to_radians(), 0.0),
    );
    let robot = robot.with_tool(tool, robot.r_tool_m()).unwrap();
    let states: Vec<JointState> = joints.iter().map(|m| JointState::from_cdr(&m.data).unwrap()).collect();
    for (k, (j, p)) in joints.iter().zip(&poses).enumerate() {
        let pose = PoseStamped::from_cdr(&p.data).unwrap();
        assert_eq!((pose.stamp_ns(), p.log_time_ns), (states[k].stamp_ns(), j.log_time_ns));
        assert_eq!(pose.frame_id(), "world");
        let fk = spindle_geometry::fk::fk_tool(&robot, &states[k].position).unwrap();
        let [x, y, z] = pose.position_m();
        let [qx, qy, qz, qw] = pose.orientation_xyzw();
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qw, qx, qy, qz));
        assert!(
            (fk.translation.vector - nalgebra::Vector3::new(x, y, z)).norm() < 1e-12 && q.angle_to(&fk.rotation) < 1e-9,
            "{mcap}: pose {k} is the forward kinematics of its joint state"
        );
    }
    // The cycle starts at the first task: the tool tip on its contact point, spindle axis pointing down.
    let first = TOP_TASKS.iter().find(|t| t.0 == rows[0].task).unwrap().1;
    let start = PoseStamped::from_cdr(&poses[0].data).unwrap();
    let at = nalgebra::Vector3::from(start.position_m()) - nalgebra::Vector3::from(first) * 1e-3;
    assert!(
        at.norm() < 1e-6,
        "{mcap}: the tool tip starts {} m off task {}",
        at.norm(),
        rows[0].task
    );
    let [qx, qy, qz, qw] = start.orientation_xyzw();
    let axis =
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qw, qx, qy, qz)) * nalgebra::Vector3::z();
    assert!(
        (axis + nalgebra::Vector3::z()).norm() < 1e-6,
        "{mcap}: spindle axis {axis:?}"
    );
    // During a task's time the robot holds still: two states with the same joints that far apart.
    for (id, _, d) in TOP_TASKS.iter().filter(|t| t.2 > 0.0) {
        let held = states.windows(2).any(|w| {
            w[0].position == w[1].position && (w[1].stamp_ns() as f64 - w[0].stamp_ns() as f64 - d * 1e9).abs() <= 2.0
        });
        assert!(held, "{mcap}: the robot holds still for task {id}'s {d} s");
    }
    let end_s = states.last().unwrap().stamp_ns() as f64 * 1e-9;
    assert!(
        (end_s - cycle).abs() < 1e-6,
        "{mcap}: the last state at {end_s} s ends the {cycle} s cycle"
    );
}

#[test]
fn task_time_from_task_reach_in_tours_cycles_and_a_held_still_mcap_with_tool_poses() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("parts")).unwrap();
    std::fs::write(dir.path().join("parts/top43.toml"), top_of_43_toml()).unwrap();
    std::fs::write(
        dir.path().join("ends.csv"),
        "part,kind,a,b\ntop43,start,12,\ntop43,end,19,\n",
    )
    .unwrap();
    let p = write_pipeline(
        dir.path(),
        r#"[pipeline]
name = "cycle"
out_dir = "out"
seed = 9

[sources]
parts = { path = "parts", format = "toml" }
robot = { model = "viper_s650" }
ends = { path = "ends.csv" }

[[stage]]
id = "costs"
kind = "movement_costs"
inputs = { parts = "parts", robot = "robot" }
redundancy = { steps_deg = [30, 5] }
motions = false

[[stage]]
id = "tour"
kind = "sequence"
inputs = { costs = "costs.costs", task_reach = "costs.task_reach" }

[[stage]]
id = "path"
kind = "sequence"
inputs = { costs = "costs.costs", task_reach = "costs.task_reach", constraints = "ends" }
outputs = { tours = "path_tours", tour_summary = "path_summary" }

[[stage]]
id = "cycle"
kind = "trajectories"
inputs = { tours = "tour.tours", motions = "costs.motion_samples", robot = "robot", parts = "parts" }

[[stage]]
id = "path_cycle"
kind = "trajectories"
inputs = { tours = "path.tours", motions = "costs.motion_samples", robot = "robot", parts = "parts" }
outputs = { cycles = "path_cycles" }
"#,
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 0, "{}", stderr(&run));
    let out = dir.path().join("out");
    check_cycle(
        &out,
        "tours.parquet",
        "tour_summary.parquet",
        "cycles.parquet",
        "cycle/cycle/top43.mcap",
    );
    let path = &tours_in(&out.join("path_tours.parquet"))["top43"];
    assert_eq!(
        (path[0].task.as_str(), path[7].task.as_str()),
        ("12", "19"),
        "open path 12 -> 19"
    );
    check_cycle(
        &out,
        "path_tours.parquet",
        "path_summary.parquet",
        "path_cycles.parquet",
        "path_cycle/cycle/top43.mcap",
    );
}

#[test]
fn task_time_from_the_catalog_must_agree_with_task_reach() {
    let dir = tempfile::tempdir().unwrap();
    let parts = vec![
        GenPart {
            id: "k_agree",
            points: random_points("k", 6, 61),
            infeasible: vec![],
            constraints: vec![],
        },
        GenPart {
            id: "k_clash",
            points: random_points("k", 6, 67),
            infeasible: vec![],
            constraints: vec![],
        },
    ];
    let catalog = dir.path().join("parts");
    std::fs::create_dir(&catalog).unwrap();
    let mut reach = String::from("part,task,reachable,feasible_thetas,thetas_tried,reason,task_duration_s\n");
    for p in &parts {
        let toml = catalog_toml(p, &[]).replace("id = \"k01\"\n", "id = \"k01\"\npath = { duration_s = 0.5 }\n");
        std::fs::write(catalog.join(format!("{}.toml", p.id)), toml).unwrap();
        for (t, _) in &p.points {
            let d = match (p.id, t.as_str()) {
                (_, "k01") if p.id == "k_agree" => 0.5,
                ("k_clash", "k01") => 0.7,
                _ => 0.0,
            };
            reach.push_str(&format!("{},{t},true,12,12,,{d}\n", p.id));
        }
    }
    std::fs::write(dir.path().join("costs.csv"), movement_costs_csv(&parts)).unwrap();
    std::fs::write(dir.path().join("reach.csv"), reach).unwrap();
    let p = write_pipeline(
        dir.path(),
        &sequence_toml(
            "task-times",
            "out",
            None,
            r#"costs = { path = "costs.csv" }
parts = { path = "parts", format = "toml" }
reach = { path = "reach.csv" }"#,
            r#"costs = "costs", parts = "parts", task_reach = "reach""#,
        ),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    let out = dir.path().join("out");
    let errors = errors_by_part(&out);
    assert!(
        errors["k_clash"][0].contains("reach.csv: data row 8: task_duration_s of task 'k01' is 0.7 s, the catalog")
            && errors["k_clash"][0].contains("k_clash.toml gives 0.5 s"),
        "{:?}",
        errors["k_clash"]
    );
    assert!(!errors.contains_key("k_agree"), "{errors:?}");
    let rows = &tours(&out)["k_agree"];
    for r in rows {
        assert_eq!(r.task_time, if r.task == "k01" { 0.5 } else { 0.0 }, "task {}", r.task);
    }
    let summary = out.join("tour_summary.parquet");
    let (cycle, motion, task) = (
        f64_by_part(&summary, "cycle_time_s")["k_agree"].unwrap(),
        f64_by_part(&summary, "motion_time_s")["k_agree"].unwrap(),
        f64_by_part(&summary, "task_time_s")["k_agree"].unwrap(),
    );
    assert!(
        close(task, 0.5) && close(cycle, motion + 0.5),
        "{cycle} = {motion} + {task}"
    );
    let legs: f64 = rows.iter().map(|r| r.leg).sum();
    assert!(close(legs, motion), "motion {motion} = the legs {legs}");
    for k in 1..rows.len() {
        let expected = rows[k - 1].cumulative + rows[k - 1].task_time + rows[k].leg;
        assert!(
            close(rows[k].cumulative, expected),
            "{} reached after the time in k01",
            rows[k].task
        );
    }
}
