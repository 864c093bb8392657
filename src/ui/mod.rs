//! The web form at `/`: tune or check a robot in the browser.
//!
//! Server-rendered HTML (askama, `templates/index.html`) with the plots drawn as SVG
//! on the server ([`plots`]), so the page works without JavaScript and without any
//! asset from the internet. A little inline JavaScript adds what a form cannot do
//! alone: progress with a Cancel button (the request is aborted, the server's
//! cancel-on-drop stops the work and frees its slot), copy buttons, a URDF file read
//! into the text area, and the form's state kept in the URL and in local storage.
//!
//! A submission is read into the contract's JSON request ([`form::to_request`]) and
//! runs through the one dispatcher ([`crate::execute`]) within the service's work
//! slots and limits, exactly as `POST /v1/tune` or `/v1/check` would (Read URDF
//! too); the page shows the response document the API would send
//! ([`view::result`]). Every error the form can meet is answered with the page
//! (a body over the limit, too slow or not UTF-8; a full queue), never a bare text.

pub mod form;
pub mod plots;
pub mod view;

use std::collections::BTreeMap;

use askama::Template;
use axum::extract::{FromRequest, RawQuery, Request, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};

use crate::execute::{self, Kind};
use crate::http::{BodyError, MAX_BODY_BYTES, bearer_token, close_connection};
use crate::work::WorkLimit;
use form::FormState;

/// What the form needs of the server that mounts it, handed in as the router's state
/// rather than imported (issue #29: `service` mounts the form, and the form imports
/// nothing of `service`). `service::AppState` is the one host.
pub trait FormHost: Clone + Send + Sync + 'static {
    /// Whether the server needs a bearer token.
    fn auth_on(&self) -> bool;
    /// Whether `token` opens the routes that need one.
    fn token_accepted(&self, token: &str) -> bool;
    /// The request's body as text, read as the API reads one (its limit, timeout
    /// and UTF-8).
    fn read_body(&self, request: Request) -> HostFuture<'_, Result<String, BodyError>>;
    /// `work` in one of the server's compute slots, with its work limit and
    /// cancel-on-drop; `busy(why)` when none can be had (a full queue, shutdown).
    fn compute(&self, work: FormWork, busy: FormBusy) -> HostFuture<'_, Response>;
}

/// A future of the form's host (boxed: a trait's futures must be `Send` for axum).
pub type HostFuture<'a, T> = std::pin::Pin<Box<dyn std::future::Future<Output = T> + Send + 'a>>;

/// The form's work in a compute slot.
pub type FormWork = Box<dyn FnOnce(&WorkLimit) -> Response + Send + 'static>;

/// The form's answer when no slot can be had, given why.
pub type FormBusy = Box<dyn FnOnce(&'static str) -> Response + Send + 'static>;

/// One input of the form, ready to render.
pub struct FieldView {
    pub name: &'static str,
    pub label: &'static str,
    pub unit: &'static str,
    pub hint: &'static str,
    pub value: String,
    pub error: Option<String>,
}

/// name, label, unit, hint.
const FIELDS: [(&str, &str, &str, &str); 36] = [
    ("preset", "Preset", "", "a built-in model"),
    ("dof", "Joints n", "", "number of joints"),
    (
        "lambda_max",
        "λ_max{M}",
        "kg m²",
        "largest eigenvalue of the inertia matrix over all q",
    ),
    (
        "lambda_min",
        "λ_min{M}",
        "kg m²",
        "optional: smallest eigenvalue over all q",
    ),
    ("k_c", "k_c", "kg m²", "‖C(q,x)x‖ ≤ k_c‖x‖²"),
    (
        "k_g",
        "k_g",
        "N m/rad",
        "Lipschitz constant of the gravity torque",
    ),
    (
        "k_m",
        "k_m",
        "kg m²/rad",
        "optional: bound of ∂M/∂q (the PID-with-gravity conditions need it)",
    ),
    (
        "urdf",
        "URDF document",
        "",
        "paste it, or choose a file below",
    ),
    (
        "tip",
        "Tip link",
        "",
        "the chain ends here; Read URDF lists the leaves",
    ),
    (
        "mesh_dir",
        "Mesh directory",
        "",
        "optional, for the MuJoCo model export: where MuJoCo is to read the URDF's mesh files (package://PKG/PATH is PKG/PATH there); empty: only the URDF's primitive shapes are drawn",
    ),
    (
        "payload_mass",
        "Payload mass",
        "kg",
        "nominal payload at the tip (default 0)",
    ),
    (
        "payload_lo",
        "Payload range from",
        "kg",
        "optional: lightest payload",
    ),
    (
        "payload_hi",
        "Payload range to",
        "kg",
        "optional: heaviest payload",
    ),
    (
        "bounds_method",
        "Bounds",
        "",
        "sound bounds certify; sampled ones never do",
    ),
    ("law", "Control law", "", ""),
    ("unit", "Angle unit", "", "of the target and the start"),
    (
        "q_d",
        "Target q_d",
        "",
        "per joint, comma separated; one value for every joint",
    ),
    ("q0", "Start q(0)", "", "optional, default 0 on every joint"),
    (
        "u_max",
        "Torque limit u_max",
        "N m",
        "per joint; prefilled from the URDF's effort limits",
    ),
    (
        "kp",
        "K_P",
        "N m/rad",
        "per joint; saturated PID: from the torque limit when u_max is given",
    ),
    (
        "kp_bar",
        "K̄_P",
        "N m/rad",
        "saturated PID: the linear part of the proportional gain (default 0)",
    ),
    ("kd", "K_D", "N m s/rad", "per joint (check)"),
    ("ki", "K_I", "N m/(rad s)", "per joint (check)"),
    (
        "s_max",
        "s_M",
        "rad",
        "saturated PID: the saturation level (default 0.5)",
    ),
    (
        "sigma_p",
        "σ_p",
        "",
        "saturated PID: the saturation's shape (default 0.5)",
    ),
    (
        "tau",
        "τ",
        "s",
        "saturated PID: weight of I₂ in the index (default 0.01)",
    ),
    (
        "settle_within",
        "Settle within",
        "s",
        "gravity laws: every joint in its 2 % band by then; task-space PID: the tip (default 3)",
    ),
    (
        "max_overshoot",
        "Largest overshoot",
        "",
        "gravity laws: a fraction of the step (default 0.05)",
    ),
    (
        "disturbance_bias",
        "Bias torque d",
        "N m",
        "gravity laws, optional: a constant torque on each joint (Arimoto–Miyazaki (20)); PID removes it, PD cannot",
    ),
    (
        "disturbance_k1",
        "k₁",
        "N m/rad",
        "gravity laws, optional: ‖g‖ ≤ k₁‖q − q_d‖ + k₂‖p‖ of Arimoto–Miyazaki (21), your claim",
    ),
    (
        "disturbance_k2",
        "k₂",
        "1/s",
        "gravity laws, optional: the momentum constant of (21)",
    ),
    (
        "motor_resistance",
        "Motor resistance R",
        "Ω",
        "gravity laws, optional: DC motors at the joints (Arimoto–Miyazaki Sec. 3); with K",
    ),
    (
        "motor_torque_constant",
        "Motor torque constant K",
        "N m/A",
        "gravity laws, with R: the back-EMF adds damping (N K)²/R",
    ),
    (
        "motor_gear_ratio",
        "Gear ratio N",
        "",
        "motor turns per joint turn (default 1)",
    ),
    (
        "motor_inductance",
        "Motor inductance L",
        "H",
        "default 0; any L > 0 is simulated but not certified",
    ),
    (
        "motor_rotor_inertia",
        "Rotor inertia J_m",
        "kg m²",
        "default 0; the joint sees N²J_m on M's diagonal",
    ),
];

const DECENTRALISED: [(&str, &str, &str, &str); 5] = [
    (
        "delta_tolerance",
        "Δ search tolerance",
        "",
        "decentralised tune: pick the largest Δ whose cost is within this fraction of the shortest's (e.g. 0.1); empty: keep Δ",
    ),
    (
        "pole",
        "Pole p",
        "1/s",
        "decentralised: negative (e.g. -30); tune searches it when empty",
    ),
    (
        "delta",
        "Δ",
        "s",
        "decentralised: period of the feedforward and coordination terms (default 0.01)",
    ),
    (
        "v_max",
        "q̇_max",
        "rad/s",
        "decentralised: the motion's speed limit per joint (default 5)",
    ),
    (
        "a_max",
        "q̈_max",
        "rad/s²",
        "decentralised: the motion's acceleration limit per joint (default 7.5)",
    ),
];

const TASK_SPACE: [(&str, &str, &str, &str); 2] = [
    (
        "y_d",
        "Tip target y₀",
        "m",
        "task-space PID: the tip's position on the task axes, one per axis",
    ),
    (
        "task_axes",
        "Task axes",
        "",
        "task-space PID: x, y, z or a subset (at most one per joint); empty: all three",
    ),
];

const CONTROLLER_RATE: (&str, &str, &str, &str) = (
    "controller_rate",
    "Controller rate",
    "Hz",
    "saturated PID and gravity laws: your controller's update rate; the certificate must then hold with the torque held between updates (empty: continuous time)",
);

const REQUIRED_MARGIN: (&str, &str, &str, &str) = (
    "required_margin",
    "Required margin",
    "",
    "check: relative margin of the nearest certified gains (default 0.1)",
);

/// A link the tip select offers: its name and what it says of it ("panda_link7: 7
/// joints, the chain rule's tip").
pub struct TipView {
    pub link: String,
    pub label: String,
}

/// Every link a chain can end at, as `urdf_outline` lists them (the chain rule's tip
/// first), for the tip select.
fn tip_views(outline: &crate::model::urdf::UrdfOutline) -> Vec<TipView> {
    outline
        .tips
        .iter()
        .map(|t| TipView {
            link: t.link.clone(),
            label: format!(
                "{}: {} joint{}{}",
                t.link,
                t.movable_joints,
                if t.movable_joints == 1 { "" } else { "s" },
                if t.default { " (chain rule)" } else { "" }
            ),
        })
        .collect()
}

/// What the chain rule takes when no tip is named (`model::urdf::chain`), in words.
const CHAIN_RULE: &str =
    "the longest chain of revolute joints from the root without a gripper, mimic or floating joint";

/// A fixed preset the form offers (one without required parameters).
pub struct PresetChoice {
    pub name: &'static str,
    pub dof: usize,
    pub description: &'static str,
}

#[derive(Template)]
#[template(path = "index.html")]
pub struct Page {
    pub form: FormState,
    pub errors: BTreeMap<String, String>,
    pub general_errors: Vec<String>,
    pub messages: Vec<String>,
    pub presets: Vec<PresetChoice>,
    pub tips: Vec<TipView>,
    pub result: Option<view::ResultView>,
    pub auth_on: bool,
    pub query: String,
    /// The page was asked for without any state: local storage may restore it.
    pub restore: bool,
}

impl Page {
    fn new(form: FormState, auth_on: bool) -> Self {
        let presets = crate::robot::presets()
            .into_iter()
            .filter(|p| p.params.is_empty())
            .map(|p| PresetChoice {
                name: p.name,
                dof: p.dof,
                description: p.description,
            })
            .collect();
        Self {
            query: form.query_string(),
            form,
            errors: BTreeMap::new(),
            general_errors: Vec::new(),
            messages: Vec::new(),
            presets,
            tips: Vec::new(),
            result: None,
            auth_on,
            restore: false,
        }
    }

    /// The field `name`, with its value and error.
    pub fn fv(&self, name: &str) -> FieldView {
        let (name, label, unit, hint) = FIELDS
            .iter()
            .chain(std::iter::once(&REQUIRED_MARGIN))
            .chain(std::iter::once(&CONTROLLER_RATE))
            .chain(DECENTRALISED.iter())
            .chain(TASK_SPACE.iter())
            .find(|f| f.0 == name)
            .copied()
            .unwrap_or(("", "", "", ""));
        FieldView {
            name,
            label,
            unit,
            hint,
            value: self.form.value(name).to_string(),
            error: self.errors.get(name).cloned(),
        }
    }

    /// The target and start converted to radians, when typed in degrees.
    pub fn converted(&self, name: &str) -> String {
        if self.form.unit != "deg" {
            return String::new();
        }
        let scale = form::angle_scale("deg");
        let items: Vec<String> = self
            .form
            .value(name)
            .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(|s| match s.parse::<f64>() {
                Ok(v) if v.is_finite() => format!("{:.4}", v * scale),
                _ => "?".into(),
            })
            .collect();
        if items.is_empty() {
            String::new()
        } else {
            format!("= {} rad", items.join(", "))
        }
    }

    fn render_response(&self, status: StatusCode) -> Response {
        match self.render() {
            Ok(html) => (
                status,
                [
                    (header::CONTENT_TYPE, "text/html; charset=utf-8"),
                    (header::CACHE_CONTROL, "no-store"),
                ],
                html,
            )
                .into_response(),
            Err(e) => (
                StatusCode::INTERNAL_SERVER_ERROR,
                [(header::CONTENT_TYPE, "text/plain; charset=utf-8")],
                format!("the page could not be rendered: {e}"),
            )
                .into_response(),
        }
    }
}

impl FormState {
    /// The text of the field `name` ("" for an unknown name).
    pub fn value(&self, name: &str) -> &str {
        match name {
            "mode" => &self.mode,
            "source" => &self.source,
            "preset" => &self.preset,
            "dof" => &self.dof,
            "lambda_max" => &self.lambda_max,
            "lambda_min" => &self.lambda_min,
            "k_c" => &self.k_c,
            "k_g" => &self.k_g,
            "k_m" => &self.k_m,
            "urdf" => &self.urdf,
            "tip" => &self.tip,
            "mesh_dir" => &self.mesh_dir,
            "payload_mass" => &self.payload_mass,
            "payload_lo" => &self.payload_lo,
            "payload_hi" => &self.payload_hi,
            "bounds_method" => &self.bounds_method,
            "law" => &self.law,
            "unit" => &self.unit,
            "q_d" => &self.q_d,
            "q0" => &self.q0,
            "u_max" => &self.u_max,
            "kp" => &self.kp,
            "kp_bar" => &self.kp_bar,
            "kd" => &self.kd,
            "ki" => &self.ki,
            "s_max" => &self.s_max,
            "sigma_p" => &self.sigma_p,
            "tau" => &self.tau,
            "settle_within" => &self.settle_within,
            "max_overshoot" => &self.max_overshoot,
            "required_margin" => &self.required_margin,
            "controller_rate" => &self.controller_rate,
            "pole" => &self.pole,
            "delta" => &self.delta,
            "v_max" => &self.v_max,
            "a_max" => &self.a_max,
            "delta_tolerance" => &self.delta_tolerance,
            "y_d" => &self.y_d,
            "task_axes" => &self.task_axes,
            "disturbance_bias" => &self.disturbance_bias,
            "disturbance_k1" => &self.disturbance_k1,
            "disturbance_k2" => &self.disturbance_k2,
            "motor_resistance" => &self.motor_resistance,
            "motor_torque_constant" => &self.motor_torque_constant,
            "motor_gear_ratio" => &self.motor_gear_ratio,
            "motor_inductance" => &self.motor_inductance,
            "motor_rotor_inertia" => &self.motor_rotor_inertia,
            _ => "",
        }
    }
}

/// `GET /`: the form, prefilled from the URL's query (the state a result page put
/// there), else the initial example.
pub async fn page<H: FormHost>(State(state): State<H>, RawQuery(query): RawQuery) -> Response {
    let auth_on = state.auth_on();
    let parsed = query
        .as_deref()
        .filter(|q| !q.is_empty())
        .map(serde_urlencoded::from_str::<FormState>);
    let mut page = match parsed {
        Some(Ok(f)) => Page::new(f.with_defaults(), auth_on),
        Some(Err(e)) => {
            let mut page = Page::new(FormState::initial(), auth_on);
            page.general_errors.push(format!(
                "the page's address could not be read as a form: {e}"
            ));
            page
        }
        None => {
            let mut page = Page::new(FormState::initial(), auth_on);
            page.restore = true;
            page
        }
    };
    page.query = page.form.query_string();
    page.render_response(StatusCode::OK)
}

/// A POST from another site is refused: a form on any page could otherwise make a
/// token-less server on localhost do work (the JSON API is safe by its content type).
fn cross_site(headers: &HeaderMap) -> bool {
    // A browser says where the request comes from; trust that first.
    match headers.get("sec-fetch-site").and_then(|v| v.to_str().ok()) {
        Some("same-origin" | "none") => return false,
        Some(_) => return true,
        None => {}
    }
    let host = headers.get(header::HOST).and_then(|v| v.to_str().ok());
    match (
        headers.get(header::ORIGIN).and_then(|v| v.to_str().ok()),
        host,
    ) {
        (Some("null"), _) => true,
        (Some(origin), Some(host)) => origin
            .split_once("://")
            .map(|(_, rest)| rest)
            .is_none_or(|o| !o.eq_ignore_ascii_case(host)),
        (Some(_), None) => true,
        _ => false,
    }
}

/// The form's body: read like the API's ([`FormHost::read_body`]: the
/// body limit, a Content-Length above it refused before anything is read, the body
/// timeout, UTF-8), and a body that cannot be read answered with the page itself,
/// the reason at its top, so that a browser keeps the form.
pub struct FormText(String);

impl<H: FormHost> FromRequest<H> for FormText {
    type Rejection = Response;

    async fn from_request(request: Request, state: &H) -> Result<Self, Response> {
        match state.read_body(request).await {
            Ok(text) => Ok(FormText(text)),
            Err(e) => {
                let why = match &e {
                    BodyError::TooLarge => format!(
                        "the form is larger than {} bytes, the server's limit (a URDF may have at most {} bytes): nothing was run",
                        MAX_BODY_BYTES,
                        crate::model::urdf::MAX_URDF_BYTES
                    ),
                    BodyError::Timeout(t) => format!(
                        "the form did not arrive within {} s: nothing was run; submit it again",
                        t.as_secs_f64()
                    ),
                    BodyError::NotUtf8 => "the form is not UTF-8 text: nothing was run".to_string(),
                    BodyError::Unreadable(_, why) => {
                        format!("the form could not be read ({why}): nothing was run")
                    }
                };
                let response = notice_page(state.auth_on(), e.status(), why);
                Err(if e.closes_connection() {
                    close_connection(response)
                } else {
                    response
                })
            }
        }
    }
}

/// The form's page with `why` at its top and the initial values, answered with
/// `status`: what the form shows when it could not keep the submitted values (its
/// body unreadable, the request past its deadline or stopped by shutdown).
pub fn notice_page(auth_on: bool, status: StatusCode, why: String) -> Response {
    let mut page = Page::new(FormState::initial(), auth_on);
    page.general_errors.push(why);
    page.render_response(status)
}

/// `POST /` (form-encoded): read the URDF's tips, or run the form's request.
///
/// Inline are only the checks that need no work: the fields decoded, a cross-site
/// post refused, the token. Everything else (Read URDF, the request built from the
/// form, the contract and the run) is work and goes through the service's slots
/// ([`FormHost::compute`]), with the work limit and cancel-on-drop of the API.
pub async fn submit<H: FormHost>(
    State(state): State<H>,
    headers: HeaderMap,
    FormText(body): FormText,
) -> Response {
    let auth_on = state.auth_on();
    let form: FormState = match serde_urlencoded::from_str::<FormState>(&body) {
        Ok(f) => f.with_defaults(),
        Err(e) => {
            let mut page = Page::new(FormState::initial(), auth_on);
            page.general_errors
                .push(format!("the form could not be read: {e}"));
            return page.render_response(StatusCode::BAD_REQUEST);
        }
    };
    drop(body);
    let mut page = Page::new(form, auth_on);
    if cross_site(&headers) {
        page.general_errors.push(
            "refused: this form was sent from another site (open gaintune's own page)".into(),
        );
        return page.render_response(StatusCode::FORBIDDEN);
    }
    let header_token = headers.get(header::AUTHORIZATION).and_then(bearer_token);
    let token = header_token.unwrap_or(page.form.token.as_str());
    if !state.token_accepted(token) {
        page.errors
            .insert("token".into(), "this server needs its bearer token".into());
        return page.render_response(StatusCode::UNAUTHORIZED);
    }
    // A full queue (or a server shutting down) answers with the page itself (503,
    // Retry-After), every value kept and nothing run, so that a browser without
    // JavaScript keeps the form.
    let busy_page = Page::new(page.form.clone(), page.auth_on);
    let busy = move |why: &'static str| {
        let mut busy_page = busy_page;
        busy_page.general_errors.push(format!(
            "the server is busy ({why}): nothing was run and your values are kept; submit again in a moment"
        ));
        let mut r = busy_page.render_response(StatusCode::SERVICE_UNAVAILABLE);
        r.headers_mut().insert(
            header::RETRY_AFTER,
            axum::http::HeaderValue::from_static("1"),
        );
        r
    };
    state
        .compute(
            Box::new(move |limit: &WorkLimit| run_form(page, limit)),
            Box::new(busy),
        )
        .await
}

/// The form's work, in a compute slot: Read URDF, or the request built from the
/// form run through the one dispatcher; the page of its answer.
fn run_form(mut page: Page, limit: &WorkLimit) -> Response {
    // A preset's target, start and torque limits are not a URDF's (issue #27).
    if let Some((preset, cleared)) = page.form.clear_other_robots_values() {
        page.messages.push(format!(
            "cleared {}: they belong to the preset {preset}, not to this URDF; type them for the URDF (Read URDF fills the torque limits from its effort limits)",
            cleared.join(", ")
        ));
        page.query = page.form.query_string();
    }
    if page.form.source == "urdf" && page.form.action == "read_urdf" {
        read_urdf(&mut page);
        return page.render_response(StatusCode::OK);
    }
    let mut rule_tip = None;
    if page.form.source == "urdf"
        && let Ok(outline) = crate::model::urdf::urdf_outline(&page.form.urdf)
    {
        page.tips = tip_views(&outline);
        rule_tip = outline.tips.into_iter().find(|t| t.default).map(|t| t.link);
    }
    let (kind, mut request) = match form::to_request(&page.form) {
        Ok(r) => r,
        Err(problems) => {
            for p in problems {
                page.errors.entry(p.field).or_insert(p.message);
            }
            return page.render_response(StatusCode::UNPROCESSABLE_ENTITY);
        }
    };
    if page.form.unit == "deg" {
        // A prismatic joint's entry is in metres whatever the angle unit (a probe
        // found the Stanford arm's 0.6 m sent as 0.0105).
        let prismatic = crate::contract::raw_request_from_value(&request)
            .ok()
            .and_then(|raw| raw.robot)
            .and_then(|r| crate::robot::model_robot(&r.model_fields()).ok())
            .map(|m| {
                m.bare
                    .joints
                    .iter()
                    .map(|j| j.kind == crate::model::JointKind::Prismatic)
                    .collect::<Vec<_>>()
            })
            .unwrap_or_default();
        form::unscale_prismatic(&mut request, &prismatic, form::angle_scale("deg"));
    }
    let parsed = match execute::parse_value(kind, &request) {
        Ok(p) => p,
        Err(e) => {
            place_errors(&mut page, e);
            return page.render_response(StatusCode::UNPROCESSABLE_ENTITY);
        }
    };
    match execute::run(&parsed, limit) {
        Ok(outcome) => {
            // The exports may say "certified": this tune was computed here.
            let computed = crate::export::Computed::new(&outcome, &parsed.provenance);
            let mesh_dir = Some(page.form.mesh_dir.trim()).filter(|d| !d.is_empty());
            page.result = Some(view::result(
                &computed,
                &request,
                kind == Kind::Check,
                rule_tip.as_deref(),
                mesh_dir,
            ));
            page.render_response(StatusCode::OK)
        }
        Err(e) => {
            place_errors(&mut page, e);
            page.render_response(StatusCode::UNPROCESSABLE_ENTITY)
        }
    }
}

/// Each contract error next to its field, or at the top when it names none.
fn place_errors(page: &mut Page, e: crate::InvalidInput) {
    for f in e.errors {
        match form::field_of_pointer(&f.pointer) {
            Some(field) => {
                page.errors
                    .entry(field.to_string())
                    .and_modify(|m| {
                        m.push_str("; ");
                        m.push_str(&f.detail);
                    })
                    .or_insert(f.detail);
            }
            None if f.pointer.is_empty() => page.general_errors.push(f.detail),
            None => page
                .general_errors
                .push(format!("{}: {}", f.pointer, f.detail)),
        }
    }
}

/// Lists every link of the URDF a chain can end at, keeps the tip the engineer
/// chose when the URDF has it (else takes the chain rule's, and says so), names the
/// chain's joints and how its tip was chosen, shows the URDF reading's notes, and
/// prefills the torque limits from the chain's effort limits (unless typed).
fn read_urdf(page: &mut Page) {
    let outline = match crate::model::urdf::urdf_outline(&page.form.urdf) {
        Ok(o) => o,
        Err(e) => {
            page.errors.insert("urdf".into(), e.to_string());
            return;
        }
    };
    page.tips = tip_views(&outline);
    let rule_tip = outline
        .tips
        .iter()
        .find(|t| t.default)
        .map(|t| t.link.clone());
    let typed = page.form.tip.trim().to_string();
    let known = outline.tips.iter().any(|t| t.link == typed);
    let chosen_by = if known && rule_tip.as_deref() != Some(typed.as_str()) {
        format!("your tip {typed}")
    } else {
        let Some(rule_tip) = rule_tip else {
            page.errors.insert(
                "tip".into(),
                "this URDF has no chain of movable joints the chain rule can take: name a tip"
                    .into(),
            );
            return;
        };
        if !typed.is_empty() && !known {
            page.messages.push(format!(
                "{typed} is not a link of this URDF: the chain rule's tip {rule_tip} is taken instead (the tip select lists every link)"
            ));
        }
        page.form.tip = rule_tip;
        format!("chosen by the chain rule ({CHAIN_RULE})")
    };
    let read = match crate::model::urdf::read_urdf(
        &page.form.urdf,
        Some(&page.form.tip),
        nalgebra::Vector3::new(0.0, 0.0, -9.81),
    ) {
        Ok(m) => m,
        Err(e) => {
            page.errors.insert("tip".into(), e.to_string());
            return;
        }
    };
    let names = read.model.joint_names();
    let efforts: Vec<Option<f64>> = read.joints.iter().map(|j| j.effort).collect();
    let chain = format!(
        "URDF read: {} joint{} from the root to {} ({}), {chosen_by}",
        names.len(),
        if names.len() == 1 { "" } else { "s" },
        page.form.tip,
        names.join(", ")
    );
    let limits = if !page.form.u_max.trim().is_empty() {
        "your torque limits are kept (clear the field and read again to take the URDF's effort limits)".to_string()
    } else if !efforts.is_empty() && efforts.iter().all(Option::is_some) {
        page.form.u_max = efforts
            .iter()
            .map(|e| format!("{}", e.unwrap_or(0.0)))
            .collect::<Vec<_>>()
            .join(", ");
        "torque limits set from their effort limits".to_string()
    } else {
        "the URDF gives no effort limit for some of them, so type the torque limits".to_string()
    };
    page.messages.push(format!("{chain}; {limits}"));
    for note in &read.notes {
        page.messages.push(format!("URDF reading: {note}"));
    }
    page.query = page.form.query_string();
}
