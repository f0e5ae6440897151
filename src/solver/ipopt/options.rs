//! Typed Ipopt options with documented defaults, and a checked passthrough
//! for every other Ipopt option.

use std::path::PathBuf;

use super::LinearSolver;

/// How Ipopt obtains the Hessian of the Lagrangian.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum HessianApproximation {
    /// Exact second derivatives from [`Nlp::hessian_values`](crate::solver::Nlp::hessian_values)
    /// (`hessian_approximation exact`). An NLP without a Hessian
    /// (`has_hessian() == false`) is solved with [`Self::LimitedMemory`].
    #[default]
    Exact,
    /// L-BFGS quasi-Newton (`hessian_approximation limited-memory`).
    LimitedMemory,
}

impl HessianApproximation {
    /// Ipopt's value of `hessian_approximation`.
    pub fn ipopt_name(self) -> &'static str {
        match self {
            HessianApproximation::Exact => "exact",
            HessianApproximation::LimitedMemory => "limited-memory",
        }
    }

    /// The inverse of [`Self::ipopt_name`]: `exact` or `limited-memory`.
    pub fn from_ipopt_name(name: &str) -> Option<Self> {
        match name.trim() {
            "exact" => Some(HessianApproximation::Exact),
            "limited-memory" => Some(HessianApproximation::LimitedMemory),
            _ => None,
        }
    }
}

/// Ipopt's barrier parameter update (`mu_strategy`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum MuStrategy {
    /// Fiacco–McCormick monotone decrease (Ipopt's default).
    #[default]
    Monotone,
    /// Adaptive update (often fewer iterations, less robust).
    Adaptive,
}

impl MuStrategy {
    /// Ipopt's value of `mu_strategy`.
    pub fn ipopt_name(self) -> &'static str {
        match self {
            MuStrategy::Monotone => "monotone",
            MuStrategy::Adaptive => "adaptive",
        }
    }
}

/// Settings used only by warm-started solves
/// ([`IpoptSolver::solve_warm`](super::IpoptSolver::solve_warm)), which also
/// set `warm_start_init_point yes`. Defaults are Ipopt's; [`Self::tight`] is
/// the usual recipe for re-solving a slightly changed problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WarmStartOptions {
    /// `warm_start_bound_push` (default 1e-3): how far x is pushed inside its bounds.
    pub bound_push: f64,
    /// `warm_start_bound_frac` (default 1e-3).
    pub bound_frac: f64,
    /// `warm_start_slack_bound_push` (default 1e-3).
    pub slack_bound_push: f64,
    /// `warm_start_slack_bound_frac` (default 1e-3).
    pub slack_bound_frac: f64,
    /// `warm_start_mult_bound_push` (default 1e-3): minimum bound multiplier.
    pub mult_bound_push: f64,
    /// `mu_init` for warm solves; `None` keeps Ipopt's (0.1, which largely
    /// undoes a warm start). Overrides a passthrough `mu_init`.
    pub mu_init: Option<f64>,
}

impl Default for WarmStartOptions {
    fn default() -> Self {
        WarmStartOptions {
            bound_push: 1e-3,
            bound_frac: 1e-3,
            slack_bound_push: 1e-3,
            slack_bound_frac: 1e-3,
            mult_bound_push: 1e-3,
            mu_init: None,
        }
    }
}

impl WarmStartOptions {
    /// Pushes of 1e-6 and `mu_init` 1e-4, for re-solving a changed problem
    /// from a previous optimum: it is close but not optimal for the new
    /// problem, so small pushes keep its active set and a moderate μ lets it move.
    pub fn for_resolve() -> Self {
        WarmStartOptions {
            bound_push: 1e-6,
            bound_frac: 1e-6,
            slack_bound_push: 1e-6,
            slack_bound_frac: 1e-6,
            mult_bound_push: 1e-6,
            mu_init: Some(1e-4),
        }
    }

    /// Pushes of 1e-9 and `mu_init` 1e-6: keeps a near-optimal start (and its
    /// active set) almost unchanged.
    pub fn tight() -> Self {
        WarmStartOptions {
            bound_push: 1e-9,
            bound_frac: 1e-9,
            slack_bound_push: 1e-9,
            slack_bound_frac: 1e-9,
            mult_bound_push: 1e-9,
            mu_init: Some(1e-6),
        }
    }
}

/// The value of a passthrough option; the variant must match the option's
/// type in Ipopt (string, integer or number), else Ipopt rejects it.
#[derive(Debug, Clone, PartialEq)]
pub enum OptionValue {
    /// A string option (`AddIpoptStrOption`).
    Str(String),
    /// An integer option (`AddIpoptIntOption`).
    Int(i32),
    /// A real option (`AddIpoptNumOption`).
    Num(f64),
}

impl std::fmt::Display for OptionValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OptionValue::Str(s) => write!(f, "\"{s}\""),
            OptionValue::Int(i) => write!(f, "{i}"),
            OptionValue::Num(x) => write!(f, "{x:e}"),
        }
    }
}

/// Ipopt options. Every field maps to the Ipopt option of the same name; the
/// defaults below are applied explicitly on every solve so that results do not
/// depend on Ipopt's build or on files in the working directory.
///
/// Always set by the adapter, not configurable: `sb yes` (no banner) and
/// `option_file_name ""` (a stray `ipopt.opt` in the working directory, which
/// Ipopt would otherwise read silently, cannot change results).
#[derive(Debug, Clone, PartialEq)]
pub struct IpoptOptions {
    /// Desired relative convergence tolerance `tol` (default 1e-8).
    pub tol: f64,
    /// `acceptable_tol` (default 1e-6): reached for `acceptable_iter` (15)
    /// iterations, it ends the solve with `Solved_To_Acceptable_Level`.
    pub acceptable_tol: f64,
    /// Maximum number of iterations `max_iter` (default 3000).
    pub max_iter: u32,
    /// `max_cpu_time` in s (default 1e6, Ipopt's). Ipopt 3.11 measures CPU
    /// time of the whole *process* (all threads), so under parallel load it
    /// runs out faster than wall time; 3.11 has no `max_wall_time`.
    pub max_cpu_time: f64,
    /// Wall-time budget of one solve, s (default `None`: no budget). The
    /// adapter checks it itself, in the intermediate callback Ipopt calls once
    /// per iteration (3.11 has no wall-clock limit), from the start of the
    /// solve call (the wait for the process-wide lock included): once it is
    /// spent the solve stops with
    /// [`SolveStatus::MaximumWallTimeExceeded`](super::SolveStatus::MaximumWallTimeExceeded)
    /// and the last iterate. A solve may overrun it by one iteration. Must be
    /// finite and > 0.
    pub max_wall_time: Option<f64>,
    /// Console verbosity `print_level` 0..=12 (default 0: silent). Output goes
    /// to the process's stdout.
    pub print_level: u8,
    /// `hessian_approximation` (default [`HessianApproximation::Exact`]).
    pub hessian: HessianApproximation,
    /// `limited_memory_max_history` (default 6): L-BFGS pairs kept.
    pub limited_memory_max_history: u32,
    /// `mu_strategy` (default [`MuStrategy::Monotone`]).
    pub mu_strategy: MuStrategy,
    /// `linear_solver` (default [`LinearSolver::Mumps`]), checked at run time
    /// by [`IpoptSolver::new`](super::IpoptSolver::new).
    pub linear_solver: LinearSolver,
    /// Settings for warm-started solves (default: Ipopt's).
    pub warm_start: WarmStartOptions,
    /// Write Ipopt's log to this file (`output_file`; overwritten by every
    /// solve). Default `None`. If it cannot be opened, each solve returns
    /// [`SolverError::LogFile`](crate::solver::SolverError::LogFile).
    pub log_file: Option<PathBuf>,
    /// `file_print_level` of [`Self::log_file`] 0..=12 (default 5, Ipopt's).
    pub log_file_print_level: u8,
    /// Any other Ipopt option, applied after the typed ones. Checked by
    /// [`IpoptSolver::new`](super::IpoptSolver::new): names that a typed field
    /// controls are refused, and Ipopt itself must accept name and value
    /// (when it does not, Ipopt also prints its reason to stdout).
    pub extra: Vec<(String, OptionValue)>,
}

impl Default for IpoptOptions {
    fn default() -> Self {
        IpoptOptions {
            tol: 1e-8,
            acceptable_tol: 1e-6,
            max_iter: 3000,
            max_cpu_time: 1e6,
            max_wall_time: None,
            print_level: 0,
            hessian: HessianApproximation::Exact,
            limited_memory_max_history: 6,
            mu_strategy: MuStrategy::Monotone,
            linear_solver: LinearSolver::Mumps,
            warm_start: WarmStartOptions::default(),
            log_file: None,
            log_file_print_level: 5,
            extra: Vec::new(),
        }
    }
}

impl IpoptOptions {
    /// Sets a string passthrough option (replacing an earlier value of `name`).
    pub fn set_str(&mut self, name: &str, value: &str) -> &mut Self {
        self.set(name, OptionValue::Str(value.to_owned()))
    }

    /// Sets an integer passthrough option.
    pub fn set_int(&mut self, name: &str, value: i32) -> &mut Self {
        self.set(name, OptionValue::Int(value))
    }

    /// Sets a real passthrough option.
    pub fn set_num(&mut self, name: &str, value: f64) -> &mut Self {
        self.set(name, OptionValue::Num(value))
    }

    fn set(&mut self, name: &str, value: OptionValue) -> &mut Self {
        match self.extra.iter_mut().find(|(n, _)| n == name) {
            Some(entry) => entry.1 = value,
            None => self.extra.push((name.to_owned(), value)),
        }
        self
    }
}

/// Options the typed fields (or the adapter itself) control, with the field
/// to use instead.
pub(super) const MANAGED: &[(&str, &str)] = &[
    ("sb", "(always `yes`)"),
    ("option_file_name", "(always \"\", so no ipopt.opt is read)"),
    ("print_level", "IpoptOptions::print_level"),
    ("tol", "IpoptOptions::tol"),
    ("acceptable_tol", "IpoptOptions::acceptable_tol"),
    ("max_iter", "IpoptOptions::max_iter"),
    ("max_cpu_time", "IpoptOptions::max_cpu_time"),
    ("hessian_approximation", "IpoptOptions::hessian"),
    (
        "limited_memory_max_history",
        "IpoptOptions::limited_memory_max_history",
    ),
    ("mu_strategy", "IpoptOptions::mu_strategy"),
    ("linear_solver", "IpoptOptions::linear_solver"),
    ("output_file", "IpoptOptions::log_file"),
    ("file_print_level", "IpoptOptions::log_file_print_level"),
    (
        "warm_start_init_point",
        "IpoptSolver::solve_warm (it sets `yes`)",
    ),
    ("warm_start_bound_push", "IpoptOptions::warm_start"),
    ("warm_start_bound_frac", "IpoptOptions::warm_start"),
    ("warm_start_slack_bound_push", "IpoptOptions::warm_start"),
    ("warm_start_slack_bound_frac", "IpoptOptions::warm_start"),
    ("warm_start_mult_bound_push", "IpoptOptions::warm_start"),
];

/// Passthrough string values that make Ipopt use HSL routines outside the
/// linear solver, with the routines they need. Without them Ipopt 3.11 either
/// returns Invalid_Option or (equilibration-based scaling) calls `exit(1)`.
pub(super) const HSL_VALUES: &[(&str, &str, &[&str])] = &[
    ("nlp_scaling_method", "equilibration-based", &["mc19ad"]),
    ("linear_system_scaling", "mc19", &["mc19ad"]),
    ("dependency_detector", "ma28", &["ma28ad"]),
];
