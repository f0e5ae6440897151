//! Errors of the estimation layer.

use thiserror::Error;

/// Errors of reading logs, estimating beam parameters and computing the metric V.
///
/// Line numbers are 1-based lines of the (decompressed) CSV text; the header is
/// line 1.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum EstimationError {
    /// The log file could not be opened or read.
    #[error("cannot read log '{path}': {source}; check the path and permissions")]
    Io {
        /// Path given.
        path: String,
        /// Underlying I/O error.
        source: std::io::Error,
    },
    /// The gzip stream is corrupt or ends early (e.g. an interrupted copy).
    #[error(
        "log '{path}': the gzip stream is truncated or corrupt after line {line} ({reason}); re-copy or re-download the file"
    )]
    Truncated {
        /// Path given.
        path: String,
        /// Last complete line before the stream broke.
        line: usize,
        /// What the decompressor reported.
        reason: String,
    },
    /// The file has no header line.
    #[error("log '{path}' is empty; a Franka log starts with a header line naming the columns")]
    Empty {
        /// Path given.
        path: String,
    },
    /// A required column is not in the header.
    #[error(
        "log '{path}', line 1: required column '{column}' is missing (header has: {found}); the log needs duration, q[i], dq[i] and tau_ext_hat_filtered[i]"
    )]
    MissingColumn {
        /// Path given.
        path: String,
        /// Column searched for (trimmed name).
        column: String,
        /// The header's names, comma-separated.
        found: String,
    },
    /// A column name occurs twice in the header.
    #[error("log '{path}', line 1: column '{column}' occurs twice; column names must be unique")]
    DuplicateColumn {
        /// Path given.
        path: String,
        /// The repeated name.
        column: String,
    },
    /// A data row has a different number of cells than the header.
    #[error(
        "log '{path}', line {line}: {got} cells but the header has {expected}; the row is cut off or malformed"
    )]
    WrongCellCount {
        /// Path given.
        path: String,
        /// Line number.
        line: usize,
        /// Cells in the header.
        expected: usize,
        /// Cells in this row.
        got: usize,
    },
    /// A cell is not a (finite) number.
    #[error(
        "log '{path}', line {line}, column '{column}': cannot read '{cell}' as {expected}; fix or remove the row"
    )]
    BadCell {
        /// Path given.
        path: String,
        /// Line number.
        line: usize,
        /// Column name.
        column: String,
        /// The cell's text (shortened if long).
        cell: String,
        /// What was expected there.
        expected: &'static str,
    },
    /// The time stamps do not strictly increase.
    #[error(
        "log '{path}', line {line}: time stamp {current} ms does not follow {previous} ms; logger time must strictly increase"
    )]
    NonMonotonicTime {
        /// Path given.
        path: String,
        /// Line number of the offending row.
        line: usize,
        /// Time stamp of the previous row, ms.
        previous: i64,
        /// Time stamp of this row, ms.
        current: i64,
    },
    /// Two consecutive time stamps are further apart than
    /// [`MAX_GAP_MS`](crate::estimation::MAX_GAP_MS): a cut or concatenated
    /// log, whose resampling would invent the missing stretch.
    #[error(
        "log '{path}', line {line}: time stamp {current} ms follows {previous} ms, a gap of more \
         than {limit} ms; split the log at the gap or drop the stray row"
    )]
    TimeGap {
        /// Path given.
        path: String,
        /// Line number of the offending row.
        line: usize,
        /// Time stamp of the previous row, ms.
        previous: i64,
        /// Time stamp of this row, ms.
        current: i64,
        /// The largest gap allowed, ms.
        limit: i64,
    },
    /// Not enough data rows to process.
    #[error("log '{path}' has {rows} usable data rows, at least {needed} are needed")]
    TooFewRows {
        /// Path given.
        path: String,
        /// Rows left after dropping the first (if enabled).
        rows: usize,
        /// Minimum.
        needed: usize,
    },
    /// A numeric argument is NaN, infinite or outside its range.
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name (with unit).
        name: &'static str,
        /// Value given.
        value: f64,
        /// Allowed range.
        reason: &'static str,
    },
    /// A time window does not fit in the data.
    #[error(
        "window [{start}, {end}) s does not fit the signal of {duration:.3} s; choose 0 ≤ start < end ≤ duration"
    )]
    InvalidWindow {
        /// Window start, s.
        start: f64,
        /// Window end, s.
        end: f64,
        /// Length of the signal, s.
        duration: f64,
    },
    /// Too few peaks in the window to estimate period and decrement.
    #[error(
        "only {found} positive peak(s) in the window [{start}, {end}) s, at least {needed} are needed; widen the window or start it where the beam still rings"
    )]
    TooFewPeaks {
        /// Peaks found.
        found: usize,
        /// Minimum.
        needed: usize,
        /// Window start, s.
        start: f64,
        /// Window end, s.
        end: f64,
    },
    /// Inputs that must agree in size do not.
    #[error("{what}: {reason}")]
    Mismatch {
        /// Which inputs.
        what: &'static str,
        /// What differs.
        reason: String,
    },
    /// The Jacobian of the beam frame is rank-deficient, so the wrench is undefined.
    #[error(
        "beam-frame Jacobian is singular at sample {sample} (t = {time:.3} s); the wrench cannot be estimated at a singular configuration"
    )]
    SingularJacobian {
        /// 0-based sample index.
        sample: usize,
        /// Its time, s.
        time: f64,
    },
    /// Two orientations' frequencies do not give a positive equivalent length.
    #[error(
        "equivalent length undefined: ω_high = {omega_high} rad/s must exceed ω_low = {omega_low} rad/s (the orientation where gravity compresses the beam rings slower)"
    )]
    NoEquivalentLength {
        /// The frequency that should be larger, rad/s.
        omega_high: f64,
        /// The frequency that should be smaller, rad/s.
        omega_low: f64,
    },
}
