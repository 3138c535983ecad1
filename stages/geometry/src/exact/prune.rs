//! Mesh queries of the exact phase: triangles grouped by plane, the
//! per-group box of the shape's part near the plane, closed-form capsule
//! tests (link hulls' support maps in [`super::climb`]). Every pruning
//! step is exact: it only drops triangles that cannot come within the margin.

use super::climb::{PosedDop, Warm};
use super::section::{polytope_section, Section};
use super::*;

/// The triangles of a mesh grouped by the plane they lie in. A convex shape wholly on one side of a
/// group's plane, farther than the margin, misses every triangle of the group: one support query per
/// group instead of one GJK per triangle (a machined face meshed finely is thousands of triangles on one plane).
pub(super) struct Patches {
    /// Group of each triangle (parry's triangle order, which is the BVH's leaf order).
    pub(super) of_triangle: Vec<u32>,
    /// Per group: unit normal, offset (n . x on the plane, m) and how far a vertex of the group
    /// may sit from the plane (m; infinite for a degenerate triangle, which is never cleared this way).
    pub(super) planes: Vec<(Vector, f64, f64)>,
}

impl Patches {
    pub(super) fn of(mesh: &TriMesh) -> Patches {
        let (vs, ts) = (mesh.vertices(), mesh.indices());
        // Planes equal to a nanometre (and 1e-9 in the normal) share a group; the tolerance pass below
        // makes the verdict exact whatever the rounding put together.
        let key = |x: f64| (x * 1e9).round() as i64;
        let mut groups = std::collections::HashMap::new();
        let mut planes: Vec<(Vector, f64, f64)> = Vec::new();
        let mut of_triangle = Vec::with_capacity(ts.len());
        for t in ts {
            let [a, b, c] = t.map(|k| vs[k as usize]);
            let n = (b - a).cross(c - a);
            let len = n.length();
            let id = if len > 0.0 && len.is_finite() {
                let n = n / len;
                let off = n.dot(a);
                *groups
                    .entry([key(n.x), key(n.y), key(n.z), key(off)])
                    .or_insert_with(|| {
                        planes.push((n, off, 0.0));
                        planes.len() as u32 - 1
                    })
            } else {
                planes.push((Vector::Z, 0.0, f64::INFINITY));
                planes.len() as u32 - 1
            };
            of_triangle.push(id);
        }
        for (t, &id) in ts.iter().zip(&of_triangle) {
            let (n, off, tol) = &mut planes[id as usize];
            for &k in t {
                *tol = tol.max((n.dot(vs[k as usize]) - *off).abs());
            }
        }
        Patches { of_triangle, planes }
    }
}

/// How far (m) a vertex may lie from the plane of the cluster a curved surface's triangle joins in
/// [`Patches::clustered`]: the slab of that group's test widens by as much, for every query near it.
const CLUSTER_DEVIATION_M: f64 = 4e-4;

/// Plane groups of at most this many triangles (a curved surface's: a quad of a revolved grid is two) are
/// regrouped into clusters by [`Patches::clustered`].
const LOOSE_GROUP: u32 = 2;

/// Most triangles in one cluster, so a cluster's plane test stays local to the shape it judges.
const MOST_IN_CLUSTER: usize = 64;

impl Patches {
    /// [`Patches::of`] with the small groups of a curved surface regrouped: edge-neighbouring triangles whose
    /// vertices lie within [`CLUSTER_DEVIATION_M`] of the plane of the cluster's first triangle (and face the
    /// same side) form one group whose flatness is the largest such distance. A group's test only drops the
    /// triangles a shape beyond its slab cannot reach, so it stays exact: it costs one plane test per
    /// cluster instead of one per triangle, and judges the cluster's triangles in a slab that much wider.
    pub(super) fn clustered(mesh: &TriMesh) -> Patches {
        let exact = Patches::of(mesh);
        let (vs, ts) = (mesh.vertices(), mesh.indices());
        let mut size = vec![0u32; exact.planes.len()];
        for &g in &exact.of_triangle {
            size[g as usize] += 1;
        }
        let loose = |t: usize| {
            let g = exact.of_triangle[t] as usize;
            size[g] <= LOOSE_GROUP && exact.planes[g].2.is_finite()
        };
        // Vertices equal bit for bit are one vertex; edges by their two vertices.
        let mut ids = std::collections::HashMap::with_capacity(vs.len());
        let vid: Vec<u32> = vs
            .iter()
            .enumerate()
            .map(|(k, v)| {
                *ids.entry([v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
                    .or_insert(k as u32)
            })
            .collect();
        let mut by_edge: std::collections::HashMap<(u32, u32), Vec<u32>> =
            std::collections::HashMap::with_capacity(3 * ts.len());
        for (t, tri) in ts.iter().enumerate() {
            let [a, b, c] = tri.map(|v| vid[v as usize]);
            for (p, q) in [(a, b), (b, c), (c, a)] {
                by_edge.entry((p.min(q), p.max(q))).or_default().push(t as u32);
            }
        }
        let mut of_triangle = vec![u32::MAX; ts.len()];
        let mut planes: Vec<(Vector, f64, f64)> = Vec::new();
        let mut kept = vec![u32::MAX; exact.planes.len()];
        let mut stack: Vec<usize> = Vec::new();
        for t in 0..ts.len() {
            if of_triangle[t] != u32::MAX {
                continue;
            }
            let g = exact.of_triangle[t] as usize;
            if !loose(t) {
                if kept[g] == u32::MAX {
                    planes.push(exact.planes[g]);
                    kept[g] = planes.len() as u32 - 1;
                }
                of_triangle[t] = kept[g];
                continue;
            }
            let (n, off, _) = exact.planes[g];
            let id = planes.len() as u32;
            let (mut tol, mut count) = (0.0f64, 1usize);
            of_triangle[t] = id;
            stack.push(t);
            while let Some(u) = stack.pop() {
                for &k in &ts[u] {
                    tol = tol.max((n.dot(vs[k as usize]) - off).abs());
                }
                let [a, b, c] = ts[u].map(|v| vid[v as usize]);
                for (p, q) in [(a, b), (b, c), (c, a)] {
                    for &w in &by_edge[&(p.min(q), p.max(q))] {
                        let w = w as usize;
                        if of_triangle[w] != u32::MAX || !loose(w) || count >= MOST_IN_CLUSTER {
                            continue;
                        }
                        let (nw, _, _) = exact.planes[exact.of_triangle[w] as usize];
                        let close = ts[w]
                            .iter()
                            .all(|&k| (n.dot(vs[k as usize]) - off).abs() <= CLUSTER_DEVIATION_M);
                        if close && nw.dot(n) > 0.5 {
                            of_triangle[w] = id;
                            count += 1;
                            stack.push(w);
                        }
                    }
                }
            }
            planes.push((n, off, tol));
        }
        Patches { of_triangle, planes }
    }
}

/// What [`near_triangles`] knows of a shape's extent, to keep only the triangles of a plane group
/// that can come near it.
enum Extent<'a> {
    /// A capsule: its axis (mesh frame) and radius.
    Capsule(Vector, Vector, f64),
    /// A polytope: its vertices (own frame), its edges, its pose in the mesh frame, a capsule
    /// enclosing it and a point inside it (both mesh frame).
    Polytope {
        centre: Vector,
        points: &'a [Vector],
        edges: &'a [[u32; 2]],
        mesh_from_own: Pose,
        bound: (Vector, Vector, f64),
        dop: &'a PosedDop,
    },
    /// Only the bounding box.
    Box,
}

type Aabb = parry3d_f64::bounding_volume::Aabb;

/// Grows `lo`-`hi` by the clipped piece of segment p-q (signed plane values `sp`, `sq`) to the slab of
/// half-width `w`.
fn clip_into(p: Vector, q: Vector, sp: f64, sq: f64, w: f64, lo: &mut Vector, hi: &mut Vector) {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let ds = sq - sp;
    if ds.abs() < 1e-300 {
        if sp.abs() > w {
            return;
        }
    } else {
        let (ta, tb) = ((-w - sp) / ds, (w - sp) / ds);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
        if t0 > t1 {
            return;
        }
    }
    for t in [t0, t1] {
        let x = p + (q - p) * t;
        *lo = lo.min(x);
        *hi = hi.max(x);
    }
}

/// The box (mesh frame) of a capsule's part within `w` of the plane `n . x = off`, grown by `grow`: every
/// point of the capsule that comes within `grow` of a triangle lying within `w - grow` of the plane is
/// inside it. `None` when no part of the capsule is that close to the plane.
fn capsule_slab_box(p: Vector, q: Vector, r: f64, n: Vector, off: f64, w: f64, grow: f64) -> Option<Aabb> {
    let (mut lo, mut hi) = (Vector::splat(f64::INFINITY), Vector::splat(f64::NEG_INFINITY));
    clip_into(p, q, n.dot(p) - off, n.dot(q) - off, w + r, &mut lo, &mut hi);
    (lo.x <= hi.x).then(|| Aabb::new(lo - Vector::splat(r + grow), hi + Vector::splat(r + grow)))
}

fn pt(v: Vector) -> Point3<f64> {
    Point3::new(v.x, v.y, v.z)
}

/// True when segment p-q comes within `reach` of the axis-aligned box `lo`-`hi` (a BVH node). First the
/// segment is clipped to the box grown by `reach` along each axis (a necessary condition, most nodes fail
/// it); on the clipped piece the squared distance `f(t) = sum_k excess_k(t)^2` is convex and piecewise
/// quadratic, with breakpoints where the segment crosses a face plane, and is minimised piece by piece in
/// closed form. Slack of 1e-12 m keeps rounding from dropping a node that touches at exactly `reach`.
pub(super) fn segment_box_within(p: Vector, q: Vector, lo: Vector, hi: Vector, reach: f64) -> bool {
    let reach = reach + 1e-12;
    let d = q - p;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..3 {
        let (pk, dk, l, h) = (p[k], d[k], lo[k] - reach, hi[k] + reach);
        if dk.abs() < 1e-300 {
            if pk < l || pk > h {
                return false;
            }
        } else {
            let (ta, tb) = ((l - pk) / dk, (h - pk) / dk);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
            if t0 > t1 {
                return false;
            }
        }
    }
    let r2 = reach * reach;
    let f = |t: f64| {
        let x = p + d * t;
        box_gap(x, lo, hi).length_squared()
    };
    if f(t0) <= r2 || f(t1) <= r2 {
        return true;
    }
    let mut breaks = [0.0f64; 8];
    breaks[0] = t0;
    breaks[1] = t1;
    let mut n = 2;
    for k in 0..3 {
        if d[k].abs() > 1e-300 {
            for s in [lo[k], hi[k]] {
                let t = (s - p[k]) / d[k];
                if t > t0 && t < t1 {
                    breaks[n] = t;
                    n += 1;
                }
            }
        }
    }
    let breaks = &mut breaks[..n];
    breaks.sort_unstable_by(f64::total_cmp);
    breaks
        .windows(2)
        .any(|w| f(piece_minimiser(p, d, lo, hi, [w[0], w[1]]).unwrap_or(w[0])) <= r2)
}

/// Where the squared distance from `p + d t` to the box `lo`-`hi` is least on the piece `w` between two
/// consecutive face crossings; `None` when the piece lies inside every slab (the distance is 0 there).
/// On such a piece each axis is inside its slab or beyond one fixed face, so the distance is one
/// quadratic in `t`, minimised in closed form.
pub(super) fn piece_minimiser(p: Vector, d: Vector, lo: Vector, hi: Vector, w: [f64; 2]) -> Option<f64> {
    let mid = p + d * (0.5 * (w[0] + w[1]));
    let (mut qa, mut qb) = (0.0, 0.0);
    for k in 0..3 {
        let face = if mid[k] < lo[k] {
            lo[k]
        } else if mid[k] > hi[k] {
            hi[k]
        } else {
            continue;
        };
        qa += d[k] * d[k];
        qb += d[k] * (p[k] - face);
    }
    (qa > 0.0).then(|| (-qb / qa).clamp(w[0], w[1]))
}

/// True when triangle `t` comes within `reach` of segment p-q: the triangle's sphere about its centroid
/// first (most candidates lie beside the axis), then the closed-form segment-triangle distance.
pub(super) fn capsule_near(p: Vector, q: Vector, reach: f64, t: [Vector; 3]) -> bool {
    let [a, b, c] = t;
    let centre = (a + b + c) / 3.0;
    let spread = (a - centre)
        .length()
        .max((b - centre).length())
        .max((c - centre).length());
    let axis = q - p;
    let s = ((centre - p).dot(axis) / axis.length_squared().max(1e-300)).clamp(0.0, 1.0);
    (centre - (p + axis * s)).length() <= reach + spread
        && crate::capsule::segment_triangle_distance(&pt(p), &pt(q), &pt(a), &pt(b), &pt(c)) <= reach
}

thread_local! {
    /// Per thread: the current query's stamp and, per plane group, (stamp, index in that query's judgements).
    static JUDGED_AT: std::cell::RefCell<(u64, Vec<(u64, u32)>)> = const { std::cell::RefCell::new((0, Vec::new())) };
}

/// A plane group as one query judged it.
struct Judged {
    group: u32,
    /// The group's plane, offset and slab half-width (margin plus the group's flatness).
    plane: (Vector, f64, f64),
    /// Box of the shape's part near the plane, from the shape's capsule (`None`: the plane separates them).
    coarse: Option<Aabb>,
    /// A polytope's own section near the plane, computed when a triangle first needs it.
    fine: Option<Option<Section>>,
    /// Triangles of the group that reached the polytope tests in this query.
    tried: u32,
}

/// Triangles of one plane group a polytope query tries by the capsule test and GJK alone before it clips
/// the polytope to the group's slab: on a merged surface a group is mostly a few large triangles, and the
/// section (every hull vertex and edge against the slab, a planar hull) costs about as much as GJK on ten
/// (on the 19-task casting: 4.75 s CPU never clipping, 4.8-4.9 s after 12, 5.2 s after 4, 9.0 s always).
const SECTION_AFTER: u32 = 16;

/// True when a convex shape (posed in the mesh's frame by `mesh_from_shape`, given by its support
/// map, one per side of a group's plane in `sides`, its extent and its box in the mesh's frame) comes within `margin_m` of a triangle of `mesh`
/// (touches one at zero margin), traversing its merged surface ([`super::merge`]). Of the BVH's candidates, a group whose plane separates the shape by more
/// than the margin is skipped whole; of the others, a triangle is tried (GJK) only when its box meets the
/// box of the shape's part near the group's plane and, for a polytope, when it lies within reach of the
/// polytope's enclosing capsule. `Some(m)` when near: every margin from `m` (at most `margin_m`; the
/// distance to the triangle that answered, less the slack) finds it near too.
fn near_triangles<S: SupportMap + ?Sized>(
    mesh: &ExactMesh,
    mesh_from_shape: &Pose,
    support: &S,
    sides: [&S; 2],
    extent: &Extent<'_>,
    aabb: &Aabb,
    margin_m: f64,
) -> Option<f64> {
    use parry3d_f64::bounding_volume::BoundingVolume;
    let (surface, patches, slack) = mesh.surface();
    // The merged surface lies within `slack` of the mesh: the margin grows by it.
    let margin_m = if slack > 0.0 {
        margin_m.max(0.0) + slack
    } else {
        margin_m
    };
    let margin = margin_m.max(0.0);
    let aabb = aabb.loosened(margin);
    let mut judged: Vec<Judged> = Vec::new();
    // A polytope's vertices in the mesh frame and their plane values, made on first use.
    let mut posed: Vec<Vector> = Vec::new();
    let mut side: Vec<f64> = Vec::new();
    let mut inside: Vec<Vector> = Vec::new();
    // The triangles sit in the mesh frame: their pose relative to the shape.
    let shape_from_mesh = mesh_from_shape.inverse();
    let (vs, ts) = (surface.vertices(), surface.indices());
    let query_node = parry3d_f64::partitioning::BvhNode::leaf(aabb, 0);
    // A capsule also prunes the nodes its axis passes farther than radius plus margin from (closed form).
    // A polytope prunes them by the capsule that encloses it.
    let axis = match extent {
        Extent::Capsule(p, q, r) | Extent::Polytope { bound: (p, q, r), .. } => Some((*p, *q, *r)),
        Extent::Box => None,
    };
    let reaches = |node: &parry3d_f64::partitioning::BvhNode| match axis {
        Some((p, q, r)) => segment_box_within(p, q, node.mins(), node.maxs(), r + margin),
        None => true,
    };
    // A polytope also prunes a node whose box GJK finds farther than the margin: on a dense curved
    // surface a free verdict otherwise visits every triangle within the enclosing capsule's reach.
    // Its discrete oriented polytope first: 26 plane tests drop most such nodes without GJK.
    let dop = match extent {
        Extent::Polytope { dop, centre, .. } => Some((dop, *centre)),
        _ => None,
    };
    let box_within = |node: &parry3d_f64::partitioning::BvhNode| {
        dop.is_none_or(|(dop, centre)| {
            let (lo, hi) = (node.mins(), node.maxs());
            if dop.beyond_box(lo, hi, margin) {
                return false;
            }
            // A point of the polytope clearly within the margin of the box proves what GJK would find
            // (the distance is at most that point's): its inner point, then its vertex farthest towards
            // the box's centre, one warm climb in place of GJK's several.
            if point_box_near(centre, lo, hi, margin) {
                return true;
            }
            let towards = shape_from_mesh.rotation * ((lo + hi) * 0.5 - centre);
            if point_box_near(
                mesh_from_shape.transform_point(support.local_support_point(towards)),
                lo,
                hi,
                margin,
            ) {
                return true;
            }
            let cuboid = Cuboid::new((hi - lo) * 0.5);
            let at = shape_from_mesh * Pose::from_translation((lo + hi) * 0.5);
            box_near(support, &at, &cuboid, margin)
        })
    };
    let mut last = usize::MAX;
    // Where each group's judgement sits in `judged`, stamped by query: a curved surface is thousands of
    // one-triangle groups, and searching `judged` for each would be quadratic in the candidates.
    let stamp = JUDGED_AT.with(|j| {
        let mut j = j.borrow_mut();
        j.0 += 1;
        if j.1.len() < patches.planes.len() {
            j.1.resize(patches.planes.len(), (0, 0));
        }
        j.0
    });
    for i in surface
        .bvh()
        .leaves(|node| node.intersects(&query_node) && reaches(node) && (node.is_leaf() || box_within(node)))
    {
        let group = patches.of_triangle[i as usize];
        // Neighbouring leaves mostly share a group: look at the last one before the list.
        if judged.get(last).is_none_or(|j| j.group != group) {
            let seen = JUDGED_AT.with(|j| {
                let (at_stamp, at) = j.borrow().1[group as usize];
                (at_stamp == stamp).then_some(at as usize)
            });
            last = match seen {
                Some(k) => k,
                None => {
                    let (n, off, tol) = patches.planes[group as usize];
                    let w = margin + tol;
                    let coarse = if !tol.is_finite() {
                        Some(aabb)
                    } else {
                        let hi = n.dot(sides[0].support_point(mesh_from_shape, n)) - off;
                        let lo = n.dot(sides[1].support_point(mesh_from_shape, -n)) - off;
                        if lo > w || hi < -w {
                            None
                        } else if let Some((p, q, r)) = axis {
                            capsule_slab_box(p, q, r, n, off, w, margin)
                        } else {
                            Some(aabb)
                        }
                    };
                    judged.push(Judged {
                        group,
                        plane: (n, off, w),
                        coarse,
                        fine: None,
                        tried: 0,
                    });
                    JUDGED_AT.with(|j| j.borrow_mut().1[group as usize] = (stamp, judged.len() as u32 - 1));
                    judged.len() - 1
                }
            };
        }
        let Some(coarse) = judged[last].coarse else {
            continue;
        };
        let [a, b, c] = ts[i as usize].map(|k| vs[k as usize]);
        let tri_box = Aabb::new(a.min(b).min(c), a.max(b).max(c));
        if !coarse.intersects(&tri_box) {
            continue;
        }
        let near = match extent {
            // Closed form for a capsule: its axis against the triangle.
            Extent::Capsule(p, q, r) => capsule_near(*p, *q, *r + margin, [a, b, c]).then_some(margin_m),
            Extent::Polytope {
                points,
                edges,
                mesh_from_own,
                bound: (p, q, r),
                dop,
                ..
            } => {
                // The polytope's own box near the plane (after the group's first few triangles), then the
                // enclosing capsule's reach (beyond it is beyond the polytope's), then GJK.
                let j = &mut judged[last];
                let (n, off, w) = j.plane;
                // The section pays for itself only over many triangles of one group: the first go to the
                // capsule test and GJK directly.
                j.tried += 1;
                // A degenerate group (infinite slab) has no section: GJK decides.
                let beside = j.tried > SECTION_AFTER
                    && w.is_finite()
                    && match j.fine.get_or_insert_with(|| {
                        if posed.is_empty() {
                            posed.extend(points.iter().map(|v| mesh_from_own.transform_point(*v)));
                        }
                        polytope_section(&posed, edges, n, off, w, margin, &mut side, &mut inside)
                    }) {
                        // No part of the polytope in the slab.
                        None => true,
                        Some(sec) => !sec.aabb.intersects(&tri_box) || sec.separates([a, b, c], margin),
                    };
                if beside || dop.beyond_triangle([a, b, c], margin) || !capsule_near(*p, *q, *r + margin, [a, b, c]) {
                    None
                } else {
                    gjk_near(support, &shape_from_mesh, surface, i, margin_m)
                }
            }
            Extent::Box => gjk_near(support, &shape_from_mesh, surface, i, margin_m),
        };
        if let Some(d) = near {
            return Some(if slack > 0.0 { d - slack } else { d });
        }
    }
    None
}

/// True when point `x` lies clearly (by 1e-9 m) inside the box `lo`-`hi` or within `margin` of it:
/// well inside GJK's tolerance, so GJK finds the shape holding `x` within the margin of the box too.
fn point_box_near(x: Vector, lo: Vector, hi: Vector, margin: f64) -> bool {
    (x - lo).min(hi - x).min_element() > 1e-9 || box_gap(x, lo, hi).length() < margin - 1e-9
}

/// GJK of a convex shape (posed relative to the mesh by `shape_from_mesh`) and triangle `i`: within
/// `margin_m`, or touching at zero margin; `Some` of the distance GJK found (0 touching, at most `margin_m`).
fn gjk_near<S: SupportMap + ?Sized>(
    support: &S,
    shape_from_mesh: &Pose,
    surface: &TriMesh,
    i: u32,
    margin_m: f64,
) -> Option<f64> {
    use parry3d_f64::query::details::{
        closest_points_support_map_support_map_with_params, intersection_test_support_map_support_map,
    };
    use parry3d_f64::query::gjk::{GJKResult, VoronoiSimplex};
    let tri = surface.triangle(i);
    if margin_m > 0.0 {
        // What parry's closest_points_support_map_support_map runs, keeping the distance.
        let simplex = &mut VoronoiSimplex::new();
        match closest_points_support_map_support_map_with_params(
            shape_from_mesh,
            support,
            &tri,
            margin_m,
            simplex,
            None,
        ) {
            GJKResult::ClosestPoints(a, b, _) => Some((a - b).length().min(margin_m)),
            GJKResult::Intersection => Some(0.0),
            GJKResult::NoIntersection(_) => None,
            // Not returned when closest points are asked for; the margin is what is known.
            GJKResult::Proximity(_) => Some(margin_m),
        }
    } else {
        intersection_test_support_map_support_map(shape_from_mesh, support, &tri).then_some(0.0)
    }
}

/// True unless GJK proves the convex shape farther than `margin` from the box (posed relative to the shape
/// by `shape_from_box`): touching or overlapping boxes count as near.
fn box_near<S: SupportMap + ?Sized>(support: &S, shape_from_box: &Pose, cuboid: &Cuboid, margin: f64) -> bool {
    use parry3d_f64::query::details::closest_points_support_map_support_map_with_params;
    use parry3d_f64::query::gjk::{GJKResult, VoronoiSimplex};
    let simplex = &mut VoronoiSimplex::new();
    !matches!(
        closest_points_support_map_support_map_with_params(shape_from_box, support, cuboid, margin, simplex, None),
        GJKResult::NoIntersection(_)
    )
}

/// [`near_triangles`] for a placed shape against a mesh; `None` for a pair it does not cover (mesh-mesh).
pub(super) fn mesh_near(a: &Placed<'_>, b: &Placed<'_>, margin_m: f64) -> Option<bool> {
    mesh_near_from(a, b, margin_m).map(|near| near.is_some())
}

/// [`mesh_near`] telling, when near, a margin from which every margin finds the pair near (see
/// [`near_triangles`]); the outer `None` for a pair it does not cover.
pub(super) fn mesh_near_from(a: &Placed<'_>, b: &Placed<'_>, margin_m: f64) -> Option<Option<f64>> {
    let (m, world_from_mesh, other) = match (a, b) {
        (Placed::Mesh(m, iso), o) | (o, Placed::Mesh(m, iso)) if !matches!(o, Placed::Mesh(..)) => (*m, *iso, o),
        _ => return None,
    };
    let (world_from_other, shape) = lower(other);
    let rel = pose(&world_from_mesh.inverse()) * world_from_other;
    Some(match (other, &shape) {
        (Placed::Convex(c, _), _) => {
            let (a, b, r) = c.climb.bound;
            let dop = PosedDop::new(&c.climb, &rel);
            let extent = Extent::Polytope {
                centre: rel.transform_point(c.climb.centre),
                points: &c.climb.points,
                edges: &c.climb.edges,
                mesh_from_own: rel,
                bound: (rel.transform_point(a), rel.transform_point(b), r),
                dop: &dop,
            };
            let warm = Warm::new(&c.climb);
            let aabb = warm.aabb(&rel);
            // Neighbouring groups have nearby normals: each side's support climbs on from its last answer
            // (the two sides alternating on one warm start would restart it across the hull every time).
            let (up, down) = (Warm::new(&c.climb), Warm::new(&c.climb));
            near_triangles(m, &rel, &warm, [&up, &down], &extent, &aabb, margin_m)
        }
        (_, Owned::Capsule(c)) => {
            let aabb = c.compute_aabb(&rel);
            let ends = Extent::Capsule(
                rel.transform_point(c.segment.a),
                rel.transform_point(c.segment.b),
                c.radius,
            );
            near_triangles(m, &rel, c, [c, c], &ends, &aabb, margin_m)
        }
        (_, Owned::Cuboid(c)) => near_triangles(m, &rel, c, [c, c], &Extent::Box, &c.compute_aabb(&rel), margin_m),
        _ => return None,
    })
}

#[cfg(test)]
mod tests;
