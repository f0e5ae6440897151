//! The settle time once the arm is at rest: the beam as a pendulum about a
//! fixed frame, integrated alone (what [`crate::model::RestingBeam::step`]
//! does, with the frame's constants computed once).
//!
//! With {b} at rest at R_b = [x_b y_b z_b] (a = ω = ω̇ = 0), eq. (6) reduces to
//!
//! θ̈ = −2ζω_n θ̇ − ω_n² θ + g_y cos θ − g_x sin θ,  g_x = x_bᵀg/l, g_y = y_bᵀg/l,
//!
//! two constants of the frame. About a reference angle θ_r (the rest angle θ*,
//! with C = cos θ_r, S = sin θ_r computed once) and δ = θ − θ_r,
//!
//! g_y cos θ − g_x sin θ = A cos δ − B sin δ,  A = g_y C − g_x S, B = g_y S + g_x C,
//!
//! and for |δ| ≤ [`SMALL_ANGLE`] sin δ and cos δ are their Taylor polynomials of
//! degree 9 and 8, whose remainders (≤ δ¹¹/11! and δ¹⁰/10!) lie below the
//! round-off of the sums (for |δ| ≤ [`TINY_ANGLE`], where a beam rings down,
//! degree 3 and 4 with remainders ≤ δ⁵/5! and δ⁶/6! do); larger |δ| use
//! `sin_cos` of θ. The step is the same
//! RK4 step ([`Rk4::step_ode`]) of the same ODE as the model's, so θ differs
//! from [`crate::model::RestingBeam::step`] by round-off only.

use crate::integrator::Rk4;
use crate::model::{GRAVITY, RestingBeam};

/// Largest |θ − θ_r| (rad) for which sin and cos come from the polynomials.
const SMALL_ANGLE: f64 = 1.0 / 16.0;

/// Largest |θ − θ_r| (rad) for the shorter polynomials: δ⁴/5! is below half
/// an ulp of 1 there.
const TINY_ANGLE: f64 = 1.0 / 4096.0;

/// sin δ and cos δ for |δ| ≤ [`SMALL_ANGLE`] (Taylor polynomials, Horner form).
#[inline(always)]
fn sin_cos_small(d: f64) -> (f64, f64) {
    let d2 = d * d;
    if d.abs() <= TINY_ANGLE {
        return (
            d * (1.0 + d2 * (-1.0 / 6.0)),
            1.0 + d2 * (-0.5 + d2 * (1.0 / 24.0)),
        );
    }
    let s = d
        * (1.0
            + d2 * (-1.0 / 6.0
                + d2 * (1.0 / 120.0 + d2 * (-1.0 / 5040.0 + d2 * (1.0 / 362_880.0)))));
    let c = 1.0 + d2 * (-0.5 + d2 * (1.0 / 24.0 + d2 * (-1.0 / 720.0 + d2 * (1.0 / 40_320.0))));
    (s, c)
}

/// The pendulum about a fixed frame (module docs): its constant coefficients.
#[derive(Debug, Clone, Copy)]
struct FixedFramePendulum {
    /// −2ζω_n, 1/s.
    damping: f64,
    /// −ω_n², 1/s².
    stiffness: f64,
    /// g_x, g_y (1/s²): gravity along x_b, y_b over l.
    gx: f64,
    gy: f64,
    /// θ_r (rad) and A, B (1/s²) about it.
    theta_ref: f64,
    a: f64,
    b: f64,
}

impl FixedFramePendulum {
    fn new(beam: &RestingBeam, theta_start: f64) -> Self {
        let pendulum = beam.pendulum();
        let p = pendulum.params;
        let r = beam.rotation();
        let gx = r.column(0).dot(&GRAVITY) / p.length;
        let gy = r.column(1).dot(&GRAVITY) / p.length;
        // Centre the polynomials on θ* (the beam swings about it); any angle
        // is exact, so fall back to the start if θ* is not found.
        let theta_ref = pendulum.equilibrium(r).unwrap_or(theta_start);
        let (s, c) = theta_ref.sin_cos();
        Self {
            damping: -2.0 * p.zeta * p.omega_n,
            stiffness: -p.omega_n * p.omega_n,
            gx,
            gy,
            theta_ref,
            a: gy * c - gx * s,
            b: gy * s + gx * c,
        }
    }

    /// θ̈ at (θ, θ̇), rad/s².
    #[inline(always)]
    fn theta_ddot(&self, theta: f64, theta_dot: f64) -> f64 {
        let d = theta - self.theta_ref;
        let gravity = if d.abs() <= SMALL_ANGLE {
            let (s, c) = sin_cos_small(d);
            self.a * c - self.b * s
        } else {
            let (s, c) = theta.sin_cos();
            self.gy * c - self.gx * s
        };
        self.damping * theta_dot + self.stiffness * theta + gravity
    }
}

/// (θ, θ̇) into `theta` and `theta_dot` (one sample each, as many as `theta`
/// has) after the plant state `x` (where the arm came to rest), one RK4 step
/// of `rk4` each. `Err(k)`: sample k of them is non-finite (the beam diverged).
pub(super) fn integrate(
    beam: &RestingBeam,
    rk4: &Rk4,
    x: &[f64],
    theta: &mut [f64],
    theta_dot: &mut [f64],
) -> Result<(), usize> {
    let mut s = [x[beam.theta_index()], x[beam.dtheta_index()]];
    let pendulum = FixedFramePendulum::new(beam, s[0]);
    for (k, (theta, theta_dot)) in theta.iter_mut().zip(theta_dot).enumerate() {
        rk4.step_ode(&mut s, |_, s, d| {
            d[0] = s[1];
            d[1] = pendulum.theta_ddot(s[0], s[1]);
        });
        if !(s[0].is_finite() && s[1].is_finite()) {
            return Err(k);
        }
        (*theta, *theta_dot) = (s[0], s[1]);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Chain;
    use crate::model::{BeamAcceleration, BeamParams, Dynamics, Pendulum, SetupModel};

    fn resting_beam() -> (SetupModel, RestingBeam, Vec<f64>) {
        let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/robots/panda_beam.urdf");
        let chain = Chain::from_urdf_file(urdf, "panda_link0", "beam").unwrap();
        let pendulum = Pendulum::new(BeamParams::estimated(), BeamAcceleration::Classical).unwrap();
        let model = SetupModel::new(chain, pendulum).unwrap();
        let x = model
            .rest_state(&[0.3, -0.5, 0.2, -2.1, 0.4, 1.8, 0.6])
            .unwrap();
        let beam = model.at_rest(&x, 5.0, 1e-3).expect("q̇ = 0 is at rest");
        (model, beam, x)
    }

    /// Both branches of `sin_cos_small`: the long polynomials up to
    /// SMALL_ANGLE and the short ones up to TINY_ANGLE.
    #[test]
    fn small_and_tiny_angle_sin_cos_match_libm() {
        for range in [SMALL_ANGLE, TINY_ANGLE] {
            for i in -1000..=1000 {
                let d = range * i as f64 / 1000.0;
                let (s, c) = sin_cos_small(d);
                let (s0, c0) = d.sin_cos();
                assert!((s - s0).abs() <= 2.0 * f64::EPSILON * s0.abs(), "sin {d}");
                assert!((c - c0).abs() <= 2.0 * f64::EPSILON, "cos {d}");
            }
        }
    }

    /// The fixed-frame pendulum against the model's resting-beam step over
    /// 5 s, for a ring-down within the polynomials' range and for a swing far
    /// beyond it (both branches of θ̈).
    #[test]
    fn fixed_frame_steps_match_the_resting_beam_step() {
        let (_, beam, x) = resting_beam();
        let rk4 = Rk4::new(1e-3, 1).unwrap();
        let (it, id) = (beam.theta_index(), beam.dtheta_index());
        for (offset, rate) in [(1e-4, -2e-3), (0.04, 0.3), (0.5, -1.0)] {
            let mut general = x.clone();
            general[it] += offset;
            general[id] = rate;
            let (mut theta, mut theta_dot) = (vec![0.0; 5000], vec![0.0; 5000]);
            integrate(&beam, &rk4, &general, &mut theta, &mut theta_dot).unwrap();
            let mut worst = 0.0_f64;
            for k in 0..5000 {
                beam.step(&rk4, &mut general);
                worst = worst
                    .max((theta[k] - general[it]).abs())
                    .max(1e-2 * (theta_dot[k] - general[id]).abs());
            }
            assert!(worst <= 1e-12, "offset {offset}: differs by {worst:e}");
        }
    }

    #[test]
    fn a_diverging_beam_is_reported_at_its_sample() {
        let (_, beam, mut x) = resting_beam();
        x[beam.dtheta_index()] = f64::MAX;
        let rk4 = Rk4::new(1e-3, 1).unwrap();
        let (mut theta, mut theta_dot) = ([0.0; 10], [0.0; 10]);
        let diverged = integrate(&beam, &rk4, &x, &mut theta, &mut theta_dot);
        assert_eq!(diverged.unwrap_err(), 0);
    }
}
