//! `paper-tables`: reproduce the paper's Tables I and II from the published
//! logs and print them next to the paper's values, with the sensitivity of
//! Table II to the processing details. The data folder holds
//! `param_estimation_ICRA/`, `vibration_suppression_ICRA/` and
//! `setup_descr_pend_fixed.urdf`.

use crate::chains;
use crate::error::{CliError, CliResult};
use beam_handling::estimation::*;
use beam_handling::kinematics::Chain;
use clap::Args;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Options of `paper-tables`.
#[derive(Debug, Args)]
pub struct PaperTablesArgs {
    /// The published data folder.
    #[arg(long, value_name = "DIR", default_value = "data")]
    data: PathBuf,
}

/// |g_z|, m/s².
const G: f64 = 9.81;

/// Conditions of the parameter-estimation runs and the authors' windows (s).
const CONDITIONS: [(&str, &str, f64, f64); 9] = [
    ("O1", "Z_15cm", 4.5, 10.0),
    ("O1", "Z_25cm", 4.5, 10.0),
    ("O1", "Z_35cm", 6.0, 10.0),
    ("O2", "Xup_15cm", 6.0, 10.0),
    ("O2", "Xup_25cm", 5.0, 10.0),
    ("O2", "Xup_35cm", 3.0, 10.0),
    ("O3", "Xdown_15cm", 6.0, 10.0),
    ("O3", "Xdown_25cm", 5.0, 10.0),
    ("O3", "Xdown_35cm", 3.0, 10.0),
];

/// Table II rows: planner label, then per task (T1, T2, T3) the log stem if
/// published, and the paper's t_f and V/V_aOCP × 100.
type Cell = (Option<&'static str>, f64, f64);
const TABLE_II: [(&str, [Cell; 3]); 5] = [
    (
        "aOCP   t_f1",
        [
            (Some("aOCP_T1_0.44s"), 0.44, 100.0),
            (Some("aOCP_T2_0.46s"), 0.46, 100.0),
            (Some("aOCP_T3_0.81s"), 0.81, 100.0),
        ],
    ),
    (
        "OCP    t_f1",
        [
            (Some("OCP_T1_0.44s"), 0.44, 3.47),
            (Some("OCP_T2_0.46s"), 0.46, 8.81),
            (Some("OCP_T3_0.81s"), 0.81, 9.63),
        ],
    ),
    (
        "OCP    t_f2",
        [
            (Some("OCP_T1_0.50s"), 0.50, 3.63),
            (Some("OCP_T2_0.55s"), 0.55, 3.51),
            (None, 0.90, 9.12),
        ],
    ),
    (
        "OCP    t_f3",
        [
            (Some("OCP_T1_0.56s"), 0.56, 2.80),
            (Some("OCP_T2_0.62s"), 0.62, 2.64),
            (None, 0.99, 9.62),
        ],
    ),
    (
        "ZV IS  t_f3",
        [
            (Some("csZVIS_T1_0.56s"), 0.56, 4.47),
            (Some("csZVIS_T2_0.62s"), 0.62, 2.92),
            (None, 0.99, 21.57),
        ],
    ),
];

/// Run `paper-tables`.
pub fn run(a: &PaperTablesArgs) -> CliResult {
    let chain = chains::authors_chain_near(&a.data)?;
    let t = std::time::Instant::now();
    table_i(&chain, &a.data)?;
    table_ii(&chain, &a.data)?;
    println!("\n(processed in {:.2} s)", t.elapsed().as_secs_f64());
    Ok(())
}

/// All `.csv.gz` logs of a folder whose name starts with `prefix`, sorted.
fn logs(dir: &Path, prefix: &str) -> CliResult<Vec<PathBuf>> {
    let mut v = Vec::new();
    let list_error = |source| CliError::Io {
        action: "list",
        path: dir.to_path_buf(),
        source,
    };
    for e in std::fs::read_dir(dir).map_err(list_error)? {
        let p = e.map_err(list_error)?.path();
        let name = p
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        if name.starts_with(prefix) && name.ends_with(".csv.gz") {
            v.push(p);
        }
    }
    v.sort();
    Ok(v)
}

fn wrenches_of(
    chain: &Chain,
    paths: &[PathBuf],
    options: &LogOptions,
) -> beam_handling::Result<Vec<Wrenches>> {
    paths
        .par_iter()
        .map(|p| estimate_wrenches(chain, &read_log(p, options)?))
        .collect()
}

fn table_i(chain: &Chain, data: &Path) -> CliResult {
    let dir = data.join("param_estimation_ICRA");
    println!(
        "Per condition (data-driven, τ_y⁰ averaged over the repetitions present, median over peaks)"
    );
    println!(
        "{:<11} {:>4} {:>11} {:>9} {:>7} {:>9} {:>8} {:>5}",
        "condition", "reps", "window [s]", "ω_n", "ζ [%]", "T [s]", "δ", "peaks"
    );
    let mut by_orientation: BTreeMap<&str, Vec<DecrementEstimate>> = BTreeMap::new();
    let mut by_orientation_mean: BTreeMap<&str, Vec<DecrementEstimate>> = BTreeMap::new();
    for (orientation, condition, t0, t1) in CONDITIONS {
        let paths = logs(&dir, &format!("ocp_{condition}_"))?;
        if paths.is_empty() {
            println!("{condition:<11} no logs");
            continue;
        }
        let w = wrenches_of(chain, &paths, &LogOptions::default())?;
        let c = WrenchComponent::BASE_TORQUE_Y;
        let e = estimate_condition_from_wrenches(&w, c, (t0, t1), &DecrementOptions::default())?;
        let mean_opts = DecrementOptions {
            aggregate: Aggregate::Mean,
            ..Default::default()
        };
        let em = estimate_condition_from_wrenches(&w, c, (t0, t1), &mean_opts)?;
        println!(
            "{condition:<11} {:>4} {:>11} {:>9.4} {:>7.3} {:>9.5} {:>8.5} {:>5}",
            paths.len(),
            format!("{t0}–{t1}"),
            e.omega_n,
            100.0 * e.zeta,
            e.period,
            e.log_decrement,
            e.peaks.len()
        );
        by_orientation.entry(orientation).or_default().push(e);
        by_orientation_mean.entry(orientation).or_default().push(em);
    }
    let combine = |m: &BTreeMap<&str, Vec<DecrementEstimate>>, o: &str| {
        m.get(o).map(|v| combine_orientation(v)).transpose()
    };
    let (o1, o2, o3) = (
        combine(&by_orientation, "O1")?,
        combine(&by_orientation, "O2")?,
        combine(&by_orientation, "O3")?,
    );
    let paper = [(18.57, 0.7), (17.61, 0.7), (19.19, 0.7)];
    let beam = EulerBernoulliBeam::paper_beam();
    let an = beam.orientation_frequencies(G)?;

    println!("\nTable I — estimated beam/pendulum parameters: reproduced | paper");
    println!(
        "{:<12} {:<4} {:>17} {:>13} {:>14}",
        "method", "", "ω_n [rad/s]", "ζ [%]", "l [m]"
    );
    let l2 = match (o1, o2) {
        (Some(a), Some(b)) => Some(equivalent_length(a.omega_n, b.omega_n, G)?),
        _ => None,
    };
    let l3 = match (o1, o3) {
        (Some(a), Some(b)) => Some(equivalent_length(b.omega_n, a.omega_n, G)?),
        _ => None,
    };
    let rows = [
        ("O1", o1, None, "–"),
        ("O2", o2, l2, "0.42*"),
        ("O3", o3, l3, "0.28*"),
    ];
    for ((name, est, l, lp), (wp, zp)) in rows.into_iter().zip(paper) {
        let (w, z) = est.map_or(("–".into(), "–".into()), |e| {
            (
                format!("{:.3}", e.omega_n),
                format!("{:.2}", 100.0 * e.zeta),
            )
        });
        let l = l.map_or("–".into(), |l| format!("{l:.3}"));
        println!(
            "{:<12} {:<4} {:>8} | {:<6.2} {:>5} | {:<5.1} {:>6} | {:<5}",
            "data-driven", name, w, wp, z, zp, l, lp
        );
    }
    for (name, w, wp, l) in [
        ("O1", an.o1, 18.44, "–"),
        ("O2", an.o2, 17.92, "0.52"),
        ("O3", an.o3, 18.95, "0.52"),
    ] {
        let lr = if l == "–" {
            "–".to_string()
        } else {
            format!("{:.3}", beam.length)
        };
        println!(
            "{:<12} {:<4} {:>8.3} | {:<6.2} {:>5} | {:<5} {:>6} | {:<5}",
            "analytical", name, w, wp, "–", "–", lr, l
        );
    }
    println!(
        "* the paper's printed l entries are swapped: its own ω_n give l_O2 = g/(ω_O1² − ω_O2²) = {:.2} m and \
         l_O3 = g/(ω_O3² − ω_O1²) = {:.2} m (mean 0.35 m, as its text says).",
        equivalent_length(18.57, 17.61, G)?,
        equivalent_length(19.19, 18.57, G)?
    );
    println!(
        "  Data-driven here: {} repetitions per condition are published (the paper averaged 6). \
         Analytical: ρ = {:.4} kg/m, EI = {:.5} N·m², L = {} m, β₁ = {:.6}.",
        CONDITIONS
            .iter()
            .map(|c| logs(&dir, &format!("ocp_{}_", c.1)).map(|v| v.len()))
            .collect::<Result<Vec<_>, _>>()?
            .iter()
            .min()
            .unwrap_or(&0),
        beam.mass_per_length,
        beam.flexural_rigidity,
        beam.length,
        first_mode_root()
    );
    for o in ["O1", "O2", "O3"] {
        if let (Some(a), Some(b)) = (
            combine(&by_orientation, o)?,
            combine(&by_orientation_mean, o)?,
        ) {
            println!(
                "  {o}: mean over peaks instead of median: ω_n {:.3} (Δ {:+.3}), ζ {:.2} %",
                b.omega_n,
                b.omega_n - a.omega_n,
                100.0 * b.zeta
            );
        }
    }
    Ok(())
}

/// V of every published Table II log under `log_options`/`vibration`, keyed by stem.
fn table_ii_values(
    chain: &Chain,
    data: &Path,
    log_options: &LogOptions,
    vibration: &VibrationOptions,
    nudge: f64,
) -> CliResult<BTreeMap<&'static str, f64>> {
    let dir = data.join("vibration_suppression_ICRA");
    let cells: Vec<(&'static str, f64)> = TABLE_II
        .iter()
        .flat_map(|(_, c)| c.iter())
        .filter_map(|(s, tf, _)| s.map(|s| (s, *tf)))
        .collect();
    let values: Vec<beam_handling::Result<(&'static str, f64)>> = cells
        .par_iter()
        .map(|&(stem, tf)| {
            let path = dir.join(format!("{stem}.csv.gz"));
            let log = read_log(&path, log_options)?;
            Ok((
                stem,
                log_residual_vibration(chain, &log, tf + nudge, vibration)?.value,
            ))
        })
        .collect();
    let mut out = BTreeMap::new();
    for v in values {
        let (k, x) = v?;
        out.insert(k, x);
    }
    Ok(out)
}

/// V/V_aOCP × 100 of each published cell: (row, task) → ratio.
fn ratios(v: &BTreeMap<&'static str, f64>) -> BTreeMap<(usize, usize), f64> {
    let mut out = BTreeMap::new();
    for (r, (_, cells)) in TABLE_II.iter().enumerate() {
        for (t, (stem, _, _)) in cells.iter().enumerate() {
            if let (Some(s), Some(base)) = (stem, TABLE_II[0].1[t].0) {
                out.insert((r, t), 100.0 * v[s] / v[base]);
            }
        }
    }
    out
}

fn table_ii(chain: &Chain, data: &Path) -> CliResult {
    let default = table_ii_values(
        chain,
        data,
        &LogOptions::default(),
        &VibrationOptions::default(),
        0.0,
    )?;
    let reproduced = ratios(&default);
    println!(
        "\nTable II — t_f [s] and V/V_aOCP × 100 [%]: reproduced | paper (– : log not published)"
    );
    println!(
        "{:<12} {:>5} {:>5} {:>5}   {:>15} {:>15} {:>15}",
        "planner", "T1", "T2", "T3", "V T1", "V T2", "V T3"
    );
    let mut worst: f64 = 0.0;
    for (r, (label, cells)) in TABLE_II.iter().enumerate() {
        let mut line = format!(
            "{label:<12} {:>5.2} {:>5.2} {:>5.2}  ",
            cells[0].1, cells[1].1, cells[2].1
        );
        for (t, (_, _, paper)) in cells.iter().enumerate() {
            match reproduced.get(&(r, t)) {
                Some(x) => {
                    worst = worst.max((x - paper).abs());
                    line += &format!(" {:>7.3} | {:<5.2}", x, paper);
                }
                None => line += &format!(" {:>7} | {:<5.2}", "–", paper),
            }
        }
        println!("{line}");
    }
    println!("largest |reproduced − paper| = {worst:.4} points");
    println!(
        "V of the aOCP runs [N·m·s]: T1 {:.4}, T2 {:.4}, T3 {:.4}",
        default["aOCP_T1_0.44s"], default["aOCP_T2_0.46s"], default["aOCP_T3_0.81s"]
    );

    println!("\nSensitivity of Table II to the processing (largest change of a ratio, points):");
    let variants: [(&str, LogOptions, VibrationOptions, f64); 4] = [
        (
            "rows as 1 ms samples, no resampling",
            LogOptions {
                resampling: Resampling::None,
                ..Default::default()
            },
            VibrationOptions::default(),
            0.0,
        ),
        (
            "first row kept",
            LogOptions {
                drop_first_row: false,
                ..Default::default()
            },
            VibrationOptions::default(),
            0.0,
        ),
        (
            "mean over the 5 s window, not the tail",
            LogOptions::default(),
            VibrationOptions {
                mean_over: MeanOver::Window,
                ..Default::default()
            },
            0.0,
        ),
        (
            "window start rounded, not floored",
            LogOptions::default(),
            VibrationOptions::default(),
            1e-9,
        ),
    ];
    for (label, lo, vo, nudge) in variants {
        let r = ratios(&table_ii_values(chain, data, &lo, &vo, nudge)?);
        let (key, d) = r
            .iter()
            .map(|(k, x)| (*k, (x - reproduced[k]).abs()))
            .fold(((0, 0), 0.0), |a, b| if b.1 > a.1 { b } else { a });
        let vs_paper = r
            .iter()
            .map(|(&(row, t), x)| (x - TABLE_II[row].1[t].2).abs())
            .fold(0.0, f64::max);
        println!(
            "  {label:<42} {d:.4} (at {} {}), worst vs paper {vs_paper:.4}",
            TABLE_II[key.0].0.trim(),
            ["T1", "T2", "T3"][key.1]
        );
    }
    Ok(())
}
