//! Errors of the kinematics layer.

use thiserror::Error;

/// What can go wrong when loading a URDF or evaluating kinematics.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum KinematicsError {
    /// The URDF file could not be read.
    #[error("cannot read URDF file '{path}': {source}; check the path")]
    Io {
        /// Path given.
        path: String,
        /// Underlying I/O error.
        source: std::io::Error,
    },
    /// The URDF text could not be parsed.
    #[error("cannot parse URDF: {0}; check that the file is valid URDF XML")]
    Parse(String),
    /// A link named by the caller is not in the URDF.
    #[error("link '{name}' is not in the URDF; known links: {known}")]
    UnknownLink {
        /// The name asked for.
        name: String,
        /// Comma-separated list of the URDF's links.
        known: String,
    },
    /// The frame cannot be reached from the base by following joints.
    #[error(
        "frame '{frame}' is not a descendant of base '{base}'; choose a base that is an ancestor of the frame"
    )]
    Unreachable {
        /// Base link.
        base: String,
        /// Target frame.
        frame: String,
    },
    /// A joint type this library cannot handle lies on the chain.
    #[error(
        "joint '{joint}' on the chain is {kind}; only revolute, continuous, prismatic and fixed joints are supported"
    )]
    UnsupportedJoint {
        /// Joint name.
        joint: String,
        /// Its URDF type.
        kind: String,
    },
    /// A number in the URDF is NaN or infinite.
    #[error("joint '{joint}' has a non-finite {what}; fix the URDF")]
    NonFinite {
        /// Joint name.
        joint: String,
        /// Which field.
        what: String,
    },
    /// A joint axis has zero length.
    #[error("joint '{joint}' has a zero-length axis; give a non-zero axis in the URDF")]
    ZeroAxis {
        /// Joint name.
        joint: String,
    },
    /// A vector argument has the wrong length.
    #[error("{what} has {got} entries but the chain has {expected} joints")]
    WrongLength {
        /// Which argument.
        what: String,
        /// Length expected.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// An argument contains NaN or infinity.
    #[error("{what} contains a non-finite value at index {index}")]
    NonFiniteInput {
        /// Which argument.
        what: String,
        /// First offending index.
        index: usize,
    },
    /// An output buffer was allocated for a different number of joints.
    #[error(
        "{what} was allocated for {got} joints but the chain has {expected}; allocate it with ::new(chain.dof())"
    )]
    WrongOutputSize {
        /// Which buffer.
        what: String,
        /// Columns expected (the chain's dof).
        expected: usize,
        /// Columns found.
        got: usize,
    },
    /// The URDF's link/joint graph is not a tree (a link with two parent joints,
    /// or a cycle).
    #[error("the URDF is not a tree: {0}; every link must have at most one parent joint")]
    NotATree(String),
    /// No configuration reaches the target pose (inverse kinematics).
    #[error(
        "target pose is unreachable: the closest configuration found misses it by {position_error:.3e} m and {orientation_error:.3e} rad; move the target closer to the robot"
    )]
    UnreachablePose {
        /// Remaining position error, m.
        position_error: f64,
        /// Remaining orientation error ‖e_O‖ (≈ sin of the residual angle), rad.
        orientation_error: f64,
    },
    /// The target pose can only be reached outside the joint limits (inverse
    /// kinematics).
    #[error(
        "target pose needs joint {joint} outside its limits ({value:.4} rad vs [{lower:.4}, {upper:.4}]); choose a target inside the workspace"
    )]
    OutsideJointLimits {
        /// 0-based joint.
        joint: usize,
        /// Joint value needed, rad.
        value: f64,
        /// Lower limit, rad.
        lower: f64,
        /// Upper limit, rad.
        upper: f64,
    },
    /// J Jᵀ + λ²I could not be factorised in a damped-least-squares step.
    #[error(
        "J Jᵀ + λ²I is not positive definite with damping λ = {damping}: the Jacobian is singular with λ = 0, or has non-finite entries; use λ > 0 and finite inputs"
    )]
    NotPositiveDefinite {
        /// The damping λ used (units of J).
        damping: f64,
    },
    /// The damping of a damped-least-squares step is negative or not finite.
    #[error(
        "damping λ = {damping} must be finite and >= 0; use a small positive value such as 1e-3"
    )]
    InvalidDamping {
        /// The damping given (units of J).
        damping: f64,
    },
    /// Limits are inconsistent.
    #[error("invalid limits for joint {joint}: {reason}")]
    InvalidLimits {
        /// 0-based joint index.
        joint: usize,
        /// What is wrong.
        reason: String,
    },
}
