//! The HTTP service (issue #5, first part): the JSON contract over axum.
//!
//! [`app`] builds the whole router, so tests drive it without a socket; `main` only
//! binds it. This is the only library module that does I/O (HTTP, through axum).
//! CPU-heavy work (bounds, simulation, tuning) runs on tokio's blocking pool, never
//! on the async workers. Errors are `application/problem+json` (RFC 9457) with one
//! JSON pointer per offending field: 400 when the body is not JSON, 422 otherwise.
//!
//! Not yet here (issue #5): OpenAPI, metrics, the concurrency limit with 503, auth,
//! CORS, request ids and tracing logs.

use axum::Router;
use axum::body::Bytes;
use axum::extract::DefaultBodyLimit;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};

use crate::error::{InvalidInput, InvalidKind};
use crate::{commands, contract};

/// Largest request body accepted, bytes (URDFs included).
pub const MAX_BODY_BYTES: usize = 2 << 20;

fn json_response<T: serde::Serialize>(status: StatusCode, value: &T) -> Response {
    match serde_json::to_vec(value) {
        Ok(body) => (status, [(header::CONTENT_TYPE, "application/json")], body).into_response(),
        Err(_) => internal_error(),
    }
}

fn internal_error() -> Response {
    problem(
        StatusCode::INTERNAL_SERVER_ERROR,
        "internal error",
        "the server failed to answer this request",
        &[],
    )
}

fn problem(
    status: StatusCode,
    title: &str,
    detail: &str,
    errors: &[crate::FieldError],
) -> Response {
    let body = serde_json::json!({
        "type": "about:blank",
        "title": title,
        "status": status.as_u16(),
        "detail": detail,
        "errors": errors,
    });
    (
        status,
        [(header::CONTENT_TYPE, "application/problem+json")],
        body.to_string(),
    )
        .into_response()
}

fn invalid(e: &InvalidInput) -> Response {
    match e.kind {
        InvalidKind::NotJson => problem(
            StatusCode::BAD_REQUEST,
            "body is not JSON",
            e.errors.first().map_or("not JSON", |f| f.detail.as_str()),
            &e.errors,
        ),
        InvalidKind::Invalid => problem(
            StatusCode::UNPROCESSABLE_ENTITY,
            "invalid request",
            "one or more fields are invalid; see errors",
            &e.errors,
        ),
    }
}

fn body_text(body: &Bytes) -> Result<String, Response> {
    String::from_utf8(body.to_vec()).map_err(|_| {
        problem(
            StatusCode::BAD_REQUEST,
            "body is not JSON",
            "the body is not UTF-8 text",
            &[],
        )
    })
}

/// Runs `work` on the blocking pool; a panic there becomes a 500 without internals.
async fn blocking(work: impl FnOnce() -> Response + Send + 'static) -> Response {
    tokio::task::spawn_blocking(work)
        .await
        .unwrap_or_else(|_| internal_error())
}

async fn tune(body: Bytes) -> Response {
    let text = match body_text(&body) {
        Ok(t) => t,
        Err(r) => return r,
    };
    blocking(move || {
        match contract::parse_request(&text).and_then(|raw| contract::tune_problem(&raw)) {
            Ok(p) => json_response(StatusCode::OK, &commands::tune(&p)),
            Err(e) => invalid(&e),
        }
    })
    .await
}

async fn check(body: Bytes) -> Response {
    let text = match body_text(&body) {
        Ok(t) => t,
        Err(r) => return r,
    };
    blocking(move || {
        match contract::parse_request(&text).and_then(|raw| contract::check_problem(&raw)) {
            Ok(p) => json_response(StatusCode::OK, &commands::check(&p)),
            Err(e) => invalid(&e),
        }
    })
    .await
}

async fn simulate(body: Bytes) -> Response {
    let text = match body_text(&body) {
        Ok(t) => t,
        Err(r) => return r,
    };
    blocking(move || {
        match contract::parse_request(&text).and_then(|raw| contract::simulate_problem(&raw)) {
            Ok(p) => match commands::simulate(&p) {
                Ok(r) => json_response(StatusCode::OK, &r),
                Err(e) => invalid(&InvalidInput::field("/integrator/dt", e.to_string())),
            },
            Err(e) => invalid(&e),
        }
    })
    .await
}

async fn bounds(body: Bytes) -> Response {
    let text = match body_text(&body) {
        Ok(t) => t,
        Err(r) => return r,
    };
    blocking(move || match contract::bounds_request(&text) {
        Ok(robot) => match commands::bounds(&robot) {
            Ok(r) => json_response(StatusCode::OK, &r),
            Err(e) => invalid(&InvalidInput::field("/robot", e)),
        },
        Err(e) => invalid(&e),
    })
    .await
}

async fn presets() -> Response {
    json_response(StatusCode::OK, &crate::robot::presets())
}

async fn healthz() -> Response {
    json_response(StatusCode::OK, &serde_json::json!({"status": "ok"}))
}

async fn payload_too_large_or_other(status: StatusCode) -> Response {
    problem(
        status,
        "request rejected",
        status.canonical_reason().unwrap_or(""),
        &[],
    )
}

/// The whole router.
pub fn app() -> Router {
    Router::new()
        .route("/v1/tune", post(tune))
        .route("/v1/check", post(check))
        .route("/v1/simulate", post(simulate))
        .route("/v1/bounds", post(bounds))
        .route("/v1/presets", get(presets))
        .route("/healthz", get(healthz))
        .fallback(|| payload_too_large_or_other(StatusCode::NOT_FOUND))
        .layer(DefaultBodyLimit::max(MAX_BODY_BYTES))
}

/// Serves [`app`] on `listener` until `shutdown` resolves, finishing requests in
/// flight (graceful shutdown).
pub async fn serve(
    listener: tokio::net::TcpListener,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    axum::serve(listener, app())
        .with_graceful_shutdown(shutdown)
        .await
}
