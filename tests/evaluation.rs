//! Evaluation: shaping the aOCP, the Table II comparison under model mismatch,
//! the travel-time sweep and bisection, and the SVG plots (T1, exact Hessian).

use approx::assert_relative_eq;
use beam_handling::Error;
use beam_handling::evaluation::{
    CompareOptions, Comparison, EntryKind, EvaluationError, Feasibility, Mismatch, Planned,
    Progress, ShapingSpace, SweepOptions, compare, design_frequency, minimum_travel_time,
    minimum_travel_times, shape_plan, sweep, travel_time_grid, try_plan,
};
use beam_handling::execution::{Motion, Plant, residual_of};
use beam_handling::execution::{SimulationOptions, simulate};
use beam_handling::kinematics::FrameKinematics;
use beam_handling::model::BeamAcceleration;
use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner, SolverBackend, TimeGrid};
use beam_handling::shaping::{CartesianOptions, ShaperKind};
use beam_handling::solver::ipopt::HessianApproximation;
use nalgebra::Vector3;
use std::sync::OnceLock;
#[path = "common/scratch.rs"]
mod scratch;

fn planner() -> Planner {
    Planner::panda(OcpSettings::default().with_hessian(HessianApproximation::Exact))
        .expect("Panda planner")
}

/// T1's aOCP at t_f1 = 0.44 s (shared by the tests).
fn t1_aocp() -> &'static Planned {
    static PLAN: OnceLock<Box<Planned>> = OnceLock::new();
    PLAN.get_or_init(|| {
        let grid = TimeGrid::new(0.44, 0.01).unwrap();
        match try_plan(
            &planner(),
            &PaperTask::T1.task(0.44),
            PlanModel::RigidArm,
            grid,
            &SimulationOptions::default(),
        )
        .unwrap()
        {
            Feasibility::Feasible(p) => p,
            Feasibility::Infeasible(r) => panic!("T1 aOCP at 0.44 s is feasible: {r}"),
        }
    })
}

/// The T1 comparison with every mismatch (computed once).
fn t1_comparison() -> &'static Comparison {
    static C: OnceLock<Comparison> = OnceLock::new();
    C.get_or_init(|| {
        let mut options = CompareOptions::paper(PaperTask::T1);
        let progress = Progress::new(|_, _| {});
        options.progress = progress.clone();
        let c = compare(&planner(), &PaperTask::T1.task(0.44), &options).expect("T1 comparison");
        // aOCP + 4 OCPs (3 travel times and the shaper's duration) + 2 shaped
        // motions + the simulations, all finished.
        assert_eq!(progress.counts(), (8, 8));
        c
    })
}

#[cfg(feature = "plot")]
fn out_dir(name: &str) -> std::path::PathBuf {
    let d = scratch::shared("evaluation").join(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn joint_space_zv_removes_most_of_the_aocp_vibration() {
    let planner = planner();
    let task = PaperTask::T1.task(0.44);
    let aocp = t1_aocp();
    let omega = design_frequency(&planner, &task.q0).unwrap();
    // ω_lin in O3 (beam hanging down) is above the bare ω_n: gravity stiffens it.
    let setup = planner.setup_model().unwrap();
    let expected = (18.57f64.powi(2) + 9.81 / 0.35).sqrt();
    assert_relative_eq!(omega, expected, max_relative = 1e-3);
    assert_relative_eq!(
        omega,
        setup.linearized_frequency_at(&task.q0).unwrap(),
        max_relative = 1e-12
    );

    let shaped = shape_plan(
        &planner,
        &aocp.execution.trajectory,
        ShaperKind::Zv,
        omega,
        ShapingSpace::Joint,
        &CartesianOptions::default(),
    )
    .unwrap();
    assert!(shaped.is_feasible(), "{:?}", shaped.infeasible_reason);
    let zeta = 0.005;
    let half_period = std::f64::consts::PI / (omega * (1.0f64 - zeta * zeta).sqrt());
    assert!((shaped.duration - 0.44 - half_period).abs() <= 0.5e-3 + 1e-9);

    // Simulate the shaped 1 kHz accelerations directly (h = dt = 1 ms),
    // independently of the evaluation's Plant::execute.
    let motion = Motion::from_trajectory(&shaped.trajectory).unwrap();
    assert_eq!(motion.step, 1e-3);
    let x0 = setup.rest_state(&task.q0).unwrap();
    let sim = simulate(
        &setup,
        &x0,
        &motion.controls,
        motion.step,
        &SimulationOptions::default(),
    )
    .unwrap();
    // The simulation reproduces the shaped positions.
    let end = sim.motion_end;
    assert_eq!(end, shaped.trajectory.len() - 1);
    for j in 0..7 {
        assert!((sim.states[(end, j)] - shaped.trajectory.position[(end, j)]).abs() < 1e-9);
    }
    let v_zv = residual_of(&setup, &sim).unwrap().integral_abs;
    let v_aocp = aocp.execution.residual.integral_abs;
    assert!(v_aocp > 0.1, "the aOCP must excite the beam: V = {v_aocp}");
    assert!(
        v_zv <= 0.1 * v_aocp,
        "joint-space ZV leaves V = {v_zv:.3e} of the aOCP's {v_aocp:.3e}"
    );

    // Plant::execute on the nominal plant agrees with both numbers.
    let nominal = Mismatch::Nominal.plant(&setup).unwrap();
    let limits = planner.settings().limits.clone();
    let e = nominal
        .execute(&motion, &limits, &SimulationOptions::default())
        .unwrap();
    assert_relative_eq!(e.residual.integral_abs, v_zv, max_relative = 1e-9);
    let plan_motion = Motion {
        q0: task.q0.clone(),
        controls: aocp.optimum.controls.clone(),
        step: aocp.optimum.grid.step(),
    };
    let e = nominal
        .execute(&plan_motion, &limits, &SimulationOptions::default())
        .unwrap();
    assert_relative_eq!(e.residual.integral_abs, v_aocp, max_relative = 1e-9);
}

/// Largest distance of the beam-frame origin along `traj` from the segment a–b, m.
fn distance_from_segment(
    planner: &Planner,
    traj: &beam_handling::execution::JointTrajectory,
    a: Vector3<f64>,
    b: Vector3<f64>,
) -> f64 {
    let mut fk = FrameKinematics::new(7);
    let mut worst = 0.0f64;
    for k in 0..traj.len() {
        let q: Vec<f64> = traj.position.row(k).iter().copied().collect();
        planner.chain().pose_jacobian(&q, &mut fk).unwrap();
        let ab = b - a;
        let s = ((fk.position - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
        worst = worst.max((a + ab * s - fk.position).norm());
    }
    worst
}

#[test]
fn cartesian_zv_keeps_the_beam_path_and_passes_the_limits() {
    let planner = planner();
    let task = PaperTask::T1.task(0.44);
    let aocp = t1_aocp();
    let omega = design_frequency(&planner, &task.q0).unwrap();
    let options = CartesianOptions::default();
    let s = shape_plan(
        &planner,
        &aocp.execution.trajectory,
        ShaperKind::Zv,
        omega,
        ShapingSpace::Cartesian,
        &options,
    )
    .unwrap();
    let (pos_err, ori_err) = s
        .tracking_error
        .expect("Cartesian shaping reports tracking");
    match &s.infeasible_reason {
        None => {
            let usage = s.limit_usage.as_ref().expect("feasible ⇒ limit usage");
            let (_, _, worst) = usage.worst();
            assert!(worst <= 1.0 + 1e-9, "worst limit use {worst}");
            s.trajectory
                .check_limits(&planner.settings().limits)
                .expect("limit check passes");
            assert!(pos_err <= options.max_position_error);
            assert!(ori_err <= options.max_orientation_error);
        }
        Some(reason) => {
            // Reported infeasible: it must really violate a check.
            let violates = s
                .trajectory
                .check_limits(&planner.settings().limits)
                .is_err()
                || pos_err > options.max_position_error
                || ori_err > options.max_orientation_error;
            assert!(
                violates,
                "reported infeasible without a violation: {reason}"
            );
            return;
        }
    }
    // The bound: ZV's amplitudes are positive, so the shaped reference is a
    // convex combination of points of the aOCP's beam path; that path lies in
    // the capsule of radius d0 around the straight segment start–goal (T1:
    // Δp = [−0.2, 0, 0] m), and a capsule is convex. Hence the shaped path
    // stays within d0 + the IK's tracking error of the segment.
    let mut fk = FrameKinematics::new(7);
    planner.chain().pose_jacobian(&task.q0, &mut fk).unwrap();
    let a = fk.position;
    let b = a + Vector3::new(-0.2, 0.0, 0.0);
    let d0 = distance_from_segment(&planner, &aocp.execution.trajectory, a, b);
    let d = distance_from_segment(&planner, &s.trajectory, a, b);
    assert!(
        d <= d0 + pos_err + 1e-9,
        "shaped path {d:.3e} m from the segment, aOCP path {d0:.3e} m, tracking {pos_err:.3e} m"
    );
    assert!(pos_err < 1e-5, "tracking error {pos_err:.3e} m");
    // It ends at the goal.
    let last: Vec<f64> = s
        .trajectory
        .position
        .row(s.trajectory.len() - 1)
        .iter()
        .copied()
        .collect();
    planner.chain().pose_jacobian(&last, &mut fk).unwrap();
    assert!((fk.position - b).norm() < 1e-5);
}

#[test]
fn t1_comparison_table() {
    let c = t1_comparison();
    let nominal = c
        .mismatches
        .iter()
        .position(|m| *m == Mismatch::Nominal)
        .unwrap();
    assert_eq!(c.entries[0].kind, EntryKind::Aocp);
    assert!(c.entries.iter().all(|e| e.is_feasible()), "{}", c.table());
    for m in 0..c.mismatches.len() {
        let v = c.entries[0].residual[m];
        assert!(
            v.is_finite() && v > 0.05,
            "aOCP V on {} = {v}",
            c.mismatches[m]
        );
        assert_relative_eq!(c.ratio(0, m), 100.0, max_relative = 1e-12);
    }
    let ocps: Vec<usize> = (0..c.entries.len())
        .filter(|&i| c.entries[i].kind == EntryKind::Ocp)
        .collect();
    // t_f1..t_f3 and the ZV duration rounded to h.
    assert_eq!(ocps.len(), 4);
    for &i in &ocps {
        let nom = c.ratio(i, nominal);
        assert!(
            nom <= 1.0,
            "OCP at {} s: {nom} % on the planning model",
            c.entries[i].travel_time
        );
        for m in (0..c.mismatches.len()).filter(|&m| m != nominal) {
            let r = c.ratio(i, m);
            assert!(
                r.is_finite() && r > nom,
                "OCP at {} s on {}: {r} % vs nominal {nom} %",
                c.entries[i].travel_time,
                c.mismatches[m]
            );
        }
    }
    // The frequency errors hurt the OCP far more than the velocity lags here.
    let col = |m: Mismatch| c.mismatches.iter().position(|x| *x == m).unwrap();
    assert!(c.ratio(ocps[0], col(Mismatch::NaturalFrequency(1.10))) > 10.0);
    assert!(c.ratio(ocps[0], col(Mismatch::VelocityLag(0.005))) < 1.0);
    // Both shaped entries exist, the Cartesian one marked as the paper's choice.
    let shaped: Vec<_> = c
        .entries
        .iter()
        .filter(|e| matches!(e.kind, EntryKind::Shaped { .. }))
        .collect();
    assert_eq!(shaped.len(), 2);
    assert!(shaped.iter().any(|e| e.paper_choice
        && e.kind
            == EntryKind::Shaped {
                kind: ShaperKind::Zv,
                space: ShapingSpace::Cartesian
            }));
    let table = c.table();
    for m in &c.mismatches {
        assert!(table.contains(&m.to_string()), "{table}");
    }
    assert!(table.contains("ZV IS (Cartesian) *"), "{table}");
}

#[test]
fn mismatched_plants() {
    let setup = planner().setup_model().unwrap();
    let check = |m: Mismatch| match m.plant(&setup).unwrap() {
        Plant::Setup(s) => (s.pendulum.params, s.pendulum.acceleration, None),
        Plant::Lagged(l) => (
            l.pendulum.params,
            l.pendulum.acceleration,
            Some(l.time_constant),
        ),
    };
    let p = setup.pendulum.params;
    let (q, _, _) = check(Mismatch::NaturalFrequency(1.05));
    assert_relative_eq!(q.omega_n, 1.05 * p.omega_n, max_relative = 1e-15);
    assert_eq!(q.zeta, p.zeta);
    let (q, _, _) = check(Mismatch::Damping(0.5));
    assert_relative_eq!(q.zeta, 0.5 * p.zeta, max_relative = 1e-15);
    let (_, a, _) = check(Mismatch::SwappedAcceleration);
    assert_eq!(a, BeamAcceleration::Spatial);
    let (_, _, tau) = check(Mismatch::VelocityLag(0.01));
    assert_eq!(tau, Some(0.01));
    assert!(Mismatch::NaturalFrequency(f64::NAN).plant(&setup).is_err());
    assert!(Mismatch::VelocityLag(0.0).plant(&setup).is_err());
    assert_eq!(Mismatch::standard(&[0.005, 0.01, 0.02]).len(), 11);
    assert_eq!(Mismatch::group("omega", &[]).unwrap().len(), 5);
    assert_eq!(
        Mismatch::group("lag", &[0.01]).unwrap(),
        vec![Mismatch::Nominal, Mismatch::VelocityLag(0.01)]
    );
    assert!(matches!(
        Mismatch::group("bogus", &[]),
        Err(EvaluationError::InvalidOptions(_))
    ));

    // A fast velocity loop approaches the ideal plant; a slow one changes V.
    let aocp = t1_aocp();
    let motion = Motion {
        q0: PaperTask::T1.task(0.44).q0,
        controls: aocp.optimum.controls.clone(),
        step: aocp.optimum.grid.step(),
    };
    let opts = SimulationOptions::default();
    let limits = planner().settings().limits.clone();
    let v = |m: Mismatch| {
        m.plant(&setup)
            .unwrap()
            .execute(&motion, &limits, &opts)
            .unwrap()
            .residual
            .integral_abs
    };
    let nominal = v(Mismatch::Nominal);
    assert_relative_eq!(
        v(Mismatch::VelocityLag(0.001)),
        nominal,
        max_relative = 0.02
    );
    assert!((v(Mismatch::NaturalFrequency(0.9)) - nominal).abs() > 0.05 * nominal);
}

/// Searches side by side (in parallel on the re-entrant Riccati backend) give
/// what each gives alone, in the order asked; a bad bracket fails only its own.
#[test]
fn side_by_side_bisections_equal_the_searches_alone() {
    // Without the fallback and with few iterations, the infeasible N end soon.
    let mut settings = OcpSettings::default()
        .with_solver(SolverBackend::Riccati)
        .with_fallback(false);
    settings.riccati.options.max_iter = 40;
    let planner = Planner::panda(settings).unwrap();
    let task = PaperTask::T1.task(0.44);
    let searches = [
        (PlanModel::Beam, 39, 40),
        (PlanModel::Beam, 38, 40),
        (PlanModel::Beam, 10, 10),
    ];
    let together = minimum_travel_times(&planner, &task, &searches);
    assert_eq!(together.len(), 3);
    for (&(model, lo, hi), got) in searches.iter().zip(&together) {
        match (minimum_travel_time(&planner, &task, model, lo, hi), got) {
            (Ok(alone), Ok(got)) => {
                assert_eq!(got.model, model);
                assert_eq!(got.intervals, alone.intervals);
                assert_eq!(got.evaluations, alone.evaluations);
                assert_eq!(
                    got.plan.optimum.stats.objective.to_bits(),
                    alone.plan.optimum.stats.objective.to_bits()
                );
            }
            (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
            (a, b) => panic!(
                "{model:?} [{lo}, {hi}]: alone {:?}, together {:?}",
                a.is_ok(),
                b.is_ok()
            ),
        }
    }
    assert!(together[0].is_ok() && together[1].is_ok() && together[2].is_err());
}

#[test]
fn bisection_finds_the_shortest_feasible_aocp() {
    let planner = planner();
    let task = PaperTask::T1.task(0.44);
    let m = minimum_travel_time(&planner, &task, PlanModel::RigidArm, 30, 44).unwrap();
    let n = m.intervals;
    assert!(m.infeasible_below.is_some());
    assert!(m.evaluations.contains(&(n, true)));
    assert!(m.evaluations.contains(&(n - 1, false)));
    assert_relative_eq!(m.travel_time, n as f64 * 0.01, max_relative = 1e-12);
    assert_eq!(m.plan.optimum.controls.nrows(), n);
    // Independently: N − 1 is infeasible, N feasible.
    let at = |n: usize| {
        let grid = TimeGrid::from_intervals(n, 0.01).unwrap();
        try_plan(
            &planner,
            &task,
            PlanModel::RigidArm,
            grid,
            &SimulationOptions::default(),
        )
        .unwrap()
    };
    assert!(!at(n - 1).is_feasible());
    assert!(at(n).is_feasible());
    assert!((31..=44).contains(&n), "N = {n}");
    // Errors: a bad bracket, and an infeasible upper bound.
    assert!(matches!(
        minimum_travel_time(&planner, &task, PlanModel::RigidArm, 10, 10),
        Err(Error::Evaluation(EvaluationError::InvalidOptions(_)))
    ));
    assert!(matches!(
        minimum_travel_time(&planner, &task, PlanModel::RigidArm, 20, n - 1),
        Err(Error::Evaluation(
            EvaluationError::NoFeasibleTravelTime { .. }
        ))
    ));
}

#[test]
fn travel_time_grid_is_snapped_to_h() {
    let g = travel_time_grid(0.30, 0.70, 0.02, 0.01).unwrap();
    assert_eq!(g.len(), 21);
    assert_relative_eq!(g[0], 0.30, max_relative = 1e-12);
    assert_relative_eq!(g[20], 0.70, max_relative = 1e-12);
    let g = travel_time_grid(0.30, 0.31, 0.004, 0.01).unwrap();
    assert_eq!(g.len(), 2); // 0.300, 0.304→0.30 (dup), 0.308→0.31
    assert!(travel_time_grid(0.5, 0.3, 0.02, 0.01).is_err());
    assert!(travel_time_grid(0.3, 0.5, 0.0, 0.01).is_err());
    // below three intervals, points snap to N = 3 like TimeGrid::snap
    assert_eq!(travel_time_grid(0.01, 0.02, 0.01, 0.01).unwrap().len(), 1);
}

/// compare and sweep apply the one travel-time rule (TimeGrid) before any
/// solve: an off-grid t_f is refused with the nearest valid one; compare
/// takes the task's own t_f when no override is given.
#[test]
fn compare_and_sweep_use_the_time_grid_rule() {
    use beam_handling::ocp::OcpError;
    let planner = planner();
    let mut options = CompareOptions::paper(PaperTask::T1);
    options.travel_times = vec![0.445];
    let off_grid = |r: Result<_, Error>| match r {
        Err(Error::Ocp(OcpError::TravelTimeGrid { nearest, .. })) => {
            assert_relative_eq!(nearest, 0.45, max_relative = 1e-12);
        }
        Err(e) => panic!("expected TravelTimeGrid, got {e}"),
        Ok(_) => panic!("expected TravelTimeGrid, got a result"),
    };
    off_grid(compare(&planner, &PaperTask::T1.task(0.44), &options).map(|_| ()));
    options.travel_times.clear();
    off_grid(compare(&planner, &PaperTask::T1.task(0.445), &options).map(|_| ()));
    let sweep_options = SweepOptions::new(vec![0.445], ShapingSpace::Joint);
    off_grid(sweep(&planner, &PaperTask::T1.task(0.44), &sweep_options).map(|_| ()));
}

#[cfg(feature = "plot")]
fn assert_svg(path: &std::path::Path, labels: &[&str]) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        text.starts_with("<svg"),
        "{} does not start with <svg",
        path.display()
    );
    assert!(
        text.trim_end().ends_with("</svg>"),
        "{} is not closed",
        path.display()
    );
    assert_eq!(
        text.matches("<text").count(),
        text.matches("</text>").count(),
        "{}: unbalanced <text>",
        path.display()
    );
    assert!(
        !text.contains("NaN"),
        "{} contains NaN coordinates",
        path.display()
    );
    for l in labels {
        assert!(text.contains(l), "{} lacks '{l}'", path.display());
    }
}

#[cfg(feature = "plot")]
#[test]
fn comparison_plots_are_valid_svg() {
    let c = t1_comparison();
    let dir = out_dir("compare");
    let files = c.write_plots(&dir, &planner().settings().limits).unwrap();
    let name = |f: &str| dir.join(f);
    assert!(files.contains(&name("t1_theta.svg")));
    for f in [
        "t1_joints_aocp.svg",
        "t1_joints_ocp_tf1.svg",
        "t1_joints_zv_cartesian.svg",
    ] {
        assert_svg(
            &name(f),
            &[
                "joint 1",
                "joint 7",
                "hardware limits",
                "q [rad]",
                "q̇ [rad/s]",
                "q̈ [rad/s²]",
                "jerk [rad/s³]",
                "t [s]",
            ],
        );
    }
    assert_svg(
        &name("t1_theta.svg"),
        &[
            "aOCP t_f = 0.440 s",
            "OCP (11) t_f = 0.560 s",
            "ZV IS (Cartesian)",
            "θ*",
            "θ [rad]",
        ],
    );
    assert_svg(
        &name("t1_residual.svg"),
        &[
            "V / V_aOCP [%]",
            "nominal",
            "lag τ = 20 ms",
            "ZV IS (joint)",
            "aOCP = 100 %",
        ],
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn small_sweep_and_tradeoff_plot() {
    let planner = planner();
    let task = PaperTask::T1.task(0.44);
    let mut options = SweepOptions::new(vec![0.38, 0.44, 0.50], ShapingSpace::Joint);
    options.mismatches = vec![Mismatch::Nominal, Mismatch::NaturalFrequency(1.05)];
    options.shapers = vec![ShaperKind::Zv, ShaperKind::Zvd];
    let reports = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let r = reports.clone();
    options.progress = Progress::new(move |done, total| r.lock().unwrap().push((done, total)));
    let s = sweep(&planner, &task, &options).unwrap();
    assert_eq!(s.points.len(), 3);
    // One announcement of the 3 travel times, then one report per finished one.
    let mut seen = reports.lock().unwrap().clone();
    assert_eq!(seen.remove(0), (0, 3));
    seen.sort();
    assert_eq!(seen, [(1, 3), (2, 3), (3, 3)]);
    // 0.38 s is too short for both (see the bisection test), the others feasible.
    assert!(!s.points[0].aocp.is_feasible() && !s.points[0].ocp.is_feasible());
    assert!(s.points[0].ocp.residual.iter().all(|v| v.is_nan()));
    assert_eq!(s.shortest_feasible(PlanModel::RigidArm), Some(0.44));
    let zv = beam_handling::shaping::Shaper::design(ShaperKind::Zv, s.design_frequency, 0.005)
        .unwrap()
        .snap(1e-3)
        .unwrap();
    for p in &s.points[1..] {
        assert!(p.ocp.is_feasible() && p.aocp.is_feasible());
        // On the planning model the OCP leaves far less than the aOCP.
        assert!(p.ocp.residual[0] < 1e-4 * p.aocp.residual[0]);
        assert!(p.ocp.residual[1] > p.ocp.residual[0]);
        assert_relative_eq!(
            p.shaped[0].duration,
            p.travel_time + zv.shaper.duration(),
            epsilon = 1e-9
        );
        assert!(p.shaped[1].duration > p.shaped[0].duration);
        assert!(p.shaped[0].residual[0] < 0.1 * p.aocp.residual[0]);
        assert!(p.ocp.plan_seconds > 0.0 && p.ocp.solve_seconds > 0.0);
    }
    assert!(s.locked_seconds() > 0.0 && s.plan_seconds() >= s.locked_seconds());
    let table = s.table();
    assert!(table.contains("plant: ω_n +5 %"), "{table}");
    #[cfg(feature = "plot")]
    {
        let dir = out_dir("sweep");
        let file = dir.join("t1_tradeoff.svg");
        beam_handling::evaluation::plot_tradeoff(&file, &s).unwrap();
        assert_svg(
            &file,
            &[
                "OCP (11)",
                "aOCP",
                "ZV IS (joint) of the aOCP",
                "ZVD IS (joint)",
                "motion duration [s]",
                "plant: nominal",
            ],
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}

/// The evaluation does not simulate a plan on the nominal plant again: its
/// nominal entry is the execution that decided its feasibility (the same
/// `Arc`), and the other plants run the same motion.
#[test]
fn nominal_execution_is_reused_not_resimulated() {
    use beam_handling::evaluation::{Executable, execute_all, plants};
    use std::sync::Arc;
    let planner = planner();
    let aocp = t1_aocp();
    let mismatches = [Mismatch::Nominal, Mismatch::NaturalFrequency(0.9)];
    let plants = plants(&planner.setup_model().unwrap(), &mismatches).unwrap();
    let motion = Motion::from_optimum(&aocp.optimum);
    let rows = [Executable::Planned(aocp), Executable::Motion(&motion)];
    let limits = &planner.settings().limits;
    let opts = SimulationOptions::default();
    let out = execute_all(&rows, &plants, &mismatches, limits, &opts).unwrap();
    let reused = out[0][0].as_ref().unwrap();
    assert!(Arc::ptr_eq(reused, &aocp.execution));
    // A fresh nominal execution of the same motion gives the same values.
    let fresh = out[1][0].as_ref().unwrap();
    assert!(!Arc::ptr_eq(fresh, &aocp.execution));
    assert_eq!(fresh.simulation.states, aocp.execution.simulation.states);
    assert_eq!(fresh.residual, aocp.execution.residual);
    // The mismatched plant is simulated (once) and differs.
    let other = out[0][1].as_ref().unwrap();
    assert_eq!(other.residual, out[1][1].as_ref().unwrap().residual);
    assert!(other.residual.integral_abs != reused.residual.integral_abs);
    // The comparison's nominal column of the aOCP is its feasibility run's.
    let c = t1_comparison();
    let col = c
        .mismatches
        .iter()
        .position(|m| *m == Mismatch::Nominal)
        .unwrap();
    let nominal = c.entries[0].nominal.as_ref().unwrap();
    assert_eq!(nominal.residual.integral_abs, c.entries[0].residual[col]);
    assert!(
        (nominal.residual.integral_abs - aocp.execution.residual.integral_abs).abs()
            <= 1e-12 * aocp.execution.residual.integral_abs
    );
}

#[test]
fn compare_adds_robust_rows_under_every_mismatch() {
    use beam_handling::ocp::RobustSettings;
    let planner = planner();
    let mut options = CompareOptions::paper(PaperTask::T1);
    options.travel_times = vec![0.61];
    options.mismatches = vec![
        Mismatch::Nominal,
        Mismatch::NaturalFrequency(0.9),
        Mismatch::NaturalFrequency(1.1),
        Mismatch::VelocityLag(0.01),
    ];
    options.spaces.clear();
    options.ocp_at_shaper_duration = false;
    options.robust = Some(RobustSettings::band(0.1));
    let c = compare(&planner, &PaperTask::T1.task(0.61), &options).unwrap();
    let row = |kind: EntryKind| {
        let rows: Vec<_> = c.entries.iter().filter(|e| e.kind == kind).collect();
        assert_eq!(rows.len(), 1, "one {kind:?} row at 0.61 s");
        rows[0]
    };
    let (aocp, ocp, robust) = (
        row(EntryKind::Aocp),
        row(EntryKind::Ocp),
        row(EntryKind::Robust),
    );
    assert!(
        robust.infeasible_reason.is_none(),
        "{:?}",
        robust.infeasible_reason
    );
    assert_eq!(robust.travel_time, 0.61);
    assert_eq!(robust.residual.len(), 4);
    assert!(robust.residual.iter().all(|v| v.is_finite()));
    // On the nominal beam it still stops the vibration; at both band edges it
    // leaves far less than the nominal OCP.
    assert!(
        robust.residual[0] < 0.01 * aocp.residual[0],
        "{:?}",
        robust.residual
    );
    for m in [1, 2] {
        assert!(
            robust.residual[m] < 0.2 * ocp.residual[m],
            "plant {m}: robust {} vs OCP {}",
            robust.residual[m],
            ocp.residual[m]
        );
    }
    assert!(c.table().contains("robust OCP"), "{}", c.table());
}
