//! Cartesian-space shaping: shape the beam-frame motion, then map it back to
//! joints by damped-least-squares differential IK at the trajectory's rate.

use super::apply::{check_rest, convolve_rows};
use super::{Shaper, ShapingError, SnappedShaper};
use crate::execution::{JointTrajectory, LimitUsage, TrajectoryError};
use crate::kinematics::{
    Chain, FrameKinematics, KinematicsError, Limits, damped_least_squares, orientation_error,
};
use nalgebra::{DMatrix, Matrix3, Rotation3, Vector3, Vector6};

/// Tuning of the differential IK and the feasibility bounds of
/// [`shape_cartesian_trajectory`].
#[derive(Debug, Clone, PartialEq)]
pub struct CartesianOptions {
    /// Damping λ of the least-squares inverse Jᵀ(JJᵀ + λ²I)⁻¹ (units of J:
    /// m/rad and 1), default 1e-3: negligible away from singularities, bounded
    /// joint rates near them.
    pub damping: f64,
    /// Gain on the beam-frame position error, 1/s (default 50; × dt must stay < 1).
    pub position_gain: f64,
    /// Gain on the beam-frame orientation error, 1/s (default 50).
    pub orientation_gain: f64,
    /// Gain pulling the null-space motion towards the joint-space-shaped
    /// posture, 1/s (default 100; 0 gives the minimum-norm solution). With a
    /// low gain (5 /s) the self-motion is still running when the beam frame
    /// stops, and stopping it in one sample violates the jerk limits (the
    /// paper's T2 and T3); the default lets it decay before the end.
    pub nullspace_gain: f64,
    /// Feasibility bound on the beam-frame position tracking error, m (default 1 mm).
    pub max_position_error: f64,
    /// Feasibility bound on the beam-frame orientation tracking error, rad (default 0.01).
    pub max_orientation_error: f64,
}

impl Default for CartesianOptions {
    fn default() -> Self {
        Self {
            damping: 1e-3,
            position_gain: 50.0,
            orientation_gain: 50.0,
            nullspace_gain: 100.0,
            max_position_error: 1e-3,
            max_orientation_error: 1e-2,
        }
    }
}

/// The result of Cartesian shaping and its feasibility report.
#[derive(Debug)]
pub struct CartesianShaped {
    /// Joint trajectory produced by the differential IK (N + n_m samples).
    pub trajectory: JointTrajectory,
    /// The shaper applied (snapped to dt).
    pub shaper: SnappedShaper,
    /// Largest distance between the beam frame and the shaped reference, m.
    pub max_position_error: f64,
    /// Largest rotation angle between the beam frame and the shaped reference, rad.
    pub max_orientation_error: f64,
    /// Final beam position error w.r.t. the unshaped trajectory's end, m.
    pub final_position_error: f64,
    /// Final beam orientation error w.r.t. the unshaped trajectory's end, rad.
    pub final_orientation_error: f64,
    /// Samples at which the IK's joint velocity was scaled down to the limits.
    pub saturated_samples: usize,
    /// [`JointTrajectory::check_limits`] of `trajectory`.
    pub limit_check: Result<LimitUsage, TrajectoryError>,
    /// Why the result is infeasible (limit violation, tracking bound
    /// exceeded), or `None` if it is feasible.
    pub infeasible_reason: Option<String>,
}

impl CartesianShaped {
    /// True if the limit check passed and the tracking errors are within the bounds.
    pub fn is_feasible(&self) -> bool {
        self.infeasible_reason.is_none()
    }
}

/// Rotation angle of a rotation matrix, rad, robust near 0 (atan2 of the
/// skew and symmetric parts instead of acos of the trace).
fn rotation_angle(r: &Matrix3<f64>) -> f64 {
    log_rotation(r).norm()
}

/// Rotation vector φ (axis·angle, rad) with exp([φ]×) = R, for angles < π.
/// Stable for R near I and for R slightly off orthonormal (round-off).
fn log_rotation(r: &Matrix3<f64>) -> Vector3<f64> {
    let v = 0.5
        * Vector3::new(
            r[(2, 1)] - r[(1, 2)],
            r[(0, 2)] - r[(2, 0)],
            r[(1, 0)] - r[(0, 1)],
        );
    let sin = v.norm();
    let cos = 0.5 * (r.trace() - 1.0);
    let angle = sin.atan2(cos);
    if sin < 1e-12 {
        v // angle ≈ sin for tiny rotations
    } else {
        v * (angle / sin)
    }
}

/// Per-sample beam pose and twist of a joint trajectory: columns p (3),
/// φ (3, rotation vector of R_k R_0ᵀ, base frame) and [ṗ; ω] (6).
fn beam_samples(
    chain: &Chain,
    traj: &JointTrajectory,
) -> crate::Result<(DMatrix<f64>, Matrix3<f64>)> {
    let n = traj.dof();
    let mut fk = FrameKinematics::new(n);
    let zeros = vec![0.0; n];
    let (mut q, mut dq) = (vec![0.0; n], vec![0.0; n]);
    let mut out = DMatrix::zeros(traj.len(), 12);
    let mut r0 = Matrix3::identity();
    let mut worst = 0.0_f64;
    for k in 0..traj.len() {
        for j in 0..n {
            q[j] = traj.position[(k, j)];
            dq[j] = traj.velocity[(k, j)];
        }
        chain.forward(&q, &dq, &zeros, &mut fk)?;
        if k == 0 {
            r0 = fk.rotation;
        }
        let phi = log_rotation(&(fk.rotation * r0.transpose()));
        worst = worst.max(phi.norm());
        for c in 0..3 {
            out[(k, c)] = fk.position[c];
            out[(k, 3 + c)] = phi[c];
            out[(k, 6 + c)] = fk.linear_velocity[c];
            out[(k, 9 + c)] = fk.angular_velocity[c];
        }
    }
    if worst > 0.9 * std::f64::consts::PI {
        return Err(ShapingError::RotationTooLarge { angle: worst }.into());
    }
    Ok((out, r0))
}

fn validate_options(o: &CartesianOptions, dt: f64) -> Result<(), ShapingError> {
    let vals = [
        ("damping", o.damping),
        ("position_gain", o.position_gain),
        ("orientation_gain", o.orientation_gain),
        ("nullspace_gain", o.nullspace_gain),
        ("max_position_error", o.max_position_error),
        ("max_orientation_error", o.max_orientation_error),
    ];
    for (name, v) in vals {
        if !(v.is_finite() && v >= 0.0) {
            return Err(ShapingError::InvalidParameter(format!(
                "CartesianOptions::{name} = {v}; must be finite and >= 0"
            )));
        }
    }
    for (name, g) in [
        ("position_gain", o.position_gain),
        ("orientation_gain", o.orientation_gain),
        ("nullspace_gain", o.nullspace_gain),
    ] {
        if g * dt >= 1.0 {
            return Err(ShapingError::InvalidParameter(format!(
                "CartesianOptions::{name} = {g} 1/s with dt = {dt} s: gain·dt must be < 1 for a stable loop"
            )));
        }
    }
    Ok(())
}

/// A beam-frame reference on a uniform grid: pose and twist at t_k = k·dt
/// (base frame; twist [ṗ; ω] at the frame origin, LOCAL_WORLD_ALIGNED).
#[derive(Debug, Clone, PartialEq)]
pub struct BeamReference {
    /// Sample spacing, s.
    pub dt: f64,
    /// Frame origin p_k, m.
    pub position: Vec<Vector3<f64>>,
    /// Frame orientation R_k (columns: frame axes in base coordinates).
    pub rotation: Vec<Matrix3<f64>>,
    /// Feed-forward twist [ṗ_k; ω_k], m/s and rad/s.
    pub twist: Vec<Vector6<f64>>,
}

/// Joint trajectory produced by [`track_beam_reference`] and how well it tracks.
#[derive(Debug, Clone, PartialEq)]
pub struct BeamTracking {
    /// The joint trajectory (one sample per reference sample, rest at both ends).
    pub trajectory: JointTrajectory,
    /// Largest distance between the beam frame and the reference, m.
    pub max_position_error: f64,
    /// Largest rotation angle between the beam frame and the reference, rad.
    pub max_orientation_error: f64,
    /// Position error at the last sample, m.
    pub final_position_error: f64,
    /// Orientation error at the last sample, rad.
    pub final_orientation_error: f64,
    /// Samples at which the joint velocity was scaled down to the limits.
    pub saturated_samples: usize,
}

/// Damped-least-squares differential IK along a beam reference, from rest at
/// `q0` (no limit check here: see [`shape_cartesian_trajectory`]).
///
/// At sample k the next configuration is predicted with the acceleration
/// held, q̂ = q_k + q̇_k dt + ½q̈_{k−1}dt²; with the pose errors there,
/// e_p = p_ref,k+1 − p(q̂) and the orientation correction
/// −e_O(R(q̂), R_ref,k+1) (see [`orientation_error`]), the next joint velocity
/// is the damped-least-squares step ([`damped_least_squares`])
/// q̇_{k+1} = z + J⁺_λ(w − J z), w = V_ref,k+1 + [K_p e_p; −K_O e_O],
/// z = K_n (q_posture,k+1 − q̂), J⁺_λ = Jᵀ(JJᵀ + λ²I)⁻¹ at q̂ (z = 0 without
/// `posture`). q̇ is scaled down uniformly if a joint would exceed its velocity
/// limit; q̈_k = (q̇_{k+1} − q̇_k)/dt is held and q_{k+1} integrated exactly; the
/// last sample is set to rest. No heap allocation per sample.
pub fn track_beam_reference(
    chain: &Chain,
    q0: &[f64],
    reference: &BeamReference,
    posture: Option<&DMatrix<f64>>,
    limits: &Limits,
    options: &CartesianOptions,
) -> crate::Result<BeamTracking> {
    let n = chain.dof();
    let rows = reference.position.len();
    let dt = reference.dt;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(ShapingError::InvalidParameter(format!(
            "reference dt = {dt} s must be positive"
        ))
        .into());
    }
    if rows == 0 || reference.rotation.len() != rows || reference.twist.len() != rows {
        return Err(ShapingError::InvalidParameter(format!(
            "reference has {} positions, {} rotations and {} twists; need the same non-zero number",
            rows,
            reference.rotation.len(),
            reference.twist.len()
        ))
        .into());
    }
    if q0.len() != n || limits.velocity.len() != n {
        return Err(KinematicsError::WrongLength {
            what: "q0 / limits".into(),
            expected: n,
            got: if q0.len() != n {
                q0.len()
            } else {
                limits.velocity.len()
            },
        }
        .into());
    }
    if let Some(p) = posture
        && p.shape() != (rows, n)
    {
        return Err(ShapingError::InvalidParameter(format!(
            "posture reference is {}x{}, need {rows}x{n}",
            p.nrows(),
            p.ncols()
        ))
        .into());
    }
    validate_options(options, dt)?;
    let mut fk = FrameKinematics::new(n);
    let mut q_out = DMatrix::zeros(rows, n);
    let mut v_out = DMatrix::zeros(rows, n);
    let mut a_out = DMatrix::zeros(rows, n);
    let (mut q, mut v) = (q0.to_vec(), vec![0.0; n]);
    let (mut z, mut v_next, mut q_pred, mut a_prev) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut max_pos, mut max_ori, mut saturated) = (0.0_f64, 0.0_f64, 0usize);
    let (mut last_pos, mut last_ori) = (0.0, 0.0);
    q_out.row_mut(0).copy_from_slice(&q);
    for k in 0..rows {
        // Tracking error at the actual sample.
        chain.pose_jacobian(&q, &mut fk)?;
        let rk = &reference.rotation[k];
        last_pos = (reference.position[k] - fk.position).norm();
        last_ori = rotation_angle(&(rk.transpose() * fk.rotation));
        max_pos = max_pos.max(last_pos);
        max_ori = max_ori.max(last_ori);
        if k + 1 == rows {
            break;
        }
        // Predict q_{k+1} with the acceleration held on, so that J and the pose
        // error belong to the sample the new velocity is for (no one-step lag).
        for j in 0..n {
            q_pred[j] = q[j] + v[j] * dt + 0.5 * a_prev[j] * dt * dt;
        }
        chain.pose_jacobian(&q_pred, &mut fk)?;
        let e_p = reference.position[k + 1] - fk.position;
        let e_o = -orientation_error(&fk.rotation, &reference.rotation[k + 1]);
        let ff = &reference.twist[k + 1];
        let mut w = Vector6::zeros();
        for c in 0..3 {
            w[c] = ff[c] + options.position_gain * e_p[c];
            w[3 + c] = ff[3 + c] + options.orientation_gain * e_o[c];
        }
        for j in 0..n {
            z[j] = posture.map_or(0.0, |p| {
                options.nullspace_gain * (p[(k + 1, j)] - q_pred[j])
            });
        }
        let null_space = posture.is_some().then_some(&z[..]);
        damped_least_squares(&fk.jacobian, &w, options.damping, null_space, &mut v_next).map_err(
            |e| -> crate::Error {
                match e {
                    KinematicsError::NotPositiveDefinite { .. } => ShapingError::InvalidParameter(
                        "J Jᵀ + λ²I is not positive definite; increase CartesianOptions::damping"
                            .into(),
                    )
                    .into(),
                    e => e.into(),
                }
            },
        )?;
        let scale = v_next
            .iter()
            .zip(&limits.velocity)
            .fold(1.0_f64, |s, (v, limit)| s.max(v.abs() / limit));
        if scale > 1.0 {
            saturated += 1;
            v_next.iter_mut().for_each(|x| *x /= scale);
        }
        if k + 2 == rows {
            v_next.iter_mut().for_each(|x| *x = 0.0);
        }
        for j in 0..n {
            let a = (v_next[j] - v[j]) / dt;
            a_out[(k, j)] = a;
            a_prev[j] = a;
            q[j] += v[j] * dt + 0.5 * a * dt * dt;
            v[j] = v_next[j];
            q_out[(k + 1, j)] = q[j];
            v_out[(k + 1, j)] = v[j];
        }
    }
    Ok(BeamTracking {
        trajectory: JointTrajectory::new(dt, q_out, v_out, a_out)?,
        max_position_error: max_pos,
        max_orientation_error: max_ori,
        final_position_error: last_pos,
        final_orientation_error: last_ori,
        saturated_samples: saturated,
    })
}

/// Cartesian-space shaping (the paper's choice for T1/T2).
///
/// 1. The beam-frame pose and twist [ṗ; ω] = J(q)q̇ of `traj` are computed at
///    every sample (`chain`: base to beam frame).
/// 2. They are convolved with `shaper` snapped to dt: the position p and the
///    linear velocity exactly (so a straight-line path stays on its line); the
///    orientation as the rotation vector φ of R R₀ᵀ (R_ref = exp(φ_ref) R₀),
///    which equals shaping ω when the rotation axis is fixed and always ends
///    at the unshaped final orientation; the angular feed-forward is the
///    shaped ω.
/// 3. [`track_beam_reference`] maps the shaped reference back to joints at
///    dt, with the joint-space-shaped trajectory as posture reference for the
///    redundancy.
/// 4. The result goes through the limit check; a violation, or a tracking
///    error above the bounds of `options`, makes it infeasible (reported in
///    [`CartesianShaped`], not an error).
pub fn shape_cartesian_trajectory(
    chain: &Chain,
    traj: &JointTrajectory,
    shaper: &Shaper,
    limits: &Limits,
    options: &CartesianOptions,
) -> crate::Result<CartesianShaped> {
    check_rest(traj)?;
    let n = traj.dof();
    if chain.dof() != n {
        return Err(KinematicsError::WrongLength {
            what: "trajectory joints".into(),
            expected: chain.dof(),
            got: n,
        }
        .into());
    }
    let snapped = shaper.snap(traj.dt)?;
    let (samples, r0) = beam_samples(chain, traj)?;
    let last = traj.len() - 1;
    let mut before = vec![0.0; 12];
    let mut after = vec![0.0; 12];
    for c in 0..6 {
        before[c] = samples[(0, c)];
        after[c] = samples[(last, c)];
    }
    let shaped = convolve_rows(&samples, &snapped, &before, &after);
    let q_first: Vec<f64> = traj.position.row(0).iter().cloned().collect();
    let q_last: Vec<f64> = traj.position.row(last).iter().cloned().collect();
    let posture = convolve_rows(&traj.position, &snapped, &q_first, &q_last);
    let rows = shaped.nrows();
    let col3 =
        |k: usize, c: usize| Vector3::new(shaped[(k, c)], shaped[(k, c + 1)], shaped[(k, c + 2)]);
    let reference = BeamReference {
        dt: traj.dt,
        position: (0..rows).map(|k| col3(k, 0)).collect(),
        rotation: (0..rows)
            .map(|k| Rotation3::new(col3(k, 3)).into_inner() * r0)
            .collect(),
        twist: (0..rows)
            .map(|k| Vector6::from_iterator((6..12).map(|c| shaped[(k, c)])))
            .collect(),
    };
    let tracking =
        track_beam_reference(chain, &q_first, &reference, Some(&posture), limits, options)?;

    // Final pose against the unshaped trajectory's end.
    let mut fk = FrameKinematics::new(n);
    let q_end: Vec<f64> = tracking
        .trajectory
        .position
        .row(rows - 1)
        .iter()
        .cloned()
        .collect();
    chain.pose_jacobian(&q_end, &mut fk)?;
    let p_end = Vector3::new(samples[(last, 0)], samples[(last, 1)], samples[(last, 2)]);
    let phi_end = Vector3::new(samples[(last, 3)], samples[(last, 4)], samples[(last, 5)]);
    let r_end = Rotation3::new(phi_end).into_inner() * r0;
    let final_position_error = (fk.position - p_end).norm();
    let final_orientation_error = rotation_angle(&(r_end.transpose() * fk.rotation));

    let limit_check = tracking.trajectory.check_limits(limits);
    let mut reasons = Vec::new();
    match &limit_check {
        Err(e @ TrajectoryError::LimitViolation { .. }) => reasons.push(e.to_string()),
        Err(_) => return Err(limit_check.unwrap_err().into()),
        Ok(_) => {}
    }
    if tracking.max_position_error > options.max_position_error {
        reasons.push(format!(
            "beam position tracking error {:.3e} m exceeds {:.3e} m",
            tracking.max_position_error, options.max_position_error
        ));
    }
    if tracking.max_orientation_error > options.max_orientation_error {
        reasons.push(format!(
            "beam orientation tracking error {:.3e} rad exceeds {:.3e} rad",
            tracking.max_orientation_error, options.max_orientation_error
        ));
    }
    Ok(CartesianShaped {
        max_position_error: tracking.max_position_error,
        max_orientation_error: tracking.max_orientation_error,
        final_position_error,
        final_orientation_error,
        saturated_samples: tracking.saturated_samples,
        trajectory: tracking.trajectory,
        shaper: snapped,
        limit_check,
        infeasible_reason: (!reasons.is_empty()).then(|| reasons.join("; ")),
    })
}

/// Largest distance, m, of the beam-frame origin along `shaped` from the path
/// (polyline through the samples) of the beam-frame origin along `original`:
/// how far a shaping method bends the geometric path.
pub fn beam_path_deviation(
    chain: &Chain,
    original: &JointTrajectory,
    shaped: &JointTrajectory,
) -> crate::Result<f64> {
    original.validate()?;
    shaped.validate()?;
    let points = |t: &JointTrajectory| -> crate::Result<Vec<Vector3<f64>>> {
        let mut fk = FrameKinematics::new(t.dof());
        let mut q = vec![0.0; t.dof()];
        let mut pts = Vec::with_capacity(t.len());
        for k in 0..t.len() {
            for (j, qj) in q.iter_mut().enumerate() {
                *qj = t.position[(k, j)];
            }
            chain.pose_jacobian(&q, &mut fk)?;
            pts.push(fk.position);
        }
        Ok(pts)
    };
    let path = points(original)?;
    let mut worst = 0.0_f64;
    for p in points(shaped)? {
        let mut best = f64::INFINITY;
        for seg in path.windows(2) {
            let (a, b) = (seg[0], seg[1]);
            let ab = b - a;
            let len2 = ab.norm_squared();
            let s = if len2 > 0.0 {
                ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            best = best.min((a + ab * s - p).norm());
        }
        if path.len() == 1 {
            best = (path[0] - p).norm();
        }
        worst = worst.max(best);
    }
    Ok(worst)
}
