//! One regression per finding of the cold review of issue #27's friction and URDF
//! paths (each failed before its fix): the tuner's certificate is the one `check`
//! gives for the same gains, Kasac's loop counts the plant's viscous friction in its
//! index bound and its Lyapunov function, and transmissions are read as urdfdom
//! states them.

mod common;

use common::{answer, refused};
use gaintune::execute::Kind;
use serde_json::{Value, json};

fn kasac_2r(friction: Value) -> Value {
    json!({"robot": {"preset": "kasac_2r"},
           "controller": {"law": "saturated_pid", "kp": 500, "s_max": 0.5},
           "q_d": [std::f64::consts::FRAC_PI_4, std::f64::consts::FRAC_PI_3], "tau": 0.01,
           "friction": friction})
}

/// Review F1: the Kasac tuner built its certificate without the Coulomb block, so a
/// tune under Coulomb friction came back certified while `check` of the same gains
/// refused it (`kasac.coulomb_friction`).
#[test]
fn a_kasac_tune_under_coulomb_friction_is_not_certified() {
    let v = answer(Kind::Tune, &kasac_2r(json!({"coulomb": [5, 5]})));
    assert_eq!(v["certified"], false, "{v}");
    let reasons: Vec<&str> = v["reasons"]
        .as_array()
        .expect("reasons")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert!(reasons.contains(&"kasac.coulomb_friction"), "{reasons:?}");
}

/// Review F2: the tuner minimised and bounded the controller's K_D alone, but the
/// plant's loop has K_D + F_v, and the proved index bound is not monotone in the
/// damping: with F_v = 60 the run's index 0.119 exceeded the "proved" 0.0935. The
/// optimum is now the loop's, the controller's K_D that less F_v, and the bound the
/// loop's: it holds on the verification run for every F_v.
#[test]
fn a_kasac_tunes_proved_index_bound_holds_on_a_plant_with_viscous_friction() {
    for fv in [20.0, 60.0, 150.0] {
        let v = answer(Kind::Tune, &kasac_2r(json!({"viscous": [fv, fv]})));
        assert_eq!(v["certified"], true, "F_v {fv}: {}", v["reasons"]);
        let bound = v["performance_bound"].as_f64().expect("a proved bound");
        let index = v["verification"]["metrics"]["index"]
            .as_f64()
            .expect("index");
        assert!(index <= bound, "F_v {fv}: I = {index} > bound {bound}");
        assert_eq!(v["verification"]["bound_holds"], true, "F_v {fv}");
        // The controller's K_D and the plant's F_v make the loop the tuner chose.
        for kd in v["gains"]["kd"].as_array().expect("kd") {
            assert!(kd.as_f64().expect("number") >= 0.0);
        }
    }
}

/// Review F3: `simulate` evaluated Kasac's V₁ with the controller's K_D while α
/// came from the certificate on K_D + F_v, and reported a certified loop's V as
/// rising (largest increase 10.4). V₁ is the loop's.
#[test]
fn kasacs_lyapunov_in_simulate_counts_the_plants_viscous_friction() {
    let request = json!({"robot": {"preset": "kasac_2r"},
        "controller": {"law": "saturated_pid", "kp": 500, "s_max": 0.5, "kd": 0.5, "ki": 900},
        "q_d": [std::f64::consts::FRAC_PI_4, std::f64::consts::FRAC_PI_3], "tau": 0.01,
        "friction": {"viscous": [200, 200]}});
    let check = answer(Kind::Check, &request);
    assert_eq!(check["certified"], true, "{}", check["reasons"]);
    let mut run = request.clone();
    run["t_final"] = json!(10);
    let sim = answer(Kind::Simulate, &run);
    assert_eq!(sim["lyapunov_nonincreasing"], true, "{}", sim["lyapunov"]);
}

/// Review F4: the PD tuner certified its candidates without the model, so under
/// Coulomb friction with a torque limit it skipped the rest-torque condition
/// (`arimoto.pd_rest_torque_within_limit`) that `check` evaluates, and certified
/// gains `check` refused at 1.019 of u_max. The tuner's verdict on its gains is now
/// `check`'s.
#[test]
fn a_pd_tune_under_coulomb_friction_checks_the_rest_torque_as_check_does() {
    let request = json!({"robot": {"preset": "pelican"},
        "controller": {"law": "pd_gravity_compensation"},
        "q0": [0.899, 0.0], "q_d": [0.9, 0.0], "u_max": [20, 2],
        "friction": {"coulomb": [11, 0]},
        "tuning": {"settle_within": 20, "max_simulations": 3}});
    let tune = answer(Kind::Tune, &request);
    // The condition is the tuner's now: in the chosen gains' certificate, or among
    // the reasons no candidate was admissible.
    let reasons = tune["reasons"].to_string();
    assert!(
        reasons.contains("arimoto.pd_rest_torque_within_limit")
            || tune["stability"]["conditions"]
                .to_string()
                .contains("arimoto.pd_rest_torque_within_limit"),
        "{tune}"
    );
    let ids: Vec<&str> = tune["stability"]["conditions"]
        .as_array()
        .map(|c| c.iter().filter_map(|c| c["id"].as_str()).collect())
        .unwrap_or_default();
    if !tune["gains"].is_null() {
        assert!(
            ids.contains(&"arimoto.pd_rest_torque_within_limit"),
            "{ids:?}"
        );
        let mut check = request.clone();
        check["controller"]["kp"] = tune["gains"]["kp"].clone();
        check["controller"]["kd"] = tune["gains"]["kd"].clone();
        let c = answer(Kind::Check, &check);
        assert_eq!(
            c["certified"], tune["stability"]["certified"],
            "check {} vs tune {}",
            c["reasons"], tune["stability"]["reasons"]
        );
    }
    // A few certified candidates besides the chosen one (each check recomputes).
    let certified = tune["tuning"]["candidates"]
        .as_array()
        .expect("candidates")
        .iter()
        .filter(|c| c["certified"] == true)
        .step_by(7)
        .take(3);
    for candidate in certified {
        {
            let mut check = request.clone();
            check["controller"]["kp"] = candidate["gains"]["kp"].clone();
            check["controller"]["kd"] = candidate["gains"]["kd"].clone();
            let c = answer(Kind::Check, &check);
            let failing: Vec<&Value> = c["conditions"]
                .as_array()
                .expect("conditions")
                .iter()
                .filter(|x| x["holds"] == false)
                .collect();
            assert!(
                failing.is_empty(),
                "a certified candidate fails check: {failing:?}"
            );
        }
    }
}

fn two_joint_urdf(transmissions: &str) -> String {
    let link = |name: &str| {
        format!(
            r#"<link name="{name}"><inertial><origin xyz="0.2 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>"#
        )
    };
    format!(
        r#"<robot name="two">{}{}{}
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
{transmissions}</robot>"#,
        link("base"),
        link("l1"),
        link("l2")
    )
}

fn transmission(name: &str, joint: &str, reduction: &str) -> String {
    format!(
        r#"<transmission name="{name}"><type>transmission_interface/SimpleTransmission</type><joint name="{joint}"><hardwareInterface>EffortJointInterface</hardwareInterface></joint><actuator name="{name}_m"><mechanicalReduction>{reduction}</mechanicalReduction></actuator></transmission>"#
    )
}

fn motors_check(urdf: String) -> Value {
    json!({"robot": {"urdf": urdf, "tip": "l2", "bounds_options": {"max_boxes": 200}},
           "controller": {"law": "pid_gravity_compensation", "kp": 40, "kd": 8, "ki": 2},
           "q_d": [0.2, 0.1],
           "motors": {"resistance": 1.0, "torque_constant": 0.05}})
}

/// Review F5: a negative reduction (a reversed joint) was refused and the joint got
/// N = 1 while `gear_ratio_source` said "urdf"; the motor model needs |N|.
#[test]
fn a_negative_transmission_reduction_is_its_magnitude() {
    let urdf = two_joint_urdf(&format!(
        "{}{}",
        transmission("t1", "j1", "-30"),
        transmission("t2", "j2", "20")
    ));
    let v = answer(Kind::Check, &motors_check(urdf));
    assert_eq!(v["motors"]["gear_ratio_source"], "urdf", "{}", v["motors"]);
    assert_eq!(
        v["motors"]["gear_ratio"],
        json!([30.0, 20.0]),
        "{}",
        v["motors"]
    );
}

/// Review F5: two transmissions giving one joint different reductions: the last one
/// won, silently. Neither is read, so a gear ratio is required, and the file's
/// reading says why.
#[test]
fn conflicting_transmissions_leave_the_gear_ratio_to_the_request() {
    let urdf = two_joint_urdf(&format!(
        "{}{}{}",
        transmission("t1", "j1", "20"),
        transmission("t1b", "j1", "200"),
        transmission("t2", "j2", "20")
    ));
    let errors = refused(Kind::Check, &motors_check(urdf.clone()));
    assert!(
        errors
            .iter()
            .any(|(p, m)| p == "/motors/gear_ratio" && m.contains("[0]")),
        "{errors:?}"
    );
    let mut request = motors_check(urdf);
    request["motors"]["gear_ratio"] = json!([20, 20]);
    let v = answer(Kind::Check, &request);
    let notes = v["bounds"]["detail"]["notes"].to_string();
    assert!(
        notes.contains("two transmissions give it different reductions"),
        "{notes}"
    );
}

/// A reduction for some joints only: the others were given N = 1 by default, which
/// the PID's conditions (not monotone in the back-EMF damping) cannot take on trust.
#[test]
fn transmissions_for_some_joints_only_require_a_gear_ratio() {
    let urdf = two_joint_urdf(&transmission("t2", "j2", "20"));
    let errors = refused(Kind::Check, &motors_check(urdf));
    assert!(
        errors
            .iter()
            .any(|(p, m)| p == "/motors/gear_ratio" && m.contains("[0]")),
        "{errors:?}"
    );
}
