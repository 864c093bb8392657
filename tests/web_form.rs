//! The web form at `/`, driven through the router without a socket (axum's testing
//! pattern) and once over a real socket to show that cancelling frees the work slot.
//! The browser test (headless Chromium, Playwright) is `tests/browser/form.mjs`,
//! run by `.ci/run`.

use std::time::Duration;

use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use gaintune::service::{ServiceConfig, app, app_with};
use tower::ServiceExt;

mod common;
use common::server::{http, metric, start};

fn fixture(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/tests/fixtures/{name}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("fixture")
}

fn encode(pairs: &[(&str, &str)]) -> String {
    serde_urlencoded::to_string(pairs).expect("encodes")
}

async fn send(
    router: axum::Router,
    method: &str,
    uri: &str,
    body: String,
    extra: &[(&str, &str)],
) -> (StatusCode, String) {
    let mut request = Request::builder()
        .method(method)
        .uri(uri)
        .header(header::CONTENT_TYPE, "application/x-www-form-urlencoded")
        .header(header::HOST, "127.0.0.1:8080");
    for (k, v) in extra {
        request = request.header(*k, *v);
    }
    let response = router
        .oneshot(request.body(Body::from(body)).expect("request"))
        .await
        .expect("response");
    let status = response.status();
    let bytes = axum::body::to_bytes(response.into_body(), 64 << 20)
        .await
        .expect("body");
    (status, String::from_utf8_lossy(&bytes).into_owned())
}

const PELICAN: [(&str, &str); 7] = [
    ("mode", "tune"),
    ("source", "preset"),
    ("preset", "pelican"),
    ("law", "pid_gravity_compensation"),
    ("unit", "rad"),
    ("q_d", "0.5, 0.4"),
    ("u_max", "150, 15"),
];

/// The text inside the element with `id` (up to its first closing tag of `tag`).
fn element<'a>(html: &'a str, tag: &str, id: &str) -> &'a str {
    let start = html
        .find(&format!("id=\"{id}\""))
        .unwrap_or_else(|| panic!("no element {id}"));
    let end = html[start..]
        .find(&format!("</{tag}>"))
        .map_or(html.len(), |e| start + e);
    &html[start..end]
}

#[tokio::test]
async fn the_form_is_served_at_the_root_with_a_label_for_every_input() {
    let (status, html) = send(app(), "GET", "/", String::new(), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert!(html.contains("<form id=\"form\" method=\"post\" action=\"/\""));
    assert!(html.contains("href=\"/docs\""));
    // No asset from elsewhere: no external script, style or image.
    for needle in ["src=\"http", "href=\"http", "url(http", "@import"] {
        assert!(!html.contains(needle), "{needle} in the page");
    }
    // Every text input, select and textarea has a <label for> with its id.
    let mut ids = Vec::new();
    for tag in [
        "<input type=\"text\" id=\"",
        "<select id=\"",
        "<textarea id=\"",
    ] {
        for (i, _) in html.match_indices(tag) {
            let rest = &html[i + tag.len()..];
            ids.push(rest[..rest.find('"').expect("id ends")].to_string());
        }
    }
    assert!(ids.len() >= 20, "{ids:?}");
    for id in ids {
        assert!(
            html.contains(&format!("<label for=\"{id}\"")),
            "no label for {id}"
        );
    }
}

#[tokio::test]
async fn tuning_the_pelican_shows_gains_conditions_exports_and_plots() {
    let (status, html) = send(app(), "POST", "/", encode(&PELICAN), &[]).await;
    assert_eq!(status, StatusCode::OK, "{}", &html[..html.len().min(2000)]);
    assert!(element(&html, "p", "verdict").contains("Certified"));
    let gains = element(&html, "table", "gains");
    assert!(
        gains.contains("joint1") && gains.contains("joint2"),
        "{gains}"
    );
    assert!(gains.contains("K_P") && gains.contains("K_I"), "{gains}");
    let conditions = element(&html, "table", "conditions");
    assert!(
        conditions.matches("aria-label=\"holds\"").count() >= 4,
        "{conditions}"
    );
    assert!(!conditions.contains("aria-label=\"fails\""), "{conditions}");
    for plot in ["plot-q", "plot-u", "plot-v", "plot-front"] {
        assert!(
            element(&html, "figure", plot).contains("<svg"),
            "{plot} has no SVG"
        );
    }
    assert!(html.contains("id=\"export-ros2\""), "ros2_control export");
    assert!(html.contains("id=\"export-mujoco\""), "MuJoCo export");
    assert!(html.contains("input_sha256"));
    // The state for the URL keeps what was typed.
    let query = element(&html, "form", "form");
    let query = &query[query.find("data-query=").expect("query")..];
    assert!(
        query.contains("source=preset") && query.contains("q_d=0.5%2C+0.4"),
        "{query}"
    );
    assert!(
        !query.contains("urdf=") && !query.contains("token="),
        "{query}"
    );
}

#[tokio::test]
async fn a_bad_value_is_shown_by_its_field_and_every_value_is_kept() {
    let mut pairs = PELICAN.to_vec();
    pairs[5] = ("q_d", "0.5, abc");
    pairs.push(("payload_mass", "inf"));
    pairs.push(("settle_within", "2.5"));
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    let q_d = element(&html, "div", "q_d");
    assert!(q_d.contains("value=\"0.5, abc\""), "{q_d}");
    assert!(q_d.contains("aria-invalid=\"true\""), "{q_d}");
    assert!(
        html.contains("id=\"q_d-error\">&#34;abc&#34; is not a number")
            || html.contains("id=\"q_d-error\">&quot;abc&quot; is not a number"),
        "the message"
    );
    assert!(
        html.contains("id=\"payload_mass-error\""),
        "non-finite refused"
    );
    assert!(html.contains("value=\"150, 15\""), "u_max kept");
    assert!(html.contains("value=\"2.5\""), "settle_within kept");
    assert!(!html.contains("id=\"result\""), "nothing was run");
}

#[tokio::test]
async fn an_error_the_contract_finds_is_placed_on_the_field_it_names() {
    // Three targets for a two-joint arm: the contract's pointer is /q_d.
    let mut pairs = PELICAN.to_vec();
    pairs[5] = ("q_d", "0.5, 0.4, 0.3");
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(
        html.contains("id=\"q_d-error\""),
        "{}",
        &html[..3000.min(html.len())]
    );
    assert!(html.contains("value=\"0.5, 0.4, 0.3\""));
}

#[tokio::test]
async fn degrees_are_sent_as_radians_and_shown_converted() {
    let mut pairs = PELICAN.to_vec();
    pairs[4] = ("unit", "deg");
    pairs[5] = ("q_d", "28.6479, 22.9183");
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert!(html.contains("= 0.5000, 0.4000 rad"), "conversion shown");
    assert!(element(&html, "p", "verdict").contains("Certified"));
}

#[tokio::test]
async fn check_mode_lists_the_failing_conditions_and_the_nearest_certified_gains() {
    let pairs = [
        ("mode", "check"),
        ("source", "bounds"),
        ("dof", "2"),
        ("lambda_max", "1.33"),
        ("k_c", "0.7"),
        ("k_g", "75.46"),
        ("law", "saturated_pid"),
        ("q_d", "0.7853981633974483, 1.0471975511965976"),
        ("kp", "500"),
        ("kd", "5, 8"),
        ("ki", "2000, 1500"),
    ];
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert!(element(&html, "p", "verdict").contains("Not certified"));
    assert!(element(&html, "ul", "reasons").contains("kasac.eq34"));
    assert!(element(&html, "table", "conditions").contains("aria-label=\"fails\""));
    assert!(element(&html, "table", "nearest").contains("K_D"));
}

#[tokio::test]
async fn reading_a_urdf_lists_its_tips_and_prefills_the_torque_limits() {
    let pairs = [
        ("source", "urdf"),
        ("action", "read_urdf"),
        ("urdf", &fixture("ur5.urdf")),
        ("q_d", "0"),
    ];
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert!(html.contains("<select id=\"tip\""), "a tip select");
    // Issue #27: the chain rule's tip (the 6 arm joints, ending at the flange frame
    // tool0) is chosen, and every link a chain can end at is offered, not only the
    // leaves (ee_link, and wrist_3_link inside the chain).
    assert!(
        html.contains("<option value=\"tool0\" selected>"),
        "the chain rule's tip"
    );
    assert!(html.contains("<option value=\"ee_link\">"));
    assert!(html.contains("<option value=\"wrist_3_link\">"));
    // ur5.urdf's effort limits: 150 on the three big joints, 28 on the wrist.
    assert!(
        html.contains("value=\"150, 150, 150, 28, 28, 28\""),
        "u_max prefilled"
    );
    assert!(html.contains("URDF read: 6 joints"));
}

#[tokio::test]
async fn a_urdf_is_tuned_from_the_form() {
    let pairs = [
        ("source", "urdf"),
        ("urdf", &fixture("pelican.urdf")),
        ("law", "pid_gravity_compensation"),
        ("q_d", "0.5, 0.4"),
        ("u_max", "150, 15"),
    ];
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert!(
        element(&html, "p", "verdict").contains("Certified"),
        "{}",
        element(&html, "section", "result")
    );
    assert!(html.contains("<figure id=\"plot-q\""));
}

#[tokio::test]
async fn a_non_finite_number_in_an_uploaded_urdf_is_shown_on_the_urdf_field() {
    let urdf = fixture("pelican.urdf").replacen("mass value=\"", "mass value=\"nan", 1);
    let pairs = [
        ("source", "urdf"),
        ("action", "read_urdf"),
        ("urdf", urdf.as_str()),
    ];
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert!(
        html.contains("id=\"urdf-error\""),
        "{}",
        &html[..3000.min(html.len())]
    );
}

#[tokio::test]
async fn a_form_posted_from_another_site_is_refused() {
    for extra in [
        [("origin", "http://evil.example")],
        [("sec-fetch-site", "cross-site")],
    ] {
        let (status, html) = send(app(), "POST", "/", encode(&PELICAN), &extra).await;
        assert_eq!(status, StatusCode::FORBIDDEN, "{extra:?}");
        assert!(html.contains("another site"));
    }
    let same = [("origin", "http://127.0.0.1:8080")];
    let (status, _) = send(app(), "POST", "/", encode(&PELICAN), &same).await;
    assert_eq!(status, StatusCode::OK);
}

#[tokio::test]
async fn with_a_token_the_page_is_public_and_its_post_needs_the_token() {
    let config = || ServiceConfig {
        token: Some("s3cret".into()),
        ..ServiceConfig::default()
    };
    let (status, html) = send(app_with(config()), "GET", "/", String::new(), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert!(html.contains("id=\"token\""), "a token field");
    let (status, html) = send(app_with(config()), "POST", "/", encode(&PELICAN), &[]).await;
    assert_eq!(status, StatusCode::UNAUTHORIZED);
    assert!(html.contains("id=\"token-error\""));
    assert!(html.contains("value=\"150, 15\""), "values kept");
    let mut pairs = PELICAN.to_vec();
    pairs.push(("token", "s3cret"));
    let (status, html) = send(app_with(config()), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert!(!html.contains("s3cret"), "the token is never echoed");
    let header = [("authorization", "Bearer s3cret")];
    let (status, _) = send(app_with(config()), "POST", "/", encode(&PELICAN), &header).await;
    assert_eq!(status, StatusCode::OK);
}

#[tokio::test]
async fn the_url_state_prefills_the_form() {
    let (status, html) = send(
        app(),
        "GET",
        "/?source=bounds&law=saturated_pid&q_d=1%2C2&kp=321",
        String::new(),
        &[],
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    assert!(html.contains("value=\"1,2\"") && html.contains("value=\"321\""));
    assert!(html.contains("value=\"bounds\" checked"));
    assert!(html.contains("data-restore=\"0\""));
}

/// A client that leaves while its URDF tune waits or runs frees the slot: the work is
/// cancelled, and the next request is served.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cancelled_form_request_frees_its_work_slot() {
    let server = start(ServiceConfig {
        max_concurrent: 1,
        ..ServiceConfig::default()
    })
    .await;
    let addr = server.addr;
    let body = encode(&[
        ("source", "urdf"),
        ("urdf", &fixture("ur5.urdf")),
        ("tip", "tool0"),
        ("law", "pid_gravity_compensation"),
        ("q_d", "0.3, -0.5, 0.6, -0.4, 0.5, 0.2"),
        ("u_max", "150, 150, 150, 28, 28, 28"),
    ]);
    // Send the slow request and drop the connection after a moment.
    let slow = tokio::spawn(async move {
        use tokio::io::AsyncWriteExt;
        let mut s = tokio::net::TcpStream::connect(addr).await.expect("connect");
        let head = format!(
            "POST / HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/x-www-form-urlencoded\r\nContent-Length: {}\r\n\r\n",
            body.len()
        );
        s.write_all(head.as_bytes()).await.expect("head");
        s.write_all(body.as_bytes()).await.expect("body");
        tokio::time::sleep(Duration::from_millis(800)).await;
        drop(s);
    });
    slow.await.expect("client");
    let mut cancelled = false;
    for _ in 0..100 {
        if metric(addr, "gaintune_work_cancelled_total").await >= 1.0
            && metric(addr, "gaintune_work_queue_depth").await == 0.0
        {
            cancelled = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert!(
        cancelled,
        "cancelled {} queue {} running {}",
        metric(addr, "gaintune_work_cancelled_total").await,
        metric(addr, "gaintune_work_queue_depth").await,
        metric(addr, "gaintune_work_running").await
    );
    let (status, _, _) = http(
        addr,
        "POST",
        "/v1/tune",
        "Content-Type: application/json\r\n",
        r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}}, "controller": {"kp": 500}, "q_d": [0.7, 1.0]}"#,
    )
    .await;
    assert_eq!(status, 200);
}

/// Review of #14: gains typed as one number are every joint's, in the checked table.
#[tokio::test]
async fn check_mode_shows_gains_typed_as_one_number_on_every_joint() {
    let pairs = [
        ("mode", "check"),
        ("source", "preset"),
        ("preset", "pelican"),
        ("law", "pid_gravity_compensation"),
        ("q_d", "0.5, 0.4"),
        ("u_max", "150, 15"),
        ("kp", "500"),
        ("kd", "50"),
        ("ki", "1, 2"),
    ];
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK);
    let gains = element(&html, "table", "gains");
    assert!(
        gains.contains("K_P") && gains.contains("K_D") && gains.contains("K_I"),
        "{gains}"
    );
    assert_eq!(gains.matches(">500.0000<").count(), 2, "{gains}");
    assert_eq!(gains.matches(">50.0000<").count(), 2, "{gains}");
}

/// Review of #14: Read URDF keeps torque limits the engineer typed.
#[tokio::test]
async fn reading_a_urdf_keeps_typed_torque_limits() {
    let pairs = [
        ("source", "urdf"),
        ("action", "read_urdf"),
        ("urdf", &fixture("ur5.urdf")),
        ("u_max", "7, 8, 9, 1, 2, 3"),
    ];
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert!(html.contains("value=\"7, 8, 9, 1, 2, 3\""));
    assert!(html.contains("your torque limits are kept"));
}

/// Review of #14: a browser's own Sec-Fetch-Site wins over a Host a proxy rewrote,
/// and an Origin equal to the Host is the same origin.
#[tokio::test]
async fn same_origin_behind_a_proxy_or_in_another_case_is_accepted() {
    let proxied = [
        ("origin", "https://gaintune.example"),
        ("sec-fetch-site", "same-origin"),
    ];
    let (status, _) = send(app(), "POST", "/", encode(&PELICAN), &proxied).await;
    assert_eq!(status, StatusCode::OK);
    let cased = [("origin", "http://127.0.0.1:8080")];
    let (status, _) = send(app(), "POST", "/", encode(&PELICAN), &cased).await;
    assert_eq!(status, StatusCode::OK);
    let same_site = [("sec-fetch-site", "same-site")];
    let (status, _) = send(app(), "POST", "/", encode(&PELICAN), &same_site).await;
    assert_eq!(status, StatusCode::FORBIDDEN);
}

/// Issue #15 on the form: a decentralised PID on the Stanford arm, the pole searched,
/// shows its schedules, Sec. 5's quantities and the tracking plots, never certified.
#[tokio::test]
async fn the_form_tunes_a_decentralised_regulator() {
    let pairs = [
        ("mode", "tune"),
        ("source", "preset"),
        ("preset", "stanford_arm_3"),
        ("law", "decentralised_pid"),
        ("q0", "0, 0, 0.5"),
        ("q_d", "1, 1, 1"),
        ("delta", "0.01"),
    ];
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK, "{}", &html[..html.len().min(3000)]);
    assert!(element(&html, "p", "verdict").contains("Not certified"));
    assert!(element(&html, "ul", "reasons").contains("bestaoui.no_certificate"));
    let gains = element(&html, "table", "gains");
    assert!(
        gains.contains("K_p (τ = 0)") && gains.contains("joint3"),
        "{gains}"
    );
    assert!(html.contains("What Bestaoui"));
    for plot in ["plot-q", "plot-u", "plot-e", "plot-front"] {
        assert!(element(&html, "figure", plot).contains("<svg"), "{plot}");
    }
    // The Δ search shows its table.
    let mut searched = pairs.to_vec();
    searched.push(("pole", "-30"));
    searched.push(("delta_tolerance", "0.1"));
    let (status, html) = send(app(), "POST", "/", encode(&searched), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert!(
        html.contains("Δ search") && html.contains("(chosen)"),
        "Δ search table"
    );
    // A positive pole is refused by its field.
    let mut bad = pairs.to_vec();
    bad.push(("pole", "30"));
    let (status, html) = send(app(), "POST", "/", encode(&bad), &[]).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(html.contains("id=\"pole-error\""));
}

#[tokio::test]
async fn the_form_tunes_and_checks_the_task_space_pid() {
    let pairs = [
        ("mode", "tune"),
        ("source", "preset"),
        ("preset", "pelican"),
        ("law", "task_space_pid"),
        ("q0", "0.3, 0.5"),
        ("y_d", "0.3, 0.2"),
        ("task_axes", "x, y"),
        ("u_max", "150, 15"),
    ];
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK, "{}", &html[..html.len().min(3000)]);
    assert!(element(&html, "p", "verdict").contains("Not certified"));
    assert!(element(&html, "ul", "reasons").contains("task_space.no_certificate"));
    let gains = element(&html, "table", "gains");
    assert!(
        gains.contains("task axis x") && gains.contains("joint2") && gains.contains("B (kp)"),
        "{gains}"
    );
    assert!(html.contains("What Arimoto–Miyazaki"));
    assert!(html.contains("Bandwidths tried"));
    let conditions = element(&html, "table", "conditions");
    assert!(
        conditions.contains("task_space.alpha_interval"),
        "{conditions}"
    );
    for plot in ["plot-q", "plot-u", "plot-e", "plot-v"] {
        assert!(element(&html, "figure", plot).contains("<svg"), "{plot}");
    }
    // Check mode with typed gains; a bad target lands on its field.
    let mut check = pairs.to_vec();
    check[0] = ("mode", "check");
    check.extend([("kd", "2, 1"), ("kp", "300"), ("ki", "900")]);
    let (status, html) = send(app(), "POST", "/", encode(&check), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert!(
        element(&html, "ul", "reasons").contains("task_space.alpha_interval"),
        "the failing condition is a reason"
    );
    let mut bad = pairs.to_vec();
    bad[5] = ("y_d", "0.3, 0.2, 0.1");
    let (status, html) = send(app(), "POST", "/", encode(&bad), &[]).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(html.contains("id=\"y_d-error\""));
    assert!(html.contains("value=\"0.3, 0.2, 0.1\""));
}

/// Regression (probe): in degrees, the Stanford arm's prismatic third joint (0.6 m)
/// was scaled like an angle to 0.0105 and refused as outside its limits; it stays in
/// metres.
#[tokio::test]
async fn degrees_leave_a_prismatic_joint_in_metres() {
    let pairs = [
        ("mode", "check"),
        ("source", "preset"),
        ("preset", "stanford_arm_3"),
        ("law", "pd_gravity_compensation"),
        ("unit", "deg"),
        ("q0", "0, 30, 0.6"),
        ("q_d", "10, 20, 0.8"),
        ("kp", "100"),
        ("kd", "10"),
    ];
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK, "{}", &html[..html.len().min(3000)]);
    assert!(
        !html.contains("outside its limits"),
        "the metre entries were scaled"
    );
}

/// A full work queue answers the form with the page itself (503, Retry-After): the
/// values are kept and the reason is shown, so a browser without JavaScript does not
/// lose the form to a problem+json document (issue #14's note left this open).
#[tokio::test]
async fn a_full_queue_answers_with_the_page_and_keeps_the_values() {
    let router = app_with(ServiceConfig {
        max_concurrent: 0,
        max_queue: 0,
        ..ServiceConfig::default()
    });
    let (status, html) = send(router, "POST", "/", encode(&PELICAN), &[]).await;
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE);
    assert!(html.contains("<form id=\"form\""), "the page, not JSON");
    assert!(html.contains("the server is busy"), "the reason");
    assert!(html.contains("value=\"0.5, 0.4\""), "q_d kept");
    assert!(html.contains("value=\"150, 15\""), "u_max kept");
    assert!(!html.contains("id=\"result\""), "nothing was run");
}

// ------------------------------------------------------------------ issue #26

/// Issue #26 item 5: the form's Read URDF parsed the document inline on the async
/// runtime (0.33 s for a 1,000-link URDF), outside the work slots; it now waits for
/// a slot like a submission, so a full queue answers it with the page.
#[tokio::test]
async fn reading_a_urdf_goes_through_the_work_slots() {
    let router = app_with(ServiceConfig {
        max_concurrent: 0,
        max_queue: 0,
        ..ServiceConfig::default()
    });
    let pairs = [
        ("source", "urdf"),
        ("action", "read_urdf"),
        ("urdf", &fixture("ur5.urdf")),
    ];
    let (status, html) = send(router, "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE);
    assert!(html.contains("the server is busy"), "the reason");
    assert!(!html.contains("URDF read:"), "nothing was run");
}

/// Issue #26: the form's errors for a body over the limit or not UTF-8 came back as
/// text/plain, losing the page; they are the page, with the reason.
#[tokio::test]
async fn form_errors_over_the_limit_or_not_utf8_are_the_page() {
    let huge = format!(
        "mode=tune&q_d={}",
        "1".repeat(gaintune::service::MAX_BODY_BYTES)
    );
    let (status, html) = send(app(), "POST", "/", huge, &[]).await;
    assert_eq!(status, StatusCode::PAYLOAD_TOO_LARGE);
    assert!(html.contains("<form id=\"form\""), "the page");
    assert!(
        html.contains(&gaintune::service::MAX_BODY_BYTES.to_string()),
        "the limit is named"
    );
    let request = Request::builder()
        .method("POST")
        .uri("/")
        .header(header::CONTENT_TYPE, "application/x-www-form-urlencoded")
        .body(Body::from(vec![b'm', b'=', 0xff, 0xfe]))
        .expect("request");
    let response = app().oneshot(request).await.expect("response");
    assert_eq!(response.status(), StatusCode::BAD_REQUEST);
    assert!(
        response.headers()[header::CONTENT_TYPE]
            .to_str()
            .is_ok_and(|t| t.starts_with("text/html")),
        "{:?}",
        response.headers()
    );
    let bytes = axum::body::to_bytes(response.into_body(), 64 << 20)
        .await
        .expect("body");
    let html = String::from_utf8_lossy(&bytes);
    assert!(html.contains("<form id=\"form\""), "the page");
    assert!(html.contains("UTF-8"), "the reason");
}

/// Issue #26: the largest URDF the contract accepts, percent-encoded into the form
/// (three bytes per byte at most), fits the body limit and is read.
#[tokio::test]
async fn the_largest_urdf_is_read_from_the_form() {
    let urdf = common::padded_pelican_urdf(gaintune::model::urdf::MAX_URDF_BYTES);
    let body = encode(&[("source", "urdf"), ("action", "read_urdf"), ("urdf", &urdf)]);
    assert!(
        body.len() <= gaintune::service::MAX_BODY_BYTES,
        "{}",
        body.len()
    );
    let (status, html) = send(app(), "POST", "/", body, &[]).await;
    assert_eq!(status, StatusCode::OK, "{}", &html[..html.len().min(3000)]);
    assert!(html.contains("URDF read:"), "read");
}

/// Issue #26: the form's `Authorization: bearer …` (lower case) was refused.
#[tokio::test]
async fn the_form_accepts_a_bearer_scheme_in_any_case() {
    let router = app_with(ServiceConfig {
        token: Some("s3cret".into()),
        ..ServiceConfig::default()
    });
    let header = [("authorization", "bearer s3cret")];
    let (status, _) = send(router, "POST", "/", encode(&PELICAN), &header).await;
    assert_eq!(status, StatusCode::OK);
}

/// Issue #26: a form submission past the request's deadline was answered with the
/// API's problem+json, which a browser without JavaScript shows as raw JSON instead
/// of the form; it is the page, with the reason.
#[tokio::test]
async fn a_form_past_its_deadline_is_answered_with_the_page() {
    let router = app_with(ServiceConfig {
        request_timeout: Duration::from_millis(100),
        ..ServiceConfig::default()
    });
    let pairs = [
        ("source", "urdf"),
        ("urdf", &fixture("ur5.urdf")),
        ("tip", "tool0"),
        ("law", "pid_gravity_compensation"),
        ("q_d", "0.3, -0.5, 0.6, -0.4, 0.5, 0.2"),
        ("u_max", "150, 150, 150, 28, 28, 28"),
    ];
    let (status, html) = send(router, "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE);
    assert!(html.contains("<form id=\"form\""), "the page: {html}");
    assert!(html.contains("deadline"), "the reason");
}
