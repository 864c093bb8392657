//! Arimoto–Miyazaki Sec. 2 under a disturbance (issue #16): the point of the integral
//! term, and the certificate that covers a bias, friction and a payload error,
//! tried against the simulation from inside its stated domain.

mod common;

use common::check_json;
use gaintune::{commands, contract};

fn simulate_json(json: &str) -> gaintune::sim::SimulationReport {
    let raw = contract::parse_request(json).expect("request parses");
    let problem = contract::simulate_problem(&raw).expect("request is valid");
    commands::simulate(&problem).expect("runs")
}

const Q_D: &str = r#""q_d": [0.5, 0.4]"#;

fn request(law_gains: &str, extra: &str) -> String {
    request_on(r#"{"preset": "pelican"}"#, law_gains, extra)
}

fn request_on(robot: &str, law_gains: &str, extra: &str) -> String {
    format!(r#"{{"robot": {robot}, "controller": {law_gains}, {Q_D}{extra}}}"#)
}

/// The Pelican with bounds that hold for payloads up to 0.5 kg (nominal 0): a
/// simulated plant must carry a payload its bounds cover.
const PELICAN_TO_HALF_KG: &str =
    r#"{"preset": "pelican", "payload": {"mass": 0, "range": [0, 0.5]}}"#;

const PD: &str = r#"{"law": "pd_gravity_compensation", "kp": [80, 20], "kd": [10, 5]}"#;
/// Certified without a disturbance: λ_m{A} = 5 gives α ≤ 0.859 by (34), and
/// B > A + 2α⁻¹C holds from α > 0.571 (joint 1).
const PID: &str =
    r#"{"law": "pid_gravity_compensation", "kp": [80, 20], "kd": [10, 5], "ki": [20, 4]}"#;

/// Sec. 2: a constant bias d moves PD's equilibrium to B q̃ = −d (an offset), and the
/// PID's integral removes it (η → −C⁻¹d). The offset is the equilibrium's exactly.
#[test]
fn a_bias_leaves_the_pd_offset_that_the_integral_removes() {
    let bias = [0.8, -0.3];
    let extra = format!(
        r#", "disturbance": {{"bias": [{}, {}]}}, "t_final": 30"#,
        bias[0], bias[1]
    );
    let pd = simulate_json(&request(PD, &extra));
    for (i, (b, kp)) in bias.iter().zip([80.0, 20.0]).enumerate() {
        let expected: f64 = -b / kp;
        let got: f64 = pd.metrics.final_error[i];
        assert!(
            (got - expected).abs() < 1e-3 * expected.abs(),
            "joint {i}: PD offset {got}, equilibrium −d/B = {expected}"
        );
    }
    let pid = simulate_json(&request(PID, &extra));
    assert_eq!(pid.status, gaintune::sim::Status::Settled);
    for (i, e) in pid.metrics.final_error.iter().enumerate() {
        assert!(e.abs() < 1e-4, "joint {i}: PID final error {e}");
    }
    // The PID's certificate covers the bias; its Lyapunov function (29), in ξ = η +
    // C⁻¹d, never rises along the run. PD's is withheld, saying why.
    assert_eq!(pid.lyapunov_nonincreasing, Some(true), "{:?}", pid.notes);
    let pid_cert = check_json(&request(PID, &extra.replace(r#", "t_final": 30"#, "")));
    assert!(pid_cert.certified, "{:?}", pid_cert.reasons);
    let pd_cert = check_json(&request(PD, &extra.replace(r#", "t_final": 30"#, "")));
    assert!(
        pd_cert
            .reasons
            .iter()
            .any(|r| r == "arimoto.pd_disturbance"),
        "{:?}",
        pd_cert.reasons
    );
}

/// Viscous friction only dissipates: PD stays certified and settles on target.
#[test]
fn friction_alone_keeps_the_pd_certificate() {
    let r = check_json(&request(PD, ""));
    assert!(r.certified);
    let sim = simulate_json(&request(
        PD,
        r#", "friction": {"viscous": [0.5, 0.2]}, "t_final": 20"#,
    ));
    assert_eq!(sim.status, gaintune::sim::Status::Settled);
    assert_eq!(sim.lyapunov_nonincreasing, Some(true), "{:?}", sim.notes);
}

/// Try to break the certificate from inside its domain: certified PIDs under a bias,
/// viscous friction and a simulated payload other than the nominal one, started at
/// the edges of what they certify. Every run must settle with W nonincreasing.
#[test]
fn certified_pids_under_a_disturbance_hold_in_simulation() {
    let cases = [
        (r#", "disturbance": {"bias": [2.0, 0.5]}"#, "[0, 0]"),
        (
            r#", "disturbance": {"bias": [-1.5, 0.7]}, "friction": {"viscous": [1.0, 0.3]}"#,
            "[1.2, -0.8]",
        ),
        (r#", "plant": {"payload_mass": 0.5}"#, "[-0.6, 1.0]"),
        (
            r#", "plant": {"payload_mass": 0.3}, "disturbance": {"bias": [0.5, 0.5]}"#,
            "[1.5, 1.5]",
        ),
        // Coulomb friction is not covered by the PID's theorem (issue #27:
        // `arimoto.coulomb_friction`, tests/urdf_as_shipped.rs); viscous alone is.
        (r#", "friction": {"viscous": [0.2, 0.1]}"#, "[-0.3, 1.6]"),
    ];
    for (extra, q0) in cases {
        let json = request_on(
            PELICAN_TO_HALF_KG,
            PID,
            &format!(r#"{extra}, "q0": {q0}, "t_final": 40"#),
        );
        // The certificate of exactly this request (simulate's own, which sees the
        // plant's payload and friction) must stand before the run is a test of it.
        let sim = simulate_json(&json);
        assert_eq!(
            sim.status,
            gaintune::sim::Status::Settled,
            "{extra}: {:?}",
            sim.notes
        );
        assert_eq!(
            sim.lyapunov_nonincreasing,
            Some(true),
            "{extra} from {q0}: {:?} {:?}",
            sim.lyapunov.as_ref().map(|l| l.largest_increase),
            sim.notes
        );
    }
}

/// Contract: the field is the gravity-compensated laws' only, and its values are
/// checked where they are.
#[test]
fn the_disturbance_field_is_validated_by_pointer() {
    let kasac = r#"{"robot": {"preset": "pelican"}, "controller": {"kp": 500, "kd": 37.4, "ki": 921.4}, "q_d": [0.5, 0.4], "disturbance": {"k1": 1}}"#;
    let raw = contract::parse_request(kasac).expect("parses");
    let err = contract::check_problem(&raw).expect_err("refused");
    assert!(err.to_string().contains("/disturbance"), "{err}");
    for (bad, pointer) in [
        (r#"{"k1": -1}"#, "/disturbance/k1"),
        (r#"{"k2": -0.5}"#, "/disturbance/k2"),
        (r#"{"bias": [1, 2, 3]}"#, "/disturbance/bias"),
    ] {
        let json = request(PID, &format!(r#", "disturbance": {bad}"#));
        let raw = contract::parse_request(&json).expect("parses");
        let err = contract::check_problem(&raw).expect_err("refused");
        assert!(err.to_string().contains(pointer), "{bad}: {err}");
    }
    let raw = contract::parse_request(&request(PID, r#", "disturbance": {"bias": [1e400, 0]}"#));
    assert!(raw.is_err(), "a non-finite bias is refused at parse");
}

/// Each new condition fails where its derivation says it must, naming itself: a k₂
/// whose k₂λ_max{M} exceeds ½λ_m{A} (`arimoto.disturbance_damping`), and a payload
/// range whose k₁ = |Δm|·L_γ is beyond what these gains absorb at any α of (32)–(34)
/// (`arimoto.disturbance_alpha`); the same gains hold for a range a third as wide.
#[test]
fn each_disturbance_condition_fails_where_its_bound_says() {
    let conditions = |json: &str| {
        let r = check_json(json);
        (
            r.certified,
            r.reasons.clone(),
            r.conditions
                .iter()
                .map(|c| (c.id.to_string(), c.holds))
                .collect::<Vec<_>>(),
        )
    };
    let held = |c: &[(String, bool)], id: &str| c.iter().find(|(i, _)| i == id).map(|(_, h)| *h);
    let (ok, reasons, c) = conditions(&request(PID, r#", "disturbance": {"k2": 100}"#));
    assert!(!ok);
    assert!(
        reasons.iter().any(|r| r == "arimoto.disturbance_damping"),
        "{reasons:?}"
    );
    assert_eq!(held(&c, "arimoto.disturbance_damping"), Some(false));
    let (ok, _, c) = conditions(&request(PID, r#", "disturbance": {"k2": 0.5}"#));
    assert!(ok, "{c:?}");
    assert_eq!(held(&c, "arimoto.disturbance_damping"), Some(true));
    let wide = r#"{"robot": {"preset": "pelican", "payload": {"mass": 0, "range": [0, 1]}}, "controller": GAINS, "q_d": [0.5, 0.4]}"#;
    let (ok, reasons, c) = conditions(&wide.replace("GAINS", PID));
    assert!(!ok);
    assert!(
        reasons.iter().any(|r| r == "arimoto.disturbance_alpha"),
        "{reasons:?}"
    );
    assert_eq!(held(&c, "arimoto.disturbance_alpha"), Some(false));
    let narrow = wide.replace("[0, 1]", "[0, 0.3]");
    let (ok, _, c) = conditions(&narrow.replace("GAINS", PID));
    assert!(ok, "{c:?}");
    assert_eq!(held(&c, "arimoto.disturbance_alpha"), Some(true));
}

/// A seeded sweep that tries to break the certificate: random gains, biases,
/// friction, simulated payloads and starts. Whenever the request's own certificate
/// stands (simulate reports W only then), W (29) in ξ = η + C⁻¹d must never rise and
/// the run must not diverge; enough of the draws must be certified for the sweep to
/// test something.
#[test]
fn random_certified_disturbed_pids_never_raise_their_lyapunov_function() {
    let mut seed = 0x5eed_u64;
    let mut unit = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut certified = 0;
    for case in 0..60 {
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * unit();
        let (kp, kd) = (
            [u(40.0, 150.0), u(10.0, 40.0)],
            [u(4.0, 20.0), u(2.0, 10.0)],
        );
        let ki = [u(0.5, 0.3 * kp[0]), u(0.5, 0.3 * kp[1])];
        let bias = [u(-2.0, 2.0), u(-1.0, 1.0)];
        let viscous = [u(0.0, 0.5), u(0.0, 0.3)];
        let payload = u(0.0, 0.4);
        let q0 = [u(-1.5, 2.5), u(-1.5, 2.5)];
        let json = format!(
            r#"{{"robot": {PELICAN_TO_HALF_KG}, "controller": {{"law": "pid_gravity_compensation", "kp": {kp:?}, "kd": {kd:?}, "ki": {ki:?}}}, {Q_D}, "q0": {q0:?}, "disturbance": {{"bias": {bias:?}}}, "friction": {{"viscous": {viscous:?}}}, "plant": {{"payload_mass": {payload}}}, "t_final": 15}}"#
        );
        let sim = simulate_json(&json);
        if let Some(nonincreasing) = sim.lyapunov_nonincreasing {
            certified += 1;
            assert!(
                nonincreasing,
                "case {case}: W rose by {:?}: {json}",
                sim.lyapunov.as_ref().map(|l| l.largest_increase)
            );
            assert_ne!(
                sim.status,
                gaintune::sim::Status::Diverged,
                "case {case}: {json}"
            );
        }
    }
    assert!(
        certified >= 10,
        "only {certified} of 60 draws were certified"
    );
}

/// Regression (issue #16): the gravity tuner simulated its candidates without the
/// request's bias, so the settling time it chose by was not the verification's (which
/// applies it). The chosen candidate's settling time is the verification's now, and
/// it is the bias's: the integral takes seconds to learn 2 N m, where the same arm
/// without a bias settles in 0.2 s.
#[test]
fn the_tuners_candidates_are_simulated_with_the_bias() {
    let json = r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pid_gravity_compensation"}, "q_d": [0.5, 0.4], "u_max": [150, 15], "disturbance": {"bias": [2, 0.6]}}"#;
    let contract::TuneOutcome::GravityCompensated(r) = common::tune_outcome(json) else {
        panic!("a gravity-compensated response");
    };
    let chosen = r.tuning.chosen.expect("a certified choice");
    let candidate = r.tuning.candidates[chosen].settling_time.expect("settles");
    let v = r.verification.as_ref().expect("verified");
    let verified = v
        .metrics
        .settling_time
        .iter()
        .map(|t| t.expect("settles"))
        .fold(0.0, f64::max);
    assert!(
        (candidate - verified).abs() <= 0.01 * verified,
        "candidate {candidate} s, verification {verified} s"
    );
    assert!(v.passed && verified > 1.0, "{verified} s");
}

/// Regression (cold review of issue #16): the start check followed the printed sign
/// of (26), ξ = η − C⁻¹d, where the plant's −f makes ξ = η + C⁻¹d, so W(x(0))
/// lacked 2e₀ᵀd. With a bias along the start's error the old check certified this
/// start (W₀ 30.98 against ½c(α)π² = 31.37; the true W₀ is 171.4), and the run
/// leaves ‖θ − θ₀‖ < π. The check refuses it now, and the simulation shows it was
/// right to.
#[test]
fn a_start_certified_with_the_printed_sign_of_26_left_the_domain() {
    let case = r#"{"robot": {"preset": "pelican", "bounds_options": {"domain": "full_turn"}}, "controller": {"law": "pid_gravity_compensation", "kp": [30, 10], "kd": [1, 1], "ki": [4, 1]}, "q_d": [0, 0], "q0": [1.8, 0], "disturbance": {"bias": [39, 0]}"#;
    let r = check_json(&format!("{case}}}"));
    assert!(!r.certified);
    assert_eq!(
        r.reasons,
        ["arimoto.initial_state_in_domain"],
        "{:?}",
        r.reasons
    );
    let start = r
        .conditions
        .iter()
        .find(|c| c.id == "arimoto.initial_state_in_domain")
        .expect("the start condition");
    // W(x(0)) ≥ ½e₀ᵀBe₀ + e₀ᵀd = ½·30·1.8² + 1.8·39 = 118.8 (+ ½α dᵀC⁻¹d > 0).
    assert!(start.rhs > 118.8, "W(x(0)) = {}", start.rhs);
    let sim = simulate_json(&format!(r#"{case}, "t_final": 2}}"#));
    let farthest = sim
        .trajectory
        .q
        .iter()
        .map(|q| q[0].hypot(q[1]))
        .fold(0.0, f64::max);
    assert!(farthest > std::f64::consts::PI, "‖e‖ reached {farthest}");
    // On the motion's box (the default from a given q0 since issue #28 took the
    // disturbance through the box's argument) the same start is refused too: its
    // sublevel set, W(x(0)) with ξ(0) = C⁻¹d, does not fit any box of half-width π.
    let boxed = check_json(&format!(
        "{}}}",
        case.replace(r#", "bounds_options": {"domain": "full_turn"}"#, "")
    ));
    assert!(!boxed.certified);
    assert_eq!(
        boxed.reasons,
        ["arimoto.sublevel_set_in_region"],
        "{:?}",
        boxed.reasons
    );
}

/// The start value the certificate uses is the simulated W (29) at t = 0 (same α):
/// W(x(0)) = ½(e₀ᵀBe₀ + 2e₀ᵀd + α·dᵀC⁻¹d), here with e₀ᵀd > 0 so that the cross
/// term's sign matters.
#[test]
fn the_start_value_is_the_simulated_lyapunov_function_at_zero() {
    let (kp, ki, bias, q0) = ([80.0, 20.0], [20.0, 4.0], [1.5, 0.6], [1.3, 1.1]);
    let json = request(
        PID,
        &format!(r#", "q0": {q0:?}, "disturbance": {{"bias": {bias:?}}}, "t_final": 1"#),
    );
    let sim = simulate_json(&json);
    let l = sim.lyapunov.as_ref().expect("certified: W evaluated");
    let e0 = [q0[0] - 0.5, q0[1] - 0.4];
    let w0: f64 = (0..2)
        .map(|i| {
            0.5 * (kp[i] * e0[i] * e0[i]
                + 2.0 * e0[i] * bias[i]
                + l.alpha * bias[i] * bias[i] / ki[i])
        })
        .sum();
    assert!(
        (l.initial - w0).abs() < 1e-9 * w0,
        "simulated {} against {w0}",
        l.initial
    );
}

/// A simulated plant whose payload lies outside the range the bounds hold for is not
/// what the certificate covers (review of issue #16): the run says so, and evaluates
/// no Lyapunov function.
#[test]
fn a_plant_payload_outside_the_bounds_range_withholds_the_certificate() {
    let sim = simulate_json(&request(
        PID,
        r#", "plant": {"payload_mass": 0.5}, "t_final": 2"#,
    ));
    assert_eq!(sim.lyapunov_nonincreasing, None);
    assert!(
        sim.notes
            .iter()
            .any(|n| n.contains("model.plant_payload_outside_bounds")),
        "{:?}",
        sim.notes
    );
    let inside = simulate_json(&request_on(
        PELICAN_TO_HALF_KG,
        PID,
        r#", "plant": {"payload_mass": 0.5}, "t_final": 2"#,
    ));
    assert_eq!(
        inside.lyapunov_nonincreasing,
        Some(true),
        "{:?}",
        inside.notes
    );
}

/// Regression (issue #31's falsification under a payload range): a simulated plant
/// at the nominal payload of a model with a payload range was judged as inexactly
/// compensated (`arimoto.payload_range_inexact_compensation`), for the range's sake,
/// and its run evaluated no Lyapunov function. The run's certificate is for its own
/// plant: at the nominal payload the compensation is exact, PD and PID alike.
#[test]
fn simulating_the_nominal_plant_of_a_payload_range_keeps_its_certificate() {
    for law in [PD, PID] {
        let sim = simulate_json(&request_on(
            PELICAN_TO_HALF_KG,
            law,
            r#", "plant": {"payload_mass": 0}, "t_final": 2"#,
        ));
        assert!(
            !sim.notes
                .iter()
                .any(|n| n.contains("payload_range_inexact_compensation")),
            "{law}: {:?}",
            sim.notes
        );
        assert_eq!(
            sim.lyapunov_nonincreasing,
            Some(true),
            "{law}: {:?}",
            sim.notes
        );
    }
    // Another payload in the range is a payload error: the PD is withheld for it
    // (its offset), as before.
    let pd = simulate_json(&request_on(
        PELICAN_TO_HALF_KG,
        PD,
        r#", "plant": {"payload_mass": 0.4}, "t_final": 2"#,
    ));
    assert_eq!(pd.lyapunov_nonincreasing, None, "{:?}", pd.notes);
}
