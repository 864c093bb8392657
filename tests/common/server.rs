//! A real server on an ephemeral 127.0.0.1 port, and raw HTTP/1.1 exchanges with it.

use std::net::SocketAddr;

use axum::body::Body;
use axum::http::{Request, StatusCode};
use gaintune::service::{ServeOptions, ServiceConfig, app_with};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tower::ServiceExt;

/// A server on an ephemeral port; `stop` ends it.
pub struct Server {
    pub addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    handle: tokio::task::JoinHandle<std::io::Result<()>>,
}

/// Starts a server with `config` and the default connection options.
pub async fn start(config: ServiceConfig) -> Server {
    start_with(config, ServeOptions::default()).await
}

/// Starts a server with `config` and `options`; the server's lifecycle is the
/// config's, as in `gaintune serve`.
pub async fn start_with(config: ServiceConfig, options: ServeOptions) -> Server {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind");
    let addr = listener.local_addr().expect("addr");
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let options = ServeOptions {
        lifecycle: config.lifecycle.clone(),
        ..options
    };
    let handle = tokio::spawn(gaintune::service::serve_with(
        listener,
        app_with(config),
        async {
            let _ = rx.await;
        },
        options,
    ));
    Server {
        addr,
        stop: Some(tx),
        handle,
    }
}

impl Server {
    /// Signals shutdown and waits for `serve` to return.
    pub async fn stop(mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        self.handle.await.expect("joined").expect("served cleanly");
    }
}

/// One HTTP/1.1 exchange over a fresh connection (JSON content type, then
/// `headers`): (status, head, body).
pub async fn http(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &str,
    body: &str,
) -> (u16, String, String) {
    raw_http(
        addr,
        &format!(
            "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n{headers}\r\n{body}",
            body.len()
        ),
    )
    .await
}

/// Sends `request` as it is and reads the answer to the end: (status, head, body).
pub async fn raw_http(addr: SocketAddr, request: &str) -> (u16, String, String) {
    let mut stream = tokio::net::TcpStream::connect(addr).await.expect("connect");
    stream.write_all(request.as_bytes()).await.expect("write");
    let mut response = Vec::new();
    let _ = stream.read_to_end(&mut response).await;
    split_response(&response)
}

pub fn split_response(response: &[u8]) -> (u16, String, String) {
    let text = String::from_utf8_lossy(response).into_owned();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    (status, head.to_string(), body.to_string())
}

/// A Prometheus gauge or counter of `/metrics` (no labels).
pub async fn metric(addr: SocketAddr, name: &str) -> f64 {
    let (_, _, body) = http(addr, "GET", "/metrics", "", "").await;
    body.lines()
        .find_map(|l| l.strip_prefix(&format!("{name} ")))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(f64::NAN)
}

/// One request through the router without a socket (axum's testing pattern):
/// (status, headers, JSON body or null).
pub async fn call(
    router: axum::Router,
    method: &str,
    uri: &str,
    body: &str,
) -> (StatusCode, axum::http::HeaderMap, serde_json::Value) {
    let request = Request::builder()
        .method(method)
        .uri(uri)
        .header("content-type", "application/json")
        .body(Body::from(body.to_string()))
        .expect("request");
    let response = router.oneshot(request).await.expect("router answers");
    let status = response.status();
    let headers = response.headers().clone();
    let bytes = axum::body::to_bytes(response.into_body(), usize::MAX)
        .await
        .expect("body");
    let value = serde_json::from_slice(&bytes).unwrap_or(serde_json::Value::Null);
    (status, headers, value)
}

/// A server whose connections must send a request head within 0.5 s (also the idle
/// keep-alive timeout).
pub async fn start_with_short_header_timeout() -> Server {
    start_with(
        ServiceConfig::default(),
        ServeOptions {
            header_timeout: std::time::Duration::from_millis(500),
            ..ServeOptions::default()
        },
    )
    .await
}
