//! The state layout of the models, x = [q, θ, q̇, θ̇] (eq. 10) for the beam
//! setup and x = [q, q̇] for the rigid arm, and the rest state every motion
//! starts from.
//!
//! With n joints: q = x[0..n] (rad), θ = x[n] (rad), q̇ = x[n+1..2n+1] (rad/s),
//! θ̇ = x[2n+1] (rad/s), nx = 2n + 2; the rigid arm drops θ and θ̇ (nx = 2n).
//! [`super::LaggedSetup`] appends its reference velocity after this layout.

use super::{ModelError, Pendulum};
use crate::kinematics::Chain;
use std::ops::Range;

/// Where q, θ, q̇ and θ̇ live in a state x.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateLayout {
    /// Number of joints n.
    pub n: usize,
    /// Whether x carries the beam angle: x = [q, θ, q̇, θ̇] (else x = [q, q̇]).
    pub beam: bool,
}

impl StateLayout {
    /// x = [q, θ, q̇, θ̇] for `n` joints.
    pub const fn beam(n: usize) -> Self {
        Self { n, beam: true }
    }
    /// x = [q, q̇] for `n` joints.
    pub const fn rigid(n: usize) -> Self {
        Self { n, beam: false }
    }
    /// State dimension nx (2n + 2 with the beam, 2n without).
    pub const fn nx(&self) -> usize {
        2 * self.n + if self.beam { 2 } else { 0 }
    }
    /// Indices of q in x.
    pub const fn q(&self) -> Range<usize> {
        0..self.n
    }
    /// Offset of q̇ in x.
    pub const fn dq(&self) -> usize {
        self.n + if self.beam { 1 } else { 0 }
    }
    /// Indices of q̇ in x.
    pub const fn dq_range(&self) -> Range<usize> {
        self.dq()..self.dq() + self.n
    }
    /// Index of θ in x (beam layouts).
    pub const fn theta(&self) -> Option<usize> {
        if self.beam { Some(self.n) } else { None }
    }
    /// Index of θ̇ in x (beam layouts).
    pub const fn dtheta(&self) -> Option<usize> {
        if self.beam {
            Some(2 * self.n + 1)
        } else {
            None
        }
    }
    /// Index of θ in a beam layout (n); for the models that always carry the beam.
    pub const fn theta_index(&self) -> usize {
        self.n
    }
    /// Index of θ̇ in a beam layout (2n + 1).
    pub const fn dtheta_index(&self) -> usize {
        2 * self.n + 1
    }
    /// Check that a state has nx entries.
    pub fn check(&self, what: &str, x: &[f64]) -> Result<(), ModelError> {
        if x.len() == self.nx() {
            Ok(())
        } else {
            Err(ModelError::WrongLength {
                what: what.into(),
                expected: self.nx(),
                got: x.len(),
            })
        }
    }
}

/// The rest state [q0, θ*(R_b(q0)), 0, 0] of the beam setup: the arm at rest
/// at q0 (rad) and the beam at rest at its equilibrium there. Every motion
/// starts from it (the OCP's x_0, every simulated plant).
///
/// Errors: q0 of the wrong length or non-finite, or no equilibrium.
pub fn rest_state(chain: &Chain, pendulum: &Pendulum, q0: &[f64]) -> Result<Vec<f64>, ModelError> {
    let theta = super::setup::equilibrium_on_chain(chain, pendulum, q0)?;
    let s = StateLayout::beam(chain.dof());
    let mut x = vec![0.0; s.nx()];
    x[s.q()].copy_from_slice(q0);
    x[s.theta_index()] = theta;
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::StateLayout;

    #[test]
    fn beam_and_rigid_layouts() {
        let b = StateLayout::beam(7);
        assert_eq!(b.nx(), 16);
        assert_eq!((b.theta(), b.dq(), b.dtheta()), (Some(7), 8, Some(15)));
        assert_eq!(b.dq_range(), 8..15);
        let r = StateLayout::rigid(7);
        assert_eq!(r.nx(), 14);
        assert_eq!((r.theta(), r.dq(), r.dtheta()), (None, 7, None));
    }
}
