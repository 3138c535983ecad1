//! Comb cuts whose teeth are paths of edges at 1 (a heuristic separator).
//!
//! A comb is a handle H and an odd number k >= 3 of pairwise disjoint teeth
//! T_j, each meeting H and its complement; every tour satisfies
//! x(delta(H)) + sum x(delta(T_j)) >= 3k + 1 (Grötschel & Padberg 1979), or,
//! with the degree equations, x(E(H)) + sum x(E(T_j)) <= |H| + sum |T_j| -
//! (3k + 1) / 2. The handles are the components of the fractional edges (as
//! for the blossom heuristic); the teeth are the maximal paths of edges at 1
//! that cross a handle's boundary. Such a path is tight (x(delta(T)) = 2 under
//! the degree equations), and the paths partition the nodes, so the teeth are
//! disjoint: where two edges at 1 leave a handle along one path, the path is
//! one tooth rather than two teeth meeting outside it, which the blossom
//! heuristic cannot express.

use crate::cut::{Cut, CUT_EPS, INT_EPS};

/// Violated combs with path teeth of the LP point `x` over the columns `edges` of an `n`-node LP.
///
/// # Performance
/// O(n + |edges|) per handle.
pub(crate) fn path_tooth_combs(n: usize, edges: &[(usize, usize)], x: &[f64]) -> Vec<Cut> {
    let mut root: Vec<usize> = (0..n).collect();
    fn find(root: &mut [usize], mut v: usize) -> usize {
        while root[v] != v {
            root[v] = root[root[v]];
            v = root[v];
        }
        v
    }
    let mut frac_root: Vec<usize> = (0..n).collect();
    let mut frac_deg = vec![0usize; n];
    for (e, &(a, b)) in edges.iter().enumerate() {
        if x[e] >= 1.0 - INT_EPS {
            let (ra, rb) = (find(&mut root, a), find(&mut root, b));
            root[ra.max(rb)] = ra.min(rb);
        } else if x[e] > INT_EPS {
            let (ra, rb) = (find(&mut frac_root, a), find(&mut frac_root, b));
            frac_root[ra.max(rb)] = ra.min(rb);
            frac_deg[a] += 1;
            frac_deg[b] += 1;
        }
    }
    let path: Vec<usize> = (0..n).map(|v| find(&mut root, v)).collect();
    let handle_of: Vec<usize> = (0..n).map(|v| find(&mut frac_root, v)).collect();
    let mut cuts = Vec::new();
    for h in 0..n {
        // One handle per fractional component, named by its smallest node.
        if handle_of[h] != h || frac_deg[h] == 0 {
            continue;
        }
        let inside: Vec<bool> = (0..n).map(|v| handle_of[v] == h && frac_deg[v] > 0).collect();
        let size = inside.iter().filter(|&&b| b).count();
        if size < 3 {
            continue;
        }
        // Paths with nodes on both sides of the handle, by their smallest node.
        let mut meets_in = vec![false; n];
        let mut meets_out = vec![false; n];
        for v in 0..n {
            if inside[v] {
                meets_in[path[v]] = true;
            } else {
                meets_out[path[v]] = true;
            }
        }
        let mut teeth: Vec<usize> = (0..n).filter(|&p| meets_in[p] && meets_out[p]).collect();
        if teeth.len().is_multiple_of(2) {
            teeth.pop();
        }
        let k = teeth.len();
        if k < 3 {
            continue;
        }
        let mut tooth = vec![false; n];
        for &p in &teeth {
            tooth[p] = true;
        }
        let in_tooth = |v: usize| tooth[path[v]];
        let teeth_nodes = (0..n).filter(|&v| in_tooth(v)).count();
        let terms: Vec<(usize, f64)> = edges
            .iter()
            .enumerate()
            .filter_map(|(e, &(a, b))| {
                let c = f64::from(u8::from(inside[a] && inside[b]))
                    + f64::from(u8::from(in_tooth(a) && in_tooth(b) && path[a] == path[b]));
                (c > 0.0).then_some((e, c))
            })
            .collect();
        let cut = Cut {
            terms,
            ge: false,
            rhs: (size + teeth_nodes) as f64 - (3 * k).div_ceil(2) as f64,
        };
        if cut.violation(x) > CUT_EPS {
            cuts.push(cut);
        }
    }
    cuts
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two triangles at 1/2 joined by three paths at 1, one of them two edges long: the
    /// comb on a triangle with the three paths as teeth is violated by 1/2.
    #[test]
    fn finds_the_comb_of_two_half_triangles_joined_by_paths() {
        let edges = vec![
            (0, 1),
            (1, 2),
            (0, 2),
            (3, 4),
            (4, 5),
            (3, 5),
            (0, 3),
            (1, 4),
            (2, 6),
            (6, 5),
        ];
        let x = vec![0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 1.0, 1.0, 1.0, 1.0];
        let cuts = path_tooth_combs(7, &edges, &x);
        assert_eq!(cuts.len(), 2);
        for c in &cuts {
            assert!((c.violation(&x) - 0.5).abs() < 1e-9);
        }
        // A tour: 0-1-4-3-5-6-2-0 satisfies them.
        let tour = vec![1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0, 1.0, 1.0, 1.0];
        let deg_ok = (0..7).all(|v| {
            edges
                .iter()
                .zip(&tour)
                .filter(|(&(a, b), _)| a == v || b == v)
                .map(|(_, t)| t)
                .sum::<f64>()
                == 2.0
        });
        assert!(deg_ok);
        assert!(cuts.iter().all(|c| c.violation(&tour) <= 1e-12));
    }
}
