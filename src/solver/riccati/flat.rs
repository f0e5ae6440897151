//! Any [`StagewiseProblem`] as a flat sparse [`Nlp`], so that the Ipopt
//! backend solves the same stagewise description as the Riccati backend
//! (the reference and fallback of issue 12).
//!
//! Variables are z_0, …, z_N in order (x_0 fixed by equal bounds at x̄_0);
//! the rows of stage k are [F_k − x_{k+1}; c_k; g_k]. Every stage block is
//! dense; the Hessian is block diagonal over the stages.

use nalgebra::DMatrix;

use super::problem::{StageDerivatives, StageDims, StageMultipliers, StageValues, validate};
use super::{RiccatiError, StagewiseProblem};
use crate::solver::Nlp;

/// Per-stage buffers of the flat adapter.
#[derive(Debug, Clone)]
struct Buffers {
    next: Vec<f64>,
    g: Vec<f64>,
    c: Vec<f64>,
    grad: Vec<f64>,
    dynamics: DMatrix<f64>,
    ineq: DMatrix<f64>,
    eq: DMatrix<f64>,
    hess: DMatrix<f64>,
}

/// A stagewise problem seen as a flat NLP (all memory allocated by
/// [`StagewiseNlp::new`]).
#[derive(Debug, Clone)]
pub struct StagewiseNlp<P> {
    problem: P,
    dims: Vec<StageDims>,
    /// Offset of z_k (k = 0..=N+1, the last is the total).
    zo: Vec<usize>,
    /// First row of stage k (k = 0..=N+1).
    ro: Vec<usize>,
    buf: Vec<Buffers>,
}

impl<P: StagewiseProblem> StagewiseNlp<P> {
    /// Wrap `problem`.
    ///
    /// # Errors
    /// As [`validate`].
    pub fn new(problem: P) -> Result<Self, RiccatiError> {
        let dims = validate(&problem)?;
        let n = dims.len() - 1;
        let (mut zo, mut ro, mut z, mut r) = (Vec::new(), Vec::new(), 0, 0);
        let mut buf = Vec::new();
        for k in 0..=n {
            let d = dims[k];
            let nxn = if k < n { dims[k + 1].nx } else { 0 };
            zo.push(z);
            ro.push(r);
            z += d.nz();
            r += nxn + d.ne + d.ng;
            buf.push(Buffers {
                next: vec![0.0; nxn],
                g: vec![0.0; d.ng],
                c: vec![0.0; d.ne],
                grad: vec![0.0; d.nz()],
                dynamics: DMatrix::zeros(nxn, d.nz()),
                ineq: DMatrix::zeros(d.ng, d.nz()),
                eq: DMatrix::zeros(d.ne, d.nz()),
                hess: DMatrix::zeros(d.nz(), d.nz()),
            });
        }
        zo.push(z);
        ro.push(r);
        Ok(Self {
            problem,
            dims,
            zo,
            ro,
            buf,
        })
    }

    /// The wrapped problem.
    pub fn problem(&self) -> &P {
        &self.problem
    }

    /// The wrapped problem, by value.
    pub fn into_problem(self) -> P {
        self.problem
    }

    /// Offset of z_k in the flat variables.
    pub fn offset(&self, k: usize) -> usize {
        self.zo[k]
    }

    fn nxn(&self, k: usize) -> usize {
        self.buf[k].next.len()
    }

    fn stages(&self) -> usize {
        self.dims.len()
    }

    fn values(&mut self, x: &[f64], k: usize) -> Option<f64> {
        let b = &mut self.buf[k];
        let mut cost = 0.0;
        let out = StageValues {
            cost: &mut cost,
            next: &mut b.next,
            ineq: &mut b.g,
            eq: &mut b.c,
        };
        self.problem
            .evaluate(k, &x[self.zo[k]..self.zo[k + 1]], out)
            .then_some(cost)
    }

    fn derivatives(&mut self, x: &[f64], k: usize) -> bool {
        let b = &mut self.buf[k];
        let out = StageDerivatives {
            grad: &mut b.grad,
            dynamics: &mut b.dynamics,
            ineq: &mut b.ineq,
            eq: &mut b.eq,
        };
        self.problem
            .derivatives(k, &x[self.zo[k]..self.zo[k + 1]], out)
    }
}

impl<P: StagewiseProblem> Nlp for StagewiseNlp<P> {
    fn num_variables(&self) -> usize {
        self.zo[self.stages()]
    }

    fn num_constraints(&self) -> usize {
        self.ro[self.stages()]
    }

    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        for k in 0..self.stages() {
            let r = self.zo[k]..self.zo[k + 1];
            self.problem.bounds(k, &mut lower[r.clone()], &mut upper[r]);
        }
        let nx = self.dims[0].nx;
        self.problem.initial_state(&mut lower[..nx]);
        self.problem.initial_state(&mut upper[..nx]);
    }

    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(0.0);
        upper.fill(0.0);
        for k in 0..self.stages() {
            let o = self.ro[k] + self.nxn(k) + self.dims[k].ne;
            let r = o..o + self.dims[k].ng;
            self.problem
                .ineq_bounds(k, &mut lower[r.clone()], &mut upper[r]);
        }
    }

    fn initial_point(&self, x: &mut [f64]) {
        for k in 0..self.stages() {
            self.problem
                .initial_guess(k, &mut x[self.zo[k]..self.zo[k + 1]]);
        }
        self.problem.initial_state(&mut x[..self.dims[0].nx]);
    }

    fn objective(&mut self, x: &[f64], _new_x: bool) -> Option<f64> {
        let mut f = 0.0;
        for k in 0..self.stages() {
            f += self.values(x, k)?;
        }
        Some(f)
    }

    fn gradient(&mut self, x: &[f64], _new_x: bool, grad: &mut [f64]) -> bool {
        for k in 0..self.stages() {
            if !self.derivatives(x, k) {
                return false;
            }
            grad[self.zo[k]..self.zo[k + 1]].copy_from_slice(&self.buf[k].grad);
        }
        true
    }

    fn constraints(&mut self, x: &[f64], _new_x: bool, out: &mut [f64]) -> bool {
        for k in 0..self.stages() {
            if self.values(x, k).is_none() {
                return false;
            }
            let (b, mut r) = (&self.buf[k], self.ro[k]);
            for (i, v) in b.next.iter().enumerate() {
                out[r] = v - x[self.zo[k + 1] + i];
                r += 1;
            }
            for v in b.c.iter().chain(&b.g) {
                out[r] = *v;
                r += 1;
            }
        }
        true
    }

    fn jacobian_nnz(&self) -> usize {
        (0..self.stages())
            .map(|k| {
                let d = self.dims[k];
                (self.nxn(k) + d.ne + d.ng) * d.nz() + self.nxn(k)
            })
            .sum()
    }

    fn jacobian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        let mut e = 0;
        for k in 0..self.stages() {
            let d = self.dims[k];
            for r in 0..self.nxn(k) + d.ne + d.ng {
                for c in 0..d.nz() {
                    (rows[e], cols[e]) = (self.ro[k] + r, self.zo[k] + c);
                    e += 1;
                }
            }
            for i in 0..self.nxn(k) {
                (rows[e], cols[e]) = (self.ro[k] + i, self.zo[k + 1] + i);
                e += 1;
            }
        }
    }

    fn jacobian_values(&mut self, x: &[f64], _new_x: bool, values: &mut [f64]) -> bool {
        let mut e = 0;
        for k in 0..self.stages() {
            if !self.derivatives(x, k) {
                return false;
            }
            let b = &self.buf[k];
            for m in [&b.dynamics, &b.eq, &b.ineq] {
                for r in 0..m.nrows() {
                    for c in 0..m.ncols() {
                        values[e] = m[(r, c)];
                        e += 1;
                    }
                }
            }
            for _ in 0..b.next.len() {
                values[e] = -1.0;
                e += 1;
            }
        }
        true
    }

    fn has_hessian(&self) -> bool {
        true
    }

    fn hessian_nnz(&self) -> usize {
        self.dims.iter().map(|d| d.nz() * (d.nz() + 1) / 2).sum()
    }

    fn hessian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        let mut e = 0;
        for k in 0..self.stages() {
            for r in 0..self.dims[k].nz() {
                for c in 0..=r {
                    (rows[e], cols[e]) = (self.zo[k] + r, self.zo[k] + c);
                    e += 1;
                }
            }
        }
    }

    fn hessian_values(
        &mut self,
        x: &[f64],
        _new_x: bool,
        obj_factor: f64,
        lambda: &[f64],
        _new_lambda: bool,
        values: &mut [f64],
    ) -> bool {
        let mut e = 0;
        for k in 0..self.stages() {
            let d = self.dims[k];
            let (o, nxn) = (self.ro[k], self.nxn(k));
            let m = StageMultipliers {
                objective: obj_factor,
                dynamics: &lambda[o..o + nxn],
                eq: &lambda[o + nxn..o + nxn + d.ne],
                ineq: &lambda[o + nxn + d.ne..o + nxn + d.ne + d.ng],
            };
            let h = &mut self.buf[k].hess;
            if !self
                .problem
                .hessian(k, &x[self.zo[k]..self.zo[k + 1]], m, h)
            {
                return false;
            }
            for r in 0..d.nz() {
                for c in 0..=r {
                    values[e] = h[(r, c)];
                    e += 1;
                }
            }
        }
        true
    }
}
