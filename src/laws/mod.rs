//! Control laws: one folder per law, one registry.
//!
//! A law lives in its folder ([`kasac`], [`arimoto`]): its gains, its certificate
//! (the theorem's conditions, proved in the folder's module doc), its tuning, its
//! closed loop (the torque it commands and its Lyapunov function) and the report
//! fields only it has. The rest of gaintune reaches a law only through this module:
//!
//! - [`LawName`]: the one list of law names (`controller.law` in a request, `law` in
//!   a report);
//! - [`Law`], found by [`LawName::law`] in [`REGISTRY`]: what the contract asks of a
//!   law (turn the request's `controller` fields into gains, each error with its
//!   pointer; whether `tune` supports it);
//! - [`Controller`] (validated gains of one law, shared as [`Gains`]): what the
//!   commands ask ([`Controller::certificate`]) and what the simulator asks
//!   ([`Controller::torque`], [`Controller::integral_rate`],
//!   [`Controller::lyapunov`]).
//!
//! Adding a regulation law with a certificate is a folder with a type implementing
//! [`Controller`] and a unit implementing [`Law`], plus its entry in [`REGISTRY`] and
//! its name in [`LawName`]. Bestaoui's decentralised regulators ([`bestaoui`], issue
//! #15) track a motion and have no certificate: they implement
//! `sim::closed_loop::LoopController` instead, with their own problem and answer
//! (`bestaoui::problem`, `bestaoui::answer`). The task-space PID of Arimoto–Miyazaki
//! Sec. 4 ([`task_space`], issue #16) has no certificate either and a target in task
//! coordinates: the same, in `task_space`. How each law's requests are answered is
//! said once, by [`LawName::route`] ([`Route`]): `execute::run` matches on it once
//! and the web form reads it too.
//!
//! Invariant: the law-neutral parts of a certificate (M ≻ 0 proved on the domain,
//! bounds over a full turn, revolute joints, the assumption that the commanded
//! torque is delivered) are added by `commands`, never by a law, so that no law can
//! forget them.

pub mod answer;
pub mod arimoto;
pub mod bestaoui;
pub(crate) mod hold;
pub mod kasac;
pub mod report;
pub mod task_space;

use std::fmt::Debug;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::bounds::{RobotBounds, Sign};
use crate::gains::Saturation;
use crate::laws::report::StabilityReport;
use crate::robot::ModelContext;
use crate::validate::Checker;
use crate::validate::PerJoint;

pub use crate::sim::{ClosedLoop, LoopLaw};
#[doc(no_inline)]
pub use bestaoui::problem::DecentralisedProblem;
#[doc(no_inline)]
pub use task_space::problem::TaskSpaceProblem;

/// The control laws of the contract (`controller.law`, and `law` in a report).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum LawName {
    /// Kasac et al.: saturated PID without gravity compensation ([`kasac`]).
    SaturatedPid,
    /// Arimoto–Miyazaki: PID with gravity compensation ([`arimoto`]).
    PidGravityCompensation,
    /// Arimoto–Miyazaki Sec. 1: PD with gravity compensation ([`arimoto`]).
    PdGravityCompensation,
    /// Bestaoui: decentralised pole-placement PD ([`bestaoui`]; not in [`REGISTRY`]:
    /// a tracking law without a certificate, [`Route::Decentralised`]).
    DecentralisedPd,
    /// Bestaoui: decentralised pole-placement PID ([`bestaoui`]).
    DecentralisedPid,
    /// Arimoto–Miyazaki Sec. 4: PID in task coordinates through Jᵀ ([`task_space`];
    /// not in [`REGISTRY`]: no certificate, [`Route::TaskSpace`]).
    TaskSpacePid,
}

impl LawName {
    /// The contract's name, e.g. `saturated_pid`.
    pub fn name(self) -> &'static str {
        match self {
            Self::SaturatedPid => "saturated_pid",
            Self::PidGravityCompensation => "pid_gravity_compensation",
            Self::PdGravityCompensation => "pd_gravity_compensation",
            Self::DecentralisedPd => "decentralised_pd",
            Self::DecentralisedPid => "decentralised_pid",
            Self::TaskSpacePid => "task_space_pid",
        }
    }

    /// The law's entry in [`REGISTRY`], or `None` for a law this version lacks.
    pub fn law(self) -> Option<&'static dyn Law> {
        REGISTRY.iter().copied().find(|l| l.name() == self)
    }

    /// [`Law::compensates_gravity`] of the law's entry (false without one).
    pub fn compensates_gravity(self) -> bool {
        self.law().is_some_and(|l| l.compensates_gravity())
    }

    /// [`Law::certifies_sampled_data`] of the law's entry (false without one).
    pub fn certifies_sampled_data(self) -> bool {
        self.law().is_some_and(|l| l.certifies_sampled_data())
    }

    /// [`Law::certifies_on_motion_box`] of the law's entry (false without one).
    pub fn certifies_on_motion_box(self) -> bool {
        self.law().is_some_and(|l| l.certifies_on_motion_box())
    }

    /// Whether the law has integral action (a K_I): the PIDs, not the PDs.
    pub fn has_integral(self) -> bool {
        !matches!(self, Self::PdGravityCompensation | Self::DecentralisedPd)
    }

    /// How a request naming this law is answered: the one place that says so
    /// (issue #29; `execute::run` matches on it once).
    pub fn route(self) -> Route {
        if let Some(law) = self.law() {
            return Route::Certified(law);
        }
        match self {
            Self::DecentralisedPid => Route::Decentralised(bestaoui::Variant::Pid),
            Self::TaskSpacePid => Route::TaskSpace,
            // The decentralised PD, and any law without a registry entry: no
            // registered law is missing one (`every_law_has_one_route`).
            _ => Route::Decentralised(bestaoui::Variant::Pd),
        }
    }
}

/// How the requests of a law are validated and answered ([`LawName::route`]).
#[derive(Clone, Copy)]
pub enum Route {
    /// A regulation law with a certificate (Kasac's saturated PID, Arimoto–Miyazaki's
    /// PD and PID with gravity compensation): its [`Law`] in [`REGISTRY`] validates
    /// the gains, the contract's `tune`/`check`/`simulate` validators make the
    /// problem, and `commands` answers it.
    Certified(&'static dyn Law),
    /// Bestaoui's decentralised regulators: their own problem
    /// ([`bestaoui::problem::DecentralisedProblem`]) and answer
    /// ([`bestaoui::answer::answer`]) for every command.
    Decentralised(bestaoui::Variant),
    /// The task-space PID of Arimoto–Miyazaki Sec. 4: its own problem
    /// ([`task_space::problem::TaskSpaceProblem`]) and answer
    /// ([`task_space::answer::answer`]).
    TaskSpace,
}

impl std::fmt::Debug for Route {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Certified(law) => write!(f, "Certified({})", law.name().name()),
            Self::Decentralised(v) => write!(f, "Decentralised({v:?})"),
            Self::TaskSpace => f.write_str("TaskSpace"),
        }
    }
}

/// Every law gaintune can certify, in the order the documentation lists them.
pub static REGISTRY: [&dyn Law; 3] = [
    &kasac::SaturatedPid,
    &arimoto::PidGravityCompensation,
    &arimoto::PdGravityCompensation,
];

/// A law as the contract sees it.
pub trait Law: Sync {
    fn name(&self) -> LawName;

    /// Validates the `controller` fields of a `check` or `simulate` request into the
    /// law's gains; every error is pushed with its pointer (`None` if any).
    fn gains_from(&self, fields: &mut ControllerFields<'_>) -> Option<Gains>;

    /// Whether `tune` minimises Kasac's performance bound Î for this law (only the
    /// saturated PID; the gravity-compensated laws are tuned over simulations by
    /// [`arimoto::tune`], routed by `contract::tune_request_within`).
    fn tunes(&self) -> bool {
        false
    }

    /// Whether the law compensates gravity with the model's g(q) (Arimoto–Miyazaki's
    /// PD and PID): it alone takes `motors` (Sec. 3), a `disturbance` ((18)–(21))
    /// and `tuning` (tuned over simulations by [`arimoto::tune`]); the contract
    /// refuses those fields for the other laws.
    fn compensates_gravity(&self) -> bool {
        false
    }

    /// Whether the law has a sampled-data certificate, so that a `check` or `tune`
    /// may give its `controller_rate` ([`arimoto::sampled`], [`kasac::sampled`]):
    /// the PD and PID with gravity compensation and Kasac's saturated PID.
    fn certifies_sampled_data(&self) -> bool {
        false
    }

    /// Whether the law's certificate can be proved on the motion's box
    /// (`robot.bounds_options.domain: "motion"`, [`arimoto::region`]): only the PID
    /// with gravity compensation, whose certificate is local (from rest, inside a
    /// sublevel set of (29)). There viscous friction is damping
    /// ([`arimoto::friction_is_damping`]).
    fn certifies_on_motion_box(&self) -> bool {
        false
    }
}

/// The validated gains of one law, shared by the check, the certificate and the
/// simulation.
pub type Gains = Arc<dyn Controller>;

/// Validated gains of one law: what the commands and the simulator ask of it.
///
/// Implementations never panic on gains their [`Law::gains_from`] produced (every
/// per-joint vector has the robot's `dof`, every number is finite and of its sign).
/// What the simulator asks of the gains (the torque, the integral's rate, the
/// Lyapunov function) is its own trait, [`LoopLaw`], which every controller is.
pub trait Controller: LoopLaw {
    fn law(&self) -> LawName;

    /// The law's certificate for `task`: the theorem's conditions with margins, the
    /// free-parameter interval, what only this law reports (for Kasac the margin S_M
    /// (47), the index bound and the nearest certified gains), and the law's own
    /// assumptions. The law-neutral conditions are added by `commands`.
    fn certificate(&self, task: &Task<'_>) -> StabilityReport;

    /// What the law adds once the whole certificate stands (the law-neutral
    /// conditions included), e.g. Kasac's proved index bound, which holds only where
    /// every condition does. Default: nothing.
    fn complete(&self, _report: &mut StabilityReport, _task: &Task<'_>) {}

    /// The gains as Arimoto–Miyazaki's A, B, C, for the laws with gravity
    /// compensation (None for the others).
    fn gravity_compensated(&self) -> Option<&arimoto::GravityCompensatedGains> {
        None
    }

    /// The saturation s of the law (Kasac's integral action), which the index
    /// I₁ = ∫q̃ᵀs(q̃)dt (35) also uses; laws without one use the default s_max 0.5 rad.
    fn saturation(&self) -> Saturation {
        Saturation::default()
    }
}

/// What a certificate is evaluated for: the bounds, the model when there is one, and
/// the task. Every per-joint slice has the robot's `dof`.
#[derive(Debug, Clone, Copy)]
pub struct Task<'a> {
    pub bounds: &'a RobotBounds,
    pub model: Option<&'a ModelContext>,
    /// The target posture, rad (a `check` may omit it).
    pub q_d: Option<&'a [f64]>,
    /// The start posture, rad (at rest, zero integral state).
    pub q0: &'a [f64],
    /// τ of the index I = I₁ + τ²I₂ (Kasac (35)), s.
    pub tau: f64,
    /// The torque limit, N m per joint.
    pub u_max: Option<&'a [f64]>,
    /// ρ of the nearest certified gains (Kasac).
    pub required_margin: f64,
    /// The disturbance the certificate must cover (Arimoto–Miyazaki (18)–(21)),
    /// resolved against the model; `None`: none (the other laws' theorems assume it).
    pub disturbance: Option<&'a arimoto::disturbance::Disturbance>,
    /// The joints' DC motors (Arimoto–Miyazaki Sec. 3); `None`: the torque is
    /// delivered.
    pub motors: Option<&'a arimoto::motors::Motors>,
    /// The plant's joint friction (issue #27); `None`: none. Viscous friction is
    /// the law's damping plus F_v exactly; Coulomb friction is what each law's
    /// certificate says it covers.
    pub friction: Option<&'a crate::sim::friction::Friction>,
    /// The controller's update interval 1/controller_rate, s, when the request gives
    /// one: the certificate then has to hold for the sampled loop
    /// (`arimoto::sampled`); `None`: continuous time.
    pub controller_period: Option<f64>,
}

/// The `controller` fields of a request as a law validates them.
pub struct ControllerFields<'a> {
    pub checker: &'a mut Checker,
    pub controller: &'a RawController,
    /// The number of joints, when the robot is valid enough to know it.
    pub dof: Option<usize>,
    /// The robot's bounds when given in the request (a model's are computed later).
    pub given_bounds: Option<&'a RobotBounds>,
}

impl ControllerFields<'_> {
    /// `controller.<name>`: required by the law, per joint, ≥ 0.
    pub fn required(&mut self, law: LawName, name: &str, v: Option<&PerJoint>) -> Option<Vec<f64>> {
        let pointer = format!("/controller/{name}");
        match v {
            Some(v) => self
                .checker
                .per_joint(&pointer, v, self.dof, Sign::NonNegative),
            None => {
                self.checker
                    .push(pointer, format!("required by {}", law.name()));
                None
            }
        }
    }

    /// `controller.<name>` must be absent, because `why`.
    pub fn forbid<T>(&mut self, name: &str, v: &Option<T>, why: &str) {
        self.checker.forbid(&format!("/controller/{name}"), v, why);
    }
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

// The request's `controller` object as it arrives (the contract's raw type, here
// so that each law reads its own fields: `Law::gains_from`). No doc comment: the
// OpenAPI document carries none for it.
#[derive(Debug, Clone, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RawController {
    pub law: Option<LawName>,
    pub kp: Option<PerJoint>,
    pub kp_bar: Option<PerJoint>,
    pub sigma_p: Option<f64>,
    pub s_max: Option<f64>,
    pub kd: Option<PerJoint>,
    pub ki: Option<PerJoint>,
    /// `tune`: relative K_D per joint (scaled so the smallest is λ_m{K_D}); sets μ_D.
    pub kd_ratio: Option<PerJoint>,
    /// `tune`: relative K_I per joint (scaled so the largest is λ_M{K_I}); sets μ_I.
    pub ki_ratio: Option<PerJoint>,
    /// The decentralised laws: the pole p < 0, 1/s (Bestaoui (13)–(14), (22), (25)).
    pub pole: Option<f64>,
    /// The decentralised laws: Δ, s, the period of the feedforward and coordination
    /// terms (default 0.01).
    pub delta: Option<f64>,
    /// `task_space_pid` only: the task axes of the base frame, distinct, from
    /// `x`, `y`, `z` (default all three; at most as many as joints, n ≥ m).
    pub task_axes: Option<Vec<String>>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bounds::{BoundsInput, BoundsMethod};

    /// Kasac et al. Sec. 5's bounds of their 2R arm (λ_max 1.33, k_c 0.7, k_g 75.46),
    /// with a k_m for Arimoto's PID.
    fn bounds() -> RobotBounds {
        RobotBounds::new(
            BoundsInput {
                dof: 2,
                lambda_max: 1.33,
                lambda_min: None,
                k_c: 0.7,
                k_g: 75.46,
                k_m: Some(0.5),
            },
            BoundsMethod::Given,
        )
        .expect("bounds")
    }

    #[test]
    fn every_law_name_is_registered_once_or_reported_missing() {
        let all = [
            LawName::SaturatedPid,
            LawName::PidGravityCompensation,
            LawName::PdGravityCompensation,
            LawName::DecentralisedPd,
            LawName::DecentralisedPid,
            LawName::TaskSpacePid,
        ];
        for name in all {
            let entries = REGISTRY.iter().filter(|l| l.name() == name).count();
            assert!(entries <= 1, "{} registered {entries} times", name.name());
            assert_eq!(name.law().is_some(), entries == 1);
            // The serde name is the contract's name.
            let json = serde_json::to_value(name).expect("json");
            assert_eq!(json, name.name());
        }
        assert_eq!(REGISTRY.len(), 3);
    }

    #[test]
    fn every_law_has_one_route() {
        use LawName::*;
        for name in [
            SaturatedPid,
            PidGravityCompensation,
            PdGravityCompensation,
            DecentralisedPd,
            DecentralisedPid,
            TaskSpacePid,
        ] {
            let route = name.route();
            match (name, route) {
                (
                    SaturatedPid | PidGravityCompensation | PdGravityCompensation,
                    Route::Certified(l),
                ) => {
                    assert_eq!(l.name(), name)
                }
                (DecentralisedPd, Route::Decentralised(bestaoui::Variant::Pd))
                | (DecentralisedPid, Route::Decentralised(bestaoui::Variant::Pid))
                | (TaskSpacePid, Route::TaskSpace) => {}
                _ => panic!("{} routed as {route:?}", name.name()),
            }
            // What the contract asks of a law instead of matching on its name.
            let gravity = matches!(name, PidGravityCompensation | PdGravityCompensation);
            assert_eq!(name.compensates_gravity(), gravity, "{}", name.name());
            assert_eq!(
                name.certifies_on_motion_box(),
                name == PidGravityCompensation,
                "{}",
                name.name()
            );
        }
        // A registered law has integral action exactly when it requires a K_I.
        for law in REGISTRY {
            let mut checker = Checker::new();
            let controller = RawController {
                law: Some(law.name()),
                kp: Some(PerJoint::Scalar(500.0)),
                kd: Some(PerJoint::Scalar(40.0)),
                ..RawController::default()
            };
            let _ = law.gains_from(&mut ControllerFields {
                checker: &mut checker,
                controller: &controller,
                dof: Some(2),
                given_bounds: None,
            });
            let wants_ki = format!("{checker:?}").contains("/controller/ki");
            assert_eq!(law.name().has_integral(), wants_ki, "{}", law.name().name());
        }
    }

    #[test]
    fn each_registered_law_builds_gains_of_its_own_law() {
        let b = bounds();
        for law in REGISTRY {
            let mut checker = Checker::new();
            let controller = RawController {
                law: Some(law.name()),
                kp: Some(PerJoint::Scalar(500.0)),
                kd: Some(PerJoint::Scalar(40.0)),
                ki: (law.name() != LawName::PdGravityCompensation)
                    .then_some(PerJoint::Scalar(900.0)),
                ..RawController::default()
            };
            let gains = law
                .gains_from(&mut ControllerFields {
                    checker: &mut checker,
                    controller: &controller,
                    dof: Some(2),
                    given_bounds: Some(&b),
                })
                .unwrap_or_else(|| panic!("{}: {checker:?}", law.name().name()));
            assert!(checker.is_clean());
            assert_eq!(gains.law(), law.name());
            let q0 = [0.0, 0.0];
            let task = Task {
                bounds: &b,
                model: None,
                q_d: Some(&[0.5, 0.5]),
                q0: &q0,
                tau: 0.01,
                u_max: None,
                required_margin: 0.1,
                disturbance: None,
                motors: None,
                friction: None,
                controller_period: None,
            };
            let report = gains.certificate(&task);
            assert_eq!(report.law, law.name());
            assert!(!report.conditions.is_empty());
            assert_eq!(gains.damping(), &[40.0, 40.0]);
        }
    }

    #[test]
    fn a_law_reports_every_missing_gain_with_its_pointer() {
        for law in REGISTRY {
            let mut checker = Checker::new();
            let controller = RawController::default();
            let gains = law.gains_from(&mut ControllerFields {
                checker: &mut checker,
                controller: &controller,
                dof: Some(2),
                given_bounds: None,
            });
            assert!(gains.is_none());
            let errors = checker.finish::<()>(None).expect_err("errors");
            let pointers: Vec<_> = errors.errors.iter().map(|e| e.pointer.clone()).collect();
            assert!(
                pointers.contains(&"/controller/kp".to_string()),
                "{pointers:?}"
            );
            assert!(
                pointers.contains(&"/controller/kd".to_string()),
                "{pointers:?}"
            );
        }
    }
}
