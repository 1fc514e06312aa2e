//! The bundled example as the files a user of other programs has: a three-component
//! record in PEER AT2 format, a node table, OpenSees `Node` recorder output of the deck,
//! a viaduct spec, a study file and a vehicle file — what `quakedrive example-files DIR`
//! writes so that every command of the README runs as written. Pure: the file names and
//! their text.

use super::viaduct::viaduct_spec;
use super::{example_chainages_m, example_deck_response, example_ground_motion};
use crate::measures::STANDARD_GRAVITY_M_S2;

/// The record's components as AT2 files: deck X, Y and Z, named as a strong-motion
/// database names a station's components (000, 090, UP).
pub const RECORD_FILES: [&str; 3] = ["EXAMPLE000.AT2", "EXAMPLE090.AT2", "EXAMPLE-UP.AT2"];

/// One component in PEER's AT2 layout: four header lines, then five values a line in g.
fn at2(component: &str, accel_m_s2: &[f64], dt_s: f64) -> String {
    let mut out = format!(
        "PEER NGA STRONG MOTION DATABASE RECORD\n\
         quakedrive example earthquake (synthetic), quakedrive example station, {component}\n\
         ACCELERATION TIME SERIES IN UNITS OF G\n\
         NPTS= {:>6}, DT= {dt_s:>8.4} SEC\n",
        accel_m_s2.len()
    );
    for chunk in accel_m_s2.chunks(5) {
        for a in chunk {
            out.push_str(&format!("{:>16.7E}", a / STANDARD_GRAVITY_M_S2));
        }
        out.push('\n');
    }
    out
}

/// One direction of the deck as OpenSees writes `recorder Node -file F -time -node ...
/// -dof D accel` under a `-timeSeries` (absolute accelerations): the time, then one
/// value per node, a line per step.
fn recorder(times_s: &[f64], values: impl Fn(usize, usize) -> f64, nodes: usize) -> String {
    let mut out = String::with_capacity(times_s.len() * nodes * 14);
    for (k, t) in times_s.iter().enumerate() {
        out.push_str(&format!("{t:.2}"));
        for n in 0..nodes {
            out.push_str(&format!(" {:.6e}", values(k, n)));
        }
        out.push('\n');
    }
    out
}

/// Every example file: (name, text).
pub fn example_files() -> Result<Vec<(String, String)>, String> {
    let ground = example_ground_motion();
    let dt = ground.dt_s();
    let mut files = Vec::new();
    for (axis, name) in RECORD_FILES.iter().enumerate() {
        let component = ["000", "090", "UP"][axis];
        files.push((
            (*name).to_owned(),
            at2(component, ground.component(axis), dt),
        ));
    }
    let chainage = example_chainages_m();
    let mut table = String::from("node_id,x_m\n");
    for (i, x) in chainage.iter().enumerate() {
        table.push_str(&format!("{},{x}\n", i + 1));
    }
    files.push(("nodes.csv".to_owned(), table));
    let deck = example_deck_response(&ground).map_err(|e| e.to_string())?;
    let times: Vec<f64> = (0..deck.n_steps())
        .map(|k| k as f64 * deck.dt_s())
        .collect();
    for (axis, d) in ["X", "Y", "Z"].iter().enumerate() {
        files.push((
            format!("deck_accel_{d}.out"),
            recorder(
                &times,
                |k, n| deck.node_accel_m_s2(n, k).map_or(f64::NAN, |a| a[axis]),
                deck.n_nodes(),
            ),
        ));
    }
    let spec = serde_json::to_string_pretty(&viaduct_spec()).map_err(|e| e.to_string())?;
    files.push(("viaduct.json".to_owned(), spec + "\n"));
    files.push((
        "fig6.json".to_owned(),
        "{\"paper\": \"fig6\", \"duration_s\": 15}\n".to_owned(),
    ));
    files.push((
        "heavy-bus.json".to_owned(),
        "{\"name\": \"heavy-bus\", \"base\": \"bus\", \"params\": {\"body_mass_kg\": 15000}}\n"
            .to_owned(),
    ));
    files.push(("README.txt".to_owned(), README.to_owned()));
    Ok(files)
}

const README: &str = "\
quakedrive's bundled example as files (written by `quakedrive example-files`; synthetic,
made by quakedrive's own code, not a record of any real earthquake or bridge):

EXAMPLE000.AT2, EXAMPLE090.AT2, EXAMPLE-UP.AT2
    the example earthquake's three components (deck X, Y, Z) in PEER AT2 format, in g,
    30 s at 0.01 s; horizontal PGA 3.0 m/s2
nodes.csv
    the example bridge's 91 deck nodes: node_id,x_m (chainage, 0 to 1330 m)
deck_accel_X.out, deck_accel_Y.out, deck_accel_Z.out
    the deck's absolute accelerations [m/s2] under that earthquake, as OpenSees writes
    `recorder Node -file deck_accel_X.out -time -timeSeries 1 -node 1 ... 91 -dof 1 accel`
viaduct.json
    the embedded default viaduct's spec (18 spans, 1330 m) for `quakedrive viaduct`
fig6.json
    the paper's Fig. 6 study for `quakedrive study`
heavy-bus.json
    a vehicle: the bus preset with a 15 t body, for `--vehicle` and POST /v1/vehicles
";
