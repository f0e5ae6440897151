//! One evaluation of the T1 NLP's constraints, Jacobian and exact Hessian, and
//! building the NLP; then the same evaluations as minima over short batches
//! (unpreempted cost on a shared machine).

#[path = "common/unpreempted.rs"]
mod unpreempted;

use beam_handling::ocp::{OcpSettings, PaperTask, Planner, Task};
use beam_handling::solver::Nlp;
use criterion::{Criterion, criterion_group};
use std::hint::black_box;

/// The T1 NLP at its initial point with buffers for every callback.
struct Setup<N> {
    planner: Planner,
    task: Task,
    nlp: N,
    x: Vec<f64>,
    g: Vec<f64>,
    jac: Vec<f64>,
    hess: Vec<f64>,
    lambda: Vec<f64>,
}

fn setup() -> Setup<impl Nlp> {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let task = PaperTask::T1.task(0.44);
    let nlp = planner.build_beam(&task).unwrap();
    let (n, m) = (nlp.num_variables(), nlp.num_constraints());
    let mut x = vec![0.0; n];
    nlp.initial_point(&mut x);
    Setup {
        g: vec![0.0; m],
        jac: vec![0.0; nlp.jacobian_nnz()],
        hess: vec![0.0; nlp.hessian_nnz()],
        lambda: vec![0.1; m],
        planner,
        task,
        nlp,
        x,
    }
}

fn eval(c: &mut Criterion) {
    let Setup {
        planner,
        task,
        mut nlp,
        x,
        mut g,
        mut jac,
        mut hess,
        lambda,
    } = setup();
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
    let Setup {
        planner,
        task,
        mut nlp,
        x,
        mut g,
        mut jac,
        mut hess,
        lambda,
    } = setup();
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
        // As in an Ipopt iteration: the Jacobian, then the Hessian at the same x.
        report(
            "jacobian_then_hessian",
            unpreempted::min_us(300, 5, || {
                nlp.jacobian_values(black_box(&x), true, &mut jac);
                nlp.hessian_values(&x, false, 1.0, &lambda, true, &mut hess);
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
