//! `shaper`: design an input shaper and print it as one JSON object,
//! `{"amplitudes":[…],"times":[…],"duration":…,"residual_at_design":…}` with
//! times and duration in s. Without `--dt` the times are exact; with it they
//! are snapped to multiples of dt (nearest sample) and the residual is that of
//! the snapped shaper at (ω_n, ζ).

use crate::args::ShaperArg;
use crate::error::CliResult;
use beam_handling::shaping::{DEFAULT_TOLERANCE, Shaper};
use clap::Args;

/// Options of `shaper`.
#[derive(Debug, Args)]
pub struct ShaperArgs {
    /// Shaper family.
    #[arg(long = "type", value_name = "TYPE", value_enum, ignore_case = true)]
    kind: ShaperArg,
    /// Design natural frequency ω_n, rad/s.
    #[arg(long, value_name = "RAD/S")]
    omega_n: f64,
    /// Design damping ratio ζ.
    #[arg(long, value_name = "Z")]
    zeta: f64,
    /// Vibration tolerance of the EI shapers.
    #[arg(long, value_name = "V", default_value_t = DEFAULT_TOLERANCE)]
    tolerance: f64,
    /// Snap the impulse times to multiples of this sample time, s.
    #[arg(long, value_name = "S")]
    dt: Option<f64>,
}

/// Run `shaper`.
pub fn run(a: &ShaperArgs) -> CliResult {
    let exact = Shaper::design_with_tolerance(a.kind.into(), a.omega_n, a.zeta, a.tolerance)?;
    let shaper = match a.dt {
        Some(dt) => exact.snap(dt)?.shaper,
        None => exact,
    };
    // Key order as before: amplitudes, times, duration, residual_at_design.
    println!(
        "{{\"amplitudes\":{},\"times\":{},\"duration\":{},\"residual_at_design\":{}}}",
        serde_json::json!(shaper.amplitudes),
        serde_json::json!(shaper.times),
        serde_json::json!(shaper.duration()),
        serde_json::json!(shaper.residual_at_design())
    );
    Ok(())
}
