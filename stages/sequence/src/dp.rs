//! Held-Karp dynamic programming over subsets, O(2^n n^2), for very small
//! instances, run on the violation-shifted costs of
//! [`crate::heuristic::Shifted`] (exact: the cheapest shifted tour is feasible
//! whenever any feasible tour exists).

use crate::heuristic::Shifted;

/// Held-Karp DP on shifted costs; returns the optimal internal cycle.
///
/// # Performance
/// O(2^(n-1) n^2) time and O(2^(n-1) n) memory: use for n <= 13 or so.
pub(crate) fn held_karp_dp(n: usize, shifted: &Shifted) -> Vec<usize> {
    if n <= 3 {
        return (0..n).collect();
    }
    let m = n - 1;
    let full = 1usize << m;
    let mut best = vec![f64::INFINITY; full * m];
    let mut from = vec![u8::MAX; full * m];
    for j in 0..m {
        best[(1 << j) * m + j] = shifted.cost(0, j + 1);
    }
    for set in 1..full {
        for j in 0..m {
            if set & (1 << j) == 0 {
                continue;
            }
            let cur = best[set * m + j];
            if !cur.is_finite() {
                continue;
            }
            for k in 0..m {
                if set & (1 << k) != 0 {
                    continue;
                }
                let next = set | (1 << k);
                let v = cur + shifted.cost(j + 1, k + 1);
                if v < best[next * m + k] {
                    best[next * m + k] = v;
                    from[next * m + k] = j as u8;
                }
            }
        }
    }
    let last = (0..m)
        .min_by(|&a, &b| {
            (best[(full - 1) * m + a] + shifted.cost(a + 1, 0))
                .total_cmp(&(best[(full - 1) * m + b] + shifted.cost(b + 1, 0)))
        })
        .unwrap_or(0);
    let mut cycle = vec![0];
    let (mut set, mut j) = (full - 1, last);
    loop {
        cycle.push(j + 1);
        let p = from[set * m + j];
        set &= !(1 << j);
        if p == u8::MAX {
            break;
        }
        j = p as usize;
    }
    cycle
}
