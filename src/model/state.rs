//! The state layout of the models, x = [q, θ, q̇, θ̇] (eq. 10) for the beam
//! setup, x = [q, θ_1..θ_K, q̇, θ̇_1..θ̇_K] for K beam copies driven by the same
//! arm ([`super::ScenarioSetup`]) and x = [q, q̇] for the rigid arm, and the
//! rest state every motion starts from.
//!
//! With n joints and K beams: q = x[0..n] (rad), θ_j = x[n + j] (rad),
//! q̇ = x[n+K..2n+K] (rad/s), θ̇_j = x[2n+K+j] (rad/s), nx = 2n + 2K. K = 1 is
//! the beam setup (θ = x[n], θ̇ = x[2n+1]); K = 0 the rigid arm (nx = 2n).
//! [`super::LaggedSetup`] appends its reference velocity after this layout.
//! [`super::SensitivitySetup`] uses the K-beam layout with K = 1 + P: θ_1 = θ
//! and θ_{1+p} = S_p = ∂θ/∂(parameter p), θ̇_{1+p} = Ṡ_p
//! ([`StateLayout::sensitivity`]).

use super::{ModelError, Pendulum};
use crate::kinematics::Chain;
use std::ops::Range;

/// Where q, θ_j, q̇ and θ̇_j live in a state x.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateLayout {
    /// Number of joints n.
    pub n: usize,
    /// Number of beam angles K carried by x: 1 for x = [q, θ, q̇, θ̇], 0 for
    /// x = [q, q̇], K for the scenario copies [q, θ_1..θ_K, q̇, θ̇_1..θ̇_K].
    pub beams: usize,
}

impl StateLayout {
    /// x = [q, θ, q̇, θ̇] for `n` joints.
    pub const fn beam(n: usize) -> Self {
        Self { n, beams: 1 }
    }
    /// x = [q, q̇] for `n` joints.
    pub const fn rigid(n: usize) -> Self {
        Self { n, beams: 0 }
    }
    /// x = [q, θ_1..θ_K, q̇, θ̇_1..θ̇_K] for `n` joints and K = `beams` copies.
    pub const fn scenarios(n: usize, beams: usize) -> Self {
        Self { n, beams }
    }
    /// x = [q, θ, S_1..S_P, q̇, θ̇, Ṡ_1..Ṡ_P] for `n` joints and P =
    /// `parameters` sensitivities S_p = ∂θ/∂(parameter p) (rad per unit of
    /// the parameter): the K-beam layout with K = 1 + P, S_p at
    /// [`StateLayout::theta_of`]`(1 + p)`, Ṡ_p at [`StateLayout::dtheta_of`]`(1 + p)`.
    pub const fn sensitivity(n: usize, parameters: usize) -> Self {
        Self {
            n,
            beams: 1 + parameters,
        }
    }
    /// Where entry `i` of a one-beam point z = (q, θ, q̇, θ̇, u) (3n + 2
    /// entries) lives in (x, u) of this layout when its θ, θ̇ are beam `j`'s:
    /// for scattering a one-beam derivative (e.g. ∇²θ̈) into a K-beam model's.
    pub const fn beam_point_index(&self, j: usize, i: usize) -> usize {
        let n = self.n;
        if i < n {
            i
        } else if i == n {
            self.theta_of(j)
        } else if i <= 2 * n {
            self.dq() + i - n - 1
        } else if i == 2 * n + 1 {
            self.dtheta_of(j)
        } else {
            self.nx() + i - 2 * n - 2
        }
    }
    /// The kinematic rows of ẋ for this layout: d(q, θ_1..θ_K)/dt =
    /// (q̇, θ̇_1..θ̇_K) and dq̇/dt = u (the θ̈_j rows are left to the caller).
    pub fn kinematic_rows(&self, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        let dq0 = self.dq();
        xdot[..dq0].copy_from_slice(&x[dq0..dq0 + self.n + self.beams]);
        xdot[self.dq_range()].copy_from_slice(u);
    }
    /// The arm rows of every layout as an exact double integrator
    /// ([`super::Dynamics::double_integrator`]): q at 0, q̇ at
    /// [`StateLayout::dq`], driven by u = q̈ from input 0.
    pub const fn double_integrator(&self) -> super::DoubleIntegrator {
        super::DoubleIntegrator {
            n: self.n,
            position: 0,
            velocity: self.dq(),
            input: 0,
        }
    }
    /// Whether x carries at least one beam angle.
    pub const fn has_beam(&self) -> bool {
        self.beams > 0
    }
    /// State dimension nx = 2n + 2K.
    pub const fn nx(&self) -> usize {
        2 * (self.n + self.beams)
    }
    /// Index of θ_j in x (j < K), rad.
    pub const fn theta_of(&self, j: usize) -> usize {
        debug_assert!(j < self.beams);
        self.n + j
    }
    /// Index of θ̇_j in x (j < K), rad/s.
    pub const fn dtheta_of(&self, j: usize) -> usize {
        debug_assert!(j < self.beams);
        2 * self.n + self.beams + j
    }
    /// Indices of q in x.
    pub const fn q(&self) -> Range<usize> {
        0..self.n
    }
    /// Offset of q̇ in x.
    pub const fn dq(&self) -> usize {
        self.n + self.beams
    }
    /// Indices of q̇ in x.
    pub const fn dq_range(&self) -> Range<usize> {
        self.dq()..self.dq() + self.n
    }
    /// Index of θ (the first beam, θ_1) in x (beam layouts).
    pub const fn theta(&self) -> Option<usize> {
        if self.has_beam() { Some(self.n) } else { None }
    }
    /// Index of θ̇ (the first beam's) in x (beam layouts).
    pub const fn dtheta(&self) -> Option<usize> {
        if self.has_beam() {
            Some(2 * self.n + self.beams)
        } else {
            None
        }
    }
    /// Index of θ in a beam layout (n); for the models that always carry the beam.
    pub const fn theta_index(&self) -> usize {
        self.n
    }
    /// Index of θ̇ in a one-beam layout (2n + 1).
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
        assert_eq!(StateLayout::scenarios(7, 1), b);
        let s = StateLayout::scenarios(7, 3);
        assert_eq!(s.nx(), 20);
        assert_eq!((s.theta_of(0), s.theta_of(2), s.dq()), (7, 9, 10));
        assert_eq!(s.dq_range(), 10..17);
        assert_eq!((s.dtheta_of(0), s.dtheta_of(2)), (17, 19));
        assert_eq!(StateLayout::sensitivity(7, 2), s);
        // z = (q, θ, q̇, θ̇, u) of beam 1 into (x, u).
        let z: Vec<usize> = [0, 6, 7, 8, 14, 15, 16, 22]
            .iter()
            .map(|&i| s.beam_point_index(1, i))
            .collect();
        assert_eq!(z, vec![0, 6, 8, 10, 16, 18, 20, 26]);
    }
}
