//! The HTTP service: the JSON contract over axum, with its OpenAPI document.
//!
//! [`app`] / [`app_with`] build the whole router, so tests drive it without a socket;
//! `main` only binds it and installs the log subscriber. This is the only library
//! module that does I/O (HTTP through axum, logs through tracing).
//!
//! Request path, outermost first: a request id (`x-request-id`, generated when
//! absent, echoed back), a tracing span carrying it, metrics, bearer-token auth
//! (every route but `/healthz` when a token is set), CORS (off unless origins are
//! configured), a request deadline (503 when it passes), and the handlers. Work that
//! costs CPU (tune, check, simulate, bounds) runs on tokio's blocking pool behind a
//! concurrency limit; past `max_queue` waiting requests the answer is 503 with
//! `Retry-After`, so latency cannot grow without bound. The wall-clock budgets of
//! model bounds and simulation are capped by `work_time_limit`.
//!
//! Errors are `application/problem+json` (RFC 9457) with one JSON pointer per
//! offending field; a 500 is logged with its request id and shown without internals.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::Router;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{DefaultBodyLimit, MatchedPath, Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use tower_http::cors::{AllowOrigin, CorsLayer};
use tower_http::request_id::{
    MakeRequestId, PropagateRequestIdLayer, RequestId, SetRequestIdLayer,
};
use tower_http::trace::TraceLayer;
use utoipa::OpenApi;

use crate::contract;
use crate::error::{FieldError, InvalidInput, InvalidKind};
use crate::execute::{self, Kind};
use crate::work::{Cancel, WorkLimit};

/// Largest request body accepted, bytes (URDFs included).
pub const MAX_BODY_BYTES: usize = 2 << 20;

/// Server settings. [`ServiceConfig::default`] gives the documented defaults.
#[derive(Debug, Clone)]
pub struct ServiceConfig {
    /// Bearer token required on every route but `/healthz`, `/readyz`, `/docs` and
    /// `/openapi.json` (they describe, they compute nothing); None: no auth.
    pub token: Option<String>,
    /// Origins allowed by CORS; empty: CORS off; `*`: any origin.
    pub cors_origins: Vec<String>,
    /// Requests computing at once (default: the machine's cores).
    pub max_concurrent: usize,
    /// Requests waiting for a slot before the service answers 503 (default 64).
    pub max_queue: usize,
    /// Wall-clock budget of all the work of one request together (bounds, then
    /// verification or simulation), s (default 30). Each phase keeps its own budget
    /// too; the response says when this limit cut one short.
    pub work_time_limit: f64,
    /// Deadline of every request (default 120 s): past it, 503, and its work is
    /// cancelled.
    pub request_timeout: Duration,
    /// Time a client has to send a request body once its head is in (default 30 s):
    /// past it, 408.
    pub body_timeout: Duration,
    /// Set to stop all work in flight (the server sets it when graceful shutdown
    /// runs out of time); every request's work also stops on its own cancellation.
    pub stop_work: Cancel,
    /// Mount `POST /v1/echo` (returns its body), for the benchmark only.
    pub echo_route: bool,
    /// Model bounds kept for later requests of the same model and settings
    /// (default [`crate::robot::DEFAULT_BOUNDS_CACHE_ENTRIES`] = 64, least recently
    /// used out first; 0 turns the cache off). An entry is a few KB.
    pub bounds_cache_entries: usize,
}

/// Default of [`ServiceConfig::max_queue`].
pub const DEFAULT_MAX_QUEUE: usize = 64;
/// Default of [`ServiceConfig::work_time_limit`], s.
pub const DEFAULT_WORK_TIME_LIMIT: f64 = 30.0;
/// Default of [`ServiceConfig::request_timeout`], s.
pub const DEFAULT_REQUEST_TIMEOUT: f64 = 120.0;
/// Default of [`ServiceConfig::body_timeout`], s.
pub const DEFAULT_BODY_TIMEOUT: f64 = 30.0;

impl Default for ServiceConfig {
    fn default() -> Self {
        Self {
            token: None,
            cors_origins: Vec::new(),
            max_concurrent: std::thread::available_parallelism().map_or(2, |n| n.get()),
            max_queue: DEFAULT_MAX_QUEUE,
            work_time_limit: DEFAULT_WORK_TIME_LIMIT,
            request_timeout: Duration::from_secs_f64(DEFAULT_REQUEST_TIMEOUT),
            body_timeout: Duration::from_secs_f64(DEFAULT_BODY_TIMEOUT),
            stop_work: Cancel::new(),
            echo_route: false,
            bounds_cache_entries: crate::robot::DEFAULT_BOUNDS_CACHE_ENTRIES,
        }
    }
}

/// How often long work logs that it is still running (with its request id).
const PROGRESS_LOG_PERIOD: Duration = Duration::from_secs(10);

/// Latency histogram buckets, s.
const BUCKETS: [f64; 12] = [
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.5, 1.0, 5.0, 30.0,
];

#[derive(Default)]
struct RouteStats {
    by_status: BTreeMap<u16, u64>,
    buckets: [u64; BUCKETS.len()],
    count: u64,
    sum: f64,
}

pub(crate) struct Shared {
    config: ServiceConfig,
    routes: Mutex<BTreeMap<String, RouteStats>>,
    /// Requests waiting for or holding a compute slot ([`InWork`] counts them).
    in_work: AtomicUsize,
    /// Blocking tasks running a request's work now (at most `max_concurrent`).
    running: AtomicUsize,
    /// Requests whose work was cancelled (client gone or deadline passed).
    cancelled: AtomicUsize,
    slots: Arc<tokio::sync::Semaphore>,
    /// SHA-256 of the token, compared in constant time.
    token_digest: Option<[u8; 32]>,
    /// Model bounds computed by earlier requests ([`ServiceConfig::bounds_cache_entries`]).
    bounds_cache: Arc<crate::robot::BoundsCache>,
}

pub(crate) type AppState = Arc<Shared>;

impl Shared {
    /// Whether a bearer token is set.
    pub(crate) fn auth_on(&self) -> bool {
        self.token_digest.is_some()
    }

    /// Whether `token` opens the routes that need one (always, when none is set).
    pub(crate) fn token_accepted(&self, token: &str) -> bool {
        match &self.token_digest {
            None => true,
            Some(expected) => digests_equal(&digest(token.as_bytes()), expected),
        }
    }
}

// ------------------------------------------------------------------ responses

/// The body of every error (RFC 9457).
#[derive(serde::Serialize, utoipa::ToSchema)]
pub struct ProblemDetails {
    /// Always `about:blank`.
    #[serde(rename = "type")]
    pub kind: String,
    pub title: String,
    pub status: u16,
    pub detail: String,
    /// One entry per offending field.
    pub errors: Vec<FieldError>,
}

/// The error responses every POST operation can give, documented once.
#[derive(utoipa::IntoResponses)]
#[allow(dead_code)]
enum ProblemResponses {
    #[response(
        status = 400,
        description = "the body is not JSON",
        content_type = "application/problem+json"
    )]
    NotJson(ProblemDetails),
    #[response(
        status = 401,
        description = "missing or wrong bearer token",
        content_type = "application/problem+json"
    )]
    Unauthorized(ProblemDetails),
    #[response(
        status = 408,
        description = "the body did not arrive within the body timeout",
        content_type = "application/problem+json"
    )]
    BodyTimeout(ProblemDetails),
    #[response(
        status = 413,
        description = "body too large",
        content_type = "application/problem+json"
    )]
    TooLarge(ProblemDetails),
    #[response(
        status = 415,
        description = "the body is not sent as Content-Type: application/json",
        content_type = "application/problem+json"
    )]
    NotJsonContentType(ProblemDetails),
    #[response(
        status = 422,
        description = "invalid fields, each with its JSON pointer (for simulate, an unstable rk4 step too)",
        content_type = "application/problem+json"
    )]
    Invalid(ProblemDetails),
    #[response(
        status = 503,
        description = "overloaded or past the deadline; see Retry-After",
        content_type = "application/problem+json"
    )]
    Unavailable(ProblemDetails),
}

fn json_response<T: serde::Serialize>(status: StatusCode, value: &T) -> Response {
    match serde_json::to_vec(value) {
        Ok(body) => (status, [(header::CONTENT_TYPE, "application/json")], body).into_response(),
        Err(e) => internal_error(&format!("serialising the response: {e}")),
    }
}

fn problem(status: StatusCode, title: &str, detail: &str, errors: Vec<FieldError>) -> Response {
    let body = ProblemDetails {
        kind: "about:blank".into(),
        title: title.into(),
        status: status.as_u16(),
        detail: detail.into(),
        errors,
    };
    let text = serde_json::to_string(&body).unwrap_or_else(|_| "{}".into());
    (
        status,
        [(header::CONTENT_TYPE, "application/problem+json")],
        text,
    )
        .into_response()
}

/// A 500: the cause goes to the log (with the request id, from the span), not to
/// the client.
fn internal_error(cause: &str) -> Response {
    tracing::error!(cause, "internal error");
    problem(
        StatusCode::INTERNAL_SERVER_ERROR,
        "internal error",
        "the server failed to answer this request; the log has the details under this request's id",
        Vec::new(),
    )
}

fn invalid(e: InvalidInput) -> Response {
    match e.kind {
        InvalidKind::NotJson => {
            let detail = e
                .errors
                .first()
                .map_or("not JSON".to_string(), |f| f.detail.clone());
            problem(
                StatusCode::BAD_REQUEST,
                "body is not JSON",
                &detail,
                e.errors,
            )
        }
        InvalidKind::Invalid => problem(
            StatusCode::UNPROCESSABLE_ENTITY,
            "invalid request",
            "one or more fields are invalid; see errors",
            e.errors,
        ),
    }
}

fn overloaded(detail: &str) -> Response {
    let mut r = problem(
        StatusCode::SERVICE_UNAVAILABLE,
        "overloaded",
        detail,
        Vec::new(),
    );
    r.headers_mut()
        .insert(header::RETRY_AFTER, HeaderValue::from_static("1"));
    r
}

fn body_text(body: Result<Bytes, BytesRejection>) -> Result<String, Response> {
    let body = body.map_err(|e| {
        let status = e.status();
        if status == StatusCode::PAYLOAD_TOO_LARGE {
            problem(
                status,
                "body too large",
                &format!("the body exceeds {MAX_BODY_BYTES} bytes"),
                Vec::new(),
            )
        } else {
            problem(status, "unreadable body", &e.body_text(), Vec::new())
        }
    })?;
    String::from_utf8(body.to_vec()).map_err(|_| {
        problem(
            StatusCode::BAD_REQUEST,
            "body is not JSON",
            "the body is not UTF-8 text",
            Vec::new(),
        )
    })
}

/// Whether a Content-Type is JSON: `application/json`, with any parameters.
fn is_json_content_type(value: Option<&HeaderValue>) -> bool {
    value
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split(';').next())
        .is_some_and(|essence| essence.trim().eq_ignore_ascii_case("application/json"))
}

/// The body of a POST route: JSON text, read within the body timeout.
///
/// Anything but `Content-Type: application/json` is 415: a web page can send a
/// form or `text/plain` to a token-less server on localhost without a CORS
/// preflight, but not JSON. A body still arriving after `body_timeout` is 408.
struct JsonText(String);

impl axum::extract::FromRequest<AppState> for JsonText {
    type Rejection = Response;

    async fn from_request(request: Request, state: &AppState) -> Result<Self, Response> {
        let content_type = request.headers().get(header::CONTENT_TYPE);
        if !is_json_content_type(content_type) {
            let got = content_type
                .and_then(|v| v.to_str().ok())
                .map_or("none".to_string(), |v| format!("{v:?}"));
            let mut r = problem(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "unsupported media type",
                &format!("the body must be sent as Content-Type: application/json, got {got}"),
                Vec::new(),
            );
            r.headers_mut()
                .insert(header::ACCEPT, HeaderValue::from_static("application/json"));
            return Err(r);
        }
        let timeout = state.config.body_timeout;
        match tokio::time::timeout(timeout, Bytes::from_request(request, state)).await {
            Ok(body) => body_text(body).map(JsonText),
            Err(_) => Err(problem(
                StatusCode::REQUEST_TIMEOUT,
                "request timeout",
                &format!("the body did not arrive within {} s", timeout.as_secs_f64()),
                Vec::new(),
            )),
        }
    }
}

/// One request counted in work from its admission until its work has stopped: the
/// count comes down when this is dropped, however the request ends (answered,
/// cancelled by a client that went away, or past its deadline).
struct InWork(AppState);

impl InWork {
    /// Admits a request unless `max_concurrent + max_queue` are in work already.
    fn admit(state: &AppState) -> Option<Self> {
        let limit = state.config.max_concurrent + state.config.max_queue;
        let admitted = state
            .in_work
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| {
                (n < limit).then_some(n + 1)
            })
            .is_ok();
        admitted.then(|| Self(state.clone()))
    }
}

impl Drop for InWork {
    fn drop(&mut self) {
        self.0.in_work.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Counts a blocking task while it runs a request's work.
struct Running(AppState);

impl Running {
    fn enter(state: &AppState) -> Self {
        state.running.fetch_add(1, Ordering::SeqCst);
        Self(state.clone())
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        self.0.running.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Cancels a request's work when the request's future is dropped before it has its
/// answer (the client disconnected, or the deadline middleware gave up on it).
struct CancelOnDrop {
    flag: Cancel,
    state: AppState,
    answered: bool,
}

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        if !self.answered {
            self.flag.cancel();
            self.state.cancelled.fetch_add(1, Ordering::SeqCst);
            tracing::info!("request cancelled: its work stops at the next check");
        }
    }
}

/// Runs `work` on the blocking pool behind the concurrency limit. More than
/// `max_concurrent + max_queue` requests in work: 503 with Retry-After.
///
/// The admission ticket and the slot's permit move into the blocking task, so a
/// slot is free exactly when its work has stopped; dropping this future (client gone,
/// deadline) cancels the work, which stops at its next budget check.
/// The web form ([`crate::ui`]) uses it too: its work renders a page.
pub(crate) async fn compute(
    state: &AppState,
    work: impl FnOnce(&WorkLimit) -> Response + Send + 'static,
) -> Response {
    compute_or(state, work, overloaded).await
}

/// [`compute`], answering a request it cannot admit (queue full, shutting down) with
/// `busy(reason)`: the web form renders its page there, values kept, instead of the
/// API's problem+json.
pub(crate) async fn compute_or(
    state: &AppState,
    work: impl FnOnce(&WorkLimit) -> Response + Send + 'static,
    busy: impl FnOnce(&str) -> Response,
) -> Response {
    let Some(ticket) = InWork::admit(state) else {
        return busy("the work queue is full; retry shortly");
    };
    let flag = Cancel::new();
    let mut guard = CancelOnDrop {
        flag: flag.clone(),
        state: state.clone(),
        answered: false,
    };
    let Ok(permit) = state.slots.clone().acquire_owned().await else {
        guard.answered = true;
        return busy("the service is shutting down");
    };
    let limit = WorkLimit::within(Duration::from_secs_f64(state.config.work_time_limit))
        .cancelled_by(flag)
        .cancelled_by(state.config.stop_work.clone())
        .with_bounds_cache(state.bounds_cache.clone())
        // Long work says it is alive, in the request's span (its id is on the line).
        .with_progress(PROGRESS_LOG_PERIOD, |p| {
            tracing::info!(
                elapsed_s = p.elapsed.as_secs_f64(),
                checks = p.checks,
                "work in progress"
            );
        });
    let span = tracing::Span::current();
    let task_state = state.clone();
    let handle = tokio::task::spawn_blocking(move || {
        let _ticket = ticket;
        let _permit = permit;
        let _running = Running::enter(&task_state);
        if limit.is_cancelled() {
            // Cancelled while it waited for the slot: nobody reads the answer.
            return overloaded("cancelled");
        }
        span.in_scope(|| work(&limit))
    });
    let response = match handle.await {
        Ok(r) => r,
        Err(e) => internal_error(&format!("the work task failed: {e}")),
    };
    guard.answered = true;
    response
}

// ------------------------------------------------------------------ handlers

/// The shape of every POST handler: parse the body as a request of `kind`, then run
/// it through the one dispatcher ([`crate::execute`]) inline (given bounds:
/// microseconds) or on the blocking pool within the request's work limit. Invalid
/// fields are 422; every outcome is 200.
async fn answer(state: AppState, JsonText(text): JsonText, kind: Kind) -> Response {
    let parsed = match execute::parse(kind, &text) {
        Ok(p) => p,
        Err(e) => return invalid(e),
    };
    let respond = |parsed: &execute::Parsed, limit: &WorkLimit| match execute::run(parsed, limit) {
        Ok(outcome) => (
            StatusCode::OK,
            [(header::CONTENT_TYPE, "application/json")],
            outcome.to_json_bytes(&parsed.provenance),
        )
            .into_response(),
        Err(e) => invalid(e),
    };
    if parsed.is_slow() {
        compute(&state, move |limit| respond(&parsed, limit)).await
    } else {
        respond(&parsed, &WorkLimit::none())
    }
}

fn example(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or(serde_json::Value::Null)
}

fn tune_example() -> serde_json::Value {
    example(include_str!("../examples/kasac_case1.json"))
}
fn check_example() -> serde_json::Value {
    example(include_str!("../examples/check_failing.json"))
}
fn simulate_example() -> serde_json::Value {
    example(include_str!("../examples/simulate_kasac_2r.json"))
}
fn bounds_example() -> serde_json::Value {
    example(include_str!("../examples/bounds_pelican.json"))
}

/// Tune gains and certify them: K_D and K_I of Kasac's saturated PID (Î minimised),
/// or per-joint gains of PD/PID with gravity compensation (over simulations).
#[utoipa::path(
    post, path = "/v1/tune", tag = "gaintune",
    request_body(content = contract::RawRequest, content_type = "application/json", example = json!(tune_example())),
    responses(
        (status = 200, description = "tuned (certified or not: see `certified`): Kasac's response for saturated_pid, the gravity-compensated tuner's for pd_/pid_gravity_compensation, the decentralised response for decentralised_pd/_pid", body = contract::TuneAnswer),
        ProblemResponses,
    ),
    security((), ("bearer" = []))
)]
async fn tune(State(state): State<AppState>, body: JsonText) -> Response {
    answer(state, body, Kind::Tune).await
}

/// Evaluate the stability conditions of given gains, condition by condition.
#[utoipa::path(
    post, path = "/v1/check", tag = "gaintune",
    request_body(content = contract::RawRequest, content_type = "application/json", example = json!(check_example())),
    responses(
        (status = 200, description = "the verdict and the certificate (the decentralised response for decentralised_pd/_pid)", body = contract::CheckAnswer),
        ProblemResponses,
    ),
    security((), ("bearer" = []))
)]
async fn check(State(state): State<AppState>, body: JsonText) -> Response {
    answer(state, body, Kind::Check).await
}

/// Simulate given gains on a preset or URDF model.
#[utoipa::path(
    post, path = "/v1/simulate", tag = "gaintune",
    request_body(content = contract::RawRequest, content_type = "application/json", example = json!(simulate_example())),
    responses(
        (status = 200, description = "the simulation report (the decentralised response, with its tracking run, for decentralised_pd/_pid)", body = contract::SimulateAnswer),
        ProblemResponses,
    ),
    security((), ("bearer" = []))
)]
async fn simulate(State(state): State<AppState>, body: JsonText) -> Response {
    answer(state, body, Kind::Simulate).await
}

/// Compute λ_max{M}, λ_min{M}, k_c, k_g, k_m of a preset or URDF model.
#[utoipa::path(
    post, path = "/v1/bounds", tag = "gaintune",
    request_body(content = contract::RawBoundsRequest, content_type = "application/json", example = json!(bounds_example())),
    responses(
        (status = 200, description = "the bounds and how they were found", body = contract::BoundsReport),
        ProblemResponses,
    ),
    security((), ("bearer" = []))
)]
async fn bounds(State(state): State<AppState>, body: JsonText) -> Response {
    answer(state, body, Kind::Bounds).await
}

/// Most jobs in one `POST /v1/batch`.
pub const MAX_BATCH_JOBS: usize = 256;

/// A work limit like a single request's, for one job of a batch.
fn job_limit(state: &AppState, flag: &Cancel) -> WorkLimit {
    WorkLimit::within(Duration::from_secs_f64(state.config.work_time_limit))
        .cancelled_by(flag.clone())
        .cancelled_by(state.config.stop_work.clone())
        .with_bounds_cache(state.bounds_cache.clone())
}

/// Run many requests, each with a top-level `kind`, as one batch: one NDJSON line per
/// job as it finishes (the entries of `gaintune batch`'s report, `file` the job's
/// index as a JSON pointer into the body, e.g. `/3`), then a line `{"totals": ..}`.
/// The batch holds one work slot and runs its jobs one after another, each within
/// the work limit of a single request; a client that goes away stops it.
#[utoipa::path(
    post, path = "/v1/batch", tag = "gaintune",
    request_body(content = Vec<Object>, content_type = "application/json",
        description = "an array of at most 256 requests, each with \"kind\": tune, check, simulate or bounds"),
    responses(
        (status = 200, description = "application/x-ndjson: one batch::JobReport per line in the order the jobs finish (their order in the body), then {\"totals\": batch::Totals}", body = crate::batch::JobReport, content_type = "application/x-ndjson"),
        ProblemResponses,
    ),
    security((), ("bearer" = []))
)]
async fn batch(State(state): State<AppState>, JsonText(text): JsonText) -> Response {
    use crate::batch::{JobInput, run_job_isolated};
    let value = match contract::parse_json(&text) {
        Ok(v) => v,
        Err(e) => return invalid(e),
    };
    let Some(items) = value.as_array() else {
        return invalid(InvalidInput::field(
            "",
            "a batch is a JSON array of requests, each with \"kind\"",
        ));
    };
    if items.len() > MAX_BATCH_JOBS {
        return invalid(InvalidInput::field(
            "",
            format!(
                "a batch holds at most {MAX_BATCH_JOBS} jobs, got {}",
                items.len()
            ),
        ));
    }
    if let Some(i) = items.iter().position(|item| !item.is_object()) {
        return invalid(InvalidInput::field(
            format!("/{i}"),
            "each job is a request: a JSON object with \"kind\"",
        ));
    }
    let inputs: Vec<JobInput> = items
        .iter()
        .enumerate()
        .map(|(i, item)| JobInput {
            file: format!("/{i}"),
            text: Ok(item.to_string()),
        })
        .collect();
    let Some(ticket) = InWork::admit(&state) else {
        return overloaded("the work queue is full; retry shortly");
    };
    let Ok(permit) = state.slots.clone().acquire_owned().await else {
        return overloaded("the service is shutting down");
    };
    let (tx, mut rx) = tokio::sync::mpsc::channel::<String>(8);
    let flag = Cancel::new();
    // The client gone (the body stream dropped, with this guard): stop the batch,
    // the job in work included.
    struct StopOnDrop(Cancel);
    impl Drop for StopOnDrop {
        fn drop(&mut self) {
            self.0.cancel();
        }
    }
    let guard = StopOnDrop(flag.clone());
    let span = tracing::Span::current();
    let task_state = state.clone();
    tokio::task::spawn_blocking(move || {
        let _ticket = ticket;
        let _permit = permit;
        let _running = Running::enter(&task_state);
        let _in = span.enter();
        let mut reports = Vec::with_capacity(inputs.len());
        for input in &inputs {
            if flag.is_cancelled() {
                return;
            }
            let report = run_job_isolated(input, &job_limit(&task_state, &flag));
            let line = serde_json::to_string(&report).unwrap_or_default() + "\n";
            if tx.blocking_send(line).is_err() {
                return;
            }
            reports.push(report);
        }
        let totals = crate::batch::report_of(reports).totals;
        let line = serde_json::json!({ "totals": totals }).to_string() + "\n";
        let _ = tx.blocking_send(line);
    });
    let stream = futures_util::stream::poll_fn(move |cx| {
        let _stop = &guard;
        rx.poll_recv(cx)
            .map(|line| line.map(|l| Ok::<_, std::convert::Infallible>(Bytes::from(l))))
    });
    (
        StatusCode::OK,
        [(header::CONTENT_TYPE, "application/x-ndjson")],
        axum::body::Body::from_stream(stream),
    )
        .into_response()
}

/// Write a gravity-compensated tune's gains for ros2_control or MuJoCo
/// ([`crate::export`]), `?format=ros2-control` (YAML) or `?format=mujoco` (MJCF). The
/// body is a `tune` request (run like `/v1/tune`, within this request's work slot and
/// limit, and labelled certified when its response is) or a saved `tune` response
/// (validated, its conditions re-checked, labelled "as given").
#[utoipa::path(
    post, path = "/v1/export", tag = "gaintune",
    params(("format" = String, Query, description = "ros2-control (control_toolbox PidROS parameters, YAML) or mujoco (actuators, MJCF)")),
    request_body(content = Object, content_type = "application/json", description = "a tune request of pid_gravity_compensation or pd_gravity_compensation on a model robot (it has robot and controller: run, and exported labelled certified when its response is certified, else 422), or a saved tune response of one (it has certified and stability: every number validated, the law's conditions re-evaluated from its gains and bounds, exported labelled \"as given\", or 422 at the pointer of what disagrees)"),
    responses(
        (status = 200, description = "the parameters: application/yaml for ros2-control, application/xml for mujoco; the header comment says \"certified\" (a request this export ran) or \"as given\" (a saved response) and what was re-checked",
            content((String = "application/yaml"), (String = "application/xml"))),
        ProblemResponses,
    ),
    security((), ("bearer" = []))
)]
async fn export_gains(
    State(state): State<AppState>,
    uri: axum::http::Uri,
    JsonText(text): JsonText,
) -> Response {
    use crate::export::{self as ex, Input};
    let format = uri
        .query()
        .unwrap_or("")
        .split('&')
        .find_map(|kv| kv.strip_prefix("format="));
    let (format, content_type) = match format {
        Some("ros2-control") => (ex::Format::Ros2Control, "application/yaml"),
        Some("mujoco") => (ex::Format::Mujoco, "application/xml"),
        other => {
            return invalid(InvalidInput::field(
                "",
                format!(
                    "the query must say ?format=ros2-control or ?format=mujoco, got {}",
                    other.map_or("none".to_string(), |f| format!("{f:?}"))
                ),
            ));
        }
    };
    let doc = match contract::parse_json(&text) {
        Ok(v) => v,
        Err(e) => return invalid(e),
    };
    let written = move |r: Result<String, InvalidInput>| match r {
        Ok(body) => (StatusCode::OK, [(header::CONTENT_TYPE, content_type)], body).into_response(),
        Err(e) => invalid(e),
    };
    match ex::classify(&doc) {
        Err(e) => invalid(e),
        // Validation and a check on given bounds: microseconds, inline.
        Ok(Input::Response) => written(ex::export_response(&doc, format)),
        // A tune on a model: the blocking pool, behind the work slots.
        Ok(Input::Request) => {
            compute(&state, move |limit| {
                written(ex::export_request(&doc, format, limit))
            })
            .await
        }
    }
}

/// The built-in robot models, with parameters, conventions and sources.
#[utoipa::path(
    get, path = "/v1/presets", tag = "gaintune",
    responses(
        (status = 200, description = "the presets", body = Vec<crate::robot::PresetInfo>),
        (status = 401, description = "missing or wrong bearer token", body = ProblemDetails, content_type = "application/problem+json"),
    ),
    security((), ("bearer" = []))
)]
async fn presets() -> Response {
    json_response(StatusCode::OK, &crate::robot::presets())
}

/// Liveness: always 200 while the process serves (no auth).
#[utoipa::path(get, path = "/healthz", tag = "operations",
    responses((status = 200, description = "alive", body = Object, example = json!({"status": "ok"}))))]
async fn healthz() -> Response {
    json_response(StatusCode::OK, &serde_json::json!({"status": "ok"}))
}

/// Readiness: 200 while the service can take work, 503 while its work queue is
/// full or it is stopping (no auth). An orchestrator routes traffic by this and
/// restarts by `/healthz`.
#[utoipa::path(get, path = "/readyz", tag = "operations",
    responses(
        (status = 200, description = "ready: a compute request would be admitted", body = Object,
         example = json!({"status": "ready", "in_work": 0, "capacity": 66})),
        (status = 503, description = "not ready: the work queue is full or the server is stopping", body = Object,
         example = json!({"status": "busy", "in_work": 66, "capacity": 66})),
    ))]
async fn readyz(State(state): State<AppState>) -> Response {
    let capacity = state.config.max_concurrent + state.config.max_queue;
    let in_work = state.in_work.load(Ordering::SeqCst);
    let (status, word) = if state.config.stop_work.is_cancelled() {
        (StatusCode::SERVICE_UNAVAILABLE, "stopping")
    } else if in_work >= capacity {
        (StatusCode::SERVICE_UNAVAILABLE, "busy")
    } else {
        (StatusCode::OK, "ready")
    };
    json_response(
        status,
        &serde_json::json!({"status": word, "in_work": in_work, "capacity": capacity}),
    )
}

/// Prometheus text: request counts by route and status, latency histograms, queue depth.
#[utoipa::path(get, path = "/metrics", tag = "operations",
    responses(
        (status = 200, description = "Prometheus text format 0.0.4", body = String, content_type = "text/plain"),
        (status = 401, description = "missing or wrong bearer token", body = ProblemDetails, content_type = "application/problem+json"),
    ),
    security((), ("bearer" = []))
)]
async fn metrics(State(state): State<AppState>) -> Response {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# HELP gaintune_requests_total Requests answered, by route and status."
    );
    let _ = writeln!(out, "# TYPE gaintune_requests_total counter");
    let routes = state.routes.lock().map(|r| {
        r.iter()
            .map(|(k, v)| (k.clone(), v.by_status.clone(), v.buckets, v.count, v.sum))
            .collect::<Vec<_>>()
    });
    let routes = routes.unwrap_or_default();
    for (route, by_status, _, _, _) in &routes {
        for (status, n) in by_status {
            let _ = writeln!(
                out,
                "gaintune_requests_total{{route=\"{route}\",status=\"{status}\"}} {n}"
            );
        }
    }
    let _ = writeln!(
        out,
        "# HELP gaintune_request_duration_seconds Request latency, by route."
    );
    let _ = writeln!(out, "# TYPE gaintune_request_duration_seconds histogram");
    for (route, _, buckets, count, sum) in &routes {
        let mut cumulative = 0;
        for (b, n) in BUCKETS.iter().zip(buckets) {
            cumulative += n;
            let _ = writeln!(
                out,
                "gaintune_request_duration_seconds_bucket{{route=\"{route}\",le=\"{b}\"}} {cumulative}"
            );
        }
        let _ = writeln!(
            out,
            "gaintune_request_duration_seconds_bucket{{route=\"{route}\",le=\"+Inf\"}} {count}"
        );
        let _ = writeln!(
            out,
            "gaintune_request_duration_seconds_sum{{route=\"{route}\"}} {sum}"
        );
        let _ = writeln!(
            out,
            "gaintune_request_duration_seconds_count{{route=\"{route}\"}} {count}"
        );
    }
    let _ = writeln!(
        out,
        "# HELP gaintune_work_queue_depth Requests waiting for or holding a compute slot."
    );
    let _ = writeln!(out, "# TYPE gaintune_work_queue_depth gauge");
    let _ = writeln!(
        out,
        "gaintune_work_queue_depth {}",
        state.in_work.load(Ordering::SeqCst)
    );
    let _ = writeln!(
        out,
        "# HELP gaintune_work_slots Compute slots (max_concurrent)."
    );
    let _ = writeln!(out, "# TYPE gaintune_work_slots gauge");
    let _ = writeln!(out, "gaintune_work_slots {}", state.config.max_concurrent);
    let _ = writeln!(
        out,
        "# HELP gaintune_work_running Blocking tasks running a request's work now."
    );
    let _ = writeln!(out, "# TYPE gaintune_work_running gauge");
    let _ = writeln!(
        out,
        "gaintune_work_running {}",
        state.running.load(Ordering::SeqCst)
    );
    let _ = writeln!(
        out,
        "# HELP gaintune_work_cancelled_total Requests whose work was cancelled (client gone or deadline passed)."
    );
    let _ = writeln!(out, "# TYPE gaintune_work_cancelled_total counter");
    let _ = writeln!(
        out,
        "gaintune_work_cancelled_total {}",
        state.cancelled.load(Ordering::SeqCst)
    );
    let cache = &state.bounds_cache;
    for (name, help, kind, value) in [
        (
            "gaintune_bounds_cache_hits_total",
            "Model bounds answered from the cache.",
            "counter",
            cache.hits(),
        ),
        (
            "gaintune_bounds_cache_misses_total",
            "Model bounds computed (not in the cache).",
            "counter",
            cache.misses(),
        ),
        (
            "gaintune_bounds_cache_entries",
            "Model bounds held in the cache.",
            "gauge",
            cache.len() as u64,
        ),
    ] {
        let _ = writeln!(out, "# HELP {name} {help}");
        let _ = writeln!(out, "# TYPE {name} {kind}");
        let _ = writeln!(out, "{name} {value}");
    }
    (
        StatusCode::OK,
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4")],
        out,
    )
        .into_response()
}

/// The OpenAPI 3.1 document of this service.
#[utoipa::path(get, path = "/openapi.json", tag = "operations",
    responses((status = 200, description = "this document", body = Object)))]
async fn openapi_json(State(state): State<AppState>) -> Response {
    json_response(
        StatusCode::OK,
        &served_openapi(state.config.token.is_some()),
    )
}

async fn echo(body: Bytes) -> Response {
    (
        StatusCode::OK,
        [(header::CONTENT_TYPE, "application/json")],
        body,
    )
        .into_response()
}

/// The service's OpenAPI document (generated from the code by utoipa; committed as
/// `api/openapi.json`, and a test keeps the two equal). Its operations say "bearer
/// token or none", since that depends on the server; [`served_openapi`] is what a
/// running server publishes.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "gaintune",
        description = "Tunes PID gains for robot manipulators and hands back a stability certificate (Kasac et al.; Arimoto–Miyazaki) and a simulation that confirms it. Bodies follow the gaintune JSON contract; SI units, angles in radians; a per-joint field takes one number or an array of length dof.",
        license(name = "MIT OR Apache-2.0")
    ),
    paths(tune, check, simulate, bounds, batch, export_gains, presets, healthz, readyz, metrics, openapi_json),
    components(schemas(ProblemDetails)),
    modifiers(&BearerAuth, &ProvenanceKeys),
    tags((name = "gaintune", description = "tuning, certificates, simulation, model bounds"),
         (name = "operations", description = "health, readiness, metrics, this document"))
)]
pub struct ApiDoc;

struct BearerAuth;

/// Adds the provenance keys every response of a command carries at its top level
/// ([`crate::execute::Provenance`], added by [`crate::execute::Outcome::to_json`]) to
/// the schemas of those responses. They are not `required` there because the same
/// schemas also describe nested parts (a tune's `bounds` and `verification`), which
/// do not carry them.
struct ProvenanceKeys;

impl utoipa::Modify for ProvenanceKeys {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::RefOr;
        use utoipa::openapi::schema::{ObjectBuilder, Schema, Type};
        let Some(components) = openapi.components.as_mut() else {
            return;
        };
        let key = |doc: &str| {
            RefOr::T(Schema::Object(
                ObjectBuilder::new()
                    .schema_type(Type::String)
                    .description(Some(doc))
                    .build(),
            ))
        };
        for name in [
            "TuneResponse",
            "GravityTuneResponse",
            "CheckResponse",
            "SimulationReport",
            "DecentralisedResponse",
            "TaskSpaceResponse",
            "BoundsReport",
        ] {
            if let Some(RefOr::T(Schema::Object(o))) = components.schemas.get_mut(name) {
                o.properties.insert(
                    "input_sha256".into(),
                    key("top-level responses: SHA-256 (hex) of the canonical request (keys sorted, no whitespace, \"kind\" set to the command)"),
                );
                o.properties.insert(
                    "gaintune_version".into(),
                    key("top-level responses: the gaintune version that answered"),
                );
            }
        }
    }
}

impl utoipa::Modify for BearerAuth {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
    }
}

/// The document a server publishes: with a token, every operation that needs it
/// requires the bearer scheme (Swagger UI then shows its Authorize button and a lock
/// on those operations only); without one, no security at all (no locks).
pub fn served_openapi(auth: bool) -> utoipa::openapi::OpenApi {
    use utoipa::openapi::security::SecurityRequirement;
    let mut doc = ApiDoc::openapi();
    for (path, item) in doc.paths.paths.iter_mut() {
        let public = is_public_path(path);
        for op in [
            &mut item.get,
            &mut item.post,
            &mut item.put,
            &mut item.delete,
            &mut item.patch,
        ]
        .into_iter()
        .flatten()
        {
            op.security = (auth && !public)
                .then(|| vec![SecurityRequirement::new("bearer", Vec::<String>::new())]);
            if !auth {
                op.responses.responses.remove("401");
            }
        }
    }
    if !auth && let Some(c) = doc.components.as_mut() {
        c.security_schemes.clear();
    }
    doc
}

// ------------------------------------------------------------------ middleware

/// Routes that never need the token: liveness, readiness and the API's description.
fn is_public_path(path: &str) -> bool {
    // `/` is the web form: the page itself is public, and its POST checks the token
    // itself (from the form's field or the header, `ui::submit`).
    matches!(path, "/" | "/healthz" | "/readyz" | "/openapi.json")
        || path == "/docs"
        || path.starts_with("/docs/")
}

/// Request ids: a process-unique counter with a per-process prefix.
#[derive(Clone)]
struct CountingId {
    prefix: u32,
    next: Arc<AtomicUsize>,
}

impl MakeRequestId for CountingId {
    fn make_request_id<B>(&mut self, _: &axum::http::Request<B>) -> Option<RequestId> {
        let n = self.next.fetch_add(1, Ordering::Relaxed);
        HeaderValue::from_str(&format!("{:08x}-{n}", self.prefix))
            .ok()
            .map(RequestId::new)
    }
}

/// Longest client request id kept.
pub const MAX_REQUEST_ID_LEN: usize = 64;

/// Whether a client's `x-request-id` is safe to log and echo: 1 to
/// [`MAX_REQUEST_ID_LEN`] characters of `A–Z a–z 0–9 . _ : -` (no spaces, quotes or
/// line breaks, so it cannot forge a log line).
fn is_safe_request_id(v: &HeaderValue) -> bool {
    let b = v.as_bytes();
    !b.is_empty()
        && b.len() <= MAX_REQUEST_ID_LEN
        && b.iter()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, b'.' | b'_' | b':' | b'-'))
}

/// Drops a client `x-request-id` that is not [`is_safe_request_id`], so that one is
/// generated instead.
async fn sanitize_request_id(mut request: Request, next: Next) -> Response {
    // Exactly one safe value is kept; none, several or an unsafe one: generated.
    let ids: Vec<&HeaderValue> = request.headers().get_all("x-request-id").iter().collect();
    let keep = matches!(ids.as_slice(), [v] if is_safe_request_id(v));
    if !keep {
        request.headers_mut().remove("x-request-id");
    }
    next.run(request).await
}

/// SHA-256 of a token.
fn digest(token: &[u8]) -> [u8; 32] {
    use sha2::Digest;
    sha2::Sha256::digest(token).into()
}

/// Equality of two digests in time independent of where they differ.
fn digests_equal(a: &[u8; 32], b: &[u8; 32]) -> bool {
    let diff = a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y));
    std::hint::black_box(diff) == 0
}

async fn auth(State(state): State<AppState>, request: Request, next: Next) -> Response {
    let Some(expected) = &state.token_digest else {
        return next.run(request).await;
    };
    if is_public_path(request.uri().path()) {
        return next.run(request).await;
    }
    let given = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "));
    // Both sides are hashed first, so the comparison's time depends neither on the
    // token's length nor on where a guess goes wrong.
    if given.is_some_and(|g| digests_equal(&digest(g.as_bytes()), expected)) {
        return next.run(request).await;
    }
    let mut r = problem(
        StatusCode::UNAUTHORIZED,
        "unauthorized",
        "this route needs an Authorization: Bearer <token> header",
        Vec::new(),
    );
    r.headers_mut()
        .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
    r
}

async fn record_metrics(State(state): State<AppState>, request: Request, next: Next) -> Response {
    let route = request
        .extensions()
        .get::<MatchedPath>()
        .map_or("unmatched".to_string(), |p| p.as_str().to_string());
    let start = Instant::now();
    let response = next.run(request).await;
    let seconds = start.elapsed().as_secs_f64();
    if let Ok(mut routes) = state.routes.lock() {
        let stats = routes.entry(route).or_default();
        *stats
            .by_status
            .entry(response.status().as_u16())
            .or_default() += 1;
        if let Some(i) = BUCKETS.iter().position(|b| seconds <= *b) {
            stats.buckets[i] += 1;
        }
        stats.count += 1;
        stats.sum += seconds;
    }
    response
}

/// Every request's deadline: past `request_timeout`, 503 (problem+json, Retry-After).
/// Dropping the request's future cancels its work ([`compute`]), which stops at its
/// next budget check and frees its slot.
async fn deadline(State(state): State<AppState>, request: Request, next: Next) -> Response {
    match tokio::time::timeout(state.config.request_timeout, next.run(request)).await {
        Ok(r) => r,
        Err(_) => {
            overloaded("the request passed the server's deadline; retry later or ask for less work")
        }
    }
}

async fn not_found() -> Response {
    problem(
        StatusCode::NOT_FOUND,
        "not found",
        "no such route; see /openapi.json",
        Vec::new(),
    )
}

async fn method_not_allowed(request: Request) -> Response {
    problem(
        StatusCode::METHOD_NOT_ALLOWED,
        "method not allowed",
        &format!(
            "{} is not allowed on {}; the Allow header lists the methods that are",
            request.method(),
            request.uri().path()
        ),
        Vec::new(),
    )
}

/// The router with default settings.
pub fn app() -> Router {
    app_with(ServiceConfig::default())
}

/// The whole router with `config`.
pub fn app_with(config: ServiceConfig) -> Router {
    let cors = cors_layer(&config.cors_origins);
    let auth_on = config.token.is_some();
    let state: AppState = Arc::new(Shared {
        slots: Arc::new(tokio::sync::Semaphore::new(config.max_concurrent.max(1))),
        routes: Mutex::new(BTreeMap::new()),
        in_work: AtomicUsize::new(0),
        running: AtomicUsize::new(0),
        cancelled: AtomicUsize::new(0),
        token_digest: config.token.as_deref().map(|t| digest(t.as_bytes())),
        bounds_cache: Arc::new(crate::robot::BoundsCache::new(config.bounds_cache_entries)),
        config,
    });
    let mut router = Router::new()
        .route("/", get(crate::ui::page).post(crate::ui::submit))
        .route("/v1/tune", post(tune))
        .route("/v1/check", post(check))
        .route("/v1/simulate", post(simulate))
        .route("/v1/bounds", post(bounds))
        .route("/v1/batch", post(batch))
        .route("/v1/export", post(export_gains))
        .route("/v1/presets", get(presets))
        .route("/healthz", get(healthz))
        .route("/readyz", get(readyz))
        .route("/metrics", get(metrics))
        .route("/openapi.json", get(openapi_json));
    if state.config.echo_route {
        router = router.route("/v1/echo", post(echo));
    }
    let docs: Router<AppState> = utoipa_swagger_ui::SwaggerUi::new("/docs")
        .url("/docs/openapi.json", served_openapi(auth_on))
        .into();
    let request_id = CountingId {
        prefix: std::process::id(),
        next: Arc::new(AtomicUsize::new(0)),
    };
    let router = router
        .merge(docs)
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(DefaultBodyLimit::max(MAX_BODY_BYTES))
        .layer(middleware::from_fn_with_state(state.clone(), deadline))
        .layer(middleware::from_fn_with_state(state.clone(), auth))
        .layer(middleware::from_fn_with_state(
            state.clone(),
            record_metrics,
        ));
    let router = match cors {
        Some(c) => router.layer(c),
        None => router,
    };
    router
        .layer(
            TraceLayer::new_for_http().make_span_with(|r: &axum::http::Request<_>| {
                let id = r
                    .headers()
                    .get("x-request-id")
                    .and_then(|v| v.to_str().ok())
                    .unwrap_or("-");
                tracing::info_span!("request", method = %r.method(), path = %r.uri().path(), request_id = %id)
            })
            .on_request(tower_http::trace::DefaultOnRequest::new().level(tracing::Level::DEBUG))
            .on_response(
                tower_http::trace::DefaultOnResponse::new()
                    .level(tracing::Level::INFO)
                    .latency_unit(tower_http::LatencyUnit::Micros),
            ),
        )
        .layer(PropagateRequestIdLayer::x_request_id())
        .layer(SetRequestIdLayer::x_request_id(request_id))
        .layer(middleware::from_fn(sanitize_request_id))
        .with_state(state)
}

fn cors_layer(origins: &[String]) -> Option<CorsLayer> {
    if origins.is_empty() {
        return None;
    }
    let allow = if origins.iter().any(|o| o == "*") {
        AllowOrigin::any()
    } else {
        AllowOrigin::list(origins.iter().filter_map(|o| HeaderValue::from_str(o).ok()))
    };
    Some(
        CorsLayer::new()
            .allow_origin(allow)
            .allow_methods([axum::http::Method::GET, axum::http::Method::POST])
            .allow_headers([header::CONTENT_TYPE, header::AUTHORIZATION]),
    )
}

// ------------------------------------------------------------------ connections

/// How the server treats connections ([`ServeOptions::default`]: the documented
/// defaults, also the CLI's).
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// A client must send a request's whole head within this (default 10 s), or the
    /// connection is closed. hyper starts the timer whenever it waits for a head, so
    /// this is also the idle timeout of a kept-alive connection.
    pub header_timeout: Duration,
    /// Connections open at once (default 512, below the usual 1024 file
    /// descriptors); past it the server accepts no more until one closes.
    pub max_connections: usize,
    /// After the shutdown signal: how long requests in flight may still take
    /// (default 30 s). Then their work is cancelled (`stop_work`) and `serve`
    /// returns; the process exits 0.
    pub shutdown_grace: Duration,
    /// Set when the grace period runs out: pass [`ServiceConfig::stop_work`].
    pub stop_work: Cancel,
}

/// Default of [`ServeOptions::header_timeout`], s.
pub const DEFAULT_HEADER_TIMEOUT: f64 = 10.0;
/// Default of [`ServeOptions::max_connections`].
pub const DEFAULT_MAX_CONNECTIONS: usize = 512;
/// Default of [`ServeOptions::shutdown_grace`], s.
pub const DEFAULT_SHUTDOWN_GRACE: f64 = 30.0;

impl Default for ServeOptions {
    fn default() -> Self {
        Self {
            header_timeout: Duration::from_secs_f64(DEFAULT_HEADER_TIMEOUT),
            max_connections: DEFAULT_MAX_CONNECTIONS,
            shutdown_grace: Duration::from_secs_f64(DEFAULT_SHUTDOWN_GRACE),
            stop_work: Cancel::new(),
        }
    }
}

/// Serves `router` on `listener` with [`ServeOptions::default`] until `shutdown`
/// resolves (graceful shutdown, bounded by the grace period).
pub async fn serve(
    listener: tokio::net::TcpListener,
    router: Router,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    serve_with(listener, router, shutdown, ServeOptions::default()).await
}

/// Serves `router` on `listener` (HTTP/1.1) until `shutdown` resolves.
///
/// Each connection gets the header-read timeout; at most `max_connections` are open
/// at once. On shutdown the listener closes, connections finish the request they
/// are serving (kept-alive ones close), and after `shutdown_grace` whatever is left
/// is cancelled and this returns `Ok`.
pub async fn serve_with(
    listener: tokio::net::TcpListener,
    router: Router,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
    options: ServeOptions,
) -> std::io::Result<()> {
    use hyper_util::rt::{TokioIo, TokioTimer};
    use hyper_util::service::TowerToHyperService;

    let connections = Arc::new(tokio::sync::Semaphore::new(options.max_connections.max(1)));
    let graceful = hyper_util::server::graceful::GracefulShutdown::new();
    let mut builder = hyper::server::conn::http1::Builder::new();
    builder
        .timer(TokioTimer::new())
        .header_read_timeout(options.header_timeout)
        .keep_alive(true);
    let shutdown = std::pin::pin!(shutdown);
    let mut shutdown = shutdown;
    loop {
        let permit = tokio::select! {
            () = &mut shutdown => break,
            p = connections.clone().acquire_owned() => match p {
                Ok(p) => p,
                Err(_) => break,
            },
        };
        let stream = tokio::select! {
            () = &mut shutdown => break,
            accepted = listener.accept() => match accepted {
                Ok((stream, _)) => stream,
                Err(e) => {
                    // Out of file descriptors and the like: back off, keep serving.
                    tracing::warn!(error = %e, "accept failed");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
        };
        let _ = stream.set_nodelay(true);
        let service = TowerToHyperService::new(router.clone());
        let connection = graceful.watch(builder.serve_connection(TokioIo::new(stream), service));
        tokio::spawn(async move {
            let _permit = permit;
            if let Err(e) = connection.await {
                tracing::debug!(error = %e, "connection ended with an error");
            }
        });
    }
    drop(listener);
    tracing::info!(
        grace_s = options.shutdown_grace.as_secs_f64(),
        "stopped accepting; finishing requests in flight"
    );
    if tokio::time::timeout(options.shutdown_grace, graceful.shutdown())
        .await
        .is_err()
    {
        tracing::warn!("the shutdown grace period ran out: cancelling the work still running");
        options.stop_work.cancel();
    }
    Ok(())
}
