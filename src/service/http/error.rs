//! The service's one error type, answered as `application/problem+json` (RFC 9457).

use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use thiserror::Error;

use super::openapi::Problem;

/// What a request can fail with. Each variant's document names its HTTP status.
#[derive(Debug, Error)]
pub enum ApiError {
    /// 400: the request is malformed or a value is out of range; the text names the field.
    #[error("{0}")]
    BadRequest(String),
    /// 401: no API key, or an unknown one.
    #[error("{0}")]
    Unauthorized(String),
    /// 403: the key may not do this (managing keys needs an admin key).
    #[error("{0}")]
    Forbidden(String),
    /// 404: no such resource.
    #[error("{0}")]
    NotFound(String),
    /// 405: the path does not take this method.
    #[error("{0}")]
    MethodNotAllowed(String),
    /// 409: the resource is not in a state that allows this.
    #[error("{0}")]
    Conflict(String),
    /// 408: the request body arrived too slowly.
    #[error("{0}")]
    RequestTimeout(String),
    /// 413: the request body is larger than the upload limit.
    #[error("{0}")]
    TooLarge(String),
    /// 414: the request target (path and query) is longer than the service reads.
    #[error("{0}")]
    UriTooLong(String),
    /// 431: the request's header fields are larger or more than the service reads.
    #[error("{0}")]
    HeadersTooLarge(String),
    /// 507: the database's disk is full; nothing of the request was stored.
    #[error("{0}")]
    InsufficientStorage(String),
    /// 415: the body's media type is not one the endpoint reads.
    #[error("{0}")]
    UnsupportedMediaType(String),
    /// 503: the queue is full; retry after the given seconds.
    #[error("the job queue is full ({0} jobs waiting); retry later")]
    QueueFull(u64),
    /// 503: too many requests at once; retry in a second.
    #[error("{0}")]
    Overloaded(String),
    /// 500: something on our side; the cause is logged, not echoed.
    #[error("internal error")]
    Internal(String),
}

/// A problem document of `status` whose title is the status's reason phrase.
pub fn problem(status: StatusCode, detail: String) -> Response {
    problem_titled(status, status.canonical_reason().unwrap_or("Error"), detail)
}

fn problem_titled(status: StatusCode, title: &str, detail: String) -> Response {
    let body = Problem {
        kind: "about:blank".into(),
        title: title.into(),
        status: status.as_u16(),
        detail,
    };
    (
        status,
        [(header::CONTENT_TYPE, "application/problem+json")],
        serde_json::to_string(&body).unwrap_or_default(),
    )
        .into_response()
}

impl From<sqlx::Error> for ApiError {
    fn from(e: sqlx::Error) -> Self {
        if crate::service::store::is_disk_full(&e) {
            return ApiError::disk_full();
        }
        ApiError::Internal(e.to_string())
    }
}

impl ApiError {
    /// 507 for a write the database could not make for lack of space. Its transaction
    /// was rolled back, so nothing of the request is stored; reads go on.
    pub fn disk_full() -> ApiError {
        ApiError::InsufficientStorage(
            "the database's disk is full: nothing of this request was stored; reads are \
             served, and writes succeed again once space is freed (a server that had to \
             start read-only on the full disk needs a restart then; see docs/deploy.md)"
                .to_owned(),
        )
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let (status, title) = match &self {
            ApiError::BadRequest(_) => (StatusCode::BAD_REQUEST, "Bad request"),
            ApiError::Unauthorized(_) => (StatusCode::UNAUTHORIZED, "Unauthorized"),
            ApiError::Forbidden(_) => (StatusCode::FORBIDDEN, "Forbidden"),
            ApiError::NotFound(_) => (StatusCode::NOT_FOUND, "Not found"),
            ApiError::MethodNotAllowed(_) => (StatusCode::METHOD_NOT_ALLOWED, "Method not allowed"),
            ApiError::Conflict(_) => (StatusCode::CONFLICT, "Conflict"),
            ApiError::RequestTimeout(_) => (StatusCode::REQUEST_TIMEOUT, "Request timeout"),
            ApiError::TooLarge(_) => (StatusCode::PAYLOAD_TOO_LARGE, "Payload too large"),
            ApiError::UnsupportedMediaType(_) => {
                (StatusCode::UNSUPPORTED_MEDIA_TYPE, "Unsupported media type")
            }
            ApiError::UriTooLong(_) => (StatusCode::URI_TOO_LONG, "URI too long"),
            ApiError::HeadersTooLarge(_) => (
                StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE,
                "Request header fields too large",
            ),
            ApiError::InsufficientStorage(_) => {
                (StatusCode::INSUFFICIENT_STORAGE, "Insufficient storage")
            }
            ApiError::QueueFull(_) => (StatusCode::SERVICE_UNAVAILABLE, "Queue full"),
            ApiError::Overloaded(_) => (StatusCode::SERVICE_UNAVAILABLE, "Overloaded"),
            ApiError::Internal(e) => {
                tracing::error!(error = %e, "internal error");
                (StatusCode::INTERNAL_SERVER_ERROR, "Internal error")
            }
        };
        let mut response = problem_titled(status, title, self.to_string());
        if matches!(self, ApiError::Unauthorized(_)) {
            response.headers_mut().insert(
                header::WWW_AUTHENTICATE,
                header::HeaderValue::from_static("Bearer"),
            );
        }
        let retry_after = match self {
            ApiError::QueueFull(_) => Some("5"),
            ApiError::InsufficientStorage(_) => Some("60"),
            ApiError::Overloaded(_) => Some("1"),
            _ => None,
        };
        if let Some(seconds) = retry_after {
            response.headers_mut().insert(
                header::RETRY_AFTER,
                header::HeaderValue::from_static(seconds),
            );
        }
        response
    }
}
