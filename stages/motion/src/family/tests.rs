//! Reuse gives the rows of costing alone; the codec round-trips; families group variants.

use super::*;
use crate::catalog::TaskId;
use crate::costs::{costs_resolved, costs_reusing, PartCosts};
use crate::generator::{generate, GeneratorParams};
use crate::params::MotionParams;
use spindle_geometry::model::RobotModel;

fn sample(seed: u64) -> Part {
    let p = GeneratorParams {
        tasks_per_part: 6,
        ..Default::default()
    };
    generate(1, &p, seed).remove(0)
}

pub(super) fn params() -> MotionParams {
    let mut p = MotionParams::default();
    p.redundancy.steps_deg = vec![30.0, 5.0];
    p
}

/// Costs `part` against `store`, recording against the obstacles of `family` it lacks.
fn reusing(part: &Part, family: &[&Part], store: &dyn PairStore) -> (PartCosts, PairCounts) {
    let robot = RobotModel::shipped("viper_s650").expect("model");
    let resolved = part.validate(robot.name(), &|_| None).expect("valid");
    let scene = SceneKey::new(part, &resolved, b"viper", &params(), 7).expect("key");
    let own = obstacle_hashes(part, b"").expect("hashes");
    let mut shadows = Vec::new();
    for other in family {
        let r = other.validate(robot.name(), &|_| None).expect("valid");
        for (h, o) in obstacle_hashes(other, b"")
            .expect("hashes")
            .into_iter()
            .zip(r.obstacles)
        {
            if !own.contains(&h) && !shadows.iter().any(|s: &(ObstacleHash, _)| s.0 == h) {
                shadows.push((h, o));
            }
        }
    }
    let reuse = Reuse {
        scene,
        own,
        shadows,
        store,
    };
    costs_reusing(&resolved, &robot, &params(), 7, None, Some(&reuse)).expect("costs")
}

fn alone(part: &Part) -> PartCosts {
    let robot = RobotModel::shipped("viper_s650").expect("model");
    let resolved = part.validate(robot.name(), &|_| None).expect("valid");
    costs_resolved(&resolved, &robot, &params(), 7).expect("costs")
}

fn same(a: &PartCosts, b: &PartCosts) {
    assert_eq!(a.rows, b.rows);
    assert_eq!(a.via_points, b.via_points);
    assert_eq!(a.motions, b.motions);
    assert_eq!(a.tasks, b.tasks);
    assert_eq!(a.schedules, b.schedules);
}

#[test]
fn a_variant_with_a_task_removed_and_one_renamed_reuses_the_shared_pairs_exactly() {
    let base = sample(3);
    assert!(base.tasks.len() >= 4, "the scene has tasks to drop");
    let mut variant = base.clone();
    variant.id.0 = "variant".into();
    variant.tasks.remove(1);
    variant.tasks[0].id = TaskId("renamed".into());
    variant.connections.clear();
    let store = MemStore::default();
    let (first, c1) = reusing(&base, &[], &store);
    let n = base.tasks.len();
    assert_eq!(c1.computed, n * (n - 1) / 2);
    let (second, c2) = reusing(&variant, &[], &store);
    let m = n - 1;
    assert_eq!(
        c2.reused,
        m * (m - 1) / 2,
        "every pair of the variant is a pair of the base"
    );
    assert_eq!(c2.computed, 0);
    same(&first, &alone(&base));
    same(&second, &alone(&variant));
}

#[test]
fn a_changed_obstacle_changes_its_hash_and_the_seed_the_key() {
    let base = sample(3);
    let robot = RobotModel::shipped("viper_s650").expect("model");
    let resolved = base.validate(robot.name(), &|_| None).expect("valid");
    let mut moved = base.clone();
    if let crate::catalog::Shape::Box { center_mm, .. } = &mut moved.obstacles[0].shape {
        center_mm[0] += 0.001;
    } else {
        moved.obstacles[0].id.push('x');
    }
    let (h1, h2) = (
        obstacle_hashes(&base, b"").expect("h"),
        obstacle_hashes(&moved, b"").expect("h"),
    );
    assert_ne!(h1[0], h2[0]);
    assert_eq!(h1[1..], h2[1..]);
    let k1 = SceneKey::new(&base, &resolved, b"r", &params(), 7).expect("key");
    let k3 = SceneKey::new(&base, &resolved, b"r", &params(), 8).expect("key");
    assert_ne!(k1, k3, "the seed is part of the key");
}

#[test]
fn a_moved_fixture_reuses_only_the_pairs_it_does_not_touch_and_gives_the_rows_of_costing_alone() {
    let base = sample(5);
    let mut moved = base.clone();
    moved.id.0 = "moved".into();
    // A fixture well behind the part (beyond the graph net's reach), moved between the variants.
    let clamp = |y: f64| crate::catalog::Obstacle {
        id: "clamp".into(),
        role: crate::catalog::ObstacleRole::Fixture,
        shape: crate::catalog::Shape::Box {
            center_mm: [950.0, y, 11.6],
            half_extents_mm: [15.0, 20.0, 10.0],
            rpy_deg: None,
        },
        exempt_links: Vec::new(),
    };
    let mut base = base;
    base.obstacles.push(clamp(0.0));
    moved.obstacles.push(clamp(60.0));
    let store = MemStore::default();
    let (_, c1) = reusing(&base, &[&moved], &store);
    assert_eq!(c1.reused, 0);
    let (second, c2) = reusing(&moved, &[&base], &store);
    assert_eq!(c2.reused + c2.computed, c1.computed);
    assert!(
        c2.reused > 0,
        "a fixture far behind the part leaves some pairs untouched: {c2:?}"
    );
    same(&second, &alone(&moved));
}

#[test]
fn pair_files_round_trip_exactly() {
    let part = sample(3);
    let store = MemStore::default();
    reusing(&part, &[], &store);
    let entries = store.entries();
    assert!(!entries.is_empty());
    let back = codec::decode(&codec::encode(&entries)).expect("decodes");
    for (k, v) in &entries {
        let mut expected = (**v).clone();
        expected.row.part_id.clear();
        expected.row.task_a.clear();
        expected.row.task_b.clear();
        for p in &mut expected.via_points {
            p.part_id.clear();
            p.task_a.clear();
            p.task_b.clear();
        }
        if let Some(m) = &mut expected.motion {
            m.task_a.clear();
            m.task_b.clear();
        }
        assert_eq!(*back[k][0], expected);
    }
    let bytes = codec::encode(&entries);
    assert!(
        codec::decode(&bytes[..bytes.len() - 1]).is_none(),
        "a truncated file is no pair file"
    );
}

#[test]
fn families_follow_the_catalog_name_or_the_shared_obstacles() {
    let a = sample(3);
    let mut b = a.clone();
    b.id.0 = "b".into();
    b.tasks.pop();
    let c = sample(4);
    let mut d = a.clone();
    d.family = Some("castings".into());
    let f = assign_families(&[&a, &b, &c, &d]);
    assert_eq!(f[0], f[1], "same obstacles, fewer tasks: one family");
    assert_ne!(f[0], f[2]);
    assert_eq!(f[3], "named:castings");
}

#[test]
fn a_variant_with_tasks_removed_before_rrt_pairs_reuses_them() {
    // Variant 2 of a generated family drops two tasks of the base; the pairs
    // after them move down the task list, RRT-Connect fallbacks among them.
    let params = GeneratorParams {
        tasks_per_part: 20,
        ..Default::default()
    };
    let mut family = variants::generate_families(1, 3, &params, 7);
    let (variant, base) = (family.remove(2), family.remove(0));
    let store = MemStore::default();
    let (first, _) = reusing(&base, &[], &store);
    assert!(
        first.rows.iter().any(|r| r.method == "rrt_connect"),
        "the base has pairs only the fallback connects"
    );
    let (second, counts) = reusing(&variant, &[], &store);
    assert_eq!(counts.computed, 0, "every pair of the variant is one of the base");
    same(&second, &alone(&variant));
}

/// A store that shares only the IK memo: every pair is planned, through the memo's solutions.
struct IkOnly(Arc<IkMemo>);

impl PairStore for IkOnly {
    fn candidates(&self, _key: &PairKey) -> Vec<(Arc<PairResult>, Origin)> {
        Vec::new()
    }
    fn put(&self, _key: PairKey, _result: Arc<PairResult>) {}
    fn ik_memo(&self) -> Option<Arc<IkMemo>> {
        Some(self.0.clone())
    }
}

#[test]
fn the_ik_memo_serves_shared_task_poses_to_a_variant_and_its_rows_stay_those_of_costing_alone() {
    let base = sample(3);
    let mut variant = base.clone();
    variant.id.0 = "variant".into();
    variant.tasks.remove(1);
    variant.connections.clear();
    // A changed obstacle: the verdicts are the variant's own, the IK solutions are not affected.
    if let crate::catalog::Shape::Box { center_mm, .. } = &mut variant.obstacles[0].shape {
        center_mm[0] += 0.5;
    }
    let memo = Arc::new(IkMemo::default());
    let (first, c1) = reusing(&base, &[], &IkOnly(memo.clone()));
    let held = memo.len();
    assert!(
        held > base.tasks.len(),
        "task and departure poses at every angle visited"
    );
    let (second, c2) = reusing(&variant, &[], &IkOnly(memo.clone()));
    assert_eq!((c1.reused, c2.reused), (0, 0), "every pair planned");
    // The variant alone solves `own` poses; with the base's memo most were there already
    // (the changed obstacle sends the angle refinement to some angles of its own).
    let own = Arc::new(IkMemo::default());
    reusing(&variant, &[], &IkOnly(own.clone()));
    let new = memo.len() - held;
    assert!(
        2 * new < own.len(),
        "{new} of the variant's {} poses solved anew",
        own.len()
    );
    same(&first, &alone(&base));
    same(&second, &alone(&variant));
    // Another base pose mounts the robot elsewhere: its solutions are its own.
    let mut moved = base.clone();
    moved.id.0 = "moved".into();
    moved.base = Some(PoseSpec {
        position_mm: [0.0, 0.0, 1.0],
        rpy_deg: Some([0.0, 0.0, 0.0]),
        rotation: None,
    });
    let (third, _) = reusing(&moved, &[], &IkOnly(memo.clone()));
    assert!(memo.len() > held, "a new mount solves its poses anew");
    same(&third, &alone(&moved));
}

#[test]
fn a_shadow_marks_a_configuration_check_exactly_when_holding_it_changes_the_verdict() {
    use crate::scene::Scene;
    use rand::{Rng, SeedableRng};
    let robot = RobotModel::shipped("viper_s650").expect("model");
    let base = sample(5);
    let t = base.tasks[0].position_mm;
    // A fixture block above the first task, where perturbed task configurations pass.
    let mut held = base.clone();
    held.obstacles.push(crate::catalog::Obstacle {
        id: "block".into(),
        role: crate::catalog::ObstacleRole::Fixture,
        shape: crate::catalog::Shape::Box {
            center_mm: [t[0], t[1], t[2] + 140.0],
            half_extents_mm: [30.0, 30.0, 30.0],
            rpy_deg: None,
        },
        exempt_links: Vec::new(),
    });
    let r_base = base.validate(robot.name(), &|_| None).expect("valid");
    let r_held = held.validate(robot.name(), &|_| None).expect("valid");
    let block = r_held.obstacles.last().expect("the block").clone();
    let p = params();
    let mut capsules_only = params();
    capsules_only.exact_phase = false;
    let recording = Scene::new(&robot, &r_base, &p)
        .expect("scene")
        .with_shadows(vec![block]);
    let holding = Scene::new(&robot, &r_held, &p).expect("scene");
    let base_capsules = Scene::new(&robot, &r_base, &capsules_only).expect("scene");
    let held_capsules = Scene::new(&robot, &r_held, &capsules_only).expect("scene");
    let starts: Vec<Vec<f64>> = (0..base.tasks.len())
        .flat_map(|k| recording.task_ik_checked(k, 0.0).into_iter().map(|(q, _)| q))
        .collect();
    assert!(!starts.is_empty(), "the tasks have IK solutions");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let (mut changed, mut cleared_by_hulls) = (0, 0);
    for i in 0..4000 {
        let q: Vec<f64> = starts[i % starts.len()]
            .iter()
            .map(|v| v + rng.random_range(-0.5..0.5))
            .collect();
        let (verdict, touched) = recording.record(|| recording.check_config(&q, None));
        let marked = touched.shadows.first().copied().unwrap_or(false);
        let held_verdict = holding.check_config(&q, None);
        if held_verdict != verdict {
            changed += 1;
            assert!(marked, "holding the block changes the check at {q:?}, unmarked");
        }
        if verdict.is_none() {
            assert_eq!(
                marked,
                held_verdict.is_some(),
                "a free check is marked iff the block hits, at {q:?}"
            );
            let capsule_hit =
                base_capsules.check_config(&q, None).is_none() && held_capsules.check_config(&q, None).is_some();
            if capsule_hit && held_verdict.is_none() {
                cleared_by_hulls += 1;
            }
        }
    }
    assert!(changed > 0, "some configurations meet the block");
    assert!(
        cleared_by_hulls > 0,
        "some capsule hits of the block are cleared by the hulls, and left unmarked"
    );
}

#[test]
fn a_full_store_keeps_the_results_variants_took_and_drops_the_oldest_unused_one() {
    let store = MemStore::default();
    reusing(&sample(3), &[], &store);
    let (key, base) = store.entries().swap_remove(0);
    // One-off contexts of the same pair: the result under other safe volumes.
    let one_off = |k: u64| {
        let mut r = (*base).clone();
        r.deps.ssv = Some([k; 7]);
        Arc::new(r)
    };
    let held = |store: &MemStore, r: &Arc<PairResult>| store.candidates(&key).iter().any(|(c, _)| Arc::ptr_eq(c, r));
    let fresh = MemStore::default();
    fresh.put(key, base.clone());
    fresh.used(&key, &base, Origin::Family);
    let first = one_off(1);
    fresh.put(key, first.clone());
    for k in 2..PER_KEY as u64 {
        fresh.put(key, one_off(k));
    }
    assert_eq!(fresh.candidates(&key).len(), PER_KEY);
    assert!(held(&fresh, &base) && held(&fresh, &first));
    fresh.put(key, one_off(100));
    assert_eq!(fresh.candidates(&key).len(), PER_KEY);
    assert!(held(&fresh, &base), "the result a variant took stays");
    assert!(!held(&fresh, &first), "the oldest result nobody took gives way");
}
