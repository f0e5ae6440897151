//! The setup: arm (double integrator) + beam (pendulum), eq. (10).
//!
//! θ̈ depends on the arm through R_b(q), a(q, q̇, q̈), ω_b(q, q̇), ω̇_b(q, q̇, q̈)
//! (a = p̈_b, or p̈_b − ω_b×ṗ_b for [`BeamAcceleration::Spatial`]). Its gradient
//! with respect to (q, q̇, q̈) is the chain rule of the pendulum partials
//! ([`Pendulum::theta_ddot_with_partials`]) through the kinematics
//! ([`Chain::forward_with_derivatives`]); the rotation enters through
//! ∂R_b/∂q_j = S(J_ω[:, j]) R_b ([`PendulumPartials::rotation_tangent`]).

use super::{
    BeamAcceleration, BeamPlant, DoubleIntegrator, Dynamics, FrameMotion, JacobianPattern,
    ModelError, Pendulum, PendulumHessian, PendulumPartials, PendulumPoint, StateLayout,
};
use crate::kinematics::{Chain, FrameDerivatives, FrameKinematics, FrameState, MotionCovector};
use nalgebra::{DMatrix, Matrix3, Vector3};

/// x = [q, θ, q̇, θ̇] (nx = 2(n+1)), u = q̈ (nu = n), ẋ = [q̇, θ̇, u, θ̈].
#[derive(Debug, Clone)]
pub struct SetupModel {
    /// Kinematics of the arm to the beam frame {b}.
    pub chain: Chain,
    /// The beam.
    pub pendulum: Pendulum,
}

/// Scratch memory of [`SetupModel`] (and of [`super::LaggedSetup`]).
#[derive(Debug, Clone)]
pub struct SetupWorkspace {
    /// Kinematics of {b} at the last evaluation (J and J̇ only from the
    /// paths that compute them: [`SetupModel`]'s Jacobians contract the
    /// derivatives in the kinematics pass and leave J, J̇ as they were).
    pub kinematics: FrameKinematics,
    /// Its derivatives at the last evaluation with Jacobians by the models
    /// that store them ([`super::ScenarioSetup`], [`super::SensitivitySetup`]).
    pub derivatives: FrameDerivatives,
    /// ∂θ̈/∂q, ∂θ̈/∂q̇, ∂θ̈/∂q̈ at the last evaluation with Jacobians.
    pub(crate) grad_q: Vec<f64>,
    pub(crate) grad_dq: Vec<f64>,
    pub(crate) grad_ddq: Vec<f64>,
    /// q̈ buffer for models whose q̈ is not the input.
    pub(crate) ddq: Vec<f64>,
    /// Scratch of the exact ∇²θ̈ ([`Dynamics::hessian_contraction`]).
    pub(crate) hessian: PendulumHessian,
}

impl SetupWorkspace {
    /// Scratch memory for a chain of `n` joints.
    pub fn new(n: usize) -> Self {
        Self {
            kinematics: FrameKinematics::new(n),
            derivatives: FrameDerivatives::new(n),
            grad_q: vec![0.0; n],
            grad_dq: vec![0.0; n],
            grad_ddq: vec![0.0; n],
            ddq: vec![0.0; n],
            hessian: PendulumHessian::new(n),
        }
    }
}

/// The motion of {b} that drives the pendulum, from the kinematics.
/// θ̈ at (q, q̇, q̈, θ, θ̇); NaN if the kinematics rejects the input (non-finite).
#[allow(clippy::too_many_arguments)]
pub(crate) fn theta_ddot_on_chain(
    chain: &Chain,
    pendulum: &Pendulum,
    q: &[f64],
    dq: &[f64],
    ddq: &[f64],
    theta: f64,
    theta_dot: f64,
) -> f64 {
    match chain.frame_state(q, dq, ddq) {
        Ok(state) => {
            let motion = FrameMotion::from_state(&state, pendulum.acceleration);
            pendulum.theta_ddot(theta, theta_dot, &motion)
        }
        Err(_) => f64::NAN,
    }
}

/// θ̈ and (∂θ̈/∂θ, ∂θ̈/∂θ̇); ∂θ̈/∂q, ∂/∂q̇, ∂/∂q̈ into `ws.grad_*` (NaN on a
/// kinematics error). The pendulum's partials are carried back through the
/// kinematics in one pass ([`Chain::motion_gradient`]); `ws.derivatives` is
/// not used.
#[allow(clippy::too_many_arguments)]
pub(crate) fn theta_ddot_gradient_on_chain(
    chain: &Chain,
    pendulum: &Pendulum,
    ws: &mut SetupWorkspace,
    q: &[f64],
    dq: &[f64],
    ddq: &[f64],
    theta: f64,
    theta_dot: f64,
) -> (f64, f64, f64) {
    let SetupWorkspace {
        kinematics,
        grad_q,
        grad_dq,
        grad_ddq,
        ..
    } = ws;
    let result = chain.motion_gradient(
        (q, dq, ddq),
        kinematics,
        #[inline(always)]
        |state| pendulum_covector(pendulum, state, theta, theta_dot),
        (grad_q, grad_dq, grad_ddq),
    );
    result.unwrap_or_else(|_| {
        for g in [&mut ws.grad_q, &mut ws.grad_dq, &mut ws.grad_ddq] {
            g.fill(f64::NAN);
        }
        (f64::NAN, f64::NAN, f64::NAN)
    })
}

/// θ̈, its partials with respect to the motion of {b} as a
/// [`MotionCovector`], and (∂θ̈/∂θ, ∂θ̈/∂θ̇).
#[inline(always)]
fn pendulum_covector(
    pendulum: &Pendulum,
    state: &FrameState,
    theta: f64,
    theta_dot: f64,
) -> (MotionCovector, (f64, f64, f64)) {
    let motion = FrameMotion::from_state(state, pendulum.acceleration);
    let (value, p) = pendulum.theta_ddot_with_partials(theta, theta_dot, &motion);
    let PendulumPartials {
        linear_acceleration: pa,
        angular_velocity: pw,
        angular_acceleration: pal,
        ..
    } = p;
    // Spatial: a = p̈ − ω×ṗ adds (P_a×ṗ)·δω and (ω×P_a)·δṗ.
    let (pw, pv) = match pendulum.acceleration {
        BeamAcceleration::Classical => (pw, Vector3::zeros()),
        BeamAcceleration::Spatial => (
            pw + pa.cross(&state.linear_velocity),
            state.angular_velocity.cross(&pa),
        ),
    };
    let covector = MotionCovector {
        rotation: p.rotation_tangent(&state.rotation),
        linear_velocity: pv,
        angular_velocity: pw,
        linear_acceleration: pa,
        angular_acceleration: pal,
    };
    (covector, (value, p.theta, p.theta_dot))
}

/// [`theta_ddot_gradient_on_chain`] after the kinematics: the chain rule from
/// `ws.kinematics` and `ws.derivatives` (already evaluated at (q, q̇, q̈)), so
/// that several pendulums on one frame share one kinematics evaluation.
pub(crate) fn theta_ddot_gradient_at(
    pendulum: &Pendulum,
    ws: &mut SetupWorkspace,
    theta: f64,
    theta_dot: f64,
) -> (f64, f64, f64) {
    crate::simd::with_avx2(
        #[inline(always)]
        || gradient_body(pendulum, ws, theta, theta_dot),
    )
}

#[inline(always)]
fn gradient_body(
    pendulum: &Pendulum,
    ws: &mut SetupWorkspace,
    theta: f64,
    theta_dot: f64,
) -> (f64, f64, f64) {
    let SetupWorkspace {
        kinematics: kin,
        derivatives: der,
        grad_q,
        grad_dq,
        grad_ddq,
        ..
    } = ws;
    let (c, back) = pendulum_covector(pendulum, &kin.motion, theta, theta_dot);
    der.motion_gradient(kin, &c, (grad_q, grad_dq, grad_ddq));
    back
}

/// Validate a configuration and return R_b(q).
pub(crate) fn rotation_on_chain(chain: &Chain, q: &[f64]) -> Result<Matrix3<f64>, ModelError> {
    let n = chain.dof();
    if q.len() != n {
        return Err(ModelError::WrongLength {
            what: "q".into(),
            expected: n,
            got: q.len(),
        });
    }
    if let Some(index) = q.iter().position(|v| !v.is_finite()) {
        return Err(ModelError::NonFinite {
            what: "q".into(),
            index,
        });
    }
    // q is checked above and `kin` is sized for the chain, so the checked
    // call could not fail; the model reports its own error for a bad q.
    let mut kin = FrameKinematics::new(n);
    chain.pose_jacobian_unchecked(q, &mut kin);
    Ok(kin.rotation)
}

/// Validate a configuration and return θ*(R_b(q)).
pub(crate) fn equilibrium_on_chain(
    chain: &Chain,
    pendulum: &Pendulum,
    q: &[f64],
) -> Result<f64, ModelError> {
    pendulum.equilibrium(&rotation_on_chain(chain, q)?)
}

pub(crate) fn check_chain(chain: &Chain) -> Result<(), ModelError> {
    if chain.dof() == 0 {
        return Err(ModelError::InvalidParameter {
            name: "chain dof",
            value: 0.0,
            reason: "the chain to the beam frame needs at least one movable joint; \
                     check the base and frame names",
        });
    }
    Ok(())
}

/// Split x = [q, θ, q̇, θ̇] and fill the kinematic rows ẋ = [q̇, θ̇, u, ·] (θ̈,
/// the last row, is the caller's).
fn split_state<'x>(
    s: StateLayout,
    x: &'x [f64],
    u: &[f64],
    xdot: &mut [f64],
) -> (StateLayout, &'x [f64], &'x [f64], f64, f64) {
    let (q, dq) = (&x[s.q()], &x[s.dq_range()]);
    let (theta, theta_dot) = (x[s.theta_index()], x[s.dtheta_index()]);
    xdot[s.q()].copy_from_slice(dq);
    xdot[s.theta_index()] = theta_dot;
    xdot[s.dq_range()].copy_from_slice(u);
    (s, q, dq, theta, theta_dot)
}

impl SetupModel {
    /// Combine a chain (to the beam frame) and a pendulum.
    pub fn new(chain: Chain, pendulum: Pendulum) -> Result<Self, ModelError> {
        check_chain(&chain)?;
        pendulum.params.validate()?;
        Ok(Self { chain, pendulum })
    }
    /// θ*(R_b(q)) for a rest configuration q.
    pub fn equilibrium_at(&self, q: &[f64]) -> Result<f64, ModelError> {
        equilibrium_on_chain(&self.chain, &self.pendulum, q)
    }
    /// Undamped beam frequency linearised at θ* for the arm at rest at q, rad/s
    /// ([`Pendulum::linearized_frequency`]).
    pub fn linearized_frequency_at(&self, q: &[f64]) -> Result<f64, ModelError> {
        self.pendulum
            .linearized_frequency(&rotation_on_chain(&self.chain, q)?)
    }
    /// The rest state [q, θ*(R_b(q)), 0, 0] ([`super::rest_state`]).
    pub fn rest_state(&self, q: &[f64]) -> Result<Vec<f64>, ModelError> {
        super::rest_state(&self.chain, &self.pendulum, q)
    }
    /// The state layout x = [q, θ, q̇, θ̇].
    pub fn layout(&self) -> StateLayout {
        StateLayout::beam(self.chain.dof())
    }
    /// Index of θ in x (= n); θ̇ is at 2n + 1.
    pub fn theta_index(&self) -> usize {
        self.layout().theta_index()
    }
}

impl BeamPlant for SetupModel {
    fn theta_index(&self) -> usize {
        self.layout().theta_index()
    }
    fn equilibrium_at(&self, q: &[f64]) -> Result<f64, ModelError> {
        SetupModel::equilibrium_at(self, q)
    }
}

impl Dynamics for SetupModel {
    type Workspace = SetupWorkspace;
    fn nx(&self) -> usize {
        self.layout().nx()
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
    fn eval(&self, _ws: &mut SetupWorkspace, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        let (s, q, dq, theta, theta_dot) = split_state(self.layout(), x, u, xdot);
        let r = s.dtheta_index();
        xdot[r] = theta_ddot_on_chain(&self.chain, &self.pendulum, q, dq, u, theta, theta_dot);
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
        self.setup_jacobians::<true>(ws, x, u, xdot, dfdx, dfdu);
    }
    fn eval_with_pattern_jacobians(
        &self,
        ws: &mut SetupWorkspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut DMatrix<f64>,
        dfdu: &mut DMatrix<f64>,
    ) {
        self.setup_jacobians::<false>(ws, x, u, xdot, dfdx, dfdu);
    }
    /// Ideal tracking: q̇ stays at q̇(t) with u = 0.
    fn at_rest(&self, x: &[f64], horizon: f64, _dt: f64) -> Option<super::RestingBeam> {
        super::rest::RemainingMotion::coasting(&x[self.layout().dq_range()], horizon).resting_beam(
            &self.chain,
            &self.pendulum,
            x,
        )
    }
    /// The arm: q̇ = dq/dt, u = dq̇/dt.
    fn double_integrator(&self) -> Option<DoubleIntegrator> {
        Some(self.layout().double_integrator())
    }
    /// Only the θ̈ row is curved ([`PendulumHessian::pattern`]; z of the
    /// pendulum is (x, u) of the setup).
    fn hessian_pattern(&self) -> Vec<(usize, usize)> {
        PendulumHessian::pattern(self.chain.dof())
    }
    fn jacobian_pattern(&self) -> JacobianPattern {
        let s = self.layout();
        let (n, r, dq0) = (s.n, s.dtheta_index(), s.dq());
        let mut dfdx: Vec<(usize, usize)> = (0..=n).map(|i| (i, dq0 + i)).collect();
        dfdx.extend((0..s.nx()).map(|c| (r, c)));
        let mut dfdu: Vec<(usize, usize)> = (0..n).map(|j| (dq0 + j, j)).collect();
        dfdu.extend((0..n).map(|j| (r, j)));
        JacobianPattern { dfdx, dfdu }
    }
    /// Only θ̈ is nonlinear: weights[2n+1]·∇²θ̈ over (q, θ, q̇, θ̇, u), exact
    /// ([`PendulumHessian`]); NaN if the kinematics rejects q (non-finite).
    fn hessian_contraction(
        &self,
        ws: &mut SetupWorkspace,
        x: &[f64],
        u: &[f64],
        weights: &[f64],
        out: &mut DMatrix<f64>,
    ) -> bool {
        let ok = self
            .chain
            .pose_jacobian(&x[self.layout().q()], &mut ws.kinematics)
            .is_ok();
        self.pendulum_hessian(ws, ok, x, u, weights, out)
    }
    /// J (6n) and R_b (9) of the beam frame.
    fn saved_point_len(&self) -> usize {
        6 * self.chain.dof() + 9
    }
    /// J and R_b from the pose of the gradient pass (`Chain::motion_gradient`
    /// leaves the joint axes and origins in `ws.kinematics`, but not J).
    fn save_point(&self, ws: &SetupWorkspace, saved: &mut [f64]) {
        self.chain.save_pose_jacobian(&ws.kinematics, saved);
    }
    fn hessian_contraction_saved(
        &self,
        ws: &mut SetupWorkspace,
        saved: &[f64],
        x: &[f64],
        u: &[f64],
        weights: &[f64],
        out: &mut DMatrix<f64>,
    ) -> bool {
        // As `pose_jacobian` would: a non-finite q gives a NaN Hessian.
        let ok = x[self.layout().q()].iter().all(|v| v.is_finite());
        let kin = &mut ws.kinematics;
        let (jac, rot) = saved.split_at(kin.jacobian.len());
        kin.jacobian.as_mut_slice().copy_from_slice(jac);
        kin.motion.rotation.as_mut_slice().copy_from_slice(rot);
        self.pendulum_hessian(ws, ok, x, u, weights, out)
    }
}

impl SetupModel {
    /// ẋ and the Jacobians of the setup; with `CLEAR` every entry of them
    /// (else only [`Dynamics::jacobian_pattern`]'s).
    #[inline(always)]
    fn setup_jacobians<const CLEAR: bool>(
        &self,
        ws: &mut SetupWorkspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut DMatrix<f64>,
        dfdu: &mut DMatrix<f64>,
    ) {
        let (s, q, dq, theta, theta_dot) = split_state(self.layout(), x, u, xdot);
        let (it, r) = (s.theta_index(), s.dtheta_index());
        let (value, d_theta, d_theta_dot) = theta_ddot_gradient_on_chain(
            &self.chain,
            &self.pendulum,
            ws,
            q,
            dq,
            u,
            theta,
            theta_dot,
        );
        xdot[r] = value;
        // Column-major slices: the matrices' own indexing checks every entry.
        let (nx, n, dq0) = (s.nx(), s.n, s.dq());
        let (fx, fu) = (dfdx.as_mut_slice(), dfdu.as_mut_slice());
        if CLEAR {
            fx.fill(0.0);
            fu.fill(0.0);
        }
        // d(q, θ)/dt = (q̇, θ̇): the first n + 1 rows pick the velocity block.
        for i in 0..=n {
            fx[(dq0 + i) * nx + i] = 1.0;
        }
        let (gq, gdq, gddq) = (&ws.grad_q[..n], &ws.grad_dq[..n], &ws.grad_ddq[..n]);
        for j in 0..n {
            fx[j * nx + r] = gq[j];
            fx[(dq0 + j) * nx + r] = gdq[j];
            fu[j * nx + r] = gddq[j];
            fu[j * nx + dq0 + j] = 1.0;
        }
        fx[it * nx + r] = d_theta;
        fx[r * nx + r] = d_theta_dot;
    }

    /// `weights[2n+1]`·∇²θ̈ into `out` at the J and R_b in `ws.kinematics`
    /// (NaN if `ok` is false: the kinematics rejected q).
    fn pendulum_hessian(
        &self,
        ws: &mut SetupWorkspace,
        ok: bool,
        x: &[f64],
        u: &[f64],
        weights: &[f64],
        out: &mut DMatrix<f64>,
    ) -> bool {
        let s = self.layout();
        let SetupWorkspace {
            kinematics: kin,
            hessian,
            ..
        } = ws;
        let ok = ok && {
            let point = PendulumPoint {
                jacobian: &kin.jacobian,
                rotation: &kin.rotation,
                theta: x[s.theta_index()],
                theta_dot: x[s.dtheta_index()],
                dq: &x[s.dq_range()],
                ddq: u,
            };
            let scale = weights[s.dtheta_index()];
            hessian.hessian(&self.pendulum, &point, scale, out).is_ok()
        };
        if !ok {
            out.fill(f64::NAN);
        }
        true
    }
}
