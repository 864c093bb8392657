//! The HTTP service: the router driven without a socket (axum's testing pattern), and
//! end-to-end tests against a real server on 127.0.0.1 (ephemeral port): every route,
//! every error class (400, 422 with pointers, 413, 401, 503 under overload), equality
//! with the CLI, and graceful shutdown with a request in flight.

use std::time::Duration;

use axum::http::StatusCode;
use gaintune::service::{ServiceConfig, app, app_with};

mod common;
use common::server::{call, http, start};

fn example(name: &str) -> String {
    std::fs::read_to_string(format!("{}/examples/{name}", env!("CARGO_MANIFEST_DIR")))
        .expect("example file")
}

#[tokio::test]
async fn tune_over_http_returns_the_same_json_as_the_cli() {
    let path = format!("{}/examples/kasac_case1.json", env!("CARGO_MANIFEST_DIR"));
    let cli = std::process::Command::new(env!("CARGO_BIN_EXE_gaintune"))
        .args(["tune", &path])
        .output()
        .expect("cli runs");
    let cli_json: serde_json::Value = serde_json::from_slice(&cli.stdout).expect("cli JSON");
    let (status, headers, v) = call(app(), "POST", "/v1/tune", &example("kasac_case1.json")).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(headers["content-type"], "application/json");
    assert!(headers.contains_key("x-request-id"));
    assert_eq!(v, cli_json);
}

#[tokio::test]
async fn every_route_answers_on_a_real_socket() {
    let server = start(ServiceConfig::default()).await;
    let a = server.addr;
    for (method, path, file, want) in [
        (
            "POST",
            "/v1/tune",
            Some("kasac_case1.json"),
            "\"certified\":true",
        ),
        (
            "POST",
            "/v1/check",
            Some("check_failing.json"),
            "\"nearest_certified\"",
        ),
        (
            "POST",
            "/v1/simulate",
            Some("simulate_kasac_2r.json"),
            "\"status\":\"settled\"",
        ),
        (
            "POST",
            "/v1/bounds",
            Some("bounds_pelican.json"),
            "\"method\":\"sound\"",
        ),
        ("GET", "/v1/presets", None, "\"stanford_arm_3\""),
        ("GET", "/healthz", None, "\"ok\""),
        ("GET", "/openapi.json", None, "\"3.1.0\""),
        ("GET", "/docs/", None, "swagger"),
    ] {
        let body = file.map(example).unwrap_or_default();
        let (status, _, text) = http(a, method, path, "", &body).await;
        assert_eq!(status, 200, "{path}: {text}");
        assert!(text.contains(want), "{path} lacks {want}");
    }
    // The docs page works offline: its scripts and styles are served here, not from a CDN.
    let (_, _, page) = http(a, "GET", "/docs/", "", "").await;
    assert!(
        !page.contains("src=\"http") && !page.contains("href=\"http"),
        "external asset in {page}"
    );
    for asset in [
        "/docs/swagger-ui-bundle.js",
        "/docs/swagger-ui.css",
        "/docs/swagger-initializer.js",
    ] {
        let (status, _, _) = http(a, "GET", asset, "", "").await;
        assert_eq!(status, 200, "{asset}");
    }
    let (status, head, text) = http(a, "GET", "/metrics", "", "").await;
    assert_eq!(status, 200);
    assert!(head.contains("text/plain"));
    assert!(
        text.contains("gaintune_requests_total{route=\"/v1/tune\",status=\"200\"} 1"),
        "{text}"
    );
    assert!(text.contains("gaintune_request_duration_seconds_count{route=\"/v1/bounds\"} 1"));
    assert!(text.contains("gaintune_work_queue_depth 0"));
    server.stop().await;
}

#[tokio::test]
async fn every_error_class_is_problem_json() {
    let server = start(ServiceConfig::default()).await;
    let a = server.addr;
    let (status, head, body) = http(a, "POST", "/v1/tune", "", "{not json").await;
    assert_eq!(status, 400);
    assert!(head.contains("application/problem+json"));
    let v: serde_json::Value = serde_json::from_str(&body).expect("problem JSON");
    assert_eq!(v["status"], 400);

    let bad = r#"{"robot": {"bounds": {"dof": 2, "lambda_max": -1, "k_c": 0.7, "k_g": 75.46}}, "controller": {"kp": 500, "kd": 3}, "q_d": [0.7, 1.0]}"#;
    let (status, _, body) = http(a, "POST", "/v1/tune", "", bad).await;
    assert_eq!(status, 422);
    let v: serde_json::Value = serde_json::from_str(&body).expect("problem JSON");
    let pointers: Vec<&str> = v["errors"]
        .as_array()
        .expect("errors")
        .iter()
        .filter_map(|e| e["pointer"].as_str())
        .collect();
    assert!(
        pointers.contains(&"/robot/bounds/lambda_max") && pointers.contains(&"/controller/kd"),
        "{pointers:?}"
    );

    let deep = format!("{}1{}", "[".repeat(40), "]".repeat(40));
    let (status, _, _) = http(a, "POST", "/v1/check", "", &deep).await;
    assert_eq!(status, 422, "nesting deeper than the limit");

    let huge = format!(
        "{{\"pad\": \"{}\"}}",
        "x".repeat(gaintune::service::MAX_BODY_BYTES + 10)
    );
    let (status, head, _) = http(a, "POST", "/v1/check", "", &huge).await;
    assert_eq!(status, 413);
    assert!(head.contains("application/problem+json"));

    let (status, _, _) = http(a, "GET", "/v1/nothing", "", "").await;
    assert_eq!(status, 404);
    server.stop().await;
}

#[tokio::test]
async fn a_token_guards_every_computing_route() {
    let server = start(ServiceConfig {
        token: Some("s3cret".into()),
        ..ServiceConfig::default()
    })
    .await;
    let a = server.addr;
    let (status, head, _) = http(a, "GET", "/v1/presets", "", "").await;
    assert_eq!(status, 401);
    assert!(
        head.to_ascii_lowercase()
            .contains("www-authenticate: bearer")
    );
    let (status, _, _) = http(
        a,
        "GET",
        "/v1/presets",
        "Authorization: Bearer wrong\r\n",
        "",
    )
    .await;
    assert_eq!(status, 401);
    let (status, _, _) = http(
        a,
        "GET",
        "/v1/presets",
        "Authorization: Bearer s3cret\r\n",
        "",
    )
    .await;
    assert_eq!(status, 200);
    let (status, _, _) = http(a, "GET", "/healthz", "", "").await;
    assert_eq!(status, 200);
    let (status, _, _) = http(a, "GET", "/metrics", "", "").await;
    assert_eq!(status, 401);
    // What describes the API and computes nothing stays open, so /docs works in a
    // browser before the token is entered in its Authorize dialog.
    for path in ["/readyz", "/openapi.json", "/docs/", "/docs/openapi.json"] {
        let (status, _, _) = http(a, "GET", path, "", "").await;
        assert_eq!(status, 200, "{path}");
    }
    // A wrong token of any length, or the right one with a suffix, is refused.
    for wrong in [
        "s",
        "s3cre",
        "s3cret!",
        "s3cretttttttttttttttttttttt",
        "S3CRET",
    ] {
        let (status, _, _) = http(
            a,
            "GET",
            "/v1/presets",
            &format!("Authorization: Bearer {wrong}\r\n"),
            "",
        )
        .await;
        assert_eq!(status, 401, "{wrong}");
    }
    server.stop().await;
}

#[tokio::test]
async fn the_served_document_shows_locks_only_when_auth_is_on() {
    let doc = |router| async move {
        let (status, _, v) = call(router, "GET", "/openapi.json", "").await;
        assert_eq!(status, StatusCode::OK);
        v
    };
    let open = doc(app()).await;
    assert!(open["paths"]["/v1/tune"]["post"].get("security").is_none());
    assert!(
        open["components"]
            .get("securitySchemes")
            .is_none_or(|s| s.as_object().is_none_or(|m| m.is_empty())),
        "{}",
        open["components"]
    );
    let locked = doc(app_with(ServiceConfig {
        token: Some("t".into()),
        ..ServiceConfig::default()
    }))
    .await;
    assert_eq!(
        locked["paths"]["/v1/tune"]["post"]["security"],
        serde_json::json!([{"bearer": []}])
    );
    assert!(locked["paths"]["/healthz"]["get"].get("security").is_none());
    assert_eq!(
        locked["components"]["securitySchemes"]["bearer"]["scheme"],
        "bearer"
    );
}

/// A request that computes for about a second: sound bounds of a 3-joint arm under a
/// 1 s budget (the budget ends it; the bound stays sound).
fn slow_bounds() -> String {
    r#"{"robot": {"preset": "stanford_arm_3", "bounds_options": {"time_limit": 1.0, "tolerance": 0.0001}}}"#.to_string()
}

#[tokio::test]
async fn past_the_queue_bound_the_answer_is_503_with_retry_after() {
    let server = start(ServiceConfig {
        max_concurrent: 1,
        max_queue: 0,
        ..ServiceConfig::default()
    })
    .await;
    let a = server.addr;
    let slow = tokio::spawn(async move { http(a, "POST", "/v1/bounds", "", &slow_bounds()).await });
    tokio::time::sleep(Duration::from_millis(200)).await;
    // Work that needs the pool (a model robot) is refused while the slot is taken...
    let (status, head, _) = http(
        a,
        "POST",
        "/v1/tune",
        "",
        &example("tune_kasac_2r_preset.json"),
    )
    .await;
    assert_eq!(status, 503);
    assert!(
        head.to_ascii_lowercase().contains("retry-after: 1"),
        "{head}"
    );
    let (status, _, _) = slow.await.expect("joined");
    assert_eq!(status, 200, "the running request still completes");
    // ...and so is work on given bounds (issue #26: a 64-joint check's QP is tens of
    // ms, so nothing that computes bypasses the slots), while liveness answers. (A
    // search of other settings, so that the bounds cache does not answer it.)
    let other = slow_bounds().replace("0.0001", "0.0002");
    let slow = tokio::spawn(async move { http(a, "POST", "/v1/bounds", "", &other).await });
    tokio::time::sleep(Duration::from_millis(200)).await;
    let (status, _, _) = http(a, "POST", "/v1/tune", "", &example("kasac_case1.json")).await;
    assert_eq!(status, 503);
    let (status, _, _) = http(a, "GET", "/healthz", "", "").await;
    assert_eq!(status, 200);
    let (status, _, _) = slow.await.expect("joined");
    assert_eq!(status, 200);
    let (status, _, _) = http(a, "POST", "/v1/tune", "", &example("kasac_case1.json")).await;
    assert_eq!(status, 200, "the slot is free again");
    server.stop().await;
}

/// Issue #30: a repeat of the same bytes is answered from the cache on the async
/// worker, without a work slot: while the only slot computes and the queue admits
/// nothing, it still gets its first answer's bytes (a request it has not seen gets
/// 503, as above).
#[tokio::test]
async fn a_repeat_of_the_same_bytes_is_answered_while_every_slot_is_busy() {
    let server = start(ServiceConfig {
        max_concurrent: 1,
        max_queue: 0,
        ..ServiceConfig::default()
    })
    .await;
    let a = server.addr;
    let tune = example("kasac_case1.json");
    let (status, head, first) = http(a, "POST", "/v1/tune", "", &tune).await;
    assert_eq!(status, 200, "{first}");
    assert!(
        head.to_ascii_lowercase()
            .contains("x-gaintune-answer-cache: miss"),
        "{head}"
    );
    let slow = tokio::spawn(async move { http(a, "POST", "/v1/bounds", "", &slow_bounds()).await });
    tokio::time::sleep(Duration::from_millis(200)).await;
    let (status, head, again) = http(a, "POST", "/v1/tune", "", &tune).await;
    assert_eq!(status, 200, "answered while the slot is taken: {again}");
    assert!(
        head.to_ascii_lowercase()
            .contains("x-gaintune-answer-cache: hit"),
        "{head}"
    );
    assert_eq!(first, again, "the same bytes");
    // The same request with other whitespace needs its parse (its input_sha256), so
    // it waits for a slot like any work: refused while none is free.
    let spaced = tune.replacen('{', "{ ", 1);
    let (status, _, _) = http(a, "POST", "/v1/tune", "", &spaced).await;
    assert_eq!(status, 503);
    let (status, _, _) = slow.await.expect("joined");
    assert_eq!(status, 200);
    server.stop().await;
}

#[tokio::test]
async fn shutdown_completes_requests_in_flight() {
    let server = start(ServiceConfig::default()).await;
    let a = server.addr;
    let slow = tokio::spawn(async move { http(a, "POST", "/v1/bounds", "", &slow_bounds()).await });
    tokio::time::sleep(Duration::from_millis(200)).await;
    let stopping = tokio::spawn(server.stop());
    let (status, _, body) = slow.await.expect("joined");
    assert_eq!(status, 200, "{body}");
    assert!(body.contains("budget_exhausted") || body.contains("tolerance_reached"));
    stopping.await.expect("server stopped cleanly");
}

#[tokio::test]
async fn the_work_budget_is_capped_by_the_server() {
    // The request asks for 30 s of bounds; the server allows 0.3 s.
    let router = app_with(ServiceConfig {
        work_time_limit: 0.3,
        ..ServiceConfig::default()
    });
    let body = r#"{"robot": {"preset": "arimoto_3dof", "params": {"m2": 10, "m3": 5, "l2": 0.5, "l3": 0.5, "s2": 0.25, "s3": 0.25, "I1z": 0.5, "I2x": 0.21, "I2y": 0.21, "I2z": 0.02, "I3x": 0.1, "I3y": 0.1, "I3z": 0.01}, "bounds_options": {"time_limit": 30, "tolerance": 0.0001, "max_boxes": 10000000}}}"#;
    let (status, _, v) = call(router, "POST", "/v1/bounds", body).await;
    assert_eq!(status, StatusCode::OK, "{v}");
    // The reported budget use, not a timing of the test: the search stopped at the cap.
    assert!(v["detail"]["elapsed_s"].as_f64().expect("elapsed") < 1.0);
    assert_eq!(v["detail"]["k_c"]["status"], "budget_exhausted");
    // The response says what cut it.
    let notes = v["detail"]["notes"].to_string();
    assert!(notes.contains("work-time limit (0.3 s"), "{notes}");
}

#[tokio::test]
async fn past_its_deadline_a_request_gets_503_problem_json() {
    let router = app_with(ServiceConfig {
        request_timeout: Duration::from_millis(50),
        ..ServiceConfig::default()
    });
    let (status, headers, v) = call(router, "POST", "/v1/bounds", &slow_bounds()).await;
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE);
    assert_eq!(headers["content-type"], "application/problem+json");
    assert_eq!(headers["retry-after"], "1");
    assert_eq!(v["status"], 503);
}

/// Issue #11, reuse: a repeated model is answered from the service's bounds cache,
/// with the same numbers and `from_cache` set; a cache of 0 entries never answers.
/// (The answer cache is off here: with it, the same request again gets its first
/// answer's bytes; `the_same_request_again_is_answered_from_the_answer_cache`.)
#[tokio::test]
async fn a_repeated_model_is_answered_from_the_bounds_cache() {
    let router = app_with(ServiceConfig {
        answer_cache_entries: 0,
        ..ServiceConfig::default()
    });
    let body = r#"{"robot": {"preset": "pelican"}}"#;
    let (status, _, first) = call(router.clone(), "POST", "/v1/bounds", body).await;
    assert_eq!(status, StatusCode::OK, "{first}");
    assert_eq!(first["detail"]["from_cache"], false);
    let hash = first["detail"]["model_hash"]
        .as_str()
        .expect("hash")
        .to_string();
    assert_eq!(hash.len(), 64);
    let (_, _, second) = call(router.clone(), "POST", "/v1/bounds", body).await;
    assert_eq!(second["detail"]["from_cache"], true);
    for key in ["lambda_max", "lambda_min", "k_c", "k_g", "k_m"] {
        assert_eq!(first[key], second[key], "{key}");
    }
    assert_eq!(second["detail"]["model_hash"], hash.as_str());
    // A check on the same model and settings reuses them too.
    let check = r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pd_gravity_compensation", "kp": 60, "kd": 6}, "q_d": [0.1, 0.1]}"#;
    let (status, _, v) = call(router.clone(), "POST", "/v1/check", check).await;
    assert_eq!(status, StatusCode::OK, "{v}");
    assert_eq!(v["bounds"]["detail"]["from_cache"], true);
    // Other settings are another entry.
    let tighter = r#"{"robot": {"preset": "pelican", "bounds_options": {"tolerance": 0.02}}}"#;
    let (_, _, v) = call(router.clone(), "POST", "/v1/bounds", tighter).await;
    assert_eq!(v["detail"]["from_cache"], false);
    assert_eq!(
        v["detail"]["model_hash"],
        hash.as_str(),
        "same model, same hash"
    );
    let metrics = axum::body::to_bytes(
        tower::ServiceExt::oneshot(
            router.clone(),
            axum::http::Request::get("/metrics")
                .body(axum::body::Body::empty())
                .expect("request"),
        )
        .await
        .expect("response")
        .into_body(),
        1 << 20,
    )
    .await
    .expect("body");
    let metrics = String::from_utf8_lossy(&metrics);
    assert!(
        metrics.contains("gaintune_bounds_cache_hits_total 2"),
        "{metrics}"
    );
    assert!(
        metrics.contains("gaintune_bounds_cache_entries 2"),
        "{metrics}"
    );
    let off = app_with(ServiceConfig {
        bounds_cache_entries: 0,
        ..ServiceConfig::default()
    });
    call(off.clone(), "POST", "/v1/bounds", body).await;
    let (_, _, again) = call(off, "POST", "/v1/bounds", body).await;
    assert_eq!(again["detail"]["from_cache"], false);
}

/// Regression (issue #28): a search the work limit cut short was never cached, so
/// through the service the Panda's bounds were recomputed (25 s) on every repeat,
/// each time ending somewhere else. What was proved is kept: the repeat answers at
/// once with the same bounds, and both answers say at their top level that a clock
/// ended the search.
#[tokio::test]
async fn a_bounds_search_cut_by_the_work_limit_is_cached_and_says_so() {
    let router = app_with(ServiceConfig {
        work_time_limit: 0.3,
        ..ServiceConfig::default()
    });
    let urdf = gaintune_fixture("ur5.urdf");
    let body = serde_json::json!({"robot": {"urdf": urdf, "tip": "tool0"}}).to_string();
    let (status, _, first) = call(router.clone(), "POST", "/v1/bounds", &body).await;
    assert_eq!(status, StatusCode::OK, "{first}");
    let clock = first["clock_cut"].as_str().expect("a clock_cut sentence");
    assert!(clock.starts_with("not reproducible"), "{clock}");
    assert!(clock.contains("work-time limit"), "{clock}");
    assert_eq!(first["detail"]["from_cache"], false);
    let (_, _, second) = call(router, "POST", "/v1/bounds", &body).await;
    assert_eq!(second["detail"]["from_cache"], true, "{second}");
    for key in ["lambda_max", "lambda_min", "k_c", "k_g", "k_m"] {
        assert_eq!(first[key], second[key], "{key}");
    }
    assert_eq!(second["clock_cut"], first["clock_cut"]);
}

fn gaintune_fixture(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/tests/fixtures/{name}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("fixture")
}

/// Every answer carries its provenance (issue #13): the SHA-256 of the canonical
/// request and gaintune's version. The golden hash is Python's
/// `hashlib.sha256(json.dumps(request | {"kind": "tune"}, sort_keys=True,
/// separators=(",", ":")))` of examples/kasac_case1.json: an independent canonical
/// form. Key order and whitespace do not change it; a number does; so does the kind.
#[tokio::test]
async fn every_answer_carries_the_hash_of_its_canonical_request() {
    const GOLDEN: &str = "0b391065f384764166dc455bd75f1c1644ecef5933969aaa78fe4c94d72da314";
    let text = example("kasac_case1.json");
    let (status, _, v) = call(app(), "POST", "/v1/tune", &text).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(v["input_sha256"], GOLDEN);
    assert_eq!(v["gaintune_version"], env!("CARGO_PKG_VERSION"));
    // The same request, keys reordered and pretty-printed.
    let value: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let reordered = format!(
        "{{\n \"tau\": 0.01, \"optimizer\": {}, \"q_d\": {},\n \"controller\": {}, \"robot\": {} }}",
        value["optimizer"], value["q_d"], value["controller"], value["robot"]
    );
    let (_, _, again) = call(app(), "POST", "/v1/tune", &reordered).await;
    assert_eq!(again["input_sha256"], GOLDEN);
    let changed = text.replace("75.46", "75.47");
    let (_, _, other) = call(app(), "POST", "/v1/tune", &changed).await;
    assert_ne!(other["input_sha256"], GOLDEN);
    let as_check = gaintune::execute::input_sha256(gaintune::execute::Kind::Check, &value);
    assert_ne!(as_check, GOLDEN);
    // Every command's answer has them, from the CLI too.
    for (route, file) in [
        ("/v1/check", "check_failing.json"),
        ("/v1/simulate", "simulate_kasac_2r.json"),
        ("/v1/bounds", "bounds_pelican.json"),
    ] {
        let (_, _, v) = call(app(), "POST", route, &example(file)).await;
        assert_eq!(
            v["input_sha256"].as_str().map(str::len),
            Some(64),
            "{route}"
        );
    }
}

/// POST /v1/batch (issue #13): an array of requests with `kind`, answered as NDJSON,
/// one line per job in the body's order (the entries of `gaintune batch`'s report,
/// `file` the job's pointer), then the totals; a bad job is a failed line, not a
/// failed batch. Not an array, or too many jobs: 422. Regression (issue #13): a
/// watcher task held a sender of the stream's channel, so the response never ended
/// and this test hung.
#[tokio::test]
async fn batch_streams_one_line_per_job_then_the_totals() {
    use tower::ServiceExt;
    let with_kind = |kind: &str, file: &str| {
        let mut v: serde_json::Value = serde_json::from_str(&example(file)).expect("JSON");
        v["kind"] = serde_json::Value::String(kind.into());
        v
    };
    let body = serde_json::json!([
        with_kind("tune", "kasac_case1.json"),
        {"kind": "check", "robot": {"bounds": {"dof": 2, "lambda_max": -1, "k_c": 0.7, "k_g": 75.46}}},
        with_kind("check", "check_failing.json"),
        with_kind("bounds", "bounds_pelican.json"),
    ])
    .to_string();
    let request = axum::http::Request::builder()
        .method("POST")
        .uri("/v1/batch")
        .header("content-type", "application/json")
        .body(axum::body::Body::from(body))
        .expect("request");
    let response = app().oneshot(request).await.expect("answers");
    assert_eq!(response.status(), StatusCode::OK);
    assert_eq!(response.headers()["content-type"], "application/x-ndjson");
    let bytes = axum::body::to_bytes(response.into_body(), usize::MAX)
        .await
        .expect("body");
    let lines: Vec<serde_json::Value> = String::from_utf8(bytes.to_vec())
        .expect("utf-8")
        .lines()
        .map(|l| serde_json::from_str(l).expect("each line is JSON"))
        .collect();
    assert_eq!(lines.len(), 5);
    let status: Vec<&str> = lines[..4]
        .iter()
        .map(|l| l["status"].as_str().expect("status"))
        .collect();
    assert_eq!(
        status,
        ["certified", "invalid", "not_certified", "computed"]
    );
    assert_eq!(lines[1]["file"], "/1");
    assert_eq!(lines[1]["errors"][0]["pointer"], "/robot/bounds/lambda_max");
    assert_eq!(
        lines[0]["input_sha256"],
        "0b391065f384764166dc455bd75f1c1644ecef5933969aaa78fe4c94d72da314"
    );
    assert_eq!(lines[4]["totals"]["jobs"], 4);
    assert_eq!(lines[4]["totals"]["passed"], 2);
    // Not an array; too many jobs.
    let (status, _, v) = call(app(), "POST", "/v1/batch", &example("kasac_case1.json")).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(v["errors"][0]["pointer"], "");
    let (status, _, v) = call(app(), "POST", "/v1/batch", "[{}, 3]").await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(v["errors"][0]["pointer"], "/1");
    let many = format!("[{}]", vec!["{}"; 300].join(","));
    let (status, _, _) = call(app(), "POST", "/v1/batch", &many).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
}

/// The service's bytes (provenance spliced into the serialised response) are the
/// CLI's document (provenance added to the tree), for every kind of outcome.
#[test]
fn the_spliced_response_is_the_same_document_as_the_tree() {
    use gaintune::execute::{Kind, execute};
    use gaintune::work::WorkLimit;
    for (kind, file) in [
        (Kind::Tune, "kasac_case1.json"),
        (Kind::Check, "check_failing.json"),
        (Kind::Simulate, "simulate_kasac_2r.json"),
        (Kind::Bounds, "bounds_pelican.json"),
    ] {
        let (outcome, provenance) =
            execute(kind, &example(file), &WorkLimit::none()).expect("valid");
        let spliced: serde_json::Value =
            serde_json::from_slice(&outcome.to_json_bytes(&provenance)).expect("JSON");
        assert_eq!(spliced, outcome.to_json(&provenance), "{file}");
    }
}

/// POST /v1/export (issue #13): the CLI's `export` over HTTP, the same text; a
/// missing format or a response it cannot export is 422 with the pointer.
#[tokio::test]
async fn export_over_http_writes_what_the_cli_writes() {
    use tower::ServiceExt;
    let (_, _, tuned) = call(
        app(),
        "POST",
        "/v1/tune",
        &example("tune_pelican_gravity_pid.json"),
    )
    .await;
    assert_eq!(tuned["certified"], true);
    for (format, content_type) in [
        ("ros2-control", "application/yaml"),
        ("mujoco", "application/xml"),
    ] {
        let request = axum::http::Request::builder()
            .method("POST")
            .uri(format!("/v1/export?format={format}"))
            .header("content-type", "application/json")
            .body(axum::body::Body::from(tuned.to_string()))
            .expect("request");
        let response = app().oneshot(request).await.expect("answers");
        assert_eq!(response.status(), StatusCode::OK, "{format}");
        assert_eq!(response.headers()["content-type"], content_type);
        let body = axum::body::to_bytes(response.into_body(), usize::MAX)
            .await
            .expect("body");
        let format = match format {
            "mujoco" => gaintune::export::Format::Mujoco,
            _ => gaintune::export::Format::Ros2Control,
        };
        assert_eq!(
            String::from_utf8(body.to_vec()).expect("utf-8"),
            gaintune::export::export(&tuned, format).expect("exports")
        );
    }
    let (status, _, v) = call(app(), "POST", "/v1/export", &tuned.to_string()).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(v["errors"][0]["pointer"], "");
    let (_, _, kasac) = call(app(), "POST", "/v1/tune", &example("kasac_case1.json")).await;
    let (status, _, v) = call(
        app(),
        "POST",
        "/v1/export?format=mujoco",
        &kasac.to_string(),
    )
    .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(v["errors"][0]["pointer"], "/law");
}

/// The task-space PID over HTTP: the same document as the CLI's, and a tune past the
/// request's deadline is a 503, not a hang (its simulations stop at the deadline).
#[tokio::test]
async fn the_task_space_pid_answers_over_http_and_stops_at_its_deadline() {
    let path = format!(
        "{}/examples/simulate_task_space_pelican.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let cli = std::process::Command::new(env!("CARGO_BIN_EXE_gaintune"))
        .args(["simulate", &path])
        .output()
        .expect("cli runs");
    let mut cli_json: serde_json::Value = serde_json::from_slice(&cli.stdout).expect("cli JSON");
    let (status, _, mut v) = call(
        app(),
        "POST",
        "/v1/simulate",
        &example("simulate_task_space_pelican.json"),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{v}");
    assert_eq!(v["law"], "task_space_pid");
    // The bounds' wall time differs run to run.
    for doc in [&mut v, &mut cli_json] {
        doc["bounds"]["detail"]["elapsed_s"] = serde_json::Value::Null;
    }
    assert_eq!(v, cli_json);
    let urdf = serde_json::to_string(
        &std::fs::read_to_string(format!(
            "{}/tests/fixtures/ur5.urdf",
            env!("CARGO_MANIFEST_DIR")
        ))
        .expect("fixture"),
    )
    .expect("string");
    let tune = example("tune_task_space_ur5.json").replace(
        r#""robot": {"bounds_method": "sampled"}"#,
        &format!(r#""robot": {{"bounds_method": "sampled", "urdf": {urdf}}}"#),
    );
    let router = app_with(ServiceConfig {
        request_timeout: Duration::from_millis(50),
        ..ServiceConfig::default()
    });
    let started = std::time::Instant::now();
    let (status, _, v) = call(router, "POST", "/v1/tune", &tune).await;
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE, "{v}");
    assert!(started.elapsed() < Duration::from_secs(5));
}

// ------------------------------------------------------------------ issue #26

/// Issue #26 (DNS rebinding): a token-less server on loopback answered any `Host`, so
/// a page on an attacker's name that resolves to 127.0.0.1 could use it. A Host
/// outside the allow-list (by default IP literals and `localhost`, any port) is 421
/// problem+json; a request without a Host (HTTP/1.0, the router in tests) names no
/// other site and is served.
#[tokio::test]
async fn a_host_outside_the_allow_list_is_misdirected() {
    let server = start(ServiceConfig::default()).await;
    let a = server.addr;
    let port = a.port();
    for host in [
        "evil.example".to_string(),
        format!("evil.example:{port}"),
        format!("127.0.0.1.evil.example:{port}"),
        "localhost.evil.example".to_string(),
    ] {
        let (status, head, body) = common::server::raw_http(
            a,
            &format!("GET /healthz HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"),
        )
        .await;
        assert_eq!(status, 421, "{host}: {head}");
        assert!(head.contains("application/problem+json"), "{head}");
        assert!(body.contains("--allow-host"), "the fix is named: {body}");
    }
    for host in [
        a.to_string(),
        "127.0.0.1".to_string(),
        format!("localhost:{port}"),
        "LOCALHOST".to_string(),
        format!("[::1]:{port}"),
    ] {
        let (status, head, _) = common::server::raw_http(
            a,
            &format!("GET /healthz HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"),
        )
        .await;
        assert_eq!(status, 200, "{host}: {head}");
    }
    // The form's POST too (a rebinding page would post it).
    let (status, _, _) = common::server::raw_http(
        a,
        "POST / HTTP/1.1\r\nHost: evil.example\r\nContent-Type: application/x-www-form-urlencoded\r\nContent-Length: 9\r\nConnection: close\r\n\r\nmode=tune",
    )
    .await;
    assert_eq!(status, 421);
    let (status, _, _) = call(app(), "GET", "/healthz", "").await;
    assert_eq!(status, StatusCode::OK, "no Host: served");
    server.stop().await;
}

/// Issue #26: `serve --allow-host NAME` (repeatable) extends the allow-list, and
/// `--allow-host '*'` allows any Host.
#[test]
fn allow_host_extends_the_allow_list() {
    use std::io::BufRead;
    /// Killed when dropped, so that a failing assertion leaves no server behind.
    struct Spawned(std::process::Child);
    impl Drop for Spawned {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let serve = |args: &[&str]| {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_gaintune"))
            .args(["serve", "--addr", "127.0.0.1:0"])
            .args(args)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("spawn");
        let stderr = child.stderr.take().expect("stderr");
        let child = Spawned(child);
        let (tx, rx) = std::sync::mpsc::channel();
        // Read the log to its end, so that the server never writes into a closed pipe.
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stderr)
                .lines()
                .map_while(Result::ok)
            {
                if let Some(addr) = line
                    .split("listening on http://")
                    .nth(1)
                    .and_then(|r| r.split_whitespace().next())
                {
                    let _ = tx.send(addr.to_string());
                }
            }
        });
        let addr = rx
            .recv_timeout(Duration::from_secs(20))
            .expect("the server logs its address");
        (
            child,
            addr.parse::<std::net::SocketAddr>().expect("address"),
        )
    };
    let runtime = tokio::runtime::Runtime::new().expect("runtime");
    let status = |addr, host: &str| {
        runtime
            .block_on(common::server::raw_http(
                addr,
                &format!("GET /healthz HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"),
            ))
            .0
    };
    let (child, a) = serve(&[
        "--allow-host",
        "gaintune.test",
        "--allow-host",
        "other.test:9",
    ]);
    assert_eq!(status(a, "gaintune.test"), 200);
    assert_eq!(status(a, &format!("GaintunE.test:{}", a.port())), 200);
    assert_eq!(status(a, "other.test:9"), 200);
    assert_eq!(
        status(a, "other.test:10"),
        421,
        "a name with a port allows that port"
    );
    assert_eq!(status(a, "evil.example"), 421);
    drop(child);
    let (_child, a) = serve(&["--allow-host", "*"]);
    assert_eq!(status(a, "evil.example"), 200);
}

/// Issue #26: `Authorization: bearer …` (lower case) was refused; the scheme is
/// case-insensitive (RFC 7235), on the API and on the form.
#[tokio::test]
async fn a_bearer_scheme_in_any_case_is_accepted() {
    let server = start(ServiceConfig {
        token: Some("s3cret".into()),
        ..ServiceConfig::default()
    })
    .await;
    let a = server.addr;
    for header in [
        "Authorization: bearer s3cret\r\n",
        "Authorization: BEARER s3cret\r\n",
        "Authorization: Bearer   s3cret\r\n",
    ] {
        let (status, _, _) = http(a, "GET", "/v1/presets", header, "").await;
        assert_eq!(status, 200, "{header}");
    }
    for header in [
        "Authorization: bearers3cret\r\n",
        "Authorization: Basic s3cret\r\n",
        "Authorization: bearer\r\n",
    ] {
        let (status, _, _) = http(a, "GET", "/v1/presets", header, "").await;
        assert_eq!(status, 401, "{header}");
    }
    server.stop().await;
}

/// The JSON string of `text` with every non-ASCII character written as `\uXXXX`
/// (what Python's `json.dumps` does by default).
fn ascii_json_string(text: &str) -> String {
    let mut out = String::from("\"");
    for c in text.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if c.is_ascii() && !c.is_ascii_control() => out.push(c),
            c => {
                let mut units = [0u16; 2];
                for u in c.encode_utf16(&mut units) {
                    out.push_str(&format!("\\u{u:04x}"));
                }
            }
        }
    }
    out.push('"');
    out
}

/// Issue #26: the contract allowed 4 MiB URDFs but the body limit was 2 MiB, so the
/// largest URDF could not be sent. The body limit now holds the largest URDF however
/// it is escaped, and one byte more of URDF is refused by the URDF's own limit (422
/// at `/robot/urdf`, naming it), one byte more of body by the body limit (413, naming
/// it).
#[tokio::test]
async fn the_largest_urdf_fits_a_body_and_one_byte_more_is_refused() {
    use gaintune::model::urdf::MAX_URDF_BYTES;
    use gaintune::service::MAX_BODY_BYTES;
    let body = |urdf: &str| {
        format!(
            r#"{{"robot": {{"urdf": {}, "bounds_method": "sampled", "bounds_options": {{"samples": 50}}}}}}"#,
            ascii_json_string(urdf)
        )
    };
    let largest = body(&common::padded_pelican_urdf(MAX_URDF_BYTES));
    assert!(largest.len() <= MAX_BODY_BYTES, "{}", largest.len());
    let (status, _, v) = call(app(), "POST", "/v1/bounds", &largest).await;
    assert_eq!(status, StatusCode::OK, "{v}");
    let over = body(&common::padded_pelican_urdf(MAX_URDF_BYTES + 1));
    let (status, _, v) = call(app(), "POST", "/v1/bounds", &over).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{v}");
    assert_eq!(v["errors"][0]["pointer"], "/robot/urdf", "{v}");
    assert!(
        v["errors"][0]["detail"]
            .as_str()
            .is_some_and(|d| d.contains(&MAX_URDF_BYTES.to_string())),
        "{v}"
    );
    // The body limit's edge: a body of exactly the limit is read (and judged: here
    // not a request), one byte more is 413 naming the limit.
    let pad = |n: usize| format!("{{\"pad\": \"{}\"}}", "x".repeat(n - 11));
    assert_eq!(pad(MAX_BODY_BYTES).len(), MAX_BODY_BYTES);
    let (status, _, v) = call(app(), "POST", "/v1/check", &pad(MAX_BODY_BYTES)).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{v}");
    let (status, headers, v) = call(app(), "POST", "/v1/check", &pad(MAX_BODY_BYTES + 1)).await;
    assert_eq!(status, StatusCode::PAYLOAD_TOO_LARGE, "{v}");
    assert_eq!(headers["content-type"], "application/problem+json");
    assert!(
        v["detail"]
            .as_str()
            .is_some_and(|d| d.contains(&MAX_BODY_BYTES.to_string())),
        "{v}"
    );
}

/// POSTs `body` to `route` without a socket: the `x-gaintune-answer-cache` header
/// (None when absent) and the body's bytes.
async fn post_cached(
    router: axum::Router,
    route: &'static str,
    body: &'static str,
) -> (Option<String>, axum::body::Bytes) {
    let response = tower::ServiceExt::oneshot(
        router,
        axum::http::Request::post(route)
            .header("content-type", "application/json")
            .body(axum::body::Body::from(body))
            .expect("request"),
    )
    .await
    .expect("response");
    let cache = response
        .headers()
        .get("x-gaintune-answer-cache")
        .and_then(|v| v.to_str().ok())
        .map(str::to_string);
    let bytes = axum::body::to_bytes(response.into_body(), 1 << 24)
        .await
        .expect("body");
    (cache, bytes)
}

/// Issue #28 (repeats): the same request again is answered from the answer cache,
/// byte for byte the first answer, marked by its header; a request whose work a
/// clock stopped (here a bounds search cut by its `time_limit`) is not kept, and a
/// cache of 0 entries keeps nothing.
#[tokio::test]
async fn the_same_request_again_is_answered_from_the_answer_cache() {
    let send = |router: axum::Router, body: &'static str| post_cached(router, "/v1/check", body);
    let check = r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pid_gravity_compensation", "kp": [60, 20], "kd": [6, 3], "ki": [4, 1]}, "q0": [0.2, 0.1], "q_d": [0.4, 0.3]}"#;
    let router = app();
    let (first_cache, first) = send(router.clone(), check).await;
    assert_eq!(first_cache.as_deref(), Some("miss"));
    let (again_cache, again) = send(router.clone(), check).await;
    assert_eq!(again_cache.as_deref(), Some("hit"));
    assert_eq!(first, again, "the same bytes");
    // The same request with other whitespace is the same request (its input_sha256).
    let spaced = r#"{ "robot": {"preset": "pelican"}, "controller": {"law": "pid_gravity_compensation", "kp": [60, 20], "kd": [6, 3], "ki": [4, 1]}, "q0": [0.2, 0.1], "q_d": [0.4, 0.3] }"#;
    assert_eq!(send(router.clone(), spaced).await.0.as_deref(), Some("hit"));
    // A clock that stops the work: not kept.
    let cut = r#"{"robot": {"preset": "pelican", "bounds_options": {"time_limit": 0.001, "tolerance": 0.0001, "max_boxes": 10000000}}, "controller": {"law": "pd_gravity_compensation", "kp": 60, "kd": 6}, "q_d": [0.1, 0.1]}"#;
    assert_eq!(send(router.clone(), cut).await.0.as_deref(), Some("miss"));
    assert_eq!(send(router.clone(), cut).await.0.as_deref(), Some("miss"));
    // Off.
    let off = app_with(ServiceConfig {
        answer_cache_entries: 0,
        ..ServiceConfig::default()
    });
    send(off.clone(), check).await;
    assert_eq!(send(off, check).await.0.as_deref(), Some("miss"));
}

/// Issue #28 (item 3; the gap the cache's review left): the same request sent again
/// while the first is still being computed computed it a second time beside it.
/// It now waits for the one in flight and gets its bytes (`shared`), also when a
/// clock cut the first (which the cache does not keep, so a later repeat computes
/// afresh). Two slots, so the second is not simply queued behind the first; the
/// first runs a long simulation (hundreds of ms), and the second is sent while it
/// runs.
#[tokio::test]
async fn an_identical_request_in_flight_is_waited_for_not_computed_twice() {
    let router = app_with(ServiceConfig {
        max_concurrent: 2,
        ..ServiceConfig::default()
    });
    let send = |router: axum::Router, body: &'static str| async move {
        let (cache, bytes) = post_cached(router, "/v1/simulate", body).await;
        (cache, bytes, std::time::Instant::now())
    };
    let twice = |body: &'static str| {
        let router = router.clone();
        async move {
            let first = tokio::spawn(send(router.clone(), body));
            tokio::time::sleep(std::time::Duration::from_millis(100)).await;
            let sent = std::time::Instant::now();
            let second = tokio::spawn(send(router.clone(), body));
            let (first_cache, first, first_done) = first.await.expect("first");
            let (second_cache, second, _) = second.await.expect("second");
            assert!(
                first_done > sent,
                "the first must still run when the second is sent (make it slower)"
            );
            (first_cache, first, second_cache, second)
        }
    };
    let slow = r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pid_gravity_compensation", "kp": [60, 20], "kd": [6, 3], "ki": [4, 1]}, "q0": [0.2, 0.1], "q_d": [0.4, 0.3], "t_final": 1000, "samples": 50}"#;
    let (first_cache, first, second_cache, second) = twice(slow).await;
    assert_eq!(first_cache.as_deref(), Some("miss"));
    assert_eq!(
        second_cache.as_deref(),
        Some("shared"),
        "waited for the first"
    );
    assert_eq!(first, second, "the same bytes");
    // Kept too: a later repeat is a hit.
    assert_eq!(send(router.clone(), slow).await.0.as_deref(), Some("hit"));
    // A clock cuts the first (its simulation's time budget): shared with the one
    // waiting, not kept for later.
    let cut = r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pid_gravity_compensation", "kp": [60, 20], "kd": [6, 3], "ki": [4, 1]}, "q0": [0.2, 0.1], "q_d": [0.4, 0.3], "t_final": 3600, "samples": 50, "budget": {"time_limit": 0.3}}"#;
    let (first_cache, first, second_cache, second) = twice(cut).await;
    assert_eq!(first_cache.as_deref(), Some("miss"));
    assert_eq!(second_cache.as_deref(), Some("shared"));
    assert_eq!(first, second);
    assert!(
        String::from_utf8_lossy(&first).contains("budget_exhausted"),
        "the clock cut it"
    );
    assert_eq!(send(router.clone(), cut).await.0.as_deref(), Some("miss"));
}

/// Review of issue #28 (F1): `kind` is not part of a single route's input_sha256
/// (the route sets it), so a request naming one got its plain twin's cached 200;
/// it is refused, 422 at `/kind`, whatever the cache holds.
#[tokio::test]
async fn a_request_with_kind_on_a_single_route_is_refused_even_after_its_plain_twin_was_cached() {
    let router = app();
    let plain = r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pd_gravity_compensation", "kp": 60, "kd": 6}, "q_d": [0.1, 0.1]}"#;
    let (status, _, _) = call(router.clone(), "POST", "/v1/check", plain).await;
    assert_eq!(status, StatusCode::OK);
    let (status, _, _) = call(router.clone(), "POST", "/v1/check", plain).await;
    assert_eq!(status, StatusCode::OK);
    let with_kind = r#"{"kind": "tune", "robot": {"preset": "pelican"}, "controller": {"law": "pd_gravity_compensation", "kp": 60, "kd": 6}, "q_d": [0.1, 0.1]}"#;
    let (status, _, v) = call(router.clone(), "POST", "/v1/check", with_kind).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{v}");
    assert!(v.to_string().contains("/kind"), "{v}");
}
