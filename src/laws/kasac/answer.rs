//! What Kasac's `tune` answers: the gains, the optimiser's record, the torque at the
//! start and what the limits allow. `outcome` re-exports these for the edges.

use serde::Serialize;

use crate::laws::report::{BoundsReport, StabilityReport};
use crate::optim::CrossCheck;

use super::FixedPointStatus;
use super::problem::KpSource;

/// The gains `tune` returns. `kd`/`ki` are null when no certified gains exist.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct GainsReport {
    pub kp: Vec<f64>,
    pub kp_bar: Vec<f64>,
    pub sigma_p: f64,
    pub s_max: f64,
    pub kd: Option<Vec<f64>>,
    pub ki: Option<Vec<f64>>,
    /// μ_D = λ_M{K_D}/λ_m{K_D}, from `kd_ratio`.
    pub mu_d: f64,
    /// μ_I = λ_M{K_I}/λ_m{K_I}, from `ki_ratio`.
    pub mu_i: f64,
    pub kp_source: KpSource,
}

/// The argmin cross-check of the fixed point.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct CrossCheckReport {
    pub method: &'static str,
    pub start: [f64; 2],
    pub kd: Vec<f64>,
    pub ki: Vec<f64>,
    pub performance_bound: f64,
    /// max(|Δk_Dm|/k_Dm, |Δk_IM|/k_IM) between the fixed point and this minimiser.
    pub relative_difference: f64,
    pub iterations: u64,
    pub termination: String,
    pub converged: bool,
}

impl CrossCheckReport {
    pub fn new(
        result: &CrossCheck,
        start: (f64, f64),
        kd: Vec<f64>,
        ki: Vec<f64>,
        relative_difference: f64,
    ) -> Self {
        Self {
            method: "argmin Nelder–Mead on (ln k_Dm, ln k_IM)",
            start: [start.0, start.1],
            kd,
            ki,
            performance_bound: result.performance_bound,
            relative_difference,
            iterations: result.iterations,
            termination: result.termination.clone(),
            converged: result.converged,
        }
    }
}

/// How the minimisation of Î went.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct OptimizerReport {
    pub method: &'static str,
    pub status: FixedPointStatus,
    pub converged: bool,
    pub iterations: u32,
    pub tolerance: f64,
    pub max_iterations: u32,
    /// Relative residual of (54)–(55) at the returned point.
    pub residual: f64,
    /// max(|∂Î/∂k_Dm|·k_Dm, |∂Î/∂k_IM|·k_IM)/Î at the returned point.
    pub relative_gradient: Option<f64>,
    pub cross_check: Option<CrossCheckReport>,
    /// The constants Î was minimised with (`optimizer.formulas`).
    pub formulas: super::Formulas,
}

/// Torque at the start of the move, against the limit.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TorqueReport {
    pub u_max: Option<Vec<f64>>,
    /// |u(0)| = |ψ_P(q̃(0))·q̃(0)| per joint (Kasac (10), (56)).
    pub initial_torque: Vec<f64>,
    pub within_limit: Option<bool>,
    /// With u_max, when Kasac's k₁ condition fails (λ_m{K_P} ≤ √n·k_g): what the
    /// torque limits allow. Null otherwise.
    pub feasibility: Option<TorqueFeasibility>,
}

/// What would make Kasac's saturated PID feasible under the torque limits
/// (`kasac::tune::torque_feasibility`): every joint needs K_P,i > √n·k_g (Property 5,
/// sufficient form) and a proportional torque K_P,i|Δᵢ| + K̄_P,i·shaped_peak(|Δᵢ|)
/// within u_max,i; one k_g for the whole arm binds the weakest joint.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TorqueFeasibility {
    /// √n·k_g, N m/rad: what λ_m{K_P} must exceed.
    pub kp_threshold: f64,
    /// |q_d − q0| per joint, rad: the requested steps.
    pub requested_step: Vec<f64>,
    /// Per joint, rad: the steps its torque limit allows with some K_P,i above the
    /// threshold (K_P set per joint) are those below this (the supremum).
    pub largest_step: Vec<f64>,
    /// The same step on every joint is allowed below this, rad (the least of
    /// `largest_step`; what (57)'s one K_P rule allows for equal steps).
    pub largest_step_eq57: f64,
    /// Per joint, N m: the limit must exceed this for the requested steps; with K_P
    /// from (57) (no `controller.kp`) also √n·k_g·maxⱼ|Δⱼ|, as (57) divides every
    /// joint's limit by the largest step.
    pub least_u_max: Vec<f64>,
    /// When every requested step is allowed: a K_P per joint that meets both
    /// conditions (the midpoint of the threshold and the torque-limited ceiling), to
    /// give as `controller.kp`. Null when the steps or limits must change.
    pub suggested_kp: Option<Vec<f64>>,
}

/// The `tune` response.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TuneResponse {
    /// The verdict: the certificate's conditions and assumptions, its bounds, and on a
    /// model the verification run. True exactly when `reasons` is empty.
    pub certified: bool,
    /// What stands in the way, by id: failing conditions (`kasac.eq34`, ...),
    /// `bounds.sampled`, `model.*`, and `verification.*` (`not_settled`, `diverged`,
    /// `budget_exhausted`, `torque_limit_exceeded`, `not_run`).
    pub reasons: Vec<String>,
    pub gains: GainsReport,
    /// A proved upper bound of the index I (35) at the returned gains, for a start
    /// at rest at q0 (Kasac Sec. 4 with the exact V(0); `kasac::proved_index_bound`):
    /// on a model robot whose certificate conditions hold; otherwise null (`notes`
    /// says why).
    pub performance_bound: Option<f64>,
    /// Kasac's Î (49) as printed, at the returned gains: the quantity the optimiser
    /// minimises, an estimate of I (a bound only where (41)–(42) are).
    pub performance_estimate: Option<f64>,
    pub stability: StabilityReport,
    pub bounds: BoundsReport,
    pub optimizer: OptimizerReport,
    pub torque: TorqueReport,
    /// Simulation of the closed loop on a model; null for a bounds-only robot.
    pub verification: Option<crate::sim::SimulationReport>,
    /// On a model with a payload range: the plant simulated at each end of it (the
    /// controller knows nothing of the payload; the certificate covers the range).
    pub payload_verifications: Vec<crate::sim::SimulationReport>,
    pub notes: Vec<String>,
}
