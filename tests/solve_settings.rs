//! Solver settings of issue 11: the wall-time budget and its status, the
//! barrier update and the aOCP start (same optimum as the paper's start),
//! and the checks of their values.

use beam_handling::Error;
use beam_handling::ocp::{InitialGuess, OcpError, OcpSettings, PaperTask, PlanModel, Planner};
use beam_handling::solver::ipopt::{IpoptOptions, IpoptSolver, MuStrategy, SolveStatus};
use beam_handling::solver::{Nlp, SolverError};
use std::time::{Duration, Instant};

#[path = "common/hs071.rs"]
#[allow(dead_code)] // the shared module also serves tests/ipopt.rs
mod hs071;
use hs071::Hs071;

fn planner(settings: OcpSettings) -> Planner {
    Planner::panda(settings).unwrap()
}

#[test]
fn a_tiny_wall_time_budget_stops_the_solve_with_its_status() {
    let solver = IpoptSolver::new(IpoptOptions {
        max_wall_time: Some(1e-9),
        ..IpoptOptions::default()
    })
    .unwrap();
    let mut nlp = Hs071::default();
    let s = solver.solve(&mut nlp).unwrap();
    assert_eq!(s.status, SolveStatus::MaximumWallTimeExceeded);
    assert!(!s.status.is_success());
    assert_eq!(s.iterations, 0);
    // The iterate is reported as for any unfinished solve.
    assert_eq!(s.x.len(), 4);
    assert!(s.objective.is_finite());
    assert!(matches!(
        s.require_success(),
        Err(SolverError::Unsuccessful {
            status: SolveStatus::MaximumWallTimeExceeded,
            iterations: 0,
            ..
        })
    ));

    // A generous budget changes nothing.
    let roomy = IpoptSolver::new(IpoptOptions {
        max_wall_time: Some(60.0),
        ..IpoptOptions::default()
    })
    .unwrap();
    let s = roomy.solve(&mut Hs071::default()).unwrap();
    assert_eq!(s.status, SolveStatus::SolveSucceeded);
    assert!((s.objective - hs071::HS071_F).abs() < 1e-6);
}

#[test]
fn a_spent_budget_ends_a_plan_with_the_iterate_and_a_typed_error() {
    let task = PaperTask::T3.task(0.81);
    for guess in [InitialGuess::CartesianQuintic, InitialGuess::RigidOptimum] {
        let p = planner(
            OcpSettings::default()
                .with_initial_guess(guess)
                .with_max_wall_time(Some(1e-6)),
        );
        let started = Instant::now();
        let o = p.solve(&task, PlanModel::Beam).unwrap();
        // No hang: T3 takes many iterations; the budget stops it at once.
        assert!(started.elapsed() < Duration::from_secs(30));
        assert_eq!(
            o.stats.status,
            SolveStatus::MaximumWallTimeExceeded,
            "{guess:?}"
        );
        assert_eq!(o.states.nrows(), 82);
        assert_eq!(o.controls.nrows(), 81);
        assert!(o.states.iter().all(|v| v.is_finite()));
        match p.plan(&task, PlanModel::Beam) {
            Err(Error::Ocp(OcpError::NotConverged { status, .. })) => {
                assert_eq!(status, SolveStatus::MaximumWallTimeExceeded)
            }
            other => panic!("expected NotConverged, got {other:?}"),
        }
    }
}

#[test]
fn bad_wall_time_budgets_are_refused_by_name() {
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let err = IpoptSolver::new(IpoptOptions {
            max_wall_time: Some(bad),
            ..IpoptOptions::default()
        })
        .unwrap_err();
        match err {
            SolverError::InvalidOption { name, reason } => {
                assert_eq!(name, "max_wall_time");
                assert!(reason.contains("finite and > 0"), "{reason}");
            }
            other => panic!("{bad}: expected InvalidOption, got {other:?}"),
        }
        // Through the planner: the solve fails with the same typed error.
        let p = planner(OcpSettings::default().with_max_wall_time(Some(bad)));
        let err = p
            .solve(&PaperTask::T1.task(0.44), PlanModel::Beam)
            .unwrap_err();
        assert!(
            matches!(err, Error::Solver(SolverError::InvalidOption { ref name, .. }) if name == "max_wall_time"),
            "{err:?}"
        );
    }
}

#[test]
fn ipopt_3_11_knows_the_barrier_options_and_refuses_unknown_values() {
    let mut o = IpoptOptions {
        mu_strategy: MuStrategy::Adaptive,
        ..IpoptOptions::default()
    };
    o.set_str("mu_oracle", "quality-function");
    o.set_str("adaptive_mu_globalization", "obj-constr-filter");
    IpoptSolver::new(o.clone()).unwrap();
    o.set_str("mu_oracle", "no-such-oracle");
    assert!(matches!(
        IpoptSolver::new(o).unwrap_err(),
        SolverError::OptionRejected { ref name, .. } if name == "mu_oracle"
    ));
}

/// Every start and barrier update reaches the same optimum (the objective to
/// 1e-8 relative), and an aOCP start reports its own solve and counts it.
#[test]
fn every_start_and_barrier_reaches_the_same_optimum() {
    let task = PaperTask::T1.task(0.44);
    let reference = planner(
        OcpSettings::default()
            .with_initial_guess(InitialGuess::CartesianQuintic)
            .with_mu_strategy(MuStrategy::Monotone),
    )
    .plan(&task, PlanModel::Beam)
    .unwrap();
    assert!(reference.stats.start.is_none());
    for guess in [InitialGuess::CartesianQuintic, InitialGuess::RigidOptimum] {
        for mu in [MuStrategy::Monotone, MuStrategy::Adaptive] {
            let p = planner(
                OcpSettings::default()
                    .with_initial_guess(guess)
                    .with_mu_strategy(mu),
            );
            let o = p.plan(&task, PlanModel::Beam).unwrap();
            let rel = (o.stats.objective - reference.stats.objective).abs()
                / reference.stats.objective.abs();
            assert!(rel < 1e-8, "{guess:?} {mu:?}: relative change {rel:e}");
            let dx = (&o.states - &reference.states).amax();
            assert!(dx < 1e-5, "{guess:?} {mu:?}: states differ by {dx:e}");
            match (guess, o.stats.start) {
                (InitialGuess::RigidOptimum, Some(start)) => {
                    assert!(start.status.is_success());
                    assert!(start.iterations > 0);
                    assert_eq!(o.stats.iterations, o.solution.iterations + start.iterations);
                    assert!(o.stats.timings.solve >= start.timings.solve);
                }
                (InitialGuess::RigidOptimum, None) => panic!("the aOCP start is not reported"),
                (_, start) => {
                    assert!(start.is_none());
                    assert_eq!(o.stats.iterations, o.solution.iterations);
                }
            }
        }
    }
}

/// The aOCP start has no shooting gaps: its dynamics (and terminal)
/// constraints hold, its controls are the aOCP's, and the beam swings.
#[test]
fn the_aocp_start_closes_every_shooting_gap() {
    let task = PaperTask::T2.task(0.55);
    let p = planner(OcpSettings::default());
    let mut nlp = p.build_beam(&task).unwrap();
    let rigid = p.start_from_rigid(&task, &mut nlp).unwrap();
    assert!(rigid.is_converged());
    let (nv, m) = (nlp.num_variables(), nlp.num_constraints());
    let mut x = vec![0.0; nv];
    nlp.initial_point(&mut x);
    let (mut g, mut lo, mut hi) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    assert!(nlp.constraints(&x, true, &mut g));
    nlp.constraint_bounds(&mut lo, &mut hi);
    let mut equalities = 0;
    for i in 0..m {
        if lo[i] == hi[i] {
            equalities += 1;
            assert!(
                (g[i] - lo[i]).abs() < 1e-6,
                "row {i}: gap {:e}",
                g[i] - lo[i]
            );
        }
    }
    assert!(equalities >= 55 * 16, "{equalities} equality rows");
    let l = nlp.layout().clone();
    let n = l.state.n;
    for k in 0..l.intervals {
        for j in 0..n {
            assert_eq!(x[l.u(k) + j], rigid.controls[(k, j)]);
        }
    }
    let theta: Vec<f64> = (0..=l.intervals).map(|k| x[l.x(k) + n]).collect();
    let swing = theta.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - theta.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(
        swing > 1e-3,
        "the beam does not move in the start: {swing:e} rad"
    );
}
