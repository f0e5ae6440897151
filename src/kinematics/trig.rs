//! sin and cos of joint angles together, without a libm call for the
//! arguments a chain sees, four at a time.
//!
//! For |x| < 2²⁰·π/2: Cody–Waite reduction x = n·π/2 + (y₀ + y₁) with π/2
//! split into pieces of 33 bits (n·piece exact), the tail y₁ carrying what
//! y₀ = fl(x − n·π/2) rounds away (a second and third piece only when the
//! first cancels more than 16 bits: |y₀|·2¹⁶ < |x|), then the minimax kernels of fdlibm on
//! [−π/4, π/4] (sin: degree 13, cos: degree 14, each correct to below one ulp
//! with y₁'s first-order term) and the quadrant n mod 4 picks and signs them:
//! (sin, cos) = (s, c), (c, −s), (−s, −c), (−c, s). Larger or non-finite
//! arguments go to libm's `sin_cos`.
//!
//! The common case (one piece of π/2 suffices) has no branch, so four
//! arguments share vector registers ([`sin_cos4`]); a lane that needs more
//! is redone alone by the long path, whose first steps are the same, so a
//! lane's bits do not depend on its neighbours. No fused multiply-add is used, so every build gives the same bits.

/// 1.5·2⁵²: adding it rounds an |f64| < 2⁵¹ to an integer n, held in the
/// low mantissa bits of the sum (1.5·2⁵² ≡ 0 mod 4, so they give n mod 4).
const TO_INT: f64 = 6_755_399_441_055_744.0;
const INV_PIO2: f64 = f64::from_bits(0x3FE4_5F30_6DC9_C883);
/// π/2 = PIO2_1 + PIO2_1T = PIO2_1 + PIO2_2 + PIO2_2T = PIO2_1 + PIO2_2 + PIO2_3 + PIO2_3T.
const PIO2_1: f64 = f64::from_bits(0x3FF9_21FB_5440_0000);
const PIO2_1T: f64 = f64::from_bits(0x3DD0_B461_1A62_6331);
const PIO2_2: f64 = f64::from_bits(0x3DD0_B461_1A60_0000);
const PIO2_2T: f64 = f64::from_bits(0x3BA3_198A_2E03_7073);
const PIO2_3: f64 = f64::from_bits(0x3BA3_198A_2E00_0000);
const PIO2_3T: f64 = f64::from_bits(0x397B_839A_2520_49C1);

const S1: f64 = f64::from_bits(0xBFC5_5555_5555_5549);
const S2: f64 = f64::from_bits(0x3F81_1111_1110_F8A6);
const S3: f64 = f64::from_bits(0xBF2A_01A0_19C1_61D5);
const S4: f64 = f64::from_bits(0x3EC7_1DE3_57B1_FE7D);
const S5: f64 = f64::from_bits(0xBE5A_E5E6_8A2B_9CEB);
const S6: f64 = f64::from_bits(0x3DE5_D93A_5ACF_D57C);

const C1: f64 = f64::from_bits(0x3FA5_5555_5555_554C);
const C2: f64 = f64::from_bits(0xBF56_C16C_16C1_5177);
const C3: f64 = f64::from_bits(0x3EFA_01A0_19CB_1590);
const C4: f64 = f64::from_bits(0xBE92_7E4F_809C_52AD);
const C5: f64 = f64::from_bits(0x3E21_EE9E_BDB4_B1C4);
const C6: f64 = f64::from_bits(0xBDA8_FAE9_BE88_38D4);

/// Biased exponent of x.
#[inline(always)]
fn exponent(x: f64) -> u64 {
    (x.to_bits() >> 52) & 0x7ff
}

/// sin(x + y) on |x| ≤ π/4, |y| ≤ ulp(x)/2.
#[inline(always)]
fn kernel_sin(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let v = z * x;
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

/// cos(x + y) on |x| ≤ π/4, |y| ≤ ulp(x)/2.
#[inline(always)]
fn kernel_cos(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

/// (sin x, cos x) from the reduced argument y₀ + y₁ and n mod 4, without
/// branches: odd n swaps sin and cos, then the sign bits flip by n's bits.
#[inline(always)]
fn quadrant(y0: f64, y1: f64, n: u64) -> (f64, f64) {
    let (s, c) = (kernel_sin(y0, y1), kernel_cos(y0, y1));
    // All-ones if n is odd: a bitwise select keeps this branch-free.
    let odd = (n & 1).wrapping_neg();
    let (sb, cb) = (s.to_bits(), c.to_bits());
    let (s, c) = ((cb & odd) | (sb & !odd), (sb & odd) | (cb & !odd));
    let sign = |v: u64, flip: u64| f64::from_bits(v ^ ((flip & 2) << 62));
    (sign(s, n), sign(c, n + 1))
}

/// Below 2²⁰·π/2 (the bits 0x4139_21fb_0000_0000): one to three pieces of
/// π/2 reduce exactly enough.
const MEDIUM: f64 = f64::from_bits(0x4139_21fb_0000_0000);

/// |x| ≥ [`MEDIUM`], infinite or NaN.
#[inline(always)]
fn huge_or_non_finite(x: f64) -> bool {
    (x.abs() >= MEDIUM) | x.is_nan()
}

/// One lane of the common case: (sin x, cos x) and whether x needs the long
/// path (|x| ≥ [`MEDIUM`], non-finite, or the first piece of π/2 cancelled
/// more than 16 bits, |y₀|·2¹⁶ < |x|). Plain arithmetic and selects only.
#[inline(always)]
fn lane(x: f64) -> (f64, f64, bool) {
    let t = x * INV_PIO2 + TO_INT;
    let fn_ = t - TO_INT;
    let r = x - fn_ * PIO2_1;
    let w = fn_ * PIO2_1T;
    let y0 = r - w;
    let y1 = (r - y0) - w;
    let long = huge_or_non_finite(x) | (y0.abs() * 65536.0 < x.abs());
    let (s, c) = quadrant(y0, y1, t.to_bits());
    (s, c, long)
}

/// The long path: libm for huge or non-finite x, else up to three pieces of π/2.
#[cold]
fn long_path(x: f64) -> (f64, f64) {
    if huge_or_non_finite(x) {
        return x.sin_cos();
    }
    let t = x * INV_PIO2 + TO_INT;
    let fn_ = t - TO_INT;
    let mut r = x - fn_ * PIO2_1;
    let mut w = fn_ * PIO2_1T;
    let mut y0 = r - w;
    let ex = exponent(x);
    // The next piece while y₀ has lost more than 16 (then 49) bits to x.
    for (piece, tail, lost) in [(PIO2_2, PIO2_2T, 16), (PIO2_3, PIO2_3T, 49)] {
        if ex <= exponent(y0) + lost {
            break;
        }
        let t = r;
        w = fn_ * piece;
        r = t - w;
        w = fn_ * tail - ((t - r) - w);
        y0 = r - w;
    }
    quadrant(y0, (r - y0) - w, t.to_bits())
}

/// (sin x, cos x) one at a time (module docs): the lane of [`sin_cos4`],
/// the reference its tests hold the four lanes to.
#[cfg(test)]
fn sin_cos(x: f64) -> (f64, f64) {
    match lane(x) {
        (s, c, false) => (s, c),
        _ => long_path(x),
    }
}

/// (sin, cos) of four arguments (module docs; each agrees with libm to an
/// ulp), the common case in one pass.
#[inline(always)]
pub(crate) fn sin_cos4(x: [f64; 4]) -> ([f64; 4], [f64; 4]) {
    let (mut s, mut c, mut long) = ([0.0; 4], [0.0; 4], [false; 4]);
    for i in 0..4 {
        (s[i], c[i], long[i]) = lane(x[i]);
    }
    if long[0] | long[1] | long[2] | long[3] {
        for i in 0..4 {
            if long[i] {
                (s[i], c[i]) = long_path(x[i]);
            }
        }
    }
    (s, c)
}

#[cfg(test)]
mod tests {
    use super::{sin_cos, sin_cos4};

    /// Distance in units in the last place of `b` (the reference).
    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        let ulp = if b == 0.0 {
            f64::MIN_POSITIVE
        } else {
            let e = b.abs().log2().floor();
            2f64.powf(e - 52.0)
        };
        (a - b).abs() / ulp
    }

    /// Max ulp error against libm over `n` points of [lo, hi] (both ends).
    fn worst(lo: f64, hi: f64, n: usize) -> f64 {
        let mut worst = 0.0_f64;
        for i in 0..=n {
            let x = lo + (hi - lo) * i as f64 / n as f64;
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max(ulps(s, s0)).max(ulps(c, c0));
        }
        worst
    }

    #[test]
    fn agrees_with_libm_to_an_ulp_over_the_joint_range_and_beyond() {
        // Joint ranges (a few π), then far beyond (up to the reduction's bound).
        assert!(worst(-7.0, 7.0, 400_000) <= 1.0, "joint range");
        assert!(worst(-1e3, 1e3, 200_000) <= 1.0, "|x| <= 1e3");
        assert!(worst(-1.6e6, 1.6e6, 200_000) <= 1.0, "|x| <= 1.6e6");
        // Near multiples of π/2, where the reduction cancels most bits.
        for k in 1..2000 {
            let m = k as f64 * std::f64::consts::FRAC_PI_2;
            for x in [m, m.next_up(), m.next_down(), -m] {
                let (s, c) = sin_cos(x);
                let (s0, c0) = x.sin_cos();
                assert!(ulps(s, s0) <= 1.0 && ulps(c, c0) <= 1.0, "x = {x:e}");
            }
        }
    }

    /// Four at a time gives the bits of one at a time, long lanes included.
    #[test]
    fn four_lanes_agree_with_one_bit_for_bit() {
        let odd = [
            0.3,
            -2.9,
            1e7,
            f64::NAN,
            std::f64::consts::FRAC_PI_2,
            -0.0,
            7.0,
            std::f64::consts::FRAC_PI_4.next_up(),
        ];
        for w in odd.windows(4) {
            let x = [w[0], w[1], w[2], w[3]];
            let (s, c) = sin_cos4(x);
            for i in 0..4 {
                let (s1, c1) = sin_cos(x[i]);
                assert_eq!(
                    (s[i].to_bits(), c[i].to_bits()),
                    (s1.to_bits(), c1.to_bits())
                );
            }
        }
    }

    #[test]
    fn small_huge_and_non_finite_arguments() {
        for x in [0.0, -0.0, 1e-300, -1e-12, 1e-8, 2e-8, 0.785, 1e7, -1e300] {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert!(ulps(s, s0) <= 1.0 && ulps(c, c0) <= 1.0, "x = {x:e}");
        }
        assert_eq!(sin_cos(-0.0).0.to_bits(), (-0.0f64).to_bits());
        assert_eq!(sin_cos(1e-300), (1e-300, 1.0));
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan(), "x = {x}");
        }
    }
}
