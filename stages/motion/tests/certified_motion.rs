//! Certified motion checks (issue 11, item 3): a thin obstacle between two
//! samples of the sampled check is caught by certification, and every
//! certified motion is free under dense sampling against the raw URDF link
//! meshes and the tool's primitives, with parry directly (not the planner's
//! checks).

use nalgebra::{Point3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use spindle_geometry::capsule::Capsule;
use spindle_geometry::exact::{intersects, Placed};
use spindle_geometry::fk::fk_unchecked;
use spindle_geometry::model::RobotModel;
use spindle_geometry::urdf::{load, UrdfOptions};
use spindle_geometry::Obb;
use spindle_motion::catalog::{parse_part, ResolvedPart};
use spindle_motion::costs::movement_costs;
use spindle_motion::law::{point_to_point, spline_through, stop_at_waypoints, MotionLaw, Trajectory};
use spindle_motion::params::{Method, MotionParams};
use spindle_motion::scene::Scene;

/// A part with one fixture box `[centre, half extents]` in mm (no workpiece: no net).
fn plate_part(centre: [f64; 3], half: [f64; 3]) -> String {
    format!(
        r#"
id = "plate"
robot = "viper_s650"
[[obstacles]]
id = "plate"
role = "fixture"
shape = {{ kind = "box", center_mm = [{}, {}, {}], half_extents_mm = [{}, {}, {}] }}
[[tasks]]
id = "a"
position_mm = [450, -250, 150]
rpy_deg = [180, 0, 0]
"#,
        centre[0], centre[1], centre[2], half[0], half[1], half[2]
    )
}

fn coarse(step_deg: f64) -> MotionParams {
    MotionParams {
        method: Method::Direct,
        check_step_deg: step_deg,
        exact_phase: true,
        ..Default::default()
    }
}

/// A joint-1 sweep checked every 10 deg: a 4 mm plate where the TCP passes
/// between two samples. The sampled check passes, dense sampling finds the
/// contact, certification refuses the move (near the plate), and the
/// planner does not report the move through the plate as feasible.
#[test]
fn a_thin_plate_between_two_samples_is_refused() {
    let robot = RobotModel::shipped("viper_s650").unwrap();
    let p = coarse(10.0);
    let qa = [-0.6, 0.2, 0.4, 0.0, 0.8, 0.0];
    let qb = [0.6, 0.2, 0.4, 0.0, 0.8, 0.0];
    // Where the TCP is halfway between the two samples around mid-move.
    let probe = {
        let part = parse_part(&plate_part([0.0, 0.0, -2000.0], [1.0, 1.0, 1.0])).unwrap();
        let r = part.validate("viper_s650", &|_| None).unwrap();
        let scene = Scene::new(&robot, &r, &p).unwrap();
        let traj = point_to_point(p.law, &scene.limits, &qa, &qb);
        let n = scene.check_samples(&traj);
        let t_mid = traj.duration_s() * ((n / 2) as f64 + 0.5) / n as f64;
        let tcp = fk_unchecked(&scene.model, &traj.eval(t_mid))
            .world_from_tool
            .translation
            .vector
            * 1e3;
        (tcp, t_mid)
    };
    let part = parse_part(&plate_part([probe.0.x, probe.0.y, probe.0.z], [2.0, 2.0, 2.0])).unwrap();
    let r = part.validate("viper_s650", &|_| None).unwrap();
    let scene = Scene::new(&robot, &r, &p).unwrap();
    let traj = point_to_point(p.law, &scene.limits, &qa, &qb);
    assert!(scene.check_config(&qa, None).is_none() && scene.check_config(&qb, None).is_none());
    assert!(
        scene.trajectory_collides(&traj, None).is_none() && scene.check_trajectory(&traj, None).is_none(),
        "the sampled check must miss the plate"
    );
    let dense = (0..=4000)
        .map(|i| traj.duration_s() * i as f64 / 4000.0)
        .find(|&t| scene.check_config(&traj.eval(t), None).is_some());
    let hit_t = dense.expect("dense sampling finds the plate");
    let refused = scene
        .certify_trajectory(&traj, None)
        .expect_err("certification must refuse");
    assert!(
        refused <= hit_t + 1e-12,
        "refused at {refused} s, after the contact at {hit_t} s"
    );
    assert!(scene.motion_blocked(&traj, None).is_some());
    let (t, _, hit) = scene.check_motion(&traj, None).expect("a refusal is a hit");
    assert_eq!((t, hit.obstacle), (refused, Some(0)));
    println!(
        "plate at the TCP {:.1} s into the move: sampled check free, first contact at {hit_t:.4} s, refused at {refused:.4} s",
        probe.1
    );

    // The planner with the two configurations' tool poses as tasks.
    let pose = |q: &[f64]| {
        let t = fk_unchecked(&scene.model, q).world_from_tool;
        let (r, pi, y) = t.rotation.euler_angles();
        let v = t.translation.vector * 1e3;
        format!(
            "position_mm = [{}, {}, {}]\nrpy_deg = [{}, {}, {}]",
            v.x,
            v.y,
            v.z,
            r.to_degrees(),
            pi.to_degrees(),
            y.to_degrees()
        )
    };
    let text = plate_part([probe.0.x, probe.0.y, probe.0.z], [2.0, 2.0, 2.0]).replace(
        "[[tasks]]\nid = \"a\"\nposition_mm = [450, -250, 150]\nrpy_deg = [180, 0, 0]\n",
        &format!(
            "[[tasks]]\nid = \"a\"\n{}\n[[tasks]]\nid = \"b\"\n{}\n",
            pose(&qa),
            pose(&qb)
        ),
    );
    let mut pp = p.clone();
    pp.redundancy.steps_deg = vec![30.0];
    pp.redundancy.refine = false;
    let costs = movement_costs(&parse_part(&text).unwrap(), &robot, &pp, 1).unwrap();
    let row = &costs.rows[0];
    println!(
        "planner: feasible {}, {:.4} s at ({:.0}, {:.0}) deg, {:?}",
        row.feasible,
        row.time_s,
        row.theta_a_rad.to_degrees(),
        row.theta_b_rad.to_degrees(),
        row.reason
    );
    if row.feasible {
        let ends_a: Vec<f64> = row.joints_a_rad.clone();
        let ends_b: Vec<f64> = row.joints_b_rad.clone();
        assert!(
            ends_a
                .iter()
                .zip(&qa)
                .chain(ends_b.iter().zip(&qb))
                .any(|(x, y)| (x - y).abs() > 1e-6),
            "the move through the plate was reported feasible"
        );
    }
}

/// The raw URDF meshes of the shipped Viper's moving links, with a bounding
/// sphere each (centre and radius in the link frame), or `None` when the
/// shared robot data is absent.
fn viper_meshes() -> Option<spindle_geometry::urdf::UrdfImport> {
    let root = spindle_test_support::shared_dataset("robots/adept_viper_s650")?;
    let xml = std::fs::read_to_string(root.join("viper_s650.urdf")).unwrap();
    let resolver = |name: &str| std::fs::read(root.join(name)).map_err(|e| e.to_string());
    Some(load(&xml, "viper_s650.urdf", &resolver, &UrdfOptions::default()).unwrap())
}

/// Box top, a post behind it and a table slab (boxes only, so parry sees
/// each as an OBB), in mm: (centre, half extents).
const BOXES: [([f64; 3], [f64; 3]); 3] = [
    ([430.0, 0.0, 30.0], [60.0, 60.0, 30.0]),
    ([540.0, 0.0, 150.0], [20.0, 20.0, 150.0]),
    ([520.0, 0.0, -20.0], [260.0, 400.0, 20.0]),
];

fn boxes_part() -> String {
    let mut s = String::from("id = \"boxes\"\nrobot = \"viper_s650\"\n");
    for (k, (c, h)) in BOXES.iter().enumerate() {
        s += &format!(
            "[[obstacles]]\nid = \"b{k}\"\nrole = \"fixture\"\nshape = {{ kind = \"box\", center_mm = [{}, {}, {}], half_extents_mm = [{}, {}, {}] }}\n",
            c[0], c[1], c[2], h[0], h[1], h[2]
        );
    }
    s + "[[tasks]]\nid = \"top\"\nposition_mm = [430, 0, 60.5]\nrpy_deg = [180, 0, 0]\n"
}

/// A random motion between two free configurations: one of the motion laws,
/// straight or through a via point, or a spline through it.
fn random_motion(scene: &Scene, rng: &mut rand_chacha::ChaCha8Rng) -> Option<Trajectory> {
    let free = |q: &[f64]| scene.check_config(q, None).is_none();
    let qa: Vec<f64> = (0..6)
        .map(|j| rng.random_range(scene.q_min[j]..scene.q_max[j]) * 0.6)
        .collect();
    let qb: Vec<f64> = qa.iter().map(|v| v + rng.random_range(-0.8..0.8)).collect();
    let via: Vec<f64> = qa
        .iter()
        .zip(&qb)
        .map(|(a, b)| 0.5 * (a + b) + rng.random_range(-0.3..0.3))
        .collect();
    if !(free(&qa) && free(&qb) && free(&via)) {
        return None;
    }
    let law = if rng.random_bool(0.5) {
        MotionLaw::Cubic
    } else {
        MotionLaw::Trapezoidal
    };
    Some(match rng.random_range(0..3) {
        0 => point_to_point(law, &scene.limits, &qa, &qb),
        1 => stop_at_waypoints(law, &scene.limits, &[qa, via, qb]),
        _ => spline_through(&scene.limits, &[qa, via, qb]),
    })
}

/// A random configuration free of the scene's obstacles, within 80 % of the joint ranges.
fn free_config(scene: &Scene, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<f64> {
    loop {
        let q: Vec<f64> = (0..6)
            .map(|j| rng.random_range(scene.q_min[j]..scene.q_max[j]) * 0.8)
            .collect();
        if scene.check_config(&q, None).is_none() {
            return q;
        }
    }
}

/// The boxes with 24 small cubes on a helix among them, which moves graze.
fn boxes_and_cubes_part() -> ResolvedPart {
    let cubes = (0..24).fold(String::new(), |s, k| {
        let a = k as f64 * 0.4;
        let (x, y, z) = (480.0 * a.cos(), 480.0 * a.sin(), 150.0 + 16.0 * k as f64);
        s + &format!(
            "[[obstacles]]\nid = \"cube{k}\"\nrole = \"fixture\"\nshape = {{ kind = \"box\", center_mm = [{x}, {y}, {z}], half_extents_mm = [6, 6, 6] }}\n"
        )
    });
    parse_part(&boxes_part().replace("[[tasks]]", &(cubes + "[[tasks]]")))
        .unwrap()
        .validate("viper_s650", &|_| None)
        .unwrap()
}

/// The hinted sampled check (for callers that use only the verdict) agrees
/// with testing every sample, on moves between random free configurations
/// among the boxes and small cubes, for hints at each colliding sample and
/// its neighbours (the moves that graze a cube collide at a few samples
/// only); the time it returns is a colliding sample, and a hint at the plain
/// check's hit returns that hit.
#[test]
fn a_hinted_sampled_check_gives_the_same_verdict() {
    let robot = RobotModel::shipped("viper_s650").unwrap();
    let part = boxes_and_cubes_part();
    let p = coarse(5.0);
    let scene = Scene::new(&robot, &part, &p).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(41);
    let (mut blocked, mut free, mut grazing) = (0, 0, 0);
    for _ in 0..600 {
        let (qa, qb) = (free_config(&scene, &mut rng), free_config(&scene, &mut rng));
        let traj = point_to_point(MotionLaw::Cubic, &scene.limits, &qa, &qb);
        let (n, d) = (scene.check_samples(&traj), traj.duration_s());
        let colliding: Vec<usize> = (1..n)
            .filter(|&i| scene.check_config(&traj.eval(d * i as f64 / n as f64), None).is_some())
            .collect();
        let plain = scene.trajectory_collides(&traj, None);
        assert_eq!(plain.is_some(), !colliding.is_empty());
        let Some(t0) = plain else {
            free += 1;
            let hint = rng.random_range(0.0..1.0);
            assert_eq!(scene.trajectory_collides_from(&traj, None, hint), None);
            continue;
        };
        blocked += 1;
        grazing += usize::from(colliding.len() <= 3);
        let hints = colliding.iter().flat_map(|&c| [c - 1, c, c + 1]);
        for h in hints.chain([0, n]) {
            let t = scene
                .trajectory_collides_from(&traj, None, h as f64 / n as f64)
                .expect("a colliding move stays blocked under any hint");
            assert!(scene.check_config(&traj.eval(t), None).is_some(), "{t} s is free");
        }
        assert_eq!(scene.trajectory_collides_from(&traj, None, t0 / d), Some(t0));
    }
    println!("{blocked} blocked ({grazing} at three samples or fewer), {free} free motions");
    assert!(
        blocked >= 20 && grazing >= 5 && free >= 20,
        "{blocked} blocked, {grazing} grazing, {free} free"
    );
}

/// The sampled check for callers that read only the part of the motion hit
/// (a route's branch) names the plain check's part, at a colliding sample,
/// for hints at each colliding sample and its neighbours and at random
/// times, on moves through a via point among the boxes and cubes, split
/// into two to four parts at random times; a free move stays free.
#[test]
fn a_part_reading_sampled_check_names_the_plain_checks_part() {
    let robot = RobotModel::shipped("viper_s650").unwrap();
    let part = boxes_and_cubes_part();
    let p = coarse(5.0);
    let scene = Scene::new(&robot, &part, &p).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(43);
    let (mut blocked, mut other_part, mut free) = (0, 0, 0);
    for _ in 0..400 {
        let (qa, via, qb) = (
            free_config(&scene, &mut rng),
            free_config(&scene, &mut rng),
            free_config(&scene, &mut rng),
        );
        let traj = stop_at_waypoints(MotionLaw::Cubic, &scene.limits, &[qa, via, qb]);
        let (n, d) = (scene.check_samples(&traj), traj.duration_s());
        let mut cuts: Vec<f64> = (0..rng.random_range(1..4)).map(|_| rng.random_range(0.0..d)).collect();
        cuts.sort_by(f64::total_cmp);
        let part_of = |t: f64| cuts.partition_point(|&c| c < t);
        let plain = scene.trajectory_collides(&traj, None);
        let mut hints: Vec<f64> = (0..4).map(|_| rng.random_range(-0.1 * d..1.1 * d)).collect();
        let Some(t0) = plain else {
            free += 1;
            for h in hints {
                assert_eq!(scene.trajectory_collides_in(&traj, None, part_of, Some(h)), None);
            }
            continue;
        };
        blocked += 1;
        let colliding = (1..n).filter(|&i| scene.check_config(&traj.eval(d * i as f64 / n as f64), None).is_some());
        hints.extend(
            colliding
                .flat_map(|c| [c - 1, c, c + 1])
                .map(|i| d * i as f64 / n as f64),
        );
        for h in hints {
            let t = scene
                .trajectory_collides_in(&traj, None, part_of, Some(h))
                .expect("a colliding move stays blocked under any hint");
            assert!(scene.check_config(&traj.eval(t), None).is_some(), "{t} s is free");
            assert_eq!(
                part_of(t),
                part_of(t0),
                "hint {h} s: {t} s against the plain check's {t0} s"
            );
            other_part += usize::from(part_of(h) != part_of(t0));
        }
    }
    println!("{blocked} blocked, {free} free motions; {other_part} hints in another part than the answer");
    assert!(
        blocked >= 20 && free >= 20 && other_part >= 20,
        "{blocked} blocked, {free} free, {other_part} hints elsewhere"
    );
}

/// Every motion certified by the planner's acceptance check (sampled at 2
/// deg, then certified) is free of the boxes at 0.02 deg steps of the
/// trajectory itself (100 times finer), judged by parry on the raw link
/// meshes and on the tool's capsules; and certification refuses some motions
/// the sampled check passes.
#[test]
fn certified_motions_are_free_under_dense_sampling_on_the_raw_meshes() {
    let Some(urdf) = viper_meshes() else { return };
    let robot = RobotModel::shipped("viper_s650").unwrap();
    let part = parse_part(&boxes_part())
        .unwrap()
        .validate("viper_s650", &|_| None)
        .unwrap();
    let p = coarse(2.0);
    let scene = Scene::new(&robot, &part, &p).unwrap();
    let obbs: Vec<Obb> = BOXES
        .iter()
        .map(|(c, h)| {
            Obb::new(
                Point3::from(Vector3::from(*c) * 1e-3),
                Vector3::from(*h) * 1e-3,
                UnitQuaternion::identity(),
            )
            .unwrap()
        })
        .collect();
    // The moving links' meshes with bounding spheres (a quick, independent reject).
    let meshes: Vec<_> = urdf
        .model
        .meshes()
        .iter()
        .filter(|m| m.link.0 != 0)
        .map(|m| {
            let v = m.mesh.vertices();
            let c = v.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / v.len() as f64;
            let r = v.iter().map(|p| (p.coords - c).norm()).fold(0.0, f64::max);
            (m, Point3::from(c), r)
        })
        .collect();
    // The tool: the model's flange capsules in front of the flange, and the contact zone.
    let flange = robot.flange();
    let mut tool: Vec<Capsule> = robot
        .capsules()
        .iter()
        .filter(|c| c.link == flange && c.capsule.a.z.max(c.capsule.b.z) > 1e-6)
        .map(|c| c.capsule)
        .collect();
    let tcp = Point3::from(robot.flange_from_tool().translation.vector);
    let split = tcp - robot.flange_from_tool().rotation * Vector3::z() * (p.tool.contact_length_mm * 1e-3);
    tool.push(Capsule::new(split, tcp, p.tool.contact_radius_mm * 1e-3));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
    let (mut certified, mut refused, mut samples) = (0, 0, 0usize);
    let mut tries = 0;
    while certified < 25 && tries < 2000 {
        tries += 1;
        let Some(traj) = random_motion(&scene, &mut rng) else {
            continue;
        };
        if scene.trajectory_collides(&traj, None).is_some() {
            continue;
        }
        if scene.motion_blocked(&traj, None).is_some() {
            refused += 1;
            continue;
        }
        certified += 1;
        let n = traj.samples_for_step(0.02f64.to_radians());
        for i in 0..=n {
            let q = traj.eval(traj.duration_s() * i as f64 / n as f64);
            assert!(robot.within_limits(&q, 1e-9), "joint limits at {q:?}");
            let f = fk_unchecked(&urdf.model, &q);
            let ft = fk_unchecked(&robot, &q);
            for o in &obbs {
                for (m, c, r) in &meshes {
                    let pose = &f.world_from_link[m.link.0];
                    let centre = pose * c;
                    let local = o.world_from_box().inverse_transform_point(&centre);
                    let gap = (local.coords.abs() - o.half_extents_m).sup(&Vector3::zeros()).norm();
                    if gap > *r {
                        continue;
                    }
                    assert!(
                        !intersects(Placed::Mesh(&m.mesh, pose), Placed::Obb(o)),
                        "certified motion: link {} mesh meets {o:?} at q {q:?}",
                        m.link.0
                    );
                }
                for c in &tool {
                    let w = c.transformed(&ft.world_from_link[flange.0]);
                    assert!(
                        !intersects(Placed::Capsule(&w), Placed::Obb(o)),
                        "certified motion: tool capsule meets {o:?} at q {q:?}"
                    );
                }
            }
            samples += 1;
        }
    }
    println!("{certified} motions certified and densely checked ({samples} configurations), {refused} passed sampling but were refused");
    assert!(certified >= 25, "{certified} certified in {tries} tries");
}

/// What certification costs on the thesis cases (Test 1 pair on one
/// thread, the 4.3 matrix on two), with the counts; run under
/// `/usr/bin/time -v` for CPU time:
/// `cargo test --release -p spindle-motion --test certified_motion -- --ignored --nocapture --exact certification_cost`.
#[test]
#[ignore]
fn certification_cost() {
    use spindle_motion::scene::CertificationStats;
    let scene = |name: &str| {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../datasets/scenes/").to_string() + name;
        parse_part(&std::fs::read_to_string(&path).unwrap()).unwrap()
    };
    let mut p = MotionParams {
        method: Method::Graph,
        ..Default::default()
    };
    p.redundancy.steps_deg = vec![30.0, 5.0];
    let viper = RobotModel::shipped("viper_s650").unwrap();
    let runs = std::env::var("CERT_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    for (name, threads) in [("test1_viper.toml", 1), ("real_43_viper.toml", 2)] {
        let part = scene(name);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut s = CertificationStats::default();
        let cpu0 = process_cpu_s();
        let t0 = std::time::Instant::now();
        let mut feasible = 0;
        let mut time = 0.0;
        for _ in 0..runs {
            let c = pool.install(|| movement_costs(&part, &viper, &p, 1).unwrap());
            s.certified += c.certification.certified;
            s.refused += c.certification.refused;
            s.evaluations += c.certification.evaluations;
            s.nanos += c.certification.nanos;
            feasible = c.rows.iter().filter(|r| r.feasible).count();
            time = c.rows.iter().filter(|r| r.feasible).map(|r| r.time_s).sum::<f64>();
            assert_eq!(
                feasible,
                c.rows.len(),
                "{name}: every pair of the thesis scene has a certified motion"
            );
        }
        println!(
            "{name}: {:.1} ms wall, {:.1} ms CPU per run ({threads} threads, {runs} runs), {feasible} feasible pairs, {time:.4} s summed; per run: {} certified, {} refused, {} clearance evaluations, {:.2} ms certifying (wall, all threads)",
            t0.elapsed().as_secs_f64() * 1e3 / runs as f64,
            (process_cpu_s() - cpu0) * 1e3 / runs as f64,
            s.certified / runs as u64,
            s.refused / runs as u64,
            s.evaluations / runs as u64,
            s.nanos as f64 * 1e-6 / runs as f64
        );
    }
}

/// User plus system CPU time of this process, s (Linux `/proc/self/stat`, 100 ticks per second; 0 elsewhere).
fn process_cpu_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the parenthesised command name: utime and stime are the 11th and 12th numbers (the state is a letter).
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<f64> = rest.split_whitespace().filter_map(|x| x.parse().ok()).collect();
    f.get(10).zip(f.get(11)).map_or(0.0, |(u, s)| (u + s) / 100.0)
}

/// What certification costs on the 19-task casting (41,804 triangles, the
/// graph method, one thread), with the counts; the whole matrix under
/// `/usr/bin/time -v`:
/// `cargo test --release -p spindle-motion --test certified_motion -- --ignored --nocapture casting_certification_cost`.
#[test]
#[ignore]
fn casting_certification_cost() {
    use spindle_motion::concave_parts::{concave_variant, mesh_in_m, ConcaveParams};
    let v = concave_variant(0, &ConcaveParams::default(), 1);
    let mesh = mesh_in_m(&v.mesh_mm);
    let robot = RobotModel::shipped(&v.part.robot).unwrap();
    let mut p = MotionParams {
        method: Method::Graph,
        exact_phase: true,
        ..Default::default()
    };
    p.redundancy.steps_deg = vec![30.0, 5.0];
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let cpu0 = process_cpu_s();
    let c = pool
        .install(|| spindle_motion::costs::movement_costs_with_meshes(&v.part, &|_| Some(mesh.clone()), &robot, &p, 1))
        .unwrap();
    let s = c.certification;
    let feasible = c.rows.iter().filter(|r| r.feasible).count();
    let reachable = c.tasks.iter().filter(|t| t.reachable).count();
    println!(
        "casting: {:.2} s CPU, {feasible} of {} pairs feasible, {reachable} tasks reachable, {:.4} s summed; {} certified, {} refused, {} clearance evaluations, {:.2} s certifying",
        process_cpu_s() - cpu0,
        c.rows.len(),
        c.rows.iter().filter(|r| r.feasible).map(|r| r.time_s).sum::<f64>(),
        s.certified,
        s.refused,
        s.evaluations,
        s.nanos as f64 * 1e-9
    );
    assert_eq!((feasible, reachable), (153, 18));
}

/// What certification costs on the generated catalog (box parts, the
/// pipeline's defaults, one thread): the first `CERT_PARTS` (default 5)
/// parts of `generate_catalog <dir> 50 7 20`, with the counts:
/// `cargo test --release -p spindle-motion --test certified_motion -- --ignored --nocapture catalog_certification_cost`.
#[test]
#[ignore]
fn catalog_certification_cost() {
    use spindle_motion::generator::{generate, GeneratorParams};
    let n = std::env::var("CERT_PARTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let parts = generate(
        n,
        &GeneratorParams {
            tasks_per_part: 20,
            ..Default::default()
        },
        7,
    );
    let robot = RobotModel::shipped("viper_s650").unwrap();
    let mut p = MotionParams::default();
    p.redundancy.steps_deg = vec![30.0, 5.0];
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let cpu0 = process_cpu_s();
    let (mut s, mut feasible, mut time) = (spindle_motion::scene::CertificationStats::default(), 0, 0.0);
    for part in &parts {
        let c = pool.install(|| movement_costs(part, &robot, &p, 1)).unwrap();
        s.certified += c.certification.certified;
        s.refused += c.certification.refused;
        s.evaluations += c.certification.evaluations;
        s.nanos += c.certification.nanos;
        feasible += c.rows.iter().filter(|r| r.feasible).count();
        time += c.rows.iter().filter(|r| r.feasible).map(|r| r.time_s).sum::<f64>();
    }
    println!(
        "{n} catalog parts: {:.2} s CPU, {feasible} feasible pairs, {time:.4} s summed; {} certified, {} refused, {} clearance evaluations, {:.2} s certifying",
        process_cpu_s() - cpu0,
        s.certified,
        s.refused,
        s.evaluations,
        s.nanos as f64 * 1e-9
    );
    assert!(feasible > 0);
}

/// The first contact of the direct move between the first free
/// configurations of tasks `a` and `b` over the 30 deg grid: what
/// `costs.blocked_*` named before they named the last blocked candidate.
fn direct_contact(scene: &Scene, a: usize, b: usize) -> Option<(String, String)> {
    let grid: Vec<f64> = (0..12).map(|k| (-180.0 + 30.0 * k as f64).to_radians()).collect();
    let first = |t: usize| {
        grid.iter()
            .find_map(|&th| scene.task_configs(t, th).first().map(|c| c.q.clone()))
    };
    let (qa, qb) = (first(a)?, first(b)?);
    let traj = point_to_point(scene.params.law, &scene.limits, &qa, &qb);
    let (_, q, hit) = scene.check_motion(&traj, Some(&scene.exemption(a, b)))?;
    let d = scene.hit_detail(&q, &hit);
    Some((d.body, d.obstacle))
}

/// Issue 11, item 5: an infeasible pair names the body and obstacle that
/// blocked the last candidate its search tried. Generated part 9 (seed 7,
/// 20 tasks), pair t00-t15: every candidate is blocked and RRT-Connect
/// finds nothing; the direct move between the tasks' first free
/// configurations hits `block0` with the head, while the last candidate
/// the search found blocked hit the table with the wheel.
#[test]
fn an_infeasible_pair_names_the_contact_of_its_last_candidate() {
    use spindle_motion::generator::{generate, GeneratorParams};
    let part = generate(
        10,
        &GeneratorParams {
            tasks_per_part: 20,
            ..Default::default()
        },
        7,
    )
    .swap_remove(9);
    let robot = RobotModel::shipped("viper_s650").unwrap();
    let mut p = MotionParams::default();
    p.redundancy.steps_deg = vec![30.0, 5.0];
    let costs = movement_costs(&part, &robot, &p, 1).unwrap();
    let row = costs
        .rows
        .iter()
        .find(|r| r.task_a == "t00" && r.task_b == "t15")
        .unwrap();
    assert!(!row.feasible, "{row:?}");
    let named = (row.blocked_body.clone().unwrap(), row.blocked_obstacle.clone().unwrap());
    assert_eq!(named, ("wheel".to_string(), "table".to_string()));
    let resolved = part.validate("viper_s650", &|_| None).unwrap();
    let scene = Scene::new(&robot, &resolved, &p).unwrap();
    let index = |id: &str| resolved.tasks.iter().position(|t| t.id.0 == id).unwrap();
    let direct = direct_contact(&scene, index("t00"), index("t15")).unwrap();
    assert_eq!(direct, ("head".to_string(), "block0".to_string()));
}
