//! The service under faults, as a hostile or unlucky client would try it on loopback
//! (issue #9): abort storms and timeouts must not leak work slots or threads, slow
//! clients must not hold connections or shutdown, one limit bounds all of a request's
//! work, and bodies, formats and headers are checked at the edge. Each test here
//! failed on the code before the fix it guards.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use gaintune::service::{ServeOptions, ServiceConfig, app_with};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

mod common;
use common::server::{
    call, http, metric, raw_http, split_response, start, start_with,
    start_with_short_header_timeout,
};

/// Sound bounds that would compute for 30 s (a 3-joint arm at a 1e-4 tolerance):
/// only a cancellation or the server's limit ends them early.
fn long_bounds() -> String {
    r#"{"robot": {"preset": "stanford_arm_3", "bounds_options": {"time_limit": 30, "tolerance": 0.0001, "max_boxes": 10000000}}}"#.to_string()
}

/// Polls `cond` every 20 ms for at most `within`; true once it holds.
async fn eventually(within: Duration, mut cond: impl AsyncFnMut() -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < within {
        if cond().await {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    cond().await
}

/// Sends a request and closes the connection after `after`, before any answer.
async fn abort_after(addr: SocketAddr, body: &str, after: Duration) {
    let mut stream = tokio::net::TcpStream::connect(addr).await.expect("connect");
    let request = format!(
        "POST /v1/bounds HTTP/1.1\r\nHost: localhost\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    stream.write_all(request.as_bytes()).await.expect("write");
    tokio::time::sleep(after).await;
    drop(stream);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn aborted_and_timed_out_requests_free_their_work_slots() {
    // The issue's setting: one slot, a queue of one, a 1 s request deadline.
    let server = start(ServiceConfig {
        max_concurrent: 1,
        max_queue: 1,
        request_timeout: Duration::from_secs(1),
        ..ServiceConfig::default()
    })
    .await;
    let a = server.addr;
    // Watch the running tasks while the storm goes on: never more than the one slot.
    let watcher = tokio::spawn(async move {
        let mut most = 0.0f64;
        for _ in 0..60 {
            most = most.max(metric(a, "gaintune_work_running").await);
            tokio::time::sleep(Duration::from_millis(25)).await;
        }
        most
    });
    // N clients give up after 100 ms...
    let aborts: Vec<_> = (0..6)
        .map(|_| {
            tokio::spawn(
                async move { abort_after(a, &long_bounds(), Duration::from_millis(100)).await },
            )
        })
        .collect();
    for t in aborts {
        t.await.expect("abort");
    }
    // ...and M wait until the server's deadline answers 503 (or the queue is full).
    let timeouts: Vec<_> = (0..2)
        .map(|_| {
            tokio::spawn(async move { http(a, "POST", "/v1/bounds", "", &long_bounds()).await })
        })
        .collect();
    for t in timeouts {
        let (status, _, _) = t.await.expect("timed out");
        assert_eq!(status, 503);
    }
    assert!(
        watcher.await.expect("watcher") <= 1.0,
        "more tasks ran than slots"
    );
    // Cancelled work stops early: the queue is empty within a second, not after the
    // 30 s each search asked for.
    assert!(
        eventually(Duration::from_secs(2), async || {
            metric(a, "gaintune_work_queue_depth").await == 0.0
                && metric(a, "gaintune_work_running").await == 0.0
        })
        .await,
        "queue depth {} running {}",
        metric(a, "gaintune_work_queue_depth").await,
        metric(a, "gaintune_work_running").await
    );
    // The admitted ones (a slot and a queue place) were cancelled; the rest got 503.
    assert!(metric(a, "gaintune_work_cancelled_total").await >= 2.0);
    let (status, _, body) = http(a, "GET", "/readyz", "", "").await;
    assert_eq!(status, 200, "{body}");
    // A cheap request on the pool is served again.
    let (status, _, body) = http(
        a,
        "POST",
        "/v1/bounds",
        "",
        &std::fs::read_to_string(format!(
            "{}/examples/bounds_pelican.json",
            env!("CARGO_MANIFEST_DIR")
        ))
        .expect("example"),
    )
    .await;
    assert_eq!(status, 200, "{body}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn readiness_is_503_while_the_queue_is_full_and_liveness_stays_200() {
    let server = start(ServiceConfig {
        max_concurrent: 1,
        max_queue: 0,
        work_time_limit: 1.5,
        ..ServiceConfig::default()
    })
    .await;
    let a = server.addr;
    let slow = tokio::spawn(async move { http(a, "POST", "/v1/bounds", "", &long_bounds()).await });
    assert!(
        eventually(Duration::from_secs(1), async || {
            http(a, "GET", "/readyz", "", "").await.0 == 503
        })
        .await
    );
    let (_, _, body) = http(a, "GET", "/readyz", "", "").await;
    assert!(body.contains("\"busy\""), "{body}");
    assert_eq!(http(a, "GET", "/healthz", "", "").await.0, 200);
    let (status, _, _) = slow.await.expect("slow");
    assert_eq!(status, 200, "the limit ends the work with an answer");
    assert_eq!(http(a, "GET", "/readyz", "", "").await.0, 200);
    server.stop().await;
}

#[tokio::test]
async fn a_client_that_never_finishes_its_headers_is_disconnected() {
    let server = start_with_short_header_timeout().await;
    let mut stream = tokio::net::TcpStream::connect(server.addr)
        .await
        .expect("connect");
    stream
        .write_all(b"GET /healthz HTTP/1.1\r\nHost: localhost\r\nX-Slow: ")
        .await
        .expect("write");
    let mut buf = Vec::new();
    let read = tokio::time::timeout(Duration::from_secs(5), stream.read_to_end(&mut buf)).await;
    assert!(read.is_ok(), "the server kept the connection open");
    server.stop().await;
}

#[tokio::test]
async fn an_idle_kept_alive_connection_is_closed() {
    let server = start_with_short_header_timeout().await;
    let mut stream = tokio::net::TcpStream::connect(server.addr)
        .await
        .expect("connect");
    stream
        .write_all(b"GET /healthz HTTP/1.1\r\nHost: localhost\r\n\r\n")
        .await
        .expect("write");
    let mut buf = vec![0u8; 4096];
    let n = stream.read(&mut buf).await.expect("answer");
    assert_eq!(split_response(&buf[..n]).0, 200);
    // Kept alive, then idle: closed after the timeout (read returns end of stream).
    let rest = tokio::time::timeout(Duration::from_secs(5), stream.read(&mut buf)).await;
    assert!(matches!(rest, Ok(Ok(0)) | Ok(Err(_))), "{rest:?}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn many_slow_connections_cannot_lock_out_liveness() {
    let server = start_with(
        ServiceConfig::default(),
        ServeOptions {
            header_timeout: Duration::from_millis(500),
            max_connections: 32,
            ..ServeOptions::default()
        },
    )
    .await;
    let a = server.addr;
    // 300 connections that never send a byte: past the cap they wait in the
    // kernel's backlog, and the header timeout clears them in rounds of 32.
    let mut idle = Vec::new();
    for _ in 0..300 {
        idle.push(tokio::net::TcpStream::connect(a).await.expect("connect"));
    }
    let answered =
        tokio::time::timeout(Duration::from_secs(10), http(a, "GET", "/healthz", "", "")).await;
    assert_eq!(answered.expect("liveness answered").0, 200);
    drop(idle);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_ends_within_the_grace_period_despite_slow_clients_and_long_work() {
    let config = ServiceConfig::default();
    let stop_work = config.lifecycle.stop_work.clone();
    let server = start_with(
        config,
        ServeOptions {
            shutdown_grace: Duration::from_millis(800),
            ..ServeOptions::default()
        },
    )
    .await;
    let a = server.addr;
    let mut slow_header = tokio::net::TcpStream::connect(a).await.expect("connect");
    slow_header
        .write_all(b"GET /healthz HTTP/1.1\r\nHost: localhost\r\n")
        .await
        .expect("write");
    let long = tokio::spawn(async move { http(a, "POST", "/v1/bounds", "", &long_bounds()).await });
    tokio::time::sleep(Duration::from_millis(200)).await;
    let started = Instant::now();
    tokio::time::timeout(Duration::from_secs(5), server.stop())
        .await
        .expect("serve returned within the grace period (plus slack)");
    assert!(started.elapsed() < Duration::from_secs(3));
    assert!(stop_work.is_cancelled(), "the work left was cancelled");
    drop(long);
    drop(slow_header);
}

#[tokio::test]
async fn one_limit_bounds_all_of_a_tune_request_and_the_response_says_what_it_cut() {
    // Sound bounds that want 30 s, then a verification: 1 s for both together.
    let router = app_with(ServiceConfig {
        work_time_limit: 1.0,
        ..ServiceConfig::default()
    });
    let body = r#"{"robot": {"preset": "stanford_arm_3", "bounds_options": {"time_limit": 30, "tolerance": 0.0001, "max_boxes": 10000000}},
                   "controller": {"s_max": 0.5}, "q_d": [0.3, 0.2, 0.5], "q0": [0, 0, 0.5], "u_max": [300, 300, 300]}"#;
    let (status, _, v) = call(router, "POST", "/v1/tune", body).await;
    assert_eq!(status, 200, "{v}");
    let bounds_s = v["bounds"]["detail"]["elapsed_s"]
        .as_f64()
        .expect("elapsed");
    let sim_s = v["verification"]["integrator"]["wall_time_s"]
        .as_f64()
        .unwrap_or(0.0);
    // The reported work, not a timing of the test: within the limit (+ rounding).
    assert!(
        bounds_s + sim_s <= 1.05,
        "bounds {bounds_s} s + verification {sim_s} s"
    );
    assert!(
        bounds_s <= 0.8,
        "bounds leave time for the verification: {bounds_s}"
    );
    let notes = v["bounds"]["detail"]["notes"].to_string();
    assert!(notes.contains("work-time limit (1 s"), "{notes}");
}

#[tokio::test]
async fn a_simulation_cannot_spend_the_limit_twice() {
    let router = app_with(ServiceConfig {
        work_time_limit: 1.0,
        ..ServiceConfig::default()
    });
    // Bounds at a 1e-4 tolerance, then an hour of simulated time with a tight rk4 step.
    let body = r#"{"robot": {"preset": "stanford_arm_3", "bounds_options": {"tolerance": 0.0001}},
                   "controller": {"law": "pd_gravity_compensation", "kp": 100, "kd": 20},
                   "q_d": [0.3, 0.2, 0.5], "q0": [0, 0, 0.5], "t_final": 3600, "integrator": {"method": "rk4", "dt": 0.00001}}"#;
    let (status, _, v) = call(router, "POST", "/v1/simulate", body).await;
    assert_eq!(status, 200, "{v}");
    assert_eq!(v["status"], "budget_exhausted");
    let wall = v["integrator"]["wall_time_s"].as_f64().expect("wall");
    assert!(wall <= 1.0, "{wall}");
    assert!(
        v["notes"].to_string().contains("work-time limit (1 s"),
        "{}",
        v["notes"]
    );
}

/// A chain of `n` revolute joints, each link 0.1 m and 1 kg.
fn chain_urdf(n: usize) -> String {
    let mut s = String::from(r#"<robot name="chain"><link name="l0"/>"#);
    for i in 1..=n {
        s.push_str(&format!(
            r#"<link name="l{i}"><inertial><origin xyz="0.05 0 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
               <joint name="j{i}" type="continuous"><parent link="l{p}"/><child link="l{i}"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/></joint>"#,
            p = i - 1
        ));
    }
    s.push_str("</robot>");
    s
}

#[tokio::test]
async fn a_simulation_cannot_ask_for_an_unbounded_response() {
    let urdf = serde_json::to_string(&chain_urdf(64)).expect("urdf");
    let body = format!(
        r#"{{"robot": {{"urdf": {urdf}, "bounds_method": "sampled"}}, "controller": {{"law": "pd_gravity_compensation", "kp": 10, "kd": 5}},
            "q_d": 0.1, "samples": 100000, "t_final": 0.01}}"#
    );
    let (status, _, v) = call(gaintune::service::app(), "POST", "/v1/simulate", &body).await;
    assert_eq!(status, 422);
    assert_eq!(v["errors"][0]["pointer"], "/samples", "{v}");
    assert!(
        v["errors"][0]["detail"]
            .as_str()
            .is_some_and(|d| d.contains("at most 1562 samples")),
        "{v}"
    );
}

#[tokio::test]
async fn a_body_that_is_not_declared_json_is_415() {
    let server = start(ServiceConfig::default()).await;
    let a = server.addr;
    let body = r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}}, "controller": {"kp": 500}, "q_d": [0.7, 1.0]}"#;
    for content_type in [
        None,
        Some("text/plain"),
        Some("application/x-www-form-urlencoded"),
        Some("multipart/form-data; boundary=x"),
    ] {
        let header = content_type.map_or(String::new(), |c| format!("Content-Type: {c}\r\n"));
        let (status, head, text) = raw_http(
            a,
            &format!(
                "POST /v1/tune HTTP/1.1\r\nHost: localhost\r\n{header}Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
                body.len()
            ),
        )
        .await;
        assert_eq!(status, 415, "{content_type:?}");
        assert!(head.contains("application/problem+json"), "{head}");
        assert!(text.contains("application/json"), "{text}");
    }
    let (status, _, text) = raw_http(
        a,
        &format!(
            "POST /v1/tune HTTP/1.1\r\nHost: localhost\r\nContent-Type: Application/JSON; charset=utf-8\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
            body.len()
        ),
    )
    .await;
    assert_eq!(status, 200, "{text}");
    server.stop().await;
}

#[tokio::test]
async fn a_body_that_never_arrives_is_408() {
    let server = start(ServiceConfig {
        body_timeout: Duration::from_millis(300),
        ..ServiceConfig::default()
    })
    .await;
    let mut stream = tokio::net::TcpStream::connect(server.addr)
        .await
        .expect("connect");
    stream
        .write_all(b"POST /v1/tune HTTP/1.1\r\nHost: localhost\r\nContent-Type: application/json\r\nContent-Length: 100\r\nConnection: close\r\n\r\n{\"robot\"")
        .await
        .expect("write");
    let mut buf = Vec::new();
    tokio::time::timeout(Duration::from_secs(5), stream.read_to_end(&mut buf))
        .await
        .expect("answered")
        .expect("read");
    let (status, head, _) = split_response(&buf);
    assert_eq!(status, 408, "{head}");
    assert!(head.contains("application/problem+json"));
    server.stop().await;
}

#[tokio::test]
async fn a_wrong_method_is_405_problem_json_with_allow() {
    let server = start(ServiceConfig::default()).await;
    let (status, head, body) = http(server.addr, "GET", "/v1/tune", "", "").await;
    assert_eq!(status, 405);
    let head = head.to_ascii_lowercase();
    assert!(
        head.contains("content-type: application/problem+json"),
        "{head}"
    );
    assert!(head.contains("allow: post"), "{head}");
    let v: serde_json::Value = serde_json::from_str(&body).expect("problem json");
    assert_eq!(v["status"], 405);
    server.stop().await;
}

#[tokio::test]
async fn an_unsafe_client_request_id_is_replaced_and_a_safe_one_kept() {
    let server = start(ServiceConfig::default()).await;
    let a = server.addr;
    let id_of = |head: &str| {
        head.lines()
            .find_map(|l| {
                l.to_ascii_lowercase()
                    .starts_with("x-request-id:")
                    .then(|| l["x-request-id:".len()..].trim().to_string())
            })
            .unwrap_or_default()
    };
    let (_, head, _) = http(
        a,
        "GET",
        "/healthz",
        "x-request-id: ci-build.42_a:b\r\n",
        "",
    )
    .await;
    assert_eq!(id_of(&head), "ci-build.42_a:b");
    let long = "a".repeat(65);
    for bad in [
        "abc def",
        "\"forged\" level=error",
        "x%0aINFO",
        long.as_str(),
    ] {
        let (status, head, _) = http(
            a,
            "GET",
            "/healthz",
            &format!("x-request-id: {bad}\r\n"),
            "",
        )
        .await;
        assert_eq!(status, 200);
        let id = id_of(&head);
        assert_ne!(id, bad);
        assert!(!id.is_empty() && id.len() <= 64, "{id}");
    }
    server.stop().await;
}

// ------------------------------------------------------------------ the CLI

fn gaintune() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_gaintune"))
}

#[test]
fn the_cli_refuses_an_endless_input_after_the_size_limit() {
    let out = gaintune()
        .args(["check", "/dev/zero"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!(
            "larger than {} bytes",
            gaintune::service::MAX_BODY_BYTES
        )),
        "{err}"
    );
}

#[test]
fn the_cli_refuses_oversized_standard_input() {
    use std::io::Write;
    let mut child = gaintune()
        .args(["tune", "-"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    if let Some(mut stdin) = child.stdin.take() {
        // Written from a thread: the CLI stops reading at the limit.
        std::thread::spawn(move || {
            let chunk = vec![b' '; 1 << 16];
            for _ in 0..64 {
                if stdin.write_all(&chunk).is_err() {
                    break;
                }
            }
        });
    }
    let out = child.wait_with_output().expect("waits");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("standard input is larger"));
}

#[test]
fn a_closed_output_pipe_ends_the_cli_quietly() {
    let mut child = gaintune()
        .args(["presets", "--format", "text"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    // `gaintune presets | head -c 0`: the reader is gone before the first write.
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("waits");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(0), "{err}");
}

/// A server process, killed when dropped (a failing test leaves none behind).
struct Spawned(std::process::Child);

impl Drop for Spawned {
    fn drop(&mut self) {
        if matches!(self.0.try_wait(), Ok(None)) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// Starts `gaintune serve --addr 127.0.0.1:0` with `args`; its address, from its log.
fn spawn_server(args: &[&str]) -> (Spawned, SocketAddr) {
    use std::io::BufRead;
    let mut child = gaintune()
        .args(["serve", "--addr", "127.0.0.1:0"])
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    let stderr = child.stderr.take().expect("stderr");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            if let Some(rest) = line.split("listening on http://").nth(1) {
                let addr = rest.split_whitespace().next().unwrap_or_default();
                let _ = tx.send(addr.to_string());
            }
        }
    });
    let child = Spawned(child);
    let addr: SocketAddr = rx
        .recv_timeout(Duration::from_secs(20))
        .expect("the server logs its address")
        .parse()
        .expect("an address");
    (child, addr)
}

/// Sends SIGTERM to `child`; its exit status, waited for at most 10 s, and how long
/// it took.
fn terminate(Spawned(child): &mut Spawned) -> (std::process::ExitStatus, Duration) {
    let killed = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(killed.success());
    let started = Instant::now();
    loop {
        if let Some(s) = child.try_wait().expect("wait") {
            return (s, started.elapsed());
        }
        if started.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("the server did not exit within 10 s of SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn sigterm_with_work_in_flight_exits_0_within_the_grace_period() {
    let (mut child, addr) = spawn_server(&["--shutdown-grace", "1"]);
    let runtime = tokio::runtime::Runtime::new().expect("runtime");
    // Work in flight (30 s of bounds) and a client stuck in its headers.
    let _stuck = std::net::TcpStream::connect(addr).and_then(|mut s| {
        std::io::Write::write_all(&mut s, b"GET /healthz HTTP/1.1\r\nHost: localhost\r\n")?;
        Ok(s)
    });
    let long =
        runtime.spawn(async move { http(addr, "POST", "/v1/bounds", "", &long_bounds()).await });
    std::thread::sleep(Duration::from_millis(300));
    let (status, took) = terminate(&mut child);
    assert_eq!(status.code(), Some(0));
    assert!(took < Duration::from_secs(5), "{took:?}");
    long.abort();
}

/// Issue #26 item 8, on the binary: from SIGTERM on /readyz says "stopping" (503)
/// while the work in flight drains, and the work still running when the grace ends
/// is answered 503, not dropped.
#[test]
fn sigterm_answers_work_still_running_with_503_and_readyz_says_stopping() {
    let (mut child, addr) = spawn_server(&["--shutdown-grace", "3"]);
    let runtime = tokio::runtime::Runtime::new().expect("runtime");
    let long =
        runtime.spawn(async move { http(addr, "POST", "/v1/bounds", "", &long_bounds()).await });
    assert!(
        runtime.block_on(eventually(Duration::from_secs(5), async || {
            metric(addr, "gaintune_work_running").await == 1.0
        }))
    );
    let killed = std::process::Command::new("kill")
        .args(["-TERM", &child.0.id().to_string()])
        .status()
        .expect("kill");
    assert!(killed.success());
    let ready = runtime.block_on(eventually(Duration::from_secs(2), async || {
        let (status, _, body) = http(addr, "GET", "/readyz", "", "").await;
        status == 503 && body.contains("\"stopping\"")
    }));
    assert!(ready, "readyz did not say stopping after SIGTERM");
    let (status, head, body) = runtime
        .block_on(async { tokio::time::timeout(Duration::from_secs(8), long).await })
        .expect("the long request was answered")
        .expect("joined");
    assert_eq!(status, 503, "{head}{body}");
    assert!(body.contains("shutting down"), "{body}");
    let (status, _) = terminate(&mut child);
    assert_eq!(status.code(), Some(0));
}

#[tokio::test]
async fn a_non_finite_number_in_a_urdf_is_422_over_http_not_500() {
    let urdf = std::fs::read_to_string(format!(
        "{}/tests/fixtures/pelican.urdf",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("fixture");
    // An rpy on joint2's origin, as the issue found it.
    let origin = r#"<origin xyz="0.26 0 0"/><axis xyz="0 0 1"/></joint>"#;
    assert!(urdf.contains(origin), "the fixture's joint2 origin");
    for bad in ["NaN 0 0", "inf 0 0", "1e300 0 0"] {
        let hostile = urdf.replacen(
            origin,
            &format!(r#"<origin xyz="0.26 0 0" rpy="{bad}"/><axis xyz="0 0 1"/></joint>"#),
            1,
        );
        let body = serde_json::json!({"robot": {"urdf": hostile}}).to_string();
        let (status, _, v) = call(gaintune::service::app(), "POST", "/v1/bounds", &body).await;
        assert_eq!(status, 422, "{bad}");
        assert_eq!(v["errors"][0]["pointer"], "/robot/urdf", "{v}");
        assert!(
            v["errors"][0]["detail"]
                .as_str()
                .is_some_and(|d| d.contains("joint")),
            "{v}"
        );
    }
}

/// A batch whose client goes away stops (issue #13): its job in work is cancelled
/// within one box of the bounds search and the slot is free again, not after the
/// 3 × 30 s its jobs asked for.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_batch_whose_client_leaves_stops_and_frees_its_slot() {
    let server = start(ServiceConfig {
        max_concurrent: 1,
        ..ServiceConfig::default()
    })
    .await;
    let a = server.addr;
    let job = long_bounds().replacen('{', r#"{"kind": "bounds", "#, 1);
    let body = format!("[{job}, {job}, {job}]");
    let mut stream = tokio::net::TcpStream::connect(a).await.expect("connect");
    let request = format!(
        "POST /v1/batch HTTP/1.1\r\nHost: localhost\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    stream.write_all(request.as_bytes()).await.expect("write");
    assert!(
        eventually(Duration::from_secs(5), async || {
            metric(a, "gaintune_work_running").await == 1.0
        })
        .await,
        "the batch runs"
    );
    drop(stream);
    assert!(
        eventually(Duration::from_secs(3), async || {
            metric(a, "gaintune_work_running").await == 0.0
                && metric(a, "gaintune_work_queue_depth").await == 0.0
        })
        .await,
        "running {}",
        metric(a, "gaintune_work_running").await
    );
    server.stop().await;
}

// ------------------------------------------------------------------ issue #26

/// Sends a JSON POST to `path` and keeps the connection open (the answer unread).
async fn send_and_hold(addr: SocketAddr, path: &str, body: &str) -> tokio::net::TcpStream {
    let mut stream = tokio::net::TcpStream::connect(addr).await.expect("connect");
    let request = format!(
        "POST {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    stream.write_all(request.as_bytes()).await.expect("write");
    stream
}

/// Reads what the server sends on `stream` until it closes (at most `within`).
async fn read_all(stream: &mut tokio::net::TcpStream, within: Duration) -> Vec<u8> {
    let mut buf = Vec::new();
    let _ = tokio::time::timeout(within, stream.read_to_end(&mut buf)).await;
    buf
}

/// Issue #26 item 4: a `tune` on recorded bounds (a model, but no bounds to compute)
/// ran inline on the async runtime: it took no work slot, so it did not queue behind
/// a full slot, was invisible in /metrics and was not cancelled when its client left.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tune_on_recorded_bounds_holds_a_work_slot() {
    let tune = common::recorded_ur5_tune();
    let server = start(ServiceConfig {
        max_concurrent: 1,
        max_queue: 8,
        ..ServiceConfig::default()
    })
    .await;
    let a = server.addr;
    let long = send_and_hold(a, "/v1/bounds", &long_bounds()).await;
    assert!(
        eventually(Duration::from_secs(5), async || {
            metric(a, "gaintune_work_running").await == 1.0
        })
        .await,
        "the long bounds run"
    );
    let client = send_and_hold(a, "/v1/tune", &tune).await;
    // The tune waits for the slot, counted in the queue...
    assert!(
        eventually(Duration::from_secs(5), async || {
            metric(a, "gaintune_work_queue_depth").await == 2.0
        })
        .await,
        "queue depth {}",
        metric(a, "gaintune_work_queue_depth").await
    );
    let before = metric(a, "gaintune_work_cancelled_total").await;
    // ...and its client leaving cancels it.
    drop(client);
    assert!(
        eventually(Duration::from_secs(5), async || {
            metric(a, "gaintune_work_queue_depth").await == 1.0
                && metric(a, "gaintune_work_cancelled_total").await == before + 1.0
        })
        .await,
        "queue depth {} cancelled {}",
        metric(a, "gaintune_work_queue_depth").await,
        metric(a, "gaintune_work_cancelled_total").await
    );
    drop(long);
    assert!(
        eventually(Duration::from_secs(5), async || {
            metric(a, "gaintune_work_queue_depth").await == 0.0
                && metric(a, "gaintune_work_running").await == 0.0
        })
        .await
    );
    server.stop().await;
}

/// Review of issue #26: `POST /v1/export` parsed and re-checked its body (up to the
/// body limit) on the async workers, outside the slots. It waits for a slot now,
/// counted in the queue, like every other route's work.
#[tokio::test]
async fn an_export_waits_for_a_work_slot() {
    let server = start(ServiceConfig {
        max_concurrent: 1,
        max_queue: 8,
        ..ServiceConfig::default()
    })
    .await;
    let a = server.addr;
    let long = send_and_hold(a, "/v1/bounds", &long_bounds()).await;
    assert!(
        eventually(Duration::from_secs(5), async || {
            metric(a, "gaintune_work_running").await == 1.0
        })
        .await,
        "the long bounds run"
    );
    let export = send_and_hold(a, "/v1/export?format=mujoco", "{}").await;
    assert!(
        eventually(Duration::from_secs(5), async || {
            metric(a, "gaintune_work_queue_depth").await == 2.0
        })
        .await,
        "queue depth {}",
        metric(a, "gaintune_work_queue_depth").await
    );
    drop(export);
    drop(long);
    assert!(
        eventually(Duration::from_secs(5), async || {
            metric(a, "gaintune_work_queue_depth").await == 0.0
        })
        .await
    );
    server.stop().await;
}

/// Issue #26 item 4: a `tune` on recorded bounds ran with no work limit and past its
/// deadline (7.4 s under a 3 s limit): the server's limit cuts its search, and past
/// the request's deadline it is a 503.
#[tokio::test]
async fn a_tune_on_recorded_bounds_obeys_the_work_limit_and_the_deadline() {
    let tune = common::recorded_ur5_tune();
    let router = app_with(ServiceConfig {
        work_time_limit: 0.2,
        ..ServiceConfig::default()
    });
    let (status, _, v) = call(router, "POST", "/v1/tune", &tune).await;
    assert_eq!(status, 200, "{v}");
    // The same search without a limit, through the same dispatcher (the CLI's way).
    let (whole, provenance) = gaintune::execute::execute(
        gaintune::execute::Kind::Tune,
        &tune,
        &gaintune::work::WorkLimit::none(),
    )
    .expect("valid");
    let whole = whole.to_json(&provenance);
    let evaluated =
        |doc: &serde_json::Value| doc["tuning"]["candidates"].as_array().map_or(0, Vec::len);
    assert!(
        evaluated(&v) < evaluated(&whole),
        "the limit cut the search: {} candidates against {}",
        evaluated(&v),
        evaluated(&whole)
    );
    let router = app_with(ServiceConfig {
        request_timeout: Duration::from_millis(100),
        ..ServiceConfig::default()
    });
    let (status, headers, v) = call(router, "POST", "/v1/tune", &tune).await;
    assert_eq!(status, 503, "{v}");
    assert_eq!(headers["content-type"], "application/problem+json");
}

/// Issue #26 item 5: a 64-joint `check` (the nearest-gains QP, tens of ms) ran inline
/// on the async runtime, so 32 of them took /healthz from 1.6 ms to 1 s. Such work
/// now waits for a slot like any other: with the one slot taken, 32 checks are all
/// counted in the queue and liveness and readiness still answer.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn liveness_answers_while_32_checks_wait_for_the_work_slot() {
    let server = start(ServiceConfig {
        max_concurrent: 1,
        ..ServiceConfig::default()
    })
    .await;
    let a = server.addr;
    let long = send_and_hold(a, "/v1/bounds", &long_bounds()).await;
    assert!(
        eventually(Duration::from_secs(5), async || {
            metric(a, "gaintune_work_running").await == 1.0
        })
        .await
    );
    let check = common::failing_check_of_64_joints();
    let mut clients = Vec::new();
    for _ in 0..32 {
        clients.push(send_and_hold(a, "/v1/check", &check).await);
    }
    assert!(
        eventually(Duration::from_secs(10), async || {
            metric(a, "gaintune_work_queue_depth").await == 33.0
        })
        .await,
        "queue depth {}",
        metric(a, "gaintune_work_queue_depth").await
    );
    let healthz = tokio::time::timeout(Duration::from_secs(10), http(a, "GET", "/healthz", "", ""))
        .await
        .expect("liveness answers while 33 requests are in work");
    assert_eq!(healthz.0, 200);
    let (status, _, body) = http(a, "GET", "/readyz", "", "").await;
    assert_eq!(status, 200, "{body}");
    assert!(body.contains("\"in_work\":33"), "{body}");
    assert!(
        metric(a, "gaintune_work_running").await <= 1.0,
        "never more tasks than slots"
    );
    drop(clients);
    drop(long);
    assert!(
        eventually(Duration::from_secs(10), async || {
            metric(a, "gaintune_work_queue_depth").await == 0.0
                && metric(a, "gaintune_work_running").await == 0.0
        })
        .await,
        "queue depth {}",
        metric(a, "gaintune_work_queue_depth").await
    );
    server.stop().await;
}

/// The NDJSON lines of a batch answer.
fn ndjson(body: &str) -> Vec<serde_json::Value> {
    body.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).expect("each line is JSON"))
        .collect()
}

/// The body of a chunked HTTP/1.1 answer, de-chunked.
fn dechunk(body: &str) -> String {
    let mut out = String::new();
    let mut rest = body;
    while let Some((size, after)) = rest.split_once("\r\n") {
        let Ok(n) = usize::from_str_radix(size.trim(), 16) else {
            break;
        };
        if n == 0 || after.len() < n {
            out.push_str(&after[..after.len().min(n)]);
            break;
        }
        out.push_str(&after[..n]);
        rest = after[n..].strip_prefix("\r\n").unwrap_or(&after[n..]);
    }
    out
}

/// Issue #26 item 6: each job of a batch had a single request's work limit, so one
/// batch held a slot for up to 256 × the limit. A batch has one limit that its jobs
/// share: the job it cuts says so, the jobs after it are not run, and the totals say
/// the batch was cut.
#[tokio::test]
async fn a_batch_shares_one_work_limit_and_its_totals_say_it_was_cut() {
    use tower::ServiceExt;
    let router = app_with(ServiceConfig {
        work_time_limit: 1.0,
        ..ServiceConfig::default()
    });
    let job = long_bounds().replacen('{', r#"{"kind": "bounds", "#, 1);
    let body = format!("[{job}, {job}, {job}]");
    let request = axum::http::Request::builder()
        .method("POST")
        .uri("/v1/batch")
        .header("content-type", "application/json")
        .body(axum::body::Body::from(body))
        .expect("request");
    let response = router.oneshot(request).await.expect("answers");
    assert_eq!(response.status(), 200);
    let bytes = axum::body::to_bytes(response.into_body(), usize::MAX)
        .await
        .expect("body");
    let lines = ndjson(&String::from_utf8_lossy(&bytes));
    let (totals, jobs) = lines.split_last().expect("a totals line");
    // The work reported, not a timing of the test: all jobs together within the limit.
    let work: f64 = jobs.iter().filter_map(|j| j["elapsed_s"].as_f64()).sum();
    assert!(
        work <= 1.1,
        "the jobs took {work} s of a 1 s limit: {lines:?}"
    );
    assert_eq!(
        jobs.len(),
        1,
        "the jobs after the cut are not run: {lines:?}"
    );
    assert_eq!(jobs[0]["cut"], true, "{}", jobs[0]);
    assert_eq!(totals["totals"]["cut"], true, "{totals}");
    assert_eq!(totals["totals"]["not_run"], 2, "{totals}");
}

/// Issue #26 smaller item: a batch whose client left stopped, but was not counted in
/// gaintune_work_cancelled_total.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_abandoned_batch_counts_as_cancelled_work() {
    let server = start(ServiceConfig::default()).await;
    let a = server.addr;
    let job = long_bounds().replacen('{', r#"{"kind": "bounds", "#, 1);
    let stream = send_and_hold(a, "/v1/batch", &format!("[{job}, {job}]")).await;
    assert!(
        eventually(Duration::from_secs(5), async || {
            metric(a, "gaintune_work_running").await == 1.0
        })
        .await
    );
    assert_eq!(metric(a, "gaintune_work_cancelled_total").await, 0.0);
    drop(stream);
    assert!(
        eventually(Duration::from_secs(5), async || {
            metric(a, "gaintune_work_running").await == 0.0
                && metric(a, "gaintune_work_cancelled_total").await == 1.0
        })
        .await,
        "cancelled {}",
        metric(a, "gaintune_work_cancelled_total").await
    );
    server.stop().await;
}

/// Issue #26 item 7: a Content-Length above the body limit was read (for up to the
/// body timeout) before the 413; it is refused at once, without reading the body, on
/// the API and on the form.
#[tokio::test]
async fn a_content_length_over_the_limit_is_refused_before_the_body_is_read() {
    let server = start(ServiceConfig {
        body_timeout: Duration::from_secs(600),
        ..ServiceConfig::default()
    })
    .await;
    let a = server.addr;
    let too_long = gaintune::service::MAX_BODY_BYTES + 1;
    for (path, content_type, answer_type) in [
        ("/v1/tune", "application/json", "application/problem+json"),
        ("/", "application/x-www-form-urlencoded", "text/html"),
    ] {
        let mut stream = tokio::net::TcpStream::connect(a).await.expect("connect");
        stream
            .write_all(
                format!(
                    "POST {path} HTTP/1.1\r\nHost: {a}\r\nContent-Type: {content_type}\r\nContent-Length: {too_long}\r\n\r\n{{"
                )
                .as_bytes(),
            )
            .await
            .expect("write");
        let buf = read_all(&mut stream, Duration::from_secs(10)).await;
        let (status, head, body) = split_response(&buf);
        assert_eq!(status, 413, "{path}: {head}");
        assert!(head.contains(answer_type), "{path}: {head}");
        assert!(
            body.contains(&gaintune::service::MAX_BODY_BYTES.to_string()),
            "{path}: the limit is named: {body}"
        );
    }
    server.stop().await;
}

/// Issue #26 item 7: the form's POST had no body timeout: a body that never arrived
/// was answered 503 at the request deadline (120 s), not 408 at the body timeout.
#[tokio::test]
async fn a_form_body_that_never_arrives_is_408_with_the_page() {
    let server = start(ServiceConfig {
        body_timeout: Duration::from_millis(300),
        ..ServiceConfig::default()
    })
    .await;
    let a = server.addr;
    let mut stream = tokio::net::TcpStream::connect(a).await.expect("connect");
    stream
        .write_all(
            format!(
                "POST / HTTP/1.1\r\nHost: {a}\r\nContent-Type: application/x-www-form-urlencoded\r\nContent-Length: 100\r\nConnection: close\r\n\r\nmode=tune"
            )
            .as_bytes(),
        )
        .await
        .expect("write");
    let buf = read_all(&mut stream, Duration::from_secs(10)).await;
    let (status, head, body) = split_response(&buf);
    assert_eq!(status, 408, "{head}");
    assert!(head.contains("text/html"), "{head}");
    assert!(body.contains("<form id=\"form\""), "the page: {body}");
    server.stop().await;
}

/// Issue #26 item 8: at the end of the shutdown grace the requests still running got
/// no answer (the connection was dropped); they get a 503 problem+json.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn work_still_running_at_the_end_of_the_grace_gets_a_503() {
    let server = start_with(
        ServiceConfig::default(),
        ServeOptions {
            shutdown_grace: Duration::from_millis(500),
            ..ServeOptions::default()
        },
    )
    .await;
    let a = server.addr;
    let long = tokio::spawn(async move { http(a, "POST", "/v1/bounds", "", &long_bounds()).await });
    assert!(
        eventually(Duration::from_secs(5), async || {
            metric(a, "gaintune_work_running").await == 1.0
        })
        .await
    );
    tokio::time::timeout(Duration::from_secs(5), server.stop())
        .await
        .expect("serve returned");
    let (status, head, body) = tokio::time::timeout(Duration::from_secs(5), long)
        .await
        .expect("answered")
        .expect("joined");
    assert_eq!(status, 503, "{head}{body}");
    assert!(head.contains("application/problem+json"), "{head}");
    assert!(body.contains("shutting down"), "{body}");
}

/// Issue #26 item 8: a batch running at the end of the grace ends with its totals
/// line, marked cut, instead of a stream that stops mid-way.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_batch_cut_by_shutdown_ends_with_its_totals_marked_cut() {
    let server = start_with(
        ServiceConfig::default(),
        ServeOptions {
            shutdown_grace: Duration::from_millis(500),
            ..ServeOptions::default()
        },
    )
    .await;
    let a = server.addr;
    let job = long_bounds().replacen('{', r#"{"kind": "bounds", "#, 1);
    let mut stream = send_and_hold(a, "/v1/batch", &format!("[{job}, {job}]")).await;
    assert!(
        eventually(Duration::from_secs(5), async || {
            metric(a, "gaintune_work_running").await == 1.0
        })
        .await
    );
    tokio::time::timeout(Duration::from_secs(5), server.stop())
        .await
        .expect("serve returned");
    let buf = read_all(&mut stream, Duration::from_secs(5)).await;
    let (status, _, body) = split_response(&buf);
    assert_eq!(status, 200);
    let lines = ndjson(&dechunk(&body));
    let last = lines.last().expect("lines");
    assert_eq!(last["totals"]["cut"], true, "{lines:?}");
}

/// Issue #26 item 8: /readyz says "stopping" from the shutdown signal on (the
/// listener stays open while work drains, so an orchestrator can see it), and new
/// work is refused with a 503 that tells the client to retry elsewhere.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn readyz_says_stopping_from_the_shutdown_signal_on() {
    let server = start_with(
        ServiceConfig::default(),
        ServeOptions {
            shutdown_grace: Duration::from_secs(3),
            ..ServeOptions::default()
        },
    )
    .await;
    let a = server.addr;
    let long = send_and_hold(a, "/v1/bounds", &long_bounds()).await;
    assert!(
        eventually(Duration::from_secs(5), async || {
            metric(a, "gaintune_work_running").await == 1.0
        })
        .await
    );
    let stopping = tokio::spawn(server.stop());
    assert!(
        eventually(Duration::from_secs(2), async || {
            let (status, _, body) = http(a, "GET", "/readyz", "", "").await;
            status == 503 && body.contains("\"stopping\"")
        })
        .await,
        "readyz: {:?}",
        http(a, "GET", "/readyz", "", "").await
    );
    let (status, head, _) = http(
        a,
        "POST",
        "/v1/bounds",
        "",
        r#"{"robot": {"preset": "pelican"}}"#,
    )
    .await;
    assert_eq!(status, 503, "{head}");
    assert!(head.to_ascii_lowercase().contains("retry-after"), "{head}");
    drop(long);
    tokio::time::timeout(Duration::from_secs(5), stopping)
        .await
        .expect("serve returned once the work was gone")
        .expect("joined");
}

/// Review of issue #26 (a hostile client): a client that sends requests and never
/// reads the answers held its connection for ever (nothing timed out a write that
/// made no progress), so `max_connections` of them locked everyone out. A write that
/// makes no progress for the write timeout closes the connection.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_never_reads_its_answers_is_disconnected() {
    let server = start_with(
        ServiceConfig::default(),
        ServeOptions {
            max_connections: 1,
            header_timeout: Duration::from_millis(500),
            write_timeout: Duration::from_millis(500),
            ..ServeOptions::default()
        },
    )
    .await;
    let a = server.addr;
    // 400 pipelined requests for the 87 kB document, far more than the socket
    // buffers hold, and not a byte read.
    let mut hog = tokio::net::TcpStream::connect(a).await.expect("connect");
    let one = format!("GET /openapi.json HTTP/1.1\r\nHost: {a}\r\n\r\n");
    hog.write_all(one.repeat(400).as_bytes())
        .await
        .expect("write");
    tokio::time::sleep(Duration::from_millis(300)).await;
    let answered =
        tokio::time::timeout(Duration::from_secs(10), http(a, "GET", "/healthz", "", "")).await;
    assert_eq!(
        answered
            .expect("liveness answered once the hog was dropped")
            .0,
        200
    );
    drop(hog);
    server.stop().await;
}
