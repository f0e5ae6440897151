//! The OCP (11) and the aOCP against independent CasADi + Ipopt optima
//! (`tests/data/`), the paper's nine tasks, and bad tasks.

use approx::assert_relative_eq;
use beam_handling::kinematics::{Chain, FrameKinematics, KinematicsError, Limits};
use beam_handling::model::BeamAcceleration;
use beam_handling::ocp::{
    HessianMode, OcpError, OcpSettings, PaperTask, Plan, PlanModel, Planner, Target,
    TargetOrientation, Task,
};
use nalgebra::{DMatrix, Vector3};

#[path = "common/data.rs"]
mod data;

/// A planner on the authors' URDF (frame `pendulum_rod`) with its position limits, as the reference used.
fn authors_planner(hessian: HessianMode, acceleration: BeamAcceleration) -> Planner {
    let chain = Chain::from_urdf_file(data::authors_urdf(), "panda_link0", "pendulum_rod")
        .expect("authors' URDF loads");
    let panda = Limits::panda();
    let limits = chain
        .urdf_limits()
        .with_acceleration_and_jerk(panda.acceleration, panda.jerk)
        .unwrap();
    Planner::new(
        chain,
        OcpSettings {
            hessian,
            acceleration,
            limits,
            ..OcpSettings::default()
        },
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
        plan.status.is_success(),
        "status {}",
        plan.status.ipopt_name()
    );
    assert_relative_eq!(plan.objective, objective, max_relative = 1e-6);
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
    let plan = planner
        .plan(&PaperTask::T1.task(0.44), PlanModel::Beam)
        .unwrap();
    check_against_reference(&plan, "T1_OCP_N44_classical.csv", 33416.244415594);
    assert!(
        plan.residual.integral_abs < 1e-5,
        "residual {}",
        plan.residual.integral_abs
    );
}

#[test]
fn t1_ocp_spatial_matches_reference_limited_memory() {
    let planner = authors_planner(HessianMode::LimitedMemory, BeamAcceleration::Spatial);
    let plan = planner
        .plan(&PaperTask::T1.task(0.44), PlanModel::Beam)
        .unwrap();
    check_against_reference(&plan, "T1_OCP_N44_spatial.csv", 33393.882715);
}

#[test]
fn t1_aocp_matches_reference_limited_memory() {
    let planner = authors_planner(HessianMode::LimitedMemory, BeamAcceleration::Classical);
    let plan = planner
        .plan(&PaperTask::T1.task(0.44), PlanModel::RigidArm)
        .unwrap();
    check_against_reference(&plan, "T1_aOCP_N44.csv", 28568.935938);
    // the rigid plan executed on the beam model rings (reference: ≈ 0.31 rad·s)
    assert_relative_eq!(plan.residual.integral_abs, 0.31, max_relative = 0.05);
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
        let plan = planner
            .plan(&PaperTask::T1.task(0.44), PlanModel::Beam)
            .unwrap();
        assert_eq!(
            plan.solution.hessian,
            beam_handling::solver::ipopt::HessianApproximation::Exact
        );
        check_against_reference(&plan, file, objective);
    }
    let planner = authors_planner(HessianMode::Exact, BeamAcceleration::Classical);
    let plan = planner
        .plan(&PaperTask::T1.task(0.44), PlanModel::RigidArm)
        .unwrap();
    check_against_reference(&plan, "T1_aOCP_N44.csv", 28568.935938);
}

#[test]
fn warm_start_with_new_beam_parameters_reaches_the_cold_optimum() {
    use beam_handling::model::BeamParams;
    let planner = Planner::panda(OcpSettings {
        hessian: HessianMode::Exact,
        ..OcpSettings::default()
    })
    .unwrap();
    let task = PaperTask::T1.task(0.44);
    let mut nlp = planner.build_beam(&task).unwrap();
    let first = planner
        .solve_and_evaluate(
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
        .unwrap();
    let cold = other.plan(&task, PlanModel::Beam).unwrap();
    assert_relative_eq!(warm.objective, cold.objective, max_relative = 1e-6);
    assert!(
        warm.residual.integral_abs < 1e-4,
        "{}",
        warm.residual.integral_abs
    );
    // the new parameters change the optimum, so this is a real re-solve
    assert!((warm.objective - first.objective).abs() > 1.0);
    eprintln!(
        "warm start: {} iterations vs {} cold (first solve {})",
        warm.iterations, cold.iterations, first.iterations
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
        let rigid = planner.plan(&rigid_task, PlanModel::RigidArm).unwrap();
        assert!(terminal_errors(&planner, &rigid_task, &rigid) < 1e-6);
        for tf in tfs {
            let task = task_kind.task(tf);
            let plan = planner
                .plan(&task, PlanModel::Beam)
                .unwrap_or_else(|e| panic!("{} {tf}: {e}", task.name));
            assert!(plan.status.is_success());
            assert!(
                terminal_errors(&planner, &task, &plan) < 1e-6,
                "{} {tf}",
                task.name
            );
            let last = plan.states.nrows() - 1;
            assert!((plan.states[(last, 7)] - plan.residual.theta_eq).abs() < 1e-6);
            let ratio = plan.residual.integral_abs / rigid.residual.integral_abs;
            assert!(
                ratio < 0.01,
                "{} t_f = {tf}: OCP leaves {:.3} % of the aOCP's vibration",
                task.name,
                100.0 * ratio
            );
            // the 1 kHz trajectory passed the limit check inside plan(); usage is below 100 %
            assert!(plan.limit_usage.velocity.iter().all(|&u| u <= 1.0));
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
        Err(OcpError::NonFinite { .. })
    ));
    // wrong length
    let mut task = PaperTask::T1.task(0.44);
    task.q0.pop();
    assert!(matches!(
        planner.plan(&task, PlanModel::Beam),
        Err(OcpError::WrongLength { .. })
    ));
    // travel time not on the grid / non-positive
    assert!(matches!(
        planner.plan(&PaperTask::T1.task(0.445), PlanModel::Beam),
        Err(OcpError::TravelTimeGrid { .. })
    ));
    assert!(matches!(
        planner.plan(&PaperTask::T1.task(-1.0), PlanModel::Beam),
        Err(OcpError::InvalidTask(_))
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
        Err(OcpError::Kinematics(
            KinematicsError::UnreachablePose { .. }
        ))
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
    let tight = Planner::panda(OcpSettings {
        limits: boxed,
        ..OcpSettings::default()
    })
    .unwrap();
    assert!(matches!(
        tight.plan(&PaperTask::T1.task(0.44), PlanModel::Beam),
        Err(OcpError::Kinematics(
            KinematicsError::OutsideJointLimits { .. }
        ))
    ));
    // travel time far too short for the limits
    let task = PaperTask::T2.task(0.05);
    let err = planner.plan(&task, PlanModel::RigidArm).unwrap_err();
    assert!(
        matches!(
            err,
            OcpError::Infeasible { .. } | OcpError::SolveFailed { .. }
        ),
        "{err}"
    );
}

#[test]
fn both_initial_guesses_reach_the_same_optimum() {
    use beam_handling::ocp::InitialGuess;
    let task = PaperTask::T2.task(0.46);
    let mut objectives = Vec::new();
    for guess in [InitialGuess::CartesianQuintic, InitialGuess::JointQuintic] {
        let settings = OcpSettings {
            hessian: HessianMode::Exact,
            initial_guess: guess,
            ..OcpSettings::default()
        };
        let plan = Planner::panda(settings)
            .unwrap()
            .plan(&task, PlanModel::Beam)
            .unwrap();
        objectives.push(plan.objective);
    }
    assert_relative_eq!(objectives[0], objectives[1], max_relative = 1e-7);
}
