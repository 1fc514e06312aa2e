//! Arctangent, sine-cosine and exponential on lanes, branch-free, with fused
//! multiply-adds: the libm functions the scalar solver calls, to within 1-2 ulp.
//!
//! The structure is that of Cephes and fdlibm (argument reduction, a minimax polynomial
//! or rational function on the reduced interval, the quadrant restored by selects); the
//! coefficients are theirs, as published (hence more digits than a double holds). Each lane's result depends on that lane alone, so a vehicle
//! gets the same bits whatever its neighbours in the batch.

#![allow(clippy::excessive_precision)]

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, LN_2};

use pulp::Simd;

use super::lanes::F;

/// 1.5 * 2^52: adding and subtracting it rounds to the nearest integer (|x| < 2^51), and
/// the sum's low mantissa bits are that integer modulo a power of two.
const ROUNDING: f64 = 6_755_399_441_055_744.0;

/// Horner's scheme with fused multiply-adds, highest coefficient first.
#[inline(always)]
fn poly<S: Simd, const N: usize>(x: F<S>, coefficients: [f64; N]) -> F<S> {
    let mut acc = x.k(coefficients[0]);
    for &c in &coefficients[1..] {
        acc = acc.mul_add(x, x.k(c));
    }
    acc
}

/// `atan(x)`, Cephes `atan.c`: reduced to |x| <= tan(pi/8) by `-1/x` above tan(3 pi/8) and
/// `(x-1)/(x+1)` above 0.66, then `x + x^3 P(x^2)/Q(x^2)`.
#[inline(always)]
pub(crate) fn atan<S: Simd>(x: F<S>) -> F<S> {
    const TAN_3PI_8: f64 = 2.414_213_562_373_095;
    const MORE_BITS: f64 = 6.123_233_995_736_766e-17;
    const P: [f64; 5] = [
        -8.750_608_600_031_904e-1,
        -1.615_753_718_733_365e1,
        -7.500_855_792_314_705e1,
        -1.228_866_684_490_136e2,
        -6.485_021_904_942_025e1,
    ];
    const Q: [f64; 6] = [
        1.0,
        2.485_846_490_142_306e1,
        1.650_270_098_316_988_5e2,
        4.328_810_604_912_903e2,
        4.853_903_996_359_137e2,
        1.945_506_571_482_614e2,
    ];
    let ax = x.abs();
    let big = ax.gt(x.k(TAN_3PI_8));
    let mid = ax.gt(x.k(0.66)).and(big.not());
    let num = F::select(big, x.k(-1.0), F::select(mid, ax - 1.0, ax));
    let den = F::select(big, ax, F::select(mid, ax + 1.0, x.k(1.0)));
    let r = num / den;
    let base = F::select(
        big,
        x.k(FRAC_PI_2),
        F::select(mid, x.k(FRAC_PI_4), x.k(0.0)),
    );
    let more = F::select(
        big,
        x.k(MORE_BITS),
        F::select(mid, x.k(0.5 * MORE_BITS), x.k(0.0)),
    );
    let z = r * r;
    let ratio = z * poly(z, P) / poly(z, Q);
    let y = base + (ratio.mul_add(r, r) + more);
    y.copysign(x)
}

/// `(sin x, cos x)`, fdlibm's kernels on [-pi/4, pi/4] after reducing by the nearest
/// multiple of pi/2 in two parts (fused, so each part is exact to the last bit for the
/// arguments the model has: |x| up to about 1e6).
#[inline(always)]
pub(crate) fn sin_cos<S: Simd>(x: F<S>) -> (F<S>, F<S>) {
    const PIO2_HI: f64 = FRAC_PI_2;
    const PIO2_LO: f64 = 6.123_233_995_736_766e-17;
    const SIN: [f64; 6] = [
        1.589_690_995_211_55e-10,
        -2.505_076_025_340_686_3e-8,
        2.755_731_370_707_006_8e-6,
        -1.984_126_982_985_795e-4,
        8.333_333_333_322_49e-3,
        -1.666_666_666_666_663_2e-1,
    ];
    const COS: [f64; 6] = [
        -1.135_964_755_778_819_5e-11,
        2.087_572_321_298_175e-9,
        -2.755_731_435_139_066_3e-7,
        2.480_158_728_947_673e-5,
        -1.388_888_888_887_411e-3,
        4.166_666_666_666_660_2e-2,
    ];
    let shifted = x * std::f64::consts::FRAC_2_PI + ROUNDING;
    let q = shifted - ROUNDING;
    let r = (-q).mul_add(x.k(PIO2_HI), x);
    let r = (-q).mul_add(x.k(PIO2_LO), r);
    let z = r * r;
    let sin_r = (z * r).mul_add(poly(z, SIN), r);
    let half_z = z * 0.5;
    let w = 1.0 - half_z;
    let cos_r = w + (((1.0 - w) - half_z) + z * z * poly(z, COS));
    // Quadrant q mod 4: (s, c), (c, -s), (-s, -c), (-c, s).
    let odd = shifted.bits_set(1);
    let sin_negative = shifted.bits_set(2);
    let sin_v = F::select(odd, cos_r, sin_r);
    let cos_v = F::select(odd, sin_r, cos_r);
    let sin_v = F::select(sin_negative, -sin_v, sin_v);
    // cos is negative in quadrants 1 and 2: bit 1 of q + 1.
    let cos_negative = (shifted + 1.0).bits_set(2);
    let cos_v = F::select(cos_negative, -cos_v, cos_v);
    // Beyond the reduction's range the answer is NaN, never a wrong number.
    let finite = x.abs().lt(x.k(1.0e9));
    let nan = x.k(f64::NAN);
    (F::select(finite, sin_v, nan), F::select(finite, cos_v, nan))
}

/// `exp(x)`, Cephes `exp.c`: `x = n ln 2 + r`, `exp(r) = 1 + 2 r P(r^2) / (Q(r^2) - r P(r^2))`,
/// scaled by `2^n` built in the exponent bits. 0 below -708, +inf above 709.78.
#[inline(always)]
pub(crate) fn exp<S: Simd>(x: F<S>) -> F<S> {
    const LN2_HI: f64 = 6.931_457_519_531_25e-1;
    const LN2_LO: f64 = 1.428_606_820_309_417_3e-6;
    const P: [f64; 3] = [
        1.261_771_930_748_105_9e-4,
        3.029_944_077_074_419_5e-2,
        9.999_999_999_999_999e-1,
    ];
    const Q: [f64; 4] = [
        3.001_985_051_386_644_6e-6,
        2.524_483_403_496_841e-3,
        2.272_655_482_081_550_3e-1,
        2.000_000_000_000_000_0,
    ];
    let clamped = x.clamp(x.k(-708.0), x.k(709.78));
    let n = (clamped * (1.0 / LN_2) + ROUNDING) - ROUNDING;
    let r = (-n).mul_add(x.k(LN2_HI), clamped);
    let r = (-n).mul_add(x.k(LN2_LO), r);
    let rr = r * r;
    let px = r * poly(rr, P);
    let e = 1.0 + 2.0 * px / (poly(rr, Q) - px);
    // 2^(n-1) from its biased exponent: n - 1 + 1023 (1 to 2046) is a small integer, the
    // low mantissa bits of itself + 2^52, shifted into the exponent field by a
    // multiplication; n - 1 keeps 2^1024 (x near 709.78) representable.
    let half_two_n = (n + (1022.0 + 4_503_599_627_370_496.0)).exponent_from_low_bits();
    let y = e * half_two_n * 2.0;
    let y = F::select(x.gt(x.k(709.78)), x.k(f64::INFINITY), y);
    let y = F::select(x.lt(x.k(-708.0)), x.k(0.0), y);
    F::select(x.is_nan(), x, y)
}

#[cfg(test)]
mod tests {
    use crate::sim::batch::levels;

    /// Distance in units in the last place between two finite doubles of one sign.
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        if a.signum() != b.signum() {
            // Across zero: both must be tiny; count through zero.
            return (a.to_bits() & !(1 << 63)) + (b.to_bits() & !(1 << 63));
        }
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    fn check(name: &str, xs: &[f64], max_ulps: u64, reference: fn(f64) -> f64, pick: usize) {
        for level in levels() {
            let got = level.eval_math(xs, pick);
            let mut worst = (0, 0.0);
            for (&x, &g) in xs.iter().zip(&got) {
                let want = reference(x);
                let d = if want.is_nan() {
                    assert!(g.is_nan(), "{name}({x}) = {g} on {level:?}, want NaN");
                    0
                } else {
                    ulps(g, want)
                };
                if d > worst.0 {
                    worst = (d, x);
                }
            }
            assert!(
                worst.0 <= max_ulps,
                "{name} on {level:?}: {} ulp at x = {:e}",
                worst.0,
                worst.1
            );
        }
    }

    fn sweep(lo: f64, hi: f64, n: usize) -> Vec<f64> {
        let mut xs: Vec<f64> = (0..n)
            .map(|i| lo + (hi - lo) * (i as f64 + 0.37) / n as f64)
            .collect();
        xs.extend([
            0.0,
            -0.0,
            1e-300,
            -1e-300,
            1e-8,
            0.66,
            2.414_213_562_373_095,
            1.0,
        ]);
        xs
    }

    #[test]
    fn atan_is_within_two_ulp_of_libm() {
        let mut xs = sweep(-30.0, 30.0, 200_000);
        xs.extend(sweep(-1e6, 1e6, 20_000));
        xs.extend([f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300, f64::NAN]);
        check("atan", &xs, 2, f64::atan, 0);
    }

    #[test]
    fn sin_and_cos_are_within_two_ulp_of_libm() {
        let mut xs = sweep(-8.0, 8.0, 200_000);
        xs.extend(sweep(-2000.0, 2000.0, 20_000));
        check("sin", &xs, 2, f64::sin, 1);
        check("cos", &xs, 2, f64::cos, 2);
        check("sin", &[f64::NAN, f64::INFINITY, 1e10], 0, |_| f64::NAN, 1);
    }

    #[test]
    fn exp_is_within_two_ulp_of_libm() {
        let mut xs = sweep(-5.0, 5.0, 200_000);
        xs.extend(sweep(-700.0, 700.0, 20_000));
        xs.extend([f64::NAN]);
        check("exp", &xs, 2, f64::exp, 3);
        check("exp", &[-1000.0, f64::NEG_INFINITY], 0, |_| 0.0, 3);
        check("exp", &[710.0, f64::INFINITY], 0, |_| f64::INFINITY, 3);
    }
}
