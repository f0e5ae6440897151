//! The Ipopt adapter on small NLPs with known solutions, and its failure modes.
//!
//! All tests run in parallel threads of one process, which exercises the
//! process-wide Ipopt lock.

use approx::{assert_abs_diff_eq, assert_relative_eq};
use beam_handling::solver::ipopt::{
    AlgorithmPhase, HessianApproximation, IpoptOptions, IpoptSolver, LinearSolver, SolveStatus,
    WarmStartOptions,
};
use beam_handling::solver::{Nlp, SolverError};

#[path = "common/hs071.rs"]
mod hs071;
#[path = "common/scratch.rs"]
mod scratch;
use hs071::*;

fn solver(options: IpoptOptions) -> IpoptSolver {
    IpoptSolver::new(options).expect("valid options")
}

fn limited_memory() -> IpoptOptions {
    IpoptOptions {
        hessian: HessianApproximation::LimitedMemory,
        ..IpoptOptions::default()
    }
}

#[test]
fn hs071_test_problem_derivatives_match_central_differences() {
    let x = [1.3, 4.1, 3.7, 1.9];
    let lambda = [0.7, -1.3];
    let sigma = 0.8;
    let h = 1e-6;
    let lagrangian_grad = |x: &[f64]| {
        let mut d = [0.0; 4];
        hs071_grad(x, &mut d);
        let mut j = [0.0; 8];
        hs071_jac(x, &mut j);
        let mut out = [0.0; 4];
        for i in 0..4 {
            out[i] = sigma * d[i] + lambda[0] * j[i] + lambda[1] * j[4 + i];
        }
        out
    };
    let mut grad = [0.0; 4];
    hs071_grad(&x, &mut grad);
    let mut jac = [0.0; 8];
    hs071_jac(&x, &mut jac);
    let mut hess = [0.0; 10];
    hs071_hess(&x, sigma, &lambda, &mut hess);
    for i in 0..4 {
        let (mut xp, mut xm) = (x, x);
        xp[i] += h;
        xm[i] -= h;
        assert_relative_eq!(
            grad[i],
            (hs071_f(&xp) - hs071_f(&xm)) / (2.0 * h),
            max_relative = 1e-7
        );
        let (mut gp, mut gm) = ([0.0; 2], [0.0; 2]);
        hs071_g(&xp, &mut gp);
        hs071_g(&xm, &mut gm);
        for r in 0..2 {
            assert_relative_eq!(
                jac[4 * r + i],
                (gp[r] - gm[r]) / (2.0 * h),
                max_relative = 1e-7
            );
        }
        let (lp, lm) = (lagrangian_grad(&xp), lagrangian_grad(&xm));
        for r in i..4 {
            // Column i of the Hessian; entry (r, i) of the lower triangle.
            let k = r * (r + 1) / 2 + i;
            assert_abs_diff_eq!(hess[k], (lp[r] - lm[r]) / (2.0 * h), epsilon = 1e-6);
        }
    }
}

fn assert_hs071_optimum(s: &beam_handling::solver::ipopt::Solution) {
    assert_eq!(s.status, SolveStatus::SolveSucceeded, "{s:?}");
    assert!(s.is_success());
    assert_relative_eq!(s.objective, 17.014_017_3, max_relative = 1e-6);
    assert_relative_eq!(s.objective, HS071_F, max_relative = 1e-8);
    for (xi, ri) in s.x.iter().zip(HS071_X) {
        assert_abs_diff_eq!(*xi, ri, epsilon = 1e-6);
    }
    for (li, ri) in s.constraint_multipliers.iter().zip(HS071_LAMBDA) {
        assert_abs_diff_eq!(*li, ri, epsilon = 1e-5);
    }
    assert_abs_diff_eq!(s.lower_bound_multipliers[0], HS071_ZL0, epsilon = 1e-5);
    assert!(s.upper_bound_multipliers.iter().all(|z| z.abs() < 1e-6));
    assert!(s.constraint_violation < 1e-7, "{}", s.constraint_violation);
    assert!(s.bound_violation < 1e-7, "{}", s.bound_violation);
    assert_abs_diff_eq!(s.constraint_values[1], 40.0, epsilon = 1e-7);
    assert!(s.iterations > 0 && s.iterations < 100);
    assert!(s.wall_seconds > 0.0 && s.callback_seconds > 0.0);
    assert!(s.callback_seconds <= s.wall_seconds);
    assert_relative_eq!(
        s.ipopt_seconds,
        s.wall_seconds - s.callback_seconds,
        max_relative = 1e-9
    );
}

#[test]
fn hs071_exact_hessian() {
    let mut nlp = Hs071::default();
    let s = solver(IpoptOptions::default()).solve(&mut nlp).unwrap();
    assert_hs071_optimum(&s);
    assert_eq!(s.hessian, HessianApproximation::Exact);
    assert!(nlp.hessian_value_calls > 0);
}

#[test]
fn hs071_limited_memory() {
    let mut nlp = Hs071::default();
    let s = solver(limited_memory()).solve(&mut nlp).unwrap();
    assert_hs071_optimum(&s);
    assert_eq!(s.hessian, HessianApproximation::LimitedMemory);
    assert_eq!(nlp.hessian_value_calls, 0);
}

#[test]
fn an_nlp_without_hessian_falls_back_to_limited_memory() {
    let mut nlp = Hs071 {
        no_hessian: true,
        ..Hs071::default()
    };
    let s = solver(IpoptOptions::default()).solve(&mut nlp).unwrap();
    assert_hs071_optimum(&s);
    assert_eq!(s.hessian, HessianApproximation::LimitedMemory);
    assert_eq!(nlp.hessian_value_calls, 0);
}

/// min Σ (x_i − c_i)² on [0, 1]³ with c = (−1, 0.5, 2): x* = (0, 0.5, 1),
/// f* = 2, z_L[0] = 2, z_U[2] = 2.
struct BoundOnly;

const C: [f64; 3] = [-1.0, 0.5, 2.0];

impl Nlp for BoundOnly {
    fn num_variables(&self) -> usize {
        3
    }
    fn num_constraints(&self) -> usize {
        0
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(0.0);
        upper.fill(1.0);
    }
    fn constraint_bounds(&self, _: &mut [f64], _: &mut [f64]) {}
    fn initial_point(&self, x: &mut [f64]) {
        x.fill(0.5);
    }
    fn objective(&mut self, x: &[f64], _: bool) -> Option<f64> {
        Some(x.iter().zip(C).map(|(x, c)| (x - c) * (x - c)).sum())
    }
    fn gradient(&mut self, x: &[f64], _: bool, grad: &mut [f64]) -> bool {
        for i in 0..3 {
            grad[i] = 2.0 * (x[i] - C[i]);
        }
        true
    }
    fn constraints(&mut self, _: &[f64], _: bool, _: &mut [f64]) -> bool {
        true
    }
    fn jacobian_nnz(&self) -> usize {
        0
    }
    fn jacobian_structure(&self, _: &mut [usize], _: &mut [usize]) {}
    fn jacobian_values(&mut self, _: &[f64], _: bool, _: &mut [f64]) -> bool {
        true
    }
    fn has_hessian(&self) -> bool {
        true
    }
    fn hessian_nnz(&self) -> usize {
        3
    }
    fn hessian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        for i in 0..3 {
            rows[i] = i;
            cols[i] = i;
        }
    }
    fn hessian_values(
        &mut self,
        _: &[f64],
        _: bool,
        s: f64,
        _: &[f64],
        _: bool,
        v: &mut [f64],
    ) -> bool {
        v.fill(2.0 * s);
        true
    }
}

#[test]
fn bound_only_problem() {
    let s = solver(IpoptOptions::default())
        .solve(&mut BoundOnly)
        .unwrap();
    assert_eq!(s.status, SolveStatus::SolveSucceeded);
    assert_relative_eq!(s.objective, 2.0, max_relative = 1e-7);
    for (xi, ri) in s.x.iter().zip([0.0, 0.5, 1.0]) {
        assert_abs_diff_eq!(*xi, ri, epsilon = 1e-7);
    }
    assert_abs_diff_eq!(s.lower_bound_multipliers[0], 2.0, epsilon = 1e-6);
    assert_abs_diff_eq!(s.upper_bound_multipliers[2], 2.0, epsilon = 1e-6);
    assert_abs_diff_eq!(s.lower_bound_multipliers[1], 0.0, epsilon = 1e-6);
    assert!(s.constraint_multipliers.is_empty() && s.constraint_values.is_empty());
    assert_eq!(s.constraint_violation, 0.0);
}

/// x0² + x1² ≤ 1 and x0 + x1 ≥ 3 cannot both hold.
struct Infeasible;

impl Nlp for Infeasible {
    fn num_variables(&self) -> usize {
        2
    }
    fn num_constraints(&self) -> usize {
        2
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(f64::NEG_INFINITY);
        upper.fill(f64::INFINITY);
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&[f64::NEG_INFINITY, 3.0]);
        upper.copy_from_slice(&[1.0, f64::INFINITY]);
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&[0.5, 0.2]);
    }
    fn objective(&mut self, x: &[f64], _: bool) -> Option<f64> {
        Some(x[0] + 2.0 * x[1])
    }
    fn gradient(&mut self, _: &[f64], _: bool, grad: &mut [f64]) -> bool {
        grad.copy_from_slice(&[1.0, 2.0]);
        true
    }
    fn constraints(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> bool {
        g[0] = x[0] * x[0] + x[1] * x[1];
        g[1] = x[0] + x[1];
        true
    }
    fn jacobian_nnz(&self) -> usize {
        4
    }
    fn jacobian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        rows.copy_from_slice(&[0, 0, 1, 1]);
        cols.copy_from_slice(&[0, 1, 0, 1]);
    }
    fn jacobian_values(&mut self, x: &[f64], _: bool, v: &mut [f64]) -> bool {
        v.copy_from_slice(&[2.0 * x[0], 2.0 * x[1], 1.0, 1.0]);
        true
    }
    fn has_hessian(&self) -> bool {
        true
    }
    fn hessian_nnz(&self) -> usize {
        2
    }
    fn hessian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        rows.copy_from_slice(&[0, 1]);
        cols.copy_from_slice(&[0, 1]);
    }
    fn hessian_values(
        &mut self,
        _: &[f64],
        _: bool,
        _: f64,
        l: &[f64],
        _: bool,
        v: &mut [f64],
    ) -> bool {
        v.fill(2.0 * l[0]);
        true
    }
}

#[test]
fn infeasible_problem_is_detected() {
    let s = solver(IpoptOptions::default())
        .solve(&mut Infeasible)
        .unwrap();
    assert_eq!(s.status, SolveStatus::InfeasibleProblemDetected, "{s:?}");
    assert_eq!(s.status.ipopt_name(), "Infeasible_Problem_Detected");
    assert!(!s.is_success());
    // The closest the two constraints get: x0 = x1 = 1/√2 leaves 3 − √2.
    assert!(s.constraint_violation > 0.5, "{}", s.constraint_violation);
    match s.require_success() {
        Err(SolverError::Unsuccessful { status, .. }) => {
            assert_eq!(status, SolveStatus::InfeasibleProblemDetected)
        }
        other => panic!("expected Unsuccessful, got {other:?}"),
    }
}

#[test]
fn panicking_callbacks_give_typed_errors() {
    for name in [
        "objective",
        "gradient",
        "constraints",
        "jacobian_values",
        "hessian_values",
    ] {
        // At the first call of the method, and later in the iterations.
        for fault_after in [0, 12] {
            let mut nlp = Hs071 {
                panic_in: Some(name),
                fault_after,
                ..Hs071::default()
            };
            match solver(IpoptOptions::default()).solve(&mut nlp) {
                Err(SolverError::CallbackPanicked { callback, message }) => {
                    assert_eq!(callback, name);
                    assert_eq!(message, format!("injected panic in {name}"));
                }
                other => panic!("{name}: expected CallbackPanicked, got {other:?}"),
            }
        }
    }
}

#[test]
fn non_finite_values_give_typed_errors() {
    for name in [
        "objective",
        "gradient",
        "constraints",
        "jacobian_values",
        "hessian_values",
    ] {
        for fault_after in [0, 12] {
            let mut nlp = Hs071 {
                nan_in: Some(name),
                fault_after,
                ..Hs071::default()
            };
            let err = solver(IpoptOptions::default())
                .solve(&mut nlp)
                .expect_err("NaN must be an error");
            match &err {
                SolverError::NonFiniteValue {
                    callback, value, ..
                } => {
                    assert_eq!(*callback, name);
                    assert!(value.is_nan());
                }
                other => panic!("{name}: expected NonFiniteValue, got {other:?}"),
            }
            assert!(err.to_string().contains(name));
        }
    }
}

#[test]
fn intermediate_callback_sees_iterations_and_can_stop() {
    let mut seen = Vec::new();
    let mut stop_at_3 = |info: &beam_handling::solver::ipopt::IterationInfo| {
        seen.push(*info);
        info.iteration < 3
    };
    let s = solver(IpoptOptions::default())
        .solve_with_callback(&mut Hs071::default(), &mut stop_at_3)
        .unwrap();
    assert_eq!(s.status, SolveStatus::UserRequestedStop);
    assert_eq!(s.iterations, 3);
    let iters: Vec<usize> = seen.iter().map(|i| i.iteration).collect();
    assert_eq!(iters, [0, 1, 2, 3]);
    assert!(seen.iter().all(|i| i.phase == AlgorithmPhase::Regular));
    // Iteration 0 reports the starting point after Ipopt pushed it 1e-2
    // inside the bounds: 16.109693, as in Ipopt's own HS071 output.
    assert_relative_eq!(seen[0].objective, 16.109_692_919_2, max_relative = 1e-9);
    assert!(seen[0].primal_infeasibility > 1.0);

    let s = solver(IpoptOptions::default())
        .solve_with_callback(&mut Hs071::default(), &mut |_| panic!("callback bug"))
        .expect_err("a panicking intermediate callback is an error");
    assert!(matches!(
        s,
        SolverError::CallbackPanicked {
            callback: "intermediate",
            ..
        }
    ));
}

#[test]
fn warm_start_from_the_optimum_converges_fast() {
    let cold_solver = solver(IpoptOptions::default());
    let cold = cold_solver.solve(&mut Hs071::default()).unwrap();
    let warm_solver = solver(IpoptOptions {
        warm_start: WarmStartOptions::tight(),
        ..IpoptOptions::default()
    });
    let warm = warm_solver
        .solve_warm(&mut Hs071::default(), &cold.warm_start())
        .unwrap();
    assert_hs071_optimum(&warm);
    assert!(
        warm.iterations < cold.iterations,
        "warm {} vs cold {}",
        warm.iterations,
        cold.iterations
    );
    let mut short = cold.warm_start();
    short.constraint_multipliers.pop();
    assert!(matches!(
        warm_solver.solve_warm(&mut Hs071::default(), &short),
        Err(SolverError::InvalidWarmStart(_))
    ));
}

#[test]
fn unknown_and_managed_options_are_reported_by_name() {
    let mut o = IpoptOptions::default();
    o.set_num("max_wall_time", 10.0); // Ipopt 3.12+, not 3.11
    let err = IpoptSolver::new(o).expect_err("unknown option");
    assert!(
        matches!(&err, SolverError::OptionRejected { name, .. } if name == "max_wall_time"),
        "{err:?}"
    );
    assert!(err.to_string().contains("max_wall_time"));

    let mut o = IpoptOptions::default();
    o.set_str("mu_oracle", "no-such-oracle");
    let err = IpoptSolver::new(o).expect_err("bad value");
    assert!(err.to_string().contains("mu_oracle"), "{err}");

    let mut o = IpoptOptions::default();
    o.set_int("max_iter", 5);
    let err = IpoptSolver::new(o).expect_err("managed option");
    assert!(
        matches!(&err, SolverError::InvalidOption { name, reason } if name == "max_iter" && reason.contains("IpoptOptions::max_iter")),
        "{err:?}"
    );

    let err = IpoptSolver::new(IpoptOptions {
        tol: f64::NAN,
        ..IpoptOptions::default()
    })
    .expect_err("NaN tol");
    assert!(matches!(&err, SolverError::InvalidOption { name, .. } if name == "tol"));

    // A valid passthrough option is accepted and has its effect.
    let mut o = IpoptOptions::default();
    o.set_int("acceptable_iter", 0).set_num("mu_init", 0.01);
    let s = solver(o).solve(&mut Hs071::default()).unwrap();
    assert!(s.is_success());
}

#[test]
fn max_iter_is_applied() {
    let s = solver(IpoptOptions {
        max_iter: 2,
        ..IpoptOptions::default()
    })
    .solve(&mut Hs071::default())
    .unwrap();
    assert_eq!(s.status, SolveStatus::MaximumIterationsExceeded);
    assert_eq!(s.iterations, 2);
    assert!(s.objective.is_finite() && s.x.len() == 4);
}

#[test]
fn process_killing_options_never_reach_ipopt() {
    // If any of these reached Ipopt 3.11, it would call exit(1) and this
    // test binary would die instead of failing.
    let err = IpoptSolver::new(IpoptOptions {
        linear_solver: LinearSolver::Ma97,
        ..IpoptOptions::default()
    })
    .expect_err("ma97");
    assert!(matches!(
        err,
        SolverError::LinearSolverUnavailable { solver: "ma97", .. }
    ));

    let mut o = IpoptOptions::default();
    o.set_str("linear_solver", "ma97");
    assert!(matches!(
        IpoptSolver::new(o),
        Err(SolverError::InvalidOption { name, .. }) if name == "linear_solver"
    ));

    // SAFETY: only probing whether the library exists.
    let have_hsl = unsafe { libloading::Library::new("libhsl.so") }.is_ok();
    if !have_hsl {
        let mut o = IpoptOptions::default();
        o.set_str("nlp_scaling_method", "equilibration-based");
        assert!(matches!(
            IpoptSolver::new(o),
            Err(SolverError::InvalidOption { name, .. }) if name == "nlp_scaling_method"
        ));
        for ls in [
            LinearSolver::Ma27,
            LinearSolver::Ma57,
            LinearSolver::Ma77,
            LinearSolver::Ma86,
        ] {
            let err = IpoptSolver::new(IpoptOptions {
                linear_solver: ls,
                ..IpoptOptions::default()
            })
            .expect_err("no libhsl.so");
            assert!(
                matches!(&err, SolverError::LinearSolverUnavailable { solver, .. } if *solver == ls.ipopt_name()),
                "{err:?}"
            );
            assert!(err.to_string().contains("libhsl.so"));
        }
    }
}

#[test]
fn bad_structure_and_bounds_are_rejected_before_ipopt() {
    let s = solver(IpoptOptions::default());
    let err = s
        .solve(&mut Hs071 {
            bad_hessian_structure: true,
            ..Hs071::default()
        })
        .expect_err("upper-triangle entry");
    assert!(matches!(&err, SolverError::InvalidProblem(m) if m.contains("above the diagonal")));
    let err = s
        .solve(&mut Hs071 {
            bad_jacobian_structure: true,
            ..Hs071::default()
        })
        .expect_err("column out of range");
    assert!(matches!(&err, SolverError::InvalidProblem(m) if m.contains("outside")));

    struct EmptyBox;
    impl Nlp for EmptyBox {
        fn num_variables(&self) -> usize {
            1
        }
        fn num_constraints(&self) -> usize {
            0
        }
        fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
            lower[0] = 2.0;
            upper[0] = 1.0;
        }
        fn constraint_bounds(&self, _: &mut [f64], _: &mut [f64]) {}
        fn initial_point(&self, x: &mut [f64]) {
            x[0] = 1.5;
        }
        fn objective(&mut self, x: &[f64], _: bool) -> Option<f64> {
            Some(x[0])
        }
        fn gradient(&mut self, _: &[f64], _: bool, g: &mut [f64]) -> bool {
            g[0] = 1.0;
            true
        }
        fn constraints(&mut self, _: &[f64], _: bool, _: &mut [f64]) -> bool {
            true
        }
        fn jacobian_nnz(&self) -> usize {
            0
        }
        fn jacobian_structure(&self, _: &mut [usize], _: &mut [usize]) {}
        fn jacobian_values(&mut self, _: &[f64], _: bool, _: &mut [f64]) -> bool {
            true
        }
    }
    let err = s.solve(&mut EmptyBox).expect_err("lower > upper");
    assert!(matches!(&err, SolverError::InvalidProblem(m) if m.contains("variable bounds")));
}

#[test]
fn nested_solve_is_an_error_not_a_deadlock() {
    let s = solver(IpoptOptions::default());
    let mut inner = None;
    let outer = s
        .solve_with_callback(&mut Hs071::default(), &mut |_| {
            if inner.is_none() {
                inner = Some(s.solve(&mut BoundOnly));
            }
            true
        })
        .unwrap();
    assert!(outer.is_success());
    assert!(matches!(inner, Some(Err(SolverError::NestedSolve))));
}

#[test]
fn log_file_is_written_and_a_bad_path_is_reported() {
    let dir = scratch::scratch("ipopt_log");
    let path = dir.path().join("ipopt.log");
    let s = solver(IpoptOptions {
        log_file: Some(path.clone()),
        ..IpoptOptions::default()
    });
    assert!(s.solve(&mut Hs071::default()).unwrap().is_success());
    let log = std::fs::read_to_string(&path).expect("log written");
    std::fs::remove_file(&path).ok();
    assert!(log.contains("EXIT: Optimal Solution Found."), "{log}");

    let bad = solver(IpoptOptions {
        log_file: Some("/nonexistent-dir/ipopt.log".into()),
        ..IpoptOptions::default()
    });
    assert!(matches!(
        bad.solve(&mut Hs071::default()),
        Err(SolverError::LogFile { .. })
    ));
}

/// A stray `ipopt.opt` in the working directory must not change results.
/// Runs this same test binary in a directory holding `ipopt.opt` with
/// `max_iter 1`; the child solves HS071 and must still succeed.
#[test]
fn stray_ipopt_opt_is_ignored() {
    const CHILD: &str = "BEAM_HANDLING_IPOPT_OPT_CHILD";
    if std::env::var_os(CHILD).is_some() {
        let s = solver(IpoptOptions::default())
            .solve(&mut Hs071::default())
            .unwrap();
        assert_hs071_optimum(&s);
        return;
    }
    let guard = scratch::scratch("ipopt_opt");
    let dir = guard.path();
    std::fs::write(dir.join("ipopt.opt"), "max_iter 1\nlinear_solver ma97\n").unwrap();
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "stray_ipopt_opt_is_ignored", "--test-threads=1"])
        .current_dir(dir)
        .env(CHILD, "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("1 passed"),
        "child failed: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn four_threads_give_results_identical_to_sequential() {
    let options = [IpoptOptions::default(), limited_memory()];
    let run = |o: &IpoptOptions| {
        let mut v = Vec::new();
        for _ in 0..3 {
            let s = solver(o.clone()).solve(&mut Hs071::default()).unwrap();
            v.push((
                s.status,
                s.iterations,
                s.objective.to_bits(),
                bits(&s.x),
                bits(&s.constraint_multipliers),
            ));
        }
        v
    };
    let sequential: Vec<_> = options.iter().map(run).collect();
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..4)
            .map(|t| {
                let o = &options[t % 2];
                scope.spawn(move || (t % 2, run(o)))
            })
            .collect();
        for h in handles {
            let (k, got) = h.join().expect("solver thread must not panic");
            assert_eq!(got, sequential[k], "thread result differs from sequential");
        }
    });
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}
