//! Beam parameter estimation from robot logs and beam properties, and the
//! residual-vibration metric V (paper eq. 12).
//!
//! Pipeline for a Franka Panda log (paper Secs. III and V):
//! 1. [`read_log`]: CSV (plain or gzip), first row dropped, every channel
//!    resampled onto a uniform 1 ms grid by cubic interpolation across lost
//!    packets;
//! 2. [`estimate_wrenches`]: F₀ from J_b(q)ᵀ F₀ = τ̂_ext (least squares) and
//!    F_b = blockdiag(R_b, R_b)ᵀ F₀;
//! 3. data-driven ω_n, ζ from the peaks of a free decay ([`estimate_decrement`],
//!    on τ_y⁰ averaged over repetitions, [`estimate_condition`]); per
//!    orientation [`combine_orientation`] and [`equivalent_length`];
//! 4. analytical ω_n from beam properties ([`EulerBernoulliBeam`]);
//! 5. the metric V on τ_z^b ([`residual_vibration`], [`log_residual_vibration`]);
//! 6. beyond the paper, [`replay`]: the pendulum model driven by a log's
//!    measured motion, against the measured bending moment.

mod decrement;
mod error;
mod euler_bernoulli;
mod log;
mod metric;
mod replay;
mod spline;
mod wrench;

pub use decrement::{
    Aggregate, DecrementEstimate, DecrementOptions, OrientationEstimate, Peak, average_signals,
    combine_orientation, equivalent_length, estimate_decrement, find_peaks,
};
pub use error::EstimationError;
pub use euler_bernoulli::{EulerBernoulliBeam, OrientationFrequencies, first_mode_root};
pub use log::{
    FRANKA_DT, FrankaLog, LogOptions, MAX_GAP_MS, Resampling, parse_log_bytes, parse_log_text,
    read_log,
};
pub use metric::{MeanOver, ResidualVibration, VibrationOptions, residual_vibration, simpson};
pub use replay::{
    Decay, LaggedFit, MAX_DERIVATIVE_HALF_WIDTH, ReplayOptions, ReplayReport, ReplaySignals,
    replay, replay_signals,
};
pub use wrench::{WrenchComponent, WrenchFrame, Wrenches, estimate_wrenches};

use crate::kinematics::Chain;

/// Data-driven estimate of one condition (one start pose, one amplitude) from
/// its repetitions: the wrench component `component` (τ_y⁰ in the paper) of
/// each log, averaged sample by sample, then [`estimate_decrement`] in `window`
/// (s, on the logs' time axis).
pub fn estimate_condition(
    chain: &Chain,
    logs: &[FrankaLog],
    component: WrenchComponent,
    window: (f64, f64),
    options: &DecrementOptions,
) -> crate::Result<DecrementEstimate> {
    let wrenches = logs
        .iter()
        .map(|l| estimate_wrenches(chain, l))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(estimate_condition_from_wrenches(
        &wrenches, component, window, options,
    )?)
}

/// As [`estimate_condition`], from wrenches already computed.
pub fn estimate_condition_from_wrenches(
    wrenches: &[Wrenches],
    component: WrenchComponent,
    window: (f64, f64),
    options: &DecrementOptions,
) -> Result<DecrementEstimate, EstimationError> {
    let first = wrenches.first().ok_or(EstimationError::Mismatch {
        what: "estimate_condition",
        reason: "no logs given; pass the repetitions of one condition".into(),
    })?;
    if wrenches.iter().any(|w| w.dt != first.dt) {
        return Err(EstimationError::Mismatch {
            what: "estimate_condition",
            reason: "logs have different sample spacings".into(),
        });
    }
    let signals = wrenches
        .iter()
        .map(|w| w.component(component))
        .collect::<Result<Vec<_>, _>>()?;
    let avg = average_signals(&signals)?;
    estimate_decrement(&avg, first.dt, window, options)
}

/// V (paper eq. 12) of one log: τ_z^b of [`estimate_wrenches`], window after
/// `travel_time` (s) as in [`residual_vibration`].
pub fn log_residual_vibration(
    chain: &Chain,
    log: &FrankaLog,
    travel_time: f64,
    options: &VibrationOptions,
) -> crate::Result<ResidualVibration> {
    let w = estimate_wrenches(chain, log)?;
    Ok(residual_vibration(
        w.component(WrenchComponent::BEAM_TORQUE_Z)?,
        w.dt,
        travel_time,
        options,
    )?)
}
