//! The starting points of OCP (11): the nearest end configuration of the
//! default guess, and that every guess reaches the same local optimum.

use approx::assert_relative_eq;
use beam_handling::kinematics::{FrameKinematics, inverse_kinematics, orientation_error};
use beam_handling::ocp::{InitialGuess, OcpSettings, PaperTask, PlanModel, Planner, nearest_ik};
use nalgebra::DMatrix;

/// ‖q − q0‖₂, rad.
fn distance(q: &[f64], q0: &[f64]) -> f64 {
    q.iter()
        .zip(q0)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn nearest_configuration_reaches_the_target_and_is_a_nearest_point() {
    let settings = OcpSettings::default();
    let planner = Planner::panda(settings.clone()).unwrap();
    let chain = planner.chain();
    let b = settings.bounds(chain.dof()).unwrap();
    for task in PaperTask::ALL {
        let t = task.task(task.travel_times()[0]);
        let target = t.resolve(chain).unwrap();
        let q = nearest_ik(chain, &t.q0, &target, &b.q_lower, &b.q_upper)
            .unwrap()
            .unwrap_or_else(|| panic!("{}: no nearest configuration", t.name));
        let mut kin = FrameKinematics::new(chain.dof());
        chain.pose_jacobian(&q, &mut kin).unwrap();
        assert!((kin.position - target.position).norm() < 1e-9, "{}", t.name);
        assert!(orientation_error(&kin.rotation, &target.rotation).norm() < 1e-9);
        for (j, &qj) in q.iter().enumerate() {
            assert!(
                b.q_lower[j] <= qj && qj <= b.q_upper[j],
                "{}: joint {j}",
                t.name
            );
        }
        // First-order condition of the nearest point: q − q0 has no component
        // along the self-motion (the null space of J).
        let jac = DMatrix::from_fn(6, q.len(), |r, c| kin.jacobian[(r, c)]);
        let jjt = (&jac * jac.transpose()).try_inverse().unwrap();
        let projector = DMatrix::identity(q.len(), q.len()) - jac.transpose() * jjt * &jac;
        let d = DMatrix::from_fn(q.len(), 1, |j, _| q[j] - t.q0[j]);
        let along = (projector * &d).norm();
        assert!(
            along < 1e-6 * d.norm(),
            "{}: {along} along the null space",
            t.name
        );
        // No farther from q0 than the plain inverse-kinematics solution.
        let ik = inverse_kinematics(
            chain,
            &t.q0,
            &target.position,
            &target.rotation,
            &b.q_lower,
            &b.q_upper,
        )
        .unwrap();
        assert!(
            distance(&q, &t.q0) <= distance(&ik, &t.q0) + 1e-9,
            "{}",
            t.name
        );
    }
}

#[test]
fn nearest_joint_guess_is_the_default_and_reaches_the_papers_optimum() {
    assert_eq!(
        OcpSettings::default().initial_guess,
        InitialGuess::NearestJointQuintic
    );
    // T3 reorients the beam: there the end configurations of the guesses
    // differ most, and all must lead to the same local optimum.
    let task = PaperTask::T3.task(0.81);
    let mut optima = Vec::new();
    for guess in [
        InitialGuess::NearestJointQuintic,
        InitialGuess::CartesianQuintic,
    ] {
        let planner = Planner::panda(OcpSettings::default().with_initial_guess(guess)).unwrap();
        optima.push(planner.plan(&task, PlanModel::Beam).unwrap());
    }
    let (a, b) = (&optima[0], &optima[1]);
    assert_relative_eq!(a.stats.objective, b.stats.objective, max_relative = 1e-8);
    let last = a.states.nrows() - 1;
    for j in 0..7 {
        assert_relative_eq!(a.states[(last, j)], b.states[(last, j)], epsilon = 1e-5);
    }
}
