//! Validation of raw requests into problems (ripgrep's lowargs → hiargs): every
//! offending field is named by its JSON pointer, all of them at once ([`Checker`]);
//! a problem that comes out carries the guarantees the core relies on.
//!
//! This file holds what every request shares (the robot's source, the task's
//! fields, the ratio and disturbance fields, the refusals of fields a law does not
//! read); `robot.rs` the robot and its plant (friction, motors); `motion.rs` the
//! motion's box; `tune.rs`, `check.rs`, `simulate.rs` and `bounds_request.rs` each
//! command's request; `decentralised.rs` and `task_space.rs` the requests of the
//! laws that carry their own problem.

use super::*;
use crate::bounds::{BoundsInput, BoundsMethod, RobotBounds, Sign};
use crate::error::InvalidInput;
use crate::gains::Saturation;
use crate::laws::arimoto::disturbance::DisturbanceSpec;
use crate::laws::arimoto::motors::Motors;
pub use crate::laws::kasac::problem::MIN_SHAPING;
use crate::laws::kasac::{self, FixedPointSettings};
use crate::laws::{ControllerFields, Route};
use crate::robot::ModelContext;
use crate::validate::Checker;
use crate::work::WorkLimit;

mod bounds_request;
mod check;
mod decentralised;
mod motion;
mod robot;
mod simulate;
mod task_space;
mod tune;

pub use bounds_request::*;
pub use check::*;
pub use decentralised::*;
pub(crate) use motion::*;
pub(crate) use robot::*;
pub use simulate::*;
pub use task_space::*;
pub use tune::*;

/// How `raw` is validated and answered: its `controller.law`'s route
/// ([`LawName::route`]), Kasac's saturated PID (certified) when it names none.
pub fn route_of(raw: &RawRequest) -> Route {
    raw.controller
        .as_ref()
        .and_then(|c| c.law)
        .unwrap_or(LawName::SaturatedPid)
        .route()
}

/// Validates a `tune`, `check` or `simulate` request into the problem that answers
/// it, by its law's route ([`route_of`]): the one place where a request's law picks
/// its validator. A `check` that simulates the torque along the motion (u_max on a
/// model) leaves part of the request's time to that run
/// ([`BOUNDS_SHARE_BEFORE_SIMULATION`]).
pub fn problem(
    raw: &RawRequest,
    kind: CommandKind,
    limit: &crate::work::WorkLimit,
) -> Result<Box<dyn crate::laws::answer::Solve>, InvalidInput> {
    Ok(match (route_of(raw), kind) {
        (Route::Decentralised(_), _) => Box::new(decentralised_problem(raw, kind)?),
        (Route::TaskSpace, _) => Box::new(task_space_problem(raw, kind, limit)?),
        (Route::Certified(_), CommandKind::Tune) => Box::new(tune_request_within(raw, limit)?),
        (Route::Certified(_), CommandKind::Check) => {
            let share = if raw.u_max.is_some() {
                BOUNDS_SHARE_BEFORE_SIMULATION
            } else {
                1.0
            };
            Box::new(check_problem_within(raw, limit, share)?)
        }
        (Route::Certified(_), CommandKind::Simulate) => {
            Box::new(simulate_problem_within(raw, limit)?)
        }
    })
}

/// A validated robot: given bounds, or a model whose bounds are still to compute.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotSource {
    Given(RobotBounds),
    Model(Box<crate::robot::ModelRobot>),
    /// A model with bounds recorded by an earlier `bounds` run, and the hash given.
    Recorded(Box<crate::robot::ModelRobot>, RobotBounds, String),
}

/// Largest spread of `kd_ratio` / `ki_ratio` entries (max/min) accepted.
pub const MAX_RATIO_SPREAD: f64 = 1e6;

/// A per-joint ratio vector whose spread max/min is at most [`MAX_RATIO_SPREAD`].
fn ratio_spread(c: &mut Checker, pointer: &str, v: Option<Vec<f64>>) -> Option<Vec<f64>> {
    let v = v?;
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(0.0, f64::max);
    if hi / lo <= MAX_RATIO_SPREAD {
        Some(v)
    } else {
        c.push(
            pointer,
            format!(
                "the entries span {lo} to {hi}; their ratio must be at most {MAX_RATIO_SPREAD:e}"
            ),
        );
        None
    }
}

/// The task fields q0 (default 0), τ (default 0.01) and the optional u_max.
#[allow(clippy::type_complexity)]
fn task_fields(
    c: &mut Checker,
    raw: &RawRequest,
    dof: Option<usize>,
) -> (Option<Vec<f64>>, Option<f64>, Option<Option<Vec<f64>>>) {
    let q0 = c.per_joint_or("/q0", raw.q0.as_ref(), dof, Sign::Any, 0.0);
    let tau = c.optional("/tau", raw.tau, Sign::NonNegative, DEFAULT_TAU);
    let u_max = match &raw.u_max {
        Some(u) => c.per_joint("/u_max", u, dof, Sign::Positive).map(Some),
        None => Some(None),
    };
    (q0, tau, u_max)
}

/// The request's `disturbance`, validated, for the gravity-compensated laws; refused
/// (and `None`) for the others.
fn disturbance_spec(
    c: &mut Checker,
    raw: &RawRequest,
    dof: Option<usize>,
    law: LawName,
) -> Option<DisturbanceSpec> {
    let gravity = law.compensates_gravity();
    let Some(d) = &raw.disturbance else {
        return Some(DisturbanceSpec::default());
    };
    if !gravity {
        c.push(
            "/disturbance",
            format!(
                "used only by pd_gravity_compensation and pid_gravity_compensation (Arimoto–Miyazaki (18)–(21)); {} has no disturbance theorem here",
                law.name()
            ),
        );
        return None;
    }
    let k1 = match d.k1 {
        Some(v) => c.value("/disturbance/k1", v, Sign::NonNegative),
        None => Some(0.0),
    };
    let k2 = match d.k2 {
        Some(v) => c.value("/disturbance/k2", v, Sign::NonNegative),
        None => Some(0.0),
    };
    let bias = match &d.bias {
        Some(b) => c.per_joint("/disturbance/bias", b, dof, Sign::Any),
        None => Some(Vec::new()),
    };
    Some(DisturbanceSpec {
        k1: k1?,
        k2: k2?,
        bias: bias?,
        ..DisturbanceSpec::default()
    })
}

/// The fields only the decentralised laws read are refused for the others.
fn reject_decentralised_fields(c: &mut Checker, raw: &RawRequest) {
    let why = "used only by the decentralised laws";
    c.forbid("/motion", &raw.motion, why);
    c.forbid("/pole_search", &raw.pole_search, why);
    if let Some(ctl) = &raw.controller {
        c.forbid("/controller/delta", &ctl.delta, why);
    }
    reject_task_space_fields(c, raw);
}

/// `disturbance` and `motors` (Arimoto–Miyazaki Secs. 2–3) are refused for the laws
/// other than the gravity-compensated ones.
fn reject_gravity_only_fields(c: &mut Checker, raw: &RawRequest) {
    let why = "used only by pd_gravity_compensation and pid_gravity_compensation";
    c.forbid("/disturbance", &raw.disturbance, why);
    c.forbid("/motors", &raw.motors, why);
}

/// The fields only the task-space PID reads are refused for the others.
fn reject_task_space_fields(c: &mut Checker, raw: &RawRequest) {
    let why = "used only by task_space_pid (the tip's target in task coordinates)";
    c.forbid("/y_d", &raw.y_d, why);
    if let Some(ctl) = &raw.controller {
        c.forbid("/controller/task_axes", &ctl.task_axes, why);
    }
}

/// The simulation fields other than `t_final` (which `tune` takes for its
/// verification) are refused.
fn reject_run_fields(c: &mut Checker, raw: &RawRequest, why: &str) {
    c.forbid("/integrator", &raw.integrator, why);
    c.forbid("/samples", &raw.samples, why);
    c.forbid("/plant", &raw.plant, why);
    c.forbid("/budget", &raw.budget, why);
}

/// `controller_rate`, Hz: finite, in [1e-6, 1e6] (None inside: not given). The
/// floor keeps the period 1/rate finite and meaningful (a review: 5e-324 Hz, a period
/// of ∞, held u(0) for the whole run).
pub(super) fn controller_rate(c: &mut Checker, raw: &RawRequest) -> Option<Option<f64>> {
    match raw.controller_rate {
        None => Some(None),
        Some(r) => c
            .value("/controller_rate", r, Sign::Positive)
            .filter(|r| {
                let why = if *r > crate::laws::report::MAX_CONTROLLER_RATE {
                    Some("must be at most 1e6 Hz")
                } else if *r < 1e-6 {
                    Some("must be at least 1e-6 Hz (an update every 11.6 days)")
                } else {
                    None
                };
                if let Some(why) = why {
                    c.push("/controller_rate", format!("{why}, got {r}"));
                }
                why.is_none()
            })
            .map(Some),
    }
}

/// `controller_rate` of a `check` or `tune`: the rate the certificate must hold at
/// (the sampled-data certificate, `laws::arimoto::sampled`), for the laws that have
/// one; refused for the others.
pub(super) fn certified_controller_rate(
    c: &mut Checker,
    raw: &RawRequest,
    law: LawName,
) -> Option<Option<f64>> {
    if raw.controller_rate.is_some() && !law.certifies_sampled_data() {
        c.push(
            "/controller_rate",
            format!(
                "{}: no sampled-data certificate is derived for this law (saturated_pid, pd_gravity_compensation and pid_gravity_compensation have one: laws::kasac::sampled, laws::arimoto::sampled); simulate runs any law at a controller_rate",
                law.name()
            ),
        );
        return None;
    }
    controller_rate(c, raw)
}

fn reject_kind(c: &mut Checker, raw: &RawRequest) {
    c.forbid(
        "/kind",
        &raw.kind,
        "allowed only in batch requests (it selects the command there)",
    );
}
