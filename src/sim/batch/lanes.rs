//! `f64` lanes of two SIMD registers, with operators, so that the batch step reads like
//! the scalar one. A thin wrapper over `pulp`'s instruction-set tokens: the token is
//! zero-sized and every method is `#[inline(always)]`, so the whole step compiles once
//! per instruction set inside the function `pulp` dispatches to.
//!
//! Two registers rather than one: the step is a long chain of dependent operations
//! (divisions and square roots among them), and two independent chains keep the
//! floating-point units busy where one waits on latency (measured in BENCHMARKS.md).

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

use pulp::Simd;

/// Two registers of `f64` lanes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct F<S: Simd> {
    pub(crate) s: S,
    v: [S::f64s; 2],
}

/// A per-lane condition.
#[derive(Clone, Copy, Debug)]
pub(crate) struct M<S: Simd> {
    s: S,
    m: [S::m64s; 2],
}

/// Applies a `pulp` operation to each register.
macro_rules! each {
    ($s:expr, $op:ident, $($a:expr),+) => {
        [$s.$op($($a[0]),+), $s.$op($($a[1]),+)]
    };
}

impl<S: Simd> F<S> {
    /// Number of lanes.
    pub(crate) const LANES: usize = 2 * S::F64_LANES;

    #[inline(always)]
    pub(crate) fn splat(s: S, x: f64) -> Self {
        let v = s.splat_f64s(x);
        F { s, v: [v, v] }
    }

    /// Lanes from a slice of exactly [`F::LANES`] values. Filling a buffer and loading it
    /// once is much cheaper than writing lanes one by one ([`F::set_lane`]): a narrow
    /// store followed by a wide load of the same bytes stalls the pipeline.
    #[inline(always)]
    pub(crate) fn load(s: S, lanes: &[f64]) -> Self {
        let (lo, hi) = lanes.split_at(S::F64_LANES);
        F {
            s,
            v: [s.partial_load_f64s(lo), s.partial_load_f64s(hi)],
        }
    }

    /// The lanes as a slice.
    #[inline(always)]
    pub(crate) fn lanes(&self) -> &[f64] {
        pulp::bytemuck::cast_slice(&self.v[..])
    }

    /// The lanes as a mutable slice.
    #[inline(always)]
    pub(crate) fn lanes_mut(&mut self) -> &mut [f64] {
        pulp::bytemuck::cast_slice_mut(&mut self.v[..])
    }

    #[inline(always)]
    pub(crate) fn lane(&self, i: usize) -> f64 {
        self.lanes()[i]
    }

    #[inline(always)]
    pub(crate) fn set_lane(&mut self, i: usize, x: f64) {
        self.lanes_mut()[i] = x;
    }

    #[inline(always)]
    fn with(self, v: [S::f64s; 2]) -> Self {
        F { s: self.s, v }
    }

    #[inline(always)]
    fn mask(self, m: [S::m64s; 2]) -> M<S> {
        M { s: self.s, m }
    }

    #[inline(always)]
    pub(crate) fn k(self, x: f64) -> Self {
        F::splat(self.s, x)
    }

    /// `self * a + b`, fused (one rounding) on every instruction set.
    #[inline(always)]
    pub(crate) fn mul_add(self, a: Self, b: Self) -> Self {
        self.with(each!(self.s, mul_add_f64s, self.v, a.v, b.v))
    }

    #[inline(always)]
    pub(crate) fn abs(self) -> Self {
        self.with(each!(self.s, abs_f64s, self.v))
    }

    #[inline(always)]
    pub(crate) fn sqrt(self) -> Self {
        self.with(each!(self.s, sqrt_f64s, self.v))
    }

    /// The smaller of the two; `x.min(y)` of `f64` for the non-NaN values the model has.
    #[inline(always)]
    pub(crate) fn min(self, o: Self) -> Self {
        F::select(self.lt(o), self, o)
    }

    /// The larger of the two, as [`F::min`].
    #[inline(always)]
    pub(crate) fn max(self, o: Self) -> Self {
        F::select(self.gt(o), self, o)
    }

    /// `f64::max` semantics where `self` may be NaN: NaN gives `o`.
    #[inline(always)]
    pub(crate) fn max_ignoring_nan(self, o: Self) -> Self {
        F::select(self.ge(o), self, o)
    }

    #[inline(always)]
    pub(crate) fn clamp(self, lo: Self, hi: Self) -> Self {
        self.max(lo).min(hi)
    }

    #[inline(always)]
    pub(crate) fn lt(self, o: Self) -> M<S> {
        self.mask(each!(self.s, less_than_f64s, self.v, o.v))
    }

    #[inline(always)]
    pub(crate) fn le(self, o: Self) -> M<S> {
        self.mask(each!(self.s, less_than_or_equal_f64s, self.v, o.v))
    }

    #[inline(always)]
    pub(crate) fn gt(self, o: Self) -> M<S> {
        self.mask(each!(self.s, greater_than_f64s, self.v, o.v))
    }

    #[inline(always)]
    pub(crate) fn ge(self, o: Self) -> M<S> {
        self.mask(each!(self.s, greater_than_or_equal_f64s, self.v, o.v))
    }

    #[inline(always)]
    pub(crate) fn eq(self, o: Self) -> M<S> {
        self.mask(each!(self.s, equal_f64s, self.v, o.v))
    }

    /// Lanes that are NaN.
    #[inline(always)]
    pub(crate) fn is_nan(self) -> M<S> {
        self.eq(self).not()
    }

    #[inline(always)]
    pub(crate) fn select(m: M<S>, if_true: Self, if_false: Self) -> Self {
        if_true.with(each!(m.s, select_f64s, m.m, if_true.v, if_false.v))
    }

    /// The magnitude of `self` with the sign of `sign`.
    #[inline(always)]
    pub(crate) fn copysign(self, sign: Self) -> Self {
        let s = self.s;
        let sign_bit = s.splat_u64s(1 << 63);
        let magnitude_bits = s.not_u64s(sign_bit);
        let mut v = self.v;
        for (r, out) in v.iter_mut().enumerate() {
            let magnitude = s.and_u64s(s.transmute_u64s_f64s(self.v[r]), magnitude_bits);
            let signs = s.and_u64s(s.transmute_u64s_f64s(sign.v[r]), sign_bit);
            *out = s.transmute_f64s_u64s(s.or_u64s(magnitude, signs));
        }
        self.with(v)
    }

    /// Lanes whose bits, masked by `mask`, are nonzero.
    #[inline(always)]
    pub(crate) fn bits_set(self, mask: u64) -> M<S> {
        let s = self.s;
        let bits = s.splat_u64s(mask);
        let none = s.splat_u64s(0);
        let mut m = [s.equal_u64s(none, none); 2];
        for (r, out) in m.iter_mut().enumerate() {
            let masked = s.and_u64s(s.transmute_u64s_f64s(self.v[r]), bits);
            *out = s.not_m64s(s.equal_u64s(masked, none));
        }
        self.mask(m)
    }

    /// `2^(e - 1023)` for lanes holding the integer `e` in 1..=2046 as their low
    /// mantissa bits (of `e + 2^52`).
    #[inline(always)]
    pub(crate) fn exponent_from_low_bits(self) -> Self {
        let s = self.s;
        let mut v = self.v;
        for (r, out) in v.iter_mut().enumerate() {
            let exponent = s.and_u64s(s.transmute_u64s_f64s(self.v[r]), s.splat_u64s(0x7ff));
            *out = s.transmute_f64s_u64s(s.mul_u64s(exponent, s.splat_u64s(1 << 52)));
        }
        self.with(v)
    }
}

impl<S: Simd> M<S> {
    #[inline(always)]
    pub(crate) fn and(self, o: Self) -> Self {
        M {
            s: self.s,
            m: each!(self.s, and_m64s, self.m, o.m),
        }
    }

    #[inline(always)]
    pub(crate) fn or(self, o: Self) -> Self {
        M {
            s: self.s,
            m: each!(self.s, or_m64s, self.m, o.m),
        }
    }

    #[inline(always)]
    #[allow(clippy::should_implement_trait)]
    pub(crate) fn not(self) -> Self {
        M {
            s: self.s,
            m: each!(self.s, not_m64s, self.m),
        }
    }

    /// Whether any lane holds.
    #[inline(always)]
    pub(crate) fn any(self) -> bool {
        let either = self.s.or_m64s(self.m[0], self.m[1]);
        self.s.first_true_m64s(either) < S::F64_LANES
    }

    /// Whether lane `i` holds.
    #[inline(always)]
    pub(crate) fn lane(self, i: usize) -> bool {
        F::select(self, F::splat(self.s, 1.0), F::splat(self.s, 0.0)).lane(i) != 0.0
    }
}

macro_rules! binary {
    ($trait:ident, $method:ident, $op:ident) => {
        impl<S: Simd> $trait for F<S> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                self.with(each!(self.s, $op, self.v, o.v))
            }
        }
        impl<S: Simd> $trait<f64> for F<S> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: f64) -> Self {
                $trait::$method(self, self.k(o))
            }
        }
        impl<S: Simd> $trait<F<S>> for f64 {
            type Output = F<S>;
            #[inline(always)]
            fn $method(self, o: F<S>) -> F<S> {
                $trait::$method(o.k(self), o)
            }
        }
    };
}

binary!(Add, add, add_f64s);
binary!(Sub, sub, sub_f64s);
binary!(Mul, mul, mul_f64s);
binary!(Div, div, div_f64s);

impl<S: Simd> AddAssign for F<S> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<S: Simd> SubAssign for F<S> {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

impl<S: Simd> Neg for F<S> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.with(each!(self.s, neg_f64s, self.v))
    }
}
