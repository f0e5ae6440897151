//! The settle time of an execution with the arm at rest: only the beam moves.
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
//! come in the remaining time T ([`Settling::remaining_motion`]): how far q can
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

use crate::integrator::Rk4;
use crate::kinematics::{Chain, FrameKinematics};
use crate::model::{BeamPlant, FrameMotion, LaggedSetup, Pendulum, SetupModel, StateLayout};

/// Largest remaining arm travel (rad for revolute, m for prismatic joints) for
/// which the settle time integrates the beam alone with {b} at rest.
pub const REST_TRAVEL: f64 = 1e-8;

/// Largest remaining change of any joint velocity (rad/s or m/s) for which the
/// settle time integrates the beam alone with {b} at rest.
pub const REST_VELOCITY_CHANGE: f64 = 1e-9;

/// Bounds on the arm motion still to come with u = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct RemainingMotion {
    /// max_j of how far joint j can still travel, rad or m.
    pub travel: f64,
    /// max_j of how much q̇_j can still change, rad/s or m/s.
    pub velocity_change: f64,
}

/// The beam with its frame at rest: the state indices of (θ, θ̇), the
/// pendulum and the constant motion of {b}.
#[derive(Debug, Clone, Copy)]
pub(super) struct FrozenBeam {
    theta: usize,
    dtheta: usize,
    pendulum: Pendulum,
    motion: FrameMotion,
}

impl FrozenBeam {
    /// One RK4 step of (θ, θ̇) in place in the plant state `x`.
    pub(super) fn step(&self, rk4: &Rk4, x: &mut [f64]) {
        let mut beam = [x[self.theta], x[self.dtheta]];
        rk4.step_ode(&mut beam, |_, s, d| {
            d[0] = s[1];
            d[1] = self.pendulum.theta_ddot(s[0], s[1], &self.motion);
        });
        x[self.theta] = beam[0];
        x[self.dtheta] = beam[1];
    }
}

/// A beam plant whose arm comes to rest after the motion (see the module docs).
pub(super) trait Settling: BeamPlant {
    /// The chain to {b} and the beam.
    fn beam(&self) -> (&Chain, &Pendulum);
    /// Bounds on the arm motion in the next `horizon` s from the state `x`
    /// with u = 0, simulated at the step `dt` (s); +∞ where unknown.
    fn remaining_motion(&self, x: &[f64], horizon: f64, dt: f64) -> RemainingMotion;

    /// The frozen beam if the arm is at rest in `x` over the next `horizon` s
    /// (within [`REST_TRAVEL`] and [`REST_VELOCITY_CHANGE`]).
    fn freeze(&self, x: &[f64], horizon: f64, dt: f64) -> Option<FrozenBeam> {
        let m = self.remaining_motion(x, horizon, dt);
        if !(m.travel <= REST_TRAVEL && m.velocity_change <= REST_VELOCITY_CHANGE) {
            return None;
        }
        let (chain, pendulum) = self.beam();
        let s = StateLayout::beam(chain.dof());
        let mut kin = FrameKinematics::new(chain.dof());
        chain.pose_jacobian(&x[s.q()], &mut kin).ok()?;
        Some(FrozenBeam {
            theta: s.theta_index(),
            dtheta: s.dtheta_index(),
            pendulum: *pendulum,
            motion: FrameMotion::at_rest(kin.rotation),
        })
    }
}

/// max_j |v_j|.
fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

impl Settling for SetupModel {
    fn beam(&self) -> (&Chain, &Pendulum) {
        (&self.chain, &self.pendulum)
    }
    fn remaining_motion(&self, x: &[f64], horizon: f64, _dt: f64) -> RemainingMotion {
        RemainingMotion {
            travel: max_abs(&x[self.layout().dq_range()]) * horizon,
            velocity_change: 0.0,
        }
    }
}

impl Settling for LaggedSetup {
    fn beam(&self) -> (&Chain, &Pendulum) {
        (&self.chain, &self.pendulum)
    }
    fn remaining_motion(&self, x: &[f64], horizon: f64, dt: f64) -> RemainingMotion {
        let tau = self.time_constant;
        if dt > tau {
            return RemainingMotion {
                travel: f64::INFINITY,
                velocity_change: f64::INFINITY,
            };
        }
        let s = self.layout();
        let vr = s.nx();
        let mut m = RemainingMotion {
            travel: 0.0,
            velocity_change: 0.0,
        };
        for j in 0..s.n {
            let (v, e) = (x[vr + j], x[s.dq() + j] - x[vr + j]);
            m.travel = m.travel.max(v.abs() * horizon + 2.0 * tau * e.abs());
            m.velocity_change = m.velocity_change.max(e.abs());
        }
        m
    }
}
