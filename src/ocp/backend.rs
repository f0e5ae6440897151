//! The Riccati backend behind [`super::Planner::solve_nlp`]
//! ([`super::SolverBackend::Riccati`]): the built transcription is put in
//! stagewise form ([`OcpStages`], from the NLP's bounds, x_0 and start),
//! solved by [`IpmSolver`], and its last iterate mapped back to the
//! transcription's variables and rows, where f and g are evaluated as after
//! an Ipopt solve, so that the [`super::Optimum`] has the same shape whichever backend
//! made it. Nothing here takes the process-wide Ipopt lock.

use super::nlp::OcpNlp;
use super::planner::Planner;
use super::task::Task;
use crate::model::Dynamics;
use crate::solver::ipopt::Solution;
use crate::solver::riccati::{IpmSolver, IpmStatus, OcpStages};
use std::time::Instant;

/// A finished Riccati solve: its last iterate as a transcription
/// [`Solution`] (status the Ipopt equivalent, multipliers mapped to the
/// transcription's rows with Ipopt's signs) and its own status.
pub(super) struct RiccatiRun {
    pub solution: Solution,
    pub status: IpmStatus,
}

/// Solve `nlp` (built by `planner` for `task`, a model
/// [`crate::solver::riccati::check_supported`] accepts) from its starting
/// point with the Riccati backend's options, within the plan's wall-time
/// budget `ipopt.max_wall_time` (s, from this call, setting up included) as
/// well as the options' own. `Ok` for every finished solve, converged or not.
///
/// # Errors
/// A plan budget that is not finite and > 0 is the
/// [`crate::solver::SolverError::InvalidOption`] Ipopt would report.
pub(super) fn solve_riccati<D: Dynamics + Clone>(
    planner: &Planner,
    task: &Task,
    nlp: &mut OcpNlp<D>,
) -> crate::Result<RiccatiRun> {
    let t = Instant::now();
    let plan_budget = planner.settings().ipopt.checked_max_wall_time()?;
    let mut stages = OcpStages::new(planner, task, nlp)?;
    let mut options = planner.settings().riccati.options.clone();
    if let Some(b) = plan_budget {
        let left = super::planner::budget_left(b, t.elapsed().as_secs_f64());
        options.max_wall_time = Some(options.max_wall_time.map_or(left, |own| own.min(left)));
    }
    let mut solver = IpmSolver::new(&stages, options).map_err(invalid)?;
    let ipm = solver.solve(&mut stages).map_err(invalid)?;
    let callbacks = ipm.timings.evaluation;
    let seconds = t.elapsed().as_secs_f64();
    let x = stages.nlp_variables(&ipm);
    let solution = Solution::from_primal_dual(
        nlp,
        ipm.status.ipopt_equivalent(),
        x,
        stages.nlp_multipliers(&ipm),
        ipm.iterations,
        seconds,
        callbacks,
    );
    Ok(RiccatiRun {
        solution,
        status: ipm.status,
    })
}

/// A malformed stagewise form is this crate's bug, not the user's: report it
/// as an invalid-settings error naming the backend.
fn invalid(e: crate::solver::riccati::RiccatiError) -> crate::Error {
    super::OcpError::InvalidSettings(format!(
        "the Riccati backend could not set up the OCP ({e}); plan with the Ipopt backend"
    ))
    .into()
}
