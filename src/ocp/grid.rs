//! The time grid of a motion: t_f = N·h with N a whole number ≥ 3.
//!
//! The OCP is discretised on N intervals of h (multiple shooting), so a travel
//! time is only valid if it is a whole number of intervals, within 1e-9
//! relative (round-off of decimal inputs such as 0.44 = 44 · 0.01). Three
//! intervals is the least the OCP accepts: u_0 = u_{N−1} = 0 and the jerk rows
//! need an interval in between. Every travel time of the crate goes through
//! [`TimeGrid`]; the error names the nearest valid t_f.
//!
//! A grid has at most [`TimeGrid::MAX_INTERVALS`] intervals, so that no count
//! derived from it (variables, constraints, samples) can overflow `usize` or
//! ask for more memory than a machine has: a huge or infinite t_f, or a tiny
//! h, is refused with [`OcpError::HorizonTooLong`] before anything is
//! allocated. The planner's own, lower, limit is
//! [`OcpSettings::max_intervals`](super::OcpSettings::max_intervals).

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

    /// Most intervals N a grid may have (10⁴ s at h = 0.01 s): the bound that
    /// keeps every size derived from N far from `usize` overflow and within
    /// memory. Planners refuse far shorter horizons
    /// ([`OcpSettings::max_intervals`](super::OcpSettings::max_intervals)).
    pub const MAX_INTERVALS: usize = 1_000_000;

    /// The grid of `travel_time` t_f (s) at `step` h (s): t_f must be a whole
    /// number N ≥ 3 of h within 1e-9 relative, else
    /// [`OcpError::TravelTimeGrid`] with the nearest valid t_f (also for a
    /// NaN, zero or negative t_f); N ≤ [`TimeGrid::MAX_INTERVALS`], else
    /// [`OcpError::HorizonTooLong`] (also for t_f = ∞). h must be finite and
    /// > 0 ([`OcpError::InvalidSettings`]).
    pub fn new(travel_time: f64, step: f64) -> Result<Self, OcpError> {
        check_step(step)?;
        check_horizon(travel_time, step)?;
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

    /// The grid of N = `intervals` (3 ≤ N ≤ [`TimeGrid::MAX_INTERVALS`])
    /// intervals of `step` h (s).
    pub fn from_intervals(intervals: usize, step: f64) -> Result<Self, OcpError> {
        check_step(step)?;
        if intervals > Self::MAX_INTERVALS {
            return Err(horizon_too_long(
                intervals as f64 * step,
                step,
                intervals as f64,
            ));
        }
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
    /// least 3 (also for a NaN or negative t_f). Above
    /// [`TimeGrid::MAX_INTERVALS`] (or t_f = ∞) there is none:
    /// [`OcpError::HorizonTooLong`].
    pub fn snap(travel_time: f64, step: f64) -> Result<Self, OcpError> {
        check_step(step)?;
        check_horizon(travel_time, step)?;
        let n = (travel_time / step).round();
        let intervals = if n > Self::MIN_INTERVALS as f64 {
            // In range: check_horizon bounds n by MAX_INTERVALS.
            n as usize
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
            "step h = {step} s must be finite and > 0; use e.g. the paper's h = 0.01 s"
        )))
    }
}

/// t_f / h ≤ [`TimeGrid::MAX_INTERVALS`] (+ ½ for rounding), checked in f64
/// before any conversion to `usize`. NaN passes (it fails the grid rule).
fn check_horizon(travel_time: f64, step: f64) -> Result<(), OcpError> {
    let n = travel_time / step;
    if n > TimeGrid::MAX_INTERVALS as f64 + 0.5 {
        return Err(horizon_too_long(travel_time, step, n));
    }
    Ok(())
}

fn horizon_too_long(travel_time: f64, step: f64, intervals: f64) -> OcpError {
    OcpError::HorizonTooLong {
        travel_time,
        step,
        intervals,
        limit: TimeGrid::MAX_INTERVALS,
        fix: "use a shorter travel time or a larger step h",
    }
}
