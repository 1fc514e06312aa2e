//! What a run returns: time histories (decimated, chosen channels) and the risk summary.

use serde::{Deserialize, Serialize};

/// The four wheels, in the paper's index order 11, 12, 21, 22 (front/rear, left/right).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Wheel {
    /// Front left (paper index 11).
    FrontLeft,
    /// Front right (paper index 12).
    FrontRight,
    /// Rear left (paper index 21).
    RearLeft,
    /// Rear right (paper index 22).
    RearRight,
}

impl Wheel {
    /// All wheels in the order of the model's arrays.
    pub const ALL: [Wheel; 4] = [
        Wheel::FrontLeft,
        Wheel::FrontRight,
        Wheel::RearLeft,
        Wheel::RearRight,
    ];

    /// Short name used in channel names (`fl`, `fr`, `rl`, `rr`).
    pub fn short_name(self) -> &'static str {
        match self {
            Wheel::FrontLeft => "fl",
            Wheel::FrontRight => "fr",
            Wheel::RearLeft => "rl",
            Wheel::RearRight => "rr",
        }
    }

    /// True for the two front (steered) wheels.
    pub fn is_front(self) -> bool {
        matches!(self, Wheel::FrontLeft | Wheel::FrontRight)
    }

    /// True for the two left wheels (+y of the vehicle).
    pub fn is_left(self) -> bool {
        matches!(self, Wheel::FrontLeft | Wheel::RearLeft)
    }
}

macro_rules! channels {
    ($( $(#[$doc:meta])* $variant:ident = $name:literal ),* $(,)?) => {
        /// One recordable time-history channel. Names carry units; lane-frame channels
        /// are relative to the direction of travel (x forward, y to the left), deck-frame
        /// channels use the bridge axes (X along the deck, Y lateral, Z up).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
        #[serde(rename_all = "snake_case")]
        pub enum Channel { $( $(#[$doc])* $variant ),* }

        impl Channel {
            /// Every channel, in recording order.
            pub const ALL: &'static [Channel] = &[ $( Channel::$variant ),* ];

            /// The channel's name as used in results and CSV headers.
            pub fn name(self) -> &'static str {
                match self { $( Channel::$variant => $name ),* }
            }

            /// Looks a channel up by name.
            pub fn from_name(name: &str) -> Option<Channel> {
                Channel::ALL.iter().copied().find(|c| c.name() == name)
            }
        }
    };
}

channels! {
    /// Chainage of the centre of gravity [m].
    Chainage = "chainage_m",
    /// Excitation felt at the centre of gravity, deck X [m/s^2].
    FeltAccelX = "felt_accel_x_m_s2",
    /// Excitation felt at the centre of gravity, deck Y [m/s^2].
    FeltAccelY = "felt_accel_y_m_s2",
    /// Excitation felt, deck Z, mean of the two axles [m/s^2].
    FeltAccelZ = "felt_accel_z_m_s2",
    /// Body acceleration along the vehicle axis (absolute, vehicle frame) [m/s^2].
    BodyAccelLong = "body_accel_long_m_s2",
    /// Body acceleration across the vehicle axis, to the left [m/s^2].
    BodyAccelLat = "body_accel_lat_m_s2",
    /// Vertical body acceleration at the centre of gravity, from the four quarter cars'
    /// bodies as one rigid body [m/s^2].
    BodyAccelVert = "body_accel_vert_m_s2",
    /// Vertical body acceleration over the front left wheel (its quarter car) [m/s^2].
    BodyAccelVertFl = "body_accel_vert_fl_m_s2",
    /// Vertical body acceleration, front right corner [m/s^2].
    BodyAccelVertFr = "body_accel_vert_fr_m_s2",
    /// Vertical body acceleration, rear left corner [m/s^2].
    BodyAccelVertRl = "body_accel_vert_rl_m_s2",
    /// Vertical body acceleration, rear right corner [m/s^2].
    BodyAccelVertRr = "body_accel_vert_rr_m_s2",
    /// Transferred horizontal acceleration along the vehicle axis (section 4) [m/s^2].
    TransferredAccelLong = "transferred_accel_long_m_s2",
    /// Transferred horizontal acceleration across the vehicle axis [m/s^2].
    TransferredAccelLat = "transferred_accel_lat_m_s2",
    /// Displacement along the lane relative to the intended path, relative to the road [m].
    LongDispRel = "long_disp_rel_m",
    /// Lateral displacement from the lane centre, relative to the road (+ left) [m].
    LatDispRel = "lat_disp_rel_m",
    /// Longitudinal displacement in the inertial frame (road motion added) [m].
    LongDispAbs = "long_disp_abs_m",
    /// Lateral displacement in the inertial frame (road motion added) [m].
    LatDispAbs = "lat_disp_abs_m",
    /// Heading relative to the lane [rad] (+ to the left).
    Heading = "heading_rad",
    /// Yaw rate [rad/s].
    YawRate = "yaw_rate_rad_s",
    /// Speed along the vehicle axis relative to the road [m/s].
    Speed = "speed_m_s",
    /// Lateral (sliding) velocity across the vehicle axis [m/s].
    LateralVelocity = "lateral_velocity_m_s",
    /// Roll angle, Eq. (1) [rad] (+ right side down).
    Roll = "roll_rad",
    /// Pitch angle, Eq. (2) [rad] (+ nose down).
    Pitch = "pitch_rad",
    /// Steering angle of the front wheels from steering compliance [rad].
    Steer = "steer_rad",
    /// Normal load, front left [N].
    NormalLoadFl = "normal_load_fl_n",
    /// Normal load, front right [N].
    NormalLoadFr = "normal_load_fr_n",
    /// Normal load, rear left [N].
    NormalLoadRl = "normal_load_rl_n",
    /// Normal load, rear right [N].
    NormalLoadRr = "normal_load_rr_n",
    /// Slip angle, front left [rad].
    SlipAngleFl = "slip_angle_fl_rad",
    /// Slip angle, front right [rad].
    SlipAngleFr = "slip_angle_fr_rad",
    /// Slip angle, rear left [rad].
    SlipAngleRl = "slip_angle_rl_rad",
    /// Slip angle, rear right [rad].
    SlipAngleRr = "slip_angle_rr_rad",
    /// Slip ratio, front left [-].
    SlipRatioFl = "slip_ratio_fl",
    /// Slip ratio, front right [-].
    SlipRatioFr = "slip_ratio_fr",
    /// Slip ratio, rear left [-].
    SlipRatioRl = "slip_ratio_rl",
    /// Slip ratio, rear right [-].
    SlipRatioRr = "slip_ratio_rr",
    /// Longitudinal tyre force in the wheel frame, front left [N].
    TyreFxFl = "tyre_fx_fl_n",
    /// Longitudinal tyre force, front right [N].
    TyreFxFr = "tyre_fx_fr_n",
    /// Longitudinal tyre force, rear left [N].
    TyreFxRl = "tyre_fx_rl_n",
    /// Longitudinal tyre force, rear right [N].
    TyreFxRr = "tyre_fx_rr_n",
    /// Lateral tyre force in the wheel frame, front left [N].
    TyreFyFl = "tyre_fy_fl_n",
    /// Lateral tyre force, front right [N].
    TyreFyFr = "tyre_fy_fr_n",
    /// Lateral tyre force, rear left [N].
    TyreFyRl = "tyre_fy_rl_n",
    /// Lateral tyre force, rear right [N].
    TyreFyRr = "tyre_fy_rr_n",
}

/// Which time histories to keep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistoryRequest {
    /// Keep every `decimation`-th step (1 = every step), >= 1.
    pub decimation: usize,
    /// The channels to keep (time is always kept).
    pub channels: Vec<Channel>,
}

impl HistoryRequest {
    /// Every channel at every `decimation`-th step.
    pub fn all(decimation: usize) -> HistoryRequest {
        HistoryRequest {
            decimation,
            channels: Channel::ALL.to_vec(),
        }
    }
}

/// Recorded time histories, column by column.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TimeHistory {
    /// Record time of each kept sample [s].
    pub t_s: Vec<f64>,
    /// The kept channels, in the order asked for, with one value per entry of `t_s`.
    pub channels: Vec<(Channel, Vec<f64>)>,
}

impl TimeHistory {
    /// The values of one channel, if it was recorded.
    pub fn channel(&self, channel: Channel) -> Option<&[f64]> {
        self.channels
            .iter()
            .find(|(c, _)| *c == channel)
            .map(|(_, v)| v.as_slice())
    }
}

/// When a wheel first lost contact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct LiftOff {
    /// Which wheel.
    pub wheel: Wheel,
    /// Record time of the first step with zero normal load [s].
    pub time_s: f64,
}

/// A peak value and when it occurred.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, utoipa::ToSchema)]
pub struct Peak {
    /// The largest absolute value.
    pub value: f64,
    /// Record time at which it occurred [s].
    pub time_s: f64,
}

impl Peak {
    #[inline]
    pub(crate) fn update(&mut self, value: f64, time_s: f64) {
        if value.abs() > self.value {
            self.value = value.abs();
            self.time_s = time_s;
        }
    }
}

/// The risk summary of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct RiskSummary {
    /// Start of the summary window, record time [s].
    pub window_start_s: f64,
    /// End of the summary window, record time [s].
    pub window_end_s: f64,
    /// Headline measure of the paper: max |lateral displacement| relative to the lane in
    /// the window [m].
    pub max_lateral_displacement_window: Peak,
    /// The same over the whole run [m].
    pub max_lateral_displacement: Peak,
    /// Max |longitudinal displacement| relative to the intended path over the run [m].
    pub max_longitudinal_deviation: Peak,
    /// First time the earthquake's lateral force exceeded the friction resistance
    /// (Eq. 11), or none.
    pub sliding_onset_s: Option<f64>,
    /// First lift-off of each wheel that lifted, in time order.
    pub wheel_lift_off: Vec<LiftOff>,
    /// Max |load-transfer ratio| (sum right - sum left) / sum of normal loads; 1 means a
    /// side has lifted.
    pub max_load_transfer_ratio: Peak,
    /// Max |roll angle| [rad].
    pub max_roll: Peak,
    /// Max |heading| relative to the lane [rad].
    pub max_heading: Peak,
    /// Peak excitation actually felt at the vehicle, deck X, Y, Z [m/s^2].
    pub peak_felt_accel_m_s2: [Peak; 3],
    /// Peak of the ground motion [m/s^2] and its time, over the components the window is
    /// anchored on (horizontal unless the window says otherwise): the window anchor.
    pub ground_pga: Peak,
    /// Whether the vehicle was on the deck (either axle on it) when the run started.
    pub started_on_deck: bool,
    /// First time the vehicle was off the deck (both axles beyond an end), if it started
    /// on it.
    pub left_deck_at_s: Option<f64>,
    /// Whether the vehicle (either axle) was on the deck at any step of the summary window
    /// (false on a road, and for a vehicle that had left the bridge or not reached it):
    /// a run off the bridge in its window says nothing about the bridge's risk.
    /// Summaries stored before this field existed read as true.
    #[serde(default = "on_deck_unknown")]
    pub on_deck_in_window: bool,
    /// Chainage of the centre of gravity at the end of the run [m].
    pub final_chainage_m: f64,
    /// Number of time steps integrated.
    pub steps: usize,
    /// Record time at which the run ended [s] (summaries stored before this field
    /// existed read as 0).
    #[serde(default)]
    pub ended_at_s: f64,
    /// Why the run ended there.
    #[serde(default)]
    pub end: RunEnd,
}

fn on_deck_unknown() -> bool {
    true
}

/// Why a run ended where it did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum RunEnd {
    /// It ran its whole length (`duration_s`, or to the end of the excitation).
    #[default]
    EndOfRun,
    /// Only the window's measures were asked (`measures: window`) and the window was
    /// over: nothing after it can change them.
    WindowOver,
    /// Only the window's measures of a vehicle on the bridge were asked (`measures:
    /// window_on_deck`) and the vehicle left the deck before its window opened.
    LeftDeck,
}

/// Everything one run produces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOutput {
    /// The risk summary.
    pub summary: RiskSummary,
    /// The recorded time histories (empty if none were asked for).
    pub history: TimeHistory,
}

impl TimeHistory {
    /// The histories as CSV text: a header `t_s,<channel>...` then one row per sample.
    pub fn to_csv(&self) -> String {
        use std::fmt::Write;
        let mut out = String::from("t_s");
        for (c, _) in &self.channels {
            out.push(',');
            out.push_str(c.name());
        }
        out.push('\n');
        for (i, t) in self.t_s.iter().enumerate() {
            let _ = write!(out, "{t}");
            for (_, values) in &self.channels {
                let _ = write!(out, ",{}", values[i]);
            }
            out.push('\n');
        }
        out
    }
}
