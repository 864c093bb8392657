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

use crate::error::{FieldError, InvalidInput, InvalidKind};
use crate::{commands, contract};

/// Largest request body accepted, bytes (URDFs included).
pub const MAX_BODY_BYTES: usize = 2 << 20;

/// Server settings. [`ServiceConfig::default`] gives the documented defaults.
#[derive(Debug, Clone)]
pub struct ServiceConfig {
    /// Bearer token required on every route but `/healthz`; None: no auth.
    pub token: Option<String>,
    /// Origins allowed by CORS; empty: CORS off; `*`: any origin.
    pub cors_origins: Vec<String>,
    /// Requests computing at once (default: the machine's cores).
    pub max_concurrent: usize,
    /// Requests waiting for a slot before the service answers 503 (default 64).
    pub max_queue: usize,
    /// Cap on the wall-clock budget of model bounds and simulation, s (default 30).
    pub work_time_limit: f64,
    /// Deadline of every request (default 120 s): past it, 503.
    pub request_timeout: Duration,
    /// Mount `POST /v1/echo` (returns its body), for the benchmark only.
    pub echo_route: bool,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        Self {
            token: None,
            cors_origins: Vec::new(),
            max_concurrent: std::thread::available_parallelism().map_or(2, |n| n.get()),
            max_queue: 64,
            work_time_limit: 30.0,
            request_timeout: Duration::from_secs(120),
            echo_route: false,
        }
    }
}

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

struct Shared {
    config: ServiceConfig,
    routes: Mutex<BTreeMap<String, RouteStats>>,
    /// Requests waiting for or holding a compute slot.
    in_work: AtomicUsize,
    slots: tokio::sync::Semaphore,
}

type AppState = Arc<Shared>;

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
        status = 413,
        description = "body too large",
        content_type = "application/problem+json"
    )]
    TooLarge(ProblemDetails),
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

/// Runs `work` on the blocking pool behind the concurrency limit. More than
/// `max_concurrent + max_queue` requests in work: 503 with Retry-After.
async fn compute(state: &AppState, work: impl FnOnce() -> Response + Send + 'static) -> Response {
    let limit = state.config.max_concurrent + state.config.max_queue;
    if state.in_work.fetch_add(1, Ordering::SeqCst) >= limit {
        state.in_work.fetch_sub(1, Ordering::SeqCst);
        return overloaded("the work queue is full; retry shortly");
    }
    let response = match state.slots.acquire().await {
        Ok(_permit) => {
            let span = tracing::Span::current();
            match tokio::task::spawn_blocking(move || span.in_scope(work)).await {
                Ok(r) => r,
                Err(e) => internal_error(&format!("the work task failed: {e}")),
            }
        }
        Err(_) => overloaded("the service is shutting down"),
    };
    state.in_work.fetch_sub(1, Ordering::SeqCst);
    response
}

// ------------------------------------------------------------------ handlers

/// Whether a tune/check request may cost more than microseconds: a model robot
/// (bounds to compute, a verification to simulate). Given bounds are answered on
/// the async worker (tens of µs); everything else goes to the blocking pool.
fn needs_pool(raw: &contract::RawRequest) -> bool {
    raw.robot.as_ref().is_some_and(|r| r.bounds.is_none())
}

/// A request body type a handler accepts: how to parse it, cap its work budgets, and
/// whether its work may be slow.
trait Parsed: Sized + Send + 'static {
    fn parse(text: &str) -> Result<Self, InvalidInput>;
    /// Caps the bounds budget, and the simulation budget for a simulate request.
    fn cap(&mut self, limit: f64, simulate: bool);
    fn needs_pool(&self, simulate: bool) -> bool;
}

impl Parsed for contract::RawRequest {
    fn parse(text: &str) -> Result<Self, InvalidInput> {
        contract::parse_request(text)
    }
    fn cap(&mut self, limit: f64, simulate: bool) {
        let budget = if simulate {
            Some(&mut self.budget)
        } else {
            None
        };
        contract::cap_budgets(self.robot.as_mut(), budget, limit);
    }
    fn needs_pool(&self, simulate: bool) -> bool {
        simulate || needs_pool(self)
    }
}

impl Parsed for contract::RawBoundsRequest {
    fn parse(text: &str) -> Result<Self, InvalidInput> {
        contract::parse_bounds_request(text)
    }
    fn cap(&mut self, limit: f64, _simulate: bool) {
        contract::cap_budgets(self.robot.as_mut(), None, limit);
    }
    fn needs_pool(&self, _simulate: bool) -> bool {
        true
    }
}

/// The shape of every POST handler: read the body, parse it, cap its budgets, then
/// run it inline (given bounds: microseconds) or on the blocking pool.
async fn answer<R: Parsed>(
    state: AppState,
    body: Result<Bytes, BytesRejection>,
    simulate: bool,
    run: impl FnOnce(R) -> Result<Response, InvalidInput> + Send + 'static,
) -> Response {
    let text = match body_text(body) {
        Ok(t) => t,
        Err(r) => return r,
    };
    let mut raw = match R::parse(&text) {
        Ok(raw) => raw,
        Err(e) => return invalid(e),
    };
    raw.cap(state.config.work_time_limit, simulate);
    let pool = raw.needs_pool(simulate);
    let work = move || run(raw).unwrap_or_else(invalid);
    if pool {
        compute(&state, work).await
    } else {
        work()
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

/// Tune K_D and K_I (Kasac's Î minimised) and certify them.
#[utoipa::path(
    post, path = "/v1/tune", tag = "gaintune",
    request_body(content = contract::RawRequest, content_type = "application/json", example = json!(tune_example())),
    responses(
        (status = 200, description = "tuned (certified or not: see `certified`)", body = contract::TuneResponse),
        ProblemResponses,
    ),
    security((), ("bearer" = []))
)]
async fn tune(State(state): State<AppState>, body: Result<Bytes, BytesRejection>) -> Response {
    answer(state, body, false, |raw: contract::RawRequest| {
        let p = contract::tune_problem(&raw)?;
        Ok(json_response(StatusCode::OK, &commands::tune(&p)))
    })
    .await
}

/// Evaluate the stability conditions of given gains, condition by condition.
#[utoipa::path(
    post, path = "/v1/check", tag = "gaintune",
    request_body(content = contract::RawRequest, content_type = "application/json", example = json!(check_example())),
    responses(
        (status = 200, description = "the stability report", body = crate::report::StabilityReport),
        ProblemResponses,
    ),
    security((), ("bearer" = []))
)]
async fn check(State(state): State<AppState>, body: Result<Bytes, BytesRejection>) -> Response {
    answer(state, body, false, |raw: contract::RawRequest| {
        let p = contract::check_problem(&raw)?;
        Ok(json_response(StatusCode::OK, &commands::check(&p)))
    })
    .await
}

/// Simulate given gains on a preset or URDF model.
#[utoipa::path(
    post, path = "/v1/simulate", tag = "gaintune",
    request_body(content = contract::RawRequest, content_type = "application/json", example = json!(simulate_example())),
    responses(
        (status = 200, description = "the simulation report", body = crate::sim::SimulationReport),
        ProblemResponses,
    ),
    security((), ("bearer" = []))
)]
async fn simulate(State(state): State<AppState>, body: Result<Bytes, BytesRejection>) -> Response {
    answer(state, body, true, |raw: contract::RawRequest| {
        let p = contract::simulate_problem(&raw)?;
        commands::simulate(&p)
            .map(|r| json_response(StatusCode::OK, &r))
            .map_err(|e| InvalidInput::field("/integrator/dt", e.to_string()))
    })
    .await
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
async fn bounds(State(state): State<AppState>, body: Result<Bytes, BytesRejection>) -> Response {
    answer(state, body, false, |raw: contract::RawBoundsRequest| {
        let robot = contract::bounds_request_from_raw(&raw)?;
        commands::bounds(&robot)
            .map(|r| json_response(StatusCode::OK, &r))
            .map_err(|e| InvalidInput::field("/robot", e))
    })
    .await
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
async fn openapi_json() -> Response {
    json_response(StatusCode::OK, &ApiDoc::openapi())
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
/// `api/openapi.json`, and a test keeps the two equal).
#[derive(OpenApi)]
#[openapi(
    info(
        title = "gaintune",
        description = "Tunes PID gains for robot manipulators and hands back a stability certificate (Kasac et al.; Arimoto–Miyazaki) and a simulation that confirms it. Bodies follow the gaintune JSON contract; SI units, angles in radians; a per-joint field takes one number or an array of length dof.",
        license(name = "MIT OR Apache-2.0")
    ),
    paths(tune, check, simulate, bounds, presets, healthz, metrics, openapi_json),
    components(schemas(ProblemDetails)),
    modifiers(&BearerAuth),
    tags((name = "gaintune", description = "tuning, certificates, simulation, model bounds"),
         (name = "operations", description = "health, metrics, this document"))
)]
pub struct ApiDoc;

struct BearerAuth;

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

// ------------------------------------------------------------------ middleware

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

async fn auth(State(state): State<AppState>, request: Request, next: Next) -> Response {
    let Some(token) = &state.config.token else {
        return next.run(request).await;
    };
    if request.uri().path() == "/healthz" {
        return next.run(request).await;
    }
    let given = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "));
    // Constant-time comparison of equal-length strings.
    let ok = given.is_some_and(|g| {
        g.len() == token.len()
            && g.bytes()
                .zip(token.bytes())
                .fold(0u8, |acc, (a, b)| acc | (a ^ b))
                == 0
    });
    if ok {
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
/// Blocking work already running finishes within its capped budget; its answer is
/// dropped.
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

/// The router with default settings.
pub fn app() -> Router {
    app_with(ServiceConfig::default())
}

/// The whole router with `config`.
pub fn app_with(config: ServiceConfig) -> Router {
    let cors = cors_layer(&config.cors_origins);
    let state: AppState = Arc::new(Shared {
        slots: tokio::sync::Semaphore::new(config.max_concurrent.max(1)),
        routes: Mutex::new(BTreeMap::new()),
        in_work: AtomicUsize::new(0),
        config,
    });
    let mut router = Router::new()
        .route("/v1/tune", post(tune))
        .route("/v1/check", post(check))
        .route("/v1/simulate", post(simulate))
        .route("/v1/bounds", post(bounds))
        .route("/v1/presets", get(presets))
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics))
        .route("/openapi.json", get(openapi_json));
    if state.config.echo_route {
        router = router.route("/v1/echo", post(echo));
    }
    let docs: Router<AppState> = utoipa_swagger_ui::SwaggerUi::new("/docs")
        .url("/docs/openapi.json", ApiDoc::openapi())
        .into();
    let request_id = CountingId {
        prefix: std::process::id(),
        next: Arc::new(AtomicUsize::new(0)),
    };
    let router = router
        .merge(docs)
        .fallback(not_found)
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

/// Serves `router` on `listener` until `shutdown` resolves, finishing requests in
/// flight (graceful shutdown).
pub async fn serve(
    listener: tokio::net::TcpListener,
    router: Router,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    axum::serve(listener, router)
        .with_graceful_shutdown(shutdown)
        .await
}
