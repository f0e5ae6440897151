//! The OCP (11) and the aOCP against independent CasADi + Ipopt optima
//! (`tests/data/`), the paper's nine tasks, and bad tasks.

use approx::assert_relative_eq;
#[path = "common/scratch.rs"]
mod scratch;
use beam_handling::Error;
use beam_handling::execution::{Execution, SimulationOptions, plan_and_execute};
use beam_handling::kinematics::{Chain, FrameKinematics, KinematicsError, Limits};
use beam_handling::model::BeamAcceleration;
use beam_handling::ocp::{
    OcpError, OcpSettings, Optimum, PaperTask, PlanModel, Planner, SolverBackend, Target,
    TargetOrientation, Task, TimeGrid,
};
use beam_handling::solver::ipopt::HessianApproximation as HessianMode;
use nalgebra::{DMatrix, Vector3};

#[path = "common/data.rs"]
mod data;

/// An optimum with its 1 kHz execution on the planning model (what the
/// planner returned before planning and execution were split).
struct Plan {
    optimum: Optimum,
    execution: Execution,
}

impl std::ops::Deref for Plan {
    type Target = Optimum;
    fn deref(&self) -> &Optimum {
        &self.optimum
    }
}

fn plan(planner: &Planner, task: &Task, model: PlanModel) -> Plan {
    let (optimum, execution) =
        plan_and_execute(planner, task, model, &SimulationOptions::default()).unwrap();
    Plan { optimum, execution }
}

/// A planner on the authors' URDF (frame `pendulum_rod`) with its position limits, as the reference used.
fn authors_planner(hessian: HessianMode, acceleration: BeamAcceleration) -> Planner {
    authors_planner_on(SolverBackend::Ipopt, hessian, acceleration)
}

/// [`authors_planner`] with the given backend.
fn authors_planner_on(
    solver: SolverBackend,
    hessian: HessianMode,
    acceleration: BeamAcceleration,
) -> Planner {
    let chain = Chain::from_urdf_file(data::authors_urdf(), "panda_link0", "pendulum_rod")
        .expect("authors' URDF loads");
    let panda = Limits::panda();
    let limits = chain
        .urdf_limits()
        .with_acceleration_and_jerk(panda.acceleration, panda.jerk)
        .unwrap();
    Planner::new(
        chain,
        OcpSettings::default()
            .with_solver(solver)
            .with_hessian(hessian)
            .with_acceleration(acceleration)
            .with_limits(limits),
    )
    .unwrap()
}

/// Reference CSV → (objective from the README, states N+1 × nx, controls N × n).
fn reference(file: &str) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut rdr = csv::Reader::from_path(data::reference(file)).unwrap();
    let header = rdr.headers().unwrap().clone();
    let rows: Vec<Vec<f64>> = rdr
        .records()
        .map(|r| {
            r.unwrap()
                .iter()
                .map(|c| c.trim().parse::<f64>().unwrap())
                .collect()
        })
        .collect();
    let ncol = header.len();
    let nu = 7;
    let nx = ncol - 1 - nu;
    let states = DMatrix::from_fn(rows.len(), nx, |k, i| rows[k][1 + i]);
    let controls = DMatrix::from_fn(rows.len() - 1, nu, |k, j| rows[k][1 + nx + j]);
    (states, controls)
}

fn check_against_reference(plan: &Plan, file: &str, objective: f64) {
    assert!(
        plan.stats.status.is_success(),
        "status {}",
        plan.stats.status.ipopt_name()
    );
    assert_relative_eq!(plan.stats.objective, objective, max_relative = 1e-6);
    let (states, controls) = reference(file);
    assert_eq!(plan.states.shape(), states.shape());
    // The reference README's agreement bounds, with margin for the other solver's own tolerance.
    let dx = (&plan.states - &states).abs().max();
    let du = (&plan.controls - &controls).abs().max();
    assert!(dx < 1e-5, "{file}: max state difference {dx:.3e}");
    assert!(du < 1e-3, "{file}: max control difference {du:.3e}");
}

#[test]
fn t1_ocp_classical_matches_reference_limited_memory() {
    let planner = authors_planner(HessianMode::LimitedMemory, BeamAcceleration::Classical);
    let plan = plan(&planner, &PaperTask::T1.task(0.44), PlanModel::Beam);
    check_against_reference(&plan, "T1_OCP_N44_classical.csv", 33416.244415594);
    assert!(
        plan.execution.residual.integral_abs < 1e-5,
        "residual {}",
        plan.execution.residual.integral_abs
    );
}

#[test]
fn t1_ocp_spatial_matches_reference_limited_memory() {
    let planner = authors_planner(HessianMode::LimitedMemory, BeamAcceleration::Spatial);
    let plan = plan(&planner, &PaperTask::T1.task(0.44), PlanModel::Beam);
    check_against_reference(&plan, "T1_OCP_N44_spatial.csv", 33393.882715);
}

#[test]
fn t1_aocp_matches_reference_limited_memory() {
    let planner = authors_planner(HessianMode::LimitedMemory, BeamAcceleration::Classical);
    let plan = plan(&planner, &PaperTask::T1.task(0.44), PlanModel::RigidArm);
    check_against_reference(&plan, "T1_aOCP_N44.csv", 28568.935938);
    // the rigid plan executed on the beam model rings (reference: ≈ 0.31 rad·s)
    assert_relative_eq!(
        plan.execution.residual.integral_abs,
        0.31,
        max_relative = 0.05
    );
}

#[test]
fn t1_matches_reference_with_exact_hessian() {
    for (acc, file, objective) in [
        (
            BeamAcceleration::Classical,
            "T1_OCP_N44_classical.csv",
            33416.244415594,
        ),
        (
            BeamAcceleration::Spatial,
            "T1_OCP_N44_spatial.csv",
            33393.882715,
        ),
    ] {
        let planner = authors_planner(HessianMode::Exact, acc);
        let plan = plan(&planner, &PaperTask::T1.task(0.44), PlanModel::Beam);
        assert_eq!(
            plan.solution.hessian,
            beam_handling::solver::ipopt::HessianApproximation::Exact
        );
        check_against_reference(&plan, file, objective);
    }
    let planner = authors_planner(HessianMode::Exact, BeamAcceleration::Classical);
    let plan = plan(&planner, &PaperTask::T1.task(0.44), PlanModel::RigidArm);
    check_against_reference(&plan, "T1_aOCP_N44.csv", 28568.935938);
}

/// The Riccati backend reaches the independent optima too: it relaxes the
/// bounds by 1e-8 relative as Ipopt does (CasADi's and ours), so its
/// objectives equal the default Ipopt backend's to 1e-10 relative, and the
/// references' within the other solver's tolerance.
#[test]
fn t1_matches_reference_with_the_riccati_backend() {
    for (acc, model, file, objective) in [
        (
            BeamAcceleration::Classical,
            PlanModel::Beam,
            "T1_OCP_N44_classical.csv",
            33416.244415594,
        ),
        (
            BeamAcceleration::Spatial,
            PlanModel::Beam,
            "T1_OCP_N44_spatial.csv",
            33393.882715,
        ),
        (
            BeamAcceleration::Classical,
            PlanModel::RigidArm,
            "T1_aOCP_N44.csv",
            28568.935938,
        ),
    ] {
        let task = PaperTask::T1.task(0.44);
        let riccati = authors_planner_on(SolverBackend::Riccati, HessianMode::Exact, acc);
        let r = plan(&riccati, &task, model);
        assert_eq!(r.stats.backend, SolverBackend::Riccati, "{file}");
        assert_eq!(r.stats.fallback, None, "{file}");
        check_against_reference(&r, file, objective);
        let ipopt = plan(&authors_planner(HessianMode::Exact, acc), &task, model);
        let (f, g) = (r.stats.objective, ipopt.stats.objective);
        assert!(
            (f - g).abs() <= 1e-10 * g.abs(),
            "{file}: Riccati {f} vs Ipopt {g}"
        );
    }
}

#[test]
fn warm_start_with_new_beam_parameters_reaches_the_cold_optimum() {
    use beam_handling::model::BeamParams;
    let planner = Planner::panda(OcpSettings::default().with_hessian(HessianMode::Exact)).unwrap();
    let task = PaperTask::T1.task(0.44);
    let mut nlp = planner.build_beam(&task).unwrap();
    let first = planner
        .solve_nlp(
            &task,
            PlanModel::Beam,
            &mut nlp,
            std::time::Instant::now(),
            None,
        )
        .unwrap();
    let other = planner.with_beam(BeamParams::analytical()).unwrap();
    let warm = other
        .resolve_beam_warm(&task, &mut nlp, &first.solution)
        .unwrap()
        .converged()
        .unwrap();
    let cold = plan(&other, &task, PlanModel::Beam);
    let warm_run = beam_handling::execution::execute(
        &warm,
        &beam_handling::execution::Plant::Setup(other.setup_model().unwrap()),
        &other.settings().limits,
        &SimulationOptions::default(),
    )
    .unwrap();
    assert_relative_eq!(
        warm.stats.objective,
        cold.stats.objective,
        max_relative = 1e-6
    );
    assert!(
        warm_run.residual.integral_abs < 1e-4,
        "{}",
        warm_run.residual.integral_abs
    );
    // the new parameters change the optimum, so this is a real re-solve
    assert!((warm.stats.objective - first.stats.objective).abs() > 1.0);
    eprintln!(
        "warm start: {} iterations vs {} cold (first solve {})",
        warm.stats.iterations, cold.stats.iterations, first.stats.iterations
    );
}

fn terminal_errors(planner: &Planner, task: &Task, plan: &Plan) -> f64 {
    let chain = planner.chain();
    let n = chain.dof();
    let mut kin = FrameKinematics::new(n);
    let target = task.resolve(chain).unwrap();
    let last = plan.states.nrows() - 1;
    let q: Vec<f64> = (0..n).map(|j| plan.states[(last, j)]).collect();
    chain.pose_jacobian(&q, &mut kin).unwrap();
    let ep = (kin.position - target.position).abs().max();
    let eo: Vector3<f64> = 0.5
        * (0..3)
            .map(|i| target.rotation.column(i).cross(&kin.rotation.column(i)))
            .sum::<Vector3<f64>>();
    let nx = plan.states.ncols();
    let dq_end = (n + usize::from(nx > 2 * n)..n + usize::from(nx > 2 * n) + n)
        .map(|i| plan.states[(last, i)].abs())
        .fold(0.0, f64::max);
    ep.max(eo.abs().max()).max(dq_end)
}

#[test]
fn all_paper_tasks_solve_and_suppress_vibration() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    for task_kind in PaperTask::ALL {
        let tfs = task_kind.travel_times();
        let rigid_task = task_kind.task(tfs[0]);
        let rigid = plan(&planner, &rigid_task, PlanModel::RigidArm);
        assert!(terminal_errors(&planner, &rigid_task, &rigid) < 1e-6);
        for tf in tfs {
            let task = task_kind.task(tf);
            let (optimum, execution) = plan_and_execute(
                &planner,
                &task,
                PlanModel::Beam,
                &SimulationOptions::default(),
            )
            .unwrap_or_else(|e| panic!("{} {tf}: {e}", task.name));
            let plan = Plan { optimum, execution };
            assert!(plan.stats.status.is_success());
            assert!(
                terminal_errors(&planner, &task, &plan) < 1e-6,
                "{} {tf}",
                task.name
            );
            let last = plan.states.nrows() - 1;
            assert!((plan.states[(last, 7)] - plan.execution.residual.theta_eq).abs() < 1e-6);
            let ratio =
                plan.execution.residual.integral_abs / rigid.execution.residual.integral_abs;
            assert!(
                ratio < 0.01,
                "{} t_f = {tf}: OCP leaves {:.3} % of the aOCP's vibration",
                task.name,
                100.0 * ratio
            );
            // the 1 kHz trajectory passed the limit check inside plan(); usage is below 100 %
            assert!(
                plan.execution
                    .limit_usage
                    .velocity
                    .iter()
                    .all(|&u| u <= 1.0)
            );
        }
    }
}

#[test]
fn bad_tasks_give_typed_errors() {
    let mut settings = OcpSettings::default();
    settings.ipopt.max_iter = 300;
    let planner = Planner::panda(settings).unwrap();
    // NaN in q0
    let mut task = PaperTask::T1.task(0.44);
    task.q0[2] = f64::NAN;
    assert!(matches!(
        planner.plan(&task, PlanModel::Beam),
        Err(Error::Ocp(OcpError::NonFinite { .. }))
    ));
    // wrong length
    let mut task = PaperTask::T1.task(0.44);
    task.q0.pop();
    assert!(matches!(
        planner.plan(&task, PlanModel::Beam),
        Err(Error::Ocp(OcpError::WrongLength { .. }))
    ));
    // travel time not on the grid / non-positive
    assert!(matches!(
        planner.plan(&PaperTask::T1.task(0.445), PlanModel::Beam),
        Err(Error::Ocp(OcpError::TravelTimeGrid { .. }))
    ));
    assert!(matches!(
        planner.plan(&PaperTask::T1.task(-1.0), PlanModel::Beam),
        Err(Error::Ocp(OcpError::InvalidTask(_)))
    ));
    // unreachable: 3 m away
    let task = Task {
        target: Target::Relative {
            displacement: Vector3::new(3.0, 0.0, 0.0),
            orientation: TargetOrientation::Keep,
        },
        ..PaperTask::T1.task(0.44)
    };
    assert!(matches!(
        planner.plan(&task, PlanModel::Beam),
        Err(Error::Kinematics(KinematicsError::UnreachablePose { .. }))
    ));
    // reachable only outside the joint limits: every joint boxed to q0 ± 0.01 rad
    let q0 = PaperTask::T1.task(0.44).q0;
    let panda = Limits::panda();
    let boxed = Limits::new(
        q0.iter().map(|q| q - 0.01).collect(),
        q0.iter().map(|q| q + 0.01).collect(),
        panda.velocity.clone(),
        panda.acceleration.clone(),
        panda.jerk.clone(),
    )
    .unwrap();
    let tight = Planner::panda(OcpSettings::default().with_limits(boxed)).unwrap();
    assert!(matches!(
        tight.plan(&PaperTask::T1.task(0.44), PlanModel::Beam),
        Err(Error::Kinematics(
            KinematicsError::OutsideJointLimits { .. }
        ))
    ));
    // travel time far too short for the limits
    let task = PaperTask::T2.task(0.05);
    let err = planner.plan(&task, PlanModel::RigidArm).unwrap_err();
    assert!(
        matches!(err, Error::Ocp(OcpError::NotConverged { .. })),
        "{err}"
    );
}

#[test]
fn both_initial_guesses_reach_the_same_optimum() {
    use beam_handling::ocp::InitialGuess;
    let task = PaperTask::T2.task(0.46);
    let mut objectives = Vec::new();
    for guess in [InitialGuess::CartesianQuintic, InitialGuess::JointQuintic] {
        let settings = OcpSettings::default()
            .with_hessian(HessianMode::Exact)
            .with_initial_guess(guess);
        let plan = Planner::panda(settings)
            .unwrap()
            .plan(&task, PlanModel::Beam)
            .unwrap();
        objectives.push(plan.stats.objective);
    }
    assert_relative_eq!(objectives[0], objectives[1], max_relative = 1e-7);
}

#[test]
fn time_grid_rule_and_its_error() {
    let g = TimeGrid::new(0.44, 0.01).unwrap();
    assert_eq!(g.intervals(), 44);
    assert_eq!(TimeGrid::new(0.03, 0.01).unwrap().intervals(), 3);
    for (tf, nearest) in [(0.445, 0.45), (0.02, 0.03), (f64::NAN, 0.03), (-1.0, 0.03)] {
        match TimeGrid::new(tf, 0.01) {
            Err(OcpError::TravelTimeGrid {
                travel_time,
                step,
                nearest: n,
            }) => {
                assert!(travel_time.to_bits() == tf.to_bits() && step == 0.01);
                assert_relative_eq!(n, nearest, max_relative = 1e-12);
            }
            other => panic!("t_f = {tf}: {other:?}"),
        }
    }
    assert!(matches!(
        TimeGrid::from_intervals(2, 0.01),
        Err(OcpError::TravelTimeGrid { .. })
    ));
    assert!(matches!(
        TimeGrid::new(0.44, 0.0),
        Err(OcpError::InvalidSettings(_))
    ));
    assert_eq!(TimeGrid::snap(0.4449, 0.01).unwrap().intervals(), 44);
    // the planner applies the same rule
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    assert!(matches!(
        planner.grid(&PaperTask::T1.task(0.445)),
        Err(OcpError::TravelTimeGrid { .. })
    ));
}

#[test]
fn settings_are_validated_when_the_planner_is_built() {
    let bad = [
        OcpSettings::default().with_step(0.0),
        OcpSettings::default().with_step(f64::NAN),
        OcpSettings::default().with_substeps(0),
        OcpSettings::default().with_beam(beam_handling::model::BeamParams {
            omega_n: -1.0,
            ..beam_handling::model::BeamParams::estimated()
        }),
    ];
    for settings in bad {
        assert!(settings.validate(7).is_err());
        assert!(Planner::panda(settings).is_err());
    }
    let mut w = beam_handling::ocp::Weights::default();
    w.rho = -1.0;
    let settings = OcpSettings::default().with_weights(w);
    assert!(matches!(
        settings.validate(7),
        Err(Error::Ocp(OcpError::InvalidSettings(_)))
    ));
    let mut d = beam_handling::ocp::Derating::default();
    d.acceleration_margin = 1e9;
    assert!(OcpSettings::default().with_derating(d).validate(7).is_err());
    // one Hessian setting, exact by default
    assert_eq!(OcpSettings::default().ipopt.hessian, HessianMode::Exact);
    assert_eq!(
        beam_handling::ocp::parse_hessian("limited-memory").unwrap(),
        HessianMode::LimitedMemory
    );
    assert!(beam_handling::ocp::parse_hessian("bfgs").is_err());
}

/// Executing an optimum gives what the fused plan-and-simulate gave: the
/// same 1 kHz simulation (re-done here by hand with the simulator) and the
/// same residual.
#[test]
fn execution_of_an_optimum_matches_a_direct_simulation() {
    use beam_handling::execution::{Plant, execute, residual_about, simulate};
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let task = PaperTask::T1.task(0.44);
    let optimum = planner.plan(&task, PlanModel::Beam).unwrap();
    let setup = planner.setup_model().unwrap();
    let options = SimulationOptions::default();
    let run = execute(
        &optimum,
        &Plant::Setup(setup.clone()),
        &planner.settings().limits,
        &options,
    )
    .unwrap();
    let x0 = setup.rest_state(&task.q0).unwrap();
    let sim = simulate(&setup, &x0, &optimum.controls, 0.01, &options).unwrap();
    assert_eq!(sim.states, run.simulation.states);
    let end = sim.motion_end;
    assert_eq!(end, 440);
    assert_eq!(run.trajectory.len(), end + 1);
    // θ* at q(t_f) (the fused plan's rule) and at the last sample (the
    // execution's, which also suits a lagging plant that creeps after t_f)
    // differ only by the drift of the solver's q̇_N ≈ 0 over the settle time.
    let q_tf: Vec<f64> = (0..7).map(|j| sim.states[(end, j)]).collect();
    let at_tf = residual_about(&sim, 7, setup.equilibrium_at(&q_tf).unwrap()).unwrap();
    assert!((run.residual.integral_abs - at_tf.integral_abs).abs() < 1e-10);
    let last = sim.len() - 1;
    let q_end: Vec<f64> = (0..7).map(|j| sim.states[(last, j)]).collect();
    let at_end = residual_about(&sim, 7, setup.equilibrium_at(&q_end).unwrap()).unwrap();
    assert!((run.residual.integral_abs - at_end.integral_abs).abs() <= 1e-12);
    assert_eq!(run.theta_tf, sim.states[(end, 7)]);
    assert!(run.is_within_limits());
    assert_eq!(
        run.limit_usage,
        run.trajectory
            .check_limits(&planner.settings().limits)
            .unwrap()
    );
}

/// The result types serialise with serde: a solve's statistics (the status as
/// Ipopt names it) and an execution's residual, with the fields' values.
#[test]
fn stats_and_residual_serialise_to_json() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let p = plan(&planner, &PaperTask::T1.task(0.44), PlanModel::RigidArm);
    let stats = serde_json::to_value(p.stats).unwrap();
    assert_eq!(stats["status"], "Solve_Succeeded");
    assert_eq!(stats["iterations"], p.stats.iterations as u64);
    assert_eq!(stats["objective"].as_f64(), Some(p.stats.objective));
    assert_eq!(
        stats["constraint_violation"].as_f64(),
        Some(p.stats.constraint_violation)
    );
    let timings = &stats["timings"];
    for key in ["build", "solve", "callbacks"] {
        assert!(timings[key].as_f64().is_some_and(|t| t >= 0.0), "{key}");
    }
    assert_eq!(timings["solve"].as_f64(), Some(p.stats.timings.solve));

    let r = p.execution.residual;
    let residual = serde_json::to_value(r).unwrap();
    let obj = residual.as_object().unwrap();
    let mut keys: Vec<&str> = obj.keys().map(String::as_str).collect();
    keys.sort_unstable();
    assert_eq!(keys, ["integral_abs", "peak_abs", "theta_eq"]);
    assert_eq!(residual["theta_eq"].as_f64(), Some(r.theta_eq));
    assert_eq!(residual["integral_abs"].as_f64(), Some(r.integral_abs));
    assert_eq!(residual["peak_abs"].as_f64(), Some(r.peak_abs));
    assert!(r.integral_abs > 0.0);
    // Limit usage and kinds serialise too (fractions per joint).
    let usage = serde_json::to_value(&p.execution.limit_usage).unwrap();
    assert_eq!(usage["velocity"].as_array().unwrap().len(), 7);
    assert_eq!(
        serde_json::to_value(beam_handling::execution::LimitKind::Jerk).unwrap(),
        "Jerk"
    );
}

/// `write_solution_csv`: header `t, q, dq, u`, one row per node with the
/// states as solved, and NaN for the u of the last node.
#[test]
fn solution_csv_has_one_row_per_node() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let p = plan(&planner, &PaperTask::T1.task(0.44), PlanModel::RigidArm);
    let dir = scratch::scratch("solution");
    let path = dir.path().join("solution.csv");
    p.write_solution_csv(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 7 + 7 + 7);
    assert_eq!(
        (header[0], header[1], header[8], header[15]),
        ("t", "q1", "dq1", "u1")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), p.states.nrows());
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], p.grid.time(k));
        for i in 0..14 {
            assert_eq!(r[1 + i], p.states[(k, i)], "row {k} state {i}");
        }
    }
    assert_eq!(rows[0][15], p.controls[(0, 0)]);
    assert!(rows.last().unwrap()[15..].iter().all(|u| u.is_nan()));
    let e = p
        .write_solution_csv(dir.path().join("no_such_dir").join("s.csv"))
        .unwrap_err();
    assert!(
        matches!(e, OcpError::Io { .. }) && e.to_string().contains("no_such_dir"),
        "{e}"
    );
}
