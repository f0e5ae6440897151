//! CSV export (and re-import) of joint trajectories.
//!
//! Numbers are written in the shortest form that parses back to the same f64,
//! so a written trajectory round-trips bit for bit. Times are t_k = k·dt.

use super::{JointTrajectory, TrajectoryError};
use crate::kinematics::Limits;
use nalgebra::DMatrix;
use std::fmt::Write as _;
use std::path::Path;

/// Shortest round-trip text of a number; exponent form only for very small or
/// large magnitudes, where the plain form would be long.
struct Shortest(f64);

impl std::fmt::Display for Shortest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (x, a) = (self.0, self.0.abs());
        if a == 0.0 || (1e-5..1e16).contains(&a) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

fn header(prefixes: &[&str], n: usize) -> String {
    let mut h = String::from("t");
    for p in prefixes {
        for j in 1..=n {
            let _ = write!(h, ",{p}{j}");
        }
    }
    h
}

impl JointTrajectory {
    /// Write `t, dq1..dqn` (the joint-velocity reference) after checking `limits`.
    ///
    /// A trajectory that violates a limit is refused with the
    /// [`TrajectoryError::LimitViolation`] of [`JointTrajectory::check_limits`]
    /// and nothing is written. Units: s, rad/s.
    pub fn write_velocity_csv(
        &self,
        path: impl AsRef<Path>,
        limits: &Limits,
    ) -> Result<(), TrajectoryError> {
        self.write_checked(path.as_ref(), limits, &["dq"], &[&self.velocity])
    }

    /// Write the full state `t, q1..qn, dq1..dqn, ddq1..ddqn` after checking
    /// `limits` (refused, nothing written, on a violation). Units: s, rad,
    /// rad/s, rad/s²; ddq in row k is held on [t_k, t_k + dt).
    pub fn write_state_csv(
        &self,
        path: impl AsRef<Path>,
        limits: &Limits,
    ) -> Result<(), TrajectoryError> {
        let columns = [&self.position, &self.velocity, &self.acceleration];
        self.write_checked(path.as_ref(), limits, &["q", "dq", "ddq"], &columns)
    }

    /// Check `limits` (nothing written on a violation), then write `t` and
    /// one block of n columns per matrix, named `prefix1..prefixn`.
    fn write_checked(
        &self,
        path: &Path,
        limits: &Limits,
        prefixes: &[&str],
        columns: &[&DMatrix<f64>],
    ) -> Result<(), TrajectoryError> {
        self.check_limits(limits)?;
        let n = self.dof();
        let header = header(prefixes, n);
        crate::io::write_csv(path, header.split(','), self.len(), |k, record| {
            record.field(Shortest(self.time(k)))?;
            for m in columns {
                for j in 0..n {
                    record.field(Shortest(m[(k, j)]))?;
                }
            }
            Ok(())
        })
        .map_err(|source| TrajectoryError::Io {
            path: path.display().to_string(),
            source,
        })
    }

    /// Read a file written by [`JointTrajectory::write_state_csv`]. The header
    /// must be `t, q1..qn, dq1..dqn, ddq1..ddqn`, there must be at least two rows,
    /// and the times uniform (dt from the first two, each t_k within 1e-9·dt of
    /// k·dt).
    pub fn read_state_csv(path: impl AsRef<Path>) -> Result<Self, TrajectoryError> {
        let path = path.as_ref();
        let fail = |reason: String| TrajectoryError::Parse {
            path: path.display().to_string(),
            reason,
        };
        let text = std::fs::read_to_string(path).map_err(|e| fail(e.to_string()))?;
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let head = lines
            .next()
            .ok_or_else(|| fail("the file is empty".into()))?;
        let cols: Vec<&str> = head.split(',').map(str::trim).collect();
        if cols.len() < 4 || !(cols.len() - 1).is_multiple_of(3) {
            return Err(fail(format!(
                "header has {} columns; expected t and 3n state columns",
                cols.len()
            )));
        }
        let n = (cols.len() - 1) / 3;
        let expected = header(&["q", "dq", "ddq"], n);
        if cols.join(",") != expected {
            return Err(fail(format!("header is '{head}', expected '{expected}'")));
        }
        let mut data: Vec<f64> = Vec::new();
        let mut rows = 0;
        for (i, line) in lines.enumerate() {
            let mut count = 0;
            for field in line.split(',') {
                let x: f64 = field.trim().parse().map_err(|_| {
                    fail(format!("row {}: '{}' is not a number", i + 1, field.trim()))
                })?;
                data.push(x);
                count += 1;
            }
            if count != cols.len() {
                return Err(fail(format!(
                    "row {} has {count} fields, the header {}",
                    i + 1,
                    cols.len()
                )));
            }
            rows += 1;
        }
        if rows < 2 {
            return Err(fail(format!(
                "{rows} data row(s); need at least 2 to know dt"
            )));
        }
        let m = DMatrix::from_row_slice(rows, cols.len(), &data);
        let dt = m[(1, 0)] - m[(0, 0)];
        if !(dt.is_finite() && dt > 0.0) {
            return Err(fail(format!("time step {dt} s is not positive")));
        }
        for k in 0..rows {
            let t = m[(k, 0)] - m[(0, 0)];
            if (t - k as f64 * dt).abs() > 1e-9 * dt * (k.max(1) as f64) {
                return Err(fail(format!(
                    "row {}: t = {} s breaks the uniform grid",
                    k + 1,
                    m[(k, 0)]
                )));
            }
        }
        Self::new(
            dt,
            m.columns(1, n).into_owned(),
            m.columns(1 + n, n).into_owned(),
            m.columns(1 + 2 * n, n).into_owned(),
        )
        .map_err(|e| fail(e.to_string()))
    }
}
