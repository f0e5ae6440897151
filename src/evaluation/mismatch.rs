//! Model mismatch: the plant a motion is executed on differs from the model it
//! was planned with.

use super::EvaluationError;
use crate::execution::Plant;
use crate::model::{BeamAcceleration, LaggedSetup, SetupModel};
use std::fmt;

/// Default velocity-loop time constants of [`Mismatch::standard`], s.
pub const DEFAULT_LAGS: [f64; 3] = [0.005, 0.010, 0.020];

/// How the simulated plant differs from the planning model.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Mismatch {
    /// The planning model itself.
    Nominal,
    /// The beam's ω_n multiplied by this factor (e.g. 1.05), ζ and l kept.
    NaturalFrequency(f64),
    /// The beam's ζ multiplied by this factor (e.g. 0.5).
    Damping(f64),
    /// The other [`BeamAcceleration`] variant drives the beam (classical ↔ spatial).
    SwappedAcceleration,
    /// The arm's velocity loop lags with this time constant τ, s
    /// ([`LaggedSetup`]).
    VelocityLag(f64),
}

impl fmt::Display for Mismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Mismatch::Nominal => f.write_str("nominal"),
            Mismatch::NaturalFrequency(k) => write!(f, "ω_n {:+.0} %", (k - 1.0) * 100.0),
            Mismatch::Damping(k) => write!(f, "ζ ×{k}"),
            Mismatch::SwappedAcceleration => f.write_str("accel. swapped"),
            Mismatch::VelocityLag(tau) => write!(f, "lag τ = {:.0} ms", tau * 1e3),
        }
    }
}

impl Mismatch {
    /// The full study: nominal, ω_n ±5 % and ±10 %, ζ ×0.5 and ×2, the
    /// acceleration variant swapped and a velocity-loop lag for each of `lags` (s).
    pub fn standard(lags: &[f64]) -> Vec<Mismatch> {
        let mut v = vec![
            Mismatch::Nominal,
            Mismatch::NaturalFrequency(0.90),
            Mismatch::NaturalFrequency(0.95),
            Mismatch::NaturalFrequency(1.05),
            Mismatch::NaturalFrequency(1.10),
            Mismatch::Damping(0.5),
            Mismatch::Damping(2.0),
            Mismatch::SwappedAcceleration,
        ];
        v.extend(lags.iter().map(|&t| Mismatch::VelocityLag(t)));
        v
    }

    /// A named group, always led by [`Mismatch::Nominal`]: `all`, `none`,
    /// `omega`, `zeta`, `accel` or `lag` (the lags `lags`, s).
    pub fn group(name: &str, lags: &[f64]) -> Result<Vec<Mismatch>, EvaluationError> {
        let all = Mismatch::standard(lags);
        let keep = |f: fn(&Mismatch) -> bool| -> Vec<Mismatch> {
            all.iter()
                .copied()
                .filter(|m| *m == Mismatch::Nominal || f(m))
                .collect()
        };
        Ok(match name.trim().to_ascii_lowercase().as_str() {
            "all" => all,
            "none" | "nominal" => vec![Mismatch::Nominal],
            "omega" => keep(|m| matches!(m, Mismatch::NaturalFrequency(_))),
            "zeta" => keep(|m| matches!(m, Mismatch::Damping(_))),
            "accel" => keep(|m| matches!(m, Mismatch::SwappedAcceleration)),
            "lag" => keep(|m| matches!(m, Mismatch::VelocityLag(_))),
            other => {
                return Err(EvaluationError::InvalidOptions(format!(
                    "mismatch group '{other}'; use all, none, omega, zeta, accel or lag"
                )));
            }
        })
    }

    /// The plant of this mismatch around the planning model `nominal`.
    pub fn plant(&self, nominal: &SetupModel) -> crate::Result<Plant> {
        let mut pendulum = nominal.pendulum;
        let bad = |what: &str, v: f64| {
            Err(
                EvaluationError::InvalidOptions(format!("{what} {v} must be finite and > 0"))
                    .into(),
            )
        };
        match *self {
            Mismatch::Nominal => {}
            Mismatch::NaturalFrequency(k) => {
                if !(k.is_finite() && k > 0.0) {
                    return bad("ω_n factor", k);
                }
                pendulum.params.omega_n *= k;
            }
            Mismatch::Damping(k) => {
                if !(k.is_finite() && k > 0.0) {
                    return bad("ζ factor", k);
                }
                pendulum.params.zeta *= k;
            }
            Mismatch::SwappedAcceleration => {
                pendulum.acceleration = match pendulum.acceleration {
                    BeamAcceleration::Classical => BeamAcceleration::Spatial,
                    BeamAcceleration::Spatial => BeamAcceleration::Classical,
                };
            }
            Mismatch::VelocityLag(tau) => {
                if !(tau.is_finite() && tau > 0.0) {
                    return bad("velocity-loop time constant [s]", tau);
                }
                return Ok(Plant::Lagged(LaggedSetup::new(
                    nominal.chain.clone(),
                    pendulum,
                    tau,
                )?));
            }
        }
        Ok(Plant::Setup(SetupModel::new(
            nominal.chain.clone(),
            pendulum,
        )?))
    }
}
