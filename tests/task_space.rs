//! Arimoto–Miyazaki Sec. 4 (issue #16): the task-space PID (54), through the
//! dispatcher as every edge reaches it. Never certified (the paper's domain is not
//! sized): each test holds a claim of `laws::task_space`'s module doc to a run.

use gaintune::execute::{self, Kind};
use gaintune::laws::task_space::answer::TaskSpaceRun;
use gaintune::outcome::TaskSpaceResponse;
use gaintune::sim::Status;
use gaintune::work::WorkLimit;

fn answer(kind: Kind, json: &str) -> TaskSpaceResponse {
    match execute::execute(kind, json, &WorkLimit::none()) {
        Ok((o, _)) => match o.downcast_ref::<TaskSpaceResponse>() {
            Some(r) => r.clone(),
            None => panic!("not a task-space answer: {o:?}"),
        },
        Err(e) => panic!("invalid: {e}"),
    }
}

fn errors(kind: Kind, json: &str) -> Vec<(String, String)> {
    match execute::execute(kind, json, &WorkLimit::none()) {
        Ok(_) => panic!("accepted: {json}"),
        Err(e) => e
            .errors
            .iter()
            .map(|f| (f.pointer.clone(), f.detail.clone()))
            .collect(),
    }
}

fn run(r: &TaskSpaceResponse) -> &TaskSpaceRun {
    r.verification.as_ref().expect("a run")
}

/// The Pelican (a planar 2R in the base's x–y plane) on x and y: n = m = 2.
fn pelican(gains: &str, extra: &str) -> String {
    format!(
        r#"{{"robot": {{"preset": "pelican"}}, "controller": {{"law": "task_space_pid", "task_axes": ["x", "y"], {gains}}}, "q0": [0.3, 0.5], "y_d": [0.3, 0.2]{extra}}}"#
    )
}

const PD: &str = r#""kd": [2, 1], "kp": 300, "ki": 0"#;
const PID: &str = r#""kd": [2, 1], "kp": 300, "ki": 60"#;

fn ur5(controller: &str, extra: &str) -> String {
    let urdf = serde_json::to_string(include_str!("fixtures/ur5.urdf")).expect("string");
    format!(
        r#"{{"robot": {{"urdf": {urdf}, "bounds_method": "sampled"}}, "controller": {{"law": "task_space_pid"{controller}}}, "q0": [0, -1.2, 1.5, -1.9, -1.57, 0], "y_d": [0.4, 0.2, 0.3]{extra}}}"#
    )
}

/// C = 0 (Takegaki–Arimoto): V = ½θ̇ᵀMθ̇ + ½eᵀBe has V̇ = −θ̇ᵀAθ̇ exactly, so with
/// exact compensation and the torque delivered V never rises, and the tip reaches
/// y₀ (J stays regular on this motion).
#[test]
fn the_pd_energy_never_rises_and_the_tip_reaches_the_target() {
    let r = answer(Kind::Simulate, &pelican(PD, ""));
    assert!(!r.certified);
    assert_eq!(r.reasons, vec!["task_space.no_certificate"]);
    let v = run(&r);
    assert_eq!(v.status, Status::Settled, "{:?}", v.notes);
    assert!(v.passed);
    assert!(v.final_error < 1e-9, "{}", v.final_error);
    for (y, d) in v.final_y.iter().zip(&r.y_d) {
        assert!((y - d).abs() < 1e-9);
    }
    let l = v.lyapunov.as_ref().expect("W");
    assert_eq!(l.alpha, 0.0);
    assert!(l.nonincreasing, "rise {}", l.largest_increase);
    // The energy falls by the damping's work: it ends at (nearly) zero.
    let (first, last) = (
        l.values[0].expect("defined"),
        l.values.last().copied().flatten().expect("defined"),
    );
    assert!(first > 1.0 && last < 1e-9 * first, "{first} → {last}");
    assert!(v.singularity.nonsingular);
    assert!(v.settling_time.is_some_and(|t| t > 0.1 && t < 3.0));
}

/// The point of the integral term, in task space: with a payload the controller does
/// not know, the PD stops where JᵀBe = ĝ − g (the identity checked at its end
/// posture), and the PID removes the offset.
#[test]
fn the_integral_term_removes_the_offset_of_a_payload_error() {
    use gaintune::model::dynamics::{gravity_torque, tip_jacobian};
    use gaintune::model::presets::Planar2r;
    let extra = r#", "plant": {"payload_mass": 0.5}, "t_final": 20"#;
    let pd = answer(Kind::Simulate, &pelican(PD, extra));
    let v = run(&pd);
    assert_eq!(v.status, Status::NotSettled);
    assert!(v.final_error > 0.01, "{}", v.final_error);
    assert!(
        v.final_joint_speed < 1e-6,
        "at rest: {}",
        v.final_joint_speed
    );
    assert!(
        v.notes.iter().any(|n| n.contains("offset")),
        "{:?}",
        v.notes
    );
    // At rest: 0 = ĝ(θ) − g(θ) − JᵀBe, so Jᵀ·300·e = ĝ − g.
    let nominal = Planar2r::PELICAN.model("pelican").expect("preset");
    let plant = nominal.with_payload(0.5).expect("payload");
    let q = &v.final_q;
    let (_, jac) = tip_jacobian(&nominal, q);
    let e: Vec<f64> = v.final_y.iter().zip(&pd.y_d).map(|(y, d)| y - d).collect();
    let (g_hat, g) = (gravity_torque(&nominal, q), gravity_torque(&plant, q));
    for k in 0..2 {
        let pull = 300.0 * (jac[(0, k)] * e[0] + jac[(1, k)] * e[1]);
        assert!(
            (pull - (g_hat[k] - g[k])).abs() < 1e-6,
            "joint {k}: JᵀBe = {pull}, ĝ − g = {}",
            g_hat[k] - g[k]
        );
    }
    let pid = answer(Kind::Simulate, &pelican(PID, extra));
    let v = run(&pid);
    assert_eq!(v.status, Status::Settled, "{:?}", v.notes);
    assert!(v.final_error < 1e-3, "{}", v.final_error);
    // W is the exact-compensation function: the answer says a rise is no evidence.
    assert!(
        v.notes
            .iter()
            .any(|n| n.contains("exact gravity compensation"))
    );
}

/// n > m: the UR5's six joints on the tip's x, y, z. The tip reaches y₀, the energy
/// never rises, and J stays regular; the end posture is one of a manifold, reported.
#[test]
fn a_redundant_arm_reaches_the_target_on_its_self_motion_manifold() {
    let r = answer(
        Kind::Simulate,
        &ur5(r#", "kd": [40, 40, 20, 5, 5, 2], "kp": 2000, "ki": 0"#, ""),
    );
    assert_eq!(r.axes.len(), 3);
    assert_eq!(r.joints.len(), 6);
    let v = run(&r);
    assert_eq!(v.status, Status::Settled, "{:?}", v.notes);
    assert!(v.final_error < 1e-6);
    assert!(v.lyapunov.as_ref().is_some_and(|l| l.nonincreasing));
    assert!(v.singularity.nonsingular);
    assert!(v.singularity.least > 0.1, "{:?}", v.singularity);
    assert_eq!(v.final_q.len(), 6);
    // The bounds were sampled: the answer says conditions 1–2 rest on an estimate.
    assert!(r.notes.iter().any(|n| n.contains("sampled")));
}

/// `task_space.alpha_interval`: holds for moderate integral gains, fails when
/// maxᵢ cᵢ/bᵢ ≥ λ_m{A}/λ_max{M} (λ_max{M} of the Pelican is 0.365 kg m², so
/// λ_m{A} = 1 gives α_hi = 2.74 and c/b = 3 fails it).
#[test]
fn the_alpha_interval_holds_and_fails() {
    let holds = answer(Kind::Check, &pelican(PID, ""));
    let c = &holds.conditions[0];
    assert_eq!(c.id, "task_space.alpha_interval");
    assert!(c.holds);
    let [lo, hi] = holds.alpha_interval.expect("nonempty");
    assert!((lo - 0.2).abs() < 1e-12, "α_lo = c/b = 60/300: {lo}");
    assert!(
        (hi - 1.0 / holds.bounds.lambda_max).abs() < 1e-12,
        "α_hi = λ_m{{A}}/λ_max{{M}}: {hi}"
    );
    assert!(holds.verification.is_none(), "check runs no simulation");
    let fails = answer(
        Kind::Check,
        &pelican(r#""kd": [2, 1], "kp": 300, "ki": 900"#, ""),
    );
    assert!(!fails.conditions[0].holds);
    assert!(fails.alpha_interval.is_none());
    assert!(
        fails
            .reasons
            .iter()
            .any(|r| r == "task_space.alpha_interval")
    );
}

/// `task_space.jacobian_full_rank_at_start`: the Pelican stretched out (θ₂ = 0) is
/// singular for (x, y); a bent start is not. From the singular start, the run is
/// flagged `verification.singular_posture` whatever it does after.
#[test]
fn a_singular_start_fails_the_rank_condition() {
    let bent = answer(Kind::Check, &pelican(PD, ""));
    assert!(bent.conditions[1].holds);
    let straight = pelican(PD, "").replace(r#""q0": [0.3, 0.5]"#, r#""q0": [0.3, 0.0]"#);
    let r = answer(Kind::Simulate, &straight);
    assert_eq!(r.conditions[1].id, "task_space.jacobian_full_rank_at_start");
    assert!(!r.conditions[1].holds);
    assert!(r.conditions[1].lhs < 1e-12);
    assert!(
        r.reasons
            .iter()
            .any(|x| x == "verification.singular_posture")
    );
    assert!(
        run(&r)
            .notes
            .iter()
            .any(|n| n.contains("singular at the start"))
    );
}

/// A target out of reach (the Pelican reaches 0.52 m): the PD stretches the arm
/// into the singular posture and stops there; the answer shows σ_min falling to 0
/// and does not call the run settled.
#[test]
fn an_unreachable_target_is_an_answer_with_the_singularity_shown() {
    let far = pelican(PD, "").replace(r#""y_d": [0.3, 0.2]"#, r#""y_d": [1.0, 0.2]"#);
    let r = answer(Kind::Simulate, &far);
    let v = run(&r);
    assert_eq!(v.status, Status::NotSettled);
    assert!(!v.singularity.nonsingular);
    assert!(v.singularity.least < 1e-3 * v.singularity.at_start);
    assert!(r.reasons.iter().any(|x| x == "verification.not_settled"));
    assert!(
        r.reasons
            .iter()
            .any(|x| x == "verification.singular_posture")
    );
    // Pulled past its reach the arm swings about the straight posture: σ_min falls
    // to 0 there, or det J changes sign between readings.
    assert!(
        v.notes.iter().any(|n| n.contains("singular posture")),
        "{:?}",
        v.notes
    );
}

/// `tune` designs gains meeting conditions 1–2 by construction, and chooses the
/// least bandwidth that settles within `settle_within` inside u_max: every lower
/// bandwidth tried was not admissible.
#[test]
fn tune_chooses_the_least_admissible_bandwidth_with_a_nonempty_alpha_interval() {
    let r = answer(
        Kind::Tune,
        &ur5(
            "",
            r#", "u_max": [150, 150, 150, 28, 28, 28], "tuning": {"settle_within": 3}"#,
        ),
    );
    let t = r.tuning.as_ref().expect("tuning");
    assert!(t.admissible, "{:?}", t.candidates);
    let omega = t.omega.expect("chosen");
    for c in &t.candidates {
        if c.omega < omega {
            assert!(!c.admissible, "{c:?} is lower and admissible");
        }
    }
    assert!(r.conditions.iter().all(|c| c.holds), "{:?}", r.conditions);
    let v = run(&r);
    assert!(v.passed);
    assert!(!v.torque_limit_exceeded);
    assert!(v.settling_time.is_some_and(|s| s <= 3.0));
    assert_eq!(r.reasons, vec!["task_space.no_certificate"]);
}

/// Bad input names its field: the task's own fields and the others' refused.
#[test]
fn invalid_task_space_requests_name_their_fields() {
    let cases: Vec<(Kind, String, &str)> = vec![
        (
            Kind::Check,
            pelican(PD, "").replace(r#", "y_d": [0.3, 0.2]"#, ""),
            "/y_d",
        ),
        (
            Kind::Check,
            pelican(PD, "").replace(r#""y_d": [0.3, 0.2]"#, r#""y_d": [0.3, 0.2, 0.1]"#),
            "/y_d",
        ),
        (
            Kind::Check,
            pelican(PD, "").replace(r#"["x", "y"]"#, r#"["x", "y", "z"]"#),
            "/controller/task_axes",
        ),
        (
            Kind::Check,
            pelican(PD, "").replace(r#"["x", "y"]"#, r#"["x", "x"]"#),
            "/controller/task_axes/1",
        ),
        (
            Kind::Check,
            pelican(PD, "").replace(r#"["x", "y"]"#, r#"["x", "w"]"#),
            "/controller/task_axes/1",
        ),
        (
            Kind::Check,
            pelican(r#""kd": [2, -1], "kp": 300, "ki": 0"#, ""),
            "/controller/kd/1",
        ),
        (
            Kind::Check,
            pelican(r#""kd": [2, 1], "kp": [300], "ki": 0"#, ""),
            "/controller/kp",
        ),
        (Kind::Check, pelican(r#""kd": [2, 1], "kp": 300"#, ""), "/controller/ki"),
        (Kind::Check, pelican(PD, r#", "q_d": [0.1, 0.2]"#), "/q_d"),
        (Kind::Check, pelican(PD, r#", "t_final": 2"#), "/t_final"),
        (Kind::Simulate, pelican(PD, r#", "motors": {}"#), "/motors"),
        (Kind::Tune, pelican(PD, ""), "/controller/kd"),
        (
            Kind::Check,
            pelican(PD, "").replace(r#""y_d": [0.3, 0.2]"#, r#""y_d": [0.3, 1e5]"#),
            "/y_d/1",
        ),
        (
            Kind::Check,
            r#"{"robot": {"bounds": {"dof": 2, "lambda_max": 1, "k_c": 1, "k_g": 1}}, "controller": {"law": "task_space_pid", "kd": 1, "kp": 1, "ki": 0}, "y_d": [0, 0, 0]}"#.into(),
            "/robot/bounds",
        ),
        // The other laws refuse the task's fields.
        (
            Kind::Check,
            r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pd_gravity_compensation", "kp": 10, "kd": 1}, "q_d": [0.1, 0.2], "y_d": [0.3, 0.2]}"#.into(),
            "/y_d",
        ),
        (
            Kind::Check,
            r#"{"robot": {"preset": "pelican"}, "controller": {"law": "pd_gravity_compensation", "kp": 10, "kd": 1, "task_axes": ["x"]}, "q_d": [0.1, 0.2]}"#.into(),
            "/controller/task_axes",
        ),
    ];
    for (kind, json, pointer) in cases {
        let e = errors(kind, &json);
        assert!(
            e.iter().any(|(p, _)| p == pointer),
            "{pointer} not named for {json}: {e:?}"
        );
    }
}

/// The engine's integral state has the controller's dimension: ξ ∈ ℝᵐ with
/// ξ̇ = F(θ) − y₀, integrated with the state. A running cost ∫eₓ dt integrated by the
/// same scheme ends equal to ξₓ.
#[test]
fn the_integral_state_is_the_task_errors_integral() {
    use gaintune::laws::task_space::{Axis, TaskSpaceGains, TaskSpacePid, TaskTarget};
    use gaintune::model::presets::Planar2r;
    use gaintune::sim::Method;
    use gaintune::sim::closed_loop::{self, Integrand, Plant, Settings};
    use gaintune::sim::integrate::Budget;
    let model = Planar2r::PELICAN.model("pelican").expect("preset");
    let target = TaskTarget {
        axes: vec![Axis::X, Axis::Y],
        y_d: vec![0.3, 0.2],
    };
    let gains = TaskSpaceGains {
        kd: vec![2.0, 1.0],
        kp: vec![300.0, 300.0],
        ki: vec![60.0, 60.0],
    };
    struct ErrorX<'a>(&'a gaintune::model::Model, &'a TaskTarget);
    impl Integrand for ErrorX<'_> {
        fn rate(&self, q: &[f64], _qdot: &[f64], _q_d: &[f64], _nu_rate: &[f64]) -> f64 {
            self.1.error(self.0, q)[0]
        }
    }
    let mut pid = TaskSpacePid {
        model: &model,
        target: &target,
        gains: &gains,
    };
    let r = closed_loop::run(
        &Plant::rigid(&model),
        &mut pid,
        &[0.3, 0.5],
        &Settings {
            t_final: 1.0,
            method: Method::Dopri5 {
                rtol: 1e-10,
                atol: 1e-12,
            },
            budget: Budget {
                max_steps: 1_000_000,
                phase: None,
                divergence_limit: 1e6,
            },
        },
        &[&ErrorX(&model, &target)],
        &mut [],
    );
    assert_eq!(r.nu.len(), 2, "ξ has m = 2 entries");
    assert!(r.nu[0].abs() > 1e-3, "the error was integrated: {:?}", r.nu);
    assert!(
        (r.nu[0] - r.integrals[0]).abs() < 1e-12,
        "{} vs {}",
        r.nu[0],
        r.integrals[0]
    );
}

/// A seeded sweep of task-space PD runs on the Pelican (random damping, stiffness,
/// start and reachable target): with exact compensation and the torque delivered V
/// never rises, whatever the gains, and every run that stays regular reaches y₀.
#[test]
fn the_pd_energy_never_rises_over_a_seeded_sweep() {
    let mut seed: u64 = 0x5eed_0016;
    let mut next = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut reached = 0;
    for case in 0..24 {
        let kd = [0.2 + 4.0 * next(), 0.1 + 2.0 * next()];
        let kp = 20.0 + 800.0 * next();
        let q0 = [-1.5 + 3.0 * next(), 0.2 + 2.5 * next()];
        // A target inside the annulus the arm reaches (0.26 + 0.26 m links).
        let (r, phi) = (0.08 + 0.4 * next(), std::f64::consts::TAU * next());
        let json = format!(
            r#"{{"robot": {{"preset": "pelican"}}, "controller": {{"law": "task_space_pid", "task_axes": ["x", "y"], "kd": [{}, {}], "kp": {kp}, "ki": 0}}, "q0": [{}, {}], "y_d": [{}, {}], "t_final": 10}}"#,
            kd[0],
            kd[1],
            q0[0],
            q0[1],
            r * phi.cos(),
            r * phi.sin()
        );
        let a = answer(Kind::Simulate, &json);
        let v = run(&a);
        let l = v.lyapunov.as_ref().expect("V");
        let v0 = l.values[0].expect("V is defined everywhere");
        assert!(
            l.largest_increase <= 1e-9 * v0.max(1e-12),
            "case {case}: V rose by {} (V(0) = {v0}): {json}",
            l.largest_increase
        );
        if v.status == Status::Settled {
            assert!(v.final_error <= v.band);
            reached += 1;
        }
    }
    // Slow or singular cases may not settle in 10 s; most do.
    assert!(reached >= 12, "only {reached} of 24 reached the target");
}

/// Why the law gets no certificate, by counterexample: the α interval holds, J stays
/// regular, compensation is exact and the torque delivered, the run even settles,
/// and yet W (56) rises on the way (found by a seeded sweep of the Pelican; the run
/// reports condition 3 failing along it, the cross term the interval cannot see).
#[test]
fn conditions_1_and_2_alone_do_not_keep_w_from_rising() {
    let json = r#"{"robot": {"preset": "pelican"}, "controller": {"law": "task_space_pid", "task_axes": ["x", "y"], "kd": [2.8394, 1.9361], "kp": 438.545, "ki": 162.536}, "q0": [0.51423, 0.36008], "y_d": [-0.32222, -0.20757], "t_final": 10}"#;
    let r = answer(Kind::Simulate, json);
    assert!(r.conditions.iter().all(|c| c.holds), "{:?}", r.conditions);
    let v = run(&r);
    assert_eq!(v.status, Status::Settled);
    assert!(v.singularity.nonsingular);
    let l = v.lyapunov.as_ref().expect("W");
    assert!(
        !l.nonincreasing,
        "W did not rise: the counterexample is gone"
    );
    assert!(l.largest_increase > 1e-5, "{}", l.largest_increase);
    assert_eq!(l.quadratic_part_definite, Some(false));
    assert!(r.reasons == vec!["task_space.no_certificate"]);
}

// ------------------------------------------------ regressions from the fault probe

/// Regression (probe): the elbow flipped through its straight posture between two
/// 1 ms readings (q₂ from +0.05 to −0.02) and the run read `nonsingular`, `passed`.
/// det J changes sign there (n = m): the crossing is caught.
#[test]
fn a_singular_posture_crossed_between_readings_is_caught() {
    let r = answer(
        Kind::Simulate,
        &pelican(r#""kd": [6.32, 3.16], "kp": 3000, "ki": 60"#, "")
            .replace(r#""y_d": [0.3, 0.2]"#, r#""y_d": [0.3, -0.3]"#),
    );
    let v = run(&r);
    assert!(v.final_q[1] < 0.0, "the elbow flipped: {:?}", v.final_q);
    assert!(!v.singularity.nonsingular);
    assert!(!v.passed);
    assert_eq!(v.singularity.least, 0.0);
    assert!(
        r.reasons
            .iter()
            .any(|x| x == "verification.singular_posture")
    );
    assert!(v.notes.iter().any(|n| n.contains("det J changed sign")));
}

/// Regression (probe): kp = 1e-300 made α_lo = c/b infinite, written as null in a
/// condition; such gains are refused, by their entry.
#[test]
fn gains_below_the_floor_are_refused_by_their_entry() {
    let e = errors(
        Kind::Check,
        &pelican(r#""kd": [2, 1], "kp": [300, 1e-300], "ki": 1e12"#, ""),
    );
    assert!(e.iter().any(|(p, _)| p == "/controller/kp/1"), "{e:?}");
    let e = errors(
        Kind::Check,
        &pelican(PD, "").replace(r#""task_axes": ["x", "y"]"#, r#""task_axes": ["x"]"#),
    );
    let y_d = e.iter().find(|(p, _)| p == "/y_d").expect("/y_d named");
    assert!(y_d.1.contains("per task axis (m = 1)"), "{}", y_d.1);
}

/// Regression (probe): near a singular q0 the design's Λ exploded (4e14 N/m, every
/// candidate diverging) and tunes ran into the request's time limit; now there is
/// no design there, and an admissible search stops at its first admissible ω.
#[test]
fn tune_refuses_a_nearly_singular_start_and_stops_at_the_first_admissible_bandwidth() {
    let tune = |extra: &str| {
        format!(
            r#"{{"robot": {{"preset": "pelican"}}, "controller": {{"law": "task_space_pid", "task_axes": ["x", "y"]}}, "q0": [0.3, 0.5], "y_d": [0.3, 0.2]{extra}}}"#
        )
    };
    let near = answer(
        Kind::Tune,
        &tune("").replace(r#""q0": [0.3, 0.5]"#, r#""q0": [0.3, 1e-7]"#),
    );
    assert!(near.gains.is_none());
    assert!(near.reasons.iter().any(|r| r == "tuning.no_design"));
    assert!(near.notes.iter().any(|n| n.contains("no design")));
    let ok = answer(Kind::Tune, &tune(r#", "u_max": [150, 15]"#));
    let t = ok.tuning.as_ref().expect("tuning");
    assert!(t.admissible);
    assert!(t.candidates.last().is_some_and(|c| c.admissible));
    assert_eq!(t.candidates.iter().filter(|c| c.admissible).count(), 1);
    for g in ok
        .gains
        .iter()
        .flat_map(|g| g.kd.iter().chain(&g.kp).chain(&g.ki))
    {
        assert!(g.is_finite() && *g <= 1e12);
    }
}

/// Regressions (probe): a torque limit passed by a run that did not settle had no
/// reason; a diverged run reported its last sample's numbers and "W nonincreasing"
/// from one sample.
#[test]
fn a_torque_limit_and_a_divergence_are_reported_whatever_the_status() {
    let r = answer(Kind::Simulate, &pelican(PID, r#", "u_max": 1e-6"#));
    let v = run(&r);
    assert!(v.torque_limit_exceeded);
    assert!(
        r.reasons
            .iter()
            .any(|x| x == "verification.torque_limit_exceeded")
    );
    let r = answer(
        Kind::Simulate,
        &pelican(PID, r#", "integrator": {"method": "rk4", "dt": 0.5}"#),
    );
    let v = run(&r);
    assert_eq!(v.status, Status::Diverged);
    assert!(
        v.max_error >= v.final_error,
        "{} < {}",
        v.max_error,
        v.final_error
    );
    let l = v.lyapunov.as_ref().expect("W");
    assert!(!l.nonincreasing);
    assert_eq!(l.quadratic_part_definite, None);
    // dt beyond the run is refused.
    let e = errors(
        Kind::Simulate,
        &pelican(
            PID,
            r#", "t_final": 1, "integrator": {"method": "rk4", "dt": 2}"#,
        ),
    );
    assert!(e.iter().any(|(p, _)| p == "/integrator/dt"), "{e:?}");
}

/// Regressions (probe): at rest on its target the PD's energy is 0 and rounding
/// noise (3e-22) read as a rise; a run that passed through its band just before
/// t_final while moving fast read as settled.
#[test]
fn rounding_is_not_a_rise_and_a_pass_through_the_band_is_not_settling() {
    let at_target = pelican(PD, "").replace(
        r#""y_d": [0.3, 0.2]"#,
        r#""y_d": [0.4295312316029206, 0.2633478373658242]"#,
    );
    let r = answer(Kind::Simulate, &at_target);
    assert!(run(&r).lyapunov.as_ref().is_some_and(|l| l.nonincreasing));
    let passing = pelican(
        r#""kd": [0.3, 0.15], "kp": 300, "ki": 0"#,
        r#", "t_final": 1.48"#,
    );
    let r = answer(Kind::Simulate, &passing);
    let v = run(&r);
    assert!(v.final_error <= v.band, "it is in the band at the end");
    assert_eq!(v.status, Status::NotSettled);
    assert!(v.notes.iter().any(|n| n.contains("entered its band only")));
}
