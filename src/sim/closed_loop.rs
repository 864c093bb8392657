//! The closed-loop engine: one integration loop for every controller gaintune
//! simulates (issue #15).
//!
//! Three pieces meet here and nowhere else:
//! - the **plant** ([`Plant`]): the model's forward dynamics (ABA, or a closed form),
//!   with the actuator's torque limit and the joints' friction;
//! - the **controller** behind one interface ([`LoopController`]): the reference it
//!   tracks, its own state, a discrete level updated at its own rate (every Δ s, what
//!   is held until the next update) and the torque it commands in between;
//! - the **observers** ([`Observer`]), which gather every metric: they see each
//!   sample, each update and each accepted step with its dense output. The loop
//!   itself computes no metric.
//!
//! State x = (q, q̇, ν, τ_m, c) with ν the controller's integral state, of the
//! controller's own dimension (`integral_states`: one per joint, ν̇ᵢ =
//! `integral_rate`(qᵢ − q_d,ᵢ(t)), for the joint-space laws; m task errors for the
//! task-space PID), τ_m the motors' delivered torques when the plant
//! has motors ([`MotorLag`]; absent otherwise), and c the running costs ([`Integrand`]s, such as
//! Kasac's I₁ and I₂), integrated with the same scheme as the state so that a cost is
//! as accurate as the trajectory. Time is cut into segments at the controller's update
//! instants t_m = mΔ (and t_final): what is held changes only at a segment's ends, and
//! the integrator (fixed-step RK4 or adaptive DOPRI5) runs within a segment.
//!
//! A run ends early on divergence (‖x‖∞ above the budget's divergence limit,
//! normally [`super::DIVERGENCE_LIMIT`], or a non-finite state), when DOPRI5's step collapses, on its step budget, or when its
//! [`crate::work::Phase`] says stop: the reason is a value ([`StopReason`]), never a
//! panic or a hang.

use std::borrow::Cow;
use std::cell::{OnceCell, RefCell};

use nalgebra::{DMatrix, DVector};

use super::Method;
use super::integrate::{self, Budget, Interpolant, StopReason, Tolerance};
use crate::model::Model;
use crate::model::dynamics::aba;
use crate::model::presets::Planar2r;

/// Smoothing velocity of Coulomb friction, rad/s: F_c·tanh(q̇/v_s) keeps the
/// right-hand side Lipschitz.
pub const COULOMB_SMOOTHING: f64 = 1e-3;

/// Armature-controlled DC motors between the command and the joints (Arimoto–
/// Miyazaki Sec. 3, `laws::arimoto::motors`), in joint-torque units: joint k
/// receives τ_k with ε_k τ̇_k + τ_k = τ_c,k − ζ_k q̇_k, τ_c the (saturated) command;
/// with ε_k = 0, τ_k = τ_c,k − ζ_k q̇_k at once.
#[derive(Debug, Clone, PartialEq)]
pub struct MotorLag {
    /// ζ_k = (N_k K_k)²/R_k, N m s/rad: the back-EMF's damping.
    pub back_emf_damping: Vec<f64>,
    /// ε_k = L_k/R_k, s (0: no electrical state).
    pub time_constant: Vec<f64>,
    /// τ(0), N m per joint: the torque the motors deliver at t = 0 (the currents
    /// cannot jump).
    pub initial_torque: Vec<f64>,
}

impl MotorLag {
    /// The torque delivered to joint i for the saturated command `command`, at q̇ᵢ,
    /// with the electrical state `state` (used when εᵢ > 0).
    fn delivered(&self, i: usize, command: f64, qdot: f64, state: f64) -> f64 {
        match self.lag(i) {
            Some(_) => state,
            None => self.steady(i, command, qdot),
        }
    }

    /// τ̇ᵢ of the electrical state (0 for a joint without inductance).
    fn rate(&self, i: usize, command: f64, qdot: f64, state: f64) -> f64 {
        match self.lag(i) {
            Some(e) => (self.steady(i, command, qdot) - state) / e,
            None => 0.0,
        }
    }

    /// εᵢ when joint i's motor has inductance.
    fn lag(&self, i: usize) -> Option<f64> {
        self.time_constant.get(i).copied().filter(|e| *e > 0.0)
    }

    /// The torque the motor settles to: τ_c,i − ζᵢq̇ᵢ.
    fn steady(&self, i: usize, command: f64, qdot: f64) -> f64 {
        command - self.back_emf_damping.get(i).copied().unwrap_or(0.0) * qdot
    }
}

/// The simulated arm and what stands between the command and its joints.
#[derive(Debug, Clone, Copy)]
pub struct Plant<'a> {
    /// The arm (with its actual payload).
    pub model: &'a Model,
    /// The same arm in closed form (a planar 2R): its forward dynamics replace ABA
    /// when given. It must describe the same arm as `model` (tests check this).
    pub closed_form: Option<&'a Planar2r>,
    /// Actuator saturation: the applied torque is the command clamped to ±u_max,
    /// N m per joint (None: the command is delivered). With [`Self::motors`] it is the
    /// command τ_c = γv that is clamped (a voltage limit in torque units): the joint
    /// then receives the motor's torque, back-EMF included.
    pub u_max: Option<&'a [f64]>,
    /// Viscous friction per joint, N m s/rad (empty: none).
    pub viscous: &'a [f64],
    /// Coulomb friction per joint, N m, smoothed by [`COULOMB_SMOOTHING`] (empty: none).
    pub coulomb: &'a [f64],
    /// A constant torque against the joints (Arimoto–Miyazaki's bias: f ∋ d enters as
    /// ṗ = … − f), N m per joint (empty: none).
    pub bias: &'a [f64],
    /// DC motors between the (saturated) command and the joints (None: the command
    /// is the joint torque).
    pub motors: Option<&'a MotorLag>,
}

impl<'a> Plant<'a> {
    /// The arm alone: torque delivered, no friction.
    pub fn rigid(model: &'a Model) -> Self {
        Self {
            model,
            closed_form: None,
            u_max: None,
            viscous: &[],
            coulomb: &[],
            bias: &[],
            motors: None,
        }
    }

    /// The command `u` clamped to ±u_max.
    fn saturated(&self, i: usize, u: f64) -> f64 {
        match self.u_max {
            Some(l) => u.clamp(-l[i], l[i]),
            None => u,
        }
    }

    /// q̈ for the command `u` at (q, q̇): saturation, then friction, then the
    /// forward dynamics. `None` when M(q) is singular.
    pub fn acceleration(&self, q: &[f64], qdot: &[f64], u: &[f64]) -> Option<DVector<f64>> {
        self.acceleration_with(q, qdot, u, &[])
    }

    /// The number of electrical states the plant adds to the loop's state.
    fn motor_states(&self, n: usize) -> usize {
        if self.motors.is_some() { n } else { 0 }
    }

    /// τ̇ of the motors' electrical states, `motor` (empty without motors).
    fn motor_rates(&self, qdot: &[f64], u: &[f64], motor: &[f64]) -> Vec<f64> {
        match self.motors {
            Some(m) => (0..motor.len())
                .map(|i| m.rate(i, self.saturated(i, u[i]), qdot[i], motor[i]))
                .collect(),
            None => Vec::new(),
        }
    }

    /// [`Self::acceleration`] with the motors' electrical states `motor` (empty
    /// without motors): saturation, the motor, friction, the forward dynamics.
    pub fn acceleration_with(
        &self,
        q: &[f64],
        qdot: &[f64],
        u: &[f64],
        motor: &[f64],
    ) -> Option<DVector<f64>> {
        let mut tau = vec![0.0; q.len()];
        let mut qddot = DVector::zeros(q.len());
        self.acceleration_into(q, qdot, u, motor, &mut tau, qddot.as_mut_slice())
            .then_some(qddot)
    }

    /// [`Plant::acceleration_with`] into `qddot`, with `tau` (one entry per joint) as
    /// scratch for the applied torque; false where the dynamics have no finite
    /// answer. The right-hand side's form: the closed-form 2R arm allocates nothing.
    pub fn acceleration_into(
        &self,
        q: &[f64],
        qdot: &[f64],
        u: &[f64],
        motor: &[f64],
        tau: &mut [f64],
        qddot: &mut [f64],
    ) -> bool {
        for (i, slot) in tau.iter_mut().enumerate() {
            *slot = {
                let command = self.saturated(i, u[i]);
                let applied = match self.motors {
                    Some(m) => {
                        m.delivered(i, command, qdot[i], motor.get(i).copied().unwrap_or(0.0))
                    }
                    None => command,
                };
                let viscous = self.viscous.get(i).map_or(0.0, |b| b * qdot[i]);
                let coulomb = match self.coulomb.get(i) {
                    Some(&c) if c != 0.0 => c * (qdot[i] / COULOMB_SMOOTHING).tanh(),
                    _ => 0.0,
                };
                applied - viscous - coulomb - self.bias.get(i).copied().unwrap_or(0.0)
            };
        }
        let solved = match (self.closed_form, q.len()) {
            (Some(cf), 2) => cf
                .forward_dynamics([q[0], q[1]], [qdot[0], qdot[1]], [tau[0], tau[1]])
                .map(|a| qddot.copy_from_slice(&a)),
            _ => aba(self.model, q, qdot, tau).map(|a| qddot.copy_from_slice(a.as_slice())),
        };
        solved.is_some()
    }
}

/// A controller in the loop: regulation laws (with or without a zero-order hold) and
/// Bestaoui's two-level regulators alike.
pub trait LoopController {
    /// Its update period Δ, s (`None`: it has no discrete level and is updated once,
    /// at t = 0).
    fn period(&self) -> Option<f64>;
    /// The discrete level at t = mΔ: recompute what is held until the next update,
    /// from the measured state (q, q̇) and the integral state ν.
    fn update(&mut self, t: f64, q: &[f64], qdot: &[f64], nu: &[f64]);
    /// The commanded torque at time t (the continuous level), N m (N for a prismatic
    /// joint) per joint.
    fn torque(&self, t: f64, q: &[f64], qdot: &[f64], nu: &[f64]) -> Vec<f64>;
    /// [`LoopController::torque`] written into `out`, what the right-hand side calls
    /// (issue #30: overridden where the torque needs no vector of its own).
    fn torque_into(&self, t: f64, q: &[f64], qdot: &[f64], nu: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&self.torque(t, q, qdot, nu));
    }
    /// The reference it tracks: q_d(t), q̇_d(t), q̈_d(t).
    fn reference(&self, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>);
    /// q_d(t) alone, what the right-hand side needs (ν̇ and the running costs):
    /// borrowed when the target is constant, so the hot loop does not allocate for it.
    fn target(&self, t: f64) -> Cow<'_, [f64]> {
        Cow::Owned(self.reference(t).0)
    }
    /// ν̇ᵢ for the joint error eᵢ = qᵢ − q_d,ᵢ(t). Default: eᵢ (ν = ∫e dt).
    fn integral_rate(&self, error: f64) -> f64 {
        error
    }
    /// The dimension of the integral state ν for an arm of `n` joints. Default `n`
    /// (one integral per joint); a task-space law integrates its m task errors.
    fn integral_states(&self, n: usize) -> usize {
        n
    }
    /// ν̇ at (t, q), written into `rate` (length [`Self::integral_states`]); `target`
    /// is [`Self::target`]`(t)`. Default: [`Self::integral_rate`]`(qᵢ − q_d,ᵢ)` per joint.
    fn integral_rates(&self, _t: f64, q: &[f64], target: &[f64], rate: &mut [f64]) {
        for (i, r) in rate.iter_mut().enumerate() {
            *r = self.integral_rate(q[i] - target[i]);
        }
    }
    /// The loop's linear part, for an implicit integrator's Jacobian (issue #30):
    /// u = ĝ(q) − K_P q̃ − K_D q̇ − K_I ν with diagonal gains, ν̇ = q̃, the target
    /// constant, ĝ the plant's gravity (`LinearGains::compensates_gravity`) or none.
    /// None (the default): the integrator differences the loop.
    fn linear_gains(&self) -> Option<LinearGains> {
        None
    }
}

/// Diagonal gains of a loop's linear part ([`LoopController::linear_gains`]), per
/// joint: K_P N m/rad, K_D N m s/rad, K_I N m/(rad s).
#[derive(Debug, Clone, PartialEq)]
pub struct LinearGains {
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
    pub ki: Vec<f64>,
    /// Whether u adds the gravity compensation ĝ(q) (taken as the plant's g(q) in the
    /// Jacobian: at a payload end it is the nominal arm's, close to it).
    pub compensates_gravity: bool,
}

/// The Jacobian ode23s steps with when the loop's linear part is known
/// ([`LoopController::linear_gains`]), for the state (q, q̇, ν, costs) at `x` with
/// q̈ = `f0`'s: ∂q̇/∂q̇ = I, ∂ν̇/∂q = I, and the forward dynamics' derivatives by the
/// inverse dynamics' (Carpentier–Mansard: ∂FD/∂x = −M⁻¹ ∂ID/∂x at (q, q̇, q̈)):
/// ∂q̈/∂q = −M⁻¹(K_P + ∂ID/∂q), ∂q̈/∂q̇ = −M⁻¹(K_D + F_v + F_c′ + ∂ID/∂q̇),
/// ∂q̈/∂ν = −M⁻¹K_I, where ID = M(q)q̈ + C(q, q̇)q̇ (+ g(q) when u has no ĝ), its
/// derivatives by forward differences of the RNEA (2n inverse dynamics, no forward
/// one). Used only while no command is at its limit (the run's Jacobian closure
/// checks: a saturated row has no gains, and a stiffness the loop lacks misleads
/// ode23s's error estimate), else the loop is differenced. A term this leaves out
/// costs steps, not accuracy (a W-method keeps its order with any matrix,
/// Shampine–Reichelt Sec. 3.1). Measured on the xArm7's 4 s run
/// (`examples/stiff_sim.rs`): without ∂ID/∂q (the ∂M/∂q·q̈ of a moving arm) 3.8 times
/// the steps, without ∂ID/∂q̇ 1.9 times. False (difference the loop
/// instead) with motors, integral states other than one per joint, or M(q) not
/// positive definite.
fn linear_jacobian(
    plant: &Plant<'_>,
    gains: &LinearGains,
    n: usize,
    k: usize,
    x: &DVector<f64>,
    f0: &DVector<f64>,
    j: &mut DMatrix<f64>,
) -> bool {
    if plant.motors.is_some() || k != n || gains.kp.len() != n || x.len() < 3 * n {
        return false;
    }
    let (q, qdot) = (&x.as_slice()[..n], &x.as_slice()[n..2 * n]);
    let qddot = &f0.as_slice()[n..2 * n];
    let m = crate::model::dynamics::mass_matrix(plant.model, q);
    let Some(chol) = m.cholesky() else {
        return false;
    };
    let minv = chol.inverse();
    let gravity = !gains.compensates_gravity;
    let id = |q: &[f64], qdot: &[f64]| {
        crate::model::dynamics::rnea_generic(plant.model, q, qdot, qddot, gravity)
    };
    let base = id(q, qdot);
    // ∂ID/∂q and ∂ID/∂q̇, with the loop's own terms: d_q = K_P + ∂ID/∂q,
    // d_v = K_D + F_v + F_c′ + ∂ID/∂q̇.
    let mut d_q = DMatrix::<f64>::zeros(n, n);
    let mut d_v = DMatrix::<f64>::zeros(n, n);
    let root_eps = f64::EPSILON.sqrt();
    let mut probe = q.to_vec();
    for c in 0..n {
        let delta = root_eps * q[c].abs().max(1.0);
        probe[c] = q[c] + delta;
        let delta = probe[c] - q[c];
        let moved = id(&probe, qdot);
        for r in 0..n {
            d_q[(r, c)] = (moved[r] - base[r]) / delta;
        }
        probe[c] = q[c];
        d_q[(c, c)] += gains.kp[c];
    }
    let mut probe = qdot.to_vec();
    for c in 0..n {
        let delta = root_eps * qdot[c].abs().max(1.0);
        probe[c] = qdot[c] + delta;
        let delta = probe[c] - qdot[c];
        let moved = id(q, &probe);
        for r in 0..n {
            d_v[(r, c)] = (moved[r] - base[r]) / delta;
        }
        probe[c] = qdot[c];
        let viscous = plant.viscous.get(c).copied().unwrap_or(0.0);
        let coulomb = match plant.coulomb.get(c) {
            Some(&fc) if fc != 0.0 => {
                let t = (qdot[c] / COULOMB_SMOOTHING).tanh();
                fc / COULOMB_SMOOTHING * (1.0 - t * t)
            }
            _ => 0.0,
        };
        d_v[(c, c)] += gains.kd[c] + viscous + coulomb;
    }
    let a_q = &minv * &d_q;
    let a_v = &minv * &d_v;
    j.fill(0.0);
    for i in 0..n {
        j[(i, n + i)] = 1.0;
        j[(2 * n + i, i)] = 1.0;
    }
    for r in 0..n {
        for c in 0..n {
            j[(n + r, c)] = -a_q[(r, c)];
            j[(n + r, n + c)] = -a_v[(r, c)];
            j[(n + r, 2 * n + c)] = -minv[(r, c)] * gains.ki[c];
        }
    }
    true
}

/// The closed loop at one instant, as observers see it.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// Time, s.
    pub t: f64,
    pub q: &'a [f64],
    pub qdot: &'a [f64],
    /// The controller's integral state.
    pub nu: &'a [f64],
    /// The reference q_d(t).
    pub q_d: &'a [f64],
    /// The commanded torque (before saturation), N m per joint.
    pub u: &'a [f64],
}

/// A [`Sample`] that owns its values (one evaluated on a step's dense output).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OwnedSample {
    pub t: f64,
    pub q: Vec<f64>,
    pub qdot: Vec<f64>,
    pub nu: Vec<f64>,
    pub q_d: Vec<f64>,
    pub u: Vec<f64>,
}

impl OwnedSample {
    pub fn view(&self) -> Sample<'_> {
        Sample {
            t: self.t,
            q: &self.q,
            qdot: &self.qdot,
            nu: &self.nu,
            q_d: &self.q_d,
            u: &self.u,
        }
    }
}

/// One accepted step [t₀, t₁] with its dense output (RK4: cubic Hermite; DOPRI5:
/// its 4th-order continuous extension).
pub struct Step<'a> {
    pub t0: f64,
    pub t1: f64,
    /// The loop at t₁ (the state the step reached).
    pub end: &'a OwnedSample,
    end_state: &'a DVector<f64>,
    n: usize,
    /// The integral state's dimension.
    k: usize,
    interpolant: &'a Interpolant<'a>,
    controller: &'a dyn LoopController,
    /// The step read every [`SCAN_SPACING`] (shared by the observers that scan it).
    scan: OnceCell<Vec<ScanPoint>>,
    /// The points of earlier steps' scans, whose state vectors this one's reuses
    /// (issue #30: no allocation per point once the run has its longest scan).
    pool: &'a RefCell<Vec<ScanPoint>>,
}

impl Drop for Step<'_> {
    fn drop(&mut self) {
        if let Some(points) = self.scan.take() {
            *self.pool.borrow_mut() = points;
        }
    }
}

/// One point of [`Step::scan`]: the interpolated state (a scan has about a thousand
/// points per simulated second, so it holds no more).
#[derive(Debug, Clone)]
pub struct ScanPoint {
    pub t: f64,
    x: DVector<f64>,
    n: usize,
}

impl ScanPoint {
    pub fn q(&self) -> &[f64] {
        &self.x.as_slice()[..self.n]
    }
}

/// The spacing of [`Step::scan`], s: 1 ms (the settling time's first resolution,
/// [`super::SETTLE_RESOLUTION`]).
pub const SCAN_SPACING: f64 = super::SETTLE_RESOLUTION;

impl Step<'_> {
    /// q at θ ∈ [0, 1] of the step (the cheap part of a sample: no torque, no
    /// reference).
    pub fn q_at(&self, theta: f64) -> Vec<f64> {
        if theta >= 1.0 {
            return self.end.q.clone();
        }
        let x = self.interpolant.at(theta);
        x.as_slice()[..self.n].to_vec()
    }

    /// The step at θₖ = k/K, k = 1..K, K = ⌈(t₁ − t₀)/[`SCAN_SPACING`]⌉ (the last is
    /// [`Step::end`]): computed once per step, however many observers read it.
    pub fn scan(&self) -> &[ScanPoint] {
        self.scan.get_or_init(|| {
            let span = self.t1 - self.t0;
            // A step of exactly the spacing (RK4's default 1 ms, give or take a
            // rounding) is one part, not two.
            let parts = ((span / SCAN_SPACING) * (1.0 - 1e-9))
                .ceil()
                .clamp(1.0, 1e6) as usize;
            let mut points = std::mem::take(&mut *self.pool.borrow_mut());
            points.truncate(parts);
            while points.len() < parts {
                points.push(ScanPoint {
                    t: 0.0,
                    x: DVector::zeros(self.end_state.len()),
                    n: self.n,
                });
            }
            for (i, point) in points.iter_mut().enumerate() {
                let k = i + 1;
                let theta = k as f64 / parts as f64;
                if k == parts {
                    point.x.copy_from(self.end_state);
                } else {
                    self.interpolant.at_into(theta, &mut point.x);
                }
                point.t = self.t0 + theta * span;
                point.n = self.n;
            }
            points
        })
    }

    /// (q, q̇, ν) at a point of the scan.
    pub fn state_at<'p>(&self, point: &'p ScanPoint) -> (&'p [f64], &'p [f64], &'p [f64]) {
        let (s, n) = (point.x.as_slice(), self.n);
        (&s[..n], &s[n..2 * n], &s[2 * n..2 * n + self.k])
    }

    /// The commanded torque at a point of the scan, N m per joint.
    pub fn torque_at(&self, point: &ScanPoint) -> Vec<f64> {
        let (s, n) = (point.x.as_slice(), self.n);
        self.controller
            .torque(point.t, &s[..n], &s[n..2 * n], &s[2 * n..2 * n + self.k])
    }

    /// The whole sample at time `t` ∈ [t₀, t₁] (θ is clamped into the step; `t`
    /// itself is kept).
    pub fn sample_at_time(&self, t: f64) -> OwnedSample {
        let theta = if self.t1 > self.t0 {
            ((t - self.t0) / (self.t1 - self.t0)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let x = self.interpolant.at(theta);
        sample(self.controller, self.n, self.k, t, &x)
    }
}

/// [`sample`] into `out`, reusing its vectors: the same numbers, no allocation once
/// they have their lengths.
fn sample_into(
    controller: &dyn LoopController,
    n: usize,
    k: usize,
    t: f64,
    x: &DVector<f64>,
    out: &mut OwnedSample,
) {
    let s = x.as_slice();
    let (q, qdot, nu) = (&s[..n], &s[n..2 * n], &s[2 * n..2 * n + k]);
    out.t = t;
    for (v, from) in [(&mut out.q, q), (&mut out.qdot, qdot), (&mut out.nu, nu)] {
        v.clear();
        v.extend_from_slice(from);
    }
    out.q_d.clear();
    out.q_d.extend_from_slice(&controller.target(t));
    out.u.resize(n, 0.0);
    controller.torque_into(t, q, qdot, nu, &mut out.u);
}

/// The loop at time `t` in state `x`, for `n` joints and `k` integral states.
fn sample(
    controller: &dyn LoopController,
    n: usize,
    k: usize,
    t: f64,
    x: &DVector<f64>,
) -> OwnedSample {
    let mut out = OwnedSample::default();
    sample_into(controller, n, k, t, x, &mut out);
    out
}

/// Gathers metrics from a run. The engine calls, in time order: `observe` at t = 0
/// (after the first update) and at the end of every accepted step, `step` for every
/// accepted step (before `observe` at its end), and `after_update` right after each
/// discrete update after t = 0. A step that is rejected or diverges is not shown.
pub trait Observer {
    /// The loop at a step's end (and at t = 0).
    fn observe(&mut self, sample: &Sample<'_>);

    /// The loop right after a discrete update at t (u(mΔ⁺): what is held jumps there,
    /// the state does not). Default: ignored; torque monitors take it.
    fn after_update(&mut self, _sample: &Sample<'_>) {}

    /// An accepted step with its dense output, for what must be located between step
    /// ends (settling times, resampling). Default: ignored.
    fn step(&mut self, _step: &Step<'_>) {}
}

/// A running cost ċ = rate(q, q̇, q_d) integrated alongside the state.
pub trait Integrand {
    /// ċ at (q, q̇) and the target q_d; `nu_rate` is the ν̇ the same right-hand side
    /// computed (`LoopController::integral_rates`), for a cost that shares its terms.
    fn rate(&self, q: &[f64], qdot: &[f64], q_d: &[f64], nu_rate: &[f64]) -> f64;
}

/// How a run is integrated and when it must stop.
#[derive(Debug, Clone, Copy)]
pub struct Settings<'a> {
    /// Simulated time, s.
    pub t_final: f64,
    pub method: Method,
    /// Step budget (per segment: with a discrete level, per Δ), deadline and
    /// divergence limit.
    pub budget: Budget<'a>,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub stop: StopReason,
    /// The time reached, s.
    pub t_end: f64,
    pub steps: usize,
    pub rejected_steps: usize,
    pub evaluations: usize,
    pub dt_min: Option<f64>,
    pub dt_max: Option<f64>,
    /// Controller updates (discrete-level instants, t = 0 included).
    pub updates: usize,
    /// The last state reached (the last finite one on divergence).
    pub q: Vec<f64>,
    pub qdot: Vec<f64>,
    pub nu: Vec<f64>,
    /// Each [`Integrand`]'s integral over [0, t_end], in the order given.
    pub integrals: Vec<f64>,
}

/// The end of segment m (1, 2, ...): mΔ, or t_final without a discrete level.
fn segment_end(m: u64, period: Option<f64>, t_final: f64) -> f64 {
    match period {
        Some(p) => (m as f64 * p).min(t_final),
        None => t_final,
    }
}

/// Simulates `controller` on `plant` from rest at `q0` (ν = 0, c = 0), telling every
/// observer what happens. An RK4 step must suit the loop's fastest pole (|λ|·δ ≤
/// 2.785); one that does not ends as `Diverged`.
pub fn run(
    plant: &Plant<'_>,
    controller: &mut dyn LoopController,
    q0: &[f64],
    settings: &Settings<'_>,
    integrands: &[&dyn Integrand],
    observers: &mut [&mut dyn Observer],
) -> Run {
    let n = plant.model.dof();
    // x = (q, q̇, ν, τ_motor, c): ν of the controller's dimension k, the motors'
    // electrical states, then the costs.
    let k = controller.integral_states(n);
    let motor_at = 2 * n + k;
    let motors = plant.motor_states(n);
    let costs = motor_at + motors;
    let width = costs + integrands.len();
    let mut x = DVector::zeros(width);
    for i in 0..n.min(q0.len()) {
        x[i] = q0[i];
    }
    if let Some(m) = plant.motors {
        for i in 0..motors {
            x[motor_at + i] = m.initial_torque.get(i).copied().unwrap_or(0.0);
        }
    }
    let split = |x: &DVector<f64>| {
        let s = x.as_slice();
        (
            s[..n].to_vec(),
            s[n..2 * n].to_vec(),
            s[2 * n..motor_at].to_vec(),
        )
    };
    let period = controller.period().filter(|p| p.is_finite() && *p > 0.0);
    {
        let (q, qdot, nu) = split(&x);
        controller.update(0.0, &q, &qdot, &nu);
    }
    let mut updates = 1usize;
    {
        let s = sample(&*controller, n, k, 0.0, &x);
        for o in observers.iter_mut() {
            o.observe(&s.view());
        }
    }
    let mut t = 0.0;
    let mut totals = (0usize, 0usize, 0usize, f64::INFINITY, 0.0f64);
    let mut stop = StopReason::Finished;
    let mut t_end = 0.0;
    let mut h_next = 1e-4;
    // Segment m ends at (m + 1)Δ (and at t_final), counted by an integer: a time
    // recomputed from the last one by floor(t/Δ) could round back onto itself at
    // large t/Δ (a review found a 1 MHz rate stuck at t = 32 s, forever, since an
    // empty segment checks no budget).
    let mut segment = 0u64;
    // The right-hand side's scratch: the commanded torque u, then the applied τ; and
    // each accepted step's end, state and sample, refilled in place (issue #30).
    let mut scratch = vec![0.0; 2 * n];
    let mut end_state = DVector::zeros(width);
    let mut end = OwnedSample::default();
    let scan_pool = RefCell::new(Vec::new());
    while t < settings.t_final && stop == StopReason::Finished {
        segment += 1;
        let t_next = segment_end(segment, period, settings.t_final);
        if t_next <= t {
            continue;
        }
        if settings
            .budget
            .phase
            .as_ref()
            .is_some_and(|ph| ph.should_stop())
        {
            stop = StopReason::Budget;
            break;
        }
        let ctrl: &dyn LoopController = &*controller;
        let mut rhs = |t: f64, x: &DVector<f64>, dx: &mut DVector<f64>| {
            let s = x.as_slice();
            let (q, qdot, nu) = (&s[..n], &s[n..2 * n], &s[2 * n..motor_at]);
            let (u, tau) = scratch.split_at_mut(n);
            ctrl.torque_into(t, q, qdot, nu, u);
            let r = ctrl.target(t);
            let motor = &s[motor_at..costs];
            dx.fill(0.0);
            if !plant.acceleration_into(q, qdot, u, motor, tau, &mut dx.as_mut_slice()[n..2 * n]) {
                dx.fill(f64::NAN);
                return;
            }
            dx.as_mut_slice()[..n].copy_from_slice(qdot);
            let u: &[f64] = u;
            ctrl.integral_rates(t, q, &r, &mut dx.as_mut_slice()[2 * n..motor_at]);
            for (i, rate) in plant.motor_rates(qdot, u, motor).into_iter().enumerate() {
                dx[motor_at + i] = rate;
            }
            let (head, cost_rates) = dx.as_mut_slice().split_at_mut(costs);
            let nu_rate = &head[2 * n..motor_at];
            for (slot, c) in cost_rates.iter_mut().zip(integrands) {
                *slot = c.rate(q, qdot, &r, nu_rate);
            }
        };
        let mut dense = |t0: f64, t1: f64, p: &Interpolant<'_>| {
            p.at_into(1.0, &mut end_state);
            sample_into(ctrl, n, k, t1, &end_state, &mut end);
            let (end, end_state) = (&end, &end_state);
            let step = Step {
                t0,
                t1,
                end,
                end_state,
                n,
                k,
                interpolant: p,
                controller: ctrl,
                scan: OnceCell::new(),
                pool: &scan_pool,
            };
            for o in observers.iter_mut() {
                o.step(&step);
            }
            for o in observers.iter_mut() {
                o.observe(&end.view());
            }
        };
        let budget = &settings.budget;
        let stats = match settings.method {
            Method::Rk4 { dt } => {
                integrate::rk4(&mut rhs, t, t_next, &mut x, dt, budget, &mut dense)
            }
            Method::Dopri5 { rtol, atol } => {
                let (s, h) = integrate::dopri5(
                    &mut rhs,
                    t,
                    t_next,
                    &mut x,
                    Tolerance { rtol, atol },
                    h_next,
                    budget,
                    &mut dense,
                );
                h_next = h;
                s
            }
            Method::Rosenbrock23 { rtol, atol } => {
                let linear = ctrl.linear_gains();
                let mut command = vec![0.0; n];
                let mut jac = |t: f64,
                               x: &DVector<f64>,
                               f0: &DVector<f64>,
                               j: &mut DMatrix<f64>| {
                    let Some(g) = linear.as_ref() else {
                        return false;
                    };
                    // A command at its limit has no gains in its row: the loop's
                    // J there is not the linear part's (review of issue #30: the
                    // spurious stiffness cost 90 times the steps), so the
                    // integrator differences the loop instead.
                    let s = x.as_slice();
                    ctrl.torque_into(t, &s[..n], &s[n..2 * n], &s[2 * n..motor_at], &mut command);
                    let saturated = plant
                        .u_max
                        .is_some_and(|limit| command.iter().zip(limit).any(|(u, m)| u.abs() >= *m));
                    !saturated && linear_jacobian(plant, g, n, k, x, f0, j)
                };
                let (s, h) = integrate::rosenbrock23(
                    &mut rhs,
                    &mut jac,
                    t,
                    t_next,
                    &mut x,
                    Tolerance { rtol, atol },
                    h_next,
                    budget,
                    &mut dense,
                );
                h_next = h;
                s
            }
        };
        totals.0 += stats.steps;
        totals.1 += stats.rejected;
        totals.2 += stats.evaluations;
        if stats.steps > 0 {
            totals.3 = totals.3.min(stats.dt_min);
            totals.4 = totals.4.max(stats.dt_max);
        }
        stop = stats.stop;
        t_end = stats.t_end;
        t = t_next;
        if stop == StopReason::Finished && period.is_some() && t < settings.t_final {
            let (q, qdot, nu) = split(&x);
            controller.update(t, &q, &qdot, &nu);
            updates += 1;
            let s = sample(&*controller, n, k, t, &x);
            for o in observers.iter_mut() {
                o.after_update(&s.view());
            }
        }
    }
    let (q, qdot, nu) = split(&x);
    Run {
        stop,
        t_end,
        steps: totals.0,
        rejected_steps: totals.1,
        evaluations: totals.2,
        dt_min: totals.3.is_finite().then_some(totals.3),
        dt_max: (totals.4 > 0.0).then_some(totals.4),
        updates,
        q,
        qdot,
        nu,
        integrals: x.as_slice()[costs..].to_vec(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::dynamics::gravity_torque;
    use crate::model::presets::Planar2r;

    /// PD with exact gravity compensation on a moving target (a test controller,
    /// not a law): u = g(q) − K_P(q − q_d(t)) − K_D(q̇ − q̇_d(t)), with a discrete
    /// level that counts its updates.
    struct Pd<'a> {
        model: &'a Model,
        period: Option<f64>,
        updates: Vec<f64>,
    }

    impl LoopController for Pd<'_> {
        fn period(&self) -> Option<f64> {
            self.period
        }
        fn update(&mut self, t: f64, _q: &[f64], _qdot: &[f64], _nu: &[f64]) {
            self.updates.push(t);
        }
        fn torque(&self, t: f64, q: &[f64], qdot: &[f64], _nu: &[f64]) -> Vec<f64> {
            let (r, rd, _) = self.reference(t);
            let g = gravity_torque(self.model, q);
            (0..2)
                .map(|i| g[i] - 100.0 * (q[i] - r[i]) - 20.0 * (qdot[i] - rd[i]))
                .collect()
        }
        fn reference(&self, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
            let w = 2.0;
            (
                vec![0.3 * (w * t).sin(), 0.2],
                vec![0.3 * w * (w * t).cos(), 0.0],
                vec![-0.3 * w * w * (w * t).sin(), 0.0],
            )
        }
    }

    /// Records the order of the engine's calls.
    #[derive(Default)]
    struct Calls {
        log: Vec<(&'static str, f64)>,
    }

    impl Observer for Calls {
        fn observe(&mut self, s: &Sample<'_>) {
            self.log.push(("observe", s.t));
        }
        fn after_update(&mut self, s: &Sample<'_>) {
            self.log.push(("update", s.t));
        }
        fn step(&mut self, step: &Step<'_>) {
            self.log.push(("step", step.t1));
        }
    }

    struct One;
    impl Integrand for One {
        fn rate(&self, _q: &[f64], _qdot: &[f64], _q_d: &[f64], _nu_rate: &[f64]) -> f64 {
            1.0
        }
    }

    fn settings(method: Method) -> Settings<'static> {
        Settings {
            t_final: 1.0,
            method,
            budget: Budget {
                max_steps: 1_000_000,
                phase: None,
                divergence_limit: super::super::DIVERGENCE_LIMIT,
            },
        }
    }

    /// Regression: the segment ends were recomputed as (⌊t/Δ + 1e-9⌋ + 1)Δ from the
    /// last one, which at a 1 MHz rate rounds back onto itself at t = 32 s, and the
    /// run then never ended (a zero-length segment checks no budget). Counted by an
    /// integer they always advance.
    #[test]
    fn segment_ends_always_advance_at_a_megahertz_rate() {
        let p = 1e-6;
        let old = |t: f64| ((t / p + 1e-9).floor() + 1.0) * p;
        let stuck = (31_999_990u64..32_000_100)
            .map(|m| m as f64 * p)
            .any(|t| old(t) <= t);
        assert!(
            stuck,
            "the old formula's failure is no longer reproduced here"
        );
        let mut last = 0.0;
        for m in 31_999_990u64..32_000_100 {
            let t = segment_end(m, Some(p), 3600.0);
            assert!(t > last, "segment {m}: {t} after {last}");
            last = t;
        }
        assert_eq!(segment_end(5, None, 2.0), 2.0);
        assert_eq!(segment_end(5_000_000, Some(p), 2.0), 2.0);
    }

    #[test]
    fn updates_fall_on_multiples_of_the_period_and_observers_see_them_in_order() {
        let model = Planar2r::PELICAN.model("pelican").expect("preset");
        let mut c = Pd {
            model: &model,
            period: Some(0.1),
            updates: Vec::new(),
        };
        let mut calls = Calls::default();
        let run = run(
            &Plant::rigid(&model),
            &mut c,
            &[0.0, 0.0],
            &settings(Method::Rk4 { dt: 0.001 }),
            &[&One],
            &mut [&mut calls],
        );
        assert_eq!(run.stop, StopReason::Finished);
        assert_eq!(run.updates, 10);
        for (k, t) in c.updates.iter().enumerate() {
            assert!((t - 0.1 * k as f64).abs() < 1e-12, "update {k} at {t}");
        }
        // ∫1 dt over the run is its length.
        assert!((run.integrals[0] - 1.0).abs() < 1e-12);
        assert_eq!(calls.log[0], ("observe", 0.0));
        // Every step is followed by the observation of its end; every update comes
        // after the observation of the step that ends there.
        for w in calls.log.windows(2) {
            if w[0].0 == "step" {
                assert_eq!(w[1].0, "observe");
                assert_eq!(w[0].1, w[1].1);
            }
            if w[1].0 == "update" {
                assert_eq!(w[0].0, "observe");
                assert!((w[0].1 - w[1].1).abs() < 1e-12);
            }
        }
        assert_eq!(calls.log.iter().filter(|e| e.0 == "update").count(), 9);
    }

    /// The closed form and ABA describe the same Pelican: the same loop on either
    /// plant, and with either integrator, ends at the same state.
    #[test]
    fn the_same_loop_on_the_closed_form_and_on_aba_agrees() {
        let model = Planar2r::PELICAN.model("pelican").expect("preset");
        let cf = Planar2r::PELICAN;
        let mut ends = Vec::new();
        for (closed_form, method) in [
            (None, Method::Rk4 { dt: 1e-3 }),
            (Some(&cf), Method::Rk4 { dt: 1e-3 }),
            (
                None,
                Method::Dopri5 {
                    rtol: 1e-10,
                    atol: 1e-12,
                },
            ),
        ] {
            let mut c = Pd {
                model: &model,
                period: None,
                updates: Vec::new(),
            };
            let plant = Plant {
                closed_form,
                ..Plant::rigid(&model)
            };
            let r = run(
                &plant,
                &mut c,
                &[0.1, -0.1],
                &settings(method),
                &[],
                &mut [],
            );
            assert_eq!(r.stop, StopReason::Finished);
            assert_eq!(r.updates, 1);
            ends.push(r.q);
        }
        for e in &ends[1..] {
            for (a, b) in e.iter().zip(&ends[0]) {
                assert!((a - b).abs() < 1e-8, "{e:?} vs {:?}", ends[0]);
            }
        }
    }

    /// Saturation and friction act between the command and the joint: a command
    /// clamped to zero leaves a gravity-free arm at rest, and the friction torques
    /// (viscous b·q̇, smoothed Coulomb F_c·tanh(q̇/v_s)) are exactly what M times
    /// the change of acceleration shows.
    #[test]
    fn saturation_and_friction_act_between_the_command_and_the_joint() {
        let model = Planar2r {
            g: 0.0,
            ..Planar2r::PELICAN
        }
        .model("flat")
        .expect("preset");
        let plant = Plant {
            u_max: Some(&[0.0, 0.0]),
            ..Plant::rigid(&model)
        };
        let a = plant
            .acceleration(&[0.3, 0.2], &[0.0, 0.0], &[50.0, -50.0])
            .expect("M ≻ 0");
        assert!(a.iter().all(|x| x.abs() < 1e-12), "{a}");
        let plant = Plant {
            viscous: &[2.0, 0.0],
            coulomb: &[0.0, 1.0],
            ..Plant::rigid(&model)
        };
        let free = Plant::rigid(&model)
            .acceleration(&[0.3, 0.2], &[1.0, 1.0], &[0.0, 0.0])
            .expect("M ≻ 0");
        let damped = plant
            .acceleration(&[0.3, 0.2], &[1.0, 1.0], &[0.0, 0.0])
            .expect("M ≻ 0");
        // Friction torque τ_f = (−2·1, −1·tanh(1/1e-3)) = (−2, −1): M(q̈_d − q̈_f) = τ_f.
        let m = crate::model::dynamics::mass_matrix(&model, &[0.3, 0.2]);
        let tau = &m * (damped - free);
        assert!(
            (tau[0] + 2.0).abs() < 1e-9 && (tau[1] + 1.0).abs() < 1e-9,
            "{tau}"
        );
    }

    /// The Jacobian ode23s steps with for a linear loop (`linear_jacobian`) is the
    /// closed loop's: against central differences of q̈ = M⁻¹(u − C q̇ − g) under
    /// u = g(q) − K_D q̇ − K_P q̃ − K_I ν on the Pelican, every block agrees, at the
    /// target and away from it, at rest and moving.
    #[test]
    fn the_linear_jacobian_is_the_loops() {
        let model = Planar2r::PELICAN.model("pelican").expect("preset");
        let plant = Plant::rigid(&model);
        let gains = LinearGains {
            kp: vec![30.0, 20.0],
            kd: vec![7.0, 3.0],
            ki: vec![5.0, 2.0],
            compensates_gravity: true,
        };
        let q_d = [0.4, -0.3];
        let qdd = |q: &[f64], qd: &[f64], nu: &[f64]| -> Vec<f64> {
            let g = gravity_torque(&model, q);
            let u: Vec<f64> = (0..2)
                .map(|i| {
                    g[i] - gains.kd[i] * qd[i] - gains.kp[i] * (q[i] - q_d[i]) - gains.ki[i] * nu[i]
                })
                .collect();
            plant
                .acceleration(q, qd, &u)
                .expect("M ≻ 0")
                .as_slice()
                .to_vec()
        };
        for state in [
            [0.4, -0.3, 0.0, 0.0, 0.0, 0.0],
            [1.1, 0.6, 0.0, 0.0, 0.2, -0.1],
            [1.1, 0.6, 2.0, -3.0, 0.2, -0.1],
        ] {
            let x = DVector::from_row_slice(&state);
            let a0 = qdd(&state[..2], &state[2..4], &state[4..]);
            let f0 = DVector::from_vec(vec![state[2], state[3], a0[0], a0[1], 0.0, 0.0]);
            let mut j = DMatrix::zeros(6, 6);
            assert!(linear_jacobian(&plant, &gains, 2, 2, &x, &f0, &mut j));
            let h = 1e-6;
            for c in 0..6 {
                let (mut up, mut down) = (x.clone(), x.clone());
                up[c] += h;
                down[c] -= h;
                let a = qdd(
                    &up.as_slice()[..2],
                    &up.as_slice()[2..4],
                    &up.as_slice()[4..],
                );
                let b = qdd(
                    &down.as_slice()[..2],
                    &down.as_slice()[2..4],
                    &down.as_slice()[4..],
                );
                for r in 0..2 {
                    let fd = (a[r] - b[r]) / (2.0 * h);
                    let analytic = j[(2 + r, c)];
                    assert!(
                        (fd - analytic).abs() <= 1e-5 * fd.abs().max(1.0),
                        "x {state:?}: d qdd{r}/d x{c}: differenced {fd}, Jacobian {analytic}"
                    );
                }
            }
            // q̇ = q̇ and ν̇ = q̃.
            assert_eq!(
                (j[(0, 2)], j[(1, 3)], j[(4, 0)], j[(5, 1)]),
                (1.0, 1.0, 1.0, 1.0)
            );
        }
    }
}
