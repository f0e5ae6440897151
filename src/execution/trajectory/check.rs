//! The limit check every trajectory passes before it is returned or written.

use super::{JointTrajectory, LimitKind, LimitUsage, TrajectoryError};
use crate::kinematics::Limits;

/// Relative tolerance of [`JointTrajectory::check_limits`]: a value counts as a
/// violation only if it exceeds its bound by more than
/// `DEFAULT_LIMIT_TOLERANCE · max(1, |bound|)`. It absorbs round-off and an
/// NLP solver's bound relaxation (Ipopt relaxes bounds by 1e-8 relative by
/// default, so planners should keep a margin of their own), nothing more.
pub const DEFAULT_LIMIT_TOLERANCE: f64 = 1e-9;

/// The worst violation of a limit check (the content of
/// [`TrajectoryError::LimitViolation`]): which joint, when, by how much.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error, serde::Serialize)]
#[error(
    "joint {joint} exceeds its {kind:?} limit at t = {time:.3} s: {value:.6} vs limit {limit:.6} \
     (excess {excess:.3e}); {count} violating sample(s), the first at t = {first_time:.3} s; \
     slow the motion down or tighten the planner's bounds"
)]
pub struct LimitViolation {
    /// 0-based joint index.
    pub joint: usize,
    /// Time of the worst violation, s.
    pub time: f64,
    /// Which limit.
    pub kind: LimitKind,
    /// Value reached (signed), in the quantity's unit.
    pub value: f64,
    /// The bound crossed (signed: the lower position bound, or −limit for a
    /// negative rate).
    pub limit: f64,
    /// How far beyond the bound, |value − limit| (> 0), in the quantity's unit.
    pub excess: f64,
    /// Time of the first violation of any kind, s.
    pub first_time: f64,
    /// Number of violating (sample, joint, kind) entries.
    pub count: usize,
}

/// The worst violation found so far, plus bookkeeping for the report.
struct Worst {
    relative: f64,
    joint: usize,
    time: f64,
    kind: LimitKind,
    value: f64,
    limit: f64,
    excess: f64,
    first_time: f64,
    count: usize,
}

impl Worst {
    fn new() -> Self {
        Self {
            relative: f64::NEG_INFINITY,
            joint: 0,
            time: 0.0,
            kind: LimitKind::Position,
            value: 0.0,
            limit: 0.0,
            excess: 0.0,
            first_time: f64::INFINITY,
            count: 0,
        }
    }

    /// Record a violation; `scale` turns the excess into a relative one so that
    /// violations of different kinds can be ranked.
    #[allow(clippy::too_many_arguments)]
    fn record(
        &mut self,
        kind: LimitKind,
        joint: usize,
        time: f64,
        value: f64,
        limit: f64,
        excess: f64,
        scale: f64,
    ) {
        self.count += 1;
        self.first_time = self.first_time.min(time);
        let relative = excess / scale;
        if relative > self.relative {
            self.relative = relative;
            self.joint = joint;
            self.time = time;
            self.kind = kind;
            self.value = value;
            self.limit = limit;
            self.excess = excess;
        }
    }

    fn into_violation(self) -> Option<LimitViolation> {
        (self.count > 0).then_some(LimitViolation {
            joint: self.joint,
            time: self.time,
            kind: self.kind,
            value: self.value,
            limit: self.limit,
            excess: self.excess,
            first_time: self.first_time,
            count: self.count,
        })
    }
}

/// Check that `limits` fit a trajectory of `n` joints and make sense (the
/// fields of [`Limits`] are public, so they are checked here again).
pub(crate) fn validate_limits(limits: &Limits, n: usize) -> Result<(), TrajectoryError> {
    for (name, v) in [
        ("position_lower", &limits.position_lower),
        ("position_upper", &limits.position_upper),
        ("velocity", &limits.velocity),
        ("acceleration", &limits.acceleration),
        ("jerk", &limits.jerk),
    ] {
        if v.len() != n {
            return Err(TrajectoryError::Shape(format!(
                "limits.{name} has {} entries but the trajectory has {n} joints",
                v.len()
            )));
        }
    }
    for j in 0..n {
        let (lo, hi) = (limits.position_lower[j], limits.position_upper[j]);
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(TrajectoryError::InvalidArgument(format!(
                "joint {j}: position limits [{lo}, {hi}] must be finite with lower < upper"
            )));
        }
        for (name, l) in [
            ("velocity", limits.velocity[j]),
            ("acceleration", limits.acceleration[j]),
            ("jerk", limits.jerk[j]),
        ] {
            // NaN fails `l > 0.0`; +inf is allowed (limit unknown).
            if l.is_nan() || l <= 0.0 {
                return Err(TrajectoryError::InvalidArgument(format!(
                    "joint {j}: {name} limit {l} must be positive (use infinity if unknown)"
                )));
            }
        }
    }
    Ok(())
}

/// (min, max) of finite values (validated), in one pass of comparisons.
fn extremes(values: &[f64]) -> (f64, f64) {
    let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
    for &v in values {
        low = if v < low { v } else { low };
        high = if v > high { v } else { high };
    }
    (low, high)
}

/// Column `j` of a column-major matrix, as a slice.
fn column(m: &nalgebra::DMatrix<f64>, j: usize) -> &[f64] {
    &m.as_slice()[j * m.nrows()..(j + 1) * m.nrows()]
}

impl JointTrajectory {
    /// Check every sample against `limits`; the first error names joint, time and excess.
    ///
    /// Checked: q_k within [lower, upper], |q̇_k|, |q̈_k| (the held values) and
    /// |j_k| for k = 0..=N (every step of the held acceleration, including the
    /// step from rest at t = 0 and back to zero at t_N), each within its limit
    /// plus [`DEFAULT_LIMIT_TOLERANCE`]. On success returns how much of each
    /// limit is used; on failure the [`TrajectoryError::LimitViolation`] of the
    /// worst violation (largest excess relative to the limit, or to the
    /// half-range for positions), with the time of the first and the count.
    pub fn check_limits(&self, limits: &Limits) -> Result<LimitUsage, TrajectoryError> {
        self.check_limits_with_tolerance(limits, DEFAULT_LIMIT_TOLERANCE)
    }

    /// [`JointTrajectory::check_limits`] with an explicit relative tolerance
    /// (≥ 0): a bound b is exceeded when the value passes it by more than
    /// `tolerance · max(1, |b|)`.
    pub fn check_limits_with_tolerance(
        &self,
        limits: &Limits,
        tolerance: f64,
    ) -> Result<LimitUsage, TrajectoryError> {
        let (usage, worst) = self.scan(limits, tolerance)?;
        match worst.into_violation() {
            Some(v) => Err(v.into()),
            None => Ok(usage),
        }
    }

    /// The limit check as values: how much of each limit is used (fractions
    /// above 1 mark violations) and the worst violation, if any (what
    /// [`JointTrajectory::check_limits`] would fail with). Errors only for
    /// shape, non-finite values or invalid limits.
    pub fn limit_report(
        &self,
        limits: &Limits,
    ) -> Result<(LimitUsage, Option<LimitViolation>), TrajectoryError> {
        let (usage, worst) = self.scan(limits, DEFAULT_LIMIT_TOLERANCE)?;
        Ok((usage, worst.into_violation()))
    }

    /// How much of each limit is used, without failing on violations (fractions
    /// above 1 mark them). Errors only for shape, non-finite values or invalid
    /// limits. Useful for reports and plots of infeasible candidates.
    pub fn limit_usage(&self, limits: &Limits) -> Result<LimitUsage, TrajectoryError> {
        Ok(self.scan(limits, DEFAULT_LIMIT_TOLERANCE)?.0)
    }

    fn scan(
        &self,
        limits: &Limits,
        tolerance: f64,
    ) -> Result<(LimitUsage, Worst), TrajectoryError> {
        self.validate()?;
        if !(tolerance.is_finite() && tolerance >= 0.0) {
            return Err(TrajectoryError::InvalidArgument(format!(
                "tolerance = {tolerance}; must be finite and >= 0"
            )));
        }
        let n = self.dof();
        validate_limits(limits, n)?;
        let slack = |b: f64| tolerance * b.abs().max(1.0);
        let mut usage = LimitUsage {
            position: vec![0.0; n],
            velocity: vec![0.0; n],
            acceleration: vec![0.0; n],
            jerk: vec![0.0; n],
        };
        let mut worst = Worst::new();
        let dt = self.dt;
        for j in 0..n {
            let (lo, hi) = (limits.position_lower[j], limits.position_upper[j]);
            let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
            let (above, below) = (hi + slack(hi), lo - slack(lo));
            // Usage = max_k |x_k| / bound, divided once: rounding is monotone,
            // so that is the largest of the per-sample quotients (and
            // max_k |q_k − mid| = max(max q − mid, mid − min q)). The samples
            // are searched for violations only if the extremes pass a bound.
            let position = column(&self.position, j);
            let (low, high) = extremes(position);
            usage.position[j] = f64::max(high - mid, mid - low) / half;
            if high > above || low < below {
                for (k, &q) in position.iter().enumerate() {
                    if q > above {
                        worst.record(LimitKind::Position, j, self.time(k), q, hi, q - hi, half);
                    } else if q < below {
                        worst.record(LimitKind::Position, j, self.time(k), q, lo, lo - q, half);
                    }
                }
            }
            // |x_k| within lim, in sample order: x = s_k, or for the jerk
            // x = (s_k − s_{k−1})/dt for k = 0..=N with s_{−1} = s_N = 0 (as
            // [`JointTrajectory::jerk`]).
            let mut rate = |kind: LimitKind, lim: f64, slot: &mut f64, s: &[f64]| {
                let bound = lim + slack(lim);
                let jerk = kind == LimitKind::Jerk;
                // x_k, the value checked at sample k.
                let value = |k: usize| {
                    if jerk {
                        let cur = if k < s.len() { s[k] } else { 0.0 };
                        let prev = if k > 0 { s[k - 1] } else { 0.0 };
                        (cur - prev) / dt
                    } else {
                        s[k]
                    }
                };
                let peak = if jerk {
                    let mut peak = 0.0_f64;
                    let mut prev = 0.0;
                    for &cur in s {
                        peak = peak.max(((cur - prev) / dt).abs());
                        prev = cur;
                    }
                    peak.max(((0.0 - prev) / dt).abs())
                } else {
                    let (low, high) = extremes(s);
                    f64::max(high, -low)
                };
                *slot = peak / lim;
                if peak > bound {
                    for k in 0..s.len() + usize::from(jerk) {
                        let x = value(k);
                        if x.abs() > bound {
                            let signed = lim.copysign(x);
                            worst.record(kind, j, self.time(k), x, signed, x.abs() - lim, lim);
                        }
                    }
                }
            };
            let acceleration = column(&self.acceleration, j);
            let velocity = column(&self.velocity, j);
            rate(
                LimitKind::Velocity,
                limits.velocity[j],
                &mut usage.velocity[j],
                velocity,
            );
            rate(
                LimitKind::Acceleration,
                limits.acceleration[j],
                &mut usage.acceleration[j],
                acceleration,
            );
            rate(
                LimitKind::Jerk,
                limits.jerk[j],
                &mut usage.jerk[j],
                acceleration,
            );
        }
        Ok((usage, worst))
    }
}
