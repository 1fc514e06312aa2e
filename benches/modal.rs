//! The deck response of a modal bridge model by modal superposition: 91 deck nodes, three
//! directions, 36 s at dt 0.01 s (3 601 steps), 400 modes — the size of the shared OpenSees
//! model of the paper's cable-stayed bridge, generated here (a bench cannot rely on the
//! shared data): shapes of sines along the deck, periods from 5 s to 0.022 s, Rayleigh-like
//! damping, a synthetic three-component record.
//!
//! Also the built-in viaduct model's eigen-solution (assembly, condensation, two dense
//! symmetric eigenproblems) at 300 deck nodes, and at the embedded default's 91.
//!
//! `cargo bench --bench modal`; results in BENCHMARKS.md.

use criterion::{criterion_group, criterion_main, Criterion};
use quakedrive::input::bridge::DeckNode;
use quakedrive::modal::{deck_response, Integrator, ModalModel, ModalOptions, Mode};

fn model(n_modes: usize, n_nodes: usize) -> ModalModel {
    let nodes = (0..n_nodes)
        .map(|j| DeckNode {
            id: format!("{}", j + 1),
            chainage_m: 1330.0 * j as f64 / (n_nodes - 1) as f64,
        })
        .collect();
    let modes = (0..n_modes)
        .map(|n| {
            let period_s = 5.0 * (0.022f64 / 5.0).powf(n as f64 / (n_modes - 1) as f64);
            let w = std::f64::consts::TAU / period_s;
            let shape = |d: usize| -> Vec<f64> {
                (0..n_nodes)
                    .map(|j| {
                        let x = j as f64 / (n_nodes - 1) as f64;
                        1e-4 * ((n + 1 + d) as f64 * std::f64::consts::PI * x).sin()
                    })
                    .collect()
            };
            Mode {
                period_s,
                damping_ratio: (0.0448 / (2.0 * w) + 0.00427 * w / 2.0).min(0.9),
                participation: [100.0 / (n + 1) as f64, 300.0 / (n + 1) as f64, 50.0],
                shape: [shape(0), shape(1), shape(2)],
                modal_mass_kg: None,
            }
        })
        .collect();
    ModalModel {
        nodes,
        modes,
        total_mass_kg: None,
        moving_mass_kg: None,
    }
}

fn record(samples: usize, dt: f64, phase: f64) -> Vec<f64> {
    (0..samples)
        .map(|k| {
            let t = k as f64 * dt;
            3.0 * (t / 3.0).min(1.0)
                * (-(t - 10.0).max(0.0) / 8.0).exp()
                * ((6.0 * t + phase).sin() + 0.5 * (17.0 * t).sin() + 0.2 * (61.0 * t).sin())
        })
        .collect()
}

fn deck_response_400_modes(c: &mut Criterion) {
    let model = model(400, 91);
    let (x, y, z) = (
        record(3601, 0.01, 0.0),
        record(3601, 0.01, 1.0),
        record(3601, 0.01, 2.0),
    );
    let mut group = c.benchmark_group("deck_response_91_nodes_36_s_400_modes");
    group.sample_size(20);
    for integrator in [Integrator::Exact, Integrator::NewmarkAverage] {
        let options = ModalOptions {
            integrator,
            ..Default::default()
        };
        group.bench_function(format!("{integrator:?}"), |b| {
            b.iter(|| {
                deck_response(&model, 0.01, [&x, &y, &z], &options)
                    .unwrap()
                    .n_steps
            })
        });
    }
    group.finish();
}

/// A viaduct of `spans` spans of 69 m on 25 m columns, cut into `per_span` elements each.
fn viaduct(spans: usize, per_span: usize) -> quakedrive::viaduct::ViaductSpec {
    let mut spec = quakedrive::example::viaduct::viaduct_spec();
    let column = spec.supports[1].clone();
    spec.spans_m = vec![69.0; spans];
    spec.supports = std::iter::once(quakedrive::viaduct::Support::ROLLER)
        .chain(std::iter::repeat_n(column, spans - 1))
        .chain(std::iter::once(quakedrive::viaduct::Support::ROLLER))
        .collect();
    spec.node_spacing_m = 69.0 / per_span as f64;
    spec
}

fn viaduct_eigen(c: &mut Criterion) {
    let mut group = c.benchmark_group("viaduct_eigen");
    group.sample_size(10);
    for (name, spec) in [
        ("300_nodes", viaduct(13, 23)),
        (
            "example_91_nodes",
            quakedrive::example::viaduct::viaduct_spec(),
        ),
    ] {
        let built = quakedrive::viaduct::build(&spec).unwrap();
        eprintln!(
            "{name}: {} deck nodes, {} DOF, {} modes kept",
            built.report.nodes, built.report.dofs, built.report.modes
        );
        group.bench_function(name, |b| {
            b.iter(|| quakedrive::viaduct::build(&spec).unwrap().report.modes)
        });
    }
    group.finish();
}

criterion_group!(benches, deck_response_400_modes, viaduct_eigen);
criterion_main!(benches);
