//! Tables of the sequencing stages (thesis ch. 4): the pairwise task costs,
//! constraints and reference orders a `sequence` stage can read on its own,
//! and the tours and per-part summaries it writes.

use crate::ColType::{Boolean, Float64, Int64, Utf8};
use crate::{col, opt, Role, TableDef};

/// The sequence tables.
pub static TABLES: &[TableDef] = &[
    TableDef {
        name: "task_costs",
        version: 1,
        role: Role::Input,
        doc: "one row per unordered task pair of a part: the movement time between the two tasks",
        columns: &[
            col("part", Utf8, "part id"),
            col("task_a", Utf8, "one task of the pair"),
            col("task_b", Utf8, "the other task"),
            opt("time_s", Float64, "movement time between the tasks [s]; may be empty when infeasible"),
            opt("config_a", Int64, "configuration of task_a (tool angle x IK branch index); on every row of a part: sequenced configuration-consistently (GTSP)"),
            opt("config_b", Int64, "configuration of task_b"),
            opt("feasible", Boolean, "false: no collision-free motion, the pair becomes a forbidden connection (with configurations: a colliding leg the tour never takes); empty = true"),
        ],
    },
    TableDef {
        name: "sequence_constraints",
        version: 1,
        role: Role::Input,
        doc: "one row per sequencing constraint of a part (thesis eq. 29-33, Test 5 homes)",
        columns: &[
            col("part", Utf8, "part id"),
            col("kind", Utf8, "cluster | forced | forbidden | start | end | tool"),
            col(
                "a",
                Utf8,
                "task id (cluster: the member task; start/end: the first/last task, e.g. a home); tool: the cluster name",
            ),
            opt(
                "b",
                Utf8,
                "forced/forbidden: the other task; cluster: the cluster name; tool: the cluster's tool (legs between clusters of different tools pay tool_change_s); empty otherwise",
            ),
        ],
    },
    TableDef {
        name: "reference_orders",
        version: 1,
        role: Role::Input,
        doc: "one row per task of a part's given order (e.g. the intuitive one of thesis 4.3), evaluated over the same costs",
        columns: &[
            col("part", Utf8, "part id"),
            col("position", Int64, "position of the task in the given order (any increasing numbers)"),
            col("task", Utf8, "task id"),
        ],
    },
    TableDef {
        name: "tours",
        version: 2,
        role: Role::Output,
        doc: "one row per task of a part's sequence, in visiting order",
        columns: &[
            col("part", Utf8, "part id"),
            col("position", Int64, "0-based position in the sequence"),
            col("task", Utf8, "task id"),
            opt("cluster", Utf8, "cluster of the task, if any"),
            opt("configuration", Int64, "configuration the task is executed in, when the costs name configurations"),
            col("leg_time_s", Float64, "time of the leg reaching this task [s]; position 0 of a closed tour: the closing leg"),
            col("task_time_s", Float64, "time spent in the task itself, its own path (catalog path.duration_s) [s]"),
            col("cumulative_time_s", Float64, "time at which the task is reached, from the start of position 0 (legs and earlier tasks) [s]"),
        ],
    },
    TableDef {
        name: "tour_summary",
        version: 3,
        role: Role::Output,
        doc: "one row per sequenced part: cycle time, its split into motion and tasks, and its proof of optimality",
        columns: &[
            col("part", Utf8, "part id"),
            col("cycle_time_s", Float64, "motion_time_s + task_time_s: closed tour, or open path between its ends [s]"),
            col("motion_time_s", Float64, "sum of the legs [s]"),
            col("task_time_s", Float64, "sum of the time spent in the tasks' own paths [s]"),
            col("lower_bound_s", Float64, "proven lower bound on the cycle time of every feasible sequence [s]"),
            col("gap", Float64, "(cycle_time_s - lower_bound_s) / cycle_time_s"),
            col("optimal", Boolean, "whether the cycle time is proven optimal"),
            col("method", Utf8, "trivial | dynamic_programming | branch_and_bound (the 1-tree bound) | branch_and_cut | heuristic | gtsp_heuristic"),
            col("stop_rule", Utf8, "which rule ended the part's solve: proven | time_limit | stalled (stall_iterations kicks without a better tour) | iteration_limit (max_iterations)"),
            col("n_tasks", Int64, "number of tasks sequenced"),
            col("dropped_tasks", Int64, "tasks left out because no move to any other task is feasible (named in errors)"),
            opt("reference_cycle_time_s", Float64, "cycle time of the part's reference order over the same costs, when given and feasible [s]"),
            opt("independent_choice_time_s", Float64, "configuration parts: the thesis-style cycle, the best tour over the cheapest collision-free configuration pair of every two tasks, task time included (not executable where two legs choose differently at a task) [s]"),
            opt("independent_order_time_s", Float64, "configuration parts: that tour's order executed with one configuration per task (best choice), task time included; empty when every such execution takes a colliding leg [s]"),
        ],
    },
];
