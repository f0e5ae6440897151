//! `minimum-time`: for one task, the shortest travel time at which each
//! method's motion (robust OCP, nominal OCP, shaped aOCP, aOCP) leaves at most
//! X % of the aOCP's nominal residual over a plant ω_n band (bisection on N).

use crate::args::{RobustFlags, SolverFlags, SpaceArg, TaskArg};
use crate::error::CliResult;
use crate::progress;
use beam_handling::evaluation::{
    BandCriterion, MotionMethod, ShapingSpace, aocp_reference, minimum_robust_times,
};
use beam_handling::ocp::{OcpSettings, PaperTask, Planner, TimeGrid};
use clap::Args;

/// Options of `minimum-time`.
#[derive(Debug, Args)]
pub struct MinimumTimeArgs {
    /// The paper's task (its shortest t_f gives the 100 % reference: the
    /// aOCP's residual on the nominal beam).
    #[arg(long, value_enum, ignore_case = true, default_value_t = TaskArg::T1)]
    task: TaskArg,
    /// X: the largest worst residual over the band, % of the reference.
    #[arg(long, value_name = "X", default_value_t = 5.0)]
    robust_residual: f64,
    /// Relative half-width δ of the plant's ω_n band (and of the robust OCP's).
    #[arg(long, value_name = "DELTA", default_value_t = 0.1)]
    band: f64,
    /// Plant ratios sampled over [1 − δ, 1 + δ].
    #[arg(long, value_name = "N", default_value_t = 11)]
    points: usize,
    /// Methods to search: aocp, ocp, robust, or a shaper (zv, zvd, ei, …).
    #[arg(
        long,
        value_name = "M,...",
        value_delimiter = ',',
        default_value = "robust,ocp,zv,zvd,ei"
    )]
    method: Vec<String>,
    /// Bracket of the bisection: lower travel time, s (expected to fail)
    /// [default: the task's shortest t_f − 0.04 s].
    #[arg(long, value_name = "S")]
    from: Option<f64>,
    /// Upper travel time, s (must pass) [default: the task's shortest t_f + 1 s].
    #[arg(long, value_name = "S")]
    to: Option<f64>,
    /// Where the shapers are applied [default: the paper's choice for the task].
    #[arg(long, value_enum)]
    space: Option<SpaceArg>,
    #[command(flatten)]
    robust: RobustFlags,
    #[command(flatten)]
    solver: SolverFlags,
}

/// Run `minimum-time`.
pub fn run(a: &MinimumTimeArgs) -> CliResult {
    let planner = Planner::panda(a.solver.apply(OcpSettings::default()))?;
    let paper = PaperTask::from(a.task);
    let t_min = paper.travel_times()[0];
    let task = paper.task(t_min);
    let h = planner.settings().step;
    let reference = aocp_reference(&planner, &task, TimeGrid::new(t_min, h)?)?;
    let criterion = BandCriterion {
        half_width: a.band,
        points: a.points,
        max_percent: a.robust_residual,
        reference,
    };
    criterion.ratios()?;
    let space = a
        .space
        .map_or(ShapingSpace::paper_choice(paper), ShapingSpace::from);
    let lower = TimeGrid::snap(a.from.unwrap_or(t_min - 0.04).max(3.0 * h), h)?.intervals();
    let upper = TimeGrid::snap(a.to.unwrap_or(t_min + 1.0), h)?.intervals();
    let robust = a.robust.settings(a.band);
    let methods = a
        .method
        .iter()
        .map(|m| MotionMethod::parse(m, robust))
        .collect::<Result<Vec<_>, _>>()?;
    println!(
        "{}: shortest t_f with ≤ {} % (of the aOCP's {reference:.4e} rad·s at {t_min} s) over \
         plant ω_n × [{:.3}, {:.3}] ({} points), bisection on N in [{lower}, {upper}]",
        task.name,
        a.robust_residual,
        1.0 - a.band,
        1.0 + a.band,
        a.points
    );
    // The methods' searches run side by side (in parallel on the Riccati
    // backend); their lines are printed in the order asked.
    let spin = progress::spinner(format!(
        "bisection on N for {} method(s) side by side",
        methods.len()
    ));
    let results = minimum_robust_times(&planner, &task, &methods, &criterion, space, lower, upper);
    spin.finish_and_clear();
    for (method, result) in methods.into_iter().zip(results) {
        match result {
            Ok(m) => {
                let below = match &m.below {
                    None => "not tried (N = 3)".to_string(),
                    Some(b) if b.planned.is_feasible() => {
                        format!("{:.2} %", b.worst_percent)
                    }
                    Some(b) => format!(
                        "infeasible: {}",
                        b.planned.infeasible.as_deref().unwrap_or("")
                    ),
                };
                println!(
                    "  {:<24} t_f = {:.3} s (N = {}): worst {:.2} %; N − 1: {below}; \
                     {} plans in {:.1} s",
                    method.to_string(),
                    m.travel_time,
                    m.intervals,
                    m.result.worst_percent,
                    m.evaluations.len(),
                    m.seconds
                );
            }
            // One method failing (e.g. nothing passes below the bound) does not stop the others.
            Err(e) => println!("  {:<24} {e}", method.to_string()),
        }
    }
    Ok(())
}
