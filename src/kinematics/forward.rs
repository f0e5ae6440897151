//! The forward pass: one sweep base -> tip for the joint axes, origins and the
//! frame pose, then one sweep tip -> base that builds J, J̇, the twist, the
//! acceleration and (optionally) the first derivatives from suffix sums.
//! No allocation: all per-joint data lives in the pre-sized out-structs.
//! The formulas are derived in the module documentation (`mod.rs`).

use nalgebra::{Matrix3, Matrix3xX, Matrix6xX, Vector3};

use super::chain::{Chain, Offset, Turn};
use super::trig::sin_cos4;
use super::{FrameDerivatives, FrameKinematics, FrameState, JointType};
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
        let mut rot = Matrix3::<f64>::identity();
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
                let mut angles = [0.0; 4];
                for (a, q) in angles.iter_mut().zip(&q[j..]) {
                    *a = *q;
                }
                (sines, cosines) = sin_cos4(angles);
            }
            let r = match joint.offset {
                Offset::Zero => None,
                Offset::Along { axis, length } => {
                    Some(rot.fixed_view::<3, 1>(0, axis).into_owned() * length)
                }
                Offset::General => Some(rot * joint.placement.trans),
            };
            if let Some(r) = r {
                shift(&mut pos, &mut vel, &mut acc, &omega, &omega_dot, r);
            }
            match joint.turn {
                Turn::Identity => {}
                Turn::AboutX { c, s } => {
                    let c1: Vector3<f64> = rot.fixed_view::<3, 1>(0, 1).into_owned();
                    let c2: Vector3<f64> = rot.fixed_view::<3, 1>(0, 2).into_owned();
                    rot.fixed_view_mut::<3, 1>(0, 1)
                        .copy_from(&(c1 * c + c2 * s));
                    rot.fixed_view_mut::<3, 1>(0, 2)
                        .copy_from(&(c2 * c - c1 * s));
                }
                Turn::General => rot *= joint.placement.rot,
            }
            let w: Vector3<f64> = rot.fixed_view::<3, 1>(0, 2).into_owned();
            axis(j, &w, &pos);
            match joint.kind {
                JointType::Revolute => {
                    // rot ← rot · Rz(q_j)
                    let (s, c) = (sines[j % 4], cosines[j % 4]);
                    let c0: Vector3<f64> = rot.fixed_view::<3, 1>(0, 0).into_owned();
                    let c1: Vector3<f64> = rot.fixed_view::<3, 1>(0, 1).into_owned();
                    rot.fixed_view_mut::<3, 1>(0, 0)
                        .copy_from(&(c0 * c + c1 * s));
                    rot.fixed_view_mut::<3, 1>(0, 1)
                        .copy_from(&(c1 * c - c0 * s));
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
        let (omega, omega_dot) = (out.angular_velocity, out.angular_acceleration);
        let p = out.position;
        // Suffix sums over joints k > j (then ≥ j): Ω = Σ J_ω,k q̇_k,
        // Ω̇ = Σ (J_ω,k q̈_k + J̇_ω,k q̇_k), S = Σ J_v,k q̇_k, Ṡ = Σ (J_v,k q̈_k + J̇_v,k q̇_k).
        let mut om_gt = Vector3::<f64>::zeros();
        let mut omd_gt = Vector3::<f64>::zeros();
        let mut s_gt = Vector3::<f64>::zeros();
        let mut sd_gt = Vector3::<f64>::zeros();
        for j in (0..self.joints.len()).rev() {
            let revolute = self.joints[j].kind == JointType::Revolute;
            let w = col3(&out.joint_axes, j);
            let (jv, jw) = if revolute {
                (w.cross(&(p - col3(&out.joint_origins, j))), w)
            } else {
                (w, Vector3::zeros())
            };
            let om_ge = om_gt + jw * dq[j];
            // Angular velocity of the link carrying joint j's axis.
            let om_lt = omega - om_ge;
            let s_ge = s_gt + jv * dq[j];
            let jwd = om_lt.cross(&jw);
            let mut jvd = om_lt.cross(&jv);
            if revolute {
                jvd += w.cross(&s_ge);
            }
            let sd_ge = sd_gt + jv * ddq[j] + jvd * dq[j];
            let omd_ge = omd_gt + jw * ddq[j] + jwd * dq[j];
            if let Some(d) = der.as_deref_mut() {
                let omd_lt = omega_dot - omd_ge;
                // J̈_v,j = d/dt J̇_v,j = ∂p̈/∂q_j.
                let mut jvdd = omd_lt.cross(&jv) + om_lt.cross(&jvd);
                if revolute {
                    jvdd += jwd.cross(&s_ge) + w.cross(&sd_ge);
                }
                let dw_dq = jw.cross(&om_gt);
                d.d_linear_velocity_dq.set_column(j, &jvd);
                d.d_linear_acceleration_dq.set_column(j, &jvdd);
                d.d_linear_acceleration_ddq.set_column(j, &(jvd * 2.0));
                d.d_angular_velocity_dq.set_column(j, &dw_dq);
                d.d_angular_acceleration_dq
                    .set_column(j, &(jw.cross(&omd_gt) + jwd.cross(&om_gt)));
                d.d_angular_acceleration_ddq.set_column(j, &(dw_dq + jwd));
            }
            set6(&mut out.jacobian, j, &jv, &jw);
            set6(&mut out.jacobian_dot, j, &jvd, &jwd);
            om_gt = om_ge;
            omd_gt = omd_ge;
            s_gt = s_ge;
            sd_gt = sd_ge;
        }
        // ṗ = S_{≥0} and p̈ = Ṡ_{≥0} in exact arithmetic; the sweep's values
        // stay in `out`, so that `frame_state` agrees with this bit for bit.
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
        let p = out.position;
        for j in 0..self.joints.len() {
            let w = col3(&out.joint_axes, j);
            if self.joints[j].kind == JointType::Revolute {
                let jv = w.cross(&(p - col3(&out.joint_origins, j)));
                set6(&mut out.jacobian, j, &jv, &w);
            } else {
                set6(&mut out.jacobian, j, &w, &Vector3::zeros());
            }
        }
        out.jacobian_dot.fill(0.0);
    }
}
