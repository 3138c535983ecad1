//! The one definition of every spindle table and message schema.
