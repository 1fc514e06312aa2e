//! Mode shapes from OpenSees `Node` recorders of eigenvectors, one file per mode:
//!
//! ```text
//! recorder Node -file mode3.out -node 1 2 ... 91 -dof 1 2 3 "eigen 3"
//! ```
//!
//! written by `record` after `eigen N`. Each file holds rows of numbers (one per
//! `record`; the last is read), optionally a time column first (`-time`: a row of one
//! value more than the shapes make), then for each
//! node of the node table, in its order, its dofs: 3 (`-dof 1 2 3`), 4 (`1 2 3 4`, the
//! torsion ignored) or 6 (all). The vectors are OpenSees's, mass-normalised, as the
//! `modalProperties` report's participation factors assume. Which mode a file holds is
//! the last number of its name (`mode3.out`, `eigen_3.txt`), or, when the names carry
//! none, its place in the order given.

use std::collections::HashMap;

use super::bridge::DeckNode;
use super::InputError;
use crate::modal::Mode;

/// The numbers of one line, if every cell is one (a recorder's row, not a table's
/// header).
fn numbers(line: &str) -> Option<Vec<f64>> {
    let row: Option<Vec<f64>> = line
        .split_whitespace()
        .map(|c| c.parse::<f64>().ok())
        .collect();
    row.filter(|r| !r.is_empty())
}

/// Whether `text` is a recorder's output rather than a mode-shape table: its first
/// non-empty line is all numbers.
pub fn is_recorder_output(text: &str) -> bool {
    text.lines()
        .find(|l| !l.trim().is_empty())
        .and_then(numbers)
        .is_some()
}

/// The last number in a file name's stem (`mode12.out` → 12), if any.
fn mode_number(file: &str) -> Option<u64> {
    let name = file.rsplit(['/', '\\']).next().unwrap_or(file);
    let stem = name.split('.').next().unwrap_or(name);
    let end = stem.rfind(|c: char| c.is_ascii_digit())? + 1;
    let start = stem[..end]
        .rfind(|c: char| !c.is_ascii_digit())
        .map_or(0, |i| i + 1);
    stem[start..end].parse().ok()
}

/// One file's shape at the deck nodes, X, Y, Z.
fn read_one(file: &str, text: &str, nodes: &[DeckNode]) -> Result<[Vec<f64>; 3], InputError> {
    let (line_no, row) = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .last()
        .ok_or_else(|| InputError::in_file(file, "empty: expected a recorder's row of numbers"))?;
    let line_no = line_no + 1;
    let values: Vec<&str> = row.split_whitespace().collect();
    let n = nodes.len();
    let layout = [(0, 3), (1, 3), (0, 4), (1, 4), (0, 6), (1, 6)]
        .into_iter()
        .find(|&(time, dofs)| values.len() == time + dofs * n);
    let Some((time, dofs)) = layout else {
        return Err(InputError::at_line(
            file,
            line_no,
            format!(
                "{} values in the row: the node table's {n} nodes make {} with -dof 1 2 3, {} with 1 2 3 4 and {} with all six (one more with -time); record the node table's nodes, in its order",
                values.len(),
                3 * n,
                4 * n,
                6 * n
            ),
        ));
    };
    if time == 1 && !values[0].parse::<f64>().is_ok_and(|t| t >= 0.0) {
        return Err(InputError::at_line(
            file,
            line_no,
            format!(
                "{} values: read as a time (-time) then the shapes, but the first, `{}`, is not a time",
                values.len(),
                values[0]
            ),
        ));
    }
    let mut shape: [Vec<f64>; 3] = std::array::from_fn(|_| Vec::with_capacity(n));
    for (j, node) in nodes.iter().enumerate() {
        for (d, axis) in shape.iter_mut().enumerate() {
            let column = time + j * dofs + d;
            let cell = values[column];
            let value = cell.parse::<f64>().ok().filter(|v| v.is_finite());
            let Some(value) = value else {
                return Err(InputError::at_line(
                    file,
                    line_no,
                    format!(
                        "column {} (node `{}`, dof {}) = `{cell}` is not a finite number",
                        column + 1,
                        node.id,
                        d + 1
                    ),
                ));
            };
            axis.push(value);
        }
    }
    Ok(shape)
}

/// Fills the modes' shapes from one recorder file per mode. `mode_ids` are the modes'
/// ids in order (`"1"`, `"2"`, … in a `modalProperties` report).
///
/// # Errors
///
/// [`InputError`] naming the file: a row of the wrong length or with a value that is
/// not a number, a mode without a file, a file for a mode the modes do not have, two
/// files for one mode.
pub(super) fn fill_from_recorders(
    modes: &mut [Mode],
    mode_ids: &[String],
    modes_file: &str,
    files: &[(&str, &str)],
    nodes: &[DeckNode],
) -> Result<(), InputError> {
    let numbered: Option<Vec<u64>> = files.iter().map(|(f, _)| mode_number(f)).collect();
    let mut file_of: HashMap<usize, usize> = HashMap::new();
    match numbered {
        Some(numbers) => {
            let index: HashMap<&str, usize> = mode_ids
                .iter()
                .enumerate()
                .map(|(i, id)| (id.as_str(), i))
                .collect();
            for (f, number) in numbers.iter().enumerate() {
                let Some(&m) = index.get(number.to_string().as_str()) else {
                    return Err(InputError::in_file(
                        files[f].0,
                        format!(
                            "mode {number} (from the file's name) is not in {modes_file} ({} modes)",
                            mode_ids.len()
                        ),
                    ));
                };
                if let Some(other) = file_of.insert(m, f) {
                    return Err(InputError::in_file(
                        files[f].0,
                        format!("mode {number} again: {} holds it too", files[other].0),
                    ));
                }
            }
        }
        None => {
            if files.len() != mode_ids.len() {
                return Err(InputError::in_file(
                    files[0].0,
                    format!(
                        "{} recorder files for the {} modes of {modes_file}, and their names carry no mode numbers: give one file per mode, named by its number (mode1.out, ...) or in mode order",
                        files.len(),
                        mode_ids.len()
                    ),
                ));
            }
            file_of.extend((0..files.len()).map(|f| (f, f)));
        }
    }
    for (m, mode) in modes.iter_mut().enumerate() {
        let Some(&f) = file_of.get(&m) else {
            return Err(InputError::in_file(
                modes_file,
                format!(
                    "no recorder file for mode {}: give one `eigen N` recorder per mode",
                    mode_ids[m]
                ),
            ));
        };
        let (file, text) = files[f];
        mode.shape = read_one(file, text, nodes)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
