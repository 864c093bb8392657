//! Issue #28, item 1 (first part): `bounds_options.domain: "motion"` for a `check`
//! of the PID with gravity compensation: bounds proved on the box the sublevel set
//! needs (laws::arimoto::region), not on a full turn. The falsification runs are in
//! tests/falsification.rs.

mod common;

use common::{answer, refused};
use gaintune::execute::Kind;
use serde_json::{Value, json};

fn pelican_pid(domain: &str, q0: [f64; 2]) -> Value {
    json!({"robot": {"preset": "pelican", "bounds_options": {"domain": domain}},
           "controller": {"law": "pid_gravity_compensation", "kp": [60, 20], "kd": [6, 3], "ki": [4, 1]},
           "q0": q0, "q_d": [0.4, 0.3]})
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
    tune["controller"] = json!({"law": "pid_gravity_compensation"});
    tune["u_max"] = json!([150, 15]);
    has(refused(Kind::Tune, &tune), "check only");
    let kasac = json!({"robot": {"preset": "pelican", "bounds_options": {"domain": "motion"}},
                       "controller": {"kp": 60, "kd": 6, "ki": 4}, "q_d": [0.4, 0.3]});
    has(
        refused(Kind::Check, &kasac),
        "pid_gravity_compensation only",
    );
    let mut friction = pelican_pid("motion", [0.2, 0.1]);
    friction["friction"] = json!({"viscous": [0.5, 0.5]});
    has(refused(Kind::Check, &friction), "without friction");
    let bounds = json!({"robot": {"preset": "pelican", "bounds_options": {"domain": "motion"}}});
    has(refused(Kind::Bounds, &bounds), "full_turn");
    // Review of issue #28 (F4): a prismatic joint's box was stated in rad and
    // reached outside the joint's range.
    let prismatic = json!({"robot": {"preset": "stanford_arm_3", "bounds_options": {"domain": "motion"}},
        "controller": {"law": "pid_gravity_compensation", "kp": [200, 200, 400], "kd": [40, 40, 60], "ki": [20, 20, 40]},
        "q0": [0, 0, 0.5], "q_d": [0.5, 0.3, 0.9]});
    has(refused(Kind::Check, &prismatic), "revolute joints");
}
