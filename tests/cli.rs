//! The `beam-handling` program, run as a user would: outputs (JSON keys as the
//! examples printed them), a user's own task reaching its target pose, and bad
//! inputs failing with a message that names the value.

use beam_handling::execution::JointTrajectory;
use beam_handling::kinematics::{Chain, FrameKinematics};
use nalgebra::{Matrix3, Vector3};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
#[path = "common/scratch.rs"]
mod scratch;

const BIN: &str = env!("CARGO_BIN_EXE_beam-handling");

/// q_O3 of the paper (T1's start), rad.
const Q_O3: &str = "-1.5707963267948966,-0.5235987755982988,0,-2.0943951023931953,\
                    -1.5707963267948966,1.5707963267948966,0.7853981633974483";
/// A user's target near T1's: beam-frame position (m) and roll-pitch-yaw (rad).
const TARGET_POSITION: [f64; 3] = [-0.3, -0.35, 0.7];
const TARGET_RPY: [f64; 3] = [-1.5, 1.4, 3.0];
const TRAVEL_TIME: f64 = 0.6;

fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("run beam-handling")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Run, require success, parse stdout as one JSON object.
fn run_json(args: &[&str]) -> serde_json::Map<String, serde_json::Value> {
    let o = run(args);
    assert!(
        o.status.success(),
        "{args:?} failed: {}\n{}",
        stderr(&o),
        stdout(&o)
    );
    match serde_json::from_str(&stdout(&o)).expect("stdout is JSON") {
        serde_json::Value::Object(m) => m,
        v => panic!("{args:?} printed {v}, not an object"),
    }
}

fn keys(m: &serde_json::Map<String, serde_json::Value>) -> Vec<&str> {
    let mut k: Vec<&str> = m.keys().map(String::as_str).collect();
    k.sort_unstable();
    k
}

/// Run, require exit status 1 and a stderr `error: …` containing every `needle`.
fn fails_with(args: &[&str], needles: &[&str]) {
    let o = run(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
    assert!(err.starts_with("error: "), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: '{n}' not in: {err}");
    }
}

/// A fresh empty folder for one test's files.
fn scratch(name: &str) -> PathBuf {
    let d = scratch::shared("cli").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch folder");
    d
}

fn list(v: &[f64]) -> String {
    v.iter().map(f64::to_string).collect::<Vec<_>>().join(",")
}

/// R = R_z(yaw)·R_y(pitch)·R_x(roll), written out (the URDF convention).
fn rpy_rotation([r, p, y]: [f64; 3]) -> Matrix3<f64> {
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, r.cos(), -r.sin(), 0.0, r.sin(), r.cos());
    let ry = Matrix3::new(p.cos(), 0.0, p.sin(), 0.0, 1.0, 0.0, -p.sin(), 0.0, p.cos());
    let rz = Matrix3::new(y.cos(), -y.sin(), 0.0, y.sin(), y.cos(), 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

/// The beam frame's pose at the last row of `dir/trajectory_1khz.csv` equals
/// the target: ≤ 1e-6 m and ≤ 1e-6 rad.
fn assert_ends_at_target(dir: &Path) {
    let traj = JointTrajectory::read_state_csv(dir.join("trajectory_1khz.csv"))
        .expect("read trajectory_1khz.csv");
    let q: Vec<f64> = traj.position.row(traj.len() - 1).iter().copied().collect();
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/robots/panda_beam.urdf");
    let chain = Chain::from_urdf_file(urdf, "panda_link0", "beam").expect("chain");
    let mut k = FrameKinematics::new(chain.dof());
    chain.pose_jacobian(&q, &mut k).expect("forward kinematics");
    let position_error = (k.position - Vector3::from(TARGET_POSITION)).norm();
    let r = k.rotation.transpose() * rpy_rotation(TARGET_RPY);
    let angle = ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
    assert!(
        position_error <= 1e-6,
        "position misses by {position_error:e} m"
    );
    assert!(angle <= 1e-6, "orientation misses by {angle:e} rad");
}

#[test]
fn plan_t1_json_has_the_examples_keys() {
    let m = run_json(&["plan", "--task", "T1", "--travel-time", "0.44", "--json"]);
    assert_eq!(m["status"], "Solve_Succeeded");
    assert_eq!(
        keys(&m),
        [
            "build_seconds",
            "iterations",
            "max_constraint_violation",
            "objective",
            "residual_vibration",
            "solve_seconds",
            "status",
            "theta_tf",
            "total_seconds",
        ]
    );
}

#[test]
fn plan_summary_names_the_task_and_status() {
    let o = run(&["plan", "--task", "t1", "--travel-time", "0.44"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.starts_with("T1 OCP (11) (arm + beam) t_f = 0.44 s, N = 44"),
        "{out}"
    );
    assert!(out.contains("Solve_Succeeded"), "{out}");
    // stderr is not a terminal here: no progress spinner, nothing at all.
    assert_eq!(stderr(&o), "");
}

#[test]
fn plan_custom_task_from_flags_reaches_its_target() {
    let dir = scratch("flags");
    let (p, rpy, tf) = (
        list(&TARGET_POSITION),
        list(&TARGET_RPY),
        TRAVEL_TIME.to_string(),
    );
    let m = run_json(&[
        "plan",
        "--q0",
        Q_O3,
        "--target-position",
        &p,
        "--target-rpy",
        &rpy,
        "--travel-time",
        &tf,
        "--out",
        dir.to_str().expect("UTF-8 temp path"),
        "--json",
    ]);
    assert_eq!(m["status"], "Solve_Succeeded");
    assert_ends_at_target(&dir);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn plan_custom_task_from_file_reaches_its_target() {
    let dir = scratch("file");
    let q0: Vec<f64> = Q_O3.split(',').map(|s| s.trim().parse().unwrap()).collect();
    let file = dir.join("task.json");
    let task = serde_json::json!({
        "q0": q0,
        "target_position": TARGET_POSITION,
        "target_rpy": TARGET_RPY,
        "travel_time": TRAVEL_TIME,
    });
    std::fs::write(&file, task.to_string()).expect("write task file");
    let out = dir.join("out");
    let o = run(&[
        "plan",
        "--task-file",
        file.to_str().expect("UTF-8 temp path"),
        "--out",
        out.to_str().expect("UTF-8 temp path"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).starts_with("task OCP (11)"), "{}", stdout(&o));
    assert_ends_at_target(&out);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_inputs_fail_with_a_message_naming_the_value() {
    fails_with(
        &["plan", "--task", "T1", "--travel-time", "NaN"],
        &["--travel-time", "NaN"],
    );
    fails_with(
        &[
            "plan",
            "--q0",
            "0.1,0.2,0.3",
            "--target-position",
            "0.3,0,0.5",
            "--target-rpy",
            "0,0,0",
            "--travel-time",
            "0.5",
        ],
        &["--q0", "3 values", "expected 7"],
    );
    fails_with(
        &[
            "plan",
            "--q0",
            Q_O3,
            "--target-position",
            "0.3,NaN,0.5",
            "--target-rpy",
            "0,0,0",
            "--travel-time",
            "0.5",
        ],
        &["--target-position", "entry 1", "NaN"],
    );
    fails_with(
        &[
            "plan",
            "--task-file",
            "/nonexistent/beam_handling_task.json",
        ],
        &["task file", "/nonexistent/beam_handling_task.json"],
    );
    fails_with(
        &["kinematics", "--q", "0.1,0.2"],
        &["--q", "2 values", "expected 7"],
    );
    // A malformed command line is clap's: status 2.
    let o = run(&["plan", "--task", "T4"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("T4"), "{}", stderr(&o));
}

#[test]
fn shaper_json() {
    let m = run_json(&[
        "shaper",
        "--type",
        "ZV",
        "--omega-n",
        "18.57",
        "--zeta",
        "0.005",
    ]);
    assert_eq!(
        keys(&m),
        ["amplitudes", "duration", "residual_at_design", "times"]
    );
    assert_eq!(m["amplitudes"].as_array().map(Vec::len), Some(2));
    let snapped = run_json(&[
        "shaper",
        "--type",
        "ei",
        "--omega-n",
        "18.57",
        "--zeta",
        "0.005",
        "--dt",
        "0.001",
    ]);
    assert_eq!(snapped["times"].as_array().map(Vec::len), Some(3));
}

#[test]
fn kinematics_json() {
    let m = run_json(&["kinematics", "--q", Q_O3]);
    assert_eq!(
        keys(&m),
        [
            "acceleration",
            "acceleration_spatial",
            "jacobian",
            "jacobian_dot",
            "position",
            "rotation",
            "velocity",
        ]
    );
    assert_eq!(m["jacobian"].as_array().map(Vec::len), Some(6));
}

#[test]
fn oscillation_json() {
    let m = run_json(&["oscillation", "--q", Q_O3, "--duration", "2"]);
    assert_eq!(
        keys(&m),
        ["omega_linearized", "period_simulated", "theta_eq"]
    );
}

/// The paper's published logs, shipped in the repository's `data/`.
fn data() -> PathBuf {
    let d = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/data"));
    assert!(
        d.join("vibration_suppression_ICRA").is_dir(),
        "{} has no logs: the repository ships them",
        d.display()
    );
    d
}

fn path(p: &Path) -> &str {
    p.to_str().expect("UTF-8 data path")
}

#[test]
fn estimate_json_from_logs() {
    let d = data();
    let dir = d.join("param_estimation_ICRA");
    let mut logs: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("list logs")
        .map(|e| e.expect("dir entry").path())
        .filter(|p| path(p).contains("ocp_Z_15cm_"))
        .collect();
    logs.sort();
    assert!(!logs.is_empty(), "no ocp_Z_15cm_ logs in {}", dir.display());
    let mut args = vec!["estimate", "--window", "4.5", "10"];
    args.extend(logs.iter().map(|p| path(p)));
    let m = run_json(&args);
    assert_eq!(
        keys(&m),
        ["log_decrement", "omega_n", "peaks", "period", "zeta"]
    );
}

#[test]
fn vibration_and_replay_json_from_logs() {
    let d = data();
    let aocp = d.join("vibration_suppression_ICRA/aOCP_T1_0.44s.csv.gz");
    let m = run_json(&["vibration", "--travel-time", "0.44", path(&aocp)]);
    assert_eq!(keys(&m), ["V"]);
    let m = run_json(&["replay", path(&aocp)]);
    for k in [
        "omega_n",
        "zeta",
        "length",
        "scale",
        "normalized_rms_error",
        "measured",
        "predicted",
    ] {
        assert!(m.contains_key(k), "replay output lacks {k}: {m:?}");
    }
}

#[test]
fn paper_tables_from_logs() {
    let d = data();
    let o = run(&["paper-tables", "--data", path(&d)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("Table I "), "{out}");
    assert!(out.contains("Table II "), "{out}");
}

/// `plan --robust 0.1 --robust-method sensitivity`: the sensitivity
/// formulation from the command line, at rest on the nominal beam; the
/// method needs --robust.
#[test]
fn robust_sensitivity_plan_from_the_command_line() {
    let m = run_json(&[
        "plan",
        "--task",
        "T1",
        "--travel-time",
        "0.61",
        "--robust",
        "0.1",
        "--robust-method",
        "sensitivity",
        "--json",
    ]);
    assert_eq!(m["status"], "Solve_Succeeded");
    let residual = m["residual_vibration"].as_f64().expect("a number");
    assert!(residual < 0.01 * 0.311, "nominal residual {residual} rad·s");
    // A usage error of clap's (exit status 2), naming the missing flag.
    let o = run(&[
        "plan",
        "--task",
        "T1",
        "--robust-method",
        "sensitivity-hard",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--robust <DELTA>"), "{}", stderr(&o));
}

/// `plan --robust 0.1` (issue #13's command): a plan for ω_n ± 10 % that
/// writes its checked 1 kHz trajectory and, on the nominal beam, still leaves
/// ≤ 1 % of what the rigid plan leaves (0.311 rad·s at 0.44 s).
#[test]
fn robust_plan_writes_a_checked_trajectory() {
    let dir = scratch("robust");
    let out = dir.to_str().expect("UTF-8 scratch path");
    let m = run_json(&[
        "plan",
        "--task",
        "T1",
        "--travel-time",
        "0.61",
        "--robust",
        "0.1",
        "--out",
        out,
        "--json",
    ]);
    assert_eq!(m["status"], "Solve_Succeeded");
    let residual = m["residual_vibration"].as_f64().expect("a number");
    assert!(residual < 0.01 * 0.311, "nominal residual {residual} rad·s");
    for f in [
        "trajectory_1khz.csv",
        "velocity_reference_1khz.csv",
        "solution.csv",
    ] {
        assert!(dir.join(f).is_file(), "{f} not written");
    }
    fails_with(
        &[
            "plan",
            "--task",
            "T1",
            "--travel-time",
            "0.61",
            "--robust",
            "1.5",
        ],
        &["1.5", "0 < δ < 1"],
    );
}
