//! Checked, C-ready form of [`IpoptOptions`], built once by
//! [`IpoptSolver::new`](super::IpoptSolver::new) and applied to every problem.

use std::ffi::CString;
use std::path::PathBuf;
use std::time::Duration;

use super::ffi;
use super::linear_solver::hsl_routines_available;
use super::options::{HSL_VALUES, MANAGED};
use super::{IpoptOptions, OptionValue};
use crate::solver::SolverError;

enum Value {
    Str(CString),
    Int(ffi::Int),
    Num(f64),
}

struct Entry {
    name: CString,
    value: Value,
}

/// Options in the order they are set; all names and values already checked
/// by the adapter (Ipopt's own check happens when they are applied).
pub(super) struct OptionPlan {
    common: Vec<Entry>,
    cold: Vec<Entry>,
    warm: Vec<Entry>,
    hessian_exact: Entry,
    hessian_limited_memory: Entry,
    log_file: Option<(CString, PathBuf, ffi::Int)>,
    /// [`IpoptOptions::max_wall_time`], checked.
    max_wall_time: Option<Duration>,
}

impl std::fmt::Debug for OptionPlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OptionPlan")
            .field("options", &(self.common.len() + 1))
            .finish_non_exhaustive()
    }
}

fn invalid(name: &str, reason: impl Into<String>) -> SolverError {
    SolverError::InvalidOption {
        name: name.to_owned(),
        reason: reason.into(),
    }
}

fn cstring(name: &str, s: &str) -> Result<CString, SolverError> {
    CString::new(s).map_err(|_| invalid(name, "contains a NUL byte"))
}

fn positive(name: &str, v: f64) -> Result<f64, SolverError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(name, format!("must be finite and > 0, got {v}")))
    }
}

impl IpoptOptions {
    /// [`IpoptOptions::max_wall_time`] (s), checked as a solve checks it.
    ///
    /// # Errors
    /// [`SolverError::InvalidOption`] unless it is finite and > 0.
    pub(crate) fn checked_max_wall_time(&self) -> Result<Option<f64>, SolverError> {
        self.max_wall_time
            .map(|s| positive("max_wall_time", s))
            .transpose()
    }
}

fn int(name: &str, v: u32) -> Result<ffi::Int, SolverError> {
    ffi::Int::try_from(v).map_err(|_| invalid(name, format!("{v} does not fit Ipopt's int")))
}

fn level(name: &str, v: u8) -> Result<ffi::Int, SolverError> {
    if v <= 12 {
        Ok(ffi::Int::from(v))
    } else {
        Err(invalid(name, format!("must be 0..=12, got {v}")))
    }
}

fn entry(name: &str, value: Value) -> Entry {
    Entry {
        name: CString::new(name).expect("adapter option names have no NUL"),
        value,
    }
}

fn str_entry(name: &str, value: &str) -> Entry {
    entry(
        name,
        Value::Str(CString::new(value).expect("adapter option values have no NUL")),
    )
}

impl OptionPlan {
    /// Checks `options` (values, linear solver availability, passthrough
    /// names) and converts them.
    pub(super) fn new(o: &IpoptOptions) -> Result<Self, SolverError> {
        o.linear_solver.check_available()?;
        let mut common = vec![
            str_entry("sb", "yes"),
            str_entry("option_file_name", ""),
            entry(
                "print_level",
                Value::Int(level("print_level", o.print_level)?),
            ),
            entry("tol", Value::Num(positive("tol", o.tol)?)),
            entry(
                "acceptable_tol",
                Value::Num(positive("acceptable_tol", o.acceptable_tol)?),
            ),
            entry("max_iter", Value::Int(int("max_iter", o.max_iter)?)),
            entry(
                "max_cpu_time",
                Value::Num(positive("max_cpu_time", o.max_cpu_time)?),
            ),
            entry(
                "limited_memory_max_history",
                Value::Int(int(
                    "limited_memory_max_history",
                    o.limited_memory_max_history,
                )?),
            ),
            str_entry("mu_strategy", o.mu_strategy.ipopt_name()),
            str_entry("linear_solver", o.linear_solver.ipopt_name()),
        ];
        for (name, value) in &o.extra {
            common.push(Self::passthrough(name, value)?);
        }

        let w = &o.warm_start;
        let mut warm = vec![str_entry("warm_start_init_point", "yes")];
        for (name, value) in [
            ("warm_start_bound_push", w.bound_push),
            ("warm_start_bound_frac", w.bound_frac),
            ("warm_start_slack_bound_push", w.slack_bound_push),
            ("warm_start_slack_bound_frac", w.slack_bound_frac),
            ("warm_start_mult_bound_push", w.mult_bound_push),
        ] {
            warm.push(entry(name, Value::Num(positive(name, value)?)));
        }
        if let Some(mu) = w.mu_init {
            warm.push(entry("mu_init", Value::Num(positive("mu_init", mu)?)));
        }

        let log_file = match &o.log_file {
            None => None,
            Some(path) => {
                let c = path
                    .to_str()
                    .and_then(|s| CString::new(s).ok())
                    .ok_or_else(|| {
                        invalid(
                            "output_file",
                            "log file path must be UTF-8 without NUL bytes",
                        )
                    })?;
                let lvl = level("file_print_level", o.log_file_print_level)?;
                Some((c, path.clone(), lvl))
            }
        };

        // A budget beyond Duration's range is no budget.
        let max_wall_time = o
            .checked_max_wall_time()?
            .and_then(|s| Duration::try_from_secs_f64(s).ok());

        Ok(OptionPlan {
            common,
            cold: vec![str_entry("warm_start_init_point", "no")],
            warm,
            hessian_exact: str_entry("hessian_approximation", "exact"),
            hessian_limited_memory: str_entry("hessian_approximation", "limited-memory"),
            log_file,
            max_wall_time,
        })
    }

    /// The wall-time budget of a solve ([`IpoptOptions::max_wall_time`]).
    pub(super) fn max_wall_time(&self) -> Option<Duration> {
        self.max_wall_time
    }

    fn passthrough(name: &str, value: &OptionValue) -> Result<Entry, SolverError> {
        let name_ok = !name.is_empty()
            && name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'.');
        if !name_ok {
            return Err(invalid(
                name,
                "an Ipopt option name is a non-empty word of letters, digits and '_'",
            ));
        }
        if let Some((_, field)) = MANAGED.iter().find(|(n, _)| *n == name) {
            return Err(invalid(
                name,
                format!("set by the adapter's typed options; use {field} instead"),
            ));
        }
        let value = match value {
            OptionValue::Str(s) => {
                for (opt, val, routines) in HSL_VALUES {
                    if *opt == name && s == val {
                        hsl_routines_available(routines).map_err(|why| {
                            invalid(
                                name,
                                format!(
                                    "value \"{s}\" needs HSL routines: {why} (Debian's Ipopt \
                                     3.11 would stop or kill the process); choose another value"
                                ),
                            )
                        })?;
                    }
                }
                Value::Str(cstring(name, s)?)
            }
            OptionValue::Int(i) => Value::Int(*i),
            OptionValue::Num(x) if x.is_finite() => Value::Num(*x),
            OptionValue::Num(x) => {
                return Err(invalid(
                    name,
                    format!("value {x} is not finite; Ipopt reads |value| >= 1e19 as infinite"),
                ));
            }
        };
        Ok(Entry {
            name: cstring(name, name)?,
            value,
        })
    }

    /// Sets all options for a solve on `problem`; `exact_hessian` is the
    /// `hessian_approximation` chosen for this NLP.
    ///
    /// # Safety
    /// `problem` must be a live problem and the caller must hold the Ipopt lock.
    pub(super) unsafe fn apply(
        &self,
        problem: ffi::IpoptProblem,
        exact_hessian: bool,
        warm: bool,
    ) -> Result<(), SolverError> {
        let mode = if warm { &self.warm } else { &self.cold };
        let hess = if exact_hessian {
            &self.hessian_exact
        } else {
            &self.hessian_limited_memory
        };
        for e in self
            .common
            .iter()
            .chain(std::iter::once(hess))
            .chain(mode.iter())
        {
            // SAFETY: the caller guarantees `problem`; Ipopt copies both
            // strings into std::string and does not write through the pointers.
            let ok = unsafe {
                let key = e.name.as_ptr().cast_mut();
                match &e.value {
                    Value::Str(v) => ffi::AddIpoptStrOption(problem, key, v.as_ptr().cast_mut()),
                    Value::Int(v) => ffi::AddIpoptIntOption(problem, key, *v),
                    Value::Num(v) => ffi::AddIpoptNumOption(problem, key, *v),
                }
            };
            if ok == ffi::Bool::default() {
                return Err(SolverError::OptionRejected {
                    name: e.name.to_string_lossy().into_owned(),
                    value: match &e.value {
                        Value::Str(v) => format!("\"{}\"", v.to_string_lossy()),
                        Value::Int(v) => v.to_string(),
                        Value::Num(v) => format!("{v:e}"),
                    },
                });
            }
        }
        Ok(())
    }

    /// Opens the log file, if one was requested.
    ///
    /// # Safety
    /// As for [`Self::apply`].
    pub(super) unsafe fn open_log(&self, problem: ffi::IpoptProblem) -> Result<(), SolverError> {
        if let Some((c, path, lvl)) = &self.log_file {
            // SAFETY: see `apply`.
            let ok = unsafe { ffi::OpenIpoptOutputFile(problem, c.as_ptr().cast_mut(), *lvl) };
            if ok == ffi::Bool::default() {
                return Err(SolverError::LogFile { path: path.clone() });
            }
        }
        Ok(())
    }
}
