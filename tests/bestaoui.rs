//! Bestaoui's decentralised regulators (issue #15): the paper's Sec. 6 study on the
//! Stanford arm's first three joints (`stanford_arm_3`: Corke's `Stanford` model with
//! the centre-of-mass offsets read in metres as the preset states; the paper's motion
//! with joint 3 shifted by 0.5 m into its travel, `study.rs`), and the claims of its
//! Sec. 6 that hold for this arm. The table is `cargo run --release --example
//! bestaoui_study`; the figures below were read off it (2026-12-18) and are asserted
//! with margins, not as golden values (the paper prints plots, not numbers).

use gaintune::laws::bestaoui::Variant;
use gaintune::laws::bestaoui::study::{Case, CaseResult, Study};
use gaintune::model::presets::stanford_arm_3;
use gaintune::sim::tracking::TrackingStatus;

fn run(variant: Variant, delta: f64, plant_mass: f64) -> CaseResult {
    let model = stanford_arm_3().expect("preset");
    let r = Study::default()
        .run(
            &model,
            Case {
                variant,
                delta,
                plant_mass,
            },
        )
        .expect("runs");
    assert_eq!(r.status, TrackingStatus::Finished, "{r:?}");
    r
}

/// Sec. 6: "the error becomes null at the end of the motion, with the PID regulator.
/// There is no overshooting nor oscillation." Holds: 0.5 s after t_f the PID's joint
/// error norm is below 1e-5 (PD keeps ~4e-3 from the mass error), and no joint passes
/// its target by more than 1.5e-3 (0.15 % of the 1 rad steps, 0.3 % of joint 3's
/// 0.5 m: the paper's "no overshoot"). "Nor oscillation" is not asserted here.
#[test]
fn the_pid_error_vanishes_at_the_end_of_the_motion_without_overshoot() {
    for mass in [2.0, 6.0] {
        let pid = run(Variant::Pid, 0.0025, mass);
        let pd = run(Variant::Pd, 0.0025, mass);
        assert!(pid.final_joint_error < 1e-5, "{pid:?}");
        assert!(
            pd.final_joint_error > 100.0 * pid.final_joint_error,
            "{pd:?} {pid:?}"
        );
        assert!(pid.overshoot < 1.5e-3, "{pid:?}");
        // "The results of the PID regulator are better than those of the PD."
        assert!(pid.max_joint_error < pd.max_joint_error);
        assert!(pid.integral_squared_error < pd.integral_squared_error);
    }
}

/// Sec. 6: "the difference between the error of the Δ = 0.0025 s and Δ = 0.010 s
/// cases is really negligible." Holds: the largest joint error differs by < 3 %.
#[test]
fn a_central_period_of_10_ms_tracks_as_well_as_2_5_ms() {
    for variant in [Variant::Pd, Variant::Pid] {
        for mass in [2.0, 6.0] {
            let fast = run(variant, 0.0025, mass);
            let slow = run(variant, 0.01, mass);
            let rel = (slow.max_joint_error - fast.max_joint_error).abs() / fast.max_joint_error;
            assert!(rel < 0.03, "{variant:?} {mass} kg: {rel}");
        }
    }
}

/// Sec. 6: Δ = 2 s ("the classical PD or PID regulator") is worse. With Δ longer than
/// the run, Γᵈ(0) and w(0) are held throughout: the start's gravity and its
/// acceleration feedforward q̈_d(0) = 7.5, through the deceleration too, so this is
/// the paper's reading rather than a PD without feedforward. Holds for both laws and
/// both masses by the largest error and by ∫‖e‖²: PD by 2.1–3.4×, PID by 1.15–3×.
#[test]
fn the_classical_regulator_with_a_2_s_period_is_worse() {
    for variant in [Variant::Pd, Variant::Pid] {
        for mass in [2.0, 6.0] {
            let fast = run(variant, 0.0025, mass);
            let classical = run(variant, 2.0, mass);
            let factor = if variant == Variant::Pd { 2.0 } else { 1.1 };
            assert!(
                classical.max_joint_error > factor * fast.max_joint_error,
                "{variant:?} {mass}: {} vs {}",
                classical.max_joint_error,
                fast.max_joint_error
            );
            assert!(classical.integral_squared_error > fast.integral_squared_error);
        }
    }
}

/// Sec. 6 (Figs. 4–7, joints 1 and 2): the linear law (17)–(19) approximates the
/// diagonal inertia terms well. Holds for joint 2 of this arm (within 2.8 % of its
/// value; the test allows 5 %). Does not hold for joint 1: A₁₁ carries
/// (q₃ + c)²sin²q₂-type terms that bend along the motion and starts small (q₂ = 0),
/// so three knots miss it by up to 41 % of its local value. The paper's Fig. 6 shows
/// a nearly straight A₁₁ for its arm; ours (Corke's parameters) is not.
#[test]
fn the_linear_inertia_law_fits_joint_2_but_not_joint_1() {
    let model = stanford_arm_3().expect("preset");
    let e = Study::default()
        .interpolation_error(&model, 400)
        .expect("computed");
    assert!(e[1] < 0.05, "{e:?}");
    assert!(e[0] > 0.3, "joint 1 is not well approximated: {e:?}");
}

/// The tip's forward kinematics (the Cartesian error norm uses it): on the Pelican,
/// a planar 2R arm with l₁ = l₂ = 0.26 m and its tip at the end of link 2, the tip's
/// distance from the first joint is √(l₁² + l₂² + 2l₁l₂cos q₂) whatever q₁, and it
/// moves on a plane.
#[test]
fn the_tip_position_of_a_planar_arm_matches_its_geometry() {
    let model = gaintune::model::presets::Planar2r::PELICAN
        .model("pelican")
        .expect("preset");
    let base = gaintune::model::dynamics::tip_position(&model, &[0.0, 0.0]);
    let (l1, l2) = (0.26f64, 0.26f64);
    assert!((base.norm() - (l1 + l2)).abs() < 1e-12, "{base:?}");
    for (q1, q2) in [(0.3, -1.2), (2.0, 0.7), (-1.0, 3.0)] {
        let p = gaintune::model::dynamics::tip_position(&model, &[q1, q2]);
        let r = (l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * f64::cos(q2)).sqrt();
        assert!((p.norm() - r).abs() < 1e-12, "{p:?} vs {r}");
    }
    let normal = base.cross(&gaintune::model::dynamics::tip_position(
        &model,
        &[0.7, 0.4],
    ));
    let p = gaintune::model::dynamics::tip_position(&model, &[-0.5, 1.9]);
    assert!(normal.dot(&p).abs() < 1e-12, "planar");
}

/// The pole's trade-off (Figs. 24–27; issue #15's tuner). On this arm the paper saw no
/// oscillation ("this is the case for the MA23 manipulator and not for the Stanford
/// arm"), and neither do we: with PID, Δ = 0.025 s and m₃ = 2 kg, both the RMS error
/// and the ripple the holds leave fall as |p| grows over [−80, −10], so the tuned
/// pole is the range's fast end.
#[test]
fn on_the_stanford_arm_a_faster_pole_is_better_and_the_tuner_finds_it() {
    let model = stanford_arm_3().expect("preset");
    let case = Case {
        variant: Variant::Pid,
        delta: 0.025,
        plant_mass: 2.0,
    };
    let t = Study::default()
        .tune_pole(&model, case, -80.0, -10.0, 8)
        .expect("runs")
        .expect("a range");
    for w in t.curve.windows(2) {
        assert!(w[0].rms_error < w[1].rms_error, "{:?}", t.curve);
        assert!(w[0].oscillation < w[1].oscillation, "{:?}", t.curve);
    }
    assert!(t.best.pole < -75.0, "{:?}", t.best);
}

// ------------------------------------------------------------- the contract (issue #15)

use gaintune::execute::{self, Kind, Outcome, Verdict};
use gaintune::work::WorkLimit;

fn answer(kind: Kind, body: &str) -> Result<Outcome, gaintune::InvalidInput> {
    execute::execute(kind, body, &WorkLimit::none()).map(|(o, _)| o)
}

const STANFORD: &str =
    r#""robot": {"preset": "stanford_arm_3"}, "q0": [0, 0, 0.5], "q_d": [1, 1, 1.0]"#;

/// The decentralised answer of an outcome (a test reads an answer by its type).
fn decentralised(o: &Outcome) -> &gaintune::outcome::DecentralisedResponse {
    o.downcast_ref().expect("a decentralised answer")
}

#[test]
fn tune_searches_the_pole_and_is_never_certified() {
    let body = format!(
        r#"{{{STANFORD}, "controller": {{"law": "decentralised_pid"}}, "pole_search": {{"range": [-60, -10], "grid": 6}}}}"#
    );
    let o = answer(Kind::Tune, &body).expect("valid");
    assert_eq!(o.verdict(), Verdict::NotCertified);
    let d = decentralised(&o);
    assert!(d.reasons.contains(&"bestaoui.no_certificate".to_string()));
    let t = d.pole_tuning.as_ref().expect("a search");
    assert_eq!(t.curve.len(), 6);
    assert_eq!(d.gains.pole, t.best.pole);
    let v = d.verification.as_ref().expect("a run at the chosen pole");
    assert!(v.passed, "{v:?}");
    // The schedule's gains are p-scaled inertias: K_v/M = −3p for PID.
    let m0 = &d.gains.schedule.start;
    for (kv, m) in d.gains.kv[0].iter().zip(m0) {
        assert!((kv / m + 3.0 * d.gains.pole).abs() < 1e-9);
    }
    let json = o.to_json(
        &execute::parse(Kind::Tune, &body)
            .expect("parses")
            .provenance,
    );
    assert_eq!(json["mode"], "tune");
    assert_eq!(json["certified"], false);
    assert!(json["input_sha256"].is_string());
}

/// With the exact model the torque is mostly feedforward (gravity and the motion);
/// joint 2's peak grows from 34.7 N m at p = −10 to 41.9 N m at p = −80, so a 38 N m
/// limit rules the fast poles out.
#[test]
fn a_torque_limit_slows_the_chosen_pole() {
    let free = format!(
        r#"{{{STANFORD}, "controller": {{"law": "decentralised_pd"}}, "pole_search": {{"range": [-80, -10], "grid": 8}}}}"#
    );
    let limited = format!(
        r#"{{{STANFORD}, "controller": {{"law": "decentralised_pd"}}, "pole_search": {{"range": [-80, -10], "grid": 8}}, "u_max": [30, 38, 60]}}"#
    );
    let pole = |body: &str| {
        let o = answer(Kind::Tune, body).expect("valid");
        let d = decentralised(&o);
        (d.gains.pole, d.verification.clone().expect("run"))
    };
    let (p_free, _) = pole(&free);
    let (p_lim, run) = pole(&limited);
    assert!(p_lim > p_free, "{p_lim} vs {p_free}");
    assert!(!run.torque_limit_exceeded, "{run:?}");
    assert!(
        run.peak_torque
            .iter()
            .zip([30.0, 38.0, 60.0])
            .all(|(p, l)| *p <= l)
    );
}

#[test]
fn check_reports_the_computable_quantities_and_simulate_tracks() {
    let body =
        format!(r#"{{{STANFORD}, "controller": {{"law": "decentralised_pd", "pole": -30}}}}"#);
    let o = answer(Kind::Check, &body).expect("valid");
    let d = decentralised(&o);
    assert!(d.verification.is_none());
    assert!(d.stability.schedule_positive && d.stability.sigma_min > 0.0);
    assert_eq!(d.stability.mu, 60.0);
    assert!(!d.stability.not_checked.is_empty());
    let body = format!(
        r#"{{{STANFORD}, "controller": {{"law": "decentralised_pid", "pole": -30, "delta": 0.025}}, "plant": {{"payload_mass": 1.5}}}}"#
    );
    let o = answer(Kind::Simulate, &body).expect("valid");
    assert_eq!(o.verdict(), Verdict::Settled);
    let v = decentralised(&o).verification.clone().expect("run");
    assert_eq!(v.plant_payload, 1.5);
    assert!(v.final_joint_error < 1e-4, "{v:?}");
    assert_eq!(v.updates as f64, ((d.motion.arrival + 1.0) / 0.025).ceil());
}

#[test]
fn bad_decentralised_requests_name_their_fields() {
    let cases = [
        (
            Kind::Check,
            r#"{"robot": {"bounds": {"dof": 3, "lambda_max": 5, "k_c": 1, "k_g": 50}}, "controller": {"law": "decentralised_pd", "pole": -30}, "q_d": [1, 1, 1]}"#.to_string(),
            "/robot/bounds",
        ),
        (Kind::Check, format!(r#"{{{STANFORD}, "controller": {{"law": "decentralised_pd"}}}}"#), "/controller/pole"),
        (Kind::Simulate, format!(r#"{{{STANFORD}, "controller": {{"law": "decentralised_pd", "pole": 30}}}}"#), "/controller/pole"),
        (Kind::Check, format!(r#"{{{STANFORD}, "controller": {{"law": "decentralised_pd", "pole": -30, "kd": 5}}}}"#), "/controller/kd"),
        (Kind::Simulate, format!(r#"{{{STANFORD}, "controller": {{"law": "decentralised_pd", "pole": -30}}, "integrator": {{"dt": 0.05}}}}"#), "/integrator/dt"),
        (Kind::Check, format!(r#"{{{STANFORD}, "controller": {{"law": "decentralised_pd", "pole": -30}}, "pole_search": {{}}}}"#), "/pole_search"),
        (Kind::Tune, format!(r#"{{{STANFORD}, "controller": {{"law": "decentralised_pd"}}, "pole_search": {{"range": [-5, -80]}}}}"#), "/pole_search/range"),
        (Kind::Tune, format!(r#"{{{STANFORD}, "controller": {{"law": "decentralised_pd"}}, "motion": {{"v_max": [1, 0, 1]}}}}"#), "/motion/v_max/1"),
        (
            Kind::Check,
            r#"{"robot": {"preset": "stanford_arm_3"}, "controller": {"law": "decentralised_pd", "pole": -30}, "q_d": [1, 1, 0.0]}"#.to_string(),
            "/q_d/2",
        ),
        // The other laws refuse the decentralised fields.
        (
            Kind::Tune,
            r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}}, "controller": {"kp": 500, "delta": 0.01}, "q_d": [0.7, 1.0]}"#.to_string(),
            "/controller/delta",
        ),
        (
            Kind::Check,
            r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}}, "controller": {"kp": 500, "kd": 40, "ki": 900}, "q_d": [0.7, 1.0], "motion": {}}"#.to_string(),
            "/motion",
        ),
    ];
    for (kind, body, pointer) in cases {
        let e = answer(kind, &body).expect_err(pointer);
        assert!(
            e.errors.iter().any(|f| f.pointer == pointer),
            "{pointer}: {e}"
        );
    }
}

#[test]
fn a_batch_job_of_a_decentralised_law_is_reported() {
    let dir = std::env::temp_dir().join(format!("gaintune-bestaoui-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("stanford.json");
    std::fs::write(
        &file,
        format!(r#"{{"kind": "simulate", {STANFORD}, "controller": {{"law": "decentralised_pd", "pole": -30}}}}"#),
    )
    .expect("write");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_gaintune"))
        .args(["batch", dir.to_str().expect("utf-8"), "--out", "-"])
        .output()
        .expect("runs");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let job = &report["jobs"][0];
    assert_eq!(job["kind"], "simulate", "{report}");
    assert_eq!(job["status"], "settled", "{report}");
    assert!(job["gains"]["pole"].as_f64().is_some(), "{report}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// An identity the law must meet whatever the motion: with the exact model and the
/// discrete level refreshed every RK4 step, the computed torque cancels the dynamics
/// and the PID's error obeys (s − p)³ from zero initial error, so it stays near zero
/// and ends at zero. Seeded motions inside the Stanford arm's joint limits.
#[test]
fn on_the_exact_model_any_motion_is_tracked_to_zero() {
    use gaintune::laws::bestaoui::DecentralisedRegulator;
    use gaintune::sim::observers::ErrorNorms;
    use gaintune::sim::reference::{PointToPoint, Reference};
    use gaintune::sim::tracking::{TrackingSettings, simulate_tracking};
    let model = stanford_arm_3().expect("preset");
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..12 {
        let q0 = [2.0 * next() - 1.0, 2.0 * next() - 1.0, 0.4 + 0.8 * next()];
        let qf = [2.0 * next() - 1.0, 2.0 * next() - 1.0, 0.4 + 0.8 * next()];
        let pole = -10.0 - 60.0 * next();
        let motion = PointToPoint::new(&q0, &qf, &[3.0; 3], &[6.0; 3]).expect("plans");
        let mut c = DecentralisedRegulator::new(Variant::Pid, pole, 0.001, &model, &motion);
        let mut norms = ErrorNorms::new(None, &q0, &qf, motion.arrival());
        let settings = TrackingSettings {
            t_final: motion.arrival() + 0.5,
            dt: 0.001,
            max_steps: 10_000_000,
            limit: WorkLimit::none(),
            viscous: Vec::new(),
            coulomb: Vec::new(),
        };
        let run = simulate_tracking(&model, &mut c, &q0, &settings, &mut [&mut norms]);
        assert_eq!(run.status, TrackingStatus::Finished);
        // The held feedforward lags by at most one step: errors of order δ²·q̈.
        assert!(
            norms.max_joint() < 1e-3,
            "{q0:?} → {qf:?}, p {pole}: {}",
            norms.max_joint()
        );
        assert!(
            norms.final_joint() < 1e-5,
            "{q0:?} → {qf:?}, p {pole}: {}",
            norms.final_joint()
        );
    }
}

/// The optional search of the largest Δ (issue #15), tuned for an arm that carries
/// 2 kg more than the controller's model. On tracking error alone (w = 0) the PID
/// keeps its RMS error within 10 % up to a hold of at least 10 ms (here 25 ms): the
/// paper's "Δ = 0.01 s is as good as 0.0025 s". With the oscillation counted (w = 1),
/// the sawtooth each hold leaves (the paper's "oscillation ... at the sample
/// frequency") costs more, and a shorter or equal hold is kept.
#[test]
fn tune_can_pick_the_largest_hold_that_keeps_the_cost() {
    let search = |w: f64| {
        let body = format!(
            r#"{{{STANFORD}, "controller": {{"law": "decentralised_pid", "pole": -30}}, "plant": {{"payload_mass": 2}}, "pole_search": {{"delta_tolerance": 0.1, "oscillation_weight": {w}}}}}"#
        );
        let o = answer(Kind::Tune, &body).expect("valid");
        let d = decentralised(&o);
        let s = d.delta_search.clone().expect("a Δ search");
        assert_eq!(d.gains.delta, s.chosen);
        assert_eq!(d.verification.as_ref().map(|v| v.plant_payload), Some(2.0));
        s
    };
    let s = search(0.0);
    assert!(s.costs.len() >= 5, "{s:?}");
    assert!(s.chosen >= 0.01, "{s:?}");
    let base = s.costs[0][1];
    let chosen = s.costs.iter().find(|c| c[0] == s.chosen).expect("tried")[1];
    assert!(chosen <= 1.1 * base, "{s:?}");
    // Some longer hold was rejected: the tolerance bites.
    assert!(
        s.costs.iter().any(|c| c[0] > s.chosen && c[1] > 1.1 * base),
        "{s:?}"
    );
    let rippled = search(1.0);
    assert!(
        rippled.chosen <= s.chosen && rippled.chosen >= 0.005,
        "{rippled:?}"
    );
    let e = answer(
        Kind::Tune,
        &format!(
            r#"{{{STANFORD}, "controller": {{"law": "decentralised_pid"}}, "pole_search": {{"delta_tolerance": -1}}}}"#
        ),
    )
    .expect_err("refused");
    assert!(
        e.errors
            .iter()
            .any(|f| f.pointer == "/pole_search/delta_tolerance")
    );
}
