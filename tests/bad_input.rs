//! Bad-input corpus: every public entry point that takes user data, fed NaN,
//! infinities, wrong lengths, huge or tiny numbers, malformed files and
//! unwritable paths. Each case must return a typed error (never `Ok`, never a
//! panic: each runs under `catch_unwind`) whose message names the offending
//! value or item and says what is allowed or what to do.
//!
//! Errors are compared through `beam_handling::Error` (every layer's error
//! converts into it) and by message text, not by variant.

use beam_handling::Error;
use beam_handling::estimation::{
    LogOptions, ReplayOptions, parse_log_bytes, read_log, replay_signals,
};
use beam_handling::evaluation::{minimum_travel_time, travel_time_grid};
use beam_handling::execution::{
    JointTrajectory, Motion, Plant, SimulationOptions, free_oscillation, simulate,
};
use beam_handling::kinematics::{Chain, Limits};
use beam_handling::model::BeamParams;
use beam_handling::ocp::{
    OcpSettings, PANDA_BEAM_URDF, PaperTask, PlanModel, Planner, Target, TargetOrientation,
    TimeGrid,
};
use beam_handling::shaping::{Shaper, ShaperKind};
use nalgebra::{DMatrix, Matrix3, Vector3};
use std::io::Write as _;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::sync::OnceLock;
#[path = "common/scratch.rs"]
mod scratch;

type Outcome = Result<(), Error>;

/// Any result, as "did it fail, and how" through the crate's one error type.
fn fails<T, E: Into<Error>>(r: Result<T, E>) -> Outcome {
    r.map(|_| ()).map_err(Into::into)
}

/// One corpus entry: what is fed, the call, and the words its error message
/// must contain (the offending value or name, and the rule or the fix).
struct Case {
    name: &'static str,
    run: Box<dyn Fn() -> Outcome>,
    needles: &'static [&'static str],
}

fn case(
    name: &'static str,
    needles: &'static [&'static str],
    run: impl Fn() -> Outcome + 'static,
) -> Case {
    Case {
        name,
        run: Box::new(run),
        needles,
    }
}

fn planner() -> &'static Planner {
    static P: OnceLock<Planner> = OnceLock::new();
    P.get_or_init(|| Planner::panda(OcpSettings::default()).unwrap())
}

fn chain() -> Chain {
    Chain::from_urdf_str(PANDA_BEAM_URDF, "panda_link0", "beam").unwrap()
}

fn tmp(name: &str) -> PathBuf {
    scratch::shared("beam_handling_bad_input").join(name)
}

fn write_tmp(name: &str, bytes: &[u8]) -> PathBuf {
    let p = tmp(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// A short valid rest-to-rest trajectory at 1 kHz for 7 joints.
fn small_trajectory() -> JointTrajectory {
    let q = DMatrix::from_fn(5, 7, |_, j| beam_handling::ocp::Q_O3[j]);
    JointTrajectory::new(1e-3, q, DMatrix::zeros(5, 7), DMatrix::zeros(5, 7)).unwrap()
}

/// A Franka log header for 7 joints and `rows` data rows with stamps `stamp(k)`.
fn log_text(rows: usize, stamp: impl Fn(usize) -> i64) -> String {
    let mut names = vec!["duration".to_string()];
    for p in ["q", "dq", "tau_ext_hat_filtered"] {
        names.extend((0..7).map(|i| format!("{p}[{i}]")));
    }
    let mut s = names.join(",");
    s.push('\n');
    for k in 0..rows {
        s.push_str(&stamp(k).to_string());
        s.push_str(&",0.1".repeat(21));
        s.push('\n');
    }
    s
}

fn settings_cases() -> Vec<Case> {
    let new = |s: OcpSettings| fails(Planner::new(chain(), s));
    vec![
        case("settings: step NaN", &["NaN", "0.01"], move || {
            new(OcpSettings::default().with_step(f64::NAN))
        }),
        case("settings: step 0", &["h = 0", "0.01"], move || {
            new(OcpSettings::default().with_step(0.0))
        }),
        case("settings: step -0.01", &["-0.01", "> 0"], move || {
            new(OcpSettings::default().with_step(-0.01))
        }),
        case("settings: substeps 0", &["substeps", "≥ 1"], move || {
            new(OcpSettings::default().with_substeps(0))
        }),
        case(
            "settings: max_intervals 0",
            &["max_intervals = 0", "1000"],
            move || new(OcpSettings::default().with_max_intervals(0)),
        ),
        case(
            "settings: max_intervals usize::MAX",
            &["max_intervals", "1000000"],
            move || new(OcpSettings::default().with_max_intervals(usize::MAX)),
        ),
        case("settings: weight rho NaN", &["rho", "NaN"], move || {
            let mut s = OcpSettings::default();
            s.weights.rho = f64::NAN;
            new(s)
        }),
        case("settings: R wrong length", &["R", "3", "7"], move || {
            let mut s = OcpSettings::default();
            s.weights.u = Some(vec![1.0; 3]);
            new(s)
        }),
        case(
            "settings: limits of 6 joints",
            &["limits", "6", "7"],
            move || {
                let mut l = Limits::panda();
                for v in [
                    &mut l.position_lower,
                    &mut l.position_upper,
                    &mut l.velocity,
                    &mut l.acceleration,
                    &mut l.jerk,
                ] {
                    v.pop();
                }
                new(OcpSettings::default().with_limits(l))
            },
        ),
        case("settings: one limit vector short", &["6", "7"], move || {
            let mut l = Limits::panda();
            l.velocity.pop();
            new(OcpSettings::default().with_limits(l))
        }),
        case("settings: jerk limit NaN", &["NaN"], move || {
            let mut l = Limits::panda();
            l.jerk[3] = f64::NAN;
            new(OcpSettings::default().with_limits(l))
        }),
        case(
            "settings: derating NaN",
            &["jerk_fraction", "NaN"],
            move || {
                let mut s = OcpSettings::default();
                s.derating.jerk_fraction = f64::NAN;
                new(s)
            },
        ),
        case(
            "settings: derating eats the limit",
            &["joint", "derating"],
            move || {
                let mut s = OcpSettings::default();
                s.derating.acceleration_margin = 1e9;
                new(s)
            },
        ),
        case(
            "settings: beam omega_n NaN",
            &["omega_n", "NaN"],
            move || {
                let mut s = OcpSettings::default();
                s.beam.omega_n = f64::NAN;
                new(s)
            },
        ),
        case("settings: beam zeta 2", &["zeta", "2"], move || {
            let mut s = OcpSettings::default();
            s.beam.zeta = 2.0;
            new(s)
        }),
    ]
}

fn task_cases() -> Vec<Case> {
    let plan = |t: beam_handling::ocp::Task| fails(planner().plan(&t, PlanModel::Beam));
    let t1 = |tf: f64| PaperTask::T1.task(tf);
    let mut cases = vec![
        case("task: q0 NaN", &["q0", "index 2", "finite"], move || {
            let mut t = t1(0.44);
            t.q0[2] = f64::NAN;
            plan(t)
        }),
        case("task: q0 infinite", &["q0", "index 0"], move || {
            let mut t = t1(0.44);
            t.q0[0] = f64::INFINITY;
            plan(t)
        }),
        case("task: q0 of 6 joints", &["q0", "6", "7"], move || {
            let mut t = t1(0.44);
            t.q0.pop();
            plan(t)
        }),
        case("task: q0 empty", &["q0", "0", "7"], move || {
            let mut t = t1(0.44);
            t.q0.clear();
            plan(t)
        }),
        case(
            "task: q0 outside the limits",
            &["q0[0] = 3", "limits"],
            move || {
                let mut t = t1(0.44);
                t.q0[0] = 3.0;
                plan(t)
            },
        ),
        case("task: t_f off the grid", &["0.445", "0.45"], move || {
            plan(t1(0.445))
        }),
        case(
            "task: t_f below 3 intervals",
            &["0.02", "0.03"],
            move || plan(t1(0.02)),
        ),
        case("task: t_f 1e300", &["1e300", "shorter"], move || {
            plan(t1(1e300))
        }),
        case("task: t_f f64::MAX", &["intervals", "shorter"], move || {
            plan(t1(f64::MAX))
        }),
        case(
            "task: t_f 100 s over the horizon limit",
            &["100", "1000", "max_intervals"],
            move || plan(t1(100.0)),
        ),
        case("task: unreachable target", &["reach"], move || {
            let mut t = t1(0.44);
            t.target = Target::Relative {
                displacement: Vector3::new(3.0, 0.0, 0.0),
                orientation: TargetOrientation::Keep,
            };
            plan(t)
        }),
        case(
            "task: displacement NaN",
            &["displacement", "finite"],
            move || {
                let mut t = t1(0.44);
                t.target = Target::Relative {
                    displacement: Vector3::new(f64::NAN, 0.0, 0.0),
                    orientation: TargetOrientation::Keep,
                };
                plan(t)
            },
        ),
        case(
            "task: rotation not orthonormal",
            &["rotation", "det"],
            move || {
                let mut t = t1(0.44);
                t.target = Target::Absolute {
                    position: Vector3::new(0.4, 0.0, 0.4),
                    rotation: Matrix3::from_element(0.5),
                };
                plan(t)
            },
        ),
        case(
            "task: reference q of 3 joints",
            &["reference q", "3", "7"],
            move || {
                let mut t = t1(0.44);
                t.target = Target::Relative {
                    displacement: Vector3::zeros(),
                    orientation: TargetOrientation::OfConfiguration(vec![0.0; 3]),
                };
                plan(t)
            },
        ),
        case("task: solve (aOCP) with q0 NaN", &["q0"], move || {
            let mut t = t1(0.44);
            t.q0[6] = f64::NAN;
            fails(planner().solve(&t, PlanModel::RigidArm))
        }),
        case("task: solve with t_f 1e300", &["1e300"], move || {
            fails(planner().solve(&t1(1e300), PlanModel::Beam))
        }),
        case("task: unknown paper task", &["T4", "T1"], move || {
            fails(PaperTask::parse("T4"))
        }),
    ];
    for (name, tf) in [
        ("task: t_f NaN", f64::NAN),
        ("task: t_f inf", f64::INFINITY),
        ("task: t_f -inf", f64::NEG_INFINITY),
        ("task: t_f -1", -1.0),
        ("task: t_f 0", 0.0),
    ] {
        cases.push(case(name, &["travel time", "e.g."], move || plan(t1(tf))));
    }
    // The grid on its own (used by sweeps, comparisons, the CLI).
    for (name, tf, needles) in [
        ("grid: t_f NaN", f64::NAN, &["NaN", "0.03"][..]),
        ("grid: t_f -1", -1.0, &["-1", "0.03"][..]),
        ("grid: t_f 0", 0.0, &["0 s", "0.03"][..]),
        ("grid: t_f inf", f64::INFINITY, &["inf", "shorter"][..]),
        ("grid: t_f 1e300", 1e300, &["1e300", "shorter"][..]),
        ("grid: t_f 1e7 s", 1e7, &["1e7", "1000000"][..]),
    ] {
        let needles: &'static [&'static str] = Box::leak(needles.to_vec().into_boxed_slice());
        cases.push(case(name, needles, move || fails(TimeGrid::new(tf, 0.01))));
    }
    cases.extend([
        case("grid: step 1e-300", &["intervals", "step"], || {
            fails(TimeGrid::new(0.44, 1e-300))
        }),
        case("grid: snap 1e300", &["1e300"], || {
            fails(TimeGrid::snap(1e300, 0.01))
        }),
        case("grid: from_intervals usize::MAX", &["intervals"], || {
            fails(TimeGrid::from_intervals(usize::MAX, 0.01))
        }),
        case(
            "sweep grid: 1e300 s every 1e-300 s",
            &["points", "coarser"],
            || fails(travel_time_grid(0.1, 1e300, 1e-300, 0.01)),
        ),
        case("sweep grid: NaN step", &["NaN"], || {
            fails(travel_time_grid(0.1, 0.5, f64::NAN, 0.01))
        }),
        case(
            "minimum time: bracket to usize::MAX",
            &["intervals"],
            || {
                fails(minimum_travel_time(
                    planner(),
                    &PaperTask::T1.task(0.44),
                    PlanModel::RigidArm,
                    3,
                    usize::MAX,
                ))
            },
        ),
        case(
            "minimum time: empty bracket",
            &["bracket", "lower < upper"],
            || {
                fails(minimum_travel_time(
                    planner(),
                    &PaperTask::T1.task(0.44),
                    PlanModel::RigidArm,
                    50,
                    50,
                ))
            },
        ),
    ]);
    cases
}

fn urdf_cases() -> Vec<Case> {
    let half = &PANDA_BEAM_URDF[..PANDA_BEAM_URDF.len() / 2];
    vec![
        case("urdf: empty", &["URDF"], || {
            fails(Chain::from_urdf_str("", "panda_link0", "beam"))
        }),
        case("urdf: truncated", &["URDF"], move || {
            fails(Chain::from_urdf_str(half, "panda_link0", "beam"))
        }),
        case("urdf: binary bytes", &["URDF"], || {
            let bytes: Vec<u8> = (0..4096u32)
                .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
                .collect();
            let text = String::from_utf8_lossy(&bytes);
            fails(Chain::from_urdf_str(&text, "panda_link0", "beam"))
        }),
        case("urdf: not a robot", &["URDF"], || {
            fails(Chain::from_urdf_str("<html><body/></html>", "a", "b"))
        }),
        case("urdf: unknown frame", &["no_such_link"], || {
            fails(Chain::from_urdf_str(
                PANDA_BEAM_URDF,
                "panda_link0",
                "no_such_link",
            ))
        }),
        case("urdf: unknown base", &["no_such_base"], || {
            fails(Chain::from_urdf_str(
                PANDA_BEAM_URDF,
                "no_such_base",
                "beam",
            ))
        }),
        case(
            "urdf: frame not below base",
            &["beam", "panda_link0"],
            || fails(Chain::from_urdf_str(PANDA_BEAM_URDF, "beam", "panda_link0")),
        ),
        case("urdf: NaN origin", &["panda_joint1", "origin"], || {
            let xml = PANDA_BEAM_URDF.replacen("xyz=\"0 0 0.333\"", "xyz=\"0 0 NaN\"", 1);
            assert_ne!(xml, PANDA_BEAM_URDF, "the corpus edit must apply");
            fails(Chain::from_urdf_str(&xml, "panda_link0", "beam"))
        }),
        case("urdf: zero axis", &["axis"], || {
            let xml = PANDA_BEAM_URDF.replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 0\"/>", 1);
            assert_ne!(xml, PANDA_BEAM_URDF, "the corpus edit must apply");
            fails(Chain::from_urdf_str(&xml, "panda_link0", "beam"))
        }),
        case("urdf file: missing", &["no_such_file.urdf"], || {
            fails(Chain::from_urdf_file(
                tmp("no_such_file.urdf"),
                "panda_link0",
                "beam",
            ))
        }),
        case(
            "urdf file: a directory",
            &["beam_handling_bad_input"],
            || {
                let dir = tmp("x").parent().unwrap().to_path_buf();
                fails(Chain::from_urdf_file(dir, "panda_link0", "beam"))
            },
        ),
        case("urdf file: binary", &["binary.urdf"], || {
            let p = write_tmp("binary.urdf", &[0xff, 0xfe, 0x00, 0x80, 0xc3, 0x28]);
            fails(Chain::from_urdf_file(p, "panda_link0", "beam"))
        }),
    ]
}

/// Replay a valid synthetic log with the smoothing derivative's half-width set
/// to `samples`.
fn replay_with_half_width(samples: usize) -> Outcome {
    let text = log_text(200, |k| k as i64);
    let log = parse_log_bytes(text.as_bytes(), "ok.csv", &LogOptions::default()).unwrap();
    let options = ReplayOptions {
        derivative_half_width: samples,
        ..ReplayOptions::default()
    };
    fails(replay_signals(
        &chain(),
        &log,
        BeamParams::estimated(),
        &options,
    ))
}

fn log_cases() -> Vec<Case> {
    let opts = LogOptions::default();
    vec![
        case(
            "log: missing file",
            &["no_such_log.csv", "path"],
            move || fails(read_log(tmp("no_such_log.csv"), &opts)),
        ),
        case("log: empty file", &["empty.csv", "empty"], move || {
            fails(read_log(write_tmp("empty.csv", b""), &opts))
        }),
        case(
            "log: blank lines only",
            &["blank.csv", "empty"],
            move || fails(read_log(write_tmp("blank.csv", b"\n\n  \n"), &opts)),
        ),
        case("log: no known columns", &["duration"], move || {
            fails(read_log(write_tmp("cols.csv", b"a,b,c\n1,2,3\n"), &opts))
        }),
        case("log: binary bytes", &["bin.csv"], move || {
            let bytes: Vec<u8> = (0..2048u32)
                .map(|i| (i.wrapping_mul(40503) >> 5) as u8)
                .collect();
            fails(read_log(write_tmp("bin.csv", &bytes), &opts))
        }),
        case("log: truncated row", &["cells", "line"], move || {
            let mut s = log_text(6, |k| k as i64);
            s.truncate(s.len() - 20);
            fails(parse_log_bytes(s.as_bytes(), "cut.csv", &opts))
        }),
        case("log: truncated gzip", &["gz.csv.gz"], move || {
            let text = log_text(200, |k| k as i64);
            let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
            enc.write_all(text.as_bytes()).unwrap();
            let gz = enc.finish().unwrap();
            fails(read_log(write_tmp("gz.csv.gz", &gz[..gz.len() / 2]), &opts))
        }),
        case("log: header only", &["rows", "4"], move || {
            fails(parse_log_bytes(
                log_text(0, |k| k as i64).as_bytes(),
                "h.csv",
                &opts,
            ))
        }),
        case("log: NaN cell", &["nan", "finite"], move || {
            let s = log_text(6, |k| k as i64).replacen(",0.1", ",nan", 30);
            fails(parse_log_bytes(s.as_bytes(), "nan.csv", &opts))
        }),
        case("log: time going back", &["time", "5"], move || {
            let s = log_text(6, |k| if k == 3 { 0 } else { 5 * k as i64 });
            fails(parse_log_bytes(s.as_bytes(), "back.csv", &opts))
        }),
        case("log: huge time gap", &["gap.csv", "ms"], move || {
            let s = log_text(6, |k| if k < 5 { k as i64 } else { 1_000_000_000_000 });
            fails(parse_log_bytes(s.as_bytes(), "gap.csv", &opts))
        }),
        case(
            "replay: derivative half-width 0",
            &["derivative_half_width", "1 to 1000"],
            move || replay_with_half_width(0),
        ),
        case(
            "replay: derivative half-width 1e6",
            &["1000000", "1 to 1000"],
            move || replay_with_half_width(1_000_000),
        ),
        case("log: i64 extreme stamps", &["ext.csv"], move || {
            let s = log_text(6, |k| match k {
                0 => i64::MIN,
                5 => i64::MAX,
                _ => i64::MIN + k as i64,
            });
            fails(parse_log_bytes(s.as_bytes(), "ext.csv", &opts))
        }),
    ]
}

fn shaper_cases() -> Vec<Case> {
    let zv = |w: f64, z: f64| fails(Shaper::design(ShaperKind::Zv, w, z));
    vec![
        case("shaper: omega_n 1e-300", &["1e-300", "rad/s"], move || {
            zv(1e-300, 0.0)
        }),
        case("shaper: omega_n 1e300", &["1e300", "rad/s"], move || {
            zv(1e300, 0.0)
        }),
        case("shaper: omega_n NaN", &["NaN", "positive"], move || {
            zv(f64::NAN, 0.0)
        }),
        case("shaper: omega_n inf", &["inf"], move || {
            zv(f64::INFINITY, 0.0)
        }),
        case("shaper: omega_n -1", &["-1", "positive"], move || {
            zv(-1.0, 0.0)
        }),
        case("shaper: omega_n 0", &["omega_n = 0"], move || zv(0.0, 0.0)),
        case(
            "shaper: ZVDD at 0.05 rad/s lasts > 60 s",
            &["ZVDD", "60", "omega_n"],
            || fails(Shaper::design(ShaperKind::Zvdd, 0.05, 0.0)),
        ),
        case("shaper: zeta 1", &["zeta = 1", "[0, 1)"], move || {
            zv(18.57, 1.0)
        }),
        case("shaper: zeta NaN", &["NaN"], move || zv(18.57, f64::NAN)),
        case("shaper: zeta -0.1", &["-0.1"], move || zv(18.57, -0.1)),
        case("shaper: EI tolerance 0.7", &["0.7", "0.05"], || {
            fails(Shaper::design_with_tolerance(
                ShaperKind::Ei,
                18.57,
                0.005,
                0.7,
            ))
        }),
        case("shaper: EI tolerance NaN", &["NaN", "0.05"], || {
            fails(Shaper::design_with_tolerance(
                ShaperKind::Ei3,
                18.57,
                0.005,
                f64::NAN,
            ))
        }),
        case("shaper: unknown kind", &["XYZ", "ZVD"], || {
            fails("XYZ".parse::<ShaperKind>())
        }),
        case(
            "shaper: CUSTOM is not designed",
            &["CUSTOM", "custom"],
            || fails(Shaper::design(ShaperKind::Custom, 18.57, 0.0)),
        ),
        case(
            "shaper: custom lasting 1e6 s",
            &["CUSTOM", "1e6", "60"],
            || fails(Shaper::custom(vec![0.5, 0.5], vec![0.0, 1e6], 18.57, 0.0)),
        ),
        case("shaper: custom NaN time", &["finite"], || {
            fails(Shaper::custom(
                vec![0.5, 0.5],
                vec![0.0, f64::NAN],
                18.57,
                0.0,
            ))
        }),
        case("shaper: custom no impulses", &["0 amplitudes"], || {
            fails(Shaper::custom(vec![], vec![], 18.57, 0.0))
        }),
        case("shaper: snap at dt 1e-7", &["1e-7", "coarser"], || {
            fails(Shaper::design(ShaperKind::Zv, 0.2, 0.0).unwrap().snap(1e-7))
        }),
        case("shaper: snap at dt NaN", &["NaN", "positive"], || {
            fails(
                Shaper::design(ShaperKind::Zv, 18.57, 0.0)
                    .unwrap()
                    .snap(f64::NAN),
            )
        }),
        case(
            "shaper: curve with 0 points",
            &["0 curve points", "101"],
            || {
                let zv = Shaper::design(ShaperKind::Zv, 18.57, 0.0).unwrap();
                fails(zv.sensitivity_curve(0))
            },
        ),
        case(
            "shaper: curve with 1e9 points",
            &["1000000000", "1000000"],
            || {
                let zv = Shaper::design(ShaperKind::Zv, 18.57, 0.0).unwrap();
                fails(zv.sensitivity_curve(1_000_000_000))
            },
        ),
        case(
            "shaper: curve over [NaN, 1.5]",
            &["NaN", "0 < lo <= hi"],
            || {
                let zv = Shaper::design(ShaperKind::Zv, 18.57, 0.0).unwrap();
                fails(zv.sensitivity_curve_over(f64::NAN, 1.5, 11, 0.0))
            },
        ),
        case(
            "shaper: curve over [1.5, 0.5]",
            &["[1.5, 0.5]", "lo <= hi"],
            || {
                let zv = Shaper::design(ShaperKind::Zv, 18.57, 0.0).unwrap();
                fails(zv.sensitivity_curve_over(1.5, 0.5, 11, 0.0))
            },
        ),
        case("shaper: curve over [0, 1]", &["[0, 1]", "0 < lo"], || {
            let zv = Shaper::design(ShaperKind::Zv, 18.57, 0.0).unwrap();
            fails(zv.sensitivity_curve_over(0.0, 1.0, 11, 0.0))
        }),
        case(
            "shaper: curve at plant zeta 2",
            &["zeta = 2", "0 <= zeta < 1"],
            || {
                let zv = Shaper::design(ShaperKind::Zv, 18.57, 0.0).unwrap();
                fails(zv.sensitivity_curve_over(0.5, 1.5, 11, 2.0))
            },
        ),
        case(
            "shaper: insensitivity at tolerance NaN",
            &["NaN", "0.05"],
            || {
                let zv = Shaper::design(ShaperKind::Zv, 18.57, 0.0).unwrap();
                fails(zv.insensitivity(f64::NAN))
            },
        ),
        case(
            "shaper: insensitivity at tolerance -1",
            &["-1", "> 0"],
            || {
                let zv = Shaper::design(ShaperKind::Zv, 18.57, 0.0).unwrap();
                fails(zv.insensitivity(-1.0))
            },
        ),
        case(
            "shaper: edited to last 1e9 s, then snapped",
            &["1e9", "60"],
            || {
                let mut s = Shaper::design(ShaperKind::Zv, 18.57, 0.0).unwrap();
                s.times[1] = 1e9;
                fails(s.snap(1e-3))
            },
        ),
    ]
}

fn execution_cases() -> Vec<Case> {
    let model = || planner().setup_model().unwrap();
    let x0 = move || model().rest_state(&PaperTask::T1.task(0.44).q0).unwrap();
    let sim = move |controls: DMatrix<f64>, h: f64, dt: f64, settle: f64| {
        let options = SimulationOptions {
            dt,
            settle_time: settle,
        };
        fails(simulate(&model(), &x0(), &controls, h, &options))
    };
    let u = || DMatrix::from_element(10, 7, 0.1);
    vec![
        case("simulate: dt 1e-300", &["1e-300", "larger dt"], move || {
            sim(u(), 0.01, 1e-300, 1.0)
        }),
        case(
            "simulate: settle_time 1e300",
            &["1e300", "settle_time"],
            move || sim(u(), 0.01, 1e-3, 1e300),
        ),
        case(
            "simulate: settle_time 1e4 s",
            &["samples", "1000000"],
            move || sim(u(), 0.01, 1e-3, 1e4),
        ),
        case(
            "simulate: settle_time NaN",
            &["settle_time", "NaN"],
            move || sim(u(), 0.01, 1e-3, f64::NAN),
        ),
        case("simulate: dt NaN", &["dt", "NaN"], move || {
            sim(u(), 0.01, f64::NAN, 1.0)
        }),
        case("simulate: dt 0", &["dt", "> 0"], move || {
            sim(u(), 0.01, 0.0, 1.0)
        }),
        case(
            "simulate: h not a multiple of dt",
            &["h", "multiple"],
            move || sim(u(), 0.0105, 1e-3, 1.0),
        ),
        case("simulate: h inf", &["h", "inf"], move || {
            sim(u(), f64::INFINITY, 1e-3, 1.0)
        }),
        case(
            "simulate: controls NaN",
            &["controls", "index 15"],
            move || {
                let mut c = u();
                c[(2, 1)] = f64::NAN;
                sim(c, 0.01, 1e-3, 1.0)
            },
        ),
        case(
            "simulate: controls of 3 columns",
            &["controls", "3", "7"],
            move || sim(DMatrix::zeros(10, 3), 0.01, 1e-3, 1.0),
        ),
        case(
            "simulate: diverging controls",
            &["diverged", "t ="],
            move || sim(DMatrix::from_element(10, 7, 1e300), 0.01, 1e-3, 0.1),
        ),
        case("execute: q0 of 2 joints", &["2", "7"], move || {
            let motion = Motion {
                q0: vec![0.0; 2],
                controls: u(),
                step: 0.01,
            };
            fails(Plant::Setup(model()).execute(
                &motion,
                &Limits::panda(),
                &SimulationOptions::default(),
            ))
        }),
        case("execute: settle_time 1e300", &["settle_time"], move || {
            let motion = Motion {
                q0: PaperTask::T1.task(0.44).q0,
                controls: u(),
                step: 0.01,
            };
            let options = SimulationOptions {
                dt: 1e-3,
                settle_time: 1e300,
            };
            fails(Plant::Setup(model()).execute(&motion, &Limits::panda(), &options))
        }),
        case("free oscillation: dt NaN", &["dt", "NaN"], || {
            fails(free_oscillation(&[0.0, 1.0, 0.0, -1.0], f64::NAN, 0.0))
        }),
        case("free oscillation: empty signal", &["oscillation"], || {
            fails(free_oscillation(&[], 1e-3, 0.0))
        }),
        case("trajectory: NaN position", &["finite"], || {
            let mut q = DMatrix::zeros(3, 7);
            q[(1, 1)] = f64::NAN;
            fails(JointTrajectory::new(
                1e-3,
                q,
                DMatrix::zeros(3, 7),
                DMatrix::zeros(3, 7),
            ))
        }),
        case("trajectory: shapes differ", &["3", "4"], || {
            fails(JointTrajectory::new(
                1e-3,
                DMatrix::zeros(3, 7),
                DMatrix::zeros(4, 7),
                DMatrix::zeros(3, 7),
            ))
        }),
        case("trajectory: dt 0", &["dt = 0", "positive"], || {
            fails(JointTrajectory::new(
                0.0,
                DMatrix::zeros(3, 7),
                DMatrix::zeros(3, 7),
                DMatrix::zeros(3, 7),
            ))
        }),
        case("trajectory: resample to dt 1e-15", &["1e-15"], || {
            fails(small_trajectory().resample_held(1e-15))
        }),
    ]
}

fn writer_cases() -> Vec<Case> {
    let missing_dir = || {
        PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
            .join("beam_handling_no_such_dir")
            .join("out.csv")
    };
    vec![
        case(
            "csv: velocity into a missing directory",
            &["beam_handling_no_such_dir", "out.csv"],
            move || fails(small_trajectory().write_velocity_csv(missing_dir(), &Limits::panda())),
        ),
        case(
            "csv: state onto a directory",
            &["beam_handling_bad_input"],
            || {
                let dir = tmp("x").parent().unwrap().to_path_buf();
                fails(small_trajectory().write_state_csv(dir, &Limits::panda()))
            },
        ),
        case(
            "csv: read state from a missing file",
            &["missing_state.csv"],
            || fails(JointTrajectory::read_state_csv(tmp("missing_state.csv"))),
        ),
        case("csv: read state from garbage", &["garbage.csv"], || {
            let p = write_tmp("garbage.csv", b"\x00\x01\x02,zz\n1,2\n");
            fails(JointTrajectory::read_state_csv(p))
        }),
        case(
            "csv: solution into a missing directory",
            &["beam_handling_no_such_dir", "out.csv"],
            move || {
                let opt = planner()
                    .plan(&PaperTask::T1.task(0.44), PlanModel::RigidArm)
                    .unwrap();
                fails(opt.write_solution_csv(missing_dir()))
            },
        ),
    ]
}

#[test]
fn bad_input_corpus_errors_without_panics() {
    let cases: Vec<Case> = [
        settings_cases(),
        task_cases(),
        urdf_cases(),
        log_cases(),
        shaper_cases(),
        execution_cases(),
        writer_cases(),
    ]
    .into_iter()
    .flatten()
    .collect();
    // The default hook would print every caught panic; the summary says it.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut panics = Vec::new();
    let mut accepted = Vec::new();
    let mut vague = Vec::new();
    for c in &cases {
        match catch_unwind(AssertUnwindSafe(|| (c.run)())) {
            Err(p) => {
                let msg = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                panics.push(format!("{}: {msg}", c.name));
            }
            Ok(Ok(())) => accepted.push(c.name),
            Ok(Err(e)) => {
                let msg = e.to_string();
                let lower = msg.to_lowercase();
                let missing: Vec<_> = c
                    .needles
                    .iter()
                    .filter(|n| !lower.contains(&n.to_lowercase()))
                    .collect();
                if !missing.is_empty() {
                    vague.push(format!("{}: {msg:?} lacks {missing:?}", c.name));
                }
            }
        }
    }
    std::panic::set_hook(hook);
    println!("{} inputs, {} panics", cases.len(), panics.len());
    for line in panics.iter().chain(&vague) {
        println!("  {line}");
    }
    assert!(panics.is_empty(), "panics:\n{}", panics.join("\n"));
    assert!(accepted.is_empty(), "accepted bad input: {accepted:?}");
    assert!(vague.is_empty(), "messages:\n{}", vague.join("\n"));
}
