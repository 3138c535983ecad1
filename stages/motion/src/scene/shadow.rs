//! Recording what a scene's checks touch: own obstacles and the shadows of the part's other variants ([`crate::family`]).

use crate::catalog::ObstacleRole;
use crate::family::touch::{self, Touched};
use nalgebra::{Isometry3, Point3};
use spindle_geometry::capsule::Capsule;
use spindle_geometry::collision::capsule_obstacle;
use spindle_geometry::exact::HULL_ROUNDING_M;

use super::certify::REFINE_BELOW_M;
use super::{centre_reach, Group, Scene};

impl Scene<'_> {
    /// The scene recording, in every check, which own obstacle decided it
    /// and which of `shadows` (obstacles of other variants of the part)
    /// would have changed it: a shadow is marked when the check was free
    /// and the shadow would hit under the own obstacles' rule (the capsule
    /// test, confirmed by the body's hulls where it has them: the exact
    /// phase), or, for a hit, when the shadow would so hit a capsule at or
    /// before the hit one, so it could be the first contact. Shadows never
    /// change a verdict. See [`crate::family`].
    pub fn with_shadows(mut self, shadows: Vec<crate::catalog::PartObstacle>) -> Self {
        self.shadow_spheres = shadows.iter().map(|o| o.shape.bounding_sphere()).collect();
        self.shadow_targets = self
            .capsules
            .iter()
            .map(|c| {
                if c.group == Group::Base {
                    return Vec::new();
                }
                let own = centre_reach(&c.local, self.margin_m);
                shadows
                    .iter()
                    .enumerate()
                    .filter(|(_, o)| !o.exempt_links.contains(&c.body))
                    .map(|(oi, _)| (oi, self.shadow_spheres[oi].map_or(f64::INFINITY, |s| s.1 + own)))
                    .collect()
            })
            .collect();
        self.shadow_clusters = self
            .shadow_targets
            .iter()
            .zip(&self.capsules)
            .map(|(targets, c)| {
                let own = centre_reach(&c.local, self.margin_m);
                cluster(targets.iter().map(|&(si, _)| self.shadow_spheres[si]), own)
            })
            .collect();
        self.shadows = shadows;
        self.recording = true;
        self
    }

    /// The scene's address, naming its recordings.
    pub(super) fn addr(&self) -> usize {
        self as *const Self as usize
    }

    /// Runs `f` recording the obstacles its checks touch (nothing is
    /// recorded unless the scene has [`Scene::with_shadows`]).
    pub fn record<R>(&self, f: impl FnOnce() -> R) -> (R, Touched) {
        self.record_from(Touched::default(), f)
    }

    /// [`Scene::record`] starting from marks known to hold (`seed`): the
    /// checks skip the shadows it marks already.
    pub fn record_from<R>(&self, seed: Touched, f: impl FnOnce() -> R) -> (R, Touched) {
        if !self.recording {
            return (f(), Touched::default());
        }
        touch::record(self.addr(), seed, f)
    }

    /// Adds `touched` (recorded by a job on another thread) to this thread's open recording.
    pub fn merge_recorded(&self, touched: &Touched) {
        if self.recording {
            touch::merge_into_open(self.addr(), touched);
        }
    }

    pub(super) fn mark_own(&self, oi: usize) {
        if self.recording {
            touch::mark(self.addr(), false, oi);
        }
    }

    /// Whether shadow `si` would collide with capsule `ci` (posed as `c`, its
    /// body at `world_from_body`) in a part holding it: the capsule test,
    /// then, as for an own obstacle, the exact phase's hulls (a capsule hit
    /// that the hulls clear is no contact). Kept out of the exact-phase counts.
    pub(super) fn shadow_hits(&self, ci: usize, c: &Capsule, si: usize, world_from_body: &Isometry3<f64>) -> bool {
        let shape = &self.shadows[si].shape;
        if !shape.capsule_hits(c, self.margin_m) {
            return false;
        }
        let hulls = &self.capsules[ci].hulls;
        let margin = self.margin_m + HULL_ROUNDING_M;
        hulls.is_empty() || hulls.iter().any(|h| shape.convex_hits(h, world_from_body, margin))
    }

    /// The clearance bound of capsule `ci` (posed as `c`, its body at
    /// `world_from_body`) against non-mesh shadow `si`, from its sphere's
    /// bound `sphere`: the capsule's exact distance, raised to the hulls'
    /// when under `REFINE_BELOW_M`, as [`Scene::body_clearances`] raises an
    /// own obstacle's (the mesh lies inside both, so a shadow the hulls keep
    /// beyond a body's bound cannot set it): the very bound the own rule
    /// computes for it, however far its sphere.
    pub(super) fn shadow_clearance(
        &self,
        ci: usize,
        c: &Capsule,
        si: usize,
        world_from_body: &Isometry3<f64>,
        sphere: f64,
    ) -> f64 {
        let shape = &self.shadows[si].shape;
        let clear = sphere.max(capsule_obstacle(c, shape).distance_m - self.margin_m);
        let hulls = &self.capsules[ci].hulls;
        if clear >= REFINE_BELOW_M || hulls.is_empty() {
            return clear;
        }
        let hull = hulls
            .iter()
            .map(|h| shape.convex_proximity(h, world_from_body).distance_m - HULL_ROUNDING_M)
            .fold(f64::INFINITY, f64::min);
        clear.max(hull - self.margin_m)
    }

    /// Marks the shadows hitting capsules `..=last` of `caps` (all for
    /// `usize::MAX`), the bodies posed by `links`.
    pub(super) fn mark_shadows(&self, caps: &[Capsule], links: &[Isometry3<f64>], exempt_now: bool, last: usize) {
        touch::with_open(self.addr(), |t| {
            let Some(t) = t else { return };
            t.shadows.resize(self.shadows.len().max(t.shadows.len()), false);
            for (ci, c) in caps.iter().enumerate().take(last.saturating_add(1)) {
                let group = self.capsules[ci].group;
                let mid = nalgebra::center(&c.a, &c.b);
                if self.beyond_shadows(ci, &mid) {
                    continue;
                }
                for &(si, reach) in &self.shadow_targets[ci] {
                    // Marked already: nothing more to learn from this shadow.
                    if t.shadows[si] {
                        continue;
                    }
                    if let Some((centre, _)) = self.shadow_spheres[si] {
                        if (mid - centre).norm_squared() > reach * reach {
                            continue;
                        }
                    }
                    let o = &self.shadows[si];
                    if exempt_now && group == Group::Contact && o.role == ObstacleRole::Workpiece {
                        continue;
                    }
                    if self.shadow_hits(ci, c, si, &links[self.capsules[ci].body]) {
                        t.shadows[si] = true;
                    }
                }
            }
        })
    }

    /// True when a capsule `ci` centred at `mid` is beyond the reach of
    /// every shadow it is checked against (each one's sphere test would skip it).
    pub(super) fn beyond_shadows(&self, ci: usize, mid: &Point3<f64>) -> bool {
        self.shadow_clusters[ci].is_some_and(|(centre, reach)| (mid - centre).norm_squared() > reach * reach)
    }

    /// Marks the own obstacle containing `p` (the first, as the reach report names it) and every shadow containing it.
    pub fn mark_inside(&self, p: &Point3<f64>) {
        if !self.recording {
            return;
        }
        if let Some(oi) = self.part.obstacles.iter().position(|o| o.shape.depth_m(p) > 0.0) {
            self.mark_own(oi);
        }
        for (si, o) in self.shadows.iter().enumerate() {
            if o.shape.depth_m(p) > 0.0 {
                touch::mark(self.addr(), true, si);
            }
        }
    }
}

/// A sphere (centre, reach) such that a capsule centre beyond it is beyond
/// `own` plus the radius of each of `spheres` from that one's centre
/// (`None` when one is unbounded or there are none): the triangle
/// inequality, with the centroid as centre (and a nanometre for rounding).
pub(super) fn cluster(
    spheres: impl Iterator<Item = Option<(Point3<f64>, f64)>>,
    own: f64,
) -> Option<(Point3<f64>, f64)> {
    let all: Option<Vec<(Point3<f64>, f64)>> = spheres.collect();
    let all = all.filter(|a| !a.is_empty())?;
    let sum = all
        .iter()
        .fold(nalgebra::Vector3::zeros(), |acc, (c, _)| acc + c.coords);
    let centre = Point3::from(sum / all.len() as f64);
    let radius = all.iter().map(|(c, r)| (c - centre).norm() + r).fold(0.0, f64::max);
    Some((centre, radius + own + 1e-9))
}

#[cfg(test)]
mod tests {
    use super::cluster;
    use nalgebra::Point3;
    use rand::{Rng, SeedableRng};

    #[test]
    fn a_point_beyond_the_cluster_is_beyond_each_sphere_and_unbounded_ones_give_none() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut p = |s: f64| {
            Point3::new(
                rng.random_range(-s..s),
                rng.random_range(-s..s),
                rng.random_range(-s..s),
            )
        };
        let spheres: Vec<_> = (0..12).map(|k| Some((p(0.3), 0.01 * k as f64))).collect();
        let own = 0.2;
        let (centre, reach) = cluster(spheres.iter().copied(), own).expect("bounded");
        let mut beyond = 0;
        for _ in 0..20000 {
            let q = p(1.5);
            if (q - centre).norm_squared() > reach * reach {
                beyond += 1;
                for (c, r) in spheres.iter().flatten() {
                    assert!((q - c).norm() > r + own, "{q:?} within reach of {c:?}");
                }
            }
        }
        assert!(beyond > 1000, "most far points are beyond the cluster: {beyond}");
        assert!(cluster([Some((centre, 0.1)), None].into_iter(), own).is_none());
        assert!(cluster(std::iter::empty(), own).is_none());
    }
}
