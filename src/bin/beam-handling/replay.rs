//! `replay`: replay a log through the pendulum model: the beam model driven by
//! the measured q, q̇ (q̈ by smoothed differentiation) predicts θ − θ*, whose
//! scaled version is compared with the measured oscillating bending moment
//! τ_z^b. Prints a JSON report: fitted scale (N·m/rad) and lumped mass (kg),
//! the normalised RMS error, and measured vs predicted ω_n and ζ.

use crate::args::BeamArgs;
use crate::chains;
use crate::error::CliResult;
use beam_handling::estimation::{LogOptions, ReplayOptions, read_log, replay};
use beam_handling::model::BeamAcceleration;
use clap::Args;
use std::path::PathBuf;

/// Options of `replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The log (.csv.gz).
    #[arg(value_name = "LOG")]
    log: PathBuf,
    #[command(flatten)]
    beam: BeamArgs,
    /// The authors' URDF [default: setup_descr_pend_fixed.urdf beside the log
    /// or in its parent folder].
    #[arg(long, value_name = "PATH")]
    urdf: Option<PathBuf>,
    /// Drive the pendulum with the spatial acceleration instead of the classical.
    #[arg(long)]
    spatial: bool,
    /// Compare in this window, s (from the log's start) [default: after the motion].
    #[arg(long, num_args = 2, value_names = ["T0", "T1"])]
    window: Option<Vec<f64>>,
}

/// Run `replay`.
pub fn run(a: &ReplayArgs) -> CliResult {
    let params = a.beam.params()?;
    let mut options = ReplayOptions::default();
    if a.spatial {
        options.acceleration = BeamAcceleration::Spatial;
    }
    if let Some(w) = &a.window {
        options.window = Some((w[0], w[1]));
    }
    let chain = chains::log_chain(a.urdf.as_deref(), &a.log)?;
    let run = read_log(&a.log, &LogOptions::default())?;
    let report = replay(&chain, &run, params, &options)?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
