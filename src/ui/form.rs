//! The web form's state and its translation into a contract request.
//!
//! The form is the edge here: every field arrives as text, is read into the JSON
//! request the API takes (numbers checked finite, degrees converted), and the
//! request then goes through the one dispatcher like any other. A field error is
//! named by the form field's name; an error the contract finds (a JSON pointer) is
//! mapped back onto the field that produced it ([`field_of_pointer`]).

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};

use crate::execute::Kind;
use crate::laws::{LawName, Route};

/// Every field of the form, as text, exactly as the engineer typed it. It is
/// echoed back into the page after every submission, so that nothing typed is lost
/// on an error, and (but for `urdf` and `token`) it is what the page's URL carries.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(default)]
pub struct FormState {
    /// `tune` (default) or `check`.
    pub mode: String,
    /// `run` (default) or `read_urdf` (list the URDF's tips and prefill its limits).
    pub action: String,
    /// `preset` (default), `bounds` or `urdf`.
    pub source: String,
    pub preset: String,
    pub dof: String,
    pub lambda_max: String,
    pub lambda_min: String,
    pub k_c: String,
    pub k_g: String,
    pub k_m: String,
    pub urdf: String,
    pub tip: String,
    pub payload_mass: String,
    pub payload_lo: String,
    pub payload_hi: String,
    /// `sound` (default) or `sampled`.
    pub bounds_method: String,
    pub law: String,
    /// `rad` (default) or `deg`: the unit of `q_d` and `q0`.
    pub unit: String,
    pub q_d: String,
    pub q0: String,
    pub u_max: String,
    pub kp: String,
    pub kp_bar: String,
    pub kd: String,
    pub ki: String,
    pub s_max: String,
    pub sigma_p: String,
    pub tau: String,
    pub settle_within: String,
    pub max_overshoot: String,
    pub required_margin: String,
    /// The gravity-compensated laws' controller rate, Hz (issue #31): the certificate
    /// must then hold with the torque held between updates.
    pub controller_rate: String,
    /// The gravity-compensated laws' disturbance (Arimoto–Miyazaki Sec. 2): a
    /// constant bias per joint, N m, and the constants k₁, k₂ of (21).
    pub disturbance_bias: String,
    pub disturbance_k1: String,
    pub disturbance_k2: String,
    /// The gravity-compensated laws' DC motors (Arimoto–Miyazaki Sec. 3), per joint:
    /// R (Ω), K (N m/A), gear ratio N, L (H).
    pub motor_resistance: String,
    pub motor_torque_constant: String,
    pub motor_gear_ratio: String,
    pub motor_inductance: String,
    pub motor_rotor_inertia: String,
    /// The decentralised laws: the pole p, Δ and the motion's limits.
    pub pole: String,
    pub delta: String,
    pub v_max: String,
    pub a_max: String,
    /// `tune` of a decentralised law: the Δ search's relative cost tolerance.
    pub delta_tolerance: String,
    /// The task-space PID: the tip's target y₀ (m, one per axis) and the task axes
    /// (`x, y, z` or a subset; empty: all three).
    pub y_d: String,
    pub task_axes: String,
    /// The directory the complete MuJoCo model (MJCF) export reads the URDF's mesh
    /// files from (`export::ModelOptions::mesh_dir`; empty: no mesh is written).
    pub mesh_dir: String,
    /// The bearer token, when the server wants one (never put in the URL).
    pub token: String,
    /// The robot the page's target, start and torque limits were shown for
    /// ([`FormState::robot_key`] of the page that sent this form; hidden), and those
    /// values as shown: what [`FormState::clear_other_robots_values`] compares with.
    pub values_for: String,
    pub shown_q_d: String,
    pub shown_q0: String,
    pub shown_u_max: String,
}

impl FormState {
    /// The form as first shown: the Pelican preset, PID with gravity compensation,
    /// the target and torque limits of `examples/tune_pelican_gravity_pid.json`.
    pub fn initial() -> Self {
        Self {
            mode: "tune".into(),
            action: "run".into(),
            source: "preset".into(),
            preset: "pelican".into(),
            bounds_method: "sound".into(),
            law: "pid_gravity_compensation".into(),
            unit: "rad".into(),
            q_d: "0.5, 0.4".into(),
            u_max: "150, 15".into(),
            kp: "500".into(),
            s_max: "0.5".into(),
            dof: "2".into(),
            lambda_max: "1.33".into(),
            k_c: "0.7".into(),
            k_g: "75.46".into(),
            ..Self::default()
        }
    }

    /// Blank choices take their defaults (a form sent without them, or from a URL
    /// that names only a few fields).
    pub fn with_defaults(mut self) -> Self {
        let fill = |v: &mut String, d: &str| {
            if v.trim().is_empty() {
                *v = d.into();
            }
        };
        fill(&mut self.mode, "tune");
        fill(&mut self.action, "run");
        fill(&mut self.source, "preset");
        fill(&mut self.preset, "pelican");
        fill(&mut self.bounds_method, "sound");
        fill(&mut self.law, "pid_gravity_compensation");
        fill(&mut self.unit, "rad");
        self
    }

    pub fn is_check(&self) -> bool {
        self.mode == "check"
    }

    pub fn is_kasac(&self) -> bool {
        self.law == "saturated_pid"
    }

    /// The form's law through the registry's route ([`LawName::route`]); `None`
    /// for a name the contract does not know (the request then says so).
    fn route(&self) -> Option<Route> {
        serde_json::from_value::<LawName>(Value::String(self.law.clone()))
            .ok()
            .map(LawName::route)
    }

    pub fn is_decentralised(&self) -> bool {
        matches!(self.route(), Some(Route::Decentralised(_)))
    }

    pub fn is_task_space(&self) -> bool {
        matches!(self.route(), Some(Route::TaskSpace))
    }

    /// Which robot the form describes, as the page records it for its values:
    /// `preset:<name>`, `bounds` or `urdf`.
    pub fn robot_key(&self) -> String {
        match self.source.as_str() {
            "bounds" => "bounds".into(),
            "urdf" => "urdf".into(),
            _ => format!("preset:{}", self.preset.trim()),
        }
    }

    /// Issue #27: the robot source switched from a preset to a URDF, and the target
    /// q_d, start q0 and torque limits u_max still hold what the preset's page showed
    /// (the engineer did not change them): they belong to the preset, not to this
    /// URDF, so they are cleared (a value typed since is kept). Returns the preset's
    /// name and the fields cleared, for the page to say so.
    pub fn clear_other_robots_values(&mut self) -> Option<(String, Vec<&'static str>)> {
        if self.source != "urdf" {
            return None;
        }
        let preset = self.values_for.strip_prefix("preset:")?.to_string();
        let mut cleared = Vec::new();
        for (name, value, shown) in [
            ("q_d", &mut self.q_d, &self.shown_q_d),
            ("q0", &mut self.q0, &self.shown_q0),
            ("u_max", &mut self.u_max, &self.shown_u_max),
        ] {
            if !value.trim().is_empty() && value.trim() == shown.trim() {
                value.clear();
                cleared.push(name);
            }
        }
        (!cleared.is_empty()).then_some((preset, cleared))
    }

    /// The state for the page's URL: every field but the URDF text and the token.
    pub fn query_string(&self) -> String {
        let Ok(serde_json::Value::Object(fields)) = serde_json::to_value(self) else {
            return String::new();
        };
        let pairs: Vec<(String, String)> = fields
            .into_iter()
            .filter(|(k, _)| {
                !matches!(
                    k.as_str(),
                    "urdf"
                        | "token"
                        | "action"
                        | "values_for"
                        | "shown_q_d"
                        | "shown_q0"
                        | "shown_u_max"
                )
            })
            .filter_map(|(k, v)| match v {
                Value::String(s) if !s.is_empty() => Some((k, s)),
                _ => None,
            })
            .collect();
        serde_urlencoded::to_string(&pairs).unwrap_or_default()
    }
}

/// A field the form could not read, by the form field's name.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldProblem {
    pub field: String,
    pub message: String,
}

impl FieldProblem {
    fn new(field: &str, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// One number typed into `field`: finite, or a problem naming the field.
fn number(field: &str, text: &str) -> Result<f64, FieldProblem> {
    let t = text.trim();
    let v: f64 = t
        .parse()
        .map_err(|_| FieldProblem::new(field, format!("{t:?} is not a number")))?;
    if !v.is_finite() {
        return Err(FieldProblem::new(
            field,
            format!("{t:?} is not a finite number"),
        ));
    }
    Ok(v)
}

/// A number as the JSON a person would write: an integral value as an integer, so that
/// the form's request and a hand-written file hash alike (`input_sha256`).
fn json_number(v: f64) -> Value {
    const EXACT: f64 = 9_007_199_254_740_992.0; // 2^53
    if v.fract() == 0.0 && v.abs() < EXACT {
        // Exact: |v| < 2^53 and integral.
        json!(v as i64)
    } else {
        json!(v)
    }
}

/// A per-joint field: numbers separated by commas, spaces or semicolons. One number
/// stands for every joint (the contract's per-joint scalar).
fn per_joint(field: &str, text: &str, scale: f64) -> Result<Option<Value>, FieldProblem> {
    let items: Vec<&str> = text
        .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .collect();
    if items.is_empty() {
        return Ok(None);
    }
    let values = items
        .iter()
        .map(|s| number(field, s).map(|v| v * scale))
        .collect::<Result<Vec<f64>, _>>()?;
    Ok(Some(match values.as_slice() {
        [one] => json_number(*one),
        many => Value::Array(many.iter().map(|v| json_number(*v)).collect()),
    }))
}

fn optional_number(field: &str, text: &str) -> Result<Option<f64>, FieldProblem> {
    if text.trim().is_empty() {
        Ok(None)
    } else {
        number(field, text).map(Some)
    }
}

/// Collects problems so that every bad field is reported at once.
#[derive(Default)]
struct Reader {
    problems: Vec<FieldProblem>,
}

impl Reader {
    fn take<T>(&mut self, r: Result<Option<T>, FieldProblem>) -> Option<T> {
        match r {
            Ok(v) => v,
            Err(p) => {
                self.problems.push(p);
                None
            }
        }
    }
    fn require(&mut self, field: &str, v: Option<f64>, what: &str) -> Option<f64> {
        if v.is_none() && !self.problems.iter().any(|p| p.field == field) {
            self.problems
                .push(FieldProblem::new(field, format!("{what} is required")));
        }
        v
    }
}

/// The angle factor of `q_d` and `q0`: 1 for radians, π/180 for degrees.
pub fn angle_scale(unit: &str) -> f64 {
    if unit == "deg" {
        std::f64::consts::PI / 180.0
    } else {
        1.0
    }
}

/// The task-space PID's request: y₀ and the axes, q0, u_max, the gains for `check`
/// and `settle_within` for `tune` (q_d is not this law's target).
fn task_space_request(
    form: &FormState,
    mut r: Reader,
    mut request: Map<String, Value>,
    scale: f64,
) -> Result<(Kind, Value), Vec<FieldProblem>> {
    let check = form.is_check();
    match r.take(per_joint("y_d", &form.y_d, 1.0)) {
        Some(Value::Array(v)) => {
            request.insert("y_d".into(), Value::Array(v));
        }
        Some(one) => {
            request.insert("y_d".into(), Value::Array(vec![one]));
        }
        None if !r.problems.iter().any(|p| p.field == "y_d") => r.problems.push(FieldProblem::new(
            "y_d",
            "the tip's target is required (m, one per task axis)",
        )),
        None => {}
    }
    for (field, text, s) in [("q0", &form.q0, scale), ("u_max", &form.u_max, 1.0)] {
        if let Some(v) = r.take(per_joint(field, text, s)) {
            request.insert(field.into(), v);
        }
    }
    let mut controller = Map::new();
    controller.insert("law".into(), json!(form.law));
    let axes: Vec<Value> = form
        .task_axes
        .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .map(|s| json!(s.to_lowercase()))
        .collect();
    if !axes.is_empty() {
        controller.insert("task_axes".into(), Value::Array(axes));
    }
    if check {
        for (name, text) in [("kd", &form.kd), ("kp", &form.kp), ("ki", &form.ki)] {
            if let Some(v) = r.take(per_joint(name, text, 1.0)) {
                controller.insert(name.into(), v);
            }
        }
    } else if let Some(v) = r.take(optional_number("settle_within", &form.settle_within)) {
        request.insert("tuning".into(), json!({"settle_within": json_number(v)}));
    }
    request.insert("controller".into(), Value::Object(controller));
    if !r.problems.is_empty() {
        return Err(r.problems);
    }
    let kind = if check { Kind::Check } else { Kind::Tune };
    Ok((kind, Value::Object(request)))
}

/// Degrees are for revolute joints: the entries of `q_d` and `q0` at the joints
/// flagged in `prismatic` (metres, which `to_request` scaled like angles) are put
/// back as typed. A one-number field becomes an array when the joints differ.
pub fn unscale_prismatic(request: &mut Value, prismatic: &[bool], scale: f64) {
    if scale == 1.0 || !prismatic.iter().any(|p| *p) {
        return;
    }
    for key in ["q_d", "q0"] {
        let Some(v) = request.get_mut(key) else {
            continue;
        };
        let values: Vec<f64> = match &*v {
            Value::Array(a) => a.iter().filter_map(Value::as_f64).collect(),
            other => match other.as_f64() {
                Some(x) => vec![x; prismatic.len()],
                None => continue,
            },
        };
        if values.len() != prismatic.len() {
            continue;
        }
        *v = Value::Array(
            values
                .iter()
                .zip(prismatic)
                .map(|(x, p)| json_number(if *p { x / scale } else { *x }))
                .collect(),
        );
    }
}

/// The contract request the form describes, and which command runs it.
pub fn to_request(form: &FormState) -> Result<(Kind, Value), Vec<FieldProblem>> {
    let mut r = Reader::default();
    let mut robot = Map::new();
    match form.source.as_str() {
        "bounds" => {
            let dof = r.take(optional_number("dof", &form.dof));
            let dof = r.require("dof", dof, "the number of joints");
            let mut b = Map::new();
            if let Some(d) = dof {
                b.insert("dof".into(), json_number(d));
            }
            for (field, text, required) in [
                ("lambda_max", &form.lambda_max, true),
                ("k_c", &form.k_c, true),
                ("k_g", &form.k_g, true),
                ("lambda_min", &form.lambda_min, false),
                ("k_m", &form.k_m, false),
            ] {
                let v = r.take(optional_number(field, text));
                let v = if required {
                    r.require(field, v, field)
                } else {
                    v
                };
                if let Some(v) = v {
                    b.insert(field.into(), json_number(v));
                }
            }
            robot.insert("bounds".into(), Value::Object(b));
        }
        "urdf" => {
            if form.urdf.trim().is_empty() {
                r.problems.push(FieldProblem::new(
                    "urdf",
                    "paste a URDF document or choose a file",
                ));
            }
            robot.insert("urdf".into(), json!(form.urdf));
            if !form.tip.trim().is_empty() {
                robot.insert("tip".into(), json!(form.tip.trim()));
            }
        }
        _ => {
            robot.insert("preset".into(), json!(form.preset.trim()));
        }
    }
    if form.source != "bounds" {
        let mass = r.take(optional_number("payload_mass", &form.payload_mass));
        let lo = r.take(optional_number("payload_lo", &form.payload_lo));
        let hi = r.take(optional_number("payload_hi", &form.payload_hi));
        if mass.is_some() || lo.is_some() || hi.is_some() {
            let mut p = Map::new();
            p.insert("mass".into(), json_number(mass.unwrap_or(0.0)));
            match (lo, hi) {
                (Some(lo), Some(hi)) => {
                    p.insert("range".into(), json!([json_number(lo), json_number(hi)]));
                }
                (None, None) => {}
                (Some(_), None) => r.problems.push(FieldProblem::new(
                    "payload_hi",
                    "give both ends of the payload range, or neither",
                )),
                (None, Some(_)) => r.problems.push(FieldProblem::new(
                    "payload_lo",
                    "give both ends of the payload range, or neither",
                )),
            }
            robot.insert("payload".into(), Value::Object(p));
        }
        if form.bounds_method == "sampled" {
            robot.insert("bounds_method".into(), json!("sampled"));
        }
    }
    let mut request = Map::new();
    request.insert("robot".into(), Value::Object(robot));
    let scale = angle_scale(&form.unit);
    if form.is_task_space() {
        return task_space_request(form, r, request, scale);
    }
    match r.take(per_joint("q_d", &form.q_d, scale)) {
        Some(v) => {
            request.insert("q_d".into(), v);
        }
        None if !r.problems.iter().any(|p| p.field == "q_d") => r
            .problems
            .push(FieldProblem::new("q_d", "the target posture is required")),
        None => {}
    }
    if let Some(v) = r.take(per_joint("q0", &form.q0, scale)) {
        request.insert("q0".into(), v);
    }
    if let Some(v) = r.take(per_joint("u_max", &form.u_max, 1.0)) {
        request.insert("u_max".into(), v);
    }
    let mut controller = Map::new();
    controller.insert("law".into(), json!(form.law));
    let check = form.is_check();
    let kasac = form.is_kasac();
    if form.is_decentralised() {
        for (field, text) in [("pole", &form.pole), ("delta", &form.delta)] {
            if let Some(v) = r.take(optional_number(field, text)) {
                controller.insert(field.into(), json_number(v));
            }
        }
        request.insert("controller".into(), Value::Object(controller));
        let mut motion = Map::new();
        for (field, text) in [("v_max", &form.v_max), ("a_max", &form.a_max)] {
            if let Some(v) = r.take(per_joint(field, text, 1.0)) {
                motion.insert(field.into(), v);
            }
        }
        if !motion.is_empty() {
            request.insert("motion".into(), Value::Object(motion));
        }
        if !check && let Some(v) = r.take(optional_number("delta_tolerance", &form.delta_tolerance))
        {
            request.insert(
                "pole_search".into(),
                json!({"delta_tolerance": json_number(v)}),
            );
        }
        if !r.problems.is_empty() {
            return Err(r.problems);
        }
        let kind = if check { Kind::Check } else { Kind::Tune };
        return Ok((kind, Value::Object(request)));
    }
    let mut gain = |name: &str, text: &str, controller: &mut Map<String, Value>| {
        if let Some(v) = r.take(per_joint(name, text, 1.0)) {
            controller.insert(name.into(), v);
        }
    };
    if kasac || check {
        gain("kp", &form.kp, &mut controller);
    }
    if kasac {
        gain("kp_bar", &form.kp_bar, &mut controller);
    }
    if check {
        gain("kd", &form.kd, &mut controller);
        gain("ki", &form.ki, &mut controller);
    }
    if kasac {
        for (field, text) in [("s_max", &form.s_max), ("sigma_p", &form.sigma_p)] {
            if let Some(v) = r.take(optional_number(field, text)) {
                controller.insert(field.into(), json_number(v));
            }
        }
    }
    request.insert("controller".into(), Value::Object(controller));
    if let Some(v) = r.take(optional_number("controller_rate", &form.controller_rate)) {
        request.insert("controller_rate".into(), json_number(v));
    }
    if !kasac {
        let mut disturbance = Map::new();
        if let Some(v) = r.take(per_joint("disturbance_bias", &form.disturbance_bias, 1.0)) {
            disturbance.insert("bias".into(), v);
        }
        for (key, field, text) in [
            ("k1", "disturbance_k1", &form.disturbance_k1),
            ("k2", "disturbance_k2", &form.disturbance_k2),
        ] {
            if let Some(v) = r.take(optional_number(field, text)) {
                disturbance.insert(key.into(), json_number(v));
            }
        }
        if !disturbance.is_empty() {
            request.insert("disturbance".into(), Value::Object(disturbance));
        }
        let mut motors = Map::new();
        for (key, field, text) in [
            ("resistance", "motor_resistance", &form.motor_resistance),
            (
                "torque_constant",
                "motor_torque_constant",
                &form.motor_torque_constant,
            ),
            ("gear_ratio", "motor_gear_ratio", &form.motor_gear_ratio),
            ("inductance", "motor_inductance", &form.motor_inductance),
            (
                "rotor_inertia",
                "motor_rotor_inertia",
                &form.motor_rotor_inertia,
            ),
        ] {
            if let Some(v) = r.take(per_joint(field, text, 1.0)) {
                motors.insert(key.into(), v);
            }
        }
        if !motors.is_empty() {
            request.insert("motors".into(), Value::Object(motors));
        }
    }
    if kasac && let Some(v) = r.take(optional_number("tau", &form.tau)) {
        request.insert("tau".into(), json_number(v));
    }
    if check {
        if let Some(v) = r.take(optional_number("required_margin", &form.required_margin)) {
            request.insert("required_margin".into(), json_number(v));
        }
    } else if !kasac {
        let mut tuning = Map::new();
        for (field, text) in [
            ("settle_within", &form.settle_within),
            ("max_overshoot", &form.max_overshoot),
        ] {
            if let Some(v) = r.take(optional_number(field, text)) {
                tuning.insert(field.into(), json_number(v));
            }
        }
        if !tuning.is_empty() {
            request.insert("tuning".into(), Value::Object(tuning));
        }
    }
    if !r.problems.is_empty() {
        return Err(r.problems);
    }
    let kind = if check { Kind::Check } else { Kind::Tune };
    Ok((kind, Value::Object(request)))
}

/// The form field a contract pointer names, or `None` for an error of the whole
/// request (shown at the top of the page).
pub fn field_of_pointer(pointer: &str) -> Option<&'static str> {
    let segments: Vec<&str> = pointer.split('/').skip(1).collect();
    let field = match segments.as_slice() {
        ["robot", "bounds", f, ..] => match *f {
            "dof" => "dof",
            "lambda_max" => "lambda_max",
            "lambda_min" => "lambda_min",
            "k_c" => "k_c",
            "k_g" => "k_g",
            "k_m" => "k_m",
            _ => return None,
        },
        ["robot", "urdf", ..] => "urdf",
        ["robot", "tip", ..] => "tip",
        ["robot", "preset", ..] => "preset",
        ["robot", "payload", "range", i, ..] => {
            if *i == "1" {
                "payload_hi"
            } else {
                "payload_lo"
            }
        }
        ["robot", "payload", ..] => "payload_mass",
        ["robot", "bounds_method", ..] => "bounds_method",
        ["q_d", ..] => "q_d",
        ["y_d", ..] => "y_d",
        ["q0", ..] => "q0",
        ["u_max", ..] => "u_max",
        ["tau", ..] => "tau",
        ["required_margin", ..] => "required_margin",
        ["controller_rate", ..] => "controller_rate",
        ["controller", "law", ..] => "law",
        ["controller", f, ..] => match *f {
            "kp" => "kp",
            "kp_bar" => "kp_bar",
            "kd" => "kd",
            "ki" => "ki",
            "s_max" => "s_max",
            "sigma_p" => "sigma_p",
            "pole" => "pole",
            "delta" => "delta",
            "task_axes" => "task_axes",
            _ => return None,
        },
        ["disturbance", "bias", ..] => "disturbance_bias",
        ["disturbance", "k1", ..] => "disturbance_k1",
        ["disturbance", "k2", ..] => "disturbance_k2",
        ["motors", "resistance", ..] => "motor_resistance",
        ["motors", "torque_constant", ..] => "motor_torque_constant",
        ["motors", "gear_ratio", ..] => "motor_gear_ratio",
        ["motors", "inductance", ..] => "motor_inductance",
        ["motors", "rotor_inertia", ..] => "motor_rotor_inertia",
        ["motion", "v_max", ..] => "v_max",
        ["motion", "a_max", ..] => "a_max",
        ["pole_search", "delta_tolerance", ..] => "delta_tolerance",
        ["tuning", "settle_within", ..] => "settle_within",
        ["tuning", "max_overshoot", ..] => "max_overshoot",
        _ => return None,
    };
    Some(field)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_initial_form_is_the_pelican_pid_example() {
        let (kind, request) = to_request(&FormState::initial()).expect("valid");
        assert_eq!(kind, Kind::Tune);
        let example: Value =
            serde_json::from_str(include_str!("../../examples/tune_pelican_gravity_pid.json"))
                .expect("json");
        assert_eq!(request, example);
        // So the page's input_sha256 is the file's.
        assert_eq!(
            crate::execute::input_sha256(Kind::Tune, &request),
            crate::execute::input_sha256(Kind::Tune, &example)
        );
    }

    #[test]
    fn degrees_are_converted_to_radians() {
        let form = FormState {
            unit: "deg".into(),
            q_d: "90, -45".into(),
            ..FormState::initial()
        };
        let (_, request) = to_request(&form).expect("valid");
        let q = request["q_d"].as_array().expect("array");
        assert!((q[0].as_f64().unwrap_or(0.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((q[1].as_f64().unwrap_or(0.0) + std::f64::consts::FRAC_PI_4).abs() < 1e-15);
    }

    #[test]
    fn every_bad_field_is_named_and_non_finite_numbers_are_refused() {
        let form = FormState {
            q_d: "0.5, abc".into(),
            u_max: "inf".into(),
            payload_lo: "NaN".into(),
            ..FormState::initial()
        };
        let problems = to_request(&form).expect_err("bad fields");
        let fields: Vec<&str> = problems.iter().map(|p| p.field.as_str()).collect();
        assert_eq!(fields, ["payload_lo", "q_d", "u_max"], "{problems:?}");
        assert!(problems[2].message.contains("finite"), "{problems:?}");
    }

    /// The disturbance fields become the contract's `disturbance` object for the
    /// gravity laws, are left out for Kasac's (which refuses it), and the contract's
    /// pointers into it come back to them.
    #[test]
    fn the_disturbance_fields_reach_the_request_of_the_gravity_laws_only() {
        let form = FormState {
            mode: "check".into(),
            kp: "80, 20".into(),
            kd: "10, 5".into(),
            ki: "20, 4".into(),
            disturbance_bias: "0.8, -0.3".into(),
            disturbance_k2: "0.5".into(),
            ..FormState::initial()
        };
        let (_, request) = to_request(&form).expect("valid");
        assert_eq!(
            request["disturbance"],
            json!({"bias": [0.8, -0.3], "k2": 0.5})
        );
        let kasac = FormState {
            law: "saturated_pid".into(),
            ..form.clone()
        };
        let (_, request) = to_request(&kasac).expect("valid");
        assert!(request.get("disturbance").is_none());
        let bad = FormState {
            disturbance_k1: "NaN".into(),
            ..form
        };
        let problems = to_request(&bad).expect_err("bad field");
        assert_eq!(problems[0].field, "disturbance_k1");
        assert_eq!(
            field_of_pointer("/disturbance/bias/1"),
            Some("disturbance_bias")
        );
        assert_eq!(field_of_pointer("/disturbance/k2"), Some("disturbance_k2"));
        assert_eq!(
            field_of_pointer("/motors/inductance/1"),
            Some("motor_inductance")
        );
        let motors = FormState {
            mode: "check".into(),
            kp: "80, 20".into(),
            kd: "10, 5".into(),
            ki: "20, 4".into(),
            motor_resistance: "2".into(),
            motor_torque_constant: "0.05, 0.04".into(),
            ..FormState::initial()
        };
        let (_, request) = to_request(&motors).expect("valid");
        assert_eq!(
            request["motors"],
            json!({"resistance": 2, "torque_constant": [0.05, 0.04]})
        );
    }

    #[test]
    fn contract_pointers_map_to_their_fields() {
        assert_eq!(field_of_pointer("/q_d/1"), Some("q_d"));
        assert_eq!(field_of_pointer("/robot/bounds/k_g"), Some("k_g"));
        assert_eq!(
            field_of_pointer("/robot/payload/range/1"),
            Some("payload_hi")
        );
        assert_eq!(field_of_pointer("/controller/kd/0"), Some("kd"));
        assert_eq!(
            field_of_pointer("/tuning/settle_within"),
            Some("settle_within")
        );
        assert_eq!(field_of_pointer(""), None);
    }

    #[test]
    fn a_presets_values_are_cleared_for_a_urdf_unless_changed() {
        let mut form = FormState {
            source: "urdf".into(),
            values_for: "preset:pelican".into(),
            shown_q_d: "0.5, 0.4".into(),
            shown_q0: String::new(),
            shown_u_max: "150, 15".into(),
            q_d: " 0.5, 0.4".into(),
            u_max: "1, 2, 3".into(),
            ..FormState::initial()
        };
        let (preset, cleared) = form.clear_other_robots_values().expect("cleared");
        assert_eq!((preset.as_str(), cleared), ("pelican", vec!["q_d"]));
        assert_eq!((form.q_d.as_str(), form.u_max.as_str()), ("", "1, 2, 3"));
        // Values shown for a URDF, or a form without the page's record, are kept.
        for values_for in ["urdf", "bounds", ""] {
            let mut form = FormState {
                source: "urdf".into(),
                values_for: values_for.into(),
                shown_q_d: "0.5, 0.4".into(),
                ..FormState::initial()
            };
            assert!(form.clear_other_robots_values().is_none());
            assert_eq!(form.q_d, "0.5, 0.4");
        }
    }

    #[test]
    fn the_url_state_leaves_out_the_urdf_and_the_token() {
        let form = FormState {
            urdf: "<robot/>".into(),
            token: "secret".into(),
            ..FormState::initial()
        };
        let q = form.query_string();
        assert!(!q.contains("secret") && !q.contains("robot"), "{q}");
        let back: FormState = serde_urlencoded::from_str(&q).expect("reads back");
        assert_eq!(back.q_d, form.q_d);
    }
}
