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
    let (pole, delta) = crate::laws::bestaoui::request::controller_part(&mut c, ctl, kind);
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
    let (v_max, a_max) =
        crate::laws::bestaoui::request::motion_limits(&mut c, raw.motion.as_ref(), dof);
    let u_max = match &raw.u_max {
        Some(u) => c.per_joint("/u_max", u, dof, Sign::Positive).map(Some),
        None => Some(None),
    };
    let search = crate::laws::bestaoui::request::pole_search(&mut c, raw.pole_search.as_ref());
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
        Some(None) => search.pole_range.map(|r| r[0].abs()),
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
            pole_range: search.pole_range?,
            grid: search.grid?,
            oscillation_weight: search.oscillation_weight?,
            delta_tolerance: search.delta_tolerance?,
        })
    })();
    c.finish(problem)
}
