//! Free oscillation of the beam at the paper's start poses (issue item 7), and
//! the reference T1 plans executed on the model.

use super::common::{setup_model, start_pose};
use crate::data;
use approx::assert_relative_eq;
use beam_handling::execution::{SimulationOptions, free_oscillation, residual_of, simulate};
use beam_handling::integrator::Rk4;
use beam_handling::model::{BeamAcceleration, BeamParams, Dynamics};
use nalgebra::DMatrix;

#[test]
fn free_oscillation_period_and_decrement_at_o1_o2_o3() {
    for params in [BeamParams::estimated(), BeamParams::analytical()] {
        let model = setup_model(params, BeamAcceleration::Classical);
        let (wn, zeta, l) = (params.omega_n, params.zeta, params.length);
        for k in 1..=3 {
            let q = start_pose(k);
            let mut x0 = model.rest_state(&q).unwrap();
            let theta_eq = x0[7];
            x0[7] += 0.01;
            let w_lin = model.linearized_frequency_at(&q).unwrap();
            let opts = SimulationOptions {
                dt: 1e-3,
                settle_time: 10.0,
            };
            let sim = simulate(&model, &x0, &DMatrix::zeros(0, 7), 0.01, &opts).unwrap();
            // The arm stays at rest.
            assert!((0..7).all(|j| sim.states[(sim.len() - 1, j)] == q[j]));
            let osc = free_oscillation(&sim.state_series(7), sim.dt, theta_eq).unwrap();
            let sigma = zeta * wn;
            let period = 2.0 * std::f64::consts::PI / (w_lin * w_lin - sigma * sigma).sqrt();
            println!(
                "O{k} ω_n={wn}: θ* = {theta_eq:+.6} rad, ω_lin = {w_lin:.5} rad/s, T = {:.7} s \
                 (theory {period:.7}, rel {:.1e}), δ = {:.6} (σT {:.6}), ζ_est = {:.6}",
                osc.period,
                (osc.period / period - 1.0).abs(),
                osc.log_decrement,
                sigma * period,
                osc.damping_ratio()
            );
            assert_relative_eq!(osc.period, period, max_relative = 1e-4);
            assert_relative_eq!(osc.log_decrement, sigma * period, max_relative = 1e-3);
            // ζ of the equivalent oscillator is ζ ω_n / ω_lin (= ζ at θ* = 0, g ⟂ plane).
            assert_relative_eq!(osc.damping_ratio(), zeta * wn / w_lin, max_relative = 1e-3);
            assert_relative_eq!(osc.damping_ratio(), zeta, max_relative = 0.05);
            // Eqs. (7)–(9): linearised frequencies at the three orientations.
            let expected = match k {
                1 => wn, // up to the sag θ*: checked against 18.631 in the pendulum tests
                2 => (wn * wn - 9.81 / l).sqrt(),
                _ => (wn * wn + 9.81 / l).sqrt(),
            };
            let tol = if k == 1 { 5e-3 } else { 1e-6 };
            assert_relative_eq!(w_lin, expected, max_relative = tol);
        }
    }
}

/// A reference solution: rows of [q, θ, q̇, θ̇] (or [q, q̇]) and u.
struct Plan {
    states: Vec<Vec<f64>>,
    controls: DMatrix<f64>,
}

fn read_plan(name: &str) -> Plan {
    let path = data::reference(name);
    let mut reader = csv::Reader::from_path(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let rows: Vec<Vec<f64>> = reader
        .records()
        .map(|r| {
            r.unwrap()
                .iter()
                .map(|v| v.trim().parse::<f64>().unwrap())
                .collect()
        })
        .collect();
    let nx = rows[0].len() - 1 - 7;
    let states = rows.iter().map(|r| r[1..1 + nx].to_vec()).collect();
    let controls = DMatrix::from_fn(rows.len() - 1, 7, |k, j| rows[k][1 + nx + j]);
    Plan { states, controls }
}

#[test]
fn reference_plans_satisfy_our_discrete_dynamics() {
    // The CasADi solutions use RK4, h = 0.01, M = 2: our F must reproduce them
    // up to the solver's constraint tolerance.
    let rk = Rk4::new(0.01, 2).unwrap();
    for (file, variant) in [
        ("T1_OCP_N44_classical.csv", BeamAcceleration::Classical),
        ("T1_OCP_N44_spatial.csv", BeamAcceleration::Spatial),
    ] {
        let model = setup_model(BeamParams::estimated(), variant);
        let plan = read_plan(file);
        assert_eq!(plan.states.len(), 45);
        let x0 = model.rest_state(&plan.states[0][..7]).unwrap();
        assert_relative_eq!(x0[7], plan.states[0][7], epsilon = 1e-12);
        let mut ws = rk.workspace(&model);
        let mut next = vec![0.0; model.nx()];
        let mut worst: f64 = 0.0;
        for k in 0..44 {
            let u: Vec<f64> = plan.controls.row(k).iter().copied().collect();
            rk.step(&model, &mut ws, &plan.states[k], &u, &mut next);
            for (a, b) in next.iter().zip(&plan.states[k + 1]) {
                worst = worst.max((a - b).abs());
            }
        }
        println!("{file}: max |F(x_k, u_k) − x_k+1| = {worst:.2e}");
        assert!(worst < 1e-7, "{file}: defect {worst}");
    }
}

#[test]
fn reference_plans_leave_the_published_residual_vibration() {
    let opts = SimulationOptions::default();
    let classical = setup_model(BeamParams::estimated(), BeamAcceleration::Classical);
    let spatial = setup_model(BeamParams::estimated(), BeamAcceleration::Spatial);
    let run = |model: &beam_handling::model::SetupModel, file: &str| {
        let plan = read_plan(file);
        let x0 = model.rest_state(&plan.states[0][..7]).unwrap();
        let sim = simulate(model, &x0, &plan.controls, 0.01, &opts).unwrap();
        assert_eq!(sim.motion_end, 440);
        residual_of(model, &sim).unwrap()
    };
    let rigid = run(&classical, "T1_aOCP_N44.csv");
    let ocp = run(&classical, "T1_OCP_N44_classical.csv");
    let authors = run(&classical, "T1_OCP_N44_spatial.csv");
    let authors_own = run(&spatial, "T1_OCP_N44_spatial.csv");
    println!(
        "T1 residual ∫|θ−θ*| [rad·s]: aOCP {:.4e}, OCP classical {:.4e}, OCP spatial on \
         classical {:.4e} ({:.2} % of aOCP), OCP spatial on spatial {:.4e}; peak aOCP {:.4e} rad",
        rigid.integral_abs,
        ocp.integral_abs,
        authors.integral_abs,
        100.0 * authors.integral_abs / rigid.integral_abs,
        authors_own.integral_abs,
        rigid.peak_abs
    );
    // Reference README: ≈ 0.31 rad·s for the rigid plan, 9.37e-7 for the OCP.
    assert_relative_eq!(rigid.integral_abs, 0.31, max_relative = 0.02);
    assert_relative_eq!(ocp.integral_abs, 9.37e-7, max_relative = 0.02);
    // Issue 4: the authors' (spatial) plan leaves ≈ 0.3 % on the physical model.
    let share = authors.integral_abs / rigid.integral_abs;
    assert!((0.002..0.004).contains(&share), "share {share}");
    assert!(authors_own.integral_abs < 1e-5);
    assert_relative_eq!(ocp.theta_eq, rigid.theta_eq, epsilon = 1e-9);
}

#[test]
fn lagged_plant_tends_to_the_ideal_model_and_degrades_the_plan() {
    use beam_handling::execution::residual_of;
    use beam_handling::model::{BeamPlant, LaggedSetup};
    let ideal = setup_model(BeamParams::estimated(), BeamAcceleration::Classical);
    let plan = read_plan("T1_OCP_N44_classical.csv");
    let x0 = ideal.rest_state(&plan.states[0][..7]).unwrap();
    let opts = SimulationOptions {
        dt: 2.5e-4,
        settle_time: 2.0,
    };
    let reference = simulate(&ideal, &x0, &plan.controls, 0.01, &opts).unwrap();
    let mut results = Vec::new();
    for tau in [1e-3, 1e-2, 3e-2] {
        let plant = LaggedSetup::new(ideal.chain.clone(), ideal.pendulum, tau).unwrap();
        let xl = plant.state_from_setup(&x0).unwrap();
        let sim = simulate(&plant, &xl, &plan.controls, 0.01, &opts).unwrap();
        let r = residual_of(&plant, &sim).unwrap();
        // The arm ends where the plan ends, up to the lag (q converges after t_f).
        let last = sim.len() - 1;
        for j in 0..7 {
            assert_relative_eq!(
                sim.states[(last, j)],
                reference.states[(last, j)],
                epsilon = 5.0 * tau
            );
        }
        assert_eq!(plant.theta_index(), 7);
        println!(
            "lagged τ = {tau}: ∫|θ−θ*| = {:.3e} rad·s, peak {:.3e} rad",
            r.integral_abs, r.peak_abs
        );
        results.push(r.integral_abs);
    }
    let ideal_r = residual_of(&ideal, &reference).unwrap().integral_abs;
    println!("ideal (dt = 0.25 ms, 2 s): {ideal_r:.3e} rad·s");
    assert!(
        results[0] < results[1] && results[1] < results[2],
        "{results:?}"
    );
    assert!(results[2] > 100.0 * ideal_r);
}
