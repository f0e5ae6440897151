//! Input shapers: identities, literature values, sensitivity, snapping, and
//! joint- and Cartesian-space shaping of trajectories.
#![allow(clippy::needless_range_loop)] // index loops mirror the math

use approx::{assert_abs_diff_eq, assert_relative_eq};
use beam_handling::Error;
use beam_handling::execution::{JointTrajectory, TrajectoryError};
use beam_handling::kinematics::{Chain, Limits};
use beam_handling::shaping::{
    BeamReference, CartesianOptions, Shaper, ShaperKind, ShapingError, beam_path_deviation,
    shape_cartesian_trajectory, shape_joint_trajectory, track_beam_reference,
};
use nalgebra::{DMatrix, Matrix3, Vector3, Vector6};
use std::f64::consts::PI;

/// The beam mode of the paper's T1 (ω_n = 18.57 rad/s, ζ = 0.005).
const W: f64 = 18.57;
const Z: f64 = 0.005;
const ZETAS: [f64; 4] = [0.0, 0.005, 0.05, 0.1];

fn damped_period(w: f64, z: f64) -> f64 {
    2.0 * PI / (w * (1.0 - z * z).sqrt())
}

/// Local maxima of V over ω/ω_n ∈ (lo, hi) on a 1e-5 grid (refined values).
fn hump_heights(s: &Shaper, lo: f64, hi: f64) -> Vec<(f64, f64)> {
    let v = |r: f64| s.residual_vibration(r * s.omega_n, s.zeta);
    let h = 1e-5;
    let mut out = Vec::new();
    let mut r = lo;
    while r < hi {
        let (a, b, c) = (v(r - h), v(r), v(r + h));
        if b > a && b >= c {
            out.push((r, b));
        }
        r += h;
    }
    out
}

#[test]
fn amplitudes_sum_to_one_and_times_increase() {
    for z in ZETAS {
        for kind in ShaperKind::ALL {
            let s =
                Shaper::design(kind, W, z).unwrap_or_else(|e| panic!("{kind} at zeta {z}: {e}"));
            assert_abs_diff_eq!(s.amplitudes.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
            assert_eq!(s.times[0], 0.0);
            assert!(
                s.times.windows(2).all(|w| w[1] > w[0]),
                "{kind}: {:?}",
                s.times
            );
            if kind.is_negative() {
                assert!(s.amplitudes.iter().any(|a| *a < 0.0));
            } else {
                assert!(
                    s.amplitudes.iter().all(|a| *a > 0.0),
                    "{kind}: {:?}",
                    s.amplitudes
                );
            }
            assert_eq!(s.tolerance.is_some(), kind.uses_tolerance());
            assert_eq!(s.duration(), *s.times.last().unwrap());
        }
    }
}

#[test]
fn zero_vibration_at_the_design_point() {
    use ShaperKind::*;
    for z in ZETAS {
        for kind in [Zv, Zvd, Zvdd, Mzv, Ei2, UmZv, UmZvd, PsZv] {
            let s = Shaper::design(kind, W, z).unwrap();
            assert!(
                s.residual_at_design() < 1e-12,
                "{kind} zeta {z}: V = {:e}",
                s.residual_at_design()
            );
        }
    }
}

#[test]
fn ei_and_ei3_have_tolerance_humps_at_design() {
    for z in ZETAS {
        for tol in [0.02, 0.05, 0.1] {
            for kind in [ShaperKind::Ei, ShaperKind::Ei3] {
                let s = Shaper::design_with_tolerance(kind, W, z, tol).unwrap();
                assert_relative_eq!(s.residual_at_design(), tol, max_relative = 1e-10);
                // A hump: zero slope at ω_n.
                let (_, dv) = s.residual_vibration_with_derivative(W, z);
                assert!(
                    dv.abs() * W < 1e-10,
                    "{kind} zeta {z} tol {tol}: dV/dω·ω = {:e}",
                    dv * W
                );
            }
        }
    }
    // Default tolerance is 5 %.
    let s = Shaper::design(ShaperKind::Ei, W, Z).unwrap();
    assert_eq!(s.tolerance, Some(0.05));
    assert_relative_eq!(s.residual_at_design(), 0.05, max_relative = 1e-10);
}

#[test]
fn multi_hump_shapers_keep_every_hump_at_the_tolerance() {
    for z in [0.0, 0.005, 0.05] {
        let s = Shaper::design(ShaperKind::Ei2, W, z).unwrap();
        let humps = hump_heights(&s, 0.5, 1.5);
        assert_eq!(humps.len(), 2, "EI2 zeta {z}: {humps:?}");
        for (r, v) in &humps {
            assert_relative_eq!(*v, 0.05, max_relative = 1e-6);
            assert!((r - 1.0).abs() > 0.1);
        }
        let s = Shaper::design(ShaperKind::Ei3, W, z).unwrap();
        let humps = hump_heights(&s, 0.4, 1.6);
        assert_eq!(humps.len(), 3, "EI3 zeta {z}: {humps:?}");
        for (_, v) in &humps {
            assert_relative_eq!(*v, 0.05, max_relative = 1e-6);
        }
        // EI: the one hump is at ω_n.
        let s = Shaper::design(ShaperKind::Ei, W, z).unwrap();
        let humps = hump_heights(&s, 0.6, 1.4);
        assert_eq!(humps.len(), 1);
        assert_abs_diff_eq!(humps[0].0, 1.0, epsilon = 2e-5);
    }
}

#[test]
fn zv_family_durations_and_closed_forms() {
    for z in ZETAS {
        let td = damped_period(W, z);
        let k = (-z * PI / (1.0 - z * z).sqrt()).exp();
        let zv = Shaper::design(ShaperKind::Zv, W, z).unwrap();
        assert_relative_eq!(zv.duration(), td / 2.0, max_relative = 1e-14);
        assert_relative_eq!(zv.amplitudes[0], 1.0 / (1.0 + k), max_relative = 1e-14);
        assert_relative_eq!(zv.amplitudes[1], k / (1.0 + k), max_relative = 1e-14);
        let zvd = Shaper::design(ShaperKind::Zvd, W, z).unwrap();
        assert_relative_eq!(zvd.duration(), td, max_relative = 1e-14);
        assert_relative_eq!(
            zvd.amplitudes[1],
            2.0 * k / (1.0 + k).powi(2),
            max_relative = 1e-13
        );
        // ZVD: also zero slope at ω_n (V is quadratic in the frequency error).
        let e = 1e-4;
        let v_off = zvd.residual_vibration(W * (1.0 + e), z);
        assert!(v_off < 10.0 * e * e, "ZVD V(1+1e-4) = {v_off:e}");
        let zvdd = Shaper::design(ShaperKind::Zvdd, W, z).unwrap();
        assert_relative_eq!(zvdd.duration(), 1.5 * td, max_relative = 1e-14);
        assert!(zvdd.residual_vibration(W * (1.0 + 1e-3), z) < 1e-7);
        let mzv = Shaper::design(ShaperKind::Mzv, W, z).unwrap();
        assert_relative_eq!(mzv.duration(), 0.75 * td, max_relative = 1e-14);
    }
    // Undamped ZV: V(r) = |cos(πr/2)|.
    let zv = Shaper::design(ShaperKind::Zv, W, 0.0).unwrap();
    for p in zv.sensitivity_curve(11).unwrap() {
        assert_abs_diff_eq!(
            p.vibration,
            (PI * p.ratio / 2.0).cos().abs(),
            epsilon = 1e-14
        );
    }
}

#[test]
fn damped_ei_matches_singhose_curve_fits() {
    // Curve fits of the damped EI (V = 0.05), as published with the EI shaper
    // (times in damped periods T_d). They are approximations and fix t3 = T_d,
    // while the defining equations solved here leave t3 free, so agreement is
    // to ~1e-3 (and it degrades as ζ grows).
    for z in [0.005, 0.02, 0.05] {
        let v = 0.05;
        let s = Shaper::design(ShaperKind::Ei, W, z).unwrap();
        let td = damped_period(W, z);
        let a1 = 0.249684
            + 0.249623 * v
            + 0.800081 * z
            + 1.23328 * v * z
            + 0.495987 * z * z
            + 3.17316 * v * z * z;
        let a3 = 0.251489 + 0.21474 * v - 0.832493 * z + 1.41498 * v * z + 0.851806 * z * z
            - 4.90094 * v * z * z;
        let t2 = 0.499899
            + 0.461586 * v * z
            + 4.26169 * v * z * z
            + 1.75601 * v * z.powi(3)
            + 8.57843 * v * v * z
            - 108.644 * v * v * z * z
            + 336.989 * v * v * z.powi(3);
        assert_abs_diff_eq!(s.amplitudes[0], a1, epsilon = 2e-3);
        assert_abs_diff_eq!(s.amplitudes[2], a3, epsilon = 2e-3);
        assert_abs_diff_eq!(s.times[1] / td, t2, epsilon = 2e-3);
        assert_abs_diff_eq!(s.times[2] / td, 1.0, epsilon = 2e-3);
    }
}

#[test]
fn unity_magnitude_shapers() {
    for z in ZETAS {
        let tn = 2.0 * PI / W;
        let um = Shaper::design(ShaperKind::UmZv, W, z).unwrap();
        assert_eq!(um.amplitudes, vec![1.0, -1.0, 1.0]);
        let umd = Shaper::design(ShaperKind::UmZvd, W, z).unwrap();
        assert_eq!(umd.amplitudes, vec![1.0, -1.0, 1.0, -1.0, 1.0]);
        for s in [&um, &umd] {
            assert!(
                s.partial_sums()
                    .iter()
                    .all(|p| (-1e-15..=1.0 + 1e-15).contains(p))
            );
        }
        // UM-ZVD: also zero slope at ω_n.
        assert!(umd.residual_vibration(W * 1.0001, z) < 1e-6);
        // Singhose's cubic fits of the damped times (in T_n) agree to ~1e-4.
        let fit = |c: [f64; 4]| c[0] + z * (c[1] + z * (c[2] + z * c[3]));
        assert_abs_diff_eq!(
            um.times[1] / tn,
            fit([0.16658, 0.29277, 0.075438, 0.21335]),
            epsilon = 5e-4
        );
        assert_abs_diff_eq!(
            um.times[2] / tn,
            fit([0.33323, 0.0053322, 0.17914, 0.20125]),
            epsilon = 5e-4
        );
        assert_abs_diff_eq!(
            umd.times[4] / tn,
            fit([0.73228, 0.00992, 0.49385, 0.38633]),
            epsilon = 5e-4
        );
        // Negative shapers are shorter than their positive counterparts.
        let zv = Shaper::design(ShaperKind::Zv, W, z).unwrap();
        let zvd = Shaper::design(ShaperKind::Zvd, W, z).unwrap();
        assert!(um.duration() < zv.duration() && umd.duration() < zvd.duration());
    }
    // Undamped: UM-ZV at 0, T/6, T/3; UM-ZVD symmetric about its middle impulse.
    let tn = 2.0 * PI / W;
    let um = Shaper::design(ShaperKind::UmZv, W, 0.0).unwrap();
    assert_relative_eq!(um.times[1], tn / 6.0, max_relative = 1e-12);
    assert_relative_eq!(um.times[2], tn / 3.0, max_relative = 1e-12);
    let umd = Shaper::design(ShaperKind::UmZvd, W, 0.0).unwrap();
    let t = &umd.times;
    assert_relative_eq!(t[4] - t[3], t[1], max_relative = 1e-9);
    assert_relative_eq!(t[4], 2.0 * t[2], max_relative = 1e-9);
    // The published ζ = 0 values are the constants of cubic fits: they leave
    // V(ω_n) = 1.7e-4, while the solved times give V < 1e-15; they agree to 2e-4.
    for (ti, expect) in t.iter().zip([0.0, 0.08945, 0.36613, 0.64277, 0.73228]) {
        assert_abs_diff_eq!(ti / tn, expect, epsilon = 2e-4);
    }
}

#[test]
fn partial_sum_shaper() {
    for z in ZETAS {
        let ps = Shaper::design(ShaperKind::PsZv, W, z).unwrap();
        assert_eq!(ps.amplitudes, vec![1.0, -2.0, 2.0]);
        let sums = ps.partial_sums();
        assert_eq!(sums, vec![1.0, -1.0, 1.0]);
        let um = Shaper::design(ShaperKind::UmZv, W, z).unwrap();
        assert!(ps.duration() < um.duration());
    }
    // Undamped: the bang-bang switching times θ/ω_n and (π − θ)/ω_n, θ = arccos(1/4).
    let ps = Shaper::design(ShaperKind::PsZv, W, 0.0).unwrap();
    let th = 0.25f64.acos();
    assert_relative_eq!(ps.times[1], th / W, max_relative = 1e-12);
    assert_relative_eq!(ps.times[2], (PI - th) / W, max_relative = 1e-12);
}

#[test]
fn residual_vibration_derivative_matches_finite_differences() {
    for kind in ShaperKind::ALL {
        let s = Shaper::design(kind, W, 0.02).unwrap();
        for r in [0.6, 0.83, 1.17, 1.4] {
            let (w, z) = (r * W, 0.03);
            let (_, dv) = s.residual_vibration_with_derivative(w, z);
            let h = 1e-6 * w;
            let fd = (s.residual_vibration(w + h, z) - s.residual_vibration(w - h, z)) / (2.0 * h);
            assert_abs_diff_eq!(dv, fd, epsilon = 1e-7 * (1.0 + fd.abs()));
        }
    }
}

#[test]
fn sensitivity_curve_and_insensitivity() {
    let s = Shaper::design(ShaperKind::Zvd, W, Z).unwrap();
    let c = s.sensitivity_curve(101).unwrap();
    assert_eq!(c.len(), 101);
    assert_eq!(c[0].ratio, 0.5);
    assert_abs_diff_eq!(c[100].ratio, 1.5, epsilon = 1e-15);
    assert_abs_diff_eq!(c[50].vibration, s.residual_at_design(), epsilon = 1e-15);
    // Undamped ZV: V ≤ 5 % for |cos(πr/2)| ≤ 0.05, a band of 2 − 4·acos(0.05)/π.
    let zv = Shaper::design(ShaperKind::Zv, W, 0.0).unwrap();
    assert_abs_diff_eq!(
        zv.insensitivity(0.05).unwrap(),
        2.0 - 4.0 * 0.05f64.acos() / PI,
        epsilon = 1e-9
    );
    // Known 5 % insensitivities: ZVD ≈ 0.29, EI ≈ 0.40, EI2 ≈ 0.73, EI3 ≈ 0.97.
    for (kind, expect) in [
        (ShaperKind::Zvd, 0.29),
        (ShaperKind::Ei, 0.40),
        (ShaperKind::Ei2, 0.73),
        (ShaperKind::Ei3, 0.97),
    ] {
        let s = Shaper::design(kind, W, 0.0).unwrap();
        assert_abs_diff_eq!(s.insensitivity(0.05).unwrap(), expect, epsilon = 0.01);
    }
}

#[test]
fn snapping_to_one_millisecond() {
    let dt = 1e-3;
    for kind in ShaperKind::ALL {
        let s = Shaper::design(kind, W, Z).unwrap();
        let sn = s.snap(dt).unwrap();
        assert!(sn.max_time_shift <= dt / 2.0 + 1e-15);
        assert_eq!(sn.delays.len(), s.len());
        for (i, &d) in sn.delays.iter().enumerate() {
            assert_eq!(d, (s.times[i] / dt).round() as usize);
            assert_abs_diff_eq!(sn.shaper.times[i], d as f64 * dt, epsilon = 1e-15);
        }
        assert_eq!(sn.residual_exact, s.residual_at_design());
        assert_eq!(sn.residual_snapped, sn.shaper.residual_at_design());
        // Rounding by ≤ 0.5 ms costs at most ~ Σ|A_i|·ω·dt/2 of vibration.
        let bound: f64 = s.amplitudes.iter().map(|a| a.abs()).sum::<f64>() * W * dt / 2.0;
        assert!(
            (sn.residual_snapped - sn.residual_exact).abs() <= bound,
            "{kind}"
        );
        assert!(sn.band_max_snapped <= sn.band_max_exact + bound);
    }
    // ZV: the second impulse moves from T_d/2 = 169.18 ms to 169 ms; V grows to
    // |A_1 + A_2 e^{ζω(δ)} e^{−iω_d δ}|-like values ≈ A_2·ω_d·|δ|.
    let zv = Shaper::design(ShaperKind::Zv, W, Z).unwrap();
    let sn = zv.snap(dt).unwrap();
    assert_eq!(sn.delays, vec![0, 169]);
    let delta = zv.times[1] - 0.169;
    let wd = W * (1.0 - Z * Z).sqrt();
    assert_relative_eq!(
        sn.residual_snapped,
        zv.amplitudes[1] * wd * delta,
        max_relative = 0.02
    );
    // Coarse grid: PS-ZV's −2 and +2 land on the same sample and merge.
    let ps = Shaper::design(ShaperKind::PsZv, W, Z).unwrap();
    let coarse = ps.snap(0.1).unwrap();
    assert_eq!(coarse.delays, vec![0, 1]);
    assert_eq!(coarse.shaper.amplitudes, vec![1.0, 0.0]);
    assert!(matches!(
        zv.snap(0.0),
        Err(ShapingError::InvalidParameter(_))
    ));
}

#[test]
fn invalid_parameters_are_errors() {
    for (w, z) in [
        (0.0, 0.0),
        (f64::NAN, 0.0),
        (-1.0, 0.0),
        (W, 1.0),
        (W, -0.1),
        (W, f64::NAN),
    ] {
        assert!(matches!(
            Shaper::design(ShaperKind::Zv, w, z),
            Err(ShapingError::InvalidParameter(_))
        ));
    }
    for tol in [0.0, -0.1, 0.6, f64::INFINITY] {
        assert!(Shaper::design_with_tolerance(ShaperKind::Ei, W, Z, tol).is_err());
    }
    assert!(Shaper::design_with_tolerance(ShaperKind::Zv, W, Z, 0.0).is_ok());
    assert!(matches!(
        "XYZ".parse::<ShaperKind>(),
        Err(ShapingError::UnknownType(_))
    ));
    assert_eq!("um-zv".parse::<ShaperKind>().unwrap(), ShaperKind::UmZv);
    assert_eq!("EI3".parse::<ShaperKind>().unwrap(), ShaperKind::Ei3);
    for k in ShaperKind::ALL {
        assert_eq!(k.name().parse::<ShaperKind>().unwrap(), k);
    }
    assert!(Shaper::custom(vec![0.5, 0.4], vec![0.0, 0.1], W, Z).is_err());
    assert!(Shaper::custom(vec![0.5, 0.5], vec![0.1, 0.2], W, Z).is_err());
    assert!(Shaper::custom(vec![0.5, 0.5], vec![0.0], W, Z).is_err());
    let c = Shaper::custom(vec![0.5, 0.5], vec![0.0, PI / W], W, 0.0).unwrap();
    assert!(c.residual_at_design() < 1e-15);
    assert!(c.residual_vibration(-1.0, 0.0).is_nan());
}

// ---------------------------------------------------------------------------
// Shaping trajectories.

const DT: f64 = 1e-3;
const Q0: [f64; 7] = [
    -PI / 2.0,
    -PI / 6.0,
    0.0,
    -2.0 * PI / 3.0,
    -PI / 2.0,
    PI / 2.0,
    PI / 4.0,
];

fn panda() -> Limits {
    Limits::panda()
}

/// Rest-to-rest motion with q̈_j = A_j sin(2πt/T) held per ms.
fn sine_motion(amp: &[f64; 7], t_total: f64) -> JointTrajectory {
    let m = (t_total / DT).round() as usize;
    let mut a = DMatrix::zeros(m, 7);
    for k in 0..m {
        let s = (2.0 * PI * k as f64 * DT / t_total).sin();
        for j in 0..7 {
            a[(k, j)] = amp[j] * s;
        }
    }
    JointTrajectory::from_accelerations(DT, &Q0, &[0.0; 7], &a).unwrap()
}

/// Residual vibration envelope of a mode ẍ + 2ζωẋ + ω²x = −c·q̈(t), driven by
/// the held accelerations of `t` (RK4, one step per sample, exact enough at
/// ω·dt = 0.02), evaluated at `t_eval` after the motion.
fn mode_amplitude(t: &JointTrajectory, c: &[f64; 7], w: f64, z: f64, t_eval: f64) -> f64 {
    let f = |x: f64, v: f64, u: f64| (v, -2.0 * z * w * v - w * w * x - u);
    let (mut x, mut v) = (0.0, 0.0);
    let steps = (t_eval / t.dt).round() as usize;
    for k in 0..steps {
        let u: f64 = if k < t.len() {
            (0..7).map(|j| c[j] * t.acceleration[(k, j)]).sum()
        } else {
            0.0
        };
        let h = t.dt;
        let k1 = f(x, v, u);
        let k2 = f(x + 0.5 * h * k1.0, v + 0.5 * h * k1.1, u);
        let k3 = f(x + 0.5 * h * k2.0, v + 0.5 * h * k2.1, u);
        let k4 = f(x + h * k3.0, v + h * k3.1, u);
        x += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        v += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
    }
    let wd = w * (1.0 - z * z).sqrt();
    (x * x + ((v + z * w * x) / wd).powi(2)).sqrt()
}

const AMP: [f64; 7] = [4.0, -3.0, 5.0, 6.0, -4.0, 5.0, 3.0];
const COUPLING: [f64; 7] = [0.3, -0.5, 0.2, 0.4, -0.1, 0.25, 0.05];

#[test]
fn joint_space_shaping_is_consistent_and_removes_the_mode() {
    let original = sine_motion(&AMP, 0.3);
    for kind in [
        ShaperKind::Zv,
        ShaperKind::Zvd,
        ShaperKind::Ei,
        ShaperKind::UmZv,
    ] {
        let s = Shaper::design(kind, W, Z).unwrap();
        let shaped = shape_joint_trajectory(&original, &s, &panda()).unwrap();
        let t = &shaped.trajectory;
        let n_m = *shaped.shaper.delays.last().unwrap();
        assert_eq!(t.len(), original.len() + n_m);
        assert!(
            t.integration_defect() < 1e-12,
            "{kind}: defect {:e}",
            t.integration_defect()
        );
        for j in 0..7 {
            assert_abs_diff_eq!(
                t.position[(t.len() - 1, j)],
                original.position[(original.len() - 1, j)],
                epsilon = 1e-12
            );
            assert_abs_diff_eq!(t.velocity[(t.len() - 1, j)], 0.0, epsilon = 1e-12);
            assert_abs_diff_eq!(t.position[(0, j)], Q0[j], epsilon = 1e-15);
        }
        assert!(shaped.is_feasible(), "{kind}: {:?}", shaped.limit_check);

        // The mode's residual amplitude, compared at the same time after both
        // motions ended, shrinks by exactly V_snapped·e^{ζω t_m} (LTI system).
        for w_plant in [W, 1.1 * W, 0.9 * W] {
            let t_eval = 1.0;
            let a0 = mode_amplitude(&original, &COUPLING, w_plant, Z, t_eval);
            let a1 = mode_amplitude(t, &COUPLING, w_plant, Z, t_eval);
            let sn = &shaped.shaper.shaper;
            let expect = sn.residual_vibration(w_plant, Z) * (Z * w_plant * sn.duration()).exp();
            assert_relative_eq!(a1 / a0, expect, max_relative = 1e-4, epsilon = 1e-9);
            if w_plant == W && kind != ShaperKind::Ei {
                assert!(a1 / a0 < 0.1, "{kind}: reduction to {:.3e}", a1 / a0);
            }
        }
    }
}

#[test]
fn joint_space_shaping_reports_infeasible_without_panicking() {
    // Accelerations at 90 % of the limits: averaging shapers stay feasible, the
    // partial-sum shaper (+1 −2 +2) amplifies the acceleration by ~1.45.
    let lim = panda();
    let mut amp = [0.0; 7];
    for j in 0..7 {
        amp[j] = 0.9 * lim.acceleration[j];
    }
    let original = sine_motion(&amp, 0.2);
    assert!(original.check_limits(&lim).is_ok());
    let zvd = shape_joint_trajectory(
        &original,
        &Shaper::design(ShaperKind::Zvd, W, Z).unwrap(),
        &lim,
    )
    .unwrap();
    assert!(zvd.is_feasible());
    let ps = shape_joint_trajectory(
        &original,
        &Shaper::design(ShaperKind::PsZv, W, Z).unwrap(),
        &lim,
    )
    .unwrap();
    assert!(!ps.is_feasible());
    assert!(matches!(
        ps.limit_check,
        Err(TrajectoryError::LimitViolation { .. })
    ));

    // Not rest-to-rest: an error naming what is wrong.
    let mut moving = original.clone();
    moving.velocity[(0, 2)] = 0.1;
    let e = shape_joint_trajectory(
        &moving,
        &Shaper::design(ShaperKind::Zv, W, Z).unwrap(),
        &lim,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            Error::Shaping(ShapingError::NotAtRest {
                which: "start",
                joint: 2,
                ..
            })
        ),
        "{e}"
    );
}

// ---------------------------------------------------------------------------
// Cartesian space on the Panda with the beam.

fn chain() -> Chain {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/robots/panda_beam.urdf");
    assert!(
        std::path::Path::new(path).exists(),
        "{path} is missing: the Cartesian shaping test needs the project's Panda + beam URDF"
    );
    Chain::from_urdf_file(path, "panda_link0", "beam").unwrap()
}

/// A straight 0.2 m move of the beam frame along −x (T1's displacement) with
/// a quintic time law over `t_f`, orientation held: mapped to joints by the
/// differential IK itself.
fn straight_line(chain: &Chain, t_f: f64) -> JointTrajectory {
    let mut fk = beam_handling::kinematics::FrameKinematics::new(7);
    chain.pose_jacobian(&Q0, &mut fk).unwrap();
    let (p0, r0): (Vector3<f64>, Matrix3<f64>) = (fk.position, fk.rotation);
    let m = (t_f / DT).round() as usize + 1;
    let d = Vector3::new(-0.2, 0.0, 0.0);
    let mut reference = BeamReference {
        dt: DT,
        position: Vec::new(),
        rotation: vec![r0; m],
        twist: Vec::new(),
    };
    for k in 0..m {
        let s = (k as f64 * DT / t_f).min(1.0);
        let pos = 10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5);
        let vel = (30.0 * s * s - 60.0 * s.powi(3) + 30.0 * s.powi(4)) / t_f;
        reference.position.push(p0 + d * pos);
        let mut tw = Vector6::zeros();
        tw.fixed_rows_mut::<3>(0).copy_from(&(d * vel));
        reference.twist.push(tw);
    }
    let tracked = track_beam_reference(
        chain,
        &Q0,
        &reference,
        None,
        &panda(),
        &CartesianOptions::default(),
    )
    .unwrap();
    assert!(
        tracked.max_position_error < 1e-5,
        "{:e}",
        tracked.max_position_error
    );
    assert!(tracked.max_orientation_error < 1e-5);
    tracked.trajectory
}

#[test]
fn cartesian_shaping_keeps_the_straight_path() {
    let chain = chain();
    let original = straight_line(&chain, 0.6);
    assert!(original.check_limits(&panda()).is_ok());
    let zv = Shaper::design(ShaperKind::Zv, W, Z).unwrap();
    let opts = CartesianOptions::default();
    let cart = shape_cartesian_trajectory(&chain, &original, &zv, &panda(), &opts).unwrap();
    assert!(cart.is_feasible(), "{:?}", cart.infeasible_reason);
    // Stated bounds: tracking of the shaped reference within 0.1 mm / 1 mrad,
    // and the beam stays within 0.1 mm of the original straight path.
    assert!(
        cart.max_position_error < 1e-4,
        "{:e}",
        cart.max_position_error
    );
    assert!(
        cart.max_orientation_error < 1e-3,
        "{:e}",
        cart.max_orientation_error
    );
    assert!(cart.final_position_error < 1e-5 && cart.final_orientation_error < 1e-5);
    let dev_cart = beam_path_deviation(&chain, &original, &cart.trajectory).unwrap();
    assert!(dev_cart < 1e-4, "Cartesian path deviation {dev_cart:e} m");
    // Joint-space shaping of the same motion bends the path more.
    let joint = shape_joint_trajectory(&original, &zv, &panda()).unwrap();
    let dev_joint = beam_path_deviation(&chain, &original, &joint.trajectory).unwrap();
    assert!(
        dev_joint > dev_cart,
        "joint {dev_joint:e} vs Cartesian {dev_cart:e}"
    );
    assert_eq!(cart.trajectory.len(), joint.trajectory.len());
}

#[test]
fn cartesian_shaping_reports_infeasibility() {
    let chain = chain();
    let original = straight_line(&chain, 0.5);
    // Limits just above what the unshaped motion uses (1 % margin on q̈ and jerk).
    let mut tight = panda();
    for j in 0..7 {
        let a_max = original.acceleration.column(j).amax();
        let j_max = (0..=original.len())
            .map(|k| original.jerk(k, j).abs())
            .fold(0.0, f64::max);
        tight.acceleration[j] = 1.01 * a_max.max(1e-3);
        tight.jerk[j] = 1.01 * j_max.max(1e-3);
    }
    assert!(original.check_limits(&tight).is_ok());
    // PS-ZV (+1 −2 +2) amplifies the accelerations: reported infeasible, no panic.
    let ps = Shaper::design(ShaperKind::PsZv, W, Z).unwrap();
    let opts = CartesianOptions::default();
    let cart = shape_cartesian_trajectory(&chain, &original, &ps, &tight, &opts).unwrap();
    assert!(!cart.is_feasible());
    assert!(matches!(
        cart.limit_check,
        Err(TrajectoryError::LimitViolation { .. })
    ));
    assert!(
        cart.infeasible_reason
            .as_deref()
            .unwrap()
            .contains("exceeds its")
    );
    // A tracking bound that cannot be met is reported as well.
    let strict = CartesianOptions {
        max_position_error: 1e-12,
        ..CartesianOptions::default()
    };
    let zv = Shaper::design(ShaperKind::Zv, W, Z).unwrap();
    let cart = shape_cartesian_trajectory(&chain, &original, &zv, &panda(), &strict).unwrap();
    assert!(cart.limit_check.is_ok());
    assert!(!cart.is_feasible());
    assert!(
        cart.infeasible_reason
            .as_deref()
            .unwrap()
            .contains("tracking")
    );
    // Bad options and mismatched inputs are errors.
    let bad = CartesianOptions {
        position_gain: 2000.0,
        ..CartesianOptions::default()
    };
    assert!(matches!(
        shape_cartesian_trajectory(&chain, &original, &zv, &panda(), &bad),
        Err(Error::Shaping(ShapingError::InvalidParameter(_)))
    ));
}
