//! The sampled-data certificate (issue #31, part 1; `laws::arimoto::sampled`,
//! `laws::kasac::sampled`): `stability.sampled_data` for the gravity laws and Kasac's
//! saturated PID, the request's `controller_rate` checked against it, and what is
//! refused. The claim itself is falsified against
//! exact discretisations in the module's unit tests and by simulation in
//! `tests/falsification.rs` (`sampled_data_certificates_survive_their_period`).

mod common;

use gaintune::execute::Kind;
use serde_json::{Value, json};

fn pelican_pid() -> Value {
    // examples/check_arimoto_pid.json
    serde_json::from_str(include_str!("../examples/check_arimoto_pid.json")).expect("JSON")
}

fn with(mut request: Value, key: &str, value: Value) -> Value {
    request[key] = value;
    request
}

/// A check of `request` at a rate just above 1/h is certified, and at half of it
/// is not, by the rate's condition.
fn assert_certified_within_its_period_only(request: &Value, h: f64) {
    let at_rate = common::answer(
        Kind::Check,
        &with(request.clone(), "controller_rate", json!(1.0001 / h)),
    );
    assert_eq!(at_rate["certified"], true, "{}", at_rate["reasons"]);
    let above = common::answer(
        Kind::Check,
        &with(request.clone(), "controller_rate", json!(0.5 / h)),
    );
    assert_eq!(above["certified"], false, "{}", above["reasons"]);
    assert!(
        above["reasons"]
            .as_array()
            .expect("reasons")
            .contains(&json!("sampled.period_within_certified")),
        "{}",
        above["reasons"]
    );
}

#[test]
fn a_check_at_a_rate_within_the_certified_period_is_certified_and_one_above_it_is_not() {
    let plain = common::answer(Kind::Check, &pelican_pid());
    assert_eq!(plain["certified"], true, "{}", plain["reasons"]);
    let h = plain["sampled_data"]["max_period"]
        .as_f64()
        .expect("a period");
    assert!(h > 0.0 && h.is_finite());
    // min_rate is 1/h or the next floats up: a rate of exactly it passes the
    // strict condition (a review's finding, below).
    let min_rate = plain["sampled_data"]["min_rate"].as_f64().expect("a rate");
    assert!(
        1.0 / min_rate < h && min_rate <= (1.0 / h) * (1.0 + 1e-15),
        "{min_rate} {h}"
    );
    // Without a rate the period is informational: no condition.
    let ids: Vec<&str> = plain["conditions"]
        .as_array()
        .expect("conditions")
        .iter()
        .filter_map(|c| c["id"].as_str())
        .collect();
    assert!(!ids.contains(&"sampled.period_within_certified"), "{ids:?}");
    let within = common::answer(
        Kind::Check,
        &with(pelican_pid(), "controller_rate", json!(1.1 / h)),
    );
    assert_eq!(within["certified"], true, "{}", within["reasons"]);
    assert_eq!(
        within["sampled_data"]["controller_period"].as_f64(),
        Some(1.0 / (1.1 / h))
    );
    let slow = common::answer(
        Kind::Check,
        &with(pelican_pid(), "controller_rate", json!(0.9 / h)),
    );
    assert_eq!(slow["certified"], false);
    assert_eq!(slow["reasons"], json!(["sampled.period_within_certified"]));
    let c = slow["conditions"]
        .as_array()
        .expect("conditions")
        .iter()
        .find(|c| c["id"] == "sampled.period_within_certified")
        .expect("the condition")
        .clone();
    assert_eq!(c["lhs"].as_f64(), Some(h));
    assert_eq!(c["holds"], false);
}

#[test]
fn the_same_request_gives_the_same_period() {
    let a = common::answer(Kind::Check, &pelican_pid());
    let b = common::answer(Kind::Check, &pelican_pid());
    assert_eq!(a["sampled_data"], b["sampled_data"]);
}

#[test]
fn the_pd_has_a_period_too() {
    let mut r = pelican_pid();
    r["controller"] = json!({"law": "pd_gravity_compensation", "kp": 30, "kd": 5});
    let v = common::answer(Kind::Check, &r);
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    assert!(
        v["sampled_data"]["max_period"]
            .as_f64()
            .is_some_and(|h| h > 0.0)
    );
    assert_eq!(v["sampled_data"]["epsilon"].as_f64(), Some(0.0));
}

/// The task-space PID has no sampled-data claim and refuses a rate at its pointer;
/// Bestaoui's regulators are discrete already (their Δ is the period).
#[test]
fn laws_without_a_sampled_data_claim_refuse_a_controller_rate_at_its_pointer() {
    let task: Value =
        serde_json::from_str(include_str!("../examples/simulate_task_space_pelican.json"))
            .expect("JSON");
    let decentralised: Value = serde_json::from_str(include_str!(
        "../examples/simulate_decentralised_stanford.json"
    ))
    .expect("JSON");
    for (request, says) in [
        (task, "continuous time"),
        (decentralised, "controller's period"),
    ] {
        let r = with(request, "controller_rate", json!(1000));
        let errors = common::refused(Kind::Simulate, &r);
        assert!(
            errors
                .iter()
                .any(|(p, d)| p == "/controller_rate" && d.contains(says)),
            "{errors:?}"
        );
    }
}

#[test]
fn a_controller_rate_must_be_positive_and_at_most_a_megahertz() {
    // 5e-324 Hz and 1e-300 Hz: a period of ∞ or 1e300 s (a review: held u(0) for
    // the whole run); below 1e-6 Hz is refused.
    for bad in [
        json!(0),
        json!(-100),
        json!(2e6),
        json!("fast"),
        json!(5e-324),
        json!(1e-300),
        json!(9e-7),
    ] {
        let r = with(pelican_pid(), "controller_rate", bad.clone());
        let errors = match gaintune::execute::parse_value(Kind::Check, &r)
            .and_then(|p| gaintune::execute::run(&p, &gaintune::work::WorkLimit::none()))
        {
            Ok(_) => panic!("accepted {bad}"),
            Err(e) => e.errors,
        };
        assert!(
            errors.iter().any(|f| f.pointer == "/controller_rate"),
            "{bad}: {errors:?}"
        );
    }
}

#[test]
fn a_loop_outside_the_claim_has_no_period_and_says_why() {
    // The PD with Coulomb friction on the plant is certified to converge near q_d
    // (its offset F_c/K_P), but Coulomb friction has no bound the claim can carry: no
    // period, and with a rate the certificate is withheld.
    let coulomb = json!({
        "robot": {"preset": "pelican"},
        "controller": {"law": "pd_gravity_compensation", "kp": 30, "kd": 5},
        "q_d": [0.3141592653589793, 0.10471975511965977],
        "friction": {"coulomb": [0.2, 0.1]}
    });
    let v = common::answer(Kind::Check, &coulomb);
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    assert_eq!(v["sampled_data"]["max_period"], Value::Null);
    let reason = v["sampled_data"]["reason"].as_str().expect("a reason");
    assert!(reason.contains("Coulomb"), "{reason}");
    let at_rate = common::answer(Kind::Check, &with(coulomb, "controller_rate", json!(1000)));
    assert_eq!(at_rate["certified"], false);
    assert!(
        at_rate["reasons"]
            .as_array()
            .expect("reasons")
            .contains(&json!("sampled.period_within_certified")),
        "{}",
        at_rate["reasons"]
    );
}

#[test]
fn dc_motors_without_inductance_get_a_period_with_the_back_emf_as_damping() {
    // examples/check_pid_motors.json: the controller holds the voltage, the back-EMF
    // −Gq̇ (ζ = (N K)²/R = 3.125 N m s/rad here, ten times K_D) acts continuously
    // (laws::arimoto::sampled, "Through DC motors"). A check at the rate is
    // certified, twice the period is not, and the held loop simulated at the
    // certified rate (the simulator applies the back-EMF at the current velocity)
    // settles.
    let motors: Value =
        serde_json::from_str(include_str!("../examples/check_pid_motors.json")).expect("JSON");
    let v = common::answer(Kind::Check, &motors);
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    let h = v["sampled_data"]["max_period"]
        .as_f64()
        .unwrap_or_else(|| panic!("a period: {}", v["sampled_data"]));
    assert_certified_within_its_period_only(&motors, h);
    let mut run = with(motors.clone(), "controller_rate", json!(1.0001 / h));
    run["t_final"] = json!(10);
    run["samples"] = json!(50);
    let r = common::answer(Kind::Simulate, &run);
    assert_eq!(r["status"], "settled", "{}", r["notes"]);
    // With armature inductance the currents are states: the continuous certificate
    // is withheld (arimoto.motor_inductance), and so is the period.
    let mut lagging = motors;
    lagging["motors"]["inductance"] = json!(0.001);
    let l = common::answer(Kind::Check, &lagging);
    assert_eq!(l["certified"], false);
    assert_eq!(
        l["sampled_data"]["max_period"],
        Value::Null,
        "{}",
        l["sampled_data"]
    );
}

#[test]
fn a_pid_under_a_payload_range_and_a_bias_gets_a_period_that_a_check_at_its_rate_certifies() {
    // examples/check_pid_disturbance.json: the pelican with payloads in [0, 0.3] kg
    // compensated at 0 kg, a bias and the user's k₂ (laws::arimoto::sampled, "Under a
    // disturbance"). Until the claim covered (21) it had no period.
    let disturbed: Value =
        serde_json::from_str(include_str!("../examples/check_pid_disturbance.json")).expect("JSON");
    let v = common::answer(Kind::Check, &disturbed);
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    let sampled = &v["sampled_data"];
    let h = sampled["max_period"].as_f64().expect("a period");
    assert!(
        sampled["covers"]
            .as_str()
            .is_some_and(|c| c.contains("(21)")),
        "{sampled}"
    );
    assert_certified_within_its_period_only(&disturbed, h);
    // The integral term holds the bias at the target: the bound on the set covers
    // the bias of each end of the range (b = [0.8, −0.3] plus the payload's gravity
    // error, which the pelican's first joint feels at q_d = [0.5, 0.4]).
    let integral = sampled["integral_bound"].as_array().expect("a bound");
    assert!(integral[0].as_f64().is_some_and(|b| b > 0.8), "{sampled}");
    assert!(integral[1].as_f64().is_some_and(|b| b > 0.3), "{sampled}");
    // The same loop under exact compensation claims a longer period: the
    // disturbance's terms cost it.
    let mut exact = disturbed.clone();
    exact["robot"] = json!({"preset": "pelican"});
    exact.as_object_mut().expect("object").remove("disturbance");
    let plain = common::answer(Kind::Check, &exact);
    let h_exact = plain["sampled_data"]["max_period"]
        .as_f64()
        .expect("a period");
    assert!(h_exact > h, "{h_exact} vs {h}");
}

/// Regression (review of issue #31, F4): sampled bounds never certify, and the
/// period is not reported on them either.
#[test]
fn sampled_bounds_give_no_period() {
    let r = json!({
        "robot": {"preset": "pelican", "bounds_method": "sampled"},
        "controller": {"law": "pid_gravity_compensation", "kp": 30, "kd": 5, "ki": 10},
        "q_d": [0.3, 0.1]
    });
    let v = common::answer(Kind::Check, &r);
    assert_eq!(
        v["sampled_data"]["max_period"],
        Value::Null,
        "{}",
        v["sampled_data"]
    );
    assert!(
        v["sampled_data"]["reason"]
            .as_str()
            .is_some_and(|s| s.contains("sampled")),
        "{}",
        v["sampled_data"]
    );
}

#[test]
fn simulate_at_a_rate_carries_the_sampled_condition_in_its_certificate() {
    let r = json!({
        "robot": {"preset": "pelican"},
        "controller": {"law": "pid_gravity_compensation", "kp": 30, "kd": 5, "ki": 10},
        "q_d": [0.3141592653589793, 0.10471975511965977],
        "controller_rate": 100,
        "t_final": 2,
        "samples": 8
    });
    let v = common::answer(Kind::Simulate, &r);
    let text = v.to_string();
    assert!(text.contains("sampled.period_within_certified"), "{text}");
}

/// The README shows `gaintune check examples/check_arimoto_pid.json | grep -A1
/// '"max_period"'` and its two lines: they must be what the check answers.
#[test]
fn the_readme_shows_the_period_the_example_gets() {
    let v = common::answer(Kind::Check, &pelican_pid());
    let readme = include_str!("../README.md");
    for key in ["max_period", "min_rate"] {
        let line = format!("    \"{key}\": {},", v["sampled_data"][key]);
        assert!(readme.contains(&line), "README lacks {line}");
    }
}

/// Regression (review of issue #31, W1): a check at a controller rate runs its torque
/// runs at that rate (the torque held between updates), and the proved torque on the
/// continuous set does not excuse them.
#[test]
fn a_checks_torque_runs_hold_the_torque_at_its_controller_rate() {
    let mut r = pelican_pid();
    r["robot"] = json!({"preset": "pelican"});
    r["u_max"] = json!([150, 15]);
    r["controller_rate"] = json!(5000);
    let v = common::answer(Kind::Check, &r);
    let dt_max = v["verification"]["integrator"]["dt_max"]
        .as_f64()
        .expect("a torque run");
    assert!(dt_max <= 1.0 / 5000.0 * (1.0 + 1e-9), "{dt_max}");
}

/// Review of issue #31, W2: the sampled loop's set is larger than the continuous
/// one's, so its integral bound is reported and is at least the bound on the
/// continuous set's W(0) level at the same α (W̄ ≥ W(0)).
#[test]
fn the_sampled_loop_reports_its_own_integral_bound() {
    let v = common::answer(Kind::Check, &pelican_pid());
    let s = &v["sampled_data"];
    let bound = s["integral_bound"].as_array().expect("a bound per joint");
    assert_eq!(bound.len(), 2);
    assert!(
        bound
            .iter()
            .all(|b| b.as_f64().is_some_and(|b| b > 0.0 && b.is_finite()))
    );
    let mut pd = pelican_pid();
    pd["controller"] = json!({"law": "pd_gravity_compensation", "kp": 30, "kd": 5});
    let v = common::answer(Kind::Check, &pd);
    assert_eq!(v["sampled_data"]["integral_bound"], Value::Null);
}

/// A tune at a rate no candidate reaches is not certified: every candidate's
/// certificate carries the sampled condition, none is admissible, and the answer
/// names the rate's condition (the Pelican example at 1 kHz: its modest gains'
/// period is ~10⁻⁴ s, its tuned ones' ~10⁻⁵ s); the best gains certified in
/// continuous time are offered, labelled so.
#[test]
fn a_tune_at_a_rate_no_candidate_reaches_is_not_certified_and_says_why() {
    let request: Value =
        serde_json::from_str(include_str!("../examples/tune_pelican_gravity_pid.json"))
            .expect("JSON");
    let v = common::answer(Kind::Tune, &with(request, "controller_rate", json!(1000)));
    assert_eq!(v["certified"], false);
    let reasons = v["reasons"].as_array().expect("reasons");
    for r in [
        "tuning.no_admissible_gains",
        "sampled.period_within_certified",
    ] {
        assert!(reasons.contains(&json!(r)), "{r} in {reasons:?}");
    }
    let candidates = v["tuning"]["candidates"].as_array().expect("candidates");
    assert!(!candidates.is_empty());
    assert!(
        candidates.iter().all(|c| c["certified"] == false),
        "no candidate is certified at 1 kHz"
    );
    // Offered for engineering: the best gains certified in continuous time, said
    // so, with their period and a verification at the rate.
    assert!(v["gains"].is_object(), "{v}");
    assert!(
        v["notes"].as_array().expect("notes").iter().any(|n| n
            .as_str()
            .is_some_and(|n| n.contains("no candidate is certified at controller_rate"))),
        "{}",
        v["notes"]
    );
    let h = v["stability"]["sampled_data"]["max_period"]
        .as_f64()
        .expect("a period");
    assert!(h < 1e-3, "{h}");
    let dt_max = v["verification"]["integrator"]["dt_max"]
        .as_f64()
        .expect("run");
    assert!(dt_max <= 1e-3 * (1.0 + 1e-9), "{dt_max}");
}

/// Regression (issue #31): the tuner chose its gains in continuous time and then
/// found them not certified at the request's rate. At 97 kHz the continuous tune's
/// gains (period 1.02e-5 s) miss the rate; the tune at the rate finds other gains
/// whose own period covers it, and verifies them at the rate.
#[test]
fn a_tune_at_a_rate_chooses_gains_certified_at_that_rate() {
    let request: Value =
        serde_json::from_str(include_str!("../examples/tune_pelican_gravity_pid.json"))
            .expect("JSON");
    let rate = 97_000.0;
    let continuous = common::answer(Kind::Tune, &request);
    assert_eq!(continuous["certified"], true, "{}", continuous["reasons"]);
    let h_continuous = continuous["stability"]["sampled_data"]["max_period"]
        .as_f64()
        .expect("a period");
    assert!(
        h_continuous < 1.0 / rate,
        "the case needs the continuous choice to miss the rate: {h_continuous}"
    );
    let v = common::answer(Kind::Tune, &with(request, "controller_rate", json!(rate)));
    assert_eq!(v["certified"], true, "{} {}", v["reasons"], v["notes"]);
    let h = v["stability"]["sampled_data"]["max_period"]
        .as_f64()
        .expect("a period");
    assert!(h > 1.0 / rate, "{h}");
    assert_ne!(v["gains"], continuous["gains"]);
    let chosen = v["tuning"]["candidates"]
        .as_array()
        .expect("candidates")
        .iter()
        .find(|c| c["gains"] == v["gains"])
        .expect("the chosen candidate");
    assert_eq!(chosen["certified"], true, "{chosen}");
    // Its verification ran at the rate: steps no longer than the period.
    let dt_max = v["verification"]["integrator"]["dt_max"]
        .as_f64()
        .expect("run");
    assert!(dt_max <= (1.0 / rate) * (1.0 + 1e-9), "{dt_max}");
}

/// Regression (cold review of issue #31, finding A): gains certified at the rate on
/// the tune's first box could fail a check at the same rate, whose box, proved from
/// the gains, gave a 0.1 % shorter period. A tune at a rate now answers with a box a
/// check of its gains proves, so the two agree (found by a random search over q0).
#[test]
fn a_tune_at_a_rate_agrees_with_a_check_of_its_gains_at_that_rate() {
    let request = json!({
        "robot": {"preset": "pelican"},
        "controller": {"law": "pid_gravity_compensation"},
        "q_d": [0.5, 0.4], "u_max": [150, 15], "q0": [0.864, 1.093],
        "controller_rate": 46110
    });
    let tuned = common::answer(Kind::Tune, &request);
    assert_eq!(
        tuned["certified"], true,
        "{} {}",
        tuned["reasons"], tuned["notes"]
    );
    let mut check = request.clone();
    check["controller"] = json!({
        "law": "pid_gravity_compensation",
        "kp": tuned["gains"]["kp"], "kd": tuned["gains"]["kd"], "ki": tuned["gains"]["ki"]
    });
    let checked = common::answer(Kind::Check, &check);
    assert_eq!(
        checked["certified"], true,
        "{} {}",
        checked["reasons"], checked["notes"]
    );
    assert_eq!(
        checked["sampled_data"]["max_period"],
        tuned["stability"]["sampled_data"]["max_period"]
    );
    assert_eq!(
        checked["bounds"]["detail"]["domain"],
        tuned["bounds"]["detail"]["domain"]
    );
}

/// The Kasac 2R preset with the gains `tune` gives examples/tune_kasac_2r_preset.json.
fn kasac_2r() -> Value {
    let tuned = common::answer(
        Kind::Tune,
        &serde_json::from_str(include_str!("../examples/tune_kasac_2r_preset.json")).expect("JSON"),
    );
    assert_eq!(tuned["certified"], true, "{}", tuned["reasons"]);
    json!({
        "robot": {"preset": "kasac_2r"},
        "controller": {"law": "saturated_pid", "kp": 500, "s_max": 0.5,
                       "kd": tuned["gains"]["kd"], "ki": tuned["gains"]["ki"]},
        "q_d": [std::f64::consts::FRAC_PI_4, std::f64::consts::FRAC_PI_3]
    })
}

/// Issue #31 for Kasac's law (`laws::kasac::sampled`): a period is certified, a rate
/// above 1/h is certified, one below it is not, by the condition alone; the tune
/// gives the same period as a check of its gains.
#[test]
fn a_kasac_check_at_a_rate_within_its_period_is_certified_and_one_above_it_is_not() {
    let r = kasac_2r();
    let plain = common::answer(Kind::Check, &r);
    assert_eq!(plain["certified"], true, "{}", plain["reasons"]);
    let s = &plain["sampled_data"];
    let h = s["max_period"].as_f64().expect("a period");
    assert!(h > 1e-6 && h < 1e-2, "{s}");
    assert!(s["covers"].as_str().is_some_and(|c| c.contains("kasac")));
    assert_eq!(s["integral_bound"].as_array().map(Vec::len), Some(2));
    let within = common::answer(
        Kind::Check,
        &with(r.clone(), "controller_rate", json!(1.1 / h)),
    );
    assert_eq!(within["certified"], true, "{}", within["reasons"]);
    let slow = common::answer(
        Kind::Check,
        &with(r.clone(), "controller_rate", json!(0.9 / h)),
    );
    assert_eq!(slow["certified"], false);
    assert_eq!(slow["reasons"], json!(["sampled.period_within_certified"]));
    // The tune reports the same claim for the same gains.
    let tune: Value =
        serde_json::from_str(include_str!("../examples/tune_kasac_2r_preset.json")).expect("JSON");
    let tuned = common::answer(Kind::Tune, &tune);
    assert_eq!(
        tuned["stability"]["sampled_data"]["max_period"].as_f64(),
        Some(h)
    );
    // A tune at a rate no common scaling of K_D and K_I reaches (1 kHz: the longest
    // period over t is ~1.8·10⁻⁴ s) is not certified, by that condition, and says so.
    let at_rate = common::answer(
        Kind::Tune,
        &with(tune.clone(), "controller_rate", json!(1000)),
    );
    assert_eq!(at_rate["certified"], false);
    assert_eq!(
        at_rate["reasons"],
        json!(["sampled.period_within_certified"])
    );
    assert!(
        at_rate["notes"]
            .to_string()
            .contains("neither the Î-optimal gains"),
        "{}",
        at_rate["notes"]
    );
    // At 10 kHz, below the optimum's least certified rate (14 kHz): the optimum
    // misses it, K_D and K_I scaled together reach it, and a check of those gains
    // at the rate agrees.
    let scaled = common::answer(Kind::Tune, &with(tune, "controller_rate", json!(10000)));
    assert_eq!(scaled["certified"], true, "{}", scaled["reasons"]);
    let kd = scaled["gains"]["kd"][0].as_f64().expect("K_D");
    assert!(kd < 34.0, "scaled below the optimum's 34.43: {kd}");
    let ratio = kd / 34.4280678205401;
    let ki = scaled["gains"]["ki"][0].as_f64().expect("K_I");
    assert!(
        (ki / 525.6538911100685 - ratio).abs() < 1e-12,
        "K_I scaled with K_D"
    );
    let mut check = r.clone();
    check["controller"]["kd"] = scaled["gains"]["kd"].clone();
    check["controller"]["ki"] = scaled["gains"]["ki"].clone();
    check["controller_rate"] = json!(10000);
    let checked = common::answer(Kind::Check, &check);
    assert_eq!(checked["certified"], true, "{}", checked["reasons"]);
    assert_eq!(
        checked["sampled_data"]["max_period"],
        scaled["stability"]["sampled_data"]["max_period"]
    );
}

/// On given bounds Kasac's claim needs λ_min{M} and |g(q_d)| (robot.bounds.gravity_max):
/// without them no period, and the reason names the field.
#[test]
fn a_kasac_check_on_bounds_needs_lambda_min_and_gravity_max_for_a_period() {
    let published: Value =
        serde_json::from_str(include_str!("../examples/check_kasac_published.json")).expect("JSON");
    let v = common::answer(Kind::Check, &published);
    assert_eq!(v["certified"], true, "{}", v["reasons"]);
    assert_eq!(v["sampled_data"]["max_period"], Value::Null);
    assert!(
        v["sampled_data"]["reason"]
            .as_str()
            .is_some_and(|r| r.contains("lambda_min")),
        "{}",
        v["sampled_data"]
    );
    let mut r = published.clone();
    r["robot"]["bounds"]["lambda_min"] = json!(0.05);
    let v = common::answer(Kind::Check, &r);
    assert!(
        v["sampled_data"]["reason"]
            .as_str()
            .is_some_and(|r| r.contains("gravity_max")),
        "{}",
        v["sampled_data"]
    );
    r["robot"]["bounds"]["gravity_max"] = json!([60, 20]);
    let v = common::answer(Kind::Check, &r);
    assert!(
        v["sampled_data"]["max_period"]
            .as_f64()
            .is_some_and(|h| h > 0.0),
        "{}",
        v["sampled_data"]
    );
}

/// Simulating Kasac's law at its certified period settles, from the example's start;
/// at a rate far below, the run diverges and its certificate is withheld by name.
#[test]
fn a_kasac_simulation_at_its_certified_period_settles() {
    let r = kasac_2r();
    let h = common::answer(Kind::Check, &r)["sampled_data"]["max_period"]
        .as_f64()
        .expect("a period");
    let mut run = with(r, "controller_rate", json!(1.0001 / h));
    run["t_final"] = json!(5);
    run["samples"] = json!(8);
    let v = common::answer(Kind::Simulate, &run);
    assert_eq!(v["status"], "settled", "{}", v["notes"]);
    // At 100 Hz the held loop diverges, and the run says the certificate is
    // withheld for it by the sampled condition.
    run["controller_rate"] = json!(100);
    let v = common::answer(Kind::Simulate, &run);
    assert_ne!(v["status"], "settled");
    assert!(
        v["notes"]
            .to_string()
            .contains("sampled.period_within_certified"),
        "{}",
        v["notes"]
    );
}

/// A URDF that ships `<dynamics damping>` (example-robot-data's double pendulum,
/// 0.05 N m s/rad per joint) gets a sampled-data period for both claims: the plant's
/// viscous friction is in them as damping, acting continuously (`laws::hold`,
/// "Viscous friction on the plant"; before, any friction left the period null).
/// Coulomb friction still does, and says so.
#[test]
fn a_urdf_with_viscous_damping_as_shipped_gets_a_period_and_coulomb_friction_none() {
    let urdf = include_str!(
        "fixtures/urdf_corpus/example-robot-data/double_pendulum_description/double_pendulum_continuous.urdf"
    );
    assert!(
        urdf.contains("damping=\"0.05\""),
        "the fixture ships damping"
    );
    for controller in [
        json!({"law": "saturated_pid", "kp": 100, "kd": 1.36, "ki": 30.8}),
        json!({"law": "pid_gravity_compensation", "kp": 30, "kd": 2, "ki": 5}),
    ] {
        let r = json!({"robot": {"urdf": urdf}, "controller": controller, "q_d": [0.5, 0.3]});
        let v = common::answer(Kind::Check, &r);
        assert_eq!(v["certified"], true, "{controller}: {}", v["reasons"]);
        let h = v["sampled_data"]["max_period"].as_f64();
        assert!(
            h.is_some_and(|h| h > 0.0),
            "{controller}: {}",
            v["sampled_data"]
        );
        // More friction in the request: a period still, the plant's damping counted.
        let damped = common::answer(
            Kind::Check,
            &with(r.clone(), "friction", json!({"viscous": [0.5, 0.5]})),
        );
        assert!(
            damped["sampled_data"]["max_period"].as_f64().is_some(),
            "{}",
            damped["sampled_data"]
        );
        let coulomb = common::answer(
            Kind::Check,
            &with(
                r,
                "friction",
                json!({"viscous": [0.05, 0.05], "coulomb": [0.1, 0.1]}),
            ),
        );
        assert_eq!(coulomb["sampled_data"]["max_period"], Value::Null);
    }
}

/// Review of issue #31 (falsification, finding 2): a `controller_rate` of exactly the
/// reported `min_rate` is certified, on the gravity laws and on Kasac's saturated PID
/// (the condition is strict: `max_period > 1/controller_rate`).
#[test]
fn a_check_at_exactly_the_reported_min_rate_is_certified() {
    // The published gains (examples/check_kasac_published.json) on the paper's arm
    // as a model, whose bounds give the claim its λ_min and gravity bound.
    let mut kasac: Value =
        serde_json::from_str(include_str!("../examples/check_kasac_published.json")).expect("JSON");
    kasac["robot"] = json!({"preset": "kasac_2r"});
    for request in [pelican_pid(), kasac] {
        let plain = common::answer(Kind::Check, &request);
        let Some(rate) = plain["sampled_data"]["min_rate"].as_f64() else {
            panic!("a period: {}", plain["sampled_data"]);
        };
        let at = common::answer(Kind::Check, &with(request, "controller_rate", json!(rate)));
        let c = at["conditions"]
            .as_array()
            .expect("conditions")
            .iter()
            .find(|c| c["id"] == "sampled.period_within_certified")
            .expect("the condition")
            .clone();
        assert_eq!(c["holds"], true, "{c}");
    }
}
