//! Errors of building and solving an OCP.

use thiserror::Error;

/// What can go wrong when building or solving an OCP.
#[derive(Debug, Error)]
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
    /// The travel time is not a whole number of intervals, or too few.
    #[error(
        "travel time {travel_time} s is not a whole number (≥ 3) of intervals h = {step} s; use a multiple of h"
    )]
    TravelTimeGrid {
        /// t_f asked for, s.
        travel_time: f64,
        /// h, s.
        step: f64,
    },
    /// Ipopt found the problem infeasible: typically the travel time is too short.
    #[error(
        "the OCP is infeasible (Ipopt: {status} after {iterations} iterations, constraint violation {violation:.2e}); the travel time {travel_time} s is probably too short for the limits: increase it"
    )]
    Infeasible {
        /// Ipopt status name.
        status: String,
        /// Iterations.
        iterations: usize,
        /// Max constraint violation at the last iterate.
        violation: f64,
        /// t_f, s.
        travel_time: f64,
        /// Wall time of the failed solve, s.
        solve_seconds: f64,
    },
    /// Ipopt stopped without a solution for another reason.
    #[error(
        "Ipopt did not solve the OCP: {status} after {iterations} iterations (constraint violation {violation:.2e}); try more iterations, a longer travel time or the other Hessian mode"
    )]
    SolveFailed {
        /// Ipopt status name.
        status: String,
        /// Iterations.
        iterations: usize,
        /// Max constraint violation at the last iterate.
        violation: f64,
        /// Wall time of the failed solve, s.
        solve_seconds: f64,
    },
    /// Propagated kinematics error; among them the target checks before a
    /// solve: [`KinematicsError::UnreachablePose`](crate::kinematics::KinematicsError::UnreachablePose)
    /// and [`KinematicsError::OutsideJointLimits`](crate::kinematics::KinematicsError::OutsideJointLimits).
    #[error(transparent)]
    Kinematics(#[from] crate::kinematics::KinematicsError),
    /// Propagated model error.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// Propagated solver error.
    #[error(transparent)]
    Solver(#[from] crate::solver::SolverError),
    /// The planned trajectory violates a hardware limit at 1 kHz.
    #[error("the plan is not executable: {0}")]
    Trajectory(#[from] crate::trajectory::TrajectoryError),
}
