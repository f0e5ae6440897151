//! Feasibility of a planning attempt, and executing motions on many plants
//! (each motion once per plant; a plan's nominal execution is reused).

use super::{EvaluationError, Mismatch};
use crate::execution::{Execution, LimitViolation, Motion, Plant, SimulationOptions, execute};
use crate::kinematics::Limits;
use crate::model::SetupModel;
use crate::ocp::{Optimum, PlanModel, Planner, Task, TimeGrid};
use crate::solver::ipopt::SolveStatus;
#[cfg(feature = "parallel")]
use rayon::prelude::*;
use std::fmt;
use std::sync::Arc;

/// Why a planning attempt gives no executable motion at its travel time.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[non_exhaustive]
pub enum Infeasibility {
    /// Ipopt finished without converging (infeasible problem, iteration limit, …).
    NotConverged {
        /// Ipopt's status.
        status: SolveStatus,
        /// Iterations.
        iterations: usize,
        /// Max constraint violation at the last iterate.
        violation: f64,
    },
    /// The optimum's trajectory violates a hardware limit when executed on
    /// the planning model.
    LimitViolation(LimitViolation),
}

impl fmt::Display for Infeasibility {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Infeasibility::NotConverged {
                status,
                iterations,
                violation,
            } => write!(
                f,
                "Ipopt: {} after {iterations} iterations (constraint violation {violation:.2e})",
                status.ipopt_name()
            ),
            Infeasibility::LimitViolation(v) => write!(f, "the plan is not executable: {v}"),
        }
    }
}

/// A feasible plan: the optimum and its execution on the planning model.
#[derive(Debug, Clone)]
pub struct Planned {
    /// The converged optimum.
    pub optimum: Optimum,
    /// Its execution on the planning model (within every hardware limit);
    /// shared with the nominal column of the evaluations.
    pub execution: Arc<Execution>,
}

/// The outcome of a planning attempt at one travel time.
#[derive(Debug, Clone)]
pub enum Feasibility {
    /// Converged, and executable within the limits.
    Feasible(Box<Planned>),
    /// Not executable at this travel time.
    Infeasible(Infeasibility),
}

impl Feasibility {
    /// The plan, if feasible.
    pub fn planned(&self) -> Option<&Planned> {
        match self {
            Feasibility::Feasible(p) => Some(p),
            Feasibility::Infeasible(_) => None,
        }
    }
    /// True if feasible.
    pub fn is_feasible(&self) -> bool {
        matches!(self, Feasibility::Feasible(_))
    }
}

/// Plan `task` with `model` on `grid` (its travel time replaces the task's)
/// and execute the optimum on the planning model with `simulation`:
/// [`Feasibility::Infeasible`] if Ipopt does not converge or the execution
/// violates a hardware limit, `Err` for anything else (a malformed task, an
/// unreachable target, …), which no travel time would fix.
pub fn try_plan(
    planner: &Planner,
    task: &Task,
    model: PlanModel,
    grid: TimeGrid,
    simulation: &SimulationOptions,
) -> crate::Result<Feasibility> {
    let mut t = task.clone();
    t.travel_time = grid.travel_time();
    let optimum = planner.solve(&t, model)?;
    if !optimum.is_converged() {
        let s = &optimum.stats;
        return Ok(Feasibility::Infeasible(Infeasibility::NotConverged {
            status: s.status,
            iterations: s.iterations,
            violation: s.constraint_violation,
        }));
    }
    let plant = Plant::Setup(planner.setup_model()?);
    let execution = execute(&optimum, &plant, &planner.settings().limits, simulation)?;
    if let Some(v) = execution.limit_violation {
        return Ok(Feasibility::Infeasible(Infeasibility::LimitViolation(v)));
    }
    Ok(Feasibility::Feasible(Box::new(Planned {
        optimum,
        execution: Arc::new(execution),
    })))
}

/// The plants of `mismatches` around the planning model.
pub fn plants(nominal: &SetupModel, mismatches: &[Mismatch]) -> crate::Result<Vec<Plant>> {
    mismatches.iter().map(|m| m.plant(nominal)).collect()
}

/// A row of [`execute_all`].
#[derive(Debug, Clone, Copy)]
pub enum Executable<'a> {
    /// A feasible plan: its nominal execution is reused, the other plants run it.
    Planned(&'a Planned),
    /// A motion without an execution yet (e.g. a shaped trajectory).
    Motion(&'a Motion),
    /// Nothing to execute (an infeasible plan): `None` entries.
    Nothing,
}

impl<'a> Executable<'a> {
    /// The row of a planning attempt: its plan if feasible, else nothing.
    pub fn of(attempt: &'a Feasibility) -> Self {
        match attempt.planned() {
            Some(p) => Executable::Planned(p),
            None => Executable::Nothing,
        }
    }
}

/// Execute every row on every plant (in parallel): `result[i][j]` is row i
/// on plant j (`mismatches[j]`). A [`Executable::Planned`] row is not
/// simulated again on [`Mismatch::Nominal`]: that entry is its own
/// execution (the same `Arc`).
pub fn execute_all(
    rows: &[Executable<'_>],
    plants: &[Plant],
    mismatches: &[Mismatch],
    limits: &Limits,
    options: &SimulationOptions,
) -> crate::Result<Vec<Vec<Option<Arc<Execution>>>>> {
    if plants.len() != mismatches.len() {
        return Err(EvaluationError::InvalidOptions(format!(
            "{} plants for {} mismatches; build them with evaluation::plants",
            plants.len(),
            mismatches.len()
        ))
        .into());
    }
    let jobs: Vec<(usize, usize)> = (0..rows.len())
        .flat_map(|i| (0..plants.len()).map(move |j| (i, j)))
        .collect();
    let results: Vec<crate::Result<Option<Arc<Execution>>>> = super::par::jobs(&jobs)
        .map(|&(i, j)| match rows[i] {
            Executable::Planned(p) if mismatches[j] == Mismatch::Nominal => {
                Ok(Some(Arc::clone(&p.execution)))
            }
            Executable::Planned(p) => {
                let e = plants[j].execute(&Motion::from_optimum(&p.optimum), limits, options)?;
                Ok(Some(Arc::new(e)))
            }
            Executable::Motion(m) => Ok(Some(Arc::new(plants[j].execute(m, limits, options)?))),
            Executable::Nothing => Ok(None),
        })
        .collect();
    let mut out: Vec<Vec<Option<Arc<Execution>>>> = (0..rows.len())
        .map(|_| Vec::with_capacity(plants.len()))
        .collect();
    for ((i, _), r) in jobs.into_iter().zip(results) {
        out[i].push(r?);
    }
    Ok(out)
}
