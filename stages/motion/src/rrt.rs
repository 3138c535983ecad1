//! RRT-Connect (Kuffner and LaValle 2000), the fallback before a pair is
//! declared infeasible: two trees grown from the start and end
//! configurations towards seeded random samples, each step at most
//! `step_deg` in every joint and checked by the planner's own check every
//! `check_step_deg`; the other tree greedily connects to each new node.
//! The path found is shortcut (seeded random pairs of its nodes joined
//! straight where the check allows) and timed as stop-and-go moves through
//! its nodes under the motion law; the timed motion is checked once more as
//! a whole. Budget: `max_samples` samples per attempt.

use crate::law::{stop_at_waypoints, Trajectory};
use crate::scene::{Exemption, Scene};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Parameters of the RRT-Connect fallback.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RrtParams {
    /// Run it before a graph or PRM pair is declared infeasible.
    pub enabled: bool,
    /// Random samples per attempt (the budget).
    pub max_samples: usize,
    /// Largest joint step of one tree extension, deg.
    pub step_deg: f64,
    /// End-configuration pairs tried (fastest direct moves first).
    pub attempts: usize,
    /// Shortcut trials on a found path.
    pub shortcuts: usize,
}

impl Default for RrtParams {
    fn default() -> Self {
        Self {
            enabled: true,
            max_samples: 1500,
            step_deg: 10.0,
            attempts: 3,
            shortcuts: 60,
        }
    }
}

/// A tree: nodes and each node's parent.
struct Tree {
    nodes: Vec<Vec<f64>>,
    parent: Vec<usize>,
}

impl Tree {
    fn new(root: &[f64]) -> Self {
        Tree {
            nodes: vec![root.to_vec()],
            parent: vec![0],
        }
    }
    fn nearest(&self, q: &[f64]) -> usize {
        let d = |x: &[f64]| x.iter().zip(q).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
        (0..self.nodes.len())
            .min_by(|&i, &j| d(&self.nodes[i]).total_cmp(&d(&self.nodes[j])))
            .unwrap_or(0)
    }
    /// Root-to-node path.
    fn path(&self, mut k: usize) -> Vec<Vec<f64>> {
        let mut out = vec![self.nodes[k].clone()];
        while k != 0 {
            k = self.parent[k];
            out.push(self.nodes[k].clone());
        }
        out.reverse();
        out
    }
}

/// Result of one extension.
enum Step {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

struct Planner<'s, 'a> {
    scene: &'s Scene<'a>,
    exempt: Exemption,
    step_rad: f64,
}

impl Planner<'_, '_> {
    /// The straight joint segment is free by the planner's check (its start is not re-checked).
    fn segment_free(&self, x: &[f64], y: &[f64]) -> bool {
        let span = x.iter().zip(y).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let n = (span / self.scene.params.check_step_deg.to_radians()).ceil().max(1.0) as usize;
        let mut q = vec![0.0; x.len()];
        (1..=n).all(|i| {
            let s = i as f64 / n as f64;
            for (k, v) in q.iter_mut().enumerate() {
                *v = x[k] + (y[k] - x[k]) * s;
            }
            self.scene.check_config(&q, Some(&self.exempt)).is_none()
        })
    }
    fn extend(&self, tree: &mut Tree, target: &[f64]) -> Step {
        let near = tree.nearest(target);
        let from = &tree.nodes[near];
        let span = from.iter().zip(target).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let s = if span <= self.step_rad {
            1.0
        } else {
            self.step_rad / span
        };
        let q: Vec<f64> = from.iter().zip(target).map(|(a, b)| a + (b - a) * s).collect();
        if !self.segment_free(from, &q) {
            return Step::Trapped;
        }
        tree.nodes.push(q);
        tree.parent.push(near);
        let k = tree.nodes.len() - 1;
        if s >= 1.0 {
            Step::Reached(k)
        } else {
            Step::Advanced(k)
        }
    }
    fn connect(&self, tree: &mut Tree, target: &[f64]) -> Step {
        loop {
            match self.extend(tree, target) {
                Step::Advanced(_) => continue,
                other => return other,
            }
        }
    }
}

/// A collision-free motion from `qa` to `qb` (both free under `exempt`),
/// with its via points, or `None` within the budget. The final path is
/// sampled, then certified ([`Scene::motion_blocked`]); a refused path is
/// `None` too, and the caller tries its next end pair.
pub fn connect(
    scene: &Scene,
    qa: &[f64],
    qb: &[f64],
    exempt: &Exemption,
    params: &RrtParams,
    seed: u64,
) -> Option<(Trajectory, Vec<Vec<f64>>)> {
    let planner = Planner {
        scene,
        exempt: *exempt,
        step_rad: params.step_deg.to_radians(),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut ta, mut tb) = (Tree::new(qa), Tree::new(qb));
    let mut swapped = false;
    let mut found = None;
    for _ in 0..params.max_samples {
        let sample: Vec<f64> = (0..scene.dof())
            .map(|j| rng.random_range(scene.q_min[j]..=scene.q_max[j]))
            .collect();
        let grown = match planner.extend(&mut ta, &sample) {
            Step::Trapped => None,
            Step::Advanced(k) | Step::Reached(k) => Some(k),
        };
        if let Some(k) = grown {
            let target = ta.nodes[k].clone();
            if let Step::Reached(m) = planner.connect(&mut tb, &target) {
                found = Some((k, m));
                break;
            }
        }
        std::mem::swap(&mut ta, &mut tb);
        swapped = !swapped;
    }
    let (k, m) = found?;
    let (from_a, from_b) = if swapped { (&tb, &ta) } else { (&ta, &tb) };
    let (ka, kb) = if swapped { (m, k) } else { (k, m) };
    let mut path = from_a.path(ka);
    let mut back = from_b.path(kb);
    back.reverse();
    path.extend(back.into_iter().skip(1));
    for _ in 0..params.shortcuts {
        if path.len() < 3 {
            break;
        }
        let i = rng.random_range(0..path.len() - 2);
        let j = rng.random_range(i + 2..path.len());
        if planner.segment_free(&path[i], &path[j]) {
            path.drain(i + 1..j);
        }
    }
    let traj = stop_at_waypoints(scene.params.law, &scene.limits, &path);
    if scene.motion_blocked(&traj, Some(exempt)).is_some() {
        return None;
    }
    let vias = path[1..path.len() - 1].to_vec();
    Some((traj, vias))
}
