//! The OCP's analytic gradient, sparse Jacobian and exact Hessian against
//! central finite differences, for the beam OCP and the aOCP.

use beam_handling::ocp::{OcpSettings, PaperTask, Planner};
use beam_handling::solver::Nlp;

/// A deterministic perturbation of the initial point, so that no derivative is
/// checked only at rest.
fn test_point(nlp: &impl Nlp) -> Vec<f64> {
    let mut x = vec![0.0; nlp.num_variables()];
    nlp.initial_point(&mut x);
    for (i, xi) in x.iter_mut().enumerate() {
        *xi += 0.05 * ((i as f64 * 0.7).sin());
    }
    x
}

fn dense_jacobian(nlp: &impl Nlp, values: &[f64]) -> Vec<Vec<f64>> {
    let nnz = nlp.jacobian_nnz();
    let (mut r, mut c) = (vec![0; nnz], vec![0; nnz]);
    nlp.jacobian_structure(&mut r, &mut c);
    let mut j = vec![vec![0.0; nlp.num_variables()]; nlp.num_constraints()];
    for e in 0..nnz {
        j[r[e]][c[e]] += values[e];
    }
    j
}

fn check_first_order(nlp: &mut impl Nlp) {
    let x = test_point(nlp);
    let (n, m) = (nlp.num_variables(), nlp.num_constraints());
    let mut vals = vec![0.0; nlp.jacobian_nnz()];
    assert!(nlp.jacobian_values(&x, true, &mut vals));
    let jac = dense_jacobian(nlp, &vals);
    let mut grad = vec![0.0; n];
    assert!(nlp.gradient(&x, false, &mut grad));
    let (mut gp, mut gm) = (vec![0.0; m], vec![0.0; m]);
    let mut worst: f64 = 0.0;
    let mut worst_grad: f64 = 0.0;
    for c in 0..n {
        let h = 1e-6;
        let mut xp = x.clone();
        xp[c] += h;
        let mut xm = x.clone();
        xm[c] -= h;
        assert!(nlp.constraints(&xp, true, &mut gp));
        assert!(nlp.constraints(&xm, true, &mut gm));
        for r in 0..m {
            let fd = (gp[r] - gm[r]) / (2.0 * h);
            worst = worst.max((fd - jac[r][c]).abs() / (1.0 + fd.abs()));
        }
        // the objective is quadratic: a large step is exact and avoids round-off
        let hq = 1e-2;
        let mut xp = x.clone();
        xp[c] += hq;
        let mut xm = x.clone();
        xm[c] -= hq;
        let fp = nlp.objective(&xp, true).unwrap();
        let fm = nlp.objective(&xm, true).unwrap();
        let fd = (fp - fm) / (2.0 * hq);
        let err = (fd - grad[c]).abs() / (1.0 + fd.abs());
        if err > 1e-6 && worst_grad <= 1e-6 {
            eprintln!(
                "gradient mismatch at variable {c}: analytic {} vs fd {fd} (f = {fp})",
                grad[c]
            );
        }
        worst_grad = worst_grad.max(err);
    }
    assert!(
        worst < 1e-6,
        "Jacobian vs central differences: worst relative error {worst:.3e}"
    );
    assert!(
        worst_grad < 1e-6,
        "gradient vs central differences: worst relative error {worst_grad:.3e}"
    );
}

fn lagrangian_gradient(nlp: &mut impl Nlp, x: &[f64], sigma: f64, lambda: &[f64]) -> Vec<f64> {
    let n = nlp.num_variables();
    let mut grad = vec![0.0; n];
    assert!(nlp.gradient(x, true, &mut grad));
    let mut vals = vec![0.0; nlp.jacobian_nnz()];
    assert!(nlp.jacobian_values(x, true, &mut vals));
    let nnz = nlp.jacobian_nnz();
    let (mut r, mut c) = (vec![0; nnz], vec![0; nnz]);
    nlp.jacobian_structure(&mut r, &mut c);
    let mut out: Vec<f64> = grad.iter().map(|g| sigma * g).collect();
    for e in 0..nnz {
        out[c[e]] += lambda[r[e]] * vals[e];
    }
    out
}

fn check_hessian(nlp: &mut impl Nlp) {
    assert!(nlp.has_hessian(), "the exact Hessian must be available");
    let x = test_point(nlp);
    let (n, m) = (nlp.num_variables(), nlp.num_constraints());
    let lambda: Vec<f64> = (0..m).map(|i| ((i as f64) * 1.3).cos()).collect();
    let sigma = 0.7;
    let nnz = nlp.hessian_nnz();
    let (mut r, mut c) = (vec![0; nnz], vec![0; nnz]);
    nlp.hessian_structure(&mut r, &mut c);
    let mut vals = vec![0.0; nnz];
    assert!(nlp.hessian_values(&x, true, sigma, &lambda, true, &mut vals));
    let mut h = vec![vec![0.0; n]; n];
    for e in 0..nnz {
        assert!(r[e] >= c[e], "Hessian entry above the diagonal");
        h[r[e]][c[e]] += vals[e];
        if r[e] != c[e] {
            h[c[e]][r[e]] += vals[e];
        }
    }
    let mut worst: f64 = 0.0;
    for col in 0..n {
        let step = 1e-5;
        let mut xp = x.to_vec();
        xp[col] += step;
        let mut xm = x.to_vec();
        xm[col] -= step;
        let gp = lagrangian_gradient(nlp, &xp, sigma, &lambda);
        let gm = lagrangian_gradient(nlp, &xm, sigma, &lambda);
        for row in 0..n {
            let fd = (gp[row] - gm[row]) / (2.0 * step);
            worst = worst.max((fd - h[row][col]).abs() / (1.0 + fd.abs()));
        }
    }
    assert!(
        worst < 1e-5,
        "Hessian vs central differences of ∇L: worst relative error {worst:.3e}"
    );
}

fn short_task() -> beam_handling::ocp::Task {
    // T3 (orientation change) over 30 intervals keeps the FD loops short.
    PaperTask::T3.task(0.30)
}

#[test]
fn beam_ocp_first_derivatives_match_finite_differences() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    check_first_order(&mut planner.build_beam(&short_task()).unwrap());
}

#[test]
fn rigid_ocp_first_derivatives_match_finite_differences() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    check_first_order(&mut planner.build_rigid(&short_task()).unwrap());
}

#[test]
fn rigid_ocp_hessian_matches_finite_differences() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    check_hessian(&mut planner.build_rigid(&short_task()).unwrap());
}

#[test]
fn beam_ocp_hessian_matches_finite_differences() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    check_hessian(&mut planner.build_beam(&short_task()).unwrap());
}

/// The robust scenario OCP with the minimax epigraph (extra variable τ and
/// rows), copies outside the band and a heavier low side: every copy's
/// terminal row and the epigraph's against finite differences.
fn minimax_planner() -> Planner {
    use beam_handling::ocp::{RobustMethod, RobustSettings, ScenarioTerminal};
    let robust = RobustSettings::band(0.1)
        .with_method(RobustMethod::Scenarios {
            copies: 3,
            terminal: ScenarioTerminal::Minimax { weight: 1e3 },
        })
        .with_spread(1.2)
        .with_low_side_weight(2.0);
    Planner::panda(OcpSettings::default().with_robust(Some(robust))).unwrap()
}

#[test]
fn minimax_robust_ocp_first_derivatives_match_finite_differences() {
    let mut nlp = minimax_planner().build_robust(&short_task()).unwrap();
    // τ and one row per off-nominal copy beyond the layout's.
    assert_eq!(nlp.num_variables(), nlp.layout().num_variables() + 1);
    assert_eq!(nlp.num_constraints(), nlp.layout().num_constraints() + 2);
    check_first_order(&mut nlp);
}

#[test]
fn minimax_robust_ocp_hessian_matches_finite_differences() {
    check_hessian(&mut minimax_planner().build_robust(&short_task()).unwrap());
}
