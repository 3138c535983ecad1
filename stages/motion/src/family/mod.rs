//! Part-variant families: reuse of pair results between the variants of one
//! part and between runs, with rows identical to costing each part alone.
//!
//! A pair's result (its `costs` row, via points, sampled motion and
//! redundancy history) is a deterministic function of the robot, the part's
//! mount and tool, the stage parameters and seed ([`SceneKey`]; the PRM's
//! roadmap also sees every task), its two task poses ([`SceneKey::pair`]),
//! and the verdicts of the collision checks it ran, which depend on the
//! obstacles. The obstacles are not hashed into the key: while a part is
//! costed, its scene records which own obstacle decided each check and which
//! shadow obstacle (an obstacle of another variant, [`Reuse::shadows`])
//! would have changed one ([`touch`]); the pair's [`Deps`] keep those as
//! content hashes, with the graph net's safe volume. Another part takes the
//! result ([`Deps::hold_for`]) when its obstacles differ only in obstacles
//! the recording evaluated and found untouched, in the same order: then
//! every check of the pair's computation gives the same verdict, so the
//! computation, and the rows, are the same. The RRT-Connect fallback seeds
//! from the two task poses ([`pair_stream`]), not their indices, so a
//! result that ran it serves a variant whose tasks moved up or down the
//! list too. With a steering configuration penalty (compliance `limit`
//! / `weigh`) nothing is reused: the penalty depends on per-task forces
//! outside the key.
//!
//! Families ([`assign_families`]): parts naming the same `family` in the
//! catalog, else parts with the same robot, base and tool whose obstacles
//! are mostly equal (more than half of the longer obstacle list identical,
//! element by element). A family is the unit a pipeline keeps a shared
//! [`MemStore`] and the shadow list for; whether a result serves a part is
//! decided by its key and dependencies alone.

pub mod codec;
pub mod touch;
pub mod variants;

use crate::catalog::{Obstacle, Part, PartTool, PoseSpec, ResolvedPart};
use crate::costs::{CostRow, PairMotion, ViaPointRow};
use crate::params::{Method, MotionParams};
use crate::redundancy::StepBest;
use nalgebra::Isometry3;
use serde::Serialize;
use spindle_geometry::ik::IkSolution;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, RwLock};

/// Key of one pair's candidates: everything its result depends on except
/// the obstacles ([`SceneKey`] and the two task poses).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PairKey(pub [u8; 32]);

/// Content hash of one obstacle.
pub type ObstacleHash = [u8; 32];

/// What a pair result depends on among the obstacles.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Deps {
    /// The computing part's obstacles, in order.
    pub own: Vec<ObstacleHash>,
    /// Every obstacle the recording evaluated (own and shadows), sorted.
    pub evaluated: Vec<ObstacleHash>,
    /// The obstacles that decided a check or would have changed one, sorted.
    pub touched: Vec<ObstacleHash>,
    /// The graph net's safe volume, bit for bit (its nodes follow from it).
    pub ssv: Option<[u64; 7]>,
}

impl Deps {
    /// Whether a part with obstacles `own` (in order) and safe volume `ssv`
    /// computes this result: the two obstacle lists differ only in
    /// obstacles the recording evaluated and found untouched, the common
    /// ones keep their order (which decides the first contact named), and
    /// the safe volume is the same.
    pub fn hold_for(&self, own: &[ObstacleHash], ssv: Option<[u64; 7]>) -> bool {
        if self.ssv != ssv {
            return false;
        }
        let differing = self
            .own
            .iter()
            .filter(|h| !own.contains(h))
            .chain(own.iter().filter(|h| !self.own.contains(h)));
        for h in differing {
            if self.evaluated.binary_search(h).is_err() || self.touched.binary_search(h).is_ok() {
                return false;
            }
        }
        let common_here = self.own.iter().filter(|h| own.contains(h));
        let common_there = own.iter().filter(|h| self.own.contains(h));
        common_here.eq(common_there)
    }
}

/// Everything one pair produces, in the ids of the part that computed it.
#[derive(Debug, Clone, PartialEq)]
pub struct PairResult {
    /// The `costs` row.
    pub row: CostRow,
    /// The pair's via points.
    pub via_points: Vec<ViaPointRow>,
    /// The sampled best motion, when the pair has one.
    pub motion: Option<PairMotion>,
    /// The redundancy search's per-step history.
    pub steps: Vec<StepBest>,
    /// The obstacles it depends on.
    pub deps: Deps,
}

impl PairResult {
    /// Whether the result is the one its pair computes in a part with
    /// obstacles `own` and safe volume `ssv`.
    pub fn valid_for(&self, own: &[ObstacleHash], ssv: Option<[u64; 7]>) -> bool {
        self.deps.hold_for(own, ssv)
    }
}

/// Where a reused result came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// Computed earlier in this run (another variant of the family).
    Family,
    /// Read from the run cache (a previous run of this part).
    Cache,
}

/// Pairs of one part by where their result came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PairCounts {
    /// Planned by this part.
    pub computed: usize,
    /// Taken from another variant in this run.
    pub reused: usize,
    /// Taken from the run cache.
    pub cached: usize,
}

/// A store of pair results by key, several per key (one per obstacle
/// context they were computed in), shared by threads.
pub trait PairStore: Sync {
    /// The results under `key` and where they came from.
    fn candidates(&self, key: &PairKey) -> Vec<(Arc<PairResult>, Origin)>;
    /// Offers a freshly computed result.
    fn put(&self, key: PairKey, result: Arc<PairResult>);
    /// Tells the store which of its candidates a part used.
    fn used(&self, _key: &PairKey, _result: &Arc<PairResult>, _origin: Origin) {}
    /// The family's IK memo, when the store keeps one.
    fn ik_memo(&self) -> Option<Arc<IkMemo>> {
        None
    }
}

/// Key of one IK query: the mounted robot's [`SceneKey`] and the tool pose, bit for bit.
type IkKey = ([u8; 32], [u8; 56]);

/// IK solutions by mounted robot and tool pose, shared by a family's
/// variants: `ik::solve` depends on nothing else, so a task (or departure)
/// pose that several variants share is solved once. Collision verdicts are
/// not kept here; they depend on the obstacles and stay with each scene.
#[derive(Default)]
pub struct IkMemo {
    map: RwLock<HashMap<IkKey, Arc<Vec<IkSolution>>>>,
}

impl IkMemo {
    /// The solutions of `pose` for the robot mounted under `mount`,
    /// computed by `solve` the first time (an unreachable pose has none).
    pub fn solve(
        &self,
        mount: &[u8; 32],
        pose: &Isometry3<f64>,
        solve: impl FnOnce() -> Vec<IkSolution>,
    ) -> Arc<Vec<IkSolution>> {
        let key = (*mount, pose_bits(pose));
        if let Some(s) = self.map.read().ok().and_then(|m| m.get(&key).cloned()) {
            return s;
        }
        let s = Arc::new(solve());
        if let Ok(mut m) = self.map.write() {
            m.entry(key).or_insert_with(|| s.clone());
        }
        s
    }

    /// Number of poses held.
    pub fn len(&self) -> usize {
        self.map.read().map_or(0, |m| m.len())
    }

    /// True when the memo holds nothing.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl Drop for IkMemo {
    fn drop(&mut self) {
        let map = crate::release::take_map(&mut self.map);
        let n = map.len();
        crate::release::drop_large(map, n);
    }
}

/// Results kept per key at most (the least used give way, the oldest first).
const PER_KEY: usize = 8;

/// A result held by a [`MemStore`] and how many parts took it.
struct Held {
    result: Arc<PairResult>,
    uses: AtomicU32,
}

/// An in-memory store: one family's results during a run.
#[derive(Default)]
pub struct MemStore {
    map: RwLock<HashMap<PairKey, Vec<Held>>>,
    ik: Arc<IkMemo>,
}

impl MemStore {
    /// Number of keys held.
    pub fn len(&self) -> usize {
        self.map.read().map_or(0, |m| m.len())
    }

    /// True when the store holds nothing.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every result held, by key.
    pub fn entries(&self) -> Vec<(PairKey, Arc<PairResult>)> {
        let Ok(m) = self.map.read() else {
            return Vec::new();
        };
        m.iter()
            .flat_map(|(k, v)| v.iter().map(move |h| (*k, h.result.clone())))
            .collect()
    }
}

impl Drop for MemStore {
    fn drop(&mut self) {
        let map = crate::release::take_map(&mut self.map);
        let n = map.len();
        crate::release::drop_large(map, n);
    }
}

impl PairStore for MemStore {
    fn candidates(&self, key: &PairKey) -> Vec<(Arc<PairResult>, Origin)> {
        let Ok(m) = self.map.read() else {
            return Vec::new();
        };
        m.get(key)
            .map(|v| v.iter().map(|h| (h.result.clone(), Origin::Family)).collect())
            .unwrap_or_default()
    }

    fn put(&self, key: PairKey, result: Arc<PairResult>) {
        if let Ok(mut m) = self.map.write() {
            let v = m.entry(key).or_default();
            if !v.iter().any(|h| h.result.deps == result.deps) {
                // A result that served other variants (the base's, say) outlives
                // those of one-off contexts such as a variant's own safe volume.
                if v.len() >= PER_KEY {
                    let least = (0..v.len()).min_by_key(|&i| v[i].uses.load(Ordering::Relaxed));
                    v.remove(least.unwrap_or(0));
                }
                v.push(Held {
                    result,
                    uses: AtomicU32::new(0),
                });
            }
        }
    }

    fn used(&self, key: &PairKey, result: &Arc<PairResult>, origin: Origin) {
        if origin != Origin::Family {
            return;
        }
        let Ok(m) = self.map.read() else {
            return;
        };
        if let Some(h) = m
            .get(key)
            .and_then(|v| v.iter().find(|h| Arc::ptr_eq(&h.result, result)))
        {
            h.uses.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn ik_memo(&self) -> Option<Arc<IkMemo>> {
        Some(self.ik.clone())
    }
}

/// Reuse for one part: its keys, its obstacles, the shadows to record against and the store.
pub struct Reuse<'s> {
    /// The part's scene key.
    pub scene: SceneKey,
    /// Content hashes of the part's obstacles, in order.
    pub own: Vec<ObstacleHash>,
    /// Obstacles of the family's other variants (resolved) and their hashes:
    /// recorded against, so results computed here serve those variants.
    pub shadows: Vec<(ObstacleHash, crate::catalog::PartObstacle)>,
    /// The store.
    pub store: &'s dyn PairStore,
}

impl Reuse<'_> {
    /// The key of the pair of task indices `(a, b)` of `part`.
    pub fn pair_key(&self, part: &ResolvedPart, a: usize, b: usize) -> PairKey {
        self.scene
            .pair(&part.tasks[a].world_from_tool, &part.tasks[b].world_from_tool)
    }

    /// A stored result valid for the pair under `key` in this part.
    pub fn find(&self, key: &PairKey, ssv: Option<[u64; 7]>) -> Option<(Arc<PairResult>, Origin)> {
        let found = self
            .store
            .candidates(key)
            .into_iter()
            .find(|(r, _)| r.valid_for(&self.own, ssv))?;
        self.store.used(key, &found.0, found.1);
        Some(found)
    }

    /// The family's IK memo and the key of this part's mounted robot (its
    /// scene key: robot, base, tool, parameters and seed, a superset of
    /// what IK depends on), when the store keeps a memo.
    pub fn ik_memo(&self) -> Option<(Arc<IkMemo>, [u8; 32])> {
        self.store.ik_memo().map(|m| (m, self.scene.0))
    }

    /// The dependencies of a result computed here whose checks marked `touched`.
    pub fn deps(&self, touched: &touch::Touched, ssv: Option<[u64; 7]>) -> Deps {
        let mut evaluated: Vec<ObstacleHash> = self
            .own
            .iter()
            .chain(self.shadows.iter().map(|s| &s.0))
            .copied()
            .collect();
        evaluated.sort_unstable();
        evaluated.dedup();
        let mut hit: Vec<ObstacleHash> = touched
            .own
            .iter()
            .zip(&self.own)
            .filter(|(t, _)| **t)
            .map(|(_, h)| *h)
            .chain(
                touched
                    .shadows
                    .iter()
                    .zip(&self.shadows)
                    .filter(|(t, _)| **t)
                    .map(|(_, s)| s.0),
            )
            .collect();
        hit.sort_unstable();
        hit.dedup();
        Deps {
            own: self.own.clone(),
            evaluated,
            touched: hit,
            ssv,
        }
    }
}

/// Hash of what every pair of a part depends on besides its two tasks and
/// the obstacles (those are checked per result, [`Deps`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SceneKey(pub [u8; 32]);

#[derive(Serialize)]
struct Mount<'a> {
    robot: &'a str,
    base: &'a Option<PoseSpec>,
    tool: &'a Option<PartTool>,
}

impl SceneKey {
    /// The key of `part` (as written; `resolved` is it validated) costed by
    /// a robot whose content hashes to `robot_fingerprint` under `params`
    /// and `seed`. `None` when the part cannot be serialised for hashing
    /// (then nothing is reused).
    pub fn new(
        part: &Part,
        resolved: &ResolvedPart,
        robot_fingerprint: &[u8],
        params: &MotionParams,
        seed: u64,
    ) -> Option<Self> {
        let mount = toml::to_string(&Mount {
            robot: &part.robot,
            base: &part.base,
            tool: &part.tool,
        })
        .ok()?;
        let params_text = toml::to_string(params).ok()?;
        let mut h = blake3::Hasher::new();
        // v3: the RRT-Connect fallback seeds from the task poses, not their indices.
        h.update(concat!("spindle-motion pair v3 ", env!("CARGO_PKG_VERSION")).as_bytes());
        for piece in [robot_fingerprint, mount.as_bytes(), params_text.as_bytes()] {
            h.update(&(piece.len() as u64).to_le_bytes());
            h.update(piece);
        }
        h.update(&seed.to_le_bytes());
        // The PRM samples around every task's configurations.
        if params.method == Method::Prm {
            for t in &resolved.tasks {
                h.update(&pose_bits(&t.world_from_tool));
            }
        }
        Some(Self(*h.finalize().as_bytes()))
    }

    /// The key of the pair moving from the task at `a` to the task at `b`.
    pub fn pair(&self, a: &Isometry3<f64>, b: &Isometry3<f64>) -> PairKey {
        let mut h = blake3::Hasher::new();
        h.update(&self.0);
        h.update(&pose_bits(a));
        h.update(&pose_bits(b));
        PairKey(*h.finalize().as_bytes())
    }
}

/// Content hash of each obstacle of `part` (a mesh obstacle also hashes
/// `mesh_fingerprint`, the part's mesh files); `None` when one cannot be
/// serialised.
pub fn obstacle_hashes(part: &Part, mesh_fingerprint: &[u8]) -> Option<Vec<ObstacleHash>> {
    part.obstacles
        .iter()
        .map(|o| obstacle_hash(o, mesh_fingerprint))
        .collect()
}

/// Content hash of each obstacle of `part`, a mesh obstacle also hashing
/// `mesh_content(position)` (of its resolved triangles, [`mesh_content_hash`]:
/// the same mesh in two variants hashes the same, so pairs that touch it
/// can be shared); `None` when one cannot be serialised or a mesh has no content.
pub fn obstacle_hashes_by(part: &Part, mesh_content: &dyn Fn(usize) -> Option<[u8; 32]>) -> Option<Vec<ObstacleHash>> {
    part.obstacles
        .iter()
        .enumerate()
        .map(|(i, o)| match o.shape {
            crate::catalog::Shape::Mesh { .. } => obstacle_hash(o, &mesh_content(i)?),
            _ => obstacle_hash(o, b""),
        })
        .collect()
}

/// Hash of a resolved mesh: its vertices' bits (metres, world) and triangles,
/// which decide every check against it (solid or surface follows from them).
pub fn mesh_content_hash(mesh: &spindle_geometry::exact::ExactMesh) -> [u8; 32] {
    let mut h = blake3::Hasher::new();
    h.update(b"spindle-motion mesh v1");
    h.update(&(mesh.vertices().len() as u64).to_le_bytes());
    for v in mesh.vertices() {
        for c in [v.x, v.y, v.z] {
            h.update(&c.to_bits().to_le_bytes());
        }
    }
    for t in mesh.triangles() {
        for k in t {
            h.update(&k.to_le_bytes());
        }
    }
    *h.finalize().as_bytes()
}

fn obstacle_hash(o: &Obstacle, mesh_fingerprint: &[u8]) -> Option<ObstacleHash> {
    #[derive(Serialize)]
    struct One<'a> {
        o: &'a Obstacle,
    }
    let text = toml::to_string(&One { o }).ok()?;
    let mut h = blake3::Hasher::new();
    h.update(text.as_bytes());
    if matches!(o.shape, crate::catalog::Shape::Mesh { .. }) {
        h.update(mesh_fingerprint);
    }
    Some(*h.finalize().as_bytes())
}

/// The safe volume's bits (`None` without one).
pub fn ssv_bits(ssv: Option<crate::roadmap::LineSsv>) -> Option<[u64; 7]> {
    ssv.map(|s| [s.a.x, s.a.y, s.a.z, s.b.x, s.b.y, s.b.z, s.radius_m].map(f64::to_bits))
}

/// A 64-bit stream of the pair moving from pose `a` to pose `b`, for seeding
/// its randomized planning: content, not task indices, so the same pair in
/// another variant (tasks added or removed before it) plans the same.
pub fn pair_stream(a: &Isometry3<f64>, b: &Isometry3<f64>) -> u64 {
    let mut h = blake3::Hasher::new();
    h.update(b"spindle-motion pair stream");
    h.update(&pose_bits(a));
    h.update(&pose_bits(b));
    let bytes = h.finalize();
    let mut first = [0u8; 8];
    first.copy_from_slice(&bytes.as_bytes()[..8]);
    u64::from_le_bytes(first)
}

/// The exact bits of a pose (translation, then the quaternion's coordinates).
fn pose_bits(p: &Isometry3<f64>) -> [u8; 56] {
    let mut out = [0u8; 56];
    let t = p.translation.vector;
    let q = p.rotation.coords;
    for (k, v) in [t.x, t.y, t.z, q.x, q.y, q.z, q.w].into_iter().enumerate() {
        out[8 * k..8 * k + 8].copy_from_slice(&v.to_bits().to_le_bytes());
    }
    out
}

/// The family of each part: `named:<family>` for a part naming one, else
/// `auto:<robot>:<n>` for the parts with the same robot, base and tool whose
/// obstacles share more than half of the longer list with the family's first
/// member (in the given order, so the assignment is deterministic).
pub fn assign_families(parts: &[&Part]) -> Vec<String> {
    // Per mount (robot, base, tool): the founders' obstacle hashes and their family label.
    let mut founders: HashMap<String, Vec<(Vec<[u8; 32]>, String)>> = HashMap::new();
    let mut count = 0usize;
    parts
        .iter()
        .map(|p| {
            if let Some(f) = &p.family {
                return format!("named:{f}");
            }
            let mount = toml::to_string(&Mount {
                robot: &p.robot,
                base: &p.base,
                tool: &p.tool,
            })
            .unwrap_or_default();
            let Some(hashes) = obstacle_hashes(p, b"") else {
                count += 1;
                return format!("auto:{}:{count}", p.robot);
            };
            let list = founders.entry(mount).or_default();
            let similar = |f: &Vec<[u8; 32]>| {
                let shared = hashes.iter().filter(|h| f.contains(h)).count();
                2 * shared > hashes.len().max(f.len())
            };
            if let Some((_, label)) = list.iter().find(|(f, _)| similar(f)) {
                return label.clone();
            }
            count += 1;
            let label = format!("auto:{}:{count}", p.robot);
            list.push((hashes, label.clone()));
            label
        })
        .collect()
}

#[cfg(test)]
mod certify_tests;
#[cfg(test)]
mod tests;
