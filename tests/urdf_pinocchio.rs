//! URDF input against Pinocchio (fixtures from tests/fixtures/generate_pinocchio.py,
//! Pinocchio 4.1.0), and the URDF loader's handling of bad and hostile documents.

use gaintune::model::dynamics::{aba, coriolis_times_velocity, gravity_torque, mass_matrix};
use gaintune::model::urdf::{MAX_URDF_BYTES, UrdfError, model_from_urdf};
use nalgebra::Vector3;

const ARM3: &str = include_str!("fixtures/arm3.urdf");
const ARM6: &str = include_str!("fixtures/arm6.urdf");
const FIXTURES: &str = include_str!("fixtures/pinocchio_fixtures.json");

fn earth() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, -9.81)
}

fn vec_of(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn dynamics_match_pinocchio_on_3_and_6_dof_urdfs() {
    let doc: serde_json::Value = serde_json::from_str(FIXTURES).expect("fixture JSON");
    let mut checked = 0;
    for m in doc["models"].as_array().expect("models") {
        let text = match m["urdf"].as_str() {
            Some("arm3.urdf") => ARM3,
            Some("arm6.urdf") => ARM6,
            other => panic!("unknown fixture model {other:?}"),
        };
        let model = model_from_urdf(text, None, earth()).expect("fixture URDF loads");
        let names: Vec<&str> = model.joints.iter().map(|j| j.name.as_str()).collect();
        let expected: Vec<&str> = m["joints"]
            .as_array()
            .expect("joints")
            .iter()
            .map(|j| j.as_str().expect("name"))
            .collect();
        assert_eq!(names, expected, "same joints, same order as Pinocchio");
        for s in m["states"].as_array().expect("states") {
            let (q, v, tau) = (vec_of(&s["q"]), vec_of(&s["v"]), vec_of(&s["tau"]));
            let mm = mass_matrix(&model, &q);
            let rows: Vec<f64> = s["mass_matrix"]
                .as_array()
                .expect("rows")
                .iter()
                .flat_map(vec_of)
                .collect();
            let ours: Vec<f64> = mm.transpose().iter().copied().collect();
            assert!(max_abs_diff(&ours, &rows) < 1e-9, "M(q) at {q:?}");
            let cv = coriolis_times_velocity(&model, &q, &v);
            assert!(
                max_abs_diff(cv.as_slice(), &vec_of(&s["coriolis_times_velocity"])) < 1e-9,
                "C(q,v)v at {q:?}"
            );
            let g = gravity_torque(&model, &q);
            assert!(
                max_abs_diff(g.as_slice(), &vec_of(&s["gravity"])) < 1e-9,
                "g(q) at {q:?}"
            );
            let a = aba(&model, &q, &v, &tau).expect("arm moves mass");
            // ABA is compared relative to the acceleration's size (M⁻¹ amplifies).
            let expected_a = vec_of(&s["aba"]);
            let scale = expected_a.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
            assert!(
                max_abs_diff(a.as_slice(), &expected_a) < 1e-9 * scale,
                "ABA at {q:?}"
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 16, "8 states of each fixture model");
}

#[test]
fn fixed_joints_are_merged_and_limits_kept() {
    let m = model_from_urdf(ARM6, None, earth()).expect("loads");
    assert_eq!(m.dof(), 6);
    assert_eq!(m.joints[0].limits, Some([-3.0, 3.0]));
    // The flange (0.3 kg, fixed to link6) rides on the last body.
    assert!((m.joints[5].body.mass - 0.8).abs() < 1e-12);
    // link3_ext (0.8 kg) is merged into link3's body.
    assert!((m.joints[2].body.mass - 3.8).abs() < 1e-12);
}

#[test]
fn tip_selects_the_chain_and_off_chain_joints_ride_along() {
    // A Y-shaped tree: two fingers on link1. With tip finger_a, finger_b's joint is
    // held at 0 and its link rides on link1 as rigid mass.
    let tree = r#"<robot name="y">
      <link name="base"/>
      <link name="link1"><inertial><mass value="2"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
      <link name="finger_a"><inertial><origin xyz="0.1 0 0"/><mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
      <link name="finger_b"><inertial><origin xyz="0.1 0 0"/><mass value="0.7"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
      <joint name="j1" type="continuous"><parent link="base"/><child link="link1"/><axis xyz="0 0 1"/></joint>
      <joint name="ja" type="revolute"><parent link="link1"/><child link="finger_a"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="jb" type="revolute"><parent link="link1"/><child link="finger_b"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    </robot>"#;
    let err = model_from_urdf(tree, None, earth()).expect_err("two chains need a tip");
    assert!(err.to_string().contains("give \"tip\""), "{err}");
    let m = model_from_urdf(tree, Some("finger_a"), earth()).expect("loads");
    let names: Vec<&str> = m.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["j1", "ja"]);
    assert!(
        (m.joints[0].body.mass - 2.7).abs() < 1e-12,
        "finger_b rides on link1"
    );
    assert_eq!(m.joints[0].limits, None, "continuous joint: whole circle");
    let err = model_from_urdf(tree, Some("nope"), earth()).expect_err("unknown tip");
    assert!(matches!(err, UrdfError::UnknownTip { .. }));
}

#[test]
fn unsupported_and_malformed_joints_are_named() {
    let floating = ARM3.replace(
        r#"name="slide" type="prismatic""#,
        r#"name="slide" type="floating""#,
    );
    let err = model_from_urdf(&floating, None, earth()).expect_err("floating");
    assert!(err.to_string().contains("joint slide"), "{err}");
    let no_limit = ARM3.replace(
        r#"<limit lower="-1.8" upper="1.8" effort="60" velocity="2"/>"#,
        "",
    );
    let err = model_from_urdf(&no_limit, None, earth()).expect_err("revolute without limits");
    assert!(err.to_string().contains("joint shoulder_pitch"), "{err}");
    let bad_parent = ARM3.replace(r#"<parent link="link2"/>"#, r#"<parent link="ghost"/>"#);
    let err = model_from_urdf(&bad_parent, None, earth()).expect_err("undefined link");
    assert!(err.to_string().contains("ghost"), "{err}");
    let err = model_from_urdf("<robot", None, earth()).expect_err("truncated");
    assert!(matches!(err, UrdfError::Parse(_)), "{err}");
}

#[test]
fn hostile_documents_are_refused_before_parsing() {
    let billion_laughs = r#"<?xml version="1.0"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">]>
<robot name="x"><link name="&lol2;"/></robot>"#;
    let err = model_from_urdf(billion_laughs, None, earth()).expect_err("entities");
    assert!(matches!(err, UrdfError::Declaration { .. }), "{err}");
    let huge = format!("<robot name=\"x\">{}</robot>", " ".repeat(MAX_URDF_BYTES));
    assert!(matches!(
        model_from_urdf(&huge, None, earth()),
        Err(UrdfError::TooLarge { .. })
    ));
    let deep = format!(
        "<robot name=\"x\">{}{}</robot>",
        "<a>".repeat(10_000),
        "</a>".repeat(10_000)
    );
    assert!(matches!(
        model_from_urdf(&deep, None, earth()),
        Err(UrdfError::TooDeep { .. })
    ));
}

#[test]
fn massless_chain_is_refused_naming_the_joint() {
    let text = r#"<robot name="m"><link name="a"/><link name="b"/>
      <joint name="spin" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint></robot>"#;
    let err = model_from_urdf(text, None, earth()).expect_err("no mass");
    assert!(err.to_string().contains("spin"), "{err}");
}
