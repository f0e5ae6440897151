//! The stagewise problem description that the Riccati backend consumes.
//!
//! Stage k = 0..=N carries z_k = (x_k, u_k) with nx_k states and nu_k controls
//! (nu_N = 0). The solver calls [`StagewiseProblem::evaluate`] for values,
//! [`StagewiseProblem::derivatives`] for first derivatives and
//! [`StagewiseProblem::hessian`] for the second-order contraction of stage k's
//! terms of the Lagrangian, each on one stage at a time; everything a stage
//! returns depends on (x_k, u_k) only, which is what makes the KKT system
//! block-banded.
//!
//! The same independence lets a problem evaluate the stages side by side:
//! the solver hands all of them at once to [`StagewiseProblem::evaluate_all`],
//! [`StagewiseProblem::derivatives_all`] and [`StagewiseProblem::hessian_all`]
//! as a [`StageBatch`], whose contiguous parts ([`StageBatch::split_at`]) own
//! disjoint buffers and can be filled on different threads. The defaults
//! ([`evaluate_each`], [`derivatives_each`], [`hessian_each`]) go stage by
//! stage; an override must give every stage exactly what the per-stage
//! method gives, whatever the split.

use nalgebra::DMatrix;

use super::RiccatiError;

/// Sizes of stage k.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StageDims {
    /// Number of states nx_k.
    pub nx: usize,
    /// Number of controls nu_k (0 at the terminal stage N).
    pub nu: usize,
    /// Number of inequality rows g_lo ≤ g_k(x_k, u_k) ≤ g_hi.
    pub ng: usize,
    /// Number of equality rows c_k(x_k, u_k) = 0.
    pub ne: usize,
}

impl StageDims {
    /// nz_k = nx_k + nu_k, the length of z_k = (x_k, u_k).
    pub fn nz(&self) -> usize {
        self.nx + self.nu
    }
}

/// Values of stage k at z_k, written by [`StagewiseProblem::evaluate`].
#[derive(Debug)]
pub struct StageValues<'a> {
    /// Stage cost ℓ_k(x_k, u_k).
    pub cost: &'a mut f64,
    /// F_k(x_k, u_k), the next state (nx_{k+1}; empty at k = N).
    pub next: &'a mut [f64],
    /// g_k(x_k, u_k) (ng_k).
    pub ineq: &'a mut [f64],
    /// c_k(x_k, u_k) (ne_k).
    pub eq: &'a mut [f64],
}

/// First derivatives of stage k at z_k with respect to z_k = (x_k, u_k),
/// written by [`StagewiseProblem::derivatives`]; every matrix has nz_k
/// columns, states first.
#[derive(Debug)]
pub struct StageDerivatives<'a> {
    /// ∇ℓ_k = (q_k, r_k) (nz_k).
    pub grad: &'a mut [f64],
    /// [A_k B_k] = ∂F_k/∂(x_k, u_k) (nx_{k+1} × nz_k; 0 rows at k = N).
    pub dynamics: &'a mut DMatrix<f64>,
    /// ∂g_k/∂(x_k, u_k) (ng_k × nz_k).
    pub ineq: &'a mut DMatrix<f64>,
    /// ∂c_k/∂(x_k, u_k) (ne_k × nz_k).
    pub eq: &'a mut DMatrix<f64>,
}

/// The multipliers that weight stage k's terms of the Lagrangian
/// L = σ Σ ℓ_k + Σ λ_{k+1}ᵀ(F_k − x_{k+1}) + Σ y_kᵀ g_k + Σ μ_kᵀ c_k.
#[derive(Debug, Clone, Copy)]
pub struct StageMultipliers<'a> {
    /// σ, the objective's factor.
    pub objective: f64,
    /// λ_{k+1}, of the dynamics F_k(x_k, u_k) − x_{k+1} = 0 (nx_{k+1}).
    pub dynamics: &'a [f64],
    /// y_k, of the inequality rows (ng_k).
    pub ineq: &'a [f64],
    /// μ_k, of the equality rows (ne_k).
    pub eq: &'a [f64],
}

/// An optimal control problem in stagewise form:
///
/// min Σ_{k=0}^{N} ℓ_k(x_k, u_k)
/// s.t. x_0 = x̄_0, x_{k+1} = F_k(x_k, u_k) (k < N), c_k(x_k, u_k) = 0,
///      g_lo,k ≤ g_k(x_k, u_k) ≤ g_hi,k, z_lo,k ≤ (x_k, u_k) ≤ z_hi,k.
///
/// Bounds on x_0 are ignored (x_0 is fixed). A bound with lower == upper is
/// rejected by [`validate`]: declare a fixed component as an equality row
/// instead (an interior point cannot keep a slack strictly inside an empty
/// interval). Callbacks return `false` when they cannot evaluate at z_k; the
/// solver then backtracks or stops. Every slice and matrix has the length and
/// shape given by [`StagewiseProblem::dims`].
pub trait StagewiseProblem {
    /// The number of intervals N (stages 0..=N).
    fn num_intervals(&self) -> usize;
    /// Sizes of stage k (k = 0..=N).
    fn dims(&self, k: usize) -> StageDims;
    /// x̄_0 (nx_0).
    fn initial_state(&self, x0: &mut [f64]);
    /// Starting point z_k (nz_k); x_0 is replaced by x̄_0.
    fn initial_guess(&self, k: usize, z: &mut [f64]);
    /// Bounds of z_k = (x_k, u_k) (±∞ for none).
    fn bounds(&self, k: usize, lower: &mut [f64], upper: &mut [f64]);
    /// Bounds of g_k (±∞ for none; lower < upper).
    fn ineq_bounds(&self, k: usize, lower: &mut [f64], upper: &mut [f64]);
    /// Cost, next state and constraint values at z_k.
    fn evaluate(&mut self, k: usize, z: &[f64], out: StageValues<'_>) -> bool;
    /// First derivatives at z_k.
    fn derivatives(&mut self, k: usize, z: &[f64], out: StageDerivatives<'_>) -> bool;
    /// Overwrite `hess` (nz_k × nz_k, symmetric, blocks [Q Sᵀ; S R]) with
    /// ∇²_z of σℓ_k + λ_{k+1}ᵀF_k + y_kᵀg_k + μ_kᵀc_k at z_k.
    fn hessian(
        &mut self,
        k: usize,
        z: &[f64],
        multipliers: StageMultipliers<'_>,
        hess: &mut DMatrix<f64>,
    ) -> bool;
    /// [`StagewiseProblem::evaluate`] on every stage of `batch`; `false` if
    /// one of them fails (the other stages' outputs are then unspecified).
    /// Default: stage by stage ([`evaluate_each`]).
    fn evaluate_all(&mut self, batch: impl ValuesBatch) -> bool
    where
        Self: Sized,
    {
        evaluate_each(self, batch)
    }
    /// [`StagewiseProblem::derivatives`] on every stage of `batch`, as
    /// [`StagewiseProblem::evaluate_all`]. Default: [`derivatives_each`].
    fn derivatives_all(&mut self, batch: impl DerivativesBatch) -> bool
    where
        Self: Sized,
    {
        derivatives_each(self, batch)
    }
    /// [`StagewiseProblem::hessian`] on every stage of `batch`, as
    /// [`StagewiseProblem::evaluate_all`]. Default: [`hessian_each`].
    fn hessian_all(&mut self, batch: impl HessianBatch) -> bool
    where
        Self: Sized,
    {
        hessian_each(self, batch)
    }
    /// Two evaluators of [`StagewiseProblem::hessian`] that may run on two
    /// threads at once (each with its own scratch), for a solver that
    /// overlaps the Hessians with its factorisation; `None` (the default)
    /// if the problem cannot split. Each must give the same values as
    /// [`StagewiseProblem::hessian`].
    fn hessian_workers(&mut self) -> Option<[impl StageHessian + Send + '_; 2]>
    where
        Self: Sized,
    {
        None::<[NoHessianWorker; 2]>
    }
}

/// One evaluator of [`StagewiseProblem::hessian_workers`]'s pair: stage k's
/// Hessian as [`StagewiseProblem::hessian`] gives it.
pub trait StageHessian {
    /// As [`StagewiseProblem::hessian`].
    fn hessian(
        &mut self,
        k: usize,
        z: &[f64],
        multipliers: StageMultipliers<'_>,
        hess: &mut DMatrix<f64>,
    ) -> bool;
}

/// The evaluator type of the default [`StagewiseProblem::hessian_workers`]
/// (which returns none).
#[derive(Debug)]
pub struct NoHessianWorker;

impl StageHessian for NoHessianWorker {
    fn hessian(
        &mut self,
        _k: usize,
        _z: &[f64],
        _multipliers: StageMultipliers<'_>,
        _hess: &mut DMatrix<f64>,
    ) -> bool {
        false
    }
}

/// The buffers of stages k = first, …, first + len − 1 for one batch call
/// (entry i is stage first + i). Splitting gives two batches over disjoint
/// buffers, so that a problem can fill them on different threads.
pub trait StageBatch: Send + Sized {
    /// Number of stages in the batch.
    fn len(&self) -> usize;
    /// Whether the batch has no stage.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The stage k of entry 0.
    fn first(&self) -> usize;
    /// Entries 0..at and at..len (`at` ≤ len) as two batches.
    fn split_at(self, at: usize) -> (Self, Self);
}

/// A batch for [`StagewiseProblem::evaluate_all`].
pub trait ValuesBatch: StageBatch {
    /// z_k of entry i (k = first + i) and the buffers for its values.
    fn values(&mut self, i: usize) -> (&[f64], StageValues<'_>);
}

/// A batch for [`StagewiseProblem::derivatives_all`].
pub trait DerivativesBatch: StageBatch {
    /// z_k of entry i (k = first + i) and the buffers for its derivatives.
    fn derivatives(&mut self, i: usize) -> (&[f64], StageDerivatives<'_>);
}

/// A batch for [`StagewiseProblem::hessian_all`].
pub trait HessianBatch: StageBatch {
    /// z_k of entry i (k = first + i), its multipliers and its Hessian
    /// (nz_k × nz_k).
    fn hessian(&mut self, i: usize) -> (&[f64], StageMultipliers<'_>, &mut DMatrix<f64>);
}

/// [`StagewiseProblem::evaluate`] on each stage of `batch` in turn, up to
/// the first that fails.
pub fn evaluate_each<P: StagewiseProblem + ?Sized>(
    problem: &mut P,
    batch: impl ValuesBatch,
) -> bool {
    each_stage(batch, |b, k, i| {
        let (z, out) = b.values(i);
        problem.evaluate(k, z, out)
    })
}

/// [`StagewiseProblem::derivatives`] on each stage of `batch` in turn, up
/// to the first that fails.
pub fn derivatives_each<P: StagewiseProblem + ?Sized>(
    problem: &mut P,
    batch: impl DerivativesBatch,
) -> bool {
    each_stage(batch, |b, k, i| {
        let (z, out) = b.derivatives(i);
        problem.derivatives(k, z, out)
    })
}

/// [`StagewiseProblem::hessian`] on each stage of `batch` in turn, up to
/// the first that fails.
pub fn hessian_each<P: StagewiseProblem + ?Sized>(
    problem: &mut P,
    batch: impl HessianBatch,
) -> bool {
    each_stage(batch, |b, k, i| {
        let (z, m, hess) = b.hessian(i);
        problem.hessian(k, z, m, hess)
    })
}

/// `stage(batch, k, i)` for each entry i (stage k = first + i) in turn, up
/// to the first that returns `false`.
pub(super) fn each_stage<B: StageBatch>(
    mut batch: B,
    mut stage: impl FnMut(&mut B, usize, usize) -> bool,
) -> bool {
    let first = batch.first();
    (0..batch.len()).all(|i| stage(&mut batch, first + i, i))
}

/// Check a problem's sizes and bounds once, before a solve, and return the
/// stage sizes (index k = 0..=N).
///
/// # Errors
/// [`RiccatiError::InvalidProblem`] when N = 0, nu_N ≠ 0, a bound is NaN,
/// lower > upper, or a bound (other than on x_0) has lower == upper.
pub fn validate(problem: &impl StagewiseProblem) -> Result<Vec<StageDims>, RiccatiError> {
    let n = problem.num_intervals();
    if n == 0 {
        return Err(RiccatiError::InvalidProblem(
            "the problem has N = 0 intervals; a stagewise problem needs N >= 1".into(),
        ));
    }
    let dims: Vec<StageDims> = (0..=n).map(|k| problem.dims(k)).collect();
    if dims[n].nu != 0 {
        return Err(RiccatiError::InvalidProblem(format!(
            "the terminal stage {n} has nu = {} controls; the terminal stage has none, \
             move them to stage {}",
            dims[n].nu,
            n - 1
        )));
    }
    for (k, d) in dims.iter().enumerate() {
        let mut lo = vec![0.0; d.nz()];
        let mut hi = vec![0.0; d.nz()];
        problem.bounds(k, &mut lo, &mut hi);
        let first = if k == 0 { d.nx } else { 0 };
        check_bounds(k, "z", &lo[first..], &hi[first..], first)?;
        let mut lo = vec![0.0; d.ng];
        let mut hi = vec![0.0; d.ng];
        problem.ineq_bounds(k, &mut lo, &mut hi);
        check_bounds(k, "g", &lo, &hi, 0)?;
    }
    Ok(dims)
}

fn check_bounds(
    k: usize,
    what: &str,
    lo: &[f64],
    hi: &[f64],
    offset: usize,
) -> Result<(), RiccatiError> {
    for (i, (&l, &h)) in lo.iter().zip(hi).enumerate() {
        let i = i + offset;
        if l.is_nan() || h.is_nan() {
            return Err(RiccatiError::InvalidProblem(format!(
                "stage {k}: bound of {what}[{i}] is NaN ({l}, {h}); use ±inf for no bound"
            )));
        }
        if l > h {
            return Err(RiccatiError::InvalidProblem(format!(
                "stage {k}: {what}[{i}] has lower bound {l} > upper bound {h}; swap or fix them"
            )));
        }
        if l == h {
            return Err(RiccatiError::InvalidProblem(format!(
                "stage {k}: {what}[{i}] has lower == upper == {l}; declare a fixed component \
                 as an equality row c_k = 0 instead of a bound"
            )));
        }
    }
    Ok(())
}
