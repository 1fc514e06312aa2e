//! The router: every route with its documentation, the limits and the request layers.
//! Handlers live in one module per resource; none of them imports this one.

use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Router;

use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use super::error::ApiError;
use super::openapi::ApiDoc;
use super::state::ApiState;
use super::{
    bridge_models, bridges, events, in_service, jobs, keys, operations, runs, simulations, stream,
    studies, uploads, vehicles, webhooks,
};

/// Sheds what a concurrency limit refuses: 503 with `Retry-After` and a problem
/// document, so a burst never queues without bound inside the server.
fn shed_beyond(
    limit: usize,
    what: &'static str,
) -> impl tower::Layer<
    axum::routing::Route,
    Service: tower::Service<
        axum::extract::Request,
        Response = Response,
        Error = std::convert::Infallible,
        Future: Send + 'static,
    > + Clone
                 + Send
                 + Sync
                 + 'static,
> + Clone
       + Send
       + Sync
       + 'static {
    tower::ServiceBuilder::new()
        .layer(axum::error_handling::HandleErrorLayer::new(
            move |_: tower::BoxError| async move {
                ApiError::Overloaded(format!(
                    "more than {limit} {what} at once; retry in a second"
                ))
            },
        ))
        .load_shed()
        .concurrency_limit(limit.max(1))
}

/// Health and metrics: all a worker process serves.
fn operations_routes() -> OpenApiRouter<ApiState> {
    OpenApiRouter::new()
        .routes(routes!(operations::healthz))
        .routes(routes!(operations::readyz))
        .routes(routes!(operations::metrics))
}

/// The JSON API's routes, documented (JSON bodies keep axum's 2 MB default limit).
fn json_routes() -> OpenApiRouter<ApiState> {
    OpenApiRouter::new()
        .routes(routes!(simulations::submit, jobs::list_simulations))
        .routes(routes!(simulations::status, jobs::delete_simulation))
        .routes(routes!(jobs::list_jobs))
        .routes(routes!(keys::list_keys, keys::create_key))
        .routes(routes!(keys::get_key, keys::revoke_key))
        .routes(routes!(simulations::result))
        .routes(routes!(simulations::cancel))
        .routes(routes!(runs::events))
        .routes(routes!(runs::history))
        .routes(routes!(runs::study_events))
        .routes(routes!(runs::study_history))
        .routes(routes!(runs::history_csv))
        .routes(routes!(runs::history_svg))
        .routes(routes!(runs::history_png))
        .routes(routes!(runs::study_history_csv))
        .routes(routes!(runs::study_history_svg))
        .routes(routes!(runs::study_history_png))
        .routes(routes!(runs::response_job_events))
        .routes(routes!(uploads::list_ground_motions))
        .routes(routes!(
            uploads::get_ground_motion,
            uploads::delete_ground_motion
        ))
        .routes(routes!(uploads::get_ground_motion_series))
        .routes(routes!(
            uploads::get_bridge_response,
            uploads::delete_bridge_response
        ))
        .routes(routes!(uploads::list_bridge_responses))
        .routes(routes!(bridge_models::list_bridge_models))
        .routes(routes!(bridges::create_bridge, bridges::list_bridges))
        .routes(routes!(bridges::get_bridge, bridges::delete_bridge))
        .routes(routes!(
            bridge_models::get_bridge_model,
            bridge_models::delete_bridge_model
        ))
        .routes(routes!(uploads::create_synthetic_ground_motion))
        .routes(routes!(bridge_models::compute_response))
        .routes(routes!(
            bridge_models::get_response_job,
            jobs::delete_response_job
        ))
        .routes(routes!(jobs::list_response_jobs))
        .routes(routes!(bridge_models::cancel_response_job))
        .routes(routes!(vehicles::list_vehicles, vehicles::create_vehicle))
        .routes(routes!(vehicles::get_vehicle, vehicles::delete_vehicle))
        .routes(routes!(studies::submit_study, jobs::list_studies))
        .routes(routes!(studies::get_study, jobs::delete_study))
        .routes(routes!(studies::cancel_study))
        .routes(routes!(studies::study_runs))
        .routes(routes!(studies::study_curves))
        .routes(routes!(studies::study_fragility))
        .routes(routes!(studies::study_ranking))
        .routes(routes!(studies::study_plot))
        .routes(routes!(in_service::list_in_service))
        .routes(routes!(
            in_service::put_service,
            in_service::get_service,
            in_service::delete_service
        ))
        .routes(routes!(in_service::put_traffic, in_service::get_traffic))
        .routes(routes!(in_service::bridge_status))
        .routes(routes!(events::get_event))
        .routes(routes!(events::get_event_bridge))
        .routes(routes!(events::event_bridge_plot))
        .routes(routes!(events::event_events))
        .routes(routes!(events::cancel_event))
        .routes(routes!(
            events::get_policy,
            events::put_policy,
            events::delete_policy
        ))
        .routes(routes!(stream::stream))
        .routes(routes!(stream::create_token))
        .routes(routes!(
            webhooks::create_subscription,
            webhooks::list_subscriptions
        ))
        .routes(routes!(
            webhooks::get_subscription,
            webhooks::delete_subscription
        ))
        .routes(routes!(webhooks::rotate_secret))
        .routes(routes!(webhooks::list_deliveries))
        .routes(routes!(webhooks::redeliver))
}

/// The upload routes: records and deck responses, as large as the upload limit.
fn upload_routes() -> OpenApiRouter<ApiState> {
    OpenApiRouter::new()
        .routes(routes!(uploads::upload_ground_motion))
        .routes(routes!(uploads::upload_ground_motion_files))
        .routes(routes!(uploads::upload_bridge_response))
        .routes(routes!(bridge_models::create_bridge_model))
        .routes(routes!(bridge_models::create_bridge_model_files))
        // Events take their record as an upload; the list shares the path.
        .routes(routes!(events::post_event, jobs::list_events))
        .routes(routes!(events::post_event_records))
}

/// Every route with its documentation (no state or limits yet).
pub fn routes() -> OpenApiRouter<ApiState> {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .merge(operations_routes())
        .merge(json_routes())
        .merge(upload_routes())
}

/// The service: the routes with their limits, the documentation endpoints
/// (`/openapi.json`, `/docs`) and the request layers.
pub fn router(state: ApiState) -> Router {
    let (operations, _) = operations_routes().split_for_parts();
    let app = if state.role == crate::service::Role::Worker {
        operations
    } else {
        let (json, _) = json_routes().split_for_parts();
        let (uploads, _) = upload_routes().split_for_parts();
        let document = document();
        operations
            .merge(json)
            .merge(
                uploads
                    .layer(axum::extract::DefaultBodyLimit::max(
                        state.upload_limit_bytes,
                    ))
                    .layer(shed_beyond(state.max_uploads, "uploads"))
                    .layer(axum::middleware::from_fn_with_state(
                        state.clone(),
                        slow_uploads,
                    )),
            )
            .merge(utoipa_swagger_ui::SwaggerUi::new("/docs").url("/openapi.json", document))
            .merge(super::dashboard::routes())
    };
    app.fallback(unknown_route)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            read_small_bodies,
        ))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            count_requests,
        ))
        .layer(shed_beyond(state.max_requests, "requests"))
        .layer(tower_http::timeout::TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            state.request_timeout,
        ))
        .layer(axum::middleware::map_response(error_as_problem))
        .layer(axum::middleware::from_fn(head_limits))
        .layer(cors(&state.cors_origins))
        .layer(tower_http::trace::TraceLayer::new_for_http().make_span_with(request_span))
        .layer(tower_http::request_id::PropagateRequestIdLayer::x_request_id())
        .layer(tower_http::request_id::SetRequestIdLayer::x_request_id(
            tower_http::request_id::MakeRequestUuid,
        ))
        .with_state(state)
}

/// Upload bodies must arrive at the minimum rate (`slow_body`): a stalled sender would
/// hold an upload slot until the request timeout.
async fn slow_uploads(
    State(state): State<ApiState>,
    request: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    let start = tokio::time::Instant::now();
    let rate = state.min_upload_bytes_per_s;
    next.run(request.map(|body| super::slow_body::at_least(body, rate, start)))
        .await
}

/// Every error is a problem document: what an extractor, a body limit or the timeout
/// answers in plain text (or with no body) becomes one, its text the detail. JSON
/// answers (readiness) and problem documents pass as they are.
async fn error_as_problem(response: Response) -> Response {
    let status = response.status();
    if !(status.is_client_error() || status.is_server_error()) {
        return response;
    }
    let json = response
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| {
            v.starts_with("application/json") || v.starts_with("application/problem+json")
        });
    if json {
        return response;
    }
    let (parts, body) = response.into_parts();
    let text = axum::body::to_bytes(body, 64 * 1024)
        .await
        .map(|b| String::from_utf8_lossy(&b).trim().to_owned())
        .unwrap_or_default();
    let detail = if text.is_empty() {
        match status {
            StatusCode::REQUEST_TIMEOUT => {
                "the request was not complete within the server's request timeout".to_owned()
            }
            _ => status.canonical_reason().unwrap_or("error").to_owned(),
        }
    } else {
        text
    };
    let mut out = super::error::problem(status, detail);
    for (name, value) in &parts.headers {
        if name != header::CONTENT_TYPE && name != header::CONTENT_LENGTH {
            out.headers_mut().insert(name.clone(), value.clone());
        }
    }
    out
}

/// Bodies up to this size are read before the request is handled.
const SMALL_BODY_BYTES: u64 = 64 * 1024;

/// The largest JSON body (axum's default limit, which the JSON routes keep).
const JSON_BODY_BYTES: u64 = 2 * 1024 * 1024;

/// Reads a small body before the handler runs: an answer given without reading it (an
/// unknown key, route or method, a bad query) would otherwise leave its bytes on the
/// connection, which the server then closes, and a client that reuses the connection
/// for its next request finds it closed. Larger bodies are uploads, whose handlers read
/// them before they check anything else.
///
/// Text with a NUL character is refused here, in the path, the query and JSON bodies:
/// PostgreSQL cannot store it (SQLite can), and one rule for both engines is better
/// than an answer that depends on the database. A body whose `Content-Length` is over
/// the limit is refused here too, at once, instead of after the client has sent it (or
/// after the request timeout, for one that never will).
async fn read_small_bodies(
    State(state): State<ApiState>,
    request: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    let uri = request.uri();
    let nul = |text: &str| text.to_ascii_lowercase().contains("%00");
    if nul(uri.path()) || uri.query().is_some_and(nul) {
        let part = if nul(uri.path()) {
            "the path"
        } else {
            "the query"
        };
        return ApiError::BadRequest(format!(
            "{part} holds a NUL character (%00), which no id, name or value may hold"
        ))
        .into_response();
    }
    let length = request
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok())
        .unwrap_or(0);
    let json = request
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"));
    // No route takes more than the upload limit (JSON routes: 2 MB, which their
    // extractor enforces; a JSON record upload may be larger).
    let most = (state.upload_limit_bytes as u64).max(if json { JSON_BODY_BYTES } else { 0 });
    if length > most {
        // Read (and drop) what the client sends for a moment, so that one still sending
        // reads the answer instead of meeting a closed connection; then hyper closes it.
        let (_, body) = request.into_parts();
        tokio::spawn(drain(body));
        return ApiError::TooLarge(format!(
            "the body is {length} bytes (Content-Length): the server takes at most {most} bytes (--upload-limit-mib)"
        ))
        .into_response();
    }
    let limit = if json {
        JSON_BODY_BYTES
    } else {
        SMALL_BODY_BYTES
    };
    if length == 0 || length > limit {
        return next.run(request).await;
    }
    let (parts, body) = request.into_parts();
    let bytes = match axum::body::to_bytes(body, limit as usize).await {
        Ok(bytes) => bytes,
        Err(e) => return ApiError::BadRequest(format!("request body: {e}")).into_response(),
    };
    // JSON writes NUL only as the escape `\u0000` (or, invalidly, as a raw byte): the
    // body is parsed here, to name where, only when it holds one.
    let may_hold_nul = bytes.contains(&0) || bytes.windows(6).any(|w| w == b"\\u0000");
    if json && may_hold_nul {
        if let Ok(value) = serde_json::from_slice::<serde_json::Value>(&bytes) {
            if let Some(at) = nul_in_json(&value, String::new()) {
                return ApiError::BadRequest(format!(
                    "{}: text with a NUL character (\\u0000), which no id, name or value may hold",
                    if at.is_empty() { "body" } else { at.as_str() }
                ))
                .into_response();
            }
        }
    }
    next.run(axum::extract::Request::from_parts(
        parts,
        axum::body::Body::from(bytes),
    ))
    .await
}

/// Reads a refused body for up to 2 s or 64 MiB (a lingering close).
async fn drain(body: axum::body::Body) {
    use futures_util::StreamExt;
    let mut data = body.into_data_stream();
    let _ = tokio::time::timeout(std::time::Duration::from_secs(2), async {
        let mut read = 0_usize;
        while let Some(Ok(chunk)) = data.next().await {
            read += chunk.len();
            if read > 64 << 20 {
                break;
            }
        }
    })
    .await;
}

/// Where a JSON value holds a string (or a key) with a NUL character, as `a.b[2]`.
fn nul_in_json(value: &serde_json::Value, at: String) -> Option<String> {
    match value {
        serde_json::Value::String(s) if s.contains('\0') => Some(at),
        serde_json::Value::Array(items) => items
            .iter()
            .enumerate()
            .find_map(|(i, v)| nul_in_json(v, format!("{at}[{i}]"))),
        serde_json::Value::Object(map) => map.iter().find_map(|(k, v)| {
            let here = if at.is_empty() {
                k.clone()
            } else {
                format!("{at}.{k}")
            };
            if k.contains('\0') {
                Some(here)
            } else {
                nul_in_json(v, here)
            }
        }),
        _ => None,
    }
}

/// The longest request target (path and query) read, in bytes; hyper's own limit, which
/// answers without a body, is 64 KiB.
pub const MAX_URI_BYTES: usize = 8 * 1024;
/// The most header bytes (names, values and their separators) read; the connection's
/// buffer ([`super::serve`]) holds 1 MiB, beyond which hyper answers 431 without a body.
pub const MAX_HEADER_BYTES: usize = 64 * 1024;
/// The most header fields read; hyper's own limit is set above it ([`super::serve`]).
pub const MAX_HEADER_FIELDS: usize = 100;

/// A request whose target or headers are larger than the service reads: 414 or 431 as a
/// problem document naming the size and the limit, before anything else looks at it.
async fn head_limits(request: axum::extract::Request, next: axum::middleware::Next) -> Response {
    let target = request
        .uri()
        .path_and_query()
        .map_or(0, |p| p.as_str().len());
    if target > MAX_URI_BYTES {
        return ApiError::UriTooLong(format!(
            "the request target is {target} bytes; at most {MAX_URI_BYTES} are read \
             (send long lists in a JSON body)"
        ))
        .into_response();
    }
    let headers = request.headers();
    let bytes: usize = headers
        .iter()
        .map(|(name, value)| name.as_str().len() + value.len() + 4)
        .sum();
    if bytes > MAX_HEADER_BYTES || headers.len() > MAX_HEADER_FIELDS {
        return ApiError::HeadersTooLarge(format!(
            "the request has {} header fields of {bytes} bytes; at most {MAX_HEADER_FIELDS} \
             fields of {MAX_HEADER_BYTES} bytes in all are read",
            headers.len()
        ))
        .into_response();
    }
    next.run(request).await
}

/// Any path the API does not have: a problem document, as every error.
async fn unknown_route(uri: axum::http::Uri) -> ApiError {
    ApiError::NotFound(format!(
        "no such endpoint: {}; the endpoints are listed at /openapi.json and /docs",
        uri.path()
    ))
}

/// A method the path does not take: 405 with the methods it does take in `Allow`.
async fn method_not_allowed(method: axum::http::Method, uri: axum::http::Uri) -> ApiError {
    ApiError::MethodNotAllowed(format!(
        "{method} is not a method of {}; see /openapi.json",
        uri.path()
    ))
}

async fn count_requests(
    State(state): State<ApiState>,
    request: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    let response = next.run(request).await;
    state.shared.metrics.request(response.status().as_u16());
    response
}

/// The log span of a request, with the request id a client can quote.
fn request_span(request: &axum::extract::Request) -> tracing::Span {
    let id = request
        .headers()
        .get("x-request-id")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("-");
    tracing::info_span!("request", method = %request.method(), path = %request.uri().path(), request_id = %id)
}

/// CORS for browser dashboards: only the configured origins, the methods and headers the
/// API uses.
fn cors(origins: &[axum::http::HeaderValue]) -> tower_http::cors::CorsLayer {
    use axum::http::Method;
    tower_http::cors::CorsLayer::new()
        .allow_origin(origins.to_vec())
        .allow_methods([Method::GET, Method::POST, Method::PUT, Method::DELETE])
        .allow_headers([
            header::AUTHORIZATION,
            header::CONTENT_TYPE,
            header::ACCEPT,
            header::HeaderName::from_static("idempotency-key"),
            header::HeaderName::from_static("x-request-id"),
        ])
        // The request id, so that a dashboard can quote it when it reports a problem.
        .expose_headers([
            header::LOCATION,
            header::RETRY_AFTER,
            header::HeaderName::from_static("x-request-id"),
        ])
}

/// The complete OpenAPI document, as served at `/openapi.json` and committed in
/// `openapi/openapi.json` (`quakedrive openapi` prints it; a test fails when they differ).
pub fn document() -> utoipa::openapi::OpenApi {
    let mut api = routes().split_for_parts().1;
    super::openapi::finish(&mut api);
    api
}

/// [`document`] as the pretty JSON committed in the repository (with a final newline).
pub fn document_json() -> String {
    let mut text = document()
        .to_pretty_json()
        .unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    text.push('\n');
    text
}
