//! Reading the files named on the command line into an excitation field.

use std::path::{Path, PathBuf};

use crate::input::assemble::{excitation_field, RecordMismatch};
use crate::input::axes::{AxisMap, MappingReport};
use crate::input::bridge::files::{read_deck_files, DeckFileOptions, DeckFilesError, NamedText};
use crate::input::bridge::DeckRecording;
use crate::input::motion::read_record;
use crate::input::{AccelUnits, Component, InputError, MotionFormat, ReadOptions, Record};
use crate::sim::ExcitationField;

/// Files larger than this are refused before reading (a record or a deck response of
/// that size is a mistake, not data).
pub const MAX_FILE_BYTES: u64 = 512 * 1024 * 1024;

/// Reads a whole file with a size check; the error names the file.
pub fn read_file(path: &Path) -> Result<Vec<u8>, String> {
    let name = path.display();
    let meta = std::fs::metadata(path).map_err(|e| format!("{name}: {e}"))?;
    if meta.len() > MAX_FILE_BYTES {
        return Err(format!(
            "{name}: {} bytes is more than the {} MiB a record or deck response may have",
            meta.len(),
            MAX_FILE_BYTES / (1024 * 1024)
        ));
    }
    std::fs::read(path).map_err(|e| format!("{name}: {e}"))
}

fn read_text(path: &Path) -> Result<String, String> {
    let bytes = read_file(path)?;
    String::from_utf8(bytes).map_err(|e| format!("{}: not UTF-8 text: {e}", path.display()))
}

/// Reads a JSON spec file; errors name the file, line and column.
pub fn read_json_file<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, String> {
    let text = read_text(path)?;
    serde_json::from_str(&text).map_err(|e| {
        format!(
            "{}, line {}: column {}: {e}",
            path.display(),
            e.line(),
            e.column()
        )
    })
}

/// Reads every record file and returns their components in order, with the records.
pub fn read_records(
    paths: &[PathBuf],
    options: &ReadOptions,
) -> Result<Vec<(String, Record)>, String> {
    paths
        .iter()
        .map(|path| {
            let name = path.display().to_string();
            let bytes = read_file(path)?;
            let record = read_record(&bytes, &name, options).map_err(|e| e.to_string())?;
            Ok((name, record))
        })
        .collect()
}

/// All components of several records, in file order.
pub fn components(records: &[(String, Record)]) -> Vec<Component> {
    records
        .iter()
        .flat_map(|(_, r)| r.components.iter().cloned())
        .collect()
}

/// What the command line says about the bridge.
#[derive(Debug, Clone)]
pub struct BridgeArgs {
    /// Node table, then response files.
    pub files: Vec<PathBuf>,
    /// Format, recorder commands, reference and units of the response files.
    pub options: DeckFileOptions,
    /// What to do when the deck response ends before the record.
    pub mismatch: RecordMismatch,
}

/// Reads the node table and the deck response files, or a JSON deck response alone.
pub fn read_bridge(args: &BridgeArgs) -> Result<DeckRecording, String> {
    let (table, responses) = match args.files.as_slice() {
        [] => return Err("--bridge needs the node table and the response files".into()),
        // One file: a JSON deck response, which holds its nodes (the reader says what is
        // missing for any other format).
        [response] => (None, std::slice::from_ref(response)),
        [table, responses @ ..] => (Some(table), responses),
    };
    let table = table
        .map(|t| Ok::<_, String>((t.display().to_string(), read_text(t)?)))
        .transpose()?;
    let texts: Vec<(String, String)> = responses
        .iter()
        .map(|p| Ok((p.display().to_string(), read_text(p)?)))
        .collect::<Result<_, String>>()?;
    let named: Vec<NamedText> = texts
        .iter()
        .map(|(name, text)| NamedText { name, text })
        .collect();
    read_deck_files(
        table.as_ref().map(|(name, text)| NamedText { name, text }),
        &named,
        &args.options,
    )
    .map_err(|e| match (e, table) {
        (e @ DeckFilesError::MissingNodeTable, None) => format!(
            "--bridge {}: {e}; alone, the file must be a JSON deck response (which holds its nodes)",
            named[0].name
        ),
        (e, _) => e.to_string(),
    })
}

/// What the command line says about the ground motion.
#[derive(Debug, Clone)]
pub struct GroundArgs {
    /// Record files.
    pub files: Vec<PathBuf>,
    /// Format, when detection is not wanted.
    pub format: Option<MotionFormat>,
    /// Units, when the files do not state them.
    pub units: Option<AccelUnits>,
    /// Sample interval for one-column text.
    pub dt_s: Option<f64>,
    /// Components onto deck axes.
    pub axes: Option<AxisMap>,
}

/// Everything read, with what the readers noted.
pub struct Loaded {
    /// The field the solver runs in.
    pub field: ExcitationField,
    /// Which component went to which axis.
    pub mapping: MappingReport,
    /// Notes of the readers and the assembly.
    pub notes: Vec<String>,
}

/// A modal model: a JSON file, or a modes table (or a `modalProperties` report) with its
/// shapes (a table, or one `eigen N` recorder file per mode) and node table.
pub fn read_modal_model(
    modes: &Path,
    shapes: &[PathBuf],
    nodes: Option<&Path>,
    damping: Option<crate::input::modal_report::ModalDamping>,
) -> Result<crate::modal::ModalModel, String> {
    use crate::input::modal::ShapeSource;
    let name = |p: &Path| p.display().to_string();
    let text = read_text(modes)?;
    let report = crate::input::modal_report::is_modal_report(&text);
    if !report && damping.is_some() {
        return Err("--damping and --rayleigh go with a modalProperties report; the modes table and JSON hold each mode's damping".into());
    }
    let nodes = match (shapes.is_empty(), nodes) {
        (true, None) if !report => {
            return crate::input::modal::read_modal_json(&text, &name(modes))
                .map_err(|e| e.to_string())
        }
        (false, Some(nodes)) => nodes,
        _ if report => {
            return Err(format!(
                "{}: a modalProperties report needs --shapes (the mode-shape table, or the `eigen N` recorder files) and --nodes",
                name(modes)
            ))
        }
        _ => {
            return Err(
                "--shapes and --nodes go together (the CSV layout); a JSON model needs neither"
                    .into(),
            )
        }
    };
    let table = crate::input::bridge::read_node_table(&read_text(nodes)?, &name(nodes))
        .map_err(|e| e.to_string())?;
    let shape_texts = shapes
        .iter()
        .map(|p| Ok((name(p), read_text(p)?)))
        .collect::<Result<Vec<(String, String)>, String>>()?;
    let refs: Vec<(&str, &str)> = shape_texts
        .iter()
        .map(|(n, t)| (n.as_str(), t.as_str()))
        .collect();
    let source = ShapeSource::of_files(&refs).map_err(|e| e.to_string())?;
    if report {
        let damping = damping.ok_or_else(|| {
            format!("{}: a modalProperties report holds no damping: give --damping RATIO or --rayleigh A0,A1", name(modes))
        })?;
        return crate::input::modal_report::read_modal_report_from(
            &text,
            &name(modes),
            source,
            table,
            damping,
        )
        .map_err(|e| e.to_string());
    }
    crate::input::modal::read_modal_csv_from(&text, &name(modes), source, table)
        .map_err(|e| e.to_string())
}

/// Reads the ground motion onto the deck axes and prints the readers' and the mapping's
/// notes.
pub fn load_ground(ground: &GroundArgs) -> Result<crate::sim::GroundMotion, String> {
    let (motion, mapping, notes) = read_ground(ground)?;
    for note in &notes {
        eprintln!("note: {note}");
    }
    for (axis, source) in ["X", "Y", "Z"].iter().zip(&mapping.sources) {
        eprintln!(
            "note: deck {axis} <- {}",
            source.as_deref().unwrap_or("no motion")
        );
    }
    Ok(motion)
}

/// The ground motion on the deck axes, which component went where, and the notes.
fn read_ground(
    ground: &GroundArgs,
) -> Result<(crate::sim::GroundMotion, MappingReport, Vec<String>), String> {
    if ground.files.is_empty() {
        return Err("--ground needs at least one record file".into());
    }
    let options = ReadOptions {
        format: ground.format,
        units: ground.units,
        dt_s: ground.dt_s,
    };
    let records = read_records(&ground.files, &options)?;
    let mut notes: Vec<String> = records
        .iter()
        .flat_map(|(name, r)| r.metadata.notes.iter().map(move |n| format!("{name}: {n}")))
        .collect();
    let all = components(&records);
    let label = records
        .iter()
        .map(|(n, _)| n.as_str())
        .collect::<Vec<_>>()
        .join(" + ");
    let map = match &ground.axes {
        Some(m) => m.clone(),
        None => AxisMap::default_for(&all, &label).map_err(|e| e.to_string())?,
    };
    let (motion, mapping) = map
        .apply(&all, &label)
        .map_err(|e: InputError| e.to_string())?;
    notes.extend(mapping.notes.iter().cloned());
    Ok((motion, mapping, notes))
}

/// Reads the ground motion and (optionally) the bridge into an excitation field.
pub fn load_field(ground: &GroundArgs, bridge: Option<&BridgeArgs>) -> Result<Loaded, String> {
    let (motion, mapping, mut notes) = read_ground(ground)?;
    let recording = bridge.map(read_bridge).transpose()?;
    let bridge_name = bridge
        .map(|b| b.files[0].display().to_string())
        .unwrap_or_default();
    let mismatch = bridge.map(|b| b.mismatch).unwrap_or_default();
    let (field, assembly_notes) =
        excitation_field(motion, recording.as_ref(), mismatch, &bridge_name)
            .map_err(|e| e.to_string())?;
    notes.extend(assembly_notes);
    Ok(Loaded {
        field,
        mapping,
        notes,
    })
}
