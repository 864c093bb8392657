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
        // arm3's default chain (issue #27) stops before its trailing prismatic
        // joint; Pinocchio's fixture has all three, the chain to `tool`.
        let tip = (text == ARM3).then_some("tool");
        let model = model_from_urdf(text, tip, earth()).expect("fixture URDF loads");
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
    // Two chains of two revolute joints: without a tip the rule (issue #27) takes
    // the one whose end sorts first, and names the other.
    let read = gaintune::model::urdf::read_urdf(tree, None, earth()).expect("a default chain");
    assert_eq!(read.tip, "finger_a");
    assert_eq!(read.other_tips.first(), Some(&("finger_b".to_string(), 2)));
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
    // Without a tip the chain stops before it (rule of issue #27); to `tool` it is
    // on the chain, and refused naming it and what to do.
    let err = model_from_urdf(&floating, Some("tool"), earth()).expect_err("floating");
    assert!(err.to_string().contains("joint slide"), "{err}");
    assert!(
        err.to_string().contains("give a \"tip\" before it"),
        "{err}"
    );
    assert_eq!(
        model_from_urdf(&floating, None, earth())
            .expect("a chain without it")
            .dof(),
        2
    );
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

// ------------------------------------------------------------- every number checked

/// One class of URDF number in ARM3: the text to replace, the replacement with `{v}`
/// for the bad value, whether a joint or a link is at fault, its name, and the
/// attribute the error names.
struct NumberClass {
    original: &'static str,
    template: &'static str,
    is_joint: bool,
    owner: &'static str,
    attribute: &'static str,
}

const NUMBER_CLASSES: &[NumberClass] = &[
    NumberClass {
        original: r#"<origin xyz="0 0 0.3" rpy="0.05 0.1 -0.2"/>"#,
        template: r#"<origin xyz="0 {v} 0.3" rpy="0.05 0.1 -0.2"/>"#,
        is_joint: true,
        owner: "shoulder_pitch",
        attribute: "origin xyz[1]",
    },
    NumberClass {
        original: r#"<origin xyz="0 0 0.3" rpy="0.05 0.1 -0.2"/>"#,
        template: r#"<origin xyz="0 0 0.3" rpy="{v} 0.1 -0.2"/>"#,
        is_joint: true,
        owner: "shoulder_pitch",
        attribute: "origin rpy[0]",
    },
    NumberClass {
        original: r#"<origin xyz="0.2 0 0" rpy="0 0.2 0"/>"#,
        template: r#"<origin xyz="0.2 0 0" rpy="0 0.2 {v}"/>"#,
        is_joint: true,
        owner: "tool_mount",
        attribute: "origin rpy[2]",
    },
    NumberClass {
        original: r#"<axis xyz="0 1 0"/>"#,
        template: r#"<axis xyz="0 {v} 0"/>"#,
        is_joint: true,
        owner: "shoulder_pitch",
        attribute: "axis xyz[1]",
    },
    NumberClass {
        original: r#"<limit lower="-1.8" upper="1.8" effort="60" velocity="2"/>"#,
        template: r#"<limit lower="{v}" upper="1.8" effort="60" velocity="2"/>"#,
        is_joint: true,
        owner: "shoulder_pitch",
        attribute: "limit lower",
    },
    NumberClass {
        original: r#"<limit lower="-1.8" upper="1.8" effort="60" velocity="2"/>"#,
        template: r#"<limit lower="-1.8" upper="{v}" effort="60" velocity="2"/>"#,
        is_joint: true,
        owner: "shoulder_pitch",
        attribute: "limit upper",
    },
    NumberClass {
        original: r#"<limit lower="-1.8" upper="1.8" effort="60" velocity="2"/>"#,
        template: r#"<limit lower="-1.8" upper="1.8" effort="{v}" velocity="2"/>"#,
        is_joint: true,
        owner: "shoulder_pitch",
        attribute: "limit effort",
    },
    NumberClass {
        original: r#"<limit lower="-1.8" upper="1.8" effort="60" velocity="2"/>"#,
        template: r#"<limit lower="-1.8" upper="1.8" effort="60" velocity="{v}"/>"#,
        is_joint: true,
        owner: "shoulder_pitch",
        attribute: "limit velocity",
    },
    NumberClass {
        original: r#"<origin xyz="0.2 0.0 0.01" rpy="0 0.3 0"/>"#,
        template: r#"<origin xyz="{v} 0.0 0.01" rpy="0 0.3 0"/>"#,
        is_joint: false,
        owner: "link2",
        attribute: "inertial origin xyz[0]",
    },
    NumberClass {
        original: r#"<origin xyz="0.2 0.0 0.01" rpy="0 0.3 0"/>"#,
        template: r#"<origin xyz="0.2 0.0 0.01" rpy="0 {v} 0"/>"#,
        is_joint: false,
        owner: "link2",
        attribute: "inertial origin rpy[1]",
    },
    NumberClass {
        original: r#"<mass value="2.1"/>"#,
        template: r#"<mass value="{v}"/>"#,
        is_joint: false,
        owner: "link2",
        attribute: "inertial mass",
    },
    NumberClass {
        original: r#"ixx="0.004""#,
        template: r#"ixx="{v}""#,
        is_joint: false,
        owner: "link2",
        attribute: "inertia ixx",
    },
    NumberClass {
        original: r#"ixy="0.0002""#,
        template: r#"ixy="{v}""#,
        is_joint: false,
        owner: "link2",
        attribute: "inertia ixy",
    },
    NumberClass {
        original: r#"ixz="0.0001" iyy="0.035""#,
        template: r#"ixz="{v}" iyy="0.035""#,
        is_joint: false,
        owner: "link2",
        attribute: "inertia ixz",
    },
    NumberClass {
        original: r#"iyy="0.035""#,
        template: r#"iyy="{v}""#,
        is_joint: false,
        owner: "link2",
        attribute: "inertia iyy",
    },
    NumberClass {
        original: r#"iyz="-0.0003""#,
        template: r#"iyz="{v}""#,
        is_joint: false,
        owner: "link2",
        attribute: "inertia iyz",
    },
    NumberClass {
        original: r#"izz="0.033""#,
        template: r#"izz="{v}""#,
        is_joint: false,
        owner: "link2",
        attribute: "inertia izz",
    },
];

/// Non-finite spellings Rust's f64 parser accepts (so urdf-rs does), and magnitudes
/// beyond every physical cap (1e400 parses to ∞).
const BAD_NUMBERS: &[&str] = &[
    "NaN",
    "nan",
    "inf",
    "-inf",
    "+Infinity",
    "1e400",
    "1e300",
    "-1e300",
];

/// Whether `bad` is URDF 1.2's "no limit" for this class: −∞ for `lower`, +∞ (1e400
/// reads as ∞) for `upper`, `effort` and `velocity` are read as none (issue #27, as
/// urdfdom 1.2 and urdf-rs do), not refused; any other infinity still is.
fn no_limit(class: &NumberClass, bad: &str) -> bool {
    let open_end = if class.attribute == "limit lower" {
        f64::NEG_INFINITY
    } else {
        f64::INFINITY
    };
    class.attribute.starts_with("limit") && bad.parse::<f64>() == Ok(open_end)
}

fn with_bad_number(class: &NumberClass, bad: &str) -> String {
    assert_eq!(
        ARM3.matches(class.original).count(),
        1,
        "{} is unique in the fixture",
        class.original
    );
    ARM3.replace(class.original, &class.template.replace("{v}", bad))
}

fn assert_names_owner(class: &NumberClass, bad: &str, err: &UrdfError) {
    match (class.is_joint, err) {
        (true, UrdfError::Joint { joint, detail }) => {
            assert_eq!(joint, class.owner, "{bad}: {err}");
            assert!(detail.contains(class.attribute), "{bad}: {err}");
        }
        (false, UrdfError::Link { link, detail }) => {
            assert_eq!(link, class.owner, "{bad}: {err}");
            assert!(detail.contains(class.attribute), "{bad}: {err}");
        }
        _ => panic!("{} = {bad}: wrong error {err:?}", class.attribute),
    }
}

#[test]
fn nan_in_a_joint_origin_is_an_error_naming_the_joint_not_a_panic() {
    // Was: accepted, then nalgebra's SVD panicked "Singular value was NaN" in the bounds.
    let text = ARM3.replace(r#"rpy="0.05 0.1 -0.2""#, r#"rpy="NaN 0.1 -0.2""#);
    let err = model_from_urdf(&text, None, earth()).expect_err("NaN rpy");
    assert_eq!(
        err.to_string(),
        "joint shoulder_pitch: origin rpy[0] must be finite, got NaN"
    );
}

#[test]
fn non_finite_or_huge_numbers_in_every_urdf_number_class_are_errors_naming_the_joint_or_link() {
    // Was: NaN xyz accepted silently, 1e300 or inf reported as "moves no mass", NaN
    // inertia as "a non-finite number" without the attribute, a NaN rpy a panic.
    for class in NUMBER_CLASSES {
        for bad in BAD_NUMBERS {
            let text = with_bad_number(class, bad);
            if no_limit(class, bad) {
                model_from_urdf(&text, None, earth())
                    .unwrap_or_else(|e| panic!("{} = {bad} is no limit: {e}", class.attribute));
                continue;
            }
            let err = model_from_urdf(&text, None, earth())
                .expect_err(&format!("{} = {bad} is refused", class.attribute));
            assert_names_owner(class, bad, &err);
        }
    }
}

#[test]
fn every_urdf_number_class_is_refused_through_the_contract_at_robot_urdf() {
    use gaintune::contract;
    for class in NUMBER_CLASSES {
        for bad in ["NaN", "-inf", "1e300"] {
            if no_limit(class, bad) {
                continue;
            }
            let urdf = with_bad_number(class, bad);
            let owner = format!(
                "{} {}: ",
                if class.is_joint { "joint" } else { "link" },
                class.owner
            );
            let request = |controller: serde_json::Value| {
                let body = serde_json::json!({
                    "robot": {"urdf": urdf.clone(), "bounds_method": "sampled"},
                    "controller": controller, "q_d": 0.5
                });
                contract::parse_request(&body.to_string()).expect("parses")
            };
            let tune = request(serde_json::json!({"kp": 500}));
            let check = request(serde_json::json!({"kp": 500, "kd": 50, "ki": 10}));
            for err in [
                contract::tune_problem(&tune).expect_err("tune"),
                contract::check_problem(&check).expect_err("check"),
                contract::simulate_problem(&check).expect_err("simulate"),
            ] {
                assert_eq!(err.errors.len(), 1, "{err}");
                assert_eq!(err.errors[0].pointer, "/robot/urdf", "{err}");
                let detail = &err.errors[0].detail;
                assert!(
                    detail.starts_with(&owner) && detail.contains(class.attribute),
                    "{bad}: {detail}"
                );
            }
            let bounds = serde_json::json!({"robot": {"urdf": with_bad_number(class, bad)}});
            let err = contract::bounds_request(&bounds.to_string()).expect_err("bounds");
            assert_eq!(err.errors[0].pointer, "/robot/urdf", "{err}");
            assert!(err.errors[0].detail.starts_with(&owner), "{err}");
        }
    }
}

#[test]
fn an_inertia_that_is_no_rigid_bodys_is_read_and_noted_an_indefinite_one_refused() {
    // A tensor breaking the triangle inequality is positive definite but no mass
    // distribution has it. Issue #27: urdfdom and Pinocchio read it as given, and
    // vendors ship them (pybullet's xArm 6), so it is read, with a note naming the
    // link; M(q) ≻ 0 is still proved, never assumed.
    let triangle = ARM3.replace(r#"ixx="0.004""#, r#"ixx="0.1""#);
    let read = gaintune::model::urdf::read_urdf(&triangle, None, earth()).expect("triangle");
    assert!(
        read.notes
            .iter()
            .any(|n| n.starts_with("link link2:") && n.contains("not a rigid body's")),
        "{:?}",
        read.notes
    );
    let indefinite = ARM3.replace(r#"ixx="0.004""#, r#"ixx="-0.004""#);
    let err = model_from_urdf(&indefinite, None, earth()).expect_err("indefinite");
    assert!(
        matches!(&err, UrdfError::Link { link, detail } if link == "link2" && detail.contains("positive semidefinite")),
        "{err}"
    );
    let negative_mass = ARM3.replace(r#"<mass value="2.1"/>"#, r#"<mass value="-2.1"/>"#);
    let err = model_from_urdf(&negative_mass, None, earth()).expect_err("negative mass");
    assert_eq!(
        err.to_string(),
        "link link2: inertial mass must be finite and from 0 to 1e6 kg, got -2.1"
    );
    // A thin rod (ixx + iyy = izz up to rounding) is a rigid body.
    let rod = ARM3.replace(
        r#"ixx="0.004" ixy="0.0002" ixz="0.0001" iyy="0.035" iyz="-0.0003" izz="0.033""#,
        r#"ixx="0" ixy="0" ixz="0" iyy="0.0333333" iyz="0" izz="0.0333333""#,
    );
    model_from_urdf(&rod, None, earth()).expect("a rod loads");
}

#[test]
fn a_bad_number_off_the_chain_or_on_the_base_is_still_refused() {
    // The base link's inertial is dropped and the tool is merged, but a NaN there is
    // still a broken document.
    let base = ARM3.replace(r#"<mass value="5.0"/>"#, r#"<mass value="NaN"/>"#);
    let err = model_from_urdf(&base, None, earth()).expect_err("base mass");
    assert!(
        err.to_string().starts_with("link base_link: inertial mass"),
        "{err}"
    );
    let tool = ARM3.replace(
        r#"<origin xyz="0.03 0 0" rpy="0 0 0"/>"#,
        r#"<origin xyz="0.03 inf 0" rpy="0 0 0"/>"#,
    );
    let err = model_from_urdf(&tool, None, earth()).expect_err("tool com");
    assert!(
        err.to_string()
            .starts_with("link tool: inertial origin xyz[1]"),
        "{err}"
    );
}

#[test]
fn a_zero_axis_and_reversed_limits_name_the_joint() {
    let zero = ARM3.replace(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 0 0"/>"#);
    let err = model_from_urdf(&zero, None, earth()).expect_err("zero axis");
    assert!(
        err.to_string()
            .starts_with("joint shoulder_pitch: is movable but its axis xyz is [0.0, 0.0, 0.0]"),
        "{err}"
    );
    // Issue #27: a fixed joint's axis means nothing (urdfdom does not read it).
    let fixed = ARM3.replace(
        r#"<joint name="tool_mount" type="fixed">"#,
        r#"<joint name="tool_mount" type="fixed"><axis xyz="0 0 0"/>"#,
    );
    assert_ne!(fixed, ARM3);
    model_from_urdf(&fixed, Some("tool"), earth()).expect("a zero axis on a fixed joint");
    let tiny = ARM3.replace(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 1e-320 0"/>"#);
    assert!(
        model_from_urdf(&tiny, None, earth()).is_err(),
        "subnormal axis"
    );
    let reversed = ARM3.replace(
        r#"<limit lower="-1.8" upper="1.8""#,
        r#"<limit lower="1.8" upper="-1.8""#,
    );
    let err = model_from_urdf(&reversed, None, earth()).expect_err("reversed");
    assert!(
        err.to_string()
            .contains("joint shoulder_pitch: limit lower must be ≤ upper"),
        "{err}"
    );
}

#[test]
fn gravity_and_payload_out_of_the_physical_range_name_their_pointer() {
    use gaintune::contract;
    let urdf = ARM3;
    for (robot_extra, pointer) in [
        (
            serde_json::json!({"gravity": [0, 0, -1e5]}),
            "/robot/gravity/2",
        ),
        (
            serde_json::json!({"gravity": [1e300, 0, 0]}),
            "/robot/gravity/0",
        ),
        (
            serde_json::json!({"payload": {"mass": 1e9}}),
            "/robot/payload/mass",
        ),
        (
            serde_json::json!({"payload": {"range": [0, 1e7]}}),
            "/robot/payload/range/1",
        ),
    ] {
        let mut robot = serde_json::json!({"urdf": urdf, "bounds_method": "sampled"});
        for (k, v) in robot_extra.as_object().expect("object") {
            robot[k] = v.clone();
        }
        let body = serde_json::json!({"robot": robot}).to_string();
        let err = contract::bounds_request(&body).expect_err("out of range");
        assert_eq!(err.errors.len(), 1, "{err}");
        assert_eq!(err.errors[0].pointer, pointer, "{err}");
        assert!(
            err.errors[0].detail.contains("magnitude must be ≤"),
            "{err}"
        );
    }
    let simulate = serde_json::json!({
        "robot": {"preset": "pelican"}, "controller": {"kp": 500, "kd": 50, "ki": 1},
        "q_d": 0.5, "plant": {"payload_mass": 1e9}
    })
    .to_string();
    let raw = contract::parse_request(&simulate).expect("parses");
    let err = contract::simulate_problem(&raw).expect_err("plant payload");
    assert!(
        err.errors
            .iter()
            .any(|e| e.pointer == "/plant/payload_mass"),
        "{err}"
    );
}

#[test]
fn a_nan_rpy_on_the_base_joint_is_an_error_not_a_hang_in_the_bounds() {
    // Was: M(q) does not depend on the base joint's placement, so the model passed
    // "moves no mass"; the NaN reached ∂g/∂q and nalgebra's SVD, which never returned
    // (found with the URDF fuzz of tests/fuzz_requests.rs, validation switched off).
    use gaintune::contract;
    let text = ARM3.replace(
        r#"<origin xyz="0 0 0.1" rpy="0 0 0"/>"#,
        r#"<origin xyz="0 0 0.1" rpy="NaN 0 0"/>"#,
    );
    let body = serde_json::json!({"robot": {"urdf": text, "bounds_method": "sampled",
        "bounds_options": {"samples": 20, "time_limit": 0.05}}});
    let err = contract::bounds_request(&body.to_string()).expect_err("NaN rpy");
    assert_eq!(err.errors[0].pointer, "/robot/urdf");
    assert_eq!(
        err.errors[0].detail,
        "joint shoulder_yaw: origin rpy[0] must be finite, got NaN"
    );
}

#[test]
fn an_unreadable_token_in_a_number_list_is_refused_not_skipped() {
    // urdf-rs alone reads xyz="0.26 abc 0 0" as [0.26, 0, 0].
    let urdf = std::fs::read_to_string(format!(
        "{}/tests/fixtures/pelican.urdf",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("fixture");
    for (bad, why) in [
        (r#"xyz="0.26 abc 0 0""#, "is not a number"),
        (r#"xyz="0.26 0""#, "needs 3 numbers"),
    ] {
        let hostile = urdf.replacen(
            r#"<origin xyz="0.26 0 0"/><axis"#,
            &format!("<origin {bad}/><axis"),
            1,
        );
        assert_ne!(hostile, urdf);
        let e = gaintune::model::urdf::model_from_urdf(
            &hostile,
            None,
            nalgebra::Vector3::new(0.0, 0.0, -9.81),
        )
        .expect_err("refused");
        let text = e.to_string();
        assert!(
            text.contains("joint joint2") && text.contains(why),
            "{text}"
        );
    }
}

/// Regression (issue #26): a URDF naming two joints alike was accepted, and the name
/// was then written twice into every per-joint array and an export. urdfdom refuses
/// it; so does gaintune, naming the joint.
#[test]
fn a_joint_name_given_twice_is_refused_naming_it() {
    let text = ARM3.replace(r#"<joint name="slide""#, r#"<joint name="shoulder_yaw""#);
    assert_ne!(text, ARM3, "the fixture names a joint slide");
    let body = serde_json::json!({"robot": {"urdf": text}});
    let err = gaintune::contract::bounds_request(&body.to_string()).expect_err("twice");
    assert_eq!(err.errors[0].pointer, "/robot/urdf");
    assert!(
        err.errors[0]
            .detail
            .contains("joint shoulder_yaw: defined twice"),
        "{err}"
    );
}
