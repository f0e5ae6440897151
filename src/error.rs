//! The crate's error type: one enum per layer, gathered in [`Error`](enum@Error).
//!
//! Every message says what was wrong and, where it can, what would fix it.
//!
//! # One route per failure
//! Each layer enum ([`KinematicsError`](crate::kinematics::KinematicsError),
//! [`ModelError`](crate::model::ModelError), [`SolverError`](crate::solver::SolverError),
//! [`OcpError`](crate::ocp::OcpError), [`TrajectoryError`](crate::execution::TrajectoryError),
//! [`EstimationError`](crate::estimation::EstimationError),
//! [`ShapingError`](crate::shaping::ShapingError),
//! [`EvaluationError`](crate::evaluation::EvaluationError)) is a leaf: it
//! describes only its own layer's failures and wraps no other layer's enum.
//! [`Error`](enum@Error) is the only aggregator, with one variant per layer.
//!
//! * A function that can fail only in its own layer returns that layer's
//!   error (e.g. [`TimeGrid::new`](crate::ocp::TimeGrid::new) → `OcpError`,
//!   [`Chain::from_urdf_file`](crate::kinematics::Chain::from_urdf_file) → `KinematicsError`).
//! * A function that can fail in more than one layer returns
//!   [`crate::Result<T>`](Result) (e.g. [`Planner::plan`](crate::ocp::Planner::plan),
//!   which checks the task, runs kinematics, builds the model and calls Ipopt).
//!
//! So a failure reaches the caller by exactly one path, the variant of the
//! layer where it happened: an unreachable target is
//! `Error::Kinematics(KinematicsError::UnreachablePose { .. })` whichever
//! function found it, never an OCP or evaluation error that wraps it.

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
