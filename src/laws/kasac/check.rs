//! Kasac's certificate for a task: the conditions of (34) ([`super::certificate`]),
//! the torque condition when a limit is given, and what only this law reports: the
//! margin S_M (47), the proved index bound, the printed estimate Î (49) and the
//! nearest certified gains.

use serde::Serialize;

use super::{
    Formulas, PerformanceBound, ProvedTerms, SaturatedPidGains, StepWeights, effective_inertia, k1,
    proportional_torque_peak, proved_index_bound, torque_condition,
};
use crate::bounds::RobotBounds;
use crate::gains::{Saturation, max_entry, min_entry, spread};
use crate::laws::Task;
use crate::laws::report::StabilityReport;
use crate::nearest;
use crate::robot::ModelContext;

/// The fields of a report that only Kasac's law has (flattened into the report's
/// JSON; absent for the other laws).
#[derive(Debug, Clone, Default, PartialEq, Serialize, utoipa::ToSchema)]
#[schema(as = KasacReportFields)]
pub struct ReportFields {
    /// Kasac's S_M (47) = k₁λ_m{K_D} − λ_M{K_I}·m̄ (sufficient forms).
    pub stability_margin: Option<f64>,
    /// A proved upper bound of Kasac's index I (35) at these gains (on a model, every
    /// condition holding, q_d given); null otherwise, with the reason in `notes`.
    pub performance_bound: Option<f64>,
    /// Kasac's Î (49) as printed (sufficient m̄ and k₁): an estimate of I.
    pub performance_estimate: Option<f64>,
    pub nearest_certified: Option<NearestCertified>,
}

impl ReportFields {
    /// The `--format text` lines of these fields.
    pub(crate) fn write_text(&self, out: &mut String) {
        use crate::format::{num, row};
        use std::fmt::Write;
        if let Some(s) = self.stability_margin {
            let _ = writeln!(out, "stability margin S_M (Kasac (47)): {}", num(s));
        }
        if let Some(i) = self.performance_bound {
            let _ = writeln!(out, "performance bound (proved, I ≤): {}", num(i));
        }
        if let Some(i) = self.performance_estimate {
            let _ = writeln!(out, "performance estimate Î (Kasac (49)): {}", num(i));
        }
        if let Some(n) = &self.nearest_certified {
            let _ = writeln!(
                out,
                "\nnearest certified gains (relative distance {}, margin {} ≥ {} required, {} {}):",
                num(n.relative_distance),
                num(n.achieved_margin),
                num(n.required_margin),
                n.solver,
                n.solver_status
            );
            row(out, "K_D", &n.kd);
            row(out, "K_I", &n.ki);
        }
    }
}

pub use crate::nearest::NearestCertified;

/// The law's part of the certificate: (34) and, with a torque limit and a target,
/// the torque condition from start to target.
pub fn certificate_for_task(gains: &SaturatedPidGains, task: &Task<'_>) -> StabilityReport {
    let mut report = super::certificate(task.bounds, gains);
    push_torque_condition(&mut report, gains, task);
    report
}

/// With `u_max` and q_d: the proportional torque from start to target (u(0)
/// included) within the limit, as a condition, and what it does not cover.
pub fn push_torque_condition(
    report: &mut StabilityReport,
    gains: &SaturatedPidGains,
    task: &Task<'_>,
) {
    if let (Some(q_d), Some(u_max)) = (task.q_d, task.u_max) {
        let peak = proportional_torque_peak(gains, q_d, task.q0);
        report.push_condition(torque_condition(&peak, u_max));
        report.assumptions.push("Kasac's theorem bounds no torque: the proportional torque from start to target (u(0) included) is checked against u_max here; the damping and integral torques, and any overshoot past the target, only by a model's verification run");
    }
}

/// What `check` adds once the whole certificate stands: Î (49) where Kasac's own
/// conditions hold, the proved index bound only where the whole certificate does
/// (every condition, and no blocker such as sampled bounds), and the nearest
/// certified gains when (34) fails.
pub fn complete(gains: &SaturatedPidGains, report: &mut StabilityReport, task: &Task<'_>) {
    let mut fields = report.kasac.take().unwrap_or_default();
    match task.q_d {
        Some(q_d) => {
            let weights = StepWeights::new(q_d, task.q0, gains.saturation);
            let mu = (spread(&gains.kd), spread(&gains.ki));
            // Î needs (34) with S_M > 0 (Kasac's own conditions); the proved bound
            // needs the whole certificate.
            let kasac_holds = report
                .conditions
                .iter()
                .filter(|c| {
                    c.id.starts_with("kasac.") && c.id != "kasac.proportional_torque_within_limit"
                })
                .all(|c| c.holds);
            match mu {
                (Some(mu_d), Some(mu_i)) if kasac_holds && weights.ws > 0.0 => {
                    let bound = performance_bound(
                        task.bounds,
                        &gains.kp,
                        &gains.kp_bar,
                        gains.saturation,
                        (mu_d, mu_i),
                        weights,
                        task.tau,
                        Formulas::Sufficient,
                    );
                    fields.performance_estimate =
                        bound.value(min_entry(&gains.kd), max_entry(&gains.ki));
                    fields.performance_bound = if report.certified {
                        proved_bound(task, gains, q_d, &mut report.notes)
                    } else {
                        report.notes.push(format!(
                            "performance_bound is null: the index bound is proved only for certified gains, and {} stands in the way",
                            report.reasons.join(", ")
                        ));
                        None
                    };
                }
                _ if weights.ws == 0.0 => report.notes.push(
                    "performance_bound is null: q_d equals q0, so there is no step to bound"
                        .to_string(),
                ),
                _ => report.notes.push(
                    "performance_bound is null: Î (49) is defined only for certified gains with K_D, K_I > 0"
                        .to_string(),
                ),
            }
        }
        None => report
            .notes
            .push("performance_bound is null: give q_d to evaluate Kasac's Î (49)".to_string()),
    }

    let eq34_fails = report
        .conditions
        .iter()
        .any(|c| c.id == "kasac.eq34" && !c.holds);
    if eq34_fails {
        let k1 = k1(task.bounds, &gains.kp, Formulas::Sufficient);
        let m_bar = effective_inertia(task.bounds, gains.saturation, Formulas::Sufficient);
        match nearest::nearest_certified(&gains.kd, &gains.ki, k1, m_bar, task.required_margin) {
            Ok(n) => fields.nearest_certified = Some(n),
            Err(e) => report.notes.push(format!("nearest_certified is null: {e}")),
        }
    }
    report.kasac = Some(fields);
}

/// A proved upper bound of Kasac's index (35) on a model ([`proved_index_bound`]),
/// valid for every payload of the range (A is affine and B convex in the payload mass,
/// so their largest values over the range are at its ends). On given bounds g(q_d) and
/// U(q0) − U(q_d) are unknown: `None`, with the reason in `notes`.
pub fn proved_bound(
    task: &Task<'_>,
    gains: &SaturatedPidGains,
    q_d: &[f64],
    notes: &mut Vec<String>,
) -> Option<f64> {
    let Some(model) = task.model else {
        notes.push("performance_bound is null: on given bounds the index bound needs g(q_d) and U(q0) − U(q_d), which (41)–(42) only estimate (they assume g(0) = 0 and drop U); give a model robot for a proved bound. performance_estimate is the printed Î (49)".to_string());
        return None;
    };
    let Ok((rise, gravity)) = proved_terms(model, q_d, task.q0) else {
        notes.push("performance_bound is null: the payload model could not be built".into());
        return None;
    };
    let terms = ProvedTerms {
        potential_rise: rise,
        gravity_at_target: &gravity,
    };
    proved_index_bound(task.bounds, gains, q_d, task.q0, task.tau, terms)
}

/// U(q0) − U(q_d) and |g(q_d)| bounded over the payload range (its two ends: both
/// are affine in the payload mass): the proved index bound's terms, and the
/// sampled-data claim's R and ḡ (`sampled`). Err: the payload model's error.
pub(super) fn proved_terms(
    model: &ModelContext,
    q_d: &[f64],
    q0: &[f64],
) -> Result<(f64, Vec<f64>), String> {
    let [lo, hi] = model.robot.payload_range;
    let mut rise = f64::NEG_INFINITY;
    let mut gravity = vec![0.0f64; q_d.len()];
    for mass in [lo, hi] {
        let m = model
            .robot
            .bare
            .with_payload(mass)
            .map_err(|e| e.to_string())?;
        rise = rise.max(crate::model::dynamics::potential_rise_bound(&m, q_d, q0));
        let g = crate::model::dynamics::gravity_magnitude_bound(&m, q_d);
        for (acc, gi) in gravity.iter_mut().zip(&g) {
            *acc = acc.max(*gi);
        }
    }
    Ok((rise, gravity))
}

/// Î's problem data for saturated-PID gains with given spreads μ_D, μ_I.
#[allow(clippy::too_many_arguments)]
pub fn performance_bound(
    bounds: &RobotBounds,
    kp: &[f64],
    kp_bar: &[f64],
    saturation: Saturation,
    mu: (f64, f64),
    weights: StepWeights,
    tau: f64,
    formulas: Formulas,
) -> PerformanceBound {
    PerformanceBound {
        k1: k1(bounds, kp, formulas),
        m_bar: effective_inertia(bounds, saturation, formulas),
        kp_sum: max_entry(kp) + max_entry(kp_bar),
        k_g: bounds.gravity_lipschitz(),
        mu_d: mu.0,
        mu_i: mu.1,
        weights,
        tau,
    }
}
