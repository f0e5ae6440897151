//! Limit checks and CSV export of 1 kHz joint trajectories.
#![allow(clippy::needless_range_loop)] // index loops mirror the math (joint j, sample k)

use approx::{assert_abs_diff_eq, assert_relative_eq};
use beam_handling::execution::{JointTrajectory, LimitKind, LimitViolation, TrajectoryError};
use beam_handling::kinematics::Limits;
use nalgebra::DMatrix;
use std::f64::consts::PI;
#[path = "common/scratch.rs"]
mod scratch;

const DT: f64 = 1e-3;

/// Franka Panda datasheet limits, written out so that this file does not
/// depend on the kinematics module's constructor.
fn panda() -> Limits {
    Limits {
        position_lower: vec![
            -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
        ],
        position_upper: vec![2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
        velocity: vec![2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61],
        acceleration: vec![15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0],
        jerk: vec![7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0],
    }
}

const Q0: [f64; 7] = [
    -PI / 2.0,
    -PI / 6.0,
    0.0,
    -2.0 * PI / 3.0,
    -PI / 2.0,
    PI / 2.0,
    PI / 4.0,
];

/// Rest-to-rest motion: q̈_j(t) = A_j sin(2πt/T) on [0, T), held per ms, so
/// that max q̇_j = A_j T/π and the jerk steps stay near 2πA_j/T.
fn sine_motion(amp: &[f64; 7], t_total: f64) -> JointTrajectory {
    let m = (t_total / DT).round() as usize;
    let mut a = DMatrix::zeros(m, 7);
    for k in 0..m {
        let s = (2.0 * PI * k as f64 * DT / t_total).sin();
        for j in 0..7 {
            a[(k, j)] = amp[j] * s;
        }
    }
    JointTrajectory::from_accelerations(DT, &Q0, &[0.0; 7], &a).unwrap()
}

const AMP: [f64; 7] = [2.0, 1.5, 2.5, 3.0, 1.0, 2.0, 1.0];

/// Push the held acceleration of joint `j` to `peak` (either sign) at sample
/// `k` with 3 rad/s² ramps on both sides, so that the jerk steps stay near
/// 3000 rad/s³ (below every Panda jerk limit) and only the acceleration is violated.
fn spike(t: &mut JointTrajectory, j: usize, k: usize, peak: f64) {
    let s = peak.signum();
    for i in 0..k.min(t.len() - 1 - k) {
        let v = peak - s * 3.0 * i as f64;
        let mut changed = false;
        for row in [k - i, k + i] {
            if s * (v - t.acceleration[(row, j)]) > 0.0 {
                t.acceleration[(row, j)] = v;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
}

fn violation(e: TrajectoryError) -> (usize, f64, LimitKind, f64, f64, f64, f64, usize) {
    match e {
        TrajectoryError::LimitViolation(LimitViolation {
            joint,
            time,
            kind,
            value,
            limit,
            excess,
            first_time,
            count,
        }) => (joint, time, kind, value, limit, excess, first_time, count),
        other => panic!("expected a limit violation, got {other}"),
    }
}

#[test]
fn clean_trajectory_passes_with_expected_usage() {
    let t = sine_motion(&AMP, 1.0);
    assert_eq!(t.len(), 1001);
    assert!(
        t.integration_defect() < 1e-12,
        "defect {}",
        t.integration_defect()
    );
    let usage = t
        .check_limits(&panda())
        .expect("a slow sine motion is feasible");
    let lim = panda();
    for j in 0..7 {
        // Held sine samples: max |q̈| = A (sin(π/2) is sampled at k = 250).
        assert_relative_eq!(
            usage.acceleration[j],
            AMP[j] / lim.acceleration[j],
            max_relative = 1e-9
        );
        // max q̇ = Σ_k a_k dt ≈ A T/π (exactly the Riemann sum at k = 500).
        assert_relative_eq!(
            usage.velocity[j],
            AMP[j] / PI / lim.velocity[j],
            max_relative = 1e-5
        );
        // Largest jerk step is the first one, A sin(2π dt/T)/dt ≈ 2πA.
        let j_max = AMP[j] * (2.0 * PI * DT).sin() / DT;
        assert_relative_eq!(usage.jerk[j], j_max / lim.jerk[j], max_relative = 1e-9);
        let (lo, hi) = (lim.position_lower[j], lim.position_upper[j]);
        let expect = (0..t.len())
            .map(|k| (t.position[(k, j)] - 0.5 * (lo + hi)).abs() / (0.5 * (hi - lo)))
            .fold(0.0, f64::max);
        assert_relative_eq!(usage.position[j], expect, max_relative = 1e-12);
    }
    // Rest to rest: the last velocity is zero to round-off.
    assert_abs_diff_eq!(t.velocity[(1000, 3)], 0.0, epsilon = 1e-12);
    let (_, _, worst) = usage.worst();
    assert!(worst < 1.0);
}

#[test]
fn velocity_violation_names_joint_time_and_excess() {
    // Joint 4 (index 4, limit 2.61): A = 9 gives max q̇ ≈ 9/π = 2.8648 at t = 0.5 s.
    let mut amp = AMP;
    amp[4] = 9.0;
    let t = sine_motion(&amp, 1.0);
    let peak = t.velocity.column(4).amax();
    let (joint, time, kind, value, limit, excess, first, count) =
        violation(t.check_limits(&panda()).unwrap_err());
    assert_eq!(kind, LimitKind::Velocity);
    assert_eq!(joint, 4);
    assert_abs_diff_eq!(time, 0.5, epsilon = 1e-12);
    assert_relative_eq!(value, peak, max_relative = 1e-15);
    assert_relative_eq!(value, 9.0 / PI, max_relative = 1e-5);
    assert_eq!(limit, 2.61);
    assert_relative_eq!(excess, peak - 2.61, max_relative = 1e-12);
    // The first sample above the limit: Σ a dt > 2.61 ⇔ (1 − cos(2πt))·9/(2π) > 2.61.
    let t_first = (0..t.len())
        .find(|&k| t.velocity[(k, 4)] > 2.61)
        .map(|k| k as f64 * DT)
        .unwrap();
    assert_abs_diff_eq!(first, t_first, epsilon = 1e-12);
    assert_abs_diff_eq!(
        t_first,
        (1.0 - 2.0 * PI * 2.61 / 9.0).acos() / (2.0 * PI),
        epsilon = 2e-3
    );
    assert_eq!(
        count,
        (0..t.len()).filter(|&k| t.velocity[(k, 4)] > 2.61).count()
    );
}

#[test]
fn position_violation_at_lower_bound() {
    // Joint 3 starts at −2π/3 = −2.094; a −8 rad/s² push makes it pass −3.0718.
    let mut amp = AMP;
    amp[3] = -8.0;
    let t = sine_motion(&amp, 1.0);
    let (joint, time, kind, value, limit, excess, _, _) =
        violation(t.check_limits(&panda()).unwrap_err());
    assert_eq!((joint, kind), (3, LimitKind::Position));
    assert_eq!(limit, -3.0718);
    let k_min = (0..t.len())
        .min_by(|&a, &b| t.position[(a, 3)].total_cmp(&t.position[(b, 3)]))
        .unwrap();
    assert_abs_diff_eq!(time, k_min as f64 * DT, epsilon = 1e-12);
    assert_eq!(value, t.position[(k_min, 3)]);
    assert_relative_eq!(excess, -3.0718 - value, max_relative = 1e-12);
    assert!(excess > 0.0);
}

#[test]
fn acceleration_violation_on_the_held_samples() {
    let mut t = sine_motion(&AMP, 1.0);
    // Joint 1 (limit 7.5 rad/s²) reaches 7.6 at t = 0.3 s, on one held sample.
    spike(&mut t, 1, 300, 7.6);
    let (joint, time, kind, value, limit, excess, _, count) =
        violation(t.check_limits(&panda()).unwrap_err());
    assert_eq!((joint, kind, count), (1, LimitKind::Acceleration, 1));
    assert_abs_diff_eq!(time, 0.3, epsilon = 1e-12);
    assert_eq!((value, limit), (7.6, 7.5));
    assert_relative_eq!(excess, 0.1, max_relative = 1e-9);
}

#[test]
fn jerk_steps_from_rest_and_back_to_zero_are_checked() {
    // Constant 5 rad/s² on joint 0 for 0.1 s: jerk 5000 rad/s³ at t = 0 (step
    // from rest) and −5000 at t_N = 0.1 s (step back to zero), limit 7500: fine.
    let m = 100;
    let mut a = DMatrix::zeros(m, 7);
    a.column_mut(0).fill(5.0);
    let t = JointTrajectory::from_accelerations(DT, &Q0, &[0.0; 7], &a).unwrap();
    let u = t.check_limits(&panda()).unwrap();
    assert_relative_eq!(u.jerk[0], 5000.0 / 7500.0, max_relative = 1e-12);

    // 8 rad/s² on joint 0, 0 elsewhere: the step from rest is 8000 > 7500.
    a.column_mut(0).fill(8.0);
    let t = JointTrajectory::from_accelerations(DT, &Q0, &[0.0; 7], &a).unwrap();
    let (joint, time, kind, value, limit, excess, first, count) =
        violation(t.check_limits(&panda()).unwrap_err());
    assert_eq!((joint, kind), (0, LimitKind::Jerk));
    assert_abs_diff_eq!(first, 0.0, epsilon = 1e-15);
    // Both steps are equally bad; the first is reported as the worst.
    assert_abs_diff_eq!(time, 0.0, epsilon = 1e-15);
    assert_relative_eq!(value, 8000.0, max_relative = 1e-12);
    assert_eq!(limit, 7500.0);
    assert_relative_eq!(excess, 500.0, max_relative = 1e-9);
    assert_eq!(count, 2);

    // A trajectory whose last held acceleration is not zero: only the final
    // step back to zero (at t_N = N·dt) violates.
    let mut t = sine_motion(&AMP, 0.2);
    let n = t.len();
    t.acceleration[(n - 1, 2)] = 6.0; // 6000 > 5000 rad/s³ for joint 2
    let (joint, time, kind, value, _, excess, _, count) =
        violation(t.check_limits(&panda()).unwrap_err());
    assert_eq!((joint, kind, count), (2, LimitKind::Jerk, 2));
    // The step *into* the last sample is +6000 at t_{N−1}; back to zero −6000 at t_N.
    assert_abs_diff_eq!(time, (n - 1) as f64 * DT, epsilon = 1e-12);
    assert_relative_eq!(
        value.abs(),
        6000.0 - t.acceleration[(n - 2, 2)] / DT,
        max_relative = 1e-9
    );
    assert_relative_eq!(excess, value.abs() - 5000.0, max_relative = 1e-12);
    assert_relative_eq!(t.jerk(n, 2), -6000.0, max_relative = 1e-12);
}

#[test]
fn worst_violation_is_reported_with_the_first_time() {
    let mut t = sine_motion(&AMP, 1.0);
    // Early: joint 5 at 20.2 (1 % over 20); later: joint 6 at −24 (20 % over 20).
    spike(&mut t, 5, 100, 20.2);
    spike(&mut t, 6, 700, -24.0);
    let (joint, time, kind, value, limit, excess, first, count) =
        violation(t.check_limits(&panda()).unwrap_err());
    assert_eq!((joint, kind), (6, LimitKind::Acceleration));
    assert_abs_diff_eq!(time, 0.7, epsilon = 1e-12);
    assert_eq!((value, limit), (-24.0, -20.0));
    assert_relative_eq!(excess, 4.0, max_relative = 1e-12);
    assert_abs_diff_eq!(first, 0.1, epsilon = 1e-12);
    // 20.2 on one sample, and −24, −21 on three samples of joint 6.
    assert_eq!(count, 4);
}

#[test]
fn tolerance_absorbs_round_off_only() {
    let mut t = sine_motion(&AMP, 1.0);
    spike(&mut t, 0, 250, 15.0 * (1.0 + 1e-10));
    assert!(t.check_limits(&panda()).is_ok());
    let mut t2 = sine_motion(&AMP, 1.0);
    spike(&mut t2, 0, 250, 15.0 * (1.0 + 1e-7));
    assert!(t2.check_limits(&panda()).is_err());
    assert!(t2.check_limits_with_tolerance(&panda(), 1e-6).is_ok());
    let u = t2.limit_usage(&panda()).unwrap();
    assert_relative_eq!(u.acceleration[0], 1.0 + 1e-7, max_relative = 1e-12);
    assert!(t2.check_limits_with_tolerance(&panda(), -1.0).is_err());
}

#[test]
fn bad_inputs_are_typed_errors() {
    let t = sine_motion(&AMP, 0.1);
    let mut short = panda();
    short.jerk.pop();
    assert!(matches!(
        t.check_limits(&short),
        Err(TrajectoryError::Shape(_))
    ));
    let mut bad = panda();
    bad.velocity[2] = f64::NAN;
    assert!(matches!(
        t.check_limits(&bad),
        Err(TrajectoryError::InvalidArgument(_))
    ));
    let mut bad = panda();
    bad.position_lower[1] = 2.0;
    assert!(matches!(
        t.check_limits(&bad),
        Err(TrajectoryError::InvalidArgument(_))
    ));

    let mut nan = t.clone();
    nan.velocity[(7, 3)] = f64::NAN;
    assert!(matches!(
        nan.check_limits(&panda()),
        Err(TrajectoryError::NonFinite {
            sample: 7,
            joint: 3
        })
    ));
    let z = DMatrix::zeros(5, 7);
    assert!(matches!(
        JointTrajectory::new(DT, z.clone(), DMatrix::zeros(4, 7), z.clone()),
        Err(TrajectoryError::Shape(_))
    ));
    assert!(matches!(
        JointTrajectory::new(0.0, z.clone(), z.clone(), z.clone()),
        Err(TrajectoryError::InvalidArgument(_))
    ));
    assert!(matches!(
        JointTrajectory::new(
            DT,
            DMatrix::zeros(0, 7),
            DMatrix::zeros(0, 7),
            DMatrix::zeros(0, 7)
        ),
        Err(TrajectoryError::Shape(_))
    ));
    assert!(matches!(
        JointTrajectory::from_accelerations(DT, &Q0[..6], &[0.0; 7], &z),
        Err(TrajectoryError::Shape(_))
    ));
    assert!(matches!(
        t.resample_held(3e-4),
        Err(TrajectoryError::InvalidArgument(_))
    ));
}

#[test]
fn resampling_holds_accelerations_exactly() {
    // 10 ms nodes as an OCP returns them, then 1 kHz.
    let h = 0.01;
    let m = 30;
    let mut u = DMatrix::zeros(m, 7);
    for k in 1..m - 1 {
        for j in 0..7 {
            u[(k, j)] = AMP[j]
                * (PI * k as f64 / (m - 1) as f64).sin()
                * if k < m / 2 { 1.0 } else { -1.0 };
        }
    }
    let coarse = JointTrajectory::from_accelerations(h, &Q0, &[0.0; 7], &u).unwrap();
    // from_nodes gives the same trajectory from the node layout.
    let nodes =
        JointTrajectory::from_nodes(h, coarse.position.clone(), coarse.velocity.clone(), &u)
            .unwrap();
    assert_eq!(nodes, coarse);
    let fine = coarse.resample_held(DT).unwrap();
    assert_eq!(fine.len(), m * 10 + 1);
    assert!(
        fine.integration_defect() < 1e-12,
        "defect {}",
        fine.integration_defect()
    );
    for k in 0..=m {
        for j in 0..7 {
            assert_relative_eq!(
                fine.position[(10 * k, j)],
                coarse.position[(k, j)],
                epsilon = 1e-13
            );
            assert_relative_eq!(
                fine.velocity[(10 * k, j)],
                coarse.velocity[(k, j)],
                epsilon = 1e-13
            );
        }
    }
    assert_eq!(fine.acceleration[(15, 2)], u[(1, 2)]);
    assert_relative_eq!(fine.duration(), coarse.duration(), max_relative = 1e-12);
}

fn tmp(name: &str) -> std::path::PathBuf {
    scratch::shared("trajectory").join(name)
}

#[test]
fn velocity_csv_content() {
    let t = sine_motion(&AMP, 0.3);
    let path = tmp("vel.csv");
    t.write_velocity_csv(&path, &panda()).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "t,dq1,dq2,dq3,dq4,dq5,dq6,dq7");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), t.len());
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), 8);
        assert_relative_eq!(r[0], k as f64 * DT, epsilon = 1e-15);
        for j in 0..7 {
            assert_eq!(r[j + 1], t.velocity[(k, j)], "row {k} joint {j}");
        }
    }
}

#[test]
fn state_csv_round_trips_and_violations_are_not_written() {
    let t = sine_motion(&AMP, 0.3);
    let path = tmp("state.csv");
    t.write_state_csv(&path, &panda()).unwrap();
    let header = std::fs::read_to_string(&path).unwrap();
    assert!(header.starts_with("t,q1,q2,q3,q4,q5,q6,q7,dq1,"));
    assert!(header.lines().next().unwrap().ends_with(",ddq6,ddq7"));
    let back = JointTrajectory::read_state_csv(&path).unwrap();
    assert_eq!(back, t);

    let mut amp = AMP;
    amp[0] = 20.0; // above 15 rad/s²
    let bad = sine_motion(&amp, 0.3);
    let path = tmp("never.csv");
    let _ = std::fs::remove_file(&path);
    let e = bad.write_state_csv(&path, &panda()).unwrap_err();
    assert!(
        matches!(
            e,
            TrajectoryError::LimitViolation(LimitViolation { joint: 0, .. })
        ),
        "{e}"
    );
    assert!(!path.exists());
    assert!(bad.write_velocity_csv(&path, &panda()).is_err());
    assert!(!path.exists());

    std::fs::write(&path, "t,q1,dq1,ddq1\n0,1,2,3\n").unwrap();
    assert!(matches!(
        JointTrajectory::read_state_csv(&path),
        Err(TrajectoryError::Parse { .. })
    ));
    std::fs::write(&path, "t,q1,dq1,ddq1\n0,1,2,3\n0.001,1,x,3\n").unwrap();
    assert!(matches!(
        JointTrajectory::read_state_csv(&path),
        Err(TrajectoryError::Parse { .. })
    ));
    assert!(matches!(
        t.write_state_csv("/nonexistent_dir/x.csv", &panda()),
        Err(TrajectoryError::Io { .. })
    ));
}

/// Files are written atomically: a write that fails (here the rename onto a
/// target that is a non-empty directory) leaves the old content as it was
/// and no temporary file behind; a missing directory is a typed error that
/// names the path; a rewrite replaces the old file in full.
#[test]
fn csv_writes_are_atomic() {
    let t = sine_motion(&AMP, 0.3);
    let guard = scratch::scratch("atomic");
    let dir = guard.path().to_path_buf();
    let entries = || {
        let mut v: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };

    // A rewrite replaces a longer old file completely.
    let path = dir.join("state.csv");
    std::fs::write(&path, "old content\n".repeat(100_000)).unwrap();
    t.write_state_csv(&path, &panda()).unwrap();
    assert_eq!(JointTrajectory::read_state_csv(&path).unwrap(), t);
    assert_eq!(entries(), ["state.csv"]);

    // The target is a non-empty directory: the write fails at the rename.
    let blocked = dir.join("blocked.csv");
    std::fs::create_dir(&blocked).unwrap();
    std::fs::write(blocked.join("old.txt"), "old").unwrap();
    let e = t.write_state_csv(&blocked, &panda()).unwrap_err();
    match &e {
        TrajectoryError::Io { path, .. } => assert_eq!(path, &blocked.display().to_string()),
        other => panic!("expected TrajectoryError::Io, got {other}"),
    }
    assert!(
        e.to_string().contains(&blocked.display().to_string()),
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(blocked.join("old.txt")).unwrap(),
        "old"
    );
    assert_eq!(entries(), ["blocked.csv", "state.csv"]);

    // A missing directory: typed, with the path, and nothing created.
    let missing = dir.join("no_such_dir").join("x.csv");
    let e = t.write_velocity_csv(&missing, &panda()).unwrap_err();
    match &e {
        TrajectoryError::Io { path, source } => {
            assert_eq!(path, &missing.display().to_string());
            assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
        }
        other => panic!("expected TrajectoryError::Io, got {other}"),
    }
    assert!(e.to_string().contains("no_such_dir"), "{e}");
    assert_eq!(entries(), ["blocked.csv", "state.csv"]);
}
