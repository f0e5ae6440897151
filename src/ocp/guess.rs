//! Initial guess as in the paper: a quintic time scaling of the Cartesian pose
//! (straight-line position, axis–angle orientation), mapped to joint accelerations
//! with the Jacobian pseudo-inverse and J̇, and integrated at h.
//!
//! At t_k, with the reference p_d, R_d and its twist and acceleration,
//! a = [p̈_d + K_d (ṗ_d − ṗ) + K_p (p_d − p); ω̇_d + K_d (ω_d − ω) − K_p e_O(R, R_d)]
//! − J̇ q̇ (e_O from [`orientation_error`], whose correction sign is −e_O), and
//! u_k = z + Jᵀ(JJᵀ + λ²I)⁻¹(a − J z) with z = −k_n q̇
//! ([`damped_least_squares`]): the arm's self-motion (null space of J) is
//! damped. Without it the minimum-norm mapping lets a redundant arm drift in
//! its null space (on T3 joint 7 runs into its limit and the guess ends far
//! from rest), which makes the guess a poor start for the solver.

use super::task::ResolvedTarget;
use crate::kinematics::{Chain, FrameKinematics, damped_least_squares, orientation_error};
use nalgebra::{DMatrix, Rotation3, Vector6};

/// Joint positions (N+1 × n), velocities (N+1 × n) and accelerations (N × n)
/// of the initial guess.
#[derive(Debug, Clone, PartialEq)]
pub struct JointGuess {
    /// q_k, rad.
    pub q: DMatrix<f64>,
    /// q̇_k, rad/s.
    pub dq: DMatrix<f64>,
    /// u_k, rad/s².
    pub u: DMatrix<f64>,
}

/// Damping k_n of the null-space joint velocity in the Cartesian guess, 1/s.
const NULL_SPACE_DAMPING: f64 = 20.0;
/// Damping λ of the pseudo-inverse (units of J: m/rad and 1).
const DLS_DAMPING: f64 = 1e-4;

/// s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and its first two derivatives with respect to t.
fn quintic(t: f64, tf: f64) -> (f64, f64, f64) {
    let tau = (t / tf).clamp(0.0, 1.0);
    let s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
    let ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / tf;
    let dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (tf * tf);
    (s, ds, dds)
}

/// The guess for N intervals of h from rest at q0 to `target`.
pub fn cartesian_quintic_guess(
    chain: &Chain,
    q0: &[f64],
    target: &ResolvedTarget,
    intervals: usize,
    h: f64,
) -> Result<JointGuess, crate::kinematics::KinematicsError> {
    let n = chain.dof();
    let tf = intervals as f64 * h;
    let mut kin = FrameKinematics::new(n);
    chain.pose_jacobian(q0, &mut kin)?;
    let (p0, r0) = (kin.position, kin.rotation);
    let dp = target.position - p0;
    let axis_angle =
        Rotation3::from_matrix_unchecked(r0.transpose() * target.rotation).scaled_axis();
    let w_dir = r0 * axis_angle; // base-frame rotation vector of the whole motion

    // Tracking gains (critically damped, 30 rad/s): they only keep the mapped
    // profile from drifting; ωh = 0.3 keeps the discrete loop stable.
    let (kp, kd) = (900.0, 60.0);
    let mut q = DMatrix::zeros(intervals + 1, n);
    let mut dq = DMatrix::zeros(intervals + 1, n);
    let mut u = DMatrix::zeros(intervals, n);
    let mut qk = q0.to_vec();
    let mut dqk = vec![0.0; n];
    let zeros = vec![0.0; n];
    let (mut damp, mut uk) = (vec![0.0; n], vec![0.0; n]);
    for k in 0..=intervals {
        for j in 0..n {
            q[(k, j)] = qk[j];
            dq[(k, j)] = dqk[j];
        }
        if k == intervals {
            break;
        }
        let t = k as f64 * h;
        let (s, ds, dds) = quintic(t, tf);
        chain.forward(&qk, &dqk, &zeros, &mut kin)?;
        let p_d = p0 + s * dp;
        let r_d = r0 * Rotation3::from_scaled_axis(s * axis_angle).into_inner();
        let e_p = p_d - kin.position;
        let e_o = -orientation_error(&kin.rotation, &r_d);
        let e_v = ds * dp - kin.linear_velocity;
        let e_w = ds * w_dir - kin.angular_velocity;
        let mut a = Vector6::zeros();
        a.fixed_rows_mut::<3>(0)
            .copy_from(&(dds * dp + kd * e_v + kp * e_p - kin.linear_acceleration));
        a.fixed_rows_mut::<3>(3)
            .copy_from(&(dds * w_dir + kd * e_w + kp * e_o - kin.angular_acceleration));
        // Task-space part, plus damping of the self-motion (−k q̇ in the null
        // space of J), so that a redundant arm does not drift in its null space.
        for j in 0..n {
            damp[j] = -NULL_SPACE_DAMPING * dqk[j];
        }
        damped_least_squares(&kin.jacobian, &a, DLS_DAMPING, Some(&damp), &mut uk)?;
        for j in 0..n {
            u[(k, j)] = uk[j];
            qk[j] += h * dqk[j] + 0.5 * h * h * uk[j];
            dqk[j] += h * uk[j];
        }
    }
    Ok(JointGuess { q, dq, u })
}

/// Relaxation of the nearest-configuration step (1 is the full step, which
/// overshoots on large reorientations).
const NEAREST_RELAXATION: f64 = 0.5;
/// Steps of [`nearest_ik`] at most.
const NEAREST_MAX_STEPS: usize = 500;
/// Step size (∞-norm, rad) at which [`nearest_ik`] has converged.
const NEAREST_STEP_TOL: f64 = 1e-12;
/// Pose error (m and rad) up to which the nearest configuration reaches the target.
const NEAREST_REACHED: f64 = 1e-9;
/// Damping λ of the nearest-configuration step (units of J: m/rad and 1).
const NEAREST_DAMPING: f64 = 1e-6;

/// A configuration (rad) at `target` that is a local minimiser of ‖q − q0‖
/// within [`lower`, `upper`] (see the module docs), or `None` if the
/// iteration does not reach the target to 1e-9 m / rad (near a singularity or
/// with the limits in the way); the caller then keeps its other end
/// configuration.
pub fn nearest_ik(
    chain: &Chain,
    q0: &[f64],
    target: &ResolvedTarget,
    lower: &[f64],
    upper: &[f64],
) -> Result<Option<Vec<f64>>, crate::kinematics::KinematicsError> {
    let n = chain.dof();
    let mut kin = FrameKinematics::new(n);
    let (mut q, mut z, mut step) = (q0.to_vec(), vec![0.0; n], vec![0.0; n]);
    let mut e = Vector6::zeros();
    for _ in 0..NEAREST_MAX_STEPS {
        chain.pose_jacobian(&q, &mut kin)?;
        e.fixed_rows_mut::<3>(0)
            .copy_from(&(target.position - kin.position));
        e.fixed_rows_mut::<3>(3)
            .copy_from(&-orientation_error(&kin.rotation, &target.rotation));
        for j in 0..n {
            z[j] = q0[j] - q[j];
        }
        if damped_least_squares(&kin.jacobian, &e, NEAREST_DAMPING, Some(&z), &mut step).is_err() {
            return Ok(None);
        }
        let mut largest: f64 = 0.0;
        for j in 0..n {
            let next = (q[j] + NEAREST_RELAXATION * step[j]).clamp(lower[j], upper[j]);
            largest = largest.max((next - q[j]).abs());
            q[j] = next;
        }
        if largest < NEAREST_STEP_TOL {
            break;
        }
    }
    chain.pose_jacobian(&q, &mut kin)?;
    let position = (target.position - kin.position).norm();
    let orientation = orientation_error(&kin.rotation, &target.rotation).norm();
    let reached = position < NEAREST_REACHED && orientation < NEAREST_REACHED;
    Ok(reached.then_some(q))
}

/// A quintic in joint space from rest at `q0` to rest at `qf` (rad), sampled
/// at the N+1 nodes of step h, with u_k the acceleration at t_k.
pub fn joint_quintic_guess(q0: &[f64], qf: &[f64], intervals: usize, h: f64) -> JointGuess {
    let n = q0.len();
    let tf = intervals as f64 * h;
    let mut q = DMatrix::zeros(intervals + 1, n);
    let mut dq = DMatrix::zeros(intervals + 1, n);
    let mut u = DMatrix::zeros(intervals, n);
    for k in 0..=intervals {
        let (s, ds, dds) = quintic(k as f64 * h, tf);
        for j in 0..n {
            let d = qf[j] - q0[j];
            q[(k, j)] = q0[j] + s * d;
            dq[(k, j)] = ds * d;
            if k < intervals {
                u[(k, j)] = dds * d;
            }
        }
    }
    JointGuess { q, dq, u }
}

#[cfg(test)]
mod tests {
    use super::quintic;

    #[test]
    fn quintic_profile_is_rest_to_rest() {
        let (s0, v0, a0) = quintic(0.0, 2.0);
        let (s1, v1, a1) = quintic(2.0, 2.0);
        assert_eq!((s0, v0, a0), (0.0, 0.0, 0.0));
        assert!((s1 - 1.0).abs() < 1e-15 && v1.abs() < 1e-15 && a1.abs() < 1e-15);
        // derivative check
        let e = 1e-6;
        let (sp, _, _) = quintic(0.7 + e, 2.0);
        let (sm, _, _) = quintic(0.7 - e, 2.0);
        let (_, v, _) = quintic(0.7, 2.0);
        assert!(((sp - sm) / (2.0 * e) - v).abs() < 1e-8);
    }
}
