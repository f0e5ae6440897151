//! Errors of the model layer.

use crate::fmt::Num;
use thiserror::Error;

/// Invalid model parameters or a failed model computation.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A parameter is NaN, infinite or outside its range.
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name (with unit).
        name: &'static str,
        /// Value given.
        value: f64,
        /// What range is allowed.
        reason: &'static str,
    },
    /// No rest position of the pendulum was found.
    #[error("no pendulum equilibrium found for this orientation: {0}")]
    NoEquilibrium(String),
    /// A vector argument has the wrong length.
    #[error("{what} has {got} entries, expected {expected}")]
    WrongLength {
        /// Which argument.
        what: String,
        /// Length expected.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// An input contains NaN or infinity.
    #[error("{what} contains a non-finite value at index {index}")]
    NonFinite {
        /// Which argument.
        what: String,
        /// First offending index.
        index: usize,
    },
    /// A simulation produced a non-finite state.
    #[error(
        "simulation diverged: non-finite state at t = {time} s; check the inputs and the model parameters, or use a smaller step"
    )]
    Diverged {
        /// Time of the first non-finite sample, s.
        time: f64,
    },
    /// A simulation would have more samples than allowed
    /// ([`crate::execution::MAX_SIMULATION_SAMPLES`]).
    #[error(
        "simulating {} s at dt = {} s takes {} samples, more than the limit of {limit}; use a \
         larger dt or a shorter settle_time",
        Num(*duration),
        Num(*dt),
        Num(*samples)
    )]
    SimulationTooLong {
        /// Motion plus settle time, s.
        duration: f64,
        /// Simulation step, s.
        dt: f64,
        /// Samples the run would take (not rounded to an integer type).
        samples: f64,
        /// The largest number of samples allowed.
        limit: usize,
    },
    /// A signal does not oscillate enough to measure a period.
    #[error("no oscillation to measure: {0}")]
    NoOscillation(String),
}
