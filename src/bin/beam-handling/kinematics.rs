//! `kinematics`: kinematics of one frame at (q, q̇, q̈), printed as one JSON
//! object for checking by hand and by scripts. Keys: position [3], rotation
//! [3][3] (rows), velocity [6], acceleration [6] (classical),
//! acceleration_spatial [6], jacobian [6][n], jacobian_dot [6][n]; all
//! LOCAL_WORLD_ALIGNED (base-frame axes at the frame's origin), linear part
//! first, m / rad / s.

use crate::args::{FrameArgs, check_vector};
use crate::error::CliResult;
use beam_handling::kinematics::FrameKinematics;
use clap::Args;
use nalgebra::{Matrix6xX, Vector3};

/// Options of `kinematics`.
#[derive(Debug, Args)]
pub struct KinematicsArgs {
    #[command(flatten)]
    robot: FrameArgs,
    /// Joint positions q1,...,qn, rad (m for prismatic joints).
    #[arg(
        long,
        value_name = "Q",
        value_delimiter = ',',
        allow_hyphen_values = true,
        required = true
    )]
    q: Vec<f64>,
    /// Joint velocities, rad/s [default: zero].
    #[arg(
        long,
        value_name = "DQ",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    dq: Option<Vec<f64>>,
    /// Joint accelerations, rad/s² [default: zero].
    #[arg(
        long,
        value_name = "DDQ",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    ddq: Option<Vec<f64>>,
}

fn rows(m: &Matrix6xX<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn cat(a: &Vector3<f64>, b: &Vector3<f64>) -> Vec<f64> {
    a.iter().chain(b.iter()).copied().collect()
}

/// Run `kinematics`.
pub fn run(a: &KinematicsArgs) -> CliResult {
    let chain = a.robot.chain()?;
    let n = chain.dof();
    let zeros = vec![0.0; n];
    let dq = a.dq.as_deref().unwrap_or(&zeros);
    let ddq = a.ddq.as_deref().unwrap_or(&zeros);
    check_vector("--q", &a.q, n, "rad")?;
    check_vector("--dq", dq, n, "rad/s")?;
    check_vector("--ddq", ddq, n, "rad/s²")?;
    let mut k = FrameKinematics::new(n);
    chain.forward(&a.q, dq, ddq, &mut k)?;
    let rotation: Vec<Vec<f64>> = k
        .rotation
        .row_iter()
        .map(|r| r.iter().copied().collect())
        .collect();
    let v = serde_json::json!({
        "position": k.position.as_slice(),
        "rotation": rotation,
        "velocity": cat(&k.linear_velocity, &k.angular_velocity),
        "acceleration": cat(&k.linear_acceleration, &k.angular_acceleration),
        "acceleration_spatial": cat(&k.spatial_linear_acceleration(), &k.angular_acceleration),
        "jacobian": rows(&k.jacobian),
        "jacobian_dot": rows(&k.jacobian_dot),
    });
    println!("{v}");
    Ok(())
}
