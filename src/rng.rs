//! A small deterministic generator for the bundled example and the tests, identical on
//! every platform (Knuth's MMIX linear congruential generator, top 53 bits).

/// 64-bit LCG; `Lcg(seed)`.
#[derive(Debug, Clone)]
pub(crate) struct Lcg(pub(crate) u64);

impl Lcg {
    /// The next number, uniform in [0, 1).
    pub(crate) fn next_unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}
