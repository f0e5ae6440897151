//! The Hessians overlapped with the first factorisation of each iteration
//! ([`IpmSolver::hessians_pipelined`], feature `parallel`).
//!
//! The Riccati recursion runs from stage N down, and a stage's Hessian is
//! what its factorisation needs first. So two threads evaluate the stages'
//! Hessians from N down (one counter hands each stage out once), assemble
//! each stage's QP matrices and hand them over through one slot per stage;
//! the solve's own thread factorises the stages in order as they arrive and
//! evaluates one more only while the next is not there yet. Every stage is
//! computed by the same code as without the overlap, so the values are the
//! same bit for bit.

use std::ptr;
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicUsize, Ordering};

use super::{IpmSolver, Stage, all_finite, assemble_stage};
use crate::solver::riccati::kkt::{KktFailure, StageMatrices};
use crate::solver::riccati::problem::{StageHessian, StagewiseProblem};

/// Fewest intervals N for which [`IpmSolver::hessians_pipelined`] splits
/// the work (below it the hand-over costs more than it overlaps).
const PIPELINE_MIN_INTERVALS: usize = 8;

/// The stages' buffers shared by the two threads of
/// [`IpmSolver::hessians_pipelined`]: each index is claimed by one thread
/// (an atomic counter hands it out once), which alone touches that entry
/// until it hands it over.
struct Claimed<'a, T> {
    base: *mut T,
    len: usize,
    _borrow: std::marker::PhantomData<&'a mut [T]>,
}

// SAFETY: entries are sent between threads one at a time (see `get`), as
// with `&mut [T]` split into pieces, which needs `T: Send`.
unsafe impl<T: Send> Sync for Claimed<'_, T> {}

impl<'a, T> Claimed<'a, T> {
    fn new(items: &'a mut [T]) -> Self {
        Self {
            base: items.as_mut_ptr(),
            len: items.len(),
            _borrow: std::marker::PhantomData,
        }
    }

    /// Entry k.
    ///
    /// # Safety
    /// The caller alone has claimed k, and no other reference to entry k
    /// exists while the returned one is used.
    #[allow(clippy::mut_from_ref)]
    unsafe fn get(&self, k: usize) -> &'a mut T {
        assert!(k < self.len, "stage {k} of {}", self.len);
        // SAFETY: in bounds (checked), exclusive by the caller's claim.
        unsafe { &mut *self.base.add(k) }
    }
}

/// One slot per stage: null until a thread of
/// [`IpmSolver::hessians_pipelined`] has finished that stage's matrices,
/// then a pointer to them (into [`IpmSolver`]'s `qm`), which that thread
/// no longer touches.
#[derive(Debug, Default)]
pub(super) struct Handoff(Vec<AtomicPtr<StageMatrices>>);

impl Clone for Handoff {
    /// Fresh (null) slots: a clone's pointers would point into another
    /// solver's matrices.
    fn clone(&self) -> Self {
        Self::new(self.0.len())
    }
}

impl Handoff {
    pub(super) fn new(len: usize) -> Self {
        Self((0..len).map(|_| AtomicPtr::new(ptr::null_mut())).collect())
    }
}

impl IpmSolver {
    /// [`IpmSolver::hessians`] overlapped with the first factorisation of
    /// [`IpmSolver::newton`] (the condensed form, δ_w = 0), on two threads:
    /// the recursion runs from stage N down while the Hessians of the
    /// earlier stages are still being evaluated. Both threads take stages
    /// from N down (one counter hands each out once) and hand each over
    /// when its matrices are assembled. The solve's own thread factorises
    /// the stages as they arrive and takes a stage of its own only while the
    /// next one to factorise is not there yet; the other half, which a free
    /// worker of the pool may take, only evaluates stages. So the Hessians'
    /// front and the recursion go down together, little factorisation is
    /// left once the last Hessian is done, and a worker busy with another
    /// plan that takes the helper half lends it at most the remaining
    /// Hessians. The same values bit for bit as
    /// [`IpmSolver::hessians`] then [`IpmSolver::assemble`] and
    /// [`RiccatiKkt::factor`](crate::solver::riccati::RiccatiKkt::factor):
    /// each stage is computed by the same code, only on another thread.
    ///
    /// Only on a worker of a pool of at least two threads, with
    /// [`IpmOptions::parallel_stages`](super::IpmOptions::parallel_stages)
    /// and a problem that offers
    /// [`StagewiseProblem::hessian_workers`]; `None` otherwise (then nothing
    /// was evaluated). If no other worker takes the helper half, this
    /// thread evaluates every stage itself (the helper then finds none left):
    /// it waits only for a stage that the helper is evaluating. Returns
    /// whether the Hessians are finite and the factorisation's outcome
    /// (`None` after a failed Hessian).
    pub(super) fn hessians_pipelined(
        &mut self,
        problem: &mut impl StagewiseProblem,
    ) -> Option<(bool, Option<Result<(), KktFailure>>)> {
        let n = self.dims.len() - 1;
        if !self.options.parallel_stages
            || rayon::current_thread_index().is_none()
            || rayon::current_num_threads() < 2
            || n < PIPELINE_MIN_INTERVALS
        {
            return None;
        }
        let [mut first, mut second] = problem.hessian_workers()?;
        self.prepare_hessians();
        let slots = &self.handoff.0;
        for slot in slots {
            slot.store(ptr::null_mut(), Ordering::Relaxed);
        }
        // Stages n, n − 1, …, 0 in turn, each to one thread.
        let unclaimed = AtomicUsize::new(n + 1);
        let claim = || {
            unclaimed
                .fetch_update(Ordering::AcqRel, Ordering::Acquire, |c| c.checked_sub(1))
                .ok()
                .map(|c| c - 1)
        };
        let failed = AtomicBool::new(false);
        let (st, qm) = (Claimed::new(&mut self.st), Claimed::new(&mut self.qm));
        // Stage k's Hessian and matrices, handed over; false if not finite.
        let evaluate = |worker: &mut dyn StageHessian, k: usize| {
            // SAFETY: `claim` returned k to this thread alone, and no one
            // reads stage k before its slot is set below.
            let (s, q) = unsafe { (st.get(k), qm.get(k)) };
            if !stage_hessian(worker, s, k) {
                failed.store(true, Ordering::Release);
                return false;
            }
            assemble_stage(s, q, k, f64::INFINITY);
            slots[k].store(q, Ordering::Release);
            true
        };
        let kkt = &mut self.kkt;
        // The recursion stays on this thread (the solve's own); the half
        // that another worker may take only evaluates stages, so a worker
        // busy with another plan that takes it lends no more than that.
        let ((own_ok, factored), helper_ok) = rayon::join(
            || {
                let mut result = Ok(());
                kkt.factor_start(0.0);
                let mut k = n;
                loop {
                    let p = slots[k].load(Ordering::Acquire);
                    if !p.is_null() {
                        if result.is_ok() {
                            // SAFETY: a set slot points to stage k's finished
                            // matrices, which their thread no longer touches
                            // and which outlive this join.
                            result = kkt.factor_stage(k, unsafe { &*p });
                        }
                        if k == 0 {
                            break;
                        }
                        k -= 1;
                    } else if failed.load(Ordering::Acquire) {
                        return (false, None);
                    } else if let Some(j) = claim() {
                        if !evaluate(&mut first, j) {
                            return (false, None);
                        }
                    } else {
                        // Stage k is being evaluated by the helper.
                        std::hint::spin_loop();
                    }
                }
                (true, Some(result.and_then(|()| kkt.factor_finish())))
            },
            || {
                while let Some(k) = claim() {
                    if failed.load(Ordering::Acquire) || !evaluate(&mut second, k) {
                        return false;
                    }
                }
                true
            },
        );
        let ok = own_ok && helper_ok && !failed.load(Ordering::Acquire);
        let factored = factored.filter(|_| ok);
        self.counts.factorisations += usize::from(factored.is_some());
        Some((ok, factored))
    }
}

/// Stage k's Hessian into `s.hess` by `worker`, as [`IpmSolver::hessians`]
/// takes it (multipliers, objective factor 1); whether it is finite.
fn stage_hessian(worker: &mut dyn StageHessian, s: &mut Stage, k: usize) -> bool {
    let (z, m, hess) = s.hessian_inputs();
    worker.hessian(k, z, m, hess) && all_finite(s.hess.as_slice())
}
