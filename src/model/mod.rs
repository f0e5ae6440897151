//! Models of the setup: the beam as a pendulum on a spring-damper joint at the
//! beam frame {b} (paper eq. 6), the arm as a double integrator q̈ = u (eq. 1),
//! and their combination x = [q, θ, q̇, θ̇] (eq. 10); plus a plant with a lagging
//! velocity loop ([`LaggedSetup`]) for model-mismatch studies, and K copies of
//! the beam at perturbed ω_n driven by one arm ([`ScenarioSetup`]) or the
//! setup with the sensitivities ∂θ/∂ω_n (and ∂θ/∂ζ) ([`SensitivitySetup`]) for
//! robust planning.

mod arm;
mod beam;
mod error;
mod lagged;
mod rest;
mod scenarios;
mod second_order;
mod sensitivity;
mod setup;
mod state;

pub use arm::RigidArm;
pub use beam::{BeamAcceleration, BeamParams, FrameMotion, GRAVITY, Pendulum, PendulumPartials};
pub use error::ModelError;
pub use lagged::LaggedSetup;
pub use rest::{REST_TRAVEL, REST_VELOCITY_CHANGE, RestingBeam};
pub use scenarios::{ScenarioSetup, ScenarioWorkspace};
pub use second_order::{PendulumHessian, PendulumPoint};
pub use sensitivity::{
    SensitivityParameter, SensitivitySetup, SensitivityWorkspace, equilibrium_sensitivity,
};
pub use setup::{SetupModel, SetupWorkspace};
pub use state::{StateLayout, rest_state};

use nalgebra::DMatrix;

/// A continuous-time model ẋ = f(x, u) with its first derivatives.
///
/// Evaluation is allocation-free: scratch memory lives in a
/// [`Dynamics::Workspace`] created once per thread with
/// [`Dynamics::new_workspace`]. Lengths are checked by the callers (the
/// integrator and the OCP), so `eval*` assume `x.len() == nx()`,
/// `u.len() == nu()`.
pub trait Dynamics: Send + Sync {
    /// Scratch memory for one evaluation at a time.
    type Workspace: Send;
    /// State dimension.
    fn nx(&self) -> usize;
    /// Input dimension.
    fn nu(&self) -> usize;
    /// Fresh scratch memory.
    fn new_workspace(&self) -> Self::Workspace;
    /// ẋ = f(x, u) into `xdot`.
    fn eval(&self, ws: &mut Self::Workspace, x: &[f64], u: &[f64], xdot: &mut [f64]);
    /// ẋ = f(x, u) into `xdot`, ∂f/∂x (nx×nx) into `dfdx` and ∂f/∂u (nx×nu)
    /// into `dfdu` (both pre-sized by the caller; every entry is overwritten).
    fn eval_with_jacobians(
        &self,
        ws: &mut Self::Workspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut DMatrix<f64>,
        dfdu: &mut DMatrix<f64>,
    );
    /// [`Dynamics::eval_with_jacobians`] that writes only the structural
    /// non-zeros of [`Dynamics::jacobian_pattern`] into `dfdx` and `dfdu`,
    /// leaving their other entries as they are: for callers that keep those
    /// zero and read only the pattern (the RK4 sensitivities), so that
    /// nothing clears the whole matrices at every evaluation. The default
    /// writes every entry.
    fn eval_with_pattern_jacobians(
        &self,
        ws: &mut Self::Workspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut DMatrix<f64>,
        dfdu: &mut DMatrix<f64>,
    ) {
        self.eval_with_jacobians(ws, x, u, xdot, dfdx, dfdu);
    }
    /// Number of arm joints n (q = x[0..n]).
    fn dof(&self) -> usize;
    /// Second derivatives contracted with weights: Σ_c w_c ∇²f_c(x, u) over
    /// z = (x, u), written into `out` ((nx+nu)×(nx+nu), full symmetric, every
    /// entry overwritten). `weights` has nx entries. Returns `false` when the
    /// model has no second derivatives (the default), in which case the OCP
    /// falls back to a quasi-Newton Hessian.
    fn hessian_contraction(
        &self,
        ws: &mut Self::Workspace,
        x: &[f64],
        u: &[f64],
        weights: &[f64],
        out: &mut DMatrix<f64>,
    ) -> bool {
        let _ = (ws, x, u, weights, out);
        false
    }
    /// Number of floats that [`Dynamics::save_point`] keeps of one evaluation
    /// with Jacobians: what ∇²f at a point shares with ∂f there (for
    /// [`SetupModel`], J and R_b of the beam frame), so that the RK4 Hessian
    /// at the point of a taped forward pass does not compute it again
    /// ([`crate::integrator::Rk4::tape_hessian`]). The default keeps nothing.
    fn saved_point_len(&self) -> usize {
        0
    }
    /// Right after [`Dynamics::eval_with_jacobians`] with `ws`: what
    /// [`Dynamics::hessian_contraction_saved`] needs of that point into
    /// `saved` ([`Dynamics::saved_point_len`] entries).
    fn save_point(&self, ws: &Self::Workspace, saved: &mut [f64]) {
        let _ = (ws, saved);
    }
    /// [`Dynamics::hessian_contraction`] at (x, u) from what
    /// [`Dynamics::save_point`] kept there: the same values. The default
    /// ignores `saved`.
    fn hessian_contraction_saved(
        &self,
        ws: &mut Self::Workspace,
        saved: &[f64],
        x: &[f64],
        u: &[f64],
        weights: &[f64],
        out: &mut DMatrix<f64>,
    ) -> bool {
        let _ = saved;
        self.hessian_contraction(ws, x, u, weights, out)
    }
    /// Structural non-zeros of ∂f/∂x and ∂f/∂u (entries outside it are zero at
    /// every (x, u)), declared once per model: the integrator skips the other
    /// entries when propagating sensitivities, and the OCP's sparsity of the RK4
    /// step is derived from it ([`crate::integrator::Rk4::step_pattern`]). The
    /// default (dense) is always correct.
    fn jacobian_pattern(&self) -> JacobianPattern {
        JacobianPattern::dense(self.nx(), self.nu())
    }
    /// Structural non-zeros (i, j) over z = (x, u) of the contraction
    /// Σ_c w_c ∇²f_c of [`Dynamics::hessian_contraction`] (entries outside it
    /// are zero at every (x, u) and for all weights), declared once per model:
    /// the RK4 second-order adjoint only carries the variables that appear in
    /// it ([`crate::integrator::Rk4::step_hessian`]). The default (dense) is
    /// always correct; an empty pattern declares f affine (its Hessian is zero
    /// without a call to the contraction).
    fn hessian_pattern(&self) -> Vec<(usize, usize)> {
        let nz = self.nx() + self.nu();
        (0..nz).flat_map(|i| (0..nz).map(move |j| (i, j))).collect()
    }
    /// Rows of f that are an exact double integrator, declared once per
    /// model (a model-specific structural hint): for i < n, ẋ[position + i] =
    /// x[velocity + i] and ẋ[velocity + i] = u[input + i], with coefficient 1
    /// and nothing else in those rows. The stage sensitivities of those rows
    /// are then known scalars times identities, and the RK4 second-order
    /// adjoint contracts ∇²f by n×n blocks instead of entry by entry
    /// ([`crate::integrator::Rk4::step_hessian`]). It must agree with
    /// [`Dynamics::jacobian_pattern`] (else it is ignored). The default
    /// (`None`) is always correct.
    fn double_integrator(&self) -> Option<DoubleIntegrator> {
        None
    }
    /// With u = 0 from the state `x` for `horizon` s more, simulated at the
    /// step `dt` (s): the beam alone, if the arm is at rest (its remaining
    /// motion within [`REST_TRAVEL`] and [`REST_VELOCITY_CHANGE`]), which the
    /// simulator then integrates instead of the whole model
    /// ([`crate::execution::simulate`]). The default (`None`) always
    /// integrates the whole model.
    fn at_rest(&self, x: &[f64], horizon: f64, dt: f64) -> Option<RestingBeam> {
        let _ = (x, horizon, dt);
        None
    }
}

/// Where a model's exact double integrator lives ([`Dynamics::double_integrator`]):
/// positions x[position..position + n], velocities x[velocity..velocity + n]
/// and their inputs u[input..input + n] (accelerations).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DoubleIntegrator {
    /// Number of integrated coordinates n (the arm's joints).
    pub n: usize,
    /// Index of the first position in x.
    pub position: usize,
    /// Index of the first velocity in x.
    pub velocity: usize,
    /// Index of the first acceleration in u.
    pub input: usize,
}

/// Structural non-zeros of a model's Jacobians, as (row, column) pairs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JacobianPattern {
    /// Entries of ∂f/∂x (nx×nx) that may be non-zero.
    pub dfdx: Vec<(usize, usize)>,
    /// Entries of ∂f/∂u (nx×nu) that may be non-zero.
    pub dfdu: Vec<(usize, usize)>,
}

impl JacobianPattern {
    /// Every entry may be non-zero.
    pub fn dense(nx: usize, nu: usize) -> Self {
        let all = |cols: usize| {
            (0..nx)
                .flat_map(|r| (0..cols).map(move |c| (r, c)))
                .collect()
        };
        Self {
            dfdx: all(nx),
            dfdu: all(nu),
        }
    }
}

/// A model that carries the beam angle θ in its state, so that residual
/// vibration can be measured on it ([`crate::execution::residual_of`]).
pub trait BeamPlant: Dynamics {
    /// Index of θ in the state x, rad.
    fn theta_index(&self) -> usize;
    /// Rest angle θ*(R_b(q)) for an arm at rest at q, rad.
    fn equilibrium_at(&self, q: &[f64]) -> Result<f64, ModelError>;
}
