//! The displacement bound behind the motion checks. A point at distance rho
//! from a revolute axis moves along an arc of length rho |d theta|; along a
//! straight joint-space segment the path length of any capsule point of body
//! b is therefore at most `sum_j c[b][j] |dq_j|`, where `c[b][j]` bounds the
//! distance of b's capsule, mesh and hull points from every axis moved by
//! joint j (triangle inequality over the constant link translations and
//! prismatic travel, plus the body's farthest capsule, mesh or hull point). Prismatic joints
//! contribute their scale.

use crate::plain::{Motion, PlainModel};

/// Per-body, per-joint displacement coefficients (m/rad or m/m).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SweepBound {
    coeff: Vec<Vec<f64>>,
}

impl SweepBound {
    pub(crate) fn derive(model: &PlainModel) -> SweepBound {
        let n = model.dof();
        let nb = model.bodies.len();
        let mut extent = vec![None::<f64>; nb];
        for c in &model.capsules {
            let e = c.capsule.a.coords.norm().max(c.capsule.b.coords.norm()) + c.capsule.radius_m;
            let slot = &mut extent[c.link.0];
            *slot = Some(slot.map_or(e, |v: f64| v.max(e)));
        }
        let vertex_sets = model
            .meshes
            .iter()
            .map(|m| (m.link.0, m.mesh.vertices()))
            .chain(model.hulls.iter().map(|h| (h.link.0, h.hull.vertices())));
        for (link, vertices) in vertex_sets {
            let e = vertices.iter().fold(0.0f64, |acc, p| acc.max(p.coords.norm()));
            let slot = &mut extent[link];
            *slot = Some(slot.map_or(e, |v: f64| v.max(e)));
        }
        let travel = |k: usize| -> f64 {
            match &model.bodies[k].motion {
                Motion::Prismatic {
                    joint, scale, offset_m, ..
                } => {
                    let [lo, hi] = model.joints[*joint].limits;
                    lo.abs().max(hi.abs()) * scale.abs() + offset_m.abs()
                }
                _ => 0.0,
            }
        };
        let mut coeff = vec![vec![0.0; n]; nb];
        for b in 0..nb {
            let Some(ext) = extent[b] else { continue };
            let path = crate::fk::path_to(model, b);
            // Walk from b towards the base, accumulating the lever length.
            let mut lever = ext;
            for &k in path.iter().rev() {
                let body = &model.bodies[k];
                lever += body.post.translation.vector.norm();
                match &body.motion {
                    Motion::Revolute { joint, scale, .. } => coeff[b][*joint] += scale.abs() * lever,
                    Motion::Prismatic { joint, scale, .. } => coeff[b][*joint] += scale.abs(),
                    Motion::Fixed => {}
                }
                lever += body.pre.translation.vector.norm() + travel(k);
            }
        }
        SweepBound { coeff }
    }

    /// Upper bound (m) on the path length of any capsule point when the joints move by `dq` along a straight line.
    pub fn displacement_bound_m(&self, dq: &[f64]) -> f64 {
        self.coeff
            .iter()
            .map(|row| row.iter().zip(dq).map(|(c, d)| c * d.abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    /// The same bound for one body.
    pub fn body_bound_m(&self, body: usize, dq: &[f64]) -> f64 {
        self.coeff
            .get(body)
            .map_or(0.0, |row| row.iter().zip(dq).map(|(c, d)| c * d.abs()).sum())
    }
}
