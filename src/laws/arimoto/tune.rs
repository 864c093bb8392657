//! Tuning PD and PID with gravity compensation on a model (issue #12): per-joint gains
//! shaped by the arm, a search over two free parameters, every candidate certified by
//! Arimoto–Miyazaki's conditions and verified by simulation.
//!
//! # Shaping (a per-joint pole placement, as in Bestaoui's decentralised design)
//! Each joint i is treated as a double integrator of inertia mᵢ = the largest Mᵢᵢ(q)
//! at the start, the target and the corners of the box they span (at every payload
//! end). A bandwidth ω and a damping ratio ζ give
//!
//! ```text
//! ωᵢ = min(ω, ω_cap,i),  K_P,i = mᵢωᵢ²,  K_D,i = 2ζmᵢωᵢ,  (PID) K_I,i = K_P,iωᵢ/γ
//! ```
//!
//! with the closed-loop poles of mᵢs² + K_D,is + K_P,i (and a slow integral pole
//! about ωᵢ/γ). The cap keeps the torque of the step within the limit: from rest the
//! PD term is largest at t = 0 for a well-damped joint, so ω_cap,i =
//! √(hᵢ/(mᵢ|Δᵢ|)) with the headroom hᵢ = η·u_max,i − max|gᵢ(q)| over the box of the
//! motion (η = `torque_headroom`), and Δᵢ = q_d,i − q0,i. A joint whose gravity
//! torque alone uses the headroom cannot be tuned (the result says so).
//!
//! PID must also meet (32)–(34) (see the module doc of [`super`]), which shaping
//! alone does not give; the candidate is repaired, in this order, and then
//! certified as it stands:
//! 1. A > R₀: K_D,i ≥ (1 + margin)·λ_max{M} on every joint;
//! 2. the region of attraction r = π√(c(α)/λ_M{B}) must exceed ‖q0 − q_d‖, and
//!    c(α) ≤ λ_m{B}: the largest K_P are lowered to at most
//!    λ_m{B}·(π/((1 + margin)‖Δ‖))²·½ (and their K_D re-shaped);
//! 3. B > A + 2α⁻¹C: K_I,i ≤ ½·α_hi·(K_P,i − K_D,i)/(1 + margin).
//!
//! # Search
//! A grid of ω (geometric, up to the largest cap) × ζ, then argmin's Nelder–Mead on
//! (ln ω, ζ) from the best candidate. Each candidate's certificate is computed by
//! [`super::pid_certificate`] / [`super::pd_certificate`], never assumed, and the
//! closed loop is simulated on the model at each payload end: by DOPRI5 at rtol 1e-6,
//! or, when the candidate's fastest pole would hold DOPRI5 at its stability limit
//! (more than [`STIFF_STEPS`] steps), by ode23s at rtol 1e-7
//! (`sim::Method::Rosenbrock23`, issue #30: the wrists of a 7-joint arm under their
//! K_D make the loop stiff, and DOPRI5 took 1.6e-4 s steps; `examples/stiff_sim.rs`
//! compares the two). A candidate is
//! admissible when it is certified, every joint settles within `settle_within`,
//! the overshoot of each joint is at most `max_overshoot` of its step and the torque
//! stays within the headroom η·u_max (`torque_headroom`, 0.9; to half a percent of u_max, [`HEADROOM_SLACK`]), the same η the gains'
//! caps are shaped with. The chosen one has the least simulated index I (35) among the
//! admissible; the report lists every candidate and marks the Pareto front of
//! (certificate margin, index).

use std::sync::Arc;
use std::time::Duration;

use super::{GravityCompensatedGains, Pd, Pid, alpha_upper};
use crate::bounds::RobotBounds;
use crate::gains::min_entry;
use crate::laws::report::StabilityReport;
use crate::laws::{Gains, LawName};
use crate::model::Model;
use crate::model::dynamics::{gravity_torque, mass_matrix};
use crate::sim::{Method, SimProblem, Status, simulate};
use crate::work::WorkLimit;

/// The tuner's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct GravityTuneSettings {
    /// `pd_gravity_compensation` or `pid_gravity_compensation`.
    pub law: LawName,
    /// Every joint must settle (2 % band, [`crate::sim::settle_band`]) within this, s.
    /// Default 3 s; each candidate runs to `run_t_final`.
    pub settle_within: f64,
    /// The largest overshoot of a joint, as a fraction of its step. Default 0.05.
    pub max_overshoot: f64,
    /// η: the fraction of u_max the shaping lets gravity plus the step's PD torque
    /// use at the start. Default 0.9 (typical 0.7–0.95).
    pub torque_headroom: f64,
    /// The relative margin the PID repairs aim for (A ≥ (1 + margin)λ_max{M}, ...).
    /// Default 0.1.
    pub margin: f64,
    /// γ of K_I = K_P·ω/γ (PID): the integral pole sits about γ times slower than
    /// the joint's bandwidth. Default 5.
    pub integral_ratio: f64,
    /// The most closed-loop simulations the search may run (each payload end is
    /// one). Default 60.
    pub max_simulations: usize,
    /// How long each candidate's runs are, s: the verification's `t_final` when the
    /// request has one (`contract` sets it), so that a candidate's settling reads as
    /// its verification's does (review of issue #28: a joint that left the band
    /// after settle_within + 1 s read as settled); `None`: settle_within + 1.
    pub run_t_final: Option<f64>,
    /// Each candidate simulation's own time budget: a guard against a runaway run,
    /// far above what a candidate of the contract's sizes takes. Default 30 s (not
    /// in the contract); a run it stops is named in the tuning report's `clock_cut`.
    pub candidate_time_limit: Duration,
}

impl GravityTuneSettings {
    pub fn new(law: LawName) -> Self {
        Self {
            law,
            settle_within: 3.0,
            max_overshoot: 0.05,
            torque_headroom: 0.9,
            margin: 0.1,
            integral_ratio: 5.0,
            max_simulations: 60,
            run_t_final: None,
            candidate_time_limit: Duration::from_secs(30),
        }
    }
}

/// Design margins of the sweep after the search, as factors on 1 + margin: the
/// best gains' PID repairs (K_D floor, K_P spread, K_I ceiling) remade with
/// 1 + μ = (1 + margin)·factor.
pub const MARGIN_SWEEP: [f64; 3] = [1.25, 1.6, 2.2];

/// What the tuner works on: the controller's model, the plants to verify on (one
/// per payload end), the certificate's bounds and the task.
#[derive(Debug, Clone, Copy)]
pub struct GravityTuneTask<'a> {
    /// The disturbance the PID's certificate covers (the payload range among it).
    pub disturbance: Option<&'a super::disturbance::Disturbance>,
    /// The joints' DC motors (Sec. 3): certified on A + G, simulated with them.
    pub motors: Option<&'a super::motors::Motors>,
    /// The controller's model (its gravity is compensated).
    pub controller_model: &'a Model,
    /// The simulated arms: the payload range's ends (or the nominal arm).
    pub plants: &'a [Model],
    pub bounds: &'a RobotBounds,
    pub q_d: &'a [f64],
    pub q0: &'a [f64],
    /// N m per joint.
    pub u_max: &'a [f64],
    /// τ of the index I = I₁ + τ²I₂ (35), s.
    pub tau: f64,
    /// The certified payload range, kg (its ends are the `plants`).
    pub payload_range: [f64; 2],
    /// The plants' joint friction (issue #27): simulated, and the certificate's
    /// ([`crate::laws::Task::friction`]); `None`: none.
    pub friction: Option<&'a crate::sim::friction::Friction>,
    /// The robot's model and bounds detail, when the tune is on a model: each
    /// candidate's certificate then checks what `check` checks of it on the model
    /// (the start torque ĝ(q0) − B(q0 − q_d), a PD's rest torque over its rest box
    /// under Coulomb friction). Review of issue #27: without it the tuner certified
    /// PD gains under Coulomb friction that `check` refused.
    pub model: Option<&'a crate::robot::ModelContext>,
    /// The controller's update interval 1/controller_rate, s, when the request gives
    /// one (issue #31): each candidate's certificate then carries the sampled-data
    /// condition (`sampled.period_within_certified`, so that only gains certified at
    /// the rate are admissible and the search refines toward them); the candidates'
    /// runs stay in continuous time (see `verify`); `None`: continuous time.
    pub controller_period: Option<f64>,
}

/// One candidate: its free parameters, gains, certificate and simulated figures.
#[derive(Debug, Clone)]
pub struct GravityCandidate {
    /// ω, rad/s, and ζ.
    pub bandwidth: f64,
    pub damping_ratio: f64,
    /// The margin the PID repairs were made with (≥ the requested one; see
    /// [`MARGIN_SWEEP`]), relative.
    pub design_margin: f64,
    pub gains: GravityCompensatedGains,
    pub certificate: StabilityReport,
    /// The certificate's smallest relative margin, min over conditions of
    /// (lhs − rhs)/max(|lhs|, |rhs|) (−∞ when one fails; see [`relative_margin`]):
    /// repairs made with a design margin μ give μ/(1 + μ) on the binding condition
    /// (0.0909 for the default 0.1); a condition with rhs 0 gives 1.
    pub margin: f64,
    /// Worst over the payload ends: the index I (35), the last settling time of any
    /// joint (None: a joint did not settle), the largest overshoot / step, and the
    /// largest peak torque / u_max.
    pub index: f64,
    pub settling_time: Option<f64>,
    pub overshoot_ratio: f64,
    pub torque_ratio: f64,
    /// The joint of `torque_ratio`.
    pub torque_joint: usize,
    /// Every simulation ran to its end (none diverged or ran out of budget).
    pub simulated: bool,
    /// Every condition of the law holds (the margin is built into the gains by the
    /// repairs, not checked again here) and the simulations meet
    /// the aims (settled within `settle_within`, overshoot, torque): admissible but
    /// for what blocks the certificate of every candidate alike (a payload range,
    /// sampled bounds, the joint-limits domain).
    pub meets_aims: bool,
    /// `meets_aims` and certified.
    pub admissible: bool,
    /// On the motion's first box (issue #28): every law condition holds but the
    /// sublevel set's fit (`arimoto.sublevel_set_in_region`), which a box of the
    /// candidate's own may give (`commands` proves one for the best of them).
    pub region_pending: bool,
    /// On the Pareto front of (margin ↑, index ↓) among the admissible.
    pub pareto: bool,
    /// Its simulation was stopped by its own time budget (the machine's speed may
    /// have decided its figures): the run's sentence.
    pub clock_cut: Option<String>,
}

/// The tuner's result: every candidate, the chosen one, and why nothing was chosen.
#[derive(Debug, Clone)]
pub struct GravityTuneResult {
    pub candidates: Vec<GravityCandidate>,
    /// Index into `candidates`: the admissible one with the least index.
    pub chosen: Option<usize>,
    /// When none is admissible: the candidate that meets the aims with the least
    /// index, offered uncertified (its certificate says what blocks it).
    pub proposed: Option<usize>,
    /// Per joint: the bandwidth cap from its torque limit, rad/s (∞ for a zero step).
    pub bandwidth_caps: Vec<f64>,
    /// Per joint: the largest |gᵢ(q)| found over the motion's box (its corners and
    /// 64 interior points, every plant), N m: sampled, not a bound.
    pub gravity_torque_max: Vec<f64>,
    pub notes: Vec<String>,
    /// When none is admissible: the closest candidate and what it misses, in the
    /// aims' units (the caller adds it to its notes unless something else, a motion
    /// box of a candidate's own, certifies one).
    pub failure_summary: Option<String>,
}

/// The certificate's smallest relative margin: minᵢ marginᵢ / max(|rhsᵢ|, |lhsᵢ|)
/// over its conditions (in (−∞, 1]; positive exactly when every condition holds).
pub fn relative_margin(report: &StabilityReport) -> f64 {
    report
        .conditions
        .iter()
        .map(|c| {
            let scale = c.lhs.abs().max(c.rhs.abs());
            if !c.margin.is_finite() {
                f64::NEG_INFINITY
            } else if scale > 0.0 {
                c.margin / scale
            } else {
                0.0
            }
        })
        .fold(f64::INFINITY, f64::min)
}

/// Per joint, the inertia estimate mᵢ and the gravity torque's largest magnitude
/// over the motion's box (its corners and 64 interior points, every plant).
fn joint_estimates(task: &GravityTuneTask<'_>) -> (Vec<f64>, Vec<f64>) {
    let n = task.q_d.len();
    let lo: Vec<f64> = (0..n).map(|i| task.q0[i].min(task.q_d[i])).collect();
    let hi: Vec<f64> = (0..n).map(|i| task.q0[i].max(task.q_d[i])).collect();
    let mut points: Vec<Vec<f64>> = vec![task.q0.to_vec(), task.q_d.to_vec()];
    // Corners (at most 2⁷) and a Kronecker sequence inside the box.
    let corners = 1usize << n.min(7);
    for mask in 0..corners {
        points.push(
            (0..n)
                .map(|i| if (mask >> i) & 1 == 1 { hi[i] } else { lo[i] })
                .collect(),
        );
    }
    for k in 1..=64u32 {
        points.push(
            (0..n)
                .map(|i| {
                    let alpha = ((i + 2) as f64).sqrt().fract();
                    let s = (f64::from(k) * alpha).fract();
                    lo[i] + s * (hi[i] - lo[i])
                })
                .collect(),
        );
    }
    let mut inertia = vec![0.0f64; n];
    let mut gravity = vec![0.0f64; n];
    for plant in task
        .plants
        .iter()
        .chain(std::iter::once(task.controller_model))
    {
        for q in &points {
            let m = mass_matrix(plant, q);
            let g = gravity_torque(plant, q);
            for i in 0..n {
                inertia[i] = inertia[i].max(m[(i, i)]);
                gravity[i] = gravity[i].max(g[i].abs());
            }
        }
    }
    (inertia, gravity)
}

/// The shaped (and, for PID, repaired) gains of one (ω, ζ). The shaping and the
/// repairs are of the loop's damping; through DC motors (Sec. 3) the loop's damping
/// is A + G (45), so the controller's A is the designed damping less the motors'
/// ζ (at least 0; where ζ alone exceeds the design, the loop has ζ and the repairs
/// use it).
fn shape(
    task: &GravityTuneTask<'_>,
    settings: &GravityTuneSettings,
    inertia: &[f64],
    caps: &[f64],
    bandwidth: f64,
    damping_ratio: f64,
    design_margin: f64,
) -> GravityCompensatedGains {
    let zeta = task
        .motors
        .map_or_else(|| vec![0.0; inertia.len()], |m| m.back_emf_damping());
    // The loop's gains → the controller's: A = loop damping − ζ.
    let controller = |mut g: GravityCompensatedGains| {
        for (a, z) in g.kd.iter_mut().zip(&zeta) {
            *a = (*a - z).max(0.0);
        }
        g
    };
    let n = inertia.len();
    let omega: Vec<f64> = (0..n).map(|i| bandwidth.min(caps[i])).collect();
    let mut kp: Vec<f64> = (0..n).map(|i| inertia[i] * omega[i] * omega[i]).collect();
    let mut kd: Vec<f64> = (0..n)
        .map(|i| (2.0 * damping_ratio * inertia[i] * omega[i]).max(zeta[i]))
        .collect();
    if settings.law != LawName::PidGravityCompensation {
        return controller(GravityCompensatedGains {
            kp,
            kd,
            ki: vec![0.0; n],
        });
    }
    let lambda_max = task.bounds.mass_matrix_max_eigenvalue();
    let k_m = task
        .bounds
        .inertia_derivative_bound()
        .unwrap_or(f64::INFINITY);
    let grow = 1.0 + design_margin;
    // 2. The region of attraction: λ_M{B} within a factor of λ_m{B}.
    let step = crate::gains::distance(task.q_d, task.q0);
    if step > 0.0 {
        let spread = 0.5 * (std::f64::consts::PI / (grow * step)).powi(2);
        let ceiling = min_entry(&kp) * spread.max(1.0);
        for i in 0..n {
            if kp[i] > ceiling {
                kp[i] = ceiling;
                kd[i] = (2.0 * damping_ratio * (kp[i] * inertia[i]).sqrt()).max(zeta[i]);
            }
        }
    }
    // 1. A > R₀ = λ_max{M}·I.
    for d in &mut kd {
        *d = d.max(grow * lambda_max);
    }
    // 3. B > A + 2α⁻¹C.
    let alpha_hi = alpha_upper(&kd, lambda_max, k_m);
    let ki: Vec<f64> = (0..n)
        .map(|i| {
            let shaped = kp[i] * omega[i] / settings.integral_ratio;
            let allowed = 0.5 * alpha_hi * (kp[i] - kd[i]) / grow;
            shaped.min(allowed).max(0.0)
        })
        .collect();
    controller(GravityCompensatedGains { kp, kd, ki })
}

/// The law's certificate of `gains`, as [`crate::laws::Controller::certificate`]
/// gives it (its conditions, and `bounds.k_m_missing` for a PID without k_m), with
/// the payload range blocked as inexact compensation; the law-neutral conditions are
/// the caller's, as for every law.
fn certificate(
    task: &GravityTuneTask<'_>,
    law: LawName,
    gains: &GravityCompensatedGains,
    margin: f64,
) -> StabilityReport {
    let law_task = crate::laws::Task {
        bounds: task.bounds,
        model: task.model,
        q_d: Some(task.q_d),
        q0: task.q0,
        tau: task.tau,
        u_max: Some(task.u_max),
        required_margin: margin,
        disturbance: task.disturbance,
        motors: task.motors,
        friction: task.friction,
        controller_period: task.controller_period,
    };
    let law_controller = controller(law, gains);
    let mut report = law_controller.certificate(&law_task);
    // The PID's certificate covers a payload range its disturbance bounds; PD's
    // cannot (an offset).
    let covered = law == LawName::PidGravityCompensation
        && task.disturbance.is_some_and(|d| d.covers_payload_range);
    if !covered {
        super::block_inexact_compensation(&mut report, Some(task.payload_range));
    }
    // At a controller rate, the sampled-data condition decides admissibility too
    // (the caller recomputes it on the chosen gains' full certificate).
    if task.controller_period.is_some() {
        law_controller.complete(&mut report, &law_task);
    }
    report
}

/// The law's controller for `gains` (PD when `law` is not the PID).
pub fn controller(law: LawName, gains: &GravityCompensatedGains) -> Gains {
    if law == LawName::PidGravityCompensation {
        Arc::new(Pid(gains.clone()))
    } else {
        Arc::new(Pd(gains.clone()))
    }
}

/// Simulates `gains` on every plant; the worst figures over them.
/// The tuner's objective for a candidate that misses an aim starts here (above any
/// admissible candidate's index, which is a few units at most)...
const MISSED_AIMS: f64 = 1e3;
/// ...and grows by this per unit of aim missed (relative lateness, 10× the excess
/// overshoot, the excess torque ratio, 1 for failing conditions).
const MISSED_AIMS_SLOPE: f64 = 1e2;

fn verify(
    task: &GravityTuneTask<'_>,
    settings: &GravityTuneSettings,
    law: LawName,
    gains: &GravityCompensatedGains,
    limit: &WorkLimit,
) -> Verified {
    let n = task.q_d.len();
    let controller = controller(law, gains);
    let mut index = 0.0f64;
    let mut settle: Option<f64> = Some(0.0);
    let mut overshoot = 0.0f64;
    let mut torque = 0.0f64;
    let mut torque_joint = 0usize;
    let mut complete = true;
    let mut clock_cut = None;
    for plant in task.plants {
        let problem = SimProblem {
            plant: plant.clone(),
            closed_form: None,
            controller_model: task.controller_model.clone(),
            law: Arc::clone(&controller) as crate::sim::LoopGains,
            saturation: controller.saturation(),
            q_d: task.q_d.to_vec(),
            q0: task.q0.to_vec(),
            tau: task.tau,
            u_max: Some(task.u_max.to_vec()),
            viscous: task
                .friction
                .map_or_else(|| vec![0.0; n], |f| f.viscous.clone()),
            coulomb: task
                .friction
                .map_or_else(|| vec![0.0; n], |f| f.coulomb.clone()),
            bias: task
                .disturbance
                .map_or_else(Vec::new, |d| d.plant_bias.clone()),
            motors: task.motors.map(|m| {
                m.lag(
                    crate::model::dynamics::gravity_torque(task.controller_model, task.q0)
                        .as_slice(),
                )
            }),
            // Continuous time even at a controller rate: a certified period is far
            // below the loop's time constants, and holding at it would cost a step
            // per update (54 s for a Pelican tune at 50 kHz); the chosen gains'
            // verification holds the torque at the rate (`commands`).
            controller_rate: None,
            t_final: settings.run_t_final.unwrap_or(settings.settle_within + 1.0),
            method: Method::Dopri5 {
                rtol: 1e-6,
                atol: 1e-8,
            },
            samples: 200,
            performance_bound: None,
            alpha: None,
            max_steps: 2_000_000,
            time_limit: settings.candidate_time_limit,
            limit: limit.clone(),
        };
        let problem = stiff_or_not(problem);
        let Ok(report) = simulate(&problem) else {
            return Verified {
                index: f64::INFINITY,
                settle: None,
                overshoot: f64::INFINITY,
                torque: f64::INFINITY,
                torque_joint: 0,
                complete: false,
                clock_cut: None,
            };
        };
        complete &= matches!(report.status, Status::Settled | Status::NotSettled);
        clock_cut = clock_cut.or(report.budget_cut.clone());
        let m = &report.metrics;
        index = index.max(if m.index.is_finite() {
            m.index
        } else {
            f64::INFINITY
        });
        settle = match (
            settle,
            m.settling_time
                .iter()
                .try_fold(0.0f64, |a, t| t.map(|t| a.max(t))),
        ) {
            (Some(a), Some(b)) if report.status == Status::Settled => Some(a.max(b)),
            _ => None,
        };
        for i in 0..n {
            let step = (task.q_d[i] - task.q0[i]).abs();
            if step > 0.0 {
                overshoot = overshoot.max(m.overshoot[i].max(0.0) / step);
            }
            if task.u_max[i] > 0.0 && m.peak_torque[i] / task.u_max[i] > torque {
                torque = m.peak_torque[i] / task.u_max[i];
                torque_joint = i;
            }
        }
    }
    Verified {
        index,
        settle,
        overshoot,
        torque,
        torque_joint,
        complete,
        clock_cut,
    }
}

/// What a candidate's runs did, worst over the payload ends.
struct Verified {
    index: f64,
    settle: Option<f64>,
    overshoot: f64,
    /// The largest peak torque / u_max, and on which joint.
    torque: f64,
    torque_joint: usize,
    complete: bool,
    /// A run's own time budget stopped it (`SimulationReport::budget_cut`).
    clock_cut: Option<String>,
}

/// DOPRI5's stability boundary on the negative real axis, |hλ| ≈ 3.3 (Hairer–Wanner
/// I, Fig. II.5.3): past it the step is held by the fastest pole, not by accuracy.
const DOPRI5_STABILITY: f64 = 3.3;

/// Steps a candidate's run would take at DOPRI5's stability limit above which it is
/// integrated by ode23s instead (issue #30). Measured (release, 2026-12-24): ode23s
/// at rtol 1e-7 takes ~1 500–1 750 accuracy-bound steps on a 4 s run of a 7-joint
/// arm at ~16 µs each, DOPRI5 ~9 µs a step: ode23s wins past ~3 000 stability-bound
/// steps (the xArm7's wrist: 34 000; 312 → 28 ms), and loses below (the Panda PD of
/// tests/gravity_tuning.rs, poles ~370 1/s: 450 steps, where ode23s took 43 ms a
/// run); twice that break-even, so that only a clearly stiff loop switches.
const STIFF_STEPS: f64 = 6000.0;

/// The candidate's run as given (DOPRI5 at rtol 1e-6), or on ode23s at rtol 1e-7
/// when its fastest pole would hold DOPRI5 at its stability limit for more than
/// [`STIFF_STEPS`] steps (`sim::fastest_pole`, from the gains and the model at q0
/// and q_d: a function of the request, so the same request takes the same path).
fn stiff_or_not(problem: SimProblem) -> SimProblem {
    let pole = crate::sim::fastest_pole(&problem);
    if problem.t_final * pole / DOPRI5_STABILITY > STIFF_STEPS {
        SimProblem {
            method: Method::Rosenbrock23 {
                rtol: 1e-7,
                atol: 1e-9,
            },
            ..problem
        }
    } else {
        problem
    }
}

/// The simulated aims alone: the runs completed, every joint settled within
/// `settle_within`, the overshoot within `max_overshoot` and the torque within the
/// headroom (to [`HEADROOM_SLACK`] of u_max, never past it).
fn simulated_aims(
    settings: &GravityTuneSettings,
    simulated: bool,
    settling_time: Option<f64>,
    overshoot_ratio: f64,
    torque_ratio: f64,
) -> bool {
    simulated
        && settling_time.is_some_and(|t| t <= settings.settle_within)
        && overshoot_ratio <= settings.max_overshoot
        && torque_ratio <= (settings.torque_headroom + HEADROOM_SLACK).min(1.0)
}

impl GravityCandidate {
    /// Whether its runs met every simulated aim of `settings`, whatever its
    /// certificate (`meets_aims` also needs the law's conditions to hold).
    pub fn meets_simulated_aims(&self, settings: &GravityTuneSettings) -> bool {
        simulated_aims(
            settings,
            self.simulated,
            self.settling_time,
            self.overshoot_ratio,
            self.torque_ratio,
        )
    }
}

/// Tunes the gravity-compensated law of `settings` for `task` (module doc).
pub fn tune(
    task: &GravityTuneTask<'_>,
    settings: &GravityTuneSettings,
    limit: &WorkLimit,
) -> GravityTuneResult {
    let n = task.q_d.len();
    let law = settings.law;
    let mut notes = Vec::new();
    let (inertia, gravity) = joint_estimates(task);
    let mut caps = vec![f64::INFINITY; n];
    let mut blocked = false;
    for i in 0..n {
        let headroom = settings.torque_headroom * task.u_max[i] - gravity[i];
        let step = (task.q_d[i] - task.q0[i]).abs();
        if headroom <= 0.0 {
            notes.push(format!(
                "joint {i}: gravity needs up to {:.3} N m on this motion, more than {:.0} % of its limit {:.3} N m: it cannot be tuned within the limit",
                gravity[i],
                100.0 * settings.torque_headroom,
                task.u_max[i]
            ));
            blocked = true;
        } else if step > 0.0 && inertia[i] > 0.0 {
            caps[i] = (headroom / (inertia[i] * step)).sqrt();
        }
    }
    let mut result = GravityTuneResult {
        candidates: Vec::new(),
        chosen: None,
        proposed: None,
        bandwidth_caps: caps.clone(),
        gravity_torque_max: gravity.clone(),
        notes,
        failure_summary: None,
    };
    if blocked || inertia.iter().any(|m| !(m.is_finite() && *m > 0.0)) {
        return result;
    }
    let top = caps
        .iter()
        .copied()
        .filter(|c| c.is_finite())
        .fold(0.0f64, f64::max)
        .clamp(1.0, 200.0);
    let on_region = task
        .model
        .is_some_and(|m| m.detail.domain_kind == crate::model::bounds::BoundsDomain::Motion);
    // One candidate, assessed without touching the result: its entry and the
    // search's cost of it. Pure, so the grid and the sweep assess theirs in
    // parallel and push them in order (the same candidates, costs and choice as
    // one at a time).
    let assess = |omega: f64, zeta: f64, design: f64| -> (GravityCandidate, f64) {
        let gains = shape(task, settings, &inertia, &caps, omega, zeta, design);
        let certificate = certificate(task, law, &gains, settings.margin);
        let margin = if certificate.conditions_hold {
            relative_margin(&certificate)
        } else {
            f64::NEG_INFINITY
        };
        let Verified {
            index,
            settle: settling_time,
            overshoot: overshoot_ratio,
            torque: torque_ratio,
            torque_joint,
            complete: simulated,
            clock_cut,
        } = verify(task, settings, law, &gains, limit);
        // The torque aim is the headroom the request gives, not u_max itself (issue
        // #28: a chosen candidate at 0.99993 of u_max was certified on one run and
        // over the limit on the next).
        let sim_aims = simulated_aims(
            settings,
            simulated,
            settling_time,
            overshoot_ratio,
            torque_ratio,
        );
        let meets_aims = certificate.conditions_hold && sim_aims;
        // Only the fit fails (at a controller rate the sampled-data condition fails
        // with it, the claim needing the continuous conditions first): a box of the
        // candidate's own may certify it (`commands`, which re-checks the rate there).
        let region_pending = on_region
            && !certificate.conditions_hold
            && certificate.conditions.iter().all(|c| {
                c.holds
                    || c.id == "arimoto.sublevel_set_in_region"
                    || c.id == "sampled.period_within_certified"
            })
            && certificate
                .conditions
                .iter()
                .any(|c| !c.holds && c.id == "arimoto.sublevel_set_in_region");
        let admissible = meets_aims && certificate.certified;
        let certificate_holds = certificate.conditions_hold;
        let candidate = GravityCandidate {
            bandwidth: omega,
            damping_ratio: zeta,
            design_margin: design,
            gains,
            certificate,
            margin,
            index,
            settling_time,
            overshoot_ratio,
            torque_ratio,
            torque_joint,
            simulated,
            meets_aims,
            admissible,
            region_pending,
            pareto: false,
            clock_cut,
        };
        // The search's objective: the index, penalised when the aims are not met
        // (a blocker common to every candidate does not steer the search) by how far
        // they are missed, so that the search moves toward meeting them. (It was
        // index.max(1)·1e3 + overshoot + torque: flat in the index below 1 and blind
        // to the settling time, it walked a probe's Pelican from a grid point that
        // settled in 3.24 s of 3 down to slow gains that never settled.)
        let cost = if meets_aims || (region_pending && sim_aims) {
            index
        } else {
            let missed = missed_aims(
                settling_time,
                overshoot_ratio,
                torque_ratio,
                certificate_holds,
                settings,
            );
            MISSED_AIMS + MISSED_AIMS_SLOPE * missed + index
        };
        (candidate, cost)
    };
    let evaluate = |omega: f64, zeta: f64, design: f64, result: &mut GravityTuneResult| -> f64 {
        let (candidate, cost) = assess(omega, zeta, design);
        result.candidates.push(candidate);
        cost
    };
    // A batch of candidates assessed on the rayon pool, pushed in the batch's order;
    // their costs in that order.
    let evaluate_all = |points: &[(f64, f64, f64)], result: &mut GravityTuneResult| -> Vec<f64> {
        use rayon::prelude::*;
        let assessed: Vec<(GravityCandidate, f64)> = points
            .par_iter()
            .map(|&(omega, zeta, design)| assess(omega, zeta, design))
            .collect();
        assessed
            .into_iter()
            .map(|(candidate, cost)| {
                result.candidates.push(candidate);
                cost
            })
            .collect()
    };
    let runs_per = task.plants.len().max(1);
    // At least one candidate, whatever the simulation budget.
    let budget = (settings.max_simulations / runs_per).max(1);
    let zetas = [0.9, 1.1, 1.4];
    let omegas: Vec<f64> = (0..5).map(|k| top * 0.5f64.powi(4 - k)).collect();
    let mut best: Option<(f64, f64, f64)> = None;
    let grid: Vec<(f64, f64, f64)> = omegas
        .iter()
        .flat_map(|&omega| {
            zetas
                .iter()
                .map(move |&zeta| (omega, zeta, settings.margin))
        })
        .take(budget.saturating_sub(result.candidates.len()))
        .collect();
    if !stopped(limit) {
        let costs = evaluate_all(&grid, &mut result);
        for (&(omega, zeta, _), cost) in grid.iter().zip(costs) {
            if best.is_none_or(|b| cost < b.0) {
                best = Some((cost, omega, zeta));
            }
        }
    }
    // The margin sweep (PID) comes last; Nelder–Mead leaves room for it.
    let sweep = if law == LawName::PidGravityCompensation {
        MARGIN_SWEEP.len()
    } else {
        0
    };
    let search_budget = budget.saturating_sub(sweep).max(result.candidates.len());
    // Nelder–Mead on (ln ω, ζ) from the best grid point, within the budget.
    if let Some((_, omega, zeta)) = best {
        let budget = search_budget;
        let left = budget.saturating_sub(result.candidates.len());
        if left > 2 {
            let cell = std::cell::RefCell::new(&mut result);
            let objective = |p: &[f64]| -> f64 {
                let mut r = cell.borrow_mut();
                if r.candidates.len() >= budget || stopped(limit) {
                    return f64::NEG_INFINITY;
                }
                let omega = p[0].exp().clamp(0.1, 2.0 * top);
                let zeta = p[1].clamp(0.5, 3.0);
                -evaluate(omega, zeta, settings.margin, &mut r)
            };
            let _ = crate::optim::local_maximise(&objective, &[omega.ln(), zeta], 0.3, left as u64);
        }
    }
    // What more margin costs: the best (ω, ζ) so far, its PID repairs made with
    // larger margins, so that the front of margin against index has more than the
    // one point every repair pins at the requested margin.
    let best_so_far = result
        .candidates
        .iter()
        .filter(|c| c.meets_aims)
        .min_by(|a, b| a.index.total_cmp(&b.index))
        .map(|c| (c.bandwidth, c.damping_ratio));
    if sweep > 0
        && let Some((omega, zeta)) = best_so_far
    {
        let points: Vec<(f64, f64, f64)> = MARGIN_SWEEP
            .iter()
            .map(|factor| (omega, zeta, (1.0 + settings.margin) * factor - 1.0))
            .take(budget.saturating_sub(result.candidates.len()))
            .collect();
        if !stopped(limit) {
            evaluate_all(&points, &mut result);
        }
    }
    mark_pareto(&mut result.candidates);
    result.chosen = least_index(&result.candidates, |_, c| c.admissible);
    if result.chosen.is_none() {
        result.proposed = least_index(&result.candidates, |_, c| c.meets_aims);
        result.failure_summary = Some(summarise_failure(&result.candidates, settings, task));
    }
    result
}

/// The candidate with the least index among those `keep` keeps (given each one's
/// position and itself).
pub fn least_index(
    candidates: &[GravityCandidate],
    keep: impl Fn(usize, &GravityCandidate) -> bool,
) -> Option<usize> {
    candidates
        .iter()
        .enumerate()
        .filter(|(i, c)| keep(*i, c))
        .min_by(|a, b| a.1.index.total_cmp(&b.1.index))
        .map(|(i, _)| i)
}

/// Marks the admissible candidates no other admissible one beats on both margin
/// (higher) and index (lower); of candidates equal on both, only the first.
fn mark_pareto(candidates: &mut [GravityCandidate]) {
    let front: Vec<bool> = candidates
        .iter()
        .enumerate()
        .map(|(i, c)| {
            c.admissible
                && !candidates.iter().enumerate().any(|(j, o)| {
                    let equal = o.margin == c.margin && o.index == c.index;
                    o.admissible && o.margin >= c.margin && o.index <= c.index && (!equal || j < i)
                })
        })
        .collect();
    for (c, f) in candidates.iter_mut().zip(front) {
        c.pareto = f;
    }
}

/// How far past the headroom η·u_max a candidate's simulated peak torque may go,
/// as a fraction of u_max: the caps shape the gains so that the step's torque
/// peaks at η·u_max, which the simulated peak meets only to within its integration
/// and sampling (a few 1e-4 on the Panda). Half a percent of u_max, and never past
/// u_max itself (η + slack is capped at 1): a peak at 0.917 of u_max under η = 0.9
/// is not within it.
const HEADROOM_SLACK: f64 = 0.005;

/// How far a candidate misses the aims, in units of each aim: relative lateness
/// (1 + 1/settle_within when it never settled within its run), 10× the excess
/// overshoot, the excess torque over the headroom, 1 for failing conditions. The
/// search's penalty and the failure summary's "closest".
fn missed_aims(
    settling_time: Option<f64>,
    overshoot_ratio: f64,
    torque_ratio: f64,
    certificate_holds: bool,
    settings: &GravityTuneSettings,
) -> f64 {
    let late = match settling_time {
        Some(t) => ((t - settings.settle_within) / settings.settle_within).max(0.0),
        None => 1.0 + 1.0 / settings.settle_within,
    };
    late + 10.0 * (overshoot_ratio - settings.max_overshoot).max(0.0)
        + (torque_ratio - settings.torque_headroom).max(0.0)
        + if certificate_holds { 0.0 } else { 1.0 }
}

/// Why no candidate was admissible: the counts, then the closest candidate (least
/// [`missed_aims`]), every figure its own (issue #28: the summary's least overshoot
/// and least torque came from different candidates), with what it misses in the
/// aim's unit (s, rad, N m) and the failing conditions of its certificate.
fn summarise_failure(
    candidates: &[GravityCandidate],
    settings: &GravityTuneSettings,
    task: &GravityTuneTask<'_>,
) -> String {
    let Some(closest) = candidates.iter().min_by(|a, b| {
        let score = |c: &GravityCandidate| {
            missed_aims(
                c.settling_time,
                c.overshoot_ratio,
                c.torque_ratio,
                c.certificate.conditions_hold,
                settings,
            )
        };
        score(a).total_cmp(&score(b))
    }) else {
        return "no candidate was evaluated (the work limit ran out first)".to_string();
    };
    let certified = candidates
        .iter()
        .filter(|c| c.certificate.certified)
        .count();
    let settled = candidates
        .iter()
        .filter(|c| c.settling_time.is_some_and(|t| t <= settings.settle_within))
        .count();
    let names = task.controller_model.joint_names();
    let name = |i: usize| {
        names
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("joint {i}"))
    };
    let mut misses = Vec::new();
    match closest.settling_time {
        Some(t) if t > settings.settle_within => misses.push(format!(
            "settles in {t:.3} s, {:.3} s beyond settle_within {} s",
            t - settings.settle_within,
            settings.settle_within
        )),
        Some(_) => {}
        None => misses.push(format!(
            "does not settle within its {} s run",
            settings.run_t_final.unwrap_or(settings.settle_within + 1.0)
        )),
    }
    if closest.overshoot_ratio > settings.max_overshoot {
        let step = task
            .q_d
            .iter()
            .zip(task.q0)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f64, f64::max);
        misses.push(format!(
            "overshoots {:.1} % of its step, {:.1} points over max_overshoot {:.1} % (about {:.4} rad on the largest step, {:.4} rad)",
            100.0 * closest.overshoot_ratio,
            100.0 * (closest.overshoot_ratio - settings.max_overshoot),
            100.0 * settings.max_overshoot,
            (closest.overshoot_ratio - settings.max_overshoot) * step,
            step
        ));
    }
    if closest.torque_ratio > (settings.torque_headroom + HEADROOM_SLACK).min(1.0) {
        let j = closest.torque_joint;
        let u = task.u_max.get(j).copied().unwrap_or(0.0);
        misses.push(format!(
            "peaks at {:.2} N m on {} ({:.3} of u_max {u} N m), {:.2} N m over the headroom {} × u_max = {:.2} N m",
            closest.torque_ratio * u,
            name(j),
            closest.torque_ratio,
            (closest.torque_ratio - settings.torque_headroom) * u,
            settings.torque_headroom,
            settings.torque_headroom * u
        ));
    }
    let failing: Vec<String> = closest
        .certificate
        .conditions
        .iter()
        .filter(|c| !c.holds)
        .map(|c| format!("{} (lhs {} vs rhs {})", c.id, c.lhs, c.rhs))
        .collect();
    if !failing.is_empty() {
        misses.push(format!("fails {}", failing.join(", ")));
    }
    if misses.is_empty() && !closest.certificate.certified {
        misses.push(format!(
            "meets every aim, but its certificate is withheld ({})",
            closest.certificate.reasons.join(", ")
        ));
    }
    format!(
        "no admissible gains among {} candidates ({certified} certified, {settled} settled within {} s); the closest, ω = {:.3} rad/s, ζ = {:.3}: {}",
        candidates.len(),
        settings.settle_within,
        closest.bandwidth,
        closest.damping_ratio,
        misses.join("; ")
    )
}

/// Whether the request's work limit has run out or been cancelled.
fn stopped(limit: &WorkLimit) -> bool {
    limit.is_cancelled() || limit.remaining().is_some_and(|r| r.is_zero())
}
