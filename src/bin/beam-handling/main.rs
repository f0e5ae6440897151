//! `beam-handling`: the command-line program of the crate.
//!
//! ```text
//! cargo run --release -- plan --task T1 --travel-time 0.44
//! cargo run --release -- <SUBCOMMAND> --help
//! ```
//!
//! One subcommand per job (one file each beside this one): `plan`,
//! `compare`, `sweep`, `minimum-time`, `insensitivity`, `shaper`, `kinematics`, `oscillation`, `estimate`,
//! `vibration`, `replay`, `paper-tables`. Errors are printed as `error: …`
//! (with their causes) on stderr and exit with status 1; malformed command
//! lines are clap's and exit with status 2.

mod args;
mod chains;
mod compare;
mod error;
mod estimate;
mod insensitivity;
mod kinematics;
mod minimum_time;
mod oscillation;
mod paper_tables;
mod plan;
mod progress;
mod replay;
mod shaper;
mod sweep;
mod vibration;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Fast, vibration-free point-to-point motions for a robot arm carrying a
/// flexible beam (Mamedov et al.), solved with Ipopt.
#[derive(Debug, Parser)]
#[command(name = "beam-handling", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Plan a motion (one of the paper's tasks or your own) and print the result.
    Plan(plan::PlanArgs),
    /// The paper's Table II in simulation for one task, with model mismatch and SVG plots.
    Compare(compare::CompareArgs),
    /// Residual vibration against travel time, and the shortest feasible travel time.
    Sweep(sweep::SweepArgs),
    /// Shortest travel time whose motion leaves ≤ X % over a plant ω_n band, per method.
    MinimumTime(minimum_time::MinimumTimeArgs),
    /// Residual vibration against plant ω_n / planning ω_n, per method (table, CSV, SVG).
    Insensitivity(insensitivity::InsensitivityArgs),
    /// Design an input shaper and print it as JSON.
    Shaper(shaper::ShaperArgs),
    /// Kinematics of one frame at (q, q̇, q̈), as JSON.
    Kinematics(kinematics::KinematicsArgs),
    /// Free oscillation of the beam with the arm at rest, as JSON.
    Oscillation(oscillation::OscillationArgs),
    /// ω_n and ζ of the beam from repetitions of one free-decay log, as JSON.
    Estimate(estimate::EstimateArgs),
    /// The residual-vibration metric V (paper eq. 12) of one log, as JSON.
    Vibration(vibration::VibrationArgs),
    /// Replay a log through the pendulum model and compare with the measured moment.
    Replay(replay::ReplayArgs),
    /// Reproduce the paper's Tables I and II from the published logs.
    PaperTables(paper_tables::PaperTablesArgs),
}

fn main() -> ExitCode {
    // clap prints --help/--version (exit 0) and usage errors (exit 2) itself.
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Plan(a) => plan::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::MinimumTime(a) => minimum_time::run(a),
        Command::Insensitivity(a) => insensitivity::run(a),
        Command::Shaper(a) => shaper::run(a),
        Command::Kinematics(a) => kinematics::run(a),
        Command::Oscillation(a) => oscillation::run(a),
        Command::Estimate(a) => estimate::run(a),
        Command::Vibration(a) => vibration::run(a),
        Command::Replay(a) => replay::run(a),
        Command::PaperTables(a) => paper_tables::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error::with_causes(&e));
            ExitCode::FAILURE
        }
    }
}
