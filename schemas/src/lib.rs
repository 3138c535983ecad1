//! The one definition of every spindle table and message schema.
//!
//! Every Parquet table spindle reads or writes is declared here once, as a
//! [`TableDef`]: column names (with units), types, nullability and a doc line
//! per column, plus a schema version that is stored in the Parquet key-value
//! metadata. The pipeline derives Arrow schemas, input checks and the
//! `spindle schema` output from these definitions; nothing else lists columns.
//! MCAP message schemas live in [`mcap`].

pub mod mcap;
mod tables;

use arrow_schema::{DataType, Field, Schema};
use std::collections::HashMap;
use std::sync::Arc;

/// Key-value metadata key holding the table name.
pub const META_TABLE: &str = "spindle.table";
/// Key-value metadata key holding the table's schema version.
pub const META_VERSION: &str = "spindle.schema_version";

/// Column types used by spindle tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColType {
    /// UTF-8 text.
    Utf8,
    /// Signed 64-bit integer.
    Int64,
    /// IEEE 754 double.
    Float64,
    /// Boolean.
    Boolean,
    /// Variable-length list of doubles.
    ListFloat64,
}

impl ColType {
    /// The Arrow data type of this column type.
    pub fn arrow(self) -> DataType {
        match self {
            ColType::Utf8 => DataType::Utf8,
            ColType::Int64 => DataType::Int64,
            ColType::Float64 => DataType::Float64,
            ColType::Boolean => DataType::Boolean,
            ColType::ListFloat64 => DataType::List(Arc::new(Field::new("item", DataType::Float64, false))),
        }
    }

    /// A short human name (`string`, `int64`, `float64`, ...).
    pub fn human(self) -> &'static str {
        match self {
            ColType::Utf8 => "string",
            ColType::Int64 => "int64",
            ColType::Float64 => "float64",
            ColType::Boolean => "bool",
            ColType::ListFloat64 => "list<float64>",
        }
    }
}

/// One column of a table.
#[derive(Debug, Clone, Copy)]
pub struct Col {
    /// Column name, unit suffixed (`time_s`, `freq_hz`).
    pub name: &'static str,
    /// Column type.
    pub ty: ColType,
    /// Whether nulls are allowed.
    pub nullable: bool,
    /// One line saying what the column holds.
    pub doc: &'static str,
}

/// Shorthand constructor for a non-nullable column.
pub const fn col(name: &'static str, ty: ColType, doc: &'static str) -> Col {
    Col {
        name,
        ty,
        nullable: false,
        doc,
    }
}

/// Shorthand constructor for a nullable column.
pub const fn opt(name: &'static str, ty: ColType, doc: &'static str) -> Col {
    Col {
        name,
        ty,
        nullable: true,
        doc,
    }
}

/// Whether a table is read by spindle, written by it, or both.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// A table users provide as a source.
    Input,
    /// A table spindle writes.
    Output,
}

/// The definition of one table.
#[derive(Debug, Clone, Copy)]
pub struct TableDef {
    /// Table name (also the output file stem).
    pub name: &'static str,
    /// Schema version, bumped on any incompatible change.
    pub version: u32,
    /// Input or output.
    pub role: Role,
    /// What one row is.
    pub doc: &'static str,
    /// Columns in order.
    pub columns: &'static [Col],
}

impl TableDef {
    /// The Arrow schema, with name and version in its metadata.
    pub fn arrow_schema(&self) -> Schema {
        let fields: Vec<Field> = self
            .columns
            .iter()
            .map(|c| Field::new(c.name, c.ty.arrow(), c.nullable))
            .collect();
        let metadata = HashMap::from([
            (META_TABLE.to_string(), self.name.to_string()),
            (META_VERSION.to_string(), self.version.to_string()),
        ]);
        Schema::new_with_metadata(fields, metadata)
    }

    /// The column definition with this name, if any.
    pub fn column(&self, name: &str) -> Option<&Col> {
        self.columns.iter().find(|c| c.name == name)
    }

    /// A JSON description of the table (for `spindle schema NAME --json`).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "name": self.name,
            "version": self.version,
            "role": match self.role { Role::Input => "input", Role::Output => "output" },
            "doc": self.doc,
            "columns": self.columns.iter().map(|c| serde_json::json!({
                "name": c.name,
                "type": c.ty.human(),
                "nullable": c.nullable,
                "doc": c.doc,
            })).collect::<Vec<_>>(),
        })
    }

    /// A human-readable listing of the table.
    pub fn to_text(&self) -> String {
        let mut out = format!(
            "table {} (schema version {}, {})\n  {}\n",
            self.name,
            self.version,
            match self.role {
                Role::Input => "input",
                Role::Output => "output",
            },
            self.doc
        );
        let width = self.columns.iter().map(|c| c.name.len()).max().unwrap_or(0);
        for c in self.columns {
            let ty = if c.nullable {
                format!("{}?", c.ty.human())
            } else {
                c.ty.human().to_string()
            };
            out.push_str(&format!("  {:width$}  {:14} {}\n", c.name, ty, c.doc, width = width));
        }
        out
    }
}

/// Every table, inputs and outputs.
pub fn tables() -> impl Iterator<Item = &'static TableDef> {
    tables::all()
}

/// Looks a table up by name.
pub fn table(name: &str) -> Option<&'static TableDef> {
    tables().find(|t| t.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_names_and_columns_are_unique() {
        let mut names: Vec<_> = tables().map(|t| t.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), tables().count());
        for t in tables() {
            let mut cols: Vec<_> = t.columns.iter().map(|c| c.name).collect();
            cols.sort();
            cols.dedup();
            assert_eq!(cols.len(), t.columns.len(), "duplicate column in {}", t.name);
        }
    }

    #[test]
    fn arrow_schema_carries_name_and_version() {
        let s = table("errors").unwrap().arrow_schema();
        assert_eq!(s.metadata()[META_TABLE], "errors");
        assert_eq!(s.metadata()[META_VERSION], "2");
        assert_eq!(s.field(0).name(), "stage");
    }
}
