//! `compare`: the paper's Table II in simulation for one task: aOCP at t_f1,
//! the OCP at t_f1..t_f3 (and at the ZV duration), ZV input shaping of the
//! aOCP in Cartesian and joint space (and the robust OCP with `--robust`);
//! V/V_aOCP on the planning model and under model mismatch. Prints the table and writes SVG plots.

use crate::args::{HessianArg, MismatchArg, RobustFlags, ShaperArg, SolverFlags, TaskArg};
use crate::error::CliResult;
use crate::progress;
use beam_handling::evaluation::{CompareOptions, DEFAULT_LAGS, compare};
use beam_handling::ocp::{OcpSettings, PaperTask, Planner, SolverBackend};
use clap::Args;
use std::path::PathBuf;

/// Options of `compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The paper's task.
    #[arg(long, value_enum, ignore_case = true, default_value_t = TaskArg::T1)]
    task: TaskArg,
    /// Plants to execute the motions on.
    #[arg(long, value_enum, default_value_t = MismatchArg::All)]
    mismatch: MismatchArg,
    /// Velocity-loop time constants of the lag plants, ms [default: 5,10,20].
    #[arg(long, value_name = "MS,...", value_delimiter = ',')]
    lag_ms: Vec<f64>,
    /// Hessian of the Lagrangian.
    #[arg(long, value_enum, default_value_t = HessianArg::Exact)]
    hessian: HessianArg,
    #[command(flatten)]
    solver: SolverFlags,
    /// Shaper family of the input-shaping baseline.
    #[arg(long, value_enum, ignore_case = true, default_value_t = ShaperArg::Zv)]
    shaper: ShaperArg,
    /// Also plan the robust OCP over ω_n·(1 ± DELTA) at every OCP travel
    /// time (rows `rOCP`), e.g. 0.1.
    #[arg(long, value_name = "DELTA")]
    robust: Option<f64>,
    #[command(flatten)]
    robust_flags: RobustFlags,
    /// Write the SVG plots here.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// Run `compare`.
pub fn run(a: &CompareArgs) -> CliResult {
    let settings = a
        .solver
        .apply(OcpSettings::default().with_hessian(a.hessian.into()));
    let planner = Planner::panda(settings)?;
    let paper = PaperTask::from(a.task);
    let task = paper.task(paper.travel_times()[0]);
    let mut options = CompareOptions::paper(paper);
    options.mismatches = a.mismatch.plants(&a.lag_ms, &DEFAULT_LAGS)?;
    options.shaper = a.shaper.into();
    options.robust = a.robust.map(|d| a.robust_flags.settings(d));
    let (observer, bar) = progress::bar(&format!("compare {}", task.name));
    options.progress = observer;
    let c = compare(&planner, &task, &options);
    bar.finish_and_clear();
    let c = c?;
    print!("{}", c.table());
    println!(
        "\n(* the paper's shaping space for {}; ! infeasible)\ntime: plan {:.2} s (parallel solves, {}), shape {:.2} s, \
         simulate {:.2} s ({} plants × {} motions), total {:.2} s",
        c.task,
        c.timings.plan,
        match planner.settings().solver {
            SolverBackend::Riccati => "Riccati solves concurrent, Ipopt fallbacks serialised",
            _ => "Ipopt serialised",
        },
        c.timings.shape,
        c.timings.simulate,
        c.mismatches.len(),
        c.entries.len(),
        c.timings.total
    );
    if let Some(dir) = &a.out {
        for f in c.write_plots(dir, &planner.settings().limits)? {
            println!("wrote {}", f.display());
        }
    }
    Ok(())
}
