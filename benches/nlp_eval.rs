//! One evaluation of the T1 NLP's constraints, Jacobian and exact Hessian, and
//! building the NLP; then the same evaluations as minima over short batches
//! (unpreempted cost on a shared machine).

#[path = "common/unpreempted.rs"]
mod unpreempted;

use beam_handling::ocp::{OcpSettings, PaperTask, Planner};
use beam_handling::solver::Nlp;
use criterion::{Criterion, criterion_group};
use std::hint::black_box;

fn eval(c: &mut Criterion) {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let task = PaperTask::T1.task(0.44);
    let mut nlp = planner.build_beam(&task).unwrap();
    let (n, m) = (nlp.num_variables(), nlp.num_constraints());
    let mut x = vec![0.0; n];
    nlp.initial_point(&mut x);
    let mut g = vec![0.0; m];
    let mut jac = vec![0.0; nlp.jacobian_nnz()];
    let mut hess = vec![0.0; nlp.hessian_nnz()];
    let lambda = vec![0.1; m];
    c.bench_function("nlp_eval/T1/build", |b| {
        b.iter(|| black_box(planner.build_beam(&task).unwrap()))
    });
    c.bench_function("nlp_eval/T1/constraints", |b| {
        b.iter(|| nlp.constraints(black_box(&x), true, &mut g))
    });
    c.bench_function("nlp_eval/T1/jacobian", |b| {
        b.iter(|| nlp.jacobian_values(black_box(&x), true, &mut jac))
    });
    if nlp.has_hessian() {
        c.bench_function("nlp_eval/T1/hessian", |b| {
            b.iter(|| nlp.hessian_values(black_box(&x), true, 1.0, &lambda, true, &mut hess))
        });
    }
}

/// Minimum over 300 batches of 5 evaluations of each callback.
fn unpreempted_report() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let task = PaperTask::T1.task(0.44);
    let mut nlp = planner.build_beam(&task).unwrap();
    let (n, m) = (nlp.num_variables(), nlp.num_constraints());
    let mut x = vec![0.0; n];
    nlp.initial_point(&mut x);
    let mut g = vec![0.0; m];
    let mut jac = vec![0.0; nlp.jacobian_nnz()];
    let mut hess = vec![0.0; nlp.hessian_nnz()];
    let lambda = vec![0.1; m];
    let report = |name: &str, us: f64| {
        println!("nlp_eval/T1/{name}: {us:.1} µs (minimum over 300 batches of 5)")
    };
    report(
        "build",
        unpreempted::min_us(300, 5, || {
            black_box(planner.build_beam(&task).unwrap());
        }),
    );
    report(
        "constraints",
        unpreempted::min_us(300, 5, || {
            nlp.constraints(black_box(&x), true, &mut g);
        }),
    );
    report(
        "jacobian",
        unpreempted::min_us(300, 5, || {
            nlp.jacobian_values(black_box(&x), true, &mut jac);
        }),
    );
    if nlp.has_hessian() {
        report(
            "hessian",
            unpreempted::min_us(300, 5, || {
                nlp.hessian_values(black_box(&x), true, 1.0, &lambda, true, &mut hess);
            }),
        );
    }
}

criterion_group!(benches, eval);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    unpreempted_report();
}
