//! Model mismatch: the plant a motion is executed on differs from the model it
//! was planned with, and the residual vibration it leaves there.

use super::EvaluationError;
use crate::model::{BeamAcceleration, BeamPlant, LaggedSetup, SetupModel};
use crate::simulation::{
    ResidualVibration, Simulation, SimulationOptions, residual_vibration_about,
};
use nalgebra::DMatrix;
use std::fmt;

/// Default velocity-loop time constants of [`Mismatch::standard`], s.
pub const DEFAULT_LAGS: [f64; 3] = [0.005, 0.010, 0.020];

/// How the simulated plant differs from the planning model.
#[derive(Debug, Clone, Copy, PartialEq)]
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
    pub fn plant(&self, nominal: &SetupModel) -> Result<Plant, EvaluationError> {
        let mut pendulum = nominal.pendulum;
        let bad = |what: &str, v: f64| {
            Err(EvaluationError::InvalidOptions(format!(
                "{what} {v} must be finite and > 0"
            )))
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

/// A plant to execute motions on.
#[derive(Debug, Clone)]
pub enum Plant {
    /// Ideal velocity tracking (q̈ = u), possibly other beam parameters.
    Setup(SetupModel),
    /// Lagging velocity loop.
    Lagged(LaggedSetup),
}

/// A motion from rest at `q0`: joint accelerations held on intervals of `step`.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// Start configuration, rad (the beam at rest at its equilibrium there).
    pub q0: Vec<f64>,
    /// q̈ per interval (rows) and joint (columns), rad/s².
    pub controls: DMatrix<f64>,
    /// Interval length, s (a whole multiple of the simulation step).
    pub step: f64,
}

impl Motion {
    /// Duration of the motion, s.
    pub fn duration(&self) -> f64 {
        self.controls.nrows() as f64 * self.step
    }

    /// The accelerations of a 1 kHz (or any dt) joint trajectory: rows
    /// 0..N−1 held on [t_k, t_k + dt), so the motion ends at its last sample.
    pub fn from_trajectory(
        traj: &crate::trajectory::JointTrajectory,
    ) -> Result<Self, EvaluationError> {
        traj.validate()?;
        let rows = traj.len() - 1;
        Ok(Self {
            q0: traj.position.row(0).iter().copied().collect(),
            controls: traj.acceleration.rows(0, rows).into_owned(),
            step: traj.dt,
        })
    }
}

/// A motion executed on a plant.
#[derive(Debug, Clone)]
pub struct Execution {
    /// The simulation (states in the plant's layout; θ at index n).
    pub simulation: Simulation,
    /// Residual vibration ∫|θ − θ*| over the settle time after the motion,
    /// about the plant's own θ* where the arm comes to rest.
    pub residual: ResidualVibration,
}

impl Plant {
    /// Number of arm joints.
    pub fn dof(&self) -> usize {
        match self {
            Plant::Setup(m) => m.chain.dof(),
            Plant::Lagged(m) => m.chain.dof(),
        }
    }

    /// Execute `motion` from rest (the beam at this plant's θ*(R_b(q0))) and
    /// measure the residual vibration after it.
    pub fn execute(
        &self,
        motion: &Motion,
        options: &SimulationOptions,
    ) -> Result<Execution, EvaluationError> {
        match self {
            Plant::Setup(m) => {
                let x0 = m.rest_state(&motion.q0)?;
                run(m, &x0, motion, options)
            }
            Plant::Lagged(m) => {
                let x0 = m.rest_state(&motion.q0)?;
                run(m, &x0, motion, options)
            }
        }
    }
}

fn run<P: BeamPlant>(
    plant: &P,
    x0: &[f64],
    motion: &Motion,
    options: &SimulationOptions,
) -> Result<Execution, EvaluationError> {
    let simulation =
        crate::simulation::simulate(plant, x0, &motion.controls, motion.step, options)?;
    // θ* where the arm finally rests: for ideal plants that is q(t_f); a
    // lagging velocity loop still creeps a little after t_f.
    let last = simulation.len() - 1;
    let q_rest: Vec<f64> = simulation
        .states
        .row(last)
        .iter()
        .take(plant.dof())
        .copied()
        .collect();
    let theta_eq = plant.equilibrium_at(&q_rest)?;
    let residual = residual_vibration_about(&simulation, plant.theta_index(), theta_eq)?;
    Ok(Execution {
        simulation,
        residual,
    })
}
