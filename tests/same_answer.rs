//! Issue #28, "the same request, the same answer": a bounds search ends by its box
//! budget (or its tolerance), never by the clock unless the request asks for one,
//! and an answer a clock did shape says so at its top level.

mod common;

use common::answer;
use gaintune::execute::{self, Kind};
use gaintune::work::WorkLimit;

fn fixture(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/tests/fixtures/{name}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("fixture")
}

/// Regression (issue #28): the default search ran 20 s of wall clock, so a 6- or
/// 7-joint arm's bounds (and the gains and verdicts on them) were wherever the
/// machine's speed got it: the Panda gave k_c 12.70, 15.56, 15.73, 13.75 on four
/// runs. The default ends by boxes.
#[test]
fn the_default_bounds_search_has_no_clock() {
    let defaults = gaintune::model::bounds::BoundsSettings::default();
    assert_eq!(defaults.time_budget, None);
    assert_eq!(
        defaults.max_boxes,
        gaintune::model::bounds::DEFAULT_MAX_BOXES
    );
}

/// A search ended by its box budget is the same search on every run: the same
/// values, estimates, states and box counts, byte for byte (timing aside), and no
/// clock_cut.
#[test]
fn a_search_ended_by_its_box_budget_gives_the_same_bounds_every_run() {
    let request = serde_json::json!({
        "robot": {"urdf": fixture("ur5.urdf"), "tip": "tool0",
                  "bounds_options": {"max_boxes": 40}}
    });
    let strip = |mut v: serde_json::Value| {
        v["detail"]["elapsed_s"] = serde_json::Value::Null;
        v
    };
    let first = strip(answer(Kind::Bounds, &request));
    let second = strip(answer(Kind::Bounds, &request));
    assert_eq!(first["clock_cut"], serde_json::Value::Null, "{first}");
    assert_eq!(first["detail"]["clock_cut"], serde_json::Value::Null);
    let mut exhausted = 0;
    for q in ["lambda_max", "lambda_min", "k_c", "k_g", "k_m"] {
        let d = &first["detail"][q];
        if d["status"] == "budget_exhausted" {
            exhausted += 1;
            assert!(d["evaluations"].as_u64().expect("count") >= 40, "{q}: {d}");
        }
    }
    assert!(
        exhausted > 0,
        "the budget must end some search here: {first}"
    );
    assert_eq!(first.to_string(), second.to_string());
}

/// A time limit that ends a search is the request's choice, and the answer says at
/// its top level (JSON and text) that it is not reproducible, naming the searches.
#[test]
fn a_time_limit_that_ends_the_search_is_reported_at_the_top_level() {
    let request = serde_json::json!({
        "robot": {"urdf": fixture("ur5.urdf"), "tip": "tool0",
                  "bounds_options": {"time_limit": 0.001}}
    });
    let v = answer(Kind::Bounds, &request);
    let clock = v["clock_cut"].as_str().expect("clock_cut");
    assert!(clock.starts_with("not reproducible"), "{clock}");
    assert!(
        clock.contains("bounds_options.time_limit (0.001 s)"),
        "{clock}"
    );
    assert!(clock.contains("k_c"), "{clock}");
    assert_eq!(v["detail"]["clock_cut"], v["clock_cut"]);
    let parsed = execute::parse_value(Kind::Bounds, &request).expect("valid");
    let text = execute::run(&parsed, &WorkLimit::none())
        .expect("runs")
        .text();
    assert_eq!(text.lines().nth(1), Some(clock), "{text}");
}

/// Regression (issue #28, item 4): the chosen candidate sat at 0.99993 of u_max on
/// the Panda's joint 6 (certified on one run, "torque limit exceeded" on the next):
/// admissibility read the torque against u_max, not the headroom the request gives.
/// Every admissible candidate keeps it.
#[test]
fn admissible_candidates_keep_the_torque_headroom() {
    let request = serde_json::json!({
        "robot": {"preset": "pelican"},
        "controller": {"law": "pid_gravity_compensation"},
        "q_d": [0.5, 0.4], "u_max": [150, 15],
        "tuning": {"torque_headroom": 0.6}
    });
    let v = answer(Kind::Tune, &request);
    let candidates = v["tuning"]["candidates"].as_array().expect("candidates");
    assert!(candidates.iter().any(|c| c["admissible"] == true), "{v}");
    for c in candidates.iter().filter(|c| c["admissible"] == true) {
        let t = c["torque_ratio"].as_f64().expect("torque ratio");
        // Within the half percent of u_max the simulated peak may miss the shaped
        // one by (`HEADROOM_SLACK`).
        assert!(t <= 0.605, "an admissible candidate at {t} of u_max");
    }
}

/// Regression (issue #28, item 4): with nothing admissible, the summary's "least
/// overshoot" and "least peak torque" came from different candidates. It now names
/// one candidate, the closest, and every figure is that candidate's, with what it
/// misses in the aim's unit.
#[test]
fn a_failed_tune_summarises_one_candidate_in_the_aims_units() {
    let request = serde_json::json!({
        "robot": {"preset": "pelican"},
        "controller": {"law": "pid_gravity_compensation"},
        "q_d": [0.5, 0.4], "u_max": [150, 15],
        "tuning": {"settle_within": 0.1, "max_simulations": 6}
    });
    let v = answer(Kind::Tune, &request);
    assert_eq!(v["certified"], false);
    let notes = v["notes"].to_string() + &v["tuning"]["notes"].to_string();
    let at = notes
        .find("the closest, ω = ")
        .expect("the closest candidate named");
    let rest = &notes[at + "the closest, ω = ".len()..];
    let omega: f64 = rest
        .split(' ')
        .next()
        .and_then(|w| w.parse().ok())
        .expect("ω");
    let closest = v["tuning"]["candidates"]
        .as_array()
        .expect("candidates")
        .iter()
        .find(|c| (c["bandwidth"].as_f64().unwrap_or(0.0) - omega).abs() <= 5e-4 * omega)
        .expect("the named candidate is listed");
    // Every figure quoted is the named candidate's own.
    let rest = rest.split("\",").next().unwrap_or(rest);
    let mut quoted = 0;
    match closest["settling_time"].as_f64() {
        Some(t) if t > 0.1 => {
            assert!(
                rest.contains(&format!("settles in {t:.3} s")),
                "{rest} / {closest}"
            );
            assert!(rest.contains("beyond settle_within 0.1 s"), "{rest}");
            quoted += 1;
        }
        Some(_) => assert!(!rest.contains("settle"), "{rest} / {closest}"),
        None => {
            assert!(
                // Each candidate runs as long as the verification (5 s by default).
                rest.contains("does not settle within its 5 s run"),
                "{rest}"
            );
            quoted += 1;
        }
    }
    let torque = closest["torque_ratio"].as_f64().expect("torque ratio");
    if rest.contains("peaks at") {
        assert!(
            rest.contains(&format!("({torque:.3} of u_max")),
            "{rest} / {closest}"
        );
        quoted += 1;
    }
    let overshoot = closest["overshoot_ratio"].as_f64().expect("overshoot");
    if rest.contains("overshoots") {
        assert!(
            rest.contains(&format!("overshoots {:.1} %", 100.0 * overshoot)),
            "{rest} / {closest}"
        );
        quoted += 1;
    }
    assert!(quoted > 0, "{rest}");
}

/// Review of issue #28 (F1): with η = 1 the half-percent slack let a candidate at
/// 1.005 of u_max count as admissible. The slack never passes u_max.
#[test]
fn no_admissible_candidate_exceeds_u_max_whatever_the_headroom() {
    let request = serde_json::json!({
        "robot": {"preset": "kasac_2r"},
        "controller": {"law": "pd_gravity_compensation"},
        "q0": [-0.9840791380063572, 0.9987065166466194],
        "q_d": [0.5697559138420714, -0.9427654196234021],
        "u_max": [155.22057514238097, 11.12739001154481],
        "tuning": {"torque_headroom": 1.0}
    });
    let v = answer(Kind::Tune, &request);
    for c in v["tuning"]["candidates"].as_array().expect("candidates") {
        if c["meets_aims"] == true {
            let t = c["torque_ratio"].as_f64().expect("ratio");
            assert!(t <= 1.0, "a candidate meeting the aims at {t} of u_max");
        }
    }
}

/// Review of issue #28 (item 4): a candidate's runs ended at settle_within + 1 s
/// while its verification ran to t_final, so a joint that left its band after 4 s
/// read as settled in 2.6 s and was chosen, while the verification saw it settle at
/// 5.2 s, beyond settle_within 3 s. Each candidate now runs as long as the
/// verification: the chosen candidate's settling time is its verification's.
#[test]
fn a_chosen_candidates_settling_time_is_its_verifications() {
    let request = serde_json::json!({
        "robot": {"preset": "planar_2r", "bounds_options": {"domain": "motion"},
                  "params": {"l1": 0.5, "l2": 0.5, "lc1": 0.25, "lc2": 0.4, "m1": 3, "m2": 5,
                             "I1": 0.05, "I2": 0.02, "angle_zero": "horizontal"}},
        "controller": {"law": "pid_gravity_compensation"},
        "u_max": [300, 100], "q0": [0.958, 1.092], "q_d": [0.825, 2.065]
    });
    let v = answer(Kind::Tune, &request);
    let chosen = v["tuning"]["chosen"].as_u64().expect("a chosen candidate") as usize;
    let candidate = &v["tuning"]["candidates"][chosen];
    let run = candidate["settling_time"].as_f64().expect("settled");
    let verified = v["verification"]["metrics"]["settling_time"]
        .as_array()
        .expect("settling times")
        .iter()
        .map(|t| t.as_f64().expect("settled"))
        .fold(0.0f64, f64::max);
    // A stiff candidate's run is ode23s's at rtol 1e-7 and the verification
    // DOPRI5's at 1e-8 (issue #30): they agree to ~1e-5 s; the bug was 2.6 s.
    assert!(
        (run - verified).abs() <= 1e-4 * verified.max(1.0),
        "candidate {run} s, verification {verified} s"
    );
    assert!(verified <= 3.0, "{verified}");
}

/// The tuner assesses its grid and its margin sweep in parallel (rayon) and pushes
/// the candidates in grid order: the answer on one thread and on two is the same,
/// byte for byte (timing aside), candidates, costs and choice included.
#[test]
fn the_tuners_parallel_grid_gives_the_answer_of_one_thread() {
    let request = serde_json::json!({
        "robot": {"preset": "planar_2r",
                  "params": {"l1": 0.5, "l2": 0.5, "lc1": 0.25, "lc2": 0.4, "m1": 3, "m2": 5,
                             "I1": 0.05, "I2": 0.02, "angle_zero": "horizontal"}},
        "controller": {"law": "pid_gravity_compensation"},
        "u_max": [300, 100], "q0": [0.958, 1.092], "q_d": [0.825, 2.065]
    });
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool");
        let mut v = pool.install(|| answer(Kind::Tune, &request));
        v["bounds"]["detail"]["elapsed_s"] = serde_json::Value::Null;
        v["verification"]["integrator"]["wall_time_s"] = serde_json::Value::Null;
        for p in v["payload_verifications"]
            .as_array_mut()
            .into_iter()
            .flatten()
        {
            p["integrator"]["wall_time_s"] = serde_json::Value::Null;
        }
        v
    };
    let (one, two) = (on(1), on(2));
    assert!(
        one["tuning"]["candidates"].as_array().map_or(0, Vec::len) > 15,
        "the grid and more: {one}"
    );
    assert_eq!(one, two);
}

/// Review of issue #31 (falsification, finding 1): a simulation's own time budget
/// that stops it decides, by the machine's speed, where the run ends, and the answer
/// says so at its top level, as a bounds search's time limit does (a check's
/// verification at a 242 kHz controller rate ran out of its 10 s on this machine
/// with `clock_cut` null). A step budget is the same on every machine: no clock.
#[test]
fn a_simulation_stopped_by_its_time_budget_says_so_at_the_top_level() {
    let mut request: serde_json::Value =
        serde_json::from_str(include_str!("../examples/simulate_kasac_2r.json")).expect("JSON");
    request["t_final"] = serde_json::json!(50);
    request["budget"] = serde_json::json!({"time_limit": 0.001});
    let v = answer(Kind::Simulate, &request);
    assert_eq!(v["status"], "budget_exhausted", "{}", v["notes"]);
    let clock = v["clock_cut"].as_str().expect("clock_cut");
    assert!(
        clock.contains("time budget (0.001 s, budget.time_limit)")
            && clock.contains("this machine's speed decided"),
        "{clock}"
    );
    let parsed = execute::parse_value(Kind::Simulate, &request).expect("valid");
    let outcome = execute::run(&parsed, &WorkLimit::none()).expect("runs");
    // Regression (read-through of #31's change): the run's own sentence was also a
    // top-level `clock_cut` of the simulate report, so the service's bytes, which
    // splice the answer's `clock_cut` in, held the key twice.
    let provenance = execute::Provenance {
        input_sha256: execute::input_sha256(Kind::Simulate, &request),
        gaintune_version: "test",
    };
    let bytes = String::from_utf8(outcome.to_json_bytes(&provenance)).expect("UTF-8");
    assert_eq!(bytes.matches("\"clock_cut\"").count(), 1, "{bytes}");
    let text = outcome.text();
    assert!(
        text.lines()
            .nth(1)
            .is_some_and(|l| l.contains("this machine's speed decided")),
        "{text}"
    );
    // Ended by its step budget instead: the same on every machine, no clock_cut.
    request["budget"] = serde_json::json!({"max_steps": 50});
    let v = answer(Kind::Simulate, &request);
    assert_eq!(v["status"], "budget_exhausted", "{}", v["notes"]);
    assert!(v["clock_cut"].is_null(), "{}", v["clock_cut"]);
    assert!(
        v["notes"].as_array().expect("notes").iter().any(|n| n
            .as_str()
            .is_some_and(|n| n.contains("step budget (budget.max_steps, 50)"))),
        "{}",
        v["notes"]
    );
}

/// The same for the task-space PID's run (its own report, `TaskSpaceRun::budget_cut`).
#[test]
fn a_task_space_run_stopped_by_its_time_budget_says_so_at_the_top_level() {
    let mut request: serde_json::Value =
        serde_json::from_str(include_str!("../examples/simulate_task_space_pelican.json"))
            .expect("JSON");
    request["t_final"] = serde_json::json!(200);
    request["budget"] = serde_json::json!({"time_limit": 0.001});
    let v = answer(Kind::Simulate, &request);
    assert_eq!(
        v["verification"]["status"], "budget_exhausted",
        "{}",
        v["notes"]
    );
    let clock = v["clock_cut"].as_str().expect("clock_cut");
    assert!(
        clock.contains("time budget (0.001 s)") && clock.contains("this machine's speed decided"),
        "{clock}"
    );
    assert_eq!(
        Some(clock),
        v["verification"]["budget_cut"]
            .as_str()
            .map(|c| format!("a simulation: {c}"))
            .as_deref()
    );
}
