//! A deck response from a set of files in memory: the node table and the response
//! files as a user names them, whatever carried them (command line or upload).

use super::{
    read_json, read_node_table, read_opensees, read_wide_csv, AccelReference, DeckRecording,
    OpenSeesFile, OpenSeesOptions, RecorderLayout, WideCsvOptions,
};
use crate::input::AccelUnits;

/// How the deck response files are written.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum DeckFormat {
    /// OpenSees `Node` recorder output (one direction per file unless a recorder
    /// command says otherwise).
    Opensees,
    /// Wide CSV: time, then `<node>_<x|y|z|rx>` columns.
    Csv,
    /// JSON (nodes inside).
    Json,
}

/// One file: its name (for messages and to tell its direction) and its text.
#[derive(Debug, Clone, Copy)]
pub struct NamedText<'a> {
    /// File name.
    pub name: &'a str,
    /// Contents.
    pub text: &'a str,
}

/// What the caller says about the files.
#[derive(Debug, Clone, Default)]
pub struct DeckFileOptions {
    /// Format (default: from the first response file's extension; `.csv` CSV, `.json`
    /// JSON, anything else OpenSees).
    pub format: Option<DeckFormat>,
    /// OpenSees recorder commands, one per response file in order.
    pub recorders: Vec<String>,
    /// The accelerations are relative to the ground.
    pub relative: bool,
    /// Units of the accelerations.
    pub units: Option<AccelUnits>,
}

/// The direction an OpenSees file holds, from a name ending in `_X`, `_Y`, `_Z` (or
/// `_RX`, or `dof1`..`dof4`), before the extension.
pub fn dof_from_name(name: &str) -> Option<u8> {
    let base = name.rsplit(['/', '\\']).next().unwrap_or(name);
    let stem = base
        .rsplit_once('.')
        .map_or(base, |(s, _)| s)
        .to_ascii_lowercase();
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

fn guess_format(name: &str) -> DeckFormat {
    let lower = name.to_ascii_lowercase();
    if lower.ends_with(".csv") {
        DeckFormat::Csv
    } else if lower.ends_with(".json") {
        DeckFormat::Json
    } else {
        DeckFormat::Opensees
    }
}

/// Why a set of deck files is not a deck response.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DeckFilesError {
    /// No response file at all.
    #[error("no deck response file")]
    NoResponseFile,
    /// Response files of a format whose nodes are not inside them, without a node table.
    #[error("the deck node table (CSV: node id, chainage) is missing")]
    MissingNodeTable,
    /// A file that does not read, or files that do not go together; the message names
    /// the file and line.
    #[error("{0}")]
    Invalid(String),
}

fn invalid(e: impl ToString) -> DeckFilesError {
    DeckFilesError::Invalid(e.to_string())
}

/// Reads a deck response: `table` is the node table (ignored for JSON, whose nodes are
/// inside), `responses` the response files.
pub fn read_deck_files(
    table: Option<NamedText<'_>>,
    responses: &[NamedText<'_>],
    options: &DeckFileOptions,
) -> Result<DeckRecording, DeckFilesError> {
    let Some(first) = responses.first() else {
        return Err(DeckFilesError::NoResponseFile);
    };
    let format = options.format.unwrap_or_else(|| guess_format(first.name));
    let reference = if options.relative {
        AccelReference::Relative
    } else {
        AccelReference::Absolute
    };
    if format == DeckFormat::Json {
        let [file] = responses else {
            return Err(invalid(
                "a JSON deck response is one file (its nodes are inside it)",
            ));
        };
        return read_json(file.text, file.name).map_err(invalid);
    }
    let table = table.ok_or(DeckFilesError::MissingNodeTable)?;
    let nodes = read_node_table(table.text, table.name).map_err(invalid)?;
    match format {
        DeckFormat::Csv => {
            let [file] = responses else {
                return Err(invalid("a wide-CSV deck response is one file"));
            };
            let options = WideCsvOptions {
                reference,
                units: options.units,
            };
            read_wide_csv(file.text, file.name, &nodes, &options).map_err(invalid)
        }
        DeckFormat::Opensees => {
            if !options.recorders.is_empty() && options.recorders.len() != responses.len() {
                return Err(invalid(format!(
                    "{} recorder commands for {} response files: give one per file, in the same order",
                    options.recorders.len(),
                    responses.len()
                )));
            }
            let node_order: Vec<String> = nodes.iter().map(|n| n.id.clone()).collect();
            let mut files = Vec::with_capacity(responses.len());
            for (i, f) in responses.iter().enumerate() {
                let layout = match options.recorders.get(i) {
                    Some(command) => {
                        RecorderLayout::from_command(command, f.name).map_err(invalid)?
                    }
                    None => {
                        let dof = dof_from_name(f.name).ok_or_else(|| {
                            invalid(format!(
                                "{}: cannot tell its direction; name it *_X, *_Y, *_Z (or *_RX), \
                                 or give its OpenSees recorder command",
                                f.name
                            ))
                        })?;
                        RecorderLayout::explicit(node_order.clone(), vec![dof], true)
                    }
                };
                files.push(OpenSeesFile::new(f.text, f.name, layout));
            }
            let options = OpenSeesOptions {
                reference: Some(reference),
                units: options.units,
                ..OpenSeesOptions::default()
            };
            read_opensees(&files, &nodes, &options).map_err(invalid)
        }
        DeckFormat::Json => unreachable!("handled above"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_come_from_names() {
        assert_eq!(dof_from_name("run/deck_accel_X.out"), Some(1));
        assert_eq!(dof_from_name("deck_y.txt"), Some(2));
        assert_eq!(dof_from_name("C:\\out\\deck_Z"), Some(3));
        assert_eq!(dof_from_name("deck_rx.out"), Some(4));
        assert_eq!(dof_from_name("deck.out"), None);
    }

    #[test]
    fn missing_pieces_are_named() {
        let resp = [NamedText {
            name: "deck_X.out",
            text: "0 1 2 3\n0.01 1 2 3\n",
        }];
        let err = read_deck_files(None, &resp, &DeckFileOptions::default()).unwrap_err();
        assert_eq!(err, DeckFilesError::MissingNodeTable);
        assert!(err.to_string().contains("node table"), "{err}");
        let table = NamedText {
            name: "nodes.csv",
            text: "node_id,x_m\n1,0\n2,10\n3,20\n",
        };
        let unnamed = [NamedText {
            name: "deck.out",
            text: "0 1 2 3\n",
        }];
        let err = read_deck_files(Some(table), &unnamed, &DeckFileOptions::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("deck.out: cannot tell its direction"), "{err}");
        let r = read_deck_files(Some(table), &resp, &DeckFileOptions::default()).unwrap();
        assert_eq!((r.nodes.len(), r.n_steps), (3, 2));
    }
}
