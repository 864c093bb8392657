//! Validation of raw requests into problems (ripgrep's lowargs → hiargs): every
//! offending field is named by its JSON pointer, all of them at once ([`Checker`]);
//! a problem that comes out carries the guarantees the core relies on.

use super::*;
use crate::bounds::{BoundsInput, BoundsMethod, RobotBounds, Sign};
use crate::error::InvalidInput;
use crate::gains::Saturation;
use crate::laws::ControllerFields;
use crate::laws::arimoto::disturbance::DisturbanceSpec;
use crate::laws::arimoto::motors::Motors;
pub use crate::laws::kasac::problem::MIN_SHAPING;
use crate::laws::kasac::{self, FixedPointSettings};
use crate::robot::ModelContext;
use crate::validate::Checker;
use crate::work::WorkLimit;

// ---------------------------------------------------------------- validated problems

/// A validated robot: given bounds, or a model whose bounds are still to compute.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotSource {
    Given(RobotBounds),
    Model(Box<crate::robot::ModelRobot>),
    /// A model with bounds recorded by an earlier `bounds` run, and the hash given.
    Recorded(Box<crate::robot::ModelRobot>, RobotBounds, String),
}

/// The validated robot, and the number of joints whenever it is known (so that
/// per-joint arrays are still checked when another robot field is wrong).
fn robot_from(c: &mut Checker, robot: Option<&RawRobot>) -> (Option<RobotSource>, Option<usize>) {
    let Some(robot) = robot else {
        c.push(
            "/robot",
            "required: give {\"bounds\": {\"dof\", \"lambda_max\", \"k_c\", \"k_g\"}}, {\"preset\": ..} or {\"urdf\": ..}",
        );
        return (None, None);
    };
    let recorded_hash = robot.bounds.as_ref().and_then(|b| b.model_hash.clone());
    if robot.bounds.is_some() && robot.has_model_fields() && recorded_hash.is_none() {
        c.push(
            "/robot",
            "give either \"bounds\" or a model (\"preset\"/\"urdf\" and their options), not both; to reuse a model's bounds from `gaintune bounds`, give them with its \"model_hash\"",
        );
        return (None, None);
    }
    if let Some(hash) = recorded_hash {
        if !robot.has_model_fields() {
            c.push(
                "/robot/bounds/model_hash",
                "names a model: give the model too (\"preset\"/\"urdf\" and their options), or drop model_hash",
            );
            return (None, None);
        }
        let (b, _) = bounds_from(c, robot);
        return match crate::robot::model_robot(&robot.model_fields()) {
            Ok(m) => {
                let n = m.bare.dof();
                if let Some(b) = &b
                    && b.dof() != n
                {
                    c.push(
                        "/robot/bounds/dof",
                        format!("is {}; the model has {n} joints", b.dof()),
                    );
                }
                (
                    b.map(|b| RobotSource::Recorded(Box::new(m), b, hash)),
                    Some(n),
                )
            }
            Err(errors) => {
                c.absorb(errors);
                (None, None)
            }
        };
    }
    if robot.bounds.is_none() {
        return match crate::robot::model_robot(&robot.model_fields()) {
            Ok(m) => {
                let n = m.bare.dof();
                (Some(RobotSource::Model(Box::new(m))), Some(n))
            }
            Err(errors) => {
                c.absorb(errors);
                (None, None)
            }
        };
    }
    let (b, dof) = bounds_from(c, robot);
    (b.map(RobotSource::Given), dof)
}

/// On a model, the target and the start must lie within the joint limits (a
/// continuous joint has none): a posture the arm cannot take is invalid input, with
/// the element's pointer and the limit in the message.
fn within_joint_limits(
    c: &mut Checker,
    source: Option<&RobotSource>,
    raw: &RawRequest,
    q_d: Option<&[f64]>,
    q0: Option<&[f64]>,
) {
    let (Some(RobotSource::Model(robot)) | Some(RobotSource::Recorded(robot, ..))) = source else {
        return;
    };
    for (name, values, given) in [("q_d", q_d, &raw.q_d), ("q0", q0, &raw.q0)] {
        let Some(values) = values else { continue };
        for (i, (v, joint)) in values.iter().zip(&robot.bare.joints).enumerate() {
            let Some([lo, hi]) = joint.limits else {
                continue;
            };
            if *v < lo || *v > hi {
                let pointer = match given {
                    Some(PerJoint::Array(_)) => format!("/{name}/{i}"),
                    _ => format!("/{name}"),
                };
                let unit = match joint.kind {
                    crate::model::JointKind::Prismatic => "m",
                    crate::model::JointKind::Revolute => "rad",
                };
                c.push(
                    pointer,
                    format!(
                        "joint {} ({}): {v} {unit} is outside its limits [{lo}, {hi}]",
                        i + 1,
                        joint.name
                    ),
                );
            }
        }
    }
}

/// Computes the bounds of a model robot once every other field is valid.
fn resolve_robot(
    c: &mut Checker,
    source: Option<RobotSource>,
    limit: &WorkLimit,
    share: f64,
) -> Option<(RobotBounds, Option<ModelContext>)> {
    if !c.is_clean() {
        return None;
    }
    match source? {
        RobotSource::Given(b) => Some((b, None)),
        RobotSource::Recorded(robot, b, hash) => {
            let actual = robot.model_hash();
            if hash != actual {
                c.push(
                    "/robot/bounds/model_hash",
                    format!(
                        "does not match the model ({actual}): these bounds are of another model, payload range, domain, method or gaintune version; run `gaintune bounds` on this model"
                    ),
                );
                return None;
            }
            if let Some((field, value, q)) = refuted_by_the_model(&robot, &b) {
                c.push(
                    format!("/robot/bounds/{field}"),
                    format!(
                        "is refuted by the model: its value at q = {q:?} is {value}, {} the recorded bound; these are not bounds of this model (run `gaintune bounds` on it)",
                        if field == "lambda_min" { "below" } else { "beyond" }
                    ),
                );
                return None;
            }
            // A record is a claim: prove it within the request's limit (or find it
            // refuted), else certify nothing on it.
            match robot.prove_record(&b, limit, share) {
                Ok((b, detail)) => Some((
                    b,
                    Some(ModelContext {
                        robot: *robot,
                        detail,
                    }),
                )),
                Err(crate::robot::RecordError::Refuted {
                    field,
                    value,
                    recorded,
                    at_q,
                    at_payload,
                }) => {
                    let payload =
                        at_payload.map_or(String::new(), |m| format!(" with a {m} kg payload"));
                    c.push(
                        format!("/robot/bounds/{field}"),
                        format!(
                            "is refuted by the model: its value at q = {at_q:?}{payload} is {value}, {} the recorded {recorded}; these are not bounds of this model (run `gaintune bounds` on it)",
                            if field == "lambda_min" { "below" } else { "beyond" }
                        ),
                    );
                    None
                }
                Err(crate::robot::RecordError::Model(e)) => {
                    c.push("/robot", e);
                    None
                }
            }
        }
        RobotSource::Model(robot) => match robot.bounds_cached(limit, share) {
            Ok((bounds, detail, from_cache)) => {
                let detail = crate::robot::BoundsDetail {
                    from_cache,
                    ..crate::robot::BoundsDetail::new(&robot, &detail)
                };
                Some((
                    bounds,
                    Some(ModelContext {
                        robot: *robot,
                        detail,
                    }),
                ))
            }
            Err(e) => {
                c.push("/robot", e);
                None
            }
        },
    }
}

fn bounds_from(c: &mut Checker, robot: &RawRobot) -> (Option<RobotBounds>, Option<usize>) {
    let Some(b) = &robot.bounds else {
        return (None, None);
    };
    let mut missing = |name: &str, v: Option<f64>| {
        if v.is_none() {
            c.push(format!("/robot/bounds/{name}"), "required");
        }
        v
    };
    let (dof, lambda_max, k_c, k_g) = (
        missing("dof", b.dof),
        missing("lambda_max", b.lambda_max),
        missing("k_c", b.k_c),
        missing("k_g", b.k_g),
    );
    let dof = dof.and_then(|d| {
        if d.fract() == 0.0 && d >= 1.0 && d <= MAX_DOF as f64 {
            Some(d as usize)
        } else {
            c.push(
                "/robot/bounds/dof",
                format!("must be an integer from 1 to {MAX_DOF}, got {d}"),
            );
            None
        }
    });
    let (Some(n), Some(lambda_max), Some(k_c), Some(k_g)) = (dof, lambda_max, k_c, k_g) else {
        return (None, dof);
    };
    let input = BoundsInput {
        dof: n,
        lambda_max,
        lambda_min: b.lambda_min,
        k_c,
        k_g,
        k_m: b.k_m,
    };
    let gravity_max = match &b.gravity_max {
        Some(_) if b.model_hash.is_some() => {
            c.push(
                "/robot/bounds/gravity_max",
                "is computed from the model (its g(q) at the target and the start): remove it",
            );
            None
        }
        Some(g) => c
            .per_joint("/robot/bounds/gravity_max", g, dof, Sign::NonNegative)
            .map(Some),
        None => Some(None),
    };
    match RobotBounds::validate(input, BoundsMethod::Given) {
        Ok(bounds) => match gravity_max {
            Some(Some(g)) => (Some(bounds.with_gravity_torque_max(g)), dof),
            Some(None) => (Some(bounds), dof),
            None => (None, dof),
        },
        Err(errors) => {
            for e in errors {
                c.push(format!("/robot/bounds/{}", e.field()), e.detail());
            }
            (None, dof)
        }
    }
}

/// Largest spread of `kd_ratio` / `ki_ratio` entries (max/min) accepted.
pub const MAX_RATIO_SPREAD: f64 = 1e6;

/// A per-joint ratio vector whose spread max/min is at most [`MAX_RATIO_SPREAD`].
fn ratio_spread(c: &mut Checker, pointer: &str, v: Option<Vec<f64>>) -> Option<Vec<f64>> {
    let v = v?;
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(0.0, f64::max);
    if hi / lo <= MAX_RATIO_SPREAD {
        Some(v)
    } else {
        c.push(
            pointer,
            format!(
                "the entries span {lo} to {hi}; their ratio must be at most {MAX_RATIO_SPREAD:e}"
            ),
        );
        None
    }
}

/// For a URDF robot, what an error about the number of per-joint entries must add
/// (issue #27): which chain was taken, how, and the other tips; `None` otherwise.
fn chain_text(source: Option<&RobotSource>) -> Option<String> {
    let (Some(RobotSource::Model(r) | RobotSource::Recorded(r, ..)), Some(f)) =
        (source, urdf_facts(source))
    else {
        return None;
    };
    let others = f
        .other_tips
        .iter()
        .map(|(link, n)| format!("{link} ({n})"))
        .collect::<Vec<_>>()
        .join(", ");
    Some(format!(
        "the URDF's chain ends at {} ({}; {} joints: {}){}; give robot.tip to take another",
        r.bare.tip_name.as_deref().unwrap_or("its tip"),
        if f.tip_given {
            "robot.tip"
        } else {
            "the longest chain of revolute joints from the root, no gripper, mimic or floating joint"
        },
        r.bare.dof(),
        r.bare.joint_names().join(", "),
        if others.is_empty() {
            String::new()
        } else {
            format!("; other tips (joints): {others}")
        }
    ))
}

/// Adds [`chain_text`] to every error about the number of entries.
fn explain_chain(c: &mut Checker, source: Option<&RobotSource>) {
    if let Some(text) = chain_text(source) {
        c.annotate("entries; the robot has dof", &text);
    }
}

/// The URDF facts of a validated robot source, when it is a URDF model.
fn urdf_facts(source: Option<&RobotSource>) -> Option<&crate::robot::UrdfFacts> {
    match source {
        Some(RobotSource::Model(r) | RobotSource::Recorded(r, ..)) => r.urdf.as_ref(),
        _ => None,
    }
}

/// The plant's friction (issue #27): each part (`friction.viscous`,
/// `friction.coulomb`) from the request when it gives it, else the URDF's
/// `<dynamics damping friction>`, else none.
fn friction_of(
    c: &mut Checker,
    raw: &RawRequest,
    dof: Option<usize>,
    file: Option<&crate::robot::UrdfFacts>,
) -> Option<crate::sim::friction::Friction> {
    use crate::problem::{Friction, FrictionSource};
    let n = dof?;
    let requested = raw.friction.clone().unwrap_or_default();
    let from_file = file.and_then(crate::robot::UrdfFacts::friction);
    let mut part = |pointer: &str,
                    given: Option<&PerJoint>,
                    file: Option<Vec<f64>>|
     -> Option<(Vec<f64>, FrictionSource)> {
        match given {
            Some(v) => c
                .per_joint(pointer, v, Some(n), Sign::NonNegative)
                .map(|v| (v, FrictionSource::Request)),
            None => Some(match file {
                Some(f) if f.len() == n && f.iter().any(|x| *x > 0.0) => (f, FrictionSource::Urdf),
                _ => (vec![0.0; n], FrictionSource::None),
            }),
        }
    };
    let (file_viscous, file_coulomb) = from_file.unzip();
    let viscous = part(
        "/friction/viscous",
        requested.viscous.as_ref(),
        file_viscous,
    );
    let coulomb = part(
        "/friction/coulomb",
        requested.coulomb.as_ref(),
        file_coulomb,
    );
    let ((viscous, viscous_source), (coulomb, coulomb_source)) = (viscous?, coulomb?);
    Some(Friction {
        viscous,
        coulomb,
        viscous_source,
        coulomb_source,
    })
}

/// The task fields q0 (default 0), τ (default 0.01) and the optional u_max.
#[allow(clippy::type_complexity)]
fn task_fields(
    c: &mut Checker,
    raw: &RawRequest,
    dof: Option<usize>,
) -> (Option<Vec<f64>>, Option<f64>, Option<Option<Vec<f64>>>) {
    let q0 = c.per_joint_or("/q0", raw.q0.as_ref(), dof, Sign::Any, 0.0);
    let tau = c.optional("/tau", raw.tau, Sign::NonNegative, DEFAULT_TAU);
    let u_max = match &raw.u_max {
        Some(u) => c.per_joint("/u_max", u, dof, Sign::Positive).map(Some),
        None => Some(None),
    };
    (q0, tau, u_max)
}

/// The request's `motors`, validated, for the gravity-compensated laws; refused (and
/// `None`) for the others. `Some(None)`: no motors.
fn motors_spec(
    c: &mut Checker,
    raw: &RawRequest,
    dof: Option<usize>,
    law: LawName,
    reductions: Option<Vec<Option<f64>>>,
) -> Option<Option<Motors>> {
    let Some(m) = &raw.motors else {
        return Some(None);
    };
    if !matches!(
        law,
        LawName::PdGravityCompensation | LawName::PidGravityCompensation
    ) {
        c.push(
            "/motors",
            format!(
                "used only by pd_gravity_compensation and pid_gravity_compensation (Arimoto–Miyazaki Sec. 3); {} assumes the torque is delivered",
                law.name()
            ),
        );
        return None;
    }
    let mut field = |name: &str,
                     v: Option<&PerJoint>,
                     default: Option<f64>,
                     sign: Sign,
                     [lo, hi]: [f64; 2],
                     unit: &str|
     -> Option<Vec<f64>> {
        let pointer = format!("/motors/{name}");
        let values = match (v, default) {
            (Some(v), _) => c.per_joint(&pointer, v, dof, sign)?,
            (None, Some(d)) => vec![d; dof?],
            (None, None) => {
                c.push(&pointer, "required with motors");
                return None;
            }
        };
        let mut ok = true;
        for (i, x) in values.iter().enumerate() {
            let at = match v {
                Some(PerJoint::Array(_)) => format!("{pointer}/{i}"),
                _ => pointer.clone(),
            };
            if !(lo..=hi).contains(x) {
                c.push(at, format!("must be from {lo:e} to {hi:e} {unit}, got {x}"));
                ok = false;
                break;
            }
        }
        ok.then_some(values)
    };
    let resistance = field(
        "resistance",
        m.resistance.as_ref(),
        None,
        Sign::Positive,
        [1e-4, 1e4],
        "Ω",
    );
    let torque_constant = field(
        "torque_constant",
        m.torque_constant.as_ref(),
        None,
        Sign::Positive,
        [1e-5, 1e3],
        "N m/A",
    );
    // Without gear_ratio, a URDF's transmissions give it when they state one for
    // every joint (issue #27); for some only, the rest is not guessed (the PID's
    // conditions are not monotone in the back-EMF damping, so a default 1 could
    // certify what the real gear does not): gear_ratio is then required.
    let partial = reductions.as_ref().filter(|r| {
        Some(r.len()) == dof && r.iter().any(Option::is_some) && r.iter().any(Option::is_none)
    });
    let partial_error = partial.filter(|_| m.gear_ratio.is_none()).map(|r| {
        let missing: Vec<usize> = (0..r.len()).filter(|&i| r[i].is_none()).collect();
        format!(
            "required: the URDF's transmissions give a reduction for some joints but not for joints {missing:?} (by index on the chain); give gear_ratio for every joint"
        )
    });
    let from_file = m.gear_ratio.is_none()
        && reductions
            .as_ref()
            .is_some_and(|r| Some(r.len()) == dof && r.iter().all(Option::is_some));
    let gear_ratio_source = match (&m.gear_ratio, from_file) {
        (Some(_), _) => "request",
        (None, true) => "urdf",
        (None, false) => "default",
    };
    let mut gear_error = partial_error;
    let gear_ratio = if gear_error.is_some() {
        None
    } else if from_file {
        let r: Vec<f64> = reductions
            .unwrap_or_default()
            .iter()
            .map(|r| r.unwrap_or(1.0))
            .collect();
        match r.iter().find(|x| !(1e-3..=1e5).contains(*x)) {
            Some(x) => {
                gear_error = Some(format!(
                    "defaults to the URDF's transmission reductions, and one is {x}, outside 1e-3 to 1e5: give gear_ratio"
                ));
                None
            }
            None => Some(r),
        }
    } else {
        field(
            "gear_ratio",
            m.gear_ratio.as_ref(),
            Some(1.0),
            Sign::Positive,
            [1e-3, 1e5],
            "",
        )
    };
    let inductance = field(
        "inductance",
        m.inductance.as_ref(),
        Some(0.0),
        Sign::NonNegative,
        [0.0, 10.0],
        "H",
    );
    let rotor_inertia = field(
        "rotor_inertia",
        m.rotor_inertia.as_ref(),
        Some(0.0),
        Sign::NonNegative,
        [0.0, 10.0],
        "kg m²",
    );
    if let Some(e) = gear_error {
        c.push("/motors/gear_ratio", e);
    }
    Some(Some(Motors {
        resistance: resistance?,
        inductance: inductance?,
        torque_constant: torque_constant?,
        gear_ratio: gear_ratio?,
        rotor_inertia: rotor_inertia?,
        gear_ratio_source,
    }))
}

/// The rotors' reflected inertia D = diag(N²J_m) (Arimoto–Miyazaki Sec. 3 with
/// geared motors) applied to a resolved robot: the bounds become those of M + D by
/// Weyl's inequalities (λ_max{M + D} ≤ λ_max{M} + max D, λ_min{M + D} ≥
/// λ_min{M} + min D; k_c, k_g and k_m do not change, D being constant), so the
/// search, its cache and a recorded model_hash stay those of the arm without
/// rotors; the model itself (simulation, tuner, (A.10)) gets D as its armature, and
/// its closed form (which has none) is dropped. A failure (out of gaintune's number
/// range) is reported at `/motors/rotor_inertia`.
fn with_reflected_inertia(
    c: &mut Checker,
    resolved: Option<(RobotBounds, Option<ModelContext>)>,
    motors: Option<&Motors>,
) -> Option<(RobotBounds, Option<ModelContext>)> {
    let (bounds, model) = resolved?;
    match reflect_rotors(bounds, model, motors) {
        Ok(done) => Some(done),
        Err(e) => {
            c.push("/motors/rotor_inertia", e);
            None
        }
    }
}

/// [`with_reflected_inertia`]'s work, for bounds and a model of the arm without
/// rotors (also `commands`' widening of a tune's box, which proves it on that arm):
/// the bounds of M + D by Weyl and the model with D as its armature. The error is
/// the reason at `/motors/rotor_inertia`.
pub(crate) fn reflect_rotors(
    bounds: RobotBounds,
    model: Option<ModelContext>,
    motors: Option<&Motors>,
) -> Result<(RobotBounds, Option<ModelContext>), String> {
    let Some(d) = motors
        .map(Motors::reflected_inertia)
        .filter(|d| d.iter().any(|x| *x > 0.0))
    else {
        return Ok((bounds, model));
    };
    let (lo, hi) = rotor_diagonal(&d);
    let shifted = bounds.with_constant_diagonal(lo, hi).map_err(|e| {
        format!("the reflected inertia N²J_m (largest {hi:e} kg m²) takes the bounds of M + D out of gaintune's range: {e}")
    })?;
    let model = match model {
        Some(mut ctx) => {
            ctx.robot.bare = ctx
                .robot
                .bare
                .with_armature(&d)
                .map_err(|e| e.to_string())?;
            ctx.robot.planar = None;
            Some(ctx)
        }
        None => None,
    };
    Ok((shifted, model))
}

/// (min, max) of the rotors' reflected inertia D (0 for an empty one).
fn rotor_diagonal(d: &[f64]) -> (f64, f64) {
    let (lo, hi) = d.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), x| {
        (lo.min(*x), hi.max(*x))
    });
    (if lo.is_finite() { lo } else { 0.0 }, hi)
}

/// The robot of a tune or check as the bounds search sees it: without the rotors'
/// armature (which [`reflect_rotors`] adds to the answer once), so that its box's
/// `bounds.detail` and `model_hash` are the arm's, as for a `check`.
pub(crate) fn without_rotors(robot: &crate::robot::ModelRobot) -> crate::robot::ModelRobot {
    let mut plain = robot.clone();
    plain.bare.armature.clear();
    plain
}

/// The request's `disturbance`, validated, for the gravity-compensated laws; refused
/// (and `None`) for the others.
fn disturbance_spec(
    c: &mut Checker,
    raw: &RawRequest,
    dof: Option<usize>,
    law: LawName,
) -> Option<DisturbanceSpec> {
    let gravity = matches!(
        law,
        LawName::PdGravityCompensation | LawName::PidGravityCompensation
    );
    let Some(d) = &raw.disturbance else {
        return Some(DisturbanceSpec::default());
    };
    if !gravity {
        c.push(
            "/disturbance",
            format!(
                "used only by pd_gravity_compensation and pid_gravity_compensation (Arimoto–Miyazaki (18)–(21)); {} has no disturbance theorem here",
                law.name()
            ),
        );
        return None;
    }
    let k1 = match d.k1 {
        Some(v) => c.value("/disturbance/k1", v, Sign::NonNegative),
        None => Some(0.0),
    };
    let k2 = match d.k2 {
        Some(v) => c.value("/disturbance/k2", v, Sign::NonNegative),
        None => Some(0.0),
    };
    let bias = match &d.bias {
        Some(b) => c.per_joint("/disturbance/bias", b, dof, Sign::Any),
        None => Some(Vec::new()),
    };
    Some(DisturbanceSpec {
        k1: k1?,
        k2: k2?,
        bias: bias?,
        ..DisturbanceSpec::default()
    })
}

/// The fields only the decentralised laws read are refused for the others.
fn reject_decentralised_fields(c: &mut Checker, raw: &RawRequest) {
    let why = "used only by the decentralised laws";
    c.forbid("/motion", &raw.motion, why);
    c.forbid("/pole_search", &raw.pole_search, why);
    if let Some(ctl) = &raw.controller {
        c.forbid("/controller/delta", &ctl.delta, why);
    }
    reject_task_space_fields(c, raw);
}

/// `disturbance` and `motors` (Arimoto–Miyazaki Secs. 2–3) are refused for the laws
/// other than the gravity-compensated ones.
fn reject_gravity_only_fields(c: &mut Checker, raw: &RawRequest) {
    let why = "used only by pd_gravity_compensation and pid_gravity_compensation";
    c.forbid("/disturbance", &raw.disturbance, why);
    c.forbid("/motors", &raw.motors, why);
}

/// The fields only the task-space PID reads are refused for the others.
fn reject_task_space_fields(c: &mut Checker, raw: &RawRequest) {
    let why = "used only by task_space_pid (the tip's target in task coordinates)";
    c.forbid("/y_d", &raw.y_d, why);
    if let Some(ctl) = &raw.controller {
        c.forbid("/controller/task_axes", &ctl.task_axes, why);
    }
}

/// The simulation fields other than `t_final` (which `tune` takes for its
/// verification) are refused.
fn reject_run_fields(c: &mut Checker, raw: &RawRequest, why: &str) {
    c.forbid("/integrator", &raw.integrator, why);
    c.forbid("/samples", &raw.samples, why);
    c.forbid("/controller_rate", &raw.controller_rate, why);
    c.forbid("/plant", &raw.plant, why);
    c.forbid("/budget", &raw.budget, why);
}

fn reject_kind(c: &mut Checker, raw: &RawRequest) {
    c.forbid(
        "/kind",
        &raw.kind,
        "allowed only in batch requests (it selects the command there)",
    );
}

/// Validates a `tune` request of any law that tunes.
pub fn tune_request_within(
    raw: &RawRequest,
    limit: &WorkLimit,
) -> Result<TuneRequest, InvalidInput> {
    match raw.controller.as_ref().and_then(|c| c.law) {
        Some(law @ (LawName::PdGravityCompensation | LawName::PidGravityCompensation)) => {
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
fn refuted_by_the_model(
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
fn verification_t_final(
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
fn tune_common(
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
        .is_some_and(|l| {
            matches!(
                l,
                LawName::PidGravityCompensation | LawName::PdGravityCompensation
            )
        });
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

fn gravity_tune_problem(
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
        })
    })();
    c.finish(problem)
}

/// Validates a `check` request.
pub fn check_problem(raw: &RawRequest) -> Result<CheckProblem, InvalidInput> {
    check_problem_within(raw, &WorkLimit::none(), 1.0)
}

/// Where a `check` or a gravity-compensated `tune` proves its bounds (issue #28).
enum Domain {
    /// On the motion's box ([`resolve_motion`], [`resolve_motion_start`]); also when
    /// a `"motion"` asked for was refused (the error is pushed, nothing resolves).
    MotionBox,
    /// On the robot's own domain, with why the default box stood aside, if it did.
    Own { default_skipped: Option<String> },
}

/// For a `check` or `tune`: whether the request asks for `bounds_options.domain:
/// "motion"` (issue #28) or gets it by default (`pid_gravity_compensation` from a
/// given q0 without a domain), and whether this version certifies it for the
/// request: `pid_gravity_compensation` on a preset or URDF with q_d, without
/// Coulomb friction (a disturbance, a payload range, viscous friction and DC motors
/// allowed), revolute
/// joints, the case `laws::arimoto::region` proves. An explicit `"motion"` anywhere
/// else is refused at the domain's pointer with what to use instead; the default
/// stands aside with the same reason.
fn motion_domain(
    c: &mut Checker,
    source: Option<&RobotSource>,
    law: LawName,
    raw: &RawRequest,
    friction: Option<&Friction>,
) -> Domain {
    let own = Domain::Own {
        default_skipped: None,
    };
    let Some(robot) = source_model(source) else {
        return own;
    };
    let asked = robot.settings.domain == crate::model::bounds::BoundsDomain::Motion;
    // Without a domain, the PID from a given q0 is proved on its motion's box where
    // that proof applies (below), else on a full turn, silently.
    let by_default = !robot.domain_given
        && law == LawName::PidGravityCompensation
        && raw.q0.is_some()
        && matches!(source, Some(RobotSource::Model(_)));
    if !asked && !by_default {
        return own;
    }
    let pointer = "/robot/bounds_options/domain";
    let why = if law != LawName::PidGravityCompensation {
        Some(format!(
            "\"motion\" certifies pid_gravity_compensation only (its certificate is local, from a sublevel set of (29)); {} needs \"full_turn\"",
            law.name()
        ))
    } else if robot.method == crate::model::bounds::Method::Sampled {
        // The box's proof rests on sound bounds over the box; sampled ones certify
        // nothing, and a tune on them found no candidate to widen (the web form's
        // sampled Panda lost its verification when its damping stopped sending it
        // to a full turn).
        Some("\"motion\" proves its box's bounds with the sound search: bounds_method \"sampled\" runs on a full turn".to_string())
    } else if matches!(source, Some(RobotSource::Recorded(..))) {
        Some(
            "\"motion\" proves its bounds on the motion's box itself: drop the recorded bounds"
                .to_string(),
        )
    } else if raw.q_d.is_none() {
        Some("\"motion\" needs q_d (the box is around q0 → q_d)".to_string())
    } else if friction.is_some_and(Friction::has_coulomb) {
        Some("\"motion\" is proved without Coulomb friction only in this version (the plant has it, from the request or the URDF's <dynamics friction>; the PID's certificate is withheld under it anyway): give friction.coulomb 0 or use \"full_turn\"".to_string())
    } else if robot
        .bare
        .joints
        .iter()
        .any(|j| j.kind == crate::model::JointKind::Prismatic)
    {
        Some("\"motion\" is proved for revolute joints (a prismatic joint's box has no bound of M that the PID's theorem covers); use \"full_turn\"".to_string())
    } else {
        None
    };
    match why {
        Some(why) if asked => {
            c.push(pointer, why);
            Domain::MotionBox
        }
        Some(why) => Domain::Own {
            default_skipped: Some(why),
        },
        None => Domain::MotionBox,
    }
}

/// The bounds of a `check` or gravity-compensated `tune` where [`motion_domain`]
/// puts them: on the motion's box by `on_box` (given the model robot), else over the
/// robot's own domain ([`resolve_robot`]), whose notes then say why the default box
/// stood aside (review of issue #28, F5: a payload range flipped a request to a full
/// turn without a word).
fn resolve_by_domain(
    c: &mut Checker,
    source: Option<RobotSource>,
    (law, raw, friction): (LawName, &RawRequest, Option<&Friction>),
    (limit, share): (&WorkLimit, f64),
    on_box: impl FnOnce(
        &mut Checker,
        &crate::robot::ModelRobot,
    ) -> Option<(RobotBounds, Option<ModelContext>)>,
) -> Option<(RobotBounds, Option<ModelContext>)> {
    match motion_domain(c, source.as_ref(), law, raw, friction) {
        Domain::MotionBox => match &source {
            Some(RobotSource::Model(robot)) => on_box(c, robot),
            _ => None,
        },
        Domain::Own { default_skipped } => {
            let mut resolved = resolve_robot(c, source, limit, share);
            if let (Some(why), Some((_, Some(model)))) = (default_skipped, resolved.as_mut()) {
                model.detail.notes.push(format!(
                    "bounds over the full turn, not the motion's box that is the default for pid_gravity_compensation from a given q0: {why}"
                ));
            }
            resolved
        }
    }
}

/// Refuses `bounds_options.domain: "motion"` where this version does not certify
/// on it (every command but `check` and the gravity-compensated `tune`, which
/// [`motion_domain`] judges).
fn refuse_motion(c: &mut Checker, robot: Option<&crate::robot::ModelRobot>, command: &str) {
    if robot.is_some_and(|r| r.settings.domain == crate::model::bounds::BoundsDomain::Motion) {
        c.push(
            "/robot/bounds_options/domain",
            format!(
                "\"motion\" is available to check and tune of pid_gravity_compensation only in this version (its box is chosen from the gains, which {command} does not certify on it); use \"full_turn\""
            ),
        );
    }
}

/// The model of a preset or URDF robot (recorded bounds included), if the request has one.
fn source_model(source: Option<&RobotSource>) -> Option<&crate::robot::ModelRobot> {
    match source {
        Some(RobotSource::Model(r) | RobotSource::Recorded(r, ..)) => Some(r),
        _ => None,
    }
}

/// The bounds of a `"motion"` check (issue #28): proved on the box
/// `laws::arimoto::region::choose` settles on for these gains, with the rounds in
/// the detail's notes. The context keeps the robot as given; its detail names the
/// box (`domain`, `domain_kind: motion`) and the box's model hash.
#[allow(clippy::too_many_arguments)]
fn resolve_motion(
    c: &mut Checker,
    robot: &crate::robot::ModelRobot,
    gains: &crate::laws::arimoto::GravityCompensatedGains,
    (motors, viscous, disturbance): (Option<&Motors>, &[f64], Option<&DisturbanceSpec>),
    q0: &[f64],
    q_d: &[f64],
    limit: &WorkLimit,
    share: f64,
) -> Option<(RobotBounds, Option<ModelContext>)> {
    if !c.is_clean() {
        return None;
    }
    // Through DC motors the loop is the law's with A + G and M + D (motors), and
    // the plant's viscous friction adds F_v to A; the rest of the disturbance moves
    // the start's level (region, "Under a disturbance").
    let (gains, diagonal) = loop_gains_on_box(gains, motors, viscous);
    let boxed = box_disturbance(robot, disturbance, q_d);
    let start = crate::laws::arimoto::region::Start {
        q0,
        q_d,
        disturbance: boxed.as_ref(),
    };
    match prove_on_motion_box(robot, (&gains, diagonal), &start, limit, share) {
        Ok((bounds, model, _)) => Some((bounds, Some(model))),
        Err(e) => {
            c.push("/robot", e);
            None
        }
    }
}

/// The disturbance a `"motion"` certificate is under (`laws::arimoto::region`,
/// "Under a disturbance"): the request's bias and k₁, k₂ and the robot's payload
/// range against its nominal payload, resolved as `commands` resolves them for the
/// certificate, without the viscous friction (the box's damping); its k_v is k₂
/// times each box's λ_max{M}. `None` under exact compensation.
pub(crate) fn box_disturbance(
    robot: &crate::robot::ModelRobot,
    spec: Option<&DisturbanceSpec>,
    q_d: &[f64],
) -> Option<crate::laws::arimoto::disturbance::Disturbance> {
    use crate::laws::arimoto::disturbance::{PayloadError, resolve};
    let spec = DisturbanceSpec {
        viscous: Vec::new(),
        ..spec.cloned().unwrap_or_default()
    };
    let payload = PayloadError {
        bare: &robot.bare,
        nominal: robot.payload_mass,
        range: robot.payload_range,
    };
    resolve(&spec, Some(payload), Some(q_d), 0.0).and_then(|d| d.on_box())
}

/// The loop's gains on the motion's box — A + G through DC motors
/// (`motors::effective_gains`), + F_v with the plant's viscous friction
/// (`laws::arimoto::region`, "Viscous friction") — and the rotors' (min, max)
/// N²J_m, for [`prove_on_motion_box`]; the gains themselves and (0, 0) without
/// either.
pub(crate) fn loop_gains_on_box(
    gains: &crate::laws::arimoto::GravityCompensatedGains,
    motors: Option<&Motors>,
    viscous: &[f64],
) -> (crate::laws::arimoto::GravityCompensatedGains, (f64, f64)) {
    let (looped, diagonal) = match motors {
        Some(m) => (
            crate::laws::arimoto::motors::effective_gains(gains, m),
            rotor_diagonal(&m.reflected_inertia()),
        ),
        None => (gains.clone(), (0.0, 0.0)),
    };
    (
        crate::laws::arimoto::region::with_viscous_damping(&looped, viscous),
        diagonal,
    )
}

/// The bounds of `gains` on the motion's box (issue #28): proved on the box
/// `laws::arimoto::region::choose` settles on, with the rounds in the detail's notes,
/// and whether the sublevel set fits it. The context keeps the robot as given; its
/// detail names the box (`domain`, `domain_kind: motion`) and the box's model hash.
/// Used by `check` and by `tune`'s widening of its box (`commands`).
///
/// `gains` are the loop's (A + G through DC motors) and `diagonal` = (min, max) of a
/// constant D the robot's model lacks but the plant has (the rotors' N²J_m, which
/// `with_reflected_inertia` adds to the answer's bounds afterwards): each round's
/// fit is judged on the bounds of M + D (Weyl), and the bounds returned are the
/// model's own, so that D is added once.
pub(crate) fn prove_on_motion_box(
    robot: &crate::robot::ModelRobot,
    (gains, diagonal): (&crate::laws::arimoto::GravityCompensatedGains, (f64, f64)),
    start: &crate::laws::arimoto::region::Start<'_>,
    limit: &WorkLimit,
    share: f64,
) -> Result<(RobotBounds, ModelContext, bool), String> {
    use crate::laws::arimoto::region;
    let mut proved = Vec::new();
    let chosen = region::choose(gains, start, |b| {
        let on = robot.on_region(b);
        let (bounds, detail, hit) = on.bounds_cached(limit, share / (region::ROUNDS + 1) as f64)?;
        let seen = if diagonal.1 > 0.0 {
            bounds
                .with_constant_diagonal(diagonal.0, diagonal.1)
                .map_err(|e| format!("the bounds of M + D on the motion's box: {e}"))?
        } else {
            bounds.clone()
        };
        proved.push((on, detail, hit, bounds));
        Ok::<_, String>(seen)
    })?;
    let rounds = &chosen.rounds;
    let (Some((on, detail, hit, own)), Some(last)) =
        (proved.into_iter().nth(chosen.answer), chosen.chosen())
    else {
        return Err("no box was proved".to_string());
    };
    let mut detail = crate::robot::BoundsDetail {
        from_cache: hit,
        ..crate::robot::BoundsDetail::new(&on, &detail)
    };
    detail.notes.push(format!(
        "bounds proved on the motion's box (laws::arimoto::region), round {} of {} tried (at most {} widenings and one narrower try): {}",
        chosen.answer + 1,
        rounds.len(),
        region::ROUNDS,
        rounds
            .iter()
            .map(|r| match &r.fit {
                Some(f) => format!("fit {:.4} on half-widths {:?}", f.fit, r
                    .region
                    .iter()
                    .map(|[lo, hi]| crate::format::num(0.5 * (hi - lo)))
                    .collect::<Vec<_>>()),
                None => "no k_m".to_string(),
            })
            .collect::<Vec<_>>()
            .join("; ")
    ));
    let fits = last.fit.as_ref().is_some_and(region::RegionFit::holds);
    Ok((
        own,
        ModelContext {
            robot: robot.clone(),
            detail,
        },
        fits,
    ))
}

/// The bounds a `"motion"` tune shapes its gains on, before it has gains (issue #28):
/// proved on q_d ± min(π, max(0.5, 2‖q0 − q_d‖)) rad; `commands` widens the box for
/// the chosen gains when their sublevel set does not fit it.
fn resolve_motion_start(
    c: &mut Checker,
    robot: &crate::robot::ModelRobot,
    q0: &[f64],
    q_d: &[f64],
    limit: &WorkLimit,
    share: f64,
) -> Option<(RobotBounds, Option<ModelContext>)> {
    if !c.is_clean() {
        return None;
    }
    let half = (2.0 * crate::gains::distance(q0, q_d)).max(0.5);
    let region = crate::laws::arimoto::region::box_around(q_d, &vec![half; q_d.len()]);
    let on = robot.on_region(&region);
    match on.bounds_cached(limit, share) {
        Ok((bounds, detail, hit)) => {
            let mut detail = crate::robot::BoundsDetail {
                from_cache: hit,
                ..crate::robot::BoundsDetail::new(&on, &detail)
            };
            detail.notes.push(format!(
                "bounds proved on the motion's first box q_d ± {} rad, before the gains (laws::arimoto::region)",
                crate::format::num(half.min(std::f64::consts::PI))
            ));
            Some((
                bounds,
                Some(ModelContext {
                    robot: robot.clone(),
                    detail,
                }),
            ))
        }
        Err(e) => {
            c.push("/robot", e);
            None
        }
    }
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
        })
    })();
    c.finish(problem)
}

// ---------------------------------------------------------------- responses

/// A `bounds` request: `{"robot": <a preset or URDF model>}`.
#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawBoundsRequest {
    pub robot: Option<RawRobot>,
}

/// Parses a `bounds` request document (shape limits and unknown fields checked).
pub fn parse_bounds_request(text: &str) -> Result<RawBoundsRequest, InvalidInput> {
    bounds_request_from_value(&parse_json(text)?)
}

/// Deserialises an already-parsed JSON value into a [`RawBoundsRequest`].
pub fn bounds_request_from_value(
    value: &serde_json::Value,
) -> Result<RawBoundsRequest, InvalidInput> {
    super::json::typed_from_value(value)
}

/// Validates a `bounds` request document into the model robot to bound.
pub fn bounds_request(text: &str) -> Result<crate::robot::ModelRobot, InvalidInput> {
    bounds_request_from_raw(&parse_bounds_request(text)?)
}

/// Validates a parsed `bounds` request.
pub fn bounds_request_from_raw(
    raw: &RawBoundsRequest,
) -> Result<crate::robot::ModelRobot, InvalidInput> {
    let Some(robot) = &raw.robot else {
        return Err(InvalidInput::field(
            "/robot",
            "required: {\"preset\": ..} or {\"urdf\": ..}",
        ));
    };
    if robot.bounds.is_some() {
        return Err(InvalidInput::field(
            "/robot/bounds",
            "bounds computes bounds from a model: give \"preset\" or \"urdf\"",
        ));
    }
    let model = crate::robot::model_robot(&robot.model_fields()).map_err(InvalidInput::fields)?;
    if model.settings.domain == crate::model::bounds::BoundsDomain::Motion {
        return Err(InvalidInput::field(
            "/robot/bounds_options/domain",
            "\"motion\" is chosen from a check's gains (the box its sublevel set needs); bounds takes \"full_turn\" or \"joint_limits\"",
        ));
    }
    Ok(model)
}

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
struct RunFields {
    t_final: Option<f64>,
    method: Option<IntegratorChoice>,
    friction: Option<crate::sim::friction::Friction>,
    samples: Option<usize>,
    controller_rate: Option<Option<f64>>,
    plant_payload: Option<Option<f64>>,
    max_steps: Option<usize>,
    time_limit: Option<std::time::Duration>,
}

fn run_fields(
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
    let controller_rate = match raw.controller_rate {
        None => Some(None),
        Some(r) => c
            .value("/controller_rate", r, Sign::Positive)
            .filter(|r| {
                let ok = *r <= 1e6;
                if !ok {
                    c.push(
                        "/controller_rate",
                        format!("must be at most 1e6 Hz, got {r}"),
                    );
                }
                ok
            })
            .map(Some),
    };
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

/// Whether a request names one of Bestaoui's decentralised laws (such a request is
/// validated by [`decentralised_problem`], not by the other validators).
pub fn is_decentralised(raw: &RawRequest) -> bool {
    raw.controller
        .as_ref()
        .and_then(|c| c.law)
        .is_some_and(|l| matches!(l, LawName::DecentralisedPd | LawName::DecentralisedPid))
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
    let variant = match ctl.law {
        Some(LawName::DecentralisedPid) => crate::laws::bestaoui::Variant::Pid,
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

/// Whether a request names the task-space PID (validated by [`task_space_problem`]).
pub fn is_task_space(raw: &RawRequest) -> bool {
    raw.controller
        .as_ref()
        .and_then(|c| c.law)
        .is_some_and(|l| l == LawName::TaskSpacePid)
}

/// Largest |y₀| component, m.
pub const MAX_TASK_COORDINATE: f64 = 100.0;

/// Validates a request for the task-space PID (`tune`, `check` or `simulate`): a
/// model (its tip's kinematics), the task axes (m ≤ n), y₀, q0, the gains (given;
/// `tune` designs them) and the run's fields; the model's bounds (λ_max{M}) are
/// computed last, within `limit`. Fields of the other laws are refused.
pub fn task_space_problem(
    raw: &RawRequest,
    kind: CommandKind,
    limit: &WorkLimit,
) -> Result<TaskSpaceProblem, InvalidInput> {
    use crate::laws::task_space::{Axis, TaskSpaceGains, TaskTarget, answer::TaskTuneSettings};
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
    let axes: Option<Vec<Axis>> = match &ctl.task_axes {
        None => Some(vec![Axis::X, Axis::Y, Axis::Z]),
        Some(names) => {
            let mut axes = Vec::new();
            let mut ok = !names.is_empty();
            if names.is_empty() {
                c.push(
                    "/controller/task_axes",
                    "must name at least one axis of \"x\", \"y\", \"z\"",
                );
            }
            for (i, name) in names.iter().enumerate() {
                match Axis::from_name(name) {
                    Some(a) if !axes.contains(&a) => axes.push(a),
                    Some(_) => {
                        c.push(
                            format!("/controller/task_axes/{i}"),
                            format!("{name:?} is named twice"),
                        );
                        ok = false;
                    }
                    None => {
                        c.push(
                            format!("/controller/task_axes/{i}"),
                            format!("must be \"x\", \"y\" or \"z\", got {name:?}"),
                        );
                        ok = false;
                    }
                }
            }
            ok.then_some(axes)
        }
    };
    let m = axes.as_ref().map(Vec::len);
    if let (Some(m), Some(n)) = (m, dof)
        && m > n
    {
        c.push(
            "/controller/task_axes",
            format!(
                "{m} task axes{} for a {n}-joint arm: Sec. 4 needs n ≥ m (choose at most {n} axes the tip moves along, e.g. [\"x\", \"y\"] for the Pelican, which moves in the base's x–y plane)",
                if ctl.task_axes.is_none() { " (the default x, y, z)" } else { "" }
            ),
        );
    }
    // One number per task axis: the length message names m, not the joints.
    let per_axis = |c: &mut Checker, pointer: &str, v: &PerJoint, sign: Sign| -> Option<Vec<f64>> {
        if let (PerJoint::Array(xs), Some(m)) = (v, m)
            && xs.len() != m
        {
            c.push(
                pointer,
                format!(
                    "has {} entries; give one per task axis (m = {m}{}) or one number for all",
                    xs.len(),
                    if ctl.task_axes.is_none() {
                        ", the default x, y, z"
                    } else {
                        ""
                    }
                ),
            );
            return None;
        }
        c.per_joint(pointer, v, m, sign)
    };
    let y_d = match &raw.y_d {
        None => {
            c.push(
                "/y_d",
                "required: the tip's target on the task axes, m (one number per axis)",
            );
            None
        }
        Some(v) => {
            let got = per_axis(&mut c, "/y_d", &PerJoint::Array(v.clone()), Sign::Any);
            got.filter(|y| {
                let bad = y.iter().position(|v| v.abs() > MAX_TASK_COORDINATE);
                if let Some(i) = bad {
                    c.push(
                        format!("/y_d/{i}"),
                        format!("must be within ±{MAX_TASK_COORDINATE} m, got {}", y[i]),
                    );
                }
                bad.is_none()
            })
        }
    };
    let q0 = c.per_joint_or("/q0", raw.q0.as_ref(), dof, Sign::Any, 0.0);
    within_joint_limits(&mut c, source.as_ref(), raw, None, q0.as_deref());
    let gains = match (kind, &ctl.kd, &ctl.kp, &ctl.ki) {
        (CommandKind::Tune, None, None, None) => Some(None),
        (CommandKind::Tune, ..) => {
            for (pointer, given) in [
                ("/controller/kd", ctl.kd.is_some()),
                ("/controller/kp", ctl.kp.is_some()),
                ("/controller/ki", ctl.ki.is_some()),
            ] {
                if given {
                    c.push(
                        pointer,
                        "tune designs the gains: give them to check or simulate",
                    );
                }
            }
            None
        }
        (_, kd, kp, ki) => {
            let mut need = |pointer: &str, v: Option<&PerJoint>, what: &str| {
                if v.is_none() {
                    c.push(pointer, format!("required: {what}"));
                }
            };
            need(
                "/controller/kd",
                kd.as_ref(),
                "A, joint damping per joint, N m s/rad",
            );
            need(
                "/controller/kp",
                kp.as_ref(),
                "B, task stiffness per axis, N/m",
            );
            need(
                "/controller/ki",
                ki.as_ref(),
                "C, task integral gain per axis, N/(m s) (0 for the task-space PD)",
            );
            let kd = kd
                .as_ref()
                .and_then(|v| c.per_joint("/controller/kd", v, dof, Sign::Positive));
            let kp = kp
                .as_ref()
                .and_then(|v| per_axis(&mut c, "/controller/kp", v, Sign::Positive));
            let ki = ki
                .as_ref()
                .and_then(|v| per_axis(&mut c, "/controller/ki", v, Sign::NonNegative));
            // Floors that keep c/b and a/λ finite (1e-300 made α_lo infinite, and
            // an infinite condition side is written as null): far below any arm's.
            let floor = |c: &mut Checker, pointer: &str, v: Option<Vec<f64>>, what: &str| {
                v.filter(|xs| {
                    let bad = xs
                        .iter()
                        .position(|x| *x < crate::laws::task_space::GAIN_FLOOR);
                    if let Some(i) = bad {
                        c.push(
                            format!("{pointer}/{i}"),
                            format!(
                                "{what} must be at least {:e}, got {}",
                                crate::laws::task_space::GAIN_FLOOR,
                                xs[i]
                            ),
                        );
                    }
                    bad.is_none()
                })
            };
            let kd = floor(&mut c, "/controller/kd", kd, "A (damping)");
            let kp = floor(&mut c, "/controller/kp", kp, "B (stiffness)");
            match (kd, kp, ki) {
                (Some(kd), Some(kp), Some(ki)) => Some(Some(TaskSpaceGains { kd, kp, ki })),
                _ => None,
            }
        }
    };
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
