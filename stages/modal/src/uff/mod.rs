//! Universal File Format (UFF/UNV) datasets 58 (function at a DOF: time
//! series or FRF) in ASCII and binary (58b) form, read and written, and
//! dataset 55 (data at nodes) written for mode shapes. Layouts follow the
//! I-DEAS specification as implemented by pyuff (the reference used for the
//! test fixtures): fixed-width records 1-11, then the ordinate data
//! (6E13.5 single, 4E20.12 double; uneven abscissa interleaves x). Dataset
//! 58b's header line gives byte order, float format, ASCII line count and
//! the byte length of the binary block. Parsed from `&[u8]`; no file IO.
//! `read` parses, `write` writes, `convert` maps datasets to FRFs and
//! recordings and back.

mod convert;
mod read;
mod write;

pub use convert::{
    direction_code, frfs_from_uff58, node_number, recording_from_uff58, uff58_from_frfs, write_frfs_uff58,
};
pub use read::parse_uff;
pub use write::{write_uff55, write_uff58};

use crate::frf::C64;

/// One axis description (records 8-11 of dataset 58).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct UffAxis {
    /// Specific data type (e.g. 18 frequency, 17 time, 12 acceleration, 13 excitation force).
    pub spec_data_type: i32,
    /// Length unit exponent.
    pub len_unit_exp: i32,
    /// Force unit exponent.
    pub force_unit_exp: i32,
    /// Temperature unit exponent.
    pub temp_unit_exp: i32,
    /// Axis label.
    pub label: String,
    /// Units label.
    pub units_label: String,
}

/// Abscissa of a dataset 58.
#[derive(Debug, Clone, PartialEq)]
pub enum Abscissa {
    /// Evenly spaced: first value and increment.
    Even {
        /// First abscissa value.
        min: f64,
        /// Increment.
        inc: f64,
    },
    /// Explicit abscissa values.
    Uneven(Vec<f64>),
}

/// Ordinate values of a dataset 58.
#[derive(Debug, Clone, PartialEq)]
pub enum Ordinate {
    /// Real values.
    Real(Vec<f64>),
    /// Complex values.
    Complex(Vec<C64>),
}

impl Ordinate {
    fn len(&self) -> usize {
        match self {
            Ordinate::Real(v) => v.len(),
            Ordinate::Complex(v) => v.len(),
        }
    }
}

/// A dataset 58: a function (time response, FRF, spectrum) at one DOF pair.
#[derive(Debug, Clone, PartialEq)]
pub struct Uff58 {
    /// ID lines 1-5.
    pub id: [String; 5],
    /// Function type: 1 time response, 4 frequency response function, ...
    pub func_type: i32,
    /// Function id.
    pub func_id: i32,
    /// Version number.
    pub version: i32,
    /// Load case.
    pub load_case: i32,
    /// Response entity name.
    pub response_entity: String,
    /// Response node.
    pub response_node: i64,
    /// Response direction (1 +X, 2 +Y, 3 +Z, negative for -; 0 scalar).
    pub response_dir: i32,
    /// Reference entity name.
    pub reference_entity: String,
    /// Reference node.
    pub reference_node: i64,
    /// Reference direction.
    pub reference_dir: i32,
    /// Whether values are stored in double precision.
    pub double: bool,
    /// Abscissa.
    pub abscissa: Abscissa,
    /// Z-axis value.
    pub z_axis_value: f64,
    /// Abscissa, ordinate numerator, ordinate denominator and z axes.
    pub axes: [UffAxis; 4],
    /// The values.
    pub data: Ordinate,
}

/// A dataset found in a UFF file.
#[derive(Debug, Clone, PartialEq)]
pub enum UffDataset {
    /// Dataset 58 or 58b.
    Function(Box<Uff58>),
    /// Any other dataset, skipped (its number).
    Other(u32),
}

impl Uff58 {
    /// Abscissa values.
    pub fn x(&self) -> Vec<f64> {
        match &self.abscissa {
            Abscissa::Even { min, inc } => (0..self.data.len()).map(|i| min + i as f64 * inc).collect(),
            Abscissa::Uneven(x) => x.clone(),
        }
    }
}
