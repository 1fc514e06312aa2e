//! Reading deck responses: the shared 91-node OpenSees output of the paper's bridge
//! (three files of 3619 rows x 92 columns) when `../shared` is present, and always a file
//! of the same shape written from the bundled example.
//!
//! `cargo bench --bench readers`; results are written down in BENCHMARKS.md.

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use quakedrive::example::{example_chainages_m, example_field};
use quakedrive::input::bridge::{
    read_node_table, read_opensees, DeckNode, OpenSeesFile, OpenSeesOptions, RecorderLayout,
};

fn layout(nodes: &[DeckNode], dof: u8) -> RecorderLayout {
    let mut l = RecorderLayout::explicit(
        nodes.iter().map(|n| n.id.clone()).collect(),
        vec![dof],
        true,
    );
    l.time_series = Some(vec![1]);
    l
}

fn bench_files(c: &mut Criterion, name: &str, nodes: &[DeckNode], texts: &[String; 3]) {
    let bytes: usize = texts.iter().map(String::len).sum();
    let mut group = c.benchmark_group("read_opensees");
    group.sample_size(20);
    group.throughput(Throughput::Bytes(bytes as u64));
    group.bench_function(name, |b| {
        b.iter(|| {
            let files: Vec<OpenSeesFile> = texts
                .iter()
                .zip(1u8..)
                .map(|(t, dof)| OpenSeesFile::new(t, "deck.out", layout(nodes, dof)))
                .collect();
            read_opensees(&files, nodes, &OpenSeesOptions::default())
                .unwrap()
                .n_steps
        })
    });
    group.finish();
}

fn readers(c: &mut Criterion) {
    // The same shape from the bundled example: 91 nodes, 3001 rows, 6 significant digits.
    let field = example_field();
    let deck = field.deck().unwrap();
    let nodes: Vec<DeckNode> = example_chainages_m()
        .iter()
        .enumerate()
        .map(|(i, &x)| DeckNode {
            id: (i + 1).to_string(),
            chainage_m: x,
        })
        .collect();
    let texts: [String; 3] = std::array::from_fn(|axis| {
        let mut s = String::new();
        for k in 0..deck.n_steps() {
            let t = k as f64 * deck.dt_s();
            s.push_str(&format!("{t:.6e}"));
            for n in &nodes {
                s.push_str(&format!(" {:.5e}", deck.sample(n.chainage_m, t)[axis]));
            }
            s.push('\n');
        }
        s
    });
    bench_files(c, "example_91_nodes_3001_rows", &nodes, &texts);

    let shared =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/bridges/cable-stayed-1330");
    if shared.is_dir() {
        let nodes = read_node_table(
            &std::fs::read_to_string(shared.join("nodes.csv")).unwrap(),
            "nodes.csv",
        )
        .unwrap();
        let texts: [String; 3] = std::array::from_fn(|i| {
            std::fs::read_to_string(
                shared.join(format!("run_XYZ/deck_accel_{}.out", ["X", "Y", "Z"][i])),
            )
            .unwrap()
        });
        bench_files(c, "shared_cable_stayed_run_xyz", &nodes, &texts);
    } else {
        eprintln!("skipping the shared files: ../shared/data/bridges not found");
    }
}

criterion_group!(benches, readers);
criterion_main!(benches);
