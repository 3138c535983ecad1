//! Robots, kinematics and collision geometry.
