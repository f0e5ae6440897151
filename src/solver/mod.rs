//! Solver-neutral nonlinear programs and the Ipopt backend.
//!
//! min f(x) s.t. g_l ≤ g(x) ≤ g_u, x_l ≤ x ≤ x_u.
//!
//! A problem implements [`Nlp`] (the OCP's [`crate::ocp::OcpNlp`] does);
//! [`ipopt::IpoptSolver`] solves any [`Nlp`].

mod error;
pub mod ipopt;
pub mod riccati;

pub use error::SolverError;

/// A sparse nonlinear program, evaluated by a solver through callbacks.
///
/// Callbacks take `&mut self` so that an implementation can cache work per
/// point: `new_x == true` means x changed since the previous call of any
/// callback. A callback returns `false` when it cannot evaluate at `x` (the
/// solver then backtracks or stops). Slices have the lengths given by the
/// dimension methods.
pub trait Nlp {
    /// Number of variables.
    fn num_variables(&self) -> usize;
    /// Number of constraint rows.
    fn num_constraints(&self) -> usize;
    /// Variable bounds (use ±f64::INFINITY for none).
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]);
    /// Constraint bounds (equal for equalities).
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]);
    /// Starting point.
    fn initial_point(&self, x: &mut [f64]);
    /// f(x).
    fn objective(&mut self, x: &[f64], new_x: bool) -> Option<f64>;
    /// ∇f(x).
    fn gradient(&mut self, x: &[f64], new_x: bool, grad: &mut [f64]) -> bool;
    /// g(x).
    fn constraints(&mut self, x: &[f64], new_x: bool, g: &mut [f64]) -> bool;
    /// Number of structural non-zeros of ∂g/∂x.
    fn jacobian_nnz(&self) -> usize;
    /// Row and column (0-based) of each Jacobian non-zero; called once.
    fn jacobian_structure(&self, rows: &mut [usize], cols: &mut [usize]);
    /// Jacobian values in the order of [`Nlp::jacobian_structure`].
    fn jacobian_values(&mut self, x: &[f64], new_x: bool, values: &mut [f64]) -> bool;
    /// Whether [`Nlp::hessian_values`] is implemented (else the solver must use
    /// a quasi-Newton approximation).
    fn has_hessian(&self) -> bool {
        false
    }
    /// Number of structural non-zeros of the lower triangle of ∇²L.
    fn hessian_nnz(&self) -> usize {
        0
    }
    /// Row ≥ column of each non-zero of the lower triangle of ∇²L; called once.
    fn hessian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        let _ = (rows, cols);
    }
    /// Values of σ∇²f + Σ λ_i ∇²g_i in the order of [`Nlp::hessian_structure`].
    fn hessian_values(
        &mut self,
        x: &[f64],
        new_x: bool,
        obj_factor: f64,
        lambda: &[f64],
        new_lambda: bool,
        values: &mut [f64],
    ) -> bool {
        let _ = (x, new_x, obj_factor, lambda, new_lambda, values);
        false
    }
}
