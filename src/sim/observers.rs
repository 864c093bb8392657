//! The metrics of a run, each gathered by an [`Observer`] of the closed-loop engine
//! ([`super::closed_loop`]): the loop computes none of them.
//!
//! - Regulation (a constant target): [`StepResponse`] (overshoot and settling time,
//!   located on the dense output) and [`Resampled`] (the trajectory on a time grid,
//!   which the Lyapunov check of [`super::lyapunov_trace`] reads);
//! - tracking (a moving target): [`ErrorNorms`] (joint and tip error norms, overshoot
//!   after arrival) and [`Recording`] (the run every so often);
//! - both: [`PeakTorque`].

use super::closed_loop::{Observer, Sample, Step};
use super::{Trajectory, settle_band};
use crate::model::Model;

/// The largest |uᵢ| of the commanded torque per joint over the run: at step ends,
/// right after each update, and (with [`PeakTorque::on_dense_output`]) between step
/// ends on the dense output, where a continuous law's torque can peak.
#[derive(Debug, Clone, Default)]
pub struct PeakTorque {
    pub peak: Vec<f64>,
    /// Whether to read the dense output ([`Step::scan`]) too.
    dense: bool,
}

impl PeakTorque {
    /// Reads the torque within each step too, every 1 ms ([`Step::scan`]): an
    /// adaptive step can be tens of ms long, and a sample grid alone missed part of
    /// the peak.
    pub fn on_dense_output() -> Self {
        Self {
            peak: Vec::new(),
            dense: true,
        }
    }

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
    fn observe(&mut self, s: &Sample<'_>) {
        self.take(s.u);
    }
    /// The held terms jump at an update: the torque just after it counts too (a
    /// review found the peak read 4–6 % low without it).
    fn after_update(&mut self, s: &Sample<'_>) {
        self.take(s.u);
    }
    fn step(&mut self, step: &Step<'_>) {
        if self.dense {
            // The interior points; the end is observed.
            let scan = step.scan();
            let interior = scan.split_last().map_or(&[][..], |(_, rest)| rest);
            for s in interior {
                let u = step.torque_at(s);
                self.take(&u);
            }
        }
    }
}

/// The largest |vᵢ| per joint of a gravity-compensated law's feedback part v = u −
/// ĝ(q) = −K_D q̇ − K_P(q − q_d) − K_I ν (Arimoto–Miyazaki (24)), the PID's own
/// output that an exported controller clamps (`export`: u_clamp; review of issue
/// #31). In continuous time it is read where [`PeakTorque::on_dense_output`] reads
/// the torque (step ends and the dense output every 1 ms); under a zero-order hold
/// only at the updates (the start and right after each one), where it is computed
/// and then held: between updates the state moves but the held v does not.
#[derive(Debug, Clone)]
pub struct PeakFeedback {
    gains: super::closed_loop::LinearGains,
    target: Vec<f64>,
    held: bool,
    started: bool,
    pub peak: Vec<f64>,
}

impl PeakFeedback {
    /// For the law's `gains` toward the constant `target`; `held` when the
    /// controller updates at a rate (the torque held between updates).
    pub fn new(gains: super::closed_loop::LinearGains, target: &[f64], held: bool) -> Self {
        Self {
            peak: vec![0.0; target.len()],
            gains,
            target: target.to_vec(),
            held,
            started: false,
        }
    }

    fn take(&mut self, q: &[f64], qdot: &[f64], nu: &[f64]) {
        let g = &self.gains;
        for (i, p) in self.peak.iter_mut().enumerate() {
            let at = |v: &[f64], k: usize| v.get(k).copied().unwrap_or(0.0);
            let v = -at(&g.kd, i) * at(qdot, i)
                - at(&g.kp, i) * (at(q, i) - at(&self.target, i))
                - at(&g.ki, i) * at(nu, i);
            *p = p.max(v.abs());
        }
    }
}

impl Observer for PeakFeedback {
    fn observe(&mut self, s: &Sample<'_>) {
        // Held: only the first observation (t = 0, after the first update) is at an
        // update; the others are step ends, where the held v is an earlier one.
        if !self.held || !self.started {
            self.take(s.q, s.qdot, s.nu);
        }
        self.started = true;
    }
    fn after_update(&mut self, s: &Sample<'_>) {
        self.take(s.q, s.qdot, s.nu);
    }
    fn step(&mut self, step: &Step<'_>) {
        if !self.held {
            let scan = step.scan();
            let interior = scan.split_last().map_or(&[][..], |(_, rest)| rest);
            for point in interior {
                let (q, qdot, nu) = step.state_at(point);
                self.take(q, qdot, nu);
            }
        }
    }
}

/// A regulation run's step response against a constant target q_d: per joint, the
/// overshoot max (qᵢ − q_d,ᵢ)·sign(Dᵢ) (Dᵢ = q_d,ᵢ − q₀,ᵢ; 0 when never past) and its
/// settling time, the last time the joint entered its settling band
/// ([`settle_band`]) for good. Both are read on each step's dense output every 1 ms
/// ([`Step::scan`]), and each entry into the band is bisected to 0.1 µs: a step's end
/// alone would quantise them to the step. (An output grid finer than 1 ms does not
/// refine them: the scan is the resolution.)
#[derive(Debug, Clone)]
pub struct StepResponse {
    target: Vec<f64>,
    sign: Vec<f64>,
    pub band: Vec<f64>,
    pub overshoot: Vec<f64>,
    /// The last time each joint entered its band, or the last scan point it was seen
    /// outside (Some(0) when it never was outside).
    exits: Vec<Option<f64>>,
    was_outside: Vec<bool>,
}

impl StepResponse {
    pub fn new(q0: &[f64], q_d: &[f64]) -> Self {
        let step: Vec<f64> = q_d.iter().zip(q0).map(|(d, o)| d - o).collect();
        let band: Vec<f64> = step.iter().map(|d| settle_band(*d)).collect();
        let was_outside = (0..q_d.len())
            .map(|i| (q0[i] - q_d[i]).abs() > band[i])
            .collect();
        Self {
            target: q_d.to_vec(),
            sign: step.iter().map(|d| d.signum()).collect(),
            band,
            overshoot: vec![0.0; q_d.len()],
            exits: vec![Some(0.0); q_d.len()],
            was_outside,
        }
    }

    fn outside(&self, q: &[f64], i: usize) -> bool {
        (q[i] - self.target[i]).abs() > self.band[i]
    }

    fn take_overshoot(&mut self, q: &[f64]) {
        for (i, o) in self.overshoot.iter_mut().enumerate() {
            *o = o.max((q[i] - self.target[i]) * self.sign[i]);
        }
    }

    /// Each joint's settling time given the final state: its last band exit, when
    /// the run finished inside the band; `None` otherwise.
    pub fn settling_times(&self, finished: bool, q_final: &[f64]) -> Vec<Option<f64>> {
        (0..self.target.len())
            .map(|i| {
                if finished && !self.outside(q_final, i) {
                    self.exits[i]
                } else {
                    None
                }
            })
            .collect()
    }

    /// Whether every joint ends within its band.
    pub fn inside(&self, q_final: &[f64]) -> bool {
        (0..self.target.len()).all(|i| !self.outside(q_final, i))
    }
}

impl Observer for StepResponse {
    fn observe(&mut self, s: &Sample<'_>) {
        self.take_overshoot(s.q);
    }

    fn step(&mut self, step: &Step<'_>) {
        let (t0, t1) = (step.t0, step.t1);
        if t1 <= t0 {
            return;
        }
        let scan = step.scan();
        let parts = scan.len();
        for (k, s) in scan.iter().enumerate() {
            let q = s.q();
            self.take_overshoot(q);
            for i in 0..self.target.len() {
                let out = self.outside(q, i);
                if out {
                    self.exits[i] = Some(s.t);
                } else if self.was_outside[i] {
                    // It entered the band between the previous point and this one.
                    let (mut lo, mut hi) = (k as f64 / parts as f64, (k + 1) as f64 / parts as f64);
                    while (hi - lo) * (t1 - t0) > 1e-7 {
                        let mid = 0.5 * (lo + hi);
                        if self.outside(&step.q_at(mid), i) {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    self.exits[i] = Some(t0 + hi * (t1 - t0));
                }
                self.was_outside[i] = out;
            }
        }
    }
}

/// The run on a fixed time grid, read from the dense output (t, q, q̇, u, and ν for
/// the Lyapunov function).
#[derive(Debug, Clone)]
pub struct Resampled {
    times: Vec<f64>,
    next: usize,
    pub trajectory: Trajectory,
    /// ν at each sample (not part of the report's trajectory).
    pub nu: Vec<Vec<f64>>,
}

impl Resampled {
    /// `samples` (≥ 2) equally spaced times over [0, t_final].
    pub fn uniform(t_final: f64, samples: usize) -> Self {
        let samples = samples.max(2);
        let times = (0..samples)
            .map(|k| t_final * k as f64 / (samples - 1) as f64)
            .collect();
        Self {
            times,
            next: 0,
            trajectory: Trajectory {
                t: Vec::with_capacity(samples),
                q: Vec::with_capacity(samples),
                qdot: Vec::with_capacity(samples),
                u: Vec::with_capacity(samples),
            },
            nu: Vec::with_capacity(samples),
        }
    }

    fn push(&mut self, s: &Sample<'_>) {
        self.trajectory.t.push(s.t);
        self.trajectory.q.push(s.q.to_vec());
        self.trajectory.qdot.push(s.qdot.to_vec());
        self.trajectory.u.push(s.u.to_vec());
        self.nu.push(s.nu.to_vec());
        self.next += 1;
    }
}

impl Observer for Resampled {
    /// Takes the sample at t = 0 (the engine's first call); later samples come from
    /// the steps' dense output.
    fn observe(&mut self, s: &Sample<'_>) {
        if self.next == 0 && self.times.first().is_some_and(|t0| *t0 <= s.t + 1e-12) {
            self.push(s);
        }
    }

    fn step(&mut self, step: &Step<'_>) {
        while self.next > 0
            && self.next < self.times.len()
            && self.times[self.next] <= step.t1 + 1e-12
        {
            let s = step.sample_at_time(self.times[self.next]);
            self.push(&s.view());
        }
    }
}

/// Tracking-error metrics: the joint error norm ‖q − q_d‖ and, when a model is given,
/// the Cartesian error norm ‖p(q) − p(q_d)‖ of its tip, over time (at step ends).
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
    fn observe(&mut self, s: &Sample<'_>) {
        let (q, r) = (s.q, s.q_d);
        let e: f64 = q
            .iter()
            .zip(r)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        self.t.push(s.t);
        self.joint.push(e);
        if let Some(m) = self.tip_model {
            let d = crate::model::dynamics::tip_position(m, q)
                - crate::model::dynamics::tip_position(m, r);
            self.cartesian.push(d.norm());
        }
        if s.t >= self.arrival {
            for (i, o) in self.overshoot.iter_mut().enumerate().take(q.len()) {
                let past = (q[i] - self.target[i]) * self.step[i].signum();
                *o = o.max(past);
            }
        }
    }
}

/// The run about every `every` seconds: at the first step end at least `every`
/// after the last one recorded (t, q, q_d and u).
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
    fn observe(&mut self, s: &Sample<'_>) {
        if s.t + 1e-12 < self.next {
            return;
        }
        self.next = s.t + self.every;
        self.t.push(s.t);
        self.q.push(s.q.to_vec());
        self.q_d.push(s.q_d.to_vec());
        self.u.push(s.u.to_vec());
    }
}
