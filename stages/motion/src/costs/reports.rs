//! Per-task reachability reports over the first redundancy grid.

use crate::scene::{Hit, HitDetail, Scene};
use nalgebra::Point3;
use rayon::prelude::*;

use super::{theta_grid, TaskReport};

/// A task's report and, when it is unreachable, its colliding solutions (joints, hit) to rank.
pub(super) type ReportAndHits = (TaskReport, Vec<(Vec<f64>, Hit)>);

/// Reachability of task `t` over step 1 of the redundancy grid.
pub(super) fn task_report(scene: &Scene, t: usize) -> ReportAndHits {
    let thetas = theta_grid(scene.params.redundancy.steps_deg.first().copied().unwrap_or(30.0));
    let task = &scene.part.tasks[t];
    let p = Point3::from(task.world_from_tool.translation.vector);
    scene.mark_inside(&p);
    let inside = scene.part.obstacles.iter().find(|o| o.shape.depth_m(&p) > 0.0);
    let feasible = thetas
        .iter()
        .filter(|&&th| !scene.task_configs(t, th).is_empty())
        .count();
    let reason = if let Some(o) = inside {
        Some(format!("contact point inside obstacle {}", o.id))
    } else if feasible == 0 {
        let ik: usize = thetas.iter().map(|&th| scene.task_ik_count(t, th)).sum();
        // Collision-free solutions that only the penalty rejected.
        let free: usize = if scene.has_penalty() {
            thetas
                .iter()
                .map(|&th| scene.task_ik_checked(t, th).iter().filter(|s| s.1.is_none()).count())
                .sum()
        } else {
            0
        };
        Some(if ik == 0 {
            "no theta and branch reaches the pose (out of reach or joint limits)".to_string()
        } else if free > 0 {
            format!("no admissible configuration under the configuration penalty ({free} collision-free)")
        } else {
            format!("all {ik} IK solutions over theta collide")
        })
    } else {
        None
    };
    // What blocks an unreachable task is ranked later, over the pool ([`with_contacts`]).
    let hits = if feasible == 0 && inside.is_none() {
        thetas
            .iter()
            .flat_map(|&th| scene.task_ik_checked(t, th))
            .filter_map(|(q, hit)| hit.map(|h| (q, h)))
            .collect()
    } else {
        Vec::new()
    };
    let report = TaskReport {
        part_id: scene.part.id.0.clone(),
        task: task.id.0.clone(),
        reachable: reason.is_none(),
        feasible_thetas: feasible as u32,
        thetas_tried: thetas.len() as u32,
        reason,
        task_duration_s: task.task_duration_s,
        contact: None,
    };
    (report, hits)
}

/// The reports with the contact of each unreachable task: the least-colliding
/// of its `hits` over the angles tried, ranked by the hit capsule's distance,
/// the exact depth for the best few. The distances are exact proximities,
/// dear for a task buried in a meshed part, and read no recording: they run
/// flat over every task's hits, so one such task does not hold a core alone.
pub(super) fn with_contacts(scene: &Scene, reports: Vec<ReportAndHits>) -> Vec<TaskReport> {
    let flat: Vec<(usize, &Vec<f64>, &Hit)> = reports
        .iter()
        .enumerate()
        .flat_map(|(t, (_, hits))| hits.iter().map(move |(q, h)| (t, q, h)))
        .collect();
    let distances = one_per_job(&flat, |&(_, q, h)| scene.hit_capsule_distance_m(q, h));
    let mut ranked: Vec<Vec<(f64, &Vec<f64>, &Hit)>> = vec![Vec::new(); reports.len()];
    for (&(t, q, h), d) in flat.iter().zip(distances) {
        ranked[t].push((d, q, h));
    }
    let best: Vec<(usize, &Vec<f64>, &Hit)> = ranked
        .iter_mut()
        .enumerate()
        .flat_map(|(t, hits)| {
            hits.sort_by(|x, y| y.0.total_cmp(&x.0));
            hits.iter().take(3).map(move |&(_, q, h)| (t, q, h))
        })
        .collect();
    let details = one_per_job(&best, |&(_, q, h)| scene.hit_detail(q, h));
    let mut contacts: Vec<Option<HitDetail>> = vec![None; reports.len()];
    for (&(t, _, _), d) in best.iter().zip(details) {
        // As `max_by`: the last of equally distant details.
        if contacts[t]
            .as_ref()
            .is_none_or(|c| d.distance_m.total_cmp(&c.distance_m).is_ge())
        {
            contacts[t] = Some(d);
        }
    }
    reports
        .into_iter()
        .zip(contacts)
        .map(|((report, _), contact)| TaskReport { contact, ..report })
        .collect()
}

/// `f` of every item in order, each item a job of the pool (an exact mesh query may take milliseconds).
fn one_per_job<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync + Send) -> Vec<R> {
    items.par_iter().with_max_len(1).map(f).collect()
}
