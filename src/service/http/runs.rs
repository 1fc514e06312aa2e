//! What every kind of job gives beside its state: its Server-Sent Events stream, and the
//! kept time histories of its runs (JSON, CSV or SVG), for simulations and studies alike.

use axum::extract::{Path, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;

use super::auth::Tenant;
use super::error::ApiError;
use super::state::{collection_of, find, find_kind, job_out, ApiState};
use super::studies;
use crate::service::store::{Job, JobState};

/// The event stream's description, the same for every kind of job.
const EVENTS_200: &str = "Server-Sent Events: `state` and `progress` events, each a JobOut as JSON, from the job's state now to its end";

/// `GET /v1/simulations/{id}/events`: Server-Sent Events of the job's state and
/// progress, from its state at connection to its end, so dashboards need not poll.
#[utoipa::path(get, path = "/v1/simulations/{id}/events", tag = "simulations",
    params(("id" = String, Path, description = "The simulation's id")),
    responses(
        (status = 200, description = EVENTS_200, content_type = "text/event-stream", body = String,
            example = "event: progress\ndata: {\"id\":\"0b9e6a52-3f7e-4c55-9d61-6f1c2a7d8e90\",\"state\":\"running\",\"runs_done\":1,\"runs_total\":2,\"progress\":0.5}\n\n"),
        (status = 308, description = "The id is a study's or a deck-response job's: its stream's path (these paths answered for every kind before; this redirect stays for one release)"),
        (status = 404, description = "No such simulation", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn events(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find(&state, &id, &tenant).await?;
    if job.kind != "simulation" {
        return Ok(moved(&format!(
            "/v1/{}/{id}/events",
            collection_of(&job.kind)
        )));
    }
    job_events(&state, job).await
}

/// `GET /v1/studies/{id}/events`.
#[utoipa::path(get, path = "/v1/studies/{id}/events", tag = "studies",
    params(("id" = String, Path, description = "The study's id")),
    responses(
        (status = 200, description = EVENTS_200, content_type = "text/event-stream", body = String),
        (status = 404, description = "No such study", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn study_events(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "study").await?;
    job_events(&state, job).await
}

/// `GET /v1/response-jobs/{id}/events`.
#[utoipa::path(get, path = "/v1/response-jobs/{id}/events", tag = "bridges",
    params(("id" = String, Path, description = "The deck-response job's id")),
    responses(
        (status = 200, description = EVENTS_200, content_type = "text/event-stream", body = String),
        (status = 404, description = "No such deck-response job", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn response_job_events(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "deck_response").await?;
    job_events(&state, job).await
}

/// 308 Permanent Redirect to `location` (the method and body are kept).
pub(crate) fn moved(location: &str) -> Response {
    (
        StatusCode::PERMANENT_REDIRECT,
        [(header::LOCATION, location.to_owned())],
    )
        .into_response()
}

/// The Server-Sent Events of `job` until it ends.
pub async fn job_events(state: &ApiState, job: Job) -> Result<Response, ApiError> {
    use axum::response::sse::{Event, KeepAlive, Sse};
    use tokio::sync::broadcast::error::RecvError;

    let id = job.id.clone();
    let changes = state.shared.changes.subscribe();
    let store = state.shared.store.clone();
    let event = |job: Job| {
        let name = if job.state == JobState::Running {
            "progress"
        } else {
            "state"
        };
        Event::default()
            .event(name)
            .json_data(job_out(job))
            .unwrap_or_default()
    };
    // State: (changes, the last job sent, whether the stream is over).
    let stream = futures_util::stream::unfold(
        (changes, Some(job), false),
        move |(mut changes, pending, over)| {
            let (store, id) = (store.clone(), id.clone());
            async move {
                if over {
                    return None;
                }
                if let Some(job) = pending {
                    let end = job.state.is_final();
                    return Some((
                        Ok::<_, std::convert::Infallible>(event(job)),
                        (changes, None, end),
                    ));
                }
                loop {
                    match changes.recv().await {
                        Ok(changed) if changed != id => continue,
                        Ok(_) | Err(RecvError::Lagged(_)) => {}
                        Err(RecvError::Closed) => return None,
                    }
                    if let Ok(Some(job)) = store.job(&id).await {
                        let end = job.state.is_final();
                        return Some((Ok(event(job)), (changes, None, end)));
                    }
                }
            }
        },
    );
    Ok(Sse::new(stream)
        .keep_alive(KeepAlive::default())
        .into_response())
}

/// Query of the history endpoint.
#[derive(Debug, serde::Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct HistoryQuery {
    /// Comma-separated channel names (default: all that were kept).
    channels: Option<String>,
    /// Keep every n-th stored sample (default 1).
    #[param(minimum = 1)]
    decimation: Option<usize>,
}

/// What the history endpoints answer with 200.
const HISTORY_200: &str = "Columns `t_s` and one per channel (JSON, the default), CSV with `Accept: text/csv`, or a plot of the chosen channels (by default the felt excitation of the paper's Figs. 3-4 and the lateral displacement) with `Accept: image/svg+xml` or `image/png`";

/// `GET /v1/simulations/{id}/runs/{index}/history`: the kept time histories of one run,
/// as JSON columns or, with `Accept: text/csv`, as CSV.
#[utoipa::path(get, path = "/v1/simulations/{id}/runs/{index}/history", tag = "simulations",
    params(
        ("id" = String, Path, description = "The simulation's id"),
        ("index" = i64, Path, description = "The run's index in the submission, from 0", minimum = 0),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = HISTORY_200, content(
            (HistoryColumns = "application/json"),
            (String = "text/csv", example = "t_s,lat_disp_rel_m\n0,0\n0.025,0.0001\n"),
            (String = "image/svg+xml"),
            (super::forms::PngImage = "image/png"))),
        (status = 308, description = "The id is a study's: the path under `/v1/studies` (this path answered for studies before; the redirect stays for one release)"),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such simulation, or its time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn history(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    query: axum::extract::Query<HistoryQuery>,
    headers: HeaderMap,
    uri: axum::http::Uri,
) -> Result<Response, ApiError> {
    let job = find(&state, &id, &tenant).await?;
    if job.kind == "study" {
        let query = uri.query().map(|q| format!("?{q}")).unwrap_or_default();
        return Ok(moved(&format!(
            "/v1/studies/{id}/runs/{index}/history{query}"
        )));
    }
    if job.kind != "simulation" {
        return Err(ApiError::NotFound(format!("no simulation {id}")));
    }
    run_history(&state, job, index, &query, &headers, &tenant).await
}

/// `GET /v1/studies/{id}/runs/{index}/history`: a study run's kept time histories.
#[utoipa::path(get, path = "/v1/studies/{id}/runs/{index}/history", tag = "studies",
    params(
        ("id" = String, Path, description = "The study's id"),
        ("index" = i64, Path, description = "The run's index in the study, from 0 (one named in the study's `history.runs`)", minimum = 0),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = HISTORY_200, content(
            (HistoryColumns = "application/json"),
            (String = "text/csv"),
            (String = "image/svg+xml"),
            (super::forms::PngImage = "image/png"))),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such study, or the run's time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn study_history(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    query: axum::extract::Query<HistoryQuery>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "study").await?;
    run_history(&state, job, index, &query, &headers, &tenant).await
}

/// `GET /v1/simulations/{id}/runs/{index}/history.csv`: as CSV, whatever `Accept` says
/// (a generated client sends none, and reads the first media type declared).
#[utoipa::path(get, path = "/v1/simulations/{id}/runs/{index}/history.csv", tag = "simulations",
    params(
        ("id" = String, Path, description = "The simulation's id"),
        ("index" = i64, Path, description = "The run's index in the submission, from 0", minimum = 0),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = "A header `t_s,<channel>...` and one row per kept sample", content_type = "text/csv", body = String,
            example = "t_s,lat_disp_rel_m\n0,0\n0.025,0.0001\n"),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such simulation, or its time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn history_csv(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    query: axum::extract::Query<HistoryQuery>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "simulation").await?;
    run_history(&state, job, index, &query, &as_accept("text/csv"), &tenant).await
}

/// `GET /v1/simulations/{id}/runs/{index}/history.svg`: the plot of the chosen channels.
#[utoipa::path(get, path = "/v1/simulations/{id}/runs/{index}/history.svg", tag = "simulations",
    params(
        ("id" = String, Path, description = "The simulation's id"),
        ("index" = i64, Path, description = "The run's index in the submission, from 0", minimum = 0),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = HISTORY_PLOT_200, content_type = "image/svg+xml", body = String),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such simulation, or its time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn history_svg(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    query: axum::extract::Query<HistoryQuery>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "simulation").await?;
    run_history(
        &state,
        job,
        index,
        &query,
        &as_accept("image/svg+xml"),
        &tenant,
    )
    .await
}

/// `GET /v1/studies/{id}/runs/{index}/history.csv`.
#[utoipa::path(get, path = "/v1/studies/{id}/runs/{index}/history.csv", tag = "studies",
    params(
        ("id" = String, Path, description = "The study's id"),
        ("index" = i64, Path, description = "The run's index in the study, from 0", minimum = 0),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = "A header `t_s,<channel>...` and one row per kept sample", content_type = "text/csv", body = String),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such study, or the run's time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn study_history_csv(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    query: axum::extract::Query<HistoryQuery>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "study").await?;
    run_history(&state, job, index, &query, &as_accept("text/csv"), &tenant).await
}

/// `GET /v1/studies/{id}/runs/{index}/history.svg`.
#[utoipa::path(get, path = "/v1/studies/{id}/runs/{index}/history.svg", tag = "studies",
    params(
        ("id" = String, Path, description = "The study's id"),
        ("index" = i64, Path, description = "The run's index in the study, from 0", minimum = 0),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = "The chosen channels against time, titled with vehicle, speed, origin, PGA and earthquake", content_type = "image/svg+xml", body = String),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such study, or the run's time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn study_history_svg(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    query: axum::extract::Query<HistoryQuery>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "study").await?;
    run_history(
        &state,
        job,
        index,
        &query,
        &as_accept("image/svg+xml"),
        &tenant,
    )
    .await
}

const HISTORY_PLOT_200: &str = "The chosen channels against record time in panels by quantity (accelerations, displacements, angles, forces in kN), the summary window shaded and the lane limit drawn at ± on the lateral displacement; by default the felt excitation of the paper's Figs. 3-4 and the lateral displacement. Titled with vehicle, speed and earthquake; docs/plots.md";

/// `GET /v1/simulations/{id}/runs/{index}/history.png`: the plot as a PNG.
#[utoipa::path(get, path = "/v1/simulations/{id}/runs/{index}/history.png", tag = "simulations",
    params(
        ("id" = String, Path, description = "The simulation's id"),
        ("index" = i64, Path, description = "The run's index in the submission, from 0", minimum = 0),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = HISTORY_PLOT_200, content_type = "image/png", body = super::forms::PngImage),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such simulation, or its time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn history_png(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    query: axum::extract::Query<HistoryQuery>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "simulation").await?;
    run_history(&state, job, index, &query, &as_accept("image/png"), &tenant).await
}

/// `GET /v1/studies/{id}/runs/{index}/history.png`.
#[utoipa::path(get, path = "/v1/studies/{id}/runs/{index}/history.png", tag = "studies",
    params(
        ("id" = String, Path, description = "The study's id"),
        ("index" = i64, Path, description = "The run's index in the study, from 0", minimum = 0),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = HISTORY_PLOT_200, content_type = "image/png", body = super::forms::PngImage),
        (status = 400, description = "An unknown channel or decimation 0", body = super::openapi::Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such study, or the run's time histories were not kept", body = super::openapi::Problem, content_type = "application/problem+json"),
    ))]
pub async fn study_history_png(
    State(state): State<ApiState>,
    Tenant(tenant): Tenant,
    Path((id, index)): Path<(String, i64)>,
    query: axum::extract::Query<HistoryQuery>,
) -> Result<Response, ApiError> {
    let job = find_kind(&state, &id, &tenant, "study").await?;
    run_history(&state, job, index, &query, &as_accept("image/png"), &tenant).await
}

/// Headers that ask for `media`.
fn as_accept(media: &'static str) -> HeaderMap {
    let mut headers = HeaderMap::new();
    headers.insert(header::ACCEPT, header::HeaderValue::from_static(media));
    headers
}

/// One run's kept histories, as JSON columns, CSV or an SVG plot (by `Accept`).
pub async fn run_history(
    state: &ApiState,
    job: Job,
    index: i64,
    query: &HistoryQuery,
    headers: &HeaderMap,
    tenant: &str,
) -> Result<Response, ApiError> {
    let id = job.id.clone();
    let (names, columns) = state.shared.store.run_history(&id, index).await?.ok_or_else(|| {
        ApiError::NotFound(format!(
            "no time histories of run {index} of simulation {id} (ask for them with \"history\" when submitting)"
        ))
    })?;
    let step = crate::bounds::DECIMATION
        .check_count("decimation", query.decimation.unwrap_or(1))
        .map_err(|e| ApiError::BadRequest(e.to_string()))?;
    let accept = headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default();
    let image = if accept.contains("image/svg+xml") {
        Some(crate::plot::Format::Svg)
    } else if accept.contains("image/png") {
        Some(crate::plot::Format::Png)
    } else {
        None
    };
    let csv = accept.contains("text/csv");
    let wanted: Vec<usize> = match &query.channels {
        // A plot shows the paper's Figs. 3-4 and the lateral displacement by default
        // (those of them kept); the columns, every channel.
        None if image.is_some() => {
            let default: Vec<usize> = crate::plot::DEFAULT_HISTORY_CHANNELS
                .iter()
                .filter_map(|d| names.iter().position(|n| n == d))
                .collect();
            if default.is_empty() {
                (0..names.len()).collect()
            } else {
                default
            }
        }
        None => (0..names.len()).collect(),
        Some(list) => list
            .split(',')
            .map(|n| {
                names.iter().position(|m| m == n.trim()).ok_or_else(|| {
                    ApiError::BadRequest(format!(
                        "channels: `{n}` was not kept; kept: {}",
                        names.join(", ")
                    ))
                })
            })
            .collect::<Result<_, _>>()?,
    };
    let pick = |column: &Vec<f64>| -> Vec<f64> { column.iter().step_by(step).copied().collect() };
    if let Some(format) = image {
        let chosen: Vec<(String, Vec<f64>)> = wanted
            .iter()
            .map(|&i| (names[i].clone(), pick(&columns[i + 1])))
            .collect();
        let (title, run) = studies::run_plot_context(state, &job, index, tenant).await?;
        let figure = crate::plot::history(&title, &pick(&columns[0]), &chosen, run);
        return studies::plot_response(&figure, format);
    }
    if csv {
        let t = pick(&columns[0]);
        let chosen: Vec<Vec<f64>> = wanted.iter().map(|&i| pick(&columns[i + 1])).collect();
        let mut out = String::from("t_s");
        for &i in &wanted {
            out.push(',');
            out.push_str(&names[i]);
        }
        out.push('\n');
        for (k, tk) in t.iter().enumerate() {
            out.push_str(&tk.to_string());
            for c in &chosen {
                out.push(',');
                out.push_str(&c[k].to_string());
            }
            out.push('\n');
        }
        return Ok(([(header::CONTENT_TYPE, "text/csv")], out).into_response());
    }
    let channels = wanted
        .iter()
        .map(|&i| (names[i].clone(), pick(&columns[i + 1])))
        .collect();
    Ok(Json(HistoryColumns {
        t_s: pick(&columns[0]),
        channels,
    })
    .into_response())
}

/// A run's kept time histories as JSON columns: `t_s` and one array per channel, each
/// named with its unit (`lat_disp_rel_m`, `felt_accel_y_m_s2`, ...).
#[derive(Serialize, utoipa::ToSchema)]
#[schema(example = json!({"t_s": [0.0, 0.025], "lat_disp_rel_m": [0.0, 0.0001]}))]
pub struct HistoryColumns {
    /// Record time of each kept sample [s].
    pub t_s: Vec<f64>,
    /// The channels asked for, by name, one value per entry of `t_s`.
    #[serde(flatten)]
    pub channels: std::collections::BTreeMap<String, Vec<f64>>,
}
