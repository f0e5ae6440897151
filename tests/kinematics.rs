//! Kinematics: Pinocchio reference cases, finite-difference checks of every
//! derivative, the exact-π/2 Panda URDF against the authors' URDF, limits and
//! every error case.

use approx::assert_abs_diff_eq;
use beam_handling::kinematics::{
    Chain, FrameDerivatives, FrameKinematics, FrameState, JointType, KinematicsError, Limits,
    damped_least_squares, inverse_kinematics, orientation_error, orientation_error_jacobian,
};
use nalgebra::{Matrix3, Matrix3xX, Vector3, Vector6};
use serde_json::Value;

#[path = "common/data.rs"]
mod data;

const FRAMES: [&str; 2] = ["pendulum_rod", "panda_link8"];

fn reference() -> Value {
    let text = std::fs::read_to_string(data::pinocchio_kinematics()).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn rows_of(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vec_of).collect()
}

/// Max |a − b| over paired entries, asserting equal lengths.
fn max_diff(a: impl IntoIterator<Item = f64>, b: impl IntoIterator<Item = f64>) -> f64 {
    let (a, b): (Vec<f64>, Vec<f64>) = (a.into_iter().collect(), b.into_iter().collect());
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Row-major entries of a 6×n or 3×3 matrix.
fn row_major<const R: usize>(m: impl Fn(usize, usize) -> f64, cols: usize) -> Vec<f64> {
    (0..R)
        .flat_map(|i| (0..cols).map(move |j| (i, j)))
        .map(|(i, j)| m(i, j))
        .collect()
}

#[test]
fn pinocchio_reference_all_cases_both_frames() {
    let reference = reference();
    let cases = reference["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 43);
    let names = [
        "position",
        "rotation",
        "velocity",
        "acceleration_classical",
        "acceleration_spatial",
        "jacobian",
        "djacobian",
    ];
    for frame in FRAMES {
        let chain = Chain::from_urdf_file(data::authors_urdf(), "panda_link0", frame).unwrap();
        assert_eq!(chain.dof(), 7);
        let mut out = FrameKinematics::new(7);
        let mut worst = [0.0_f64; 7];
        for case in cases {
            let (q, dq, ddq) = (
                vec_of(&case["q"]),
                vec_of(&case["dq"]),
                vec_of(&case["ddq"]),
            );
            chain.forward(&q, &dq, &ddq, &mut out).unwrap();
            let r = &case["frames"][frame];
            let spatial = out.spatial_linear_acceleration();
            let flat = |v: &Value| rows_of(v).concat();
            let errs = [
                max_diff(out.position.iter().copied(), vec_of(&r["position"])),
                max_diff(
                    row_major::<3>(|i, j| out.rotation[(i, j)], 3),
                    flat(&r["rotation"]),
                ),
                max_diff(
                    out.linear_velocity
                        .iter()
                        .chain(out.angular_velocity.iter())
                        .copied(),
                    vec_of(&r["velocity"]),
                ),
                max_diff(
                    out.linear_acceleration
                        .iter()
                        .chain(out.angular_acceleration.iter())
                        .copied(),
                    vec_of(&r["acceleration_classical"]),
                ),
                max_diff(
                    spatial
                        .iter()
                        .chain(out.angular_acceleration.iter())
                        .copied(),
                    vec_of(&r["acceleration_spatial"]),
                ),
                max_diff(
                    row_major::<6>(|i, j| out.jacobian[(i, j)], 7),
                    flat(&r["jacobian"]),
                ),
                max_diff(
                    row_major::<6>(|i, j| out.jacobian_dot[(i, j)], 7),
                    flat(&r["djacobian"]),
                ),
            ];
            for (k, e) in errs.iter().enumerate() {
                assert!(
                    *e <= 1e-9,
                    "{frame}, case {}: {} differs from Pinocchio by {e:e}",
                    case["name"],
                    names[k]
                );
                worst[k] = worst[k].max(*e);
            }
            // pose_jacobian agrees with forward on what it computes.
            let mut pj = FrameKinematics::new(7);
            chain.pose_jacobian(&q, &mut pj).unwrap();
            assert_abs_diff_eq!(pj.position, out.position, epsilon = 1e-15);
            assert_abs_diff_eq!(pj.rotation, out.rotation, epsilon = 1e-15);
            assert_abs_diff_eq!(pj.jacobian, out.jacobian, epsilon = 1e-15);
            assert_eq!(pj.linear_velocity, Vector3::zeros());
            assert!(pj.jacobian_dot.iter().all(|x| *x == 0.0));
            assert_state_matches_jacobians(
                &chain.frame_state(&q, &dq, &ddq).unwrap(),
                &out,
                &dq,
                &ddq,
            );
        }
        for (k, e) in worst.iter().enumerate() {
            eprintln!("max abs error vs Pinocchio, {frame}, {}: {e:.3e}", names[k]);
        }
    }
}

// ---------------------------------------------------------------------------
// Helpers for the finite-difference checks.

/// Small deterministic generator (xorshift64*), so the tests need no crate.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }

    fn state(&mut self, n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let q = (0..n).map(|_| self.uniform(-2.5, 2.5)).collect();
        let dq = (0..n).map(|_| self.uniform(-2.5, 2.5)).collect();
        let ddq = (0..n).map(|_| self.uniform(-15.0, 15.0)).collect();
        (q, dq, ddq)
    }
}

fn kin(chain: &Chain, q: &[f64], dq: &[f64], ddq: &[f64]) -> FrameKinematics {
    let mut out = FrameKinematics::new(chain.dof());
    chain.forward(q, dq, ddq, &mut out).unwrap();
    out
}

/// x ± h e_j.
fn bump(x: &[f64], j: usize, h: f64) -> Vec<f64> {
    let mut y = x.to_vec();
    y[j] += h;
    y
}

/// Asserts |a − b| ≤ tol (1 + |b|) entrywise.
fn assert_close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: length");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * (1.0 + y.abs()),
            "{what}[{i}]: analytic {y} vs finite difference {x} (diff {:e})",
            (x - y).abs()
        );
    }
}

const H: f64 = 1e-6;
const FD_TOL: f64 = 2e-7;

/// The six rate quantities stacked: ṗ, ω, p̈, ω̇.
fn rates(k: &FrameKinematics) -> [Vector3<f64>; 4] {
    [
        k.linear_velocity,
        k.angular_velocity,
        k.linear_acceleration,
        k.angular_acceleration,
    ]
}

/// Every analytic quantity of `chain` at a state against central differences.
fn check_all_derivatives(chain: &Chain, q: &[f64], dq: &[f64], ddq: &[f64], label: &str) {
    let n = chain.dof();
    let mut out = FrameKinematics::new(n);
    let mut der = FrameDerivatives::new(n);
    chain
        .forward_with_derivatives(q, dq, ddq, &mut out, &mut der)
        .unwrap();
    assert_eq!(
        out,
        kin(chain, q, dq, ddq),
        "{label}: forward_with_derivatives changes the kinematics"
    );

    let fd = |f: &dyn Fn(f64) -> Vec<f64>| -> Vec<f64> {
        let (a, b) = (f(H), f(-H));
        a.iter().zip(&b).map(|(x, y)| (x - y) / (2.0 * H)).collect()
    };
    // Time derivatives along q(t) = q + t q̇ + ½t² q̈, q̇(t) = q̇ + t q̈.
    let at = |t: f64| -> FrameKinematics {
        let qt: Vec<f64> = (0..n)
            .map(|i| q[i] + t * dq[i] + 0.5 * t * t * ddq[i])
            .collect();
        let dqt: Vec<f64> = (0..n).map(|i| dq[i] + t * ddq[i]).collect();
        kin(chain, &qt, &dqt, ddq)
    };
    let pos_t = fd(&|t| at(t).position.iter().copied().collect());
    assert_close(
        &pos_t,
        out.linear_velocity.as_slice(),
        FD_TOL,
        &format!("{label}: ṗ = d p/dt"),
    );
    let vel_t = fd(&|t| {
        let k = at(t);
        k.linear_velocity
            .iter()
            .chain(k.angular_velocity.iter())
            .copied()
            .collect()
    });
    let acc: Vec<f64> = out
        .linear_acceleration
        .iter()
        .chain(out.angular_acceleration.iter())
        .copied()
        .collect();
    assert_close(
        &vel_t,
        &acc,
        FD_TOL,
        &format!("{label}: [p̈; ω̇] = d[ṗ; ω]/dt"),
    );
    let jac_t = fd(&|t| at(t).jacobian.as_slice().to_vec());
    assert_close(
        &jac_t,
        out.jacobian_dot.as_slice(),
        FD_TOL,
        &format!("{label}: J̇ = dJ/dt"),
    );
    // ω from the rotation: Ṙ = [ω]× R.
    let rot_t = fd(&|t| at(t).rotation.as_slice().to_vec());
    let rdot = out.angular_velocity.cross_matrix() * out.rotation;
    assert_close(
        &rot_t,
        rdot.as_slice(),
        FD_TOL,
        &format!("{label}: Ṙ = [ω]× R"),
    );

    for j in 0..n {
        // q_j: pose, Jacobian columns of p and R, and the rate derivatives.
        let kq = |h: f64| kin(chain, &bump(q, j, h), dq, ddq);
        let dp = fd(&|h| kq(h).position.as_slice().to_vec());
        let jv: Vec<f64> = (0..3).map(|r| out.jacobian[(r, j)]).collect();
        assert_close(&dp, &jv, FD_TOL, &format!("{label}: ∂p/∂q_{j} = J_v"));
        let dr = fd(&|h| kq(h).rotation.as_slice().to_vec());
        let jw = Vector3::new(
            out.jacobian[(3, j)],
            out.jacobian[(4, j)],
            out.jacobian[(5, j)],
        );
        let dr_analytic = jw.cross_matrix() * out.rotation;
        assert_close(
            &dr,
            dr_analytic.as_slice(),
            FD_TOL,
            &format!("{label}: ∂R/∂q_{j} = [J_ω]× R"),
        );
        let analytic_q = [
            der.d_linear_velocity_dq.column(j).into_owned(),
            der.d_angular_velocity_dq.column(j).into_owned(),
            der.d_linear_acceleration_dq.column(j).into_owned(),
            der.d_angular_acceleration_dq.column(j).into_owned(),
        ];
        let analytic_dq = [
            Vector3::from_column_slice(&jv),
            jw,
            der.d_linear_acceleration_ddq.column(j).into_owned(),
            der.d_angular_acceleration_ddq.column(j).into_owned(),
        ];
        let names = ["ṗ", "ω", "p̈", "ω̇"];
        for (k, name) in names.iter().enumerate() {
            let d = fd(&|h| rates(&kq(h))[k].as_slice().to_vec());
            assert_close(
                &d,
                analytic_q[k].as_slice(),
                FD_TOL,
                &format!("{label}: ∂{name}/∂q_{j}"),
            );
            let d = fd(&|h| {
                rates(&kin(chain, q, &bump(dq, j, h), ddq))[k]
                    .as_slice()
                    .to_vec()
            });
            let a: Vec<f64> = analytic_dq[k].iter().copied().collect();
            assert_close(&d, &a, FD_TOL, &format!("{label}: ∂{name}/∂q̇_{j}"));
            let d = fd(&|h| {
                rates(&kin(chain, q, dq, &bump(ddq, j, h)))[k]
                    .as_slice()
                    .to_vec()
            });
            let a: Vec<f64> = if k < 2 {
                vec![0.0; 3]
            } else {
                analytic_dq[k - 2].iter().copied().collect()
            };
            assert_close(&d, &a, FD_TOL, &format!("{label}: ∂{name}/∂q̈_{j}"));
        }
    }
}

// ---------------------------------------------------------------------------
// A synthetic chain exercising every supported joint type, unaligned axes,
// fixed joints with rotations, a base that is not the URDF root and a branch.

struct TestJoint {
    kind: &'static str,
    xyz: [f64; 3],
    rpy: [f64; 3],
    axis: [f64; 3],
}

const TEST_CHAIN: [TestJoint; 7] = [
    TestJoint {
        kind: "revolute",
        xyz: [0.1, -0.2, 0.3],
        rpy: [0.3, -0.2, 0.5],
        axis: [1.0, 2.0, -0.5],
    },
    TestJoint {
        kind: "prismatic",
        xyz: [0.0, 0.25, 0.0],
        rpy: [1.2, 0.0, -0.7],
        axis: [0.0, 1.0, 0.0],
    },
    TestJoint {
        kind: "fixed",
        xyz: [0.05, 0.0, 0.1],
        rpy: [0.0, 0.9, 0.0],
        axis: [1.0, 0.0, 0.0],
    },
    TestJoint {
        kind: "continuous",
        xyz: [0.0, 0.0, 0.2],
        rpy: [-0.4, 0.1, 2.0],
        axis: [-1.0, 0.0, 0.0],
    },
    TestJoint {
        kind: "prismatic",
        xyz: [0.3, 0.1, -0.1],
        rpy: [0.0, 0.0, 0.0],
        axis: [0.3, -0.4, 0.5],
    },
    TestJoint {
        kind: "revolute",
        xyz: [0.0, -0.15, 0.05],
        rpy: [0.7, 0.7, 0.7],
        axis: [0.0, 0.0, 1.0],
    },
    TestJoint {
        kind: "fixed",
        xyz: [0.12, 0.03, -0.04],
        rpy: [-1.0, 0.4, 0.2],
        axis: [1.0, 0.0, 0.0],
    },
];

fn test_chain_urdf() -> String {
    let mut s = String::from(
        "<robot name=\"synthetic\">\n<link name=\"world\"/><link name=\"base\"/><link name=\"side\"/>\n",
    );
    s += "<joint name=\"mount\" type=\"fixed\"><origin xyz=\"1 2 3\" rpy=\"0.1 0.2 0.3\"/><parent link=\"world\"/><child link=\"base\"/></joint>\n";
    for (i, j) in TEST_CHAIN.iter().enumerate() {
        let parent = if i == 0 {
            "base".to_string()
        } else {
            format!("l{i}")
        };
        let child = if i + 1 == TEST_CHAIN.len() {
            "tool".to_string()
        } else {
            format!("l{}", i + 1)
        };
        let limit = match j.kind {
            "revolute" | "prismatic" => {
                "<limit lower=\"-3\" upper=\"3\" velocity=\"2\" effort=\"1\"/>"
            }
            _ => "",
        };
        s += &format!(
            "<link name=\"{child}\"/><joint name=\"j{i}\" type=\"{}\"><origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/><parent link=\"{parent}\"/><child link=\"{child}\"/><axis xyz=\"{} {} {}\"/>{limit}</joint>\n",
            j.kind,
            j.xyz[0],
            j.xyz[1],
            j.xyz[2],
            j.rpy[0],
            j.rpy[1],
            j.rpy[2],
            j.axis[0],
            j.axis[1],
            j.axis[2]
        );
    }
    s += "<joint name=\"branch\" type=\"revolute\"><parent link=\"l2\"/><child link=\"side\"/><axis xyz=\"0 1 0\"/><limit lower=\"-1\" upper=\"1\" velocity=\"1\"/></joint>\n</robot>";
    s
}

/// Independent forward kinematics with nalgebra's isometries.
fn naive_pose(q: &[f64]) -> nalgebra::Isometry3<f64> {
    use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion};
    let mut t = Isometry3::identity();
    let mut k = 0;
    for j in &TEST_CHAIN {
        let origin = Isometry3::from_parts(
            Translation3::new(j.xyz[0], j.xyz[1], j.xyz[2]),
            UnitQuaternion::from_euler_angles(j.rpy[0], j.rpy[1], j.rpy[2]),
        );
        let axis = Unit::new_normalize(Vector3::from(j.axis));
        let motion = match j.kind {
            "revolute" | "continuous" => {
                k += 1;
                Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_axis_angle(&axis, q[k - 1]),
                )
            }
            "prismatic" => {
                k += 1;
                Isometry3::translation(axis.x * q[k - 1], axis.y * q[k - 1], axis.z * q[k - 1])
            }
            _ => Isometry3::identity(),
        };
        t = t * origin * motion;
    }
    t
}

#[test]
fn synthetic_chain_pose_matches_independent_implementation() {
    let chain = Chain::from_urdf_str(&test_chain_urdf(), "base", "tool").unwrap();
    assert_eq!(chain.dof(), 5);
    assert_eq!(chain.joint_names(), ["j0", "j1", "j3", "j4", "j5"]);
    use JointType::{Prismatic, Revolute};
    assert_eq!(
        chain.joint_types(),
        [Revolute, Prismatic, Revolute, Prismatic, Revolute]
    );
    let limits = chain.urdf_limits();
    assert_eq!(
        limits.position_lower,
        [-3.0, -3.0, f64::NEG_INFINITY, -3.0, -3.0]
    );
    assert_eq!(limits.position_upper, [3.0, 3.0, f64::INFINITY, 3.0, 3.0]);
    assert_eq!(limits.velocity, [2.0, 2.0, f64::INFINITY, 2.0, 2.0]);
    let mut rng = Rng(7);
    for _ in 0..20 {
        let (q, dq, ddq) = rng.state(5);
        let k = kin(&chain, &q, &dq, &ddq);
        let t = naive_pose(&q);
        assert_abs_diff_eq!(k.position, t.translation.vector, epsilon = 1e-13);
        assert_abs_diff_eq!(
            k.rotation,
            t.rotation.to_rotation_matrix().into_inner(),
            epsilon = 1e-13
        );
    }
}

/// The sweep (`Chain::frame_state`, velocities carried link to link; also
/// what `Chain::forward` reports) against the Jacobian's columns, an
/// independent derivation: [ṗ; ω] = J q̇, [p̈; ω̇] = J q̈ + J̇ q̇.
fn assert_state_matches_jacobians(s: &FrameState, k: &FrameKinematics, dq: &[f64], ddq: &[f64]) {
    let (dq, ddq) = (
        nalgebra::DVector::from_column_slice(dq),
        nalgebra::DVector::from_column_slice(ddq),
    );
    let twist = &k.jacobian * &dq;
    let accel = &k.jacobian * &ddq + &k.jacobian_dot * &dq;
    let scale = 1.0 + accel.amax();
    assert_abs_diff_eq!(s.position, k.position, epsilon = 1e-14);
    assert_abs_diff_eq!(s.rotation, k.rotation, epsilon = 1e-14);
    assert_abs_diff_eq!(
        s.linear_velocity,
        twist.fixed_rows::<3>(0).into_owned(),
        epsilon = 1e-13
    );
    assert_abs_diff_eq!(
        s.angular_velocity,
        twist.fixed_rows::<3>(3).into_owned(),
        epsilon = 1e-13
    );
    assert_abs_diff_eq!(
        s.linear_acceleration,
        accel.fixed_rows::<3>(0).into_owned(),
        epsilon = 1e-14 * scale
    );
    assert_abs_diff_eq!(
        s.angular_acceleration,
        accel.fixed_rows::<3>(3).into_owned(),
        epsilon = 1e-14 * scale
    );
    // forward reports the sweep's values.
    assert_eq!(s.linear_velocity, k.linear_velocity);
    assert_eq!(s.linear_acceleration, k.linear_acceleration);
    assert_eq!(s.angular_acceleration, k.angular_acceleration);
}

#[test]
fn frame_state_matches_the_jacobians_with_prismatic_joints_and_checks_lengths() {
    let chain = Chain::from_urdf_str(&test_chain_urdf(), "base", "tool").unwrap();
    let mut rng = Rng(5);
    for _ in 0..20 {
        let (q, dq, ddq) = rng.state(5);
        let k = kin(&chain, &q, &dq, &ddq);
        assert_state_matches_jacobians(&chain.frame_state(&q, &dq, &ddq).unwrap(), &k, &dq, &ddq);
    }
    let (q, dq, ddq) = rng.state(5);
    assert!(matches!(
        chain.frame_state(&q[..4], &dq, &ddq),
        Err(KinematicsError::WrongLength { .. })
    ));
    let mut bad = dq.clone();
    bad[2] = f64::NAN;
    assert!(matches!(
        chain.frame_state(&q, &bad, &ddq),
        Err(KinematicsError::NonFiniteInput { .. })
    ));
}

#[test]
fn derivatives_match_finite_differences_synthetic_chain() {
    let chain = Chain::from_urdf_str(&test_chain_urdf(), "base", "tool").unwrap();
    let mut rng = Rng(11);
    for i in 0..4 {
        let (q, dq, ddq) = rng.state(5);
        check_all_derivatives(&chain, &q, &dq, &ddq, &format!("synthetic #{i}"));
    }
}

#[test]
fn derivatives_match_finite_differences_panda() {
    let reference = reference();
    let cases = reference["cases"].as_array().unwrap();
    for frame in FRAMES {
        let chain = Chain::from_urdf_file(data::authors_urdf(), "panda_link0", frame).unwrap();
        for case in cases.iter().take(6) {
            let (q, dq, ddq) = (
                vec_of(&case["q"]),
                vec_of(&case["dq"]),
                vec_of(&case["ddq"]),
            );
            check_all_derivatives(&chain, &q, &dq, &ddq, &format!("{frame} {}", case["name"]));
        }
    }
    let beam = Chain::from_urdf_file(data::panda_urdf(), "panda_link0", "beam").unwrap();
    let mut rng = Rng(3);
    let (q, dq, ddq) = rng.state(7);
    check_all_derivatives(&beam, &q, &dq, &ddq, "panda_beam.urdf");
}

#[test]
fn zero_dof_chain_is_the_fixed_placement() {
    let chain = Chain::from_urdf_str(&test_chain_urdf(), "world", "base").unwrap();
    assert_eq!(chain.dof(), 0);
    let mut out = FrameKinematics::new(0);
    let mut der = FrameDerivatives::new(0);
    chain
        .forward_with_derivatives(&[], &[], &[], &mut out, &mut der)
        .unwrap();
    assert_abs_diff_eq!(out.position, Vector3::new(1.0, 2.0, 3.0), epsilon = 1e-15);
    let r = nalgebra::Rotation3::from_euler_angles(0.1, 0.2, 0.3).into_inner();
    assert_abs_diff_eq!(out.rotation, r, epsilon = 1e-15);
    assert_eq!(out.linear_velocity, Vector3::zeros());
    // Same link as base and frame: the identity.
    let chain = Chain::from_urdf_str(&test_chain_urdf(), "l3", "l3").unwrap();
    chain.pose_jacobian(&[], &mut out).unwrap();
    assert_eq!(out.rotation, Matrix3::identity());
    assert_eq!(out.position, Vector3::zeros());
}

// ---------------------------------------------------------------------------
// robots/panda_beam.urdf (exact π/2) against the authors' URDF (π/2 ≈ 1.57075).

/// Angle of the rotation taking `a` to `b`, rad (accurate for small angles:
/// ‖a − b‖_F = 2√2 sin(θ/2)).
fn rotation_angle(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    2.0 * ((a - b).norm() / (2.0 * std::f64::consts::SQRT_2))
        .min(1.0)
        .asin()
}

/// The authors' rounding: δ = π/2 − 1.57075 on six joint rpy angles and the beam
/// roll, and 1.5 δ on the beam yaw (2.356125 for 3π/4).
const DELTA: f64 = std::f64::consts::FRAC_PI_2 - 1.57075;

/// First-order bounds on the pose difference: rotation ≤ Σ angle errors;
/// position ≤ Σ_k δ |lever arm of placement k|, with the lever arm of joint k's
/// rounded rpy bounded by the summed link offsets from joint k to the flange
/// (0.98626 + 0.67026 + 0.58776 + 0.195 + 0.195 + 0.107 = 2.74154 m).
const ROT_BOUND_FLANGE: f64 = 6.0 * DELTA * 1.001;
const ROT_BOUND_BEAM: f64 = 8.5 * DELTA * 1.001;
const POS_BOUND: f64 = 2.74154 * DELTA * 1.001;

#[test]
fn panda_beam_urdf_differs_from_authors_only_by_their_rounded_half_pi() {
    let ours = std::fs::read_to_string(data::panda_urdf()).unwrap();
    let authors = std::fs::read_to_string(data::authors_urdf()).unwrap();
    // With the authors' rounding undone, the two URDFs agree to rounding error.
    let authors_exact = authors
        .replace("1.57075", "1.5707963267948966")
        .replace("2.356125", "2.356194490192345");
    let mut rng = Rng(5);
    let limits = Limits::panda();
    let mut worst = [0.0_f64; 4];
    for (ours_frame, their_frame, rot_bound) in [
        ("beam", "pendulum_rod", ROT_BOUND_BEAM),
        ("panda_link8", "panda_link8", ROT_BOUND_FLANGE),
    ] {
        let a = Chain::from_urdf_str(&ours, "panda_link0", ours_frame).unwrap();
        let b = Chain::from_urdf_str(&authors, "panda_link0", their_frame).unwrap();
        let c = Chain::from_urdf_str(&authors_exact, "panda_link0", their_frame).unwrap();
        assert_eq!(a.joint_names(), b.joint_names());
        for _ in 0..200 {
            let q: Vec<f64> = (0..7)
                .map(|j| rng.uniform(limits.position_lower[j], limits.position_upper[j]))
                .collect();
            let (ka, kb, kc) = (
                kin(&a, &q, &[0.0; 7], &[0.0; 7]),
                kin(&b, &q, &[0.0; 7], &[0.0; 7]),
                kin(&c, &q, &[0.0; 7], &[0.0; 7]),
            );
            assert_abs_diff_eq!(ka.position, kc.position, epsilon = 1e-14);
            assert_abs_diff_eq!(ka.rotation, kc.rotation, epsilon = 1e-14);
            let dp = (ka.position - kb.position).norm();
            let dr = rotation_angle(&ka.rotation, &kb.rotation);
            assert!(
                dp <= POS_BOUND,
                "{ours_frame}: position differs by {dp:e} m > bound {POS_BOUND:e}"
            );
            assert!(
                dr <= rot_bound,
                "{ours_frame}: rotation differs by {dr:e} rad > bound {rot_bound:e}"
            );
            let k = if ours_frame == "beam" { 0 } else { 2 };
            worst[k] = worst[k].max(dp);
            worst[k + 1] = worst[k + 1].max(dr);
        }
    }
    // The rounding is visible (the bound is not vacuous).
    assert!(
        worst[1] > 0.3 * ROT_BOUND_BEAM && worst[0] > 0.1 * POS_BOUND,
        "{worst:?}"
    );
    eprintln!(
        "panda_beam.urdf vs authors' URDF (δ = {DELTA:.4e} rad): beam {:.3e} m / {:.3e} rad, flange {:.3e} m / {:.3e} rad; bounds {POS_BOUND:.3e} m, {ROT_BOUND_BEAM:.3e} / {ROT_BOUND_FLANGE:.3e} rad",
        worst[0], worst[1], worst[2], worst[3]
    );
}

#[test]
fn panda_beam_urdf_limits_and_named_orientations() {
    let chain = Chain::from_urdf_file(data::panda_urdf(), "panda_link0", "beam").unwrap();
    let names: Vec<String> = (1..=7).map(|i| format!("panda_joint{i}")).collect();
    assert_eq!(chain.joint_names(), names.as_slice());
    let from_urdf = chain.urdf_limits();
    let panda = Limits::panda();
    assert_eq!(from_urdf.position_lower, panda.position_lower);
    assert_eq!(from_urdf.position_upper, panda.position_upper);
    assert_eq!(from_urdf.velocity, panda.velocity);
    assert!(from_urdf.acceleration.iter().all(|a| *a == f64::INFINITY));
    // The paper's start poses: x_b along +X0 / +Z0 / −Z0, z_b = −Y0, exactly up
    // to rounding with exact π/2.
    use std::f64::consts::PI;
    let q_o1 = [
        -PI / 2.0,
        -PI / 6.0,
        0.0,
        -2.0 * PI / 3.0,
        0.0,
        PI / 2.0,
        PI / 4.0,
    ];
    for (q4, x_b) in [
        (0.0, Vector3::x()),
        (PI / 2.0, Vector3::z()),
        (-PI / 2.0, -Vector3::z()),
    ] {
        let mut q = q_o1;
        q[4] = q4;
        let mut out = FrameKinematics::new(7);
        chain.pose_jacobian(&q, &mut out).unwrap();
        assert_abs_diff_eq!(out.rotation.column(0).into_owned(), x_b, epsilon = 1e-14);
        assert_abs_diff_eq!(
            out.rotation.column(2).into_owned(),
            -Vector3::y(),
            epsilon = 1e-14
        );
    }
}

// ---------------------------------------------------------------------------
// Orientation error.

#[test]
fn orientation_error_values() {
    let rf = nalgebra::Rotation3::from_euler_angles(0.3, -0.5, 1.1).into_inner();
    assert_abs_diff_eq!(
        orientation_error(&rf, &rf),
        Vector3::zeros(),
        epsilon = 1e-15
    );
    // R = Rot(n, θ) R_f gives e_O = sin θ n (sign convention ½ Σ r_f,i × r_i).
    let n = nalgebra::Unit::new_normalize(Vector3::new(1.0, -2.0, 0.5));
    for theta in [1e-3, 0.2, 1.3] {
        let r = nalgebra::Rotation3::from_axis_angle(&n, theta).into_inner() * rf;
        assert_abs_diff_eq!(
            orientation_error(&r, &rf),
            n.into_inner() * theta.sin(),
            epsilon = 1e-14
        );
        assert_abs_diff_eq!(
            orientation_error(&rf, &r),
            -n.into_inner() * theta.sin(),
            epsilon = 1e-14
        );
    }
}

#[test]
fn orientation_error_jacobian_matches_finite_differences() {
    let chain = Chain::from_urdf_file(data::panda_urdf(), "panda_link0", "beam").unwrap();
    let mut rng = Rng(13);
    let mut out = FrameKinematics::new(7);
    // A wrong-width buffer is resized.
    let mut jac = Matrix3xX::zeros(2);
    for _ in 0..5 {
        let (q, _, _) = rng.state(7);
        let (qf, _, _) = rng.state(7);
        chain.pose_jacobian(&qf, &mut out).unwrap();
        let rf = out.rotation;
        chain.pose_jacobian(&q, &mut out).unwrap();
        let jw = out.jacobian.fixed_rows::<3>(3);
        orientation_error_jacobian(&out.rotation, &rf, &jw, &mut jac);
        assert_eq!(jac.ncols(), 7);
        for j in 0..7 {
            let e = |h: f64| {
                let mut k = FrameKinematics::new(7);
                chain.pose_jacobian(&bump(&q, j, h), &mut k).unwrap();
                orientation_error(&k.rotation, &rf)
            };
            let fd = (e(H) - e(-H)) / (2.0 * H);
            assert_close(
                fd.as_slice(),
                jac.column(j).as_slice(),
                FD_TOL,
                &format!("∂e_O/∂q_{j}"),
            );
        }
    }
}

// ---------------------------------------------------------------------------
// Damped least squares and inverse kinematics.

/// Jᵀ(JJᵀ + λ²I)⁻¹ x, with a general dense inverse (independent of the
/// library's Cholesky-based evaluation).
fn dense_dls(
    jac: &nalgebra::DMatrix<f64>,
    x: &nalgebra::DVector<f64>,
    lambda: f64,
) -> nalgebra::DVector<f64> {
    let m = jac * jac.transpose() + nalgebra::DMatrix::identity(6, 6) * (lambda * lambda);
    jac.transpose() * m.try_inverse().unwrap() * x
}

#[test]
fn damped_least_squares_matches_the_closed_form() {
    let chain = Chain::from_urdf_file(data::panda_urdf(), "panda_link0", "beam").unwrap();
    let mut rng = Rng(29);
    let mut out = FrameKinematics::new(7);
    for _ in 0..5 {
        let (q, z, _) = rng.state(7);
        chain.pose_jacobian(&q, &mut out).unwrap();
        let jac = nalgebra::DMatrix::from_iterator(6, 7, out.jacobian.iter().cloned());
        let e = Vector6::from_fn(|_, _| rng.uniform(-1.0, 1.0));
        let (ed, zd) = (
            nalgebra::DVector::from_column_slice(e.as_slice()),
            nalgebra::DVector::from_column_slice(&z),
        );
        for lambda in [0.0, 1e-3, 0.3] {
            let mut dq = vec![0.0; 7];
            damped_least_squares(&out.jacobian, &e, lambda, None, &mut dq).unwrap();
            let want = dense_dls(&jac, &ed, lambda);
            assert_close(&dq, want.as_slice(), 1e-9, &format!("J⁺_λ e, λ = {lambda}"));
            // With a null-space vector: z + J⁺_λ(e − J z).
            damped_least_squares(&out.jacobian, &e, lambda, Some(&z), &mut dq).unwrap();
            let want = &zd + dense_dls(&jac, &(&ed - &jac * &zd), lambda);
            assert_close(&dq, want.as_slice(), 1e-9, &format!("with z, λ = {lambda}"));
            if lambda == 0.0 {
                // Undamped: the task is met exactly and Δq − z has no
                // null-space component (the step closest to z that meets it).
                let dqv = nalgebra::DVector::from_column_slice(&dq);
                let task = &jac * &dqv;
                assert_close(task.as_slice(), e.as_slice(), 1e-10, "J Δq = e");
                let pinv = jac.clone().pseudo_inverse(1e-12).unwrap();
                let null = (nalgebra::DMatrix::identity(7, 7) - &pinv * &jac) * (&dqv - &zd);
                assert!(null.norm() < 1e-10, "(I − J⁺J)(Δq − z) = {null}");
            }
        }
    }
    // Near a singularity (one row scaled to 1e-6) the undamped step blows up
    // and the damped one stays bounded: ‖Δq‖ ≤ ‖e‖/(2λ).
    let mut jac = out.jacobian.clone();
    jac.row_mut(5).scale_mut(1e-6);
    let e = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let norm = |lambda: f64| {
        let mut dq = vec![0.0; 7];
        damped_least_squares(&jac, &e, lambda, None, &mut dq).unwrap();
        dq.iter().map(|x| x * x).sum::<f64>().sqrt()
    };
    assert!(norm(0.0) > 1e3, "undamped ‖Δq‖ = {}", norm(0.0));
    let lambda = 1e-2;
    assert!(
        norm(lambda) <= 1.0 / (2.0 * lambda) + 1e-9,
        "‖Δq‖ = {}",
        norm(lambda)
    );
}

#[test]
fn damped_least_squares_errors() {
    let jac = nalgebra::Matrix6xX::<f64>::zeros(3);
    let e = Vector6::repeat(1.0);
    let mut out = vec![0.0; 3];
    // λ = 0 with a singular J: JJᵀ cannot be factorised.
    let err = damped_least_squares(&jac, &e, 0.0, None, &mut out).unwrap_err();
    assert!(
        matches!(err, KinematicsError::NotPositiveDefinite { damping } if damping == 0.0),
        "{err}"
    );
    // Any λ > 0 makes it definite: the zero Jacobian gives Δq = 0 (+ z).
    damped_least_squares(&jac, &e, 1e-3, Some(&[1.0, 2.0, 3.0]), &mut out).unwrap();
    assert_eq!(out, vec![1.0, 2.0, 3.0]);
    for bad in [-1e-3, f64::NAN, f64::INFINITY] {
        let err = damped_least_squares(&jac, &e, bad, None, &mut out).unwrap_err();
        assert!(
            matches!(err, KinematicsError::InvalidDamping { .. }),
            "{err}"
        );
    }
    let err = damped_least_squares(&jac, &e, 1e-3, None, &mut [0.0; 2]).unwrap_err();
    assert!(
        matches!(
            err,
            KinematicsError::WrongLength {
                expected: 3,
                got: 2,
                ..
            }
        ),
        "{err}"
    );
    let err = damped_least_squares(&jac, &e, 1e-3, Some(&[0.0; 4]), &mut out).unwrap_err();
    assert!(
        matches!(
            err,
            KinematicsError::WrongLength {
                expected: 3,
                got: 4,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn inverse_kinematics_reaches_forward_kinematics_poses() {
    let chain = Chain::from_urdf_file(data::panda_urdf(), "panda_link0", "beam").unwrap();
    let limits = Limits::panda();
    let (lo, hi) = (&limits.position_lower, &limits.position_upper);
    let mut rng = Rng(31);
    let mut fk = FrameKinematics::new(7);
    for _ in 0..5 {
        // A pose of a configuration well inside the limits, from a start 0.2 rad away.
        let q_true: Vec<f64> = (0..7)
            .map(|j| {
                let margin = 0.25 * (hi[j] - lo[j]);
                rng.uniform(lo[j] + margin, hi[j] - margin)
            })
            .collect();
        let q_start: Vec<f64> = q_true.iter().map(|q| q + rng.uniform(-0.2, 0.2)).collect();
        chain.pose_jacobian(&q_true, &mut fk).unwrap();
        let (p_f, r_f) = (fk.position, fk.rotation);
        let q = inverse_kinematics(&chain, &q_start, &p_f, &r_f, lo, hi).unwrap();
        chain.pose_jacobian(&q, &mut fk).unwrap();
        assert!((fk.position - p_f).norm() < 1e-9);
        assert!(orientation_error(&fk.rotation, &r_f).norm() < 1e-9);
        assert!((0..7).all(|j| q[j] >= lo[j] && q[j] <= hi[j]));
    }
}

#[test]
fn inverse_kinematics_errors() {
    let chain = Chain::from_urdf_file(data::panda_urdf(), "panda_link0", "beam").unwrap();
    let limits = Limits::panda();
    let (lo, hi) = (&limits.position_lower, &limits.position_upper);
    let q0 = [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8];
    let mut fk = FrameKinematics::new(7);
    chain.pose_jacobian(&q0, &mut fk).unwrap();
    let (p0, r0) = (fk.position, fk.rotation);
    // 3 m away: unreachable.
    let far = p0 + Vector3::new(3.0, 0.0, 0.0);
    let err = inverse_kinematics(&chain, &q0, &far, &r0, lo, hi).unwrap_err();
    match err {
        KinematicsError::UnreachablePose {
            position_error,
            orientation_error: _,
        } => assert!(position_error > 1.0, "{position_error}"),
        e => panic!("expected UnreachablePose, got {e}"),
    }
    // 10 cm away but every joint boxed to q0 ± 0.01 rad: outside the limits.
    let lo_box: Vec<f64> = q0.iter().map(|q| q - 0.01).collect();
    let hi_box: Vec<f64> = q0.iter().map(|q| q + 0.01).collect();
    let near = p0 + Vector3::new(0.1, 0.0, 0.0);
    let err = inverse_kinematics(&chain, &q0, &near, &r0, &lo_box, &hi_box).unwrap_err();
    match err {
        KinematicsError::OutsideJointLimits {
            joint,
            value,
            lower,
            upper,
        } => {
            assert_eq!((lower, upper), (lo_box[joint], hi_box[joint]));
            assert!(
                !(lower..=upper).contains(&value),
                "{value} in [{lower}, {upper}]"
            );
        }
        e => panic!("expected OutsideJointLimits, got {e}"),
    }
    // Malformed arguments.
    let err = inverse_kinematics(&chain, &q0[..6], &p0, &r0, lo, hi).unwrap_err();
    assert!(
        matches!(
            err,
            KinematicsError::WrongLength {
                expected: 7,
                got: 6,
                ..
            }
        ),
        "{err}"
    );
    let err = inverse_kinematics(&chain, &q0, &p0, &r0, &lo[..6], hi).unwrap_err();
    assert!(matches!(err, KinematicsError::WrongLength { .. }), "{err}");
    let mut swapped = lo.clone();
    swapped[3] = hi[3] + 1.0;
    let err = inverse_kinematics(&chain, &q0, &p0, &r0, &swapped, hi).unwrap_err();
    assert!(
        matches!(err, KinematicsError::InvalidLimits { joint: 3, .. }),
        "{err}"
    );
    let mut nan_target = p0;
    nan_target[1] = f64::NAN;
    let err = inverse_kinematics(&chain, &q0, &nan_target, &r0, lo, hi).unwrap_err();
    assert!(
        matches!(err, KinematicsError::NonFiniteInput { index: 1, .. }),
        "{err}"
    );
}

// ---------------------------------------------------------------------------
// Limits.

#[test]
fn limits_panda_and_validation() {
    let p = Limits::panda();
    assert_eq!(p.dof(), 7);
    assert_eq!(p.position_lower[3], -3.0718);
    assert_eq!(p.position_upper[5], 3.7525);
    assert_eq!(p.velocity, [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]);
    assert_eq!(p.acceleration, [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]);
    assert_eq!(
        p.jerk,
        [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]
    );
    // panda() passes its own validation.
    let again = Limits::new(
        p.position_lower.clone(),
        p.position_upper.clone(),
        p.velocity.clone(),
        p.acceleration.clone(),
        p.jerk.clone(),
    )
    .unwrap();
    assert_eq!(again, p);
    let ok = |lo: f64, hi: f64, v: f64, a: f64, j: f64| {
        Limits::new(vec![lo], vec![hi], vec![v], vec![a], vec![j])
    };
    assert!(
        ok(
            f64::NEG_INFINITY,
            f64::INFINITY,
            1.0,
            f64::INFINITY,
            f64::INFINITY
        )
        .is_ok()
    );
    for bad in [
        ok(1.0, 1.0, 1.0, 1.0, 1.0),
        ok(2.0, 1.0, 1.0, 1.0, 1.0),
        ok(f64::NAN, 1.0, 1.0, 1.0, 1.0),
        ok(0.0, f64::NAN, 1.0, 1.0, 1.0),
        ok(f64::INFINITY, f64::INFINITY, 1.0, 1.0, 1.0),
        ok(0.0, 1.0, 0.0, 1.0, 1.0),
        ok(0.0, 1.0, 1.0, -1.0, 1.0),
        ok(0.0, 1.0, 1.0, 1.0, f64::NAN),
    ] {
        assert!(
            matches!(bad, Err(KinematicsError::InvalidLimits { joint: 0, .. })),
            "{bad:?}"
        );
    }
    let wrong_len = Limits::new(
        vec![0.0; 2],
        vec![1.0; 2],
        vec![1.0; 2],
        vec![1.0; 1],
        vec![1.0; 2],
    );
    assert!(matches!(
        wrong_len,
        Err(KinematicsError::WrongLength {
            expected: 2,
            got: 1,
            ..
        })
    ));
    let replaced = p
        .clone()
        .with_acceleration_and_jerk(vec![1.0; 7], vec![2.0; 7])
        .unwrap();
    assert_eq!(replaced.acceleration, vec![1.0; 7]);
    assert_eq!(replaced.position_lower, p.position_lower);
    assert!(matches!(
        p.with_acceleration_and_jerk(vec![1.0; 7], vec![0.0; 7]),
        Err(KinematicsError::InvalidLimits { joint: 0, .. })
    ));
}

// ---------------------------------------------------------------------------
// Error cases.

/// A two-joint URDF with `joint2` replaced by the given XML.
fn urdf_with(joint2: &str) -> String {
    format!(
        r#"<robot name="t"><link name="a"/><link name="b"/><link name="c"/>
        <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" velocity="1"/></joint>
        {joint2}</robot>"#
    )
}

fn load(joint2: &str) -> Result<Chain, KinematicsError> {
    Chain::from_urdf_str(&urdf_with(joint2), "a", "c")
}

fn joint2(kind: &str, extra: &str) -> String {
    format!(r#"<joint name="j2" type="{kind}"><parent link="b"/><child link="c"/>{extra}</joint>"#)
}

#[test]
fn loading_errors() {
    let err = Chain::from_urdf_file("/nonexistent/robot.urdf", "a", "b").unwrap_err();
    assert!(matches!(err, KinematicsError::Io { .. }), "{err}");
    assert!(err.to_string().contains("/nonexistent/robot.urdf"));
    let err = Chain::from_urdf_str("<robot><link name=", "a", "b").unwrap_err();
    assert!(matches!(err, KinematicsError::Parse(_)), "{err}");
    let ok = joint2(
        "revolute",
        r#"<axis xyz="0 1 0"/><limit lower="-1" upper="1" velocity="1"/>"#,
    );
    assert_eq!(load(&ok).unwrap().dof(), 2);
    let err = Chain::from_urdf_str(&urdf_with(&ok), "a", "nope").unwrap_err();
    assert!(
        matches!(&err, KinematicsError::UnknownLink { name, known } if name == "nope" && known.contains('b')),
        "{err}"
    );
    let err = Chain::from_urdf_str(&urdf_with(&ok), "nope", "c").unwrap_err();
    assert!(
        matches!(&err, KinematicsError::UnknownLink { name, .. } if name == "nope"),
        "{err}"
    );
    let err = Chain::from_urdf_str(&urdf_with(&ok), "c", "a").unwrap_err();
    assert!(matches!(err, KinematicsError::Unreachable { .. }), "{err}");
    for kind in ["floating", "planar"] {
        let err = load(&joint2(kind, "")).unwrap_err();
        assert!(
            matches!(&err, KinematicsError::UnsupportedJoint { joint, kind: k } if joint == "j2" && k == kind),
            "{err}"
        );
    }
    let mimic = joint2(
        "revolute",
        r#"<axis xyz="0 1 0"/><limit lower="-1" upper="1" velocity="1"/><mimic joint="j1"/>"#,
    );
    assert!(matches!(
        load(&mimic),
        Err(KinematicsError::UnsupportedJoint { .. })
    ));
    for (extra, what) in [
        (r#"<origin xyz="0 nan 0"/>"#, "origin xyz"),
        (r#"<origin rpy="inf 0 0"/>"#, "origin rpy"),
        (r#"<axis xyz="0 NaN 1"/>"#, "axis"),
        (
            r#"<axis xyz="0 0 1"/><limit lower="nan" upper="1" velocity="1"/>"#,
            "limit lower",
        ),
    ] {
        let err = load(&joint2("revolute", extra)).unwrap_err();
        assert!(
            matches!(&err, KinematicsError::NonFinite { joint, what: w } if joint == "j2" && w == what),
            "{extra}: {err}"
        );
    }
    // Non-finite numbers are also caught on fixed joints.
    let err = load(&joint2("fixed", r#"<origin xyz="0 0 inf"/>"#)).unwrap_err();
    assert!(matches!(err, KinematicsError::NonFinite { .. }), "{err}");
    let err = load(&joint2(
        "prismatic",
        r#"<axis xyz="0 0 0"/><limit lower="-1" upper="1" velocity="1"/>"#,
    ))
    .unwrap_err();
    assert!(
        matches!(&err, KinematicsError::ZeroAxis { joint } if joint == "j2"),
        "{err}"
    );
    let err = load(&joint2(
        "revolute",
        r#"<limit lower="1" upper="-1" velocity="1"/>"#,
    ))
    .unwrap_err();
    assert!(
        matches!(err, KinematicsError::InvalidLimits { joint: 1, .. }),
        "{err}"
    );
    let err = load(&joint2(
        "revolute",
        r#"<limit lower="-1" upper="1" velocity="-1"/>"#,
    ))
    .unwrap_err();
    assert!(
        matches!(err, KinematicsError::InvalidLimits { joint: 1, .. }),
        "{err}"
    );
    // Two parents for one link, and a cycle.
    let twice = format!(
        "{}{}",
        joint2("fixed", ""),
        r#"<joint name="j3" type="fixed"><parent link="a"/><child link="c"/></joint>"#
    );
    assert!(matches!(load(&twice), Err(KinematicsError::NotATree(_))));
    let cycle = r#"<robot name="t"><link name="a"/><link name="b"/><link name="r"/>
        <joint name="x" type="fixed"><parent link="a"/><child link="b"/></joint>
        <joint name="y" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#;
    assert!(matches!(
        Chain::from_urdf_str(cycle, "r", "b"),
        Err(KinematicsError::NotATree(_))
    ));
}

#[test]
fn evaluation_errors() {
    let chain = Chain::from_urdf_file(data::panda_urdf(), "panda_link0", "beam").unwrap();
    let z = [0.0; 7];
    let mut out = FrameKinematics::new(7);
    let mut der = FrameDerivatives::new(7);
    for (q, dq, ddq, what) in [
        (&z[..6], &z[..], &z[..], "q"),
        (&z[..], &[0.0; 8][..], &z[..], "dq"),
        (&z[..], &z[..], &[][..], "ddq"),
    ] {
        let err = chain.forward(q, dq, ddq, &mut out).unwrap_err();
        assert!(
            matches!(&err, KinematicsError::WrongLength { what: w, expected: 7, .. } if w == what),
            "{err}"
        );
        let err = chain
            .forward_with_derivatives(q, dq, ddq, &mut out, &mut der)
            .unwrap_err();
        assert!(matches!(err, KinematicsError::WrongLength { .. }), "{err}");
    }
    let err = chain.pose_jacobian(&z[..3], &mut out).unwrap_err();
    assert!(
        matches!(
            err,
            KinematicsError::WrongLength {
                expected: 7,
                got: 3,
                ..
            }
        ),
        "{err}"
    );
    let mut bad = z;
    bad[4] = f64::NAN;
    let err = chain.forward(&bad, &z, &z, &mut out).unwrap_err();
    assert!(
        matches!(&err, KinematicsError::NonFiniteInput { what, index: 4 } if what == "q"),
        "{err}"
    );
    bad[4] = f64::INFINITY;
    let err = chain.forward(&z, &bad, &z, &mut out).unwrap_err();
    assert!(
        matches!(&err, KinematicsError::NonFiniteInput { what, index: 4 } if what == "dq"),
        "{err}"
    );
    let err = chain
        .forward_with_derivatives(&z, &z, &bad, &mut out, &mut der)
        .unwrap_err();
    assert!(
        matches!(&err, KinematicsError::NonFiniteInput { what, .. } if what == "ddq"),
        "{err}"
    );
    assert!(matches!(
        chain.pose_jacobian(&bad, &mut out),
        Err(KinematicsError::NonFiniteInput { .. })
    ));
    let err = chain
        .forward(&z, &z, &z, &mut FrameKinematics::new(6))
        .unwrap_err();
    assert!(
        matches!(
            err,
            KinematicsError::WrongOutputSize {
                expected: 7,
                got: 6,
                ..
            }
        ),
        "{err}"
    );
    let err = chain
        .pose_jacobian(&z, &mut FrameKinematics::new(8))
        .unwrap_err();
    assert!(
        matches!(err, KinematicsError::WrongOutputSize { .. }),
        "{err}"
    );
    let err = chain
        .forward_with_derivatives(&z, &z, &z, &mut out, &mut FrameDerivatives::new(5))
        .unwrap_err();
    assert!(
        matches!(
            err,
            KinematicsError::WrongOutputSize {
                expected: 7,
                got: 5,
                ..
            }
        ),
        "{err}"
    );
    // A failed call leaves a usable buffer behind.
    chain.forward(&z, &z, &z, &mut out).unwrap();
}
