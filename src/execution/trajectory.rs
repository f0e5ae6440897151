//! 1 kHz joint trajectories: construction and resampling, limit checks against a
//! robot's hardware limits, and CSV export of the joint-velocity reference and of
//! the full state.
//!
//! # Sampling convention
//! A [`JointTrajectory`] has `N` samples at t_k = k·dt, k = 0..N−1 (rows) for `n`
//! joints (columns). Row k of `acceleration` is the q̈ held constant on
//! [t_k, t_k + dt); after the last interval [t_{N−1}, t_N) the acceleration is
//! zero. A consistent trajectory satisfies the exact double-integrator update
//! q_{k+1} = q_k + q̇_k·dt + ½q̈_k·dt², q̇_{k+1} = q̇_k + q̈_k·dt
//! ([`JointTrajectory::integration_defect`] measures it). A trajectory that ends
//! at rest therefore has a zero last row of `acceleration`.
//!
//! # Jerk
//! The jerk is the step of the held acceleration divided by dt:
//! j_k = (q̈_k − q̈_{k−1})/dt at t_k, for k = 0..N, with q̈_{−1} = 0 (the step
//! from rest at the start) and q̈_N = 0 (the step back to zero at the end).

mod check;
mod io;

pub use check::{DEFAULT_LIMIT_TOLERANCE, LimitViolation};

use nalgebra::DMatrix;
use thiserror::Error;

/// A joint trajectory on a uniform grid (rows: samples; columns: joints).
///
/// Fields are public for convenience; [`JointTrajectory::new`] validates them,
/// and every checking or exporting method validates them again, so a trajectory
/// edited by hand cannot slip through with a wrong shape or a NaN.
#[derive(Debug, Clone, PartialEq)]
pub struct JointTrajectory {
    /// Sample spacing, s.
    pub dt: f64,
    /// q, rad.
    pub position: DMatrix<f64>,
    /// q̇, rad/s.
    pub velocity: DMatrix<f64>,
    /// q̈ held on [t_k, t_k + dt), rad/s².
    pub acceleration: DMatrix<f64>,
}

/// Which quantity a limit applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum LimitKind {
    /// Joint position.
    Position,
    /// Joint velocity.
    Velocity,
    /// Joint acceleration.
    Acceleration,
    /// Joint jerk (including the steps where the acceleration changes).
    Jerk,
}

/// Worst use of each limit, as a fraction of the limit (1.0 = at the limit).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LimitUsage {
    /// Per joint: max |q − mid| / half-range, with mid and half-range of
    /// [lower, upper] (1.0 = at a position bound).
    pub position: Vec<f64>,
    /// Per joint: max |q̇| / limit.
    pub velocity: Vec<f64>,
    /// Per joint: max |q̈| / limit.
    pub acceleration: Vec<f64>,
    /// Per joint: max |jerk| / limit.
    pub jerk: Vec<f64>,
}

impl LimitUsage {
    /// The largest fraction over all joints and kinds, with its kind and joint.
    pub fn worst(&self) -> (LimitKind, usize, f64) {
        let mut best = (LimitKind::Position, 0, f64::NEG_INFINITY);
        for (kind, v) in [
            (LimitKind::Position, &self.position),
            (LimitKind::Velocity, &self.velocity),
            (LimitKind::Acceleration, &self.acceleration),
            (LimitKind::Jerk, &self.jerk),
        ] {
            for (j, &u) in v.iter().enumerate() {
                if u > best.2 {
                    best = (kind, j, u);
                }
            }
        }
        best
    }
}

/// Errors of trajectory checking and export.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// A limit is exceeded: the worst violation (largest excess relative to
    /// the limit's scale), when the first one happened and how many
    /// (sample, joint, kind) entries violate.
    #[error(transparent)]
    LimitViolation(#[from] LimitViolation),
    /// The trajectory and the limits have different joint counts, or the matrices disagree.
    #[error("trajectory shape mismatch: {0}")]
    Shape(String),
    /// The trajectory contains NaN or infinity.
    #[error("trajectory contains a non-finite value at sample {sample}, joint {joint}")]
    NonFinite {
        /// Sample index.
        sample: usize,
        /// Joint index.
        joint: usize,
    },
    /// A parameter (time step, tolerance, resampling ratio, limits) is invalid.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// Writing a file failed.
    #[error("cannot write '{path}': {source}")]
    Io {
        /// Path.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// Reading a trajectory CSV failed.
    #[error("cannot read trajectory CSV '{path}': {reason}")]
    Parse {
        /// Path.
        path: String,
        /// What was wrong.
        reason: String,
    },
}

impl JointTrajectory {
    /// Build a trajectory and validate it: `dt` finite and > 0; the three
    /// matrices the same shape with at least one sample and one joint; every
    /// value finite. Consistency of q, q̇, q̈ is not required (see
    /// [`JointTrajectory::integration_defect`]).
    pub fn new(
        dt: f64,
        position: DMatrix<f64>,
        velocity: DMatrix<f64>,
        acceleration: DMatrix<f64>,
    ) -> Result<Self, TrajectoryError> {
        let t = Self {
            dt,
            position,
            velocity,
            acceleration,
        };
        t.validate()?;
        Ok(t)
    }

    /// Integrate held accelerations exactly from (q0, q̇0): `acceleration` has M
    /// rows (one per interval [t_k, t_k + dt)), the result has M + 1 samples and
    /// a zero last acceleration row.
    pub fn from_accelerations(
        dt: f64,
        q0: &[f64],
        dq0: &[f64],
        acceleration: &DMatrix<f64>,
    ) -> Result<Self, TrajectoryError> {
        let n = acceleration.ncols();
        if q0.len() != n || dq0.len() != n {
            return Err(TrajectoryError::Shape(format!(
                "q0 has {} and dq0 {} entries but the accelerations have {} joints",
                q0.len(),
                dq0.len(),
                n
            )));
        }
        let m = acceleration.nrows();
        let mut q = DMatrix::zeros(m + 1, n);
        let mut dq = DMatrix::zeros(m + 1, n);
        let mut a = DMatrix::zeros(m + 1, n);
        for j in 0..n {
            q[(0, j)] = q0[j];
            dq[(0, j)] = dq0[j];
            for k in 0..m {
                let ak = acceleration[(k, j)];
                a[(k, j)] = ak;
                q[(k + 1, j)] = q[(k, j)] + dq[(k, j)] * dt + 0.5 * ak * dt * dt;
                dq[(k + 1, j)] = dq[(k, j)] + ak * dt;
            }
        }
        Self::new(dt, q, dq, a)
    }

    /// Build from optimiser nodes: `position` and `velocity` at N + 1 nodes and
    /// `controls` (q̈) with N rows held on each interval (the reference CSVs'
    /// layout without their `nan` last row). The last acceleration row is zero.
    pub fn from_nodes(
        dt: f64,
        position: DMatrix<f64>,
        velocity: DMatrix<f64>,
        controls: &DMatrix<f64>,
    ) -> Result<Self, TrajectoryError> {
        if controls.nrows() + 1 != position.nrows() || controls.ncols() != position.ncols() {
            return Err(TrajectoryError::Shape(format!(
                "controls are {}x{} but N+1 = {} nodes of {} joints need {}x{}",
                controls.nrows(),
                controls.ncols(),
                position.nrows(),
                position.ncols(),
                position.nrows().saturating_sub(1),
                position.ncols()
            )));
        }
        let mut a = DMatrix::zeros(position.nrows(), position.ncols());
        a.rows_mut(0, controls.nrows()).copy_from(controls);
        Self::new(dt, position, velocity, a)
    }

    /// Check `dt`, shapes and finiteness (what [`JointTrajectory::new`] checks).
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(TrajectoryError::InvalidArgument(format!(
                "dt = {} s; the sample spacing must be finite and positive",
                self.dt
            )));
        }
        let shape = self.position.shape();
        if shape.0 == 0 || shape.1 == 0 {
            return Err(TrajectoryError::Shape(format!(
                "position is {}x{}; need at least one sample and one joint",
                shape.0, shape.1
            )));
        }
        for (name, m) in [
            ("velocity", &self.velocity),
            ("acceleration", &self.acceleration),
        ] {
            if m.shape() != shape {
                return Err(TrajectoryError::Shape(format!(
                    "{name} is {}x{} but position is {}x{}",
                    m.nrows(),
                    m.ncols(),
                    shape.0,
                    shape.1
                )));
            }
        }
        let matrices = [&self.position, &self.velocity, &self.acceleration];
        if crate::kinematics::all_finite(matrices.map(|m| m.as_slice())) {
            return Ok(());
        }
        // Column-major storage: the first non-finite entry in memory order is
        // the first in joint-then-sample order.
        for m in matrices {
            if let Some(i) = m.as_slice().iter().position(|v| !v.is_finite()) {
                return Err(TrajectoryError::NonFinite {
                    sample: i % shape.0,
                    joint: i / shape.0,
                });
            }
        }
        Ok(())
    }

    /// Number of samples N.
    pub fn len(&self) -> usize {
        self.position.nrows()
    }

    /// True if there are no samples (never for a validated trajectory).
    pub fn is_empty(&self) -> bool {
        self.position.nrows() == 0
    }

    /// Number of joints n.
    pub fn dof(&self) -> usize {
        self.position.ncols()
    }

    /// Time of sample k, s.
    pub fn time(&self, k: usize) -> f64 {
        k as f64 * self.dt
    }

    /// Time of the last sample, (N − 1)·dt, s.
    pub fn duration(&self) -> f64 {
        self.time(self.len().saturating_sub(1))
    }

    /// Jerk step j_k = (q̈_k − q̈_{k−1})/dt of joint `joint` at t_k, for
    /// k = 0..=N (q̈_{−1} = q̈_N = 0), rad/s³.
    pub fn jerk(&self, k: usize, joint: usize) -> f64 {
        let n = self.len();
        let cur = if k < n {
            self.acceleration[(k, joint)]
        } else {
            0.0
        };
        let prev = if k > 0 && k <= n {
            self.acceleration[(k - 1, joint)]
        } else {
            0.0
        };
        (cur - prev) / self.dt
    }

    /// Largest deviation from the exact double-integrator update over all
    /// intervals: max over k, j of |q_{k+1} − q_k − q̇_k dt − ½q̈_k dt²|/dt and
    /// |q̇_{k+1} − q̇_k − q̈_k dt|, in rad/s (position defects divided by dt so
    /// both read as velocity errors).
    pub fn integration_defect(&self) -> f64 {
        let dt = self.dt;
        let mut worst = 0.0_f64;
        for j in 0..self.dof() {
            for k in 0..self.len().saturating_sub(1) {
                let (q, dq, a) = (
                    self.position[(k, j)],
                    self.velocity[(k, j)],
                    self.acceleration[(k, j)],
                );
                let eq = (self.position[(k + 1, j)] - q - dq * dt - 0.5 * a * dt * dt) / dt;
                let ev = self.velocity[(k + 1, j)] - dq - a * dt;
                worst = worst.max(eq.abs()).max(ev.abs());
            }
        }
        worst
    }

    /// Resample onto a finer grid `dt_fine` by holding each interval's
    /// acceleration (exact for piecewise-constant q̈, e.g. an optimiser's 10 ms
    /// nodes to the robot's 1 kHz). `dt / dt_fine` must be an integer r (within
    /// 1e-9); the result has (N − 1)·r + 1 samples, coincides with `self` at the
    /// coarse samples and keeps the last sample's acceleration.
    pub fn resample_held(&self, dt_fine: f64) -> Result<Self, TrajectoryError> {
        self.validate()?;
        if !(dt_fine.is_finite() && dt_fine > 0.0) {
            return Err(TrajectoryError::InvalidArgument(format!(
                "dt_fine = {dt_fine} s; must be finite and positive"
            )));
        }
        let ratio = self.dt / dt_fine;
        let r = ratio.round();
        if r < 1.0 || (ratio - r).abs() > 1e-9 * ratio.max(1.0) {
            return Err(TrajectoryError::InvalidArgument(format!(
                "dt = {} s is not an integer multiple of dt_fine = {dt_fine} s (ratio {ratio}); \
                 choose a dt_fine that divides dt",
                self.dt
            )));
        }
        let (n_coarse, n) = (self.len(), self.dof());
        // Counted in f64: `as usize` saturates and the product would overflow.
        let limit = super::MAX_SIMULATION_SAMPLES;
        if (n_coarse - 1) as f64 * r + 1.0 > limit as f64 {
            return Err(TrajectoryError::InvalidArgument(format!(
                "resampling {} s at dt_fine = {} s takes more than {limit} samples; \
                 use a larger dt_fine",
                self.duration(),
                crate::fmt::Num(dt_fine)
            )));
        }
        let r = r as usize;
        let rows = (n_coarse - 1) * r + 1;
        let mut q = DMatrix::zeros(rows, n);
        let mut dq = DMatrix::zeros(rows, n);
        let mut a = DMatrix::zeros(rows, n);
        for j in 0..n {
            for k in 0..n_coarse {
                let (qk, vk, ak) = (
                    self.position[(k, j)],
                    self.velocity[(k, j)],
                    self.acceleration[(k, j)],
                );
                let subs = if k + 1 < n_coarse { r } else { 1 };
                for s in 0..subs {
                    let tau = s as f64 * dt_fine;
                    let row = k * r + s;
                    q[(row, j)] = qk + vk * tau + 0.5 * ak * tau * tau;
                    dq[(row, j)] = vk + ak * tau;
                    a[(row, j)] = ak;
                }
            }
        }
        Self::new(dt_fine, q, dq, a)
    }
}
