//! Damped least squares: the one differential-IK step of the crate, used by
//! [`inverse_kinematics`](super::inverse_kinematics), by the OCP's Cartesian
//! initial guess and by Cartesian input shaping.
//!
//! For a 6×n frame Jacobian J (LOCAL_WORLD_ALIGNED, linear rows first), a task
//! vector e (6, in the units of J times the joint unit) and a damping λ ≥ 0,
//!
//! Δq = J⁺_λ e,  J⁺_λ = Jᵀ(JJᵀ + λ²I)⁻¹,
//!
//! the minimiser of ‖J Δq − e‖² + λ²‖Δq‖²: the minimum-norm least-squares
//! solution for λ → 0, with ‖Δq‖ ≤ ‖e‖/(2λ) near singularities. With a joint
//! vector z to follow in the null space of J (a redundant arm's self-motion),
//!
//! Δq = z + J⁺_λ (e − J z) = J⁺_λ e + (I − J⁺_λ J) z,
//!
//! the damped form of the null-space projection (I − J⁺J) z: the task part is
//! met as before and the rest of z is kept where it does not disturb the task.
//!
//! It is evaluated as J⁺_λ e + (z − J⁺_λ (J z)) with one Cholesky factor of
//! JJᵀ + λ²I. Only 6×6 and 6-vector quantities are formed, all on the stack,
//! so a step does not allocate.

use super::KinematicsError;
use nalgebra::{Matrix6, Matrix6xX, Vector6};

/// One damped-least-squares step Δq = J⁺_λ e + (z − J⁺_λ J z) (= z + J⁺_λ(e − J z),
/// J⁺_λ = Jᵀ(JJᵀ + λ²I)⁻¹) into `out` (n entries), without heap allocation.
///
/// * `jacobian`: the 6×n frame Jacobian J (m/rad and 1 per column for revolute
///   joints, LOCAL_WORLD_ALIGNED).
/// * `task`: e, the wanted [linear; angular] change or velocity (m, rad or m/s,
///   rad/s; Δq then comes out in rad or rad/s).
/// * `damping`: λ ≥ 0, in the units of J; λ² is added to the diagonal of JJᵀ.
/// * `null_space`: z (n entries, the unit of Δq) to follow in the null space of
///   J, or `None` for z = 0 (the damped minimum-norm step).
///
/// Errors: wrong lengths, a negative or non-finite λ, or JJᵀ + λ²I not
/// positive definite (singular J with λ = 0, non-finite entries).
pub fn damped_least_squares(
    jacobian: &Matrix6xX<f64>,
    task: &Vector6<f64>,
    damping: f64,
    null_space: Option<&[f64]>,
    out: &mut [f64],
) -> Result<(), KinematicsError> {
    let n = jacobian.ncols();
    if out.len() != n {
        return Err(KinematicsError::WrongLength {
            what: "damped least squares output".into(),
            expected: n,
            got: out.len(),
        });
    }
    if let Some(z) = null_space
        && z.len() != n
    {
        return Err(KinematicsError::WrongLength {
            what: "damped least squares null-space vector".into(),
            expected: n,
            got: z.len(),
        });
    }
    if !(damping.is_finite() && damping >= 0.0) {
        return Err(KinematicsError::InvalidDamping { damping });
    }
    let jac = jacobian;
    // J Jᵀ + λ²I: each entry accumulated with fused multiply–add (one rounding
    // per term, the same on every CPU; it is also what nalgebra's matrix
    // product computes on FMA hardware, so earlier results are kept bit for bit).
    let mut jjt = Matrix6::identity() * (damping * damping);
    for r in 0..6 {
        for c in r..6 {
            let mut s = 0.0;
            for j in 0..n {
                s = jac[(r, j)].mul_add(jac[(c, j)], s);
            }
            jjt[(r, c)] += s;
            if c != r {
                jjt[(c, r)] += s;
            }
        }
    }
    let ch = jjt
        .cholesky()
        .ok_or(KinematicsError::NotPositiveDefinite { damping })?;
    // Jᵀ y for y = (JJᵀ + λ²I)⁻¹ x, entry j of the result.
    let jt_times = |y: &Vector6<f64>, j: usize| -> f64 {
        let mut s = 0.0;
        for r in 0..6 {
            s += jac[(r, j)] * y[r];
        }
        s
    };
    let y_task = ch.solve(task);
    match null_space {
        None => {
            for (j, o) in out.iter_mut().enumerate() {
                *o = jt_times(&y_task, j);
            }
        }
        Some(z) => {
            // Δq = J⁺_λ e + (z − J⁺_λ J z), with J z = Σ_j J[:, j] z_j.
            let mut jz = Vector6::zeros();
            for (j, zj) in z.iter().enumerate() {
                for r in 0..6 {
                    jz[r] += jac[(r, j)] * zj;
                }
            }
            let y_null = ch.solve(&jz);
            for (j, o) in out.iter_mut().enumerate() {
                *o = jt_times(&y_task, j) + (z[j] - jt_times(&y_null, j));
            }
        }
    }
    Ok(())
}
