//! Helpers of the robust-planning test crates (`#[path = "common/robust.rs"]
//! mod robust;`): the Panda chain and the paper's beam, a deterministic
//! generator, random points of the K-beam layouts, one check of ẋ, the
//! Jacobians, their declared pattern and the Hessian contraction against
//! central differences, the residual of a plan on a beam at a scaled ω_n, and
//! the message of invalid robust settings.

// Each test crate uses only some of these.
#![allow(dead_code)]

use beam_handling::Error;
use beam_handling::execution::{Plant, SimulationOptions, execute};
use beam_handling::kinematics::Chain;
use beam_handling::model::{BeamAcceleration, BeamParams, Dynamics, Pendulum};
use beam_handling::ocp::{
    OcpError, OcpSettings, Optimum, PANDA_BEAM_URDF, Planner, RobustSettings,
};
use nalgebra::DMatrix;

/// Both accelerations that may drive the beam.
pub const VARIANTS: [BeamAcceleration; 2] =
    [BeamAcceleration::Classical, BeamAcceleration::Spatial];

/// The Panda from its base to the beam frame.
pub fn chain() -> Chain {
    Chain::from_urdf_str(PANDA_BEAM_URDF, "panda_link0", "beam").unwrap()
}

/// The paper's estimated beam driven by `variant`.
pub fn pendulum(variant: BeamAcceleration) -> Pendulum {
    Pendulum::new(BeamParams::estimated(), variant).unwrap()
}

/// The message of the error a planner with robust settings `robust` is
/// refused with (panics if it is accepted).
pub fn invalid(robust: RobustSettings) -> String {
    let settings = OcpSettings::default().with_robust(Some(robust));
    match Planner::panda(settings) {
        Err(Error::Ocp(OcpError::InvalidSettings(msg))) => msg,
        other => panic!("expected InvalidSettings, got {:?}", other.map(|_| ())),
    }
}

/// Residual V (rad·s) of an optimum on the beam with ω_n × `factor`.
pub fn residual(planner: &Planner, optimum: &Optimum, factor: f64) -> f64 {
    let mut beam = planner.settings().beam;
    beam.omega_n *= factor;
    let plant = Plant::Setup(planner.with_beam(beam).unwrap().setup_model().unwrap());
    execute(
        optimum,
        &plant,
        &planner.settings().limits,
        &SimulationOptions::default(),
    )
    .unwrap()
    .residual
    .integral_abs
}

/// Small deterministic generator (xorshift64*), uniform in [lo, hi).
pub struct Rng(pub u64);

impl Rng {
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        lo + (hi - lo) * (r as f64 / (1u64 << 53) as f64)
    }
    pub fn vec(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }
}

/// A random state [q, θ_1..θ_K, q̇, θ̇_1..θ̇_K] and input of a model with `n`
/// joints and `k` beam rows.
pub fn random_point(rng: &mut Rng, n: usize, k: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = rng.vec(n, -2.0, 2.0);
    x.extend(rng.vec(k, -0.3, 0.3));
    x.extend(rng.vec(n, -2.0, 2.0));
    x.extend(rng.vec(k, -3.0, 3.0));
    (x, rng.vec(n, -15.0, 15.0))
}

/// (ẋ, ∂f/∂x, ∂f/∂u) of a model.
pub fn jacobians<D: Dynamics>(
    m: &D,
    ws: &mut D::Workspace,
    x: &[f64],
    u: &[f64],
) -> (Vec<f64>, DMatrix<f64>, DMatrix<f64>) {
    let (nx, nu) = (m.nx(), m.nu());
    let mut f = vec![0.0; nx];
    let mut a = DMatrix::from_element(nx, nx, f64::NAN);
    let mut b = DMatrix::from_element(nx, nu, f64::NAN);
    m.eval_with_jacobians(ws, x, u, &mut f, &mut a, &mut b);
    (f, a, b)
}

/// (x, u) with entry `j` of z = (x, u) moved by `s`.
pub fn shifted(x: &[f64], u: &[f64], j: usize, s: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut xs, mut us) = (x.to_vec(), u.to_vec());
    if j < x.len() {
        xs[j] += s;
    } else {
        us[j - x.len()] += s;
    }
    (xs, us)
}

/// At (x, u): `eval` equals `eval_with_jacobians`' ẋ, the Jacobians vanish
/// outside the declared pattern and match central differences of ẋ, and the
/// Hessian contraction with weights `w` matches central differences of
/// wᵀ ∂f/∂z.
pub fn check_derivatives<D: Dynamics>(
    m: &D,
    ws: &mut D::Workspace,
    x: &[f64],
    u: &[f64],
    w: &[f64],
) {
    let (nx, nu) = (m.nx(), m.nu());
    let (f, a, b) = jacobians(m, ws, x, u);
    let mut fe = vec![0.0; nx];
    m.eval(ws, x, u, &mut fe);
    assert_eq!(f, fe, "eval and eval_with_jacobians disagree");
    // Structural zeros outside the declared pattern.
    let pattern = m.jacobian_pattern();
    let (mut ma, mut mb) = (a.clone(), b.clone());
    pattern.dfdx.iter().for_each(|&(r, c)| ma[(r, c)] = 0.0);
    pattern.dfdu.iter().for_each(|&(r, c)| mb[(r, c)] = 0.0);
    assert!(ma.iter().chain(mb.iter()).all(|v| *v == 0.0));
    // First derivatives.
    let eps = 1e-6;
    let (mut fp, mut fm) = (vec![0.0; nx], vec![0.0; nx]);
    for j in 0..nx + nu {
        let (xp, up) = shifted(x, u, j, eps);
        let (xm, um) = shifted(x, u, j, -eps);
        m.eval(ws, &xp, &up, &mut fp);
        m.eval(ws, &xm, &um, &mut fm);
        for i in 0..nx {
            let fd = (fp[i] - fm[i]) / (2.0 * eps);
            let an = if j < nx { a[(i, j)] } else { b[(i, j - nx)] };
            assert!(
                (an - fd).abs() < 1e-6 * (1.0 + an.abs()),
                "∂f[{i}]/∂z[{j}]: analytic {an}, FD {fd}"
            );
        }
    }
    // Second derivatives: ∇(wᵀ ∂f/∂z) by central differences of the Jacobians.
    let mut h = DMatrix::from_element(nx + nu, nx + nu, f64::NAN);
    assert!(m.hessian_contraction(ws, x, u, w, &mut h));
    let grad = |ws: &mut D::Workspace, xs: &[f64], us: &[f64]| -> Vec<f64> {
        let (_, a, b) = jacobians(m, ws, xs, us);
        (0..nx + nu)
            .map(|c| {
                (0..nx)
                    .map(|r| w[r] * if c < nx { a[(r, c)] } else { b[(r, c - nx)] })
                    .sum()
            })
            .collect()
    };
    let eps = 1e-5;
    for j in 0..nx + nu {
        let (xp, up) = shifted(x, u, j, eps);
        let (xm, um) = shifted(x, u, j, -eps);
        let (gp, gm) = (grad(ws, &xp, &up), grad(ws, &xm, &um));
        for i in 0..nx + nu {
            let fd = (gp[i] - gm[i]) / (2.0 * eps);
            assert!(
                (h[(i, j)] - fd).abs() < 1e-5 * (1.0 + fd.abs()),
                "∇²[{i}, {j}]: exact {}, FD {fd}",
                h[(i, j)]
            );
        }
    }
}

/// The larger residual (rad·s) of an optimum on the beams at the band edges
/// ω_n × 0.9 and × 1.1.
pub fn worst_edge_residual(planner: &Planner, optimum: &Optimum) -> f64 {
    [0.9, 1.1]
        .iter()
        .map(|&f| residual(planner, optimum, f))
        .fold(0.0, f64::max)
}

/// Assert that the 1 kHz execution of an optimum on the planner's beam
/// respects every hardware limit.
pub fn assert_within_limits(planner: &Planner, optimum: &Optimum) {
    let exe = execute(
        optimum,
        &Plant::Setup(planner.setup_model().unwrap()),
        &planner.settings().limits,
        &SimulationOptions::default(),
    )
    .unwrap();
    assert!(
        exe.checked_trajectory().is_ok(),
        "{:?}",
        exe.limit_violation
    );
}
