//! From a task to an optimum: build the NLP of OCP (11) or the aOCP and solve
//! it with the backend [`OcpSettings::solver`] names (Ipopt by default, or
//! the Riccati backend, falling back to Ipopt as
//! [`super::RiccatiSettings::fallback`] says). Planning stops at the optimum;
//! executing it on a plant (1 kHz simulation, limit check, residual
//! vibration) is [`crate::execution`]'s.
//!
//! # Which solves are errors
//! [`Planner::solve`] returns `Ok` for every solve the solver finished, whatever
//! its [`SolveStatus`] (look at [`SolveStats::status`]; the Riccati backend's
//! status is reported as its Ipopt equivalent); [`Planner::plan`]
//! (and [`Optimum::converged`]) turn a non-success status into
//! [`OcpError::NotConverged`], carrying the status. `Err` otherwise means the
//! problem could not be built or Ipopt could not run.

use super::OcpError;
use super::grid::TimeGrid;
use super::guess::{cartesian_quintic_guess, joint_quintic_guess, nearest_ik};
use super::layout::Layout;
use super::nlp::{CopyTerminal, Objective, OcpNlp, Terminal};
use super::settings::{
    Bounds, InitialGuess, OcpSettings, RobustMethod, RobustSettings, ScenarioTerminal,
    SensitivityTerminal, SolverBackend,
};
use super::task::Task;
use crate::integrator::Rk4;
use crate::kinematics::Chain;
use crate::model::{
    Dynamics, Pendulum, RigidArm, ScenarioSetup, SensitivityParameter, SensitivitySetup,
    SetupModel, StateLayout, equilibrium_sensitivity,
};
use crate::solver::ipopt::{IpoptSolver, Solution, SolveStatus, WarmStart};
use nalgebra::DMatrix;
use std::time::Instant;

/// The URDF of the paper's setup shipped with the crate (Franka Panda + beam
/// frame `beam`, base `panda_link0`).
pub const PANDA_BEAM_URDF: &str = include_str!("../../robots/panda_beam.urdf");

/// Which model the OCP plans with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum PlanModel {
    /// OCP (11): arm + beam pendulum.
    Beam,
    /// aOCP (Definition 1): rigid arm only; the beam is ignored when planning
    /// (but the plan is still executed on the beam model for evaluation).
    RigidArm,
}

/// Where the time of a solve went, s.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
#[non_exhaustive]
pub struct Timings {
    /// Building the NLP (target, reachability, guess, sparsity).
    pub build: f64,
    /// The solver call: Ipopt itself plus callbacks, plus the wait for the
    /// process-wide Ipopt lock ([`Solution::lock_wait_seconds`]); for the
    /// Riccati backend, setting up its stagewise form and workspace plus its
    /// solve (no lock). After a fallback, both attempts.
    pub solve: f64,
    /// Of `solve`, the time in our callbacks.
    pub callbacks: f64,
}

/// How the solve ended.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[non_exhaustive]
pub struct SolveStats {
    /// The solver's status (the Riccati backend's as its Ipopt equivalent,
    /// [`crate::solver::riccati::IpmStatus::ipopt_equivalent`]).
    pub status: SolveStatus,
    /// Solver iterations (after a fallback, the Riccati attempt's included,
    /// see [`SolveStats::fallback`]).
    pub iterations: usize,
    /// Objective at the last iterate.
    pub objective: f64,
    /// Max constraint violation at the last iterate.
    pub constraint_violation: f64,
    /// Timings.
    pub timings: Timings,
    /// The aOCP solve that made the starting point
    /// ([`InitialGuess::RigidOptimum`]; `None` for the other guesses). Its
    /// iterations are included in `iterations` and its times in `timings`.
    pub start: Option<StartSolve>,
    /// The backend that produced this iterate: Ipopt after a fallback.
    pub backend: SolverBackend,
    /// Why the Riccati backend, selected, did not produce it (`None`: no
    /// fallback). A failed attempt's iterations and time are included in
    /// `iterations` and `timings.solve`.
    pub fallback: Option<Fallback>,
}

/// Why a plan asked of the Riccati backend came from Ipopt
/// ([`super::RiccatiSettings::fallback`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[non_exhaustive]
pub enum Fallback {
    /// The model is not one the stagewise form carries (a robust plan's
    /// scenario copies or sensitivities); the Riccati backend did not run.
    Unsupported,
    /// The Riccati solve ended without converging.
    NotConverged {
        /// Its status.
        status: crate::solver::riccati::IpmStatus,
        /// Its iterations.
        iterations: usize,
        /// Its time (setup and solve), s.
        seconds: f64,
    },
}

impl Fallback {
    /// One line for people: why the plan came from Ipopt.
    pub fn describe(&self) -> String {
        match self {
            Fallback::Unsupported => {
                "Riccati backend does not support this model (robust plan); solved by Ipopt".into()
            }
            Fallback::NotConverged {
                status, iterations, ..
            } => format!(
                "Riccati backend ended {status} after {iterations} iterations; solved by Ipopt"
            ),
        }
    }
}

/// The aOCP solve behind an [`InitialGuess::RigidOptimum`] start.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[non_exhaustive]
pub struct StartSolve {
    /// Ipopt's status of the aOCP (the start is its last iterate, converged or not).
    pub status: SolveStatus,
    /// Ipopt iterations of the aOCP.
    pub iterations: usize,
    /// Its timings (its build, its Ipopt call, its callbacks), s.
    pub timings: Timings,
}

/// The result of a finished solve: the optimal (or last) states and controls
/// on the time grid, how the solve went, and Ipopt's raw solution for warm
/// starts. Execute it with [`crate::execution::execute`].
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct Optimum {
    /// Task name.
    pub task: String,
    /// Planning model.
    pub model: PlanModel,
    /// Start configuration q0, rad (the task's).
    pub q0: Vec<f64>,
    /// The time grid t_k = k·h, k = 0..=N.
    pub grid: TimeGrid,
    /// The layout of the states ([q, θ, q̇, θ̇] for the beam, [q, q̇] for the aOCP).
    pub layout: StateLayout,
    /// States x_0..x_N (N+1 × nx).
    pub states: DMatrix<f64>,
    /// Controls u_0..u_{N−1} (N × n), rad/s², held over each interval.
    pub controls: DMatrix<f64>,
    /// How the solve went.
    pub stats: SolveStats,
    /// The solver's raw solution (x in the NLP layout, multipliers with
    /// Ipopt's signs): warm start. From the Riccati backend
    /// ([`SolveStats::backend`]) the multipliers are its own, mapped to the
    /// NLP's rows and variables, so an Ipopt warm start from it is a
    /// primal-dual one.
    pub solution: Solution,
    /// The parameters of the sensitivities S_p = ∂θ/∂p the states carry after
    /// θ (as beam rows of [`Optimum::layout`]; empty unless planned with
    /// [`RobustMethod::Sensitivity`]).
    pub sensitivities: &'static [SensitivityParameter],
}

impl Optimum {
    /// True if the solver converged ([`SolveStatus::is_success`]).
    pub fn is_converged(&self) -> bool {
        self.stats.status.is_success()
    }

    /// This optimum if the solver converged, else [`OcpError::NotConverged`].
    pub fn converged(self) -> Result<Self, OcpError> {
        if self.is_converged() {
            return Ok(self);
        }
        Err(OcpError::NotConverged {
            backend: self.stats.backend,
            status: self.stats.status,
            iterations: self.stats.iterations,
            violation: self.stats.constraint_violation,
            travel_time: self.grid.travel_time(),
            solve_seconds: self.stats.timings.solve,
        })
    }

    /// Travel time t_f = N·h, s.
    pub fn travel_time(&self) -> f64 {
        self.grid.travel_time()
    }

    /// Write the solution at h: `t, q1..qn, [theta,] dq1..dqn, [dtheta,] u1..un`
    /// (K scenario copies: `theta1..thetaK`; [`Optimum::sensitivities`]:
    /// `S_omega_n` after `theta` and `dS_omega_n` after `dtheta`)
    /// (row k is node k; `u` of row k is held on [t_k, t_{k+1}); the last row's u is `nan`).
    pub fn write_solution_csv(&self, path: impl AsRef<std::path::Path>) -> Result<(), OcpError> {
        let path = path.as_ref();
        let (l, nx) = (self.layout, self.layout.nx());
        let mut header = vec!["t".to_string()];
        // One beam: `theta`, `dtheta`; K scenario copies: `theta1`..`thetaK`.
        // Sensitivity rows after θ: `S_omega_n`, `dS_omega_n`, … .
        let copies = l.beams.saturating_sub(self.sensitivities.len());
        let beam_name = |base: &str, j: usize| match (copies, j.checked_sub(copies)) {
            (_, Some(p)) => {
                let dot = if base == "theta" { "" } else { "d" };
                match self.sensitivities[p] {
                    SensitivityParameter::OmegaN => format!("{dot}S_omega_n"),
                    SensitivityParameter::Zeta => format!("{dot}S_zeta"),
                }
            }
            (1, None) => base.to_string(),
            _ => format!("{base}{}", j + 1),
        };
        header.extend((1..=l.n).map(|j| format!("q{j}")));
        header.extend((0..l.beams).map(|j| beam_name("theta", j)));
        header.extend((1..=l.n).map(|j| format!("dq{j}")));
        header.extend((0..l.beams).map(|j| beam_name("dtheta", j)));
        header.extend((1..=l.n).map(|j| format!("u{j}")));
        let rows = self.states.nrows();
        crate::io::write_csv(
            path,
            header.iter().map(String::as_str),
            rows,
            |k, record| {
                record.field(self.grid.time(k))?;
                for i in 0..nx {
                    record.field(self.states[(k, i)])?;
                }
                for j in 0..l.n {
                    let u = if k < self.controls.nrows() {
                        self.controls[(k, j)]
                    } else {
                        f64::NAN
                    };
                    record.field(u)?;
                }
                Ok(())
            },
        )
        .map_err(|source| OcpError::Io {
            path: path.display().to_string(),
            source,
        })
    }
}

/// The beams of the model an NLP is built for: none (the rigid arm), one
/// (OCP 11) or the scenario copies, with the nominal copy's index and how the
/// other copies end (and the robust settings that weight them).
#[derive(Clone, Copy)]
struct Beams<'a> {
    pendulums: &'a [Pendulum],
    /// δ_j of each copy (ω_n(1 + δ_j)).
    offsets: &'a [f64],
    nominal: usize,
    others: Option<(ScenarioTerminal, RobustSettings)>,
    /// Sensitivity rows after the copies ([`RobustMethod::Sensitivity`]).
    sensitivity: Option<SensitivityRows>,
}

/// The sensitivities S_p = ∂θ/∂p a model carries after its beam (one copy),
/// and the penalty weight of their terminal rest (`None`: hard).
#[derive(Clone, Copy)]
struct SensitivityRows {
    pendulum: Pendulum,
    parameters: &'static [SensitivityParameter],
    penalty: Option<f64>,
}

impl<'a> Beams<'a> {
    fn copies(
        pendulums: &'a [Pendulum],
        offsets: &'a [f64],
        nominal: usize,
        others: Option<(ScenarioTerminal, RobustSettings)>,
    ) -> Self {
        Self {
            pendulums,
            offsets,
            nominal,
            others,
            sensitivity: None,
        }
    }
}

/// Plans tasks for one robot (a chain to the beam frame) with fixed settings.
#[derive(Debug, Clone)]
pub struct Planner {
    chain: Chain,
    settings: OcpSettings,
    bounds: Bounds,
}

impl Planner {
    /// A planner for `chain` (base to the beam frame {b}).
    /// Errors: the settings do not fit the chain ([`OcpSettings::validate`]).
    pub fn new(chain: Chain, settings: OcpSettings) -> crate::Result<Self> {
        settings.validate(chain.dof())?;
        let bounds = settings.bounds(chain.dof())?;
        Ok(Self {
            chain,
            settings,
            bounds,
        })
    }

    /// A planner for the Franka Panda with the beam frame of `robots/panda_beam.urdf`.
    pub fn panda(settings: OcpSettings) -> crate::Result<Self> {
        Self::new(
            Chain::from_urdf_str(PANDA_BEAM_URDF, "panda_link0", "beam")?,
            settings,
        )
    }

    /// The settings.
    pub fn settings(&self) -> &OcpSettings {
        &self.settings
    }

    /// The chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The beam setup model of these settings (for simulation and equilibria).
    pub fn setup_model(&self) -> crate::Result<SetupModel> {
        let pendulum = Pendulum {
            params: self.settings.beam,
            acceleration: self.settings.acceleration,
        };
        Ok(SetupModel::new(self.chain.clone(), pendulum)?)
    }

    /// The time grid of `task`: its travel time on this planner's step h
    /// ([`TimeGrid::new`]), at most [`OcpSettings::max_intervals`] intervals
    /// ([`OcpError::HorizonTooLong`]).
    pub fn grid(&self, task: &Task) -> Result<TimeGrid, OcpError> {
        let grid = TimeGrid::new(task.travel_time, self.settings.step)?;
        let limit = self.settings.max_intervals;
        if grid.intervals() > limit {
            return Err(OcpError::HorizonTooLong {
                travel_time: task.travel_time,
                step: grid.step(),
                intervals: grid.intervals() as f64,
                limit,
                fix: "use a shorter travel time, or raise OcpSettings::max_intervals \
                      (the NLP's size and solve time grow with it)",
            });
        }
        Ok(grid)
    }

    /// Build the NLP of `task` for the beam model: OCP (11) with the nominal
    /// beam (whatever [`OcpSettings::robust`] says; see [`Planner::build_robust`]).
    pub fn build_beam(&self, task: &Task) -> crate::Result<OcpNlp<SetupModel>> {
        let setup = self.setup_model()?;
        let copies = [setup.pendulum];
        self.build(task, setup, Beams::copies(&copies, &[0.0], 0, None))
    }

    /// Build the NLP of `task` for the rigid arm (aOCP).
    pub fn build_rigid(&self, task: &Task) -> crate::Result<OcpNlp<RigidArm>> {
        self.build(
            task,
            RigidArm {
                n: self.chain.dof(),
            },
            Beams::copies(&[], &[], 0, None),
        )
    }

    /// The scenario model of robust settings `robust`: the beam copies at
    /// ω_n(1 + δ_j) ([`RobustSettings::offsets`]).
    pub fn scenario_model(&self, robust: &RobustSettings) -> crate::Result<ScenarioSetup> {
        robust.validate()?;
        let nominal = self.setup_model()?.pendulum;
        Ok(ScenarioSetup::new(
            self.chain.clone(),
            nominal,
            &robust.offsets(),
        )?)
    }

    /// Build the robust NLP of `task` ([`OcpSettings::robust`], required):
    /// the scenario model's copies with the nominal (middle) one ending at
    /// rest as in OCP (11), the others as [`RobustMethod::Scenarios`]'s
    /// `terminal` says.
    pub fn build_robust(&self, task: &Task) -> crate::Result<OcpNlp<ScenarioSetup>> {
        let robust = self.robust_settings()?;
        let model = self.scenario_model(&robust)?;
        let RobustMethod::Scenarios { terminal, .. } = robust.method else {
            return Err(OcpError::InvalidSettings(
                "build_robust builds the scenario method; \
                 RobustMethod::Sensitivity is built by build_sensitivity"
                    .into(),
            )
            .into());
        };
        let pendulums = model.pendulums().to_vec();
        let nominal = model.nominal_copy();
        let offsets = model.offsets().to_vec();
        let beams = Beams::copies(&pendulums, &offsets, nominal, Some((terminal, robust)));
        self.build(task, model, beams)
    }

    fn robust_settings(&self) -> Result<RobustSettings, OcpError> {
        self.settings.robust.ok_or_else(|| {
            OcpError::InvalidSettings(
                "robust planning needs OcpSettings::robust; set it with with_robust".into(),
            )
        })
    }

    /// The sensitivity model of these settings: the nominal beam with
    /// S = ∂θ/∂ω_n ([`SensitivitySetup`]).
    pub fn sensitivity_model(&self) -> crate::Result<SensitivitySetup> {
        let nominal = self.setup_model()?.pendulum;
        Ok(SensitivitySetup::new(self.chain.clone(), nominal)?)
    }

    /// Build the robust NLP of `task` for [`RobustMethod::Sensitivity`]
    /// ([`OcpSettings::robust`], required): OCP (11) on the
    /// [`Planner::sensitivity_model`], with S_N = ∂θ*/∂ω_n(R_f) and Ṡ_N = 0 as
    /// bounds or as a penalty ([`SensitivityTerminal`]).
    pub fn build_sensitivity(&self, task: &Task) -> crate::Result<OcpNlp<SensitivitySetup>> {
        let robust = self.robust_settings()?;
        robust.validate()?;
        let RobustMethod::Sensitivity { terminal } = robust.method else {
            return Err(OcpError::InvalidSettings(
                "build_sensitivity builds RobustMethod::Sensitivity; \
                 the scenario method is built by build_robust"
                    .into(),
            )
            .into());
        };
        let model = self.sensitivity_model()?;
        // First-order energy of a beam at ω_n(1 ± δ): (δω_n)² times S's.
        let dw = robust.half_width * model.pendulum.params.omega_n;
        let penalty = match terminal {
            SensitivityTerminal::Hard => None,
            SensitivityTerminal::Penalty { weight } => Some(weight * dw * dw),
        };
        let nominal = [model.pendulum];
        let mut beams = Beams::copies(&nominal, &[0.0], 0, None);
        beams.sensitivity = Some(SensitivityRows {
            pendulum: model.pendulum,
            parameters: model.parameters(),
            penalty,
        });
        self.build(task, model, beams)
    }

    fn build<D: Dynamics>(
        &self,
        task: &Task,
        model: D,
        beams: Beams<'_>,
    ) -> crate::Result<OcpNlp<D>> {
        let n = self.chain.dof();
        task.validate(&self.chain)?;
        let grid = self.grid(task)?;
        let intervals = grid.intervals();
        let target = task.resolve(&self.chain)?;
        let b = &self.bounds;
        for j in 0..n {
            if task.q0[j] < b.q_lower[j] || task.q0[j] > b.q_upper[j] {
                return Err(OcpError::InvalidTask(format!(
                    "q0[{j}] = {} rad is outside the joint limits [{}, {}]",
                    task.q0[j], b.q_lower[j], b.q_upper[j]
                ))
                .into());
            }
        }
        let q_final = crate::kinematics::inverse_kinematics(
            &self.chain,
            &task.q0,
            &target.position,
            &target.rotation,
            &b.q_lower,
            &b.q_upper,
        )?;

        let k_beams = beams.pendulums.len();
        let k_sens = beams.sensitivity.map_or(0, |s| s.parameters.len());
        let state = StateLayout::scenarios(n, k_beams + k_sens);
        let t = &self.settings.terminal;
        let terminal_rows = 3 * usize::from(t.position) + 3 * usize::from(t.orientation);
        let layout = Layout {
            state,
            intervals,
            terminal_rows,
        };
        let mut x0 = vec![0.0; state.nx()];
        x0[state.q()].copy_from_slice(&task.q0);
        // θ_j,0 = θ*_j(R_b(q0)) and θ*_j(R_f) of each copy.
        let mut rest_angles = Vec::with_capacity(k_beams);
        for (j, p) in beams.pendulums.iter().enumerate() {
            x0[state.theta_of(j)] =
                crate::model::rest_state(&self.chain, p, &task.q0)?[state.theta_index()];
            rest_angles.push(if t.beam_at_rest {
                Some(p.equilibrium(&target.rotation)?)
            } else {
                None
            });
        }
        // S_p,0 = ∂θ*/∂p(R_b(q0)) and ∂θ*/∂p(R_f) of each sensitivity.
        let mut sensitivity_rests = Vec::with_capacity(k_sens);
        if let Some(sens) = beams.sensitivity {
            let at = |rotation: &nalgebra::Matrix3<f64>| {
                equilibrium_sensitivity(&sens.pendulum, rotation)
            };
            let mut kin = crate::kinematics::FrameKinematics::new(n);
            self.chain.pose_jacobian(&task.q0, &mut kin)?;
            let start = at(&kin.rotation)?;
            let end = at(&target.rotation)?;
            for (p, param) in sens.parameters.iter().enumerate() {
                let (s0, sf) = match param {
                    SensitivityParameter::OmegaN => (start, end),
                    SensitivityParameter::Zeta => (0.0, 0.0),
                };
                x0[state.theta_of(k_beams + p)] = s0;
                sensitivity_rests.push(sf);
            }
        }

        // Only the nominal copy carries the stage weights of θ and θ̇.
        let w = &self.settings.weights;
        let beam_weights = |weight: f64| {
            (0..state.beams).map(move |j| if j == beams.nominal { weight } else { 0.0 })
        };
        let mut q = vec![w.q; n];
        q.extend(beam_weights(w.theta));
        q.extend(std::iter::repeat_n(w.dq, n));
        q.extend(beam_weights(w.dtheta));
        let objective = Objective {
            q,
            r: w.control_weights(n)?,
            rho: w.rho,
        };
        // One beam: θ_N through `Terminal::theta` (as OCP 11, re-solvable with
        // new beam parameters); copies: each through its `CopyTerminal`.
        let single = state.beams == 1;
        let terminal = Terminal {
            target,
            position: t.position,
            orientation: t.orientation,
            rest: t.rest,
            theta: if single { rest_angles[0] } else { None },
        };
        let mut copies = Vec::new();
        if !single {
            for (j, p) in beams.pendulums.iter().enumerate() {
                let weight = match beams.others {
                    Some((t, r)) if j != beams.nominal || !r.nominal_rest => {
                        r.copy_weight(t, beams.offsets[j])
                    }
                    _ => None,
                };
                // Minimax: the weight goes to the copy's epigraph row, not the objective.
                let minimax = matches!(beams.others, Some((ScenarioTerminal::Minimax { .. }, _)));
                let (penalty, epigraph) = if minimax {
                    (None, weight)
                } else {
                    (weight, None)
                };
                let Some(rest_angle) = rest_angles[j] else {
                    continue;
                };
                copies.push(CopyTerminal {
                    theta: state.theta_of(j),
                    dtheta: state.dtheta_of(j),
                    rest_angle,
                    omega: p.params.omega_n,
                    penalty,
                    epigraph,
                });
            }
        }
        if let (Some(sens), true) = (beams.sensitivity, t.beam_at_rest) {
            for (p, &rest_angle) in sensitivity_rests.iter().enumerate() {
                copies.push(CopyTerminal {
                    theta: state.theta_of(k_beams + p),
                    dtheta: state.dtheta_of(k_beams + p),
                    rest_angle,
                    omega: sens.pendulum.params.omega_n,
                    penalty: sens.penalty,
                    epigraph: None,
                });
            }
        }

        let guess = match self.settings.initial_guess {
            InitialGuess::JointQuintic => {
                joint_quintic_guess(&task.q0, &q_final, intervals, grid.step())
            }
            InitialGuess::NearestJointQuintic => {
                let nearest = nearest_ik(&self.chain, &task.q0, &target, &b.q_lower, &b.q_upper)?;
                let end = nearest.as_deref().unwrap_or(&q_final);
                joint_quintic_guess(&task.q0, end, intervals, grid.step())
            }
            InitialGuess::CartesianQuintic | InitialGuess::RigidOptimum => {
                cartesian_quintic_guess(&self.chain, &task.q0, &target, intervals, grid.step())?
            }
        };
        let mut start = vec![0.0; layout.num_variables()];
        for k in 0..=intervals {
            let xo = layout.x(k);
            start[xo..xo + state.nx()].copy_from_slice(&x0);
            for j in 0..n {
                start[xo + j] = guess.q[(k, j)];
                start[xo + state.dq() + j] = guess.dq[(k, j)];
            }
            if k < intervals {
                for j in 0..n {
                    start[layout.u(k) + j] = guess.u[(k, j)];
                }
            }
        }
        let rk4 = Rk4::new(self.settings.step, self.settings.substeps)?;
        let mut nlp = OcpNlp::new(
            model,
            rk4,
            self.chain.clone(),
            layout,
            x0,
            objective,
            terminal,
            b,
            start,
        );
        nlp.set_copy_terminals(copies);
        Ok(nlp)
    }

    /// x_0 = [q0, θ*(R_b(q0)), 0, 0] and θ_N = θ*(R_{b,t_f}) (if imposed) for the beam model.
    fn beam_boundary(
        &self,
        task: &Task,
        target: &super::task::ResolvedTarget,
    ) -> crate::Result<(Vec<f64>, Option<f64>)> {
        let p = Pendulum {
            params: self.settings.beam,
            acceleration: self.settings.acceleration,
        };
        let x0 = crate::model::rest_state(&self.chain, &p, &task.q0)?;
        let theta_f = if self.settings.terminal.beam_at_rest {
            Some(p.equilibrium(&target.rotation)?)
        } else {
            None
        };
        Ok((x0, theta_f))
    }

    /// A copy of this planner with other beam parameters (validated).
    pub fn with_beam(&self, beam: crate::model::BeamParams) -> crate::Result<Planner> {
        crate::model::BeamParams::new(beam.omega_n, beam.zeta, beam.length)?;
        let mut p = self.clone();
        p.settings.beam = beam;
        Ok(p)
    }

    /// Re-solve a beam NLP built for `task` (by any planner with the same chain,
    /// step and limits) with this planner's beam parameters, without rebuilding
    /// it, warm-started from a previous solution of it: Ipopt with
    /// [`OcpSettings::resolve_warm_start`], the Riccati backend from its x
    /// (with [`super::RiccatiSettings::options`]). Returns any finished solve, like
    /// [`Planner::solve`]. It re-solves the nominal OCP (11) of
    /// [`Planner::build_beam`], whatever [`OcpSettings::robust`] says.
    pub fn resolve_beam_warm(
        &self,
        task: &Task,
        nlp: &mut OcpNlp<SetupModel>,
        previous: &Solution,
    ) -> crate::Result<Optimum> {
        let start = Instant::now();
        let target = task.resolve(&self.chain)?;
        let (x0, theta_f) = self.beam_boundary(task, &target)?;
        let mut x = previous.x.clone();
        x[..x0.len()].copy_from_slice(&x0);
        nlp.set_model(self.setup_model()?, x0, theta_f);
        nlp.set_start(&x);
        let mut warm = previous.warm_start();
        warm.x = x;
        self.solve_nlp(task, PlanModel::Beam, nlp, start, Some(&warm))
    }

    /// Build and solve `task` with the beam model (OCP 11; the robust OCP of
    /// [`Planner::build_robust`] if [`OcpSettings::robust`] is set, whose
    /// optimum's states carry every beam copy) or the rigid arm (aOCP). `Ok`
    /// for every finished solve, converged or not (see the module docs).
    pub fn solve(&self, task: &Task, model: PlanModel) -> crate::Result<Optimum> {
        let start = Instant::now();
        match model {
            PlanModel::Beam
                if matches!(
                    self.settings.robust.map(|r| r.method),
                    Some(RobustMethod::Sensitivity { .. })
                ) =>
            {
                let mut nlp = self.build_sensitivity(task)?;
                let mut optimum = self.solve_nlp(task, model, &mut nlp, start, None)?;
                optimum.sensitivities = nlp.model().parameters();
                Ok(optimum)
            }
            PlanModel::Beam if self.settings.robust.is_some() => {
                let mut nlp = self.build_robust(task)?;
                self.solve_beam_nlp(task, &mut nlp, start)
            }
            PlanModel::Beam => {
                let mut nlp = self.build_beam(task)?;
                self.solve_beam_nlp(task, &mut nlp, start)
            }
            PlanModel::RigidArm => {
                let mut nlp = self.build_rigid(task)?;
                self.solve_nlp(task, model, &mut nlp, start, None)
            }
        }
    }

    /// Solve a freshly built beam NLP (nominal or robust) from the start
    /// [`OcpSettings::initial_guess`] asks for: with
    /// [`InitialGuess::RigidOptimum`], the aOCP is solved first and the beam
    /// solve gets what is left of [`IpoptOptions::max_wall_time`].
    ///
    /// [`IpoptOptions::max_wall_time`]: crate::solver::ipopt::IpoptOptions::max_wall_time
    fn solve_beam_nlp<D: Dynamics + Clone>(
        &self,
        task: &Task,
        nlp: &mut OcpNlp<D>,
        start: Instant,
    ) -> crate::Result<Optimum> {
        if self.settings.initial_guess != InitialGuess::RigidOptimum {
            return self.solve_nlp(task, PlanModel::Beam, nlp, start, None);
        }
        let rigid = self.start_from_rigid(task, nlp)?;
        let mut beam = self.clone();
        if let Some(budget) = &mut beam.settings.ipopt.max_wall_time {
            *budget = budget_left(*budget, start.elapsed().as_secs_f64());
        }
        let mut optimum = beam.solve_nlp(task, PlanModel::Beam, nlp, start, None)?;
        let (r, s) = (&rigid.stats, &mut optimum.stats);
        s.iterations += r.iterations;
        s.timings.build -= r.timings.solve;
        s.timings.solve += r.timings.solve;
        s.timings.callbacks += r.timings.callbacks;
        s.start = Some(StartSolve {
            status: r.status,
            iterations: r.iterations,
            timings: r.timings,
        });
        Ok(optimum)
    }

    /// Solve the aOCP of `task` and make its optimum, with the model of `nlp`
    /// integrated along its controls from x_0, `nlp`'s starting point
    /// ([`InitialGuess::RigidOptimum`]; `nlp` built for `task` by this
    /// planner, any beam model). Returns the aOCP's optimum (also when it did
    /// not converge: its last iterate is still a start).
    pub fn start_from_rigid<D: Dynamics>(
        &self,
        task: &Task,
        nlp: &mut OcpNlp<D>,
    ) -> crate::Result<Optimum> {
        use crate::solver::Nlp;
        let rigid = self.solve(task, PlanModel::RigidArm)?;
        let layout = nlp.layout().clone();
        let (n, nx) = (layout.state.n, layout.nx());
        let mut start = vec![0.0; layout.num_variables()];
        nlp.initial_point(&mut start);
        let rk4 = Rk4::new(self.settings.step, self.settings.substeps)?;
        let mut ws = rk4.workspace(nlp.model());
        let (mut u, mut next) = (vec![0.0; n], vec![0.0; nx]);
        for k in 0..layout.intervals {
            for (j, uj) in u.iter_mut().enumerate() {
                *uj = rigid.controls[(k, j)];
            }
            let (xk, xn) = (layout.x(k), layout.x(k + 1));
            rk4.step(nlp.model(), &mut ws, &start[xk..xk + nx], &u, &mut next);
            start[layout.u(k)..layout.u(k) + n].copy_from_slice(&u);
            start[xn..xn + nx].copy_from_slice(&next);
        }
        nlp.set_start(&start);
        Ok(rigid)
    }

    /// [`Planner::solve`], with a solve that did not converge turned into
    /// [`OcpError::NotConverged`].
    pub fn plan(&self, task: &Task, model: PlanModel) -> crate::Result<Optimum> {
        Ok(self.solve(task, model)?.converged()?)
    }

    /// Solve a built NLP of `task` (warm-started if `warm` is given: Ipopt
    /// with [`OcpSettings::resolve_warm_start`], the Riccati backend from
    /// `warm.x`) with the backend [`OcpSettings::solver`] names. `start` is
    /// when the work began (the build time is measured from it). `Ok` for
    /// every finished solve; with the Riccati backend and
    /// [`super::RiccatiSettings::fallback`] off, a model it does not support
    /// is an [`OcpError::BackendSetting`].
    pub fn solve_nlp<D: Dynamics + Clone>(
        &self,
        task: &Task,
        model: PlanModel,
        nlp: &mut OcpNlp<D>,
        start: Instant,
        warm: Option<&WarmStart>,
    ) -> crate::Result<Optimum> {
        let grid = self.grid(task)?;
        let build = start.elapsed().as_secs_f64();
        let t_solve = Instant::now();
        let budget = self.settings.ipopt.max_wall_time;
        let (solution, backend, fallback) = match self.settings.solver {
            SolverBackend::Ipopt => (
                self.solve_ipopt(nlp, warm, budget)?,
                SolverBackend::Ipopt,
                None,
            ),
            SolverBackend::Riccati => on_pool(self.settings.parallel_stages, || {
                self.solve_riccati(task, nlp, warm)
            })?,
        };
        let solve = t_solve.elapsed().as_secs_f64();
        let iterations = solution.iterations
            + match fallback {
                Some(Fallback::NotConverged { iterations, .. }) => iterations,
                _ => 0,
            };
        let layout = nlp.layout().clone();
        let (n, nx, intervals) = (layout.state.n, layout.nx(), layout.intervals);
        let mut states = DMatrix::zeros(intervals + 1, nx);
        let mut controls = DMatrix::zeros(intervals, n);
        for k in 0..=intervals {
            for i in 0..nx {
                states[(k, i)] = solution.x[layout.x(k) + i];
            }
            if k < intervals {
                for j in 0..n {
                    controls[(k, j)] = solution.x[layout.u(k) + j];
                }
            }
        }
        Ok(Optimum {
            task: task.name.clone(),
            model,
            q0: task.q0.clone(),
            grid,
            layout: layout.state,
            states,
            controls,
            stats: SolveStats {
                status: solution.status,
                iterations,
                objective: solution.objective,
                constraint_violation: solution.constraint_violation,
                timings: Timings {
                    build,
                    solve,
                    callbacks: solution.callback_seconds,
                },
                start: None,
                backend,
                fallback,
            },
            solution,
            sensitivities: &[],
        })
    }

    /// Ipopt on `nlp` (warm-started from `warm` with
    /// [`OcpSettings::resolve_warm_start`]) within the wall-time budget
    /// `max_wall_time` (s; `None`: none).
    fn solve_ipopt<D: Dynamics>(
        &self,
        nlp: &mut OcpNlp<D>,
        warm: Option<&WarmStart>,
        max_wall_time: Option<f64>,
    ) -> crate::Result<Solution> {
        let mut options = self.settings.ipopt.clone();
        options.max_wall_time = max_wall_time;
        if warm.is_some() {
            options.warm_start = self.settings.resolve_warm_start;
        }
        Ok(IpoptSolver::new(options)?.solve_with(nlp, warm, None)?)
    }

    /// The Riccati backend on `nlp` (from `warm.x` if given), or Ipopt as
    /// [`super::RiccatiSettings::fallback`] says: the solution, the backend
    /// that made it and the fallback's reason. The plan's wall-time budget
    /// (`ipopt.max_wall_time`, s) bounds both solves together: a fallback
    /// gets what the Riccati attempt left of it, and none runs once it is
    /// spent (the Riccati iterate is returned as it ended).
    fn solve_riccati<D: Dynamics + Clone>(
        &self,
        task: &Task,
        nlp: &mut OcpNlp<D>,
        warm: Option<&WarmStart>,
    ) -> crate::Result<(Solution, SolverBackend, Option<Fallback>)> {
        let fallback = self.settings.riccati.fallback;
        if crate::solver::riccati::check_supported(nlp.layout()).is_err() {
            if !fallback {
                return Err(OcpError::BackendSetting {
                    backend: SolverBackend::Riccati,
                    setting: "model",
                    value: format!("{} beam rows", nlp.layout().state.beams),
                    rule: "is not supported: the stagewise OCP carries one beam or none \
                           (robust plans have several)",
                    fix: "turn RiccatiSettings::fallback on (on the command line: drop --no-fallback), \
                          or use the Ipopt backend",
                }
                .into());
            }
            let solution = self.solve_ipopt(nlp, warm, self.settings.ipopt.max_wall_time)?;
            return Ok((solution, SolverBackend::Ipopt, Some(Fallback::Unsupported)));
        }
        if let Some(w) = warm {
            nlp.set_start(&w.x);
        }
        let run = super::backend::solve_riccati(self, task, nlp)?;
        let budget = self.settings.ipopt.max_wall_time;
        let spent = run.solution.wall_seconds;
        if run.status.is_success() || !fallback || budget.is_some_and(|b| b <= spent) {
            return Ok((run.solution, SolverBackend::Riccati, None));
        }
        let record = Fallback::NotConverged {
            status: run.status,
            iterations: run.solution.iterations,
            seconds: run.solution.wall_seconds,
        };
        let left = budget.map(|b| budget_left(b, spent));
        let solution = self.solve_ipopt(nlp, warm, left)?;
        Ok((solution, SolverBackend::Ipopt, Some(record)))
    }
}

/// What is left of a wall-time budget of `budget` s after `spent` s; once it
/// is spent, the smallest positive budget, which stops a solve at iteration 0.
pub(super) fn budget_left(budget: f64, spent: f64) -> f64 {
    (budget - spent).max(f64::MIN_POSITIVE)
}

/// The Riccati `solve` on a worker of a rayon pool if `parallel` (feature
/// `parallel`), so that its stage passes can split with `rayon::join`
/// ([`OcpSettings::parallel_stages`]); else on this thread. On a worker
/// already (a parallel sweep) it runs in place. From outside any pool it
/// runs on this thread's own pool ([`on_caller_pool`]), not on the global one:
/// a worker that waits in a `join` takes jobs injected into its pool, and in
/// a pool shared by several calling threads those are other threads' whole
/// plans, so a short plan could wait inside a long one to the end. Not for
/// Ipopt: one that holds Ipopt's lock must not start another Ipopt solve
/// ([`crate::solver::SolverError::NestedSolve`]).
fn on_pool<R: Send>(parallel: bool, solve: impl FnOnce() -> R + Send) -> R {
    #[cfg(feature = "parallel")]
    if parallel {
        if rayon::current_thread_index().is_some() {
            return rayon::scope(|_| solve());
        }
        return on_caller_pool(solve);
    }
    let _ = parallel;
    solve()
}

/// `solve` on the calling thread's own pool, of as many workers as the
/// global pool, built on the thread's first plan and dropped with the
/// thread; on the calling thread if its workers cannot be started.
#[cfg(feature = "parallel")]
fn on_caller_pool<R: Send>(solve: impl FnOnce() -> R + Send) -> R {
    thread_local! {
        static POOL: Option<rayon::ThreadPool> = rayon::ThreadPoolBuilder::new()
            .num_threads(rayon::current_num_threads())
            .build()
            .ok();
    }
    POOL.with(|pool| match pool {
        Some(pool) => pool.install(solve),
        None => solve(),
    })
}
