//! Certificates that cannot lie (issue #10): one regression test per gap the review
//! found, each failing on the code before its fix, plus the inequality the sufficient
//! form of Kasac's Property 5 rests on, as a property test.

mod common;

use common::*;
use gaintune::commands;
use gaintune::contract;
use gaintune::gains::Saturation;
use gaintune::report::Condition;
use proptest::prelude::*;

fn invalid(json: &str) -> gaintune::InvalidInput {
    let raw = contract::parse_request(json).expect("parses");
    match contract::check_problem(&raw) {
        Err(e) => e,
        Ok(_) => panic!("accepted: {json}"),
    }
}

/// The Pelican URDF with both joints revolute and limited to ±0.3 rad, gravity in
/// the links' plane (the issue's demonstration).
fn limited_pelican() -> String {
    let urdf = std::fs::read_to_string(format!(
        "{}/tests/fixtures/pelican.urdf",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("fixture");
    let limit = r#"<limit lower="-0.3" upper="0.3" effort="100" velocity="10"/>"#;
    urdf.replace(r#"type="continuous""#, r#"type="revolute""#)
        .replace(
            r#"<axis xyz="0 0 1"/></joint>"#,
            &format!(r#"<axis xyz="0 0 1"/>{limit}</joint>"#),
        )
}

fn pelican_robot(domain: &str) -> String {
    format!(
        r#"{{"urdf": {}, "gravity": [0, -9.81, 0], "bounds_options": {{"domain": "{domain}"}}}}"#,
        serde_json::to_string(&limited_pelican()).expect("json")
    )
}

fn bounds_of(robot: &str) -> contract::BoundsReport {
    let robot = contract::bounds_request(&format!(r#"{{"robot": {robot}}}"#)).expect("valid");
    commands::bounds(&robot).expect("bounds")
}

#[test]
fn bounds_cover_a_full_turn_whatever_the_joint_limits() {
    let full = bounds_of(&pelican_robot("full_turn"));
    let limited = bounds_of(&pelican_robot("joint_limits"));
    // Reference notes: the Pelican's tight k_g over all postures is 11.986.
    assert!(full.k_g >= 11.986, "full turn k_g {}", full.k_g);
    assert!(limited.k_g < 5.0, "joint-limit k_g {}", limited.k_g);
    let d = full.detail.expect("detail");
    assert_eq!(d.domain_kind.name(), "full_turn");
    let pi = std::f64::consts::PI;
    assert!(
        d.domain
            .iter()
            .all(|[lo, hi]| *lo <= -pi + 1e-12 && *hi >= pi - 1e-12)
    );
}

#[test]
fn bounds_over_the_joint_limits_never_certify() {
    // The issue's gains: certified, "global", on the ±0.3 rad box, and a limit cycle
    // in simulation. Over a full turn they fail k₁; over the box they are refused.
    let task = r#""controller": {"kp": 6, "kd": 5, "ki": 10}, "q_d": [0.25, 0]"#;
    let limits = check_json(&format!(
        r#"{{"robot": {}, {task}}}"#,
        pelican_robot("joint_limits")
    ));
    assert!(!limits.certified);
    assert!(
        limits
            .reasons
            .iter()
            .any(|r| r == "bounds.domain_joint_limits")
    );
    let full = check_json(&format!(
        r#"{{"robot": {}, {task}}}"#,
        pelican_robot("full_turn")
    ));
    assert!(!full.certified);
    assert!(
        full.reasons.iter().any(|r| r == "kasac.k1_positive"),
        "{:?}",
        full.reasons
    );
}

#[test]
fn a_target_outside_the_joint_limits_is_invalid_input() {
    let e = invalid(&format!(
        r#"{{"robot": {}, "controller": {{"kp": 6, "kd": 5, "ki": 10}}, "q_d": [1.45, 0]}}"#,
        pelican_robot("full_turn")
    ));
    assert_eq!(e.errors[0].pointer, "/q_d/0", "{e}");
    assert!(e.errors[0].detail.contains("[-0.3, 0.3]"), "{e}");
    let e = invalid(&format!(
        r#"{{"robot": {}, "controller": {{"kp": 6, "kd": 5, "ki": 10}}, "q_d": [0.1, 0], "q0": [0, -0.5]}}"#,
        pelican_robot("full_turn")
    ));
    assert_eq!(e.errors[0].pointer, "/q0/1", "{e}");
}

#[test]
fn a_model_with_a_prismatic_joint_is_not_certified() {
    let r = check_json(
        r#"{"robot": {"preset": "stanford_arm_3", "bounds_method": "sound", "bounds_options": {"time_limit": 2}},
            "controller": {"kp": 5000, "kd": 500, "ki": 10}, "q_d": [0.2, 0.2, 0.6], "q0": [0, 0, 0.6]}"#,
    );
    assert!(!r.certified);
    assert!(
        r.reasons.iter().any(|x| x == "model.prismatic_joint"),
        "{:?}",
        r.reasons
    );
}

#[test]
fn k_p_from_u_max_keeps_the_initial_torque_within_the_limit_with_kp_bar() {
    // Paper constants with K̄_P = 350 (Kasac Sec. 5, case 2) and u_max = 400 N m:
    // (57) alone would command (K_P + K̄_P e^{−Δ²/(2σ_P)})|Δ| > u_max at t = 0.
    let r = tune_json(&format!(
        r#"{{"robot": {KASAC_BOUNDS_WITH_GRAVITY}, "controller": {{"kp_bar": 350, "sigma_p": 0.5, "s_max": 0.5}},
            "q_d": [{}, {}], "u_max": 400}}"#,
        KASAC_Q_D[0], KASAC_Q_D[1]
    ));
    let worst = r.torque.initial_torque.iter().copied().fold(0.0, f64::max);
    assert!(
        worst <= 400.0 * (1.0 + 1e-12),
        "u(0) = {:?}",
        r.torque.initial_torque
    );
    // The proportional torque along the approach, not only at t = 0, meets the limit.
    let gains = gaintune::laws::kasac::SaturatedPidGains {
        kp: r.gains.kp.clone(),
        kp_bar: r.gains.kp_bar.clone(),
        sigma_p: 0.5,
        saturation: Saturation::new(0.5).expect("s_max"),
        kd: vec![],
        ki: vec![],
    };
    let peak = gaintune::laws::kasac::proportional_torque_peak(&gains, &KASAC_Q_D, &[0.0, 0.0]);
    let used = peak.iter().fold(0.0f64, |m, p| m.max(p / 400.0));
    assert!((1.0 - 1e-9..=1.0 + 1e-12).contains(&used), "{peak:?}");
    // Dense check of ψ_P(x)|x| along each approach.
    for (i, q) in KASAC_Q_D.iter().enumerate() {
        for k in 0..=1000 {
            let x = q * k as f64 / 1000.0;
            let torque = gains.proportional_gain(i, x) * x;
            assert!(
                torque.abs() <= 400.0 * (1.0 + 1e-9),
                "joint {i} at {x}: {torque}"
            );
        }
    }
    let c = r
        .stability
        .conditions
        .iter()
        .find(|c| c.id == "kasac.proportional_torque_within_limit")
        .expect("the torque condition");
    assert!(c.holds);
    assert!(r.certified, "{:?}", r.reasons);
}

#[test]
fn a_proportional_torque_that_peaks_after_the_start_is_caught() {
    // The review's case: u_max 100, Δ = 1, K̄_P = 5000, σ_P = 0.05: u(0) ≈ 100 with
    // K_P = 99.77, but ψ_P(x)x reaches ~700 at x ≈ 0.22.
    let r = check_json(
        r#"{"robot": {"bounds": {"dof": 1, "lambda_max": 1, "k_c": 0, "k_g": 1, "gravity_max": 1}},
            "controller": {"kp": 99.77, "kp_bar": 5000, "sigma_p": 0.05, "kd": 100, "ki": 1}, "q_d": 1, "u_max": 100}"#,
    );
    assert!(!r.certified);
    assert_eq!(
        r.reasons,
        vec!["kasac.proportional_torque_within_limit".to_string()]
    );
    // K_P from u_max is shaped for the peak: then the condition holds.
    let t = tune_json(
        r#"{"robot": {"bounds": {"dof": 1, "lambda_max": 1, "k_c": 0, "k_g": 1, "gravity_max": 1}},
            "controller": {"kp_bar": 50, "sigma_p": 0.05}, "q_d": 1, "u_max": 100}"#,
    );
    assert!(t.certified, "{:?}", t.reasons);
}

#[test]
fn given_gains_whose_initial_torque_exceeds_u_max_are_not_certified() {
    // The issue's case: paper gains of case 2 with u_max 160: u(0) = 268 and 282 N m.
    let r = check_json(&format!(
        r#"{{"robot": {KASAC_BOUNDS_WITH_GRAVITY}, "controller": {{"kp": 150, "kp_bar": 350, "sigma_p": 0.5, "kd": 44.8, "ki": 367.1}},
            "q_d": [{}, {}], "u_max": 160}}"#,
        KASAC_Q_D[0], KASAC_Q_D[1]
    ));
    assert!(!r.certified);
    assert_eq!(
        r.reasons,
        vec!["kasac.proportional_torque_within_limit".to_string()]
    );
}

#[test]
fn kasacs_cross_term_carries_sqrt_n() {
    // k_g = 0 (k₁ = K_P) and a large k_c: K_P·K_D = 100 > 14·(1 + 10·0.5) = 84 (the
    // printed (34)) but < 14·(1 + √2·10·0.5) = 113 (the sufficient form).
    let r = check_json(
        r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1, "k_c": 10, "k_g": 0}},
            "controller": {"kp": 100, "kd": 1, "ki": 14, "s_max": 0.5}}"#,
    );
    assert!(!r.certified);
    assert_eq!(r.reasons, vec!["kasac.eq34".to_string()]);
}

#[test]
fn property_5_needs_sqrt_n_k_g() {
    // k_g = 75.46 < K_P = 100 < √2·k_g = 106.7: the printed k₁ > 0, the sufficient one not.
    let r = check_json(&format!(
        r#"{{"robot": {KASAC_BOUNDS}, "controller": {{"kp": 100, "kd": 1000, "ki": 1}}, "q_d": [0.1, 0.1]}}"#
    ));
    assert!(!r.certified);
    assert!(
        r.reasons.iter().any(|x| x == "kasac.k1_positive"),
        "{:?}",
        r.reasons
    );
}

/// Kasac's (8) with the printed k₁ = λ_m{K_P} − k_g fails for n = 2: g(q) = Hq with
/// H = k(2vvᵀ − I), ‖H‖ = k, v at 112.5°, and one joint far in saturation.
#[test]
fn the_printed_property_5_fails_for_two_joints() {
    let (k, kp, s_m) = (10.0, 10.5, 0.5);
    let sat = Saturation::new(s_m).expect("s_max");
    let t = 2.0 * 112.5f64.to_radians();
    let h = [[k * t.cos(), k * t.sin()], [k * t.sin(), -k * t.cos()]];
    let e = [100.0, 2.0];
    let s = [sat.eval(e[0]), sat.eval(e[1])];
    let he = [
        h[0][0] * e[0] + h[0][1] * e[1],
        h[1][0] * e[0] + h[1][1] * e[1],
    ];
    let s_e = s[0] * e[0] + s[1] * e[1];
    let lhs = kp * s_e + s[0] * he[0] + s[1] * he[1];
    // Printed: lhs ≥ (K_P − k)·sᵀq̃ is claimed, and is false here.
    assert!(lhs < (kp - k) * s_e, "{lhs} vs {}", (kp - k) * s_e);
    // Sufficient: (K_P − √2·k)·sᵀq̃ ≤ lhs.
    assert!(lhs >= (kp - 2f64.sqrt() * k) * s_e);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// (★) of kasac.rs: ‖s(q̃)‖₂‖q̃‖₂ ≤ √n·s(q̃)ᵀq̃ for s = s_M tanh(x/s_M).
    #[test]
    fn the_saturation_inequality_behind_property_5_holds(
        e in prop::collection::vec((-6.0f64..3.0, prop::bool::ANY), 1..8),
        s_m in 0.01f64..2.0,
    ) {
        let sat = Saturation::new(s_m).expect("s_max");
        let q: Vec<f64> = e.iter().map(|(l, neg)| if *neg { -(10f64.powf(*l)) } else { 10f64.powf(*l) }).collect();
        let s: Vec<f64> = q.iter().map(|x| sat.eval(*x)).collect();
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let dot: f64 = s.iter().zip(&q).map(|(a, b)| a * b).sum();
        let n = q.len() as f64;
        prop_assert!(norm(&s) * norm(&q) <= n.sqrt() * dot * (1.0 + 1e-12));
    }
}

#[test]
fn arimotos_pid_is_not_certified_from_outside_its_region_of_attraction() {
    // The issue's case: Pelican, K_P 60, K_D 6, K_I 5, ‖q_d − q0‖ = 4.95 rad.
    let check = |q_d: &str| {
        check_json(&format!(
            r#"{{"robot": {{"preset": "pelican"}}, "controller": {{"law": "pid_gravity_compensation", "kp": 60, "kd": 6, "ki": 5}}, "q_d": {q_d}}}"#
        ))
    };
    let far = check("[3.5, 3.5]");
    assert!(!far.certified);
    assert_eq!(
        far.reasons,
        vec!["arimoto.initial_state_in_domain".to_string()]
    );
    let c = far
        .conditions
        .iter()
        .find(|c| c.id == "arimoto.initial_state_in_domain")
        .expect("condition");
    assert!(
        c.lhs > 1.0 && c.lhs < std::f64::consts::PI,
        "radius {}",
        c.lhs
    );
    let near = check("[0.3, 0.1]");
    assert!(near.certified, "{:?}", near.reasons);
    assert!(near.domain.contains("‖q0 − q_d‖ <"), "{}", near.domain);
    // Without a target the start cannot be checked: not certified, with the radius.
    let unknown = common::check_json(
        r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pid_gravity_compensation", "kp": 60, "kd": 6, "ki": 5}}"#,
    );
    assert_eq!(
        unknown.reasons,
        vec!["arimoto.initial_state_unknown".to_string()]
    );
}

#[test]
fn the_index_bound_is_a_number_only_where_it_is_proved() {
    // The issue's case: kasac_2r, K_P 150, q_d (0.05, 0.05): the printed Î was 0.00103
    // against a simulated index of 0.0232.
    let r = tune_json(
        r#"{"robot": {"preset": "kasac_2r"}, "controller": {"kp": 150, "s_max": 0.5}, "q_d": [0.05, 0.05]}"#,
    );
    assert!(r.certified, "{:?}", r.reasons);
    let v = r.verification.as_ref().expect("verification");
    let index = v.metrics.index;
    let bound = r.performance_bound.expect("proved on a model");
    let estimate = r.performance_estimate.expect("estimate");
    assert!(index <= bound, "I = {index} > bound {bound}");
    assert!(
        estimate < index,
        "the printed Î is no bound here: {estimate} vs {index}"
    );
    assert_eq!(v.bound_holds, Some(true));
    // On given bounds only the estimate is a number.
    let given = tune_json(&kasac_tune_with(500.0, 0.0, 0.01, "sufficient"));
    assert!(given.performance_bound.is_none());
    assert!(given.performance_estimate.is_some());
    assert!(
        given
            .notes
            .iter()
            .any(|n| n.contains("performance_bound is null"))
    );
}

#[test]
fn an_unproved_positive_mass_matrix_is_not_certified() {
    // The 6-DOF fixture with link4 made a point mass (on joint 4's axis; M(q) stays
    // positive definite through the links after it): the kinetic-energy bound needs
    // every body's rotational inertia ≻ 0, so it gives nothing, and in 2 s the box
    // search's lower bound of λ_min{M} stays ≤ 0.
    let urdf = std::fs::read_to_string(format!(
        "{}/tests/fixtures/arm6.urdf",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("fixture")
    .replace(
        r#"<inertia ixx="0.004" ixy="0.0" ixz="0.0" iyy="0.004" iyz="0.0" izz="0.0015"/>"#,
        r#"<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>"#,
    );
    assert!(urdf.contains(r#"izz="0"/>"#), "the edit must apply");
    let r = check_json(&format!(
        r#"{{"robot": {{"urdf": {}, "bounds_options": {{"time_limit": 2}}}},
            "controller": {{"law": "pd_gravity_compensation", "kp": 100, "kd": 20}}, "q_d": 0.1}}"#,
        serde_json::to_string(&urdf).expect("json")
    ));
    assert!(!r.certified);
    assert!(
        r.reasons
            .iter()
            .any(|x| x == "model.mass_matrix_positive_definite"),
        "{:?}",
        r.reasons
    );
}

#[test]
fn the_kinetic_energy_bound_proves_the_mass_matrix_positive_on_real_arms() {
    // Before the bound (issue #11), no 6- or 7-joint arm got λ_min{M} > 0 proved, so
    // none could be certified. Now the UR5 and the Panda do, within a 1 s budget.
    for (file, tip, floor, posture) in [
        ("ur5.urdf", "tool0", 6e-3, r#""q_d": 0.1"#),
        (
            "panda.urdf",
            "panda_link8",
            1.2e-3,
            r#""q_d": [0, 0, 0, -1.5, 0, 1.5, 0.5], "q0": [0, 0, 0, -1.4, 0, 1.4, 0.4]"#,
        ),
    ] {
        let urdf = std::fs::read_to_string(format!(
            "{}/tests/fixtures/{file}",
            env!("CARGO_MANIFEST_DIR")
        ))
        .expect("fixture");
        let r = check_json(&format!(
            r#"{{"robot": {{"urdf": {}, "tip": "{tip}", "bounds_options": {{"time_limit": 1}}}},
                "controller": {{"law": "pd_gravity_compensation", "kp": 100, "kd": 20}}, {posture}}}"#,
            serde_json::to_string(&urdf).expect("json")
        ));
        assert!(
            !r.reasons
                .iter()
                .any(|x| x == "model.mass_matrix_positive_definite"),
            "{file}: {:?}",
            r.reasons
        );
        let c = r
            .conditions
            .iter()
            .find(|c| c.id == "model.mass_matrix_positive_definite")
            .expect("the condition is reported");
        assert!(c.holds && c.lhs >= floor, "{file}: {c:?}");
    }
}

#[test]
fn tiny_shaping_parameters_are_invalid_not_nan_gains() {
    let e = invalid(&format!(
        r#"{{"robot": {KASAC_BOUNDS}, "controller": {{"kp": 500, "kd": 37, "ki": 900, "s_max": 1e-300}}}}"#
    ));
    assert_eq!(e.errors[0].pointer, "/controller/s_max", "{e}");
    let raw = contract::parse_request(&format!(
        r#"{{"robot": {KASAC_BOUNDS}, "controller": {{"ki_ratio": [1e-200, 0.5]}}, "q_d": [0.7, 1.0], "u_max": 200}}"#
    ))
    .expect("parses");
    let e = contract::tune_problem(&raw).expect_err("refused");
    assert!(
        e.errors.iter().any(|f| f.pointer == "/controller/ki_ratio"),
        "{e}"
    );
}

#[test]
fn a_condition_on_a_non_finite_number_never_holds() {
    for (lhs, rhs) in [
        (f64::NAN, 0.0),
        (f64::INFINITY, 1.0),
        (1.0, f64::NEG_INFINITY),
    ] {
        assert!(
            !Condition::greater("x", "y", "z", lhs, rhs).holds,
            "{lhs} > {rhs}"
        );
    }
}

#[test]
fn the_verdict_is_said_once() {
    let tune: serde_json::Value =
        serde_json::to_value(tune_json(&kasac_tune(500.0, 0.0, 0.01))).expect("json");
    assert_eq!(tune["certified"], true);
    assert_eq!(tune["reasons"], serde_json::json!([]));
    assert!(tune["stability"].get("certified").is_none());
    assert_eq!(tune["stability"]["conditions_hold"], true);
    let report = check_json(
        r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}}, "controller": {"kp": 500, "kd": 3, "ki": 1500}}"#,
    );
    let raw = contract::parse_request(
        r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}}, "controller": {"kp": 500, "kd": 3, "ki": 1500}}"#,
    )
    .expect("parses");
    let response = commands::check_response(&contract::check_problem(&raw).expect("valid"));
    assert_eq!(response.certified, report.certified);
    let check: serde_json::Value = serde_json::to_value(&response).expect("json");
    assert_eq!(check["certified"], false);
    assert_eq!(check["reasons"], serde_json::json!(["kasac.eq34"]));
    assert_eq!(check["bounds"]["method"], "given");
    assert!(
        check.get("conditions").is_some(),
        "the certificate is flattened in"
    );
    let text = gaintune::text::check(&response);
    assert_eq!(text.matches("CERTIFIED").count(), 1, "{text}");
    assert!(text.starts_with("NOT CERTIFIED: kasac.eq34"), "{text}");
}

#[test]
fn the_potential_rise_bound_is_an_upper_bound_and_tight() {
    // The Pelican (reference notes, Kelly et al. Table 5.1; angles from the downward
    // vertical): U(q) = −(m₁l_c1 + m₂l₁)g cos q₁ − m₂l_c2 g cos(q₁ + q₂) + const.
    let model = gaintune::model::presets::Planar2r::PELICAN
        .model("pelican")
        .expect("preset");
    let (l1, lc1, lc2, m1, m2, g) = (0.26, 0.0983, 0.0229, 6.5225, 2.0458, 9.81);
    let u =
        |q: [f64; 2]| -(m1 * lc1 + m2 * l1) * g * q[0].cos() - m2 * lc2 * g * (q[0] + q[1]).cos();
    for (from, to) in [
        ([0.0, 0.0], [1.0, -0.5]),
        ([2.5, 1.0], [-3.0, 0.2]),
        ([0.3, 0.1], [0.3, 0.1]),
    ] {
        let exact = u(to) - u(from);
        let bound = gaintune::model::dynamics::potential_rise_bound(&model, &from, &to);
        let step2 = (to[0] - from[0]).powi(2) + (to[1] - from[1]).powi(2);
        // k_g of the Pelican ≈ 12 (reference notes): the excess is about k_g‖e‖²/64.
        assert!(bound >= exact, "{from:?} → {to:?}: {bound} < {exact}");
        assert!(
            bound <= exact + 13.0 * step2 / 64.0 + 1e-9,
            "{from:?} → {to:?}: {bound} vs {exact}"
        );
    }
}

/// One home per law (issue #10 item 9): Kasac's report fields belong to Kasac's law.
#[test]
fn only_kasac_reports_carry_kasac_fields() {
    let arimoto = contract::parse_request(
        r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 0.4, "k_c": 0.1, "k_g": 20, "k_m": 0.03}},
            "controller": {"law": "pid_gravity_compensation", "kp": 60, "kd": 6, "ki": 5}, "q_d": [0.1, 0.1]}"#,
    )
    .expect("parses");
    let problem = contract::check_problem(&arimoto).expect("valid");
    let json = serde_json::to_value(commands::check_response(&problem)).expect("json");
    for key in [
        "stability_margin",
        "performance_bound",
        "performance_estimate",
        "nearest_certified",
    ] {
        assert!(json.get(key).is_none(), "{key} in an Arimoto report");
    }
    assert_eq!(json["law"], "pid_gravity_compensation");
    let kasac = contract::parse_request(&format!(
        r#"{{"robot": {KASAC_BOUNDS}, "controller": {{"kp": 500, "kd": 37.4, "ki": 921.4}}, "q_d": [{}, {}]}}"#,
        KASAC_Q_D[0], KASAC_Q_D[1]
    ))
    .expect("parses");
    let problem = contract::check_problem(&kasac).expect("valid");
    let json = serde_json::to_value(commands::check_response(&problem)).expect("json");
    assert!(json["stability_margin"].as_f64().is_some_and(|m| m > 0.0));
    // Given bounds: no proved bound (null, present), the printed Î as the estimate.
    assert!(json["performance_bound"].is_null());
    assert!(json["performance_estimate"].as_f64().is_some());
}

/// Found while moving each law to its folder: `check` computed the proved index
/// bound from the law's conditions alone, before the torque condition and M ≻ 0
/// were added, so a run whose torque is not delivered still got a "proved" bound.
#[test]
fn a_check_gives_no_proved_index_bound_when_the_torque_condition_fails() {
    let request = |u_max: f64| {
        format!(
            r#"{{"robot": {{"preset": "kasac_2r"}}, "controller": {{"kp": 500, "kd": 60, "ki": 900}},
                "q_d": [{}, {}], "u_max": {u_max}}}"#,
            KASAC_Q_D[0], KASAC_Q_D[1]
        )
    };
    let within = check_json(&request(1000.0));
    assert!(within.certified, "{:?}", within.reasons);
    assert!(within.proved_index_bound().is_some());
    let beyond = check_json(&request(100.0));
    assert_eq!(
        beyond.reasons,
        vec!["kasac.proportional_torque_within_limit".to_string()]
    );
    assert!(beyond.proved_index_bound().is_none());
}

/// Review of item 9: `performance_bound` was a number on sampled bounds (certified
/// false, reason `bounds.sampled`): a bound is proved only where the whole
/// certificate is.
#[test]
fn sampled_bounds_give_no_proved_index_bound() {
    let r = check_json(&format!(
        r#"{{"robot": {{"preset": "kasac_2r", "bounds_method": "sampled"}}, "controller": {{"kp": 500, "kd": 60, "ki": 900}},
            "q_d": [{}, {}]}}"#,
        KASAC_Q_D[0], KASAC_Q_D[1]
    ));
    assert!(r.conditions_hold);
    assert_eq!(r.reasons, vec!["bounds.sampled".to_string()]);
    assert!(r.proved_index_bound().is_none());
    let kasac = r.kasac.as_ref().expect("Kasac's fields");
    assert!(
        kasac.performance_estimate.is_some(),
        "Î is an estimate, still given"
    );
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("bounds.sampled stands in the way")),
        "{:?}",
        r.notes
    );
}

/// Review of item 9: an infeasible `tune` lost Kasac's keys (they are in every
/// saturated_pid report, null when unknown).
#[test]
fn an_infeasible_tune_still_carries_kasacs_keys() {
    let raw = contract::parse_request(
        r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}}, "controller": {"kp": 50}, "q_d": [0.785, 1.047]}"#,
    )
    .expect("parses");
    let r = commands::tune(&contract::tune_problem(&raw).expect("valid"));
    assert!(!r.certified);
    let json = serde_json::to_value(&r.stability).expect("json");
    for key in [
        "stability_margin",
        "performance_bound",
        "performance_estimate",
        "nearest_certified",
    ] {
        assert!(json.get(key).is_some_and(|v| v.is_null()), "{key}: {json}");
    }
}

/// Issue #11, reuse: `gaintune bounds` output given back with its model hash is
/// used without recomputing (the certificate is then conditional on the record, as
/// for given bounds); a hash of another model, payload or domain is refused.
#[test]
fn recorded_bounds_are_reused_only_for_the_model_they_were_computed_for() {
    let robot = contract::bounds_request(r#"{"robot": {"preset": "pelican"}}"#).expect("valid");
    let computed = commands::bounds(&robot).expect("bounds");
    let hash = computed.detail.as_ref().expect("detail").model_hash.clone();
    let record = format!(
        r#"{{"dof": 2, "lambda_max": {}, "lambda_min": {}, "k_c": {}, "k_g": {}, "k_m": {}, "model_hash": "{hash}"}}"#,
        computed.lambda_max,
        computed.lambda_min.expect("lambda_min"),
        computed.k_c,
        computed.k_g,
        computed.k_m.expect("k_m"),
    );
    let check = |robot: &str| {
        format!(
            r#"{{"robot": {robot}, "controller": {{"law": "pid_gravity_compensation", "kp": 60, "kd": 6, "ki": 5}}, "q_d": [0.3, 0.2]}}"#
        )
    };
    let raw = contract::parse_request(&check(&format!(
        r#"{{"preset": "pelican", "bounds": {record}}}"#
    )))
    .expect("parses");
    let problem = contract::check_problem(&raw).expect("valid");
    let response = commands::check_response(&problem);
    assert!(response.certified, "{:?}", response.reasons);
    let detail = response.bounds.detail.as_ref().expect("a model's detail");
    assert_eq!(detail.model_hash, hash);
    // Issue #26: a record is proved for the request (it was computed by a sound
    // search, so the proof search reaches it), and is then sound.
    assert_eq!(detail.k_c.status.name(), "proved");
    assert_eq!(response.bounds.k_c, computed.k_c);
    assert_eq!(response.stability.bounds_method.name(), "sound");
    // Another payload is another model: refused at the hash, naming it.
    let wrong = invalid(&check(&format!(
        r#"{{"preset": "pelican", "payload": {{"mass": 1}}, "bounds": {record}}}"#
    )));
    assert_eq!(wrong.errors[0].pointer, "/robot/bounds/model_hash");
    assert!(
        wrong.errors[0].detail.contains("does not match"),
        "{}",
        wrong.errors[0].detail
    );
    // A hash without a model, and a model with bounds but no hash.
    let alone = invalid(&check(&format!(r#"{{"bounds": {record}}}"#)));
    assert_eq!(alone.errors[0].pointer, "/robot/bounds/model_hash");
    let unhashed = invalid(&check(
        r#"{"preset": "pelican", "bounds": {"dof": 2, "lambda_max": 0.37, "k_c": 0.03, "k_g": 12.5}}"#,
    ));
    assert_eq!(unhashed.errors[0].pointer, "/robot");
    // Regression (review of issue #12): a record edited below the model's own values
    // kept its hash and certified; the model refutes it now, naming the field.
    let edited = record.replace(
        &format!(r#""lambda_max": {}"#, computed.lambda_max),
        r#""lambda_max": 0.02"#,
    );
    let refuted = invalid(&check(&format!(
        r#"{{"preset": "pelican", "bounds": {edited}}}"#
    )));
    assert_eq!(refuted.errors[0].pointer, "/robot/bounds/lambda_max");
    assert!(refuted.errors[0].detail.contains("refuted by the model"));
}

/// Kasac's law on a real arm's bounds (issue #12: the UR5, k_g 64.5, wrists limited
/// to 28 N m, 0.4 rad steps) is infeasible, and the answer says what would make it
/// feasible rather than "raise K_P": the largest steps, and the least torque limits.
/// Taking the advice (a step just inside `largest_step_eq57`) makes k₁ > 0.
#[test]
fn kasac_infeasible_under_torque_limits_says_which_steps_and_limits_would_do() {
    let request = |step: f64| {
        format!(
            r#"{{"robot": {{"bounds": {{"dof": 6, "lambda_max": 3.9, "k_c": 5.0, "k_g": 64.5, "k_m": 3.0}}}},
                "controller": {{"law": "saturated_pid"}}, "q_d": {step}, "u_max": [150, 150, 150, 28, 28, 28]}}"#
        )
    };
    let r = tune_json(&request(0.4));
    assert!(!r.certified);
    assert!(r.reasons.iter().any(|x| x == "kasac.k1_positive"));
    let f = r.torque.feasibility.as_ref().expect("feasibility advice");
    let threshold = 6f64.sqrt() * 64.5; // √n·k_g, Kasac Property 5 (sufficient form)
    assert!(relative(f.kp_threshold, threshold) < 1e-12);
    // K̄_P = 0 here: the largest step is u_max,i/T, the least limit T·|Δᵢ|.
    for (i, u) in [150.0, 150.0, 150.0, 28.0, 28.0, 28.0].iter().enumerate() {
        assert!((f.largest_step[i] - u / threshold).abs() < 1e-8, "{i}");
        assert!(relative(f.least_u_max[i], threshold * 0.4) < 1e-12, "{i}");
    }
    assert!((f.largest_step_eq57 - 28.0 / threshold).abs() < 1e-8);
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("the torque limits do not allow it"))
    );
    // The advice holds: a step just inside it satisfies k₁ > 0 with K_P from (57).
    let inside = tune_json(&request(0.99 * f.largest_step_eq57));
    assert!(
        inside
            .stability
            .conditions
            .iter()
            .any(|c| c.id == "kasac.k1_positive" && c.holds),
        "{:?}",
        inside.stability.conditions
    );
    assert!(inside.torque.feasibility.is_none());
    assert!(f.suggested_kp.is_none(), "0.4 rad does not fit the wrists");
}

/// Review of issue #12: with unequal steps, (57) divides every joint's limit by the
/// largest step, so a joint with a small step still needs u_max,i > √n·k_g·max|Δ|;
/// and where per-joint gains fit the limits, the advice is those gains, not "this
/// arm cannot". Taking the suggested K_P certifies k₁ and the torque condition.
#[test]
fn kasac_feasibility_advice_with_unequal_steps_suggests_gains_that_work() {
    let request = |controller: &str| {
        format!(
            r#"{{"robot": {{"bounds": {{"dof": 2, "lambda_max": 1.3, "k_c": 0.7, "k_g": 10}}}},
                "controller": {{"law": "saturated_pid"{controller}}}, "q_d": [0.4, 0.1], "u_max": [100, 2]}}"#
        )
    };
    let r = tune_json(&request(""));
    let f = r
        .torque
        .feasibility
        .as_ref()
        .expect("k₁ fails with K_P from (57)");
    let threshold = 2f64.sqrt() * 10.0;
    // (57): K_P,2 = 2/0.4 = 5 < T, although joint 2 alone (step 0.1) could take K_P > T.
    assert!(relative(f.least_u_max[1], threshold * 0.4) < 1e-12);
    assert!(relative(f.least_u_max[0], threshold * 0.4) < 1e-12);
    assert!((f.largest_step[1] - 2.0 / threshold).abs() < 1e-8);
    let kp = f.suggested_kp.clone().expect("per-joint gains fit");
    let given = tune_json(&request(&format!(r#", "kp": {kp:?}"#)));
    for id in [
        "kasac.k1_positive",
        "kasac.proportional_torque_within_limit",
    ] {
        assert!(
            given
                .stability
                .conditions
                .iter()
                .any(|c| c.id == id && c.holds),
            "{id}: {:?}",
            given.stability.conditions
        );
    }
    assert!(given.torque.feasibility.is_none());
    // A given K_P that is simply too small, with ample limits: the advice is gains.
    let small = tune_json(&request(r#", "kp": 1"#).replace("[100, 2]", "[1000, 1000]"));
    let f = small.torque.feasibility.as_ref().expect("k₁ fails");
    assert!(f.suggested_kp.is_some());
    assert!(small.notes.iter().any(|n| n.contains("give controller.kp")));
}
