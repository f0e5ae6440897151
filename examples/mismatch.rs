//! Model mismatch: the OCP plans with the estimated beam, but the real beam's
//! natural frequency ω_n may differ. Execute the OCP and its rigid baseline
//! (aOCP, which ignores the beam) on plants with ω_n off by ±5 % and ±10 %, and
//! compare the residual vibration, as the paper's Table II does.
//!
//! ```text
//! cargo run --release --example mismatch
//! ```

use beam_handling::evaluation::Mismatch;
use beam_handling::execution::{SimulationOptions, execute};
use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner};

fn main() -> Result<(), beam_handling::Error> {
    // The problem: T1 at t_f = 0.44 s, planned twice with the paper's settings:
    // with the beam model (OCP (11)) and for the rigid arm (aOCP).
    let task = PaperTask::T1.task(0.44);
    let planner = Planner::panda(OcpSettings::default())?;
    let ocp = planner.plan(&task, PlanModel::Beam)?;
    let aocp = planner.plan(&task, PlanModel::RigidArm)?;

    // The plants: the planning model, then ω_n × 0.90, 0.95, 1.05, 1.10
    // (ζ and l kept). Each is a `Plant` built around the nominal setup model.
    let nominal = planner.setup_model()?;
    let mismatches = Mismatch::group("omega", &[])?;

    // Execute both motions at 1 kHz on each plant; V = ∫|θ − θ*| dt over the
    // 5 s after t_f. The table gives V of the OCP relative to the aOCP's on
    // the same plant.
    let (limits, options) = (&planner.settings().limits, SimulationOptions::default());
    println!("plant        V_aOCP [rad·s]  V_OCP [rad·s]  V_OCP/V_aOCP");
    for m in mismatches {
        let plant = m.plant(&nominal)?;
        let v_aocp = execute(&aocp, &plant, limits, &options)?
            .residual
            .integral_abs;
        let v_ocp = execute(&ocp, &plant, limits, &options)?
            .residual
            .integral_abs;
        println!(
            "{:<12} {:>14.3e}  {:>13.3e}  {:>10.1} %",
            m.to_string(),
            v_aocp,
            v_ocp,
            100.0 * v_ocp / v_aocp
        );
    }
    Ok(())
}
