//! Estimation on the paper's real Franka logs (`data/` in the repository): Table II's V
//! ratios, the per-condition ω_n, the analytical Table I rows, and typed errors
//! for bad logs. The logs are parsed once per test binary (OnceLock).

use approx::assert_abs_diff_eq;
use beam_handling::Error;
use beam_handling::estimation::*;
use beam_handling::kinematics::Chain;
use beam_handling::model::ModelError;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

#[path = "common/data.rs"]
mod data;
#[path = "common/scratch.rs"]
mod scratch;

/// Decompressed CSV text of a log.
fn csv_text(rel: &str) -> String {
    let bytes = std::fs::read(data::logs_dir().join(rel)).expect("read log");
    let mut s = String::new();
    flate2::read::GzDecoder::new(&bytes[..])
        .read_to_string(&mut s)
        .expect("gunzip log");
    s
}

const PARAM_LOG: &str = "param_estimation_ICRA/ocp_Z_15cm_0.42s_1.csv.gz";

#[test]
fn reads_a_log() {
    let log = read_log(data::logs_dir().join(PARAM_LOG), &LogOptions::default()).unwrap();
    assert_eq!(log.dof(), 7);
    assert_eq!(log.rows, 10_622); // 10 623 data rows minus the dropped first one
    assert_eq!(log.missing_samples, 50);
    assert_eq!(log.len(), log.rows + log.missing_samples);
    assert_abs_diff_eq!(log.dt, 1e-3);
    // The start pose is q_O1 (with the URDF's 1.57075 ≈ π/2).
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, FRAC_PI_6};
    let q0 = [
        -FRAC_PI_2,
        -FRAC_PI_6,
        0.0,
        -4.0 * FRAC_PI_6,
        0.0,
        FRAC_PI_2,
        FRAC_PI_4,
    ];
    for (i, q) in q0.iter().enumerate() {
        assert_abs_diff_eq!(log.q[(0, i)], q, epsilon = 5e-3);
    }
    // Keeping the first row and not resampling: one more row, no filled samples.
    let raw = read_log(
        data::logs_dir().join(PARAM_LOG),
        &LogOptions {
            drop_first_row: false,
            resampling: Resampling::None,
        },
    )
    .unwrap();
    assert_eq!(raw.rows, log.rows + 1);
    assert_eq!(raw.len(), raw.rows);
    // Plain CSV gives the same as gzip.
    let text = csv_text(PARAM_LOG);
    let plain = parse_log_bytes(text.as_bytes(), "plain", &LogOptions::default()).unwrap();
    assert_eq!(plain, log);
}

#[test]
fn resampling_interpolates_across_gaps() {
    // Recorded samples are kept exactly; the filled ones lie between neighbours
    // for these smooth, slowly varying channels.
    let text = csv_text(PARAM_LOG);
    let stamps: Vec<i64> = text
        .lines()
        .skip(2)
        .map(|l| l.split(',').next().unwrap().trim().parse().unwrap())
        .collect();
    let log = read_log(data::logs_dir().join(PARAM_LOG), &LogOptions::default()).unwrap();
    let raw = read_log(
        data::logs_dir().join(PARAM_LOG),
        &LogOptions {
            resampling: Resampling::None,
            ..Default::default()
        },
    )
    .unwrap();
    let t0 = stamps[0];
    let mut gaps = 0;
    for (r, w) in stamps.windows(2).enumerate() {
        let (a, b) = ((w[0] - t0) as usize, (w[1] - t0) as usize);
        for c in 0..7 {
            assert_eq!(log.tau_ext[(a, c)], raw.tau_ext[(r, c)]);
            assert_eq!(log.q[(b, c)], raw.q[(r + 1, c)]);
        }
        if b - a > 1 {
            gaps += 1;
            assert!(b - a <= 6, "gap of {} ms", b - a);
            for k in a + 1..b {
                for c in 0..7 {
                    let (ya, yb, y) = (log.q[(a, c)], log.q[(b, c)], log.q[(k, c)]);
                    let spread = (ya - yb).abs().max(1e-4);
                    assert!(y >= ya.min(yb) - spread && y <= ya.max(yb) + spread);
                }
            }
        }
    }
    assert!(gaps > 0);
}

fn expect_err(text: &str) -> EstimationError {
    match parse_log_bytes(text.as_bytes(), "test.csv", &LogOptions::default()) {
        Ok(_) => panic!("bad log accepted"),
        Err(e) => e,
    }
}

#[test]
fn truncated_gzip_is_an_error_with_line() {
    let bytes = std::fs::read(data::logs_dir().join(PARAM_LOG)).unwrap();
    let cut = &bytes[..bytes.len() / 2];
    match parse_log_bytes(cut, "cut.csv.gz", &LogOptions::default()) {
        Err(EstimationError::Truncated { line, .. }) => assert!(line > 1000, "line {line}"),
        other => panic!("expected Truncated, got {other:?}"),
    }
    // The same through the file API.
    let dir = scratch::scratch("estimation");
    let path = dir.path().join("cut.csv.gz");
    std::fs::File::create(&path)
        .unwrap()
        .write_all(cut)
        .unwrap();
    let e = read_log(&path, &LogOptions::default()).unwrap_err();
    std::fs::remove_file(&path).ok();
    assert!(matches!(e, EstimationError::Truncated { .. }), "{e}");
    assert!(e.to_string().contains("truncated"));
}

#[test]
fn missing_column_is_named() {
    let text = csv_text(PARAM_LOG).replacen(" dq[3]", " dq_x[3]", 1);
    match expect_err(&text) {
        EstimationError::MissingColumn { column, .. } => assert_eq!(column, "dq[3]"),
        other => panic!("expected MissingColumn, got {other:?}"),
    }
    let text = csv_text(PARAM_LOG).replacen("duration", "time", 1);
    assert!(
        matches!(expect_err(&text), EstimationError::MissingColumn { column, .. } if column == "duration")
    );
}

/// Replace cell `col` of 1-based file line `line`.
fn with_cell(text: &str, line: usize, col: usize, cell: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut cells: Vec<&str> = lines[line - 1].split(',').collect();
    cells[col] = cell;
    lines[line - 1] = cells.join(",");
    lines.join("\n")
}

#[test]
fn garbage_cell_gives_line_and_column() {
    let text = with_cell(&csv_text(PARAM_LOG), 100, 16, "1.2.3");
    match expect_err(&text) {
        EstimationError::BadCell {
            line, column, cell, ..
        } => {
            assert_eq!(
                (line, column.as_str(), cell.as_str()),
                (100, "tau_ext_hat_filtered[1]", "1.2.3")
            )
        }
        other => panic!("expected BadCell, got {other:?}"),
    }
    let text = with_cell(&csv_text(PARAM_LOG), 5000, 3, "nan");
    assert!(matches!(
        expect_err(&text),
        EstimationError::BadCell { line: 5000, .. }
    ));
    let text = with_cell(&csv_text(PARAM_LOG), 7, 0, "12.5");
    assert!(matches!(
        expect_err(&text),
        EstimationError::BadCell { line: 7, .. }
    ));
}

#[test]
fn structural_errors() {
    let text = csv_text(PARAM_LOG);
    // Time going backwards at line 50 (line 49's stamp repeated).
    let stamp49 = text
        .lines()
        .nth(48)
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .to_string();
    let bad = with_cell(&text, 50, 0, &stamp49);
    assert!(matches!(
        expect_err(&bad),
        EstimationError::NonMonotonicTime { line: 50, .. }
    ));
    // A row cut short.
    let mut lines: Vec<&str> = text.lines().collect();
    let short = &lines[300][..lines[300].len() / 2];
    lines[300] = short;
    assert!(matches!(
        expect_err(&lines.join("\n")),
        EstimationError::WrongCellCount {
            line: 301,
            expected: 22,
            ..
        }
    ));
    // Too few rows, empty file, duplicate column.
    let head: Vec<&str> = text.lines().take(4).collect();
    assert!(matches!(
        expect_err(&head.join("\n")),
        EstimationError::TooFewRows { rows: 2, .. }
    ));
    assert!(matches!(expect_err(""), EstimationError::Empty { .. }));
    let dup = text.replacen(" q[1],", " q[0],", 1);
    assert!(matches!(
        expect_err(&dup),
        EstimationError::DuplicateColumn { .. }
    ));
    // Missing file.
    let e = read_log("/nonexistent/log.csv.gz", &LogOptions::default()).unwrap_err();
    assert!(matches!(e, EstimationError::Io { .. }));
}

#[test]
fn column_less_and_non_text_logs() {
    // Blank lines only: no header.
    assert!(matches!(
        expect_err("\n  \n\t\n"),
        EstimationError::Empty { .. }
    ));
    // A header without the channel columns, and one without any separator.
    assert!(matches!(
        expect_err("duration\n1\n2\n3\n4\n5\n"),
        EstimationError::MissingColumn { column, .. } if column == "q[0]"
    ));
    assert!(matches!(
        expect_err("no columns here\n1\n"),
        EstimationError::MissingColumn { column, .. } if column == "duration"
    ));
    // A cell that is not text names its line and column.
    let text = csv_text(PARAM_LOG);
    let mut bytes = with_cell(&text, 42, 5, "XX").into_bytes();
    let at = bytes.windows(2).position(|w| w == b"XX").unwrap();
    bytes[at] = 0xff;
    match parse_log_bytes(&bytes, "bin.csv", &LogOptions::default()) {
        Err(EstimationError::BadCell { line, column, .. }) => {
            assert_eq!((line, column.as_str()), (42, "q[4]"))
        }
        other => panic!("expected BadCell, got {other:?}"),
    }
    let header = [
        &b"duration, q[0]\xff\n"[..],
        &text.as_bytes()[text.find('\n').unwrap()..],
    ]
    .concat();
    assert!(matches!(
        parse_log_bytes(&header, "bin.csv", &LogOptions::default()),
        Err(EstimationError::BadCell { line: 1, column, .. }) if column == "#2"
    ));
    // The message names the file, the line and the column.
    let e = expect_err(&with_cell(&text, 100, 16, "abc"));
    let msg = e.to_string();
    for part in ["test.csv", "line 100", "tau_ext_hat_filtered[1]", "'abc'"] {
        assert!(msg.contains(part), "{msg}");
    }
}

#[test]
fn analytical_table_i_rows() {
    let beam = EulerBernoulliBeam::rectangular(0.52, 0.08, 1e-3, 190e9, 7870.0).unwrap();
    assert_abs_diff_eq!(beam.mass_per_length, 0.6296, epsilon = 1e-12);
    assert_abs_diff_eq!(beam.flexural_rigidity, 1.266_666_666_7, epsilon = 1e-9);
    let w = beam.orientation_frequencies(9.81).unwrap();
    assert_abs_diff_eq!(w.o1, 18.44, epsilon = 0.01);
    assert_abs_diff_eq!(w.o2, 17.92, epsilon = 0.01);
    assert_abs_diff_eq!(w.o3, 18.95, epsilon = 0.01);
    // The length relations recover the pendulum length L = 0.52 m.
    assert_abs_diff_eq!(
        equivalent_length(w.o1, w.o2, 9.81).unwrap(),
        0.52,
        epsilon = 1e-9
    );
    assert_abs_diff_eq!(
        equivalent_length(w.o3, w.o1, 9.81).unwrap(),
        0.52,
        epsilon = 1e-9
    );
}

// ---------- with kinematics: the paper's tables from the logs ----------

struct Data {
    /// Parameter-estimation runs, keyed "Z_15cm" etc., in repetition order.
    param: BTreeMap<String, Vec<Wrenches>>,
    /// Vibration-suppression runs, keyed by file stem ("OCP_T1_0.44s").
    vibration: BTreeMap<String, Wrenches>,
}

fn chain() -> Chain {
    Chain::from_urdf_file(data::authors_urdf(), "panda_link0", "pendulum_rod")
        .expect("load the authors' URDF")
}

fn logs_in(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("list logs")
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(".csv.gz"))
        .collect();
    v.sort();
    v
}

fn stem(p: &Path) -> String {
    p.file_name()
        .unwrap()
        .to_string_lossy()
        .trim_end_matches(".csv.gz")
        .to_string()
}

fn data() -> &'static Data {
    static DATA: OnceLock<Data> = OnceLock::new();
    DATA.get_or_init(|| {
        let chain = chain();
        let load = |p: &PathBuf| {
            let log = read_log(p, &LogOptions::default()).unwrap();
            (stem(p), estimate_wrenches(&chain, &log).unwrap())
        };
        let param: Vec<(String, Wrenches)> =
            logs_in(&data::logs_dir().join("param_estimation_ICRA"))
                .par_iter()
                .map(load)
                .collect();
        let vibration = logs_in(&data::logs_dir().join("vibration_suppression_ICRA"))
            .par_iter()
            .map(load)
            .collect();
        let mut grouped: BTreeMap<String, Vec<Wrenches>> = BTreeMap::new();
        for (name, w) in param {
            // ocp_<axis>_<amp>_<tf>_<rep>
            let parts: Vec<&str> = name.split('_').collect();
            grouped
                .entry(format!("{}_{}", parts[1], parts[2]))
                .or_default()
                .push(w);
        }
        Data {
            param: grouped,
            vibration,
        }
    })
}

/// V of a vibration-suppression run (t_exec from its file name).
fn v_of(name: &str) -> f64 {
    let w = &data().vibration[name];
    let t_exec: f64 = name
        .rsplit('_')
        .next()
        .unwrap()
        .trim_end_matches('s')
        .parse()
        .unwrap();
    let tau = w.component(WrenchComponent::BEAM_TORQUE_Z).unwrap();
    residual_vibration(tau, w.dt, t_exec, &VibrationOptions::default())
        .unwrap()
        .value
}

#[test]
fn table_ii_ratios() {
    // (run, its task's aOCP run, paper's V/V_aOCP × 100)
    let table = [
        ("OCP_T1_0.44s", "aOCP_T1_0.44s", 3.47),
        ("OCP_T1_0.50s", "aOCP_T1_0.44s", 3.63),
        ("OCP_T1_0.56s", "aOCP_T1_0.44s", 2.80),
        ("csZVIS_T1_0.56s", "aOCP_T1_0.44s", 4.47),
        ("OCP_T2_0.46s", "aOCP_T2_0.46s", 8.81),
        ("OCP_T2_0.55s", "aOCP_T2_0.46s", 3.51),
        ("OCP_T2_0.62s", "aOCP_T2_0.46s", 2.64),
        ("csZVIS_T2_0.62s", "aOCP_T2_0.46s", 2.92),
        ("OCP_T3_0.81s", "aOCP_T3_0.81s", 9.63),
    ];
    for (run, base, paper) in table {
        let ratio = 100.0 * v_of(run) / v_of(base);
        println!("{run:16} V/V_aOCP = {ratio:6.3} %  (paper {paper:.2})");
        assert_abs_diff_eq!(ratio, paper, epsilon = 0.01);
    }
}

/// The authors' estimation windows (start, end), s, per condition.
const WINDOWS: [(&str, (f64, f64)); 9] = [
    ("Z_15cm", (4.5, 10.0)),
    ("Z_25cm", (4.5, 10.0)),
    ("Z_35cm", (6.0, 10.0)),
    ("Xup_15cm", (6.0, 10.0)),
    ("Xup_25cm", (5.0, 10.0)),
    ("Xup_35cm", (3.0, 10.0)),
    ("Xdown_15cm", (6.0, 10.0)),
    ("Xdown_25cm", (5.0, 10.0)),
    ("Xdown_35cm", (3.0, 10.0)),
];

fn condition(name: &str) -> DecrementEstimate {
    let window = WINDOWS.iter().find(|(n, _)| *n == name).unwrap().1;
    estimate_condition_from_wrenches(
        &data().param[name],
        WrenchComponent::BASE_TORQUE_Y,
        window,
        &DecrementOptions::default(),
    )
    .unwrap()
}

#[test]
fn per_condition_natural_frequency() {
    for (name, _) in WINDOWS {
        let e = condition(name);
        println!(
            "{name:11} reps {}  ω_n = {:.4} rad/s  ζ = {:.4} %  T = {:.5} s  δ = {:.5}  peaks {}",
            data().param[name].len(),
            e.omega_n,
            100.0 * e.zeta,
            e.period,
            e.log_decrement,
            e.peaks.len()
        );
    }
    assert_abs_diff_eq!(condition("Z_15cm").omega_n, 18.57, epsilon = 0.06);
    assert_abs_diff_eq!(condition("Xup_35cm").omega_n, 17.61, epsilon = 0.06);
    assert_abs_diff_eq!(condition("Xdown_25cm").omega_n, 19.19, epsilon = 0.06);
}

#[test]
fn wrench_is_the_least_squares_solution_and_rotates_into_the_beam_frame() {
    let chain = chain();
    let log = read_log(data::logs_dir().join(PARAM_LOG), &LogOptions::default()).unwrap();
    let w = estimate_wrenches(&chain, &log).unwrap();
    let mut fk = beam_handling::kinematics::FrameKinematics::new(7);
    for k in [0, 300, 5000] {
        let q: Vec<f64> = (0..7).map(|i| log.q[(k, i)]).collect();
        chain.pose_jacobian(&q, &mut fk).unwrap();
        let f0 = nalgebra::DVector::from_iterator(6, (0..6).map(|i| w.base[(k, i)]));
        let tau = nalgebra::DVector::from_iterator(7, (0..7).map(|i| log.tau_ext[(k, i)]));
        // Normal equations: J (Jᵀ F₀ − τ) = 0.
        let r = &fk.jacobian * (fk.jacobian.transpose() * &f0 - &tau);
        assert!(
            r.norm() < 1e-10 * (1.0 + tau.norm()),
            "normal-equation residual {}",
            r.norm()
        );
        // F_b = blockdiag(R, R)ᵀ F₀.
        let rt = fk.rotation.transpose();
        let fb = rt * f0.fixed_rows::<3>(0);
        let tb = rt * f0.fixed_rows::<3>(3);
        for i in 0..3 {
            assert_abs_diff_eq!(w.beam[(k, i)], fb[i], epsilon = 1e-12);
            assert_abs_diff_eq!(w.beam[(k, 3 + i)], tb[i], epsilon = 1e-12);
        }
    }
    // At the start poses z_b = −Y₀, so τ_y⁰ = −τ_z^b (to the URDF's 1.57075 ≈ π/2).
    for (name, runs) in &data().param {
        let (ty, tz) = (
            runs[0].component(WrenchComponent::BASE_TORQUE_Y).unwrap(),
            runs[0].component(WrenchComponent::BEAM_TORQUE_Z).unwrap(),
        );
        for k in [0, 50] {
            assert_abs_diff_eq!(ty[k], -tz[k], epsilon = 2e-3 * (1.0 + ty[k].abs()));
        }
        assert!(ty[0].abs() > 0.05, "{name}: no static beam moment at rest");
    }
    // A bad component index is an error, not a panic.
    assert!(
        w.component(WrenchComponent {
            frame: WrenchFrame::Beam,
            index: 6
        })
        .is_err()
    );
}

#[test]
fn table_i_data_driven_rows() {
    let orientation = |prefix: &str| {
        let runs: Vec<DecrementEstimate> = WINDOWS
            .iter()
            .filter(|(n, _)| n.starts_with(prefix))
            .map(|(n, _)| condition(n))
            .collect();
        assert_eq!(runs.len(), 3);
        let o = combine_orientation(&runs).unwrap();
        assert_abs_diff_eq!(
            o.omega_n,
            runs.iter().map(|e| e.omega_n).sum::<f64>() / 3.0,
            epsilon = 1e-12
        );
        assert_eq!(
            o.zeta,
            runs.iter().map(|e| e.zeta).fold(f64::INFINITY, f64::min)
        );
        o
    };
    let (o1, o2, o3) = (
        orientation("Z_"),
        orientation("Xup_"),
        orientation("Xdown_"),
    );
    println!("O1 {o1:?}\nO2 {o2:?}\nO3 {o3:?}");
    // Gravity lowers ω_n when it compresses the beam (O2) and raises it when it
    // extends it (O3). With the 3 of 6 repetitions published, O1 and O3 land
    // within 0.02 rad/s of the paper's 18.57 and 19.19, O2 0.11 below 17.61.
    assert!(o2.omega_n < o1.omega_n && o1.omega_n < o3.omega_n);
    assert_abs_diff_eq!(o1.omega_n, 18.57, epsilon = 0.03);
    assert_abs_diff_eq!(o3.omega_n, 19.19, epsilon = 0.03);
    assert_abs_diff_eq!(o2.omega_n, 17.61, epsilon = 0.15);
    for o in [o1, o2, o3] {
        assert!(o.zeta > 0.003 && o.zeta < 0.009, "ζ = {}", o.zeta);
    }
    // Equivalent lengths: O2 gives the shorter one (the paper's printed column is swapped).
    let l2 = equivalent_length(o1.omega_n, o2.omega_n, 9.81).unwrap();
    let l3 = equivalent_length(o3.omega_n, o1.omega_n, 9.81).unwrap();
    println!("l_O2 = {l2:.4} m, l_O3 = {l3:.4} m");
    assert!(
        l2 > 0.2 && l2 < 0.3 && l3 > 0.38 && l3 < 0.48,
        "l_O2 {l2}, l_O3 {l3}"
    );
}

#[test]
fn metric_window_and_bad_input() {
    let w = &data().vibration["aOCP_T1_0.44s"];
    let tau = w.component(WrenchComponent::BEAM_TORQUE_Z).unwrap();
    let v = residual_vibration(tau, w.dt, 0.44, &VibrationOptions::default()).unwrap();
    assert_abs_diff_eq!(v.start, 0.64, epsilon = 1e-12);
    // 0.1 + 0.50 + 0.1 = 0.7000000000000001 … /0.001 = 699.99…: floored to 699 as the authors' int().
    let v = residual_vibration(tau, w.dt, 0.50, &VibrationOptions::default()).unwrap();
    assert_abs_diff_eq!(v.start, 0.699, epsilon = 1e-12);
    assert!(residual_vibration(tau, w.dt, 9.0, &VibrationOptions::default()).is_err());
    assert!(residual_vibration(tau, w.dt, f64::NAN, &VibrationOptions::default()).is_err());
    assert!(residual_vibration(tau, 0.0, 0.44, &VibrationOptions::default()).is_err());
    // Estimation windows outside the data, or without ringing, are errors.
    let runs = &data().param["Z_15cm"];
    let c = WrenchComponent::BASE_TORQUE_Y;
    let opts = DecrementOptions::default();
    assert!(matches!(
        estimate_condition_from_wrenches(runs, c, (4.5, 20.0), &opts),
        Err(EstimationError::InvalidWindow { .. })
    ));
    assert!(matches!(
        estimate_condition_from_wrenches(runs, c, (4.5, 4.6), &opts),
        Err(EstimationError::TooFewPeaks { .. })
    ));
    assert!(estimate_condition_from_wrenches(&[], c, (4.5, 10.0), &opts).is_err());
}

#[test]
fn replay_explains_the_ring_down_up_to_the_observer_lag() {
    use beam_handling::model::BeamParams;
    let chain = chain();
    for (rel, expected_omega) in [
        ("vibration_suppression_ICRA/aOCP_T1_0.44s.csv.gz", 19.06),
        ("param_estimation_ICRA/ocp_Z_15cm_0.42s_1.csv.gz", 18.37),
    ] {
        let log = read_log(data::logs_dir().join(rel), &LogOptions::default()).unwrap();
        let r = replay(
            &chain,
            &log,
            BeamParams::estimated(),
            &ReplayOptions::default(),
        )
        .unwrap();
        println!("{rel}: {r:?}");
        // The motion ends ~0.1 s + t_exec after the first row.
        assert!(
            r.motion_end > 0.45 && r.motion_end < 0.6,
            "motion end {}",
            r.motion_end
        );
        let (m, p) = (r.measured.unwrap(), r.predicted.unwrap());
        assert_abs_diff_eq!(m.omega_n, expected_omega, epsilon = 0.02);
        // The pendulum rings within 1 % of the beam's frequency ...
        assert!(
            (p.omega_n - m.omega_n).abs() < 0.01 * m.omega_n,
            "{} vs {}",
            p.omega_n,
            m.omega_n
        );
        // ... but the filtered torque estimate lags it by ~50 ms: unshifted the
        // fit is poor, delayed it explains most of the signal.
        assert!(r.normalized_rms_error > 0.6);
        assert!(
            r.lagged.normalized_rms_error < 0.25,
            "lagged fit {:?}",
            r.lagged
        );
        assert!(
            r.lagged.lag > 0.03 && r.lagged.lag < 0.08,
            "lag {}",
            r.lagged.lag
        );
        assert!(r.lagged.scale < 0.0);
        // A consistent scale: the joint stiffness m l² ω_n² of a ~0.1–0.2 kg lumped mass.
        let mass = r.lagged.scale.abs() / (0.35f64.powi(2) * 18.57f64.powi(2));
        assert!(mass > 0.08 && mass < 0.25, "lumped mass {mass}");
    }
    // Bad input is an error.
    let log = read_log(data::logs_dir().join(PARAM_LOG), &LogOptions::default()).unwrap();
    let p = BeamParams::estimated();
    let window = ReplayOptions {
        window: Some((5.0, 50.0)),
        ..Default::default()
    };
    assert!(matches!(
        replay(&chain, &log, p, &window),
        Err(Error::Estimation(EstimationError::InvalidWindow { .. }))
    ));
    let bad = BeamParams { omega_n: -1.0, ..p };
    assert!(matches!(
        replay(&chain, &log, bad, &ReplayOptions::default()),
        Err(Error::Model(ModelError::InvalidParameter {
            name: "omega_n [rad/s]",
            ..
        }))
    ));
    let rest = ReplayOptions {
        rest_speed: f64::NAN,
        ..Default::default()
    };
    assert!(replay(&chain, &log, p, &rest).is_err());
}
