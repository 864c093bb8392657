//! `tune`, `check` and `simulate` for the task-space PID over a validated
//! [`TaskSpaceProblem`], and the run that shows what the loop did.
//!
//! # The run
//! The closed-loop engine ([`crate::sim::closed_loop`]) integrates the plant under
//! (54) with ξ ∈ ℝᵐ as the controller's integral state. A [`TaskWatch`] observer reads
//! every step's dense output every 1 ms for ‖e‖ (the settling time, to that
//! resolution) and σ_min(J) (its least value, with where and when); a resampled
//! trajectory carries y, ‖e‖, W (56), λ_min(D) and condition 3's margin at each
//! sample. None of these is a bound: they are observations of one run.
//!
//! # The tuner
//! A Cartesian pole placement at the start posture q₀, one bandwidth ω for every
//! axis: with Λ = (JM⁻¹Jᵀ)⁻¹ the task-space inertia at q₀, bᵢ = ω²Λᵢᵢ,
//! aⱼ = 2ζωMⱼⱼ(q₀) and cᵢ = bᵢω/γ. γ is raised when needed so that
//! α_lo = ω/γ < α_hi = minⱼ aⱼ/λ_max{M} by a factor [`ALPHA_SPREAD`] (conditions 1–2
//! then hold by construction). ω runs over a geometric grid from [`OMEGA_RANGE`],
//! capped where the start's torque |ĝ(q₀)| + |JᵀBe(0)| would pass
//! `torque_headroom`·u_max; the candidates are simulated from the lowest up, and the
//! search stops at the first (the **least**) ω that settles within `settle_within`,
//! within u_max and with JJᵀ nonsingular along its run (the least gains that meet the
//! aim: the least torque and noise amplification). When none does, the
//! fastest-settling candidate is proposed and the answer says why it is not chosen.
//! There is no design where J(q₀) is nearly singular (σ_min < 1e-3·σ_max: Λ
//! explodes) or where a gain would leave the contract's range; each run gets its
//! share of the request's remaining time.

use nalgebra::DVector;
use serde::Serialize;

use super::problem::TaskSpaceProblem;
use super::{
    TaskSpaceGains, TaskSpacePid, TaskTarget, conditions, evaluation_alpha, full_row_rank,
    lyapunov, lyapunov_definite_margin, not_checked, quadratic_part_margin,
    smallest_singular_value,
};
use crate::laws::CommandKind;
use crate::laws::LawName;
use crate::laws::report::BoundsReport;
use crate::model::Model;
use crate::model::dynamics::{gravity_torque, mass_matrix};
use crate::sim::closed_loop::{self, Observer, Plant, Sample, Step};
use crate::sim::integrate::{Budget, StopReason};
use crate::sim::observers::{PeakTorque, Resampled};
use crate::sim::{DIVERGENCE_LIMIT, Status, settle_band};
use crate::work::WorkLimit;

/// The tuner's bandwidth range, rad/s.
pub const OMEGA_RANGE: [f64; 2] = [1.0, 40.0];
/// The tuner keeps α_hi/α_lo at least this (conditions 1–2 with room).
pub const ALPHA_SPREAD: f64 = 4.0;
/// Below this fraction of σ_min(J(q₀)) a run is taken to have met a singularity.
pub const SINGULAR_FRACTION: f64 = 1e-3;
/// A settled run stays in its band for at least this fraction of t_final at the end
/// (and at least [`MIN_DWELL`]).
pub const DWELL_FRACTION: f64 = 0.1;
/// The least dwell in the band at the end of a settled run, s.
pub const MIN_DWELL: f64 = 0.01;
/// W's rounding floor, J: a rise below 1e-9·|W(0)| + this is noise.
pub const W_NOISE_FLOOR: f64 = 1e-12;

/// The tuner's settings (`tuning` in the request).
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TaskTuneSettings {
    /// ‖e‖ within its band (2 % of ‖e(0)‖) by this time, s: default 3.
    pub settle_within: f64,
    /// The fraction of u_max the start's torque may use: default 0.9.
    pub torque_headroom: f64,
    /// γ of cᵢ = bᵢω/γ: default 5 (raised to keep conditions 1–2).
    pub integral_ratio: f64,
    /// Bandwidths tried (simulations): default 10.
    pub max_simulations: usize,
}

impl Default for TaskTuneSettings {
    fn default() -> Self {
        Self {
            settle_within: 3.0,
            torque_headroom: 0.9,
            integral_ratio: 5.0,
            max_simulations: 10,
        }
    }
}

/// The least σ_min(J) seen along a run, with where and when.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct SingularityWatch {
    /// σ_min(J(q(0))), m.
    pub at_start: f64,
    /// The least σ_min(J) on the dense output (every 1 ms, refined between readings
    /// where it dips, and 0 where det J changed sign for n = m), m: an observation,
    /// not a bound.
    pub least: f64,
    /// When and where it was least, s and rad.
    pub least_at: f64,
    pub least_q: Vec<f64>,
    /// σ_min(J) at the end of the run, m.
    pub at_end: f64,
    /// Whether σ_min stayed above [`SINGULAR_FRACTION`] of its start value (JJᵀ
    /// nonsingular along the run, as observed).
    pub nonsingular: bool,
}

/// W (56) along the run and the sampled quantities of the module doc.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TaskLyapunov {
    /// The α W and the margins below are evaluated at: 0 for C = 0 (W is then
    /// V = ½θ̇ᵀMθ̇ + ½eᵀBe), else the α of (α_lo, α_hi) that maximises condition 3's
    /// margin at the start (`laws::task_space::evaluation_alpha`).
    pub alpha: f64,
    pub t: Vec<f64>,
    /// W at each sample; null where J⁺ is undefined (JJᵀ singular, α > 0).
    pub values: Vec<Option<f64>>,
    /// Whether W was defined at every sample and never rose between samples (by
    /// more than 1e-9·|W(0)| + 1e-12 J); false for a diverged run.
    pub nonincreasing: bool,
    /// The largest rise between consecutive defined samples (0 when none).
    pub largest_increase: f64,
    /// The least λ_min(D) over the samples, at `alpha`: W positive definite there
    /// when > 0 (in the ξ components with cᵢ > 0); null when J was singular at a
    /// sample.
    pub definite_margin_least: Option<f64>,
    /// Whether condition 3 held at every sample at `alpha` (P > 0, S > 0 and
    /// 4PS > α²λ_M{A}²/σ_min²); null for the PD, whose V̇ has no cross term, and for
    /// a diverged run.
    pub quadratic_part_definite: Option<bool>,
    /// The least 4PS − α²λ_M{A}²/σ_min² over the samples; null for the PD, where
    /// P ≤ 0 or S ≤ 0 (the form does not apply), or where J was singular.
    pub quadratic_margin_least: Option<f64>,
}

/// The run on the reported grid.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TaskTrajectory {
    pub t: Vec<f64>,
    pub q: Vec<Vec<f64>>,
    /// The tip on the task axes, m.
    pub y: Vec<Vec<f64>>,
    /// ‖y − y₀‖, m.
    pub error: Vec<f64>,
    pub u: Vec<Vec<f64>>,
}

/// What one run of the task-space loop did.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TaskSpaceRun {
    /// `settled`: ‖e‖ within its band at the end and for at least the last 10 % of
    /// the run ([`DWELL_FRACTION`]); `not_settled`, `diverged`, `budget_exhausted`.
    pub status: Status,
    /// Settled, within u_max, and JJᵀ nonsingular along the run.
    pub passed: bool,
    /// The time reached, s.
    pub t_final: f64,
    pub steps: usize,
    /// The payload the simulated arm carried, kg.
    pub plant_payload: f64,
    /// The settling band, m: 2 % of ‖e(0)‖, at least 1e-6.
    pub band: f64,
    /// The last time ‖e‖ entered the band for good, s (1 ms resolution); null when
    /// not settled.
    pub settling_time: Option<f64>,
    /// ‖e(0)‖, the largest ‖e‖ and ‖e‖ at the end, m.
    pub initial_error: f64,
    pub max_error: f64,
    pub final_error: f64,
    /// The tip on the task axes at the end, m.
    pub final_y: Vec<f64>,
    /// q at the end, rad (for n > m, where on the self-motion manifold it stopped).
    pub final_q: Vec<f64>,
    /// ‖q̇‖ at the end, rad/s.
    pub final_joint_speed: f64,
    pub peak_torque: Vec<f64>,
    pub torque_limit_exceeded: bool,
    pub singularity: SingularityWatch,
    /// Null when no α exists (conditions 1–2 fail) for a PID.
    pub lyapunov: Option<TaskLyapunov>,
    pub trajectory: TaskTrajectory,
    pub notes: Vec<String>,
    /// When the run's own time budget (`budget.time_limit`, or a tune candidate's
    /// share of the request's time) stopped it: the sentence, which the answer's
    /// top-level `clock_cut` carries (as `sim::SimulationReport::budget_cut`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub budget_cut: Option<String>,
}

/// One bandwidth the tuner tried.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TaskCandidate {
    /// ω, rad/s.
    pub omega: f64,
    /// γ used (raised above the request's when conditions 1–2 needed it).
    pub integral_ratio: f64,
    pub status: Status,
    pub settling_time: Option<f64>,
    /// max over joints of peak |u|/u_max (null without u_max).
    pub peak_torque_fraction: Option<f64>,
    pub nonsingular: bool,
    /// Settled within `settle_within` and u_max, JJᵀ nonsingular.
    pub admissible: bool,
}

/// `tune`'s account of its search.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TaskTuning {
    pub settings: TaskTuneSettings,
    /// ζ of aⱼ = 2ζωMⱼⱼ(q₀): 1.
    pub damping_ratio: f64,
    /// The largest ω the start's torque allows (null without u_max, or when the
    /// start is on the target).
    pub omega_cap: Option<f64>,
    pub candidates: Vec<TaskCandidate>,
    /// The ω chosen, or proposed when none is admissible.
    pub omega: Option<f64>,
    /// Whether `omega` met every aim (else it is a proposal).
    pub admissible: bool,
    /// When a candidate's run was stopped by its time budget (so that the search
    /// may differ on another machine): how many, and the first one's sentence.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clock_cut: Option<String>,
}

/// Reads ‖e‖ and σ_min(J) on every step's dense output (every 1 ms), and catches a
/// singular posture crossed between two readings: for n = m by a sign change of
/// det J (continuous, so it vanished in between: a review found an elbow flipping
/// through its straight posture between two 1 ms readings, reported nonsingular),
/// and for any n by refining a step's least σ_min on its interpolant (golden
/// section over the neighbouring readings) when it falls below [`REFINE_BELOW`] of
/// the start's.
struct TaskWatch<'a> {
    model: &'a Model,
    target: &'a TaskTarget,
    band: f64,
    sigma_start: f64,
    /// The last time ‖e‖ was seen outside the band.
    last_outside: Option<f64>,
    max_error: f64,
    /// The least σ_min seen: value, time, posture.
    sigma: (f64, f64, Vec<f64>),
    sigma_end: f64,
    /// sign(det J) at the last reading (square J only).
    det_sign: Option<f64>,
    /// When det J changed sign between readings (a singular posture crossed).
    crossed_at: Option<f64>,
    started: bool,
}

/// A step's least σ_min below this fraction of the start's is refined between
/// readings.
pub const REFINE_BELOW: f64 = 0.1;

impl TaskWatch<'_> {
    /// ‖e‖ and σ_min at (t, q); returns σ_min.
    fn take(&mut self, t: f64, q: &[f64]) -> f64 {
        let (y, j) = self.target.kinematics(self.model, q);
        let e = (y - DVector::from_column_slice(&self.target.y_d)).norm();
        self.max_error = self.max_error.max(e);
        if e > self.band {
            self.last_outside = Some(t);
        }
        let s = smallest_singular_value(&j);
        self.least(s, t, q);
        self.sigma_end = s;
        if j.is_square() {
            let d = j.determinant();
            let sign = if d > 0.0 {
                1.0
            } else if d < 0.0 {
                -1.0
            } else {
                0.0
            };
            if let Some(prev) = self.det_sign
                && prev * sign < 0.0
                && self.crossed_at.is_none()
            {
                self.crossed_at = Some(t);
                self.sigma = (0.0, t, q.to_vec());
            }
            self.det_sign = Some(sign);
        }
        s
    }

    fn least(&mut self, s: f64, t: f64, q: &[f64]) {
        if s < self.sigma.0 {
            self.sigma = (s, t, q.to_vec());
        }
    }

    /// σ_min at θ of the step (no other bookkeeping).
    fn sigma_at(&self, step: &Step<'_>, theta: f64) -> (f64, Vec<f64>) {
        let q = step.q_at(theta);
        let (_, j) = self.target.kinematics(self.model, &q);
        (smallest_singular_value(&j), q)
    }
}

impl Observer for TaskWatch<'_> {
    fn observe(&mut self, s: &Sample<'_>) {
        // t = 0; every later reading comes from the steps' scans (their ends
        // included), so that consecutive readings are in time order.
        if !self.started {
            self.started = true;
            self.take(s.t, s.q);
        }
    }
    fn step(&mut self, step: &Step<'_>) {
        let scan = step.scan();
        let sigmas: Vec<f64> = scan.iter().map(|p| self.take(p.t, p.q())).collect();
        let Some((k, least)) = sigmas
            .iter()
            .copied()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(&b.1))
        else {
            return;
        };
        if least >= REFINE_BELOW * self.sigma_start || step.t1 <= step.t0 {
            return;
        }
        // Golden section on [θ(k − 1), θ(k + 1)] (θ of reading k is (k + 1)/K).
        let parts = scan.len() as f64;
        let (mut a, mut b) = (k as f64 / parts, ((k + 2) as f64 / parts).min(1.0));
        let r = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..40 {
            let (x1, x2) = (b - r * (b - a), a + r * (b - a));
            if self.sigma_at(step, x1).0 < self.sigma_at(step, x2).0 {
                b = x2;
            } else {
                a = x1;
            }
        }
        let theta = 0.5 * (a + b);
        let (s, q) = self.sigma_at(step, theta);
        self.least(s, step.t0 + theta * (step.t1 - step.t0), &q);
    }
}

/// Simulates `gains` on the problem's plant from rest at q₀ (ξ = 0).
pub fn simulate(p: &TaskSpaceProblem, gains: &TaskSpaceGains, limit: &WorkLimit) -> TaskSpaceRun {
    simulate_for(p, gains, limit, p.time_limit)
}

/// [`simulate`] with its own wall-clock budget.
fn simulate_for(
    p: &TaskSpaceProblem,
    gains: &TaskSpaceGains,
    limit: &WorkLimit,
    time_limit: std::time::Duration,
) -> TaskSpaceRun {
    let target = &p.target;
    let (y0, j0) = target.kinematics(&p.plant, &p.q0);
    let e0 = (y0 - DVector::from_column_slice(&target.y_d)).norm();
    let sigma0 = smallest_singular_value(&j0);
    let band = settle_band(e0);
    let phase = limit.phase(time_limit);
    let settings = closed_loop::Settings {
        t_final: p.t_final,
        method: p.method,
        budget: Budget {
            max_steps: p.max_steps,
            phase: Some(phase),
            divergence_limit: DIVERGENCE_LIMIT,
        },
    };
    let plant = Plant {
        u_max: p.u_max.as_deref(),
        viscous: &p.viscous,
        coulomb: &p.coulomb,
        ..Plant::rigid(&p.plant)
    };
    let mut controller = TaskSpacePid {
        model: &p.nominal,
        target,
        gains,
    };
    let mut watch = TaskWatch {
        model: &p.plant,
        target,
        band,
        sigma_start: sigma0,
        last_outside: None,
        max_error: 0.0,
        sigma: (f64::INFINITY, 0.0, p.q0.clone()),
        sigma_end: sigma0,
        det_sign: None,
        crossed_at: None,
        started: false,
    };
    let mut peak = PeakTorque::on_dense_output();
    let mut resampled = Resampled::uniform(p.t_final, p.samples);
    let run = closed_loop::run(
        &plant,
        &mut controller,
        &p.q0,
        &settings,
        &[],
        &mut [&mut watch, &mut peak, &mut resampled],
    );
    let n = p.plant.dof();
    // The state the run ended in (on divergence, the last finite one) counts too:
    // a diverged run's last step is not shown to observers.
    watch.take(run.t_end, &run.q);
    let (y_end, _) = target.kinematics(&p.plant, &run.q);
    let final_error = (&y_end - DVector::from_column_slice(&target.y_d)).norm();
    let finished = run.stop == StopReason::Finished;
    // Settled: within the band at the end, and for the last DWELL_FRACTION of the
    // run at least (a pass through the band just before t_final is not settling).
    let entered = watch.last_outside.unwrap_or(0.0);
    let dwell = (DWELL_FRACTION * p.t_final).max(MIN_DWELL);
    let status = match run.stop {
        StopReason::Diverged | StopReason::StepTooSmall => Status::Diverged,
        StopReason::Budget => Status::BudgetExhausted,
        StopReason::Finished if final_error <= band && p.t_final - entered >= dwell => {
            Status::Settled
        }
        StopReason::Finished => Status::NotSettled,
    };
    let settling_time = (status == Status::Settled).then_some(entered);
    let peak_torque = if peak.peak.len() == n {
        peak.peak
    } else {
        vec![0.0; n]
    };
    let torque_limit_exceeded = crate::sim::exceeds_limit(&peak_torque, p.u_max.as_deref());
    let nonsingular = full_row_rank(&j0)
        && watch.crossed_at.is_none()
        && watch.sigma.0 > SINGULAR_FRACTION * sigma0;
    let mut notes = Vec::new();
    let mut clock_cut = None;
    match run.stop {
        StopReason::Diverged => notes.push(format!(
            "diverged at t = {:.6} s: the state left |x| ≤ {DIVERGENCE_LIMIT:e} or became non-finite",
            run.t_end
        )),
        StopReason::StepTooSmall => notes.push(format!(
            "diverged at t = {:.6} s: dopri5's step fell below its minimum",
            run.t_end
        )),
        StopReason::Budget => notes.push(match phase.cut_note() {
            Some(cut) => format!("stopped at t = {:.6} s: {cut}", run.t_end),
            None if phase.own_budget_ran_out() => {
                let sentence = crate::sim::time_budget_sentence(
                    &format!("{} s", time_limit.as_secs_f64()),
                    run.t_end,
                    p.t_final,
                );
                clock_cut = Some(sentence.clone());
                format!("stopped at t = {:.6} s: {sentence}", run.t_end)
            }
            None => format!(
                "stopped at t = {:.6} s: its step budget (budget.max_steps, {}) ran out",
                run.t_end, p.max_steps
            ),
        }),
        StopReason::Finished => {}
    }
    if !full_row_rank(&j0) {
        notes.push(format!(
            "J is singular at the start (σ_min = {sigma0:.3e} m): Sec. 4's assumption JJᵀ ≻ 0 fails there"
        ));
    } else if let Some(t) = watch.crossed_at {
        notes.push(format!(
            "det J changed sign near t = {t:.4} s: the arm passed through a singular posture for the task (between two 1 ms readings), where Sec. 4's assumption JJᵀ ≻ 0 fails"
        ));
    } else if !nonsingular {
        notes.push(format!(
            "σ_min(J) fell to {:.3e} m at t = {:.3} s (from {:.3e} at the start): the arm met a singular posture for the task, where Sec. 4's assumption JJᵀ ≻ 0 fails",
            watch.sigma.0, watch.sigma.1, sigma0
        ));
    }
    let gravity_error = p.plant_payload != p.nominal_payload;
    if status == Status::NotSettled && finished && final_error <= band {
        notes.push(format!(
            "‖y − y₀‖ entered its band only at t = {entered:.3} s, less than {dwell:.3} s before the end: not counted as settled (extend t_final)"
        ));
    }
    let outside: Vec<String> = p
        .plant
        .joints
        .iter()
        .zip(&run.q)
        .filter_map(|(j, q)| {
            let [lo, hi] = j.limits?;
            (*q < lo || *q > hi).then(|| format!("{} at {q:.4} (limits [{lo}, {hi}])", j.name))
        })
        .collect();
    if !outside.is_empty() {
        notes.push(format!(
            "the run ends outside joint limits, which the simulated arm does not enforce: {}",
            outside.join(", ")
        ));
    }
    if status == Status::NotSettled && finished && final_error > band {
        notes.push(if gravity_error && gains.is_pd() {
            format!(
                "‖y − y₀‖ = {final_error:.3e} m at the end, outside the band {band:.3e} m: the plant's payload ({} kg) is not the controller's ({} kg), and without an integral term the PD keeps the offset JᵀBe = ĝ − g",
                p.plant_payload, p.nominal_payload
            )
        } else {
            format!(
                "‖y − y₀‖ = {final_error:.3e} m at the end, outside the band {band:.3e} m: the target may be out of reach, or the loop slower than t_final"
            )
        });
    }
    let friction = p.viscous.iter().chain(&p.coulomb).any(|f| *f > 0.0);
    if gravity_error || p.u_max.is_some() || friction {
        notes.push(
            "W is the Lyapunov function of exact gravity compensation with the torque delivered and no friction (friction adds a cross term −αθ̇ᵀFJ⁺e to Ẇ): with a payload error, a torque limit or friction in the loop, a rise of W is not evidence against (58)".into(),
        );
    }
    // The samples: y, ‖e‖, W, λ_min(D) and condition 3's margin.
    let traj = &resampled.trajectory;
    let alpha = evaluation_alpha(gains, p.bounds.mass_matrix_max_eigenvalue(), sigma0);
    let mut out = TaskTrajectory {
        t: traj.t.clone(),
        q: traj.q.clone(),
        y: Vec::with_capacity(traj.t.len()),
        error: Vec::with_capacity(traj.t.len()),
        u: traj.u.clone(),
    };
    let mut w_values: Vec<Option<f64>> = Vec::new();
    let mut definite: Option<f64> = Some(f64::INFINITY);
    let mut quadratic: Option<f64> = Some(f64::INFINITY);
    for k in 0..traj.t.len() {
        let (y, j) = target.kinematics(&p.plant, &traj.q[k]);
        out.error
            .push((&y - DVector::from_column_slice(&target.y_d)).norm());
        out.y.push(y.iter().copied().collect());
        if let Some(a) = alpha {
            let xi = resampled.nu.get(k).map_or(&[][..], |v| v.as_slice());
            w_values.push(lyapunov(
                &p.plant,
                target,
                gains,
                a,
                &traj.q[k],
                &traj.qdot[k],
                xi,
            ));
            definite = match (
                definite,
                lyapunov_definite_margin(&p.plant, target, gains, a, &traj.q[k]),
            ) {
                (Some(d), Some(v)) if v.is_finite() => Some(d.min(v)),
                _ => None,
            };
            let sigma = smallest_singular_value(&j);
            quadratic = match (
                quadratic,
                quadratic_part_margin(gains, a, p.bounds.mass_matrix_max_eigenvalue(), sigma),
            ) {
                (Some(m), Some(v)) if v.is_finite() => Some(m.min(v)),
                _ => None,
            };
        }
    }
    let lyapunov = alpha.map(|a| {
        let defined: Vec<f64> = w_values.iter().flatten().copied().collect();
        // Rounding noise: relative to W(0), with an absolute floor for a start at
        // rest on the target (W(0) = 0 made any 1e-22 residue a "rise").
        let tolerance = 1e-9 * defined.first().copied().unwrap_or(0.0).abs() + W_NOISE_FLOOR;
        let largest_increase = defined.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
        let pd = a == 0.0;
        // A diverged run's trace stops before it left: its flags claim nothing.
        let whole = status != Status::Diverged;
        TaskLyapunov {
            alpha: a,
            t: out.t.clone(),
            nonincreasing: whole
                && defined.len() == w_values.len()
                && largest_increase <= tolerance,
            values: w_values.clone(),
            largest_increase,
            definite_margin_least: definite.filter(|d| d.is_finite()),
            quadratic_part_definite: (!pd && whole).then(|| quadratic.is_some_and(|m| m > 0.0)),
            quadratic_margin_least: if pd {
                None
            } else {
                quadratic.filter(|m| m.is_finite())
            },
        }
    });
    let qdot_end = DVector::from_column_slice(&run.qdot).norm();
    TaskSpaceRun {
        status,
        passed: status == Status::Settled && !torque_limit_exceeded && nonsingular,
        t_final: run.t_end,
        steps: run.steps,
        plant_payload: p.plant_payload,
        band,
        settling_time,
        initial_error: e0,
        max_error: watch.max_error,
        final_error,
        final_y: y_end.iter().copied().collect(),
        final_q: run.q.clone(),
        final_joint_speed: qdot_end,
        peak_torque,
        torque_limit_exceeded,
        singularity: SingularityWatch {
            at_start: sigma0,
            // The watch read q0 at t = 0 first, so its least is at most σ_min(J(q0)).
            least: watch.sigma.0,
            least_at: watch.sigma.1,
            least_q: watch.sigma.2.clone(),
            at_end: watch.sigma_end,
            nonsingular,
        },
        lyapunov,
        trajectory: out,
        notes,
        budget_cut: clock_cut,
    }
}

/// The gains of the tuner's design at bandwidth ω (module doc), with the γ used;
/// `None` when J(q₀) is singular.
pub fn design(
    model: &Model,
    target: &TaskTarget,
    q0: &[f64],
    omega: f64,
    integral_ratio: f64,
    lambda_max: f64,
) -> Option<(TaskSpaceGains, f64)> {
    let zeta = DAMPING_RATIO;
    let mass = mass_matrix(model, q0);
    let (_, j) = target.kinematics(model, q0);
    // Near a singular q0, Λ = (JM⁻¹Jᵀ)⁻¹ explodes (a review found 4e14 N/m proposed
    // at σ_min/σ_max = 2e-8): design only where J is well conditioned.
    let (least, most) = super::singular_value_range(&j);
    if !(most > 0.0 && least >= DESIGN_CONDITION * most) {
        return None;
    }
    let m_inv = mass.clone().cholesky()?.inverse();
    let lambda = (&j * m_inv * j.transpose()).cholesky()?.inverse();
    let m = target.axes.len();
    let kp: Vec<f64> = (0..m).map(|i| omega * omega * lambda[(i, i)]).collect();
    let kd: Vec<f64> = (0..q0.len())
        .map(|k| 2.0 * zeta * omega * mass[(k, k)])
        .collect();
    let a_min = kd.iter().copied().fold(f64::INFINITY, f64::min);
    // α_lo = ω/γ must sit ALPHA_SPREAD below α_hi = a_min/λ_max.
    let gamma = integral_ratio.max(ALPHA_SPREAD * omega * lambda_max / a_min);
    let ki: Vec<f64> = kp.iter().map(|b| b * omega / gamma).collect();
    // What the contract would accept back: every gain within its range.
    let within = |v: &[f64], lo: f64| {
        v.iter()
            .all(|x| x.is_finite() && *x >= lo && *x <= MAX_GAIN)
    };
    if !(within(&kp, super::GAIN_FLOOR) && within(&kd, super::GAIN_FLOOR) && within(&ki, 0.0)) {
        return None;
    }
    Some((TaskSpaceGains { kd, kp, ki }, gamma))
}

/// The design needs σ_min(J(q₀)) ≥ this·σ_max(J(q₀)).
pub const DESIGN_CONDITION: f64 = 1e-3;
/// The largest gain the tuner proposes (the contract's number range).
pub const MAX_GAIN: f64 = 1e12;

/// ζ of the tuner's joint damping.
pub const DAMPING_RATIO: f64 = 1.0;

/// The largest ω whose start torque |ĝ(q₀)ⱼ| + |JᵀBe(0)|ⱼ stays within
/// headroom·u_max,ⱼ (B ∝ ω², so it is solved in closed form); `None` without u_max,
/// and 0 when gravity alone passes it.
fn omega_cap(p: &TaskSpaceProblem, lambda_max: f64) -> Option<f64> {
    let u_max = p.u_max.as_ref()?;
    let (gains, _) = design(
        &p.nominal,
        &p.target,
        &p.q0,
        1.0,
        p.tuning.integral_ratio,
        lambda_max,
    )?;
    let (y, j) = p.target.kinematics(&p.nominal, &p.q0);
    let e = y - DVector::from_column_slice(&p.target.y_d);
    let f = DVector::from_fn(e.len(), |i, _| gains.kp[i] * e[i]);
    let pull = j.transpose() * f;
    let g = gravity_torque(&p.nominal, &p.q0);
    let mut cap = f64::INFINITY;
    for k in 0..u_max.len() {
        let room = p.tuning.torque_headroom * u_max[k] - g[k].abs();
        if room <= 0.0 {
            return Some(0.0);
        }
        if pull[k].abs() > 0.0 {
            cap = cap.min((room / pull[k].abs()).sqrt());
        }
    }
    // No pull at all (q0 on the target): nothing caps ω.
    cap.is_finite().then_some(cap)
}

/// The tuner (module doc): the gains chosen (or proposed) and its account.
fn tune(
    p: &TaskSpaceProblem,
    limit: &WorkLimit,
    notes: &mut Vec<String>,
) -> (Option<(TaskSpaceGains, TaskSpaceRun)>, TaskTuning) {
    let lambda_max = p.bounds.mass_matrix_max_eigenvalue();
    let cap = omega_cap(p, lambda_max);
    let hi = cap.map_or(OMEGA_RANGE[1], |c| c.min(OMEGA_RANGE[1]));
    let count = p.tuning.max_simulations.max(1);
    let lo = OMEGA_RANGE[0].min(hi);
    let omegas: Vec<f64> = (0..count)
        .map(|k| {
            if count == 1 || hi <= lo {
                hi
            } else {
                lo * (hi / lo).powf(k as f64 / (count - 1) as f64)
            }
        })
        .filter(|w| *w > 0.0)
        .collect();
    // A cap below the range's low end leaves one bandwidth, not `count` copies.
    let mut omegas = omegas;
    omegas.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs());
    if cap == Some(0.0) {
        notes.push(
            "gravity at q0 alone needs more than torque_headroom·u_max: no bandwidth fits".into(),
        );
    }
    let mut candidates = Vec::new();
    let mut cut_runs: Vec<String> = Vec::new();
    let mut best: Option<(f64, TaskSpaceGains, TaskSpaceRun, bool)> = None;
    let total = omegas.len();
    for (k, omega) in omegas.into_iter().enumerate() {
        if limit.is_cancelled() || limit.remaining().is_some_and(|r| r.is_zero()) {
            notes.push("the search stopped early: the request's time ran out".into());
            break;
        }
        let Some((gains, gamma)) = design(
            &p.nominal,
            &p.target,
            &p.q0,
            omega,
            p.tuning.integral_ratio,
            lambda_max,
        ) else {
            notes.push(format!(
                "no design at ω = {omega:.4} rad/s: J(q0) is singular or nearly so (the design needs σ_min ≥ {DESIGN_CONDITION:e}·σ_max), M(q0) is not positive definite, or a gain would pass {MAX_GAIN:e}; start from another q0"
            ));
            break;
        };
        // Each candidate gets its share of what is left, so that a stiff loop does
        // not spend the whole request on one bandwidth.
        let share = limit
            .remaining()
            .map_or(p.time_limit, |r| r / (total - k) as u32)
            .min(p.time_limit);
        let run = simulate_for(p, &gains, limit, share);
        if let Some(cut) = &run.budget_cut {
            cut_runs.push(cut.clone());
        }
        let fraction = p.u_max.as_ref().map(|l| {
            run.peak_torque
                .iter()
                .zip(l)
                .map(|(a, b)| a / b)
                .fold(0.0, f64::max)
        });
        let admissible = run.passed
            && run
                .settling_time
                .is_some_and(|t| t <= p.tuning.settle_within);
        candidates.push(TaskCandidate {
            omega,
            integral_ratio: gamma,
            status: run.status,
            settling_time: run.settling_time,
            peak_torque_fraction: fraction,
            nonsingular: run.singularity.nonsingular,
            admissible,
        });
        let better = match &best {
            None => true,
            Some((_, _, _, true)) => false,
            // Else the fastest to settle, and among those that did not settle the
            // one that ends nearest the target.
            Some((_, _, r, false)) => {
                admissible
                    || match (run.settling_time, r.settling_time) {
                        (Some(a), Some(b)) => a < b,
                        (Some(_), None) => true,
                        (None, Some(_)) => false,
                        (None, None) => run.final_error < r.final_error,
                    }
            }
        };
        if better {
            best = Some((omega, gains, run, admissible));
        }
        // The least admissible ω is the answer: higher ones cannot replace it.
        if admissible {
            break;
        }
    }
    let tuning = TaskTuning {
        settings: p.tuning.clone(),
        damping_ratio: DAMPING_RATIO,
        omega_cap: cap,
        candidates,
        omega: best.as_ref().map(|b| b.0),
        admissible: best.as_ref().is_some_and(|b| b.3),
        clock_cut: crate::sim::candidates_clock_cut(&cut_runs),
    };
    (best.map(|(_, g, r, _)| (g, r)), tuning)
}

/// The answer to a task-space request.
pub fn answer(p: &TaskSpaceProblem, limit: &WorkLimit) -> TaskSpaceResponse {
    let mut notes = vec![
        "Arimoto–Miyazaki Sec. 4 argues asymptotic stability in a domain Ω it does not size, assuming JJᵀ nonsingular along the motion: gaintune issues no certificate for this law; `conditions` are what the robot's bounds let us check, and the verification shows what the run did".to_string(),
    ];
    let mut tuning = None;
    let (gains, verification) = match (&p.gains, p.kind) {
        (Some(g), CommandKind::Check) => (Some(g.clone()), None),
        (Some(g), _) => {
            let run = simulate(p, g, limit);
            (Some(g.clone()), Some(run))
        }
        (None, _) => {
            let (found, account) = tune(p, limit, &mut notes);
            if !account.admissible && found.is_some() {
                notes.push(format!(
                    "no bandwidth tried settled within {} s inside u_max with JJᵀ nonsingular: the gains shown are the fastest-settling candidate (or, if none settled, the one that ended nearest y_d), proposed, not chosen",
                    p.tuning.settle_within
                ));
            }
            tuning = Some(account);
            match found {
                Some((g, r)) => (Some(g), Some(r)),
                None => (None, None),
            }
        }
    };
    let lambda_max = p.bounds.mass_matrix_max_eigenvalue();
    let (y0, j0) = p.target.kinematics(&p.nominal, &p.q0);
    let sigma0 = smallest_singular_value(&j0);
    let conditions = gains
        .as_ref()
        .map(|g| conditions(g, lambda_max, &j0))
        .unwrap_or_default();
    let alpha_interval = gains.as_ref().and_then(|g| {
        let (lo, hi) = super::alpha_interval(g, lambda_max);
        (lo < hi).then_some([lo, hi])
    });
    let mut reasons = vec!["task_space.no_certificate".to_string()];
    for c in &conditions {
        if !c.holds {
            reasons.push(c.id.to_string());
        }
    }
    if !full_row_rank(&j0) {
        notes.push(format!(
            "σ_min(J(q0)) = {sigma0:.3e} m: the start is a singular posture for the task axes"
        ));
    }
    if !(p.payload_range[0]..=p.payload_range[1]).contains(&p.plant_payload) {
        notes.push(format!(
            "the simulated payload {} kg is outside the range [{}, {}] kg the bounds hold for: λ_max{{M}} may not bound the plant's M, so the sampled margins of the run are on an estimate",
            p.plant_payload, p.payload_range[0], p.payload_range[1]
        ));
    }
    if let Some(v) = &verification {
        match v.status {
            Status::Settled => {}
            Status::NotSettled => reasons.push("verification.not_settled".into()),
            Status::Diverged => reasons.push("verification.diverged".into()),
            Status::BudgetExhausted => reasons.push("verification.budget_exhausted".into()),
        }
        if v.torque_limit_exceeded {
            reasons.push("verification.torque_limit_exceeded".into());
        }
        if !v.singularity.nonsingular {
            reasons.push("verification.singular_posture".into());
        }
    }
    if p.bounds.method() == crate::bounds::BoundsMethod::Sampled {
        notes.push(
            "λ_max{M} is sampled, not proved: conditions 1–2 are evaluated on an estimate".into(),
        );
    }
    if gains.is_none() {
        reasons.push("tuning.no_design".into());
    }
    TaskSpaceResponse {
        law: crate::laws::LawName::TaskSpacePid,
        mode: p.kind,
        certified: false,
        reasons,
        joints: p.nominal.joint_names(),
        tip: p.nominal.tip_name.clone(),
        source: p.source.clone(),
        axes: p.target.axes.clone(),
        y_d: p.target.y_d.clone(),
        q0: p.q0.clone(),
        y0: y0.iter().copied().collect(),
        gains,
        conditions,
        alpha_interval,
        not_checked: not_checked(),
        bounds: p.bounds_report.clone(),
        tuning,
        verification,
        notes,
    }
}

/// What `tune`, `check` and `simulate` answer for the task-space PID
/// (Arimoto–Miyazaki Sec. 4, [`crate::laws::task_space`]).
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct TaskSpaceResponse {
    pub law: LawName,
    /// Which command answered.
    pub mode: CommandKind,
    /// Always false: Sec. 4's domain Ω is not sized by the paper and JJᵀ ≻ 0 along the
    /// motion is assumed, so gaintune issues no certificate for this law.
    pub certified: bool,
    /// `task_space.no_certificate`, then each failing condition,
    /// `verification.*` (`singular_posture` among them) and `tuning.no_design`.
    pub reasons: Vec<String>,
    pub joints: Vec<String>,
    /// The tip link of a URDF's chain (the point y is of), null for a preset.
    pub tip: Option<String>,
    pub source: String,
    /// The task axes, in the order of `y_d`, the gains and the trajectory's `y`.
    pub axes: Vec<crate::laws::task_space::Axis>,
    /// y₀, m.
    pub y_d: Vec<f64>,
    pub q0: Vec<f64>,
    /// The tip on the axes at q0, m.
    pub y0: Vec<f64>,
    /// The gains given (`check`, `simulate`) or designed (`tune`); null when `tune`
    /// found no design (J(q0) singular).
    pub gains: Option<crate::laws::task_space::TaskSpaceGains>,
    /// Conditions 1–2 of (58) and the α interval's existence, on the robot's bounds.
    pub conditions: Vec<crate::laws::report::Condition>,
    /// (α_lo, α_hi) when nonempty.
    pub alpha_interval: Option<[f64; 2]>,
    /// What Sec. 4 leaves qualitative.
    pub not_checked: Vec<String>,
    pub bounds: BoundsReport,
    /// `tune`: the bandwidths tried and the one chosen.
    pub tuning: Option<crate::laws::task_space::answer::TaskTuning>,
    /// `tune` and `simulate`: the run.
    pub verification: Option<crate::laws::task_space::answer::TaskSpaceRun>,
    pub notes: Vec<String>,
}

/// The `--format text` rendering of the task-space PID's answer.
fn text(d: &TaskSpaceResponse) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let axes: Vec<&str> = d.axes.iter().map(|a| a.name()).collect();
    let _ = writeln!(
        out,
        "{} ({}): not certified (no certificate for this law: see notes)",
        d.law.name(),
        d.mode.name()
    );
    let _ = writeln!(
        out,
        "robot: {}; task axes [{}], y_d = {:?} m, tip at q0 {:?} m",
        d.source,
        axes.join(", "),
        d.y_d,
        d.y0.iter().map(|v| round4(*v)).collect::<Vec<_>>()
    );
    if let Some(g) = &d.gains {
        let _ = writeln!(out, "{:<20} {:>12}", "joint", "A (kd)");
        for (name, a) in d.joints.iter().zip(&g.kd) {
            let _ = writeln!(out, "{name:<20} {a:>12.4}");
        }
        let _ = writeln!(out, "{:<20} {:>12} {:>12}", "axis", "B (kp)", "C (ki)");
        for (i, axis) in axes.iter().enumerate() {
            let _ = writeln!(out, "{axis:<20} {:>12.4} {:>12.4}", g.kp[i], g.ki[i]);
        }
    }
    for c in &d.conditions {
        let _ = writeln!(
            out,
            "{} {:<40} {:>12.4e} > {:>12.4e}",
            if c.holds { "ok  " } else { "FAIL" },
            c.id,
            c.lhs,
            c.rhs
        );
    }
    if let Some([lo, hi]) = d.alpha_interval {
        let _ = writeln!(out, "alpha interval ({lo:.4e}, {hi:.4e})");
    }
    if let Some(t) = &d.tuning {
        let _ = writeln!(
            out,
            "tuning: {} bandwidths tried, omega = {}, admissible {}",
            t.candidates.len(),
            t.omega.map_or("none".into(), |w| format!("{w:.4} rad/s")),
            t.admissible
        );
    }
    if let Some(v) = &d.verification {
        let _ = writeln!(
            out,
            "verification: {}, passed {}; |e| {:.4e} -> {:.4e} m (max {:.4e}), settled at {}",
            v.status.name(),
            v.passed,
            v.initial_error,
            v.final_error,
            v.max_error,
            v.settling_time.map_or("-".into(), |t| format!("{t:.3} s"))
        );
        let s = &v.singularity;
        let _ = writeln!(
            out,
            "sigma_min(J): start {:.4e}, least {:.4e} at t = {:.3} s, end {:.4e} m",
            s.at_start, s.least, s.least_at, s.at_end
        );
        if let Some(l) = &v.lyapunov {
            let _ = writeln!(
                out,
                "W (56) at alpha = {:.4e}: nonincreasing {}, largest rise {:.3e}",
                l.alpha, l.nonincreasing, l.largest_increase
            );
        }
    }
    for n in d.verification.iter().flat_map(|v| &v.notes) {
        let _ = writeln!(out, "verification note: {n}");
    }
    for r in &d.reasons {
        let _ = writeln!(out, "reason: {r}");
    }
    for n in &d.notes {
        let _ = writeln!(out, "note: {n}");
    }
    out
}

/// `v` rounded to 4 decimals (for a compact vector in a line of text).
fn round4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

impl crate::laws::answer::Answer for TaskSpaceResponse {
    fn verdict(&self) -> crate::laws::answer::Verdict {
        crate::laws::answer::Verdict::of_mode(
            self.mode,
            self.verification.as_ref().map(|v| v.passed),
            self.certified,
        )
    }
    fn reasons(&self) -> Vec<String> {
        self.reasons.clone()
    }
    fn conditions(&self) -> &[crate::laws::report::Condition] {
        &self.conditions
    }
    fn gains_json(&self) -> Option<serde_json::Value> {
        self.gains
            .as_ref()
            .and_then(|g| serde_json::to_value(g).ok())
    }
    fn bounds_detail(&self) -> Option<&crate::robot::BoundsDetail> {
        self.bounds.detail.as_ref()
    }
    fn text(&self) -> String {
        text(self)
    }
}

impl crate::laws::answer::Solve for TaskSpaceProblem {
    fn solve(
        &self,
        limit: &WorkLimit,
    ) -> Result<Box<dyn crate::laws::answer::Answer>, crate::error::InvalidInput> {
        Ok(Box::new(answer(self, limit)))
    }
}
