//! The two NLP backends side by side: Ipopt (the default) and the stagewise
//! Riccati interior point (`SolverBackend::Riccati`), on T1 and T3 at their
//! shortest travel times. Same optimum (the objectives differ in the ninth
//! digit because Ipopt relaxes every bound by `bound_relax_factor`, 1e-8
//! relative); the table shows which backend made each plan, its status,
//! iterations, solve time and objective.
//!
//! ```text
//! cargo run --release --example backends
//! ```

use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner, SolverBackend};

fn main() -> Result<(), beam_handling::Error> {
    println!(
        "task  solver   made by  status                      iterations  solve [ms]  objective"
    );
    for paper in [PaperTask::T1, PaperTask::T3] {
        let task = paper.task(paper.travel_times()[0]);
        for solver in [SolverBackend::Ipopt, SolverBackend::Riccati] {
            // One setting picks the backend; with the Riccati backend a solve
            // that does not converge falls back to Ipopt unless
            // `.with_fallback(false)`, and `stats.fallback` says why.
            let planner = Planner::panda(OcpSettings::default().with_solver(solver))?;
            let optimum = planner.solve(&task, PlanModel::Beam)?;
            let s = &optimum.stats;
            println!(
                "{:<5} {:<8} {:<8} {:<27} {:>10}  {:>10.1}  {:.9}",
                task.name,
                solver.to_string(),
                s.backend.to_string(),
                s.status.ipopt_name(),
                s.iterations,
                1e3 * s.timings.solve,
                s.objective
            );
            if let Some(why) = &s.fallback {
                println!("      fallback: {}", why.describe());
            }
        }
    }
    Ok(())
}
