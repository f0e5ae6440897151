//! From a task to an executable plan: build the NLP, solve it with Ipopt,
//! simulate the result at 1 kHz on the beam model and check every hardware limit.

use super::OcpError;
use super::guess::{cartesian_quintic_guess, joint_quintic_guess};
use super::layout::Layout;
use super::nlp::{Objective, OcpNlp, Terminal};
use super::reach::inverse_kinematics;
use super::settings::{Bounds, HessianMode, InitialGuess, OcpSettings};
use super::task::Task;
use crate::integrator::Rk4;
use crate::kinematics::Chain;
use crate::model::{Dynamics, Pendulum, RigidArm, SetupModel, StateLayout};
use crate::simulation::{
    ResidualVibration, Simulation, SimulationOptions, residual_vibration, simulate,
};
use crate::solver::ipopt::{
    HessianApproximation, IpoptOptions, IpoptSolver, Solution, SolveStatus, WarmStart,
    WarmStartOptions,
};
use crate::trajectory::{JointTrajectory, LimitUsage};
use nalgebra::DMatrix;
use std::time::Instant;

/// The URDF of the paper's setup shipped with the crate (Franka Panda + beam
/// frame `beam`, base `panda_link0`).
pub const PANDA_BEAM_URDF: &str = include_str!("../../robots/panda_beam.urdf");

/// Which model the OCP plans with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanModel {
    /// OCP (11): arm + beam pendulum.
    Beam,
    /// aOCP (Definition 1): rigid arm only; the beam is ignored when planning
    /// (but the plan is still executed on the beam model for evaluation).
    RigidArm,
}

/// Where the time went, s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Timings {
    /// Building the NLP (target, reachability, guess, sparsity).
    pub build: f64,
    /// The Ipopt call (Ipopt itself plus callbacks).
    pub solve: f64,
    /// Of `solve`, the time in our callbacks.
    pub callbacks: f64,
    /// 1 kHz simulation, residual vibration and limit check.
    pub evaluate: f64,
    /// Everything.
    pub total: f64,
}

/// An executable plan.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Task name.
    pub task: String,
    /// Planning model.
    pub model: PlanModel,
    /// Ipopt status.
    pub status: SolveStatus,
    /// Ipopt iterations.
    pub iterations: usize,
    /// Optimal objective.
    pub objective: f64,
    /// Max constraint violation at the solution.
    pub max_constraint_violation: f64,
    /// Timings.
    pub timings: Timings,
    /// Interval h, s.
    pub step: f64,
    /// Optimal states x_0..x_N (N+1 × nx; [q, θ, q̇, θ̇] or [q, q̇]).
    pub states: DMatrix<f64>,
    /// Optimal controls u_0..u_{N−1} (N × n), rad/s², held over each interval.
    pub controls: DMatrix<f64>,
    /// The plan executed on the beam model at 1 kHz, then 5 s at rest.
    pub simulation: Simulation,
    /// The 1 kHz joint reference of the motion (t ∈ [0, t_f]), limit-checked.
    pub trajectory: JointTrajectory,
    /// Worst use of each hardware limit.
    pub limit_usage: LimitUsage,
    /// θ at t_f of the simulation, rad.
    pub theta_tf: f64,
    /// Residual vibration ∫|θ − θ*| over 5 s after t_f (simulation).
    pub residual: ResidualVibration,
    /// Ipopt's raw solution (x in the NLP layout, multipliers): warm start.
    pub solution: Solution,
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
    pub fn new(chain: Chain, settings: OcpSettings) -> Result<Self, OcpError> {
        let bounds = settings.bounds(chain.dof())?;
        settings.weights.control_weights(chain.dof())?;
        crate::model::BeamParams::new(
            settings.beam.omega_n,
            settings.beam.zeta,
            settings.beam.length,
        )?;
        Ok(Self {
            chain,
            settings,
            bounds,
        })
    }

    /// A planner for the Franka Panda with the beam frame of `robots/panda_beam.urdf`.
    pub fn panda(settings: OcpSettings) -> Result<Self, OcpError> {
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
    pub fn setup_model(&self) -> Result<SetupModel, OcpError> {
        let pendulum = Pendulum {
            params: self.settings.beam,
            acceleration: self.settings.acceleration,
        };
        Ok(SetupModel::new(self.chain.clone(), pendulum)?)
    }

    fn intervals(&self, task: &Task) -> Result<usize, OcpError> {
        let h = self.settings.step;
        let n = (task.travel_time / h).round();
        if !(n >= 3.0 && (n * h - task.travel_time).abs() <= 1e-9 * task.travel_time.max(1.0)) {
            return Err(OcpError::TravelTimeGrid {
                travel_time: task.travel_time,
                step: h,
            });
        }
        Ok(n as usize)
    }

    /// Build the NLP of `task` for the beam model.
    pub fn build_beam(&self, task: &Task) -> Result<OcpNlp<SetupModel>, OcpError> {
        let setup = self.setup_model()?;
        self.build(task, setup, true)
    }

    /// Build the NLP of `task` for the rigid arm (aOCP).
    pub fn build_rigid(&self, task: &Task) -> Result<OcpNlp<RigidArm>, OcpError> {
        self.build(
            task,
            RigidArm {
                n: self.chain.dof(),
            },
            false,
        )
    }

    fn build<D: Dynamics>(&self, task: &Task, model: D, beam: bool) -> Result<OcpNlp<D>, OcpError> {
        let n = self.chain.dof();
        task.validate(&self.chain)?;
        let intervals = self.intervals(task)?;
        let target = task.resolve(&self.chain)?;
        let b = &self.bounds;
        for j in 0..n {
            if task.q0[j] < b.q_lower[j] || task.q0[j] > b.q_upper[j] {
                return Err(OcpError::InvalidTask(format!(
                    "q0[{j}] = {} rad is outside the joint limits [{}, {}]",
                    task.q0[j], b.q_lower[j], b.q_upper[j]
                )));
            }
        }
        let q_final = inverse_kinematics(&self.chain, &task.q0, &target, &b.q_lower, &b.q_upper)?;

        let state = if beam {
            StateLayout::beam(n)
        } else {
            StateLayout::rigid(n)
        };
        let t = &self.settings.terminal;
        let terminal_rows = 3 * usize::from(t.position) + 3 * usize::from(t.orientation);
        let layout = Layout {
            state,
            intervals,
            terminal_rows,
        };
        let (x0, theta_f) = if beam {
            self.beam_boundary(task, &target)?
        } else {
            let mut x0 = vec![0.0; state.nx()];
            x0[state.q()].copy_from_slice(&task.q0);
            (x0, None)
        };

        let w = &self.settings.weights;
        let mut q = vec![w.q; n];
        if beam {
            q.push(w.theta);
        }
        q.extend(std::iter::repeat_n(w.dq, n));
        if beam {
            q.push(w.dtheta);
        }
        let objective = Objective {
            q,
            r: w.control_weights(n)?,
            rho: w.rho,
        };
        let terminal = Terminal {
            target,
            position: t.position,
            orientation: t.orientation,
            rest: t.rest,
            theta: theta_f,
        };

        let guess = match self.settings.initial_guess {
            InitialGuess::JointQuintic => {
                joint_quintic_guess(&task.q0, &q_final, intervals, self.settings.step)
            }
            InitialGuess::CartesianQuintic => cartesian_quintic_guess(
                &self.chain,
                &task.q0,
                &target,
                intervals,
                self.settings.step,
            )?,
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
        Ok(OcpNlp::new(
            model,
            rk4,
            self.chain.clone(),
            layout,
            x0,
            objective,
            terminal,
            b,
            start,
        ))
    }

    /// x_0 = [q0, θ*(R_b(q0)), 0, 0] and θ_N = θ*(R_{b,t_f}) (if imposed) for the beam model.
    fn beam_boundary(
        &self,
        task: &Task,
        target: &super::task::ResolvedTarget,
    ) -> Result<(Vec<f64>, Option<f64>), OcpError> {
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
    pub fn with_beam(&self, beam: crate::model::BeamParams) -> Result<Planner, OcpError> {
        crate::model::BeamParams::new(beam.omega_n, beam.zeta, beam.length)?;
        let mut p = self.clone();
        p.settings.beam = beam;
        Ok(p)
    }

    /// Re-solve a beam NLP built for `task` (by any planner with the same chain,
    /// step and limits) with this planner's beam parameters, without rebuilding
    /// it, warm-started from a previous solution of it.
    pub fn resolve_beam_warm(
        &self,
        task: &Task,
        nlp: &mut OcpNlp<SetupModel>,
        previous: &Solution,
    ) -> Result<Plan, OcpError> {
        let start = Instant::now();
        let target = task.resolve(&self.chain)?;
        let (x0, theta_f) = self.beam_boundary(task, &target)?;
        let mut x = previous.x.clone();
        x[..x0.len()].copy_from_slice(&x0);
        nlp.set_model(self.setup_model()?, x0, theta_f);
        nlp.set_start(&x);
        let mut warm = previous.warm_start();
        warm.x = x;
        self.solve_and_evaluate(task, PlanModel::Beam, nlp, start, Some(&warm))
    }

    /// Ipopt options of these settings: [`OcpSettings::ipopt`] with the Hessian
    /// mode of [`OcpSettings::hessian`].
    pub fn ipopt_options(&self) -> IpoptOptions {
        let mut o = self.settings.ipopt.clone();
        o.hessian = match self.settings.hessian {
            HessianMode::LimitedMemory => HessianApproximation::LimitedMemory,
            HessianMode::Exact => HessianApproximation::Exact,
        };
        o
    }

    /// Plan `task` with the beam model (OCP 11) or the rigid arm (aOCP).
    pub fn plan(&self, task: &Task, model: PlanModel) -> Result<Plan, OcpError> {
        let start = Instant::now();
        match model {
            PlanModel::Beam => {
                let mut nlp = self.build_beam(task)?;
                self.solve_and_evaluate(task, model, &mut nlp, start, None)
            }
            PlanModel::RigidArm => {
                let mut nlp = self.build_rigid(task)?;
                self.solve_and_evaluate(task, model, &mut nlp, start, None)
            }
        }
    }

    /// Solve a built NLP (warm-started if `warm` is given) and turn the
    /// solution into a checked plan. `start` is when the work began.
    pub fn solve_and_evaluate<D: Dynamics>(
        &self,
        task: &Task,
        model: PlanModel,
        nlp: &mut OcpNlp<D>,
        start: Instant,
        warm: Option<&WarmStart>,
    ) -> Result<Plan, OcpError> {
        let build = start.elapsed().as_secs_f64();
        let mut options = self.ipopt_options();
        if warm.is_some() {
            // The previous optimum is close but not optimal for the new problem:
            // small pushes keep its active set, a moderate μ lets it move.
            options.warm_start = WarmStartOptions {
                bound_push: 1e-6,
                bound_frac: 1e-6,
                slack_bound_push: 1e-6,
                slack_bound_frac: 1e-6,
                mult_bound_push: 1e-6,
                mu_init: Some(1e-4),
            };
        }
        let solver = IpoptSolver::new(options)?;
        let t_solve = Instant::now();
        let solution = solver.solve_with(nlp, warm, None)?;
        let solve = t_solve.elapsed().as_secs_f64();
        if !solution.status.is_success() {
            let status = solution.status.ipopt_name().to_string();
            return Err(match solution.status {
                SolveStatus::InfeasibleProblemDetected
                | SolveStatus::RestorationFailed
                | SolveStatus::ErrorInStepComputation => OcpError::Infeasible {
                    status,
                    iterations: solution.iterations,
                    violation: solution.constraint_violation,
                    travel_time: task.travel_time,
                    solve_seconds: solve,
                },
                _ => OcpError::SolveFailed {
                    status,
                    iterations: solution.iterations,
                    violation: solution.constraint_violation,
                    solve_seconds: solve,
                },
            });
        }
        let t_eval = Instant::now();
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
        // Execute on the beam model (also for the aOCP) at 1 kHz.
        let setup = self.setup_model()?;
        let x0 = setup.rest_state(&task.q0)?;
        let simulation = simulate(
            &setup,
            &x0,
            &controls,
            self.settings.step,
            &SimulationOptions::default(),
        )?;
        let residual = residual_vibration(&setup, &simulation)?;
        let end = simulation.motion_end;
        let trajectory = JointTrajectory {
            dt: simulation.dt,
            position: simulation.states.view((0, 0), (end + 1, n)).into_owned(),
            velocity: simulation
                .states
                .view((0, n + 1), (end + 1, n))
                .into_owned(),
            acceleration: simulation.inputs.view((0, 0), (end + 1, n)).into_owned(),
        };
        let limit_usage = trajectory.check_limits(&self.settings.limits)?;
        let theta_tf = simulation.states[(end, n)];
        let evaluate = t_eval.elapsed().as_secs_f64();
        Ok(Plan {
            task: task.name.clone(),
            model,
            status: solution.status,
            iterations: solution.iterations,
            objective: solution.objective,
            max_constraint_violation: solution.constraint_violation,
            timings: Timings {
                build,
                solve,
                callbacks: solution.callback_seconds,
                evaluate,
                total: start.elapsed().as_secs_f64(),
            },
            step: self.settings.step,
            states,
            controls,
            simulation,
            trajectory,
            limit_usage,
            theta_tf,
            residual,
            solution,
        })
    }
}

impl Plan {
    /// Write the optimal solution at h: `t, q1..qn, [theta,] dq1..dqn, [dtheta,] u1..un`
    /// (row k is node k; `u` of row k is held on [t_k, t_{k+1}); the last row's u is `nan`).
    pub fn write_solution_csv(&self, path: impl AsRef<std::path::Path>) -> Result<(), OcpError> {
        use std::fmt::Write as _;
        let path = path.as_ref();
        let (n, nx) = (self.controls.ncols(), self.states.ncols());
        let beam = nx == StateLayout::beam(n).nx();
        let mut header = vec!["t".to_string()];
        header.extend((1..=n).map(|j| format!("q{j}")));
        if beam {
            header.push("theta".into());
        }
        header.extend((1..=n).map(|j| format!("dq{j}")));
        if beam {
            header.push("dtheta".into());
        }
        header.extend((1..=n).map(|j| format!("u{j}")));
        let mut text = header.join(",");
        text.push('\n');
        for k in 0..self.states.nrows() {
            let _ = write!(text, "{}", k as f64 * self.step);
            for i in 0..nx {
                let _ = write!(text, ",{}", self.states[(k, i)]);
            }
            for j in 0..n {
                let u = if k < self.controls.nrows() {
                    self.controls[(k, j)]
                } else {
                    f64::NAN
                };
                let _ = write!(text, ",{u}");
            }
            text.push('\n');
        }
        std::fs::write(path, text).map_err(|source| {
            OcpError::Trajectory(crate::trajectory::TrajectoryError::Io {
                path: path.display().to_string(),
                source,
            })
        })
    }
}
