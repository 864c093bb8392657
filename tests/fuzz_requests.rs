//! A property-based fuzz of the request path (issue 9, part 6): arbitrary JSON
//! documents, mutations of valid requests, and mutated URDFs go through
//! `contract::parse_request`, `tune_problem`, `check_problem`, `simulate_problem`,
//! `bounds_request` and the URDF loader. Nothing may panic, and every error must be
//! well formed: a non-empty detail, and a pointer that is empty only for a
//! document-level problem (not JSON, not an object) and otherwise starts with '/'
//! and names a field of the document or a missing member of one.
//!
//! Budgets: a valid model robot computes its bounds during validation (seconds for
//! `sound`), so every request runs within a `WorkLimit` of [`BUDGET_S`], as the
//! service runs it within its work-time limit; the URDF mutations
//! run sampled and sound bounds with a few samples or boxes. The whole file runs in
//! seconds in the dev profile. The seed is fixed (runs are reproducible); set
//! `PROPTEST_CASES` to run more cases (each property scales from its default) and
//! `PROPTEST_RNG_SEED` to explore other inputs.

use gaintune::contract;
use gaintune::error::{InvalidInput, InvalidKind};
use gaintune::model::urdf::model_from_urdf;
use gaintune::work::WorkLimit;
use nalgebra::Vector3;
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, RngSeed};
use serde_json::Value;

const PELICAN: &str = include_str!("fixtures/pelican.urdf");
const ARM3: &str = include_str!("fixtures/arm3.urdf");

/// Wall-clock budget of any bounds computation or simulation a request asks for, s.
const BUDGET_S: f64 = 0.02;

/// Cases of a property, scaled by `PROPTEST_CASES` (default 256) when it is set.
fn config(default_cases: u32) -> Config {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse::<u64>().ok())
        .map_or(default_cases, |n| {
            (u64::from(default_cases) * n / 256).clamp(1, u64::from(u32::MAX)) as u32
        });
    let rng_seed = if std::env::var_os("PROPTEST_RNG_SEED").is_some() {
        Config::default().rng_seed
    } else {
        RngSeed::Fixed(0x6761_696e_7475_6e65)
    };
    Config {
        cases,
        rng_seed,
        failure_persistence: None,
        max_shrink_iters: 512,
        // A case that hangs (nalgebra's solvers can loop forever on NaN) fails
        // instead of stalling the suite.
        timeout: 10_000,
        ..Config::default()
    }
}

// ------------------------------------------------------------------ JSON values

/// Every member name of the contract's request types (src/contract.rs RawRequest and
/// what it contains, src/robot.rs RawPayload and RawBoundsOptions, preset params).
const FIELDS: &[&str] = &[
    // RawRequest
    "kind",
    "robot",
    "controller",
    "q_d",
    "q0",
    "tau",
    "u_max",
    "required_margin",
    "optimizer",
    "tuning",
    "t_final",
    "integrator",
    "friction",
    "samples",
    "controller_rate",
    "plant",
    "budget",
    "y_d", // RawRobot
    "bounds",
    "preset",
    "params",
    "urdf",
    "tip",
    "gravity",
    "payload",
    "bounds_method",
    "bounds_options", // RawBounds
    "dof",
    "lambda_max",
    "lambda_min",
    "k_c",
    "k_g",
    "k_m", // RawController
    "law",
    "kp",
    "kp_bar",
    "sigma_p",
    "s_max",
    "kd",
    "ki",
    "kd_ratio",
    "ki_ratio",
    "pole",
    "task_axes",
    // RawOptimizer
    "tolerance",
    "max_iterations",
    "cross_check", // RawTuning
    "settle_within",
    "max_overshoot",
    "torque_headroom",
    "margin",
    "integral_ratio",
    "max_simulations", // RawIntegrator
    "method",
    "dt",
    "rtol",
    "atol", // RawFriction, RawPlant, RawBudget
    "viscous",
    "coulomb",
    "payload_mass",
    "max_steps",
    "time_limit", // RawPayload
    "mass",
    "range", // preset params
    "l1",
    "l2",
    "lc1",
    "lc2",
    "m1",
    "m2",
    "I1",
    "I2",
    "g",
    "angle_zero",
    "m3",
    "l3",
    "s2",
    "s3",
    "I1z",
    "I2x",
    "I2y",
    "I2z",
    "I3x",
    "I3y",
    "I3z",
];

/// String values the contract gives meaning to.
const WORDS: &[&str] = &[
    "tune",
    "check",
    "simulate",
    "sound",
    "sampled",
    "saturated_pid",
    "pid_gravity_compensation",
    "pd_gravity_compensation",
    "decentralised_pd",
    "decentralised_pid",
    "task_space_pid",
    "x",
    "y",
    "z",
    "dopri5",
    "rk4",
    "pelican",
    "kasac_2r",
    "stanford_arm_3",
    "planar_2r",
    "arimoto_3dof",
    "horizontal",
    "down",
    "tip",
    "link2",
    "tool",
    "",
    "NaN",
    "inf",
];

fn num(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
}

fn number() -> impl Strategy<Value = Value> {
    prop_oneof![
        any::<i64>().prop_map(Value::from),
        (-100.0f64..100.0).prop_map(num),
        prop::sample::select(vec![
            0.0,
            -0.0,
            1.0,
            2.0,
            3.0,
            6.0,
            64.0,
            65.0,
            0.5,
            1e-3,
            0.01,
            0.05,
            9.81,
            500.0,
            1e6,
            1e7,
            1e8,
            1e12,
            1.000_000_1e12,
            -1e12,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            1e-320,
            5e-324,
            -1.0,
        ])
        .prop_map(num),
        any::<f64>().prop_map(num),
    ]
}

fn string() -> impl Strategy<Value = Value> {
    prop_oneof![
        4 => prop::sample::select(WORDS).prop_map(|s| Value::from(s.to_string())),
        1 => "\\PC{0,12}".prop_map(Value::from),
        1 => prop::sample::select(vec![PELICAN, ARM3]).prop_map(|s| Value::from(s.to_string())),
    ]
}

fn key() -> impl Strategy<Value = String> {
    prop_oneof![
        8 => prop::sample::select(FIELDS).prop_map(str::to_string),
        1 => "\\PC{0,6}",
        1 => Just("a/b~c".to_string()),
    ]
}

fn json_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        1 => Just(Value::Null),
        1 => any::<bool>().prop_map(Value::Bool),
        4 => number(),
        2 => string(),
    ];
    leaf.prop_recursive(5, 96, 8, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..8).prop_map(Value::Array),
            prop::collection::vec((key(), inner), 0..8)
                .prop_map(|kv| Value::Object(kv.into_iter().collect())),
        ]
    })
}

/// Mostly objects at the top, as requests are.
fn document() -> impl Strategy<Value = Value> {
    prop_oneof![
        1 => json_value(),
        6 => prop::collection::vec((key(), json_value()), 0..10)
            .prop_map(|kv| Value::Object(kv.into_iter().collect())),
    ]
}

// ------------------------------------------------------------------ templates

/// Valid requests of every kind of robot, whose mutations reach deep validation.
fn templates() -> Vec<Value> {
    let bounds =
        serde_json::json!({"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46, "k_m": 1.0});
    let sampled = serde_json::json!({"samples": 30, "time_limit": BUDGET_S});
    vec![
        serde_json::json!({
            "robot": {"preset": "pelican", "bounds_method": "sampled", "bounds_options": sampled},
            "controller": {"law": "task_space_pid", "task_axes": ["x", "y"], "kd": [2, 1], "kp": 300, "ki": [60, 0]},
            "q0": [0.3, 0.5], "y_d": [0.3, 0.2], "u_max": [150, 15], "plant": {"payload_mass": 0.2},
            "friction": {"viscous": [0.1, 0.05]}, "t_final": 0.01, "samples": 5,
            "integrator": {"method": "rk4", "dt": 0.001}, "budget": {"max_steps": 1000, "time_limit": BUDGET_S}
        }),
        serde_json::json!({
            "robot": {"preset": "pelican", "bounds_method": "sampled", "bounds_options": sampled},
            "controller": {"law": "task_space_pid", "task_axes": ["x", "y"]},
            "q0": [0.3, 0.5], "y_d": [0.3, 0.2], "u_max": [150, 15], "t_final": 0.2,
            "tuning": {"settle_within": 0.1, "max_simulations": 2, "torque_headroom": 0.9, "integral_ratio": 5}
        }),
        serde_json::json!({
            "robot": {"bounds": bounds},
            "controller": {"kp": 500, "kp_bar": 100, "sigma_p": 0.5, "s_max": 0.5},
            "q_d": [0.78, 1.05], "tau": 0.01, "u_max": [200, 100],
            "optimizer": {"tolerance": 1e-6, "max_iterations": 50, "cross_check": false}
        }),
        serde_json::json!({
            "robot": {"bounds": bounds},
            "controller": {"law": "saturated_pid", "kp": [500, 400], "kp_bar": 100,
                           "sigma_p": 0.5, "s_max": 0.5, "kd": 50, "ki": [10, 20]},
            "q_d": 0.5, "q0": [0, 0.1], "required_margin": 0.1
        }),
        serde_json::json!({
            "robot": {"preset": "pelican", "bounds_method": "sampled", "bounds_options": sampled,
                      "payload": {"mass": 0.1, "range": [0, 0.5]}},
            "controller": {"law": "pid_gravity_compensation", "kp": [80, 20], "kd": [6, 1.5], "ki": [40, 10]},
            "q_d": [0.3, 0.1], "plant": {"payload_mass": 0.2},
            "friction": {"viscous": [0.1, 0.05], "coulomb": 0.01},
            "disturbance": {"bias": [0.5, -0.2], "k1": 0.1, "k2": 0.05},
            "motors": {"resistance": [2, 2], "torque_constant": 0.05, "gear_ratio": 50, "inductance": [0, 0.001], "rotor_inertia": [1e-5, 0]},
            "t_final": 0.01, "samples": 5, "integrator": {"method": "rk4", "dt": 0.001},
            "budget": {"max_steps": 1000, "time_limit": BUDGET_S}, "controller_rate": 1000
        }),
        serde_json::json!({
            "robot": {"preset": "pelican", "bounds_method": "sampled", "bounds_options": sampled,
                      "payload": {"mass": 0.1, "range": [0, 0.5]}},
            "controller": {"law": "pid_gravity_compensation"},
            "q_d": [0.3, 0.1], "u_max": [150, 15],
            "tuning": {"settle_within": 1, "max_overshoot": 0.05, "torque_headroom": 0.9,
                       "margin": 0.1, "integral_ratio": 5, "max_simulations": 4},
            "disturbance": {"bias": 0.3}, "motors": {"resistance": 1, "torque_constant": 0.02}
        }),
        serde_json::json!({
            "robot": {"preset": "planar_2r", "bounds_method": "sampled", "bounds_options": sampled,
                      "params": {"l1": 0.5, "l2": 0.4, "lc1": 0.2, "lc2": 0.2, "m1": 2, "m2": 1,
                                 "I1": 0.05, "I2": 0.02, "g": 9.81, "angle_zero": "down"}},
            "controller": {"kp": 300}, "q_d": 0.4
        }),
        serde_json::json!({
            "robot": {"preset": "arimoto_3dof", "bounds_method": "sampled", "bounds_options": sampled,
                      "params": {"m2": 2, "m3": 1, "l2": 0.5, "l3": 0.4, "s2": 0.25, "s3": 0.2,
                                 "I1z": 0.1, "I2x": 0.05, "I2y": 0.05, "I2z": 0.01,
                                 "I3x": 0.03, "I3y": 0.03, "I3z": 0.01}},
            "controller": {"law": "pd_gravity_compensation", "kp": 200, "kd": 30},
            "motors": {"resistance": 1, "torque_constant": 0.1, "gear_ratio": [100, 100, 50], "inductance": 0.0005},
            "q_d": [0.1, 0.2, 0.3], "t_final": 0.01, "integrator": {"method": "dopri5", "rtol": 1e-6, "atol": 1e-8}
        }),
        serde_json::json!({
            "robot": {"urdf": PELICAN, "gravity": [9.81, 0, 0], "tip": "tip",
                      "bounds_method": "sampled", "bounds_options": sampled},
            "controller": {"kp": 500}, "q_d": [0.2, 0.1]
        }),
        serde_json::json!({
            "robot": {"urdf": ARM3, "tip": "tool", "bounds_method": "sound",
                      "bounds_options": {"max_boxes": 20, "time_limit": BUDGET_S, "tolerance": 0.5}},
            "controller": {"law": "saturated_pid", "kp": 800, "kd": 80, "ki": 10},
            "q_d": [0.1, 0.2, 0.05]
        }),
    ]
}

/// One edit of a JSON document at a path chosen by `steps`.
#[derive(Debug, Clone)]
enum Edit {
    Replace(Vec<Index>, Value),
    Remove(Vec<Index>),
    Insert(Vec<Index>, String, Value),
}

fn edit() -> impl Strategy<Value = Edit> {
    let path = prop::collection::vec(any::<Index>(), 0..5);
    prop_oneof![
        4 => (path.clone(), json_value()).prop_map(|(p, v)| Edit::Replace(p, v)),
        2 => path.clone().prop_map(Edit::Remove),
        2 => (path, key(), json_value()).prop_map(|(p, k, v)| Edit::Insert(p, k, v)),
    ]
}

/// The value at a path of random child choices (stopping at a leaf).
fn walk<'a>(v: &'a mut Value, steps: &[Index]) -> &'a mut Value {
    let Some((first, rest)) = steps.split_first() else {
        return v;
    };
    let len = match v {
        Value::Array(a) => a.len(),
        Value::Object(o) => o.len(),
        _ => 0,
    };
    if len == 0 {
        return v;
    }
    let i = first.index(len);
    match v {
        Value::Array(a) => walk(&mut a[i], rest),
        Value::Object(o) => match o.values_mut().nth(i) {
            Some(child) => walk(child, rest),
            None => unreachable!("index below len"),
        },
        _ => unreachable!("containers only"),
    }
}

fn apply(doc: &mut Value, e: &Edit) {
    match e {
        Edit::Replace(p, v) => *walk(doc, p) = v.clone(),
        Edit::Remove(p) => {
            let (last, parent) = match p.split_last() {
                Some((l, rest)) => (l, walk(doc, rest)),
                None => return,
            };
            match parent {
                Value::Object(o) if !o.is_empty() => {
                    let k = o.keys().nth(last.index(o.len())).cloned();
                    if let Some(k) = k {
                        o.remove(&k);
                    }
                }
                Value::Array(a) if !a.is_empty() => {
                    a.remove(last.index(a.len()));
                }
                _ => {}
            }
        }
        Edit::Insert(p, k, v) => {
            if let Value::Object(o) = walk(doc, p) {
                o.insert(k.clone(), v.clone());
            }
        }
    }
}

// ------------------------------------------------------------------ checks

/// Whether `pointer` names a member of `doc`, or a missing member of an object
/// or array in it (a required field that is absent).
fn pointer_fits(doc: &Value, pointer: &str) -> bool {
    if doc.pointer(pointer).is_some() {
        return true;
    }
    match pointer.rfind('/') {
        Some(i) => {
            // A missing member: its parent must exist, or be missing itself (a whole
            // absent object whose required members are listed).
            pointer_fits(doc, &pointer[..i])
        }
        None => false,
    }
}

fn check_error(doc: Option<&Value>, e: &InvalidInput, what: &str) -> Result<(), TestCaseError> {
    prop_assert!(!e.errors.is_empty(), "{what}: an error with no entries");
    for f in &e.errors {
        prop_assert!(
            !f.detail.trim().is_empty(),
            "{what}: empty detail at {:?}",
            f.pointer
        );
        if f.pointer.is_empty() {
            let document_level = e.kind == InvalidKind::NotJson
                || f.detail.starts_with("the request must be a JSON object")
                || f.detail.starts_with("nested deeper than");
            prop_assert!(
                document_level,
                "{what}: empty pointer for a field-level error: {}",
                f.detail
            );
        } else {
            prop_assert!(
                f.pointer.starts_with('/'),
                "{what}: pointer {:?} is not a JSON pointer ({})",
                f.pointer,
                f.detail
            );
            if let Some(doc) = doc {
                prop_assert!(
                    pointer_fits(doc, &f.pointer),
                    "{what}: pointer {:?} names nothing in the document ({})",
                    f.pointer,
                    f.detail
                );
            }
        }
    }
    Ok(())
}

/// The limit every request of the fuzz runs within (the service's is its
/// `--work-time-limit`).
fn limit() -> WorkLimit {
    WorkLimit::within(std::time::Duration::from_secs_f64(BUDGET_S))
}

/// Everything the request path does with one document's text.
fn exercise(text: &str) -> Result<(), TestCaseError> {
    let doc: Option<Value> = serde_json::from_str(text).ok();
    let parsed = match contract::parse_request(text) {
        Ok(raw) => raw,
        Err(e) => return check_error(doc.as_ref(), &e, "parse_request"),
    };
    let raw = parsed.clone();
    match contract::tune_request_within(&raw, &limit()) {
        // Only the gravity-compensated tuner runs here (Kasac's tune has its own
        // property tests); a validated problem cannot make it panic.
        Ok(request @ contract::TuneRequest::GravityCompensated(_)) => {
            let _ = gaintune::commands::tune_request_within(&request, &limit());
        }
        Ok(_) => {}
        Err(e) => check_error(doc.as_ref(), &e, "tune_request")?,
    }
    match contract::check_problem_within(&raw, &limit(), 1.0) {
        // A validated problem cannot make the core panic (ARCHITECTURE.md).
        Ok(problem) => {
            let _ = gaintune::commands::check(&problem);
        }
        Err(e) => check_error(doc.as_ref(), &e, "check_problem")?,
    }
    if let Err(e) = contract::simulate_problem_within(&parsed, &limit()) {
        check_error(doc.as_ref(), &e, "simulate_problem")?;
    }
    // The task-space PID's validator and answer (execute routes a request naming
    // task_space_pid there): a validated problem cannot make them panic.
    if contract::is_task_space(&raw) {
        use gaintune::problem::CommandKind;
        for kind in [CommandKind::Tune, CommandKind::Check, CommandKind::Simulate] {
            match contract::task_space_problem(&raw, kind, &limit()) {
                Ok(p) => {
                    let _ = gaintune::laws::task_space::answer::answer(&p, &limit());
                }
                Err(e) => check_error(doc.as_ref(), &e, "task_space_problem")?,
            }
        }
    }
    // The same document as a bounds request (its robot member only).
    if let Some(robot) = doc.as_ref().and_then(|d| d.get("robot")) {
        let body = serde_json::json!({"robot": robot}).to_string();
        match contract::parse_bounds_request(&body) {
            Ok(b) => match contract::bounds_request_from_raw(&b) {
                Ok(robot) => {
                    if let Err(e) = robot.bounds_within(&limit(), 1.0) {
                        prop_assert!(!e.is_empty(), "bounds: empty error");
                    }
                }
                Err(e) => {
                    let bdoc: Value = serde_json::from_str(&body).ok().unwrap_or_default();
                    check_error(Some(&bdoc), &e, "bounds_request")?;
                }
            },
            Err(e) => {
                let bdoc: Value = serde_json::from_str(&body).ok().unwrap_or_default();
                check_error(Some(&bdoc), &e, "parse_bounds_request")?;
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(192))]

    #[test]
    fn arbitrary_json_documents_never_panic_and_errors_name_fields(doc in document()) {
        exercise(&doc.to_string())?;
    }
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn mutated_valid_requests_never_panic_and_errors_name_fields(
        which in any::<Index>(),
        edits in prop::collection::vec(edit(), 1..4),
        cut in prop::option::weighted(0.1, any::<Index>()),
    ) {
        let all = templates();
        let mut doc = all[which.index(all.len())].clone();
        for e in &edits {
            apply(&mut doc, e);
        }
        let mut text = doc.to_string();
        if let Some(cut) = cut {
            let mut at = cut.index(text.len() + 1);
            while !text.is_char_boundary(at) {
                at -= 1;
            }
            text.truncate(at);
        }
        exercise(&text)?;
    }
}

#[test]
fn every_template_is_a_valid_request() {
    for (i, t) in templates().iter().enumerate() {
        let parsed = contract::parse_request(&t.to_string()).expect("parses");
        let raw = parsed.clone();
        use gaintune::problem::CommandKind;
        let results = if contract::is_task_space(&raw) {
            [CommandKind::Tune, CommandKind::Check, CommandKind::Simulate]
                .map(|k| contract::task_space_problem(&raw, k, &limit()).err())
        } else {
            [
                contract::tune_request_within(&raw, &limit()).err(),
                contract::check_problem_within(&raw, &limit(), 1.0).err(),
                contract::simulate_problem_within(&parsed, &limit()).err(),
            ]
        };
        assert!(
            results.iter().any(Option::is_none),
            "template {i} is valid for some command: {results:?}"
        );
    }
}

// ------------------------------------------------------------------ URDF mutations

/// Replacements for a number token of a URDF.
const BAD_TOKENS: &[&str] = &[
    "NaN", "inf", "-inf", "1e300", "-1e300", "0", "1e-320", "", "abc", "1 2", "-0", "1e400",
    "infinity",
];

#[derive(Debug, Clone)]
enum UrdfEdit {
    Number(Index, Index),
    DeleteAttribute(Index),
    DeleteElement(Index),
    DuplicateElement(Index),
    Truncate(Index),
    /// Issue #27's forms: an attribute's name given a namespace prefix (declared or
    /// not), as Drake's `drake:acceleration`.
    PrefixAttribute(usize, bool),
    /// An element's name given a prefix (`<drake:joint>`), its closing tag too.
    PrefixElement(usize),
    /// A joint's `<axis xyz>` set to zero (a fixed joint's means nothing).
    ZeroAxis(usize),
    /// A `<limit>`'s lower or upper (or both) removed, as ODRI's double pendulum.
    DropLimitEnd(usize, usize),
    /// `<dynamics damping friction>` or a `<transmission>` with a reduction added.
    AddJointFacts(usize, usize),
}

fn urdf_edit() -> impl Strategy<Value = UrdfEdit> {
    prop_oneof![
        8 => (any::<Index>(), any::<Index>()).prop_map(|(a, b)| UrdfEdit::Number(a, b)),
        2 => any::<Index>().prop_map(UrdfEdit::DeleteAttribute),
        2 => any::<Index>().prop_map(UrdfEdit::DeleteElement),
        2 => any::<Index>().prop_map(UrdfEdit::DuplicateElement),
        1 => any::<Index>().prop_map(UrdfEdit::Truncate),
        2 => (any::<usize>(), any::<bool>()).prop_map(|(a, d)| UrdfEdit::PrefixAttribute(a, d)),
        2 => any::<usize>().prop_map(UrdfEdit::PrefixElement),
        2 => any::<usize>().prop_map(UrdfEdit::ZeroAxis),
        2 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| UrdfEdit::DropLimitEnd(a, b)),
        2 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| UrdfEdit::AddJointFacts(a, b)),
    ]
}

/// What [`UrdfEdit::AddJointFacts`] inserts after a joint's opening tag, or before
/// the closing `</robot>` (a transmission of the first joint).
const JOINT_FACTS: &[&str] = &[
    r#"<dynamics damping="0.5" friction="0.2"/>"#,
    r#"<dynamics damping="NaN"/>"#,
    r#"<dynamics friction="-1"/>"#,
    r#"<dynamics damping="1e300" friction="inf"/>"#,
    "<!-- a comment --><![CDATA[ text ]]>",
];
const TRANSMISSIONS: &[&str] = &[
    r#"<transmission name="t"><type>transmission_interface/SimpleTransmission</type><joint name="JOINT"><hardwareInterface>EffortJointInterface</hardwareInterface></joint><actuator name="m"><mechanicalReduction>100</mechanicalReduction></actuator></transmission>"#,
    r#"<transmission name="t"><joint name="JOINT"/><mechanicalReduction>reduction</mechanicalReduction></transmission>"#,
    r#"<transmission name="t"><joint name="ghost"/><mechanicalReduction>1e300</mechanicalReduction></transmission>"#,
    r#"<transmission name="t"><joint name="JOINT"/><joint name="JOINT"/><mechanicalReduction>-5</mechanicalReduction></transmission>"#,
];

/// Byte spans of number tokens inside attribute values.
fn number_tokens(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut in_value = false;
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c == b'"' {
            in_value = !in_value;
            i += 1;
            continue;
        }
        let starts =
            c.is_ascii_digit() || (c == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        if in_value && starts && (i == 0 || matches!(b[i - 1], b'"' | b' ')) {
            let start = i;
            i += 1;
            while i < b.len()
                && (b[i].is_ascii_digit() || matches!(b[i], b'.' | b'e' | b'E' | b'+' | b'-'))
            {
                i += 1;
            }
            spans.push((start, i));
            continue;
        }
        i += 1;
    }
    spans
}

/// Byte spans of ` name="value"` attributes.
fn attributes(text: &str) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut from = 0;
    while let Some(eq) = text[from..].find("=\"").map(|i| from + i) {
        let name_start = text[..eq].rfind(' ').unwrap_or(eq);
        let Some(close) = text[eq + 2..].find('"').map(|i| eq + 2 + i) else {
            break;
        };
        spans.push((name_start, close + 1));
        from = close + 1;
    }
    spans
}

/// Byte spans of elements: `<tag .../>` or `<tag ...>...</tag>` (first closing tag).
fn elements(text: &str) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    for (start, _) in text.match_indices('<') {
        let rest = &text[start + 1..];
        if rest.starts_with(['/', '!', '?']) {
            continue;
        }
        let name_len = rest
            .find(|c: char| c.is_whitespace() || c == '>' || c == '/')
            .unwrap_or(rest.len());
        let name = &rest[..name_len];
        let Some(gt) = rest.find('>') else { continue };
        if rest[..gt].ends_with('/') {
            spans.push((start, start + 1 + gt + 1));
        } else if let Some(close) = rest.find(&format!("</{name}>")) {
            spans.push((start, start + 1 + close + name.len() + 3));
        }
    }
    spans
}

fn apply_urdf(text: &mut String, e: &UrdfEdit) {
    let pick = |spans: Vec<(usize, usize)>, i: &Index| -> Option<(usize, usize)> {
        (!spans.is_empty()).then(|| spans[i.index(spans.len())])
    };
    // The new edits (issue #27) carry a plain seed, so a test can aim them.
    let nth = |spans: Vec<(usize, usize)>, i: &usize| -> Option<(usize, usize)> {
        (!spans.is_empty()).then(|| spans[i % spans.len()])
    };
    match e {
        UrdfEdit::Number(which, token) => {
            if let Some((a, b)) = pick(number_tokens(text), which) {
                text.replace_range(a..b, BAD_TOKENS[token.index(BAD_TOKENS.len())]);
            }
        }
        UrdfEdit::DeleteAttribute(which) => {
            if let Some((a, b)) = pick(attributes(text), which) {
                text.replace_range(a..b, "");
            }
        }
        UrdfEdit::DeleteElement(which) => {
            if let Some((a, b)) = pick(elements(text), which) {
                text.replace_range(a..b, "");
            }
        }
        UrdfEdit::DuplicateElement(which) => {
            if let Some((a, b)) = pick(elements(text), which) {
                let copy = text[a..b].to_string();
                text.insert_str(b, &copy);
            }
        }
        UrdfEdit::Truncate(at) => {
            let mut at = at.index(text.len() + 1);
            while !text.is_char_boundary(at) {
                at -= 1;
            }
            text.truncate(at);
        }
        UrdfEdit::PrefixAttribute(which, declared) => {
            if let Some((a, _)) = nth(attributes(text), which) {
                // `a` is the space before the name.
                text.insert_str(a + 1, "drake:");
                if *declared && let Some(at) = text.find("<robot ") {
                    text.insert_str(at + 7, r#"xmlns:drake="http://drake.mit.edu" "#);
                }
            }
        }
        UrdfEdit::PrefixElement(which) => {
            if let Some((a, b)) = nth(elements(text), which) {
                let element = text[a..b].to_string();
                let name_len = element[1..]
                    .find(|c: char| c.is_whitespace() || c == '>' || c == '/')
                    .unwrap_or(element.len() - 1);
                let name = element[1..1 + name_len].to_string();
                let renamed = element
                    .replacen(&format!("<{name}"), &format!("<x:{name}"), 1)
                    .replace(&format!("</{name}>"), &format!("</x:{name}>"));
                text.replace_range(a..b, &renamed);
            }
        }
        UrdfEdit::ZeroAxis(which) => {
            let axes: Vec<(usize, usize)> = text
                .match_indices("<axis xyz=\"")
                .filter_map(|(i, m)| {
                    let from = i + m.len();
                    text[from..].find('"').map(|e| (from, from + e))
                })
                .collect();
            if let Some((a, b)) = nth(axes, which) {
                text.replace_range(a..b, "0 0 0");
            }
        }
        UrdfEdit::DropLimitEnd(which, end) => {
            let limits: Vec<(usize, usize)> = text
                .match_indices("<limit ")
                .filter_map(|(i, _)| text[i..].find("/>").map(|e| (i, i + e + 2)))
                .collect();
            if let Some((a, b)) = nth(limits, which) {
                let mut limit = text[a..b].to_string();
                let drop: &[&str] = match end % 3 {
                    0 => &["lower"],
                    1 => &["upper"],
                    _ => &["lower", "upper"],
                };
                for key in drop {
                    if let Some(k) = limit.find(&format!(" {key}=\""))
                        && let Some(e) = limit[k + key.len() + 3..].find('"')
                    {
                        limit.replace_range(k..k + key.len() + 4 + e, "");
                    }
                }
                text.replace_range(a..b, &limit);
            }
        }
        UrdfEdit::AddJointFacts(which, what) => {
            let joints: Vec<usize> = text
                .match_indices("<joint ")
                .filter_map(|(i, _)| text[i..].find('>').map(|e| i + e + 1))
                .collect();
            let Some((at, _)) = nth(joints.iter().map(|&i| (i, i)).collect(), which) else {
                return;
            };
            let k = what % (JOINT_FACTS.len() + TRANSMISSIONS.len());
            if k < JOINT_FACTS.len() {
                text.insert_str(at, JOINT_FACTS[k]);
            } else if let (Some(end), Some(name)) = (
                text.rfind("</robot>"),
                text[..at].rfind("name=\"").and_then(|n| {
                    text[n + 6..]
                        .find('"')
                        .map(|e| text[n + 6..n + 6 + e].to_string())
                }),
            ) {
                text.insert_str(
                    end,
                    &TRANSMISSIONS[k - JOINT_FACTS.len()].replace("JOINT", &name),
                );
            }
        }
    }
}

/// A loaded model is finite throughout.
fn model_is_finite(m: &gaintune::model::Model) -> bool {
    m.gravity.iter().all(|x| x.is_finite())
        && m.tip_point.iter().all(|x| x.is_finite())
        && m.joints.iter().all(|j| {
            j.origin.rotation.iter().all(|x| x.is_finite())
                && j.origin.translation.iter().all(|x| x.is_finite())
                && j.axis.iter().all(|x| x.is_finite())
                && j.body.mass.is_finite()
                && j.body.mass >= 0.0
                && j.body.com.iter().all(|x| x.is_finite())
                && j.body.inertia.iter().all(|x| x.is_finite())
                && j.limits
                    .is_none_or(|[lo, hi]| lo.is_finite() && hi.is_finite() && lo < hi)
        })
}

fn exercise_urdf(text: &str, gravity: Vector3<f64>) -> Result<(), TestCaseError> {
    match gaintune::model::urdf::read_urdf(text, None, gravity) {
        Ok(u) => {
            prop_assert!(
                model_is_finite(&u.model),
                "a loaded model has a non-finite number"
            );
            // What the file says is read finite and of its sign, or not at all.
            prop_assert!(
                u.joints.iter().all(|j| j.damping.is_finite()
                    && j.damping >= 0.0
                    && j.friction.is_finite()
                    && j.friction >= 0.0
                    && j.reduction.is_none_or(|r| r.is_finite() && r > 0.0)
                    && j.effort.is_none_or(|e| e.is_finite() && e > 0.0)),
                "a joint fact out of range: {:?}",
                u.joints
            );
            prop_assert_eq!(u.joints.len(), u.model.dof());
        }
        Err(e) => prop_assert!(!e.to_string().trim().is_empty(), "empty URDF error"),
    }
    for options in [
        serde_json::json!({"bounds_method": "sampled", "bounds_options": {"samples": 20, "time_limit": BUDGET_S}}),
        serde_json::json!({"bounds_method": "sound", "bounds_options": {"max_boxes": 20, "time_limit": BUDGET_S}}),
    ] {
        let mut robot = options;
        robot["urdf"] = Value::from(text);
        robot["gravity"] = serde_json::json!([gravity.x, gravity.y, gravity.z]);
        let body = serde_json::json!({"robot": robot});
        match contract::bounds_request(&body.to_string()) {
            Ok(robot) => {
                if let Err(e) = robot.bounds_within(&limit(), 1.0) {
                    prop_assert!(!e.trim().is_empty(), "empty bounds error");
                }
            }
            Err(e) => {
                check_error(Some(&body), &e, "bounds_request")?;
                for f in &e.errors {
                    prop_assert!(
                        f.pointer.starts_with("/robot"),
                        "a URDF error outside /robot: {:?}",
                        f.pointer
                    );
                }
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(384))]

    #[test]
    fn mutated_urdfs_never_panic_and_errors_are_named(
        arm3 in any::<bool>(),
        edits in prop::collection::vec(urdf_edit(), 1..3),
    ) {
        let (base, gravity) = if arm3 {
            (ARM3, Vector3::new(0.0, 0.0, -9.81))
        } else {
            (PELICAN, Vector3::new(9.81, 0.0, 0.0))
        };
        let mut text = base.to_string();
        for e in &edits {
            apply_urdf(&mut text, e);
        }
        exercise_urdf(&text, gravity)?;
    }
}

#[test]
fn the_urdf_mutators_find_what_they_mutate() {
    for base in [PELICAN, ARM3] {
        assert!(number_tokens(base).len() > 20);
        assert!(attributes(base).len() > 20);
        assert!(elements(base).len() > 10);
        // Unmutated, both fixtures load and bound.
        exercise_urdf(base, Vector3::new(0.0, 0.0, -9.81)).expect("fixture");
    }
    let tokens = number_tokens(r#"<a xyz="0 -1.5 2e-3" name="l2"/>"#);
    assert_eq!(tokens.len(), 3, "{tokens:?}");
    // Issue #27's mutators change what they aim at.
    for e in [
        UrdfEdit::PrefixAttribute(0, false),
        UrdfEdit::PrefixElement(0),
        UrdfEdit::ZeroAxis(0),
        UrdfEdit::DropLimitEnd(0, 2),
        UrdfEdit::AddJointFacts(0, 0),
        UrdfEdit::AddJointFacts(0, JOINT_FACTS.len()),
    ] {
        let mut text = ARM3.to_string();
        apply_urdf(&mut text, &e);
        assert_ne!(text, ARM3, "{e:?}");
        exercise_urdf(&text, Vector3::new(0.0, 0.0, -9.81)).expect("no panic");
    }
    // A declared and an undeclared prefix both load, as urdfdom reads them.
    let mut text = ARM3.to_string();
    apply_urdf(&mut text, &UrdfEdit::PrefixAttribute(0, false));
    assert!(text.contains("drake:"));
    assert!(model_from_urdf(&text, Some("tool"), Vector3::new(0.0, 0.0, -9.81)).is_ok());
}
