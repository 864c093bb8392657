//! The HTTP service: the router driven without a socket (axum's testing pattern), and
//! one end-to-end exchange over a real socket on 127.0.0.1 with graceful shutdown.

use axum::body::Body;
use axum::http::{Request, StatusCode};
use gaintune::service::app;
use tower::ServiceExt;

mod common;

async fn call(method: &str, uri: &str, body: &str) -> (StatusCode, String, serde_json::Value) {
    let request = Request::builder()
        .method(method)
        .uri(uri)
        .header("content-type", "application/json")
        .body(Body::from(body.to_string()))
        .expect("request");
    let response = app().oneshot(request).await.expect("router answers");
    let status = response.status();
    let content_type = response
        .headers()
        .get("content-type")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_string();
    let bytes = axum::body::to_bytes(response.into_body(), usize::MAX)
        .await
        .expect("body");
    let value = serde_json::from_slice(&bytes).unwrap_or(serde_json::Value::Null);
    (status, content_type, value)
}

fn kasac_case1() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/kasac_case1.json"
    ))
    .expect("example")
}

#[tokio::test]
async fn tune_over_http_returns_the_same_json_as_the_library() {
    let (status, ct, v) = call("POST", "/v1/tune", &kasac_case1()).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(ct, "application/json");
    let direct = serde_json::to_value(common::tune_json(&kasac_case1())).expect("JSON");
    assert_eq!(v, direct);
    assert_eq!(v["certified"], true);
}

#[tokio::test]
async fn errors_are_problem_json_with_pointers() {
    let (status, ct, v) = call("POST", "/v1/tune", "{not json").await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert_eq!(ct, "application/problem+json");
    assert_eq!(v["status"], 400);
    let body = r#"{"robot": {"bounds": {"dof": 2, "lambda_max": -1, "k_c": 0.7, "k_g": 75.46}}, "controller": {"kp": 500}, "q_d": [0.7, 1.0]}"#;
    let (status, ct, v) = call("POST", "/v1/tune", body).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(ct, "application/problem+json");
    assert_eq!(v["errors"][0]["pointer"], "/robot/bounds/lambda_max");
    let (status, _, _) = call("GET", "/nowhere", "").await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    let huge = format!(
        "{{\"pad\": \"{}\"}}",
        "x".repeat(gaintune::service::MAX_BODY_BYTES + 1)
    );
    let (status, _, _) = call("POST", "/v1/check", &huge).await;
    assert_eq!(status, StatusCode::PAYLOAD_TOO_LARGE);
}

#[tokio::test]
async fn every_route_answers() {
    let (s, _, v) = call("GET", "/healthz", "").await;
    assert_eq!((s, v["status"].as_str()), (StatusCode::OK, Some("ok")));
    let (s, _, v) = call("GET", "/v1/presets", "").await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(v.as_array().map(Vec::len), Some(5));
    let check = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/check_failing.json"
    ))
    .expect("example");
    let (s, _, v) = call("POST", "/v1/check", &check).await;
    assert_eq!((s, v["certified"].as_bool()), (StatusCode::OK, Some(false)));
    let (s, _, v) = call(
        "POST",
        "/v1/bounds",
        r#"{"robot": {"preset": "pelican", "bounds_method": "sampled"}}"#,
    )
    .await;
    assert_eq!((s, v["method"].as_str()), (StatusCode::OK, Some("sampled")));
    let sim = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/simulate_kasac_2r.json"
    ))
    .expect("example");
    let (s, _, v) = call("POST", "/v1/simulate", &sim).await;
    assert_eq!((s, v["status"].as_str()), (StatusCode::OK, Some("settled")));
}

#[tokio::test]
async fn end_to_end_on_a_real_socket_with_graceful_shutdown() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind");
    let addr = listener.local_addr().expect("addr");
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(gaintune::service::serve(listener, async {
        let _ = stop_rx.await;
    }));
    let body = kasac_case1();
    let mut stream = tokio::net::TcpStream::connect(addr).await.expect("connect");
    let request = format!(
        "POST /v1/tune HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    );
    stream.write_all(request.as_bytes()).await.expect("write");
    let mut response = String::new();
    stream.read_to_string(&mut response).await.expect("read");
    assert!(response.starts_with("HTTP/1.1 200"), "{response}");
    assert!(response.contains("\"certified\":true"));
    stop_tx.send(()).expect("signal");
    server.await.expect("joined").expect("served cleanly");
}
