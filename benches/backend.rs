//! The two solver backends side by side: whole plans (build + solve, no
//! simulation) of OCP (11) for T1 at 0.44 s and T3 at 0.81 s with Ipopt and
//! with the Riccati backend, and a travel-time sweep of T1 (six plans, 0.44
//! to 0.54 s) on a rayon pool of one and of two threads with each backend:
//! Ipopt's process-wide lock serialises its solves, the Riccati backend's run
//! concurrently. Before measuring, each case prints which backend produced
//! its plans (a fallback to Ipopt would show there). `riccati-sequential`
//! is the Riccati backend with `OcpSettings::parallel_stages` off (the solve
//! on the calling thread, one stage at a time): the same plans bit for bit.

use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner, SolverBackend, Task};
use criterion::{Criterion, criterion_group, criterion_main};
use rayon::prelude::*;
use std::time::Duration;

fn planner(backend: SolverBackend) -> Planner {
    Planner::panda(OcpSettings::default().with_solver(backend)).unwrap()
}

const BACKENDS: [SolverBackend; 2] = [SolverBackend::Ipopt, SolverBackend::Riccati];

fn plan(planner: &Planner, task: &Task) -> f64 {
    planner.plan(task, PlanModel::Beam).unwrap().stats.objective
}

fn plans(c: &mut Criterion) {
    let mut g = c.benchmark_group("backend_plan");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    for (task, t_f) in [(PaperTask::T1, 0.44), (PaperTask::T3, 0.81)] {
        let task = task.task(t_f);
        let sequential = {
            let mut s = OcpSettings::default().with_solver(SolverBackend::Riccati);
            s.parallel_stages = false;
            ("riccati-sequential".to_string(), Planner::panda(s).unwrap())
        };
        let cases = BACKENDS
            .iter()
            .map(|&b| (b.to_string(), planner(b)))
            .chain([sequential]);
        for (name, p) in cases {
            let o = p.plan(&task, PlanModel::Beam).unwrap();
            eprintln!(
                "{} {t_f} s with {name}: made by {}, {} iterations, f = {:.10}",
                task.name, o.stats.backend, o.stats.iterations, o.stats.objective
            );
            g.bench_function(format!("{name}/OCP/{}", task.name), |b| {
                b.iter(|| plan(&p, &task))
            });
        }
    }
    g.finish();
}

fn sweep(c: &mut Criterion) {
    let mut g = c.benchmark_group("backend_sweep");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    let tasks: Vec<Task> = [0.44, 0.46, 0.48, 0.5, 0.52, 0.54]
        .into_iter()
        .map(|t_f| PaperTask::T1.task(t_f))
        .collect();
    for backend in BACKENDS {
        let p = planner(backend);
        let made: Vec<String> = tasks
            .iter()
            .map(|t| {
                p.plan(t, PlanModel::Beam)
                    .unwrap()
                    .stats
                    .backend
                    .to_string()
            })
            .collect();
        eprintln!("T1 sweep with {backend}: plans made by {made:?}");
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            g.bench_function(format!("{backend}/T1x6/{threads}_threads"), |b| {
                b.iter(|| pool.install(|| tasks.par_iter().map(|t| plan(&p, t)).sum::<f64>()))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, plans, sweep);
criterion_main!(benches);
