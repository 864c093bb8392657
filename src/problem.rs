//! The validated problems the core works on: what [`crate::contract`] makes of a
//! request once every field is checked (a type here carries that guarantee), and
//! the defaults the validation fills in. No parsing and no wire types: the core
//! (`commands`, `laws`, `sim`) reads these and never the raw request.

use serde::Serialize;

use crate::bounds::RobotBounds;
use crate::gains::Saturation;
use crate::laws::Gains;
use crate::laws::kasac::{self, FixedPointSettings};
use crate::robot::ModelContext;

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
    pub formulas: kasac::Formulas,
    /// The plant's friction (request `friction`, else the URDF's `<dynamics>`).
    pub friction: Friction,
    /// Whether the request named no law (Kasac's saturated PID is the default): a
    /// model tune that fails on torque then hints at the gravity-compensated law.
    pub law_defaulted: bool,
}

/// A validated `check` request.
#[derive(Debug, Clone)]
pub struct CheckProblem {
    pub bounds: RobotBounds,
    /// The model and its bounds' detail, for a preset or URDF robot.
    pub model: Option<ModelContext>,
    /// The gains of the request's law (which law: `gains.law()`).
    pub gains: Gains,
    pub q_d: Option<Vec<f64>>,
    pub q0: Vec<f64>,
    pub tau: f64,
    pub u_max: Option<Vec<f64>>,
    /// ρ for the nearest certified gains.
    pub required_margin: f64,
    /// The user's part of the disturbance (Arimoto–Miyazaki (18)–(21)); empty for
    /// the other laws.
    pub disturbance: crate::laws::arimoto::disturbance::DisturbanceSpec,
    /// The joints' DC motors (Arimoto–Miyazaki Sec. 3), gravity-compensated laws only.
    pub motors: Option<crate::laws::arimoto::motors::Motors>,
    /// With `u_max` on a model: the simulated time of the run that checks the torque
    /// along the motion, s (request `t_final`, default 5, at most 600).
    pub torque_run_t_final: f64,
    /// Whether `t_final` was left to its default: a torque run that has not settled
    /// by it is then run again for longer ([`TORQUE_RUN_HORIZONS`]), so that gains
    /// tuned to settle within up to 40 s read the same through `check`.
    pub torque_run_extends: bool,
    /// The plant's friction (request `friction`, else the URDF's `<dynamics>`).
    pub friction: Friction,
}

/// The simulated times a `check`'s torque run goes through when its `t_final` is the
/// default and the run has not settled (s): 5, then 20, then 80. A `tune`'s
/// verification runs max(5, 2·settle_within) s, so gains it tuned to settle within
/// 40 s settle in one of these (review of issue #28: a tune with `settle_within` 10
/// certified gains whose `check` had not settled at 5 s).
pub const TORQUE_RUN_HORIZONS: [f64; 3] = [5.0, 20.0, 80.0];

/// Where one part of the plant's friction comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum FrictionSource {
    /// Neither the request nor the model states it: none.
    None,
    /// The URDF's `<dynamics damping friction>` (issue #27).
    Urdf,
    /// The request's `friction` (which overrides the URDF's).
    Request,
}

/// The plant's joint friction (issue #27): what the simulated plant carries and
/// what the certificate covers. Viscous friction F_v adds to the loop's damping
/// exactly (M q̈ + … = u − F_v q̇ is the law with K_D + F_v); Coulomb friction F_c
/// (simulated as F_c·tanh(q̇/1e-3)) has no bound of the form the theorems need, and
/// withholds the PID laws' certificates (each law's folder says what it covers).
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Friction {
    /// F_v, N m s/rad per joint (N s/m for a prismatic joint).
    pub viscous: Vec<f64>,
    /// F_c, N m per joint (N).
    pub coulomb: Vec<f64>,
    pub viscous_source: FrictionSource,
    pub coulomb_source: FrictionSource,
}

impl Friction {
    /// No friction on `n` joints.
    pub fn none(n: usize) -> Self {
        Self {
            viscous: vec![0.0; n],
            coulomb: vec![0.0; n],
            viscous_source: FrictionSource::None,
            coulomb_source: FrictionSource::None,
        }
    }

    /// Whether any joint has viscous friction.
    pub fn has_viscous(&self) -> bool {
        self.viscous.iter().any(|v| *v > 0.0)
    }

    /// Whether any joint has Coulomb friction.
    pub fn has_coulomb(&self) -> bool {
        self.coulomb.iter().any(|v| *v > 0.0)
    }

    /// A sentence for a report: what friction the plant has and where it came from;
    /// `None` without any.
    pub fn note(&self) -> Option<String> {
        if !self.has_viscous() && !self.has_coulomb() {
            return None;
        }
        let from = |s: FrictionSource| match s {
            FrictionSource::Urdf => {
                "the URDF's <dynamics> (give friction in the request to override it)"
            }
            FrictionSource::Request => "the request",
            FrictionSource::None => "none",
        };
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| crate::text::num(*x))
                .collect::<Vec<_>>()
                .join(", ")
        };
        Some(format!(
            "plant friction: viscous [{}] N m s/rad from {}, Coulomb [{}] N m from {}; the simulated plant carries it (Coulomb as F_c·tanh(q̇/1e-3))",
            list(&self.viscous),
            from(self.viscous_source),
            list(&self.coulomb),
            from(self.coulomb_source)
        ))
    }
}

/// Default τ (Kasac Sec. 5).
pub const DEFAULT_TAU: f64 = 0.01;

/// Default σ_P, rad² (Kasac Sec. 5).
pub const DEFAULT_SIGMA_P: f64 = 0.5;

/// Default ρ of the nearest certified gains: 10 % above the (34) threshold.
pub const DEFAULT_REQUIRED_MARGIN: f64 = 0.1;

/// A validated `tune` request: Kasac's saturated PID (its Î minimised) or a
/// gravity-compensated law (tuned over simulations).
#[derive(Debug, Clone)]
pub enum TuneRequest {
    Kasac(TuneProblem),
    GravityCompensated(GravityTuneProblem),
}

/// A validated `tune` request for `pd_gravity_compensation` or
/// `pid_gravity_compensation`: always on a model.
#[derive(Debug, Clone)]
pub struct GravityTuneProblem {
    pub bounds: RobotBounds,
    pub model: ModelContext,
    /// The user's part of the disturbance (Arimoto–Miyazaki (18)–(21)).
    pub disturbance: crate::laws::arimoto::disturbance::DisturbanceSpec,
    /// The joints' DC motors (Arimoto–Miyazaki Sec. 3).
    pub motors: Option<crate::laws::arimoto::motors::Motors>,
    pub q_d: Vec<f64>,
    pub q0: Vec<f64>,
    /// N m per joint (required).
    pub u_max: Vec<f64>,
    pub tau: f64,
    pub settings: crate::laws::arimoto::tune::GravityTuneSettings,
    /// The verification's simulated time, s: request `t_final`, default
    /// max(5, 2 · settle_within), at least settle_within.
    pub verification_t_final: f64,
    /// The plant's friction (request `friction`, else the URDF's `<dynamics>`).
    pub friction: Friction,
}

/// A validated `simulate` request: the check problem (robot, gains, task) plus the
/// simulation settings.
#[derive(Debug, Clone)]
pub struct SimulateProblem {
    /// Robot bounds, gains and task; its `model` is moved out into `model`.
    pub check: CheckProblem,
    /// The model robot to simulate (simulate accepts no bounds-only robot).
    pub model: ModelContext,
    pub settings: SimulationSettings,
    /// True when the model's sound bounds were not computed because the request did
    /// not ask for them (a URDF without `robot.bounds_method` or
    /// `robot.bounds_options`): the certificate, and so the Lyapunov fields, rest on
    /// [`SIMULATE_DEFAULT_SAMPLES`] sampled postures and never certify.
    pub bounds_not_asked: bool,
}

/// Postures `simulate` samples for a URDF's bounds when the request does not ask
/// for sound ones: enough for a first look, milliseconds on seven joints.
pub const SIMULATE_DEFAULT_SAMPLES: f64 = 64.0;

/// The simulation fields of a request, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationSettings {
    pub t_final: f64,
    /// `dopri5` (rtol, atol) or `rk4` (dt, None for the default step).
    pub method: IntegratorChoice,
    pub viscous: Vec<f64>,
    pub coulomb: Vec<f64>,
    pub samples: usize,
    pub controller_rate: Option<f64>,
    pub plant_payload: Option<f64>,
    pub max_steps: usize,
    pub time_limit: std::time::Duration,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IntegratorChoice {
    Dopri5 { rtol: f64, atol: f64 },
    Rk4 { dt: Option<f64> },
}

/// `simulate`'s and the verification's defaults, each defined once here (the
/// validation, the verification and the docs read these).
pub mod sim_defaults {
    /// Simulated time, s (`t_final`; `tune`'s Kasac verification too).
    pub const T_FINAL: f64 = 5.0;
    /// Longest `t_final` of a `simulate`, s.
    pub const MAX_T_FINAL: f64 = 3600.0;
    /// DOPRI5 relative tolerance.
    pub const RTOL: f64 = 1e-8;
    /// DOPRI5 absolute tolerance.
    pub const ATOL: f64 = 1e-10;
    /// Trajectory points a `simulate` returns.
    pub const SAMPLES: usize = 500;
    /// Trajectory points a verification returns.
    pub const VERIFICATION_SAMPLES: usize = 200;
    /// Integrator steps before a run stops as `budget_exhausted`.
    pub const MAX_STEPS: usize = 2_000_000;
    /// Wall-clock budget of one run, s.
    pub const TIME_LIMIT_S: u64 = 10;
}

impl SimulationSettings {
    /// The defaults `tune` verifies with ([`sim_defaults`]): 5 s, dopri5 at rtol
    /// 1e-8, 200 samples.
    pub fn verification(n: usize) -> Self {
        Self {
            t_final: sim_defaults::T_FINAL,
            method: IntegratorChoice::Dopri5 {
                rtol: sim_defaults::RTOL,
                atol: sim_defaults::ATOL,
            },
            viscous: vec![0.0; n],
            coulomb: vec![0.0; n],
            samples: sim_defaults::VERIFICATION_SAMPLES,
            controller_rate: None,
            plant_payload: None,
            max_steps: sim_defaults::MAX_STEPS,
            time_limit: std::time::Duration::from_secs(sim_defaults::TIME_LIMIT_S),
        }
    }
}

/// A validated request for Bestaoui's decentralised regulators
/// ([`crate::laws::bestaoui`]): a model, a point-to-point motion, the pole (given, or
/// searched by `tune`) and the hold Δ.
#[derive(Debug, Clone)]
pub struct DecentralisedProblem {
    /// `tune`, `check` or `simulate`.
    pub kind: CommandKind,
    pub variant: crate::laws::bestaoui::Variant,
    /// The controller's model (Γᵈ, w and the schedule are computed on it).
    pub nominal: crate::model::Model,
    /// The simulated arm (`plant.payload_mass`, else the nominal payload).
    pub plant: crate::model::Model,
    pub plant_payload: f64,
    pub source: String,
    pub q0: Vec<f64>,
    pub q_d: Vec<f64>,
    pub v_max: Vec<f64>,
    pub a_max: Vec<f64>,
    /// p < 0, 1/s; `None` for a `tune` that searches it.
    pub pole: Option<f64>,
    /// Δ, s.
    pub delta: f64,
    /// RK4 step δ, s.
    pub dt: f64,
    /// Simulated time, s (≥ the motion's t_f; default t_f + 1).
    pub t_final: Option<f64>,
    pub u_max: Option<Vec<f64>>,
    /// `tune`: [p_lo, p_hi], the grid and w.
    pub pole_range: [f64; 2],
    pub grid: usize,
    pub oscillation_weight: f64,
    /// `tune`: search the largest Δ within this relative cost tolerance.
    pub delta_tolerance: Option<f64>,
    /// The simulated plant's friction (request `friction`, else the URDF's).
    pub friction: Friction,
}

/// A validated request for the task-space PID of Arimoto–Miyazaki Sec. 4
/// ([`crate::laws::task_space`]): a model (its tip's kinematics and its gravity), the
/// target y₀ on the task axes, the gains (given, or designed by `tune`) and the run.
#[derive(Debug, Clone)]
pub struct TaskSpaceProblem {
    pub kind: CommandKind,
    /// The controller's model (ĝ, F and J are computed on it).
    pub nominal: crate::model::Model,
    /// The simulated arm (`plant.payload_mass`, else the nominal payload).
    pub plant: crate::model::Model,
    pub plant_payload: f64,
    /// The controller's payload, kg (the nominal model's).
    pub nominal_payload: f64,
    /// The payload range the robot's bounds hold for, kg.
    pub payload_range: [f64; 2],
    pub source: String,
    /// The robot's bounds (λ_max{M} enters conditions 1–2) and their report.
    pub bounds: crate::bounds::RobotBounds,
    pub bounds_report: crate::outcome::BoundsReport,
    pub target: crate::laws::task_space::TaskTarget,
    pub q0: Vec<f64>,
    /// The gains; `None` for a `tune` that designs them.
    pub gains: Option<crate::laws::task_space::TaskSpaceGains>,
    pub u_max: Option<Vec<f64>>,
    pub viscous: Vec<f64>,
    pub coulomb: Vec<f64>,
    /// Simulated time, s.
    pub t_final: f64,
    pub method: crate::sim::Method,
    /// Points of the reported trajectory.
    pub samples: usize,
    pub max_steps: usize,
    pub time_limit: std::time::Duration,
    /// `tune`: its settings.
    pub tuning: crate::laws::task_space::answer::TaskTuneSettings,
}

/// Which command a [`DecentralisedProblem`] or a [`TaskSpaceProblem`] is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum CommandKind {
    Tune,
    Check,
    Simulate,
}

impl CommandKind {
    /// The contract's name: `tune`, `check` or `simulate`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Tune => "tune",
            Self::Check => "check",
            Self::Simulate => "simulate",
        }
    }
}

/// Defaults of the decentralised laws (Bestaoui Sec. 6 where the paper gives one).
pub mod decentralised_defaults {
    /// q̇_max, rad/s (Sec. 6).
    pub const V_MAX: f64 = 5.0;
    /// q̈_max, rad/s² (Sec. 6).
    pub const A_MAX: f64 = 7.5;
    /// Δ, s (Sec. 6 finds 0.01 s as good as 0.0025 s).
    pub const DELTA: f64 = 0.01;
    /// RK4 step δ, s (Sec. 6), shortened for fast poles to 2.785/(12|p|).
    pub const DT: f64 = 0.0025;
    /// The pole search range, 1/s.
    pub const POLE_RANGE: [f64; 2] = [-80.0, -5.0];
    pub const GRID: usize = 12;
    pub const OSCILLATION_WEIGHT: f64 = 1.0;
    /// The holds Δ a Δ search tries, s (those not shorter than the RK4 step).
    pub const DELTAS: [f64; 8] = [0.0025, 0.005, 0.01, 0.02, 0.025, 0.05, 0.1, 0.2];
    /// Simulated time after the motion's arrival, s.
    pub const SETTLE: f64 = 1.0;
}
