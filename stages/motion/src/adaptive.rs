//! Adaptive method (thesis 3.6): first path, repulsion via points,
//! re-interpolation until free, optional via-point removal, Nelder-Mead over
//! (d, theta_A, theta_B).
//!
//! 1. First path (3.6.1): the direct method's optimum over the redundancy grid
//!    (obstacles ignored) gives theta_A,Start, theta_B,Start and the branches.
//! 2. Modified path (3.6.2): the joint path through A, the via points and B
//!    is checked; at the first collision the configuration is pushed away
//!    from the nearest obstacle point by the repulsion of 3.5 (repeated
//!    until that configuration is free) and stored
//!    as a via point between its neighbours in time; repeat until free. The
//!    path stops at each via point, every segment timed by the direct move's
//!    motion law, so that the collision-free motion is never faster than the
//!    direct one (thesis 3.6.4: 0.2109 s against 0.1825 s): one C2 spline
//!    through the via points ("cubic splines" read literally, `spline =
//!    true`) has a peak-to-mean speed ratio below the cubic law's 1.5 and
//!    can beat the direct move by more than its detour costs.
//! 3. Optional removal (3.6.5): every subset of the via points is
//!    re-interpolated; the fastest collision-free one is kept.
//! 4. Optimisation (3.6.3): Nelder-Mead over (d, theta_A, theta_B) from
//!    (d_start, theta_A,Start, theta_B,Start), with d_start the smallest
//!    distance of A's contact point to the obstacle planes (eq. 22), floored
//!    at `d_min_mm`. The branches stay those of the first path. With a
//!    configuration penalty the objective is time plus the ends' half penalties.

use crate::law::{spline_through, stop_at_waypoints, Trajectory};
use crate::methods::{half_penalty_s, Plan};
use crate::nelder_mead::{self, NelderMeadOptions};
use crate::redundancy::Candidate;
use crate::repulsion::{repulse, RepulsionParams};
use crate::scene::{Exemption, Scene};

/// Result of the adaptive method for one (d, theta_A, theta_B).
#[derive(Debug, Clone)]
pub struct AdaptiveResult {
    /// Repulsion distance d, m.
    pub d_m: f64,
    /// theta_A, rad.
    pub theta_a_rad: f64,
    /// theta_B, rad.
    pub theta_b_rad: f64,
    /// The motion.
    pub candidate: Candidate<Plan>,
    /// Via points before removal (equal to the plan's when removal is off).
    pub via_before_removal: usize,
    /// Movement time before removal, s.
    pub time_before_removal_s: f64,
}

/// The motion through `waypoints`: stopping at each, or one spline.
fn through(scene: &Scene, waypoints: &[Vec<f64>]) -> Trajectory {
    if scene.params.adaptive.spline {
        spline_through(&scene.limits, waypoints)
    } else {
        stop_at_waypoints(scene.params.law, &scene.limits, waypoints)
    }
}

/// The motion through `waypoints`, collision-checked and certified
/// ([`Scene::check_motion`]), with the first hit (a refused certification:
/// the body-obstacle pair nearest where it was refused, repelled as a hit).
fn through_checked(
    scene: &Scene,
    ex: &Exemption,
    waypoints: &[Vec<f64>],
) -> (Trajectory, Option<(f64, Vec<f64>, crate::scene::Hit)>) {
    let traj = through(scene, waypoints);
    let hit = scene.check_motion(&traj, Some(ex));
    (traj, hit)
}

/// Steps 2-3 for fixed configurations at A and B and repulsion distance `d_m`.
pub fn modified_path(
    scene: &Scene,
    ex: &Exemption,
    qa: &[f64],
    qb: &[f64],
    d_m: f64,
) -> Option<(Trajectory, Vec<Vec<f64>>, usize, f64)> {
    let ap = &scene.params.adaptive;
    let rep = ap
        .repulsion
        .clone()
        .unwrap_or_else(|| RepulsionParams::table_6(d_m))
        .with_distance(d_m);
    let mut waypoints = vec![qa.to_vec(), qb.to_vec()];
    let (traj, vias) = loop {
        let (traj, hit) = through_checked(scene, ex, &waypoints);
        let Some((t, q0, mut h)) = hit else {
            break (traj, waypoints[1..waypoints.len() - 1].to_vec());
        };
        if waypoints.len() - 2 >= ap.max_via_points {
            return None;
        }
        let mut q = q0;
        let mut free = false;
        for _ in 0..ap.max_repulsions {
            let Some(point) = scene.hit_point(&q, &h) else {
                break;
            };
            let frames = scene.joint_frames(&q);
            let next = repulse(&q, &frames, &point, &scene.q_min, &scene.q_max, &rep);
            if next == q {
                break;
            }
            q = next;
            match scene.check_config(&q, Some(ex)) {
                None => {
                    free = true;
                    break;
                }
                Some(h2) => h = h2,
            }
        }
        if !free {
            return None;
        }
        let knots = &traj.joints[0].knots_s;
        let seg = knots[1..].partition_point(|&k| k < t).min(waypoints.len() - 2);
        waypoints.insert(seg + 1, q);
    };
    let before = (vias.len(), traj.duration_s());
    if !ap.remove_via_points || vias.is_empty() {
        return Some((traj, vias, before.0, before.1));
    }
    // Every subset, fastest first; the first collision-free one wins.
    let m = vias.len().min(12);
    let mut subsets: Vec<(f64, u32)> = (0..(1u32 << m))
        .map(|mask| {
            let mut w = vec![qa.to_vec()];
            w.extend((0..m).filter(|i| mask & (1 << i) != 0).map(|i| vias[i].clone()));
            w.push(qb.to_vec());
            (through(scene, &w).duration_s(), mask)
        })
        .collect();
    subsets.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for (_, mask) in subsets {
        let mut w = vec![qa.to_vec()];
        w.extend((0..m).filter(|i| mask & (1 << i) != 0).map(|i| vias[i].clone()));
        w.push(qb.to_vec());
        let (traj, hit) = through_checked(scene, ex, &w);
        if hit.is_none() {
            return Some((traj, w[1..w.len() - 1].to_vec(), before.0, before.1));
        }
    }
    Some((traj, vias, before.0, before.1))
}

/// Eq. 22: smallest distance of a point to the obstacles' planes (a mesh: its surface), m.
pub fn d_start_m(scene: &Scene, a: usize) -> f64 {
    let p = nalgebra::Point3::from(scene.part.tasks[a].world_from_tool.translation.vector);
    scene
        .part
        .obstacles
        .iter()
        .map(|o| match &o.shape {
            spindle_geometry::Obstacle::Mesh(m) => m.mesh.surface_distance(&p),
            shape => shape
                .planes()
                .iter()
                .map(|pl| pl.eval(&p).abs())
                .fold(f64::INFINITY, f64::min),
        })
        .fold(f64::INFINITY, f64::min)
}

/// Steps 2-4 from the first path `(theta_A, theta_B, branches)`; returns the
/// result at the start point and the optimised one.
pub fn plan(
    scene: &Scene,
    a: usize,
    b: usize,
    start: (f64, f64, &str, &str),
) -> (Option<AdaptiveResult>, Option<AdaptiveResult>) {
    let ex = scene.exemption(a, b);
    let ap = &scene.params.adaptive;
    let (ta0, tb0, branch_a, branch_b) = start;
    let eval = |d_m: f64, ta: f64, tb: f64| -> Option<AdaptiveResult> {
        let ca = scene.task_configs(a, ta);
        let cb = scene.task_configs(b, tb);
        let x = ca.iter().find(|c| c.branch == branch_a)?;
        let y = cb.iter().find(|c| c.branch == branch_b)?;
        let (traj, vias, via_before, t_before) = modified_path(scene, &ex, &x.q, &y.q, d_m)?;
        Some(AdaptiveResult {
            d_m,
            theta_a_rad: ta,
            theta_b_rad: tb,
            candidate: Candidate {
                time_s: traj.duration_s(),
                penalty_s: half_penalty_s(x, y),
                branch_a: x.branch.clone(),
                branch_b: y.branch.clone(),
                detail: Plan {
                    trajectory: traj,
                    via_points: vias,
                    collides: false,
                    joints_a_rad: x.q.clone(),
                    joints_b_rad: y.q.clone(),
                },
            },
            via_before_removal: via_before,
            time_before_removal_s: t_before,
        })
    };
    let d0 = d_start_m(scene, a).max(ap.d_min_mm * 1e-3);
    let first = eval(d0, ta0, tb0);
    let mut best = first.clone();
    let opts = NelderMeadOptions {
        max_evals: ap.nm_max_evals,
        f_tol: 1e-5,
        x_tol: 1e-4,
        stall_evals: None,
    };
    let d_floor = ap.d_min_mm * 1e-3 * 0.2;
    nelder_mead::minimize(
        |x| {
            if x[0] < d_floor {
                return f64::INFINITY;
            }
            match eval(x[0], x[1], x[2]) {
                Some(r) => {
                    let t = r.candidate.cost_s();
                    if best.as_ref().is_none_or(|b| t < b.candidate.cost_s()) {
                        best = Some(r);
                    }
                    t
                }
                None => f64::INFINITY,
            }
        },
        &[d0, ta0, tb0],
        &[d0.max(0.005) / 2.0, 5f64.to_radians(), 5f64.to_radians()],
        &opts,
    );
    (first, best)
}
