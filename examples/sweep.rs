//! Travel-time sweep for one task: OCP, aOCP and ZV/ZVD/EI shaping of the aOCP
//! over a grid of t_f, residual vibration on the nominal plant and under
//! mismatch, the shortest feasible t_f (bisection on N), timings and the
//! parallel speed-up; writes the trade-off SVG.
//!
//! ```text
//! cargo run --release --example sweep -- --task T1 [--from 0.30 --to 0.70 --step 0.02] \
//!     [--mismatch omega|all|none|zeta|accel|lag] [--lag-ms 10] [--space joint|cartesian] \
//!     [--hessian exact|limited-memory] [--threads N] [--no-speedup] [--out DIR]
//! ```
//!
//! The speed-up is measured by running the same sweep once on one thread and
//! once on `--threads` (default: one per core); `--no-speedup` skips the
//! one-thread run.

use beam_handling::evaluation::{
    Mismatch, ShapingSpace, Sweep, SweepOptions, minimum_travel_time, model_name, plot_tradeoff,
    sweep, travel_time_grid,
};
use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner};
use beam_handling::solver::ipopt::HessianApproximation as HessianMode;
use std::path::PathBuf;
use std::process::ExitCode;

struct Args {
    task: PaperTask,
    from: f64,
    to: f64,
    step: f64,
    mismatch: String,
    lags: Vec<f64>,
    space: Option<ShapingSpace>,
    hessian: HessianMode,
    threads: usize,
    speedup: bool,
    out: Option<PathBuf>,
}

const USAGE: &str = "sweep --task T1|T2|T3 [--from 0.30 --to 0.70 --step 0.02] \
                     [--mismatch omega|all|none|zeta|accel|lag] [--lag-ms 10] [--space joint|cartesian] \
                     [--hessian exact|limited-memory] [--threads N] [--no-speedup] [--out DIR]";

fn parse() -> Result<Args, Box<dyn std::error::Error>> {
    use lexopt::prelude::*;
    let mut a = Args {
        task: PaperTask::T1,
        from: f64::NAN,
        to: f64::NAN,
        step: 0.02,
        mismatch: "default".into(),
        lags: vec![0.01],
        space: None,
        hessian: HessianMode::Exact,
        threads: 0,
        speedup: true,
        out: None,
    };
    let mut p = lexopt::Parser::from_env();
    while let Some(arg) = p.next()? {
        match arg {
            Long("task") => a.task = PaperTask::parse(&p.value()?.string()?)?,
            Long("from") => a.from = p.value()?.parse()?,
            Long("to") => a.to = p.value()?.parse()?,
            Long("step") => a.step = p.value()?.parse()?,
            Long("mismatch") => a.mismatch = p.value()?.string()?,
            Long("lag-ms") => {
                a.lags = p
                    .value()?
                    .string()?
                    .split(',')
                    .map(|s| s.trim().parse::<f64>().map(|ms| ms * 1e-3))
                    .collect::<Result<_, _>>()
                    .map_err(|e| format!("--lag-ms: {e}; give e.g. 5,10,20"))?;
            }
            Long("space") => a.space = Some(ShapingSpace::parse(&p.value()?.string()?)?),
            Long("hessian") => {
                a.hessian = beam_handling::ocp::parse_hessian(&p.value()?.string()?)?
            }
            Long("threads") => a.threads = p.value()?.parse()?,
            Long("no-speedup") => a.speedup = false,
            Long("out") => a.out = Some(p.value()?.into()),
            Long("help") | Short('h') => {
                println!("{USAGE}");
                std::process::exit(0);
            }
            _ => return Err(format!("{}\nusage: {USAGE}", arg.unexpected()).into()),
        }
    }
    let [t1, _, t3] = a.task.travel_times();
    if a.from.is_nan() {
        a.from = (t1 - 0.14).max(0.05);
    }
    if a.to.is_nan() {
        a.to = t3 + 0.14;
    }
    Ok(a)
}

/// The grid bracket for bisection: the largest infeasible N below the first
/// feasible one, or a guess if the grid has none.
fn bracket(s: &Sweep, model: PlanModel) -> Option<(usize, usize)> {
    let feasible = |p: &beam_handling::evaluation::SweepPoint| match model {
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

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let a = parse()?;
    let planner = Planner::panda(OcpSettings::default().with_hessian(a.hessian))?;
    let h = planner.settings().step;
    let task = a.task.task(a.task.travel_times()[0]);
    let grid = travel_time_grid(a.from, a.to, a.step, h)?;
    let space = a.space.unwrap_or(ShapingSpace::paper_choice(a.task));
    let mut options = SweepOptions::new(grid, space);
    if a.mismatch != "default" {
        options.mismatches = Mismatch::group(&a.mismatch, &a.lags)?;
    }
    options.threads = a.threads;
    let parallel = sweep(&planner, &task, &options)?;
    print!("{}", parallel.table());
    println!("\n(! infeasible but simulated; — no motion)");

    println!("\nshortest feasible t_f (bisection on N, h = {h} s):");
    for model in [PlanModel::Beam, PlanModel::RigidArm] {
        match bracket(&parallel, model) {
            None => println!(
                "  {:<4}: no feasible point on the grid (or at its first point only with N = 3); widen --from/--to",
                model_name(model)
            ),
            Some((lo, hi)) => {
                let m = minimum_travel_time(&planner, &task, model, lo, hi)?;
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
        }
    }

    println!(
        "\ntimings: {} grid points × (OCP + aOCP + {} shapers) on {} plants",
        parallel.points.len(),
        parallel.shapers.len(),
        parallel.mismatches.len()
    );
    println!(
        "  {} threads: wall {:.2} s; Σ Planner::plan {:.2} s (incl. lock waits); \
         Ipopt with the lock held (feasible solves only) {:.2} s",
        parallel.threads,
        parallel.wall_seconds,
        parallel.plan_seconds(),
        parallel.locked_seconds()
    );
    if a.speedup && parallel.threads > 1 {
        let serial = sweep(
            &planner,
            &task,
            &SweepOptions {
                threads: 1,
                ..options.clone()
            },
        )?;
        let serial_part = serial.plan_seconds();
        println!(
            "  1 thread : wall {:.2} s; Σ Planner::plan {:.2} s ({:.0} % of the wall time: the \
             part Ipopt's lock keeps serial); Ipopt with the lock held (feasible solves) {:.2} s",
            serial.wall_seconds,
            serial_part,
            100.0 * serial_part / serial.wall_seconds,
            serial.locked_seconds()
        );
        let bound = serial.wall_seconds
            / serial_part
                .max(serial.wall_seconds / parallel.threads as f64)
                .max(1e-9);
        println!(
            "  parallel speed-up {:.2}× on {} threads (Amdahl bound with the lock: {:.2}×); \
             results bit-identical: {}",
            serial.wall_seconds / parallel.wall_seconds,
            parallel.threads,
            bound,
            serial.same_results(&parallel)
        );
    }
    if let Some(dir) = a.out {
        std::fs::create_dir_all(&dir)?;
        let file = dir.join(format!(
            "{}_tradeoff.svg",
            parallel.task.to_ascii_lowercase()
        ));
        plot_tradeoff(&file, &parallel)?;
        println!("wrote {}", file.display());
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
