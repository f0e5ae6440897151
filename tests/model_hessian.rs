//! Exact second derivatives of the setup model (∇²θ̈, eq. 6) for the OCP's exact
//! Hessian: the screw rewrite of θ̈ against eq. (6) written out literally, and
//! the Hessian against central finite differences, on synthetic chains (revolute
//! and prismatic joints) and on the Panda URDFs through `SetupModel`.

use approx::assert_abs_diff_eq;
use beam_handling::kinematics::{Chain, FrameKinematics};
use beam_handling::model::{
    BeamAcceleration, BeamParams, Dynamics, GRAVITY, ModelError, Pendulum, PendulumHessian,
    PendulumPoint, SetupModel,
};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::{Path, PathBuf};

#[path = "common/data.rs"]
mod data;

// Counts allocations per thread so that tests running in parallel do not interfere.
struct Counting;
thread_local! { static ALLOCS: Cell<usize> = const { Cell::new(0) }; }
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;
use nalgebra::{DMatrix, Isometry3, Matrix3, Matrix6xX, Translation3, UnitQuaternion, Vector3};

/// Small deterministic generator (xorshift64*), uniform in [lo, hi).
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        lo + (hi - lo) * (r as f64 / (1u64 << 53) as f64)
    }
    fn vec(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }
    fn unit(&mut self) -> Vector3<f64> {
        Vector3::new(
            self.uniform(-1.0, 1.0),
            self.uniform(-1.0, 1.0),
            self.uniform(-1.0, 1.0),
        )
        .normalize()
    }
}

const ACCELERATIONS: [BeamAcceleration; 2] =
    [BeamAcceleration::Classical, BeamAcceleration::Spatial];

fn pendulum(acceleration: BeamAcceleration) -> Pendulum {
    Pendulum {
        params: BeamParams::estimated(),
        acceleration,
    }
}

// ---------------------------------------------------------------------------
// A synthetic serial chain, independent of the crate's kinematics.

struct Joint {
    placement: Isometry3<f64>,
    axis: Vector3<f64>,
    prismatic: bool,
}

struct TestChain {
    joints: Vec<Joint>,
    tip: Isometry3<f64>,
}

impl TestChain {
    fn random(rng: &mut Rng, n: usize, prismatic: &[usize]) -> Self {
        let joints = (0..n)
            .map(|i| Joint {
                placement: Isometry3::from_parts(
                    Translation3::new(
                        rng.uniform(-0.3, 0.3),
                        rng.uniform(-0.3, 0.3),
                        rng.uniform(0.0, 0.3),
                    ),
                    UnitQuaternion::from_scaled_axis(rng.unit() * rng.uniform(0.0, 3.0)),
                ),
                axis: rng.unit(),
                prismatic: prismatic.contains(&i),
            })
            .collect();
        let tip = Isometry3::from_parts(
            Translation3::new(0.05, -0.02, 0.1),
            UnitQuaternion::from_scaled_axis(rng.unit()),
        );
        Self { joints, tip }
    }

    /// Position, rotation and LOCAL_WORLD_ALIGNED Jacobian (linear rows first) of the tip.
    fn forward(&self, q: &[f64]) -> (Vector3<f64>, Matrix3<f64>, Matrix6xX<f64>) {
        let n = self.joints.len();
        let mut t = Isometry3::identity();
        let mut axes = Vec::with_capacity(n);
        for (j, qj) in self.joints.iter().zip(q) {
            t *= j.placement;
            let a = t.rotation * j.axis;
            axes.push((a, t.translation.vector));
            t *= if j.prismatic {
                Isometry3::translation(j.axis.x * qj, j.axis.y * qj, j.axis.z * qj)
            } else {
                Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_scaled_axis(j.axis * *qj),
                )
            };
        }
        t *= self.tip;
        let p = t.translation.vector;
        let mut jac = Matrix6xX::zeros(n);
        for (i, ((a, o), j)) in axes.iter().zip(&self.joints).enumerate() {
            let (v, w) = if j.prismatic {
                (*a, Vector3::zeros())
            } else {
                (a.cross(&(p - o)), *a)
            };
            jac.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            jac.fixed_view_mut::<3, 1>(3, i).copy_from(&w);
        }
        (p, t.rotation.to_rotation_matrix().into_inner(), jac)
    }
}

/// θ̈ of eq. (6) written out literally with matrices, from ω, ω̇ and the driving
/// acceleration a.
fn eq6(
    pend: &Pendulum,
    r: &Matrix3<f64>,
    theta: f64,
    theta_dot: f64,
    a: &Vector3<f64>,
    w: &Vector3<f64>,
    wd: &Vector3<f64>,
) -> f64 {
    let BeamParams {
        omega_n,
        zeta,
        length,
    } = pend.params;
    let (s, c) = theta.sin_cos();
    let rz = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    let drz = Matrix3::new(-s, -c, 0.0, c, -s, 0.0, 0.0, 0.0, 0.0);
    let i = Vector3::x();
    let row = (r * drz * i).transpose();
    let skew = |v: &Vector3<f64>| v.cross_matrix();
    -2.0 * zeta * omega_n * theta_dot - omega_n * omega_n * theta
        + (row * (GRAVITY - a))[0] / length
        - (row * skew(wd) * r * rz * i)[0]
        + (row * skew(w).transpose() * skew(w) * r * rz * i)[0]
}

/// z = (q, θ, q̇, θ̇, u) split for a chain of n joints.
fn split(z: &[f64], n: usize) -> (&[f64], f64, &[f64], f64, &[f64]) {
    (
        &z[..n],
        z[n],
        &z[n + 1..2 * n + 1],
        z[2 * n + 1],
        &z[2 * n + 2..],
    )
}

fn screw_theta_ddot(
    chain: &TestChain,
    pend: &Pendulum,
    ws: &mut PendulumHessian,
    z: &[f64],
) -> f64 {
    let n = chain.joints.len();
    let (q, theta, dq, theta_dot, u) = split(z, n);
    let (_, r, jac) = chain.forward(q);
    let point = PendulumPoint {
        jacobian: &jac,
        rotation: &r,
        theta,
        theta_dot,
        dq,
        ddq: u,
    };
    ws.theta_ddot(pend, &point).unwrap()
}

fn random_z(rng: &mut Rng, n: usize) -> Vec<f64> {
    let mut z = rng.vec(3 * n + 2, -1.5, 1.5);
    z[n] = rng.uniform(-0.5, 0.5);
    z
}

/// ∇² of `f` by central differences with one Richardson step (error O(h⁴)).
fn fd_hessian(f: &mut dyn FnMut(&[f64]) -> f64, z: &[f64], h: f64) -> DMatrix<f64> {
    let nz = z.len();
    let mut second = |i: usize, j: usize, h: f64| {
        let mut zz = z.to_vec();
        let mut at = |di: f64, dj: f64| {
            zz.copy_from_slice(z);
            zz[i] += di;
            zz[j] += dj;
            f(&zz)
        };
        (at(h, h) - at(h, -h) - at(-h, h) + at(-h, -h)) / (4.0 * h * h)
    };
    let mut hes = DMatrix::zeros(nz, nz);
    for i in 0..nz {
        for j in i..nz {
            let v = (4.0 * second(i, j, h / 2.0) - second(i, j, h)) / 3.0;
            hes[(i, j)] = v;
            hes[(j, i)] = v;
        }
    }
    hes
}

/// Max |a − b| / max(1, max |b|).
fn rel_err(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let scale = b.amax().max(1.0);
    (a - b).amax() / scale
}

#[test]
fn screw_form_equals_eq6_on_synthetic_chains() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for (n, prismatic) in [(7, vec![]), (5, vec![1, 3]), (1, vec![]), (3, vec![0])] {
        let chain = TestChain::random(&mut rng, n, &prismatic);
        let mut ws = PendulumHessian::new(n);
        for acc in ACCELERATIONS {
            let pend = pendulum(acc);
            for _ in 0..5 {
                let z = random_z(&mut rng, n);
                let (q, theta, dq, theta_dot, u) = split(&z, n);
                // ṗ, ω, p̈, ω̇ by differentiating along q(t) = q + q̇t + ut²/2 in time.
                let h = 1e-4;
                let at = |t: f64| -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
                    let qt: Vec<f64> = (0..n)
                        .map(|i| q[i] + dq[i] * t + 0.5 * u[i] * t * t)
                        .collect();
                    let dqt: Vec<f64> = (0..n).map(|i| dq[i] + u[i] * t).collect();
                    let (p, _, jac) = chain.forward(&qt);
                    let tw = &jac * nalgebra::DVector::from_column_slice(&dqt);
                    (
                        p,
                        tw.fixed_rows::<3>(0).into_owned(),
                        tw.fixed_rows::<3>(3).into_owned(),
                    )
                };
                let ((p0, v0, w0), (pp, vp, wp), (pm, vm, wm)) = (at(0.0), at(h), at(-h));
                assert_abs_diff_eq!((pp - pm) / (2.0 * h), v0, epsilon = 1e-6);
                let pdd = (vp - vm) / (2.0 * h);
                assert_abs_diff_eq!((pp - 2.0 * p0 + pm) / (h * h), pdd, epsilon = 1e-4);
                let wd = (wp - wm) / (2.0 * h);
                let a = match acc {
                    BeamAcceleration::Classical => pdd,
                    BeamAcceleration::Spatial => pdd - w0.cross(&v0),
                };
                let (_, r, _) = chain.forward(q);
                let want = eq6(&pend, &r, theta, theta_dot, &a, &w0, &wd);
                let got = screw_theta_ddot(&chain, &pend, &mut ws, &z);
                assert_abs_diff_eq!(got, want, epsilon = 1e-6 * want.abs().max(1.0));
            }
        }
    }
}

#[test]
fn hessian_matches_finite_differences_on_synthetic_chains() {
    let mut rng = Rng(0x1234_5678_9abc_def1);
    let mut worst: f64 = 0.0;
    for (n, prismatic) in [(7, vec![]), (5, vec![0, 3]), (2, vec![1])] {
        let chain = TestChain::random(&mut rng, n, &prismatic);
        let mut ws = PendulumHessian::new(n);
        let nz = 3 * n + 2;
        let mut hes = DMatrix::zeros(nz, nz);
        for acc in ACCELERATIONS {
            let pend = pendulum(acc);
            for _ in 0..3 {
                let z = random_z(&mut rng, n);
                let (q, theta, dq, theta_dot, u) = split(&z, n);
                let (_, r, jac) = chain.forward(q);
                let point = PendulumPoint {
                    jacobian: &jac,
                    rotation: &r,
                    theta,
                    theta_dot,
                    dq,
                    ddq: u,
                };
                hes.fill(f64::NAN); // every entry must be overwritten
                ws.hessian(&pend, &point, 1.0, &mut hes).unwrap();
                let pattern = PendulumHessian::pattern(n);
                for i in 0..nz {
                    for j in 0..nz {
                        let v = hes[(i, j)];
                        assert!(v.is_finite(), "n = {n}: entry ({i}, {j}) not written");
                        if !pattern.contains(&(i, j)) {
                            assert_eq!(v, 0.0, "n = {n}: ({i}, {j}) outside the pattern");
                        }
                    }
                }
                let mut ws_fd = PendulumHessian::new(n);
                let fd = fd_hessian(
                    &mut |z| screw_theta_ddot(&chain, &pend, &mut ws_fd, z),
                    &z,
                    2e-3,
                );
                let err = rel_err(&hes, &fd);
                worst = worst.max(err);
                assert!(
                    err < 1e-6,
                    "n = {n}, {acc:?}: relative error {err:e}\nanalytic {hes:.4}\nfd {fd:.4}"
                );
            }
        }
    }
    println!("synthetic chains: worst relative FD error {worst:e}");
}

// ---------------------------------------------------------------------------
// The setup model on the Panda URDFs.

/// (label, URDF path, beam frame).
fn robots() -> [(&'static str, PathBuf, &'static str); 2] {
    [
        ("panda_beam.urdf", data::panda_urdf(), "beam"),
        ("authors' URDF", data::authors_urdf(), "pendulum_rod"),
    ]
}

fn chain(path: &Path, frame: &str) -> Chain {
    Chain::from_urdf_file(path, "panda_link0", frame)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn models() -> Vec<(String, SetupModel)> {
    let mut out = Vec::new();
    for (label, path, frame) in robots() {
        for acc in ACCELERATIONS {
            let model = SetupModel::new(chain(&path, frame), pendulum(acc)).unwrap();
            out.push((format!("{label} / {frame} / {acc:?}"), model));
        }
    }
    out
}

/// A state and input around the paper's start pose, with fast joint motion.
fn random_xu(rng: &mut Rng, n: usize) -> (Vec<f64>, Vec<f64>) {
    use std::f64::consts::PI;
    let q0 = [
        -PI / 2.0,
        -PI / 6.0,
        0.0,
        -2.0 * PI / 3.0,
        0.0,
        PI / 2.0,
        PI / 4.0,
    ];
    let mut x: Vec<f64> = q0.iter().map(|q| q + rng.uniform(-0.8, 0.8)).collect();
    x.push(rng.uniform(-0.3, 0.3));
    x.extend(rng.vec(n, -2.0, 2.0));
    x.push(rng.uniform(-3.0, 3.0));
    (x, rng.vec(n, -10.0, 10.0))
}

#[test]
fn screw_form_equals_the_setup_models_theta_ddot() {
    let mut rng = Rng(77);
    for (label, model) in models() {
        let n = model.dof();
        let mut ws = model.new_workspace();
        let mut hs = PendulumHessian::new(n);
        let mut kin = FrameKinematics::new(n);
        let mut xdot = vec![0.0; model.nx()];
        for _ in 0..10 {
            let (x, u) = random_xu(&mut rng, n);
            model.eval(&mut ws, &x, &u, &mut xdot);
            model.chain.pose_jacobian(&x[..n], &mut kin).unwrap();
            let point = PendulumPoint {
                jacobian: &kin.jacobian,
                rotation: &kin.rotation,
                theta: x[n],
                theta_dot: x[2 * n + 1],
                dq: &x[n + 1..2 * n + 1],
                ddq: &u,
            };
            let got = hs.theta_ddot(&model.pendulum, &point).unwrap();
            let want = xdot[2 * n + 1];
            assert_abs_diff_eq!(got, want, epsilon = 1e-10 * want.abs().max(1.0));
            assert!(
                want.abs() > 1.0,
                "{label}: test point too tame (θ̈ = {want})"
            );
        }
    }
}

/// Σ_c w_c ∇f_c(z) from the model's analytic Jacobians, z = (x, u).
fn weighted_gradient(
    model: &SetupModel,
    ws: &mut <SetupModel as Dynamics>::Workspace,
    z: &[f64],
    w: &[f64],
) -> Vec<f64> {
    let (nx, nu) = (model.nx(), model.nu());
    let (mut xdot, mut a, mut b) = (
        vec![0.0; nx],
        DMatrix::zeros(nx, nx),
        DMatrix::zeros(nx, nu),
    );
    model.eval_with_jacobians(ws, &z[..nx], &z[nx..], &mut xdot, &mut a, &mut b);
    (0..nx + nu)
        .map(|j| {
            (0..nx)
                .map(|r| w[r] * if j < nx { a[(r, j)] } else { b[(r, j - nx)] })
                .sum()
        })
        .collect()
}

#[test]
fn contraction_matches_finite_differences_of_the_model_jacobians() {
    let mut rng = Rng(2024);
    let mut report = Vec::new();
    for (label, model) in models() {
        let (n, nx, nu) = (model.dof(), model.nx(), model.nu());
        let nz = nx + nu;
        let mut ws = model.new_workspace();
        let mut hes = DMatrix::from_element(nz, nz, f64::NAN);
        let mut worst: f64 = 0.0;
        for _ in 0..4 {
            let (x, u) = random_xu(&mut rng, n);
            let weights = rng.vec(nx, -2.0, 2.0);
            hes.fill(f64::NAN); // every entry must be overwritten
            assert!(model.hessian_contraction(&mut ws, &x, &u, &weights, &mut hes));
            let z: Vec<f64> = x.iter().chain(&u).copied().collect();
            // Central differences of the analytic gradient, one Richardson step.
            let mut fd = DMatrix::zeros(nz, nz);
            let mut zz = z.clone();
            for j in 0..nz {
                let mut diff = |h: f64| {
                    zz[j] = z[j] + h;
                    let gp = weighted_gradient(&model, &mut ws, &zz, &weights);
                    zz[j] = z[j] - h;
                    let gm = weighted_gradient(&model, &mut ws, &zz, &weights);
                    zz[j] = z[j];
                    gp.iter()
                        .zip(&gm)
                        .map(|(p, m)| (p - m) / (2.0 * h))
                        .collect::<Vec<f64>>()
                };
                let (d1, d2) = (diff(1e-4), diff(5e-5));
                for i in 0..nz {
                    fd[(i, j)] = (4.0 * d2[i] - d1[i]) / 3.0;
                }
            }
            let err = rel_err(&hes, &fd);
            worst = worst.max(err);
            assert!(
                err <= 1e-6,
                "{label}: relative error {err:e}\nanalytic {hes:.5}\nfd {fd:.5}"
            );
            // Exactly symmetric; zero u–u block and θ̇ row/column.
            assert_eq!(hes, hes.transpose(), "{label}: not symmetric");
            assert!(
                hes.view((nx, nx), (nu, nu)).iter().all(|v| *v == 0.0),
                "{label}: u–u block"
            );
            assert!(
                hes.row(2 * n + 1).iter().all(|v| *v == 0.0),
                "{label}: θ̇ row"
            );
            // Only the θ̈ weight matters.
            let mut hes2 = DMatrix::zeros(nz, nz);
            let mut w2 = vec![0.0; nx];
            w2[2 * n + 1] = weights[2 * n + 1];
            assert!(model.hessian_contraction(&mut ws, &x, &u, &w2, &mut hes2));
            assert_eq!(
                hes, hes2,
                "{label}: depends on the weights of the linear rows"
            );
        }
        report.push(format!("{label}: worst relative FD error {worst:.2e}"));
    }
    println!("{}", report.join("\n"));
}

#[test]
fn contraction_from_a_saved_point_equals_the_direct_one() {
    let mut rng = Rng(77);
    for (label, model) in models() {
        let (n, nx, nu) = (model.dof(), model.nx(), model.nu());
        let nz = nx + nu;
        assert_eq!(model.saved_point_len(), 6 * n + 9, "{label}");
        let mut ws = model.new_workspace();
        let (mut xdot, mut fx, mut fu) = (
            vec![0.0; nx],
            DMatrix::zeros(nx, nx),
            DMatrix::zeros(nx, nu),
        );
        let mut saved = vec![0.0; model.saved_point_len()];
        let (mut direct, mut from_saved) = (DMatrix::zeros(nz, nz), DMatrix::zeros(nz, nz));
        for _ in 0..4 {
            let (x, u) = random_xu(&mut rng, n);
            let weights = rng.vec(nx, -2.0, 2.0);
            model.eval_with_jacobians(&mut ws, &x, &u, &mut xdot, &mut fx, &mut fu);
            model.save_point(&ws, &mut saved);
            // Another point in between: the saved data alone carries (x, u)'s pose.
            let (x2, u2) = random_xu(&mut rng, n);
            model.eval_with_jacobians(&mut ws, &x2, &u2, &mut xdot, &mut fx, &mut fu);
            assert!(model.hessian_contraction(&mut ws, &x, &u, &weights, &mut direct));
            model.eval_with_jacobians(&mut ws, &x2, &u2, &mut xdot, &mut fx, &mut fu);
            from_saved.fill(f64::NAN);
            assert!(model.hessian_contraction_saved(
                &mut ws,
                &saved,
                &x,
                &u,
                &weights,
                &mut from_saved
            ));
            assert_eq!(direct, from_saved, "{label}: saved point differs");
            // A non-finite configuration gives NaN, as the direct contraction.
            let mut bad = x.clone();
            bad[1] = f64::INFINITY;
            assert!(model.hessian_contraction_saved(
                &mut ws,
                &saved,
                &bad,
                &u,
                &weights,
                &mut from_saved
            ));
            assert!(
                from_saved.iter().all(|v| v.is_nan()),
                "{label}: non-finite q"
            );
        }
    }
}

#[test]
fn contraction_allocates_nothing() {
    let (_, model) = models().swap_remove(0);
    let n = model.dof();
    let mut ws = model.new_workspace();
    let mut rng = Rng(5);
    let (x, u) = random_xu(&mut rng, n);
    let w = vec![1.0; model.nx()];
    let mut hes = DMatrix::zeros(3 * n + 2, 3 * n + 2);
    model.hessian_contraction(&mut ws, &x, &u, &w, &mut hes);
    let before = allocations();
    for _ in 0..10 {
        model.hessian_contraction(&mut ws, &x, &u, &w, &mut hes);
    }
    assert_eq!(allocations(), before, "hessian_contraction allocated");
}

fn allocations() -> usize {
    ALLOCS.with(|c| c.get())
}

#[test]
fn bad_inputs_give_errors_or_nan_not_panics() {
    let (_, model) = models().swap_remove(0);
    let n = model.dof();
    let nz = 3 * n + 2;
    let mut ws = model.new_workspace();
    let mut rng = Rng(9);
    let (mut x, u) = random_xu(&mut rng, n);
    x[2] = f64::NAN;
    let mut hes = DMatrix::zeros(nz, nz);
    assert!(model.hessian_contraction(&mut ws, &x, &u, &vec![1.0; model.nx()], &mut hes));
    assert!(
        hes.iter().all(|v| v.is_nan()),
        "a NaN configuration must give a NaN Hessian"
    );

    let mut hs = PendulumHessian::new(n);
    let (jac, r) = (nalgebra::Matrix6xX::zeros(n), Matrix3::identity());
    let dq = vec![0.0; n];
    let short = vec![0.0; n - 1];
    let pend = pendulum(BeamAcceleration::Classical);
    let point = |ddq| PendulumPoint {
        jacobian: &jac,
        rotation: &r,
        theta: 0.0,
        theta_dot: 0.0,
        dq: &dq,
        ddq,
    };
    let err = hs
        .hessian(&pend, &point(&short), 1.0, &mut hes)
        .unwrap_err();
    assert!(
        matches!(err, ModelError::WrongLength { expected, got, .. } if expected == n && got == n - 1),
        "{err}"
    );
    let mut small = DMatrix::zeros(nz - 1, nz - 1);
    assert!(matches!(
        hs.hessian(&pend, &point(&dq), 1.0, &mut small),
        Err(ModelError::WrongLength { .. })
    ));
    assert!(hs.theta_ddot(&pend, &point(&short)).is_err());
    let jac_wrong = nalgebra::Matrix6xX::zeros(n + 1);
    let p2 = PendulumPoint {
        jacobian: &jac_wrong,
        rotation: &r,
        theta: 0.0,
        theta_dot: 0.0,
        dq: &dq,
        ddq: &dq,
    };
    assert!(hs.hessian(&pend, &p2, 1.0, &mut hes).is_err());
}
