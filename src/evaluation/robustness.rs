//! Robustness to the beam's natural frequency, method by method: a motion
//! planned by one of several methods ([`MotionMethod`]: aOCP, OCP (11), the
//! robust OCP, a shaped aOCP) at a travel time, its worst residual over an
//! ω_n band, and the shortest travel time at which that worst residual stays
//! under a bound ([`minimum_robust_time`]).
//!
//! # Criterion
//! With V(r) the residual (rad·s) of the motion executed on the planning
//! model with ω_n scaled by r ([`super::insensitivity`]) and V_ref a
//! reference residual (the aOCP's on the nominal beam at the task's shortest
//! t_f), a motion meets [`BandCriterion`] (δ, X) if it is executable
//! (converged, within every hardware limit) and
//! max_{r ∈ R} 100·V(r)/V_ref ≤ X, R = `points` ratios evenly spaced over
//! [1 − δ, 1 + δ].
//!
//! # Search
//! Bisection on the number of intervals N of the planned motion
//! ([`super::minimum_travel_time`]'s): N − 1 fails and N passes. For a
//! shaped aOCP, N is the aOCP's and the reported travel time is the shaped
//! motion's (the aOCP's plus the shaper's, snapped to the 1 ms simulation
//! step). The nominal OCP's band residual is not monotone in t_f, so its
//! result is a travel time that passes with the one below failing, not
//! necessarily the shortest.

use super::minimum::bisect;
use super::outcome::{Feasibility, try_plan};
use super::{EvaluationError, Insensitivity, ShapingSpace, insensitivity, ratio_grid};
use super::{design_frequency, shape_plan};
use crate::execution::{Motion, SimulationOptions};
use crate::ocp::{PlanModel, Planner, RobustSettings, Task, TimeGrid};
use crate::shaping::{CartesianOptions, ShaperKind};
#[cfg(feature = "parallel")]
use rayon::prelude::*;
use std::fmt;
use std::time::Instant;

/// How a motion is planned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionMethod {
    /// The rigid-arm plan (aOCP, Definition 1).
    Aocp,
    /// OCP (11) on the nominal beam.
    Ocp,
    /// The robust OCP over the band of these settings
    /// ([`crate::ocp::OcpSettings::robust`]).
    Robust(RobustSettings),
    /// The aOCP shaped with this shaper family, designed at the beam's
    /// linearised frequency in the start orientation ([`design_frequency`]).
    Shaped(ShaperKind),
}

impl MotionMethod {
    /// Parse a command-line name: `aocp`, `ocp`, `robust` (the robust OCP
    /// with `robust`'s settings) or a shaper name (`zv`, `zvd`, `ei`, …,
    /// [`ShaperKind::name`]), case-insensitive.
    pub fn parse(name: &str, robust: RobustSettings) -> Result<Self, EvaluationError> {
        let n = name.trim().to_ascii_uppercase();
        match n.as_str() {
            "AOCP" => Ok(MotionMethod::Aocp),
            "OCP" => Ok(MotionMethod::Ocp),
            "ROBUST" => Ok(MotionMethod::Robust(robust)),
            _ => ShaperKind::ALL
                .into_iter()
                .find(|k| k.name() == n)
                .map(MotionMethod::Shaped)
                .ok_or_else(|| {
                    EvaluationError::InvalidOptions(format!(
                        "motion method '{}'; use aocp, ocp, robust or a shaper (zv, zvd, ei, …)",
                        name.trim()
                    ))
                }),
        }
    }
}

impl fmt::Display for MotionMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MotionMethod::Aocp => f.write_str("aOCP"),
            MotionMethod::Ocp => f.write_str("OCP"),
            MotionMethod::Robust(r) => write!(f, "robust OCP ±{:.0} %", 100.0 * r.half_width),
            MotionMethod::Shaped(k) => write!(f, "{}-shaped aOCP", k.name()),
        }
    }
}

/// A motion planned by a [`MotionMethod`], or why there is none.
#[derive(Debug, Clone)]
pub struct MethodMotion {
    /// The method.
    pub method: MotionMethod,
    /// Intervals N of the planned OCP (the aOCP's for a shaped motion).
    pub intervals: usize,
    /// Duration of the motion, s (for a shaped motion, longer than N·h).
    pub duration: f64,
    /// The motion (also when `infeasible` is a shaped trajectory's limit
    /// violation); `None` if the OCP did not converge or broke a limit.
    pub motion: Option<Motion>,
    /// Why the motion is not executable, or `None`.
    pub infeasible: Option<String>,
}

impl MethodMotion {
    /// True if the motion exists and passed every check.
    pub fn is_feasible(&self) -> bool {
        self.motion.is_some() && self.infeasible.is_none()
    }
}

/// Plan `task` with `method` on `grid` (its travel time replaces the task's):
/// `planner`'s settings with the robust band removed (aOCP, OCP, shaped) or
/// replaced by the method's (robust OCP); shapers are applied in `space`.
/// Infeasibility is reported in the result; `Err` for what no travel time
/// would fix.
pub fn plan_method(
    planner: &Planner,
    task: &Task,
    method: MotionMethod,
    grid: TimeGrid,
    space: ShapingSpace,
    simulation: &SimulationOptions,
) -> crate::Result<MethodMotion> {
    let robust = match method {
        MotionMethod::Robust(r) => Some(r),
        _ => None,
    };
    let p = if planner.settings().robust == robust {
        planner.clone()
    } else {
        Planner::new(
            planner.chain().clone(),
            planner.settings().clone().with_robust(robust),
        )?
    };
    let model = match method {
        MotionMethod::Aocp | MotionMethod::Shaped(_) => PlanModel::RigidArm,
        MotionMethod::Ocp | MotionMethod::Robust(_) => PlanModel::Beam,
    };
    let planned = match try_plan(&p, task, model, grid, simulation)? {
        Feasibility::Feasible(planned) => planned,
        Feasibility::Infeasible(reason) => {
            return Ok(MethodMotion {
                method,
                intervals: grid.intervals(),
                duration: grid.travel_time(),
                motion: None,
                infeasible: Some(reason.to_string()),
            });
        }
    };
    let (motion, infeasible) = match method {
        MotionMethod::Shaped(kind) => {
            let omega = design_frequency(&p, &task.q0)?;
            let s = shape_plan(
                &p,
                &planned.execution.trajectory,
                kind,
                omega,
                space,
                &CartesianOptions::default(),
            )?;
            (Motion::from_trajectory(&s.trajectory)?, s.infeasible_reason)
        }
        _ => (Motion::from_optimum(&planned.optimum), None),
    };
    Ok(MethodMotion {
        method,
        intervals: grid.intervals(),
        duration: motion.duration(),
        motion: Some(motion),
        infeasible,
    })
}

/// "Worst residual over the band ≤ X %": see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BandCriterion {
    /// Relative half-width δ of the plant's ω_n band, 0 < δ < 1.
    pub half_width: f64,
    /// Ratios sampled over [1 − δ, 1 + δ], ≥ 2.
    pub points: usize,
    /// X: the largest worst residual allowed, % of `reference`.
    pub max_percent: f64,
    /// V_ref, rad·s (> 0): the 100 % of the percentages.
    pub reference: f64,
}

impl BandCriterion {
    /// The ratios r = ω_n,plant / ω_n,planning the criterion samples.
    pub fn ratios(&self) -> Result<Vec<f64>, EvaluationError> {
        let d = self.half_width;
        if !(d.is_finite() && d > 0.0 && d < 1.0) {
            return Err(EvaluationError::InvalidOptions(format!(
                "band half-width δ = {d} must be finite with 0 < δ < 1 (e.g. 0.1 for ±10 %)"
            )));
        }
        if !(self.max_percent.is_finite() && self.max_percent > 0.0) {
            return Err(EvaluationError::InvalidOptions(format!(
                "residual bound {} % must be finite and > 0 (e.g. 5)",
                self.max_percent
            )));
        }
        ratio_grid(1.0 - d, 1.0 + d, self.points)
    }

    /// Worst 100·V(r)/V_ref (%) of `motion` over the band, on the plants of
    /// `planner`'s beam model.
    pub fn worst_percent(
        &self,
        planner: &Planner,
        motion: &Motion,
        simulation: &SimulationOptions,
    ) -> crate::Result<f64> {
        let curves = self.curves(planner, motion, simulation)?;
        Ok(curves.worst_percent(0, 1.0 - self.half_width, 1.0 + self.half_width))
    }

    fn curves(
        &self,
        planner: &Planner,
        motion: &Motion,
        simulation: &SimulationOptions,
    ) -> crate::Result<Insensitivity> {
        let ratios = self.ratios()?;
        let motions = [(String::new(), motion.clone())];
        insensitivity(planner, &motions, &ratios, self.reference, simulation)
    }
}

/// A motion judged by a [`BandCriterion`].
#[derive(Debug, Clone)]
pub struct BandResult {
    /// The planned motion.
    pub planned: MethodMotion,
    /// Its worst residual over the band, % of V_ref (NaN without a motion).
    pub worst_percent: f64,
}

impl BandResult {
    /// True if the motion is executable and its worst residual ≤ X.
    pub fn passes(&self, criterion: &BandCriterion) -> bool {
        self.planned.is_feasible() && self.worst_percent <= criterion.max_percent
    }
}

/// Plan with `method` on `grid` and judge the motion by `criterion`.
pub fn judge_method(
    planner: &Planner,
    task: &Task,
    method: MotionMethod,
    grid: TimeGrid,
    space: ShapingSpace,
    criterion: &BandCriterion,
    simulation: &SimulationOptions,
) -> crate::Result<BandResult> {
    criterion.ratios()?;
    let planned = plan_method(planner, task, method, grid, space, simulation)?;
    let worst_percent = match (&planned.motion, &planned.infeasible) {
        (Some(m), None) => criterion.worst_percent(planner, m, simulation)?,
        _ => f64::NAN,
    };
    Ok(BandResult {
        planned,
        worst_percent,
    })
}

/// The result of [`minimum_robust_time`].
#[derive(Debug, Clone)]
pub struct MinimumRobustTime {
    /// The method searched.
    pub method: MotionMethod,
    /// The criterion.
    pub criterion: BandCriterion,
    /// The smallest passing N found (the aOCP's for a shaped motion).
    pub intervals: usize,
    /// Duration of that motion, s.
    pub travel_time: f64,
    /// The passing motion at N.
    pub result: BandResult,
    /// N − 1's judgement (`None` if N is the bracket's floor, 3).
    pub below: Option<BandResult>,
    /// Every N tried, in order, with whether it passed.
    pub evaluations: Vec<(usize, bool)>,
    /// Wall-clock time of the search, s.
    pub seconds: f64,
}

/// The shortest travel time at which `method`'s motion of `task` meets
/// `criterion`, by bisection on N from the bracket [`lower`, `upper`]
/// (intervals; `upper` must pass, `lower` is expected to fail, see
/// [`super::minimum_travel_time`]). Shapers are applied in `space`;
/// executions use the default [`SimulationOptions`].
///
/// Errors: a bad bracket or criterion, or no passing motion at `upper`
/// ([`EvaluationError::NoRobustTravelTime`]).
pub fn minimum_robust_time(
    planner: &Planner,
    task: &Task,
    method: MotionMethod,
    criterion: &BandCriterion,
    space: ShapingSpace,
    lower: usize,
    upper: usize,
) -> crate::Result<MinimumRobustTime> {
    let start = Instant::now();
    let h = planner.settings().step;
    criterion.ratios()?;
    let simulation = SimulationOptions::default();
    let eval = |n: usize| -> crate::Result<Result<BandResult, BandResult>> {
        let grid = TimeGrid::from_intervals(n, h)?;
        let r = judge_method(planner, task, method, grid, space, criterion, &simulation)?;
        Ok(if r.passes(criterion) { Ok(r) } else { Err(r) })
    };
    let b = bisect(lower, upper, eval)?;
    let (intervals, result) = match b.best {
        Ok(best) => best,
        Err(failed) => {
            return Err(EvaluationError::NoRobustTravelTime {
                task: task.name.clone(),
                method: method.to_string(),
                intervals: upper,
                travel_time: failed.planned.duration,
                worst_percent: failed.worst_percent,
                max_percent: criterion.max_percent,
                reason: failed
                    .planned
                    .infeasible
                    .unwrap_or_else(|| "executable".into()),
            }
            .into());
        }
    };
    Ok(MinimumRobustTime {
        method,
        criterion: *criterion,
        intervals,
        travel_time: result.planned.duration,
        result,
        below: b.below,
        evaluations: b.evaluations,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// [`minimum_robust_time`] for each of `methods`, the searches side by side
/// (on rayon's pool with the `parallel` feature: with a re-entrant backend,
/// [`crate::ocp::SolverBackend::Riccati`], they run at the same time; Ipopt's
/// solves take its process-wide lock in turn). One result per method, in
/// the order of `methods`, each equal to what [`minimum_robust_time`] gives
/// alone (every search is a bisection of its own).
pub fn minimum_robust_times(
    planner: &Planner,
    task: &Task,
    methods: &[MotionMethod],
    criterion: &BandCriterion,
    space: ShapingSpace,
    lower: usize,
    upper: usize,
) -> Vec<crate::Result<MinimumRobustTime>> {
    super::par::jobs(methods)
        .map(|&m| minimum_robust_time(planner, task, m, criterion, space, lower, upper))
        .collect()
}

/// V_ref of the percentages: the residual (rad·s) the aOCP of `task` on
/// `grid` (the task's shortest travel time) leaves on the nominal beam.
///
/// Errors: that aOCP is infeasible ([`EvaluationError::ReferenceFailed`]).
pub fn aocp_reference(planner: &Planner, task: &Task, grid: TimeGrid) -> crate::Result<f64> {
    let p = Planner::new(
        planner.chain().clone(),
        planner.settings().clone().with_robust(None),
    )?;
    match try_plan(
        &p,
        task,
        PlanModel::RigidArm,
        grid,
        &SimulationOptions::default(),
    )? {
        Feasibility::Feasible(planned) => Ok(planned.execution.residual.integral_abs),
        Feasibility::Infeasible(reason) => Err(EvaluationError::ReferenceFailed {
            task: task.name.clone(),
            travel_time: grid.travel_time(),
            reason: Box::new(reason),
        }
        .into()),
    }
}

/// Insensitivity curves of several methods, each at its own travel time.
#[derive(Debug, Clone)]
pub struct MethodCurves {
    /// One curve per method that gave a motion, labelled with the method
    /// (and `!` if that motion breaks a limit).
    pub curves: Insensitivity,
    /// The methods without a motion, with the reason.
    pub missing: Vec<(String, String)>,
}

/// The insensitivity curves ([`insensitivity`]) of `task` planned by each
/// (method, grid) of `methods` (shapers applied in `space`), over `ratios`,
/// relative to `reference` (rad·s).
pub fn method_insensitivity(
    planner: &Planner,
    task: &Task,
    methods: &[(MotionMethod, TimeGrid)],
    ratios: &[f64],
    reference: f64,
    space: ShapingSpace,
    simulation: &SimulationOptions,
) -> crate::Result<MethodCurves> {
    let planned: Vec<MethodMotion> = super::par::jobs(methods)
        .map(|&(m, g)| plan_method(planner, task, m, g, space, simulation))
        .collect::<crate::Result<_>>()?;
    let mut motions = Vec::new();
    let mut missing = Vec::new();
    for p in planned {
        let label = p.method.to_string();
        match p.motion {
            Some(m) => {
                let mark = if p.infeasible.is_some() { " !" } else { "" };
                motions.push((format!("{label}{mark}"), m));
            }
            None => missing.push((
                format!("{label} at {:.2} s", p.duration),
                p.infeasible.unwrap_or_default(),
            )),
        }
    }
    let curves = insensitivity(planner, &motions, ratios, reference, simulation)?;
    Ok(MethodCurves { curves, missing })
}
