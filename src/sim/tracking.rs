//! Closed-loop simulation of a controller that tracks a moving reference.
//!
//! The pieces are separate (issue #15): the reference ([`super::reference`]), the
//! controller behind one interface ([`TrackingController`]: its own state, updated
//! at its own rate, and the torque it commands between updates), and the metrics,
//! gathered by observers ([`Observer`]) rather than inside the loop. The plant is
//! the model's forward dynamics (ABA). State x = (q, q̇, ν) with ν the controller's
//! integral state, ν̇ = q − q_d(t) (the integral of the error e = q − q_d).
//!
//! Time stepping: fixed-step RK4 (the paper's δ), run segment by segment between the
//! controller's update instants t_m = mΔ, so that what is held over a segment (a
//! feedforward torque, coordination terms) changes only at its ends. The run stops
//! early on divergence (‖x‖∞ > 1e6 or non-finite), on its step budget, or when its
//! [`crate::work::WorkLimit`] says so: outcomes are values.

use nalgebra::DVector;

use super::integrate::{self, Budget, Interpolant, StopReason};
use super::{DIVERGENCE_LIMIT, RK4_STABILITY};
use crate::model::Model;
use crate::model::dynamics::aba;
use crate::work::WorkLimit;

/// A controller for [`simulate_tracking`].
pub trait TrackingController {
    /// Its update period Δ, s (`None`: it has no discrete level).
    fn period(&self) -> Option<f64>;
    /// The discrete level at t = mΔ: recompute what is held until the next update,
    /// from the measured state (q, q̇) and the integral state ν.
    fn update(&mut self, t: f64, q: &[f64], qd: &[f64], nu: &[f64]);
    /// The commanded torque at time t (the continuous level), N m (N for a prismatic
    /// joint) per joint.
    fn torque(&self, t: f64, q: &[f64], qd: &[f64], nu: &[f64]) -> Vec<f64>;
    /// The reference it tracks: q_d(t), q̇_d(t), q̈_d(t).
    fn reference(&self, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>);
}

/// Sees the closed loop at the start and at the end of every step.
pub trait Observer {
    /// t, the state (q, q̇, ν), the reference (q_d, q̇_d) and the commanded torque u.
    fn observe(&mut self, t: f64, q: &[f64], qd: &[f64], reference: (&[f64], &[f64]), u: &[f64]);

    /// The torque right after a discrete update at t (u(mΔ⁺): what is held jumps
    /// there, the state does not). Default: ignored; torque monitors take it.
    fn after_update(&mut self, _t: f64, _u: &[f64]) {}
}

/// How a tracking run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum TrackingStatus {
    Finished,
    Diverged,
    BudgetExhausted,
}

/// What a tracking run did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TrackingRun {
    pub status: TrackingStatus,
    /// The time reached, s.
    pub t_end: f64,
    pub steps: usize,
    /// Controller updates (discrete-level instants).
    pub updates: usize,
    /// The final state.
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
}

/// Settings of a run.
#[derive(Debug, Clone)]
pub struct TrackingSettings {
    /// Simulated time, s.
    pub t_final: f64,
    /// RK4 step δ, s (Bestaoui Sec. 6: 0.0025).
    pub dt: f64,
    pub max_steps: usize,
    /// Deadline and cancellation.
    pub limit: WorkLimit,
}

/// Simulates `controller` on `plant` from rest at `q0` (ν = 0), telling every
/// observer what happens. The RK4 step must satisfy |λ|·δ ≤ 2.785 for the loop's
/// fastest pole λ; a caller that cannot say gets `Diverged` when it does not.
pub fn simulate_tracking(
    plant: &Model,
    controller: &mut dyn TrackingController,
    q0: &[f64],
    settings: &TrackingSettings,
    observers: &mut [&mut dyn Observer],
) -> TrackingRun {
    let n = plant.dof();
    let mut x = DVector::zeros(3 * n);
    for i in 0..n.min(q0.len()) {
        x[i] = q0[i];
    }
    let phase = settings.limit.phase(std::time::Duration::from_secs(3600));
    let budget = Budget {
        max_steps: settings.max_steps,
        phase: Some(phase),
        divergence_limit: DIVERGENCE_LIMIT,
    };
    let split = |x: &DVector<f64>| {
        let s = x.as_slice();
        (s[..n].to_vec(), s[n..2 * n].to_vec(), s[2 * n..].to_vec())
    };
    let period = controller.period().filter(|p| p.is_finite() && *p > 0.0);
    let mut t = 0.0;
    let mut steps = 0usize;
    let mut updates = 0usize;
    let mut status = TrackingStatus::Finished;
    let tell = |observers: &mut [&mut dyn Observer],
                controller: &dyn TrackingController,
                t: f64,
                x: &DVector<f64>| {
        let s = x.as_slice();
        let (q, qd, nu) = (&s[..n], &s[n..2 * n], &s[2 * n..]);
        let u = controller.torque(t, q, qd, nu);
        let (r, rd, _) = controller.reference(t);
        for o in observers.iter_mut() {
            o.observe(t, q, qd, (&r, &rd), &u);
        }
    };
    {
        let (q, qd, nu) = split(&x);
        controller.update(0.0, &q, &qd, &nu);
        updates += 1;
    }
    tell(observers, &*controller, 0.0, &x);
    // Segment ends land on multiples of Δ (and on t_final); a segment boundary within
    // a rounding of a step end is the step end.
    while t < settings.t_final - 1e-12 && status == TrackingStatus::Finished {
        let t_next = match period {
            Some(p) => ((t / p + 1e-9).floor() + 1.0) * p,
            None => settings.t_final,
        }
        .min(settings.t_final);
        let ctrl: &dyn TrackingController = controller;
        let mut rhs = |t: f64, x: &DVector<f64>| -> DVector<f64> {
            let s = x.as_slice();
            let (q, qd, nu) = (&s[..n], &s[n..2 * n], &s[2 * n..]);
            let u = ctrl.torque(t, q, qd, nu);
            let (r, _, _) = ctrl.reference(t);
            let mut dx = DVector::zeros(3 * n);
            let Some(qdd) = aba(plant, q, qd, &u) else {
                dx.fill(f64::NAN);
                return dx;
            };
            for i in 0..n {
                dx[i] = qd[i];
                dx[n + i] = qdd[i];
                dx[2 * n + i] = q[i] - r[i];
            }
            dx
        };
        let mut ends: Vec<(f64, DVector<f64>)> = Vec::new();
        let mut dense = |_t0: f64, t1: f64, p: &Interpolant<'_>| ends.push((t1, p.at(1.0)));
        let stats = integrate::rk4(
            &mut rhs,
            t,
            t_next,
            &mut x,
            settings.dt,
            &budget,
            &mut dense,
        );
        for (te, xe) in &ends {
            tell(observers, &*controller, *te, xe);
        }
        steps += stats.steps;
        t = stats.t_end.max(t_next.min(stats.t_end));
        status = match stats.stop {
            StopReason::Finished => TrackingStatus::Finished,
            StopReason::Diverged | StopReason::StepTooSmall => TrackingStatus::Diverged,
            StopReason::Budget => TrackingStatus::BudgetExhausted,
        };
        if status == TrackingStatus::Finished && t < settings.t_final - 1e-12 {
            let (q, qd, nu) = split(&x);
            controller.update(t, &q, &qd, &nu);
            updates += 1;
            let u = controller.torque(t, &q, &qd, &nu);
            for o in observers.iter_mut() {
                o.after_update(t, &u);
            }
        }
    }
    let (q, qd, _) = split(&x);
    TrackingRun {
        status,
        t_end: t,
        steps,
        updates,
        q,
        qd,
    }
}

/// The largest RK4 step for a loop whose fastest pole is `pole` (|λ|, 1/s).
pub fn rk4_step_limit(pole: f64) -> f64 {
    RK4_STABILITY / pole.max(f64::MIN_POSITIVE)
}

/// Tracking-error metrics (an [`Observer`]): the joint error norm ‖q − q_d‖ and, when
/// a model is given, the Cartesian error norm ‖p(q) − p(q_d)‖ of its tip, over time.
pub struct ErrorNorms<'a> {
    tip_model: Option<&'a Model>,
    /// When the motion ends (t_f), s: what comes after is the settling.
    arrival: f64,
    /// Each joint's step q_f − q₀ (its sign tells an overshoot), and q_f.
    step: Vec<f64>,
    target: Vec<f64>,
    pub t: Vec<f64>,
    pub joint: Vec<f64>,
    pub cartesian: Vec<f64>,
    /// Largest (qᵢ − q_f,i)·sign(Dᵢ) after t_f per joint (0 when never past).
    pub overshoot: Vec<f64>,
}

impl<'a> ErrorNorms<'a> {
    pub fn new(tip_model: Option<&'a Model>, q0: &[f64], qf: &[f64], arrival: f64) -> Self {
        Self {
            tip_model,
            arrival,
            step: qf.iter().zip(q0).map(|(f, o)| f - o).collect(),
            target: qf.to_vec(),
            t: Vec::new(),
            joint: Vec::new(),
            cartesian: Vec::new(),
            overshoot: vec![0.0; qf.len()],
        }
    }

    /// The largest joint error norm, rad (m for a prismatic joint).
    pub fn max_joint(&self) -> f64 {
        self.joint.iter().copied().fold(0.0, f64::max)
    }
    pub fn max_cartesian(&self) -> f64 {
        self.cartesian.iter().copied().fold(0.0, f64::max)
    }
    /// The root mean square of the joint error norm over the samples.
    pub fn rms_joint(&self) -> f64 {
        if self.joint.is_empty() {
            return 0.0;
        }
        (self.joint.iter().map(|e| e * e).sum::<f64>() / self.joint.len() as f64).sqrt()
    }
    pub fn final_joint(&self) -> f64 {
        self.joint.last().copied().unwrap_or(0.0)
    }
    /// ∫‖e‖² dt by the trapezoid rule on the samples.
    pub fn integral_squared_joint(&self) -> f64 {
        self.t
            .windows(2)
            .zip(self.joint.windows(2))
            .map(|(t, e)| 0.5 * (t[1] - t[0]) * (e[0] * e[0] + e[1] * e[1]))
            .sum()
    }
}

impl Observer for ErrorNorms<'_> {
    fn observe(&mut self, t: f64, q: &[f64], _qd: &[f64], reference: (&[f64], &[f64]), _u: &[f64]) {
        let (r, _) = reference;
        let e: f64 = q
            .iter()
            .zip(r)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        self.t.push(t);
        self.joint.push(e);
        if let Some(m) = self.tip_model {
            let d = crate::model::dynamics::tip_position(m, q)
                - crate::model::dynamics::tip_position(m, r);
            self.cartesian.push(d.norm());
        }
        if t >= self.arrival {
            for (i, o) in self.overshoot.iter_mut().enumerate().take(q.len()) {
                let past = (q[i] - self.target[i]) * self.step[i].signum();
                *o = o.max(past);
            }
        }
    }
}

/// The largest |uᵢ| per joint over the run (an [`Observer`]).
#[derive(Debug, Clone, Default)]
pub struct PeakTorque {
    pub peak: Vec<f64>,
}

impl PeakTorque {
    fn take(&mut self, u: &[f64]) {
        if self.peak.len() < u.len() {
            self.peak.resize(u.len(), 0.0);
        }
        for (p, v) in self.peak.iter_mut().zip(u) {
            *p = p.max(v.abs());
        }
    }
}

impl Observer for PeakTorque {
    fn observe(&mut self, _t: f64, _q: &[f64], _qd: &[f64], _r: (&[f64], &[f64]), u: &[f64]) {
        self.take(u);
    }
    /// The held terms jump at an update: the torque just after it counts too (a
    /// review found the peak read 4–6 % low without it).
    fn after_update(&mut self, _t: f64, u: &[f64]) {
        self.take(u);
    }
}

/// The run every `every` seconds (an [`Observer`]): t, q, q_d and u.
#[derive(Debug, Clone, Default, serde::Serialize, utoipa::ToSchema)]
pub struct Recording {
    #[serde(skip)]
    pub every: f64,
    #[serde(skip)]
    next: f64,
    pub t: Vec<f64>,
    pub q: Vec<Vec<f64>>,
    pub q_d: Vec<Vec<f64>>,
    pub u: Vec<Vec<f64>>,
}

impl Recording {
    pub fn every(every: f64) -> Self {
        Self {
            every,
            ..Self::default()
        }
    }
}

impl Observer for Recording {
    fn observe(&mut self, t: f64, q: &[f64], _qd: &[f64], r: (&[f64], &[f64]), u: &[f64]) {
        if t + 1e-12 < self.next {
            return;
        }
        self.next = t + self.every;
        self.t.push(t);
        self.q.push(q.to_vec());
        self.q_d.push(r.0.to_vec());
        self.u.push(u.to_vec());
    }
}
