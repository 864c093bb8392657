//! `check` requests: the robot, the law's gains (`Law::gains_from`), the task, the
//! disturbance and the motors, on the domain the certificate needs.

#[allow(unused_imports)]
use super::*;

/// Validates a `check` request.
pub fn check_problem(raw: &RawRequest) -> Result<CheckProblem, InvalidInput> {
    check_problem_within(raw, &WorkLimit::none(), 1.0)
}

/// [`check_problem`] within a request's work limit, a model's bounds using at most
/// `share` of the time left.
pub fn check_problem_within(
    raw: &RawRequest,
    limit: &WorkLimit,
    share: f64,
) -> Result<CheckProblem, InvalidInput> {
    let mut c = Checker::new();
    reject_kind(&mut c, raw);
    reject_run_fields(&mut c, raw, "used only by simulate");
    c.forbid("/optimizer", &raw.optimizer, "used only by tune");
    c.forbid("/tuning", &raw.tuning, "used only by tune");
    let (source, dof) = robot_from(&mut c, raw.robot.as_ref());
    // With u_max on a model, check simulates the motion's torque (commands::
    // torque_runs): `t_final` is that run's simulated time.
    let torque_run_t_final = if raw.u_max.is_some()
        && matches!(
            source,
            Some(RobotSource::Model(_) | RobotSource::Recorded(..))
        ) {
        verification_t_final(&mut c, raw, sim_defaults::T_FINAL, 0.0)
    } else {
        c.forbid(
            "/t_final",
            &raw.t_final,
            "used by check only with u_max on a model (the simulated time of the run that checks the torque along the motion); by simulate and tune otherwise",
        );
        Some(sim_defaults::T_FINAL)
    };
    let given_bounds = match &source {
        Some(RobotSource::Given(b) | RobotSource::Recorded(_, b, _)) => Some(b.clone()),
        _ => None,
    };
    let default_controller = RawController::default();
    let ctl = match &raw.controller {
        Some(ctl) => ctl,
        None => {
            c.push(
                "/controller",
                "required: the law and its gains, e.g. {\"kp\": 500, \"kd\": 37.4, \"ki\": 921.4}",
            );
            &default_controller
        }
    };
    let law = ctl.law.unwrap_or(LawName::SaturatedPid);
    c.forbid("/controller/kd_ratio", &ctl.kd_ratio, "used only by tune");
    c.forbid("/controller/ki_ratio", &ctl.ki_ratio, "used only by tune");
    c.forbid(
        "/controller/pole",
        &ctl.pole,
        "used only by the decentralised laws",
    );
    reject_decentralised_fields(&mut c, raw);
    let disturbance = disturbance_spec(&mut c, raw, dof, law);
    let motors = motors_spec(
        &mut c,
        raw,
        dof,
        law,
        urdf_facts(source.as_ref()).and_then(crate::robot::UrdfFacts::reductions),
    );

    let q_d = match &raw.q_d {
        Some(q) => c.per_joint("/q_d", q, dof, Sign::Any).map(Some),
        None => Some(None),
    };
    let controller_rate = certified_controller_rate(&mut c, raw, law);
    let (q0, tau, u_max) = task_fields(&mut c, raw, dof);
    let required_margin = match raw.required_margin {
        None => Some(DEFAULT_REQUIRED_MARGIN),
        Some(r) if r.is_finite() && (1e-6..=10.0).contains(&r) => Some(r),
        Some(r) => {
            c.push(
                "/required_margin",
                format!("must be between 1e-6 and 10 (a relative margin), got {r}"),
            );
            None
        }
    };
    let gains = match law.law() {
        Some(entry) => entry.gains_from(&mut ControllerFields {
            checker: &mut c,
            controller: ctl,
            dof,
            given_bounds: given_bounds.as_ref(),
        }),
        None => {
            c.push(
                "/controller/law",
                format!(
                    "{}: Bestaoui's decentralised regulators are not available in this version",
                    law.name()
                ),
            );
            None
        }
    };
    within_joint_limits(
        &mut c,
        source.as_ref(),
        raw,
        q_d.as_ref().and_then(|q| q.as_deref()),
        q0.as_deref(),
    );
    explain_chain(&mut c, source.as_ref());
    let friction = friction_of(&mut c, raw, dof, urdf_facts(source.as_ref()));
    let resolved = resolve_by_domain(
        &mut c,
        source,
        (law, raw, friction.as_ref()),
        (limit, share),
        |c, robot| {
            let g = gains.as_ref()?.gravity_compensated()?;
            let (q0, q_d) = (q0.as_deref()?, q_d.as_ref()?.as_deref()?);
            let motors = motors.as_ref().and_then(Option::as_ref);
            let viscous = friction.as_ref().map_or(&[][..], |f| f.viscous.as_slice());
            let spec = disturbance.as_ref();
            resolve_motion(c, robot, g, (motors, viscous, spec), q0, q_d, limit, share)
        },
    );
    let resolved =
        with_reflected_inertia(&mut c, resolved, motors.as_ref().and_then(Option::as_ref));
    let problem = (|| {
        let (bounds, model) = resolved?;
        let gains = gains?;
        Some(CheckProblem {
            friction: friction?,
            bounds,
            model,
            gains,
            q_d: q_d?,
            q0: q0?,
            tau: tau?,
            u_max: u_max?,
            required_margin: required_margin?,
            disturbance: disturbance?,
            motors: motors?,
            torque_run_t_final: torque_run_t_final?,
            torque_run_extends: raw.t_final.is_none(),
            controller_rate: controller_rate?,
        })
    })();
    c.finish(problem)
}
