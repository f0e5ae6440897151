//! The settle time of a simulation with the arm at rest: only the beam moves
//! ([`super::Dynamics::at_rest`], used by [`crate::execution::simulate`]).
//!
//! After t_f the input is u = 0. Once the arm has (numerically) stopped, the
//! frame {b} is at rest at q_s: R_b = R_b(q_s) and a = ω = ω̇ = 0 are constant,
//! so eq. (6) reduces to the autonomous pendulum
//! θ̈ = −2ζω_n θ̇ − ω_n² θ + (1/l) e'(θ)·g with e' = R_b[−sin θ, cos θ, 0]ᵀ,
//! and one RK4 step of (θ, θ̇) replaces a step of the whole setup model (no
//! kinematics per stage). The RK4 arithmetic on the (θ, θ̇) rows is the full
//! model's, so the only difference is the arm motion that is neglected.
//!
//! When is the arm at rest? With u = 0 each plant bounds the arm motion still to
//! come in the remaining time T (`RemainingMotion`): how far q can
//! travel and how much q̇ can still change (an acceleration of {b} excites the
//! beam, a slow drift at constant q̇ only moves θ*):
//! - ideal velocity tracking (q̈ = u): q̇ stays at q̇(t), travel ≤ max_j |q̇_j| T,
//!   no velocity change (an optimum ends with q̇_N = 0 up to the solver's
//!   tolerance);
//! - lagging loop (v̇_r = 0, q̈ = (v_r − q̇)/τ): e = q̇ − v_r decays by the RK4
//!   factor R(−dt/τ) ∈ [0, 1) per step (dt ≤ τ), so the velocity change is
//!   ≤ max_j |e_j| and travel ≤ max_j (|v_r,j| T + |e_j| dt/(1 − R)) ≤
//!   max_j (|v_r,j| T + 2τ|e_j|); while the loop still lags, the whole plant is
//!   integrated.
//!
//! The arm is frozen once both bounds are below [`REST_TRAVEL`] and
//! [`REST_VELOCITY_CHANGE`]: θ, θ* and the residual vibration then differ from
//! the full simulation by the beam's response to that neglected motion.

use super::{FrameMotion, Pendulum, StateLayout};
use crate::integrator::Rk4;
use crate::kinematics::{Chain, FrameKinematics};

/// Largest remaining arm travel (rad for revolute, m for prismatic joints) for
/// which the settle time integrates the beam alone with {b} at rest.
pub const REST_TRAVEL: f64 = 1e-8;

/// Largest remaining change of any joint velocity (rad/s or m/s) for which the
/// settle time integrates the beam alone with {b} at rest.
pub const REST_VELOCITY_CHANGE: f64 = 1e-9;

/// Bounds on the arm motion still to come with u = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RemainingMotion {
    /// max_j of how far joint j can still travel, rad or m.
    pub travel: f64,
    /// max_j of how much q̇_j can still change, rad/s or m/s.
    pub velocity_change: f64,
}

/// The beam with its frame at rest: the state indices of (θ, θ̇), the
/// pendulum and the constant motion of {b} (R_b(q_s), a = ω = ω̇ = 0).
#[derive(Debug, Clone, Copy)]
pub struct RestingBeam {
    theta: usize,
    dtheta: usize,
    pendulum: Pendulum,
    motion: FrameMotion,
}

impl RestingBeam {
    /// One RK4 step of (θ, θ̇) in place in the plant state `x` (the other
    /// entries are held).
    pub fn step(&self, rk4: &Rk4, x: &mut [f64]) {
        let mut beam = [x[self.theta], x[self.dtheta]];
        rk4.step_ode(&mut beam, |_, s, d| {
            d[0] = s[1];
            d[1] = self.pendulum.theta_ddot(s[0], s[1], &self.motion);
        });
        x[self.theta] = beam[0];
        x[self.dtheta] = beam[1];
    }

    /// Index of θ in the plant state.
    pub fn theta_index(&self) -> usize {
        self.theta
    }

    /// Index of θ̇ in the plant state.
    pub fn dtheta_index(&self) -> usize {
        self.dtheta
    }

    /// The pendulum of the beam.
    pub fn pendulum(&self) -> &Pendulum {
        &self.pendulum
    }

    /// R_b(q_s): the axes of the resting frame {b} in base coordinates.
    pub fn rotation(&self) -> &nalgebra::Matrix3<f64> {
        &self.motion.rotation
    }
}

impl RemainingMotion {
    /// The beam at rest on `chain` if these bounds are within [`REST_TRAVEL`]
    /// and [`REST_VELOCITY_CHANGE`] (x in the setup layout, θ at index n).
    pub(crate) fn resting_beam(
        &self,
        chain: &Chain,
        pendulum: &Pendulum,
        x: &[f64],
    ) -> Option<RestingBeam> {
        if !(self.travel <= REST_TRAVEL && self.velocity_change <= REST_VELOCITY_CHANGE) {
            return None;
        }
        let s = StateLayout::beam(chain.dof());
        let mut kin = FrameKinematics::new(chain.dof());
        chain.pose_jacobian(&x[s.q()], &mut kin).ok()?;
        Some(RestingBeam {
            theta: s.theta_index(),
            dtheta: s.dtheta_index(),
            pendulum: *pendulum,
            motion: FrameMotion::at_rest(kin.rotation),
        })
    }

    /// Ideal velocity tracking: q̇ stays, nothing changes it.
    pub(crate) fn coasting(dq: &[f64], horizon: f64) -> Self {
        Self {
            travel: dq.iter().fold(0.0_f64, |m, v| m.max(v.abs())) * horizon,
            velocity_change: 0.0,
        }
    }

    /// A first-order velocity loop of time constant `tau` (s) with reference
    /// `vr` (constant with u = 0) simulated at `dt` (unbounded if dt > τ).
    pub(crate) fn lagging(dq: &[f64], vr: &[f64], tau: f64, horizon: f64, dt: f64) -> Self {
        let mut m = Self {
            travel: 0.0,
            velocity_change: 0.0,
        };
        if dt > tau {
            m.travel = f64::INFINITY;
            m.velocity_change = f64::INFINITY;
            return m;
        }
        for (&d, &v) in dq.iter().zip(vr) {
            let e = d - v;
            m.travel = m.travel.max(v.abs() * horizon + 2.0 * tau * e.abs());
            m.velocity_change = m.velocity_change.max(e.abs());
        }
        m
    }
}
