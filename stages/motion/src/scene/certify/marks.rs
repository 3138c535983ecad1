//! The family marks of one certification clearance evaluation.

use super::super::{centre_reach, Group, Scene};
use super::{Nearest, FAR_M, KAPPA};
use crate::catalog::ObstacleRole;
use crate::family::touch;
use spindle_geometry::collision::capsule_obstacle;

impl Scene<'_> {
    /// The family marks of one clearance evaluation: the own obstacle
    /// setting each body's bound (without it the steps change) and every
    /// shadow that, held as an own obstacle anywhere in the list, could
    /// change the evaluation: its bound under the own obstacles' rule (the
    /// same computation for a shape other than a mesh; for a mesh a lower
    /// bound of the pruned query's answer, `KAPPA` of the exact capsule
    /// distance, or its sphere's when that is `FAR_M` or more, as the rule
    /// takes it) is at or under the body's bound (it could set it), or under
    /// the largest running bound an own mesh was queried with (placed
    /// before that mesh it would lower the cap, so change the mesh's answer
    /// or its warm start). Only the `fresh` bodies' bounds were evaluated,
    /// so only they can depend on an obstacle here.
    pub(super) fn mark_certification(
        &self,
        caps: &[spindle_geometry::capsule::Capsule],
        links: &[nalgebra::Isometry3<f64>],
        zone: f64,
        fresh: &[bool],
        out: &[(f64, Nearest)],
        mesh_caps: &[f64],
    ) {
        for (&(_, n), _) in out.iter().zip(fresh).filter(|(_, &f)| f) {
            if let Nearest::Obstacle(_, oi) = n {
                self.mark_own(oi);
            }
        }
        touch::with_open(self.addr(), |t| {
            let Some(t) = t else { return };
            t.shadows.resize(self.shadows.len().max(t.shadows.len()), false);
            for (ci, c) in caps.iter().enumerate() {
                let body = self.capsules[ci].body;
                if !fresh[body] {
                    continue;
                }
                let (bound, cap) = (out[body].0, mesh_caps[body]);
                let reach_to = bound.max(cap);
                let mid = nalgebra::center(&c.a, &c.b);
                let reach = centre_reach(c, self.margin_m);
                for &(si, _) in &self.shadow_targets[ci] {
                    if t.shadows[si] {
                        continue;
                    }
                    let o = &self.shadows[si];
                    // The contact zone's depth bounds the contact body's clearance to a workpiece from below.
                    if self.capsules[ci].group == Group::Contact && o.role == ObstacleRole::Workpiece && zone > reach_to
                    {
                        continue;
                    }
                    let mesh = matches!(o.shape, spindle_geometry::Obstacle::Mesh(_));
                    let tol = if mesh {
                        spindle_geometry::collision::MESH_DISTANCE_TOL_M
                    } else {
                        0.0
                    };
                    let sphere = self.shadow_spheres[si]
                        .map_or(f64::NEG_INFINITY, |(centre, r)| (mid - centre).norm() - reach - r - tol);
                    if sphere > reach_to {
                        continue;
                    }
                    let lower = match mesh {
                        false => self.shadow_clearance(ci, c, si, &links[body], sphere),
                        true if sphere >= FAR_M => sphere,
                        // The query answers at least KAPPA of the distance (parry's within `tol`),
                        // or its cap, which sets no bound; the hulls only raise it.
                        true => {
                            sphere.max(KAPPA * (capsule_obstacle(c, &o.shape).distance_m - tol) - tol - self.margin_m)
                        }
                    };
                    if lower <= bound || lower < cap {
                        t.shadows[si] = true;
                    }
                }
            }
        });
    }
}
