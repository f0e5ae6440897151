//! Bad-input corpus of the command line: NaN, infinite, huge and tiny
//! numbers, wrong vector lengths, malformed task files and unwritable output
//! directories. Each must exit with a failure status that is not a panic's
//! (101), and stderr must name the offending value and not be a usage line
//! alone.

use std::path::PathBuf;
use std::process::Command;
#[path = "common/scratch.rs"]
mod scratch;

const BIN: &str = env!("CARGO_BIN_EXE_beam-handling");

fn tmp(name: &str) -> PathBuf {
    scratch::shared("cli_bad_input").join(name)
}

fn file(name: &str, bytes: &[u8]) -> String {
    let p = tmp(name);
    std::fs::write(&p, bytes).unwrap();
    p.display().to_string()
}

const Q0: &str = "-1.5708,-0.5236,0,-2.0944,-1.5708,1.5708,0.7854";

#[test]
fn bad_command_lines_fail_with_a_message_naming_the_value() {
    let good_task = r#"{"q0": [-1.5708,-0.5236,0,-2.0944,-1.5708,1.5708,0.7854],
        "target_position": [0.3, 0.0, 0.5], "target_rpy": [0, 0, 0]"#;
    let cases: Vec<(&str, Vec<String>, Vec<&str>)> = vec![
        ("t_f 1e300", args("plan --task T1 --travel-time 1e300"), vec!["1e300"]),
        ("t_f NaN", args("plan --task T1 --travel-time NaN"), vec!["NaN", "0.44"]),
        ("t_f inf", args("plan --task T1 --travel-time inf"), vec!["inf"]),
        ("t_f -1", args("plan --task T1 --travel-time -1"), vec!["-1"]),
        ("t_f 0", args("plan --task T1 --travel-time 0"), vec!["0"]),
        (
            "t_f 100 s",
            args("plan --task T1 --travel-time 100"),
            vec!["100", "max_intervals"],
        ),
        ("t_f off the grid", args("plan --task T1 --travel-time 0.445"), vec!["0.445", "0.45"]),
        ("wall time 0", args("plan --task T1 --max-wall-time 0"), vec!["--max-wall-time", "0"]),
        ("wall time -1", args("plan --task T1 --max-wall-time -1"), vec!["-1"]),
        ("wall time NaN", args("plan --task T1 --max-wall-time NaN"), vec!["NaN"]),
        ("wall time inf", args("plan --task T1 --max-wall-time inf"), vec!["inf"]),
        ("solver foo", args("plan --task T1 --solver foo"), vec!["foo", "riccati"]),
        (
            "riccati with L-BFGS",
            args("plan --task T1 --solver riccati --hessian limited-memory"),
            vec!["hessian", "limited-memory", "exact"],
        ),
        (
            "riccati with a wall-time budget of 0",
            args("plan --task T1 --solver riccati --max-wall-time 0"),
            vec!["--max-wall-time", "0"],
        ),
        (
            "riccati robust without fallback",
            args("plan --task T1 --travel-time 0.5 --solver riccati --no-fallback --robust 0.1"),
            vec!["model", "fallback", "--no-fallback"],
        ),
        (
            "unknown Ipopt option",
            args("plan --task T1 --ipopt-option no_such_option=1"),
            vec!["no_such_option"],
        ),
        (
            "Ipopt option without value",
            args("plan --task T1 --ipopt-option mu_oracle"),
            vec!["mu_oracle", "NAME=VALUE"],
        ),
        (
            "omega_n 1e-300",
            args("shaper --type zv --omega-n 1e-300 --zeta 0"),
            vec!["1e-300", "rad/s"],
        ),
        (
            "omega_n 1e300",
            args("shaper --type zv --omega-n 1e300 --zeta 0"),
            vec!["1e300"],
        ),
        (
            "shaper over 60 s",
            args("shaper --type zvdd --omega-n 0.05 --zeta 0"),
            vec!["60 s", "omega_n"],
        ),
        ("omega_n NaN", args("shaper --type zv --omega-n NaN --zeta 0"), vec!["NaN"]),
        ("zeta 1", args("shaper --type zv --omega-n 18.57 --zeta 1"), vec!["zeta = 1"]),
        (
            "EI tolerance 0.7",
            args("shaper --type ei --omega-n 18.57 --zeta 0 --tolerance 0.7"),
            vec!["0.7"],
        ),
        (
            "shaper dt 1e-9",
            args("shaper --type zv --omega-n 18.57 --zeta 0 --dt 1e-9"),
            vec!["1e-9", "coarser"],
        ),
        (
            "q0 of 3 joints",
            args("plan --q0 0,0,0 --target-position 0.3,0,0.5 --target-rpy 0,0,0 --travel-time 0.5"),
            vec!["--q0", "3", "7"],
        ),
        (
            "q0 with NaN",
            args(&format!(
                "plan --q0 NaN,{} --target-position 0.3,0,0.5 --target-rpy 0,0,0 --travel-time 0.5",
                &Q0[8..]
            )),
            vec!["--q0", "NaN"],
        ),
        (
            "target position of 2",
            args(&format!(
                "plan --q0 {Q0} --target-position 0.3,0 --target-rpy 0,0,0 --travel-time 0.5"
            )),
            vec!["--target-position", "2", "3"],
        ),
        (
            "task file missing",
            vec!["plan".into(), "--task-file".into(), tmp("none.json").display().to_string()],
            vec!["none.json"],
        ),
        (
            "task file empty",
            vec!["plan".into(), "--task-file".into(), file("empty.json", b"")],
            vec!["empty.json"],
        ),
        (
            "task file truncated",
            vec!["plan".into(), "--task-file".into(), file("cut.json", good_task.as_bytes())],
            vec!["cut.json"],
        ),
        (
            "task file binary",
            vec!["plan".into(), "--task-file".into(), file("bin.json", &[0xff, 0x00, 0xfe, 0x80])],
            vec!["bin.json"],
        ),
        (
            "task file unknown field",
            vec![
                "plan".into(),
                "--task-file".into(),
                file("field.json", format!("{good_task}, \"travel_time\": 0.5, \"speed\": 2}}").as_bytes()),
            ],
            vec!["field.json", "speed"],
        ),
        (
            "task file wrong length",
            vec![
                "plan".into(),
                "--task-file".into(),
                file(
                    "short.json",
                    br#"{"q0": [0, 0], "target_position": [0.3, 0, 0.5], "target_rpy": [0, 0, 0], "travel_time": 0.5}"#,
                ),
            ],
            vec!["q0", "2", "7"],
        ),
        (
            "task file t_f 1e300",
            vec![
                "plan".into(),
                "--task-file".into(),
                file("huge.json", format!("{good_task}, \"travel_time\": 1e300}}").as_bytes()),
            ],
            vec!["1e300"],
        ),
        (
            "task file t_f -1",
            vec![
                "plan".into(),
                "--task-file".into(),
                file("neg.json", format!("{good_task}, \"travel_time\": -1}}").as_bytes()),
            ],
            vec!["travel_time", "-1"],
        ),
        (
            "unwritable --out",
            vec![
                "plan".into(),
                "--task".into(),
                "T1".into(),
                "--arm-only".into(),
                "--out".into(),
                format!("{}/sub", file("a_file", b"x")),
            ],
            vec!["a_file"],
        ),
        (
            "missing --urdf",
            args("plan --urdf /no/such/robot.urdf --frame beam"),
            vec!["/no/such/robot.urdf"],
        ),
        (
            "oscillation 1e300 s",
            args(&format!("oscillation --q {Q0} --duration 1e300")),
            vec!["1e300"],
        ),
        (
            "vibration of a binary log",
            vec![
                "vibration".into(),
                "--travel-time".into(),
                "0.44".into(),
                file("bin.csv", &[0x00, 0x13, 0xff, 0x7f, 0x80, 0x0a, 0x01]),
            ],
            vec!["bin.csv"],
        ),
        (
            "vibration of a missing log",
            vec![
                "vibration".into(),
                "--travel-time".into(),
                "0.44".into(),
                tmp("no_log.csv").display().to_string(),
            ],
            vec!["no_log.csv"],
        ),
        (
            "sweep 1e300 s",
            args("sweep --task T1 --from 0.4 --to 1e300 --step 1e-300"),
            vec!["points"],
        ),
    ];
    let mut failures = Vec::new();
    for (name, argv, needles) in &cases {
        let out = Command::new(BIN).args(argv).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        let code = out.status.code();
        let usage_only = stderr.trim_start().starts_with("Usage:");
        let missing: Vec<_> = needles.iter().filter(|n| !stderr.contains(**n)).collect();
        if out.status.success()
            || code == Some(101)
            || code.is_none()
            || usage_only
            || !missing.is_empty()
        {
            failures.push(format!(
                "{name}: exit {code:?}, lacks {missing:?}, stderr {stderr:?}"
            ));
        }
    }
    println!("{} command lines, {} failures", cases.len(), failures.len());
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

fn args(line: &str) -> Vec<String> {
    line.split_whitespace().map(String::from).collect()
}
