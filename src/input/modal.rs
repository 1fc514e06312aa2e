//! Readers of modal bridge models: the CSV layout (a modes table and a mode-shape table,
//! as the shared OpenSees export writes them) and JSON (a [`ModalModel`] as serde writes
//! it). docs/inputs.md documents both.
//!
//! `modes.csv`: a header, then one row per mode; columns by name (any order, others
//! ignored): `mode` (its number), `period_s` or `freq_hz`, `damping_ratio`, `gamma_x`,
//! `gamma_y`, `gamma_z`, and optionally `modal_mass_kg` (shapes not mass-normalised) and
//! `meff_ratio_x|y|z` (effective mass / total mass, from which the total mass follows).
//!
//! `mode_shapes.csv`: a header `mode,node_id,phi_x,phi_y,phi_z[,phi_rx]`, one row per mode
//! and deck node; every mode of the modes table at every node of the node table. Both
//! tables may separate their cells by whitespace instead of commas.

use std::collections::HashMap;

use super::bridge::DeckNode;
use super::InputError;
use crate::modal::{ModalModel, Mode};

/// Splits a line of these tables: commas, or else whitespace (what a Tcl `puts` loop
/// over `nodeEigenvector` prints); no quoting.
fn cells(line: &str) -> Vec<&str> {
    if line.contains(',') {
        line.split(',').map(str::trim).collect()
    } else {
        line.split_whitespace().collect()
    }
}

/// The header's columns by name.
fn header(text: &str, file: &str) -> Result<HashMap<String, usize>, InputError> {
    let first = text
        .lines()
        .next()
        .ok_or_else(|| InputError::in_file(file, "empty: expected a header line"))?;
    Ok(cells(first)
        .into_iter()
        .enumerate()
        .map(|(i, name)| (name.to_ascii_lowercase(), i))
        .collect())
}

fn number(
    row: &[&str],
    column: usize,
    name: &str,
    file: &str,
    line: usize,
) -> Result<f64, InputError> {
    let cell = row.get(column).ok_or_else(|| {
        InputError::at_line(
            file,
            line,
            format!("no `{name}` value ({} columns)", row.len()),
        )
    })?;
    cell.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| {
            InputError::at_line(
                file,
                line,
                format!("`{name}` = `{cell}` is not a finite number"),
            )
        })
}

/// A modal model from the CSV layout and the deck's node table (ids and chainages: the
/// node ids of the shapes table must be among them).
///
/// # Errors
///
/// [`InputError`] naming the file, the line and the column: a missing column, a number
/// that is not one, a mode or node unknown, missing or repeated; then whatever
/// [`ModalModel::validate`] finds (a damping ratio of 1 or more, a negative period).
pub fn read_modal_csv(
    modes_text: &str,
    modes_file: &str,
    shapes_text: &str,
    shapes_file: &str,
    nodes: Vec<DeckNode>,
) -> Result<ModalModel, InputError> {
    read_modal_csv_from(
        modes_text,
        modes_file,
        ShapeSource::Table(shapes_file, shapes_text),
        nodes,
    )
}

/// Where a modal model's shapes come from.
#[derive(Debug, Clone, Copy)]
pub enum ShapeSource<'a> {
    /// The mode-shape table `mode,node_id,phi_x,phi_y,phi_z` (file name, text).
    Table(&'a str, &'a str),
    /// One OpenSees `eigen N` Node recorder file per mode (file name, text each;
    /// [`super::eigen_recorder`]).
    Recorders(&'a [(&'a str, &'a str)]),
}

impl<'a> ShapeSource<'a> {
    /// The source that `files` (name, text) are: one table, or recorder outputs.
    ///
    /// # Errors
    ///
    /// No file, or a table among several files (a table holds every mode already).
    pub fn of_files(files: &'a [(&'a str, &'a str)]) -> Result<Self, InputError> {
        use super::eigen_recorder::is_recorder_output;
        match files {
            [] => Err(InputError::in_file(
                "shapes",
                "no mode shapes: give the mode-shape table, or one OpenSees `eigen N` recorder file per mode",
            )),
            [(file, text)] if !is_recorder_output(text) => Ok(ShapeSource::Table(file, text)),
            _ => match files.iter().find(|(_, text)| !is_recorder_output(text)) {
                Some((file, _)) => Err(InputError::at_line(
                    file,
                    1,
                    "a table among several shape files: give one mode-shape table, or only recorder files (rows of numbers, one file per mode)",
                )),
                None => Ok(ShapeSource::Recorders(files)),
            },
        }
    }
}

/// [`read_modal_csv`] with the shapes from a table or from OpenSees `eigen N` recorders.
///
/// # Errors
///
/// As [`read_modal_csv`], the shapes' as their source's reader finds them.
pub fn read_modal_csv_from(
    modes_text: &str,
    modes_file: &str,
    shapes: ShapeSource<'_>,
    nodes: Vec<DeckNode>,
) -> Result<ModalModel, InputError> {
    let columns = header(modes_text, modes_file)?;
    let need = |name: &str| {
        columns.get(name).copied().ok_or_else(|| {
            InputError::at_line(modes_file, 1, format!("no `{name}` column in the header"))
        })
    };
    let mode_col = need("mode")?;
    let period_col = columns.get("period_s").copied();
    let freq_col = columns.get("freq_hz").copied();
    if period_col.is_none() && freq_col.is_none() {
        return Err(InputError::at_line(
            modes_file,
            1,
            "no `period_s` (or `freq_hz`) column in the header",
        ));
    }
    let damping_col = need("damping_ratio")?;
    let gamma_cols = [need("gamma_x")?, need("gamma_y")?, need("gamma_z")?];
    let meff_cols =
        ["meff_ratio_x", "meff_ratio_y", "meff_ratio_z"].map(|n| columns.get(n).copied());
    let modal_mass_col = columns.get("modal_mass_kg").copied();

    let mut modes = Vec::new();
    let mut index_of: HashMap<String, usize> = HashMap::new();
    // (effective-mass ratio, Γ² / modal mass) of the mode and direction with the largest
    // ratio: the most accurate estimate of the total mass.
    let mut best_ratio: Option<(f64, f64)> = None;
    for (i, line) in modes_text.lines().enumerate().skip(1) {
        let line_no = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let row = cells(line);
        let id = row.get(mode_col).copied().unwrap_or_default().to_owned();
        if index_of.insert(id.clone(), modes.len()).is_some() {
            return Err(InputError::at_line(
                modes_file,
                line_no,
                format!("mode `{id}` appears twice"),
            ));
        }
        let period_s = match (period_col, freq_col) {
            (Some(c), _) => number(&row, c, "period_s", modes_file, line_no)?,
            (None, Some(c)) => 1.0 / number(&row, c, "freq_hz", modes_file, line_no)?,
            (None, None) => unreachable!("checked above"),
        };
        let damping_ratio = number(&row, damping_col, "damping_ratio", modes_file, line_no)?;
        let mut participation = [0.0; 3];
        for (d, &c) in gamma_cols.iter().enumerate() {
            participation[d] = number(
                &row,
                c,
                ["gamma_x", "gamma_y", "gamma_z"][d],
                modes_file,
                line_no,
            )?;
        }
        let modal_mass_kg = modal_mass_col
            .map(|c| number(&row, c, "modal_mass_kg", modes_file, line_no))
            .transpose()?;
        for (d, c) in meff_cols.iter().enumerate() {
            if let Some(c) = c {
                let ratio = number(&row, *c, "meff_ratio", modes_file, line_no)?;
                let gamma2 = participation[d].powi(2) / modal_mass_kg.unwrap_or(1.0);
                if ratio > best_ratio.map_or(0.0, |b| b.0) {
                    best_ratio = Some((ratio, gamma2));
                }
            }
        }
        modes.push(Mode {
            period_s,
            damping_ratio,
            participation,
            shape: std::array::from_fn(|_| vec![f64::NAN; nodes.len()]),
            modal_mass_kg,
        });
    }
    if modes.is_empty() {
        return Err(InputError::in_file(modes_file, "no modes after the header"));
    }

    fill_shapes(&mut modes, &index_of, modes_file, shapes, &nodes)?;
    let model = ModalModel {
        nodes,
        modes,
        total_mass_kg: best_ratio
            .filter(|b| b.0 > 0.0)
            .map(|(ratio, gamma2)| gamma2 / ratio),
        moving_mass_kg: None,
    };
    model
        .validate()
        .map_err(|e| InputError::in_file(modes_file, e.to_string()))?;
    Ok(model)
}

/// Fills the modes' shapes from their source: every mode of `index_of` (its id → index
/// in `modes`) at every deck node.
pub(super) fn fill_shapes(
    modes: &mut [Mode],
    index_of: &HashMap<String, usize>,
    modes_file: &str,
    shapes: ShapeSource<'_>,
    nodes: &[DeckNode],
) -> Result<(), InputError> {
    match shapes {
        ShapeSource::Table(file, text) => {
            fill_from_table(modes, index_of, modes_file, text, file, nodes)
        }
        ShapeSource::Recorders(files) => {
            let mut ids = vec![String::new(); modes.len()];
            for (id, &i) in index_of {
                ids[i].clone_from(id);
            }
            super::eigen_recorder::fill_from_recorders(modes, &ids, modes_file, files, nodes)
        }
    }
}

/// Fills the modes' shapes from a mode-shape table (`mode,node_id,phi_x,phi_y,phi_z`).
fn fill_from_table(
    modes: &mut [Mode],
    index_of: &HashMap<String, usize>,
    modes_file: &str,
    shapes_text: &str,
    shapes_file: &str,
    nodes: &[DeckNode],
) -> Result<(), InputError> {
    let columns = header(shapes_text, shapes_file)?;
    let need = |name: &str| {
        columns.get(name).copied().ok_or_else(|| {
            InputError::at_line(shapes_file, 1, format!("no `{name}` column in the header"))
        })
    };
    let (mode_col, node_col) = (need("mode")?, need("node_id")?);
    let phi_cols = [need("phi_x")?, need("phi_y")?, need("phi_z")?];
    let node_index: HashMap<&str, usize> = nodes
        .iter()
        .enumerate()
        .map(|(j, n)| (n.id.as_str(), j))
        .collect();
    for (i, line) in shapes_text.lines().enumerate().skip(1) {
        let line_no = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let row = cells(line);
        let mode_id = row.get(mode_col).copied().unwrap_or_default();
        let n = *index_of.get(mode_id).ok_or_else(|| {
            InputError::at_line(
                shapes_file,
                line_no,
                format!("mode `{mode_id}` is not in {modes_file}"),
            )
        })?;
        let node_id = row.get(node_col).copied().unwrap_or_default();
        let Some(&j) = node_index.get(node_id) else {
            return Err(InputError::at_line(
                shapes_file,
                line_no,
                format!(
                    "node `{node_id}` is not in the node table ({} deck nodes)",
                    nodes.len()
                ),
            ));
        };
        for (d, &c) in phi_cols.iter().enumerate() {
            let value = number(
                &row,
                c,
                ["phi_x", "phi_y", "phi_z"][d],
                shapes_file,
                line_no,
            )?;
            let slot = &mut modes[n].shape[d][j];
            if !slot.is_nan() {
                return Err(InputError::at_line(
                    shapes_file,
                    line_no,
                    format!("mode `{mode_id}` at node `{node_id}` appears twice"),
                ));
            }
            *slot = value;
        }
    }
    let ids: Vec<&String> = {
        let mut by_index: Vec<(&String, &usize)> = index_of.iter().collect();
        by_index.sort_by_key(|(_, i)| **i);
        by_index.into_iter().map(|(id, _)| id).collect()
    };
    for (n, mode) in modes.iter().enumerate() {
        if let Some(j) = mode.shape[0].iter().position(|v| v.is_nan()) {
            return Err(InputError::in_file(
                shapes_file,
                format!(
                    "no shape of mode `{}` at node `{}`: give every mode at every deck node",
                    ids[n], nodes[j].id
                ),
            ));
        }
    }
    Ok(())
}

/// A modal model from JSON: `{"nodes": [{"id", "chainage_m"}], "modes": [{"period_s",
/// "damping_ratio", "participation": [x, y, z], "shape": [[x...], [y...], [z...]],
/// "modal_mass_kg"?}], "total_mass_kg"?, "moving_mass_kg"?: [x, y, z]}`.
///
/// # Errors
///
/// [`InputError`] with serde's line and column, or what [`ModalModel::validate`] finds.
pub fn read_modal_json(text: &str, file: &str) -> Result<ModalModel, InputError> {
    let model: ModalModel = serde_json::from_str(text)
        .map_err(|e| InputError::at_line(file, e.line(), format!("column {}: {e}", e.column())))?;
    model
        .validate()
        .map_err(|e| InputError::in_file(file, e.to_string()))?;
    Ok(model)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nodes() -> Vec<DeckNode> {
        (0..3)
            .map(|j| DeckNode {
                id: format!("{}", j + 1),
                chainage_m: 10.0 * j as f64,
            })
            .collect()
    }

    const MODES: &str = "mode,period_s,freq_hz,damping_ratio,gamma_x,gamma_y,gamma_z,meff_ratio_x,meff_ratio_y,meff_ratio_z,type\n\
        1,2.0,0.5,0.02,0,100,0,0,0.5,0,lateral\n\
        2,1.0,1.0,0.03,0,0,50,0,0,0.125,vertical\n";

    fn shapes() -> String {
        let mut s = String::from("mode,node_id,phi_x,phi_y,phi_z,phi_rx\n");
        for mode in 1..=2 {
            for node in 1..=3 {
                s.push_str(&format!(
                    "{mode},{node},0,{},{},0\n",
                    0.01 * node as f64,
                    0.02 * mode as f64
                ));
            }
        }
        s
    }

    #[test]
    fn the_csv_layout_reads_with_the_total_mass_from_the_ratios() {
        let model = read_modal_csv(MODES, "modes.csv", &shapes(), "shapes.csv", nodes()).unwrap();
        assert_eq!(model.modes.len(), 2);
        assert_eq!(model.modes[1].period_s, 1.0);
        assert_eq!(model.modes[0].shape[1], vec![0.01, 0.02, 0.03]);
        // Γ² / ratio = 100² / 0.5.
        assert_eq!(model.total_mass_kg, Some(20_000.0));
        let json = serde_json::to_string(&model).unwrap();
        assert_eq!(read_modal_json(&json, "model.json").unwrap(), model);
        // The same tables separated by whitespace, as a Tcl loop prints them.
        let spaced = |t: &str| t.replace(',', "  ");
        let again = read_modal_csv(
            &spaced(MODES),
            "modes.txt",
            &spaced(&shapes()),
            "shapes.txt",
            nodes(),
        )
        .unwrap();
        assert_eq!(again, model);
    }

    #[test]
    fn bad_tables_name_the_file_line_and_value() {
        let e = read_modal_csv(
            &MODES.replace("0.03", "abc"),
            "modes.csv",
            &shapes(),
            "s.csv",
            nodes(),
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            "modes.csv, line 3: `damping_ratio` = `abc` is not a finite number"
        );
        let e = read_modal_csv(
            MODES,
            "modes.csv",
            &shapes().replace("2,3,0", "2,9,0"),
            "s.csv",
            nodes(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("s.csv, line 7: node `9` is not in the node table"),
            "{e}"
        );
        let short: String = shapes().lines().take(6).map(|l| format!("{l}\n")).collect();
        let e = read_modal_csv(MODES, "modes.csv", &short, "s.csv", nodes())
            .unwrap_err()
            .to_string();
        assert!(e.contains("no shape of mode `2` at node `3`"), "{e}");
        let e = read_modal_csv(
            &MODES.replace("0.02,0,100", "-0.5,0,100"),
            "modes.csv",
            &shapes(),
            "s.csv",
            nodes(),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("mode 1: damping_ratio"), "{e}");
    }
}
