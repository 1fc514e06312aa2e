//! OpenSees' own modal output: the report `modalProperties -file REPORT` writes (periods,
//! total and free masses, participation factors and masses per mode) with the mode
//! shapes at the deck nodes as a table (`mode,node_id,phi_x,phi_y,phi_z`, what a
//! `nodeEigenvector` loop prints) and the deck node table. The report gives no damping:
//! the caller says it ([`ModalDamping`]).
//!
//! OpenSees defines MPF_ij = φ_iᵀ M T_j / gm_i and MPM_ij = (φ_iᵀ M T_j)² / gm_i with gm_i
//! = φ_iᵀ M φ_i, so gm_i = MPM_ij / MPF_ij²: 1 for its default mass-normalised
//! eigenvectors, otherwise (`-unorm`) the modal mass, with L = MPF · gm.

use std::collections::HashMap;

use super::bridge::DeckNode;
use super::modal::{fill_shapes, ShapeSource};
use super::InputError;
use crate::modal::{ModalModel, Mode};

/// The first line of a `modalProperties` report.
pub const REPORT_TITLE: &str = "# MODAL ANALYSIS REPORT";

/// Whether `text` is a `modalProperties` report.
pub fn is_modal_report(text: &str) -> bool {
    text.trim_start().starts_with(REPORT_TITLE)
}

/// The damping of the modes, which the report does not hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ModalDamping {
    /// The same ratio for every mode.
    Ratio(f64),
    /// Rayleigh damping C = a0 M + a1 K, as the FE model used: ζ = a0/(2ω) + a1 ω/2.
    Rayleigh {
        /// Mass-proportional coefficient [1/s].
        a0: f64,
        /// Stiffness-proportional coefficient [s].
        a1: f64,
    },
}

impl ModalDamping {
    /// The damping ratio of a mode of circular frequency `omega` [rad/s].
    pub fn ratio(&self, omega: f64) -> f64 {
        match *self {
            ModalDamping::Ratio(z) => z,
            ModalDamping::Rayleigh { a0, a1 } => a0 / (2.0 * omega) + a1 * omega / 2.0,
        }
    }
}

/// The damping a user gives beside a report: a ratio, or Rayleigh's `a0,a1`; one of the
/// two (`None` when neither is given).
///
/// # Errors
///
/// Both given, a ratio outside [0, 1), or coefficients that are not two numbers ≥ 0.
pub fn damping_from(
    ratio: Option<f64>,
    rayleigh: Option<&str>,
) -> Result<Option<ModalDamping>, String> {
    match (ratio, rayleigh) {
        (Some(_), Some(_)) => Err("give a damping ratio or Rayleigh coefficients, not both".into()),
        (Some(z), None) => crate::bounds::DAMPING_RATIO
            .check("damping_ratio", z)
            .map(|z| Some(ModalDamping::Ratio(z)))
            .map_err(|e| format!("{e} (a fraction of critical, not per cent)")),
        (None, Some(text)) => {
            let values: Vec<f64> = text
                .split(',')
                .filter_map(|v| v.trim().parse().ok())
                .collect();
            match values[..] {
                [a0, a1] if a0 >= 0.0 && a1 >= 0.0 && a0.is_finite() && a1.is_finite() => {
                    Ok(Some(ModalDamping::Rayleigh { a0, a1 }))
                }
                _ => Err(format!("Rayleigh `{text}`: give `a0,a1` (C = a0 M + a1 K), two numbers >= 0, as the FE model's `rayleigh` command")),
            }
        }
        (None, None) => Ok(None),
    }
}

/// One section of the report: its title and its rows by column name.
struct Section {
    line: usize,
    columns: Vec<String>,
    rows: Vec<(usize, Vec<f64>)>,
}

/// The report's sections by title (`EIGENVALUE ANALYSIS`, ...). A section is a line
/// `* N. TITLE:`, comment lines (`#`, the last before the `# ---` rule naming the
/// columns) and rows of numbers.
fn sections(text: &str, file: &str) -> Result<HashMap<String, Section>, InputError> {
    let mut out: HashMap<String, Section> = HashMap::new();
    let mut current: Option<String> = None;
    let mut last_comment = String::new();
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let t = line.trim();
        if let Some(title) = t.strip_prefix('*') {
            let title = title
                .trim()
                .trim_start_matches(|c: char| c.is_ascii_digit() || c == '.')
                .trim()
                .trim_end_matches(':')
                .to_ascii_uppercase();
            out.insert(
                title.clone(),
                Section {
                    line: line_no,
                    columns: Vec::new(),
                    rows: Vec::new(),
                },
            );
            current = Some(title);
            continue;
        }
        let Some(section) = current.as_ref().and_then(|c| out.get_mut(c)) else {
            continue;
        };
        if let Some(comment) = t.strip_prefix('#') {
            if comment.trim_start().starts_with("---") {
                section.columns = last_comment
                    .split_whitespace()
                    .map(str::to_ascii_uppercase)
                    .collect();
            }
            last_comment = comment.to_owned();
            continue;
        }
        if t.is_empty() {
            continue;
        }
        let values = t
            .split_whitespace()
            .map(|v| {
                v.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| {
                        InputError::at_line(file, line_no, format!("`{v}` is not a finite number"))
                    })
            })
            .collect::<Result<Vec<f64>, _>>()?;
        section.rows.push((line_no, values));
    }
    Ok(out)
}

impl Section {
    fn column(&self, name: &str, title: &str, file: &str) -> Result<usize, InputError> {
        self.columns.iter().position(|c| c == name).ok_or_else(|| {
            InputError::at_line(
                file,
                self.line,
                format!(
                    "{title}: no `{name}` column (columns: {})",
                    self.columns.join(" ")
                ),
            )
        })
    }

    fn value(&self, row: &(usize, Vec<f64>), column: usize, file: &str) -> Result<f64, InputError> {
        row.1.get(column).copied().ok_or_else(|| {
            InputError::at_line(
                file,
                row.0,
                format!("{} values, expected {}", row.1.len(), self.columns.len()),
            )
        })
    }

    /// Rows keyed by their first value (the mode number).
    fn by_mode(&self, file: &str) -> Result<HashMap<i64, &(usize, Vec<f64>)>, InputError> {
        let mut rows = HashMap::new();
        for row in &self.rows {
            let mode = row.1.first().copied().unwrap_or(f64::NAN);
            if mode.fract() != 0.0 || rows.insert(mode as i64, row).is_some() {
                return Err(InputError::at_line(
                    file,
                    row.0,
                    format!("mode `{mode}` is not a new mode number"),
                ));
            }
        }
        Ok(rows)
    }
}

/// A modal model from a `modalProperties` report, the mode-shape table and the node table.
/// Axes as the deck's: X along it, Y lateral, Z up (a 3D model).
///
/// # Errors
///
/// [`InputError`] naming the file and line: a section or column missing, a 2D model, a
/// value that is not a number, a mode without participation factors; then the shape
/// table's problems, then [`ModalModel::validate`]'s.
pub fn read_modal_report(
    report_text: &str,
    report_file: &str,
    shapes_text: &str,
    shapes_file: &str,
    nodes: Vec<DeckNode>,
    damping: ModalDamping,
) -> Result<ModalModel, InputError> {
    read_modal_report_from(
        report_text,
        report_file,
        ShapeSource::Table(shapes_file, shapes_text),
        nodes,
        damping,
    )
}

/// [`read_modal_report`] with the shapes from a table or from OpenSees `eigen N`
/// recorders ([`ShapeSource`]).
///
/// # Errors
///
/// As [`read_modal_report`], the shapes' as their source's reader finds them.
pub fn read_modal_report_from(
    report_text: &str,
    report_file: &str,
    shapes: ShapeSource<'_>,
    nodes: Vec<DeckNode>,
    damping: ModalDamping,
) -> Result<ModalModel, InputError> {
    if !is_modal_report(report_text) {
        return Err(InputError::at_line(
            report_file,
            1,
            format!("not a modalProperties report: it starts `{REPORT_TITLE}`"),
        ));
    }
    let all = sections(report_text, report_file)?;
    let get = |title: &str| {
        all.get(title).ok_or_else(|| {
            InputError::in_file(
                report_file,
                format!("no `{title}` section: write the report with `modalProperties -file FILE`"),
            )
        })
    };
    let size = get("DOMAIN SIZE")?;
    let dimension = size.rows.first().and_then(|r| r.1.first()).copied();
    if dimension != Some(3.0) {
        return Err(InputError::at_line(
            report_file,
            size.line,
            format!("DOMAIN SIZE {}: a deck needs the report of a 3D model (X along the deck, Y lateral, Z up)",
                dimension.map_or("missing".to_owned(), |d| d.to_string())),
        ));
    }
    let eigen = get("EIGENVALUE ANALYSIS")?;
    let period_col = eigen.column("PERIOD", "EIGENVALUE ANALYSIS", report_file)?;
    let factors = get("MODAL PARTICIPATION FACTORS")?;
    let factor_rows = factors.by_mode(report_file)?;
    let axes = ["MX", "MY", "MZ", "RMX", "RMY", "RMZ"];
    let factor_cols = axes
        .iter()
        .map(|a| factors.column(a, "MODAL PARTICIPATION FACTORS", report_file))
        .collect::<Result<Vec<_>, _>>()?;
    let masses = all.get("MODAL PARTICIPATION MASSES");
    let mass_rows = masses.map(|m| m.by_mode(report_file)).transpose()?;
    let mass_cols = masses
        .map(|m| {
            axes.iter()
                .map(|a| m.column(a, "MODAL PARTICIPATION MASSES", report_file))
                .collect::<Result<Vec<_>, _>>()
        })
        .transpose()?;
    let mut modes = Vec::new();
    let mut index_of = HashMap::new();
    for row in &eigen.rows {
        let number = row.1.first().copied().unwrap_or(f64::NAN);
        let period_s = eigen.value(row, period_col, report_file)?;
        let Some(f) = factor_rows.get(&(number as i64)) else {
            return Err(InputError::at_line(
                report_file,
                row.0,
                format!("mode {number} has no MODAL PARTICIPATION FACTORS row"),
            ));
        };
        let mpf = factor_cols
            .iter()
            .map(|&c| factors.value(f, c, report_file))
            .collect::<Result<Vec<_>, _>>()?;
        // gm = MPM / MPF² in the direction that holds the most of this mode's mass.
        let mut generalised_mass = None;
        if let (Some(rows), Some(cols), Some(section)) = (&mass_rows, &mass_cols, masses) {
            if let Some(m) = rows.get(&(number as i64)) {
                let mpm = cols
                    .iter()
                    .map(|&c| section.value(m, c, report_file))
                    .collect::<Result<Vec<_>, _>>()?;
                generalised_mass = (0..6)
                    .filter(|&j| mpf[j] != 0.0 && mpm[j] > 0.0)
                    .max_by(|&a, &b| mpm[a].total_cmp(&mpm[b]))
                    .map(|j| mpm[j] / (mpf[j] * mpf[j]));
            }
        }
        // OpenSees normalises to unit modal mass unless told otherwise: to print
        // precision (6 digits), gm = 1 is that.
        let modal_mass_kg = generalised_mass.filter(|gm| (gm - 1.0).abs() > 1e-4);
        let scale = modal_mass_kg.unwrap_or(1.0);
        let omega = std::f64::consts::TAU / period_s;
        index_of.insert(format!("{}", number as i64), modes.len());
        modes.push(Mode {
            period_s,
            damping_ratio: damping.ratio(omega),
            participation: [mpf[0] * scale, mpf[1] * scale, mpf[2] * scale],
            shape: std::array::from_fn(|_| vec![f64::NAN; nodes.len()]),
            modal_mass_kg,
        });
    }
    if modes.is_empty() {
        return Err(InputError::at_line(
            report_file,
            eigen.line,
            "EIGENVALUE ANALYSIS: no modes",
        ));
    }
    let translational = |title: &str| -> Result<Option<[f64; 3]>, InputError> {
        let Some(section) = all.get(title) else {
            return Ok(None);
        };
        let Some(row) = section.rows.first() else {
            return Ok(None);
        };
        let mut out = [0.0; 3];
        for (d, axis) in ["MX", "MY", "MZ"].iter().enumerate() {
            out[d] = section.value(row, section.column(axis, title, report_file)?, report_file)?;
        }
        Ok(Some(out))
    };
    let total = translational("TOTAL MASS OF THE STRUCTURE")?;
    let free = translational("TOTAL FREE MASS OF THE STRUCTURE")?;
    fill_shapes(&mut modes, &index_of, report_file, shapes, &nodes)?;
    let model = ModalModel {
        nodes,
        modes,
        total_mass_kg: total
            .map(|m| m.into_iter().fold(0.0, f64::max))
            .filter(|m| *m > 0.0),
        moving_mass_kg: free.filter(|m| m.iter().all(|v| *v > 0.0)),
    };
    model
        .validate()
        .map_err(|e| InputError::in_file(report_file, e.to_string()))?;
    Ok(model)
}

#[cfg(test)]
mod tests;
