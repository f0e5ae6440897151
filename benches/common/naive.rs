//! The benches' naive baseline (not part of the library): an NLP wrapper whose
//! constraint Jacobian is central finite differences over the whole variable
//! vector (two full constraint evaluations per variable), as a setup without
//! analytic derivatives would do. `benches/solve.rs` uses it to measure what the
//! analytic sparse derivatives buy.

// Index loops mirror the maths (stages, rows, columns of several arrays at once).
#![allow(clippy::needless_range_loop)]

use beam_handling::solver::Nlp;

/// Wraps an [`Nlp`] and replaces its Jacobian values by central differences
/// (step ε^⅓·max(1, |x_i|)); the sparsity structure is the inner one.
/// (Forward differences are not accurate enough for Ipopt to reach tol 1e-8.)
pub struct FiniteDifferenceJacobian<N: Nlp> {
    inner: N,
    rows: Vec<usize>,
    cols: Vec<usize>,
    by_column: Vec<Vec<(usize, usize)>>,
    g0: Vec<f64>,
    g1: Vec<f64>,
    xp: Vec<f64>,
}

impl<N: Nlp> FiniteDifferenceJacobian<N> {
    /// Wrap `inner`.
    pub fn new(inner: N) -> Self {
        let nnz = inner.jacobian_nnz();
        let (mut rows, mut cols) = (vec![0; nnz], vec![0; nnz]);
        inner.jacobian_structure(&mut rows, &mut cols);
        let mut by_column = vec![Vec::new(); inner.num_variables()];
        for (e, (&r, &c)) in rows.iter().zip(&cols).enumerate() {
            by_column[c].push((e, r));
        }
        let m = inner.num_constraints();
        let n = inner.num_variables();
        Self {
            inner,
            rows,
            cols,
            by_column,
            g0: vec![0.0; m],
            g1: vec![0.0; m],
            xp: vec![0.0; n],
        }
    }
}

impl<N: Nlp> Nlp for FiniteDifferenceJacobian<N> {
    fn num_variables(&self) -> usize {
        self.inner.num_variables()
    }
    fn num_constraints(&self) -> usize {
        self.inner.num_constraints()
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        self.inner.variable_bounds(lower, upper)
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        self.inner.constraint_bounds(lower, upper)
    }
    fn initial_point(&self, x: &mut [f64]) {
        self.inner.initial_point(x)
    }
    fn objective(&mut self, x: &[f64], new_x: bool) -> Option<f64> {
        self.inner.objective(x, new_x)
    }
    fn gradient(&mut self, x: &[f64], new_x: bool, grad: &mut [f64]) -> bool {
        self.inner.gradient(x, new_x, grad)
    }
    fn constraints(&mut self, x: &[f64], new_x: bool, g: &mut [f64]) -> bool {
        self.inner.constraints(x, new_x, g)
    }
    fn jacobian_nnz(&self) -> usize {
        self.rows.len()
    }
    fn jacobian_structure(&self, rows: &mut [usize], cols: &mut [usize]) {
        rows.copy_from_slice(&self.rows);
        cols.copy_from_slice(&self.cols);
    }
    fn jacobian_values(&mut self, x: &[f64], _new_x: bool, values: &mut [f64]) -> bool {
        self.xp.copy_from_slice(x);
        for c in 0..x.len() {
            if self.by_column[c].is_empty() {
                continue;
            }
            let h = f64::EPSILON.cbrt() * x[c].abs().max(1.0);
            self.xp[c] = x[c] + h;
            if !self.inner.constraints(&self.xp, true, &mut self.g1) {
                return false;
            }
            self.xp[c] = x[c] - h;
            if !self.inner.constraints(&self.xp, true, &mut self.g0) {
                return false;
            }
            self.xp[c] = x[c];
            for &(e, r) in &self.by_column[c] {
                values[e] = (self.g1[r] - self.g0[r]) / (2.0 * h);
            }
        }
        // leave the inner caches at x
        self.inner.constraints(x, true, &mut self.g0)
    }
}
