//! Input shapers (ZV and its family) and shaping of joint and Cartesian
//! trajectories.
//!
//! # Shapers
//! A shaper is a sequence of impulses A_i at t_i; convolving a command with it
//! cancels the residual vibration of a mode (ω_n in rad/s, ζ). Notation:
//! ω_d = ω_n√(1−ζ²), T_d = 2π/ω_d (damped period), K = exp(−ζπ/√(1−ζ²)).
//!
//! | kind | impulses | times | source |
//! |---|---|---|---|
//! | ZV | [1, K]/(1+K) | 0, T_d/2 | Singer & Seering 1990 |
//! | ZVD | [1, 2K, K²]/(1+K)² | 0, T_d/2, T_d | Singer & Seering 1990 |
//! | ZVDD | [1, 3K, 3K², K³]/(1+K)³ | 0, …, 3T_d/2 | Singer & Seering 1990 |
//! | MZV | [1, √2·K', K'²]/Σ, K' = K^{3/4} | 0, 3T_d/8, 3T_d/4 | three equally spaced impulses at 135° (vector diagrams, Singhose, Seering & Singer); the form used e.g. by Klipper |
//! | EI | ζ = 0: [(1+V)/4, (1−V)/2, (1+V)/4] | 0, T/2, T | Singhose, Seering & Singer (EI); damped: solved, see below |
//! | EI2 | ζ = 0: [a, ½−a, ½−a, a], a = (3X²+2X+3V²)/(16X), X = (V²(√(1−V²)+1))^{1/3} | 0, …, 3T/2 | Singhose et al., multi-hump EI |
//! | EI3 | ζ = 0: [a₁, a₂, 1−2(a₁+a₂), a₂, a₁], a₁ = (1+3V+2√(2V(V+1)))/16, a₂ = (1−V)/4 | 0, …, 2T | Singhose et al., multi-hump EI |
//! | UM-ZV | [1, −1, 1] | ζ = 0: 0, T/6, T/3 | Singhose, Seering & Singer, negative unity-magnitude shapers |
//! | UM-ZVD | [1, −1, 1, −1, 1] | ζ = 0: 0, 0.0894T, 0.3661T, 0.6428T, 0.7323T | same |
//! | PS-ZV | [1, −2, 2] | ζ = 0: 0, θ/ω_n, (π−θ)/ω_n, θ = arccos(1/4) | negative shaper with partial sums Σ_{i≤k}A_i ∈ [−1, 1] (the shaped step never exceeds the unshaped one in magnitude): the bang-bang, time-optimal choice |
//!
//! **Damping.** The ZV family and MZV are exact for any ζ: an undamped
//! zero-vibration sequence B with times scaled by 1/√(1−ζ²) and amplitudes
//! B_i e^{−ζω_n t_i} (normalised) keeps its zeros at (ω_n, ζ), because
//! Σ A_i e^{ζω_n t_i} e^{iω_d t_i} ∝ Σ B_i e^{iω_d t_i}. For the EI family the
//! literature gives the undamped closed forms above and curve fits in ζ (which
//! are approximations); here the *defining equations* are solved numerically
//! for the given ζ (damped Newton from the damping-scaled closed form):
//! amplitudes sum to 1; V = 0 at two (EI), four (EI3) or three (EI2, one of
//! them at ω_n) frequencies; V = V_tol with zero slope at every hump — at ω_n
//! itself for EI and EI3, at the two side humps for EI2 and EI3. The
//! negative UM-ZV and PS-ZV solve V(ω_n) = 0 for their two free times with
//! the amplitudes fixed, UM-ZVD also ∂V/∂ω = 0 for four times (initial guess:
//! Singhose's cubic fits in ζ). All solves converge to residuals < 1e-13.
//!
//! **Residual vibration** V(ω, ζ) is Singer & Seering's percentage residual
//! vibration, see [`Shaper::residual_vibration`]; the sensitivity curve is V
//! over ω/ω_n ∈ [0.5, 1.5].
//!
//! **Limits.** Designs take ω_n in [`OMEGA_N_RANGE`] and last at most
//! [`MAX_SHAPER_DURATION`] (custom shapers too): outside them the input is
//! almost surely a unit mistake, and a 1 kHz convolution keeps one row per
//! sample of the shaper. Snapping refuses a dt that would make more than
//! [`MAX_SIMULATION_SAMPLES`](crate::execution::MAX_SIMULATION_SAMPLES) samples.
//!
//! **Sampling.** [`Shaper::snap`] rounds each impulse time to the nearest
//! multiple of dt (what a discrete convolution can apply) and reports V at
//! the design point before and after; at 1 kHz the shift is ≤ 0.5 ms.
//!
//! # Shaping trajectories
//! The design frequency is the caller's: for the beam, the linearised
//! pendulum frequency ω_lin in the task's orientation, not the bare ω_n.
//! - Joint space ([`shape_joint_trajectory`]): the 1 kHz joint trajectory is
//!   convolved with the snapped shaper; positions, velocities and held
//!   accelerations are convolved alike, which keeps them exactly consistent.
//! - Cartesian space ([`shape_cartesian_trajectory`]): the beam-frame twist
//!   J(q)q̇ is shaped and mapped back to joints by damped-least-squares
//!   differential IK at 1 kHz with pose-error feedback and velocity limits.
//!
//! Every shaped trajectory goes through
//! [`JointTrajectory::check_limits`](crate::execution::JointTrajectory::check_limits);
//! a violation makes the result infeasible (reported, not an error).

mod apply;
mod cartesian;
mod shapers;
mod solve;

pub use apply::{REST_TOLERANCE, ShapedTrajectory, convolve_trajectory, shape_joint_trajectory};
pub use cartesian::{
    BeamReference, BeamTracking, CartesianOptions, CartesianShaped, beam_path_deviation,
    shape_cartesian_trajectory, track_beam_reference,
};
pub use shapers::{
    DEFAULT_TOLERANCE, MAX_CURVE_POINTS, MAX_SHAPER_DURATION, OMEGA_N_RANGE, SensitivityPoint,
    Shaper, ShaperKind, SnappedShaper,
};

use crate::fmt::Num;
use thiserror::Error;

/// Errors of shaper design and application.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ShapingError {
    /// A design parameter (ω_n, ζ, tolerance, dt, option) is out of range.
    #[error("invalid shaping parameter: {0}")]
    InvalidParameter(String),
    /// An impulse sequence is malformed.
    #[error("invalid shaper: {0}")]
    InvalidShaper(String),
    /// A shaper type name is unknown.
    #[error("{0}")]
    UnknownType(String),
    /// The defining equations of a shaper could not be solved.
    #[error("cannot design the {kind} shaper for zeta = {zeta}: {reason}")]
    DesignFailed {
        /// Shaper kind.
        kind: String,
        /// Damping ratio asked for.
        zeta: f64,
        /// What went wrong.
        reason: String,
    },
    /// The shaper lasts longer than [`MAX_SHAPER_DURATION`].
    #[error(
        "the {kind} shaper for omega_n = {} rad/s lasts {} s, more than the limit of {limit} s; \
         check omega_n (rad/s, not Hz) or shape a faster mode",
        Num(*omega_n),
        Num(*duration)
    )]
    DurationTooLong {
        /// Shaper kind.
        kind: String,
        /// Design frequency, rad/s.
        omega_n: f64,
        /// Duration t_m, s.
        duration: f64,
        /// [`MAX_SHAPER_DURATION`], s.
        limit: f64,
    },
    /// The trajectory to shape does not start or end at rest.
    #[error(
        "the trajectory does not {which} at rest (|{what}| = {value:.3e} at joint {joint}); \
         shaping needs a rest-to-rest motion"
    )]
    NotAtRest {
        /// "start" or "end".
        which: &'static str,
        /// "dq" or "ddq".
        what: &'static str,
        /// Joint index.
        joint: usize,
        /// Offending value, rad/s or rad/s².
        value: f64,
    },
    /// The beam frame rotates too far from its initial orientation for the
    /// rotation-vector parametrisation of the Cartesian reference.
    #[error(
        "the beam frame rotates by {angle:.3} rad from its start; Cartesian shaping supports < 0.9π"
    )]
    RotationTooLarge {
        /// Largest rotation angle, rad.
        angle: f64,
    },
}
