//! Joint-space shaping: convolution of a 1 kHz joint trajectory with a shaper.

use super::{Shaper, ShapingError, SnappedShaper};
use crate::execution::{JointTrajectory, LimitUsage, TrajectoryError};
use crate::kinematics::Limits;
use nalgebra::DMatrix;

/// Largest |q̇| (rad/s) at the first and last sample, and |q̈|·dt at the last,
/// for a trajectory to count as rest-to-rest.
pub const REST_TOLERANCE: f64 = 1e-6;

/// A shaped joint trajectory with the result of its limit check.
#[derive(Debug)]
pub struct ShapedTrajectory {
    /// The shaped trajectory (N + n_m samples for a shaper whose last impulse
    /// is delayed by n_m samples).
    pub trajectory: JointTrajectory,
    /// The shaper actually applied (snapped to the trajectory's dt).
    pub shaper: SnappedShaper,
    /// [`JointTrajectory::check_limits`] of `trajectory`: the usage if
    /// feasible, the worst violation if not.
    pub limit_check: Result<LimitUsage, TrajectoryError>,
}

impl ShapedTrajectory {
    /// True if the shaped trajectory passes the limit check.
    pub fn is_feasible(&self) -> bool {
        self.limit_check.is_ok()
    }
}

/// Check that `traj` starts and ends at rest (see [`REST_TOLERANCE`]).
pub(crate) fn check_rest(traj: &JointTrajectory) -> crate::Result<()> {
    traj.validate()?;
    let last = traj.len() - 1;
    for j in 0..traj.dof() {
        let checks = [
            ("start", "dq", traj.velocity[(0, j)]),
            ("end", "dq", traj.velocity[(last, j)]),
            ("end", "ddq", traj.acceleration[(last, j)] * traj.dt),
        ];
        for (which, what, value) in checks {
            if value.abs() > REST_TOLERANCE {
                return Err(ShapingError::NotAtRest {
                    which,
                    what,
                    joint: j,
                    value: if what == "ddq" {
                        value / traj.dt
                    } else {
                        value
                    },
                }
                .into());
            }
        }
    }
    Ok(())
}

/// Σ_i A_i x[k − n_i] over the sample rows of `x`, extended by `before` for
/// k − n_i < 0 and `after` for k − n_i ≥ N (rows of the output: N + n_m).
pub(crate) fn convolve_rows(
    x: &DMatrix<f64>,
    shaper: &SnappedShaper,
    before: &[f64],
    after: &[f64],
) -> DMatrix<f64> {
    let (n_in, cols) = x.shape();
    let n_max = *shaper.delays.last().unwrap_or(&0);
    let mut out = DMatrix::zeros(n_in + n_max, cols);
    for (&a, &d) in shaper.shaper.amplitudes.iter().zip(&shaper.delays) {
        for k in 0..out.nrows() {
            for j in 0..cols {
                let v = if k < d {
                    before[j]
                } else if k - d >= n_in {
                    after[j]
                } else {
                    x[(k - d, j)]
                };
                out[(k, j)] += a * v;
            }
        }
    }
    out
}

/// Convolve a rest-to-rest trajectory with `shaper` snapped to its dt, without
/// the limit check. Before its start and after its end the trajectory is held
/// at rest, so positions, velocities and held accelerations convolved alike
/// stay exactly consistent (the convolution commutes with integration and the
/// amplitudes sum to 1); the result ends at the input's final position.
pub fn convolve_trajectory(
    traj: &JointTrajectory,
    shaper: &Shaper,
) -> crate::Result<(JointTrajectory, SnappedShaper)> {
    check_rest(traj)?;
    let snapped = shaper.snap(traj.dt)?;
    let n = traj.dof();
    let zeros = vec![0.0; n];
    let first: Vec<f64> = traj.position.row(0).iter().cloned().collect();
    let last: Vec<f64> = traj.position.row(traj.len() - 1).iter().cloned().collect();
    let q = convolve_rows(&traj.position, &snapped, &first, &last);
    let dq = convolve_rows(&traj.velocity, &snapped, &zeros, &zeros);
    let ddq = convolve_rows(&traj.acceleration, &snapped, &zeros, &zeros);
    Ok((JointTrajectory::new(traj.dt, q, dq, ddq)?, snapped))
}

/// Joint-space shaping (the paper's choice for T3): convolve the 1 kHz
/// joint-velocity reference — and consistently q and q̈ — with `shaper`
/// (snapped to `traj.dt`), then run the limit check. `traj` must be
/// rest-to-rest. A limit violation is reported in
/// [`ShapedTrajectory::limit_check`], not as an error.
pub fn shape_joint_trajectory(
    traj: &JointTrajectory,
    shaper: &Shaper,
    limits: &Limits,
) -> crate::Result<ShapedTrajectory> {
    let (trajectory, snapped) = convolve_trajectory(traj, shaper)?;
    let limit_check = trajectory.check_limits(limits);
    if let Err(e) = &limit_check
        && !matches!(e, TrajectoryError::LimitViolation { .. })
    {
        // Shape / invalid limits: a caller error, not infeasibility.
        return Err(limit_check.unwrap_err().into());
    }
    Ok(ShapedTrajectory {
        trajectory,
        shaper: snapped,
        limit_check,
    })
}
