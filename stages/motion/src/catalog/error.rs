//! Problems with a part's data, each naming the element at fault.

/// Problems with a part's data, each naming the element at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CatalogError {
    /// The TOML did not parse or did not match the schema.
    #[error("part TOML: {0}")]
    Toml(String),
    /// The part names a robot other than the one given.
    #[error("part {part}: unknown robot {robot:?} (have {known:?})")]
    UnknownRobot {
        /// Part id.
        part: String,
        /// Robot named by the part.
        robot: String,
        /// Robot available.
        known: String,
    },
    /// The part has no task.
    #[error("part {part}: no tasks")]
    EmptyPart {
        /// Part id.
        part: String,
    },
    /// Two tasks share an id.
    #[error("part {part}: duplicate task id {task}")]
    DuplicateTask {
        /// Part id.
        part: String,
        /// Repeated id.
        task: String,
    },
    /// A pose has a non-finite number.
    #[error("part {part}: {element}: non-finite value in field {field}")]
    NonFinite {
        /// Part id.
        part: String,
        /// Element (task or obstacle id).
        element: String,
        /// Field name.
        field: String,
    },
    /// A rotation matrix is not orthonormal with determinant +1.
    #[error("part {part}: {element}: rotation is not orthonormal (error {error:.2e})")]
    NotOrthonormal {
        /// Part id.
        part: String,
        /// Element.
        element: String,
        /// Frobenius norm of R^T R - I plus |det R - 1|.
        error: f64,
    },
    /// Both or neither of `rpy_deg` and `rotation` were given.
    #[error("part {part}: {element}: give exactly one of rpy_deg and rotation")]
    AmbiguousRotation {
        /// Part id.
        part: String,
        /// Element.
        element: String,
    },
    /// Two tasks have the same pose (a start equal to an end).
    #[error("part {part}: tasks {a} and {b} have the same pose")]
    CoincidentTasks {
        /// Part id.
        part: String,
        /// First task.
        a: String,
        /// Second task.
        b: String,
    },
    /// An obstacle contains the robot base.
    #[error("part {part}: obstacle {obstacle} encloses the robot base")]
    BaseInsideObstacle {
        /// Part id.
        part: String,
        /// Obstacle id.
        obstacle: String,
    },
    /// A plane, box or mesh description is degenerate.
    #[error("part {part}: obstacle {obstacle}: {reason}")]
    BadObstacle {
        /// Part id.
        part: String,
        /// Obstacle id.
        obstacle: String,
        /// What is wrong.
        reason: String,
    },
    /// A connection names an unknown task.
    #[error("part {part}: connection {a}-{b} names an unknown task")]
    BadConnection {
        /// Part id.
        part: String,
        /// First task.
        a: String,
        /// Second task.
        b: String,
    },
    /// A mesh obstacle was not supplied by the caller.
    #[error("part {part}: obstacle {obstacle}: mesh {path} not loaded")]
    MeshMissing {
        /// Part id.
        part: String,
        /// Obstacle id.
        obstacle: String,
        /// Path in the part file.
        path: String,
    },
}

/// Several problems of one part, all reported at once.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
pub struct CatalogErrors(pub Vec<CatalogError>);
