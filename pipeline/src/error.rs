//! The engine's typed error: what kind of problem, where (file, row,
//! field) and why (the one-line message people read).
//!
//! Stage adapters build one with context where they know it
//! (`StageError::input(msg).file(f).row(r).field(c)`); a plain `String`
//! converts into it (kind [`ErrorKind::Other`], no location), so `?` over
//! string errors keeps working. The error table stores every part in its
//! own column; the message is the same line as before the columns existed.

use serde::{Deserialize, Serialize};

/// What kind of problem a [`StageError`] is, for callers that match on it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorKind {
    /// Bad input data: a file, table, row or field that cannot be used.
    Input,
    /// Bad stage parameters.
    Params,
    /// A bad pipeline file: syntax, keys, kinds, wiring.
    Pipeline,
    /// Reading or writing a file failed.
    Io,
    /// Valid input with no result: unreachable, singular, infeasible.
    Compute,
    /// Not run because an input stage failed.
    Skipped,
    /// A bug in spindle: a panic or a broken internal invariant.
    Internal,
    /// Not classified (converted from a plain message).
    #[default]
    Other,
}

impl ErrorKind {
    /// The name stored in the error table's `kind` column.
    pub fn name(self) -> &'static str {
        match self {
            ErrorKind::Input => "input",
            ErrorKind::Params => "params",
            ErrorKind::Pipeline => "pipeline",
            ErrorKind::Io => "io",
            ErrorKind::Compute => "compute",
            ErrorKind::Skipped => "skipped",
            ErrorKind::Internal => "internal",
            ErrorKind::Other => "other",
        }
    }
}

/// A stage's error: kind, optional location and the message people read.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[error("{message}")]
pub struct StageError {
    /// What kind of problem it is.
    pub kind: ErrorKind,
    /// The input file (or folder) at fault, when one is.
    pub file: Option<String>,
    /// The 1-based data row of that file, when one is.
    pub row: Option<u64>,
    /// The column or field at fault, when one is.
    pub field: Option<String>,
    /// Why, on one line; it already names file, row and field for people.
    pub message: String,
}

/// A result whose error is a [`StageError`].
pub type StageResult<T> = Result<T, StageError>;

impl StageError {
    /// An error of `kind` with `message` and no location.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
            ..Self::default()
        }
    }

    /// Bad input data.
    pub fn input(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Input, message)
    }

    /// Bad parameters.
    pub fn params(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Params, message)
    }

    /// A failed file operation.
    pub fn io(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Io, message)
    }

    /// A bug in spindle.
    pub fn internal(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Internal, message)
    }

    /// Sets the kind.
    pub fn kind(mut self, kind: ErrorKind) -> Self {
        self.kind = kind;
        self
    }

    /// Sets the file at fault.
    pub fn file(mut self, file: impl Into<String>) -> Self {
        self.file = Some(file.into());
        self
    }

    /// Sets the 1-based row at fault.
    pub fn row(mut self, row: u64) -> Self {
        self.row = Some(row);
        self
    }

    /// Sets the column or field at fault.
    pub fn field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }

    /// Prefixes the message with `context: `, keeping kind and location.
    pub fn context(mut self, context: impl std::fmt::Display) -> Self {
        self.message = format!("{context}: {}", self.message);
        self
    }

    /// The message joined onto one line, as the error table stores it.
    pub fn one_line(mut self) -> Self {
        self.message = self
            .message
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect::<Vec<_>>()
            .join(" ");
        self
    }
}

impl From<String> for StageError {
    fn from(message: String) -> Self {
        Self::new(ErrorKind::Other, message)
    }
}

impl From<&str> for StageError {
    fn from(message: &str) -> Self {
        Self::new(ErrorKind::Other, message)
    }
}

/// Code that still speaks `String` takes the message.
impl From<StageError> for String {
    fn from(e: StageError) -> Self {
        e.message
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builders_keep_the_message_and_set_the_location() {
        let e = StageError::input("parts.parquet: row 3: field 'shape': unknown shape")
            .file("parts.parquet")
            .row(3)
            .field("shape");
        assert_eq!(e.to_string(), "parts.parquet: row 3: field 'shape': unknown shape");
        assert_eq!(e.kind, ErrorKind::Input);
        assert_eq!(
            (e.file.as_deref(), e.row, e.field.as_deref()),
            (Some("parts.parquet"), Some(3), Some("shape"))
        );
        let e = e.context("stage 'costs'");
        assert!(e.message.starts_with("stage 'costs': parts.parquet"), "{e}");
        assert_eq!(e.row, Some(3));
    }

    #[test]
    fn strings_convert_both_ways() {
        fn fails() -> Result<(), String> {
            Err("plain".into())
        }
        fn typed() -> StageResult<()> {
            fails()?;
            Ok(())
        }
        let e = typed().unwrap_err();
        assert_eq!(
            (e.kind, e.message.as_str(), e.file.clone()),
            (ErrorKind::Other, "plain", None)
        );
        assert_eq!(String::from(e), "plain");
        assert_eq!(StageError::from("a\n  b\n").one_line().message, "a b");
    }
}
