//! Whole plans (build + solve + 1 kHz simulation + limit check) for T1–T3, OCP
//! and aOCP, both Hessian modes, and the naive setup: the same NLP with its
//! Jacobian by finite differences over the whole variable vector and L-BFGS.

#[path = "common/naive.rs"]
mod naive;

use beam_handling::execution::{SimulationOptions, plan_and_execute};
use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner};
use beam_handling::solver::ipopt::HessianApproximation as HessianMode;
use beam_handling::solver::ipopt::IpoptSolver;
use criterion::{Criterion, criterion_group, criterion_main};
use naive::FiniteDifferenceJacobian;
use std::time::Duration;

fn plans(c: &mut Criterion) {
    let mut g = c.benchmark_group("plan");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    for hessian in [HessianMode::Exact, HessianMode::LimitedMemory] {
        let planner = Planner::panda(OcpSettings::default().with_hessian(hessian)).unwrap();
        let sim = SimulationOptions::default();
        let tag = match hessian {
            HessianMode::Exact => "exact",
            HessianMode::LimitedMemory => "lbfgs",
        };
        for task in PaperTask::ALL {
            let t = task.task(task.travel_times()[0]);
            for (model, name) in [(PlanModel::Beam, "OCP"), (PlanModel::RigidArm, "aOCP")] {
                if plan_and_execute(&planner, &t, model, &sim).is_err() {
                    eprintln!("skipping {tag}/{name}/{}: does not solve", t.name);
                    continue;
                }
                g.bench_function(format!("{tag}/{name}/{}", t.name), |b| {
                    b.iter(|| plan_and_execute(&planner, &t, model, &sim).unwrap())
                });
            }
        }
    }
    g.finish();
}

fn naive(c: &mut Criterion) {
    let mut g = c.benchmark_group("naive");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(10));
    let settings = OcpSettings::default().with_hessian(HessianMode::LimitedMemory);
    let planner = Planner::panda(settings).unwrap();
    let task = PaperTask::T1.task(0.44);
    let solver = IpoptSolver::new(planner.settings().ipopt.clone()).unwrap();
    g.bench_function("fd_jacobian_lbfgs/OCP/T1", |b| {
        b.iter(|| {
            let mut nlp = FiniteDifferenceJacobian::new(planner.build_beam(&task).unwrap());
            let s = solver.solve(&mut nlp).unwrap();
            assert!(
                s.status.is_success(),
                "naive setup: {}",
                s.status.ipopt_name()
            );
        })
    });
    g.bench_function("analytic_lbfgs/OCP/T1", |b| {
        b.iter(|| {
            let mut nlp = planner.build_beam(&task).unwrap();
            let s = solver.solve(&mut nlp).unwrap();
            assert!(s.status.is_success());
        })
    });
    g.finish();
}

criterion_group!(benches, plans, naive);
criterion_main!(benches);
