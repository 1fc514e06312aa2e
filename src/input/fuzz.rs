//! Deterministic no-panic fuzzing of the readers: a valid input cut short at many points,
//! and copies of it with a few bytes replaced, inserted or removed. Every reader must
//! answer such input with an error (or a value), never a panic: behind the service, a
//! panic would be a 500 instead of a message naming the line.
//!
//! The helpers are shared by the readers' tests: this module's own tests cover the deck
//! response and modal readers; `motion`, `modal_report` and `viaduct` use the generator
//! for their formats and specs.

/// A small deterministic generator: the fuzz must be reproducible.
pub(crate) struct XorShift(pub u64);

impl XorShift {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Bytes that matter to the parsers, for mutations.
pub(crate) const INTERESTING: &[u8] =
    b"0123456789.-+eEdD \t\n\r,;#%:=()[]{}\"NaNinf\x1a\xff\xfe\xef";

/// `head` with one to eight bytes replaced, inserted or removed.
pub(crate) fn mutate(head: &[u8], rng: &mut XorShift) -> Vec<u8> {
    let mut bytes = head.to_vec();
    for _ in 0..1 + rng.below(8) {
        let at = rng.below(bytes.len());
        let b = INTERESTING[rng.below(INTERESTING.len())];
        match rng.below(3) {
            0 if !bytes.is_empty() => bytes[at] = b,
            1 => bytes.insert(at.min(bytes.len()), b),
            _ if !bytes.is_empty() => {
                bytes.remove(at);
            }
            _ => {}
        }
    }
    bytes
}

/// `valid` cut at every 7th byte of its first 600 and at 20 points of the rest, and a
/// number of mutated copies: text, as the readers take it (invalid UTF-8 replaced, as
/// the service has already refused it by then).
pub(crate) fn variants(valid: &str, mutations: usize, rng: &mut XorShift) -> Vec<String> {
    let bytes = valid.as_bytes();
    let mut cuts: Vec<usize> = (0..bytes.len().min(600)).step_by(7).collect();
    cuts.extend((1..=20).map(|k| bytes.len() * k / 20));
    let mut out: Vec<String> = cuts
        .into_iter()
        .map(|cut| String::from_utf8_lossy(&bytes[..cut]).into_owned())
        .collect();
    out.extend((0..mutations).map(|_| String::from_utf8_lossy(&mutate(bytes, rng)).into_owned()));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::bridge::files::{read_deck_files, DeckFileOptions, DeckFormat, NamedText};
    use crate::input::bridge::{write_json, write_node_table, DeckNode, DeckRecording};
    use crate::input::modal::{read_modal_csv, read_modal_json};

    fn nodes() -> Vec<DeckNode> {
        (0..4)
            .map(|j| DeckNode {
                id: format!("{}", j + 1),
                chainage_m: 12.5 * j as f64,
            })
            .collect()
    }

    /// Rows `time a1 a2 a3 a4` of one direction, as a `-time` Node recorder writes them.
    fn recorder_text(direction: usize) -> String {
        (0..12)
            .map(|k| {
                let t = 0.01 * k as f64;
                let values: Vec<String> = (0..4)
                    .map(|j| format!("{:.6}", (t * (j + direction + 1) as f64).sin()))
                    .collect();
                format!("{t:.2} {}\n", values.join(" "))
            })
            .collect()
    }

    fn wide_csv() -> String {
        let mut s = String::from("time");
        for j in 1..=4 {
            s.push_str(&format!(",{j}_x,{j}_y,{j}_z"));
        }
        s.push('\n');
        for k in 0..10 {
            s.push_str(&format!("{:.2}", 0.02 * k as f64));
            for v in 0..12 {
                s.push_str(&format!(",{:.4}", 0.1 * (k * v) as f64 - 0.3));
            }
            s.push('\n');
        }
        s
    }

    fn recording() -> DeckRecording {
        let nodes = nodes();
        let text = recorder_text(1);
        let table = write_node_table(&nodes);
        read_deck_files(
            Some(NamedText {
                name: "nodes.csv",
                text: &table,
            }),
            &[NamedText {
                name: "deck_accel_Y.out",
                text: &text,
            }],
            &DeckFileOptions {
                format: Some(DeckFormat::Opensees),
                recorders: vec![
                    "recorder Node -file deck_accel_Y.out -time -timeSeries 2 -node 1 2 3 4 -dof 2 accel"
                        .into(),
                ],
                ..DeckFileOptions::default()
            },
        )
        .expect("the valid input reads")
    }

    /// Reads `responses` (with `table`) in `format`, the recorder commands given and not;
    /// whether the last read succeeded. The fuzz asserts only that nothing panics.
    fn read_deck(
        table: &str,
        responses: &[(&str, &str)],
        format: DeckFormat,
        commands: &[&str],
    ) -> bool {
        let responses: Vec<NamedText<'_>> = responses
            .iter()
            .map(|&(name, text)| NamedText { name, text })
            .collect();
        let mut read = false;
        for recorders in [vec![], commands.iter().map(|c| c.to_string()).collect()] {
            read = read_deck_files(
                Some(NamedText {
                    name: "nodes.csv",
                    text: table,
                }),
                &responses,
                &DeckFileOptions {
                    format: Some(format),
                    recorders,
                    relative: false,
                    units: None,
                },
            )
            .is_ok();
        }
        read
    }

    #[test]
    fn deck_response_readers_never_panic() {
        let mut rng = XorShift(0x2545_F491_4F6C_DD1D);
        let table = write_node_table(&nodes());
        let command_x =
            "recorder Node -file deck_accel_X.out -time -timeSeries 1 -node 1 2 3 4 -dof 1 accel";
        let command =
            "recorder Node -file deck_accel_Y.out -time -timeSeries 2 -node 1 2 3 4 -dof 2 accel";
        let (x, y) = (recorder_text(0), recorder_text(1));
        let json = write_json(&recording());
        // The fuzz starts from inputs that read.
        let both = [
            ("deck_accel_X.out", x.as_str()),
            ("deck_accel_Y.out", y.as_str()),
        ];
        assert!(read_deck(
            &table,
            &both,
            DeckFormat::Opensees,
            &[command_x, command]
        ));
        assert!(read_deck(
            &table,
            &[("deck.csv", &wide_csv())],
            DeckFormat::Csv,
            &[]
        ));
        assert!(read_deck(
            &table,
            &[("deck.json", &json)],
            DeckFormat::Json,
            &[]
        ));
        for bad_table in variants(&table, 40, &mut rng) {
            read_deck(
                &bad_table,
                &[("deck_accel_X.out", &x), ("deck_accel_Y.out", &y)],
                DeckFormat::Opensees,
                &[command_x, command],
            );
        }
        for bad in variants(&y, 60, &mut rng) {
            read_deck(
                &table,
                &[("deck_accel_X.out", &x), ("deck_accel_Y.out", &bad)],
                DeckFormat::Opensees,
                &[command_x, command],
            );
        }
        for bad_command in variants(command, 60, &mut rng) {
            read_deck(
                &table,
                &[("deck_accel_Y.out", &y)],
                DeckFormat::Opensees,
                &[&bad_command],
            );
        }
        for bad in variants(&wide_csv(), 60, &mut rng) {
            read_deck(&table, &[("deck.csv", &bad)], DeckFormat::Csv, &[]);
        }
        for bad in variants(&json, 80, &mut rng) {
            read_deck(&table, &[("deck.json", &bad)], DeckFormat::Json, &[]);
        }
        for garbage in (0..100).map(|_| {
            let len = rng.below(400);
            let bytes: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
            String::from_utf8_lossy(&bytes).into_owned()
        }) {
            for format in [DeckFormat::Opensees, DeckFormat::Csv, DeckFormat::Json] {
                read_deck(&garbage, &[("deck.out", &garbage)], format, &[&garbage]);
            }
        }
    }

    const MODES: &str = "mode,period_s,freq_hz,damping_ratio,gamma_x,gamma_y,gamma_z,meff_ratio_x,meff_ratio_y,meff_ratio_z,type\n\
        1,2.0,0.5,0.02,0,100,0,0,0.5,0,lateral\n\
        2,1.0,1.0,0.03,0,0,50,0,0,0.125,vertical\n\
        3,0.5,2.0,0.04,30,0,0,0.045,0,0,longitudinal\n";

    fn shapes() -> String {
        let mut s = String::from("mode,node_id,phi_x,phi_y,phi_z,phi_rx\n");
        for mode in 1..=3 {
            for node in 1..=4 {
                s.push_str(&format!(
                    "{mode},{node},{},{},{},0.001\n",
                    0.005 * mode as f64,
                    0.01 * node as f64,
                    0.02 * mode as f64
                ));
            }
        }
        s
    }

    #[test]
    fn modal_model_readers_never_panic() {
        let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
        let shapes = shapes();
        let model = read_modal_csv(MODES, "modes.csv", &shapes, "shapes.csv", nodes())
            .expect("the valid tables read");
        for bad in variants(MODES, 80, &mut rng) {
            let _ = read_modal_csv(&bad, "modes.csv", &shapes, "shapes.csv", nodes());
        }
        for bad in variants(&shapes, 80, &mut rng) {
            let _ = read_modal_csv(MODES, "modes.csv", &bad, "shapes.csv", nodes());
        }
        let json = serde_json::to_string_pretty(&model).unwrap();
        assert!(read_modal_json(&json, "model.json").is_ok());
        for bad in variants(&json, 150, &mut rng) {
            let _ = read_modal_json(&bad, "model.json");
        }
        // Numbers a mutation rarely makes: zero, huge, tiny, negative periods and masses.
        for (from, to) in [
            ("2.0,0.5", "0,0"),
            ("2.0,0.5", "1e308,1e-308"),
            ("0.02", "-0.5"),
            ("100", "1e308"),
            ("0.5,0", "0,0"),
            ("0.125", "1e-320"),
        ] {
            let _ = read_modal_csv(
                &MODES.replacen(from, to, 1),
                "modes.csv",
                &shapes,
                "shapes.csv",
                nodes(),
            );
        }
    }
}
