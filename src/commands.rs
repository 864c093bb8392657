//! `tune` and `check` over validated problems. Pure: no I/O, no printing, and no
//! panics on a problem that passed [`crate::contract`]'s validation.

use crate::arimoto;
use crate::contract::{
    BoundsReport, CheckGains, CheckProblem, CrossCheckReport, GainsReport, OptimizerReport,
    TorqueReport, TuneProblem, TuneResponse,
};
use crate::gains::{SaturatedPidGains, max_entry, min_entry, spread};
use crate::kasac::{self, FixedPointStatus, Formulas, PerformanceBound, StepWeights};
use crate::nearest;
use crate::optim::{self, CrossCheckSettings};
use crate::report::{Condition, Law, StabilityReport};
use crate::work::WorkLimit;

/// A proved upper bound of Kasac's index (35) on a model ([`kasac::proved_index_bound`]),
/// valid for every payload of the range (A is affine and B convex in the payload mass,
/// so their largest values over the range are at its ends). On given bounds g(q_d) and
/// U(q0) − U(q_d) are unknown: `None`, with the reason in `notes`.
#[allow(clippy::too_many_arguments)]
fn proved_bound(
    model: Option<&crate::contract::ModelContext>,
    bounds: &crate::bounds::RobotBounds,
    gains: &SaturatedPidGains,
    q_d: &[f64],
    q0: &[f64],
    tau: f64,
    notes: &mut Vec<String>,
) -> Option<f64> {
    let Some(model) = model else {
        notes.push("performance_bound is null: on given bounds the index bound needs g(q_d) and U(q0) − U(q_d), which (41)–(42) only estimate (they assume g(0) = 0 and drop U); give a model robot for a proved bound. performance_estimate is the printed Î (49)".to_string());
        return None;
    };
    let [lo, hi] = model.robot.payload_range;
    let mut rise = f64::NEG_INFINITY;
    let mut gravity = vec![0.0f64; q_d.len()];
    for mass in [lo, hi] {
        let Ok(m) = model.robot.bare.with_payload(mass) else {
            notes.push("performance_bound is null: the payload model could not be built".into());
            return None;
        };
        rise = rise.max(crate::model::dynamics::potential_rise_bound(&m, q_d, q0));
        let g = crate::model::dynamics::gravity_magnitude_bound(&m, q_d);
        for (acc, gi) in gravity.iter_mut().zip(&g) {
            *acc = acc.max(*gi);
        }
    }
    let terms = kasac::ProvedTerms {
        potential_rise: rise,
        gravity_at_target: &gravity,
    };
    kasac::proved_index_bound(bounds, gains, q_d, q0, tau, terms)
}

/// Relative disagreement between the fixed point and argmin above which a note is added.
const CROSS_CHECK_WARN: f64 = 1e-4;

/// Î's problem data for saturated-PID gains with given spreads μ_D, μ_I.
#[allow(clippy::too_many_arguments)]
fn performance_bound(
    problem_bounds: &crate::bounds::RobotBounds,
    kp: &[f64],
    kp_bar: &[f64],
    saturation: crate::gains::Saturation,
    mu: (f64, f64),
    weights: StepWeights,
    tau: f64,
    formulas: Formulas,
) -> PerformanceBound {
    PerformanceBound {
        k1: kasac::k1(problem_bounds, kp, formulas),
        m_bar: kasac::effective_inertia(problem_bounds, saturation, formulas),
        kp_sum: max_entry(kp) + max_entry(kp_bar),
        k_g: problem_bounds.gravity_lipschitz(),
        mu_d: mu.0,
        mu_i: mu.1,
        weights,
        tau,
    }
}

fn relative_difference(a: f64, b: f64) -> f64 {
    let scale = a.abs().max(b.abs());
    if scale == 0.0 {
        0.0
    } else {
        (a - b).abs() / scale
    }
}

/// Per-joint gains from the extreme eigenvalue and the ratios: K_D,i = k_Dm·ρᵢ/minρ,
/// K_I,i = k_IM·ρᵢ/maxρ.
fn spread_gains(
    kd_min: f64,
    ki_max: f64,
    kd_ratio: &[f64],
    ki_ratio: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let dmin = min_entry(kd_ratio);
    let imax = max_entry(ki_ratio);
    (
        kd_ratio.iter().map(|r| kd_min * r / dmin).collect(),
        ki_ratio.iter().map(|r| ki_max * r / imax).collect(),
    )
}

/// Tunes K_D and K_I of Kasac's saturated PID by minimising Î (49) with the fixed point
/// (54)–(55), cross-checks with argmin, and certifies the result with (34).
pub fn tune(p: &TuneProblem) -> TuneResponse {
    tune_within(p, &WorkLimit::none())
}

/// [`tune`] with its verification run inside the request's work limit.
pub fn tune_within(p: &TuneProblem, limit: &WorkLimit) -> TuneResponse {
    let mu_d = spread(&p.kd_ratio).unwrap_or(1.0);
    let mu_i = spread(&p.ki_ratio).unwrap_or(1.0);
    let weights = StepWeights::new(&p.q_d, &p.q0, p.saturation);
    let bound = performance_bound(
        &p.bounds,
        &p.kp,
        &p.kp_bar,
        p.saturation,
        (mu_d, mu_i),
        weights,
        p.tau,
        p.formulas,
    );
    let outcome = bound.minimise(p.fixed_point);
    let mut notes = Vec::new();

    let feasible = outcome.status != FixedPointStatus::Infeasible;
    let (kd, ki) = if feasible {
        let (kd, ki) = spread_gains(outcome.kd_min, outcome.ki_max, &p.kd_ratio, &p.ki_ratio);
        (Some(kd), Some(ki))
    } else {
        (None, None)
    };

    let gains = SaturatedPidGains {
        kp: p.kp.clone(),
        kp_bar: p.kp_bar.clone(),
        sigma_p: p.sigma_p,
        saturation: p.saturation,
        kd: kd.clone().unwrap_or_default(),
        ki: ki.clone().unwrap_or_default(),
    };
    let stability = match (&kd, &ki) {
        (Some(_), Some(_)) => kasac::certificate(&p.bounds, &gains),
        _ => {
            let mut report = StabilityReport::from_conditions(
                Law::SaturatedPid,
                p.bounds.method(),
                kasac::DOMAIN,
                vec![kasac::k1_condition(&p.bounds, &p.kp)],
            );
            report.notes.push(format!(
                "infeasible: λ_m{{K_P}} = {} ≤ k_g = {} (the printed k₁ = λ_m{{K_P}} − k_g ≤ 0), so no K_D, K_I minimise Î; raise K_P{}",
                min_entry(&p.kp),
                p.bounds.gravity_lipschitz(),
                match p.u_max {
                    Some(_) => " (a larger u_max allows a larger K_P by (57))",
                    None => "",
                }
            ));
            report
        }
    };

    let mut stability = stability;
    finish_certificate(
        &mut stability,
        &p.bounds,
        p.model.as_ref(),
        Some(&gains).filter(|_| feasible),
        Some(&p.q_d),
        &p.q0,
        p.u_max.as_deref(),
    );

    match outcome.status {
        FixedPointStatus::DidNotConverge => notes.push(format!(
            "did not converge: the fixed point (54)–(55) stopped after {} iterations with residual {:e}; the gains are certified if the stability report says so, but may not minimise Î",
            outcome.iterations, outcome.residual
        )),
        FixedPointStatus::InfimumAtZeroIntegralGain => notes.push(
            "k_g = 0: Î decreases as K_I → 0, so no integral gain is optimal; Kasac's certificate needs K_I > 0. Without gravity a PD law suffices (pd_gravity_compensation)"
                .to_string(),
        ),
        _ => {}
    }

    let estimate = if feasible {
        bound.value(outcome.kd_min, outcome.ki_max)
    } else {
        None
    };
    let performance = if stability.conditions_hold {
        proved_bound(
            p.model.as_ref(),
            &p.bounds,
            &gains,
            &p.q_d,
            &p.q0,
            p.tau,
            &mut notes,
        )
    } else {
        None
    };
    let relative_gradient = if feasible {
        bound.relative_gradient(outcome.kd_min, outcome.ki_max)
    } else {
        None
    };

    let cross_check = if p.cross_check && feasible && outcome.ki_max > 0.0 {
        let start = optim::default_start(&bound);
        match optim::minimise(&bound, start, CrossCheckSettings::default()) {
            Some(result) => {
                let (kd_x, ki_x) =
                    spread_gains(result.kd_min, result.ki_max, &p.kd_ratio, &p.ki_ratio);
                let diff = relative_difference(result.kd_min, outcome.kd_min)
                    .max(relative_difference(result.ki_max, outcome.ki_max));
                if diff > CROSS_CHECK_WARN {
                    notes.push(format!(
                        "the argmin cross-check disagrees with the fixed point by {diff:.2e} (relative): treat the optimum with care"
                    ));
                }
                Some(CrossCheckReport::new(&result, start, kd_x, ki_x, diff))
            }
            None => {
                notes.push(
                    "the argmin cross-check could not start (Î undefined at its start)".to_string(),
                );
                None
            }
        }
    } else {
        None
    };

    // With u_max, the torque limit is a condition of the certificate
    // (`kasac.proportional_torque_within_limit`, from `finish_certificate`).
    let torque = torque_report(&gains, &p.q_d, &p.q0, p.u_max.as_deref());

    // On a model, verify the tuned gains by simulating the closed loop (5 s, dopri5).
    let mut reasons = stability.reasons.clone();
    let verification = match (&p.model, &kd, &ki) {
        (Some(model), Some(kd), Some(ki)) => {
            let law = crate::sim::Law::SaturatedPid {
                kp: p.kp.clone(),
                kp_bar: p.kp_bar.clone(),
                sigma_p: p.sigma_p,
                kd: kd.clone(),
                ki: ki.clone(),
            };
            let settings = crate::contract::SimulationSettings::verification(p.kp.len());
            let mut report_for_sim = stability.clone();
            report_for_sim.performance_bound = performance;
            let problem = sim_problem(
                model,
                law,
                p.saturation,
                &p.q_d,
                &p.q0,
                p.tau,
                p.u_max.as_deref(),
                &settings,
                &report_for_sim,
                limit,
            );
            match crate::sim::simulate(&problem) {
                Ok(r) => {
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
                            "did not settle within 2 % in 5 s".to_string()
                        };
                        notes.push(format!(
                            "not certified: the verification simulation {why} (status {:?}, torque limit exceeded: {})",
                            r.status, r.metrics.torque_limit_exceeded
                        ));
                    }
                    Some(r)
                }
                Err(e) => {
                    reasons.push("verification.not_run".into());
                    notes.push(format!("verification not run: {e}"));
                    None
                }
            }
        }
        _ => None,
    };
    TuneResponse {
        certified: reasons.is_empty(),
        reasons,
        gains: GainsReport {
            kp: p.kp.clone(),
            kp_bar: p.kp_bar.clone(),
            sigma_p: p.sigma_p,
            s_max: p.saturation.level(),
            kd,
            ki,
            mu_d,
            mu_i,
            kp_source: p.kp_source,
        },
        performance_bound: performance,
        performance_estimate: estimate,
        stability,
        bounds: BoundsReport::with_detail(&p.bounds, p.model.as_ref()),
        optimizer: OptimizerReport {
            method: "fixed point of Kasac (54)–(55)",
            status: outcome.status,
            converged: outcome.status == FixedPointStatus::Converged,
            iterations: outcome.iterations,
            tolerance: p.fixed_point.tolerance,
            max_iterations: p.fixed_point.max_iterations,
            residual: outcome.residual,
            relative_gradient,
            cross_check,
            formulas: p.formulas,
        },
        torque,
        verification,
        notes,
    }
}

fn torque_report(
    gains: &SaturatedPidGains,
    q_d: &[f64],
    q0: &[f64],
    u_max: Option<&[f64]>,
) -> TorqueReport {
    let initial_torque = kasac::initial_torque(gains, q_d, q0);
    let within_limit = u_max.map(|u| {
        initial_torque
            .iter()
            .zip(u)
            .all(|(t, u)| *t <= u * (1.0 + 1e-12))
    });
    TorqueReport {
        u_max: u_max.map(<[f64]>::to_vec),
        initial_torque,
        within_limit,
    }
}

/// Evaluates the certificate of the request's law on its gains; for a saturated PID
/// that fails (34), also the nearest certified K_D, K_I.
pub fn check(p: &CheckProblem) -> StabilityReport {
    let (mut report, kasac_gains) = match &p.gains {
        CheckGains::SaturatedPid(gains) => (check_saturated(p, gains), Some(gains)),
        CheckGains::PidGravityCompensation { k_m, gains } => (
            arimoto::pid_certificate(&p.bounds, *k_m, gains, p.q_d.as_deref(), &p.q0),
            None,
        ),
        CheckGains::PdGravityCompensation(gains) => {
            (arimoto::pd_certificate(&p.bounds, gains), None)
        }
    };
    finish_certificate(
        &mut report,
        &p.bounds,
        p.model.as_ref(),
        kasac_gains,
        p.q_d.as_deref(),
        &p.q0,
        p.u_max.as_deref(),
    );
    report
}

/// [`check`] as the `check` response: the verdict, the bounds used, the certificate.
pub fn check_response(p: &CheckProblem) -> crate::contract::CheckResponse {
    let stability = check(p);
    crate::contract::CheckResponse {
        certified: stability.certified,
        reasons: stability.reasons.clone(),
        bounds: BoundsReport::with_detail(&p.bounds, p.model.as_ref()),
        stability,
    }
}

/// What every certificate needs beyond its law's conditions (issue #10):
/// - Kasac with `u_max`: the proportional torque from start to target (u(0)
///   included) within the limit, a condition;
/// - on a model: M ≻ 0 proved on the domain (a condition on the sound lower bound of
///   λ_min{M}), bounds over a full turn (`joint_limits` bounds never certify), and
///   revolute joints only (both theorems assume them);
/// - on given bounds: λ_min{M} > 0 when given, else an assumption;
/// - the assumptions the theorems make and gaintune does not check.
#[allow(clippy::too_many_arguments)]
fn finish_certificate(
    report: &mut StabilityReport,
    bounds: &crate::bounds::RobotBounds,
    model: Option<&crate::contract::ModelContext>,
    kasac_gains: Option<&SaturatedPidGains>,
    q_d: Option<&[f64]>,
    q0: &[f64],
    u_max: Option<&[f64]>,
) {
    report.assumptions.push(
        "the commanded torque is delivered at every instant (no actuator saturation or dynamics)",
    );
    if let (Some(gains), Some(q_d), Some(u_max)) = (kasac_gains, q_d, u_max) {
        let peak = kasac::proportional_torque_peak(gains, q_d, q0);
        report.push_condition(kasac::torque_condition(&peak, u_max));
        report.assumptions.push("Kasac's theorem bounds no torque: the proportional torque from start to target (u(0) included) is checked against u_max here; the damping and integral torques, and any overshoot past the target, only by a model's verification run");
    }
    match model {
        Some(m) => {
            report.push_condition(Condition::greater(
                "model.mass_matrix_positive_definite",
                "Kasac et al. Property 1 / Arimoto–Miyazaki (29): M(q) ≻ 0 on the domain",
                "a proved lower bound of λ_min{M} over the domain > 0",
                m.detail.lambda_min.value,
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
        None => match bounds.mass_matrix_min_eigenvalue() {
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
    report
        .assumptions
        .push("revolute joints, no friction or other disturbance");
}

fn eq34_fails(report: &StabilityReport) -> bool {
    report
        .conditions
        .iter()
        .any(|c: &Condition| c.id == "kasac.eq34" && !c.holds)
}

fn check_saturated(p: &CheckProblem, gains: &SaturatedPidGains) -> StabilityReport {
    let mut report = kasac::certificate(&p.bounds, gains);
    let k1 = kasac::k1(&p.bounds, &gains.kp, Formulas::Sufficient);
    let m_bar = kasac::effective_inertia(&p.bounds, gains.saturation, Formulas::Sufficient);

    match &p.q_d {
        Some(q_d) => {
            let weights = StepWeights::new(q_d, &p.q0, gains.saturation);
            let mu = (spread(&gains.kd), spread(&gains.ki));
            match mu {
                (Some(mu_d), Some(mu_i)) if report.conditions_hold && weights.ws > 0.0 => {
                    let bound = performance_bound(&p.bounds, &gains.kp, &gains.kp_bar, gains.saturation, (mu_d, mu_i), weights, p.tau, Formulas::Sufficient);
                    report.performance_estimate = bound.value(min_entry(&gains.kd), max_entry(&gains.ki));
                    let mut notes = Vec::new();
                    report.performance_bound = proved_bound(p.model.as_ref(), &p.bounds, gains, q_d, &p.q0, p.tau, &mut notes);
                    report.notes.extend(notes);
                }
                _ if weights.ws == 0.0 => report.notes.push("performance_bound is null: q_d equals q0, so there is no step to bound".to_string()),
                _ => report.notes.push("performance_bound is null: Î (49) is defined only for certified gains with K_D, K_I > 0".to_string()),
            }
        }
        None => report
            .notes
            .push("performance_bound is null: give q_d to evaluate Kasac's Î (49)".to_string()),
    }

    if eq34_fails(&report) {
        match nearest::nearest_certified(&gains.kd, &gains.ki, k1, m_bar, p.required_margin) {
            Ok(n) => report.nearest_certified = Some(n),
            Err(e) => report.notes.push(format!("nearest_certified is null: {e}")),
        }
    }
    report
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
    let (b, detail) = robot.bounds_within(limit, 1.0)?;
    Ok(BoundsReport {
        detail: Some(crate::robot::BoundsDetail::new(robot, &detail)),
        ..BoundsReport::from(&b)
    })
}

/// The closed-loop problem for gains on a model robot.
#[allow(clippy::too_many_arguments)]
fn sim_problem(
    model: &crate::contract::ModelContext,
    law: crate::sim::Law,
    saturation: crate::gains::Saturation,
    q_d: &[f64],
    q0: &[f64],
    tau: f64,
    u_max: Option<&[f64]>,
    settings: &crate::contract::SimulationSettings,
    report: &StabilityReport,
    limit: &WorkLimit,
) -> crate::sim::SimProblem {
    use crate::contract::IntegratorChoice;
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
    let alpha = report
        .certified
        .then_some(report.alpha_interval)
        .flatten()
        .map(|[lo, hi]| (lo * hi).sqrt());
    let mut problem = crate::sim::SimProblem {
        plant,
        closed_form,
        controller_model,
        law,
        saturation,
        q_d: q_d.to_vec(),
        q0: q0.to_vec(),
        tau,
        u_max: u_max.map(<[f64]>::to_vec),
        viscous: settings.viscous.clone(),
        coulomb: settings.coulomb.clone(),
        controller_rate: settings.controller_rate,
        t_final: settings.t_final,
        method: crate::sim::Method::Dopri5 {
            rtol: 1e-8,
            atol: 1e-10,
        },
        samples: settings.samples,
        performance_bound: report.performance_bound,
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
    p: &crate::contract::SimulateProblem,
) -> Result<crate::sim::SimulationReport, crate::sim::UnstableStep> {
    simulate_within(p, &WorkLimit::none())
}

/// [`simulate`] inside the request's work limit.
pub fn simulate_within(
    p: &crate::contract::SimulateProblem,
    limit: &WorkLimit,
) -> Result<crate::sim::SimulationReport, crate::sim::UnstableStep> {
    // The certificate of the simulated gains, on the model (its proved index bound
    // and α feed bound_holds and the Lyapunov function).
    let with_model = crate::contract::CheckProblem {
        model: Some(p.model.clone()),
        ..p.check.clone()
    };
    let c = &with_model;
    let report = check(c);
    let n = c.bounds.dof();
    let (law, saturation) = match &c.gains {
        CheckGains::SaturatedPid(g) => (
            crate::sim::Law::SaturatedPid {
                kp: g.kp.clone(),
                kp_bar: g.kp_bar.clone(),
                sigma_p: g.sigma_p,
                kd: g.kd.clone(),
                ki: g.ki.clone(),
            },
            g.saturation,
        ),
        CheckGains::PidGravityCompensation { gains, .. }
        | CheckGains::PdGravityCompensation(gains) => (
            crate::sim::Law::GravityCompensated {
                kp: gains.kp.clone(),
                kd: gains.kd.clone(),
                ki: gains.ki.clone(),
            },
            crate::gains::Saturation::default(),
        ),
    };
    let model = &p.model;
    let q_d = c.q_d.clone().unwrap_or_else(|| vec![0.0; n]);
    let problem = sim_problem(
        model,
        law,
        saturation,
        &q_d,
        &c.q0,
        c.tau,
        c.u_max.as_deref(),
        &p.settings,
        &report,
        limit,
    );
    crate::sim::simulate(&problem)
}
