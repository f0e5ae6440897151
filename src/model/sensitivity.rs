//! The setup with the sensitivities of the beam angle to its parameters, for
//! planning motions that are insensitive to the beam's natural frequency
//! (sensitivity formulation of robust planning).
//!
//! # Model
//! Eq. (6) reads θ̈ = −2ζω_n θ̇ − ω_n² θ + φ(q, q̇, q̈, θ), where φ collects
//! the terms of the arm's motion (they do not depend on ω_n or ζ). For a
//! parameter p ∈ {ω_n, ζ} the sensitivity S_p = ∂θ/∂p along a fixed arm motion
//! obeys the variational equation
//!
//! S̈_p = a S_p + b Ṡ_p + f_p,  a = ∂θ̈/∂θ = −ω_n² + ∂φ/∂θ,  b = ∂θ̈/∂θ̇ = −2ζω_n,
//!
//! f_ω = ∂θ̈/∂ω_n = −2ζθ̇ − 2ω_n θ,  f_ζ = ∂θ̈/∂ζ = −2ω_n θ̇.
//!
//! The state is x = [q, θ, S_1..S_P, q̇, θ̇, Ṡ_1..Ṡ_P]
//! ([`StateLayout::sensitivity`]) with S_1 = S_ω and, if enabled, S_2 = S_ζ;
//! u = q̈ and ẋ = [q̇, θ̇, Ṡ, u, θ̈, S̈]. The motion starts at rest at every
//! parameter value, so S_ω(0) = ∂θ*/∂ω_n(R_b(q0)), S_ζ(0) = 0 and Ṡ(0) = 0.
//!
//! # Rest angle
//! θ* solves 0 = −ω_n² θ* + φ(rest, θ*), so by the implicit function theorem
//! ∂θ*/∂ω_n = −(∂θ̈/∂ω_n)/(∂θ̈/∂θ) = 2ω_n θ*/a* (a* = ∂θ̈/∂θ at rest, < 0 at a
//! stable rest) and ∂θ*/∂ζ = 0 ([`equilibrium_sensitivity`]). A beam at rest at
//! t_f to first order over the parameter has S(t_f) = ∂θ*/∂p, Ṡ(t_f) = 0.
//!
//! # Derivatives
//! The Jacobian of row S̈_p needs ∇a = ∂²θ̈/∂θ∂z over z = (q, θ, q̇, θ̇, u),
//! the θ row of ∇²θ̈ ([`PendulumHessian::theta_row`]); the kinematics of {b}
//! is evaluated once and shared by θ̈ and the S̈ rows. The Hessian
//! contraction with weights λ_θ (row θ̈) and λ_p (rows S̈_p) is
//!
//! λ_θ ∇²θ̈ + (Σ_p λ_p S_p) ∇²a + Σ_p λ_p (e_{S_p} ∇aᵀ + ∇a e_{S_p}ᵀ),
//!
//! where ∇²a holds the third derivatives of θ̈ with one θ-derivative
//! ([`PendulumHessian::theta_derivative_hessian`]); f_p and b S_p are linear and
//! add nothing.

use super::setup::{check_chain, equilibrium_on_chain, rotation_on_chain, theta_ddot_gradient_at};
use super::{
    BeamPlant, Dynamics, FrameMotion, JacobianPattern, ModelError, Pendulum, PendulumPoint,
    SetupWorkspace, StateLayout,
};
use crate::kinematics::Chain;
use nalgebra::{DMatrix, Matrix3};

/// ∂θ*/∂ω_n of the rest angle θ*(R_b) of `pendulum` with {b} at rest with
/// orientation `rotation`, rad per rad/s (see the module docs; ∂θ*/∂ζ = 0).
///
/// Errors: as [`Pendulum::equilibrium`].
pub fn equilibrium_sensitivity(
    pendulum: &Pendulum,
    rotation: &Matrix3<f64>,
) -> Result<f64, ModelError> {
    let theta = pendulum.equilibrium(rotation)?;
    let (_, p) = pendulum.theta_ddot_with_partials(theta, 0.0, &FrameMotion::at_rest(*rotation));
    // equilibrium() guarantees a stable rest, ∂θ̈/∂θ < 0.
    Ok(2.0 * pendulum.params.omega_n * theta / p.theta)
}

/// The parameters whose sensitivities a [`SensitivitySetup`] carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensitivityParameter {
    /// The natural frequency ω_n (S in rad per rad/s).
    OmegaN,
    /// The damping ratio ζ (S in rad per unit ζ).
    Zeta,
}

/// The arm and the beam with S_ω = ∂θ/∂ω_n (and optionally S_ζ = ∂θ/∂ζ)
/// driven by the same arm motion (see the module docs).
#[derive(Debug, Clone)]
pub struct SensitivitySetup {
    /// Kinematics of the arm to the beam frame {b}.
    pub chain: Chain,
    /// The beam.
    pub pendulum: Pendulum,
    /// Whether S_ζ is carried after S_ω.
    zeta: bool,
}

/// Scratch memory of [`SensitivitySetup`].
#[derive(Debug, Clone)]
pub struct SensitivityWorkspace {
    setup: SetupWorkspace,
    /// ∇a = ∂²θ̈/∂θ∂z over z = (q, θ, q̇, θ̇, u) (3n + 2).
    row: Vec<f64>,
    /// ∇²θ̈ over z, (3n + 2)².
    hessian: DMatrix<f64>,
    /// (Σ_p λ_p S_p)·∇²a over z, (3n + 2)².
    derivative: DMatrix<f64>,
}

impl SensitivitySetup {
    /// The setup of `chain` and `pendulum` with S_ω.
    ///
    /// Errors: an empty chain or invalid beam parameters.
    pub fn new(chain: Chain, pendulum: Pendulum) -> Result<Self, ModelError> {
        check_chain(&chain)?;
        pendulum.params.validate()?;
        Ok(Self {
            chain,
            pendulum,
            zeta: false,
        })
    }
    /// This model with S_ζ = ∂θ/∂ζ carried after S_ω.
    pub fn with_zeta(mut self) -> Self {
        self.zeta = true;
        self
    }
    /// The parameters of S_1..S_P, in state order.
    pub fn parameters(&self) -> &'static [SensitivityParameter] {
        const BOTH: [SensitivityParameter; 2] =
            [SensitivityParameter::OmegaN, SensitivityParameter::Zeta];
        if self.zeta { &BOTH } else { &BOTH[..1] }
    }
    /// The state layout x = [q, θ, S_1..S_P, q̇, θ̇, Ṡ_1..Ṡ_P].
    pub fn layout(&self) -> StateLayout {
        StateLayout::sensitivity(self.chain.dof(), self.parameters().len())
    }
    /// Index of S_p (p-th of [`Self::parameters`]) in x; Ṡ_p is at
    /// `layout().dtheta_of(1 + p)`.
    pub fn sensitivity_index(&self, p: usize) -> usize {
        self.layout().theta_of(1 + p)
    }
    /// ∂θ*/∂p of each parameter for the arm at rest at q (rad per unit of p):
    /// [∂θ*/∂ω_n] or [∂θ*/∂ω_n, 0].
    pub fn equilibrium_sensitivities_at(&self, q: &[f64]) -> Result<Vec<f64>, ModelError> {
        let omega = equilibrium_sensitivity(&self.pendulum, &rotation_on_chain(&self.chain, q)?)?;
        Ok(self
            .parameters()
            .iter()
            .map(|p| match p {
                SensitivityParameter::OmegaN => omega,
                SensitivityParameter::Zeta => 0.0,
            })
            .collect())
    }
    /// The rest state [q, θ*, ∂θ*/∂p.., 0, 0, 0..] at q (rad): at rest for
    /// every value of the parameters.
    pub fn rest_state(&self, q: &[f64]) -> Result<Vec<f64>, ModelError> {
        let s = self.layout();
        let theta = equilibrium_on_chain(&self.chain, &self.pendulum, q)?;
        let sens = self.equilibrium_sensitivities_at(q)?;
        let mut x = vec![0.0; s.nx()];
        x[s.q()].copy_from_slice(q);
        x[s.theta_of(0)] = theta;
        x[s.theta_of(1)..s.theta_of(1) + sens.len()].copy_from_slice(&sens);
        Ok(x)
    }
    /// f_p = ∂θ̈/∂p and its partials (∂f_p/∂θ, ∂f_p/∂θ̇).
    fn forcing(&self, p: SensitivityParameter, theta: f64, theta_dot: f64) -> (f64, f64, f64) {
        let (wn, zeta) = (self.pendulum.params.omega_n, self.pendulum.params.zeta);
        match p {
            SensitivityParameter::OmegaN => (
                -2.0 * zeta * theta_dot - 2.0 * wn * theta,
                -2.0 * wn,
                -2.0 * zeta,
            ),
            SensitivityParameter::Zeta => (-2.0 * wn * theta_dot, 0.0, -2.0 * wn),
        }
    }
}

impl BeamPlant for SensitivitySetup {
    /// θ of the beam (n).
    fn theta_index(&self) -> usize {
        self.layout().theta_of(0)
    }
    fn equilibrium_at(&self, q: &[f64]) -> Result<f64, ModelError> {
        equilibrium_on_chain(&self.chain, &self.pendulum, q)
    }
}

impl Dynamics for SensitivitySetup {
    type Workspace = SensitivityWorkspace;
    fn nx(&self) -> usize {
        self.layout().nx()
    }
    fn nu(&self) -> usize {
        self.chain.dof()
    }
    fn dof(&self) -> usize {
        self.chain.dof()
    }
    fn new_workspace(&self) -> SensitivityWorkspace {
        let nz = 3 * self.chain.dof() + 2;
        SensitivityWorkspace {
            setup: SetupWorkspace::new(self.chain.dof()),
            row: vec![0.0; nz],
            hessian: DMatrix::zeros(nz, nz),
            derivative: DMatrix::zeros(nz, nz),
        }
    }
    fn eval(&self, ws: &mut SensitivityWorkspace, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        let s = self.layout();
        s.kinematic_rows(x, u, xdot);
        let (q, dq) = (&x[s.q()], &x[s.dq_range()]);
        let kin = &mut ws.setup.kinematics;
        let (theta, theta_dot) = (x[s.theta_of(0)], x[s.dtheta_of(0)]);
        let (value, a) = if self.chain.forward(q, dq, u, kin).is_ok() {
            let motion = FrameMotion::from_kinematics(kin, self.pendulum.acceleration);
            let (v, p) = self
                .pendulum
                .theta_ddot_with_partials(theta, theta_dot, &motion);
            (v, p.theta)
        } else {
            (f64::NAN, f64::NAN)
        };
        xdot[s.dtheta_of(0)] = value;
        let b = -2.0 * self.pendulum.params.zeta * self.pendulum.params.omega_n;
        for (p, &param) in self.parameters().iter().enumerate() {
            let (is, ids) = (s.theta_of(1 + p), s.dtheta_of(1 + p));
            let (f, _, _) = self.forcing(param, theta, theta_dot);
            xdot[ids] = a * x[is] + b * x[ids] + f;
        }
    }
    fn eval_with_jacobians(
        &self,
        ws: &mut SensitivityWorkspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut DMatrix<f64>,
        dfdu: &mut DMatrix<f64>,
    ) {
        let s = self.layout();
        let n = s.n;
        s.kinematic_rows(x, u, xdot);
        let (q, dq) = (&x[s.q()], &x[s.dq_range()]);
        let (it, r) = (s.theta_of(0), s.dtheta_of(0));
        let (theta, theta_dot) = (x[it], x[r]);
        let SensitivityWorkspace { setup: w, row, .. } = ws;
        let ok = self
            .chain
            .forward_with_derivatives(q, dq, u, &mut w.kinematics, &mut w.derivatives)
            .is_ok()
            && {
                let point = PendulumPoint {
                    jacobian: &w.kinematics.jacobian,
                    rotation: &w.kinematics.rotation,
                    theta,
                    theta_dot,
                    dq,
                    ddq: u,
                };
                w.hessian.theta_row(&self.pendulum, &point, row).is_ok()
            };
        let (value, a, b) = if ok {
            theta_ddot_gradient_at(&self.pendulum, w, theta, theta_dot)
        } else {
            for g in [&mut w.grad_q, &mut w.grad_dq, &mut w.grad_ddq, row] {
                g.fill(f64::NAN);
            }
            (f64::NAN, f64::NAN, f64::NAN)
        };
        xdot[r] = value;
        dfdx.as_mut_slice().fill(0.0);
        dfdu.as_mut_slice().fill(0.0);
        let dq0 = s.dq();
        for i in 0..dq0 {
            dfdx[(i, dq0 + i)] = 1.0;
        }
        for j in 0..n {
            dfdu[(dq0 + j, j)] = 1.0;
            dfdx[(r, j)] = w.grad_q[j];
            dfdx[(r, dq0 + j)] = w.grad_dq[j];
            dfdu[(r, j)] = w.grad_ddq[j];
        }
        dfdx[(r, it)] = a;
        dfdx[(r, r)] = b;
        for (p, &param) in self.parameters().iter().enumerate() {
            let (is, ids) = (s.theta_of(1 + p), s.dtheta_of(1 + p));
            let sp = x[is];
            let (f, f_theta, f_theta_dot) = self.forcing(param, theta, theta_dot);
            xdot[ids] = a * sp + b * x[ids] + f;
            // ∂(a S_p)/∂z = S_p ∇a, scattered from z = (q, θ, q̇, θ̇, u).
            for (i, g) in row.iter().enumerate() {
                let c = s.beam_point_index(0, i);
                if c < s.nx() {
                    dfdx[(ids, c)] = sp * g;
                } else {
                    dfdu[(ids, c - s.nx())] = sp * g;
                }
            }
            dfdx[(ids, it)] += f_theta;
            dfdx[(ids, r)] += f_theta_dot;
            dfdx[(ids, is)] = a;
            dfdx[(ids, ids)] = b;
        }
    }
    /// The arm: q̇ = dq/dt, u = dq̇/dt (the sensitivities are not part of it).
    fn double_integrator(&self) -> Option<super::DoubleIntegrator> {
        Some(self.layout().double_integrator())
    }
    fn jacobian_pattern(&self) -> JacobianPattern {
        let s = self.layout();
        let (n, dq0, nx) = (s.n, s.dq(), s.nx());
        let mut dfdx: Vec<(usize, usize)> = (0..dq0).map(|i| (i, dq0 + i)).collect();
        let mut dfdu: Vec<(usize, usize)> = (0..n).map(|j| (dq0 + j, j)).collect();
        // Row θ̈ and rows S̈_p: every entry of z = (q, θ, q̇, θ̇, u); S̈_p also
        // (S_p, Ṡ_p).
        for b in 0..s.beams {
            let row = s.dtheta_of(b);
            for i in 0..3 * n + 2 {
                match s.beam_point_index(0, i) {
                    c if c < nx => dfdx.push((row, c)),
                    c => dfdu.push((row, c - nx)),
                }
            }
            if b > 0 {
                dfdx.push((row, s.theta_of(b)));
                dfdx.push((row, row));
            }
        }
        JacobianPattern { dfdx, dfdu }
    }
    /// λ_θ ∇²θ̈ + (Σ_p λ_p S_p) ∇²a + Σ_p λ_p (e_{S_p} ∇aᵀ + ∇a e_{S_p}ᵀ) over
    /// (x, u), exact (module docs); NaN if the kinematics rejects q.
    fn hessian_contraction(
        &self,
        ws: &mut SensitivityWorkspace,
        x: &[f64],
        u: &[f64],
        weights: &[f64],
        out: &mut DMatrix<f64>,
    ) -> bool {
        let s = self.layout();
        let n = s.n;
        out.fill(0.0);
        let SensitivityWorkspace {
            setup,
            hessian: h,
            derivative: d,
            ..
        } = ws;
        let SetupWorkspace {
            kinematics: kin,
            hessian,
            ..
        } = setup;
        if self.chain.pose_jacobian(&x[s.q()], kin).is_err() {
            out.fill(f64::NAN);
            return true;
        }
        let point = PendulumPoint {
            jacobian: &kin.jacobian,
            rotation: &kin.rotation,
            theta: x[s.theta_of(0)],
            theta_dot: x[s.dtheta_of(0)],
            dq: &x[s.dq_range()],
            ddq: u,
        };
        let sigma: f64 = (0..self.parameters().len())
            .map(|p| weights[s.dtheta_of(1 + p)] * x[s.theta_of(1 + p)])
            .sum();
        let ok = hessian.hessian(&self.pendulum, &point, 1.0, h).is_ok()
            && hessian
                .theta_derivative_hessian(&self.pendulum, &point, sigma, d)
                .is_ok();
        if !ok {
            out.fill(f64::NAN);
            return true;
        }
        let lambda = weights[s.dtheta_of(0)];
        let nz = h.nrows();
        for i in 0..nz {
            let mi = s.beam_point_index(0, i);
            for j in 0..nz {
                out[(mi, s.beam_point_index(0, j))] = lambda * h[(i, j)] + d[(i, j)];
            }
        }
        // λ_p ∂a/∂z in row and column S_p (∇a is the θ row of ∇²θ̈).
        for p in 0..self.parameters().len() {
            let (is, lp) = (s.theta_of(1 + p), weights[s.dtheta_of(1 + p)]);
            for i in 0..nz {
                let mi = s.beam_point_index(0, i);
                let v = lp * h[(n, i)];
                out[(is, mi)] += v;
                out[(mi, is)] += v;
            }
        }
        true
    }
}
