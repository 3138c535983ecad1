//! Mechanics: deburring forces, arm compliance and the Mozzi axis, under-actuated arms.
