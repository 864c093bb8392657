//! Issue #27: any arm as shipped. The conformance corpus (`tests/fixtures/urdf_corpus`,
//! 40 vendor URDFs byte for byte as their PyPI packages ship them, with Pinocchio 4.1.0's
//! dynamics on each chain from `generate.py`): every file urdfdom and Pinocchio read
//! loads, on the chain a user means; M(q), g(q) and C(q, q̇)q̇ match Pinocchio's model
//! reduced to the same chain to 1e-9 at random states; what the file says of its
//! joints (limits, `<dynamics>`, transmissions) is read; sound bounds are never below
//! the oracle's dense sampling; and what gaintune must still refuse (a mimic joint on
//! the chain, a chain that moves no mass, an unexpanded xacro) is refused naming the
//! joint, why and what to do.

use gaintune::model::dynamics::{coriolis_times_velocity, gravity_torque, mass_matrix};
use gaintune::model::urdf::{UrdfModel, read_urdf};
use nalgebra::Vector3;
use serde_json::Value;

const CORPUS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/urdf_corpus");

fn oracle() -> Value {
    let text = std::fs::read_to_string(format!("{CORPUS}/pinocchio.json")).expect("oracle");
    serde_json::from_str(&text).expect("JSON")
}

fn earth() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, -9.81)
}

fn text_of(file: &Value) -> String {
    let path = file["path"].as_str().expect("path");
    std::fs::read_to_string(format!("{CORPUS}/{path}")).expect("URDF")
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|s| s.as_str().expect("string").to_string())
        .collect()
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// The files gaintune refuses although Pinocchio loads them, and what the refusal
/// must say: a chain whose joints move no mass has no dynamics (M(q) singular).
const NO_MASS: [&str; 4] = [
    "rtb-data/abb_irb140_description/irb140.urdf",
    "rtb-data/kuka_lbr_iiwa/lbr_iiwa_14_r820.urdf",
    "rtb-data/unimation_puma560_description/puma560_robot.urdf",
    "rtb-data/lynxmotion_al5d_description/al5d_robot.urdf",
];

fn files() -> Vec<Value> {
    oracle()["files"].as_array().expect("files").clone()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs().max(1.0)
}

/// Every file that urdfdom and Pinocchio load, loads with its default chain; the
/// chain is the oracle's (the same joints; the tip is the chain's end link or a
/// `tool0`/`flange` frame fixed to it).
#[test]
fn every_file_pinocchio_reads_loads_on_the_chain_a_user_means() {
    let mut loaded = 0;
    for file in files() {
        let path = file["path"].as_str().expect("path");
        if file["expect"] != "load" || NO_MASS.contains(&path) {
            continue;
        }
        let read = read_urdf(&text_of(&file), None, earth())
            .unwrap_or_else(|e| panic!("{path}: refused: {e}"));
        let chains = file["chains"].as_array().expect("chains");
        let default = chains
            .iter()
            .find(|c| c["rule"] == "default")
            .expect("a default chain");
        assert_eq!(
            read.model.joint_names(),
            strings(&default["joints"]),
            "{path}"
        );
        let flange = chains
            .iter()
            .find(|c| c["rule"] == "flange")
            .and_then(|c| c["tip"].as_str());
        let tip = read.tip.as_str();
        assert!(
            tip == default["tip"] || (Some(tip) == flange && ["tool0", "flange"].contains(&tip)),
            "{path}: tip {tip}, oracle {} / {flange:?}",
            default["tip"]
        );
        assert!(!read.tip_given);
        loaded += 1;
    }
    // 40 files less the 2 urdfdom refuses and the 4 whose chains move no mass.
    assert_eq!(loaded, 34, "files loaded on their default chain");
}

/// M(q), g(q) and C(q, q̇)q̇ of every chain the oracle computed (the default, the
/// longest revolute one with a gripper, a partial chain) match Pinocchio's model
/// reduced to it, to 1e-9 relative, at its six random states.
#[test]
fn dynamics_match_pinocchio_reduced_to_the_same_chain() {
    let mut states = 0;
    for file in files() {
        let path = file["path"].as_str().expect("path");
        if NO_MASS.contains(&path) {
            continue;
        }
        let text = text_of(&file);
        for chain in file["chains"].as_array().expect("chains") {
            let Some(list) = chain["states"].as_array().filter(|s| !s.is_empty()) else {
                continue;
            };
            let tip = chain["tip"].as_str().expect("tip");
            let read = read_urdf(&text, Some(tip), earth())
                .unwrap_or_else(|e| panic!("{path} to {tip}: {e}"));
            assert_eq!(read.model.joint_names(), strings(&chain["joints"]));
            for (k, s) in list.iter().enumerate() {
                let q = numbers(&s["q"]);
                let v = numbers(&s["v"]);
                let at = format!("{path} to {tip}, state {k}");
                let m = mass_matrix(&read.model, &q);
                for (i, row) in s["mass_matrix"].as_array().expect("M").iter().enumerate() {
                    for (j, x) in numbers(row).iter().enumerate() {
                        assert!(
                            close(m[(i, j)], *x),
                            "{at}: M[{i}][{j}] {} vs {x}",
                            m[(i, j)]
                        );
                    }
                }
                let g = gravity_torque(&read.model, &q);
                for (i, x) in numbers(&s["gravity"]).iter().enumerate() {
                    assert!(close(g[i], *x), "{at}: g[{i}] {} vs {x}", g[i]);
                }
                let c = coriolis_times_velocity(&read.model, &q, &v);
                for (i, x) in numbers(&s["coriolis_times_velocity"]).iter().enumerate() {
                    assert!(close(c[i], *x), "{at}: (C q̇)[{i}] {} vs {x}", c[i]);
                }
                states += 1;
            }
        }
    }
    assert!(states >= 400, "{states} states compared");
}

/// What each file says of its chain's joints, beyond kinematics, is read as the
/// file says it: `<limit effort velocity>` (none when 0), `<dynamics damping
/// friction>`, and a simple transmission's `mechanicalReduction`.
#[test]
fn limits_dynamics_and_transmissions_are_read_as_the_file_says() {
    let mut with_dynamics = 0;
    let mut with_reduction = 0;
    for file in files() {
        let path = file["path"].as_str().expect("path");
        if file["expect"] != "load" || NO_MASS.contains(&path) {
            continue;
        }
        let read: UrdfModel = read_urdf(&text_of(&file), None, earth()).expect("loads");
        for (name, j) in read.model.joint_names().iter().zip(&read.joints) {
            let said = &file["joints"][name.as_str()];
            let limit = |key: &str| {
                said["limit"][key]
                    .as_f64()
                    .filter(|v| v.is_finite() && *v > 0.0)
            };
            assert_eq!(j.effort, limit("effort"), "{path} {name} effort");
            assert_eq!(j.velocity, limit("velocity"), "{path} {name} velocity");
            let dynamics = |key: &str| said["dynamics"][key].as_f64().unwrap_or(0.0);
            assert_eq!(j.damping, dynamics("damping"), "{path} {name} damping");
            assert_eq!(j.friction, dynamics("friction"), "{path} {name} friction");
            with_dynamics += usize::from(j.damping > 0.0 || j.friction > 0.0);
            let t = &file["transmissions"][name.as_str()];
            let simple = t["reduction"].as_f64().filter(|r| *r > 0.0);
            assert_eq!(j.reduction, simple, "{path} {name} reduction ({t})");
            with_reduction += usize::from(j.reduction.is_some_and(|r| r != 1.0));
        }
    }
    assert!(with_dynamics >= 6, "{with_dynamics} joints with friction");
    assert!(
        with_reduction >= 6,
        "{with_reduction} joints with a reduction ≠ 1"
    );
}

/// The Z1 (Unitree) declares damping 1 and friction 1–2 on every joint: read.
#[test]
fn the_z1s_dynamics_are_read() {
    let file = files()
        .into_iter()
        .find(|f| f["path"] == "example-robot-data/z1_description/z1.urdf")
        .expect("the Z1");
    let read = read_urdf(&text_of(&file), None, earth()).expect("loads");
    assert_eq!(read.model.dof(), 6);
    assert!(
        read.joints
            .iter()
            .all(|j| j.damping > 0.0 && j.friction > 0.0)
    );
}

/// What gaintune must refuse is refused, naming the joint, why and what to do.
#[test]
fn what_cannot_be_modelled_is_refused_naming_the_joint_and_what_to_do() {
    let mut refused = 0;
    for file in files() {
        let path = file["path"].as_str().expect("path");
        let text = text_of(&file);
        if file["expect"] == "refuse" {
            let e = read_urdf(&text, None, earth()).expect_err(path).to_string();
            assert!(!e.is_empty());
            refused += 1;
        }
        if NO_MASS.contains(&path) {
            let e = read_urdf(&text, None, earth()).expect_err(path).to_string();
            assert!(e.contains("moves no mass"), "{path}: {e}");
            assert!(e.contains("<inertial>"), "{path}: says what to do: {e}");
            refused += 1;
        }
        for chain in file["chains"].as_array().expect("chains") {
            if chain["rule"] != "must_refuse" {
                continue;
            }
            let tip = chain["tip"].as_str().expect("tip");
            let e = read_urdf(&text, Some(tip), earth())
                .expect_err(tip)
                .to_string();
            let because = chain["because"].as_str().expect("because");
            let joint = because
                .split_whitespace()
                .nth(1)
                .expect("the joint in the reason");
            assert!(e.contains(joint), "{path}: {e} (oracle: {because})");
            assert!(e.contains("mimic") && e.contains("tip"), "{path}: {e}");
            refused += 1;
        }
    }
    assert!(refused >= 9, "{refused}");
}

/// Sound bounds are never below the oracle's dense sampling (2000 states over the
/// full turn, from Pinocchio): each is a proved supremum (infimum for λ_min), so
/// whatever the search's budget, a sampled value beyond it would be a bug. A small
/// budget keeps this quick; a bound cut short is still sound, only looser.
#[test]
fn sound_bounds_are_never_below_dense_sampling() {
    use gaintune::model::bounds::{BoundsSettings, Method, model_bounds};
    use gaintune::work::WorkLimit;
    let settings = BoundsSettings {
        max_boxes: 40,
        samples: 32,
        time_budget: None,
        ..BoundsSettings::default()
    };
    let mut checked = 0;
    for file in files() {
        let path = file["path"].as_str().expect("path");
        if file["expect"] != "load" || NO_MASS.contains(&path) {
            continue;
        }
        let read = read_urdf(&text_of(&file), None, earth()).expect("loads");
        let chains = file["chains"].as_array().expect("chains");
        let dense = &chains
            .iter()
            .find(|c| c["rule"] == "default")
            .expect("default")["dense_sampling"];
        let b = model_bounds(
            &[(read.model, None)],
            Method::Sound,
            &settings,
            &WorkLimit::none(),
            1.0,
        )
        .expect("bounds");
        let slack = |x: f64| 1e-9 * x.abs().max(1.0);
        for (name, value) in [
            ("lambda_max", b.lambda_max.value),
            ("k_c", b.k_c.value),
            ("k_g", b.k_g.value),
            ("k_m", b.k_m.value),
        ] {
            let sampled = dense[name].as_f64().expect(name);
            assert!(
                value + slack(sampled) >= sampled,
                "{path}: sound {name} {value} below the sampled {sampled}"
            );
        }
        let sampled = dense["lambda_min"].as_f64().expect("lambda_min");
        assert!(
            b.lambda_min.value <= sampled + slack(sampled),
            "{path}: sound lambda_min {} above the sampled {sampled}",
            b.lambda_min.value
        );
        checked += 1;
    }
    assert_eq!(checked, 34);
}
