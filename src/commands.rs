//! The commands over validated problems: `tune`, `check`, `bounds`, `simulate`.
//! Pure: no I/O, no printing, and no panics on a problem that passed
//! [`crate::contract`]'s validation.
//!
//! A command reaches its law only through [`crate::laws`] ([`crate::laws::Controller`]): the
//! law gives its conditions, this module adds what every certificate needs
//! (`finish_certificate`) and, on a model, the verification run.

use crate::laws::arimoto::disturbance::{Disturbance, PayloadError, resolve};
use std::sync::Arc;

use crate::laws::report::{Condition, StabilityReport};
use crate::laws::{Gains, Task, kasac};
use crate::outcome::{BoundsReport, TuneResponse};
use crate::problem::{CheckProblem, TuneProblem};
use crate::robot::ModelContext;
use crate::work::WorkLimit;

/// Tunes K_D and K_I of Kasac's saturated PID by minimising Î (49) with the fixed point
/// (54)–(55), cross-checks with argmin, and certifies the result with (34); on a
/// model, verifies it by simulation.
pub fn tune(p: &TuneProblem) -> TuneResponse {
    tune_within(p, &WorkLimit::none())
}

/// The scalings t of K_D and K_I tried by [`scale_for_rate`]: 0.85ʲ, j = 1 … 40
/// (down to t ≈ 1.5·10⁻³).
const RATE_SCALINGS: i32 = 40;

/// A saturated-PID tune at a controller rate its Î-optimal gains miss, and nothing
/// else in the way: K_D and K_I scaled together by the largest t = 0.85ʲ whose
/// certificate holds at the rate. A common scaling keeps (34), whose two sides are
/// both linear in (K_D, K_I), and shortens μ = a_M/λ_min in the hold's error (on the
/// Kasac 2R preset the period grows from 7.1·10⁻⁵ s at t = 1 to 1.8·10⁻⁴ s at
/// t = 0.05, Î ten times worse). The gains, their certificate and the notes change;
/// the optimiser's figures stay the optimum's, and the notes say so.
fn scale_for_rate(tuned: &mut kasac::tune::Tuned, task: &Task<'_>) {
    let Some(period) = task.controller_period else {
        return;
    };
    let only_rate = tuned.stability.reasons.len() == 1
        && tuned.stability.reasons[0] == "sampled.period_within_certified";
    let Some(optimum) = tuned.gains.clone().filter(|_| only_rate) else {
        return;
    };
    let scaled = |t: f64| kasac::SaturatedPidGains {
        kd: optimum.kd.iter().map(|k| k * t).collect(),
        ki: optimum.ki.iter().map(|k| k * t).collect(),
        ..optimum.clone()
    };
    let optimum_period = tuned
        .stability
        .sampled_data
        .as_ref()
        .and_then(|s| s.max_period);
    for j in 1..=RATE_SCALINGS {
        let t = 0.85f64.powi(j);
        let gains = scaled(t);
        let mut report = crate::laws::Controller::certificate(&gains, task);
        finish_certificate(&mut report, task);
        kasac::sampled::push_sampled_data(&mut report, &gains, task);
        if report.certified {
            // Î is the loop's, K_D + F_v (as the minimisation's).
            let looped = gains.with_friction(task);
            let estimate = tuned
                .estimate_at(
                    crate::gains::min_entry(&looped.kd),
                    crate::gains::max_entry(&looped.ki),
                )
                .map_or("undefined".to_string(), crate::format::num);
            tuned.notes.push(format!(
                "at controller_rate {} Hz the Î-optimal gains (K_D {:?}, K_I {:?}) are not certified (their period {} s); K_D and K_I scaled together by t = {} (which keeps (34): both its sides scale with t) are, with period {} s and Î (49) = {estimate}: these are the gains below; the optimizer's figures and performance estimate are the optimum's",
                crate::format::num(1.0 / period),
                optimum.kd,
                optimum.ki,
                optimum_period.map_or("null".to_string(), crate::format::num),
                crate::format::num(t),
                report
                    .sampled_data
                    .as_ref()
                    .and_then(|s| s.max_period)
                    .map_or("null".to_string(), crate::format::num),
            ));
            tuned.gains = Some(gains);
            tuned.stability = report;
            return;
        }
    }
    tuned.notes.push(format!(
        "at controller_rate {} Hz neither the Î-optimal gains (period {} s) nor K_D and K_I scaled together by any t = 0.85ʲ down to {} are certified: the rate is beyond what this K_P and these bounds allow",
        crate::format::num(1.0 / period),
        optimum_period.map_or("null".to_string(), crate::format::num),
        crate::format::num(0.85f64.powi(RATE_SCALINGS))
    ));
}

/// [`tune`] with its verification run inside the request's work limit.
pub fn tune_within(p: &TuneProblem, limit: &WorkLimit) -> TuneResponse {
    let mut tuned = kasac::tune::minimise(p);
    let task = kasac::tune::task(p);
    finish_certificate(&mut tuned.stability, &task);
    if let Some(gains) = &tuned.gains {
        kasac::sampled::push_sampled_data(&mut tuned.stability, gains, &task);
    }
    scale_for_rate(&mut tuned, &task);
    let performance = tuned.proved_performance(p);
    let mut reasons = tuned.stability.reasons.clone();
    let mut payload_verifications = Vec::new();
    let verification = match (&p.model, &tuned.gains) {
        (Some(model), Some(gains)) => {
            let gains: crate::laws::Gains = Arc::new(gains.clone());
            let run = |plant_payload, reasons: &mut Vec<String>, notes: &mut Vec<String>| {
                verify(
                    model,
                    Arc::clone(&gains),
                    &task,
                    &tuned.stability,
                    performance,
                    Run {
                        t_final: p.verification_t_final,
                        plant_payload,
                    },
                    limit,
                    reasons,
                    notes,
                )
            };
            let nominal = run(None, &mut reasons, &mut tuned.notes);
            // A payload range is certified as a whole: the plant is simulated at
            // both its ends too (review of issue #26: a tune certified [0, 1] kg on
            // a run at 0 kg, and the 1 kg plant never reached q_d under u_max).
            let [lo, hi] = model.robot.payload_range;
            if hi > lo {
                for m in [lo, hi] {
                    if let Some(r) = run(Some(m), &mut reasons, &mut tuned.notes) {
                        payload_verifications.push(r);
                    }
                }
                let mut seen = std::collections::HashSet::new();
                reasons.retain(|r| seen.insert(r.clone()));
            }
            nominal
        }
        _ => None,
    };
    let mut response = tuned.response(p, performance, reasons, verification, payload_verifications);
    if let Some(hint) = gravity_law_hint(p, &response.reasons) {
        response.notes.push(hint);
    }
    response
}

/// The reasons that say Kasac's law fails on torque (its K_P bound √n·k_g, its
/// proportional torque, the statics, or the verification's torque).
const TORQUE_REASONS: [&str; 5] = [
    "kasac.k1_positive",
    "kasac.proportional_torque_within_limit",
    "torque.holding_at_target",
    "verification.torque_limit_exceeded",
    "verification.not_settled",
];

/// Issue #27: a `tune` that named no law gets Kasac's saturated PID; on a model
/// with gravity, when that fails on torque, the answer says that the gravity-
/// compensated PID exists (a user who copied a default and saw "not certified" on
/// torque should hear of the law that is likely what they want).
fn gravity_law_hint(p: &TuneProblem, reasons: &[String]) -> Option<String> {
    let gravity = p.bounds.gravity_lipschitz() > 0.0;
    let on_torque = reasons.iter().any(|r| TORQUE_REASONS.contains(&r.as_str()));
    (p.law_defaulted && p.model.is_some() && gravity && on_torque).then(|| {
        format!(
            "hint: the request names no law, so this is Kasac's saturated PID (the default), which compensates no gravity: it needs λ_m{{K_P}} > √n·k_g = {} N m/rad and holds the arm against gravity with its integral, and the torque limits do not allow that here ({}). On a model, \"controller\": {{\"law\": \"pid_gravity_compensation\"}} compensates gravity with the model's g(q) and tunes each joint within u_max",
            crate::format::num((p.bounds.dof() as f64).sqrt() * p.bounds.gravity_lipschitz()),
            reasons
                .iter()
                .filter(|r| TORQUE_REASONS.contains(&r.as_str()))
                .cloned()
                .collect::<Vec<_>>()
                .join(", ")
        )
    })
}

/// `tune` of any law that tunes: Kasac's (Î minimised) or a gravity-compensated one.
pub fn tune_request_within(
    request: &crate::problem::TuneRequest,
    limit: &WorkLimit,
) -> crate::outcome::TuneOutcome {
    use crate::outcome::TuneOutcome;
    use crate::problem::TuneRequest;
    match request {
        TuneRequest::Kasac(p) => TuneOutcome::Kasac(Box::new(tune_within(p, limit))),
        TuneRequest::GravityCompensated(p) => {
            TuneOutcome::GravityCompensated(Box::new(tune_gravity_within(p, limit)))
        }
    }
}

/// Tunes a gravity-compensated law on a model ([`crate::laws::arimoto::tune`]), then
/// certifies the chosen gains in full (the law-neutral conditions added) and
/// verifies them as `check` does.
pub fn tune_gravity_within(
    p: &crate::problem::GravityTuneProblem,
    limit: &WorkLimit,
) -> crate::outcome::GravityTuneResponse {
    use crate::laws::arimoto::tune::{GravityTuneTask, tune as tune_law};
    use crate::outcome::{
        GravityCandidateReport, GravityGainsReport, GravityTuneResponse, GravityTuningReport,
    };
    let robot = &p.model.robot;
    let controller_model = robot.nominal();
    let [lo, hi] = robot.payload_range;
    let plants: Vec<crate::model::Model> = if hi > lo {
        [lo, hi]
            .iter()
            .filter_map(|&m| robot.bare.with_payload(m).ok())
            .collect()
    } else {
        vec![controller_model.clone()]
    };
    let spec = crate::laws::arimoto::disturbance::DisturbanceSpec {
        viscous: p.friction.viscous.clone(),
        ..p.disturbance.clone()
    };
    let disturbance = resolve(
        &spec,
        Some(PayloadError {
            bare: &robot.bare,
            nominal: robot.payload_mass,
            range: robot.payload_range,
        }),
        Some(&p.q_d),
        p.bounds.mass_matrix_max_eigenvalue(),
    );
    let task = GravityTuneTask {
        disturbance: disturbance.as_ref(),
        motors: p.motors.as_ref(),
        controller_model: &controller_model,
        plants: &plants,
        bounds: &p.bounds,
        q_d: &p.q_d,
        q0: &p.q0,
        u_max: &p.u_max,
        tau: p.tau,
        payload_range: robot.payload_range,
        friction: Some(&p.friction),
        model: Some(&p.model),
        controller_period: p.controller_rate.map(|r| 1.0 / r),
    };
    let result = tune_law(&task, &p.settings, limit);
    let finite = |v: f64| v.is_finite().then_some(v);
    let gains_report = |g: &crate::laws::arimoto::GravityCompensatedGains| GravityGainsReport {
        kp: g.kp.clone(),
        kd: g.kd.clone(),
        ki: g.ki.clone(),
    };
    let law_task = Task {
        bounds: &p.bounds,
        model: Some(&p.model),
        q_d: Some(&p.q_d),
        q0: &p.q0,
        tau: p.tau,
        u_max: Some(&p.u_max),
        required_margin: p.settings.margin,
        disturbance: disturbance.as_ref(),
        motors: p.motors.as_ref(),
        friction: Some(&p.friction),
        controller_period: p.controller_rate.map(|r| 1.0 / r),
    };
    // Each candidate's full certificate: the law's conditions and the model's (M ≻ 0
    // proved, full-turn bounds, revolute joints, sound bounds), so that no candidate
    // reads as certified where the request cannot be.
    let full: Vec<StabilityReport> = result
        .candidates
        .iter()
        .map(|c| {
            let mut r = c.certificate.clone();
            finish_certificate(&mut r, &law_task);
            r
        })
        .collect();
    let candidates: Vec<GravityCandidateReport> = result
        .candidates
        .iter()
        .zip(&full)
        .map(|(c, f)| GravityCandidateReport {
            bandwidth: c.bandwidth,
            damping_ratio: c.damping_ratio,
            design_margin: c.design_margin,
            gains: gains_report(&c.gains),
            certified: f.certified,
            margin: finite(c.margin),
            index: finite(c.index),
            settling_time: c.settling_time,
            overshoot_ratio: finite(c.overshoot_ratio),
            torque_ratio: finite(c.torque_ratio),
            admissible: c.admissible && f.certified,
            pareto: c.pareto && f.certified,
            meets_aims: c.meets_aims,
        })
        .collect();
    // Chosen and proposed are decided on the full certificates: the model's
    // blockers (joint-limits domain, a prismatic joint) are added only here, and a
    // candidate the tuner found admissible may not be.
    use crate::laws::arimoto::tune::least_index;
    let mut full = full;
    let mut candidates = candidates;
    let mut chosen = least_index(&result.candidates, |i, c| c.admissible && full[i].certified);
    // The motion's box (issue #28): the gains were shaped and certified on a first
    // box; when none is certified there, the best candidates that meet every
    // simulated aim get a box of their own (laws::arimoto::region::choose), and the
    // first certified on its box is chosen, with that box's bounds.
    // At a controller rate no candidate reaches, the best one certified in
    // continuous time that meets every simulated aim is offered instead (the
    // sampled condition its only failing one), as an answer that says so.
    let below_rate = |c: &crate::laws::arimoto::tune::GravityCandidate| {
        p.controller_rate.is_some()
            && c.meets_simulated_aims(&p.settings)
            && c.certificate
                .conditions
                .iter()
                .all(|k| k.holds || k.id == "sampled.period_within_certified")
    };
    let proposed = if chosen.is_none() {
        least_index(&result.candidates, |_, c| c.meets_aims)
            .map(|i| (i, false))
            .or_else(|| least_index(&result.candidates, |_, c| below_rate(c)).map(|i| (i, true)))
    } else {
        None
    };
    let mut notes = result.notes.clone();
    // The motion's box (issue #28): the gains were shaped and certified on a first
    // box; when a better candidate's only failing condition is its fit there, it may
    // be certified on a box of its own.
    let on_motion_box = p.model.detail.domain_kind == crate::model::bounds::BoundsDomain::Motion;
    let widened = if on_motion_box {
        widen_on_motion_box(p, &result, chosen, &law_task, limit)
    } else {
        None
    };
    let box_text = |model: &ModelContext| {
        model
            .detail
            .domain
            .iter()
            .map(|[lo, hi]| format!("[{}, {}]", crate::format::num(*lo), crate::format::num(*hi)))
            .collect::<Vec<_>>()
            .join(" × ")
    };
    let mut widened = widened.inspect(|w| {
        notes.push(format!(
            "candidate {}'s sublevel set does not fit the first box: its own box was proved ({}), and it is certified there",
            w.0,
            box_text(&w.2)
        ));
    });
    // At a controller rate, gains certified on the first box are re-proved on the
    // box a check of them proves (review of issue #31: the two boxes' bounds differ,
    // and so do their periods, so a check at the rate could refuse what the tune
    // certified on its first box). The admissible candidates are tried best first
    // (at most MOTION_WIDENINGS) and the first certified on its own box is the
    // answer; when none is, the first box's choice stands and the note says what a
    // check of it finds.
    let mut own_box_note = None;
    if on_motion_box
        && p.controller_rate.is_some()
        && widened.is_none()
        && let Some(best) = chosen
    {
        let order = best_first(&result.candidates, |i, c| c.admissible && full[i].certified);
        let mut first = None;
        for i in order.into_iter().take(MOTION_WIDENINGS) {
            match own_box(p, &result.candidates[i].gains, &law_task, limit) {
                Some((bounds, model, report)) if report.certified => {
                    notes.push(format!(
                        "at controller_rate the gains (candidate {i}) are certified on the box a check of them proves ({}), so that a check at this rate agrees",
                        box_text(&model)
                    ));
                    widened = Some((i, bounds, model, report));
                    break;
                }
                other if i == best => first = Some(other),
                _ => {}
            }
        }
        if widened.is_none() {
            let period = first
                .flatten()
                .and_then(|(_, _, r)| r.sampled_data.and_then(|d| d.max_period));
            own_box_note = Some(match period {
                Some(h) => format!(
                    "the gains are certified at controller_rate on the tune's first box (bounds.detail.domain); a check of them proves a box of its own from the gains, where the certified period is {} s, shorter than 1/controller_rate: that check is not certified at this rate",
                    crate::format::period_down(h)
                ),
                None => "the gains are certified at controller_rate on the tune's first box (bounds.detail.domain); a check of them proves a box of its own from the gains, where they are not certified at this rate".to_string(),
            });
        }
    }
    let widened = widened.map(|(i, bounds, model, report)| {
        // The first box's choice, if any, stays a candidate there.
        candidates[i].certified = true;
        candidates[i].margin =
            Some(crate::laws::arimoto::tune::relative_margin(&report)).filter(|m| m.is_finite());
        candidates[i].admissible = true;
        candidates[i].meets_aims = true;
        full[i] = report;
        chosen = Some(i);
        (bounds, model)
    });
    // Why nothing was admissible, unless a box of its own certified a candidate.
    if chosen.is_none()
        && let Some(summary) = &result.failure_summary
    {
        notes.push(summary.clone());
    }
    let proposed = proposed.filter(|_| chosen.is_none());
    if on_motion_box && widened.is_none() && chosen.is_some() {
        notes.push(own_box_note.unwrap_or_else(|| "the gains are certified on the tune's first box (bounds.detail.domain); a check of them chooses a box from the gains themselves (laws::arimoto::region), so its bounds and box may differ while it certifies them too".to_string()));
    }
    let (bounds, model) = widened.unwrap_or_else(|| (p.bounds.clone(), p.model.clone()));
    let law_task = Task {
        bounds: &bounds,
        model: Some(&model),
        ..law_task
    };
    let mut reasons = Vec::new();
    let mut payload_verifications = Vec::new();
    if chosen.is_none() {
        reasons.push("tuning.no_admissible_gains".to_string());
    }
    match proposed {
        Some((i, false)) => notes.push(format!(
            "not certified: no candidate is admissible; the gains given are candidate {i}, which meets every simulated aim and whose law conditions hold, but whose certificate is blocked (reasons); they are offered for engineering, not as a certified answer"
        )),
        Some((i, true)) => notes.push(format!(
            "not certified: no candidate is certified at controller_rate; the gains given are candidate {i}, the best certified in continuous time that meets every simulated aim, whose certified period (stability.sampled_data.max_period) is shorter than 1/controller_rate; they are offered for engineering, not as a certified answer"
        )),
        None => {}
    }
    let proposed = proposed.map(|(i, _)| i);
    let (gains, stability, verification) = match chosen.or(proposed) {
        None => {
            // What blocks every candidate (e.g. bounds.sampled, model.prismatic_joint).
            if let Some((first, rest)) = full.split_first() {
                reasons.extend(
                    first
                        .reasons
                        .iter()
                        .filter(|r| rest.iter().all(|o| o.reasons.contains(r)))
                        .cloned(),
                );
            }
            (None, None, None)
        }
        Some(i) => {
            let chosen = &result.candidates[i];
            let mut stability = full[i].clone();
            let controller = crate::laws::arimoto::tune::controller(p.settings.law, &chosen.gains);
            // What the law adds once the certificate stands (the sampled-data
            // period), on the chosen gains' full certificate: at a controller rate
            // the candidates' screening carried it on the law's conditions alone,
            // so it is taken out and recomputed here.
            stability.remove_condition("sampled.period_within_certified");
            stability.sampled_data = None;
            controller.complete(&mut stability, &law_task);
            // The candidate's own line says what its full certificate says, the
            // sampled-data condition included (review of issue #31).
            if !stability.certified {
                candidates[i].certified = false;
            }
            reasons.extend(stability.reasons.iter().cloned());
            let run = |plant_payload| Run {
                t_final: p.verification_t_final,
                plant_payload,
            };
            let verification = verify(
                &model,
                Arc::clone(&controller),
                &law_task,
                &stability,
                None,
                run(None),
                limit,
                &mut reasons,
                &mut notes,
            );
            // With a payload range, the plant is also simulated at both its ends
            // (the controller's model keeps the nominal payload).
            if hi > lo {
                for m in [lo, hi] {
                    if let Some(r) = verify(
                        &model,
                        Arc::clone(&controller),
                        &law_task,
                        &stability,
                        None,
                        run(Some(m)),
                        limit,
                        &mut reasons,
                        &mut notes,
                    ) {
                        payload_verifications.push(r);
                    }
                }
                let mut seen = std::collections::HashSet::new();
                reasons.retain(|r| seen.insert(r.clone()));
            }
            (
                Some(gains_report(&chosen.gains)),
                Some(stability),
                verification,
            )
        }
    };
    GravityTuneResponse {
        certified: reasons.is_empty(),
        reasons,
        law: p.settings.law,
        gains,
        stability,
        bounds: BoundsReport {
            detail: Some(model.detail.clone()),
            ..BoundsReport::from(&bounds)
        }
        .with_motors(p.motors.as_ref()),
        verification,
        payload_verifications,
        motors: p.motors.as_ref().map(|m| m.report()),
        tuning: GravityTuningReport {
            settle_within: p.settings.settle_within,
            max_overshoot: p.settings.max_overshoot,
            torque_headroom: p.settings.torque_headroom,
            margin: p.settings.margin,
            integral_ratio: p.settings.integral_ratio,
            max_simulations: p.settings.max_simulations,
            bandwidth_caps: result.bandwidth_caps.iter().map(|&c| finite(c)).collect(),
            u_max: p.u_max.clone(),
            gravity_torque_max: result.gravity_torque_max.clone(),
            chosen,
            proposed,
            candidates,
            clock_cut: crate::sim::candidates_clock_cut(
                result
                    .candidates
                    .iter()
                    .filter_map(|c| c.clock_cut.as_ref()),
            ),
        },
        notes,
    }
}

/// For a `"motion"` tune (issue #28; `laws::arimoto::region`, "Tuning on the
/// motion's box"): of the candidates better than the first box's choice `chosen`
/// (by index) that meet every simulated aim and fail only the sublevel set's fit
/// there (`region_pending`), the best [`MOTION_WIDENINGS`] each get the box
/// `prove_on_motion_box` settles on for their gains; the first certified there is
/// returned with that box's bounds, model context and full certificate.
fn widen_on_motion_box(
    p: &crate::problem::GravityTuneProblem,
    result: &crate::laws::arimoto::tune::GravityTuneResult,
    chosen: Option<usize>,
    law_task: &Task<'_>,
    limit: &WorkLimit,
) -> Option<(
    usize,
    crate::bounds::RobotBounds,
    ModelContext,
    StabilityReport,
)> {
    let on_first_box = chosen.map(|i| result.candidates[i].index);
    let order = best_first(&result.candidates, |_, c| {
        c.region_pending
            && c.meets_simulated_aims(&p.settings)
            && on_first_box.is_none_or(|best| c.index < best)
    });
    order.into_iter().take(MOTION_WIDENINGS).find_map(|i| {
        own_box(p, &result.candidates[i].gains, law_task, limit)
            .filter(|(_, _, report)| report.certified)
            .map(|(bounds, model, report)| (i, bounds, model, report))
    })
}

/// The candidates that pass `keep` (given their position), least index I first,
/// ties by position (the order `least_index` picks from).
fn best_first(
    candidates: &[crate::laws::arimoto::tune::GravityCandidate],
    keep: impl Fn(usize, &crate::laws::arimoto::tune::GravityCandidate) -> bool,
) -> Vec<usize> {
    let mut order: Vec<usize> = (0..candidates.len())
        .filter(|&i| keep(i, &candidates[i]))
        .collect();
    order.sort_by(|&a, &b| {
        candidates[a]
            .index
            .total_cmp(&candidates[b].index)
            .then(a.cmp(&b))
    });
    order
}

/// The box a check of `gains` proves (`laws::arimoto::region::choose`, as
/// `contract` does for a check), with their full certificate there, the
/// sampled-data condition included at a controller rate; `None` when no box is
/// proved or the set does not fit it.
fn own_box(
    p: &crate::problem::GravityTuneProblem,
    gains: &crate::laws::arimoto::GravityCompensatedGains,
    law_task: &Task<'_>,
    limit: &WorkLimit,
) -> Option<(crate::bounds::RobotBounds, ModelContext, StabilityReport)> {
    // As for a check: the box is proved on the arm without rotors, its fit
    // judged on the loop's A + G and M + D, and D added to the answer once
    // (review of issue #28, F1: proved on the tune's model, which carries D,
    // the detail was of M + D and λ_min{M + D} got D a second time).
    let (looped, diagonal) =
        crate::contract::loop_gains_on_box(gains, p.motors.as_ref(), &p.friction.viscous);
    let boxed = law_task
        .disturbance
        .and_then(crate::laws::arimoto::disturbance::Disturbance::on_box);
    let start = crate::laws::arimoto::region::Start {
        q0: &p.q0,
        q_d: &p.q_d,
        disturbance: boxed.as_ref(),
    };
    let (bounds, model, fits) = crate::contract::prove_on_motion_box(
        &crate::contract::without_rotors(&p.model.robot),
        (&looped, diagonal),
        &start,
        limit,
        crate::contract::BOUNDS_SHARE_BEFORE_SIMULATION,
    )
    .ok()?;
    if !fits {
        return None;
    }
    let (bounds, model) =
        crate::contract::reflect_rotors(bounds, Some(model), p.motors.as_ref()).ok()?;
    let model = model?;
    let task = Task {
        bounds: &bounds,
        model: Some(&model),
        ..*law_task
    };
    let controller = crate::laws::arimoto::tune::controller(p.settings.law, gains);
    let mut report = controller.certificate(&task);
    finish_certificate(&mut report, &task);
    // At a controller rate a box that certifies the continuous loop is not
    // enough: the sampled-data claim must hold there too (recomputed on the
    // chosen gains' certificate later, the same inputs).
    if task.controller_period.is_some() {
        controller.complete(&mut report, &task);
    }
    Some((bounds, model, report))
}

/// How many of a `"motion"` tune's best candidates get a box of their own when none
/// is certified on the first box (each costs one `region::choose`, at most
/// `region::ROUNDS` bounds searches).
const MOTION_WIDENINGS: usize = 3;

/// What a verification run simulates: how long, and the plant's payload (None: the
/// nominal one, the controller's).
#[derive(Debug, Clone, Copy)]
struct Run {
    t_final: f64,
    plant_payload: Option<f64>,
}

/// Verifies certified-or-not gains on a model by simulating the closed loop for
/// `run.t_final` (dopri5, [`crate::problem::SimulationSettings::verification`]);
/// what fails is added to `reasons` (`verification.*`) and explained in `notes`.
#[allow(clippy::too_many_arguments)]
fn verify(
    model: &ModelContext,
    gains: Gains,
    task: &Task<'_>,
    stability: &StabilityReport,
    performance: Option<f64>,
    run: Run,
    limit: &WorkLimit,
    reasons: &mut Vec<String>,
    notes: &mut Vec<String>,
) -> Option<crate::sim::SimulationReport> {
    let q_d = task.q_d?;
    let mut settings = crate::problem::SimulationSettings::verification(q_d.len());
    settings.t_final = run.t_final;
    settings.plant_payload = run.plant_payload;
    // A controller rate the certificate is for: the run holds the torque between
    // updates as the controller does (issue #31).
    settings.controller_rate = task.controller_period.map(|h| 1.0 / h);
    if let Some(f) = task.friction {
        settings.viscous = f.viscous.clone();
        settings.coulomb = f.coulomb.clone();
    }
    let payload = run.plant_payload.unwrap_or(model.robot.payload_mass);
    let on = if run.plant_payload.is_some() {
        format!(" with a {payload} kg payload (an end of the payload range)")
    } else {
        String::new()
    };
    let problem = sim_problem(
        model,
        gains,
        q_d,
        task,
        &settings,
        stability,
        performance,
        limit,
    );
    match crate::sim::simulate(&problem) {
        Ok(mut r) => {
            r.plant_payload = Some(payload);
            let ok = r.passed;
            if r.metrics.torque_limit_exceeded {
                reasons.push("verification.torque_limit_exceeded".into());
            } else if !ok {
                reasons.push(format!("verification.{}", r.status.name()));
            }
            if stability.certified && !ok {
                let why = if r.metrics.torque_limit_exceeded {
                    "exceeded the torque limit".to_string()
                } else if r.status == crate::sim::Status::BudgetExhausted {
                    format!(
                        "did not reach t_final ({})",
                        r.notes.first().map_or("its budget ran out", String::as_str)
                    )
                } else {
                    format!(
                        "did not settle within its band (2 % of each step, at least {} rad) in {} s",
                        crate::sim::SETTLE_BAND_FLOOR,
                        run.t_final
                    )
                };
                notes.push(format!(
                    "not certified: the verification simulation{on} {why} (status {:?}, torque limit exceeded: {})",
                    r.status, r.metrics.torque_limit_exceeded
                ));
            }
            Some(r)
        }
        Err(e) => {
            reasons.push("verification.not_run".into());
            notes.push(format!("verification{on} not run: {e}"));
            None
        }
    }
}

/// The disturbance of a `check` problem (and, with `sim`, of the plant a `simulate`
/// runs: its friction and its payload), resolved against the model
/// ([`crate::laws::arimoto::disturbance::resolve`]).
fn disturbance_of(
    p: &CheckProblem,
    sim: Option<&crate::problem::SimulationSettings>,
) -> Option<Disturbance> {
    // Only the gravity-compensated laws have a disturbance theorem here (Kasac's
    // payload range is in its bounds: it compensates nothing).
    if !p.gains.law().compensates_gravity() {
        return None;
    }
    // The plant's viscous friction dissipates and enters the cross term of the
    // disturbance analysis; its Coulomb friction is the laws' to judge (the PID's is
    // withheld, the PD's offset stated): issue #27.
    let mut spec = p.disturbance.clone();
    spec.viscous = p.friction.viscous.clone();
    let payload = p.model.as_ref().map(|m| PayloadError {
        bare: &m.robot.bare,
        nominal: m.robot.payload_mass,
        range: match sim.and_then(|s| s.plant_payload) {
            Some(mass) => [mass, mass],
            None => m.robot.payload_range,
        },
    });
    resolve(
        &spec,
        payload,
        p.q_d.as_deref(),
        p.bounds.mass_matrix_max_eigenvalue(),
    )
}

/// The task of a `check` problem.
fn check_task<'a>(p: &'a CheckProblem, disturbance: Option<&'a Disturbance>) -> Task<'a> {
    Task {
        bounds: &p.bounds,
        model: p.model.as_ref(),
        q_d: p.q_d.as_deref(),
        q0: &p.q0,
        tau: p.tau,
        u_max: p.u_max.as_deref(),
        required_margin: p.required_margin,
        disturbance,
        motors: p.motors.as_ref(),
        friction: Some(&p.friction),
        controller_period: p.controller_rate.map(|r| 1.0 / r),
    }
}

/// Evaluates the certificate of the request's law on its gains: the law's
/// conditions, then what every certificate needs (`finish_certificate`), then
/// what the law adds once the whole certificate stands ([`crate::laws::Controller::complete`]:
/// for a saturated PID the index bound, and the nearest certified K_D, K_I when (34)
/// fails).
pub fn check(p: &CheckProblem) -> StabilityReport {
    check_under(p, disturbance_of(p, None).as_ref())
}

/// [`check`] under a resolved disturbance.
fn check_under(p: &CheckProblem, disturbance: Option<&Disturbance>) -> StabilityReport {
    let task = check_task(p, disturbance);
    let mut report = p.gains.certificate(&task);
    finish_certificate(&mut report, &task);
    p.gains.complete(&mut report, &task);
    report
}

/// [`check`] as the `check` response: the verdict, the bounds used, the certificate.
pub fn check_response(p: &CheckProblem) -> crate::outcome::CheckResponse {
    check_response_within(p, &WorkLimit::none())
}

/// [`check_response`] within the request's work limit. With a torque limit on a
/// model, the motion between start and target is simulated too
/// ([`torque_runs`]): no theorem bounds the torque there.
pub fn check_response_within(p: &CheckProblem, limit: &WorkLimit) -> crate::outcome::CheckResponse {
    let disturbance = disturbance_of(p, None);
    let mut stability = check_under(p, disturbance.as_ref());
    let runs = torque_runs(p, disturbance.as_ref(), &mut stability, limit);
    let mut runs = runs.into_iter();
    let verification = runs.next();
    crate::outcome::CheckResponse {
        certified: stability.certified,
        reasons: stability.reasons.clone(),
        bounds: BoundsReport::with_detail(&p.bounds, p.model.as_ref())
            .with_motors(p.motors.as_ref()),
        verification,
        payload_verifications: runs.collect(),
        motors: p.motors.as_ref().map(|m| m.report()),
        stability,
    }
}

/// The torque along the motion of a `check` with `u_max` on a model (issue #26):
/// the theorems assume the commanded torque is delivered, and no condition bounds
/// it between the start and the target (the statics at both ends are conditions),
/// so the closed loop is simulated as `tune` verifies it (dopri5, the request's
/// `t_final`, default 5 s, the plant clipped at u_max), with the nominal payload and
/// at each end of the payload range. A run whose commanded torque exceeds u_max
/// withholds the certificate (`verification.torque_limit_exceeded`), as does one
/// that has not settled by t_final (`verification.not_settled`: the motion after it
/// is unchecked, and gravity along the way may need more than u_max where the
/// statics at the target do not; unless `torque_on_set` proved the torque on the
/// whole sublevel set, which covers the rest of the motion), diverges, or cannot run within the work limit
/// (`verification.diverged`, `verification.not_run`, `verification.budget_exhausted`).
/// This is numerical evidence for the run from this q0, not a proof, and the
/// certificate's assumptions and domain say so.
fn torque_runs(
    p: &CheckProblem,
    disturbance: Option<&Disturbance>,
    stability: &mut StabilityReport,
    limit: &WorkLimit,
) -> Vec<crate::sim::SimulationReport> {
    let (Some(model), Some(_), Some(q_d)) = (&p.model, &p.u_max, &p.q_d) else {
        return Vec::new();
    };
    let task = check_task(p, disturbance);
    let [lo, hi] = model.robot.payload_range;
    let plants: Vec<Option<f64>> = if hi > lo {
        vec![None, Some(lo), Some(hi)]
    } else {
        vec![None]
    };
    // The set's torque bound is the continuous loop's: a held torque is not bounded
    // by it, so with a controller rate the runs decide (review of issue #31, W1).
    let torque_proved =
        stability.torque_on_set.as_ref().is_some_and(|t| t.proved) && p.controller_rate.is_none();
    stability.assumptions.push(if torque_proved {
        "the commanded torque stays within u_max between the start and the target: proved on the whole sublevel set the certificate keeps the state in (stability.torque_on_set, laws::arimoto::region); the closed loop simulated from this q0 confirms it"
    } else {
        "the commanded torque stays within u_max between the start and the target: no condition bounds it there; the closed loop was simulated from this q0 (the nominal payload and each end of the payload range), numerical evidence for this run, not a proof"
    });
    if disturbance.is_some_and(|d| d.user_constants) {
        stability.notes.push("the torque runs simulate the stated bias and payload but not a disturbance known only by its constants k₁, k₂ (disturbance.k1, k2): under it the torque along the motion is unchecked".into());
    }
    let mut reports = Vec::new();
    for plant_payload in plants {
        let payload = plant_payload.unwrap_or(model.robot.payload_mass);
        let run = |t_final: f64, stability: &StabilityReport| {
            let mut settings = crate::problem::SimulationSettings::verification(q_d.len());
            settings.plant_payload = plant_payload;
            settings.t_final = t_final;
            // At the request's controller rate, the torque held between updates as
            // the certificate is then for (issue #31).
            settings.controller_rate = p.controller_rate;
            settings.viscous = p.friction.viscous.clone();
            settings.coulomb = p.friction.coulomb.clone();
            let problem = sim_problem(
                model,
                Arc::clone(&p.gains),
                q_d,
                &task,
                &settings,
                stability,
                None,
                limit,
            );
            crate::sim::simulate(&problem)
        };
        // With the default t_final, a run that is still moving (not settled, within
        // u_max, not diverged or cut) is run again for longer; not when the torque is
        // proved on the whole set, since an unsettled run withholds nothing then.
        let horizons: Vec<f64> = if p.torque_run_extends && !torque_proved {
            crate::problem::TORQUE_RUN_HORIZONS
                .iter()
                .copied()
                .filter(|t| *t >= p.torque_run_t_final)
                .collect()
        } else {
            vec![p.torque_run_t_final]
        };
        let first = horizons.first().copied().unwrap_or(p.torque_run_t_final);
        let mut outcome = run(first, stability);
        for t in horizons.iter().skip(1) {
            let moving = outcome.as_ref().is_ok_and(|r| {
                r.status == crate::sim::Status::NotSettled && !r.metrics.torque_limit_exceeded
            });
            if !moving {
                break;
            }
            outcome = run(*t, stability);
        }
        match outcome {
            Ok(mut r) => {
                r.plant_payload = Some(payload);
                use crate::sim::Status;
                if r.metrics.torque_limit_exceeded {
                    stability.block(
                        "verification.torque_limit_exceeded",
                        format!(
                            "not certified: simulated with a {payload} kg payload, the commanded torque exceeds u_max during the motion (peak torques [{}] N m), so the loop that runs is the clipped one, which no theorem here covers",
                            r.metrics
                                .peak_torque
                                .iter()
                                .map(|t| crate::format::num(*t))
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    );
                } else if matches!(r.status, Status::Diverged | Status::BudgetExhausted) {
                    stability.block(
                        &format!("verification.{}", r.status.name()),
                        format!(
                            "not certified: the run with a {payload} kg payload that checks the torque along the motion ended {} ({}), so the motion is unchecked",
                            r.status.name(),
                            r.notes.first().map_or("", String::as_str)
                        ),
                    );
                } else if r.status != Status::Settled && torque_proved {
                    // The torque along the whole motion is proved on the sublevel
                    // set the certificate keeps the state in (issue #28, item 2):
                    // the run only confirms it, and an unsettled end leaves nothing
                    // unchecked.
                    stability.notes.push(format!(
                        "the torque run with a {payload} kg payload had not settled at {} s; the torque along the rest of the motion is proved within u_max on the sublevel set (torque_on_set), so this does not withhold the certificate",
                        r.t_final
                    ));
                } else if r.status != Status::Settled {
                    // Review of issue #26: a run cut before the arm reached the
                    // posture where gravity needs more than u_max certified a loop
                    // that sticks there; only a settled run has seen the motion.
                    stability.block(
                        "verification.not_settled",
                        format!(
                            "not certified: the torque run with a {payload} kg payload had not settled at {} s, so the torque along the rest of the motion is unchecked (the commanded torque stayed within u_max until then); give a longer t_final (at most {} s)",
                            r.t_final,
                            crate::contract::MAX_VERIFICATION_T_FINAL
                        ),
                    );
                }
                reports.push(r);
            }
            Err(e) => stability.block(
                "verification.not_run",
                format!("not certified: the torque along the motion could not be simulated ({e})"),
            ),
        }
    }
    reports
}

/// What every certificate needs beyond its law's conditions (issue #10), whatever
/// the law:
/// - on a model: M ≻ 0 proved on the domain (a condition on the sound lower bound of
///   λ_min{M}), bounds over a full turn (`joint_limits` bounds never certify), and
///   revolute joints only (every theorem here assumes them);
/// - on given bounds: λ_min{M} > 0 when given, else an assumption;
/// - the assumptions the theorems make and gaintune does not check.
fn finish_certificate(report: &mut StabilityReport, task: &Task<'_>) {
    // A loop run at a controller rate is certified only by a sampled-data claim
    // (issue #31), which only some laws have (`check` and `tune` refuse the rate for
    // the others; `simulate` runs any law at one).
    if let Some(period) = task.controller_period
        && !report.law.certifies_sampled_data()
    {
        report.block(
            "sampled.no_claim_for_law",
            format!(
                "not certified at controller_rate {} Hz: {} has no sampled-data certificate (only saturated_pid, pd_gravity_compensation and pid_gravity_compensation do: laws::kasac::sampled, laws::arimoto::sampled); its certificate is for the continuous-time loop",
                crate::format::num(1.0 / period),
                report.law.name()
            ),
        );
    }
    report.assumptions.insert(
        0,
        if task.motors.is_some() {
            "the motors are as stated (Arimoto–Miyazaki (39)–(42)) and their voltage v = Γ⁻¹τ_c is delivered at every instant (no voltage saturation); each rotor's inertia is its reflected N²J_m on M's diagonal (motors.rotor_inertia, 0 when not given: then it must be in the model if it matters), the high-gear-ratio model of MuJoCo's and Pinocchio's armature, which neglects a rotor's coupling with the rotation of the link that carries it (relative order 1/N)"
        } else {
            "the commanded torque is delivered at every instant (no actuator saturation or dynamics)"
        },
    );
    match task.model {
        Some(m) => {
            // With rotors, M + D ⪰ M + min D: the search's bound (at least 0, M
            // being a Gram matrix) plus D's least entry.
            let lambda_min = match m.robot.bare.armature.iter().copied().reduce(f64::min) {
                Some(d) => (m.detail.lambda_min.value.max(0.0) + d).next_down(),
                None => m.detail.lambda_min.value,
            };
            report.push_condition(Condition::greater(
                "model.mass_matrix_positive_definite",
                "Kasac et al. Property 1 / Arimoto–Miyazaki (29): M(q) ≻ 0 on the domain",
                "a proved lower bound of λ_min{M} over the domain > 0",
                lambda_min,
                0.0,
            ));
            if m.detail.domain_kind == crate::model::bounds::BoundsDomain::JointLimits {
                report.block(
                    "bounds.domain_joint_limits",
                    "not certified: the bounds are over the joint limits (bounds_options.domain \"joint_limits\"), but nothing keeps the state inside them; the theorems need bounds over a full turn of every revolute joint (\"full_turn\", the default)",
                );
            }
            if let Some(j) = m
                .robot
                .bare
                .joints
                .iter()
                .find(|j| j.kind == crate::model::JointKind::Prismatic)
            {
                report.block(
                    "model.prismatic_joint",
                    format!(
                        "not certified: joint {} is prismatic; both theorems assume revolute joints (λ_max{{M}} grows without bound along a prismatic axis)",
                        j.name
                    ),
                );
            }
        }
        None => match task.bounds.mass_matrix_min_eigenvalue() {
            Some(l) => report.push_condition(Condition::greater(
                "model.mass_matrix_positive_definite",
                "Kasac et al. Property 1 / Arimoto–Miyazaki (29): M(q) ≻ 0",
                "λ_min{M} (given) > 0",
                l,
                0.0,
            )),
            None => report
                .assumptions
                .push("M(q) ≻ 0 for every q (give robot.bounds.lambda_min to have it checked)"),
        },
    }
    push_holding_torque(report, task);
    // A URDF states what its drives deliver at most: without u_max nothing here
    // checks the torque against it (the certificate assumes it delivered), so say
    // so, with the numbers (review of issue #27).
    if task.u_max.is_none()
        && let Some(efforts) = task
            .model
            .and_then(|m| m.robot.urdf.as_ref())
            .and_then(|u| {
                u.joints
                    .iter()
                    .map(|j| j.effort)
                    .collect::<Option<Vec<f64>>>()
            })
    {
        report.notes.push(format!(
            "the URDF's effort limits are {efforts:?} N m, and this request gives no u_max: the certificate assumes every commanded torque is delivered and checks none against them; give u_max (these, or your controller's lower ones) to have the statics, the start and the motion's torque checked"
        ));
    }
    if task.u_max.is_some() {
        // Review of issue #26: the torque checks are for this start only (at rest at
        // q0 with a zero integral), whatever the theorem's own domain.
        report.domain = format!(
            "from rest at q0 = [{}] with a zero integral state only: the torque limit u_max is checked for this start (without the limit, the theorem's domain is: {})",
            task.q0
                .iter()
                .map(|v| crate::format::num(*v))
                .collect::<Vec<_>>()
                .join(", "),
            report.domain
        );
    }
    let friction = task.friction.filter(|f| f.has_viscous() || f.has_coulomb());
    // On the motion's box the PID counts viscous friction as damping, in place of
    // the disturbance analysis (`laws::arimoto::region`, "Viscous friction").
    let as_damping =
        report.law.certifies_on_motion_box() && crate::laws::arimoto::friction_is_damping(task);
    let disturbed = task.disturbance.is_some() && !as_damping;
    report.assumptions.push(match (disturbed, friction.is_some()) {
        (true, _) => "revolute joints; no disturbance beyond the one stated (Arimoto–Miyazaki (21) with the reported constants) and the plant's friction as stated; a sampled-data period (stability.sampled_data) counts exactly the stated viscous friction as damping: a plant with less or more is not covered by it",
        (false, true) => "revolute joints; the plant's friction as stated and no other disturbance: a certificate that counts on the viscous part (Kasac's on K_D + F_v) needs at least that much viscous friction in the plant, so a plant with less, or a request that overrides it with less, is not covered; a sampled-data period (stability.sampled_data) counts exactly the stated viscous friction: a plant with less or more is not covered by it",
        (false, false) => "revolute joints, no friction or other disturbance",
    });
    if let Some(note) = friction.and_then(crate::sim::friction::Friction::note) {
        let pid = if as_damping {
            "the PID with gravity compensation, on the motion's box, counts the viscous part as damping (A + F_v)"
        } else {
            "the PID with gravity compensation bounds the viscous part in (35) through k_f (a cross term that can cost the certificate; on the motion's box it is damping, A + F_v)"
        };
        report.notes.push(format!(
            "{note}; how each part enters is the law's: Kasac's conditions are on K_D + F_v; {pid}; the PD's energy only loses to it; Coulomb friction withholds the PIDs' certificates and sizes the PD's rest box"
        ));
    }
}

/// With a torque limit, the statics every law needs of it (issue #26): at rest at
/// the target the P and D terms vanish and the integral (Kasac's K_Iν, Arimoto's
/// ĝ − Cξ) supplies what holds the arm, so the commanded torque there is
/// g(q_d) + b, the plant's gravity plus the constant bias against its joints (the
/// simulator's `Plant::bias`; friction is zero at rest). No theorem here covers a
/// clipped torque, and a target that needs more than u_max is an equilibrium the
/// clipped loop cannot hold. On a model g(q_d) is computed at every end of the
/// payload range (gravity is affine in the payload); on bounds alone it is bounded
/// by `robot.bounds.gravity_max`, and without it the statics cannot be checked and
/// the certificate is withheld (`torque.gravity_unknown`); without q_d, likewise
/// (`torque.holding_unknown`). The motion between start and target is not covered
/// by this: it is an assumption, which a check on a model simulates.
fn push_holding_torque(report: &mut StabilityReport, task: &Task<'_>) {
    let Some(u_max) = task.u_max else { return };
    let Some(q_d) = task.q_d else {
        report.block(
            "torque.holding_unknown",
            "not certified: u_max is given but q_d is not, so the torque that holds the target (g(q_d) + b) cannot be checked against it; give q_d",
        );
        return;
    };
    let bias = |i: usize| {
        task.disturbance
            .and_then(|d| d.plant_bias.get(i))
            .copied()
            .unwrap_or(0.0)
    };
    // Per joint, the most any payload end needs, and at which end.
    let needed: Vec<f64> = match (task.model, task.bounds.gravity_torque_max()) {
        (Some(m), _) => {
            let ends = m.robot.gravity_at_payload_ends(q_d);
            (0..u_max.len())
                .map(|i| {
                    ends.iter()
                        .map(|g| (g.get(i).copied().unwrap_or(0.0) + bias(i)).abs())
                        .fold(0.0, f64::max)
                })
                .collect()
        }
        (None, Some(g_max)) => (0..u_max.len())
            .map(|i| g_max.get(i).copied().unwrap_or(0.0) + bias(i).abs())
            .collect(),
        (None, None) => {
            report.block(
                "torque.gravity_unknown",
                "not certified: u_max is given, but on bounds without a model the torque gravity asks of each joint is unknown, so holding the target (and, for the gravity-compensated laws, the start) cannot be checked against u_max; give robot.bounds.gravity_max (g_max,i ≥ sup_q |gᵢ(q)|, N m) or a model",
            );
            return;
        }
    };
    let used = crate::gains::limit_fraction(&needed, u_max);
    report.push_condition(Condition::greater(
        "torque.holding_at_target",
        "statics of every law here: at rest at q_d the law commands g(q_d) + b, the plant's gravity and bias (the theorems assume the commanded torque is delivered; reference notes, gaps)",
        "maxᵢ |gᵢ(q_d) + bᵢ| / u_max,i < 1, at every end of the payload range (on bounds without a model, (g_max,i + |bᵢ|)/u_max,i): lhs 1, rhs the fraction of u_max that holding the target needs",
        1.0,
        used,
    ));
    let over: Vec<String> = needed
        .iter()
        .zip(u_max)
        .enumerate()
        .filter(|(_, (t, u))| t.partial_cmp(u) != Some(std::cmp::Ordering::Less))
        .map(|(i, (t, u))| {
            let name = task
                .model
                .and_then(|m| m.robot.bare.joints.get(i))
                .map_or(format!("joint {}", i + 1), |j| {
                    format!("joint {} ({})", i + 1, j.name)
                });
            format!(
                "{name} needs {} N m, u_max {} N m",
                crate::format::num(*t),
                u
            )
        })
        .collect();
    if !over.is_empty() {
        report.notes.push(format!(
            "not certified: holding the target needs more torque than u_max allows ({}); the clipped loop cannot hold q_d whatever the gains",
            over.join("; ")
        ));
    }
}

/// `bounds`: the dynamic bounds of a model robot (the expensive step).
pub fn bounds(robot: &crate::robot::ModelRobot) -> Result<BoundsReport, String> {
    bounds_within(robot, &WorkLimit::none())
}

/// [`bounds`] within a request's work limit.
pub fn bounds_within(
    robot: &crate::robot::ModelRobot,
    limit: &WorkLimit,
) -> Result<BoundsReport, String> {
    let (b, detail, from_cache) = robot.bounds_cached(limit, 1.0)?;
    Ok(BoundsReport {
        detail: Some(crate::robot::BoundsDetail {
            from_cache,
            ..crate::robot::BoundsDetail::new(robot, &detail)
        }),
        ..BoundsReport::from(&b)
    })
}

/// The closed-loop problem for gains on a model robot.
#[allow(clippy::too_many_arguments)]
fn sim_problem(
    model: &ModelContext,
    gains: Gains,
    q_d: &[f64],
    task: &Task<'_>,
    settings: &crate::problem::SimulationSettings,
    report: &StabilityReport,
    performance_bound: Option<f64>,
    limit: &WorkLimit,
) -> crate::sim::SimProblem {
    use crate::problem::IntegratorChoice;
    let controller_model = model.robot.nominal();
    let plant_payload = settings.plant_payload.unwrap_or(model.robot.payload_mass);
    let closed_form = model
        .robot
        .planar
        .map(|p| p.with_tip_payload(plant_payload));
    let plant = match settings.plant_payload {
        Some(m) => model
            .robot
            .bare
            .with_payload(m)
            .unwrap_or_else(|_| controller_model.clone()),
        None => controller_model.clone(),
    };
    // The Lyapunov function's α: the geometric mean of the certified interval; a
    // certified law without a free α (PD: the energy) gets 0, which it ignores.
    let alpha = report.certified.then(|| {
        report
            .alpha_interval
            .map_or(0.0, |[lo, hi]| (lo * hi).sqrt())
    });
    let saturation = gains.saturation();
    // The arm was held at rest at q0 by the gravity compensation before the step:
    // the currents start there.
    let motors = task.motors.map(|m| {
        m.lag(crate::model::dynamics::gravity_torque(&controller_model, task.q0).as_slice())
    });
    let mut problem = crate::sim::SimProblem {
        plant,
        closed_form,
        controller_model,
        law: gains,
        saturation,
        q_d: q_d.to_vec(),
        q0: task.q0.to_vec(),
        tau: task.tau,
        u_max: task.u_max.map(<[f64]>::to_vec),
        viscous: settings.viscous.clone(),
        coulomb: settings.coulomb.clone(),
        bias: task
            .disturbance
            .map_or_else(Vec::new, |d| d.plant_bias.clone()),
        motors,
        controller_rate: settings.controller_rate,
        t_final: settings.t_final,
        method: crate::sim::Method::Dopri5 {
            rtol: crate::problem::sim_defaults::RTOL,
            atol: crate::problem::sim_defaults::ATOL,
        },
        samples: settings.samples,
        performance_bound,
        alpha,
        max_steps: settings.max_steps,
        time_limit: settings.time_limit,
        limit: limit.clone(),
    };
    problem.method = match settings.method {
        IntegratorChoice::Dopri5 { rtol, atol } => crate::sim::Method::Dopri5 { rtol, atol },
        IntegratorChoice::Rk4 { dt: Some(dt) } => crate::sim::Method::Rk4 { dt },
        IntegratorChoice::Rk4 { dt: None } => {
            // Half the stability limit of the estimated fastest pole, at most 1 ms.
            let pole = crate::sim::fastest_pole(&problem).max(1e-9);
            crate::sim::Method::Rk4 {
                dt: (0.5 * crate::sim::RK4_STABILITY / pole).min(1e-3),
            }
        }
    };
    problem
}

/// `simulate`: the closed loop of given gains on a model robot. An unstable fixed
/// RK4 step is refused (the caller reports it as invalid input at /integrator/dt).
pub fn simulate(
    p: &crate::problem::SimulateProblem,
) -> Result<crate::sim::SimulationReport, crate::sim::UnstableStep> {
    simulate_within(p, &WorkLimit::none())
}

/// [`simulate`] inside the request's work limit.
pub fn simulate_within(
    p: &crate::problem::SimulateProblem,
    limit: &WorkLimit,
) -> Result<crate::sim::SimulationReport, crate::sim::UnstableStep> {
    // The certificate of the simulated gains, on the model (its proved index bound
    // and α feed bound_holds and the Lyapunov function). It is this run's: a plant
    // payload inside the range is the only payload it has to cover (regression
    // `simulating_the_nominal_plant_of_a_payload_range_keeps_its_certificate`: the
    // nominal plant was judged as inexactly compensated, for the range's sake).
    let mut model = p.model.clone();
    let [lo, hi] = p.model.robot.payload_range;
    if let Some(m) = p.settings.plant_payload
        && (lo..=hi).contains(&m)
    {
        model.robot.payload_range = [m, m];
    }
    let with_model = CheckProblem {
        model: Some(model),
        controller_rate: p.settings.controller_rate,
        ..p.check.clone()
    };
    let disturbance = disturbance_of(&with_model, Some(&p.settings));
    let mut report = check_under(&with_model, disturbance.as_ref());
    // The bounds (λ_max{M}, k_m, ...) hold for the robot's payload range only: a
    // plant outside it is not what the certificate is about (a review found a 0.5 kg
    // plant judged on the bounds of the bare arm).
    if let Some(m) = p.settings.plant_payload
        && !(lo..=hi).contains(&m)
    {
        report.block(
            "model.plant_payload_outside_bounds",
            format!("not certified: the simulated plant carries {m} kg, outside the payload range [{lo}, {hi}] kg the bounds hold for; give robot.payload.range to include it"),
        );
    }
    let task = check_task(&with_model, disturbance.as_ref());
    let n = with_model.bounds.dof();
    let q_d = with_model.q_d.clone().unwrap_or_else(|| vec![0.0; n]);
    let problem = sim_problem(
        &p.model,
        Arc::clone(&with_model.gains),
        &q_d,
        &task,
        &p.settings,
        &report,
        report.proved_index_bound(),
        limit,
    );
    let mut r = crate::sim::simulate(&problem)?;
    if !report.certified {
        r.notes.push(format!(
            "the gains' certificate for this run is withheld ({}): the Lyapunov fields are not evaluated",
            report.reasons.join(", ")
        ));
    }
    if let Some(m) = &with_model.motors {
        let base_damping = with_model.gains.damping().first().copied().unwrap_or(0.0);
        match crate::laws::arimoto::motors::base_joint_condition(
            &problem.plant,
            base_damping,
            m,
            &r.trajectory.q,
            &r.trajectory.qdot,
        ) {
            Ok(c) => r.motor_base_joint = c,
            Err(why) => r.notes.push(format!(
                "motor_base_joint is null: Arimoto–Miyazaki's appendix (A.10) is for a decoupled base joint that turns about gravity; {why}"
            )),
        }
        if r.motor_base_joint.is_some() && with_model.gains.law().has_integral() {
            r.notes.push("motor_base_joint: the appendix's base joint is PD (49); with an integral gain on it, (A.10) is evidence only".into());
        }
    }
    if p.bounds_not_asked {
        r.notes.push(format!(
            "the model's sound bounds were not computed (seconds to a minute on a URDF): the certificate, its α and the Lyapunov fields rest on {} sampled postures and never certify; give robot.bounds_method \"sound\" to compute them, or the bounds an earlier `bounds` run recorded for this model (robot.bounds with its model_hash)",
            crate::problem::SIMULATE_DEFAULT_SAMPLES
        ));
    }
    r.plant_payload = Some(
        p.settings
            .plant_payload
            .unwrap_or(p.model.robot.payload_mass),
    );
    Ok(r)
}

// The certified laws' problems and the bounds problem, answered here
// (`laws::answer::Solve`; `execute::run` calls nothing else).
use crate::error::InvalidInput;
use crate::laws::answer::{Answer, Solve};

impl Solve for crate::problem::TuneRequest {
    fn solve(&self, limit: &WorkLimit) -> Result<Box<dyn Answer>, InvalidInput> {
        use crate::problem::TuneRequest;
        Ok(match self {
            TuneRequest::Kasac(p) => Box::new(tune_within(p, limit)),
            TuneRequest::GravityCompensated(p) => Box::new(tune_gravity_within(p, limit)),
        })
    }
}

impl Solve for CheckProblem {
    fn solve(&self, limit: &WorkLimit) -> Result<Box<dyn Answer>, InvalidInput> {
        Ok(Box::new(check_response_within(self, limit)))
    }
}

impl Solve for crate::problem::SimulateProblem {
    fn solve(&self, limit: &WorkLimit) -> Result<Box<dyn Answer>, InvalidInput> {
        match simulate_within(self, limit) {
            Ok(report) => Ok(Box::new(report)),
            Err(e) => Err(InvalidInput::field("/integrator/dt", e.to_string())),
        }
    }
}

impl Solve for crate::problem::BoundsProblem {
    fn solve(&self, limit: &WorkLimit) -> Result<Box<dyn Answer>, InvalidInput> {
        match bounds_within(&self.robot, limit) {
            Ok(report) => Ok(Box::new(report)),
            Err(e) => Err(InvalidInput::field("/robot", e)),
        }
    }
}
