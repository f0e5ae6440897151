//! `vibration`: the residual-vibration metric V of paper eq. (12) for one log:
//! τ_z^b from lead-in + t_exec + delay, tail mean removed, ∫|·| over the
//! duration (Simpson). Prints {"V": N·m·s}.

use crate::chains;
use crate::error::CliResult;
use beam_handling::estimation::{LogOptions, VibrationOptions, log_residual_vibration, read_log};
use clap::Args;
use std::path::PathBuf;

/// Options of `vibration`.
#[derive(Debug, Args)]
pub struct VibrationArgs {
    /// Execution time of the logged motion, s.
    #[arg(long, value_name = "S")]
    travel_time: f64,
    /// The log (.csv.gz).
    #[arg(value_name = "LOG")]
    log: PathBuf,
    /// The authors' URDF [default: setup_descr_pend_fixed.urdf beside the log
    /// or in its parent folder].
    #[arg(long, value_name = "PATH")]
    urdf: Option<PathBuf>,
    /// Time from the first sample to the start of the motion, s [default: 0.1].
    #[arg(long, value_name = "S")]
    lead_in: Option<f64>,
    /// Delay after the end of the motion before integrating, s [default: 0.1].
    #[arg(long, value_name = "S")]
    delay: Option<f64>,
    /// Integration length, s [default: 5].
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
}

/// Run `vibration`.
pub fn run(a: &VibrationArgs) -> CliResult {
    let mut options = VibrationOptions::default();
    options.lead_in = a.lead_in.unwrap_or(options.lead_in);
    options.settle_delay = a.delay.unwrap_or(options.settle_delay);
    options.duration = a.duration.unwrap_or(options.duration);
    let chain = chains::log_chain(a.urdf.as_deref(), &a.log)?;
    let run = read_log(&a.log, &LogOptions::default())?;
    let v = log_residual_vibration(&chain, &run, a.travel_time, &options)?;
    println!("{}", serde_json::json!({ "V": v.value }));
    Ok(())
}
