//! Magic Formula tyre model: Pacejka MF 5.2 / PAC2002, pure slip, zero camber.
//!
//! The equations are those of Pacejka (2012), *Tire and Vehicle Dynamics*, 3rd ed.,
//! eqs. (4.E1)–(4.E47), evaluated at zero camber (`γ = 0`), nominal inflation pressure, no
//! turn slip, and with every λ scale factor equal to 1 except the nominal-load scale
//! `λFz0` and the friction scale `λμx = λμy` (see [`TyreScaling`]). They agree with the
//! MF 5.2 branch of MFeval (M. Furlan, MathWorks File Exchange 63618) in its `alpha_star`
//! mode. Camber coefficients are carried in the coefficient sets so that a `.tir` file maps
//! onto them one to one, but at `γ = 0` they drop out.
//!
//! # Sign convention of the outputs (ISO 8855 / TYDEX W axes)
//!
//! * `x` forward along the wheel heading, `y` to the left, `z` up.
//! * Slip ratio `κ = (Ω·Re − Vx)/|Vx|`: positive when driving, and a positive `κ` gives a
//!   positive (forward) longitudinal force.
//! * Slip angle `α = atan(V_sy/|V_cx|)`, with `V_sy` the lateral sliding velocity of the
//!   contact point. The lateral force opposes the sliding: for a small `α > 0` the force
//!   and the cornering stiffness are negative. The self-aligning torque about `+z` is
//!   positive for a small `α > 0`: it turns the wheel towards its velocity. (Measured sets
//!   add small offsets at zero slip, from ply steer, conicity and the residual torque, so
//!   at a quarter of its nominal load `Mz` of the car set turns positive only past
//!   `α ≈ 0.025`; its slope at zero slip always has the sign above.)
//! * As in (4.E3) the formula is evaluated in `α* = tan α` (= `V_sy/|V_cx|`), which keeps
//!   the curves meaningful up to `|α| = π/2`; `cos α` enters the trail and the residual
//!   torque as in (4.E33), (4.E36) and (4.E47).
//!
//! Both shipped coefficient sets are already in this convention (checked numerically in
//! the tests), so no normalisation is applied to them. A set with a *positive* cornering
//! stiffness at the nominal load (fitted in axes where a positive slip angle gives a
//! positive side force, as in Pacejka's "adapted SAE" system) is mirrored in slip angle
//! when the tyre is built, see [`MagicFormulaTyre::new`].
//!
//! # Limits
//!
//! * A normal load `Fz <= 0` (a lifted wheel) or NaN gives exactly zero outputs.
//! * Loads above [`MagicFormulaTyre::MAX_LOAD_RATIO`]` × λFz0·FNOMIN` are saturated there,
//!   as MF implementations with limit checks saturate at `FZMAX`: the load polynomials are
//!   fitted within the measured range and turn unphysical beyond it (the truck set's slip
//!   stiffness changes sign at about 2.5 × FNOMIN).
//! * Slip ratios are clamped to ±[`MagicFormulaTyre::MAX_SLIP_RATIO`] and slip angles to
//!   ±π/2; beyond the clamp the reported slope is 0. A NaN slip gives zero outputs.
//!   Every output is then finite for every finite input.

use std::f64::consts::{FRAC_2_PI, FRAC_PI_2};

use crate::sim::error::SimError;

/// Pure-slip longitudinal force coefficients (`[LONGITUDINAL_COEFFICIENTS]` of a `.tir`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct LongitudinalCoefficients {
    /// Shape factor `Cx` (> 0).
    pub pcx1: f64,
    /// Longitudinal friction `μx` at the nominal load (nonzero).
    pub pdx1: f64,
    /// Variation of `μx` with load.
    pub pdx2: f64,
    /// Variation of `μx` with camber squared (unused at zero camber).
    pub pdx3: f64,
    /// Curvature `Ex` at the nominal load.
    pub pex1: f64,
    /// Variation of `Ex` with load.
    pub pex2: f64,
    /// Variation of `Ex` with load squared.
    pub pex3: f64,
    /// Factor of `Ex` that differs between driving and braking.
    pub pex4: f64,
    /// Slip stiffness `Kx/Fz` at the nominal load (> 0).
    pub pkx1: f64,
    /// Variation of `Kx/Fz` with load.
    pub pkx2: f64,
    /// Exponent of the variation of `Kx/Fz` with load.
    pub pkx3: f64,
    /// Horizontal shift `SHx` at the nominal load.
    pub phx1: f64,
    /// Variation of `SHx` with load.
    pub phx2: f64,
    /// Vertical shift `SVx/Fz` at the nominal load.
    pub pvx1: f64,
    /// Variation of `SVx/Fz` with load.
    pub pvx2: f64,
}

/// Pure-slip lateral force coefficients (`[LATERAL_COEFFICIENTS]` of a `.tir`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct LateralCoefficients {
    /// Shape factor `Cy` (> 0).
    pub pcy1: f64,
    /// Lateral friction `μy` at the nominal load (nonzero; its sign is the set's own).
    pub pdy1: f64,
    /// Variation of `μy` with load.
    pub pdy2: f64,
    /// Variation of `μy` with camber squared (unused at zero camber).
    pub pdy3: f64,
    /// Curvature `Ey` at the nominal load.
    pub pey1: f64,
    /// Variation of `Ey` with load.
    pub pey2: f64,
    /// Factor of `Ey` that differs between positive and negative slip angles.
    pub pey3: f64,
    /// Variation of `Ey` with camber (unused at zero camber).
    pub pey4: f64,
    /// Maximum cornering stiffness `Kyα/Fz0` (nonzero; its sign fixes the convention).
    pub pky1: f64,
    /// Load, as a multiple of the nominal load, at which `Kyα` peaks (> 0).
    pub pky2: f64,
    /// Variation of `Kyα/Fz0` with camber (unused at zero camber).
    pub pky3: f64,
    /// Horizontal shift `SHy` at the nominal load.
    pub phy1: f64,
    /// Variation of `SHy` with load.
    pub phy2: f64,
    /// Variation of `SHy` with camber (unused at zero camber).
    pub phy3: f64,
    /// Vertical shift `SVy/Fz` at the nominal load.
    pub pvy1: f64,
    /// Variation of `SVy/Fz` with load.
    pub pvy2: f64,
    /// Variation of `SVy/Fz` with camber (unused at zero camber).
    pub pvy3: f64,
    /// Variation of `SVy/Fz` with camber and load (unused at zero camber).
    pub pvy4: f64,
}

/// Pure-slip self-aligning torque coefficients (`[ALIGNING_COEFFICIENTS]` of a `.tir`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct AligningCoefficients {
    /// Trail slope factor `Bt` at the nominal load.
    pub qbz1: f64,
    /// Variation of `Bt` with load.
    pub qbz2: f64,
    /// Variation of `Bt` with load squared.
    pub qbz3: f64,
    /// Variation of `Bt` with camber (unused at zero camber).
    pub qbz4: f64,
    /// Variation of `Bt` with absolute camber (unused at zero camber).
    pub qbz5: f64,
    /// Slope factor `Br` of the residual torque.
    pub qbz9: f64,
    /// Slope factor `Br` of the residual torque, proportional to `By·Cy`.
    pub qbz10: f64,
    /// Trail shape factor `Ct` (> 0).
    pub qcz1: f64,
    /// Peak trail `Dt·Fz0/(Fz·R0)` at the nominal load (> 0).
    pub qdz1: f64,
    /// Variation of the peak trail with load.
    pub qdz2: f64,
    /// Variation of the peak trail with camber (unused at zero camber).
    pub qdz3: f64,
    /// Variation of the peak trail with camber squared (unused at zero camber).
    pub qdz4: f64,
    /// Peak residual torque `Dr/(Fz·R0)` at the nominal load.
    pub qdz6: f64,
    /// Variation of the peak residual torque with load.
    pub qdz7: f64,
    /// Variation of the peak residual torque with camber (unused at zero camber).
    pub qdz8: f64,
    /// Variation of the peak residual torque with camber and load (unused at zero camber).
    pub qdz9: f64,
    /// Trail curvature `Et` at the nominal load.
    pub qez1: f64,
    /// Variation of `Et` with load.
    pub qez2: f64,
    /// Variation of `Et` with load squared.
    pub qez3: f64,
    /// Variation of `Et` with the sign of the trail slip angle.
    pub qez4: f64,
    /// Variation of `Et` with camber and the sign of the slip angle (unused at zero camber).
    pub qez5: f64,
    /// Trail horizontal shift `SHt` at the nominal load.
    pub qhz1: f64,
    /// Variation of `SHt` with load.
    pub qhz2: f64,
    /// Variation of `SHt` with camber (unused at zero camber).
    pub qhz3: f64,
    /// Variation of `SHt` with camber and load (unused at zero camber).
    pub qhz4: f64,
}

/// A complete MF 5.2 pure-slip coefficient set of one tyre.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MagicFormulaCoefficients {
    /// Human-readable name, e.g. the tyre size.
    pub name: String,
    /// Nominal (rated) load `FNOMIN` (N).
    pub nominal_load_n: f64,
    /// Unloaded radius `R0` (m).
    pub unloaded_radius_m: f64,
    /// Longitudinal force coefficients.
    pub longitudinal: LongitudinalCoefficients,
    /// Lateral force coefficients.
    pub lateral: LateralCoefficients,
    /// Self-aligning torque coefficients.
    pub aligning: AligningCoefficients,
}

impl MagicFormulaCoefficients {
    /// Passenger car tyre 205/60R15 91V at 2.2 bar, ISO signs.
    ///
    /// Source: H. B. Pacejka, *Tyre and Vehicle Dynamics*, 2nd ed. (2006), Appendix 3,
    /// Table A3.1, as transcribed identically in
    /// `fgfdf145/MiniEngine:tests/fixtures/tyres/pacejka2006_205_60R15.tir` and
    /// `KMoula30/outlap:data/tires/pacejka_2006_205_60r15/car.tyr.yaml`. The table does not
    /// list `pdx3`, `phy3` and `qbz4`; they are 0 as in both transcriptions. The table's
    /// `pky4 = 2` is the value MF 5.2 hard-codes, so the set is an MF 5.2 set at zero camber.
    pub fn car_205_60_r15() -> Self {
        MagicFormulaCoefficients {
            name: "205/60R15 91V, 2.2 bar (Pacejka 2006, Table A3.1)".to_string(),
            nominal_load_n: 4000.0,
            unloaded_radius_m: 0.313,
            longitudinal: LongitudinalCoefficients {
                pcx1: 1.685,
                pdx1: 1.210,
                pdx2: -0.037,
                pdx3: 0.0,
                pex1: 0.344,
                pex2: 0.095,
                pex3: -0.020,
                pex4: 0.0,
                pkx1: 21.51,
                pkx2: -0.163,
                pkx3: 0.245,
                phx1: -0.002,
                phx2: 0.002,
                pvx1: 0.0,
                pvx2: 0.0,
            },
            lateral: LateralCoefficients {
                pcy1: 1.193,
                pdy1: -0.990,
                pdy2: 0.145,
                pdy3: -11.23,
                pey1: -1.003,
                pey2: -0.537,
                pey3: -0.083,
                pey4: -4.787,
                pky1: -14.95,
                pky2: 2.130,
                pky3: -0.028,
                phy1: 0.003,
                phy2: -0.001,
                phy3: 0.0,
                pvy1: 0.045,
                pvy2: -0.024,
                pvy3: -0.532,
                pvy4: 0.039,
            },
            aligning: AligningCoefficients {
                qbz1: 8.964,
                qbz2: -1.106,
                qbz3: -0.842,
                qbz4: 0.0,
                qbz5: -0.227,
                qbz9: 18.47,
                qbz10: 0.0,
                qcz1: 1.180,
                qdz1: 0.100,
                qdz2: -0.001,
                qdz3: 0.007,
                qdz4: 13.05,
                qdz6: -0.008,
                qdz7: 0.000,
                qdz8: -0.296,
                qdz9: -0.009,
                qez1: -1.609,
                qez2: -0.359,
                qez3: 0.0,
                qez4: 0.174,
                qez5: -0.896,
                qhz1: 0.007,
                qhz2: -0.002,
                qhz3: 0.147,
                qhz4: 0.004,
            },
        }
    }

    /// Truck/bus tyre 315/80R22.5 at 8 bar, PAC2002 ("ADAMS/Car example for a typical truck
    /// tire (Pacejka Book)").
    ///
    /// Source: `projectchrono/chrono:data/vehicle/citybus/tire/CityBus_Pac02Tire.tir`
    /// (commit 420fac53), sections `[VERTICAL]`, `[DIMENSION]`,
    /// `[LONGITUDINAL_COEFFICIENTS]`, `[LATERAL_COEFFICIENTS]` and
    /// `[ALIGNING_COEFFICIENTS]`. Its `FZMAX = 78750 N = 2.25 × FNOMIN` is where
    /// [`MagicFormulaTyre::MAX_LOAD_RATIO`] comes from.
    pub fn truck_315_80_r22_5() -> Self {
        MagicFormulaCoefficients {
            name: "315/80R22.5, 8 bar (PAC2002, Chrono CityBus)".to_string(),
            nominal_load_n: 35000.0,
            unloaded_radius_m: 0.548,
            longitudinal: LongitudinalCoefficients {
                pcx1: 1.7204,
                pdx1: 0.77751,
                pdx2: -0.24431,
                pdx3: -0.00015908,
                pex1: 0.46659,
                pex2: 0.393,
                pex3: 0.076024,
                pex4: 2.6509e-6,
                pkx1: 14.848,
                pkx2: -9.8161,
                pkx3: 0.15818,
                phx1: -0.00088873,
                phx2: -0.00067818,
                pvx1: -5.5714e-7,
                pvx2: 6.2972e-6,
            },
            lateral: LateralCoefficients {
                pcy1: 1.5874,
                pdy1: 0.73957,
                pdy2: -0.075004,
                pdy3: -8.0362,
                pey1: 0.37562,
                pey2: -0.069325,
                pey3: 0.29168,
                pey4: 11.559,
                pky1: -10.289,
                pky2: 3.3343,
                pky3: -0.25732,
                phy1: 0.0056509,
                phy2: -0.0020257,
                phy3: -0.038716,
                pvy1: 0.015216,
                pvy2: -0.010365,
                pvy3: -0.31373,
                pvy4: -0.055766,
            },
            aligning: AligningCoefficients {
                qbz1: 5.8978,
                qbz2: -0.1535,
                qbz3: -2.0052,
                qbz4: 0.62731,
                qbz5: -0.92709,
                qbz9: 10.637,
                qbz10: 0.0,
                qcz1: 1.4982,
                qdz1: 0.085549,
                qdz2: -0.025298,
                qdz3: 0.21486,
                qdz4: -3.9098,
                qdz6: -0.0013373,
                qdz7: 0.0013869,
                qdz8: -0.053513,
                qdz9: 0.025817,
                qez1: -0.0084519,
                qez2: 0.0097389,
                qez3: 0.0,
                qez4: 4.3583,
                qez5: -645.04,
                qhz1: 0.0085657,
                qhz2: -0.0042922,
                qhz3: 0.14763,
                qhz4: -0.29999,
            },
        }
    }
}

/// The two λ scale factors the model exposes; all others are 1.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct TyreScaling {
    /// `λFz0`: scales the nominal load `FNOMIN` (> 0).
    pub nominal_load_scale: f64,
    /// `λμx = λμy`: scales the peak friction, e.g. 0.5 for a wet deck (> 0).
    pub friction_scale: f64,
}

impl Default for TyreScaling {
    fn default() -> Self {
        TyreScaling {
            nominal_load_scale: 1.0,
            friction_scale: 1.0,
        }
    }
}

/// A force and its slope with respect to the slip ratio.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlipForce {
    /// Longitudinal force (N), positive forward.
    pub force_n: f64,
    /// `d(force)/d(slip ratio)` (N).
    pub stiffness_n: f64,
}

/// Lateral force, its slope with respect to the slip angle, and the aligning torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateralForce {
    /// Lateral force (N), positive to the left.
    pub force_n: f64,
    /// `d(force)/d(slip angle)` (N/rad); negative near zero slip.
    pub stiffness_n_per_rad: f64,
    /// Self-aligning torque about `+z` (up) (N m).
    pub aligning_torque_n_m: f64,
    /// Pneumatic trail `t` of `Mz = −t·Fy + Mzr` (m): with the force's slope it gives the
    /// leading term of the torque's slope. 0 when the torque was not computed.
    pub pneumatic_trail_m: f64,
}

impl LateralForce {
    /// No contact: no force, no torque.
    pub const ZERO: LateralForce = LateralForce {
        force_n: 0.0,
        stiffness_n_per_rad: 0.0,
        aligning_torque_n_m: 0.0,
        pneumatic_trail_m: 0.0,
    };
}

/// `tan α` beyond ± this is clamped (α within 1e-6 rad of ±π/2), which keeps `B·tan α`
/// finite.
pub(super) const MAX_TAN_SLIP: f64 = 1.0e6;

/// The factors of one Magic Formula curve
/// `y(x) = D·sin(C·atan(B·x' − E·(B·x' − atan(B·x')))) + SV`, `x' = x + SH`.
///
/// For the longitudinal curve `x` is the slip ratio; for the lateral one it is
/// `tan α` (4.E3), and the factors are those of the normalised (ISO) curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagicFactors {
    /// Stiffness factor `B`.
    pub b: f64,
    /// Shape factor `C`.
    pub c: f64,
    /// Peak factor `D` (N).
    pub d: f64,
    /// Curvature factor `E` used where `x' >= 0`.
    pub e_at_positive_slip: f64,
    /// Curvature factor `E` used where `x' < 0`.
    pub e_at_negative_slip: f64,
    /// Horizontal shift `SH`, in the unit of `x`.
    pub shift_horizontal: f64,
    /// Vertical shift `SV` (N).
    pub shift_vertical: f64,
}

impl MagicFactors {
    const ZERO: MagicFactors = MagicFactors {
        b: 0.0,
        c: 0.0,
        d: 0.0,
        e_at_positive_slip: 0.0,
        e_at_negative_slip: 0.0,
        shift_horizontal: 0.0,
        shift_vertical: 0.0,
    };

    /// Value and slope `dy/dx` at `x`, sharing the two `atan` evaluations.
    #[inline]
    fn eval(&self, x: f64) -> (f64, f64) {
        let xs = x + self.shift_horizontal;
        // sgn(0) = +1 as in MFeval, so E is defined at the switch; y is C¹ there anyway
        // because the E term only enters at third order in B·x'.
        let e = if xs >= 0.0 {
            self.e_at_positive_slip
        } else {
            self.e_at_negative_slip
        };
        let bx = self.b * xs;
        let u = bx - e * (bx - bx.atan());
        let (sin_phi, cos_phi) = (self.c * u.atan()).sin_cos();
        let du_dx = self.b * (1.0 - e + e / (1.0 + bx * bx));
        let slope = self.d * self.c * cos_phi * du_dx / (1.0 + u * u);
        (self.d * sin_phi + self.shift_vertical, slope)
    }
}

/// `B = (K/Fz)/(C·μ)`, formed from load-normalised quantities so that it stays finite
/// as `Fz → 0`; a vanishing peak factor leaves only the vertical shift.
#[inline]
fn stiffness_factor(k_per_fz: f64, c: f64, mu: f64) -> f64 {
    let c_mu = c * mu;
    if c_mu.abs() > 1e-9 {
        k_per_fz / c_mu
    } else {
        0.0
    }
}

/// A validated tyre, ready for the hot loop.
#[derive(Debug, Clone)]
pub struct MagicFormulaTyre {
    /// The set as given, for reporting.
    pub(super) original: MagicFormulaCoefficients,
    /// The set in the ISO convention of the outputs (mirrored in α if needed).
    pub(super) c: MagicFormulaCoefficients,
    pub(super) scaling: TyreScaling,
    /// Whether the lateral coefficients were mirrored in slip angle.
    pub(super) mirrored_lateral: bool,
    /// `Fz0' = λFz0·FNOMIN`.
    pub(super) fz0: f64,
    pub(super) inv_fz0: f64,
    /// Load above which the outputs are saturated.
    pub(super) fz_max: f64,
    pub(super) lambda_mu: f64,
    pub(super) inv_lambda_mu: f64,
    /// `R0/Fz0'` of the trail (4.E42).
    pub(super) r0_over_fz0: f64,
    /// `2·pKy1/pKy2` of `Kyα/Fz`.
    pub(super) ky_gain: f64,
    /// `1/(pKy2·Fz0')` of `Kyα`.
    pub(super) inv_ky_load: f64,
}

/// Load-dependent quantities shared by one evaluation.
#[derive(Debug, Clone, Copy)]
struct LoadPoint {
    fz: f64,
    dfz: f64,
}

impl MagicFormulaTyre {
    /// Loads above this multiple of `λFz0·FNOMIN` are treated as this load (the truck set's
    /// `FZMAX/FNOMIN`).
    pub const MAX_LOAD_RATIO: f64 = 2.25;

    /// Slip ratios beyond ± this are clamped, which only keeps `B·κ` from overflowing: the
    /// force there is within 1e-6 (relative) of its limit.
    pub const MAX_SLIP_RATIO: f64 = 1.0e6;

    /// Validates the set and the scaling and precomputes what does not depend on the load.
    ///
    /// Every coefficient must be finite; `FNOMIN`, `R0`, both scale factors, `pcx1`, `pcy1`,
    /// `qcz1`, `pkx1`, `pky2` and `qdz1` must be > 0, and `pdx1`, `pdy1`, `pky1` nonzero.
    ///
    /// Sign normalisation: if the cornering stiffness at the nominal load is positive
    /// (`pky1 > 0`), the set was fitted with "positive slip angle → positive side force"
    /// and is mirrored in slip angle, `Fy(α) = Fy_set(−α)` and `Mz(α) = Mz_set(−α)`. That
    /// mirror is exact and done once, here, by negating `pky1`, `phy1`, `phy2`, `pey3`,
    /// `qhz1`, `qhz2`, `qez4` and `qbz9`. Both shipped sets have `pky1 < 0` and are used
    /// as they are.
    pub fn new(
        coefficients: MagicFormulaCoefficients,
        scaling: TyreScaling,
    ) -> Result<Self, SimError> {
        validate(&coefficients, &scaling)?;
        let mut c = coefficients.clone();
        let mirrored_lateral = c.lateral.pky1 > 0.0;
        if mirrored_lateral {
            let (l, a) = (&mut c.lateral, &mut c.aligning);
            for v in [
                &mut l.pky1,
                &mut l.phy1,
                &mut l.phy2,
                &mut l.pey3,
                &mut a.qhz1,
                &mut a.qhz2,
                &mut a.qez4,
                &mut a.qbz9,
            ] {
                *v = -*v;
            }
        }
        let fz0 = scaling.nominal_load_scale * c.nominal_load_n;
        Ok(MagicFormulaTyre {
            fz0,
            inv_fz0: 1.0 / fz0,
            fz_max: Self::MAX_LOAD_RATIO * fz0,
            lambda_mu: scaling.friction_scale,
            inv_lambda_mu: 1.0 / scaling.friction_scale,
            r0_over_fz0: c.unloaded_radius_m / fz0,
            ky_gain: 2.0 * c.lateral.pky1 / c.lateral.pky2,
            inv_ky_load: 1.0 / (c.lateral.pky2 * fz0),
            original: coefficients,
            c,
            scaling,
            mirrored_lateral,
        })
    }

    /// The coefficient set as it was given (before any sign normalisation).
    pub fn coefficients(&self) -> &MagicFormulaCoefficients {
        &self.original
    }

    /// The scale factors.
    pub fn scaling(&self) -> &TyreScaling {
        &self.scaling
    }

    /// Whether [`MagicFormulaTyre::new`] mirrored the lateral coefficients in slip angle to
    /// bring them into the ISO convention of the outputs.
    pub fn is_lateral_mirrored(&self) -> bool {
        self.mirrored_lateral
    }

    /// `None` for a lifted wheel; otherwise the load, saturated at the top of the range.
    #[inline]
    fn load(&self, fz_n: f64) -> Option<LoadPoint> {
        if fz_n.is_nan() || fz_n <= 0.0 {
            return None;
        }
        let fz = fz_n.min(self.fz_max);
        Some(LoadPoint {
            fz,
            dfz: (fz - self.fz0) * self.inv_fz0,
        })
    }

    /// (4.E9)–(4.E18).
    #[inline]
    fn longitudinal_curve(&self, p: LoadPoint) -> MagicFactors {
        let k = &self.c.longitudinal;
        let dfz = p.dfz;
        let mu = (k.pdx1 + k.pdx2 * dfz) * self.lambda_mu;
        let kx_per_fz = (k.pkx1 + k.pkx2 * dfz) * (k.pkx3 * dfz).exp();
        let e0 = k.pex1 + (k.pex2 + k.pex3 * dfz) * dfz;
        MagicFactors {
            b: stiffness_factor(kx_per_fz, k.pcx1, mu),
            c: k.pcx1,
            d: mu * p.fz,
            e_at_positive_slip: (e0 * (1.0 - k.pex4)).min(1.0),
            e_at_negative_slip: (e0 * (1.0 + k.pex4)).min(1.0),
            shift_horizontal: k.phx1 + k.phx2 * dfz,
            shift_vertical: p.fz * (k.pvx1 + k.pvx2 * dfz) * self.lambda_mu,
        }
    }

    /// (4.E19)–(4.E29) at zero camber; also returns `Kyα/Fz`.
    #[inline]
    fn lateral_curve(&self, p: LoadPoint) -> (MagicFactors, f64) {
        let k = &self.c.lateral;
        let dfz = p.dfz;
        let mu = (k.pdy1 + k.pdy2 * dfz) * self.lambda_mu;
        // pKy1·Fz0'·sin(2·atan(z)) with z = Fz/(pKy2·Fz0'), using sin(2·atan z) = 2z/(1+z²):
        // no trigonometry, and divided by Fz it has a finite limit at Fz → 0.
        let z = p.fz * self.inv_ky_load;
        let ky_per_fz = self.ky_gain / (1.0 + z * z);
        let e0 = k.pey1 + k.pey2 * dfz;
        let factors = MagicFactors {
            b: stiffness_factor(ky_per_fz, k.pcy1, mu),
            c: k.pcy1,
            d: mu * p.fz,
            e_at_positive_slip: (e0 * (1.0 - k.pey3)).min(1.0),
            e_at_negative_slip: (e0 * (1.0 + k.pey3)).min(1.0),
            shift_horizontal: k.phy1 + k.phy2 * dfz,
            shift_vertical: p.fz * (k.pvy1 + k.pvy2 * dfz) * self.lambda_mu,
        };
        (factors, ky_per_fz)
    }

    /// Longitudinal force (N) and `d(force)/d(slip ratio)` (N) for the normal load
    /// `fz_n` (N) and the slip ratio `κ = (Ω·Re − Vx)/|Vx|` (positive = driving, giving a
    /// positive force). Zero for `fz_n <= 0` or a NaN input.
    pub fn longitudinal(&self, fz_n: f64, slip_ratio: f64) -> SlipForce {
        const ZERO: SlipForce = SlipForce {
            force_n: 0.0,
            stiffness_n: 0.0,
        };
        let Some(p) = self.load(fz_n) else {
            return ZERO;
        };
        if slip_ratio.is_nan() {
            return ZERO;
        }
        let kappa = slip_ratio.clamp(-Self::MAX_SLIP_RATIO, Self::MAX_SLIP_RATIO);
        let (force_n, slope) = self.longitudinal_curve(p).eval(kappa);
        SlipForce {
            force_n,
            stiffness_n: if kappa == slip_ratio { slope } else { 0.0 },
        }
    }

    /// Lateral force (N), its derivative with respect to the slip angle (N/rad) and the
    /// self-aligning torque (N m) for the normal load `fz_n` (N) and the slip angle
    /// `α = atan(V_sy/|V_cx|)` (rad). Zero for `fz_n <= 0` or a NaN input.
    pub fn lateral(&self, fz_n: f64, slip_angle_rad: f64) -> LateralForce {
        if slip_angle_rad.is_nan() {
            return LateralForce::ZERO;
        }
        let alpha = slip_angle_rad.clamp(-FRAC_PI_2, FRAC_PI_2);
        let (sin_a, cos_a) = alpha.sin_cos();
        // cos(FRAC_PI_2) is 6.1e-17, not 0, so tan α stays finite at the clamp.
        let mut out = self.lateral_tan(fz_n, sin_a / cos_a, true);
        out.stiffness_n_per_rad = if alpha == slip_angle_rad {
            out.stiffness_n_per_rad / (cos_a * cos_a)
        } else {
            0.0
        };
        out
    }

    /// The same as [`MagicFormulaTyre::lateral`] with the slip given as `tan α =
    /// V_sy/|V_cx|`, the form the vehicle model has at hand (it saves an arctangent and a
    /// sine-cosine per call); `stiffness_n_per_rad` is then `d(force)/d(tan α)`. The
    /// aligning torque is only computed when `with_aligning_torque` (0 otherwise).
    pub fn lateral_tan(
        &self,
        fz_n: f64,
        tan_alpha: f64,
        with_aligning_torque: bool,
    ) -> LateralForce {
        let Some(p) = self.load(fz_n) else {
            return LateralForce::ZERO;
        };
        if tan_alpha.is_nan() {
            return LateralForce::ZERO;
        }
        let tan_a = tan_alpha.clamp(-MAX_TAN_SLIP, MAX_TAN_SLIP);
        let (fy, ky_per_fz) = self.lateral_curve(p);
        let (force_n, slope_in_tan) = fy.eval(tan_a);
        let stiffness_n_per_rad = if tan_a == tan_alpha {
            slope_in_tan
        } else {
            0.0
        };
        if !with_aligning_torque {
            return LateralForce {
                force_n,
                stiffness_n_per_rad,
                aligning_torque_n_m: 0.0,
                pneumatic_trail_m: 0.0,
            };
        }
        let cos_a = 1.0 / (1.0 + tan_a * tan_a).sqrt();

        // Aligning torque, (4.E31)–(4.E47) at zero camber.
        let q = &self.c.aligning;
        let dfz = p.dfz;
        let dfz2 = dfz * dfz;
        let alpha_t = tan_a + q.qhz1 + q.qhz2 * dfz;
        let bt = (q.qbz1 + q.qbz2 * dfz + q.qbz3 * dfz2) * self.inv_lambda_mu;
        let ct = q.qcz1;
        let dt = p.fz * self.r0_over_fz0 * (q.qdz1 + q.qdz2 * dfz);
        let bt_at = bt * alpha_t;
        let et = ((q.qez1 + q.qez2 * dfz + q.qez3 * dfz2)
            * (1.0 + q.qez4 * FRAC_2_PI * (ct * bt_at).atan()))
        .min(1.0);
        let ut = bt_at - et * (bt_at - bt_at.atan());
        let trail = dt * (ct * ut.atan()).cos() * cos_a;
        // SHf = SHy + SVy/Kyα, with both SVy and Kyα divided by Fz.
        let shf = fy.shift_horizontal + fy.shift_vertical / p.fz / ky_per_fz;
        let alpha_r = tan_a + shf;
        let br = q.qbz9 * self.inv_lambda_mu + q.qbz10 * fy.b * fy.c;
        // (4.E47) carries cos α in Dr and (4.E36) cos'α again; both as in the book and MFeval.
        let dr = p.fz * self.c.unloaded_radius_m * (q.qdz6 + q.qdz7 * dfz) * self.lambda_mu * cos_a;
        let br_ar = br * alpha_r;
        // cos(atan x) = 1/√(1 + x²) saves a cosine and an arctangent.
        let mzr = dr * cos_a / (1.0 + br_ar * br_ar).sqrt();
        LateralForce {
            force_n,
            stiffness_n_per_rad,
            aligning_torque_n_m: -trail * force_n + mzr,
            pneumatic_trail_m: trail,
        }
    }

    /// The longitudinal Magic Formula factors at the normal load `fz_n` (all 0 for a
    /// lifted wheel).
    pub fn longitudinal_factors(&self, fz_n: f64) -> MagicFactors {
        self.load(fz_n)
            .map_or(MagicFactors::ZERO, |p| self.longitudinal_curve(p))
    }

    /// The lateral Magic Formula factors at the normal load `fz_n`, in `x = tan α` and in
    /// the normalised (ISO) convention (all 0 for a lifted wheel).
    pub fn lateral_factors(&self, fz_n: f64) -> MagicFactors {
        self.load(fz_n)
            .map_or(MagicFactors::ZERO, |p| self.lateral_curve(p).0)
    }

    /// The peak lateral force `|D_y|` (N) the tyre can carry under the normal load `fz_n`:
    /// `|μy(Fz)|·Fz`, with the friction falling off with load as the set says (0 for a
    /// lifted wheel). This is the friction resistance of the sliding criterion.
    #[inline]
    pub fn peak_lateral_force_n(&self, fz_n: f64) -> f64 {
        self.load(fz_n).map_or(0.0, |p| {
            let k = &self.c.lateral;
            ((k.pdy1 + k.pdy2 * p.dfz) * self.lambda_mu * p.fz).abs()
        })
    }

    /// The peak lateral friction coefficient `|μy| = |pDy1|·λμy` at the (scaled) nominal
    /// load, i.e. `|D|/Fz` of the lateral curve there. The vertical shift moves the actual
    /// peak of `|Fy|/Fz` on one side by `pvy1` (4.5 % for the car, 1.5 % for the truck).
    pub fn nominal_lateral_friction(&self) -> f64 {
        self.c.lateral.pdy1.abs() * self.lambda_mu
    }
}

fn validate(c: &MagicFormulaCoefficients, s: &TyreScaling) -> Result<(), SimError> {
    use crate::bounds as b;
    use crate::sim::error::positive;
    b::TYRE_NOMINAL_LOAD_N.check("tyre.nominal_load_n", c.nominal_load_n)?;
    b::TYRE_RADIUS_M.check("tyre.unloaded_radius_m", c.unloaded_radius_m)?;
    positive("tyre.scaling.nominal_load_scale", s.nominal_load_scale)?;
    positive("tyre.scaling.friction_scale", s.friction_scale)?;
    let x = &c.longitudinal;
    let y = &c.lateral;
    let z = &c.aligning;
    let all: [(&str, f64); 58] = [
        ("tyre.longitudinal.pcx1", x.pcx1),
        ("tyre.longitudinal.pdx1", x.pdx1),
        ("tyre.longitudinal.pdx2", x.pdx2),
        ("tyre.longitudinal.pdx3", x.pdx3),
        ("tyre.longitudinal.pex1", x.pex1),
        ("tyre.longitudinal.pex2", x.pex2),
        ("tyre.longitudinal.pex3", x.pex3),
        ("tyre.longitudinal.pex4", x.pex4),
        ("tyre.longitudinal.pkx1", x.pkx1),
        ("tyre.longitudinal.pkx2", x.pkx2),
        ("tyre.longitudinal.pkx3", x.pkx3),
        ("tyre.longitudinal.phx1", x.phx1),
        ("tyre.longitudinal.phx2", x.phx2),
        ("tyre.longitudinal.pvx1", x.pvx1),
        ("tyre.longitudinal.pvx2", x.pvx2),
        ("tyre.lateral.pcy1", y.pcy1),
        ("tyre.lateral.pdy1", y.pdy1),
        ("tyre.lateral.pdy2", y.pdy2),
        ("tyre.lateral.pdy3", y.pdy3),
        ("tyre.lateral.pey1", y.pey1),
        ("tyre.lateral.pey2", y.pey2),
        ("tyre.lateral.pey3", y.pey3),
        ("tyre.lateral.pey4", y.pey4),
        ("tyre.lateral.pky1", y.pky1),
        ("tyre.lateral.pky2", y.pky2),
        ("tyre.lateral.pky3", y.pky3),
        ("tyre.lateral.phy1", y.phy1),
        ("tyre.lateral.phy2", y.phy2),
        ("tyre.lateral.phy3", y.phy3),
        ("tyre.lateral.pvy1", y.pvy1),
        ("tyre.lateral.pvy2", y.pvy2),
        ("tyre.lateral.pvy3", y.pvy3),
        ("tyre.lateral.pvy4", y.pvy4),
        ("tyre.aligning.qbz1", z.qbz1),
        ("tyre.aligning.qbz2", z.qbz2),
        ("tyre.aligning.qbz3", z.qbz3),
        ("tyre.aligning.qbz4", z.qbz4),
        ("tyre.aligning.qbz5", z.qbz5),
        ("tyre.aligning.qbz9", z.qbz9),
        ("tyre.aligning.qbz10", z.qbz10),
        ("tyre.aligning.qcz1", z.qcz1),
        ("tyre.aligning.qdz1", z.qdz1),
        ("tyre.aligning.qdz2", z.qdz2),
        ("tyre.aligning.qdz3", z.qdz3),
        ("tyre.aligning.qdz4", z.qdz4),
        ("tyre.aligning.qdz6", z.qdz6),
        ("tyre.aligning.qdz7", z.qdz7),
        ("tyre.aligning.qdz8", z.qdz8),
        ("tyre.aligning.qdz9", z.qdz9),
        ("tyre.aligning.qez1", z.qez1),
        ("tyre.aligning.qez2", z.qez2),
        ("tyre.aligning.qez3", z.qez3),
        ("tyre.aligning.qez4", z.qez4),
        ("tyre.aligning.qez5", z.qez5),
        ("tyre.aligning.qhz1", z.qhz1),
        ("tyre.aligning.qhz2", z.qhz2),
        ("tyre.aligning.qhz3", z.qhz3),
        ("tyre.aligning.qhz4", z.qhz4),
    ];
    for (field, value) in all {
        b::TYRE_COEFFICIENT.check(field, value)?;
    }
    b::TYRE_EXPONENT.check("tyre.longitudinal.pkx3", x.pkx3)?;
    for (field, value) in [
        ("tyre.longitudinal.phx1", x.phx1),
        ("tyre.longitudinal.phx2", x.phx2),
        ("tyre.longitudinal.pvx1", x.pvx1),
        ("tyre.longitudinal.pvx2", x.pvx2),
        ("tyre.lateral.phy1", y.phy1),
        ("tyre.lateral.phy2", y.phy2),
        ("tyre.lateral.pvy1", y.pvy1),
        ("tyre.lateral.pvy2", y.pvy2),
        ("tyre.aligning.qhz1", z.qhz1),
        ("tyre.aligning.qhz2", z.qhz2),
    ] {
        b::TYRE_SHIFT_COEFFICIENT.check(field, value)?;
    }
    // C must be positive for the curve to rise from zero; a negative Kx/Fz or trail has no
    // sign convention that would make it physical, and pKy2 <= 0 makes Kyα singular.
    b::TYRE_POSITIVE_COEFFICIENT.check("tyre.longitudinal.pcx1", x.pcx1)?;
    b::TYRE_POSITIVE_COEFFICIENT.check("tyre.lateral.pcy1", y.pcy1)?;
    b::TYRE_POSITIVE_COEFFICIENT.check("tyre.aligning.qcz1", z.qcz1)?;
    b::TYRE_POSITIVE_COEFFICIENT.check("tyre.longitudinal.pkx1", x.pkx1)?;
    b::TYRE_POSITIVE_COEFFICIENT.check("tyre.lateral.pky2", y.pky2)?;
    b::TYRE_POSITIVE_COEFFICIENT.check("tyre.aligning.qdz1", z.qdz1)?;
    // The peak friction factors and the cornering stiffness factor carry the sign of
    // the set's convention; a magnitude below ice's friction (or a cornering stiffness
    // of a tenth of the load per radian) is no tyre.
    for (field, value, least) in [
        ("tyre.longitudinal.pdx1", x.pdx1, 0.05),
        ("tyre.lateral.pdy1", y.pdy1, 0.05),
        ("tyre.lateral.pky1", y.pky1, 0.1),
    ] {
        if value.abs() < least {
            return Err(SimError::invalid(
                field,
                value,
                format!("a magnitude of at least {least}"),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tyre(c: MagicFormulaCoefficients) -> MagicFormulaTyre {
        MagicFormulaTyre::new(c, TyreScaling::default()).expect("valid set")
    }

    fn sets() -> [MagicFormulaCoefficients; 2] {
        [
            MagicFormulaCoefficients::car_205_60_r15(),
            MagicFormulaCoefficients::truck_315_80_r22_5(),
        ]
    }

    /// The set with every horizontal and vertical shift removed.
    fn shift_free(mut c: MagicFormulaCoefficients) -> MagicFormulaCoefficients {
        let (x, y, z) = (&mut c.longitudinal, &mut c.lateral, &mut c.aligning);
        for v in [
            &mut x.phx1,
            &mut x.phx2,
            &mut x.pvx1,
            &mut x.pvx2,
            &mut y.phy1,
            &mut y.phy2,
            &mut y.phy3,
            &mut y.pvy1,
            &mut y.pvy2,
            &mut y.pvy3,
            &mut y.pvy4,
            &mut z.qhz1,
            &mut z.qhz2,
            &mut z.qhz3,
            &mut z.qhz4,
        ] {
            *v = 0.0;
        }
        c
    }

    /// Shift-free, without the sign-dependent curvature terms and without the residual
    /// torque (which is even in alpha at zero camber): every curve is odd.
    fn symmetric(c: MagicFormulaCoefficients) -> MagicFormulaCoefficients {
        let mut c = shift_free(c);
        c.longitudinal.pex4 = 0.0;
        c.lateral.pey3 = 0.0;
        c.aligning.qez4 = 0.0;
        c.aligning.qdz6 = 0.0;
        c.aligning.qdz7 = 0.0;
        c
    }

    /// Loads from a quarter to twice the nominal load.
    fn loads(c: &MagicFormulaCoefficients) -> [f64; 5] {
        [0.25, 0.5, 1.0, 1.5, 2.0].map(|r| r * c.nominal_load_n)
    }

    fn linspace(a: f64, b: f64, n: usize) -> impl Iterator<Item = f64> {
        (0..n).map(move |i| a + (b - a) * i as f64 / (n - 1) as f64)
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn peak_of_force_equals_d_without_shifts() {
        for c in sets() {
            let t = tyre(shift_free(c.clone()));
            for fz in loads(&c) {
                let dy = t.lateral_factors(fz).d.abs();
                let peak_y = linspace(-1.5, 1.5, 600_001)
                    .map(|a| t.lateral(fz, a).force_n.abs())
                    .fold(0.0, f64::max);
                assert!(
                    rel(peak_y, dy) < 1e-6,
                    "{} Fz={fz}: {peak_y} vs {dy}",
                    c.name
                );
                let dx = t.longitudinal_factors(fz).d.abs();
                let peak_x = linspace(-2.0, 2.0, 400_001)
                    .map(|k| t.longitudinal(fz, k).force_n.abs())
                    .fold(0.0, f64::max);
                assert!(
                    rel(peak_x, dx) < 1e-6,
                    "{} Fz={fz}: {peak_x} vs {dx}",
                    c.name
                );
            }
        }
    }

    #[test]
    fn slope_at_zero_slip_equals_bcd() {
        let h = 1e-7;
        for c in sets() {
            let t = tyre(shift_free(c.clone()));
            let fz0 = c.nominal_load_n;
            for fz in loads(&c) {
                // Slip stiffnesses written out independently from (4.E15) and (4.E25).
                let dfz = (fz - fz0) / fz0;
                let l = &c.longitudinal;
                let kx = fz * (l.pkx1 + l.pkx2 * dfz) * (l.pkx3 * dfz).exp();
                let ky = c.lateral.pky1 * fz0 * (2.0 * (fz / (c.lateral.pky2 * fz0)).atan()).sin();

                let f = t.longitudinal_factors(fz);
                let bcd = f.b * f.c * f.d;
                assert!(rel(bcd, kx) < 1e-12, "{}: BCD {bcd} vs Kx {kx}", c.name);
                let fd =
                    (t.longitudinal(fz, h).force_n - t.longitudinal(fz, -h).force_n) / (2.0 * h);
                assert!(rel(fd, bcd) < 1e-6, "{}: FD {fd} vs BCD {bcd}", c.name);
                assert!(rel(t.longitudinal(fz, 0.0).stiffness_n, bcd) < 1e-12);

                let f = t.lateral_factors(fz);
                let bcd = f.b * f.c * f.d;
                assert!(rel(bcd, ky) < 1e-12, "{}: BCD {bcd} vs Ky {ky}", c.name);
                let fd = (t.lateral(fz, h).force_n - t.lateral(fz, -h).force_n) / (2.0 * h);
                assert!(rel(fd, bcd) < 1e-6, "{}: FD {fd} vs BCD {bcd}", c.name);
                assert!(rel(t.lateral(fz, 0.0).stiffness_n_per_rad, bcd) < 1e-12);
            }
        }
    }

    #[test]
    fn curves_are_odd_without_shifts_and_sign_terms() {
        for c in sets() {
            let t = tyre(symmetric(c.clone()));
            for fz in loads(&c) {
                for x in linspace(1e-4, 1.5, 200) {
                    let (p, n) = (t.lateral(fz, x), t.lateral(fz, -x));
                    assert!((p.force_n + n.force_n).abs() <= 1e-12 * p.force_n.abs());
                    assert!(
                        (p.aligning_torque_n_m + n.aligning_torque_n_m).abs()
                            <= 1e-12 * p.aligning_torque_n_m.abs() + 1e-12
                    );
                    assert!(
                        (p.stiffness_n_per_rad - n.stiffness_n_per_rad).abs()
                            <= 1e-12 * p.stiffness_n_per_rad.abs() + 1e-9
                    );
                    let k = 2.0 * x;
                    let (p, n) = (t.longitudinal(fz, k), t.longitudinal(fz, -k));
                    assert!((p.force_n + n.force_n).abs() <= 1e-12 * p.force_n.abs());
                    assert!(
                        (p.stiffness_n - n.stiffness_n).abs() <= 1e-12 * p.stiffness_n.abs() + 1e-9
                    );
                }
            }
        }
    }

    #[test]
    fn analytic_slope_matches_central_difference() {
        // Near a force peak the slope passes through zero, so the relative tolerance gets an
        // absolute floor of 1e-8 of the slope at zero slip.
        let h = 1e-6;
        for c in sets() {
            let t = tyre(c.clone());
            for fz in loads(&c) {
                let kx0 = t.longitudinal(fz, 0.0).stiffness_n.abs();
                let slips = linspace(-3.0, 3.0, 601).chain(linspace(-0.02, 0.02, 401));
                for k in slips {
                    let fd = (t.longitudinal(fz, k + h).force_n
                        - t.longitudinal(fz, k - h).force_n)
                        / (2.0 * h);
                    let an = t.longitudinal(fz, k).stiffness_n;
                    assert!(
                        (an - fd).abs() <= 1e-5 * fd.abs() + 1e-8 * kx0,
                        "{} Fz={fz} kappa={k}: {an} vs {fd}",
                        c.name
                    );
                }
                let ky0 = t.lateral(fz, 0.0).stiffness_n_per_rad.abs();
                let slips = linspace(-1.5, 1.5, 601).chain(linspace(-0.02, 0.02, 401));
                for a in slips {
                    let fd =
                        (t.lateral(fz, a + h).force_n - t.lateral(fz, a - h).force_n) / (2.0 * h);
                    let an = t.lateral(fz, a).stiffness_n_per_rad;
                    assert!(
                        (an - fd).abs() <= 1e-5 * fd.abs() + 1e-8 * ky0,
                        "{} Fz={fz} alpha={a}: {an} vs {fd}",
                        c.name
                    );
                }
            }
        }
    }

    /// Independent oracle for the car set: teasit/magic-formula-tyre-library @ e9f0354
    /// (`magicformula.v61.eval`, MF 6.1, GNU Octave 10.3.0) fed Table A3.1, as stored in
    /// `KMoula30/outlap:crates/outlap-tire/tests/golden/pacejka_2006_205_60r15/fx0.csv`
    /// (commit 331f0b5f; `alpha = 0`) and `.../fy0_mz.csv` (commit 78fa27a4; `kappa = 0`);
    /// `gamma = 0`, `p = NOMPRES`, `Vx = 16.67 m/s`, where MF 6.1 and MF 5.2 coincide.
    /// Rows: (Fz (N), kappa, Fx (N)).
    const CAR_FX_TEASIT: [(f64, f64, f64); 32] = [
        (2000.0, -0.3, -2267.63603),
        (2000.0, -0.105, -2344.059272),
        (2000.0, -0.03, -1165.152922),
        (2000.0, 0.0, -114.5334541),
        (2000.0, 0.015, 453.4409046),
        (2000.0, 0.06, 1762.153016),
        (2000.0, 0.105, 2309.567936),
        (2000.0, 0.3, 2277.776872),
        (4000.0, -0.3, -4377.363199),
        (4000.0, -0.105, -4721.995984),
        (4000.0, -0.03, -2498.189732),
        (4000.0, 0.0, -172.0094611),
        (4000.0, 0.015, 1099.558161),
        (4000.0, 0.06, 3786.929186),
        (4000.0, 0.105, 4689.922694),
        (4000.0, 0.3, 4391.07609),
        (6000.0, -0.3, -6325.978269),
        (6000.0, -0.105, -7078.173091),
        (6000.0, -0.03, -4000.067746),
        (6000.0, 0.0, -145.3064785),
        (6000.0, 0.015, 1982.082384),
        (6000.0, 0.06, 6020.91493),
        (6000.0, 0.105, 7063.801774),
        (6000.0, 0.3, 6336.258084),
        (8000.0, -0.3, -8107.423799),
        (8000.0, -0.105, -9365.367716),
        (8000.0, -0.03, -5666.752293),
        (8000.0, 0.0, 0.0),
        (8000.0, 0.015, 3146.745791),
        (8000.0, 0.06, 8390.525617),
        (8000.0, 0.105, 9365.367716),
        (8000.0, 0.3, 8107.423799),
    ];

    /// As [`CAR_FX_TEASIT`]; rows: (Fz (N), alpha (rad), Fy (N), Mz (N m)).
    const CAR_FY_MZ_TEASIT: [(f64, f64, f64, f64); 40] = [
        (2000.0, -0.21, 2228.79166, -4.769527662),
        (2000.0, -0.105, 1968.613857, -18.95653733),
        (2000.0, -0.042, 1080.070841, -19.70522609),
        (2000.0, -0.0105, 299.9138219, -9.617182078),
        (2000.0, 0.0, 20.90991048, -5.335080564),
        (2000.0, 0.0105, -256.041834, -0.9853385911),
        (2000.0, 0.042, -1007.626856, 9.46346945),
        (2000.0, 0.084, -1639.609431, 11.66389292),
        (2000.0, 0.105, -1799.707597, 9.577599916),
        (2000.0, 0.21, -2006.056707, 0.01818198794),
        (4000.0, -0.21, 4120.387869, -15.5434908),
        (4000.0, -0.105, 3593.292118, -65.77413081),
        (4000.0, -0.042, 1899.24457, -63.09854265),
        (4000.0, -0.0105, 524.5801337, -26.20674561),
        (4000.0, 0.0, 42.00044636, -11.32558474),
        (4000.0, 0.0105, -438.816506, 3.635828161),
        (4000.0, 0.042, -1787.245403, 40.24745993),
        (4000.0, 0.084, -3016.577643, 48.95772197),
        (4000.0, 0.105, -3345.177799, 40.92966604),
        (4000.0, 0.21, -3770.833167, 2.325187217),
        (6000.0, -0.21, 5655.091819, -37.27482401),
        (6000.0, -0.105, 4749.054262, -136.1385596),
        (6000.0, -0.042, 2364.997038, -115.2729427),
        (6000.0, -0.0105, 648.0332702, -44.93622692),
        (6000.0, 0.0, 57.25230732, -17.69139527),
        (6000.0, 0.0105, -532.8562445, 9.774467519),
        (6000.0, 0.042, -2241.215318, 80.92682945),
        (6000.0, 0.084, -3987.048582, 108.8047104),
        (6000.0, 0.105, -4515.408195, 96.06880076),
        (6000.0, 0.21, -5280.427299, 12.60297369),
        (8000.0, -0.21, 6813.225779, -86.25290162),
        (8000.0, -0.105, 5406.518412, -230.3476499),
        (8000.0, -0.042, 2524.24312, -164.4503937),
        (8000.0, -0.0105, 675.0883886, -61.39839571),
        (8000.0, 0.0, 48.63826517, -23.04145482),
        (8000.0, 0.0105, -577.8821437, 15.79820023),
        (8000.0, 0.042, -2432.781924, 122.8104052),
        (8000.0, 0.084, -4536.327059, 190.0012446),
        (8000.0, 0.105, -5268.167383, 182.7326226),
        (8000.0, 0.21, -6517.303857, 47.90858653),
    ];

    #[test]
    fn car_set_reproduces_the_teasit_oracle() {
        let t = tyre(MagicFormulaCoefficients::car_205_60_r15());
        for (fz, kappa, fx) in CAR_FX_TEASIT {
            let got = t.longitudinal(fz, kappa).force_n;
            // Same equations: agreement to the 10 digits the CSV keeps (0.5 % would do).
            assert!(
                (got - fx).abs() <= 1e-7 * fx.abs() + 1e-6,
                "Fz={fz} kappa={kappa}: {got} vs {fx}"
            );
        }
        for (fz, alpha, fy, mz) in CAR_FY_MZ_TEASIT {
            // teasit's Fy0 takes alpha itself where (4.E3) takes tan(alpha): evaluating ours
            // at atan(alpha) feeds both formulas the same number.
            let got = t.lateral(fz, alpha.atan()).force_n;
            // At alpha = 0 teasit uses sign(0) = 0 in Ey and drops pEy3 where we use
            // sgn(alpha_y) = +1 like MFeval: 1.2e-4 apart.
            let tol = if alpha == 0.0 { 2e-4 } else { 1e-7 };
            assert!(
                (got - fy).abs() <= tol * fy.abs(),
                "Fz={fz} alpha={alpha}: {got} vs {fy}"
            );
            // teasit's Mz0 uses tan(alpha) like us, except that its -t·Fy0 term takes the
            // alpha-based Fy0: 0.23 % apart at most. The one point at a zero crossing
            // (0.018 N m) has no meaningful relative error and is skipped.
            if mz.abs() > 1.0 {
                let got = t.lateral(fz, alpha).aligning_torque_n_m;
                assert!(
                    rel(got, mz) < 5e-3,
                    "Fz={fz} alpha={alpha}: Mz {got} vs {mz}"
                );
            }
        }
    }

    /// Truck set: no golden data for this tyre was found, so these values come from a
    /// separate hand transcription of (4.E1)–(4.E47) in plain Python
    /// (`scripts/reference/tyre/mf52_ref.py` + `truck_reference.py`, Python 3.11
    /// `math`), the same script that reproduces [`CAR_FX_TEASIT`] to 3e-10 and
    /// [`CAR_FY_MZ_TEASIT`]'s Fy to 4e-10. Rows: (Fz (N), kappa, Fx (N)).
    const TRUCK_FX_REF: [(f64, f64, f64); 28] = [
        (17500.0, -0.5, -11373.911360053266),
        (17500.0, -0.1, -15585.819788326615),
        (17500.0, -0.02, -6231.040722380318),
        (17500.0, 0.01, 2984.638261186932),
        (17500.0, 0.05, 12211.230987089795),
        (17500.0, 0.15, 15567.620584080543),
        (17500.0, 0.5, 11381.658809776583),
        (35000.0, -0.5, -21374.1806027674),
        (35000.0, -0.1, -26508.07481337039),
        (35000.0, -0.02, -10318.68880362028),
        (35000.0, 0.01, 4687.965296423631),
        (35000.0, 0.05, 20079.780140997365),
        (35000.0, 0.15, 27188.638481060734),
        (35000.0, 0.5, 21396.42964907053),
        (52500.0, -0.5, -30749.59970751913),
        (52500.0, -0.1, -31977.083566298417),
        (52500.0, -0.02, -11498.72424312184),
        (52500.0, 0.01, 4918.398758390903),
        (52500.0, 0.05, 22696.48395052526),
        (52500.0, 0.15, 34095.32096123364),
        (52500.0, 0.5, 30780.622026558634),
        (70000.0, -0.5, -37251.88545266249),
        (70000.0, -0.1, -29422.988639129413),
        (70000.0, -0.02, -8708.99752469014),
        (70000.0, 0.01, 3468.294856243649),
        (70000.0, 0.05, 18060.672287286074),
        (70000.0, 0.15, 33809.20466827436),
        (70000.0, 0.5, 37256.62190111456),
    ];

    /// As [`TRUCK_FX_REF`]; rows: (Fz (N), alpha (rad), Fy (N), Mz (N m)).
    const TRUCK_FY_MZ_REF: [(f64, f64, f64, f64); 28] = [
        (17500.0, -0.3, 13756.98434654116, -22.0851685015772),
        (17500.0, -0.08, 7317.482212257254, -182.8886333861691),
        (17500.0, -0.02, 1760.3838829979313, -66.38512215728274),
        (17500.0, 0.005, -871.6488938122737, 3.859836911660569),
        (17500.0, 0.03, -3414.3176898556344, 68.56875396940627),
        (17500.0, 0.1, -8918.738548969124, 149.77483893431184),
        (17500.0, 0.3, -13209.281236514276, -11.936286668728435),
        (35000.0, -0.3, 26071.30776268186, 2.8362844557395475),
        (35000.0, -0.08, 13794.071748984241, -552.2475896540866),
        (35000.0, -0.02, 3364.4033875013442, -182.12054750494244),
        (35000.0, 0.005, -1573.5719113337846, 47.685111136990564),
        (35000.0, 0.03, -6364.050496944791, 257.43510701546285),
        (35000.0, 0.1, -16866.607765036268, 497.80153641359675),
        (35000.0, 0.3, -25281.951709903922, -72.60035267510779),
        (52500.0, -0.3, 36807.67739999206, -113.54077313614054),
        (52500.0, -0.08, 18945.04337504359, -972.9117833234449),
        (52500.0, -0.02, 4648.5576168688485, -295.08848098336483),
        (52500.0, 0.005, -2066.187810911651, 104.83951897597525),
        (52500.0, 0.03, -8616.7665120109, 477.5548996038974),
        (52500.0, 0.1, -23345.7024133044, 982.6614123845429),
        (52500.0, 0.3, -36145.16075723576, 32.44565151981569),
        (70000.0, -0.3, 45863.75116492557, -841.6741687893325),
        (70000.0, -0.08, 22587.78830671765, -1359.5822737287203),
        (70000.0, -0.02, 5520.043086931867, -361.16310474018),
        (70000.0, 0.005, -2397.602915309008, 160.00703145962584),
        (70000.0, 0.03, -10165.47806995622, 660.5701846860529),
        (70000.0, 0.1, -28180.632383632186, 1571.5123645392227),
        (70000.0, 0.3, -45696.150443118415, 786.9415040902239),
    ];

    #[test]
    fn truck_set_reproduces_the_python_transcription() {
        let t = tyre(MagicFormulaCoefficients::truck_315_80_r22_5());
        for (fz, kappa, fx) in TRUCK_FX_REF {
            let got = t.longitudinal(fz, kappa).force_n;
            assert!(rel(got, fx) < 1e-9, "Fz={fz} kappa={kappa}: {got} vs {fx}");
        }
        for (fz, alpha, fy, mz) in TRUCK_FY_MZ_REF {
            let got = t.lateral(fz, alpha);
            assert!(
                rel(got.force_n, fy) < 1e-9,
                "Fz={fz} alpha={alpha}: {} vs {fy}",
                got.force_n
            );
            assert!(
                (got.aligning_torque_n_m - mz).abs() < 1e-9 * mz.abs() + 1e-6,
                "Fz={fz} alpha={alpha}: Mz {} vs {mz}",
                got.aligning_torque_n_m
            );
        }
    }

    #[test]
    fn outputs_follow_the_physical_sign_convention() {
        // The published sets carry offsets at zero slip (ply steer, conicity, residual
        // torque): the car's Mz at alpha = 0.01 and Fz = 1000 N is still -1.5 N m. The
        // convention is therefore checked on the odd part of Mz, which is what turns the
        // wheel towards its velocity; the force itself has the opposing sign from 0.01 rad.
        for c in sets() {
            for t in [tyre(c.clone()), tyre(shift_free(c.clone()))] {
                assert!(!t.is_lateral_mirrored(), "{} is an ISO set", c.name);
                for fz in loads(&c) {
                    assert!(t.lateral(fz, 0.0).stiffness_n_per_rad < 0.0);
                    for alpha in [0.01, 0.02, 0.05] {
                        let (p, n) = (t.lateral(fz, alpha), t.lateral(fz, -alpha));
                        let at = format!("{} Fz={fz} alpha={alpha}", c.name);
                        assert!(p.force_n < 0.0 && n.force_n > 0.0, "{at}");
                        assert!(p.stiffness_n_per_rad < 0.0, "{at}");
                        assert!(p.aligning_torque_n_m > n.aligning_torque_n_m, "{at}");
                    }
                    assert!(t.longitudinal(fz, 0.0).stiffness_n > 0.0);
                    assert!(t.longitudinal(fz, 0.02).force_n > 0.0);
                    assert!(t.longitudinal(fz, -0.02).force_n < 0.0);
                }
            }
            // Without shifts and residual torque the signs hold down to the smallest slip.
            let t = tyre(symmetric(c.clone()));
            let l = t.lateral(c.nominal_load_n, 1e-6);
            assert!(l.force_n < 0.0 && l.aligning_torque_n_m > 0.0);
            // At the nominal load the full sets have the physical sign from 0.02 rad on.
            let l = tyre(c.clone()).lateral(c.nominal_load_n, 0.02);
            assert!(l.force_n < 0.0 && l.aligning_torque_n_m > 0.0, "{}", c.name);
        }
    }

    #[test]
    fn a_set_fitted_with_positive_cornering_stiffness_is_mirrored() {
        let iso = MagicFormulaCoefficients::car_205_60_r15();
        let mut flipped = iso.clone();
        // The same tyre described with "positive slip angle, positive force":
        // Fy_set(alpha) = Fy_iso(-alpha), Mz_set(alpha) = Mz_iso(-alpha).
        let (l, a) = (&mut flipped.lateral, &mut flipped.aligning);
        for v in [
            &mut l.pky1,
            &mut l.phy1,
            &mut l.phy2,
            &mut l.pey3,
            &mut a.qhz1,
            &mut a.qhz2,
            &mut a.qez4,
            &mut a.qbz9,
        ] {
            *v = -*v;
        }
        let (t_iso, t_flipped) = (tyre(iso), tyre(flipped.clone()));
        assert!(t_flipped.is_lateral_mirrored());
        assert_eq!(t_flipped.coefficients(), &flipped);
        for fz in [1000.0, 4000.0, 7000.0] {
            for alpha in linspace(-1.5, 1.5, 301) {
                let (p, q) = (t_iso.lateral(fz, alpha), t_flipped.lateral(fz, alpha));
                assert_eq!(p.force_n, q.force_n);
                assert_eq!(p.stiffness_n_per_rad, q.stiffness_n_per_rad);
                assert_eq!(p.aligning_torque_n_m, q.aligning_torque_n_m);
            }
            assert_eq!(t_iso.lateral_factors(fz), t_flipped.lateral_factors(fz));
        }
    }

    #[test]
    fn lifted_wheel_gives_exactly_zero() {
        for c in sets() {
            let t = tyre(c);
            for fz in [0.0, -0.0, -100.0, f64::NEG_INFINITY, f64::NAN] {
                for s in [0.0, 0.1, -0.3, 1e3, f64::NAN] {
                    let x = t.longitudinal(fz, s);
                    assert_eq!((x.force_n, x.stiffness_n), (0.0, 0.0));
                    let y = t.lateral(fz, s);
                    assert_eq!(
                        (y.force_n, y.stiffness_n_per_rad, y.aligning_torque_n_m),
                        (0.0, 0.0, 0.0)
                    );
                }
                assert_eq!(t.lateral_factors(fz), MagicFactors::ZERO);
                assert_eq!(t.longitudinal_factors(fz), MagicFactors::ZERO);
            }
            // A NaN slip on a loaded wheel is not allowed to poison the integrator either.
            let y = t.lateral(1000.0, f64::NAN);
            assert_eq!((y.force_n, y.aligning_torque_n_m), (0.0, 0.0));
            assert_eq!(t.longitudinal(1000.0, f64::NAN).force_n, 0.0);
        }
    }

    #[test]
    fn huge_slips_and_loads_stay_finite() {
        let slips = [
            0.0,
            1e-300,
            1.0,
            1e3,
            -1e3,
            1e6,
            1e12,
            -1e300,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            FRAC_PI_2,
            -FRAC_PI_2,
            FRAC_PI_2 - 1e-15,
            10.0,
        ];
        for c in sets() {
            let t = tyre(c.clone());
            let fz0 = c.nominal_load_n;
            for fz in [
                f64::MIN_POSITIVE,
                5e-324,
                1e-3,
                fz0,
                2.25 * fz0,
                1e300,
                f64::MAX,
                f64::INFINITY,
            ] {
                for s in slips {
                    let x = t.longitudinal(fz, s);
                    let y = t.lateral(fz, s);
                    for v in [
                        x.force_n,
                        x.stiffness_n,
                        y.force_n,
                        y.stiffness_n_per_rad,
                        y.aligning_torque_n_m,
                    ] {
                        assert!(v.is_finite(), "{} Fz={fz} slip={s}: {x:?} {y:?}", c.name);
                    }
                }
            }
            // Force saturates with slip rather than wandering off.
            let far = t.longitudinal(fz0, 1e3).force_n;
            assert!(far > 0.0 && far < t.longitudinal_factors(fz0).d);
            let edge = t.lateral(fz0, FRAC_PI_2);
            assert!(edge.force_n < 0.0 && edge.force_n.abs() <= t.lateral_factors(fz0).d.abs());
            // Overloads are evaluated at the top of the fitted range.
            let cap = MagicFormulaTyre::MAX_LOAD_RATIO * fz0;
            for s in [-0.3, 0.05, 0.2] {
                assert_eq!(t.lateral(3.0 * fz0, s).force_n, t.lateral(cap, s).force_n);
                assert_eq!(
                    t.longitudinal(1e300, s).force_n,
                    t.longitudinal(cap, s).force_n
                );
            }
        }
    }

    #[test]
    fn scale_factors_act_as_documented() {
        for c in sets() {
            let fz0 = c.nominal_load_n;
            let base = tyre(c.clone());
            let wet = MagicFormulaTyre::new(
                c.clone(),
                TyreScaling {
                    nominal_load_scale: 1.0,
                    friction_scale: 0.5,
                },
            )
            .unwrap();
            assert_eq!(base.nominal_lateral_friction(), c.lateral.pdy1.abs());
            assert!(rel(wet.nominal_lateral_friction(), 0.5 * c.lateral.pdy1.abs()) < 1e-15);
            for fz in loads(&c) {
                assert!(rel(wet.lateral_factors(fz).d, 0.5 * base.lateral_factors(fz).d) < 1e-14);
                assert!(
                    rel(
                        wet.longitudinal_factors(fz).d,
                        0.5 * base.longitudinal_factors(fz).d
                    ) < 1e-14
                );
                // Friction does not change the slip stiffness: B·C·D stays put.
                let (a, b) = (wet.lateral_factors(fz), base.lateral_factors(fz));
                assert!(rel(a.b * a.c * a.d, b.b * b.c * b.d) < 1e-14);
            }
            // λFz0 = 2 puts the nominal point at twice FNOMIN: there dfz = 0.
            let big = MagicFormulaTyre::new(
                c.clone(),
                TyreScaling {
                    nominal_load_scale: 2.0,
                    friction_scale: 1.0,
                },
            )
            .unwrap();
            let f = big.lateral_factors(2.0 * fz0);
            assert!(rel(f.d, c.lateral.pdy1 * 2.0 * fz0) < 1e-15);
            assert!(rel(f.shift_horizontal, c.lateral.phy1) < 1e-15);
        }
        assert_eq!(
            tyre(MagicFormulaCoefficients::car_205_60_r15()).nominal_lateral_friction(),
            0.99
        );
    }

    #[test]
    fn invalid_sets_name_the_field() {
        fn field_of(c: MagicFormulaCoefficients, s: TyreScaling) -> String {
            match MagicFormulaTyre::new(c, s) {
                Err(SimError::InvalidParameter { field, .. }) => field,
                other => panic!("expected InvalidParameter, got {other:?}"),
            }
        }
        let ok = MagicFormulaCoefficients::truck_315_80_r22_5;
        let d = TyreScaling::default;
        let mut c = ok();
        c.nominal_load_n = 0.0;
        assert_eq!(field_of(c, d()), "tyre.nominal_load_n");
        let mut c = ok();
        c.unloaded_radius_m = f64::NAN;
        assert_eq!(field_of(c, d()), "tyre.unloaded_radius_m");
        let mut c = ok();
        c.aligning.qez5 = f64::INFINITY;
        assert_eq!(field_of(c, d()), "tyre.aligning.qez5");
        let mut c = ok();
        c.lateral.pdy1 = 0.0;
        assert_eq!(field_of(c, d()), "tyre.lateral.pdy1");
        let mut c = ok();
        c.longitudinal.pkx1 = -1.0;
        assert_eq!(field_of(c, d()), "tyre.longitudinal.pkx1");
        let mut c = ok();
        c.lateral.pky2 = 0.0;
        assert_eq!(field_of(c, d()), "tyre.lateral.pky2");
        let s = TyreScaling {
            nominal_load_scale: 1.0,
            friction_scale: -0.1,
        };
        assert_eq!(field_of(ok(), s), "tyre.scaling.friction_scale");
        let s = TyreScaling {
            nominal_load_scale: 0.0,
            friction_scale: 1.0,
        };
        assert_eq!(field_of(ok(), s), "tyre.scaling.nominal_load_scale");
        let err = MagicFormulaTyre::new(
            {
                let mut c = ok();
                c.aligning.qcz1 = -1.0;
                c
            },
            d(),
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "tyre.aligning.qcz1 = -1 is invalid: a value in [0.001, 1000]"
        );
    }
}
