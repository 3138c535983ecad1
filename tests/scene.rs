//! The scene written by `trajectories`: a part with a box, an STL mesh and a
//! half-space, a closed three-task tour over given pair motions (one played
//! backwards), decoded with Python's mcap + mcap-ros2-support by
//! `tests/scene_check.py`: link transforms against FK (the /tool_pose),
//! boxes, meshes and task arrows against the part files, the URDF on
//! /robot_description for a URDF robot.

mod common;
#[path = "scene_common/mod.rs"]
mod scene_common;

use common::{code, shared_datasets, spindle, stderr, write_pipeline};
use scene_common::{python_ready, scene_check};
use spindle_pipeline::mcapio::{read_messages, PoseStamped, TfMessage};
use std::path::Path;

/// A closed triangular prism in mm, as ASCII STL (8 triangles).
const PRISM_STL: &str = "solid prism
facet normal 0 0 -1
outer loop
vertex 500 -100 0
vertex 560 -100 0
vertex 500 -40 0
endloop
endfacet
facet normal 0 0 1
outer loop
vertex 500 -100 50
vertex 500 -40 50
vertex 560 -100 50
endloop
endfacet
facet normal 0 -1 0
outer loop
vertex 500 -100 0
vertex 500 -100 50
vertex 560 -100 50
endloop
endfacet
facet normal 0 -1 0
outer loop
vertex 500 -100 0
vertex 560 -100 50
vertex 560 -100 0
endloop
endfacet
facet normal -1 0 0
outer loop
vertex 500 -100 0
vertex 500 -40 0
vertex 500 -40 50
endloop
endfacet
facet normal -1 0 0
outer loop
vertex 500 -100 0
vertex 500 -40 50
vertex 500 -100 50
endloop
endfacet
facet normal 0.707 0.707 0
outer loop
vertex 560 -100 0
vertex 560 -100 50
vertex 500 -40 50
endloop
endfacet
facet normal 0.707 0.707 0
outer loop
vertex 560 -100 0
vertex 500 -40 50
vertex 500 -40 0
endloop
endfacet
endsolid prism
";

/// Writes the part, tour and motions into `dir` for `robot` and runs `trajectories`; returns the MCAP path.
fn run_scene(dir: &Path, robot_name: &str, robot_source: &str) -> std::path::PathBuf {
    std::fs::create_dir_all(dir.join("parts")).unwrap();
    std::fs::write(dir.join("parts/prism.stl"), PRISM_STL).unwrap();
    std::fs::write(
        dir.join("parts/p1.toml"),
        format!(
            r#"id = "p1"
robot = "{robot_name}"
tool = {{ xyz_mm = [0, 0, 100], rpy_deg = [0, 45, 0] }}

[[obstacles]]
id = "block"
role = "workpiece"
shape = {{ kind = "box", center_mm = [450, 0, 40], half_extents_mm = [60, 70, 40] }}

[[obstacles]]
id = "bracket"
role = "fixture"
shape = {{ kind = "mesh", path = "prism.stl" }}

[[obstacles]]
id = "table"
role = "fixture"
shape = {{ kind = "half_space", plane = [0, 0, -1, 0] }}

[[tasks]]
id = "t1"
position_mm = [389.5, 0, 40]
rpy_deg = [0, 90, 0]

[[tasks]]
id = "t2"
position_mm = [450, 0, 80.5]
rpy_deg = [180, 0, 0]

[[tasks]]
id = "t3"
position_mm = [450, 70.5, 40]
rpy_deg = [0, 90, -90]
"#
        ),
    )
    .unwrap();
    std::fs::write(
        dir.join("tours.csv"),
        "part,position,task,cluster,configuration,leg_time_s,task_time_s,cumulative_time_s\n\
         p1,0,t1,,,0.5,0.2,0.0\np1,1,t2,,,0.4,0.2,0.6\np1,2,t3,,,0.6,0.2,1.2\n",
    )
    .unwrap();
    // Pairs t1->t2, t2->t3 forward and t1->t3 (played backwards for the closing leg t3->t1).
    let configs = [
        [0.0, -1.0, 2.6, 0.0, 0.7, 0.0],
        [0.3, -0.8, 2.4, 0.2, 0.9, -0.4],
        [0.6, -1.1, 2.5, -0.3, 0.6, 0.5],
    ];
    let mut lines = String::new();
    for (a, b, duration) in [(0, 1, 0.4), (1, 2, 0.6), (0, 2, 0.5)] {
        for s in 0..5 {
            let u = s as f64 / 4.0;
            let q: Vec<f64> = (0..6)
                .map(|j| configs[a][j] + u * (configs[b][j] - configs[a][j]))
                .collect();
            lines.push_str(&format!(
                "{{\"part\":\"p1\",\"task_a\":\"t{}\",\"task_b\":\"t{}\",\"sample\":{s},\"time_s\":{},\"positions_rad\":{:?}}}\n",
                a + 1,
                b + 1,
                u * duration,
                q
            ));
        }
    }
    std::fs::write(dir.join("motions.ndjson"), lines).unwrap();
    let pipeline = write_pipeline(
        dir,
        &format!(
            r#"[pipeline]
name = "scene"
out_dir = "out"
[sources]
tours = {{ path = "tours.csv" }}
motions = {{ path = "motions.ndjson" }}
parts = {{ path = "parts", format = "toml" }}
robot = {robot_source}
[[stage]]
id = "cycle"
kind = "trajectories"
inputs = {{ tours = "tours", motions = "motions", robot = "robot", parts = "parts" }}
"#
        ),
    );
    let out = spindle(&["run", pipeline.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    dir.join("out/cycle/cycle/p1.mcap")
}

#[test]
fn scene_of_a_shipped_robot_matches_fk_and_the_part_files() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = run_scene(dir.path(), "viper_s650", r#"{ model = "viper_s650" }"#);
    // The Rust side: every /tf message names the world, every link of the model and the tool.
    let bytes = std::fs::read(&mcap).unwrap();
    let messages = read_messages("p1.mcap", &bytes).unwrap();
    let tf: Vec<TfMessage> = messages
        .iter()
        .filter(|m| m.topic == "/tf")
        .map(|m| TfMessage::from_cdr(&m.data).unwrap())
        .collect();
    assert!(
        messages.windows(2).all(|w| w[0].log_time_ns <= w[1].log_time_ns),
        "the file is in time order: the static scene at 0 comes first"
    );
    let poses = messages.iter().filter(|m| m.topic == "/tool_pose").count();
    assert_eq!(tf.len(), poses, "one transform set per tool pose");
    let children: Vec<&str> = tf[0].transforms().map(|t| t.1).collect();
    assert_eq!(
        children,
        ["base", "link1", "link2", "link3", "link4", "link5", "link6", "tool"]
    );
    let first_pose = messages.iter().find(|m| m.topic == "/tool_pose").unwrap();
    assert_eq!(PoseStamped::from_cdr(&first_pose.data).unwrap().frame_id(), "world");
    let topics: std::collections::BTreeSet<&str> = messages.iter().map(|m| m.topic.as_str()).collect();
    for t in ["/scene/robot", "/scene/part", "/scene/tasks", "/scene/tool_path"] {
        assert!(topics.contains(t), "{t} missing: {topics:?}");
    }
    assert!(!topics.contains("/robot_description"), "no URDF for a shipped model");
    if python_ready() {
        scene_check(&mcap, &["--part", dir.path().join("parts/p1.toml").to_str().unwrap()]);
    }
}

#[test]
fn scene_of_a_urdf_robot_carries_its_description() {
    let Some(shared) = shared_datasets() else {
        return;
    };
    let urdf = shared.join("robots/adept_viper_s650/viper_s650.urdf");
    let dir = tempfile::tempdir().unwrap();
    let source = format!(r#"{{ path = "{}", format = "urdf" }}"#, urdf.display());
    let mcap = run_scene(dir.path(), "adept_viper_s650", &source);
    if python_ready() {
        scene_check(
            &mcap,
            &[
                "--part",
                dir.path().join("parts/p1.toml").to_str().unwrap(),
                "--urdf",
                urdf.to_str().unwrap(),
            ],
        );
    }
}

#[test]
fn scene_can_be_turned_off() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = run_scene(dir.path(), "viper_s650", r#"{ model = "viper_s650" }"#);
    let with_scene = std::fs::read(&mcap).unwrap().len();
    let text = std::fs::read_to_string(dir.path().join("pipeline.toml")).unwrap();
    std::fs::write(
        dir.path().join("pipeline.toml"),
        text.replace(r#"kind = "trajectories""#, "kind = \"trajectories\"\nscene = false"),
    )
    .unwrap();
    let out = spindle(&["run", dir.path().join("pipeline.toml").to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    let bytes = std::fs::read(&mcap).unwrap();
    let topics: std::collections::BTreeSet<String> = read_messages("p1.mcap", &bytes)
        .unwrap()
        .into_iter()
        .map(|m| m.topic)
        .collect();
    assert_eq!(
        topics.into_iter().collect::<Vec<_>>(),
        ["/joint_states", "/tool_pose"],
        "without the scene only the joint states and tool poses (was {with_scene} bytes)"
    );
}
