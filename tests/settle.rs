//! The simulation's settle time with the arm at rest (only the beam
//! integrated, `Dynamics::at_rest`) against the full-model simulation of the
//! same plant: same trajectory, limit check, θ(t_f) and residual vibration on
//! T1, on the ideal plant and on a plant whose velocity loop still lags after t_f;
//! on a crude rest-to-rest motion that leaves the beam swinging widely; and on a
//! motion that ends at a non-zero velocity (never at rest: no shortcut).

use beam_handling::execution::{
    Execution, Motion, Plant, SimulationOptions, execute, residual_of, simulate,
};
use beam_handling::model::{BeamPlant, LaggedSetup, StateLayout};
use beam_handling::ocp::{OcpSettings, PaperTask, PlanModel, Planner};
use nalgebra::DMatrix;
#[path = "common/unhinted.rs"]
mod unhinted;
use unhinted::Unhinted;

/// The figures of an execution agree with the full-model simulation of `plant`
/// to 1e-9; returns the first sample at which the arm rows stop changing.
fn compare<P: BeamPlant>(plant: &P, x0: &[f64], motion: &Motion, fast: &Execution) -> usize {
    let opts = SimulationOptions::default();
    let full = Unhinted(plant);
    let full_sim = simulate(&full, x0, &motion.controls, motion.step, &opts).unwrap();
    let residual = residual_of(&full, &full_sim).unwrap();
    let full = full_sim;
    let s = &fast.simulation;
    assert_eq!(s.states.shape(), full.states.shape());
    assert_eq!(s.inputs, full.inputs);
    let end = full.motion_end;
    // The motion itself is the full model's, bit for bit.
    assert_eq!(
        s.states.rows(0, end + 1),
        full.states.rows(0, end + 1),
        "the motion up to t_f must not change"
    );
    let it = plant.theta_index();
    let tol = 1e-9;

    let d = |a: f64, b: f64| (a - b).abs();
    assert!(d(fast.theta_tf, full.states[(end, it)]) == 0.0);
    assert!(
        d(fast.residual.integral_abs, residual.integral_abs) <= tol,
        "residual ∫|θ − θ*| dt: fast {:e} vs full {:e}",
        fast.residual.integral_abs,
        residual.integral_abs
    );
    assert!(d(fast.residual.peak_abs, residual.peak_abs) <= tol);
    assert!(d(fast.residual.theta_eq, residual.theta_eq) <= tol);
    let worst_theta = (end..full.len())
        .map(|k| d(s.states[(k, it)], full.states[(k, it)]))
        .fold(0.0, f64::max);
    assert!(worst_theta <= tol, "θ differs by {worst_theta:e} after t_f");
    // The shortcut was taken: from some sample on, the arm rows are held.
    let n = plant.dof();
    let dq = StateLayout::beam(n).dq();
    let last = s.len() - 1;
    let frozen = (end..last)
        .find(|&k| (0..n).all(|j| s.states[(k, j)] == s.states[(last, j)]))
        .expect("the arm was never frozen");
    for k in frozen..=last {
        for j in 0..n {
            assert_eq!(s.states[(k, j)], s.states[(last, j)]);
            assert_eq!(s.states[(k, dq + j)], s.states[(last, dq + j)]);
        }
    }
    frozen
}

#[test]
fn settle_time_with_the_arm_at_rest_matches_the_full_model_on_t1() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let optimum = planner
        .plan(&PaperTask::T1.task(0.44), PlanModel::Beam)
        .unwrap();
    let limits = &planner.settings().limits;
    let opts = SimulationOptions::default();
    let setup = planner.setup_model().unwrap();

    let fast = execute(&optimum, &Plant::Setup(setup.clone()), limits, &opts).unwrap();
    let x0 = setup.rest_state(&optimum.q0).unwrap();
    let frozen = compare(&setup, &x0, &Motion::from_optimum(&optimum), &fast);
    // The ideal plant stops at t_f (q̇_N = 0 up to the solver's tolerance).
    assert_eq!(frozen, fast.simulation.motion_end);
    assert!(fast.is_within_limits());

    // τ = 10 ms: the loop still lags at t_f, so the arm is integrated until it
    // has caught up.
    let lagged = LaggedSetup::new(setup.chain.clone(), setup.pendulum, 0.01).unwrap();
    let fast = execute(&optimum, &Plant::Lagged(lagged.clone()), limits, &opts).unwrap();
    let x0 = lagged.rest_state(&optimum.q0).unwrap();
    let frozen = compare(&lagged, &x0, &Motion::from_optimum(&optimum), &fast);
    let end = fast.simulation.motion_end;
    assert!(
        frozen > end + 10 && frozen < fast.simulation.len() - 1,
        "frozen at sample {frozen}, t_f at {end}"
    );
}

/// Joint accelerations (rad/s²) held on 10 ms intervals: `a` for `on`
/// intervals, then `b` for `off` intervals, on every joint scaled by `gains`.
fn bang(q0: &[f64], gains: &[f64], a: f64, on: usize, b: f64, off: usize) -> Motion {
    let controls = DMatrix::from_fn(on + off, q0.len(), |k, j| {
        gains[j] * if k < on { a } else { b }
    });
    Motion {
        q0: q0.to_vec(),
        controls,
        step: 0.01,
    }
}

#[test]
fn settle_time_of_a_wide_swing_matches_the_full_model() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let setup = planner.setup_model().unwrap();
    let q0 = PaperTask::T1.task(0.44).q0;
    // Rest to rest in 0.3 s with a hard stop: the beam keeps swinging.
    let gains = [1.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0];
    let motion = bang(&q0, &gains, 12.0, 15, -12.0, 15);
    let limits = &planner.settings().limits;
    let fast = Plant::Setup(setup.clone())
        .execute(&motion, limits, &SimulationOptions::default())
        .unwrap();
    let x0 = setup.rest_state(&q0).unwrap();
    let frozen = compare(&setup, &x0, &motion, &fast);
    assert_eq!(frozen, fast.simulation.motion_end);
    // Wide enough that θ leaves the neighbourhood of θ* where the settle step
    // takes sin and cos from polynomials, and rings down into it.
    assert!(
        fast.residual.peak_abs > 0.1,
        "peak {:e} rad",
        fast.residual.peak_abs
    );
}

#[test]
fn a_motion_ending_at_speed_is_simulated_whole() {
    let planner = Planner::panda(OcpSettings::default()).unwrap();
    let setup = planner.setup_model().unwrap();
    let q0 = PaperTask::T1.task(0.44).q0;
    // 0.1 rad/s on joint 0 at t_f: the arm coasts through the settle time.
    let motion = bang(&q0, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 1.0, 10, 0.0, 0);
    let opts = SimulationOptions::default();
    let fast = Plant::Setup(setup.clone())
        .execute(&motion, &planner.settings().limits, &opts)
        .unwrap();
    let x0 = setup.rest_state(&q0).unwrap();
    let full = Unhinted(&setup);
    let full_sim = simulate(&full, &x0, &motion.controls, motion.step, &opts).unwrap();
    assert_eq!(fast.simulation, full_sim);
    assert_eq!(fast.residual, residual_of(&full, &full_sim).unwrap());
    let s = &fast.simulation;
    let last = s.len() - 1;
    assert!((s.states[(last, 0)] - s.states[(last - 1, 0)] - 0.1 * s.dt).abs() < 1e-12);
}
