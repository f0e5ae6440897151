//! `insensitivity`: residual vibration against plant ω_n / planning ω_n for
//! several methods' motions of one task (the input-shaping insensitivity
//! plot): a table on stdout, and with `--out` a CSV and an SVG.

use crate::args::{RobustFlags, SolverFlags, SpaceArg, TaskArg};
use crate::error::{CliError, CliResult};
use beam_handling::evaluation::{
    MotionMethod, ShapingSpace, aocp_reference, method_insensitivity, ratio_grid,
};
use beam_handling::execution::SimulationOptions;
use beam_handling::ocp::{OcpSettings, PaperTask, Planner, TimeGrid};
use clap::Args;
use std::path::PathBuf;

/// Options of `insensitivity`.
#[derive(Debug, Args)]
pub struct InsensitivityArgs {
    /// The paper's task (its shortest t_f gives the 100 % reference).
    #[arg(long, value_enum, ignore_case = true, default_value_t = TaskArg::T1)]
    task: TaskArg,
    /// Motions: METHOD or METHOD@T_F (s), METHOD one of aocp, ocp, robust or a
    /// shaper (zv, zvd, ei, …; applied to the aOCP at T_F) [default T_F:
    /// the task's shortest t_f, or + 0.17 s for robust].
    #[arg(
        long,
        value_name = "M[@S],...",
        value_delimiter = ',',
        default_value = "aocp,ocp,robust,zv,zvd,ei"
    )]
    methods: Vec<String>,
    /// Smallest plant ratio ω_n,plant / ω_n,planning.
    #[arg(long, value_name = "R", default_value_t = 0.8)]
    from: f64,
    /// Largest plant ratio.
    #[arg(long, value_name = "R", default_value_t = 1.2)]
    to: f64,
    /// Ratios on the grid.
    #[arg(long, value_name = "N", default_value_t = 41)]
    points: usize,
    /// Relative half-width δ of the robust OCP's band (also the band whose
    /// worst residual is printed).
    #[arg(long, value_name = "DELTA", default_value_t = 0.1)]
    band: f64,
    /// Where the shapers are applied [default: the paper's choice for the task].
    #[arg(long, value_enum)]
    space: Option<SpaceArg>,
    #[command(flatten)]
    robust: RobustFlags,
    #[command(flatten)]
    solver: SolverFlags,
    /// Write `<task>_insensitivity.csv` and `.svg` here.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// Run `insensitivity`.
pub fn run(a: &InsensitivityArgs) -> CliResult {
    let planner = Planner::panda(a.solver.apply(OcpSettings::default()))?;
    let paper = PaperTask::from(a.task);
    let t_min = paper.travel_times()[0];
    let task = paper.task(t_min);
    let h = planner.settings().step;
    let reference = aocp_reference(&planner, &task, TimeGrid::new(t_min, h)?)?;
    let robust = a.robust.settings(a.band);
    let methods = a
        .methods
        .iter()
        .map(|spec| {
            let (name, time) = match spec.split_once('@') {
                Some((n, t)) => (
                    n,
                    Some(t.trim().parse::<f64>().map_err(|_| CliError::NotPositive {
                        what: format!("travel time of --methods entry '{spec}'"),
                        value: f64::NAN,
                        unit: "s",
                        example: "robust@0.61",
                    })?),
                ),
                None => (spec.as_str(), None),
            };
            let method = MotionMethod::parse(name, robust)?;
            let t = time.unwrap_or(match method {
                MotionMethod::Robust(_) => t_min + 0.17,
                _ => t_min,
            });
            Ok((method, TimeGrid::snap(t, h)?))
        })
        .collect::<CliResult<Vec<_>>>()?;
    let ratios = ratio_grid(a.from, a.to, a.points)?;
    let space = a
        .space
        .map_or(ShapingSpace::paper_choice(paper), ShapingSpace::from);
    let c = method_insensitivity(
        &planner,
        &task,
        &methods,
        &ratios,
        reference,
        space,
        &SimulationOptions::default(),
    )?;
    println!(
        "{}: V / V_ref [%], V_ref = {reference:.4e} rad·s (aOCP at {t_min} s, nominal beam)",
        task.name
    );
    print!("{}", c.curves.table());
    let (lo, hi) = (1.0 - a.band, 1.0 + a.band);
    println!("worst over [{lo:.3}, {hi:.3}] (! breaks a limit):");
    for (i, curve) in c.curves.curves.iter().enumerate() {
        println!(
            "  {:<28} {:.3} s: {:.2} %",
            curve.label,
            curve.duration,
            c.curves.worst_percent(i, lo, hi)
        );
    }
    for (label, reason) in &c.missing {
        println!("  {label}: no motion ({reason})");
    }
    if let Some(dir) = &a.out {
        crate::error::create_out_dir(dir)?;
        let stem = task.name.to_ascii_lowercase();
        let csv = dir.join(format!("{stem}_insensitivity.csv"));
        c.curves.write_csv(&csv)?;
        println!("wrote {}", csv.display());
        #[cfg(feature = "plot")]
        {
            let svg = dir.join(format!("{stem}_insensitivity.svg"));
            beam_handling::evaluation::plot_insensitivity(
                &svg,
                &c.curves,
                &format!("{}: residual vs plant ω_n / planning ω_n", task.name),
            )?;
            println!("wrote {}", svg.display());
        }
    }
    Ok(())
}
