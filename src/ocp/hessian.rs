//! The terminal block of the OCP's exact Hessian: the curvature of the pose
//! constraints p_b(q_N) = p_f and e_O(q_N) = 0 (the stage blocks are the RK4
//! second-order adjoint, [`crate::integrator::Rk4::step_hessian`]).

use crate::kinematics::FrameKinematics;
use nalgebra::DMatrix;

/// ∇²_q [λ_pᵀ p(q) + λ_oᵀ e_O(q)] from the Jacobian alone.
///
/// With w_i = J_ω[:, i] (zero for prismatic joints) and v_i = J_v[:, i], joints
/// ordered base to tip, a joint m ≤ M moves everything downstream of it, so
/// ∂²p/∂q_m∂q_M = w_m × v_M and ∂²r_c/∂q_m∂q_M = w_m × (w_M × r_c) for each column
/// r_c of R; with e_O = ½ Σ_c r_{f,c} × r_c, λ_o·∂²e_O = ½ Σ_c (λ_o × r_{f,c})·∂²r_c.
pub(crate) fn terminal_hessian(
    kin: &FrameKinematics,
    r_target: &nalgebra::Matrix3<f64>,
    lambda_p: &nalgebra::Vector3<f64>,
    lambda_o: &nalgebra::Vector3<f64>,
    out: &mut DMatrix<f64>,
) {
    let n = out.nrows();
    let a: [nalgebra::Vector3<f64>; 3] =
        std::array::from_fn(|c| 0.5 * lambda_o.cross(&r_target.column(c).into_owned()));
    for big in 0..n {
        let w_big = kin.jacobian.fixed_view::<3, 1>(3, big).into_owned();
        let v_big = kin.jacobian.fixed_view::<3, 1>(0, big).into_owned();
        let wr: [nalgebra::Vector3<f64>; 3] =
            std::array::from_fn(|c| w_big.cross(&kin.rotation.column(c).into_owned()));
        for small in 0..=big {
            let w_small = kin.jacobian.fixed_view::<3, 1>(3, small).into_owned();
            let mut h = lambda_p.dot(&w_small.cross(&v_big));
            for c in 0..3 {
                h += a[c].dot(&w_small.cross(&wr[c]));
            }
            out[(big, small)] = h;
            out[(small, big)] = h;
        }
    }
}
