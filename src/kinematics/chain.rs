//! URDF -> serial chain: the chain's data and its public API. The loading is in
//! `load.rs`, the forward pass in `forward.rs`.

use nalgebra::{Matrix3, Vector3};

use super::{
    FrameDerivatives, FrameKinematics, FrameState, KinematicsError, Limits, MotionCovector,
};

/// Type of a movable joint of a [`Chain`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointType {
    /// Rotation about the axis (revolute or continuous).
    Revolute,
    /// Translation along the axis.
    Prismatic,
}

/// A rigid placement: x_parent = rot · x_child + trans.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Placement {
    pub(super) rot: Matrix3<f64>,
    pub(super) trans: Vector3<f64>,
}

impl Placement {
    pub(super) fn identity() -> Self {
        Self {
            rot: Matrix3::identity(),
            trans: Vector3::zeros(),
        }
    }

    /// The composition `self ∘ child` (first `child`, then `self`).
    pub(super) fn then(&self, child: &Placement) -> Placement {
        Placement {
            rot: self.rot * child.rot,
            trans: self.trans + self.rot * child.trans,
        }
    }
}

/// How a joint's placement rotation P acts on the running rotation (R ← R P),
/// told once from P's entries: exactly the identity, exactly a rotation about
/// x (P e_x = e_x: only R's y and z columns mix), or any. The special forms
/// leave out the products with P's exact zeros and ones, so they give the
/// values of the full product.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Turn {
    Identity,
    /// P = [1 0 0; 0 c −s; 0 s c].
    AboutX {
        c: f64,
        s: f64,
    },
    General,
}

impl Turn {
    fn of(rot: &Matrix3<f64>) -> Self {
        let (c, s) = (rot[(1, 1)], rot[(2, 1)]);
        let about_x = rot[(0, 0)] == 1.0
            && [rot[(1, 0)], rot[(2, 0)], rot[(0, 1)], rot[(0, 2)]] == [0.0; 4]
            && rot[(2, 2)] == c
            && rot[(1, 2)] == -s;
        match (about_x, c == 1.0 && s == 0.0) {
            (true, true) => Turn::Identity,
            (true, false) => Turn::AboutX { c, s },
            _ => Turn::General,
        }
    }
}

/// A joint's placement offset t as the sweep applies it (r = R t), told
/// once from t's entries: exactly zero (skipped), along one axis of the
/// running frame (r = t_k R e_k: the other two products are with exact
/// zeros), or any.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Offset {
    Zero,
    Along { axis: usize, length: f64 },
    General,
}

impl Offset {
    fn of(t: &Vector3<f64>) -> Self {
        let mut nonzero = (0..3).filter(|&k| t[k] != 0.0);
        match (nonzero.next(), nonzero.next()) {
            (None, _) => Offset::Zero,
            (Some(axis), None) => Offset::Along {
                axis,
                length: t[axis],
            },
            _ => Offset::General,
        }
    }
}

/// One movable joint: its placement in the previous joint's (axis-aligned)
/// frame; the joint moves about / along the local z axis of that placement.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct JointData {
    pub(super) kind: JointType,
    pub(super) placement: Placement,
    /// The form of `placement.rot`.
    pub(super) turn: Turn,
    /// The form of `placement.trans`.
    pub(super) offset: Offset,
}

impl JointData {
    pub(super) fn new(kind: JointType, placement: Placement) -> Self {
        Self {
            kind,
            turn: Turn::of(&placement.rot),
            offset: Offset::of(&placement.trans),
            placement,
        }
    }
}

/// A serial kinematic chain from a base link to a frame, loaded from a URDF.
///
/// Fixed joints are folded into the placements of the movable joints. Each
/// movable joint is stored with its axis rotated onto its local z axis, so the
/// forward pass needs one 3×3 product and one sin/cos per joint.
#[derive(Debug, Clone)]
pub struct Chain {
    pub(super) base: String,
    pub(super) frame: String,
    pub(super) joint_names: Vec<String>,
    pub(super) joint_types: Vec<JointType>,
    pub(super) joints: Vec<JointData>,
    /// Placement of the frame in the last movable joint's frame (or in the base
    /// if there is none).
    pub(super) tip: Placement,
    pub(super) limits: Limits,
}

impl Chain {
    /// Load the chain from `base` to `frame` from a URDF file.
    pub fn from_urdf_file(
        path: impl AsRef<std::path::Path>,
        base: &str,
        frame: &str,
    ) -> Result<Self, KinematicsError> {
        let path = path.as_ref();
        let xml = std::fs::read_to_string(path).map_err(|source| KinematicsError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_urdf_str(&xml, base, frame)
    }

    /// Load the chain from `base` to `frame` from URDF text.
    ///
    /// Revolute, continuous, prismatic and fixed joints are supported, with any
    /// origin xyz/rpy and any non-zero axis (normalised).
    pub fn from_urdf_str(xml: &str, base: &str, frame: &str) -> Result<Self, KinematicsError> {
        super::load::chain_from_urdf(xml, base, frame)
    }

    /// Number of movable joints n.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Names of the movable joints, base to tip.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Types of the movable joints, base to tip.
    pub fn joint_types(&self) -> &[JointType] {
        &self.joint_types
    }

    /// Name of the base link (all results are expressed in its frame).
    pub fn base(&self) -> &str {
        &self.base
    }

    /// Name of the frame (link) whose kinematics are computed.
    pub fn frame(&self) -> &str {
        &self.frame
    }

    /// Position and velocity limits from the URDF (acceleration and jerk limits
    /// are not in URDF: supply them with [`Limits::with_acceleration_and_jerk`]).
    ///
    /// Continuous joints, and joints whose `<limit>` gives no position range
    /// (lower = upper = 0), get ±∞ position limits; a missing or zero rate limit
    /// becomes `f64::INFINITY`. URDF 1.2 acceleration/jerk attributes are used
    /// if present.
    pub fn urdf_limits(&self) -> Limits {
        self.limits.clone()
    }

    /// Pose, twist, classical acceleration, J and J̇ at (q, q̇, q̈), in place;
    /// also the joint axes and origins ([`FrameKinematics::joint_axes`]).
    /// Lengths are checked; no allocation.
    pub fn forward(
        &self,
        q: &[f64],
        dq: &[f64],
        ddq: &[f64],
        out: &mut FrameKinematics,
    ) -> Result<(), KinematicsError> {
        self.check_state(q, dq, ddq)?;
        self.check_kinematics(out)?;
        self.forward_unchecked(q, dq, ddq, out, None);
        Ok(())
    }

    /// Pose, twist and classical acceleration of the frame at (q, q̇, q̈), as
    /// [`Chain::forward`] fills them but without J, J̇ or the joint axes: one
    /// base → tip sweep, no workspace. Lengths are checked; no allocation.
    #[inline]
    pub fn frame_state(
        &self,
        q: &[f64],
        dq: &[f64],
        ddq: &[f64],
    ) -> Result<FrameState, KinematicsError> {
        self.check_state(q, dq, ddq)?;
        Ok(self.frame_state_unchecked(q, dq, ddq))
    }

    /// As [`Chain::forward`], and also the first derivatives into `der`
    /// (formulas in the [module documentation](super#derivatives)).
    pub fn forward_with_derivatives(
        &self,
        q: &[f64],
        dq: &[f64],
        ddq: &[f64],
        out: &mut FrameKinematics,
        der: &mut FrameDerivatives,
    ) -> Result<(), KinematicsError> {
        self.check_state(q, dq, ddq)?;
        self.check_kinematics(out)?;
        self.check_derivatives(der)?;
        self.forward_unchecked(q, dq, ddq, out, Some(der));
        Ok(())
    }

    /// The gradient of a scalar φ(R, ṗ, ω, p̈, ω̇) of the frame's motion at
    /// (q, q̇, q̈) into `grad` = (∂φ/∂q, ∂φ/∂q̇, ∂φ/∂q̈), each of length n: the
    /// chain rule of the [module documentation](super#derivatives) with the
    /// partials `covector` returns from the motion (in `out`, filled as by
    /// [`Chain::forward`] except J and J̇), without storing the derivatives.
    /// Returns what `covector` returns besides. Lengths are checked.
    pub(crate) fn motion_gradient<T>(
        &self,
        state: (&[f64], &[f64], &[f64]),
        out: &mut FrameKinematics,
        covector: impl FnOnce(&FrameState) -> (MotionCovector, T),
        grad: (&mut [f64], &mut [f64], &mut [f64]),
    ) -> Result<T, KinematicsError> {
        let (q, dq, ddq) = state;
        self.check_state(q, dq, ddq)?;
        self.check_kinematics(out)?;
        let n = self.dof();
        check_cols("grad_q", grad.0.len(), n)?;
        check_cols("grad_dq", grad.1.len(), n)?;
        check_cols("grad_ddq", grad.2.len(), n)?;
        Ok(self.motion_gradient_unchecked(state, out, covector, grad))
    }

    /// Pose and Jacobian only (q̇ = q̈ = 0 parts are left zero), in place.
    pub fn pose_jacobian(
        &self,
        q: &[f64],
        out: &mut FrameKinematics,
    ) -> Result<(), KinematicsError> {
        check_vector("q", q, self.dof())?;
        self.check_kinematics(out)?;
        self.pose_jacobian_unchecked(q, out);
        Ok(())
    }

    #[inline]
    fn check_state(&self, q: &[f64], dq: &[f64], ddq: &[f64]) -> Result<(), KinematicsError> {
        let n = self.dof();
        if q.len() == n && dq.len() == n && ddq.len() == n && all_finite([q, dq, ddq]) {
            return Ok(());
        }
        check_vector("q", q, n)?;
        check_vector("dq", dq, n)?;
        check_vector("ddq", ddq, n)
    }

    fn check_kinematics(&self, out: &FrameKinematics) -> Result<(), KinematicsError> {
        let n = self.dof();
        check_cols("FrameKinematics::jacobian", out.jacobian.ncols(), n)?;
        check_cols("FrameKinematics::jacobian_dot", out.jacobian_dot.ncols(), n)?;
        check_cols("FrameKinematics::joint_axes", out.joint_axes.ncols(), n)?;
        check_cols(
            "FrameKinematics::joint_origins",
            out.joint_origins.ncols(),
            n,
        )
    }

    fn check_derivatives(&self, der: &FrameDerivatives) -> Result<(), KinematicsError> {
        let n = self.dof();
        for (what, m) in [
            (
                "FrameDerivatives::d_linear_velocity_dq",
                &der.d_linear_velocity_dq,
            ),
            (
                "FrameDerivatives::d_angular_velocity_dq",
                &der.d_angular_velocity_dq,
            ),
            (
                "FrameDerivatives::d_linear_acceleration_dq",
                &der.d_linear_acceleration_dq,
            ),
            (
                "FrameDerivatives::d_linear_acceleration_ddq",
                &der.d_linear_acceleration_ddq,
            ),
            (
                "FrameDerivatives::d_angular_acceleration_dq",
                &der.d_angular_acceleration_dq,
            ),
            (
                "FrameDerivatives::d_angular_acceleration_ddq",
                &der.d_angular_acceleration_ddq,
            ),
        ] {
            check_cols(what, m.ncols(), n)?;
        }
        Ok(())
    }
}

/// All entries finite: x·0 is 0 for a finite x and NaN otherwise, so one
/// pass without branches (the search in [`check_vector`] only names the bad
/// entry).
#[inline(always)]
pub(crate) fn all_finite<const N: usize>(vectors: [&[f64]; N]) -> bool {
    let mut zero = 0.0;
    for v in vectors {
        for x in v {
            zero += x * 0.0;
        }
    }
    zero == 0.0
}

/// Length and finiteness of a joint-space argument (cheap: n comparisons).
fn check_vector(what: &str, v: &[f64], n: usize) -> Result<(), KinematicsError> {
    if v.len() != n {
        return Err(KinematicsError::WrongLength {
            what: what.into(),
            expected: n,
            got: v.len(),
        });
    }
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(KinematicsError::NonFiniteInput {
            what: what.into(),
            index,
        }),
        None => Ok(()),
    }
}

fn check_cols(what: &str, got: usize, expected: usize) -> Result<(), KinematicsError> {
    if got == expected {
        Ok(())
    } else {
        Err(KinematicsError::WrongOutputSize {
            what: what.into(),
            expected,
            got,
        })
    }
}
