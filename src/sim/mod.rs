//! Closed-loop simulation of a tuned controller on a model: the evidence beside the
//! certificate.
//!
//! State x = (q, q̇, ν, I₁, I₂) with ν the integral state and I₁ = ∫q̃ᵀs(q̃)dt,
//! I₂ = ∫‖q̇‖²dt integrated with the same scheme. The plant is the model's forward
//! dynamics (ABA) with, if asked, actuator saturation at `u_max`, viscous and Coulomb
//! friction (Coulomb smoothed as F_c·tanh(q̇/v_s), v_s = 1e-3 rad/s, so the right-hand
//! side stays Lipschitz), a payload different from the controller's model, and a
//! discrete-time controller held between samples (zero-order hold).
//!
//! Laws:
//! - Kasac's saturated PID (10)–(12) with Ψ_P of (56): u = −Ψ_P(q̃)q̃ − K_D q̇ − K_I ν,
//!   ν̇ = s(q̃), no gravity compensation;
//! - Arimoto–Miyazaki's PD and PID with gravity compensation (7), (24):
//!   u = ĝ(q) − A q̇ − B q̃ − C ν, ν̇ = q̃, where ĝ is the controller model's gravity.
//!
//! Lyapunov functions evaluated along the trajectory (`lyapunov_nonincreasing`):
//! Kasac's V = V₁ + V₂ of (20)–(21) in the shifted integral z = ν + K_I⁻¹g(q_d), with α
//! the geometric mean of the certified interval, U(q) − U(q_d) by Gauss–Legendre
//! quadrature of g along the segment from q_d to q (g = ∂U/∂q); for the PD law with
//! exact compensation, V = ½q̇ᵀMq̇ + ½q̃ᵀBq̃; for Arimoto's PID, W of (29) with its α,
//! in ξ = ν + C⁻¹d, d = g(q_d) − ĝ(q_d) (the bias of a wrong payload).

pub mod integrate;
pub mod reference;
pub mod tracking;

use std::time::{Duration, Instant};

use nalgebra::DVector;

use crate::gains::Saturation;
use crate::laws::{ClosedLoop, Gains};
use crate::model::Model;
use crate::model::dynamics::{aba, mass_matrix};
use integrate::{Budget, Interpolant, StopReason, Tolerance};

/// Which integrator, with its settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Adaptive Dormand–Prince 5(4) with dense output.
    Dopri5 { rtol: f64, atol: f64 },
    /// Fixed-step classical RK4.
    Rk4 { dt: f64 },
}

/// A validated simulation problem.
#[derive(Debug, Clone)]
pub struct SimProblem {
    /// The simulated arm (with its actual payload).
    pub plant: Model,
    /// The same plant in closed form (a planar 2R arm): its forward dynamics replace
    /// ABA when given. It must describe the same arm as `plant` (tests check this).
    pub closed_form: Option<crate::model::presets::Planar2r>,
    /// The controller's model (gravity compensation uses its g).
    pub controller_model: Model,
    /// The controller: a law's validated gains ([`crate::laws::Controller`]).
    pub law: Gains,
    /// s(x) of I₁ (and of Kasac's integral action).
    pub saturation: Saturation,
    pub q_d: Vec<f64>,
    pub q0: Vec<f64>,
    pub tau: f64,
    pub u_max: Option<Vec<f64>>,
    pub viscous: Vec<f64>,
    pub coulomb: Vec<f64>,
    /// Controller rate, Hz (None: continuous).
    pub controller_rate: Option<f64>,
    pub t_final: f64,
    pub method: Method,
    pub samples: usize,
    /// Kasac's Î (49) when known, for `bound_holds`.
    pub performance_bound: Option<f64>,
    /// α for the Lyapunov function (from the certificate), when known.
    pub alpha: Option<f64>,
    pub max_steps: usize,
    /// The run's own wall-clock budget.
    pub time_limit: Duration,
    /// The request's limit (deadline and cancellation) the run also stops at.
    pub limit: crate::work::WorkLimit,
}

/// Smoothing velocity of Coulomb friction, rad/s.
pub const COULOMB_SMOOTHING: f64 = 1e-3;
/// |x|∞ beyond which a run is diverged.
pub const DIVERGENCE_LIMIT: f64 = 1e6;
/// RK4's stability limit on the negative real axis, |λ|·dt ≤ 2.785.
pub const RK4_STABILITY: f64 = 2.785;

/// The settling band of a joint whose step is `delta` (q_d − q0, rad or m): 2 % of
/// the step, and at least [`SETTLE_BAND_FLOOR`], so that a joint that starts at its
/// target (step 0) can settle: without the floor its band was 0 and any rounding
/// residue read as "not settled".
pub fn settle_band(delta: f64) -> f64 {
    (0.02 * delta.abs()).max(SETTLE_BAND_FLOOR)
}

/// The least settling band, rad (m for a prismatic joint): 1e-6.
pub const SETTLE_BAND_FLOOR: f64 = 1e-6;

/// How finely a settling time is located on the integrator's dense output, s: 1 ms
/// scan, then bisection to 0.1 µs on the interpolant.
pub const SETTLE_RESOLUTION: f64 = 1e-3;

/// Outcome of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Every joint within its settling band ([`settle_band`]: 2 % of its step, at
    /// least 1e-6) at t_final (and after its settling time).
    Settled,
    NotSettled,
    Diverged,
    /// The step or wall-clock budget ran out before t_final.
    BudgetExhausted,
}

impl Status {
    /// The contract's name (`settled`, `not_settled`, `diverged`, `budget_exhausted`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Settled => "settled",
            Self::NotSettled => "not_settled",
            Self::Diverged => "diverged",
            Self::BudgetExhausted => "budget_exhausted",
        }
    }
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct Metrics {
    pub i1: f64,
    pub i2: f64,
    pub index: f64,
    pub overshoot: Vec<f64>,
    pub settling_time: Vec<Option<f64>>,
    pub final_error: Vec<f64>,
    pub peak_torque: Vec<f64>,
    pub torque_limit_exceeded: bool,
}

/// V along the trajectory (at the resampled points).
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct LyapunovReport {
    /// Which function: Kasac (20)–(21), Arimoto (29), or the PD energy.
    pub function: &'static str,
    pub alpha: f64,
    pub initial: f64,
    pub last: f64,
    /// max over consecutive samples of V(t_{k+1}) − V(t_k) (≤ 0 when nonincreasing).
    pub largest_increase: f64,
    /// The sample times of [`Self::values`], s (the trajectory's).
    pub t: Vec<f64>,
    /// V(t) at each sample: what the web form plots.
    pub values: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct IntegratorReport {
    pub method: &'static str,
    pub steps: usize,
    pub rejected_steps: usize,
    pub evaluations: usize,
    pub dt_min: Option<f64>,
    pub dt_max: Option<f64>,
    pub rtol: Option<f64>,
    pub atol: Option<f64>,
    /// The estimated fastest closed-loop pole, 1/s (|λ| ≈ λ_max(M⁻¹K_D) + √λ_max(M⁻¹K_P)).
    pub fastest_pole: f64,
    pub wall_time_s: f64,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct Trajectory {
    pub t: Vec<f64>,
    pub q: Vec<Vec<f64>>,
    pub qdot: Vec<Vec<f64>>,
    pub u: Vec<Vec<f64>>,
}

/// The contract's `SimulationReport`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct SimulationReport {
    pub status: Status,
    /// The simulated time, s.
    pub t_final: f64,
    /// The joints' names, in the order of every per-joint array here.
    pub joints: Vec<String>,
    /// Each joint's settling band, rad (m for a prismatic joint): 2 % of its step
    /// |q_d − q0|, at least [`SETTLE_BAND_FLOOR`] (1e-6), so that a joint with no
    /// step settles too.
    pub settle_band: Vec<f64>,
    /// The payload the simulated plant carried at the tip, kg (null when the caller
    /// did not say; gaintune's commands always do).
    pub plant_payload: Option<f64>,
    /// Whether the run verifies the gains: settled, within the torque limit.
    pub passed: bool,
    pub metrics: Metrics,
    pub bound_holds: Option<bool>,
    pub lyapunov_nonincreasing: Option<bool>,
    /// The Lyapunov function along the run, when one was evaluated.
    pub lyapunov: Option<LyapunovReport>,
    pub integrator: IntegratorReport,
    pub trajectory: Trajectory,
    pub notes: Vec<String>,
}

/// A fixed RK4 step that would be unstable, with the step that would work.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "rk4 step dt = {dt} s is unstable for the fastest closed-loop pole ≈ −{pole:.1} 1/s (RK4 needs |λ|·dt ≤ {RK4_STABILITY}); use dt ≤ {suggested:.3e} s or dopri5"
)]
pub struct UnstableStep {
    pub dt: f64,
    pub pole: f64,
    pub suggested: f64,
}

impl SimProblem {
    /// The closed loop the law's torque and Lyapunov function are evaluated on.
    fn closed_loop(&self) -> ClosedLoop<'_> {
        ClosedLoop {
            plant: &self.plant,
            controller_model: &self.controller_model,
            q_d: &self.q_d,
        }
    }
}

/// |λ| of the fastest closed-loop pole, estimated at q0 and q_d from the linearised
/// loop M q̈ + K_D q̇ + K_P q̃ = 0: λ_max(M⁻¹(K_D + viscous)) + √λ_max(M⁻¹K_P).
pub fn fastest_pole(problem: &SimProblem) -> f64 {
    let kd: Vec<f64> = problem
        .law
        .damping()
        .iter()
        .zip(&problem.viscous)
        .map(|(a, b)| a + b)
        .collect();
    let kp = problem.law.stiffness();
    let mut worst: f64 = 0.0;
    for q in [&problem.q0, &problem.q_d] {
        let m = mass_matrix(&problem.plant, q);
        let Some(chol) = m.clone().cholesky() else {
            continue;
        };
        // λ_max(M⁻¹K) for diagonal K ≥ 0 = λ_max(K^{1/2} M⁻¹ K^{1/2}).
        let lam = |k: &[f64]| -> f64 {
            let minv = chol.inverse();
            let s = nalgebra::DMatrix::from_fn(k.len(), k.len(), |i, j| {
                k[i].sqrt() * minv[(i, j)] * k[j].sqrt()
            });
            // A nearly singular M can overflow M⁻¹; the eigen-solver must not see ∞.
            if !s.iter().all(|x| x.is_finite()) {
                return f64::INFINITY;
            }
            s.symmetric_eigenvalues().max().max(0.0)
        };
        worst = worst.max(lam(&kd) + lam(&kp).sqrt());
    }
    worst
}

/// Checks an RK4 step against the fastest pole.
pub fn check_rk4_step(problem: &SimProblem, dt: f64) -> Result<(), UnstableStep> {
    let pole = fastest_pole(problem);
    if pole * dt > RK4_STABILITY {
        return Err(UnstableStep {
            dt,
            pole,
            suggested: 0.9 * RK4_STABILITY / pole,
        });
    }
    Ok(())
}

/// Runs the closed loop. Never panics on a validated problem; an unstable RK4 step is
/// refused before running.
pub fn simulate(problem: &SimProblem) -> Result<SimulationReport, UnstableStep> {
    let n = problem.plant.dof();
    let pole = fastest_pole(problem);
    if let Method::Rk4 { dt } = problem.method {
        check_rk4_step(problem, dt)?;
    }
    let start = Instant::now();
    let phase = problem.limit.phase(problem.time_limit);
    let budget = Budget {
        max_steps: problem.max_steps,
        phase: Some(phase),
        divergence_limit: DIVERGENCE_LIMIT,
    };
    let mut x = DVector::zeros(3 * n + 2);
    for i in 0..n {
        x[i] = problem.q0[i];
    }
    let samples = problem.samples.max(2);
    let times: Vec<f64> = (0..samples)
        .map(|k| problem.t_final * k as f64 / (samples - 1) as f64)
        .collect();
    let mut traj = Trajectory {
        t: Vec::with_capacity(samples),
        q: Vec::with_capacity(samples),
        qdot: Vec::with_capacity(samples),
        u: Vec::with_capacity(samples),
    };
    let delta: Vec<f64> = (0..n).map(|i| problem.q_d[i] - problem.q0[i]).collect();
    let band: Vec<f64> = delta.iter().map(|d| settle_band(*d)).collect();
    let mut peak = vec![0.0f64; n];
    let mut overshoot = vec![0.0f64; n];
    let mut lyap_ok = true;
    // The energy ½K_P·b² of an error of one settling-band floor on every joint, times
    // 1e-6: below anything the run resolves. A run at rest on its target has V ≈ 0,
    // and the rounding of the gravity compensation alone moves it by ~1e-25.
    let lyap_floor = 1e-6
        * 0.5
        * problem.law.stiffness().iter().map(|k| k.abs()).sum::<f64>()
        * SETTLE_BAND_FLOOR
        * SETTLE_BAND_FLOOR;
    let mut lyap_prev: Option<f64> = None;
    let mut lyap_scale = 0.0f64;
    let mut lyap_first: Option<f64> = None;
    let mut lyap_increase = f64::NEG_INFINITY;
    let mut lyap_series: (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
    let alpha = problem.alpha;

    let mut held: Option<Vec<f64>> = None;
    let rate_period = problem.controller_rate.map(|r| 1.0 / r);
    let cl = problem.closed_loop();
    // The commanded torque at a state (the held one under zero-order hold).
    let command = |x: &DVector<f64>, held: &Option<Vec<f64>>| -> Vec<f64> {
        match held {
            Some(u) => u.clone(),
            None => {
                let s = x.as_slice();
                problem
                    .law
                    .torque(&cl, &s[..n], &s[n..2 * n], &s[2 * n..3 * n])
            }
        }
    };
    let mut next_sample = 1usize;
    let mut record = |t: f64, x: &DVector<f64>, u: &[f64], traj: &mut Trajectory| {
        let s = x.as_slice();
        let (q, qd, nu) = (&s[..n], &s[n..2 * n], &s[2 * n..3 * n]);
        traj.t.push(t);
        traj.q.push(q.to_vec());
        traj.qdot.push(qd.to_vec());
        traj.u.push(u.to_vec());
        if let Some(a) = alpha
            && let Some(v) = problem.law.lyapunov(&cl, a, q, qd, nu)
        {
            lyap_scale = lyap_scale.max(v.abs());
            lyap_series.0.push(t);
            lyap_series.1.push(v);
            lyap_first.get_or_insert(v);
            if let Some(prev) = lyap_prev {
                lyap_increase = lyap_increase.max(v - prev);
            }
            if let Some(prev) = lyap_prev
                // Tolerance for integration error: relative to V here, plus a floor
                // relative to V's largest value, and an absolute one (`lyap_floor`)
                // for a run that starts at rest on its target (V ≈ 0 throughout).
                && v > prev + 1e-6 * prev.abs() + 1e-10 * lyap_scale + lyap_floor
            {
                lyap_ok = false;
            }
            lyap_prev = Some(v);
        }
    };
    let mut observe = |x: &DVector<f64>, u: &[f64]| {
        for i in 0..n {
            peak[i] = peak[i].max(u[i].abs());
            overshoot[i] = overshoot[i].max((x[i] - problem.q_d[i]) * delta[i].signum());
        }
    };

    // The last time each joint left its band (0: it never was outside), located on
    // each step's dense output to SETTLE_RESOLUTION: a step's end and the output
    // samples alone quantise a settling time to the step or the output grid.
    let mut exits: Vec<Option<f64>> = vec![Some(0.0); n];
    let outside = |x: &DVector<f64>, i: usize| (x[i] - problem.q_d[i]).abs() > band[i];
    // Whether each joint was outside its band at the end of the last step (the
    // start of the next): the common step (≤ 1 ms) then costs no interpolation.
    let mut was_outside: Vec<bool> = (0..n)
        .map(|i| (problem.q0[i] - problem.q_d[i]).abs() > band[i])
        .collect();
    let locate_exits = |t0: f64,
                        t1: f64,
                        p: &Interpolant<'_>,
                        end: &DVector<f64>,
                        exits: &mut Vec<Option<f64>>,
                        was_outside: &mut Vec<bool>| {
        if t1 <= t0 {
            return;
        }
        let parts = ((t1 - t0) / SETTLE_RESOLUTION).ceil().clamp(1.0, 1e6) as usize;
        for k in 1..=parts {
            let theta = k as f64 / parts as f64;
            let inner;
            let here = if k == parts {
                end
            } else {
                inner = p.at(theta);
                &inner
            };
            for (i, exit) in exits.iter_mut().enumerate() {
                let out = outside(here, i);
                if out {
                    *exit = Some(t0 + theta * (t1 - t0));
                } else if was_outside[i] {
                    // It left the band between θ − 1/parts and θ: bisect.
                    let (mut lo, mut hi) = ((k - 1) as f64 / parts as f64, theta);
                    while (hi - lo) * (t1 - t0) > 1e-7 {
                        let mid = 0.5 * (lo + hi);
                        if outside(&p.at(mid), i) {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    *exit = Some(t0 + hi * (t1 - t0));
                }
                was_outside[i] = out;
            }
        }
    };

    let mut t = 0.0;
    let mut stats_total = (0usize, 0usize, 0usize, f64::INFINITY, 0.0f64);
    let mut stop = StopReason::Finished;
    let mut h_next = 1e-4;
    let mut t_reached = 0.0;
    // Sample at t = 0.
    {
        let u0 = command(&x, &held);
        observe(&x, &u0);
        record(0.0, &x, &u0, &mut traj);
    }
    while t < problem.t_final && stop == StopReason::Finished {
        let t_seg = match rate_period {
            Some(p) => {
                held = Some({
                    let s = x.as_slice();
                    problem
                        .law
                        .torque(&cl, &s[..n], &s[n..2 * n], &s[2 * n..3 * n])
                });
                (t + p).min(problem.t_final)
            }
            None => problem.t_final,
        };
        let held_now = held.clone();
        let mut rhs = |_t: f64, x: &DVector<f64>| -> DVector<f64> {
            let s = x.as_slice();
            let (q, qd) = (&s[..n], &s[n..2 * n]);
            let u = command(x, &held_now);
            let tau: Vec<f64> = (0..n)
                .map(|i| {
                    let applied = match &problem.u_max {
                        Some(l) => u[i].clamp(-l[i], l[i]),
                        None => u[i],
                    };
                    let coulomb = if problem.coulomb[i] == 0.0 {
                        0.0
                    } else {
                        problem.coulomb[i] * (qd[i] / COULOMB_SMOOTHING).tanh()
                    };
                    applied - problem.viscous[i] * qd[i] - coulomb
                })
                .collect();
            let mut dx = DVector::zeros(3 * n + 2);
            let qdd = match (&problem.closed_form, n) {
                (Some(cf), 2) => cf
                    .forward_dynamics([q[0], q[1]], [qd[0], qd[1]], [tau[0], tau[1]])
                    .map(|a| DVector::from_column_slice(&a)),
                _ => aba(&problem.plant, q, qd, &tau),
            };
            let Some(qdd) = qdd else {
                dx.fill(f64::NAN);
                return dx;
            };
            let mut i1 = 0.0;
            for i in 0..n {
                let e = q[i] - problem.q_d[i];
                let s = problem.saturation.eval(e);
                dx[i] = qd[i];
                dx[n + i] = qdd[i];
                dx[2 * n + i] = problem.law.integral_rate(e);
                i1 += e * s;
            }
            dx[3 * n] = i1;
            dx[3 * n + 1] = qd.iter().map(|v| v * v).sum();
            dx
        };
        let held_for_dense = held.clone();
        let mut dense = |t0: f64, t1: f64, p: &Interpolant<'_>| {
            let end = p.at(1.0);
            let u_end = command(&end, &held_for_dense);
            locate_exits(t0, t1, p, &end, &mut exits, &mut was_outside);
            observe(&end, &u_end);
            while next_sample < times.len() && times[next_sample] <= t1 + 1e-12 {
                let ts = times[next_sample];
                let theta = if t1 > t0 {
                    ((ts - t0) / (t1 - t0)).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let xs = p.at(theta);
                let us = command(&xs, &held_for_dense);
                observe(&xs, &us);
                record(ts, &xs, &us, &mut traj);
                next_sample += 1;
            }
        };
        let stats = match problem.method {
            Method::Rk4 { dt } => {
                integrate::rk4(&mut rhs, t, t_seg, &mut x, dt, &budget, &mut dense)
            }
            Method::Dopri5 { rtol, atol } => {
                let (s, h) = integrate::dopri5(
                    &mut rhs,
                    t,
                    t_seg,
                    &mut x,
                    Tolerance { rtol, atol },
                    h_next,
                    &budget,
                    &mut dense,
                );
                h_next = h;
                s
            }
        };
        stats_total.0 += stats.steps;
        stats_total.1 += stats.rejected;
        stats_total.2 += stats.evaluations;
        if stats.steps > 0 {
            stats_total.3 = stats_total.3.min(stats.dt_min);
            stats_total.4 = stats_total.4.max(stats.dt_max);
        }
        stop = stats.stop;
        t_reached = stats.t_end;
        t = t_seg;
    }
    let wall = start.elapsed();
    let status = match stop {
        StopReason::Diverged | StopReason::StepTooSmall => Status::Diverged,
        StopReason::Budget => Status::BudgetExhausted,
        StopReason::Finished => {
            let inside = (0..n).all(|i| (x[i] - problem.q_d[i]).abs() <= band[i]);
            if inside {
                Status::Settled
            } else {
                Status::NotSettled
            }
        }
    };
    let finished = stop == StopReason::Finished;
    let i1 = x[3 * n];
    let i2 = x[3 * n + 1];
    let index = i1 + problem.tau * problem.tau * i2;
    let settling_time = (0..n)
        .map(|i| {
            let inside_now = (x[i] - problem.q_d[i]).abs() <= band[i];
            if finished && inside_now {
                exits[i]
            } else {
                None
            }
        })
        .collect();
    let torque_limit_exceeded = problem
        .u_max
        .as_ref()
        .is_some_and(|l| peak.iter().zip(l).any(|(p, l)| p > l));
    let mut notes = Vec::new();
    match stop {
        StopReason::Diverged => notes.push(format!(
            "diverged at t = {t_reached:.6} s: the state left |x| ≤ {DIVERGENCE_LIMIT:e} or became non-finite"
        )),
        StopReason::StepTooSmall => notes.push(format!(
            "diverged at t = {t_reached:.6} s: dopri5's step fell below its minimum"
        )),
        StopReason::Budget => notes.push(match phase.cut_note() {
            Some(cut) => format!("stopped at t = {t_reached:.6} s: {cut}"),
            None => format!("stopped at t = {t_reached:.6} s: the step or time budget ran out"),
        }),
        StopReason::Finished => {}
    }
    let lyapunov_nonincreasing = match (alpha, ()) {
        (None, _) => {
            notes.push(
                "lyapunov_nonincreasing is null: no certified α (the gains are not certified)"
                    .into(),
            );
            None
        }
        (Some(_), _) if !finished => None,
        (Some(a), _) => {
            let s = x.as_slice();
            if problem
                .law
                .lyapunov(&cl, a, &s[..n], &s[n..2 * n], &s[2 * n..3 * n])
                .is_some()
            {
                if problem.u_max.is_some() && torque_limit_exceeded {
                    notes.push("the torque limit saturated the actuators: the Lyapunov argument assumes the commanded torque is applied".into());
                }
                Some(lyap_ok)
            } else {
                notes.push("lyapunov_nonincreasing is null: the law's Lyapunov function needs exact gravity compensation or K_I > 0".into());
                None
            }
        }
    };
    let lyapunov_detail = match (alpha, lyap_first, lyap_prev, lyapunov_nonincreasing) {
        (Some(a), Some(first), Some(last), Some(_)) => Some(LyapunovReport {
            function: problem.law.lyapunov_function(),
            alpha: a,
            initial: first,
            last,
            largest_increase: if lyap_increase.is_finite() {
                lyap_increase
            } else {
                0.0
            },
            t: lyap_series.0,
            values: lyap_series.1,
        }),
        _ => None,
    };
    let bound_holds = match problem.performance_bound {
        Some(b) if finished => Some(index <= b),
        _ => None,
    };
    let (method, rtol, atol) = match problem.method {
        Method::Dopri5 { rtol, atol } => ("dopri5", Some(rtol), Some(atol)),
        Method::Rk4 { .. } => ("rk4", None, None),
    };
    Ok(SimulationReport {
        passed: status == Status::Settled && !torque_limit_exceeded,
        status,
        t_final: problem.t_final,
        joints: problem.plant.joint_names(),
        settle_band: band,
        plant_payload: None,
        metrics: Metrics {
            i1,
            i2,
            index,
            overshoot,
            settling_time,
            final_error: (0..n).map(|i| x[i] - problem.q_d[i]).collect(),
            peak_torque: peak,
            torque_limit_exceeded,
        },
        bound_holds,
        lyapunov_nonincreasing,
        lyapunov: lyapunov_detail,
        integrator: IntegratorReport {
            method,
            steps: stats_total.0,
            rejected_steps: stats_total.1,
            evaluations: stats_total.2,
            dt_min: stats_total.3.is_finite().then_some(stats_total.3),
            dt_max: (stats_total.4 > 0.0).then_some(stats_total.4),
            rtol,
            atol,
            fastest_pole: pole,
            wall_time_s: wall.as_secs_f64(),
        },
        trajectory: traj,
        notes,
    })
}
