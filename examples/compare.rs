//! The paper's Table II in simulation for one task: aOCP at t_f1, the OCP at
//! t_f1..t_f3 (and at the ZV duration), ZV input shaping of the aOCP in
//! Cartesian and joint space; V/V_aOCP on the planning model and under model
//! mismatch. Prints the table and writes SVG plots.
//!
//! ```text
//! cargo run --release --example compare -- --task T1 [--mismatch all|none|omega|zeta|accel|lag] \
//!     [--lag-ms 5,10,20] [--hessian exact|limited-memory] [--shaper ZV] [--out DIR]
//! ```

use beam_handling::evaluation::{CompareOptions, Mismatch, compare};
use beam_handling::ocp::{OcpSettings, PaperTask, Planner};
use beam_handling::shaping::ShaperKind;
use beam_handling::solver::ipopt::HessianApproximation as HessianMode;
use std::path::PathBuf;
use std::process::ExitCode;

struct Args {
    task: PaperTask,
    mismatch: String,
    lags: Vec<f64>,
    hessian: HessianMode,
    shaper: ShaperKind,
    out: Option<PathBuf>,
}

const USAGE: &str = "compare --task T1|T2|T3 [--mismatch all|none|omega|zeta|accel|lag] \
                     [--lag-ms 5,10,20] [--hessian exact|limited-memory] [--shaper ZV] [--out DIR]";

fn parse() -> Result<Args, Box<dyn std::error::Error>> {
    use lexopt::prelude::*;
    let mut a = Args {
        task: PaperTask::T1,
        mismatch: "all".into(),
        lags: beam_handling::evaluation::DEFAULT_LAGS.to_vec(),
        hessian: HessianMode::Exact,
        shaper: ShaperKind::Zv,
        out: None,
    };
    let mut p = lexopt::Parser::from_env();
    while let Some(arg) = p.next()? {
        match arg {
            Long("task") => a.task = PaperTask::parse(&p.value()?.string()?)?,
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
            Long("hessian") => {
                a.hessian = beam_handling::ocp::parse_hessian(&p.value()?.string()?)?
            }
            Long("shaper") => a.shaper = p.value()?.string()?.parse()?,
            Long("out") => a.out = Some(p.value()?.into()),
            Long("help") | Short('h') => {
                println!("{USAGE}");
                std::process::exit(0);
            }
            _ => return Err(format!("{}\nusage: {USAGE}", arg.unexpected()).into()),
        }
    }
    Ok(a)
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let a = parse()?;
    let planner = Planner::panda(OcpSettings::default().with_hessian(a.hessian))?;
    let task = a.task.task(a.task.travel_times()[0]);
    let mut options = CompareOptions::paper(a.task);
    options.mismatches = Mismatch::group(&a.mismatch, &a.lags)?;
    options.shaper = a.shaper;
    let c = compare(&planner, &task, &options)?;
    print!("{}", c.table());
    println!(
        "\n(* the paper's shaping space for {}; ! infeasible)\ntime: plan {:.2} s (parallel solves, Ipopt serialised), shape {:.2} s, \
         simulate {:.2} s ({} plants × {} motions), total {:.2} s",
        c.task,
        c.timings.plan,
        c.timings.shape,
        c.timings.simulate,
        c.mismatches.len(),
        c.entries.len(),
        c.timings.total
    );
    if let Some(dir) = a.out {
        for f in c.write_plots(&dir, &planner.settings().limits)? {
            println!("wrote {}", f.display());
        }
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
