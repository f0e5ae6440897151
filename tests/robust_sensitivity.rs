//! Robust planning against the beam's natural frequency with the sensitivity
//! formulation: the sensitivity model's derivatives against central
//! differences, its states against differences of simulations at perturbed
//! ω_n, ∂θ*/∂ω_n, the settings, and the robust plan of T1 on perturbed beams.

use beam_handling::Error;
use beam_handling::execution::{SimulationOptions, simulate};
use beam_handling::kinematics::{Chain, FrameKinematics};
use beam_handling::model::{
    BeamAcceleration, BeamParams, Dynamics, PendulumHessian, PendulumPoint, SensitivityParameter,
    SensitivitySetup, SetupModel, equilibrium_sensitivity,
};
use beam_handling::ocp::{
    OcpError, OcpSettings, PaperTask, PlanModel, Planner, RobustMethod, RobustSettings,
    ScenarioTerminal, SensitivityTerminal,
};
use nalgebra::DMatrix;

#[path = "common/robust.rs"]
mod robust;
#[path = "common/scratch.rs"]
mod scratch;
use robust::{
    Rng, VARIANTS, assert_within_limits, chain, check_derivatives, invalid, pendulum, random_point,
    residual, worst_edge_residual,
};

// Counts allocations per thread so that tests running in parallel do not interfere.
struct Counting;
thread_local! { static ALLOCS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) }; }
unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: std::alloc::Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { std::alloc::System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(p, l) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

fn models(variant: BeamAcceleration) -> [SensitivitySetup; 2] {
    let m = SensitivitySetup::new(chain(), pendulum(variant)).unwrap();
    [m.clone(), m.with_zeta()]
}

#[test]
fn layout_rest_state_and_plant() {
    let [m, mz] = models(BeamAcceleration::Classical);
    assert_eq!(m.parameters(), &[SensitivityParameter::OmegaN]);
    assert_eq!(
        mz.parameters(),
        &[SensitivityParameter::OmegaN, SensitivityParameter::Zeta]
    );
    assert_eq!((m.nx(), mz.nx()), (18, 20));
    assert_eq!((m.sensitivity_index(0), mz.sensitivity_index(1)), (8, 9));
    let q0 = PaperTask::T1.task(0.5).q0;
    let setup = SetupModel::new(chain(), pendulum(BeamAcceleration::Classical)).unwrap();
    let x = mz.rest_state(&q0).unwrap();
    let rest = setup.rest_state(&q0).unwrap();
    let l = mz.layout();
    assert_eq!(&x[..8], &rest[..8]);
    assert_eq!(x[l.dtheta_of(0)], 0.0);
    let s = mz.equilibrium_sensitivities_at(&q0).unwrap();
    assert_eq!(s[1], 0.0);
    assert_eq!((x[8], x[9]), (s[0], 0.0));
    assert!(x[l.dq()..].iter().all(|v| *v == 0.0));
    use beam_handling::model::BeamPlant;
    assert_eq!(mz.theta_index(), 7);
    assert_eq!(mz.equilibrium_at(&q0).unwrap(), rest[7]);
    // At rest, the whole augmented state stays at rest.
    let mut ws = mz.new_workspace();
    let mut xdot = vec![f64::NAN; mz.nx()];
    mz.eval(&mut ws, &x, &[0.0; 7], &mut xdot);
    assert!(xdot.iter().all(|v| v.abs() < 1e-12), "{xdot:?}");
    assert!(mz.rest_state(&q0[..6]).is_err());
}

#[test]
fn sensitivity_jacobians_and_hessian_match_central_differences() {
    let mut rng = Rng(17);
    for variant in VARIANTS {
        for m in models(variant) {
            let k = m.layout().beams;
            let mut ws = m.new_workspace();
            for _ in 0..3 {
                let (x, u) = random_point(&mut rng, 7, k);
                let w = rng.vec(m.nx(), -2.0, 2.0);
                check_derivatives(&m, &mut ws, &x, &u, &w);
                // The contraction is symmetric (the check reads one triangle's FD).
                let nz = m.nx() + m.nu();
                let mut h = DMatrix::from_element(nz, nz, f64::NAN);
                assert!(m.hessian_contraction(&mut ws, &x, &u, &w, &mut h));
                assert_eq!(h, h.transpose());
            }
        }
    }
}

/// The solver callbacks' model evaluations allocate nothing once the
/// workspace exists.
#[test]
fn sensitivity_model_allocates_nothing() {
    let [_, m] = models(BeamAcceleration::Classical);
    let (nx, nu) = (m.nx(), m.nu());
    let mut ws = m.new_workspace();
    let (x, u) = random_point(&mut Rng(31), 7, m.layout().beams);
    let w = vec![1.0; nx];
    let mut f = vec![0.0; nx];
    let (mut a, mut b) = (DMatrix::zeros(nx, nx), DMatrix::zeros(nx, nu));
    let mut h = DMatrix::zeros(nx + nu, nx + nu);
    let before = ALLOCS.with(|c| c.get());
    for _ in 0..10 {
        m.eval(&mut ws, &x, &u, &mut f);
        m.eval_with_jacobians(&mut ws, &x, &u, &mut f, &mut a, &mut b);
        assert!(m.hessian_contraction(&mut ws, &x, &u, &w, &mut h));
    }
    assert_eq!(ALLOCS.with(|c| c.get()), before, "an evaluation allocated");
}

/// Run `f` at the point z = (q, θ, q̇, θ̇, u) of the chain `c`.
fn at_point<R>(
    c: &Chain,
    kin: &mut FrameKinematics,
    z: &[f64],
    f: impl FnOnce(&PendulumPoint) -> R,
) -> R {
    let n = c.dof();
    c.pose_jacobian(&z[..n], kin).unwrap();
    f(&PendulumPoint {
        jacobian: &kin.jacobian,
        rotation: &kin.rotation,
        theta: z[n],
        theta_dot: z[2 * n + 1],
        dq: &z[n + 1..2 * n + 1],
        ddq: &z[2 * n + 2..],
    })
}

/// The new second-order pieces on their own: the θ row equals the Hessian's,
/// and ∇²(∂θ̈/∂θ) is the central difference of the θ row.
#[test]
fn theta_row_and_its_hessian_match_the_pendulum_hessian() {
    let mut rng = Rng(23);
    let c = chain();
    let n = c.dof();
    let nz = 3 * n + 2;
    for variant in VARIANTS {
        let p = pendulum(variant);
        let mut hess = PendulumHessian::new(n);
        let mut kin = FrameKinematics::new(n);
        for _ in 0..3 {
            let (x, u) = random_point(&mut rng, n, 1);
            // z = (q, θ, q̇, θ̇, u) in one vector.
            let z: Vec<f64> = x.iter().chain(&u).copied().collect();
            let row_at = |hess: &mut PendulumHessian, kin: &mut FrameKinematics, z: &[f64]| {
                let mut row = vec![f64::NAN; nz];
                at_point(&c, kin, z, |point| hess.theta_row(&p, point, &mut row)).unwrap();
                row
            };
            let row = row_at(&mut hess, &mut kin, &z);
            let mut h = DMatrix::zeros(nz, nz);
            at_point(&c, &mut kin, &z, |point| {
                hess.hessian(&p, point, 1.0, &mut h)
            })
            .unwrap();
            for i in 0..nz {
                assert_eq!(row[i], h[(n, i)], "θ row entry {i}");
            }
            let scale = rng.uniform(-2.0, 2.0);
            let mut d = DMatrix::from_element(nz, nz, f64::NAN);
            at_point(&c, &mut kin, &z, |point| {
                hess.theta_derivative_hessian(&p, point, scale, &mut d)
            })
            .unwrap();
            let eps = 1e-5;
            for j in 0..nz {
                let mut zp = z.clone();
                zp[j] += eps;
                let mut zm = z.clone();
                zm[j] -= eps;
                let (rp, rm) = (
                    row_at(&mut hess, &mut kin, &zp),
                    row_at(&mut hess, &mut kin, &zm),
                );
                for i in 0..nz {
                    let fd = scale * (rp[i] - rm[i]) / (2.0 * eps);
                    assert!(
                        (d[(i, j)] - fd).abs() < 1e-5 * (1.0 + fd.abs()),
                        "∇²(∂θ̈/∂θ)[{i}, {j}]: exact {}, FD {fd}",
                        d[(i, j)]
                    );
                }
            }
            let mut short = vec![0.0; nz - 1];
            assert!(
                at_point(&c, &mut kin, &z, |point| hess
                    .theta_row(&p, point, &mut short))
                .is_err()
            );
        }
    }
}

#[test]
fn equilibrium_sensitivity_matches_central_differences() {
    let c = chain();
    let mut kin = FrameKinematics::new(c.dof());
    let mut rng = Rng(3);
    for variant in VARIANTS {
        let p = pendulum(variant);
        for _ in 0..5 {
            c.pose_jacobian(&rng.vec(7, -2.0, 2.0), &mut kin).unwrap();
            let s = equilibrium_sensitivity(&p, &kin.rotation).unwrap();
            let at = |factor: f64| {
                let mut q = p;
                q.params.omega_n *= factor;
                q.equilibrium(&kin.rotation).unwrap()
            };
            let eps = 1e-5;
            let fd = (at(1.0 + eps) - at(1.0 - eps)) / (2.0 * eps * p.params.omega_n);
            assert!(
                (s - fd).abs() < 1e-7 * (1.0 + fd.abs()),
                "∂θ*/∂ω_n: {s} vs FD {fd}"
            );
            // θ* ≠ 0 here, so θ* depends on ω_n.
            assert!(s.abs() > 1e-6, "{s}");
        }
    }
}

/// The simulated S_ω, Ṡ_ω (and S_ζ, Ṡ_ζ) against central differences of θ, θ̇
/// simulated on beams at ω_n(1 ± ε) (ζ ± ε) under the same arm motion.
#[test]
fn sensitivity_states_match_differences_of_simulations() {
    let q0 = PaperTask::T1.task(0.5).q0;
    let (h, steps) = (0.01, 50);
    // A smooth rest-to-rest-ish motion: u_j(t) = A_j sin(2π t / T).
    let amplitudes = [2.0, -1.5, 1.0, 2.5, -3.0, 2.0, 1.5];
    let controls = DMatrix::from_fn(steps, 7, |k, j| {
        amplitudes[j] * (2.0 * std::f64::consts::PI * k as f64 / steps as f64).sin()
    });
    let options = SimulationOptions {
        dt: 1e-3,
        settle_time: 0.5,
    };
    for variant in VARIANTS {
        let m = SensitivitySetup::new(chain(), pendulum(variant))
            .unwrap()
            .with_zeta();
        let l = m.layout();
        let sim = simulate(&m, &m.rest_state(&q0).unwrap(), &controls, h, &options).unwrap();
        let run = |omega: f64, zeta: f64| {
            let mut p = pendulum(variant);
            p.params.omega_n *= omega;
            p.params.zeta += zeta;
            let s = SetupModel::new(chain(), p).unwrap();
            simulate(&s, &s.rest_state(&q0).unwrap(), &controls, h, &options).unwrap()
        };
        let eps = 1e-5;
        let wn = BeamParams::estimated().omega_n;
        let (wp, wm) = (run(1.0 + eps, 0.0), run(1.0 - eps, 0.0));
        let (zp, zm) = (run(1.0, eps), run(1.0, -eps));
        let mut biggest = [0.0f64; 2];
        for k in (0..sim.len()).step_by(25) {
            for (p, (plus, minus, scale)) in [(&wp, &wm, eps * wn), (&zp, &zm, eps)]
                .into_iter()
                .enumerate()
            {
                for (col, aug) in [(7, l.theta_of(1 + p)), (15, l.dtheta_of(1 + p))] {
                    let fd = (plus.states[(k, col)] - minus.states[(k, col)]) / (2.0 * scale);
                    let s = sim.states[(k, aug)];
                    assert!(
                        (s - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                        "sample {k}, parameter {p}, column {col}: S = {s}, FD {fd}"
                    );
                    biggest[p] = biggest[p].max(s.abs());
                }
            }
        }
        // The motion excites both sensitivities (the test is not vacuous).
        assert!(biggest[0] > 1e-3 && biggest[1] > 1e-3, "{biggest:?}");
    }
}

#[test]
fn sensitivity_settings_are_validated_and_routed() {
    for weight in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let r = RobustSettings::band(0.1).with_method(RobustMethod::Sensitivity {
            terminal: SensitivityTerminal::Penalty { weight },
        });
        let msg = invalid(r);
        assert!(
            msg.contains("weight") && msg.contains("sensitivity"),
            "{msg}"
        );
    }
    let sens = RobustSettings::band(0.1).with_method(RobustMethod::sensitivity());
    assert_eq!(sens.offsets(), vec![0.0]);
    assert_eq!(
        RobustMethod::sensitivity(),
        RobustMethod::Sensitivity {
            terminal: SensitivityTerminal::Penalty { weight: 1e8 }
        }
    );
    let task = PaperTask::T1.task(0.5);
    let p = Planner::panda(OcpSettings::default().with_robust(Some(sens))).unwrap();
    assert!(matches!(
        p.build_robust(&task),
        Err(Error::Ocp(OcpError::InvalidSettings(_)))
    ));
    let nlp = p.build_sensitivity(&task).unwrap();
    assert_eq!(nlp.layout().state.beams, 2);
    let scen = RobustSettings::band(0.1).with_method(RobustMethod::Scenarios {
        copies: 3,
        terminal: ScenarioTerminal::Hard,
    });
    let p = Planner::panda(OcpSettings::default().with_robust(Some(scen))).unwrap();
    assert!(matches!(
        p.build_sensitivity(&task),
        Err(Error::Ocp(OcpError::InvalidSettings(_)))
    ));
    let plain = Planner::panda(OcpSettings::default()).unwrap();
    assert!(plain.build_sensitivity(&task).is_err());
}

#[test]
fn sensitivity_plan_of_t1_is_insensitive_to_the_beam_frequency() {
    let nominal = Planner::panda(OcpSettings::default()).unwrap();
    let robust = Planner::panda(OcpSettings::default().with_robust(Some(
        RobustSettings::band(0.1).with_method(RobustMethod::sensitivity()),
    )))
    .unwrap();
    let task = PaperTask::T1.task(0.54);
    let ocp = nominal.plan(&task, PlanModel::Beam).unwrap();
    let rob = robust.plan(&task, PlanModel::Beam).unwrap();
    // The optimum carries θ and S = ∂θ/∂ω_n, which starts and ends at the rest
    // angle's sensitivity.
    assert_eq!(rob.layout.beams, 2);
    assert_eq!(rob.states.ncols(), 18);
    let model = robust.sensitivity_model().unwrap();
    let s0 = model.equilibrium_sensitivities_at(&task.q0).unwrap()[0];
    assert_eq!(rob.states[(0, 8)], s0);
    // Simulating the plan's controls on the sensitivity model reproduces its S.
    let sim = simulate(
        &model,
        &model.rest_state(&task.q0).unwrap(),
        &rob.controls,
        rob.grid.step(),
        &SimulationOptions {
            dt: 5e-3,
            settle_time: 0.0,
        },
    )
    .unwrap();
    let last = rob.states.nrows() - 1;
    assert!((sim.states[(sim.motion_end, 8)] - rob.states[(last, 8)]).abs() < 1e-6);
    let (w_ocp, w_rob) = (
        worst_edge_residual(&nominal, &ocp),
        worst_edge_residual(&nominal, &rob),
    );
    assert!(
        w_rob < 0.5 * w_ocp,
        "sensitivity plan's worst edge residual {w_rob} rad·s vs nominal OCP's {w_ocp}"
    );
    let aocp = nominal
        .plan(&PaperTask::T1.task(0.44), PlanModel::RigidArm)
        .unwrap();
    let reference = residual(&nominal, &aocp, 1.0);
    let v_nominal = residual(&nominal, &rob, 1.0);
    assert!(
        v_nominal <= 0.01 * reference,
        "sensitivity plan on the nominal beam: {v_nominal} rad·s vs aOCP {reference}"
    );
    assert_within_limits(&nominal, &rob);
    // solution.csv names the sensitivity columns.
    assert_eq!(rob.sensitivities, &[SensitivityParameter::OmegaN]);
    let dir = scratch::scratch("sensitivity_plan");
    let csv = dir.path().join("solution.csv");
    rob.write_solution_csv(&csv).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 18 + 7);
    assert_eq!((header[8], header[9]), ("theta", "S_omega_n"));
    assert_eq!((header[17], header[18]), ("dtheta", "dS_omega_n"));
}
