//! `sweep`: travel-time sweep for one task: OCP, aOCP and ZV/ZVD/EI shaping
//! of the aOCP over a grid of t_f, residual vibration on the nominal plant
//! and under mismatch, the shortest feasible t_f (bisection on N), timings
//! and the parallel speed-up; writes the trade-off SVG.
//!
//! The speed-up is measured by running the same sweep once on one thread and
//! once on `--threads` (default: one per core); `--no-speedup` skips the
//! one-thread run.

use crate::args::{HessianArg, MismatchArg, SolverFlags, SpaceArg, TaskArg};
use crate::error::CliResult;
use crate::progress;
use beam_handling::evaluation::{
    ShapingSpace, Sweep, SweepOptions, SweepPoint, minimum_travel_times, model_name, plot_tradeoff,
    sweep, travel_time_grid,
};
use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner, SolverBackend};
use clap::Args;
use std::path::PathBuf;

/// Options of `sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// The paper's task.
    #[arg(long, value_enum, ignore_case = true, default_value_t = TaskArg::T1)]
    task: TaskArg,
    /// First travel time of the grid, s [default: t_f1 − 0.14 s].
    #[arg(long, value_name = "S")]
    from: Option<f64>,
    /// Last travel time of the grid, s [default: t_f3 + 0.14 s].
    #[arg(long, value_name = "S")]
    to: Option<f64>,
    /// Grid step, s.
    #[arg(long, value_name = "S", default_value_t = 0.02)]
    step: f64,
    /// Plants to execute the motions on [default: the sweep's own choice].
    #[arg(long, value_enum)]
    mismatch: Option<MismatchArg>,
    /// Velocity-loop time constants of the lag plants, ms [default: 10].
    #[arg(long, value_name = "MS,...", value_delimiter = ',')]
    lag_ms: Vec<f64>,
    /// Where the shapers are applied [default: the paper's choice for the task].
    #[arg(long, value_enum)]
    space: Option<SpaceArg>,
    /// Hessian of the Lagrangian.
    #[arg(long, value_enum, default_value_t = HessianArg::Exact)]
    hessian: HessianArg,
    #[command(flatten)]
    solver: SolverFlags,
    /// Worker threads (0: one per core).
    #[arg(long, value_name = "N", default_value_t = 0)]
    threads: usize,
    /// Skip the one-thread run that measures the parallel speed-up.
    #[arg(long)]
    no_speedup: bool,
    /// Write the trade-off SVG here.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// How many of the sweep's feasible plans the backend made (Ipopt's count
/// includes the Riccati backend's fallbacks).
fn plans_by(s: &Sweep, backend: SolverBackend) -> usize {
    s.points
        .iter()
        .flat_map(|p| [&p.ocp, &p.aocp])
        .filter(|o| o.backend == Some(backend))
        .count()
}

/// The grid bracket for bisection: the largest infeasible N below the first
/// feasible one, or a guess if the grid has none.
fn bracket(s: &Sweep, model: PlanModel) -> Option<(usize, usize)> {
    let feasible = |p: &SweepPoint| match model {
        PlanModel::Beam => p.ocp.is_feasible(),
        PlanModel::RigidArm => p.aocp.is_feasible(),
    };
    let first = s.points.iter().position(feasible)?;
    let upper = s.points[first].intervals;
    let lower = if first > 0 {
        s.points[first - 1].intervals
    } else {
        (upper * 3 / 4).max(3)
    };
    (lower < upper).then_some((lower, upper))
}

/// Run `sweep`.
pub fn run(a: &SweepArgs) -> CliResult {
    let settings = a
        .solver
        .apply(OcpSettings::default().with_hessian(a.hessian.into()));
    let planner = Planner::panda(settings)?;
    let paper = PaperTask::from(a.task);
    let [t1, _, t3] = paper.travel_times();
    let from = a.from.unwrap_or((t1 - 0.14).max(0.05));
    let to = a.to.unwrap_or(t3 + 0.14);
    let h = planner.settings().step;
    let task = paper.task(t1);
    let grid = travel_time_grid(from, to, a.step, h)?;
    let space = a
        .space
        .map_or(ShapingSpace::paper_choice(paper), ShapingSpace::from);
    let mut options = SweepOptions::new(grid, space);
    if let Some(m) = a.mismatch {
        options.mismatches = m.plants(&a.lag_ms, &[0.01])?;
    }
    options.threads = a.threads;
    let (observer, bar) = progress::bar(&format!("sweep {}", task.name));
    options.progress = observer;
    let parallel = sweep(&planner, &task, &options);
    bar.finish_and_clear();
    let parallel = parallel?;
    print!("{}", parallel.table());
    println!("\n(! infeasible but simulated; — no motion)");
    // Which backend made the feasible plans (Ipopt after a Riccati fallback).
    println!(
        "solver {}: feasible plans by riccati {}, by ipopt {}",
        planner.settings().solver,
        plans_by(&parallel, SolverBackend::Riccati),
        plans_by(&parallel, SolverBackend::Ipopt)
    );

    println!("\nshortest feasible t_f (bisection on N, h = {h} s):");
    // Both models' bisections run side by side (in parallel on the Riccati
    // backend); their lines are printed in order.
    // One bracket per model (None: nothing to search), decided once. The
    // bisections run side by side (in parallel on the Riccati backend) and
    // their results come back in the order of the searches.
    let brackets: Vec<_> = [PlanModel::Beam, PlanModel::RigidArm]
        .into_iter()
        .map(|m| (m, bracket(&parallel, m)))
        .collect();
    let searches: Vec<_> = brackets
        .iter()
        .filter_map(|&(m, b)| b.map(|(lo, hi)| (m, lo, hi)))
        .collect();
    let spin = progress::spinner(format!(
        "shortest feasible t_f: bisection on N for {}",
        searches
            .iter()
            .map(|&(m, lo, hi)| format!("the {} in [{lo}, {hi}]", model_name(m)))
            .collect::<Vec<_>>()
            .join(" and ")
    ));
    let mut found = minimum_travel_times(&planner, &task, &searches).into_iter();
    spin.finish_and_clear();
    for (model, bracket) in brackets {
        let Some(m) = bracket.and_then(|_| found.next()) else {
            println!(
                "  {:<4}: no feasible point on the grid (or at its first point only with N = 3); widen --from/--to",
                model_name(model)
            );
            continue;
        };
        let m = m?;
        println!(
            "  {:<4}: t_f = {:.2} s (N = {}; N − 1 {}), {} solves in {:.2} s: {:?}",
            model_name(model),
            m.travel_time,
            m.intervals,
            if m.infeasible_below.is_some() {
                "infeasible"
            } else {
                "not tried: N = 3"
            },
            m.evaluations.len(),
            m.seconds,
            m.evaluations
        );
    }

    println!(
        "\ntimings: {} grid points × (OCP + aOCP + {} shapers) on {} plants",
        parallel.points.len(),
        parallel.shapers.len(),
        parallel.mismatches.len()
    );
    // Ipopt's process-wide lock serialises its solves; the Riccati backend
    // takes none, so the lock's figures are printed only when Ipopt made plans.
    let lock_note = |s: &Sweep| {
        if plans_by(s, SolverBackend::Ipopt) > 0 {
            format!(
                "; Ipopt with the lock held (feasible solves only) {:.2} s",
                s.locked_seconds()
            )
        } else {
            "; no lock (every plan by the Riccati backend)".to_string()
        }
    };
    println!(
        "  {} threads: wall {:.2} s; Σ Planner::plan {:.2} s (incl. any lock waits){}",
        parallel.threads,
        parallel.wall_seconds,
        parallel.plan_seconds(),
        lock_note(&parallel)
    );
    if !a.no_speedup && parallel.threads > 1 {
        let (observer, bar) = progress::bar(&format!("sweep {} on 1 thread", task.name));
        let serial = sweep(
            &planner,
            &task,
            &SweepOptions {
                threads: 1,
                progress: observer,
                ..options.clone()
            },
        );
        bar.finish_and_clear();
        let serial = serial?;
        // On one thread Σ Planner::plan is what the lock keeps serial when
        // Ipopt made the plans; without a lock nothing is.
        let locked = plans_by(&serial, SolverBackend::Ipopt) > 0;
        let serial_part = if locked { serial.plan_seconds() } else { 0.0 };
        println!(
            "  1 thread : wall {:.2} s; Σ Planner::plan {:.2} s ({:.0} % of the wall time){}",
            serial.wall_seconds,
            serial.plan_seconds(),
            100.0 * serial.plan_seconds() / serial.wall_seconds,
            lock_note(&serial)
        );
        let bound = serial.wall_seconds
            / serial_part
                .max(serial.wall_seconds / parallel.threads as f64)
                .max(1e-9);
        println!(
            "  parallel speed-up {:.2}× on {} threads (Amdahl bound {}: {:.2}×); \
             results bit-identical: {}",
            serial.wall_seconds / parallel.wall_seconds,
            parallel.threads,
            if locked {
                "with the lock"
            } else {
                "without a lock"
            },
            bound,
            serial.same_results(&parallel)
        );
    }
    if let Some(dir) = &a.out {
        crate::error::create_out_dir(dir)?;
        let file = dir.join(format!(
            "{}_tradeoff.svg",
            parallel.task.to_ascii_lowercase()
        ));
        plot_tradeoff(&file, &parallel)?;
        println!("wrote {}", file.display());
    }
    Ok(())
}
