//! Exact second derivatives of θ̈ (paper eq. 6) over z = (q, θ, q̇, θ̇, u), for
//! the OCP's exact Hessian of the Lagrangian.
//!
//! # Derivation
//! With e = R_b[cos θ, sin θ, 0]ᵀ, e' = R_b[−sin θ, cos θ, 0]ᵀ, z_b = R_b e_3,
//! eq. (6) reads θ̈ = −2ζω_n θ̇ − ω_n² θ + (1/l) e'·(g − a) − ω̇·z_b − (ω·e)(ω·e').
//!
//! Everything is written with screw algebra in the coordinates of the Jacobian
//! (LOCAL_WORLD_ALIGNED: origin at the frame origin p, base axes). The joint
//! twists ξ_i = (v_i, ω_i) are the columns of J; ξ_0 = (−g, 0) is gravity seen as
//! an upward acceleration of the base (index 0, upstream of every joint, u_0 = 1).
//! The spatial velocity and acceleration are V = Σ q̇_i ξ_i and
//! A = Σ_{i≥0} u_i ξ_i + Σ_{i<j} q̇_i q̇_j [ξ_i, ξ_j], and
//!
//! θ̈ = −2ζω_n θ̇ − ω_n² θ + ℓ(A) + B(V, V),
//!
//! ℓ(X) = −(1/l) e'·X_v − z_b·X_ω,  B(X, Y) = −(e·X_ω)(e'·Y_ω) − (c/l) e'·(X_ω × Y_v),
//!
//! with c = 1 for [`BeamAcceleration::Classical`] (p̈ = a_spatial + ω × ṗ) and
//! c = 0 for [`BeamAcceleration::Spatial`]. ℓ and B are attached to the beam
//! frame, and ∂ξ_i/∂q_k = [ξ_k, ξ_i] for k < i (0 otherwise). Hence, for any
//! expression M built from ℓ, B, brackets and joint twists,
//! ∂M/∂q_k = −Σ_{slots i < k} M(…, [ξ_k, ξ_i], …): only the twists upstream of
//! joint k "see" its rotation relative to the beam. Applying that rule twice, with
//! prefix sums V_{<k}, A_{<k}, gives every block in O(n²) dot products of
//! 6-vectors precomputed in O(n). θ enters through e, e' only (∂e/∂θ = e',
//! ∂e'/∂θ = −e), so ℓ_θ, B_θ, … are again attached to the beam frame.

use super::{BeamAcceleration, GRAVITY, ModelError, Pendulum};
use nalgebra::{DMatrix, Matrix3, Matrix6xX, Vector3};

/// A twist (motion vector) in LOCAL_WORLD_ALIGNED coordinates: linear part
/// (velocity of the point at the frame origin) and angular part.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Twist {
    v: Vector3<f64>,
    w: Vector3<f64>,
}

/// A linear form on twists (a wrench-like covector).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Cov {
    v: Vector3<f64>,
    w: Vector3<f64>,
}

impl Twist {
    const ZERO: Self = Self {
        v: Vector3::new(0.0, 0.0, 0.0),
        w: Vector3::new(0.0, 0.0, 0.0),
    };
}

impl Cov {
    #[inline(always)]
    fn dot(&self, x: &Twist) -> f64 {
        self.v.dot(&x.v) + self.w.dot(&x.w)
    }
}

/// B(X, Y) = Σ_t c_t (a_t·X_ω)(b_t·Y_ω) + m·(X_ω × Y_v) with up to two product terms;
/// only its symmetric part Bs(X, Y) = B(X, Y) + B(Y, X) is ever needed.
#[derive(Debug, Clone, Copy)]
struct Bilinear {
    terms: [(Vector3<f64>, Vector3<f64>, f64); 2],
    m: Vector3<f64>,
}

impl Bilinear {
    /// The covector Bs(·, y).
    #[inline(always)]
    fn sym_cov(&self, y: &Twist) -> Cov {
        let mut w = y.v.cross(&self.m);
        // A term with c = 0 (θ̈'s B has one product) adds nothing.
        for (a, b, c) in self.terms.iter().filter(|t| t.2 != 0.0) {
            w += *c * (b.dot(&y.w) * a + a.dot(&y.w) * b);
        }
        Cov {
            v: self.m.cross(&y.w),
            w,
        }
    }

    /// B(x, x).
    #[inline(always)]
    fn quadratic(&self, x: &Twist) -> f64 {
        let mut s = self.m.dot(&x.w.cross(&x.v));
        for (a, b, c) in self.terms.iter().filter(|t| t.2 != 0.0) {
            s += c * a.dot(&x.w) * b.dot(&x.w);
        }
        s
    }
}

/// Four joints' values of one scalar (one lane of a structure of arrays).
type L4 = [f64; 4];

/// Four 3-vectors by components, one joint per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
struct V4 {
    x: L4,
    y: L4,
    z: L4,
}

#[inline(always)]
fn lanes(f: impl Fn(usize) -> f64) -> L4 {
    std::array::from_fn(f)
}

#[inline(always)]
fn l_add(a: L4, b: L4) -> L4 {
    lanes(|i| a[i] + b[i])
}

#[inline(always)]
fn l_sub(a: L4, b: L4) -> L4 {
    lanes(|i| a[i] - b[i])
}

#[inline(always)]
fn l_mul(a: L4, b: L4) -> L4 {
    lanes(|i| a[i] * b[i])
}

impl V4 {
    const ZERO: Self = Self {
        x: [0.0; 4],
        y: [0.0; 4],
        z: [0.0; 4],
    };

    #[inline(always)]
    fn splat(v: &Vector3<f64>) -> Self {
        Self {
            x: [v.x; 4],
            y: [v.y; 4],
            z: [v.z; 4],
        }
    }

    #[inline(always)]
    fn add(&self, o: &V4) -> V4 {
        V4 {
            x: l_add(self.x, o.x),
            y: l_add(self.y, o.y),
            z: l_add(self.z, o.z),
        }
    }

    #[inline(always)]
    fn sub(&self, o: &V4) -> V4 {
        V4 {
            x: l_sub(self.x, o.x),
            y: l_sub(self.y, o.y),
            z: l_sub(self.z, o.z),
        }
    }

    /// s·self, lane by lane.
    #[inline(always)]
    fn scale(&self, s: L4) -> V4 {
        V4 {
            x: l_mul(s, self.x),
            y: l_mul(s, self.y),
            z: l_mul(s, self.z),
        }
    }

    /// The cross product, with nalgebra's operations (so the same values).
    #[inline(always)]
    fn cross(&self, b: &V4) -> V4 {
        V4 {
            x: l_sub(l_mul(self.y, b.z), l_mul(self.z, b.y)),
            y: l_sub(l_mul(self.z, b.x), l_mul(self.x, b.z)),
            z: l_sub(l_mul(self.x, b.y), l_mul(self.y, b.x)),
        }
    }

    /// The dot product, with nalgebra's operations.
    #[inline(always)]
    fn dot(&self, b: &V4) -> L4 {
        l_add(
            l_add(l_mul(self.x, b.x), l_mul(self.y, b.y)),
            l_mul(self.z, b.z),
        )
    }
}

/// Four twists or covectors (linear part, angular part), one joint per lane:
/// the lane forms of [`Twist`] and [`Cov`] with the same operations.
#[derive(Debug, Clone, Copy, PartialEq)]
struct S4 {
    v: V4,
    w: V4,
}

impl S4 {
    const ZERO: Self = Self {
        v: V4::ZERO,
        w: V4::ZERO,
    };

    #[inline(always)]
    fn splat(v: &Vector3<f64>, w: &Vector3<f64>) -> Self {
        Self {
            v: V4::splat(v),
            w: V4::splat(w),
        }
    }

    /// The six components (v.x, v.y, v.z, w.x, w.y, w.z), four lanes each.
    #[inline(always)]
    fn rows(&self) -> [L4; 6] {
        [self.v.x, self.v.y, self.v.z, self.w.x, self.w.y, self.w.z]
    }

    #[inline(always)]
    fn from_rows(r: [L4; 6]) -> Self {
        Self {
            v: V4 {
                x: r[0],
                y: r[1],
                z: r[2],
            },
            w: V4 {
                x: r[3],
                y: r[4],
                z: r[5],
            },
        }
    }

    /// s·self, lane by lane.
    #[inline(always)]
    fn scale(&self, s: L4) -> S4 {
        S4 {
            v: self.v.scale(s),
            w: self.w.scale(s),
        }
    }

    /// Lane `i` of `self` in every lane.
    #[inline(always)]
    fn broadcast(&self, i: usize) -> Self {
        let b = |c: &L4| [c[i]; 4];
        Self {
            v: V4 {
                x: b(&self.v.x),
                y: b(&self.v.y),
                z: b(&self.v.z),
            },
            w: V4 {
                x: b(&self.w.x),
                y: b(&self.w.y),
                z: b(&self.w.z),
            },
        }
    }

    /// Lie brackets [self, o] = (ω₁ × v₂ − ω₂ × v₁, ω₁ × ω₂).
    #[inline(always)]
    fn bracket(&self, o: &S4) -> S4 {
        S4 {
            v: self.w.cross(&o.v).sub(&o.w.cross(&self.v)),
            w: self.w.cross(&o.w),
        }
    }

    /// The pairing c·x of covectors `self` with twists `x`.
    #[inline(always)]
    fn dot(&self, x: &S4) -> L4 {
        l_add(self.v.dot(&x.v), self.w.dot(&x.w))
    }

    /// The covectors ad_xᵀ c: (ad_xᵀ c)·y = c·[x, y].
    #[inline(always)]
    fn ad_t(&self, x: &S4) -> S4 {
        S4 {
            v: self.v.cross(&x.w),
            w: self.v.cross(&x.v).add(&self.w.cross(&x.w)),
        }
    }

    #[inline(always)]
    fn add(&self, o: &S4) -> S4 {
        S4 {
            v: self.v.add(&o.v),
            w: self.w.add(&o.w),
        }
    }

    #[inline(always)]
    fn sub(&self, o: &S4) -> S4 {
        S4 {
            v: self.v.sub(&o.v),
            w: self.w.sub(&o.w),
        }
    }
}

impl From<&Cov> for S4 {
    #[inline(always)]
    fn from(c: &Cov) -> Self {
        S4::splat(&c.v, &c.w)
    }
}

impl From<&Twist> for S4 {
    #[inline(always)]
    fn from(t: &Twist) -> Self {
        S4::splat(&t.v, &t.w)
    }
}

impl Bilinear {
    /// [`Bilinear::sym_cov`] of four twists.
    #[inline(always)]
    fn sym_cov4(&self, y: &S4) -> S4 {
        let m = V4::splat(&self.m);
        let mut w = y.v.cross(&m);
        for (a, b, c) in self.terms.iter().filter(|t| t.2 != 0.0) {
            let (a4, b4) = (V4::splat(a), V4::splat(b));
            let t = a4.scale(b4.dot(&y.w)).add(&b4.scale(a4.dot(&y.w)));
            w = w.add(&t.scale([*c; 4]));
        }
        S4 {
            v: m.cross(&y.w),
            w,
        }
    }
}

/// Where θ̈ and its second derivatives are evaluated: the beam frame's Jacobian
/// and orientation at q, and the rest of the state and input.
#[derive(Debug, Clone, Copy)]
pub struct PendulumPoint<'a> {
    /// Frame Jacobian J(q) of {b}, 6×n, LOCAL_WORLD_ALIGNED, linear rows first
    /// ([`crate::kinematics::FrameKinematics::jacobian`]).
    pub jacobian: &'a Matrix6xX<f64>,
    /// R_b(q) (columns: the axes of {b} in base coordinates).
    pub rotation: &'a Matrix3<f64>,
    /// Pendulum angle θ, rad.
    pub theta: f64,
    /// Pendulum rate θ̇, rad/s.
    pub theta_dot: f64,
    /// Joint velocities q̇ (n), rad/s or m/s.
    pub dq: &'a [f64],
    /// Joint accelerations u = q̈ (n), rad/s² or m/s².
    pub ddq: &'a [f64],
}

/// Exact ∇²θ̈ of the pendulum (eq. 6) driven by a serial chain, with its scratch
/// memory for one chain of n joints (allocated once by [`PendulumHessian::new`];
/// evaluation allocates nothing).
///
/// The per-joint algebra runs four joints at a time: joint k is lane k % 4 of
/// entry k / 4 of the `*4` arrays (past n, ξ and Y are zero, so are all
/// their products, and nothing is read from those lanes), and each entry of
/// a block is one lane of a dot product with a broadcast joint.
#[derive(Debug, Clone)]
pub struct PendulumHessian {
    n: usize,
    /// V = V_{<n} and A = A_{<n} (gravity included).
    v: Twist,
    a: Twist,
    /// Lanes of ξ_k, Y_k = [ξ_k, V_{<k}] = ∂V/∂q_k, V_{<k}, V_{<k+1} and A_{<k}.
    xi4: Vec<S4>,
    y4: Vec<S4>,
    vlt4: Vec<S4>,
    vnext4: Vec<S4>,
    alt4: Vec<S4>,
    /// Lanes of ad_{ξ_k}ᵀ ℓ and Bs(·, ξ_k).
    sig4: Vec<S4>,
    beta_xi4: Vec<S4>,
    /// Lanes of the coefficients of the q–q and q̇–q blocks (see `fill`).
    kappa4: Vec<S4>,
    eta4: Vec<S4>,
    rho_minus_beta4: Vec<S4>,
    phi4: Vec<S4>,
}

/// Twists of four joints k (one per lane) shared by their θ-mixed entries
/// and their blocks.
#[derive(Clone, Copy)]
struct JointTerms {
    /// ξ_k.
    xi: S4,
    /// Y_k = [ξ_k, V_{<k}].
    y: S4,
    /// V_{<k}.
    vlt: S4,
    /// X_k = [ξ_k, A_{<k}].
    x_k: S4,
    /// V_{≥k} = V − V_{<k}.
    v_ge: S4,
    /// S_k = V_{<k} − V_{>k}.
    s_m: S4,
}

/// Which index of z = (q, θ, q̇, θ̇, u) each variable has.
struct Idx {
    n: usize,
}

impl Idx {
    fn q(&self, k: usize) -> usize {
        k
    }
    fn theta(&self) -> usize {
        self.n
    }
    fn dq(&self, m: usize) -> usize {
        self.n + 1 + m
    }
    fn u(&self, i: usize) -> usize {
        2 * self.n + 2 + i
    }
}

/// The forms of θ̈ and their θ-derivatives at one point.
struct Forms {
    ell: Cov,
    ell_t: Cov,
    ell_tt: Cov,
    b: Bilinear,
    b_t: Bilinear,
    b_tt: Bilinear,
}

impl Forms {
    /// The forms of θ̈ (`derivative` false) or of ∂θ̈/∂θ (`derivative` true):
    /// ∂θ̈/∂θ = −ω_n² + ℓ_θ(A) + B_θ(V, V) has the structure of θ̈ with every
    /// form replaced by its θ-derivative (and no θ̇ term), so its Hessian is
    /// the same fill with (ℓ, ℓ_θ, ℓ_θθ, B, B_θ, B_θθ) shifted by one order.
    #[inline(always)]
    fn of(pendulum: &Pendulum, rotation: &Matrix3<f64>, theta: f64, derivative: bool) -> Self {
        let f = Self::new(pendulum, rotation, theta);
        if !derivative {
            return f;
        }
        // ℓ_θθθ = −ℓ_θ (e''' = −e'); B_θθθ from d/dθ of B_θθ's terms:
        // 4(e'·X)(e'·Y) − 4(e·X)(e·Y), m_θθθ = −c e (= −m_θ).
        let (e, ep) = (f.b_tt.terms[0].0, f.b_tt.terms[0].1);
        let b_ttt = Bilinear {
            terms: [(ep, ep, 4.0), (e, e, -4.0)],
            m: -f.b_t.m,
        };
        Self {
            ell: f.ell_t,
            ell_t: f.ell_tt,
            ell_tt: Cov {
                v: -f.ell_t.v,
                w: f.ell_t.w,
            },
            b: f.b_t,
            b_t: f.b_tt,
            b_tt: b_ttt,
        }
    }

    #[inline(always)]
    fn new(pendulum: &Pendulum, rotation: &Matrix3<f64>, theta: f64) -> Self {
        let il = 1.0 / pendulum.params.length;
        let c = match pendulum.acceleration {
            BeamAcceleration::Classical => il,
            BeamAcceleration::Spatial => 0.0,
        };
        let (s, co) = theta.sin_cos();
        let e = rotation * Vector3::new(co, s, 0.0);
        let ep = rotation * Vector3::new(-s, co, 0.0);
        let zb: Vector3<f64> = rotation.column(2).into_owned();
        let z = Vector3::zeros();
        Self {
            ell: Cov {
                v: -il * ep,
                w: -zb,
            },
            ell_t: Cov { v: il * e, w: z },
            ell_tt: Cov { v: il * ep, w: z },
            b: Bilinear {
                terms: [(e, ep, -1.0), (z, z, 0.0)],
                m: -c * ep,
            },
            b_t: Bilinear {
                terms: [(ep, ep, -1.0), (e, e, 1.0)],
                m: c * e,
            },
            b_tt: Bilinear {
                terms: [(e, ep, 2.0), (ep, e, 2.0)],
                m: c * ep,
            },
        }
    }
}

impl PendulumHessian {
    /// Scratch memory for a chain of `n` joints.
    pub fn new(n: usize) -> Self {
        let lanes = vec![S4::ZERO; n.div_ceil(4)];
        Self {
            n,
            v: Twist::ZERO,
            a: Twist::ZERO,
            xi4: lanes.clone(),
            y4: lanes.clone(),
            vlt4: lanes.clone(),
            vnext4: lanes.clone(),
            alt4: lanes.clone(),
            sig4: lanes.clone(),
            beta_xi4: lanes.clone(),
            kappa4: lanes.clone(),
            eta4: lanes.clone(),
            rho_minus_beta4: lanes.clone(),
            phi4: lanes,
        }
    }

    /// Structural non-zeros (i, j) of ∇²θ̈ over z = (q, θ, q̇, θ̇, u) for n
    /// joints: θ̈ is affine in θ̇ and in u, has no u·q̇ terms, and u_k meets q_l
    /// only through [ξ_k, ξ_l] for k < l (see `fill`).
    pub fn pattern(n: usize) -> Vec<(usize, usize)> {
        let ix = Idx { n };
        let u0 = ix.u(0);
        let zero = |i: usize, j: usize| {
            let (a, b) = (i.max(j), i.min(j));
            a == ix.dq(n - 1) + 1
                || b == ix.dq(n - 1) + 1
                || (b >= u0)
                || (a >= u0 && (ix.dq(0)..ix.dq(n - 1) + 1).contains(&b))
                || (a >= u0 && b < n && b <= a - u0)
        };
        let nz = 3 * n + 2;
        (0..nz)
            .flat_map(|i| (0..nz).map(move |j| (i, j)))
            .filter(|&(i, j)| !zero(i, j))
            .collect()
    }

    /// Number of joints n this scratch was made for.
    pub fn dof(&self) -> usize {
        self.n
    }

    fn check(&self, p: &PendulumPoint) -> Result<(), ModelError> {
        let n = self.n;
        let wrong = |what: &str, got: usize| ModelError::WrongLength {
            what: what.to_string(),
            expected: n,
            got,
        };
        if p.jacobian.ncols() != n {
            return Err(wrong("Jacobian (columns)", p.jacobian.ncols()));
        }
        if p.dq.len() != n {
            return Err(wrong("q̇", p.dq.len()));
        }
        if p.ddq.len() != n {
            return Err(wrong("u = q̈", p.ddq.len()));
        }
        Ok(())
    }

    /// Twists and prefix sums in lanes: ξ_k, Y_k, V_{<k}, V_{<k+1}, A_{<k}
    /// (V_{<k+1} = V_{<k} + q̇_k ξ_k, A_{<k+1} = A_{<k} + u_k ξ_k + q̇_k [V_{<k}, ξ_k]
    /// with [V_{<k}, ξ_k] = −Y_k), and V, A.
    #[inline(always)]
    fn prefix(&mut self, p: &PendulumPoint) {
        let n = self.n;
        let jac = p.jacobian.as_slice();
        let mut v = [0.0; 6];
        let mut a = [-GRAVITY.x, -GRAVITY.y, -GRAVITY.z, 0.0, 0.0, 0.0];
        for b in 0..self.xi4.len() {
            let joint = |i: usize| Some(4 * b + i).filter(|&k| k < n);
            let mut rows = [[0.0; 4]; 6];
            for i in 0..4 {
                if let Some(k) = joint(i) {
                    for (c, r) in rows.iter_mut().enumerate() {
                        r[i] = jac[6 * k + c];
                    }
                }
            }
            let dq = lanes(|i| joint(i).map_or(0.0, |k| p.dq[k]));
            let ddq = lanes(|i| joint(i).map_or(0.0, |k| p.ddq[k]));
            let xi = S4::from_rows(rows);
            // The sums run joint by joint (lane by lane), one per component.
            let vel = xi.scale(dq).rows();
            let (mut before, mut after) = ([[0.0; 4]; 6], [[0.0; 4]; 6]);
            for i in 0..4 {
                for c in 0..6 {
                    before[c][i] = v[c];
                    v[c] += vel[c][i];
                    after[c][i] = v[c];
                }
            }
            let vlt = S4::from_rows(before);
            let y = xi.bracket(&vlt);
            let (push, turn) = (xi.scale(ddq).rows(), y.scale(dq).rows());
            let mut alt = [[0.0; 4]; 6];
            for i in 0..4 {
                for c in 0..6 {
                    alt[c][i] = a[c];
                    a[c] = a[c] + push[c][i] - turn[c][i];
                }
            }
            self.xi4[b] = xi;
            self.y4[b] = y;
            self.vlt4[b] = vlt;
            self.vnext4[b] = S4::from_rows(after);
            self.alt4[b] = S4::from_rows(alt);
        }
        self.v = Twist {
            v: Vector3::new(v[0], v[1], v[2]),
            w: Vector3::new(v[3], v[4], v[5]),
        };
        self.a = Twist {
            v: Vector3::new(a[0], a[1], a[2]),
            w: Vector3::new(a[3], a[4], a[5]),
        };
    }

    /// θ̈ from the screw form above (equal to eq. 6; exposed so that tests can
    /// check the rewrite against [`Pendulum::theta_ddot`]), rad/s².
    pub fn theta_ddot(
        &mut self,
        pendulum: &Pendulum,
        p: &PendulumPoint,
    ) -> Result<f64, ModelError> {
        self.check(p)?;
        self.prefix(p);
        let f = Forms::new(pendulum, p.rotation, p.theta);
        let (wn, zeta) = (pendulum.params.omega_n, pendulum.params.zeta);
        let (a, v) = (self.a, self.v);
        Ok(-2.0 * zeta * wn * p.theta_dot - wn * wn * p.theta + f.ell.dot(&a) + f.b.quadratic(&v))
    }

    /// `scale`·∇²θ̈ over z = (q, θ, q̇, θ̇, u) (nz = 3n + 2) into `out` (nz×nz, full
    /// symmetric, every entry overwritten). The θ̇ row and the u–u and u–q̇ blocks
    /// are zero because θ̈ is affine in θ̇ and u and has no u·q̇ terms.
    pub fn hessian(
        &mut self,
        pendulum: &Pendulum,
        p: &PendulumPoint,
        scale: f64,
        out: &mut DMatrix<f64>,
    ) -> Result<(), ModelError> {
        self.checked_fill(pendulum, p, false, scale, out)
    }

    /// `scale`·∇²(∂θ̈/∂θ) over z = (q, θ, q̇, θ̇, u) into `out` (nz×nz, full
    /// symmetric, every entry overwritten): the third derivatives of θ̈ with
    /// one θ-derivative, for models that carry ∂θ/∂(parameter)
    /// ([`super::SensitivitySetup`]). Same structure as [`Self::hessian`].
    pub fn theta_derivative_hessian(
        &mut self,
        pendulum: &Pendulum,
        p: &PendulumPoint,
        scale: f64,
        out: &mut DMatrix<f64>,
    ) -> Result<(), ModelError> {
        self.checked_fill(pendulum, p, true, scale, out)
    }

    /// The Hessian of θ̈ (or of ∂θ̈/∂θ if `derivative`) after checking the sizes.
    fn checked_fill(
        &mut self,
        pendulum: &Pendulum,
        p: &PendulumPoint,
        derivative: bool,
        scale: f64,
        out: &mut DMatrix<f64>,
    ) -> Result<(), ModelError> {
        self.check(p)?;
        self.check_square(out)?;
        crate::simd::with_avx2(
            #[inline(always)]
            || {
                self.prefix(p);
                let forms = Forms::of(pendulum, p.rotation, p.theta, derivative);
                self.fill(&forms, scale, out);
            },
        );
        Ok(())
    }

    /// ∂²θ̈/∂θ∂z over z = (q, θ, q̇, θ̇, u) into `out` (3n + 2 entries, every
    /// one overwritten; the θ̇ entry is 0): the θ row of ∇²θ̈, i.e. the
    /// gradient of ∂θ̈/∂θ, without the rest of the Hessian.
    pub fn theta_row(
        &mut self,
        pendulum: &Pendulum,
        p: &PendulumPoint,
        out: &mut [f64],
    ) -> Result<(), ModelError> {
        self.check(p)?;
        let n = self.n;
        if out.len() != 3 * n + 2 {
            return Err(ModelError::WrongLength {
                what: "θ row of the Hessian".into(),
                expected: 3 * n + 2,
                got: out.len(),
            });
        }
        crate::simd::with_avx2(
            #[inline(always)]
            || {
                self.prefix(p);
                let f = Forms::new(pendulum, p.rotation, p.theta);
                let ix = Idx { n };
                let beta_t_v = S4::from(&f.b_t.sym_cov(&self.v));
                out.fill(0.0);
                for b in 0..self.xi4.len() {
                    let t = self.joint_terms(b);
                    let mixed = Self::theta_mixed(&f, &beta_t_v, &t);
                    for (i, k) in (4 * b..n.min(4 * b + 4)).enumerate() {
                        out[ix.q(k)] = mixed[0][i];
                        out[ix.dq(k)] = mixed[1][i];
                        out[ix.u(k)] = mixed[2][i];
                    }
                }
                out[ix.theta()] = self.theta_theta(&f);
            },
        );
        Ok(())
    }

    fn check_square(&self, out: &DMatrix<f64>) -> Result<(), ModelError> {
        let nz = 3 * self.n + 2;
        if out.nrows() != nz || out.ncols() != nz {
            return Err(ModelError::WrongLength {
                what: format!("Hessian output ({}×{})", out.nrows(), out.ncols()),
                expected: nz,
                got: out.nrows().max(out.ncols()),
            });
        }
        Ok(())
    }

    /// The per-joint twists of the four joints of lane block `b` that every
    /// block needs; `prefix` has run.
    #[inline(always)]
    fn joint_terms(&self, b: usize) -> JointTerms {
        let (xi, y, vlt) = (self.xi4[b], self.y4[b], self.vlt4[b]);
        let v = S4::from(&self.v);
        JointTerms {
            xi,
            y,
            vlt,
            x_k: xi.bracket(&self.alt4[b]),
            v_ge: v.sub(&vlt),
            s_m: vlt.sub(&v.sub(&self.vnext4[b])),
        }
    }

    /// ∂²/∂θ∂(q_k, q̇_k, u_k) of ℓ(A) + B(V, V) from four joints' terms;
    /// `beta_t_v` = Bs_θ(·, V).
    #[inline(always)]
    fn theta_mixed(f: &Forms, beta_t_v: &S4, t: &JointTerms) -> [L4; 3] {
        let ell_t = S4::from(&f.ell_t);
        // θ–q_k: −ℓ_θ(D_k A) − Bs_θ(Y_k, V), D_k A = X_k + [Y_k, V_{≥k}].
        let dka = t.x_k.add(&t.y.bracket(&t.v_ge));
        // θ–q̇_k: ℓ_θ([S_k, ξ_k]) + Bs_θ(ξ_k, V); θ–u_k: ℓ_θ(ξ_k).
        let (a, b) = (ell_t.dot(&dka), beta_t_v.dot(&t.y));
        [
            lanes(|i| -a[i] - b[i]),
            l_add(ell_t.dot(&t.s_m.bracket(&t.xi)), beta_t_v.dot(&t.xi)),
            ell_t.dot(&t.xi),
        ]
    }

    /// θ–θ: ℓ_θθ(A) + B_θθ(V, V); `prefix` has run.
    #[inline(always)]
    fn theta_theta(&self, f: &Forms) -> f64 {
        f.ell_tt.dot(&self.a) + f.b_tt.quadratic(&self.v)
    }

    /// Zero the entries of the nz×nz column-major `o` outside
    /// [`Self::pattern`] that `fill` does not write: the θ̇ row and column,
    /// the q̇–u and u–u blocks and u_k–q_l for k ≥ l. The θ̇ and u columns
    /// are contiguous and cleared whole (`fill` then writes their u_k–q_l
    /// and θ–u_k entries), so few, short clearings remain.
    #[inline(always)]
    fn zero_structure(n: usize, o: &mut [f64]) {
        let ix = Idx { n };
        let nz = 3 * n + 2;
        let th_dot = ix.dq(n - 1) + 1;
        o[th_dot * nz..].fill(0.0);
        for col in o.chunks_exact_mut(nz).take(th_dot) {
            col[th_dot] = 0.0;
        }
        for k in 0..n {
            // Column q_k: rows u_{k..n}; column q̇_k: rows u.
            o[k * nz + ix.u(k)..(k + 1) * nz].fill(0.0);
            o[ix.dq(k) * nz + ix.u(0)..(ix.dq(k) + 1) * nz].fill(0.0);
        }
    }

    /// The blocks; `prefix` has run. Formulas are in the module docs' notation,
    /// S_m = V_{<m} − V_{>m} = ∂(Σ_{i<j} q̇_i q̇_j [ξ_i, ξ_j])/∂q̇_m bracketed with ξ_m.
    #[inline(always)]
    fn fill(&mut self, f: &Forms, scale: f64, out: &mut DMatrix<f64>) {
        let n = self.n;
        let ix = Idx { n };
        let v = self.v;
        let beta_v = f.b.sym_cov(&v);
        let beta_t_v = S4::from(&f.b_t.sym_cov(&v));
        // `check_square` made `out` nz×nz (column-major). Every entry is
        // written once (with its mirror): the structural zeros below, the rest
        // by `set`, so no pass over the whole matrix is needed.
        let nz = out.nrows();
        let o = out.as_mut_slice();
        Self::zero_structure(n, o);
        let mut set = |r: usize, c: usize, val: f64| {
            o[c * nz + r] = scale * val;
            o[r * nz + c] = scale * val;
        };
        let (ell, beta_v4) = (S4::from(&f.ell), S4::from(&beta_v));

        // Per-joint covectors, four joints at a time.
        for b in 0..self.xi4.len() {
            let t = self.joint_terms(b);
            let JointTerms {
                xi,
                y,
                vlt,
                x_k,
                v_ge,
                s_m,
            } = t;
            let sig = ell.ad_t(&xi);
            self.sig4[b] = sig;
            self.beta_xi4[b] = f.b.sym_cov4(&xi);
            let rho = ell.ad_t(&y);
            let beta_y = f.b.sym_cov4(&y);
            self.eta4[b] = rho.add(&beta_y);
            self.rho_minus_beta4[b] = rho.sub(&beta_y);
            // ∂²/∂q_k∂q_l, l ≥ k: ℓ([ξ_l, X_k]) + ℓ([[ξ_l, Y_k], V_{≥k}])
            //   + ℓ([Y_k, [ξ_l, V_{[k,l)}]]) + Bs([ξ_l, Y_k], V) + Bs(Y_k, Y_l),
            // X_k = [ξ_k, A_{<k}], rewritten as κ_k·ξ_l + η_k·Y_l.
            // ad_Yᵀ is linear in the covector: its two terms in one.
            let mu_nu = ell.ad_t(&v_ge).sub(&beta_v4).ad_t(&y);
            let lambda = ell.ad_t(&x_k);
            let tau = rho.ad_t(&vlt);
            self.kappa4[b] = mu_nu.sub(&lambda).add(&tau);
            // ∂²/∂q̇_m∂q_k, k > m: φ_m·ξ_k + (ρ_k − Bs(·, Y_k))·ξ_m.
            let z_m = vlt.add(&self.vnext4[b]);
            let pi = sig.ad_t(&z_m);
            // Likewise the two terms through ad_ξᵀ.
            let chi_psi = ell.ad_t(&s_m).add(&beta_v4).ad_t(&xi);
            self.phi4[b] = chi_psi.sub(&pi);

            let [q_k, dq_k, u_k] = Self::theta_mixed(f, &beta_t_v, &t);
            for (i, k) in (4 * b..n.min(4 * b + 4)).enumerate() {
                set(ix.theta(), ix.q(k), q_k[i]);
                set(ix.theta(), ix.dq(k), dq_k[i]);
                set(ix.theta(), ix.u(k), u_k[i]);
            }
        }
        set(ix.theta(), ix.theta(), self.theta_theta(f));

        // Column k of each block as lanes over the other joint (l or m),
        // joint k broadcast.
        for k in 0..n {
            let (kb, ki) = (k / 4, k % 4);
            let xi_k = self.xi4[kb].broadcast(ki);
            let kappa_k = self.kappa4[kb].broadcast(ki);
            let eta_k = self.eta4[kb].broadcast(ki);
            let rmb_k = self.rho_minus_beta4[kb].broadcast(ki);
            let sig_k = self.sig4[kb].broadcast(ki);
            for b in 0..self.xi4.len() {
                let (xi, y) = (&self.xi4[b], &self.y4[b]);
                let (lo, hi) = (4 * b, n.min(4 * b + 4));
                // Only the entries of lanes l < k (`lower`) or l ≥ k
                // (`upper`) are set: a block wholly on one side skips the other.
                let (lower, upper) = (lo < k, hi > k);
                const Z: L4 = [0.0; 4];
                // q–q (l ≥ k).
                let qq = if upper {
                    l_add(kappa_k.dot(xi), eta_k.dot(y))
                } else {
                    Z
                };
                // q̇_m–q_k: φ_m·ξ_k + (ρ_k − Bs(·, Y_k))·ξ_m for m < k, −η_k·ξ_m else.
                let before = if lower {
                    l_add(self.phi4[b].dot(&xi_k), rmb_k.dot(xi))
                } else {
                    Z
                };
                let after = if upper { eta_k.dot(xi) } else { Z };
                // u_m–q_k: ℓ([ξ_m, ξ_k]) for m < k.
                let uq = if lower { self.sig4[b].dot(&xi_k) } else { Z };
                // q̇_k–q̇_l (l ≥ k): ℓ([ξ_k, ξ_l]) + Bs(ξ_k, ξ_l), the bracket 0 at l = k.
                let (c_kl, b_kl) = if upper {
                    (sig_k.dot(xi), self.beta_xi4[b].dot(&xi_k))
                } else {
                    (Z, Z)
                };
                for (i, l) in (lo..hi).enumerate() {
                    if l >= k {
                        set(ix.q(k), ix.q(l), qq[i]);
                        set(ix.dq(l), ix.q(k), -after[i]);
                        let dd = if l > k { c_kl[i] + b_kl[i] } else { b_kl[i] };
                        set(ix.dq(k), ix.dq(l), dd);
                    } else {
                        set(ix.dq(l), ix.q(k), before[i]);
                        set(ix.u(l), ix.q(k), uq[i]);
                    }
                }
            }
        }
    }
}
