//! Per-task IK: checked solutions, cached configurations and departures, frames and wrist centres.

use crate::family::touch;
use nalgebra::{Isometry3, Point3};
use spindle_geometry::fk::fk_unchecked;
use spindle_geometry::ik;

use super::{tool_pose, Config, Departures, Hit, Scene};

impl Scene<'_> {
    /// Every IK solution of a task at `theta_rad` with the planner's verdict.
    pub fn task_ik_checked(&self, task: usize, theta_rad: f64) -> Vec<(Vec<f64>, Option<Hit>)> {
        let pose = tool_pose(&self.part.tasks[task].world_from_tool, theta_rad);
        let exempt = self.exemption(task, task);
        self.solve_ik(&pose)
            .iter()
            .map(|s| (s.joints.clone(), self.check_config(&s.joints, Some(&exempt))))
            .collect()
    }

    /// IK solutions of task `task` at `theta_rad` that are collision-free at the
    /// task itself (contact zone exempt) and admissible under the penalty, cached.
    pub fn task_configs(&self, task: usize, theta_rad: f64) -> std::sync::Arc<Vec<Config>> {
        let key = (task, theta_rad.to_bits());
        if let Some((c, t)) = self.ik_cache.read().ok().and_then(|m| m.get(&key).cloned()) {
            if self.recording {
                touch::merge_into_open(self.addr(), &t);
            }
            return c;
        }
        let (configs, touched) = self.record(|| self.solve_task_configs(task, theta_rad));
        let configs = std::sync::Arc::new(configs);
        if let Ok(mut m) = self.ik_cache.write() {
            m.insert(key, (configs.clone(), touched));
        }
        configs
    }

    fn solve_task_configs(&self, task: usize, theta_rad: f64) -> Vec<Config> {
        let pose = tool_pose(&self.part.tasks[task].world_from_tool, theta_rad);
        let exempt = self.exemption(task, task);
        self.solve_ik(&pose)
            .iter()
            .filter(|s| self.check_config(&s.joints, Some(&exempt)).is_none())
            .filter_map(|s| {
                let penalty_s = match self.penalty {
                    Some(p) => p.penalty_s(&self.model, task, &s.joints)?,
                    None => 0.0,
                };
                Some(Config {
                    branch: s.branch.map_or_else(|| "numeric".to_string(), |b| b.to_string()),
                    q: s.joints.clone(),
                    penalty_s,
                })
            })
            .collect()
    }

    /// The departure of each of [`Scene::task_configs`]`(task, theta_rad)`:
    /// the same tool orientation and IK branch with the TCP backed off
    /// `graph.departure_mm` along the spindle axis (IK only, cached; whether
    /// it is free is [`Scene::departure_is_free`]).
    pub fn task_departures(&self, task: usize, theta_rad: f64) -> Departures {
        let key = (task, theta_rad.to_bits());
        if let Some(d) = self.departure_cache.read().ok().and_then(|m| m.get(&key).cloned()) {
            return d;
        }
        let back = nalgebra::Translation3::new(0.0, 0.0, -self.params.graph.departure_mm * 1e-3);
        let pose = tool_pose(&self.part.tasks[task].world_from_tool, theta_rad) * back;
        let sols = self.solve_ik(&pose);
        // Each solution's label once, not once per configuration it is compared with.
        let labels: Vec<Option<String>> = sols.iter().map(|s| s.branch.map(|b| b.to_string())).collect();
        let departures: Vec<Option<Vec<f64>>> = self
            .task_configs(task, theta_rad)
            .iter()
            .map(|c| {
                sols.iter()
                    .zip(&labels)
                    .find(|(_, label)| label.as_deref() == Some(c.branch.as_str()))
                    .map(|(s, _)| s.joints.clone())
            })
            .collect();
        let departures = std::sync::Arc::new(departures);
        if let Ok(mut m) = self.departure_cache.write() {
            m.insert(key, departures.clone());
        }
        departures
    }

    /// Whether departure `index` of [`Scene::task_departures`]`(task,
    /// theta_rad)` exists and it and the straight joint move to it from the
    /// task are collision-free (cached: checked only for the departures a
    /// planner gets to).
    pub fn departure_is_free(&self, task: usize, theta_rad: f64, index: usize) -> bool {
        let key = (task, theta_rad.to_bits(), index);
        if let Some((f, t)) = self.departure_free.read().ok().and_then(|m| m.get(&key).cloned()) {
            if self.recording {
                touch::merge_into_open(self.addr(), &t);
            }
            return f;
        }
        let (free, touched) = self.record(|| {
            self.task_departures(task, theta_rad)[index].as_ref().is_some_and(|d| {
                let exempt = self.exemption(task, task);
                let from = &self.task_configs(task, theta_rad)[index].q;
                let traj = crate::law::point_to_point(self.params.law, &self.limits, from, d);
                self.check_config(d, Some(&exempt)).is_none()
                    && self.trajectory_collides(&traj, Some(&exempt)).is_none()
            })
        });
        if let Ok(mut m) = self.departure_free.write() {
            m.insert(key, (free, touched));
        }
        free
    }

    /// All IK solutions of a task at `theta_rad`, ignoring collisions (for reports).
    pub fn task_ik_count(&self, task: usize, theta_rad: f64) -> usize {
        let pose = tool_pose(&self.part.tasks[task].world_from_tool, theta_rad);
        self.solve_ik(&pose).len()
    }

    /// Every IK solution of the tool pose `pose` (none when it is
    /// unreachable), through the family's memo when the scene has one.
    fn solve_ik(&self, pose: &Isometry3<f64>) -> std::sync::Arc<Vec<ik::IkSolution>> {
        let solve = || ik::solve(&self.model, pose).unwrap_or_default();
        match &self.ik_memo {
            Some((memo, mount)) => memo.solve(mount, pose, solve),
            None => std::sync::Arc::new(solve()),
        }
    }

    /// World frames turning with each joint (origin on the axis, z = axis):
    /// the frames of the repulsion formulas (eq. 15).
    pub fn joint_frames(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        let fk = fk_unchecked(&self.model, q);
        let bodies = self.model.bodies();
        let mut frames = vec![Isometry3::identity(); self.dof()];
        for (k, b) in bodies.iter().enumerate() {
            if let Some(j) = b.joint() {
                frames[j] = fk.world_from_link[k] * b.post.inverse();
            }
        }
        frames
    }

    /// Wrist centre (world) of configuration `q`.
    pub fn arm_wrist_centre(&self, q: &[f64]) -> Point3<f64> {
        fk_unchecked(&self.model, q).world_from_tool * self.wrist_in_tool
    }

    /// Wrist centre of the tool pose, if the robot has a spherical wrist.
    pub fn wrist_centre(&self, world_from_tool: &Isometry3<f64>) -> Option<Point3<f64>> {
        ik::wrist_centre(&self.model, world_from_tool)
    }
}
