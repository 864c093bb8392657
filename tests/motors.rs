//! Arimoto–Miyazaki Sec. 3 (issue #16): PID through armature-controlled DC motors.
//! Without inductance the loop is (45), the law on A + G, and is certified as such;
//! with inductance it is the singularly perturbed (47), simulated with its currents
//! and not certified, and a simulation shows why.

mod common;

use common::check_json;
use gaintune::{commands, contract};

fn simulate_json(json: &str) -> gaintune::sim::SimulationReport {
    let raw = contract::parse_request(json).expect("request parses");
    let problem = contract::simulate_problem(&raw).expect("request is valid");
    commands::simulate(&problem).expect("runs")
}

fn pelican(controller: &str, extra: &str) -> String {
    format!(
        r#"{{"robot": {{"preset": "pelican"}}, "controller": {controller}, "q_d": [0.5, 0.4]{extra}}}"#
    )
}

/// R = 2 Ω, K = 0.05 N m/A, N = 50: ζ = (50·0.05)²/2 = 3.125 N m s/rad (42).
const MOTORS: &str = r#""motors": {"resistance": 2, "torque_constant": 0.05, "gear_ratio": 50}"#;
const ZETA: f64 = 3.125;

/// (45): with L = 0 the back-EMF is damping. K_D = [0.3, 0.2] alone fails (32)'s
/// A > R₀ (λ_max{M} = 0.365 on the Pelican), but A + G = [3.425, 3.325] meets it, and
/// the motor-driven certificate is exactly the law's on A + G: same conditions, same
/// numbers.
#[test]
fn without_inductance_the_back_emf_is_damping_and_the_certificate_is_the_laws_on_a_plus_g() {
    let gains = |kd: [f64; 2]| {
        format!(
            r#"{{"law": "pid_gravity_compensation", "kp": [40, 12], "kd": [{}, {}], "ki": [2, 0.5]}}"#,
            kd[0], kd[1]
        )
    };
    let bare = check_json(&pelican(&gains([0.3, 0.2]), ""));
    assert!(!bare.certified);
    assert!(
        bare.reasons
            .iter()
            .any(|r| r == "arimoto.eq32_a_exceeds_r0"),
        "{:?}",
        bare.reasons
    );
    let driven = check_json(&pelican(&gains([0.3, 0.2]), &format!(", {MOTORS}")));
    assert!(driven.certified, "{:?}", driven.reasons);
    let direct = check_json(&pelican(&gains([0.3 + ZETA, 0.2 + ZETA]), ""));
    assert!(direct.certified);
    assert_eq!(driven.conditions.len(), direct.conditions.len());
    for (a, b) in driven.conditions.iter().zip(&direct.conditions) {
        assert_eq!(a.id, b.id);
        assert!(
            (a.lhs - b.lhs).abs() <= 1e-12 * a.lhs.abs().max(1.0),
            "{}",
            a.id
        );
        assert!(
            (a.rhs - b.rhs).abs() <= 1e-12 * a.rhs.abs().max(1.0),
            "{}",
            a.id
        );
    }
    assert_eq!(driven.alpha_interval, direct.alpha_interval);
}

/// The motor plant is checked against the reduction it must obey: with L = 0 the
/// run through the motors is the run of the law with K_D + ζ and no motors (the
/// controller sends A; the back-EMF adds G), to the integrator's tolerance; and its
/// W (29) never rises.
#[test]
fn without_inductance_the_motor_driven_run_is_the_run_on_a_plus_g() {
    let law = |kd: [f64; 2]| {
        format!(
            r#"{{"law": "pid_gravity_compensation", "kp": [40, 12], "kd": [{}, {}], "ki": [2, 0.5]}}"#,
            kd[0], kd[1]
        )
    };
    let tight =
        r#", "t_final": 4, "integrator": {"method": "dopri5", "rtol": 1e-10, "atol": 1e-12}"#;
    let driven = simulate_json(&pelican(&law([0.3, 0.2]), &format!(", {MOTORS}{tight}")));
    let direct = simulate_json(&pelican(&law([0.3 + ZETA, 0.2 + ZETA]), tight));
    assert_eq!(driven.trajectory.t.len(), direct.trajectory.t.len());
    let mut worst: f64 = 0.0;
    for (a, b) in driven.trajectory.q.iter().zip(&direct.trajectory.q) {
        for (x, y) in a.iter().zip(b) {
            worst = worst.max((x - y).abs());
        }
    }
    assert!(worst < 1e-7, "largest difference {worst} rad");
    assert_eq!(
        driven.lyapunov_nonincreasing,
        Some(true),
        "{:?}",
        driven.notes
    );
    assert!(driven.motor_base_joint.is_none());
}

/// (47): with inductance the request is not certified, whatever the reduced loop's
/// conditions say, and the simulation shows why: these gains, certified for L = 0,
/// track the reduced run ever closer as ε = L/R shrinks, and diverge at ε = 50 ms
/// (the current lags the stiff PID by more than its damping can absorb).
#[test]
fn with_inductance_the_request_is_not_certified_and_a_slow_current_breaks_the_loop() {
    let law =
        r#"{"law": "pid_gravity_compensation", "kp": [300, 60], "kd": [10, 2], "ki": [20, 4]}"#;
    let motors = |l: f64| {
        format!(
            r#", "motors": {{"resistance": 2, "torque_constant": 0.01, "gear_ratio": 50, "inductance": {l}}}"#
        )
    };
    let reduced = check_json(&pelican(law, &motors(0.0)));
    assert!(reduced.certified, "{:?}", reduced.reasons);
    let with_l = check_json(&pelican(law, &motors(0.002)));
    assert!(!with_l.certified);
    assert_eq!(with_l.reasons, ["arimoto.motor_inductance"]);
    // Every condition is the reduced loop's, and holds.
    assert!(with_l.conditions.iter().all(|c| c.holds));

    let run = |l: f64| simulate_json(&pelican(law, &format!("{}, \"t_final\": 3", motors(l))));
    let reference = run(0.0);
    let gap = |r: &gaintune::sim::SimulationReport| {
        r.trajectory
            .q
            .iter()
            .zip(&reference.trajectory.q)
            .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
            .fold(0.0f64, f64::max)
    };
    let (slow, fast) = (run(0.02), run(0.002));
    assert!(
        gap(&fast) < gap(&slow),
        "ε 1 ms: {}, ε 10 ms: {}",
        gap(&fast),
        gap(&slow)
    );
    assert!(gap(&fast) < 0.05, "{}", gap(&fast));
    // The reduced loop's W is not this loop's Lyapunov function: none is claimed.
    assert_eq!(fast.lyapunov_nonincreasing, None);
    let broken = run(0.1);
    assert_eq!(
        broken.status,
        gaintune::sim::Status::Diverged,
        "{:?}",
        broken.metrics.final_error
    );
    // The Pelican's first joint turns about a horizontal axis: (A.10) does not apply.
    assert!(broken.motor_base_joint.is_none());
    assert!(
        broken.notes.iter().any(|n| n.contains("(A.10)")),
        "{:?}",
        broken.notes
    );
}

/// (A.10) on an arm the appendix describes: Arimoto–Miyazaki's standard manipulator
/// (base about the vertical, two links in a vertical plane, principal inertias, so
/// M₁₂ = M₁₃ = 0): a₁ + ζ₁ against the largest |ṙ₁₁| of the run. It holds with the
/// base well damped and fails with its damping and back-EMF small while the
/// shoulder and elbow swing (ṙ₁₁ is their motion's). On the UR5, whose base is
/// coupled to the shoulder (M₁₂ ≠ 0), (48) does not hold and nothing is claimed.
#[test]
fn the_base_joint_condition_a10_is_evaluated_along_the_run() {
    let request = |kd0: f64, k0: f64| {
        format!(
            r#"{{"robot": {{"preset": "arimoto_3dof", "params": {{"m2": 2, "m3": 1, "l2": 0.5, "l3": 0.4, "s2": 0.25, "s3": 0.2,
                    "I1z": 0.1, "I2x": 0.05, "I2y": 0.05, "I2z": 0.01, "I3x": 0.03, "I3y": 0.03, "I3z": 0.01}}}},
                "controller": {{"law": "pd_gravity_compensation", "kp": [50, 200, 100], "kd": [{kd0}, 20, 10]}},
                "q0": [0, 0, 0], "q_d": [0.2, 1.2, -1.0],
                "motors": {{"resistance": 1, "torque_constant": [{k0}, 0.1, 0.1], "gear_ratio": 100, "inductance": 0.0005}},
                "t_final": 1.5}}"#
        )
    };
    let damped = simulate_json(&request(20.0, 0.05));
    let a10 = damped
        .motor_base_joint
        .as_ref()
        .unwrap_or_else(|| panic!("the base is decoupled: {:?}", damped.notes));
    assert!(
        (a10.damping - (20.0 + 25.0)).abs() < 1e-9,
        "a₁ + ζ₁ = 20 + (100·0.05)²/1"
    );
    assert!(a10.max_inertia_rate > 0.0);
    assert!(a10.holds, "{a10:?}");
    let weak = simulate_json(&request(0.01, 0.0001));
    let a10 = weak.motor_base_joint.as_ref().expect("evaluated");
    assert!(!a10.holds, "{a10:?}");

    let urdf = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/ur5.urdf"
    ))
    .expect("fixture");
    let ur5 = simulate_json(&format!(
        r#"{{"robot": {{"urdf": {}, "tip": "tool0"}},
            "controller": {{"law": "pd_gravity_compensation", "kp": [400, 400, 300, 50, 50, 50], "kd": [40, 40, 30, 5, 5, 5]}},
            "q0": [0, -1.5708, 1.5708, -1.5708, -1.5708, 0], "q_d": [0.2, -0.9, 0.6, -1.5708, -1.5708, 0],
            "motors": {{"resistance": 1, "torque_constant": 0.1, "gear_ratio": 100, "inductance": 0.0005}},
            "t_final": 0.5}}"#,
        serde_json::to_string(&urdf).expect("json")
    ));
    assert!(ur5.motor_base_joint.is_none());
    assert!(
        ur5.notes.iter().any(|n| n.contains("coupled")),
        "{:?}",
        ur5.notes
    );
}

/// A tune through motors is not exported as torque gains (review of issue #16): the
/// certificate counts on the back-EMF damping a torque-driven actuator lacks.
#[test]
fn a_tune_through_motors_is_not_exported_as_torque_gains() {
    let json = r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pid_gravity_compensation"}, "q_d": [0.5, 0.4], "u_max": [150, 15],
        "motors": {"resistance": 2, "torque_constant": 0.05, "gear_ratio": 50}}"#;
    let contract::TuneOutcome::GravityCompensated(r) = common::tune_outcome(json) else {
        panic!("a gravity-compensated response");
    };
    assert!(r.certified, "{:?}", r.reasons);
    let m = r.motors.as_ref().expect("reported");
    assert!((m.back_emf_damping[0] - 3.125).abs() < 1e-12);
    let doc = serde_json::to_value(&*r).expect("json");
    let err =
        gaintune::export::export(&doc, gaintune::export::Format::Ros2Control).expect_err("refused");
    assert!(err.to_string().contains("/motors"), "{err}");
}

/// Contract: motors belong to the gravity-compensated laws; each field is checked
/// where it is.
#[test]
fn the_motors_field_is_validated_by_pointer() {
    let pid =
        r#"{"law": "pid_gravity_compensation", "kp": [80, 20], "kd": [10, 5], "ki": [20, 4]}"#;
    for (motors, pointer) in [
        (r#"{"torque_constant": 0.1}"#, "/motors/resistance"),
        (r#"{"resistance": 1}"#, "/motors/torque_constant"),
        (
            r#"{"resistance": 1, "torque_constant": 0.1, "gear_ratio": [10, 1e9]}"#,
            "/motors/gear_ratio/1",
        ),
        (
            r#"{"resistance": -1, "torque_constant": 0.1}"#,
            "/motors/resistance",
        ),
        (
            r#"{"resistance": 1, "torque_constant": 0.1, "inductance": [0, -1]}"#,
            "/motors/inductance/1",
        ),
        (
            r#"{"resistance": 1, "torque_constant": 0.1, "volts": 24}"#,
            "",
        ),
    ] {
        let json = pelican(pid, &format!(r#", "motors": {motors}"#));
        match contract::parse_request(&json) {
            Err(e) => assert!(pointer.is_empty(), "{motors}: refused at parse: {e}"),
            Ok(raw) => {
                let err = contract::check_problem(&raw).expect_err("refused");
                assert!(err.to_string().contains(pointer), "{motors}: {err}");
            }
        }
    }
    let kasac = r#"{"robot": {"preset": "pelican"}, "controller": {"kp": 500, "kd": 37.4, "ki": 921.4}, "q_d": [0.5, 0.4], "motors": {"resistance": 1, "torque_constant": 0.1}}"#;
    let raw = contract::parse_request(kasac).expect("parses");
    let err = contract::check_problem(&raw).expect_err("refused");
    assert!(err.to_string().contains("/motors"), "{err}");
}

/// `tune` through the motors: without inductance the tuner's candidates are
/// certified on A + G and simulated through the motors, and the chosen gains'
/// verification settles with W nonincreasing; with inductance nothing is certified
/// and the reason says why, while the gains that meet the simulated aims are still
/// proposed.
#[test]
fn tune_designs_through_the_motors_and_withholds_the_certificate_with_inductance() {
    let request = |l: f64| {
        format!(
            r#"{{"robot": {{"preset": "pelican"}}, "controller": {{"law": "pid_gravity_compensation"}}, "q_d": [0.5, 0.4], "u_max": [150, 15],
                "motors": {{"resistance": 2, "torque_constant": 0.05, "gear_ratio": 50, "inductance": {l}}}}}"#
        )
    };
    let tuned = |json: &str| match common::tune_outcome(json) {
        contract::TuneOutcome::GravityCompensated(r) => *r,
        contract::TuneOutcome::Kasac(_) => panic!("a gravity-compensated response"),
    };
    let r = tuned(&request(0.0));
    assert!(r.certified, "{:?}", r.reasons);
    let v = r.verification.as_ref().expect("verified");
    assert!(v.passed);
    assert_eq!(v.lyapunov_nonincreasing, Some(true), "{:?}", v.notes);
    let r = tuned(&request(0.002));
    assert!(!r.certified);
    assert!(
        r.reasons.iter().any(|x| x == "arimoto.motor_inductance"),
        "{:?}",
        r.reasons
    );
    assert!(r.gains.is_some() && r.tuning.proposed.is_some());
}

/// The rotors' reflected inertia N²J_m is on M's diagonal, in every algorithm: the
/// CRBA's M gains exactly diag(d), RNEA adds d∘q̈, and ABA inverts that RNEA (on the
/// UR5, a tree of six joints, and the Pelican).
#[test]
fn the_reflected_inertia_is_on_the_diagonal_of_m_in_every_algorithm() {
    use gaintune::model::dynamics::{aba, mass_matrix, rnea};
    let ur5 = gaintune::model::urdf::model_from_urdf(
        include_str!("fixtures/ur5.urdf"),
        Some("tool0"),
        nalgebra::Vector3::new(0.0, 0.0, -9.81),
    )
    .expect("ur5");
    let pelican = gaintune::model::presets::Planar2r::PELICAN
        .model("pelican")
        .expect("preset");
    for model in [ur5, pelican] {
        let n = model.dof();
        let d: Vec<f64> = (0..n).map(|k| 0.05 * (k + 1) as f64).collect();
        let geared = model.with_armature(&d).expect("armature");
        let q: Vec<f64> = (0..n).map(|k| 0.3 + 0.4 * k as f64).collect();
        let qd: Vec<f64> = (0..n).map(|k| 0.5 - 0.3 * k as f64).collect();
        let qdd: Vec<f64> = (0..n).map(|k| -1.0 + 0.7 * k as f64).collect();
        let diff = mass_matrix(&geared, &q) - mass_matrix(&model, &q);
        for r in 0..n {
            for c in 0..n {
                let want = if r == c { d[r] } else { 0.0 };
                assert!((diff[(r, c)] - want).abs() < 1e-12, "M[{r},{c}]");
            }
        }
        let tau = rnea(&geared, &q, &qd, &qdd);
        let plain = rnea(&model, &q, &qd, &qdd);
        for k in 0..n {
            assert!(
                (tau[k] - plain[k] - d[k] * qdd[k]).abs() < 1e-10,
                "RNEA {k}"
            );
        }
        let back = aba(&geared, &q, &qd, tau.as_slice()).expect("M + D ≻ 0");
        for k in 0..n {
            assert!(
                (back[k] - qdd[k]).abs() < 1e-9,
                "ABA {k}: {} vs {}",
                back[k],
                qdd[k]
            );
        }
    }
}

/// `motors.rotor_inertia`: the bounds become those of M + D (λ_max{M} + max N²J_m,
/// the rest Weyl's or unchanged), so a large geared rotor (N = 50, J_m = 2e-3 kg m²:
/// D = 5 kg m²) makes the certified request of the first test fail (32)'s A > R₀;
/// and the simulated arm carries D: the PD's energy ½q̇ᵀ(M + D)q̇ + ½q̃ᵀBq̃, which
/// only a plant with D keeps monotone, never rises.
#[test]
fn the_rotors_inertia_enters_the_bounds_the_certificate_and_the_run() {
    use gaintune::execute::{Kind, execute};
    use gaintune::work::WorkLimit;
    let gains =
        r#"{"law": "pid_gravity_compensation", "kp": [40, 12], "kd": [0.3, 0.2], "ki": [2, 0.5]}"#;
    let doc = |json: &str| {
        let (o, p) = execute(Kind::Check, json, &WorkLimit::none()).expect("valid");
        o.to_json(&p)
    };
    let plain = doc(&pelican(gains, &format!(", {MOTORS}")));
    assert_eq!(plain["certified"], true);
    let rotor = MOTORS.replace("}", r#", "rotor_inertia": 2e-3}"#);
    let geared = doc(&pelican(gains, &format!(", {rotor}")));
    let (l0, l1) = (
        plain["bounds"]["lambda_max"].as_f64().expect("λ_max"),
        geared["bounds"]["lambda_max"].as_f64().expect("λ_max"),
    );
    assert!((l1 - l0 - 5.0).abs() < 1e-9, "λ_max {l0} → {l1}");
    let (m0, m1) = (
        plain["bounds"]["lambda_min"].as_f64().expect("λ_min"),
        geared["bounds"]["lambda_min"].as_f64().expect("λ_min"),
    );
    assert!((m1 - m0 - 5.0).abs() < 1e-9, "λ_min {m0} → {m1}");
    assert_eq!(plain["bounds"]["k_c"], geared["bounds"]["k_c"]);
    assert_eq!(
        geared["bounds"]["reflected_inertia"],
        serde_json::json!([5.0, 5.0])
    );
    assert!(plain["bounds"]["reflected_inertia"].is_null());
    assert_eq!(geared["certified"], false);
    assert!(
        geared["reasons"]
            .as_array()
            .expect("reasons")
            .iter()
            .any(|r| r == "arimoto.eq32_a_exceeds_r0"),
        "{}",
        geared["reasons"]
    );
    let pd = r#"{"law": "pd_gravity_compensation", "kp": [40, 12], "kd": [0.3, 0.2]}"#;
    let light = MOTORS.replace("}", r#", "rotor_inertia": 1e-4}"#);
    let run = simulate_json(&pelican(pd, &format!(", {light}, \"t_final\": 4")));
    assert_eq!(run.lyapunov_nonincreasing, Some(true), "{:?}", run.notes);
    let bare = simulate_json(&pelican(pd, &format!(", {MOTORS}, \"t_final\": 4")));
    // N²J_m = 0.25 kg m² on each joint slows the arm: the runs differ.
    let gap = run
        .trajectory
        .q
        .iter()
        .zip(&bare.trajectory.q)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
        .fold(0.0f64, f64::max);
    assert!(gap > 1e-3, "the rotor inertia changed nothing ({gap})");
}

/// The diagonal N²J_m neglects a carried rotor's coupling with its link, of relative
/// order 1/N (a review found λ_max{M + D} 0.46 against 0.59 on the Pelican at N = 1):
/// below a gear ratio of 10 a rotor inertia blocks the certificate.
#[test]
fn a_rotor_inertia_at_a_low_gear_ratio_is_not_certified() {
    let gains =
        r#"{"law": "pid_gravity_compensation", "kp": [40, 12], "kd": [4, 4], "ki": [2, 0.5]}"#;
    let motors = |n: f64| {
        format!(
            r#", "motors": {{"resistance": 2, "torque_constant": 0.05, "gear_ratio": {n}, "rotor_inertia": 1e-4}}"#
        )
    };
    let high = check_json(&pelican(gains, &motors(50.0)));
    assert!(high.certified, "{:?}", high.reasons);
    let low = check_json(&pelican(gains, &motors(5.0)));
    assert!(!low.certified);
    assert_eq!(low.reasons, ["arimoto.rotor_coupling"]);
}

/// Regression (probe): when no candidate met the aims, the tuner's objective was
/// index.max(1)·1e3 + overshoot + torque, flat in the index below 1 and blind to the
/// settling time, so Nelder–Mead walked from a grid point that settled in 3.24 s (of
/// 3) down to bandwidths near 0.8 rad/s that never settle. It now grows with how far
/// each aim is missed: the search ends among candidates that settle.
#[test]
fn the_tuner_searches_toward_the_aims_when_none_is_met() {
    use gaintune::contract::TuneOutcome;
    let request = r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pid_gravity_compensation"}, "q_d": [0.5, 0.4], "u_max": [150, 15], "motors": {"resistance": 2, "torque_constant": 0.05, "gear_ratio": 50, "rotor_inertia": 1e-4}}"#;
    let TuneOutcome::GravityCompensated(r) = common::tune_outcome(request) else {
        panic!("a gravity tune");
    };
    let candidates = &r.tuning.candidates;
    let best_grid = candidates[..15]
        .iter()
        .filter_map(|c| c.settling_time)
        .fold(f64::INFINITY, f64::min);
    assert!(best_grid.is_finite(), "some grid point settles");
    let last = candidates.last().expect("candidates");
    assert!(
        last.settling_time.is_some(),
        "the search ended at ω = {} that never settles",
        last.bandwidth
    );
    let searched: Vec<f64> = candidates[15..]
        .iter()
        .filter_map(|c| c.settling_time)
        .collect();
    assert!(
        searched.len() * 2 >= candidates.len() - 15,
        "most searched candidates settle"
    );
}
