//! The `gaintune` binary: exit statuses, output formats, and one test per class of
//! bad input (each names the field by JSON pointer, exits 2, and does not panic).

use std::io::Write;
use std::process::{Command, Output, Stdio};

const BOUNDS: &str = r#"{"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}}"#;

fn run(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_gaintune"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary starts");
    // A command refused on its arguments (e.g. `--tip` without `--urdf`) exits
    // before it reads stdin: the write then meets a closed pipe, which is not a
    // failure of the command (a flake seen in CI-like runs, 2026-12-18).
    let written = child
        .stdin
        .take()
        .expect("stdin")
        .write_all(stdin.as_bytes());
    if let Err(e) = written {
        assert_eq!(e.kind(), std::io::ErrorKind::BrokenPipe, "write stdin: {e}");
    }
    child.wait_with_output().expect("binary finishes")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `command -` on `body` and asserts exit 2 with every pointer in stderr.
fn assert_invalid(command: &str, body: &str, pointers: &[&str]) {
    let o = run(&[command, "-"], body);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    assert!(o.stdout.is_empty(), "nothing on stdout for invalid input");
    for p in pointers {
        assert!(
            err.contains(&format!("  {p}: ")),
            "missing pointer {p} in:\n{err}"
        );
    }
}

fn tune_body(controller: &str, rest: &str) -> String {
    format!(r#"{{"robot": {BOUNDS}, "controller": {controller}, "q_d": [0.78, 1.05]{rest}}}"#)
}

#[test]
fn tune_on_the_paper_case_exits_0_with_the_contract_fields() {
    let o = run(&["tune", "-"], &tune_body(r#"{"kp": 500}"#, ""));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for field in [
        "certified",
        "gains",
        "performance_bound",
        "stability",
        "bounds",
        "optimizer",
        "verification",
    ] {
        assert!(v.get(field).is_some(), "missing {field}");
    }
    for field in ["kp", "kp_bar", "sigma_p", "s_max", "kd", "ki"] {
        assert!(v["gains"].get(field).is_some(), "missing gains.{field}");
    }
    for field in ["iterations", "residual", "converged", "cross_check"] {
        assert!(
            v["optimizer"].get(field).is_some(),
            "missing optimizer.{field}"
        );
    }
    for field in ["kd", "ki", "performance_bound", "relative_difference"] {
        assert!(
            v["optimizer"]["cross_check"].get(field).is_some(),
            "missing cross_check.{field}"
        );
    }
    assert_eq!(v["bounds"]["method"], "given");
    assert_eq!(v["stability"]["conditions"][2]["id"], "kasac.eq34");
    assert!(
        v["gains"]["kd"].is_array(),
        "per-joint fields are arrays in responses"
    );
}

#[test]
fn text_format_prints_a_condition_table() {
    let o = run(
        &["tune", "--format", "text", "-"],
        &tune_body(r#"{"kp": 500}"#, ""),
    );
    assert_eq!(o.status.code(), Some(0));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("✓  kasac.eq34"), "{out}");
    assert!(out.contains("CERTIFIED"));
    assert!(out.contains("performance bound"));
}

#[test]
fn kp_at_or_below_k_g_is_not_certified_not_an_error() {
    let o = run(&["tune", "-"], &tune_body(r#"{"kp": 75.46}"#, ""));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["certified"], false);
    assert_eq!(v["optimizer"]["status"], "infeasible");
    assert_eq!(v["stability"]["conditions"][0]["id"], "kasac.k1_positive");
    assert_eq!(v["stability"]["conditions"][0]["holds"], false);
    assert!(v["gains"]["kd"].is_null());

    let check = r#"{"robot": BOUNDS, "controller": {"kp": 50, "kd": 40, "ki": 100}}"#
        .replace("BOUNDS", BOUNDS);
    let o = run(&["check", "-"], &check);
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let failing: Vec<_> = v["conditions"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["holds"] == false)
        .map(|c| c["id"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(failing, ["kasac.k1_positive", "kasac.eq34"]);
    assert!(
        v["nearest_certified"].is_null(),
        "no K_D, K_I certify K_P < k_g"
    );
}

#[test]
fn a_failing_check_exits_1_and_offers_the_nearest_certified_gains() {
    let o = run(
        &[
            "check",
            concat!(env!("CARGO_MANIFEST_DIR"), "/examples/check_failing.json"),
        ],
        "",
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["certified"], false);
    assert!(v["nearest_certified"]["kd"].is_array());
    assert!(v["nearest_certified"]["ki"].is_array());
}

#[test]
fn not_json_is_rejected() {
    assert_invalid("tune", "{not json", &["(document)"]);
    assert_invalid("tune", "[1, 2]", &["(document)"]);
}

#[test]
fn an_out_of_range_number_is_rejected() {
    // JSON has no NaN or infinity; 1e400 is the way a non-finite number arrives.
    let o = run(&["tune", "-"], &tune_body(r#"{"kp": 1e400}"#, ""));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("out of range"), "{}", stderr(&o));
}

#[test]
fn a_number_beyond_the_numeric_range_names_its_field() {
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": 1e300}"#, ""),
        &["/controller/kp"],
    );
}

#[test]
fn negative_numbers_name_their_field() {
    let body = r#"{"robot": {"bounds": {"dof": 2, "lambda_max": -1, "k_c": -0.7, "k_g": 75.46}},
                   "controller": {"kp": [500, -3], "kp_bar": -1, "sigma_p": -0.5}, "q_d": [0.7, 1], "tau": -1, "u_max": [0, 10]}"#;
    assert_invalid(
        "tune",
        body,
        &[
            "/robot/bounds/lambda_max",
            "/robot/bounds/k_c",
            "/controller/kp/1",
            "/controller/kp_bar",
            "/controller/sigma_p",
            "/tau",
            "/u_max/0",
        ],
    );
}

#[test]
fn arrays_of_the_wrong_length_name_their_field() {
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": [500, 500, 500]}"#, r#", "q0": [0]"#),
        &["/controller/kp", "/q0"],
    );
    let body = r#"{"robot": BOUNDS, "controller": {"kp": 500, "kd": [1, 2, 3], "ki": 5}}"#
        .replace("BOUNDS", BOUNDS);
    assert_invalid("check", &body, &["/controller/kd"]);
}

#[test]
fn kd_or_ki_given_to_tune_is_rejected() {
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": 500, "kd": 37.4, "ki": 921.4}"#, ""),
        &["/controller/kd", "/controller/ki"],
    );
}

#[test]
fn unknown_fields_are_rejected() {
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": 500, "kpp": 3}"#, ""),
        &["/controller/kpp"],
    );
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": 500}"#, r#", "qd": 1"#),
        &["/qd"],
    );
    let body = r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46, "kg": 1}}, "controller": {"kp": 500}, "q_d": 1}"#;
    assert_invalid("tune", body, &["/robot/bounds/kg"]);
}

#[test]
fn a_missing_robot_is_rejected() {
    assert_invalid(
        "tune",
        r#"{"controller": {"kp": 500}, "q_d": 1}"#,
        &["/robot"],
    );
    assert_invalid(
        "check",
        r#"{"controller": {"kp": 500, "kd": 1, "ki": 1}}"#,
        &["/robot"],
    );
    assert_invalid(
        "tune",
        r#"{"robot": {}, "controller": {"kp": 500}, "q_d": 1}"#,
        &["/robot"],
    );
}

#[test]
fn missing_bounds_fields_and_gains_are_named() {
    let body = r#"{"robot": {"bounds": {"lambda_max": 1.33}}, "controller": {}}"#;
    assert_invalid(
        "tune",
        body,
        &[
            "/robot/bounds/dof",
            "/robot/bounds/k_c",
            "/robot/bounds/k_g",
            "/q_d",
        ],
    );
    let body = r#"{"robot": BOUNDS, "controller": {"kp": 500}}"#.replace("BOUNDS", BOUNDS);
    assert_invalid("check", &body, &["/controller/kd", "/controller/ki"]);
}

#[test]
fn a_wrong_type_names_its_field() {
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": "500"}"#, ""),
        &["/controller/kp"],
    );
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": [500, "x"]}"#, ""),
        &["/controller/kp/1"],
    );
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": 500, "law": "lqr"}"#, ""),
        &["/controller/law"],
    );
    let body = r#"{"robot": {"bounds": {"dof": 2.5, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}}, "controller": {"kp": 500}, "q_d": 1}"#;
    assert_invalid("tune", body, &["/robot/bounds/dof"]);
}

#[test]
fn lambda_min_above_lambda_max_is_rejected() {
    let body = r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "lambda_min": 2, "k_c": 0.7, "k_g": 75.46}}, "controller": {"kp": 500}, "q_d": 1}"#;
    assert_invalid("tune", body, &["/robot/bounds/lambda_min"]);
}

#[test]
fn the_kind_field_is_only_for_batch() {
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": 500}"#, r#", "kind": "tune""#),
        &["/kind"],
    );
}

#[test]
fn a_zero_step_cannot_be_tuned() {
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": 500}"#, r#", "q0": [0.78, 1.05]"#),
        &["/q_d"],
    );
    assert_invalid(
        "tune",
        &tune_body(r#"{}"#, r#", "q0": [0.78, 1.05], "u_max": 100"#),
        &["/u_max"],
    );
}

#[test]
fn tune_needs_kp_or_a_torque_limit() {
    assert_invalid("tune", &tune_body(r#"{}"#, ""), &["/controller/kp"]);
    let o = run(&["tune", "-"], &tune_body(r#"{}"#, r#", "u_max": 300"#));
    // Without a model or robot.bounds.gravity_max the statics of the limit cannot be
    // checked (issue #26): valid, not certified.
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["gains"]["kp_source"], "torque_limit_eq57");
    // Kasac (57): k_P = u_max/q_d,max = 300/1.05.
    let kp = v["gains"]["kp"][0].as_f64().unwrap();
    assert!((kp - 300.0 / 1.05).abs() < 1e-9, "{kp}");
}

#[test]
fn tune_refuses_laws_it_cannot_tune_and_gravity_laws_without_a_model() {
    // Bestaoui's laws (issue #15) need a model and take no gains: their gains come
    // from the pole and the inertia schedule.
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": 500, "law": "decentralised_pd"}"#, ""),
        &["/controller/kp", "/robot/bounds"],
    );
    // The gravity-compensated tuner (issue #12) shapes gains by M(q) and simulates:
    // it needs a model, computes K_P itself and needs the torque limit.
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": 500, "law": "pid_gravity_compensation"}"#, ""),
        &["/robot", "/controller/kp", "/u_max"],
    );
}

#[test]
fn arimoto_pid_needs_k_m_and_pd_has_no_ki() {
    let body = r#"{"robot": BOUNDS, "controller": {"law": "pid_gravity_compensation", "kp": 30, "kd": 5, "ki": 10, "s_max": 1}}"#.replace("BOUNDS", BOUNDS);
    assert_invalid("check", &body, &["/robot/bounds/k_m", "/controller/s_max"]);
    let body = r#"{"robot": BOUNDS, "controller": {"law": "pd_gravity_compensation", "kp": 30, "kd": 5, "ki": 10}}"#.replace("BOUNDS", BOUNDS);
    assert_invalid("check", &body, &["/controller/ki"]);
}

#[test]
fn options_of_the_other_command_are_rejected() {
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": 500}"#, r#", "required_margin": 0.1"#),
        &["/required_margin"],
    );
    let body = r#"{"robot": BOUNDS, "controller": {"kp": 500, "kd": 40, "ki": 100}, "optimizer": {"tolerance": 1e-9}}"#.replace("BOUNDS", BOUNDS);
    assert_invalid("check", &body, &["/optimizer"]);
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": 500}"#, r#", "optimizer": {"tolerance": 0}"#),
        &["/optimizer/tolerance"],
    );
}

#[test]
fn a_missing_file_is_invalid_input() {
    let o = run(&["tune", "/nonexistent/request.json"], "");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cannot read"));
}

#[test]
fn help_explains_each_subcommand_with_an_example() {
    for args in [
        vec!["--help"],
        vec!["tune", "--help"],
        vec!["check", "--help"],
    ] {
        let o = run(&args, "");
        assert_eq!(o.status.code(), Some(0));
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(out.contains("Example"), "{args:?}: {out}");
    }
}

#[test]
fn zero_gravity_is_answered_with_an_explanation_not_an_error() {
    // k_g = 0: Î (49) decreases as K_I → 0, so the optimum has no integral gain and
    // Kasac's certificate (K_I > 0) cannot hold.
    let body = r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 0}}, "controller": {"kp": 500}, "q_d": [0.78, 1.05]}"#;
    let o = run(&["tune", "-"], body);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["optimizer"]["status"], "infimum_at_zero_integral_gain");
    assert_eq!(
        v["stability"]["conditions"][0]["id"],
        "kasac.ki_positive_definite"
    );
    assert_eq!(v["stability"]["conditions"][0]["holds"], false);
    assert!(v["notes"][0].as_str().unwrap().contains("k_g = 0"));
}

// ------------------------------------------------------------------ model robots

const KASAC_2R_TUNE: &str = r#"{"robot": {"preset": "kasac_2r"}, "controller": {"kp": 500},
    "q_d": [0.7853981633974483, 1.0471975511965976]}"#;

#[test]
fn tune_on_a_preset_reports_sound_bounds_with_their_detail() {
    let o = run(&["tune", "-"], KASAC_2R_TUNE);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["bounds"]["method"], "sound");
    assert_eq!(v["stability"]["bounds_method"], "sound");
    assert_eq!(v["bounds"]["detail"]["source"], "preset kasac_2r");
    let lambda = v["bounds"]["lambda_max"].as_f64().expect("number");
    let estimate = v["bounds"]["detail"]["lambda_max"]["estimate"]
        .as_f64()
        .expect("number");
    // Reference notes: the arm's λ_max{M} is 1.33; the sound bound is at or above it.
    assert!(lambda >= estimate && estimate > 1.32 && estimate <= 1.33 + 1e-4);
}

#[test]
fn sampled_bounds_never_certify() {
    let body = KASAC_2R_TUNE.replace(
        r#""preset": "kasac_2r""#,
        r#""preset": "kasac_2r", "bounds_method": "sampled""#,
    );
    let o = run(&["tune", "-"], &body);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["certified"], false);
    assert_eq!(v["stability"]["conditions_hold"], true);
    assert_eq!(v["bounds"]["method"], "sampled");
    assert!(
        v["stability"]["guarantee"]
            .as_str()
            .expect("text")
            .contains("not a guarantee")
    );
}

#[test]
fn model_robot_errors_name_their_fields() {
    assert_invalid(
        "tune",
        r#"{"robot": {"preset": "puma"}, "controller": {"kp": 500}, "q_d": 0.5}"#,
        &["/robot/preset"],
    );
    assert_invalid(
        "tune",
        r#"{"robot": {"preset": "planar_2r", "params": {"l1": -1, "mass": 2}}, "controller": {"kp": 500}, "q_d": 0.5}"#,
        &["/robot/params/l1", "/robot/params/mass", "/robot/params/l2"],
    );
    assert_invalid(
        "tune",
        r#"{"robot": {"preset": "pelican", "params": {"l1": 1}}, "controller": {"kp": 500}, "q_d": 0.5}"#,
        &["/robot/params"],
    );
    assert_invalid(
        "tune",
        r#"{"robot": {"preset": "pelican", "payload": {"mass": 3, "range": [0, 1]}, "bounds_method": "guess"}, "controller": {"kp": 500}, "q_d": 0.5}"#,
        &["/robot/payload/mass", "/robot/bounds_method"],
    );
    assert_invalid(
        "tune",
        r#"{"robot": {"preset": "pelican", "bounds": {"dof": 2, "lambda_max": 1, "k_c": 1, "k_g": 1}}, "controller": {"kp": 500}, "q_d": 0.5}"#,
        &["/robot"],
    );
    assert_invalid(
        "tune",
        r#"{"robot": {"urdf": "<robot name='x'><link name='a'/></robot>"}, "controller": {"kp": 500}, "q_d": 0.5}"#,
        &["/robot/urdf"],
    );
    assert_invalid(
        "tune",
        r#"{"robot": {"urdf": "<robot name='x'><link name='a'/></robot>", "tip": "b", "gravity": [0, 0]}, "controller": {"kp": 500}, "q_d": 0.5}"#,
        &["/robot/gravity"],
    );
    // Per-joint fields are checked against the model's dof.
    assert_invalid(
        "tune",
        r#"{"robot": {"preset": "pelican"}, "controller": {"kp": 500}, "q_d": [0.1, 0.2, 0.3]}"#,
        &["/q_d"],
    );
    assert_invalid(
        "bounds",
        r#"{"robot": {"bounds": {"dof": 2}}}"#,
        &["/robot/bounds"],
    );
    assert_invalid(
        "bounds",
        r#"{"robot": {"preset": "pelican"}, "extra": 1}"#,
        &["/extra"],
    );
}

#[test]
fn bounds_of_a_preset_with_the_sampled_method() {
    let o = run(
        &["bounds", "-"],
        r#"{"robot": {"preset": "pelican", "bounds_method": "sampled"}}"#,
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    for key in [
        "dof",
        "lambda_max",
        "lambda_min",
        "k_c",
        "k_g",
        "k_m",
        "method",
    ] {
        assert!(v.get(key).is_some(), "bounds response lacks {key}");
    }
    assert_eq!(v["method"], "sampled");
    // Reference notes: the Pelican's λ_max{M} = 0.36143.
    let l = v["lambda_max"].as_f64().expect("number");
    assert!((l - 0.36143).abs() < 1e-4);
    assert!(v["detail"]["lambda_max"]["at_q"].is_array());
}

#[test]
fn presets_lists_every_contract_preset_with_its_source() {
    let o = run(&["presets"], "");
    assert_eq!(o.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let names: Vec<&str> = v
        .as_array()
        .expect("list")
        .iter()
        .map(|p| p["name"].as_str().expect("name"))
        .collect();
    assert_eq!(
        names,
        [
            "pelican",
            "kasac_2r",
            "stanford_arm_3",
            "planar_2r",
            "arimoto_3dof"
        ]
    );
    for p in v.as_array().expect("list") {
        assert!(!p["source"].as_str().expect("source").is_empty());
        assert!(
            !p["angle_convention"]
                .as_str()
                .expect("convention")
                .is_empty()
        );
    }
}

// ------------------------------------------------------------------ simulate

const SIMULATE_KASAC_2R: &str = r#"{"robot": {"preset": "kasac_2r"},
    "controller": {"kp": 500, "kd": 37.848, "ki": 916.47},
    "q_d": [0.7853981633974483, 1.0471975511965976], "t_final": 3, "samples": 50}"#;

#[test]
fn simulate_returns_the_contract_report() {
    let o = run(&["simulate", "-"], SIMULATE_KASAC_2R);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["status"], "settled");
    for key in [
        "i1",
        "i2",
        "index",
        "overshoot",
        "settling_time",
        "final_error",
        "peak_torque",
        "torque_limit_exceeded",
    ] {
        assert!(v["metrics"].get(key).is_some(), "metrics lacks {key}");
    }
    assert_eq!(v["bound_holds"], true);
    assert_eq!(v["lyapunov_nonincreasing"], true);
    assert_eq!(v["integrator"]["method"], "dopri5");
    assert_eq!(v["trajectory"]["t"].as_array().expect("t").len(), 50);
    assert_eq!(v["trajectory"]["q"][0].as_array().expect("q row").len(), 2);
}

#[test]
fn an_unstable_rk4_step_is_invalid_input_with_the_step_that_works() {
    let body = SIMULATE_KASAC_2R.replace(
        r#""t_final": 3"#,
        r#""t_final": 3, "integrator": {"method": "rk4", "dt": 0.01}"#,
    );
    let o = run(&["simulate", "-"], &body);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("/integrator/dt") && err.contains("use dt ≤"),
        "{err}"
    );
}

#[test]
fn simulate_field_errors_name_their_pointers() {
    assert_invalid(
        "simulate",
        r#"{"robot": {"preset": "kasac_2r"}, "controller": {"kp": 500, "kd": 37.8, "ki": 916},
            "q_d": [0.78, 1.04], "t_final": -1, "samples": 1.5, "friction": {"viscous": [1, 2, 3]},
            "integrator": {"method": "euler"}}"#,
        &[
            "/t_final",
            "/samples",
            "/friction/viscous",
            "/integrator/method",
        ],
    );
    assert_invalid(
        "simulate",
        r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1, "k_c": 1, "k_g": 1}}, "controller": {"kp": 1, "kd": 1, "ki": 1}, "q_d": 0.5}"#,
        &["/robot/bounds"],
    );
    assert_invalid(
        "tune",
        &tune_body(r#"{"kp": 500}"#, r#", "t_final": 2"#),
        &["/t_final"],
    );
}

#[test]
fn tune_on_a_model_attaches_a_verification_that_confirms_the_certificate() {
    let o = run(&["tune", "-"], KASAC_2R_TUNE);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let ver = &v["verification"];
    assert_eq!(ver["status"], "settled");
    assert_eq!(ver["bound_holds"], true, "index ≤ Î (Kasac (49))");
    assert_eq!(ver["lyapunov_nonincreasing"], true);
    let index = ver["metrics"]["index"].as_f64().expect("index");
    assert!(index <= v["performance_bound"].as_f64().expect("Î"));
}

#[test]
fn a_nan_rpy_in_a_urdf_exits_2_naming_the_joint_not_101() {
    // Was: nalgebra's SVD panicked ("Singular value was NaN") in the bounds: exit 101.
    let urdf =
        include_str!("fixtures/arm3.urdf").replace(r#"rpy="0.05 0.1 -0.2""#, r#"rpy="NaN 0 0""#);
    let body = serde_json::json!({"robot": {"urdf": urdf}}).to_string();
    assert_invalid("bounds", &body, &["/robot/urdf"]);
    let err = stderr(&run(&["bounds", "-"], &body));
    assert!(
        err.contains("joint shoulder_pitch: origin rpy[0] must be finite, got NaN"),
        "{err}"
    );
}

#[test]
fn a_duplicate_json_key_exits_2_naming_its_pointer() {
    // Was: the last "kp" silently won.
    let body = tune_body(r#"{"kp": 500, "kp_bar": 100, "kp": 5}"#, "");
    assert_invalid("tune", &body, &["/controller/kp"]);
    let err = stderr(&run(&["tune", "-"], &body));
    assert!(err.contains(r#"duplicate key "kp""#), "{err}");
}

/// Issue #11: a long bounds run says on stderr that it is alive (plain lines when
/// stderr is not a terminal), and stdout carries only the result.
#[test]
fn a_long_bounds_run_reports_progress_on_stderr_only() {
    let urdf = std::fs::read_to_string(format!(
        "{}/tests/fixtures/arm6.urdf",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("fixture");
    let body = format!(
        r#"{{"robot": {{"urdf": {}, "bounds_options": {{"time_limit": 6, "tolerance": 0.0001, "max_boxes": 10000000}}}}}}"#,
        serde_json::to_string(&urdf).expect("json")
    );
    let out = run(&["bounds", "-"], &body);
    assert_eq!(out.status.code(), Some(0));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("gaintune: working, 5 s"), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("stdout is JSON only");
    assert_eq!(report["dof"], 6);
}

#[test]
fn a_gravity_compensated_tune_prints_its_gains_search_and_verdict_as_text() {
    // The Pelican preset (sound bounds in well under a second), PID with gravity
    // compensation tuned within its torque limits (issue #12).
    let o = run(
        &["tune", "--format", "text", "-"],
        r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pid_gravity_compensation"},
            "q_d": [0.5, 0.4], "u_max": [150, 15]}"#,
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{out}{}", stderr(&o));
    assert!(out.starts_with("CERTIFIED"), "{out}");
    for part in [
        "law: pid_gravity_compensation",
        "K_I",
        " chosen",
        "verification",
    ] {
        assert!(out.contains(part), "missing {part:?} in:\n{out}");
    }
}

/// `--urdf FILE` (and `--tip`) put a URDF into the request as `robot.urdf`, so that
/// nobody escapes a URDF into a JSON string by hand (issue #12); a request that
/// already names its robot, or `--tip` alone, is refused.
#[test]
fn urdf_flag_puts_the_file_into_the_request() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/arm3.urdf");
    let o = run(
        &["bounds", "--urdf", urdf, "--tip", "tool", "-"],
        r#"{"robot": {"bounds_method": "sampled", "bounds_options": {"samples": 50}}}"#,
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["dof"], 3);
    assert!(
        v["detail"]["source"]
            .as_str()
            .is_some_and(|s| s.starts_with("urdf")),
        "{}",
        v["detail"]["source"]
    );
    let o = run(
        &["check", "--urdf", urdf, "-"],
        r#"{"robot": {"preset": "pelican"}, "controller": {"kp": 1}}"#,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("robot.preset"), "{}", stderr(&o));
    let o = run(&["check", "--tip", "tool0", "-"], "{}");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--urdf"), "{}", stderr(&o));
    // A repeated key is still refused by the contract, not collapsed on the way.
    let o = run(
        &["bounds", "--urdf", urdf, "-"],
        r#"{"robot": {"bounds_method": "sampled", "bounds_method": "sound"}}"#,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// Regression (issue #26): `--urdf` refused a request with bounds recorded by an
/// earlier `bounds` run of that URDF (`robot.bounds` with its `model_hash`), the
/// README's way of keeping bounds in CI; bounds without a hash still exclude it.
#[test]
fn urdf_flag_takes_bounds_recorded_with_its_model_hash() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/pelican.urdf");
    let o = run(&["bounds", "--urdf", urdf, "-"], r#"{"robot": {}}"#);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let record = serde_json::json!({
        "dof": b["dof"], "lambda_max": b["lambda_max"], "lambda_min": b["lambda_min"],
        "k_c": b["k_c"], "k_g": b["k_g"], "k_m": b["k_m"],
        "model_hash": b["detail"]["model_hash"],
    });
    let body = serde_json::json!({
        "robot": {"bounds": record},
        "controller": {"law": "pid_gravity_compensation", "kp": 60, "kd": 6, "ki": 5},
        "q_d": [0.3, 0.2],
    })
    .to_string();
    let o = run(&["check", "--urdf", urdf, "-"], &body);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["bounds_method"], "sound", "the record is proved: {v}");
    let o = run(
        &["check", "--urdf", urdf, "-"],
        &tune_body(r#"{"kp": 500, "kd": 37, "ki": 900}"#, ""),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("robot.bounds"), "{}", stderr(&o));
}
