//! Starting point and barrier update of the OCP (11) solve (issue 11): the
//! paper's Cartesian guess, the joint quintic to the nearest end configuration
//! ([`InitialGuess::NearestJointQuintic`], the library's default) or the aOCP
//! start ([`InitialGuess::RigidOptimum`]), each with Ipopt's monotone barrier
//! or the adaptive one globalised by the KKT error, without or with the affine
//! corrector (the library's default: adaptive, kkt-error, affine), exact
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

const STARTS: [(InitialGuess, &str); 3] = [
    (InitialGuess::CartesianQuintic, "cartesian"),
    (InitialGuess::NearestJointQuintic, "nearest"),
    (InitialGuess::RigidOptimum, "aocp"),
];
/// The barrier update and Ipopt's `corrector_type` (`affine` is the
/// library's default, `none` Ipopt's); the adaptive update is globalised by
/// the KKT error (the library's default).
const BARRIERS: [(MuStrategy, &str, &str); 3] = [
    (MuStrategy::Monotone, "none", "monotone"),
    (MuStrategy::Adaptive, "none", "adaptive-kkt"),
    (MuStrategy::Adaptive, "affine", "adaptive-kkt-affine"),
];

fn planner(guess: InitialGuess, mu: MuStrategy, corrector: &str) -> Planner {
    let mut settings = OcpSettings::default()
        .with_initial_guess(guess)
        .with_mu_strategy(mu);
    settings.ipopt.set_str("corrector_type", corrector);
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
                for (mu, corrector, barrier) in BARRIERS {
                    let o = planner(guess, mu, corrector)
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
            for (mu, corrector, barrier) in BARRIERS {
                let p = planner(guess, mu, corrector);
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
