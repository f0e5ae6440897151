//! The tip -> base pass of the forward kinematics (module docs, "Forward
//! pass" and "Derivatives") four joints at a time: joint j's columns of J, J̇
//! and of the first derivatives, and the chain rule of a scalar of the motion
//! through them.
//!
//! Only the four suffix sums Ω, S, Ω̇, Ṡ run joint after joint; every other
//! quantity of joint j is a fixed expression of its axis, origin, rates and
//! those sums, so a group of four joints computes it in vector lanes (one lane
//! per joint, the lanes past the last joint at zero and discarded). Each lane
//! evaluates the scalar formula term for term in the same order, so the
//! results are those of one joint at a time, bit for bit.

use nalgebra::{Matrix3xX, Vector3};

use super::MotionCovector;
use super::chain::Chain;
use super::{FrameState, JointType};

/// One value per joint of a group.
pub(super) type V = [f64; 4];

/// A 3-vector per joint of a group (x, y, z lanes).
#[derive(Clone, Copy, Default)]
pub(super) struct V3(pub(super) [V; 3]);

#[inline(always)]
fn map2(a: V, b: V, f: impl Fn(f64, f64) -> f64) -> V {
    std::array::from_fn(|l| f(a[l], b[l]))
}

impl V3 {
    /// The same vector in every lane.
    #[inline(always)]
    fn splat(v: &Vector3<f64>) -> Self {
        Self([[v.x; 4], [v.y; 4], [v.z; 4]])
    }
    #[inline(always)]
    fn add(&self, b: &Self) -> Self {
        Self(std::array::from_fn(|c| {
            map2(self.0[c], b.0[c], |x, y| x + y)
        }))
    }
    #[inline(always)]
    fn sub(&self, b: &Self) -> Self {
        Self(std::array::from_fn(|c| {
            map2(self.0[c], b.0[c], |x, y| x - y)
        }))
    }
    /// Lane l times s[l].
    #[inline(always)]
    fn scale(&self, s: V) -> Self {
        Self(std::array::from_fn(|c| map2(self.0[c], s, |x, y| x * y)))
    }
    /// nalgebra's `cross`, lane by lane.
    #[inline(always)]
    fn cross(&self, b: &Self) -> Self {
        let ([ax, ay, az], [bx, by, bz]) = (self.0, b.0);
        let m = |p: V, q: V, r: V, s: V| {
            map2(
                map2(p, q, |x, y| x * y),
                map2(r, s, |x, y| x * y),
                |x, y| x - y,
            )
        };
        Self([m(ay, bz, az, by), m(az, bx, ax, bz), m(ax, by, ay, bx)])
    }
    /// nalgebra's `dot` (a + b + c of the three products), lane by lane.
    #[inline(always)]
    fn dot(&self, b: &Self) -> V {
        let p = |c: usize| map2(self.0[c], b.0[c], |x, y| x * y);
        map2(map2(p(0), p(1), |x, y| x + y), p(2), |x, y| x + y)
    }
    /// Lane l of `a` where `pick[l]`, else of `self`.
    #[inline(always)]
    fn or_where(&self, pick: [bool; 4], a: &Self) -> Self {
        Self(std::array::from_fn(|c| {
            std::array::from_fn(|l| if pick[l] { a.0[c][l] } else { self.0[c][l] })
        }))
    }
    /// Lane l as a vector.
    #[inline(always)]
    pub(super) fn lane(&self, l: usize) -> Vector3<f64> {
        Vector3::new(self.0[0][l], self.0[1][l], self.0[2][l])
    }
    #[inline(always)]
    pub(super) fn set_lane(&mut self, l: usize, v: &Vector3<f64>) {
        for c in 0..3 {
            self.0[c][l] = v[c];
        }
    }
}

/// Joints j0..j0 + count's columns of J, J̇ and of the first derivatives,
/// lane l for joint j0 + l.
#[derive(Default)]
pub(super) struct JointColumns {
    pub(super) j0: usize,
    pub(super) count: usize,
    /// J_v and J_ω.
    pub(super) jv: V3,
    pub(super) jw: V3,
    /// J̇_v = ∂ṗ/∂q and J̇_ω.
    pub(super) jvd: V3,
    pub(super) jwd: V3,
    /// J̈_v = ∂p̈/∂q.
    pub(super) jvdd: V3,
    /// ∂ω/∂q, ∂ω̇/∂q, ∂ω̇/∂q̇.
    pub(super) dw_dq: V3,
    pub(super) dwd_dq: V3,
    pub(super) dwd_ddq: V3,
}

impl JointColumns {
    /// ∂p̈/∂q̇ = 2 J̇_v.
    #[inline(always)]
    pub(super) fn d_linear_acceleration_ddq(&self) -> V3 {
        self.jvd.scale([2.0; 4])
    }

    /// The joints' (∂φ/∂q_j, ∂φ/∂q̇_j, ∂φ/∂q̈_j) of a scalar φ of the motion
    /// with partials `c`, into the slices at j0.
    #[inline(always)]
    pub(super) fn contract(&self, c: &MotionCovector, grad: (&mut [f64], &mut [f64], &mut [f64])) {
        let [rot, lv, av, la, aa] = [
            c.rotation,
            c.linear_velocity,
            c.angular_velocity,
            c.linear_acceleration,
            c.angular_acceleration,
        ]
        .map(|v| V3::splat(&v));
        let sum = |a: V, b: V| map2(a, b, |x, y| x + y);
        let g_q = sum(
            sum(
                sum(
                    sum(rot.dot(&self.jw), la.dot(&self.jvdd)),
                    av.dot(&self.dw_dq),
                ),
                aa.dot(&self.dwd_dq),
            ),
            lv.dot(&self.jvd),
        );
        let g_dq = sum(
            sum(
                sum(la.dot(&self.d_linear_acceleration_ddq()), av.dot(&self.jw)),
                aa.dot(&self.dwd_ddq),
            ),
            lv.dot(&self.jv),
        );
        let g_ddq = sum(la.dot(&self.jv), aa.dot(&self.jw));
        let (j0, n) = (self.j0, self.count);
        grad.0[j0..j0 + n].copy_from_slice(&g_q[..n]);
        grad.1[j0..j0 + n].copy_from_slice(&g_dq[..n]);
        grad.2[j0..j0 + n].copy_from_slice(&g_ddq[..n]);
    }
}

impl Chain {
    /// Tip -> base over the joints in groups of four: from the sweep's
    /// `motion` and the joint axes and origins, each group's columns go to
    /// `group(..)` (the group holding the last joint first). A caller that
    /// reads only some of them lets the others be optimised away.
    #[inline(always)]
    pub(super) fn columns(
        &self,
        dq: &[f64],
        ddq: &[f64],
        motion: &FrameState,
        axes: &Matrix3xX<f64>,
        origins: &Matrix3xX<f64>,
        mut group: impl FnMut(&JointColumns),
    ) {
        let n = self.joints.len();
        let omega = V3::splat(&motion.angular_velocity);
        let omega_dot = V3::splat(&motion.angular_acceleration);
        let p = V3::splat(&motion.position);
        // Suffix sums over joints k > j (then ≥ j): Ω = Σ J_ω,k q̇_k,
        // Ω̇ = Σ (J_ω,k q̈_k + J̇_ω,k q̇_k), S = Σ J_v,k q̇_k, Ṡ = Σ (J_v,k q̈_k + J̇_v,k q̇_k).
        let mut sums = Sums::default();
        let frame = Frame {
            p,
            omega,
            omega_dot,
        };
        for j0 in (0..n.div_ceil(4)).rev().map(|g| 4 * g) {
            let count = (n - j0).min(4);
            let mut lanes = Lanes {
                j0,
                count,
                w: V3::default(),
                o: V3::default(),
                rate: [0.0; 4],
                accel: [0.0; 4],
                // Lanes past the last joint are zero whatever their kind.
                revolute: [true; 4],
            };
            for l in 0..count {
                let j = j0 + l;
                lanes
                    .w
                    .set_lane(l, &axes.fixed_view::<3, 1>(0, j).into_owned());
                lanes
                    .o
                    .set_lane(l, &origins.fixed_view::<3, 1>(0, j).into_owned());
                (lanes.rate[l], lanes.accel[l]) = (dq[j], ddq[j]);
                lanes.revolute[l] = self.joints[j].kind == JointType::Revolute;
            }
            // The common all-revolute group without selects.
            if lanes.revolute == [true; 4] {
                group(&lanes.columns::<true>(&frame, &mut sums));
            } else {
                group(&lanes.columns::<false>(&frame, &mut sums));
            }
        }
    }
}

/// The frame's p, ω, ω̇ in every lane.
struct Frame {
    p: V3,
    omega: V3,
    omega_dot: V3,
}

/// The suffix sums Ω, Ω̇, S, Ṡ over the joints after the current one.
#[derive(Default)]
struct Sums {
    om: Vector3<f64>,
    omd: Vector3<f64>,
    s: Vector3<f64>,
    sd: Vector3<f64>,
}

/// One group's joint data: axes z, origins o, q̇, q̈ and kinds.
struct Lanes {
    j0: usize,
    count: usize,
    w: V3,
    o: V3,
    rate: V,
    accel: V,
    revolute: [bool; 4],
}

impl Lanes {
    /// `base`, with lane l of `revolute` where that joint is revolute
    /// (`ALL`: every lane is).
    #[inline(always)]
    fn pick<const ALL: bool>(&self, base: &V3, revolute: &V3) -> V3 {
        if ALL {
            *revolute
        } else {
            base.or_where(self.revolute, revolute)
        }
    }

    /// The group's columns, carrying the suffix sums `sums` past it.
    #[inline(always)]
    fn columns<const ALL: bool>(&self, f: &Frame, sums: &mut Sums) -> JointColumns {
        let Self {
            j0,
            count,
            w,
            o,
            rate,
            accel,
            ..
        } = *self;
        // Revolute: J_v = z × (p − o), J_ω = z; prismatic: J_v = z, J_ω = 0.
        let jv = self.pick::<ALL>(&w, &w.cross(&f.p.sub(&o)));
        let jw = self.pick::<ALL>(&V3::default(), &w);
        let (jv_dq, jw_dq) = (jv.scale(rate), jw.scale(rate));
        let (mut om_gts, mut om_ge, mut s_ge) = (V3::default(), V3::default(), V3::default());
        for l in (0..count).rev() {
            om_gts.set_lane(l, &sums.om);
            sums.om += jw_dq.lane(l);
            sums.s += jv_dq.lane(l);
            om_ge.set_lane(l, &sums.om);
            s_ge.set_lane(l, &sums.s);
        }
        // Angular velocity of the link carrying each joint's axis.
        let om_lt = f.omega.sub(&om_ge);
        let jwd = om_lt.cross(&jw);
        let jvd = om_lt.cross(&jv);
        let jvd = self.pick::<ALL>(&jvd, &jvd.add(&w.cross(&s_ge)));
        let (jv_ddq, jvd_dq) = (jv.scale(accel), jvd.scale(rate));
        let (jw_ddq, jwd_dq) = (jw.scale(accel), jwd.scale(rate));
        let (mut omd_gts, mut omd_ge, mut sd_ge) = (V3::default(), V3::default(), V3::default());
        for l in (0..count).rev() {
            omd_gts.set_lane(l, &sums.omd);
            sums.sd = sums.sd + jv_ddq.lane(l) + jvd_dq.lane(l);
            sums.omd = sums.omd + jw_ddq.lane(l) + jwd_dq.lane(l);
            omd_ge.set_lane(l, &sums.omd);
            sd_ge.set_lane(l, &sums.sd);
        }
        let omd_lt = f.omega_dot.sub(&omd_ge);
        // J̈_v,j = d/dt J̇_v,j = ∂p̈/∂q_j.
        let jvdd = omd_lt.cross(&jv).add(&om_lt.cross(&jvd));
        let jvdd = self.pick::<ALL>(&jvdd, &jvdd.add(&jwd.cross(&s_ge).add(&w.cross(&sd_ge))));
        let dw_dq = jw.cross(&om_gts);
        JointColumns {
            j0,
            count,
            jv,
            jw,
            jvd,
            jwd,
            jvdd,
            dw_dq,
            dwd_dq: jw.cross(&omd_gts).add(&jwd.cross(&om_gts)),
            dwd_ddq: dw_dq.add(&jwd),
        }
    }
}
