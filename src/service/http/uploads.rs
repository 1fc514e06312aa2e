//! Uploading inputs: ground motions (any record format the readers know) and bridge
//! deck responses (OpenSees recorder output, wide CSV or JSON) linked to a ground motion.
//! Parsing and measuring run off the async threads.

use axum::body::Bytes;
use axum::extract::rejection::QueryRejection;
use axum::extract::{FromRequest, Multipart, Path, Query, Request, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::auth::Tenant;
use super::error::ApiError;
use super::state::ApiState;
use crate::input::assemble::{absolute_deck, record_fit, RecordFit, RecordMismatch};
use crate::input::axes::AxisMap;
use crate::input::bridge::files::{read_deck_files, DeckFileOptions, DeckFormat, NamedText};
use crate::input::describe::measure;
use crate::input::motion::read_record;
use crate::input::{AccelUnits, Component, MotionFormat, ReadOptions, Record, RecordMetadata};
use crate::service::store::inputs::{BridgeResponseInfo, GroundMotionInfo};
use crate::service::store::InputTable;

/// One uploaded file: its name and bytes.
pub(crate) struct Upload {
    /// Multipart field name (`file`, `nodes`, `X` ...), or `file` for a raw body.
    pub(crate) field: String,
    /// The file name the client gave (or the field's name).
    pub(crate) name: String,
    pub(crate) bytes: Bytes,
}

/// The files of a request: the parts of a multipart body, or the raw body as one file
/// called `default_name`.
pub(crate) async fn uploads(request: Request, default_name: &str) -> Result<Vec<Upload>, ApiError> {
    let is_multipart = request
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("multipart/form-data"));
    if !is_multipart {
        let bytes = Bytes::from_request(request, &()).await.map_err(|e| {
            super::slow_body::cut_off(&e).map_or_else(
                || body_error(e.status(), e.body_text()),
                ApiError::RequestTimeout,
            )
        })?;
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
    // A part beyond the body limit is the upload limit's 413, not a broken body's 400.
    let part_error = |what: String, e: axum::extract::multipart::MultipartError| {
        if let Some(slow) = super::slow_body::cut_off(&e) {
            ApiError::RequestTimeout(slow)
        } else if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
            body_error(e.status(), format!("{what}: {}", e.body_text()))
        } else {
            ApiError::BadRequest(format!("{what}: {e}"))
        }
    };
    let mut out = Vec::new();
    while let Some(part) = multipart
        .next_field()
        .await
        .map_err(|e| part_error("multipart body".into(), e))?
    {
        let field = part.name().unwrap_or("file").to_owned();
        let name = part
            .file_name()
            .map(str::to_owned)
            .unwrap_or_else(|| field.clone());
        let bytes = part
            .bytes()
            .await
            .map_err(|e| part_error(format!("part `{field}`"), e))?;
        out.push(Upload { field, name, bytes });
    }
    Ok(out)
}

/// Runs parsing and measuring on a blocking thread; its error is the client's (400).
pub(crate) async fn off_thread<T: Send + 'static>(
    work: impl FnOnce() -> Result<T, String> + Send + 'static,
) -> Result<T, ApiError> {
    tokio::task::spawn_blocking(work)
        .await
        .map_err(|e| ApiError::Internal(e.to_string()))?
        .map_err(ApiError::BadRequest)
}

/// Another tenant's inputs answer as if they did not exist: 404 unless `tenant` owns `id`.
pub(crate) async fn require_owned(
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
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct GroundMotionQuery {
    /// A name for the record (default: the event and station its header names, else the
    /// first file's name).
    pub(crate) name: Option<String>,
    /// Format of the files (default: detected).
    pub(crate) format: Option<String>,
    /// Units when the files do not state them: g, gal, m/s2.
    pub(crate) units: Option<String>,
    /// Sample interval of one-column text [s].
    pub(crate) dt_s: Option<f64>,
    /// Components onto deck axes, e.g. `X=EW,Y=NS,Z=UD` (required for more than one
    /// component).
    pub(crate) axes: Option<String>,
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
        dt_s: dt_s
            .map(|dt| crate::bounds::RECORD_DT_S.check("dt_s", dt))
            .transpose()
            .map_err(|e| ApiError::BadRequest(e.to_string()))?,
    })
}

/// `POST /v1/ground-motions`: one record file as the body.
#[utoipa::path(post, path = "/v1/ground-motions", tag = "ground-motions",
    params(GroundMotionQuery),
    request_body(content = super::forms::RawFile, content_type = "application/octet-stream",
        description = "The record file as the body (PEER AT2, K-NET/KiK-net, COSMOS V1/V2, DMG V2, one- or two-column text, CSV, JSON); any media type but multipart is read as the file. Several component files: `POST /v1/ground-motions/files`"),
    responses(
        (status = 201, description = "Stored; `Location` names it. The body has the listing, what was read and the intensity measures (PGA, PGV, PGD, Arias, significant duration, JMA intensity, SI, spectra) on the deck axes", body = GroundMotionOut),
        (status = 400, description = "The file cannot be read (the problem names the file and line), or a parameter is wrong", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 413, description = "Larger than the upload limit (`--upload-limit-mib`)", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 503, description = "Too many uploads at once; retry after `Retry-After` seconds", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn upload_ground_motion(
    state: State<ApiState>,
    tenant: Tenant,
    query: Result<Query<GroundMotionQuery>, QueryRejection>,
    request: Request,
) -> Result<Response, ApiError> {
    store_uploaded_ground_motion(state, tenant, query, request).await
}

/// `POST /v1/ground-motions/files`: one or more record files as multipart parts.
#[utoipa::path(post, path = "/v1/ground-motions/files", tag = "ground-motions",
    params(GroundMotionQuery),
    request_body(content = super::forms::GroundMotionFiles, content_type = "multipart/form-data",
        description = "One `file` part per component file (the three files of a K-NET station, say), or one file holding every component"),
    responses(
        (status = 201, description = "Stored; `Location` names it; as `POST /v1/ground-motions`", body = GroundMotionOut),
        (status = 400, description = "A file cannot be read (the problem names the file and line), or a parameter is wrong", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 413, description = "Larger than the upload limit (`--upload-limit-mib`)", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 503, description = "Too many uploads at once; retry after `Retry-After` seconds", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn upload_ground_motion_files(
    state: State<ApiState>,
    tenant: Tenant,
    query: Result<Query<GroundMotionQuery>, QueryRejection>,
    request: Request,
) -> Result<Response, ApiError> {
    store_uploaded_ground_motion(state, tenant, query, request).await
}

/// Reads, maps and measures uploaded record files (a raw body or multipart parts).
async fn store_uploaded_ground_motion(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    query: Result<Query<GroundMotionQuery>, QueryRejection>,
    request: Request,
) -> Result<Response, ApiError> {
    // The body is read before anything is checked, the query too: a client still
    // sending it would otherwise meet a closed connection instead of the problem.
    let name = query.as_ref().ok().and_then(|q| q.name.clone());
    let files = uploads(request, name.as_deref().unwrap_or("upload")).await?;
    let Query(query) = query.map_err(super::state::query_error)?;
    let (name, motion, source, measures) = read_motion_files(files, &query).await?;
    store_ground_motion(&state, &tenant, &name, &motion, source, measures).await
}

/// Record files read, mapped onto the deck axes and measured: (name, motion, source,
/// measures). Errors name the file and line, or the parameter.
pub(crate) async fn read_motion_files(
    files: Vec<Upload>,
    query: &GroundMotionQuery,
) -> Result<
    (
        String,
        crate::sim::GroundMotion,
        serde_json::Value,
        DeckAxesMeasures,
    ),
    ApiError,
> {
    if files.is_empty() {
        return Err(ApiError::BadRequest("no record file in the request".into()));
    }
    if let Some(name) = &query.name {
        super::state::check_text("name", name, 200)?;
    }
    let options = read_options(query.format.as_deref(), query.units.as_deref(), query.dt_s)?;
    let axes = query
        .axes
        .as_deref()
        .map(str::parse::<AxisMap>)
        .transpose()
        .map_err(|e| ApiError::BadRequest(format!("axes: {e}")))?;
    let given_name = query.name.clone();
    let (name, motion, source, measures) = off_thread(move || {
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
        let measures = deck_axes_measures(&motion);
        let files: Vec<_> = records
            .iter()
            .map(|(name, r)| json!({"file": name, "metadata": r.metadata,
                                    "components": r.components.iter().map(|c| &c.name).collect::<Vec<_>>()}))
            .collect();
        let source = json!({"files": files, "axes": map, "mapping": mapping});
        // Titles name the earthquake as its header does; the file only when it says nothing.
        let name = given_name
            .or_else(|| records.first().and_then(|(_, r)| r.metadata.display_name()))
            .unwrap_or_else(|| records[0].0.clone());
        Ok::<_, String>((name, motion, source, measures))
    })
    .await?;
    Ok((name, motion, source, measures))
}

/// Stores a ground motion on the deck axes with its source and measures: 201, `Location`.
pub(crate) async fn store_ground_motion(
    state: &ApiState,
    tenant: &str,
    name: &str,
    motion: &crate::sim::GroundMotion,
    source: serde_json::Value,
    measures: DeckAxesMeasures,
) -> Result<Response, ApiError> {
    let measures_json =
        serde_json::to_value(&measures).map_err(|e| ApiError::Internal(e.to_string()))?;
    let info = state
        .shared
        .store
        .put_ground_motion(tenant, name, motion, &source, &measures_json)
        .await?;
    let location = format!("/v1/ground-motions/{}", info.id);
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, location)],
        Json(GroundMotionOut {
            ground_motion: info,
            source,
            measures,
        }),
    )
        .into_response())
}

/// A stored ground motion: its listing, what was read and its intensity measures.
#[derive(Serialize, utoipa::ToSchema)]
pub struct GroundMotionOut {
    /// The listing.
    pub ground_motion: GroundMotionInfo,
    /// What was read, as the readers report it: for an upload the `files` (each with
    /// its `metadata`: format, event, station, start time, the readers' notes; and its
    /// `components`), the axis map `axes` and the `mapping` done; for a synthetic record
    /// its `synthetic` spec and `notes`.
    #[schema(value_type = Object)]
    pub source: serde_json::Value,
    /// The intensity measures on the deck axes.
    pub measures: DeckAxesMeasures,
}

/// The intensity measures of a ground motion on the deck axes X, Y, Z (what a vehicle
/// off the deck feels).
#[derive(Debug, Default, Serialize, Deserialize, utoipa::ToSchema)]
pub struct DeckAxesMeasures {
    /// The largest PGA of the three axes [m/s^2].
    #[serde(default)]
    pub pga_m_s2: Option<f64>,
    /// The JMA instrumental intensity as reported (one decimal).
    #[serde(default)]
    pub jma_intensity: Option<f64>,
    /// Its class (`"5-"`, `"6+"` ...).
    #[serde(default)]
    pub jma_class: Option<String>,
    /// Every measure, per axis and of the record.
    #[serde(default)]
    pub axes: Option<crate::measures::RecordMeasures>,
    /// Why the measures could not be computed (a record too short, say).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The measures of a motion on the deck axes: what vehicles feel off the deck.
pub(crate) fn deck_axes_measures(motion: &crate::sim::GroundMotion) -> DeckAxesMeasures {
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
    match measure(&[("deck axes".to_owned(), axes_record)], &[], None, 0.05) {
        Ok(r) => DeckAxesMeasures {
            pga_m_s2: Some(r.pga_m_s2),
            jma_intensity: r.jma_intensity,
            jma_class: r.jma_class,
            axes: Some(r.measures),
            error: None,
        },
        Err(e) => DeckAxesMeasures {
            error: Some(e),
            ..DeckAxesMeasures::default()
        },
    }
}

/// `POST /v1/ground-motions/synthetic`.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"name": "firm ground, 0.3 g", "spec": {"filter": {"kind": "kanai_tajimi", "f_g_hz": 2.5, "zeta_g": 0.6}, "pga_m_s2": [2.9, 2.9, 1.9], "seed": 1}}))]
pub struct SyntheticRequest {
    /// A name (default: `synthetic`).
    #[serde(default)]
    pub name: Option<String>,
    /// The motion: `filter` (`kanai_tajimi` with `f_g_hz`, `zeta_g`, or `clough_penzien`
    /// adding `f_f_hz`, `zeta_f`), `envelope` (`saragoni_hart` with `epsilon`, `eta`;
    /// `trapezoidal` with `rise_end_s`, `decay_start_s`), `pga_m_s2` [X, Y, Z], `seed`,
    /// `dt_s`, `duration_s`, `match_spectrum` (`periods_s`, `sa_m_s2`); docs/inputs.md.
    #[schema(value_type = Object)]
    pub spec: crate::synth::SyntheticSpec,
}

/// `POST /v1/ground-motions/synthetic`: a synthetic record, stored like an uploaded one.
#[utoipa::path(post, path = "/v1/ground-motions/synthetic", tag = "ground-motions",
    request_body = SyntheticRequest,
    responses(
        (status = 201, description = "Generated (deterministic for its seed) and stored on the deck axes with its intensity measures; `Location` names it", body = GroundMotionOut),
        (status = 400, description = "A field of the spec is out of range (named)", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn create_synthetic_ground_motion(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    body: Result<Json<SyntheticRequest>, axum::extract::rejection::JsonRejection>,
) -> Result<Response, ApiError> {
    let Json(request) = body.map_err(super::state::json_error)?;
    let name = request.name.unwrap_or_else(|| "synthetic".to_owned());
    super::state::check_text("name", &name, 200)?;
    let spec = request.spec;
    let (motion, source, measures) = off_thread(move || {
        let made = crate::synth::synthesize(&spec).map_err(|e| format!("spec.{e}"))?;
        let [x, y, z] = made.accel_m_s2;
        let motion =
            crate::sim::GroundMotion::new(made.dt_s, x, y, z).map_err(|e| e.to_string())?;
        let measures = deck_axes_measures(&motion);
        let source = json!({"synthetic": spec, "notes": made.notes});
        Ok::<_, String>((motion, source, measures))
    })
    .await?;
    store_ground_motion(&state, &tenant, &name, &motion, source, measures).await
}

/// `GET /v1/ground-motions`: a page, oldest first.
#[utoipa::path(get, path = "/v1/ground-motions", tag = "ground-motions",
    params(super::paging::PageQuery),
    responses(
        (status = 200, description = "A page of your ground motions, oldest first; `next_after` is the cursor of the next page (null on the last)", body = GroundMotionPage),
        (status = 400, description = "`limit` out of range", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn list_ground_motions(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Query(q): Query<super::paging::PageQuery>,
) -> Result<Response, ApiError> {
    let limit = q.limit()?;
    let items = state
        .shared
        .store
        .list_ground_motions(&tenant, q.after.as_deref(), limit)
        .await?;
    let next = super::paging::next_after(&items, limit, |i| i.id.clone());
    Ok(Json(GroundMotionPage {
        items,
        next_after: next,
    })
    .into_response())
}

/// A page of ground motions.
#[derive(Serialize, utoipa::ToSchema)]
#[schema(example = json!({"items": [{"id": "8c1f0f9e-5d7a-4f2e-9a57-3d2b8f3c1e10", "name": "elcentro", "created_at": "2026-12-12T13:48:46.123456Z", "dt_s": 0.02, "samples": 2688, "duration_s": 53.74}], "next_after": null}))]
pub struct GroundMotionPage {
    /// The ground motions, oldest first.
    pub items: Vec<GroundMotionInfo>,
    /// The cursor of the next page (`after=`); null on the last.
    pub next_after: Option<String>,
}

/// `GET /v1/ground-motions/{id}`: listing, source and intensity measures.
#[utoipa::path(get, path = "/v1/ground-motions/{id}", tag = "ground-motions",
    params(("id" = String, Path, description = "The ground motion's id")),
    responses(
        (status = 200, description = "The listing (`ground_motion`), what was read (`source`: files, formats, metadata, axis mapping) and the intensity measures (`measures`)", body = GroundMotionOut),
        (status = 404, description = "No such ground motion", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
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
    let source = serde_json::from_str(&source).unwrap_or(serde_json::Value::Null);
    let measures = serde_json::from_str(&measures).unwrap_or_else(|e| DeckAxesMeasures {
        error: Some(format!("the stored measures cannot be read: {e}")),
        ..DeckAxesMeasures::default()
    });
    Ok(Json(GroundMotionOut {
        ground_motion: info,
        source,
        measures,
    })
    .into_response())
}

/// `GET /v1/ground-motions/{id}/series`: the samples on the deck axes, columnar.
#[utoipa::path(get, path = "/v1/ground-motions/{id}/series", tag = "ground-motions",
    params(("id" = String, Path, description = "The ground motion's id")),
    responses(
        (status = 200, description = "The samples on the deck axes [m/s2], columnar", body = GroundMotionSeries),
        (status = 404, description = "No such ground motion", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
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
    Ok(Json(GroundMotionSeries {
        dt_s: g.dt_s(),
        x_m_s2: g.component(0).to_vec(),
        y_m_s2: g.component(1).to_vec(),
        z_m_s2: g.component(2).to_vec(),
    })
    .into_response())
}

/// A ground motion's samples on the deck axes.
#[derive(Serialize, utoipa::ToSchema)]
#[schema(example = json!({"dt_s": 0.01, "x_m_s2": [0.0, 0.012], "y_m_s2": [0.0, 0.031], "z_m_s2": [0.0, -0.004]}))]
pub struct GroundMotionSeries {
    /// Sample interval [s].
    pub dt_s: f64,
    /// Along the deck [m/s^2].
    pub x_m_s2: Vec<f64>,
    /// Lateral [m/s^2].
    pub y_m_s2: Vec<f64>,
    /// Vertical [m/s^2].
    pub z_m_s2: Vec<f64>,
}

/// `DELETE /v1/ground-motions/{id}`: refused while a job or a bridge response uses it.
#[utoipa::path(delete, path = "/v1/ground-motions/{id}", tag = "ground-motions",
    params(("id" = String, Path, description = "The ground motion's id")),
    responses(
        (status = 204, description = "Deleted"),
        (status = 404, description = "No such ground motion", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "A queued or running simulation or a bridge response uses it", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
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
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct BridgeResponseQuery {
    /// The ground motion this deck response is the bridge's answer to.
    ground_motion: String,
    /// A stored bridge whose node table to use (instead of a `nodes` part).
    bridge: Option<String>,
    /// A name (default: the first response file's name).
    name: Option<String>,
    /// `opensees`, `csv` or `json` (default: from the file extension).
    #[param(value_type = Option<String>, example = "opensees")]
    format: Option<DeckFormat>,
    /// The accelerations are relative to the ground (default false: absolute).
    #[serde(default)]
    relative: bool,
    /// Units of the accelerations (default m/s^2).
    units: Option<String>,
    /// A deck response that ends before the ground motion (computed under another record,
    /// or an analysis cut short) is refused (`refuse`, the default); `accept` stores it as
    /// it is, runs end where its data ends, and its notes say so.
    #[serde(default)]
    #[param(inline)]
    mismatch: RecordMismatch,
}

/// `POST /v1/bridge-responses`: multipart with a `nodes` part (the node table), the
/// response files (parts named `X`, `Y`, `Z`, `RX`, or files named `*_X` ...), and
/// optionally one `recorder` part per response file with its OpenSees recorder command.
#[utoipa::path(post, path = "/v1/bridge-responses", tag = "bridges",
    params(BridgeResponseQuery),
    request_body(content = super::forms::BridgeResponseFiles, content_type = "multipart/form-data",
        description = "Parts: `nodes` (the deck node table, unless `bridge` is given), the response files (parts `X`, `Y`, `Z`, `RX`, or files named `*_X` ...: OpenSees recorder output, wide CSV or JSON as docs/inputs.md describes), and optionally one `recorder` part per response file with its OpenSees recorder command"),
    responses(
        (status = 201, description = "Stored as absolute accelerations; `Location` names it", body = BridgeResponseOut,
            example = json!({"bridge_response": {"id": "5b7c1d2e-0f3a-4b6c-8d9e-1a2b3c4d5e6f", "name": "deck_accel_X.out", "created_at": "2026-12-12T13:48:46.123456Z", "ground_motion_id": "8c1f0f9e-5d7a-4f2e-9a57-3d2b8f3c1e10", "bridge_id": null, "dt_s": 0.01, "steps": 3619, "nodes": 91, "has_torsion": false}, "nodes": [{"id": "1001", "chainage_m": 0.0}], "notes": [], "record": {"ground_duration_s": 36.18, "ground_dt_s": 0.01, "deck_duration_s": 36.18, "deck_dt_s": 0.01, "mismatch_accepted": false}})),
        (status = 400, description = "A file cannot be read or does not fit the node table or the ground motion (the problem names the file, line and node)", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 413, description = "Larger than the upload limit", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 503, description = "Too many uploads at once; retry after `Retry-After` seconds", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn upload_bridge_response(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    query: Result<Query<BridgeResponseQuery>, QueryRejection>,
    request: Request,
) -> Result<Response, ApiError> {
    // The body first, as for records: errors then reach a client that is still sending.
    let files = uploads(request, "deck.json").await?;
    let Query(query) = query.map_err(super::state::query_error)?;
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
    let stored_table = match &query.bridge {
        None => None,
        Some(id) => {
            let (_, file, text) = state
                .shared
                .store
                .bridge(&tenant, id)
                .await?
                .ok_or_else(|| ApiError::BadRequest(format!("bridge: no bridge {id}")))?;
            Some((file, text))
        }
    };
    if stored_table.is_some() && files.iter().any(|u| u.field == "nodes") {
        return Err(ApiError::BadRequest(
            "give the node table as `bridge=ID` or as a `nodes` part, not both".into(),
        ));
    }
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
    if let Some(name) = &query.name {
        super::state::check_text("name", name, 200)?;
    }
    let name = query.name.clone();
    let (format, relative, mismatch) = (query.format, query.relative, query.mismatch);
    let built = off_thread(move || {
        let text = |u: &Upload| {
            std::str::from_utf8(&u.bytes).map(str::to_owned).map_err(|e| format!("{}: not UTF-8 text: {e}", u.name))
        };
        let mut table = stored_table;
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
        let recording = read_deck_files(table_ref, &named, &options).map_err(|e| e.to_string())?;
        let file = responses.first().map(|(n, _)| n.clone()).unwrap_or_default();
        let (deck, mut notes) = absolute_deck(&recording, &ground, &file).map_err(|e| e.to_string())?;
        let (fit, note) = record_fit(&deck, &ground, mismatch, &file).map_err(|e| e.to_string())?;
        notes.extend(note);
        // The solver must accept it before it is stored.
        deck.deck_response(&file).map_err(|e| e.to_string())?;
        let nodes: Vec<_> = recording.nodes.iter().map(|n| json!({"id": n.id, "chainage_m": n.chainage_m})).collect();
        let source = json!({"files": responses.iter().map(|(n, _)| n).collect::<Vec<_>>(), "nodes": nodes,
                            "chainage_m": deck.chainage_m, "notes": notes, "record": fit});
        Ok::<_, String>((name.unwrap_or(file), deck, source))
    })
    .await?;
    let (name, deck, source) = built;
    let info = state
        .shared
        .store
        .put_bridge_response(
            &tenant,
            &name,
            (&query.ground_motion, query.bridge.as_deref()),
            &deck,
            &source,
        )
        .await?;
    let location = format!("/v1/bridge-responses/{}", info.id);
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, location)],
        Json(BridgeResponseOut::new(info, &source)),
    )
        .into_response())
}

/// A stored deck response: its listing, deck nodes and the readers' notes.
#[derive(Serialize, utoipa::ToSchema)]
pub struct BridgeResponseOut {
    /// The listing.
    pub bridge_response: BridgeResponseInfo,
    /// Its deck nodes, by increasing chainage.
    pub nodes: Vec<crate::input::bridge::DeckNode>,
    /// What the readers (or the modal computation) noted.
    pub notes: Vec<String>,
    /// The record it was computed under and how the two fit (absent on responses stored
    /// before it was recorded).
    pub record: Option<RecordFit>,
}

impl BridgeResponseOut {
    /// The answer from a listing and the stored source (`nodes`, `notes`).
    pub(crate) fn new(info: BridgeResponseInfo, source: &serde_json::Value) -> Self {
        BridgeResponseOut {
            bridge_response: info,
            nodes: serde_json::from_value(source["nodes"].clone()).unwrap_or_default(),
            notes: serde_json::from_value(source["notes"].clone()).unwrap_or_default(),
            record: serde_json::from_value(source["record"].clone()).ok(),
        }
    }
}

/// The notes every result on `fields` carries: for each field whose deck response was
/// stored with `mismatch=accept`, what does not fit (prefixed by the field's index where
/// there are several).
pub(crate) async fn accepted_mismatches<'a>(
    state: &ApiState,
    fields: impl IntoIterator<Item = &'a super::request::FieldRef>,
) -> Result<Vec<String>, ApiError> {
    let fields: Vec<_> = fields.into_iter().collect();
    let mut notes = Vec::new();
    for (i, field) in fields.iter().enumerate() {
        let Some((_, Some(response))) = field.inputs() else {
            continue;
        };
        let Some((_, source)) = state.shared.store.bridge_response(response).await? else {
            continue;
        };
        let source: serde_json::Value = serde_json::from_str(&source).unwrap_or_default();
        let record: Option<RecordFit> = serde_json::from_value(source["record"].clone()).ok();
        if !record.is_some_and(|r| r.mismatch_accepted) {
            continue;
        }
        let stored: Vec<String> =
            serde_json::from_value(source["notes"].clone()).unwrap_or_default();
        let prefix = if fields.len() > 1 {
            format!("field {i}: ")
        } else {
            String::new()
        };
        notes.extend(
            stored
                .iter()
                .filter(|n| n.starts_with(crate::input::assemble::MISMATCH_ACCEPTED))
                .map(|n| format!("{prefix}bridge response {response}: {n}")),
        );
    }
    Ok(notes)
}

/// `GET /v1/bridge-responses/{id}`.
#[utoipa::path(get, path = "/v1/bridge-responses/{id}", tag = "bridges",
    params(("id" = String, Path, description = "The bridge response's id")),
    responses(
        (status = 200, description = "The listing (`bridge_response`), its deck nodes and the readers' notes", body = BridgeResponseOut),
        (status = 404, description = "No such bridge response", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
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
    Ok(Json(BridgeResponseOut::new(info, &source)).into_response())
}

/// A page of bridge responses.
#[derive(Serialize, utoipa::ToSchema)]
pub struct BridgeResponsePage {
    /// The bridge responses, oldest first.
    pub items: Vec<BridgeResponseInfo>,
    /// The cursor of the next page (`after=`); null on the last.
    pub next_after: Option<String>,
}

/// `GET /v1/bridge-responses`: a page, oldest first.
#[utoipa::path(get, path = "/v1/bridge-responses", tag = "bridges",
    params(super::paging::PageQuery),
    responses(
        (status = 200, description = "A page of your bridge responses (uploaded and computed), oldest first; `next_after` is the cursor of the next page (null on the last)", body = BridgeResponsePage),
    ))]
pub async fn list_bridge_responses(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    query: Result<Query<super::paging::PageQuery>, QueryRejection>,
) -> Result<Json<BridgeResponsePage>, ApiError> {
    let Query(q) = query.map_err(super::state::query_error)?;
    let limit = q.limit()?;
    let items = state
        .shared
        .store
        .list_bridge_responses(&tenant, q.after.as_deref(), limit)
        .await?;
    let next_after = super::paging::next_after(&items, limit, |i| i.id.clone());
    Ok(Json(BridgeResponsePage { items, next_after }))
}

/// `DELETE /v1/bridge-responses/{id}`: refused while a queued or running job uses it.
#[utoipa::path(delete, path = "/v1/bridge-responses/{id}", tag = "bridges",
    params(("id" = String, Path, description = "The bridge response's id")),
    responses(
        (status = 204, description = "Deleted (jobs that ended keep their results)"),
        (status = 404, description = "No such bridge response", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 409, description = "A queued or running job uses it (the problem names them)", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn delete_bridge_response(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    require_owned(&state, InputTable::BridgeResponses, &id, &tenant).await?;
    match state.shared.store.delete_bridge_response(&id).await? {
        None => Err(ApiError::NotFound(format!("no bridge response {id}"))),
        Some(users) if !users.is_empty() => Err(ApiError::Conflict(format!(
            "bridge response {id} is used by the queued or running jobs {}: cancel them or wait for them to end",
            users.join(", ")
        ))),
        Some(_) => {
            state.shared.fields.evict(&id);
            Ok(StatusCode::NO_CONTENT.into_response())
        }
    }
}
