//! The Riccati interior point against Ipopt on the paper's OCPs: the nine
//! (task, t_f) cases of Table II, the three aOCPs at the shortest times, and
//! the spatial beam acceleration on two tasks (Table II runs the classical
//! one). Each case is solved once by each backend; the cases of a test share
//! one planner. Both run with their defaults, which relax every bound by
//! 1e-8 relative (Ipopt's `bound_relax_factor`,
//! [`IpmOptions::bound_relax_factor`]), so both solve the same NLP.

use std::time::Instant;

use beam_handling::model::{BeamAcceleration, Dynamics};
use beam_handling::ocp::{OcpNlp, OcpSettings, PaperTask, PlanModel, Planner};
use beam_handling::solver::Nlp;
use beam_handling::solver::riccati::{
    IpmCorrector, IpmOptions, IpmSolution, IpmSolver, IpmStatus, OcpStages,
};

/// One case solved by both backends.
struct Case {
    name: String,
    ipopt_iterations: usize,
    ipopt_objective: f64,
    riccati: IpmSolution,
    /// The transcription's objective at the Riccati solution's variables
    /// (projected into the bounds, as Ipopt's are), the same measure as
    /// Ipopt's.
    riccati_objective: f64,
    /// max |x_k − x_k,Ipopt| over the states of every stage.
    dx: f64,
    /// max |u_k − u_k,Ipopt| over the controls.
    du: f64,
}

impl Case {
    fn relative_objective_error(&self) -> f64 {
        (self.riccati_objective - self.ipopt_objective).abs() / self.ipopt_objective.abs().max(1.0)
    }
}

fn solve_both<D: Dynamics + Clone>(
    planner: &Planner,
    name: &str,
    task: &beam_handling::ocp::Task,
    model: PlanModel,
    nlp: OcpNlp<D>,
) -> Case {
    solve_both_with(planner, name, task, model, nlp, IpmOptions::default())
}

/// [`solve_both`] with the interior point's `options`.
fn solve_both_with<D: Dynamics + Clone>(
    planner: &Planner,
    name: &str,
    task: &beam_handling::ocp::Task,
    model: PlanModel,
    mut nlp: OcpNlp<D>,
    options: IpmOptions,
) -> Case {
    let mut stages = OcpStages::new(planner, task, &nlp).unwrap();
    let reference = planner
        .solve_nlp(task, model, &mut nlp, Instant::now(), None)
        .unwrap();
    assert!(
        reference.stats.status.is_success(),
        "{name}: Ipopt {:?}",
        reference.stats.status
    );
    let mut ipm = IpmSolver::new(&stages, options).unwrap();
    let riccati = ipm.solve(&mut stages).unwrap();
    let x = stages.nlp_variables(&riccati);
    let riccati_objective = nlp.objective(&x, true).unwrap();
    // The measure is the states; the controls are reported apart
    // (near a flat direction an acceptable stop leaves them less settled).
    let layout = nlp.layout();
    let is_state = |i: usize| {
        (0..=layout.intervals).any(|k| (layout.x(k)..layout.x(k) + layout.nx()).contains(&i))
    };
    let (mut dx, mut du) = (0.0_f64, 0.0_f64);
    for (i, (a, b)) in x.iter().zip(&reference.solution.x).enumerate() {
        let gap = (a - b).abs();
        if is_state(i) {
            dx = dx.max(gap);
        } else {
            du = du.max(gap);
        }
    }
    let case = Case {
        name: name.to_owned(),
        ipopt_iterations: reference.stats.iterations,
        ipopt_objective: reference.stats.objective,
        riccati,
        riccati_objective,
        dx,
        du,
    };
    eprintln!(
        "{}: Ipopt {} iterations, Riccati {} ({:?}, {} regularised); f {:.12e} vs {:.12e} \
         (rel {:.1e}); max |dx| {:.1e}, max |du| {:.1e}; {:?}",
        case.name,
        case.ipopt_iterations,
        case.riccati.iterations,
        case.riccati.status,
        case.riccati.regularised_iterations,
        case.riccati_objective,
        case.ipopt_objective,
        case.relative_objective_error(),
        case.dx,
        case.du,
        case.riccati.timings
    );
    case
}

/// Every case converged (solved or acceptable, as Ipopt's success) to
/// Ipopt's optimum: objective within 1e-10 relative (the issue asks 1e-8;
/// the two solve the same relaxed NLP and agree to about 2e-11), states
/// within 1e-6, controls within 1e-4;
/// and the time split and work counts of every solve are consistent.
fn assert_same_optima(cases: &[Case]) {
    for c in cases {
        let t = c.riccati.timings;
        let parts = [t.evaluation, t.kkt, t.line_search];
        assert!(
            parts.iter().all(|&p| p >= 0.0) && parts.iter().sum::<f64>() <= t.total,
            "{}: time split {t:?}",
            c.name
        );
        assert!(t.evaluation > 0.0 && t.kkt > 0.0, "{}: {t:?}", c.name);
        // First derivatives only at accepted iterates: one pass per iterate
        // 0..=iterations, and where an unreliable step is undone the rejected
        // iterate (not counted in `iterations`) and the restored one again;
        // a Hessian pass per Newton step, none at the final iterate (one
        // more where the undone step's is counted).
        let n = c.riccati.counts;
        assert!(
            n.derivatives <= c.riccati.iterations + 3
                && (c.riccati.iterations..=c.riccati.iterations + 1).contains(&n.hessians)
                && n.hessians < n.derivatives
                && n.values > c.riccati.iterations,
            "{}: {n:?} after {} iterations",
            c.name,
            c.riccati.iterations
        );
    }
    let bad: Vec<String> = cases
        .iter()
        .filter(|c| {
            !c.riccati.status.is_success()
                || c.relative_objective_error() > 1e-10
                || c.dx > 1e-6
                || c.du > 1e-4
        })
        .map(|c| {
            format!(
                "{}: {:?} after {} iterations, objective rel. error {:.1e}, max |dx| {:.1e}, \
                 max |du| {:.1e}",
                c.name,
                c.riccati.status,
                c.riccati.iterations,
                c.relative_objective_error(),
                c.dx,
                c.du
            )
        })
        .collect();
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// Every case but those named in `acceptable` ended Solved (tol met, not
/// only the acceptable level).
fn assert_solved(cases: &[Case], acceptable: &[&str]) {
    let bad: Vec<String> = cases
        .iter()
        .filter(|c| c.riccati.status != IpmStatus::Solved && !acceptable.contains(&c.name.as_str()))
        .map(|c| {
            format!(
                "{}: {:?} after {} iterations",
                c.name, c.riccati.status, c.riccati.iterations
            )
        })
        .collect();
    assert!(bad.is_empty(), "not Solved: {}", bad.join("; "));
}

fn beam_cases(planner: &Planner, task: PaperTask, times: &[f64]) -> Vec<Case> {
    times
        .iter()
        .map(|&tf| {
            let t = task.task(tf);
            let nlp = planner.build_beam(&t).unwrap();
            solve_both(planner, &format!("{task:?} {tf}"), &t, PlanModel::Beam, nlp)
        })
        .collect()
}

/// The planner of `settings`.
fn planner(settings: OcpSettings) -> Planner {
    Planner::panda(settings).unwrap()
}

fn table_ii(task: PaperTask) {
    let planner = planner(OcpSettings::default());
    let cases = beam_cases(&planner, task, &task.travel_times());
    assert_same_optima(&cases);
    assert_solved(&cases, &[]);
}

#[test]
fn table_ii_t1_reaches_ipopts_optima() {
    table_ii(PaperTask::T1);
}

#[test]
fn table_ii_t2_reaches_ipopts_optima() {
    table_ii(PaperTask::T2);
}

#[test]
fn table_ii_t3_reaches_ipopts_optima() {
    table_ii(PaperTask::T3);
}

#[test]
fn aocps_at_the_shortest_times_reach_ipopts_optima() {
    let planner = planner(OcpSettings::default());
    let cases: Vec<Case> = PaperTask::ALL
        .iter()
        .map(|&task| {
            let tf = task.travel_times()[0];
            let t = task.task(tf);
            let nlp = planner.build_rigid(&t).unwrap();
            solve_both(
                &planner,
                &format!("aOCP {task:?} {tf}"),
                &t,
                PlanModel::RigidArm,
                nlp,
            )
        })
        .collect();
    assert_same_optima(&cases);
    assert_solved(&cases, &[]);
}

/// The T3 aOCP at its shortest time solved by both backends, the interior
/// point with `options`.
fn t3_aocp(planner: &Planner, name: &str, options: IpmOptions) -> Case {
    let t = PaperTask::T3.task(0.81);
    let nlp = planner.build_rigid(&t).unwrap();
    solve_both_with(planner, name, &t, PlanModel::RigidArm, nlp, options)
}

/// Every corrector setting, the plain Newton step included, reaches Ipopt's
/// optimum and ends Solved (the free mode's filter test takes the full steps
/// near the T3 aOCP's optimum that the merit alone blocked).
#[test]
fn every_corrector_setting_reaches_ipopts_optima() {
    let planner = planner(OcpSettings::default());
    let mut cases = Vec::new();
    for (corrector, skip) in [
        (IpmCorrector::None, false),
        (IpmCorrector::Affine, false),
        (IpmCorrector::Affine, true),
        (IpmCorrector::AffineBacktracking, true),
    ] {
        let options = IpmOptions {
            corrector,
            skip_corr_in_monotone_mode: skip,
            ..IpmOptions::default()
        };
        let t = PaperTask::T1.task(0.44);
        let nlp = planner.build_beam(&t).unwrap();
        let name = format!("T1 0.44 {corrector:?} skip {skip}");
        cases.push(solve_both_with(
            &planner,
            &name,
            &t,
            PlanModel::Beam,
            nlp,
            options.clone(),
        ));
        let name = format!("aOCP T3 0.81 {corrector:?} skip {skip}");
        cases.push(t3_aocp(&planner, &name, options));
    }
    assert_same_optima(&cases);
    assert_solved(&cases, &[]);
    // The corrector takes its step on most iterations.
    for c in &cases {
        let n = c.riccati.counts;
        assert!(
            n.solves >= n.factorisations.min(c.riccati.iterations),
            "{}: {n:?}",
            c.name
        );
        if c.name.contains("None") {
            assert_eq!(n.corrected_steps, 0, "{}", c.name);
        } else {
            assert!(
                2 * n.corrected_steps > c.riccati.iterations,
                "{}: {n:?} in {} iterations",
                c.name,
                c.riccati.iterations
            );
        }
    }
}

/// The T3 aOCP, whose last iterations sit at the round-off level of the
/// constraints, converges in a few iterations whatever path the barrier
/// update takes there: over corrector settings and monotone-mode starts
/// ([`IpmOptions::adaptive_mu_monotone_init_factor`]) that shift the
/// iterates by their last bits, it ends Solved at Ipopt's optimum within
/// twice Ipopt's iterations. (With the ℓ1 merit alone in the free mode the
/// line search there cut the primal step to a tiny fraction under a full
/// dual step, and some of these settings then took several times as many
/// iterations.)
#[test]
fn the_t3_aocp_converges_alike_from_every_monotone_start() {
    let planner = planner(OcpSettings::default());
    let mut cases = Vec::new();
    for (corrector, skip, factor) in [
        (IpmCorrector::Affine, true, 0.4),
        (IpmCorrector::Affine, true, 0.85),
        (IpmCorrector::Affine, false, 0.9),
        (IpmCorrector::AffineBacktracking, false, 0.4),
        (IpmCorrector::AffineBacktracking, false, 0.85),
    ] {
        let options = IpmOptions {
            corrector,
            skip_corr_in_monotone_mode: skip,
            adaptive_mu_monotone_init_factor: factor,
            ..IpmOptions::default()
        };
        let name = format!("aOCP T3 0.81 {corrector:?} skip {skip} monotone init {factor}");
        cases.push(t3_aocp(&planner, &name, options));
    }
    assert_same_optima(&cases);
    assert_solved(&cases, &[]);
    for c in &cases {
        assert!(
            c.riccati.iterations <= 2 * c.ipopt_iterations,
            "{}: {} iterations against Ipopt's {}",
            c.name,
            c.riccati.iterations,
            c.ipopt_iterations
        );
    }
}

#[test]
fn spatial_beam_acceleration_reaches_ipopts_optima() {
    let planner = planner(OcpSettings::default().with_acceleration(BeamAcceleration::Spatial));
    let mut cases = beam_cases(&planner, PaperTask::T1, &[0.44]);
    cases.extend(beam_cases(&planner, PaperTask::T2, &[0.46]));
    assert_same_optima(&cases);
    assert_solved(&cases, &[]);
}
