//! The internal closed-tour form of a [`Problem`] ([`Instance`]) and the
//! validation that builds it: an open path gets a dummy node joined to every
//! node at zero cost (forced to the fixed start and/or end); each cluster
//! becomes the condition "exactly two tour edges cross its boundary", which
//! for a laminar family is exactly contiguity of every cluster and
//! sub-cluster.

use crate::constraints::{propagate, EdgeState};
use crate::error::SequenceError;
use crate::problem::{node_tools, Ends, Problem};

/// The internal closed-tour form every solver works on.
#[derive(Debug, Clone)]
pub(crate) struct Instance {
    /// Internal nodes: the problem's nodes plus, for open paths, one dummy node.
    pub n: usize,
    /// The dummy node of an open path.
    pub dummy: Option<usize>,
    /// Effective leg costs, `n * n`.
    pub cost: Vec<f64>,
    /// Root state of every edge: free, forced in, or forbidden.
    pub state: Vec<EdgeState>,
    /// Non-trivial clusters (2 <= size <= n - 2), a laminar family.
    pub sets: Vec<Vec<usize>>,
    /// `member[k][v]`: node v lies in set k.
    pub member: Vec<Vec<bool>>,
    /// All costs are integers, so bounds may be rounded up.
    pub integral: bool,
    /// Node to report a closed tour from.
    pub first: usize,
    /// Fixed start and end of an open path.
    pub start: Option<usize>,
    /// Fixed end of an open path.
    pub end: Option<usize>,
}

impl Instance {
    /// Validates `p` and builds its internal form; errors name the constraint at fault.
    pub fn build(p: &Problem) -> Result<Self, SequenceError> {
        let n_real = p.n();
        let check_id = |constraint: &str, id: usize| {
            if id >= n_real {
                Err(SequenceError::UnknownNode {
                    constraint: constraint.to_string(),
                    id,
                    n: n_real,
                })
            } else {
                Ok(())
            }
        };
        let mut forced: Vec<(usize, usize)> = Vec::new();
        for (name, list) in [("forced connection", &p.forced), ("forbidden connection", &p.forbidden)] {
            for &(a, b) in list.iter() {
                check_id(&format!("{name} {a}-{b}"), a)?;
                check_id(&format!("{name} {a}-{b}"), b)?;
                if a == b {
                    return Err(SequenceError::SelfLoop {
                        constraint: name.to_string(),
                        node: a,
                    });
                }
            }
        }
        for t in &p.tasks {
            let name = format!("task {}-{}", t.from, t.to);
            check_id(&name, t.from)?;
            check_id(&name, t.to)?;
            if t.from == t.to {
                return Err(SequenceError::SelfLoop {
                    constraint: name,
                    node: t.from,
                });
            }
            if !(t.duration_s.is_finite() && t.duration_s >= 0.0) {
                return Err(SequenceError::InvalidCost {
                    i: t.from,
                    j: t.to,
                    value: t.duration_s,
                });
            }
        }
        if !(p.tool_change_cost.is_finite() && p.tool_change_cost >= 0.0) {
            return Err(SequenceError::BadParameter {
                name: "tool_change_cost",
                message: format!("{} is not a finite non-negative number", p.tool_change_cost),
            });
        }
        for &(a, b) in p
            .forced
            .iter()
            .chain(p.tasks.iter().map(|t| (t.from, t.to)).collect::<Vec<_>>().iter())
        {
            let e = (a.min(b), a.max(b));
            if !forced.contains(&e) {
                forced.push(e);
            }
        }
        for &(a, b) in &p.forbidden {
            if forced.contains(&(a.min(b), a.max(b))) {
                return Err(SequenceError::ForcedAndForbidden { a, b });
            }
        }
        let (start, end) = match p.ends {
            Ends::Closed => (None, None),
            Ends::Path { start, end } => {
                if let Some(s) = start {
                    check_id("path start", s)?;
                }
                if let Some(e) = end {
                    check_id("path end", e)?;
                }
                (start, end)
            }
        };
        let closed = p.is_closed();
        for v in 0..n_real {
            let edges: Vec<(usize, usize)> = forced.iter().copied().filter(|&(a, b)| a == v || b == v).collect();
            if edges.len() > 2 {
                return Err(SequenceError::ForcedDegree { node: v, edges });
            }
            let is_end = !closed && (start == Some(v) || end == Some(v));
            if is_end && edges.len() == 2 {
                return Err(SequenceError::Infeasible {
                    reason: format!(
                        "the open path must start or end at node {v}, which already has two forced connections {}-{}, {}-{}",
                        edges[0].0, edges[0].1, edges[1].0, edges[1].1
                    ),
                });
            }
        }
        check_forced_cycles(n_real, &forced, closed)?;

        let n = if closed { n_real } else { n_real + 1 };
        let dummy = (!closed).then_some(n_real);
        let tools = node_tools(p);
        let mut cost = vec![0.0; n * n];
        for i in 0..n_real {
            for j in 0..n_real {
                if i != j {
                    let change = match (tools[i], tools[j]) {
                        (Some(x), Some(y)) if x != y => p.tool_change_cost,
                        _ => 0.0,
                    };
                    cost[i * n + j] = p.costs.get(i, j) + change;
                }
            }
        }
        for t in &p.tasks {
            cost[t.from * n + t.to] = t.duration_s;
            cost[t.to * n + t.from] = t.duration_s;
        }
        let mut state = vec![EdgeState::Free; n * n];
        for v in 0..n {
            state[v * n + v] = EdgeState::Out;
        }
        let mut set_state = |a: usize, b: usize, s: EdgeState| {
            state[a * n + b] = s;
            state[b * n + a] = s;
        };
        for &(a, b) in &forced {
            set_state(a, b, EdgeState::In);
        }
        for &(a, b) in &p.forbidden {
            set_state(a, b, EdgeState::Out);
        }
        if let Some(d) = dummy {
            for &v in start.iter().chain(end.iter()) {
                set_state(d, v, EdgeState::In);
            }
        }

        let (sets, set_origin) = cluster_sets(p, n, &forced, &state)?;
        let mut member = vec![vec![false; n]; sets.len()];
        for (k, s) in sets.iter().enumerate() {
            for &v in s {
                member[k][v] = true;
            }
        }

        if n >= 3 {
            for v in 0..n_real {
                let allowed = (0..n).filter(|&u| u != v && state[v * n + u] != EdgeState::Out).count();
                if allowed < 2 {
                    return Err(SequenceError::NoTour {
                        reason: format!("node {v} has only {allowed} allowed connection(s), a tour needs two"),
                    });
                }
            }
            propagate(n, &sets, &member, &mut state).map_err(|reason| SequenceError::Infeasible {
                reason: reason.describe(&set_origin),
            })?;
            if let Some(v) = first_unreachable(n, &state) {
                return Err(SequenceError::NoTour {
                    reason: format!("node {v} cannot be reached through the allowed connections"),
                });
            }
        }
        let integral = cost.iter().all(|c| c.fract() == 0.0);
        let first = match (closed, start) {
            (true, Some(s)) => s,
            _ => 0,
        };
        Ok(Self {
            n,
            dummy,
            cost,
            state,
            sets,
            member,
            integral,
            first,
            start,
            end,
        })
    }

    /// Cost of internal edge i-j.
    #[inline]
    pub fn c(&self, i: usize, j: usize) -> f64 {
        self.cost[i * self.n + j]
    }

    /// Internal cycle cost.
    pub fn cycle_cost(&self, cycle: &[usize]) -> f64 {
        let k = cycle.len();
        (0..k).map(|p| self.c(cycle[p], cycle[(p + 1) % k])).sum()
    }

    /// Whether an internal cycle satisfies every constraint of the root state.
    pub fn is_feasible(&self, cycle: &[usize]) -> bool {
        let n = self.n;
        if cycle.len() != n {
            return false;
        }
        let mut pos = vec![usize::MAX; n];
        for (p, &v) in cycle.iter().enumerate() {
            if v >= n || pos[v] != usize::MAX {
                return false;
            }
            pos[v] = p;
        }
        let adjacent = |a: usize, b: usize| {
            let d = pos[a].abs_diff(pos[b]);
            d == 1 || d == n - 1
        };
        for a in 0..n {
            for b in (a + 1)..n {
                let s = self.state[a * n + b];
                if (s == EdgeState::In && !adjacent(a, b)) || (s == EdgeState::Out && adjacent(a, b)) {
                    return false;
                }
            }
        }
        self.member
            .iter()
            .all(|m| (0..n).filter(|&p| m[cycle[p]] != m[cycle[(p + 1) % n]]).count() == 2)
    }

    /// Turns an internal cycle into the reported sequence of original node ids.
    pub fn to_sequence(&self, cycle: &[usize]) -> Vec<usize> {
        let n = self.n;
        let at = |v: usize| cycle.iter().position(|&x| x == v).unwrap_or(0);
        match self.dummy {
            None => {
                let p = at(self.first);
                (0..n).map(|k| cycle[(p + k) % n]).collect()
            }
            Some(d) => {
                let p = at(d);
                let mut seq: Vec<usize> = (1..n).map(|k| cycle[(p + k) % n]).collect();
                let wrong_start = self.start.is_some_and(|s| seq[0] != s);
                let wrong_end = self.start.is_none() && self.end.is_some_and(|e| seq[seq.len() - 1] != e);
                if wrong_start || wrong_end {
                    seq.reverse();
                }
                seq
            }
        }
    }
}

/// Rejects forced connections closing a cycle short of a full tour.
fn check_forced_cycles(n: usize, forced: &[(usize, usize)], closed: bool) -> Result<(), SequenceError> {
    let mut adj = vec![Vec::new(); n];
    for &(a, b) in forced {
        adj[a].push(b);
        adj[b].push(a);
    }
    let mut seen = vec![false; n];
    for s in 0..n {
        if seen[s] || adj[s].len() != 2 {
            continue;
        }
        let mut cycle = vec![s];
        seen[s] = true;
        let (mut prev, mut cur) = (s, adj[s][0]);
        while cur != s {
            if seen[cur] || adj[cur].len() != 2 {
                break;
            }
            seen[cur] = true;
            cycle.push(cur);
            let next = if adj[cur][0] == prev { adj[cur][1] } else { adj[cur][0] };
            prev = cur;
            cur = next;
        }
        if cur == s && (!closed || cycle.len() < n) {
            return Err(SequenceError::ForcedSubtour { cycle, n });
        }
    }
    Ok(())
}

/// Validates the clusters (laminar, consistent with forced/forbidden) and keeps the non-trivial ones.
fn cluster_sets(
    p: &Problem,
    n: usize,
    forced: &[(usize, usize)],
    state: &[EdgeState],
) -> Result<(Vec<Vec<usize>>, Vec<usize>), SequenceError> {
    let n_real = p.n();
    let mut members: Vec<Vec<bool>> = Vec::new();
    for (k, c) in p.clusters.iter().enumerate() {
        if c.nodes.is_empty() {
            return Err(SequenceError::ClusterContradiction {
                cluster: k,
                constraint: "itself: it has no nodes".into(),
            });
        }
        let mut m = vec![false; n];
        for &v in &c.nodes {
            if v >= n_real {
                return Err(SequenceError::UnknownNode {
                    constraint: format!("cluster #{k}"),
                    id: v,
                    n: n_real,
                });
            }
            m[v] = true;
        }
        members.push(m);
    }
    for a in 0..members.len() {
        for b in (a + 1)..members.len() {
            let both = (0..n).find(|&v| members[a][v] && members[b][v]);
            let a_only = (0..n).any(|v| members[a][v] && !members[b][v]);
            let b_only = (0..n).any(|v| members[b][v] && !members[a][v]);
            if let Some(node) = both {
                if a_only && b_only {
                    return Err(SequenceError::ClustersOverlap {
                        first: a,
                        second: b,
                        node,
                    });
                }
            }
        }
    }
    let mut sets = Vec::new();
    let mut origin = Vec::new();
    for (k, m) in members.iter().enumerate() {
        let nodes: Vec<usize> = (0..n).filter(|&v| m[v]).collect();
        let crossing: Vec<(usize, usize)> = forced.iter().copied().filter(|&(a, b)| m[a] != m[b]).collect();
        if crossing.len() > 2 && nodes.len() < n_real {
            return Err(SequenceError::ClusterContradiction {
                cluster: k,
                constraint: format!(
                    "forced connections {} (at most two may cross its boundary)",
                    crossing
                        .iter()
                        .map(|(a, b)| format!("{a}-{b}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
        }
        if crossing.len() == 2 && nodes.len() > 1 {
            let (e, f) = (crossing[0], crossing[1]);
            let inner = |(a, b): (usize, usize)| if m[a] { a } else { b };
            if inner(e) == inner(f) {
                return Err(SequenceError::ClusterContradiction {
                    cluster: k,
                    constraint: format!(
                        "forced connections {}-{} and {}-{}: both leave it at node {}, cutting it off from its other nodes",
                        e.0, e.1, f.0, f.1, inner(e)
                    ),
                });
            }
        }
        if nodes.len() < 2 || nodes.len() + 2 > n {
            continue;
        }
        let open_ways = (0..n)
            .filter(|&a| m[a])
            .flat_map(|a| (0..n).filter(move |&b| !m[b]).map(move |b| (a, b)))
            .filter(|&(a, b)| state[a * n + b] != EdgeState::Out)
            .count();
        if open_ways < 2 {
            return Err(SequenceError::ClusterContradiction {
                cluster: k,
                constraint: format!(
                    "the forbidden connections: only {open_ways} connection(s) into or out of it remain allowed"
                ),
            });
        }
        let duplicate = sets.contains(&nodes);
        if !duplicate {
            sets.push(nodes);
            origin.push(k);
        }
    }
    Ok((sets, origin))
}

/// First node not connected to node 0 through non-forbidden edges.
fn first_unreachable(n: usize, state: &[EdgeState]) -> Option<usize> {
    let mut seen = vec![false; n];
    let mut stack = vec![0];
    seen[0] = true;
    while let Some(v) = stack.pop() {
        for u in 0..n {
            if !seen[u] && state[v * n + u] != EdgeState::Out {
                seen[u] = true;
                stack.push(u);
            }
        }
    }
    (0..n).find(|&v| !seen[v])
}
