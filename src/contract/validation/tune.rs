//! `tune` requests: Kasac's saturated PID (its Î minimised) and the gravity-compensated
//! laws (tuned over simulations), their verification time and the bounds' share of
//! the work limit.

#[allow(unused_imports)]
use super::*;

/// Validates a `tune` request of any law that tunes.
pub fn tune_request_within(
    raw: &RawRequest,
    limit: &WorkLimit,
) -> Result<TuneRequest, InvalidInput> {
    match raw.controller.as_ref().and_then(|c| c.law) {
        Some(law) if law.compensates_gravity() => {
            gravity_tune_problem(raw, law, limit).map(TuneRequest::GravityCompensated)
        }
        _ => tune_problem_within(raw, limit).map(TuneRequest::Kasac),
    }
}

/// The first recorded bound the model itself contradicts at one of a few postures
/// (the zero posture and 32 quasi-random ones over a full turn, a velocity each):
/// (field, the model's value there, q). A hash only says which model the bounds were
/// recorded for; this check costs a few dynamics passes and catches bounds that were
/// edited or made up. The nominal payload lies in the range the bounds cover.
pub(super) fn refuted_by_the_model(
    robot: &crate::robot::ModelRobot,
    b: &RobotBounds,
) -> Option<(&'static str, f64, Vec<f64>)> {
    let model = robot.nominal();
    let n = model.dof();
    // The postures lie in the domain the bounds were recorded over.
    let domain = crate::model::bounds::joint_domain(&model, robot.settings.domain).ok()?;
    let slack = |v: f64| 1e-9 * (1.0 + v.abs());
    (0..33u32).find_map(|k| {
        let unit = |i: usize, seed: usize| {
            let alpha = ((i + 2 + seed) as f64).sqrt().fract();
            (f64::from(k) * alpha).fract()
        };
        let q: Vec<f64> = (0..n)
            .map(|i| {
                let [lo, hi] = domain[i];
                if k == 0 && lo <= 0.0 && 0.0 <= hi {
                    0.0
                } else {
                    lo + unit(i, 0) * (hi - lo)
                }
            })
            .collect();
        let mut x: Vec<f64> = (0..n).map(|i| 2.0 * unit(i, 7) - 1.0).collect();
        if x.iter().all(|v| *v == 0.0) {
            x = vec![1.0; n];
        }
        let [lambda_max, lambda_min, k_c, k_g, k_m] =
            crate::model::bounds::quantities_at(&model, &q, &x);
        let over = |value: f64, bound: f64| value.is_finite() && value > bound + slack(bound);
        if over(lambda_max, b.mass_matrix_max_eigenvalue()) {
            return Some(("lambda_max", lambda_max, q));
        }
        if let Some(lo) = b.mass_matrix_min_eigenvalue()
            && lambda_min.is_finite()
            && lambda_min < lo - slack(lo)
        {
            return Some(("lambda_min", lambda_min, q));
        }
        if over(k_c, b.coriolis_bound()) {
            return Some(("k_c", k_c, q));
        }
        if over(k_g, b.gravity_lipschitz()) {
            return Some(("k_g", k_g, q));
        }
        match b.inertia_derivative_bound() {
            Some(bound) if over(k_m, bound) => Some(("k_m", k_m, q)),
            _ => None,
        }
    })
}

/// The longest verification a `tune` runs, s.
pub const MAX_VERIFICATION_T_FINAL: f64 = 600.0;

/// `t_final` of a `tune` request: the verification's simulated time, s (default
/// `default`), at least `at_least` (the requested settling time) and at most
/// [`MAX_VERIFICATION_T_FINAL`].
pub(super) fn verification_t_final(
    c: &mut Checker,
    raw: &RawRequest,
    default: f64,
    at_least: f64,
) -> Option<f64> {
    let t = c.optional("/t_final", raw.t_final, Sign::Positive, default)?;
    if t > MAX_VERIFICATION_T_FINAL {
        c.push(
            "/t_final",
            format!("must be at most {MAX_VERIFICATION_T_FINAL} s, got {t}"),
        );
        return None;
    }
    if t < at_least {
        c.push(
            "/t_final",
            format!("must be at least tuning.settle_within ({at_least} s), got {t}: the verification could not see the loop settle"),
        );
        return None;
    }
    Some(t)
}

/// What every `tune` validates the same way, whatever its law: no batch `kind`, no
/// `simulate` or `check` fields, no Bestaoui pole, the robot, `q_d` (required) and the
/// task fields (q0, τ, u_max).
#[allow(clippy::type_complexity)]
pub(super) fn tune_common(
    c: &mut Checker,
    raw: &RawRequest,
) -> (
    Option<RobotSource>,
    Option<usize>,
    Option<Vec<f64>>,
    (Option<Vec<f64>>, Option<f64>, Option<Option<Vec<f64>>>),
) {
    reject_kind(c, raw);
    reject_run_fields(c, raw, "used only by simulate");
    c.forbid(
        "/required_margin",
        &raw.required_margin,
        "used only by check (nearest certified gains)",
    );
    if let Some(ctl) = &raw.controller {
        c.forbid(
            "/controller/pole",
            &ctl.pole,
            "used only by the decentralised laws",
        );
    }
    reject_decentralised_fields(c, raw);
    let (source, dof) = robot_from(c, raw.robot.as_ref());
    let gravity_law = raw
        .controller
        .as_ref()
        .and_then(|ctl| ctl.law)
        .is_some_and(LawName::compensates_gravity);
    if !gravity_law {
        refuse_motion(c, source_model(source.as_ref()), "tune");
    }
    let q_d = match &raw.q_d {
        Some(q) => c.per_joint("/q_d", q, dof, Sign::Any),
        None => {
            c.push(
                "/q_d",
                "required: the target posture (rad), one number or one per joint",
            );
            None
        }
    };
    let task = task_fields(c, raw, dof);
    (source, dof, q_d, task)
}

pub(super) fn gravity_tune_problem(
    raw: &RawRequest,
    law: LawName,
    limit: &WorkLimit,
) -> Result<GravityTuneProblem, InvalidInput> {
    let mut c = Checker::new();
    let (source, dof, q_d, (q0, tau, u_max)) = tune_common(&mut c, raw);
    let disturbance = disturbance_spec(&mut c, raw, dof, law);
    let motors = motors_spec(
        &mut c,
        raw,
        dof,
        law,
        urdf_facts(source.as_ref()).and_then(crate::robot::UrdfFacts::reductions),
    );
    c.forbid(
        "/optimizer",
        &raw.optimizer,
        "Kasac's optimiser (saturated_pid); the gravity-compensated laws are tuned by \"tuning\"",
    );
    if matches!(source, Some(RobotSource::Given(_))) {
        c.push(
            "/robot",
            format!(
                "{} is tuned on a model (\"preset\" or \"urdf\"): the gains are shaped by M(q) and g(q) and verified by simulating it",
                law.name()
            ),
        );
    }
    let default_controller = RawController::default();
    let ctl = raw.controller.as_ref().unwrap_or(&default_controller);
    let computed = "computed by tune: remove it (use check to evaluate given gains)";
    c.forbid("/controller/kp", &ctl.kp, computed);
    c.forbid("/controller/kd", &ctl.kd, computed);
    c.forbid("/controller/ki", &ctl.ki, computed);
    let kasac_only = "Kasac's gain shaping (saturated_pid only)";
    c.forbid("/controller/kp_bar", &ctl.kp_bar, kasac_only);
    c.forbid("/controller/sigma_p", &ctl.sigma_p, kasac_only);
    c.forbid("/controller/s_max", &ctl.s_max, kasac_only);
    c.forbid("/controller/kd_ratio", &ctl.kd_ratio, kasac_only);
    c.forbid("/controller/ki_ratio", &ctl.ki_ratio, kasac_only);
    let u_max = match u_max {
        Some(Some(u)) => Some(u),
        Some(None) => {
            // The URDF's effort limits are what the drives deliver at most: say them
            // (they are not taken silently: a controller's limit may be lower).
            let efforts: Option<Vec<f64>> = urdf_facts(source.as_ref())
                .and_then(|f| f.joints.iter().map(|j| j.effort).collect());
            c.push(
                "/u_max",
                match efforts {
                    Some(e) => format!(
                        "required: the torque limit (N m), one number or one per joint; the gains are shaped so that the step's torque stays within it. The URDF's effort limits are {e:?}: give them, or your controller's lower ones"
                    ),
                    None => "required: the torque limit (N m), one number or one per joint; the gains are shaped so that the step's torque stays within it".to_string(),
                },
            );
            None
        }
        None => None,
    };
    if let (Some(qd), Some(q0)) = (&q_d, &q0)
        && qd == q0
    {
        c.push("/q_d", "equals q0: with no step there is nothing to tune");
    }
    let mut settings = crate::laws::arimoto::tune::GravityTuneSettings::new(law);
    let default_tuning = RawTuning::default();
    let t = raw.tuning.as_ref().unwrap_or(&default_tuning);
    let mut field = |name: &str, v: Option<f64>, lo: f64, hi: f64, unit: &str, out: &mut f64| {
        if let Some(v) = c.within(&format!("/tuning/{name}"), v, lo, hi, unit) {
            *out = v;
        }
    };
    field(
        "settle_within",
        t.settle_within,
        0.1,
        600.0,
        "s",
        &mut settings.settle_within,
    );
    field(
        "max_overshoot",
        t.max_overshoot,
        0.0,
        1.0,
        "(a fraction of the step)",
        &mut settings.max_overshoot,
    );
    field(
        "torque_headroom",
        t.torque_headroom,
        0.1,
        1.0,
        "(a fraction of u_max)",
        &mut settings.torque_headroom,
    );
    field(
        "margin",
        t.margin,
        0.0,
        10.0,
        "(relative)",
        &mut settings.margin,
    );
    field(
        "integral_ratio",
        t.integral_ratio,
        1.0,
        1000.0,
        "",
        &mut settings.integral_ratio,
    );
    let mut simulations = settings.max_simulations as f64;
    field(
        "max_simulations",
        t.max_simulations,
        1.0,
        1000.0,
        "simulations",
        &mut simulations,
    );
    if simulations.fract() != 0.0 {
        c.push(
            "/tuning/max_simulations",
            format!("must be an integer, got {simulations}"),
        );
    }
    settings.max_simulations = simulations as usize;
    let t_final = verification_t_final(
        &mut c,
        raw,
        (2.0 * settings.settle_within).max(sim_defaults::T_FINAL),
        settings.settle_within,
    );
    settings.run_t_final = t_final;
    let controller_rate = certified_controller_rate(&mut c, raw, law);
    within_joint_limits(&mut c, source.as_ref(), raw, q_d.as_deref(), q0.as_deref());
    explain_chain(&mut c, source.as_ref());
    let friction = friction_of(&mut c, raw, dof, urdf_facts(source.as_ref()));
    let resolved = resolve_by_domain(
        &mut c,
        source,
        (law, raw, friction.as_ref()),
        (limit, BOUNDS_SHARE_BEFORE_SIMULATION),
        |c, robot| {
            let (q0, q_d) = (q0.as_deref()?, q_d.as_deref()?);
            resolve_motion_start(c, robot, q0, q_d, limit, BOUNDS_SHARE_BEFORE_SIMULATION)
        },
    );
    let resolved =
        with_reflected_inertia(&mut c, resolved, motors.as_ref().and_then(Option::as_ref));
    let problem = (|| {
        let (bounds, model) = resolved?;
        Some(GravityTuneProblem {
            friction: friction?,
            bounds,
            model: model?,
            disturbance: disturbance?,
            motors: motors?,
            q_d: q_d?,
            q0: q0?,
            u_max: u_max?,
            tau: tau?,
            settings,
            verification_t_final: t_final?,
            controller_rate: controller_rate?,
        })
    })();
    c.finish(problem)
}

/// Validates a `tune` request.
pub fn tune_problem(raw: &RawRequest) -> Result<TuneProblem, InvalidInput> {
    tune_problem_within(raw, &WorkLimit::none())
}

/// The share of a request's time left that a model's bounds may use when a
/// simulation follows (tune's verification, simulate's run): the rest is the run's.
pub const BOUNDS_SHARE_BEFORE_SIMULATION: f64 = 0.75;

/// [`tune_problem`] within a request's work limit: a model's bounds use at most
/// [`BOUNDS_SHARE_BEFORE_SIMULATION`] of it, leaving the rest to the verification.
pub fn tune_problem_within(
    raw: &RawRequest,
    limit: &WorkLimit,
) -> Result<TuneProblem, InvalidInput> {
    let mut c = Checker::new();
    let (source, dof, q_d, (q0, tau, u_max)) = tune_common(&mut c, raw);
    let controller_rate = certified_controller_rate(&mut c, raw, LawName::SaturatedPid);
    let _ = disturbance_spec(&mut c, raw, dof, LawName::SaturatedPid);
    let _ = motors_spec(&mut c, raw, dof, LawName::SaturatedPid, None);
    let default_controller = RawController::default();
    let ctl = match &raw.controller {
        Some(ctl) => ctl,
        None => {
            c.push(
                "/controller",
                "required: e.g. {\"law\": \"saturated_pid\", \"kp\": 500}",
            );
            &default_controller
        }
    };
    let t_final = verification_t_final(&mut c, raw, sim_defaults::T_FINAL, 0.0);
    if matches!(source, Some(RobotSource::Given(_))) && raw.t_final.is_some() {
        c.push(
            "/t_final",
            "there is no verification on bounds alone: give a model (\"preset\" or \"urdf\") to simulate",
        );
    }
    let law = ctl.law.unwrap_or(LawName::SaturatedPid);
    if !law.law().is_some_and(|l| l.tunes()) {
        c.push(
            "/controller/law",
            format!(
                "tune_problem minimises Kasac's bound, defined for saturated_pid only; got {}: tune_request_within also tunes pd_gravity_compensation and pid_gravity_compensation, and check evaluates given gains",
                law.name()
            ),
        );
    }
    c.forbid(
        "/tuning",
        &raw.tuning,
        "the gravity-compensated laws' tuner; saturated_pid is tuned by \"optimizer\"",
    );
    c.forbid(
        "/controller/kd",
        &ctl.kd,
        "computed by tune: remove it (use check to evaluate given gains)",
    );
    c.forbid(
        "/controller/ki",
        &ctl.ki,
        "computed by tune: remove it (use check to evaluate given gains)",
    );
    let (kp_bar, sigma_p, s_max) = kasac::gain_shaping(&mut c, ctl, dof);
    let kd_ratio = c.per_joint_or(
        "/controller/kd_ratio",
        ctl.kd_ratio.as_ref(),
        dof,
        Sign::Positive,
        1.0,
    );
    let ki_ratio = c.per_joint_or(
        "/controller/ki_ratio",
        ctl.ki_ratio.as_ref(),
        dof,
        Sign::Positive,
        1.0,
    );
    let kd_ratio = ratio_spread(&mut c, "/controller/kd_ratio", kd_ratio);
    let ki_ratio = ratio_spread(&mut c, "/controller/ki_ratio", ki_ratio);

    let default_optimizer = RawOptimizer::default();
    let opt = raw.optimizer.as_ref().unwrap_or(&default_optimizer);
    let defaults = FixedPointSettings::default();
    let tolerance = match opt.tolerance {
        None => Some(defaults.tolerance),
        Some(t) if t.is_finite() && (1e-15..=1e-2).contains(&t) => Some(t),
        Some(t) => {
            c.push(
                "/optimizer/tolerance",
                format!("must be between 1e-15 and 1e-2, got {t}"),
            );
            None
        }
    };
    let max_iterations = match opt.max_iterations {
        None => Some(defaults.max_iterations),
        Some(m) if m.fract() == 0.0 && (1.0..=100_000.0).contains(&m) => Some(m as u32),
        Some(m) => {
            c.push(
                "/optimizer/max_iterations",
                format!("must be an integer from 1 to 100000, got {m}"),
            );
            None
        }
    };

    let kp_given = match &ctl.kp {
        Some(kp) => c
            .per_joint("/controller/kp", kp, dof, Sign::NonNegative)
            .map(Some),
        None => Some(None),
    };
    // K_P: given, or from u_max by (57).
    let kp = match (kp_given, &u_max, &q_d, &q0) {
        (Some(Some(kp)), _, _, _) => Some((kp, KpSource::Given)),
        (Some(None), Some(Some(u)), Some(qd), Some(q0)) => {
            let shaping = kp_bar.as_ref().zip(sigma_p);
            match shaping.and_then(|(bar, sigma)| {
                kasac::proportional_gain_from_torque_limit(u, qd, q0, bar, sigma)
            }) {
                Some(kp) => Some((kp, KpSource::TorqueLimitEq57)),
                None if shaping.is_none() => None,
                None => {
                    c.push(
                        "/u_max",
                        "K_P from u_max (Kasac (57)) needs a non-zero step q_d − q0",
                    );
                    None
                }
            }
        }
        (Some(None), Some(None), _, _) => {
            c.push(
                "/controller/kp",
                "required unless u_max is given (then K_P = u_max/max|q_d − q0|, Kasac (57))",
            );
            None
        }
        _ => None,
    };
    if let (Some(qd), Some(q0)) = (&q_d, &q0)
        && qd == q0
    {
        c.push("/q_d", "equals q0: with no step, Kasac's bound Î is zero for every gain and nothing can be tuned");
    }

    let formulas = match opt.formulas.as_deref() {
        None | Some("sufficient") => Some(kasac::Formulas::Sufficient),
        Some("as_printed") => Some(kasac::Formulas::AsPrinted),
        Some(other) => {
            c.push(
                "/optimizer/formulas",
                format!("must be \"sufficient\" or \"as_printed\", got {other:?}"),
            );
            None
        }
    };
    within_joint_limits(&mut c, source.as_ref(), raw, q_d.as_deref(), q0.as_deref());
    explain_chain(&mut c, source.as_ref());
    let friction = friction_of(&mut c, raw, dof, urdf_facts(source.as_ref()));
    let law_defaulted = ctl.law.is_none();
    let resolved = resolve_robot(&mut c, source, limit, BOUNDS_SHARE_BEFORE_SIMULATION);
    let problem = (|| {
        let (kp, kp_source) = kp?;
        let (bounds, model) = resolved?;
        Some(TuneProblem {
            friction: friction?,
            law_defaulted,
            bounds,
            model,
            kp,
            kp_source,
            kp_bar: kp_bar?,
            sigma_p: sigma_p?,
            saturation: Saturation::new(s_max?)?,
            kd_ratio: kd_ratio?,
            ki_ratio: ki_ratio?,
            q_d: q_d?,
            q0: q0?,
            tau: tau?,
            u_max: u_max?,
            fixed_point: FixedPointSettings {
                tolerance: tolerance?,
                max_iterations: max_iterations?,
            },
            cross_check: opt.cross_check.unwrap_or(true),
            formulas: formulas?,
            verification_t_final: t_final?,
            controller_rate: controller_rate?,
        })
    })();
    c.finish(problem)
}
