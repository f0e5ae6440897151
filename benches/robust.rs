//! The robust OCP's solve next to the nominal OCP's at the same travel time:
//! T1 at 0.61 s, T2 at 0.63 s and T3 at 0.98 s (t_f,min + 0.17 s, where the
//! robust plan is feasible), default robust settings (±10 %), exact Hessian.

use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner, RobustSettings};
use criterion::{Criterion, criterion_group, criterion_main};
use std::time::Duration;

fn robust_vs_nominal(c: &mut Criterion) {
    let mut g = c.benchmark_group("robust");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(20));
    let nominal = Planner::panda(OcpSettings::default()).unwrap();
    let robust =
        Planner::panda(OcpSettings::default().with_robust(Some(RobustSettings::default())))
            .unwrap();
    for (task, t_f) in [
        (PaperTask::T1, 0.61),
        (PaperTask::T2, 0.63),
        (PaperTask::T3, 0.98),
    ] {
        let t = task.task(t_f);
        for (planner, name) in [(&nominal, "OCP"), (&robust, "robust")] {
            if planner.plan(&t, PlanModel::Beam).is_err() {
                eprintln!("skipping {name}/{}: does not converge", t.name);
                continue;
            }
            g.bench_function(format!("{name}/{}/{t_f}", t.name), |b| {
                b.iter(|| planner.plan(&t, PlanModel::Beam).unwrap())
            });
        }
    }
    g.finish();
}

criterion_group!(benches, robust_vs_nominal);
criterion_main!(benches);
