//! What a solve returns, what the intermediate callback sees, and warm starts.

use super::problem::max_violation;
use super::{HessianApproximation, SolveStatus};
use crate::solver::SolverError;

/// Result of an Ipopt run that reached a return code (successful or not).
///
/// Multiplier signs follow Ipopt: the Lagrangian is
/// `f(x) + λᵀg(x) − z_Lᵀ(x − x_L) + z_Uᵀ(x − x_U)` with `z_L, z_U ≥ 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// How Ipopt ended.
    pub status: SolveStatus,
    /// Final iterate (the starting point if Ipopt stopped before iterating).
    pub x: Vec<f64>,
    /// λ, one per constraint row.
    pub constraint_multipliers: Vec<f64>,
    /// z_L, one per variable (0 where there is no lower bound).
    pub lower_bound_multipliers: Vec<f64>,
    /// z_U, one per variable (0 where there is no upper bound).
    pub upper_bound_multipliers: Vec<f64>,
    /// f(x), evaluated by the adapter at [`Self::x`] after the solve (NaN if
    /// the NLP could not evaluate there).
    pub objective: f64,
    /// g(x), evaluated by the adapter at [`Self::x`] after the solve.
    pub constraint_values: Vec<f64>,
    /// max over rows of the violation of g_L ≤ g(x) ≤ g_U at [`Self::x`]
    /// (0 when feasible, NaN if g could not be evaluated).
    pub constraint_violation: f64,
    /// max over variables of the violation of x_L ≤ x ≤ x_U (Ipopt relaxes
    /// bounds by `bound_relax_factor`, 1e-8 relative, so tiny values occur).
    pub bound_violation: f64,
    /// Iterations performed (Ipopt's last reported iteration count).
    pub iterations: usize,
    /// Hessian mode actually used (limited-memory when the NLP has no Hessian).
    pub hessian: HessianApproximation,
    /// Time spent inside Ipopt (wall − callbacks), s.
    pub ipopt_seconds: f64,
    /// Time spent in the NLP's callbacks and the intermediate callback, s.
    pub callback_seconds: f64,
    /// Wall time from problem creation to problem release (the part under the
    /// process-wide Ipopt lock), s.
    pub wall_seconds: f64,
    /// Time spent waiting for the process-wide Ipopt lock, s.
    pub lock_wait_seconds: f64,
}

impl Solution {
    /// Ipopt reached `Solve_Succeeded` or `Solved_To_Acceptable_Level`.
    pub fn is_success(&self) -> bool {
        self.status.is_success()
    }

    /// `Ok(self)` on success, else [`SolverError::Unsuccessful`].
    pub fn require_success(self) -> Result<Self, SolverError> {
        if self.is_success() {
            Ok(self)
        } else {
            Err(SolverError::Unsuccessful {
                status: self.status,
                iterations: self.iterations,
                objective: self.objective,
                constraint_violation: self.constraint_violation,
            })
        }
    }

    /// Primal and dual values of this solution, to seed the next solve.
    pub fn warm_start(&self) -> WarmStart {
        WarmStart::from(self)
    }

    /// The solution of another solver at `x` in `nlp`'s layout, in this
    /// shape: f, g and both violations evaluated at `x` as after an Ipopt
    /// solve, that solver's multipliers `(λ, z_L, z_U)` mapped to Ipopt's rows,
    /// variables and signs, exact Hessian, `seconds` of solve and
    /// `callback_seconds` of it in callbacks, no lock wait.
    pub(crate) fn from_primal_dual<N: crate::solver::Nlp + ?Sized>(
        nlp: &mut N,
        status: SolveStatus,
        x: Vec<f64>,
        (constraint_multipliers, lower_bound_multipliers, upper_bound_multipliers): (
            Vec<f64>,
            Vec<f64>,
            Vec<f64>,
        ),
        iterations: usize,
        seconds: f64,
        callback_seconds: f64,
    ) -> Self {
        let (n, m) = (nlp.num_variables(), nlp.num_constraints());
        let (mut x_l, mut x_u) = (vec![0.0; n], vec![0.0; n]);
        let (mut g_l, mut g_u, mut g) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
        nlp.variable_bounds(&mut x_l, &mut x_u);
        nlp.constraint_bounds(&mut g_l, &mut g_u);
        let objective = nlp.objective(&x, true).unwrap_or(f64::NAN);
        let constraint_violation = if nlp.constraints(&x, false, &mut g) {
            max_violation(&g, &g_l, &g_u)
        } else {
            g.fill(f64::NAN);
            f64::NAN
        };
        Solution {
            status,
            bound_violation: max_violation(&x, &x_l, &x_u),
            x,
            constraint_multipliers,
            lower_bound_multipliers,
            upper_bound_multipliers,
            objective,
            constraint_values: g,
            constraint_violation,
            iterations,
            hessian: HessianApproximation::Exact,
            ipopt_seconds: (seconds - callback_seconds).max(0.0),
            callback_seconds,
            wall_seconds: seconds,
            lock_wait_seconds: 0.0,
        }
    }
}

/// Initial primal and dual values for
/// [`IpoptSolver::solve_warm`](super::IpoptSolver::solve_warm).
#[derive(Debug, Clone, PartialEq)]
pub struct WarmStart {
    /// Initial x (length `num_variables`).
    pub x: Vec<f64>,
    /// Initial λ (length `num_constraints`).
    pub constraint_multipliers: Vec<f64>,
    /// Initial z_L (length `num_variables`).
    pub lower_bound_multipliers: Vec<f64>,
    /// Initial z_U (length `num_variables`).
    pub upper_bound_multipliers: Vec<f64>,
}

impl From<&Solution> for WarmStart {
    fn from(s: &Solution) -> Self {
        WarmStart {
            x: s.x.clone(),
            constraint_multipliers: s.constraint_multipliers.clone(),
            lower_bound_multipliers: s.lower_bound_multipliers.clone(),
            upper_bound_multipliers: s.upper_bound_multipliers.clone(),
        }
    }
}

/// Which problem Ipopt is iterating on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum AlgorithmPhase {
    /// The original problem.
    Regular,
    /// The feasibility restoration problem (values below refer to it).
    Restoration,
}

/// Per-iteration values handed to the intermediate callback (the columns of
/// Ipopt's iteration output).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationInfo {
    /// Regular or restoration phase.
    pub phase: AlgorithmPhase,
    /// Iteration count (0 is the starting point).
    pub iteration: usize,
    /// Objective value (column `objective`).
    pub objective: f64,
    /// Primal infeasibility (column `inf_pr`).
    pub primal_infeasibility: f64,
    /// Dual infeasibility (column `inf_du`).
    pub dual_infeasibility: f64,
    /// Barrier parameter μ.
    pub mu: f64,
    /// Max-norm of the primal step (column `||d||`).
    pub step_norm: f64,
    /// Hessian regularisation δ_w (column `lg(rg)` without the log).
    pub regularization: f64,
    /// Dual step size (column `alpha_du`).
    pub alpha_dual: f64,
    /// Primal step size (column `alpha_pr`).
    pub alpha_primal: f64,
    /// Backtracking line-search trials (column `ls`).
    pub line_search_trials: usize,
}
