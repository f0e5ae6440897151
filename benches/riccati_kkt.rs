//! The Riccati backend on the beam OCP: one KKT factorisation and solve (with
//! iterative refinement) on T1's stagewise problem at the start point, and
//! whole interior-point solves of T1 and T3 from the transcription, with the
//! Ipopt backend on the same NLP beside them.
//!
//! `cargo bench --bench riccati_kkt -- --warm-up-time 1 --measurement-time 3`

use beam_handling::model::SetupModel;
use beam_handling::ocp::{OcpNlp, OcpSettings, PaperTask, Planner};
use beam_handling::solver::ipopt::{HessianApproximation, IpoptSolver};
use beam_handling::solver::riccati::{
    IpmOptions, IpmSolver, KktPoint, KktVectors, OcpStages, RiccatiKkt, StageDerivatives,
    StageDims, StageMatrices, StageMultipliers, StageValues, StagewiseProblem, validate,
};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector};
use std::time::Duration;

fn planner() -> Planner {
    Planner::panda(OcpSettings::default().with_hessian(HessianApproximation::Exact))
        .expect("the Panda planner builds")
}

fn stages(planner: &Planner, task: PaperTask) -> (OcpStages<SetupModel>, OcpNlp<SetupModel>) {
    let t = task.task(task.travel_times()[0]);
    let nlp = planner.build_beam(&t).expect("the OCP builds");
    let stages = OcpStages::new(planner, &t, &nlp).expect("the stagewise OCP builds");
    (stages, nlp)
}

/// The Newton system of a first interior-point iteration at the start
/// point: the Lagrangian's Hessian with zero multipliers, a unit barrier
/// curvature on every bounded component and inequality row, the cost
/// gradient and the defects of the start.
fn start_qp(p: &mut impl StagewiseProblem, dims: &[StageDims]) -> (Vec<StageMatrices>, KktVectors) {
    let n = dims.len() - 1;
    let mut z: Vec<DVector<f64>> = dims.iter().map(|d| DVector::zeros(d.nz())).collect();
    for (k, zk) in z.iter_mut().enumerate() {
        p.initial_guess(k, zk.as_mut_slice());
    }
    p.initial_state(&mut z[0].as_mut_slice()[..dims[0].nx]);
    let mut m: Vec<StageMatrices> = (0..=n)
        .map(|k| StageMatrices::zeros(&dims[k], if k < n { dims[k + 1].nx } else { 0 }))
        .collect();
    let mut v = KktVectors::zeros(dims);
    for k in 0..=n {
        let d = dims[k];
        let nxn = if k < n { dims[k + 1].nx } else { 0 };
        let (mut cost, mut next, mut g) = (0.0, vec![0.0; nxn], vec![0.0; d.ng]);
        let mut c = vec![0.0; d.ne];
        let values = StageValues {
            cost: &mut cost,
            next: &mut next,
            ineq: &mut g,
            eq: &mut c,
        };
        assert!(p.evaluate(k, z[k].as_slice(), values));
        let mut jg = DMatrix::zeros(d.ng, d.nz());
        let mk = &mut m[k];
        let derivatives = StageDerivatives {
            grad: v.stages[k].grad.as_mut_slice(),
            dynamics: &mut mk.dynamics,
            ineq: &mut jg,
            eq: &mut mk.eq,
        };
        assert!(p.derivatives(k, z[k].as_slice(), derivatives));
        let (lam, y, mu) = (vec![0.0; nxn], vec![0.0; d.ng], vec![0.0; d.ne]);
        let multipliers = StageMultipliers {
            objective: 1.0,
            dynamics: &lam,
            ineq: &y,
            eq: &mu,
        };
        assert!(p.hessian(k, z[k].as_slice(), multipliers, &mut mk.hess));
        let (mut lo, mut hi) = (vec![0.0; d.nz()], vec![0.0; d.nz()]);
        p.bounds(k, &mut lo, &mut hi);
        let first = if k == 0 { d.nx } else { 0 };
        for i in first..d.nz() {
            let bounded = usize::from(lo[i].is_finite()) + usize::from(hi[i].is_finite());
            mk.hess[(i, i)] += bounded as f64;
        }
        mk.hess += jg.transpose() * &jg;
        v.stages[k].eq.copy_from_slice(&c);
        if k < n {
            let b = DVector::from_vec(next) - z[k + 1].rows(0, nxn);
            v.stages[k].dynamics.copy_from(&b);
        }
    }
    (m, v)
}

fn kkt(c: &mut Criterion) {
    let planner = planner();
    let (mut stages, _) = stages(&planner, PaperTask::T1);
    let dims = validate(&stages).expect("a valid stagewise problem");
    let (m, v) = start_qp(&mut stages, &dims);
    let mut kkt = RiccatiKkt::new(&dims);
    let mut sol = KktPoint::zeros(&dims);
    // The regularisation the interior point would settle on for this system.
    let mut delta = 0.0;
    while kkt.factor(&m, delta).is_err() {
        delta = if delta == 0.0 { 1e-4 } else { 10.0 * delta };
        assert!(delta < 1e10, "the start QP cannot be regularised");
    }
    let res = kkt.solve(&m, &v, &mut sol);
    assert!(res <= 1e-9, "refined residual {res:e}");
    let mut g = c.benchmark_group("riccati_kkt");
    g.bench_function("factor/T1", |b| {
        b.iter(|| kkt.factor(&m, delta).expect("factorises"))
    });
    g.bench_function("solve/T1", |b| b.iter(|| kkt.solve(&m, &v, &mut sol)));
    g.bench_function("factor_solve/T1", |b| {
        b.iter(|| {
            kkt.factor(&m, delta).expect("factorises");
            kkt.solve(&m, &v, &mut sol)
        })
    });
    g.finish();
}

fn solves(c: &mut Criterion) {
    let planner = planner();
    let ipopt = IpoptSolver::new(planner.settings().ipopt.clone()).expect("valid options");
    let mut g = c.benchmark_group("riccati_ipm");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    for task in [PaperTask::T1, PaperTask::T3] {
        let (mut stages, mut nlp) = stages(&planner, task);
        let mut ipm = IpmSolver::new(&stages, IpmOptions::default()).expect("valid problem");
        let name = format!("{task:?}");
        g.bench_function(format!("riccati/{name}"), |b| {
            b.iter(|| {
                let s = ipm.solve(&mut stages).expect("same sizes");
                assert!(s.status.is_success(), "{}", s.status);
                s.objective
            })
        });
        g.bench_function(format!("ipopt/{name}"), |b| {
            b.iter(|| {
                let s = ipopt.solve(&mut nlp).expect("Ipopt runs");
                assert!(s.status.is_success());
                s.objective
            })
        });
    }
    g.finish();
}

criterion_group!(benches, kkt, solves);
criterion_main!(benches);
