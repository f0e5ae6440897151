//! RK4 with sensitivities: order, exactness on the double integrator,
//! sensitivities vs central finite differences, sparsity, no allocation.

use approx::assert_relative_eq;
use beam_handling::integrator::Rk4;
use beam_handling::model::{Dynamics, JacobianPattern, RigidArm};
use nalgebra::{DMatrix, Matrix3, Matrix3x2};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

// Counts allocations per thread so tests running in parallel do not interfere.
struct Counting;
thread_local! { static ALLOCS: Cell<usize> = const { Cell::new(0) }; }
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;
fn allocations() -> usize {
    ALLOCS.with(|c| c.get())
}

/// ẍ = −ω² x − 2ζω ẋ + u, x = [p, v].
struct Oscillator {
    omega: f64,
    zeta: f64,
}

impl Dynamics for Oscillator {
    type Workspace = ();
    fn nx(&self) -> usize {
        2
    }
    fn nu(&self) -> usize {
        1
    }
    fn dof(&self) -> usize {
        1
    }
    fn new_workspace(&self) {}
    fn eval(&self, _: &mut (), x: &[f64], u: &[f64], xdot: &mut [f64]) {
        xdot[0] = x[1];
        xdot[1] = -self.omega.powi(2) * x[0] - 2.0 * self.zeta * self.omega * x[1] + u[0];
    }
    fn eval_with_jacobians(
        &self,
        ws: &mut (),
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        a: &mut DMatrix<f64>,
        b: &mut DMatrix<f64>,
    ) {
        self.eval(ws, x, u, xdot);
        a.copy_from_slice(&[0.0, -self.omega.powi(2), 1.0, -2.0 * self.zeta * self.omega]);
        b.copy_from_slice(&[0.0, 1.0]);
    }
}

/// A nonlinear 3-state, 2-input model with a dense Jacobian.
struct Nonlinear;

impl Dynamics for Nonlinear {
    type Workspace = ();
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn dof(&self) -> usize {
        1
    }
    fn new_workspace(&self) {}
    fn eval(&self, _: &mut (), x: &[f64], u: &[f64], f: &mut [f64]) {
        f[0] = x[1] * x[2].cos() + u[0];
        f[1] = -x[0].sin() * u[1] + x[2] * x[2];
        f[2] = x[0] * x[1] - 0.5 * x[2] + u[0] * u[1];
    }
    fn eval_with_jacobians(
        &self,
        ws: &mut (),
        x: &[f64],
        u: &[f64],
        f: &mut [f64],
        a: &mut DMatrix<f64>,
        b: &mut DMatrix<f64>,
    ) {
        self.eval(ws, x, u, f);
        a.copy_from(&Matrix3::from_row_slice(&[
            0.0,
            x[2].cos(),
            -x[1] * x[2].sin(),
            -x[0].cos() * u[1],
            0.0,
            2.0 * x[2],
            x[1],
            x[0],
            -0.5,
        ]));
        b.copy_from(&Matrix3x2::from_row_slice(&[
            1.0,
            0.0,
            0.0,
            -x[0].sin(),
            u[1],
            u[0],
        ]));
    }
    fn hessian_contraction(
        &self,
        _: &mut (),
        x: &[f64],
        u: &[f64],
        w: &[f64],
        out: &mut DMatrix<f64>,
    ) -> bool {
        // z = (x0, x1, x2, u0, u1).
        out.fill(0.0);
        let mut add = |r: usize, c: usize, v: f64| {
            out[(r, c)] += v;
            if r != c {
                out[(c, r)] += v;
            }
        };
        add(1, 2, -w[0] * x[2].sin());
        add(2, 2, -w[0] * x[1] * x[2].cos());
        add(0, 0, w[1] * x[0].sin() * u[1]);
        add(0, 4, -w[1] * x[0].cos());
        add(2, 2, 2.0 * w[1]);
        add(0, 1, w[2]);
        add(3, 4, w[2]);
        true
    }
}

/// A cascade x0' = x1, x1' = x2, x2' = u0 and a decoupled x3' = −x3 + u1: the
/// RK4 step couples x0 to x2 and u0 only through several stages.
struct Cascade;

impl Dynamics for Cascade {
    type Workspace = ();
    fn nx(&self) -> usize {
        4
    }
    fn nu(&self) -> usize {
        2
    }
    fn dof(&self) -> usize {
        1
    }
    fn new_workspace(&self) {}
    fn eval(&self, _: &mut (), x: &[f64], u: &[f64], f: &mut [f64]) {
        f.copy_from_slice(&[x[1], x[2], u[0], -x[3] + u[1]]);
    }
    fn eval_with_jacobians(
        &self,
        ws: &mut (),
        x: &[f64],
        u: &[f64],
        f: &mut [f64],
        a: &mut DMatrix<f64>,
        b: &mut DMatrix<f64>,
    ) {
        self.eval(ws, x, u, f);
        a.fill(0.0);
        b.fill(0.0);
        let p = self.jacobian_pattern();
        for &(r, c) in &p.dfdx {
            a[(r, c)] = if r == 3 { -1.0 } else { 1.0 };
        }
        for &(r, c) in &p.dfdu {
            b[(r, c)] = 1.0;
        }
    }
    fn jacobian_pattern(&self) -> JacobianPattern {
        JacobianPattern {
            dfdx: vec![(0, 1), (1, 2), (3, 3)],
            dfdu: vec![(2, 0), (3, 1)],
        }
    }
}

/// The same model with a declared sparsity pattern (the zeros of `Nonlinear`).
struct SparseNonlinear;

impl Dynamics for SparseNonlinear {
    type Workspace = ();
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn dof(&self) -> usize {
        1
    }
    fn new_workspace(&self) {}
    fn eval(&self, ws: &mut (), x: &[f64], u: &[f64], f: &mut [f64]) {
        Nonlinear.eval(ws, x, u, f)
    }
    fn eval_with_jacobians(
        &self,
        ws: &mut (),
        x: &[f64],
        u: &[f64],
        f: &mut [f64],
        a: &mut DMatrix<f64>,
        b: &mut DMatrix<f64>,
    ) {
        Nonlinear.eval_with_jacobians(ws, x, u, f, a, b)
    }
    fn jacobian_pattern(&self) -> JacobianPattern {
        JacobianPattern {
            dfdx: vec![(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1), (2, 2)],
            dfdu: vec![(0, 0), (1, 1), (2, 0), (2, 1)],
        }
    }
}

/// Exact solution of the under-damped oscillator with constant u over time t.
fn oscillator_exact(o: &Oscillator, x0: [f64; 2], u: f64, t: f64) -> [f64; 2] {
    let (w, z) = (o.omega, o.zeta);
    let (sigma, wd) = (z * w, w * (1.0 - z * z).sqrt());
    let ps = u / (w * w);
    let (a, b) = (x0[0] - ps, (x0[1] + sigma * (x0[0] - ps)) / wd);
    let (s, c) = (wd * t).sin_cos();
    let e = (-sigma * t).exp();
    let p = e * (a * c + b * s) + ps;
    let v = e * (-sigma * (a * c + b * s) + wd * (-a * s + b * c));
    [p, v]
}

fn integrate<D: Dynamics>(model: &D, rk: Rk4, x0: &[f64], u: &[f64], steps: usize) -> Vec<f64> {
    let mut ws = rk.workspace(model);
    let mut x = x0.to_vec();
    let mut next = x.clone();
    for _ in 0..steps {
        rk.step(model, &mut ws, &x, u, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    x
}

#[test]
fn rk4_error_ratio_is_sixteen_when_h_halves() {
    let o = Oscillator {
        omega: 6.0,
        zeta: 0.05,
    };
    let (x0, u, t) = ([0.01, -0.2], [3.0], 1.0);
    let exact = oscillator_exact(&o, x0, u[0], t);
    let mut errors = Vec::new();
    for steps in [100usize, 200, 400] {
        let x = integrate(&o, Rk4::new(t / steps as f64, 1).unwrap(), &x0, &u, steps);
        errors.push(((x[0] - exact[0]).powi(2) + (x[1] - exact[1]).powi(2)).sqrt());
    }
    let r1 = errors[0] / errors[1];
    let r2 = errors[1] / errors[2];
    println!("RK4 errors {errors:?}, ratios {r1:.3} {r2:.3}");
    assert!((15.0..17.0).contains(&r1), "ratio {r1}");
    assert!((15.5..16.5).contains(&r2), "ratio {r2}");
    // The exact solution itself: at t = 0 it returns x0.
    let at0 = oscillator_exact(&o, x0, u[0], 0.0);
    assert_relative_eq!(at0[0], x0[0], epsilon = 1e-15);
    assert_relative_eq!(at0[1], x0[1], epsilon = 1e-15);
}

#[test]
fn substeps_equal_repeated_steps() {
    let x0 = [0.3, -0.1, 0.7];
    let u = [0.4, -1.2];
    let two = integrate(&Nonlinear, Rk4::new(0.01, 2).unwrap(), &x0, &u, 1);
    let halves = integrate(&Nonlinear, Rk4::new(0.005, 1).unwrap(), &x0, &u, 2);
    for i in 0..3 {
        assert_relative_eq!(two[i], halves[i], epsilon = 1e-15, max_relative = 1e-14);
    }
}

#[test]
fn rigid_arm_step_is_exact() {
    // q̈ = u constant: RK4 is exact for polynomials of degree ≤ 4.
    let arm = RigidArm { n: 3 };
    let rk = Rk4::new(0.01, 2).unwrap();
    let mut ws = rk.workspace(&arm);
    let x = [0.1, -0.2, 0.3, 1.0, -2.0, 0.5];
    let u = [4.0, -3.0, 10.0];
    let mut next = [0.0; 6];
    let mut fx = DMatrix::zeros(6, 6);
    let mut fu = DMatrix::zeros(6, 3);
    rk.step_with_sensitivities(&arm, &mut ws, &x, &u, &mut next, &mut fx, &mut fu);
    let h = 0.01;
    for i in 0..3 {
        assert_relative_eq!(
            next[i],
            x[i] + h * x[3 + i] + 0.5 * h * h * u[i],
            epsilon = 1e-15
        );
        assert_relative_eq!(next[3 + i], x[3 + i] + h * u[i], epsilon = 1e-15);
        assert_relative_eq!(fx[(i, 3 + i)], h, epsilon = 1e-16);
        assert_relative_eq!(fu[(i, i)], 0.5 * h * h, epsilon = 1e-17);
        assert_relative_eq!(fu[(3 + i, i)], h, epsilon = 1e-16);
    }
    let mut expected_fx = DMatrix::identity(6, 6);
    for i in 0..3 {
        expected_fx[(i, 3 + i)] = h;
    }
    assert_relative_eq!(fx, expected_fx, epsilon = 1e-15);
}

/// Central FD of the discrete map F(x, u) against the propagated sensitivities.
fn check_sensitivities<D: Dynamics>(model: &D, rk: Rk4, x: &[f64], u: &[f64]) -> f64 {
    let (nx, nu) = (model.nx(), model.nu());
    let mut ws = rk.workspace(model);
    let mut next = vec![0.0; nx];
    let mut fx = DMatrix::zeros(nx, nx);
    let mut fu = DMatrix::zeros(nx, nu);
    rk.step_with_sensitivities(model, &mut ws, x, u, &mut next, &mut fx, &mut fu);
    let mut plain = vec![0.0; nx];
    rk.step(model, &mut ws, x, u, &mut plain);
    for i in 0..nx {
        assert_relative_eq!(next[i], plain[i], epsilon = 1e-15, max_relative = 1e-14);
    }
    let eps = 1e-6;
    let mut worst: f64 = 0.0;
    let (mut plus, mut minus) = (vec![0.0; nx], vec![0.0; nx]);
    for j in 0..nx + nu {
        let (mut xp, mut up) = (x.to_vec(), u.to_vec());
        let (mut xm, mut um) = (x.to_vec(), u.to_vec());
        if j < nx {
            xp[j] += eps;
            xm[j] -= eps;
        } else {
            up[j - nx] += eps;
            um[j - nx] -= eps;
        }
        rk.step(model, &mut ws, &xp, &up, &mut plus);
        rk.step(model, &mut ws, &xm, &um, &mut minus);
        for i in 0..nx {
            let fd = (plus[i] - minus[i]) / (2.0 * eps);
            let an = if j < nx { fx[(i, j)] } else { fu[(i, j - nx)] };
            let err = (fd - an).abs() / (1.0 + an.abs());
            worst = worst.max(err);
            assert!(err < 1e-8, "entry ({i}, {j}): analytic {an}, FD {fd}");
        }
    }
    worst
}

#[test]
fn sensitivities_match_finite_differences() {
    let x = [0.3, -0.1, 0.7];
    let u = [0.4, -1.2];
    for rk in [Rk4::new(0.01, 2).unwrap(), Rk4::new(0.1, 3).unwrap()] {
        let w = check_sensitivities(&Nonlinear, rk, &x, &u);
        println!(
            "Nonlinear h={} M={}: max rel FD error {w:.2e}",
            rk.step, rk.substeps
        );
    }
    let o = Oscillator {
        omega: 18.6,
        zeta: 0.005,
    };
    check_sensitivities(&o, Rk4::new(0.01, 2).unwrap(), &[0.01, -0.3], &[2.0]);
}

#[test]
fn sparse_pattern_gives_the_dense_result() {
    let rk = Rk4::new(0.02, 2).unwrap();
    let x = [0.3, -0.1, 0.7];
    let u = [0.4, -1.2];
    let run = |sparse: bool| {
        let mut next = vec![0.0; 3];
        let mut fx = DMatrix::zeros(3, 3);
        let mut fu = DMatrix::zeros(3, 2);
        if sparse {
            let mut ws = rk.workspace(&SparseNonlinear);
            rk.step_with_sensitivities(
                &SparseNonlinear,
                &mut ws,
                &x,
                &u,
                &mut next,
                &mut fx,
                &mut fu,
            );
        } else {
            let mut ws = rk.workspace(&Nonlinear);
            rk.step_with_sensitivities(&Nonlinear, &mut ws, &x, &u, &mut next, &mut fx, &mut fu);
        }
        (next, fx, fu)
    };
    let (a, b) = (run(true), run(false));
    assert_eq!(a.0, b.0);
    assert_relative_eq!(a.1, b.1, epsilon = 1e-15);
    assert_relative_eq!(a.2, b.2, epsilon = 1e-15);
}

#[test]
fn steps_do_not_allocate() {
    let rk = Rk4::new(0.01, 2).unwrap();
    let mut ws = rk.workspace(&Nonlinear);
    let x = [0.3, -0.1, 0.7];
    let u = [0.4, -1.2];
    let mut next = [0.0; 3];
    let mut fx = DMatrix::zeros(3, 3);
    let mut fu = DMatrix::zeros(3, 2);
    let arm = RigidArm { n: 7 };
    let mut arm_ws = rk.workspace(&arm);
    let (ax, au) = ([0.1; 14], [0.5; 7]);
    let mut anext = [0.0; 14];
    let mut afx = DMatrix::zeros(14, 14);
    let mut afu = DMatrix::zeros(14, 7);
    let before = allocations();
    for _ in 0..10 {
        rk.step(&SparseNonlinear, &mut ws, &x, &u, &mut next);
        rk.step_with_sensitivities(
            &SparseNonlinear,
            &mut ws,
            &x,
            &u,
            &mut next,
            &mut fx,
            &mut fu,
        );
        rk.step_with_sensitivities(&arm, &mut arm_ws, &ax, &au, &mut anext, &mut afx, &mut afu);
    }
    assert_eq!(allocations(), before, "RK4 steps allocated");
}

#[test]
fn invalid_integrators_are_rejected() {
    assert!(Rk4::new(0.0, 1).is_err());
    assert!(Rk4::new(-0.01, 1).is_err());
    assert!(Rk4::new(f64::NAN, 1).is_err());
    assert!(Rk4::new(f64::INFINITY, 1).is_err());
    assert!(Rk4::new(0.01, 0).is_err());
    let rk = Rk4::new(0.01, 2).unwrap();
    assert_eq!((rk.step, rk.substeps), (0.01, 2));
}

/// Non-zeros (row, column) of [fx | fu] at (x, u).
fn nonzeros<D: Dynamics>(model: &D, rk: Rk4, x: &[f64], u: &[f64]) -> Vec<(usize, usize)> {
    let (nx, nu) = (model.nx(), model.nu());
    let mut ws = rk.workspace(model);
    let mut next = vec![0.0; nx];
    let mut fx = DMatrix::zeros(nx, nx);
    let mut fu = DMatrix::zeros(nx, nu);
    rk.step_with_sensitivities(model, &mut ws, x, u, &mut next, &mut fx, &mut fu);
    let mut out = Vec::new();
    for r in 0..nx {
        for c in 0..nx + nu {
            let v = if c < nx { fx[(r, c)] } else { fu[(r, c - nx)] };
            if v != 0.0 {
                out.push((r, c));
            }
        }
    }
    out
}

#[test]
fn step_pattern_is_the_structure_of_the_sensitivities() {
    let rk = Rk4::new(0.02, 2).unwrap();
    // Cascade: x0 reaches x2 and u0 through three stages; x3 is decoupled.
    let cascade = rk.step_pattern(4, 2, &Cascade.jacobian_pattern());
    let expected = vec![
        (0, 0),
        (0, 1),
        (0, 2),
        (0, 4),
        (1, 1),
        (1, 2),
        (1, 4),
        (2, 2),
        (2, 4),
        (3, 3),
        (3, 5),
    ];
    assert_eq!(cascade, expected);
    assert_eq!(
        nonzeros(&Cascade, rk, &[0.1, 0.2, 0.3, 0.4], &[1.0, 2.0]),
        expected
    );
    // Rigid arm: q_i on q_i, q̇_i, u_i; q̇_i on q̇_i, u_i.
    let arm = RigidArm { n: 3 };
    let pattern = rk.step_pattern(6, 3, &arm.jacobian_pattern());
    let mut expected = Vec::new();
    for i in 0..3 {
        expected.extend([(i, i), (i, 3 + i), (i, 6 + i)]);
    }
    for i in 0..3 {
        expected.extend([(3 + i, 3 + i), (3 + i, 6 + i)]);
    }
    expected.sort_unstable();
    assert_eq!(pattern, expected);
    let (x, u) = ([0.1, -0.2, 0.3, 1.0, -2.0, 0.5], [4.0, -3.0, 10.0]);
    assert_eq!(nonzeros(&arm, rk, &x, &u), expected);
    // The declared sparse model: the coupling makes the step dense, as the
    // default (dense) declaration says.
    let dense: Vec<_> = (0..3).flat_map(|r| (0..5).map(move |c| (r, c))).collect();
    assert_eq!(
        rk.step_pattern(3, 2, &SparseNonlinear.jacobian_pattern()),
        dense
    );
    assert_eq!(rk.step_pattern(3, 2, &Nonlinear.jacobian_pattern()), dense);
    assert_eq!(
        nonzeros(&Nonlinear, rk, &[0.3, -0.1, 0.7], &[0.4, -1.2]),
        dense
    );
}

/// ∇_z(λᵀF) = [∂F/∂x | ∂F/∂u]ᵀ λ.
fn adjoint_gradient<D: Dynamics>(model: &D, rk: Rk4, z: &[f64], lambda: &[f64]) -> Vec<f64> {
    let (nx, nu) = (model.nx(), model.nu());
    let mut ws = rk.workspace(model);
    let mut next = vec![0.0; nx];
    let mut fx = DMatrix::zeros(nx, nx);
    let mut fu = DMatrix::zeros(nx, nu);
    rk.step_with_sensitivities(
        model,
        &mut ws,
        &z[..nx],
        &z[nx..],
        &mut next,
        &mut fx,
        &mut fu,
    );
    (0..nx + nu)
        .map(|c| {
            (0..nx)
                .map(|r| lambda[r] * if c < nx { fx[(r, c)] } else { fu[(r, c - nx)] })
                .sum()
        })
        .collect()
}

#[test]
fn step_hessian_matches_finite_differences_of_the_adjoint_gradient() {
    let z = [0.3, -0.1, 0.7, 0.4, -1.2];
    let lambda = [0.8, -1.3, 0.5];
    for rk in [
        Rk4::new(0.05, 1).unwrap(),
        Rk4::new(0.1, 3).unwrap(),
        Rk4::new(0.3, 2).unwrap(),
    ] {
        let mut ws = rk.hessian_workspace(&Nonlinear);
        // Written into `out`: what it held before (the identity) must be gone.
        let mut h = DMatrix::identity(5, 5);
        assert!(rk.step_hessian(&Nonlinear, &mut ws, &z[..3], &z[3..], &lambda, &mut h));
        assert_relative_eq!(h, h.transpose(), epsilon = 1e-14);
        let eps = 1e-6;
        let mut worst: f64 = 0.0;
        for c in 0..5 {
            let (mut zp, mut zm) = (z, z);
            zp[c] += eps;
            zm[c] -= eps;
            let gp = adjoint_gradient(&Nonlinear, rk, &zp, &lambda);
            let gm = adjoint_gradient(&Nonlinear, rk, &zm, &lambda);
            for r in 0..5 {
                let fd = (gp[r] - gm[r]) / (2.0 * eps);
                let err = (fd - h[(r, c)]).abs() / (1.0 + fd.abs());
                worst = worst.max(err);
                assert!(
                    err < 1e-7,
                    "entry ({r}, {c}): analytic {}, FD {fd}",
                    h[(r, c)]
                );
            }
        }
        println!(
            "h={} M={}: max rel FD error of the step Hessian {worst:.2e}",
            rk.step, rk.substeps
        );
    }
    // A model without second derivatives says so.
    let rk = Rk4::new(0.01, 2).unwrap();
    let o = Oscillator {
        omega: 6.0,
        zeta: 0.05,
    };
    let mut ws = rk.hessian_workspace(&o);
    let mut h = DMatrix::zeros(3, 3);
    assert!(!rk.step_hessian(&o, &mut ws, &[0.1, 0.2], &[1.0], &[1.0, 1.0], &mut h));
}

#[test]
fn step_hessian_does_not_allocate() {
    let rk = Rk4::new(0.01, 2).unwrap();
    let mut ws = rk.hessian_workspace(&Nonlinear);
    let mut h = DMatrix::zeros(5, 5);
    let before = allocations();
    for _ in 0..10 {
        assert!(rk.step_hessian(
            &Nonlinear,
            &mut ws,
            &[0.3, -0.1, 0.7],
            &[0.4, -1.2],
            &[1.0, 2.0, 3.0],
            &mut h
        ));
    }
    assert_eq!(allocations(), before, "step_hessian allocated");
}

#[test]
fn ode_step_is_the_model_step_and_sees_the_stage_times() {
    // Time-invariant: the same arithmetic as the model step, bit for bit.
    let o = Oscillator {
        omega: 18.6,
        zeta: 0.005,
    };
    let rk = Rk4::new(0.01, 3).unwrap();
    let mut ws = rk.workspace(&o);
    let mut next = [0.0; 2];
    rk.step(&o, &mut ws, &[0.01, -0.3], &[2.0], &mut next);
    let mut x = [0.01, -0.3];
    rk.step_ode(&mut x, |_, x, xdot| {
        let mut ws = ();
        o.eval(&mut ws, x, &[2.0], xdot)
    });
    assert_eq!(x, next);
    // ẋ = τ²: RK4 integrates cubics in time exactly, so x(h) = h³/3 checks the
    // stage times τ = (m + c_i)δ of every substep.
    let rk = Rk4::new(0.3, 3).unwrap();
    let mut x = [0.0];
    rk.step_ode(&mut x, |tau, _, xdot| xdot[0] = tau * tau);
    assert_relative_eq!(x[0], 0.3f64.powi(3) / 3.0, max_relative = 1e-14);
}
