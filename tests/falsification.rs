//! A certificate is a promise; this test tries to break it (issue #10, item 10).
//!
//! Seeded draws of planar 2R arms (the parametric `planar_2r` preset: lengths,
//! centres of mass, masses, inertias, angle convention), targets and starts anywhere
//! on the torus, and gains built to satisfy each law's certificate on the arm's sound
//! bounds. Each case asserts that `check` certifies the gains (on the model, from
//! that start), then simulates 30 s (DOPRI5) and asserts the run settles, V never
//! rises, and for Kasac's law that the index stays under the proved bound.
//!
//! `cargo test` runs 4 cases per law; `PROPTEST_CASES=N` runs N per law, and
//! `PROPTEST_RNG_SEED=1` explores other draws. The longer run and its result are in
//! BENCHMARKS.md.

mod common;

use gaintune::{commands, contract};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

/// `default_cases`, or `PROPTEST_CASES` when it is set.
fn config(default_cases: u32) -> Config {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default_cases);
    let rng_seed = if std::env::var_os("PROPTEST_RNG_SEED").is_some() {
        Config::default().rng_seed
    } else {
        RngSeed::Fixed(0x6661_6c73_6966_7921)
    };
    Config {
        cases,
        rng_seed,
        failure_persistence: None,
        max_shrink_iters: 32,
        ..Config::default()
    }
}

/// A planar 2R arm: (l1, l2, lc1/l1, lc2/l2, m1, m2, I1/(m1 l1²), I2/(m2 l2²), down).
fn arm() -> impl Strategy<Value = String> {
    (
        (0.2f64..1.0, 0.2f64..1.0, 0.1f64..0.9, 0.1f64..0.9),
        (0.5f64..20.0, 0.5f64..10.0, 0.02f64..0.3, 0.02f64..0.3),
        prop::bool::ANY,
    )
        .prop_map(|((l1, l2, c1, c2), (m1, m2, i1, i2), down)| {
            format!(
                r#"{{"preset": "planar_2r", "params": {{"l1": {l1}, "l2": {l2}, "lc1": {}, "lc2": {}, "m1": {m1}, "m2": {m2}, "I1": {}, "I2": {}, "angle_zero": "{}"}}}}"#,
                c1 * l1,
                c2 * l2,
                i1 * m1 * l1 * l1,
                i2 * m2 * l2 * l2,
                if down { "down" } else { "horizontal" }
            )
        })
}

fn posture() -> impl Strategy<Value = [f64; 2]> {
    let pi = std::f64::consts::PI;
    (-pi..pi, -pi..pi).prop_map(|(a, b)| [a, b])
}

/// The arm's sound bounds (λ_max, k_c, k_g, k_m).
fn bounds(robot: &str) -> contract::BoundsReport {
    let m = contract::bounds_request(&format!(r#"{{"robot": {robot}}}"#)).expect("valid arm");
    commands::bounds(&m).expect("bounds")
}

/// PID gains built to meet Arimoto–Miyazaki's (32)–(34) on the arm's bounds: K_D a
/// multiple of λ_max{M} (A > R₀), K_P a multiple of K_D, and K_I a share of what
/// B > A + 2C/α_hi allows with the sufficient α_hi of (34) (laws/arimoto/mod.rs).
fn arimoto_pid_gains(
    b: &contract::BoundsReport,
    kd_rate: f64,
    kp_excess: f64,
    ki_share: f64,
) -> (f64, f64, f64) {
    let k_m = b.k_m.unwrap_or(0.0);
    let kd = b.lambda_max * kd_rate;
    let kp = kd * kp_excess;
    let alpha_hi = kd / (kd + 2.0 * b.lambda_max + std::f64::consts::PI * k_m);
    (kp, kd, ki_share * (kp - kd) * alpha_hi / 2.0)
}

/// The request's `friction` member for viscous friction of the given shares of K_D
/// per joint on the plant (empty for none): in the sampled-data claims as damping
/// acting continuously (`laws::hold`), not held.
fn viscous_friction(shares: Option<(f64, f64)>, kd: f64) -> String {
    shares.map_or(String::new(), |(f1, f2)| {
        format!(r#", "friction": {{"viscous": [{}, {}]}}"#, f1 * kd, f2 * kd)
    })
}

fn simulate(json: &str) -> gaintune::sim::SimulationReport {
    let raw = contract::parse_request(json).expect("parses");
    let p = contract::simulate_problem(&raw).expect("valid");
    commands::simulate(&p).expect("runs")
}

fn settles(r: &gaintune::sim::SimulationReport, case: &str) -> Result<(), TestCaseError> {
    prop_assert_eq!(
        r.status,
        gaintune::sim::Status::Settled,
        "{}: {:?} final error {:?}",
        case,
        r.notes,
        r.metrics.final_error
    );
    prop_assert_eq!(
        r.lyapunov_nonincreasing,
        Some(true),
        "{}: {:?}",
        case,
        r.notes
    );
    Ok(())
}

proptest! {
    #![proptest_config(config(4))]

    #[test]
    fn kasac_certificates_survive_30_s_of_simulation(
        robot in arm(),
        q_d in posture(),
        q0 in posture(),
        (kp_excess, kd_rate, eq34_excess, s_max) in (1.2f64..4.0, 5.0f64..60.0, 1.2f64..10.0, 0.1f64..1.0),
    ) {
        let b = bounds(&robot);
        let root2 = 2f64.sqrt();
        // k₁ = K_P − √2·k_g > 0 and K_P·... (34) with the sufficient m̄, by construction.
        let kp = root2 * b.k_g * kp_excess + 1.0;
        let k1 = kp - root2 * b.k_g;
        let m_bar = b.lambda_max + root2 * b.k_c * s_max;
        let kd = b.lambda_max * kd_rate;
        let ki = k1 * kd / (m_bar * eq34_excess);
        let body = format!(
            r#""robot": {robot}, "controller": {{"kp": {kp}, "kd": {kd}, "ki": {ki}, "s_max": {s_max}}},
                "q_d": [{}, {}], "q0": [{}, {}]"#,
            q_d[0], q_d[1], q0[0], q0[1]
        );
        let report = common::check_json(&format!("{{{body}}}"));
        prop_assert!(report.certified, "{body}: {:?}", report.reasons);
        let r = simulate(&format!(r#"{{{body}, "t_final": 30, "samples": 50}}"#));
        settles(&r, &body)?;
        if let Some(bound) = report.proved_index_bound() {
            prop_assert!(r.metrics.index <= bound, "{body}: I = {} > {bound}", r.metrics.index);
        }
    }

    #[test]
    fn arimoto_pid_certificates_survive_30_s_of_simulation(
        robot in arm(),
        q_d in posture(),
        direction in 0.0f64..std::f64::consts::TAU,
        (kd_rate, kp_excess, ki_share, reach) in (5.0f64..60.0, 1.5f64..20.0, 0.05f64..0.9, 0.05f64..0.95),
    ) {
        let b = bounds(&robot);
        let k_m = b.k_m.unwrap_or(0.0);
        let (kp, kd, ki) = arimoto_pid_gains(&b, kd_rate, kp_excess, ki_share);
        // The radius of the certified starts: from the certificate on the same bounds
        // (given, microseconds), then a start inside it.
        let given = format!(
            r#"{{"bounds": {{"dof": 2, "lambda_max": {}, "k_c": {}, "k_g": {}, "k_m": {k_m}}}}}"#,
            b.lambda_max, b.k_c, b.k_g
        );
        let gains = format!(r#""controller": {{"law": "pid_gravity_compensation", "kp": {kp}, "kd": {kd}, "ki": {ki}}}"#);
        let probe = common::check_json(&format!(
            r#"{{"robot": {given}, {gains}, "q_d": [{}, {}], "q0": [{}, {}]}}"#,
            q_d[0], q_d[1], q_d[0], q_d[1]
        ));
        let radius = probe
            .conditions
            .iter()
            .find(|c| c.id == "arimoto.initial_state_in_domain")
            .map(|c| c.lhs);
        prop_assert!(radius.is_some(), "{gains}: {:?}", probe.reasons);
        let step = reach * radius.unwrap_or(0.0);
        let q0 = [q_d[0] + step * direction.cos(), q_d[1] + step * direction.sin()];
        let body = format!(
            r#""robot": {robot}, {gains}, "q_d": [{}, {}], "q0": [{}, {}]"#,
            q_d[0], q_d[1], q0[0], q0[1]
        );
        let report = common::check_json(&format!("{{{body}}}"));
        prop_assert!(report.certified, "{body}: {:?}", report.reasons);
        let r = simulate(&format!(r#"{{{body}, "t_final": 30, "samples": 50}}"#));
        settles(&r, &body)?;
    }
}

proptest! {
    #![proptest_config(config(3))]

    /// Issue #31, part 1: the sampled-data certificate. Planar 2R arms, PD or PID
    /// gains built to meet the continuous certificate (modest gains, so that the
    /// certified period is long enough to simulate), a start inside its region; the
    /// certified period h = `sampled_data.max_period` must certify a `check` at a
    /// controller_rate just above 1/h, and `simulate` at that rate (the whole torque
    /// held between updates, as the claim) from the certified start and from the
    /// set's farthest starts at rest must settle (or, for a slow integral mode, be
    /// within a tenth of its start's error at 20 s), with or without viscous friction
    /// on the plant (up to K_D: in the claim as damping acting continuously), and
    /// stay in the proof's set along the way: ‖q̇‖ ≤ v̄ (`velocity_bound`) and
    /// |eᵢ| ≤ ρᵢ (review of issue #31, M5). The sampled loop's Lyapunov function is
    /// V (S2), not W, so W's monotonicity is not asked.
    #[test]
    fn sampled_data_certificates_survive_their_period(
        robot in arm(),
        q_d in posture(),
        direction in 0.0f64..std::f64::consts::TAU,
        (kd_rate, kp_excess, ki_share, reach, pid) in (4.0f64..12.0, 1.5f64..6.0, 0.05f64..0.5, 0.1f64..0.6, prop::bool::ANY),
        viscous in prop::option::of((0.0f64..1.0, 0.0f64..1.0)),
    ) {
        let b = bounds(&robot);
        let (kp, kd, ki) = arimoto_pid_gains(&b, kd_rate, kp_excess, ki_share);
        let friction = viscous_friction(viscous, kd);
        let gains = if pid {
            format!(r#""controller": {{"law": "pid_gravity_compensation", "kp": {kp}, "kd": {kd}, "ki": {ki}}}"#)
        } else {
            format!(r#""controller": {{"law": "pd_gravity_compensation", "kp": {kp}, "kd": {kd}}}"#)
        };
        // A step of `reach` × 0.5 rad in `direction`: inside the PID's region for
        // these gains (the check says so), anywhere for the PD.
        let step = reach * 0.5;
        let q0 = [q_d[0] + step * direction.cos(), q_d[1] + step * direction.sin()];
        let body = format!(
            r#""robot": {robot}, {gains}, "q_d": [{}, {}], "q0": [{}, {}]{friction}"#,
            q_d[0], q_d[1], q0[0], q0[1]
        );
        let report = common::check_json(&format!("{{{body}}}"));
        // On full-turn bounds the PID's continuous certificate bounds the friction
        // as a disturbance (a cross term that can cost it): such gains are not the
        // sampled claim's to test.
        prop_assume!(report.certified || viscous.is_none(), "friction costs the continuous certificate");
        prop_assert!(report.certified, "{body}: {:?}", report.reasons);
        let sampled = report.sampled_data.clone();
        let h = sampled.as_ref().and_then(|s| s.max_period);
        prop_assert!(h.is_some(), "{body}: {sampled:?}");
        let h = h.unwrap_or(0.0);
        let rate = 1.0001 / h;
        let at_rate = common::check_json(&format!(r#"{{{body}, "controller_rate": {rate}}}"#));
        prop_assert!(at_rate.certified, "{body} at {rate} Hz: {:?}", at_rate.reasons);
        let above = common::check_json(&format!(r#"{{{body}, "controller_rate": {}}}"#, 0.5 / h));
        prop_assert!(
            above.reasons.iter().any(|r| r == "sampled.period_within_certified"),
            "{body} at twice the period: {:?}",
            above.reasons
        );
        // The proof's set (review of issue #31, M5): ‖q̇‖ ≤ v̄ and |eᵢ| ≤ ρᵢ =
        // √(2W̄/dᵢ), dᵢ = K_P − K_I/α − α²λ̄ (module doc, "Claim"), here with the
        // full turn's λ̄ ≥ the claim's (a larger λ̄ only widens ρ).
        let v_bar = sampled.as_ref().and_then(|s| s.velocity_bound).unwrap_or(0.0);
        let level = sampled.as_ref().and_then(|s| s.level).unwrap_or(0.0);
        let alpha = sampled.as_ref().and_then(|s| s.alpha).unwrap_or(0.0);
        let ki_law = if pid { ki } else { 0.0 };
        let d = kp - ki_law / alpha - alpha * alpha * b.lambda_max;
        prop_assert!(d > 0.0 && level > 0.0 && v_bar > 0.0, "{body}: d {d}, W̄ {level}, v̄ {v_bar}");
        let rho = (2.0 * level / d).sqrt();
        let kp_vec = [kp, kp];
        for start in farthest_rest_starts(&q0, &q_d, &kp_vec) {
            let run = format!(
                r#"{{"robot": {robot}, {gains}, "q_d": [{}, {}], "q0": [{}, {}]{friction}, "controller_rate": {rate}, "t_final": 20, "samples": 400}}"#,
                q_d[0], q_d[1], start[0], start[1]
            );
            let r = simulate(&run);
            // Settled, or (a slow integral mode: K_P/K_I of minutes on a light arm)
            // not diverged and within a tenth of the start's error, or 1e-3 rad.
            let start_error = (start[0] - q_d[0]).hypot(start[1] - q_d[1]);
            let end_error = r.metrics.final_error.iter().map(|e| e * e).sum::<f64>().sqrt();
            let closing = r.status == gaintune::sim::Status::NotSettled
                && end_error <= (0.1 * start_error).max(1e-3);
            prop_assert!(
                r.status == gaintune::sim::Status::Settled || closing,
                "{}: {:?} {:?} final error {:?}",
                run,
                r.status,
                r.notes,
                r.metrics.final_error
            );
            let fastest = fastest_speed(&r);
            prop_assert!(fastest <= v_bar, "{run}: ‖q̇‖ reached {fastest} > v̄ = {v_bar}");
            let farthest = r
                .trajectory
                .q
                .iter()
                .flat_map(|q| q.iter().zip(&q_d).map(|(a, b)| (a - b).abs()))
                .fold(0.0, f64::max);
            prop_assert!(farthest <= rho, "{run}: |e| reached {farthest} > ρ = {rho}");
        }
    }
}

/// The checks the sampled-data period tests share (issue #31), after the request
/// `body`'s certificate: a period h is certified (`sampled`), a check at twice it is
/// refused (when that rate is within the contract's 1 MHz), h is long enough to
/// simulate for 20 s here (a run at more than 50 kHz costs minutes: such draws check
/// the certificate's arithmetic only), and a check at 1.0001/h is certified. Returns
/// that rate.
fn certified_rate(
    body: &str,
    sampled: Option<&gaintune::laws::report::SampledData>,
    label: &str,
) -> Result<f64, TestCaseError> {
    let h = sampled.and_then(|s| s.max_period);
    prop_assert!(h.is_some(), "{body}: {sampled:?}");
    let h = h.unwrap_or(0.0);
    eprintln!("{label}: h = {h:.3e} s");
    if 0.5 / h <= 1e6 {
        let above = common::check_json(&format!(r#"{{{body}, "controller_rate": {}}}"#, 0.5 / h));
        prop_assert!(
            above
                .reasons
                .iter()
                .any(|r| r == "sampled.period_within_certified"),
            "{body} at twice the period: {:?}",
            above.reasons
        );
    }
    prop_assume!(h >= 2e-5, "too short to simulate for 20 s here");
    let rate = 1.0001 / h;
    let at_rate = common::check_json(&format!(r#"{{{body}, "controller_rate": {rate}}}"#));
    prop_assert!(
        at_rate.certified,
        "{body} at {rate} Hz: {:?}",
        at_rate.reasons
    );
    Ok(rate)
}

/// The largest ‖q̇‖ along a run's samples, rad/s.
fn fastest_speed(r: &gaintune::sim::SimulationReport) -> f64 {
    r.trajectory
        .qdot
        .iter()
        .map(|v| v.iter().map(|x| x * x).sum::<f64>().sqrt())
        .fold(0.0, f64::max)
}

proptest! {
    #![proptest_config(config(3))]

    /// Issue #31 for Kasac's law (`laws::kasac::sampled`): planar 2R arms, gains
    /// built to meet (34) with modest K_D (so that the certified period is long
    /// enough to simulate), random target and start, with or without viscous
    /// friction on the plant (up to K_D). The certified period h must certify a
    /// `check` at a rate just above 1/h and not at half of it; `simulate` at that
    /// rate (the whole torque held between updates) must settle (or close in: a slow
    /// integral mode), and along the run ‖q̇‖ must stay within the claim's v̄
    /// (`sampled_data.velocity_bound`, the set the proof keeps the state in).
    #[test]
    fn kasac_sampled_data_certificates_survive_their_period(
        robot in arm(),
        q_d in posture(),
        q0 in posture(),
        (kp_excess, kd_rate, eq34_excess, s_max) in (1.2f64..4.0, 3.0f64..15.0, 1.5f64..10.0, 0.1f64..1.0),
        viscous in prop::option::of((0.0f64..1.0, 0.0f64..1.0)),
    ) {
        let b = bounds(&robot);
        let root2 = 2f64.sqrt();
        let kp = root2 * b.k_g * kp_excess + 1.0;
        let k1 = kp - root2 * b.k_g;
        let m_bar = b.lambda_max + root2 * b.k_c * s_max;
        let kd = b.lambda_max * kd_rate;
        let ki = k1 * kd / (m_bar * eq34_excess);
        let friction = viscous_friction(viscous, kd);
        let body = format!(
            r#""robot": {robot}, "controller": {{"kp": {kp}, "kd": {kd}, "ki": {ki}, "s_max": {s_max}}},
                "q_d": [{}, {}], "q0": [{}, {}]{friction}"#,
            q_d[0], q_d[1], q0[0], q0[1]
        );
        let report = common::check_json(&format!("{{{body}}}"));
        prop_assert!(report.certified, "{body}: {:?}", report.reasons);
        let sampled = report.sampled_data.clone();
        let rate = certified_rate(&body, sampled.as_ref(), "kasac sampled")?;
        let r = simulate(&format!(
            r#"{{{body}, "controller_rate": {rate}, "t_final": 20, "samples": 400}}"#
        ));
        // Settled, or (a slow integral mode: a small K_I on a heavy arm) not diverged
        // and within a tenth of the start's error, as for the gravity laws above.
        let start_error = (q0[0] - q_d[0]).hypot(q0[1] - q_d[1]);
        let end_error = r.metrics.final_error.iter().map(|e| e * e).sum::<f64>().sqrt();
        let closing = r.status == gaintune::sim::Status::NotSettled
            && end_error <= (0.1 * start_error).max(1e-3);
        prop_assert!(
            r.status == gaintune::sim::Status::Settled || closing,
            "{} at {} Hz: {:?} {:?} final error {:?}",
            body,
            rate,
            r.status,
            r.notes,
            r.metrics.final_error
        );
        let v_bar = sampled.as_ref().and_then(|s| s.velocity_bound).unwrap_or(0.0);
        let fastest = fastest_speed(&r);
        prop_assert!(fastest <= v_bar, "{body}: ‖q̇‖ reached {fastest} > v̄ = {v_bar}");
    }
}

proptest! {
    #![proptest_config(config(3))]

    /// Issue #31 for the PID with gravity compensation under a disturbance
    /// (`laws::arimoto::sampled`, "Under a disturbance"): planar 2R arms with a
    /// payload range [0, P] compensated at a nominal payload inside it, a constant
    /// bias on the plant, with or without viscous friction, directly or through DC
    /// motors without inductance ("Through DC motors": the voltage held, the
    /// back-EMF acting continuously). When the continuous
    /// certificate holds (the disturbance may cost it: such draws are not the
    /// sampled claim's), the certified period h must certify a `check` at a rate just
    /// above 1/h and not at half of it; `simulate` at that rate with the plant at each
    /// end of the range must settle (or close in: a slow integral mode) with ‖q̇‖
    /// within the claim's v̄ (`sampled_data.velocity_bound`).
    #[test]
    fn sampled_data_certificates_survive_their_period_under_a_payload_error_and_a_bias(
        robot in arm(),
        q_d in posture(),
        direction in 0.0f64..std::f64::consts::TAU,
        (kd_rate, kp_excess, ki_share, reach) in (4.0f64..12.0, 1.5f64..6.0, 0.05f64..0.5, 0.1f64..0.6),
        (payload_top, nominal_share, bias_share) in (0.05f64..1.0, 0.0f64..1.0, -1.0f64..1.0),
        viscous in prop::option::of((0.0f64..1.0, 0.0f64..1.0)),
        back_emf in prop::option::of(0.0f64..1.0),
    ) {
        let b = bounds(&robot);
        let (kp, kd, ki) = arimoto_pid_gains(&b, kd_rate, kp_excess, ki_share);
        let friction = viscous_friction(viscous, kd);
        // DC motors without inductance, R = 1 Ω and N = 1, whose back-EMF damping
        // ζ = K²/R is the drawn share of K_D ("Through DC motors").
        let motors = back_emf.map_or(String::new(), |share| {
            format!(r#", "motors": {{"resistance": 1, "torque_constant": {}}}"#, (share * kd).sqrt())
        });
        let friction = format!("{friction}{motors}");
        let nominal = nominal_share * payload_top;
        let mut with_payload: serde_json::Value = serde_json::from_str(&robot).expect("the arm's JSON");
        with_payload["payload"] = serde_json::json!({"mass": nominal, "range": [0.0, payload_top]});
        let bias = [0.05 * bias_share * kp, -0.03 * bias_share * kp];
        let step = reach * 0.5;
        let q0 = [q_d[0] + step * direction.cos(), q_d[1] + step * direction.sin()];
        let body = format!(
            r#""robot": {with_payload}, "controller": {{"law": "pid_gravity_compensation", "kp": {kp}, "kd": {kd}, "ki": {ki}}}, "q_d": [{}, {}], "q0": [{}, {}], "disturbance": {{"bias": [{}, {}]}}{friction}"#,
            q_d[0], q_d[1], q0[0], q0[1], bias[0], bias[1]
        );
        let report = common::check_json(&format!("{{{body}}}"));
        prop_assume!(report.certified, "the disturbance costs the continuous certificate");
        let sampled = report.sampled_data.clone();
        let rate = certified_rate(&body, sampled.as_ref(), "disturbed sampled")?;
        let v_bar = sampled.as_ref().and_then(|s| s.velocity_bound).unwrap_or(0.0);
        // The integral learns the bias and the payload's gravity error with the
        // loop's slow mode, time constant about K_P/K_I: the run lasts six of them
        // (20 s to 60 s; draws with a slower integral are not simulated), and a run
        // still closing in must be within a quarter of its largest error (the bias
        // first pushes the arm away) or 1e-3 rad.
        prop_assume!(kp / ki <= 10.0, "an integral slower than a minute's run");
        let t_final = (6.0 * kp / ki).clamp(20.0, 60.0);
        for mass in [0.0, payload_top] {
            let r = simulate(&format!(
                r#"{{{body}, "plant": {{"payload_mass": {mass}}}, "controller_rate": {rate}, "t_final": {t_final}, "samples": 400}}"#
            ));
            let peak_error = r
                .trajectory
                .q
                .iter()
                .map(|q| (q[0] - q_d[0]).hypot(q[1] - q_d[1]))
                .fold(0.0, f64::max);
            let end_error = r.metrics.final_error.iter().map(|e| e * e).sum::<f64>().sqrt();
            let closing = r.status == gaintune::sim::Status::NotSettled
                && end_error <= (0.25 * peak_error).max(1e-3);
            prop_assert!(
                r.status == gaintune::sim::Status::Settled || closing,
                "{} with {} kg at {} Hz: {:?} {:?} final error {:?}",
                body,
                mass,
                rate,
                r.status,
                r.notes,
                r.metrics.final_error
            );
            let fastest = fastest_speed(&r);
            prop_assert!(fastest <= v_bar, "{body} with {mass} kg: ‖q̇‖ reached {fastest} > v̄ = {v_bar}");
        }
    }
}

/// A real arm (its URDF, tip and joint limits) for the gravity-compensated laws.
fn real_arm() -> impl Strategy<Value = (&'static str, &'static str, Vec<[f64; 2]>)> {
    let ur5 = ("ur5.urdf", "tool0", vec![[-3.1, 3.1]; 6]);
    // The Panda's limits, from its URDF, 0.05 rad inside.
    let panda = (
        "panda.urdf",
        "panda_link8",
        vec![
            [-2.84, 2.84],
            [-1.71, 1.71],
            [-2.84, 2.84],
            [-3.02, -0.12],
            [-2.84, 2.84],
            [0.03, 3.70],
            [-2.84, 2.84],
        ],
    );
    prop_oneof![Just(ur5), Just(panda)]
}

fn vector(v: &[f64]) -> String {
    format!(
        "[{}]",
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    )
}

proptest! {
    #![proptest_config(config(2))]

    /// The kinetic-energy bound (issue #11) made M ≻ 0 provable on 6- and 7-joint
    /// arms, so PD with gravity compensation is now certified on them: try to break
    /// that certificate from random targets and starts inside the joint limits, with
    /// gains across two decades.
    #[test]
    fn pd_gravity_compensation_certificates_on_real_arms_survive_simulation(
        (file, tip, limits) in real_arm(),
        draws in prop::collection::vec((0.0f64..1.0, 0.0f64..1.0), 7),
        // K_D up to 50: the fastest pole ≈ K_D/λ_min{M} is then ~11 000 1/s on the
        // Panda, which DOPRI5 crosses in 30 s within its step budget (stiffer loops
        // end `budget_exhausted`, which neither confirms nor refutes).
        (kp, kd) in (10.0f64..1000.0, 0.5f64..50.0),
    ) {
        let urdf = std::fs::read_to_string(format!(
            "{}/tests/fixtures/{file}",
            env!("CARGO_MANIFEST_DIR")
        ))
        .expect("fixture");
        let at = |t: f64, l: &[f64; 2]| l[0] + t * (l[1] - l[0]);
        let q_d: Vec<f64> = limits.iter().zip(&draws).map(|(l, d)| at(d.0, l)).collect();
        let q0: Vec<f64> = limits.iter().zip(&draws).map(|(l, d)| at(d.1, l)).collect();
        let body = format!(
            r#""robot": {{"urdf": {}, "tip": "{tip}", "bounds_options": {{"time_limit": 1}}}},
                "controller": {{"law": "pd_gravity_compensation", "kp": {kp}, "kd": {kd}}},
                "q_d": {}, "q0": {}"#,
            serde_json::to_string(&urdf).expect("json"),
            vector(&q_d),
            vector(&q0)
        );
        let case = format!("{file}: kp {kp}, kd {kd}, q_d {q_d:?}, q0 {q0:?}");
        let report = common::check_json(&format!("{{{body}}}"));
        prop_assert!(report.certified, "{case}: {:?}", report.reasons);
        let r = simulate(&format!(r#"{{{body}, "t_final": 30, "samples": 50}}"#));
        settles(&r, &case)?;
    }
}

/// Issue #28: the certified start q0 and the sublevel set's farthest starts at rest,
/// all of W(0) = ½Σbⱼe₀ⱼ² on one joint: q_d ± 0.999·√(2W(0)/bᵢ) on joint i (at rest
/// with a zero integral W = ½Σbⱼeⱼ², so each is inside the set; states with velocity
/// or an integral reach up to √(2W(0)/dᵢ), which `simulate` cannot start from: a
/// review probed those with its own integrator).
fn farthest_rest_starts(q0: &[f64], q_d: &[f64], kp: &[f64]) -> Vec<Vec<f64>> {
    let w0 = 0.5
        * kp.iter()
            .zip(q0.iter().zip(q_d))
            .map(|(b, (a, d))| b * (a - d).powi(2))
            .sum::<f64>();
    let mut starts = vec![q0.to_vec()];
    for (i, b) in kp.iter().enumerate() {
        for sign in [-1.0, 1.0] {
            let mut s = q_d.to_vec();
            s[i] += sign * 0.999 * (2.0 * w0 / b).sqrt();
            starts.push(s);
        }
    }
    starts
}

/// Issue #28: the runs of a motion certificate's gains (`controller`, the request's
/// `"controller": {..}` part) from `starts`, all inside its sublevel set, for 20 s:
/// each stays inside the box the bounds were proved on (`region`), commands no more
/// than the torque bounded on the set (item 2; the samples and the dense-output
/// peak), and closes in on the target. Convergence is the paper's LaSalle argument,
/// unchanged; what the region adds is the box. A slow integral mode (K_P/K_I of
/// minutes on a light arm) may still be closing in at 20 s: it must not have
/// diverged, and it must be nearer the target than it started.
fn runs_stay_in_the_set(
    robot: &str,
    controller: &str,
    q_d: &[f64],
    starts: &[Vec<f64>],
    region: &[[f64; 2]],
    torque_bound: &[f64],
) -> Result<(), TestCaseError> {
    runs_stay_in_the_set_with(robot, controller, q_d, starts, region, torque_bound, None)
}

/// [`runs_stay_in_the_set`]; `biased`: the plant has a bias the integral must learn
/// first, so a run from near the target sags away before it comes back, and the
/// integral's time constant (about K_P/K_I) may be a minute: the runs last the given
/// time instead of 20 s, and a run that is not nearer than it started must have
/// turned back, at most half as far from the target as the farthest it went.
fn runs_stay_in_the_set_with(
    robot: &str,
    controller: &str,
    q_d: &[f64],
    starts: &[Vec<f64>],
    region: &[[f64; 2]],
    torque_bound: &[f64],
    biased: Option<f64>,
) -> Result<(), TestCaseError> {
    let list = |q: &[f64]| serde_json::to_string(q).expect("numbers");
    let distance = |q: &[f64]| -> f64 {
        q.iter()
            .zip(q_d)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    for start in starts {
        let run = format!(
            r#"{{"robot": {robot}, {controller}, "q_d": {}, "q0": {}, "t_final": {}, "samples": 400}}"#,
            list(q_d),
            list(start),
            biased.unwrap_or(20.0)
        );
        let r = answer(gaintune::execute::Kind::Simulate, &run);
        prop_assert!(
            r["status"] == "settled" || r["status"] == "not_settled",
            "{}: {}",
            run,
            r["status"]
        );
        let samples: Vec<Vec<f64>> =
            serde_json::from_value(r["trajectory"]["q"].clone()).expect("q");
        let last = samples.last().expect("a sample");
        let first = distance(start);
        let farthest = samples.iter().map(|q| distance(q)).fold(0.0, f64::max);
        prop_assert!(
            distance(last) < first || (biased.is_some() && distance(last) <= 0.5 * farthest),
            "{run}: from {first} to {} (farthest {farthest})",
            distance(last)
        );
        for q in &samples {
            for (i, [lo, hi]) in region.iter().enumerate() {
                prop_assert!(
                    *lo < q[i] && q[i] < *hi,
                    "{run}: joint {i} at {} left the box [{lo}, {hi}] the bounds hold on",
                    q[i]
                );
            }
        }
        let mut torques: Vec<Vec<f64>> =
            serde_json::from_value(r["trajectory"]["u"].clone()).expect("u");
        torques.push(serde_json::from_value(r["metrics"]["peak_torque"].clone()).expect("peaks"));
        for u in &torques {
            for (i, b) in torque_bound.iter().enumerate() {
                let v = u[i].abs();
                prop_assert!(
                    v <= *b,
                    "{run}: joint {i} commanded {v} N m, above the set's bound {b}"
                );
            }
        }
    }
    Ok(())
}

/// A planar 2R check of `gains` (the request's `"controller"` part and what rides
/// with it: motors, friction) from q0 to q_d, with `robot_for_check` as its robot (an
/// explicit `"motion"` domain or the default) and a limit no run reaches, so that
/// the torque on the set (item 2) is reported and the runs are the theorem's loop;
/// when certified on the motion's box, [`runs_stay_in_the_set`] of `robot` from q0
/// and the set's farthest rest starts (K_P = `kp` on both joints).
fn box_certificate_runs_stay_in_the_set(
    robot_for_check: &str,
    robot: &str,
    gains: &str,
    q_d: [f64; 2],
    q0: [f64; 2],
    kp: f64,
) -> Result<(), TestCaseError> {
    let check = answer(
        gaintune::execute::Kind::Check,
        &format!(
            r#"{{"robot": {robot_for_check}, {gains}, "q_d": [{}, {}], "q0": [{}, {}], "u_max": [1e5, 1e5]}}"#,
            q_d[0], q_d[1], q0[0], q0[1]
        ),
    );
    prop_assume!(check["certified"] == true);
    prop_assert_eq!(&check["bounds"]["detail"]["domain_kind"], "motion");
    let region: Vec<[f64; 2]> =
        serde_json::from_value(check["bounds"]["detail"]["domain"].clone()).expect("the box");
    let torque_bound: Vec<f64> = serde_json::from_value(check["torque_on_set"]["bound"].clone())
        .expect("the torque on the set");
    let starts = farthest_rest_starts(&q0, &q_d, &[kp, kp]);
    runs_stay_in_the_set(robot, gains, &q_d, &starts, &region, &torque_bound)
}

fn answer(kind: gaintune::execute::Kind, request: &str) -> serde_json::Value {
    common::answer(kind, &serde_json::from_str(request).expect("JSON"))
}

proptest! {
    #![proptest_config(config(4))]

    /// Issue #28: the PID certified on bounds proved over the motion's box only
    /// (`bounds_options.domain: "motion"`, laws::arimoto::region). The claim is that
    /// every state of the sublevel set {W ≤ W(0)} stays inside the box. Runs from
    /// the certified start and from the set's farthest starts at rest (all of W(0)
    /// on one joint, ±√(2W(0)/bᵢ); states with velocity or an integral reach up to
    /// √(2W(0)/dᵢ), which `simulate` cannot start from: a review probed those with
    /// its own integrator) must stay inside the box the bounds were proved on, and
    /// close in on the target.
    #[test]
    fn motion_region_certificates_keep_every_run_inside_their_box(
        robot in arm(),
        q_d in posture(),
        direction in 0.0f64..std::f64::consts::TAU,
        (kd_rate, kp_excess, ki_share, step) in (5.0f64..40.0, 2.0f64..20.0, 0.05f64..0.6, 0.05f64..0.8),
    ) {
        let b = bounds(&robot);
        let (kp, kd, ki) = arimoto_pid_gains(&b, kd_rate, kp_excess, ki_share);
        let q0 = [q_d[0] + step * direction.cos(), q_d[1] + step * direction.sin()];
        let robot_motion = robot.replacen('{', r#"{"bounds_options": {"domain": "motion"}, "#, 1);
        let gains = format!(r#""controller": {{"law": "pid_gravity_compensation", "kp": {kp}, "kd": {kd}, "ki": {ki}}}"#);
        box_certificate_runs_stay_in_the_set(&robot_motion, &robot, &gains, q_d, q0, kp)?;
    }

    /// Item 5 of issue #28 on three joints: Arimoto–Miyazaki's own 3-DOF arm
    /// (base about the vertical, two links in a vertical plane) with random
    /// parameters, targets and steps. A motion certificate's runs from q0 and from
    /// the set's farthest starts at rest stay inside the box, command no more than
    /// the torque proved on the set, and close in on the target.
    #[test]
    fn motion_region_certificates_hold_on_a_random_three_joint_arm(
        (m2, m3, l2, l3, c2, c3) in (0.5f64..10.0, 0.3f64..6.0, 0.2f64..0.9, 0.2f64..0.9, 0.1f64..0.9, 0.1f64..0.9),
        (i1, i2, i3) in (0.01f64..0.3, 0.02f64..0.3, 0.02f64..0.3),
        q_d in (-3.0f64..3.0, -3.0f64..3.0, -3.0f64..3.0),
        direction in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
        (kd_rate, kp_excess, ki_share, step) in (5.0f64..40.0, 2.0f64..20.0, 0.05f64..0.6, 0.05f64..0.6),
    ) {
        let robot = format!(
            r#"{{"preset": "arimoto_3dof", "params": {{"m2": {m2}, "m3": {m3}, "l2": {l2}, "l3": {l3}, "s2": {}, "s3": {}, "I1z": {}, "I2x": {}, "I2y": {}, "I2z": {}, "I3x": {}, "I3y": {}, "I3z": {}}}}}"#,
            c2 * l2, c3 * l3,
            i1 * m2 * l2 * l2,
            i2 * m2 * l2 * l2, i2 * m2 * l2 * l2, 0.1 * i2 * m2 * l2 * l2,
            i3 * m3 * l3 * l3, i3 * m3 * l3 * l3, 0.1 * i3 * m3 * l3 * l3,
        );
        let b = bounds(&robot);
        let (kp, kd, ki) = arimoto_pid_gains(&b, kd_rate, kp_excess, ki_share);
        let q_d = [q_d.0, q_d.1, q_d.2];
        let norm = (direction.0 * direction.0 + direction.1 * direction.1 + direction.2 * direction.2).sqrt();
        prop_assume!(norm > 1e-3);
        let d = [direction.0 / norm, direction.1 / norm, direction.2 / norm];
        let q0: Vec<f64> = (0..3).map(|i| q_d[i] + step * d[i]).collect();
        let list = |q: &[f64]| format!("[{}, {}, {}]", q[0], q[1], q[2]);
        let robot_motion = robot.replacen('{', r#"{"bounds_options": {"domain": "motion"}, "#, 1);
        let gains = format!(r#""controller": {{"law": "pid_gravity_compensation", "kp": {kp}, "kd": {kd}, "ki": {ki}}}"#);
        let check = answer(
            gaintune::execute::Kind::Check,
            &format!(r#"{{"robot": {robot_motion}, {gains}, "q_d": {}, "q0": {}, "u_max": [1e5, 1e5, 1e5]}}"#, list(&q_d), list(&q0)),
        );
        prop_assume!(check["certified"] == true);
        let region: Vec<[f64; 2]> = serde_json::from_value(check["bounds"]["detail"]["domain"].clone())
            .expect("the box");
        let torque_bound: Vec<f64> = serde_json::from_value(check["torque_on_set"]["bound"].clone())
            .expect("the torque on the set");
        let starts = farthest_rest_starts(&q0, &q_d, &[kp, kp, kp]);
        runs_stay_in_the_set(&robot, &gains, &q_d, &starts, &region, &torque_bound)?;
    }

    /// Item 5 of issue #28 for `tune`: random planar 2R arms and tasks, tuned on the
    /// motion's box (the default from a given q0). A certified tune's gains, run from
    /// q0 and from the set's farthest starts at rest (all of W(0) on one joint), stay
    /// inside the box its bounds were proved on, command no more than the torque
    /// bounded on the set, and close in on the target.
    #[test]
    fn motion_tunes_keep_every_run_inside_their_box(
        robot in arm(),
        q_d in posture(),
        direction in 0.0f64..std::f64::consts::TAU,
        step in 0.05f64..0.8,
    ) {
        let q0 = [q_d[0] + step * direction.cos(), q_d[1] + step * direction.sin()];
        let tune = answer(
            gaintune::execute::Kind::Tune,
            &format!(
                r#"{{"robot": {robot}, "controller": {{"law": "pid_gravity_compensation"}}, "q_d": [{}, {}], "q0": [{}, {}], "u_max": [400, 200], "tuning": {{"max_simulations": 20}}}}"#,
                q_d[0], q_d[1], q0[0], q0[1]
            ),
        );
        prop_assume!(tune["certified"] == true);
        prop_assert_eq!(&tune["bounds"]["detail"]["domain_kind"], "motion");
        let region: Vec<[f64; 2]> = serde_json::from_value(tune["bounds"]["detail"]["domain"].clone())
            .expect("the box");
        let torque_bound: Vec<f64> = serde_json::from_value(tune["stability"]["torque_on_set"]["bound"].clone())
            .expect("the torque on the set");
        let gains = &tune["gains"];
        let kp: Vec<f64> = serde_json::from_value(gains["kp"].clone()).expect("kp");
        let controller = format!(
            r#""controller": {{"law": "pid_gravity_compensation", "kp": {}, "kd": {}, "ki": {}}}"#,
            gains["kp"], gains["kd"], gains["ki"]
        );
        let starts = farthest_rest_starts(&q0, &q_d, &kp);
        runs_stay_in_the_set(&robot, &controller, &q_d, &starts, &region, &torque_bound)?;
    }
}

proptest! {
    #![proptest_config(config(4))]

    /// Issue #28: motors go through the motion's argument (laws::arimoto::region,
    /// "Through DC motors"). Random planar 2R arms driven through geared DC motors
    /// without inductance: the loop is the law's with A + G (back-EMF) and M + D
    /// (the rotors' N²J_m), so a check on the motion's box certifies it on the box's
    /// bounds of M + D. Runs of the motor-driven plant from q0 and from the set's
    /// farthest starts at rest stay inside the box, command (τ_c, what u_max
    /// clamps) no more than the torque bounded on the set, and close in on the
    /// target.
    #[test]
    fn motion_certificates_through_dc_motors_keep_every_run_inside_their_box(
        robot in arm(),
        q_d in posture(),
        direction in 0.0f64..std::f64::consts::TAU,
        (kd_rate, kp_excess, ki_share, step) in (3.0f64..30.0, 2.0f64..20.0, 0.05f64..0.6, 0.05f64..0.8),
        (resistance, torque_constant, gear_ratio, rotor_inertia) in (1.0f64..5.0, 0.01f64..0.05, 10.0f64..60.0, 0.0f64..3e-5),
    ) {
        let mut b = bounds(&robot);
        // Gains for M + D: the rotors raise λ_max{M} by at most N²J_m.
        b.lambda_max += gear_ratio * gear_ratio * rotor_inertia;
        let (kp, kd, ki) = arimoto_pid_gains(&b, kd_rate, kp_excess, ki_share);
        let q0 = [q_d[0] + step * direction.cos(), q_d[1] + step * direction.sin()];
        let motors = format!(
            r#""motors": {{"resistance": {resistance}, "torque_constant": {torque_constant}, "gear_ratio": {gear_ratio}, "rotor_inertia": {rotor_inertia}}}"#
        );
        let gains = format!(
            r#""controller": {{"law": "pid_gravity_compensation", "kp": {kp}, "kd": {kd}, "ki": {ki}}}, {motors}"#
        );
        box_certificate_runs_stay_in_the_set(&robot, &robot, &gains, q_d, q0, kp)?;
    }

    /// Issue #28: viscous friction on the motion's box is the loop's damping, A + F_v
    /// (laws::arimoto::region, "Viscous friction"). Random planar 2R arms with random
    /// viscous friction and gains built for A + F_v (the law's own A may be below
    /// λ_max{M}): runs of the plant with that friction, from q0 and from the set's
    /// farthest starts at rest, stay inside the box, command no more than the
    /// torque bounded on the set, and close in on the target.
    #[test]
    fn motion_certificates_with_viscous_friction_keep_every_run_inside_their_box(
        robot in arm(),
        q_d in posture(),
        direction in 0.0f64..std::f64::consts::TAU,
        (kd_rate, kp_excess, ki_share, step) in (3.0f64..30.0, 2.0f64..20.0, 0.05f64..0.6, 0.05f64..0.8),
        (friction_share, f2) in (0.0f64..0.9, 0.0f64..2.0),
    ) {
        let b = bounds(&robot);
        let (kp, kd, ki) = arimoto_pid_gains(&b, kd_rate, kp_excess, ki_share);
        // Part of the damping is the plant's: the law's A is kd·(1 − share).
        let viscous = [friction_share * kd, f2 * b.lambda_max];
        let q0 = [q_d[0] + step * direction.cos(), q_d[1] + step * direction.sin()];
        let gains = format!(
            r#""controller": {{"law": "pid_gravity_compensation", "kp": {kp}, "kd": {}, "ki": {ki}}}, "friction": {{"viscous": [{}, {}]}}"#,
            kd * (1.0 - friction_share), viscous[0], viscous[1]
        );
        box_certificate_runs_stay_in_the_set(&robot, &robot, &gains, q_d, q0, kp)?;
    }

    /// Issue #28 ("disturbance goes through the same argument"; laws::arimoto::region,
    /// "Under a disturbance"): a constant bias and a payload range on the motion's
    /// box. The certificate's set is {W ≤ W_s} with W(x(0)) at ξ(0) = C⁻¹d and the
    /// worst payload. Runs of the biased plant from q0 at the nominal payload and at
    /// both ends of the range, and from the set's farthest starts at rest (all of
    /// W_s on one joint: ½bᵢs² + s·dᵢ + ½αΣⱼdⱼ²/cⱼ = W_s, both roots, with the
    /// nominal payload, where d is the bias exactly), stay inside the box, command no
    /// more than the torque bounded on the set, and close in on the target.
    #[test]
    fn motion_certificates_under_a_bias_and_a_payload_range_keep_every_run_inside_their_box(
        robot in arm(),
        q_d in posture(),
        direction in 0.0f64..std::f64::consts::TAU,
        (kd_rate, kp_excess, ki_share, step) in (5.0f64..40.0, 2.0f64..20.0, 0.05f64..0.6, 0.05f64..0.8),
        (bias_size, negative, payload, spread) in (0.05f64..2.0, prop::bool::ANY, 0.0f64..4.0, 0.0f64..1.0),
    ) {
        let b = bounds(&robot);
        let (kp, kd, ki) = arimoto_pid_gains(&b, kd_rate, kp_excess, ki_share);
        let q0 = [q_d[0] + step * direction.cos(), q_d[1] + step * direction.sin()];
        // A bias of 5 % to 2 × the start's spring force, of either sign.
        let bias_share = if negative { -bias_size } else { bias_size };
        let bias = [bias_share * kp * step, -0.5 * bias_share * kp * step];
        let range = [payload * (1.0 - spread), payload * (1.0 + spread)];
        let loaded = robot.replacen(
            '{',
            &format!(r#"{{"payload": {{"mass": {payload}, "range": [{}, {}]}}, "#, range[0], range[1]),
            1,
        );
        let gains = format!(
            r#""controller": {{"law": "pid_gravity_compensation", "kp": {kp}, "kd": {kd}, "ki": {ki}}}, "disturbance": {{"bias": [{}, {}]}}"#,
            bias[0], bias[1]
        );
        let check = answer(
            gaintune::execute::Kind::Check,
            &format!(
                r#"{{"robot": {loaded}, {gains}, "q_d": [{}, {}], "q0": [{}, {}], "u_max": [1e5, 1e5]}}"#,
                q_d[0], q_d[1], q0[0], q0[1]
            ),
        );
        prop_assume!(check["certified"] == true);
        prop_assert_eq!(&check["bounds"]["detail"]["domain_kind"], "motion");
        let ids = check["conditions"].to_string();
        prop_assert!(ids.contains("arimoto.disturbance_alpha"), "{}", ids);
        let region: Vec<[f64; 2]> =
            serde_json::from_value(check["bounds"]["detail"]["domain"].clone()).expect("the box");
        let torque_bound: Vec<f64> = serde_json::from_value(check["torque_on_set"]["bound"].clone())
            .expect("the torque on the set");
        let alpha = check["alpha_interval"][0].as_f64().expect("α");
        // W_s as the domain states it: "{W ≤ W_s}".
        let domain = check["domain"].as_str().expect("domain");
        let level: f64 = domain
            .split("{W ≤ ")
            .nth(1)
            .and_then(|t| t.split('}').next())
            .and_then(|t| t.parse().ok())
            .unwrap_or_else(|| panic!("no level in {domain}"));
        let integral = 0.5 * alpha * (bias[0] * bias[0] + bias[1] * bias[1]) / ki;
        let mut starts = vec![q0.to_vec()];
        for (i, d) in bias.iter().enumerate() {
            // ½·kp·s² + d·s + integral = 0.999·W_s.
            let disc = d * d - 2.0 * kp * (integral - 0.999 * level);
            // None on this joint's axis: the set's level is below the least W there
            // (the bias pulls the start's W down off the axis).
            if disc <= 0.0 {
                continue;
            }
            for root in [(-d - disc.sqrt()) / kp, (-d + disc.sqrt()) / kp] {
                let mut s = q_d.to_vec();
                s[i] += root;
                starts.push(s);
            }
        }
        // Long enough for the integral to learn the bias: six of its time constants.
        let t_final = Some((6.0 * kp / ki).clamp(20.0, 600.0));
        runs_stay_in_the_set_with(&loaded, &gains, &q_d, &starts, &region, &torque_bound, t_final)?;
        for end in range {
            let plant = format!(r#"{gains}, "plant": {{"payload_mass": {end}}}"#);
            runs_stay_in_the_set_with(&loaded, &plant, &q_d, &[q0.to_vec()], &region, &torque_bound, t_final)?;
        }
    }
}
