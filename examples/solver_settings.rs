//! Solver settings: the same task solved with Ipopt's exact Hessian and with
//! its L-BFGS approximation (the paper's choice), each from the two initial
//! guesses. Same optimum, different cost.
//!
//! ```text
//! cargo run --release --example solver_settings
//! ```

use beam_handling::ocp::{InitialGuess, OcpSettings, PaperTask, PlanModel, Planner};
use beam_handling::solver::ipopt::HessianApproximation;

fn main() -> Result<(), beam_handling::Error> {
    // The problem: the paper's T1 in t_f = 0.44 s.
    let task = PaperTask::T1.task(0.44);

    println!(
        "hessian          guess      status                      iterations  solve [ms]  objective"
    );
    for hessian in [
        HessianApproximation::Exact,
        HessianApproximation::LimitedMemory,
    ] {
        for guess in [InitialGuess::CartesianQuintic, InitialGuess::JointQuintic] {
            // The settings: the paper's, with one Hessian setting (Ipopt's
            // `hessian_approximation`) and one starting point changed.
            let settings = OcpSettings::default()
                .with_hessian(hessian)
                .with_initial_guess(guess);
            let planner = Planner::panda(settings)?;

            // Solve only (no execution): `solve` returns the optimum even if
            // Ipopt stopped early, so the table shows every outcome.
            let optimum = planner.solve(&task, PlanModel::Beam)?;
            let s = &optimum.stats;
            println!(
                "{:<16} {:<10} {:<27} {:>10}  {:>10.1}  {:.9}",
                hessian.ipopt_name(),
                match guess {
                    InitialGuess::JointQuintic => "joint",
                    _ => "cartesian",
                },
                s.status.ipopt_name(),
                s.iterations,
                1e3 * s.timings.solve,
                s.objective
            );
        }
    }
    Ok(())
}
