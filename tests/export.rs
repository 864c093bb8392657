//! `gaintune export` (issue #13): a certified gravity-compensated tune response as
//! control_toolbox PID parameters and MuJoCo actuators, by joint name; the clamps of
//! src/export.rs's derivation; refusals with the pointer of what is wrong.
//! (.ci/exports also reads both outputs with PyYAML and MuJoCo.)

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
            let value = |key: &str| -> f64 {
                entries
                    .iter()
                    .find(|e| e.0 == key)
                    .and_then(|e| e.1.parse().ok())
                    .unwrap_or(f64::NAN)
            };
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
