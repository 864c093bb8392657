//! Closed-loop simulation against SciPy (fixtures from
//! tests/fixtures/generate_scipy_sim.py: solve_ivp DOP853, rtol 1e-10, atol 1e-12,
//! SciPy 1.17.1), RK4's order, the performance bound and the Lyapunov function on the
//! Kasac-consistent arm, and divergence as a result.

use std::time::Duration;

use gaintune::gains::Saturation;
use gaintune::laws::arimoto::{GravityCompensatedGains, Pd, Pid};
use gaintune::laws::kasac::SaturatedPidGains;
use gaintune::model::Model;
use gaintune::model::presets::Planar2r;
use gaintune::sim::{Method, SimProblem, Status, check_rk4_step, simulate};

mod common;

const FIXTURES: &str = include_str!("fixtures/scipy_sim_fixtures.json");
const Q_D: [f64; 2] = [std::f64::consts::FRAC_PI_4, std::f64::consts::FRAC_PI_3];

fn arm(name: &str) -> Model {
    match name {
        "pelican" => Planar2r::PELICAN.model("pelican"),
        _ => Planar2r::KASAC_2R.model("kasac_2r"),
    }
    .expect("preset")
}

fn kasac_problem(
    model: Model,
    kp: f64,
    kp_bar: f64,
    kd: f64,
    ki: f64,
    method: Method,
) -> SimProblem {
    SimProblem {
        plant: model.clone(),
        closed_form: None,
        controller_model: model,
        law: std::sync::Arc::new(SaturatedPidGains {
            kp: vec![kp; 2],
            kp_bar: vec![kp_bar; 2],
            sigma_p: 0.5,
            saturation: Saturation::new(0.5).expect("s_max"),
            kd: vec![kd; 2],
            ki: vec![ki; 2],
        }),
        saturation: Saturation::new(0.5).expect("s_max"),
        q_d: Q_D.to_vec(),
        q0: vec![0.0; 2],
        tau: 0.01,
        u_max: None,
        viscous: vec![0.0; 2],
        coulomb: vec![0.0; 2],
        bias: Vec::new(),
        motors: None,
        controller_rate: None,
        t_final: 2.0,
        method,
        samples: 41,
        performance_bound: None,
        alpha: None,
        max_steps: 5_000_000,
        time_limit: Duration::from_secs(60),
        limit: gaintune::work::WorkLimit::none(),
    }
}

/// The problem of one SciPy fixture case (its arm and gains) under `method`.
fn fixture_problem(c: &serde_json::Value, method: Method) -> SimProblem {
    let f = |k: &str| c[k].as_f64().expect("number");
    kasac_problem(
        arm(c["arm"].as_str().expect("arm")),
        f("kp"),
        f("kp_bar"),
        f("kd"),
        f("ki"),
        method,
    )
}

#[test]
fn dopri5_matches_scipy_dop853_on_both_arms_and_both_gain_sets() {
    let doc: serde_json::Value = serde_json::from_str(FIXTURES).expect("fixture JSON");
    let cases = doc["cases"].as_array().expect("cases");
    assert_eq!(cases.len(), 4);
    for c in cases {
        let f = |k: &str| c[k].as_f64().expect("number");
        let p = kasac_problem(
            arm(c["arm"].as_str().expect("arm")),
            f("kp"),
            f("kp_bar"),
            f("kd"),
            f("ki"),
            Method::Dopri5 {
                rtol: 1e-10,
                atol: 1e-12,
            },
        );
        let r = simulate(&p).expect("runs");
        assert_eq!(r.trajectory.t.len(), 41);
        let mut worst: f64 = 0.0;
        for (ours, theirs) in r.trajectory.q.iter().zip(c["q"].as_array().expect("q")) {
            for (a, b) in ours.iter().zip(theirs.as_array().expect("row")) {
                worst = worst.max((a - b.as_f64().expect("number")).abs());
            }
        }
        let label = format!("{} {}", c["arm"], c["gains"]);
        assert!(worst < 1e-6, "{label}: trajectory differs by {worst} rad");
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        assert!(
            rel(r.metrics.i1, f("i1")) < 1e-6,
            "{label}: i1 {} vs {}",
            r.metrics.i1,
            f("i1")
        );
        assert!(
            rel(r.metrics.i2, f("i2")) < 1e-6,
            "{label}: i2 {} vs {}",
            r.metrics.i2,
            f("i2")
        );
    }
}

/// Settling times are located on the dense output, not read off the output grid
/// (here 50 ms apart) or the step ends: within 1 ms of SciPy's, which are found by
/// brentq on DOP853's dense output (tests/fixtures/generate_scipy_sim.py,
/// `settling_times`). Regression: they were quantised to the grid (1.032 s against
/// 1.0396 s, issue #12).
#[test]
fn settling_times_are_located_to_a_millisecond_on_the_dense_output() {
    let doc: serde_json::Value = serde_json::from_str(FIXTURES).expect("fixture JSON");
    for c in doc["cases"].as_array().expect("cases") {
        // The located time is as good as the trajectory: 10 µs at SciPy's own
        // tolerance; within 1 ms (the scan) at looser ones.
        for (method, within) in [
            (
                Method::Dopri5 {
                    rtol: 1e-10,
                    atol: 1e-12,
                },
                1e-5,
            ),
            (
                Method::Dopri5 {
                    rtol: 1e-6,
                    atol: 1e-9,
                },
                1e-3,
            ),
            (Method::Rk4 { dt: 2e-4 }, 1e-3),
        ] {
            let r = simulate(&fixture_problem(c, method)).expect("runs");
            let theirs = c["settling_time"].as_array().expect("settling_time");
            for (i, t) in theirs.iter().enumerate() {
                let t = t.as_f64().expect("number");
                let ours = r.metrics.settling_time[i].expect("settles");
                assert!(
                    (ours - t).abs() < within,
                    "{} {} joint {i} ({method:?}): {ours} s vs SciPy {t} s",
                    c["arm"],
                    c["gains"]
                );
            }
        }
    }
}

#[test]
fn rk4_converges_at_fourth_order() {
    let base = |method| {
        let mut p = kasac_problem(arm("kasac_2r"), 500.0, 0.0, 37.4, 921.4, method);
        p.t_final = 0.5;
        p.samples = 2;
        p
    };
    let reference = simulate(&base(Method::Dopri5 {
        rtol: 1e-12,
        atol: 1e-14,
    }))
    .expect("runs");
    let error = |dt: f64| {
        let r = simulate(&base(Method::Rk4 { dt })).expect("stable step");
        let last = r.trajectory.q.len() - 1;
        (0..2)
            .map(|i| (r.trajectory.q[last][i] - reference.trajectory.q[last][i]).abs())
            .fold(0.0, f64::max)
    };
    let (e1, e2) = (error(4e-4), error(2e-4));
    let ratio = e1 / e2;
    assert!(
        (13.0..19.0).contains(&ratio),
        "error ratio {ratio} (errors {e1}, {e2})"
    );
}

#[test]
fn tuned_gains_keep_the_index_under_the_bound_and_the_lyapunov_function_falls() {
    // Gains tuned on Kasac's constants (λ_M{M} = 1.33, k_c = 0.7, k_g = 75.46) are
    // certified for the Kasac-consistent arm (reference notes): its simulated index
    // must satisfy I ≤ the proved bound of these gains on that model
    // (kasac::proved_index_bound) and V of (20)–(21) must not increase.
    let tuned = common::tune_json(&common::kasac_tune(500.0, 0.0, 0.01));
    let (kd, ki) = (
        tuned.gains.kd.expect("kd")[0],
        tuned.gains.ki.expect("ki")[0],
    );
    let on_model = common::check_json(&format!(
        r#"{{"robot": {{"preset": "kasac_2r"}}, "controller": {{"kp": 500, "kd": {kd}, "ki": {ki}, "s_max": 0.5}},
            "q_d": [{}, {}], "tau": 0.01}}"#,
        common::KASAC_Q_D[0],
        common::KASAC_Q_D[1]
    ));
    assert!(on_model.certified, "{:?}", on_model.reasons);
    let bound = on_model
        .proved_index_bound()
        .expect("a proved bound on the model");
    let [lo, hi] = on_model.alpha_interval.expect("α interval");
    let mut p = kasac_problem(
        arm("kasac_2r"),
        500.0,
        0.0,
        kd,
        ki,
        Method::Dopri5 {
            rtol: 1e-9,
            atol: 1e-11,
        },
    );
    p.t_final = 5.0;
    p.samples = 500;
    p.performance_bound = Some(bound);
    p.alpha = Some((lo * hi).sqrt());
    let r = simulate(&p).expect("runs");
    assert_eq!(r.status, Status::Settled, "{:?}", r.notes);
    assert!(
        r.metrics.index <= bound,
        "I = {} > Î = {bound}",
        r.metrics.index
    );
    assert_eq!(r.bound_holds, Some(true));
    assert_eq!(r.lyapunov_nonincreasing, Some(true), "{:?}", r.notes);
    // V vanishes at the equilibrium (q̃, q̇, z) = 0, which the arm has nearly reached.
    let v = r.lyapunov.expect("evaluated");
    assert!(
        v.last >= 0.0 && v.last < 1e-6 * v.initial,
        "V: {} → {}",
        v.initial,
        v.last
    );
}

#[test]
fn an_unstable_rk4_step_is_refused_with_one_that_works() {
    // Reference notes: the Pelican with K_D = 37.4 has a pole near −3300 1/s, and RK4
    // at 1 ms diverges.
    let p = kasac_problem(
        arm("pelican"),
        500.0,
        0.0,
        37.4,
        921.4,
        Method::Rk4 { dt: 1e-3 },
    );
    let err = check_rk4_step(&p, 1e-3).expect_err("1 ms is unstable");
    assert!(err.pole > 2500.0 && err.pole < 5000.0, "pole {}", err.pole);
    assert!(simulate(&p).is_err());
    let ok = kasac_problem(
        arm("pelican"),
        500.0,
        0.0,
        37.4,
        921.4,
        Method::Rk4 { dt: err.suggested },
    );
    let r = simulate(&ok).expect("suggested step accepted");
    assert_ne!(r.status, Status::Diverged);
}

#[test]
fn a_divergent_loop_ends_as_diverged_not_a_hang() {
    // A 50 Hz zero-order-hold controller on the Pelican's −3300 1/s loop is unstable.
    let mut p = kasac_problem(
        arm("pelican"),
        500.0,
        0.0,
        37.4,
        921.4,
        Method::Dopri5 {
            rtol: 1e-8,
            atol: 1e-10,
        },
    );
    p.controller_rate = Some(50.0);
    p.t_final = 5.0;
    let r = simulate(&p).expect("runs");
    assert_eq!(r.status, Status::Diverged, "{:?}", r.notes);
    assert!(r.metrics.i1.is_finite() && r.metrics.i2.is_finite());
    assert!(r.trajectory.t.len() < 500, "stopped early");
}

fn gravity_compensated(ki: f64, plant_payload: f64) -> SimProblem {
    let model = arm("pelican");
    let mut p = kasac_problem(
        model.clone(),
        0.0,
        0.0,
        0.0,
        0.0,
        Method::Dopri5 {
            rtol: 1e-9,
            atol: 1e-11,
        },
    );
    let gains = GravityCompensatedGains {
        kp: vec![80.0, 20.0],
        kd: vec![6.0, 1.5],
        ki: vec![ki * 80.0, ki * 20.0],
    };
    // PD when K_I = 0, PID otherwise (the closed loop is the same law family).
    p.law = if ki == 0.0 {
        std::sync::Arc::new(Pd(gains))
    } else {
        std::sync::Arc::new(Pid(gains))
    };
    p.plant = model.with_payload(plant_payload).expect("payload");
    p.q_d = vec![std::f64::consts::PI / 10.0, std::f64::consts::PI / 30.0];
    p.t_final = 15.0;
    p
}

#[test]
fn a_wrong_payload_leaves_the_pd_offset_that_the_integral_action_removes() {
    // Arimoto–Miyazaki Sec. 2: with the gravity model off by a bias d, PD settles at
    // B q̃ = −d (an offset), and the PID's integral removes it.
    let exact = simulate(&gravity_compensated(0.0, 0.0)).expect("runs");
    assert!(
        exact.metrics.final_error.iter().all(|e| e.abs() < 1e-6),
        "{:?}",
        exact.metrics.final_error
    );
    assert_eq!(exact.lyapunov_nonincreasing, None, "no α given");
    let pd = simulate(&gravity_compensated(0.0, 0.5)).expect("runs");
    let pid = simulate(&gravity_compensated(0.5, 0.5)).expect("runs");
    // Predicted PD offset on joint 1: the payload's gravity torque at q_d over K_P.
    let pelican = arm("pelican");
    let loaded = pelican.with_payload(0.5).expect("payload");
    let bias = gaintune::model::dynamics::gravity_torque(&loaded, &pd_target())
        - gaintune::model::dynamics::gravity_torque(&pelican, &pd_target());
    let offset = pd.metrics.final_error[0];
    assert!(offset.abs() > 1e-3, "a visible offset: {offset}");
    // B q̃ + (g_plant(q) − ĝ(q)) = 0 at rest; to first order q̃₁ ≈ −d₁/B₁ (B₂ couples weakly).
    assert!(
        (offset + bias[0] / 80.0).abs() < 0.3 * offset.abs(),
        "offset {offset} vs −d/B {}",
        -bias[0] / 80.0
    );
    assert!(
        pid.metrics
            .final_error
            .iter()
            .all(|e| e.abs() < 0.02 * offset.abs()),
        "PID leaves {:?}",
        pid.metrics.final_error
    );
}

fn pd_target() -> Vec<f64> {
    vec![std::f64::consts::PI / 10.0, std::f64::consts::PI / 30.0]
}

#[test]
fn friction_slows_the_loop_and_dissipates_energy() {
    let mut damped = gravity_compensated(0.0, 0.0);
    damped.viscous = vec![2.0, 0.5];
    let free = simulate(&gravity_compensated(0.0, 0.0)).expect("runs");
    let with = simulate(&damped).expect("runs");
    assert!(
        with.metrics.i2 < free.metrics.i2,
        "viscous friction lowers ∫‖q̇‖²"
    );
    assert!(with.metrics.overshoot[0] <= free.metrics.overshoot[0] + 1e-12);
}

#[test]
fn the_closed_form_plant_matches_aba_on_both_conventions_and_with_a_payload() {
    use gaintune::model::dynamics::aba;
    for (arm, mass) in [
        (Planar2r::PELICAN, 0.0),
        (Planar2r::KASAC_2R, 0.0),
        (Planar2r::PELICAN, 1.3),
        (Planar2r::KASAC_2R, 0.7),
    ] {
        let closed = arm.with_tip_payload(mass);
        let model = arm
            .model("arm")
            .expect("preset")
            .with_payload(mass)
            .expect("payload");
        for (q, qd, tau) in [
            ([0.3, -1.2], [0.5, 2.0], [3.0, -1.0]),
            ([2.5, 0.4], [-1.5, 0.3], [-10.0, 4.0]),
        ] {
            let a = closed.forward_dynamics(q, qd, tau).expect("regular");
            let b = aba(&model, &q, &qd, &tau).expect("regular");
            for i in 0..2 {
                assert!(
                    (a[i] - b[i]).abs() < 1e-9 * (1.0 + b[i].abs()),
                    "joint {i}: {} vs {}",
                    a[i],
                    b[i]
                );
            }
        }
    }
    // And a whole run: the same trajectory either way.
    let mut p = kasac_problem(
        arm("pelican"),
        500.0,
        0.0,
        37.4,
        921.4,
        Method::Dopri5 {
            rtol: 1e-10,
            atol: 1e-12,
        },
    );
    let generic = simulate(&p).expect("runs");
    p.closed_form = Some(Planar2r::PELICAN);
    let fast = simulate(&p).expect("runs");
    for (a, b) in generic.trajectory.q.iter().zip(&fast.trajectory.q) {
        assert!((a[0] - b[0]).abs() < 1e-8 && (a[1] - b[1]).abs() < 1e-8);
    }
}

#[test]
fn arimoto_pid_lyapunov_function_falls_to_zero_despite_a_wrong_payload() {
    // Arimoto–Miyazaki (29): W with ξ = ν + C⁻¹d, d = g(q_d) − ĝ(q_d) the bias of a
    // 0.3 kg payload the controller does not know. The gains pass (32)–(34) on the
    // Pelican's sound bounds (which must cover the plant's payload: the range [0,
    // 0.3]), so W must not increase and must vanish at rest.
    let body = r#"{"robot": {"preset": "pelican", "payload": {"mass": 0, "range": [0, 0.3]}},
        "controller": {"law": "pid_gravity_compensation", "kp": 30, "kd": 5, "ki": 10},
        "q_d": [0.3141592653589793, 0.10471975511965977],
        "plant": {"payload_mass": 0.3}, "t_final": 20, "samples": 400}"#;
    let raw = gaintune::contract::parse_request(body).expect("parses");
    let problem = gaintune::contract::simulate_problem(&raw).expect("valid");
    let r = gaintune::commands::simulate(&problem).expect("runs");
    assert_eq!(r.status, Status::Settled, "{:?}", r.notes);
    assert_eq!(r.lyapunov_nonincreasing, Some(true), "{:?}", r.notes);
    let w = r.lyapunov.expect("evaluated");
    assert_eq!(w.function, "Arimoto–Miyazaki (29)");
    assert!(
        w.last >= 0.0 && w.last < 1e-6 * w.initial,
        "W: {} → {}",
        w.initial,
        w.last
    );
}

/// Review of item 9: a certified PD law has no free α, and `simulate` said "no
/// certified α (the gains are not certified)"; its energy is now checked.
#[test]
fn a_certified_pd_law_has_its_energy_checked_along_the_run() {
    let raw = gaintune::contract::parse_request(
        r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pd_gravity_compensation", "kp": 60, "kd": 6},
            "q_d": [0.3, 0.2], "t_final": 5}"#,
    )
    .expect("parses");
    let p = gaintune::contract::simulate_problem(&raw).expect("valid");
    let r = gaintune::commands::simulate(&p).expect("runs");
    assert_eq!(r.lyapunov_nonincreasing, Some(true), "{:?}", r.notes);
    let l = r.lyapunov.as_ref().expect("detail");
    assert!(l.function.starts_with("energy"), "{}", l.function);
    assert!(l.last < l.initial);
}

/// Regression (found by `tests/falsification.rs` on the UR5): a joint that starts at
/// its target had a settling band of 0 (2 % of a zero step), so a residue of 1e-11
/// rad, left by the other joints' coupling, read as `not_settled`.
#[test]
fn a_run_that_starts_at_its_target_settles() {
    let body = r#""robot": {"preset": "pelican"},
        "controller": {"law": "pd_gravity_compensation", "kp": 30, "kd": 5},
        "q_d": [0.4, -0.2], "q0": [0.0, -0.2], "t_final": 30"#;
    let raw = gaintune::contract::parse_request(&format!("{{{body}}}")).expect("parses");
    let p = gaintune::contract::simulate_problem(&raw).expect("valid");
    let r = gaintune::commands::simulate(&p).expect("runs");
    assert_eq!(r.status, Status::Settled, "{:?}", r.metrics.final_error);
    // The joint that started at its target moved (coupling) and came back, not exactly.
    let residue = r.metrics.final_error[1].abs();
    assert!(
        residue > 0.0 && residue <= gaintune::sim::SETTLE_BAND_FLOOR,
        "{residue}"
    );
}

/// Regression (found by `tests/falsification.rs` on the UR5): a run at rest on its
/// target has V ≈ 0, and rounding alone (the gravity compensation through RNEA
/// against the plant through ABA) moved it up by ~1e-25, which read as "V rises".
#[test]
fn a_run_at_rest_on_its_target_keeps_its_lyapunov_function() {
    let urdf = std::fs::read_to_string(format!(
        "{}/tests/fixtures/ur5.urdf",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("fixture");
    let q = "[-3.1, -3.1, -3.1, -3.1, -3.1, -3.1]";
    let body = format!(
        r#""robot": {{"urdf": {}, "tip": "tool0", "bounds_options": {{"time_limit": 0.5}}}},
        "controller": {{"law": "pd_gravity_compensation", "kp": 10, "kd": 0.5}},
        "q_d": {q}, "q0": {q}, "t_final": 30"#,
        serde_json::to_string(&urdf).expect("json")
    );
    let raw = gaintune::contract::parse_request(&format!("{{{body}}}")).expect("parses");
    let p = gaintune::contract::simulate_problem(&raw).expect("valid");
    let r = gaintune::commands::simulate(&p).expect("runs");
    assert_eq!(r.lyapunov_nonincreasing, Some(true), "{:?}", r.notes);
    assert_eq!(r.status, Status::Settled, "{:?}", r.metrics.final_error);
}

/// `simulate` on a URDF does not spend up to 30 s on sound bounds to fill its
/// Lyapunov fields (issue #12): without `robot.bounds_method` or
/// `robot.bounds_options` it samples them, says so, and never certifies; asked, it
/// computes sound ones.
#[test]
fn simulate_on_a_urdf_computes_sound_bounds_only_when_asked() {
    let urdf = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/ur5.urdf"
    ))
    .expect("fixture");
    let request = |robot_extra: &str| {
        format!(
            r#"{{"robot": {{"urdf": {}, "tip": "tool0"{robot_extra}}},
                "controller": {{"law": "pd_gravity_compensation", "kp": [900, 900, 900, 120, 120, 120], "kd": [150, 150, 150, 15, 15, 15]}},
                "q_d": [0.1, -1.4, 1.6, -1.4, -1.4, 0.1], "q0": [0, -1.5708, 1.5708, -1.5708, -1.5708, 0], "t_final": 1, "samples": 20}}"#,
            serde_json::to_string(&urdf).expect("json")
        )
    };
    let problem = |extra: &str| {
        let raw = gaintune::contract::parse_request(&request(extra)).expect("parses");
        gaintune::contract::simulate_problem(&raw).expect("valid")
    };
    let quick = problem("");
    assert!(quick.bounds_not_asked);
    assert!(quick.model.detail.guarantee.starts_with("sampled"));
    let r = gaintune::commands::simulate(&quick).expect("runs");
    assert_eq!(r.lyapunov_nonincreasing, None);
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("sound bounds were not computed")),
        "{:?}",
        r.notes
    );
    assert_eq!(r.joints.len(), 6);
    assert_eq!(r.plant_payload, Some(0.0));
    let asked = problem(r#", "bounds_method": "sound", "bounds_options": {"time_limit": 2}"#);
    assert!(!asked.bounds_not_asked);
    assert!(asked.model.detail.guarantee.starts_with("sound"));
    // Bounds recorded by an earlier `bounds` run of this model are used as they are
    // (review of issue #12: they were rewritten to sampled, and the hash refused).
    let d = &asked.model.detail;
    let recorded = format!(
        r#", "bounds": {{"dof": 6, "lambda_max": {}, "lambda_min": {}, "k_c": {}, "k_g": {}, "k_m": {}, "model_hash": "{}"}}"#,
        d.lambda_max.value, d.lambda_min.value, d.k_c.value, d.k_g.value, d.k_m.value, d.model_hash
    );
    let given = problem(&recorded);
    assert!(!given.bounds_not_asked);
    // Issue #26: the record is proved for the request (a sound search reached it).
    assert!(
        given.model.detail.guarantee.starts_with("sound"),
        "{}",
        given.model.detail.guarantee
    );
}

/// Regression (issue #15's restructuring): the overshoot and the peak torque were
/// read at step ends and output samples only, so an adaptive run with long steps
/// read both low. They are now read on the dense output every millisecond; a loose
/// DOPRI5 run (steps of tens of ms on this slow PD loop) must agree with a 0.1 ms
/// RK4 run (whose step ends are dense enough to be the truth) to the interpolation
/// error of a 1 ms scan. (Read at step ends, joint 1's overshoot was 2.9e-3 low
/// and joint 2's peak torque 1e-3 low here.)
#[test]
fn overshoot_and_peak_torque_are_read_between_step_ends() {
    let mut loose = gravity_compensated(0.0, 0.0);
    loose.method = Method::Dopri5 {
        rtol: 1e-5,
        atol: 1e-7,
    };
    loose.samples = 11;
    // Joint 1 starts away from its target, joint 2 on its own: joint 2's torque
    // then peaks inside the run (the coupling), not at t = 0.
    loose.q0 = vec![-0.4, loose.q_d[1]];
    let mut fine = loose.clone();
    fine.method = Method::Rk4 { dt: 1e-4 };
    let loose = simulate(&loose).expect("runs");
    let fine = simulate(&fine).expect("runs");
    let longest = loose.integrator.dt_max.expect("steps");
    assert!(
        longest > 0.02,
        "the loose run's steps must be long: {longest} s"
    );
    for i in 0..2 {
        let (a, b) = (loose.metrics.overshoot[i], fine.metrics.overshoot[i]);
        assert!(
            b > 1e-3 && (a - b).abs() <= 1e-4 * b,
            "joint {i}: overshoot {a} (dopri5, steps up to {longest} s) vs {b} (rk4 0.1 ms)"
        );
        let (a, b) = (loose.metrics.peak_torque[i], fine.metrics.peak_torque[i]);
        assert!(
            (a - b).abs() <= 1e-4 * b,
            "joint {i}: peak torque {a} vs {b}"
        );
    }
}
