//! Shared helpers for the integration tests.
#![allow(dead_code)]

pub mod server;

use gaintune::commands;
use gaintune::contract::{self, TuneResponse};
use gaintune::report::StabilityReport;

/// Kasac Sec. 5: λ_M{M} = 1.33 kg m², k_c = 0.7 kg m², k_g = 75.46 N m/rad.
pub const KASAC_BOUNDS: &str =
    r#"{"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}}"#;

/// [`KASAC_BOUNDS`] with the gravity bound of the reference notes' 2R arm consistent
/// with Kasac's constants: sup|g₁| = (m₁l_c1 + m₂l₁ + m₂l_c2)g = 37.73 N m and
/// sup|g₂| = m₂l_c2 g = 5.55 N m (rounded up), which a torque limit's statics need
/// on bounds alone (issue #26).
pub const KASAC_BOUNDS_WITH_GRAVITY: &str = r#"{"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46, "gravity_max": [37.73, 5.55]}}"#;

/// q_d = (π/4, π/3): the paper does not print q_d; the reference notes show this one
/// reproduces all four published gains.
pub const KASAC_Q_D: [f64; 2] = [std::f64::consts::FRAC_PI_4, std::f64::consts::FRAC_PI_3];

pub fn tune_json(json: &str) -> TuneResponse {
    let raw = contract::parse_request(json).expect("request parses");
    let problem = contract::tune_problem(&raw).expect("request is valid");
    commands::tune(&problem)
}

pub fn check_json(json: &str) -> StabilityReport {
    let raw = contract::parse_request(json).expect("request parses");
    let problem = contract::check_problem(&raw).expect("request is valid");
    commands::check(&problem)
}

/// A tune request on Kasac's constants with the paper's printed m̄ and k₁
/// (`optimizer.formulas: "as_printed"`), which reproduce its table.
pub fn kasac_tune(kp: f64, kp_bar: f64, tau: f64) -> String {
    kasac_tune_with(kp, kp_bar, tau, "as_printed")
}

/// A tune request on Kasac's constants with `formulas` (`sufficient` or `as_printed`).
pub fn kasac_tune_with(kp: f64, kp_bar: f64, tau: f64, formulas: &str) -> String {
    format!(
        r#"{{"robot": {KASAC_BOUNDS}, "controller": {{"kp": {kp}, "kp_bar": {kp_bar}, "sigma_p": 0.5, "s_max": 0.5}},
            "q_d": [{}, {}], "tau": {tau}, "optimizer": {{"formulas": "{formulas}"}}}}"#,
        KASAC_Q_D[0], KASAC_Q_D[1]
    )
}

pub fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// A `tune` request of any law, through the dispatcher's typed path (the
/// gravity-compensated laws' response included).
pub fn tune_outcome(json: &str) -> contract::TuneOutcome {
    let raw = contract::parse_request(json).expect("request parses");
    let limit = gaintune::work::WorkLimit::none();
    let request = contract::tune_request_within(&raw, &limit).expect("request is valid");
    commands::tune_request_within(&request, &limit)
}

/// The text of `tests/fixtures/{name}`.
pub fn fixture_text(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/tests/fixtures/{name}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("fixture")
}

/// `examples/tune_ur5_pid.json` on bounds recorded by an earlier `bounds` run of the
/// UR5 (a short sound search, through the public contract): a request that names a
/// model but has no bounds to compute, so its work is the recorded bounds' checks,
/// the tuner's search and its simulations.
pub fn recorded_ur5_tune() -> String {
    use gaintune::execute::{Kind, execute};
    use serde_json::{Value, json};
    let urdf = fixture_text("ur5.urdf");
    let search = json!({"robot": {"urdf": urdf, "tip": "tool0",
        "bounds_options": {"max_boxes": 100, "time_limit": 5}}});
    let (outcome, provenance) = execute(
        Kind::Bounds,
        &search.to_string(),
        &gaintune::work::WorkLimit::none(),
    )
    .expect("the UR5's bounds");
    let doc = outcome.to_json(&provenance);
    let mut bounds = json!({"dof": 6, "model_hash": doc["detail"]["model_hash"]});
    for key in ["lambda_max", "lambda_min", "k_c", "k_g", "k_m"] {
        bounds[key] = doc[key].clone();
    }
    let text = std::fs::read_to_string(format!(
        "{}/examples/tune_ur5_pid.json",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("example");
    let mut tune: Value = serde_json::from_str(&text).expect("JSON");
    tune["robot"] = json!({"urdf": urdf, "tip": "tool0", "bounds": bounds});
    tune.to_string()
}

/// A `check` of Kasac's law on given bounds of 64 joints whose gains fail (34) (K_P
/// clears √n·k_g, so k₁ > 0): no model, but the nearest certified gains are a
/// 128-variable QP (tens of ms).
pub fn failing_check_of_64_joints() -> String {
    let kd: Vec<f64> = (0..64).map(|i| 5.0 + 0.1 * f64::from(i)).collect();
    let ki: Vec<f64> = (0..64).map(|i| 2000.0 - f64::from(i)).collect();
    serde_json::json!({
        "robot": {"bounds": {"dof": 64, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}},
        "controller": {"law": "saturated_pid", "kp": 2000, "kd": kd, "ki": ki},
        "q_d": 0.5,
        "required_margin": 0.1
    })
    .to_string()
}

/// A URDF of `bytes` bytes: the Pelican's, padded with a comment of two-byte
/// characters, which a JSON encoder that escapes non-ASCII (Python's default) and a
/// form's percent-encoding both write as three bytes per byte, the most any valid
/// URDF text takes.
pub fn padded_pelican_urdf(bytes: usize) -> String {
    let urdf = fixture_text("pelican.urdf");
    let end = urdf.rfind("</robot>").expect("a robot element");
    let (head, tail) = urdf.split_at(end);
    let room = bytes - head.len() - tail.len() - "<!---->".len();
    let pad = "é".repeat(room / 2) + &"x".repeat(room % 2);
    let padded = format!("{head}<!--{pad}-->{tail}");
    assert_eq!(padded.len(), bytes);
    padded
}

/// A request through the one dispatcher (`execute::run`, as the CLI, the service and
/// batch run it), answered as the JSON document users read (provenance included).
pub fn answer(kind: gaintune::execute::Kind, request: &serde_json::Value) -> serde_json::Value {
    let parsed = gaintune::execute::parse_value(kind, request).expect("valid request");
    let provenance = parsed.provenance.clone();
    gaintune::execute::run(&parsed, &gaintune::work::WorkLimit::none())
        .expect("runs")
        .to_json(&provenance)
}

/// A request the dispatcher refuses: each field's pointer and reason.
pub fn refused(
    kind: gaintune::execute::Kind,
    request: &serde_json::Value,
) -> Vec<(String, String)> {
    match gaintune::execute::parse_value(kind, request)
        .and_then(|p| gaintune::execute::run(&p, &gaintune::work::WorkLimit::none()))
    {
        Ok(_) => panic!("accepted: {request}"),
        Err(e) => e
            .errors
            .iter()
            .map(|f| (f.pointer.clone(), f.detail.clone()))
            .collect(),
    }
}
