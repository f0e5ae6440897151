//! The program's error: the library's, or a bad input the library never sees
//! (a command-line value, a task file, a folder).

use std::error::Error as _;
use std::path::PathBuf;
use thiserror::Error;

/// Everything a subcommand can fail with. Each message names the value and
/// says how to fix it.
#[derive(Debug, Error)]
pub enum CliError {
    /// A library call failed.
    #[error(transparent)]
    Library(#[from] beam_handling::Error),
    /// A vector has the wrong number of entries.
    #[error("{what} has {got} values, expected {expected}: give {expected} numbers ({unit})")]
    WrongLength {
        /// The flag or file field, e.g. `--q0`.
        what: String,
        /// Entries given.
        got: usize,
        /// Entries needed.
        expected: usize,
        /// Their unit.
        unit: &'static str,
    },
    /// A vector entry is NaN or infinite.
    #[error("{what} entry {index} is {value}: every entry must be a finite number ({unit})")]
    NonFinite {
        /// The flag or file field.
        what: String,
        /// 0-based position.
        index: usize,
        /// The value given.
        value: f64,
        /// Its unit.
        unit: &'static str,
    },
    /// A scalar that must be finite and positive is not.
    #[error("{what} {value}: must be a finite number > 0 ({unit}), e.g. {example}")]
    NotPositive {
        /// The flag or file field.
        what: String,
        /// The value given.
        value: f64,
        /// Its unit.
        unit: &'static str,
        /// A sensible value.
        example: &'static str,
    },
    /// A custom task without a travel time.
    #[error(
        "the custom task has no travel time: pass --travel-time S or put \"travel_time\" (s) in the task file"
    )]
    MissingTravelTime,
    /// The task file could not be read.
    #[error("cannot read the task file {}: {source}; pass --task-file with the path of an existing JSON file", path.display())]
    TaskFile {
        /// The path given.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The task file is not a task.
    #[error(
        "the task file {} is not a task: {source}; expected {{\"q0\": [rad, ...], \"target_position\": [x, y, z] (m), \"target_rpy\": [roll, pitch, yaw] (rad), \"travel_time\": s}}",
        path.display()
    )]
    TaskJson {
        /// The path given.
        path: PathBuf,
        /// The parse error, with line and column.
        source: serde_json::Error,
    },
    /// A file or folder could not be created, listed or written.
    #[error("cannot {action} {}: {source}; check the path and its permissions", path.display())]
    Io {
        /// What was tried: "create", "list", …
        action: &'static str,
        /// The path.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A result could not be turned into JSON.
    #[error("cannot print the result as JSON: {0}")]
    Json(#[from] serde_json::Error),
}

/// Every layer error of the library converts through [`beam_handling::Error`].
macro_rules! from_layer {
    ($($t:ty),*) => {$(
        impl From<$t> for CliError {
            fn from(e: $t) -> Self {
                CliError::Library(e.into())
            }
        }
    )*};
}
from_layer!(
    beam_handling::kinematics::KinematicsError,
    beam_handling::model::ModelError,
    beam_handling::ocp::OcpError,
    beam_handling::execution::TrajectoryError,
    beam_handling::estimation::EstimationError,
    beam_handling::shaping::ShapingError,
    beam_handling::evaluation::EvaluationError
);

/// Create the output folder `dir` (and its parents) for a subcommand's files.
pub fn create_out_dir(dir: &std::path::Path) -> CliResult {
    std::fs::create_dir_all(dir).map_err(|source| CliError::Io {
        action: "create",
        path: dir.to_path_buf(),
        source,
    })
}

/// The error's message followed by those of its causes that it does not
/// already contain (the library's wrappers often repeat their cause).
pub fn with_causes(e: &CliError) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let m = c.to_string();
        if !text.contains(&m) {
            text.push_str(": ");
            text.push_str(&m);
        }
        cause = c.source();
    }
    text
}

/// Result of a subcommand.
pub type CliResult<T = ()> = Result<T, CliError>;
