//! The motion's box (`robot.bounds_options.domain: "motion"`, issue #28): the domain a
//! request asks for, the box's bounds proved and its fixed point (`laws::arimoto::region`).

#[allow(unused_imports)]
use super::*;

/// Where a `check` or a gravity-compensated `tune` proves its bounds (issue #28).
pub(super) enum Domain {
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
pub(super) fn motion_domain(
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
        && law.certifies_on_motion_box()
        && raw.q0.is_some()
        && matches!(source, Some(RobotSource::Model(_)));
    if !asked && !by_default {
        return own;
    }
    let pointer = "/robot/bounds_options/domain";
    let why = if !law.certifies_on_motion_box() {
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
pub(super) fn resolve_by_domain(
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
pub(super) fn refuse_motion(
    c: &mut Checker,
    robot: Option<&crate::robot::ModelRobot>,
    command: &str,
) {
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
pub(super) fn source_model(source: Option<&RobotSource>) -> Option<&crate::robot::ModelRobot> {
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
pub(super) fn resolve_motion(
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
pub(super) fn resolve_motion_start(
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
