//! A convex polytope's section near a plane, for screening the triangles of
//! a mesh plane group before GJK: the polytope's part within the group's
//! slab, as a box and as an outline seen along the plane's normal.

use parry3d_f64::math::Vector;

type Aabb = parry3d_f64::bounding_volume::Aabb;

/// A polytope's part near a plane: the box (mesh frame) of its part within the slab, grown by the margin,
/// and the outline of that part seen along the plane's normal (a convex polygon in plane coordinates
/// `e1 . x`, `e2 . x`, counter-clockwise; empty when it is too thin to bound anything).
pub(super) struct Section {
    pub(super) aabb: Aabb,
    e1: Vector,
    e2: Vector,
    /// Per outline edge: its start and its outward unit normal (plane coordinates).
    outline: Vec<([f64; 2], [f64; 2])>,
}

impl Section {
    /// True when triangle `t` (lying within the slab) is farther than `margin` from the section in plane
    /// coordinates, proven by a separating line: an edge of the outline or of the triangle. Projecting onto
    /// the plane shortens no distance, and every polytope point within `margin` of the triangle lies in the
    /// slab, so such a triangle is farther than `margin` from the polytope (1e-12 m of slack for rounding).
    pub(super) fn separates(&self, t: [Vector; 3], margin: f64) -> bool {
        let o = &self.outline;
        if o.len() < 3 {
            return false;
        }
        let gap = margin + 1e-12;
        let tri = t.map(|v| [self.e1.dot(v), self.e2.dot(v)]);
        let beyond = |a: [f64; 2], n: [f64; 2], v: [f64; 2]| (v[0] - a[0]) * n[0] + (v[1] - a[1]) * n[1] > gap;
        if o.iter().any(|&(a, n)| tri.iter().all(|&v| beyond(a, n, v))) {
            return true;
        }
        // Triangle edges, normals pointing away from the opposite vertex.
        (0..3).any(|k| {
            let (a, b, c) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
            let (mut nx, mut ny) = (b[1] - a[1], a[0] - b[0]);
            let len = (nx * nx + ny * ny).sqrt();
            if len == 0.0 {
                return false;
            }
            if (c[0] - a[0]) * nx + (c[1] - a[1]) * ny > 0.0 {
                (nx, ny) = (-nx, -ny);
            }
            let n = [nx / len, ny / len];
            o.iter().all(|&(v, _)| beyond(a, n, v))
        })
    }
}

/// The [`Section`] of a polytope (vertices `pts` in the mesh frame) near the plane `n . x = off`: its
/// vertices in the slab of half-width `w` and its edges clipped to it (together every vertex of the
/// polytope's intersection with the slab), the plane values computed once per vertex so most edges are
/// dismissed by two comparisons. `None` when no part of it lies in the slab.
#[allow(clippy::too_many_arguments)]
pub(super) fn polytope_section(
    pts: &[Vector],
    edges: &[[u32; 2]],
    n: Vector,
    off: f64,
    w: f64,
    grow: f64,
    side: &mut Vec<f64>,
    inside: &mut Vec<Vector>,
) -> Option<Section> {
    side.clear();
    side.extend(pts.iter().map(|v| n.dot(*v) - off));
    inside.clear();
    for (v, s) in pts.iter().zip(side.iter()) {
        if s.abs() <= w {
            inside.push(*v);
        }
    }
    for &[i, j] in edges {
        let (si, sj) = (side[i as usize], side[j as usize]);
        // Wholly beyond one face of the slab, or wholly inside (its ends are in already).
        if (si > w && sj > w) || (si < -w && sj < -w) || (si.abs() <= w && sj.abs() <= w) {
            continue;
        }
        // The edge crosses a face of the slab (its ends differ in side, so si != sj): add the crossings.
        let (p, q) = (pts[i as usize], pts[j as usize]);
        for bound in [-w, w] {
            let t = (bound - si) / (sj - si);
            if t > 0.0 && t < 1.0 {
                inside.push(p + (q - p) * t);
            }
        }
    }
    if inside.is_empty() {
        return None;
    }
    let (mut lo, mut hi) = (inside[0], inside[0]);
    for v in inside.iter() {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    let aabb = Aabb::new(lo - Vector::splat(grow), hi + Vector::splat(grow));
    // A basis of the plane: the normal crossed with the axis it leans on least.
    let k = n.abs().min_position();
    let e1 = n.cross(Vector::AXES[k]).normalize();
    let e2 = n.cross(e1);
    let mut flat: Vec<[f64; 2]> = inside.iter().map(|v| [e1.dot(*v), e2.dot(*v)]).collect();
    let hull = convex_outline(&mut flat);
    // Outward normals (y, -x) of the counter-clockwise edges.
    let outline = (0..hull.len())
        .filter_map(|k| {
            let (a, b) = (hull[k], hull[(k + 1) % hull.len()]);
            let (nx, ny) = (b[1] - a[1], a[0] - b[0]);
            let len = (nx * nx + ny * ny).sqrt();
            (len > 0.0).then(|| (a, [nx / len, ny / len]))
        })
        .collect();
    Some(Section { aabb, e1, e2, outline })
}

/// The convex hull of points in the plane, counter-clockwise (Andrew's monotone chain; collinear points dropped).
fn convex_outline(points: &mut [[f64; 2]]) -> Vec<[f64; 2]> {
    points.sort_unstable_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(points.len() + 1);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(points.iter())
        } else {
            Box::new(points.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}
