//! Simulation of a motion at a fine fixed step (default 1 ms) and the residual
//! vibration it leaves.
//!
//! The plant is any [`Dynamics`], so a motion planned with one model can be
//! executed on another (other [`crate::model::BeamParams`], the other
//! [`crate::model::BeamAcceleration`], or [`crate::model::LaggedSetup`]).
//! For beam plants ([`BeamPlant`]) use [`residual_of`]; for any state layout
//! [`residual_about`] takes the index of θ and θ*.

use crate::integrator::Rk4;
use crate::model::{BeamPlant, Dynamics, ModelError};
use nalgebra::DMatrix;

/// Most samples one [`simulate`] run may have (motion plus settle time):
/// 10⁶, i.e. 1000 s at 1 kHz. Each sample stores a state and an input, so
/// the bound keeps a run within memory; a tiny `dt` or a huge `settle_time`
/// is refused with [`ModelError::SimulationTooLong`] before anything is
/// allocated.
pub const MAX_SIMULATION_SAMPLES: usize = 1_000_000;

/// Options of [`simulate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimulationOptions {
    /// Fine step, s (default 0.001: one RK4 step per sample).
    pub dt: f64,
    /// Time simulated after the motion with u = 0, s (default 5.0).
    pub settle_time: f64,
}

impl Default for SimulationOptions {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            settle_time: 5.0,
        }
    }
}

/// A simulated trajectory on a uniform grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// Sample spacing, s.
    pub dt: f64,
    /// States, one row per sample (samples × nx); row 0 is x0.
    pub states: DMatrix<f64>,
    /// Inputs applied on [t_k, t_k + dt), one row per sample (samples × nu); the
    /// last row is zero.
    pub inputs: DMatrix<f64>,
    /// Index of the sample at the end of the motion t_f.
    pub motion_end: usize,
}

impl Simulation {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.states.nrows()
    }
    /// True if there are no samples (never for a result of [`simulate`]).
    pub fn is_empty(&self) -> bool {
        self.states.nrows() == 0
    }
    /// Time of sample k, s (t = 0 at x0).
    pub fn time(&self, k: usize) -> f64 {
        k as f64 * self.dt
    }
    /// Column `index` of the states (e.g. θ at [`BeamPlant::theta_index`]).
    pub fn state_series(&self, index: usize) -> Vec<f64> {
        self.states.column(index).iter().copied().collect()
    }
}

/// Residual vibration of the beam after the motion, in simulation.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Residual {
    /// θ* the deviation is measured about, rad.
    pub theta_eq: f64,
    /// ∫_{t_f}^{t_f + settle} |θ − θ*| dt, rad·s.
    pub integral_abs: f64,
    /// max |θ − θ*| after t_f, rad.
    pub peak_abs: f64,
}

fn positive(name: &'static str, value: f64) -> Result<(), ModelError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ModelError::InvalidParameter {
            name,
            value,
            reason: "must be finite and > 0",
        })
    }
}

fn finite(what: &str, values: impl IntoIterator<Item = f64>) -> Result<(), ModelError> {
    match values.into_iter().position(|v| !v.is_finite()) {
        Some(index) => Err(ModelError::NonFinite {
            what: what.into(),
            index,
        }),
        None => Ok(()),
    }
}

/// Integrate `model` from `x0` under the piecewise-constant inputs `controls`
/// (one row per interval of length `h`), at the fine step `options.dt` (h must
/// be a whole multiple of it), then with u = 0 for `options.settle_time`.
///
/// Each fine sample is one RK4 step of `options.dt`. `options.settle_time` is
/// rounded to whole samples. During the settle time, once the model reports its
/// arm at rest ([`Dynamics::at_rest`]), the arm entries of the state are held
/// and only (θ, θ̇) are integrated, with the frame's kinematics computed once.
/// Errors: wrong lengths, non-finite values, bad steps, more than [`MAX_SIMULATION_SAMPLES`] samples
/// ([`ModelError::SimulationTooLong`]), or a non-finite state during the run
/// ([`ModelError::Diverged`]).
pub fn simulate<D: Dynamics>(
    model: &D,
    x0: &[f64],
    controls: &DMatrix<f64>,
    h: f64,
    options: &SimulationOptions,
) -> Result<Simulation, ModelError> {
    let (nx, nu) = (model.nx(), model.nu());
    if x0.len() != nx {
        return Err(ModelError::WrongLength {
            what: "x0".into(),
            expected: nx,
            got: x0.len(),
        });
    }
    if controls.nrows() > 0 && controls.ncols() != nu {
        return Err(ModelError::WrongLength {
            what: "controls (columns)".into(),
            expected: nu,
            got: controls.ncols(),
        });
    }
    finite("x0", x0.iter().copied())?;
    // Row-major order so the reported index is interval·nu + joint.
    finite("controls", controls.transpose().iter().copied())?;
    positive("h [s]", h)?;
    positive("options.dt [s]", options.dt)?;
    let settle = options.settle_time;
    if !(settle.is_finite() && settle >= 0.0) {
        return Err(ModelError::InvalidParameter {
            name: "options.settle_time [s]",
            value: settle,
            reason: "must be finite and >= 0",
        });
    }
    let ratio = (h / options.dt).round();
    if ratio < 1.0 || (ratio * options.dt - h).abs() > 1e-9 * h {
        return Err(ModelError::InvalidParameter {
            name: "h [s]",
            value: h,
            reason: "must be a whole multiple of options.dt; choose dt = h / k",
        });
    }
    // Count in f64 first: `as usize` saturates and the products would overflow.
    let motion_samples = controls.nrows() as f64 * ratio;
    let settle_samples = (settle / options.dt).round();
    let total = motion_samples + settle_samples + 1.0;
    if total > MAX_SIMULATION_SAMPLES as f64 {
        return Err(ModelError::SimulationTooLong {
            duration: controls.nrows() as f64 * h + settle,
            dt: options.dt,
            samples: total,
            limit: MAX_SIMULATION_SAMPLES,
        });
    }
    let ratio = ratio as usize;
    let motion_end = controls.nrows() * ratio;
    let samples = motion_end + settle_samples as usize + 1;
    let rk4 = Rk4::new(options.dt, 1)?;
    let mut ws = rk4.workspace(model);
    // The samples integrated with the whole model, row after row; reserved for
    // all samples (untouched capacity costs nothing) so the loop never grows it.
    let mut rows = Vec::with_capacity(samples * nx);
    rows.extend_from_slice(x0);
    let mut x = x0.to_vec();
    let mut x_next = vec![0.0; nx];
    let mut u = vec![0.0; nu];
    // Once the arm is at rest after the motion, only the beam is integrated.
    let mut resting = None;
    for k in 0..samples - 1 {
        if k < motion_end {
            if k % ratio == 0 {
                let row = controls.row(k / ratio);
                u.iter_mut().zip(row.iter()).for_each(|(a, b)| *a = *b);
            }
        } else {
            u.fill(0.0);
            resting = model.at_rest(&x, (samples - 1 - k) as f64 * options.dt, options.dt);
            if resting.is_some() {
                break;
            }
        }
        rk4.step(model, &mut ws, &x, &u, &mut x_next);
        if x_next.iter().any(|v| !v.is_finite()) {
            return Err(ModelError::Diverged {
                time: (k + 1) as f64 * options.dt,
            });
        }
        std::mem::swap(&mut x, &mut x_next);
        rows.extend_from_slice(&x);
    }
    let full = rows.len() / nx;
    // Column-major assembly: per column the whole-model rows, then the
    // resting samples (the beam's series, integrated into its columns in
    // place; the arm entries held at x).
    let mut states = Vec::with_capacity(samples * nx);
    for (c, &held) in x.iter().enumerate() {
        states.extend(rows.chunks_exact(nx).map(|row| row[c]));
        states.resize(samples * (c + 1), held);
    }
    if let Some(beam) = &resting {
        let (it, id) = (beam.theta_index(), beam.dtheta_index());
        let (first, second) = (it.min(id), it.max(id));
        let (head, tail) = states.split_at_mut(second * samples);
        let (a, b) = (
            &mut head[first * samples + full..][..samples - full],
            &mut tail[full..samples],
        );
        let (theta, theta_dot) = if it < id { (a, b) } else { (b, a) };
        super::settle::integrate(beam, &rk4, &x, theta, theta_dot).map_err(|k| {
            ModelError::Diverged {
                time: (full + k) as f64 * options.dt,
            }
        })?;
    }
    // Row k < motion_end holds the control of interval k / ratio; the rest is zero.
    let mut inputs = Vec::with_capacity(samples * nu);
    for j in 0..nu {
        for i in 0..controls.nrows() {
            inputs.resize(inputs.len() + ratio, controls[(i, j)]);
        }
        inputs.resize(samples * (j + 1), 0.0);
    }
    Ok(Simulation {
        dt: options.dt,
        states: DMatrix::from_vec(samples, nx, states),
        inputs: DMatrix::from_vec(samples, nu, inputs),
        motion_end,
    })
}

/// Residual vibration of a simulation of any beam plant, about θ* where the
/// arm finally rests (the configuration of the last sample: for ideal plants
/// that is q(t_f); a lagging velocity loop still creeps a little after t_f),
/// then [`residual_about`].
pub fn residual_of<P: BeamPlant>(
    plant: &P,
    simulation: &Simulation,
) -> Result<Residual, ModelError> {
    check_simulation(simulation, plant.nx())?;
    let last = simulation.len() - 1;
    let q: Vec<f64> = simulation
        .states
        .row(last)
        .iter()
        .take(plant.dof())
        .copied()
        .collect();
    let theta_eq = plant.equilibrium_at(&q)?;
    residual_about(simulation, plant.theta_index(), theta_eq)
}

fn check_simulation(simulation: &Simulation, min_columns: usize) -> Result<(), ModelError> {
    if simulation.motion_end >= simulation.states.nrows() {
        return Err(ModelError::WrongLength {
            what: "simulation states (rows; must extend past motion_end)".into(),
            expected: simulation.motion_end + 1,
            got: simulation.states.nrows(),
        });
    }
    if simulation.states.ncols() < min_columns {
        return Err(ModelError::WrongLength {
            what: "simulation states (columns)".into(),
            expected: min_columns,
            got: simulation.states.ncols(),
        });
    }
    positive("simulation.dt [s]", simulation.dt)
}

/// Residual vibration of θ = state column `theta_index` about `theta_eq` (rad)
/// from sample `motion_end` on: trapezoidal ∫|θ − θ*| dt and max |θ − θ*|.
pub fn residual_about(
    simulation: &Simulation,
    theta_index: usize,
    theta_eq: f64,
) -> Result<Residual, ModelError> {
    check_simulation(simulation, theta_index + 1)?;
    if !theta_eq.is_finite() {
        return Err(ModelError::NonFinite {
            what: "theta_eq".into(),
            index: 0,
        });
    }
    let rows = simulation.states.nrows();
    let theta = &simulation.states.as_slice()[theta_index * rows..(theta_index + 1) * rows];
    let mut dev = theta[simulation.motion_end..]
        .iter()
        .map(|t| (t - theta_eq).abs());
    // Trapezoids summed in sample order.
    let first = dev.next().unwrap_or(0.0);
    let (mut sum, mut peak, mut prev) = (0.0, first.max(0.0), first);
    for d in dev {
        sum += 0.5 * (prev + d);
        peak = f64::max(peak, d);
        prev = d;
    }
    Ok(Residual {
        theta_eq,
        integral_abs: sum * simulation.dt,
        peak_abs: peak,
    })
}
