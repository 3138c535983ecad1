//! Recording what a scene's checks touch: own obstacles and the shadows of the part's other variants ([`crate::family`]).

use crate::catalog::ObstacleRole;
use crate::family::touch::{self, Touched};
use nalgebra::Point3;
use spindle_geometry::capsule::Capsule;

use super::{half_length, Group, Scene};

impl Scene<'_> {
    /// The scene recording, in every check, which own obstacle decided it
    /// and which of `shadows` (obstacles of other variants of the part)
    /// would have changed it: a shadow is marked when the check was free
    /// and the shadow's capsule test hits (or, for a hit, when the shadow
    /// hits a capsule at or before the hit one, so it could be the first
    /// contact). Shadows never change a verdict. See [`crate::family`].
    pub fn with_shadows(mut self, shadows: Vec<crate::catalog::PartObstacle>) -> Self {
        self.shadow_spheres = shadows.iter().map(|o| o.shape.bounding_sphere()).collect();
        self.shadow_targets = self
            .capsules
            .iter()
            .map(|c| {
                if c.group == Group::Base {
                    return Vec::new();
                }
                let own = half_length(&c.local) + c.local.radius_m + self.margin_m;
                shadows
                    .iter()
                    .enumerate()
                    .filter(|(_, o)| !o.exempt_links.contains(&c.body))
                    .map(|(oi, _)| (oi, self.shadow_spheres[oi].map_or(f64::INFINITY, |s| s.1 + own)))
                    .collect()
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

    /// Marks the shadows hitting capsules `..=last` of `caps` (all for `usize::MAX`).
    pub(super) fn mark_shadows(&self, caps: &[Capsule], exempt_now: bool, last: usize) {
        touch::with_open(self.addr(), |t| {
            let Some(t) = t else { return };
            t.shadows.resize(self.shadows.len().max(t.shadows.len()), false);
            for (ci, c) in caps.iter().enumerate().take(last.saturating_add(1)) {
                let group = self.capsules[ci].group;
                let mid = nalgebra::center(&c.a, &c.b);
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
                    if o.shape.capsule_hits(c, self.margin_m) {
                        t.shadows[si] = true;
                    }
                }
            }
        })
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
