//! Execution of a motion on a plant: 1 kHz simulation, the joint trajectory
//! it commands, the hardware-limit check and the residual vibration.
//!
//! A [`Motion`] is joint accelerations held on intervals of h from rest at q0
//! (an [`Optimum`]'s controls, or a shaped 1 kHz trajectory). [`Plant::execute`]
//! starts the plant at rest ([`crate::model::rest_state`]), simulates the motion
//! at `dt` (RK4, one step per sample) and then `settle_time` s more with u = 0
//! (once the arm is at rest, within [`crate::model::REST_TRAVEL`] and
//! [`crate::model::REST_VELOCITY_CHANGE`], only the beam is integrated, with {b}
//! fixed), and measures:
//! - the joint trajectory on t ∈ [0, t_f] at dt (q and q̇ of the plant, q̈ the
//!   commanded input), checked against the hardware limits
//!   ([`JointTrajectory::limit_report`]) — its CSV writers check again and
//!   refuse to write a violating trajectory;
//! - θ(t_f) and the residual vibration V = ∫_{t_f}^{t_f+settle} |θ − θ*| dt about
//!   θ* where the arm finally rests ([`residual_of`]).
//!
//! [`free_oscillation`] measures period and log decrement of a ring-down.

mod oscillation;
mod settle;
mod simulate;
mod trajectory;

pub use oscillation::{FreeOscillation, free_oscillation};
pub use simulate::{
    MAX_SIMULATION_SAMPLES, Residual, Simulation, SimulationOptions, residual_about, residual_of,
    simulate,
};
pub use trajectory::{
    DEFAULT_LIMIT_TOLERANCE, JointTrajectory, LimitKind, LimitUsage, LimitViolation,
    TrajectoryError,
};

use crate::kinematics::Limits;
use crate::model::{BeamPlant, LaggedSetup, SetupModel};
use crate::ocp::{Optimum, PlanModel, Planner, Task};
use nalgebra::DMatrix;

/// A motion from rest at `q0`: joint accelerations held on intervals of `step`.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// Start configuration, rad (the beam at rest at its equilibrium there).
    pub q0: Vec<f64>,
    /// q̈ per interval (rows) and joint (columns), rad/s².
    pub controls: DMatrix<f64>,
    /// Interval length, s (a whole multiple of the simulation step).
    pub step: f64,
}

impl Motion {
    /// The motion of an optimum: its controls at its step h from its q0.
    pub fn from_optimum(optimum: &Optimum) -> Self {
        Self {
            q0: optimum.q0.clone(),
            controls: optimum.controls.clone(),
            step: optimum.grid.step(),
        }
    }

    /// The accelerations of a 1 kHz (or any dt) joint trajectory: rows
    /// 0..N−1 held on [t_k, t_k + dt), so the motion ends at its last sample.
    pub fn from_trajectory(traj: &JointTrajectory) -> Result<Self, TrajectoryError> {
        traj.validate()?;
        let rows = traj.len() - 1;
        Ok(Self {
            q0: traj.position.row(0).iter().copied().collect(),
            controls: traj.acceleration.rows(0, rows).into_owned(),
            step: traj.dt,
        })
    }

    /// Duration of the motion, s.
    pub fn duration(&self) -> f64 {
        self.controls.nrows() as f64 * self.step
    }
}

/// A plant to execute motions on.
#[derive(Debug, Clone)]
pub enum Plant {
    /// Ideal velocity tracking (q̈ = u), possibly other beam parameters.
    Setup(SetupModel),
    /// Lagging velocity loop.
    Lagged(LaggedSetup),
}

/// A motion executed on a plant.
#[derive(Debug, Clone)]
pub struct Execution {
    /// The simulation (states in the plant's layout; θ at index n), through
    /// the settle time.
    pub simulation: Simulation,
    /// The joint trajectory at the simulation step on t ∈ [0, t_f]: q and q̇
    /// of the plant, q̈ the commanded input (zero in the last sample).
    pub trajectory: JointTrajectory,
    /// Worst use of each hardware limit by `trajectory` (above 1: violated).
    pub limit_usage: LimitUsage,
    /// The worst limit violation of `trajectory`, if any.
    pub limit_violation: Option<LimitViolation>,
    /// θ at t_f, rad.
    pub theta_tf: f64,
    /// Residual vibration after t_f.
    pub residual: Residual,
}

impl Execution {
    /// True if the trajectory passed the limit check.
    pub fn is_within_limits(&self) -> bool {
        self.limit_violation.is_none()
    }

    /// The trajectory if it passed the limit check, else its
    /// [`TrajectoryError::LimitViolation`].
    pub fn checked_trajectory(&self) -> Result<&JointTrajectory, TrajectoryError> {
        match self.limit_violation {
            Some(v) => Err(v.into()),
            None => Ok(&self.trajectory),
        }
    }
}

impl Plant {
    /// Number of arm joints.
    pub fn dof(&self) -> usize {
        match self {
            Plant::Setup(m) => m.chain.dof(),
            Plant::Lagged(m) => m.chain.dof(),
        }
    }

    /// Execute `motion` from rest (the beam at this plant's θ*(R_b(q0))),
    /// check its trajectory against `limits` and measure the residual
    /// vibration after it (see the module docs).
    pub fn execute(
        &self,
        motion: &Motion,
        limits: &Limits,
        options: &SimulationOptions,
    ) -> crate::Result<Execution> {
        match self {
            Plant::Setup(m) => run(m, &m.rest_state(&motion.q0)?, motion, limits, options),
            Plant::Lagged(m) => run(m, &m.rest_state(&motion.q0)?, motion, limits, options),
        }
    }
}

/// Execute an optimum on `plant` ([`Plant::execute`] of [`Motion::from_optimum`]).
pub fn execute(
    optimum: &Optimum,
    plant: &Plant,
    limits: &Limits,
    options: &SimulationOptions,
) -> crate::Result<Execution> {
    plant.execute(&Motion::from_optimum(optimum), limits, options)
}

/// Plan `task` and execute it on the planning model at `options`' step: the
/// one call of a command line. Errors if Ipopt did not converge
/// ([`OcpError::NotConverged`](crate::ocp::OcpError::NotConverged)) or the trajectory violates a hardware limit
/// ([`TrajectoryError::LimitViolation`], which names joint, time and excess).
pub fn plan_and_execute(
    planner: &Planner,
    task: &Task,
    model: PlanModel,
    options: &SimulationOptions,
) -> crate::Result<(Optimum, Execution)> {
    let optimum = planner.plan(task, model)?;
    let plant = Plant::Setup(planner.setup_model()?);
    let execution = execute(&optimum, &plant, &planner.settings().limits, options)?;
    execution.checked_trajectory()?;
    Ok((optimum, execution))
}

fn run<P: BeamPlant>(
    plant: &P,
    x0: &[f64],
    motion: &Motion,
    limits: &Limits,
    options: &SimulationOptions,
) -> crate::Result<Execution> {
    let simulation = simulate(plant, x0, &motion.controls, motion.step, options)?;
    let residual = residual_of(plant, &simulation)?;
    let (n, end) = (plant.dof(), simulation.motion_end);
    // The plant's q̇ sits where the setup layout puts it (the lagged plant
    // appends its reference velocity after that layout).
    let dq = crate::model::StateLayout::beam(n).dq();
    let trajectory = JointTrajectory::new(
        simulation.dt,
        leading_block(&simulation.states, end + 1, 0, n),
        leading_block(&simulation.states, end + 1, dq, n),
        leading_block(&simulation.inputs, end + 1, 0, n),
    )?;
    let (limit_usage, limit_violation) = trajectory.limit_report(limits)?;
    let theta_tf = simulation.states[(end, plant.theta_index())];
    Ok(Execution {
        simulation,
        trajectory,
        limit_usage,
        limit_violation,
        theta_tf,
        residual,
    })
}

/// Rows 0..rows of columns first..first + cols of `m`, copied column by column
/// (contiguous runs of the column-major storage).
fn leading_block(m: &DMatrix<f64>, rows: usize, first: usize, cols: usize) -> DMatrix<f64> {
    let mut data = Vec::with_capacity(rows * cols);
    for column in m.as_slice().chunks_exact(m.nrows()).skip(first).take(cols) {
        data.extend_from_slice(&column[..rows]);
    }
    DMatrix::from_vec(rows, cols, data)
}
