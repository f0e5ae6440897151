//! Period and logarithmic decrement of a sampled free oscillation.

use crate::model::ModelError;
use std::f64::consts::PI;

/// A free damped oscillation measured from samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreeOscillation {
    /// Damped period T, s: mean spacing of upward crossings of the centre.
    pub period: f64,
    /// Logarithmic decrement δ = ln(A_k / A_{k+1}) per period (mean over the
    /// positive peaks).
    pub log_decrement: f64,
    /// Number of periods the period was averaged over.
    pub cycles: usize,
}

impl FreeOscillation {
    /// Damping ratio of the equivalent linear oscillator, ζ = δ/√(4π² + δ²).
    pub fn damping_ratio(&self) -> f64 {
        self.log_decrement / (4.0 * PI * PI + self.log_decrement.powi(2)).sqrt()
    }
    /// Undamped natural frequency of the equivalent linear oscillator,
    /// ω = √(4π² + δ²)/T, rad/s.
    pub fn natural_frequency(&self) -> f64 {
        (4.0 * PI * PI + self.log_decrement.powi(2)).sqrt() / self.period
    }
}

/// Measure period and log decrement of `signal` (sampled every `dt` s)
/// oscillating about `center`. Crossings are located by linear interpolation,
/// peaks by a parabola through three samples. Needs at least two upward
/// crossings and two positive peaks, otherwise [`ModelError::NoOscillation`].
pub fn free_oscillation(
    signal: &[f64],
    dt: f64,
    center: f64,
) -> Result<FreeOscillation, ModelError> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(ModelError::InvalidParameter {
            name: "dt [s]",
            value: dt,
            reason: "must be finite and > 0",
        });
    }
    if let Some(index) = signal.iter().position(|v| !v.is_finite()) {
        return Err(ModelError::NonFinite {
            what: "signal".into(),
            index,
        });
    }
    if !center.is_finite() {
        return Err(ModelError::NonFinite {
            what: "center".into(),
            index: 0,
        });
    }
    let s = |k: usize| signal[k] - center;
    let (mut first, mut last, mut crossings) = (0.0, 0.0, 0usize);
    let (mut first_peak, mut last_peak, mut peaks) = (0.0, 0.0, 0usize);
    for k in 1..signal.len() {
        let (a, b) = (s(k - 1), s(k));
        if a < 0.0 && b >= 0.0 {
            let t = (k as f64 - 1.0 + a / (a - b)) * dt;
            if crossings == 0 {
                first = t;
            }
            last = t;
            crossings += 1;
        }
        if k + 1 < signal.len() {
            let c = s(k + 1);
            if b > 0.0 && a < b && b >= c {
                let curvature = a - 2.0 * b + c;
                let peak = if curvature < 0.0 {
                    let offset = 0.5 * (a - c) / curvature;
                    b - 0.25 * (a - c) * offset
                } else {
                    b
                };
                if peaks == 0 {
                    first_peak = peak;
                }
                last_peak = peak;
                peaks += 1;
            }
        }
    }
    if crossings < 2 || peaks < 2 {
        return Err(ModelError::NoOscillation(format!(
            "{crossings} upward crossings and {peaks} peaks about {center} in {} samples; \
             at least 2 of each are needed (simulate longer or check the centre)",
            signal.len()
        )));
    }
    Ok(FreeOscillation {
        period: (last - first) / (crossings - 1) as f64,
        log_decrement: (first_peak / last_peak).ln() / (peaks - 1) as f64,
        cycles: crossings - 1,
    })
}
