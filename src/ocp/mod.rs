//! The beam-handling OCP (paper eq. 11), its rigid baseline aOCP (Definition 1)
//! and the paper's tasks T1–T3.
//!
//! Discretisation (multiple shooting, N intervals of h, RK4 with M substeps):
//! variables x_0..x_N, u_0..u_{N−1} interleaved per stage; objective
//! Σ_{k<N} [(x_k − x_0)ᵀQ(x_k − x_0) + u_kᵀRu_k] + ρ Σ_{1≤k<N} ‖u_k − u_{k−1}‖²;
//! constraints F(x_k, u_k) = x_{k+1}, |u_k − u_{k−1}| ≤ h·j̄, terminal
//! p_b(q_N) = p_f and e_O = ½ Σ r_{f,i} × r_i(q_N) = 0; bounds x_0 fixed,
//! u_0 = u_{N−1} = 0, |u| ≤ ā, q ∈ [q_min, q_max] and |q̇| ≤ v̄ for k < N,
//! q̇_N = 0, θ_N = θ*(R_f), θ̇_N = 0.
//!
//! # Robust planning ([`OcpSettings::robust`])
//! The plan of (11) is exact for its model and sensitive to the real beam's
//! ω_n. With [`RobustMethod::Scenarios`], the model carries K beam copies at
//! ω_n(1 + δ_j), δ_j evenly spaced over [−δ, δ], driven by the same arm
//! ([`crate::model::ScenarioSetup`]). The nominal copy keeps θ_N = θ*(R_f),
//! θ̇_N = 0 and the stage weights; each other copy j either ends at rest at
//! its own θ*_j(R_f) ([`ScenarioTerminal::Hard`]) or adds
//! w_j(ω_{n,j}²(θ_{j,N} − θ*_j)² + θ̇_{j,N}²) to the objective
//! ([`ScenarioTerminal::Penalty`], [`ScenarioTerminal::ResidualPenalty`]),
//! whose Hessian is a constant diagonal on x_N. With
//! [`RobustMethod::Sensitivity`], the model carries the nominal beam and its
//! sensitivity S = ∂θ/∂ω_n ([`crate::model::SensitivitySetup`], S_0 =
//! ∂θ*/∂ω_n(R_b(q0)), Ṡ_0 = 0); besides θ_N = θ*(R_f), θ̇_N = 0 the beam ends
//! at rest to first order in ω_n, S_N = ∂θ*/∂ω_n(R_f), Ṡ_N = 0
//! ([`SensitivityTerminal::Hard`], bounds on x_N) or adds
//! w(δω_n)²(ω_n²(S_N − ∂θ*/∂ω_n)² + Ṡ_N²) to the objective
//! ([`SensitivityTerminal::Penalty`], again a constant diagonal Hessian). R_f
//! is the target, so both terminal values are constants.
//! whose Hessian is a constant diagonal on x_N, or bounds an epigraph
//! variable τ, E_j − τ ≤ 0, with τ added to the objective
//! ([`ScenarioTerminal::Minimax`]: one extra variable after x_N and one row
//! per copy after the terminal rows; each row's Hessian is λ_j times the
//! same constant diagonal). [`RobustSettings`] also spreads the copies over
//! [−sδ, sδ], scales the weights below the nominal ω_n and may let the
//! nominal copy end penalised too.
//!
//! t_f = N·h must be a whole number N ≥ 3 of h ([`TimeGrid`]). Planning stops
//! at the [`Optimum`]; [`crate::execution`] runs it on a plant.

mod backend;
mod error;
mod grid;
mod guess;
mod hessian;
mod layout;
mod nlp;
mod planner;
mod settings;
mod task;

pub use error::OcpError;
// The terminal pose curvature, shared with the stagewise OCP of the Riccati backend.
pub use grid::TimeGrid;
pub use guess::{JointGuess, cartesian_quintic_guess, nearest_ik};
pub(crate) use hessian::terminal_hessian;
pub use layout::Layout;
pub use nlp::{Objective, OcpNlp, Terminal};
pub use planner::{
    Fallback, Optimum, PANDA_BEAM_URDF, PlanModel, Planner, SolveStats, StartSolve, Timings,
};
pub use settings::{
    Bounds, Derating, InitialGuess, OcpSettings, RiccatiSettings, RobustMethod, RobustSettings,
    ScenarioTerminal, SensitivityTerminal, SolverBackend, TerminalConstraints, Weights,
    default_ipopt_options, parse_hessian,
};
pub use task::{PaperTask, Q_O1, Q_O2, Q_O3, ResolvedTarget, Target, TargetOrientation, Task};
