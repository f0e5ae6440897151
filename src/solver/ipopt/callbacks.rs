//! `extern "C"` trampolines from Ipopt into the user's [`Nlp`].
//!
//! Every call into user code is timed and wrapped in `catch_unwind`; a panic
//! or a non-finite output is stored in [`Context::error`], the callback
//! returns false, every later callback returns false without calling user
//! code, and the next intermediate callback stops Ipopt. Nothing unwinds
//! through C.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

use super::ffi::{Bool, Index, Number, UserDataPtr};
use super::problem::{Problem, check_finite, panic_message};
use super::{AlgorithmPhase, IterationInfo};
use crate::solver::{Nlp, SolverError};

/// The intermediate callback type handed to the solve.
pub(super) type UserCallback<'a> = &'a mut dyn FnMut(&IterationInfo) -> bool;

/// What the trampolines reach through Ipopt's `user_data` pointer.
pub(super) struct Context<'a, N: Nlp + ?Sized> {
    pub nlp: &'a mut N,
    pub problem: &'a Problem,
    pub callback: Option<UserCallback<'a>>,
    /// Time spent in user code (NLP methods and the intermediate callback).
    pub callback_time: Duration,
    /// Last iteration count Ipopt reported.
    pub iterations: usize,
    /// First failure of user code; set once, ends the solve.
    pub error: Option<SolverError>,
    /// When the wall-time budget runs out ([`super::IpoptOptions::max_wall_time`]).
    pub deadline: Option<Instant>,
    /// The intermediate callback stopped Ipopt because of `deadline`.
    pub out_of_time: bool,
}

// `Bool` is `int` in Ipopt 3.11 and C `bool` in 3.14; `From<bool>` and
// `Default` (false / 0) work for both.
fn to_bool(b: bool) -> Bool {
    Bool::from(b)
}

fn from_bool(b: Bool) -> bool {
    b != Bool::default()
}

/// Runs `f` timed and unwind-safe; records its error (if any) and maps the
/// outcome to Ipopt's Bool.
fn guarded(
    time: &mut Duration,
    error: &mut Option<SolverError>,
    name: &'static str,
    f: impl FnOnce() -> Result<bool, SolverError>,
) -> Bool {
    if error.is_some() {
        return to_bool(false);
    }
    let start = Instant::now();
    let outcome = catch_unwind(AssertUnwindSafe(f));
    *time += start.elapsed();
    match outcome {
        Ok(Ok(ok)) => to_bool(ok),
        Ok(Err(e)) => {
            *error = Some(e);
            to_bool(false)
        }
        Err(payload) => {
            *error = Some(SolverError::CallbackPanicked {
                callback: name,
                message: panic_message(payload.as_ref()),
            });
            to_bool(false)
        }
    }
}

/// [`guarded`] for the callbacks that fill an output array: `fill` writes
/// `out` (false: the NLP could not evaluate at x), then every entry must be
/// finite.
fn guarded_fill(
    time: &mut Duration,
    error: &mut Option<SolverError>,
    name: &'static str,
    out: &mut [f64],
    fill: impl FnOnce(&mut [f64]) -> bool,
) -> Bool {
    guarded(time, error, name, || {
        if !fill(out) {
            return Ok(false);
        }
        check_finite(name, out)?;
        Ok(true)
    })
}

/// # Safety
/// `user_data` is the `Context<N>` passed to `IpoptSolve`, alive and not
/// otherwise borrowed for the duration of the callback.
unsafe fn context<'c, 'a, N: Nlp + ?Sized>(user_data: UserDataPtr) -> &'c mut Context<'a, N> {
    // SAFETY: guaranteed by the caller.
    unsafe { &mut *user_data.cast::<Context<'a, N>>() }
}

/// # Safety
/// `p` is null or points to `len` readable f64.
unsafe fn input<'s>(p: *const Number, len: usize) -> Option<&'s [f64]> {
    if len == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: guaranteed by the caller.
        Some(unsafe { std::slice::from_raw_parts(p, len) })
    }
}

/// # Safety
/// `p` is null or points to `len` writable f64 not aliased elsewhere.
unsafe fn output<'s>(p: *mut Number, len: usize) -> Option<&'s mut [f64]> {
    if len == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: guaranteed by the caller.
        Some(unsafe { std::slice::from_raw_parts_mut(p, len) })
    }
}

/// Copies a precomputed sparsity structure into Ipopt's arrays.
///
/// # Safety
/// `i_row`, `j_col` are null or point to `rows.len()` writable Index.
unsafe fn copy_structure(
    rows: &[Index],
    cols: &[Index],
    i_row: *mut Index,
    j_col: *mut Index,
) -> Bool {
    if rows.is_empty() {
        return to_bool(true);
    }
    if i_row.is_null() || j_col.is_null() {
        return to_bool(false);
    }
    // SAFETY: guaranteed by the caller; sources and targets do not overlap.
    unsafe {
        std::ptr::copy_nonoverlapping(rows.as_ptr(), i_row, rows.len());
        std::ptr::copy_nonoverlapping(cols.as_ptr(), j_col, cols.len());
    }
    to_bool(true)
}

pub(super) unsafe extern "C" fn eval_f<N: Nlp + ?Sized>(
    _n: Index,
    x: *mut Number,
    new_x: Bool,
    obj_value: *mut Number,
    user_data: UserDataPtr,
) -> Bool {
    // SAFETY: Ipopt passes our Context and arrays of the declared sizes.
    let ctx = unsafe { context::<N>(user_data) };
    let (Some(x), false) = (unsafe { input(x, ctx.problem.n) }, obj_value.is_null()) else {
        return to_bool(false);
    };
    let nlp = &mut *ctx.nlp;
    guarded(&mut ctx.callback_time, &mut ctx.error, "objective", || {
        match nlp.objective(x, from_bool(new_x)) {
            None => Ok(false),
            Some(f) => {
                check_finite("objective", &[f])?;
                // SAFETY: checked non-null above; Ipopt owns the target.
                unsafe { *obj_value = f };
                Ok(true)
            }
        }
    })
}

pub(super) unsafe extern "C" fn eval_grad_f<N: Nlp + ?Sized>(
    _n: Index,
    x: *mut Number,
    new_x: Bool,
    grad_f: *mut Number,
    user_data: UserDataPtr,
) -> Bool {
    // SAFETY: as in `eval_f`.
    let ctx = unsafe { context::<N>(user_data) };
    let n = ctx.problem.n;
    let (Some(x), Some(grad)) = (unsafe { input(x, n) }, unsafe { output(grad_f, n) }) else {
        return to_bool(false);
    };
    let nlp = &mut *ctx.nlp;
    guarded_fill(
        &mut ctx.callback_time,
        &mut ctx.error,
        "gradient",
        grad,
        |grad| nlp.gradient(x, from_bool(new_x), grad),
    )
}

pub(super) unsafe extern "C" fn eval_g<N: Nlp + ?Sized>(
    _n: Index,
    x: *mut Number,
    new_x: Bool,
    _m: Index,
    g: *mut Number,
    user_data: UserDataPtr,
) -> Bool {
    // SAFETY: as in `eval_f`.
    let ctx = unsafe { context::<N>(user_data) };
    let (n, m) = (ctx.problem.n, ctx.problem.m);
    let (Some(x), Some(g)) = (unsafe { input(x, n) }, unsafe { output(g, m) }) else {
        return to_bool(false);
    };
    let nlp = &mut *ctx.nlp;
    guarded_fill(
        &mut ctx.callback_time,
        &mut ctx.error,
        "constraints",
        g,
        |g| nlp.constraints(x, from_bool(new_x), g),
    )
}

pub(super) unsafe extern "C" fn eval_jac_g<N: Nlp + ?Sized>(
    _n: Index,
    x: *mut Number,
    new_x: Bool,
    _m: Index,
    _nele_jac: Index,
    i_row: *mut Index,
    j_col: *mut Index,
    values: *mut Number,
    user_data: UserDataPtr,
) -> Bool {
    // SAFETY: as in `eval_f`.
    let ctx = unsafe { context::<N>(user_data) };
    let p = ctx.problem;
    if values.is_null() {
        // Structure request: answered from the validated copy.
        // SAFETY: Ipopt passes arrays of nele_jac == p.jac_rows.len().
        return unsafe { copy_structure(&p.jac_rows, &p.jac_cols, i_row, j_col) };
    }
    let (Some(x), Some(v)) = (unsafe { input(x, p.n) }, unsafe {
        output(values, p.jac_rows.len())
    }) else {
        return to_bool(false);
    };
    let nlp = &mut *ctx.nlp;
    guarded_fill(
        &mut ctx.callback_time,
        &mut ctx.error,
        "jacobian_values",
        v,
        |v| nlp.jacobian_values(x, from_bool(new_x), v),
    )
}

/// Always registered (Ipopt 3.11 refuses a NULL Hessian callback even in
/// limited-memory mode); returns false unless the exact Hessian is in use.
pub(super) unsafe extern "C" fn eval_h<N: Nlp + ?Sized>(
    _n: Index,
    x: *mut Number,
    new_x: Bool,
    obj_factor: Number,
    _m: Index,
    lambda: *mut Number,
    new_lambda: Bool,
    _nele_hess: Index,
    i_row: *mut Index,
    j_col: *mut Index,
    values: *mut Number,
    user_data: UserDataPtr,
) -> Bool {
    // SAFETY: as in `eval_f`.
    let ctx = unsafe { context::<N>(user_data) };
    let p = ctx.problem;
    if !p.exact_hessian {
        return to_bool(false);
    }
    if values.is_null() {
        // SAFETY: Ipopt passes arrays of nele_hess == p.hess_rows.len().
        return unsafe { copy_structure(&p.hess_rows, &p.hess_cols, i_row, j_col) };
    }
    let (Some(x), Some(lambda), Some(v)) = (
        unsafe { input(x, p.n) },
        unsafe { input(lambda, p.m) },
        unsafe { output(values, p.hess_rows.len()) },
    ) else {
        return to_bool(false);
    };
    let nlp = &mut *ctx.nlp;
    guarded_fill(
        &mut ctx.callback_time,
        &mut ctx.error,
        "hessian_values",
        v,
        |v| {
            nlp.hessian_values(
                x,
                from_bool(new_x),
                obj_factor,
                lambda,
                from_bool(new_lambda),
                v,
            )
        },
    )
}

/// Always registered: counts iterations, stops Ipopt once user code has
/// failed or the wall-time budget is spent, and forwards to the user's callback.
pub(super) unsafe extern "C" fn intermediate<N: Nlp + ?Sized>(
    alg_mod: Index,
    iter_count: Index,
    obj_value: Number,
    inf_pr: Number,
    inf_du: Number,
    mu: Number,
    d_norm: Number,
    regularization_size: Number,
    alpha_du: Number,
    alpha_pr: Number,
    ls_trials: Index,
    user_data: UserDataPtr,
) -> Bool {
    // SAFETY: as in `eval_f`.
    let ctx = unsafe { context::<N>(user_data) };
    ctx.iterations = usize::try_from(iter_count).unwrap_or(0);
    if ctx.error.is_some() {
        return to_bool(false);
    }
    // Checked before the user's callback, so that a slow callback cannot
    // hide the budget; `Instant::now` does not allocate.
    if ctx.deadline.is_some_and(|d| Instant::now() >= d) {
        ctx.out_of_time = true;
        return to_bool(false);
    }
    let Some(callback) = ctx.callback.as_mut() else {
        return to_bool(true);
    };
    let info = IterationInfo {
        phase: if alg_mod == 0 {
            AlgorithmPhase::Regular
        } else {
            AlgorithmPhase::Restoration
        },
        iteration: ctx.iterations,
        objective: obj_value,
        primal_infeasibility: inf_pr,
        dual_infeasibility: inf_du,
        mu,
        step_norm: d_norm,
        regularization: regularization_size,
        alpha_dual: alpha_du,
        alpha_primal: alpha_pr,
        line_search_trials: usize::try_from(ls_trials).unwrap_or(0),
    };
    guarded(
        &mut ctx.callback_time,
        &mut ctx.error,
        "intermediate",
        || Ok(callback(&info)),
    )
}

/// Callbacks of the throw-away problem on which `IpoptSolver::new` lets Ipopt
/// check the options; Ipopt never calls them because that problem is never
/// solved.
pub(super) mod unused {
    use super::*;

    pub unsafe extern "C" fn eval_f(
        _: Index,
        _: *mut Number,
        _: Bool,
        _: *mut Number,
        _: UserDataPtr,
    ) -> Bool {
        to_bool(false)
    }

    pub unsafe extern "C" fn eval_grad_f(
        _: Index,
        _: *mut Number,
        _: Bool,
        _: *mut Number,
        _: UserDataPtr,
    ) -> Bool {
        to_bool(false)
    }
}
