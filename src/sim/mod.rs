//! Closed-loop simulation of a tuned controller on a model: the evidence beside the
//! certificate.
//!
//! The pieces (issue #15): [`closed_loop`] is the one integration loop (plant,
//! [`closed_loop::LoopController`], observers, running costs); [`observers`] gathers
//! the metrics; [`reference`] gives targets that move; [`tracking`] is the RK4
//! tracking run of Bestaoui's study. This module is the regulation simulator built
//! from them: [`simulate`] wraps a law's gains as a `LoopController` (with a
//! zero-order hold at `controller_rate`), observes the step response, the peak torque
//! and a resampled trajectory, integrates Kasac's I₁ = ∫q̃ᵀs(q̃)dt and I₂ = ∫‖q̇‖²dt
//! as running costs, and evaluates the law's Lyapunov function on the resampled run
//! afterwards. The plant is the model's forward dynamics (ABA, or the 2R closed form)
//! with, if asked, actuator saturation at `u_max`, viscous and Coulomb friction
//! (Coulomb smoothed as F_c·tanh(q̇/v_s), v_s = 1e-3 rad/s, so the right-hand side
//! stays Lipschitz) and a payload different from the controller's model. The target is
//! constant: the certificates are for regulation.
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

pub mod closed_loop;
pub mod friction;
pub mod integrate;
pub mod observers;
pub mod reference;
pub mod tracking;

use std::time::{Duration, Instant};

use crate::gains::Saturation;
use crate::model::Model;
use crate::model::dynamics::mass_matrix;
use closed_loop::{Integrand, LoopController, Plant};
use integrate::{Budget, StopReason};
use observers::{PeakFeedback, PeakTorque, Resampled, StepResponse};

/// Which integrator, with its settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Adaptive Dormand–Prince 5(4) with dense output.
    Dopri5 { rtol: f64, atol: f64 },
    /// Fixed-step classical RK4.
    Rk4 { dt: f64 },
    /// Adaptive ode23s (a Rosenbrock-W method, `integrate::rosenbrock23`) for stiff
    /// loops: the gravity tuner's stiff candidate runs (6–7-joint arms whose wrists
    /// hold DOPRI5 at its stability limit, `laws::arimoto::tune::STIFF_STEPS`;
    /// issue #30). Not offered in the contract.
    Rosenbrock23 { rtol: f64, atol: f64 },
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
    /// The controller: a law's validated gains (every `laws::Controller` is a
    /// [`LoopLaw`]).
    pub law: LoopGains,
    /// s(x) of I₁ (and of Kasac's integral action).
    pub saturation: Saturation,
    pub q_d: Vec<f64>,
    pub q0: Vec<f64>,
    pub tau: f64,
    pub u_max: Option<Vec<f64>>,
    pub viscous: Vec<f64>,
    pub coulomb: Vec<f64>,
    /// A constant torque against the joints, N m per joint (empty: none): the bias of
    /// Arimoto–Miyazaki (20) beyond what a payload error makes.
    pub bias: Vec<f64>,
    /// DC motors between the command and the joints (Arimoto–Miyazaki Sec. 3; None:
    /// the command is delivered).
    pub motors: Option<MotorLag>,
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

pub use closed_loop::{COULOMB_SMOOTHING, MotorLag};
/// |x|∞ beyond which a run is diverged.
/// Relative slack of the torque-limit test, 1e-9: a commanded torque that exceeds
/// u_max by rounding only (K_P = u_max/|Δ| of Kasac (57) commands u_max·(1 + 1 ulp)
/// at t = 0, review of issue #26) is within the limit.
pub const TORQUE_LIMIT_SLACK: f64 = 1e-9;

/// Whether a peak commanded torque exceeds its limit on some joint, beyond
/// [`TORQUE_LIMIT_SLACK`]: the one test of every run's `torque_limit_exceeded`.
pub fn exceeds_limit(peak: &[f64], u_max: Option<&[f64]>) -> bool {
    u_max.is_some_and(|l| {
        peak.iter()
            .zip(l)
            .any(|(p, l)| *p > *l + TORQUE_LIMIT_SLACK * l.abs())
    })
}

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

/// The sentence of a run its own time budget (`budget`, as the report names it)
/// stopped at `t_reached` of `t_final`, s: a report's `clock_cut`
/// ([`SimulationReport::budget_cut`], the task-space run's).
pub(crate) fn time_budget_sentence(budget: &str, t_reached: f64, t_final: f64) -> String {
    format!(
        "the run's time budget ({budget}) stopped it at t = {t_reached:.6} s of {t_final} s: this machine's speed decided where, and a faster one may go further"
    )
}

/// A tuning report's `clock_cut` from its candidates' runs' (`cuts`, in the order
/// run): how many their time budget stopped, with the first one's sentence.
pub(crate) fn candidates_clock_cut<'a>(
    cuts: impl IntoIterator<Item = &'a String>,
) -> Option<String> {
    let cuts: Vec<&String> = cuts.into_iter().collect();
    let first = cuts.first()?;
    Some(format!(
        "{} of the tune's candidates' simulations were stopped by their time budget, so the search may differ on another machine (the first: {first})",
        cuts.len()
    ))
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
    /// A gravity-compensated law's feedback part's peak |u − ĝ(q)| per joint, N m
    /// ([`observers::PeakFeedback`]): what an exported PID's output clamp must let
    /// through for the clamped loop to be the verified one. Absent for other laws.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak_feedback_torque: Option<Vec<f64>>,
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
    /// With DC motors that have inductance, on an arm whose base joint turns about
    /// gravity: Arimoto–Miyazaki's base-joint condition (A.10) along this run
    /// (sampled; the certificate is withheld for ε > 0 whatever it says).
    pub motor_base_joint: Option<BaseJointCondition>,
    pub integrator: IntegratorReport,
    pub trajectory: Trajectory,
    pub notes: Vec<String>,
    /// When the run's own time budget (`budget.time_limit`, a check's or tune's
    /// verification's default) stopped it before t_final: the sentence saying so,
    /// which the answer's top-level `clock_cut` carries (the machine's speed decided
    /// where the run ended, so the same request may end elsewhere on another).
    /// Absent otherwise. Not named `clock_cut`: a `simulate` answer is this report,
    /// and its top level gets the answer's `clock_cut` spliced in (a read-through
    /// found the two keys in one object of the service's bytes).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub budget_cut: Option<String>,
}

/// What the simulator asks of a control law's gains (issue #29: the simulator names
/// no law; `laws::Controller` extends this with the certificate). Implementations
/// never panic on gains their law validated.
pub trait LoopLaw: std::fmt::Debug + Send + Sync {
    /// The commanded torque u(q, q̇, ν), N m per joint.
    fn torque(&self, closed_loop: &ClosedLoop<'_>, q: &[f64], qd: &[f64], nu: &[f64]) -> Vec<f64>;

    /// [`LoopLaw::torque`] written into `out` (one entry per joint), the form the
    /// integrator's right-hand side calls: a law whose torque needs no vector of its
    /// own overrides it to allocate nothing (issue #30); the same numbers either way.
    fn torque_into(
        &self,
        closed_loop: &ClosedLoop<'_>,
        q: &[f64],
        qd: &[f64],
        nu: &[f64],
        out: &mut [f64],
    ) {
        out.copy_from_slice(&self.torque(closed_loop, q, qd, nu));
    }

    /// ν̇ᵢ for the joint error q̃ᵢ = qᵢ − q_d,ᵢ: s(q̃ᵢ) for Kasac (11), q̃ᵢ for
    /// Arimoto–Miyazaki (24).
    fn integral_rate(&self, error: f64) -> f64;

    /// Whether [`Self::integral_rate`] is exactly `saturation.eval` (Kasac's
    /// s(q̃), (11)): then I₁'s rate q̃ᵀs(q̃) reads the ν̇ the right-hand side has
    /// just computed instead of evaluating s again (issue #30: one tanh per joint;
    /// the same operations on the same numbers, so no answer changes). Default: no.
    fn integral_rate_is(&self, _saturation: Saturation) -> bool {
        false
    }

    /// The law's linear part for an implicit integrator's Jacobian (u ≈ −K_P q̃ −
    /// K_D q̇ − K_I ν, ν̇ = q̃: `closed_loop::LoopController::linear_gains`). Default:
    /// None (the integrator differences the loop).
    fn linear_gains(&self) -> Option<closed_loop::LinearGains> {
        None
    }

    /// K_D (A for Arimoto–Miyazaki), N m s/rad per joint: the damping of the loop.
    fn damping(&self) -> &[f64];

    /// The largest proportional gain per joint (K_P + K̄_P for Kasac), N m/rad: the
    /// stiffness that sets the fastest pole.
    fn stiffness(&self) -> Vec<f64>;

    /// The law's Lyapunov function at (q, q̇, ν) with the free parameter `alpha` (from
    /// the certificate), when it has one for this closed loop (e.g. Arimoto's W needs
    /// K_I > 0 when the controller's gravity model is wrong).
    fn lyapunov(
        &self,
        closed_loop: &ClosedLoop<'_>,
        alpha: f64,
        q: &[f64],
        qd: &[f64],
        nu: &[f64],
    ) -> Option<f64>;

    /// The name and equation of the function [`LoopLaw::lyapunov`] evaluates.
    fn lyapunov_function(&self) -> &'static str;
}

/// A law's validated gains, as the simulator holds them.
pub type LoopGains = std::sync::Arc<dyn LoopLaw>;

/// The closed loop a law's torque and Lyapunov function are evaluated on.
#[derive(Debug, Clone, Copy)]
pub struct ClosedLoop<'a> {
    /// The simulated arm (its actual payload).
    pub plant: &'a Model,
    /// The controller's model (gravity compensation uses its g).
    pub controller_model: &'a Model,
    /// The target posture, rad.
    pub q_d: &'a [f64],
    /// A constant torque against the plant's joints, N m per joint (empty: none).
    pub bias: &'a [f64],
    /// The plant's viscous friction, N m s/rad per joint (empty: none): a law whose
    /// Lyapunov function has the damping in it (Kasac's V₁) counts K_D + F_v, the
    /// loop's damping its certificate is evaluated on.
    pub viscous: &'a [f64],
}

impl ClosedLoop<'_> {
    /// The state's terms every law's Lyapunov function starts from: the error
    /// q̃ = q − q_d, the plant's M(q), q̇ as a vector, and the kinetic energy ½q̇ᵀMq̇.
    pub fn kinetic_terms(
        &self,
        q: &[f64],
        qd: &[f64],
    ) -> (
        Vec<f64>,
        nalgebra::DMatrix<f64>,
        nalgebra::DVector<f64>,
        f64,
    ) {
        let e: Vec<f64> = q.iter().zip(self.q_d).map(|(a, b)| a - b).collect();
        let m = crate::model::dynamics::mass_matrix(self.plant, q);
        let qdv = nalgebra::DVector::from_column_slice(qd);
        let kinetic = 0.5 * qdv.dot(&(&m * &qdv));
        (e, m, qdv, kinetic)
    }
}

/// The appendix's base-joint condition (A.10), a₁ + ζ₁ > max|ṙ₁₁|, along a run.
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct BaseJointCondition {
    /// a₁ + ζ₁: the base joint's damping and its motor's back-EMF damping, N m s/rad.
    pub damping: f64,
    /// max|ṙ₁₁| = max|Σⱼ ∂M₁₁/∂qⱼ q̇ⱼ| over the run's samples, kg m²/s: a sampled
    /// maximum of one run (evidence, not a bound).
    pub max_inertia_rate: f64,
    pub holds: bool,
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
            bias: &self.bias,
            viscous: &self.viscous,
        }
    }
}

/// |λ| of the fastest closed-loop pole, estimated at q0 and q_d from the linearised
/// loop M q̈ + K_D q̇ + K_P q̃ = 0: λ_max(M⁻¹(K_D + viscous + ζ)) + √λ_max(M⁻¹K_P),
/// ζ the motors' back-EMF damping; and at least 1/ε of the fastest motor.
pub fn fastest_pole(problem: &SimProblem) -> f64 {
    let at = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(0.0);
    let (zeta, electrical) = match &problem.motors {
        Some(m) => (
            m.back_emf_damping.clone(),
            m.time_constant
                .iter()
                .filter(|e| **e > 0.0)
                .map(|e| 1.0 / e)
                .fold(0.0, f64::max),
        ),
        None => (Vec::new(), 0.0),
    };
    let kd: Vec<f64> = problem
        .law
        .damping()
        .iter()
        .enumerate()
        .map(|(i, a)| a + at(&problem.viscous, i) + at(&zeta, i))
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
    worst.max(electrical)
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

/// A regulation law in the loop: its torque at the measured state, or, with a
/// controller rate, the torque computed at the last sample and held until the next
/// (zero-order hold). The target is constant: the certificates are for regulation.
struct Regulation<'a> {
    law: &'a LoopGains,
    closed_loop: ClosedLoop<'a>,
    /// 1/rate, s (None: continuous).
    period: Option<f64>,
    held: Option<Vec<f64>>,
}

impl LoopController for Regulation<'_> {
    fn period(&self) -> Option<f64> {
        self.period
    }
    fn update(&mut self, _t: f64, q: &[f64], qdot: &[f64], nu: &[f64]) {
        if self.period.is_some() {
            self.held = Some(self.law.torque(&self.closed_loop, q, qdot, nu));
        }
    }
    fn torque(&self, _t: f64, q: &[f64], qdot: &[f64], nu: &[f64]) -> Vec<f64> {
        match &self.held {
            Some(u) => u.clone(),
            None => self.law.torque(&self.closed_loop, q, qdot, nu),
        }
    }
    fn torque_into(&self, _t: f64, q: &[f64], qdot: &[f64], nu: &[f64], out: &mut [f64]) {
        match &self.held {
            Some(u) => out.copy_from_slice(u),
            None => self.law.torque_into(&self.closed_loop, q, qdot, nu, out),
        }
    }
    fn reference(&self, _t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = self.closed_loop.q_d.len();
        (self.closed_loop.q_d.to_vec(), vec![0.0; n], vec![0.0; n])
    }
    fn target(&self, _t: f64) -> std::borrow::Cow<'_, [f64]> {
        std::borrow::Cow::Borrowed(self.closed_loop.q_d)
    }
    fn integral_rate(&self, error: f64) -> f64 {
        self.law.integral_rate(error)
    }
    fn linear_gains(&self) -> Option<closed_loop::LinearGains> {
        // A held torque is no linear feedback between updates.
        if self.period.is_some() {
            return None;
        }
        self.law.linear_gains()
    }
}

/// I₁'s rate, q̃ᵀs(q̃) (Kasac (46)); with `reads_integral_rate`, s(q̃) is the ν̇ the
/// right-hand side computed (the law's integral rate is this saturation:
/// `LoopLaw::integral_rate_is`).
struct SaturatedErrorEnergy {
    saturation: Saturation,
    reads_integral_rate: bool,
}

impl Integrand for SaturatedErrorEnergy {
    fn rate(&self, q: &[f64], _qdot: &[f64], q_d: &[f64], nu_rate: &[f64]) -> f64 {
        if self.reads_integral_rate && nu_rate.len() == q.len() {
            return q
                .iter()
                .zip(q_d)
                .zip(nu_rate)
                .map(|((a, b), s)| (a - b) * s)
                .sum();
        }
        q.iter()
            .zip(q_d)
            .map(|(a, b)| {
                let e = a - b;
                e * self.saturation.eval(e)
            })
            .sum()
    }
}

/// I₂'s rate, ‖q̇‖².
struct KineticRate;

impl Integrand for KineticRate {
    fn rate(&self, _q: &[f64], qdot: &[f64], _q_d: &[f64], _nu_rate: &[f64]) -> f64 {
        qdot.iter().map(|v| v * v).sum()
    }
}

/// The law's Lyapunov function along a resampled run, and whether it never rose by
/// more than the integration's tolerance: relative to V there, plus a floor relative
/// to V's largest value, and an absolute one for a run that starts at rest on its
/// target (V ≈ 0 throughout): the energy ½K_P·b² of an error of one settling-band
/// floor b on every joint, times 1e-6, below anything the run resolves (the rounding
/// of the gravity compensation alone moves V by ~1e-25).
fn lyapunov_trace(
    problem: &SimProblem,
    cl: &ClosedLoop<'_>,
    alpha: f64,
    run: &Resampled,
) -> Option<(LyapunovReport, bool)> {
    let floor = 1e-6
        * 0.5
        * problem.law.stiffness().iter().map(|k| k.abs()).sum::<f64>()
        * SETTLE_BAND_FLOOR
        * SETTLE_BAND_FLOOR;
    let traj = &run.trajectory;
    let mut t = Vec::with_capacity(traj.t.len());
    let mut values: Vec<f64> = Vec::with_capacity(traj.t.len());
    let mut scale = 0.0f64;
    let mut increase = f64::NEG_INFINITY;
    let mut ok = true;
    for k in 0..traj.t.len() {
        let Some(v) = problem
            .law
            .lyapunov(cl, alpha, &traj.q[k], &traj.qdot[k], &run.nu[k])
        else {
            continue;
        };
        scale = scale.max(v.abs());
        if let Some(&prev) = values.last() {
            increase = increase.max(v - prev);
            if v > prev + 1e-6 * prev.abs() + 1e-10 * scale + floor {
                ok = false;
            }
        }
        t.push(traj.t[k]);
        values.push(v);
    }
    // One value says nothing about a trend.
    if values.len() < 2 {
        return None;
    }
    let (&initial, &last) = (values.first()?, values.last()?);
    Some((
        LyapunovReport {
            function: problem.law.lyapunov_function(),
            alpha,
            initial,
            last,
            largest_increase: if increase.is_finite() { increase } else { 0.0 },
            t,
            values,
        },
        ok,
    ))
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
    let settings = closed_loop::Settings {
        t_final: problem.t_final,
        method: problem.method,
        budget: Budget {
            max_steps: problem.max_steps,
            phase: Some(phase),
            divergence_limit: DIVERGENCE_LIMIT,
        },
    };
    let plant = Plant {
        model: &problem.plant,
        closed_form: problem.closed_form.as_ref(),
        u_max: problem.u_max.as_deref(),
        viscous: &problem.viscous,
        coulomb: &problem.coulomb,
        bias: &problem.bias,
        motors: problem.motors.as_ref(),
    };
    let cl = problem.closed_loop();
    let mut controller = Regulation {
        law: &problem.law,
        closed_loop: problem.closed_loop(),
        period: problem.controller_rate.map(|r| 1.0 / r),
        held: None,
    };
    let mut response = StepResponse::new(&problem.q0, &problem.q_d);
    let mut peak = PeakTorque::on_dense_output();
    let mut resampled = Resampled::uniform(problem.t_final, problem.samples);
    let mut feedback = problem
        .law
        .linear_gains()
        .filter(|g| g.compensates_gravity)
        .map(|g| PeakFeedback::new(g, &problem.q_d, problem.controller_rate.is_some()));
    let run = {
        let mut observers: Vec<&mut dyn closed_loop::Observer> =
            vec![&mut response, &mut peak, &mut resampled];
        if let Some(f) = feedback.as_mut() {
            observers.push(f);
        }
        closed_loop::run(
            &plant,
            &mut controller,
            &problem.q0,
            &settings,
            &[
                &SaturatedErrorEnergy {
                    saturation: problem.saturation,
                    reads_integral_rate: problem.law.integral_rate_is(problem.saturation),
                },
                &KineticRate,
            ],
            &mut observers,
        )
    };
    let t_reached = run.t_end;
    let finished = run.stop == StopReason::Finished;
    let status = match run.stop {
        StopReason::Diverged | StopReason::StepTooSmall => Status::Diverged,
        StopReason::Budget => Status::BudgetExhausted,
        StopReason::Finished if response.inside(&run.q) => Status::Settled,
        StopReason::Finished => Status::NotSettled,
    };
    let (i1, i2) = (run.integrals[0], run.integrals[1]);
    let index = i1 + problem.tau * problem.tau * i2;
    let peak = if peak.peak.len() == n {
        peak.peak
    } else {
        vec![0.0; n]
    };
    let torque_limit_exceeded = exceeds_limit(&peak, problem.u_max.as_deref());
    let mut notes = Vec::new();
    let mut clock_cut = None;
    if !problem.plant.armature.is_empty() {
        notes.push(format!(
            "the simulated arm carries the rotors' reflected inertia N²J_m = {:?} on M's diagonal (motors.rotor_inertia)",
            problem.plant.armature
        ));
    }
    match run.stop {
        StopReason::Diverged => notes.push(format!(
            "diverged at t = {t_reached:.6} s: the state left |x| ≤ {DIVERGENCE_LIMIT:e} or became non-finite"
        )),
        StopReason::StepTooSmall => notes.push(format!(
            "diverged at t = {t_reached:.6} s: dopri5's step fell below its minimum"
        )),
        StopReason::Budget => notes.push(match phase.cut_note() {
            Some(cut) => format!("stopped at t = {t_reached:.6} s: {cut}"),
            None if phase.own_budget_ran_out() => {
                let sentence = time_budget_sentence(
                    &format!("{} s, budget.time_limit", problem.time_limit.as_secs_f64()),
                    t_reached,
                    problem.t_final,
                );
                clock_cut = Some(sentence.clone());
                format!("stopped at t = {t_reached:.6} s: {sentence}")
            }
            None => format!(
                "stopped at t = {t_reached:.6} s: its step budget (budget.max_steps, {}) ran out",
                problem.max_steps
            ),
        }),
        StopReason::Finished => {}
    }
    let mut lyapunov = None;
    let lyapunov_nonincreasing = match problem.alpha {
        None => {
            notes.push(
                "lyapunov_nonincreasing is null: no certified α (the gains are not certified)"
                    .into(),
            );
            None
        }
        Some(_) if !finished => None,
        Some(a) => match lyapunov_trace(problem, &cl, a, &resampled) {
            Some((report, ok)) => {
                if problem.u_max.is_some() && torque_limit_exceeded {
                    notes.push("the torque limit saturated the actuators: the Lyapunov argument assumes the commanded torque is applied".into());
                }
                lyapunov = Some(report);
                Some(ok)
            }
            None => {
                notes.push("lyapunov_nonincreasing is null: the law's Lyapunov function is not defined for this loop (it needs exact gravity compensation or K_I > 0), or the run has fewer than two samples".into());
                None
            }
        },
    };
    let wall = start.elapsed();
    let bound_holds = match problem.performance_bound {
        Some(b) if finished => Some(index <= b),
        _ => None,
    };
    let (method, rtol, atol) = match problem.method {
        Method::Dopri5 { rtol, atol } => ("dopri5", Some(rtol), Some(atol)),
        Method::Rk4 { .. } => ("rk4", None, None),
        Method::Rosenbrock23 { rtol, atol } => ("rosenbrock23", Some(rtol), Some(atol)),
    };
    Ok(SimulationReport {
        passed: status == Status::Settled && !torque_limit_exceeded,
        status,
        t_final: problem.t_final,
        joints: problem.plant.joint_names(),
        settle_band: response.band.clone(),
        plant_payload: None,
        metrics: Metrics {
            i1,
            i2,
            index,
            overshoot: response.overshoot.clone(),
            settling_time: response.settling_times(finished, &run.q),
            final_error: (0..n).map(|i| run.q[i] - problem.q_d[i]).collect(),
            peak_torque: peak,
            peak_feedback_torque: feedback.map(|f| f.peak),
            torque_limit_exceeded,
        },
        bound_holds,
        lyapunov_nonincreasing,
        lyapunov,
        motor_base_joint: None,
        integrator: IntegratorReport {
            method,
            steps: run.steps,
            rejected_steps: run.rejected_steps,
            evaluations: run.evaluations,
            dt_min: run.dt_min,
            dt_max: run.dt_max,
            rtol,
            atol,
            fastest_pole: pole,
            wall_time_s: wall.as_secs_f64(),
        },
        trajectory: resampled.trajectory,
        notes,
        budget_cut: clock_cut,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// I₁'s rate read from the ν̇ the right-hand side computed is the same number,
    /// bit for bit, as s(q̃) evaluated again (issue #30: the shortcut changes no
    /// answer), and a ν̇ of another length (a task-space integral) is not read.
    #[test]
    fn saturated_error_energy_reads_the_integral_rate_bit_for_bit() {
        let saturation = Saturation::new(0.5).expect("s_max");
        let fresh = SaturatedErrorEnergy {
            saturation,
            reads_integral_rate: false,
        };
        let shared = SaturatedErrorEnergy {
            saturation,
            reads_integral_rate: true,
        };
        let q_d = [0.7, -1.1, 2.5];
        let mut x = 0.123_456_789_f64;
        for _ in 0..1000 {
            // A deterministic spread of errors, small and large, of both signs.
            x = (x * 7.3 + 0.91).fract();
            let q = [
                q_d[0] + (x - 0.5) * 4.0,
                q_d[1] - x * x * 3.0,
                q_d[2] + 1e-9 * x,
            ];
            let nu_rate: Vec<f64> = q
                .iter()
                .zip(&q_d)
                .map(|(a, b)| saturation.eval(a - b))
                .collect();
            let a = fresh.rate(&q, &[0.0; 3], &q_d, &nu_rate);
            let b = shared.rate(&q, &[0.0; 3], &q_d, &nu_rate);
            assert_eq!(a.to_bits(), b.to_bits(), "q {q:?}");
            // A ν̇ of another length is not s(q̃): the integrand evaluates s itself.
            assert_eq!(
                shared.rate(&q, &[0.0; 3], &q_d, &[9.0; 2]).to_bits(),
                a.to_bits()
            );
        }
    }
}
