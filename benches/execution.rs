//! The 1 kHz execution of the T1 optimum (trajectory, limit check, residual
//! vibration over the 5 s after t_f) on the ideal setup plant and on a plant
//! with a lagging velocity loop (τ = 10 ms), and the whole T1 plan with the
//! share of the Ipopt call spent in our callbacks (then minima and means
//! printed after criterion's summary).
//!
//! `cargo bench --bench execution -- --warm-up-time 1 --measurement-time 5`

#[path = "common/unpreempted.rs"]
mod unpreempted;

use beam_handling::execution::{Plant, SimulationOptions, execute};
use beam_handling::model::LaggedSetup;
use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner};
use criterion::{Criterion, criterion_group};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let task = PaperTask::T1.task(0.44);
    let optimum = planner.plan(&task, PlanModel::Beam).unwrap();
    let setup = planner.setup_model().unwrap();
    let lagged =
        Plant::Lagged(LaggedSetup::new(setup.chain.clone(), setup.pendulum, 0.01).unwrap());
    let setup = Plant::Setup(setup);
    let (limits, sim) = (&planner.settings().limits, SimulationOptions::default());
    c.bench_function("execution/T1/setup", |b| {
        b.iter(|| execute(black_box(&optimum), &setup, limits, &sim).unwrap())
    });
    c.bench_function("execution/T1/lagged_tau0.01", |b| {
        b.iter(|| execute(black_box(&optimum), &lagged, limits, &sim).unwrap())
    });
    c.bench_function("plan/T1/OCP_solve", |b| {
        b.iter(|| planner.plan(black_box(&task), PlanModel::Beam).unwrap())
    });
}

/// The execution's minimum over 100 runs, and the mean build, Ipopt call and
/// callback time of the T1 plan over 20 solves.
fn timings_report() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let task = PaperTask::T1.task(0.44);
    let optimum = planner.plan(&task, PlanModel::Beam).unwrap();
    let setup = Plant::Setup(planner.setup_model().unwrap());
    let (limits, sim) = (&planner.settings().limits, SimulationOptions::default());
    let us = unpreempted::min_us(100, 1, || {
        black_box(execute(&optimum, &setup, limits, &sim).unwrap());
    });
    println!(
        "execution/T1/setup: {:.2} ms (minimum over 100 runs)",
        us / 1e3
    );
    let (mut build, mut solve, mut callbacks, runs) = (0.0, 0.0, 0.0, 20);
    let mut iterations = 0;
    for _ in 0..runs {
        let o = planner.plan(&task, PlanModel::Beam).unwrap();
        build += o.stats.timings.build;
        solve += o.stats.timings.solve;
        callbacks += o.stats.timings.callbacks;
        iterations = o.stats.iterations;
    }
    let ms = |s: f64| 1e3 * s / runs as f64;
    println!(
        "plan/T1/OCP timings (mean of {runs}): build {:.2} ms, solve {:.2} ms, \
         callbacks {:.2} ms ({:.0} % of solve), {iterations} iterations",
        ms(build),
        ms(solve),
        ms(callbacks),
        100.0 * callbacks / solve
    );
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    timings_report();
}
