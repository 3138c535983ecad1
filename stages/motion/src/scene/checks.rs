//! The planner's collision checks: configurations, arm-only configurations, hit details, clearances, trajectories.

use crate::catalog::ObstacleRole;
use crate::family::touch;
use crate::law::Trajectory;
use nalgebra::{Isometry3, Point3};
use spindle_geometry::capsule::Capsule;
use spindle_geometry::collision::capsule_obstacle;
use spindle_geometry::exact::HULL_ROUNDING_M;
use spindle_geometry::fk::{fk_unchecked, links_into};
use std::cell::RefCell;
use std::sync::atomic::Ordering;
use std::time::Instant;

use super::{ExactPhaseStats, Exemption, Group, Hit, HitDetail, Scene};

impl Scene<'_> {
    /// Runs `f` on the world capsules of configuration `q` and the TCP
    /// position, in per-thread buffers (the planner's checks allocate nothing).
    pub(super) fn with_world_capsules<R>(
        &self,
        q: &[f64],
        f: impl FnOnce(&[Capsule], Point3<f64>, &[Isometry3<f64>]) -> R,
    ) -> R {
        thread_local! {
            static BUF: RefCell<(Vec<Isometry3<f64>>, Vec<Capsule>)> = const { RefCell::new((Vec::new(), Vec::new())) };
        }
        BUF.with(|buf| {
            let (links, caps) = &mut *buf.borrow_mut();
            links_into(&self.model, q, links);
            caps.clear();
            caps.extend(self.capsules.iter().map(|c| c.local.transformed(&links[c.body])));
            let tool = links[self.model.flange().0] * self.model.flange_from_tool();
            f(caps, Point3::from(tool.translation.vector), links)
        })
    }

    /// The planner's check of one configuration (obstacles and self-collision).
    pub fn check_config(&self, q: &[f64], exempt: Option<&Exemption>) -> Option<Hit> {
        if !self.model.within_limits(q, 1e-9) {
            return Some(Hit {
                obstacle: None,
                body: 0,
                capsule: usize::MAX,
                other_capsule: None,
            });
        }
        self.with_world_capsules(q, |caps, tcp, links| {
            let exempt_now = exempt.is_some_and(|e| e.points.iter().any(|p| (p - tcp).norm() <= e.radius_m));
            let hit = self.own_hit(caps, links, exempt_now);
            if self.recording {
                match hit {
                    Some(Hit {
                        obstacle: Some(oi),
                        capsule,
                        ..
                    }) => {
                        self.mark_own(oi);
                        if !self.shadows.is_empty() {
                            self.mark_shadows(caps, links, exempt_now, capsule);
                        }
                    }
                    // Without shadows there is nothing to mark at a free check.
                    _ if self.shadows.is_empty() => {}
                    _ => self.mark_shadows(caps, links, exempt_now, usize::MAX),
                }
            }
            hit
        })
    }

    /// The first own contact of posed capsules `caps` (obstacles in capsule-major order, then self-collision).
    fn own_hit(&self, caps: &[Capsule], links: &[Isometry3<f64>], exempt_now: bool) -> Option<Hit> {
        {
            for (ci, c) in caps.iter().enumerate() {
                let group = self.capsules[ci].group;
                let mid = nalgebra::center(&c.a, &c.b);
                // Beyond the cluster every bounded target fails its own sphere test below.
                let beyond = self.target_clusters[ci]
                    .is_some_and(|(centre, reach)| (mid - centre).norm_squared() > reach * reach);
                let targets = if beyond {
                    &self.unbounded_targets[ci]
                } else {
                    &self.targets[ci]
                };
                for &(oi, reach) in targets {
                    if let Some((centre, _)) = self.obstacle_spheres[oi] {
                        if (mid - centre).norm_squared() > reach * reach {
                            continue;
                        }
                    }
                    let o = &self.part.obstacles[oi];
                    if exempt_now && group == Group::Contact && o.role == ObstacleRole::Workpiece {
                        continue;
                    }
                    if o.shape.capsule_hits(c, self.margin_m)
                        && !self.exact_clears(ci, oi, &links[self.capsules[ci].body])
                    {
                        return Some(Hit {
                            obstacle: Some(oi),
                            body: self.capsules[ci].body,
                            capsule: ci,
                            other_capsule: None,
                        });
                    }
                }
            }
            for &(i, j, reach) in &self.self_pairs {
                let (ci, cj) = (&caps[i], &caps[j]);
                // Bounding spheres first: most pairs are far apart.
                if (nalgebra::center(&ci.a, &ci.b) - nalgebra::center(&cj.a, &cj.b)).norm_squared() > reach * reach {
                    continue;
                }
                let (d, _, _) = spindle_geometry::capsule::capsule_capsule(ci, cj);
                if d <= self.margin_m {
                    return Some(Hit {
                        obstacle: None,
                        body: self.capsules[i].body,
                        capsule: i,
                        other_capsule: Some(j),
                    });
                }
            }
            None
        }
    }

    /// Check of the arm only (bodies moved by joints 1-3) plus a sphere of
    /// radius `r_tool_m` about the wrist centre against the fixtures: the
    /// graph method's via points and branches (3.3.1-3.3.2). `q` has the
    /// robot's dof; its wrist joints do not matter.
    pub fn check_arm(&self, q: &[f64], wrist: &Point3<f64>) -> bool {
        let fk = fk_unchecked(&self.model, q);
        for (ci, c) in self.capsules.iter().enumerate().filter(|(_, c)| c.group == Group::Arm) {
            let pose = &fk.world_from_link[c.body];
            let w = c.local.transformed(pose);
            if let Some(oi) = self.part.obstacles.iter().enumerate().position(|(oi, o)| {
                !o.exempt_links.contains(&c.body)
                    && o.shape.capsule_hits(&w, self.margin_m)
                    && !self.exact_clears(ci, oi, pose)
            }) {
                self.mark_own(oi);
                return false;
            }
        }
        let sphere = Capsule::new(*wrist, *wrist, self.r_tool_m);
        if let Some(oi) = self
            .part
            .obstacles
            .iter()
            .position(|o| o.role == ObstacleRole::Fixture && o.shape.capsule_hits(&sphere, self.margin_m))
        {
            self.mark_own(oi);
            return false;
        }
        // Free: a shadow the arm or the tool sphere would hit changes the verdict.
        if self.recording {
            touch::with_open(self.addr(), |t| {
                let Some(t) = t else { return };
                t.shadows.resize(self.shadows.len().max(t.shadows.len()), false);
                for (ci, c) in self.capsules.iter().enumerate().filter(|(_, c)| c.group == Group::Arm) {
                    let w = c.local.transformed(&fk.world_from_link[c.body]);
                    let mid = nalgebra::center(&w.a, &w.b);
                    if self.beyond_shadows(ci, &mid) {
                        continue;
                    }
                    for &(si, reach) in &self.shadow_targets[ci] {
                        if t.shadows[si] {
                            continue;
                        }
                        if let Some((centre, _)) = self.shadow_spheres[si] {
                            if (mid - centre).norm_squared() > reach * reach {
                                continue;
                            }
                        }
                        if self.shadow_hits(ci, &w, si, &fk.world_from_link[c.body]) {
                            t.shadows[si] = true;
                        }
                    }
                }
                for (si, o) in self.shadows.iter().enumerate() {
                    if !t.shadows[si] && o.role == ObstacleRole::Fixture && o.shape.capsule_hits(&sphere, self.margin_m)
                    {
                        t.shadows[si] = true;
                    }
                }
            });
        }
        true
    }

    /// The exact phase: true when no hull of capsule `ci`'s body (posed by
    /// `world_from_body`) comes within the safety margin of obstacle `oi`,
    /// i.e. the capsule hit is cleared.
    fn exact_clears(&self, ci: usize, oi: usize, world_from_body: &Isometry3<f64>) -> bool {
        let hulls = &self.capsules[ci].hulls;
        if hulls.is_empty() {
            return false;
        }
        let start = Instant::now();
        let shape = &self.part.obstacles[oi].shape;
        let margin = self.margin_m + HULL_ROUNDING_M;
        let clear = !hulls.iter().any(|h| shape.convex_hits(h, world_from_body, margin));
        self.exact_queries.fetch_add(1, Ordering::Relaxed);
        self.exact_cleared.fetch_add(clear as u64, Ordering::Relaxed);
        self.exact_nanos
            .fetch_add(start.elapsed().as_nanos() as u64, Ordering::Relaxed);
        clear
    }

    /// Names what `hit` at `q` touches and how deep: the body's hulls when
    /// its capsule has them (the exact phase), else the capsule.
    pub fn hit_detail(&self, q: &[f64], hit: &Hit) -> HitDetail {
        if hit.capsule == usize::MAX {
            return HitDetail {
                body: "joints".into(),
                obstacle: "joint limits".into(),
                distance_m: 0.0,
            };
        }
        let name = |ci: usize| {
            let c = &self.capsules[ci];
            if let Some(n) = &c.name {
                return n.clone();
            }
            match c.group {
                Group::Tool => "spindle body".to_string(),
                Group::Contact => "wheel".to_string(),
                _ => self.model.bodies()[c.body].name.clone(),
            }
        };
        self.with_world_capsules(q, |caps, _, links| {
            let c = &self.capsules[hit.capsule];
            let (obstacle, distance_m) = match (hit.obstacle, hit.other_capsule) {
                (Some(o), _) => {
                    let shape = &self.part.obstacles[o].shape;
                    let d = if c.hulls.is_empty() {
                        capsule_obstacle(&caps[hit.capsule], shape).distance_m
                    } else {
                        c.hulls
                            .iter()
                            .map(|h| shape.convex_proximity(h, &links[c.body]).distance_m)
                            .fold(f64::INFINITY, f64::min)
                    };
                    (self.part.obstacles[o].id.clone(), d)
                }
                (None, Some(j)) => (
                    format!("self: {}", name(j)),
                    spindle_geometry::capsule::capsule_capsule(&caps[hit.capsule], &caps[j]).0,
                ),
                (None, None) => ("self".into(), 0.0),
            };
            HitDetail {
                body: name(hit.capsule),
                obstacle,
                distance_m,
            }
        })
    }

    /// The signed distance of the hit capsule itself (cheap, for ranking hits; minus infinity for a joint-limit hit).
    pub fn hit_capsule_distance_m(&self, q: &[f64], hit: &Hit) -> f64 {
        if hit.capsule == usize::MAX {
            return f64::NEG_INFINITY;
        }
        self.with_world_capsules(q, |caps, _, _| match (hit.obstacle, hit.other_capsule) {
            (Some(o), _) => capsule_obstacle(&caps[hit.capsule], &self.part.obstacles[o].shape).distance_m,
            (None, Some(j)) => spindle_geometry::capsule::capsule_capsule(&caps[hit.capsule], &caps[j]).0,
            (None, None) => f64::NEG_INFINITY,
        })
    }

    /// What the exact phase did so far.
    pub fn exact_stats(&self) -> ExactPhaseStats {
        ExactPhaseStats {
            queries: self.exact_queries.load(Ordering::Relaxed),
            cleared: self.exact_cleared.load(Ordering::Relaxed),
            nanos: self.exact_nanos.load(Ordering::Relaxed),
        }
    }

    /// The point a hit at `q` is repelled from (thesis 3.5's nearest
    /// collision point O_b): the obstacle point nearest to the colliding
    /// capsule, or the other capsule's nearest point for a self-collision;
    /// `None` for a joint-limit violation.
    pub fn hit_point(&self, q: &[f64], hit: &Hit) -> Option<Point3<f64>> {
        if hit.capsule == usize::MAX {
            return None;
        }
        self.with_world_capsules(q, |caps, _, _| {
            let c = &caps[hit.capsule];
            match (hit.obstacle, hit.other_capsule) {
                (Some(o), _) => Some(self.part.obstacles[o].shape.nearest_point(c)),
                (None, Some(j)) => Some(spindle_geometry::capsule::capsule_capsule(c, &caps[j]).2),
                (None, None) => None,
            }
        })
    }

    /// The clearance of `q` under the planner's rules (m, <= 0: a contact
    /// inside the safety margin): the smallest distance, minus the margin,
    /// of any checked body to any obstacle it is checked against (hulls where
    /// the capsule has them, else the capsule; meshes less parry's
    /// tolerance), half of every self-collision pair's; for the contact zone
    /// against the workpiece the larger of its clearance and the TCP's depth
    /// inside the exemption zone (a step shorter than that cannot bring the
    /// wheel into the workpiece outside the zone).
    pub fn clearance_m(&self, q: &[f64], exempt: Option<&Exemption>) -> f64 {
        if !self.model.within_limits(q, 1e-9) {
            return f64::NEG_INFINITY;
        }
        self.with_world_capsules(q, |caps, tcp, links| {
            // How far the TCP is inside the exemption zone (negative outside).
            let zone = exempt.map_or(f64::NEG_INFINITY, |e| {
                e.points
                    .iter()
                    .map(|p| e.radius_m - (p - tcp).norm())
                    .fold(f64::NEG_INFINITY, f64::max)
            });
            let (mut d, mut wheel) = (f64::INFINITY, f64::INFINITY);
            for (ci, c) in caps.iter().enumerate() {
                let bc = &self.capsules[ci];
                for &(oi, _) in &self.targets[ci] {
                    let o = &self.part.obstacles[oi];
                    let tol = if matches!(o.shape, spindle_geometry::Obstacle::Mesh(_)) {
                        spindle_geometry::collision::MESH_DISTANCE_TOL_M
                    } else {
                        0.0
                    };
                    let exact = if bc.hulls.is_empty() {
                        capsule_obstacle(c, &o.shape).distance_m
                    } else {
                        bc.hulls
                            .iter()
                            .map(|h| o.shape.convex_proximity(h, &links[bc.body]).distance_m - HULL_ROUNDING_M)
                            .fold(f64::INFINITY, f64::min)
                    };
                    let clear = exact - tol - self.margin_m;
                    if bc.group == Group::Contact && o.role == ObstacleRole::Workpiece {
                        wheel = wheel.min(clear);
                    } else {
                        d = d.min(clear);
                    }
                }
            }
            // The wheel may touch the workpiece only inside the zone: a step is safe when it
            // cannot close the wheel's gap or cannot carry the TCP out of the zone.
            d = d.min(wheel.max(zone));
            for &(i, j, _) in &self.self_pairs {
                let pair = spindle_geometry::capsule::capsule_capsule(&caps[i], &caps[j]).0;
                d = d.min(0.5 * (pair - self.margin_m));
            }
            d
        })
    }

    /// Samples of `traj` such that no joint moves more than the check step.
    pub fn check_samples(&self, traj: &Trajectory) -> usize {
        traj.samples_for_step(self.params.check_step_deg.to_radians())
    }

    /// First collision along a trajectory: `(time_s, configuration, hit)`,
    /// by sampling only (a collision can hide between two samples: the
    /// planners accept a motion by [`Scene::check_motion`] or
    /// [`Scene::motion_blocked`], which certify it after this).
    ///
    /// The two ends are not checked: `traj` must run between configurations
    /// already found free under the same rules (task configurations, roadmap
    /// samples), as every planner's motion does.
    pub fn check_trajectory(&self, traj: &Trajectory, exempt: Option<&Exemption>) -> Option<(f64, Vec<f64>, Hit)> {
        let n = self.check_samples(traj);
        let d = traj.duration_s();
        let mut q = vec![0.0; traj.dof()];
        for i in 1..n {
            let t = d * i as f64 / n as f64;
            traj.eval_into(t, &mut q);
            if let Some(h) = self.check_config(&q, exempt) {
                return Some((t, q, h));
            }
        }
        None
    }

    /// Some sampled collision time along a trajectory, if any (the fast
    /// rejection before certification): samples are visited
    /// coarse to fine (stride 16, 8, 4, 2, 1), so a collision is usually
    /// found after a few checks; a free trajectory costs the same as
    /// [`Scene::check_trajectory`] (whose precondition on the ends applies).
    pub fn trajectory_collides(&self, traj: &Trajectory, exempt: Option<&Exemption>) -> Option<f64> {
        self.sampled_hit(traj, exempt, None)
    }

    /// [`Scene::trajectory_collides`] testing first the sample nearest
    /// fraction `hint` of the duration, where a similar motion was hit:
    /// the same verdict, but the collision returned may be another one,
    /// for callers that use only the verdict. The hint is ignored when the
    /// scene marks the shadows of the part's other variants (family reuse).
    pub fn trajectory_collides_from(&self, traj: &Trajectory, exempt: Option<&Exemption>, hint: f64) -> Option<f64> {
        self.sampled_hit(traj, exempt, Some(hint))
    }

    /// Whether sample `i` of `n` along `traj` collides (one buffer for all samples).
    fn sample_hits<'s>(
        &'s self,
        traj: &'s Trajectory,
        exempt: Option<&'s Exemption>,
        n: usize,
    ) -> impl FnMut(usize) -> bool + 's {
        let d = traj.duration_s();
        let mut q = vec![0.0; traj.dof()];
        move |i| {
            traj.eval_into(d * i as f64 / n as f64, &mut q);
            self.check_config(&q, exempt).is_some()
        }
    }

    /// The sampled check: the hinted sample, then the rest coarse to fine.
    fn sampled_hit(&self, traj: &Trajectory, exempt: Option<&Exemption>, hint: Option<f64>) -> Option<f64> {
        let n = self.check_samples(traj);
        let d = traj.duration_s();
        // Among a family's variants a blocked move's mark names the obstacle
        // that decides which variants reuse the pair: hinted hits gather on
        // the obstacle of the last one and cut reuse (23 more pairs computed
        // of 1,808 in a 10-variant family), so the hint waits for a part
        // without other variants.
        let hinted = hint
            .filter(|_| n >= 2 && self.shadows.is_empty())
            .map(|f| ((f * n as f64).round() as usize).clamp(1, n - 1));
        hinted_first(n, hinted, self.sample_hits(traj, exempt, n)).map(|i| d * i as f64 / n as f64)
    }

    /// [`Scene::trajectory_collides`] for a caller that reads only the part
    /// (`part_of` a time, e.g. a route's branch) where the sampled check's
    /// first collision falls: the time returned lies in that same part, but
    /// is found testing first a coarse sample of the part of `hint_s`, where
    /// a similar motion was hit. When that sample collides, the samples of
    /// its own part that the check would visit before it cannot change the
    /// answer and are skipped; those of other parts are tested as the check
    /// would. Without a hint, or when the scene marks the shadows of the
    /// part's other variants (as for [`Scene::trajectory_collides_from`]),
    /// it is the plain check.
    pub fn trajectory_collides_in(
        &self,
        traj: &Trajectory,
        exempt: Option<&Exemption>,
        part_of: impl Fn(f64) -> usize,
        hint_s: Option<f64>,
    ) -> Option<f64> {
        let n = self.check_samples(traj);
        let d = traj.duration_s();
        let time = |i: usize| d * i as f64 / n as f64;
        let hinted = hint_s
            .filter(|_| n >= 2 && self.shadows.is_empty())
            .map(|t| coarse_sample_near(n, (t / d * n as f64).round() as usize, |i| part_of(time(i))));
        let mut hits = self.sample_hits(traj, exempt, n);
        let first = hinted_first(n, hinted, &mut hits);
        let Some(h) = hinted.filter(|&h| first == Some(h)) else {
            return first.map(time);
        };
        let own = part_of(time(h));
        // The first collision the check would meet in another part, before it reaches `h`.
        let other = coarse_to_fine(n, |i| i == h || part_of(time(i)) != own && hits(i)).filter(|&i| i != h);
        let Some(o) = other else {
            return Some(time(h));
        };
        // Unless a sample of `h`'s part visited before `o` collides, the answer is `o`'s part.
        let before = coarse_to_fine(n, |i| i == o || i != h && part_of(time(i)) == own && hits(i));
        Some(time(before.unwrap_or(o)))
    }

    /// Whether the approach from departure `index` of
    /// [`Scene::task_departures`]`(task, theta_rad)` back to its task
    /// configuration passes the sampled check under the task's own
    /// exemption (cached; `false` when there is no departure). A check
    /// under a pair's exemption holding the task exempts at least what this
    /// one does, so it finds the move free too: the planners skip it
    /// ([`Scene::implies_sampled_free`]).
    pub fn approach_is_free(&self, task: usize, theta_rad: f64, index: usize) -> bool {
        let key = (task, theta_rad.to_bits(), index);
        if let Some(f) = self.approach_free.read().ok().and_then(|m| m.get(&key).copied()) {
            return f;
        }
        // Its own marks stay out of the caller's recording: only a free verdict is used.
        let (free, _) = self.record(|| {
            self.task_departures(task, theta_rad)[index].as_ref().is_some_and(|d| {
                let to = &self.task_configs(task, theta_rad)[index].q;
                let traj = crate::law::point_to_point(self.params.law, &self.limits, d, to);
                self.trajectory_collides(&traj, Some(&self.exemption(task, task)))
                    .is_none()
            })
        });
        if let Ok(mut m) = self.approach_free.write() {
            m.insert(key, free);
        }
        free
    }

    /// Whether a move found free by the sampled check under one exemption
    /// is free under a larger one without checking it again: the verdict
    /// is the same (more exemption, fewer tests), and so is the recording
    /// unless shadow obstacles are marked at free checks.
    pub fn implies_sampled_free(&self) -> bool {
        self.shadows.is_empty()
    }

    /// Exemption zone for a move between tasks `a` and `b`.
    pub fn exemption(&self, a: usize, b: usize) -> Exemption {
        let p = |i: usize| Point3::from(self.part.tasks[i].world_from_tool.translation.vector);
        Exemption {
            points: [p(a), p(b)],
            radius_m: 0.8 * self.params.tool.approach_mm * 1e-3,
        }
    }
}

/// The first sample index of `1..n` (the ends are not checked), visited
/// coarse to fine (stride 16, 8, 4, 2, 1, each pass skipping the previous
/// passes' samples), at which `stop` holds.
fn coarse_to_fine(n: usize, mut stop: impl FnMut(usize) -> bool) -> Option<usize> {
    let mut stride = 16;
    let mut first = true;
    loop {
        let mut i = 0;
        while i <= n {
            if (first || i % (stride * 2) != 0) && i != 0 && i != n && stop(i) {
                return Some(i);
            }
            i += stride;
        }
        if stride == 1 {
            return None;
        }
        first = false;
        stride /= 2;
    }
}

/// The first colliding sample (`hits`) of `1..n`: `hinted` first, then the
/// rest coarse to fine.
fn hinted_first(n: usize, hinted: Option<usize>, mut hits: impl FnMut(usize) -> bool) -> Option<usize> {
    if let Some(h) = hinted.filter(|&h| hits(h)) {
        return Some(h);
    }
    coarse_to_fine(n, |i| Some(i) != hinted && hits(i))
}

/// A sample near `near` that the coarse-to-fine order visits early: of the
/// stride-16 samples, then 8, 4 and 2, the one nearest `near` when it lies
/// in `near`'s part (`part_of` a sample); else `near` itself.
fn coarse_sample_near(n: usize, near: usize, part_of: impl Fn(usize) -> usize) -> usize {
    let near = near.clamp(1, n - 1);
    let part = part_of(near);
    [16, 8, 4, 2]
        .into_iter()
        .flat_map(|stride| {
            let below = near / stride * stride;
            [below, below + stride]
                .into_iter()
                .filter(|&i| i >= 1 && i < n)
                .min_by_key(|&i| i.abs_diff(near))
        })
        .find(|&i| part_of(i) == part)
        .unwrap_or(near)
}
