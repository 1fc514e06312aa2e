//! Rendering the report plots: a run's history (4 channels x 3 000 samples, two panels)
//! and an event's risk map (1 000 vehicles, 19 supports), as SVG text and as PNG
//! (resvg, the embedded font, 2x). `cargo bench --bench plots`; results in BENCHMARKS.md.

use criterion::{criterion_group, criterion_main, Criterion};
use quakedrive::operations::Section;
use quakedrive::plot::charts::{event_risk_map, VehicleMargin};
use quakedrive::plot::{history, Figure, RunContext, DEFAULT_HISTORY_CHANNELS};

fn history_figure() -> Figure {
    let t: Vec<f64> = (0..3000).map(|k| k as f64 * 0.01).collect();
    let channels: Vec<(String, Vec<f64>)> = DEFAULT_HISTORY_CHANNELS
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let f = 1.0 + i as f64;
            ((*n).to_owned(), t.iter().map(|t| (f * t).sin()).collect())
        })
        .collect();
    history(
        "bus at 20 m/s — example record on example viaduct (run 0)",
        &t,
        &channels,
        RunContext {
            window_s: Some((4.7, 9.7)),
            lane_limit_m: Some(0.43),
        },
    )
}

fn event_figure() -> Figure {
    let classes = ["car", "bus", "truck"];
    let vehicles: Vec<VehicleMargin> = (0..1000)
        .map(|i| VehicleMargin {
            class: classes[i % 3].to_owned(),
            chainage_at_peak_m: 1330.0 * i as f64 / 1000.0,
            margin_m: 0.6 * (i as f64 * 0.37).sin(),
        })
        .collect();
    let ends: Vec<f64> = (0..=18).map(|k| 1330.0 * k as f64 / 18.0).collect();
    let name = |k: usize| match k {
        0 => "A1".to_owned(),
        18 => "A2".to_owned(),
        k => format!("P{k}"),
    };
    let sections: Vec<Section> = (0..18)
        .map(|k| Section {
            name: format!("{}-{}", name(k), name(k + 1)),
            from_m: ends[k],
            to_m: ends[k + 1],
        })
        .collect();
    event_risk_map(
        "example viaduct: margin of its 1000 vehicles, advice closed — example record",
        &vehicles,
        &sections,
    )
}

fn plots(c: &mut Criterion) {
    let mut group = c.benchmark_group("plots");
    group.sample_size(20);
    for (name, figure) in [
        ("history", history_figure()),
        ("event_risk_map", event_figure()),
    ] {
        group.bench_function(format!("{name}/svg"), |b| b.iter(|| figure.to_svg().len()));
        group.bench_function(format!("{name}/png"), |b| {
            b.iter(|| figure.to_png().map(|p| p.len()).unwrap_or(0))
        });
    }
    group.finish();
}

criterion_group!(benches, plots);
criterion_main!(benches);
