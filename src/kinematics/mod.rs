//! Serial-chain kinematics from a URDF: pose, twist and acceleration of a frame,
//! its Jacobian J(q) and J̇(q, q̇), and the first derivatives the optimiser needs.
//!
//! Conventions (Pinocchio's LOCAL_WORLD_ALIGNED): every 6-vector and Jacobian row
//! is expressed at the origin of the frame with axes parallel to the base frame,
//! linear part first. Units: m, rad, s.
//!
//! # Forward pass
//!
//! Base → tip, per movable joint j: the world axis z_j and a point o_j on it
//! (the joint frame's origin; for a prismatic joint, before its displacement),
//! stored in [`FrameKinematics::joint_axes`] / [`FrameKinematics::joint_origins`],
//! and the frame pose (p, R). Columns of J:
//!
//! * revolute: J_v,j = z_j × (p − o_j), J_ω,j = z_j;
//! * prismatic: J_v,j = z_j, J_ω,j = 0.
//!
//! Tip → base, with the prefix angular velocity ω_{<j} = Σ_{k<j} J_ω,k q̇_k and the
//! suffix sums Ω_{>j} = Σ_{k>j} J_ω,k q̇_k, Ω̇_{>j} = Σ_{k>j} (J_ω,k q̈_k + J̇_ω,k q̇_k),
//! S_{≥j} = Σ_{k≥j} J_v,k q̇_k, Ṡ_{≥j} = Σ_{k≥j} (J_v,k q̈_k + J̇_v,k q̇_k):
//!
//! * J̇_ω,j = ω_{<j} × J_ω,j (z_j is fixed in the link moving with ω_{<j});
//! * J̇_v,j = ω_{<j} × J_v,j + z_j × S_{≥j} (revolute; from ṗ − ȯ_j =
//!   ω_{<j} × (p − o_j) + S_{≥j} and the Jacobi identity), ω_{<j} × z_j (prismatic);
//! * ṗ = S_{≥0}, p̈ = Ṡ_{≥0}, ω = Σ J_ω,k q̇_k, ω̇ = Σ (J_ω,k q̈_k + J̇_ω,k q̇_k).
//!
//! # Motion only
//!
//! When neither J nor J̇ is needed ([`Chain::frame_state`]), one base → tip
//! sweep carries the velocity v and acceleration a of the current link's
//! origin with ω and ω̇: over an offset r fixed in the link,
//! v ← v + ω × r, a ← a + ω̇ × r + ω × (ω × r); a revolute joint then adds
//! ω̇ ← ω̇ + ω × z_j q̇_j + z_j q̈_j, ω ← ω + z_j q̇_j at its origin (which it
//! does not move); a prismatic joint moves along z_j, so with r = z_j q_j
//! it adds z_j q̇_j to v and 2 ω × z_j q̇_j + z_j q̈_j to a. The tip offset
//! gives ṗ and p̈, equal to S_{≥0} and Ṡ_{≥0} above in exact arithmetic.
//!
//! # Derivatives
//!
//! Two identities give everything from the columns above. For x(q, q̇),
//! ∂ẋ/∂q_j = d/dt(∂x/∂q_j) and ∂ẋ/∂q̇_j = ∂x/∂q_j + d/dt(∂x/∂q̇_j). With p(q) a
//! function of q only (J_v = ∂p/∂q) and ∂z_i/∂q_j = J_ω,j × z_i for j < i (else 0):
//!
//! * ∂ṗ/∂q = J̇_v, ∂p̈/∂q̇ = 2 J̇_v, ∂p̈/∂q̈ = J_v;
//! * ∂p̈/∂q_j = J̈_v,j = ω̇_{<j} × J_v,j + ω_{<j} × J̇_v,j + J̇_ω,j × S_{≥j} + z_j × Ṡ_{≥j}
//!   (the last two terms for revolute j only), ω̇_{<j} = ω̇ − Ω̇_{≥j};
//! * ∂ω/∂q_j = J_ω,j × Ω_{>j}, ∂ω/∂q̇ = J_ω;
//! * ∂ω̇/∂q_j = J_ω,j × Ω̇_{>j} + J̇_ω,j × Ω_{>j}, ∂ω̇/∂q̇_j = J_ω,j × Ω_{>j} + J̇_ω,j,
//!   ∂ω̇/∂q̈ = J_ω;
//! * ∂(R e_c)/∂q_j = J_ω,j × (R e_c).
//!
//! All are O(n) from one pass. For an exact Hessian (second derivatives), the
//! same building blocks suffice: with a = min(i, j), b = max(i, j),
//! ∂J_v,i/∂q_j = J_ω,a × J_v,b (symmetric: the Hessian of p), ∂J_ω,i/∂q_j =
//! J_ω,j × J_ω,i for j < i and 0 otherwise; the second derivatives of ṗ, p̈, ω, ω̇
//! follow by applying the two identities above once more to these, using the
//! stored axes, origins and J, J̇ columns.
//!
//! # Orientation error, damped least squares, inverse kinematics
//!
//! * [`orientation_error`]: e_O(R, R_f) = ½ Σ_i r_{f,i} × r_i (paper eq. 11f),
//!   the residual of R relative to R_f (e_O = sin θ · n for R = exp([θ n]×) R_f;
//!   a correction towards R_f is −e_O), with ∂e_O/∂q = L J_ω,
//!   L = ½ (tr(R_fᵀ R) I − R R_fᵀ) ([`orientation_error_jacobian`],
//!   [`orientation_error_rate_matrix`]).
//! * [`damped_least_squares`]: Δq = z + Jᵀ(JJᵀ + λ²I)⁻¹(e − J z) =
//!   J⁺_λ e + (I − J⁺_λ J) z, the damped minimum-norm step for a task e with an
//!   optional joint motion z kept in the null space of J; allocation-free.
//! * [`inverse_kinematics`]: iterated damped-least-squares steps on
//!   e = [p_f − p; −e_O] with q clamped to its limits, and a second, unclamped
//!   run to tell "outside the joint limits" from "unreachable".

mod chain;
mod columns;
mod dls;
mod error;
mod forward;
mod inverse;
mod limits;
mod load;
mod orientation;
mod trig;

pub(crate) use chain::all_finite;
pub use chain::{Chain, JointType};
pub use dls::damped_least_squares;
pub use error::KinematicsError;
pub use inverse::inverse_kinematics;
pub use limits::Limits;
pub use orientation::{
    orientation_error, orientation_error_jacobian, orientation_error_rate_matrix,
};

use nalgebra::{Matrix3, Matrix3xX, Matrix6xX, Vector3};

/// Pose, twist and classical acceleration of one frame at (q, q̇, q̈): what
/// [`Chain::frame_state`] returns and [`FrameKinematics::motion`] holds (LOCAL_WORLD_ALIGNED, base
/// frame coordinates, m, rad, s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameState {
    /// Origin of the frame in the base frame, m.
    pub position: Vector3<f64>,
    /// Orientation R (columns: the frame's axes in base coordinates).
    pub rotation: Matrix3<f64>,
    /// Linear velocity ṗ of the frame origin, m/s.
    pub linear_velocity: Vector3<f64>,
    /// Angular velocity ω, rad/s.
    pub angular_velocity: Vector3<f64>,
    /// Classical linear acceleration p̈ of the frame origin, m/s².
    pub linear_acceleration: Vector3<f64>,
    /// Angular acceleration ω̇, rad/s².
    pub angular_acceleration: Vector3<f64>,
}

impl FrameState {
    /// The base frame's own pose (p = 0, R = I), at rest.
    pub fn at_rest_at_base() -> Self {
        Self {
            position: Vector3::zeros(),
            rotation: Matrix3::identity(),
            linear_velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
            linear_acceleration: Vector3::zeros(),
            angular_acceleration: Vector3::zeros(),
        }
    }

    /// The spatial linear acceleration p̈ − ω×ṗ (Pinocchio's `getFrameAcceleration`
    /// in LOCAL_WORLD_ALIGNED), m/s².
    pub fn spatial_linear_acceleration(&self) -> Vector3<f64> {
        self.linear_acceleration - self.angular_velocity.cross(&self.linear_velocity)
    }
}

/// Kinematics of one frame at (q, q̇, q̈), all in LOCAL_WORLD_ALIGNED: its
/// motion ([`FrameState`]: pose, twist, acceleration, reachable as fields of
/// this struct through `Deref`) with J, J̇ and the joint axes.
///
/// Allocated once for a chain of `n` joints ([`FrameKinematics::new`]) and filled
/// in place by [`Chain::forward`] without further allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameKinematics {
    /// Pose, twist and classical acceleration of the frame.
    pub motion: FrameState,
    /// Frame Jacobian J(q), 6×n: [ṗ; ω] = J q̇.
    pub jacobian: Matrix6xX<f64>,
    /// Its time derivative J̇(q, q̇), 6×n: [p̈; ω̇] = J q̈ + J̇ q̇.
    pub jacobian_dot: Matrix6xX<f64>,
    /// World (base-frame) unit axis z_j of each movable joint, 3×n.
    pub joint_axes: Matrix3xX<f64>,
    /// A point o_j on each joint axis, base frame, m, 3×n: the joint frame's
    /// origin (for a prismatic joint, before its displacement q_j).
    pub joint_origins: Matrix3xX<f64>,
}

impl FrameKinematics {
    /// Zeroed storage for a chain of `n` joints.
    pub fn new(n: usize) -> Self {
        Self {
            motion: FrameState::at_rest_at_base(),
            jacobian: Matrix6xX::zeros(n),
            jacobian_dot: Matrix6xX::zeros(n),
            joint_axes: Matrix3xX::zeros(n),
            joint_origins: Matrix3xX::zeros(n),
        }
    }
}

impl std::ops::Deref for FrameKinematics {
    type Target = FrameState;
    fn deref(&self) -> &FrameState {
        &self.motion
    }
}

impl std::ops::DerefMut for FrameKinematics {
    fn deref_mut(&mut self) -> &mut FrameState {
        &mut self.motion
    }
}

/// The partials of a scalar φ of the frame's motion (LOCAL_WORLD_ALIGNED,
/// base-frame coordinates) that [`Chain::motion_gradient`] carries back to
/// (q, q̇, q̈): φ may depend on R, ṗ, ω, p̈ and ω̇ (not on p).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MotionCovector {
    /// The rotation tangent: if Ṙ = S(v) R, φ changes at the rate vᵀ · this.
    pub rotation: Vector3<f64>,
    /// ∂φ/∂ṗ, per m/s.
    pub linear_velocity: Vector3<f64>,
    /// ∂φ/∂ω, per rad/s.
    pub angular_velocity: Vector3<f64>,
    /// ∂φ/∂p̈, per m/s².
    pub linear_acceleration: Vector3<f64>,
    /// ∂φ/∂ω̇, per rad/s².
    pub angular_acceleration: Vector3<f64>,
}

/// First derivatives of [`FrameKinematics`] with respect to q, q̇ and q̈
/// (each a 3×n matrix; column j is the derivative with respect to joint j).
///
/// Derivatives that equal a Jacobian block are not stored twice:
/// ∂p/∂q = ∂ṗ/∂q̇ = ∂p̈/∂q̈ = J_v and ∂ω/∂q̇ = ∂ω̇/∂q̈ = J_ω (rows 0..3 and 3..6 of
/// [`FrameKinematics::jacobian`]); ∂ω/∂q is the only one of the angular rotation
/// derivatives needed: ∂(R e_c)/∂q_j = J_ω[:, j] × (R e_c).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameDerivatives {
    /// ∂ṗ/∂q, 3×n.
    pub d_linear_velocity_dq: Matrix3xX<f64>,
    /// ∂ω/∂q, 3×n.
    pub d_angular_velocity_dq: Matrix3xX<f64>,
    /// ∂p̈/∂q (classical), 3×n.
    pub d_linear_acceleration_dq: Matrix3xX<f64>,
    /// ∂p̈/∂q̇ (classical), 3×n.
    pub d_linear_acceleration_ddq: Matrix3xX<f64>,
    /// ∂ω̇/∂q, 3×n.
    pub d_angular_acceleration_dq: Matrix3xX<f64>,
    /// ∂ω̇/∂q̇, 3×n.
    pub d_angular_acceleration_ddq: Matrix3xX<f64>,
}

impl FrameDerivatives {
    /// Zeroed storage for a chain of `n` joints.
    pub fn new(n: usize) -> Self {
        Self {
            d_linear_velocity_dq: Matrix3xX::zeros(n),
            d_angular_velocity_dq: Matrix3xX::zeros(n),
            d_linear_acceleration_dq: Matrix3xX::zeros(n),
            d_linear_acceleration_ddq: Matrix3xX::zeros(n),
            d_angular_acceleration_dq: Matrix3xX::zeros(n),
            d_angular_acceleration_ddq: Matrix3xX::zeros(n),
        }
    }
}
