//! The Riccati solve of the stagewise equality-constrained QP (the interior
//! point's Newton system); the recursion is derived in the [module
//! docs](super).
//!
//! [`RiccatiKkt::factor`] depends on the matrices only (H_k, [A_k B_k],
//! [C_k D_k], δ_w); [`RiccatiKkt::solve`] on the vectors, so that iterative
//! refinement re-uses one factorisation. Every block is allocated once by
//! [`RiccatiKkt::new`]; neither call allocates.
//!
//! The factorisation reads [A_k B_k] once by its non-zeros per column
//! (the carried controls' columns are empty and their rows select u_k), so
//! P_{k+1}[A B], [A B]ᵀP_{k+1}[A B] and every product with [A B] in the solve
//! cost its non-zeros; Ĥ's product and P_k are summed over their lower
//! triangles; a stage without u pivots has T = I and K₀ = 0 and skips the
//! null-space products; and the solve and its residual use only the rows of
//! [C D] with finite R (μ = 0 on the others). The kernels are in
//! `kernels.rs`.

// Index loops mirror the maths (pivots, rows and columns of several blocks).
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};
use thiserror::Error;

use super::StageDims;
use super::kernels::{Block, Products, SparseColumns, axpy, col_mut};

/// Matrices of stage k of the QP, in z_k = (x_k, u_k) order.
#[derive(Debug, Clone, PartialEq)]
pub struct StageMatrices {
    /// H_k (nz_k × nz_k, symmetric).
    pub hess: DMatrix<f64>,
    /// [A_k B_k] (nx_{k+1} × nz_k; 0 rows at k = N).
    pub dynamics: DMatrix<f64>,
    /// [C_k D_k] (ne_k × nz_k).
    pub eq: DMatrix<f64>,
    /// R_k ≥ 0 (ne_k), the dual regularisation of the equality rows: row i
    /// reads [C D]_i z + e_i = R_i μ_i. R_i = +∞ removes the row (μ_i = 0).
    /// The factorisation takes every finite R_i as 0 and the iterative
    /// refinement recovers it, which converges fast only while R_i is small
    /// against the inverse curvature of the problem (a stiff barrier term
    /// with Σ = 1/R_i, see the [module docs](super)).
    pub eq_reg: DVector<f64>,
}

impl StageMatrices {
    /// Zero matrices for the sizes of stage k and nx_{k+1} (0 at k = N).
    pub fn zeros(dims: &StageDims, nx_next: usize) -> Self {
        Self {
            hess: DMatrix::zeros(dims.nz(), dims.nz()),
            dynamics: DMatrix::zeros(nx_next, dims.nz()),
            eq: DMatrix::zeros(dims.ne, dims.nz()),
            eq_reg: DVector::zeros(dims.ne),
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

    /// max |entry| (NaN entries are skipped, as by nalgebra's `amax`).
    pub fn norm_inf(&self) -> f64 {
        let amax = |v: &DVector<f64>| {
            v.as_slice()
                .iter()
                .fold(0.0f64, |m, x| if x.abs() > m { x.abs() } else { m })
        };
        let mut m = amax(&self.x0);
        for s in &self.stages {
            m = m.max(amax(&s.grad)).max(amax(&s.dynamics)).max(amax(&s.eq));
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
    /// Elimination multipliers (r × min(r, nu + nx), one column per pivot;
    /// strictly lower part, entry (i, j) at the row index i had at step j).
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
    #[inline(always)]
    fn apply_e(&self, v: &mut [f64]) {
        let (ld, l, rows) = (self.l.nrows(), self.l.as_slice(), self.rows);
        for j in 0..self.pivots() {
            v.swap(j, self.swaps[j]);
            let (head, tail) = v[..rows].split_at_mut(j + 1);
            let vj = head[j];
            for (vi, &f) in tail.iter_mut().zip(&l[j * ld + j + 1..j * ld + rows]) {
                *vi -= f * vj;
            }
        }
    }

    /// v ← Eᵀ v.
    #[inline(always)]
    fn apply_et(&self, v: &mut [f64]) {
        let (ld, l, rows) = (self.l.nrows(), self.l.as_slice(), self.rows);
        for j in (0..self.pivots()).rev() {
            let mut s = v[j];
            for (&vi, &f) in v[j + 1..rows].iter().zip(&l[j * ld + j + 1..j * ld + rows]) {
                s -= f * vi;
            }
            v[j] = s;
            v.swap(j, self.swaps[j]);
        }
    }

    /// Solve the pivot rows U u + c = 0 for the pivot controls of `u`,
    /// keeping its free entries; `c(i)` is the constant of pivot row i.
    #[inline(always)]
    fn back_substitute(&self, u: &mut [f64], c: impl Fn(usize) -> f64) {
        let (ld, w) = (self.w.nrows(), self.w.as_slice());
        for i in 0..self.rank_u {
            u[self.pivcol[i]] = 0.0;
        }
        for i in (0..self.rank_u).rev() {
            let pc = self.pivcol[i];
            let mut s = c(i);
            for (col, &uc) in u[..self.nu].iter().enumerate() {
                if col != pc {
                    s += w[col * ld + i] * uc;
                }
            }
            u[pc] = -s / w[pc * ld + i];
        }
    }

    /// Solve U_1ᵀ ω_1 = −g over the pivot columns into the first ρ entries
    /// of `omega`.
    #[inline(always)]
    fn multipliers(&self, g: &[f64], omega: &mut [f64]) {
        let (ld, w) = (self.w.nrows(), self.w.as_slice());
        for j in 0..self.rank_u {
            let c = self.pivcol[j];
            let col = &w[c * ld..c * ld + j + 1];
            let mut acc = -g[c];
            for (&wi, &oi) in col[..j].iter().zip(&omega[..j]) {
                acc -= wi * oi;
            }
            omega[j] = acc / col[j];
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
    /// The equality rows of the factorisation (finite R), in order.
    hard: Vec<usize>,
    ne_h: usize,
    /// Those rows of [C D] (the first ne_h rows of ne × nz): the others have
    /// μ = 0 and no residual, so the solve's products skip them.
    eq_hard: DMatrix<f64>,
    /// Ĥ (nz × nz).
    hh: DMatrix<f64>,
    /// The non-zeros of [A B] (read by each factorisation, used by its solves).
    ab: SparseColumns,
    /// Free u columns (nf = nu − ρ).
    free: Vec<usize>,
    /// T (nu × nf).
    t: DMatrix<f64>,
    /// Cholesky factor of H_v (nf × nf, lower).
    hv: DMatrix<f64>,
    /// K (nu × nx), P_k (nx × nx).
    kk: DMatrix<f64>,
    p: DMatrix<f64>,
    /// Kᵀ (nx × nu); without u pivots Wᵀ = (L⁻¹Ĥ_ux)ᵀ instead.
    kt: DMatrix<f64>,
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
                // One column per pivot: at most one per column of w.
                l: DMatrix::zeros(r, r.min(nz)),
                swaps: vec![0; r],
                pivcol: vec![0; r],
                used: vec![false; nz],
            },
            hard: vec![0; ne],
            ne_h: 0,
            eq_hard: DMatrix::zeros(ne, nz),
            hh: DMatrix::zeros(nz, nz),
            ab: SparseColumns::new(nx_next, nz),
            free: vec![0; nu],
            t: DMatrix::zeros(nu, nu),
            hv: DMatrix::zeros(nu, nu),
            kk: DMatrix::zeros(nu, nx),
            p: DMatrix::zeros(nx, nx),
            kt: DMatrix::zeros(nx, nu),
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

/// The blocks one stage's factorisation needs only while it runs, shared by
/// every stage (the recursion factorises one stage at a time), each sized
/// for the largest stage: a stage uses their leading rows and columns.
#[derive(Debug, Clone)]
struct FactorScratch {
    /// P_{k+1}[A B] (nx_{k+1} × nz), its transpose and a row of Ĥ's
    /// product (nz).
    pab: DMatrix<f64>,
    pabt: DMatrix<f64>,
    gram: Vec<f64>,
    /// K₀ (nu × nx), Ĥ_uu T (nu × nf), Ĥ_uu K₀ + Ĥ_ux (nu × nx).
    k0: DMatrix<f64>,
    hut: DMatrix<f64>,
    huk: DMatrix<f64>,
    /// H_vx then H_v⁻¹H_vx (nf × nx; without u pivots W = L⁻¹Ĥ_ux).
    hvx: DMatrix<f64>,
    /// Without u pivots, −Kᵀ = (L⁻ᵀW)ᵀ (nx × nu) on its way to K.
    neg_kt: DMatrix<f64>,
}

impl FactorScratch {
    fn new(dims: &[StageDims]) -> Self {
        let max = |f: &dyn Fn(&StageDims) -> usize| dims.iter().map(f).max().unwrap_or(0);
        let (nx, nu, nz) = (max(&|d| d.nx), max(&|d| d.nu), max(&|d| d.nx + d.nu));
        Self {
            pab: DMatrix::zeros(nx, nz),
            pabt: DMatrix::zeros(nz, nx),
            gram: vec![0.0; nz],
            k0: DMatrix::zeros(nu, nx),
            hut: DMatrix::zeros(nu, nu),
            huk: DMatrix::zeros(nu, nx),
            hvx: DMatrix::zeros(nu, nx),
            neg_kt: DMatrix::zeros(nx, nu),
        }
    }
}

/// In-place Cholesky of the leading n × n block (lower triangle); `false`
/// if it is not numerically positive definite.
fn cholesky(a: &mut DMatrix<f64>, n: usize) -> bool {
    let (ld, a) = (a.nrows(), a.as_mut_slice());
    for j in 0..n {
        let ajj = a[j * ld + j];
        let mut d = ajj;
        for k in 0..j {
            let ajk = a[k * ld + j];
            d -= ajk * ajk;
        }
        if d.is_nan() || d <= 1e-14 * ajj.abs().max(f64::MIN_POSITIVE) {
            return false;
        }
        let d = d.sqrt();
        a[j * ld + j] = d;
        for i in j + 1..n {
            let mut s = a[j * ld + i];
            for k in 0..j {
                s -= a[k * ld + i] * a[k * ld + j];
            }
            a[j * ld + i] = s / d;
        }
    }
    true
}

/// Solve (L Lᵀ) y = b in place for the first n entries of `b`.
#[inline(always)]
fn cholesky_solve(l: &DMatrix<f64>, n: usize, b: &mut [f64]) {
    forward_solve(l, n, b);
    back_solve(l, n, b);
}

/// Solve L y = b in place for the first n entries of `b`.
#[inline(always)]
fn forward_solve(l: &DMatrix<f64>, n: usize, b: &mut [f64]) {
    let (ld, l, b) = (l.nrows(), l.as_slice(), &mut b[..n]);
    // L y = b by columns: entry i still subtracts l_ik y_k in the order of
    // k, then divides by l_ii, as the row-wise substitution would.
    for k in 0..n {
        let col = &l[k * ld..k * ld + n];
        let (head, tail) = b.split_at_mut(k + 1);
        let bk = head[k] / col[k];
        head[k] = bk;
        for (bi, &lik) in tail.iter_mut().zip(&col[k + 1..]) {
            *bi -= lik * bk;
        }
    }
}

/// Solve Lᵀ y = b in place for the first n entries of `b`.
#[inline(always)]
fn back_solve(l: &DMatrix<f64>, n: usize, b: &mut [f64]) {
    let (ld, l, b) = (l.nrows(), l.as_slice(), &mut b[..n]);
    for i in (0..n).rev() {
        let col = &l[i * ld..i * ld + n];
        let (head, tail) = b.split_at_mut(i + 1);
        let mut s = head[i];
        for (&c, &bk) in col[i + 1..].iter().zip(tail.iter()) {
            s -= c * bk;
        }
        head[i] = s / col[i];
    }
}

/// The Riccati factorisation and solve of a stagewise KKT system.
#[derive(Debug, Clone)]
pub struct RiccatiKkt {
    stages: Vec<StageWork>,
    scratch: FactorScratch,
    delta: f64,
    residual: KktVectors,
    /// |K|·|sol| + |v| of the first residual of the last solve.
    scale: KktVectors,
    correction: KktPoint,
    /// Maximum iterative-refinement steps per solve.
    pub refinement_steps: usize,
    /// u pivots below this fraction of a stage's first pivot are deferred
    /// (default 1e-3; see the [module docs](super)).
    pub deferral: f64,
    /// The stage [`RiccatiKkt::factor_stage`] expects next, if a stagewise
    /// factorisation is under way.
    next_stage: Option<usize>,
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
            scratch: FactorScratch::new(dims),
            delta: 0.0,
            residual: KktVectors::zeros(dims),
            scale: KktVectors::zeros(dims),
            correction: KktPoint::zeros(dims),
            refinement_steps: 10,
            deferral: 1e-3,
            next_stage: None,
        }
    }

    fn check_shapes(&self, m: &[StageMatrices]) -> Result<(), KktFailure> {
        let n = self.stages.len() - 1;
        for k in 0..=n {
            let mk = m.get(k).ok_or(KktFailure::Shape {
                stage: k,
                what: "stage list",
                rows: m.len(),
                cols: 0,
                expected_rows: n + 1,
                expected_cols: 0,
            })?;
            self.check_stage_shape(k, mk)?;
        }
        Ok(())
    }

    fn check_stage_shape(&self, k: usize, mk: &StageMatrices) -> Result<(), KktFailure> {
        let n = self.stages.len() - 1;
        let s = &self.stages[k];
        let nz = s.nx + s.nu;
        let nxn = if k < n { self.stages[k + 1].nx } else { 0 };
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
        if mk.eq_reg.len() != s.ne {
            return Err(KktFailure::Shape {
                stage: k,
                what: "R",
                rows: mk.eq_reg.len(),
                cols: 1,
                expected_rows: s.ne,
                expected_cols: 1,
            });
        }
        Ok(())
    }

    /// Factorise H_k + δ_w I, [A_k B_k], [C_k D_k] by the backward recursion.
    ///
    /// # Errors
    /// [`KktFailure::WrongInertia`] at the first (latest) stage whose reduced
    /// Hessian is not positive definite; [`KktFailure::DependentConstraints`]
    /// when equality rows reach x_0; [`KktFailure::Shape`] on a wrong shape.
    pub fn factor(&mut self, m: &[StageMatrices], delta_w: f64) -> Result<(), KktFailure> {
        self.check_shapes(m)?;
        self.factor_start(delta_w);
        for (k, mk) in m.iter().enumerate().rev() {
            self.factor_stage(k, mk)?;
        }
        self.factor_finish()
    }

    /// Start [`RiccatiKkt::factor`] stage by stage, for a caller that has
    /// the stage matrices one at a time in the recursion's order (k = N
    /// first, e.g. while another thread evaluates the earlier stages): then
    /// [`RiccatiKkt::factor_stage`] for k = N, N − 1, …, 0 and
    /// [`RiccatiKkt::factor_finish`], which is what [`RiccatiKkt::factor`]
    /// runs, so the same factorisation bit for bit; the solves take the
    /// same matrices as a slice.
    pub fn factor_start(&mut self, delta_w: f64) {
        self.delta = delta_w;
        self.next_stage = Some(self.stages.len() - 1);
    }

    /// Stage k of a factorisation begun by [`RiccatiKkt::factor_start`].
    ///
    /// # Errors
    /// As [`RiccatiKkt::factor`] for this stage; [`KktFailure::Shape`] for a
    /// stage out of order. After an error the factorisation is abandoned.
    pub fn factor_stage(&mut self, k: usize, mk: &StageMatrices) -> Result<(), KktFailure> {
        // usize::MAX: abandoned (so that `factor_finish` fails too).
        if self.next_stage != Some(k) {
            self.next_stage = Some(usize::MAX);
            return Err(KktFailure::Shape {
                stage: k,
                what: "stage order (k = N first, after factor_start)",
                rows: 0,
                cols: 0,
                expected_rows: 0,
                expected_cols: 0,
            });
        }
        self.next_stage = Some(usize::MAX);
        self.check_stage_shape(k, mk)?;
        let (delta_w, deferral) = (self.delta, self.deferral);
        let (head, tail) = self.stages.split_at_mut(k + 1);
        let (s, f, next) = (&mut head[k], &mut self.scratch, tail.first());
        #[cfg(target_arch = "x86_64")]
        let ok = if crate::simd::available() {
            // SAFETY: AVX2 and FMA were detected at run time just above.
            unsafe { factor_stage_avx2(s, f, next, mk, delta_w, deferral) }
        } else {
            factor_stage(s, f, next, mk, delta_w, deferral)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let ok = factor_stage(s, f, next, mk, delta_w, deferral);
        if !ok {
            return Err(KktFailure::WrongInertia { stage: k });
        }
        self.next_stage = k.checked_sub(1);
        Ok(())
    }

    /// End a factorisation after [`RiccatiKkt::factor_stage`] of stage 0.
    ///
    /// # Errors
    /// [`KktFailure::DependentConstraints`] as [`RiccatiKkt::factor`];
    /// [`KktFailure::Shape`] if a stage was not factorised.
    pub fn factor_finish(&mut self) -> Result<(), KktFailure> {
        if self.next_stage.is_some() {
            return Err(KktFailure::Shape {
                stage: self.next_stage.unwrap_or(0),
                what: "stagewise factorisation not completed (every stage, no failure)",
                rows: 0,
                cols: 0,
                expected_rows: 0,
                expected_cols: 0,
            });
        }
        self.check_first_stage()
    }

    /// Equality rows left at stage 0 after the recursion could not be met.
    fn check_first_stage(&self) -> Result<(), KktFailure> {
        if self.stages[0].el.rows_x > 0 {
            return Err(KktFailure::DependentConstraints {
                rows: self.stages[0].el.rows_x,
            });
        }
        Ok(())
    }

    /// Solve the factorised system for the vectors `v` into `sol`, with
    /// iterative refinement: with deferred rows and stiff rows the
    /// factorisation is of a nearby matrix, so refinement converges linearly
    /// and may need several slow steps. It stops at the round-off floor, when
    /// the normwise backward error ‖K·sol + v‖_∞ / ‖|K|·|sol| + |v|‖_∞ is at
    /// most the machine epsilon ε (the residual against the terms it sums,
    /// which scales with the system however small v is; |K|·|sol| is that
    /// of the first solution, which the corrections hardly move), when a step cuts
    /// the residual by less than 10 %, or after `refinement_steps`. Returns the final residual
    /// ‖K·sol + v‖_∞ relative to max(1, ‖v‖_∞). Call after a successful
    /// [`RiccatiKkt::factor`] with the same matrices (the solve takes
    /// [A_k B_k] from what the factorisation gathered).
    pub fn solve(&mut self, m: &[StageMatrices], v: &KktVectors, sol: &mut KktPoint) -> f64 {
        self.solve_within(m, v, sol, 0.0, 0.0)
    }

    /// [`RiccatiKkt::solve`] whose refinement may also stop before the
    /// round-off floor: once the normwise backward error is at most
    /// `backward` and the returned scaled residual at most `residual`. For
    /// a right-hand side whose solution only steers a later solve (the
    /// predictor step of a predictor–corrector interior point). With both
    /// 0 it is [`RiccatiKkt::solve`].
    pub fn solve_within(
        &mut self,
        m: &[StageMatrices],
        v: &KktVectors,
        sol: &mut KktPoint,
        backward: f64,
        residual: f64,
    ) -> f64 {
        if crate::simd::available() {
            return self.refined_solve::<true>(m, v, sol, (backward, residual));
        }
        self.refined_solve::<false>(m, v, sol, (backward, residual))
    }

    /// The body of [`RiccatiKkt::solve_within`], with `early` = (backward,
    /// residual); its passes run compiled for AVX2 with `AVX` (only where
    /// [`crate::simd::available`]).
    #[inline(always)]
    fn refined_solve<const AVX: bool>(
        &mut self,
        m: &[StageMatrices],
        v: &KktVectors,
        sol: &mut KktPoint,
        (backward, residual): (f64, f64),
    ) -> f64 {
        let delta = self.delta;
        let v_scale = v.norm_inf().max(1.0);
        let (st, out, size) = (&mut self.stages, &mut self.residual, &mut self.scale);
        solve_pass::<AVX>(st, m, delta, v, sol);
        // The terms |K|·|sol| + |v| are summed for the first solution only:
        // the corrections are at the level of its residual, far below sol,
        // so they move the terms negligibly, and the later residual passes
        // skip the sums of absolute values (about half of their work).
        let (mut res, terms) = residual_pass::<AVX, true>(m, st, delta, v, sol, out, size);
        for _ in 0..self.refinement_steps {
            // A residual within ε of the terms it sums is what an exact
            // solve would leave: a further step only stirs round-off (ε/2,
            // LAPACK's stop, often costs one more pass that halves a
            // residual already at round-off, and no iteration less).
            if res <= f64::EPSILON * terms || (res <= backward * terms && res <= residual * v_scale)
            {
                break;
            }
            let c = &mut self.correction;
            solve_pass::<AVX>(st, m, delta, out, c);
            for k in 0..sol.z.len() {
                axpy(sol.z[k].as_mut_slice(), 1.0, c.z[k].as_slice());
                axpy(sol.lambda[k].as_mut_slice(), 1.0, c.lambda[k].as_slice());
                axpy(sol.mu[k].as_mut_slice(), 1.0, c.mu[k].as_slice());
            }
            let new = residual_pass::<AVX, false>(m, st, delta, v, sol, out, size).0;
            let stalled = new >= 0.9 * res;
            res = new;
            if stalled {
                break;
            }
        }
        res / v_scale
    }

    /// The primal regularisation δ_w of the last factorisation.
    pub fn delta_w(&self) -> f64 {
        self.delta
    }
}

/// [`factor_stage`] compiled for AVX2 and FMA (the same arithmetic, so the
/// same results).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn factor_stage_avx2(
    s: &mut StageWork,
    fs: &mut FactorScratch,
    next: Option<&StageWork>,
    mk: &StageMatrices,
    delta_w: f64,
    deferral: f64,
) -> bool {
    factor_stage(s, fs, next, mk, delta_w, deferral)
}

/// One stage of the backward matrix recursion; `false` if the reduced
/// Hessian is not positive definite.
#[inline(always)]
fn factor_stage(
    s: &mut StageWork,
    fs: &mut FactorScratch,
    next: Option<&StageWork>,
    mk: &StageMatrices,
    delta_w: f64,
    deferral: f64,
) -> bool {
    let (nx, nu, ne) = (s.nx, s.nu, s.ne);
    s.hh.as_mut_slice().copy_from_slice(mk.hess.as_slice());
    for i in 0..nx + nu {
        s.hh[(i, i)] += delta_w;
    }
    // Stacked rows [D C; Γ'B Γ'A] over the rows of finite R.
    let m_next = next.map_or(0, |t| t.el.rows_x);
    s.ne_h = 0;
    for i in 0..ne {
        if mk.eq_reg[i] < f64::INFINITY {
            s.hard[s.ne_h] = i;
            s.ne_h += 1;
        }
    }
    let ne = s.ne_h;
    let el = &mut s.el;
    el.rows = ne + m_next;
    for (r, &i) in s.hard[..ne].iter().enumerate() {
        for c in 0..nu {
            el.w[(r, c)] = mk.eq[(i, nx + c)];
        }
        for c in 0..nx {
            el.w[(r, nu + c)] = mk.eq[(i, c)];
        }
        for c in 0..nx + nu {
            s.eq_hard[(r, c)] = mk.eq[(i, c)];
        }
    }
    if let Some(t) = next {
        // Ĥ = H + [A B]ᵀ P_{k+1} [A B], by the non-zeros of [A B].
        s.ab.gather(&mk.dynamics);
        s.ab.left_mul(Block::of(&t.p, 0, 0, t.nx), &mut fs.pab, 0, |j| j);
        s.ab.add_gram(&fs.pab, &mut fs.pabt, &mut fs.gram, &mut s.hh);
        // Γ_{k+1}[B A], u columns first.
        if m_next > 0 {
            let gamma = Block::of(&t.el.w, t.el.rank_u, t.nu, m_next);
            s.ab.left_mul(
                gamma,
                &mut el.w,
                ne,
                |j| if j < nx { nu + j } else { j - nx },
            );
        }
    }
    // No need to clear L: `eliminate` writes every multiplier that
    // `apply_e` and `apply_et` read.
    el.used.fill(false);
    el.rank_u = 0;
    el.rows_x = 0;
    let el = &mut s.el;
    el.rank_u = el.eliminate(0, 0..nu, deferral);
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
        return true;
    }
    let huu = Block::of(&s.hh, nx, nx, nu);
    let hux = Block::of(&s.hh, nx, 0, nu);
    if s.el.rank_u == 0 {
        // No pivots: T = I and K₀ = 0, so H_v = Ĥ_uu (and H_vx = Ĥ_ux, which
        // the Schur form below reads from Ĥ).
        for q in 0..nu {
            col_mut(&mut s.hv, 0, q, nu).copy_from_slice(huu.col(q));
        }
    } else {
        // T and K₀ column by column (u = T v + K₀ x + k₀ meets the pivot rows).
        for q in 0..nf {
            s.vu.fill(0.0);
            s.vu[s.free[q]] = 1.0;
            s.el.back_substitute(s.vu.as_mut_slice(), |_| 0.0);
            s.t.set_column(q, &s.vu);
        }
        for j in 0..nx {
            s.vu.fill(0.0);
            let w = &s.el.w;
            s.el.back_substitute(s.vu.as_mut_slice(), |i| w[(i, nu + j)]);
            col_mut(&mut fs.k0, 0, j, nu).copy_from_slice(s.vu.as_slice());
        }
        // H_v = Tᵀ Ĥ_uu T, H_vx = Tᵀ(Ĥ_uu K₀ + Ĥ_ux).
        let t = Block::of(&s.t, 0, 0, nu);
        for q in 0..nf {
            let y = col_mut(&mut fs.hut, 0, q, nu);
            y.fill(0.0);
            huu.mul_add(1.0, t.col(q), y);
        }
        for j in 0..nx {
            let y = col_mut(&mut fs.huk, 0, j, nu);
            y.copy_from_slice(hux.col(j));
            huu.mul_add(1.0, Block::of(&fs.k0, 0, j, nu).col(0), y);
        }
        for q in 0..nf {
            let y = col_mut(&mut s.hv, 0, q, nf);
            y.fill(0.0);
            t.tr_mul_add(Block::of(&fs.hut, 0, q, nu).col(0), y);
        }
        for j in 0..nx {
            let y = col_mut(&mut fs.hvx, 0, j, nf);
            y.fill(0.0);
            t.tr_mul_add(Block::of(&fs.huk, 0, j, nu).col(0), y);
        }
    }
    if !cholesky(&mut s.hv, nf) {
        return false;
    }
    let rank_u = s.el.rank_u;
    if rank_u == 0 {
        // No pivots: with L Lᵀ = Ĥ_uu and W = L⁻¹Ĥ_ux, K = −L⁻ᵀW and
        // P = Ĥ_xx − WᵀW (the Schur complement, symmetric by construction
        // and a third of the general form's products). Wᵀ goes to `kt`.
        // The nx right-hand sides side by side: the substitutions run on the
        // transposes (Wᵀ, then (L⁻ᵀW)ᵀ), one step an axpy over all of them;
        // each entry sums its terms in the order of `forward_solve` and
        // `back_solve` on one column.
        let (ld, l) = (s.hv.nrows(), s.hv.as_slice());
        let wt = s.kt.as_mut_slice();
        for (j, ux) in (0..nx).map(|j| hux.col(j)).enumerate() {
            for (c, &h) in ux.iter().enumerate() {
                wt[c * nx + j] = h;
            }
        }
        for k in 0..nu {
            let (head, tail) = wt.split_at_mut((k + 1) * nx);
            let col_k = &mut head[k * nx..];
            let lkk = l[k * ld + k];
            for w in col_k.iter_mut() {
                *w /= lkk;
            }
            for (i, col_i) in tail.chunks_exact_mut(nx).enumerate() {
                axpy(col_i, -l[k * ld + k + 1 + i], col_k);
            }
        }
        let yt = &mut fs.neg_kt.as_mut_slice()[..wt.len()];
        yt.copy_from_slice(wt);
        for i in (0..nu).rev() {
            let (head, tail) = yt.split_at_mut((i + 1) * nx);
            let col_i = &mut head[i * nx..];
            for (k, col_k) in tail.chunks_exact(nx).enumerate() {
                axpy(col_i, -l[i * ld + i + 1 + k], col_k);
            }
            let lii = l[i * ld + i];
            for y in col_i.iter_mut() {
                *y /= lii;
            }
        }
        for (c, (wc, yc)) in wt.chunks_exact(nx).zip(yt.chunks_exact(nx)).enumerate() {
            for j in 0..nx {
                fs.hvx[(c, j)] = wc[j];
                s.kk[(c, j)] = -yc[j];
            }
        }
        for j in 0..nx {
            let rows = nx - j;
            let y = col_mut(&mut s.p, j, j, rows);
            y.copy_from_slice(Block::of(&s.hh, j, j, rows).col(0));
            Block::of(&s.kt, j, 0, rows).mul_add(-1.0, Block::of(&fs.hvx, 0, j, nu).col(0), y);
        }
    } else {
        for j in 0..nx {
            cholesky_solve(&s.hv, nf, col_mut(&mut fs.hvx, 0, j, nf));
        }
        // K = K₀ − T H_v⁻¹ H_vx.
        for j in 0..nx {
            let hvx = Block::of(&fs.hvx, 0, j, nf).col(0);
            let y = col_mut(&mut s.kk, 0, j, nu);
            y.copy_from_slice(Block::of(&fs.k0, 0, j, nu).col(0));
            Block::of(&s.t, 0, 0, nu).mul_add(-1.0, hvx, y);
        }
        // P = Ĥ_xx + Ĥ_xu K + Kᵀ(Ĥ_ux + Ĥ_uu K) on the lower triangle, by
        // columns: Kᵀ is kept by columns for the last term.
        let kk = Block::of(&s.kk, 0, 0, nu);
        for j in 0..nx {
            let y = col_mut(&mut fs.huk, 0, j, nu);
            y.copy_from_slice(hux.col(j));
            huu.mul_add(1.0, kk.col(j), y);
            for c in 0..nu {
                s.kt[(j, c)] = s.kk[(c, j)];
            }
        }
        for j in 0..nx {
            let rows = nx - j;
            let y = col_mut(&mut s.p, j, j, rows);
            y.copy_from_slice(Block::of(&s.hh, j, j, rows).col(0));
            Block::of(&s.hh, j, nx, rows).mul_add(1.0, kk.col(j), y);
            Block::of(&s.kt, j, 0, rows).mul_add(1.0, Block::of(&fs.huk, 0, j, nu).col(0), y);
        }
    }
    let p = s.p.as_mut_slice();
    for j in 0..nx {
        for i in j + 1..nx {
            p[i * nx + j] = p[j * nx + i];
        }
    }
    true
}

/// Products with the stages' [A_k B_k] and [C_k D_k], from the matrices
/// themselves or from what a factorisation gathered: [A B] by its non-zeros
/// and only the rows of [C D] with finite R (the others have μ = 0 in the
/// solve's points and no residual, so skipping them changes no sum). With
/// `ABS` each also adds the product of the absolute values into `w`, the
/// scale of the residual's rows (see [`residual_with`]); y is summed the
/// same way either way.
trait StageProducts {
    /// y ← y + [A_k B_k] x, w ← w + |[A_k B_k]| |x|.
    fn ab_mul<const ABS: bool>(&self, k: usize, x: &[f64], y: &mut [f64], w: &mut [f64]);
    /// y ← y + [A_k B_k]ᵀ x, w ← w + |[A_k B_k]|ᵀ |x| over the first
    /// y.len() columns.
    fn ab_tr_mul<const ABS: bool>(&self, k: usize, x: &[f64], y: &mut [f64], w: &mut [f64]);
    /// y ← y + [C_k D_k] z, w ← w + |[C_k D_k]| |z| (y, w have ne_k entries).
    fn eq_mul<const ABS: bool>(&self, k: usize, z: &[f64], y: &mut [f64], w: &mut [f64]);
    /// y ← y + [C_k D_k]ᵀ μ, w ← w + |[C_k D_k]|ᵀ |μ| over the first y.len()
    /// columns.
    fn eq_tr_mul<const ABS: bool>(&self, k: usize, mu: &[f64], y: &mut [f64], w: &mut [f64]);
}

impl StageProducts for [StageMatrices] {
    fn ab_mul<const ABS: bool>(&self, k: usize, x: &[f64], y: &mut [f64], w: &mut [f64]) {
        Block::all(&self[k].dynamics).product::<false, ABS>(x, y, w);
    }
    fn ab_tr_mul<const ABS: bool>(&self, k: usize, x: &[f64], y: &mut [f64], w: &mut [f64]) {
        Block::all(&self[k].dynamics).product::<true, ABS>(x, y, w);
    }
    fn eq_mul<const ABS: bool>(&self, k: usize, z: &[f64], y: &mut [f64], w: &mut [f64]) {
        Block::all(&self[k].eq).product::<false, ABS>(z, y, w);
    }
    fn eq_tr_mul<const ABS: bool>(&self, k: usize, mu: &[f64], y: &mut [f64], w: &mut [f64]) {
        Block::all(&self[k].eq).product::<true, ABS>(mu, y, w);
    }
}

impl StageProducts for [StageWork] {
    #[inline(always)]
    fn ab_mul<const ABS: bool>(&self, k: usize, x: &[f64], y: &mut [f64], w: &mut [f64]) {
        self[k].ab.product::<false, ABS>(x, y, w);
    }
    #[inline(always)]
    fn ab_tr_mul<const ABS: bool>(&self, k: usize, x: &[f64], y: &mut [f64], w: &mut [f64]) {
        self[k].ab.product::<true, ABS>(x, y, w);
    }
    #[inline(always)]
    fn eq_mul<const ABS: bool>(&self, k: usize, z: &[f64], y: &mut [f64], w: &mut [f64]) {
        let s = &self[k];
        let e = Block::of(&s.eq_hard, 0, 0, s.ne_h);
        for (c, &zc) in z.iter().enumerate() {
            let a = zc.abs();
            for (&i, &ec) in s.hard[..s.ne_h].iter().zip(e.col(c)) {
                y[i] += zc * ec;
                if ABS {
                    w[i] += a * ec.abs();
                }
            }
        }
    }
    #[inline(always)]
    fn eq_tr_mul<const ABS: bool>(&self, k: usize, mu: &[f64], y: &mut [f64], w: &mut [f64]) {
        let s = &self[k];
        if !ABS {
            s.eq_tr_mul_add(mu, y);
            return;
        }
        let e = Block::of(&s.eq_hard, 0, 0, s.ne_h);
        for (c, (yc, wc)) in y.iter_mut().zip(w).enumerate() {
            let (mut acc, mut a) = (0.0, 0.0);
            for (&i, &ec) in s.hard[..s.ne_h].iter().zip(e.col(c)) {
                acc += ec * mu[i];
                a += ec.abs() * mu[i].abs();
            }
            *yc += acc;
            *wc += a;
        }
    }
}

impl StageWork {
    /// y ← y + [C D]ᵀ μ over the rows of finite R and the first y.len()
    /// columns.
    #[inline(always)]
    fn eq_tr_mul_add(&self, mu: &[f64], y: &mut [f64]) {
        let e = Block::of(&self.eq_hard, 0, 0, self.ne_h);
        for (c, yc) in y.iter_mut().enumerate() {
            *yc += self.hard[..self.ne_h]
                .iter()
                .zip(e.col(c))
                .fold(0.0, |acc, (&i, &ec)| acc + ec * mu[i]);
        }
    }
}

/// [`solve_once`], compiled for AVX2 and FMA with `AVX` (the same
/// arithmetic, so the same results). A call of its own, as is
/// [`residual_pass`]: inlined into the refinement loop, the two passes
/// took about a tenth more instructions.
#[inline(always)]
fn solve_pass<const AVX: bool>(
    st: &mut [StageWork],
    m: &[StageMatrices],
    delta: f64,
    v: &KktVectors,
    sol: &mut KktPoint,
) {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        #[target_feature(enable = "avx2,fma")]
        #[inline(never)]
        fn avx2(
            st: &mut [StageWork],
            m: &[StageMatrices],
            delta: f64,
            v: &KktVectors,
            sol: &mut KktPoint,
        ) {
            solve_once(st, m, delta, v, sol)
        }
        // SAFETY: `AVX` is set only where AVX2 and FMA were detected.
        return unsafe { avx2(st, m, delta, v, sol) };
    }
    solve_once(st, m, delta, v, sol)
}

/// [`residual_with`] over the factorisation's products, compiled for AVX2
/// and FMA with `AVX` (see [`solve_pass`]).
#[inline(always)]
fn residual_pass<const AVX: bool, const SCALE: bool>(
    m: &[StageMatrices],
    st: &[StageWork],
    delta: f64,
    v: &KktVectors,
    sol: &KktPoint,
    out: &mut KktVectors,
    scale: &mut KktVectors,
) -> (f64, f64) {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        #[target_feature(enable = "avx2,fma")]
        #[inline(never)]
        fn avx2<const SCALE: bool>(
            m: &[StageMatrices],
            st: &[StageWork],
            delta: f64,
            v: &KktVectors,
            sol: &KktPoint,
            out: &mut KktVectors,
            scale: &mut KktVectors,
        ) -> (f64, f64) {
            residual_with::<_, SCALE>(m, st, delta, v, sol, out, scale)
        }
        // SAFETY: `AVX` is set only where AVX2 and FMA were detected.
        return unsafe { avx2::<SCALE>(m, st, delta, v, sol, out, scale) };
    }
    residual_with::<_, SCALE>(m, st, delta, v, sol, out, scale)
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
        let (nx, nu, ne) = (s.nx, s.nu, s.ne_h);
        let vk = &v.stages[k];
        s.hvec.as_mut_slice().copy_from_slice(vk.grad.as_slice());
        s.mvec.as_mut_slice().fill(0.0);
        for (r, &i) in s.hard[..ne].iter().enumerate() {
            s.mvec[r] = vk.eq[i];
        }
        if let Some(t) = tail.first() {
            let b = vk.dynamics.as_slice();
            s.pb.as_mut_slice().copy_from_slice(t.pvec.as_slice());
            Block::of(&t.p, 0, 0, t.nx).mul_add(1.0, b, s.pb.as_mut_slice());
            s.ab.tr_mul(s.pb.as_slice(), s.hvec.as_mut_slice());
            let mn = t.el.rows_x;
            let mv = &mut s.mvec.as_mut_slice()[ne..ne + mn];
            mv.copy_from_slice(&t.mvec.as_slice()[t.el.rank_u..t.el.rank_u + mn]);
            Block::of(&t.el.w, t.el.rank_u, t.nu, mn).mul_add(1.0, b, mv);
        }
        s.el.apply_e(s.mvec.as_mut_slice());
        let hvec = s.hvec.as_slice();
        if nu == 0 {
            s.pvec.as_mut_slice().copy_from_slice(&hvec[..nx]);
            continue;
        }
        let nf = s.nf();
        let rank_u = s.el.rank_u;
        let huu = Block::of(&s.hh, nx, nx, nu);
        let t = Block::of(&s.t, 0, 0, nu);
        let vf = &mut s.vf.as_mut_slice()[..nf];
        if rank_u == 0 {
            // The Schur form of the factorisation: y = L⁻¹ĥ_u, k = −L⁻ᵀy,
            // p = ĥ_x − Wᵀy (Wᵀ in `kt`).
            vf.copy_from_slice(&hvec[nx..]);
            forward_solve(&s.hv, nu, vf);
            let pvec = s.pvec.as_mut_slice();
            pvec.copy_from_slice(&hvec[..nx]);
            Block::of(&s.kt, 0, 0, nx).mul_add(-1.0, vf, pvec);
            let kvec = s.kvec.as_mut_slice();
            kvec.copy_from_slice(vf);
            back_solve(&s.hv, nu, kvec);
            for ki in kvec.iter_mut() {
                *ki = -*ki;
            }
            continue;
        }
        // h_v = Tᵀ(Ĥ_uu k₀ + ĥ_u); k = k₀ − T H_v⁻¹ h_v.
        {
            s.k0v.as_mut_slice().fill(0.0);
            let mv = &s.mvec;
            s.el.back_substitute(s.k0v.as_mut_slice(), |i| mv[i]);
            s.vu.as_mut_slice().copy_from_slice(&hvec[nx..]);
            huu.mul_add(1.0, s.k0v.as_slice(), s.vu.as_mut_slice());
            vf.fill(0.0);
            t.tr_mul_add(s.vu.as_slice(), vf);
        }
        cholesky_solve(&s.hv, nf, vf);
        let kvec = s.kvec.as_mut_slice();
        kvec.copy_from_slice(s.k0v.as_slice());
        t.mul_add(-1.0, vf, kvec);
        // p = ĥ_x + Ĥ_xu k + Kᵀ(Ĥ_uu k + ĥ_u).
        let vu = s.vu.as_mut_slice();
        vu.copy_from_slice(&hvec[nx..]);
        huu.mul_add(1.0, kvec, vu);
        let pvec = s.pvec.as_mut_slice();
        pvec.copy_from_slice(&hvec[..nx]);
        Block::of(&s.hh, 0, nx, nx).mul_add(1.0, kvec, pvec);
        Block::of(&s.kk, 0, 0, nu).tr_mul_add(vu, pvec);
    }
    // Forward: primal, then the stacked multipliers ω = Eᵀ(ω̃₁, ν_k, 0).
    sol.z[0].as_mut_slice()[..st[0].nx].copy_from_slice(v.x0.as_slice());
    st[0].nu_x.as_mut_slice().fill(0.0);
    for k in 0..=n {
        let (head, tail) = st.split_at_mut(k + 1);
        let s = &mut head[k];
        let (nx, nu, ne) = (s.nx, s.nu, s.ne_h);
        s.omega.as_mut_slice().fill(0.0);
        if nu > 0 {
            let z = sol.z[k].as_mut_slice();
            let (xs, us) = z.split_at_mut(nx);
            us.copy_from_slice(s.kvec.as_slice());
            Block::of(&s.kk, 0, 0, nu).mul_add(1.0, xs, us);
            if s.el.rank_u > 0 {
                // g_u = Ĥ_ux x + Ĥ_uu u + ĥ_u.
                let vu = s.vu.as_mut_slice();
                vu.copy_from_slice(&s.hvec.as_slice()[nx..]);
                Block::of(&s.hh, nx, 0, nu).mul_add(1.0, z, vu);
                s.el.multipliers(s.vu.as_slice(), s.omega.as_mut_slice());
            }
        }
        let (r, mx) = (s.el.rank_u, s.el.rows_x);
        s.omega.as_mut_slice()[r..r + mx].copy_from_slice(&s.nu_x.as_slice()[..mx]);
        s.el.apply_et(s.omega.as_mut_slice());
        let mu = sol.mu[k].as_mut_slice();
        mu.fill(0.0);
        for (r, &i) in s.hard[..ne].iter().enumerate() {
            mu[i] = s.omega[r];
        }
        if let Some(t) = tail.first_mut() {
            let mn = t.el.rows_x;
            t.nu_x.as_mut_slice()[..mn].copy_from_slice(&s.omega.as_slice()[ne..ne + mn]);
            let (a, b) = sol.z.split_at_mut(k + 1);
            let xn = &mut b[0].as_mut_slice()[..t.nx];
            xn.copy_from_slice(v.stages[k].dynamics.as_slice());
            s.ab.mul(a[k].as_slice(), xn);
        }
    }
    // Backward: costates from stationarity in x.
    for k in (0..=n).rev() {
        let nx = st[k].nx;
        let (head, tail) = sol.lambda.split_at_mut(k + 1);
        let lam = head[k].as_mut_slice();
        let (mk, z) = (&m[k], sol.z[k].as_slice());
        lam.copy_from_slice(&v.stages[k].grad.as_slice()[..nx]);
        Block::of(&mk.hess, 0, 0, nx).mul_add(1.0, z, lam);
        axpy(lam, delta, &z[..nx]);
        st[k].eq_tr_mul_add(sol.mu[k].as_slice(), lam);
        if let Some(ln) = tail.first() {
            st[k].ab.tr_mul(ln.as_slice(), lam);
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
    let mut scale = out.clone();
    residual_with::<_, true>(m, m, delta, v, sol, out, &mut scale).0
}

/// out ← K·sol + v as [`residual`], with the products with [A_k B_k] and
/// [C_k D_k] taken from `ab`; returns ‖out‖_∞. With `SCALE` also
/// `scale` ← |K|·|sol| + |v| (each row's sum of the absolute values of its
/// terms, the size its round-off is relative to) and returns ‖scale‖_∞
/// second (0 without; `scale` is then untouched). `out` is the same either
/// way.
#[inline(always)]
fn residual_with<D: StageProducts + ?Sized, const SCALE: bool>(
    m: &[StageMatrices],
    ab: &D,
    delta: f64,
    v: &KktVectors,
    sol: &KktPoint,
    out: &mut KktVectors,
    scale: &mut KktVectors,
) -> (f64, f64) {
    let n = m.len() - 1;
    let (mut norm, mut size) = (0.0f64, 0.0f64);
    // max |r_i| (NaN entries skipped, as by `KktVectors::norm_inf`) and
    // max w_i.
    let mut fold = |r: &[f64], w: &[f64]| {
        for &ri in r {
            norm = norm.max(ri.abs());
        }
        if SCALE {
            for &wi in w {
                size = size.max(wi);
            }
        }
    };
    let nx0 = sol.lambda[0].len();
    for ((o, w), (&x0, &z0)) in out
        .x0
        .as_mut_slice()
        .iter_mut()
        .zip(scale.x0.as_mut_slice())
        .zip(v.x0.as_slice().iter().zip(&sol.z[0].as_slice()[..nx0]))
    {
        *o = x0 - z0;
        if SCALE {
            *w = x0.abs() + z0.abs();
        }
    }
    fold(out.x0.as_slice(), scale.x0.as_slice());
    for k in 0..=n {
        let (mk, vk) = (&m[k], &v.stages[k]);
        let (o, w) = (&mut out.stages[k], &mut scale.stages[k]);
        let (z, mu) = (sol.z[k].as_slice(), sol.mu[k].as_slice());
        let ne = mk.eq.nrows();
        let (grad, wg) = (o.grad.as_mut_slice(), w.grad.as_mut_slice());
        grad.copy_from_slice(vk.grad.as_slice());
        let hess = Block::of(&mk.hess, 0, 0, z.len());
        if SCALE {
            for (wi, hi) in wg.iter_mut().zip(vk.grad.as_slice()) {
                *wi = hi.abs();
            }
            hess.mul_add_abs(z, grad, wg);
        } else {
            hess.mul_add(1.0, z, grad);
        }
        let ad = delta.abs();
        for ((g, wi), &zi) in grad.iter_mut().zip(wg.iter_mut()).zip(z) {
            *g += delta * zi;
            if SCALE {
                *wi += ad * zi.abs();
            }
        }
        ab.eq_tr_mul::<SCALE>(k, mu, grad, wg);
        for ((g, wi), l) in grad
            .iter_mut()
            .zip(wg.iter_mut())
            .zip(sol.lambda[k].as_slice())
        {
            *g -= l;
            if SCALE {
                *wi += l.abs();
            }
        }
        let (eq, we) = (o.eq.as_mut_slice(), w.eq.as_mut_slice());
        eq.copy_from_slice(vk.eq.as_slice());
        if SCALE {
            for (wi, ei) in we.iter_mut().zip(vk.eq.as_slice()) {
                *wi = ei.abs();
            }
        }
        ab.eq_mul::<SCALE>(k, z, eq, we);
        for i in 0..ne {
            let r = mk.eq_reg[i];
            if r < f64::INFINITY {
                eq[i] -= r * mu[i];
                if SCALE {
                    we[i] += r * mu[i].abs();
                }
            } else {
                eq[i] = 0.0;
            }
        }
        if k < n {
            let lam = sol.lambda[k + 1].as_slice();
            ab.ab_tr_mul::<SCALE>(k, lam, grad, wg);
            let nxn = lam.len();
            let (dynamics, wd) = (o.dynamics.as_mut_slice(), w.dynamics.as_mut_slice());
            dynamics.copy_from_slice(vk.dynamics.as_slice());
            if SCALE {
                for (wi, bi) in wd.iter_mut().zip(vk.dynamics.as_slice()) {
                    *wi = bi.abs();
                }
            }
            ab.ab_mul::<SCALE>(k, z, dynamics, wd);
            for ((d, wi), x) in dynamics
                .iter_mut()
                .zip(wd.iter_mut())
                .zip(&sol.z[k + 1].as_slice()[..nxn])
            {
                *d -= x;
                if SCALE {
                    *wi += x.abs();
                }
            }
            fold(o.dynamics.as_slice(), w.dynamics.as_slice());
        }
        fold(o.grad.as_slice(), w.grad.as_slice());
        fold(o.eq.as_slice(), w.eq.as_slice());
    }
    (norm, size)
}
