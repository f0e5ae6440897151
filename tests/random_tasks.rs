//! Random tasks: from a random start q0 inside the position limits to the
//! beam-frame pose of a random nearby configuration, in a random travel time
//! on the grid, planned with the OCP or the aOCP. Every outcome must be
//! either an optimum whose 1 kHz execution passes every hardware limit and is
//! finite throughout, or a typed outcome: a finished solve with a
//! non-success status, or an error with a message. Nothing may panic. The
//! Riccati backend (without its fallback) meets the same and reaches the
//! objective of Ipopt's solve of each task.
//!
//! Seeded (fixed `rng_seed`, no failure persistence, no shrinking: each case
//! is a full solve) and bounded to a few cases so that it runs in the test
//! profile within a minute.

use beam_handling::execution::{Plant, SimulationOptions, execute};
use beam_handling::kinematics::FrameKinematics;
use beam_handling::ocp::{
    OcpSettings, PlanModel, Planner, Q_O1, Q_O3, SolverBackend, Target, Task,
};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;
use std::time::Instant;

/// How a case ended.
#[derive(Debug, Default)]
struct Tally {
    optima: usize,
    not_converged: usize,
    errors: usize,
    /// Optima compared with Ipopt's solve of the same task, and how many of
    /// them matched its objective (only with a reference planner).
    compared: usize,
    matched: usize,
}

/// One random task: q0 = a paper start + `dq0` (clamped 0.1 rad inside the
/// limits), target = pose at q0 + `dq`, t_f = N·h.
fn random_task(planner: &Planner, start: &[f64; 7], dq0: &[f64], dq: &[f64], n: usize) -> Task {
    let l = &planner.settings().limits;
    let clamp = |j: usize, v: f64| v.clamp(l.position_lower[j] + 0.1, l.position_upper[j] - 0.1);
    let q0: Vec<f64> = (0..7).map(|j| clamp(j, start[j] + dq0[j])).collect();
    let q_target: Vec<f64> = (0..7).map(|j| clamp(j, q0[j] + dq[j])).collect();
    let mut kin = FrameKinematics::new(7);
    planner
        .chain()
        .pose_jacobian(&q_target, &mut kin)
        .expect("finite q of 7 joints");
    Task {
        name: format!("random N{n}"),
        q0,
        target: Target::Absolute {
            position: kin.position,
            rotation: kin.rotation,
        },
        travel_time: n as f64 * planner.settings().step,
    }
}

/// Plan, and for a converged solve execute at 1 kHz and check it.
/// Plan `task` and check its outcome; with `reference` (an Ipopt planner),
/// compare a converged optimum's objective with that planner's.
fn run_case(
    planner: &Planner,
    reference: Option<&Planner>,
    task: &Task,
    model: PlanModel,
    tally: &Mutex<Tally>,
) {
    let optimum = match planner.solve(task, model) {
        Ok(o) => o,
        Err(e) => {
            let e: beam_handling::Error = e;
            assert!(!e.to_string().is_empty(), "an error must say what failed");
            tally.lock().unwrap().errors += 1;
            return;
        }
    };
    if !optimum.is_converged() {
        // A typed status: turned into an error by `plan`, with a message.
        let solver = if optimum.stats.backend == SolverBackend::Riccati {
            "Riccati"
        } else {
            "Ipopt"
        };
        let e = optimum.converged().expect_err("not converged");
        assert!(e.to_string().contains(solver), "{e}");
        tally.lock().unwrap().not_converged += 1;
        return;
    }
    assert!(
        optimum
            .states
            .iter()
            .chain(optimum.controls.iter())
            .all(|v| v.is_finite()),
        "{}: non-finite optimum",
        task.name
    );
    let plant = Plant::Setup(planner.setup_model().unwrap());
    let ex = execute(
        &optimum,
        &plant,
        &planner.settings().limits,
        &SimulationOptions::default(),
    )
    .unwrap_or_else(|e| panic!("{}: execution of an optimum failed: {e}", task.name));
    assert!(
        ex.simulation.states.iter().all(|v| v.is_finite()),
        "{}: non-finite simulation",
        task.name
    );
    assert!(
        ex.is_within_limits(),
        "{} ({model:?}): the 1 kHz execution of an optimum violates {:?}",
        task.name,
        ex.limit_violation
    );
    assert!(ex.residual.integral_abs.is_finite() && ex.theta_tf.is_finite());
    let matched = reference.and_then(|p| {
        let other = p.solve(task, model).ok().filter(|o| o.is_converged())?;
        let (f, g) = (optimum.stats.objective, other.stats.objective);
        Some((f - g).abs() <= 1e-6 * g.abs().max(1.0))
    });
    let mut t = tally.lock().unwrap();
    t.optima += 1;
    t.compared += usize::from(matched.is_some());
    t.matched += usize::from(matched == Some(true));
}

/// Run `cases` seeded random tasks on `planner` (compared with `reference`).
fn random_tasks(planner: &Planner, reference: Option<&Planner>, cases: u32, seed: u64) -> Tally {
    let tally = Mutex::new(Tally::default());
    let mut runner = TestRunner::new(Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        max_shrink_iters: 0,
        ..Config::default()
    });
    let strategy = (
        any::<bool>(),
        any::<bool>(),
        prop::collection::vec(-0.3..0.3f64, 7),
        prop::collection::vec(-0.25..0.25f64, 7),
        45usize..=90,
    );
    let started = Instant::now();
    runner
        .run(&strategy, |(o1, beam, dq0, dq, n)| {
            let start = if o1 { &Q_O1 } else { &Q_O3 };
            let task = random_task(planner, start, &dq0, &dq, n);
            let model = if beam {
                PlanModel::Beam
            } else {
                PlanModel::RigidArm
            };
            let r = catch_unwind(AssertUnwindSafe(|| {
                run_case(planner, reference, &task, model, &tally)
            }));
            prop_assert!(r.is_ok(), "{} ({model:?}) panicked: {task:?}", task.name);
            Ok(())
        })
        .unwrap();
    let t = tally.into_inner().unwrap();
    let seconds = started.elapsed().as_secs_f64();
    println!("{cases} random tasks in {seconds:.1} s: {t:?}");
    assert_eq!(t.optima + t.not_converged + t.errors, cases as usize);
    // Nearby targets in ≥ 0.45 s are within reach: most cases must plan, or
    // the property would hold vacuously.
    assert!(t.optima * 2 >= cases as usize, "{t:?}");
    t
}

#[test]
fn random_tasks_end_in_an_optimum_within_limits_or_a_typed_outcome() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    random_tasks(&planner, None, 12, 0x5eed_0014);
}

/// The Riccati backend without its fallback on random tasks (others than
/// Ipopt's above): the same guarantees, and its optima are Ipopt's.
#[test]
fn random_tasks_on_the_riccati_backend_end_in_ipopts_optimum_or_a_typed_outcome() {
    let settings = OcpSettings::default()
        .with_solver(SolverBackend::Riccati)
        .with_fallback(false);
    let planner = Planner::panda(settings).unwrap();
    let ipopt = Planner::panda(OcpSettings::default()).unwrap();
    let t = random_tasks(&planner, Some(&ipopt), 16, 0x5eed_0015);
    assert!(t.compared * 2 >= 16, "{t:?}");
    assert_eq!(t.matched, t.compared, "{t:?}");
}
