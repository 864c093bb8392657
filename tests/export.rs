//! `gaintune export` (issue #13): a certified gravity-compensated tune response as
//! control_toolbox PID parameters and MuJoCo actuators, by joint name; the clamps of
//! src/export.rs's derivation; refusals with the pointer of what is wrong.
//! (.ci/exports also reads both outputs with PyYAML and MuJoCo.)

mod common;

use gaintune::execute::{Kind, execute};
use gaintune::export::{Format, export};
use gaintune::work::WorkLimit;

fn response(file: &str, law: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(format!("{}/examples/{file}", env!("CARGO_MANIFEST_DIR")))
        .expect("example")
        .replace("pid_gravity_compensation", law);
    let (outcome, provenance) = execute(Kind::Tune, &text, &WorkLimit::none()).expect("valid");
    outcome.to_json(&provenance)
}

/// A number of a `gains` block ([`gains_blocks`]), NaN when absent or not a number.
fn block_value(entries: &[(String, String)], key: &str) -> f64 {
    entries
        .iter()
        .find(|e| e.0 == key)
        .and_then(|e| e.1.parse().ok())
        .unwrap_or(f64::NAN)
}

/// The YAML's `gains` blocks as (joint, [(key, value)]), read line by line: the
/// exporter writes one key per line at fixed indents.
fn gains_blocks(yaml: &str) -> Vec<(String, Vec<(String, String)>)> {
    let mut blocks: Vec<(String, Vec<(String, String)>)> = Vec::new();
    let mut in_gains = false;
    for line in yaml.lines() {
        if line == "    gains:" {
            in_gains = true;
        } else if in_gains && line.starts_with("      ") && !line.starts_with("        ") {
            let name = line.trim().trim_end_matches(':').trim_matches('"');
            blocks.push((name.to_string(), Vec::new()));
        } else if in_gains && line.starts_with("        ") {
            let (k, v) = line.trim().split_once(": ").expect("key: value");
            blocks
                .last_mut()
                .expect("a joint")
                .1
                .push((k.to_string(), v.to_string()));
        }
    }
    blocks
}

#[test]
fn ros2_control_gains_have_exactly_the_pid_ros_keys_and_the_derived_clamps() {
    for law in ["pid_gravity_compensation", "pd_gravity_compensation"] {
        let r = response("tune_pelican_gravity_pid.json", law);
        assert_eq!(r["certified"], true, "{law}: {}", r["reasons"]);
        let yaml = export(&r, Format::Ros2Control).expect("exports");
        let blocks = gains_blocks(&yaml);
        let joints: Vec<String> = r["bounds"]["detail"]["joints"]
            .as_array()
            .expect("joints")
            .iter()
            .map(|j| j.as_str().expect("name").to_string())
            .collect();
        assert_eq!(
            blocks.iter().map(|b| b.0.clone()).collect::<Vec<_>>(),
            joints
        );
        for (k, (_, entries)) in blocks.iter().enumerate() {
            let keys: Vec<&str> = entries.iter().map(|e| e.0.as_str()).collect();
            // control_toolbox 6.3 PidROS::initialize_from_ros_parameters reads these.
            assert_eq!(
                keys,
                [
                    "p",
                    "i",
                    "d",
                    "i_clamp_max",
                    "i_clamp_min",
                    "u_clamp_max",
                    "u_clamp_min",
                    "saturation",
                    "antiwindup_strategy",
                    "tracking_time_constant",
                    "error_deadband"
                ]
            );
            let value = |key: &str| block_value(entries, key);
            let gain = |g: &str| r["gains"][g][k].as_f64().expect("gain");
            assert_eq!(value("p"), gain("kp"));
            assert_eq!(value("d"), gain("kd"));
            // u_clamp = u_max − G: what gravity leaves of the limit (src/export.rs).
            let clamp = r["tuning"]["u_max"][k].as_f64().expect("u_max")
                - r["tuning"]["gravity_torque_max"][k].as_f64().expect("G");
            assert!((value("u_clamp_max") - clamp).abs() < 1e-12);
            assert_eq!(value("u_clamp_min"), -value("u_clamp_max"));
            if law.starts_with("pid") {
                assert_eq!(value("i"), gain("ki"));
                assert_eq!(value("i_clamp_max"), value("u_clamp_max"));
                let tt = (gain("kd") / gain("ki")).sqrt();
                assert!((value("tracking_time_constant") - tt).abs() < 1e-12);
            } else {
                assert_eq!((value("i"), value("i_clamp_max")), (0.0, 0.0));
                assert!(yaml.contains("antiwindup_strategy: none"));
            }
        }
        assert!(yaml.contains(r["input_sha256"].as_str().expect("hash")));
    }
}

#[test]
fn mujoco_actuators_name_each_joint_with_its_gains() {
    let r = response("tune_pelican_gravity_pid.json", "pid_gravity_compensation");
    let xml = export(&r, Format::Mujoco).expect("exports");
    assert_eq!(xml.matches("<pid ").count(), 2, "{xml}");
    let kp = r["gains"]["kp"][0].as_f64().expect("kp");
    assert!(xml.contains(&format!("kp=\"{kp}\"")), "{xml}");
    let pd = response("tune_pelican_gravity_pid.json", "pd_gravity_compensation");
    let xml = export(&pd, Format::Mujoco).expect("exports");
    assert_eq!(xml.matches("<position ").count(), 2, "{xml}");
    // An XML comment may not hold "--".
    let comment = &xml[..xml.find("-->").expect("comment")];
    assert!(!comment[4..].contains("--"));
}

#[test]
fn export_refuses_what_it_cannot_express_naming_the_field() {
    // Kasac's saturated PID is not a control_toolbox PID.
    let kasac = response("kasac_case1.json", "pid_gravity_compensation");
    let e = export(&kasac, Format::Ros2Control).expect_err("refused");
    assert_eq!(e.errors[0].pointer, "/law");
    // Not certified.
    let mut r = response("tune_pelican_gravity_pid.json", "pid_gravity_compensation");
    r["certified"] = serde_json::Value::Bool(false);
    assert_eq!(
        export(&r, Format::Mujoco).expect_err("refused").errors[0].pointer,
        "/certified"
    );
    // Missing or malformed fields.
    let mut r = response("tune_pelican_gravity_pid.json", "pid_gravity_compensation");
    r["tuning"]["u_max"] = serde_json::json!([150]);
    assert_eq!(
        export(&r, Format::Ros2Control).expect_err("refused").errors[0].pointer,
        "/tuning/u_max"
    );
    let mut r = response("tune_pelican_gravity_pid.json", "pid_gravity_compensation");
    r["bounds"]["detail"]["joints"][1] = serde_json::json!("a\" onload=\"x");
    assert_eq!(
        export(&r, Format::Mujoco).expect_err("refused").errors[0].pointer,
        "/bounds/detail/joints/1"
    );
    // Review of issue #13: no torque left for the PID is refused, not written as a
    // zero clamp that control_toolbox and MuJoCo reject.
    let mut r = response("tune_pelican_gravity_pid.json", "pid_gravity_compensation");
    r["tuning"]["gravity_torque_max"][0] = r["tuning"]["u_max"][0].clone();
    assert_eq!(
        export(&r, Format::Ros2Control).expect_err("refused").errors[0].pointer,
        "/tuning/gravity_torque_max/0"
    );
    // Joint names that mean something else in YAML stay strings (they are quoted).
    let mut r = response("tune_pelican_gravity_pid.json", "pid_gravity_compensation");
    r["bounds"]["detail"]["joints"] = serde_json::json!(["yes", "null"]);
    r["verification"]["joints"] = serde_json::json!(["yes", "null"]);
    let yaml = export(&r, Format::Ros2Control).expect("exports");
    assert!(
        yaml.contains("      - \"yes\"\n") && yaml.contains("      \"null\":\n"),
        "{yaml}"
    );
    // The CLI: exit 2 with the pointer.
    let path = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("kasac_response.json");
    std::fs::write(&path, kasac.to_string()).expect("write");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_gaintune"))
        .args([
            "export",
            "--format",
            "ros2-control",
            path.to_str().expect("utf-8"),
        ])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/law"));
}

// ---------------------------------------------------------------- issue #26, item 3
// One regression per attack of the issue: a certified-looking response edited after
// the tune. Each was exported, labelled certified, on the code before the fix.

/// The Pelican's certified PID (or PD) tune response, computed once per law.
fn tuned(law: &str) -> serde_json::Value {
    static PID: std::sync::OnceLock<serde_json::Value> = std::sync::OnceLock::new();
    static PD: std::sync::OnceLock<serde_json::Value> = std::sync::OnceLock::new();
    let cell = if law == "pid_gravity_compensation" {
        &PID
    } else {
        &PD
    };
    let r = cell
        .get_or_init(|| response("tune_pelican_gravity_pid.json", law))
        .clone();
    assert_eq!(r["certified"], true, "{law}: {}", r["reasons"]);
    r
}

fn pid() -> serde_json::Value {
    tuned("pid_gravity_compensation")
}

/// The pointers of an export's refusal, in both formats (they must agree).
fn refused(doc: &serde_json::Value) -> Vec<String> {
    let mut pointers = Vec::new();
    for format in [Format::Ros2Control, Format::Mujoco] {
        match export(doc, format) {
            Ok(text) => panic!("exported:\n{text}"),
            Err(e) => pointers = e.errors.iter().map(|f| f.pointer.clone()).collect(),
        }
    }
    pointers
}

#[test]
fn a_negative_gain_in_a_saved_response_is_refused() {
    for key in ["kp", "kd", "ki"] {
        let mut r = pid();
        r["gains"][key][0] = serde_json::json!(-5.0);
        assert_eq!(refused(&r), [format!("/gains/{key}/0")], "{key}");
    }
}

#[test]
fn an_integral_gain_of_1e_300_is_refused_not_written_as_an_infinite_imax() {
    let mut r = pid();
    r["gains"]["ki"][1] = serde_json::json!(1e-300);
    assert_eq!(refused(&r), ["/gains/ki/1"]);
    // With a clamp of 1e300 the old export wrote imax="inf.0".
    r["tuning"]["u_max"][1] = serde_json::json!(1e300);
    assert!(refused(&r).contains(&"/gains/ki/1".to_string()));
}

#[test]
fn a_clamp_of_1e300_is_refused() {
    let mut r = pid();
    r["tuning"]["u_max"][0] = serde_json::json!(1e300);
    assert_eq!(refused(&r), ["/tuning/u_max/0"]);
    // A negative gravity torque would give a clamp beyond u_max.
    let mut r = pid();
    r["tuning"]["gravity_torque_max"][0] = serde_json::json!(-1e300);
    assert_eq!(refused(&r), ["/tuning/gravity_torque_max/0"]);
}

#[test]
fn gains_scaled_by_100_after_the_certificate_are_refused() {
    let scale = |r: &mut serde_json::Value, at: &str| {
        for key in ["kp", "kd", "ki"] {
            for k in 0..2 {
                let p = format!("{at}/{key}/{k}");
                let v = r.pointer(&p).and_then(|v| v.as_f64()).expect("gain");
                *r.pointer_mut(&p).expect("gain") = serde_json::json!(v * 100.0);
            }
        }
    };
    // The gains alone: not the tuner's chosen candidate.
    let mut r = pid();
    scale(&mut r, "/gains");
    assert!(
        refused(&r).iter().all(|p| p.starts_with("/gains/")),
        "{:?}",
        refused(&r)
    );
    // The chosen candidate too, the stability section left as it was: every
    // condition's lhs re-evaluated from the gains disagrees with the stated one.
    let chosen = r["tuning"]["chosen"].as_u64().expect("chosen");
    scale(&mut r, &format!("/tuning/candidates/{chosen}/gains"));
    let pointers = refused(&r);
    assert!(!pointers.is_empty());
    assert!(
        pointers
            .iter()
            .all(|p| p.starts_with("/stability/conditions/") && p.ends_with("/lhs")),
        "{pointers:?}"
    );
}

#[test]
fn a_response_without_its_stability_section_is_refused() {
    let mut r = pid();
    r.as_object_mut().expect("object").remove("stability");
    assert_eq!(refused(&r), ["/stability"]);
    let mut r = pid();
    r["stability"] = serde_json::Value::Null;
    assert_eq!(refused(&r), ["/stability"]);
}

#[test]
fn a_newline_in_input_sha256_is_refused_not_written_as_a_yaml_key() {
    let mut r = pid();
    r["input_sha256"] = serde_json::json!("0\ngaintune_pid_controller:\n  ros__parameters: {}");
    assert_eq!(refused(&r), ["/input_sha256"]);
}

#[test]
fn a_comment_closer_in_input_sha256_is_refused_not_written_into_the_mjcf() {
    let mut r = pid();
    r["input_sha256"] = serde_json::json!("x --> <include file=\"other.xml\"/> <!--");
    assert_eq!(refused(&r), ["/input_sha256"]);
    // 64 characters, but not hex digits; and 63 hex digits.
    r["input_sha256"] = serde_json::json!("g".repeat(64));
    assert_eq!(refused(&r), ["/input_sha256"]);
    r["input_sha256"] = serde_json::json!("a".repeat(63));
    assert_eq!(refused(&r), ["/input_sha256"]);
}

#[test]
fn joint_names_that_yaml_or_xml_would_read_otherwise_are_refused() {
    // A backslash ends YAML's double-quoted escape: "a\" did not close the string.
    for (names, pointer) in [
        (
            serde_json::json!(["joint1", "a\\"]),
            "/bounds/detail/joints/1",
        ),
        (
            serde_json::json!(["j\\n", "joint2"]),
            "/bounds/detail/joints/0",
        ),
        // Repeated: two YAML keys of one name, two MuJoCo actuators of one name.
        (
            serde_json::json!(["joint1", "joint1"]),
            "/bounds/detail/joints/1",
        ),
        (
            serde_json::json!(["x".repeat(129), "joint2"]),
            "/bounds/detail/joints/0",
        ),
        // A quote and a newline (refused before too; kept as guards).
        (
            serde_json::json!(["a\"b", "joint2"]),
            "/bounds/detail/joints/0",
        ),
        (
            serde_json::json!(["joint1", "a\nb: 1"]),
            "/bounds/detail/joints/1",
        ),
        (serde_json::json!(["", "joint2"]), "/bounds/detail/joints/0"),
    ] {
        let mut r = pid();
        r["bounds"]["detail"]["joints"] = names.clone();
        assert_eq!(refused(&r), [pointer], "{names}");
    }
}

#[test]
fn a_saved_response_is_exported_as_given_never_as_certified() {
    for law in ["pid_gravity_compensation", "pd_gravity_compensation"] {
        let r = tuned(law);
        for format in [Format::Ros2Control, Format::Mujoco] {
            let text = export(&r, format).expect("exports");
            let head: String = text.lines().take(12).collect::<Vec<_>>().join("\n");
            assert!(
                head.contains("as given: certificate not recomputed by this export; re-checked:"),
                "{head}"
            );
            assert!(!head.contains(", certified"), "{head}");
            assert!(!head.to_lowercase().contains("certified by"), "{head}");
        }
    }
}

#[test]
fn a_repeated_key_in_a_saved_response_is_refused_by_the_cli() {
    // serde_json keeps the last of two keys: "certified": false then true read as
    // certified.
    let r = pid();
    let mut text = r.to_string();
    text.insert_str(1, "\"certified\":false,");
    let path = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("repeated_key.json");
    std::fs::write(&path, text).expect("write");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_gaintune"))
        .args([
            "export",
            "--format",
            "mujoco",
            path.to_str().expect("utf-8"),
        ])
        .output()
        .expect("runs");
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("/certified"));
}

#[test]
fn gains_edited_on_one_joint_are_refused_against_the_tuners_choice() {
    // Raising joint 1's K_D by 10 % changes no condition (each takes its minimum
    // over the joints elsewhere), but it is not the gain the tuner chose and verified.
    let mut r = pid();
    let v = r["gains"]["kd"][0].as_f64().expect("kd");
    r["gains"]["kd"][0] = serde_json::json!(v * 1.1);
    assert_eq!(refused(&r), ["/gains/kd/0"]);
}

#[test]
fn a_pd_response_with_an_integral_gain_is_refused() {
    let mut r = tuned("pd_gravity_compensation");
    r["gains"]["ki"][0] = serde_json::json!(5.0);
    assert_eq!(refused(&r), ["/gains/ki/0"]);
}

#[test]
fn a_tune_request_is_exported_end_to_end_labelled_certified_by_the_cli() {
    let request = format!(
        "{}/examples/tune_pelican_gravity_pid.json",
        env!("CARGO_MANIFEST_DIR")
    );
    for format in ["ros2-control", "mujoco"] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_gaintune"))
            .args(["export", "--format", format, &request])
            .output()
            .expect("runs");
        let text = String::from_utf8_lossy(&o.stdout);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(
            text.contains("certified: this export ran the tune and its certificate"),
            "{text}"
        );
        assert!(!text.contains("as given"), "{text}");
        // The same gains as the tune's own response.
        let kp = pid()["gains"]["kp"][0].as_f64().expect("kp");
        assert!(text.contains(&format!("{kp}")), "{text}");
    }
}

/// POST /v1/export with `body`: (status, content type, text).
async fn post_export(format: &str, body: &str) -> (u16, String, String) {
    use tower::ServiceExt;
    let request = axum::http::Request::builder()
        .method("POST")
        .uri(format!("/v1/export?format={format}"))
        .header("content-type", "application/json")
        .body(axum::body::Body::from(body.to_string()))
        .expect("request");
    let response = gaintune::service::app()
        .oneshot(request)
        .await
        .expect("answers");
    let status = response.status().as_u16();
    let content_type = response
        .headers()
        .get("content-type")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_string();
    let bytes = axum::body::to_bytes(response.into_body(), usize::MAX)
        .await
        .expect("body");
    (
        status,
        content_type,
        String::from_utf8_lossy(&bytes).into_owned(),
    )
}

fn first_pointer(problem: &str) -> String {
    let v: serde_json::Value = serde_json::from_str(problem).expect("problem+json");
    v["errors"][0]["pointer"]
        .as_str()
        .unwrap_or("?")
        .to_string()
}

#[tokio::test]
async fn a_tune_request_is_exported_over_http_labelled_certified() {
    let request = std::fs::read_to_string(format!(
        "{}/examples/tune_pelican_gravity_pid.json",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("example");
    let (status, content_type, text) = post_export("ros2-control", &request).await;
    assert_eq!(status, 200, "{text}");
    assert_eq!(content_type, "application/yaml");
    assert!(
        text.contains("certified: this export ran the tune and its certificate"),
        "{text}"
    );
    // The complete model over HTTP (issue #31): XML, certified; a saved response
    // has no robot to write it from: 422 at the document.
    let (status, content_type, text) = post_export("mujoco-model", &request).await;
    assert_eq!(
        (status, content_type.as_str()),
        (200, "application/xml"),
        "{text}"
    );
    assert!(
        text.contains("<mujoco model=\"gaintune-pelican\">"),
        "{text}"
    );
    assert!(
        text.contains("certified: this export ran the tune"),
        "{text}"
    );
    let (status, _, text) = post_export("mujoco-model", &pid().to_string()).await;
    assert_eq!(status, 422, "{text}");
    assert_eq!(first_pointer(&text), "", "{text}");
    // A saved response over HTTP: as given.
    let (status, _, text) = post_export("mujoco", &pid().to_string()).await;
    assert_eq!(status, 200, "{text}");
    assert!(text.contains("as given: certificate not recomputed by this export"));
    // Neither a request nor a response, or both at once: 422 at the document.
    for body in [
        r#"{"gains": {"kp": [1], "kd": [1], "ki": [1]}}"#,
        r#"{"robot": {"preset": "pelican"}, "certified": true}"#,
    ] {
        let (status, _, text) = post_export("mujoco", body).await;
        assert_eq!(status, 422, "{body}: {text}");
        assert_eq!(first_pointer(&text), "", "{text}");
    }
    // A request whose tune is not certified is not exported (a step beyond the
    // torque limit's reach: no admissible candidate).
    let (status, _, text) = post_export(
        "mujoco",
        r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pid_gravity_compensation"}, "q_d": [0.5, 0.4], "u_max": [150, 15], "tuning": {"max_simulations": 1}}"#,
    )
    .await;
    assert_eq!(status, 422, "{text}");
}

#[tokio::test]
async fn the_forms_tune_exports_its_own_certificate_labelled_certified() {
    use tower::ServiceExt;
    let body = serde_urlencoded::to_string([
        ("mode", "tune"),
        ("source", "preset"),
        ("preset", "pelican"),
        ("law", "pid_gravity_compensation"),
        ("unit", "rad"),
        ("q_d", "0.5, 0.4"),
        ("u_max", "150, 15"),
    ])
    .expect("encodes");
    let request = axum::http::Request::builder()
        .method("POST")
        .uri("/")
        .header("content-type", "application/x-www-form-urlencoded")
        .header("host", "127.0.0.1:8080")
        .body(axum::body::Body::from(body))
        .expect("request");
    let response = gaintune::service::app()
        .oneshot(request)
        .await
        .expect("answers");
    let bytes = axum::body::to_bytes(response.into_body(), usize::MAX)
        .await
        .expect("body");
    let html = String::from_utf8_lossy(&bytes);
    assert!(
        html.contains("certified: this export ran the tune and its certificate"),
        "{}",
        &html[..html.len().min(3000)]
    );
    // The complete MuJoCo model too (issue #31), from the form's own request, with
    // the keyframe at the form's q_d (HTML-escaped in the page).
    let at = html
        .find("id=\"export-mujoco-model\"")
        .expect("model export");
    let model = &html[at..];
    let model = &model[..model.find("</pre>").expect("end of the export")];
    for wanted in [
        "mujoco model=",
        "gaintune-pelican",
        "actuatorgravcomp",
        "0.5 0.0 0.4 0.0",
    ] {
        assert!(model.contains(wanted), "{wanted} not in {model}");
    }
}

#[test]
fn a_disturbance_response_is_exported_as_given_with_what_could_not_be_rechecked() {
    // The response states the disturbance's conditions but not the disturbance:
    // (32) is re-checked, the start and the disturbance's conditions are its word.
    let json = r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pid_gravity_compensation"},
        "q_d": [0.5, 0.4], "u_max": [150, 15], "disturbance": {"bias": [0.5, 0.1]}}"#;
    let (outcome, provenance) = execute(Kind::Tune, json, &WorkLimit::none()).expect("valid");
    let r = outcome.to_json(&provenance);
    assert_eq!(r["certified"], true, "{}", r["reasons"]);
    let e = gaintune::export::read_response(&r).expect("exports");
    let gaintune::export::Label::AsGiven {
        rechecked,
        not_rechecked,
    } = e.label()
    else {
        panic!("as given");
    };
    assert!(
        rechecked.iter().any(|c| c == "arimoto.alpha_exists"),
        "{rechecked:?}"
    );
    for id in [
        "arimoto.initial_state_in_domain",
        "arimoto.disturbance_damping",
        "arimoto.disturbance_alpha",
    ] {
        assert!(
            not_rechecked.iter().any(|c| c == id),
            "{id}: {not_rechecked:?}"
        );
        assert!(!rechecked.iter().any(|c| c == id), "{id}");
    }
    let yaml = export(&r, Format::Ros2Control).expect("exports");
    assert!(yaml.contains("arimoto.disturbance_alpha"), "{yaml}");
}

#[test]
fn a_request_export_refuses_what_it_cannot_run_as_a_certified_tune() {
    let base = r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pid_gravity_compensation"}, "q_d": [0.5, 0.4], "u_max": [150, 15]}"#;
    let with = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(base).expect("json");
        f(&mut v);
        v
    };
    for (doc, pointer) in [
        // A check request: its gains are given.
        (
            with(&|v| v["controller"]["kp"] = serde_json::json!([100, 30])),
            "/controller/kp",
        ),
        (with(&|v| v["kind"] = serde_json::json!("check")), "/kind"),
        (
            with(&|v| v["controller"]["law"] = serde_json::json!("saturated_pid")),
            "/controller/law",
        ),
        (
            with(&|v| {
                v.as_object_mut().expect("object").remove("controller");
            }),
            "/controller/law",
        ),
        (
            with(&|v| v["motors"] = serde_json::json!({"resistance": 2, "torque_constant": 0.05})),
            "/motors",
        ),
        // The tune's own refusal of a field, at the request's pointer.
        (with(&|v| v["u_max"] = serde_json::json!([150])), "/u_max"),
        // Not certified (one candidate, not admissible): refused at the document.
        (
            with(&|v| v["tuning"] = serde_json::json!({"max_simulations": 1})),
            "",
        ),
        // Not certified at the request's 1 kHz (the Pelican's tunes need ~3 kHz and
        // up): refused at the rate (review of issue #31, L5).
        (
            with(&|v| v["controller_rate"] = serde_json::json!(1000)),
            "/controller_rate",
        ),
    ] {
        let e = export(&doc, Format::Mujoco).expect_err("refused");
        assert_eq!(e.errors[0].pointer, pointer, "{doc}: {e}");
    }
    // kind "tune" (a batch file) is the same request.
    let tuned = export(
        &with(&|v| v["kind"] = serde_json::json!("tune")),
        Format::Mujoco,
    )
    .expect("exports");
    assert_eq!(
        tuned,
        export(&with(&|_| {}), Format::Mujoco).expect("exports")
    );
}

#[test]
fn the_cli_exports_a_request_with_a_urdf_from_standard_input() {
    use std::io::Write;
    let urdf = format!("{}/tests/fixtures/pelican.urdf", env!("CARGO_MANIFEST_DIR"));
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_gaintune"))
        .args([
            "export",
            "--format",
            "ros2-control",
            "--urdf",
            &urdf,
            "--tip",
            "tip",
            "-",
        ])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("runs");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(br#"{"controller": {"law": "pd_gravity_compensation"}, "q_d": [0.5, 0.4], "u_max": [150, 15]}"#)
        .expect("writes");
    let o = child.wait_with_output().expect("ends");
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        text.contains("certified: this export ran the tune"),
        "{text}"
    );
    assert!(
        text.contains("\"joint1\":") && text.contains("\"joint2\":"),
        "{text}"
    );
    // --urdf with a saved response is refused: it is not a request.
    let path = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("saved_pid.json");
    std::fs::write(&path, pid().to_string()).expect("write");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_gaintune"))
        .args([
            "export",
            "--format",
            "mujoco",
            "--urdf",
            &urdf,
            path.to_str().expect("utf-8"),
        ])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2));
    assert!(o.stdout.is_empty());
}

#[test]
fn strings_are_escaped_for_yaml_and_xml() {
    use gaintune::export::{xml_attribute, yaml_string};
    // YAML: the quote and the backslash escaped, no raw line break of YAML 1.1
    // (\n, \r, U+0085, U+2028, U+2029) or any other non-printable character.
    assert_eq!(
        yaml_string("a\"b\\c\nd\re\u{85}\u{2028}\u{1F916}"),
        "\"a\\\"b\\\\c\\x0ad\\x0de\\x85\\u2028\\U0001f916\""
    );
    assert_eq!(
        xml_attribute("a\"b'c<d>e&f\ng--h"),
        "a&quot;b&apos;c&lt;d&gt;e&amp;f?g--h"
    );
    // Not XML 1.0 characters (cold review of issue #31, finding B).
    assert_eq!(xml_attribute("a\u{FFFE}b\u{FFFF}c"), "a?b?c");
}

/// Review of issue #26: deleting the torque conditions from a saved response left
/// the export's header without a word about torque (the re-check, on the stated
/// bounds, cannot evaluate them). A tune within u_max states them; without them the
/// response is refused.
#[test]
fn a_saved_response_without_its_torque_conditions_is_refused() {
    let r = pid();
    assert!(gaintune::export::read_response(&r).is_ok());
    for id in [
        "torque.holding_at_target",
        "arimoto.start_torque_within_limit",
    ] {
        let mut edited = r.clone();
        if let Some(c) = edited["stability"]["conditions"].as_array_mut() {
            c.retain(|c| c["id"] != id);
        }
        let err = gaintune::export::read_response(&edited).expect_err("refused");
        assert!(
            err.errors
                .iter()
                .any(|f| f.pointer == "/stability/conditions" && f.detail.contains(id)),
            "{id}: {err:?}"
        );
    }
}

/// Review of issue #26 (F5): a saved response with `verification.passed: true` was
/// exported beside a diverged run or a torque over the limit; the parts must agree.
#[test]
fn a_saved_verification_that_contradicts_itself_is_refused() {
    let r = pid();
    assert!(gaintune::export::read_response(&r).is_ok());
    for (pointer, value) in [
        ("/verification/status", serde_json::json!("diverged")),
        (
            "/verification/metrics/torque_limit_exceeded",
            serde_json::json!(true),
        ),
    ] {
        let mut edited = r.clone();
        *edited.pointer_mut(pointer).expect("the field") = value;
        let err = gaintune::export::read_response(&edited).expect_err("refused");
        assert!(
            err.errors.iter().any(|f| f.pointer == pointer),
            "{pointer}: {err:?}"
        );
    }
}

/// Issue #28: a saved response certified on the motion's box is refused at its
/// domain with what to do (it said "lacks arimoto.initial_state_in_domain", a
/// condition the motion's certificate does not have), while the same tune's
/// request exports as certified.
#[test]
fn a_saved_motion_response_is_refused_at_its_domain_and_its_request_exports() {
    let request = serde_json::json!({
        "robot": {"preset": "pelican"},
        "controller": {"law": "pid_gravity_compensation"},
        "q0": [0.0, 0.0], "q_d": [0.4, 0.3], "u_max": [150, 15],
        "tuning": {"max_simulations": 30}
    });
    let response = common::answer(gaintune::execute::Kind::Tune, &request);
    assert_eq!(response["bounds"]["detail"]["domain_kind"], "motion");
    assert_eq!(response["certified"], true, "{}", response["reasons"]);
    let refused =
        export(&response, Format::Ros2Control).expect_err("a saved motion response is refused");
    assert!(
        refused
            .errors
            .iter()
            .any(|f| f.pointer == "/bounds/detail/domain_kind"
                && f.detail.contains("export from the tune request")),
        "{refused:?}"
    );
    let yaml = export(&request, Format::Ros2Control).expect("the request exports");
    assert!(yaml.contains("# certified:"), "{yaml}");
}

/// The attributes of every element named `tag` in an XML document, in order.
fn elements(xml: &str, tag: &str) -> Vec<std::collections::BTreeMap<String, String>> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(xml);
    let mut out = Vec::new();
    loop {
        match reader.read_event().expect("well-formed XML") {
            Event::Start(e) | Event::Empty(e) if e.name().as_ref() == tag.as_bytes() => {
                out.push(
                    e.attributes()
                        .map(|a| {
                            let a = a.expect("attribute");
                            (
                                String::from_utf8(a.key.as_ref().to_vec()).expect("utf-8"),
                                a.unescape_value().expect("value").into_owned(),
                            )
                        })
                        .collect(),
                );
            }
            Event::Eof => break,
            _ => {}
        }
    }
    out
}

fn numbers(s: &str) -> Vec<f64> {
    s.split_whitespace()
        .map(|x| x.parse().expect("a number"))
        .collect()
}

/// Issue #31, part 2: the complete MuJoCo model of a tune holds its chain (a body
/// per joint at the joint's origin, the model's masses, centres of mass and
/// inertias, the axes), its gains, gravity compensation through the actuators with
/// the joint's total force clamped at ±u_max, and the start: a keyframe at q0 with
/// the controls at q_d. (.ci/exports runs it in MuJoCo and compares its settling
/// with gaintune's verification: tests/external/check_mjcf.py.)
#[test]
fn the_complete_mujoco_model_holds_the_chain_its_gains_and_its_start() {
    let text = std::fs::read_to_string(format!(
        "{}/examples/tune_pelican_gravity_pid.json",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("example");
    let request: serde_json::Value = serde_json::from_str(&text).expect("json");
    let xml = export(&request, Format::MujocoModel).expect("exports");
    assert!(xml.contains("certified: this export ran the tune"), "{xml}");
    let r = response("tune_pelican_gravity_pid.json", "pid_gravity_compensation");
    let model = gaintune::model::presets::Planar2r::PELICAN
        .model("pelican")
        .expect("preset");
    let bodies = elements(&xml, "body");
    let inertials = elements(&xml, "inertial");
    let joints = elements(&xml, "joint");
    assert_eq!((bodies.len(), inertials.len(), joints.len()), (2, 2, 2));
    let u_max = r["tuning"]["u_max"].as_array().expect("u_max");
    for (i, j) in model.joints.iter().enumerate() {
        assert_eq!(joints[i]["name"], j.name);
        assert_eq!(numbers(&joints[i]["axis"]), j.axis.as_slice().to_vec());
        assert_eq!(joints[i]["actuatorgravcomp"], "true");
        let u = u_max[i].as_f64().expect("u");
        assert_eq!(numbers(&joints[i]["actuatorfrcrange"]), vec![-u, u]);
        assert_eq!(bodies[i]["gravcomp"], "1");
        assert_eq!(
            numbers(&bodies[i]["pos"]),
            j.origin.translation.as_slice().to_vec()
        );
        assert_eq!(numbers(&inertials[i]["mass"]), vec![j.body.mass]);
        assert_eq!(
            numbers(&inertials[i]["pos"]),
            j.body.com.as_slice().to_vec()
        );
        let m = &j.body.inertia;
        assert_eq!(
            numbers(&inertials[i]["fullinertia"]),
            vec![
                m[(0, 0)],
                m[(1, 1)],
                m[(2, 2)],
                m[(0, 1)],
                m[(0, 2)],
                m[(1, 2)]
            ]
        );
    }
    let pids = elements(&xml, "pid");
    for (i, p) in pids.iter().enumerate() {
        for (attr, gain) in [("kp", "kp"), ("ki", "ki"), ("kv", "kd")] {
            assert_eq!(
                numbers(&p[attr]),
                vec![r["gains"][gain][i].as_f64().expect("gain")],
                "{attr}"
            );
        }
    }
    let key = &elements(&xml, "key")[0];
    let q_d: Vec<f64> = request["q_d"]
        .as_array()
        .expect("q_d")
        .iter()
        .map(|v| v.as_f64().expect("number"))
        .collect();
    assert_eq!(numbers(&key["qpos"]), vec![0.0, 0.0]);
    assert_eq!(numbers(&key["ctrl"]), vec![q_d[0], 0.0, q_d[1], 0.0]);
}

/// The complete model's bodies turn as the URDF's joint origins do: on the UR5
/// (rpy origins), each body's quaternion is its joint origin's rotation.
#[test]
fn the_complete_mujoco_models_quaternions_are_the_urdfs_origins() {
    let root = env!("CARGO_MANIFEST_DIR");
    let urdf = std::fs::read_to_string(format!("{root}/tests/fixtures/ur5.urdf")).expect("urdf");
    let mut request: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(format!("{root}/examples/tune_ur5_pid.json")).expect("example"),
    )
    .expect("json");
    request["robot"]["urdf"] = serde_json::Value::String(urdf.clone());
    request["robot"]["tip"] = serde_json::Value::String("tool0".into());
    let xml = export(&request, Format::MujocoModel).expect("exports");
    let model = gaintune::model::urdf::model_from_urdf(
        &urdf,
        Some("tool0"),
        nalgebra::Vector3::new(0.0, 0.0, -9.81),
    )
    .expect("UR5");
    let bodies = elements(&xml, "body");
    assert_eq!(bodies.len(), 6);
    for (b, j) in bodies.iter().zip(&model.joints) {
        let q = numbers(&b["quat"]);
        let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q[0], q[1], q[2], q[3],
        ))
        .to_rotation_matrix();
        assert!(
            (r.matrix() - j.origin.rotation).abs().max() < 1e-12,
            "{}: {r} vs {}",
            j.name,
            j.origin.rotation
        );
    }
}

/// A saved response has no robot to write a model of: refused, saying what to
/// export instead.
#[test]
fn a_saved_response_is_refused_the_complete_model() {
    let r = response("tune_pelican_gravity_pid.json", "pid_gravity_compensation");
    let e = export(&r, Format::MujocoModel).expect_err("refused");
    assert_eq!(e.errors[0].pointer, "");
    assert!(e.errors[0].detail.contains("export the request"), "{e}");
}

/// The standard output of `gaintune ARGS`, which must exit 0.
fn cli_stdout(args: &[&str]) -> String {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_gaintune"))
        .args(args)
        .output()
        .expect("runs");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Issue #31, part 3: the ros2_control YAML states the update rate the certificate
/// needs (controller_manager's `update_rate`, ⌊1/max_period⌋ + 1 Hz) for gains
/// this export certified, and the complete MJCF's timestep is the certified period;
/// a saved response's period is stated as its word.
#[test]
fn the_exports_state_the_update_rate_the_certificate_needs() {
    let request = format!(
        "{}/examples/tune_pelican_gravity_pid.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let h = pid()["stability"]["sampled_data"]["max_period"]
        .as_f64()
        .expect("the Pelican tune has a certified period");
    let rate = (1.0 / h).floor() as u64 + 1;
    let run = |format: &str| cli_stdout(&["export", "--format", format, &request]);
    let yaml = run("ros2-control");
    assert!(
        yaml.contains(&format!(
            "controller_manager:\n  ros__parameters:\n    update_rate: {rate}  #"
        )),
        "{yaml}"
    );
    assert!(yaml.contains("slower is not certified"), "{yaml}");
    // The tuned Pelican needs ~98 kHz: the header says no usual loop runs that fast.
    assert!(
        yaml.contains("beyond the 100-1000 Hz ros2_control loops"),
        "{yaml}"
    );
    // The complete model's timestep is the period rounded down (review of issue
    // #31, M1: the Pelican's 10 µs, 0.1 s of wall time per simulated second).
    let mjcf = run("mujoco-model");
    let step = gaintune::format::period_down(h);
    assert!(
        mjcf.contains(&format!("<option timestep=\"{step}\""))
            && mjcf.contains("is the certified controller period (stability.sampled_data.max_period) rounded down"),
        "{mjcf}"
    );
    assert!(step.parse::<f64>().expect("a number") <= h);
    // A saved response: its period as its word, no update_rate block.
    let saved = export(&pid(), Format::Ros2Control).expect("exports");
    assert!(!saved.contains("controller_manager:"), "{saved}");
    assert!(saved.contains("not re-checked by this export"), "{saved}");
}

/// Issue #31, part 4: a certified export clamps the integral term at its bound on the
/// certified set (`torque_on_set.integral`, laws::arimoto::region "The integral on the
/// set"), at which the clamp never acts on a certified motion: ros2_control's
/// `i_clamp_max` is that bound and MuJoCo's `imax` the bound over K_I. The UR5's tune
/// is certified on the motion's box, where the set is bounded.
#[test]
fn a_certified_export_clamps_the_integral_at_its_bound_on_the_certified_set() {
    let root = env!("CARGO_MANIFEST_DIR");
    let request = format!("{root}/examples/tune_ur5_pid.json");
    let urdf = format!("{root}/tests/fixtures/ur5.urdf");
    let run = cli_stdout;
    let tuned: serde_json::Value =
        serde_json::from_str(&run(&["tune", &request, "--urdf", &urdf, "--tip", "tool0"]))
            .expect("JSON");
    let numbers = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .expect("an array")
            .iter()
            .map(|x| x.as_f64().expect("number"))
            .collect()
    };
    // The larger of the continuous set's bound and the sampled loop's (the export is
    // a sampled controller: review of issue #31, W2).
    let continuous = numbers(&tuned["stability"]["torque_on_set"]["integral"]);
    let sampled = numbers(&tuned["stability"]["sampled_data"]["integral_bound"]);
    let bound: Vec<f64> = continuous
        .iter()
        .zip(&sampled)
        .map(|(a, b)| a.max(*b))
        .collect();
    let ki: Vec<f64> = tuned["gains"]["ki"]
        .as_array()
        .expect("ki")
        .iter()
        .map(|v| v.as_f64().expect("number"))
        .collect();
    let yaml = run(&[
        "export",
        "--format",
        "ros2-control",
        &request,
        "--urdf",
        &urdf,
        "--tip",
        "tool0",
    ]);
    let blocks = gains_blocks(&yaml);
    assert_eq!(blocks.len(), bound.len(), "{yaml}");
    for ((joint, keys), b) in blocks.iter().zip(&bound) {
        let i_clamp: f64 = keys
            .iter()
            .find(|(k, _)| k == "i_clamp_max")
            .map(|(_, v)| v.parse().expect("number"))
            .expect("i_clamp_max");
        assert!(
            (i_clamp - b).abs() <= 1e-12 * b,
            "{joint}: {i_clamp} vs {b}"
        );
    }
    let xml = run(&[
        "export", "--format", "mujoco", &request, "--urdf", &urdf, "--tip", "tool0",
    ]);
    for (b, k) in bound.iter().zip(&ki) {
        let imax = b / k;
        assert!(
            xml.contains(&format!("imax=\"{}\"", gaintune_num(imax))),
            "{imax}: {xml}"
        );
    }
}

/// The exports' number format (shortest round-trip, as `export` writes).
fn gaintune_num(x: f64) -> String {
    format!("{x}")
}

/// A tune request on example-robot-data's double pendulum as shipped (STL meshes
/// named by package:// URIs).
fn double_pendulum_request() -> String {
    let urdf = std::fs::read_to_string(format!(
        "{}/tests/fixtures/urdf_corpus/example-robot-data/double_pendulum_description/double_pendulum.urdf",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("urdf");
    serde_json::json!({
        "robot": {"urdf": urdf},
        "controller": {"law": "pid_gravity_compensation"},
        "q_d": [0.3, 0.2],
        "u_max": [50, 50]
    })
    .to_string()
}

/// Issue #31, part 2: `?mesh_dir=` (percent-encoded) puts the URDF's meshes in the
/// complete model, read from that directory; a mesh_dir for another format, or one
/// with a control character, is refused naming mesh_dir, before any tune runs.
#[tokio::test]
async fn the_complete_model_draws_the_urdfs_meshes_from_the_mesh_dir_it_is_given() {
    let request = double_pendulum_request();
    let (status, _, text) =
        post_export("mujoco-model&mesh_dir=%2Fopt%2Fros%20share", &request).await;
    assert_eq!(status, 200, "{text}");
    assert!(text.contains("meshdir=\"/opt/ros share\""), "{text}");
    let files: Vec<String> = elements(&text, "mesh")
        .into_iter()
        .filter_map(|m| m.get("file").cloned())
        .collect();
    assert!(
        files.contains(
            &"example-robot-data/robots/double_pendulum_description/meshes/link1.stl".to_string()
        ),
        "{files:?}"
    );
    assert!(
        elements(&text, "geom")
            .iter()
            .all(|g| g.get("contype").map(String::as_str) == Some("0")),
        "{text}"
    );
    // Without it: no mesh, and the file says how to get them.
    let (status, _, text) = post_export("mujoco-model", &request).await;
    assert_eq!(status, 200, "{text}");
    assert!(elements(&text, "mesh").is_empty(), "{text}");
    assert!(text.contains("written only with mesh_dir"), "{text}");
    for (query, why) in [
        (
            "ros2-control&mesh_dir=meshes",
            "mesh_dir is for the complete MuJoCo model",
        ),
        (
            "mujoco-model&mesh_dir=a%0Ab",
            "mesh_dir has a control character",
        ),
        // U+FFFE, which XML 1.0 cannot hold (cold review of issue #31, finding B).
        (
            "mujoco-model&mesh_dir=a%EF%BF%BEb",
            "a non-character (U+FFFE, U+FFFF)",
        ),
        ("mujoco-model&mesh_dir=", "mesh_dir is empty"),
    ] {
        let (status, _, text) = post_export(query, &request).await;
        assert_eq!(status, 422, "{query}: {text}");
        assert!(text.contains(why), "{query}: {text}");
    }
}

/// The CLI's --mesh-dir: the meshes are written; with another format it is refused
/// (exit 2, naming mesh_dir).
#[test]
fn the_cli_writes_meshes_with_mesh_dir_and_refuses_it_for_other_formats() {
    let dir = std::env::temp_dir().join(format!("gaintune-mesh-dir-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("request.json");
    std::fs::write(&file, double_pendulum_request()).expect("write");
    let path = file.to_str().expect("utf-8 path");
    let xml = cli_stdout(&[
        "export",
        "--format",
        "mujoco-model",
        "--mesh-dir",
        "/srv/meshes",
        path,
    ]);
    assert!(xml.contains("meshdir=\"/srv/meshes\""), "{xml}");
    assert!(!elements(&xml, "mesh").is_empty(), "{xml}");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_gaintune"))
        .args([
            "export",
            "--format",
            "mujoco",
            "--mesh-dir",
            "/srv/meshes",
            path,
        ])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("mesh_dir is for the complete MuJoCo model"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The complete MuJoCo model runs the plant the tune's verification simulated: the
/// double pendulum's `<dynamics damping="0.05">` as joint damping, a request's
/// friction in its place when it gives one (review of issue #31's viscous-friction
/// claim: the sampled-data period counts exactly this friction).
#[tokio::test]
async fn the_complete_model_carries_the_plants_friction_as_the_verification_ran_it() {
    let request = double_pendulum_request();
    let (status, _, text) = post_export("mujoco-model", &request).await;
    assert_eq!(status, 200, "{text}");
    let joints = elements(&text, "joint");
    assert!(!joints.is_empty());
    assert!(
        joints
            .iter()
            .all(|j| j.get("damping").map(String::as_str) == Some("0.05")),
        "{joints:?}"
    );
    assert!(
        text.contains("a plant with less or more is not covered"),
        "{text}"
    );
    let mut heavier: serde_json::Value = serde_json::from_str(&request).expect("JSON");
    heavier["friction"] = serde_json::json!({"viscous": [0.2, 0.1]});
    let (status, _, text) = post_export("mujoco-model", &heavier.to_string()).await;
    assert_eq!(status, 200, "{text}");
    let damping: Vec<Option<String>> = elements(&text, "joint")
        .iter()
        .map(|j| j.get("damping").cloned())
        .collect();
    assert_eq!(
        damping,
        vec![Some("0.2".to_string()), Some("0.1".to_string())]
    );
}

/// Review of issue #31, M3: a full-turn certificate (the Pelican's example tune has
/// no `torque_on_set`) still bounds the integral on its sampled claim's set, which
/// covers the continuous loop too (src/export.rs, "the integral term"): a certified
/// export clamps the integral there, never at the headroom u_max − G, which the
/// claim's set can exceed (joint 2 here). And M4: the actuator fragment states the
/// longest timestep the certificate covers and how to route gravity through the
/// actuators.
#[test]
fn a_full_turn_certified_export_clamps_the_integral_at_its_sampled_bound() {
    let path = format!(
        "{}/examples/tune_pelican_gravity_pid.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let request: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("example")).expect("json");
    let r = pid();
    assert!(
        r["stability"]["torque_on_set"].is_null(),
        "full turn: {}",
        r["stability"]
    );
    let bound: Vec<f64> = r["stability"]["sampled_data"]["integral_bound"]
        .as_array()
        .expect("the sampled claim's integral bound")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect();
    let yaml = export(&request, Format::Ros2Control).expect("exports");
    assert!(
        yaml.contains("certified: this export ran the tune"),
        "{yaml}"
    );
    let blocks = gains_blocks(&yaml);
    assert_eq!(blocks.len(), bound.len());
    let mut above_headroom = false;
    for (k, (_, entries)) in blocks.iter().enumerate() {
        let value = |key: &str| block_value(entries, key);
        assert_eq!(value("i_clamp_max"), bound[k], "joint {k}: {yaml}");
        assert_eq!(value("i_clamp_min"), -bound[k]);
        above_headroom |= bound[k] > value("u_clamp_max");
    }
    assert!(above_headroom, "the case the review found: {yaml}");
    assert!(
        yaml.contains("sampled_data.integral_bound, the larger: never acts"),
        "{yaml}"
    );
    let xml = export(&request, Format::Mujoco).expect("exports");
    let h = r["stability"]["sampled_data"]["max_period"]
        .as_f64()
        .expect("a period");
    let h_text = gaintune::format::period_down(h);
    assert!(
        xml.contains(&format!("<option timestep> up to {h_text} s")),
        "{xml}"
    );
    assert!(xml.contains("actuatorgravcomp=\"true\""), "{xml}");
    let imax: Vec<f64> = elements(&xml, "pid")
        .iter()
        .map(|e| e["imax"].parse().expect("imax"))
        .collect();
    let ki: Vec<f64> = (0..2)
        .map(|k| r["gains"]["ki"][k].as_f64().expect("ki"))
        .collect();
    for k in 0..2 {
        assert!(
            (imax[k] * ki[k] - bound[k]).abs() <= 1e-12 * bound[k],
            "{xml}"
        );
    }
}
