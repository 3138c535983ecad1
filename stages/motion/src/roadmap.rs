//! Roadmaps shared by the graph method (3.3) and the PRM baseline (3.4.1):
//! nodes in the space of the first `k` joints, branches weighted by the
//! motion law's time over those joints (eq. 10), all-pairs shortest times
//! computed once per part and reused for every task pair.
//!
//! Graph method: a line swept-sphere volume (SSV) encloses the workpiece
//! bodies; m1 points per section lie on the surface at distance R_tool from
//! it, the section is cloned m2 times about the SSV axis, the poles counted
//! once: N_p = m2 (m1 - 2) + 2 (eq. 9). Each point gets every wrist-centre IK
//! solution (joints 1-3) that is inside the limits and whose arm is clear
//! (`Scene::check_arm`); points connect to their 8 neighbours of the net
//! within the same shoulder/elbow branch, and a branch survives when the arm
//! stays clear along it.
//!
//! PRM: `samples` random configurations of all joints (joints 1-3 within the
//! tasks' range plus a margin, the wrist joints over their full range), kept
//! when collision-free, each connected to its `neighbours` nearest in C-space
//! when the straight joint move between them is free.

use crate::catalog::ObstacleRole;
use crate::dijkstra::{Adjacency, AllPairs};
use crate::family::touch::Touched;
use crate::law::move_time_s;
use crate::scene::Scene;
use nalgebra::{Point3, Rotation3, Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// A line SSV: segment `a`-`b` swept by `radius_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSsv {
    /// First end of the axis segment, m.
    pub a: Point3<f64>,
    /// Second end, m.
    pub b: Point3<f64>,
    /// Radius, m.
    pub radius_m: f64,
}

/// Counts of the net (Test 1: 227 points, 56 feasible, 46 connected).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NetStats {
    /// Points of the net (eq. 9) or PRM samples drawn.
    pub points: usize,
    /// Points with at least one feasible configuration.
    pub feasible_points: usize,
    /// Points with a feasible configuration on at least one branch.
    pub connected_points: usize,
    /// Roadmap nodes (point x arm branch).
    pub nodes: usize,
    /// Roadmap branches.
    pub edges: usize,
}

/// A roadmap over the first `k` joints.
#[derive(Debug, Clone)]
pub struct Roadmap {
    /// Joints the nodes fix (3 for the graph method, all for the PRM).
    pub k: usize,
    /// Node joint values (length `k`), rad.
    pub nodes: Vec<Vec<f64>>,
    /// Wrist-centre position of each node (world, m), for reports.
    pub wrist_m: Vec<Point3<f64>>,
    /// Branches.
    pub adj: Adjacency,
    /// Shortest times between all nodes.
    pub apsp: AllPairs,
    /// Counts.
    pub stats: NetStats,
    /// The safe volume (graph method).
    pub ssv: Option<LineSsv>,
}

/// Minimum-volume line SSV over candidate axes enclosing the workpiece bodies.
pub fn workpiece_ssv(scene: &Scene) -> Option<LineSsv> {
    ssv_of(&scene.part.obstacles)
}

/// [`workpiece_ssv`] of a list of obstacles (its workpiece bodies).
pub fn ssv_of(obstacles: &[crate::catalog::PartObstacle]) -> Option<LineSsv> {
    let mut corners = Vec::new();
    let mut axes: Vec<Vector3<f64>> = vec![Vector3::x(), Vector3::y(), Vector3::z()];
    for o in obstacles.iter().filter(|o| o.role == ObstacleRole::Workpiece) {
        // A mesh is enclosed by its own vertices, not by its box.
        match &o.shape {
            spindle_geometry::Obstacle::Mesh(m) => corners.extend_from_slice(m.mesh.vertices()),
            shape => corners.extend(shape.obb().iter().flat_map(|b| b.corners())),
        }
        if let Some(obb) = o.shape.obb() {
            for k in 0..3 {
                axes.push(obb.rotation * Vector3::ith(k, 1.0));
            }
        }
    }
    if corners.is_empty() {
        return None;
    }
    let mut best: Option<(f64, LineSsv)> = None;
    for u in axes {
        let u = u.normalize();
        let v = u
            .cross(&if u.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() })
            .normalize();
        let w = u.cross(&v);
        let proj = |p: &Point3<f64>| (p.coords.dot(&u), p.coords.dot(&v), p.coords.dot(&w));
        let (mut t0, mut t1, mut v0, mut v1, mut w0, mut w1) =
            (f64::MAX, f64::MIN, f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for c in &corners {
            let (t, pv, pw) = proj(c);
            t0 = t0.min(t);
            t1 = t1.max(t);
            v0 = v0.min(pv);
            v1 = v1.max(pv);
            w0 = w0.min(pw);
            w1 = w1.max(pw);
        }
        let (cv, cw) = ((v0 + v1) / 2.0, (w0 + w1) / 2.0);
        let r = corners
            .iter()
            .map(|c| {
                let (_, pv, pw) = proj(c);
                ((pv - cv).powi(2) + (pw - cw).powi(2)).sqrt()
            })
            .fold(0.0, f64::max);
        let base = v * cv + w * cw;
        let ssv = LineSsv {
            a: Point3::from(base + u * t0),
            b: Point3::from(base + u * t1),
            radius_m: r,
        };
        let vol = std::f64::consts::PI * r * r * ((t1 - t0) + 4.0 / 3.0 * r);
        if best.as_ref().is_none_or(|(bv, _)| vol < *bv - 1e-12) {
            best = Some((vol, ssv));
        }
    }
    best.map(|b| b.1)
}

/// The net points (eq. 9) at distance `offset_m` from the SSV, with their
/// 8-neighbour connections as index pairs.
pub fn net_points(ssv: &LineSsv, offset_m: f64, m1: usize, m2: usize) -> (Vec<Point3<f64>>, Vec<(usize, usize)>) {
    let axis = ssv.b - ssv.a;
    let len = axis.norm();
    let u = if len > 1e-12 { axis / len } else { Vector3::x() };
    let v = u
        .cross(&if u.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() })
        .normalize();
    let r = ssv.radius_m + offset_m;
    // The half-stadium contour from pole a to pole b: quarter circle, side, quarter circle.
    let arc = std::f64::consts::FRAC_PI_2 * r;
    let total = 2.0 * arc + len;
    let contour = |s: f64| -> (f64, f64) {
        if s <= arc {
            let phi = s / r;
            (-r * phi.cos(), r * phi.sin())
        } else if s <= arc + len {
            (s - arc, r)
        } else {
            let phi = (s - arc - len) / r;
            (len + r * phi.sin(), r * phi.cos())
        }
    };
    let m1 = m1.max(3);
    let m2 = m2.max(3);
    let mut pts = vec![ssv.a - u * r];
    let ring = |i: usize, k: usize| 1 + (i - 1) * m2 + k;
    for i in 1..m1 - 1 {
        let (t, rho) = contour(total * i as f64 / (m1 - 1) as f64);
        for k in 0..m2 {
            let rot = Rotation3::from_axis_angle(
                &Unit::new_normalize(u),
                2.0 * std::f64::consts::PI * k as f64 / m2 as f64,
            );
            pts.push(ssv.a + u * t + rot * (v * rho));
        }
    }
    pts.push(ssv.b + u * r);
    let last = pts.len() - 1;
    let mut edges = Vec::new();
    for k in 0..m2 {
        edges.push((0, ring(1, k)));
        edges.push((ring(m1 - 2, k), last));
    }
    for i in 1..m1 - 1 {
        for k in 0..m2 {
            let k1 = (k + 1) % m2;
            edges.push((ring(i, k), ring(i, k1)));
            if i + 1 < m1 - 1 {
                edges.push((ring(i, k), ring(i + 1, k)));
                edges.push((ring(i, k), ring(i + 1, k1)));
                edges.push((ring(i, k1), ring(i + 1, k)));
            }
        }
    }
    (pts, edges)
}

/// Whether the straight joint move from `a` to `b` (first `k` joints moving,
/// the rest held at `rest`) keeps the arm clear, checked every check step.
fn arm_segment_clear(scene: &Scene, a: &[f64], b: &[f64], rest: &[f64]) -> bool {
    let step = scene.params.check_step_deg.to_radians();
    let span = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let n = ((span / step).ceil() as usize).max(1);
    let mut q = rest.to_vec();
    for i in 1..n {
        let s = i as f64 / n as f64;
        for j in 0..a.len() {
            q[j] = a[j] + (b[j] - a[j]) * s;
        }
        let wrist = scene.arm_wrist_centre(&q);
        if !scene.check_arm(&q, &wrist) {
            return false;
        }
    }
    true
}

impl Roadmap {
    /// The graph method's net of wrist-centre via points for the scene's part.
    pub fn graph(scene: &Scene) -> Option<Self> {
        let ssv = workpiece_ssv(scene)?;
        let gp = &scene.params.graph;
        let (pts, net_edges) = net_points(&ssv, scene.r_tool_m, gp.m1, gp.m2);
        let dof = scene.dof();
        let mut nodes = Vec::new();
        let mut wrist_m = Vec::new();
        let mut node_of: Vec<Vec<(String, usize)>> = vec![Vec::new(); pts.len()];
        // Points and branches are checked in parallel, then numbered in order
        // (each job records its own checks: see `Scene::record`).
        let per_point: Vec<(Vec<(String, Vec<f64>)>, Touched)> = pts
            .par_iter()
            .map(|p| {
                scene.record(|| {
                    let sols = spindle_geometry::ik::solve_wrist_centre(&scene.model, p).unwrap_or_default();
                    let mut kept = Vec::new();
                    for s in sols {
                        let mut q = vec![0.0; dof];
                        q[..3].copy_from_slice(&s.joints);
                        if scene.check_arm(&q, p) {
                            kept.push((format!("{:?}/{:?}", s.shoulder, s.elbow), s.joints.to_vec()));
                        }
                    }
                    kept
                })
            })
            .collect();
        for (pi, (kept, touched)) in per_point.into_iter().enumerate() {
            scene.merge_recorded(&touched);
            for (key, joints) in kept {
                // Multi-turn copies of one branch stay separate nodes.
                node_of[pi].push((key, nodes.len()));
                nodes.push(joints);
                wrist_m.push(pts[pi]);
            }
        }
        let mut adj: Adjacency = vec![Vec::new(); nodes.len()];
        let rest = vec![0.0; dof];
        let mut edges = 0;
        let per_edge: Vec<(Vec<(usize, usize, f64)>, Touched)> = net_edges
            .par_iter()
            .map(|&(p, p2)| {
                scene.record(|| {
                    let mut found = Vec::new();
                    for (k1, n1) in &node_of[p] {
                        for (k2, n2) in &node_of[p2] {
                            if k1 != k2 {
                                continue;
                            }
                            let (a, b) = (&nodes[*n1], &nodes[*n2]);
                            let mut qa = rest.clone();
                            qa[..3].copy_from_slice(a);
                            let mut qb = rest.clone();
                            qb[..3].copy_from_slice(b);
                            if arm_segment_clear(scene, &qa[..3], &qb[..3], &rest) {
                                found.push((*n1, *n2, move_time_s(scene.params.law, &scene.limits, &qa, &qb, 0..3)));
                            }
                        }
                    }
                    found
                })
            })
            .collect();
        for (found, touched) in per_edge {
            scene.merge_recorded(&touched);
            for (n1, n2, w) in found {
                adj[n1].push((n2, w));
                adj[n2].push((n1, w));
                edges += 1;
            }
        }
        let feasible_points = node_of.iter().filter(|v| !v.is_empty()).count();
        let connected_points = node_of
            .iter()
            .filter(|v| v.iter().any(|(_, n)| !adj[*n].is_empty()))
            .count();
        let stats = NetStats {
            points: pts.len(),
            feasible_points,
            connected_points,
            nodes: nodes.len(),
            edges,
        };
        let apsp = AllPairs::new(&adj);
        Some(Self {
            k: 3,
            nodes,
            wrist_m,
            adj,
            apsp,
            stats,
            ssv: Some(ssv),
        })
    }

    /// The PRM roadmap (seeded), sampled around the tasks' joint 1-3 range.
    pub fn prm(scene: &Scene, task_configs: &[Vec<f64>], seed: u64) -> Self {
        let pp = &scene.params.prm;
        let dof = scene.dof();
        let margin = pp.j123_margin_deg.to_radians();
        let mut lo = scene.q_min.clone();
        let mut hi = scene.q_max.clone();
        if !task_configs.is_empty() {
            for j in 0..3.min(dof) {
                let mn = task_configs.iter().map(|q| q[j]).fold(f64::MAX, f64::min);
                let mx = task_configs.iter().map(|q| q[j]).fold(f64::MIN, f64::max);
                lo[j] = (mn - margin).max(scene.q_min[j]);
                hi[j] = (mx + margin).min(scene.q_max[j]);
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut nodes = Vec::new();
        for _ in 0..pp.samples {
            let q: Vec<f64> = (0..dof)
                .map(|j| {
                    if hi[j] > lo[j] {
                        rng.random_range(lo[j]..=hi[j])
                    } else {
                        lo[j]
                    }
                })
                .collect();
            if scene.check_config(&q, None).is_none() {
                nodes.push(q);
            }
        }
        let n = nodes.len();
        let mut adj: Adjacency = vec![Vec::new(); n];
        let mut edges = 0;
        let mut linked = std::collections::HashSet::new();
        for i in 0..n {
            let mut near: Vec<(f64, usize)> = (0..n)
                .filter(|&j| j != i)
                .map(|j| {
                    (
                        nodes[i]
                            .iter()
                            .zip(&nodes[j])
                            .map(|(a, b)| (a - b).powi(2))
                            .sum::<f64>(),
                        j,
                    )
                })
                .collect();
            near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for &(_, j) in near.iter().take(pp.neighbours) {
                let key = (i.min(j), i.max(j));
                if !linked.insert(key) {
                    continue;
                }
                let traj = crate::law::point_to_point(scene.params.law, &scene.limits, &nodes[i], &nodes[j]);
                if scene.trajectory_collides(&traj, None).is_none() {
                    let w = traj.duration_s();
                    adj[i].push((j, w));
                    adj[j].push((i, w));
                    edges += 1;
                }
            }
        }
        let wrist_m = nodes.iter().map(|q| scene.arm_wrist_centre(q)).collect();
        let connected = adj.iter().filter(|a| !a.is_empty()).count();
        let stats = NetStats {
            points: pp.samples,
            feasible_points: n,
            connected_points: connected,
            nodes: n,
            edges,
        };
        let apsp = AllPairs::new(&adj);
        Self {
            k: dof,
            nodes,
            wrist_m,
            adj,
            apsp,
            stats,
            ssv: None,
        }
    }
}
