//! Where each variable and constraint lives in the NLP vectors.
//!
//! Variables are interleaved per stage, [x_0, u_0, x_1, u_1, …, x_{N−1}, u_{N−1}, x_N],
//! and constraint rows follow the same order ([defect_0, jerk_1, defect_1, …,
//! jerk_{N−1}, defect_{N−1}, terminal]), so that the constraint Jacobian and the
//! Hessian are banded.

use crate::model::StateLayout;

/// Offsets of the NLP variables and constraint rows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    /// State layout ([q, θ, q̇, θ̇] or [q, q̇]).
    pub state: StateLayout,
    /// Number of intervals N.
    pub intervals: usize,
    /// Number of terminal constraint rows (position and orientation, 0, 3 or 6).
    pub terminal_rows: usize,
}

impl Layout {
    /// nx.
    pub fn nx(&self) -> usize {
        self.state.nx()
    }
    /// nu = n.
    pub fn nu(&self) -> usize {
        self.state.n
    }
    fn stride(&self) -> usize {
        self.nx() + self.nu()
    }
    /// Offset of x_k, k = 0..=N.
    pub fn x(&self, k: usize) -> usize {
        k * self.stride()
    }
    /// Offset of u_k, k = 0..N.
    pub fn u(&self, k: usize) -> usize {
        k * self.stride() + self.nx()
    }
    /// Number of variables.
    pub fn num_variables(&self) -> usize {
        self.intervals * self.stride() + self.nx()
    }
    /// First row of the defect F(x_k, u_k) − x_{k+1}, k = 0..N.
    pub fn defect_row(&self, k: usize) -> usize {
        k * self.nx() + k.saturating_sub(1) * self.nu() + if k >= 1 { self.nu() } else { 0 }
    }
    /// First row of the increment u_k − u_{k−1}, k = 1..N.
    pub fn jerk_row(&self, k: usize) -> usize {
        debug_assert!(k >= 1);
        self.defect_row(k) - self.nu()
    }
    /// First terminal row.
    pub fn terminal_row(&self) -> usize {
        let k = self.intervals;
        k * self.nx() + k.saturating_sub(1) * self.nu()
    }
    /// Number of constraint rows.
    pub fn num_constraints(&self) -> usize {
        self.terminal_row() + self.terminal_rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_contiguous_and_disjoint() {
        let l = Layout {
            state: StateLayout::beam(7),
            intervals: 5,
            terminal_rows: 6,
        };
        let mut next = 0;
        for k in 0..5 {
            if k >= 1 {
                assert_eq!(l.jerk_row(k), next);
                next += l.nu();
            }
            assert_eq!(l.defect_row(k), next);
            next += l.nx();
        }
        assert_eq!(l.terminal_row(), next);
        assert_eq!(l.num_constraints(), next + 6);
        assert_eq!(l.num_variables(), 5 * (16 + 7) + 16);
        assert_eq!(l.u(4) + 7, l.x(5));
    }
}
