//! Issue #26, items 1–2: nothing unchecked is certified. A torque limit in a request
//! is checked for what every law needs of it (the statics at the target at every
//! payload end, the gravity-compensated laws' start torque, and on a model the
//! motion between them by simulation), and a bounds record given with its model's
//! hash is proved, not trusted. One regression per gap, each certified before its fix.

mod common;

use gaintune::{commands, contract};

fn check(json: &str) -> gaintune::outcome::CheckResponse {
    let raw = contract::parse_request(json).expect("parses");
    let problem = contract::check_problem(&raw).unwrap_or_else(|e| panic!("{e:?}: {json}"));
    commands::check_response(&problem)
}

fn invalid(json: &str) -> gaintune::InvalidInput {
    let raw = contract::parse_request(json).expect("parses");
    match contract::check_problem(&raw) {
        Err(e) => e,
        Ok(_) => panic!("accepted: {json}"),
    }
}

fn condition<'a>(
    r: &'a gaintune::outcome::CheckResponse,
    id: &str,
) -> &'a gaintune::report::Condition {
    r.stability
        .conditions
        .iter()
        .find(|c| c.id == id)
        .unwrap_or_else(|| panic!("no condition {id}: {:?}", r.stability.conditions))
}

/// The issue's Pelican: from q0 = (1.27, 0) to q_d = (1.57, 0) (near the horizontal)
/// with u_max = (8, 3). Holding the arm there needs |g₁(q_d)| ≈ 12 N m (Kelly et al.,
/// Table 5.1: g₁ = (m₁l_c1 + m₂l₁)g sin q₁ + m₂l_c2 g sin(q₁ + q₂) = 11.97 N m).
const PELICAN_NEAR_HORIZONTAL: &str =
    r#""robot": {"preset": "pelican"}, "q0": [1.27, 0], "q_d": [1.57, 0], "u_max": [8, 3]"#;

/// Regression (issue #26, item 1): Kasac's law (K_P 25, K_D 5, K_I 1, s_max 0.5) was
/// certified although no torque within u_max holds the target.
#[test]
fn kasac_is_not_certified_where_holding_the_target_exceeds_u_max() {
    let r = check(&format!(
        r#"{{{PELICAN_NEAR_HORIZONTAL}, "controller": {{"law": "saturated_pid", "kp": 25, "kd": 5, "ki": 1, "s_max": 0.5}}}}"#
    ));
    assert!(!r.certified);
    assert!(
        r.reasons.iter().any(|x| x == "torque.holding_at_target"),
        "{:?}",
        r.reasons
    );
    let c = condition(&r, "torque.holding_at_target");
    // g₁(q_d) of the preset (reference notes' Pelican parameters), over u_max,1 = 8.
    let (m1, m2, l1, lc1, lc2, g) = (6.5225, 2.0458, 0.26, 0.0983, 0.0229, 9.81);
    let g1 = (m1 * lc1 + m2 * l1) * g * 1.57f64.sin() + m2 * lc2 * g * 1.57f64.sin();
    assert!((c.rhs - g1 / 8.0).abs() < 1e-9, "{} vs {}", c.rhs, g1 / 8.0);
    assert!(r.stability.notes.iter().any(|n| n.contains("joint 1")));
}

/// Regression (issue #26, item 1): Arimoto's PID (K_P (30, 12), K_D (5, 3), K_I (4, 1))
/// accepted u_max in `check` and ignored it.
#[test]
fn arimotos_pid_checks_the_statics_and_its_start_torque_against_u_max() {
    let r = check(&format!(
        r#"{{{PELICAN_NEAR_HORIZONTAL}, "controller": {{"law": "pid_gravity_compensation", "kp": [30, 12], "kd": [5, 3], "ki": [4, 1]}}}}"#
    ));
    assert!(!r.certified);
    for id in [
        "torque.holding_at_target",
        "arimoto.start_torque_within_limit",
    ] {
        assert!(r.reasons.iter().any(|x| x == id), "{id}: {:?}", r.reasons);
    }
    // The start torque is ĝ(q0) − B(q0 − q_d): joint 1's gravity at 1.27 rad plus
    // 30 × 0.3 N m, over u_max,1.
    let (m1, m2, l1, lc1, lc2, g) = (6.5225, 2.0458, 0.26, 0.0983, 0.0229, 9.81);
    let g1 = ((m1 * lc1 + m2 * l1) + m2 * lc2) * g * 1.27f64.sin();
    let start = condition(&r, "arimoto.start_torque_within_limit");
    assert!(
        (start.rhs - (g1 + 30.0 * 0.3) / 8.0).abs() < 1e-9,
        "{}",
        start.rhs
    );
}

/// The same Pelican law with a target the limits can hold and a small step is
/// certified, and its check carries the torque run that backs the motion.
#[test]
fn a_torque_limit_the_whole_motion_respects_keeps_the_certificate() {
    let r = check(
        r#"{"robot": {"preset": "pelican"}, "q0": [0, 0], "q_d": [0.2, 0.1], "u_max": [40, 10],
            "controller": {"law": "pid_gravity_compensation", "kp": [30, 12], "kd": [5, 3], "ki": [4, 1]}}"#,
    );
    assert!(r.certified, "{:?} {:?}", r.reasons, r.stability.notes);
    assert!(condition(&r, "torque.holding_at_target").holds);
    assert!(condition(&r, "arimoto.start_torque_within_limit").holds);
    let run = r.verification.as_ref().expect("a torque run");
    assert!(!run.metrics.torque_limit_exceeded);
    assert!(
        r.stability
            .assumptions
            .iter()
            .any(|a| a.contains("between the start and the target"))
    );
}

/// Regression (issue #26, item 1): statics and start within the limit, but not the
/// motion between them: joint 1's step shakes joint 2 (M₂₁q̈₁), whose loop then
/// commands 3.5 N m against a limit of 0.5 (its start torque is 0 and its holding
/// torque 0.22 N m). No condition bounds that torque, so `check` on a model
/// simulates the motion and withholds the certificate when it is clipped.
#[test]
fn a_motion_whose_torque_exceeds_u_max_between_start_and_target_is_not_certified() {
    let r = check(
        r#"{"robot": {"preset": "pelican"}, "q0": [0, 0], "q_d": [0.5, 0], "u_max": [20, 0.5],
            "controller": {"law": "pid_gravity_compensation", "kp": [30, 12], "kd": [5, 3], "ki": [4, 1]}}"#,
    );
    assert!(condition(&r, "torque.holding_at_target").holds);
    assert!(condition(&r, "arimoto.start_torque_within_limit").holds);
    assert!(!r.certified);
    assert!(
        r.reasons
            .iter()
            .any(|x| x == "verification.torque_limit_exceeded"),
        "{:?}",
        r.reasons
    );
    let run = r.verification.as_ref().expect("a torque run");
    assert!(run.metrics.peak_torque[1] > 0.5);
}

/// On bounds alone a torque limit's statics cannot be checked: a reason, never
/// silence; `robot.bounds.gravity_max` (a claim like the other given bounds) lets
/// them be checked.
#[test]
fn a_torque_limit_on_bounds_without_gravity_is_a_reason() {
    let request = |gravity: &str| {
        format!(
            r#"{{"robot": {{"bounds": {{"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46{gravity}}}}},
                "controller": {{"law": "saturated_pid", "kp": 500, "kp_bar": 0, "kd": 37.4, "ki": 921.4}},
                "q_d": [0.7853981633974483, 1.0471975511965976], "u_max": 700}}"#
        )
    };
    let unknown = check(&request(""));
    assert!(!unknown.certified);
    assert_eq!(unknown.reasons, ["torque.gravity_unknown"]);
    // Kasac's synthetic arm (reference notes): sup|g₁| = (m₁l_c1 + m₂l₁ + m₂l_c2)g =
    // 37.73 N m, sup|g₂| = m₂l_c2 g = 5.55 N m.
    let known = check(&request(r#", "gravity_max": [37.73, 5.55]"#));
    assert!(known.certified, "{:?}", known.reasons);
    let c = condition(&known, "torque.holding_at_target");
    assert!((c.rhs - 37.73 / 700.0).abs() < 1e-12);
    let over = check(&request(r#", "gravity_max": [800, 5.55]"#));
    assert_eq!(over.reasons, ["torque.holding_at_target"]);
    // With a model the gravity is computed: the field is refused.
    let e = invalid(
        r#"{"robot": {"preset": "pelican", "bounds": {"dof": 2, "lambda_max": 1, "k_c": 1, "k_g": 20, "gravity_max": 5, "model_hash": "00"}},
            "controller": {"law": "saturated_pid", "kp": 50, "kd": 5, "ki": 5}, "q_d": [0.1, 0.1]}"#,
    );
    assert!(
        e.errors
            .iter()
            .any(|x| x.pointer == "/robot/bounds/gravity_max"),
        "{e:?}"
    );
}

/// The holding torque is checked at both ends of a payload range: a heavier payload
/// needs more.
#[test]
fn the_statics_are_checked_at_every_end_of_the_payload_range() {
    let request = |range: &str| {
        format!(
            r#"{{"robot": {{"preset": "pelican", "payload": {{"mass": 0, "range": {range}}}}}, "q0": [0, 0], "q_d": [1.0, 0],
                "u_max": [14, 10], "controller": {{"law": "saturated_pid", "kp": 12, "kd": 3, "ki": 1}}}}"#
        )
    };
    let light = check(&request("[0, 0]"));
    let heavy = check(&request("[0, 2]"));
    let (l, h) = (
        condition(&light, "torque.holding_at_target"),
        condition(&heavy, "torque.holding_at_target"),
    );
    assert!(l.holds, "{l:?}");
    // 2 kg at the tip (l₁ + l₂ = 0.52 m from joint 1) adds 2·9.81·0.52·sin 1 N m.
    let added = 2.0 * 9.81 * 0.52 * 1f64.sin();
    assert!(
        (h.rhs * 14.0 - l.rhs * 14.0 - added).abs() < 1e-6,
        "{h:?} {l:?}"
    );
    assert!(!h.holds);
}

/// The Pelican's `bounds` run recorded with its hash, with `edit` applied to the
/// record's text.
fn pelican_record(options: &str, edit: impl Fn(String) -> String) -> String {
    let robot = contract::bounds_request(r#"{"robot": {"preset": "pelican"}}"#).expect("valid");
    let b = commands::bounds(&robot).expect("bounds");
    let hash = b.detail.as_ref().expect("detail").model_hash.clone();
    let record = format!(
        r#"{{"dof": 2, "lambda_max": {:?}, "lambda_min": {:?}, "k_c": {:?}, "k_g": {:?}, "k_m": {:?}, "model_hash": "{hash}"}}"#,
        b.lambda_max,
        b.lambda_min.expect("lambda_min"),
        b.k_c,
        b.k_g,
        b.k_m.expect("k_m"),
    );
    format!(
        r#"{{"robot": {{"preset": "pelican"{options}, "bounds": {}}}, "q_d": [0.3, 0.2],
            "controller": {{"law": "pid_gravity_compensation", "kp": 60, "kd": 6, "ki": 5}}}}"#,
        edit(record)
    )
}

/// Regression (issue #26, item 2): a record with the model's real hash but
/// k_m = 0.020 (the Pelican's is 0.0294) passed the 33-posture screen and
/// certified. The proof search finds a state beyond it.
#[test]
fn a_record_below_the_models_k_m_is_refuted_despite_its_real_hash() {
    let request = pelican_record("", |r| {
        let k_m = r.split(r#""k_m": "#).nth(1).expect("k_m");
        let k_m = &k_m[..k_m.find(',').expect("comma")];
        r.replace(&format!(r#""k_m": {k_m}"#), r#""k_m": 0.020"#)
    });
    let e = invalid(&request);
    assert_eq!(e.errors[0].pointer, "/robot/bounds/k_m", "{e:?}");
    assert!(e.errors[0].detail.contains("refuted"), "{e:?}");
}

/// A true record is proved for the request and certifies as `sound`; the same
/// record under a budget too small to prove it is a claim, and withholds the
/// certificate with its reason at the top level.
#[test]
fn a_record_certifies_only_once_proved() {
    // A little looser than the search's own values: still true bounds.
    let loosen = |r: String| {
        let mut out = r.clone();
        for key in ["lambda_max", "k_c", "k_g", "k_m"] {
            let v = r.split(&format!(r#""{key}": "#)).nth(1).expect(key);
            let v = &v[..v.find([',', '}']).expect("end")];
            let x: f64 = v.parse().expect("number");
            out = out.replace(
                &format!(r#""{key}": {v}"#),
                &format!(r#""{key}": {:?}"#, x * 1.01),
            );
        }
        out
    };
    let proved = check(&pelican_record("", loosen));
    assert!(proved.certified, "{:?}", proved.reasons);
    assert_eq!(proved.stability.bounds_method.name(), "sound");
    let detail = proved.bounds.detail.as_ref().expect("detail");
    for q in [&detail.lambda_max, &detail.k_c, &detail.k_g, &detail.k_m] {
        assert_eq!(q.status.name(), "proved", "{q:?}");
        assert!(q.evaluations > 0);
    }
    let unproved = check(&pelican_record(
        r#", "bounds_options": {"max_boxes": 1}"#,
        loosen,
    ));
    assert!(!unproved.certified);
    assert!(
        unproved
            .reasons
            .iter()
            .any(|r| r == "bounds.recorded_not_proved"),
        "{:?}",
        unproved.reasons
    );
    assert_eq!(unproved.stability.bounds_method.name(), "recorded");
    let detail = unproved.bounds.detail.as_ref().expect("detail");
    assert!(
        detail.notes.iter().any(|n| n.contains("was not proved")),
        "{:?}",
        detail.notes
    );
}

fn tune(json: &str) -> gaintune::contract::TuneOutcome {
    common::tune_outcome(json)
}

/// Regression (review of issue #26, F1): a check whose torque run had not settled
/// after 5 s was certified with a note; gravity between start and target
/// (g₁ ≈ 11.97 N m at q₁ = π/2) needs more than u_max = 11.6, where the statics at
/// q_d (11.5 N m) do not, and the clipped loop sticks there forever. Only a settled
/// run has seen the motion. Kasac's law and the PD both.
#[test]
fn a_torque_run_that_has_not_settled_withholds_the_certificate() {
    for controller in [
        r#""law": "saturated_pid", "kp": 17.84, "kp_bar": 0, "sigma_p": 0.5, "s_max": 0.5, "kd": 5, "ki": 0.5"#,
        r#""law": "pd_gravity_compensation", "kp": 0.2, "kd": 20"#,
    ] {
        for t_final in ["", r#", "t_final": 60"#] {
            let r = check(&format!(
                r#"{{"robot": {{"preset": "pelican"}}, "controller": {{{controller}}},
                    "q0": [1.2707963267948966, 0], "q_d": [1.8707963267948966, 0], "u_max": [11.6, 15]{t_final}}}"#
            ));
            assert!(!r.certified, "{controller}{t_final}");
            assert!(
                r.reasons.iter().any(|x| x.starts_with("verification.")),
                "{controller}{t_final}: {:?}",
                r.reasons
            );
        }
    }
}

/// Regression (review of issue #26, F2): Kasac's tune certified a [0, 1] kg payload
/// range on a run at 0 kg; at 1 kg the clipped loop never reaches q_d. Both ends of
/// the range are simulated now.
#[test]
fn kasacs_tune_simulates_both_ends_of_a_payload_range() {
    let gaintune::contract::TuneOutcome::Kasac(r) = tune(
        r#"{"robot": {"preset": "pelican", "payload": {"mass": 0, "range": [0, 1]}},
            "controller": {"law": "saturated_pid", "kp": 41, "kp_bar": 0, "sigma_p": 0.5, "s_max": 0.5},
            "q0": [1.5207963267948966, 0], "q_d": [1.9207963267948966, 0], "u_max": [16.5, 15]}"#,
    ) else {
        panic!("a Kasac tune")
    };
    assert_eq!(r.payload_verifications.len(), 2);
    assert_eq!(r.payload_verifications[1].plant_payload, Some(1.0));
    assert!(!r.certified);
    assert!(
        r.reasons
            .iter()
            .any(|x| x == "verification.torque_limit_exceeded"),
        "{:?}",
        r.reasons
    );
}

/// Regression (review of issue #26, F3): K_P = u_max/|Δ| by Kasac (57) commands
/// u_max·(1 + 1 ulp) at t = 0 (333.33333333333337 × 0.3 = 100.00000000000001), and
/// the run was read as over the limit.
#[test]
fn a_torque_over_the_limit_by_rounding_only_is_within_it() {
    let gaintune::contract::TuneOutcome::Kasac(r) = tune(
        r#"{"robot": {"preset": "pelican"}, "controller": {"s_max": 0.5}, "q_d": [0.3, 0.1], "u_max": [100, 15]}"#,
    ) else {
        panic!("a Kasac tune")
    };
    let v = r.verification.as_ref().expect("verified on the model");
    assert!(
        v.metrics.peak_torque[0] >= 100.0,
        "{:?}",
        v.metrics.peak_torque
    );
    assert!(!v.metrics.torque_limit_exceeded);
    assert!(r.certified, "{:?}", r.reasons);
}

/// Regression (review of issue #26, F4): with u_max the domain still read "global",
/// though the torque checks hold for this start only.
#[test]
fn with_a_torque_limit_the_domain_is_this_start() {
    let r = check(
        r#"{"robot": {"preset": "pelican"}, "q0": [0, 0], "q_d": [0.2, 0.1], "u_max": [40, 10],
            "controller": {"law": "saturated_pid", "kp": 50, "kd": 10, "ki": 5}}"#,
    );
    assert!(
        r.stability.domain.starts_with("from rest at q0 = [0, 0]"),
        "{}",
        r.stability.domain
    );
    assert!(r.stability.domain.contains("global"));
}
