//! Family reuse for `movement_costs`: one in-memory pair store per family of
//! part variants while its members are costed
//! (named in the catalog or found by
//! `spindle_motion::family::assign_families`; the member that starts
//! first leads, on a pool of its own, and the others wait for it, so they
//! reuse its pairs instead of planning them beside it),
//! the family's other obstacles as each part's shadows (recorded against,
//! so a pair computed by one variant serves the variants whose differing
//! obstacles it does not touch), and per part a pair file in
//! the run cache (`.spindle-cache/pairs/<stage>/<hash of the part id>.bin`)
//! holding the keys and results of its pairs (zstd-compressed), so a rerun of a changed part
//! recomputes only the pairs whose key changed. The rows are those of
//! costing every part alone; only the manifest's counts
//! (`pairs_computed`, `pairs_reused`: from another variant in this run,
//! `pairs_cached`: from the part's previous run) depend on the schedule.

use super::movement_costs::{one_line, CatalogStage, ResolvedItem};
use rayon::prelude::*;
use spindle_motion::catalog::PartObstacle;
use spindle_motion::costs::{costs_reusing, PartCosts};
use spindle_motion::family::ssv_bits;
use spindle_motion::family::{
    assign_families, codec, mesh_content_hash, obstacle_hashes_by, IkMemo, MemStore, ObstacleHash, Origin, PairKey,
    PairResult, PairStore, Reuse, SceneKey,
};
use spindle_motion::params::MotionParams;
use spindle_motion::roadmap::ssv_of;
use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, OnceLock};

/// The families of a stage's parts and their stores.
pub(super) struct FamilyReuse {
    /// Family label per item.
    families: Vec<Option<String>>,
    /// Obstacle hashes per item (loaded parts).
    obstacles: Vec<Option<Vec<ObstacleHash>>>,
    /// Items alone in their family: no other member needs their hashes
    /// early, so they come from the item's own resolution when it is costed.
    alone: Vec<bool>,
    /// Per family, its distinct obstacles: hash, owning item and position
    /// there, and the safe volumes of the parts holding it.
    unions: HashMap<String, Vec<Member>>,
    /// The graph net's safe volume of each item (`None`: the part does not validate).
    ssv: Vec<Option<Option<[u64; 7]>>>,
    /// Shadow obstacles resolved so far, by hash (`None`: its part did not validate).
    resolved: Mutex<HashMap<ObstacleHash, Option<PartObstacle>>>,
    /// Live stores by family, with the tick of their last use (least recently used evicted).
    stores: Mutex<(u64, HashMap<String, (u64, Arc<MemStore>)>)>,
    /// Stores kept at most: the families in flight on the pool, and some.
    capacity: usize,
    /// Per family, its members not yet costed: the store of a family whose
    /// last member is done is dropped (memory follows the families in
    /// flight, not the catalog).
    remaining: Mutex<HashMap<String, usize>>,
    /// Per family, its leaders in progress and whether one is done: the
    /// other members wait for them, so they reuse their pairs instead of
    /// planning the same ones beside them.
    leaders: Mutex<HashMap<String, (usize, bool)>>,
    /// Signalled when a leader is done.
    leader_done: Condvar,
    /// The pool a leader's pairs run on, as many threads as the stage's
    /// (`None`: it could not be built; then no member waits).
    leader_pool: OnceLock<Option<rayon::ThreadPool>>,
    dir: PathBuf,
    force: bool,
    computed: AtomicU64,
    reused: AtomicU64,
    cached: AtomicU64,
}

/// A distinct obstacle of a family: its hash, the item holding it first and
/// its position there, and the safe volumes of the parts holding it.
type Member = (ObstacleHash, usize, usize, BTreeSet<Option<[u64; 7]>>);

/// A part's view: its family's store first, then its previous run's pair
/// file; everything it gets or computes is kept for its new pair file.
struct PartStore<'a> {
    family: &'a MemStore,
    previous: HashMap<PairKey, Vec<Arc<PairResult>>>,
    seen: Mutex<Vec<(PairKey, Arc<PairResult>)>>,
}

impl PairStore for PartStore<'_> {
    fn candidates(&self, key: &PairKey) -> Vec<(Arc<PairResult>, Origin)> {
        let mut found = self.family.candidates(key);
        if let Some(v) = self.previous.get(key) {
            found.extend(v.iter().map(|r| (r.clone(), Origin::Cache)));
        }
        found
    }

    fn used(&self, key: &PairKey, result: &Arc<PairResult>, origin: Origin) {
        if let Ok(mut s) = self.seen.lock() {
            s.push((*key, result.clone()));
        }
        match origin {
            Origin::Family => self.family.used(key, result, origin),
            // A later variant of the family may use it too.
            Origin::Cache => self.family.put(*key, result.clone()),
        }
    }

    fn put(&self, key: PairKey, result: Arc<PairResult>) {
        if let Ok(mut s) = self.seen.lock() {
            s.push((key, result.clone()));
        }
        self.family.put(key, result);
    }

    fn ik_memo(&self) -> Option<Arc<IkMemo>> {
        self.family.ik_memo()
    }
}

impl FamilyReuse {
    /// Families of the loaded parts of `catalog`; pair files under `dir`
    /// (not read with `force`); with `enabled = false` every pair is computed.
    pub fn new(catalog: &CatalogStage, dir: &Path, force: bool, enabled: bool, graph: bool) -> Self {
        let loaded: Vec<(usize, &spindle_motion::catalog::Part)> = (0..catalog.items.len())
            .filter_map(|i| catalog.loaded(i).map(|(p, _)| (i, p)))
            .collect();
        let labels = assign_families(&loaded.iter().map(|(_, p)| *p).collect::<Vec<_>>());
        let mut families = vec![None; catalog.items.len()];
        let mut obstacles = vec![None; catalog.items.len()];
        let mut unions: HashMap<String, Vec<Member>> = HashMap::new();
        let mut ssv = vec![None; catalog.items.len()];
        // Members per family, each loaded part one (no family without reuse).
        let mut remaining: HashMap<String, usize> = HashMap::new();
        for label in labels.iter().filter(|_| enabled) {
            *remaining.entry(label.clone()).or_default() += 1;
        }
        let mut alone = vec![false; catalog.items.len()];
        // Each part is resolved once (a mesh part's exact mesh is the dear
        // part), in parallel, and dropped at once: the catalog may be large.
        let keys: Vec<_> = loaded
            .par_iter()
            .zip(&labels)
            .filter(|_| enabled)
            .map(|(&(i, part), label)| {
                if remaining[label] == 1 {
                    return None;
                }
                let resolved = std::cell::OnceCell::new();
                let resolved = || resolved.get_or_init(|| catalog.resolved_obstacles(i)).as_deref();
                let hashes = part_obstacle_hashes(part, resolved);
                // Only the graph method's net depends on the safe volume.
                let volume = match graph {
                    true => resolved().map(|o| ssv_bits(ssv_of(o))),
                    false => Some(None),
                };
                Some((hashes, volume))
            })
            .collect();
        for (((i, _), label), key) in loaded.into_iter().zip(labels).zip(keys) {
            let Some((hashes, volume)) = key else {
                alone[i] = true;
                families[i] = Some(label);
                continue;
            };
            ssv[i] = volume;
            if let (Some(hashes), Some(volume)) = (&hashes, volume) {
                let union = unions.entry(label.clone()).or_default();
                for (pos, h) in hashes.iter().enumerate() {
                    match union.iter_mut().find(|u| u.0 == *h) {
                        Some(u) => {
                            u.3.insert(volume);
                        }
                        None => union.push((*h, i, pos, BTreeSet::from([volume]))),
                    }
                }
            }
            obstacles[i] = hashes;
            families[i] = Some(label);
        }
        Self {
            remaining: Mutex::new(remaining),
            leaders: Mutex::new(HashMap::new()),
            leader_done: Condvar::new(),
            leader_pool: OnceLock::new(),
            families,
            obstacles,
            alone,
            unions,
            ssv,
            resolved: Mutex::new(HashMap::new()),
            stores: Mutex::new((0, HashMap::new())),
            capacity: 4 * rayon::current_num_threads().max(1),
            dir: dir.to_path_buf(),
            force,
            computed: AtomicU64::new(0),
            reused: AtomicU64::new(0),
            cached: AtomicU64::new(0),
        }
    }

    fn store(&self, family: &str) -> Arc<MemStore> {
        let mut guard = self.stores.lock().unwrap_or_else(|e| e.into_inner());
        let (tick, map) = &mut *guard;
        *tick += 1;
        let now = *tick;
        if let Some((used, s)) = map.get_mut(family) {
            *used = now;
            return s.clone();
        }
        if map.len() >= self.capacity {
            if let Some(oldest) = map.iter().min_by_key(|(_, (used, _))| *used).map(|(k, _)| k.clone()) {
                map.remove(&oldest);
            }
        }
        let s = Arc::new(MemStore::default());
        map.insert(family.to_string(), (now, s.clone()));
        s
    }

    /// The family's obstacles that item `index` (with obstacles `own`)
    /// lacks, resolved (those whose part validates), held by a part with
    /// the item's safe volume: only such a part can take the item's results.
    fn shadows(
        &self,
        catalog: &CatalogStage,
        index: usize,
        family: &str,
        own: &[ObstacleHash],
    ) -> Vec<(ObstacleHash, PartObstacle)> {
        let (Some(union), Some(volume)) = (self.unions.get(family), self.ssv[index]) else {
            return Vec::new();
        };
        union
            .iter()
            .filter(|(h, _, _, volumes)| !own.contains(h) && volumes.contains(&volume))
            .filter_map(|&(h, owner, pos, _)| {
                let known = self.resolved.lock().ok().and_then(|m| m.get(&h).cloned());
                let o = match known {
                    Some(o) => o,
                    None => {
                        let o = catalog.resolved_obstacle(owner, pos);
                        if let Ok(mut m) = self.resolved.lock() {
                            m.insert(h, o.clone());
                        }
                        o
                    }
                };
                o.map(|o| (h, o))
            })
            .collect()
    }

    /// Makes the item the leader of `family` when no leader is done yet and
    /// none is in progress (one at a time, so a member never plans pairs
    /// beside the leader that would have given them); the guard marks it done when dropped. Else blocks while a leader is
    /// in progress. The leader's work runs on its own pool ([`Self::leader_pool`]),
    /// whose threads never wait, so it finishes whatever the stage's
    /// threads hold: a waiting thread may have stolen a job of another part
    /// that the leader does not need, never one it does; and the thread
    /// that started the leader only waits for it, running nothing else.
    fn lead_or_wait<'a>(&'a self, family: &'a str) -> Option<Leader<'a>> {
        self.leader_pool()?;
        let mut m = self.leaders.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            let (running, done) = m.entry(family.to_string()).or_default();
            match (*running, *done) {
                (0, false) => {
                    *running += 1;
                    return Some(Leader { reuse: self, family });
                }
                (0, _) => return None,
                _ => m = self.leader_done.wait(m).unwrap_or_else(|e| e.into_inner()),
            }
        }
    }

    /// The leaders' pool, built on first use with the stage pool's thread count.
    fn leader_pool(&self) -> Option<&rayon::ThreadPool> {
        self.leader_pool
            .get_or_init(|| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(rayon::current_num_threads())
                    .thread_name(|i| format!("spindle-leader-{i}"))
                    .build()
                    .ok()
            })
            .as_ref()
    }

    /// Counts a member of `family` as done; after its last one, drops the
    /// family's store and its resolved shadow obstacles.
    fn member_done(&self, family: &str) {
        let last = {
            let mut m = self.remaining.lock().unwrap_or_else(|e| e.into_inner());
            match m.get_mut(family) {
                Some(n) => {
                    *n = n.saturating_sub(1);
                    *n == 0
                }
                None => false,
            }
        };
        if !last {
            return;
        }
        if let Ok(mut guard) = self.stores.lock() {
            guard.1.remove(family);
        }
        if let (Some(union), Ok(mut resolved)) = (self.unions.get(family), self.resolved.lock()) {
            for member in union {
                resolved.remove(&member.0);
            }
        }
    }

    fn pair_file(&self, part: &str) -> PathBuf {
        self.dir.join(format!("{}.bin", blake3::hash(part.as_bytes()).to_hex()))
    }

    /// The costs of item `index`, reusing pairs where their keys match (none
    /// under a steering compliance penalty, whose per-task forces the keys
    /// do not cover).
    pub fn costs(
        &self,
        catalog: &CatalogStage,
        index: usize,
        item: &ResolvedItem,
        params: &MotionParams,
        seed: u64,
    ) -> Result<PartCosts, String> {
        let model = &catalog.robot.model;
        let alone_hashes;
        let own = match (&self.obstacles[index], self.alone[index], catalog.loaded(index)) {
            (Some(own), _, _) => Some(own),
            (None, true, Some((part, _))) => {
                alone_hashes = part_obstacle_hashes(part, || Some(&item.resolved.obstacles));
                alone_hashes.as_ref()
            }
            _ => None,
        };
        let key = match (catalog.loaded(index), &self.families[index], own, item.steering()) {
            (Some((part, _)), Some(family), Some(own), None) => {
                SceneKey::new(part, &item.resolved, catalog.robot.fingerprint.as_bytes(), params, seed)
                    .map(|k| (k, family, own))
            }
            _ => None,
        };
        let Some((scene, family, own)) = key else {
            let (costs, counts) =
                costs_reusing(&item.resolved, model, params, seed, item.steering(), None).map_err(|e| one_line(&e))?;
            self.computed.fetch_add(counts.computed as u64, Ordering::Relaxed);
            return Ok(costs);
        };
        let file = self.pair_file(&item.part.id.0);
        let previous = if self.force {
            HashMap::new()
        } else {
            std::fs::read(&file)
                .ok()
                .and_then(|b| read_pair_file(&b))
                .unwrap_or_default()
        };
        let leader = self.lead_or_wait(family);
        let family_store = self.store(family);
        let store = PartStore {
            family: &family_store,
            previous,
            seen: Mutex::new(Vec::new()),
        };
        let reuse = Reuse {
            scene,
            own: own.clone(),
            shadows: self.shadows(catalog, index, family, own),
            store: &store,
        };
        let run = || costs_reusing(&item.resolved, model, params, seed, None, Some(&reuse));
        let result = match (&leader, self.leader_pool()) {
            // Through a plain thread: a stage thread calling `install` would
            // run the stage's other items meanwhile, this family's members
            // among them, beside their leader.
            (Some(_), Some(pool)) => std::thread::scope(|t| {
                t.spawn(|| pool.install(run))
                    .join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            }),
            _ => run(),
        };
        drop(leader);
        self.member_done(family);
        let (costs, counts) = result.map_err(|e| one_line(&e))?;
        self.computed.fetch_add(counts.computed as u64, Ordering::Relaxed);
        self.reused.fetch_add(counts.reused as u64, Ordering::Relaxed);
        self.cached.fetch_add(counts.cached as u64, Ordering::Relaxed);
        let mut seen = store.seen.into_inner().unwrap_or_else(|e| e.into_inner());
        seen.sort_by_key(|(k, _)| *k);
        seen.dedup_by_key(|(k, _)| *k);
        // The pair file is a cache: failing to write it costs a recomputation, not the part.
        if let Some(bytes) = pair_file_bytes(&codec::encode(&seen)) {
            let _ = crate::tableio::write_atomic(&file, &bytes);
        }
        Ok(costs)
    }

    /// The manifest counts.
    pub fn counters(&self) -> Vec<(&'static str, u64)> {
        let families: BTreeSet<&String> = self.families.iter().flatten().collect();
        vec![
            ("families", families.len() as u64),
            ("pairs_computed", self.computed.load(Ordering::Relaxed)),
            ("pairs_reused", self.reused.load(Ordering::Relaxed)),
            ("pairs_cached", self.cached.load(Ordering::Relaxed)),
        ]
    }
}

/// The obstacle hashes of `part`: a mesh obstacle by its `resolved`
/// triangles, so variants holding the same mesh share it (`None` when a
/// mesh part does not validate: then nothing is reused for it).
fn part_obstacle_hashes<'r>(
    part: &spindle_motion::catalog::Part,
    resolved: impl FnOnce() -> Option<&'r [PartObstacle]>,
) -> Option<Vec<ObstacleHash>> {
    let meshes = part
        .obstacles
        .iter()
        .any(|o| matches!(o.shape, spindle_motion::catalog::Shape::Mesh { .. }));
    let resolved = if meshes { resolved()? } else { &[] };
    obstacle_hashes_by(part, &|i| match &resolved.get(i)?.shape {
        spindle_geometry::Obstacle::Mesh(m) => Some(mesh_content_hash(&m.mesh)),
        _ => None,
    })
}

/// The leader of a family while it is costed: marks it done when dropped
/// (also when its costing fails or panics).
struct Leader<'a> {
    reuse: &'a FamilyReuse,
    family: &'a str,
}

impl Drop for Leader<'_> {
    fn drop(&mut self) {
        let mut m = self.reuse.leaders.lock().unwrap_or_else(|e| e.into_inner());
        let (running, done) = m.entry(self.family.to_string()).or_default();
        *running = running.saturating_sub(1);
        *done = true;
        self.reuse.leader_done.notify_all();
    }
}

/// The leading bytes of a pair file: its encoded pairs follow, zstd-compressed.
const PAIR_FILE_MAGIC: &[u8; 8] = b"spdlpz01";

/// A pair file's bytes: the encoded pairs compressed (their f64 bits and
/// repeated obstacle hashes compress well); `None` if compression fails.
fn pair_file_bytes(encoded: &[u8]) -> Option<Vec<u8>> {
    let packed = zstd::bulk::compress(encoded, 3).ok()?;
    let mut out = Vec::with_capacity(PAIR_FILE_MAGIC.len() + 8 + packed.len());
    out.extend_from_slice(PAIR_FILE_MAGIC);
    out.extend_from_slice(&(encoded.len() as u64).to_le_bytes());
    out.extend_from_slice(&packed);
    Some(out)
}

/// The pairs of a pair file; `None` (recompute) for a file of another form or damaged.
fn read_pair_file(bytes: &[u8]) -> Option<HashMap<PairKey, Vec<Arc<PairResult>>>> {
    let rest = bytes.strip_prefix(PAIR_FILE_MAGIC)?;
    let (len, packed) = rest.split_at_checked(8)?;
    let len = u64::from_le_bytes(len.try_into().ok()?) as usize;
    // The stated size bounds the allocation: a damaged one is refused or fails the decompression.
    if len > packed.len().saturating_mul(1024) {
        return None;
    }
    let encoded = zstd::bulk::decompress(packed, len).ok()?;
    codec::decode(&encoded)
}
