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
    /// Ĥ (nz × nz).
    hh: DMatrix<f64>,
    /// P_{k+1}[A B] (nx_{k+1} × nz).
    pab: DMatrix<f64>,
    /// Free u columns (nf = nu − ρ).
    free: Vec<usize>,
    /// T (nu × nf), K₀ (nu × nx), Ĥ_uu T (nu × nf), Ĥ_uu K₀ + Ĥ_ux (nu × nx).
    t: DMatrix<f64>,
    k0: DMatrix<f64>,
    hut: DMatrix<f64>,
    huk: DMatrix<f64>,
    /// Cholesky factor of H_v (nf × nf, lower), H_vx then H_v⁻¹H_vx (nf × nx).
    hv: DMatrix<f64>,
    hvx: DMatrix<f64>,
    /// K (nu × nx), P_k (nx × nx).
    kk: DMatrix<f64>,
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
            hard: vec![0; ne],
            ne_h: 0,
            hh: DMatrix::zeros(nz, nz),
            pab: DMatrix::zeros(nx_next, nz),
            free: vec![0; nu],
            t: DMatrix::zeros(nu, nu),
            k0: DMatrix::zeros(nu, nx),
            hut: DMatrix::zeros(nu, nu),
            huk: DMatrix::zeros(nu, nx),
            hv: DMatrix::zeros(nu, nu),
            hvx: DMatrix::zeros(nu, nx),
            kk: DMatrix::zeros(nu, nx),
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

/// The Riccati factorisation and solve of a stagewise KKT system.
#[derive(Debug, Clone)]
pub struct RiccatiKkt {
    stages: Vec<StageWork>,
    delta: f64,
    residual: KktVectors,
    correction: KktPoint,
    /// Maximum iterative-refinement steps per solve.
    pub refinement_steps: usize,
    /// u pivots below this fraction of a stage's first pivot are deferred
    /// (default 1e-3; see the [module docs](super)).
    pub deferral: f64,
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
            refinement_steps: 10,
            deferral: 1e-3,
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
        self.delta = delta_w;
        let n = self.stages.len() - 1;
        for k in (0..=n).rev() {
            let (head, tail) = self.stages.split_at_mut(k + 1);
            let s = &mut head[k];
            if !factor_stage(s, tail.first(), &m[k], delta_w, self.deferral) {
                return Err(KktFailure::WrongInertia { stage: k });
            }
        }
        if self.stages[0].el.rows_x > 0 {
            return Err(KktFailure::DependentConstraints {
                rows: self.stages[0].el.rows_x,
            });
        }
        Ok(())
    }

    /// Solve the factorised system for the vectors `v` into `sol`, with
    /// iterative refinement (while a step cuts the residual by at least 10 %,
    /// up to `refinement_steps`: with deferred rows the factorisation is of a
    /// nearby matrix, so refinement converges linearly and may need several
    /// slow steps); returns the final residual ‖K·sol + v‖_∞
    /// relative to max(1, ‖v‖_∞). Call after a successful
    /// [`RiccatiKkt::factor`] with the same matrices.
    pub fn solve(&mut self, m: &[StageMatrices], v: &KktVectors, sol: &mut KktPoint) -> f64 {
        solve_once(&mut self.stages, m, self.delta, v, sol);
        let scale = v.norm_inf().max(1.0);
        let mut res = residual(m, self.delta, v, sol, &mut self.residual) / scale;
        for _ in 0..self.refinement_steps {
            if res <= 1e-15 {
                break;
            }
            solve_once(
                &mut self.stages,
                m,
                self.delta,
                &self.residual,
                &mut self.correction,
            );
            for k in 0..sol.z.len() {
                sol.z[k] += &self.correction.z[k];
                sol.lambda[k] += &self.correction.lambda[k];
                sol.mu[k] += &self.correction.mu[k];
            }
            let new = residual(m, self.delta, v, sol, &mut self.residual) / scale;
            let stalled = new >= 0.9 * res;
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

/// One stage of the backward matrix recursion; `false` if the reduced
/// Hessian is not positive definite.
fn factor_stage(
    s: &mut StageWork,
    next: Option<&StageWork>,
    mk: &StageMatrices,
    delta_w: f64,
    deferral: f64,
) -> bool {
    let (nx, nu, ne) = (s.nx, s.nu, s.ne);
    s.hh.copy_from(&mk.hess);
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
    }
    if let Some(t) = next {
        s.pab.gemm(1.0, &t.p, &mk.dynamics, 0.0);
        s.hh.gemm_tr(1.0, &mk.dynamics, &s.pab, 1.0);
        let gamma = t.el.w.view((t.el.rank_u, t.nu), (m_next, t.nx));
        el.w.view_mut((ne, 0), (m_next, nu))
            .gemm(1.0, &gamma, &mk.dynamics.columns(nx, nu), 0.0);
        el.w.view_mut((ne, nu), (m_next, nx))
            .gemm(1.0, &gamma, &mk.dynamics.columns(0, nx), 0.0);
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
    // T and K₀ column by column (u = T v + K₀ x + k₀ meets the pivot rows).
    for q in 0..nf {
        s.vu.fill(0.0);
        s.vu[s.free[q]] = 1.0;
        s.el.back_substitute(&mut s.vu, |_| 0.0);
        s.t.set_column(q, &s.vu);
    }
    for j in 0..nx {
        s.vu.fill(0.0);
        let w = &s.el.w;
        s.el.back_substitute(&mut s.vu, |i| w[(i, nu + j)]);
        s.k0.set_column(j, &s.vu);
    }
    let huu = s.hh.view((nx, nx), (nu, nu));
    let hux = s.hh.view((nx, 0), (nu, nx));
    let t = s.t.columns(0, nf);
    s.hut.columns_mut(0, nf).gemm(1.0, &huu, &t, 0.0);
    s.huk.copy_from(&hux);
    s.huk.gemm(1.0, &huu, &s.k0, 1.0);
    s.hv.view_mut((0, 0), (nf, nf))
        .gemm_tr(1.0, &t, &s.hut.columns(0, nf), 0.0);
    s.hvx.rows_mut(0, nf).gemm_tr(1.0, &t, &s.huk, 0.0);
    if !cholesky(&mut s.hv, nf) {
        return false;
    }
    for j in 0..nx {
        cholesky_solve(&s.hv, nf, s.hvx.column_mut(j).as_mut_slice());
    }
    // K = K₀ − T H_v⁻¹ H_vx.
    s.kk.copy_from(&s.k0);
    s.kk.gemm(-1.0, &t, &s.hvx.rows(0, nf), 1.0);
    // P = Ĥ_xx + Ĥ_xu K + Kᵀ(Ĥ_ux + Ĥ_uu K), symmetrised.
    s.huk.copy_from(&hux);
    s.huk.gemm(1.0, &huu, &s.kk, 1.0);
    s.p.copy_from(&s.hh.view((0, 0), (nx, nx)));
    s.p.gemm(1.0, &s.hh.view((0, nx), (nx, nu)), &s.kk, 1.0);
    s.p.gemm_tr(1.0, &s.kk, &s.huk, 1.0);
    for i in 0..nx {
        for j in 0..i {
            let v = 0.5 * (s.p[(i, j)] + s.p[(j, i)]);
            s.p[(i, j)] = v;
            s.p[(j, i)] = v;
        }
    }
    true
}

/// One pass of the vector recursion (backward), the forward primal and
/// multiplier pass and the backward costate pass.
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
        s.hvec.copy_from(&vk.grad);
        s.mvec.fill(0.0);
        for (r, &i) in s.hard[..ne].iter().enumerate() {
            s.mvec[r] = vk.eq[i];
        }
        if let Some(t) = tail.first() {
            s.pb.copy_from(&t.pvec);
            s.pb.gemv(1.0, &t.p, &vk.dynamics, 1.0);
            s.hvec.gemv_tr(1.0, &m[k].dynamics, &s.pb, 1.0);
            let mn = t.el.rows_x;
            let gamma = t.el.w.view((t.el.rank_u, t.nu), (mn, t.nx));
            let mut mv = s.mvec.rows_mut(ne, mn);
            mv.copy_from(&t.mvec.rows(t.el.rank_u, mn));
            mv.gemv(1.0, &gamma, &vk.dynamics, 1.0);
        }
        s.el.apply_e(&mut s.mvec);
        if nu == 0 {
            s.pvec.copy_from(&s.hvec.rows(0, nx));
            continue;
        }
        let nf = s.nf();
        s.k0v.fill(0.0);
        let mv = &s.mvec;
        s.el.back_substitute(&mut s.k0v, |i| mv[i]);
        // h_v = Tᵀ(Ĥ_uu k₀ + ĥ_u); k = k₀ − T H_v⁻¹ h_v.
        let huu = s.hh.view((nx, nx), (nu, nu));
        s.vu.copy_from(&s.hvec.rows(nx, nu));
        s.vu.gemv(1.0, &huu, &s.k0v, 1.0);
        let t = s.t.columns(0, nf);
        s.vf.rows_mut(0, nf).gemv_tr(1.0, &t, &s.vu, 0.0);
        cholesky_solve(&s.hv, nf, s.vf.as_mut_slice());
        s.kvec.copy_from(&s.k0v);
        s.kvec.gemv(-1.0, &t, &s.vf.rows(0, nf), 1.0);
        // p = ĥ_x + Ĥ_xu k + Kᵀ(Ĥ_uu k + ĥ_u).
        s.vu.copy_from(&s.hvec.rows(nx, nu));
        s.vu.gemv(1.0, &huu, &s.kvec, 1.0);
        s.pvec.copy_from(&s.hvec.rows(0, nx));
        s.pvec
            .gemv(1.0, &s.hh.view((0, nx), (nx, nu)), &s.kvec, 1.0);
        s.pvec.gemv_tr(1.0, &s.kk, &s.vu, 1.0);
    }
    // Forward: primal, then the stacked multipliers ω = Eᵀ(ω̃₁, ν_k, 0).
    sol.z[0].rows_mut(0, st[0].nx).copy_from(&v.x0);
    st[0].nu_x.fill(0.0);
    for k in 0..=n {
        let (head, tail) = st.split_at_mut(k + 1);
        let s = &mut head[k];
        let (nx, nu, ne) = (s.nx, s.nu, s.ne_h);
        s.omega.fill(0.0);
        if nu > 0 {
            let z = &mut sol.z[k];
            let (xs, mut us) = z.rows_range_pair_mut(0..nx, nx..nx + nu);
            us.copy_from(&s.kvec);
            us.gemv(1.0, &s.kk, &xs, 1.0);
            // g_u = Ĥ_ux x + Ĥ_uu u + ĥ_u.
            s.vu.copy_from(&s.hvec.rows(nx, nu));
            s.vu.gemv(1.0, &s.hh.rows(nx, nu), &*z, 1.0);
            s.el.multipliers(&s.vu, &mut s.omega);
        }
        let r = s.el.rank_u;
        for i in 0..s.el.rows_x {
            s.omega[r + i] = s.nu_x[i];
        }
        s.el.apply_et(&mut s.omega);
        sol.mu[k].fill(0.0);
        for (r, &i) in s.hard[..ne].iter().enumerate() {
            sol.mu[k][i] = s.omega[r];
        }
        if let Some(t) = tail.first_mut() {
            let mn = t.el.rows_x;
            t.nu_x.rows_mut(0, mn).copy_from(&s.omega.rows(ne, mn));
            let (a, b) = sol.z.split_at_mut(k + 1);
            let mut xn = b[0].rows_mut(0, t.nx);
            xn.copy_from(&v.stages[k].dynamics);
            xn.gemv(1.0, &m[k].dynamics, &a[k], 1.0);
        }
    }
    // Backward: costates from stationarity in x.
    for k in (0..=n).rev() {
        let nx = st[k].nx;
        let (head, tail) = sol.lambda.split_at_mut(k + 1);
        let lam = &mut head[k];
        lam.copy_from(&v.stages[k].grad.rows(0, nx));
        lam.gemv(1.0, &m[k].hess.rows(0, nx), &sol.z[k], 1.0);
        lam.axpy(delta, &sol.z[k].rows(0, nx), 1.0);
        lam.gemv_tr(1.0, &m[k].eq.columns(0, nx), &sol.mu[k], 1.0);
        if let Some(ln) = tail.first() {
            lam.gemv_tr(1.0, &m[k].dynamics.columns(0, nx), ln, 1.0);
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
    let n = m.len() - 1;
    out.x0.copy_from(&v.x0);
    let nx0 = sol.lambda[0].len();
    out.x0 -= &sol.z[0].rows(0, nx0);
    for k in 0..=n {
        let (mk, vk, o) = (&m[k], &v.stages[k], &mut out.stages[k]);
        let nx = sol.lambda[k].len();
        o.grad.copy_from(&vk.grad);
        o.grad.gemv(1.0, &mk.hess, &sol.z[k], 1.0);
        o.grad.axpy(delta, &sol.z[k], 1.0);
        o.grad.gemv_tr(1.0, &mk.eq, &sol.mu[k], 1.0);
        let mut gx = o.grad.rows_mut(0, nx);
        gx -= &sol.lambda[k];
        o.eq.copy_from(&vk.eq);
        o.eq.gemv(1.0, &mk.eq, &sol.z[k], 1.0);
        for i in 0..o.eq.len() {
            let r = mk.eq_reg[i];
            o.eq[i] = if r < f64::INFINITY {
                o.eq[i] - r * sol.mu[k][i]
            } else {
                0.0
            };
        }
        if k < n {
            o.grad.gemv_tr(1.0, &mk.dynamics, &sol.lambda[k + 1], 1.0);
            let nxn = sol.lambda[k + 1].len();
            o.dynamics.copy_from(&vk.dynamics);
            o.dynamics.gemv(1.0, &mk.dynamics, &sol.z[k], 1.0);
            o.dynamics -= &sol.z[k + 1].rows(0, nxn);
        }
    }
    out.norm_inf()
}
