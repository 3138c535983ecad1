//! Tables of the movement-cost stage: costs, via points, task reachability.

use crate::ColType::{Boolean, Float64, Int64, ListFloat64, Utf8};
use crate::{col, opt, Role, TableDef};

/// The motion tables.
pub static TABLES: &[TableDef] = &[
    TableDef {
        name: "costs",
        version: 1,
        role: Role::Output,
        doc: "one row per unordered task pair of a part: the best movement between them (thesis ch. 3)",
        columns: &[
            col("part", Utf8, "part id"),
            col("task_a", Utf8, "first task (the motion starts here)"),
            col("task_b", Utf8, "second task"),
            opt("time_s", Float64, "movement time [s]; empty when infeasible"),
            col("theta_a_rad", Float64, "redundant tool angle at A [rad]"),
            col("theta_b_rad", Float64, "redundant tool angle at B [rad]"),
            col("branch_a", Utf8, "IK branch at A (shoulder/elbow/wrist/turns)"),
            col("branch_b", Utf8, "IK branch at B"),
            col("method", Utf8, "direct | graph | adaptive | prm"),
            col("via_count", Int64, "via points of the motion"),
            col("feasible", Boolean, "true when the motion is collision-free"),
            opt(
                "reason",
                Utf8,
                "why the pair is infeasible (or why a direct move is flagged)",
            ),
            opt(
                "coarse_time_s",
                Float64,
                "best time on the redundancy grid before refinement [s]",
            ),
            col("coarse_theta_a_rad", Float64, "theta_A of the grid optimum [rad]"),
            col("coarse_theta_b_rad", Float64, "theta_B of the grid optimum [rad]"),
        ],
    },
    TableDef {
        name: "via_points",
        version: 1,
        role: Role::Output,
        doc: "one row per via point of a feasible pair's motion, in order",
        columns: &[
            col("part", Utf8, "part id"),
            col("task_a", Utf8, "first task"),
            col("task_b", Utf8, "second task"),
            col("index", Int64, "order along the motion, from 0"),
            col("joints_rad", ListFloat64, "joint vector [rad]"),
            col("wrist_x_m", Float64, "wrist-centre x (world) [m]"),
            col("wrist_y_m", Float64, "wrist-centre y (world) [m]"),
            col("wrist_z_m", Float64, "wrist-centre z (world) [m]"),
        ],
    },
    TableDef {
        name: "task_reach",
        version: 1,
        role: Role::Output,
        doc: "one row per task: whether some tool angle and IK branch reach it without collision",
        columns: &[
            col("part", Utf8, "part id"),
            col("task", Utf8, "task id"),
            col(
                "reachable",
                Boolean,
                "true when some theta and branch reach it collision-free",
            ),
            col(
                "feasible_thetas",
                Int64,
                "grid angles (first schedule step) with a free branch",
            ),
            col("thetas_tried", Int64, "grid angles tried"),
            opt("reason", Utf8, "why the task is unreachable"),
            col("task_duration_s", Float64, "duration of the task's own path [s]"),
        ],
    },
    TableDef {
        name: "motion_samples",
        version: 1,
        role: Role::Output,
        doc: "one row per sample of each pair's best motion, from task_a to task_b",
        columns: &[
            col("part", Utf8, "part id"),
            col("task_a", Utf8, "first task (the motion starts here)"),
            col("task_b", Utf8, "second task"),
            col("sample", Int64, "sample index, from 0"),
            col("time_s", Float64, "time from the motion's start [s]"),
            col("positions_rad", ListFloat64, "joint positions [rad]"),
        ],
    },
    TableDef {
        name: "cycles",
        version: 1,
        role: Role::Output,
        doc: "one row per part: the assembled full cycle along its tour (thesis 4.3)",
        columns: &[
            col("part", Utf8, "part id"),
            col("cycle_time_s", Float64, "cycle time of the tour (sum of its legs) [s]"),
            col("motion_time_s", Float64, "time spent in the assembled pair motions [s]"),
            col("task_time_s", Float64, "the rest: time at the tasks themselves [s]"),
            col("legs", Int64, "legs of the tour"),
            col(
                "missing_legs",
                Int64,
                "legs without a recorded motion (infeasible or not sampled)",
            ),
        ],
    },
];
