//! Vehicle parameters: the paper's Tables 1 and 2, the values it needs but does not
//! tabulate, and the validation of custom vehicles.
//!
//! Every field is in SI units (the tables use kN and mm; the presets convert).
//! `docs/model.md` gives the source of every preset value.

use serde::{Deserialize, Serialize};

use super::error::SimError;
use super::tyre::{MagicFormulaCoefficients, MagicFormulaTyre, TyreScaling};

/// Standard gravity [m/s^2], used for static loads and the gravity term of Eq. (1).
pub const GRAVITY_M_S2: f64 = 9.806_65;

/// The three vehicle types of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// Passenger car (Maruyama and Yamazaki's data, Table 1).
    Car,
    /// Bus.
    Bus,
    /// Truck.
    Truck,
}

impl Preset {
    /// All presets, in the order of the paper's tables.
    pub const ALL: [Preset; 3] = [Preset::Car, Preset::Bus, Preset::Truck];

    /// The lower-case name used in requests (`car`, `bus`, `truck`).
    pub fn name(self) -> &'static str {
        match self {
            Preset::Car => "car",
            Preset::Bus => "bus",
            Preset::Truck => "truck",
        }
    }

    /// Parses `car`, `bus` or `truck` (any case).
    pub fn from_name(name: &str) -> Option<Preset> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(name))
    }
}

/// The tyre of a vehicle: a Magic Formula coefficient set and its scaling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TyreSpec {
    /// Published Magic Formula (MF 5.2) coefficients.
    pub coefficients: MagicFormulaCoefficients,
    /// Ratio of the nominal load adopted for this vehicle to the set's own `FNOMIN`
    /// (lambda_Fz0): the paper adopts 6.15 kN for the car's R15 tyre.
    pub nominal_load_scale: f64,
}

/// Everything the model needs to know about one vehicle.
///
/// Fields carry their unit in the name; the comment on each gives the symbol of the
/// paper and the admissible range that [`VehicleParams::validate`] enforces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Human-readable name (`car`, `bus`, `truck` for presets).
    pub name: String,
    /// m_1: mass of each tyre (unsprung mass per wheel), > 0.
    pub tyre_mass_kg: f64,
    /// m_2: body (sprung) mass, > 0.
    pub body_mass_kg: f64,
    /// l_f: distance from the centre of gravity to the front axle, >= 0.
    pub cg_to_front_axle_m: f64,
    /// l_r: distance from the centre of gravity to the rear axle, >= 0; l_f + l_r > 0.
    pub cg_to_rear_axle_m: f64,
    /// h_0 (h in Eqs. 1-2): height of the centre of gravity, >= 0.
    pub cg_height_m: f64,
    /// d: distance between the right and left wheels (track width), > 0.
    pub track_width_m: f64,
    /// Overall vehicle width, > 0 (for the lane margin (lane width - width)/2).
    pub width_m: f64,
    /// K_phi: roll stiffness, > m g h_0 so that Eq. (1) has a stable solution.
    pub roll_stiffness_n_m_per_rad: f64,
    /// K_st: elastic constant of the steering system, > 0.
    pub steering_stiffness_n_m_per_rad: f64,
    /// k_1: spring constant between tyre and ground, > 0.
    pub tyre_stiffness_n_per_m: f64,
    /// k_2: suspension spring constant between tyre and body, > 0.
    pub suspension_stiffness_n_per_m: f64,
    /// c_1: tyre damping, >= 0.
    pub tyre_damping_n_s_per_m: f64,
    /// c_2: suspension damping, >= 0.
    pub suspension_damping_n_s_per_m: f64,
    /// K of Eq. (2): vertical stiffness of one wheel station for pitching, > 0.
    pub pitch_wheel_rate_n_per_m: f64,
    /// I_z of Eq. (3): yaw moment of inertia, > 0.
    pub yaw_inertia_kg_m2: f64,
    /// C_roll of Eq. (9) (Table 2), in [0, 1).
    pub rolling_resistance_coefficient: f64,
    /// Maximum steering angle (Table 2), in (0, pi/2).
    pub max_steering_angle_rad: f64,
    /// Tyre-road friction coefficient mu of Eq. (11), in (0, 2].
    pub friction_coefficient: f64,
    /// The tyre's Magic Formula model.
    pub tyre: TyreSpec,
}

/// Kilonewtons to newtons.
const KN: f64 = 1.0e3;
/// Millimetres to metres.
const MM: f64 = 1.0e-3;

impl VehicleParams {
    /// The preset of one of the paper's vehicle types.
    pub fn preset(preset: Preset) -> VehicleParams {
        // Table 1 and Table 2 of the paper, columns car / bus / truck.
        let (m1, m2, lf, lr, h0, d) = match preset {
            Preset::Car => (25.00, 1100.00, 1000.0, 1635.0, 350.0, 1505.0),
            Preset::Bus => (41.25, 19490.00, 3375.0, 2825.0, 863.0, 2065.0),
            Preset::Truck => (41.25, 24705.00, 4585.0, 2595.0, 1000.0, 2055.0),
        };
        let (k1, k2) = match preset {
            Preset::Car => (800.0 * KN, 70.0 * KN),
            Preset::Bus | Preset::Truck => (784.0 * KN, 68.6 * KN),
        };
        let (c_roll, max_steer_deg): (f64, f64) = match preset {
            Preset::Car => (0.013, 31.6),
            Preset::Bus => (0.010, 38.7),
            Preset::Truck => (0.010, 31.7),
        };
        let (lf, lr, h0, d) = (lf * MM, lr * MM, h0 * MM, d * MM);
        let total_mass = m2 + 4.0 * m1;

        // Table 1 gives K_phi = 117.6 kN m for all three vehicles. For the bus and the
        // truck that is below m g h_0 (166 and 244 kN m), so Eq. (1) would have them
        // capsize under their own weight; the value is evidently the car's copied across.
        // We keep the car's value and give the bus and truck the car's static stability
        // margin K_phi / (m g h_0), i.e. the same roll angle per unit lateral acceleration.
        let car_k_phi = 117.6 * KN;
        let car = Self::table_car_mass_height();
        let k_phi = match preset {
            Preset::Car => car_k_phi,
            Preset::Bus | Preset::Truck => {
                car_k_phi / (car.0 * GRAVITY_M_S2 * car.1) * (total_mass * GRAVITY_M_S2 * h0)
            }
        };

        let (coefficients, nominal_load_scale, width) = match preset {
            // The paper adopts a nominal load of 6.15 kN for its R15 tyre; the published
            // 205/60R15 set is fitted around FNOMIN = 4 kN, so lambda_Fz0 = 6.15 / 4.
            Preset::Car => {
                let c = MagicFormulaCoefficients::car_205_60_r15();
                let scale = 6150.0 / c.nominal_load_n;
                (c, scale, 1.695)
            }
            Preset::Bus | Preset::Truck => {
                (MagicFormulaCoefficients::truck_315_80_r22_5(), 1.0, 2.49)
            }
        };
        let tyre = TyreSpec {
            coefficients,
            nominal_load_scale,
        };
        // The friction coefficient of Eq. (11) is the tyre set's own peak friction on
        // the dry road it was measured on, so that sliding by Eq. (11) and saturation of
        // the Magic Formula happen at the same lateral force.
        let friction = MagicFormulaTyre::new(
            tyre.coefficients.clone(),
            TyreScaling {
                nominal_load_scale,
                friction_scale: 1.0,
            },
        )
        .map(|t| t.nominal_lateral_friction())
        .unwrap_or(0.8);

        VehicleParams {
            name: preset.name().to_owned(),
            tyre_mass_kg: m1,
            body_mass_kg: m2,
            cg_to_front_axle_m: lf,
            cg_to_rear_axle_m: lr,
            cg_height_m: h0,
            track_width_m: d,
            width_m: width,
            roll_stiffness_n_m_per_rad: k_phi,
            steering_stiffness_n_m_per_rad: 48.5 * KN,
            tyre_stiffness_n_per_m: k1,
            suspension_stiffness_n_per_m: k2,
            tyre_damping_n_s_per_m: 0.098 * KN,
            suspension_damping_n_s_per_m: 4.90 * KN,
            // A wheel station is the tyre and the suspension spring in series.
            pitch_wheel_rate_n_per_m: k1 * k2 / (k1 + k2),
            // Dynamic index k^2 / (l_f l_r) = 1, the usual value for road vehicles.
            yaw_inertia_kg_m2: total_mass * lf * lr,
            rolling_resistance_coefficient: c_roll,
            max_steering_angle_rad: max_steer_deg.to_radians(),
            friction_coefficient: friction,
            tyre,
        }
    }

    /// Total mass and CG height of the car of Table 1.
    fn table_car_mass_height() -> (f64, f64) {
        (1100.0 + 4.0 * 25.0, 0.350)
    }

    /// m of Eqs. (1)-(2), (10) and (12): body plus four tyres.
    pub fn total_mass_kg(&self) -> f64 {
        self.body_mass_kg + 4.0 * self.tyre_mass_kg
    }

    /// Wheelbase l_f + l_r.
    pub fn wheelbase_m(&self) -> f64 {
        self.cg_to_front_axle_m + self.cg_to_rear_axle_m
    }

    /// Checks every field against its range in [`crate::bounds`]; the error names the
    /// first bad one (`vehicle.<field>`).
    pub fn validate(&self) -> Result<(), SimError> {
        use crate::bounds as b;
        for (field, value, range) in [
            ("tyre_mass_kg", self.tyre_mass_kg, b::TYRE_MASS_KG),
            ("body_mass_kg", self.body_mass_kg, b::BODY_MASS_KG),
            (
                "cg_to_front_axle_m",
                self.cg_to_front_axle_m,
                b::CG_TO_AXLE_M,
            ),
            ("cg_to_rear_axle_m", self.cg_to_rear_axle_m, b::CG_TO_AXLE_M),
            ("cg_height_m", self.cg_height_m, b::CG_HEIGHT_M),
            ("track_width_m", self.track_width_m, b::VEHICLE_WIDTH_M),
            ("width_m", self.width_m, b::VEHICLE_WIDTH_M),
            (
                "roll_stiffness_n_m_per_rad",
                self.roll_stiffness_n_m_per_rad,
                b::ROLL_STIFFNESS_N_M_PER_RAD,
            ),
            (
                "steering_stiffness_n_m_per_rad",
                self.steering_stiffness_n_m_per_rad,
                b::STEERING_STIFFNESS_N_M_PER_RAD,
            ),
            (
                "tyre_stiffness_n_per_m",
                self.tyre_stiffness_n_per_m,
                b::TYRE_STIFFNESS_N_PER_M,
            ),
            (
                "suspension_stiffness_n_per_m",
                self.suspension_stiffness_n_per_m,
                b::SPRING_STIFFNESS_N_PER_M,
            ),
            (
                "tyre_damping_n_s_per_m",
                self.tyre_damping_n_s_per_m,
                b::DAMPING_N_S_PER_M,
            ),
            (
                "suspension_damping_n_s_per_m",
                self.suspension_damping_n_s_per_m,
                b::DAMPING_N_S_PER_M,
            ),
            (
                "pitch_wheel_rate_n_per_m",
                self.pitch_wheel_rate_n_per_m,
                b::SPRING_STIFFNESS_N_PER_M,
            ),
            (
                "yaw_inertia_kg_m2",
                self.yaw_inertia_kg_m2,
                b::YAW_INERTIA_KG_M2,
            ),
            (
                "rolling_resistance_coefficient",
                self.rolling_resistance_coefficient,
                b::ROLLING_RESISTANCE,
            ),
            (
                "max_steering_angle_rad",
                self.max_steering_angle_rad,
                b::MAX_STEERING_ANGLE_RAD,
            ),
            (
                "friction_coefficient",
                self.friction_coefficient,
                b::FRICTION_COEFFICIENT,
            ),
            (
                "tyre.nominal_load_scale",
                self.tyre.nominal_load_scale,
                b::NOMINAL_LOAD_SCALE,
            ),
        ] {
            range.check(&format!("vehicle.{field}"), value)?;
        }
        // A wheelbase of a few millimetres would make pitch (Eq. 2) and yaw (Eq. 3)
        // arbitrarily stiff: no road vehicle has less than half a metre.
        if self.wheelbase_m() < 0.5 {
            return Err(SimError::invalid(
                "vehicle.cg_to_rear_axle_m",
                self.cg_to_rear_axle_m,
                "l_f + l_r >= 0.5 m (the wheelbase)",
            ));
        }
        let k_phi = self.roll_stiffness_n_m_per_rad;
        let gravity_moment = self.total_mass_kg() * GRAVITY_M_S2 * self.cg_height_m;
        if !(k_phi.is_finite() && k_phi > gravity_moment) {
            return Err(SimError::invalid(
                "vehicle.roll_stiffness_n_m_per_rad",
                k_phi,
                format!(
                    "more than m g h_0 = {gravity_moment:.1} N m/rad, or Eq. (1) has no stable roll angle"
                ),
            ));
        }
        self.tyre_model()?;
        Ok(())
    }

    /// The Magic Formula tyre with this vehicle's nominal load and friction.
    ///
    /// The friction scale lambda_mu maps the set's own peak friction onto
    /// [`VehicleParams::friction_coefficient`].
    pub fn tyre_model(&self) -> Result<MagicFormulaTyre, SimError> {
        let unscaled = MagicFormulaTyre::new(
            self.tyre.coefficients.clone(),
            TyreScaling {
                nominal_load_scale: self.tyre.nominal_load_scale,
                friction_scale: 1.0,
            },
        )?;
        let friction_scale = self.friction_coefficient / unscaled.nominal_lateral_friction();
        MagicFormulaTyre::new(
            self.tyre.coefficients.clone(),
            TyreScaling {
                nominal_load_scale: self.tyre.nominal_load_scale,
                friction_scale,
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_carry_table_values() {
        let car = VehicleParams::preset(Preset::Car);
        assert_eq!(car.tyre_mass_kg, 25.0);
        assert_eq!(car.body_mass_kg, 1100.0);
        assert!((car.cg_to_rear_axle_m - 1.635).abs() < 1e-12);
        assert_eq!(car.roll_stiffness_n_m_per_rad, 117_600.0);
        assert_eq!(car.steering_stiffness_n_m_per_rad, 48_500.0);
        assert!((car.max_steering_angle_rad.to_degrees() - 31.6).abs() < 1e-9);
        let bus = VehicleParams::preset(Preset::Bus);
        assert_eq!(bus.body_mass_kg, 19_490.0);
        assert_eq!(bus.suspension_stiffness_n_per_m, 68_600.0);
        assert_eq!(bus.rolling_resistance_coefficient, 0.01);
        let truck = VehicleParams::preset(Preset::Truck);
        assert!((truck.cg_to_front_axle_m - 4.585).abs() < 1e-12);
        assert!((truck.max_steering_angle_rad.to_degrees() - 31.7).abs() < 1e-9);
        for p in Preset::ALL {
            VehicleParams::preset(p).validate().unwrap();
        }
    }

    #[test]
    fn bus_and_truck_share_the_cars_roll_stability_margin() {
        let margin = |v: &VehicleParams| {
            v.roll_stiffness_n_m_per_rad / (v.total_mass_kg() * GRAVITY_M_S2 * v.cg_height_m)
        };
        let car = margin(&VehicleParams::preset(Preset::Car));
        for p in [Preset::Bus, Preset::Truck] {
            assert!((margin(&VehicleParams::preset(p)) - car).abs() < 1e-9);
        }
    }

    #[test]
    fn validation_names_the_bad_field() {
        type Spoil = fn(&mut VehicleParams);
        let cases: [(&str, Spoil); 6] = [
            ("vehicle.body_mass_kg", |v| v.body_mass_kg = -1.0),
            ("vehicle.tyre_stiffness_n_per_m", |v| {
                v.tyre_stiffness_n_per_m = f64::NAN
            }),
            ("vehicle.cg_to_rear_axle_m", |v| {
                v.cg_to_front_axle_m = 0.0;
                v.cg_to_rear_axle_m = 0.0;
            }),
            ("vehicle.friction_coefficient", |v| {
                v.friction_coefficient = 2.5
            }),
            ("vehicle.roll_stiffness_n_m_per_rad", |v| {
                v.roll_stiffness_n_m_per_rad = 1000.0
            }),
            ("vehicle.max_steering_angle_rad", |v| {
                v.max_steering_angle_rad = 2.0
            }),
        ];
        for (field, spoil) in cases {
            let mut v = VehicleParams::preset(Preset::Car);
            spoil(&mut v);
            match v.validate() {
                Err(SimError::InvalidParameter { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: expected an error naming it, got {other:?}"),
            }
        }
    }

    #[test]
    fn preset_names_round_trip() {
        for p in Preset::ALL {
            assert_eq!(Preset::from_name(p.name()), Some(p));
        }
        assert_eq!(Preset::from_name("TRUCK"), Some(Preset::Truck));
        assert_eq!(Preset::from_name("tram"), None);
    }
}
