//! Insensitivity curves: residual vibration of given motions against the
//! ratio r = ω_n,plant / ω_n,planning of the plant's beam frequency to the
//! planning model's.
//!
//! Each motion is executed ([`crate::execution::Plant::execute`]) on the
//! planning model with ω_n scaled by each r of the grid ([`Mismatch::NaturalFrequency`]),
//! and its residual V(r) = ∫_{t_f}^{t_f+settle} |θ − θ*| dt (rad·s) is
//! recorded, also as a percentage of a reference residual V_ref (the paper's
//! metric uses the aOCP's on the nominal beam at the task's shortest t_f).

use super::{EvaluationError, Mismatch};
use crate::execution::{Motion, SimulationOptions};
use crate::ocp::Planner;
use serde::Serialize;

/// One motion's curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InsensitivityCurve {
    /// What the motion is (e.g. "aOCP", "OCP", "robust OCP", "ZVD").
    pub label: String,
    /// Duration of the motion, s.
    pub duration: f64,
    /// V at each ratio of [`Insensitivity::ratios`], rad·s.
    pub residual: Vec<f64>,
    /// V / V_ref at each ratio, %.
    pub percent: Vec<f64>,
}

/// Residual vibration against ω_n,plant / ω_n,planning for several motions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Insensitivity {
    /// The ratios r = ω_n,plant / ω_n,planning (dimensionless).
    pub ratios: Vec<f64>,
    /// V_ref the percentages are relative to, rad·s.
    pub reference: f64,
    /// One curve per motion, in the order given.
    pub curves: Vec<InsensitivityCurve>,
}

/// `points` ratios evenly spaced over [`lo`, `hi`] (e.g. 0.8..1.2).
///
/// Errors: fewer than 2 points, or bounds not finite with 0 < lo < hi.
pub fn ratio_grid(lo: f64, hi: f64, points: usize) -> Result<Vec<f64>, EvaluationError> {
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi && points >= 2) {
        return Err(EvaluationError::InvalidOptions(format!(
            "ω_n ratio grid [{lo}, {hi}] with {points} points: need finite 0 < lo < hi \
             and at least 2 points (e.g. 0.8, 1.2, 41)"
        )));
    }
    let step = (hi - lo) / (points - 1) as f64;
    Ok((0..points).map(|i| lo + step * i as f64).collect())
}

/// The insensitivity curves of `motions` (label, motion) on the plants of
/// `planner`'s beam model with ω_n × each of `ratios`, relative to
/// `reference` (rad·s, > 0). Every motion is simulated whether or not it
/// respects the hardware limits (check that with the execution itself).
///
/// Errors: an empty or non-positive ratio, a non-positive reference, or a
/// motion the plant rejects.
pub fn insensitivity(
    planner: &Planner,
    motions: &[(String, Motion)],
    ratios: &[f64],
    reference: f64,
    options: &SimulationOptions,
) -> crate::Result<Insensitivity> {
    if !(reference.is_finite() && reference > 0.0) {
        return Err(EvaluationError::InvalidOptions(format!(
            "reference residual {reference} rad·s must be finite and > 0 \
             (use the aOCP's residual on the nominal beam)"
        ))
        .into());
    }
    if ratios.is_empty() {
        return Err(EvaluationError::InvalidOptions(
            "no ω_n ratios; pass e.g. ratio_grid(0.8, 1.2, 41)".into(),
        )
        .into());
    }
    let nominal = planner.setup_model()?;
    let limits = &planner.settings().limits;
    let plants = ratios
        .iter()
        .map(|&r| Mismatch::NaturalFrequency(r).plant(&nominal))
        .collect::<Result<Vec<_>, _>>()?;
    let curves = motions
        .iter()
        .map(|(label, motion)| {
            let residual = plants
                .iter()
                .map(|p| Ok(p.execute(motion, limits, options)?.residual.integral_abs))
                .collect::<crate::Result<Vec<f64>>>()?;
            Ok(InsensitivityCurve {
                label: label.clone(),
                duration: motion.duration(),
                percent: residual.iter().map(|v| 100.0 * v / reference).collect(),
                residual,
            })
        })
        .collect::<crate::Result<Vec<_>>>()?;
    Ok(Insensitivity {
        ratios: ratios.to_vec(),
        reference,
        curves,
    })
}

impl Insensitivity {
    /// Worst V / V_ref (%) of curve `curve` over the ratios in [lo, hi]
    /// (NaN if none lies there).
    pub fn worst_percent(&self, curve: usize, lo: f64, hi: f64) -> f64 {
        self.ratios
            .iter()
            .zip(&self.curves[curve].percent)
            .filter(|(r, _)| **r >= lo - 1e-12 && **r <= hi + 1e-12)
            .map(|(_, p)| *p)
            .fold(f64::NAN, f64::max)
    }

    /// Write the curves as CSV: `ratio`, then per motion its V / V_ref (%)
    /// (column named after the curve's label and duration, s).
    pub fn write_csv(&self, path: impl AsRef<std::path::Path>) -> Result<(), EvaluationError> {
        let path = path.as_ref();
        let mut header = vec!["ratio".to_string()];
        header.extend(
            self.curves
                .iter()
                .map(|c| format!("{} ({:.3} s) [%]", c.label, c.duration)),
        );
        crate::io::write_csv(
            path,
            header.iter().map(String::as_str),
            self.ratios.len(),
            |i, record| {
                record.field(self.ratios[i])?;
                for c in &self.curves {
                    record.field(c.percent[i])?;
                }
                Ok(())
            },
        )
        .map_err(|source| EvaluationError::Io {
            path: path.display().to_string(),
            source,
        })
    }

    /// A plain-text table: one row per ratio, one column (V / V_ref, %) per motion.
    pub fn table(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::from("ω_n ratio");
        for c in &self.curves {
            let _ = write!(s, " | {} ({:.2} s)", c.label, c.duration);
        }
        s.push('\n');
        for (i, r) in self.ratios.iter().enumerate() {
            let _ = write!(s, "{r:.3}");
            for c in &self.curves {
                let _ = write!(s, " | {:.2} %", c.percent[i]);
            }
            s.push('\n');
        }
        s
    }
}
