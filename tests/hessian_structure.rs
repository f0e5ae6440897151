//! The RK4 second-order adjoint with the models' declared structure (only the
//! curved variables of [`Dynamics::hessian_pattern`], the non-zeros of the
//! Jacobians) against the same adjoint on dense patterns, on random points, for
//! the beam setup, the scenario copies and the rigid arm; and the declared
//! curvature patterns against the contractions they describe.

#[path = "common/data.rs"]
mod data;
#[path = "common/unhinted.rs"]
mod unhinted;
use unhinted::Unhinted;

use beam_handling::integrator::Rk4;
use beam_handling::kinematics::Chain;
use beam_handling::model::{
    BeamAcceleration, BeamParams, Dynamics, Pendulum, RigidArm, ScenarioSetup, SensitivitySetup,
    SetupModel,
};
use nalgebra::DMatrix;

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
}

fn chain() -> Chain {
    Chain::from_urdf_file(data::panda_urdf(), "panda_link0", "beam").unwrap()
}

fn pendulum(acceleration: BeamAcceleration) -> Pendulum {
    Pendulum::new(BeamParams::estimated(), acceleration).unwrap()
}

/// A random point: joint angles around the paper's start pose, beam angles and
/// rates, fast joint velocities and accelerations, and random multipliers.
fn random_point(rng: &mut Rng, model: &impl Dynamics) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (nx, n) = (model.nx(), model.dof());
    let q0 = [-1.57, -0.52, 0.0, -2.09, 0.0, 1.57, 0.79];
    let mut x = rng.vec(nx, -2.0, 2.0);
    for j in 0..n {
        x[j] = q0[j % 7] + rng.uniform(-0.8, 0.8);
    }
    (x, rng.vec(model.nu(), -10.0, 10.0), rng.vec(nx, -3.0, 3.0))
}

/// The step Hessian with the model's structure equals the dense adjoint's
/// (to 1e-12 relative to the largest entry) on random points.
fn check_against_dense<M: Dynamics>(label: &str, model: &M, rk: Rk4, points: usize) {
    let mut rng = Rng(0x5eed_1234);
    let nz = model.nx() + model.nu();
    let dense = Unhinted(model);
    let mut ws = rk.hessian_workspace(model);
    let mut ws_dense = rk.hessian_workspace(&dense);
    // A declared double integrator is accepted (the block contraction is
    // what is compared), and the unhinted model takes the entry-wise path.
    assert_eq!(
        ws.contracts_by_blocks(),
        model.double_integrator().is_some(),
        "{label}: the declared double integrator was not accepted"
    );
    assert!(!ws_dense.contracts_by_blocks());
    for p in 0..points {
        let (x, u, lambda) = random_point(&mut rng, model);
        let (mut h, mut h_dense) = (DMatrix::zeros(nz, nz), DMatrix::zeros(nz, nz));
        assert!(rk.step_hessian(model, &mut ws, &x, &u, &lambda, &mut h));
        assert!(rk.step_hessian(&dense, &mut ws_dense, &x, &u, &lambda, &mut h_dense));
        let scale = h_dense.amax().max(1.0);
        let err = (&h - &h_dense).amax() / scale;
        assert!(
            err <= 1e-12,
            "{label}, point {p}: structured and dense step Hessians differ by {err:e} (relative)"
        );
        assert!(h.iter().all(|v| v.is_finite()));
        assert_eq!(h, h.transpose(), "{label}: not symmetric");
    }
}

#[test]
fn structured_step_hessian_equals_the_dense_adjoint_on_the_setup() {
    for acc in [BeamAcceleration::Classical, BeamAcceleration::Spatial] {
        let model = SetupModel::new(chain(), pendulum(acc)).unwrap();
        for rk in [Rk4::new(0.01, 2).unwrap(), Rk4::new(0.05, 1).unwrap()] {
            check_against_dense(&format!("setup {acc:?} M={}", rk.substeps), &model, rk, 20);
        }
    }
}

#[test]
fn structured_step_hessian_equals_the_dense_adjoint_on_scenarios() {
    let model = ScenarioSetup::new(
        chain(),
        pendulum(BeamAcceleration::Classical),
        &[-0.1, 0.0, 0.15],
    )
    .unwrap();
    check_against_dense("scenarios K=3", &model, Rk4::new(0.01, 2).unwrap(), 10);
}

#[test]
fn structured_step_hessian_equals_the_dense_adjoint_on_the_sensitivity_model() {
    for acc in [BeamAcceleration::Classical, BeamAcceleration::Spatial] {
        let model = SensitivitySetup::new(chain(), pendulum(acc)).unwrap();
        check_against_dense(
            &format!("sensitivity {acc:?}"),
            &model,
            Rk4::new(0.01, 2).unwrap(),
            10,
        );
    }
}

#[test]
fn affine_rigid_arm_has_a_zero_step_hessian() {
    let model = RigidArm { n: 7 };
    check_against_dense("rigid arm", &model, Rk4::new(0.01, 2).unwrap(), 5);
    let rk = Rk4::new(0.01, 2).unwrap();
    let mut ws = rk.hessian_workspace(&model);
    let mut h = DMatrix::from_element(21, 21, 0.5);
    let (x, u, lambda) = (vec![0.3; 14], vec![1.0; 7], vec![2.0; 14]);
    assert!(rk.step_hessian(&model, &mut ws, &x, &u, &lambda, &mut h));
    assert!(
        h.iter().all(|&v| v == 0.0),
        "an affine model's step Hessian is zero (and overwrites `out`)"
    );
}

/// Every entry of the contraction outside the declared pattern is zero.
fn check_pattern<M: Dynamics>(label: &str, model: &M) {
    let nz = model.nx() + model.nu();
    let mut declared = vec![false; nz * nz];
    for (i, j) in model.hessian_pattern() {
        declared[i * nz + j] = true;
    }
    let mut rng = Rng(99);
    let mut ws = model.new_workspace();
    let mut w = DMatrix::zeros(nz, nz);
    let mut seen = vec![false; nz * nz];
    for _ in 0..20 {
        let (x, u, weights) = random_point(&mut rng, model);
        assert!(model.hessian_contraction(&mut ws, &x, &u, &weights, &mut w));
        for i in 0..nz {
            for j in 0..nz {
                if w[(i, j)] != 0.0 {
                    assert!(
                        declared[i * nz + j],
                        "{label}: entry ({i}, {j}) = {} outside the declared pattern",
                        w[(i, j)]
                    );
                    seen[i * nz + j] = true;
                }
            }
        }
    }
    // The pattern excludes what is affine (θ̇ and the u–u block at least), and
    // most of what it declares is used.
    let (n_declared, n_seen) = (
        declared.iter().filter(|&&d| d).count(),
        seen.iter().filter(|&&s| s).count(),
    );
    assert!(n_declared < nz * nz, "{label}: the pattern is dense");
    assert!(
        2 * n_seen > n_declared,
        "{label}: {n_seen} of {n_declared} declared entries used"
    );
}

#[test]
fn declared_curvature_patterns_cover_the_contractions() {
    for acc in [BeamAcceleration::Classical, BeamAcceleration::Spatial] {
        let model = SetupModel::new(chain(), pendulum(acc)).unwrap();
        check_pattern(&format!("setup {acc:?}"), &model);
    }
    let scenarios =
        ScenarioSetup::new(chain(), pendulum(BeamAcceleration::Spatial), &[-0.2, 0.1]).unwrap();
    check_pattern("scenarios K=2", &scenarios);
}

#[test]
fn taped_forward_pass_gives_the_same_step_hessian() {
    let model = SetupModel::new(chain(), pendulum(BeamAcceleration::Classical)).unwrap();
    let rk = Rk4::new(0.01, 2).unwrap();
    let (nx, nu) = (model.nx(), model.nu());
    let nz = nx + nu;
    let mut ws = rk.workspace(&model);
    let mut hws = rk.hessian_workspace(&model);
    let mut tape = hws.new_tape();
    let mut rng = Rng(7);
    for _ in 0..5 {
        let (x, u, lambda) = random_point(&mut rng, &model);
        let (mut next, mut a, mut b) = (
            vec![0.0; nx],
            DMatrix::zeros(nx, nx),
            DMatrix::zeros(nx, nu),
        );
        rk.step_with_sensitivities_taped(
            &model, &mut ws, &x, &u, &mut next, &mut a, &mut b, &mut tape,
        );
        let (mut h_tape, mut h) = (DMatrix::zeros(nz, nz), DMatrix::zeros(nz, nz));
        assert!(rk.tape_hessian(&model, &mut hws, &tape, &lambda, &mut h_tape));
        assert!(rk.step_hessian(&model, &mut hws, &x, &u, &lambda, &mut h));
        assert_eq!(h_tape, h);
        // The taped step is the plain step with sensitivities.
        let (mut next2, mut a2, mut b2) = (
            vec![0.0; nx],
            DMatrix::zeros(nx, nx),
            DMatrix::zeros(nx, nu),
        );
        rk.step_with_sensitivities(&model, &mut ws, &x, &u, &mut next2, &mut a2, &mut b2);
        assert_eq!((next, a, b), (next2, a2, b2));
    }
}

#[test]
fn sensitivities_on_the_declared_structure_equal_the_dense_propagation() {
    let model = SetupModel::new(chain(), pendulum(BeamAcceleration::Spatial)).unwrap();
    let dense = Unhinted(&model);
    let (nx, nu) = (model.nx(), model.nu());
    let mut rng = Rng(11);
    for rk in [Rk4::new(0.01, 2).unwrap(), Rk4::new(0.02, 3).unwrap()] {
        let (mut ws, mut ws_dense) = (rk.workspace(&model), rk.workspace(&dense));
        for _ in 0..5 {
            let (x, u, _) = random_point(&mut rng, &model);
            let mut out = (
                vec![0.0; nx],
                DMatrix::zeros(nx, nx),
                DMatrix::zeros(nx, nu),
            );
            let mut out_dense = out.clone();
            rk.step_with_sensitivities(&model, &mut ws, &x, &u, &mut out.0, &mut out.1, &mut out.2);
            let (a, b, c) = &mut out_dense;
            rk.step_with_sensitivities(&dense, &mut ws_dense, &x, &u, a, b, c);
            assert_eq!(out, out_dense, "structured and dense sensitivities differ");
        }
    }
}
