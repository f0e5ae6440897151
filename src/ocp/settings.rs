//! Settings of the OCP, with the paper's values as documented defaults.

use super::OcpError;
use crate::kinematics::Limits;
use crate::model::{BeamAcceleration, BeamParams};
use crate::solver::ipopt::{HessianApproximation, IpoptOptions, MuStrategy, WarmStartOptions};
use crate::solver::riccati::IpmOptions;

/// Objective weights of (11a), discretised as
/// Σ_{k=0}^{N−1} [(x_k − x_0)ᵀ Q (x_k − x_0) + u_kᵀ R u_k] + ρ Σ_{k=1}^{N−1} ‖u_k − u_{k−1}‖².
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq)]
pub struct Weights {
    /// Q weight of each joint position deviation (default 0.01).
    pub q: f64,
    /// Q weight of θ (default 1).
    pub theta: f64,
    /// Q weight of each joint velocity (default 1).
    pub dq: f64,
    /// Q weight of θ̇ (default 3).
    pub dtheta: f64,
    /// Diagonal of R, one per joint (default for 7 joints: [1, 1, 1, 1, 5, 5, 5];
    /// for other arms, ones).
    pub u: Option<Vec<f64>>,
    /// ρ, weight of the squared control increments (default 20).
    pub rho: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Self {
            q: 0.01,
            theta: 1.0,
            dq: 1.0,
            dtheta: 3.0,
            u: None,
            rho: 20.0,
        }
    }
}

impl Weights {
    /// R's diagonal for an arm with `n` joints.
    pub fn control_weights(&self, n: usize) -> Result<Vec<f64>, OcpError> {
        let r = match &self.u {
            Some(r) => r.clone(),
            None if n == 7 => vec![1.0, 1.0, 1.0, 1.0, 5.0, 5.0, 5.0],
            None => vec![1.0; n],
        };
        if r.len() != n {
            return Err(OcpError::WrongLength {
                what: "control weights R".into(),
                expected: n,
                got: r.len(),
            });
        }
        for (name, v) in [
            ("q", self.q),
            ("theta", self.theta),
            ("dq", self.dq),
            ("dtheta", self.dtheta),
            ("rho", self.rho),
        ]
        .into_iter()
        .chain(r.iter().map(|&v| ("R", v)))
        {
            if !(v.is_finite() && v >= 0.0) {
                return Err(OcpError::InvalidSettings(format!(
                    "weight {name} = {v} must be finite and ≥ 0"
                )));
            }
        }
        Ok(r)
    }
}

/// How the OCP's bounds are derated from the robot's hardware limits, so that
/// the 1 kHz execution stays inside them (paper's authors' values by default):
/// |u| ≤ a_max − `acceleration_margin`; |u_k − u_{k−1}| ≤ h · `jerk_fraction` · j_max;
/// |q̇| ≤ v_max − `velocity_margin` − `velocity_per_acceleration` · (a_max − acceleration_margin).
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Derating {
    /// rad/s² subtracted from the acceleration limit (default 0.01).
    pub acceleration_margin: f64,
    /// Fraction of the jerk limit allowed per step (default 0.05).
    pub jerk_fraction: f64,
    /// rad/s subtracted from the velocity limit (default 0.01).
    pub velocity_margin: f64,
    /// s: velocity reserve per unit of acceleration limit (default 0.02).
    pub velocity_per_acceleration: f64,
}

impl Default for Derating {
    fn default() -> Self {
        Self {
            acceleration_margin: 0.01,
            jerk_fraction: 0.05,
            velocity_margin: 0.01,
            velocity_per_acceleration: 0.02,
        }
    }
}

/// Which terminal constraints (11d–f) are imposed (all by default).
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TerminalConstraints {
    /// p_b(q_N) = p_{b,t_f}.
    pub position: bool,
    /// e_O(R_b(q_N), R_{b,t_f}) = 0.
    pub orientation: bool,
    /// q̇_N = 0.
    pub rest: bool,
    /// θ_N = θ*(R_{b,t_f}) and θ̇_N = 0 (beam model only).
    pub beam_at_rest: bool,
}

impl Default for TerminalConstraints {
    fn default() -> Self {
        Self {
            position: true,
            orientation: true,
            rest: true,
            beam_at_rest: true,
        }
    }
}

/// Robust planning against an uncertain beam natural frequency: the plan
/// should leave little residual vibration for every ω_n in
/// [ω_n(1 − δ), ω_n(1 + δ)] around the planning model's.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustSettings {
    /// Relative half-width δ of the ω_n band, dimensionless, 0 < δ < 1
    /// (default 0.1, i.e. ±10 %).
    pub half_width: f64,
    /// How the band enters the OCP (default [`RobustMethod::default`]).
    pub method: RobustMethod,
    /// Where the off-nominal scenario copies sit, as a multiple s of δ: the
    /// copies span [−sδ, sδ] (dimensionless, 1 ≤ s ≤ 2, default 1: the band's
    /// edges). With s > 1 the outermost copies lie just outside the band, so
    /// that the residual between a copy and the band's edge, which the OCP
    /// does not see, stays below the copies' own.
    pub spread: f64,
    /// Factor on the terminal weight of the copies below the nominal ω_n
    /// (δ_j < 0), dimensionless, > 0 (default 1: symmetric). A slower beam
    /// needs more time to settle, so the band's low edge is where a penalised
    /// plan leaves the most; a factor > 1 shifts the effort there.
    pub low_side_weight: f64,
    /// The nominal copy ends at rest (θ_N = θ*(R_f), θ̇_N = 0) as in OCP
    /// (11) (default `true`). With `false` it ends as the other copies do
    /// ([`RobustMethod::Scenarios`]'s `terminal`): the plan trades a small
    /// residual on the nominal beam for a smaller one at the band's edges.
    pub nominal_rest: bool,
}

impl Default for RobustSettings {
    fn default() -> Self {
        Self {
            half_width: 0.1,
            method: RobustMethod::default(),
            spread: 1.0,
            low_side_weight: 1.0,
            nominal_rest: true,
        }
    }
}

impl RobustSettings {
    /// ±`half_width` (relative) with the default method.
    pub fn band(half_width: f64) -> Self {
        Self {
            half_width,
            ..Self::default()
        }
    }

    /// These settings with the method `method`.
    pub fn with_method(mut self, method: RobustMethod) -> Self {
        self.method = method;
        self
    }

    /// These settings with the copies spanning [−`spread`·δ, `spread`·δ]
    /// ([`RobustSettings::spread`]).
    pub fn with_spread(mut self, spread: f64) -> Self {
        self.spread = spread;
        self
    }

    /// These settings with the weight of the copies below the nominal ω_n
    /// scaled by `factor` ([`RobustSettings::low_side_weight`]).
    pub fn with_low_side_weight(mut self, factor: f64) -> Self {
        self.low_side_weight = factor;
        self
    }

    /// These settings with the nominal copy at rest at t_f (`true`) or ending
    /// as the others ([`RobustSettings::nominal_rest`]).
    pub fn with_nominal_rest(mut self, nominal_rest: bool) -> Self {
        self.nominal_rest = nominal_rest;
        self
    }

    /// Penalty or epigraph weight of the copy at ω_n(1 + `offset`):
    /// [`ScenarioTerminal::weight_at`] times [`RobustSettings::low_side_weight`]
    /// below the nominal ω_n; `None` for a hard rest.
    pub fn copy_weight(&self, terminal: ScenarioTerminal, offset: f64) -> Option<f64> {
        let side = if offset < 0.0 {
            self.low_side_weight
        } else {
            1.0
        };
        terminal.weight_at(offset).map(|w| w * side)
    }

    /// Check δ and the method's parameters.
    pub fn validate(&self) -> Result<(), OcpError> {
        let d = self.half_width;
        if !(d.is_finite() && d > 0.0 && d < 1.0) {
            return Err(OcpError::InvalidSettings(format!(
                "robust band half-width δ = {d} must be finite with 0 < δ < 1 \
                 (e.g. 0.1 for ω_n ± 10 %)"
            )));
        }
        match self.method {
            RobustMethod::Scenarios { copies, terminal } => {
                if copies < 3 || copies % 2 == 0 {
                    return Err(OcpError::InvalidSettings(format!(
                        "robust scenarios: {copies} beam copies; use an odd number ≥ 3 \
                         (the middle copy is the nominal beam, e.g. 3 at −δ, 0, +δ)"
                    )));
                }
                if let ScenarioTerminal::Penalty { weight }
                | ScenarioTerminal::ResidualPenalty { weight }
                | ScenarioTerminal::Minimax { weight } = terminal
                    && !(weight.is_finite() && weight > 0.0)
                {
                    return Err(OcpError::InvalidSettings(format!(
                        "robust scenarios: penalty weight {weight} must be finite and > 0"
                    )));
                }
            }
            RobustMethod::Sensitivity { terminal } => {
                if let SensitivityTerminal::Penalty { weight } = terminal
                    && !(weight.is_finite() && weight > 0.0)
                {
                    return Err(OcpError::InvalidSettings(format!(
                        "robust sensitivity: penalty weight {weight} must be finite and > 0 \
                         (e.g. 1e8), or use SensitivityTerminal::Hard"
                    )));
                }
            }
        }
        let s = self.spread;
        if !(s.is_finite() && (1.0..=2.0).contains(&s) && s * d < 1.0) {
            return Err(OcpError::InvalidSettings(format!(
                "robust scenarios: spread {s} must be in [1, 2] with spread·δ < 1 \
                 (1 puts the outer copies at the band's edges, e.g. 1.1 just outside)"
            )));
        }
        let w = self.low_side_weight;
        if !(w.is_finite() && w > 0.0) {
            return Err(OcpError::InvalidSettings(format!(
                "robust scenarios: low-side weight factor {w} must be finite and > 0 \
                 (1 weights both sides of the band alike)"
            )));
        }
        Ok(())
    }

    /// Relative offsets δ_j of the copies' ω_n (the nominal copy, 0, in the
    /// middle): `copies` points evenly spaced over [−sδ, sδ], s =
    /// [`RobustSettings::spread`]; `[0]` for [`RobustMethod::Sensitivity`],
    /// whose model carries the nominal beam only.
    pub fn offsets(&self) -> Vec<f64> {
        match self.method {
            RobustMethod::Sensitivity { .. } => vec![0.0],
            RobustMethod::Scenarios { copies, .. } => {
                let half = (copies / 2) as f64;
                let edge = self.spread * self.half_width;
                (0..copies)
                    .map(|j| edge * (j as f64 - half) / half)
                    .collect()
            }
        }
    }
}

/// How the ω_n band enters the OCP: beam copies over the band, or the
/// first-order sensitivity of the beam to ω_n (`#[non_exhaustive]`: more may
/// be added).
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RobustMethod {
    /// Beam copies at ω_n(1 + δ_j) driven by the same arm
    /// ([`crate::model::ScenarioSetup`]), δ_j evenly spaced over [−δ, δ]. The
    /// middle (nominal) copy keeps the terminal constraints θ_N = θ*(R_f),
    /// θ̇_N = 0; the others end as `terminal` says. Only the nominal copy has
    /// stage weights (Q_θ, Q_θ̇); the other copies enter the OCP only at t_f,
    /// so the robust objective is the nominal one plus the terminal penalties.
    Scenarios {
        /// Number of copies K, odd and ≥ 3 (default 5: −δ, −δ/2, 0, δ/2, δ;
        /// the copies at ±δ/2 keep the residual between the nominal beam and
        /// the band's edges down, which 3 copies leave to chance at longer
        /// travel times).
        copies: usize,
        /// How the off-nominal copies end (default
        /// [`ScenarioTerminal::ResidualPenalty`] of weight 1e8: where the hard
        /// rest is infeasible, it left less residual at the band's low edge
        /// than the plain energy penalty).
        terminal: ScenarioTerminal,
    },
    /// The beam with its sensitivity S = ∂θ/∂ω_n driven by the same arm
    /// ([`crate::model::SensitivitySetup`]): θ_N = θ*(R_f), θ̇_N = 0 as in
    /// OCP (11), and the beam at rest to first order in ω_n, S_N = ∂θ*/∂ω_n(R_f),
    /// Ṡ_N = 0, as `terminal` says. S carries no stage weight.
    Sensitivity {
        /// How S ends (see [`SensitivityTerminal`]; [`RobustMethod::sensitivity`]
        /// gives the documented default).
        terminal: SensitivityTerminal,
    },
}

impl RobustMethod {
    /// [`RobustMethod::Sensitivity`] with its default terminal,
    /// [`SensitivityTerminal::default`].
    pub fn sensitivity() -> Self {
        RobustMethod::Sensitivity {
            terminal: SensitivityTerminal::default(),
        }
    }
}

/// How the sensitivity S = ∂θ/∂ω_n ends at t_f ([`RobustMethod::Sensitivity`]).
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SensitivityTerminal {
    /// S_N = ∂θ*/∂ω_n(R_f), Ṡ_N = 0 as constraints. Infeasible at short travel
    /// times.
    Hard,
    /// w·(δω_n)²·(ω_n²(S_N − ∂θ*/∂ω_n)² + Ṡ_N²) (rad²/s², times `weight`) is
    /// added to the objective: to first order, the terminal oscillation energy
    /// of a beam at either band edge ω_n(1 ± δ), the quantity a scenario copy
    /// at ±δ penalises with [`ScenarioTerminal::Penalty`].
    Penalty {
        /// w, dimensionless (> 0).
        weight: f64,
    },
}

impl Default for SensitivityTerminal {
    /// [`SensitivityTerminal::Penalty`] of weight 1e8 (feasible at every
    /// travel time, like the scenarios' default).
    fn default() -> Self {
        SensitivityTerminal::Penalty { weight: 1e8 }
    }
}

impl Default for RobustMethod {
    fn default() -> Self {
        RobustMethod::Scenarios {
            copies: 5,
            terminal: ScenarioTerminal::ResidualPenalty { weight: 1e8 },
        }
    }
}

/// How an off-nominal beam copy j ends at t_f.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScenarioTerminal {
    /// At rest: θ_{j,N} = θ*_j(R_f) (its own equilibrium at ω_{n,j}), θ̇_{j,N} = 0.
    /// Infeasible at short travel times.
    Hard,
    /// Its terminal oscillation energy w·(ω_{n,j}²(θ_{j,N} − θ*_j)² + θ̇_{j,N}²)
    /// (rad²/s², times `weight`) is added to the objective.
    Penalty {
        /// w, dimensionless (> 0).
        weight: f64,
    },
    /// As [`ScenarioTerminal::Penalty`] with copy j's weight scaled by
    /// (ω_n/ω_{n,j})⁴: a free oscillation of energy E_j leaves a residual
    /// V_j ∝ √E_j/ω_{n,j}² (amplitude √E_j/ω_{n,j}, decay time 1/(ζω_{n,j})),
    /// so this penalises V_j² evenly over the band instead of favouring the
    /// low-frequency copies, whose residual is the largest for equal energy.
    ResidualPenalty {
        /// w, dimensionless (> 0), the weight of a copy at the nominal ω_n.
        weight: f64,
    },
    /// Minimax of the off-nominal copies' residual: an epigraph variable τ
    /// (an extra NLP variable, τ ≥ 0) with
    /// τ ≥ w_j·(ω_{n,j}²(θ_{j,N} − θ*_j)² + θ̇_{j,N}²) for every off-nominal
    /// copy j (every copy without [`RobustSettings::nominal_rest`]), w_j the weights of
    /// [`ScenarioTerminal::ResidualPenalty`], and τ added to the objective.
    /// It bounds the largest copy's residual instead of their sum, so that no
    /// single copy (in practice the band's low edge) carries the rest.
    Minimax {
        /// w, dimensionless (> 0), the weight of a copy at the nominal ω_n.
        weight: f64,
    },
}

impl ScenarioTerminal {
    /// The penalty (or epigraph) weight of a copy at ω_{n,j} = ω_n(1 +
    /// `offset`), or `None` for [`ScenarioTerminal::Hard`].
    pub fn weight_at(&self, offset: f64) -> Option<f64> {
        match *self {
            ScenarioTerminal::Hard => None,
            ScenarioTerminal::Penalty { weight } => Some(weight),
            ScenarioTerminal::ResidualPenalty { weight } | ScenarioTerminal::Minimax { weight } => {
                Some(weight / (1.0 + offset).powi(4))
            }
        }
    }
}

/// How the NLP's starting point is made.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InitialGuess {
    /// The paper's: a quintic time scaling of the Cartesian pose (straight line,
    /// axis–angle), mapped to joints with the Jacobian pseudo-inverse and J̇
    /// (with the self-motion damped, see [`super::cartesian_quintic_guess`]).
    CartesianQuintic,
    /// A quintic in joint space from q0 to the configuration of the target
    /// nearest to q0 ([`super::nearest_ik`]; the inverse-kinematics solution
    /// of [`InitialGuess::JointQuintic`] where that iteration fails). OCP (11)
    /// fixes only the end pose, and the least joint travel is close to what
    /// its cost prefers, so this starts nearer the optimum than the paper's
    /// guess (the README's solver-settings table). The default.
    #[default]
    NearestJointQuintic,
    /// A quintic in joint space from q0 to an inverse-kinematics solution of the
    /// target near q0 (no Jacobian mapping along the path). Reaches the same
    /// optima as the Cartesian guess on the paper's tasks.
    JointQuintic,
    /// The rigid arm's optimum: the aOCP of the same task is solved first
    /// (from [`InitialGuess::CartesianQuintic`], with the same Ipopt options),
    /// then x_{k+1} = F(x_k, u_k) is integrated from x_0 along its controls
    /// u_k with the OCP's model, so the start has the aOCP's arm motion, the
    /// beam (every beam copy of a robust plan) swinging as that motion drives
    /// it, and no shooting gaps. The aOCP's iterations and time are counted
    /// in the beam solve's [`super::SolveStats`] and shown on their own in
    /// [`super::SolveStats::start`]. For the aOCP itself it is the Cartesian
    /// guess.
    RigidOptimum,
}

/// Which solver solves the OCP's NLP ([`OcpSettings::solver`]).
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum SolverBackend {
    /// Ipopt (with MUMPS) on the transcription's sparse NLP: every model,
    /// every option of [`OcpSettings::ipopt`]; one solve at a time per process
    /// (a global lock: MUMPS is not thread-safe). The reference and the default.
    #[default]
    Ipopt,
    /// The stagewise interior point with a Riccati KKT solve
    /// ([`crate::solver::riccati`]) on the same OCP in stagewise form
    /// ([`crate::solver::riccati::OcpStages`]): the nominal OCP (11) and the
    /// aOCP with the exact Hessian, options [`RiccatiSettings::options`]; no
    /// global lock, so solves on several threads run in parallel. Robust
    /// models are not supported ([`RiccatiSettings::fallback`]).
    Riccati,
}

impl SolverBackend {
    /// The name as spelled on command lines: `ipopt` or `riccati`.
    pub fn name(self) -> &'static str {
        match self {
            SolverBackend::Ipopt => "ipopt",
            SolverBackend::Riccati => "riccati",
        }
    }
}

impl std::fmt::Display for SolverBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Settings of the Riccati backend ([`SolverBackend::Riccati`]).
///
/// Its options are its own: [`OcpSettings::ipopt`] does not reach it, so a
/// tolerance or iteration limit set there is not the Riccati solve's. The
/// defaults ([`RiccatiSettings::default`]) take Ipopt's meaning and values
/// for the options both have (`tol` 1e-8, `acceptable_tol` 1e-6,
/// `acceptable_iter` 15, `max_iter` as [`default_ipopt_options`]).
/// [`OcpSettings::validate`] refuses, with the Riccati backend, what it
/// cannot honour: a Hessian other than the exact one.
///
/// The one exception is the plan's wall-time budget `ipopt.max_wall_time`
/// (s): it bounds the Riccati solve too (with `options.max_wall_time`, the
/// smaller of the two), and a fallback Ipopt solve gets only what the
/// Riccati attempt left of it; a Riccati solve that spent it is returned as
/// it ended ([`crate::solver::riccati::IpmStatus::MaxWallTime`], no fallback).
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq)]
pub struct RiccatiSettings {
    /// Options of the interior point (default: [`IpmOptions::default`] with
    /// `max_iter` from [`default_ipopt_options`]). Warm re-solves
    /// ([`super::Planner::resolve_beam_warm`]) start from the previous x with
    /// these same options (the multipliers are not carried over).
    pub options: IpmOptions,
    /// Fall back to Ipopt (default `true`) when the Riccati solve ends
    /// without converging (any status but Solved/Acceptable) or the model is
    /// not supported (a robust plan: scenario copies or sensitivities). The
    /// optimum then says so ([`super::SolveStats::fallback`]). With `false`
    /// an unconverged Riccati solve is returned as it ended, and an
    /// unsupported model is an error.
    pub fallback: bool,
}

impl Default for RiccatiSettings {
    fn default() -> Self {
        Self {
            options: IpmOptions {
                max_iter: default_ipopt_options().max_iter as usize,
                ..IpmOptions::default()
            },
            fallback: true,
        }
    }
}

impl RiccatiSettings {
    /// Check the options: tolerances, barrier and pushes finite and > 0,
    /// τ_min in (0, 1), bound_frac ≤ 0.5, acceptable_iter ≥ 1, a wall-time
    /// budget finite and > 0 (s).
    pub fn validate(&self) -> Result<(), OcpError> {
        let o = &self.options;
        let rule = |name: &'static str, value: f64, rule: &'static str, fix: &'static str| {
            OcpError::BackendSetting {
                backend: SolverBackend::Riccati,
                setting: name,
                value: value.to_string(),
                rule,
                fix,
            }
        };
        for (name, v, fix) in [
            ("tol", o.tol, "e.g. 1e-8 (Ipopt's default)"),
            ("constr_viol_tol", o.constr_viol_tol, "e.g. 1e-4"),
            ("dual_inf_tol", o.dual_inf_tol, "e.g. 1"),
            ("compl_inf_tol", o.compl_inf_tol, "e.g. 1e-4"),
            ("acceptable_tol", o.acceptable_tol, "e.g. 1e-6"),
            (
                "acceptable_constr_viol_tol",
                o.acceptable_constr_viol_tol,
                "e.g. 1e-2",
            ),
            ("mu_init", o.mu_init, "e.g. 0.1"),
            ("bound_push", o.bound_push, "e.g. 1e-2"),
            ("bound_frac", o.bound_frac, "e.g. 1e-2"),
            (
                "diverging_iterates_tol",
                o.diverging_iterates_tol,
                "e.g. 1e20",
            ),
            ("max_penalty", o.max_penalty, "e.g. 1e12"),
            (
                "adaptive_mu_monotone_init_factor",
                o.adaptive_mu_monotone_init_factor,
                "e.g. 0.8 (Ipopt's default)",
            ),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(rule(name, v, "must be finite and > 0", fix));
            }
        }
        if !(o.bound_relax_factor.is_finite() && o.bound_relax_factor >= 0.0) {
            return Err(rule(
                "bound_relax_factor",
                o.bound_relax_factor,
                "must be finite and ≥ 0",
                "e.g. 1e-8 (Ipopt's default), or 0 to keep the bounds as given",
            ));
        }
        if o.bound_frac > 0.5 {
            return Err(rule(
                "bound_frac",
                o.bound_frac,
                "must be ≤ 0.5",
                "e.g. 1e-2",
            ));
        }
        if !(o.tau_min > 0.0 && o.tau_min < 1.0) {
            return Err(rule("tau_min", o.tau_min, "must be in (0, 1)", "e.g. 0.99"));
        }
        if o.acceptable_iter == 0 {
            return Err(rule("acceptable_iter", 0.0, "must be ≥ 1", "e.g. 15"));
        }
        if let Some(t) = o.max_wall_time
            && !(t.is_finite() && t > 0.0)
        {
            return Err(rule(
                "max_wall_time",
                t,
                "must be finite and > 0 (s)",
                "e.g. 10, or None for no budget",
            ));
        }
        Ok(())
    }
}

/// Everything configurable about the OCP. `Default` gives the paper's setup
/// (with the exact Hessian, Ipopt's adaptive barrier and the nearest joint
/// guess, [`InitialGuess::NearestJointQuintic`]); change it with the `with_*` methods or by
/// assigning fields of a default value (the struct is `#[non_exhaustive]`).
/// [`super::Planner::new`] validates it ([`OcpSettings::validate`]).
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq)]
pub struct OcpSettings {
    /// Interval h, s (default 0.01).
    pub step: f64,
    /// RK4 substeps M per interval (default 2).
    pub substeps: usize,
    /// Horizon limit: most intervals N = t_f / h a task may have (default
    /// 1000, i.e. 10 s at h = 0.01 s). The NLP's size, memory and solve time
    /// grow with N, so a longer task is refused up front
    /// ([`OcpError::HorizonTooLong`]) instead of starting a solve that cannot
    /// be bounded; raise it for longer motions (at most
    /// [`super::TimeGrid::MAX_INTERVALS`]).
    pub max_intervals: usize,
    /// Objective weights (default [`Weights::default`], the paper's).
    pub weights: Weights,
    /// Hardware limits (default: the Franka Panda's, [`Limits::panda`]); position
    /// limits are taken from here, not from the URDF.
    pub limits: Limits,
    /// Derating of the hardware limits into OCP bounds (default
    /// [`Derating::default`], the paper's authors').
    pub derating: Derating,
    /// Terminal constraints (default: all imposed).
    pub terminal: TerminalConstraints,
    /// Beam parameters (default: the paper's estimated set).
    pub beam: BeamParams,
    /// Which acceleration drives the beam (default classical, eq. 6 as written).
    pub acceleration: BeamAcceleration,
    /// Starting point (default: [`InitialGuess::NearestJointQuintic`]; the
    /// paper's is [`InitialGuess::CartesianQuintic`]).
    pub initial_guess: InitialGuess,
    /// Ipopt options (default: [`default_ipopt_options`]), the one source of
    /// every Ipopt setting (the Riccati backend has its own,
    /// [`OcpSettings::riccati`]), the Hessian included (`ipopt.hessian`, default
    /// [`HessianApproximation::Exact`]; the paper used L-BFGS, which is
    /// slower here), the barrier update (`ipopt.mu_strategy`, default
    /// [`MuStrategy::Adaptive`]) and the wall-time budget
    /// (`ipopt.max_wall_time`, default none).
    pub ipopt: IpoptOptions,
    /// Warm-start options of [`super::Planner::resolve_beam_warm`] (default
    /// [`WarmStartOptions::for_resolve`]); cold solves use `ipopt.warm_start`.
    pub resolve_warm_start: WarmStartOptions,
    /// Robust planning of the beam model against an ω_n band (default `None`:
    /// OCP (11) as in the paper). The aOCP ignores it.
    pub robust: Option<RobustSettings>,
    /// Which solver solves the NLP (default [`SolverBackend::Ipopt`]).
    pub solver: SolverBackend,
    /// Options and fallback of [`SolverBackend::Riccati`] (default
    /// [`RiccatiSettings::default`]; unused with Ipopt).
    pub riccati: RiccatiSettings,
    /// Evaluate the Riccati backend's stages in parallel (default `true`;
    /// with feature `parallel`): its solve runs on a worker of a rayon pool
    /// (from outside any pool, the calling thread's own) and splits the
    /// value, derivative and Hessian passes into chunks with `rayon::join`,
    /// which an idle worker takes over and a busy pool (a
    /// parallel sweep) leaves to the solve's own worker; the Hessians also
    /// overlap the first factorisation of each iteration (see
    /// [`crate::solver::riccati`]). The same plan bit
    /// for bit either way; `false` keeps the solve on the calling thread,
    /// which is faster on a host whose cores are busy. Ipopt's callbacks run
    /// on the calling thread either way (a worker that waits in a `join`
    /// runs other jobs of the pool, and inside a callback it would hold
    /// Ipopt's process-wide lock).
    pub parallel_stages: bool,
}

/// Ipopt options for the OCP: the adapter's defaults (exact Hessian, tol 1e-8,
/// acceptable_tol 1e-6, silent), at most 500 iterations, MUMPS with the AMD
/// ordering (`mumps_pivot_order 0`): with Debian's MUMPS the default METIS
/// ordering is much slower per factorisation of these banded KKT systems; and
/// the adaptive barrier update ([`MuStrategy::Adaptive`]) globalised by the
/// KKT error (`adaptive_mu_globalization kkt-error`, ignored under
/// [`MuStrategy::Monotone`]): from the paper's guess the monotone update
/// spends most iterations on short primal steps before its fast local phase,
/// and the adaptive one reaches the same optima in fewer iterations (the
/// README's solver-settings table); with it, Mehrotra's affine-scaling
/// corrector (`corrector_type affine`, used by Ipopt only under the adaptive
/// update), which saves further iterations on these problems at the cost of
/// one more back-solve with the same factorisation per iteration.
pub fn default_ipopt_options() -> IpoptOptions {
    let mut o = IpoptOptions {
        max_iter: 500,
        mu_strategy: MuStrategy::Adaptive,
        ..IpoptOptions::default()
    };
    o.set_int("mumps_pivot_order", 0);
    o.set_str("adaptive_mu_globalization", "kkt-error");
    o.set_str("corrector_type", "affine");
    o
}

impl Default for OcpSettings {
    fn default() -> Self {
        Self {
            step: 0.01,
            substeps: 2,
            max_intervals: 1000,
            weights: Weights::default(),
            limits: Limits::panda(),
            derating: Derating::default(),
            terminal: TerminalConstraints::default(),
            beam: BeamParams::estimated(),
            acceleration: BeamAcceleration::Classical,
            initial_guess: InitialGuess::default(),
            ipopt: default_ipopt_options(),
            resolve_warm_start: WarmStartOptions::for_resolve(),
            robust: None,
            solver: SolverBackend::Ipopt,
            riccati: RiccatiSettings::default(),
            parallel_stages: true,
        }
    }
}

/// The OCP's bounds derived from [`Limits`] and [`Derating`].
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds {
    /// q_min, rad.
    pub q_lower: Vec<f64>,
    /// q_max, rad.
    pub q_upper: Vec<f64>,
    /// |q̇| bound, rad/s.
    pub dq: Vec<f64>,
    /// |u| bound, rad/s².
    pub u: Vec<f64>,
    /// |u_k − u_{k−1}| bound, rad/s² per step.
    pub du: Vec<f64>,
}

impl OcpSettings {
    /// Check every setting for an arm of `n` joints: step, substeps, weights,
    /// limits and derating (the derated bounds must stay positive) and beam
    /// parameters. [`super::Planner::new`] calls it, so a planner never holds
    /// invalid settings.
    pub fn validate(&self, n: usize) -> crate::Result<()> {
        self.bounds(n)?;
        let (lo, hi) = (
            super::TimeGrid::MIN_INTERVALS,
            super::TimeGrid::MAX_INTERVALS,
        );
        if !(lo..=hi).contains(&self.max_intervals) {
            return Err(OcpError::InvalidSettings(format!(
                "max_intervals = {} must be in [{lo}, {hi}]; the default is 1000 (10 s at h = 0.01 s)",
                self.max_intervals
            ))
            .into());
        }
        self.weights.control_weights(n)?;
        crate::model::BeamParams::new(self.beam.omega_n, self.beam.zeta, self.beam.length)?;
        if let Some(r) = &self.robust {
            r.validate()?;
        }
        self.riccati.validate()?;
        if self.solver == SolverBackend::Riccati
            && self.ipopt.hessian != HessianApproximation::Exact
        {
            return Err(OcpError::BackendSetting {
                backend: self.solver,
                setting: "hessian",
                value: self.ipopt.hessian.ipopt_name().into(),
                rule: "is not supported: the Riccati backend uses the exact Hessian",
                fix: "use the exact Hessian (--hessian exact), or the Ipopt backend",
            }
            .into());
        }
        Ok(())
    }

    /// These settings with interval h = `step` (s).
    pub fn with_step(mut self, step: f64) -> Self {
        self.step = step;
        self
    }

    /// These settings with M = `substeps` RK4 steps per interval.
    pub fn with_substeps(mut self, substeps: usize) -> Self {
        self.substeps = substeps;
        self
    }

    /// These settings with the horizon limit N ≤ `max_intervals`.
    pub fn with_max_intervals(mut self, max_intervals: usize) -> Self {
        self.max_intervals = max_intervals;
        self
    }

    /// These settings with the Hessian `hessian` (`ipopt.hessian`).
    pub fn with_hessian(mut self, hessian: HessianApproximation) -> Self {
        self.ipopt.hessian = hessian;
        self
    }

    /// These settings with the beam parameters `beam`.
    pub fn with_beam(mut self, beam: BeamParams) -> Self {
        self.beam = beam;
        self
    }

    /// These settings with the beam driven by `acceleration`.
    pub fn with_acceleration(mut self, acceleration: BeamAcceleration) -> Self {
        self.acceleration = acceleration;
        self
    }

    /// These settings with the hardware limits `limits`.
    pub fn with_limits(mut self, limits: Limits) -> Self {
        self.limits = limits;
        self
    }

    /// These settings with the derating `derating`.
    pub fn with_derating(mut self, derating: Derating) -> Self {
        self.derating = derating;
        self
    }

    /// These settings with the objective weights `weights`.
    pub fn with_weights(mut self, weights: Weights) -> Self {
        self.weights = weights;
        self
    }

    /// These settings with the terminal constraints `terminal`.
    pub fn with_terminal(mut self, terminal: TerminalConstraints) -> Self {
        self.terminal = terminal;
        self
    }

    /// These settings with the starting point `initial_guess`.
    pub fn with_initial_guess(mut self, initial_guess: InitialGuess) -> Self {
        self.initial_guess = initial_guess;
        self
    }

    /// These settings with robust planning `robust` (`None`: the nominal OCP).
    pub fn with_robust(mut self, robust: Option<RobustSettings>) -> Self {
        self.robust = robust;
        self
    }

    /// These settings with Ipopt's barrier update `mu_strategy` (`ipopt.mu_strategy`).
    pub fn with_mu_strategy(mut self, mu_strategy: MuStrategy) -> Self {
        self.ipopt.mu_strategy = mu_strategy;
        self
    }

    /// These settings with the wall-time budget `seconds` (s, finite and > 0;
    /// `None`: no budget) of one plan (`ipopt.max_wall_time`; with
    /// [`InitialGuess::RigidOptimum`] the aOCP start and the beam solve share it).
    pub fn with_max_wall_time(mut self, seconds: Option<f64>) -> Self {
        self.ipopt.max_wall_time = seconds;
        self
    }

    /// These settings with the NLP solved by `solver`.
    pub fn with_solver(mut self, solver: SolverBackend) -> Self {
        self.solver = solver;
        self
    }

    /// These settings with the Riccati backend's interior-point options
    /// `options` ([`RiccatiSettings::options`]).
    pub fn with_riccati_options(mut self, options: IpmOptions) -> Self {
        self.riccati.options = options;
        self
    }

    /// These settings with the Riccati backend falling back to Ipopt
    /// (`true`) or not ([`RiccatiSettings::fallback`]).
    pub fn with_fallback(mut self, fallback: bool) -> Self {
        self.riccati.fallback = fallback;
        self
    }

    /// These settings with the Ipopt options `ipopt` (the Hessian included).
    pub fn with_ipopt(mut self, ipopt: IpoptOptions) -> Self {
        self.ipopt = ipopt;
        self
    }

    /// Check numbers and derive the OCP bounds for `n` joints.
    pub fn bounds(&self, n: usize) -> Result<Bounds, OcpError> {
        if !(self.step.is_finite() && self.step > 0.0) {
            return Err(OcpError::InvalidSettings(format!(
                "step h = {} s must be finite and > 0; use e.g. the paper's h = 0.01 s",
                self.step
            )));
        }
        if self.substeps == 0 {
            return Err(OcpError::InvalidSettings(
                "substeps M = 0 must be ≥ 1; the default is 2".into(),
            ));
        }
        let l = &self.limits;
        if l.dof() != n {
            return Err(OcpError::WrongLength {
                what: "limits".into(),
                expected: n,
                got: l.dof(),
            });
        }
        let d = &self.derating;
        for (name, v) in [
            ("acceleration_margin", d.acceleration_margin),
            ("jerk_fraction", d.jerk_fraction),
            ("velocity_margin", d.velocity_margin),
            ("velocity_per_acceleration", d.velocity_per_acceleration),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(OcpError::InvalidSettings(format!(
                    "derating {name} = {v} must be finite and ≥ 0"
                )));
            }
        }
        let u: Vec<f64> = l
            .acceleration
            .iter()
            .map(|a| a - d.acceleration_margin)
            .collect();
        let du: Vec<f64> = l
            .jerk
            .iter()
            .map(|j| self.step * d.jerk_fraction * j)
            .collect();
        let dq: Vec<f64> = l
            .velocity
            .iter()
            .zip(&u)
            .map(|(v, a)| v - d.velocity_margin - d.velocity_per_acceleration * a)
            .collect();
        for j in 0..n {
            if !(u[j] > 0.0 && du[j] > 0.0 && dq[j] > 0.0) {
                return Err(OcpError::InvalidSettings(format!(
                    "derated bounds of joint {j} are not positive (|u| ≤ {}, |Δu| ≤ {}, |q̇| ≤ {}); \
                     reduce the derating or supply finite acceleration and jerk limits",
                    u[j], du[j], dq[j]
                )));
            }
        }
        Ok(Bounds {
            q_lower: l.position_lower.clone(),
            q_upper: l.position_upper.clone(),
            dq,
            u,
            du,
        })
    }
}

/// Parse a Hessian name as spelled on command lines: `exact` or `limited-memory`.
pub fn parse_hessian(name: &str) -> Result<HessianApproximation, OcpError> {
    HessianApproximation::from_ipopt_name(name).ok_or_else(|| {
        OcpError::InvalidSettings(format!(
            "unknown Hessian '{}'; use exact or limited-memory",
            name.trim()
        ))
    })
}
