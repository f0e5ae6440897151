//! Inverse kinematics of a frame pose, and with it a reachability check: an
//! unreachable target, or one reachable only outside the joint limits, is a
//! clear error before an optimiser spends hundreds of iterations on it.
//!
//! Iteration (Gauss–Newton on the pose residual with a damped step): at q_i,
//! e = [p_f − p(q_i); −e_O(R(q_i), R_f)] (position and the rotation that takes
//! R to R_f, see [`orientation_error`]) and
//! q_{i+1} = clamp(q_i + Jᵀ(JJᵀ + λ²I)⁻¹ e, q_min, q_max)
//! ([`damped_least_squares`], λ = 10⁻³), until ‖p_f − p‖ and ‖e_O‖ are below
//! 10⁻¹⁰ or for at most 300 steps. The result is accepted when both are below
//! 10⁻⁶. Otherwise the same iteration without the clamp tells the two failures
//! apart: if it reaches the pose, the joint furthest outside its limits is
//! reported, else the pose is unreachable.

use super::{Chain, FrameKinematics, KinematicsError, damped_least_squares, orientation_error};
use nalgebra::{Matrix3, Vector3, Vector6};

/// Damping λ of the IK step (units of J: m/rad and 1).
const DAMPING: f64 = 1e-3;
/// Steps per attempt.
const MAX_STEPS: usize = 300;
/// Pose error at which the iteration stops, m and (for ‖e_O‖) rad.
const CONVERGED: f64 = 1e-10;
/// Pose error up to which the target counts as reached, m and rad.
const REACHED: f64 = 1e-6;

/// A configuration q (rad) that puts the chain's frame at `target_position`
/// (m, base frame) with orientation `target_rotation` (columns: the frame's
/// axes in base coordinates), found by damped-least-squares iteration from
/// `q_start` with q clamped to [`lower`, `upper`] (rad, one entry per joint).
///
/// Errors: [`KinematicsError::OutsideJointLimits`] when the pose can be reached
/// only outside the limits (the joint furthest outside them is named),
/// [`KinematicsError::UnreachablePose`] when the closest configuration found
/// misses it by more than 10⁻⁶ m / 10⁻⁶ rad; wrong lengths, non-finite input
/// and lower > upper are errors too.
pub fn inverse_kinematics(
    chain: &Chain,
    q_start: &[f64],
    target_position: &Vector3<f64>,
    target_rotation: &Matrix3<f64>,
    lower: &[f64],
    upper: &[f64],
) -> Result<Vec<f64>, KinematicsError> {
    let n = chain.dof();
    for (what, v) in [("q_start", q_start), ("lower", lower), ("upper", upper)] {
        if v.len() != n {
            return Err(KinematicsError::WrongLength {
                what: format!("inverse kinematics {what}"),
                expected: n,
                got: v.len(),
            });
        }
    }
    for j in 0..n {
        // f64::clamp would panic on these.
        if lower[j].is_nan() || upper[j].is_nan() || lower[j] > upper[j] {
            return Err(KinematicsError::InvalidLimits {
                joint: j,
                reason: format!(
                    "inverse kinematics lower {} rad > upper {} rad (or NaN); give lower <= upper",
                    lower[j], upper[j]
                ),
            });
        }
    }
    let mut target = target_position.iter().chain(target_rotation.iter());
    if let Some(index) = target.position(|v| !v.is_finite()) {
        return Err(KinematicsError::NonFiniteInput {
            what: "inverse kinematics target (position, then rotation column-major)".into(),
            index,
        });
    }
    let mut kin = FrameKinematics::new(n);
    let mut step = vec![0.0; n];
    let mut solve = |clamp: bool| -> Result<(Vec<f64>, f64, f64), KinematicsError> {
        let mut q = q_start.to_vec();
        let (mut ep, mut eo) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..MAX_STEPS {
            chain.pose_jacobian(&q, &mut kin)?;
            let dp = target_position - kin.position;
            let dw = -orientation_error(&kin.rotation, target_rotation);
            ep = dp.norm();
            eo = dw.norm();
            if ep < CONVERGED && eo < CONVERGED {
                break;
            }
            let mut e = Vector6::zeros();
            e.fixed_rows_mut::<3>(0).copy_from(&dp);
            e.fixed_rows_mut::<3>(3).copy_from(&dw);
            // A failed factorisation (non-finite pose) ends the attempt; the
            // error is then judged from the last pose like any other miss.
            if damped_least_squares(&kin.jacobian, &e, DAMPING, None, &mut step).is_err() {
                break;
            }
            for j in 0..n {
                q[j] += step[j];
                if clamp {
                    q[j] = q[j].clamp(lower[j], upper[j]);
                }
            }
        }
        Ok((q, ep, eo))
    };
    let (q, ep, eo) = solve(true)?;
    if ep < REACHED && eo < REACHED {
        return Ok(q);
    }
    // Not reachable within the limits: is it reachable at all?
    let (q_free, ep_free, eo_free) = solve(false)?;
    if ep_free < REACHED && eo_free < REACHED {
        let (joint, value, excess) = q_free
            .iter()
            .enumerate()
            .map(|(j, &v)| (j, v, (lower[j] - v).max(v - upper[j])))
            .max_by(|a, b| a.2.total_cmp(&b.2))
            .unwrap_or((0, 0.0, 0.0));
        if excess <= 0.0 {
            return Ok(q_free);
        }
        return Err(KinematicsError::OutsideJointLimits {
            joint,
            value,
            lower: lower[joint],
            upper: upper[joint],
        });
    }
    Err(KinematicsError::UnreachablePose {
        position_error: ep.min(ep_free),
        orientation_error: eo.min(eo_free),
    })
}
