//! Plots as SVG, drawn with plotters: the Fig. 6-style curves of a study, the margin to
//! the lane limit along the bridge (the risk map), and time histories of a run (the felt
//! excitation of Figs. 3-4 among them). Pure: each function returns the SVG text.
//!
//! Text is written as SVG `<text>` (the viewer renders it), so no font files are needed.

use plotters::prelude::*;

use crate::study::{Axis, Curve};

/// Plot size [px].
const SIZE: (u32, u32) = (900, 560);

/// One line of a plot.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Points.
    pub points: Vec<(f64, f64)>,
}

/// What a plot shows.
#[derive(Debug, Clone)]
pub struct Frame<'a> {
    /// Title (say which earthquake, bridge and vehicle).
    pub title: &'a str,
    /// X-axis label with units.
    pub x_label: &'a str,
    /// Y-axis label with units.
    pub y_label: &'a str,
    /// A horizontal reference line (e.g. margin 0), if any, with its label.
    pub reference: Option<(f64, &'a str)>,
}

fn range(values: impl Iterator<Item = f64>, include_zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    if include_zero {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    if hi - lo < 1e-12 {
        hi = lo + 1.0;
    }
    let pad = 0.05 * (hi - lo);
    (
        lo - if include_zero && lo == 0.0 { 0.0 } else { pad },
        hi + pad,
    )
}

const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// Lines on one pair of axes, as SVG text.
pub fn lines_svg(frame: &Frame, series: &[Series]) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        let err = |e: DrawingAreaErrorKind<_>| e.to_string();
        root.fill(&WHITE).map_err(err)?;
        let xs = range(
            series.iter().flat_map(|s| s.points.iter().map(|p| p.0)),
            false,
        );
        let ys = range(
            series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1))
                .chain(frame.reference.map(|r| r.0)),
            true,
        );
        let mut chart = ChartBuilder::on(&root)
            .caption(frame.title, ("sans-serif", 20))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(frame.x_label)
            .y_desc(frame.y_label)
            .draw()
            .map_err(err)?;
        if let Some((y, label)) = frame.reference {
            chart
                .draw_series(LineSeries::new(
                    [(xs.0, y), (xs.1, y)],
                    BLACK.stroke_width(1),
                ))
                .map_err(err)?
                .label(label)
                .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
        }
        for (i, s) in series.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    colour.stroke_width(2),
                ))
                .map_err(err)?
                .label(s.label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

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

/// The label of a curve: its vehicle and field, and what else distinguishes it.
fn curve_label(c: &Curve, field_names: &[String]) -> String {
    let field = field_names
        .get(c.field)
        .cloned()
        .unwrap_or_else(|| format!("field {}", c.field));
    let mut label = format!("{} — {field}", c.vehicle);
    if let (Some(x), Axis::SpeedMS | Axis::PgaMS2) = (c.origin_chainage_m, c.axis) {
        label.push_str(&format!(", from {x:.0} m"));
    }
    if let (Some(v), Axis::OriginChainageM | Axis::PgaMS2) = (c.speed_m_s, c.axis) {
        label.push_str(&format!(", {v} m/s"));
    }
    if c.lane_offset_m != 0.0 {
        label.push_str(&format!(", lane {:+} m", c.lane_offset_m));
    }
    label
}

/// The paper's Fig. 6 style: max lateral displacement in the window against the axis of
/// `curves`, one line per curve. `place` names the bridge (for the title).
pub fn displacement_curves_svg(
    curves: &[Curve],
    field_names: &[String],
    place: &str,
) -> Result<String, String> {
    let axis = curves.first().map_or(Axis::SpeedMS, |c| c.axis);
    let title = format!(
        "Max lateral displacement against {} — {place}",
        axis_words(axis)
    );
    let series: Vec<Series> = curves
        .iter()
        .map(|c| Series {
            label: curve_label(c, field_names),
            points: c
                .points
                .iter()
                .map(|p| (p.x, p.measures.max_lateral_displacement_m))
                .collect(),
        })
        .collect();
    lines_svg(
        &Frame {
            title: &title,
            x_label: axis_label(axis),
            y_label: "max lateral displacement in the window [m]",
            reference: None,
        },
        &series,
    )
}

/// The risk map: the margin to the lane limit against the origin chainage (below zero
/// the vehicle leaves its lane), one line per origin curve.
pub fn risk_map_svg(
    curves: &[Curve],
    field_names: &[String],
    place: &str,
) -> Result<String, String> {
    let title = format!("Margin to the lane limit along the bridge — {place}");
    let series: Vec<Series> = curves
        .iter()
        .filter(|c| c.axis == Axis::OriginChainageM)
        .map(|c| Series {
            label: curve_label(c, field_names),
            points: c
                .points
                .iter()
                .map(|p| (p.x, p.measures.margin_m))
                .collect(),
        })
        .collect();
    lines_svg(
        &Frame {
            title: &title,
            x_label: "origin chainage [m]",
            y_label: "lane limit − max lateral displacement [m]",
            reference: Some((0.0, "lane limit")),
        },
        &series,
    )
}

/// Time histories of one run: `t_s` against each named channel.
pub fn history_svg(
    title: &str,
    t_s: &[f64],
    channels: &[(String, Vec<f64>)],
) -> Result<String, String> {
    let series: Vec<Series> = channels
        .iter()
        .map(|(name, values)| Series {
            label: name.clone(),
            points: t_s.iter().copied().zip(values.iter().copied()).collect(),
        })
        .collect();
    let unit = channel_units(channels);
    lines_svg(
        &Frame {
            title,
            x_label: "record time [s]",
            y_label: &unit,
            reference: None,
        },
        &series,
    )
}

/// The units of channels from their names' endings (`_m`, `_m_s2`, `_rad`, `_n` ...).
fn channel_units(channels: &[(String, Vec<f64>)]) -> String {
    let unit = |name: &str| {
        [
            ("_m_s2", "m/s²"),
            ("_rad_s2", "rad/s²"),
            ("_rad_s", "rad/s"),
            ("_m_s", "m/s"),
            ("_rad", "rad"),
            ("_m", "m"),
            ("_n", "N"),
        ]
        .iter()
        .find(|(end, _)| name.ends_with(end))
        .map_or("-", |(_, u)| *u)
    };
    let mut units: Vec<&str> = channels.iter().map(|(n, _)| unit(n)).collect();
    units.dedup();
    format!("value [{}]", units.join(", "))
}
