//! Tracking runs: a controller that follows a moving reference ([`super::reference`]),
//! integrated by fixed-step RK4 (the paper's δ) on the rigid arm, through the
//! closed-loop engine ([`super::closed_loop`]). This is the configuration of
//! Bestaoui's study (Sec. 6); the metrics come from the observers of
//! [`super::observers`].

use super::closed_loop::{self, LoopController, Observer, Plant};
use super::integrate::{Budget, StopReason};
use super::{DIVERGENCE_LIMIT, Method, RK4_STABILITY};
use crate::model::Model;
use crate::work::WorkLimit;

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
    /// The plant's viscous and (smoothed) Coulomb friction per joint (empty: none).
    pub viscous: Vec<f64>,
    pub coulomb: Vec<f64>,
}

/// Simulates `controller` on the `plant` (torque delivered, the settings' friction) from
/// rest at `q0`, telling every observer what happens. The RK4 step must satisfy
/// |λ|·δ ≤ 2.785 for the loop's fastest pole λ ([`rk4_step_limit`]); a run whose
/// step does not ends `Diverged`.
pub fn simulate_tracking(
    plant: &Model,
    controller: &mut dyn LoopController,
    q0: &[f64],
    settings: &TrackingSettings,
    observers: &mut [&mut dyn Observer],
) -> TrackingRun {
    let phase = settings.limit.phase(std::time::Duration::from_secs(3600));
    let engine = closed_loop::Settings {
        t_final: settings.t_final,
        method: Method::Rk4 { dt: settings.dt },
        budget: Budget {
            max_steps: settings.max_steps,
            phase: Some(phase),
            divergence_limit: DIVERGENCE_LIMIT,
        },
    };
    let run = closed_loop::run(
        &Plant {
            viscous: &settings.viscous,
            coulomb: &settings.coulomb,
            ..Plant::rigid(plant)
        },
        controller,
        q0,
        &engine,
        &[],
        observers,
    );
    TrackingRun {
        status: match run.stop {
            StopReason::Finished => TrackingStatus::Finished,
            StopReason::Diverged | StopReason::StepTooSmall => TrackingStatus::Diverged,
            StopReason::Budget => TrackingStatus::BudgetExhausted,
        },
        t_end: run.t_end,
        steps: run.steps,
        updates: run.updates,
        q: run.q,
        qd: run.qdot,
    }
}

/// The largest RK4 step for a loop whose fastest pole is `pole` (|λ|, 1/s).
pub fn rk4_step_limit(pole: f64) -> f64 {
    RK4_STABILITY / pole.max(f64::MIN_POSITIVE)
}
