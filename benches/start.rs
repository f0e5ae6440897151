//! Starting point and barrier update of the OCP (11) solve (issue 11): the
//! paper's Cartesian guess or the aOCP start ([`InitialGuess::RigidOptimum`]),
//! each with Ipopt's monotone barrier or the adaptive one (globalised by
//! Ipopt's default filter or by the KKT error, the library's default), exact
//! Hessian, T1–T3 at every travel time of Table II.
//!
//! Before the criterion groups it prints one table row per case (status,
//! iterations of the whole plan and of its aOCP start, solve time, objective),
//! the README's table, from one run side by side. The timed group covers the
//! shortest travel time of each task (`Planner::plan`, build and solve).

use beam_handling::ocp::{InitialGuess, OcpSettings, PaperTask, PlanModel, Planner};
use beam_handling::solver::ipopt::MuStrategy;
use criterion::{Criterion, criterion_group, criterion_main};
use std::time::Duration;

const STARTS: [(InitialGuess, &str); 2] = [
    (InitialGuess::CartesianQuintic, "cartesian"),
    (InitialGuess::RigidOptimum, "aocp"),
];
/// The barrier update and, for the adaptive one, `adaptive_mu_globalization`
/// (`kkt-error` is the library's default, `obj-constr-filter` Ipopt's).
const BARRIERS: [(MuStrategy, &str, &str); 3] = [
    (MuStrategy::Monotone, "kkt-error", "monotone"),
    (MuStrategy::Adaptive, "obj-constr-filter", "adaptive-filter"),
    (MuStrategy::Adaptive, "kkt-error", "adaptive-kkt"),
];

fn planner(guess: InitialGuess, mu: MuStrategy, globalization: &str) -> Planner {
    let mut settings = OcpSettings::default()
        .with_initial_guess(guess)
        .with_mu_strategy(mu);
    settings
        .ipopt
        .set_str("adaptive_mu_globalization", globalization);
    Planner::panda(settings).unwrap()
}

/// One solve of every case, printed as a Markdown table.
fn table() {
    println!(
        "| task | t_f (s) | start | barrier | status | iterations (aOCP start) | solve (ms) | objective |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for task in PaperTask::ALL {
        for tf in task.travel_times() {
            let t = task.task(tf);
            for (guess, start) in STARTS {
                for (mu, globalization, barrier) in BARRIERS {
                    let o = planner(guess, mu, globalization)
                        .solve(&t, PlanModel::Beam)
                        .unwrap();
                    let s = &o.stats;
                    let pre = s
                        .start
                        .map_or(String::new(), |r| format!(" ({})", r.iterations));
                    println!(
                        "| {} | {tf:.2} | {start} | {barrier} | {} | {}{pre} | {:.0} | {:.9e} |",
                        t.name,
                        s.status.ipopt_name(),
                        s.iterations,
                        1e3 * s.timings.solve,
                        s.objective
                    );
                }
            }
        }
    }
}

fn starts(c: &mut Criterion) {
    table();
    let mut g = c.benchmark_group("start");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    for task in PaperTask::ALL {
        let t = task.task(task.travel_times()[0]);
        for (guess, start) in STARTS {
            for (mu, globalization, barrier) in BARRIERS {
                let p = planner(guess, mu, globalization);
                g.bench_function(format!("{start}/{barrier}/{}", t.name), |b| {
                    b.iter(|| p.plan(&t, PlanModel::Beam).unwrap())
                });
            }
        }
    }
    g.finish();
}

criterion_group!(benches, starts);
criterion_main!(benches);
