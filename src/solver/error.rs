//! Errors of the solver layer.

use std::path::PathBuf;

use thiserror::Error;

use super::ipopt::SolveStatus;

/// What can go wrong when configuring or running the NLP solver.
///
/// A solve that reaches an Ipopt return code is *not* an error, even when the
/// code is a failure (e.g. `Infeasible_Problem_Detected`): it returns a
/// [`Solution`](super::ipopt::Solution) whose `status` says so, so that the
/// caller can inspect the last iterate. [`SolverError::Unsuccessful`] exists
/// for callers that want to turn such a status into an error
/// ([`Solution::require_success`](super::ipopt::Solution::require_success)).
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SolverError {
    /// An option failed the adapter's own checks (bad value, a name that a
    /// typed field of `IpoptOptions` controls, a value that would kill the
    /// process).
    #[error("invalid Ipopt option `{name}`: {reason}")]
    InvalidOption {
        /// Ipopt's option name.
        name: String,
        /// What is wrong and how to fix it.
        reason: String,
    },
    /// Ipopt refused to set an option (unknown name, wrong type or value out
    /// of range).
    #[error(
        "Ipopt rejected option `{name}` = {value}: the name is unknown to this Ipopt \
         (3.11 has e.g. no `max_wall_time`), the value has the wrong type \
         (string / integer / number), or it is out of range; check Ipopt's option list"
    )]
    OptionRejected {
        /// Ipopt's option name.
        name: String,
        /// The value as given.
        value: String,
    },
    /// Every option was accepted on its own, but Ipopt returned
    /// `Invalid_Option` when it initialised the algorithm.
    #[error(
        "Ipopt returned Invalid_Option at initialisation: the options are individually valid \
         but unusable together or on this installation (e.g. an HSL routine whose library is \
         missing); set `print_level` >= 5 or a `log_file` to see Ipopt's reason"
    )]
    InconsistentOptions,
    /// The requested linear solver cannot be used on this machine.
    #[error("linear solver {solver} is unavailable: {reason}")]
    LinearSolverUnavailable {
        /// Ipopt's name of the solver (`ma27`, `pardiso`, ...).
        solver: &'static str,
        /// Why, and what to use instead.
        reason: String,
    },
    /// A method of the user's [`Nlp`](super::Nlp) (or the intermediate
    /// callback) panicked; the panic was caught and the solve stopped.
    #[error("the NLP's `{callback}` callback panicked: {message}")]
    CallbackPanicked {
        /// Which method: `objective`, `gradient`, `constraints`,
        /// `jacobian_values`, `hessian_values`, `intermediate`, ...
        callback: &'static str,
        /// The panic message.
        message: String,
    },
    /// A method of the user's [`Nlp`](super::Nlp) wrote NaN or ±∞.
    #[error(
        "the NLP's `{callback}` callback returned the non-finite value {value} at index {index}; \
         fix the model, or return false / None to reject the point instead"
    )]
    NonFiniteValue {
        /// Which method (see [`SolverError::CallbackPanicked`]).
        callback: &'static str,
        /// Index into the output slice.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The NLP's dimensions, bounds, starting point or sparsity structure are
    /// inconsistent (e.g. a Hessian entry above the diagonal).
    #[error("invalid NLP: {0}")]
    InvalidProblem(String),
    /// A warm start has the wrong lengths or non-finite entries.
    #[error("invalid warm start: {0}")]
    InvalidWarmStart(String),
    /// `CreateIpoptProblem` returned NULL.
    #[error(
        "Ipopt could not create the problem (CreateIpoptProblem returned NULL): \
         check the dimensions (at least one variable; no Jacobian entries without constraints)"
    )]
    CreateProblemFailed,
    /// Ipopt could not open the requested log file.
    #[error("Ipopt could not open the log file {}: check that its directory exists and is writable", path.display())]
    LogFile {
        /// The path given in `IpoptOptions::log_file`.
        path: PathBuf,
    },
    /// A solve was started from inside a callback of another solve on the same
    /// thread (it would deadlock on the process-wide Ipopt lock).
    #[error(
        "an Ipopt solve was started from inside an Nlp callback of another solve; \
         Ipopt solves are serialised process-wide, so run it after the outer solve returns"
    )]
    NestedSolve,
    /// Ipopt ended with a status that is neither `Solve_Succeeded` nor
    /// `Solved_To_Acceptable_Level` (only produced by
    /// [`Solution::require_success`](super::ipopt::Solution::require_success)).
    #[error(
        "Ipopt ended with {status} after {iterations} iterations \
         (objective {objective:e}, constraint violation {constraint_violation:e})"
    )]
    Unsuccessful {
        /// Ipopt's return status.
        status: SolveStatus,
        /// Iterations performed.
        iterations: usize,
        /// Objective at the last iterate.
        objective: f64,
        /// Max constraint violation at the last iterate.
        constraint_violation: f64,
    },
}
