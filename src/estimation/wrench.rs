//! External wrench at the beam frame from the joint external-torque estimate:
//! F₀ = least-squares solution of J_b(q)ᵀ F₀ = τ̂_ext (J_b in
//! LOCAL_WORLD_ALIGNED), and F_b = blockdiag(R_b, R_b)ᵀ F₀.
//!
//! Both 6-vectors are [force (N); torque (N·m)], at the origin of {b}. F₀ has
//! base-frame axes, F_b the axes of {b}.

use super::{EstimationError, FrankaLog};
use crate::kinematics::{Chain, FrameKinematics};
use nalgebra::{DMatrix, Matrix3, Vector3};

/// Which frame's axes a wrench component is expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WrenchFrame {
    /// Base-frame axes (F₀).
    Base,
    /// Beam-frame axes (F_b).
    Beam,
}

/// One component of the wrench: `index` 0..3 force x, y, z; 3..6 torque x, y, z.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WrenchComponent {
    /// Axes.
    pub frame: WrenchFrame,
    /// 0-based index into [F; τ].
    pub index: usize,
}

impl WrenchComponent {
    /// τ_y⁰, the signal of the parameter-estimation runs (at their start poses it
    /// equals −τ_z^b).
    pub const BASE_TORQUE_Y: Self = Self {
        frame: WrenchFrame::Base,
        index: 4,
    };
    /// τ_z^b, the bending moment of the beam, used by the metric V.
    pub const BEAM_TORQUE_Z: Self = Self {
        frame: WrenchFrame::Beam,
        index: 5,
    };
}

/// The wrench of every sample of a log.
#[derive(Debug, Clone, PartialEq)]
pub struct Wrenches {
    /// Sample spacing, s.
    pub dt: f64,
    /// F₀ = [F; τ] in base axes (samples × 6), N and N·m.
    pub base: DMatrix<f64>,
    /// F_b = [F; τ] in beam axes (samples × 6), N and N·m.
    pub beam: DMatrix<f64>,
}

impl Wrenches {
    /// One component as a contiguous time series. Panics-free: an index ≥ 6 gives
    /// an error.
    pub fn component(&self, c: WrenchComponent) -> Result<&[f64], EstimationError> {
        if c.index >= 6 {
            return Err(EstimationError::Mismatch {
                what: "wrench component",
                reason: format!(
                    "index {} given; use 0..=2 for force, 3..=5 for torque",
                    c.index
                ),
            });
        }
        let m = match c.frame {
            WrenchFrame::Base => &self.base,
            WrenchFrame::Beam => &self.beam,
        };
        let n = m.nrows();
        Ok(&m.as_slice()[c.index * n..(c.index + 1) * n])
    }
}

/// Least squares min ‖A x − b‖ for A = Jᵀ (n × 6, n ≥ 6) by Householder QR, in
/// place on preallocated storage (no allocation per sample).
struct LeastSquares6 {
    /// A, column-major n × 6, overwritten by the reflectors and R.
    a: Vec<f64>,
    n: usize,
    rhs: Vec<f64>,
}

impl LeastSquares6 {
    fn new(n: usize) -> Self {
        Self {
            a: vec![0.0; 6 * n],
            n,
            rhs: vec![0.0; n],
        }
    }

    /// Solve with A = jᵀ and b = tau. Returns None if A is (numerically)
    /// rank-deficient.
    fn solve(&mut self, j: &nalgebra::Matrix6xX<f64>, tau: &[f64]) -> Option<[f64; 6]> {
        let n = self.n;
        for c in 0..6 {
            for r in 0..n {
                self.a[c * n + r] = j[(c, r)];
            }
        }
        self.rhs.copy_from_slice(tau);
        let scale = self.a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut diag = [0.0; 6];
        for k in 0..6 {
            let col = &mut self.a[k * n..(k + 1) * n];
            let norm = col[k..].iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm <= 1e-12 * scale.max(f64::MIN_POSITIVE) {
                return None;
            }
            let alpha = if col[k] > 0.0 { -norm } else { norm };
            // v = x − alpha e_k stored in col[k..]; H = I − 2 v vᵀ / vᵀv.
            col[k] -= alpha;
            let vtv = col[k..].iter().map(|v| v * v).sum::<f64>();
            diag[k] = alpha;
            let (head, tail) = self.a.split_at_mut((k + 1) * n);
            let v = &head[k * n + k..(k + 1) * n];
            for c in 0..(5 - k) {
                let other = &mut tail[c * n + k..(c + 1) * n];
                let f = 2.0 * v.iter().zip(other.iter()).map(|(a, b)| a * b).sum::<f64>() / vtv;
                other.iter_mut().zip(v).for_each(|(o, vi)| *o -= f * vi);
            }
            let r = &mut self.rhs[k..];
            let f = 2.0 * v.iter().zip(r.iter()).map(|(a, b)| a * b).sum::<f64>() / vtv;
            r.iter_mut().zip(v).for_each(|(o, vi)| *o -= f * vi);
        }
        // Back substitution R x = (Qᵀ b)[0..6]; R's diagonal is in `diag`, its
        // strict upper part in a[c·n + r] for r < c.
        let mut x = [0.0; 6];
        for r in (0..6).rev() {
            let mut s = self.rhs[r];
            for (c, xc) in x.iter().enumerate().skip(r + 1) {
                s -= self.a[c * n + r] * xc;
            }
            x[r] = s / diag[r];
        }
        Some(x)
    }
}

/// Wrench at the beam frame for every sample of `log`, with `chain` the
/// kinematics from the base to the beam frame (e.g.
/// `Chain::from_urdf_file(urdf, "panda_link0", "pendulum_rod")`).
pub fn estimate_wrenches(chain: &Chain, log: &FrankaLog) -> crate::Result<Wrenches> {
    let n = chain.dof();
    if n != log.dof() {
        return Err(EstimationError::Mismatch {
            what: "chain and log",
            reason: format!(
                "the chain has {n} joints but the log {}; load the chain of the logged robot",
                log.dof()
            ),
        }
        .into());
    }
    if n < 6 {
        return Err(EstimationError::Mismatch {
            what: "chain",
            reason: format!("{n} joints cannot determine a 6-D wrench; at least 6 are needed"),
        }
        .into());
    }
    let samples = log.len();
    let mut fk = FrameKinematics::new(n);
    let mut ls = LeastSquares6::new(n);
    let (mut q, mut tau) = (vec![0.0; n], vec![0.0; n]);
    let mut base = DMatrix::zeros(samples, 6);
    let mut beam = DMatrix::zeros(samples, 6);
    for k in 0..samples {
        for i in 0..n {
            q[i] = log.q[(k, i)];
            tau[i] = log.tau_ext[(k, i)];
        }
        chain.pose_jacobian(&q, &mut fk)?;
        let f0 = ls
            .solve(&fk.jacobian, &tau)
            .ok_or(EstimationError::SingularJacobian {
                sample: k,
                time: k as f64 * log.dt,
            })?;
        let rt: Matrix3<f64> = fk.rotation.transpose();
        let fb = rt * Vector3::new(f0[0], f0[1], f0[2]);
        let tb = rt * Vector3::new(f0[3], f0[4], f0[5]);
        for i in 0..6 {
            base[(k, i)] = f0[i];
        }
        for i in 0..3 {
            beam[(k, i)] = fb[i];
            beam[(k, 3 + i)] = tb[i];
        }
    }
    Ok(Wrenches {
        dt: log.dt,
        base,
        beam,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector, Matrix6xX};

    #[test]
    fn householder_matches_normal_equations() {
        let j = Matrix6xX::from_fn(7, |r, c| {
            ((r * 7 + c * 3) as f64 * 0.37).sin() + if r == c { 2.0 } else { 0.0 }
        });
        let tau = [0.3, -1.2, 0.7, 2.0, -0.4, 0.1, 0.9];
        let x = LeastSquares6::new(7).solve(&j, &tau).unwrap();
        let a: DMatrix<f64> = DMatrix::from_fn(7, 6, |r, c| j[(c, r)]);
        let b = DVector::from_row_slice(&tau);
        let reference = (a.transpose() * &a)
            .lu()
            .solve(&(a.transpose() * b))
            .unwrap();
        for i in 0..6 {
            approx::assert_relative_eq!(x[i], reference[i], max_relative = 1e-10, epsilon = 1e-12);
        }
        // A rank-deficient Jacobian is reported, not solved.
        let mut s = j.clone();
        let row0 = s.row(0).into_owned();
        s.set_row(1, &row0);
        assert!(LeastSquares6::new(7).solve(&s, &tau).is_none());
    }
}
