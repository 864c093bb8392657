//! Kasac, Novakovic, Majetic, Brezak: "Performance optimization of saturated PID
//! controller for robot manipulators". The stability certificate (34), the
//! performance-index bound Î (49) and its minimisation (52)–(55), and K_P from a
//! torque limit (57).
//!
//! Notation (paper, Sec. 4): k_jm = λ_m{K_j}, k_jM = λ_M{K_j}, μ_j = k_jM/k_jm,
//! m̄ = λ_M{M} + k_c·s_M, k₁ = λ_m{K_P} − k_g.
//!
//! Everything here is pure arithmetic on validated inputs: no I/O, no panics.

use crate::bounds::RobotBounds;
use crate::gains::{SaturatedPidGains, Saturation, max_entry, min_entry};
use crate::report::{AlphaLimit, Condition, Law, StabilityReport};

/// The region Kasac's certificate covers.
pub const DOMAIN: &str = "global: every initial state (q, q̇, ν)";

/// m̄ = λ_M{M} + k_c·s_M (Kasac Sec. 4, from (31)), kg m².
pub fn effective_inertia(bounds: &RobotBounds, saturation: Saturation) -> f64 {
    bounds.mass_matrix_max_eigenvalue() + bounds.coriolis_bound() * saturation.level()
}

/// k₁ = λ_m{K_P} − k_g (Kasac Property 5), N m/rad. Must be > 0.
pub fn k1(bounds: &RobotBounds, kp: &[f64]) -> f64 {
    min_entry(kp) - bounds.gravity_lipschitz()
}

/// The condition k₁ > 0, i.e. λ_m{K_P} > k_g (Property 5, needed by (28)).
pub fn k1_condition(bounds: &RobotBounds, kp: &[f64]) -> Condition {
    Condition::greater(
        "kasac.k1_positive",
        "Kasac et al., Property 5 / eq. (28)",
        "k₁ = λ_m{K_P} − k_g > 0: lhs λ_m{K_P}, rhs k_g",
        min_entry(kp),
        bounds.gravity_lipschitz(),
    )
}

/// Kasac's certificate of global asymptotic stability for the saturated PID (10)–(12).
///
/// Conditions, all strict:
/// - `kasac.ki_positive_definite`: λ_m{K_I} > 0 (Sec. 2.2 requires K_I positive
///   definite; without it ν* = −K_I⁻¹g(q_d) does not exist).
/// - `kasac.k1_positive`: k₁ = λ_m{K_P} − k_g > 0 (Property 5).
/// - `kasac.eq34`: k₁·λ_m{K_D} > λ_M{K_I}·(λ_M{M} + k_c s_M); its margin is S_M (47).
///
/// The free parameter α of the Lyapunov function (20)–(21) must satisfy
/// λ_M{K_I}/k₁ < α (28), (33) and α < λ_m{K_D}/λ_M{M} (26), α < λ_m{K_D}/m̄ (31);
/// the report gives that interval when (34) holds. (29) is implied by (34) and is
/// not listed separately.
pub fn certificate(bounds: &RobotBounds, gains: &SaturatedPidGains) -> StabilityReport {
    let m_bar = effective_inertia(bounds, gains.saturation);
    let kd_min = min_entry(&gains.kd);
    let ki_min = min_entry(&gains.ki);
    let ki_max = max_entry(&gains.ki);
    let k1 = k1(bounds, &gains.kp);
    let conditions = vec![
        Condition::greater(
            "kasac.ki_positive_definite",
            "Kasac et al., Sec. 2.2 (K_I positive definite)",
            "λ_m{K_I} > 0",
            ki_min,
            0.0,
        ),
        k1_condition(bounds, &gains.kp),
        Condition::greater(
            "kasac.eq34",
            "Kasac et al., eq. (34)",
            "k₁·λ_m{K_D} > λ_M{K_I}·(λ_M{M} + k_c·s_M)",
            k1 * kd_min,
            ki_max * m_bar,
        ),
    ];
    let mut report =
        StabilityReport::from_conditions(Law::SaturatedPid, bounds.method(), DOMAIN, conditions);
    report.stability_margin = Some(k1 * kd_min - ki_max * m_bar);
    let mut limits = Vec::new();
    if k1 > 0.0 {
        limits.push(AlphaLimit {
            kind: "lower",
            value: ki_max / k1,
            source: "Kasac et al., eqs. (28), (33): α > λ_M{K_I}/k₁",
        });
    }
    limits.push(AlphaLimit {
        kind: "upper",
        value: kd_min / bounds.mass_matrix_max_eigenvalue(),
        source: "Kasac et al., eq. (26): α < λ_m{K_D}/λ_M{M}",
    });
    limits.push(AlphaLimit {
        kind: "upper",
        value: kd_min / m_bar,
        source: "Kasac et al., eq. (31): α < λ_m{K_D}/(λ_M{M} + k_c s_M)",
    });
    if k1 > 0.0 {
        let lo = ki_max / k1;
        let hi = (kd_min / m_bar).min(kd_min / bounds.mass_matrix_max_eigenvalue());
        if lo < hi {
            report.alpha_interval = Some([lo, hi]);
        }
    } else {
        report.notes.push(format!(
            "λ_m{{K_P}} = {} does not exceed k_g = {}: no K_D, K_I certify this K_P; raise K_P above k_g",
            min_entry(&gains.kp),
            bounds.gravity_lipschitz()
        ));
    }
    report.alpha_limits = limits;
    report
}

/// The step weights of Kasac (42)–(43) for a move from `q0` to `q_d`:
/// w₂ = ½‖Δ‖², w_s = ½‖Δ‖² if ‖Δ‖ < s_M, else s_M‖Δ‖, with Δ = q_d − q0.
///
/// The paper starts at q = 0 (Δ = q_d). w_s jumps at ‖Δ‖ = s_M (from ½s_M² to s_M²)
/// exactly as (43) is printed: the bound (44) holds on both sides of the jump.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepWeights {
    pub w2: f64,
    pub ws: f64,
    /// ‖Δ‖, rad.
    pub step_norm: f64,
}

impl StepWeights {
    pub fn new(q_d: &[f64], q0: &[f64], saturation: Saturation) -> Self {
        let step_norm = q_d
            .iter()
            .zip(q0)
            .map(|(d, s)| (d - s) * (d - s))
            .sum::<f64>()
            .sqrt();
        let w2 = 0.5 * step_norm * step_norm;
        let s_m = saturation.level();
        let ws = if step_norm < s_m { w2 } else { s_m * step_norm };
        Self { w2, ws, step_norm }
    }
}

/// K_P from a torque limit, Kasac (57): k_P,i = u_max,i / q_d,max with
/// q_d,max = maxᵢ|q_d,i − q0,i|, the largest step. With a scalar limit this is the
/// paper's k_PM = |u_max/q_d,max|. Returns `None` for a zero step.
pub fn proportional_gain_from_torque_limit(
    u_max: &[f64],
    q_d: &[f64],
    q0: &[f64],
) -> Option<Vec<f64>> {
    let step_max = q_d
        .iter()
        .zip(q0)
        .map(|(d, s)| (d - s).abs())
        .fold(0.0, f64::max);
    (step_max > 0.0).then(|| u_max.iter().map(|u| u / step_max).collect())
}

/// |u(0)| per joint: at t = 0, q̃ = q0 − q_d, q̇ = 0, ν = 0, so u = −Ψ_P(q̃)q̃ (10).
pub fn initial_torque(gains: &SaturatedPidGains, q_d: &[f64], q0: &[f64]) -> Vec<f64> {
    q_d.iter()
        .zip(q0)
        .enumerate()
        .map(|(i, (d, s))| {
            let e = s - d;
            (gains.proportional_gain(i, e) * e).abs()
        })
        .collect()
}

/// Kasac's bound Î (49) as a function of k_Dm = λ_m{K_D} and k_IM = λ_M{K_I}, every
/// other quantity fixed:
///
/// Î = [w₂(k_PM + k̄_PM)(m̄ + τ²k₁) + w_s μ_D(k_Dm² + τ²k_Dm k_IM) + w₂μ_I k_g²(k_Dm/k_IM + τ²)] / S_M,
/// S_M = k₁k_Dm − k_IM m̄ (47).
///
/// This is (49) with the transcription's "k_IM k_g²/k_IM" in (48) read as μ_I k_g²
/// (reference notes). As printed, the paper's V(0) bound (41) drops the −U(q_d) term
/// and (42) bounds ‖g(q_d)‖ by k_g‖q_d‖ (true when g(0) = 0); gaintune evaluates the
/// bound as printed and reports it as the paper's estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerformanceBound {
    /// k₁ = λ_m{K_P} − k_g.
    pub k1: f64,
    /// m̄ = λ_M{M} + k_c s_M.
    pub m_bar: f64,
    /// k_PM + k̄_PM.
    pub kp_sum: f64,
    /// k_g.
    pub k_g: f64,
    /// μ_D = λ_M{K_D}/λ_m{K_D} ≥ 1.
    pub mu_d: f64,
    /// μ_I = λ_M{K_I}/λ_m{K_I} ≥ 1.
    pub mu_i: f64,
    pub weights: StepWeights,
    /// τ, s: the weight of I₂ in I = I₁ + τ²I₂ (35). Default 0.01 (Kasac Sec. 5).
    pub tau: f64,
}

/// How the fixed-point iteration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum FixedPointStatus {
    /// Successive iterates agree to the tolerance.
    Converged,
    /// The iteration cap was reached first; the last iterate is returned.
    DidNotConverge,
    /// k₁ ≤ 0: no K_D, K_I satisfy (34) for this K_P.
    Infeasible,
    /// k_g = 0: Î decreases as k_IM → 0, so the infimum is not attained with K_I > 0.
    InfimumAtZeroIntegralGain,
}

/// Settings of the fixed-point iteration (54)–(55).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedPointSettings {
    /// Stop when both relative changes |Δk|/k fall below this. Default 1e-12; typical 1e-8–1e-14.
    pub tolerance: f64,
    /// Iteration cap. Default 200; the paper's cases converge in 12–16.
    pub max_iterations: u32,
}

impl Default for FixedPointSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-12,
            max_iterations: 200,
        }
    }
}

/// Result of minimising Î by the fixed point (54)–(55).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedPointOutcome {
    pub status: FixedPointStatus,
    /// k_Dm at the last iterate (0 when infeasible).
    pub kd_min: f64,
    /// k_IM at the last iterate (0 when infeasible).
    pub ki_max: f64,
    pub iterations: u32,
    /// max(|k_Dm − (54)(k_IM)|/k_Dm, |k_IM − (55)(k_Dm)|/k_IM) at the returned point.
    pub residual: f64,
}

impl PerformanceBound {
    /// S_M = k₁k_Dm − k_IM m̄ (47).
    pub fn stability_margin(&self, kd_min: f64, ki_max: f64) -> f64 {
        self.k1 * kd_min - ki_max * self.m_bar
    }

    fn numerator(&self, kd: f64, ki: f64) -> f64 {
        let w = self.weights;
        let t2 = self.tau * self.tau;
        w.w2 * self.kp_sum * (self.m_bar + t2 * self.k1)
            + w.ws * self.mu_d * (kd * kd + t2 * kd * ki)
            + w.w2 * self.mu_i * self.k_g * self.k_g * (kd / ki + t2)
    }

    /// Î (49), or `None` where it is not defined (k_Dm ≤ 0, k_IM ≤ 0 or S_M ≤ 0).
    pub fn value(&self, kd_min: f64, ki_max: f64) -> Option<f64> {
        let s = self.stability_margin(kd_min, ki_max);
        (kd_min > 0.0 && ki_max > 0.0 && s > 0.0).then(|| self.numerator(kd_min, ki_max) / s)
    }

    /// (∂Î/∂k_Dm, ∂Î/∂k_IM), where Î is defined.
    pub fn gradient(&self, kd: f64, ki: f64) -> Option<[f64; 2]> {
        let s = self.stability_margin(kd, ki);
        if !(kd > 0.0 && ki > 0.0 && s > 0.0) {
            return None;
        }
        let w = self.weights;
        let t2 = self.tau * self.tau;
        let b0 = w.w2 * self.mu_i * self.k_g * self.k_g;
        let n = self.numerator(kd, ki);
        let n_kd = w.ws * self.mu_d * (2.0 * kd + t2 * ki) + b0 / ki;
        let n_ki = w.ws * self.mu_d * t2 * kd - b0 * kd / (ki * ki);
        Some([
            (n_kd * s - n * self.k1) / (s * s),
            (n_ki * s + n * self.m_bar) / (s * s),
        ])
    }

    /// max(|∂Î/∂k_Dm|·k_Dm, |∂Î/∂k_IM|·k_IM)/Î: the scale-free gradient size.
    pub fn relative_gradient(&self, kd: f64, ki: f64) -> Option<f64> {
        let g = self.gradient(kd, ki)?;
        let v = self.value(kd, ki)?;
        Some((g[0] * kd).abs().max((g[1] * ki).abs()) / v)
    }

    fn k_star(&self) -> f64 {
        // k_P* (50)
        self.weights.w2 * (self.m_bar + self.tau * self.tau * self.k1) * self.kp_sum
    }

    fn w2_bar(&self) -> f64 {
        self.weights.w2 * self.mu_i * self.k_g * self.k_g
    }

    /// k_Dm from (54) for a given k_IM: the positive root of (52).
    pub fn kd_update(&self, ki: f64) -> f64 {
        let (ws, mu, mb, t2) = (self.weights.ws, self.mu_d, self.m_bar, self.tau * self.tau);
        let w2b = self.w2_bar();
        let a = self.k1 * ws * mu;
        let b = 2.0 * mb * ws * mu * ki;
        let c = mb * (ws * mu * t2 * ki * ki + w2b) + self.k1 * (self.k_star() + w2b * t2);
        (b + (b * b + 4.0 * a * c).sqrt()) / (2.0 * a)
    }

    /// k_IM from (55) for a given k_Dm: the positive root of (53), written as
    /// 2c/(b + √(b² + 4ac)) (algebraically equal, without the cancellation of −b + √…).
    pub fn ki_update(&self, kd: f64) -> f64 {
        let (ws, mu, mb, t2) = (self.weights.ws, self.mu_d, self.m_bar, self.tau * self.tau);
        let w2b = self.w2_bar();
        let a = mb * (self.k_star() + w2b * t2) + ws * mu * (mb + self.k1 * t2) * kd * kd;
        let b = 2.0 * mb * w2b * kd;
        let c = self.k1 * w2b * kd * kd;
        let root = (b * b + 4.0 * a * c).sqrt();
        if b + root > 0.0 {
            2.0 * c / (b + root)
        } else {
            0.0
        }
    }

    /// Minimises Î over (k_Dm, k_IM) by iterating (54) and (55) alternately from k_IM = 0
    /// (the paper's "simple iterative procedure"). The fixed point solves (51); that it
    /// is the minimum is checked by the tests (gradient, grid, and argmin agreement).
    pub fn minimise(&self, settings: FixedPointSettings) -> FixedPointOutcome {
        if self.k1 <= 0.0 {
            return FixedPointOutcome {
                status: FixedPointStatus::Infeasible,
                kd_min: 0.0,
                ki_max: 0.0,
                iterations: 0,
                residual: f64::INFINITY,
            };
        }
        let mut ki = 0.0;
        let mut kd = self.kd_update(ki);
        let mut iterations = 0;
        let mut status = FixedPointStatus::DidNotConverge;
        while iterations < settings.max_iterations {
            iterations += 1;
            let ki_next = self.ki_update(kd);
            let kd_next = self.kd_update(ki_next);
            let change = relative_change(kd, kd_next).max(relative_change(ki, ki_next));
            kd = kd_next;
            ki = ki_next;
            if change <= settings.tolerance {
                status = FixedPointStatus::Converged;
                break;
            }
        }
        if ki <= 0.0 {
            status = FixedPointStatus::InfimumAtZeroIntegralGain;
        }
        let residual =
            relative_change(kd, self.kd_update(ki)).max(relative_change(ki, self.ki_update(kd)));
        FixedPointOutcome {
            status,
            kd_min: kd,
            ki_max: ki,
            iterations,
            residual,
        }
    }
}

fn relative_change(old: f64, new: f64) -> f64 {
    let scale = old.abs().max(new.abs());
    if scale == 0.0 {
        0.0
    } else {
        (new - old).abs() / scale
    }
}
