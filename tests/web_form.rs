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

// ------------------------------------------------------------------ issue #27

fn corpus_panda() -> String {
    fixture("urdf_corpus/example-robot-data/panda_description/panda.urdf")
}

/// The value of the hidden (or any) input `name` in a page.
fn input_value(html: &str, name: &str) -> Option<String> {
    let at = html.find(&format!("name=\"{name}\""))?;
    let tag_start = html[..at].rfind('<')?;
    let tag = &html[tag_start..tag_start + html[tag_start..].find('>')?];
    let v = &tag[tag.find("value=\"")? + 7..];
    Some(
        v[..v.find('"')?]
            .replace("&#34;", "\"")
            .replace("&quot;", "\"")
            .replace("&#39;", "'")
            .replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&amp;", "&"),
    )
}

/// Issue #27: Read URDF on the Panda offers every link a chain can end at (not only
/// the leaves), selects the chain rule's tip (the 7 arm joints, not a finger), says
/// how it was chosen and which joints it has, shows the URDF reading's notes, and
/// takes the torque limits from the chain's effort limits.
#[tokio::test]
async fn reading_the_panda_offers_every_link_and_takes_its_seven_arm_joints() {
    let pairs = [
        ("source", "urdf"),
        ("action", "read_urdf"),
        ("urdf", &corpus_panda()),
    ];
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK, "{}", &html[..html.len().min(3000)]);
    let select = element(&html, "select", "tip");
    assert!(
        select.contains(
            "<option value=\"panda_link7\" selected>panda_link7: 7 joints (chain rule)</option>"
        ),
        "{select}"
    );
    for link in [
        "panda_link8",
        "panda_hand",
        "panda_hand_tcp",
        "panda_link3",
        "panda_leftfinger",
    ] {
        assert!(
            select.contains(&format!("<option value=\"{link}\">")),
            "{link}: {select}"
        );
    }
    let messages = element(&html, "div", "messages");
    assert!(messages.contains("7 joints"), "{messages}");
    assert!(
        messages.contains("panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7"),
        "{messages}"
    );
    assert!(!messages.contains("finger_joint"), "{messages}");
    assert!(messages.contains("chosen by the chain rule"), "{messages}");
    // The reading's note (the document's xmlns attribute is dropped as urdfdom does).
    assert!(messages.contains("other namespaces"), "{messages}");
    assert!(
        html.contains("value=\"87, 87, 87, 87, 12, 12, 12\""),
        "u_max prefilled"
    );
}

/// Issue #27: a tip the engineer chose before is kept when the URDF has it; one it
/// does not have is named, and the chain rule's tip is taken in its place (it used
/// to be replaced without a word).
#[tokio::test]
async fn a_chosen_tip_is_kept_and_an_unknown_one_is_named() {
    let urdf = corpus_panda();
    let pairs = [
        ("source", "urdf"),
        ("action", "read_urdf"),
        ("urdf", urdf.as_str()),
        ("tip", "panda_hand"),
    ];
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert!(
        element(&html, "select", "tip").contains("<option value=\"panda_hand\" selected>"),
        "kept"
    );
    assert!(element(&html, "div", "messages").contains("your tip panda_hand"));
    let pairs = [
        ("source", "urdf"),
        ("action", "read_urdf"),
        ("urdf", urdf.as_str()),
        ("tip", "panda_link9"),
    ];
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert!(element(&html, "select", "tip").contains("<option value=\"panda_link7\" selected>"));
    let messages = element(&html, "div", "messages");
    assert!(
        messages.contains("panda_link9 is not a link of this URDF"),
        "{messages}"
    );
}

/// Issue #27: switching the robot from a preset to a URDF kept the preset's target,
/// start and torque limits (the Pelican's two joints for a seven-joint Panda); the
/// values the page showed for the preset are cleared, what was typed for the URDF is
/// kept, and the page says so. This is the form as a browser without JavaScript
/// sends it: the page carries which robot its values were for.
#[tokio::test]
async fn switching_from_a_preset_to_a_urdf_clears_the_presets_targets_and_limits() {
    let (status, page) = send(
        app(),
        "GET",
        "/?source=preset&preset=pelican&q_d=0.5%2C+0.4&q0=0.1%2C+0.1&u_max=150%2C+15",
        String::new(),
        &[],
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    let hidden: Vec<(String, String)> = ["values_for", "shown_q_d", "shown_q0", "shown_u_max"]
        .iter()
        .map(|n| {
            (
                n.to_string(),
                input_value(&page, n).unwrap_or_else(|| panic!("hidden field {n}")),
            )
        })
        .collect();
    assert_eq!(hidden[0].1, "preset:pelican");
    let urdf = corpus_panda();
    let mut pairs: Vec<(&str, &str)> = vec![
        ("source", "urdf"),
        ("action", "read_urdf"),
        ("urdf", urdf.as_str()),
        ("q_d", "0.5, 0.4"),
        ("q0", "0.1, 0.1"),
        ("u_max", "150, 15"),
    ];
    pairs.extend(hidden.iter().map(|(k, v)| (k.as_str(), v.as_str())));
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(
        input_value(&html, "q_d").as_deref(),
        Some(""),
        "q_d cleared"
    );
    assert_eq!(input_value(&html, "q0").as_deref(), Some(""), "q0 cleared");
    assert_eq!(
        input_value(&html, "u_max").as_deref(),
        Some("87, 87, 87, 87, 12, 12, 12"),
        "u_max from the URDF's effort limits"
    );
    let messages = element(&html, "div", "messages");
    assert!(
        messages.contains("belong to the preset pelican"),
        "{messages}"
    );
    // The page's values are now the URDF's.
    assert_eq!(input_value(&html, "values_for").as_deref(), Some("urdf"));
    // A target typed for the URDF (changed from what the preset's page showed) is kept.
    let mut pairs: Vec<(&str, &str)> = vec![
        ("source", "urdf"),
        ("action", "read_urdf"),
        ("urdf", urdf.as_str()),
        ("q_d", "0.1, 0.2, 0.3, -2, 0, 1.5, 0.7"),
        ("q0", "0.1, 0.1"),
        ("u_max", "150, 15"),
    ];
    pairs.extend(hidden.iter().map(|(k, v)| (k.as_str(), v.as_str())));
    let (_, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(
        input_value(&html, "q_d").as_deref(),
        Some("0.1, 0.2, 0.3, -2, 0, 1.5, 0.7"),
        "typed for the URDF"
    );
    assert_eq!(
        input_value(&html, "q0").as_deref(),
        Some(""),
        "the preset's q0 cleared"
    );
    // Running (not only Read URDF) clears them too: the target is then required.
    let mut pairs: Vec<(&str, &str)> = vec![
        ("source", "urdf"),
        ("urdf", urdf.as_str()),
        ("bounds_method", "sampled"),
        ("q_d", "0.5, 0.4"),
        ("u_max", "150, 15"),
    ];
    pairs.extend(hidden.iter().map(|(k, v)| (k.as_str(), v.as_str())));
    let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(html.contains("id=\"q_d-error\""), "the target is required");
    assert!(element(&html, "div", "messages").contains("belong to the preset pelican"));
}

/// The Panda of the corpus tuned from the form on sampled bounds (a few seconds),
/// shared by the plot tests below.
async fn panda_result() -> &'static str {
    static PAGE: tokio::sync::OnceCell<String> = tokio::sync::OnceCell::const_new();
    PAGE.get_or_init(|| async {
        let pairs = [
            ("source", "urdf"),
            ("urdf", &corpus_panda()),
            ("bounds_method", "sampled"),
            ("law", "pid_gravity_compensation"),
            ("q0", "0, -0.785, 0, -2.356, 0, 1.571, 0.785"),
            ("q_d", "0.2, -0.6, 0.2, -2.1, 0.2, 1.8, 0.9"),
            ("u_max", "87, 87, 87, 87, 12, 12, 12"),
        ];
        let (status, html) = send(app(), "POST", "/", encode(&pairs), &[]).await;
        assert_eq!(status, StatusCode::OK, "{}", &html[..html.len().min(3000)]);
        html
    })
    .await
}

/// Issue #27: the result page names the chain it used, its tip, how the tip was
/// chosen (`bounds.detail.tip_chosen_by`) and the URDF reading's notes.
#[tokio::test]
async fn the_result_names_the_chain_its_tip_and_how_it_was_chosen() {
    let html = panda_result().await;
    let chain = element(html, "section", "chain");
    assert!(chain.contains("panda_link7"), "{chain}");
    assert!(chain.contains("chain rule"), "{chain}");
    for j in 1..=7 {
        assert!(chain.contains(&format!("panda_joint{j}")), "{chain}");
    }
    assert!(!chain.contains("finger_joint"), "{chain}");
    // The other chain ends `bounds.detail.other_tips` names (the finger's chain).
    assert!(chain.contains("panda_leftfinger"), "other tips: {chain}");
    assert!(
        chain.contains("other namespaces"),
        "the reading's note: {chain}"
    );
}

/// One element of an SVG: its name, attributes, text, the classes of its
/// ancestors (innermost last) and its parent's index.
#[derive(Debug)]
struct SvgElement {
    name: String,
    attrs: std::collections::HashMap<String, String>,
    text: String,
    ancestors: Vec<String>,
    parent: Option<usize>,
}

impl SvgElement {
    fn attr(&self, k: &str) -> Option<&str> {
        self.attrs.get(k).map(String::as_str)
    }
    fn num(&self, k: &str) -> f64 {
        self.attr(k)
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("{k} of {self:?}"))
    }
    fn class(&self) -> &str {
        self.attr("class").unwrap_or("")
    }
    fn within(&self, class: &str) -> bool {
        self.ancestors
            .iter()
            .any(|c| c.split_whitespace().any(|x| x == class))
    }
}

/// The SVG of figure `id`, parsed (a well-formed XML document, or the test fails).
fn svg_of(html: &str, id: &str) -> (String, Vec<SvgElement>) {
    let figure = element(html, "figure", id);
    let svg = &figure[figure
        .find("<svg")
        .unwrap_or_else(|| panic!("{id} has no SVG"))..];
    let svg = &svg[..svg.find("</svg>").expect("svg ends") + 6];
    let mut reader = quick_xml::Reader::from_str(svg);
    let mut out: Vec<SvgElement> = Vec::new();
    let mut stack: Vec<(usize, String)> = Vec::new();
    let element_of = |e: &quick_xml::events::BytesStart, stack: &[(usize, String)]| SvgElement {
        name: String::from_utf8_lossy(e.name().as_ref()).into_owned(),
        attrs: e
            .attributes()
            .map(|a| {
                let a = a.expect("attribute");
                (
                    String::from_utf8_lossy(a.key.as_ref()).into_owned(),
                    a.unescape_value().expect("value").into_owned(),
                )
            })
            .collect(),
        text: String::new(),
        ancestors: stack.iter().map(|(_, c)| c.clone()).collect(),
        parent: stack.last().map(|(i, _)| *i),
    };
    loop {
        match reader.read_event().expect("well-formed SVG") {
            quick_xml::events::Event::Start(e) => {
                let el = element_of(&e, &stack);
                let class = el.class().to_string();
                out.push(el);
                stack.push((out.len() - 1, class));
            }
            quick_xml::events::Event::Empty(e) => out.push(element_of(&e, &stack)),
            quick_xml::events::Event::Text(t) => {
                if let Some((i, _)) = stack.last() {
                    out[*i].text.push_str(&t.decode().expect("text"));
                }
            }
            quick_xml::events::Event::GeneralRef(g) => {
                if let Some((i, _)) = stack.last() {
                    let c = match g.as_ref() {
                        b"amp" => "&",
                        b"lt" => "<",
                        b"gt" => ">",
                        b"quot" => "\"",
                        _ => "'",
                    };
                    out[*i].text.push_str(c);
                }
            }
            quick_xml::events::Event::End(_) => {
                stack.pop();
            }
            quick_xml::events::Event::Eof => break,
            _ => {}
        }
    }
    (svg.to_string(), out)
}

/// The groups `<g class="{class}">` of a plot (plotters draws each part, the page
/// groups them) with the elements in each.
fn groups<'a>(svg: &'a [SvgElement], class: &str) -> Vec<(&'a SvgElement, Vec<&'a SvgElement>)> {
    svg.iter()
        .enumerate()
        .filter(|(_, e)| e.name == "g" && e.class() == class)
        .map(|(i, g)| (g, svg.iter().filter(|e| e.parent == Some(i)).collect()))
        .collect()
}

/// The plot area's rectangle: (x0, y0, x1, y1).
fn plot_area(svg: &[SvgElement]) -> (f64, f64, f64, f64) {
    let r = svg
        .iter()
        .find(|e| e.name == "rect" && e.within("plot-area"))
        .expect("a plot-area rectangle");
    let (x, y) = (r.num("x"), r.num("y"));
    (x, y, x + r.num("width"), y + r.num("height"))
}

/// Issue #27: with 7 joints the legend (14 entries inside the upper right corner)
/// covered the data; it is a column outside the plot area, in every plot.
#[tokio::test]
async fn plots_keep_the_legend_outside_the_data() {
    let html = panda_result().await;
    // (The Panda's PID with gravity compensation has no V(t) in its answer.)
    for id in ["plot-q", "plot-u", "plot-q-full", "plot-u-full"] {
        let (_, svg) = svg_of(html, id);
        let (x0, y0, x1, y1) = plot_area(&svg);
        let legend: Vec<&SvgElement> = svg
            .iter()
            .filter(|e| e.within("legend") && e.name == "text")
            .collect();
        assert!(!legend.is_empty(), "{id} has a legend");
        for t in legend {
            let (x, y) = (t.num("x"), t.num("y"));
            assert!(
                x > x1 || y > y1 || x < x0 || y < y0,
                "{id}: legend text {:?} at ({x}, {y}) inside the plot area {:?}",
                t.text,
                (x0, y0, x1, y1)
            );
        }
    }
}

/// Issue #27: with seven joints the palette of six gave joint 7 joint 1's colour.
/// Each joint has one colour of its own, the same in every plot; its response is one
/// solid line, its target a dashed one (plotters' `DashedLineSeries`: short
/// segments with gaps) in the same colour.
#[tokio::test]
async fn targets_are_dashed_and_responses_solid_in_one_colour_per_joint() {
    let html = panda_result().await;
    let (_, q) = svg_of(html, "plot-q");
    let (_, u) = svg_of(html, "plot-u");
    // Per joint: the group's polylines' colours and how many there are.
    let lines = |svg: &[SvgElement], class: &str| -> Vec<(String, Vec<String>)> {
        groups(svg, class)
            .into_iter()
            .map(|(g, children)| {
                (
                    g.attr("data-joint").unwrap_or_default().to_string(),
                    children
                        .iter()
                        .filter(|e| e.name == "polyline")
                        .map(|e| e.attr("stroke").unwrap_or_default().to_string())
                        .collect(),
                )
            })
            .collect()
    };
    let actual = lines(&q, "actual");
    let target = lines(&q, "target");
    let torque = lines(&u, "actual");
    assert_eq!(actual.len(), 7, "{actual:?}");
    assert_eq!(target.len(), 7, "{target:?}");
    assert_eq!(torque.len(), 7, "{torque:?}");
    let mut colours: Vec<&str> = actual.iter().map(|a| a.1[0].as_str()).collect();
    colours.sort_unstable();
    colours.dedup();
    assert_eq!(colours.len(), 7, "seven colours: {actual:?}");
    for j in 0..7 {
        let name = format!("panda_joint{}", j + 1);
        let find = |v: &[(String, Vec<String>)]| {
            v.iter()
                .find(|l| l.0 == name)
                .map(|l| l.1.clone())
                .unwrap_or_else(|| panic!("{name} in {v:?}"))
        };
        let (a, t, u) = (find(&actual), find(&target), find(&torque));
        assert_eq!((a.len(), u.len()), (1, 1), "{name}: responses solid");
        assert!(t.len() >= 10, "{name}: the target dashed: {t:?}");
        assert!(
            t.iter().all(|c| *c == a[0]),
            "{name}: target in the response's colour"
        );
        assert_eq!(a[0], u[0], "{name}: the same colour in the torque plot");
    }
}

/// Issue #27: seven ±u_max lines in seven colours, four of them at 87 N m, hid each
/// other; there is one line per distinct limit, labelled with the joints it is for.
#[tokio::test]
async fn identical_torque_limits_are_one_line_labelled_with_their_joints() {
    let html = panda_result().await;
    let (_, u) = svg_of(html, "plot-u");
    let mut limits: Vec<(f64, String)> = groups(&u, "limit")
        .iter()
        .map(|(g, _)| {
            (
                g.attr("data-value")
                    .and_then(|v| v.parse().ok())
                    .expect("value"),
                g.attr("data-joints").unwrap_or_default().to_string(),
            )
        })
        .collect();
    limits.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert_eq!(
        limits,
        [
            (
                -87.0,
                "panda_joint1 panda_joint2 panda_joint3 panda_joint4".to_string()
            ),
            (-12.0, "panda_joint5 panda_joint6 panda_joint7".to_string()),
            (12.0, "panda_joint5 panda_joint6 panda_joint7".to_string()),
            (
                87.0,
                "panda_joint1 panda_joint2 panda_joint3 panda_joint4".to_string()
            ),
        ]
    );
    let legend: String = u
        .iter()
        .filter(|e| e.within("legend") && e.name == "text")
        .map(|e| e.text.clone())
        .collect::<Vec<_>>()
        .join(" ");
    assert!(legend.contains("±87 N m"), "{legend}");
    assert!(legend.contains("±12 N m"), "{legend}");
    // Each limit line is labelled with its value where it ends, right of the data,
    // and no label is drawn over another.
    let (_, _, x1, _) = plot_area(&u);
    let mut labels: Vec<(f64, String)> = groups(&u, "limit")
        .iter()
        .flat_map(|(_, children)| children.iter().filter(|e| e.name == "text"))
        .map(|e| {
            assert!(e.num("x") > x1, "{e:?} right of the plot area ({x1})");
            (e.num("y"), e.text.trim().to_string())
        })
        .collect();
    labels.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert_eq!(
        labels.iter().map(|l| l.1.as_str()).collect::<Vec<_>>(),
        ["+87", "+12", "−12", "−87"],
        "{labels:?}"
    );
    assert!(
        labels.windows(2).all(|w| w[1].0 - w[0].0 >= 12.0),
        "{labels:?}"
    );
}

/// Issue #27: the time axis ran over the whole 6 s run while the transient sat in its
/// first half second; it ends a few settling times in (where every joint is in its
/// band), and the whole run is still on the page.
#[tokio::test]
async fn the_time_axis_shows_the_transient_and_the_whole_run_is_kept() {
    let html = panda_result().await;
    let range = |id: &str| -> (f64, f64) {
        let (svg, _) = svg_of(html, id);
        let at = svg.find("data-x-range=\"").expect("data-x-range") + 14;
        let r: Vec<f64> = svg[at..at + svg[at..].find('"').expect("ends")]
            .split_whitespace()
            .map(|x| x.parse().expect("number"))
            .collect();
        (r[0], r[1])
    };
    // The Panda's proposed gains settle by about 1.05 s of the 6 s run (with the
    // torque headroom kept, issue #28); the window is a few settling times, shorter
    // than the run.
    let (lo, hi) = range("plot-q");
    assert_eq!(lo, 0.0);
    assert!((1.0..6.0).contains(&hi), "the transient: 0 to {hi} s");
    assert_eq!(
        range("plot-u"),
        (lo, hi),
        "the torque plot shows the same window"
    );
    assert_eq!(range("plot-q-full"), (0.0, 6.0), "the whole run");
    assert_eq!(range("plot-u-full"), (0.0, 6.0), "the whole run");
    // The slowest settling time is marked.
    let (_, q) = svg_of(html, "plot-q");
    assert!(
        !groups(&q, "settled").is_empty(),
        "the settling time is marked"
    );
}

/// Issue #27: the SVGs were 640 px wide whatever the page; they scale to its width.
#[tokio::test]
async fn plots_scale_to_the_page_width() {
    let html = panda_result().await;
    for id in ["plot-q", "plot-u", "plot-v", "plot-front"] {
        if !html.contains(&format!("id=\"{id}\"")) {
            continue;
        }
        let (svg, _) = svg_of(html, id);
        let head = &svg[..svg.find('>').expect("tag")];
        assert!(head.contains("viewBox=\"0 0 "), "{head}");
        assert!(head.contains("width=\"100%\""), "{head}");
        assert!(!head.contains("height=\""), "no fixed height: {head}");
    }
}

/// Issue #27: the Pareto plot did not show which candidate was chosen; it is marked,
/// with a label.
#[tokio::test]
async fn the_chosen_candidate_is_marked_on_the_pareto_plot() {
    let (status, html) = send(app(), "POST", "/", encode(&PELICAN), &[]).await;
    assert_eq!(status, StatusCode::OK);
    let (_, front) = svg_of(&html, "plot-front");
    let chosen: Vec<&SvgElement> = front.iter().filter(|e| e.within("chosen")).collect();
    assert!(
        chosen
            .iter()
            .any(|e| e.name == "circle" || e.name == "path"),
        "a marker: {chosen:?}"
    );
    assert!(
        chosen
            .iter()
            .any(|e| e.name == "text" && e.text.contains("chosen")),
        "a label: {chosen:?}"
    );
    let front_points = front
        .iter()
        .filter(|e| e.name == "circle" && e.within("front"))
        .count();
    assert!(front_points >= 1, "the front's points");
}

/// Issue #31: the form takes a gravity law's controller rate, and the result shows
/// the certified controller period; a rate slower than it is not certified, with
/// the condition named.
#[tokio::test]
async fn a_check_at_a_controller_rate_shows_the_certified_period() {
    let pairs = |rate: &'static str| {
        [
            ("mode", "check"),
            ("source", "bounds"),
            ("dof", "2"),
            ("lambda_max", "0.36143"),
            ("lambda_min", "0.0109"),
            ("k_c", "0.02003"),
            ("k_g", "11.986"),
            ("k_m", "0.029407"),
            ("law", "pid_gravity_compensation"),
            ("q_d", "0.3141592653589793, 0.10471975511965977"),
            ("kp", "30"),
            ("kd", "5"),
            ("ki", "10"),
            ("controller_rate", rate),
        ]
    };
    let (status, html) = send(app(), "POST", "/", encode(&pairs("5000")), &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert!(
        element(&html, "p", "verdict").contains("Certified"),
        "{html}"
    );
    assert!(
        html.contains("Controller rate (sampled-data certificate)"),
        "{html}"
    );
    assert!(html.contains("least update rate"), "{html}");
    let (_, slow) = send(app(), "POST", "/", encode(&pairs("1000")), &[]).await;
    assert!(element(&slow, "p", "verdict").contains("Not certified"));
    assert!(element(&slow, "ul", "reasons").contains("sampled.period_within_certified"));
}

/// Issue #31, part 2: the form's "Mesh directory" reaches the complete MuJoCo model
/// export, which then references the URDF's mesh from it; without it the model draws
/// no mesh (MuJoCo would refuse a missing file) and says so.
#[tokio::test]
async fn the_mesh_directory_field_reaches_the_mujoco_model_export() {
    let urdf = fixture("pelican.urdf").replacen(
        "<link name=\"link2\">",
        "<link name=\"link2\"><visual><geometry><mesh filename=\"package://demo/meshes/forearm.stl\"/></geometry></visual>",
        1,
    );
    let base = [
        ("source", "urdf"),
        ("urdf", urdf.as_str()),
        ("law", "pid_gravity_compensation"),
        ("q_d", "0.5, 0.4"),
        ("u_max", "150, 15"),
    ];
    let mut with_dir = base.to_vec();
    with_dir.push(("mesh_dir", "/opt/robot/share"));
    let (status, html) = send(app(), "POST", "/", encode(&with_dir), &[]).await;
    assert_eq!(status, StatusCode::OK);
    let mjcf = element(&html, "pre", "export-mujoco-model");
    // The page escapes the XML's quotes as &#34;.
    assert!(
        mjcf.contains("meshdir=&#34;/opt/robot/share&#34;"),
        "{mjcf}"
    );
    assert!(mjcf.contains("demo/meshes/forearm.stl"), "{mjcf}");
    // The field is echoed back with the page.
    assert!(html.contains("value=\"/opt/robot/share\""));
    let (_, html) = send(app(), "POST", "/", encode(&base), &[]).await;
    let mjcf = element(&html, "pre", "export-mujoco-model");
    assert!(!mjcf.contains("meshdir=&#34;"), "{mjcf}");
    assert!(
        mjcf.contains("a mesh, written only with mesh_dir"),
        "the header says what is not drawn: {mjcf}"
    );
}
