//! `tune` on Kasac's case 1 (K_P = 500, K̄_P = 0): the fixed point alone, and with the
//! argmin cross-check; `check` of the published gains; and the nearest-certified QP.
//!
//! Run: `cargo bench --bench tune`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use gaintune::work::WorkLimit;
use gaintune::{commands, contract, execute};

fn request(cross_check: bool) -> String {
    format!(
        r#"{{"robot": {{"bounds": {{"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}}}},
            "controller": {{"kp": 500, "kp_bar": 0, "sigma_p": 0.5, "s_max": 0.5}},
            "q_d": [0.7853981633974483, 1.0471975511965976], "tau": 0.01,
            "optimizer": {{"cross_check": {cross_check}}}}}"#
    )
}

fn bench(c: &mut Criterion) {
    let problem = |cc: bool| {
        contract::parse_request(&request(cc))
            .and_then(|raw| contract::tune_problem(&raw))
            .expect("valid request")
    };
    let fixed_point_only = problem(false);
    let with_cross_check = problem(true);
    c.bench_function("tune/kasac_case1/fixed_point", |b| {
        b.iter(|| commands::tune(black_box(&fixed_point_only)))
    });
    c.bench_function("tune/kasac_case1/with_argmin_cross_check", |b| {
        b.iter(|| commands::tune(black_box(&with_cross_check)))
    });
    let text = request(false);
    c.bench_function("tune/kasac_case1/parse_validate_tune_serialise", |b| {
        b.iter(|| {
            let raw = contract::parse_request(black_box(&text)).expect("parses");
            let p = contract::tune_problem(&raw).expect("valid");
            serde_json::to_string(&commands::tune(&p)).expect("serialises")
        })
    });
    // What `POST /v1/tune` does per request, less the HTTP stack: the dispatcher's
    // parse (shape limits, repeated keys, input hash), validate, tune, serialise.
    let example = include_str!("../examples/kasac_case1.json");
    c.bench_function("execute/tune/kasac_case1_example", |b| {
        b.iter(|| {
            let parsed = execute::parse(execute::Kind::Tune, black_box(example)).expect("parses");
            let outcome = execute::run(&parsed, &WorkLimit::none()).expect("valid");
            outcome.to_json_bytes(&parsed.provenance)
        })
    });
    let value = serde_json::from_str::<serde_json::Value>(example).expect("json");
    c.bench_function("execute/input_sha256/kasac_case1_example", |b| {
        b.iter(|| execute::input_sha256(execute::Kind::Tune, black_box(&value)))
    });
    // Its parts, to see where a request's time goes.
    c.bench_function("execute/parts/parse_json", |b| {
        b.iter(|| contract::parse_json(black_box(example)).expect("parses"))
    });
    c.bench_function("execute/parts/raw_request_from_value", |b| {
        b.iter(|| contract::raw_request_from_value(black_box(&value)).expect("raw"))
    });
    let raw = contract::raw_request_from_value(&value).expect("raw");
    c.bench_function("execute/parts/validate", |b| {
        b.iter(|| {
            contract::tune_request_within(black_box(&raw), &WorkLimit::none()).expect("valid")
        })
    });
    let parsed = execute::parse(execute::Kind::Tune, example).expect("parses");
    let outcome = execute::run(&parsed, &WorkLimit::none()).expect("valid");
    c.bench_function("execute/parts/to_json_bytes", |b| {
        b.iter(|| black_box(&outcome).to_json_bytes(&parsed.provenance))
    });
    let failing = r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}},
        "controller": {"kp": 500, "kd": [5, 8], "ki": [2000, 1500]}}"#;
    let check = contract::parse_request(failing)
        .and_then(|raw| contract::check_problem(&raw))
        .expect("valid request");
    c.bench_function("check/failing_with_nearest_certified_qp", |b| {
        b.iter(|| commands::check(black_box(&check)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
