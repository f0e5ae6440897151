//! Free oscillation of the beam with the arm at rest at a configuration q.
//!
//! ```text
//! cargo run --release --example oscillation -- --q q1,...,q7 \
//!     [--urdf PATH --frame NAME] [--base NAME] \
//!     [--omega-n W --zeta Z --length L] [--amplitude A] [--duration T]
//! ```
//!
//! Prints one JSON object: `{"theta_eq": rad, "omega_linearized": rad/s,
//! "period_simulated": s}`. The simulation starts at θ* + A (default 0.01 rad),
//! runs T seconds (default 10) at 1 kHz, and measures the mean damped period.
//! Defaults: `robots/panda_beam.urdf`, base `panda_link0`, frame `beam`, the
//! paper's estimated beam (18.57 rad/s, 0.005, 0.35 m).

use beam_handling::execution::{SimulationOptions, free_oscillation, simulate};
use beam_handling::kinematics::Chain;
use beam_handling::model::{BeamAcceleration, BeamParams, Pendulum, SetupModel};
use nalgebra::DMatrix;
use std::path::PathBuf;

struct Args {
    q: Vec<f64>,
    urdf: PathBuf,
    base: String,
    frame: String,
    params: BeamParams,
    amplitude: f64,
    duration: f64,
}

fn parse_args() -> Result<Args, String> {
    use lexopt::prelude::*;
    let mut parser = lexopt::Parser::from_env();
    let mut q = None;
    let mut urdf = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/robots/panda_beam.urdf"
    ));
    let (mut base, mut frame) = ("panda_link0".to_string(), "beam".to_string());
    let mut params = BeamParams::estimated();
    let (mut amplitude, mut duration) = (0.01, 10.0);
    let number = |p: &mut lexopt::Parser, name: &str| -> Result<f64, String> {
        let v = p.value().map_err(|e| e.to_string())?;
        let s = v.to_string_lossy();
        s.trim()
            .parse::<f64>()
            .map_err(|_| format!("--{name}: '{s}' is not a number"))
    };
    while let Some(arg) = parser.next().map_err(|e| e.to_string())? {
        match arg {
            Long("q") => {
                let v = parser.value().map_err(|e| e.to_string())?;
                let list = v
                    .to_string_lossy()
                    .split(',')
                    .map(|s| s.trim().parse::<f64>())
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|_| "--q: expected comma-separated numbers (rad)".to_string())?;
                q = Some(list);
            }
            Long("urdf") => urdf = parser.value().map_err(|e| e.to_string())?.into(),
            Long("base") => {
                base = parser
                    .value()
                    .map_err(|e| e.to_string())?
                    .string()
                    .map_err(|e| e.to_string())?
            }
            Long("frame") => {
                frame = parser
                    .value()
                    .map_err(|e| e.to_string())?
                    .string()
                    .map_err(|e| e.to_string())?
            }
            Long("omega-n") => params.omega_n = number(&mut parser, "omega-n")?,
            Long("zeta") => params.zeta = number(&mut parser, "zeta")?,
            Long("length") => params.length = number(&mut parser, "length")?,
            Long("amplitude") => amplitude = number(&mut parser, "amplitude")?,
            Long("duration") => duration = number(&mut parser, "duration")?,
            Long("help") | Short('h') => {
                println!(
                    "usage: oscillation --q q1,...,qn [--urdf PATH --frame NAME] [--base NAME] \
                     [--omega-n W --zeta Z --length L] [--amplitude A] [--duration T]"
                );
                std::process::exit(0);
            }
            other => return Err(other.unexpected().to_string()),
        }
    }
    let q = q.ok_or("--q q1,...,qn is required (joint positions, rad)")?;
    if !(amplitude.is_finite() && amplitude > 0.0) {
        return Err("--amplitude must be finite and > 0 (rad)".into());
    }
    if !(duration.is_finite() && duration > 0.0) {
        return Err("--duration must be finite and > 0 (s)".into());
    }
    Ok(Args {
        q,
        urdf,
        base,
        frame,
        params,
        amplitude,
        duration,
    })
}

fn run(args: &Args) -> Result<serde_json::Value, beam_handling::Error> {
    let chain = Chain::from_urdf_file(&args.urdf, &args.base, &args.frame)?;
    let pendulum = Pendulum::new(args.params, BeamAcceleration::Classical)?;
    let model = SetupModel::new(chain, pendulum)?;
    let mut x0 = model.rest_state(&args.q)?;
    let theta_eq = x0[model.theta_index()];
    x0[model.theta_index()] += args.amplitude;
    let omega = model.linearized_frequency_at(&args.q)?;
    let options = SimulationOptions {
        dt: 1e-3,
        settle_time: args.duration,
    };
    let sim = simulate(
        &model,
        &x0,
        &DMatrix::zeros(0, args.q.len()),
        1e-3,
        &options,
    )?;
    let osc = free_oscillation(&sim.state_series(model.theta_index()), sim.dt, theta_eq)?;
    Ok(serde_json::json!({
        "theta_eq": theta_eq,
        "omega_linearized": omega,
        "period_simulated": osc.period,
    }))
}

fn main() {
    let result = parse_args().and_then(|args| run(&args).map_err(|e| e.to_string()));
    match result {
        Ok(json) => println!("{json}"),
        Err(message) => {
            eprintln!("oscillation: {message}");
            std::process::exit(2);
        }
    }
}
