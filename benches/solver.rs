//! Vehicle-steps per second of the solver core on the bundled example field: the scalar
//! solver one run at a time, and the batch solver at every instruction set this CPU has.
//!
//! `cargo bench --bench solver`; results are written down in BENCHMARKS.md.

use std::sync::atomic::AtomicBool;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use quakedrive::example::example_field;
use quakedrive::sim::batch::run_class;
use quakedrive::sim::{
    simulate, Origin, Preset, Scenario, SimdLevel, Simulation, SolverOptions, VehicleParams,
};

fn one_vehicle(c: &mut Criterion) {
    let field = example_field();
    let options = SolverOptions::default();
    let mut group = c.benchmark_group("one_vehicle");
    for preset in Preset::ALL {
        let scenario = Scenario::new(VehicleParams::preset(preset), Origin::ChainageM(0.0), 20.0);
        let steps = simulate(&field, &scenario, &options, None)
            .unwrap()
            .summary
            .steps as u64;
        group.throughput(Throughput::Elements(steps));
        group.bench_with_input(
            BenchmarkId::from_parameter(preset.name()),
            &scenario,
            |b, s| {
                b.iter(|| {
                    simulate(&field, s, &options, None)
                        .unwrap()
                        .summary
                        .max_lateral_displacement_window
                })
            },
        );
    }
    group.finish();
}

/// The paper's speed sweep for the three vehicles (3 x 16 runs), on one thread and on
/// every core.
fn batch(c: &mut Criterion) {
    let field = example_field();
    let options = SolverOptions::default();
    let scenarios: Vec<Scenario> = Preset::ALL
        .into_iter()
        .flat_map(|p| {
            (0..16).map(move |i| {
                Scenario::new(
                    VehicleParams::preset(p),
                    Origin::ChainageM(0.0),
                    2.0 * i as f64,
                )
            })
        })
        .collect();
    let steps: u64 = scenarios
        .iter()
        .map(|s| simulate(&field, s, &options, None).unwrap().summary.steps as u64)
        .sum();
    let mut group = c.benchmark_group("batch_48_runs");
    group.sample_size(10);
    group.throughput(Throughput::Elements(steps));
    group.bench_function("one_thread", |b| {
        b.iter(|| {
            scenarios
                .iter()
                .map(|s| {
                    simulate(&field, s, &options, None)
                        .unwrap()
                        .summary
                        .max_lateral_displacement_window
                        .value
                })
                .sum::<f64>()
        })
    });
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    group.bench_function(format!("{threads}_threads"), |b| {
        b.iter(|| {
            std::thread::scope(|scope| {
                let chunk = scenarios.len().div_ceil(threads);
                let handles: Vec<_> = scenarios
                    .chunks(chunk)
                    .map(|part| {
                        let field = &field;
                        let options = &options;
                        scope.spawn(move || {
                            part.iter()
                                .map(|s| {
                                    simulate(field, s, options, None)
                                        .unwrap()
                                        .summary
                                        .max_lateral_displacement_window
                                        .value
                                })
                                .sum::<f64>()
                        })
                    })
                    .collect();
                handles.into_iter().map(|h| h.join().unwrap()).sum::<f64>()
            })
        })
    });
    group.finish();
}

/// 64 trucks of one class, 12 s each at 10-16 m/s from chainages 0-63 m: the scalar
/// solver run by run, and the batch solver on one thread at each instruction set (the
/// set-up of each run, which the batch shares with the scalar solver, included).
fn lanes(c: &mut Criterion) {
    let field = example_field();
    let options = SolverOptions::default();
    let scenarios: Vec<Scenario> = (0..64)
        .map(|i| {
            let mut s = Scenario::new(
                VehicleParams::preset(Preset::Truck),
                Origin::ChainageM(i as f64),
                10.0 + 0.1 * i as f64,
            );
            s.duration_s = Some(12.0);
            s
        })
        .collect();
    let steps: u64 = scenarios
        .iter()
        .map(|s| simulate(&field, s, &options, None).unwrap().summary.steps as u64)
        .sum();
    let mut group = c.benchmark_group("lanes_64_trucks");
    group.sample_size(10);
    group.throughput(Throughput::Elements(steps));
    group.bench_function("scalar_solver", |b| {
        b.iter(|| {
            scenarios
                .iter()
                .map(|s| simulate(&field, s, &options, None).unwrap().summary.steps)
                .sum::<usize>()
        })
    });
    for level in SimdLevel::available() {
        if level == SimdLevel::Scalar {
            continue;
        }
        group.bench_function(format!("{}_{}_lanes", level.name(), level.lanes()), |b| {
            b.iter(|| {
                let mut queue = scenarios
                    .iter()
                    .enumerate()
                    .map(|(i, s)| (i, Simulation::new(&field, s, &options, None).unwrap()));
                let mut total = 0;
                run_class(level, &mut queue, &AtomicBool::new(false), &mut |_, s| {
                    total += s.steps
                });
                total
            })
        });
    }
    group.finish();
}

criterion_group!(benches, one_vehicle, batch, lanes);
criterion_main!(benches);
