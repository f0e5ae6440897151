//! The Riccati backend: the stagewise problem description, the KKT solve
//! against a dense reference, and the interior point on toy problems.

use beam_handling::solver::riccati::{
    RiccatiError, StageDerivatives, StageDims, StageMultipliers, StageValues, StagewiseProblem,
    validate,
};
use nalgebra::DMatrix;

/// A cart (p, v) driven by its acceleration a, with a jerk limit carried by
/// state augmentation (w_k = a_{k−1}): min Σ a_k² + ρ(a_k − w_k)² to rest at
/// p = target, with |a| ≤ a_max, |a_k − w_k| ≤ da and a terminal equality.
#[derive(Debug, Clone)]
struct Cart {
    n: usize,
    h: f64,
    target: f64,
    a_max: f64,
    da: f64,
    rho: f64,
    /// Coefficient of a cubic cost term ε·p³ (makes the problem non-convex).
    cubic: f64,
    /// A lower == upper bound on u at stage 1 (invalid on purpose).
    fixed_bound: bool,
    /// A control at the terminal stage (invalid on purpose).
    terminal_control: bool,
}

impl Cart {
    fn new(n: usize) -> Self {
        Self {
            n,
            h: 0.1,
            target: 1.0,
            a_max: 10.0,
            da: 10.0,
            rho: 0.1,
            cubic: 0.0,
            fixed_bound: false,
            terminal_control: false,
        }
    }
}

impl StagewiseProblem for Cart {
    fn num_intervals(&self) -> usize {
        self.n
    }
    fn dims(&self, k: usize) -> StageDims {
        let terminal = k == self.n;
        StageDims {
            nx: 3,
            nu: usize::from(!terminal || self.terminal_control),
            ng: usize::from(!terminal && k >= 1),
            ne: if terminal { 2 } else { 0 },
        }
    }
    fn initial_state(&self, x0: &mut [f64]) {
        x0.fill(0.0);
    }
    fn initial_guess(&self, _k: usize, z: &mut [f64]) {
        z.fill(0.0);
    }
    fn bounds(&self, k: usize, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(f64::NEG_INFINITY);
        upper.fill(f64::INFINITY);
        if k < self.n {
            lower[3] = -self.a_max;
            upper[3] = self.a_max;
            if k == 1 && self.fixed_bound {
                lower[3] = 0.0;
                upper[3] = 0.0;
            }
        }
    }
    fn ineq_bounds(&self, _k: usize, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(-self.da);
        upper.fill(self.da);
    }
    fn evaluate(&mut self, k: usize, z: &[f64], out: StageValues<'_>) -> bool {
        let (p, v, w) = (z[0], z[1], z[2]);
        *out.cost = self.cubic * p * p * p;
        if k == self.n {
            out.eq[0] = p - self.target;
            out.eq[1] = v;
            return true;
        }
        let a = z[3];
        *out.cost += a * a + if k >= 1 { self.rho * (a - w) * (a - w) } else { 0.0 };
        out.next[0] = p + self.h * v + 0.5 * self.h * self.h * a;
        out.next[1] = v + self.h * a;
        out.next[2] = a;
        if k >= 1 {
            out.ineq[0] = a - w;
        }
        true
    }
    fn derivatives(&mut self, k: usize, z: &[f64], out: StageDerivatives<'_>) -> bool {
        out.grad.fill(0.0);
        out.grad[0] = 3.0 * self.cubic * z[0] * z[0];
        if k == self.n {
            out.eq.fill(0.0);
            out.eq[(0, 0)] = 1.0;
            out.eq[(1, 1)] = 1.0;
            return true;
        }
        let (w, a) = (z[2], z[3]);
        out.grad[3] = 2.0 * a;
        if k >= 1 {
            out.grad[3] += 2.0 * self.rho * (a - w);
            out.grad[2] = -2.0 * self.rho * (a - w);
            out.ineq.fill(0.0);
            out.ineq[(0, 3)] = 1.0;
            out.ineq[(0, 2)] = -1.0;
        }
        let d = &mut *out.dynamics;
        d.fill(0.0);
        d[(0, 0)] = 1.0;
        d[(0, 1)] = self.h;
        d[(0, 3)] = 0.5 * self.h * self.h;
        d[(1, 1)] = 1.0;
        d[(1, 3)] = self.h;
        d[(2, 3)] = 1.0;
        true
    }
    fn hessian(
        &mut self,
        k: usize,
        z: &[f64],
        m: StageMultipliers<'_>,
        hess: &mut DMatrix<f64>,
    ) -> bool {
        hess.fill(0.0);
        hess[(0, 0)] = m.objective * 6.0 * self.cubic * z[0];
        if k < self.n {
            hess[(3, 3)] = m.objective * 2.0;
            if k >= 1 {
                let r = 2.0 * m.objective * self.rho;
                hess[(3, 3)] += r;
                hess[(2, 2)] += r;
                hess[(2, 3)] -= r;
                hess[(3, 2)] -= r;
            }
        }
        true
    }
}

#[test]
fn validate_accepts_a_well_formed_problem_and_returns_its_sizes() {
    let dims = validate(&Cart::new(4)).unwrap();
    assert_eq!(dims.len(), 5);
    assert_eq!(dims[0].nz(), 4);
    assert_eq!(dims[4].nu, 0);
    assert_eq!(dims[4].ne, 2);
    assert_eq!(dims[2].ng, 1);
}

#[test]
fn validate_rejects_fixed_bounds_terminal_controls_and_empty_horizons() {
    let mut cart = Cart::new(4);
    cart.fixed_bound = true;
    let e = validate(&cart).unwrap_err();
    assert!(matches!(&e, RiccatiError::InvalidProblem(m) if m.contains("equality row")), "{e}");
    let mut cart = Cart::new(4);
    cart.terminal_control = true;
    let e = validate(&cart).unwrap_err();
    assert!(matches!(&e, RiccatiError::InvalidProblem(m) if m.contains("terminal")), "{e}");
    let e = validate(&Cart::new(0)).unwrap_err();
    assert!(matches!(&e, RiccatiError::InvalidProblem(m) if m.contains("N = 0")), "{e}");
}
