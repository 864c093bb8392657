//! The validated problems the core works on: what `contract` makes of a
//! request once every field is checked (a type here carries that guarantee), and
//! the defaults the validation fills in. No parsing and no wire types: the core
//! (`commands`, `laws`, `sim`) reads these and never the raw request.

use crate::bounds::RobotBounds;
use crate::laws::Gains;
use crate::robot::ModelContext;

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
    /// The controller's update rate, Hz (request `controller_rate`; the gravity
    /// laws): the certificate must then hold for the sampled loop, and the torque
    /// runs hold the torque between updates. None: continuous time.
    pub controller_rate: Option<f64>,
}

/// The simulated times a `check`'s torque run goes through when its `t_final` is the
/// default and the run has not settled (s): 5, then 20, then 80. A `tune`'s
/// verification runs max(5, 2·settle_within) s, so gains it tuned to settle within
/// 40 s settle in one of these (review of issue #28: a tune with `settle_within` 10
/// certified gains whose `check` had not settled at 5 s).
pub const TORQUE_RUN_HORIZONS: [f64; 3] = [5.0, 20.0, 80.0];

pub use crate::laws::CommandKind;
pub use crate::laws::bestaoui::problem::{DecentralisedProblem, decentralised_defaults};
pub use crate::laws::kasac::problem::{
    DEFAULT_REQUIRED_MARGIN, DEFAULT_SIGMA_P, DEFAULT_TAU, KpSource, TuneProblem,
};
pub use crate::laws::task_space::problem::TaskSpaceProblem;
pub use crate::sim::friction::{Friction, FrictionSource};

/// A validated `tune` request: Kasac's saturated PID (its Î minimised) or a
/// gravity-compensated law (tuned over simulations).
#[derive(Debug, Clone)]
pub enum TuneRequest {
    Kasac(TuneProblem),
    GravityCompensated(GravityTuneProblem),
}

/// A validated `bounds` request: the model robot whose bounds are searched.
#[derive(Debug, Clone)]
pub struct BoundsProblem {
    pub robot: crate::robot::ModelRobot,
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
    /// The controller's update rate, Hz (request `controller_rate`): the certificate
    /// must hold for the sampled loop and the verification runs at it. None:
    /// continuous time.
    pub controller_rate: Option<f64>,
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
