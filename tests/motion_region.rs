//! Issue #28, items 1 and 2: `bounds_options.domain: "motion"` for a `check` and a
//! `tune` of the PID with gravity compensation: bounds proved on the box the
//! sublevel set needs (laws::arimoto::region), not on a full turn, and the torque
//! bounded on that set. The falsification runs are in tests/falsification.rs.

mod common;

use common::{answer, refused};
use gaintune::execute::Kind;
use serde_json::{Value, json};

fn pelican_pid(domain: &str, q0: [f64; 2]) -> Value {
    json!({"robot": {"preset": "pelican", "bounds_options": {"domain": domain}},
           "controller": {"law": "pid_gravity_compensation", "kp": [60, 20], "kd": [6, 3], "ki": [4, 1]},
           "q0": q0, "q_d": [0.4, 0.3]})
}

/// The pelican's bounds searched in full over `region` (its joint limits, the
/// joint-limits domain): what the motion's box proves, with k_c and k_g searched too.
fn arm_bounds_on(region: &[[f64; 2]]) -> gaintune::model::bounds::ModelBounds {
    let mut m = gaintune::model::presets::Planar2r::PELICAN
        .model("pelican")
        .expect("preset");
    for (j, r) in m.joints.iter_mut().zip(region) {
        j.limits = Some(*r);
    }
    gaintune::model::bounds::model_bounds(
        &[(m, None)],
        gaintune::model::bounds::Method::Sound,
        &gaintune::model::bounds::BoundsSettings {
            domain: gaintune::model::bounds::BoundsDomain::JointLimits,
            ..Default::default()
        },
        &gaintune::work::WorkLimit::none(),
        1.0,
    )
    .expect("bounds")
}

fn condition<'a>(v: &'a Value, id: &str) -> &'a Value {
    v["conditions"]
        .as_array()
        .and_then(|c| c.iter().find(|c| c["id"] == id))
        .unwrap_or_else(|| panic!("no {id}: {}", v["conditions"]))
}

/// The bounds are proved on a box around the motion (narrower than a full turn),
/// here no looser than the full turn's (not a rule: both searches stop within their
/// tolerance, so a wide box can end a little above the full turn), and the
/// certificate names the box, the sublevel set's reach and the conditions of
/// laws::arimoto::region.
#[test]
fn a_motion_check_certifies_on_bounds_proved_over_its_box() {
    let motion = answer(Kind::Check, &pelican_pid("motion", [0.2, 0.1]));
    assert_eq!(motion["certified"], true, "{}", motion["reasons"]);
    let detail = &motion["bounds"]["detail"];
    assert_eq!(detail["domain_kind"], "motion");
    let region: Vec<[f64; 2]> = serde_json::from_value(detail["domain"].clone()).expect("box");
    for ([lo, hi], q_d) in region.iter().zip([0.4, 0.3]) {
        assert!(*lo < q_d && q_d < *hi, "the box holds q_d: {region:?}");
        assert!(
            hi - lo < 2.0 * std::f64::consts::PI,
            "narrower than a turn: {region:?}"
        );
    }
    for id in [
        "arimoto.eq32_b_on_region",
        "arimoto.eq34_on_region",
        "arimoto.sublevel_set_in_region",
    ] {
        assert_eq!(condition(&motion, id)["holds"], true, "{id}");
    }
    assert!(
        motion["domain"]
            .as_str()
            .expect("domain")
            .contains("inside the box B")
    );
    let full = answer(Kind::Check, &pelican_pid("full_turn", [0.2, 0.1]));
    for q in ["lambda_max", "k_m"] {
        let (m, f) = (
            motion["bounds"][q].as_f64().expect("motion"),
            full["bounds"][q].as_f64().expect("full"),
        );
        assert!(
            m <= f * (1.0 + 1e-9),
            "{q}: the box's {m} above the full turn's {f}"
        );
    }
    // Another model hash: the box is part of what the bounds are bounds of.
    assert_ne!(detail["model_hash"], full["bounds"]["detail"]["model_hash"]);
}

/// A start whose sublevel set does not fit any box the search tries is an answer,
/// not an error: not certified, with the failing condition.
#[test]
fn a_start_the_region_cannot_hold_is_not_certified() {
    let mut request = pelican_pid("motion", [-2.5, -2.6]);
    request["controller"]["ki"] = json!([30, 9]);
    let v = answer(Kind::Check, &request);
    assert_eq!(v["certified"], false, "{v}");
    let reasons = v["reasons"].to_string();
    assert!(
        reasons.contains("arimoto.sublevel_set_in_region")
            || reasons.contains("arimoto.eq34_on_region")
            || reasons.contains("arimoto.eq32_b_on_region"),
        "{reasons}"
    );
}

/// Where this version does not prove the region, "motion" is refused at the
/// domain's pointer with what to use instead: tune, the saturated PID, friction,
/// the bounds command.
#[test]
fn the_motion_domain_is_refused_where_it_is_not_proved() {
    let pointer = "/robot/bounds_options/domain";
    let has = |errors: Vec<(String, String)>, word: &str| {
        assert!(
            errors.iter().any(|(p, m)| p == pointer && m.contains(word)),
            "{errors:?}"
        );
    };
    let mut tune = pelican_pid("motion", [0.2, 0.1]);
    tune["controller"] = json!({"law": "pd_gravity_compensation"});
    tune["u_max"] = json!([150, 15]);
    has(refused(Kind::Tune, &tune), "pid_gravity_compensation only");
    let mut simulate = pelican_pid("motion", [0.2, 0.1]);
    simulate["t_final"] = json!(1);
    has(refused(Kind::Simulate, &simulate), "check and tune");
    let kasac_tune = json!({"robot": {"preset": "pelican", "bounds_options": {"domain": "motion"}},
                            "controller": {"law": "saturated_pid"}, "q_d": [0.4, 0.3], "u_max": [150, 15]});
    has(refused(Kind::Tune, &kasac_tune), "check and tune");
    let kasac = json!({"robot": {"preset": "pelican", "bounds_options": {"domain": "motion"}},
                       "controller": {"kp": 60, "kd": 6, "ki": 4}, "q_d": [0.4, 0.3]});
    has(
        refused(Kind::Check, &kasac),
        "pid_gravity_compensation only",
    );
    let mut friction = pelican_pid("motion", [0.2, 0.1]);
    friction["friction"] = json!({"coulomb": [0.5, 0.5]});
    has(refused(Kind::Check, &friction), "without Coulomb friction");
    let bounds = json!({"robot": {"preset": "pelican", "bounds_options": {"domain": "motion"}}});
    has(refused(Kind::Bounds, &bounds), "full_turn");
    // Review of issue #28 (F4): a prismatic joint's box was stated in rad and
    // reached outside the joint's range.
    let prismatic = json!({"robot": {"preset": "stanford_arm_3", "bounds_options": {"domain": "motion"}},
        "controller": {"law": "pid_gravity_compensation", "kp": [200, 200, 400], "kd": [40, 40, 60], "ki": [20, 20, 40]},
        "q0": [0, 0, 0.5], "q_d": [0.5, 0.3, 0.9]});
    has(refused(Kind::Check, &prismatic), "revolute joints");
}

fn pelican_tune(domain: &str) -> Value {
    json!({"robot": {"preset": "pelican", "bounds_options": {"domain": domain}},
           "controller": {"law": "pid_gravity_compensation"},
           "q0": [0.0, 0.0], "q_d": [0.4, 0.3], "u_max": [150, 15],
           "tuning": {"max_simulations": 30}})
}

/// A `"motion"` tune is certified on bounds proved over the box its answer names:
/// the domain text names that very box, and a `check` of the chosen gains on the
/// motion's domain certifies them too (the tune's certificate is a check of its
/// final box, laws::arimoto::region, "Tuning on the motion's box").
#[test]
fn a_motion_tune_is_certified_on_the_box_it_names_and_check_agrees() {
    let tune = answer(Kind::Tune, &pelican_tune("motion"));
    assert_eq!(tune["certified"], true, "{}", tune["reasons"]);
    let detail = &tune["bounds"]["detail"];
    assert_eq!(detail["domain_kind"], "motion");
    let region: Vec<[f64; 2]> = serde_json::from_value(detail["domain"].clone()).expect("box");
    let domain = tune["stability"]["domain"].as_str().expect("domain");
    for [lo, hi] in &region {
        let text = format!("[{}, {}]", num(*lo), num(*hi));
        assert!(domain.contains(&text), "{text} not in {domain}");
    }
    for id in ["arimoto.sublevel_set_in_region", "arimoto.eq34_on_region"] {
        assert_eq!(condition(&tune["stability"], id)["holds"], true, "{id}");
    }
    let gains = &tune["gains"];
    let check = answer(
        Kind::Check,
        &json!({"robot": {"preset": "pelican", "bounds_options": {"domain": "motion"}},
                "controller": {"law": "pid_gravity_compensation", "kp": gains["kp"], "kd": gains["kd"], "ki": gains["ki"]},
                "q0": [0.0, 0.0], "q_d": [0.4, 0.3], "u_max": [150, 15]}),
    );
    assert_eq!(check["certified"], true, "{}", check["reasons"]);
    // Its verification ran and stayed within the limit.
    assert_eq!(tune["verification"]["passed"], true);
}

/// The same tune twice gives the same answer (issue #28, item 3, on the motion's
/// box too: the box search and the widening are deterministic).
#[test]
fn a_motion_tune_gives_the_same_answer_twice() {
    // Timing aside: the answer's, the bounds search's and the integrator's.
    let strip = |mut v: Value| {
        v["bounds"]["detail"]["elapsed_s"] = Value::Null;
        v["verification"]["integrator"]["wall_time_s"] = Value::Null;
        v.as_object_mut().map(|o| o.remove("elapsed_s"));
        v
    };
    let a = strip(answer(Kind::Tune, &pelican_tune("motion")));
    let b = strip(answer(Kind::Tune, &pelican_tune("motion")));
    assert_eq!(a, b);
}

/// Item 2: the torque bounded on the whole sublevel set. Gentle gains and a
/// generous limit: proved (and then below every simulated peak's limit); the same
/// gains with a limit just above the run's peak: not proved, and the answer says the
/// limit holds on the simulated start only, while the certificate stands.
#[test]
fn the_torque_on_the_sublevel_set_is_proved_or_said_to_be_simulated_only() {
    let mut request = pelican_pid("motion", [0.3, 0.2]);
    request["u_max"] = json!([400, 100]);
    let v = answer(Kind::Check, &request);
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    let set = &v["torque_on_set"];
    assert_eq!(set["proved"], true, "{set}");
    let fraction = set["fraction"].as_f64().expect("fraction");
    assert!(fraction > 0.0 && fraction < 1.0, "{fraction}");
    let notes = v["notes"].to_string();
    assert!(
        notes.contains("proved within u_max on the whole sublevel set"),
        "{notes}"
    );

    request["u_max"] = json!([60, 20]);
    let v = answer(Kind::Check, &request);
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    assert_eq!(
        v["torque_on_set"]["proved"], false,
        "{}",
        v["torque_on_set"]
    );
    let notes = v["notes"].to_string();
    assert!(notes.contains("simulated run only"), "{notes}");
    // The bound covers the gravity over the set's reach and the PID part.
    let bound: Vec<f64> =
        serde_json::from_value(v["torque_on_set"]["bound"].clone()).expect("bound");
    let gravity: Vec<f64> =
        serde_json::from_value(v["torque_on_set"]["gravity"].clone()).expect("gravity");
    for (b, g) in bound.iter().zip(&gravity) {
        assert!(b > g && g.is_finite(), "{bound:?} {gravity:?}");
    }
}

/// Without the motion domain, no torque on the set is reported (the full turn's
/// answers are unchanged).
#[test]
fn the_full_turn_reports_no_torque_on_a_set() {
    let mut request = pelican_pid("full_turn", [0.3, 0.2]);
    request["u_max"] = json!([400, 100]);
    let v = answer(Kind::Check, &request);
    assert!(v.get("torque_on_set").is_none(), "{v}");
}

/// The answer's number format (src/text.rs): six decimals, trailing zeros cut.
fn num(x: f64) -> String {
    format!("{x:.6}")
        .trim_end_matches('0')
        .trim_end_matches('.')
        .to_string()
}

/// Review of issue #28 (F1): on sampled bounds λ_min{M} is an estimate from above,
/// so the torque on the set must never be `proved` on them. (The code also guards
/// it in `push_torque_on_region`.) Since sampled bounds no longer reach the motion's
/// box at all (`sampled_bounds_stay_on_a_full_turn`), a sampled check is on a full
/// turn, which reports no torque on a set, and an explicit box with them is refused.
#[test]
fn sampled_bounds_prove_no_torque_on_the_set() {
    let mut request = pelican_pid("motion", [0.3, 0.2]);
    request["u_max"] = json!([400, 100]);
    request["robot"]["bounds_method"] = json!("sampled");
    assert!(!refused(Kind::Check, &request).is_empty());
    request["robot"] = json!({"preset": "pelican", "bounds_method": "sampled"});
    let v = answer(Kind::Check, &request);
    assert_eq!(v["certified"], false);
    assert_eq!(v["bounds"]["detail"]["domain_kind"], "full_turn");
    assert_eq!(v["torque_on_set"], Value::Null, "{}", v["torque_on_set"]);
    assert!(!v["notes"].to_string().contains("is proved within u_max"));
}

/// Review of issue #28 (F2): when the torque on the set is proved, the assumptions
/// say so instead of "no condition bounds it there".
#[test]
fn a_proved_torque_on_the_set_is_not_called_unbounded() {
    let mut request = pelican_pid("motion", [0.3, 0.2]);
    request["u_max"] = json!([400, 100]);
    let v = answer(Kind::Check, &request);
    assert_eq!(v["torque_on_set"]["proved"], true);
    let assumptions = v["assumptions"].to_string();
    assert!(
        assumptions.contains("proved on the whole sublevel set"),
        "{assumptions}"
    );
    assert!(
        !assumptions.contains("no condition bounds it"),
        "{assumptions}"
    );
}

/// Issue #28, item 1: without `bounds_options.domain`, a PID check from a given q0
/// is proved on the motion's box; without q0, or with friction (which the box's
/// proof does not cover), on a full turn, and not refused.
#[test]
fn the_motion_box_is_the_default_for_the_pid_from_a_given_q0() {
    let mut request = pelican_pid("motion", [0.2, 0.1]);
    request["robot"] = json!({"preset": "pelican"});
    let v = answer(Kind::Check, &request);
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    assert_eq!(v["bounds"]["detail"]["domain_kind"], "motion");
    let mut explicit = answer(Kind::Check, &pelican_pid("motion", [0.2, 0.1]));
    let mut by_default = v["bounds"].clone();
    for b in [&mut by_default, &mut explicit["bounds"]] {
        b["detail"]["elapsed_s"] = Value::Null;
    }
    assert_eq!(by_default, explicit["bounds"]);

    request.as_object_mut().map(|o| o.remove("q0"));
    let v = answer(Kind::Check, &request);
    assert_eq!(v["bounds"]["detail"]["domain_kind"], "full_turn");

    let mut friction = pelican_pid("motion", [0.2, 0.1]);
    friction["robot"] = json!({"preset": "pelican"});
    friction["friction"] = json!({"coulomb": [0.5, 0.5]});
    let v = answer(Kind::Check, &friction);
    assert_eq!(v["bounds"]["detail"]["domain_kind"], "full_turn");
    // Review of issue #28 (F5): the answer says why the default stood aside.
    let notes = v["bounds"]["detail"]["notes"].to_string();
    assert!(
        notes.contains("not the motion's box") && notes.contains("Coulomb friction"),
        "{notes}"
    );

    let mut pd = pelican_pid("motion", [0.2, 0.1]);
    pd["robot"] = json!({"preset": "pelican"});
    pd["controller"] = json!({"law": "pd_gravity_compensation", "kp": [60, 20], "kd": [6, 3]});
    let v = answer(Kind::Check, &pd);
    assert_eq!(v["bounds"]["detail"]["domain_kind"], "full_turn");
}

fn pelican_motors() -> Value {
    json!({"resistance": 2, "torque_constant": 0.05, "gear_ratio": 50, "rotor_inertia": 2e-5})
}

/// Issue #28 ("motors go through the same argument", laws::arimoto::region,
/// "Through DC motors"): a check through DC motors without inductance is proved on
/// the motion's box (by default, from a given q0), on the loop's A + G and the
/// bounds of M + D. Gains whose own A is below λ_max{M} (so the law alone fails
/// (32)) are certified because the back-EMF adds G; the box's λ_max is the box
/// search's plus max N²J_m (Weyl, added once); the command's torque on the set is
/// bounded with the law's own A, and a search over the same box without D gives
/// λ_max exactly that much lower.
#[test]
fn a_check_through_dc_motors_is_proved_on_the_motion_box() {
    let request = json!({"robot": {"preset": "pelican"},
        "controller": {"law": "pid_gravity_compensation", "kp": [40, 12], "kd": [0.3, 0.2], "ki": [2, 0.5]},
        "q0": [0, 0], "q_d": [0.5, 0.4], "u_max": [50, 15], "motors": pelican_motors()});
    let v = answer(Kind::Check, &request);
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    let detail = &v["bounds"]["detail"];
    assert_eq!(detail["domain_kind"], "motion");
    for id in [
        "arimoto.eq32_b_on_region",
        "arimoto.eq34_on_region",
        "arimoto.sublevel_set_in_region",
    ] {
        assert_eq!(condition(&v, id)["holds"], true, "{id}");
    }
    // The answer's λ_max is the arm's own on that box plus exactly N²J_m = 2500 ×
    // 2e-5 = 0.05 kg m² (the box itself depends on the rotors: its narrower try is
    // sized by the sublevel set of M + D).
    let region: Vec<[f64; 2]> = serde_json::from_value(detail["domain"].clone()).expect("box");
    let own = arm_bounds_on(&region);
    let shift = v["bounds"]["lambda_max"].as_f64().expect("λ_max") - own.lambda_max.value;
    assert!((shift - 0.05).abs() < 1e-9, "λ_max shifted by {shift}");
    // The law alone, without motors, fails (32) on these gains.
    let mut bare = request.clone();
    bare.as_object_mut().map(|o| o.remove("motors"));
    assert_eq!(answer(Kind::Check, &bare)["certified"], false);
    assert_eq!(v["torque_on_set"]["proved"], true, "{}", v["torque_on_set"]);
    // With inductance the loop is not (45): withheld on the box as on a full turn.
    let mut inductance = request.clone();
    inductance["motors"]["inductance"] = json!(0.004);
    let v = answer(Kind::Check, &inductance);
    assert_eq!(v["certified"], false);
    assert_eq!(v["bounds"]["detail"]["domain_kind"], "motion");
    assert!(
        v["reasons"]
            .to_string()
            .contains("arimoto.motor_inductance"),
        "{}",
        v["reasons"]
    );
}

/// A tune through DC motors from a given q0 is certified on the motion's box, and
/// a check of its gains through the same motors agrees.
#[test]
fn a_tune_through_dc_motors_is_certified_on_the_motion_box() {
    let mut request = pelican_tune("motion");
    request["robot"] = json!({"preset": "pelican"});
    request["motors"] = pelican_motors();
    let tune = answer(Kind::Tune, &request);
    assert_eq!(tune["certified"], true, "{}", tune["reasons"]);
    assert_eq!(tune["bounds"]["detail"]["domain_kind"], "motion");
    let gains = &tune["gains"];
    let check = answer(
        Kind::Check,
        &json!({"robot": {"preset": "pelican"},
                "controller": {"law": "pid_gravity_compensation", "kp": gains["kp"], "kd": gains["kd"], "ki": gains["ki"]},
                "q0": [0.0, 0.0], "q_d": [0.4, 0.3], "u_max": [150, 15], "motors": pelican_motors()}),
    );
    assert_eq!(check["certified"], true, "{}", check["reasons"]);
    assert_eq!(check["bounds"]["detail"]["domain_kind"], "motion");
}

/// Review of issue #28 (motors, F1): a tune through rotors whose best candidate
/// needs a box of its own proved that box on the tune's model, which carries D as
/// its armature, so `bounds.detail` was of M + D (not the arm's, with another
/// model_hash) and `model.mass_matrix_positive_definite` added D to it a second
/// time (0.51 for a λ_min{M + D} of 0.26). The widened box is now proved on the arm
/// and D added once, as for a check.
#[test]
fn a_widened_tune_through_rotors_adds_their_inertia_once() {
    let request = json!({"robot": {"preset": "pelican"}, "controller": {"law": "pid_gravity_compensation"},
        "q_d": [0.5, 0.4], "q0": [0.3, 0.2], "u_max": [150, 15],
        "tuning": {"settle_within": 6, "max_overshoot": 0.2},
        "motors": {"resistance": 2, "torque_constant": 0.05, "gear_ratio": 50, "rotor_inertia": 1e-4}});
    let tune = answer(Kind::Tune, &request);
    assert_eq!(tune["certified"], true, "{}", tune["reasons"]);
    let detail = &tune["bounds"]["detail"];
    assert!(
        detail["notes"].to_string().contains("tried (at most"),
        "the answer's box is a widened one: {}",
        detail["notes"]
    );
    let positive = condition(&tune["stability"], "model.mass_matrix_positive_definite");
    let lambda_min = tune["bounds"]["lambda_min"].as_f64().expect("λ_min");
    let lhs = positive["lhs"].as_f64().expect("lhs");
    assert!(
        (lhs - lambda_min).abs() <= 1e-12 * lambda_min,
        "M ≻ 0 on {lhs}, bounds λ_min{{M + D}} {lambda_min}"
    );
    // D = 2500 × 1e-4 = 0.25 kg m² over the arm's own search, once.
    let own = detail["lambda_min"]["value"]
        .as_f64()
        .expect("the search's λ_min");
    assert!(
        (lambda_min - own - 0.25).abs() < 1e-9,
        "{lambda_min} against {own}"
    );
    let gains = &tune["gains"];
    let check = answer(
        Kind::Check,
        &json!({"robot": {"preset": "pelican"},
                "controller": {"law": "pid_gravity_compensation", "kp": gains["kp"], "kd": gains["kd"], "ki": gains["ki"]},
                "q0": [0.3, 0.2], "q_d": [0.5, 0.4], "u_max": [150, 15], "motors": request["motors"]}),
    );
    assert_eq!(
        check["bounds"]["detail"]["model_hash"],
        detail["model_hash"]
    );
}

/// Review of issue #28 (motors, F2): with an inductance the loop is not (45), and
/// with gear ratios below 10 the bounds do not cover the rotors' coupling, so the
/// certificate is withheld; the torque on the set was still reported "proved
/// within u_max". It is the reduced loop's only, and says so.
#[test]
fn an_uncertified_motor_loop_proves_no_torque_on_the_set() {
    for motors in [
        json!({"resistance": 2, "torque_constant": 0.05, "gear_ratio": 50, "rotor_inertia": 1e-4, "inductance": 0.01}),
        json!({"resistance": 2, "torque_constant": 0.05, "gear_ratio": 5, "rotor_inertia": 0.004}),
    ] {
        let v = answer(
            Kind::Check,
            &json!({"robot": {"preset": "pelican"},
                    "controller": {"law": "pid_gravity_compensation", "kp": [40, 12], "kd": [0.3, 0.2], "ki": [2, 0.5]},
                    "q_d": [0.5, 0.4], "q0": [0.3, 0.3], "u_max": [150, 15], "motors": motors}),
        );
        assert_eq!(v["certified"], false);
        assert_eq!(v["bounds"]["detail"]["domain_kind"], "motion");
        assert_eq!(
            v["torque_on_set"]["proved"], false,
            "{motors}: {}",
            v["torque_on_set"]
        );
        let notes = v["notes"].to_string();
        assert!(!notes.contains("the torque is proved"), "{notes}");
    }
}

/// Issue #28, item 2 ("the simulation then confirms rather than decides"): a
/// check's torque run that has not settled by its t_final withheld the certificate
/// (`verification.not_settled`, issue #26: the rest of the motion was unchecked),
/// also when the torque on the whole sublevel set was proved within u_max, which
/// covers the rest of the motion. It no longer does; a diverged run still would,
/// and without the proof the unsettled run still withholds it.
#[test]
fn an_unsettled_torque_run_does_not_withhold_a_certificate_whose_torque_is_proved() {
    let mut request = pelican_pid("motion", [0.2, 0.1]);
    request["u_max"] = json!([1000, 300]);
    request["t_final"] = json!(0.5);
    let v = answer(Kind::Check, &request);
    assert_eq!(v["torque_on_set"]["proved"], true, "{}", v["torque_on_set"]);
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    assert!(
        v["notes"].to_string().contains("had not settled"),
        "{}",
        v["notes"]
    );
    // The same with the torque not proved (a tight limit): withheld, as before.
    request["u_max"] = json!([150, 15]);
    let v = answer(Kind::Check, &request);
    assert_eq!(v["torque_on_set"]["proved"], false);
    assert_eq!(v["certified"], false);
    assert!(
        v["reasons"]
            .to_string()
            .contains("verification.not_settled")
    );
}

/// Issue #28 ("disturbance goes through the same argument", the case of viscous
/// friction; laws::arimoto::region, "Viscous friction"): the plant's viscous
/// friction was refused on the motion's box, so a URDF with <dynamics damping>
/// always fell back to a full turn. It is the loop's damping, A + F_v: a check with
/// it is proved on the box, its conditions read A + F_v, and its texts say so; gains
/// whose own A fails (32)'s A > R₀ on the box are certified by the friction's F_v.
#[test]
fn viscous_friction_is_damping_on_the_motion_box() {
    let mut request = pelican_pid("motion", [0.2, 0.1]);
    request["robot"] = json!({"preset": "pelican"});
    request["u_max"] = json!([150, 15]);
    request["friction"] = json!({"viscous": [0.5, 0.3]});
    let v = answer(Kind::Check, &request);
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    assert_eq!(v["bounds"]["detail"]["domain_kind"], "motion");
    // λ_m{A + F_v} = min(6 + 0.5, 3 + 0.3) = 3.3 (K_D [6, 3] of `pelican_pid`).
    let a = condition(&v, "arimoto.eq32_a_exceeds_r0");
    assert!(
        (a["lhs"].as_f64().expect("λ_m{A + F_v}") - 3.3).abs() < 1e-12,
        "{a}"
    );
    let notes = v["notes"].to_string();
    assert!(notes.contains("A + F_v"), "{notes}");
    assert!(!notes.contains("no friction"), "{notes}");
    // A K_D below λ_max{M} on the box, lifted above it by the friction.
    let lambda_max = v["bounds"]["lambda_max"].as_f64().expect("λ_max");
    let kd = 0.8 * lambda_max;
    request["controller"]["kd"] = json!([kd, kd]);
    request["friction"] = json!({"viscous": [0.5 * lambda_max, 0.5 * lambda_max]});
    let lifted = answer(Kind::Check, &request);
    assert_eq!(lifted["bounds"]["detail"]["domain_kind"], "motion");
    assert_eq!(
        condition(&lifted, "arimoto.eq32_a_exceeds_r0")["holds"],
        true
    );
    request.as_object_mut().map(|o| o.remove("friction"));
    let bare = answer(Kind::Check, &request);
    assert_eq!(
        condition(&bare, "arimoto.eq32_a_exceeds_r0")["holds"],
        false
    );
}

/// The box's proof rests on sound bounds over the box. With `bounds_method:
/// "sampled"` the default stood on the box anyway and a tune found no candidate to
/// widen, so it answered without a verification (the web form's sampled Panda lost
/// its plots once its URDF's damping no longer sent it to a full turn). Sampled
/// bounds run on a full turn, saying why; an explicit "motion" with them is refused.
#[test]
fn sampled_bounds_stay_on_a_full_turn() {
    let mut request = pelican_pid("motion", [0.2, 0.1]);
    request["robot"] = json!({"preset": "pelican", "bounds_method": "sampled"});
    let v = answer(Kind::Check, &request);
    assert_eq!(v["bounds"]["detail"]["domain_kind"], "full_turn");
    assert!(
        v["bounds"]["detail"]["notes"]
            .to_string()
            .contains("sampled"),
        "{}",
        v["bounds"]["detail"]["notes"]
    );
    request["robot"]["bounds_options"] = json!({"domain": "motion"});
    let errors = refused(Kind::Check, &request);
    assert!(
        errors
            .iter()
            .any(|(p, m)| p == "/robot/bounds_options/domain" && m.contains("sampled")),
        "{errors:?}"
    );
}

/// Review of issue #28: a tune with `settle_within` 10 certified gains whose `check`
/// came back `verification.not_settled`, since the check's torque run lasted its
/// default 5 s and the tune's verification 2 × settle_within. With `t_final` left to
/// its default, a run still moving at 5 s is run again for 20 s, then 80 s
/// (`problem::TORQUE_RUN_HORIZONS`); a given `t_final` is kept as given.
#[test]
fn a_check_of_gains_that_settle_after_5_s_is_not_withheld_by_the_default_t_final() {
    let mut request = pelican_pid("motion", [0.2, 0.1]);
    request["controller"] = json!({"law": "pid_gravity_compensation",
                                   "kp": [30, 8], "kd": [10, 4], "ki": [3, 0.8]});
    request["u_max"] = json!([150, 15]);
    let v = answer(Kind::Check, &request);
    assert_eq!(
        v["torque_on_set"]["proved"], false,
        "{}",
        v["torque_on_set"]
    );
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    assert_eq!(v["verification"]["t_final"], 20.0);
    assert_eq!(v["verification"]["status"], "settled");
    let last = v["verification"]["metrics"]["settling_time"][1]
        .as_f64()
        .expect("settled");
    assert!(last > 5.0, "{last}");
    // Given, t_final is the run's length: 5 s is too short for these gains.
    request["t_final"] = json!(5);
    let v = answer(Kind::Check, &request);
    assert_eq!(v["certified"], false);
    assert!(
        v["reasons"]
            .to_string()
            .contains("verification.not_settled"),
        "{}",
        v["reasons"]
    );
}

/// Issue #28, item 1 ("payload ranges and disturbance go through the same
/// argument"; laws::arimoto::region, "Under a disturbance"): a check under a
/// constant bias is proved on the motion's box (it went to a full turn before), with
/// the disturbance's conditions at the region's α, and its set's level is W(x(0)) at
/// ξ(0) = C⁻¹d: ½Σᵢ(bᵢe₀ᵢ² + 2e₀ᵢdᵢ + α·dᵢ²/cᵢ) (the module doc's W_s, recomputed
/// here by hand from the reported α).
#[test]
fn a_biased_check_is_proved_on_the_motion_box() {
    let (kp, ki, bias) = ([60.0, 20.0], [4.0, 1.0], [1.5, -0.4]);
    let (q0, q_d) = ([0.2, 0.1], [0.4, 0.3]);
    let mut request = pelican_pid("motion", q0);
    request["robot"] = json!({"preset": "pelican"});
    request["disturbance"] = json!({"bias": bias});
    let v = answer(Kind::Check, &request);
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    assert_eq!(v["bounds"]["detail"]["domain_kind"], "motion");
    for id in [
        "arimoto.disturbance_damping",
        "arimoto.disturbance_alpha",
        "arimoto.sublevel_set_in_region",
    ] {
        assert_eq!(condition(&v, id)["holds"], true, "{id}");
    }
    let alpha = v["alpha_interval"][0].as_f64().expect("α");
    let w_s: f64 = (0..2)
        .map(|i| {
            let e = q0[i] - q_d[i];
            0.5 * (kp[i] * e * e + 2.0 * e * bias[i] + alpha * bias[i] * bias[i] / ki[i])
        })
        .sum();
    let domain = v["domain"].as_str().expect("domain");
    assert!(
        domain.contains(&format!("{{W ≤ {}}}", num(w_s))) && domain.contains("ξ(0) = C⁻¹d"),
        "W_s = {w_s}: {domain}"
    );
    // The torque on the set counts the bias the integral holds at the target.
    let exact = answer(Kind::Check, &pelican_pid("motion", q0));
    assert_eq!(exact["certified"], true);
    assert!(
        v["notes"]
            .to_string()
            .contains("disturbance: a constant bias")
    );
    // The same request on a full turn is the disturbance module's certificate.
    request["robot"] = json!({"preset": "pelican", "bounds_options": {"domain": "full_turn"}});
    let full = answer(Kind::Check, &request);
    assert_eq!(full["bounds"]["detail"]["domain_kind"], "full_turn");
    assert!(
        full["domain"]
            .as_str()
            .expect("domain")
            .contains("‖θ − θ₀‖ < π")
    );
}

/// Issue #28, item 1: a payload range on the motion's box. The bounds are proved on
/// the box at the range's ends, the start's level is taken at the worse end, and a
/// bias large enough to need more of the box than the set allows is refused by the
/// fit, not certified.
#[test]
fn a_payload_range_is_proved_on_the_motion_box() {
    let mut request = pelican_pid("motion", [0.2, 0.1]);
    request["robot"] = json!({"preset": "pelican", "payload": {"mass": 0.5, "range": [0.0, 1.0]}});
    request["controller"] = json!({"law": "pid_gravity_compensation",
                                   "kp": [200, 60], "kd": [12, 6], "ki": [10, 3]});
    let v = answer(Kind::Check, &request);
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    assert_eq!(v["bounds"]["detail"]["domain_kind"], "motion");
    assert!(
        v["notes"].to_string().contains("payloads in [0, 1] kg"),
        "{}",
        v["notes"]
    );
    assert_eq!(condition(&v, "arimoto.disturbance_alpha")["holds"], true);
    // Review of issue #28, F3: the k₁ the conditions use (the payload's |Δm|·L_γ
    // here) is stated, not only its parts.
    assert!(
        v["notes"].to_string().contains("N m/rad in all"),
        "{}",
        v["notes"]
    );
    // A bias that the box of half-width π cannot hold.
    request["disturbance"] = json!({"bias": [200, 0]});
    let v = answer(Kind::Check, &request);
    assert_eq!(v["certified"], false);
    assert_eq!(v["bounds"]["detail"]["domain_kind"], "motion");
    assert!(
        v["reasons"]
            .to_string()
            .contains("arimoto.sublevel_set_in_region"),
        "{}",
        v["reasons"]
    );
}

/// Issue #28 (speed): the motion's box serves only the PID with gravity
/// compensation, whose conditions read λ_max, λ_min and k_m; k_c and k_g are not
/// searched there (`model::bounds::needed_on`: on a Panda's box k_c's pencil search
/// was 8 of 14 s). They are still sound values, the enclosure of the whole box (one
/// box), no smaller than what the full search over that box proves, and the detail
/// says `not_needed` and why.
#[test]
fn the_motion_box_does_not_search_what_its_certificate_does_not_read() {
    let v = answer(Kind::Check, &pelican_pid("motion", [0.2, 0.1]));
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    let detail = &v["bounds"]["detail"];
    for q in ["k_c", "k_g"] {
        assert_eq!(detail[q]["status"], "not_needed", "{q}");
        assert_eq!(detail[q]["evaluations"], 1, "{q}");
        assert!(
            detail["notes"]
                .to_string()
                .contains(&format!("{q}: not searched")),
            "{q}: {}",
            detail["notes"]
        );
    }
    for q in ["lambda_max", "lambda_min", "k_m"] {
        assert_ne!(detail[q]["status"], "not_needed", "{q}");
    }
    // The same box searched in full (as the joint-limits domain of a URDF whose
    // limits are that box would be) proves values at most the enclosure's: the
    // enclosure is a sound upper bound of the same supremum.
    let region: Vec<[f64; 2]> = serde_json::from_value(detail["domain"].clone()).expect("box");
    let searched = arm_bounds_on(&region);
    for (q, full) in [("k_c", searched.k_c.value), ("k_g", searched.k_g.value)] {
        let enclosed = v["bounds"][q].as_f64().expect(q);
        assert!(full <= enclosed * (1.0 + 1e-12), "{q}: {full} > {enclosed}");
        assert!(
            detail[q]["estimate"].as_f64().expect("estimate") <= full * (1.0 + 1e-12),
            "{q}: a state above the proved bound"
        );
    }
}

/// Regression (found by the wiring review of issue #31): a start at the target has
/// W(0) = 0 and an unbounded fit; the condition wrote it as ∞, which no condition
/// holds with, so an arm already at its target was "not certified".
#[test]
fn a_start_at_the_target_is_certified_on_the_motion_box() {
    let v = answer(Kind::Check, &pelican_pid("motion", [0.4, 0.3]));
    let fit = condition(&v, "arimoto.sublevel_set_in_region");
    assert_eq!(fit["holds"], true, "{fit}");
    assert_eq!(fit["lhs"].as_f64(), Some(1e12), "{fit}");
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
}
