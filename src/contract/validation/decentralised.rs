//! Requests for Bestaoui's decentralised PD and PID (`laws::bestaoui`).

#[allow(unused_imports)]
use super::*;

/// Whether a request names one of Bestaoui's decentralised laws (such a request is
/// validated by [`decentralised_problem`], not by the other validators).
pub fn is_decentralised(raw: &RawRequest) -> bool {
    matches!(route_of(raw), Route::Decentralised(_))
}

/// Validates a request for the decentralised regulators (`tune`, `check` or
/// `simulate`): a model (the feedforward is Newton–Euler on it), q_d (the motion's
/// end) within the joint limits, q0, the motion's limits, the pole (required but for
/// `tune`) and Δ. Fields of the other laws are refused.
pub fn decentralised_problem(
    raw: &RawRequest,
    kind: CommandKind,
) -> Result<DecentralisedProblem, InvalidInput> {
    use crate::problem::decentralised_defaults as d;
    let mut c = Checker::new();
    reject_kind(&mut c, raw);
    reject_task_space_fields(&mut c, raw);
    let why = "not used by the decentralised laws";
    c.forbid("/optimizer", &raw.optimizer, why);
    c.forbid("/tuning", &raw.tuning, why);
    c.forbid("/tau", &raw.tau, why);
    c.forbid("/required_margin", &raw.required_margin, why);
    reject_gravity_only_fields(&mut c, raw);
    c.forbid(
        "/controller_rate",
        &raw.controller_rate,
        "Δ (controller.delta) is the controller's period",
    );
    c.forbid("/budget", &raw.budget, why);
    c.forbid("/samples", &raw.samples, why);
    if kind != CommandKind::Tune {
        c.forbid("/pole_search", &raw.pole_search, "used only by tune");
    }
    if kind == CommandKind::Check {
        c.forbid("/plant", &raw.plant, "used only by tune and simulate");
    }
    let default_controller = RawController::default();
    let ctl = raw.controller.as_ref().unwrap_or(&default_controller);
    let variant = match route_of(raw) {
        Route::Decentralised(variant) => variant,
        _ => crate::laws::bestaoui::Variant::Pd,
    };
    for (pointer, v) in [
        ("/controller/kp", &ctl.kp),
        ("/controller/kp_bar", &ctl.kp_bar),
        ("/controller/kd", &ctl.kd),
        ("/controller/ki", &ctl.ki),
        ("/controller/kd_ratio", &ctl.kd_ratio),
        ("/controller/ki_ratio", &ctl.ki_ratio),
    ] {
        c.forbid(
            pointer,
            v,
            "the decentralised laws' gains come from the pole and the inertia schedule (22), (25)",
        );
    }
    c.forbid("/controller/sigma_p", &ctl.sigma_p, why);
    c.forbid("/controller/s_max", &ctl.s_max, why);
    let pole = match (ctl.pole, kind) {
        (None, CommandKind::Tune) => Some(None),
        (None, _) => {
            c.push(
                "/controller/pole",
                "required: the pole p < 0, 1/s (e.g. -30)",
            );
            None
        }
        (Some(p), _) if p.is_finite() && (-1e4..=-1e-3).contains(&p) => Some(Some(p)),
        (Some(p), _) => {
            c.push(
                "/controller/pole",
                format!("must be negative, between -10000 and -0.001 1/s, got {p}"),
            );
            None
        }
    };
    let delta = c
        .optional("/controller/delta", ctl.delta, Sign::Positive, d::DELTA)
        .filter(|v| {
            let ok = *v <= 600.0;
            if !ok {
                c.push(
                    "/controller/delta",
                    format!("must be at most 600 s, got {v}"),
                );
            }
            ok
        });
    let (source, dof) = robot_from(&mut c, raw.robot.as_ref());
    refuse_motion(
        &mut c,
        source_model(source.as_ref()),
        "the decentralised laws",
    );
    let model = match &source {
        Some(RobotSource::Model(m)) | Some(RobotSource::Recorded(m, ..)) => Some(m.clone()),
        Some(RobotSource::Given(_)) => {
            c.push(
                "/robot/bounds",
                "the decentralised laws need a model (a preset or a URDF): their feedforward is Newton–Euler on it",
            );
            None
        }
        None => None,
    };
    let q_d = match &raw.q_d {
        Some(q) => c.per_joint("/q_d", q, dof, Sign::Any),
        None => {
            c.push("/q_d", "required: the motion's end posture (rad)");
            None
        }
    };
    let q0 = c.per_joint_or("/q0", raw.q0.as_ref(), dof, Sign::Any, 0.0);
    within_joint_limits(&mut c, source.as_ref(), raw, q_d.as_deref(), q0.as_deref());
    let motion = raw.motion.clone().unwrap_or_default();
    let v_max = c.per_joint_or(
        "/motion/v_max",
        motion.v_max.as_ref(),
        dof,
        Sign::Positive,
        d::V_MAX,
    );
    let a_max = c.per_joint_or(
        "/motion/a_max",
        motion.a_max.as_ref(),
        dof,
        Sign::Positive,
        d::A_MAX,
    );
    let u_max = match &raw.u_max {
        Some(u) => c.per_joint("/u_max", u, dof, Sign::Positive).map(Some),
        None => Some(None),
    };
    let search = raw.pole_search.clone().unwrap_or_default();
    let pole_range = match &search.range {
        None => Some(d::POLE_RANGE),
        Some(r) => match r.as_slice() {
            [lo, hi]
                if lo.is_finite() && hi.is_finite() && *lo >= -1e4 && lo < hi && *hi <= -1e-3 =>
            {
                Some([*lo, *hi])
            }
            _ => {
                c.push(
                    "/pole_search/range",
                    format!("must be [p_lo, p_hi] with -10000 ≤ p_lo < p_hi ≤ -0.001, got {r:?}"),
                );
                None
            }
        },
    };
    let grid = match search.grid {
        None => Some(d::GRID),
        Some(g) if g.fract() == 0.0 && (3.0..=60.0).contains(&g) => Some(g as usize),
        Some(g) => {
            c.push(
                "/pole_search/grid",
                format!("must be an integer from 3 to 60, got {g}"),
            );
            None
        }
    };
    let oscillation_weight = c
        .optional(
            "/pole_search/oscillation_weight",
            search.oscillation_weight,
            Sign::NonNegative,
            d::OSCILLATION_WEIGHT,
        )
        .filter(|w| {
            let ok = *w <= 100.0;
            if !ok {
                c.push(
                    "/pole_search/oscillation_weight",
                    format!("must be at most 100, got {w}"),
                );
            }
            ok
        });
    let delta_tolerance = match search.delta_tolerance {
        None => Some(None),
        Some(x) if x.is_finite() && (0.0..=10.0).contains(&x) => Some(Some(x)),
        Some(x) => {
            c.push(
                "/pole_search/delta_tolerance",
                format!("must be between 0 and 10 (a relative cost increase), got {x}"),
            );
            None
        }
    };
    let t_final = match raw.t_final {
        None => Some(None),
        Some(t) if t.is_finite() && t > 0.0 && t <= sim_defaults::MAX_T_FINAL => Some(Some(t)),
        Some(t) => {
            c.push(
                "/t_final",
                format!(
                    "must be positive and at most {} s, got {t}",
                    sim_defaults::MAX_T_FINAL
                ),
            );
            None
        }
    };
    let integ = raw.integrator.clone().unwrap_or_default();
    match integ.method.as_deref() {
        None | Some("rk4") => {}
        Some(other) => c.push(
            "/integrator/method",
            format!(
                "the decentralised laws are simulated by rk4 (the paper's scheme), got {other:?}"
            ),
        ),
    }
    c.forbid("/integrator/rtol", &integ.rtol, "used only by dopri5");
    c.forbid("/integrator/atol", &integ.atol, "used only by dopri5");
    let fastest = match pole {
        Some(Some(p)) => Some(p.abs()),
        Some(None) => pole_range.map(|r| r[0].abs()),
        None => None,
    };
    let dt = match (integ.dt, fastest) {
        (Some(dt), Some(f)) if dt.is_finite() && dt > 0.0 && dt * f * 3.0 <= 2.785 => Some(dt),
        (Some(dt), Some(f)) => {
            c.push(
                "/integrator/dt",
                format!(
                    "must be positive and at most 2.785/(3|p|) = {:.3e} s for RK4 to be stable at the pole, got {dt}",
                    2.785 / (3.0 * f)
                ),
            );
            None
        }
        (None, Some(f)) => Some(d::DT.min(2.785 / (12.0 * f))),
        (_, None) => None,
    };
    let plant_payload = match (&model, raw.plant.as_ref().and_then(|p| p.payload_mass)) {
        (_, Some(m)) if m.is_finite() && (0.0..=crate::robot::MAX_PAYLOAD).contains(&m) => Some(m),
        (_, Some(m)) => {
            c.push(
                "/plant/payload_mass",
                format!(
                    "must be between 0 and {} kg, got {m}",
                    crate::robot::MAX_PAYLOAD
                ),
            );
            None
        }
        (Some(m), None) => Some(m.payload_mass),
        (None, None) => None,
    };
    // The plant's friction: the request's, else the URDF's <dynamics> (issue #27).
    let friction = friction_of(
        &mut c,
        raw,
        model.as_ref().map(|m| m.bare.dof()),
        model.as_ref().and_then(|m| m.urdf.as_ref()),
    );
    let problem = (|| {
        let m = model?;
        let plant = m.bare.with_payload(plant_payload?).ok()?;
        Some(DecentralisedProblem {
            friction: friction?,
            kind,
            variant,
            nominal: m.nominal(),
            plant,
            plant_payload: plant_payload?,
            source: m.source.clone(),
            q0: q0?,
            q_d: q_d?,
            v_max: v_max?,
            a_max: a_max?,
            pole: pole?,
            delta: delta?,
            dt: dt?,
            t_final: t_final?,
            u_max: u_max?,
            pole_range: pole_range?,
            grid: grid?,
            oscillation_weight: oscillation_weight?,
            delta_tolerance: delta_tolerance?,
        })
    })();
    c.finish(problem)
}
