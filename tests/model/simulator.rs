//! The simulator on models with known solutions, and the residual-vibration measure.

use approx::assert_relative_eq;
use beam_handling::execution::{Simulation, SimulationOptions, residual_about, simulate};
use beam_handling::model::{ModelError, RigidArm};
use nalgebra::DMatrix;

#[test]
fn rigid_arm_simulation_is_piecewise_quadratic() {
    let arm = RigidArm { n: 2 };
    let controls = DMatrix::from_row_slice(3, 2, &[1.0, -2.0, 0.5, 3.0, -4.0, 0.0]);
    let x0 = [0.1, 0.2, -0.3, 0.4];
    let opts = SimulationOptions {
        dt: 1e-3,
        settle_time: 0.05,
    };
    let sim = simulate(&arm, &x0, &controls, 0.01, &opts).unwrap();
    assert_eq!(sim.motion_end, 30);
    assert_eq!(sim.len(), 30 + 50 + 1);
    assert_eq!(sim.inputs.nrows(), sim.len());
    assert_eq!(
        sim.inputs
            .row(sim.len() - 1)
            .iter()
            .copied()
            .collect::<Vec<_>>(),
        vec![0.0; 2]
    );
    // Exact piecewise-quadratic solution at every sample.
    let (mut q, mut v) = ([x0[0], x0[1]], [x0[2], x0[3]]);
    for k in 0..sim.len() {
        for j in 0..2 {
            assert_relative_eq!(sim.states[(k, j)], q[j], epsilon = 1e-13);
            assert_relative_eq!(sim.states[(k, 2 + j)], v[j], epsilon = 1e-13);
        }
        let u = if k < 30 {
            [controls[(k / 10, 0)], controls[(k / 10, 1)]]
        } else {
            [0.0; 2]
        };
        if k + 1 < sim.len() {
            assert_eq!(sim.inputs[(k, 0)], u[0]);
            assert_eq!(sim.inputs[(k, 1)], u[1]);
        }
        for j in 0..2 {
            q[j] += 1e-3 * v[j] + 0.5e-6 * u[j];
            v[j] += 1e-3 * u[j];
        }
    }
    assert_relative_eq!(sim.time(sim.motion_end), 0.03, epsilon = 1e-15);
}

#[test]
fn simulate_rejects_bad_input() {
    let arm = RigidArm { n: 2 };
    let c = DMatrix::zeros(2, 2);
    let o = SimulationOptions::default();
    let x0 = [0.0; 4];
    assert!(matches!(
        simulate(&arm, &x0[..3], &c, 0.01, &o),
        Err(ModelError::WrongLength { .. })
    ));
    assert!(matches!(
        simulate(&arm, &x0, &DMatrix::zeros(2, 3), 0.01, &o),
        Err(ModelError::WrongLength { .. })
    ));
    let mut bad = c.clone();
    bad[(1, 0)] = f64::NAN;
    assert!(matches!(
        simulate(&arm, &x0, &bad, 0.01, &o),
        Err(ModelError::NonFinite { index: 2, .. })
    ));
    assert!(simulate(&arm, &[f64::NAN, 0.0, 0.0, 0.0], &c, 0.01, &o).is_err());
    for h in [0.0, -0.01, f64::NAN, 0.0105, 0.0004] {
        assert!(simulate(&arm, &x0, &c, h, &o).is_err(), "h = {h} accepted");
    }
    for opts in [
        SimulationOptions {
            dt: 0.0,
            settle_time: 1.0,
        },
        SimulationOptions {
            dt: 1e-3,
            settle_time: -1.0,
        },
        SimulationOptions {
            dt: 1e-3,
            settle_time: f64::INFINITY,
        },
    ] {
        assert!(simulate(&arm, &x0, &c, 0.01, &opts).is_err());
    }
    // Huge inputs overflow: reported as divergence, not a panic.
    let huge = DMatrix::from_element(2, 2, 1e308);
    assert!(matches!(
        simulate(
            &arm,
            &x0,
            &huge,
            0.01,
            &SimulationOptions {
                dt: 1e-3,
                settle_time: 10.0
            }
        ),
        Err(ModelError::Diverged { .. })
    ));
}

#[test]
fn residual_of_a_known_signal() {
    // θ = θ* + A sin(ω t) after t_f = 0.5 s: ∫|·| over whole periods = 2A·(#half periods)/ω·…
    let (dt, theta_eq, amp, w) = (1e-4, -0.08, 0.01, 2.0 * std::f64::consts::PI * 3.0);
    let samples = 5000 + 10000 + 1; // 0.5 s motion, then 1 s = 3 periods
    let states = DMatrix::from_fn(samples, 3, |k, c| {
        let t = k as f64 * dt - 0.5;
        match c {
            1 if t >= 0.0 => theta_eq + amp * (w * t).sin(),
            1 => 5.0, // large before t_f: must be ignored
            _ => 0.0,
        }
    });
    let sim = Simulation {
        dt,
        states,
        inputs: DMatrix::zeros(samples, 1),
        motion_end: 5000,
    };
    let r = residual_about(&sim, 1, theta_eq).unwrap();
    // ∫_0^1 |A sin ωt| dt = 6 half periods · 2A/ω.
    assert_relative_eq!(r.integral_abs, 6.0 * 2.0 * amp / w, max_relative = 1e-6);
    assert_relative_eq!(r.peak_abs, amp, max_relative = 1e-6);
    assert_eq!(r.theta_eq, theta_eq);
    assert!(residual_about(&sim, 3, theta_eq).is_err());
    assert!(residual_about(&sim, 1, f64::NAN).is_err());
    let mut short = sim.clone();
    short.motion_end = samples;
    assert!(residual_about(&short, 1, theta_eq).is_err());
}

#[test]
fn free_oscillation_measures_a_known_damped_sine() {
    use beam_handling::execution::free_oscillation;
    let (dt, center, sigma, wd) = (1e-3, 0.3, 0.1, 2.0 * std::f64::consts::PI * 2.5);
    let signal: Vec<f64> = (0..4000)
        .map(|k| {
            let t = k as f64 * dt;
            center + 0.02 * (-sigma * t).exp() * (wd * t + 0.4).cos()
        })
        .collect();
    let osc = free_oscillation(&signal, dt, center).unwrap();
    let period = 2.0 * std::f64::consts::PI / wd;
    assert_relative_eq!(osc.period, period, max_relative = 1e-6);
    assert_relative_eq!(osc.log_decrement, sigma * period, max_relative = 1e-4);
    assert_eq!(osc.cycles, 9);
    assert_relative_eq!(
        osc.natural_frequency(),
        (wd * wd + sigma * sigma).sqrt(),
        max_relative = 1e-4
    );
    assert!(matches!(
        free_oscillation(&signal[..100], dt, center),
        Err(ModelError::NoOscillation(_))
    ));
    assert!(free_oscillation(&signal, 0.0, center).is_err());
    assert!(free_oscillation(&signal, dt, f64::NAN).is_err());
    let mut bad = signal.clone();
    bad[5] = f64::INFINITY;
    assert!(matches!(
        free_oscillation(&bad, dt, center),
        Err(ModelError::NonFinite { index: 5, .. })
    ));
}
