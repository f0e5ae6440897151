//! URDF text -> the private data of a [`Chain`](super::Chain): the serial path
//! from base to frame, with fixed joints folded into the movable joints'
//! placements and every joint axis turned onto the local z axis.

use std::collections::HashMap;

use nalgebra::{Matrix3, Vector3};

use super::chain::{Chain, JointData, Placement};
use super::{JointType, KinematicsError, Limits};

/// Parse URDF text and extract the chain from `base` to `frame`.
pub(super) fn chain_from_urdf(
    xml: &str,
    base: &str,
    frame: &str,
) -> Result<Chain, KinematicsError> {
    let robot =
        urdf_rs::read_from_string(xml).map_err(|e| KinematicsError::Parse(e.to_string()))?;
    for name in [base, frame] {
        if !robot.links.iter().any(|l| l.name == name) {
            let known: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
            return Err(KinematicsError::UnknownLink {
                name: name.into(),
                known: known.join(", "),
            });
        }
    }
    let path = path_from_base(&robot.joints, base, frame)?;

    let mut joints = Vec::new();
    let mut names = Vec::new();
    let (mut lower, mut upper, mut vel, mut acc, mut jerk) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    // Placement accumulated since the last movable joint, expressed in that
    // joint's (axis-aligned) frame.
    let mut acc_placement = Placement::identity();
    for joint in path {
        let origin = checked_placement(joint)?;
        let kind = match joint.joint_type {
            urdf_rs::JointType::Fixed => {
                acc_placement = acc_placement.then(&origin);
                continue;
            }
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointType::Revolute,
            urdf_rs::JointType::Prismatic => JointType::Prismatic,
            ref other => {
                return Err(KinematicsError::UnsupportedJoint {
                    joint: joint.name.clone(),
                    kind: format!("{other:?}").to_lowercase(),
                });
            }
        };
        if joint.mimic.is_some() {
            return Err(KinematicsError::UnsupportedJoint {
                joint: joint.name.clone(),
                kind: "a mimic joint (not an independent coordinate)".into(),
            });
        }
        let axis = checked_axis(joint)?;
        // q rotates (translates) about (along) `axis` of the joint frame. With
        // Q e_z = axis, Rot(axis, q) = Q Rz(q) Qᵀ: fold Q into this placement and
        // Qᵀ into the next one, so that the forward pass only needs Rz / e_z.
        let q_align = align_z_to(&axis);
        let mut placement = acc_placement.then(&origin);
        placement.rot *= q_align;
        acc_placement = Placement {
            rot: q_align.transpose(),
            trans: Vector3::zeros(),
        };
        joints.push(JointData::new(kind, placement));
        names.push(joint.name.clone());
        push_limits(
            joint,
            kind,
            names.len() - 1,
            [&mut lower, &mut upper, &mut vel, &mut acc, &mut jerk],
        )?;
    }
    let limits = Limits::new(lower, upper, vel, acc, jerk)?;
    Ok(Chain {
        base: base.into(),
        frame: frame.into(),
        joint_names: names,
        joint_types: joints.iter().map(|j| j.kind).collect(),
        joints,
        tip: acc_placement,
        limits,
    })
}

/// Joints from `base` down to `frame`, base first.
fn path_from_base<'a>(
    joints: &'a [urdf_rs::Joint],
    base: &str,
    frame: &str,
) -> Result<Vec<&'a urdf_rs::Joint>, KinematicsError> {
    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    for j in joints {
        if let Some(prev) = parent_joint.insert(j.child.link.as_str(), j) {
            return Err(KinematicsError::NotATree(format!(
                "link '{}' is the child of both joint '{}' and joint '{}'",
                j.child.link, prev.name, j.name
            )));
        }
    }
    let mut path = Vec::new();
    let mut link = frame;
    while link != base {
        let Some(j) = parent_joint.get(link) else {
            return Err(KinematicsError::Unreachable {
                base: base.into(),
                frame: frame.into(),
            });
        };
        if path.len() >= joints.len() {
            return Err(KinematicsError::NotATree(format!(
                "the joints above link '{frame}' form a cycle"
            )));
        }
        path.push(*j);
        link = j.parent.link.as_str();
    }
    path.reverse();
    Ok(path)
}

fn non_finite(joint: &urdf_rs::Joint, what: &str) -> KinematicsError {
    KinematicsError::NonFinite {
        joint: joint.name.clone(),
        what: what.into(),
    }
}

/// The joint's `<origin>` as a placement, after checking it is finite.
fn checked_placement(joint: &urdf_rs::Joint) -> Result<Placement, KinematicsError> {
    let xyz = joint.origin.xyz.0;
    let rpy = joint.origin.rpy.0;
    if xyz.iter().any(|x| !x.is_finite()) {
        return Err(non_finite(joint, "origin xyz"));
    }
    if rpy.iter().any(|x| !x.is_finite()) {
        return Err(non_finite(joint, "origin rpy"));
    }
    Ok(Placement {
        rot: rpy_matrix(rpy[0], rpy[1], rpy[2]),
        trans: Vector3::from(xyz),
    })
}

/// The unit axis of a movable joint.
fn checked_axis(joint: &urdf_rs::Joint) -> Result<Vector3<f64>, KinematicsError> {
    let a = Vector3::from(joint.axis.xyz.0);
    if a.iter().any(|x| !x.is_finite()) {
        return Err(non_finite(joint, "axis"));
    }
    let norm = a.norm();
    if norm == 0.0 {
        return Err(KinematicsError::ZeroAxis {
            joint: joint.name.clone(),
        });
    }
    Ok(if norm == 1.0 { a } else { a / norm })
}

/// URDF rpy convention: R = Rz(yaw) Ry(pitch) Rx(roll).
pub(super) fn rpy_matrix(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// A rotation Q with Q e_z = a (a unit). Exactly the identity for a = e_z, and
/// exact (entries 0, ±1) for every coordinate axis, so that the usual URDFs
/// incur no rounding from the folding.
fn align_z_to(a: &Vector3<f64>) -> Matrix3<f64> {
    if *a == Vector3::z() {
        return Matrix3::identity();
    }
    // Helper direction least aligned with a, then x = normalize(h × a), y = a × x.
    let abs = a.abs();
    let h = if abs.x <= abs.y && abs.x <= abs.z {
        Vector3::x()
    } else if abs.y <= abs.z {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let x = h.cross(a).normalize();
    let y = a.cross(&x);
    Matrix3::from_columns(&[x, y, *a])
}

/// Limits of movable joint number `index` from its `<limit>` tag; see
/// [`Chain::urdf_limits`](super::Chain::urdf_limits) for the conventions.
fn push_limits(
    joint: &urdf_rs::Joint,
    kind: JointType,
    index: usize,
    [lower, upper, vel, acc, jerk]: [&mut Vec<f64>; 5],
) -> Result<(), KinematicsError> {
    let l = &joint.limit;
    for (what, x) in [
        ("limit lower", l.lower),
        ("limit upper", l.upper),
        ("limit velocity", l.velocity),
        ("limit acceleration", l.acceleration),
        ("limit jerk", l.jerk),
    ] {
        if x.is_nan() {
            return Err(non_finite(joint, what));
        }
    }
    let continuous = joint.joint_type == urdf_rs::JointType::Continuous;
    // urdf-rs gives lower = upper = 0 when <limit> is absent or omits them.
    let unbounded = continuous || (l.lower == 0.0 && l.upper == 0.0);
    let (lo, hi) = if unbounded {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        (l.lower, l.upper)
    };
    if lo >= hi {
        return Err(KinematicsError::InvalidLimits {
            joint: index,
            reason: format!(
                "{kind:?} joint '{}' has lower limit {lo} not below upper limit {hi}; fix the URDF",
                joint.name
            ),
        });
    }
    // A rate limit of 0 (the urdf-rs default when absent) means "unknown".
    let rate = |what: &str, x: f64| {
        if x < 0.0 {
            Err(KinematicsError::InvalidLimits {
                joint: index,
                reason: format!(
                    "joint '{}' has a negative {what} limit {x}; fix the URDF",
                    joint.name
                ),
            })
        } else if x == 0.0 {
            Ok(f64::INFINITY)
        } else {
            Ok(x)
        }
    };
    vel.push(rate("velocity", l.velocity)?);
    acc.push(rate("acceleration", l.acceleration)?);
    jerk.push(rate("jerk", l.jerk)?);
    lower.push(lo);
    upper.push(hi);
    Ok(())
}
