//! Travel-time sweep: OCP, aOCP and shaped aOCP over a grid of t_f, with
//! residual vibration on several plants.

use super::outcome::{Executable, Feasibility, execute_all, plants, try_plan};
use super::{EvaluationError, Mismatch, Progress, ShapingSpace, design_frequency, shape_plan};
use crate::execution::{Motion, SimulationOptions};
use crate::ocp::{PlanModel, Planner, SolverBackend, Task, TimeGrid};
use crate::shaping::{CartesianOptions, ShaperKind};
#[cfg(feature = "parallel")]
use rayon::prelude::*;
use std::fmt::Write as _;
use std::time::Instant;

/// What [`sweep`] evaluates.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOptions {
    /// Travel times, s (each a whole number ≥ 3 of h, [`TimeGrid::new`]; see
    /// [`travel_time_grid`]).
    pub travel_times: Vec<f64>,
    /// Plants to execute on.
    pub mismatches: Vec<Mismatch>,
    /// Shapers applied to the aOCP at each t_f (default ZV, ZVD, EI).
    pub shapers: Vec<ShaperKind>,
    /// Where they are applied.
    pub space: ShapingSpace,
    /// Differential-IK tuning of Cartesian shaping.
    pub cartesian: CartesianOptions,
    /// Simulation step and settle time.
    pub simulation: SimulationOptions,
    /// Worker threads (0: rayon's default, one per core; 1 without the
    /// `parallel` feature).
    pub threads: usize,
    /// Told of each finished travel time (default silent).
    pub progress: Progress,
}

impl SweepOptions {
    /// ZV, ZVD and EI in `space` over `travel_times`, on the nominal plant and
    /// ω_n ±10 % and a 10 ms velocity lag.
    pub fn new(travel_times: Vec<f64>, space: ShapingSpace) -> Self {
        Self {
            travel_times,
            mismatches: vec![
                Mismatch::Nominal,
                Mismatch::NaturalFrequency(0.9),
                Mismatch::NaturalFrequency(1.1),
                Mismatch::VelocityLag(0.01),
            ],
            shapers: vec![ShaperKind::Zv, ShaperKind::Zvd, ShaperKind::Ei],
            space,
            cartesian: CartesianOptions::default(),
            simulation: SimulationOptions::default(),
            threads: 0,
            progress: Progress::silent(),
        }
    }
}

/// Travel times from `from` to `to` (s, inclusive) every `step` s, each
/// snapped to the grid of `h` ([`TimeGrid::snap`]: a whole number ≥ 3 of
/// intervals); duplicates removed.
pub fn travel_time_grid(from: f64, to: f64, step: f64, h: f64) -> crate::Result<Vec<f64>> {
    let ok = |v: f64| v.is_finite() && v > 0.0;
    if !(ok(from) && ok(to) && ok(step) && ok(h) && to >= from) {
        return Err(EvaluationError::InvalidOptions(format!(
            "travel-time grid from {from} to {to} step {step} (h = {h}); need 0 < from ≤ to, step > 0"
        )).into());
    }
    // Counted in f64 first: `as usize` saturates and `+ 1` would overflow.
    let count = ((to - from) / step + 1e-9).floor() + 1.0;
    if count > 10_000.0 {
        return Err(EvaluationError::InvalidOptions(format!(
            "travel-time grid has {count} points; use a coarser step"
        ))
        .into());
    }
    let mut grids: Vec<TimeGrid> = (0..count as usize)
        .map(|i| TimeGrid::snap(from + i as f64 * step, h))
        .collect::<Result<_, _>>()?;
    grids.dedup_by_key(|g| g.intervals());
    Ok(grids.into_iter().map(|g| g.travel_time()).collect())
}

/// One planner at one grid point.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SweepOutcome {
    /// Why it is infeasible, or `None`.
    pub infeasible_reason: Option<String>,
    /// Duration of the motion, s.
    pub duration: f64,
    /// V = ∫|θ − θ*| after the motion, rad·s, per mismatch (NaN: no motion).
    pub residual: Vec<f64>,
    /// Ipopt iterations (0 for shaped motions).
    pub iterations: usize,
    /// Time inside the Ipopt call minus the wait for the process-wide lock, s.
    pub solve_seconds: f64,
    /// Time waiting for the Ipopt lock, s.
    pub lock_wait_seconds: f64,
    /// Wall-clock time of the attempt (build, lock wait, solve, 1 kHz
    /// execution on the planning model), s; also for infeasible attempts.
    pub plan_seconds: f64,
    /// The optimum's objective (NaN: no feasible plan, or a shaped motion).
    pub objective: f64,
    /// The backend that made the plan ([`crate::ocp::SolveStats::backend`]:
    /// Ipopt after a Riccati fallback; `None`: no feasible plan, or a shaped
    /// motion).
    pub backend: Option<SolverBackend>,
}

impl SweepOutcome {
    /// True if the motion passed every check.
    pub fn is_feasible(&self) -> bool {
        self.infeasible_reason.is_none()
    }
    fn failed(duration: f64, reason: String, plants: usize) -> Self {
        Self {
            infeasible_reason: Some(reason),
            duration,
            residual: vec![f64::NAN; plants],
            iterations: 0,
            solve_seconds: 0.0,
            lock_wait_seconds: 0.0,
            plan_seconds: 0.0,
            objective: f64::NAN,
            backend: None,
        }
    }
}

/// All planners at one travel time.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SweepPoint {
    /// t_f, s.
    pub travel_time: f64,
    /// N = t_f / h.
    pub intervals: usize,
    /// The OCP (11).
    pub ocp: SweepOutcome,
    /// The aOCP.
    pub aocp: SweepOutcome,
    /// The aOCP shaped with each of [`Sweep::shapers`] (duration t_f + shaper).
    pub shaped: Vec<SweepOutcome>,
}

/// The result of [`sweep`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Sweep {
    /// Task name.
    pub task: String,
    /// Shaper design frequency ω_lin at R_b(q0), rad/s.
    pub design_frequency: f64,
    /// Plants, in the column order of [`SweepOutcome::residual`].
    pub mismatches: Vec<Mismatch>,
    /// Shapers, in the order of [`SweepPoint::shaped`].
    pub shapers: Vec<ShaperKind>,
    /// Shaping space.
    pub space: ShapingSpace,
    /// One point per travel time, increasing.
    pub points: Vec<SweepPoint>,
    /// Worker threads used.
    pub threads: usize,
    /// Wall-clock time, s.
    pub wall_seconds: f64,
}

fn outcome_of(
    plan: &Feasibility,
    travel_time: f64,
    plants: usize,
    plan_seconds: f64,
) -> SweepOutcome {
    let mut o = match plan {
        Feasibility::Feasible(p) => {
            let (stats, lock) = (&p.optimum.stats, p.optimum.solution.lock_wait_seconds);
            SweepOutcome {
                infeasible_reason: None,
                duration: travel_time,
                residual: Vec::new(),
                iterations: stats.iterations,
                solve_seconds: (stats.timings.solve - lock).max(0.0),
                lock_wait_seconds: lock,
                plan_seconds,
                objective: stats.objective,
                backend: Some(stats.backend),
            }
        }
        Feasibility::Infeasible(reason) => {
            SweepOutcome::failed(travel_time, reason.to_string(), plants)
        }
    };
    o.plan_seconds = plan_seconds;
    o
}

fn timed_plan(
    planner: &Planner,
    task: &Task,
    model: PlanModel,
    grid: TimeGrid,
    options: &SweepOptions,
) -> crate::Result<(Feasibility, f64)> {
    let t = Instant::now();
    let r = try_plan(planner, task, model, grid, &options.simulation)?;
    Ok((r, t.elapsed().as_secs_f64()))
}

fn point(
    planner: &Planner,
    task: &Task,
    grid: TimeGrid,
    omega: f64,
    plants: &[crate::execution::Plant],
    options: &SweepOptions,
) -> crate::Result<SweepPoint> {
    let travel_time = grid.travel_time();
    let np = plants.len();
    let (ocp, t_ocp) = timed_plan(planner, task, PlanModel::Beam, grid, options)?;
    let (aocp, t_aocp) = timed_plan(planner, task, PlanModel::RigidArm, grid, options)?;
    let mut ocp_out = outcome_of(&ocp, travel_time, np, t_ocp);
    let mut aocp_out = outcome_of(&aocp, travel_time, np, t_aocp);
    let mut shaped_out = Vec::with_capacity(options.shapers.len());
    let mut shaped_motions: Vec<Option<Motion>> = Vec::with_capacity(options.shapers.len());
    for &kind in &options.shapers {
        match aocp.planned() {
            Some(p) => {
                let s = shape_plan(
                    planner,
                    &p.execution.trajectory,
                    kind,
                    omega,
                    options.space,
                    &options.cartesian,
                )?;
                shaped_motions.push(Some(Motion::from_trajectory(&s.trajectory)?));
                shaped_out.push(SweepOutcome {
                    infeasible_reason: s.infeasible_reason.clone(),
                    duration: s.duration,
                    residual: Vec::new(),
                    iterations: 0,
                    solve_seconds: 0.0,
                    lock_wait_seconds: 0.0,
                    plan_seconds: 0.0,
                    objective: f64::NAN,
                    backend: None,
                });
            }
            None => {
                shaped_motions.push(None);
                shaped_out.push(SweepOutcome::failed(
                    travel_time,
                    "the aOCP at this t_f is infeasible".into(),
                    np,
                ));
            }
        }
    }
    let mut rows = vec![Executable::of(&ocp), Executable::of(&aocp)];
    rows.extend(shaped_motions.iter().map(|m| match m {
        Some(m) => Executable::Motion(m),
        None => Executable::Nothing,
    }));
    let exec = execute_all(
        &rows,
        plants,
        &options.mismatches,
        &planner.settings().limits,
        &options.simulation,
    )?;
    let residuals: Vec<Vec<f64>> = exec
        .iter()
        .map(|row| {
            row.iter()
                .map(|x| x.as_ref().map_or(f64::NAN, |x| x.residual.integral_abs))
                .collect()
        })
        .collect();
    let mut it = residuals.into_iter();
    ocp_out.residual = it.next().expect("OCP row");
    aocp_out.residual = it.next().expect("aOCP row");
    for (s, r) in shaped_out.iter_mut().zip(it) {
        s.residual = r;
    }
    Ok(SweepPoint {
        travel_time,
        intervals: grid.intervals(),
        ocp: ocp_out,
        aocp: aocp_out,
        shaped: shaped_out,
    })
}

/// Solve the OCP and the aOCP of `task` at every travel time of `options`,
/// shape each feasible aOCP with every shaper, and execute every motion on
/// every plant. Grid points run in parallel on `options.threads` threads;
/// Ipopt's process-wide lock serialises the solves themselves (their
/// callbacks included), so only the rest — building, the 1 kHz evaluation
/// of each plan, shaping and the simulations — overlaps.
pub fn sweep(planner: &Planner, task: &Task, options: &SweepOptions) -> crate::Result<Sweep> {
    let start = Instant::now();
    if options.travel_times.is_empty() || options.mismatches.is_empty() {
        return Err(EvaluationError::InvalidOptions(
            "a sweep needs at least one travel time and one plant".into(),
        )
        .into());
    }
    let h = planner.settings().step;
    let grids: Vec<TimeGrid> = options
        .travel_times
        .iter()
        .map(|&t| TimeGrid::new(t, h))
        .collect::<Result<_, _>>()?;
    let omega = design_frequency(planner, &task.q0)?;
    let plants = plants(&planner.setup_model()?, &options.mismatches)?;
    options.progress.expect(grids.len());
    let (points, threads) = super::par::with_threads(options.threads, || {
        super::par::jobs(&grids)
            .map(|&g| {
                let p = point(planner, task, g, omega, &plants, options);
                options.progress.finished_one();
                p
            })
            .collect::<Result<Vec<SweepPoint>, _>>()
    })?;
    let mut points = points?;
    points.sort_by(|a, b| a.travel_time.total_cmp(&b.travel_time));
    Ok(Sweep {
        task: task.name.clone(),
        design_frequency: omega,
        mismatches: options.mismatches.clone(),
        shapers: options.shapers.clone(),
        space: options.space,
        points,
        threads,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}

fn fmt_v(v: f64, feasible: bool) -> String {
    if !v.is_finite() {
        "—".into()
    } else {
        format!("{v:.2e}{}", if feasible { "" } else { "!" })
    }
}

impl Sweep {
    /// Shortest feasible grid travel time of the OCP (`PlanModel::Beam`) or
    /// the aOCP, s.
    pub fn shortest_feasible(&self, model: PlanModel) -> Option<f64> {
        self.points
            .iter()
            .find(|p| match model {
                PlanModel::Beam => p.ocp.is_feasible(),
                PlanModel::RigidArm => p.aocp.is_feasible(),
            })
            .map(|p| p.travel_time)
    }

    /// Sum over the feasible solves made by Ipopt of the time inside Ipopt
    /// with its lock held, s: 0 when the Riccati backend made every plan (it
    /// takes no lock). Infeasible attempts do not return their timings; see
    /// [`Sweep::plan_seconds`].
    pub fn locked_seconds(&self) -> f64 {
        self.points
            .iter()
            .flat_map(|p| [&p.ocp, &p.aocp])
            .filter(|o| o.backend == Some(SolverBackend::Ipopt))
            .map(|o| o.solve_seconds)
            .sum()
    }

    /// Sum of the wall-clock times of every planning attempt, feasible
    /// or not, s. On one thread this is the serial part that the lock keeps
    /// serial (up to the few ms of building and 1 kHz evaluation per plan);
    /// on several threads it also counts the waits for the lock.
    pub fn plan_seconds(&self) -> f64 {
        self.points
            .iter()
            .map(|p| p.ocp.plan_seconds + p.aocp.plan_seconds)
            .sum()
    }

    /// True if both sweeps have the same grid and bit-identical residuals
    /// (NaN included), e.g. a one-thread and a parallel run.
    pub fn same_results(&self, other: &Sweep) -> bool {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let outcomes = |p: &SweepPoint| {
            let mut v = vec![bits(&p.ocp.residual), bits(&p.aocp.residual)];
            v.extend(p.shaped.iter().map(|s| bits(&s.residual)));
            v
        };
        self.points.len() == other.points.len()
            && self
                .points
                .iter()
                .zip(&other.points)
                .all(|(a, b)| a.intervals == b.intervals && outcomes(a) == outcomes(b))
    }

    /// The sweep as text: one block per plant, one row per travel time, the
    /// residual vibration V [rad·s] of each planner (`!`: infeasible but
    /// simulated; `—`: no motion); shaped columns give their duration.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}: sweep over {} travel times; shapers at ω_lin = {:.3} rad/s in {} space",
            self.task,
            self.points.len(),
            self.design_frequency,
            self.space
        );
        for (m, mis) in self.mismatches.iter().enumerate() {
            let _ = writeln!(
                s,
                "\nplant: {mis}   V = ∫|θ − θ*| over the settle time [rad·s]"
            );
            let _ = write!(
                s,
                "{:>7} {:>4} {:>10} {:>10}",
                "t_f [s]", "N", "OCP", "aOCP"
            );
            for k in &self.shapers {
                let _ = write!(s, " {:>8} {:>10}", format!("t_{k} [s]"), k.to_string());
            }
            s.push('\n');
            for p in &self.points {
                let _ = write!(
                    s,
                    "{:>7.3} {:>4} {:>10} {:>10}",
                    p.travel_time,
                    p.intervals,
                    fmt_v(p.ocp.residual[m], p.ocp.is_feasible()),
                    fmt_v(p.aocp.residual[m], p.aocp.is_feasible()),
                );
                for o in &p.shaped {
                    let _ = write!(
                        s,
                        " {:>8.3} {:>10}",
                        o.duration,
                        fmt_v(o.residual[m], o.is_feasible())
                    );
                }
                s.push('\n');
            }
        }
        s
    }
}
