//! Sequencing: clustered, constrained travelling-salesman problems.
