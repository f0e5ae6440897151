//! The paper's Table II in simulation: aOCP at t_f1, the OCP at t_f1..t_f3 and
//! ZV input shaping of the aOCP (and, with [`CompareOptions::robust`], the
//! robust OCP at every OCP travel time), each executed on the planning model
//! and on mismatched plants; residual vibration as a percentage of the aOCP's.

use super::outcome::{Executable, Feasibility, Infeasibility, execute_all, plants, try_plan};
use super::{
    EvaluationError, Mismatch, Progress, ShapedMotion, ShapingSpace, design_frequency, shape_plan,
};
use crate::execution::{Execution, JointTrajectory, Motion, SimulationOptions};
use crate::ocp::{PaperTask, PlanModel, Planner, RobustSettings, Task, TimeGrid};
use crate::shaping::{CartesianOptions, Shaper, ShaperKind};
#[cfg(feature = "parallel")]
use rayon::prelude::*;
use std::fmt::Write as _;
use std::sync::Arc;
use std::time::Instant;

/// What [`compare`] evaluates.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareOptions {
    /// OCP travel times t_f1 < t_f2 < …, s (each a whole number ≥ 3 of h,
    /// [`TimeGrid::new`]); the aOCP and the shaped aOCP use the first. Empty:
    /// the task's own [`Task::travel_time`].
    pub travel_times: Vec<f64>,
    /// Plants to execute on; ratios are taken per plant.
    pub mismatches: Vec<Mismatch>,
    /// Shaper family (default ZV, as in the paper).
    pub shaper: ShaperKind,
    /// Spaces to shape in (default both).
    pub spaces: Vec<ShapingSpace>,
    /// The space the paper used for this task (marked in the table).
    pub paper_space: Option<ShapingSpace>,
    /// Also solve the OCP at the shaped motion's duration (snapped to the grid
    /// of h, [`TimeGrid::snap`]), so
    /// that the OCP and the shaper are compared at equal travel time.
    pub ocp_at_shaper_duration: bool,
    /// Differential-IK tuning and tracking bounds of Cartesian shaping.
    pub cartesian: CartesianOptions,
    /// Simulation step and settle time (V is ∫|θ − θ*| over the settle time).
    pub simulation: SimulationOptions,
    /// Told of each finished solve, each shaped motion and the simulations
    /// (default silent).
    pub progress: Progress,
    /// Also solve the robust OCP with these settings at every OCP travel
    /// time (rows after the OCP's; default `None`: no robust rows).
    pub robust: Option<RobustSettings>,
}

impl CompareOptions {
    /// The paper's setting for `task`: its three travel times, all
    /// mismatches with the default lags, ZV in both spaces (the paper's choice
    /// marked), and the OCP at the shaper's duration too.
    pub fn paper(task: PaperTask) -> Self {
        Self {
            travel_times: task.travel_times().to_vec(),
            mismatches: Mismatch::standard(&super::DEFAULT_LAGS),
            shaper: ShaperKind::Zv,
            spaces: vec![ShapingSpace::Cartesian, ShapingSpace::Joint],
            paper_space: Some(ShapingSpace::paper_choice(task)),
            ocp_at_shaper_duration: true,
            cartesian: CartesianOptions::default(),
            simulation: SimulationOptions::default(),
            progress: Progress::silent(),
            robust: None,
        }
    }
}

/// Which planner produced an entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum EntryKind {
    /// The rigid-arm plan (the reference, 100 %).
    Aocp,
    /// The OCP (11).
    Ocp,
    /// The robust OCP ([`CompareOptions::robust`]).
    Robust,
    /// The aOCP shaped with a shaper.
    Shaped {
        /// Shaper family.
        kind: ShaperKind,
        /// Where it was applied.
        space: ShapingSpace,
    },
}

/// One row of the comparison.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Entry {
    /// e.g. "OCP (11)", "ZV IS (Cartesian)".
    pub label: String,
    /// Which planner.
    pub kind: EntryKind,
    /// Duration of the motion, s.
    pub travel_time: f64,
    /// Why the motion is not executable, or `None`. An infeasible OCP has no
    /// motion (NaN residuals); an infeasible shaped trajectory is still
    /// simulated, to show what it would do.
    pub infeasible_reason: Option<String>,
    /// The planner's typed reason, for OCP entries that are infeasible.
    pub infeasibility: Option<Infeasibility>,
    /// True for the shaping space the paper used for this task.
    pub paper_choice: bool,
    /// Residual vibration V = ∫|θ − θ*| over the settle time after the motion,
    /// rad·s, one per mismatch of [`Comparison::mismatches`] (NaN: no motion).
    pub residual: Vec<f64>,
    /// Ipopt iterations (0 for shaped entries).
    pub iterations: usize,
    /// Largest distance of the beam-frame origin from the aOCP's path, m
    /// (shaped entries).
    pub path_deviation: Option<f64>,
    #[serde(skip)]
    /// The 1 kHz joint trajectory.
    pub trajectory: Option<JointTrajectory>,
    #[serde(skip)]
    /// The execution on the nominal plant (for θ(t) plots), if it was among
    /// the mismatches; for planned entries, the very execution that decided
    /// their feasibility.
    pub nominal: Option<Arc<Execution>>,
}

impl Entry {
    /// True if the motion passed every check.
    pub fn is_feasible(&self) -> bool {
        self.infeasible_reason.is_none()
    }
}

/// Wall-clock time of a comparison, s.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct CompareTimings {
    /// Planning (parallel solves; Ipopt itself is serialised).
    pub plan: f64,
    /// Shaping.
    pub shape: f64,
    /// Simulations on every plant (parallel).
    pub simulate: f64,
    /// Everything.
    pub total: f64,
}

/// The result of [`compare`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct Comparison {
    /// Task name.
    pub task: String,
    /// Shaper design frequency ω_lin at R_b(q0), rad/s.
    pub design_frequency: f64,
    /// Design damping ratio ζ.
    pub design_damping: f64,
    /// The plants, in column order of [`Entry::residual`].
    pub mismatches: Vec<Mismatch>,
    /// Entries; the first is the aOCP.
    pub entries: Vec<Entry>,
    /// Timings.
    pub timings: CompareTimings,
}

/// The OCP travel-time grids: the options' override, else the task's t_f.
fn grids(task: &Task, options: &CompareOptions, h: f64) -> crate::Result<Vec<TimeGrid>> {
    if options.mismatches.is_empty() {
        return Err(EvaluationError::InvalidOptions(
            "no plants given; pass at least Mismatch::Nominal".into(),
        )
        .into());
    }
    if options.travel_times.is_empty() {
        return Ok(vec![TimeGrid::new(task.travel_time, h)?]);
    }
    Ok(options
        .travel_times
        .iter()
        .map(|&t| TimeGrid::new(t, h))
        .collect::<Result<_, _>>()?)
}

/// Run the comparison for `task` at its travel time, or at
/// [`CompareOptions::travel_times`] if given.
///
/// The aOCP at t_f1 must be feasible (it is the reference and the shapers'
/// input); an infeasible OCP is reported in its entry. Solves run in
/// parallel but Ipopt holds a process-wide lock, so they effectively take
/// turns; the simulations run in parallel, each motion once per plant (a
/// plan's nominal execution is reused).
pub fn compare(
    planner: &Planner,
    task: &Task,
    options: &CompareOptions,
) -> crate::Result<Comparison> {
    let start = Instant::now();
    let h = planner.settings().step;
    let mut grids = grids(task, options, h)?;
    let zeta = planner.settings().beam.zeta;
    let omega = design_frequency(planner, &task.q0)?;
    let g1 = grids[0];
    let t1 = g1.travel_time();

    // Every solve up front: aOCP at t_f1, OCP at each t_f (and at the shaped duration).
    let snapped = Shaper::design(options.shaper, omega, zeta)?.snap(options.simulation.dt)?;
    let shaped_grid = TimeGrid::snap(t1 + snapped.shaper.duration(), h)?;
    if options.ocp_at_shaper_duration
        && !options.spaces.is_empty()
        && grids
            .iter()
            .all(|g| g.intervals() != shaped_grid.intervals())
    {
        grids.push(shaped_grid);
    }
    // The robust rows' planner: these settings with the robust band.
    let robust_planner = options
        .robust
        .map(|r| {
            Planner::new(
                planner.chain().clone(),
                planner.settings().clone().with_robust(Some(r)),
            )
        })
        .transpose()?;
    let robust_grids: &[TimeGrid] = if robust_planner.is_some() {
        &grids
    } else {
        &[]
    };
    let jobs: Vec<(PlanModel, TimeGrid, bool)> = std::iter::once((PlanModel::RigidArm, g1, false))
        .chain(grids.iter().map(|&g| (PlanModel::Beam, g, false)))
        .chain(robust_grids.iter().map(|&g| (PlanModel::Beam, g, true)))
        .collect();
    let progress = &options.progress;
    // Solves, shaped motions, and the simulations as one job.
    progress.expect(jobs.len() + options.spaces.len() + 1);
    let solved: Vec<crate::Result<Feasibility>> = super::par::jobs(&jobs)
        .map(|&(model, g, robust)| {
            let p = match (&robust_planner, robust) {
                (Some(r), true) => r,
                _ => planner,
            };
            let r = try_plan(p, task, model, g, &options.simulation);
            progress.finished_one();
            r
        })
        .collect();
    let mut solved = solved.into_iter();
    let aocp = match solved.next().expect("the aOCP job is first")? {
        Feasibility::Feasible(p) => p,
        Feasibility::Infeasible(reason) => {
            return Err(EvaluationError::ReferenceFailed {
                task: task.name.clone(),
                travel_time: t1,
                reason: Box::new(reason),
            }
            .into());
        }
    };
    let ocps: Vec<Feasibility> = solved.collect::<Result<_, _>>()?;
    let t_plan = start.elapsed().as_secs_f64();

    let t_shape0 = Instant::now();
    let shaped: Vec<ShapedMotion> = super::par::jobs(&options.spaces)
        .map(|&space| {
            let s = shape_plan(
                planner,
                &aocp.execution.trajectory,
                options.shaper,
                omega,
                space,
                &options.cartesian,
            );
            progress.finished_one();
            s
        })
        .collect::<Result<_, _>>()?;
    let t_shape = t_shape0.elapsed().as_secs_f64();

    // Rows in entry order: aOCP, OCPs, shaped.
    let shaped_motions: Vec<Motion> = shaped
        .iter()
        .map(|s| Motion::from_trajectory(&s.trajectory))
        .collect::<Result<_, _>>()?;
    let mut rows: Vec<Executable<'_>> = vec![Executable::Planned(&aocp)];
    rows.extend(ocps.iter().map(Executable::of));
    rows.extend(shaped_motions.iter().map(Executable::Motion));
    let t_sim0 = Instant::now();
    let plants = plants(&planner.setup_model()?, &options.mismatches)?;
    let executions = execute_all(
        &rows,
        &plants,
        &options.mismatches,
        &planner.settings().limits,
        &options.simulation,
    )?;
    progress.finished_one();
    let t_sim = t_sim0.elapsed().as_secs_f64();
    let nominal_col = options
        .mismatches
        .iter()
        .position(|m| *m == Mismatch::Nominal);

    let mut entries = Vec::with_capacity(rows.len());
    let mut exec = executions.into_iter();
    let take = |e: Vec<Option<Arc<Execution>>>| -> (Vec<f64>, Option<Arc<Execution>>) {
        let residual = e
            .iter()
            .map(|x| x.as_ref().map_or(f64::NAN, |x| x.residual.integral_abs))
            .collect();
        let nominal = nominal_col.and_then(|c| e.into_iter().nth(c).flatten());
        (residual, nominal)
    };
    let (residual, nominal) = take(exec.next().expect("aOCP executions"));
    entries.push(Entry {
        label: "aOCP".into(),
        kind: EntryKind::Aocp,
        travel_time: t1,
        infeasible_reason: None,
        infeasibility: None,
        paper_choice: false,
        residual,
        iterations: aocp.optimum.stats.iterations,
        path_deviation: None,
        trajectory: Some(aocp.execution.trajectory.clone()),
        nominal,
    });
    let kinds = std::iter::repeat_n(EntryKind::Ocp, grids.len())
        .chain(std::iter::repeat_n(EntryKind::Robust, robust_grids.len()));
    let all_grids = grids.iter().chain(robust_grids);
    for ((f, g), kind) in ocps.into_iter().zip(all_grids).zip(kinds) {
        let (residual, nominal) = take(exec.next().expect("OCP executions"));
        let (iterations, trajectory, reason) = match f {
            Feasibility::Feasible(p) => (
                p.optimum.stats.iterations,
                Some(p.execution.trajectory.clone()),
                None,
            ),
            Feasibility::Infeasible(reason) => (0, None, Some(reason)),
        };
        entries.push(Entry {
            label: match kind {
                EntryKind::Robust => "robust OCP".into(),
                _ => "OCP (11)".into(),
            },
            kind,
            travel_time: g.travel_time(),
            infeasible_reason: reason.map(|r| r.to_string()),
            infeasibility: reason,
            paper_choice: false,
            residual,
            iterations,
            path_deviation: None,
            trajectory,
            nominal,
        });
    }
    for s in shaped {
        let (residual, nominal) = take(exec.next().expect("shaped executions"));
        entries.push(Entry {
            label: format!("{} IS ({})", s.kind, s.space),
            kind: EntryKind::Shaped {
                kind: s.kind,
                space: s.space,
            },
            travel_time: s.duration,
            infeasible_reason: s.infeasible_reason,
            infeasibility: None,
            paper_choice: options.paper_space == Some(s.space),
            residual,
            iterations: 0,
            path_deviation: Some(s.path_deviation),
            trajectory: Some(s.trajectory),
            nominal,
        });
    }
    Ok(Comparison {
        task: task.name.clone(),
        design_frequency: omega,
        design_damping: zeta,
        mismatches: options.mismatches.clone(),
        entries,
        timings: CompareTimings {
            plan: t_plan,
            shape: t_shape,
            simulate: t_sim,
            total: start.elapsed().as_secs_f64(),
        },
    })
}

/// A ratio in %, with a precision that suits its size.
pub(crate) fn format_percent(v: f64) -> String {
    if !v.is_finite() {
        "—".into()
    } else if v == 0.0 || v.abs() >= 0.1 {
        format!("{v:.2}")
    } else {
        format!("{v:.1e}")
    }
}

impl Comparison {
    /// V(entry, mismatch) / V(aOCP, mismatch) × 100 %.
    pub fn ratio(&self, entry: usize, mismatch: usize) -> f64 {
        100.0 * self.entries[entry].residual[mismatch] / self.entries[0].residual[mismatch]
    }

    /// Short column name of an entry, e.g. "OCP 0.44", "ZV-C 0.61*".
    pub fn short_label(&self, entry: usize) -> String {
        let e = &self.entries[entry];
        let base = match e.kind {
            EntryKind::Aocp => "aOCP".to_string(),
            EntryKind::Ocp => "OCP".to_string(),
            EntryKind::Robust => "rOCP".to_string(),
            EntryKind::Shaped { kind, space } => format!(
                "{kind}-{}",
                match space {
                    ShapingSpace::Joint => "J",
                    ShapingSpace::Cartesian => "C",
                }
            ),
        };
        let mark = if e.paper_choice { "*" } else { "" };
        let bad = if e.is_feasible() { "" } else { "!" };
        format!("{base} {:.3}{mark}{bad}", e.travel_time)
    }

    /// The comparison as text: one line per entry (t_f, feasibility,
    /// path deviation, nominal V), then V/V_aOCP in % with one row per plant
    /// and one column per entry (`*`: the paper's shaping space, `!`:
    /// infeasible).
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}: shaper design at ω_lin = {:.3} rad/s (R_b(q0)), ζ = {}",
            self.task, self.design_frequency, self.design_damping
        );
        let nom = self.mismatches.iter().position(|m| *m == Mismatch::Nominal);
        let _ = writeln!(
            s,
            "{:<22} {:>8} {:>6} {:>9} {:>14} {:>15}",
            "planner", "t_f [s]", "iter", "feasible", "path dev [mm]", "V nom [rad·s]"
        );
        for e in &self.entries {
            let mark = if e.paper_choice { " *" } else { "" };
            let v = nom.map_or(f64::NAN, |c| e.residual[c]);
            let _ = writeln!(
                s,
                "{:<22} {:>8.3} {:>6} {:>9} {:>14} {:>15}",
                format!("{}{mark}", e.label),
                e.travel_time,
                e.iterations,
                if e.is_feasible() { "yes" } else { "NO" },
                e.path_deviation
                    .map_or("—".to_string(), |d| format!("{:.3}", d * 1e3)),
                if v.is_finite() {
                    format!("{v:.3e}")
                } else {
                    "—".into()
                },
            );
        }
        for e in self.entries.iter().filter(|e| !e.is_feasible()) {
            let _ = writeln!(
                s,
                "  infeasible: {} at {:.3} s: {}",
                e.label,
                e.travel_time,
                e.infeasible_reason.as_deref().unwrap_or("")
            );
        }
        let _ = writeln!(s, "\nV/V_aOCP [%] (per plant)");
        let labels: Vec<String> = (0..self.entries.len())
            .map(|i| self.short_label(i))
            .collect();
        let width = labels.iter().map(|l| l.chars().count()).max().unwrap_or(8) + 1;
        let _ = write!(s, "{:<16}", "plant");
        for l in &labels {
            let _ = write!(s, "{l:>width$}");
        }
        s.push('\n');
        for (m, mis) in self.mismatches.iter().enumerate() {
            let _ = write!(s, "{:<16}", mis.to_string());
            for i in 0..self.entries.len() {
                let _ = write!(s, "{:>width$}", format_percent(self.ratio(i, m)));
            }
            s.push('\n');
        }
        s
    }
}
