//! Point-to-point tasks: start at rest in q0, end at rest at a beam-frame pose.

use super::OcpError;
use crate::kinematics::{Chain, FrameKinematics};
use nalgebra::{Matrix3, Rotation3, Vector3};
use std::f64::consts::PI;

/// Where the beam frame {b} must be at t_f.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// Absolute pose in the base frame: position (m) and rotation R_{b,t_f}.
    Absolute {
        /// p_{b,t_f}, m.
        position: Vector3<f64>,
        /// R_{b,t_f}.
        rotation: Matrix3<f64>,
    },
    /// Relative to the start pose: Δp in the base frame (m) and a final orientation.
    Relative {
        /// Δp = p_{b,t_f} − p_b(q0) in the base frame, m.
        displacement: Vector3<f64>,
        /// Final orientation.
        orientation: TargetOrientation,
    },
}

impl Target {
    /// [`Target::Absolute`] from the position of {b} in the base frame (m) and
    /// its orientation as URDF roll-pitch-yaw (rad): R = R_z(yaw)·R_y(pitch)·R_x(roll),
    /// i.e. roll about the base x axis first, then pitch about y, then yaw about z.
    /// Not checked here; [`Task::validate`] rejects non-finite numbers.
    pub fn from_position_rpy(position: [f64; 3], rpy: [f64; 3]) -> Target {
        let [roll, pitch, yaw] = rpy;
        Target::Absolute {
            position: Vector3::from(position),
            rotation: *Rotation3::from_euler_angles(roll, pitch, yaw).matrix(),
        }
    }
}

/// Final orientation of a [`Target::Relative`].
#[derive(Debug, Clone, PartialEq)]
pub enum TargetOrientation {
    /// Keep R_b(q0).
    Keep,
    /// A given rotation R_{b,t_f}.
    Rotation(Matrix3<f64>),
    /// The orientation R_b(q_ref) of the beam frame at a reference configuration q_ref (rad).
    OfConfiguration(Vec<f64>),
}

/// A point-to-point task: from rest at q0 to rest at `target` in N intervals of h.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// Short name, e.g. "T1".
    pub name: String,
    /// Start configuration q0 (rad), at rest.
    pub q0: Vec<f64>,
    /// Final beam-frame pose.
    pub target: Target,
    /// Travel time t_f, s (rounded to a whole number of intervals h by the OCP).
    pub travel_time: f64,
}

/// The beam frame's final pose, resolved for a chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResolvedTarget {
    /// p_{b,t_f}, m.
    pub position: Vector3<f64>,
    /// R_{b,t_f}.
    pub rotation: Matrix3<f64>,
}

/// q_O1 of the paper: beam horizontal (gravity lateral), rad.
pub const Q_O1: [f64; 7] = [
    -PI / 2.0,
    -PI / 6.0,
    0.0,
    -2.0 * PI / 3.0,
    0.0,
    PI / 2.0,
    PI / 4.0,
];
/// q_O2 of the paper: beam pointing up (gravity compresses), rad.
pub const Q_O2: [f64; 7] = [
    -PI / 2.0,
    -PI / 6.0,
    0.0,
    -2.0 * PI / 3.0,
    PI / 2.0,
    PI / 2.0,
    PI / 4.0,
];
/// q_O3 of the paper: beam pointing down (gravity extends), rad.
pub const Q_O3: [f64; 7] = [
    -PI / 2.0,
    -PI / 6.0,
    0.0,
    -2.0 * PI / 3.0,
    -PI / 2.0,
    PI / 2.0,
    PI / 4.0,
];

/// The paper's tasks (Sec. V-C).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PaperTask {
    /// T1: from q_O3, Δp = [−0.2, 0, 0] m, orientation kept; t_f ∈ {0.44, 0.50, 0.56} s.
    T1,
    /// T2: from q_O1, Δp = [0.2, 0, −0.2] m, orientation kept; t_f ∈ {0.46, 0.55, 0.62} s.
    T2,
    /// T3: from q_O2, Δp = [0.2, 0, −0.2] m, reorient to O1 rotated 90° about Z0;
    /// t_f ∈ {0.81, 0.90, 0.99} s.
    T3,
}

impl PaperTask {
    /// All three tasks.
    pub const ALL: [PaperTask; 3] = [PaperTask::T1, PaperTask::T2, PaperTask::T3];

    /// The travel times t_f1 < t_f2 < t_f3 of the paper's Table II, s.
    pub fn travel_times(self) -> [f64; 3] {
        match self {
            PaperTask::T1 => [0.44, 0.50, 0.56],
            PaperTask::T2 => [0.46, 0.55, 0.62],
            PaperTask::T3 => [0.81, 0.90, 0.99],
        }
    }

    /// Parse "T1", "t2", ...
    pub fn parse(name: &str) -> Result<Self, OcpError> {
        match name.trim().to_ascii_uppercase().as_str() {
            "T1" => Ok(PaperTask::T1),
            "T2" => Ok(PaperTask::T2),
            "T3" => Ok(PaperTask::T3),
            _ => Err(OcpError::InvalidTask(format!(
                "unknown paper task '{name}'; use T1, T2 or T3"
            ))),
        }
    }

    /// The task with travel time `travel_time` (s).
    pub fn task(self, travel_time: f64) -> Task {
        let (name, q0, dp, orientation) = match self {
            PaperTask::T1 => (
                "T1",
                Q_O3,
                Vector3::new(-0.2, 0.0, 0.0),
                TargetOrientation::Keep,
            ),
            PaperTask::T2 => (
                "T2",
                Q_O1,
                Vector3::new(0.2, 0.0, -0.2),
                TargetOrientation::Keep,
            ),
            PaperTask::T3 => {
                let mut q_ref = Q_O1;
                q_ref[6] = 3.0 * PI / 4.0;
                (
                    "T3",
                    Q_O2,
                    Vector3::new(0.2, 0.0, -0.2),
                    TargetOrientation::OfConfiguration(q_ref.to_vec()),
                )
            }
        };
        Task {
            name: name.to_string(),
            q0: q0.to_vec(),
            target: Target::Relative {
                displacement: dp,
                orientation,
            },
            travel_time,
        }
    }
}

impl Task {
    /// Check the task's numbers against a chain (lengths, finiteness, t_f > 0).
    pub fn validate(&self, chain: &Chain) -> Result<(), OcpError> {
        let n = chain.dof();
        check_vector("q0", &self.q0, n)?;
        if !(self.travel_time.is_finite() && self.travel_time > 0.0) {
            return Err(OcpError::InvalidTask(format!(
                "travel time {} s must be finite and positive; give t_f in s as a \
                 multiple of the step h, e.g. 0.44",
                self.travel_time
            )));
        }
        match &self.target {
            Target::Absolute { position, rotation } => {
                check_finite("target position", position.as_slice())?;
                check_rotation(rotation)?;
            }
            Target::Relative {
                displacement,
                orientation,
            } => {
                check_finite("target displacement", displacement.as_slice())?;
                match orientation {
                    TargetOrientation::Keep => {}
                    TargetOrientation::Rotation(r) => check_rotation(r)?,
                    TargetOrientation::OfConfiguration(q) => check_vector("reference q", q, n)?,
                }
            }
        }
        Ok(())
    }

    /// The final pose of {b} for `chain`.
    pub fn resolve(&self, chain: &Chain) -> crate::Result<ResolvedTarget> {
        self.validate(chain)?;
        let mut kin = FrameKinematics::new(chain.dof());
        match &self.target {
            Target::Absolute { position, rotation } => Ok(ResolvedTarget {
                position: *position,
                rotation: *rotation,
            }),
            Target::Relative {
                displacement,
                orientation,
            } => {
                chain.pose_jacobian(&self.q0, &mut kin)?;
                let position = kin.position + displacement;
                let rotation = match orientation {
                    TargetOrientation::Keep => kin.rotation,
                    TargetOrientation::Rotation(r) => *r,
                    TargetOrientation::OfConfiguration(q) => {
                        chain.pose_jacobian(q, &mut kin)?;
                        kin.rotation
                    }
                };
                Ok(ResolvedTarget { position, rotation })
            }
        }
    }
}

pub(crate) fn check_vector(what: &str, v: &[f64], n: usize) -> Result<(), OcpError> {
    if v.len() != n {
        return Err(OcpError::WrongLength {
            what: what.to_string(),
            expected: n,
            got: v.len(),
        });
    }
    check_finite(what, v)
}

pub(crate) fn check_finite(what: &str, v: &[f64]) -> Result<(), OcpError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(OcpError::NonFinite {
            what: what.to_string(),
            index,
        }),
        None => Ok(()),
    }
}

fn check_rotation(r: &Matrix3<f64>) -> Result<(), OcpError> {
    check_finite("target rotation", r.as_slice())?;
    let err = (r.transpose() * r - Matrix3::identity()).abs().max();
    if err > 1e-6 || r.determinant() < 0.0 {
        return Err(OcpError::InvalidTask(format!(
            "target rotation is not a rotation matrix (|RᵀR − I| = {err:.2e}, det = {:.3}); \
             give an orthonormal matrix with det +1",
            r.determinant()
        )));
    }
    Ok(())
}
