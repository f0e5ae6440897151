//! A task of your own: start at rest at q0, end at rest with the beam frame {b}
//! at a pose you give in the base frame, in a travel time you choose. The
//! example plans it and checks, by forward kinematics, that the executed 1 kHz
//! trajectory ends at that pose.
//!
//! ```text
//! cargo run --release --example custom_task
//! ```

use beam_handling::execution::{SimulationOptions, plan_and_execute};
use beam_handling::kinematics::FrameKinematics;
use beam_handling::ocp::{OcpSettings, PlanModel, Planner, Q_O3, Target, Task};

fn main() -> Result<(), beam_handling::Error> {
    // The data: a start configuration of the Panda's seven joints (rad; here
    // the paper's q_O3, or your own seven numbers), the final beam-frame
    // position (m) and URDF roll-pitch-yaw (rad, R = R_z(yaw)·R_y(pitch)·R_x(roll)),
    // and t_f (s, a whole number of h = 0.01 s).
    let q0 = Q_O3.to_vec();
    let task = Task {
        name: "my task".into(),
        q0,
        target: Target::from_position_rpy([-0.3, -0.35, 0.7], [-1.5, 1.4, 3.0]),
        travel_time: 0.6,
    };

    // The settings: the paper's, on the Panda with the beam.
    let planner = Planner::panda(OcpSettings::default())?;

    // Solve OCP (11) and execute the optimum at 1 kHz (fails if Ipopt did not
    // converge or a hardware limit is violated).
    let (optimum, execution) = plan_and_execute(
        &planner,
        &task,
        PlanModel::Beam,
        &SimulationOptions::default(),
    )?;
    println!(
        "{}: {} in {} iterations, residual vibration {:.3e} rad·s",
        optimum.task,
        optimum.stats.status.ipopt_name(),
        optimum.stats.iterations,
        execution.residual.integral_abs
    );

    // The check: forward kinematics of the last 1 kHz sample q(t_f) against
    // the target pose (position error in m, rotation angle of R_bᵀ·R_target in rad).
    let trajectory = &execution.trajectory;
    let q_tf: Vec<f64> = trajectory
        .position
        .row(trajectory.len() - 1)
        .iter()
        .copied()
        .collect();
    let mut pose = FrameKinematics::new(planner.chain().dof());
    planner.chain().pose_jacobian(&q_tf, &mut pose)?;
    let target = task.resolve(planner.chain())?;
    let position_error = (pose.position - target.position).norm();
    let r = pose.rotation.transpose() * target.rotation;
    let angle_error = ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
    println!(
        "p_b(q(t_f))  = [{:.4}, {:.4}, {:.4}] m",
        pose.position.x, pose.position.y, pose.position.z
    );
    println!("position error    {position_error:.2e} m");
    println!("orientation error {angle_error:.2e} rad");
    Ok(())
}
