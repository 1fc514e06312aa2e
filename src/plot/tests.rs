//! Structural tests of the layout: no legend over the data, nothing outside the figure,
//! mark names that do not overlap.

use super::*;
use crate::operations::Support;
use crate::sim::Travel;
use crate::study::{
    Axis, Curve, CurvePoint, FragilityCurve, FragilityFit, ObservedLevel, RunMeasures,
};

fn measures(d: f64, limit: f64) -> RunMeasures {
    RunMeasures {
        run: 0,
        max_lateral_displacement_m: d,
        sliding_onset_s: None,
        lift_off: false,
        max_load_transfer_ratio: 0.3,
        lane_limit_m: limit,
        margin_m: limit - d,
        exceeds_lane: d > limit,
        on_deck_in_window: true,
    }
}

/// Curves of `vehicles` x `fields` x `offsets` against `axis`, with displacements that
/// reach the top right corner (where a legend inside the data would sit).
fn curves(axis: Axis, vehicles: &[&str], fields: usize, origins: &[f64]) -> Vec<Curve> {
    let mut out = Vec::new();
    for (v, name) in vehicles.iter().enumerate() {
        for field in 0..fields {
            for &origin in origins {
                let points = (0..16)
                    .map(|k| {
                        let x = match axis {
                            Axis::SpeedMS => 2.0 * k as f64,
                            Axis::OriginChainageM => 80.0 * k as f64,
                            Axis::PgaMS2 => 0.5 + 0.5 * k as f64,
                        };
                        let d = 0.05 * (1 + v + field) as f64 * (1.0 + k as f64 / 5.0)
                            + origin / 4000.0;
                        CurvePoint {
                            x,
                            measures: measures(d, 0.3 + 0.1 * v as f64),
                        }
                    })
                    .collect();
                out.push(Curve {
                    axis,
                    vehicle: (*name).to_owned(),
                    field,
                    travel: Travel::IncreasingChainage,
                    lane_offset_m: 0.0,
                    speed_m_s: (axis != Axis::SpeedMS).then_some(20.0),
                    origin_chainage_m: (axis != Axis::OriginChainageM).then_some(origin),
                    pga_m_s2: (axis != Axis::PgaMS2).then_some(3.4),
                    points,
                });
            }
        }
    }
    out
}

fn names(n: usize) -> Vec<String> {
    (0..n)
        .map(|i| format!("Imperial Valley 1940, El Centro Array #9, component {i}80 on Example cable-stayed bridge"))
        .collect()
}

fn supports() -> Vec<Support> {
    (0..=27)
        .map(|i| Support {
            name: if i == 0 {
                "A1".into()
            } else if i == 27 {
                "A2".into()
            } else {
                format!("P{i}")
            },
            chainage_m: 1200.0 * i as f64 / 27.0,
        })
        .collect()
}

fn history_figure() -> Figure {
    let t: Vec<f64> = (0..4000).map(|k| k as f64 * 0.0025).collect();
    let wave = |a: f64, f: f64| t.iter().map(|t| a * (f * t).sin()).collect::<Vec<f64>>();
    let mut channels: Vec<(String, Vec<f64>)> = DEFAULT_HISTORY_CHANNELS
        .iter()
        .enumerate()
        .map(|(i, n)| ((*n).to_owned(), wave(1.0 + i as f64, 3.0 + i as f64)))
        .collect();
    for w in ["fl", "fr", "rl", "rr"] {
        channels.push((format!("normal_load_{w}_n"), wave(40_000.0, 2.0)));
    }
    channels.push(("roll_rad".into(), wave(0.02, 1.0)));
    history(
        "bus at 20 m/s — Imperial Valley 1940, El Centro Array #9 on Example cable-stayed bridge (run 0)",
        &t,
        &channels,
        RunContext {
            window_s: Some((3.2, 8.2)),
            lane_limit_m: Some(0.43),
        },
    )
}

fn fragility_figure(vehicles: &[&str]) -> Figure {
    let curves: Vec<FragilityCurve> = vehicles
        .iter()
        .enumerate()
        .map(|(i, v)| FragilityCurve {
            vehicle: (*v).to_owned(),
            field: 0,
            limit_state: "lateral displacement beyond the lane limit".into(),
            runs: 70,
            exceeded: 31,
            fit: FragilityFit::Fitted {
                median_pga_m_s2: 4.0 + i as f64,
                dispersion: 0.4,
                log_likelihood: -30.0,
            },
            observed: (1..=7)
                .map(|k| ObservedLevel {
                    pga_m_s2: k as f64,
                    fraction: (k as f64 / 8.0).min(1.0),
                    runs: 10,
                })
                .collect(),
        })
        .collect();
    fragility(&curves, &names(1), "Example cable-stayed bridge")
}

fn event_figure() -> Figure {
    let classes = [
        "car", "bus", "truck", "tram", "van", "lorry", "coach", "taxi", "bike", "cab",
    ];
    let vehicles: Vec<charts::VehicleMargin> = (0..1000)
        .map(|i| charts::VehicleMargin {
            class: classes[i % classes.len()].to_owned(),
            chainage_at_peak_m: -5.0 + 1340.0 * i as f64 / 1000.0,
            margin_m: 0.6 * ((i as f64) * 0.37).sin(),
        })
        .collect();
    let s = supports();
    let sections: Vec<crate::operations::Section> = s
        .windows(2)
        .map(|w| crate::operations::Section {
            name: format!("{}-{}", w[0].name, w[1].name),
            from_m: w[0].chainage_m,
            to_m: w[1].chainage_m,
        })
        .collect();
    charts::event_risk_map(
        "Example viaduct: margin of its 1000 vehicles, advice closed — a record",
        &vehicles,
        &sections,
    )
}

/// Every figure the service draws, in the shapes that crowd a plot most.
pub(crate) fn every_figure() -> Vec<(&'static str, Figure)> {
    let three = ["car", "bus", "truck"];
    vec![
        (
            "speed",
            displacement_curves(
                &curves(Axis::SpeedMS, &three, 1, &[0.0]),
                &names(1),
                "Example cable-stayed bridge",
            ),
        ),
        (
            "pga-18-curves",
            displacement_curves(
                &curves(Axis::PgaMS2, &three, 2, &[0.0, 200.0, 400.0]),
                &names(2),
                "2 earthquakes",
            ),
        ),
        (
            "risk-map",
            risk_map(
                &curves(Axis::OriginChainageM, &three, 2, &[0.0]),
                &names(2),
                "2 earthquakes",
                &supports(),
            ),
        ),
        ("history", history_figure()),
        ("event-risk-map", event_figure()),
        ("fragility", fragility_figure(&["bus"])),
        ("fragility-by-vehicle", fragility_figure(&three)),
    ]
}

#[test]
fn no_legend_covers_a_plotted_point_or_a_data_area() {
    for (name, figure) in every_figure() {
        let layout = figure.layout();
        let legends: Vec<Rect> = layout
            .legend
            .iter()
            .chain(layout.panels.iter().filter_map(|p| p.legend.as_ref()))
            .map(|l| l.rect)
            .collect();
        assert!(!legends.is_empty(), "{name}: no legend");
        for (panel, place) in figure.panels.iter().zip(&layout.panels) {
            for legend in &legends {
                assert!(
                    !legend.intersects(&place.data),
                    "{name}: legend {legend:?} over the data {:?}",
                    place.data
                );
            }
            for line in &panel.lines {
                for &(x, y) in &line.points {
                    let p = (place.x.at(x), place.y.at(y));
                    assert!(
                        place.data.contains(p),
                        "{name}: point {p:?} of {} outside its panel",
                        line.label
                    );
                    for legend in &legends {
                        assert!(
                            !legend.contains(p),
                            "{name}: point {p:?} of {} under a legend",
                            line.label
                        );
                    }
                }
            }
        }
        for legend in &legends {
            assert!(
                legend.x >= 0.0 && legend.right() <= layout.width,
                "{name}: legend {legend:?} off the figure"
            );
            assert!(
                legend.bottom() <= layout.height,
                "{name}: legend {legend:?} below the figure"
            );
        }
        for (i, a) in layout.panels.iter().enumerate() {
            for b in &layout.panels[i + 1..] {
                assert!(!a.data.intersects(&b.data), "{name}: panels overlap");
            }
        }
    }
}

#[test]
fn lines_beyond_what_a_legend_tells_apart_go_to_small_multiples() {
    let figures = every_figure();
    let pga = &figures
        .iter()
        .find(|(n, _)| *n == "pga-18-curves")
        .unwrap()
        .1;
    assert_eq!(pga.panels.len(), 3, "one panel per vehicle");
    for p in &pga.panels {
        assert!(p.lines.len() <= charts::MAX_LINES);
        let colours: Vec<_> = p.lines.iter().map(|l| l.style.colour).collect();
        let mut distinct = colours.clone();
        distinct.dedup();
        assert_eq!(colours, distinct, "colours repeat within a panel");
    }
    assert!(pga.shared_legend(), "the vehicles' panels share one legend");
    // Ten classes on an event's map: seven series and one of the other three.
    let event = event_figure();
    let labels: Vec<&str> = event.panels[0]
        .lines
        .iter()
        .map(|l| l.label.as_str())
        .collect();
    assert_eq!(labels.len(), charts::MAX_LINES);
    assert_eq!(labels[7], "3 others (300)");
    assert_eq!(
        event.panels[0]
            .lines
            .iter()
            .map(|l| l.points.len())
            .sum::<usize>(),
        1000
    );
    assert_eq!(event.marks.len(), 28, "every support of the sections");
    // A vehicle under six earthquakes: its curves in panels of four, no colour repeated.
    let six = fragility_figure(&["bus"; 6]);
    assert_eq!(six.panels.len(), 2);
    assert_eq!(six.panels[1].heading.as_deref(), Some("bus (2 of 2)"));
    for p in &six.panels {
        let mut colours: Vec<_> = p
            .lines
            .iter()
            .filter(|l| !l.style.line)
            .map(|l| l.style.colour)
            .collect();
        let n = colours.len();
        colours.sort_unstable();
        colours.dedup();
        assert_eq!(colours.len(), n, "colours repeat in {:?}", p.heading);
        assert!(p.lines.len() <= charts::MAX_LINES);
    }
    let history = history_figure();
    let labels: Vec<&str> = history.panels.iter().map(|p| p.y_label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "acceleration [m/s²]",
            "displacement [m]",
            "force [kN]",
            "angle [rad]"
        ]
    );
    assert_eq!(history.panels[1].references[0].y, vec![0.43, -0.43]);
    // Loads are drawn in kN, so 40 kN is 40 on its axis.
    let load = &history.panels[2].lines[0];
    assert!(load.points.iter().all(|p| p.1.abs() <= 40.0 + 1e-9));
}

#[test]
fn support_names_are_written_without_overlapping() {
    let figures = every_figure();
    let map = &figures.iter().find(|(n, _)| *n == "risk-map").unwrap().1;
    let layout = map.layout();
    let names = &layout.panels[0].mark_names;
    assert!(
        names.len() >= 20,
        "most of the 28 supports named: {}",
        names.len()
    );
    for (i, a) in names.iter().enumerate() {
        for b in &names[i + 1..] {
            if (a.1 - b.1).abs() < 1e-9 {
                let gap = (a.0 - b.0).abs();
                let half = (font::width(&a.2, layout::MARK_SIZE)
                    + font::width(&b.2, layout::MARK_SIZE))
                    / 2.0;
                assert!(gap >= half, "{} and {} overlap", a.2, b.2);
            }
        }
    }
    for n in names {
        assert!(
            n.1 < layout.panels[0].data.y,
            "{} is written over the data",
            n.2
        );
    }
}

#[test]
fn every_figure_rasterises_to_a_png_of_twice_its_size() {
    for (name, figure) in every_figure() {
        let layout = figure.layout();
        let png = figure.to_png().unwrap_or_else(|e| panic!("{name}: {e}"));
        let image = resvg::tiny_skia::Pixmap::decode_png(&png).unwrap();
        assert_eq!(image.width(), (layout.width * 2.0).ceil() as u32, "{name}");
        assert_eq!(
            image.height(),
            (layout.height * 2.0).ceil() as u32,
            "{name}"
        );
        // Text is drawn: the title's band is not blank.
        let dark = image
            .pixels()
            .iter()
            .take(image.width() as usize * 60)
            .filter(|p| p.red() < 128)
            .count();
        assert!(
            dark > 500,
            "{name}: the title was not drawn ({dark} dark pixels)"
        );
    }
}

#[test]
fn text_in_names_is_escaped() {
    let mut figure = history_figure();
    figure.title = "a <b> & \"c\"\u{0} d".into();
    let svg = figure.to_svg();
    assert!(svg.contains("a &lt;b&gt; &amp; &quot;c&quot;  d"));
    figure.to_png().unwrap();
}
