//! The rigid arm q̈ = u (eq. 1), the aOCP's model.

use super::{Dynamics, JacobianPattern, StateLayout};
use nalgebra::DMatrix;

/// x = [q, q̇] (nx = 2n), u = q̈ (nu = n).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RigidArm {
    /// Number of joints n.
    pub n: usize,
}

impl Dynamics for RigidArm {
    type Workspace = ();
    fn nx(&self) -> usize {
        StateLayout::rigid(self.n).nx()
    }
    fn nu(&self) -> usize {
        self.n
    }
    fn dof(&self) -> usize {
        self.n
    }
    fn new_workspace(&self) {}
    fn eval(&self, _ws: &mut (), x: &[f64], u: &[f64], xdot: &mut [f64]) {
        let s = StateLayout::rigid(self.n);
        xdot[s.q()].copy_from_slice(&x[s.dq_range()]);
        xdot[s.dq_range()].copy_from_slice(u);
    }
    fn eval_with_jacobians(
        &self,
        ws: &mut (),
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut DMatrix<f64>,
        dfdu: &mut DMatrix<f64>,
    ) {
        self.eval(ws, x, u, xdot);
        let dq = StateLayout::rigid(self.n).dq();
        dfdx.as_mut_slice().fill(0.0);
        dfdu.as_mut_slice().fill(0.0);
        for i in 0..self.n {
            dfdx[(i, dq + i)] = 1.0;
            dfdu[(dq + i, i)] = 1.0;
        }
    }

    fn hessian_contraction(
        &self,
        _ws: &mut (),
        _x: &[f64],
        _u: &[f64],
        _weights: &[f64],
        out: &mut DMatrix<f64>,
    ) -> bool {
        // f is linear in (x, u).
        out.fill(0.0);
        true
    }

    fn hessian_pattern(&self) -> Vec<(usize, usize)> {
        Vec::new()
    }

    fn jacobian_pattern(&self) -> JacobianPattern {
        let dq = StateLayout::rigid(self.n).dq();
        JacobianPattern {
            dfdx: (0..self.n).map(|i| (i, dq + i)).collect(),
            dfdu: (0..self.n).map(|i| (dq + i, i)).collect(),
        }
    }
}
