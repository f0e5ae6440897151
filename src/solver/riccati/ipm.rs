//! The stagewise primal-dual interior point (barrier method, ℓ1-merit
//! backtracking line search), whose Newton steps come from [`RiccatiKkt`].
//!
//! The bounds are relaxed by [`IpmOptions::bound_relax_factor`] × max(1,
//! |bound|) as Ipopt's are (so both backends solve the same NLP), and the
//! starting point is pushed into their interior (`bound_push`,
//! `bound_frac`).
//!
//! Per iteration: evaluate first and second derivatives; measure the
//! optimality error E_0 = max(‖∇L‖_∞/s_d, ‖c‖_∞, ‖Z·dist‖_∞/s_c) with Ipopt's
//! scalings s_d, s_c (s_max = 100); update the barrier parameter
//! ([`IpmMuStrategy`]); form the condensed QP of the [module docs](super) and
//! factorise it, raising δ_w as Ipopt does until every reduced Hessian is
//! positive definite; recover the slack and bound-multiplier steps; cut the
//! primal and dual steps by fraction-to-boundary (τ = max(τ_min, 1 − μ));
//! backtrack on φ_μ(z, s) + ν‖c(z, s)‖_1 from the largest primal step with
//! the Armijo rule, where ν ≥ (∇φ_μᵀd + ½dᵀHd)/((1 − ρ)‖c‖_1)
//! (Nocedal–Wright 18.36) guarantees descent; in the adaptive strategy's
//! free mode a trial point that fails it passes if Ipopt's filter test
//! against the current iterate accepts it (the filter Ipopt resets with every
//! free-mode μ): Armijo on φ_μ alone for a step meeting the switching
//! condition at small θ = ‖c‖_1, else a decrease of θ or of φ_μ by 10⁻⁵θ.
//! The merit alone stalls where θ is at its round-off level (see
//! `FreeFilter`).
//!
//! # Predictor-corrector
//! With [`IpmOptions::corrector`] (Mehrotra's method as Ipopt's
//! `corrector_type affine`) the factorised system is first solved for the
//! affine-scaling step, every complementarity target m·d = 0. Its products
//! Δd_aff Δm_aff are the second-order terms the linearisation of m·d drops:
//! the corrected step solves the same system (the same factorisation, the
//! matrices do not depend on μ) for the targets m·d = μ − Δd_aff Δm_aff.
//! Linear in the targets, so only the right-hand side changes: h_k's
//! barrier part and ζ take μ − Δd_aff Δm_aff per bound, and the bound
//! multipliers' steps follow as Δm = (t − m·d − m Δd)/d with those targets t.
//! The merit keeps the scalar μ. The corrected step is taken if its
//! largest step lowers the average complementarity and passes the Armijo
//! test with the penalty it needs ([`IpmCorrector`] says what happens
//! otherwise); failing that, the plain step for μ follows.
//!
//! # Barrier update
//! Monotone (Fiacco–McCormick, Ipopt's default): μ ← max(tol/10,
//! min(κ_μ μ, μ^θ_μ)) while E_μ ≤ κ_ε μ. Adaptive (the default here, as
//! Ipopt's `mu_strategy adaptive` with `adaptive_mu_globalization
//! kkt-error`): in the free mode μ = σ·avg(Z·dist) with LOQO's centring
//! σ = 0.1·min(0.05(1 − ξ)/ξ, 2)³, ξ = min(Z·dist)/avg(Z·dist), kept in
//! [σ_min·avg, μ_max]; the free mode lasts while the KKT error
//! max(‖∇L‖_∞, ‖c‖_∞, ‖Z·dist‖_∞) falls below 0.9999 × the largest of the
//! last four accepted values, else the monotone rule takes over from
//! μ = κ·avg(Z·dist) (κ = [`IpmOptions::adaptive_mu_monotone_init_factor`],
//! 0.8 by default) until it does again.
//!
//! # Inexact Newton steps
//! Close to the solution some bound terms Σ = z/dist are huge, and the
//! recursion's round-off can leave a KKT residual far above that of a
//! sound solve (it can also report a wrong inertia that a larger δ_w does
//! not cure). Such a step (one that needed δ_w > 0 or whose residual is far
//! off) is solved again with the stiff terms (Σ above a threshold relative
//! to the stage's curvature) as regularised equality rows ([module
//! docs](super)), and kept unless it is worse. A step still inexact has
//! its multipliers λ, μ replaced at the new point by the least-squares estimate min_{λ,μ} ‖∇_z L‖ (the KKT system with
//! H = I, as Ipopt's multiplier initialisation), when that lowers the dual
//! infeasibility. A step from an acceptable iterate whose residual is far
//! off is kept only if it lowers E_0; otherwise the solve returns that
//! acceptable iterate.
//!
//! Termination: [`IpmStatus::Solved`] when E_0 ≤ tol and the unscaled
//! constraint violation, dual infeasibility and complementarity meet their
//! tolerances; [`IpmStatus::Acceptable`] after `acceptable_iter` consecutive
//! iterates meeting the acceptable levels, or at an acceptable iterate from
//! which no further step can be computed or accepted (Ipopt's stop at an
//! acceptable point); [`IpmStatus::Infeasible`] when the penalty ν needed for
//! descent exceeds `max_penalty` while the constraints are violated, or the
//! line search fails while they are; [`IpmStatus::Diverging`] when |z|
//! exceeds `diverging_iterates_tol`; [`IpmStatus::MaxWallTime`] once the
//! solve has run `max_wall_time` (one clock read per iteration).
//!
//! [`IpmSolution::timings`] splits the solve's wall time into callbacks,
//! Newton systems and line search.

// Index loops mirror the maths (stages, bounds, rows of several arrays).
#![allow(clippy::needless_range_loop)]

use std::fmt;
use std::time::Instant;

use nalgebra::{DMatrix, DVector};

use super::kkt::{KktFailure, KktPoint, KktVectors, RiccatiKkt, StageMatrices};
use super::problem::{
    DerivativesBatch, HessianBatch, StageBatch, StageDerivatives, StageDims, StageMultipliers,
    StageValues, ValuesBatch, derivatives_each, evaluate_each, hessian_each, validate,
};
use super::{RiccatiError, StagewiseProblem};

#[cfg(feature = "parallel")]
mod pipeline;

/// Options of [`IpmSolver`] (names and defaults follow Ipopt's).
#[derive(Debug, Clone, PartialEq)]
pub struct IpmOptions {
    /// Desired scaled optimality error (Ipopt `tol`).
    pub tol: f64,
    /// Unscaled constraint violation at convergence (`constr_viol_tol`).
    pub constr_viol_tol: f64,
    /// Unscaled dual infeasibility at convergence (`dual_inf_tol`).
    pub dual_inf_tol: f64,
    /// Unscaled complementarity at convergence (`compl_inf_tol`).
    pub compl_inf_tol: f64,
    /// Acceptable scaled optimality error (`acceptable_tol`).
    pub acceptable_tol: f64,
    /// Acceptable unscaled constraint violation (`acceptable_constr_viol_tol`).
    pub acceptable_constr_viol_tol: f64,
    /// Consecutive acceptable iterates that end the solve (`acceptable_iter`).
    pub acceptable_iter: usize,
    /// Maximum iterations (`max_iter`).
    pub max_iter: usize,
    /// Initial barrier parameter (`mu_init`).
    pub mu_init: f64,
    /// Minimum fraction-to-boundary parameter (`tau_min`).
    pub tau_min: f64,
    /// Bound push κ_1 and fraction κ_2 of the starting point (`bound_push`,
    /// `bound_frac`).
    pub bound_push: f64,
    /// See [`IpmOptions::bound_push`].
    pub bound_frac: f64,
    /// Every finite bound of z_k and of the inequalities is relaxed by this
    /// factor × max(1, |bound|), at most `constr_viol_tol` (Ipopt
    /// `bound_relax_factor`, default 1e-8 as Ipopt's), so the solution's z
    /// may pass a bound by that much; the optimum is then Ipopt's with its
    /// defaults. [`super::OcpStages::nlp_variables`] projects it back into
    /// the transcription's bounds, as Ipopt's `honor_original_bounds` does.
    /// 0 keeps the bounds as given; must be finite and ≥ 0.
    pub bound_relax_factor: f64,
    /// |z| beyond which the iterates are diverging (`diverging_iterates_tol`).
    pub diverging_iterates_tol: f64,
    /// ℓ1 penalty beyond which the problem is declared infeasible.
    pub max_penalty: f64,
    /// Barrier update (`mu_strategy`; default [`IpmMuStrategy::Adaptive`]).
    pub mu_strategy: IpmMuStrategy,
    /// Wall-time budget of one solve (`max_wall_time`), s, from
    /// [`IpmSolver::solve`]'s start; checked once per iteration after the
    /// convergence tests, so a solve that has spent it ends
    /// [`IpmStatus::MaxWallTime`] at its current iterate (default `None`: no
    /// budget).
    pub max_wall_time: Option<f64>,
    /// Corrector step (Ipopt `corrector_type`; default
    /// [`IpmCorrector::AffineBacktracking`]).
    pub corrector: IpmCorrector,
    /// No corrector in the monotone barrier mode (Ipopt
    /// `skip_corr_in_monotone_mode`; default `false`: the corrector runs in
    /// both modes).
    pub skip_corr_in_monotone_mode: bool,
    /// Factor of the average complementarity avg(Z·dist) that the adaptive
    /// strategy's monotone mode starts from when the free mode stops making
    /// progress (Ipopt `adaptive_mu_monotone_init_factor`; default 0.8).
    pub adaptive_mu_monotone_init_factor: f64,
    /// Hand all stages to the problem at once
    /// ([`StagewiseProblem::evaluate_all`], `derivatives_all`, `hessian_all`),
    /// which may evaluate them in parallel ([`super::OcpStages`] does when
    /// the solve runs on a worker of rayon's pool, with feature `parallel`,
    /// [`crate::ocp::OcpSettings::parallel_stages`]); `false`: one stage at a
    /// time through [`StagewiseProblem::evaluate`] and the other per-stage
    /// methods. Either way each stage's outputs are the same bit for bit
    /// (default `true`).
    pub parallel_stages: bool,
}

/// The corrector step (Ipopt's `corrector_type`): Mehrotra's
/// predictor-corrector. The affine-scaling step (μ = 0) from the iteration's
/// factorisation gives the second-order terms Δd_aff Δm_aff of every bound
/// (d the distance to the bound, m its multiplier), and the corrected step
/// solves the same system for the complementarity targets
/// m·d = μ − Δd_aff Δm_aff instead of μ: one more solve per iteration, no
/// more factorisations. Skipped on an iterate whose factorisation needed
/// δ_w > 0 (negative curvature makes the affine step unreliable; Ipopt's
/// `skip_corr_if_neg_curv`), and in the monotone mode with
/// [`IpmOptions::skip_corr_in_monotone_mode`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum IpmCorrector {
    /// Only the Newton step for the current μ.
    None,
    /// Ipopt's `corrector_type affine`: the corrected step is taken at its
    /// fraction-to-boundary step if that lowers the average complementarity
    /// and passes the merit's Armijo test; otherwise the plain step for μ
    /// is solved (a third solve) and backtracked.
    Affine,
    /// As [`IpmCorrector::Affine`], but a corrected step whose first trial
    /// fails is backtracked along itself; the plain step is solved only if
    /// that line search fails too.
    AffineBacktracking,
}

/// How the barrier parameter μ is updated (Ipopt's `mu_strategy`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum IpmMuStrategy {
    /// Fiacco–McCormick: μ ← max(tol/10, min(κ_μ μ, μ^θ_μ)) once the
    /// barrier problem is solved to E_μ ≤ κ_ε μ (κ_μ = 0.2, θ_μ = 1.5,
    /// κ_ε = 10).
    Monotone,
    /// A new μ every iteration, σ times the average complementarity
    /// (LOQO's centring rule), globalised by the KKT error as Ipopt's
    /// `adaptive_mu_globalization kkt-error`: whenever the KKT error fails
    /// to fall below 0.9999 × the largest of the last four accepted ones, the
    /// monotone update takes over from
    /// [`IpmOptions::adaptive_mu_monotone_init_factor`] × the average
    /// complementarity until it does.
    Adaptive,
}

impl Default for IpmOptions {
    fn default() -> Self {
        Self {
            tol: 1e-8,
            constr_viol_tol: 1e-4,
            dual_inf_tol: 1.0,
            compl_inf_tol: 1e-4,
            acceptable_tol: 1e-6,
            acceptable_constr_viol_tol: 1e-2,
            acceptable_iter: 15,
            max_iter: 3000,
            mu_init: 0.1,
            tau_min: 0.99,
            bound_push: 1e-2,
            bound_frac: 1e-2,
            bound_relax_factor: 1e-8,
            diverging_iterates_tol: 1e20,
            max_penalty: 1e12,
            mu_strategy: IpmMuStrategy::Adaptive,
            max_wall_time: None,
            corrector: IpmCorrector::AffineBacktracking,
            skip_corr_in_monotone_mode: false,
            adaptive_mu_monotone_init_factor: 0.8,
            parallel_stages: true,
        }
    }
}

/// How a solve ended (the meaning of Ipopt's return status of the same name).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum IpmStatus {
    /// The optimality error met `tol` (Ipopt `Solve_Succeeded`).
    Solved,
    /// `acceptable_iter` consecutive iterates met the acceptable levels
    /// (`Solved_To_Acceptable_Level`).
    Acceptable,
    /// `max_iter` reached (`Maximum_Iterations_Exceeded`).
    MaxIterations,
    /// `max_wall_time` spent (`Maximum_WallTime_Exceeded`).
    MaxWallTime,
    /// The constraints cannot be met (`Infeasible_Problem_Detected`).
    Infeasible,
    /// The iterates grew beyond `diverging_iterates_tol`, e.g. an unbounded
    /// objective (`Diverging_Iterates`).
    Diverging,
    /// No acceptable step along the Newton direction on a feasible iterate
    /// (`Search_Direction_Becomes_Too_Small`).
    LineSearchFailed,
    /// A callback failed or returned NaN/∞ at the current iterate
    /// (`Invalid_Number_Detected`).
    EvaluationFailed,
    /// No regularisation δ_w ≤ 1e40 gave the inertia of a minimum
    /// (`Error_In_Step_Computation`).
    RegularisationFailed,
    /// Equality rows reach the fixed x_0: dependent or uncontrollable
    /// constraints (`Not_Enough_Degrees_Of_Freedom`).
    DependentConstraints,
}

impl IpmStatus {
    /// Solved or acceptable.
    pub fn is_success(self) -> bool {
        matches!(self, Self::Solved | Self::Acceptable)
    }
}

impl fmt::Display for IpmStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self, f)
    }
}

/// The last iterate of a solve.
#[derive(Debug, Clone)]
pub struct IpmSolution {
    /// How the solve ended.
    pub status: IpmStatus,
    /// Iterations performed.
    pub iterations: usize,
    /// Σ ℓ_k at the last iterate.
    pub objective: f64,
    /// Unscaled max constraint violation.
    pub constraint_violation: f64,
    /// Unscaled max dual infeasibility.
    pub dual_infeasibility: f64,
    /// Unscaled max complementarity.
    pub complementarity: f64,
    /// Final barrier parameter.
    pub mu: f64,
    /// Iterations whose KKT matrix needed a regularisation δ_w > 0 (wrong
    /// inertia: negative curvature on the constraints' null space).
    pub regularised_iterations: usize,
    /// z_k = (x_k, u_k), k = 0..=N.
    pub z: Vec<DVector<f64>>,
    /// λ_k: λ_0 of x_0 = x̄_0, λ_{k+1} of F_k − x_{k+1} = 0.
    pub lambda: Vec<DVector<f64>>,
    /// μ_k of c_k = 0.
    pub mu_eq: Vec<DVector<f64>>,
    /// y_k of the inequality rows (positive when the upper bound is active).
    pub y: Vec<DVector<f64>>,
    /// Multipliers of the lower bounds of z_k (≥ 0; 0 where the bound is
    /// infinite), entering ∇_z L with a minus sign.
    pub bound_lower: Vec<DVector<f64>>,
    /// Multipliers of the upper bounds of z_k (≥ 0; 0 where the bound is
    /// infinite), entering ∇_z L with a plus sign.
    pub bound_upper: Vec<DVector<f64>>,
    /// Where the solve's time went (not compared by `==`: two solves with
    /// the same iterates are equal whatever their timings).
    pub timings: IpmTimings,
    /// How often the solve called each kind of callback and factorised
    /// (not compared by `==`, as `timings`).
    pub counts: IpmCounts,
}

impl PartialEq for IpmSolution {
    fn eq(&self, other: &Self) -> bool {
        self.status == other.status
            && self.iterations == other.iterations
            && self.objective == other.objective
            && self.constraint_violation == other.constraint_violation
            && self.dual_infeasibility == other.dual_infeasibility
            && self.complementarity == other.complementarity
            && self.mu == other.mu
            && self.regularised_iterations == other.regularised_iterations
            && self.z == other.z
            && self.lambda == other.lambda
            && self.mu_eq == other.mu_eq
            && self.y == other.y
            && self.bound_lower == other.bound_lower
            && self.bound_upper == other.bound_upper
    }
}

/// Wall-clock split of a solve, s. The three parts are disjoint, so their
/// sum is at most `total`; the rest is the barrier update, the optimality
/// errors and the bookkeeping.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct IpmTimings {
    /// The whole solve, from [`IpmSolver::solve`]'s start until the last
    /// iterate is known (building the returned [`IpmSolution`] excluded), s.
    pub total: f64,
    /// The problem's callbacks (values, first derivatives, Hessian),
    /// wherever they are called (the line search's trial points included),
    /// and the first factorisation where it overlaps the Hessians (see the
    /// [module docs](super)), s.
    pub evaluation: f64,
    /// Forming, factorising and solving the Newton system: the Riccati
    /// recursion with inertia correction and iterative refinement, s.
    pub kkt: f64,
    /// The line search besides its callbacks: step recovery,
    /// fraction-to-boundary, trial points and merit values, s.
    pub line_search: f64,
}

/// Work counts of a solve: passes over all stages of each callback kind
/// (one pass = one call per stage) and of the KKT factorisation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct IpmCounts {
    /// [`StagewiseProblem::evaluate`] passes: the start and every trial
    /// point of the line search (an accepted trial point's values are kept).
    pub values: usize,
    /// [`StagewiseProblem::derivatives`] passes: once per accepted iterate.
    pub derivatives: usize,
    /// [`StagewiseProblem::hessian`] passes: once per Newton step (not at
    /// the final iterate).
    pub hessians: usize,
    /// Riccati factorisations (the inertia correction's retries and the
    /// least-squares multiplier systems included).
    pub factorisations: usize,
    /// KKT solves (right-hand sides, each with its iterative refinement):
    /// one per factorisation, plus the corrector's and, where the corrected
    /// step is not taken, the plain step's.
    pub solves: usize,
    /// Iterations that took the corrected step ([`IpmCorrector`]).
    pub corrected_steps: usize,
}

/// Per-stage state of the interior point.
#[derive(Debug, Clone)]
struct Stage {
    d: StageDims,
    lo: DVector<f64>,
    hi: DVector<f64>,
    glo: DVector<f64>,
    ghi: DVector<f64>,
    z: DVector<f64>,
    s: DVector<f64>,
    zl: DVector<f64>,
    zu: DVector<f64>,
    sl: DVector<f64>,
    su: DVector<f64>,
    y: DVector<f64>,
    mu: DVector<f64>,
    lam: DVector<f64>,
    /// λ_{k+1} (empty at k = N), copied for the Hessian so that each stage's
    /// callback buffers lie in its own [`Stage`] (see [`Slots`]).
    lam_next: DVector<f64>,
    cost: f64,
    next: DVector<f64>,
    g: DVector<f64>,
    c: DVector<f64>,
    zt: DVector<f64>,
    st: DVector<f64>,
    cost_t: f64,
    next_t: DVector<f64>,
    g_t: DVector<f64>,
    c_t: DVector<f64>,
    grad: DVector<f64>,
    jg: DMatrix<f64>,
    /// ∂c_k/∂z_k (ne × nz).
    jc: DMatrix<f64>,
    hess: DMatrix<f64>,
    /// ∇φ_μ in z, Σ_z, Σ_s, ζ = ∇_s barrier (all at the merit's μ).
    bgrad: DVector<f64>,
    sig_z: DVector<f64>,
    sig_s: DVector<f64>,
    zeta: DVector<f64>,
    /// ζ at the Newton system's complementarity targets, and
    /// Σ_s r_g + ζ_t.
    zeta_t: DVector<f64>,
    ws: DVector<f64>,
    /// Δd Δm of the affine-scaling step per bound (lower and upper bounds
    /// of z, then of the slacks): the corrector's second-order terms.
    cl: DVector<f64>,
    cu: DVector<f64>,
    csl: DVector<f64>,
    csu: DVector<f64>,
    /// The step of the last right-hand side solved.
    step: Step,
    tmp: DVector<f64>,
    /// λ_k, μ_k before a least-squares multiplier estimate (to restore them).
    lam_keep: DVector<f64>,
    mu_keep: DVector<f64>,
    /// The multipliers before an unreliable step (see `IpmSolver::run`).
    snap_lam: DVector<f64>,
    snap_mu: DVector<f64>,
    snap_y: DVector<f64>,
    snap_zl: DVector<f64>,
    snap_zu: DVector<f64>,
    snap_sl: DVector<f64>,
    snap_su: DVector<f64>,
}

/// One stage's part of a primal-dual step: dz, ds = G dz + g − s, the bound
/// multipliers' steps and the new inequality multipliers y⁺.
#[derive(Debug, Clone)]
struct Step {
    dz: DVector<f64>,
    ds: DVector<f64>,
    dzl: DVector<f64>,
    dzu: DVector<f64>,
    dsl: DVector<f64>,
    dsu: DVector<f64>,
    y: DVector<f64>,
}

impl Step {
    fn zeros(nz: usize, ng: usize) -> Self {
        let v = |len: usize| DVector::zeros(len);
        Self {
            dz: v(nz),
            ds: v(ng),
            dzl: v(nz),
            dzu: v(nz),
            dsl: v(ng),
            dsu: v(ng),
            y: v(ng),
        }
    }
}

/// The complementarity targets of a Newton system: m·d = μ for every bound
/// (`Mu`), or m·d = μ − Δd Δm with the affine-scaling step's products
/// (`Corrected`, Mehrotra's corrector).
#[derive(Debug, Clone, Copy)]
enum Centre {
    Mu(f64),
    Corrected(f64),
}

impl Centre {
    fn mu(self) -> f64 {
        match self {
            Self::Mu(mu) | Self::Corrected(mu) => mu,
        }
    }
}

/// Ipopt's filter acceptance test (Wächter & Biegler 2006, with Ipopt's
/// constants) against the current iterate alone: the filter as Ipopt holds
/// it in the adaptive strategy's free mode, where every new μ resets it.
/// With θ_0 ≤ θ_min and the switching condition α(−∇φ_μᵀd)^2.3 > θ_0^1.1 (a
/// descent direction whose predicted decrease outweighs the infeasibility)
/// the trial point must pass Armijo's test on φ_μ alone; otherwise it must
/// lower θ or φ_μ by the margins θ_t ≤ (1 − 10⁻⁵)θ_0 or φ_t ≤ φ_0 − 10⁻⁵θ_0,
/// keep θ_t ≤ θ_max and raise φ_μ by fewer than 5 orders of magnitude.
///
/// The ℓ1 merit alone stalls where θ is at its round-off level and the step
/// raises φ_μ (∇φ_μᵀd > 0, the λᵀc term of a round-off c): the penalty ν
/// that makes it a descent direction weighs θ's noise as heavily as φ_μ's
/// change, the backtracking cuts α to a tiny fraction while the bound
/// multipliers take their full dual step, and that mismatch ruins the dual
/// feasibility the iterate had. The filter takes such a step for its
/// (round-off) decrease of θ, as Ipopt does; the KKT-error test of the free
/// mode is the globalisation there, and the monotone mode keeps the merit
/// alone.
#[derive(Debug, Clone, Copy)]
struct FreeFilter {
    /// 10⁻⁴ max(1, θ) at the starting point (Ipopt `theta_min_fact`).
    theta_min: f64,
    /// 10⁴ max(1, θ) at the starting point (Ipopt `theta_max_fact`).
    theta_max: f64,
}

impl FreeFilter {
    /// Whether the trial point (φ_t, θ_t) at step α passes, from φ_0, θ_0 and
    /// ∇φ_μᵀd at the current point.
    fn accepts(
        self,
        alpha: f64,
        (phi0, theta0, slope): (f64, f64, f64),
        (phi, theta): (f64, f64),
    ) -> bool {
        // Ipopt's comparisons allow 10 ε |φ_0| of round-off.
        let tol = 10.0 * f64::EPSILON * phi0.abs();
        let switching = slope < 0.0 && alpha * (-slope).powf(2.3) > theta0.powf(1.1);
        if theta0 <= self.theta_min && switching {
            return phi - phi0 <= 1e-4 * alpha * slope + tol;
        }
        // Ipopt's obj_max_inc: φ_μ may not grow by 5 orders of magnitude.
        if phi > phi0 {
            let base = if phi0.abs() > 10.0 {
                phi0.abs().log10()
            } else {
                1.0
            };
            if (phi - phi0).log10() > 5.0 + base {
                return false;
            }
        }
        theta <= self.theta_max
            && (theta - (1.0 - 1e-5) * theta0 <= 10.0 * f64::EPSILON * theta0
                || phi - phi0 <= -1e-5 * theta0 + tol)
    }
}

/// Σ of a barrier term, relative to its stage's curvature scale
/// max(1, max |∇²L_ii|), above which the term enters the Newton system as a
/// regularised equality row rather than as Σ in the Hessian: the recursion
/// would carry such a Σ (times the gains of the terminal rows) into P and
/// lose the moderate curvatures to round-off.
const STIFF_SIGMA: f64 = 1e6;

/// The KKT solve's pivot deferral ([`RiccatiKkt::deferral`]): by default,
/// and with stiff rows, whose unit rows met through the dynamics give
/// pivots of order h or h² that are better eliminated than deferred.
const DEFERRAL: f64 = 1e-3;
const STIFF_DEFERRAL: f64 = 1e-4;

/// The refinement stop of the predictor (affine-scaling) solve
/// ([`RiccatiKkt::solve_within`]): its solution only sets the complementarity
/// prediction and the corrector's second-order term, for which a backward
/// error of 1e-13 serves as well as round-off. Its scaled residual must also
/// be at most [`INEXACT_RESIDUAL`], so that stopping early never turns the
/// retry test of [`IpmSolver::newton`] on.
const PREDICTOR_BACKWARD_ERROR: f64 = 1e-13;

/// Scaled KKT residual (of [`RiccatiKkt::solve`]) above which a Newton step
/// counts as inexact: far above the round-off of a well-conditioned solve.
const INEXACT_RESIDUAL: f64 = 1e-9;

/// Scaled KKT residual above which a Newton step is not trusted to improve
/// an acceptable iterate: round-off in the recursion on a badly conditioned
/// system (very large Σ as μ → 0), orders of magnitude above a sound solve's.
const UNRELIABLE_RESIDUAL: f64 = 1e-6;

/// Adaptive barrier, globalised by the KKT error (Ipopt's `mu_strategy
/// adaptive` with `adaptive_mu_globalization kkt-error`): a free-mode μ
/// stands while the KKT error falls below `KKT_RED` × the largest of the
/// last `KKT_REFS` accepted errors; otherwise the monotone update takes
/// over from [`IpmOptions::adaptive_mu_monotone_init_factor`] × the average
/// complementarity.
const KKT_REFS: usize = 4;
const KKT_RED: f64 = 0.9999;
/// Smallest centring factor σ of the free mode: at most a factor 1000 off
/// the average complementarity per iteration (LOQO's rule alone can drop μ
/// to its floor while the iterate is far from optimal, where the Newton
/// systems become too badly conditioned for the recursion).
const SIGMA_MIN: f64 = 1e-3;

impl Stage {
    /// z_k, the multipliers that weight its Lagrangian terms (objective
    /// factor 1, λ_{k+1} from [`IpmSolver::prepare_hessians`]) and the buffer
    /// for its Hessian.
    fn hessian_inputs(&mut self) -> (&[f64], StageMultipliers<'_>, &mut DMatrix<f64>) {
        let m = StageMultipliers {
            objective: 1.0,
            dynamics: self.lam_next.as_slice(),
            ineq: self.y.as_slice(),
            eq: self.mu.as_slice(),
        };
        (self.z.as_slice(), m, &mut self.hess)
    }

    /// Exchange the point and its values with the trial point's.
    fn swap_trial(&mut self) {
        std::mem::swap(&mut self.z, &mut self.zt);
        std::mem::swap(&mut self.s, &mut self.st);
        std::mem::swap(&mut self.next, &mut self.next_t);
        std::mem::swap(&mut self.g, &mut self.g_t);
        std::mem::swap(&mut self.c, &mut self.c_t);
        std::mem::swap(&mut self.cost, &mut self.cost_t);
    }

    /// Each multiplier vector beside its snapshot.
    fn multipliers_and_snapshot(&mut self) -> [(&mut DVector<f64>, &mut DVector<f64>); 7] {
        [
            (&mut self.lam, &mut self.snap_lam),
            (&mut self.mu, &mut self.snap_mu),
            (&mut self.y, &mut self.snap_y),
            (&mut self.zl, &mut self.snap_zl),
            (&mut self.zu, &mut self.snap_zu),
            (&mut self.sl, &mut self.snap_sl),
            (&mut self.su, &mut self.snap_su),
        ]
    }

    /// Call `f(multiplier, distance)` for every finite bound of z (from
    /// component `first` on) and of the slacks.
    fn complementarity_pairs(&self, first: usize, f: &mut impl FnMut(f64, f64)) {
        let mut block =
            |first: usize, v: &[f64], (lo, hi): (&[f64], &[f64]), (ml, mh): (&[f64], &[f64])| {
                for i in first..v.len() {
                    if finite(lo[i]) {
                        f(ml[i], v[i] - lo[i]);
                    }
                    if finite(hi[i]) {
                        f(mh[i], hi[i] - v[i]);
                    }
                }
            };
        block(
            first,
            self.z.as_slice(),
            (self.lo.as_slice(), self.hi.as_slice()),
            (self.zl.as_slice(), self.zu.as_slice()),
        );
        block(
            0,
            self.s.as_slice(),
            (self.glo.as_slice(), self.ghi.as_slice()),
            (self.sl.as_slice(), self.su.as_slice()),
        );
    }
}

fn finite(v: f64) -> bool {
    v.is_finite()
}

/// Whether every entry of `v` is finite: the sum of v_i·0 is NaN exactly
/// when some v_i is NaN or ±∞, and summed in four lanes without branches
/// it vectorises (the callbacks' outputs are checked on every pass).
fn all_finite(v: &[f64]) -> bool {
    let mut lanes = [0.0f64; 4];
    let chunks = v.chunks_exact(4);
    let mut tail = 0.0;
    for x in chunks.remainder() {
        tail += x * 0.0;
    }
    for c in chunks {
        for (l, x) in lanes.iter_mut().zip(c) {
            *l += x * 0.0;
        }
    }
    lanes.iter().sum::<f64>() + tail == 0.0
}

/// The stages' callback buffers as one batch for the problem's batch
/// methods: stage k's point and outputs in `st[k]`, its A_k B_k in
/// `qm[k].dynamics`; `trial` picks the trial point's values.
struct Slots<'a> {
    st: &'a mut [Stage],
    qm: &'a mut [StageMatrices],
    first: usize,
    trial: bool,
}

impl<'a> Slots<'a> {
    fn new(st: &'a mut [Stage], qm: &'a mut [StageMatrices], trial: bool) -> Self {
        Self {
            st,
            qm,
            first: 0,
            trial,
        }
    }
}

impl StageBatch for Slots<'_> {
    fn len(&self) -> usize {
        self.st.len()
    }

    fn first(&self) -> usize {
        self.first
    }

    fn split_at(self, at: usize) -> (Self, Self) {
        let (st_a, st_b) = self.st.split_at_mut(at);
        let (qm_a, qm_b) = self.qm.split_at_mut(at);
        let trial = self.trial;
        let a = Slots {
            st: st_a,
            qm: qm_a,
            first: self.first,
            trial,
        };
        let b = Slots {
            st: st_b,
            qm: qm_b,
            first: self.first + at,
            trial,
        };
        (a, b)
    }
}

impl ValuesBatch for Slots<'_> {
    fn values(&mut self, i: usize) -> (&[f64], StageValues<'_>) {
        let s = &mut self.st[i];
        let (z, cost, next, g, c) = if self.trial {
            (&s.zt, &mut s.cost_t, &mut s.next_t, &mut s.g_t, &mut s.c_t)
        } else {
            (&s.z, &mut s.cost, &mut s.next, &mut s.g, &mut s.c)
        };
        let out = StageValues {
            cost,
            next: next.as_mut_slice(),
            ineq: g.as_mut_slice(),
            eq: c.as_mut_slice(),
        };
        (z.as_slice(), out)
    }
}

impl DerivativesBatch for Slots<'_> {
    fn derivatives(&mut self, i: usize) -> (&[f64], StageDerivatives<'_>) {
        let (s, q) = (&mut self.st[i], &mut self.qm[i]);
        let out = StageDerivatives {
            grad: s.grad.as_mut_slice(),
            dynamics: &mut q.dynamics,
            ineq: &mut s.jg,
            eq: &mut s.jc,
        };
        (s.z.as_slice(), out)
    }
}

impl HessianBatch for Slots<'_> {
    fn hessian(&mut self, i: usize) -> (&[f64], StageMultipliers<'_>, &mut DMatrix<f64>) {
        self.st[i].hessian_inputs()
    }
}

/// A stagewise interior-point solver; all its memory is allocated by
/// [`IpmSolver::new`] for one problem's sizes.
#[derive(Debug, Clone)]
pub struct IpmSolver {
    options: IpmOptions,
    dims: Vec<StageDims>,
    st: Vec<Stage>,
    qm: Vec<StageMatrices>,
    qv: KktVectors,
    sol: KktPoint,
    kkt: RiccatiKkt,
    regularised: usize,
    /// Ipopt's filter test against the current iterate, which the line
    /// search also accepts in the free barrier mode (see [`FreeFilter`]).
    filter: Option<FreeFilter>,
    times: IpmTimings,
    counts: IpmCounts,
    /// Where [`IpmSolver::hessians_pipelined`] hands the finished stages'
    /// matrices from one thread to the other.
    #[cfg(feature = "parallel")]
    handoff: pipeline::Handoff,
}

impl IpmSolver {
    /// Validate `problem` ([`validate`]) and allocate the workspace.
    ///
    /// # Errors
    /// [`RiccatiError::InvalidProblem`] as [`validate`].
    pub fn new(problem: &impl StagewiseProblem, options: IpmOptions) -> Result<Self, RiccatiError> {
        let dims = validate(problem)?;
        let n = dims.len() - 1;
        let v = |len: usize| DVector::zeros(len);
        let st = (0..=n)
            .map(|k| {
                let d = dims[k];
                let nxn = if k < n { dims[k + 1].nx } else { 0 };
                let (nz, ng, ne) = (d.nz(), d.ng, d.ne);
                Stage {
                    d,
                    lo: v(nz),
                    hi: v(nz),
                    glo: v(ng),
                    ghi: v(ng),
                    z: v(nz),
                    s: v(ng),
                    zl: v(nz),
                    zu: v(nz),
                    sl: v(ng),
                    su: v(ng),
                    y: v(ng),
                    mu: v(ne),
                    lam: v(d.nx),
                    lam_next: v(nxn),
                    cost: 0.0,
                    next: v(nxn),
                    g: v(ng),
                    c: v(ne),
                    zt: v(nz),
                    st: v(ng),
                    cost_t: 0.0,
                    next_t: v(nxn),
                    g_t: v(ng),
                    c_t: v(ne),
                    grad: v(nz),
                    jg: DMatrix::zeros(ng, nz),
                    jc: DMatrix::zeros(ne, nz),
                    hess: DMatrix::zeros(nz, nz),
                    bgrad: v(nz),
                    sig_z: v(nz),
                    sig_s: v(ng),
                    zeta: v(ng),
                    zeta_t: v(ng),
                    ws: v(ng),
                    cl: v(nz),
                    cu: v(nz),
                    csl: v(ng),
                    csu: v(ng),
                    step: Step::zeros(nz, ng),
                    tmp: v(nz),
                    lam_keep: v(d.nx),
                    mu_keep: v(ne),
                    snap_lam: v(d.nx),
                    snap_mu: v(ne),
                    snap_y: v(ng),
                    snap_zl: v(nz),
                    snap_zu: v(nz),
                    snap_sl: v(ng),
                    snap_su: v(ng),
                }
            })
            .collect();
        // The QP's equality rows: c_k, then one row per inequality and per
        // component of z_k for the stiff barrier terms (see `assemble`).
        let qdims: Vec<StageDims> = dims
            .iter()
            .map(|d| StageDims {
                ne: d.ne + d.ng + d.nz(),
                ..*d
            })
            .collect();
        let qm = (0..=n)
            .map(|k| {
                let d = &dims[k];
                let mut m = StageMatrices::zeros(&qdims[k], if k < n { dims[k + 1].nx } else { 0 });
                for i in 0..d.nz() {
                    m.eq[(d.ne + d.ng + i, i)] = 1.0;
                }
                m.eq_reg.fill(f64::INFINITY);
                m
            })
            .collect();
        Ok(Self {
            options,
            qv: KktVectors::zeros(&qdims),
            sol: KktPoint::zeros(&qdims),
            kkt: RiccatiKkt::new(&qdims),
            regularised: 0,
            filter: None,
            times: IpmTimings::default(),
            counts: IpmCounts::default(),
            #[cfg(feature = "parallel")]
            handoff: pipeline::Handoff::new(n + 1),
            dims,
            st,
            qm,
        })
    }

    /// The options.
    pub fn options(&self) -> &IpmOptions {
        &self.options
    }

    /// Solve `problem` from its initial guess.
    ///
    /// # Errors
    /// [`RiccatiError::InvalidProblem`] when the problem's sizes differ from
    /// those [`IpmSolver::new`] was built for. A solve that stops without
    /// converging is not an error: see [`IpmSolution::status`].
    pub fn solve(
        &mut self,
        problem: &mut impl StagewiseProblem,
    ) -> Result<IpmSolution, RiccatiError> {
        let n = self.dims.len() - 1;
        if problem.num_intervals() != n || (0..=n).any(|k| problem.dims(k) != self.dims[k]) {
            return Err(RiccatiError::InvalidProblem(
                "the problem's stage sizes differ from those the solver was built for; \
                 build a new IpmSolver for it"
                    .into(),
            ));
        }
        let start = Instant::now();
        let (status, iterations, mu) = self.run(problem, start);
        let total = start.elapsed().as_secs_f64();
        Ok(self.solution(status, iterations, mu, total))
    }

    fn initialise(&mut self, problem: &mut impl StagewiseProblem) -> bool {
        let (k1, k2) = (self.options.bound_push, self.options.bound_frac);
        let n = self.dims.len() - 1;
        for k in 0..=n {
            let s = &mut self.st[k];
            problem.bounds(k, s.lo.as_mut_slice(), s.hi.as_mut_slice());
            problem.ineq_bounds(k, s.glo.as_mut_slice(), s.ghi.as_mut_slice());
            problem.initial_guess(k, s.z.as_mut_slice());
            if k == 0 {
                let nx = s.d.nx;
                problem.initial_state(&mut s.z.as_mut_slice()[..nx]);
                for i in 0..nx {
                    s.lo[i] = f64::NEG_INFINITY;
                    s.hi[i] = f64::INFINITY;
                }
            }
            let relax = self.options.bound_relax_factor;
            if relax > 0.0 {
                // Ipopt's relaxation (OrigIpoptNLP::relax_bounds), before the push.
                let cap = self.options.constr_viol_tol;
                let by = |b: f64| (relax * b.abs().max(1.0)).min(cap);
                for (lo, hi) in [(&mut s.lo, &mut s.hi), (&mut s.glo, &mut s.ghi)] {
                    for (l, h) in lo.iter_mut().zip(hi.iter_mut()) {
                        if finite(*l) {
                            *l -= by(*l);
                        }
                        if finite(*h) {
                            *h += by(*h);
                        }
                    }
                }
            }
            for i in 0..s.d.nz() {
                s.z[i] = push(s.z[i], s.lo[i], s.hi[i], k1, k2);
                s.zl[i] = if finite(s.lo[i]) { 1.0 } else { 0.0 };
                s.zu[i] = if finite(s.hi[i]) { 1.0 } else { 0.0 };
            }
            s.y.fill(0.0);
            s.mu.fill(0.0);
            s.lam.fill(0.0);
        }
        if !self.evaluate(problem, false) {
            return false;
        }
        for s in &mut self.st {
            for i in 0..s.d.ng {
                s.s[i] = push(s.g[i], s.glo[i], s.ghi[i], k1, k2);
                s.sl[i] = if finite(s.glo[i]) { 1.0 } else { 0.0 };
                s.su[i] = if finite(s.ghi[i]) { 1.0 } else { 0.0 };
            }
        }
        true
    }

    /// Values of every stage at z (or at the trial point zt).
    fn evaluate(&mut self, problem: &mut impl StagewiseProblem, trial: bool) -> bool {
        self.counts.values += 1;
        let slots = Slots::new(&mut self.st, &mut self.qm, trial);
        let ok = if self.options.parallel_stages {
            problem.evaluate_all(slots)
        } else {
            evaluate_each(problem, slots)
        };
        ok && self.st.iter().all(|s| {
            let (cost, next, g, c) = if trial {
                (s.cost_t, &s.next_t, &s.g_t, &s.c_t)
            } else {
                (s.cost, &s.next, &s.g, &s.c)
            };
            cost.is_finite()
                && all_finite(next.as_slice())
                && all_finite(g.as_slice())
                && all_finite(c.as_slice())
        })
    }

    /// First derivatives at the current point (the Hessian follows in
    /// [`IpmSolver::hessians`] once the iterate is known not to be final).
    fn derivatives(&mut self, problem: &mut impl StagewiseProblem) -> bool {
        self.counts.derivatives += 1;
        let slots = Slots::new(&mut self.st, &mut self.qm, false);
        let ok = if self.options.parallel_stages {
            problem.derivatives_all(slots)
        } else {
            derivatives_each(problem, slots)
        };
        let finite = self.st.iter().zip(&self.qm).all(|(s, q)| {
            all_finite(s.grad.as_slice())
                && all_finite(q.dynamics.as_slice())
                && all_finite(s.jc.as_slice())
                && all_finite(s.jg.as_slice())
        });
        ok && finite
    }

    /// Count a Hessian evaluation and give each stage k < N its λ_{k+1}
    /// (the multipliers of F_k, held by stage k + 1).
    fn prepare_hessians(&mut self) {
        self.counts.hessians += 1;
        let n = self.dims.len() - 1;
        for k in 0..n {
            let (head, tail) = self.st.split_at_mut(k + 1);
            head[k].lam_next.copy_from(&tail[0].lam);
        }
    }

    /// The Lagrangian's Hessian at the current point and multipliers (the
    /// first derivatives there are already known).
    fn hessians(&mut self, problem: &mut impl StagewiseProblem) -> bool {
        self.prepare_hessians();
        let slots = Slots::new(&mut self.st, &mut self.qm, false);
        let ok = if self.options.parallel_stages {
            problem.hessian_all(slots)
        } else {
            hessian_each(problem, slots)
        };
        ok && self.st.iter().all(|s| all_finite(s.hess.as_slice()))
    }

    /// Without feature `parallel` there is no overlap
    /// (`pipeline::hessians_pipelined` with it).
    #[cfg(not(feature = "parallel"))]
    fn hessians_pipelined(
        &mut self,
        _problem: &mut impl StagewiseProblem,
    ) -> Option<(bool, Option<Result<(), KktFailure>>)> {
        None
    }

    /// (unscaled dual infeasibility, constraint violation, complementarity,
    /// complementarity − μ, s_d, s_c).
    fn errors(&mut self, mu: f64) -> [f64; 6] {
        let n = self.dims.len() - 1;
        let (mut dual, mut primal, mut compl, mut compl_mu) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut sum_mult, mut sum_z, mut count, mut count_z) = (0.0, 0.0, 0usize, 0usize);
        for k in 0..=n {
            let (head, tail) = self.st.split_at_mut(k + 1);
            let s = &mut head[k];
            let q = &self.qm[k];
            let nx = s.d.nx;
            let parts = s.grad.iter().zip(s.zl.iter().zip(s.zu.iter()));
            for (r, (g, (zl, zu))) in s.tmp.as_mut_slice().iter_mut().zip(parts) {
                *r = g - zl + zu;
            }
            s.tmp.gemv_tr(1.0, &s.jg, &s.y, 1.0);
            s.tmp.gemv_tr(1.0, &s.jc, &s.mu, 1.0);
            if let Some(t) = tail.first() {
                s.tmp.gemv_tr(1.0, &q.dynamics, &t.lam, 1.0);
                for i in 0..t.d.nx {
                    primal = primal.max((s.next[i] - t.z[i]).abs());
                }
            }
            let first = if k == 0 { nx } else { 0 };
            let tmp = s.tmp.as_mut_slice();
            for (r, l) in tmp.iter_mut().zip(s.lam.iter()) {
                *r -= l;
            }
            dual = tmp[first..].iter().fold(dual, |d, r| d.max(r.abs()));
            let (y, sl, su) = (s.y.as_slice(), s.sl.as_slice(), s.su.as_slice());
            let (g, sv) = (s.g.as_slice(), s.s.as_slice());
            for i in 0..s.d.ng {
                dual = dual.max((y[i] + sl[i] - su[i]).abs());
                primal = primal.max((g[i] - sv[i]).abs());
            }
            primal = s.c.iter().fold(primal, |p, c| p.max(c.abs()));
            let mut comp = |m: f64, dist: f64| {
                compl = compl.max((m * dist).abs());
                compl_mu = compl_mu.max((m * dist - mu).abs());
            };
            s.complementarity_pairs(first, &mut comp);
            let l1 = |v: &DVector<f64>| v.as_slice().iter().fold(0.0, |a, x| a + x.abs());
            let bm = l1(&s.zl) + l1(&s.zu) + l1(&s.sl) + l1(&s.su);
            sum_z += bm;
            sum_mult += bm + l1(&s.y) + l1(&s.mu) + l1(&s.lam);
            count += s.d.nz() + s.d.ng * 2 + s.d.ne + nx;
            count_z += s.d.nz() + s.d.ng;
        }
        let s_max = 100.0;
        let s_d = (sum_mult / count.max(1) as f64).max(s_max) / s_max;
        let s_c = (sum_z / count_z.max(1) as f64).max(s_max) / s_max;
        [dual, primal, compl, compl_mu, s_d, s_c]
    }

    /// Average and smallest complementarity product over every finite bound
    /// (of z and of the slacks; x_0 excluded).
    fn complementarity_spread(&self) -> (f64, f64) {
        let (mut sum, mut min, mut count) = (0.0, f64::INFINITY, 0usize);
        let mut add = |m: f64, d: f64| {
            let p = m * d;
            sum += p;
            min = min.min(p);
            count += 1;
        };
        for (k, s) in self.st.iter().enumerate() {
            s.complementarity_pairs(if k == 0 { s.d.nx } else { 0 }, &mut add);
        }
        if count == 0 {
            (0.0, 0.0)
        } else {
            (sum / count as f64, min)
        }
    }

    /// φ_μ and ‖c‖_1 at the current (or trial) point.
    fn merit(&self, mu: f64, trial: bool) -> (f64, f64) {
        let n = self.dims.len() - 1;
        let (mut phi, mut theta) = (0.0, 0.0);
        for k in 0..=n {
            let s = &self.st[k];
            let (z, sl, cost, next, g, c) = if trial {
                (&s.zt, &s.st, s.cost_t, &s.next_t, &s.g_t, &s.c_t)
            } else {
                (&s.z, &s.s, s.cost, &s.next, &s.g, &s.c)
            };
            let (z, sl, next, g) = (z.as_slice(), sl.as_slice(), next.as_slice(), g.as_slice());
            let (lo, hi, glo, ghi) = (
                s.lo.as_slice(),
                s.hi.as_slice(),
                s.glo.as_slice(),
                s.ghi.as_slice(),
            );
            phi += cost;
            let first = if k == 0 { s.d.nx } else { 0 };
            for i in first..s.d.nz() {
                phi -= barrier(mu, z[i], lo[i], hi[i]);
            }
            for i in 0..s.d.ng {
                phi -= barrier(mu, sl[i], glo[i], ghi[i]);
                theta += (g[i] - sl[i]).abs();
            }
            theta += c.as_slice().iter().fold(0.0, |a, x| a + x.abs());
            if k < n {
                let zn = if trial {
                    &self.st[k + 1].zt
                } else {
                    &self.st[k + 1].z
                };
                for (f, x) in next.iter().zip(zn.as_slice()) {
                    theta += (f - x).abs();
                }
            }
        }
        (phi, theta)
    }

    /// The condensed QP's matrices at the current point. A barrier term
    /// whose Σ exceeds `stiff` × the stage's curvature scale becomes a
    /// regularised equality row (R = 1/Σ) instead of a Σ term in H (see the
    /// [module docs](super)); `stiff` = ∞ condenses all. The right-hand
    /// side is [`IpmSolver::rhs`]'s: the matrices do not depend on μ.
    fn assemble(&mut self, stiff: f64) {
        for (k, (s, q)) in self.st.iter_mut().zip(&mut self.qm).enumerate() {
            assemble_stage(s, q, k, stiff);
        }
    }

    /// The condensed QP's right-hand side at the current point for the
    /// complementarity targets `centre`, on the matrices of
    /// [`IpmSolver::assemble`]; also ∇φ_μ (z and slack parts) at the
    /// merit's μ = `centre.mu()`.
    fn rhs(&mut self, centre: Centre) {
        let mu = centre.mu();
        let corrected = matches!(centre, Centre::Corrected(_));
        let n = self.dims.len() - 1;
        for k in 0..=n {
            let (head, tail) = self.st.split_at_mut(k + 1);
            let s = &mut head[k];
            let (reg, v) = (self.qm[k].eq_reg.as_slice(), &mut self.qv.stages[k]);
            let (ne, ng, nz) = (s.d.ne, s.d.ng, s.d.nz());
            let (veq, vgrad) = (v.eq.as_mut_slice(), v.grad.as_mut_slice());
            veq[..ne].copy_from_slice(s.c.as_slice());
            veq[ne..].fill(0.0);
            let bgrad = s.bgrad.as_mut_slice();
            bgrad.copy_from_slice(s.grad.as_slice());
            vgrad.copy_from_slice(s.grad.as_slice());
            // The target of one bound: μ, less Δd Δm for the corrector.
            let target = |c: f64| if corrected { mu - c } else { mu };
            let first = if k == 0 { s.d.nx } else { 0 };
            let (z, lo, hi) = (s.z.as_slice(), s.lo.as_slice(), s.hi.as_slice());
            let (cl, cu, sig_z) = (s.cl.as_slice(), s.cu.as_slice(), s.sig_z.as_slice());
            for i in first..nz {
                let targets = (target(cl[i]), target(cu[i]));
                let (beta, beta_t) = barrier_slopes(z[i], (lo[i], hi[i]), mu, targets);
                bgrad[i] += beta;
                let r = ne + ng + i;
                if reg[r] < f64::INFINITY {
                    veq[r] = beta_t / sig_z[i];
                } else {
                    vgrad[i] += beta_t;
                }
            }
            let (sl, glo, ghi) = (s.s.as_slice(), s.glo.as_slice(), s.ghi.as_slice());
            let (csl, csu, sig_s) = (s.csl.as_slice(), s.csu.as_slice(), s.sig_s.as_slice());
            let (zeta, zeta_t) = (s.zeta.as_mut_slice(), s.zeta_t.as_mut_slice());
            let g = s.g.as_slice();
            let ws = s.ws.as_mut_slice();
            for i in 0..ng {
                let targets = (target(csl[i]), target(csu[i]));
                let (zi, zi_t) = barrier_slopes(sl[i], (glo[i], ghi[i]), mu, targets);
                zeta[i] = zi;
                zeta_t[i] = zi_t;
                let (sig, r) = (sig_s[i], ne + i);
                if reg[r] < f64::INFINITY {
                    ws[i] = 0.0;
                    veq[r] = g[i] - sl[i] + zi_t / sig;
                } else {
                    ws[i] = sig * (g[i] - sl[i]) + zi_t;
                }
            }
            v.grad.gemv_tr(1.0, &s.jg, &s.ws, 1.0);
            if let Some(t) = tail.first() {
                let (next, zn) = (s.next.as_slice(), t.z.as_slice());
                for (b, (f, x)) in v
                    .dynamics
                    .as_mut_slice()
                    .iter_mut()
                    .zip(next.iter().zip(zn))
                {
                    *b = f - x;
                }
            }
        }
        self.qv.x0.fill(0.0);
    }

    /// Factorise with inertia correction; `Err(status)` if impossible.
    /// `first`: the outcome of the δ_w = 0 factorisation if it was done
    /// already ([`IpmSolver::hessians_pipelined`], counted there).
    fn factor(
        &mut self,
        delta_last: &mut f64,
        mut first: Option<Result<(), KktFailure>>,
    ) -> Result<f64, IpmStatus> {
        let mut delta = 0.0;
        loop {
            let outcome = first.take().unwrap_or_else(|| {
                self.counts.factorisations += 1;
                self.kkt.factor(&self.qm, delta)
            });
            match outcome {
                Ok(()) => {
                    if delta > 0.0 {
                        *delta_last = delta;
                    }
                    return Ok(delta);
                }
                Err(KktFailure::WrongInertia { .. }) => {
                    delta = if delta == 0.0 {
                        if *delta_last == 0.0 {
                            1e-4
                        } else {
                            (*delta_last / 3.0).max(1e-20)
                        }
                    } else if *delta_last == 0.0 {
                        delta * 100.0
                    } else {
                        delta * 8.0
                    };
                    if delta > 1e40 {
                        return Err(IpmStatus::RegularisationFailed);
                    }
                }
                Err(KktFailure::DependentConstraints { .. }) => {
                    return Err(IpmStatus::DependentConstraints);
                }
                Err(KktFailure::Shape { .. }) => return Err(IpmStatus::EvaluationFailed),
            }
        }
    }

    /// Assemble and factorise the Newton system and solve it for `centre`
    /// at the current point; returns the
    /// factorisation's δ_w (or why it failed) and the solve's scaled KKT
    /// residual. A step that needed regularisation or came out inexact is
    /// solved again with the stiff barrier terms as rows (see the module
    /// docs): round-off in a P swollen by huge Σ is the usual cause near
    /// the solution. Later right-hand sides ([`IpmSolver::rhs`]) are solved
    /// on whichever factorisation this keeps. A `predictor` solve stops its
    /// refinement at [`PREDICTOR_BACKWARD_ERROR`]. With `prefactored` the
    /// condensed system is assembled already and its δ_w = 0
    /// factorisation ended so ([`IpmSolver::hessians_pipelined`]).
    fn newton(
        &mut self,
        centre: Centre,
        predictor: bool,
        prefactored: Option<Result<(), KktFailure>>,
        delta_last: &mut f64,
    ) -> (Result<f64, IpmStatus>, f64) {
        let (backward, residual) = if predictor {
            (PREDICTOR_BACKWARD_ERROR, INEXACT_RESIDUAL)
        } else {
            (0.0, 0.0)
        };
        let attempt =
            |this: &mut Self, stiff: f64, delta: &mut f64, done: Option<Result<(), KktFailure>>| {
                // Assembled (and factorised at δ_w = 0) with the Hessians if `done`.
                if done.is_none() {
                    this.assemble(stiff);
                }
                this.rhs(centre);
                let factored = this.factor(delta, done);
                let kres = if factored.is_ok() {
                    this.counts.solves += 1;
                    this.kkt
                        .solve_within(&this.qm, &this.qv, &mut this.sol, backward, residual)
                } else {
                    0.0
                };
                (factored, kres)
            };
        let mut delta_try = *delta_last;
        let (mut factored, mut kres) = attempt(self, f64::INFINITY, &mut delta_try, prefactored);
        if factored.is_err() || factored.is_ok_and(|d| d > 0.0) || kres > INEXACT_RESIDUAL {
            let first = (factored, kres);
            let mut delta_stiff = *delta_last;
            self.kkt.deferral = STIFF_DEFERRAL;
            (factored, kres) = attempt(self, STIFF_SIGMA, &mut delta_stiff, None);
            self.kkt.deferral = DEFERRAL;
            let worse = match (first.0, factored) {
                (Ok(_), Err(_)) => true,
                (Ok(d0), Ok(d1)) => d0 == 0.0 && d1 == 0.0 && kres > first.1,
                _ => false,
            };
            if worse {
                // Back to the condensed step.
                delta_try = *delta_last;
                (factored, kres) = attempt(self, f64::INFINITY, &mut delta_try, None);
            } else {
                delta_try = delta_stiff;
            }
        }
        *delta_last = delta_try;
        (factored, kres)
    }

    /// Solve the factorised Newton system for the right-hand side in place
    /// (timed as KKT work); returns the scaled KKT residual.
    fn solve_timed(&mut self) -> f64 {
        let t = Instant::now();
        self.counts.solves += 1;
        let kres = self.kkt.solve(&self.qm, &self.qv, &mut self.sol);
        self.times.kkt += t.elapsed().as_secs_f64();
        kres
    }

    /// The ℓ1 penalty ν for the step in place with ∇φ_μᵀd = `slope` at
    /// constraint violation θ_0: at least (∇φ_μᵀd + ½dᵀHd)/((1 − ρ)θ_0)
    /// (Nocedal–Wright 18.36, ρ = 0.1), doubled past `nu` when raised.
    fn penalty(&mut self, slope: f64, theta0: f64, nu: f64) -> f64 {
        if theta0 <= 0.0 {
            return nu;
        }
        let curv = self.curvature().max(0.0);
        let needed = (slope + 0.5 * curv) / (0.9 * theta0);
        if needed > nu {
            needed.max(2.0 * nu)
        } else {
            nu
        }
    }

    /// Evaluate the trial point α along the step in place and test Armijo's
    /// condition m ≤ m_0 + 10⁻⁴ α (∇φ_μᵀd − ν θ_0) on m = φ_μ + ν θ, with
    /// Ipopt's allowance for round-off in φ near convergence (else the
    /// multipliers would creep), from φ_μ, θ and ∇φ_μᵀd at the current
    /// point; a point that fails it still passes in the free barrier mode if
    /// [`FreeFilter`]'s test accepts it. `false` also if a callback
    /// fails there.
    fn armijo_trial(
        &mut self,
        problem: &mut impl StagewiseProblem,
        alpha: f64,
        (mu, nu): (f64, f64),
        (phi0, theta0, slope): (f64, f64, f64),
    ) -> bool {
        let m0 = phi0 + nu * theta0;
        let decrease = alpha * (slope - nu * theta0);
        self.trial(alpha);
        let t = Instant::now();
        let ok = self.evaluate(problem, true);
        self.times.evaluation += t.elapsed().as_secs_f64();
        if !ok {
            return false;
        }
        let (phi, theta) = self.merit(mu, true);
        let m = phi + nu * theta;
        let roundoff = 10.0 * f64::EPSILON * m0.abs();
        m.is_finite()
            && (m <= m0 + 1e-4 * decrease.min(0.0) + roundoff
                || self
                    .filter
                    .is_some_and(|f| f.accepts(alpha, (phi0, theta0, slope), (phi, theta))))
    }

    /// Backtracking line search along the step in place: α halved from
    /// `alpha` until the trial point passes [`IpmSolver::armijo_trial`]
    /// with penalty `nu`, from φ_μ, θ and ∇φ_μᵀd at the current point
    /// (`start`); only the first trial with `once`. The accepted α.
    fn backtrack(
        &mut self,
        problem: &mut impl StagewiseProblem,
        mu: f64,
        nu: f64,
        (phi0, theta0, slope): (f64, f64, f64),
        alpha: f64,
        once: bool,
    ) -> Option<f64> {
        let mut alpha = alpha;
        while alpha > 1e-16 {
            if self.armijo_trial(problem, alpha, (mu, nu), (phi0, theta0, slope)) {
                return Some(alpha);
            }
            if once {
                break;
            }
            alpha *= 0.5;
        }
        None
    }

    /// The corrected step (its system solved for `Centre::Corrected(mu)`)
    /// as [`IpmCorrector`] says: its first trial, at the largest primal
    /// step, must lower the average complementarity below `avg` (with the
    /// dual step) and pass the merit's Armijo test with the penalty this
    /// direction needs; with `backtracking` a failed first trial is
    /// followed by a backtracking line search along it. The accepted
    /// (α, α_dual), whose penalty is then kept in `nu`; `None` when the
    /// plain step must follow.
    fn try_corrector(
        &mut self,
        problem: &mut impl StagewiseProblem,
        mu: f64,
        tau: f64,
        avg: f64,
        nu: &mut f64,
        backtracking: bool,
    ) -> Option<(f64, f64)> {
        let (alpha, alpha_dual, slope) = self.steps(Centre::Corrected(mu), tau);
        let lowers = self.bound_steps(alpha, alpha_dual, false).1 < avg;
        if !lowers && !backtracking {
            return None;
        }
        let (phi0, theta0) = self.merit(mu, false);
        let nu_c = self.penalty(slope, theta0, *nu);
        if nu_c > self.options.max_penalty {
            return None;
        }
        let (start, once) = if lowers {
            (alpha, !backtracking)
        } else {
            (0.5 * alpha, false)
        };
        let alpha = self.backtrack(problem, mu, nu_c, (phi0, theta0, slope), start, once)?;
        *nu = nu_c;
        Some((alpha, alpha_dual))
    }

    fn run(
        &mut self,
        problem: &mut impl StagewiseProblem,
        start: Instant,
    ) -> (IpmStatus, usize, f64) {
        let o = self.options.clone();
        let mut mu = o.mu_init;
        self.regularised = 0;
        self.times = IpmTimings::default();
        self.counts = IpmCounts::default();
        let t = Instant::now();
        let ok = self.initialise(problem);
        self.times.evaluation += t.elapsed().as_secs_f64();
        if !ok {
            return (IpmStatus::EvaluationFailed, 0, mu);
        }
        let (mut nu_pen, mut delta_last, mut acceptable) = (1e-6f64, 0.0, 0usize);
        // The last Newton step was solved inaccurately: its λ, μ are suspect.
        let mut inexact = false;
        let adaptive = o.mu_strategy == IpmMuStrategy::Adaptive;
        let floor = o.tol / 10.0;
        let (mut free, mut refs, mut refs_len) = (true, [0.0f64; KKT_REFS], 0usize);
        let mut mu_max = f64::INFINITY;
        // max(1, θ) at the starting point: the filter's scale.
        let mut theta_init = 1.0;
        // E_0 of the acceptable iterate before an unreliable step.
        let mut probation: Option<f64> = None;

        for iter in 0..=o.max_iter {
            let t = Instant::now();
            let ok = self.derivatives(problem);
            self.times.evaluation += t.elapsed().as_secs_f64();
            if !ok {
                return (IpmStatus::EvaluationFailed, iter, mu);
            }
            if inexact {
                let t = Instant::now();
                self.lsq_multipliers();
                self.times.kkt += t.elapsed().as_secs_f64();
            }
            let [dual, primal, compl, _, s_d, s_c] = self.errors(0.0);
            let e0 = (dual / s_d).max(primal).max(compl / s_c);
            if probation.take().is_some_and(|e_before| e0 >= e_before) {
                // The unreliable step did not help: back to the acceptable
                // iterate before it.
                self.restore();
                let t = Instant::now();
                let ok = self.derivatives(problem);
                self.times.evaluation += t.elapsed().as_secs_f64();
                let status = if ok {
                    IpmStatus::Acceptable
                } else {
                    IpmStatus::EvaluationFailed
                };
                return (status, iter - 1, mu);
            }
            if iter == 0 && adaptive {
                mu_max = 1e3 * self.complementarity_spread().0.max(1e-3);
            }
            if iter == 0 {
                theta_init = self.merit(mu, false).1.max(1.0);
            }
            if e0 <= o.tol
                && primal <= o.constr_viol_tol
                && dual <= o.dual_inf_tol
                && compl <= o.compl_inf_tol
            {
                return (IpmStatus::Solved, iter, mu);
            }
            let is_acceptable = e0 <= o.acceptable_tol && primal <= o.acceptable_constr_viol_tol;
            if is_acceptable {
                acceptable += 1;
                if acceptable >= o.acceptable_iter {
                    return (IpmStatus::Acceptable, iter, mu);
                }
            } else {
                acceptable = 0;
            }
            // Where no further step can be computed or accepted, an
            // acceptable iterate ends the solve as Ipopt's does
            // (STOP_AT_ACCEPTABLE_POINT).
            let stop = |status: IpmStatus| {
                if is_acceptable {
                    IpmStatus::Acceptable
                } else {
                    status
                }
            };
            if iter == o.max_iter {
                return (IpmStatus::MaxIterations, iter, mu);
            }
            // As Ipopt: after the convergence tests, so that a converged
            // iterate is reported as such however long it took.
            if o.max_wall_time
                .is_some_and(|budget| start.elapsed().as_secs_f64() >= budget)
            {
                return (IpmStatus::MaxWallTime, iter, mu);
            }
            // Barrier update.
            if adaptive {
                let (avg, min) = self.complementarity_spread();
                let kkt_err = dual.max(primal).max(compl);
                let progress = refs_len < KKT_REFS
                    || kkt_err <= KKT_RED * refs[..refs_len].iter().copied().fold(0.0, f64::max);
                if free && !progress {
                    free = false;
                    mu = (o.adaptive_mu_monotone_init_factor * avg).max(floor);
                } else if !free && progress {
                    free = true;
                }
                if free {
                    if refs_len == KKT_REFS {
                        refs.copy_within(1.., 0);
                        refs_len -= 1;
                    }
                    refs[refs_len] = kkt_err;
                    refs_len += 1;
                    mu = if avg > 0.0 {
                        let xi = (min / avg).clamp(f64::MIN_POSITIVE, 1.0);
                        let sigma = 0.1 * (0.05 * (1.0 - xi) / xi).min(2.0).powi(3);
                        (sigma.max(SIGMA_MIN) * avg).clamp(floor, mu_max)
                    } else {
                        floor
                    };
                }
            }
            if !adaptive || !free {
                loop {
                    let [dual, primal, _, compl_mu, s_d, s_c] = self.errors(mu);
                    let e_mu = (dual / s_d).max(primal).max(compl_mu / s_c);
                    if e_mu > 10.0 * mu || mu <= floor {
                        break;
                    }
                    mu = (0.2 * mu).min(mu.powf(1.5)).max(floor);
                }
            }
            // The Hessian only now: a converged or stopped iterate needs none.
            // With the first factorisation overlapped where it can
            // (`hessians_pipelined`); the barrier update before it reads
            // no Hessian.
            let t = Instant::now();
            let (ok, prefactored) = match self.hessians_pipelined(problem) {
                Some(done) => done,
                None => (self.hessians(problem), None),
            };
            self.times.evaluation += t.elapsed().as_secs_f64();
            if !ok {
                return (IpmStatus::EvaluationFailed, iter, mu);
            }
            // With the corrector, the first solve is the affine-scaling step.
            let predict = o.corrector != IpmCorrector::None
                && (adaptive && free || !o.skip_corr_in_monotone_mode);
            let t = Instant::now();
            let first = Centre::Mu(if predict { 0.0 } else { mu });
            let (factored, mut kres) = self.newton(first, predict, prefactored, &mut delta_last);
            self.times.kkt += t.elapsed().as_secs_f64();
            let delta = match factored {
                Ok(delta) => delta,
                Err(status) => return (stop(status), iter, mu),
            };
            self.regularised += usize::from(delta > 0.0);
            let t_ls = Instant::now();
            let (kkt_before, eval_before) = (self.times.kkt, self.times.evaluation);
            let tau = o.tau_min.max(1.0 - mu);
            let mut taken = None;
            self.filter = (adaptive && free).then_some(FreeFilter {
                theta_min: 1e-4 * theta_init,
                theta_max: 1e4 * theta_init,
            });
            // Negative curvature (δ_w > 0) makes the affine step unreliable:
            // Ipopt skips the corrector there.
            if predict && delta == 0.0 {
                self.steps(first, tau);
                let avg = self.bound_steps(0.0, 0.0, true).0;
                let centre = Centre::Corrected(mu);
                self.rhs(centre);
                let kres_corrected = self.solve_timed();
                let backtracking = o.corrector == IpmCorrector::AffineBacktracking;
                taken = self.try_corrector(problem, mu, tau, avg, &mut nu_pen, backtracking);
                if taken.is_some() {
                    kres = kres_corrected;
                    self.counts.corrected_steps += 1;
                }
            }
            if taken.is_none() {
                if predict {
                    self.rhs(Centre::Mu(mu));
                    kres = self.solve_timed();
                }
                let (alpha_max, alpha_dual, slope) = self.steps(Centre::Mu(mu), tau);
                let (phi0, theta0) = self.merit(mu, false);
                nu_pen = self.penalty(slope, theta0, nu_pen);
                if nu_pen > o.max_penalty && theta0 > o.constr_viol_tol {
                    return (IpmStatus::Infeasible, iter, mu);
                }
                taken = self
                    .backtrack(problem, mu, nu_pen, (phi0, theta0, slope), alpha_max, false)
                    .map(|alpha| (alpha, alpha_dual));
            }
            let Some((alpha, alpha_dual)) = taken else {
                self.times.line_search += t_ls.elapsed().as_secs_f64()
                    - (self.times.kkt - kkt_before)
                    - (self.times.evaluation - eval_before);
                let status = if self.merit(mu, false).1 > o.constr_viol_tol {
                    IpmStatus::Infeasible
                } else {
                    IpmStatus::LineSearchFailed
                };
                return (stop(status), iter, mu);
            };
            // An unreliable step from an acceptable iterate is kept only if
            // it lowers E_0 (checked at the next iteration).
            if kres > UNRELIABLE_RESIDUAL && is_acceptable {
                self.snapshot();
                probation = Some(e0);
            }
            inexact = kres > INEXACT_RESIDUAL;
            self.accept(alpha, alpha_dual, mu);
            self.times.line_search += t_ls.elapsed().as_secs_f64()
                - (self.times.kkt - kkt_before)
                - (self.times.evaluation - eval_before);
            if self
                .st
                .iter()
                .any(|s| s.z.amax() > o.diverging_iterates_tol)
            {
                return (IpmStatus::Diverging, iter + 1, mu);
            }
        }
        (IpmStatus::MaxIterations, o.max_iter, mu)
    }

    /// Save the multipliers (the primal point and its values survive an
    /// accepted step in the trial buffers).
    fn snapshot(&mut self) {
        for s in &mut self.st {
            for (live, saved) in s.multipliers_and_snapshot() {
                saved.copy_from(live);
            }
        }
    }

    /// Undo the last accepted step: the point before it and the multipliers
    /// of [`IpmSolver::snapshot`].
    fn restore(&mut self) {
        for s in &mut self.st {
            s.swap_trial();
            for (live, saved) in s.multipliers_and_snapshot() {
                live.copy_from(saved);
            }
        }
    }

    /// Replace λ, μ by the least-squares estimate min ‖∇_z L‖ over (λ, μ)
    /// with the other multipliers fixed (Ipopt's multiplier initialisation):
    /// the KKT system with H = I, h = ∇f − z_L + z_U + Gᵀy and no primal
    /// residual, whose QP multipliers are that estimate. Kept only if it
    /// lowers the dual infeasibility (the Hessian, evaluated after this,
    /// then follows the new multipliers).
    fn lsq_multipliers(&mut self) {
        let before = self.errors(0.0)[0];
        for (k, s) in self.st.iter_mut().enumerate() {
            let (q, v) = (&mut self.qm[k], &mut self.qv.stages[k]);
            q.hess.fill_with_identity();
            v.grad.copy_from(&s.grad);
            v.grad -= &s.zl;
            v.grad += &s.zu;
            v.grad.gemv_tr(1.0, &s.jg, &s.y, 1.0);
            v.dynamics.fill(0.0);
            v.eq.fill(0.0);
            let ne = s.d.ne;
            q.eq.rows_mut(0, ne).copy_from(&s.jc);
            q.eq_reg.fill(f64::INFINITY);
            q.eq_reg.rows_mut(0, ne).fill(0.0);
            s.lam_keep.copy_from(&s.lam);
            s.mu_keep.copy_from(&s.mu);
        }
        self.qv.x0.fill(0.0);
        self.counts.factorisations += 1;
        if self.kkt.factor(&self.qm, 0.0).is_err() {
            return;
        }
        self.counts.solves += 1;
        self.kkt.solve(&self.qm, &self.qv, &mut self.sol);
        for (k, s) in self.st.iter_mut().enumerate() {
            s.lam.copy_from(&self.sol.lambda[k]);
            s.mu.copy_from(&self.sol.mu[k].rows(0, s.d.ne));
        }
        if self.errors(0.0)[0] >= before {
            for s in &mut self.st {
                s.lam.copy_from(&s.lam_keep);
                s.mu.copy_from(&s.mu_keep);
            }
        }
    }

    /// Recover ds and the bound-multiplier steps from the QP solution for
    /// the complementarity targets `centre` (those its right-hand side was
    /// built for); returns (largest primal step, largest dual step, ∇φ_μᵀd)
    /// with fraction-to-boundary τ.
    fn steps(&mut self, centre: Centre, tau: f64) -> (f64, f64, f64) {
        let mu = centre.mu();
        let corrected = matches!(centre, Centre::Corrected(_));
        let (mut ap, mut ad, mut slope) = (1.0f64, 1.0f64, 0.0);
        for (k, s) in self.st.iter_mut().enumerate() {
            let p = &mut s.step;
            p.dz.copy_from(&self.sol.z[k]);
            if k == 0 {
                p.dz.rows_mut(0, s.d.nx).fill(0.0);
            }
            // ds = G dz + g − s; y⁺ = Σ_s ds + ζ_t.
            p.ds.copy_from(&s.g);
            p.ds -= &s.s;
            p.ds.gemv(1.0, &s.jg, &p.dz, 1.0);
            let (q, ne) = (&self.qm[k], s.d.ne);
            for i in 0..s.d.ng {
                // A stiff row's multiplier is the QP's (better conditioned
                // than Σ_s ds with huge Σ_s and tiny ds).
                p.y[i] = if q.eq_reg[ne + i] < f64::INFINITY {
                    self.sol.mu[k][ne + i]
                } else {
                    s.sig_s[i] * p.ds[i] + s.zeta_t[i]
                };
            }
            slope += s.bgrad.dot(&p.dz) + s.zeta.dot(&p.ds);
            let target = |c: f64| if corrected { mu - c } else { mu };
            // The multiplier steps of the bounds (lo, hi) of v, with their
            // second-order terms (cl, ch), and the largest primal and dual
            // steps they allow.
            let bounds = |v: &[f64],
                          dv: &[f64],
                          (lo, hi): (&[f64], &[f64]),
                          (ml, mh): (&[f64], &[f64]),
                          (cl, ch): (&[f64], &[f64]),
                          (dml, dmh): (&mut [f64], &mut [f64]),
                          (ap, ad): (&mut f64, &mut f64)| {
                for i in 0..v.len() {
                    dml[i] = 0.0;
                    dmh[i] = 0.0;
                    if finite(lo[i]) {
                        let d = v[i] - lo[i];
                        dml[i] = target(cl[i]) / d - ml[i] - ml[i] / d * dv[i];
                        if dv[i] < 0.0 {
                            *ap = ap.min(-tau * d / dv[i]);
                        }
                        if dml[i] < 0.0 {
                            *ad = ad.min(-tau * ml[i] / dml[i]);
                        }
                    }
                    if finite(hi[i]) {
                        let d = hi[i] - v[i];
                        dmh[i] = target(ch[i]) / d - mh[i] + mh[i] / d * dv[i];
                        if dv[i] > 0.0 {
                            *ap = ap.min(tau * d / dv[i]);
                        }
                        if dmh[i] < 0.0 {
                            *ad = ad.min(-tau * mh[i] / dmh[i]);
                        }
                    }
                }
            };
            bounds(
                s.z.as_slice(),
                p.dz.as_slice(),
                (s.lo.as_slice(), s.hi.as_slice()),
                (s.zl.as_slice(), s.zu.as_slice()),
                (s.cl.as_slice(), s.cu.as_slice()),
                (p.dzl.as_mut_slice(), p.dzu.as_mut_slice()),
                (&mut ap, &mut ad),
            );
            bounds(
                s.s.as_slice(),
                p.ds.as_slice(),
                (s.glo.as_slice(), s.ghi.as_slice()),
                (s.sl.as_slice(), s.su.as_slice()),
                (s.csl.as_slice(), s.csu.as_slice()),
                (p.dsl.as_mut_slice(), p.dsu.as_mut_slice()),
                (&mut ap, &mut ad),
            );
        }
        (ap, ad, slope)
    }

    /// The average complementarity now and after the step in place with
    /// primal and dual steps `alpha`, `alpha_dual` (x_0 excluded); with
    /// `keep`, also store the step's products Δd Δm per bound (of the
    /// affine-scaling step: the corrector's second-order terms).
    fn bound_steps(&mut self, alpha: f64, alpha_dual: f64, keep: bool) -> (f64, f64) {
        let (mut now, mut after, mut count) = (0.0, 0.0, 0usize);
        // The products Δd Δm of one component's (lower, upper) bounds, 0
        // where it has none.
        let mut pairs = |v: f64, dv: f64, (lo, hi): (f64, f64), m: (f64, f64), dm: (f64, f64)| {
            let mut one = |m: f64, dm: f64, d: f64, dd: f64| {
                now += m * d;
                after += (m + alpha_dual * dm) * (d + alpha * dd);
                count += 1;
                dd * dm
            };
            let l = if finite(lo) {
                one(m.0, dm.0, v - lo, dv)
            } else {
                0.0
            };
            let h = if finite(hi) {
                one(m.1, dm.1, hi - v, -dv)
            } else {
                0.0
            };
            (l, h)
        };
        for (k, s) in self.st.iter_mut().enumerate() {
            let p = &s.step;
            let first = if k == 0 { s.d.nx } else { 0 };
            // One block of bounds: values v with steps dv, bounds, their
            // multipliers with steps, and where to keep the products.
            let mut block = |first: usize,
                             (v, dv): (&[f64], &[f64]),
                             (lo, hi): (&[f64], &[f64]),
                             (ml, mh): (&[f64], &[f64]),
                             (dml, dmh): (&[f64], &[f64]),
                             (cl, ch): (&mut [f64], &mut [f64])| {
                for i in first..v.len() {
                    let (l, h) = pairs(
                        v[i],
                        dv[i],
                        (lo[i], hi[i]),
                        (ml[i], mh[i]),
                        (dml[i], dmh[i]),
                    );
                    if keep {
                        cl[i] = l;
                        ch[i] = h;
                    }
                }
            };
            block(
                first,
                (s.z.as_slice(), p.dz.as_slice()),
                (s.lo.as_slice(), s.hi.as_slice()),
                (s.zl.as_slice(), s.zu.as_slice()),
                (p.dzl.as_slice(), p.dzu.as_slice()),
                (s.cl.as_mut_slice(), s.cu.as_mut_slice()),
            );
            block(
                0,
                (s.s.as_slice(), p.ds.as_slice()),
                (s.glo.as_slice(), s.ghi.as_slice()),
                (s.sl.as_slice(), s.su.as_slice()),
                (p.dsl.as_slice(), p.dsu.as_slice()),
                (s.csl.as_mut_slice(), s.csu.as_mut_slice()),
            );
        }
        let c = count.max(1) as f64;
        (now / c, after / c)
    }

    /// dᵀH d over the QP's Hessian (without δ_w).
    fn curvature(&mut self) -> f64 {
        let mut c = 0.0;
        for (k, s) in self.st.iter_mut().enumerate() {
            let q = &self.qm[k];
            let dz = &s.step.dz;
            s.tmp.gemv(1.0, &q.hess, dz, 0.0);
            c += s.tmp.dot(dz);
            // The stiff terms Σ (row · dz)² held as rows.
            for r in s.d.ne..q.eq_reg.len() {
                if q.eq_reg[r] < f64::INFINITY {
                    let t: f64 = (0..s.d.nz()).map(|c| q.eq[(r, c)] * dz[c]).sum();
                    c += t * t / q.eq_reg[r];
                }
            }
        }
        c
    }

    fn trial(&mut self, alpha: f64) {
        for s in &mut self.st {
            s.zt.copy_from(&s.z);
            s.zt.axpy(alpha, &s.step.dz, 1.0);
            s.st.copy_from(&s.s);
            s.st.axpy(alpha, &s.step.ds, 1.0);
        }
    }

    /// Take the trial point, move the multipliers, and keep each bound
    /// multiplier within [μ/κ_Σ, κ_Σ μ]/distance (κ_Σ = 1e10), as Ipopt does.
    fn accept(&mut self, alpha: f64, alpha_dual: f64, mu: f64) {
        for (k, s) in self.st.iter_mut().enumerate() {
            s.swap_trial();
            // Over a's length: the QP's μ_k continues with the stiff rows.
            let blend = |a: &mut DVector<f64>, b: &[f64]| {
                for i in 0..a.len() {
                    a[i] += alpha * (b[i] - a[i]);
                }
            };
            blend(&mut s.lam, self.sol.lambda[k].as_slice());
            blend(&mut s.mu, self.sol.mu[k].as_slice());
            let p = &s.step;
            blend(&mut s.y, p.y.as_slice());
            s.zl.axpy(alpha_dual, &p.dzl, 1.0);
            s.zu.axpy(alpha_dual, &p.dzu, 1.0);
            s.sl.axpy(alpha_dual, &p.dsl, 1.0);
            s.su.axpy(alpha_dual, &p.dsu, 1.0);
            let clamp = |m: &mut f64, d: f64| {
                *m = m.clamp(mu / (1e10 * d), 1e10 * mu / d);
            };
            for i in 0..s.d.nz() {
                if finite(s.lo[i]) {
                    clamp(&mut s.zl[i], s.z[i] - s.lo[i]);
                }
                if finite(s.hi[i]) {
                    clamp(&mut s.zu[i], s.hi[i] - s.z[i]);
                }
            }
            for i in 0..s.d.ng {
                if finite(s.glo[i]) {
                    clamp(&mut s.sl[i], s.s[i] - s.glo[i]);
                }
                if finite(s.ghi[i]) {
                    clamp(&mut s.su[i], s.ghi[i] - s.s[i]);
                }
            }
        }
    }

    fn solution(
        &mut self,
        status: IpmStatus,
        iterations: usize,
        mu: f64,
        total_seconds: f64,
    ) -> IpmSolution {
        let [dual, primal, compl, ..] = self.errors(0.0);
        IpmSolution {
            status,
            iterations,
            objective: self.st.iter().map(|s| s.cost).sum(),
            constraint_violation: primal,
            dual_infeasibility: dual,
            complementarity: compl,
            mu,
            regularised_iterations: self.regularised,
            z: self.st.iter().map(|s| s.z.clone()).collect(),
            lambda: self.st.iter().map(|s| s.lam.clone()).collect(),
            mu_eq: self.st.iter().map(|s| s.mu.clone()).collect(),
            y: self.st.iter().map(|s| s.y.clone()).collect(),
            bound_lower: self.st.iter().map(|s| s.zl.clone()).collect(),
            bound_upper: self.st.iter().map(|s| s.zu.clone()).collect(),
            timings: IpmTimings {
                total: total_seconds,
                ..self.times
            },
            counts: self.counts,
        }
    }
}

/// Σ = m/distance summed over the finite bounds (lo, hi) of one component
/// with multipliers m = (m_lo, m_hi).
fn sigma(v: f64, (lo, hi): (f64, f64), (ml, mh): (f64, f64)) -> f64 {
    let mut sig = 0.0;
    if finite(lo) {
        sig += ml / (v - lo);
    }
    if finite(hi) {
        sig += mh / (hi - v);
    }
    sig
}

/// The slope ∂/∂v of −μ Σ ln(distance) over the finite bounds (lo, hi) of
/// one component, and the same with each bound's μ replaced by its
/// complementarity target (t_lo, t_hi) (the Newton system's, see
/// [`Centre`]).
fn barrier_slopes(v: f64, (lo, hi): (f64, f64), mu: f64, (tl, th): (f64, f64)) -> (f64, f64) {
    let (mut slope, mut slope_t) = (0.0, 0.0);
    if finite(lo) {
        let d = v - lo;
        slope -= mu / d;
        slope_t -= tl / d;
    }
    if finite(hi) {
        let d = hi - v;
        slope += mu / d;
        slope_t += th / d;
    }
    (slope, slope_t)
}

/// −μ ln(distance) summed over the finite bounds of one component.
fn barrier(mu: f64, v: f64, lo: f64, hi: f64) -> f64 {
    let mut b = 0.0;
    if finite(lo) {
        b += mu * (v - lo).ln();
    }
    if finite(hi) {
        b += mu * (hi - v).ln();
    }
    b
}

/// Ipopt's push of a starting value strictly inside [lo, hi].
fn push(v: f64, lo: f64, hi: f64, k1: f64, k2: f64) -> f64 {
    match (finite(lo), finite(hi)) {
        (true, true) => {
            let pl = (k1 * lo.abs().max(1.0)).min(k2 * (hi - lo));
            let pu = (k1 * hi.abs().max(1.0)).min(k2 * (hi - lo));
            v.clamp(lo + pl, hi - pu)
        }
        (true, false) => v.max(lo + k1 * lo.abs().max(1.0)),
        (false, true) => v.min(hi - k1 * hi.abs().max(1.0)),
        (false, false) => v,
    }
}

/// Stage k's QP matrices of [`IpmSolver::assemble`] from its Hessian,
/// Jacobians and barrier terms.
fn assemble_stage(s: &mut Stage, q: &mut StageMatrices, k: usize, stiff: f64) {
    let (ne, ng, nz) = (s.d.ne, s.d.ng, s.d.nz());
    // Column-major storage: entry (r, c) of an m-row matrix at c·m + r.
    let rows = q.eq.nrows();
    let hess = q.hess.as_mut_slice();
    hess.copy_from_slice(s.hess.as_slice());
    let scale = (0..nz).fold(1.0f64, |m, i| m.max(hess[i * (nz + 1)].abs()));
    let limit = stiff * scale;
    let (eq, jc, jg) = (q.eq.as_mut_slice(), s.jc.as_slice(), s.jg.as_slice());
    for c in 0..nz {
        eq[c * rows..c * rows + ne].copy_from_slice(&jc[c * ne..(c + 1) * ne]);
    }
    let reg = q.eq_reg.as_mut_slice();
    reg[..ne].fill(0.0);
    reg[ne..].fill(f64::INFINITY);
    let sig_z = s.sig_z.as_mut_slice();
    sig_z.fill(0.0);
    let first = if k == 0 { s.d.nx } else { 0 };
    for i in first..nz {
        let sig = sigma(s.z[i], (s.lo[i], s.hi[i]), (s.zl[i], s.zu[i]));
        sig_z[i] = sig;
        if sig > limit {
            // ν = Σ dz_i + β: dz_i + β/Σ = ν/Σ.
            reg[ne + ng + i] = 1.0 / sig;
        } else {
            hess[i * (nz + 1)] += sig;
        }
    }
    let row = s.tmp.as_mut_slice();
    for i in 0..ng {
        let sig = sigma(s.s[i], (s.glo[i], s.ghi[i]), (s.sl[i], s.su[i]));
        s.sig_s[i] = sig;
        for (c, g) in row.iter_mut().enumerate() {
            *g = jg[c * ng + i];
        }
        let norm2 = row.iter().fold(0.0, |n, g| n + g * g);
        if sig * norm2 > limit {
            // y⁺ = Σ_s(G dz + g − s) + ζ: G dz + g − s + ζ/Σ_s = y⁺/Σ_s.
            for (c, &g) in row.iter().enumerate() {
                eq[c * rows + ne + i] = g;
            }
            reg[ne + i] = 1.0 / sig;
        } else {
            // H += Σ_s G_iᵀG_i over the row's nonzeros (no temporary
            // matrix).
            for (a, &ga) in row.iter().enumerate() {
                if ga == 0.0 {
                    continue;
                }
                let sga = sig * ga;
                for (b, &gb) in row.iter().enumerate() {
                    hess[b * nz + a] += sga * gb;
                }
            }
        }
    }
}
