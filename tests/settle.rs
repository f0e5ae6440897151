//! The simulation's settle time with the arm at rest (only the beam
//! integrated, `Dynamics::at_rest`) against the full-model simulation of the
//! same plant: same trajectory, limit check, θ(t_f) and residual vibration on
//! T1, on the ideal plant and on a plant whose velocity loop still lags after t_f.

use beam_handling::execution::{
    Execution, Plant, SimulationOptions, execute, residual_of, simulate,
};
use beam_handling::model::{BeamPlant, LaggedSetup, StateLayout};
use beam_handling::ocp::{OcpSettings, Optimum, PaperTask, PlanModel, Planner};
#[path = "common/unhinted.rs"]
mod unhinted;
use unhinted::Unhinted;

/// The figures of an execution agree with the full-model simulation of `plant`
/// to 1e-9; returns the first sample at which the arm rows stop changing.
fn compare<P: BeamPlant>(plant: &P, x0: &[f64], optimum: &Optimum, fast: &Execution) -> usize {
    let opts = SimulationOptions::default();
    let full = Unhinted(plant);
    let full_sim = simulate(&full, x0, &optimum.controls, optimum.grid.step(), &opts).unwrap();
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
    let frozen = compare(&setup, &x0, &optimum, &fast);
    // The ideal plant stops at t_f (q̇_N = 0 up to the solver's tolerance).
    assert_eq!(frozen, fast.simulation.motion_end);
    assert!(fast.is_within_limits());

    // τ = 10 ms: the loop still lags at t_f, so the arm is integrated until it
    // has caught up.
    let lagged = LaggedSetup::new(setup.chain.clone(), setup.pendulum, 0.01).unwrap();
    let fast = execute(&optimum, &Plant::Lagged(lagged.clone()), limits, &opts).unwrap();
    let x0 = lagged.rest_state(&optimum.q0).unwrap();
    let frozen = compare(&lagged, &x0, &optimum, &fast);
    let end = fast.simulation.motion_end;
    assert!(
        frozen > end + 10 && frozen < fast.simulation.len() - 1,
        "frozen at sample {frozen}, t_f at {end}"
    );
}
