//! K copies of the beam driven by the same arm, for planning motions that are
//! insensitive to the beam's natural frequency (scenario formulation).
//!
//! Copy j is the pendulum of eq. (6) with ω_{n,j} = ω_n(1 + δ_j) and the
//! nominal ζ, l and acceleration variant. They share the arm, so
//! x = [q, θ_1..θ_K, q̇, θ̇_1..θ̇_K] ([`StateLayout::scenarios`]), u = q̈ and
//! ẋ = [q̇, θ̇_1..θ̇_K, u, θ̈_1..θ̈_K], θ̈_j = θ̈(q, q̇, u, θ_j, θ̇_j; ω_{n,j}).
//!
//! The copies do not interact: ∂θ̈_j/∂(θ_i, θ̇_i) = 0 for i ≠ j, and the arm
//! columns of row θ̈_j are the setup model's ([`super::SetupModel`]) with
//! pendulum j. The kinematics of {b} (and its derivatives) is evaluated once
//! per call and shared by the copies. The Hessian contraction is the sum over
//! the copies of the setup model's pendulum contraction, each scattered from
//! z = (q, θ, q̇, θ̇, u) to (q, θ_j, q̇, θ̇_j, u). With K = 1 and δ_1 = 0 every
//! result equals [`super::SetupModel`]'s bit for bit.

use super::setup::{check_chain, equilibrium_on_chain, theta_ddot_gradient_at};
use super::{
    BeamPlant, Dynamics, FrameMotion, JacobianPattern, ModelError, Pendulum, PendulumHessian,
    PendulumPoint, SetupWorkspace, StateLayout,
};
use crate::kinematics::Chain;
use nalgebra::DMatrix;

/// The arm with K beam copies at ω_n(1 + δ_j), j = 0..K.
#[derive(Debug, Clone)]
pub struct ScenarioSetup {
    /// Kinematics of the arm to the beam frame {b}.
    pub chain: Chain,
    /// The nominal beam (δ = 0).
    pub nominal: Pendulum,
    /// Relative offsets δ_j of the copies' ω_n (dimensionless, each > −1).
    offsets: Vec<f64>,
    /// Copy j: the nominal pendulum with ω_n(1 + δ_j).
    pendulums: Vec<Pendulum>,
}

/// Scratch memory of [`ScenarioSetup`].
#[derive(Debug, Clone)]
pub struct ScenarioWorkspace {
    setup: SetupWorkspace,
    /// One copy's ∇²θ̈ over z = (q, θ, q̇, θ̇, u), (3n + 2)².
    copy_hessian: DMatrix<f64>,
}

impl ScenarioSetup {
    /// Copies of `nominal` at ω_n(1 + δ_j) for each δ_j of `offsets`.
    ///
    /// Errors: an empty chain, no offsets, or an offset that makes a copy's
    /// parameters invalid (δ_j ≤ −1 or non-finite).
    pub fn new(chain: Chain, nominal: Pendulum, offsets: &[f64]) -> Result<Self, ModelError> {
        check_chain(&chain)?;
        nominal.params.validate()?;
        if offsets.is_empty() {
            return Err(ModelError::InvalidParameter {
                name: "scenario offsets",
                value: 0.0,
                reason: "at least one beam copy is needed; pass [0.0] for the nominal beam",
            });
        }
        let pendulums = offsets
            .iter()
            .map(|&d| {
                let mut params = nominal.params;
                params.omega_n *= 1.0 + d;
                Pendulum::new(params, nominal.acceleration)
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            chain,
            nominal,
            offsets: offsets.to_vec(),
            pendulums,
        })
    }
    /// Relative offsets δ_j of the copies' ω_n.
    pub fn offsets(&self) -> &[f64] {
        &self.offsets
    }
    /// The copies' pendulums (copy j at ω_n(1 + δ_j)).
    pub fn pendulums(&self) -> &[Pendulum] {
        &self.pendulums
    }
    /// Number of copies K.
    pub fn copies(&self) -> usize {
        self.pendulums.len()
    }
    /// The state layout x = [q, θ_1..θ_K, q̇, θ̇_1..θ̇_K].
    pub fn layout(&self) -> StateLayout {
        StateLayout::scenarios(self.chain.dof(), self.copies())
    }
    /// Rest angles θ*_j(R_b(q)) of every copy for the arm at rest at q, rad.
    pub fn equilibria_at(&self, q: &[f64]) -> Result<Vec<f64>, ModelError> {
        self.pendulums
            .iter()
            .map(|p| equilibrium_on_chain(&self.chain, p, q))
            .collect()
    }
    /// The rest state [q, θ*_1..θ*_K, 0, 0] at q (rad).
    pub fn rest_state(&self, q: &[f64]) -> Result<Vec<f64>, ModelError> {
        let s = self.layout();
        let theta = self.equilibria_at(q)?;
        let mut x = vec![0.0; s.nx()];
        x[s.q()].copy_from_slice(q);
        x[s.theta_of(0)..s.theta_of(0) + s.beams].copy_from_slice(&theta);
        Ok(x)
    }
    /// The copy with the smallest |δ_j| (the nominal one when δ = 0 is present).
    pub fn nominal_copy(&self) -> usize {
        let mut best = 0;
        for (j, d) in self.offsets.iter().enumerate() {
            if d.abs() < self.offsets[best].abs() {
                best = j;
            }
        }
        best
    }
}

impl BeamPlant for ScenarioSetup {
    /// θ of the nominal copy.
    fn theta_index(&self) -> usize {
        self.layout().theta_of(self.nominal_copy())
    }
    fn equilibrium_at(&self, q: &[f64]) -> Result<f64, ModelError> {
        equilibrium_on_chain(&self.chain, &self.pendulums[self.nominal_copy()], q)
    }
}

impl Dynamics for ScenarioSetup {
    type Workspace = ScenarioWorkspace;
    fn nx(&self) -> usize {
        self.layout().nx()
    }
    fn nu(&self) -> usize {
        self.chain.dof()
    }
    fn dof(&self) -> usize {
        self.chain.dof()
    }
    fn new_workspace(&self) -> ScenarioWorkspace {
        let n = self.chain.dof();
        ScenarioWorkspace {
            setup: SetupWorkspace::new(n),
            copy_hessian: DMatrix::zeros(3 * n + 2, 3 * n + 2),
        }
    }
    fn eval(&self, _ws: &mut ScenarioWorkspace, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        let s = self.layout();
        s.kinematic_rows(x, u, xdot);
        let (q, dq) = (&x[s.q()], &x[s.dq_range()]);
        let state = self.chain.frame_state(q, dq, u);
        for (j, p) in self.pendulums.iter().enumerate() {
            xdot[s.dtheta_of(j)] = if let Ok(state) = &state {
                let motion = FrameMotion::from_state(state, p.acceleration);
                p.theta_ddot(x[s.theta_of(j)], x[s.dtheta_of(j)], &motion)
            } else {
                f64::NAN
            };
        }
    }
    fn eval_with_jacobians(
        &self,
        ws: &mut ScenarioWorkspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut DMatrix<f64>,
        dfdu: &mut DMatrix<f64>,
    ) {
        let s = self.layout();
        s.kinematic_rows(x, u, xdot);
        let (q, dq) = (&x[s.q()], &x[s.dq_range()]);
        let w = &mut ws.setup;
        let ok = self
            .chain
            .forward_with_derivatives(q, dq, u, &mut w.kinematics, &mut w.derivatives)
            .is_ok();
        dfdx.as_mut_slice().fill(0.0);
        dfdu.as_mut_slice().fill(0.0);
        let dq0 = s.dq();
        for i in 0..dq0 {
            dfdx[(i, dq0 + i)] = 1.0;
        }
        for j in 0..s.n {
            dfdu[(dq0 + j, j)] = 1.0;
        }
        for (c, p) in self.pendulums.iter().enumerate() {
            let (it, r) = (s.theta_of(c), s.dtheta_of(c));
            let (value, d_theta, d_theta_dot) = if ok {
                theta_ddot_gradient_at(p, w, x[it], x[r])
            } else {
                for g in [&mut w.grad_q, &mut w.grad_dq, &mut w.grad_ddq] {
                    g.fill(f64::NAN);
                }
                (f64::NAN, f64::NAN, f64::NAN)
            };
            xdot[r] = value;
            for j in 0..s.n {
                dfdx[(r, j)] = w.grad_q[j];
                dfdx[(r, dq0 + j)] = w.grad_dq[j];
                dfdu[(r, j)] = w.grad_ddq[j];
            }
            dfdx[(r, it)] = d_theta;
            dfdx[(r, r)] = d_theta_dot;
        }
    }
    /// The arm, shared by every copy: q̇ = dq/dt, u = dq̇/dt.
    fn double_integrator(&self) -> Option<super::DoubleIntegrator> {
        Some(self.layout().double_integrator())
    }
    fn jacobian_pattern(&self) -> JacobianPattern {
        let s = self.layout();
        let (n, dq0) = (s.n, s.dq());
        let mut dfdx: Vec<(usize, usize)> = (0..dq0).map(|i| (i, dq0 + i)).collect();
        let mut dfdu: Vec<(usize, usize)> = (0..n).map(|j| (dq0 + j, j)).collect();
        for c in 0..s.beams {
            let (it, r) = (s.theta_of(c), s.dtheta_of(c));
            dfdx.extend((0..n).map(|j| (r, j)));
            dfdx.push((r, it));
            dfdx.extend((0..n).map(|j| (r, dq0 + j)));
            dfdx.push((r, r));
            dfdu.extend((0..n).map(|j| (r, j)));
        }
        JacobianPattern { dfdx, dfdu }
    }
    /// The union of the copies' θ̈_j patterns ([`PendulumHessian::pattern`]).
    fn hessian_pattern(&self) -> Vec<(usize, usize)> {
        let s = self.layout();
        let one = PendulumHessian::pattern(s.n);
        let mut all: Vec<(usize, usize)> = (0..s.beams)
            .flat_map(|c| {
                one.iter()
                    .map(move |&(i, j)| (s.beam_point_index(c, i), s.beam_point_index(c, j)))
            })
            .collect();
        all.sort_unstable();
        all.dedup();
        all
    }
    /// Σ_j weights[θ̇_j]·∇²θ̈_j over (x, u), exact ([`PendulumHessian`]); NaN if
    /// the kinematics rejects q (non-finite).
    fn hessian_contraction(
        &self,
        ws: &mut ScenarioWorkspace,
        x: &[f64],
        u: &[f64],
        weights: &[f64],
        out: &mut DMatrix<f64>,
    ) -> bool {
        let s = self.layout();
        out.fill(0.0);
        let SetupWorkspace {
            kinematics: kin,
            hessian,
            ..
        } = &mut ws.setup;
        let h = &mut ws.copy_hessian;
        if self.chain.pose_jacobian(&x[s.q()], kin).is_err() {
            out.fill(f64::NAN);
            return true;
        }
        let mut ok = true;
        for (c, p) in self.pendulums.iter().enumerate() {
            let point = PendulumPoint {
                jacobian: &kin.jacobian,
                rotation: &kin.rotation,
                theta: x[s.theta_of(c)],
                theta_dot: x[s.dtheta_of(c)],
                dq: &x[s.dq_range()],
                ddq: u,
            };
            let scale = weights[s.dtheta_of(c)];
            if hessian.hessian(p, &point, scale, h).is_err() {
                ok = false;
                break;
            }
            let map = |i: usize| s.beam_point_index(c, i);
            for a in 0..h.nrows() {
                let ma = map(a);
                for b in 0..h.ncols() {
                    out[(ma, map(b))] += h[(a, b)];
                }
            }
        }
        if !ok {
            out.fill(f64::NAN);
        }
        true
    }
}
