//! The shortest feasible travel time by bisection on the number of intervals N.

use super::EvaluationError;
use super::outcome::{Feasibility, Infeasibility, Planned, try_plan};
use crate::execution::SimulationOptions;
use crate::ocp::{PlanModel, Planner, Task, TimeGrid};
use std::time::Instant;

#[cfg(feature = "parallel")]
use rayon::prelude::*;

/// The result of [`minimum_travel_time`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct MinimumTravelTime {
    /// Planning model searched.
    pub model: PlanModel,
    /// Smallest feasible N found.
    pub intervals: usize,
    /// N·h, s.
    pub travel_time: f64,
    /// Why N − 1 is infeasible (`None` if N is the smallest grid the OCP
    /// accepts, 3).
    pub infeasible_below: Option<Infeasibility>,
    #[serde(skip)]
    /// The feasible plan at N.
    pub plan: Box<Planned>,
    /// Every N tried, in order, with its feasibility.
    pub evaluations: Vec<(usize, bool)>,
    /// Wall-clock time of the search, s.
    pub seconds: f64,
}

/// Bisection on N for the shortest feasible travel time of `task` with
/// `model`, from a bracket: `upper` (intervals) must be feasible, `lower` is
/// expected infeasible; if it is feasible, the bracket is moved down
/// (doubling its width) until an infeasible N or N = 3 is found.
///
/// Feasible means [`try_plan`] is (Ipopt converges and the 1 kHz execution
/// on the planning model, with the default [`SimulationOptions`], passes the
/// limit check). Bisection assumes
/// feasibility is monotone in N, which holds for the limits themselves but
/// not strictly for a local solver: the result is a minimum such that N − 1
/// failed and N succeeded, not a proof that no shorter N is feasible.
pub fn minimum_travel_time(
    planner: &Planner,
    task: &Task,
    model: PlanModel,
    lower: usize,
    upper: usize,
) -> crate::Result<MinimumTravelTime> {
    let start = Instant::now();
    let h = planner.settings().step;
    let simulation = SimulationOptions::default();
    let eval = |n: usize| -> crate::Result<Result<Box<Planned>, Infeasibility>> {
        let grid = TimeGrid::from_intervals(n, h)?;
        Ok(match try_plan(planner, task, model, grid, &simulation)? {
            Feasibility::Feasible(p) => Ok(p),
            Feasibility::Infeasible(reason) => Err(reason),
        })
    };
    let b = bisect(lower, upper, eval)?;
    let (intervals, plan) = match b.best {
        Ok(best) => best,
        Err(reason) => {
            return Err(EvaluationError::NoFeasibleTravelTime {
                task: task.name.clone(),
                model: model_name(model).into(),
                intervals: upper,
                travel_time: upper as f64 * h,
                reason: Box::new(reason),
            }
            .into());
        }
    };
    Ok(MinimumTravelTime {
        model,
        intervals,
        travel_time: intervals as f64 * h,
        infeasible_below: b.below,
        plan,
        evaluations: b.evaluations,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// [`minimum_travel_time`] for each `(model, lower, upper)` of `searches`,
/// side by side (on rayon's pool with the `parallel` feature: with a
/// re-entrant backend, [`crate::ocp::SolverBackend::Riccati`], they run at
/// the same time). One result per search, in order, each equal to what
/// [`minimum_travel_time`] gives alone.
pub fn minimum_travel_times(
    planner: &Planner,
    task: &Task,
    searches: &[(PlanModel, usize, usize)],
) -> Vec<crate::Result<MinimumTravelTime>> {
    super::par::jobs(searches)
        .map(|&(model, lower, upper)| minimum_travel_time(planner, task, model, lower, upper))
        .collect()
}

/// The outcome of [`bisect`]: the smallest passing N with its value (or why
/// `upper` failed), why the N just below failed (`None` if the search reached
/// N = 3), and every N tried in order with whether it passed.
pub(crate) struct Bisection<T, R> {
    pub best: Result<(usize, T), R>,
    pub below: Option<R>,
    pub evaluations: Vec<(usize, bool)>,
}

/// Bisection on N in [`lower`, `upper`] for the smallest N that `eval`
/// passes (`Ok`), assuming passing is monotone in N: `upper` must pass (else
/// the result is its failure); if `lower` passes, the bracket moves down
/// (doubling its width) until an N fails or N = 3.
///
/// Errors: a bracket without 3 ≤ `lower` < `upper` (before any evaluation).
pub(crate) fn bisect<T, R>(
    lower: usize,
    upper: usize,
    mut eval: impl FnMut(usize) -> crate::Result<Result<T, R>>,
) -> crate::Result<Bisection<T, R>> {
    if !(3 <= lower && lower < upper) {
        return Err(EvaluationError::InvalidOptions(format!(
            "bisection bracket [{lower}, {upper}] intervals; need 3 ≤ lower < upper"
        ))
        .into());
    }
    let mut evaluations = Vec::new();
    let mut eval = |n: usize| -> crate::Result<Result<T, R>> {
        let r = eval(n)?;
        evaluations.push((n, r.is_ok()));
        Ok(r)
    };
    let mut best = match eval(upper)? {
        Ok(p) => (upper, p),
        Err(reason) => {
            return Ok(Bisection {
                best: Err(reason),
                below: None,
                evaluations,
            });
        }
    };
    let (mut lo, mut lo_reason) = (lower, None);
    loop {
        match eval(lo)? {
            Err(reason) => {
                lo_reason = Some((lo, reason));
                break;
            }
            Ok(p) => {
                let width = best.0 - lo;
                best = (lo, p);
                if lo == 3 {
                    break;
                }
                lo = lo.saturating_sub(2 * width).max(3);
            }
        }
    }
    let mut below = lo_reason;
    if let Some((mut lo, _)) = below.as_ref().map(|(n, _)| (*n, ())) {
        while best.0 - lo > 1 {
            let mid = (lo + best.0) / 2;
            match eval(mid)? {
                Ok(p) => best = (mid, p),
                Err(reason) => {
                    lo = mid;
                    below = Some((mid, reason));
                }
            }
        }
    }
    Ok(Bisection {
        best: Ok(best),
        below: below.map(|(_, r)| r),
        evaluations,
    })
}

/// "OCP" or "aOCP".
pub fn model_name(model: PlanModel) -> &'static str {
    match model {
        PlanModel::Beam => "OCP",
        PlanModel::RigidArm => "aOCP",
    }
}
