//! Evaluation of the OCP against its baselines, in simulation: the paper's
//! Table II (aOCP, OCP at several travel times, ZV input shaping of the aOCP)
//! on the planning model and under model mismatch, travel-time sweeps with
//! the shortest feasible t_f, and SVG plots.
//!
//! # Metric
//! V = ∫_{t_f}^{t_f+5 s} |θ − θ*| dt (rad·s) of a 1 ms simulation
//! ([`crate::execution`]) of the motion on a plant, θ* the plant's rest angle
//! where the arm comes to rest; tables give V/V_aOCP in % with the aOCP
//! executed on the same plant. The paper's (12) is the same integral of the
//! measured beam torque τ_z^b, which is proportional to θ − θ* for small angles.
//!
//! # Plants ([`Mismatch`])
//! The planning model itself; ω_n ±5 % and ±10 %; ζ ×0.5 and ×2; the other
//! [`crate::model::BeamAcceleration`] variant; and a first-order lag of the
//! arm's velocity loop ([`crate::model::LaggedSetup`], τ = 5, 10, 20 ms by
//! default). On the planning model the OCP leaves almost nothing (its
//! terminal constraint puts the beam at rest), so only the mismatched plants
//! say how robust it is.
//!
//! # Baselines
//! ZV (and any other [`crate::shaping::ShaperKind`]) designed at the beam's
//! linearised frequency in the start orientation, ω_lin(R_b(q0))
//! ([`design_frequency`]), applied to the aOCP plan of the shortest travel
//! time in joint space or Cartesian space ([`shape_plan`]); the paper used
//! Cartesian shaping for T1/T2 and joint-space shaping for T3
//! ([`ShapingSpace::paper_choice`]). Every shaped trajectory goes through the
//! limit check; an infeasible one is still simulated and marked.
//!
//! # Insensitivity
//! [`insensitivity`] gives V against ω_n,plant / ω_n,planning on a grid
//! ([`ratio_grid`]) for any motions (aOCP, OCP, robust OCP, shaped aOCP) as a
//! plain table; [`plot_insensitivity`] draws it. [`method_insensitivity`]
//! plans the motions by [`MotionMethod`] first.
//!
//! # Robust travel time
//! [`minimum_robust_time`]: the shortest t_f whose motion (by any
//! [`MotionMethod`]) leaves at most X % over a plant ω_n band
//! ([`BandCriterion`]), by the same bisection as [`minimum_travel_time`].
//! [`minimum_robust_times`] and [`minimum_travel_times`] run several such
//! searches side by side (in parallel with the `parallel` feature and a
//! re-entrant backend).
//!
//! # Travel times
//! Every t_f goes through [`crate::ocp::TimeGrid`] (a whole number ≥ 3 of h):
//! [`compare`] takes the task's t_f unless [`CompareOptions::travel_times`]
//! overrides it, and [`travel_time_grid`] snaps its points with the same rule.
//!
//! # Parallelism
//! Independent solves and simulations run on rayon's pool (feature `parallel`;
//! without it, one after another). Ipopt is serialised
//! by the solver adapter's process-wide lock, which also covers the NLP
//! callbacks (model evaluation inside the solve), so the solves themselves do
//! not overlap; building, the 1 kHz execution of each plan, shaping and the
//! mismatch simulations do. Each motion is simulated once per plant: a plan's
//! execution on the planning model (which decides its feasibility) is reused
//! as its [`Mismatch::Nominal`] entry ([`execute_all`]). [`Sweep::locked_seconds`] gives the serial part.

mod baseline;
mod compare;
mod error;
mod insensitivity;
mod minimum;
mod mismatch;
mod outcome;
mod par;
#[cfg(feature = "plot")]
mod plot;
mod progress;
mod robustness;
mod sweep;

pub use baseline::{ShapedMotion, ShapingSpace, design_frequency, shape_plan};
pub use compare::{CompareOptions, CompareTimings, Comparison, Entry, EntryKind, compare};
pub use error::EvaluationError;
pub use insensitivity::{Insensitivity, InsensitivityCurve, insensitivity, ratio_grid};
pub use minimum::{MinimumTravelTime, minimum_travel_time, minimum_travel_times, model_name};
pub use mismatch::{DEFAULT_LAGS, Mismatch};
pub use outcome::{Executable, Feasibility, Infeasibility, Planned, execute_all, plants, try_plan};
#[cfg(feature = "plot")]
pub use plot::{
    ThetaSeries, plot_insensitivity, plot_joint_trajectory, plot_residual_comparison, plot_theta,
    plot_tradeoff,
};
pub use progress::Progress;
pub use robustness::{
    BandCriterion, BandResult, MethodCurves, MethodMotion, MinimumRobustTime, MotionMethod,
    aocp_reference, judge_method, method_insensitivity, minimum_robust_time, minimum_robust_times,
    plan_method,
};
pub use sweep::{Sweep, SweepOptions, SweepOutcome, SweepPoint, sweep, travel_time_grid};
