//! `plan`: one OCP (11) or aOCP solve for a paper task or a user's task.
//!
//! A user's task starts at rest at q0 and ends at rest with the beam frame {b}
//! at an absolute pose in the base frame: position (m) and URDF roll-pitch-yaw
//! (rad), R = R_z(yaw)·R_y(pitch)·R_x(roll); from flags or from a JSON file
//! `{"q0": [...], "target_position": [x, y, z], "target_rpy": [r, p, y], "travel_time": s}`.

use crate::args::{
    AccelerationArg, GuessArg, HessianArg, MuArg, RobustMethodArg, SolverFlags, TaskArg,
    check_positive, check_vector, parse_ipopt_option,
};
use crate::chains;
use crate::error::{CliError, CliResult};
use beam_handling::execution::{Execution, Plant, SimulationOptions, execute};
use beam_handling::kinematics::Limits;
use beam_handling::ocp::{
    OcpSettings, Optimum, PaperTask, PlanModel, Planner, RobustMethod, RobustSettings,
    SolverBackend, Target, Task,
};
use beam_handling::solver::ipopt::OptionValue;
use clap::Args;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of `plan`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// One of the paper's tasks [default: T1 unless --q0 or --task-file is given].
    #[arg(long, value_enum, ignore_case = true, conflicts_with_all = ["q0", "task_file"])]
    task: Option<TaskArg>,
    /// Travel time t_f, s, a multiple of h = 0.01 s [default: the paper task's
    /// t_f1; required for --q0; overrides the task file's].
    #[arg(long, value_name = "S")]
    travel_time: Option<f64>,
    /// Your own task: start configuration q1,...,qn (rad), at rest.
    #[arg(long, value_name = "Q", value_delimiter = ',', allow_hyphen_values = true,
          requires_all = ["target_position", "target_rpy"], conflicts_with = "task_file")]
    q0: Option<Vec<f64>>,
    /// Your own task: final beam-frame position x,y,z in the base frame, m.
    #[arg(
        long,
        value_name = "X,Y,Z",
        value_delimiter = ',',
        allow_hyphen_values = true,
        requires = "q0"
    )]
    target_position: Option<Vec<f64>>,
    /// Your own task: final beam-frame orientation roll,pitch,yaw (URDF
    /// convention R = R_z(yaw)·R_y(pitch)·R_x(roll)), rad.
    #[arg(
        long,
        value_name = "R,P,Y",
        value_delimiter = ',',
        allow_hyphen_values = true,
        requires = "q0"
    )]
    target_rpy: Option<Vec<f64>>,
    /// Your own task from a JSON file with "q0", "target_position", "target_rpy"
    /// and "travel_time" (rad, m, rad, s).
    #[arg(long, value_name = "FILE")]
    task_file: Option<PathBuf>,
    /// Plan for the rigid arm (the baseline aOCP) instead of arm + beam.
    #[arg(long, conflicts_with = "robust")]
    arm_only: bool,
    /// Robust plan for a beam whose ω_n lies anywhere in ω_n·(1 ± DELTA),
    /// e.g. 0.1 for ±10 % (0 < DELTA < 1).
    #[arg(long, value_name = "DELTA")]
    robust: Option<f64>,
    /// How the ω_n band enters the OCP (with --robust).
    #[arg(long, value_enum, default_value_t = RobustMethodArg::Scenarios, requires = "robust")]
    robust_method: RobustMethodArg,
    /// Number of beam copies over the band, odd and ≥ 3 (with --robust and a
    /// scenarios method) [default: the library's, 5].
    #[arg(long, value_name = "K", requires = "robust")]
    robust_copies: Option<usize>,
    /// Let the nominal beam copy end penalised like the others instead of at
    /// rest: less residual at the band's edges, a little on the nominal beam
    /// (with --robust).
    #[arg(long, requires = "robust")]
    robust_soft_nominal: bool,
    /// Hessian of the Lagrangian.
    #[arg(long, value_enum, default_value_t = HessianArg::Exact)]
    hessian: HessianArg,
    #[command(flatten)]
    solver: SolverFlags,
    /// Acceleration of the beam frame that drives the pendulum.
    #[arg(long, value_enum, default_value_t = AccelerationArg::Classical)]
    acceleration: AccelerationArg,
    /// NLP starting point.
    #[arg(long, value_enum, default_value_t = GuessArg::Nearest)]
    guess: GuessArg,
    /// Ipopt's barrier parameter update (adaptive: globalised by the KKT
    /// error, the library's default).
    #[arg(long, value_enum, default_value_t = MuArg::Adaptive)]
    mu_strategy: MuArg,
    /// Wall-time budget of the plan, s (finite, > 0): past it the solve stops
    /// with Maximum_WallTime_Exceeded (checked once per iteration; with
    /// `--solver riccati` the Riccati solve and any Ipopt fallback share it).
    #[arg(long, value_name = "SECONDS")]
    max_wall_time: Option<f64>,
    /// Any other Ipopt option NAME=VALUE (repeatable; an integer is passed as
    /// an integer option, write reals with a point or exponent, e.g.
    /// bound_push=1e-4 or mu_oracle=probing). Ipopt must accept it.
    #[arg(long, value_name = "NAME=VALUE", value_parser = parse_ipopt_option)]
    ipopt_option: Vec<(String, OptionValue)>,
    /// Your own robot: URDF file (with --frame; position and velocity limits
    /// from the URDF, acceleration and jerk limits the Panda's).
    #[arg(long, value_name = "PATH", requires = "frame")]
    urdf: Option<PathBuf>,
    /// Base link of --urdf.
    #[arg(long, value_name = "NAME", default_value = "panda_link0")]
    base: String,
    /// Beam frame {b} of --urdf.
    #[arg(long, value_name = "NAME", requires = "urdf")]
    frame: Option<String>,
    /// Write velocity_reference_1khz.csv, trajectory_1khz.csv and solution.csv
    /// here (only if the 1 kHz trajectory passes every limit).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    json: bool,
    /// Ipopt's print level.
    #[arg(long, value_name = "0..12", default_value_t = 0,
          value_parser = clap::value_parser!(u8).range(0..=12))]
    print_level: u8,
}

/// A user's task file (see the module documentation).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskFile {
    q0: Vec<f64>,
    target_position: Vec<f64>,
    target_rpy: Vec<f64>,
    travel_time: Option<f64>,
}

/// A converged optimum executed at 1 kHz on the planning model (arm + beam,
/// also for --arm-only, whose residual vibration is the point of comparison).
struct Outcome {
    optimum: Optimum,
    execution: Execution,
    /// Wall time of the 1 kHz execution (simulation, residual, limit check), s.
    execute_seconds: f64,
    /// Wall time of planning and execution, s.
    total_seconds: f64,
}

/// Run `plan`.
pub fn run(a: &PlanArgs) -> CliResult {
    let planner = planner(a)?;
    let task = task(a, planner.chain().dof())?;
    let outcome = plan_and_execute(&planner, &task, model(a))?;
    if let Some(dir) = &a.out {
        write_files(&outcome, &planner.settings().limits, dir)?;
    }
    if a.json {
        println!("{}", json(&outcome));
    } else {
        print_summary(a, &outcome);
    }
    Ok(())
}

/// [`beam_handling::execution::plan_and_execute`] with the execution timed on
/// its own: plan (fails unless Ipopt converged), execute on the beam model,
/// and fail on a hardware-limit violation before anything is written.
fn plan_and_execute(planner: &Planner, task: &Task, model: PlanModel) -> CliResult<Outcome> {
    let start = Instant::now();
    let spin = crate::progress::spinner(format!("planning {}", task.name));
    let optimum = planner.plan(task, model);
    spin.finish_and_clear();
    let optimum = optimum?;
    let executing = Instant::now();
    let plant = Plant::Setup(planner.setup_model()?);
    let limits = &planner.settings().limits;
    let execution = execute(&optimum, &plant, limits, &SimulationOptions::default())?;
    let execute_seconds = executing.elapsed().as_secs_f64();
    execution.checked_trajectory()?;
    Ok(Outcome {
        optimum,
        execution,
        execute_seconds,
        total_seconds: start.elapsed().as_secs_f64(),
    })
}

fn model(a: &PlanArgs) -> PlanModel {
    if a.arm_only {
        PlanModel::RigidArm
    } else {
        PlanModel::Beam
    }
}

/// The planner of the options: the Panda, or --urdf with the Panda's
/// acceleration and jerk limits.
fn planner(a: &PlanArgs) -> CliResult<Planner> {
    if let Some(t) = a.max_wall_time {
        check_positive("--max-wall-time", t, "s", "--max-wall-time 0.5")?;
    }
    let mut settings = a
        .solver
        .apply(OcpSettings::default())
        .with_hessian(a.hessian.into())
        .with_acceleration(a.acceleration.into())
        .with_initial_guess(a.guess.into())
        .with_mu_strategy(a.mu_strategy.into())
        .with_max_wall_time(a.max_wall_time);
    if let Some(delta) = a.robust {
        let band = RobustSettings::band(delta);
        let nominal_rest = band.nominal_rest && !a.robust_soft_nominal;
        settings = settings.with_robust(Some(
            band.with_method(a.robust_method.method(robust_copies(a)))
                .with_nominal_rest(nominal_rest),
        ));
    }
    settings.ipopt.print_level = a.print_level;
    for (name, value) in &a.ipopt_option {
        match value {
            OptionValue::Str(v) => settings.ipopt.set_str(name, v),
            OptionValue::Int(v) => settings.ipopt.set_int(name, *v),
            OptionValue::Num(v) => settings.ipopt.set_num(name, *v),
        };
    }
    Ok(match (&a.urdf, &a.frame) {
        (Some(path), Some(frame)) => {
            let chain = chains::chain(Some(path), &a.base, frame)?;
            let panda = Limits::panda();
            settings.limits = chain
                .urdf_limits()
                .with_acceleration_and_jerk(panda.acceleration, panda.jerk)?;
            Planner::new(chain, settings)?
        }
        _ => Planner::panda(settings)?,
    })
}

/// The task of the options, checked against a robot of `dof` joints.
fn task(a: &PlanArgs, dof: usize) -> CliResult<Task> {
    if let Some(t) = a.travel_time {
        check_positive("--travel-time", t, "s", "--travel-time 0.44")?;
    }
    if let (Some(q0), Some(p), Some(rpy)) = (&a.q0, &a.target_position, &a.target_rpy) {
        let travel_time = a.travel_time.ok_or(CliError::MissingTravelTime)?;
        let names = ["--q0", "--target-position", "--target-rpy"].map(String::from);
        return custom_task("custom", names, q0, p, rpy, travel_time, dof);
    }
    if let Some(path) = &a.task_file {
        let f = read_task_file(path)?;
        let field = |name: &str| format!("\"{name}\" in {}", path.display());
        let travel_time = match (a.travel_time, f.travel_time) {
            (Some(t), _) => t,
            (None, Some(t)) => {
                check_positive(&field("travel_time"), t, "s", "0.44")?;
                t
            }
            (None, None) => return Err(CliError::MissingTravelTime),
        };
        let name = path
            .file_stem()
            .map_or("custom".into(), |s| s.to_string_lossy().into_owned());
        let names = ["q0", "target_position", "target_rpy"].map(field);
        return custom_task(
            &name,
            names,
            &f.q0,
            &f.target_position,
            &f.target_rpy,
            travel_time,
            dof,
        );
    }
    let paper = PaperTask::from(a.task.unwrap_or(TaskArg::T1));
    Ok(paper.task(a.travel_time.unwrap_or(paper.travel_times()[0])))
}

fn read_task_file(path: &Path) -> CliResult<TaskFile> {
    let text = std::fs::read_to_string(path).map_err(|source| CliError::TaskFile {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| CliError::TaskJson {
        path: path.to_path_buf(),
        source,
    })
}

/// A task to an absolute beam-frame pose; `names` name q0, the position and
/// the roll-pitch-yaw in error messages.
fn custom_task(
    name: &str,
    names: [String; 3],
    q0: &[f64],
    position: &[f64],
    rpy: &[f64],
    travel_time: f64,
    dof: usize,
) -> CliResult<Task> {
    let [q0_name, position_name, rpy_name] = names;
    check_vector(&q0_name, q0, dof, "rad")?;
    check_vector(&position_name, position, 3, "m")?;
    check_vector(&rpy_name, rpy, 3, "rad")?;
    Ok(Task {
        name: name.to_string(),
        q0: q0.to_vec(),
        target: Target::from_position_rpy(
            [position[0], position[1], position[2]],
            [rpy[0], rpy[1], rpy[2]],
        ),
        travel_time,
    })
}

fn write_files(o: &Outcome, limits: &Limits, dir: &Path) -> CliResult {
    crate::error::create_out_dir(dir)?;
    let trajectory = &o.execution.trajectory;
    trajectory.write_velocity_csv(dir.join("velocity_reference_1khz.csv"), limits)?;
    trajectory.write_state_csv(dir.join("trajectory_1khz.csv"), limits)?;
    o.optimum.write_solution_csv(dir.join("solution.csv"))?;
    Ok(())
}

fn json(o: &Outcome) -> serde_json::Value {
    let (stats, e) = (&o.optimum.stats, &o.execution);
    let mut json = serde_json::json!({
        "status": stats.status.ipopt_name(),
        "iterations": stats.iterations,
        "build_seconds": stats.timings.build,
        "solve_seconds": stats.timings.solve,
        "total_seconds": o.total_seconds,
        "objective": stats.objective,
        "max_constraint_violation": stats.constraint_violation,
        "theta_tf": e.theta_tf,
        "residual_vibration": e.residual.integral_abs,
    });
    // Only with --guess rigid: the aOCP start's share of "iterations".
    if let (Some(r), Some(map)) = (stats.start, json.as_object_mut()) {
        map.insert("start_iterations".into(), r.iterations.into());
    }
    // Only with --solver riccati: which backend made the plan, and why not
    // the Riccati one if it fell back.
    let riccati = stats.backend != SolverBackend::Ipopt || stats.fallback.is_some();
    if let (true, Some(map)) = (riccati, json.as_object_mut()) {
        map.insert("backend".into(), stats.backend.name().into());
        map.insert(
            "fallback".into(),
            stats.fallback.map_or(serde_json::Value::Null, |f| {
                serde_json::to_value(f).unwrap_or(serde_json::Value::Null)
            }),
        );
    }
    json
}

/// `--robust-copies`, or the library's default number of copies.
fn robust_copies(a: &PlanArgs) -> usize {
    a.robust_copies.unwrap_or(match RobustMethod::default() {
        RobustMethod::Scenarios { copies, .. } => copies,
        _ => 3,
    })
}

fn print_summary(a: &PlanArgs, o: &Outcome) {
    let robust;
    let kind = if a.arm_only {
        "aOCP (rigid arm)"
    } else if let Some(delta) = a.robust {
        let how = match a.robust_method {
            RobustMethodArg::Sensitivity | RobustMethodArg::SensitivityHard => {
                "sensitivity ∂θ/∂ω_n".to_string()
            }
            _ => format!("{} copies", robust_copies(a)),
        };
        robust = format!(
            "robust OCP (arm + beam, ω_n ± {:.0} %, {how})",
            100.0 * delta
        );
        &robust
    } else {
        "OCP (11) (arm + beam)"
    };
    let (p, stats, e) = (&o.optimum, &o.optimum.stats, &o.execution);
    println!(
        "{} {} t_f = {:.2} s, N = {}",
        p.task,
        kind,
        p.travel_time(),
        p.grid.intervals()
    );
    println!(
        "  status             {} in {} iterations",
        stats.status.ipopt_name(),
        stats.iterations
    );
    println!("  solver             {}", stats.backend);
    if let Some(f) = &stats.fallback {
        println!("  fallback           {}", f.describe());
    }
    if let Some(r) = &stats.start {
        println!(
            "  of which aOCP start {} in {} iterations, solve {:.1} ms",
            r.status.ipopt_name(),
            r.iterations,
            1e3 * r.timings.solve
        );
    }
    let t = &stats.timings;
    println!(
        "  time               build {:.1} ms, solve {:.1} ms (callbacks {:.1} ms), execute {:.1} ms, total {:.1} ms",
        1e3 * t.build,
        1e3 * t.solve,
        1e3 * t.callbacks,
        1e3 * o.execute_seconds,
        1e3 * o.total_seconds
    );
    println!("  objective          {:.9}", stats.objective);
    println!("  max violation      {:.2e}", stats.constraint_violation);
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
