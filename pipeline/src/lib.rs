//! The spindle engine: pipeline files, planning, execution, caching, table IO.
