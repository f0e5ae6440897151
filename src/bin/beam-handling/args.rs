//! Command-line spellings of the library's enums, and checks of the numbers
//! the library does not check itself with flag names in the message.

use crate::error::{CliError, CliResult};
use beam_handling::evaluation::{Mismatch, ShapingSpace};
use beam_handling::model::BeamAcceleration;
use beam_handling::ocp::{
    InitialGuess, OcpSettings, PaperTask, RobustMethod, RobustSettings, ScenarioTerminal,
    SensitivityTerminal, SolverBackend,
};
use beam_handling::shaping::ShaperKind;
use beam_handling::solver::ipopt::{HessianApproximation, MuStrategy, OptionValue};
use clap::ValueEnum;

/// One of the paper's tasks (Sec. V-C).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
#[value(rename_all = "UPPER")]
pub enum TaskArg {
    /// From q_O3, Δp = [−0.2, 0, 0] m, orientation kept.
    T1,
    /// From q_O1, Δp = [0.2, 0, −0.2] m, orientation kept.
    T2,
    /// From q_O2, Δp = [0.2, 0, −0.2] m, reoriented.
    T3,
}

impl From<TaskArg> for PaperTask {
    fn from(t: TaskArg) -> Self {
        match t {
            TaskArg::T1 => PaperTask::T1,
            TaskArg::T2 => PaperTask::T2,
            TaskArg::T3 => PaperTask::T3,
        }
    }
}

/// Hessian of the Lagrangian given to Ipopt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum HessianArg {
    /// The exact Hessian.
    Exact,
    /// Ipopt's L-BFGS approximation (the paper's choice).
    LimitedMemory,
}

impl From<HessianArg> for HessianApproximation {
    fn from(h: HessianArg) -> Self {
        match h {
            HessianArg::Exact => HessianApproximation::Exact,
            HessianArg::LimitedMemory => HessianApproximation::LimitedMemory,
        }
    }
}

/// The solver of the NLPs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SolverArg {
    /// Ipopt with MUMPS (the reference; one solve at a time per process).
    Ipopt,
    /// The stagewise interior point with a Riccati KKT solve (exact Hessian;
    /// parallel solves; robust plans go to Ipopt).
    Riccati,
}

impl From<SolverArg> for SolverBackend {
    fn from(s: SolverArg) -> Self {
        match s {
            SolverArg::Ipopt => SolverBackend::Ipopt,
            SolverArg::Riccati => SolverBackend::Riccati,
        }
    }
}

/// The solver flags of every command that plans (`plan`, `sweep`,
/// `minimum-time`, `compare`, `insensitivity`).
#[derive(Debug, Clone, clap::Args)]
pub struct SolverFlags {
    /// NLP solver: ipopt, or riccati (falls back to Ipopt, and says so, when
    /// it does not converge or the model is robust).
    #[arg(long, value_enum, default_value_t = SolverArg::Ipopt)]
    pub solver: SolverArg,
    /// With --solver riccati: no fallback to Ipopt (an unconverged Riccati
    /// solve is reported as such, a robust model is an error).
    #[arg(long)]
    pub no_fallback: bool,
    /// With --solver riccati: solve on the calling thread, one stage at a
    /// time, rather than on the thread pool with the stages in parallel
    /// chunks (the same plan bit for bit; faster on a host whose cores are
    /// busy).
    #[arg(long)]
    pub sequential_stages: bool,
}

impl SolverFlags {
    /// `settings` with these flags' backend, fallback and stage evaluation.
    pub fn apply(&self, settings: OcpSettings) -> OcpSettings {
        let mut settings = settings
            .with_solver(self.solver.into())
            .with_fallback(!self.no_fallback);
        if self.sequential_stages {
            settings.parallel_stages = false;
        }
        settings
    }
}

/// Which acceleration of the beam frame drives the pendulum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AccelerationArg {
    /// The classical acceleration p̈_b (the paper's model).
    Classical,
    /// The spatial acceleration (the authors' code).
    Spatial,
}

impl From<AccelerationArg> for BeamAcceleration {
    fn from(a: AccelerationArg) -> Self {
        match a {
            AccelerationArg::Classical => BeamAcceleration::Classical,
            AccelerationArg::Spatial => BeamAcceleration::Spatial,
        }
    }
}

/// The NLP's starting point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum GuessArg {
    /// Quintic time scaling of the Cartesian pose, mapped to joints (the paper's).
    Cartesian,
    /// Quintic in joint space to an inverse-kinematics solution of the target.
    Joint,
    /// Quintic in joint space to the configuration of the target nearest to
    /// the start (the library's default).
    Nearest,
    /// The rigid arm's optimum (the aOCP, solved first) with the beam
    /// integrated along it; its iterations count in the reported ones.
    Rigid,
}

impl From<GuessArg> for InitialGuess {
    fn from(g: GuessArg) -> Self {
        match g {
            GuessArg::Cartesian => InitialGuess::CartesianQuintic,
            GuessArg::Joint => InitialGuess::JointQuintic,
            GuessArg::Nearest => InitialGuess::NearestJointQuintic,
            GuessArg::Rigid => InitialGuess::RigidOptimum,
        }
    }
}

/// Ipopt's barrier parameter update (`mu_strategy`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MuArg {
    /// Fiacco–McCormick monotone decrease (Ipopt's default).
    Monotone,
    /// Ipopt's adaptive update.
    Adaptive,
}

impl From<MuArg> for MuStrategy {
    fn from(m: MuArg) -> Self {
        match m {
            MuArg::Monotone => MuStrategy::Monotone,
            MuArg::Adaptive => MuStrategy::Adaptive,
        }
    }
}

/// How the ω_n band enters a robust plan: beam copies over the band, or the
/// beam's sensitivity to ω_n, each with a penalised or hard terminal rest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RobustMethodArg {
    /// Beam copies at ω_n(1 + δ_j) over the band; the off-nominal copies'
    /// terminal oscillation, scaled to the residual it leaves, is penalised
    /// (feasible at short travel times; the library's default).
    Scenarios,
    /// Beam copies over the band, every copy at rest at t_f as a hard
    /// constraint (infeasible at short travel times, tighter where feasible).
    ScenariosHard,
    /// The beam's sensitivity ∂θ/∂ω_n carried by the OCP; its terminal
    /// first-order oscillation at the band edges is penalised (feasible at
    /// short travel times).
    Sensitivity,
    /// The sensitivity at rest at t_f as a hard constraint (infeasible at
    /// short travel times).
    SensitivityHard,
    /// Beam copies over the band; the largest off-nominal copy's terminal
    /// oscillation (scaled to its residual) is minimised (an epigraph).
    ScenariosMinimax,
}

impl RobustMethodArg {
    /// The library's method with `copies` beam copies.
    pub fn method(self, copies: usize) -> RobustMethod {
        let terminal = match self {
            RobustMethodArg::Sensitivity => return RobustMethod::sensitivity(),
            RobustMethodArg::SensitivityHard => {
                return RobustMethod::Sensitivity {
                    terminal: SensitivityTerminal::Hard,
                };
            }
            RobustMethodArg::Scenarios => match RobustMethod::default() {
                RobustMethod::Scenarios { terminal, .. } => terminal,
                _ => ScenarioTerminal::ResidualPenalty { weight: 1e8 },
            },
            RobustMethodArg::ScenariosHard => ScenarioTerminal::Hard,
            RobustMethodArg::ScenariosMinimax => ScenarioTerminal::Minimax { weight: 1e8 },
        };
        RobustMethod::Scenarios { copies, terminal }
    }
}

/// The robust OCP's flags shared by `compare`, `minimum-time` and
/// `insensitivity` (the band itself is each command's own flag).
#[derive(Debug, Clone, clap::Args)]
pub struct RobustFlags {
    /// How the ω_n band enters the robust OCP.
    #[arg(long, value_enum, default_value_t = RobustMethodArg::Scenarios)]
    pub robust_method: RobustMethodArg,
    /// Number of beam copies of the robust OCP, odd and ≥ 3 [default: the library's].
    #[arg(long, value_name = "K")]
    pub robust_copies: Option<usize>,
    /// The outer copies at ±S·δ, 1 ≤ S ≤ 2 [default: the library's].
    #[arg(long, value_name = "S")]
    pub robust_spread: Option<f64>,
    /// Let the nominal copy end as the others (penalised) instead of at rest.
    #[arg(long)]
    pub robust_soft_nominal: bool,
}

impl RobustFlags {
    /// The robust settings of the band ±`delta` with these flags.
    pub fn settings(&self, delta: f64) -> RobustSettings {
        let defaults = RobustSettings::band(delta);
        let copies = self.robust_copies.unwrap_or(match defaults.method {
            RobustMethod::Scenarios { copies, .. } => copies,
            _ => 3,
        });
        defaults
            .with_method(self.robust_method.method(copies))
            .with_spread(self.robust_spread.unwrap_or(defaults.spread))
            .with_nominal_rest(defaults.nominal_rest && !self.robust_soft_nominal)
    }
}

/// Input-shaper family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
#[value(rename_all = "UPPER")]
pub enum ShaperArg {
    /// Zero vibration, 2 impulses.
    Zv,
    /// Zero vibration and derivative, 3 impulses.
    Zvd,
    /// Zero vibration and two derivatives, 4 impulses.
    Zvdd,
    /// Modified ZV, 3 impulses.
    Mzv,
    /// Extra-insensitive, 3 impulses (takes --tolerance).
    Ei,
    /// Two-hump EI, 4 impulses (takes --tolerance).
    Ei2,
    /// Three-hump EI, 5 impulses (takes --tolerance).
    Ei3,
    /// Negative unity-magnitude ZV: +1, −1, +1.
    #[value(alias = "UM-ZV")]
    Umzv,
    /// Negative unity-magnitude ZVD: +1, −1, +1, −1, +1.
    #[value(alias = "UM-ZVD")]
    Umzvd,
    /// Negative partial-sum ZV: +1, −2, +2.
    #[value(alias = "PS-ZV")]
    Pszv,
}

impl From<ShaperArg> for ShaperKind {
    fn from(s: ShaperArg) -> Self {
        match s {
            ShaperArg::Zv => ShaperKind::Zv,
            ShaperArg::Zvd => ShaperKind::Zvd,
            ShaperArg::Zvdd => ShaperKind::Zvdd,
            ShaperArg::Mzv => ShaperKind::Mzv,
            ShaperArg::Ei => ShaperKind::Ei,
            ShaperArg::Ei2 => ShaperKind::Ei2,
            ShaperArg::Ei3 => ShaperKind::Ei3,
            ShaperArg::Umzv => ShaperKind::UmZv,
            ShaperArg::Umzvd => ShaperKind::UmZvd,
            ShaperArg::Pszv => ShaperKind::PsZv,
        }
    }
}

/// Where the shaper is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SpaceArg {
    /// Convolve the joint trajectory.
    Joint,
    /// Convolve the beam-frame motion, then differential inverse kinematics.
    Cartesian,
}

impl From<SpaceArg> for ShapingSpace {
    fn from(s: SpaceArg) -> Self {
        match s {
            SpaceArg::Joint => ShapingSpace::Joint,
            SpaceArg::Cartesian => ShapingSpace::Cartesian,
        }
    }
}

/// A group of plants to execute the motions on (always led by the nominal one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MismatchArg {
    /// Nominal, ω_n ±5/10 %, ζ ×½/×2, acceleration swapped, velocity-loop lags.
    All,
    /// The planning model only.
    #[value(name = "none", alias = "nominal")]
    Nominal,
    /// ω_n ±5 % and ±10 %.
    Omega,
    /// ζ ×0.5 and ×2.
    Zeta,
    /// The other acceleration variant.
    Accel,
    /// A lagging velocity loop (time constants from --lag-ms).
    Lag,
}

impl MismatchArg {
    /// The plants of this group; `lags_ms` are the velocity-loop time
    /// constants in ms (empty: `default_lags`, s).
    pub fn plants(self, lags_ms: &[f64], default_lags: &[f64]) -> CliResult<Vec<Mismatch>> {
        let lags = if lags_ms.is_empty() {
            default_lags.to_vec()
        } else {
            lags_ms.iter().map(|ms| ms * 1e-3).collect()
        };
        let name = match self {
            MismatchArg::All => "all",
            MismatchArg::Nominal => "none",
            MismatchArg::Omega => "omega",
            MismatchArg::Zeta => "zeta",
            MismatchArg::Accel => "accel",
            MismatchArg::Lag => "lag",
        };
        Ok(Mismatch::group(name, &lags)?)
    }
}

/// `v` has `n` finite entries; else an error naming `what` (a flag or field).
pub fn check_vector(what: &str, v: &[f64], n: usize, unit: &'static str) -> CliResult {
    if v.len() != n {
        return Err(CliError::WrongLength {
            what: what.to_string(),
            got: v.len(),
            expected: n,
            unit,
        });
    }
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(CliError::NonFinite {
            what: what.to_string(),
            index,
            value: v[index],
            unit,
        }),
        None => Ok(()),
    }
}

/// `x` is finite and > 0; else an error naming `what`.
pub fn check_positive(what: &str, x: f64, unit: &'static str, example: &'static str) -> CliResult {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(CliError::NotPositive {
            what: what.to_string(),
            value: x,
            unit,
            example,
        })
    }
}

/// A frame of a robot: `--urdf`, `--base`, `--frame` (for `kinematics` and
/// `oscillation`).
#[derive(Debug, clap::Args)]
pub struct FrameArgs {
    /// URDF file [default: the bundled robots/panda_beam.urdf].
    #[arg(long, value_name = "PATH")]
    urdf: Option<std::path::PathBuf>,
    /// Base link.
    #[arg(long, value_name = "LINK", default_value = "panda_link0")]
    base: String,
    /// The frame (for `oscillation`: the beam frame {b}).
    #[arg(long, value_name = "LINK", default_value = "beam")]
    frame: String,
}

impl FrameArgs {
    /// The chain from the base to the frame.
    pub fn chain(&self) -> CliResult<beam_handling::kinematics::Chain> {
        crate::chains::chain(self.urdf.as_deref(), &self.base, &self.frame)
    }
}

/// The beam's parameters: `--omega-n`, `--zeta`, `--length`, each defaulting
/// to the paper's estimate.
#[derive(Debug, clap::Args)]
pub struct BeamArgs {
    /// Beam natural frequency ω_n, rad/s [default: the paper's estimate].
    #[arg(long, value_name = "RAD/S")]
    omega_n: Option<f64>,
    /// Beam damping ratio ζ [default: the paper's estimate].
    #[arg(long, value_name = "Z")]
    zeta: Option<f64>,
    /// Pendulum length l, m [default: the paper's estimate].
    #[arg(long, value_name = "M")]
    length: Option<f64>,
}

impl BeamArgs {
    /// The checked parameters.
    pub fn params(&self) -> CliResult<beam_handling::model::BeamParams> {
        let d = beam_handling::model::BeamParams::estimated();
        Ok(beam_handling::model::BeamParams::new(
            self.omega_n.unwrap_or(d.omega_n),
            self.zeta.unwrap_or(d.zeta),
            self.length.unwrap_or(d.length),
        )?)
    }
}

/// An Ipopt option `NAME=VALUE` of `--ipopt-option`: an integer value (no
/// `.` or exponent) is passed as an integer option, another number as a real
/// one, anything else as a string; Ipopt checks name and type when the solver
/// is built.
pub fn parse_ipopt_option(s: &str) -> Result<(String, OptionValue), String> {
    let Some((name, value)) = s.split_once('=') else {
        return Err(format!(
            "'{s}' is not NAME=VALUE; e.g. --ipopt-option mu_oracle=probing or bound_push=1e-4"
        ));
    };
    let (name, value) = (name.trim(), value.trim());
    let value = if let Ok(i) = value.parse::<i32>() {
        OptionValue::Int(i)
    } else if let Ok(x) = value.parse::<f64>() {
        OptionValue::Num(x)
    } else {
        OptionValue::Str(value.to_string())
    };
    Ok((name.to_string(), value))
}
