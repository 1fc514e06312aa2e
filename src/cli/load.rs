//! Reading the files named on the command line into an excitation field.

use std::path::{Path, PathBuf};

use crate::input::assemble::excitation_field;
use crate::input::axes::{AxisMap, MappingReport};
use crate::input::bridge::{
    read_json, read_node_table, read_opensees, read_wide_csv, AccelReference, DeckRecording,
    OpenSeesFile, OpenSeesOptions, RecorderLayout, WideCsvOptions,
};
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

/// How the deck response files are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BridgeFormat {
    /// OpenSees `Node` recorder output (one direction per file).
    Opensees,
    /// Wide CSV: time, then `<node>_<x|y|z|rx>` columns.
    Csv,
    /// JSON (see the readers' documentation).
    Json,
}

/// What the command line says about the bridge.
#[derive(Debug, Clone)]
pub struct BridgeArgs {
    /// Node table, then response files.
    pub files: Vec<PathBuf>,
    /// Format of the response files (from the extension when not given).
    pub format: Option<BridgeFormat>,
    /// OpenSees recorder commands, one per response file in order.
    pub recorders: Vec<String>,
    /// Whether the accelerations are relative to the ground.
    pub relative: bool,
    /// Units of the deck accelerations.
    pub units: Option<AccelUnits>,
}

/// The direction an OpenSees file holds, from a name ending in `_X`, `_Y`, `_Z` (or
/// `_RX`, or `dof1`..`dof4`).
fn dof_from_name(path: &Path) -> Option<u8> {
    let stem = path.file_stem()?.to_str()?.to_ascii_lowercase();
    let ends = |s: &str| stem.ends_with(s);
    if ends("_rx") || ends("dof4") {
        Some(4)
    } else if ends("_x") || ends("dof1") {
        Some(1)
    } else if ends("_y") || ends("dof2") {
        Some(2)
    } else if ends("_z") || ends("dof3") {
        Some(3)
    } else {
        None
    }
}

fn guess_format(path: &Path) -> BridgeFormat {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("csv") => BridgeFormat::Csv,
        Some("json") => BridgeFormat::Json,
        _ => BridgeFormat::Opensees,
    }
}

/// Reads the node table and the deck response files.
pub fn read_bridge(args: &BridgeArgs) -> Result<DeckRecording, String> {
    let [table, responses @ ..] = args.files.as_slice() else {
        return Err("--bridge needs the node table and at least one response file".into());
    };
    if responses.is_empty() {
        return Err("--bridge needs at least one response file after the node table".into());
    }
    let format = args.format.unwrap_or_else(|| guess_format(&responses[0]));
    let reference = if args.relative {
        AccelReference::Relative
    } else {
        AccelReference::Absolute
    };
    let table_name = table.display().to_string();
    if format == BridgeFormat::Json {
        let [file] = responses else {
            return Err("a JSON deck response is one file (its nodes are inside it)".into());
        };
        let name = file.display().to_string();
        return read_json(&read_text(file)?, &name).map_err(|e| e.to_string());
    }
    let nodes = read_node_table(&read_text(table)?, &table_name).map_err(|e| e.to_string())?;
    match format {
        BridgeFormat::Csv => {
            let [file] = responses else {
                return Err("a wide-CSV deck response is one file".into());
            };
            let options = WideCsvOptions {
                reference,
                units: args.units,
            };
            read_wide_csv(
                &read_text(file)?,
                &file.display().to_string(),
                &nodes,
                &options,
            )
            .map_err(|e| e.to_string())
        }
        BridgeFormat::Opensees => {
            if !args.recorders.is_empty() && args.recorders.len() != responses.len() {
                return Err(format!(
                    "{} --recorder commands for {} response files: give one per file, in the same order",
                    args.recorders.len(),
                    responses.len()
                ));
            }
            let texts: Vec<(String, String)> = responses
                .iter()
                .map(|p| Ok((p.display().to_string(), read_text(p)?)))
                .collect::<Result<_, String>>()?;
            let node_order: Vec<String> = nodes.iter().map(|n| n.id.clone()).collect();
            let mut files = Vec::with_capacity(texts.len());
            for (i, (name, text)) in texts.iter().enumerate() {
                let layout = match args.recorders.get(i) {
                    Some(command) => {
                        RecorderLayout::from_command(command, name).map_err(|e| e.to_string())?
                    }
                    None => {
                        let dof = dof_from_name(&responses[i]).ok_or_else(|| {
                            format!(
                                "{name}: cannot tell its direction; name it *_X, *_Y, *_Z (or *_RX), \
                                 or give its OpenSees recorder command with --recorder"
                            )
                        })?;
                        RecorderLayout::explicit(node_order.clone(), vec![dof], true)
                    }
                };
                files.push(OpenSeesFile::new(text, name, layout));
            }
            let options = OpenSeesOptions {
                reference: Some(reference),
                units: args.units,
                ..OpenSeesOptions::default()
            };
            read_opensees(&files, &nodes, &options).map_err(|e| e.to_string())
        }
        BridgeFormat::Json => unreachable!("handled above"),
    }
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

/// Reads the ground motion and (optionally) the bridge into an excitation field.
pub fn load_field(ground: &GroundArgs, bridge: Option<&BridgeArgs>) -> Result<Loaded, String> {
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
    let recording = bridge.map(read_bridge).transpose()?;
    let bridge_name = bridge
        .map(|b| b.files[0].display().to_string())
        .unwrap_or_default();
    let (field, assembly_notes) =
        excitation_field(motion, recording.as_ref(), &bridge_name).map_err(|e| e.to_string())?;
    notes.extend(assembly_notes);
    Ok(Loaded {
        field,
        mapping,
        notes,
    })
}
