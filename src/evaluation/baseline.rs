//! The input-shaping baseline: a shaper designed at the beam's linearised
//! frequency, applied to a plan's 1 kHz joint trajectory in joint or
//! Cartesian space, with its feasibility.

use super::EvaluationError;
use crate::execution::{JointTrajectory, LimitUsage};
use crate::ocp::{PaperTask, Planner};
use crate::shaping::{
    CartesianOptions, Shaper, ShaperKind, SnappedShaper, beam_path_deviation,
    shape_cartesian_trajectory, shape_joint_trajectory,
};
use std::fmt;

/// Where the shaper is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
pub enum ShapingSpace {
    /// Convolve the joint trajectory ([`shape_joint_trajectory`]).
    Joint,
    /// Convolve the beam-frame motion, then differential IK
    /// ([`shape_cartesian_trajectory`]).
    Cartesian,
}

impl ShapingSpace {
    /// What the paper did: Cartesian for T1 and T2, joint space for T3 (where
    /// Cartesian shaping became infeasible on the robot).
    pub fn paper_choice(task: PaperTask) -> Self {
        match task {
            PaperTask::T1 | PaperTask::T2 => ShapingSpace::Cartesian,
            PaperTask::T3 => ShapingSpace::Joint,
        }
    }

    /// Parse `joint` or `cartesian`.
    pub fn parse(name: &str) -> Result<Self, EvaluationError> {
        match name.trim().to_ascii_lowercase().as_str() {
            "joint" => Ok(ShapingSpace::Joint),
            "cartesian" => Ok(ShapingSpace::Cartesian),
            other => Err(EvaluationError::InvalidOptions(format!(
                "shaping space '{other}'; use joint or cartesian"
            ))),
        }
    }
}

impl fmt::Display for ShapingSpace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ShapingSpace::Joint => "joint",
            ShapingSpace::Cartesian => "Cartesian",
        })
    }
}

/// A shaped version of a plan's joint trajectory.
#[derive(Debug, Clone)]
pub struct ShapedMotion {
    /// Shaper family.
    pub kind: ShaperKind,
    /// Where it was applied.
    pub space: ShapingSpace,
    /// The shaper as applied (snapped to the trajectory's dt).
    pub shaper: SnappedShaper,
    /// The shaped 1 kHz joint trajectory (rest to rest).
    pub trajectory: JointTrajectory,
    /// Duration of the shaped motion, s (the plan's t_f + the shaper's duration).
    pub duration: f64,
    /// Why the shaped trajectory is not executable (a hardware limit, or the
    /// differential IK's tracking bound), or `None`.
    pub infeasible_reason: Option<String>,
    /// Worst use of each hardware limit, if the limit check passed.
    pub limit_usage: Option<LimitUsage>,
    /// Largest distance of the beam-frame origin from the unshaped path, m.
    pub path_deviation: f64,
    /// Cartesian only: largest beam-frame position and orientation tracking
    /// errors of the differential IK, m and rad.
    pub tracking_error: Option<(f64, f64)>,
}

impl ShapedMotion {
    /// True if the shaped trajectory passes every check.
    pub fn is_feasible(&self) -> bool {
        self.infeasible_reason.is_none()
    }
}

/// The design frequency of the shapers: the beam's undamped frequency
/// linearised at its rest angle in the orientation R_b(q0) of the task's
/// start ([`crate::model::Pendulum::linearized_frequency`]), rad/s.
pub fn design_frequency(planner: &Planner, q0: &[f64]) -> crate::Result<f64> {
    Ok(planner.setup_model()?.linearized_frequency_at(q0)?)
}

/// Design a `kind` shaper at ω = `omega` (rad/s) with the planning model's ζ
/// (EI family: the default 5 % tolerance) and apply it to a plan's 1 kHz joint
/// trajectory `original` (e.g. [`super::Planned::execution`]'s) in `space`.
/// Infeasibility is reported in the result.
pub fn shape_plan(
    planner: &Planner,
    original: &JointTrajectory,
    kind: ShaperKind,
    omega: f64,
    space: ShapingSpace,
    cartesian: &CartesianOptions,
) -> crate::Result<ShapedMotion> {
    let shaper = Shaper::design(kind, omega, planner.settings().beam.zeta)?;
    let limits = &planner.settings().limits;
    let (trajectory, snapped, infeasible_reason, limit_usage, tracking_error) = match space {
        ShapingSpace::Joint => {
            let s = shape_joint_trajectory(original, &shaper, limits)?;
            let (reason, usage) = match s.limit_check {
                Ok(u) => (None, Some(u)),
                Err(e) => (Some(e.to_string()), None),
            };
            (s.trajectory, s.shaper, reason, usage, None)
        }
        ShapingSpace::Cartesian => {
            let s =
                shape_cartesian_trajectory(planner.chain(), original, &shaper, limits, cartesian)?;
            let usage = s.limit_check.ok();
            (
                s.trajectory,
                s.shaper,
                s.infeasible_reason,
                usage,
                Some((s.max_position_error, s.max_orientation_error)),
            )
        }
    };
    let path_deviation = beam_path_deviation(planner.chain(), original, &trajectory)?;
    Ok(ShapedMotion {
        kind,
        space,
        shaper: snapped,
        duration: trajectory.duration(),
        trajectory,
        infeasible_reason,
        limit_usage,
        path_deviation,
        tracking_error,
    })
}
