//! The time grid of a motion: t_f = N·h with N a whole number ≥ 3.
//!
//! The OCP is discretised on N intervals of h (multiple shooting), so a travel
//! time is only valid if it is a whole number of intervals, within 1e-9
//! relative (round-off of decimal inputs such as 0.44 = 44 · 0.01). Three
//! intervals is the least the OCP accepts: u_0 = u_{N−1} = 0 and the jerk rows
//! need an interval in between. Every travel time of the crate goes through
//! [`TimeGrid`]; the error names the nearest valid t_f.

use super::OcpError;

/// A uniform grid t_k = k·h, k = 0..=N, with t_N = t_f.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeGrid {
    step: f64,
    intervals: usize,
}

impl TimeGrid {
    /// Fewest intervals N a grid may have.
    pub const MIN_INTERVALS: usize = 3;

    /// The grid of `travel_time` t_f (s) at `step` h (s): t_f must be a whole
    /// number N ≥ 3 of h within 1e-9 relative, else
    /// [`OcpError::TravelTimeGrid`] with the nearest valid t_f. h must be
    /// finite and > 0 ([`OcpError::InvalidSettings`]).
    pub fn new(travel_time: f64, step: f64) -> Result<Self, OcpError> {
        check_step(step)?;
        let n = (travel_time / step).round();
        let on_grid = travel_time.is_finite()
            && n >= Self::MIN_INTERVALS as f64
            && (n * step - travel_time).abs() <= 1e-9 * travel_time.max(1.0);
        if !on_grid {
            return Err(OcpError::TravelTimeGrid {
                travel_time,
                step,
                nearest: Self::snap(travel_time, step)?.travel_time(),
            });
        }
        Ok(Self {
            step,
            intervals: n as usize,
        })
    }

    /// The grid of N = `intervals` (≥ 3) intervals of `step` h (s).
    pub fn from_intervals(intervals: usize, step: f64) -> Result<Self, OcpError> {
        check_step(step)?;
        if intervals < Self::MIN_INTERVALS {
            return Err(OcpError::TravelTimeGrid {
                travel_time: intervals as f64 * step,
                step,
                nearest: Self::MIN_INTERVALS as f64 * step,
            });
        }
        Ok(Self { step, intervals })
    }

    /// The valid grid nearest to `travel_time` (s): N = round(t_f / h), at
    /// least 3 (also for a NaN, infinite or negative t_f).
    pub fn snap(travel_time: f64, step: f64) -> Result<Self, OcpError> {
        check_step(step)?;
        let n = (travel_time / step).round();
        let intervals = if n.is_finite() && n > Self::MIN_INTERVALS as f64 {
            // Saturating: a huge t_f snaps to a huge but valid N.
            n as usize
        } else if n.is_infinite() && n > 0.0 {
            usize::MAX
        } else {
            Self::MIN_INTERVALS
        };
        Ok(Self { step, intervals })
    }

    /// Interval h, s.
    pub fn step(&self) -> f64 {
        self.step
    }

    /// Number of intervals N.
    pub fn intervals(&self) -> usize {
        self.intervals
    }

    /// t_f = N·h, s.
    pub fn travel_time(&self) -> f64 {
        self.intervals as f64 * self.step
    }

    /// t_k = k·h, s.
    pub fn time(&self, k: usize) -> f64 {
        k as f64 * self.step
    }
}

fn check_step(step: f64) -> Result<(), OcpError> {
    if step.is_finite() && step > 0.0 {
        Ok(())
    } else {
        Err(OcpError::InvalidSettings(format!(
            "step h = {step} s must be finite and > 0"
        )))
    }
}
