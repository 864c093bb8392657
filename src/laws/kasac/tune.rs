//! Tuning Kasac's saturated PID: K_D and K_I minimise Î (49) by the fixed point
//! (54)–(55), cross-checked with argmin ([`crate::optim`]); K_P is given or comes
//! from the torque limit (57). `commands::tune` runs these steps around the
//! law-neutral ones (the certificate's model conditions, the verification run).

use super::answer::{
    CrossCheckReport, GainsReport, OptimizerReport, TorqueFeasibility, TorqueReport, TuneResponse,
};
use super::check::{performance_bound, proved_bound};
use super::problem::{DEFAULT_REQUIRED_MARGIN, KpSource, TuneProblem};
use super::{
    FixedPointOutcome, FixedPointStatus, PerformanceBound, SaturatedPidGains, StepWeights,
    initial_torque,
};
use crate::gains::{max_entry, min_entry, spread};
use crate::laws::report::BoundsReport;
use crate::laws::report::StabilityReport;
use crate::laws::{LawName, Task};
use crate::optim::{self, CrossCheckSettings};

/// Relative disagreement between the fixed point and argmin above which a note is added.
const CROSS_CHECK_WARN: f64 = 1e-4;

/// The task of a `tune` problem, as the certificate sees it.
pub fn task(p: &TuneProblem) -> Task<'_> {
    Task {
        bounds: &p.bounds,
        model: p.model.as_ref(),
        q_d: Some(&p.q_d),
        q0: &p.q0,
        tau: p.tau,
        u_max: p.u_max.as_deref(),
        required_margin: DEFAULT_REQUIRED_MARGIN,
        disturbance: None,
        motors: None,
        friction: Some(&p.friction),
        controller_period: p.controller_rate.map(|r| 1.0 / r),
    }
}

/// The minimisation and the law's certificate of its result.
#[derive(Debug, Clone)]
pub struct Tuned {
    /// The gains, when the problem is feasible (k₁ > 0).
    pub gains: Option<SaturatedPidGains>,
    /// The law's certificate (the law-neutral conditions still to add).
    pub stability: StabilityReport,
    bound: PerformanceBound,
    outcome: FixedPointOutcome,
    mu: (f64, f64),
    cross_check: Option<CrossCheckReport>,
    pub notes: Vec<String>,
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

fn relative_difference(a: f64, b: f64) -> f64 {
    let scale = a.abs().max(b.abs());
    if scale == 0.0 {
        0.0
    } else {
        (a - b).abs() / scale
    }
}

/// Minimises Î (49), cross-checks the optimum, and evaluates the law's certificate
/// (34) with the torque condition at the result.
pub fn minimise(p: &TuneProblem) -> Tuned {
    let mu = (
        spread(&p.kd_ratio).unwrap_or(1.0),
        spread(&p.ki_ratio).unwrap_or(1.0),
    );
    let weights = StepWeights::new(&p.q_d, &p.q0, p.saturation);
    let bound = performance_bound(
        &p.bounds,
        &p.kp,
        &p.kp_bar,
        p.saturation,
        mu,
        weights,
        p.tau,
        p.formulas,
    );
    let outcome = bound.minimise(p.fixed_point);
    let mut notes = Vec::new();
    let feasible = outcome.status != FixedPointStatus::Infeasible;
    let gains = feasible.then(|| {
        let (kd, ki) = spread_gains(outcome.kd_min, outcome.ki_max, &p.kd_ratio, &p.ki_ratio);
        SaturatedPidGains {
            kp: p.kp.clone(),
            kp_bar: p.kp_bar.clone(),
            sigma_p: p.sigma_p,
            saturation: p.saturation,
            kd,
            ki,
        }
    });
    let task = task(p);
    // The minimisation is over the loop's gains: with the plant's viscous friction
    // F_v the loop is this law with K_D + F_v (gains.rs), so the controller's K_D is
    // the optimum's less F_v, at least 0 (the loop then has more damping than the
    // optimum on that joint: (26), (31), (34) only improve with it; the index bound
    // is then the loop's, not the optimum's). Review of issue #27: the tuner
    // certified and bounded the controller's K_D alone.
    let gains = gains.map(|g| {
        let viscous = &p.friction.viscous;
        if !p.friction.has_viscous() {
            return g;
        }
        let kd: Vec<f64> = g
            .kd
            .iter()
            .enumerate()
            .map(|(i, k)| (k - viscous.get(i).copied().unwrap_or(0.0)).max(0.0))
            .collect();
        let floored: Vec<usize> = (0..kd.len())
            .filter(|&i| g.kd[i] < viscous.get(i).copied().unwrap_or(0.0))
            .collect();
        notes.push(format!(
            "the plant's viscous friction F_v = {:?} N m s/rad adds to K_D: the optimum is the loop's K_D + F_v = {:?}, so the controller's K_D is that less F_v{}",
            viscous,
            g.kd,
            if floored.is_empty() {
                String::new()
            } else {
                format!(
                    "; on joints {floored:?} F_v alone exceeds the optimum's K_D, so K_D = 0 there and the loop is damped more than the optimum (Î is the optimum's, performance_bound the loop's)"
                )
            }
        ));
        SaturatedPidGains { kd, ..g }
    });
    let stability = match &gains {
        // The controller's certificate: on the loop's gains, with Coulomb friction
        // blocking it and the torque condition (`Controller::certificate`).
        Some(g) => crate::laws::Controller::certificate(g, &task),
        None => {
            let mut report = StabilityReport::from_conditions(
                LawName::SaturatedPid,
                p.bounds.method(),
                super::DOMAIN,
                vec![super::k1_condition(&p.bounds, &p.kp)],
            );
            // Kasac's keys are in every saturated_pid report, null when unknown.
            report.kasac = Some(super::ReportFields::default());
            let factor = p.formulas.factor(p.bounds.dof());
            report.notes.push(format!(
                "infeasible: λ_m{{K_P}} = {} ≤ {}k_g = {} (k₁ of the {} forms ≤ 0), so no K_D, K_I minimise Î{}",
                min_entry(&p.kp),
                if factor == 1.0 { "" } else { "√n·" },
                factor * p.bounds.gravity_lipschitz(),
                match p.formulas {
                    super::Formulas::Sufficient => "sufficient",
                    super::Formulas::AsPrinted => "printed",
                },
                match p.u_max {
                    Some(_) => "; torque.feasibility says which K_P, steps and limits would do",
                    None => "; raise K_P above it",
                }
            ));
            report
        }
    };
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
    let cross_check = if p.cross_check && feasible && outcome.ki_max > 0.0 {
        let start = cross_check_start(&bound);
        let value = |kd: f64, ki: f64| bound.value(kd, ki);
        match optim::minimise(&value, start, CrossCheckSettings::default()) {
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
    Tuned {
        gains,
        stability,
        bound,
        outcome,
        mu,
        cross_check,
        notes,
    }
}

impl Tuned {
    /// Î (49) at the extreme gains k_Dm = `kd_min`, k_IM = `ki_max` (the bound the
    /// minimisation used).
    pub fn estimate_at(&self, kd_min: f64, ki_max: f64) -> Option<f64> {
        self.bound.value(kd_min, ki_max)
    }

    /// The proved index bound at the gains, once the whole certificate stands (it is a
    /// bound only where every condition holds).
    pub fn proved_performance(&mut self, p: &TuneProblem) -> Option<f64> {
        let gains = self.gains.as_ref()?;
        // A bound only where the theorem applies: every condition holds and nothing
        // else (sampled bounds, joint-limit domain, a prismatic joint) blocks it.
        if !self.stability.certified {
            return None;
        }
        // The loop's gains (K_D + F_v): the bound is of the run the plant makes.
        let task = task(p);
        proved_bound(&task, &gains.with_friction(&task), &p.q_d, &mut self.notes)
    }

    /// The `tune` response: the verdict given by `reasons`, the law's reports, and
    /// the verification run when there was one.
    pub fn response(
        mut self,
        p: &TuneProblem,
        performance: Option<f64>,
        reasons: Vec<String>,
        verification: Option<crate::sim::SimulationReport>,
        payload_verifications: Vec<crate::sim::SimulationReport>,
    ) -> TuneResponse {
        let feasible = self.gains.is_some();
        let (kd_min, ki_max) = (self.outcome.kd_min, self.outcome.ki_max);
        let estimate = feasible.then(|| self.bound.value(kd_min, ki_max)).flatten();
        let relative_gradient = feasible
            .then(|| self.bound.relative_gradient(kd_min, ki_max))
            .flatten();
        // |u(0)| needs only the proportional part, which an infeasible problem has too.
        let proportional = self.gains.clone().unwrap_or_else(|| SaturatedPidGains {
            kp: p.kp.clone(),
            kp_bar: p.kp_bar.clone(),
            sigma_p: p.sigma_p,
            saturation: p.saturation,
            kd: Vec::new(),
            ki: Vec::new(),
        });
        let mut torque = torque_report(&proportional, &p.q_d, &p.q0, p.u_max.as_deref());
        let k1_fails = self
            .stability
            .conditions
            .iter()
            .any(|c| c.id == "kasac.k1_positive" && !c.holds);
        if k1_fails
            && p.bounds.gravity_lipschitz() > 0.0
            && let Some(u_max) = p.u_max.as_deref()
        {
            let f = torque_feasibility(
                &p.bounds,
                &p.kp_bar,
                p.sigma_p,
                &p.q_d,
                &p.q0,
                u_max,
                p.kp_source,
            );
            self.notes.push(feasibility_note(&f));
            torque.feasibility = Some(f);
        }
        let (kd, ki) = match self.gains {
            Some(g) => (Some(g.kd), Some(g.ki)),
            None => (None, None),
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
                mu_d: self.mu.0,
                mu_i: self.mu.1,
                kp_source: p.kp_source,
            },
            performance_bound: performance,
            performance_estimate: estimate,
            stability: self.stability,
            bounds: BoundsReport::with_detail(&p.bounds, p.model.as_ref()),
            optimizer: OptimizerReport {
                method: "fixed point of Kasac (54)–(55)",
                status: self.outcome.status,
                converged: self.outcome.status == FixedPointStatus::Converged,
                iterations: self.outcome.iterations,
                tolerance: p.fixed_point.tolerance,
                max_iterations: p.fixed_point.max_iterations,
                residual: self.outcome.residual,
                relative_gradient,
                cross_check: self.cross_check,
                formulas: p.formulas,
            },
            torque,
            verification,
            payload_verifications,
            notes: self.notes,
        }
    }
}

/// |u(0)| per joint against the limit.
fn torque_report(
    gains: &SaturatedPidGains,
    q_d: &[f64],
    q0: &[f64],
    u_max: Option<&[f64]>,
) -> TorqueReport {
    let initial_torque = initial_torque(gains, q_d, q0);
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
        feasibility: None,
    }
}

fn round4(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| (x * 1e4).round() / 1e4).collect()
}

/// What the torque limits allow Kasac's law ([`TorqueFeasibility`](TorqueFeasibility)), with T = √n·k_g
/// the value λ_m{K_P} must exceed (Property 5, sufficient form) and p = shaped_peak:
/// - per joint with K_P set per joint: the proportional torque T·d + K̄_P,i·p(d) is
///   continuous and increasing in the step d (p is nondecreasing, K̄_P ≥ 0), so the
///   steps some K_P,i > T allows are d < dᵢ* with T·dᵢ* + K̄_P,i·p(dᵢ*) = u_max,i,
///   found by bisection (to 1e-9 rad, from below); at the requested step the limit
///   must exceed T·|Δᵢ| + K̄_P,i·p(|Δᵢ|);
/// - with (57), K_P,i = min(u_max,i/maxⱼ|Δⱼ|, (u_max,i − K̄_P,i·p(|Δᵢ|))/|Δᵢ|), so
///   every joint needs u_max,i > T·maxⱼ|Δⱼ| as well: the least limit is the larger of
///   the two, and the same step d on every joint is allowed when d < minᵢ dᵢ*;
/// - `suggested_kp` (per joint, only when every requested step is below its dᵢ*):
///   the midpoint of (T, c) with c = (u_max,i − K̄_P,i·p(|Δᵢ|))/|Δᵢ| the
///   torque-limited ceiling, which meets both; c is capped at 4T (∞ for no step), so
///   a loose limit suggests 2.5T rather than a needlessly stiff K_P.
///
/// Needs k_g > 0 (then T > 0 and every figure is finite).
pub fn torque_feasibility(
    bounds: &crate::bounds::RobotBounds,
    kp_bar: &[f64],
    sigma_p: f64,
    q_d: &[f64],
    q0: &[f64],
    u_max: &[f64],
    kp_source: KpSource,
) -> TorqueFeasibility {
    let threshold = super::Formulas::Sufficient.factor(bounds.dof()) * bounds.gravity_lipschitz();
    let steps: Vec<f64> = q_d.iter().zip(q0).map(|(d, s)| (d - s).abs()).collect();
    let step_max = steps.iter().copied().fold(0.0, f64::max);
    let bar = |i: usize| kp_bar.get(i).copied().unwrap_or(0.0);
    let torque = |i: usize, d: f64| threshold * d + bar(i) * super::shaped_peak(d, sigma_p);
    let largest: Vec<f64> = (0..u_max.len())
        .map(|i| {
            let (mut lo, mut hi) = (0.0, u_max[i] / threshold);
            while hi - lo > 1e-9 {
                let mid = 0.5 * (lo + hi);
                if torque(i, mid) < u_max[i] {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo
        })
        .collect();
    let least_u_max: Vec<f64> = (0..steps.len())
        .map(|i| {
            let own = torque(i, steps[i]);
            if kp_source == KpSource::Given {
                own
            } else {
                own.max(threshold * step_max)
            }
        })
        .collect();
    let fits = (0..steps.len()).all(|i| steps[i] < largest[i]);
    let suggested_kp = fits.then(|| {
        (0..steps.len())
            .map(|i| {
                let ceiling = if steps[i] > 0.0 {
                    (u_max[i] - bar(i) * super::shaped_peak(steps[i], sigma_p)) / steps[i]
                } else {
                    f64::INFINITY
                };
                0.5 * (threshold + ceiling.min(4.0 * threshold))
            })
            .collect()
    });
    let same_step = largest.iter().copied().fold(f64::INFINITY, f64::min);
    TorqueFeasibility {
        kp_threshold: threshold,
        requested_step: steps,
        largest_step: largest,
        largest_step_eq57: same_step,
        least_u_max,
        suggested_kp,
    }
}

/// The note that goes with [`torque_feasibility`]: which K_P would do, or which steps
/// and limits.
fn feasibility_note(f: &TorqueFeasibility) -> String {
    let head = format!(
        "k₁ fails: Kasac's certificate needs K_P,i > √n·k_g = {:.4} N m/rad on every joint",
        f.kp_threshold
    );
    match &f.suggested_kp {
        Some(kp) => format!(
            "{head}; the torque limits allow it at these steps: give controller.kp per joint, e.g. {:?} (torque.feasibility.suggested_kp)",
            round4(kp)
        ),
        None => format!(
            "{head}, and at these steps the torque limits do not allow it: steps below {:?} rad per joint would (K_P set per joint; the same step on every joint: below {:.4} rad), or limits above {:?} N m for the requested steps {:?} rad. On an arm whose one k_g binds its weakest joint, a gravity-compensated law (pid_gravity_compensation) is tuned per joint",
            round4(&f.largest_step),
            f.largest_step_eq57,
            round4(&f.least_u_max),
            round4(&f.requested_step)
        ),
    }
}

/// The cross-check's start, unrelated to the fixed point: k_Dm = 2√((k_PM + k̄_PM)·m̄)
/// (twice the critical damping of a unit-inertia joint at the full proportional
/// gain), and k_IM at half the stability limit of (34).
fn cross_check_start(bound: &super::PerformanceBound) -> (f64, f64) {
    let kd = 2.0 * (bound.kp_sum.max(f64::MIN_POSITIVE) * bound.m_bar).sqrt();
    let ki = 0.5 * bound.k1 * kd / bound.m_bar;
    (kd, ki)
}
