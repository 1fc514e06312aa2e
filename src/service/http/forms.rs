//! The upload bodies as the OpenAPI document declares them. The handlers read the
//! bytes themselves (`uploads::uploads`), so these types exist for the document: a raw
//! file body is `application/octet-stream` with `format: binary`, a multipart body an
//! object whose parts are binary properties, which is what a generated client needs to
//! send a file (a `{"type": "string"}` multipart schema makes it send nothing).
//!
//! Each operation declares one request media type: a generated Python client
//! (openapi-python-client 0.29) cannot import an operation with two (its issue #1451),
//! so an endpoint that takes a raw file or JSON has a sibling `/files` operation for the
//! multipart form, served by the same handler.

#![allow(dead_code)]

/// One file as the request body. The server takes any media type other than
/// `multipart/form-data` as the file itself (`text/plain`, `text/csv`, none).
#[derive(utoipa::ToSchema)]
#[schema(value_type = String, format = Binary)]
pub struct RawFile(Vec<u8>);

/// A PNG image as a response body (a plot).
#[derive(utoipa::ToSchema)]
#[schema(value_type = String, format = Binary)]
pub struct PngImage(Vec<u8>);

/// One file of a multipart form.
#[derive(serde::Deserialize, utoipa::ToSchema)]
#[schema(value_type = String, format = Binary)]
pub struct FilePart(Vec<u8>);

/// `POST /v1/ground-motions/files`: one `file` part per component file (three K-NET
/// files of one station, say); each part's file name names it in errors and notes.
#[derive(serde::Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct GroundMotionFiles {
    /// The record files, one part each, all named `file`.
    pub file: Vec<FilePart>,
}

/// `POST /v1/bridge-responses`: the deck response files and their node table.
#[derive(serde::Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BridgeResponseFiles {
    /// The deck node table (`node,chainage_m`), unless the query names a stored `bridge`.
    #[schema(nullable = false)]
    pub nodes: Option<FilePart>,
    /// Deck accelerations along the deck (OpenSees `Node` recorder output, wide CSV or
    /// JSON as docs/inputs.md describes).
    #[serde(rename = "X")]
    #[schema(nullable = false)]
    pub x: Option<FilePart>,
    /// Lateral deck accelerations.
    #[serde(rename = "Y")]
    #[schema(nullable = false)]
    pub y: Option<FilePart>,
    /// Vertical deck accelerations.
    #[serde(rename = "Z")]
    #[schema(nullable = false)]
    pub z: Option<FilePart>,
    /// Deck torsional accelerations (about X).
    #[serde(rename = "RX")]
    #[schema(nullable = false)]
    pub rx: Option<FilePart>,
    /// The OpenSees recorder command of each response file, in the order of the files
    /// (then parts named `X` ... are not needed: the command says the direction).
    #[schema(nullable = false)]
    pub recorder: Option<Vec<FilePart>>,
}

/// `POST /v1/bridge-models/files`: a modal model as tables, or one JSON model file.
#[derive(serde::Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BridgeModelFiles {
    /// The modes table (CSV), or an OpenSees `modalProperties -file` report (then give
    /// `damping_ratio=` or `rayleigh=a0,a1` in the query).
    #[schema(nullable = false)]
    pub modes: Option<FilePart>,
    /// The mode-shape table (CSV: `mode,node_id,phi_x,phi_y,phi_z`); or OpenSees'
    /// `eigen N` Node recorder files, one part per mode (`-dof 1 2 3` over the node
    /// table's nodes in its order), each named by its mode number (`mode3.out`).
    #[schema(nullable = false)]
    pub shapes: Option<Vec<FilePart>>,
    /// The deck node table (`node,chainage_m`, an optional `support` column).
    #[schema(nullable = false)]
    pub nodes: Option<FilePart>,
    /// Or: the whole model as one JSON file (as `POST /v1/bridge-models` takes it).
    #[schema(nullable = false)]
    pub model: Option<FilePart>,
}
