//! Tuning PD and PID with gravity compensation on real arms (issue #12): the tuner's
//! chosen gains are certified, and an independent `check` and `simulate` of them (the
//! public commands, a tighter integrator, a longer run) agree.

mod common;

use common::*;
use gaintune::commands;
use gaintune::contract;
use gaintune::laws::LawName;
use gaintune::laws::arimoto::tune::{
    GravityTuneResult, GravityTuneSettings, GravityTuneTask, tune,
};
use gaintune::work::WorkLimit;

struct Arm {
    urdf: String,
    tip: &'static str,
    q0: Vec<f64>,
    q_d: Vec<f64>,
    u_max: Vec<f64>,
}

fn fixture(file: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/tests/fixtures/{file}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("fixture")
}

/// The UR5 of issue #12: from (0, −π/2, π/2, −π/2, −π/2, 0), 0.4 rad on every joint,
/// u_max 150 ×3, 28 ×3 N m (the UR5's rated joint torques).
fn ur5() -> Arm {
    let h = std::f64::consts::FRAC_PI_2;
    let q0 = vec![0.0, -h, h, -h, -h, 0.0];
    Arm {
        urdf: fixture("ur5.urdf"),
        tip: "tool0",
        q_d: q0.iter().map(|q| q + 0.4).collect(),
        q0,
        u_max: vec![150.0, 150.0, 150.0, 28.0, 28.0, 28.0],
    }
}

/// The Panda of issue #12: from its ready pose, 0.3 rad on every joint (inside its
/// limits), u_max 87 ×4, 12 ×3 N m (Franka's datasheet).
fn panda() -> Arm {
    let q0 = vec![0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
    Arm {
        urdf: fixture("panda.urdf"),
        tip: "panda_link8",
        q_d: q0.iter().map(|q| q + 0.3).collect(),
        q0,
        u_max: vec![87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0],
    }
}

fn robot_json(arm: &Arm) -> String {
    format!(
        r#"{{"urdf": {}, "tip": "{}", "bounds_options": {{"time_limit": 3}}}}"#,
        serde_json::to_string(&arm.urdf).expect("json"),
        arm.tip
    )
}

fn run(arm: &Arm, law: LawName, u_max: &[f64]) -> GravityTuneResult {
    run_recorded(arm, law, u_max).0
}

/// [`run`], and the robot with the bounds the tune used recorded (with their model
/// hash), so that a later `check` judges the gains on the same bounds: the bounds
/// search is time-limited, so two searches on a loaded machine need not agree.
fn run_recorded(arm: &Arm, law: LawName, u_max: &[f64]) -> (GravityTuneResult, String) {
    run_recorded_with(arm, u_max, &GravityTuneSettings::new(law))
}

/// [`run_recorded`] with the tuner's `settings`.
fn run_recorded_with(
    arm: &Arm,
    u_max: &[f64],
    settings: &GravityTuneSettings,
) -> (GravityTuneResult, String) {
    let robot =
        contract::bounds_request(&format!(r#"{{"robot": {}}}"#, robot_json(arm))).expect("robot");
    let (bounds, _) = robot.bounds().expect("bounds");
    let recorded = format!(
        r#"{{"urdf": {}, "tip": "{}", "bounds": {{"dof": {}, "lambda_max": {:?}, "lambda_min": {:?}, "k_c": {:?}, "k_g": {:?}, "k_m": {:?}, "model_hash": "{}"}}}}"#,
        serde_json::to_string(&arm.urdf).expect("json"),
        arm.tip,
        arm.q_d.len(),
        bounds.mass_matrix_max_eigenvalue(),
        bounds.mass_matrix_min_eigenvalue().expect("a sound λ_min"),
        bounds.coriolis_bound(),
        bounds.gravity_lipschitz(),
        bounds.inertia_derivative_bound().expect("k_m"),
        robot.model_hash()
    );
    let model = robot.nominal();
    let plants = vec![model.clone()];
    let task = GravityTuneTask {
        disturbance: None,
        motors: None,
        controller_model: &model,
        plants: &plants,
        bounds: &bounds,
        q_d: &arm.q_d,
        q0: &arm.q0,
        u_max,
        tau: 0.01,
        payload_range: robot.payload_range,
        friction: None,
        model: None,
        controller_period: None,
    };
    (tune(&task, settings, &WorkLimit::none()), recorded)
}

fn list(v: &[f64]) -> String {
    serde_json::to_string(v).expect("json")
}

/// The chosen gains meet the issue's aim, and the public `check` (law-neutral
/// conditions included: M ≻ 0 by the sound λ_min, full-turn bounds, recorded from
/// the tune's own search and re-checked against the model) certifies them, and a
/// `simulate` of 5 s with a tighter integrator settles with the torques in limit.
fn assert_aim(arm: &Arm, law: LawName) {
    let (r, recorded) = run_recorded(arm, law, &arm.u_max);
    let chosen = r
        .chosen
        .unwrap_or_else(|| panic!("{}: nothing chosen: {:?}", arm.tip, r.notes));
    let c = &r.candidates[chosen];
    assert!(
        c.admissible && c.certificate.certified,
        "{}: {:?}",
        arm.tip,
        c.certificate.reasons
    );
    assert!(
        c.settling_time.is_some_and(|t| t <= 3.0),
        "{}: {:?}",
        arm.tip,
        c.settling_time
    );
    assert!(
        // Issue #28: the chosen candidate keeps the default headroom 0.9 of u_max.
        c.overshoot_ratio <= 0.05 && c.torque_ratio <= 0.905,
        "{}",
        arm.tip
    );
    // The chosen point is on the Pareto front, and no admissible candidate has a
    // lower index.
    assert!(c.pareto);
    assert!(
        r.candidates
            .iter()
            .filter(|o| o.admissible)
            .all(|o| o.index >= c.index)
    );
    let g = &c.gains;
    let ki = if law == LawName::PidGravityCompensation {
        format!(r#", "ki": {}"#, list(&g.ki))
    } else {
        String::new()
    };
    let request = format!(
        r#"{{"robot": {}, "controller": {{"law": "{}", "kp": {}, "kd": {}{ki}}},
            "q_d": {}, "q0": {}, "u_max": {}}}"#,
        recorded,
        law.name(),
        list(&g.kp),
        list(&g.kd),
        list(&arm.q_d),
        list(&arm.q0),
        list(&arm.u_max)
    );
    let report = check_json(&request);
    assert!(
        report.certified,
        "{}: check says {:?}",
        arm.tip, report.reasons
    );
    let sim_request = request.replacen(
        r#""u_max""#,
        r#""t_final": 5, "integrator": {"method": "dopri5", "rtol": 1e-10, "atol": 1e-12}, "u_max""#,
        1,
    );
    let raw = contract::parse_request(&sim_request).expect("simulate request parses");
    let problem = contract::simulate_problem(&raw).expect("simulate request is valid");
    let s = commands::simulate(&problem).expect("runs");
    assert!(
        s.passed,
        "{}: {:?} {:?}",
        arm.tip, s.status, s.metrics.settling_time
    );
    assert!(!s.metrics.torque_limit_exceeded);
    for (i, t) in s.metrics.settling_time.iter().enumerate() {
        assert!(t.is_some_and(|t| t <= 3.0), "{} joint {i}: {t:?}", arm.tip);
    }
}

#[test]
fn the_ur5_of_issue_12_gets_certified_pid_gains_that_settle_within_3_s() {
    assert_aim(&ur5(), LawName::PidGravityCompensation);
}

#[test]
fn the_panda_of_issue_12_gets_certified_pd_gains_that_settle_within_3_s() {
    assert_aim(&panda(), LawName::PdGravityCompensation);
}

#[test]
fn a_torque_limit_below_gravity_is_explained_not_tuned() {
    // 20 N m cannot hold the UR5's shoulder (about 45 N m of gravity on this motion).
    let arm = ur5();
    let mut u_max = arm.u_max.clone();
    u_max[1] = 20.0;
    let r = run(&arm, LawName::PdGravityCompensation, &u_max);
    assert!(r.chosen.is_none() && r.candidates.is_empty());
    assert!(
        r.notes
            .iter()
            .any(|n| n.starts_with("joint 1: gravity needs")),
        "{:?}",
        r.notes
    );
}

fn tune_request(arm: &Arm, law: &str, extra: &str) -> String {
    format!(
        r#"{{"robot": {}, "controller": {{"law": "{law}"}}, "q_d": {}, "q0": {}, "u_max": {}{extra}}}"#,
        robot_json(arm),
        list(&arm.q_d),
        list(&arm.q0),
        list(&arm.u_max)
    )
}

fn tune_json(json: &str) -> contract::TuneOutcome {
    let raw = contract::parse_request(json).expect("request parses");
    let request = contract::tune_request_within(&raw, &WorkLimit::none()).expect("valid");
    commands::tune_request_within(&request, &WorkLimit::none())
}

fn tune_error(json: &str) -> gaintune::InvalidInput {
    let raw = contract::parse_request(json).expect("request parses");
    contract::tune_request_within(&raw, &WorkLimit::none()).expect_err("refused")
}

#[test]
fn tune_answers_the_ur5_request_of_issue_12_certified_with_a_passing_verification() {
    let arm = ur5();
    let outcome = tune_json(&tune_request(&arm, "pid_gravity_compensation", ""));
    let contract::TuneOutcome::GravityCompensated(r) = &outcome else {
        panic!("a gravity-compensated response");
    };
    assert!(r.certified, "{:?} {:?}", r.reasons, r.notes);
    let g = r.gains.as_ref().expect("gains");
    assert_eq!(g.kp.len(), 6);
    assert!(g.ki.iter().all(|&c| c > 0.0));
    let v = r.verification.as_ref().expect("verified");
    assert!(v.passed && !v.metrics.torque_limit_exceeded);
    // Long enough for the requested settling (default max(5, 2 · 3) s), and named.
    assert_eq!(v.t_final, 6.0);
    let names = [
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    ];
    assert_eq!(v.joints, names);
    assert_eq!(v.plant_payload, Some(0.0));
    assert!(v.settle_band.iter().all(|b| (b - 0.008).abs() < 1e-12));
    let detail = r.bounds.detail.as_ref().expect("model bounds");
    assert_eq!(detail.joints, names);
    assert_eq!(detail.tip.as_deref(), Some("tool0"));
    assert!(r.payload_verifications.is_empty());
    let s = r.stability.as_ref().expect("certificate");
    // The law-neutral conditions are there: M ≻ 0 proved on the model.
    assert!(
        s.conditions
            .iter()
            .any(|c| c.id == "model.mass_matrix_positive_definite" && c.holds)
    );
    assert!(
        r.tuning
            .chosen
            .is_some_and(|i| r.tuning.candidates[i].pareto)
    );
    // The front is a trade-off, not one point: more margin costs index (the sweep
    // remakes the best gains' repairs with larger margins; issue #12).
    let mut front: Vec<_> = r.tuning.candidates.iter().filter(|c| c.pareto).collect();
    front.sort_by(|a, b| a.margin.partial_cmp(&b.margin).expect("finite"));
    assert!(front.len() >= 3, "{} points on the front", front.len());
    for w in front.windows(2) {
        assert!(w[1].margin > w[0].margin && w[1].index > w[0].index);
    }
    // No NaN or ∞ reaches the JSON (serde would write null where a number is due).
    let json = serde_json::to_string(&outcome).expect("serialises");
    assert!(!json.contains("NaN") && !json.contains("inf"));
}

#[test]
fn a_gravity_tune_request_names_each_wrong_field() {
    let arm = ur5();
    let cases: [(String, &str); 9] = [
        (
            r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1.3, "k_c": 0.7, "k_g": 75, "k_m": 0.5}}, "controller": {"law": "pd_gravity_compensation"}, "q_d": 0.5, "u_max": 100}"#.to_string(),
            "/robot",
        ),
        (
            tune_request(&arm, "pd_gravity_compensation", "").replace(r#", "u_max": [150.0,150.0,150.0,28.0,28.0,28.0]"#, ""),
            "/u_max",
        ),
        (
            tune_request(&arm, "pd_gravity_compensation", "").replace(r#""law": "pd_gravity_compensation""#, r#""law": "pd_gravity_compensation", "kp": 100"#),
            "/controller/kp",
        ),
        (
            tune_request(&arm, "pid_gravity_compensation", r#", "tuning": {"max_overshoot": 2}"#),
            "/tuning/max_overshoot",
        ),
        (
            tune_request(&arm, "pid_gravity_compensation", r#", "tuning": {"max_simulations": 2.5}"#),
            "/tuning/max_simulations",
        ),
        (
            tune_request(&arm, "saturated_pid", r#", "tuning": {"margin": 0.2}"#),
            "/tuning",
        ),
        (
            // Shorter than the settling it must verify.
            tune_request(&arm, "pid_gravity_compensation", r#", "t_final": 2"#),
            "/t_final",
        ),
        (
            tune_request(&arm, "pid_gravity_compensation", r#", "t_final": 1e4"#),
            "/t_final",
        ),
        (
            r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1.3, "k_c": 0.7, "k_g": 75, "k_m": 0.5}}, "controller": {"kp": 500}, "q_d": 0.5, "u_max": 1000, "t_final": 8}"#.to_string(),
            "/t_final",
        ),
    ];
    for (json, pointer) in cases {
        let e = tune_error(&json);
        assert!(
            e.errors.iter().any(|f| f.pointer == pointer),
            "{pointer}: {e}"
        );
    }
}

fn pelican_gravity(law: &str, robot_extra: &str) -> contract::GravityTuneResponse {
    pelican_gravity_with(law, robot_extra, "")
}

fn pelican_gravity_with(
    law: &str,
    robot_extra: &str,
    extra: &str,
) -> contract::GravityTuneResponse {
    let json = format!(
        r#"{{"robot": {{"preset": "pelican"{robot_extra}}}, "controller": {{"law": "{law}"}},
            "q_d": [0.5, 0.4], "u_max": [150, 15]{extra}}}"#
    );
    match tune_json(&json) {
        contract::TuneOutcome::GravityCompensated(r) => *r,
        contract::TuneOutcome::Kasac(_) => panic!("a gravity-compensated response"),
    }
}

/// Regression (review of issue #12): with a payload range the controller compensates
/// only the nominal payload's gravity, so PD settled with an offset at the heavy end
/// and was still certified. PD is not certified on a range, by `tune` or `check`
/// (the PID is, through the disturbance bound of issue #16: the next test).
#[test]
fn a_payload_range_is_not_certified_with_gravity_compensation() {
    let range = r#", "payload": {"mass": 0.05, "range": [0, 0.1]}"#;
    {
        let law = "pd_gravity_compensation";
        let r = pelican_gravity_with(law, range, r#", "t_final": 7"#);
        assert!(!r.certified, "{law}");
        // The verification runs at the nominal payload and at both ends of the
        // range, for the requested t_final.
        let v = r.verification.as_ref().expect("verified");
        assert_eq!((v.plant_payload, v.t_final), (Some(0.05), 7.0));
        let ends: Vec<_> = r
            .payload_verifications
            .iter()
            .map(|v| (v.plant_payload, v.t_final))
            .collect();
        assert_eq!(ends, [(Some(0.0), 7.0), (Some(0.1), 7.0)], "{law}");
        // Not certified, but the gains that meet every simulated aim are offered.
        assert!(r.tuning.chosen.is_none() && r.gains.is_some(), "{law}");
        let proposed = r.tuning.proposed.expect("a proposal");
        assert!(r.tuning.candidates[proposed].meets_aims);
        assert!(r.reasons.iter().any(|x| x == "tuning.no_admissible_gains"));
        assert!(
            r.reasons
                .iter()
                .any(|x| x == "arimoto.payload_range_inexact_compensation"),
            "{law}: {:?}",
            r.reasons
        );
        let c = check_json(&format!(
            r#"{{"robot": {{"preset": "pelican"{range}}}, "controller": {{"law": "{law}", "kp": 200, "kd": 20}}, "q_d": [0.5, 0.4]}}"#
        ));
        for reason in [
            "arimoto.payload_range_inexact_compensation",
            "arimoto.pd_disturbance",
        ] {
            assert!(
                c.reasons.iter().any(|x| x == reason),
                "check {law}: {:?}",
                c.reasons
            );
        }
    }
}

/// Issue #16: the payload range's gravity error is a disturbance of Arimoto–Miyazaki
/// (19)–(21) with a proved k₁ and the bias at each end, so the PID (whose integral
/// learns the bias) is certified on the range when the disturbance conditions hold:
/// the certificate says how, and the verification at both ends settles.
#[test]
fn a_payload_range_is_certified_for_the_pid_by_its_disturbance_bound() {
    let range = r#", "payload": {"mass": 0.05, "range": [0, 0.1]}"#;
    let r = pelican_gravity_with("pid_gravity_compensation", range, "");
    assert!(r.certified, "{:?}", r.reasons);
    let ends: Vec<_> = r
        .payload_verifications
        .iter()
        .map(|v| (v.plant_payload, v.passed))
        .collect();
    assert_eq!(ends, [(Some(0.0), true), (Some(0.1), true)]);
    let c = check_json(&format!(
        r#"{{"robot": {{"preset": "pelican"{range}}}, "controller": {{"law": "pid_gravity_compensation", "kp": 200, "kd": 20, "ki": 5}}, "q_d": [0.5, 0.4]}}"#
    ));
    assert!(c.certified, "{:?}", c.reasons);
    let ids: Vec<String> = c.conditions.iter().map(|c| c.id.to_string()).collect();
    for id in [
        "arimoto.disturbance_damping",
        "arimoto.disturbance_alpha",
        "arimoto.initial_state_in_domain",
    ] {
        assert!(ids.iter().any(|x| x == id), "{id} missing from {ids:?}");
    }
    // A disturbance stiffer than the loop (k₁ = 50 N m/rad against B = 200, A = 20)
    // fails (35)'s definiteness; one whose velocity part beats the damping (k₂λ_max ≈
    // 36 > ½λ_m{A} = 10) fails the damping condition.
    for (extra, id) in [
        (
            r#", "disturbance": {"k1": 50}"#,
            "arimoto.disturbance_alpha",
        ),
        (
            r#", "disturbance": {"k2": 100}"#,
            "arimoto.disturbance_damping",
        ),
    ] {
        let weak = check_json(&format!(
            r#"{{"robot": {{"preset": "pelican"{range}}}, "controller": {{"law": "pid_gravity_compensation", "kp": 200, "kd": 20, "ki": 5}}, "q_d": [0.5, 0.4]{extra}}}"#
        ));
        assert!(!weak.certified, "{extra}");
        assert!(
            weak.reasons.iter().any(|x| x == id),
            "{extra}: {:?}",
            weak.reasons
        );
    }
}

/// Regression (review of issue #12): candidates read as certified and admissible
/// where the model blocked every certificate (a prismatic joint, the joint-limits
/// domain); and with sampled bounds the only reason given was
/// `tuning.no_admissible_gains`, not what blocks them.
#[test]
fn candidates_carry_the_models_blockers_and_the_reasons_name_them() {
    let r = pelican_gravity(
        "pd_gravity_compensation",
        r#", "bounds_options": {"domain": "joint_limits"}"#,
    );
    assert!(!r.certified);
    assert!(
        r.reasons.iter().any(|x| x == "bounds.domain_joint_limits"),
        "{:?}",
        r.reasons
    );
    assert!(
        r.tuning
            .candidates
            .iter()
            .all(|c| !c.certified && !c.admissible && !c.pareto)
    );
    // Regression (review of issue #12): `chosen` pointed at a candidate the model's
    // blockers made inadmissible. Now nothing is chosen; the best one that meets the
    // aims is proposed, uncertified.
    assert_eq!(r.tuning.chosen, None);
    let proposed = r.tuning.proposed.expect("a proposal");
    assert!(r.tuning.candidates[proposed].meets_aims);
    assert!(r.reasons.iter().any(|x| x == "tuning.no_admissible_gains"));
    let r = pelican_gravity("pd_gravity_compensation", r#", "bounds_method": "sampled""#);
    assert!(
        r.reasons.iter().any(|x| x == "bounds.sampled"),
        "{:?}",
        r.reasons
    );
}

/// Review of issue #31: a candidate simulation stopped by its own time budget (the
/// machine's speed deciding the search's figures) carries the run's sentence, which
/// the tuning report's `clock_cut` and the answer's top-level one name; a budget of
/// 1 ns stops every run at once.
#[test]
fn candidates_stopped_by_their_time_budget_say_so() {
    let arm = ur5();
    let mut settings = GravityTuneSettings::new(LawName::PdGravityCompensation);
    settings.candidate_time_limit = std::time::Duration::from_nanos(1);
    settings.max_simulations = 3;
    let (r, _) = run_recorded_with(&arm, &arm.u_max, &settings);
    assert!(!r.candidates.is_empty(), "{:?}", r.notes);
    for c in &r.candidates {
        let cut = c.clock_cut.as_deref().unwrap_or("");
        assert!(cut.contains("this machine's speed decided"), "{cut:?}");
        assert!(!c.simulated);
    }
    assert!(r.chosen.is_none());
    // The default budget stops nothing here.
    settings.candidate_time_limit = GravityTuneSettings::new(settings.law).candidate_time_limit;
    let (r, _) = run_recorded_with(&arm, &arm.u_max, &settings);
    assert!(!r.candidates.is_empty());
    assert!(r.candidates.iter().all(|c| c.clock_cut.is_none()));
}
