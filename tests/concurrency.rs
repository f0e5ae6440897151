//! Plans from four threads with a travel-time sweep running beside them:
//! no deadlock (a watchdog fails the test if the work does not finish in
//! time) and every result bit-identical to the same solve done sequentially.
//! Ipopt runs one solve at a time behind a process-wide lock; this checks
//! that the lock neither deadlocks with rayon's pool nor lets state leak
//! between solves.

use beam_handling::evaluation::{Mismatch, ShapingSpace, SweepOptions, sweep};
use beam_handling::ocp::{OcpSettings, Optimum, PaperTask, PlanModel, Planner};
use beam_handling::shaping::ShaperKind;
use std::sync::mpsc;
use std::thread;
use std::time::Duration;

/// Longest the concurrent part may take before the test counts it as hung.
const WATCHDOG: Duration = Duration::from_secs(240);

/// Everything of an optimum that must not depend on what ran beside it.
fn fingerprint(o: &Optimum) -> (Vec<u64>, Vec<u64>, u64, usize) {
    let bits = |m: &nalgebra::DMatrix<f64>| m.iter().map(|v| v.to_bits()).collect();
    (
        bits(&o.states),
        bits(&o.controls),
        o.stats.objective.to_bits(),
        o.stats.iterations,
    )
}

/// The jobs of one thread: (task, t_f, model).
fn jobs(thread: usize) -> Vec<(PaperTask, f64, PlanModel)> {
    let model = if thread.is_multiple_of(2) {
        PlanModel::Beam
    } else {
        PlanModel::RigidArm
    };
    let task = [PaperTask::T1, PaperTask::T2][thread / 2];
    task.travel_times()
        .iter()
        .take(2)
        .map(|&tf| (task, tf, model))
        .collect()
}

type Fingerprint = (Vec<u64>, Vec<u64>, u64, usize);

fn solve_all(planner: &Planner, jobs: &[(PaperTask, f64, PlanModel)]) -> Vec<Fingerprint> {
    jobs.iter()
        .map(|&(task, tf, model)| fingerprint(&planner.plan(&task.task(tf), model).unwrap()))
        .collect()
}

#[test]
fn four_planning_threads_and_a_sweep_neither_deadlock_nor_disturb_each_other() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let sequential: Vec<Vec<Fingerprint>> = (0..4).map(|t| solve_all(&planner, &jobs(t))).collect();

    let (done, finished) = mpsc::channel();
    let worker_planner = planner.clone();
    thread::spawn(move || {
        let planner = &worker_planner;
        let results = thread::scope(|s| {
            let planners: Vec<_> = (0..4)
                .map(|t| s.spawn(move || solve_all(planner, &jobs(t))))
                .collect();
            let sweeper = s.spawn(move || {
                let mut options = SweepOptions::new(vec![0.44, 0.5], ShapingSpace::Joint);
                options.mismatches = vec![Mismatch::Nominal];
                options.shapers = vec![ShaperKind::Zv];
                options.threads = 2;
                sweep(planner, &PaperTask::T1.task(0.44), &options).map(|s| s.points.len())
            });
            let results: Vec<_> = planners.into_iter().map(|h| h.join().unwrap()).collect();
            (results, sweeper.join().unwrap())
        });
        let _ = done.send(results);
    });
    let (concurrent, swept) = finished
        .recv_timeout(WATCHDOG)
        .expect("concurrent plans and sweep did not finish in time: deadlock?");
    assert_eq!(swept.expect("the sweep beside the plans"), 2);
    for (t, (c, s)) in concurrent.iter().zip(&sequential).enumerate() {
        assert!(
            c == s,
            "thread {t}: a concurrent solve differs from the sequential one"
        );
    }
}
