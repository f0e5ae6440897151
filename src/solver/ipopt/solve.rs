//! [`IpoptSolver`]: the process-wide lock, problem lifetime and the solve.

use std::cell::Cell;
use std::sync::{Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use super::callbacks::{self, Context, UserCallback};
use super::ffi;
use super::plan::OptionPlan;
use super::problem::{Problem, check_finite, guard, max_violation};
use super::{HessianApproximation, IpoptOptions, IterationInfo, Solution, SolveStatus, WarmStart};
use crate::solver::{Nlp, SolverError};

/// Serialises every use of Ipopt in the process. Debian's sequential MUMPS
/// keeps global Fortran state and is not thread-safe: concurrent solves
/// crashed the process ("Attempt to DEALLOCATE unallocated", SIGSEGV) in 10 of
/// 10 trials with 2–8 threads, and a global mutex made them clean and
/// bit-identical to sequential runs.
static IPOPT_LOCK: Mutex<()> = Mutex::new(());

thread_local! {
    /// This thread holds [`IPOPT_LOCK`] (so a nested solve would deadlock).
    static HOLDS_LOCK: Cell<bool> = const { Cell::new(false) };
}

/// Holder of [`IPOPT_LOCK`]; clears [`HOLDS_LOCK`] on drop.
struct IpoptLock {
    _guard: MutexGuard<'static, ()>,
}

impl IpoptLock {
    fn acquire() -> Result<Self, SolverError> {
        if HOLDS_LOCK.get() {
            return Err(SolverError::NestedSolve);
        }
        // A poisoned lock only means another thread panicked while holding
        // it; the guarded state is Ipopt's, which a Rust panic cannot corrupt
        // (user panics are caught before they reach C). Recover it.
        let guard = IPOPT_LOCK.lock().unwrap_or_else(PoisonError::into_inner);
        HOLDS_LOCK.set(true);
        Ok(IpoptLock { _guard: guard })
    }
}

impl Drop for IpoptLock {
    fn drop(&mut self) {
        HOLDS_LOCK.set(false);
    }
}

/// An `IpoptProblem`, freed on drop. Create and drop it only under the lock.
struct Handle(ffi::IpoptProblem);

impl Drop for Handle {
    fn drop(&mut self) {
        // SAFETY: created by CreateIpoptProblem, freed exactly once here.
        unsafe { ffi::FreeIpoptProblem(self.0) }
    }
}

impl Handle {
    fn check(p: ffi::IpoptProblem) -> Result<Self, SolverError> {
        if p.is_null() {
            Err(SolverError::CreateProblemFailed)
        } else {
            Ok(Handle(p))
        }
    }

    /// # Safety
    /// Caller holds the Ipopt lock.
    unsafe fn create<N: Nlp + ?Sized>(p: &Problem) -> Result<Self, SolverError> {
        // Dimensions were range-checked by `Problem::new`.
        // SAFETY: Ipopt copies the bound arrays and never writes to them.
        let raw = unsafe {
            ffi::CreateIpoptProblem(
                p.n as ffi::Index,
                p.x_l.as_ptr().cast_mut(),
                p.x_u.as_ptr().cast_mut(),
                p.m as ffi::Index,
                p.g_l.as_ptr().cast_mut(),
                p.g_u.as_ptr().cast_mut(),
                p.jac_rows.len() as ffi::Index,
                p.hess_rows.len() as ffi::Index,
                0, // C-style (0-based) indices
                Some(callbacks::eval_f::<N>),
                Some(callbacks::eval_g::<N>),
                Some(callbacks::eval_grad_f::<N>),
                Some(callbacks::eval_jac_g::<N>),
                Some(callbacks::eval_h::<N>),
            )
        };
        Self::check(raw)
    }

    /// A one-variable problem that is never solved, for checking options.
    ///
    /// # Safety
    /// Caller holds the Ipopt lock.
    unsafe fn create_unsolved() -> Result<Self, SolverError> {
        let mut lower = [f64::NEG_INFINITY];
        let mut upper = [f64::INFINITY];
        // SAFETY: as in `create`; m = 0 needs no constraint callbacks.
        let raw = unsafe {
            ffi::CreateIpoptProblem(
                1,
                lower.as_mut_ptr(),
                upper.as_mut_ptr(),
                0,
                std::ptr::null_mut(),
                std::ptr::null_mut(),
                0,
                0,
                0,
                Some(callbacks::unused::eval_f),
                None,
                Some(callbacks::unused::eval_grad_f),
                None,
                None,
            )
        };
        Self::check(raw)
    }
}

/// A configured Ipopt solver. Cheap to share between threads (`Send + Sync`);
/// solves from several threads are serialised by a process-wide lock, while
/// everything outside Ipopt's run (querying and checking the NLP's bounds and
/// structure, evaluating the final point) happens outside the lock.
///
/// Do not start a solve from inside an NLP callback: that returns
/// [`SolverError::NestedSolve`].
#[derive(Debug)]
pub struct IpoptSolver {
    options: IpoptOptions,
    plan: OptionPlan,
}

impl IpoptSolver {
    /// Checks `options` — the adapter's own checks, the linear solver's
    /// availability at run time, then Ipopt's acceptance of every option on a
    /// throw-away problem — so that a bad option fails here, not mid-solve.
    pub fn new(options: IpoptOptions) -> Result<Self, SolverError> {
        let plan = OptionPlan::new(&options)?;
        {
            let _lock = IpoptLock::acquire()?;
            // SAFETY: under the lock; the handle is dropped before the lock.
            let handle = unsafe { Handle::create_unsolved()? };
            for (exact, warm) in [(true, false), (false, true)] {
                // SAFETY: live problem, under the lock.
                unsafe { plan.apply(handle.0, exact, warm)? };
            }
            drop(handle);
        }
        Ok(IpoptSolver { options, plan })
    }

    /// The options this solver was built with.
    pub fn options(&self) -> &IpoptOptions {
        &self.options
    }

    /// Solves `nlp` from its [`Nlp::initial_point`].
    ///
    /// Returns `Ok` whenever Ipopt ran to a return code, also a failing one:
    /// check [`Solution::status`] (or [`Solution::require_success`]).
    pub fn solve<N: Nlp + ?Sized>(&self, nlp: &mut N) -> Result<Solution, SolverError> {
        self.solve_with(nlp, None, None)
    }

    /// Like [`Self::solve`], calling `callback` once per iteration; returning
    /// `false` stops Ipopt (status `User_Requested_Stop`).
    pub fn solve_with_callback<N: Nlp + ?Sized>(
        &self,
        nlp: &mut N,
        callback: &mut dyn FnMut(&IterationInfo) -> bool,
    ) -> Result<Solution, SolverError> {
        self.solve_with(nlp, None, Some(callback))
    }

    /// Warm start: solves `nlp` from the primal and dual values in `start`
    /// (e.g. `previous.warm_start()`), with `warm_start_init_point yes` and
    /// the settings of [`IpoptOptions::warm_start`].
    pub fn solve_warm<N: Nlp + ?Sized>(
        &self,
        nlp: &mut N,
        start: &WarmStart,
    ) -> Result<Solution, SolverError> {
        self.solve_with(nlp, Some(start), None)
    }

    /// The general entry point: optional warm start and optional per-iteration
    /// callback (see [`Self::solve_warm`] and [`Self::solve_with_callback`]).
    pub fn solve_with<N: Nlp + ?Sized>(
        &self,
        nlp: &mut N,
        start: Option<&WarmStart>,
        callback: Option<&mut dyn FnMut(&IterationInfo) -> bool>,
    ) -> Result<Solution, SolverError> {
        if HOLDS_LOCK.get() {
            return Err(SolverError::NestedSolve);
        }
        let deadline = self
            .plan
            .max_wall_time()
            .and_then(|budget| Instant::now().checked_add(budget));
        // Outside the lock: query and validate the NLP's static data.
        let want_exact = self.options.hessian == HessianApproximation::Exact;
        let problem = Problem::new(&*nlp, want_exact, start)?;
        let (n, m) = (problem.n, problem.m);
        let mut x = problem.x0.clone();
        let mut g = vec![0.0; m];
        let mut obj = f64::NAN;
        let (mut lambda, mut z_l, mut z_u) = match start {
            Some(w) => (
                w.constraint_multipliers.clone(),
                w.lower_bound_multipliers.clone(),
                w.upper_bound_multipliers.clone(),
            ),
            None => (vec![0.0; m], vec![0.0; n], vec![0.0; n]),
        };
        let mut ctx = Context {
            nlp,
            problem: &problem,
            callback: callback.map(|c| c as UserCallback<'_>),
            callback_time: Duration::ZERO,
            iterations: 0,
            error: None,
            deadline,
            out_of_time: false,
        };

        let waiting = Instant::now();
        let lock = IpoptLock::acquire()?;
        let lock_wait = waiting.elapsed();
        let started = Instant::now();
        let code = {
            // SAFETY: under the lock; `handle` is dropped at the end of this
            // block, before the lock. All arrays outlive the IpoptSolve call
            // and have the sizes declared to Ipopt; `ctx` is only accessed by
            // the callbacks during it.
            unsafe {
                let handle = Handle::create::<N>(&problem)?;
                self.plan
                    .apply(handle.0, problem.exact_hessian, start.is_some())?;
                self.plan.open_log(handle.0)?;
                ffi::SetIntermediateCallback(handle.0, Some(callbacks::intermediate::<N>));
                ffi::IpoptSolve(
                    handle.0,
                    x.as_mut_ptr(),
                    g.as_mut_ptr(),
                    &mut obj,
                    lambda.as_mut_ptr(),
                    z_l.as_mut_ptr(),
                    z_u.as_mut_ptr(),
                    (&raw mut ctx).cast(),
                )
            }
        };
        let wall = started.elapsed();
        drop(lock);

        let Context {
            nlp,
            callback_time,
            iterations,
            error,
            out_of_time,
            ..
        } = ctx;
        if let Some(e) = error {
            return Err(e);
        }
        let status = match SolveStatus::from_code(code) {
            // Our intermediate callback's stop is the budget's, not the user's.
            SolveStatus::UserRequestedStop if out_of_time => SolveStatus::MaximumWallTimeExceeded,
            status => status,
        };
        if status == SolveStatus::InvalidOption {
            return Err(SolverError::InconsistentOptions);
        }

        // Outside the lock: f and g at the returned x, so that the reported
        // values belong to `x` whatever stage Ipopt stopped at.
        let objective = match guard("objective", || nlp.objective(&x, true))? {
            Some(f) => {
                check_finite("objective", &[f])?;
                f
            }
            None => f64::NAN,
        };
        let constraint_violation = if guard("constraints", || nlp.constraints(&x, false, &mut g))? {
            check_finite("constraints", &g)?;
            max_violation(&g, &problem.g_l, &problem.g_u)
        } else {
            g.fill(f64::NAN);
            f64::NAN
        };
        let bound_violation = max_violation(&x, &problem.x_l, &problem.x_u);

        let wall_seconds = wall.as_secs_f64();
        let callback_seconds = callback_time.as_secs_f64();
        Ok(Solution {
            status,
            x,
            constraint_multipliers: lambda,
            lower_bound_multipliers: z_l,
            upper_bound_multipliers: z_u,
            objective,
            constraint_values: g,
            constraint_violation,
            bound_violation,
            iterations,
            hessian: if problem.exact_hessian {
                HessianApproximation::Exact
            } else {
                HessianApproximation::LimitedMemory
            },
            ipopt_seconds: (wall_seconds - callback_seconds).max(0.0),
            callback_seconds,
            wall_seconds,
            lock_wait_seconds: lock_wait.as_secs_f64(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_poisoned_lock_is_recovered() {
        let _ = std::thread::spawn(|| {
            let _guard = IPOPT_LOCK.lock().unwrap_or_else(PoisonError::into_inner);
            panic!("poison the Ipopt lock on purpose");
        })
        .join();
        assert!(IPOPT_LOCK.is_poisoned());
        let lock = IpoptLock::acquire().expect("a poisoned lock must be recovered");
        assert!(HOLDS_LOCK.get());
        assert!(matches!(
            IpoptLock::acquire(),
            Err(SolverError::NestedSolve)
        ));
        drop(lock);
        assert!(!HOLDS_LOCK.get());
    }
}
