//! Errors of the evaluation layer.

use thiserror::Error;

/// What can go wrong when comparing planners, sweeping travel times or plotting.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum EvaluationError {
    /// An option is out of range (travel-time grid, lag, mismatch name, …).
    #[error("invalid evaluation option: {0}")]
    InvalidOptions(String),
    /// The aOCP that every ratio is normalised by (and that the shapers are
    /// applied to) could not be planned.
    #[error(
        "the reference aOCP of {task} at t_f = {travel_time} s is infeasible ({reason}); \
         choose a longer shortest travel time"
    )]
    ReferenceFailed {
        /// Task name.
        task: String,
        /// t_f, s.
        travel_time: f64,
        /// Why.
        reason: Box<super::Infeasibility>,
    },
    /// Bisection found no feasible travel time below the upper bound.
    #[error(
        "{task}: no feasible {model} plan at N = {intervals} intervals (t_f = {travel_time} s): \
         {reason}; raise the upper bound of the search"
    )]
    NoFeasibleTravelTime {
        /// Task name.
        task: String,
        /// "OCP" or "aOCP".
        model: String,
        /// N tried, intervals.
        intervals: usize,
        /// N·h, s.
        travel_time: f64,
        /// Why that plan failed.
        reason: Box<super::Infeasibility>,
    },
    /// The robust-time search found no motion meeting its band criterion at
    /// the upper bound.
    #[error(
        "{task}: the {method} plan at N = {intervals} intervals (motion of {travel_time} s) \
         leaves {worst_percent:.2} % over the band, above the {max_percent} % asked ({reason}); \
         raise the upper bound of the search or relax the bound"
    )]
    NoRobustTravelTime {
        /// Task name.
        task: String,
        /// The method, e.g. "robust OCP ±10 %".
        method: String,
        /// N tried, intervals.
        intervals: usize,
        /// Duration of that motion, s.
        travel_time: f64,
        /// Its worst residual over the band, % (NaN: no executable motion).
        worst_percent: f64,
        /// The bound X, %.
        max_percent: f64,
        /// Why the motion is not executable, or "executable".
        reason: String,
    },
    /// Drawing a plot failed.
    #[error("cannot draw plot '{path}': {reason}")]
    Plot {
        /// Output file.
        path: String,
        /// What plotters reported.
        reason: String,
    },
    /// Writing an output file failed.
    #[error("cannot write '{path}': {source}")]
    Io {
        /// Path.
        path: String,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// Building a thread pool failed.
    #[error("cannot build a thread pool of {threads} threads: {reason}")]
    ThreadPool {
        /// Threads asked for.
        threads: usize,
        /// Why.
        reason: String,
    },
}
