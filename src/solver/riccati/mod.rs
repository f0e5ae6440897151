//! A structure-exploiting backend: a stagewise primal-dual interior point
//! whose Newton systems are solved by a Riccati recursion over the stages.
//!
//! [`StagewiseProblem`] describes a problem stage by stage; [`IpmSolver`]
//! solves it ([`ipm`], over the KKT solve of [`kkt`]); [`StagewiseNlp`] hands
//! the same description to the Ipopt backend; [`OcpStages`] is the beam OCP
//! in this form. Every solver owns its workspace (no global state), so
//! solves on different threads run in parallel; within a solve, the stages'
//! callbacks are independent and go to the problem as one batch
//! ([`StagewiseProblem::evaluate_all`] and the others), which [`OcpStages`]
//! splits across rayon's pool (feature `parallel`, with
//! [`IpmOptions::parallel_stages`]). The Hessians also overlap the first
//! factorisation of each iteration: with two evaluators
//! ([`StagewiseProblem::hessian_workers`]) both threads evaluate stages
//! from N down and hand each over, and one of them runs the recursion (from
//! stage N down, [`RiccatiKkt::factor_stage`]) on the stages as they
//! arrive, evaluating one more whenever the next is not there yet
//! (`IpmSolver::hessians_pipelined`; the same values bit for bit).
//!
//! # Problem ([`StagewiseProblem`])
//! min Σ_{k=0}^{N} ℓ_k(x_k, u_k) s.t. x_0 = x̄_0, x_{k+1} = F_k(x_k, u_k),
//! c_k(x_k, u_k) = 0, g_lo ≤ g_k(x_k, u_k) ≤ g_hi, z_lo ≤ z_k ≤ z_hi, with
//! z_k = (x_k, u_k) and no control at k = N. Every term of stage k depends on
//! z_k only.
//!
//! ## Couplings across stages: state augmentation
//! A term coupling u_k and u_{k−1} (the OCP's jerk rows |u_k − u_{k−1}| ≤ h·j̄
//! and its cost ρ‖u_k − u_{k−1}‖², see [`crate::ocp::OcpNlp`]) is made
//! stagewise by carrying w_k = u_{k−1} in the state: x̃_k = (x_k, w_k),
//! F̃_k(x̃_k, u_k) = (F_k(x_k, u_k), u_k). The rows become u_k − w_k with
//! bounds ±h·j̄ and the cost ρ‖u_k − w_k‖² is a stage cost. Substituting
//! w_k = u_{k−1} recovers the original problem, so the optimum is unchanged;
//! w_0 is fixed at any value (it enters no term at k = 0).
//!
//! # Newton step (interior point, [`ipm`])
//! Bounds and inequalities get barrier terms −μ Σ ln(distance to bound), with
//! inequality slacks s_k: g_k − s_k = 0. Eliminating the bound multipliers
//! (Σ = z/distance) and the slacks leaves, per stage, the equality-constrained
//! QP of [`kkt`]:
//!
//! min Σ ½ dz_kᵀ H_k dz_k + h_kᵀ dz_k
//! s.t. dx_0 = x̄_0 − x_0, dx_{k+1} = A_k dx_k + B_k du_k + b_k,
//!      C_k dx_k + D_k du_k + e_k = 0,
//!
//! with H_k = ∇²_{z_k}L + Σ_z + G_kᵀ Σ_s G_k + δ_w I (δ_w the inertia
//! correction), b_k = F_k − x_{k+1}, e_k = c_k, and h_k the barrier
//! gradient plus G_kᵀ(Σ_s (g_k − s_k) + ∇_s barrier). The QP's multipliers
//! are the new λ, μ directly.
//!
//! # Generalised Riccati recursion ([`kkt`])
//! The cost-to-go V_{k+1}(x) = ½ xᵀP_{k+1}x + p_{k+1}ᵀx is defined on the
//! affine set Γ_{k+1} x + γ_{k+1} = 0 (the constraints that later stages
//! could not satisfy with their controls). At stage k, with x' = A x + B u + b:
//!
//! Ĥ = H_k + [A B]ᵀ P_{k+1} [A B], ĥ = h_k + [A B]ᵀ(P_{k+1} b + p_{k+1}),
//! stacked constraints M_u u + M_x x + m = 0 with
//! [M_u M_x m] = [D C e; Γ B, Γ A, Γ b + γ].
//!
//! Gaussian elimination with full pivoting over the u columns (E, a product of
//! row swaps and eliminations) gives E[M_u M_x m] = [U M̃_x m̃; 0 Γ_k γ_k; 0 0 ·]:
//! ρ rows that fix the pivot controls u_1 = −U_1⁻¹(U_2 u_2 + M̃_x x + m̃), the
//! x-only rows (Γ_k, γ_k) passed on to stage k−1 after a second elimination
//! over the x columns (which also drops dependent rows), and zero rows. With
//! u = T v + K₀ x + k₀ (T spanning the null space of U), the reduced Hessian
//! H_v = TᵀĤ_uu T must be positive definite (Cholesky); v = −H_v⁻¹(H_vx x + h_v)
//! gives u = K x + k and V_k(x) = ½ xᵀP_k x + p_kᵀx with
//! P_k = Ĥ_xx + Ĥ_xu K + Kᵀ(Ĥ_ux + Ĥ_uu K), p_k = ĥ_x + Ĥ_xu k + Kᵀ(Ĥ_uu k + ĥ_u).
//!
//! A u pivot below 10⁻³ × the stage's first pivot is deferred: its row goes
//! back to stage k−1 with the x-only rows and its small u part is dropped.
//! Eliminating it would give gains K₀ ~ 1/pivot and a P of huge norm
//! (terminal rows met through the small B of a short step), whose round-off
//! ruins the reduced Hessians of the earlier stages; the dropped part is
//! recovered by the iterative refinement, which measures the residual of the
//! exact system.
//!
//! ## Stiff barrier terms as rows
//! Near the solution an active bound or inequality has Σ ≈ y²/μ, huge. In
//! H such a Σ reaches P through the gains of the terminal rows (P grows by
//! Σ·|K₀|²), and round-off in a P of that norm swamps its moderate
//! curvatures, so that the reduced Hessians of earlier stages come out
//! indefinite. Such a term can instead be a row: the multiplier step
//! ν = Σ(g dz + r) + ζ reads g dz + r + ζ/Σ − ν/Σ = 0, an equality row
//! with dual regularisation R = 1/Σ (rows C z + e = R μ, see
//! [`StageMatrices::eq_reg`]). The factorisation takes R as 0, so the row
//! is eliminated as an exact constraint and P stays moderate; the iterative
//! refinement, which measures the residual with R, recovers the difference,
//! converging fast as R is tiny. The interior point solves with Σ in H and
//! switches to rows for Σ above a threshold only when that step needed
//! regularisation or came out inexact.
//!
//! The KKT matrix has the inertia of a minimum (n primal positive, n_c
//! negative eigenvalues) iff every H_v is positive definite and the
//! constraints have full rank, which is how the recursion detects inertia
//! (Fatrop's argument); the interior point then raises δ_w as Ipopt does.
//!
//! Forward: x_0 = x̄_0, u_k = K_k x_k + k_k, x_{k+1} = A x + B u + b. The
//! multipliers ω = (μ_k, ν_{k+1}) of the stacked rows follow from
//! ω = Eᵀ(ω̃_1, ν_k, 0) with ω̃_1 solving U_1ᵀω̃_1 = −(Ĥ_ux x + Ĥ_uu u + ĥ_u)
//! (ν_0 = 0: x_0 is fixed); the costates then follow backwards from
//! stationarity in x: λ_N = H_N x_N + h_N + C_Nᵀμ_N,
//! λ_k = H_xx x_k + H_xu u_k + h_x + A_kᵀλ_{k+1} + C_kᵀμ_k (λ_0 belongs to
//! x_0 = x̄_0). Iterative refinement re-solves with the KKT residual r
//! until the normwise backward error ‖r‖_∞ / ‖|K|·|sol| + |v|‖_∞ reaches the
//! machine epsilon ε (the first residual pass sums the absolute values of each
//! row's terms alongside; the corrections hardly move them), the residual
//! stalls, or the pass limit is reached. The interior point's predictor
//! (affine-scaling) solve, which only steers the corrected step, stops at a
//! backward error of 1e-13 ([`RiccatiKkt::solve_within`]).

mod flat;
pub mod ipm;
mod kernels;
pub mod kkt;
mod ocp;
mod problem;

pub use flat::StagewiseNlp;
pub use ipm::{
    IpmCorrector, IpmCounts, IpmMuStrategy, IpmOptions, IpmSolution, IpmSolver, IpmStatus,
    IpmTimings,
};
pub use kkt::{KktFailure, KktPoint, KktVectors, RiccatiKkt, StageMatrices, StageVectors};
pub use ocp::{OcpStages, check_supported};

pub use problem::{
    DerivativesBatch, HessianBatch, NoHessianWorker, StageBatch, StageDerivatives, StageDims,
    StageHessian, StageMultipliers, StageValues, StagewiseProblem, ValuesBatch, derivatives_each,
    evaluate_each, hessian_each, validate,
};

use thiserror::Error;

/// What can go wrong when setting up or running the Riccati backend.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum RiccatiError {
    /// The problem's sizes or bounds are inconsistent.
    #[error("invalid stagewise problem: {0}")]
    InvalidProblem(String),
}

impl IpmStatus {
    /// The Ipopt status of the same meaning (the names in [`IpmStatus`]'s
    /// docs), so that a plan reports one status type whichever backend made it.
    pub fn ipopt_equivalent(self) -> crate::solver::ipopt::SolveStatus {
        use crate::solver::ipopt::SolveStatus as S;
        match self {
            IpmStatus::Solved => S::SolveSucceeded,
            IpmStatus::Acceptable => S::SolvedToAcceptableLevel,
            IpmStatus::MaxIterations => S::MaximumIterationsExceeded,
            IpmStatus::MaxWallTime => S::MaximumWallTimeExceeded,
            IpmStatus::Infeasible => S::InfeasibleProblemDetected,
            IpmStatus::Diverging => S::DivergingIterates,
            IpmStatus::LineSearchFailed => S::SearchDirectionBecomesTooSmall,
            IpmStatus::EvaluationFailed => S::InvalidNumberDetected,
            IpmStatus::RegularisationFailed => S::ErrorInStepComputation,
            IpmStatus::DependentConstraints => S::NotEnoughDegreesOfFreedom,
        }
    }
}

/// Serialised as its variant name (e.g. `"MaxIterations"`), as `Display` prints it.
impl serde::Serialize for IpmStatus {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}
