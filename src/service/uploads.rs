//! Uploading inputs: ground motions (any record format the readers know) and bridge
//! deck responses (OpenSees recorder output, wide CSV or JSON) linked to a ground motion.
//! Parsing and measuring run off the async threads.

use axum::body::Bytes;
use axum::extract::{FromRequest, Multipart, Path, Query, Request, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;
use serde_json::json;

use super::api::ApiState;
use super::auth::Tenant;
use super::error::ApiError;
use super::store::InputTable;
use crate::input::assemble::absolute_deck;
use crate::input::axes::AxisMap;
use crate::input::bridge::files::{read_deck_files, DeckFileOptions, DeckFormat, NamedText};
use crate::input::describe::measure;
use crate::input::motion::read_record;
use crate::input::{AccelUnits, Component, MotionFormat, ReadOptions, Record, RecordMetadata};

/// One uploaded file: its name and bytes.
struct Upload {
    /// Multipart field name (`file`, `nodes`, `X` ...), or `file` for a raw body.
    field: String,
    name: String,
    bytes: Bytes,
}

/// The files of a request: the parts of a multipart body, or the raw body as one file
/// called `default_name`.
async fn uploads(request: Request, default_name: &str) -> Result<Vec<Upload>, ApiError> {
    let is_multipart = request
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("multipart/form-data"));
    if !is_multipart {
        let bytes = Bytes::from_request(request, &())
            .await
            .map_err(|e| body_error(e.status(), e.body_text()))?;
        if bytes.is_empty() {
            return Err(ApiError::BadRequest("the request body is empty: send the file as the body or as multipart/form-data parts".into()));
        }
        return Ok(vec![Upload {
            field: "file".into(),
            name: default_name.to_owned(),
            bytes,
        }]);
    }
    let mut multipart = Multipart::from_request(request, &())
        .await
        .map_err(|e| ApiError::BadRequest(format!("multipart body: {e}")))?;
    let mut out = Vec::new();
    while let Some(part) = multipart
        .next_field()
        .await
        .map_err(|e| ApiError::BadRequest(format!("multipart body: {e}")))?
    {
        let field = part.name().unwrap_or("file").to_owned();
        let name = part
            .file_name()
            .map(str::to_owned)
            .unwrap_or_else(|| field.clone());
        let bytes = part
            .bytes()
            .await
            .map_err(|e| ApiError::BadRequest(format!("part `{field}`: {e}")))?;
        out.push(Upload { field, name, bytes });
    }
    Ok(out)
}

/// Runs parsing and measuring on a blocking thread; its error is the client's (400).
async fn off_thread<T: Send + 'static>(
    work: impl FnOnce() -> Result<T, String> + Send + 'static,
) -> Result<T, ApiError> {
    tokio::task::spawn_blocking(work)
        .await
        .map_err(|e| ApiError::Internal(e.to_string()))?
        .map_err(ApiError::BadRequest)
}

/// Another tenant's inputs answer as if they did not exist: 404 unless `tenant` owns `id`.
async fn require_owned(
    state: &ApiState,
    table: InputTable,
    id: &str,
    tenant: &str,
) -> Result<(), ApiError> {
    if state.shared.store.owner(table, id).await?.as_deref() == Some(tenant) {
        return Ok(());
    }
    let what = match table {
        InputTable::GroundMotions => "ground motion",
        InputTable::BridgeResponses => "bridge response",
    };
    Err(ApiError::NotFound(format!("no {what} {id}")))
}

/// A body that could not be read: too large (413, the limit is a setting) or broken.
fn body_error(status: StatusCode, text: String) -> ApiError {
    if status == StatusCode::PAYLOAD_TOO_LARGE {
        ApiError::TooLarge(format!(
            "the upload is larger than this server accepts (--upload-limit-mib): {text}"
        ))
    } else {
        ApiError::BadRequest(format!("request body: {text}"))
    }
}

/// Query of `POST /v1/ground-motions`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundMotionQuery {
    /// A name for the record (default: the first file's name).
    name: Option<String>,
    /// Format of the files (default: detected).
    format: Option<String>,
    /// Units when the files do not state them: g, gal, m/s2.
    units: Option<String>,
    /// Sample interval of one-column text [s].
    dt_s: Option<f64>,
    /// Components onto deck axes, e.g. `X=EW,Y=NS,Z=UD` (required for more than one
    /// component).
    axes: Option<String>,
}

fn read_options(
    format: Option<&str>,
    units: Option<&str>,
    dt_s: Option<f64>,
) -> Result<ReadOptions, ApiError> {
    Ok(ReadOptions {
        format: format
            .map(MotionFormat::parse)
            .transpose()
            .map_err(|e| ApiError::BadRequest(format!("format: {e}")))?,
        units: units
            .map(|u| {
                AccelUnits::parse(u).ok_or_else(|| {
                    ApiError::BadRequest(format!("units: `{u}` is not g, gal or m/s2"))
                })
            })
            .transpose()?,
        dt_s,
    })
}

/// `POST /v1/ground-motions`: one or more record files (raw body or multipart parts).
pub async fn upload_ground_motion(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Query(query): Query<GroundMotionQuery>,
    request: Request,
) -> Result<Response, ApiError> {
    let options = read_options(query.format.as_deref(), query.units.as_deref(), query.dt_s)?;
    let axes = query
        .axes
        .as_deref()
        .map(str::parse::<AxisMap>)
        .transpose()
        .map_err(|e| ApiError::BadRequest(format!("axes: {e}")))?;
    let files = uploads(request, query.name.as_deref().unwrap_or("upload")).await?;
    let name = query.name.clone().unwrap_or_else(|| files[0].name.clone());
    let parsed = off_thread(move || {
        let records = files
            .iter()
            .map(|f| read_record(&f.bytes, &f.name, &options).map(|r| (f.name.clone(), r)))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| e.to_string())?;
        let components: Vec<_> = records.iter().flat_map(|(_, r)| r.components.iter().cloned()).collect();
        let label = records.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>().join(" + ");
        let map = match axes {
            Some(m) => m,
            None => AxisMap::default_for(&components, &label).map_err(|e| e.to_string())?,
        };
        let (motion, mapping) = map.apply(&components, &label).map_err(|e| e.to_string())?;
        // The measures of the motion on the deck axes: what vehicles feel off the deck.
        let axes_record = Record {
            metadata: RecordMetadata::default(),
            components: ["X", "Y", "Z"]
                .iter()
                .enumerate()
                .map(|(axis, name)| Component {
                    name: (*name).to_owned(),
                    azimuth_deg: None,
                    vertical: axis == 2,
                    dt_s: motion.dt_s(),
                    accel_m_s2: motion.component(axis).to_vec(),
                })
                .collect(),
        };
        let measures = match measure(&[("deck axes".to_owned(), axes_record)], &[], None, 0.05) {
            Ok(r) => json!({"pga_m_s2": r.pga_m_s2, "jma_intensity": r.jma_intensity, "jma_class": r.jma_class,
                            "axes": r.measures}),
            Err(e) => json!({"error": e}),
        };
        let files: Vec<_> = records
            .iter()
            .map(|(name, r)| json!({"file": name, "metadata": r.metadata,
                                    "components": r.components.iter().map(|c| &c.name).collect::<Vec<_>>()}))
            .collect();
        let source = json!({"files": files, "axes": map, "mapping": mapping});
        Ok::<_, String>((motion, source, measures))
    })
    .await?;
    let (motion, source, measures) = parsed;
    let info = state
        .shared
        .store
        .put_ground_motion(&tenant, &name, &motion, &source, &measures)
        .await?;
    let location = format!("/v1/ground-motions/{}", info.id);
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, location)],
        Json(json!({"ground_motion": info, "source": source, "measures": measures})),
    )
        .into_response())
}

/// Query of `GET /v1/ground-motions`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PageQuery {
    /// At most this many (1 to 500, default 50).
    limit: Option<i64>,
    /// The cursor: the last id of the previous page.
    after: Option<String>,
}

/// `GET /v1/ground-motions`: a page, oldest first.
pub async fn list_ground_motions(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Query(q): Query<PageQuery>,
) -> Result<Response, ApiError> {
    let limit = q.limit.unwrap_or(50);
    if !(1..=500).contains(&limit) {
        return Err(ApiError::BadRequest(format!(
            "limit = {limit}: give 1 to 500"
        )));
    }
    let items = state
        .shared
        .store
        .list_ground_motions(&tenant, q.after.as_deref(), limit)
        .await?;
    let next = (items.len() as i64 == limit)
        .then(|| items.last().map(|i| i.id.clone()))
        .flatten();
    Ok(Json(json!({"items": items, "next_after": next})).into_response())
}

/// `GET /v1/ground-motions/{id}`: listing, source and intensity measures.
pub async fn get_ground_motion(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    require_owned(&state, InputTable::GroundMotions, &id, &tenant).await?;
    let (info, source, measures) = state
        .shared
        .store
        .ground_motion(&id)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no ground motion {id}")))?;
    let parse =
        |t: &str| serde_json::from_str::<serde_json::Value>(t).unwrap_or(serde_json::Value::Null);
    Ok(
        Json(
            json!({"ground_motion": info, "source": parse(&source), "measures": parse(&measures)}),
        )
        .into_response(),
    )
}

/// `GET /v1/ground-motions/{id}/series`: the samples on the deck axes, columnar.
pub async fn get_ground_motion_series(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    require_owned(&state, InputTable::GroundMotions, &id, &tenant).await?;
    let g = state
        .shared
        .store
        .ground_motion_series(&id)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no ground motion {id}")))?;
    Ok(Json(json!({"dt_s": g.dt_s(), "x_m_s2": g.component(0), "y_m_s2": g.component(1), "z_m_s2": g.component(2)})).into_response())
}

/// `DELETE /v1/ground-motions/{id}`: refused while a job or a bridge response uses it.
pub async fn delete_ground_motion(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    require_owned(&state, InputTable::GroundMotions, &id, &tenant).await?;
    match state.shared.store.delete_ground_motion(&id).await? {
        None => Err(ApiError::NotFound(format!("no ground motion {id}"))),
        Some(false) => Err(ApiError::Conflict(format!(
            "ground motion {id} is used by a queued or running simulation or by a bridge response"
        ))),
        Some(true) => {
            state.shared.fields.evict(&id);
            Ok(StatusCode::NO_CONTENT.into_response())
        }
    }
}

/// Query of `POST /v1/bridge-responses`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeResponseQuery {
    /// The ground motion this deck response is the bridge's answer to.
    ground_motion: String,
    /// A name (default: the first response file's name).
    name: Option<String>,
    /// `opensees`, `csv` or `json` (default: from the file extension).
    format: Option<DeckFormat>,
    /// The accelerations are relative to the ground (default false: absolute).
    #[serde(default)]
    relative: bool,
    /// Units of the accelerations (default m/s^2).
    units: Option<String>,
}

/// `POST /v1/bridge-responses`: multipart with a `nodes` part (the node table), the
/// response files (parts named `X`, `Y`, `Z`, `RX`, or files named `*_X` ...), and
/// optionally one `recorder` part per response file with its OpenSees recorder command.
pub async fn upload_bridge_response(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Query(query): Query<BridgeResponseQuery>,
    request: Request,
) -> Result<Response, ApiError> {
    let units = read_options(None, query.units.as_deref(), None)?.units;
    // Named by the request but not the tenant's: a bad request rather than a 404.
    require_owned(
        &state,
        InputTable::GroundMotions,
        &query.ground_motion,
        &tenant,
    )
    .await
    .map_err(|e| match e {
        ApiError::NotFound(_) => ApiError::BadRequest(format!(
            "ground_motion: no ground motion {}",
            query.ground_motion
        )),
        other => other,
    })?;
    let files = uploads(request, "deck.json").await?;
    let ground = state
        .shared
        .store
        .ground_motion_series(&query.ground_motion)
        .await?
        .ok_or_else(|| {
            ApiError::BadRequest(format!(
                "ground_motion: no ground motion {}",
                query.ground_motion
            ))
        })?;
    let name = query.name.clone();
    let (format, relative) = (query.format, query.relative);
    let built = off_thread(move || {
        let text = |u: &Upload| {
            std::str::from_utf8(&u.bytes).map(str::to_owned).map_err(|e| format!("{}: not UTF-8 text: {e}", u.name))
        };
        let mut table = None;
        let mut recorders = Vec::new();
        let mut responses: Vec<(String, String)> = Vec::new();
        for u in &files {
            match u.field.as_str() {
                "nodes" => table = Some((u.name.clone(), text(u)?)),
                "recorder" => recorders.push(text(u)?),
                f @ ("X" | "Y" | "Z" | "RX" | "x" | "y" | "z" | "rx") if recorders.is_empty() => {
                    // The part's name says the direction: the reader takes it from the
                    // name's ending, so give the file name that ending.
                    let name = if crate::input::bridge::files::dof_from_name(&u.name).is_some() {
                        u.name.clone()
                    } else {
                        format!("{}_{}", u.name, f.to_ascii_uppercase())
                    };
                    responses.push((name, text(u)?));
                }
                _ => responses.push((u.name.clone(), text(u)?)),
            }
        }
        let named: Vec<NamedText> = responses.iter().map(|(name, text)| NamedText { name, text }).collect();
        let options = DeckFileOptions {
            format,
            recorders,
            relative,
            units,
        };
        let table_ref = table.as_ref().map(|(name, text)| NamedText { name, text });
        let recording = read_deck_files(table_ref, &named, &options)?;
        let file = responses.first().map(|(n, _)| n.clone()).unwrap_or_default();
        let (deck, notes) = absolute_deck(&recording, &ground, &file).map_err(|e| e.to_string())?;
        // The solver must accept it before it is stored.
        deck.deck_response(&file).map_err(|e| e.to_string())?;
        let nodes: Vec<_> = recording.nodes.iter().map(|n| json!({"id": n.id, "chainage_m": n.chainage_m})).collect();
        let source = json!({"files": responses.iter().map(|(n, _)| n).collect::<Vec<_>>(), "nodes": nodes,
                            "chainage_m": deck.chainage_m, "notes": notes});
        Ok::<_, String>((name.unwrap_or(file), deck, source))
    })
    .await?;
    let (name, deck, source) = built;
    let info = state
        .shared
        .store
        .put_bridge_response(&tenant, &name, &query.ground_motion, &deck, &source)
        .await?;
    let location = format!("/v1/bridge-responses/{}", info.id);
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, location)],
        Json(json!({"bridge_response": info, "notes": source["notes"]})),
    )
        .into_response())
}

/// `GET /v1/bridge-responses/{id}`.
pub async fn get_bridge_response(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    require_owned(&state, InputTable::BridgeResponses, &id, &tenant).await?;
    let (info, source) = state
        .shared
        .store
        .bridge_response(&id)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no bridge response {id}")))?;
    let source: serde_json::Value = serde_json::from_str(&source).unwrap_or_default();
    Ok(
        Json(json!({"bridge_response": info, "nodes": source["nodes"], "notes": source["notes"]}))
            .into_response(),
    )
}
