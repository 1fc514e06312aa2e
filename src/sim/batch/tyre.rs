//! The Magic Formula of [`crate::sim::tyre`] on lanes: the same expressions, with the
//! lifted-wheel and clamping branches turned into selects. Lanes of a lifted wheel are
//! evaluated at a safe load and their outputs replaced by exact zeros.

use std::f64::consts::FRAC_2_PI;

use pulp::Simd;

use super::lanes::{F, M};
use super::math::{atan, sin_cos};
use crate::sim::tyre::{MagicFormulaTyre, MAX_TAN_SLIP};

/// Value and slope of `y(x) = D sin(C atan(B x' - E (B x' - atan(B x')))) + SV`.
struct Curve<S: Simd> {
    b: F<S>,
    c: f64,
    d: F<S>,
    e_at_positive_slip: F<S>,
    e_at_negative_slip: F<S>,
    shift_horizontal: F<S>,
    shift_vertical: F<S>,
}

impl<S: Simd> Curve<S> {
    #[inline(always)]
    fn eval(&self, x: F<S>) -> (F<S>, F<S>) {
        let xs = x + self.shift_horizontal;
        let zero = x.k(0.0);
        let e = F::select(
            xs.ge(zero),
            self.e_at_positive_slip,
            self.e_at_negative_slip,
        );
        let bx = self.b * xs;
        let u = bx - e * (bx - atan(bx));
        let (sin_phi, cos_phi) = sin_cos(atan(u) * self.c);
        // B (1 - E + E / (1 + (Bx)^2)) / (1 + u^2) over one division.
        let one_bx2 = 1.0 + bx * bx;
        let du_dx_num = self.b * ((1.0 - e) * one_bx2 + e);
        let slope = self.d * self.c * cos_phi * du_dx_num / (one_bx2 * (1.0 + u * u));
        (self.d * sin_phi + self.shift_vertical, slope)
    }
}

/// `B = (K/Fz)/(C mu)`, 0 where `C mu` vanishes.
#[inline(always)]
fn stiffness_factor<S: Simd>(k_per_fz: F<S>, c: f64, mu: F<S>) -> F<S> {
    let c_mu = mu * c;
    let usable = c_mu.abs().gt(mu.k(1e-9));
    F::select(
        usable,
        k_per_fz / F::select(usable, c_mu, mu.k(1.0)),
        mu.k(0.0),
    )
}

/// A wheel's load on lanes: the contact mask, and the load and its normalised
/// increment where in contact (the nominal load elsewhere, a safe operand).
#[derive(Clone, Copy)]
pub(super) struct Load<S: Simd> {
    pub(super) contact: M<S>,
    fz: F<S>,
    dfz: F<S>,
}

/// Longitudinal force and `d(force)/d(slip ratio)`.
pub(super) struct Longitudinal<S: Simd> {
    pub(super) force_n: F<S>,
    pub(super) stiffness_n: F<S>,
}

/// Lateral force, `d(force)/d(tan alpha)`, aligning torque and pneumatic trail.
pub(super) struct Lateral<S: Simd> {
    pub(super) force_n: F<S>,
    pub(super) stiffness_n: F<S>,
    pub(super) aligning_torque_n_m: F<S>,
    pub(super) pneumatic_trail_m: F<S>,
}

/// [`MagicFormulaTyre`] on lanes.
pub(super) struct LaneTyre<'a> {
    pub(super) t: &'a MagicFormulaTyre,
}

impl LaneTyre<'_> {
    /// The wheel's load point; lanes at zero or negative (or NaN) load are out of contact.
    #[inline(always)]
    pub(super) fn load<S: Simd>(&self, fz_n: F<S>) -> Load<S> {
        let t = self.t;
        let contact = fz_n.gt(fz_n.k(0.0));
        let fz = F::select(contact, fz_n.min(fz_n.k(t.fz_max)), fz_n.k(t.fz0));
        Load {
            contact,
            fz,
            dfz: (fz - t.fz0) * t.inv_fz0,
        }
    }

    /// [`MagicFormulaTyre::longitudinal`].
    #[inline(always)]
    pub(super) fn longitudinal<S: Simd>(&self, p: Load<S>, slip_ratio: F<S>) -> Longitudinal<S> {
        let t = self.t;
        let k = &t.c.longitudinal;
        let dfz = p.dfz;
        let mu = (dfz * k.pdx2 + k.pdx1) * t.lambda_mu;
        let kx_per_fz = (dfz * k.pkx2 + k.pkx1) * super::math::exp(dfz * k.pkx3);
        let e0 = (dfz * k.pex3 + k.pex2) * dfz + k.pex1;
        let one = dfz.k(1.0);
        let curve = Curve {
            b: stiffness_factor(kx_per_fz, k.pcx1, mu),
            c: k.pcx1,
            d: mu * p.fz,
            e_at_positive_slip: (e0 * (1.0 - k.pex4)).min(one),
            e_at_negative_slip: (e0 * (1.0 + k.pex4)).min(one),
            shift_horizontal: dfz * k.phx2 + k.phx1,
            shift_vertical: p.fz * (dfz * k.pvx2 + k.pvx1) * t.lambda_mu,
        };
        let limit = MagicFormulaTyre::MAX_SLIP_RATIO;
        let valid = p.contact.and(slip_ratio.is_nan().not());
        let safe = F::select(valid, slip_ratio, dfz.k(0.0));
        let kappa = safe.clamp(dfz.k(-limit), dfz.k(limit));
        let (force, slope) = curve.eval(kappa);
        let zero = dfz.k(0.0);
        Longitudinal {
            force_n: F::select(valid, force, zero),
            stiffness_n: F::select(valid.and(kappa.eq(safe)), slope, zero),
        }
    }

    /// [`MagicFormulaTyre::lateral_tan`]; the torque only `WITH_TORQUE` (0 otherwise).
    #[inline(always)]
    pub(super) fn lateral_tan<S: Simd, const WITH_TORQUE: bool>(
        &self,
        p: Load<S>,
        tan_alpha: F<S>,
    ) -> Lateral<S> {
        let t = self.t;
        let k = &t.c.lateral;
        let dfz = p.dfz;
        let zero = dfz.k(0.0);
        let one = dfz.k(1.0);
        let mu = (dfz * k.pdy2 + k.pdy1) * t.lambda_mu;
        let z = p.fz * t.inv_ky_load;
        let ky_per_fz = t.ky_gain / (1.0 + z * z);
        let e0 = dfz * k.pey2 + k.pey1;
        let curve = Curve {
            b: stiffness_factor(ky_per_fz, k.pcy1, mu),
            c: k.pcy1,
            d: mu * p.fz,
            e_at_positive_slip: (e0 * (1.0 - k.pey3)).min(one),
            e_at_negative_slip: (e0 * (1.0 + k.pey3)).min(one),
            shift_horizontal: dfz * k.phy2 + k.phy1,
            shift_vertical: p.fz * (dfz * k.pvy2 + k.pvy1) * t.lambda_mu,
        };
        let valid = p.contact.and(tan_alpha.is_nan().not());
        let safe = F::select(valid, tan_alpha, zero);
        let tan_a = safe.clamp(dfz.k(-MAX_TAN_SLIP), dfz.k(MAX_TAN_SLIP));
        let (force, slope) = curve.eval(tan_a);
        let force_n = F::select(valid, force, zero);
        let stiffness_n = F::select(valid.and(tan_a.eq(safe)), slope, zero);
        if !WITH_TORQUE {
            return Lateral {
                force_n,
                stiffness_n,
                aligning_torque_n_m: zero,
                pneumatic_trail_m: zero,
            };
        }
        let cos_a = 1.0 / (1.0 + tan_a * tan_a).sqrt();
        let q = &t.c.aligning;
        let dfz2 = dfz * dfz;
        let alpha_t = tan_a + (dfz * q.qhz2 + q.qhz1);
        let bt = (dfz2 * q.qbz3 + (dfz * q.qbz2 + q.qbz1)) * t.inv_lambda_mu;
        let ct = q.qcz1;
        let dt = p.fz * t.r0_over_fz0 * (dfz * q.qdz2 + q.qdz1);
        let bt_at = bt * alpha_t;
        let et = ((dfz2 * q.qez3 + (dfz * q.qez2 + q.qez1))
            * (1.0 + atan(bt_at * ct) * (q.qez4 * FRAC_2_PI)))
            .min(one);
        let ut = bt_at - et * (bt_at - atan(bt_at));
        let trail = dt * sin_cos(atan(ut) * ct).1 * cos_a;
        let shf = curve.shift_horizontal + curve.shift_vertical / (p.fz * ky_per_fz);
        let alpha_r = tan_a + shf;
        let br = q.qbz9 * t.inv_lambda_mu + curve.b * q.qbz10 * curve.c;
        let dr = p.fz * t.c.unloaded_radius_m * (dfz * q.qdz7 + q.qdz6) * t.lambda_mu * cos_a;
        let br_ar = br * alpha_r;
        let mzr = dr * cos_a / (1.0 + br_ar * br_ar).sqrt();
        Lateral {
            force_n,
            stiffness_n,
            aligning_torque_n_m: F::select(valid, -trail * force_n + mzr, zero),
            pneumatic_trail_m: F::select(valid, trail, zero),
        }
    }

    /// [`MagicFormulaTyre::peak_lateral_force_n`].
    #[inline(always)]
    pub(super) fn peak_lateral_force_n<S: Simd>(&self, p: Load<S>) -> F<S> {
        let t = self.t;
        let k = &t.c.lateral;
        let peak = ((p.dfz * k.pdy2 + k.pdy1) * t.lambda_mu * p.fz).abs();
        F::select(p.contact, peak, p.fz.k(0.0))
    }
}
