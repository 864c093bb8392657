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
