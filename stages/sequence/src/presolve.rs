//! Presolve of a part before it is sequenced: the tasks no tour can visit
//! (no feasible move at all; in a closed tour, a single one, found
//! repeatedly), the renumbering of the tasks that stay, and for a
//! configuration-consistent part the configurations a collision-free tour
//! can use and the task-level relaxation (the thesis' independent choice of
//! configurations per pair, a lower bound on every consistent tour).
//!
//! Feasibility is given as a predicate over node pairs, so the functions
//! know nothing of where the pairs come from.

use crate::error::SequenceError;
use crate::matrix::CostMatrix;
use crate::problem::Problem;

/// Tasks of `0..n` none of whose pairs is feasible (none when `n <= 1`).
pub fn walled_in(n: usize, feasible: impl Fn(usize, usize) -> bool) -> Vec<usize> {
    (0..n)
        .filter(|&v| n > 1 && (0..n).all(|u| u == v || !feasible(u, v)))
        .collect()
}

/// Tasks a closed tour cannot visit once `walled` are gone: each left with a single feasible
/// move (returned as the second task of the pair), found repeatedly since dropping one can
/// leave its neighbour with one, while more than three tasks remain.
pub fn one_move_left(n: usize, feasible: impl Fn(usize, usize) -> bool, walled: &[usize]) -> Vec<(usize, usize)> {
    let mut gone: Vec<bool> = (0..n).map(|v| walled.contains(&v)).collect();
    let mut out = Vec::new();
    loop {
        let next = (0..n).find_map(|v| {
            if gone[v] {
                return None;
            }
            let mut moves = (0..n).filter(|&u| !gone[u] && u != v && feasible(u, v));
            match (moves.next(), moves.next()) {
                (Some(to), None) => Some((v, to)),
                _ => None,
            }
        });
        match next {
            Some((v, to)) if n - out.len() - walled.len() > 3 => {
                gone[v] = true;
                out.push((v, to));
            }
            _ => return out,
        }
    }
}

/// The tasks kept after dropping some, and their new ids.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Renumbering {
    /// Old ids of the kept tasks, in order: new id k is `kept[k]`.
    pub kept: Vec<usize>,
    /// New id of every old id, `None` when dropped.
    pub id: Vec<Option<usize>>,
}

impl Renumbering {
    /// Keeps every task of `0..n` not in `dropped`, in order.
    pub fn dropping(n: usize, dropped: &[usize]) -> Self {
        let kept: Vec<usize> = (0..n).filter(|v| !dropped.contains(v)).collect();
        let mut id = vec![None; n];
        for (k, &v) in kept.iter().enumerate() {
            id[v] = Some(k);
        }
        Self { kept, id }
    }

    /// A pair in new ids, when both tasks are kept.
    pub fn pair(&self, (a, b): (usize, usize)) -> Option<(usize, usize)> {
        Some((self.id[a]?, self.id[b]?))
    }

    /// The kept tasks of a set (a cluster) in new ids, sorted, each once.
    pub fn nodes(&self, nodes: &[usize]) -> Vec<usize> {
        let mut out: Vec<usize> = nodes.iter().filter_map(|&v| self.id[v]).collect();
        out.sort_unstable();
        out.dedup();
        out
    }
}

/// The nodes of `sets` (one set per task) that a collision-free closed tour can use: each
/// needs feasible legs to usable nodes of two other sets (of the other set, with two sets),
/// pruned to a fixed point.
pub fn tour_capable(sets: &[Vec<usize>], leg: impl Fn(usize, usize) -> bool) -> Vec<Vec<usize>> {
    let need = 2.min(sets.len().saturating_sub(1));
    let mut usable = sets.to_vec();
    loop {
        let before = usable.clone();
        for (a, set) in usable.iter_mut().enumerate() {
            set.retain(|&u| {
                let reached = before
                    .iter()
                    .enumerate()
                    .filter(|&(b, s)| b != a && s.iter().any(|&v| leg(u, v)))
                    .take(need)
                    .count();
                reached >= need
            });
        }
        if usable == before {
            return usable;
        }
    }
}

/// The task-level relaxation of a set problem: for every two sets the feasible leg cheapest
/// by `key`, as a TSP whose set pairs without one are forbidden connections.
#[derive(Debug, Clone)]
pub struct SetRelaxation<L> {
    /// The TSP over the sets.
    pub problem: Problem,
    /// The chosen leg of every two sets, row-major `m x m`; `None` on the diagonal and where no leg is feasible.
    pub chosen: Vec<Option<L>>,
}

impl<L: Copy> SetRelaxation<L> {
    /// Chooses the cheapest feasible leg (`leg(u, v)`, `None` when infeasible) of every two sets.
    ///
    /// # Performance
    /// O(sum over set pairs of |A| |B|).
    pub fn new(
        sets: &[Vec<usize>],
        leg: impl Fn(usize, usize) -> Option<L>,
        key: impl Fn(L) -> f64,
    ) -> Result<Self, SequenceError> {
        let m = sets.len();
        let leg = &leg;
        let mut chosen: Vec<Option<L>> = vec![None; m * m];
        for a in 0..m {
            for b in (a + 1)..m {
                let pick = sets[a]
                    .iter()
                    .flat_map(|&u| sets[b].iter().filter_map(move |&v| leg(u, v)))
                    .min_by(|x, y| key(*x).total_cmp(&key(*y)));
                chosen[a * m + b] = pick;
                chosen[b * m + a] = pick;
            }
        }
        // Forbidden pairs never enter a tour; a cost above every tour keeps the matrix valid.
        let above_all = chosen.iter().flatten().map(|&l| key(l)).sum::<f64>() + 1.0;
        let matrix = CostMatrix::from_fn(m, |a, b| chosen[a * m + b].map_or(above_all, &key))?;
        let mut problem = Problem::new(matrix);
        problem.forbidden = (0..m)
            .flat_map(|a| ((a + 1)..m).map(move |b| (a, b)))
            .filter(|&(a, b)| chosen[a * m + b].is_none())
            .collect();
        Ok(Self { problem, chosen })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A path 0-1-2-3-4 plus the chord 0-2 and a walled-in task 5.
    fn feasible(u: usize, v: usize) -> bool {
        let (a, b) = (u.min(v), u.max(v));
        matches!((a, b), (0, 1) | (1, 2) | (2, 3) | (3, 4) | (0, 2))
    }

    #[test]
    fn walled_in_tasks_have_no_feasible_pair() {
        assert_eq!(walled_in(6, feasible), vec![5]);
        assert!(walled_in(1, |_, _| false).is_empty());
    }

    #[test]
    fn tasks_with_one_move_left_are_dropped_repeatedly() {
        // 4 has one move (to 3); without 4, 3 has one (to 2); then 0-1-2 is a triangle.
        assert_eq!(one_move_left(6, feasible, &[5]), vec![(4, 3), (3, 2)]);
        // Three tasks are a tour whatever their moves: none is dropped.
        assert!(one_move_left(3, |u, v| (u.min(v), u.max(v)) != (0, 2), &[]).is_empty());
    }

    #[test]
    fn renumbering_maps_kept_tasks_and_drops_pairs_with_gone_ones() {
        let r = Renumbering::dropping(5, &[1, 3]);
        assert_eq!(r.kept, vec![0, 2, 4]);
        assert_eq!(r.id, vec![Some(0), None, Some(1), None, Some(2)]);
        assert_eq!(r.pair((4, 0)), Some((2, 0)));
        assert_eq!(r.pair((0, 3)), None);
        assert_eq!(r.nodes(&[4, 3, 0, 4]), vec![0, 2]);
    }

    #[test]
    fn tour_capable_nodes_reach_two_other_sets() {
        // Nodes 4 (set 2) and 1 (set 0) reach one other set only: no closed tour can use them.
        let sets = vec![vec![0, 1], vec![2, 3], vec![4, 5]];
        let leg = |u: usize, v: usize| {
            let (a, b) = (u.min(v), u.max(v));
            !matches!((a, b), (2, 4) | (3, 4) | (1, 2) | (1, 3))
        };
        assert_eq!(tour_capable(&sets, leg), vec![vec![0], vec![2, 3], vec![5]]);
    }

    #[test]
    fn relaxation_picks_the_cheapest_feasible_leg_and_forbids_set_pairs_without_one() {
        let sets = vec![vec![0, 1], vec![2], vec![3]];
        let cost = |u: usize, v: usize| -> Option<(f64, f64)> {
            match (u.min(v), u.max(v)) {
                (0, 2) => Some((3.0, 3.0)),
                (1, 2) => Some((2.0, 5.0)),
                (0, 3) | (1, 3) => Some((1.0, 1.0)),
                _ => None,
            }
        };
        let by_time = SetRelaxation::new(&sets, cost, |l| l.0).unwrap();
        assert_eq!(by_time.chosen[1], Some((2.0, 5.0)));
        assert_eq!(by_time.problem.forbidden, vec![(1, 2)]);
        let by_objective = SetRelaxation::new(&sets, cost, |l| l.1).unwrap();
        assert_eq!(by_objective.chosen[1], Some((3.0, 3.0)));
        assert_eq!(by_objective.problem.costs.get(0, 1), 3.0);
    }
}
