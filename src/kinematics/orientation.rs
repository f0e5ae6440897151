//! The orientation error e_O between two rotation matrices (paper eq. 11f, after
//! Siciliano et al., *Robotics: Modelling, Planning and Control*, §3.7.3) and
//! its Jacobian: the one orientation error of the crate (the OCP's terminal
//! constraint, inverse kinematics, the Cartesian initial guess and Cartesian
//! shaping all use it).
//!
//! e_O(R, R_f) = ½ Σ_i r_{f,i} × r_i, with r_i, r_{f,i} the columns of R and of
//! the target R_f (both in base coordinates).
//!
//! Sign convention: e_O is a residual, *current relative to target*, like the
//! position residual p − p_f: for R = exp([θ n]×) R_f (a rotation of angle θ
//! about the unit base axis n taking R_f to R), e_O = sin θ · n exactly, so
//! e_O ≈ θ n near the target. Siciliano writes the opposite sign,
//! ½ Σ r_i × r_{f,i}; the paper's constraint e_O = 0 does not depend on it. A
//! correction towards the target is therefore −e_O (as p_f − p is for the
//! position): the damped-least-squares callers use [p_f − p; −e_O].
//! e_O = 0 iff R = R_f for rotation differences below π.
//!
//! With ∂r_i/∂q_j = J_ω[:, j] × r_i, ∂e_O/∂q_j = ½ Σ_i r_{f,i} × (J_ω[:, j] × r_i)
//! = L J_ω[:, j] with L = ½ (tr(R_fᵀ R) I − R R_fᵀ) (from a × (b × c) = b(a·c) −
//! c(a·b)); the same L maps the frame's angular velocity to ė_O. For an exact
//! Hessian: ∂²e_O/∂q_j∂q_k = ½ Σ_i r_{f,i} × (∂J_ω,j/∂q_k × r_i + J_ω,j ×
//! (J_ω,k × r_i)), with ∂J_ω,j/∂q_k = J_ω,k × J_ω,j for k < j and 0 otherwise
//! (see the kinematics module documentation).

use nalgebra::{Dyn, Matrix, Matrix3, Matrix3xX, Storage, U3, Vector3};

/// e_O(R, R_f) = ½ Σ_i r_f,i × r_i (columns of `r` = R and `r_target` = R_f,
/// base frame), dimensionless: ≈ the residual angle (rad) times the base-frame
/// axis of the rotation taking R_f to R (the residual sign, see the module
/// documentation). Zero when `r == r_target`.
pub fn orientation_error(r: &Matrix3<f64>, r_target: &Matrix3<f64>) -> Vector3<f64> {
    let mut e = Vector3::zeros();
    for i in 0..3 {
        e += r_target.column(i).cross(&r.column(i));
    }
    e * 0.5
}

/// L = ½ (tr(R_targetᵀ R) I − R R_targetᵀ): the map from the frame's angular
/// velocity ω (base frame, rad/s) to ė_O, so ∂e_O/∂q = L J_ω.
pub fn orientation_error_rate_matrix(r: &Matrix3<f64>, r_target: &Matrix3<f64>) -> Matrix3<f64> {
    let trace = r_target.dot(r);
    (Matrix3::identity() * trace - r * r_target.transpose()) * 0.5
}

/// ∂e_O/∂q (3×n) = L J_ω into `out`, where `j_omega` is the angular block (rows
/// 3..6) of the LOCAL_WORLD_ALIGNED frame Jacobian, 3×n, rad. `out` is resized
/// to n columns if it has a different width (allocation only then).
pub fn orientation_error_jacobian<S>(
    r: &Matrix3<f64>,
    r_target: &Matrix3<f64>,
    j_omega: &Matrix<f64, U3, Dyn, S>,
    out: &mut Matrix3xX<f64>,
) where
    S: Storage<f64, U3, Dyn>,
{
    let n = j_omega.ncols();
    if out.ncols() != n {
        out.resize_horizontally_mut(n, 0.0);
    }
    let l = orientation_error_rate_matrix(r, r_target);
    l.mul_to(j_omega, out);
}
