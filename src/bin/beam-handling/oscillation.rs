//! `oscillation`: free oscillation of the beam with the arm at rest at a
//! configuration q. Prints one JSON object `{"theta_eq": rad,
//! "omega_linearized": rad/s, "period_simulated": s}`: the simulation starts at
//! θ* + A, runs T seconds at 1 kHz, and measures the mean damped period.

use crate::args::{BeamArgs, FrameArgs, check_positive, check_vector};
use crate::error::CliResult;
use beam_handling::execution::{SimulationOptions, free_oscillation, simulate};
use beam_handling::model::{BeamAcceleration, Pendulum, SetupModel};
use clap::Args;
use nalgebra::DMatrix;

/// Options of `oscillation`.
#[derive(Debug, Args)]
pub struct OscillationArgs {
    /// Joint positions q1,...,qn of the arm at rest, rad.
    #[arg(
        long,
        value_name = "Q",
        value_delimiter = ',',
        allow_hyphen_values = true,
        required = true
    )]
    q: Vec<f64>,
    #[command(flatten)]
    robot: FrameArgs,
    #[command(flatten)]
    beam: BeamArgs,
    /// Initial deflection from the equilibrium θ*, rad.
    #[arg(long, value_name = "RAD", default_value_t = 0.01)]
    amplitude: f64,
    /// Simulated time, s.
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    duration: f64,
}

/// Run `oscillation`.
pub fn run(a: &OscillationArgs) -> CliResult {
    check_positive("--amplitude", a.amplitude, "rad", "--amplitude 0.01")?;
    check_positive("--duration", a.duration, "s", "--duration 10")?;
    let chain = a.robot.chain()?;
    check_vector("--q", &a.q, chain.dof(), "rad")?;
    let pendulum = Pendulum::new(a.beam.params()?, BeamAcceleration::Classical)?;
    let model = SetupModel::new(chain, pendulum)?;
    let mut x0 = model.rest_state(&a.q)?;
    let theta_eq = x0[model.theta_index()];
    x0[model.theta_index()] += a.amplitude;
    let omega = model.linearized_frequency_at(&a.q)?;
    let options = SimulationOptions {
        dt: 1e-3,
        settle_time: a.duration,
    };
    let sim = simulate(&model, &x0, &DMatrix::zeros(0, a.q.len()), 1e-3, &options)?;
    let osc = free_oscillation(&sim.state_series(model.theta_index()), sim.dt, theta_eq)?;
    let v = serde_json::json!({
        "theta_eq": theta_eq,
        "omega_linearized": omega,
        "period_simulated": osc.period,
    });
    println!("{v}");
    Ok(())
}
