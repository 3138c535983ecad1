//! The constrained sequencing problem of thesis ch. 4 and its validation:
//! closed tour or open path (fixed start/end, safe home positions of Test 5),
//! clusters visited contiguously (eq. 31-33) and nested sub-clusters (Test 4),
//! forced (eq. 29) and forbidden (eq. 30) connections, task durations (3.7:
//! a grinding path is a forced connection with its own time) and tool-change
//! costs between clusters.
//!
//! Every problem is reduced to one internal closed tour, built and validated
//! in [`crate::instance`].

use crate::error::SequenceError;
use crate::instance::Instance;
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
pub(crate) fn node_tools(p: &Problem) -> Vec<Option<u32>> {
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
