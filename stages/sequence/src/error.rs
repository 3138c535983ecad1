//! Typed errors of the sequencing crate: every variant names the matrix
//! entry, input line or constraint at fault, so the CLI can print one clear
//! line per problem.

use thiserror::Error;

/// Everything that can be wrong with a sequencing input, or make it infeasible.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SequenceError {
    /// The problem has no nodes at all.
    #[error("the cost matrix is empty")]
    Empty,
    /// A row of the matrix does not have as many entries as there are rows.
    #[error("cost matrix is not square: row {row} has {len} entries, expected {expected}")]
    NotSquare { row: usize, len: usize, expected: usize },
    /// A cost is NaN, infinite or negative.
    #[error("cost c[{i}][{j}] = {value} is not a finite non-negative number")]
    InvalidCost { i: usize, j: usize, value: f64 },
    /// The matrix must be symmetric and is not.
    #[error("cost matrix is not symmetric: c[{i}][{j}] = {cij} but c[{j}][{i}] = {cji}")]
    Asymmetric { i: usize, j: usize, cij: f64, cji: f64 },
    /// A constraint refers to a node id outside `0..n`.
    #[error("{constraint}: unknown node id {id} (the problem has {n} nodes)")]
    UnknownNode { constraint: String, id: usize, n: usize },
    /// A forced or forbidden connection joins a node to itself.
    #[error("{constraint}: connection {node}-{node} joins a node to itself")]
    SelfLoop { constraint: String, node: usize },
    /// The same connection is both forced and forbidden.
    #[error("connection {a}-{b} is both forced (eq. 29) and forbidden (eq. 30)")]
    ForcedAndForbidden { a: usize, b: usize },
    /// Forced connections give a node more than two tour neighbours.
    #[error("forced connections give node {node} degree {}: {}", edges.len(), fmt_edges(edges))]
    ForcedDegree { node: usize, edges: Vec<(usize, usize)> },
    /// Forced connections close a cycle that does not visit every node.
    #[error("forced connections close a sub-tour over {} of {n} nodes: {}", cycle.len(), fmt_cycle(cycle))]
    ForcedSubtour { cycle: Vec<usize>, n: usize },
    /// Two clusters share nodes without one containing the other.
    #[error("clusters #{first} and #{second} overlap without nesting (node {node} is in both)")]
    ClustersOverlap { first: usize, second: usize, node: usize },
    /// A cluster cannot be visited contiguously given the connection constraints.
    #[error("cluster #{cluster} contradicts {constraint}")]
    ClusterContradiction { cluster: usize, constraint: String },
    /// Forbidden connections (possibly with the other constraints) leave no tour.
    #[error("forbidden connections leave no tour: {reason}")]
    NoTour { reason: String },
    /// The combined constraints admit no tour.
    #[error("the constraints admit no tour: {reason}")]
    Infeasible { reason: String },
    /// A text input (TSPLIB, CSV, constraint list) could not be parsed.
    #[error("line {line}: {message}")]
    Parse { line: usize, message: String },
    /// A GTSP instance is malformed.
    #[error("GTSP set #{set}: {message}")]
    BadSet { set: usize, message: String },
    /// A solver parameter is out of range.
    #[error("parameter {name}: {message}")]
    BadParameter { name: &'static str, message: String },
}

fn fmt_edges(edges: &[(usize, usize)]) -> String {
    edges
        .iter()
        .map(|(a, b)| format!("{a}-{b}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn fmt_cycle(cycle: &[usize]) -> String {
    let mut s: Vec<String> = cycle.iter().map(|v| v.to_string()).collect();
    if let Some(first) = cycle.first() {
        s.push(first.to_string());
    }
    s.join("-")
}
