//! The JSON contract (`docs/contract.md`): request types as they arrive (this file),
//! the JSON reader with its shape limits (`json.rs`), and the validation of raw
//! requests into the problems the core runs (`validation.rs`). The problems
//! (`crate::problem`) and the responses (`crate::outcome`) live outside the wire
//! module and are re-exported here for the edges.
//!
//! Parsing happens once, here, at the edge (ripgrep's lowargs → hiargs): the raw
//! types mirror the JSON exactly (unknown fields rejected), and [`tune_problem`] /
//! [`check_problem`] turn them into [`TuneProblem`] / [`CheckProblem`], or an
//! [`InvalidInput`](crate::InvalidInput) with one JSON pointer per offending field.

use serde::Deserialize;

use crate::laws::LawName;
pub use crate::laws::RawController;
pub use crate::laws::bestaoui::request::{RawMotion, RawPoleSearch};
pub use crate::validate::PerJoint;

use crate::bounds::MAX_DOF;

mod json;
mod validation;

pub use json::*;
pub use validation::*;

// The problems and responses live in their own modules (issue #13); they are
// re-exported here for the edges that name them through the contract.
pub use crate::outcome::*;
pub use crate::problem::*;

// ---------------------------------------------------------------- raw request types

/// The request body shared by `tune` and `check` (and, with `kind`, by `batch`).
/// Every field is optional here so that a missing one is reported with its pointer.
#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawRequest {
    /// Only in batch requests: `tune`, `check` or `simulate`.
    pub kind: Option<String>,
    pub robot: Option<RawRobot>,
    pub controller: Option<RawController>,
    /// Target posture q_d, rad (per joint).
    pub q_d: Option<PerJoint>,
    /// Start posture q(0), rad (per joint), default 0.
    pub q0: Option<PerJoint>,
    /// τ, s: weight of I₂ in I = I₁ + τ²I₂ (Kasac (35)); default 0.01.
    pub tau: Option<f64>,
    /// Torque limit, N m (per joint).
    pub u_max: Option<PerJoint>,
    /// `check` only: relative margin ρ of the nearest certified gains, default 0.1.
    pub required_margin: Option<f64>,
    /// `tune` only: settings of the minimisation of Î.
    pub optimizer: Option<RawOptimizer>,
    /// `tune` only, for `pd_gravity_compensation` and `pid_gravity_compensation`: the
    /// tuner's settings.
    pub tuning: Option<RawTuning>,
    /// Simulated time, s: of `simulate` (default 5, at most 3600), of `tune`'s
    /// verification (at most 600), and of `check`'s torque run with `u_max` on a
    /// model (at most 600; without it 5 s, run again for 20 s, then 80 s while the
    /// arm is still moving: `problem::TORQUE_RUN_HORIZONS`).
    pub t_final: Option<f64>,
    /// `simulate` only: the integrator.
    pub integrator: Option<RawIntegrator>,
    /// `simulate` only: plant friction.
    pub friction: Option<RawFriction>,
    /// `simulate` only: trajectory points returned (default 500).
    pub samples: Option<f64>,
    /// The controller's update rate, Hz, with the whole torque held between updates
    /// (default continuous): `simulate` runs at it (any law); `check` and `tune` of
    /// pd_gravity_compensation and pid_gravity_compensation certify only within the
    /// sampled-data period (`sampled_data.max_period`, condition
    /// `sampled.period_within_certified`) and verify at it.
    pub controller_rate: Option<f64>,
    /// `simulate` only: the simulated arm, where it differs from the controller's model.
    pub plant: Option<RawPlant>,
    /// `simulate` only: step and wall-clock budget.
    pub budget: Option<RawBudget>,
    /// `check`, `simulate` and `tune` of the gravity-compensated laws: the
    /// disturbance of Arimoto–Miyazaki (18)–(21) the certificate must cover.
    pub disturbance: Option<RawDisturbance>,
    /// `check`, `simulate` and `tune` of the gravity-compensated laws: armature-
    /// controlled DC motors at the joints (Arimoto–Miyazaki Sec. 3).
    pub motors: Option<RawMotors>,
    /// The decentralised laws only: the point-to-point motion's limits.
    pub motion: Option<RawMotion>,
    /// The decentralised laws' `tune` only: the search over the pole.
    pub pole_search: Option<RawPoleSearch>,
    /// `task_space_pid` only: the tip's target y₀ on `controller.task_axes`, m (one
    /// number per axis, in their order).
    pub y_d: Option<Vec<f64>>,
}

/// The disturbance f = d + g(p, θ − θ₀) of Arimoto–Miyazaki (18)–(21), beyond what
/// gaintune derives itself (a payload range or a simulated payload, friction).
#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawDisturbance {
    /// k₁ of (21), ‖g‖ ≤ k₁‖θ − θ₀‖ + k₂‖p‖: N m/rad, ≥ 0, default 0.
    pub k1: Option<f64>,
    /// k₂ of (21), on the momentum p = M(q)q̇: 1/s, ≥ 0, default 0.
    pub k2: Option<f64>,
    /// A constant bias torque acting against the joints (part of d = f(0, θ₀)), N m per
    /// joint, default 0. `simulate` applies it to the plant.
    pub bias: Option<PerJoint>,
}

/// Armature-controlled DC motors, one per joint (Arimoto–Miyazaki (39)–(46)). The
/// controller sends the voltage v = Γ⁻¹τ_c (44); the joint receives τ with
/// ε τ̇ + τ = τ_c − ζ q̇, ζ = (N K)²/R, ε = L/R.
#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawMotors {
    /// Armature resistance R, Ω, per joint: required, from 1e-4 to 1e4.
    pub resistance: Option<PerJoint>,
    /// Torque constant K (= back-EMF constant, V s/rad), N m/A, per joint: required,
    /// from 1e-5 to 1e3.
    pub torque_constant: Option<PerJoint>,
    /// Gear ratio N, motor turns per joint turn, per joint: default 1, from 1e-3 to 1e5.
    pub gear_ratio: Option<PerJoint>,
    /// Armature inductance L, H, per joint: default 0 (the case (42), which is
    /// certified), at most 10. Any L > 0 makes the loop (47), which is not certified.
    pub inductance: Option<PerJoint>,
    /// Rotor inertia J_m, kg m², per joint: default 0, at most 10. The joint sees
    /// N²J_m added to M's diagonal: in the simulated arm, the tuner's shaping and the
    /// bounds (λ_max{M} + max N²J_m, λ_min{M} + min N²J_m).
    pub rotor_inertia: Option<PerJoint>,
}

#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawIntegrator {
    /// `dopri5` (default) or `rk4`.
    pub method: Option<String>,
    /// rk4 step, s (default: 0.5 of the stability limit 2.785/|λ_fast|).
    pub dt: Option<f64>,
    /// dopri5 tolerances (default 1e-8, 1e-10).
    pub rtol: Option<f64>,
    pub atol: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawFriction {
    /// N m s/rad, per joint.
    pub viscous: Option<PerJoint>,
    /// N m, per joint (smoothed as F_c·tanh(q̇/1e-3)).
    pub coulomb: Option<PerJoint>,
}

#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawPlant {
    /// The payload the simulated arm actually carries, kg (default: robot.payload.mass).
    pub payload_mass: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawBudget {
    /// Most integrator steps (default 2000000).
    pub max_steps: Option<f64>,
    /// Wall-clock limit, s (default 10).
    pub time_limit: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawRobot {
    pub bounds: Option<RawBounds>,
    /// A built-in model: `pelican`, `kasac_2r`, `stanford_arm_3`, `planar_2r`, `arimoto_3dof`.
    pub preset: Option<String>,
    /// Parameters of `planar_2r` and `arimoto_3dof`.
    #[schema(value_type = Option<Object>)]
    pub params: Option<serde_json::Map<String, serde_json::Value>>,
    /// A URDF document as text.
    pub urdf: Option<String>,
    /// The URDF link that ends the chain.
    pub tip: Option<String>,
    /// Gravity in the URDF base frame, m/s²; default [0, 0, −9.81].
    pub gravity: Option<Vec<f64>>,
    pub payload: Option<crate::robot::RawPayload>,
    /// `sound` (default) or `sampled`.
    pub bounds_method: Option<String>,
    pub bounds_options: Option<crate::robot::RawBoundsOptions>,
}

impl RawRobot {
    pub(crate) fn model_fields(&self) -> crate::robot::RawModelFields<'_> {
        crate::robot::RawModelFields {
            preset: self.preset.as_deref(),
            params: self.params.as_ref(),
            urdf: self.urdf.as_deref(),
            tip: self.tip.as_deref(),
            gravity: self.gravity.as_deref(),
            payload: self.payload.as_ref(),
            bounds_method: self.bounds_method.as_deref(),
            bounds_options: self.bounds_options.as_ref(),
        }
    }
    fn has_model_fields(&self) -> bool {
        self.preset.is_some()
            || self.params.is_some()
            || self.urdf.is_some()
            || self.tip.is_some()
            || self.gravity.is_some()
            || self.payload.is_some()
            || self.bounds_method.is_some()
            || self.bounds_options.is_some()
    }
}

#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawBounds {
    pub dof: Option<f64>,
    pub lambda_max: Option<f64>,
    pub lambda_min: Option<f64>,
    pub k_c: Option<f64>,
    pub k_g: Option<f64>,
    pub k_m: Option<f64>,
    /// Bounds without a model: g_max,i ≥ sup_q |gᵢ(q)|, N m per joint (a number: the
    /// same for every joint), the most torque gravity can ask of joint i. With a
    /// torque limit `u_max`, the statics are checked against it (holding the target,
    /// and the gravity-compensated laws' start torque); without it they cannot be,
    /// and the certificate is withheld (`torque.holding_unknown`). A model's gravity
    /// is computed instead (refused with a model).
    pub gravity_max: Option<PerJoint>,
    /// With a model (`preset`/`urdf`): the `detail.model_hash` of the `bounds` run
    /// these numbers come from. The model is loaded (for the model's conditions and
    /// the verification) but its bounds are not recomputed; a hash that does not
    /// match the model is refused.
    pub model_hash: Option<String>,
}

/// The gravity-compensated tuner's settings
/// ([`crate::laws::arimoto::tune::GravityTuneSettings`]).
#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawTuning {
    /// Every joint settles (2 % band) within this, s: default 3, from 0.1 to 600.
    pub settle_within: Option<f64>,
    /// The largest overshoot of a joint, a fraction of its step: default 0.05, 0 to 1.
    pub max_overshoot: Option<f64>,
    /// The fraction of u_max that gravity plus the step's PD torque may use at the
    /// start: default 0.9, from 0.1 to 1.
    pub torque_headroom: Option<f64>,
    /// The relative margin the PID repairs aim for: default 0.1, from 0 to 10.
    pub margin: Option<f64>,
    /// γ of K_I = K_P·ω/γ (PID): default 5, from 1 to 1000.
    pub integral_ratio: Option<f64>,
    /// The most closed-loop simulations: default 60, an integer from 1 to 1000.
    pub max_simulations: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawOptimizer {
    pub tolerance: Option<f64>,
    pub max_iterations: Option<f64>,
    pub cross_check: Option<bool>,
    /// `sufficient` (default: m̄ = λ_M{M} + √n·k_c·s_M, k₁ = λ_m{K_P} − √n·k_g, proved)
    /// or `as_printed` (the paper's m̄ and k₁, to reproduce its table). The
    /// certificate always uses the sufficient forms.
    pub formulas: Option<String>,
}
