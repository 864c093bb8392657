//! Issue #27: a robot's URDF works as its vendor ships it, through the contract
//! (the API, the CLI and batch all take this path): it loads, on the chain a user
//! means, every answer names that chain, and what the file says of its joints
//! (`<dynamics damping friction>`, transmissions) reaches the simulated plant and the
//! certificate. The files are the conformance corpus's (tests/fixtures/urdf_corpus).

mod common;

use gaintune::{commands, contract};
use serde_json::json;

fn corpus(path: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/tests/fixtures/urdf_corpus/{path}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("a corpus file")
}

const KINOVA: &str = "example-robot-data/kinova_description/kinova.urdf";
const PANDA: &str = "example-robot-data/panda_description/panda.urdf";
const Z1: &str = "example-robot-data/z1_description/z1.urdf";
const UR5E_DRAKE: &str = "airo-models/ur5e/ur5e.urdf";
const PENDULUM: &str = "example-robot-data/double_pendulum_description/double_pendulum.urdf";

/// A small sound search: enough to prove M ≻ 0 (the kinetic-energy bound) quickly.
fn quick(urdf: &str) -> serde_json::Value {
    json!({"urdf": urdf, "bounds_options": {"max_boxes": 30, "time_limit": 3}})
}

fn check(request: serde_json::Value) -> gaintune::outcome::CheckResponse {
    let raw = contract::parse_request(&request.to_string()).expect("parses");
    let p = contract::check_problem(&raw).unwrap_or_else(|e| panic!("{e}"));
    commands::check_response(&p)
}

fn invalid(request: serde_json::Value) -> gaintune::InvalidInput {
    let raw = contract::parse_request(&request.to_string()).expect("parses");
    contract::check_problem(&raw).expect_err("invalid")
}

/// Regression (issue #27): Kinova's Jaco2 (`kinova.urdf`, zero axes on its fixed
/// joints) was refused everywhere: "axis xyz must be a direction ... got [0.0, 0.0,
/// 0.0]" for a fixed joint, whose axis means nothing.
#[test]
fn kinovas_jaco2_as_shipped_loads() {
    let robot = contract::bounds_request(
        &json!({"robot": {"urdf": corpus(KINOVA), "bounds_method": "sampled",
                          "bounds_options": {"samples": 20}}})
        .to_string(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(robot.bare.dof(), 6);
    assert_eq!(robot.bare.tip_name.as_deref(), Some("j2s6s200_link_6"));
}

/// Regression (issue #27): without a tip the Panda took `panda_leftfinger`, a
/// prismatic finger that can never be certified. Its chain is its 7 arm joints, and
/// the answer says how the tip was chosen and which others there are.
#[test]
fn the_pandas_default_chain_is_its_arm_not_a_finger() {
    let r = check(json!({
        "robot": quick(&corpus(PANDA)),
        "controller": {"law": "pd_gravity_compensation", "kp": 50, "kd": 10},
        "q_d": [0.1, -0.5, 0.0, -2.0, 0.0, 1.6, 0.7], "q0": [0.0, -0.6, 0.0, -2.1, 0.0, 1.5, 0.7]
    }));
    let d = r.bounds.detail.as_ref().expect("a model's detail");
    assert_eq!(d.joints.len(), 7);
    assert!(
        d.joints.iter().all(|j| !j.contains("finger")),
        "{:?}",
        d.joints
    );
    assert_eq!(d.tip_chosen_by, Some("chain rule"));
    assert!(
        d.other_tips.iter().any(|t| t.link == "panda_leftfinger"),
        "{:?}",
        d.other_tips
    );
    assert!(r.certified, "{:?}", r.reasons);
}

/// Regression (issue #27): an error about the number of entries said only "the
/// robot has dof 7"; it says which chain was taken and the other tips.
#[test]
fn a_count_error_names_the_chain_and_the_other_tips() {
    let e = invalid(json!({
        "robot": quick(&corpus(PANDA)),
        "controller": {"law": "pd_gravity_compensation", "kp": 50, "kd": 10},
        "q_d": [0, 0, 0, 0, 0, 0, 0, 0]
    }));
    let detail = &e
        .errors
        .iter()
        .find(|x| x.pointer == "/q_d")
        .expect("/q_d")
        .detail;
    assert!(detail.contains("has 8 entries"), "{detail}");
    assert!(detail.contains("chain ends at panda_link7"), "{detail}");
    assert!(detail.contains("panda_leftfinger"), "{detail}");
    assert!(detail.contains("robot.tip"), "{detail}");
}

/// Regression (issue #27): URDFs with attributes of an undeclared namespace
/// (`drake:acceleration="2.5"` in airo-models' UR e-series) were refused ("Unbound
/// namespace prefix"); urdfdom ignores them, and so does gaintune, saying so.
#[test]
fn attributes_of_another_namespace_are_ignored_as_urdfdom_ignores_them() {
    let r = check(json!({
        "robot": quick(&corpus(UR5E_DRAKE)),
        "controller": {"law": "pd_gravity_compensation", "kp": 80, "kd": 15},
        "q_d": [0.1, -1.4, 1.4, -1.5, -1.5, 0.1], "q0": [0, -1.5, 1.5, -1.5, -1.5, 0]
    }));
    let d = r.bounds.detail.as_ref().expect("detail");
    assert_eq!(d.joints.len(), 6);
    assert!(
        d.notes
            .iter()
            .any(|n| n.contains("other namespaces (drake)")),
        "{:?}",
        d.notes
    );
}

/// Regression (issue #27): ODRI's double pendulum writes `<limit lower="0"
/// upper="0">` on joints meant to turn (urdfdom's reading of a missing lower/upper
/// too); it was refused. They are read as unlimited, with a note, and a target
/// away from 0 is valid.
#[test]
fn a_revolute_joint_with_an_empty_range_is_read_as_unlimited() {
    let r = check(json!({
        "robot": quick(&corpus(PENDULUM)),
        "controller": {"law": "pd_gravity_compensation", "kp": 20, "kd": 2},
        "q_d": [0.5, -0.3]
    }));
    let d = r.bounds.detail.as_ref().expect("detail");
    assert!(
        d.notes
            .iter()
            .any(|n| n.contains("joint1") && n.contains("read as unlimited")),
        "{:?}",
        d.notes
    );
}

/// Issue #27, "what the file says": the Z1 declares damping 1–2 and Coulomb friction
/// 1–2 N m on every joint. They are in the simulated plant and in the certificate:
/// the PID is not certified under Coulomb friction (its theorem does not cover it),
/// the PD is, to within |eᵢ| ≤ F_c,ᵢ/bᵢ of the target, and a request's `friction`
/// overrides the file's.
#[test]
fn the_z1s_friction_reaches_the_certificate_and_a_request_overrides_it() {
    let z1 = corpus(Z1);
    let q_d = json!([0.2, 1.0, -1.0, 0.1, 0.1, 0.1]);
    let q0 = json!([0.1, 0.9, -0.9, 0.0, 0.0, 0.0]);
    let pid = json!({"law": "pid_gravity_compensation", "kp": 100, "kd": 10, "ki": 5});
    let pd = json!({"law": "pd_gravity_compensation", "kp": 100, "kd": 10});
    let r = check(json!({"robot": quick(&z1), "controller": pid, "q_d": q_d, "q0": q0}));
    assert!(
        r.reasons.iter().any(|x| x == "arimoto.coulomb_friction"),
        "{:?}",
        r.reasons
    );
    assert!(
        r.stability
            .notes
            .iter()
            .any(|n| n.contains("plant friction") && n.contains("URDF's <dynamics>")),
        "{:?}",
        r.stability.notes
    );
    let r = check(json!({"robot": quick(&z1), "controller": pd, "q_d": q_d, "q0": q0}));
    assert!(r.certified, "{:?}", r.reasons);
    // F_c/b = 2/100 on joint 2.
    assert!(
        r.stability
            .domain
            .contains("within |q_i − q_d,i| ≤ F_c,i/b_i = [0.01, 0.02"),
        "{}",
        r.stability.domain
    );
    // The request's friction overrides the file's: no Coulomb, no blocker.
    let r = check(
        json!({"robot": quick(&z1), "controller": pid, "q_d": q_d, "q0": q0,
                         "friction": {"coulomb": 0}}),
    );
    assert!(
        !r.reasons.iter().any(|x| x == "arimoto.coulomb_friction"),
        "{:?}",
        r.reasons
    );
}

/// The file's friction is what `simulate` runs: the same request with the file's
/// friction overridden by none ends elsewhere.
#[test]
fn simulate_runs_the_plant_with_the_files_friction() {
    let z1 = corpus(Z1);
    let run = |extra: serde_json::Value| {
        let mut request = json!({
            "robot": {"urdf": z1, "bounds_method": "sampled", "bounds_options": {"samples": 20}},
            "controller": {"law": "pd_gravity_compensation", "kp": 40, "kd": 4},
            "q_d": [0.3, 1.2, -1.0, 0.2, 0.1, 0.1], "q0": [0.0, 0.9, -0.9, 0.0, 0.0, 0.0],
            "t_final": 1
        });
        if let (Some(r), Some(e)) = (request.as_object_mut(), extra.as_object()) {
            r.extend(e.clone());
        }
        let raw = contract::parse_request(&request.to_string()).expect("parses");
        let p = contract::simulate_problem(&raw).expect("valid");
        assert_eq!(p.settings.viscous.len(), 6);
        (
            commands::simulate(&p).expect("runs"),
            p.settings.coulomb.clone(),
        )
    };
    let (with_file, coulomb) = run(json!({}));
    assert_eq!(coulomb, [1.0, 2.0, 1.0, 1.0, 1.0, 1.0]);
    let (without, none) = run(json!({"friction": {"viscous": 0, "coulomb": 0}}));
    assert_eq!(none, [0.0; 6]);
    let e = |r: &gaintune::sim::SimulationReport| r.metrics.final_error.clone();
    assert_ne!(e(&with_file), e(&without));
}

/// Viscous friction is the loop's damping: Kasac's conditions with the plant's F_v
/// are exactly those of K_D + F_v without it.
#[test]
fn viscous_friction_is_the_loops_damping_in_kasacs_certificate() {
    let base = |kd: f64, friction: Option<f64>| {
        let mut r = json!({
            "robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}},
            "controller": {"kp": 500, "kd": kd, "ki": 900},
            "q_d": common::KASAC_Q_D
        });
        if let Some(f) = friction {
            r["friction"] = json!({"viscous": f});
        }
        check(r)
    };
    let with = base(30.0, Some(7.4));
    let folded = base(37.4, None);
    let eq34 = |r: &gaintune::outcome::CheckResponse| {
        r.stability
            .conditions
            .iter()
            .find(|c| c.id == "kasac.eq34")
            .map(|c| (c.lhs, c.rhs))
            .expect("eq34")
    };
    assert_eq!(eq34(&with), eq34(&folded));
    assert!(with.certified && folded.certified);
}

/// Issue #27: a URDF's transmission reductions are the motors' gear ratio unless
/// the request gives one (the Jaco2's are 160), and the report says where it came
/// from.
#[test]
fn transmission_reductions_are_the_motors_default_gear_ratio() {
    let r = check(json!({
        "robot": quick(&corpus(KINOVA)),
        "controller": {"law": "pd_gravity_compensation", "kp": 50, "kd": 10},
        "q_d": [0.1, 2.0, 2.0, 0.1, 2.0, 0.1], "q0": [0.0, 2.1, 2.1, 0.0, 2.1, 0.0],
        "motors": {"resistance": 1, "torque_constant": 0.05}
    }));
    let m = r.motors.as_ref().expect("motors reported");
    assert_eq!(m.gear_ratio, [160.0; 6]);
    assert_eq!(m.gear_ratio_source, "urdf");
}

/// Issue #27: a model tune with no law gets Kasac's saturated PID, and when that
/// fails on torque the answer says the gravity-compensated PID exists.
#[test]
fn the_default_law_hints_at_gravity_compensation_when_it_fails_on_torque() {
    let request = json!({
        "robot": quick(&corpus(Z1)),
        "controller": {},
        "q_d": [0.2, 1.0, -1.0, 0.1, 0.1, 0.1], "q0": [0.1, 0.9, -0.9, 0.0, 0.0, 0.0],
        "u_max": [30, 60, 30, 30, 30, 30]
    });
    let gaintune::contract::TuneOutcome::Kasac(r) = common::tune_outcome(&request.to_string())
    else {
        panic!("Kasac's tune")
    };
    assert!(!r.certified);
    assert!(
        r.notes
            .iter()
            .any(|n| n.starts_with("hint:") && n.contains("pid_gravity_compensation")),
        "{:?}",
        r.notes
    );
}

/// Under Coulomb friction the PD comes to rest anywhere within |eᵢ| ≤ F_c,ᵢ/bᵢ, where
/// it commands ĝ(q) − Be: with a torque limit, that rest torque is checked over the
/// whole rest box (interval gravity + F_c), not only at q_d.
#[test]
fn the_pds_rest_torque_under_coulomb_friction_is_checked_over_its_rest_box() {
    let request = |u_max: serde_json::Value| {
        json!({
            "robot": quick(&corpus(Z1)),
            "controller": {"law": "pd_gravity_compensation", "kp": 100, "kd": 10},
            "q_d": [0.2, 1.0, -1.0, 0.1, 0.1, 0.1], "q0": [0.1, 0.9, -0.9, 0.0, 0.0, 0.0],
            "u_max": u_max
        })
    };
    let r = check(request(json!([30, 60, 30, 30, 30, 30])));
    let c = r
        .stability
        .conditions
        .iter()
        .find(|c| c.id == "arimoto.pd_rest_torque_within_limit")
        .expect("the rest torque condition");
    assert!(c.holds, "{c:?}");
    let holding = r
        .stability
        .conditions
        .iter()
        .find(|c| c.id == "torque.holding_at_target")
        .expect("statics");
    // The rest box asks more than the target alone: gravity there plus F_c.
    assert!(c.rhs > holding.rhs, "{} vs {}", c.rhs, holding.rhs);
}

/// Review of issue #27: a tune on a URDF without u_max was refused with no word of
/// the file's effort limits; the message now names them.
#[test]
fn a_tune_without_u_max_names_the_urdfs_effort_limits() {
    let request = json!({"robot": quick(&corpus(PANDA)),
        "controller": {"law": "pid_gravity_compensation"},
        "q_d": [0.2, -0.6, 0.2, -2.1, 0.2, 1.8, 0.9]});
    let Err(err) = gaintune::execute::parse_value(gaintune::execute::Kind::Tune, &request)
        .and_then(|p| gaintune::execute::run(&p, &gaintune::work::WorkLimit::none()))
    else {
        panic!("u_max is required");
    };
    let u = err
        .errors
        .iter()
        .find(|f| f.pointer == "/u_max")
        .expect("a /u_max error");
    assert!(
        u.detail
            .contains("effort limits are [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]"),
        "{}",
        u.detail
    );
}

/// Review of issue #27 (F6): a check on a URDF without u_max certified gains that
/// command ~800 N m on 150 N m drives, with no word of the file's effort limits. The
/// answer names them and says what is not checked.
#[test]
fn a_check_without_u_max_says_the_urdfs_effort_limits_are_not_checked() {
    let r = check(json!({"robot": quick(&corpus(PANDA)),
        "controller": {"law": "pd_gravity_compensation", "kp": 2000, "kd": 300},
        "q0": [0, -0.785, 0, -2.356, 0, 1.571, 0.785],
        "q_d": [0.2, -0.6, 0.2, -2.1, 0.2, 1.8, 0.9]}));
    let notes = r.stability.notes.join(" ");
    assert!(
        notes.contains("effort limits are [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0] N m")
            && notes.contains("give u_max"),
        "{notes}"
    );
}
