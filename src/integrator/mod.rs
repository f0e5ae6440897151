//! Fixed-step classical RK4 and its exact first and second derivatives.
//!
//! # The discrete map
//! x⁺ = F(x, u) is M substeps of length δ = h/M with u held constant. A substep
//! from x_s evaluates the stages (Butcher tableau c = (0, ½, ½, 1),
//! b = (1, 2, 2, 1)/6, a_{i,i−1} = c_i, defined once in [`rk4`])
//!
//! X_i = x_s + c_i δ k_{i−1},  k_i = f(X_i, u),  x_s⁺ = x_s + δ Σ_i b_i k_i.
//!
//! # First-order sensitivities
//! With S_s = ∂x_s/∂(x, u) (S = [I | 0] at the start of the interval),
//! ∂X_i = S_s + c_i δ ∂k_{i−1} and ∂k_i = A_i ∂X_i + [0 | B_i], A_i = ∂f/∂x and
//! B_i = ∂f/∂u at (X_i, u); then S_s⁺ = S_s + δ Σ_i b_i ∂k_i. This is the exact
//! derivative of the discrete map (not of the ODE flow). Products with A_i, B_i
//! skip the model's structural zeros ([`Dynamics::jacobian_pattern`]), and the
//! same recursion on booleans gives the structural non-zeros of ∂F
//! ([`Rk4::step_pattern`]).
//!
//! # Second-order adjoint
//! z = (x, u). F is a chain of linear combinations and 4M model evaluations
//! k_j = f(y_j, u) (y_j the stage states X_i of every substep), so only those
//! evaluations are nonlinear and the Hessian of λᵀF is (second-order adjoint of
//! a straight-line program)
//!
//! ∇²_z(λᵀF) = Σ_j Y_jᵀ [Σ_c k̄_{j,c} ∇²f_c(y_j, u)] Y_j,
//!
//! where Y_j = ∂(y_j, u)/∂z are the forward sensitivities of the stage inputs
//! (the ∂X_i above) and k̄_j = ∂(λᵀF)/∂k_j are the reverse-mode adjoints of the
//! stage outputs: with x̄ = λ at the end of the interval, going backwards through
//! the substeps, k̄_i = δ b_i x̄ + c_{i+1} δ ȳ_{i+1} and ȳ_i = A_iᵀ k̄_i,
//! x̄ ← x̄ + Σ_i ȳ_i. The model supplies the contracted Hessian Σ_c w_c ∇²f_c
//! through [`Dynamics::hessian_contraction`] ([`Rk4::step_hessian`]).

mod first_order;
mod propagate;
pub mod rk4;
mod second_order;

pub use first_order::Rk4Workspace;
pub use second_order::{Rk4HessianWorkspace, Rk4Tape};

use crate::model::{Dynamics, ModelError};

/// x⁺ = F(x, u): `substeps` classical RK4 steps of h/M with u held constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rk4 {
    /// Interval h, s (> 0).
    pub step: f64,
    /// Substeps M per interval (≥ 1).
    pub substeps: usize,
}

impl Rk4 {
    /// Validated integrator (h finite and > 0, M ≥ 1).
    pub fn new(step: f64, substeps: usize) -> Result<Self, ModelError> {
        if !(step.is_finite() && step > 0.0) {
            return Err(ModelError::InvalidParameter {
                name: "step h [s]",
                value: step,
                reason: "must be finite and > 0",
            });
        }
        if substeps == 0 {
            return Err(ModelError::InvalidParameter {
                name: "substeps M",
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        Ok(Self { step, substeps })
    }

    /// Substep length δ = h/M, s.
    fn substep_length(&self) -> f64 {
        self.step / self.substeps as f64
    }

    /// x⁺ = F(x, u) into `x_next`.
    ///
    /// # Panics
    /// If the lengths do not match the model the workspace was built for.
    pub fn step<D: Dynamics>(
        &self,
        model: &D,
        ws: &mut Rk4Workspace<D::Workspace>,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
    ) {
        ws.check(x.len(), u.len(), x_next.len());
        let delta = self.substep_length();
        ws.x.copy_from_slice(x);
        for _ in 0..self.substeps {
            rk4::substep(
                delta,
                &mut ws.x,
                &mut ws.xs,
                &mut ws.k,
                &mut ws.acc,
                |_, xs, k| model.eval(&mut ws.model, xs, u, k),
            );
        }
        x_next.copy_from_slice(&ws.x);
    }

    /// x ← F(x) for a time-varying ODE ẋ = f(τ, x) with N states (no input):
    /// `f(τ, x, ẋ)` writes ẋ at the time τ ∈ [0, h] since the start of the step, s
    /// (τ = (m + c_i) δ at stage i of substep m). Allocation-free.
    pub fn step_ode<const N: usize>(
        &self,
        x: &mut [f64; N],
        mut f: impl FnMut(f64, &[f64], &mut [f64]),
    ) {
        let delta = self.substep_length();
        let (mut xs, mut k, mut acc) = ([0.0; N], [0.0; N], [0.0; N]);
        for m in 0..self.substeps {
            let t0 = m as f64 * delta;
            rk4::substep(delta, x, &mut xs, &mut k, &mut acc, |i, xs, k| {
                f(t0 + rk4::NODES[i] * delta, xs, k)
            });
        }
    }
}
