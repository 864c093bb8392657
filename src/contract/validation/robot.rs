//! The robot and its plant: a preset, a URDF or given bounds, resolved (joint limits, the
//! model's bounds); the plant's friction and motors, the rotors' reflected inertia.

#[allow(unused_imports)]
use super::*;

/// The validated robot, and the number of joints whenever it is known (so that
/// per-joint arrays are still checked when another robot field is wrong).
pub(super) fn robot_from(
    c: &mut Checker,
    robot: Option<&RawRobot>,
) -> (Option<RobotSource>, Option<usize>) {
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
pub(super) fn within_joint_limits(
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
pub(super) fn resolve_robot(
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

pub(super) fn bounds_from(
    c: &mut Checker,
    robot: &RawRobot,
) -> (Option<RobotBounds>, Option<usize>) {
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

/// For a URDF robot, what an error about the number of per-joint entries must add
/// (issue #27): which chain was taken, how, and the other tips; `None` otherwise.
pub(super) fn chain_text(source: Option<&RobotSource>) -> Option<String> {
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
pub(super) fn explain_chain(c: &mut Checker, source: Option<&RobotSource>) {
    if let Some(text) = chain_text(source) {
        c.annotate("entries; the robot has dof", &text);
    }
}

/// The URDF facts of a validated robot source, when it is a URDF model.
pub(super) fn urdf_facts(source: Option<&RobotSource>) -> Option<&crate::robot::UrdfFacts> {
    match source {
        Some(RobotSource::Model(r) | RobotSource::Recorded(r, ..)) => r.urdf.as_ref(),
        _ => None,
    }
}

/// The plant's friction (issue #27): each part (`friction.viscous`,
/// `friction.coulomb`) from the request when it gives it, else the URDF's
/// `<dynamics damping friction>`, else none.
pub(super) fn friction_of(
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

/// The request's `motors`, validated, for the gravity-compensated laws; refused (and
/// `None`) for the others. `Some(None)`: no motors.
pub(super) fn motors_spec(
    c: &mut Checker,
    raw: &RawRequest,
    dof: Option<usize>,
    law: LawName,
    reductions: Option<Vec<Option<f64>>>,
) -> Option<Option<Motors>> {
    let Some(m) = &raw.motors else {
        return Some(None);
    };
    if !law.compensates_gravity() {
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
pub(super) fn with_reflected_inertia(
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
pub(super) fn rotor_diagonal(d: &[f64]) -> (f64, f64) {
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
