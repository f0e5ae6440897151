//! The setup model (eq. 10) and the lagged plant on the Panda + beam URDF:
//! wiring against Pinocchio's reference kinematics, Jacobians vs central FD,
//! sparsity pattern, RK4 sensitivities, no allocation.

use super::common::{Rng, setup_model, start_pose};
use crate::data;
use approx::assert_relative_eq;
use beam_handling::integrator::Rk4;
use beam_handling::kinematics::Chain;
use beam_handling::model::{
    BeamAcceleration, BeamParams, BeamPlant, Dynamics, FrameMotion, LaggedSetup, ModelError,
    Pendulum, SetupModel,
};
use nalgebra::{DMatrix, Matrix3, Vector3};

const VARIANTS: [BeamAcceleration; 2] = [BeamAcceleration::Classical, BeamAcceleration::Spatial];

fn vec3(v: &serde_json::Value, offset: usize) -> Vector3<f64> {
    Vector3::from_fn(|i, _| v[offset + i].as_f64().unwrap())
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn theta_ddot_uses_the_reference_frame_motion() {
    // θ̈ of the setup model = eq. (6) fed with Pinocchio's frame data, for both variants.
    let path = data::pinocchio_kinematics();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut rng = Rng::new(3);
    for variant in VARIANTS {
        let model = setup_model(BeamParams::estimated(), variant);
        let mut ws = model.new_workspace();
        let mut xdot = vec![0.0; 16];
        for case in json["cases"].as_array().unwrap() {
            let (q, dq, ddq) = (
                floats(&case["q"]),
                floats(&case["dq"]),
                floats(&case["ddq"]),
            );
            let (theta, theta_dot) = (rng.uniform(-0.3, 0.3), rng.uniform(-3.0, 3.0));
            let mut x = q.clone();
            x.push(theta);
            x.extend_from_slice(&dq);
            x.push(theta_dot);
            model.eval(&mut ws, &x, &ddq, &mut xdot);
            let f = &case["frames"]["pendulum_rod"];
            let rows = f["rotation"].as_array().unwrap();
            let acc = match variant {
                BeamAcceleration::Classical => &f["acceleration_classical"],
                BeamAcceleration::Spatial => &f["acceleration_spatial"],
            };
            let motion = FrameMotion {
                rotation: Matrix3::from_fn(|i, j| rows[i][j].as_f64().unwrap()),
                linear_acceleration: vec3(acc, 0),
                angular_velocity: vec3(&f["velocity"], 3),
                angular_acceleration: vec3(acc, 3),
            };
            let expected = model.pendulum.theta_ddot(theta, theta_dot, &motion);
            assert_relative_eq!(xdot[15], expected, epsilon = 1e-9, max_relative = 1e-11);
            assert_eq!(&xdot[..7], &dq[..]);
            assert_eq!(xdot[7], theta_dot);
            assert_eq!(&xdot[8..15], &ddq[..]);
        }
    }
}

fn random_state(rng: &mut Rng, nx_extra: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x: Vec<f64> = (0..7).map(|_| rng.uniform(-2.0, 2.0)).collect();
    x.push(rng.uniform(-0.3, 0.3));
    x.extend((0..7).map(|_| rng.uniform(-2.0, 2.0)));
    x.push(rng.uniform(-3.0, 3.0));
    x.extend((0..nx_extra).map(|_| rng.uniform(-2.0, 2.0)));
    let u = (0..7).map(|_| rng.uniform(-15.0, 15.0)).collect();
    (x, u)
}

/// Central-FD check of ∂f/∂x, ∂f/∂u at (x, u); returns the max relative error.
fn check_jacobians<D: Dynamics>(model: &D, x: &[f64], u: &[f64]) -> f64 {
    let (nx, nu) = (model.nx(), model.nu());
    let mut ws = model.new_workspace();
    let (mut f0, mut f1) = (vec![0.0; nx], vec![0.0; nx]);
    let mut a = DMatrix::from_element(nx, nx, f64::NAN);
    let mut b = DMatrix::from_element(nx, nu, f64::NAN);
    model.eval_with_jacobians(&mut ws, x, u, &mut f0, &mut a, &mut b);
    model.eval(&mut ws, x, u, &mut f1);
    assert_eq!(f0, f1, "eval and eval_with_jacobians disagree");
    // Structural zeros outside the declared pattern.
    let pattern = model.jacobian_pattern();
    let mut ma = a.clone();
    let mut mb = b.clone();
    pattern.dfdx.iter().for_each(|&(r, c)| ma[(r, c)] = 0.0);
    pattern.dfdu.iter().for_each(|&(r, c)| mb[(r, c)] = 0.0);
    assert!(
        ma.iter().chain(mb.iter()).all(|v| *v == 0.0),
        "non-zero outside the pattern"
    );
    // The pattern-only variant writes the same values on the pattern (off
    // it, the default writes zeros and the setup model nothing).
    let (mut pa, mut pb) = (
        DMatrix::from_element(nx, nx, f64::NAN),
        DMatrix::from_element(nx, nu, f64::NAN),
    );
    let mut f2 = vec![0.0; nx];
    model.eval_with_pattern_jacobians(&mut ws, x, u, &mut f2, &mut pa, &mut pb);
    assert_eq!(f0, f2, "eval_with_pattern_jacobians: ẋ differs");
    let on = |m: &DMatrix<f64>, entries: &[(usize, usize)]| {
        let mut keep = DMatrix::from_element(m.nrows(), m.ncols(), f64::NAN);
        entries.iter().for_each(|&(r, c)| keep[(r, c)] = m[(r, c)]);
        keep
    };
    for (full, part, entries) in [(&a, &pa, &pattern.dfdx), (&b, &pb, &pattern.dfdu)] {
        let (want, got) = (on(full, entries), on(part, entries));
        assert!(
            want.iter()
                .zip(got.iter())
                .all(|(w, g)| w == g || (w.is_nan() && g.is_nan())),
            "eval_with_pattern_jacobians differs on the pattern"
        );
    }
    let eps = 1e-6;
    let (mut fp, mut fm) = (vec![0.0; nx], vec![0.0; nx]);
    let mut worst: f64 = 0.0;
    for j in 0..nx + nu {
        let (mut xp, mut up, mut xm, mut um) = (x.to_vec(), u.to_vec(), x.to_vec(), u.to_vec());
        if j < nx {
            xp[j] += eps;
            xm[j] -= eps;
        } else {
            up[j - nx] += eps;
            um[j - nx] -= eps;
        }
        model.eval(&mut ws, &xp, &up, &mut fp);
        model.eval(&mut ws, &xm, &um, &mut fm);
        for i in 0..nx {
            let fd = (fp[i] - fm[i]) / (2.0 * eps);
            let an = if j < nx { a[(i, j)] } else { b[(i, j - nx)] };
            let err = (an - fd).abs() / (1.0 + an.abs());
            worst = worst.max(err);
            assert!(err < 1e-6, "entry ({i}, {j}): analytic {an}, FD {fd}");
        }
    }
    worst
}

#[test]
fn setup_jacobians_match_central_differences() {
    let mut rng = Rng::new(4);
    for variant in VARIANTS {
        let model = setup_model(BeamParams::estimated(), variant);
        let mut worst: f64 = 0.0;
        for _ in 0..10 {
            let (x, u) = random_state(&mut rng, 0);
            worst = worst.max(check_jacobians(&model, &x, &u));
        }
        println!("setup {variant:?}: ∂f max relative FD error {worst:.2e}");
    }
}

fn lagged(variant: BeamAcceleration, tau: f64) -> LaggedSetup {
    let m = setup_model(BeamParams::estimated(), variant);
    LaggedSetup::new(m.chain, m.pendulum, tau).unwrap()
}

#[test]
fn lagged_jacobians_match_central_differences() {
    let mut rng = Rng::new(5);
    for variant in VARIANTS {
        let model = lagged(variant, 0.02);
        assert_eq!((model.nx(), model.nu(), model.theta_index()), (23, 7, 7));
        let mut worst: f64 = 0.0;
        for _ in 0..5 {
            let (x, u) = random_state(&mut rng, 7);
            worst = worst.max(check_jacobians(&model, &x, &u));
        }
        println!("lagged {variant:?}: ∂f max relative FD error {worst:.2e}");
    }
}

#[test]
fn rk4_sensitivities_of_the_setup_match_central_differences() {
    let mut rng = Rng::new(6);
    let rk = Rk4::new(0.01, 2).unwrap();
    for variant in VARIANTS {
        let model = setup_model(BeamParams::estimated(), variant);
        let mut ws = rk.workspace(&model);
        let (x, u) = random_state(&mut rng, 0);
        let mut next = vec![0.0; 16];
        let mut fx = DMatrix::zeros(16, 16);
        let mut fu = DMatrix::zeros(16, 7);
        rk.step_with_sensitivities(&model, &mut ws, &x, &u, &mut next, &mut fx, &mut fu);
        let eps = 1e-6;
        let (mut p, mut m) = (vec![0.0; 16], vec![0.0; 16]);
        let mut worst: f64 = 0.0;
        for j in 0..23 {
            let (mut xp, mut up, mut xm, mut um) = (x.clone(), u.clone(), x.clone(), u.clone());
            if j < 16 {
                xp[j] += eps;
                xm[j] -= eps;
            } else {
                up[j - 16] += eps;
                um[j - 16] -= eps;
            }
            rk.step(&model, &mut ws, &xp, &up, &mut p);
            rk.step(&model, &mut ws, &xm, &um, &mut m);
            for i in 0..16 {
                let fd = (p[i] - m[i]) / (2.0 * eps);
                let an = if j < 16 { fx[(i, j)] } else { fu[(i, j - 16)] };
                let err = (an - fd).abs() / (1.0 + an.abs());
                worst = worst.max(err);
                assert!(err < 1e-7, "{variant:?} ({i}, {j}): analytic {an}, FD {fd}");
            }
        }
        println!("RK4 setup {variant:?}: ∂F max relative FD error {worst:.2e}");
    }
}

#[test]
fn rk4_order_on_the_setup_model() {
    // x(T) under a constant input with h, h/2, h/4 against a fine reference.
    let model = setup_model(BeamParams::estimated(), BeamAcceleration::Classical);
    let mut x0 = model.rest_state(&start_pose(1)).unwrap();
    x0[15] = 0.5;
    let u = [2.0, -1.5, 3.0, 1.0, -4.0, 2.5, 5.0];
    let t = 0.2;
    let run = |steps: usize| {
        let rk = Rk4::new(t / steps as f64, 1).unwrap();
        let mut ws = rk.workspace(&model);
        let (mut x, mut next) = (x0.clone(), x0.clone());
        for _ in 0..steps {
            rk.step(&model, &mut ws, &x, &u, &mut next);
            std::mem::swap(&mut x, &mut next);
        }
        x
    };
    let reference = run(6400);
    let err = |steps| {
        let x = run(steps);
        x.iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let (e1, e2, e3) = (err(50), err(100), err(200));
    println!(
        "RK4 on setup: errors {e1:.3e} {e2:.3e} {e3:.3e}, ratios {:.3} {:.3}",
        e1 / e2,
        e2 / e3
    );
    assert!((14.5..17.5).contains(&(e1 / e2)), "ratio {}", e1 / e2);
    assert!((15.0..17.0).contains(&(e2 / e3)), "ratio {}", e2 / e3);
}

#[test]
fn evaluations_do_not_allocate() {
    let model = setup_model(BeamParams::estimated(), BeamAcceleration::Spatial);
    let lag = lagged(BeamAcceleration::Classical, 0.03);
    let rk = Rk4::new(0.01, 2).unwrap();
    let mut ws = rk.workspace(&model);
    let mut lws = rk.workspace(&lag);
    let mut rng = Rng::new(7);
    let (x, u) = random_state(&mut rng, 0);
    let (xl, _) = random_state(&mut rng, 7);
    let mut next = vec![0.0; 16];
    let mut lnext = vec![0.0; 23];
    let (mut fx, mut fu) = (DMatrix::zeros(16, 16), DMatrix::zeros(16, 7));
    let (mut lfx, mut lfu) = (DMatrix::zeros(23, 23), DMatrix::zeros(23, 7));
    let before = super::allocations();
    for _ in 0..5 {
        model.eval(&mut ws.model, &x, &u, &mut next);
        model.eval_with_jacobians(&mut ws.model, &x, &u, &mut next, &mut fx, &mut fu);
        rk.step(&model, &mut ws, &x, &u, &mut next);
        rk.step_with_sensitivities(&model, &mut ws, &x, &u, &mut next, &mut fx, &mut fu);
        rk.step(&lag, &mut lws, &xl, &u, &mut lnext);
        rk.step_with_sensitivities(&lag, &mut lws, &xl, &u, &mut lnext, &mut lfx, &mut lfu);
    }
    assert_eq!(super::allocations(), before, "model evaluation allocated");
}

#[test]
fn non_finite_state_gives_nan_not_panic() {
    let model = setup_model(BeamParams::estimated(), BeamAcceleration::Classical);
    let mut ws = model.new_workspace();
    let mut x = model.rest_state(&start_pose(1)).unwrap();
    x[2] = f64::NAN;
    let mut f = vec![0.0; 16];
    let (mut a, mut b) = (DMatrix::zeros(16, 16), DMatrix::zeros(16, 7));
    model.eval(&mut ws, &x, &[0.0; 7], &mut f);
    assert!(f[15].is_nan());
    model.eval_with_jacobians(&mut ws, &x, &[0.0; 7], &mut f, &mut a, &mut b);
    assert!(f[15].is_nan() && a[(15, 0)].is_nan());
}

#[test]
fn construction_and_equilibrium_validate_input() {
    let urdf = data::authors_urdf();
    let pend = Pendulum::new(BeamParams::estimated(), BeamAcceleration::Classical).unwrap();
    // A chain with only fixed joints has no dof.
    let fixed = Chain::from_urdf_file(&urdf, "panda_link8", "pendulum_rod").unwrap();
    assert_eq!(fixed.dof(), 0);
    assert!(matches!(
        SetupModel::new(fixed.clone(), pend),
        Err(ModelError::InvalidParameter { .. })
    ));
    assert!(LaggedSetup::new(fixed, pend, 0.01).is_err());
    let model = setup_model(BeamParams::estimated(), BeamAcceleration::Classical);
    for tau in [0.0, -0.1, f64::NAN] {
        assert!(LaggedSetup::new(model.chain.clone(), pend, tau).is_err());
    }
    let bad = Pendulum {
        params: BeamParams {
            omega_n: 0.0,
            zeta: 0.0,
            length: 1.0,
        },
        ..pend
    };
    assert!(SetupModel::new(model.chain.clone(), bad).is_err());
    assert!(matches!(
        model.equilibrium_at(&[0.0; 6]),
        Err(ModelError::WrongLength { .. })
    ));
    let mut q = start_pose(1);
    q[3] = f64::INFINITY;
    assert!(matches!(
        model.equilibrium_at(&q),
        Err(ModelError::NonFinite { index: 3, .. })
    ));
    // Setup ↔ lagged state mapping.
    let lag = LaggedSetup::new(model.chain.clone(), pend, 0.01).unwrap();
    let x: Vec<f64> = (0..16).map(f64::from).collect();
    let xl = lag.state_from_setup(&x).unwrap();
    assert_eq!(&xl[..16], &x[..]);
    assert_eq!(&xl[16..], &x[8..15]);
    assert!(lag.state_from_setup(&x[..15]).is_err());
    assert_eq!(model.theta_index(), 7);
    let rest = model.rest_state(&start_pose(2)).unwrap();
    assert_eq!(rest[7], model.equilibrium_at(&start_pose(2)).unwrap());
    assert_eq!(
        BeamPlant::equilibrium_at(&lag, &start_pose(2)).unwrap(),
        rest[7]
    );
}
