//! The forward pass: one sweep base -> tip for the joint axes, origins and the
//! frame pose, then one sweep tip -> base that builds J, J̇, the twist, the
//! acceleration and (optionally) the first derivatives from suffix sums.
//! No allocation: all per-joint data lives in the pre-sized out-structs.
//! The formulas are derived in the module documentation (`mod.rs`).

use nalgebra::{Matrix3, Matrix3xX, Matrix6xX, Vector3};

use super::chain::{Chain, Offset, Turn};
use super::columns::JointColumns;
use super::trig::sin_cos4;
use super::{FrameDerivatives, FrameKinematics, FrameState, JointType, MotionCovector};
use crate::simd::with_avx2;

#[inline(always)]
fn col3(m: &Matrix3xX<f64>, j: usize) -> Vector3<f64> {
    m.fixed_view::<3, 1>(0, j).into_owned()
}

#[inline(always)]
fn set6(m: &mut Matrix6xX<f64>, j: usize, lin: &Vector3<f64>, ang: &Vector3<f64>) {
    let mut c = m.fixed_view_mut::<6, 1>(0, j);
    c[0] = lin.x;
    c[1] = lin.y;
    c[2] = lin.z;
    c[3] = ang.x;
    c[4] = ang.y;
    c[5] = ang.z;
}

impl FrameDerivatives {
    /// The gradient of a scalar φ of the motion with partials `c` into
    /// `grad` = (∂φ/∂q, ∂φ/∂q̇, ∂φ/∂q̈) from stored derivatives and the J, J̇
    /// of `kin` (all at one (q, q̇, q̈)): what [`Chain::motion_gradient`]
    /// gives, for several φ of one evaluation. Lengths are the chain's.
    pub(crate) fn motion_gradient(
        &self,
        kin: &FrameKinematics,
        c: &MotionCovector,
        (grad_q, grad_dq, grad_ddq): (&mut [f64], &mut [f64], &mut [f64]),
    ) {
        let (jac, jac_dot) = (&kin.jacobian, &kin.jacobian_dot);
        let n = grad_q.len();
        for j0 in (0..n).step_by(4) {
            let count = (n - j0).min(4);
            let mut d = JointColumns {
                j0,
                count,
                ..JointColumns::default()
            };
            for l in 0..count {
                let j = j0 + l;
                d.jv.set_lane(l, &jac.fixed_view::<3, 1>(0, j).into_owned());
                d.jw.set_lane(l, &jac.fixed_view::<3, 1>(3, j).into_owned());
                d.jvd.set_lane(l, &col3(&self.d_linear_velocity_dq, j));
                d.jwd
                    .set_lane(l, &jac_dot.fixed_view::<3, 1>(3, j).into_owned());
                d.jvdd.set_lane(l, &col3(&self.d_linear_acceleration_dq, j));
                d.dw_dq.set_lane(l, &col3(&self.d_angular_velocity_dq, j));
                d.dwd_dq
                    .set_lane(l, &col3(&self.d_angular_acceleration_dq, j));
                d.dwd_ddq
                    .set_lane(l, &col3(&self.d_angular_acceleration_ddq, j));
            }
            d.contract(c, (&mut *grad_q, &mut *grad_dq, &mut *grad_ddq));
        }
    }
}

impl Chain {
    /// Base -> tip: joint axes z_j and origins o_j and the frame's motion into
    /// `out` (the pose, and if `VEL` the twist and acceleration; zero rates
    /// otherwise). Sizes are checked by the caller.
    #[inline(always)]
    fn pose_pass<const VEL: bool>(
        &self,
        q: &[f64],
        dq: &[f64],
        ddq: &[f64],
        out: &mut FrameKinematics,
    ) {
        out.motion = self.sweep::<VEL>(q, dq, ddq, |j, w, o| {
            out.joint_axes.fixed_view_mut::<3, 1>(0, j).copy_from(w);
            out.joint_origins.fixed_view_mut::<3, 1>(0, j).copy_from(o);
        });
    }

    /// The base -> tip sweep of the module docs ("Motion only"): the pose and,
    /// if `VEL`, ṗ, p̈, ω, ω̇ carried link to link (else left at zero);
    /// `axis(j, z_j, o_j)` sees each joint's world axis and origin. Both
    /// [`Chain::forward`] and [`Chain::frame_state`] take their pose, twist and
    /// acceleration from here, so the two agree bit for bit.
    #[inline(always)]
    fn sweep<const VEL: bool>(
        &self,
        q: &[f64],
        dq: &[f64],
        ddq: &[f64],
        mut axis: impl FnMut(usize, &Vector3<f64>, &Vector3<f64>),
    ) -> FrameState {
        // The running rotation by its columns, held in locals (a matrix read
        // at a run-time column index would be kept in memory); products with
        // general placements go through nalgebra's, so every value is the
        // same as with the matrix.
        let mut rot = [Vector3::x(), Vector3::y(), Vector3::z()];
        let matrix = |rot: &[Vector3<f64>; 3]| Matrix3::from_columns(rot);
        let mut pos = Vector3::<f64>::zeros();
        let mut vel = Vector3::<f64>::zeros();
        let mut acc = Vector3::<f64>::zeros();
        let mut omega = Vector3::<f64>::zeros();
        let mut omega_dot = Vector3::<f64>::zeros();
        // Carry (pos, vel, acc) over an offset r fixed in the current link.
        let shift = |pos: &mut Vector3<f64>,
                     vel: &mut Vector3<f64>,
                     acc: &mut Vector3<f64>,
                     omega: &Vector3<f64>,
                     omega_dot: &Vector3<f64>,
                     r: Vector3<f64>| {
            *pos += r;
            if VEL {
                let w_r = omega.cross(&r);
                *vel += w_r;
                *acc += omega_dot.cross(&r) + omega.cross(&w_r);
            }
        };
        // sin and cos of q four joints at a time (one pass of vector lanes).
        let (mut sines, mut cosines) = ([0.0; 4], [0.0; 4]);
        for (j, joint) in self.joints.iter().enumerate() {
            if j % 4 == 0 {
                // Lanes past the last joint at zero (a fixed-length read, no copy call).
                let angles: [f64; 4] =
                    std::array::from_fn(|l| q.get(j + l).copied().unwrap_or(0.0));
                (sines, cosines) = sin_cos4(angles);
            }
            let r = match joint.offset {
                Offset::Zero => None,
                Offset::Along { axis, length } => Some(
                    match axis {
                        0 => rot[0],
                        1 => rot[1],
                        _ => rot[2],
                    } * length,
                ),
                Offset::General => Some(matrix(&rot) * joint.placement.trans),
            };
            if let Some(r) = r {
                shift(&mut pos, &mut vel, &mut acc, &omega, &omega_dot, r);
            }
            match joint.turn {
                Turn::Identity => {}
                Turn::AboutX { c, s } => {
                    let [c0, c1, c2] = rot;
                    rot = [c0, c1 * c + c2 * s, c2 * c - c1 * s];
                }
                Turn::General => {
                    let m = matrix(&rot) * joint.placement.rot;
                    rot = [m.column(0).into(), m.column(1).into(), m.column(2).into()];
                }
            }
            let w: Vector3<f64> = rot[2];
            axis(j, &w, &pos);
            match joint.kind {
                JointType::Revolute => {
                    // rot ← rot · Rz(q_j)
                    let (s, c) = (sines[j % 4], cosines[j % 4]);
                    let [c0, c1, c2] = rot;
                    rot = [c0 * c + c1 * s, c1 * c - c0 * s, c2];
                    if VEL {
                        // ω̇ += J̇_ω,j q̇_j + J_ω,j q̈_j with J̇_ω,j = ω_{<j} × z_j.
                        omega_dot += omega.cross(&w) * dq[j] + w * ddq[j];
                        omega += w * dq[j];
                    }
                }
                JointType::Prismatic => {
                    shift(&mut pos, &mut vel, &mut acc, &omega, &omega_dot, w * q[j]);
                    if VEL {
                        vel += w * dq[j];
                        acc += omega.cross(&w) * (2.0 * dq[j]) + w * ddq[j];
                    }
                }
            }
        }
        let rot = matrix(&rot);
        let r = rot * self.tip.trans;
        shift(&mut pos, &mut vel, &mut acc, &omega, &omega_dot, r);
        FrameState {
            position: pos,
            rotation: rot * self.tip.rot,
            linear_velocity: vel,
            angular_velocity: omega,
            linear_acceleration: acc,
            angular_acceleration: omega_dot,
        }
    }

    /// The full evaluation; `der` is filled if given. Sizes are checked by the
    /// caller.
    pub(super) fn forward_unchecked(
        &self,
        q: &[f64],
        dq: &[f64],
        ddq: &[f64],
        out: &mut FrameKinematics,
        der: Option<&mut FrameDerivatives>,
    ) {
        with_avx2(
            #[inline(always)]
            || self.forward_body(q, dq, ddq, out, der),
        )
    }

    #[inline(always)]
    fn forward_body(
        &self,
        q: &[f64],
        dq: &[f64],
        ddq: &[f64],
        out: &mut FrameKinematics,
        mut der: Option<&mut FrameDerivatives>,
    ) {
        self.pose_pass::<true>(q, dq, ddq, out);
        let FrameKinematics {
            jacobian,
            jacobian_dot,
            ..
        } = out;
        self.columns(
            dq,
            ddq,
            &out.motion,
            &out.joint_axes,
            &out.joint_origins,
            #[inline(always)]
            |c| {
                for l in 0..c.count {
                    let j = c.j0 + l;
                    if let Some(d) = der.as_deref_mut() {
                        d.d_linear_velocity_dq.set_column(j, &c.jvd.lane(l));
                        d.d_linear_acceleration_dq.set_column(j, &c.jvdd.lane(l));
                        d.d_linear_acceleration_ddq
                            .set_column(j, &c.d_linear_acceleration_ddq().lane(l));
                        d.d_angular_velocity_dq.set_column(j, &c.dw_dq.lane(l));
                        d.d_angular_acceleration_dq.set_column(j, &c.dwd_dq.lane(l));
                        d.d_angular_acceleration_ddq
                            .set_column(j, &c.dwd_ddq.lane(l));
                    }
                    set6(jacobian, j, &c.jv.lane(l), &c.jw.lane(l));
                    set6(jacobian_dot, j, &c.jvd.lane(l), &c.jwd.lane(l));
                }
            },
        );
        // ṗ = S_{≥0} and p̈ = Ṡ_{≥0} in exact arithmetic; the sweep's values
        // stay in `out`, so that `frame_state` agrees with this bit for bit.
    }

    /// The gradient of a scalar φ of the frame's motion with respect to
    /// (q, q̇, q̈) into `grad_q`, `grad_dq`, `grad_ddq` (rad⁻¹, s/rad, s²/rad
    /// times φ's unit), with `out` filled as [`Chain::forward`] but for J and
    /// J̇: `covector` sees the motion and returns φ's partials
    /// ([`MotionCovector`]) and whatever else the caller wants back. The chain
    /// rule runs inside the tip -> base pass, so no derivative is stored.
    /// Sizes are checked by the caller.
    pub(crate) fn motion_gradient_unchecked<T>(
        &self,
        (q, dq, ddq): (&[f64], &[f64], &[f64]),
        out: &mut FrameKinematics,
        covector: impl FnOnce(&FrameState) -> (MotionCovector, T),
        (grad_q, grad_dq, grad_ddq): (&mut [f64], &mut [f64], &mut [f64]),
    ) -> T {
        with_avx2(
            #[inline(always)]
            || {
                self.pose_pass::<true>(q, dq, ddq, out);
                let (c, back) = covector(&out.motion);
                let axes = (&out.joint_axes, &out.joint_origins);
                // Inlined into the AVX2 copy (as a called closure it would be
                // built for the baseline target).
                self.columns(
                    dq,
                    ddq,
                    &out.motion,
                    axes.0,
                    axes.1,
                    #[inline(always)]
                    |d| d.contract(&c, (&mut *grad_q, &mut *grad_dq, &mut *grad_ddq)),
                );
                back
            },
        )
    }

    /// Pose, twist and acceleration by one base → tip sweep (module docs,
    /// "Motion only"). Sizes are checked by the caller.
    pub(super) fn frame_state_unchecked(&self, q: &[f64], dq: &[f64], ddq: &[f64]) -> FrameState {
        with_avx2(
            #[inline(always)]
            || self.frame_state_body(q, dq, ddq),
        )
    }

    #[inline(always)]
    fn frame_state_body(&self, q: &[f64], dq: &[f64], ddq: &[f64]) -> FrameState {
        self.sweep::<true>(q, dq, ddq, |_, _, _| {})
    }

    /// Pose and J only; the rate quantities are set to zero.
    pub(crate) fn pose_jacobian_unchecked(&self, q: &[f64], out: &mut FrameKinematics) {
        with_avx2(
            #[inline(always)]
            || self.pose_jacobian_body(q, out),
        )
    }

    #[inline(always)]
    fn pose_jacobian_body(&self, q: &[f64], out: &mut FrameKinematics) {
        self.pose_pass::<false>(q, &[], &[], out);
        let FrameKinematics {
            motion,
            jacobian,
            joint_axes,
            joint_origins,
            ..
        } = out;
        self.jacobian_columns(joint_axes, joint_origins, &motion.position, |j, v, w| {
            set6(jacobian, j, v, w)
        });
        out.jacobian_dot.fill(0.0);
    }

    /// The columns (linear, angular) of J, joint by joint, from the joint
    /// axes and origins and the frame origin of one pose pass.
    #[inline(always)]
    fn jacobian_columns(
        &self,
        axes: &Matrix3xX<f64>,
        origins: &Matrix3xX<f64>,
        position: &Vector3<f64>,
        mut column: impl FnMut(usize, &Vector3<f64>, &Vector3<f64>),
    ) {
        for j in 0..self.joints.len() {
            let w = col3(axes, j);
            if self.joints[j].kind == JointType::Revolute {
                let jv = w.cross(&(position - col3(origins, j)));
                column(j, &jv, &w);
            } else {
                column(j, &w, &Vector3::zeros());
            }
        }
    }

    /// J (6×n, column-major, linear rows first) and R_b (column-major) into
    /// `out` (6n + 9 entries) from the pose that the last pass left in `kin`:
    /// what [`Chain::pose_jacobian`] computes at the same q, bit for bit,
    /// without another pose pass. Any pass of this module that fills the
    /// joint axes and origins ([`Chain::motion_gradient`] too) will do.
    pub(crate) fn save_pose_jacobian(&self, kin: &FrameKinematics, out: &mut [f64]) {
        let n = self.joints.len();
        let (jac, rot) = out.split_at_mut(6 * n);
        self.jacobian_columns(
            &kin.joint_axes,
            &kin.joint_origins,
            &kin.position,
            |j, v, w| {
                jac[6 * j..6 * j + 3].copy_from_slice(v.as_slice());
                jac[6 * j + 3..6 * j + 6].copy_from_slice(w.as_slice());
            },
        );
        rot.copy_from_slice(kin.rotation.as_slice());
    }
}
