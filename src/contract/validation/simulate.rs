//! `simulate` requests: a check problem plus the run's fields (integrator, samples,
//! controller rate, plant payload, limits).

#[allow(unused_imports)]
use super::*;

/// Most numbers in one trajectory series (samples × dof) a simulate response
/// carries: q, q̇ and u each hold this many, so a response stays a few MB at most.
pub const MAX_TRAJECTORY_VALUES: usize = 100_000;

/// Validates a `simulate` request.
pub fn simulate_problem(raw: &RawRequest) -> Result<SimulateProblem, InvalidInput> {
    simulate_problem_within(raw, &WorkLimit::none())
}

/// [`simulate_problem`] within a request's work limit (the model's bounds use at
/// most [`BOUNDS_SHARE_BEFORE_SIMULATION`] of it).
pub fn simulate_problem_within(
    raw: &RawRequest,
    limit: &WorkLimit,
) -> Result<SimulateProblem, InvalidInput> {
    let mut c = Checker::new();
    reject_kind(&mut c, raw);
    reject_decentralised_fields(&mut c, raw);
    c.forbid("/optimizer", &raw.optimizer, "used only by tune");
    c.forbid("/tuning", &raw.tuning, "used only by tune");
    c.forbid(
        "/required_margin",
        &raw.required_margin,
        "used only by check (nearest certified gains)",
    );
    // Bounds alone are refused; bounds recorded with their model (and its hash) are
    // the cheap way to the Lyapunov fields on a URDF.
    if raw
        .robot
        .as_ref()
        .is_some_and(|r| r.bounds.is_some() && r.preset.is_none() && r.urdf.is_none())
    {
        c.push(
            "/robot/bounds",
            "simulate needs a model: give \"preset\" or \"urdf\"",
        );
    }
    if raw.q_d.is_none() {
        c.push("/q_d", "required: the target posture");
    }
    let robot = raw
        .robot
        .as_ref()
        .and_then(|r| crate::robot::model_robot(&r.model_fields()).ok());
    refuse_motion(&mut c, robot.as_ref(), "simulate");
    let dof = robot.as_ref().map(|m| m.bare.dof());
    let RunFields {
        t_final,
        method,
        friction,
        samples,
        controller_rate,
        plant_payload,
        max_steps,
        time_limit,
    } = run_fields(
        &mut c,
        raw,
        dof,
        robot.as_ref().and_then(|m| m.urdf.as_ref()),
    );
    // The rest (robot, controller, task) is a check problem.
    let mut rest = raw.clone();
    // Sound bounds of a URDF take seconds to a minute; simulate needs them only for
    // its Lyapunov fields, so it computes them when asked (issue #12).
    let bounds_not_asked = rest.robot.as_mut().is_some_and(|r| {
        let skip = r.urdf.is_some()
            && r.bounds.is_none()
            && r.bounds_method.is_none()
            && r.bounds_options.is_none();
        if skip {
            r.bounds_method = Some("sampled".into());
            r.bounds_options = Some(crate::robot::RawBoundsOptions {
                samples: Some(SIMULATE_DEFAULT_SAMPLES),
                ..Default::default()
            });
        }
        skip
    });
    rest.t_final = None;
    rest.integrator = None;
    rest.friction = None;
    rest.samples = None;
    rest.controller_rate = None;
    rest.plant = None;
    rest.budget = None;
    rest.optimizer = None;
    rest.required_margin = None;
    let check = if c.is_clean() {
        match check_problem_within(&rest, limit, BOUNDS_SHARE_BEFORE_SIMULATION) {
            Ok(p) => Some(p),
            Err(e) => {
                c.absorb(e.errors);
                None
            }
        }
    } else {
        None
    };
    let problem = (|| {
        let mut check = check?;
        let model = check.model.take()?;
        let friction = friction?;
        let (viscous, coulomb) = (friction.viscous.clone(), friction.coulomb.clone());
        check.friction = friction;
        Some(SimulateProblem {
            check,
            model,
            settings: SimulationSettings {
                t_final: t_final?,
                method: method?,
                viscous,
                coulomb,
                samples: samples?,
                controller_rate: controller_rate?,
                plant_payload: plant_payload?,
                max_steps: max_steps?,
                time_limit: time_limit?,
            },
            bounds_not_asked,
        })
    })();
    c.finish(problem)
}

/// The simulation fields of a request, each validated (None where invalid): what
/// `simulate` and the task-space law's runs read.
pub(super) struct RunFields {
    pub(super) t_final: Option<f64>,
    pub(super) method: Option<IntegratorChoice>,
    pub(super) friction: Option<crate::sim::friction::Friction>,
    pub(super) samples: Option<usize>,
    pub(super) controller_rate: Option<Option<f64>>,
    pub(super) plant_payload: Option<Option<f64>>,
    pub(super) max_steps: Option<usize>,
    pub(super) time_limit: Option<std::time::Duration>,
}

pub(super) fn run_fields(
    c: &mut Checker,
    raw: &RawRequest,
    dof: Option<usize>,
    file: Option<&crate::robot::UrdfFacts>,
) -> RunFields {
    let t_final = c.optional(
        "/t_final",
        raw.t_final,
        Sign::Positive,
        sim_defaults::T_FINAL,
    );
    let t_final = t_final.filter(|t| {
        let ok = *t <= sim_defaults::MAX_T_FINAL;
        if !ok {
            c.push(
                "/t_final",
                format!("must be at most {} s, got {t}", sim_defaults::MAX_T_FINAL),
            );
        }
        ok
    });
    let integ = raw.integrator.clone().unwrap_or_default();
    let method = match integ.method.as_deref() {
        None | Some("dopri5") => {
            c.forbid("/integrator/dt", &integ.dt, "used only by rk4");
            let rtol = c.optional(
                "/integrator/rtol",
                integ.rtol,
                Sign::Positive,
                sim_defaults::RTOL,
            );
            let atol = c.optional(
                "/integrator/atol",
                integ.atol,
                Sign::Positive,
                sim_defaults::ATOL,
            );
            for (name, v) in [("rtol", rtol), ("atol", atol)] {
                if let Some(v) = v
                    && !(1e-14..=0.1).contains(&v)
                {
                    c.push(
                        format!("/integrator/{name}"),
                        format!("must be from 1e-14 to 0.1, got {v}"),
                    );
                }
            }
            match (rtol, atol) {
                (Some(rtol), Some(atol)) => Some(IntegratorChoice::Dopri5 { rtol, atol }),
                _ => None,
            }
        }
        Some("rk4") => {
            c.forbid("/integrator/rtol", &integ.rtol, "used only by dopri5");
            c.forbid("/integrator/atol", &integ.atol, "used only by dopri5");
            match integ.dt {
                None => Some(IntegratorChoice::Rk4 { dt: None }),
                Some(dt) => c
                    .value("/integrator/dt", dt, Sign::Positive)
                    .map(|dt| IntegratorChoice::Rk4 { dt: Some(dt) }),
            }
        }
        Some(other) => {
            c.push(
                "/integrator/method",
                format!("must be \"dopri5\" or \"rk4\", got {other:?}"),
            );
            None
        }
    };
    let friction = friction_of(c, raw, dof, file);
    let samples = match raw.samples {
        None => Some(sim_defaults::SAMPLES),
        Some(s) if s.fract() == 0.0 && (2.0..=100_000.0).contains(&s) => Some(s as usize),
        Some(s) => {
            c.push(
                "/samples",
                format!("must be an integer from 2 to 100000, got {s}"),
            );
            None
        }
    };
    // The trajectory holds samples × dof numbers in each of q, q̇ and u: bound the body.
    let samples = samples.filter(|&s| {
        let n = dof.unwrap_or(1);
        let ok = s.saturating_mul(n) <= MAX_TRAJECTORY_VALUES;
        if !ok {
            c.push(
                "/samples",
                format!(
                    "{s} samples × {n} joints = {} values per trajectory series; at most {MAX_TRAJECTORY_VALUES} are returned (at most {} samples for this robot)",
                    s.saturating_mul(n),
                    MAX_TRAJECTORY_VALUES / n.max(1)
                ),
            );
        }
        ok
    });
    let controller_rate = controller_rate(c, raw);
    let plant_payload = match raw.plant.as_ref().and_then(|p| p.payload_mass) {
        None => Some(None),
        Some(m) => match crate::robot::check_physical(
            m,
            Sign::NonNegative,
            crate::robot::MAX_PAYLOAD,
            "kg",
        ) {
            Ok(m) => Some(Some(m)),
            Err(e) => {
                c.push("/plant/payload_mass", e);
                None
            }
        },
    };
    let budget = raw.budget.clone().unwrap_or_default();
    let max_steps = match budget.max_steps {
        None => Some(sim_defaults::MAX_STEPS),
        Some(s) if s.fract() == 0.0 && (1.0..=1e8).contains(&s) => Some(s as usize),
        Some(s) => {
            c.push(
                "/budget/max_steps",
                format!("must be an integer from 1 to 1e8, got {s}"),
            );
            None
        }
    };
    let time_limit = match budget.time_limit {
        None => Some(std::time::Duration::from_secs(sim_defaults::TIME_LIMIT_S)),
        Some(t) if t.is_finite() && (0.001..=600.0).contains(&t) => {
            Some(std::time::Duration::from_secs_f64(t))
        }
        Some(t) => {
            c.push(
                "/budget/time_limit",
                format!("must be from 0.001 to 600 s, got {t}"),
            );
            None
        }
    };
    RunFields {
        t_final,
        method,
        friction,
        samples,
        controller_rate,
        plant_payload,
        max_steps,
        time_limit,
    }
}
