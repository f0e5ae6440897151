//! Quick start: plan the paper's task T1 with the default settings, execute the
//! optimum on the beam model at 1 kHz, and write the joint-velocity reference a
//! Franka Panda would track.
//!
//! ```text
//! cargo run --release --example quick_start
//! ```

use beam_handling::execution::{SimulationOptions, plan_and_execute};
use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner};

fn main() -> Result<(), beam_handling::Error> {
    // The problem: T1 of the paper (from q_O3, move the beam frame 0.2 m along
    // −x of the base, keep its orientation) in t_f = 0.44 s, the paper's
    // shortest travel time for T1.
    let task = PaperTask::T1.task(0.44);

    // The settings: the paper's OCP (11) on the Panda with the beam attached
    // (weights, derated hardware limits, h = 0.01 s, RK4 with 2 substeps, the
    // Cartesian quintic initial guess); Ipopt uses the exact Hessian.
    let planner = Planner::panda(OcpSettings::default())?;

    // Solve and execute: Ipopt solves the multiple-shooting NLP, then the
    // optimal accelerations drive the arm + beam model at 1 kHz for t_f and
    // 5 s more. Fails if Ipopt did not converge or a hardware limit is
    // violated at 1 kHz.
    let options = SimulationOptions::default();
    let (optimum, execution) = plan_and_execute(&planner, &task, PlanModel::Beam, &options)?;

    // The solver's view: how the solve ended and what it cost.
    let stats = &optimum.stats;
    println!(
        "{} t_f = {:.2} s (N = {}): {} in {} iterations",
        optimum.task,
        optimum.travel_time(),
        optimum.grid.intervals(),
        stats.status.ipopt_name(),
        stats.iterations
    );
    println!("objective                 {:.6}", stats.objective);

    // The plant's view: the residual vibration V = ∫|θ − θ*| dt over the 5 s
    // after t_f (θ* the beam's rest angle at the final pose) and the peak.
    let r = &execution.residual;
    println!(
        "residual vibration        {:.3e} rad·s (peak {:.3e} rad)",
        r.integral_abs, r.peak_abs
    );

    // The worst use of a hardware limit by the 1 kHz trajectory (1 = at the limit).
    let (kind, joint, usage) = execution.limit_usage.worst();
    println!(
        "worst limit use           {:.1} % ({kind:?} of joint {})",
        100.0 * usage,
        joint + 1
    );

    // The 1 kHz joint-velocity reference (t, q̇1..q̇7) for Franka's
    // joint-velocity interface; the writer checks the limits again.
    let path = std::env::temp_dir().join("beam_handling_t1_velocity_1khz.csv");
    execution
        .trajectory
        .write_velocity_csv(&path, &planner.settings().limits)?;
    println!(
        "wrote                     {} ({} samples)",
        path.display(),
        execution.trajectory.len()
    );
    Ok(())
}
