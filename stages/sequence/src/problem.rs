//! The constrained sequencing problem of thesis ch. 4 and its validation:
//! closed tour or open path (fixed start/end, safe home positions of Test 5),
//! clusters visited contiguously (eq. 31-33) and nested sub-clusters (Test 4),
//! forced (eq. 29) and forbidden (eq. 30) connections, task durations (3.7:
//! a grinding path is a forced connection with its own time) and tool-change
//! costs between clusters.
//!
//! Every problem is reduced to one internal closed tour ([`Instance`]): an
//! open path gets a dummy node joined to every node at zero cost (forced to
//! the fixed start and/or end); each cluster becomes the condition "exactly
//! two tour edges cross its boundary", which for a laminar family is exactly
//! contiguity of every cluster and sub-cluster.

use crate::constraints::{propagate, EdgeState};
use crate::error::SequenceError;
use crate::matrix::CostMatrix;

/// Whether the sequence is a closed cycle or an open path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Ends {
    /// A closed tour (eq. 27-28); reported starting at node 0.
    #[default]
    Closed,
    /// An open path, optionally from a fixed start and/or to a fixed end
    /// (Test 5: the two safe home positions). `start == end` is a closed
    /// tour through that node, reported starting there.
    Path { start: Option<usize>, end: Option<usize> },
}

/// A set of nodes visited as one contiguous stretch (eq. 31); clusters may nest.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Cluster {
    /// Node ids of the cluster (0-based).
    pub nodes: Vec<usize>,
    /// Tool used on this cluster's nodes; a leg between nodes of different tools pays the tool-change cost.
    pub tool: Option<u32>,
}

/// A task performed between two locations (e.g. a grinding path): a forced connection with its own time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Task {
    /// One end of the task (0-based node id).
    pub from: usize,
    /// The other end of the task.
    pub to: usize,
    /// Time of the task, replacing the matrix cost of the connection.
    pub duration_s: f64,
}

/// A sequencing problem: costs plus every constraint of thesis ch. 4.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Symmetric leg costs between nodes (e.g. movement times in s).
    pub costs: CostMatrix,
    /// Closed tour or open path.
    pub ends: Ends,
    /// Clusters (and nested sub-clusters), each visited contiguously.
    pub clusters: Vec<Cluster>,
    /// Connections that must be in the tour (eq. 29), as node-id pairs.
    pub forced: Vec<(usize, usize)>,
    /// Connections that must not be in the tour (eq. 30).
    pub forbidden: Vec<(usize, usize)>,
    /// Tasks: forced connections with their own duration.
    pub tasks: Vec<Task>,
    /// Cost added to every leg between nodes whose clusters use different tools.
    pub tool_change_cost: f64,
}

impl Problem {
    /// A plain closed-tour problem over `costs`.
    pub fn new(costs: CostMatrix) -> Self {
        Self {
            costs,
            ends: Ends::Closed,
            clusters: Vec::new(),
            forced: Vec::new(),
            forbidden: Vec::new(),
            tasks: Vec::new(),
            tool_change_cost: 0.0,
        }
    }

    /// Number of nodes.
    pub fn n(&self) -> usize {
        self.costs.n()
    }

    /// Checks every constraint for consistency; the same checks `solve` runs first.
    pub fn validate(&self) -> Result<(), SequenceError> {
        Instance::build(self).map(|_| ())
    }

    /// Cost of the leg a-b as the solver sees it (task duration or matrix cost, plus tool change).
    pub fn leg_cost(&self, a: usize, b: usize) -> f64 {
        self.leg_cost_with(&node_tools(self), a, b)
    }

    fn leg_cost_with(&self, tools: &[Option<u32>], a: usize, b: usize) -> f64 {
        if let Some(t) = self
            .tasks
            .iter()
            .find(|t| (t.from == a && t.to == b) || (t.from == b && t.to == a))
        {
            return t.duration_s;
        }
        let change = match (tools[a], tools[b]) {
            (Some(x), Some(y)) if x != y => self.tool_change_cost,
            _ => 0.0,
        };
        self.costs.get(a, b) + change
    }

    /// Checks a sequence against every constraint; returns its legs' costs in order.
    ///
    /// For a closed tour the last leg returns to the first node.
    pub fn check_sequence(&self, seq: &[usize]) -> Result<Vec<f64>, SequenceError> {
        let n = self.n();
        let bad = |reason: String| Err(SequenceError::Infeasible { reason });
        let mut seen = vec![false; n];
        if seq.len() != n {
            return bad(format!("sequence visits {} nodes, expected {n}", seq.len()));
        }
        for &v in seq {
            if v >= n || seen[v] {
                return bad(format!("sequence is not a permutation (node {v})"));
            }
            seen[v] = true;
        }
        let closed = self.is_closed();
        let legs_n = if closed { n } else { n - 1 };
        let edges: Vec<(usize, usize)> = (0..legs_n).map(|p| (seq[p], seq[(p + 1) % n])).collect();
        let has = |a: usize, b: usize| edges.iter().any(|&(x, y)| (x, y) == (a, b) || (x, y) == (b, a));
        for &(a, b) in self
            .forced
            .iter()
            .chain(self.tasks.iter().map(|t| (t.from, t.to)).collect::<Vec<_>>().iter())
        {
            if !has(a, b) {
                return bad(format!("forced connection {a}-{b} is not in the sequence"));
            }
        }
        for &(a, b) in &self.forbidden {
            if has(a, b) {
                return bad(format!("forbidden connection {a}-{b} is in the sequence"));
            }
        }
        if let Ends::Path { start, end } = self.ends {
            if !closed {
                if let Some(s) = start {
                    if seq[0] != s {
                        return bad(format!("path starts at {} instead of {s}", seq[0]));
                    }
                }
                if let Some(e) = end {
                    if seq[n - 1] != e {
                        return bad(format!("path ends at {} instead of {e}", seq[n - 1]));
                    }
                }
            } else if let Some(s) = start {
                if seq[0] != s {
                    return bad(format!("tour starts at {} instead of {s}", seq[0]));
                }
            }
        }
        for (k, c) in self.clusters.iter().enumerate() {
            let mut inside = vec![false; n];
            for &v in &c.nodes {
                inside[v] = true;
            }
            let crossings = edges.iter().filter(|&&(a, b)| inside[a] != inside[b]).count();
            let size = inside.iter().filter(|&&b| b).count();
            let allowed = if closed {
                2
            } else {
                2 - usize::from(inside[seq[0]]) - usize::from(inside[seq[n - 1]])
            };
            if size > 0 && size < n && crossings > allowed {
                return bad(format!(
                    "cluster #{k} is not visited contiguously ({crossings} boundary crossings)"
                ));
            }
        }
        let tools = node_tools(self);
        Ok(edges.iter().map(|&(a, b)| self.leg_cost_with(&tools, a, b)).collect())
    }

    /// Whether the result is a closed cycle (closed tour, or a path with start == end).
    pub fn is_closed(&self) -> bool {
        match self.ends {
            Ends::Closed => true,
            Ends::Path { start, end } => start.is_some() && start == end,
        }
    }
}

/// Tool of each node: the tool of the innermost cluster that declares one.
fn node_tools(p: &Problem) -> Vec<Option<u32>> {
    let mut order: Vec<&Cluster> = p.clusters.iter().filter(|c| c.tool.is_some()).collect();
    order.sort_by_key(|c| std::cmp::Reverse(c.nodes.len()));
    let mut tools = vec![None; p.n()];
    for c in order {
        for &v in &c.nodes {
            if v < tools.len() {
                tools[v] = c.tool;
            }
        }
    }
    tools
}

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
