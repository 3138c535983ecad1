//! Typed errors of the modal crate. Every variant names the channel, row,
//! line or parameter at fault so the CLI can print one clear line per problem.

use thiserror::Error;

/// Everything that can go wrong while ingesting, processing or fitting.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModalError {
    /// The recording has no force (reference) channel.
    #[error("recording has no force channel (expected a column `force_n` or `force_v`)")]
    MissingForceChannel,
    /// A required column is absent.
    #[error("missing column `{column}`")]
    MissingColumn { column: String },
    /// A channel does not have as many samples as the force channel.
    #[error("channel `{channel}` has {len} samples, expected {expected}")]
    UnequalLength {
        channel: String,
        len: usize,
        expected: usize,
    },
    /// Time stamps go backwards or repeat.
    #[error("channel `{channel}`: time goes backwards at row {row} ({time_s} s after {prev_s} s)")]
    NonMonotonicTime {
        channel: String,
        row: usize,
        time_s: f64,
        prev_s: f64,
    },
    /// Time stamps jump by more than one sampling step (samples missing).
    #[error("channel `{channel}`: time jumps at row {row} by {step_s} s, about {expected_s} s per sample")]
    TimeGap {
        channel: String,
        row: usize,
        step_s: f64,
        expected_s: f64,
    },
    /// A time stamp is further off the fitted sample clock than its printed rounding explains.
    #[error("channel `{channel}`: time stamp at row {row} is {off_s} s off the fitted sample clock, more than half the printed resolution {resolution_s} s")]
    IrregularTime {
        channel: String,
        row: usize,
        off_s: f64,
        resolution_s: f64,
    },
    /// Two recordings (or blows) of one test disagree on the sample rate.
    #[error("sample rate of `{channel}` is {rate_hz} Hz, but {expected_hz} Hz in {expected_from}")]
    SampleRateMismatch {
        channel: String,
        rate_hz: f64,
        expected_hz: f64,
        expected_from: String,
    },
    /// The force channel carries no signal.
    #[error("force channel `{channel}` is all zero")]
    AllZeroForce { channel: String },
    /// A sample is NaN or infinite.
    #[error("channel `{channel}` has a non-finite value at sample {index}")]
    NonFinite { channel: String, index: usize },
    /// A unit string or column suffix is not one this crate converts.
    #[error("channel `{channel}` has unknown unit `{unit}`")]
    UnknownUnit { channel: String, unit: String },
    /// A channel recorded in volts has no sensitivity to convert it.
    #[error("channel `{channel}` is in volts but has no sensitivity")]
    MissingSensitivity { channel: String },
    /// A column header does not follow the naming convention.
    #[error("column `{column}`: {reason}")]
    BadColumn { column: String, reason: String },
    /// A text field could not be parsed.
    #[error("line {line}, field `{field}`: {reason}")]
    Parse { line: usize, field: String, reason: String },
    /// A UFF file ends before its declared content.
    #[error("truncated UFF dataset {dataset} starting at line {line}: {reason}")]
    TruncatedUff { dataset: u32, line: usize, reason: String },
    /// A UFF record is malformed.
    #[error("UFF dataset {dataset} at line {line}: {reason}")]
    BadUff { dataset: u32, line: usize, reason: String },
    /// A TDMS file ends inside a segment.
    #[error("truncated TDMS segment {segment} at byte {byte}: {reason}")]
    TruncatedTdms {
        segment: usize,
        byte: usize,
        reason: String,
    },
    /// A TDMS segment is malformed or holds what this reader does not convert.
    #[error("TDMS segment {segment}: {reason}")]
    BadTdms { segment: usize, reason: String },
    /// A lab file's channels include no hammer channel.
    #[error("no force channel among the channels `{found}` (expected a name starting with `force` or `hammer`)")]
    NoForceChannel { found: String },
    /// The sensor sidecar is not valid TOML of the expected shape.
    #[error("sensor sidecar: {reason}")]
    Sidecar { reason: String },
    /// No usable blow was found in a recording.
    #[error("no usable blow in `{channel}`: {reason}")]
    NoBlows { channel: String, reason: String },
    /// A parameter is out of its valid range.
    #[error("parameter `{name}`: {reason}")]
    InvalidParameter { name: String, reason: String },
    /// FRF channels disagree in length or frequency axis.
    #[error("FRF `{channel}` has {len} lines, expected {expected}")]
    FrfShape {
        channel: String,
        len: usize,
        expected: usize,
    },
    /// Drawing a plot failed.
    #[error("plot `{plot}`: {reason}")]
    Plot { plot: String, reason: String },
    /// A linear solve failed (rank-deficient data).
    #[error("singular system in {stage}")]
    Singular { stage: String },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, ModalError>;
