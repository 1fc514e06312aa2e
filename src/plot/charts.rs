//! The figures of the service and the command line, from results: the paper's Fig. 6
//! curves, the risk map along the bridge, a run's time histories in panels by unit, and
//! fragility curves with their observed fractions. docs/plots.md says how to read each.

use super::figure::{Band, Figure, Line, Mark, Panel, Reference, Style, PALETTE};
use crate::operations::Support;
use crate::study::{Axis, Curve, FragilityCurve};

/// The most lines of one panel: one per palette colour. More go to small multiples.
pub const MAX_LINES: usize = PALETTE.len();

fn axis_label(axis: Axis) -> &'static str {
    match axis {
        Axis::SpeedMS => "speed [m/s]",
        Axis::OriginChainageM => "origin chainage [m]",
        Axis::PgaMS2 => "PGA [m/s²]",
    }
}

fn axis_words(axis: Axis) -> &'static str {
    match axis {
        Axis::SpeedMS => "speed",
        Axis::OriginChainageM => "origin on the bridge",
        Axis::PgaMS2 => "PGA",
    }
}

fn field_name(field_names: &[String], field: usize) -> String {
    field_names
        .get(field)
        .cloned()
        .unwrap_or_else(|| format!("field {field}"))
}

/// What varies among curves, so that a label says only that.
#[derive(Debug, Clone, Copy, Default)]
struct Varies {
    vehicle: bool,
    field: bool,
    origin: bool,
    speed: bool,
    pga: bool,
    lane: bool,
    travel: bool,
}

impl Varies {
    fn among(curves: &[Curve]) -> Varies {
        let differ = |f: &dyn Fn(&Curve) -> String| curves.windows(2).any(|w| f(&w[0]) != f(&w[1]));
        Varies {
            vehicle: differ(&|c| c.vehicle.clone()),
            field: differ(&|c| c.field.to_string()),
            origin: differ(&|c| format!("{:?}", c.origin_chainage_m)),
            speed: differ(&|c| format!("{:?}", c.speed_m_s)),
            pga: differ(&|c| format!("{:?}", c.pga_m_s2)),
            lane: differ(&|c| c.lane_offset_m.to_string()),
            travel: differ(&|c| format!("{:?}", c.travel)),
        }
    }
}

/// What tells a curve apart from the others of its figure: its vehicle (unless the
/// panel is the vehicle's), then what else varies.
fn curve_label(c: &Curve, field_names: &[String], varies: Varies, with_vehicle: bool) -> String {
    let mut parts = Vec::new();
    if varies.field {
        parts.push(field_name(field_names, c.field));
    }
    if let (true, Some(x)) = (varies.origin, c.origin_chainage_m) {
        parts.push(format!("from {x:.0} m"));
    }
    if let (true, Some(v)) = (varies.speed, c.speed_m_s) {
        parts.push(format!("{v} m/s"));
    }
    if let (true, Some(a)) = (varies.pga, c.pga_m_s2) {
        parts.push(format!("PGA {a:.1} m/s²"));
    }
    if varies.lane {
        parts.push(format!("lane {:+} m", c.lane_offset_m));
    }
    if varies.travel {
        parts.push(
            match c.travel {
                crate::sim::Travel::IncreasingChainage => "increasing chainage",
                crate::sim::Travel::DecreasingChainage => "decreasing chainage",
            }
            .to_owned(),
        );
    }
    match (with_vehicle || parts.is_empty(), parts.is_empty()) {
        (true, true) => c.vehicle.clone(),
        (true, false) => format!("{} — {}", c.vehicle, parts.join(", ")),
        (false, _) => parts.join(", "),
    }
}

/// Curves in panels of at most [`MAX_LINES`]: one panel when they fit, else one per
/// vehicle (headed by its name), else chunks of a vehicle's curves.
fn curve_panels(curves: &[Curve]) -> Vec<(Option<String>, Vec<&Curve>)> {
    if curves.len() <= MAX_LINES {
        return vec![(None, curves.iter().collect())];
    }
    let mut vehicles: Vec<&str> = Vec::new();
    for c in curves {
        if !vehicles.contains(&c.vehicle.as_str()) {
            vehicles.push(&c.vehicle);
        }
    }
    let mut panels = Vec::new();
    for v in vehicles {
        let of: Vec<&Curve> = curves.iter().filter(|c| c.vehicle == v).collect();
        let chunks = of.len().div_ceil(MAX_LINES);
        for (k, chunk) in of.chunks(MAX_LINES).enumerate() {
            let heading = if chunks == 1 {
                v.to_owned()
            } else {
                format!("{v} ({} of {chunks})", k + 1)
            };
            panels.push((Some(heading), chunk.to_vec()));
        }
    }
    panels
}

/// Curves of study points as a figure: `value` of each point against the curves' axis.
fn curves_figure(
    curves: &[Curve],
    field_names: &[String],
    title: String,
    y_label: &str,
    value: impl Fn(&crate::study::CurvePoint) -> f64,
    references: impl Fn(&[&Curve], bool) -> (Vec<Reference>, Option<String>),
    marks: Vec<Mark>,
) -> Figure {
    let axis = curves.first().map_or(Axis::SpeedMS, |c| c.axis);
    let varies = Varies::among(curves);
    let groups = curve_panels(curves);
    let several = groups.len() > 1;
    let panels: Vec<Panel> = groups
        .into_iter()
        .map(|(heading, of)| {
            let (references, note) = references(&of, several);
            Panel {
                heading: match (heading, note) {
                    (Some(h), Some(n)) => Some(format!("{h} ({n})")),
                    (h, _) => h,
                },
                y_label: y_label.to_owned(),
                lines: of
                    .iter()
                    .enumerate()
                    .map(|(i, c)| Line {
                        label: curve_label(c, field_names, varies, !several && varies.vehicle),
                        points: c.points.iter().map(|p| (p.x, value(p))).collect(),
                        style: Style::nth(i, true),
                    })
                    .collect(),
                references,
                y_range: None,
                y_includes_zero: true,
            }
        })
        .collect();
    let columns = if panels.len() > 1 { 2 } else { 1 };
    Figure {
        title,
        x_label: axis_label(axis).to_owned(),
        x_range: None,
        panels,
        columns,
        shared_y: true,
        bands: Vec::new(),
        marks,
    }
}

/// The lane limit of the curves' vehicles, one reference per distinct limit; in a
/// vehicle's small multiple, one reference named alike in every panel (so that the
/// panels share a legend) and its value in the panel's heading.
fn lane_limits(of: &[&Curve], per_vehicle: bool) -> (Vec<Reference>, Option<String>) {
    let mut limits: Vec<(f64, Vec<&str>)> = Vec::new();
    for c in of {
        let Some(p) = c.points.first() else { continue };
        let limit = p.measures.lane_limit_m;
        match limits.iter_mut().find(|(l, _)| (*l - limit).abs() < 1e-9) {
            Some((_, names)) if !names.contains(&c.vehicle.as_str()) => names.push(&c.vehicle),
            Some(_) => {}
            None => limits.push((limit, vec![&c.vehicle])),
        }
    }
    if let (true, [(l, _)]) = (per_vehicle, limits.as_slice()) {
        return (
            vec![Reference {
                label: "lane limit of the panel's vehicle".to_owned(),
                y: vec![*l],
            }],
            Some(format!("lane limit {l:.2} m")),
        );
    }
    let references = limits
        .into_iter()
        .map(|(l, names)| Reference {
            label: format!("lane limit of the {}: {l:.2} m", names.join(", ")),
            y: vec![l],
        })
        .collect();
    (references, None)
}

/// The paper's Fig. 6: max lateral displacement in the window against the curves' axis
/// (speed, origin or PGA), one line per curve, with each vehicle's lane limit. `place`
/// names the earthquake and bridge.
pub fn displacement_curves(curves: &[Curve], field_names: &[String], place: &str) -> Figure {
    let axis = curves.first().map_or(Axis::SpeedMS, |c| c.axis);
    curves_figure(
        curves,
        field_names,
        format!(
            "Max lateral displacement in the window against {} — {place}",
            axis_words(axis)
        ),
        "max lateral displacement in the window [m]",
        |p| p.measures.max_lateral_displacement_m,
        lane_limits,
        Vec::new(),
    )
}

/// The risk map: margin to the lane limit against the origin chainage (below 0 the
/// vehicle leaves its lane), one line per origin curve, the supports marked.
pub fn risk_map(
    curves: &[Curve],
    field_names: &[String],
    place: &str,
    supports: &[Support],
) -> Figure {
    let along: Vec<Curve> = curves
        .iter()
        .filter(|c| c.axis == Axis::OriginChainageM)
        .cloned()
        .collect();
    curves_figure(
        &along,
        field_names,
        format!("Margin to the lane limit along the bridge — {place}"),
        "margin to the lane limit [m]",
        |p| p.measures.margin_m,
        |_, _| {
            (
                vec![Reference {
                    label: "lane limit (margin 0; below: leaves the lane)".to_owned(),
                    y: vec![0.0],
                }],
                None,
            )
        },
        support_marks(supports),
    )
}

fn support_marks(supports: &[Support]) -> Vec<Mark> {
    supports
        .iter()
        .map(|s| Mark {
            name: s.name.clone(),
            x: s.chainage_m,
        })
        .collect()
}

/// What a run's history plot knows of the run beyond its columns.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunContext {
    /// The summary window [s], shaded.
    pub window_s: Option<(f64, f64)>,
    /// The vehicle's lane limit [m], drawn at ± on the lateral displacement.
    pub lane_limit_m: Option<f64>,
}

/// The channels the paper's Figs. 3-4 show (the excitation the vehicle feels) and the
/// lateral displacement the headline is taken from: a history plot's default.
pub const DEFAULT_HISTORY_CHANNELS: [&str; 4] = [
    "felt_accel_x_m_s2",
    "felt_accel_y_m_s2",
    "felt_accel_z_m_s2",
    "lat_disp_rel_m",
];

/// A channel's panel: its quantity, the unit shown and the factor into it.
fn quantity(name: &str) -> (&'static str, &'static str, f64) {
    let endings: [(&str, &str, &str, f64); 8] = [
        ("_m_s2", "acceleration", "m/s²", 1.0),
        ("_rad_s", "angular velocity", "rad/s", 1.0),
        ("_m_s", "velocity", "m/s", 1.0),
        ("_rad", "angle", "rad", 1.0),
        ("chainage_m", "chainage", "m", 1.0),
        ("_m", "displacement", "m", 1.0),
        ("_n", "force", "kN", 1e-3),
        ("slip_ratio_", "slip ratio", "-", 1.0),
    ];
    endings
        .iter()
        .find(|(end, ..)| name.ends_with(end) || (end.ends_with('_') && name.starts_with(end)))
        .map_or(("value", "-", 1.0), |(_, q, u, f)| (*q, *u, *f))
}

/// A channel's name in words.
fn channel_words(name: &str) -> String {
    let wheel = |w: &str| match w {
        "fl" => "front left",
        "fr" => "front right",
        "rl" => "rear left",
        "rr" => "rear right",
        _ => "",
    };
    let known = [
        ("felt_accel_x_m_s2", "felt excitation X (along the deck)"),
        ("felt_accel_y_m_s2", "felt excitation Y (across the deck)"),
        ("felt_accel_z_m_s2", "felt excitation Z (vertical)"),
        ("body_accel_long_m_s2", "body acceleration, longitudinal"),
        ("body_accel_lat_m_s2", "body acceleration, lateral"),
        ("body_accel_vert_m_s2", "body acceleration, vertical"),
        (
            "transferred_accel_long_m_s2",
            "transferred acceleration, longitudinal",
        ),
        (
            "transferred_accel_lat_m_s2",
            "transferred acceleration, lateral",
        ),
        ("long_disp_rel_m", "longitudinal displacement (to the road)"),
        (
            "lat_disp_rel_m",
            "lateral displacement (to the lane centre)",
        ),
        ("long_disp_abs_m", "longitudinal displacement (inertial)"),
        ("lat_disp_abs_m", "lateral displacement (inertial)"),
        ("heading_rad", "heading"),
        ("yaw_rate_rad_s", "yaw rate"),
        ("speed_m_s", "speed"),
        ("lateral_velocity_m_s", "lateral (sliding) velocity"),
        ("roll_rad", "roll"),
        ("pitch_rad", "pitch"),
        ("steer_rad", "steering angle"),
        ("chainage_m", "chainage of the centre of gravity"),
    ];
    if let Some((_, words)) = known.iter().find(|(n, _)| *n == name) {
        return (*words).to_owned();
    }
    for (prefix, words) in [
        ("body_accel_vert_", "body acceleration, vertical"),
        ("normal_load_", "normal load"),
        ("slip_angle_", "slip angle"),
        ("slip_ratio_", "slip ratio"),
        ("tyre_fx_", "tyre force Fx"),
        ("tyre_fy_", "tyre force Fy"),
    ] {
        if let Some(rest) = name.strip_prefix(prefix) {
            let w = rest.split('_').next().unwrap_or_default();
            if !wheel(w).is_empty() {
                return format!("{words}, {}", wheel(w));
            }
        }
    }
    name.to_owned()
}

/// A run's time histories: one panel per quantity (accelerations, displacements, angles,
/// forces in kN, ...) on a shared time axis, at most [`MAX_LINES`] lines a panel, the
/// summary window shaded and the lane limit at ± on the lateral displacement.
pub fn history(
    title: &str,
    t_s: &[f64],
    channels: &[(String, Vec<f64>)],
    run: RunContext,
) -> Figure {
    type Channel = (String, Vec<f64>);
    type Quantity = (&'static str, &'static str, f64);
    let mut groups: Vec<(Quantity, Vec<&Channel>)> = Vec::new();
    for ch in channels {
        let q = quantity(&ch.0);
        match groups.iter_mut().find(|(g, _)| g.0 == q.0) {
            Some((_, members)) => members.push(ch),
            None => groups.push((q, vec![ch])),
        }
    }
    let mut panels = Vec::new();
    for ((quantity, unit, factor), members) in groups {
        for chunk in members.chunks(MAX_LINES) {
            let mut references = Vec::new();
            if let (Some(limit), true) = (
                run.lane_limit_m,
                chunk.iter().any(|(n, _)| n == "lat_disp_rel_m"),
            ) {
                references.push(Reference {
                    label: format!("lane limit ±{limit:.2} m"),
                    y: vec![limit, -limit],
                });
            }
            panels.push(Panel {
                heading: None,
                y_label: format!("{quantity} [{unit}]"),
                lines: chunk
                    .iter()
                    .enumerate()
                    .map(|(i, (name, values))| Line {
                        label: channel_words(name),
                        points: t_s
                            .iter()
                            .zip(values)
                            .map(|(t, v)| (*t, v * factor))
                            .collect(),
                        style: Style::nth(i, false),
                    })
                    .collect(),
                references,
                y_range: None,
                y_includes_zero: true,
            });
        }
    }
    Figure {
        title: title.to_owned(),
        x_label: "record time [s]".to_owned(),
        x_range: None,
        panels,
        columns: 1,
        shared_y: false,
        bands: run
            .window_s
            .map(|w| Band {
                label: format!("summary window {:.2}–{:.2} s", w.0, w.1),
                x: w,
            })
            .into_iter()
            .collect(),
        marks: Vec::new(),
    }
}

/// Fragility curves: the probability of leaving the lane against PGA, fitted (line) and
/// observed at each level (markers), per vehicle and field; more than four curves go to
/// small multiples by vehicle.
pub fn fragility(curves: &[FragilityCurve], field_names: &[String], place: &str) -> Figure {
    let several_fields = curves.iter().any(|c| c.field != curves[0].field);
    let by_vehicle = curves.len() * 2 > MAX_LINES;
    let mut groups: Vec<(Option<String>, Vec<&FragilityCurve>)> = Vec::new();
    if by_vehicle {
        for c in curves {
            match groups
                .iter_mut()
                .find(|(v, _)| v.as_deref() == Some(&c.vehicle))
            {
                Some((_, of)) => of.push(c),
                None => groups.push((Some(c.vehicle.clone()), vec![c])),
            }
        }
    } else {
        groups.push((None, curves.iter().collect()));
    }
    let top = curves
        .iter()
        .flat_map(|c| c.observed.iter().map(|o| o.pga_m_s2))
        .fold(0.0, f64::max);
    let top = if top > 0.0 { top * 1.05 } else { 1.0 };
    let mut panels = Vec::new();
    for (heading, of) in groups {
        // Two lines a curve: four curves a panel, each in its own colour.
        let chunks = of.len().div_ceil(MAX_LINES / 2);
        for (k, chunk) in of.chunks(MAX_LINES / 2).enumerate() {
            let mut lines = Vec::new();
            for (i, c) in chunk.iter().enumerate() {
                let mut name = Vec::new();
                if heading.is_none() {
                    name.push(c.vehicle.clone());
                }
                if several_fields {
                    name.push(field_name(field_names, c.field));
                }
                let name = if name.is_empty() {
                    String::new()
                } else {
                    format!("{}: ", name.join(" — "))
                };
                let colour = PALETTE[i % PALETTE.len()];
                lines.push(Line {
                    label: format!(
                        "{name}observed ({} runs, {} left the lane)",
                        c.runs, c.exceeded
                    ),
                    points: c
                        .observed
                        .iter()
                        .map(|o| (o.pga_m_s2, o.fraction))
                        .collect(),
                    style: Style {
                        colour,
                        marker: Some(super::figure::Marker::CYCLE[i % 6]),
                        line: false,
                        dash: None,
                    },
                });
                if let Some(f) = c.fit.fitted() {
                    let points = (0..=120)
                        .map(|k| {
                            let a = top * k as f64 / 120.0;
                            let p = if a > 0.0 {
                                crate::study::fragility::normal_cdf(
                                    (a / f.median).ln() / f.dispersion,
                                )
                            } else {
                                0.0
                            };
                            (a, p)
                        })
                        .collect();
                    lines.push(Line {
                        label: format!(
                            "{name}lognormal fit, median {:.2} m/s², dispersion {:.2}",
                            f.median, f.dispersion
                        ),
                        points,
                        style: Style {
                            colour,
                            marker: None,
                            line: true,
                            dash: None,
                        },
                    });
                }
            }
            panels.push(Panel {
                heading: match &heading {
                    Some(h) if chunks > 1 => Some(format!("{h} ({} of {chunks})", k + 1)),
                    h => h.clone(),
                },
                y_label: "probability of leaving the lane".to_owned(),
                lines,
                references: Vec::new(),
                y_range: Some((-0.03, 1.03)),
                y_includes_zero: true,
            });
        }
    }
    let columns = if panels.len() > 1 { 2 } else { 1 };
    Figure {
        title: format!("Fragility of leaving the lane against PGA — {place}"),
        x_label: "PGA [m/s²]".to_owned(),
        x_range: Some((0.0, top)),
        panels,
        columns,
        shared_y: true,
        bands: Vec::new(),
        marks: Vec::new(),
    }
}

/// One vehicle of an event's assessment on the risk map.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleMargin {
    /// Its class (`car`, a stored vehicle's name): the marker's series.
    pub class: String,
    /// Where its lateral displacement peaked in the window [m].
    pub chainage_at_peak_m: f64,
    /// Its margin to the lane limit [m] (negative: beyond its lane).
    pub margin_m: f64,
}

/// An event's risk map of one bridge: every vehicle's margin to the lane limit at the
/// chainage where it peaked, one marker series per class, the supports marked (the
/// boundaries of the named sections) and the lane limit at 0.
pub fn event_risk_map(
    title: &str,
    vehicles: &[VehicleMargin],
    sections: &[crate::operations::Section],
) -> Figure {
    let mut classes: Vec<&str> = Vec::new();
    for v in vehicles {
        if !classes.contains(&v.class.as_str()) {
            classes.push(&v.class);
        }
    }
    // More classes than colours: the rest share the last series, named so.
    let shown = classes.len().min(MAX_LINES);
    let series_of = |class: &str| {
        classes
            .iter()
            .position(|c| *c == class)
            .map_or(0, |i| i.min(shown - 1))
    };
    let mut lines: Vec<Line> = (0..shown)
        .map(|i| {
            let label = if i + 1 == shown && classes.len() > shown {
                format!("{} others", classes.len() - shown + 1)
            } else {
                classes[i].to_owned()
            };
            let mut style = Style::nth(i, true);
            style.line = false;
            Line {
                label,
                points: Vec::new(),
                style,
            }
        })
        .collect();
    for v in vehicles {
        lines[series_of(&v.class)]
            .points
            .push((v.chainage_at_peak_m, v.margin_m));
    }
    for l in &mut lines {
        let n = l.points.len();
        l.label = format!("{} ({n})", l.label);
    }
    // Section `A1-P1` runs from support A1 to support P1; `start-` and `-end` are the
    // deck's ends, `deck` a bridge without named supports.
    let mut marks: Vec<Mark> = Vec::new();
    for s in sections {
        let mut ends = s.name.splitn(2, '-');
        for (name, x) in [(ends.next(), s.from_m), (ends.next(), s.to_m)] {
            if let Some(name) =
                name.filter(|n| !n.is_empty() && !["start", "end", "deck"].contains(n))
            {
                if !marks.iter().any(|m| m.name == name) {
                    marks.push(Mark {
                        name: name.to_owned(),
                        x,
                    });
                }
            }
        }
    }
    Figure {
        title: title.to_owned(),
        x_label: "chainage where its lateral displacement peaked [m]".to_owned(),
        x_range: None,
        panels: vec![Panel {
            heading: None,
            y_label: "margin to the lane limit [m]".to_owned(),
            lines,
            references: vec![Reference {
                label: "lane limit (margin 0; below: beyond its lane)".to_owned(),
                y: vec![0.0],
            }],
            y_range: None,
            y_includes_zero: true,
        }],
        columns: 1,
        shared_y: false,
        bands: Vec::new(),
        marks,
    }
}
