//! The Riccati backend behind the planner ([`SolverBackend::Riccati`]): the
//! same optima as Ipopt's through `Planner::plan`, the fallback to Ipopt and
//! its record, unconverged solves without fallback, wall-time budgets,
//! robust models, the settings it refuses, warm re-solves, concurrent
//! solves, travel-time sweeps, and `plan`/`sweep --solver riccati` on the
//! command line.

use beam_handling::Error;
use beam_handling::model::BeamParams;
use beam_handling::ocp::{
    Fallback, OcpError, OcpSettings, Optimum, PaperTask, PlanModel, Planner, RobustMethod,
    RobustSettings, ScenarioTerminal, SolverBackend, Task,
};
use beam_handling::solver::ipopt::{HessianApproximation, SolveStatus};
use beam_handling::solver::riccati::{IpmOptions, IpmStatus};
use beam_handling::solver::{Nlp, SolverError};

fn planner(settings: OcpSettings) -> Planner {
    Planner::panda(settings).unwrap()
}

fn riccati() -> OcpSettings {
    OcpSettings::default().with_solver(SolverBackend::Riccati)
}

/// Riccati options that stop after one iteration (a forced failure).
fn one_iteration() -> IpmOptions {
    IpmOptions {
        max_iter: 1,
        ..riccati().riccati.options
    }
}

/// max |a − b| over the states.
fn state_gap(a: &Optimum, b: &Optimum) -> f64 {
    assert_eq!(a.states.shape(), b.states.shape());
    (&a.states - &b.states).abs().max()
}

fn assert_same_optimum(riccati: &Optimum, ipopt: &Optimum) {
    let (f, g) = (riccati.stats.objective, ipopt.stats.objective);
    assert!(
        (f - g).abs() <= 1e-8 * g.abs(),
        "objective {f} vs Ipopt {g}"
    );
    let dx = state_gap(riccati, ipopt);
    assert!(dx <= 1e-6, "max |x − x_Ipopt| = {dx:e}");
    let du = (&riccati.controls - &ipopt.controls).abs().max();
    assert!(du.is_finite(), "controls {du}");
}

/// Ipopt with its defaults, which relax every bound by 1e-8 relative as the
/// Riccati backend's do ([`IpmOptions::bound_relax_factor`]): the same NLP.
fn default_ipopt() -> OcpSettings {
    OcpSettings::default()
}

/// Plan `task` at `t_f` with both backends: the Riccati one converges by
/// itself to Ipopt's optimum.
fn assert_riccati_reaches_ipopt(task: PaperTask, t_f: f64) {
    let task = task.task(t_f);
    let r = planner(riccati()).plan(&task, PlanModel::Beam).unwrap();
    let i = planner(default_ipopt())
        .plan(&task, PlanModel::Beam)
        .unwrap();
    assert_eq!(
        r.stats.backend,
        SolverBackend::Riccati,
        "{}: {:?}",
        task.name,
        r.stats.fallback
    );
    assert_eq!(r.stats.fallback, None, "{}", task.name);
    // Every case converges fully (as `tests/riccati_cases.rs` requires of
    // the interior point itself).
    assert_eq!(r.stats.status, SolveStatus::SolveSucceeded, "{}", task.name);
    assert_eq!(i.stats.backend, SolverBackend::Ipopt);
    assert_eq!(r.solution.lock_wait_seconds, 0.0);
    assert!(
        r.stats.constraint_violation <= 1e-6,
        "{}",
        r.stats.constraint_violation
    );
    assert!(r.stats.timings.callbacks > 0.0);
    assert!(r.stats.timings.callbacks <= r.stats.timings.solve);
    assert_same_optimum(&r, &i);
    // The interior point relaxes the bounds by 1e-8 relative; the plan is
    // projected back into them as given, as Ipopt's is.
    let nlp = planner(riccati()).build_beam(&task).unwrap();
    let n = nlp.num_variables();
    let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
    nlp.variable_bounds(&mut lo, &mut hi);
    let x = &r.solution.x;
    assert!(
        (0..n).all(|j| lo[j] <= x[j] && x[j] <= hi[j]),
        "{}: a variable outside its bounds",
        task.name
    );
    // Some bound is active, so the check is not vacuous.
    assert!(
        (0..n).any(|j| lo[j] < hi[j] && (x[j] == lo[j] || x[j] == hi[j])),
        "{}: no active bound",
        task.name
    );
    eprintln!(
        "{} {t_f} s: Riccati {} iterations {:.1} ms, Ipopt {} iterations {:.1} ms",
        task.name,
        r.stats.iterations,
        1e3 * r.stats.timings.solve,
        i.stats.iterations,
        1e3 * i.stats.timings.solve
    );
}

#[test]
fn planner_with_riccati_reaches_ipopts_optimum_on_t1() {
    assert_riccati_reaches_ipopt(PaperTask::T1, 0.44);
}

/// T3 at its shortest t_f, the hardest of Table II for the interior point.
#[test]
fn planner_with_riccati_reaches_ipopts_optimum_on_t3() {
    assert_riccati_reaches_ipopt(PaperTask::T3, 0.81);
}

/// T2 at its shortest t_f.
#[test]
fn planner_with_riccati_reaches_ipopts_optimum_on_t2() {
    assert_riccati_reaches_ipopt(PaperTask::T2, 0.46);
}

#[test]
fn planner_with_riccati_reaches_ipopts_aocp_optimum() {
    let task = PaperTask::T1.task(0.44);
    let r = planner(riccati()).plan(&task, PlanModel::RigidArm).unwrap();
    let i = planner(OcpSettings::default())
        .plan(&task, PlanModel::RigidArm)
        .unwrap();
    assert_eq!(r.stats.backend, SolverBackend::Riccati);
    assert_same_optimum(&r, &i);
}

#[test]
fn a_riccati_solve_that_fails_falls_back_to_ipopt_and_says_so() {
    let task = PaperTask::T1.task(0.44);
    let fallen = planner(riccati().with_riccati_options(one_iteration()))
        .plan(&task, PlanModel::Beam)
        .unwrap();
    let ipopt = planner(OcpSettings::default())
        .plan(&task, PlanModel::Beam)
        .unwrap();
    assert_eq!(fallen.stats.backend, SolverBackend::Ipopt);
    let Some(Fallback::NotConverged {
        status,
        iterations,
        seconds,
    }) = fallen.stats.fallback
    else {
        panic!("no fallback record: {:?}", fallen.stats.fallback);
    };
    assert_eq!(status, IpmStatus::MaxIterations);
    assert_eq!(iterations, 1);
    assert!(seconds > 0.0 && seconds <= fallen.stats.timings.solve);
    // Ipopt from the same start: its optimum, its iterations plus the attempt's.
    assert_eq!(fallen.stats.objective, ipopt.stats.objective);
    assert_eq!(state_gap(&fallen, &ipopt), 0.0);
    assert_eq!(fallen.stats.iterations, ipopt.stats.iterations + 1);
    assert!(
        fallen
            .stats
            .fallback
            .unwrap()
            .describe()
            .contains("MaxIterations"),
        "{}",
        fallen.stats.fallback.unwrap().describe()
    );
}

#[test]
fn without_fallback_an_unconverged_riccati_solve_is_reported_with_its_data() {
    let task = PaperTask::T1.task(0.44);
    let p = planner(
        riccati()
            .with_riccati_options(one_iteration())
            .with_fallback(false),
    );
    let o = p.solve(&task, PlanModel::Beam).unwrap();
    assert_eq!(o.stats.backend, SolverBackend::Riccati);
    assert_eq!(o.stats.fallback, None);
    assert_eq!(o.stats.status, SolveStatus::MaximumIterationsExceeded);
    assert_eq!(o.stats.iterations, 1);
    assert_eq!(o.states.shape(), (45, 16));
    assert_eq!(o.controls.shape(), (44, 7));
    assert!(o.states.iter().all(|v| v.is_finite()));
    assert!(o.stats.objective.is_finite() && o.stats.constraint_violation > 0.0);
    match p.plan(&task, PlanModel::Beam) {
        Err(Error::Ocp(e @ OcpError::NotConverged { .. })) => {
            let OcpError::NotConverged {
                backend, status, ..
            } = &e
            else {
                unreachable!()
            };
            assert_eq!(*backend, SolverBackend::Riccati);
            assert_eq!(*status, SolveStatus::MaximumIterationsExceeded);
            assert!(e.to_string().contains("Riccati"), "{e}");
        }
        other => panic!("expected NotConverged, got {other:?}"),
    }
}

/// The smallest budgets: spent before the first iteration.
const TINY: f64 = 1e-9;

#[test]
fn a_spent_wall_time_budget_ends_the_riccati_plan_with_its_status_and_data() {
    assert_eq!(
        IpmStatus::MaxWallTime.ipopt_equivalent(),
        SolveStatus::MaximumWallTimeExceeded
    );
    let task = PaperTask::T1.task(0.44);
    // With the fallback on or off: the plan's budget is spent, so no Ipopt
    // solve follows and the Riccati iterate is returned as it ended.
    for fallback in [false, true] {
        let p = planner(
            riccati()
                .with_max_wall_time(Some(TINY))
                .with_fallback(fallback),
        );
        let o = p.solve(&task, PlanModel::Beam).unwrap();
        assert_eq!(o.stats.backend, SolverBackend::Riccati, "{fallback}");
        assert_eq!(o.stats.fallback, None, "{fallback}");
        assert_eq!(o.stats.status, SolveStatus::MaximumWallTimeExceeded);
        assert_eq!(o.stats.iterations, 0);
        assert_eq!(o.states.shape(), (45, 16));
        assert_eq!(o.controls.shape(), (44, 7));
        assert!(o.states.iter().all(|v| v.is_finite()));
        assert!(o.controls.iter().all(|v| v.is_finite()));
        assert!(o.stats.objective.is_finite() && o.stats.constraint_violation > 0.0);
        match p.plan(&task, PlanModel::Beam) {
            Err(Error::Ocp(OcpError::NotConverged {
                backend, status, ..
            })) => {
                assert_eq!(backend, SolverBackend::Riccati);
                assert_eq!(status, SolveStatus::MaximumWallTimeExceeded);
            }
            other => panic!("expected NotConverged, got {other:?}"),
        }
    }
}

#[test]
fn a_spent_riccati_budget_falls_back_to_ipopt_with_what_is_left_of_the_plans() {
    let task = PaperTask::T1.task(0.44);
    let own_tiny = IpmOptions {
        max_wall_time: Some(TINY),
        ..riccati().riccati.options
    };
    let ipopt = planner(OcpSettings::default())
        .plan(&task, PlanModel::Beam)
        .unwrap();
    // The Riccati options' own budget is spent, the plan's (none, then a
    // generous one) is not: Ipopt takes over from the same start.
    for plan_budget in [None, Some(600.0)] {
        let fallen = planner(
            riccati()
                .with_riccati_options(own_tiny.clone())
                .with_max_wall_time(plan_budget),
        )
        .plan(&task, PlanModel::Beam)
        .unwrap();
        assert_eq!(fallen.stats.backend, SolverBackend::Ipopt);
        let Some(Fallback::NotConverged {
            status, iterations, ..
        }) = fallen.stats.fallback
        else {
            panic!("no fallback record: {:?}", fallen.stats.fallback);
        };
        assert_eq!(status, IpmStatus::MaxWallTime);
        assert_eq!(iterations, 0);
        assert_eq!(fallen.stats.objective, ipopt.stats.objective);
        assert_eq!(fallen.stats.iterations, ipopt.stats.iterations);
    }
}

#[test]
fn a_generous_wall_time_budget_changes_no_riccati_plan() {
    let task = PaperTask::T1.task(0.44);
    let free = planner(riccati()).plan(&task, PlanModel::Beam).unwrap();
    let own = IpmOptions {
        max_wall_time: Some(600.0),
        ..riccati().riccati.options
    };
    for settings in [
        riccati().with_max_wall_time(Some(600.0)),
        riccati().with_riccati_options(own),
    ] {
        let o = planner(settings).plan(&task, PlanModel::Beam).unwrap();
        assert_eq!(o.stats.backend, SolverBackend::Riccati);
        assert_eq!(o.stats.fallback, None);
        assert_eq!(o.stats.status, free.stats.status);
        assert_eq!(o.stats.iterations, free.stats.iterations);
        assert_eq!(o.stats.objective.to_bits(), free.stats.objective.to_bits());
        assert_eq!(o.states, free.states);
        assert_eq!(o.controls, free.controls);
    }
}

#[test]
fn a_malformed_plan_budget_is_ipopts_typed_error_with_riccati_too() {
    let task = PaperTask::T1.task(0.44);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let p = planner(riccati().with_fallback(false).with_max_wall_time(Some(bad)));
        match p.solve(&task, PlanModel::Beam) {
            Err(Error::Solver(SolverError::InvalidOption { name, reason })) => {
                assert_eq!(name, "max_wall_time");
                assert!(reason.contains("finite and > 0"), "{reason}");
            }
            other => panic!("{bad}: expected InvalidOption, got {other:?}"),
        }
    }
}

#[test]
fn a_sweep_on_the_riccati_backend_finds_ipopts_optima() {
    use beam_handling::evaluation::{Mismatch, ShapingSpace, SweepOptions, sweep};
    use beam_handling::shaping::ShaperKind;
    let task = PaperTask::T1.task(0.44);
    let mut options = SweepOptions::new(vec![0.44, 0.5, 0.56], ShapingSpace::Joint);
    options.mismatches = vec![Mismatch::Nominal];
    options.shapers = vec![ShaperKind::Zv];
    let r = sweep(&planner(riccati()), &task, &options).unwrap();
    let i = sweep(&planner(default_ipopt()), &task, &options).unwrap();
    assert_eq!(r.points.len(), 3);
    for (pr, pi) in r.points.iter().zip(&i.points) {
        assert_eq!(pr.intervals, pi.intervals);
        for (name, a, b) in [("OCP", &pr.ocp, &pi.ocp), ("aOCP", &pr.aocp, &pi.aocp)] {
            let t = pr.travel_time;
            assert!(a.is_feasible() && b.is_feasible(), "{name} {t} s");
            assert_eq!(a.backend, Some(SolverBackend::Riccati), "{name} {t} s");
            assert_eq!(b.backend, Some(SolverBackend::Ipopt), "{name} {t} s");
            let (f, g) = (a.objective, b.objective);
            assert!(
                (f - g).abs() <= 1e-8 * g.abs(),
                "{name} {t} s: objective {f} vs Ipopt {g}"
            );
        }
        // Shaped motions come from the aOCP: no solve of their own.
        assert!(pr.shaped[0].objective.is_nan() && pr.shaped[0].backend.is_none());
    }
}

#[cfg(feature = "cli")]
#[test]
fn cli_sweep_with_the_riccati_solver_plans_with_it_and_finds_ipopts_shortest_times() {
    use std::process::Command;
    let bin = env!("CARGO_BIN_EXE_beam-handling");
    let run = |solver: &str| -> String {
        let o = Command::new(bin)
            .args([
                "sweep",
                "--task",
                "T1",
                "--from",
                "0.42",
                "--to",
                "0.46",
                "--step",
                "0.02",
                "--mismatch",
                "nominal",
                "--no-speedup",
                "--solver",
                solver,
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let (r, i) = (run("riccati"), run("ipopt"));
    // 0.44 and 0.46 s (at least) are feasible for both models: every
    // feasible plan is Riccati's, as many as Ipopt's.
    let count = |out: &str, backend: &str| -> usize {
        let line = out.lines().find(|l| l.starts_with("solver ")).unwrap();
        let tail = line.split(&format!("by {backend} ")).nth(1).unwrap();
        tail.split(',').next().unwrap().trim().parse().unwrap()
    };
    assert!(r.contains("solver riccati:"), "{r}");
    assert!(count(&r, "riccati") >= 4, "{r}");
    assert_eq!(count(&r, "ipopt"), 0, "{r}");
    assert_eq!(count(&i, "riccati"), 0, "{i}");
    assert_eq!(count(&i, "ipopt"), count(&r, "riccati"), "{r}\n{i}");
    // The same shortest feasible travel times by bisection.
    let shortest = |out: &str| -> Vec<String> {
        out.lines()
            .filter(|l| l.contains(": t_f = "))
            .map(|l| l.split(" solves").next().unwrap().to_string())
            .collect()
    };
    assert_eq!(shortest(&r).len(), 2, "{r}");
    assert_eq!(shortest(&r), shortest(&i), "{r}\n{i}");
}

fn robust() -> RobustSettings {
    RobustSettings::band(0.1).with_method(RobustMethod::Scenarios {
        copies: 3,
        terminal: ScenarioTerminal::ResidualPenalty { weight: 1e8 },
    })
}

#[test]
fn a_robust_model_falls_back_to_ipopt_or_is_refused_without_fallback() {
    let task = PaperTask::T1.task(0.5);
    let fallen = planner(riccati().with_robust(Some(robust())))
        .plan(&task, PlanModel::Beam)
        .unwrap();
    assert_eq!(fallen.stats.backend, SolverBackend::Ipopt);
    assert_eq!(fallen.stats.fallback, Some(Fallback::Unsupported));
    let ipopt = planner(OcpSettings::default().with_robust(Some(robust())))
        .plan(&task, PlanModel::Beam)
        .unwrap();
    assert_eq!(fallen.stats.objective, ipopt.stats.objective);
    assert_eq!(fallen.stats.iterations, ipopt.stats.iterations);

    let refused = planner(
        riccati()
            .with_robust(Some(
                RobustSettings::band(0.1).with_method(RobustMethod::sensitivity()),
            ))
            .with_fallback(false),
    )
    .plan(&task, PlanModel::Beam);
    match refused {
        Err(Error::Ocp(e @ OcpError::BackendSetting { .. })) => {
            let msg = e.to_string();
            assert!(msg.contains("riccati") && msg.contains("model"), "{msg}");
            assert!(msg.contains("fallback"), "{msg}");
        }
        other => panic!("expected BackendSetting, got {other:?}"),
    }
}

#[test]
fn settings_the_riccati_backend_cannot_take_are_typed_errors() {
    let refused = |settings: OcpSettings, needles: &[&str]| match Planner::panda(settings) {
        Err(Error::Ocp(e @ OcpError::BackendSetting { .. })) => {
            let msg = e.to_string();
            for n in needles {
                assert!(msg.contains(n), "{msg} lacks {n}");
            }
        }
        other => panic!("expected BackendSetting, got {other:?}"),
    };
    refused(
        riccati().with_hessian(HessianApproximation::LimitedMemory),
        &["hessian", "exact"],
    );
    // A wall-time budget is the Riccati solve's too (see the wall-time
    // tests below); a malformed one of its own options is refused by name.
    Planner::panda(riccati().with_max_wall_time(Some(0.5))).unwrap();
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        refused(
            riccati().with_riccati_options(IpmOptions {
                max_wall_time: Some(bad),
                ..IpmOptions::default()
            }),
            &["max_wall_time", &bad.to_string(), "finite and > 0"],
        );
    }
    for (name, options) in [
        (
            "tol",
            IpmOptions {
                tol: f64::NAN,
                ..IpmOptions::default()
            },
        ),
        (
            "tau_min",
            IpmOptions {
                tau_min: 1.0,
                ..IpmOptions::default()
            },
        ),
        (
            "bound_frac",
            IpmOptions {
                bound_frac: 0.7,
                ..IpmOptions::default()
            },
        ),
        (
            "bound_relax_factor",
            IpmOptions {
                bound_relax_factor: -1e-8,
                ..IpmOptions::default()
            },
        ),
        (
            "bound_relax_factor",
            IpmOptions {
                bound_relax_factor: f64::NAN,
                ..IpmOptions::default()
            },
        ),
    ] {
        refused(riccati().with_riccati_options(options), &[name]);
    }
    // The same wall-time budget is fine for Ipopt, the default backend.
    assert_eq!(OcpSettings::default().solver, SolverBackend::Ipopt);
    Planner::panda(OcpSettings::default().with_max_wall_time(Some(0.5))).unwrap();
}

#[test]
fn warm_resolve_with_new_beam_parameters_runs_on_riccati_from_the_previous_x() {
    let p = planner(riccati());
    let task = PaperTask::T1.task(0.44);
    let mut nlp = p.build_beam(&task).unwrap();
    let first = p
        .solve_nlp(
            &task,
            PlanModel::Beam,
            &mut nlp,
            std::time::Instant::now(),
            None,
        )
        .unwrap()
        .converged()
        .unwrap();
    let other = p.with_beam(BeamParams::analytical()).unwrap();
    let warm = other
        .resolve_beam_warm(&task, &mut nlp, &first.solution)
        .unwrap()
        .converged()
        .unwrap();
    assert_eq!(warm.stats.backend, SolverBackend::Riccati);
    assert_eq!(warm.stats.fallback, None);
    let cold = planner(OcpSettings::default().with_beam(BeamParams::analytical()))
        .plan(&task, PlanModel::Beam)
        .unwrap();
    assert_same_optimum(&warm, &cold);
    // A real re-solve: the new parameters move the optimum.
    assert!((warm.stats.objective - first.stats.objective).abs() > 1.0);
    eprintln!(
        "Riccati warm re-solve: {} iterations (first solve {})",
        warm.stats.iterations, first.stats.iterations
    );
}

/// The wall-clock interval of one plan, and its optimum.
fn timed_plan(p: &Planner, task: &Task) -> (std::time::Instant, std::time::Instant, Optimum) {
    let start = std::time::Instant::now();
    let o = p.plan(task, PlanModel::Beam).unwrap();
    (start, std::time::Instant::now(), o)
}

#[test]
fn riccati_plans_on_two_threads_overlap_and_match_sequential_bit_for_bit() {
    let p = planner(riccati());
    let tasks = [PaperTask::T3.task(0.81), PaperTask::T1.task(0.44)];
    let sequential: Vec<Optimum> = tasks.iter().map(|t| timed_plan(&p, t).2).collect();
    let barrier = std::sync::Barrier::new(2);
    let parallel: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = tasks
            .iter()
            .map(|t| {
                let (p, barrier) = (&p, &barrier);
                s.spawn(move || {
                    barrier.wait();
                    timed_plan(p, t)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (seq, (_, _, par)) in sequential.iter().zip(&parallel) {
        assert_eq!(par.stats.backend, SolverBackend::Riccati);
        assert_eq!(par.stats.objective.to_bits(), seq.stats.objective.to_bits());
        assert_eq!(par.states, seq.states);
        assert_eq!(par.controls, seq.controls);
        assert_eq!(par.stats.iterations, seq.stats.iterations);
    }
    // No lock: the shorter plan runs while the longer one does (with Ipopt's
    // process-wide lock one would wait for the other to finish).
    let ((a0, a1, _), (b0, b1, _)) = (&parallel[0], &parallel[1]);
    assert!(a0 < b1 && b0 < a1, "the two plans did not overlap in time");
    assert!(
        *b1 < *a1,
        "T1 (shorter) did not finish while T3 was being solved: T3 took {:?}, T1 {:?}, \
         ending {:?} after T3",
        a1.duration_since(*a0),
        b1.duration_since(*b0),
        b1.duration_since(*a1)
    );
}

#[cfg(feature = "cli")]
#[test]
fn cli_plan_with_the_riccati_solver_reports_its_backend() {
    use std::process::Command;
    let bin = env!("CARGO_BIN_EXE_beam-handling");
    let json = |args: &[&str]| -> serde_json::Value {
        let o = Command::new(bin).args(args).output().unwrap();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let plan = ["plan", "--task", "T1", "--travel-time", "0.44", "--json"];
    let r = json(&[&plan[..], &["--solver", "riccati"]].concat());
    let i = json(&plan);
    assert_eq!(r["backend"], "riccati");
    assert_eq!(r["fallback"], serde_json::Value::Null);
    assert_eq!(r["status"], "Solve_Succeeded");
    assert!(i.get("backend").is_none(), "{i}");
    let (f, g) = (
        r["objective"].as_f64().unwrap(),
        i["objective"].as_f64().unwrap(),
    );
    assert!((f - g).abs() <= 1e-8 * g.abs(), "{f} vs {g}");
    // A wall-time budget is taken with the Riccati solver.
    let b = json(
        &[
            &plan[..],
            &["--solver", "riccati", "--max-wall-time", "600"],
        ]
        .concat(),
    );
    assert_eq!(b["backend"], "riccati");
    assert_eq!(b["status"], "Solve_Succeeded");
    assert_eq!(b["objective"], r["objective"]);

    let o = Command::new(bin)
        .args(["plan", "--task", "T1", "--solver", "riccati"])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("solver             riccati"), "{out}");

    // A fallback is printed: robust plans are Ipopt's.
    let o = Command::new(bin)
        .args([
            "plan",
            "--task",
            "T1",
            "--travel-time",
            "0.5",
            "--solver",
            "riccati",
            "--robust",
            "0.1",
            "--robust-copies",
            "3",
        ])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("solver             ipopt"), "{out}");
    assert!(out.contains("fallback") && out.contains("robust"), "{out}");
}
