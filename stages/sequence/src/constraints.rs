//! Edge states (free / forced in / forbidden) and constraint propagation on
//! them, shared by validation and by every node of the branch-and-bound.
//!
//! Rules, applied to a fixed point: a node (or a cluster boundary, eq. 31-33)
//! with two forced edges loses its other free edges; one with exactly two
//! non-forbidden edges gets them forced; forced edges that form a path forbid
//! the edge closing it early (sub-tour elimination) and force it when the
//! path covers every node.

/// State of one undirected edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum EdgeState {
    /// Undecided.
    Free,
    /// Must be in the tour.
    In,
    /// Must not be in the tour.
    Out,
}

/// Why a state admits no tour.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Conflict {
    /// A node has more than two forced edges.
    Degree(usize),
    /// A node has fewer than two usable edges.
    Isolated(usize),
    /// A set boundary is crossed by more than two forced edges.
    SetCrossing(usize),
    /// A set boundary has fewer than two usable edges.
    SetSealed(usize),
    /// Forced edges close a sub-tour.
    Subtour(Vec<usize>),
}

impl Conflict {
    /// Human-readable reason; `origin` maps internal sets to the problem's cluster indices.
    pub fn describe(&self, origin: &[usize]) -> String {
        match self {
            Conflict::Degree(v) => format!("node {v} would need more than two tour connections"),
            Conflict::Isolated(v) => {
                format!("node {v} is left with fewer than two usable connections by the forced/forbidden/cluster constraints")
            }
            Conflict::SetCrossing(k) => format!("cluster #{} would be entered or left more than once", origin[*k]),
            Conflict::SetSealed(k) => {
                format!(
                    "cluster #{} is left with fewer than two usable connections to the other nodes",
                    origin[*k]
                )
            }
            Conflict::Subtour(c) => format!(
                "the forced connections would close a sub-tour {}",
                c.iter().map(|v| v.to_string()).collect::<Vec<_>>().join("-")
            ),
        }
    }
}

fn set(state: &mut [EdgeState], n: usize, a: usize, b: usize, s: EdgeState) {
    state[a * n + b] = s;
    state[b * n + a] = s;
}

/// Applies the propagation rules until nothing changes.
///
/// # Performance
/// O(n^2 + sum over sets of |S| n) per pass; a few passes in practice.
pub(crate) fn propagate(
    n: usize,
    sets: &[Vec<usize>],
    member: &[Vec<bool>],
    state: &mut [EdgeState],
) -> Result<(), Conflict> {
    loop {
        let mut changed = false;
        for v in 0..n {
            let row = &state[v * n..(v + 1) * n];
            let ins = row.iter().filter(|&&s| s == EdgeState::In).count();
            let frees = row.iter().filter(|&&s| s == EdgeState::Free).count();
            if ins > 2 {
                return Err(Conflict::Degree(v));
            }
            if ins + frees < 2 {
                return Err(Conflict::Isolated(v));
            }
            if frees > 0 && (ins == 2 || ins + frees == 2) {
                let to = if ins == 2 { EdgeState::Out } else { EdgeState::In };
                for u in 0..n {
                    if state[v * n + u] == EdgeState::Free {
                        set(state, n, v, u, to);
                    }
                }
                changed = true;
            }
        }
        for (k, s) in sets.iter().enumerate() {
            let m = &member[k];
            let (mut ins, mut frees) = (0, 0);
            for &a in s {
                for b in 0..n {
                    if !m[b] {
                        match state[a * n + b] {
                            EdgeState::In => ins += 1,
                            EdgeState::Free => frees += 1,
                            EdgeState::Out => {}
                        }
                    }
                }
            }
            if ins > 2 {
                return Err(Conflict::SetCrossing(k));
            }
            if ins + frees < 2 {
                return Err(Conflict::SetSealed(k));
            }
            if frees > 0 && (ins == 2 || ins + frees == 2) {
                let to = if ins == 2 { EdgeState::Out } else { EdgeState::In };
                for &a in s {
                    for b in 0..n {
                        if !m[b] && state[a * n + b] == EdgeState::Free {
                            set(state, n, a, b, to);
                        }
                    }
                }
                changed = true;
            }
        }
        changed |= close_paths(n, state)?;
        if !changed {
            return Ok(());
        }
    }
}

/// Sub-tour rule on the paths formed by forced edges.
fn close_paths(n: usize, state: &mut [EdgeState]) -> Result<bool, Conflict> {
    let mut adj = vec![[usize::MAX; 2]; n];
    let mut deg = vec![0usize; n];
    for a in 0..n {
        for b in 0..n {
            if state[a * n + b] == EdgeState::In {
                if deg[a] >= 2 {
                    return Err(Conflict::Degree(a));
                }
                adj[a][deg[a]] = b;
                deg[a] += 1;
            }
        }
    }
    let mut seen = vec![false; n];
    let mut changed = false;
    for s in 0..n {
        if seen[s] || deg[s] != 1 {
            continue;
        }
        let (mut prev, mut cur) = (s, adj[s][0]);
        seen[s] = true;
        let mut count = 1;
        while deg[cur] == 2 {
            seen[cur] = true;
            count += 1;
            let next = if adj[cur][0] == prev { adj[cur][1] } else { adj[cur][0] };
            prev = cur;
            cur = next;
        }
        seen[cur] = true;
        count += 1;
        let closing = state[s * n + cur];
        if count < n {
            if closing == EdgeState::Free {
                set(state, n, s, cur, EdgeState::Out);
                changed = true;
            }
        } else if closing == EdgeState::Free {
            set(state, n, s, cur, EdgeState::In);
            changed = true;
        } else if closing == EdgeState::Out {
            return Err(Conflict::Isolated(s));
        }
    }
    for s in 0..n {
        if !seen[s] && deg[s] == 2 {
            let mut cycle = vec![s];
            seen[s] = true;
            let (mut prev, mut cur) = (s, adj[s][0]);
            while cur != s {
                seen[cur] = true;
                cycle.push(cur);
                let next = if adj[cur][0] == prev { adj[cur][1] } else { adj[cur][0] };
                prev = cur;
                cur = next;
            }
            if cycle.len() < n {
                return Err(Conflict::Subtour(cycle));
            }
        }
    }
    Ok(changed)
}
