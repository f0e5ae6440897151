//! The beam as a pendulum on a spring-damper joint at {b}: paper eq. (6).
//!
//! With x_b, y_b, z_b the columns of R_b (the axes of {b} in base coordinates),
//! c = cos θ, s = sin θ, the pendulum direction r = R_b R_z(θ) i = c x_b + s y_b
//! and its θ-derivative r' = R_b R_z'(θ) i = −s x_b + c y_b, eq. (6) reads
//!
//! θ̈ = −2ζω_n θ̇ − ω_n² θ + r'ᵀ(g − a)/l − z_bᵀ ω̇_b − (ω_bᵀ r)(ω_bᵀ r'),
//!
//! because r'ᵀ S(ω̇) r = ω̇ᵀ (r × r') = ω̇ᵀ z_b and
//! r'ᵀ S(ω)ᵀ S(ω) r = (ω × r')ᵀ (ω × r) = −(ωᵀ r)(ωᵀ r') (r ⟂ r', both unit).
//! a is the driving linear acceleration of {b} (see [`BeamAcceleration`]).
//!
//! Second derivatives (for an exact Hessian later): θ̈ is a sum of products of
//! at most three factors, each linear in one input (a, ω, ω̇, a column of R_b)
//! or a function of θ alone (c, s). Every second partial is therefore an
//! explicit bilinear form of the quantities computed in [`Terms`]
//! (e.g. ∂²θ̈/∂ω² = −(r r'ᵀ + r' rᵀ), ∂²θ̈/∂θ² = −r'ᵀ(g − a)/l + 4(ωᵀr)(ωᵀr')),
//! and the chain rule through the kinematics needs only the second derivatives
//! of R_b, a, ω, ω̇ with respect to (q, q̇, q̈).

use super::ModelError;
use nalgebra::{Matrix3, Vector3};

/// Gravity in the base frame, m/s² (paper: g = [0, 0, −9.81]).
pub const GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

/// Pendulum parameters of a beam.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamParams {
    /// Undamped natural frequency ω_n, rad/s (> 0).
    pub omega_n: f64,
    /// Damping ratio ζ, 0 ≤ ζ < 1.
    pub zeta: f64,
    /// Equivalent pendulum length l, m (> 0).
    pub length: f64,
}

impl BeamParams {
    /// Validated parameters.
    pub fn new(omega_n: f64, zeta: f64, length: f64) -> Result<Self, ModelError> {
        let p = Self {
            omega_n,
            zeta,
            length,
        };
        p.validate()?;
        Ok(p)
    }
    /// Check the ranges (finite, ω_n > 0, l > 0, 0 ≤ ζ < 1); useful when the
    /// fields were set directly.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |name, value, reason| {
            Err(ModelError::InvalidParameter {
                name,
                value,
                reason,
            })
        };
        if !(self.omega_n.is_finite() && self.omega_n > 0.0) {
            return bad("omega_n [rad/s]", self.omega_n, "must be finite and > 0");
        }
        if !(self.zeta.is_finite() && (0.0..1.0).contains(&self.zeta)) {
            return bad("zeta [-]", self.zeta, "must satisfy 0 <= zeta < 1");
        }
        if !(self.length.is_finite() && self.length > 0.0) {
            return bad("length [m]", self.length, "must be finite and > 0");
        }
        Ok(())
    }
    /// The paper's data-driven estimate: (18.57 rad/s, 0.005, 0.35 m).
    pub fn estimated() -> Self {
        Self {
            omega_n: 18.57,
            zeta: 0.005,
            length: 0.35,
        }
    }
    /// The paper's analytical (Euler–Bernoulli) estimate: (18.44 rad/s, 0.005, 0.52 m).
    pub fn analytical() -> Self {
        Self {
            omega_n: 18.44,
            zeta: 0.005,
            length: 0.52,
        }
    }
}

/// Which linear acceleration of {b} drives the pendulum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BeamAcceleration {
    /// The physical acceleration p̈_b of the frame origin, as eq. (6) is written.
    #[default]
    Classical,
    /// The spatial acceleration p̈_b − ω_b×ṗ_b (Pinocchio's `getFrameAcceleration`),
    /// which the authors' code used; reproduces their published plans.
    Spatial,
}

/// Motion of the beam frame that drives the pendulum (base-frame coordinates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameMotion {
    /// R_b.
    pub rotation: Matrix3<f64>,
    /// The driving linear acceleration (classical or spatial, see [`BeamAcceleration`]), m/s².
    pub linear_acceleration: Vector3<f64>,
    /// ω_b, rad/s.
    pub angular_velocity: Vector3<f64>,
    /// ω̇_b, rad/s².
    pub angular_acceleration: Vector3<f64>,
}

impl FrameMotion {
    /// The frame at rest with orientation `rotation`.
    pub fn at_rest(rotation: Matrix3<f64>) -> Self {
        Self {
            rotation,
            linear_acceleration: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
            angular_acceleration: Vector3::zeros(),
        }
    }
}

impl FrameMotion {
    /// The motion of {b} from its kinematics, with the driving linear
    /// acceleration chosen by `variant` (classical p̈ or spatial p̈ − ω×ṗ).
    pub fn from_kinematics(
        kin: &crate::kinematics::FrameKinematics,
        variant: BeamAcceleration,
    ) -> Self {
        Self::from_state(&kin.motion, variant)
    }

    /// The motion of {b} from its pose, twist and acceleration (as
    /// [`crate::kinematics::Chain::frame_state`] returns them).
    pub fn from_state(state: &crate::kinematics::FrameState, variant: BeamAcceleration) -> Self {
        FrameMotion {
            rotation: state.rotation,
            linear_acceleration: match variant {
                BeamAcceleration::Classical => state.linear_acceleration,
                BeamAcceleration::Spatial => state.spatial_linear_acceleration(),
            },
            angular_velocity: state.angular_velocity,
            angular_acceleration: state.angular_acceleration,
        }
    }
}

/// Partial derivatives of θ̈ (eq. 6) with respect to each input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PendulumPartials {
    /// ∂θ̈/∂θ.
    pub theta: f64,
    /// ∂θ̈/∂θ̇.
    pub theta_dot: f64,
    /// ∂θ̈/∂R_b (entry (i, j) = ∂θ̈/∂R_ij).
    pub rotation: Matrix3<f64>,
    /// ∂θ̈/∂p̈_b.
    pub linear_acceleration: Vector3<f64>,
    /// ∂θ̈/∂ω_b.
    pub angular_velocity: Vector3<f64>,
    /// ∂θ̈/∂ω̇_b.
    pub angular_acceleration: Vector3<f64>,
}

impl PendulumPartials {
    /// Gradient of θ̈ along an infinitesimal rotation of {b} expressed in the
    /// base frame: if Ṙ_b = S(v) R_b then dθ̈/dt (through R_b) = vᵀ · this.
    /// Equals Σ_c R_b e_c × (∂θ̈/∂R_b) e_c; with v = J_ω[:, j] it gives the
    /// rotation part of ∂θ̈/∂q_j (∂R_b/∂q_j = S(J_ω[:, j]) R_b).
    pub fn rotation_tangent(&self, rotation: &Matrix3<f64>) -> Vector3<f64> {
        let mut t = Vector3::zeros();
        for c in 0..3 {
            t += rotation.column(c).cross(&self.rotation.column(c));
        }
        t
    }
}

/// The pendulum of eq. (6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pendulum {
    /// Beam parameters.
    pub params: BeamParams,
    /// Which acceleration drives it.
    pub acceleration: BeamAcceleration,
}

/// Intermediate quantities of eq. (6), shared by the value and its derivatives.
struct Terms {
    c: f64,
    s: f64,
    /// r = R_b R_z(θ) i.
    r: Vector3<f64>,
    /// r' = R_b R_z'(θ) i.
    rp: Vector3<f64>,
    /// g − a.
    d: Vector3<f64>,
    /// ωᵀ r.
    wr: f64,
    /// ωᵀ r'.
    wrp: f64,
}

impl Terms {
    fn new(theta: f64, m: &FrameMotion) -> Self {
        let (s, c) = theta.sin_cos();
        let x = m.rotation.column(0);
        let y = m.rotation.column(1);
        let r = x * c + y * s;
        let rp = y * c - x * s;
        let w = &m.angular_velocity;
        Self {
            c,
            s,
            wr: w.dot(&r),
            wrp: w.dot(&rp),
            r,
            rp,
            d: GRAVITY - m.linear_acceleration,
        }
    }
}

impl Pendulum {
    /// A pendulum with validated parameters.
    pub fn new(params: BeamParams, acceleration: BeamAcceleration) -> Result<Self, ModelError> {
        params.validate()?;
        Ok(Self {
            params,
            acceleration,
        })
    }

    fn value(&self, theta: f64, theta_dot: f64, m: &FrameMotion, t: &Terms) -> f64 {
        let BeamParams {
            omega_n: wn,
            zeta,
            length,
        } = self.params;
        -2.0 * zeta * wn * theta_dot - wn * wn * theta + t.rp.dot(&t.d) / length
            - m.rotation.column(2).dot(&m.angular_acceleration)
            - t.wr * t.wrp
    }

    /// θ̈ from eq. (6), rad/s².
    pub fn theta_ddot(&self, theta: f64, theta_dot: f64, motion: &FrameMotion) -> f64 {
        let t = Terms::new(theta, motion);
        self.value(theta, theta_dot, motion, &t)
    }

    /// θ̈ and its partial derivatives.
    pub fn theta_ddot_with_partials(
        &self,
        theta: f64,
        theta_dot: f64,
        motion: &FrameMotion,
    ) -> (f64, PendulumPartials) {
        let BeamParams {
            omega_n: wn,
            zeta,
            length,
        } = self.params;
        let t = Terms::new(theta, motion);
        let value = self.value(theta, theta_dot, motion, &t);
        let w = &motion.angular_velocity;
        // Columns x_b, y_b enter through r and r'; z_b only through the ω̇ term.
        let dx = t.d * (-t.s / length) + w * (t.s * t.wr - t.c * t.wrp);
        let dy = t.d * (t.c / length) - w * (t.s * t.wrp + t.c * t.wr);
        let dz = -motion.angular_acceleration;
        let partials = PendulumPartials {
            theta: -wn * wn - t.r.dot(&t.d) / length + t.wr * t.wr - t.wrp * t.wrp,
            theta_dot: -2.0 * zeta * wn,
            rotation: Matrix3::from_columns(&[dx, dy, dz]),
            linear_acceleration: -t.rp / length,
            angular_velocity: -(t.r * t.wrp + t.rp * t.wr),
            angular_acceleration: -motion.rotation.column(2).into_owned(),
        };
        (value, partials)
    }

    /// Rest angle θ*(R_b): θ̈ = 0 with the frame at rest, rad.
    ///
    /// Newton from θ = 0; if it does not converge, bisection on the interval
    /// |θ| ≤ |g|/(l ω_n²) that holds every root. The root must be stable
    /// (∂θ̈/∂θ < 0), otherwise [`ModelError::NoEquilibrium`].
    pub fn equilibrium(&self, rotation: &Matrix3<f64>) -> Result<f64, ModelError> {
        self.params.validate()?;
        if let Some(index) = rotation.iter().position(|v| !v.is_finite()) {
            return Err(ModelError::NonFinite {
                what: "rotation R_b".into(),
                index,
            });
        }
        let BeamParams {
            omega_n: wn,
            length,
            ..
        } = self.params;
        let gx = rotation.column(0).dot(&GRAVITY) / length;
        let gy = rotation.column(1).dot(&GRAVITY) / length;
        let wn2 = wn * wn;
        // Rest dynamics: f(θ) = −ω_n² θ − gx sin θ + gy cos θ.
        let f = |th: f64| {
            let (s, c) = th.sin_cos();
            (-wn2 * th - gx * s + gy * c, -wn2 - gx * c - gy * s)
        };
        let mut root = None;
        let mut th = 0.0;
        for _ in 0..50 {
            let (v, dv) = f(th);
            if dv >= 0.0 {
                break;
            }
            let step = v / dv;
            th -= step;
            if !th.is_finite() {
                break;
            }
            if step.abs() <= 1e-15 * (1.0 + th.abs()) {
                root = Some(th);
                break;
            }
        }
        let root = match root {
            Some(r) => r,
            None => {
                let bound = gx.hypot(gy) / wn2 * (1.0 + 1e-12) + 1e-300;
                let (mut lo, mut hi) = (-bound, bound); // f(lo) ≥ 0 ≥ f(hi)
                for _ in 0..200 {
                    let mid = 0.5 * (lo + hi);
                    if f(mid).0 > 0.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                0.5 * (lo + hi)
            }
        };
        let (v, dv) = f(root);
        if !(root.is_finite() && dv < 0.0 && v.abs() <= 1e-9 * (wn2 + gx.hypot(gy))) {
            return Err(ModelError::NoEquilibrium(format!(
                "rest position θ = {root} rad is not stable (∂θ̈/∂θ = {dv}); \
                 ω_n² = {wn2} rad²/s² must exceed |g|/l = {} s⁻² for a unique stable rest",
                GRAVITY.norm() / length
            )));
        }
        Ok(root)
    }

    /// Undamped frequency linearised at θ*(R_b): √(−∂θ̈/∂θ), rad/s.
    pub fn linearized_frequency(&self, rotation: &Matrix3<f64>) -> Result<f64, ModelError> {
        let th = self.equilibrium(rotation)?;
        let (_, p) = self.theta_ddot_with_partials(th, 0.0, &FrameMotion::at_rest(*rotation));
        // equilibrium() guarantees −∂θ̈/∂θ > 0.
        Ok((-p.theta).sqrt())
    }
}
