//! # beam_handling
//!
//! Fast, vibration-free point-to-point motions for a robot arm carrying a
//! flexible beam, without extra sensors: an implementation of S. Mamedov et al.,
//! *An Optimal Open-Loop Strategy for Handling a Flexible Beam with a Robot
//! Manipulator* (arXiv:2210.00578), in Rust, solved with Ipopt.
//!
//! ## The model
//! The arm tracks joint accelerations, q̈ = u (eq. 1). The beam is a pendulum of
//! length l on a spring-damper joint at the beam frame {b} (eq. 6):
//!
//! θ̈ = −2ζω_n θ̇ − ω_n² θ + (1/l) iᵀR_z'(θ)ᵀR_bᵀ(g − p̈_b)
//!      − iᵀR_z'(θ)ᵀR_bᵀS(ω̇_b)R_bR_z(θ)i + iᵀR_z'(θ)ᵀR_bᵀS(ω_b)ᵀS(ω_b)R_bR_z(θ)i,
//!
//! whose linearised frequency shifts with the orientation of {b} (eqs. 7–9). The
//! setup state is x = [q, θ, q̇, θ̇] (eq. 10). See [`model`].
//!
//! ## The plan
//! OCP (11): from rest at q0 to rest at a beam-frame pose in t_f = N·h, minimise
//! Σ (x_k − x_0)ᵀQ(x_k − x_0) + u_kᵀRu_k + ρ‖u_k − u_{k−1}‖² subject to the
//! RK4-discretised dynamics (multiple shooting), the robot's derated position,
//! velocity, acceleration and jerk limits, and the terminal pose with the beam at
//! rest at its equilibrium θ*(R_{b,t_f}). The rigid baseline (aOCP) drops the beam.
//! See [`ocp`]; the NLP is solved by Ipopt through [`solver::ipopt`].
//!
//! ## Quick start
//! ```no_run
//! use beam_handling::execution::{SimulationOptions, plan_and_execute};
//! use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner};
//!
//! # fn main() -> Result<(), beam_handling::Error> {
//! let planner = Planner::panda(OcpSettings::default())?;
//! let task = PaperTask::T1.task(0.44);
//! // Solve OCP (11), then execute the optimum on the beam model at 1 kHz
//! // (fails if Ipopt did not converge or a hardware limit is violated).
//! let (optimum, execution) =
//!     plan_and_execute(&planner, &task, PlanModel::Beam, &SimulationOptions::default())?;
//! println!("{} in {} iterations, residual vibration {:.2e} rad·s",
//!          optimum.stats.status.ipopt_name(), optimum.stats.iterations,
//!          execution.residual.integral_abs);
//! // 1 kHz joint-velocity reference for Franka's joint-velocity interface,
//! // written only if it passes every hardware limit:
//! execution.trajectory.write_velocity_csv("t1_velocity.csv", &planner.settings().limits)?;
//! # Ok(()) }
//! ```
//!
//! ## Also here
//! Kinematics from URDF with analytic derivatives ([`kinematics`]), RK4 with
//! sensitivities ([`integrator`]), 1 kHz execution of a motion on a plant: simulation, residual
//! vibration, limit checks and CSV export ([`execution`]), parameter
//! estimation from Franka logs and from beam properties, and the paper's metric
//! V ([`estimation`]), input shapers ([`shaping`]), and the comparison of the
//! OCP with its baselines under model mismatch, travel-time sweeps and plots
//! ([`evaluation`]).
//!
//! Ipopt (Debian's 3.11 with sequential MUMPS) is not thread-safe: every solve
//! holds a process-wide lock, so solves from several threads run one at a time.
#![deny(missing_docs)]

pub mod error;
pub mod estimation;
pub mod evaluation;
pub mod execution;
mod fmt;
pub mod integrator;
mod io;
pub mod kinematics;
pub mod model;
pub mod ocp;
pub mod shaping;
mod simd;
pub mod solver;

pub use error::{Error, Result};
