//! Kasac's validated `tune` problem and the defaults its validation fills in:
//! what `contract` makes of a saturated-PID request once every field is checked.

use serde::Serialize;

use crate::bounds::RobotBounds;
use crate::gains::Saturation;
use crate::robot::ModelContext;
use crate::sim::friction::Friction;

use super::{FixedPointSettings, Formulas};

/// Where K_P came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum KpSource {
    /// `controller.kp` in the request.
    Given,
    /// From `u_max` by Kasac (57), shaped so that u(0) ≤ u_max with K̄_P
    /// (`kasac::proportional_gain_from_torque_limit`).
    TorqueLimitEq57,
}

/// A validated `tune` request: Kasac's saturated PID, K_D and K_I to be found.
#[derive(Debug, Clone, PartialEq)]
pub struct TuneProblem {
    pub bounds: RobotBounds,
    /// The model and its bounds' detail, for a preset or URDF robot.
    pub model: Option<ModelContext>,
    pub kp: Vec<f64>,
    pub kp_source: KpSource,
    pub kp_bar: Vec<f64>,
    pub sigma_p: f64,
    pub saturation: Saturation,
    /// Relative K_D per joint, all > 0.
    pub kd_ratio: Vec<f64>,
    /// Relative K_I per joint, all > 0.
    pub ki_ratio: Vec<f64>,
    pub q_d: Vec<f64>,
    pub q0: Vec<f64>,
    pub tau: f64,
    pub u_max: Option<Vec<f64>>,
    pub fixed_point: FixedPointSettings,
    pub cross_check: bool,
    /// The verification's simulated time on a model, s: request `t_final`,
    /// default 5.
    pub verification_t_final: f64,
    /// The constants the optimiser minimises Î with (the certificate always uses
    /// the sufficient ones).
    pub formulas: Formulas,
    /// The plant's friction (request `friction`, else the URDF's `<dynamics>`).
    pub friction: Friction,
    /// Whether the request named no law (Kasac's saturated PID is the default): a
    /// model tune that fails on torque then hints at the gravity-compensated law.
    pub law_defaulted: bool,
    /// The controller's update rate, Hz (request `controller_rate`): the certificate
    /// then needs the sampled-data claim at that rate (`kasac::sampled`).
    pub controller_rate: Option<f64>,
}

/// Default τ (Kasac Sec. 5).
pub const DEFAULT_TAU: f64 = 0.01;

/// Default σ_P, rad² (Kasac Sec. 5).
pub const DEFAULT_SIGMA_P: f64 = 0.5;

/// Default ρ of the nearest certified gains: 10 % above the (34) threshold.
pub const DEFAULT_REQUIRED_MARGIN: f64 = 0.1;

/// Smallest σ_P (rad²) and s_max (rad) accepted: 1e-6.
pub const MIN_SHAPING: f64 = 1e-6;
