//! The Riccati solve of the stagewise equality-constrained QP (the interior
//! point's Newton system); the recursion is derived in the [module
//! docs](super).
//!
//! [`RiccatiKkt::factor`] depends on the matrices only (H_k, [A_k B_k],
//! [C_k D_k], δ_w); [`RiccatiKkt::solve`] on the vectors, so that iterative
//! refinement re-uses one factorisation. Every block is allocated once by
//! [`RiccatiKkt::new`]; neither call allocates.

// Index loops mirror the maths (pivots, rows and columns of several blocks).
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};
use thiserror::Error;

use super::StageDims;

/// Matrices of stage k of the QP, in z_k = (x_k, u_k) order.
#[derive(Debug, Clone, PartialEq)]
pub struct StageMatrices {
    /// H_k (nz_k × nz_k, symmetric).
    pub hess: DMatrix<f64>,
    /// [A_k B_k] (nx_{k+1} × nz_k; 0 rows at k = N).
    pub dynamics: DMatrix<f64>,
    /// [C_k D_k] (ne_k × nz_k).
    pub eq: DMatrix<f64>,
}

impl StageMatrices {
    /// Zero matrices for the sizes of stage k and nx_{k+1} (0 at k = N).
    pub fn zeros(dims: &StageDims, nx_next: usize) -> Self {
        Self {
            hess: DMatrix::zeros(dims.nz(), dims.nz()),
            dynamics: DMatrix::zeros(nx_next, dims.nz()),
            eq: DMatrix::zeros(dims.ne, dims.nz()),
        }
    }
}

/// Vectors of stage k of the QP.
#[derive(Debug, Clone, PartialEq)]
pub struct StageVectors {
    /// h_k (nz_k).
    pub grad: DVector<f64>,
    /// b_k (nx_{k+1}; empty at k = N).
    pub dynamics: DVector<f64>,
    /// e_k (ne_k).
    pub eq: DVector<f64>,
}

/// The QP's vectors: per stage h, b, e, and x̄_0 (the fixed step of x_0).
/// The same shape holds a KKT residual (stationarity, dynamics, equality and
/// initial-state rows).
#[derive(Debug, Clone, PartialEq)]
pub struct KktVectors {
    /// Stages 0..=N.
    pub stages: Vec<StageVectors>,
    /// x̄_0 (nx_0).
    pub x0: DVector<f64>,
}

impl KktVectors {
    /// Zero vectors for the given stage sizes (k = 0..=N).
    pub fn zeros(dims: &[StageDims]) -> Self {
        let n = dims.len() - 1;
        Self {
            stages: (0..=n)
                .map(|k| StageVectors {
                    grad: DVector::zeros(dims[k].nz()),
                    dynamics: DVector::zeros(if k < n { dims[k + 1].nx } else { 0 }),
                    eq: DVector::zeros(dims[k].ne),
                })
                .collect(),
            x0: DVector::zeros(dims[0].nx),
        }
    }

    /// max |entry|.
    pub fn norm_inf(&self) -> f64 {
        let mut m = self.x0.amax();
        for s in &self.stages {
            m = m.max(s.grad.amax()).max(s.dynamics.amax()).max(s.eq.amax());
        }
        m
    }
}

/// A primal-dual point of the QP: z_k, λ_k (λ_0 of x_0 = x̄_0, λ_{k+1} of the
/// dynamics of stage k) and μ_k.
#[derive(Debug, Clone, PartialEq)]
pub struct KktPoint {
    /// z_k = (x_k, u_k), k = 0..=N.
    pub z: Vec<DVector<f64>>,
    /// λ_k (nx_k), k = 0..=N.
    pub lambda: Vec<DVector<f64>>,
    /// μ_k (ne_k), k = 0..=N.
    pub mu: Vec<DVector<f64>>,
}

impl KktPoint {
    /// Zeros for the given stage sizes.
    pub fn zeros(dims: &[StageDims]) -> Self {
        Self {
            z: dims.iter().map(|d| DVector::zeros(d.nz())).collect(),
            lambda: dims.iter().map(|d| DVector::zeros(d.nx)).collect(),
            mu: dims.iter().map(|d| DVector::zeros(d.ne)).collect(),
        }
    }
}

/// Why a factorisation cannot give a Newton step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum KktFailure {
    /// The reduced Hessian Tᵀ(R_k + B_kᵀP_{k+1}B_k)T of `stage` is not
    /// positive definite: the KKT matrix does not have the inertia of a
    /// minimum (raise the primal regularisation δ_w).
    #[error("wrong inertia: the reduced Hessian of stage {stage} is not positive definite")]
    WrongInertia {
        /// The stage whose reduced Hessian failed.
        stage: usize,
    },
    /// `rows` equality rows propagated back to x_0 could not be met by any
    /// control: the constraints are dependent or uncontrollable (LICQ fails).
    #[error(
        "{rows} equality rows cannot be satisfied by any control (they propagate back to the \
         fixed x_0): the constraints are dependent or uncontrollable; remove or relax them"
    )]
    DependentConstraints {
        /// Number of rows left on x_0.
        rows: usize,
    },
    /// A matrix has the wrong shape.
    #[error(
        "stage {stage}: {what} has shape {rows}×{cols}, expected {expected_rows}×{expected_cols}"
    )]
    Shape {
        /// The stage.
        stage: usize,
        /// Which matrix.
        what: &'static str,
        /// Actual rows.
        rows: usize,
        /// Actual columns.
        cols: usize,
        /// Expected rows.
        expected_rows: usize,
        /// Expected columns.
        expected_cols: usize,
    },
}

/// The row reduction E[M_u M_x] of a stage's stacked equality rows.
#[derive(Debug, Clone)]
struct Elimination {
    nu: usize,
    /// Stacked rows this factorisation: ne + m_{k+1}.
    rows: usize,
    /// ρ: pivots over the u columns.
    rank_u: usize,
    /// m_k: x-only rows passed to stage k−1.
    rows_x: usize,
    /// E[M_u M_x] (r × (nu + nx)), u columns first.
    w: DMatrix<f64>,
    /// Elimination multipliers (r × r, strictly lower part; entry (i, j)
    /// at the row index i had at step j).
    l: DMatrix<f64>,
    /// Row swapped with pivot row j.
    swaps: Vec<usize>,
    /// Column of pivot j (u columns 0..nu, x columns nu..).
    pivcol: Vec<usize>,
    used: Vec<bool>,
}

impl Elimination {
    /// Gaussian elimination with full pivoting of rows `first..rows` of w
    /// over `cols`, continuing the pivot sequence at `first`; returns the
    /// number of pivots. Entries below 1e-11 · (largest entry of the block)
    /// count as zero, and so do entries below `rel` · (first pivot): over the
    /// u columns such a pivot is deferred, its row passed back to stage k−1
    /// (see the module docs).
    fn eliminate(&mut self, first: usize, cols: std::ops::Range<usize>, rel: f64) -> usize {
        let rows = self.rows;
        let mut scale = 0.0f64;
        for i in first..rows {
            for c in cols.clone() {
                scale = scale.max(self.w[(i, c)].abs());
            }
        }
        let mut tol = 1e-11 * scale;
        let mut j = first;
        while j < rows {
            let (mut best, mut bi, mut bc) = (0.0, j, cols.start);
            for c in cols.clone() {
                if self.used[c] {
                    continue;
                }
                for i in j..rows {
                    let a = self.w[(i, c)].abs();
                    if a > best {
                        (best, bi, bc) = (a, i, c);
                    }
                }
            }
            if best <= tol || best == 0.0 {
                break;
            }
            if j == first {
                tol = tol.max(rel * best);
            }
            // L keeps each multiplier at the row it had at its own step, as
            // `apply_e` replays the swaps interleaved with the eliminations.
            self.w.swap_rows(j, bi);
            self.swaps[j] = bi;
            self.pivcol[j] = bc;
            self.used[bc] = true;
            let pivot = self.w[(j, bc)];
            for i in j + 1..rows {
                let f = self.w[(i, bc)] / pivot;
                self.l[(i, j)] = f;
                if f != 0.0 {
                    for c in 0..self.w.ncols() {
                        let v = self.w[(j, c)];
                        self.w[(i, c)] -= f * v;
                    }
                }
                self.w[(i, bc)] = 0.0;
            }
            j += 1;
        }
        j - first
    }

    fn pivots(&self) -> usize {
        self.rank_u + self.rows_x
    }

    /// v ← E v (rows of the stacked system).
    fn apply_e(&self, v: &mut DVector<f64>) {
        for j in 0..self.pivots() {
            v.swap_rows(j, self.swaps[j]);
            let vj = v[j];
            for i in j + 1..self.rows {
                v[i] -= self.l[(i, j)] * vj;
            }
        }
    }

    /// v ← Eᵀ v.
    fn apply_et(&self, v: &mut DVector<f64>) {
        for j in (0..self.pivots()).rev() {
            let mut s = v[j];
            for i in j + 1..self.rows {
                s -= self.l[(i, j)] * v[i];
            }
            v[j] = s;
            v.swap_rows(j, self.swaps[j]);
        }
    }

    /// Solve the pivot rows U u + c = 0 for the pivot controls of `u`,
    /// keeping its free entries; `c(i)` is the constant of pivot row i.
    fn back_substitute(&self, u: &mut DVector<f64>, c: impl Fn(usize) -> f64) {
        for i in 0..self.rank_u {
            u[self.pivcol[i]] = 0.0;
        }
        for i in (0..self.rank_u).rev() {
            let mut s = c(i);
            for col in 0..self.nu {
                if col != self.pivcol[i] {
                    s += self.w[(i, col)] * u[col];
                }
            }
            u[self.pivcol[i]] = -s / self.w[(i, self.pivcol[i])];
        }
    }

    /// Solve U_1ᵀ ω_1 = −g over the pivot columns into the first ρ entries
    /// of `omega`.
    fn multipliers(&self, g: &DVector<f64>, omega: &mut DVector<f64>) {
        for j in 0..self.rank_u {
            let c = self.pivcol[j];
            let mut acc = -g[c];
            for i in 0..j {
                acc -= self.w[(i, c)] * omega[i];
            }
            omega[j] = acc / self.w[(j, c)];
        }
    }
}

/// Dense kernels on column-major storage. Each fixes its order of summation
/// (an entry of a matrix-vector product sums its terms in column order, a dot
/// product in four interleaved partial sums) and vectorises across entries
/// only, so the AVX2 and the baseline builds of the recursion give identical
/// results.
mod dense {
    use nalgebra::DMatrix;

    /// y += a x.
    #[inline(always)]
    pub fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
        for (yi, xi) in y.iter_mut().zip(x) {
            *yi += a * xi;
        }
    }

    /// xᵀy, as four interleaved partial sums added at the end.
    #[inline(always)]
    pub fn dot(x: &[f64], y: &[f64]) -> f64 {
        let n = x.len().min(y.len());
        let (x, y) = (&x[..n], &y[..n]);
        let mut acc = [0.0; 4];
        let (xc, yc) = (x.chunks_exact(4), y.chunks_exact(4));
        let (xr, yr) = (xc.remainder(), yc.remainder());
        for (a, b) in xc.zip(yc) {
            for l in 0..4 {
                acc[l] += a[l] * b[l];
            }
        }
        for (l, (a, b)) in xr.iter().zip(yr).enumerate() {
            acc[l] += a * b;
        }
        (acc[0] + acc[1]) + (acc[2] + acc[3])
    }

    /// Rows r0..r0 + n of column c of `m`.
    #[inline(always)]
    pub fn col(m: &DMatrix<f64>, c: usize, r0: usize, n: usize) -> &[f64] {
        let o = c * m.nrows() + r0;
        &m.as_slice()[o..o + n]
    }

    /// Rows r0..r0 + n of column c of `m`, mutable.
    #[inline(always)]
    pub fn col_mut(m: &mut DMatrix<f64>, c: usize, r0: usize, n: usize) -> &mut [f64] {
        let o = c * m.nrows() + r0;
        &mut m.as_mut_slice()[o..o + n]
    }

    /// y += Σ_j a_j d[o_j..o_j + y.len()] over the terms (o_j, a_j), four
    /// rows at a time with the partial sums in registers; each entry sums
    /// its terms in order, as a sequence of axpy updates would.
    #[inline(always)]
    pub fn combine<I>(y: &mut [f64], d: &[f64], terms: I)
    where
        I: Iterator<Item = (usize, f64)> + Clone,
    {
        let n = y.len();
        let full = n - n % 4;
        let (head, tail) = y.split_at_mut(full);
        for (b, yb) in head.chunks_exact_mut(4).enumerate() {
            let i = 4 * b;
            let mut acc = [yb[0], yb[1], yb[2], yb[3]];
            for (o, a) in terms.clone() {
                let x = &d[o + i..o + i + 4];
                for l in 0..4 {
                    acc[l] += a * x[l];
                }
            }
            yb.copy_from_slice(&acc);
        }
        for (l, yi) in tail.iter_mut().enumerate() {
            let i = full + l;
            let mut acc = *yi;
            for (o, a) in terms.clone() {
                acc += a * d[o + i];
            }
            *yi = acc;
        }
    }

    /// y += A x with A the block of `a` at (r0, c0) of y.len() rows and
    /// x.len() columns.
    #[inline(always)]
    pub fn gemv_n(y: &mut [f64], a: &DMatrix<f64>, r0: usize, c0: usize, x: &[f64]) {
        let ld = a.nrows();
        let terms = x
            .iter()
            .enumerate()
            .map(|(c, &xc)| ((c0 + c) * ld + r0, xc));
        combine(y, a.as_slice(), terms);
    }

    /// y += Aᵀx with A the block of `a` at (r0, c0) of x.len() rows and
    /// y.len() columns.
    #[inline(always)]
    pub fn gemv_t(y: &mut [f64], a: &DMatrix<f64>, r0: usize, c0: usize, x: &[f64]) {
        for (c, yc) in y.iter_mut().enumerate() {
            *yc += dot(col(a, c0 + c, r0, x.len()), x);
        }
    }

    /// Copy the lower triangle of the leading n × n block to the upper, in
    /// columns `from..n` only.
    #[inline(always)]
    pub fn mirror_lower(a: &mut DMatrix<f64>, n: usize, from: usize) {
        let ld = a.nrows();
        let d = a.as_mut_slice();
        for j in from..n {
            for i in 0..j {
                d[j * ld + i] = d[i * ld + j];
            }
        }
    }
}

use dense::{axpy, col, col_mut, combine, dot, gemv_n, gemv_t, mirror_lower};

/// The non-zeros of [A_k B_k] by columns, gathered by every factorisation:
/// the recursion's products with [A B] then cost its non-zeros (the OCP's
/// carried inputs give zero columns, the arm's double integrator sparse
/// rows), not nx_{k+1} · nz_k.
#[derive(Debug, Clone)]
struct SparseCols {
    rows: usize,
    /// Column c holds entries start[c]..start[c + 1] of `row` and `val`.
    start: Vec<usize>,
    row: Vec<usize>,
    val: Vec<f64>,
}

impl SparseCols {
    fn new(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            start: vec![0; cols + 1],
            row: vec![0; rows * cols],
            val: vec![0.0; rows * cols],
        }
    }

    #[inline(always)]
    fn gather(&mut self, m: &DMatrix<f64>) {
        let mut n = 0;
        for c in 0..m.ncols() {
            self.start[c] = n;
            for (r, &v) in col(m, c, 0, self.rows).iter().enumerate() {
                if v != 0.0 {
                    self.row[n] = r;
                    self.val[n] = v;
                    n += 1;
                }
            }
        }
        self.start[m.ncols()] = n;
    }

    /// (rows, values) of column c.
    #[inline(always)]
    fn col(&self, c: usize) -> (&[usize], &[f64]) {
        let (a, b) = (self.start[c], self.start[c + 1]);
        (&self.row[a..b], &self.val[a..b])
    }

    /// The terms (offset, value) of column c for [`combine`] over a
    /// column-major matrix whose column r starts at r · ld + r0: y +=
    /// X[:, rows] · values.
    #[inline(always)]
    fn terms(
        &self,
        c: usize,
        ld: usize,
        r0: usize,
    ) -> impl Iterator<Item = (usize, f64)> + Clone + '_ {
        let (rows, vals) = self.col(c);
        rows.iter().zip(vals).map(move |(&r, &v)| (r * ld + r0, v))
    }

    /// y += M x over the first x.len() columns.
    #[inline(always)]
    fn gemv_n(&self, y: &mut [f64], x: &[f64]) {
        for (c, &xc) in x.iter().enumerate() {
            let (rows, vals) = self.col(c);
            for (&r, &v) in rows.iter().zip(vals) {
                y[r] += v * xc;
            }
        }
    }

    /// y[c] += M[:, c]·x for the first y.len() columns.
    #[inline(always)]
    fn gemv_t(&self, y: &mut [f64], x: &[f64]) {
        for (c, yc) in y.iter_mut().enumerate() {
            let (rows, vals) = self.col(c);
            let mut acc = 0.0;
            for (&r, &v) in rows.iter().zip(vals) {
                acc += v * x[r];
            }
            *yc += acc;
        }
    }
}

/// Per-stage blocks of the factorisation.
#[derive(Debug, Clone)]
struct StageWork {
    nx: usize,
    nu: usize,
    ne: usize,
    el: Elimination,
    /// [A_k B_k] of the last factorisation.
    ab: SparseCols,
    /// Ĥ (nz × nz, symmetric).
    hh: DMatrix<f64>,
    /// P_{k+1}[A B] (nx_{k+1} × nz) and its transpose (nz × nx_{k+1}).
    pab: DMatrix<f64>,
    pab_t: DMatrix<f64>,
    /// Free u columns (nf = nu − ρ).
    free: Vec<usize>,
    /// T (nu × nf), K₀ᵀ (nx × nu), Ĥ_uu T (nu × nf), (Ĥ_ux + Ĥ_uu K₀)ᵀ
    /// (nx × nu); only for ρ > 0 (else T = I, K₀ = 0).
    t: DMatrix<f64>,
    k0_t: DMatrix<f64>,
    hut: DMatrix<f64>,
    w_t: DMatrix<f64>,
    /// Cholesky factor L of H_v (nf × nf, lower).
    hv: DMatrix<f64>,
    /// H_xv = Ĥ_xu T + K₀ᵀĤ_uu T (nx × nf), overwritten by Y = H_xv L⁻ᵀ and
    /// then by H_xv H_v⁻¹.
    hxv: DMatrix<f64>,
    /// Kᵀ (nx × nu), P_k (nx × nx, symmetric).
    kk_t: DMatrix<f64>,
    p: DMatrix<f64>,
    // Vectors of the solve.
    hvec: DVector<f64>,
    mvec: DVector<f64>,
    kvec: DVector<f64>,
    k0v: DVector<f64>,
    vu: DVector<f64>,
    vf: DVector<f64>,
    pvec: DVector<f64>,
    pb: DVector<f64>,
    /// ν_k (multipliers of the x-only rows), ω (stacked multipliers).
    nu_x: DVector<f64>,
    omega: DVector<f64>,
}

impl StageWork {
    fn new(d: &StageDims, nx_next: usize) -> Self {
        let (nx, nu, ne) = (d.nx, d.nu, d.ne);
        let nz = nx + nu;
        let r = ne + nx_next;
        Self {
            nx,
            nu,
            ne,
            el: Elimination {
                nu,
                rows: 0,
                rank_u: 0,
                rows_x: 0,
                w: DMatrix::zeros(r, nz),
                l: DMatrix::zeros(r, r),
                swaps: vec![0; r],
                pivcol: vec![0; r],
                used: vec![false; nz],
            },
            ab: SparseCols::new(nx_next, nz),
            hh: DMatrix::zeros(nz, nz),
            pab: DMatrix::zeros(nx_next, nz),
            pab_t: DMatrix::zeros(nz, nx_next),
            free: vec![0; nu],
            t: DMatrix::zeros(nu, nu),
            k0_t: DMatrix::zeros(nx, nu),
            hut: DMatrix::zeros(nu, nu),
            w_t: DMatrix::zeros(nx, nu),
            hv: DMatrix::zeros(nu, nu),
            hxv: DMatrix::zeros(nx, nu),
            kk_t: DMatrix::zeros(nx, nu),
            p: DMatrix::zeros(nx, nx),
            hvec: DVector::zeros(nz),
            mvec: DVector::zeros(r),
            kvec: DVector::zeros(nu),
            k0v: DVector::zeros(nu),
            vu: DVector::zeros(nu),
            vf: DVector::zeros(nu),
            pvec: DVector::zeros(nx),
            pb: DVector::zeros(nx_next),
            nu_x: DVector::zeros(nx),
            omega: DVector::zeros(r),
        }
    }

    fn nf(&self) -> usize {
        self.nu - self.el.rank_u
    }
}

/// In-place Cholesky of the leading n × n block (lower triangle); `false`
/// if it is not numerically positive definite.
#[inline(always)]
fn cholesky(a: &mut DMatrix<f64>, n: usize) -> bool {
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if d.is_nan() || d <= 1e-14 * a[(j, j)].abs().max(f64::MIN_POSITIVE) {
            return false;
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / d;
        }
    }
    true
}

/// Solve (L Lᵀ) y = b in place for the first n entries of `b`.
#[inline(always)]
fn cholesky_solve(l: &DMatrix<f64>, n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// AVX2 and FMA detected on this CPU (the kernels use AVX2 only: no fused
/// multiply-add, so both builds round alike).
fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Run `f(args)` (an `#[inline(always)]` function) in a copy compiled for
/// AVX2 when `simd` is set, else in the baseline build.
macro_rules! simd_dispatch {
    ($simd:expr, $f:ident($($arg:expr),* $(,)?)) => {{
        #[cfg(target_arch = "x86_64")]
        {
            if $simd {
                // SAFETY: `simd` is only set when AVX2 was detected at run
                // time (`simd_available`).
                unsafe { avx2::$f($($arg),*) }
            } else {
                $f($($arg),*)
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = $simd;
            $f($($arg),*)
        }
    }};
}

/// The recursion compiled for AVX2 (the same code, inlined).
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{KktPoint, KktVectors, StageMatrices, StageWork};

    #[target_feature(enable = "avx2")]
    pub fn factor_all(st: &mut [StageWork], m: &[StageMatrices], delta_w: f64) -> Option<usize> {
        super::factor_all(st, m, delta_w)
    }

    #[target_feature(enable = "avx2")]
    pub fn solve_once(
        st: &mut [StageWork],
        m: &[StageMatrices],
        delta: f64,
        v: &KktVectors,
        sol: &mut KktPoint,
    ) {
        super::solve_once(st, m, delta, v, sol)
    }

    #[target_feature(enable = "avx2")]
    pub fn residual_of(
        m: &[StageMatrices],
        delta: f64,
        v: &KktVectors,
        sol: &KktPoint,
        out: &mut KktVectors,
        factored: Option<&[StageWork]>,
    ) -> f64 {
        super::residual_of(m, delta, v, sol, out, factored)
    }
}

/// The Riccati factorisation and solve of a stagewise KKT system.
#[derive(Debug, Clone)]
pub struct RiccatiKkt {
    stages: Vec<StageWork>,
    delta: f64,
    residual: KktVectors,
    correction: KktPoint,
    /// Run the recursion's AVX2 build (detected at [`RiccatiKkt::new`]).
    simd: bool,
    /// Maximum iterative-refinement steps per solve.
    pub refinement_steps: usize,
}

impl RiccatiKkt {
    /// Allocate every block for the stage sizes `dims` (k = 0..=N; only nx,
    /// nu and ne are read).
    pub fn new(dims: &[StageDims]) -> Self {
        let n = dims.len() - 1;
        Self {
            stages: (0..=n)
                .map(|k| StageWork::new(&dims[k], if k < n { dims[k + 1].nx } else { 0 }))
                .collect(),
            delta: 0.0,
            residual: KktVectors::zeros(dims),
            correction: KktPoint::zeros(dims),
            simd: simd_available(),
            refinement_steps: 3,
        }
    }

    fn check_shapes(&self, m: &[StageMatrices]) -> Result<(), KktFailure> {
        let n = self.stages.len() - 1;
        for (k, s) in self.stages.iter().enumerate() {
            let nz = s.nx + s.nu;
            let nxn = if k < n { self.stages[k + 1].nx } else { 0 };
            let mk = m.get(k).ok_or(KktFailure::Shape {
                stage: k,
                what: "stage list",
                rows: m.len(),
                cols: 0,
                expected_rows: n + 1,
                expected_cols: 0,
            })?;
            for (what, a, r, c) in [
                ("H", &mk.hess, nz, nz),
                ("[A B]", &mk.dynamics, nxn, nz),
                ("[C D]", &mk.eq, s.ne, nz),
            ] {
                if a.shape() != (r, c) {
                    return Err(KktFailure::Shape {
                        stage: k,
                        what,
                        rows: a.nrows(),
                        cols: a.ncols(),
                        expected_rows: r,
                        expected_cols: c,
                    });
                }
            }
        }
        Ok(())
    }

    /// Factorise H_k + δ_w I, [A_k B_k], [C_k D_k] by the backward recursion
    /// (H_k is read as symmetric: its lower triangle).
    ///
    /// # Errors
    /// [`KktFailure::WrongInertia`] at the first (latest) stage whose reduced
    /// Hessian is not positive definite; [`KktFailure::DependentConstraints`]
    /// when equality rows reach x_0; [`KktFailure::Shape`] on a wrong shape.
    pub fn factor(&mut self, m: &[StageMatrices], delta_w: f64) -> Result<(), KktFailure> {
        self.check_shapes(m)?;
        self.delta = delta_w;
        let failed = simd_dispatch!(self.simd, factor_all(&mut self.stages, m, delta_w));
        if let Some(stage) = failed {
            return Err(KktFailure::WrongInertia { stage });
        }
        if self.stages[0].el.rows_x > 0 {
            return Err(KktFailure::DependentConstraints {
                rows: self.stages[0].el.rows_x,
            });
        }
        Ok(())
    }

    /// Solve the factorised system for the vectors `v` into `sol`, with
    /// iterative refinement; returns the final residual ‖K·sol + v‖_∞
    /// relative to max(1, ‖v‖_∞). Call after a successful
    /// [`RiccatiKkt::factor`] with the same matrices.
    pub fn solve(&mut self, m: &[StageMatrices], v: &KktVectors, sol: &mut KktPoint) -> f64 {
        let (simd, delta) = (self.simd, self.delta);
        simd_dispatch!(simd, solve_once(&mut self.stages, m, delta, v, sol));
        let scale = v.norm_inf().max(1.0);
        let mut res = simd_dispatch!(
            simd,
            residual_of(m, delta, v, sol, &mut self.residual, Some(&self.stages))
        ) / scale;
        for _ in 0..self.refinement_steps {
            if res <= 1e-15 {
                break;
            }
            simd_dispatch!(
                simd,
                solve_once(
                    &mut self.stages,
                    m,
                    delta,
                    &self.residual,
                    &mut self.correction,
                )
            );
            for k in 0..sol.z.len() {
                sol.z[k] += &self.correction.z[k];
                sol.lambda[k] += &self.correction.lambda[k];
                sol.mu[k] += &self.correction.mu[k];
            }
            let new = simd_dispatch!(
                simd,
                residual_of(m, delta, v, sol, &mut self.residual, Some(&self.stages))
            ) / scale;
            let stalled = new >= 0.5 * res;
            res = new;
            if stalled {
                break;
            }
        }
        res
    }

    /// The primal regularisation δ_w of the last factorisation.
    pub fn delta_w(&self) -> f64 {
        self.delta
    }
}

/// The backward matrix recursion; the latest stage whose reduced Hessian is
/// not positive definite, if any.
#[inline(always)]
fn factor_all(st: &mut [StageWork], m: &[StageMatrices], delta_w: f64) -> Option<usize> {
    let n = st.len() - 1;
    for k in (0..=n).rev() {
        let (head, tail) = st.split_at_mut(k + 1);
        if !factor_stage(&mut head[k], tail.first(), &m[k], delta_w) {
            return Some(k);
        }
    }
    None
}

/// One stage of the backward matrix recursion; `false` if the reduced
/// Hessian is not positive definite.
#[inline(always)]
fn factor_stage(
    s: &mut StageWork,
    next: Option<&StageWork>,
    mk: &StageMatrices,
    delta_w: f64,
) -> bool {
    let (nx, nu, ne) = (s.nx, s.nu, s.ne);
    let nz = nx + nu;
    // Ĥ = H + δ_w I + [A B]ᵀP_{k+1}[A B], lower triangle, over the
    // non-zeros of [A B].
    s.hh.copy_from(&mk.hess);
    for i in 0..nz {
        s.hh[(i, i)] += delta_w;
    }
    let m_next = next.map_or(0, |t| t.el.rows_x);
    if let Some(t) = next {
        let nxn = t.nx;
        s.ab.gather(&mk.dynamics);
        let p = t.p.as_slice();
        for (c, out) in s.pab.as_mut_slice().chunks_exact_mut(nxn).enumerate() {
            out.fill(0.0);
            combine(out, p, s.ab.terms(c, nxn, 0));
        }
        let pab_t = s.pab_t.as_mut_slice();
        for (c, pc) in s.pab.as_slice().chunks_exact(nxn).enumerate() {
            for (r, &v) in pc.iter().enumerate() {
                pab_t[r * nz + c] = v;
            }
        }
        for b in 0..nz {
            let out = col_mut(&mut s.hh, b, b, nz - b);
            combine(out, pab_t, s.ab.terms(b, nz, b));
        }
    }
    // The upper blocks that the recursion reads: Ĥ_xu and Ĥ_uu.
    mirror_lower(&mut s.hh, nz, nx);
    // Stacked rows [D C; Γ'B Γ'A].
    let el = &mut s.el;
    el.rows = ne + m_next;
    for i in 0..ne {
        for c in 0..nu {
            el.w[(i, c)] = mk.eq[(i, nx + c)];
        }
        for c in 0..nx {
            el.w[(i, nu + c)] = mk.eq[(i, c)];
        }
    }
    if let Some(t) = next.filter(|_| m_next > 0) {
        // Column c of Γ'[A B] is Σ_r Γ'[:, r] [A B][r, c] (Γ' = the x columns
        // of the next stage's x-only rows).
        for c in 0..nz {
            let wc = if c < nx { nu + c } else { c - nx };
            let out = col_mut(&mut el.w, wc, ne, m_next);
            out.fill(0.0);
            let ld = t.el.w.nrows();
            let terms = s.ab.terms(c, ld, t.nu * ld + t.el.rank_u);
            combine(out, t.el.w.as_slice(), terms);
        }
    }
    // Every multiplier of L that `apply_e` reads is written by this
    // elimination, so L needs no clearing.
    el.used.fill(false);
    el.rank_u = 0;
    el.rows_x = 0;
    el.rank_u = el.eliminate(0, 0..nu, 1e-3);
    el.rows_x = el.eliminate(el.rank_u, nu..nu + nx, 0.0);
    let mut f = 0;
    for c in 0..nu {
        if !el.used[c] {
            s.free[f] = c;
            f += 1;
        }
    }
    let nf = s.nf();
    if nu == 0 {
        s.p.copy_from(&s.hh.view((0, 0), (nx, nx)));
        mirror_lower(&mut s.p, nx, 0);
        return true;
    }
    let rank_u = s.el.rank_u;
    if rank_u == 0 {
        // T = I, K₀ = 0: H_v = Ĥ_uu, H_xv = Ĥ_xu, H̃_xx = Ĥ_xx.
        for c in 0..nu {
            for i in c..nu {
                s.hv[(i, c)] = s.hh[(nx + i, nx + c)];
            }
            col_mut(&mut s.hxv, c, 0, nx).copy_from_slice(col(&s.hh, nx + c, 0, nx));
        }
    } else {
        reduce_over_pivots(s);
    }
    if !cholesky(&mut s.hv, nf) {
        return false;
    }
    // Y = H_xv L⁻ᵀ column by column (Y Lᵀ = H_xv).
    for f in 0..nf {
        for g in 0..f {
            let l = s.hv[(f, g)];
            if l != 0.0 {
                let (yg, yf) = two_cols(&mut s.hxv, g, f, nx);
                axpy(yf, -l, yg);
            }
        }
        let d = s.hv[(f, f)];
        for v in col_mut(&mut s.hxv, f, 0, nx) {
            *v /= d;
        }
    }
    // H_xv H_v⁻¹ = Y L⁻¹ (back substitution over the columns, in place).
    for f in (0..nf).rev() {
        for g in f + 1..nf {
            let l = s.hv[(g, f)];
            if l != 0.0 {
                let (yg, yf) = two_cols(&mut s.hxv, g, f, nx);
                axpy(yf, -l, yg);
            }
        }
        let d = s.hv[(f, f)];
        for v in col_mut(&mut s.hxv, f, 0, nx) {
            *v /= d;
        }
    }
    // Kᵀ = K₀ᵀ − H_xv H_v⁻¹ Tᵀ.
    if rank_u == 0 {
        for c in 0..nu {
            for (k, &z) in col_mut(&mut s.kk_t, c, 0, nx)
                .iter_mut()
                .zip(col(&s.hxv, c, 0, nx))
            {
                *k = -z;
            }
        }
    } else {
        s.kk_t.copy_from(&s.k0_t);
        for c in 0..nu {
            for f in 0..nf {
                let tcf = s.t[(c, f)];
                if tcf != 0.0 {
                    let (kk, z) = (&mut s.kk_t, &s.hxv);
                    axpy(col_mut(kk, c, 0, nx), -tcf, col(z, f, 0, nx));
                }
            }
        }
    }
    // P = Ĥ_xx + Ĥ_xu K + Kᵀ(Ĥ_ux + Ĥ_uu K) = [I; K]ᵀĤ[I; K], a congruence
    // (kept positive semidefinite by round-off where Ĥ is, unlike the
    // Schur complement Ĥ_xx − H_xv H_v⁻¹H_vx that equals it), lower triangle
    // then mirrored. w_t = (Ĥ_ux + Ĥ_uu K)ᵀ = Ĥ_xu + KᵀĤ_uu.
    xu_plus_kt_uu(&mut s.w_t, &s.hh, &s.kk_t);
    let (kt, wt, ld) = (s.kk_t.as_slice(), s.w_t.as_slice(), s.hh.nrows());
    for j in 0..nx {
        let len = nx - j;
        let out = col_mut(&mut s.p, j, j, len);
        out.copy_from_slice(col(&s.hh, j, j, len));
        // Column j: Σ_c Ĥ_xu[:, c] K[c, j] + Σ_c Kᵀ[:, c] W[c, j].
        let xu = (0..nu).map(|c| ((nx + c) * ld + j, kt[c * nx + j]));
        combine(out, s.hh.as_slice(), xu);
        combine(out, kt, (0..nu).map(|c| (c * nx + j, wt[c * nx + j])));
    }
    mirror_lower(&mut s.p, nx, 0);
    true
}

/// out = Ĥ_xu + KᵀĤ_uu (nx × nu) for Ĥ = `hh` and Kᵀ = `k_t` (nx × nu).
#[inline(always)]
fn xu_plus_kt_uu(out: &mut DMatrix<f64>, hh: &DMatrix<f64>, k_t: &DMatrix<f64>) {
    let (nx, nu) = k_t.shape();
    for c in 0..nu {
        let o = col_mut(out, c, 0, nx);
        o.copy_from_slice(col(hh, nx + c, 0, nx));
        gemv_n(o, k_t, 0, 0, col(hh, nx + c, nx, nu));
    }
}

/// Columns a and b (a ≠ b) of `m`, rows 0..n, the first shared and the
/// second mutable.
#[inline(always)]
fn two_cols(m: &mut DMatrix<f64>, a: usize, b: usize, n: usize) -> (&[f64], &mut [f64]) {
    let ld = m.nrows();
    let data = m.as_mut_slice();
    if a < b {
        let (lo, hi) = data.split_at_mut(b * ld);
        (&lo[a * ld..a * ld + n], &mut hi[..n])
    } else {
        let (lo, hi) = data.split_at_mut(a * ld);
        (&hi[..n], &mut lo[b * ld..b * ld + n])
    }
}

/// With ρ > 0 pivot rows, u = T v + K₀ x (+ k₀): T (nu × nf) and K₀ by back
/// substitution, then H_v = TᵀĤ_uu T (lower) and H_xv = (Ĥ_xu + K₀ᵀĤ_uu) T.
#[inline(always)]
fn reduce_over_pivots(s: &mut StageWork) {
    let (nx, nu) = (s.nx, s.nu);
    let nf = s.nf();
    for q in 0..nf {
        s.vu.fill(0.0);
        s.vu[s.free[q]] = 1.0;
        s.el.back_substitute(&mut s.vu, |_| 0.0);
        col_mut(&mut s.t, q, 0, nu).copy_from_slice(s.vu.as_slice());
    }
    for j in 0..nx {
        s.vu.fill(0.0);
        let w = &s.el.w;
        s.el.back_substitute(&mut s.vu, |i| w[(i, nu + j)]);
        for c in 0..nu {
            s.k0_t[(j, c)] = s.vu[c];
        }
    }
    // Wᵀ = Ĥ_xu + K₀ᵀĤ_uu (nx × nu).
    xu_plus_kt_uu(&mut s.w_t, &s.hh, &s.k0_t);
    // Ĥ_uu T, H_v = Tᵀ(Ĥ_uu T), H_xv = Wᵀ T.
    for f in 0..nf {
        let out = col_mut(&mut s.hut, f, 0, nu);
        out.fill(0.0);
        gemv_n(out, &s.hh, nx, nx, col(&s.t, f, 0, nu));
        for g in f..nf {
            s.hv[(g, f)] = dot(col(&s.t, g, 0, nu), col(&s.hut, f, 0, nu));
        }
        let out = col_mut(&mut s.hxv, f, 0, nx);
        out.fill(0.0);
        gemv_n(out, &s.w_t, 0, 0, col(&s.t, f, 0, nu));
    }
}

/// One pass of the vector recursion (backward), the forward primal and
/// multiplier pass and the backward costate pass.
#[inline(always)]
fn solve_once(
    st: &mut [StageWork],
    m: &[StageMatrices],
    delta: f64,
    v: &KktVectors,
    sol: &mut KktPoint,
) {
    let n = st.len() - 1;
    // Backward: ĥ, E m, k, p.
    for k in (0..=n).rev() {
        let (head, tail) = st.split_at_mut(k + 1);
        let s = &mut head[k];
        let (nx, nu, ne) = (s.nx, s.nu, s.ne);
        let vk = &v.stages[k];
        s.hvec.copy_from(&vk.grad);
        s.mvec.fill(0.0);
        s.mvec.rows_mut(0, ne).copy_from(&vk.eq);
        if let Some(t) = tail.first() {
            let b = vk.dynamics.as_slice();
            s.pb.copy_from(&t.pvec);
            gemv_n(s.pb.as_mut_slice(), &t.p, 0, 0, b);
            s.ab.gemv_t(s.hvec.as_mut_slice(), s.pb.as_slice());
            let mn = t.el.rows_x;
            let (r0, mv) = (t.el.rank_u, &mut s.mvec.as_mut_slice()[ne..ne + mn]);
            mv.copy_from_slice(&t.mvec.as_slice()[r0..r0 + mn]);
            gemv_n(mv, &t.el.w, r0, t.nu, b);
        }
        s.el.apply_e(&mut s.mvec);
        if nu == 0 {
            s.pvec.copy_from(&s.hvec.rows(0, nx));
            continue;
        }
        let nf = s.nf();
        let (hu, hx) = (&s.hvec.as_slice()[nx..], &s.hvec.as_slice()[..nx]);
        if s.el.rank_u == 0 {
            // k = −Ĥ_uu⁻¹ĥ_u.
            s.vf.copy_from_slice(hu);
            cholesky_solve(&s.hv, nf, s.vf.as_mut_slice());
            for (k, &f) in s.kvec.iter_mut().zip(s.vf.iter()) {
                *k = -f;
            }
        } else {
            s.k0v.fill(0.0);
            let mv = &s.mvec;
            s.el.back_substitute(&mut s.k0v, |i| mv[i]);
            // h_v = Tᵀ(Ĥ_uu k₀ + ĥ_u); k = k₀ − T H_v⁻¹ h_v.
            s.vu.copy_from_slice(hu);
            gemv_n(s.vu.as_mut_slice(), &s.hh, nx, nx, s.k0v.as_slice());
            let vf = &mut s.vf.as_mut_slice()[..nf];
            vf.fill(0.0);
            gemv_t(vf, &s.t, 0, 0, s.vu.as_slice());
            cholesky_solve(&s.hv, nf, vf);
            let (t, vf) = (&s.t, &s.vf);
            for c in 0..nu {
                let mut acc = 0.0;
                for f in 0..nf {
                    acc += t[(c, f)] * vf[f];
                }
                s.kvec[c] = s.k0v[c] - acc;
            }
        }
        // p = ĥ_x + Ĥ_xu k + Kᵀ(Ĥ_uu k + ĥ_u).
        s.vu.copy_from_slice(hu);
        gemv_n(s.vu.as_mut_slice(), &s.hh, nx, nx, s.kvec.as_slice());
        s.pvec.copy_from_slice(hx);
        gemv_n(s.pvec.as_mut_slice(), &s.hh, 0, nx, s.kvec.as_slice());
        gemv_n(s.pvec.as_mut_slice(), &s.kk_t, 0, 0, s.vu.as_slice());
    }
    // Forward: primal, then the stacked multipliers ω = Eᵀ(ω̃₁, ν_k, 0).
    sol.z[0].rows_mut(0, st[0].nx).copy_from(&v.x0);
    st[0].nu_x.fill(0.0);
    for k in 0..=n {
        let (head, tail) = st.split_at_mut(k + 1);
        let s = &mut head[k];
        let (nx, nu, ne) = (s.nx, s.nu, s.ne);
        s.omega.fill(0.0);
        if nu > 0 {
            let (xs, us) = sol.z[k].as_mut_slice().split_at_mut(nx);
            for c in 0..nu {
                us[c] = s.kvec[c] + dot(col(&s.kk_t, c, 0, nx), xs);
            }
            if s.el.rank_u > 0 {
                // g_u = Ĥ_ux x + Ĥ_uu u + ĥ_u.
                s.vu.copy_from(&s.hvec.rows(nx, nu));
                gemv_n(s.vu.as_mut_slice(), &s.hh, nx, 0, sol.z[k].as_slice());
                s.el.multipliers(&s.vu, &mut s.omega);
            }
        }
        let r = s.el.rank_u;
        for i in 0..s.el.rows_x {
            s.omega[r + i] = s.nu_x[i];
        }
        s.el.apply_et(&mut s.omega);
        sol.mu[k].copy_from(&s.omega.rows(0, ne));
        if let Some(t) = tail.first_mut() {
            let mn = t.el.rows_x;
            t.nu_x.rows_mut(0, mn).copy_from(&s.omega.rows(ne, mn));
            let (a, b) = sol.z.split_at_mut(k + 1);
            let xn = &mut b[0].as_mut_slice()[..t.nx];
            xn.copy_from_slice(v.stages[k].dynamics.as_slice());
            s.ab.gemv_n(xn, a[k].as_slice());
        }
    }
    // Backward: costates from stationarity in x.
    for k in (0..=n).rev() {
        let nx = st[k].nx;
        let (head, tail) = sol.lambda.split_at_mut(k + 1);
        let lam = head[k].as_mut_slice();
        let z = sol.z[k].as_slice();
        lam.copy_from_slice(&v.stages[k].grad.as_slice()[..nx]);
        gemv_n(lam, &m[k].hess, 0, 0, z);
        axpy(lam, delta, &z[..nx]);
        gemv_t(lam, &m[k].eq, 0, 0, sol.mu[k].as_slice());
        if let Some(ln) = tail.first() {
            st[k].ab.gemv_t(lam, ln.as_slice());
        }
    }
}

/// out ← K·sol + v for the system with H_k + δ I (stationarity in z_k,
/// dynamics, equality and initial rows); returns ‖out‖_∞.
pub fn residual(
    m: &[StageMatrices],
    delta: f64,
    v: &KktVectors,
    sol: &KktPoint,
    out: &mut KktVectors,
) -> f64 {
    residual_of(m, delta, v, sol, out, None)
}

#[inline(always)]
fn residual_of(
    m: &[StageMatrices],
    delta: f64,
    v: &KktVectors,
    sol: &KktPoint,
    out: &mut KktVectors,
    factored: Option<&[StageWork]>,
) -> f64 {
    let n = m.len() - 1;
    out.x0.copy_from(&v.x0);
    let nx0 = sol.lambda[0].len();
    out.x0 -= &sol.z[0].rows(0, nx0);
    for k in 0..=n {
        let (mk, vk, o) = (&m[k], &v.stages[k], &mut out.stages[k]);
        let nx = sol.lambda[k].len();
        let z = sol.z[k].as_slice();
        let g = o.grad.as_mut_slice();
        g.copy_from_slice(vk.grad.as_slice());
        gemv_n(g, &mk.hess, 0, 0, z);
        axpy(g, delta, z);
        gemv_t(g, &mk.eq, 0, 0, sol.mu[k].as_slice());
        for (gi, li) in g[..nx].iter_mut().zip(sol.lambda[k].iter()) {
            *gi -= li;
        }
        let e = o.eq.as_mut_slice();
        e.copy_from_slice(vk.eq.as_slice());
        gemv_n(e, &mk.eq, 0, 0, z);
        if k < n {
            let (ln, d) = (sol.lambda[k + 1].as_slice(), o.dynamics.as_mut_slice());
            d.copy_from_slice(vk.dynamics.as_slice());
            // The factorisation's non-zeros of [A B] where there is one.
            if let Some(st) = factored {
                st[k].ab.gemv_t(g, ln);
                st[k].ab.gemv_n(d, z);
            } else {
                gemv_t(g, &mk.dynamics, 0, 0, ln);
                gemv_n(d, &mk.dynamics, 0, 0, z);
            }
            let nxn = ln.len();
            for (di, xi) in d.iter_mut().zip(&sol.z[k + 1].as_slice()[..nxn]) {
                *di -= xi;
            }
        }
    }
    out.norm_inf()
}
