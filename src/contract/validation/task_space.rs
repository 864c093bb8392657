//! Requests for the task-space PID of Arimoto–Miyazaki Sec. 4 (`laws::task_space`).

#[allow(unused_imports)]
use super::*;
pub use crate::laws::task_space::request::MAX_TASK_COORDINATE;

/// Whether a request names the task-space PID (validated by [`task_space_problem`]).
pub fn is_task_space(raw: &RawRequest) -> bool {
    matches!(route_of(raw), Route::TaskSpace)
}

/// Validates a request for the task-space PID (`tune`, `check` or `simulate`): a
/// model (its tip's kinematics), the task axes (m ≤ n), y₀, q0, the gains (given;
/// `tune` designs them) and the run's fields; the model's bounds (λ_max{M}) are
/// computed last, within `limit`. Fields of the other laws are refused.
pub fn task_space_problem(
    raw: &RawRequest,
    kind: CommandKind,
    limit: &WorkLimit,
) -> Result<TaskSpaceProblem, InvalidInput> {
    use crate::laws::task_space::{TaskTarget, answer::TaskTuneSettings};
    let mut c = Checker::new();
    reject_kind(&mut c, raw);
    let why = "not used by task_space_pid";
    c.forbid("/optimizer", &raw.optimizer, why);
    c.forbid("/tau", &raw.tau, why);
    c.forbid("/required_margin", &raw.required_margin, why);
    c.forbid("/motion", &raw.motion, why);
    c.forbid("/pole_search", &raw.pole_search, why);
    c.forbid(
        "/q_d",
        &raw.q_d,
        "task_space_pid's target is y_d, the tip's position on the task axes (the posture it ends in is the loop's, not a request's)",
    );
    reject_gravity_only_fields(&mut c, raw);
    c.forbid(
        "/controller_rate",
        &raw.controller_rate,
        "task_space_pid is simulated in continuous time",
    );
    if kind == CommandKind::Check {
        for (pointer, given) in [
            ("/t_final", raw.t_final.is_some()),
            ("/integrator", raw.integrator.is_some()),
            ("/friction", raw.friction.is_some()),
            ("/samples", raw.samples.is_some()),
            ("/plant", raw.plant.is_some()),
            ("/budget", raw.budget.is_some()),
        ] {
            if given {
                c.push(
                    pointer,
                    "used only by tune and simulate (check runs no simulation)",
                );
            }
        }
    }
    if kind != CommandKind::Tune {
        c.forbid("/tuning", &raw.tuning, "used only by tune");
    }
    let default_controller = RawController::default();
    let ctl = raw.controller.as_ref().unwrap_or(&default_controller);
    for (pointer, given) in [
        ("/controller/kp_bar", ctl.kp_bar.is_some()),
        ("/controller/sigma_p", ctl.sigma_p.is_some()),
        ("/controller/s_max", ctl.s_max.is_some()),
        ("/controller/kd_ratio", ctl.kd_ratio.is_some()),
        ("/controller/ki_ratio", ctl.ki_ratio.is_some()),
        ("/controller/pole", ctl.pole.is_some()),
        ("/controller/delta", ctl.delta.is_some()),
    ] {
        if given {
            c.push(pointer, why);
        }
    }
    if raw
        .robot
        .as_ref()
        .is_some_and(|r| r.bounds.is_some() && r.preset.is_none() && r.urdf.is_none())
    {
        c.push(
            "/robot/bounds",
            "task_space_pid needs a model (\"preset\" or \"urdf\"): y = F(θ) is its tip's forward kinematics",
        );
    }
    let (source, dof) = match raw.robot.as_ref() {
        Some(r) if r.bounds.is_some() && r.preset.is_none() && r.urdf.is_none() => (None, None),
        robot => robot_from(&mut c, robot),
    };
    refuse_motion(&mut c, source_model(source.as_ref()), "the task-space PID");
    let axes = crate::laws::task_space::request::task_axes(&mut c, ctl, dof);
    let m = axes.as_ref().map(Vec::len);
    let per_axis = crate::laws::task_space::request::PerAxis {
        m,
        default_axes: ctl.task_axes.is_none(),
    };
    let y_d = crate::laws::task_space::request::target(&mut c, raw.y_d.as_ref(), per_axis);
    let q0 = c.per_joint_or("/q0", raw.q0.as_ref(), dof, Sign::Any, 0.0);
    within_joint_limits(&mut c, source.as_ref(), raw, None, q0.as_deref());
    let gains = crate::laws::task_space::request::gains(&mut c, ctl, kind, dof, per_axis);
    let u_max = match &raw.u_max {
        Some(u) => c.per_joint("/u_max", u, dof, Sign::Positive).map(Some),
        None => Some(None),
    };
    let RunFields {
        t_final,
        method,
        friction,
        samples,
        controller_rate: _,
        plant_payload,
        max_steps,
        time_limit,
    } = run_fields(&mut c, raw, dof, urdf_facts(source.as_ref()));
    let (viscous, coulomb) = friction.map(|f| (f.viscous, f.coulomb)).unzip();
    let method = method.map(|m| match m {
        IntegratorChoice::Dopri5 { rtol, atol } => crate::sim::Method::Dopri5 { rtol, atol },
        IntegratorChoice::Rk4 { dt } => crate::sim::Method::Rk4 {
            dt: dt.unwrap_or(TASK_SPACE_RK4_DT),
        },
    });
    if let (Some(crate::sim::Method::Rk4 { dt }), Some(t)) = (method, t_final)
        && dt > t
    {
        c.push(
            "/integrator/dt",
            format!("the rk4 step {dt} s is longer than the run (t_final = {t} s)"),
        );
    }
    let samples = match raw.samples {
        None => samples.map(|_| sim_defaults::VERIFICATION_SAMPLES),
        Some(_) => samples,
    };
    let tuning_raw = raw.tuning.clone().unwrap_or_default();
    c.forbid(
        "/tuning/max_overshoot",
        &tuning_raw.max_overshoot,
        "not used by task_space_pid's tuner",
    );
    c.forbid(
        "/tuning/margin",
        &tuning_raw.margin,
        "not used by task_space_pid's tuner (conditions 1–2 hold by its construction)",
    );
    let defaults = TaskTuneSettings::default();
    let ranged =
        |c: &mut Checker, pointer: &str, v: Option<f64>, default: f64, lo: f64, hi: f64| match v {
            None => Some(default),
            Some(x) if x.is_finite() && (lo..=hi).contains(&x) => Some(x),
            Some(x) => {
                c.push(pointer, format!("must be from {lo} to {hi}, got {x}"));
                None
            }
        };
    let settle_within = ranged(
        &mut c,
        "/tuning/settle_within",
        tuning_raw.settle_within,
        defaults.settle_within,
        0.1,
        600.0,
    );
    let torque_headroom = ranged(
        &mut c,
        "/tuning/torque_headroom",
        tuning_raw.torque_headroom,
        defaults.torque_headroom,
        0.1,
        1.0,
    );
    let integral_ratio = ranged(
        &mut c,
        "/tuning/integral_ratio",
        tuning_raw.integral_ratio,
        defaults.integral_ratio,
        1.0,
        1000.0,
    );
    let max_simulations = match tuning_raw.max_simulations {
        None => Some(defaults.max_simulations),
        Some(x) if x.fract() == 0.0 && (1.0..=100.0).contains(&x) => Some(x as usize),
        Some(x) => {
            c.push(
                "/tuning/max_simulations",
                format!("must be an integer from 1 to 100, got {x}"),
            );
            None
        }
    };
    // tune judges `settle_within` on runs of t_final: without t_final they are long
    // enough to see it (and 2 s after); with it, it must cover the aim.
    let t_final = match (kind, raw.t_final, t_final, settle_within) {
        (CommandKind::Tune, None, Some(t), Some(w)) => Some(t.max(w + 2.0)),
        (CommandKind::Tune, Some(_), Some(t), Some(w)) if w > t => {
            c.push(
                "/tuning/settle_within",
                format!("{w} s is beyond the runs' t_final = {t} s: raise t_final or lower it"),
            );
            None
        }
        (_, _, t, _) => t,
    };
    let model = source.as_ref().and_then(|s| match s {
        RobotSource::Model(m) | RobotSource::Recorded(m, ..) => Some((**m).clone()),
        RobotSource::Given(_) => None,
    });
    // The bounds last: only a request valid in every other field pays for them.
    let resolved = resolve_robot(&mut c, source, limit, BOUNDS_SHARE_BEFORE_SIMULATION);
    let problem = (|| {
        let m = model?;
        let (bounds, context) = resolved?;
        let plant_payload = plant_payload?.unwrap_or(m.payload_mass);
        let plant = m.bare.with_payload(plant_payload).ok()?;
        Some(TaskSpaceProblem {
            kind,
            nominal: m.nominal(),
            plant,
            plant_payload,
            nominal_payload: m.payload_mass,
            payload_range: m.payload_range,
            source: m.source.clone(),
            bounds_report: crate::outcome::BoundsReport::with_detail(&bounds, context.as_ref()),
            bounds,
            target: TaskTarget {
                axes: axes?,
                y_d: y_d?,
            },
            q0: q0?,
            gains: gains?,
            u_max: u_max?,
            viscous: viscous?,
            coulomb: coulomb?,
            t_final: t_final?,
            method: method?,
            samples: samples?,
            max_steps: max_steps?,
            time_limit: time_limit?,
            tuning: TaskTuneSettings {
                settle_within: settle_within?,
                torque_headroom: torque_headroom?,
                integral_ratio: integral_ratio?,
                max_simulations: max_simulations?,
            },
        })
    })();
    c.finish(problem)
}

/// RK4's step for the task-space PID when none is given, s.
pub const TASK_SPACE_RK4_DT: f64 = 1e-3;
