//! Work budgets of a solve's phases and its wall-clock cap.
//!
//! Every phase ends by counted work derived from the instance size and the
//! options (kicks, kicks without a better tour, subgradient steps, search
//! nodes), never by a share of the time limit, so a solve gives the same
//! bytes on every run and machine. Wall-clock time is only an outer cap:
//! every check of it goes through [`Cap`], which remembers whether it ever
//! cut work short, so that the solution reports it (`StopRule::TimeLimit`).

use std::cell::Cell;
use std::time::{Duration, Instant};

/// The wall-clock cap of one solve.
pub(crate) struct Cap {
    /// `None`: a limit too long to represent, i.e. no cap.
    deadline: Option<Instant>,
    fired: Cell<bool>,
}

impl Cap {
    /// A cap `limit_s` seconds after `started`.
    pub fn new(started: Instant, limit_s: f64) -> Self {
        let deadline = Duration::try_from_secs_f64(limit_s)
            .ok()
            .and_then(|d| started.checked_add(d));
        Self {
            deadline,
            fired: Cell::new(false),
        }
    }

    /// Whether the cap has passed, asked where work would otherwise go on; once it has
    /// answered yes it stays passed, and [`Cap::fired`] reports it.
    pub fn expired(&self) -> bool {
        if self.fired.get() {
            return true;
        }
        let past = self.deadline.is_some_and(|d| Instant::now() >= d);
        self.fired.set(past);
        past
    }

    /// Whether the cap ever cut work short.
    pub fn fired(&self) -> bool {
        self.fired.get()
    }

    /// Time left until the cap (`Duration::MAX` without one).
    pub fn remaining(&self) -> Duration {
        self.deadline
            .map_or(Duration::MAX, |d| d.saturating_duration_since(Instant::now()))
    }
}

/// Kicks of the local search before an exact search: a tour that is already optimal lets
/// the bound eliminate the most edges; they grow with n^3 since larger instances need more
/// of them and their proofs cost far more.
pub(crate) fn warm_up_kicks(n: usize) -> u64 {
    (n * n / 100).max(n * n * n / 2000) as u64
}

/// Work of the root's subgradient ascent beyond which it stops, in edge evaluations: each
/// step builds one O(n^2) 1-tree, so without it a 1,000-node root would take 50,500 steps.
const ASCENT_WORK: usize = 1_000_000_000;

/// Subgradient steps of a root ascent: 50 n + 500 (Held & Karp's schedule needs about n
/// of them to settle), at most [`ASCENT_WORK`] / n^2 but at least 300.
pub(crate) fn root_ascent_steps(n: usize) -> usize {
    (50 * n + 500).min((ASCENT_WORK / (n * n).max(1)).max(300))
}

/// Branch-and-cut nodes of an `ExactMode::Auto` search: a node of a 200-node instance costs
/// 0.1-0.2 s on one core of this class of machine (more under load), and the proofs that
/// succeed there take at most 15 nodes (`bench/sequence/RESULTS.md`), so 30 of them end the
/// search well within the default 10 s cap and leave the local search its turn; smaller
/// instances get more (120 at 100 nodes).
pub(crate) fn search_nodes(n: usize) -> u64 {
    (1_200_000 / (n * n).max(1)).clamp(30, 5_000) as u64
}
