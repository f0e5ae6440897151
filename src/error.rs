//! The crate's error type: one enum per layer, gathered in [`Error`](enum@Error).
//!
//! Every message says what was wrong and, where it can, what would fix it.

use thiserror::Error;

/// Any error of this crate. Each layer has its own enum; this one wraps them so
/// that applications can use a single `Result<_, beam_handling::Error>`.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum Error {
    /// Loading a URDF or evaluating kinematics failed.
    #[error(transparent)]
    Kinematics(#[from] crate::kinematics::KinematicsError),
    /// Invalid model parameters or a model evaluation failed.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// The NLP solver (Ipopt) failed or was misconfigured.
    #[error(transparent)]
    Solver(#[from] crate::solver::SolverError),
    /// Building or solving the optimal control problem failed.
    #[error(transparent)]
    Ocp(#[from] crate::ocp::OcpError),
    /// A trajectory violates a limit, or could not be resampled or written.
    #[error(transparent)]
    Trajectory(#[from] crate::execution::TrajectoryError),
    /// Executing a motion on a plant failed.
    #[error(transparent)]
    Execution(#[from] crate::execution::ExecutionError),
    /// Reading a robot log or estimating parameters failed.
    #[error(transparent)]
    Estimation(#[from] crate::estimation::EstimationError),
    /// Designing or applying an input shaper failed.
    #[error(transparent)]
    Shaping(#[from] crate::shaping::ShapingError),
    /// Comparing planners, sweeping travel times or plotting failed.
    #[error(transparent)]
    Evaluation(#[from] crate::evaluation::EvaluationError),
}

/// Short for `std::result::Result<T, beam_handling::Error>`.
pub type Result<T, E = Error> = std::result::Result<T, E>;
