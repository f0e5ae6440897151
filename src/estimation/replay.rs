//! Replay of a log through the pendulum model (beyond the paper): does the
//! pendulum of eq. (6) explain the real beam?
//!
//! The pendulum is driven by the measured motion of {b}: q and q̇ from the log,
//! q̈ by a smoothing (Savitzky–Golay, local quadratic) derivative of q̇. Its
//! prediction θ − θ* is compared with the oscillating part of the measured
//! bending moment τ_z^b, which the spring-damper joint makes proportional to it
//! (τ = k(θ − θ*) + c θ̇ with c θ̇ ≪ kθ). The one unknown scale s (N·m/rad;
//! |s| = k = m l² ω_n², so it gives the lumped mass m) is fitted by least squares
//! over the residual window.

use super::decrement::{check_dt, window_indices};
use super::{
    DecrementOptions, EstimationError, FrankaLog, WrenchComponent, estimate_decrement,
    estimate_wrenches,
};
use crate::integrator::Rk4;
use crate::kinematics::{Chain, FrameKinematics};
use crate::model::{BeamAcceleration, BeamParams, FrameMotion, ModelError, Pendulum};
use serde::Serialize;

/// Options of [`replay`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayOptions {
    /// Which acceleration of {b} drives the pendulum (default classical).
    pub acceleration: BeamAcceleration,
    /// Half-width of the smoothing derivative for q̈, samples (default 10: a
    /// 21 ms local quadratic fit of q̇; 1 to [`MAX_DERIVATIVE_HALF_WIDTH`]).
    pub derivative_half_width: usize,
    /// Joint speed below which the arm counts as at rest, rad/s (default 0.05;
    /// the beam's reaction keeps the arm moving at ~0.01–0.02 rad/s after a motion);
    /// the motion ends at the last sample faster than this.
    pub rest_speed: f64,
    /// Delay after the end of the motion before the window, s (default 0.1).
    pub settle_delay: f64,
    /// Window length, s (default 5; shortened to the end of the log).
    pub duration: f64,
    /// Explicit window (start, end), s, instead of the detected one.
    pub window: Option<(f64, f64)>,
    /// Longest lag of the measured moment behind the prediction searched for,
    /// s (default 0.15; keep it below half a beam period so that the lag and the
    /// sign of the scale are unambiguous).
    pub max_lag: f64,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            acceleration: BeamAcceleration::Classical,
            derivative_half_width: 10,
            rest_speed: 0.05,
            settle_delay: 0.1,
            duration: 5.0,
            window: None,
            max_lag: 0.15,
        }
    }
}

/// Frequency and decay of one signal by the peak method.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Decay {
    /// ω_n, rad/s.
    pub omega_n: f64,
    /// ζ.
    pub zeta: f64,
}

/// What the replay found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    /// The pendulum parameters used.
    pub omega_n: f64,
    /// Damping ratio used.
    pub zeta: f64,
    /// Pendulum length used, m.
    pub length: f64,
    /// End of the motion (last sample with max |q̇_i| above the rest speed), s.
    pub motion_end: f64,
    /// Comparison window (start, end), s.
    pub window: (f64, f64),
    /// θ*(R_b) at the window start, rad.
    pub theta_eq: f64,
    /// Fitted scale s of τ_z^b − mean ≈ s (θ − θ* − mean), N·m/rad.
    pub scale: f64,
    /// Lumped mass implied by the scale, |s|/(l² ω_n²), kg.
    pub lumped_mass: f64,
    /// ‖measured − fitted‖ / ‖measured‖ over the window (0 = perfect).
    pub normalized_rms_error: f64,
    /// RMS of the measured oscillating moment, N·m.
    pub measured_rms: f64,
    /// Peak-method ω_n and ζ of the measured moment (None if too few peaks).
    pub measured: Option<Decay>,
    /// Peak-method ω_n and ζ of the predicted θ − θ* (None if too few peaks).
    pub predicted: Option<Decay>,
    /// Largest |θ − θ*| in the window, rad.
    pub predicted_peak: f64,
    /// The same fit with the prediction delayed by the lag (0..max_lag) that
    /// fits best: the measured moment comes from the robot's low-pass filtered
    /// torque observer, which lags.
    pub lagged: LaggedFit,
}

/// Least-squares fit of the measured moment to the prediction delayed by `lag`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LaggedFit {
    /// Delay of the measured moment behind the prediction, s.
    pub lag: f64,
    /// Fitted scale, N·m/rad.
    pub scale: f64,
    /// Normalised RMS error, as [`ReplayReport::normalized_rms_error`].
    pub normalized_rms_error: f64,
}

/// Fit y − ȳ ≈ s (x − x̄): (scale, normalised RMS error), None if either is
/// constant.
fn fit_scale(y: &[f64], x: &[f64]) -> Option<(f64, f64)> {
    let m = y.len() as f64;
    let (ym, xm) = (y.iter().sum::<f64>() / m, x.iter().sum::<f64>() / m);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in y.iter().zip(x) {
        let (dy, dx) = (a - ym, b - xm);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    if sxx <= 0.0 || syy <= 0.0 {
        return None;
    }
    let scale = sxy / sxx;
    // ‖y − s x‖² = Σy² − s Σxy at the optimum.
    Some((scale, ((syy - scale * sxy).max(0.0) / syy).sqrt()))
}

/// Savitzky–Golay first derivative (local quadratic over 2m+1 samples, which
/// for the derivative is the least-squares slope), shrinking the window
/// symmetrically at the ends; `dt` in s.
fn smooth_derivative(y: &[f64], dt: f64, m: usize, out: &mut [f64]) {
    let n = y.len();
    for (k, o) in out.iter_mut().enumerate() {
        let h = m.min(k).min(n - 1 - k);
        if h == 0 {
            // Ends: one-sided difference.
            *o = if n < 2 {
                0.0
            } else if k == 0 {
                (y[1] - y[0]) / dt
            } else {
                (y[n - 1] - y[n - 2]) / dt
            };
            continue;
        }
        let (mut num, mut den) = (0.0, 0.0);
        for j in 1..=h {
            let jf = j as f64;
            num += jf * (y[k + j] - y[k - j]);
            den += 2.0 * jf * jf;
        }
        *o = num / (den * dt);
    }
}

/// θ(t) of the pendulum driven by the log's motion of {b}, from rest at
/// θ*(R_b(q₀)); RK4 with one step per sample, the frame's motion at the
/// half step from the averaged q, q̇, q̈.
fn drive(
    chain: &Chain,
    pendulum: &Pendulum,
    log: &FrankaLog,
    ddq: &nalgebra::DMatrix<f64>,
    variant: BeamAcceleration,
) -> crate::Result<Vec<f64>> {
    let (n, samples, dt) = (log.dof(), log.len(), log.dt);
    let mut kin = FrameKinematics::new(n);
    let (mut q, mut dq, mut a) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    // Kinematics at sample k, or halfway between k and k+1 (`half`).
    let mut at = |k: usize, half: bool| -> crate::Result<FrameMotion> {
        let k1 = if half { k + 1 } else { k };
        for i in 0..n {
            q[i] = 0.5 * (log.q[(k, i)] + log.q[(k1, i)]);
            dq[i] = 0.5 * (log.dq[(k, i)] + log.dq[(k1, i)]);
            a[i] = 0.5 * (ddq[(k, i)] + ddq[(k1, i)]);
        }
        chain.forward(&q, &dq, &a, &mut kin)?;
        Ok(FrameMotion::from_kinematics(&kin, variant))
    };
    let mut m0 = at(0, false)?;
    let mut theta = vec![0.0; samples];
    let (mut th, mut w) = (pendulum.equilibrium(&m0.rotation)?, 0.0);
    theta[0] = th;
    // One RK4 step per sample; stage times 0, dt/2, dt/2, dt pick the frame's
    // motion at the sample, halfway and at the next sample.
    let rk4 = Rk4::new(dt, 1)?;
    for k in 0..samples - 1 {
        let mh = at(k, true)?;
        let m1 = at(k + 1, false)?;
        let mut state = [th, w];
        rk4.step_ode(&mut state, |tau, x, xdot| {
            let m = if tau == 0.0 {
                &m0
            } else if tau < dt {
                &mh
            } else {
                &m1
            };
            xdot[0] = x[1];
            xdot[1] = pendulum.theta_ddot(x[0], x[1], m);
        });
        [th, w] = state;
        if !(th.is_finite() && w.is_finite()) {
            return Err(ModelError::Diverged {
                time: k as f64 * dt,
            }
            .into());
        }
        theta[k + 1] = th;
        m0 = m1;
    }
    Ok(theta)
}

/// The time series of a replay, on the log's grid (sample k at k·dt).
#[derive(Debug, Clone, PartialEq)]
pub struct ReplaySignals {
    /// Sample spacing, s.
    pub dt: f64,
    /// Pendulum angle θ driven by the measured motion, rad.
    pub theta: Vec<f64>,
    /// Measured bending moment τ_z^b, N·m.
    pub measured: Vec<f64>,
    /// End of the motion (last sample with max |q̇_i| above the rest speed), s.
    pub motion_end: f64,
}

fn check_options(options: &ReplayOptions) -> Result<(), EstimationError> {
    for (name, value) in [
        ("rest_speed (rad/s)", options.rest_speed),
        ("settle_delay (s)", options.settle_delay),
        ("duration (s)", options.duration),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(EstimationError::InvalidParameter {
                name,
                value,
                reason: "must be finite and > 0",
            });
        }
    }
    // At 0 the local fit degenerates to one-sided differences; beyond a second
    // the "derivative" averages over the whole motion.
    if !(1..=MAX_DERIVATIVE_HALF_WIDTH).contains(&options.derivative_half_width) {
        return Err(EstimationError::InvalidParameter {
            name: "derivative_half_width (samples)",
            value: options.derivative_half_width as f64,
            reason: "must be 1 to 1000 samples (default 10: a 21 ms fit at 1 kHz)",
        });
    }
    Ok(())
}

/// Largest [`ReplayOptions::derivative_half_width`], samples (1 s at 1 kHz).
pub const MAX_DERIVATIVE_HALF_WIDTH: usize = 1000;

/// Drive the pendulum with `params` by the measured motion of `log` (θ from
/// rest at θ*(R_b(q₀))) and compute the measured τ_z^b. `chain` is the
/// kinematics from the base to the beam frame.
pub fn replay_signals(
    chain: &Chain,
    log: &FrankaLog,
    params: BeamParams,
    options: &ReplayOptions,
) -> crate::Result<ReplaySignals> {
    check_dt(log.dt)?;
    check_options(options)?;
    let pendulum = Pendulum::new(params, options.acceleration)?;
    let (n, samples, dt) = (log.dof(), log.len(), log.dt);
    let mut ddq = nalgebra::DMatrix::zeros(samples, n);
    for i in 0..n {
        let mut col = ddq.column_mut(i);
        smooth_derivative(
            log.dq.column(i).as_slice(),
            dt,
            options.derivative_half_width,
            col.as_mut_slice(),
        );
    }
    let last_moving = (0..samples)
        .rev()
        .find(|&k| (0..n).any(|i| log.dq[(k, i)].abs() > options.rest_speed));
    let wrenches = estimate_wrenches(chain, log)?;
    Ok(ReplaySignals {
        dt,
        theta: drive(chain, &pendulum, log, &ddq, options.acceleration)?,
        measured: wrenches.component(WrenchComponent::BEAM_TORQUE_Z)?.to_vec(),
        motion_end: last_moving.unwrap_or(0) as f64 * dt,
    })
}

/// Replay `log` through the pendulum with `params` ([`replay_signals`]) and
/// compare its θ − θ* with the measured τ_z^b over the residual window.
pub fn replay(
    chain: &Chain,
    log: &FrankaLog,
    params: BeamParams,
    options: &ReplayOptions,
) -> crate::Result<ReplayReport> {
    let sig = replay_signals(chain, log, params, options)?;
    let (samples, dt) = (log.len(), log.dt);
    let duration = samples as f64 * dt;
    let window = options.window.unwrap_or_else(|| {
        let start = sig.motion_end + options.settle_delay;
        (start, (start + options.duration).min(duration))
    });
    let (i0, i1) = window_indices(window.0, window.1, dt, samples)?;
    if i1 - i0 < 3 {
        return Err(EstimationError::InvalidWindow {
            start: window.0,
            end: window.1,
            duration,
        }
        .into());
    }
    let mut kin = FrameKinematics::new(log.dof());
    let q0: Vec<f64> = (0..log.dof()).map(|i| log.q[(i0, i)]).collect();
    chain.pose_jacobian(&q0, &mut kin)?;
    let theta_eq = Pendulum::new(params, options.acceleration)?.equilibrium(&kin.rotation)?;

    let (y, x) = (&sig.measured[i0..i1], &sig.theta[i0..i1]);
    let constant = || EstimationError::Mismatch {
        what: "replay",
        reason:
            "the measured or the predicted signal is constant over the window; nothing to compare"
                .into(),
    };
    let (scale, normalized_rms_error) = fit_scale(y, x).ok_or_else(constant)?;
    let max_lag = if options.max_lag.is_finite() && options.max_lag > 0.0 {
        ((options.max_lag / dt).round() as usize).min(i0)
    } else {
        0
    };
    let mut lagged = LaggedFit {
        lag: 0.0,
        scale,
        normalized_rms_error,
    };
    for lag in 1..=max_lag {
        if let Some((s, e)) = fit_scale(y, &sig.theta[i0 - lag..i1 - lag])
            && e < lagged.normalized_rms_error
        {
            lagged = LaggedFit {
                lag: lag as f64 * dt,
                scale: s,
                normalized_rms_error: e,
            };
        }
    }
    let m = (i1 - i0) as f64;
    let ym = y.iter().sum::<f64>() / m;
    let measured_rms = (y.iter().map(|v| (v - ym).powi(2)).sum::<f64>() / m).sqrt();
    let decay = |s: &[f64]| {
        estimate_decrement(s, dt, window, &DecrementOptions::default())
            .ok()
            .map(|e| Decay {
                omega_n: e.omega_n,
                zeta: e.zeta,
            })
    };
    let deviation: Vec<f64> = sig.theta.iter().map(|t| t - theta_eq).collect();
    Ok(ReplayReport {
        omega_n: params.omega_n,
        zeta: params.zeta,
        length: params.length,
        motion_end: sig.motion_end,
        window,
        theta_eq,
        scale,
        lumped_mass: scale.abs()
            / (params.length * params.length * params.omega_n * params.omega_n),
        normalized_rms_error,
        measured_rms,
        measured: decay(&sig.measured),
        predicted: decay(&deviation),
        predicted_peak: deviation[i0..i1].iter().fold(0.0, |a, v| a.max(v.abs())),
        lagged,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothing_derivative_is_exact_for_quadratics() {
        let dt = 1e-3;
        let y: Vec<f64> = (0..200)
            .map(|k| {
                let t = k as f64 * dt;
                3.0 * t * t - 2.0 * t + 1.0
            })
            .collect();
        let mut d = vec![0.0; y.len()];
        smooth_derivative(&y, dt, 10, &mut d);
        for (k, v) in d.iter().enumerate().skip(1).take(197) {
            approx::assert_relative_eq!(
                *v,
                6.0 * k as f64 * dt - 2.0,
                max_relative = 1e-9,
                epsilon = 1e-9
            );
        }
    }
}
