//! Whole-turn copies of the geometric solutions, enumerated lazily.
//!
//! A multi-turn joint (a URDF's +-360 deg) repeats every geometric solution
//! once per whole turn that fits its limits: the UR5e's five such joints give
//! 32 copies of each of its 8 branches. [`Solutions`] keeps each geometric
//! solution once with, per joint, its values in range, and enumerates the
//! copies on demand ([`Solutions::for_each`], no allocation per copy) or
//! builds them all ([`Solutions::into_vec`], what [`super::solve`] returns).

use std::f64::consts::PI;

use super::types::{Branch, IkSolution};
use crate::plain::PlainModel;

/// Whole-turn shifts k = -3..=3 tried per joint: a joint's range spans at most 6 turns.
const SHIFTS: usize = 7;

/// Whole turns of a value relative to the 2 pi window centred on `[lo, hi]`.
pub(crate) fn turn_of(q: f64, lo: f64, hi: f64) -> i8 {
    ((q - 0.5 * (lo + hi) + PI) / (2.0 * PI)).floor() as i8
}

/// Whole turns of each labelled joint relative to the 2 pi window centred on its range.
pub(crate) fn turns_of(model: &PlainModel, q: &[f64], skip: Option<usize>) -> [i8; 6] {
    let mut turns = [0i8; 6];
    let labelled = (0..q.len()).filter(|i| Some(*i) != skip);
    for (t, i) in turns.iter_mut().zip(labelled) {
        let [lo, hi] = model.joints[i].limits;
        *t = turn_of(q[i], lo, hi);
    }
    turns
}

/// One geometric solution: per joint its values within the limits with their turns.
#[derive(Debug, Clone)]
struct Shifted {
    branch: Option<Branch>,
    skip: Option<usize>,
    options: Vec<([(f64, i8); SHIFTS], usize)>,
}

impl Shifted {
    /// The shifts of `base` that fit the limits (joint `skip` left as it is); when some joint
    /// fits none, that joint and its smallest violation.
    fn new(
        model: &PlainModel,
        base: &[f64],
        skip: Option<usize>,
        branch: Option<Branch>,
    ) -> Result<Self, (usize, f64)> {
        let tol = 1e-9;
        let mut options = vec![([(0.0, 0); SHIFTS], 0); base.len()];
        for (j, (v, (values, count))) in base.iter().zip(options.iter_mut()).enumerate() {
            if Some(j) == skip {
                values[0] = (*v, 0);
                *count = 1;
                continue;
            }
            let [lo, hi] = model.joints[j].limits;
            let mut best_violation = f64::INFINITY;
            for k in -3i32..=3 {
                let c = v + 2.0 * PI * k as f64;
                if c >= lo - tol && c <= hi + tol {
                    let c = c.clamp(lo, hi);
                    values[*count] = (c, turn_of(c, lo, hi));
                    *count += 1;
                } else {
                    best_violation = best_violation.min((lo - c).max(c - hi));
                }
            }
            if *count == 0 {
                return Err((j, best_violation));
            }
        }
        Ok(Shifted { branch, skip, options })
    }

    /// A solution used as it is (numeric IK: no copies, no label).
    fn single(joints: &[f64], branch: Option<Branch>) -> Self {
        let options = joints
            .iter()
            .map(|v| {
                let mut values = [(0.0, 0); SHIFTS];
                values[0] = (*v, 0);
                (values, 1)
            })
            .collect();
        Shifted {
            branch,
            skip: None,
            options,
        }
    }

    fn count(&self) -> usize {
        self.options.iter().map(|o| o.1).product()
    }

    /// Calls `f` with every copy (joint 0 varying fastest) and its branch relabelled by its
    /// turns, in one joint buffer.
    fn each(&self, f: &mut dyn FnMut(&[f64], Option<Branch>)) {
        let n = self.options.len();
        let mut idx = vec![0usize; n];
        let mut joints: Vec<f64> = self.options.iter().map(|o| o.0[0].0).collect();
        for _ in 0..self.count() {
            let branch = self.branch.map(|mut b| {
                b.turns = [0; 6];
                let labelled = (0..n).filter(|j| Some(*j) != self.skip);
                for (slot, j) in b.turns.iter_mut().zip(labelled) {
                    *slot = self.options[j].0[idx[j]].1;
                }
                b
            });
            f(&joints, branch);
            for (j, (i, o)) in idx.iter_mut().zip(&self.options).enumerate() {
                *i += 1;
                let wrapped = *i == o.1;
                if wrapped {
                    *i = 0;
                }
                joints[j] = o.0[*i].0;
                if !wrapped {
                    break;
                }
            }
        }
    }
}

/// Every IK solution of a pose: the geometric solutions, each with its whole-turn copies
/// within the joint limits, enumerated on demand.
#[derive(Debug, Clone, Default)]
pub struct Solutions {
    sets: Vec<Shifted>,
}

impl Solutions {
    /// Adds a geometric solution's copies within the limits; when some joint fits none, adds
    /// nothing and returns that joint and its smallest violation.
    pub(crate) fn push(
        &mut self,
        model: &PlainModel,
        base: &[f64],
        skip: Option<usize>,
        branch: Option<Branch>,
    ) -> Option<(usize, f64)> {
        match Shifted::new(model, base, skip, branch) {
            Ok(s) => {
                self.sets.push(s);
                None
            }
            Err(violation) => Some(violation),
        }
    }

    /// Solutions used as they are (numeric IK).
    pub fn from_vec(solutions: &[IkSolution]) -> Self {
        Solutions {
            sets: solutions.iter().map(|s| Shifted::single(&s.joints, s.branch)).collect(),
        }
    }

    /// Number of solutions, copies included.
    pub fn len(&self) -> usize {
        self.sets.iter().map(Shifted::count).sum()
    }

    /// True when there is none.
    pub fn is_empty(&self) -> bool {
        self.sets.is_empty()
    }

    /// Number of geometric solutions (before the whole-turn copies).
    pub fn geometric(&self) -> usize {
        self.sets.len()
    }

    /// Calls `f` with every solution's joints and branch, in the order of [`Solutions::into_vec`].
    pub fn for_each(&self, mut f: impl FnMut(&[f64], Option<Branch>)) {
        for s in &self.sets {
            s.each(&mut f);
        }
    }

    /// Every solution as its own [`IkSolution`].
    pub fn into_vec(self) -> Vec<IkSolution> {
        let mut out = Vec::with_capacity(self.len());
        self.for_each(|joints, branch| {
            out.push(IkSolution {
                joints: joints.to_vec(),
                branch,
            })
        });
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fk::fk_tool;
    use crate::model::RobotModel;

    #[test]
    fn copies_enumerated_lazily_equal_the_built_ones_in_order() {
        let mut plain = RobotModel::shipped("viper_s650").unwrap().plain().clone();
        // Two multi-turn joints: every geometric solution has 2 or 3 values of each in range.
        for j in [3, 5] {
            plain.joints[j].limits = [-2.5 * PI, 2.5 * PI];
        }
        let model = RobotModel::new(plain);
        let q = [0.3, -0.4, 2.2, 0.5, 0.8, -1.0];
        let pose = fk_tool(&model, &q).unwrap();
        let lazy = super::super::solve_lazy(&model, &pose).unwrap();
        let built = super::super::solve(&model, &pose).unwrap();
        let mut visited = Vec::new();
        lazy.for_each(|joints, branch| {
            visited.push(IkSolution {
                joints: joints.to_vec(),
                branch,
            })
        });
        assert_eq!(visited, built);
        assert_eq!(lazy.len(), built.len());
        assert!(
            lazy.geometric() <= 8 && lazy.len() >= 4 * lazy.geometric(),
            "{} of {}",
            lazy.len(),
            lazy.geometric()
        );
        for s in &built {
            let turns = turns_of(&model, &s.joints, None);
            assert_eq!(s.branch.unwrap().turns, turns, "labels carry each copy's turns");
            let p = fk_tool(&model, &s.joints).unwrap();
            assert!((p.translation.vector - pose.translation.vector).norm() < 1e-9);
        }
        assert!(built
            .iter()
            .any(|s| s.joints.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-9)));
    }
}
