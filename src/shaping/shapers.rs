//! Shaper design (ZV family, MZV, EI family, negative UM/PS shapers) and
//! analysis: residual vibration, duration, sensitivity, insensitivity, and
//! snapping to a sampling grid.
//!
//! Internally every design is done for ω_n = 1 with times in natural periods
//! T_n = 2π/ω_n (the equations only depend on ω·t and ζ), then scaled.

use super::ShapingError;
use super::solve::solve;
use crate::fmt::Num;
use nalgebra::Complex;
use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

/// Default vibration tolerance of the EI-type shapers (5 %).
pub const DEFAULT_TOLERANCE: f64 = 0.05;

/// Design frequencies ω_n (rad/s) a shaper may be designed for: 0.01 rad/s (a
/// period of ~10 min) to 10⁵ rad/s (~16 kHz, far above what a 1 kHz
/// controller can act on). Outside it the number is almost surely a unit
/// mistake (Hz for rad/s, or a missing exponent).
pub const OMEGA_N_RANGE: (f64, f64) = (1e-2, 1e5);

/// Longest shaper, s: a shaped motion lasts this much longer than the
/// unshaped one, and a 1 kHz convolution keeps one row per sample of it.
/// Longer shapers (from a very low ω_n) are refused
/// ([`ShapingError::DurationTooLong`]).
pub const MAX_SHAPER_DURATION: f64 = 60.0;

/// Most points of one sensitivity curve ([`Shaper::sensitivity_curve_over`]):
/// a curve is a plot or a table, and a point costs one evaluation of V.
pub const MAX_CURVE_POINTS: usize = 1_000_000;

/// The shaper families. See the [module documentation](super) for the formula
/// and source of each.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
pub enum ShaperKind {
    /// Zero vibration, 2 impulses (Singer & Seering 1990).
    Zv,
    /// Zero vibration and derivative, 3 impulses (Singer & Seering 1990).
    Zvd,
    /// Zero vibration and two derivatives, 4 impulses (Singer & Seering 1990).
    Zvdd,
    /// Modified ZV: 3 impulses spaced 3T_d/8 (vector-diagram construction).
    Mzv,
    /// Extra-insensitive, 3 impulses (Singhose, Seering & Singer).
    Ei,
    /// Two-hump EI, 4 impulses (Singhose et al.).
    Ei2,
    /// Three-hump EI, 5 impulses (Singhose et al.).
    Ei3,
    /// Negative unity-magnitude ZV, impulses +1, −1, +1 (Singhose, Seering & Singer).
    UmZv,
    /// Negative unity-magnitude ZVD, impulses +1, −1, +1, −1, +1.
    UmZvd,
    /// Negative partial-sum ZV, impulses +1, −2, +2 (partial sums within ±1).
    PsZv,
    /// User-given impulses ([`Shaper::custom`]).
    Custom,
}

impl ShaperKind {
    /// Every designable kind (all but [`ShaperKind::Custom`]).
    pub const ALL: [ShaperKind; 10] = [
        ShaperKind::Zv,
        ShaperKind::Zvd,
        ShaperKind::Zvdd,
        ShaperKind::Mzv,
        ShaperKind::Ei,
        ShaperKind::Ei2,
        ShaperKind::Ei3,
        ShaperKind::UmZv,
        ShaperKind::UmZvd,
        ShaperKind::PsZv,
    ];

    /// The short name used on command lines: ZV, ZVD, ZVDD, MZV, EI, EI2, EI3,
    /// UMZV, UMZVD, PSZV (CUSTOM for user impulses).
    pub fn name(self) -> &'static str {
        match self {
            ShaperKind::Zv => "ZV",
            ShaperKind::Zvd => "ZVD",
            ShaperKind::Zvdd => "ZVDD",
            ShaperKind::Mzv => "MZV",
            ShaperKind::Ei => "EI",
            ShaperKind::Ei2 => "EI2",
            ShaperKind::Ei3 => "EI3",
            ShaperKind::UmZv => "UMZV",
            ShaperKind::UmZvd => "UMZVD",
            ShaperKind::PsZv => "PSZV",
            ShaperKind::Custom => "CUSTOM",
        }
    }

    /// True for the EI family, whose design takes a vibration tolerance.
    pub fn uses_tolerance(self) -> bool {
        matches!(self, ShaperKind::Ei | ShaperKind::Ei2 | ShaperKind::Ei3)
    }

    /// True for shapers with negative impulses.
    pub fn is_negative(self) -> bool {
        matches!(
            self,
            ShaperKind::UmZv | ShaperKind::UmZvd | ShaperKind::PsZv
        )
    }
}

impl fmt::Display for ShaperKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ShaperKind {
    type Err = ShapingError;
    /// Case-insensitive; `-` and `_` are ignored (so `UM-ZV` = `umzv`).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let key: String = s
            .chars()
            .filter(|c| *c != '-' && *c != '_')
            .collect::<String>()
            .to_ascii_uppercase();
        ShaperKind::ALL
            .into_iter()
            .find(|k| k.name() == key)
            .ok_or_else(|| {
                ShapingError::UnknownType(format!(
                    "'{s}' is not a shaper type; use one of ZV, ZVD, ZVDD, MZV, EI, EI2, EI3, UMZV, UMZVD, PSZV"
                ))
            })
    }
}

/// An input shaper: impulses A_i at times t_i (0 = t_1 < … < t_m), designed
/// for a mode of natural frequency `omega_n` and damping ratio `zeta`.
///
/// Convolving a command with it (Σ A_i u(t − t_i)) delays the end of the
/// motion by [`Shaper::duration`]. Amplitudes sum to 1 for every kind, so the
/// shaped command reaches the same final value.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Shaper {
    /// Family.
    pub kind: ShaperKind,
    /// Design natural frequency ω_n, rad/s.
    pub omega_n: f64,
    /// Design damping ratio ζ (dimensionless, 0 ≤ ζ < 1).
    pub zeta: f64,
    /// Vibration tolerance of EI-type shapers (fraction, e.g. 0.05), else `None`.
    pub tolerance: Option<f64>,
    /// Impulse amplitudes A_i (dimensionless).
    pub amplitudes: Vec<f64>,
    /// Impulse times t_i, s (first 0, increasing).
    pub times: Vec<f64>,
}

/// One point of a sensitivity curve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SensitivityPoint {
    /// ω/ω_n (dimensionless).
    pub ratio: f64,
    /// Residual-vibration ratio V at that frequency (dimensionless).
    pub vibration: f64,
}

/// A shaper whose impulse times were rounded to a sampling grid.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SnappedShaper {
    /// The snapped shaper (times are multiples of `dt`; impulses that rounded
    /// to the same sample are merged by adding their amplitudes).
    pub shaper: Shaper,
    /// Sample delays n_i = round(t_i/dt) of the snapped impulses.
    pub delays: Vec<usize>,
    /// Grid spacing, s.
    pub dt: f64,
    /// Largest |t_i − n_i·dt| over the original impulses, s (≤ dt/2).
    pub max_time_shift: f64,
    /// V(ω_n, ζ) of the exact shaper.
    pub residual_exact: f64,
    /// V(ω_n, ζ) after snapping: the price of the rounding at the design point.
    pub residual_snapped: f64,
    /// max V over ω/ω_n ∈ [0.9, 1.1] of the exact shaper.
    pub band_max_exact: f64,
    /// max V over ω/ω_n ∈ [0.9, 1.1] after snapping.
    pub band_max_snapped: f64,
}

// ---------------------------------------------------------------------------
// Normalized residual (ω_n = 1, times in natural periods).

/// R(r) = Σ A_i e^{−ζ r (τ_N − τ_i)} e^{i r √(1−ζ²) τ_i} with τ = 2π·p, and
/// dR/dr. |R| is the residual-vibration ratio V at ω = r·ω_n.
fn response(amps: &[f64], periods: &[f64], r: f64, zeta: f64) -> (Complex<f64>, Complex<f64>) {
    let s = (1.0 - zeta * zeta).sqrt();
    let tau_n = 2.0 * PI * periods.iter().cloned().fold(0.0, f64::max);
    let (mut val, mut der) = (Complex::new(0.0, 0.0), Complex::new(0.0, 0.0));
    for (&a, &p) in amps.iter().zip(periods) {
        let tau = 2.0 * PI * p;
        let w = a * (-zeta * r * (tau_n - tau)).exp();
        let phase = Complex::from_polar(1.0, r * s * tau);
        val += phase * w;
        der += phase * w * Complex::new(-zeta * (tau_n - tau), s * tau);
    }
    (val, der)
}

/// Amplitudes B_i e^{−ζω_n t_i}, normalised to sum 1: the damped version of an
/// undamped zero-vibration sequence B whose times are scaled by 1/√(1−ζ²). It
/// keeps exact zeros at the design point, since Σ A_i e^{ζω_n t_i} e^{iω_d t_i}
/// ∝ Σ B_i e^{iω_d t_i}.
fn damping_scaled(b: &[f64], periods: &[f64], zeta: f64) -> Vec<f64> {
    let w: Vec<f64> = b
        .iter()
        .zip(periods)
        .map(|(&bi, &p)| bi * (-zeta * 2.0 * PI * p).exp())
        .collect();
    let sum: f64 = w.iter().sum();
    w.into_iter().map(|x| x / sum).collect()
}

fn validate_mode(omega_n: f64, zeta: f64) -> Result<(), ShapingError> {
    if !(omega_n.is_finite() && omega_n > 0.0) {
        return Err(ShapingError::InvalidParameter(format!(
            "omega_n = {omega_n} rad/s; the natural frequency must be finite and positive"
        )));
    }
    if !(zeta.is_finite() && (0.0..1.0).contains(&zeta)) {
        return Err(ShapingError::InvalidParameter(format!(
            "zeta = {zeta}; the damping ratio must be in [0, 1) for an oscillatory mode"
        )));
    }
    Ok(())
}

/// [`validate_mode`] and ω_n within [`OMEGA_N_RANGE`]: the checks of a
/// design point.
fn validate_design_point(omega_n: f64, zeta: f64) -> Result<(), ShapingError> {
    validate_mode(omega_n, zeta)?;
    let (lo, hi) = OMEGA_N_RANGE;
    if !(lo..=hi).contains(&omega_n) {
        return Err(ShapingError::InvalidParameter(format!(
            "omega_n = {} rad/s is outside the designable range [{lo}, {hi}] rad/s; \
             give the natural frequency in rad/s (2π × Hz)",
            Num(omega_n)
        )));
    }
    Ok(())
}

impl Shaper {
    /// Design a shaper of `kind` for (ω_n in rad/s, ζ), with the default 5 %
    /// tolerance for the EI family.
    pub fn design(kind: ShaperKind, omega_n: f64, zeta: f64) -> Result<Self, ShapingError> {
        Self::design_with_tolerance(kind, omega_n, zeta, DEFAULT_TOLERANCE)
    }

    /// Design a shaper of `kind` for (ω_n in rad/s, ζ); `tolerance` (0 < V < 1)
    /// is the vibration tolerance of EI, EI2 and EI3 and is ignored otherwise.
    /// ω_n must lie in [`OMEGA_N_RANGE`] and the shaper may last at most
    /// [`MAX_SHAPER_DURATION`].
    pub fn design_with_tolerance(
        kind: ShaperKind,
        omega_n: f64,
        zeta: f64,
        tolerance: f64,
    ) -> Result<Self, ShapingError> {
        validate_design_point(omega_n, zeta)?;
        if kind.uses_tolerance() && !(tolerance.is_finite() && tolerance > 0.0 && tolerance < 0.5) {
            return Err(ShapingError::InvalidParameter(format!(
                "tolerance = {tolerance}; the EI vibration tolerance must be in (0, 0.5), e.g. 0.05"
            )));
        }
        let (amps, periods) = design_normalized(kind, zeta, tolerance)?;
        let t_n = 2.0 * PI / omega_n;
        let shaper = Self {
            kind,
            omega_n,
            zeta,
            tolerance: kind.uses_tolerance().then_some(tolerance),
            amplitudes: amps,
            times: periods.iter().map(|p| p * t_n).collect(),
        };
        shaper.check_duration()?;
        Ok(shaper)
    }

    /// A shaper from given impulses (kind [`ShaperKind::Custom`]): equal
    /// lengths ≥ 1, finite values, times starting at 0 and strictly increasing,
    /// amplitudes summing to 1 (within 1e-9), lasting at most
    /// [`MAX_SHAPER_DURATION`]. (ω_n, ζ) is the design point used by
    /// [`Shaper::residual_at_design`] and the sensitivity curve (ω_n in
    /// [`OMEGA_N_RANGE`]).
    pub fn custom(
        amplitudes: Vec<f64>,
        times: Vec<f64>,
        omega_n: f64,
        zeta: f64,
    ) -> Result<Self, ShapingError> {
        validate_design_point(omega_n, zeta)?;
        let s = Self {
            kind: ShaperKind::Custom,
            omega_n,
            zeta,
            tolerance: None,
            amplitudes,
            times,
        };
        s.validate()?;
        Ok(s)
    }

    /// Check the impulse sequence (what [`Shaper::custom`] checks, but ω_n
    /// only finite and > 0).
    pub fn validate(&self) -> Result<(), ShapingError> {
        validate_mode(self.omega_n, self.zeta)?;
        let (a, t) = (&self.amplitudes, &self.times);
        let bad = |m: String| Err(ShapingError::InvalidShaper(m));
        if a.is_empty() || a.len() != t.len() {
            return bad(format!(
                "{} amplitudes and {} times; need the same number, at least one",
                a.len(),
                t.len()
            ));
        }
        if a.iter().chain(t).any(|x| !x.is_finite()) {
            return bad("amplitudes and times must be finite".into());
        }
        if t[0] != 0.0 || t.windows(2).any(|w| w[1] <= w[0]) {
            return bad(format!("times {t:?} must start at 0 and increase strictly"));
        }
        let sum: f64 = a.iter().sum();
        if (sum - 1.0).abs() > 1e-9 {
            return bad(format!("amplitudes sum to {sum}, not 1; normalise them"));
        }
        self.check_duration()
    }

    /// At most [`MAX_SHAPER_DURATION`] (a NaN duration fails too).
    fn check_duration(&self) -> Result<(), ShapingError> {
        let duration = self.duration();
        if duration <= MAX_SHAPER_DURATION {
            return Ok(());
        }
        Err(ShapingError::DurationTooLong {
            kind: self.kind.name().to_string(),
            omega_n: self.omega_n,
            duration,
            limit: MAX_SHAPER_DURATION,
        })
    }

    /// Duration t_m (the time of the last impulse), s: how much longer a
    /// shaped motion lasts.
    pub fn duration(&self) -> f64 {
        *self.times.last().unwrap_or(&0.0)
    }

    /// Number of impulses.
    pub fn len(&self) -> usize {
        self.amplitudes.len()
    }

    /// True if there are no impulses (never for a designed shaper).
    pub fn is_empty(&self) -> bool {
        self.amplitudes.is_empty()
    }

    /// Partial sums Σ_{i≤k} A_i: the levels of a shaped unit step.
    pub fn partial_sums(&self) -> Vec<f64> {
        self.amplitudes
            .iter()
            .scan(0.0, |acc, a| {
                *acc += a;
                Some(*acc)
            })
            .collect()
    }

    fn periods_at(&self, omega: f64) -> Vec<f64> {
        self.times.iter().map(|t| t * omega / (2.0 * PI)).collect()
    }

    /// Residual-vibration ratio V(ω, ζ) of this shaper for a mode of frequency
    /// ω (rad/s) and damping ζ (Singer & Seering 1990, "percentage residual
    /// vibration"):
    ///
    /// V = e^{−ζω t_m} √(C² + S²), C = Σ A_i e^{ζω t_i} cos(ω_d t_i),
    /// S = Σ A_i e^{ζω t_i} sin(ω_d t_i), ω_d = ω√(1−ζ²):
    ///
    /// the amplitude of the mode's residual vibration after the shaped impulse
    /// sequence, relative to that after a single unit impulse applied at t_m.
    /// (Relative to a unit impulse at t = 0, compared at the same time, the
    /// ratio is V·e^{ζω t_m}.) Returns NaN for invalid ω or ζ.
    pub fn residual_vibration(&self, omega: f64, zeta: f64) -> f64 {
        if validate_mode(omega, zeta).is_err() {
            return f64::NAN;
        }
        response(&self.amplitudes, &self.periods_at(omega), 1.0, zeta)
            .0
            .norm()
    }

    /// V and ∂V/∂ω (s/rad) at (ω, ζ) (analytic; ∂V/∂ω is undefined where V = 0
    /// and returned as 0 there).
    pub fn residual_vibration_with_derivative(&self, omega: f64, zeta: f64) -> (f64, f64) {
        if validate_mode(omega, zeta).is_err() {
            return (f64::NAN, f64::NAN);
        }
        // Evaluate at r = 1 with times in periods of ω; d/dω = (d/dr)/ω.
        let (r, dr) = response(&self.amplitudes, &self.periods_at(omega), 1.0, zeta);
        let v = r.norm();
        let dv = if v > 0.0 {
            (r.conj() * dr).re / v / omega
        } else {
            0.0
        };
        (v, dv)
    }

    /// V at the design point (ω_n, ζ).
    pub fn residual_at_design(&self) -> f64 {
        self.residual_vibration(self.omega_n, self.zeta)
    }

    /// Sensitivity curve: V(r·ω_n, ζ) at `points` ratios r evenly spaced over
    /// [0.5, 1.5] (design ζ). Errors as [`Shaper::sensitivity_curve_over`].
    pub fn sensitivity_curve(&self, points: usize) -> Result<Vec<SensitivityPoint>, ShapingError> {
        self.sensitivity_curve_over(0.5, 1.5, points, self.zeta)
    }

    /// Sensitivity curve over ω/ω_n ∈ [lo, hi] for a plant damping `zeta`:
    /// `points` ratios evenly spaced, both ends included (one point: `lo`).
    ///
    /// Refused with [`ShapingError::InvalidParameter`]: `lo`, `hi` not finite
    /// with 0 < lo ≤ hi; `points` not in 1..=[`MAX_CURVE_POINTS`]; `zeta` not
    /// in [0, 1).
    pub fn sensitivity_curve_over(
        &self,
        lo: f64,
        hi: f64,
        points: usize,
        zeta: f64,
    ) -> Result<Vec<SensitivityPoint>, ShapingError> {
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
            return Err(ShapingError::InvalidParameter(format!(
                "frequency ratios [{lo}, {hi}]; they must be finite with 0 < lo <= hi \
                 (e.g. 0.5 and 1.5)"
            )));
        }
        if !(1..=MAX_CURVE_POINTS).contains(&points) {
            return Err(ShapingError::InvalidParameter(format!(
                "{points} curve points; a sensitivity curve has 1 to {MAX_CURVE_POINTS} points \
                 (e.g. 101)"
            )));
        }
        if !(zeta.is_finite() && (0.0..1.0).contains(&zeta)) {
            return Err(ShapingError::InvalidParameter(format!(
                "plant damping zeta = {zeta}; it must satisfy 0 <= zeta < 1"
            )));
        }
        Ok((0..points)
            .map(|i| {
                let ratio = if points > 1 {
                    lo + (hi - lo) * i as f64 / (points - 1) as f64
                } else {
                    lo
                };
                SensitivityPoint {
                    ratio,
                    vibration: self.residual_vibration(ratio * self.omega_n, zeta),
                }
            })
            .collect())
    }

    /// Insensitivity: the width in ω/ω_n of the band around the design point
    /// where V ≤ `v_tol` (design ζ), found by stepping out from r = 1 in steps
    /// of 1e-3 and bisecting the crossings. 0 if V(ω_n) > v_tol.
    ///
    /// Refused with [`ShapingError::InvalidParameter`] unless `v_tol` is finite
    /// and > 0 (e.g. 0.05 for 5 %).
    pub fn insensitivity(&self, v_tol: f64) -> Result<f64, ShapingError> {
        if !(v_tol.is_finite() && v_tol > 0.0) {
            return Err(ShapingError::InvalidParameter(format!(
                "residual tolerance v_tol = {v_tol}; it must be finite and > 0 (e.g. 0.05 for 5 %)"
            )));
        }
        let v = |r: f64| self.residual_vibration(r * self.omega_n, self.zeta);
        let limit = v_tol * (1.0 + 1e-9);
        if v(1.0).is_nan() || v(1.0) > limit {
            return Ok(0.0);
        }
        let edge = |dir: f64| {
            let mut r = 1.0;
            while r > 1e-3 && r < 4.0 {
                let next = r + dir * 1e-3;
                if v(next) > limit {
                    let (mut a, mut b) = (r, next);
                    for _ in 0..50 {
                        let m = 0.5 * (a + b);
                        if v(m) > limit { b = m } else { a = m }
                    }
                    return a;
                }
                r = next;
            }
            r
        };
        Ok(edge(1.0) - edge(-1.0))
    }

    /// Round the impulse times to the grid `dt` (s; nearest sample,
    /// n_i = round(t_i/dt), ties away from zero), merging impulses that land
    /// on the same sample, and report the effect on V. A discrete-time
    /// convolution can only delay by whole samples, so this is what a 1 kHz
    /// implementation actually applies; the time error is ≤ dt/2 per impulse.
    pub fn snap(&self, dt: f64) -> Result<SnappedShaper, ShapingError> {
        self.validate()?;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ShapingError::InvalidParameter(format!(
                "dt = {dt} s; the sampling interval must be finite and positive"
            )));
        }
        let mut delays: Vec<usize> = Vec::with_capacity(self.len());
        let mut amps: Vec<f64> = Vec::with_capacity(self.len());
        let mut max_shift = 0.0_f64;
        for (&a, &t) in self.amplitudes.iter().zip(&self.times) {
            let n = (t / dt).round();
            // The convolution keeps one row per sample of delay.
            let limit = crate::execution::MAX_SIMULATION_SAMPLES;
            if n > limit as f64 {
                return Err(ShapingError::InvalidParameter(format!(
                    "dt = {} s is too fine for a shaper lasting {} s ({} samples, more than \
                     the limit of {limit}); use a coarser dt",
                    Num(dt),
                    Num(self.duration()),
                    Num(n)
                )));
            }
            max_shift = max_shift.max((t - n * dt).abs());
            let n = n as usize;
            if delays.last() == Some(&n) {
                *amps.last_mut().expect("one impulse per delay") += a;
            } else {
                delays.push(n);
                amps.push(a);
            }
        }
        let shaper = Shaper {
            times: delays.iter().map(|&n| n as f64 * dt).collect(),
            amplitudes: amps,
            ..self.clone()
        };
        let band = |s: &Shaper| -> Result<f64, ShapingError> {
            Ok(s.sensitivity_curve_over(0.9, 1.1, 401, self.zeta)?
                .iter()
                .map(|p| p.vibration)
                .fold(0.0, f64::max))
        };
        Ok(SnappedShaper {
            residual_exact: self.residual_at_design(),
            residual_snapped: shaper.residual_at_design(),
            band_max_exact: band(self)?,
            band_max_snapped: band(&shaper)?,
            shaper,
            delays,
            dt,
            max_time_shift: max_shift,
        })
    }
}

// ---------------------------------------------------------------------------
// Designs for ω_n = 1: (amplitudes, times in natural periods).

type Design = (Vec<f64>, Vec<f64>);

fn design_normalized(kind: ShaperKind, zeta: f64, v: f64) -> Result<Design, ShapingError> {
    let s = (1.0 - zeta * zeta).sqrt();
    let spaced = |k: &[f64]| k.iter().map(|x| x / s).collect::<Vec<f64>>();
    let exact = |b: &[f64], p: &[f64]| -> Result<Design, ShapingError> {
        let p = spaced(p);
        Ok((damping_scaled(b, &p, zeta), p))
    };
    match kind {
        ShaperKind::Zv => exact(&[1.0, 1.0], &[0.0, 0.5]),
        ShaperKind::Zvd => exact(&[1.0, 2.0, 1.0], &[0.0, 0.5, 1.0]),
        ShaperKind::Zvdd => exact(&[1.0, 3.0, 3.0, 1.0], &[0.0, 0.5, 1.0, 1.5]),
        ShaperKind::Mzv => exact(&[1.0, 2f64.sqrt(), 1.0], &[0.0, 0.375, 0.75]),
        ShaperKind::Ei => {
            let b = [(1.0 + v) / 4.0, (1.0 - v) / 2.0, (1.0 + v) / 4.0];
            tolerable(kind, zeta, v, &b, &[0.0, 0.5, 1.0])
        }
        ShaperKind::Ei2 => {
            let v2 = v * v;
            let x = (v2 * ((1.0 - v2).sqrt() + 1.0)).cbrt();
            let a1 = (3.0 * x * x + 2.0 * x + 3.0 * v2) / (16.0 * x);
            let b = [a1, 0.5 - a1, 0.5 - a1, a1];
            tolerable(kind, zeta, v, &b, &[0.0, 0.5, 1.0, 1.5])
        }
        ShaperKind::Ei3 => {
            let a1 = (1.0 + 3.0 * v + 2.0 * (2.0 * v * (v + 1.0)).sqrt()) / 16.0;
            let a2 = (1.0 - v) / 4.0;
            let b = [a1, a2, 1.0 - 2.0 * (a1 + a2), a2, a1];
            tolerable(kind, zeta, v, &b, &[0.0, 0.5, 1.0, 1.5, 2.0])
        }
        ShaperKind::UmZv => negative(
            kind,
            zeta,
            &[1.0, -1.0, 1.0],
            &spaced(&[0.0, 1.0 / 6.0, 1.0 / 3.0]),
        ),
        ShaperKind::UmZvd => {
            // Initial guess: Singhose's cubic fits in ζ (times in T_n).
            let fit = |c: [f64; 4]| c[0] + zeta * (c[1] + zeta * (c[2] + zeta * c[3]));
            let p = [
                0.0,
                fit([0.08945, 0.28411, 0.23013, 0.16401]),
                fit([0.36613, -0.08833, 0.24048, 0.17001]),
                fit([0.64277, 0.29103, 0.23262, 0.43784]),
                fit([0.73228, 0.00992, 0.49385, 0.38633]),
            ];
            negative(kind, zeta, &[1.0, -1.0, 1.0, -1.0, 1.0], &p)
        }
        ShaperKind::PsZv => {
            let th = 0.25f64.acos();
            negative(
                kind,
                zeta,
                &[1.0, -2.0, 2.0],
                &spaced(&[0.0, th / (2.0 * PI), 0.5 - th / (2.0 * PI)]),
            )
        }
        ShaperKind::Custom => Err(ShapingError::InvalidParameter(
            "CUSTOM shapers are built with Shaper::custom, not designed".into(),
        )),
    }
}

fn design_failed(kind: ShaperKind, zeta: f64, reason: String) -> ShapingError {
    ShapingError::DesignFailed {
        kind: kind.name().to_string(),
        zeta,
        reason,
    }
}

/// Negative shapers: the amplitudes are fixed (±1, or +1 −2 +2), the times
/// solve R(1) = 0 (UM-ZV, PS-ZV) and also R'(1) = 0 (UM-ZVD) for damping ζ.
fn negative(kind: ShaperKind, zeta: f64, amps: &[f64], p0: &[f64]) -> Result<Design, ShapingError> {
    let m = amps.len();
    let derivative = kind == ShaperKind::UmZvd;
    let eqs = |x: &[f64], out: &mut [f64]| {
        let mut p = vec![0.0; m];
        p[1..].copy_from_slice(x);
        let (r, dr) = response(amps, &p, 1.0, zeta);
        out[0] = r.re;
        out[1] = r.im;
        if derivative {
            out[2] = dr.re;
            out[3] = dr.im;
        }
    };
    let x = solve(eqs, &p0[1..], 1e-13, 100).map_err(|e| {
        design_failed(
            kind,
            zeta,
            format!(
                "residual {:.2e} after {} iterations",
                e.residual, e.iterations
            ),
        )
    })?;
    let mut p = vec![0.0; m];
    p[1..].copy_from_slice(&x);
    if p.windows(2).any(|w| w[1] <= w[0]) {
        return Err(design_failed(
            kind,
            zeta,
            format!("impulse times {p:?} are not increasing"),
        ));
    }
    Ok((amps.to_vec(), p))
}

/// Local minima (V below 0.02: zeros) and maxima of the undamped V(r) on
/// (0.05, 1.95), to 1e-3.
fn undamped_extrema(amps: &[f64], p: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let h = 1e-3;
    let v = |r: f64| response(amps, p, r, 0.0).0.norm();
    let (mut mins, mut maxs) = (Vec::new(), Vec::new());
    let mut r = 0.05;
    while r < 1.95 {
        let (a, b, c) = (v(r - h), v(r), v(r + h));
        if b < a && b <= c && b < 0.02 {
            mins.push(r);
        }
        if b > a && b >= c {
            maxs.push(r);
        }
        r += h;
    }
    (mins, maxs)
}

/// EI family for damping ζ: solve the defining equations, starting from the
/// undamped closed form B at times `p0` (natural periods) and continuing in ζ
/// (steps of ≤ 0.01, each solve starting from the previous solution).
///
/// Unknowns: amplitudes A_1..A_m, times p_2..p_m (periods), the zero
/// frequencies r_z and the side-hump frequencies r_h (ω/ω_n). Equations:
/// Σ A = 1; R(r_z) = 0 (real and imaginary parts) at every zero; at every side
/// hump |R|² = V² and d|R|²/dr = 0; at the design point r = 1, |R|² = V² and
/// d|R|²/dr = 0 (EI, EI3: a hump of height V at ω_n) or R = 0 (EI2: a zero).
/// The system is square (EI 7, EI2 11, EI3 15 unknowns); at ζ = 0 the closed
/// form solves it exactly.
fn tolerable(
    kind: ShaperKind,
    zeta: f64,
    v: f64,
    b: &[f64],
    p0: &[f64],
) -> Result<Design, ShapingError> {
    if zeta == 0.0 {
        return Ok((b.to_vec(), p0.to_vec()));
    }
    let m = b.len();
    let (zeros, humps) = undamped_extrema(b, p0);
    let near_one = |r: &f64| (r - 1.0).abs() < 0.02;
    let side_humps: Vec<f64> = humps
        .iter()
        .cloned()
        .filter(|r| {
            !near_one(r)
                && zeros.first().is_some_and(|z| r > z)
                && zeros.last().is_some_and(|z| r < z)
        })
        .collect();
    let zeros: Vec<f64> = zeros
        .into_iter()
        .filter(|r| kind != ShaperKind::Ei2 || !near_one(r))
        .collect();
    let (nz, nh) = match kind {
        ShaperKind::Ei => (2, 0),
        ShaperKind::Ei2 => (2, 2),
        _ => (4, 2),
    };
    if zeros.len() != nz || side_humps.len() != nh {
        return Err(design_failed(
            kind,
            zeta,
            format!(
                "the undamped closed form has {} zeros and {} side humps (expected {nz} and {nh}); \
                 the tolerance is probably too large",
                zeros.len(),
                side_humps.len()
            ),
        ));
    }
    let mut x = b.to_vec();
    x.extend_from_slice(&p0[1..]);
    x.extend_from_slice(&zeros);
    x.extend_from_slice(&side_humps);
    let v2 = v * v;
    let centre_zero = kind == ShaperKind::Ei2;
    let steps = (zeta / 0.01).ceil().max(1.0) as usize;
    for step in 1..=steps {
        let z = zeta * step as f64 / steps as f64;
        let eqs = |x: &[f64], out: &mut [f64]| {
            let amps = &x[..m];
            let mut pp = vec![0.0; m];
            pp[1..].copy_from_slice(&x[m..2 * m - 1]);
            let rz = &x[2 * m - 1..2 * m - 1 + nz];
            let rh = &x[2 * m - 1 + nz..];
            let mut i = 0;
            let mut push = |val: f64| {
                out[i] = val;
                i += 1;
            };
            push(amps.iter().sum::<f64>() - 1.0);
            let (r1, d1) = response(amps, &pp, 1.0, z);
            if centre_zero {
                push(r1.re);
                push(r1.im);
            } else {
                push(r1.norm_sqr() - v2);
                push(2.0 * (r1.conj() * d1).re);
            }
            for &r in rz {
                let (zr, _) = response(amps, &pp, r, z);
                push(zr.re);
                push(zr.im);
            }
            for &r in rh {
                let (h, dh) = response(amps, &pp, r, z);
                push(h.norm_sqr() - v2);
                push(2.0 * (h.conj() * dh).re);
            }
        };
        x = solve(eqs, &x, 1e-13, 200).map_err(|e| {
            design_failed(
                kind,
                zeta,
                format!(
                    "residual {:.2e} after {} iterations at zeta = {z}",
                    e.residual, e.iterations
                ),
            )
        })?;
    }
    let amps = x[..m].to_vec();
    let mut pp = vec![0.0; m];
    pp[1..].copy_from_slice(&x[m..2 * m - 1]);
    if pp.windows(2).any(|w| w[1] <= w[0]) || amps.iter().any(|a| *a <= 0.0) {
        return Err(design_failed(
            kind,
            zeta,
            format!(
                "the solution (amplitudes {amps:?}, times {pp:?} T_n) is not a valid positive shaper"
            ),
        ));
    }
    Ok((amps, pp))
}
