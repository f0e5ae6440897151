//! Plan one of the paper's tasks and print the result (the README's main job).
//!
//! ```text
//! cargo run --release --example plan -- --task T1 --travel-time 0.44 \
//!     [--arm-only] [--hessian exact|limited-memory] [--acceleration classical|spatial] \
//!     [--urdf PATH --frame NAME [--base NAME]] [--out DIR] [--json]
//! ```

use beam_handling::execution::{Execution, SimulationOptions, plan_and_execute};
use beam_handling::kinematics::{Chain, Limits};
use beam_handling::model::BeamAcceleration;
use beam_handling::ocp::{InitialGuess, OcpSettings, Optimum, PaperTask, PlanModel, Planner};
use beam_handling::solver::ipopt::HessianApproximation as HessianMode;
use std::path::PathBuf;
use std::process::ExitCode;

struct Args {
    task: PaperTask,
    travel_time: f64,
    arm_only: bool,
    hessian: HessianMode,
    acceleration: BeamAcceleration,
    urdf: Option<PathBuf>,
    base: String,
    frame: Option<String>,
    out: Option<PathBuf>,
    json: bool,
    print_level: u8,
    guess: InitialGuess,
}

fn parse() -> Result<Args, Box<dyn std::error::Error>> {
    use lexopt::prelude::*;
    let mut a = Args {
        task: PaperTask::T1,
        travel_time: f64::NAN,
        arm_only: false,
        hessian: HessianMode::LimitedMemory,
        acceleration: BeamAcceleration::Classical,
        urdf: None,
        base: "panda_link0".into(),
        frame: None,
        out: None,
        json: false,
        print_level: 0,
        guess: InitialGuess::CartesianQuintic,
    };
    let mut p = lexopt::Parser::from_env();
    while let Some(arg) = p.next()? {
        match arg {
            Long("task") => a.task = PaperTask::parse(&p.value()?.string()?)?,
            Long("travel-time") => a.travel_time = p.value()?.parse()?,
            Long("arm-only") => a.arm_only = true,
            Long("hessian") => {
                a.hessian = beam_handling::ocp::parse_hessian(&p.value()?.string()?)?
            }
            Long("acceleration") => {
                a.acceleration = match p.value()?.string()?.as_str() {
                    "classical" => BeamAcceleration::Classical,
                    "spatial" => BeamAcceleration::Spatial,
                    other => {
                        return Err(
                            format!("--acceleration {other}: use classical or spatial").into()
                        );
                    }
                }
            }
            Long("urdf") => a.urdf = Some(p.value()?.into()),
            Long("base") => a.base = p.value()?.string()?,
            Long("frame") => a.frame = Some(p.value()?.string()?),
            Long("out") => a.out = Some(p.value()?.into()),
            Long("json") => a.json = true,
            Long("print-level") => a.print_level = p.value()?.parse()?,
            Long("guess") => {
                a.guess = match p.value()?.string()?.as_str() {
                    "cartesian" => InitialGuess::CartesianQuintic,
                    "joint" => InitialGuess::JointQuintic,
                    other => return Err(format!("--guess {other}: use cartesian or joint").into()),
                }
            }
            Long("help") | Short('h') => {
                println!(
                    "plan --task T1|T2|T3 [--travel-time S] [--arm-only] [--hessian exact|limited-memory] \
                     [--acceleration classical|spatial] [--urdf PATH --frame NAME [--base NAME]] [--out DIR] [--json] [--print-level 0..12] [--guess cartesian|joint]"
                );
                std::process::exit(0);
            }
            _ => return Err(arg.unexpected().into()),
        }
    }
    if a.travel_time.is_nan() {
        a.travel_time = a.task.travel_times()[0];
    }
    Ok(a)
}

/// An optimum and its 1 kHz execution on the planning model.
struct Plan {
    optimum: Optimum,
    execution: Execution,
}

fn run(a: &Args) -> Result<Plan, Box<dyn std::error::Error>> {
    let mut settings = OcpSettings::default()
        .with_hessian(a.hessian)
        .with_acceleration(a.acceleration);
    settings.ipopt.print_level = a.print_level;
    settings.initial_guess = a.guess;
    let planner = match &a.urdf {
        Some(path) => {
            let frame = a
                .frame
                .as_deref()
                .ok_or("--urdf needs --frame NAME (the beam frame)")?;
            let chain = Chain::from_urdf_file(path, &a.base, frame)?;
            let panda = Limits::panda();
            settings.limits = chain
                .urdf_limits()
                .with_acceleration_and_jerk(panda.acceleration, panda.jerk)?;
            Planner::new(chain, settings)?
        }
        None => Planner::panda(settings)?,
    };
    let model = if a.arm_only {
        PlanModel::RigidArm
    } else {
        PlanModel::Beam
    };
    let task = a.task.task(a.travel_time);
    let (optimum, execution) =
        plan_and_execute(&planner, &task, model, &SimulationOptions::default())?;
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        let limits = &planner.settings().limits;
        execution
            .trajectory
            .write_velocity_csv(dir.join("velocity_reference_1khz.csv"), limits)?;
        execution
            .trajectory
            .write_state_csv(dir.join("trajectory_1khz.csv"), limits)?;
        optimum.write_solution_csv(dir.join("solution.csv"))?;
    }
    Ok(Plan { optimum, execution })
}

fn print_summary(a: &Args, plan: &Plan) {
    let (p, e) = (&plan.optimum, &plan.execution);
    let kind = if a.arm_only {
        "aOCP (rigid arm)"
    } else {
        "OCP (11) (arm + beam)"
    };
    println!(
        "{} {} t_f = {:.2} s, N = {}",
        p.task,
        kind,
        a.travel_time,
        p.controls.nrows()
    );
    println!(
        "  status             {} in {} iterations",
        p.stats.status.ipopt_name(),
        p.stats.iterations
    );
    println!(
        "  time               build {:.1} ms, solve {:.1} ms (callbacks {:.1} ms)",
        1e3 * p.stats.timings.build,
        1e3 * p.stats.timings.solve,
        1e3 * p.stats.timings.callbacks,
    );
    println!("  objective          {:.9}", p.stats.objective);
    println!("  max violation      {:.2e}", p.stats.constraint_violation);
    println!(
        "  residual vibration ∫|θ−θ*| over 5 s = {:.3e} rad·s, peak {:.3e} rad (θ* = {:.6} rad, θ(t_f) = {:.6} rad)",
        e.residual.integral_abs, e.residual.peak_abs, e.residual.theta_eq, e.theta_tf
    );
    println!("  limit use per joint (max |value| / hardware limit, %):");
    println!("    joint   position  velocity  accel.    jerk");
    let u = &e.limit_usage;
    for j in 0..u.velocity.len() {
        println!(
            "    {:>5}   {:>7.1}   {:>7.1}   {:>7.1}   {:>7.1}",
            j + 1,
            100.0 * u.position[j],
            100.0 * u.velocity[j],
            100.0 * u.acceleration[j],
            100.0 * u.jerk[j]
        );
    }
}

fn main() -> ExitCode {
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    match run(&args) {
        Ok(plan) => {
            if args.json {
                let (p, e) = (&plan.optimum, &plan.execution);
                let v = serde_json::json!({
                    "status": p.stats.status.ipopt_name(),
                    "iterations": p.stats.iterations,
                    "build_seconds": p.stats.timings.build,
                    "solve_seconds": p.stats.timings.solve,
                    "objective": p.stats.objective,
                    "max_constraint_violation": p.stats.constraint_violation,
                    "theta_tf": e.theta_tf,
                    "residual_vibration": e.residual.integral_abs,
                });
                println!("{v}");
            } else {
                print_summary(&args, &plan);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
