//! `estimate`: data-driven ω_n and ζ of a beam from repetitions of one
//! free-decay run (paper Sec. III-A): τ_y⁰ averaged over the logs, peaks in a
//! time window. Prints one JSON object {"omega_n", "zeta", "period",
//! "log_decrement", "peaks"} (rad/s, –, s, –, [{time s, amplitude N·m}]).

use crate::chains;
use crate::error::CliResult;
use beam_handling::estimation::{
    Aggregate, DecrementOptions, LogOptions, Resampling, WrenchComponent, estimate_condition,
    read_log,
};
use clap::{Args, ValueEnum};
use std::path::PathBuf;

/// The estimated wrench component whose decay is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SignalArg {
    /// Torque about y at the robot's base, τ_y⁰.
    BaseTauY,
    /// Torque about z in the beam frame, τ_z^b.
    BeamTauZ,
}

/// Options of `estimate`.
#[derive(Debug, Args)]
pub struct EstimateArgs {
    /// Time window of the decay, s (from the log's start).
    #[arg(long, num_args = 2, value_names = ["T0", "T1"], required = true)]
    window: Vec<f64>,
    /// Free-decay logs (.csv.gz) of one condition.
    #[arg(value_name = "LOG", required = true)]
    logs: Vec<PathBuf>,
    /// The authors' URDF [default: setup_descr_pend_fixed.urdf beside the first
    /// log or in its parent folder].
    #[arg(long, value_name = "PATH")]
    urdf: Option<PathBuf>,
    /// The decaying signal.
    #[arg(long, value_enum, default_value_t = SignalArg::BaseTauY)]
    signal: SignalArg,
    /// Mean over the peaks instead of the median.
    #[arg(long)]
    mean: bool,
    /// Keep the logs' first row (sometimes faulty; dropped by default, as the authors did).
    #[arg(long)]
    keep_first_row: bool,
    /// Take the rows as 1 ms samples instead of resampling by their time stamps.
    #[arg(long)]
    no_resample: bool,
}

/// Run `estimate`.
pub fn run(a: &EstimateArgs) -> CliResult {
    let window = (a.window[0], a.window[1]);
    let component = match a.signal {
        SignalArg::BaseTauY => WrenchComponent::BASE_TORQUE_Y,
        SignalArg::BeamTauZ => WrenchComponent::BEAM_TORQUE_Z,
    };
    let mut decrement = DecrementOptions::default();
    if a.mean {
        decrement.aggregate = Aggregate::Mean;
    }
    let mut log_options = LogOptions::default();
    if a.keep_first_row {
        log_options.drop_first_row = false;
    }
    if a.no_resample {
        log_options.resampling = Resampling::None;
    }
    let chain = chains::log_chain(a.urdf.as_deref(), &a.logs[0])?;
    let runs = a
        .logs
        .iter()
        .map(|p| read_log(p, &log_options))
        .collect::<Result<Vec<_>, _>>()?;
    let e = estimate_condition(&chain, &runs, component, window, &decrement)?;
    let out = serde_json::json!({
        "omega_n": e.omega_n,
        "zeta": e.zeta,
        "period": e.period,
        "log_decrement": e.log_decrement,
        "peaks": e.peaks,
    });
    println!("{out:#}");
    Ok(())
}
