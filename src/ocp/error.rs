//! Errors of building and solving an OCP.

use super::SolverBackend;
use crate::fmt::Num;
use crate::solver::ipopt::SolveStatus;
use thiserror::Error;

/// What can go wrong when building or solving an OCP.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum OcpError {
    /// The task is malformed.
    #[error("invalid task: {0}")]
    InvalidTask(String),
    /// The settings are malformed.
    #[error("invalid OCP settings: {0}")]
    InvalidSettings(String),
    /// A vector has the wrong length.
    #[error("{what} has {got} entries, expected {expected}")]
    WrongLength {
        /// Which argument.
        what: String,
        /// Length expected.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A number is NaN or infinite.
    #[error("{what} contains a non-finite value at index {index}")]
    NonFinite {
        /// Which argument.
        what: String,
        /// First offending index.
        index: usize,
    },
    /// The travel time is not a whole number of intervals, or too few
    /// ([`super::TimeGrid`]).
    #[error(
        "travel time {travel_time} s is not a whole number (≥ 3) of intervals h = {step} s; \
         use a multiple of h, e.g. {nearest} s"
    )]
    TravelTimeGrid {
        /// t_f asked for, s.
        travel_time: f64,
        /// h, s.
        step: f64,
        /// The nearest valid t_f, s.
        nearest: f64,
    },
    /// The horizon has more intervals N = t_f / h than allowed: the crate's
    /// [`super::TimeGrid::MAX_INTERVALS`], or the planner's
    /// [`super::OcpSettings::max_intervals`]; `fix` says which to change.
    #[error(
        "travel time {} s is {} intervals of h = {} s, more than the limit of {limit} \
         intervals ({} s); {fix}",
        Num(*travel_time),
        Num(*intervals),
        Num(*step),
        Num(*limit as f64 * *step)
    )]
    HorizonTooLong {
        /// t_f asked for, s.
        travel_time: f64,
        /// h, s.
        step: f64,
        /// t_f / h (not rounded: it may exceed any integer).
        intervals: f64,
        /// The largest N allowed.
        limit: usize,
        /// What to change.
        fix: &'static str,
    },
    /// A setting the selected solver backend cannot take, or an invalid
    /// option of it.
    #[error("solver backend {backend}: {setting} = {value} {rule}; {fix}")]
    BackendSetting {
        /// The backend.
        backend: SolverBackend,
        /// The setting's name.
        setting: &'static str,
        /// Its value, as given.
        value: String,
        /// The rule it breaks.
        rule: &'static str,
        /// What to change.
        fix: &'static str,
    },
    /// The solver finished without a solution ([`super::Planner::plan`] and
    /// [`super::Optimum::converged`]); the status says how.
    #[error(
        "{} did not solve the OCP at t_f = {travel_time} s: {} after {iterations} iterations \
         (constraint violation {violation:.2e}); {}",
        backend_name(*backend),
        status.ipopt_name(),
        not_converged_hint(*status)
    )]
    NotConverged {
        /// The backend that produced the last iterate.
        backend: SolverBackend,
        /// The solver's status (the Riccati backend's as its Ipopt equivalent,
        /// [`crate::solver::riccati::IpmStatus::ipopt_equivalent`]).
        status: SolveStatus,
        /// Iterations.
        iterations: usize,
        /// Max constraint violation at the last iterate.
        violation: f64,
        /// t_f, s.
        travel_time: f64,
        /// Wall time of the failed solve, s.
        solve_seconds: f64,
    },
    /// Writing a file failed.
    #[error("cannot write '{path}': {source}")]
    Io {
        /// Path.
        path: String,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
}

impl OcpError {
    /// True for a solve Ipopt found infeasible (infeasible problem, failed restoration or step computation).
    pub fn is_infeasible(&self) -> bool {
        matches!(self, OcpError::NotConverged { status, .. } if is_infeasible(*status))
    }
}

/// Statuses that mean "no feasible point": the travel time is too short.
pub(crate) fn is_infeasible(status: SolveStatus) -> bool {
    matches!(
        status,
        SolveStatus::InfeasibleProblemDetected
            | SolveStatus::RestorationFailed
            | SolveStatus::ErrorInStepComputation
    )
}

fn backend_name(backend: SolverBackend) -> &'static str {
    match backend {
        SolverBackend::Ipopt => "Ipopt",
        SolverBackend::Riccati => "The Riccati backend",
    }
}

fn not_converged_hint(status: SolveStatus) -> &'static str {
    if is_infeasible(status) {
        "the travel time is probably too short for the limits: increase it"
    } else {
        "try more iterations, a longer travel time or the other Hessian approximation"
    }
}
