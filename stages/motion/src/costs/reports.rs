//! Per-task reachability reports over the first redundancy grid.

use crate::scene::{Hit, Scene};
use nalgebra::Point3;

use super::{theta_grid, TaskReport};

/// Reachability of task `t` over step 1 of the redundancy grid.
pub(super) fn task_report(scene: &Scene, t: usize) -> TaskReport {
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
    // The least-colliding solution over the angles tried names what blocks the task:
    // ranked by the hit capsule's distance, the exact depth for the best few.
    let contact = (feasible == 0 && inside.is_none())
        .then(|| {
            let mut hits: Vec<(f64, Vec<f64>, Hit)> = thetas
                .iter()
                .flat_map(|&th| scene.task_ik_checked(t, th))
                .filter_map(|(q, hit)| hit.map(|h| (scene.hit_capsule_distance_m(&q, &h), q, h)))
                .collect();
            hits.sort_by(|x, y| y.0.total_cmp(&x.0));
            hits.iter()
                .take(3)
                .map(|(_, q, h)| scene.hit_detail(q, h))
                .max_by(|x, y| x.distance_m.total_cmp(&y.distance_m))
        })
        .flatten();
    TaskReport {
        part_id: scene.part.id.0.clone(),
        task: task.id.0.clone(),
        reachable: reason.is_none(),
        feasible_thetas: feasible as u32,
        thetas_tried: thetas.len() as u32,
        reason,
        task_duration_s: task.task_duration_s,
        contact,
    }
}
