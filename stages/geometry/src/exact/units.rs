//! The surface the near-tests traverse, in units: spatially compact runs of
//! at most [`MOST_IN_UNIT`] triangles of one plane group, under a BVH of the
//! units' boxes. A query judges a unit's group once and its box once, where
//! the BVH over single triangles took a node test per triangle and level
//! (a curved mesh near a hull is thousands of one-cluster candidates).
//! Every unit's box holds its triangles, so a box pruned is a unit whose
//! every triangle would have been pruned: the verdicts stay exact.

use super::prune::Patches;
use parry3d_f64::math::Vector;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy};
use parry3d_f64::shape::TriMesh;

type Aabb = parry3d_f64::bounding_volume::Aabb;

/// Most triangles in one unit: a unit's triangles are each screened by their box, so a unit is kept about
/// as small as the few a query near its corner needs.
const MOST_IN_UNIT: usize = 16;

/// A surface's units (see the module docs).
pub(super) struct Units {
    /// Per unit: its plane group.
    pub(super) group: Vec<u32>,
    /// Unit `u`'s triangles are `triangles[offsets[u]..offsets[u + 1]]`.
    offsets: Vec<u32>,
    /// Triangle indices of the surface, unit by unit.
    triangles: Vec<u32>,
    /// Their corners, in the same order (one contiguous run per unit).
    corners: Vec<[Vector; 3]>,
    /// The units' boxes (leaf `u` is unit `u`).
    pub(super) bvh: Bvh,
}

impl Units {
    /// The units of `surface` grouped into planes by `patches`: each group's triangles split at the median
    /// of their centroids along the widest axis until at most [`MOST_IN_UNIT`] remain.
    pub(super) fn of(surface: &TriMesh, patches: &Patches) -> Units {
        let (vs, ts) = (surface.vertices(), surface.indices());
        let corners_of = |t: u32| ts[t as usize].map(|k| vs[k as usize]);
        let centre = |t: u32| {
            let [a, b, c] = corners_of(t);
            (a + b + c) / 3.0
        };
        let mut by_group: Vec<Vec<u32>> = vec![Vec::new(); patches.planes.len()];
        for (t, &g) in patches.of_triangle.iter().enumerate() {
            by_group[g as usize].push(t as u32);
        }
        let mut units = Units {
            group: Vec::new(),
            offsets: vec![0],
            triangles: Vec::with_capacity(ts.len()),
            corners: Vec::with_capacity(ts.len()),
            bvh: Bvh::new(),
        };
        let mut boxes: Vec<Aabb> = Vec::new();
        let mut stack: Vec<Vec<u32>> = Vec::new();
        for (g, members) in by_group.into_iter().enumerate() {
            stack.push(members);
            while let Some(mut run) = stack.pop() {
                if run.is_empty() {
                    continue;
                }
                if run.len() > MOST_IN_UNIT {
                    let (lo, hi) = run.iter().fold(
                        (Vector::splat(f64::INFINITY), Vector::splat(f64::NEG_INFINITY)),
                        |(lo, hi), &t| (lo.min(centre(t)), hi.max(centre(t))),
                    );
                    let span = hi - lo;
                    let axis = if span.x >= span.y && span.x >= span.z {
                        0
                    } else if span.y >= span.z {
                        1
                    } else {
                        2
                    };
                    let mid = run.len() / 2;
                    run.select_nth_unstable_by(mid, |&a, &b| centre(a)[axis].total_cmp(&centre(b)[axis]));
                    let upper = run.split_off(mid);
                    stack.push(upper);
                    stack.push(run);
                    continue;
                }
                let mut lo = Vector::splat(f64::INFINITY);
                let mut hi = Vector::splat(f64::NEG_INFINITY);
                for &t in &run {
                    let c = corners_of(t);
                    for v in c {
                        lo = lo.min(v);
                        hi = hi.max(v);
                    }
                    units.triangles.push(t);
                    units.corners.push(c);
                }
                units.group.push(g as u32);
                units.offsets.push(units.triangles.len() as u32);
                boxes.push(Aabb::new(lo, hi));
            }
        }
        units.bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &boxes);
        units
    }

    /// Unit `u`'s triangles: (index in the surface, corners).
    pub(super) fn members(&self, u: u32) -> impl Iterator<Item = (u32, [Vector; 3])> + '_ {
        let range = self.offsets[u as usize] as usize..self.offsets[u as usize + 1] as usize;
        self.triangles[range.clone()]
            .iter()
            .copied()
            .zip(self.corners[range].iter().copied())
    }
}
