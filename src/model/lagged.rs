//! A plant whose joint velocity loop lags its reference: for studying plans
//! made with the ideal [`super::SetupModel`] under model mismatch.
//!
//! The robot integrates the planned accelerations u into a reference velocity
//! v_r (v̇_r = u) and tracks it through a first-order lag of time constant τ:
//! q̈ = (v_r − q̇)/τ. The beam is driven by that q̈. As τ → 0 it tends to the
//! ideal setup model.
//!
//! State x = [q, θ, q̇, θ̇, v_r] (nx = 3n + 2), u = planned q̈ (nu = n),
//! ẋ = [q̇, θ̇, (v_r − q̇)/τ, θ̈, u]. The first 2n + 2 entries have the
//! [`super::SetupModel`] layout, so θ is at index n ([`BeamPlant::theta_index`])
//! and a plan's x0 maps with [`LaggedSetup::state_from_setup`]: v_r(0) = q̇(0)
//! (the velocity loop in steady state at the start).
//!
//! The lag makes the ODE stiff for small τ: fixed-step RK4 is stable only for
//! steps below ≈ 2.78 τ, so simulate with `SimulationOptions::dt` ≤ τ (e.g.
//! τ = 10 ms works at the default 1 ms; τ = 1 ms needs dt ≤ 0.5 ms).

use super::setup::{
    check_chain, equilibrium_on_chain, theta_ddot_gradient_on_chain, theta_ddot_on_chain,
};
use super::{
    BeamPlant, Dynamics, JacobianPattern, ModelError, Pendulum, SetupWorkspace, StateLayout,
};
use crate::kinematics::Chain;
use nalgebra::DMatrix;

/// The setup with a first-order velocity-loop lag (see the module docs).
#[derive(Debug, Clone)]
pub struct LaggedSetup {
    /// Kinematics of the arm to the beam frame {b}.
    pub chain: Chain,
    /// The beam.
    pub pendulum: Pendulum,
    /// Time constant τ of the velocity loop, s (> 0).
    pub time_constant: f64,
}

impl LaggedSetup {
    /// Validated plant (chain dof ≥ 1, valid beam, τ finite and > 0).
    pub fn new(chain: Chain, pendulum: Pendulum, time_constant: f64) -> Result<Self, ModelError> {
        check_chain(&chain)?;
        pendulum.params.validate()?;
        if !(time_constant.is_finite() && time_constant > 0.0) {
            return Err(ModelError::InvalidParameter {
                name: "time_constant tau [s]",
                value: time_constant,
                reason: "must be finite and > 0",
            });
        }
        Ok(Self {
            chain,
            pendulum,
            time_constant,
        })
    }

    /// The setup-model part of the state, x[0..2n+2] = [q, θ, q̇, θ̇].
    pub fn layout(&self) -> StateLayout {
        StateLayout::beam(self.chain.dof())
    }

    /// Offset of v_r in x (after the setup-model part).
    fn vr(&self) -> usize {
        self.layout().nx()
    }

    /// Map a setup-model state [q, θ, q̇, θ̇] to [q, θ, q̇, θ̇, v_r = q̇].
    pub fn state_from_setup(&self, x: &[f64]) -> Result<Vec<f64>, ModelError> {
        let s = self.layout();
        s.check("setup state x", x)?;
        let mut out = Vec::with_capacity(self.nx());
        out.extend_from_slice(x);
        out.extend_from_slice(&x[s.dq_range()]);
        Ok(out)
    }

    /// The rest state [q0, θ*(R_b(q0)), 0, 0, v_r = 0] ([`super::rest_state`],
    /// the velocity loop in steady state).
    pub fn rest_state(&self, q0: &[f64]) -> Result<Vec<f64>, ModelError> {
        self.state_from_setup(&super::rest_state(&self.chain, &self.pendulum, q0)?)
    }

    /// θ*(R_b(q)) for a rest configuration q.
    pub fn equilibrium_at(&self, q: &[f64]) -> Result<f64, ModelError> {
        equilibrium_on_chain(&self.chain, &self.pendulum, q)
    }

    fn fill_kinematic_rows(&self, ws: &mut SetupWorkspace, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        let s = self.layout();
        let (dq0, vr) = (s.dq(), self.vr());
        let inv_tau = 1.0 / self.time_constant;
        xdot[s.q()].copy_from_slice(&x[s.dq_range()]);
        xdot[s.theta_index()] = x[s.dtheta_index()];
        for i in 0..s.n {
            ws.ddq[i] = (x[vr + i] - x[dq0 + i]) * inv_tau;
        }
        xdot[s.dq_range()].copy_from_slice(&ws.ddq);
        xdot[vr..].copy_from_slice(u);
    }
}

impl BeamPlant for LaggedSetup {
    fn theta_index(&self) -> usize {
        self.layout().theta_index()
    }
    fn equilibrium_at(&self, q: &[f64]) -> Result<f64, ModelError> {
        LaggedSetup::equilibrium_at(self, q)
    }
}

impl Dynamics for LaggedSetup {
    type Workspace = SetupWorkspace;
    fn nx(&self) -> usize {
        self.vr() + self.chain.dof()
    }
    fn nu(&self) -> usize {
        self.chain.dof()
    }
    fn dof(&self) -> usize {
        self.chain.dof()
    }
    fn new_workspace(&self) -> SetupWorkspace {
        SetupWorkspace::new(self.chain.dof())
    }
    fn eval(&self, ws: &mut SetupWorkspace, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        let s = self.layout();
        self.fill_kinematic_rows(ws, x, u, xdot);
        let (q, dq) = (&x[s.q()], &x[s.dq_range()]);
        xdot[s.dtheta_index()] = theta_ddot_on_chain(
            &self.chain,
            &self.pendulum,
            q,
            dq,
            &ws.ddq,
            x[s.theta_index()],
            x[s.dtheta_index()],
        );
    }
    fn eval_with_jacobians(
        &self,
        ws: &mut SetupWorkspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut DMatrix<f64>,
        dfdu: &mut DMatrix<f64>,
    ) {
        let s = self.layout();
        let (n, it, r, dq0, vr) = (s.n, s.theta_index(), s.dtheta_index(), s.dq(), self.vr());
        let inv_tau = 1.0 / self.time_constant;
        self.fill_kinematic_rows(ws, x, u, xdot);
        // Moving the Vec out and back does not allocate.
        let ddq = std::mem::take(&mut ws.ddq);
        let (q, dq) = (&x[s.q()], &x[s.dq_range()]);
        let (value, d_theta, d_theta_dot) =
            theta_ddot_gradient_on_chain(&self.chain, &self.pendulum, ws, q, dq, &ddq, x[it], x[r]);
        ws.ddq = ddq;
        xdot[r] = value;
        dfdx.as_mut_slice().fill(0.0);
        dfdu.as_mut_slice().fill(0.0);
        for i in 0..=n {
            dfdx[(i, dq0 + i)] = 1.0;
        }
        for j in 0..n {
            dfdx[(dq0 + j, dq0 + j)] = -inv_tau;
            dfdx[(dq0 + j, vr + j)] = inv_tau;
            dfdu[(vr + j, j)] = 1.0;
            // q̈ = (v_r − q̇)/τ inside θ̈.
            dfdx[(r, j)] = ws.grad_q[j];
            dfdx[(r, dq0 + j)] = ws.grad_dq[j] - ws.grad_ddq[j] * inv_tau;
            dfdx[(r, vr + j)] = ws.grad_ddq[j] * inv_tau;
        }
        dfdx[(r, it)] = d_theta;
        dfdx[(r, r)] = d_theta_dot;
    }
    /// The loop still lags until q̇ has caught up with v_r.
    fn at_rest(&self, x: &[f64], horizon: f64, dt: f64) -> Option<super::RestingBeam> {
        let (s, vr) = (self.layout(), self.vr());
        super::rest::RemainingMotion::lagging(
            &x[s.dq_range()],
            &x[vr..vr + s.n],
            self.time_constant,
            horizon,
            dt,
        )
        .resting_beam(&self.chain, &self.pendulum, x)
    }
    fn jacobian_pattern(&self) -> JacobianPattern {
        let s = self.layout();
        let (n, r, dq0, vr) = (s.n, s.dtheta_index(), s.dq(), self.vr());
        let mut dfdx: Vec<(usize, usize)> = (0..=n).map(|i| (i, dq0 + i)).collect();
        for j in 0..n {
            dfdx.push((dq0 + j, dq0 + j));
            dfdx.push((dq0 + j, vr + j));
        }
        dfdx.extend((0..self.nx()).map(|c| (r, c)));
        let dfdu = (0..n).map(|j| (vr + j, j)).collect();
        JacobianPattern { dfdx, dfdu }
    }
}
